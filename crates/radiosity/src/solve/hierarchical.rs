//! Hierarchical radiosity with clustering (Hanrahan, Salzman & Aupperle 1991, "A rapid
//! hierarchical radiosity algorithm"; clusters after Smits, Arvo & Greenberg 1994 and Sillion
//! 1995).
//!
//! The mesh's elements are the finest level. [`tree::Tree`] groups them into planar nodes per
//! surface and volume clusters above the surfaces. Energy moves along links between nodes at
//! whatever level the *BF oracle* accepts: starting from the root's self-link, a link r ← s is
//! split (the larger node into its two children; in a pair too close for its estimate, a cluster
//! of few faces first, see `split_receiver`) while ρ_r·B_s·F̂ exceeds ε times the scene's
//! mean initial radiosity, F̂ being a bound on the link's form factor (see [`link`]), and the
//! nodes are larger than the minimum area. The first iterations, every power of two, and the
//! iterations after B settled (until such a check splits under 1 % of the links) re-check every
//! link with the current B continued to convergence (so links from surfaces that have become
//! bright are refined, see `converged_estimate`); every iteration gathers H_r = Σ F·B_s over each
//! receiver's links, each split between the receiver's two children by where its samples fell,
//! then pushes H down to the leaves (B = E + ρH there), sharing inherited H between children by
//! their *reach* at the parent's scale (the part of their hemisphere that sees farther than the
//! parent's size, as far as a coarse link's sources are), and pulls B back up weighted by area
//! × the same reach (the push's adjoint). It stops when B changed by less than the tolerance
//! times the mean radiosity after the last check. Then [`final_gather`] evaluates the last
//! bounce per element: every link above an element again, as an element-to-node pair with its
//! own shadow rays, from the converged source radiosities (up to a budget of pairs per link).
//!
//! Links cost O(n) (Hanrahan et al.'s argument: a bounded number per node at a fixed ε), and
//! clusters make the start O(1) instead of O(s²) links between s surfaces. Visibility is
//! estimated only for accepted links, with shadow rays in proportion to the link's importance
//! (1 to `shadow_rays`). The oracle judges by the unoccluded bound, so no visibility estimate
//! ever stops a refinement (conservative), and a link whose rays were partly blocked weighs
//! [`link::PARTIAL_WEIGHT`] times more, refining shadow boundaries further. The transfer of a
//! link those rays kept comes from independent rays: kept only when not partial, the deciding
//! rays' own estimate is biased toward all-blocked or all-visible. All work is
//! parallel (rayon) and every quantity is a function of (seed, link) or a sum in a fixed order:
//! results do not depend on the thread count. The `form_factors` method is not used: the
//! solver always casts rays through the scene's [`crate::ray::RayCaster`].

pub mod final_gather;
pub mod link;
pub mod tree;

use std::time::{Duration, Instant};

use glam::Vec3;
use rayon::prelude::*;

use self::final_gather::FinalGather;
use self::link::{
    Estimate, LINK_BYTES, Link, NEAR_WEIGHT, PARTIAL_WEIGHT, REACH_BINS, REACH_RAYS, ReachProfile, Visibility,
    estimate, rays_for, reach_profile,
};
use self::tree::{NodeId, Tree};
use super::{Progress, Solution, SolveSettings, SolveStats, Sources, ambient_term, power};
use crate::color::Rgb;
use crate::mesh::Mesh;
use crate::prepared::PreparedScene;

/// Settings of the hierarchical solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HierarchicalSettings {
    /// Refinement threshold ε (dimensionless): a link is split while the radiosity it may carry,
    /// ρ_r·B_s·F̂, exceeds ε times the scene's mean initial radiosity Σ(E + ρH_light)·A / ΣA.
    pub epsilon: f32,
    /// Nodes of at most this area are not split, m² (0: down to the mesh's elements).
    pub min_area: f32,
    /// Stop when no element's B changed by more than this fraction of the mean radiosity in
    /// the last iteration (and no link was refined).
    pub tolerance: f32,
    /// After convergence, gather every element from the links above it ([`final_gather`]);
    /// `None`: the elements keep what the push gave them.
    pub final_gather: Option<FinalGather>,
}

impl Default for HierarchicalSettings {
    fn default() -> Self {
        HierarchicalSettings {
            epsilon: 0.05,
            min_area: 0.0,
            tolerance: 1e-3,
            final_gather: Some(FinalGather::default()),
        }
    }
}

/// Figures of a hierarchical solve (beyond [`SolveStats`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HierarchyStats {
    pub nodes: u64,
    pub links: u64,
    /// Bytes of nodes and links at the end.
    pub bytes: u64,
    /// Links split over the whole solve.
    pub refinements: u64,
    /// Element–link pairs the final gather evaluated.
    pub gathered_pairs: u64,
}

/// Seed offset of the independent visibility stream.
const INDEPENDENT_STREAM: u64 = 0x5851_F42D_4C95_7F2D;

/// A check after B settled that splits fewer than this fraction of the links is the last: the
/// solve then sweeps until B settles again and stops (10k office, ε 0.1: a third fewer
/// iterations, −20 % time, error unchanged at 4.04 %).
const LAST_CHECK_SPLITS: f64 = 0.01;

/// Candidates per parallel batch of refinement (bounds the batch's transient memory).
const BATCH: usize = 1 << 18;

/// Links one parallel task of a refinement pass decides.
const CHUNK: usize = 512;

/// Solves by hierarchical radiosity; `sources` gives the point lights' first shot.
pub fn solve(
    scene: &PreparedScene,
    mesh: &Mesh,
    sources: &Sources,
    settings: &SolveSettings,
    progress: &dyn Progress,
) -> Solution {
    solve_with_links(scene, mesh, sources, settings, progress).0
}

/// [`solve`], also returning the final links (sorted by (receiver, source)) for diagnostics.
pub(crate) fn solve_with_links(
    scene: &PreparedScene,
    mesh: &Mesh,
    sources: &Sources,
    settings: &SolveSettings,
    progress: &dyn Progress,
) -> (Solution, Vec<Link>) {
    let start = Instant::now();
    let tree = Tree::build(mesh);
    let h = settings.hierarchical;
    let n = mesh.elements.len();
    let b0 = sources.initial_radiosity(mesh);
    let total_area: f64 = mesh.elements.iter().map(|e| e.area as f64).sum();
    let mean_b0 = mesh
        .elements
        .iter()
        .zip(&b0)
        .map(|(e, b)| (b.max_element() * e.area) as f64)
        .sum::<f64>()
        / total_area.max(f64::MIN_POSITIVE);
    let emitted = sources.initial_power(mesh);
    let refiner = Refiner {
        tree: &tree,
        mesh,
        visibility: Visibility {
            caster: scene.caster.as_ref(),
            epsilon: scene.ray_offset(),
            seed: settings.form_factors.seed,
        },
        independent: Visibility {
            caster: scene.caster.as_ref(),
            epsilon: scene.ray_offset(),
            seed: settings.form_factors.seed ^ INDEPENDENT_STREAM,
        },
        threshold: (h.epsilon as f64 * mean_b0) as f32,
        min_area: h.min_area,
        max_rays: settings.form_factors.shadow_rays.clamp(1, u16::MAX as u32),
        tol: 1e-6 * scene.scale(),
    };

    let d0 = reach_base_distance(&tree);
    let profiles: Vec<ReachProfile> = (0..n)
        .into_par_iter()
        .with_min_len(256)
        .map(|e| {
            reach_profile(
                scene,
                mesh,
                e,
                REACH_RAYS,
                settings.form_factors.seed,
                scene.ray_offset(),
                d0,
            )
        })
        .collect();
    let shares = child_shares(&tree, &reach_of_children(&tree, &profiles, d0));
    drop(profiles);
    let mut stats = SolveStats::default();
    // REACH_RAYS is a square: reach_profile casts exactly that many per element.
    stats.rays += n as u64 * REACH_RAYS as u64;
    let mut hstats = HierarchyStats::default();
    let mut ff_time = Duration::ZERO;
    let mut node_b = pull_reached(&tree, &b0, &shares);
    let mut previous_b = Vec::new();
    let bounce_ratio = (mesh
        .elements
        .iter()
        .map(|e| (e.reflectance.element_sum() / 3.0 * e.area) as f64)
        .sum::<f64>()
        / total_area.max(f64::MIN_POSITIVE)) as f32;
    let mut radiosity = b0.clone();
    let mut irradiance = Vec::new();
    let mut change = vec![Rgb::ZERO; n];
    let root_self = Link {
        receiver: NodeId(0),
        source: NodeId(0),
        transfer: 0.0,
        first_part: 0.0,
        bound: f32::INFINITY,
        rays: 0,
        partial: false,
        near: false,
    };
    let mut links: Vec<Link> = if tree.nodes[0].is_cluster() {
        vec![root_self]
    } else {
        Vec::new()
    };
    let mut offsets = Vec::new();
    let mut settled = false;
    // A check after B settled split almost nothing: later checks would only chase the few links
    // those splits pushed over the threshold, one re-scan of every link each.
    let mut checks_over = false;
    loop {
        if progress.cancelled() {
            stats.cancelled = true;
            break;
        }
        let t = Instant::now();
        let due = !checks_over && refine_due(stats.iterations, settled);
        let refined = if due {
            let predicted;
            let judged = if stats.iterations == 0 {
                &node_b
            } else {
                predicted = converged_estimate(&node_b, &previous_b, bounce_ratio);
                &predicted
            };
            refiner.refine(std::mem::take(&mut links), judged, progress)
        } else {
            Refined {
                links: std::mem::take(&mut links),
                splits: 0,
                rays: 0,
                interrupted: progress.cancelled(),
            }
        };
        let cancelled = refined.interrupted;
        ff_time += t.elapsed();
        links = refined.links;
        checks_over =
            checks_over || (due && settled && (refined.splits as f64) < LAST_CHECK_SPLITS * links.len() as f64);
        stats.rays += refined.rays;
        hstats.refinements += refined.splits;
        if refined.splits > 0 || offsets.is_empty() {
            offsets = receiver_offsets(&links, tree.nodes.len());
        }
        let (b, hh) = sweep(&tree, mesh, &links, &offsets, &node_b, sources, &shares, |_| true);
        let mut largest = 0.0f32;
        for ((c, new), old) in change.iter_mut().zip(&b).zip(&radiosity) {
            *c = (*new - *old).abs();
            largest = largest.max(c.max_element());
        }
        radiosity = b;
        irradiance = hh;
        previous_b = std::mem::replace(&mut node_b, pull_reached(&tree, &radiosity, &shares));
        stats.iterations += 1;
        let residual: f64 = mesh
            .elements
            .iter()
            .zip(&change)
            .map(|(e, c)| (power(*c) * e.area) as f64)
            .sum();
        let fraction = if emitted > 0.0 {
            (residual / emitted as f64) as f32
        } else {
            0.0
        };
        stats.history.push(fraction);
        stats.unshot_fraction = fraction;
        progress.update(stats.iterations, fraction);
        let mean_b = mesh
            .elements
            .iter()
            .zip(&radiosity)
            .map(|(e, b)| (b.max_element() * e.area) as f64)
            .sum::<f64>()
            / total_area.max(f64::MIN_POSITIVE);
        if cancelled {
            stats.cancelled = true;
            break;
        }
        settled = largest as f64 <= h.tolerance as f64 * mean_b;
        if (settled && (checks_over || (due && refined.splits == 0))) || stats.iterations >= settings.max_iterations {
            break;
        }
    }

    // Stopped before the first refinement: the root's self-link was never split.
    links.retain(|l| l.receiver != l.source);
    if offsets.is_empty() {
        offsets = receiver_offsets(&links, tree.nodes.len());
        irradiance = sources.light_irradiance.clone();
    }
    let emission: Vec<Rgb> = mesh.elements.iter().map(|e| e.emission).collect();
    let emission_b = pull_reached(&tree, &emission, &shares);
    let t = Instant::now();
    let gathered = match &h.final_gather {
        Some(fg) if !stats.cancelled => final_gather::gather(
            fg,
            &tree,
            mesh,
            &links,
            &offsets,
            &node_b,
            &emission_b,
            sources,
            &shares,
            &refiner.visibility,
            progress,
        ),
        _ => None,
    };
    ff_time += t.elapsed();
    let direct_irradiance = match gathered {
        Some(g) => {
            radiosity = g.radiosity;
            irradiance = g.irradiance;
            stats.rays += g.rays;
            hstats.gathered_pairs = g.pairs;
            g.direct_irradiance
        }
        // Direct light: the same links gathering emission alone.
        None => sweep(&tree, mesh, &links, &offsets, &emission_b, sources, &shares, |_| true).1,
    };

    hstats.nodes = tree.nodes.len() as u64;
    hstats.links = links.len() as u64;
    hstats.bytes =
        (tree.heap_bytes() + links.capacity() * LINK_BYTES + offsets.capacity() * 4 + shares.capacity() * 8) as u64;
    stats.form_factor_time = ff_time;
    stats.solve_time = start.elapsed().saturating_sub(ff_time);
    stats.form_factor_bytes = hstats.bytes;
    stats.hierarchy = Some(hstats);
    let solution = Solution {
        ambient: ambient_term(mesh, &change),
        radiosity,
        irradiance,
        direct_irradiance,
        light_power: sources.light_power,
        unshot: change,
        stats,
    };
    (solution, links)
}

/// Area-weighted mean of a per-element quantity over every node (children after parents, so a
/// reverse pass sees children first).
fn pull<T>(tree: &Tree, element_b: &[T]) -> Vec<T>
where
    T: Copy + Default + std::ops::Add<Output = T> + std::ops::Mul<f32, Output = T> + std::ops::Div<f32, Output = T>,
{
    let mut b = vec![T::default(); tree.nodes.len()];
    for i in (0..tree.nodes.len()).rev() {
        let node = &tree.nodes[i];
        b[i] = match node.children() {
            None => element_b[tree.leaf_elements[node.first as usize].0 as usize],
            Some([c0, c1]) => {
                let (n0, n1) = (tree.node(c0), tree.node(c1));
                (b[c0.0 as usize] * n0.area + b[c1.0 as usize] * n1.area) / node.area
            }
        };
    }
    b
}

/// Bin 0's distance of the reach profiles, m: half the mean diagonal of the leaves, so the
/// smallest parents (two elements) use the bin at about one element's size.
fn reach_base_distance(tree: &Tree) -> f32 {
    let leaves = tree.element_leaf.len().max(1);
    let sum: f64 = tree
        .element_leaf
        .iter()
        .map(|&l| {
            let node = tree.node(l);
            (node.hi - node.lo).length() as f64
        })
        .sum();
    (0.5 * sum / leaves as f64).max(f64::from(f32::MIN_POSITIVE)) as f32
}

/// The profile bin of node `node`'s scale: its diagonal, as d0·2^k rounded down.
fn scale_bin(node: &tree::Node, d0: f32) -> usize {
    let ratio = (node.hi - node.lo).length() / d0;
    (ratio.max(1.0).log2().floor() as usize).min(REACH_BINS - 1)
}

/// Per node, its area-weighted reach at its parent's scale (1 for the root): the weight push and
/// pull give a child.
///
/// Light reaches a node through its own links from sources mostly at least about the node's size
/// away (the oracle splits pairs closer than their size, or weighs them [`NEAR_WEIGHT`] times
/// more where both have outlines, see [`link::estimate`]), so an occluder
/// nearer than that shadows the node's parts from all of them at once, and light from that
/// occluder itself comes through finer links. Sharing coarse light by children's reach at the
/// parent's size puts it where it can arrive; pulling B with the same weights sends a node's
/// light mostly from the parts that see far, as the sampled transfer assumes. (Reach at distance
/// 0, the part of the hemisphere not facing back faces, is the open fraction this replaced.)
fn reach_of_children(tree: &Tree, profiles: &[ReachProfile], d0: f32) -> Vec<f32> {
    let mut reach = vec![1.0f32; tree.nodes.len()];
    let bins: Vec<usize> = tree.nodes.iter().map(|node| scale_bin(node, d0)).collect();
    for k in 0..REACH_BINS {
        let at_k: Vec<f32> = profiles.iter().map(|p| p[k]).collect();
        let node_reach = pull(tree, &at_k);
        for (node, &bin) in tree.nodes.iter().zip(&bins) {
            if let Some([c0, c1]) = node.children()
                && bin == k
            {
                reach[c0.0 as usize] = node_reach[c0.0 as usize];
                reach[c1.0 as usize] = node_reach[c1.0 as usize];
            }
        }
    }
    reach
}

/// Per node, what each of its two children gets of the radiosity the node gathered (per unit
/// area, so area-weighted they keep the mean): the child's `reach` over the node's
/// (area-weighted), or 1 where neither child reaches; [1, 1] for leaves, which have none.
fn child_shares(tree: &Tree, reach: &[f32]) -> Vec<[f32; 2]> {
    tree.nodes
        .iter()
        .map(|node| {
            let Some([c0, c1]) = node.children() else {
                return [1.0, 1.0];
            };
            let (r0, r1) = (reach[c0.0 as usize], reach[c1.0 as usize]);
            let reached = tree.node(c0).area * r0 + tree.node(c1).area * r1;
            if reached > 0.0 {
                [r0 * node.area / reached, r1 * node.area / reached]
            } else {
                [1.0, 1.0]
            }
        })
        .collect()
}

/// Radiosity of every node: its children's mean weighted by area × reach (the adjoint of the
/// push's [`child_shares`]: what a node sends is what the push would give back), W/m².
fn pull_reached(tree: &Tree, element_b: &[Rgb], shares: &[[f32; 2]]) -> Vec<Rgb> {
    let mut b = vec![Rgb::ZERO; tree.nodes.len()];
    for i in (0..tree.nodes.len()).rev() {
        let node = &tree.nodes[i];
        b[i] = match node.children() {
            Some([c0, c1]) => {
                let [s0, s1] = shares[i];
                let (a0, a1) = (tree.node(c0).area, tree.node(c1).area);
                (b[c0.0 as usize] * (a0 * s0) + b[c1.0 as usize] * (a1 * s1)) / node.area
            }
            None => element_b[tree.leaf_elements[node.first as usize].0 as usize],
        };
    }
    b
}

/// The node radiosities a check judges links by: B where the iteration is heading, the last
/// sweep's growth `b − previous` continued as a geometric series of ratio `bounce_ratio` (each
/// bounce returns about the mean reflectance of the light before it, in a closed scene),
/// B + max(ΔB, 0)·r/(1 − r). Judged by B so far, links from surfaces still brightening were kept
/// at one check and split at the next, their rays cast for nothing (10k office: 8–17 % fewer
/// rays, error 4.04 → 3.83 % at ε 0.1).
fn converged_estimate(b: &[Rgb], previous: &[Rgb], bounce_ratio: f32) -> Vec<Rgb> {
    let r = bounce_ratio.clamp(0.0, 0.9);
    let ahead = r / (1.0 - r);
    b.iter()
        .zip(previous)
        .map(|(b, p)| *b + (*b - *p).max(Rgb::ZERO) * ahead)
        .collect()
}

/// Which side of a link `r ← s` being split to split: the receiver, or the source. The larger
/// by area (Hanrahan et al.), of those that may be split; but a pair `forced` to split (a side
/// without an exact outline within its size of the other, see [`link::estimate`]) whose other
/// side has an outline splits the side without one while it has at most
/// [`OUTLINED_FIRST_PARTS`] outlined parts ([`Tree::outlined_parts`]). A box's cluster next to a
/// floor then becomes its faces in a few splits, and each face–floor pair is judged by B·F
/// (weighed as near) instead of the floor being split down to the box's size against the
/// whole cluster.
fn split_receiver(tree: &Tree, r: NodeId, s: NodeId, forced: bool, r_splittable: bool, s_splittable: bool) -> bool {
    if forced {
        let few = |n: NodeId| tree.outlined_parts[n.0 as usize] <= OUTLINED_FIRST_PARTS;
        match (tree.has_exact_outline(r), tree.has_exact_outline(s)) {
            (false, true) if r_splittable && few(r) => return true,
            (true, false) if s_splittable && few(s) => return false,
            _ => {}
        }
    }
    r_splittable && (!s_splittable || tree.node(r).area >= tree.node(s).area)
}

/// Most outlined parts of a side split first in a forced pair ([`split_receiver`]). Beyond it
/// (a tessellated mug, a rock of twenty triangles under a fine mesh) each part would link to
/// the other side on its own. Means of three seeds, 4 rays, ε 0.3 / 0.1, against the full
/// matrices: 10k office 2.94 / 1.78 → 2.84 / 1.66 % with −29 % / −13 % links at the same time
/// or less; Cornell box (four seeds) 2.13 / 1.18 → 1.66 / 1.01 % for +17 % time; the mug in a
/// box and a field of 250 rocks move along their error–time curves. 16: office 2.91 / 1.71 %;
/// 64: 2.82 / 1.64 %, the mug +40 % links; unlimited: the rock field's links double.
const OUTLINED_FIRST_PARTS: u32 = 32;

/// Whether iteration `iteration` (from 0) re-checks the links: the first five, then powers of
/// two, and whenever the previous sweep changed B by less than the tolerance (until such a check
/// splits under [`LAST_CHECK_SPLITS`] of the links). Between checks a sweep alone moves light:
/// B grows geometrically toward convergence, so checking every iteration re-cast links a little
/// more important each time and re-scanned every link for a handful of splits.
fn refine_due(iteration: usize, settled: bool) -> bool {
    settled || iteration < 5 || iteration.is_power_of_two()
}

/// Merges two lists sorted by (receiver, source), keys distinct, into one sorted list, in place
/// in `a` from the back (no second copy of the links).
fn merge(mut a: Vec<Link>, b: Vec<Link>) -> Vec<Link> {
    let key = |l: &Link| (l.receiver, l.source);
    let (mut i, mut j) = (a.len(), b.len());
    a.reserve_exact(b.len());
    a.extend_from_slice(&b);
    let mut k = a.len();
    while j > 0 {
        k -= 1;
        if i > 0 && key(&a[i - 1]) > key(&b[j - 1]) {
            a[k] = a[i - 1];
            i -= 1;
        } else {
            a[k] = b[j - 1];
            j -= 1;
        }
    }
    a
}

/// Start of each receiver's run of links (links sorted by receiver), length nodes + 1.
fn receiver_offsets(links: &[Link], nodes: usize) -> Vec<u32> {
    let mut offsets = vec![0u32; nodes + 1];
    for l in links {
        offsets[l.receiver.0 as usize + 1] += 1;
    }
    for i in 0..nodes {
        offsets[i + 1] += offsets[i];
    }
    offsets
}

/// One Jacobi iteration over the hierarchy (over the links `include` accepts, by index): gather
/// H at every node from its links with the nodes' radiosities `node_b`, push H down to the
/// leaves, and return per element the new B = E + ρ(H + H_light) and that irradiance. A node's
/// own links give each child what their samples in that child carried ([`Link::first_part`]);
/// what a node inherited from above is shared between its children by their `shares`
/// ([`child_shares`]). Both keep the area-weighted mean, i.e. the power, but put less where a
/// part of the node is hidden.
#[allow(clippy::too_many_arguments)]
fn sweep(
    tree: &Tree,
    mesh: &Mesh,
    links: &[Link],
    offsets: &[u32],
    node_b: &[Rgb],
    sources: &Sources,
    shares: &[[f32; 2]],
    include: impl Fn(usize) -> bool + Sync,
) -> (Vec<Rgb>, Vec<Rgb>) {
    let gathered: Vec<(Rgb, Rgb)> = (0..tree.nodes.len())
        .into_par_iter()
        .with_min_len(1024)
        .map(|r| {
            let (mut h, mut first) = (Rgb::ZERO, Rgb::ZERO);
            let run = offsets[r] as usize..offsets[r + 1] as usize;
            for (i, l) in run.clone().zip(&links[run]) {
                if !include(i) {
                    continue;
                }
                let b = node_b[l.source.0 as usize];
                h += b * l.transfer;
                first += b * l.first_part;
            }
            (h, first)
        })
        .collect();
    // Push: parents come first, so each node's total is what it inherited plus its own links'.
    let mut down = vec![Rgb::ZERO; tree.nodes.len()];
    for i in 0..tree.nodes.len() {
        let (h, first) = gathered[i];
        let node = &tree.nodes[i];
        match node.children() {
            None => down[i] += h,
            Some([c0, c1]) => {
                let inherited = down[i];
                let [s0, s1] = shares[i];
                // The node's own links already resolved their transfer per child.
                let (a0, a1) = (tree.node(c0).area, tree.node(c1).area);
                down[c0.0 as usize] += inherited * s0 + first * (node.area / a0);
                down[c1.0 as usize] += inherited * s1 + (h - first) * (node.area / a1);
            }
        }
    }
    let n = mesh.elements.len();
    let mut b = vec![Rgb::ZERO; n];
    let mut irradiance = vec![Rgb::ZERO; n];
    b.par_iter_mut()
        .zip(irradiance.par_iter_mut())
        .enumerate()
        .with_min_len(1024)
        .for_each(|(e, (b, h))| {
            let element = &mesh.elements[e];
            *h = down[tree.element_leaf[e].0 as usize] + sources.light_irradiance[e];
            *b = element.emission + element.reflectance * *h;
        });
    (b, irradiance)
}

/// What one refinement pass produced.
struct Refined {
    /// Sorted by (receiver, source).
    links: Vec<Link>,
    splits: u64,
    rays: u64,
    /// The caller cancelled: links left were accepted unrefined.
    interrupted: bool,
}

/// The oracle and the kernels, over one tree.
struct Refiner<'a> {
    tree: &'a Tree,
    mesh: &'a Mesh,
    visibility: Visibility<'a>,
    /// The same kernel on an independent random stream, for transfers of links whose own rays
    /// decided that they are kept.
    independent: Visibility<'a>,
    /// ε times the mean initial radiosity, W/m².
    threshold: f32,
    min_area: f32,
    max_rays: u32,
    /// Geometric tolerance of the facing tests, m.
    tol: f32,
}

/// What the oracle decides for one link (with the rays it cast).
enum Outcome {
    Keep(Link, u64),
    Split([Option<Link>; 4], u64),
}

impl Outcome {
    fn with_rays(self, more: u64) -> Outcome {
        match self {
            Outcome::Keep(l, r) => Outcome::Keep(l, r + more),
            Outcome::Split(c, r) => Outcome::Split(c, r + more),
        }
    }
}

impl Refiner<'_> {
    fn splittable(&self, n: NodeId) -> bool {
        let node = self.tree.node(n);
        !node.is_leaf() && node.area > self.min_area
    }

    /// Whether a pass that is not stopping may split the link `r ← s`.
    fn may_split(&self, r: NodeId, s: NodeId, stop: bool) -> bool {
        !stop && (self.splittable(r) || self.splittable(s))
    }

    /// The importance of a link: its bound on carried radiosity over the threshold.
    /// A partially visible link weighs [`PARTIAL_WEIGHT`] times more. A pair closer than its
    /// size (infinite bound: no sampled transfer is reliable there, see [`link::estimate`]) is
    /// infinitely important even from a source still dark, where 0·∞ would have kept it (a
    /// small closed box whose lamp sat in such a cluster stayed black).
    fn importance(&self, l: &Link, node_b: &[Rgb]) -> f32 {
        if l.bound.is_infinite() {
            return f32::INFINITY;
        }
        let rho = self.tree.node(l.receiver).rho_max;
        let weight = if l.partial { PARTIAL_WEIGHT } else { 1.0 } * if l.near { NEAR_WEIGHT } else { 1.0 };
        weight * rho * node_b[l.source.0 as usize].max_element() * l.bound / self.threshold.max(f32::MIN_POSITIVE)
    }

    /// A candidate link with its estimate, or `None` if no energy can pass. `node_b` and `stop`
    /// are the refinement pass's: a candidate that [`Refiner::decide`] will split whatever its
    /// exact bound skips the exact factors.
    fn candidate(&self, r: NodeId, s: NodeId, node_b: &[Rgb], stop: bool, scratch: &mut Vec<Vec3>) -> Option<Link> {
        // decide splits a new (not partial) link when ρ_r·B_s·bound > threshold; 0.1 % above
        // that, rounding cannot make it keep one.
        let carried = self.tree.node(r).rho_max * node_b[s.0 as usize].max_element();
        let split_above = if self.may_split(r, s, stop) && carried > 0.0 {
            1.001 * self.threshold.max(f32::MIN_POSITIVE) / carried
        } else {
            f32::INFINITY
        };
        estimate(self.tree, self.mesh, r, s, scratch, self.tol, split_above).map(
            |Estimate {
                 form_factor,
                 bound,
                 near,
             }| Link {
                receiver: r,
                source: s,
                transfer: form_factor,
                first_part: 0.0,
                bound,
                rays: 0,
                partial: false,
                near,
            },
        )
    }

    fn decide(&self, l: &Link, node_b: &[Rgb], stop: bool, scratch: &mut Vec<Vec3>) -> Outcome {
        let q = self.importance(l, node_b);
        let (r, s) = (l.receiver, l.source);
        let self_link = r == s;
        if (self_link || q > 1.0) && self.may_split(r, s, stop) {
            let mut out = [None; 4];
            let tree = self.tree;
            if self_link {
                let [a, b] = tree.node(r).children().expect("a cluster has children");
                for (k, (x, y)) in [(a, a), (a, b), (b, a), (b, b)].into_iter().enumerate() {
                    out[k] = self.candidate(x, y, node_b, stop, scratch);
                }
            } else {
                let forced = l.bound.is_infinite();
                let split_receiver = split_receiver(tree, r, s, forced, self.splittable(r), self.splittable(s));
                let [a, b] = if split_receiver { tree.node(r) } else { tree.node(s) }
                    .children()
                    .expect("splittable nodes have children");
                for (k, c) in [a, b].into_iter().enumerate() {
                    out[k] = if split_receiver {
                        self.candidate(c, s, node_b, stop, scratch)
                    } else {
                        self.candidate(r, c, node_b, stop, scratch)
                    };
                }
            }
            return Outcome::Split(out, 0);
        }
        if self_link {
            // A cluster's self-link that may not be split carries nothing we can estimate.
            return Outcome::Split([None; 4], 0);
        }
        let want = rays_for(q, self.max_rays);
        if l.rays as u32 >= want {
            return Outcome::Keep(*l, 0);
        }
        // New, or more important than when its visibility was estimated: (re)cast.
        let (transfer, mut rays, partial, first_part) =
            self.visibility.transfer(self.tree, self.mesh, r, s, want, scratch);
        let mut link = Link {
            transfer,
            first_part,
            rays: want as u16,
            partial,
            ..*l
        };
        let may_split = self.may_split(r, s, stop);
        if partial && may_split && self.importance(&link, node_b) > 1.0 {
            // It straddles a shadow: refine it now rather than next iteration.
            return self.decide(&link, node_b, stop, scratch).with_rays(rays);
        }
        let decided = Link { partial: true, ..link };
        if may_split && want >= 2 && self.importance(&decided, node_b) > 1.0 {
            // Its rays decided to keep it: only all-visible or all-blocked samples survive, which
            // biases kept transfers toward 0 or full visibility (toward 0 in a cluttered room,
            // where most far links are mostly blocked). The transfer comes from independent rays.
            let (independent, more, _, first_part) =
                self.independent.transfer(self.tree, self.mesh, r, s, want, scratch);
            link.transfer = independent;
            link.first_part = first_part;
            rays += more;
        }
        Outcome::Keep(link, rays)
    }

    /// Re-checks every link against the oracle with the current node radiosities, splitting
    /// recursively (breadth first, each level in parallel) until every link is accepted.
    /// If `progress` cancels, the rest is accepted unrefined (new links still get visibility).
    fn refine(&self, links: Vec<Link>, node_b: &[Rgb], progress: &dyn Progress) -> Refined {
        // Links kept in the first pass stay in input order (sorted); only the new ones are sorted,
        // then merged (sorting all links every iteration was 14 % of the solve).
        let mut kept: Vec<Link> = Vec::with_capacity(links.len());
        let mut accepted: Vec<Link> = Vec::new();
        let (mut splits, mut rays) = (0u64, 0u64);
        let mut frontier = links;
        let mut stop = false;
        let mut first = true;
        while !frontier.is_empty() {
            stop = stop || progress.cancelled();
            let mut next = Vec::new();
            for batch in frontier.chunks(BATCH) {
                // Per chunk, its kept links and its splits' candidates, in order (one small
                // vector per chunk, not an outcome with room for four candidates per link).
                let parts: Vec<(Vec<Link>, Vec<Link>, u64, u64)> = batch
                    .par_chunks(CHUNK)
                    .map_init(Vec::new, |scratch, chunk| {
                        let (mut keep, mut split) = (Vec::with_capacity(chunk.len()), Vec::new());
                        let (mut splits, mut rays) = (0u64, 0u64);
                        for l in chunk {
                            match self.decide(l, node_b, stop, scratch) {
                                Outcome::Keep(l, r) => {
                                    keep.push(l);
                                    rays += r;
                                }
                                Outcome::Split(children, r) => {
                                    splits += 1;
                                    rays += r;
                                    split.extend(children.into_iter().flatten());
                                }
                            }
                        }
                        (keep, split, splits, rays)
                    })
                    .collect();
                for (keep, split, s, r) in parts {
                    if first { &mut kept } else { &mut accepted }.extend_from_slice(&keep);
                    next.extend_from_slice(&split);
                    splits += s;
                    rays += r;
                }
            }
            frontier = next;
            first = false;
        }
        accepted.par_sort_unstable_by_key(|l| (l.receiver, l.source));
        let mut accepted = merge(kept, accepted);
        accepted.shrink_to_fit();
        Refined {
            links: accepted,
            splits,
            rays,
            interrupted: stop,
        }
    }
}

#[cfg(test)]
mod tests;
