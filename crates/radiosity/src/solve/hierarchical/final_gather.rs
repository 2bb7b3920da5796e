//! Final gather (Lischinski, Tampieri & Greenberg 1993, §5; Smits, Arvo & Greenberg 1994, §6):
//! one last bounce evaluated at element resolution from the converged hierarchy.
//!
//! A link into a coarse receiver carries one transfer for all of the receiver's elements, and
//! the push shares it out by area and reach. Inside such a receiver the true irradiance still
//! varies: with the factor to the source, and with shadows that the link's few rays did not
//! resolve (a floor under a desk, the ceiling above a hanging panel). Its few rays are also
//! shared by every element below, so their noise is one error over a whole area, and a link
//! whose rays all happened to be blocked carries nothing at all. The gather re-evaluates the
//! links above each element as element-to-node pairs from the element's centre (the full
//! matrix's receiving point), each with its own shadow rays, and keeps each source's converged
//! radiosity:
//!
//! H_e = H_light,e + Σ_{links r ← s, r = e} T·B_s + Σ_{links r ← s, r ⊋ e} F(e → s)·V·B_s.
//!
//! What is left of the hierarchy's error is on the source side (a coarse source sends its mean
//! radiosity), attenuated by one reflection. Pairs cost elements × the links above each, which
//! grows with the tree's depth; past a budget of pairs per link (so the gather stays a fixed
//! multiple of the solve) the links whose unoccluded irradiance is smallest are pushed as in
//! the sweep instead.

use glam::Vec3;
use rand::Rng;
use rayon::prelude::*;

use super::link::{Link, Visibility, far_factor, sample_point, sampled_factor};
use super::tree::{NodeId, Tree};
use super::{Sources, sweep};
use crate::color::Rgb;
use crate::form_factor::ray_cast;
use crate::geometry;
use crate::mesh::{ElementId, Mesh};
use crate::solve::Progress;

/// Settings of the final gather.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FinalGather {
    /// Most element–link pairs evaluated, per link of the hierarchy (the gather's work is then a
    /// fixed multiple of the solve's whatever the tree's depth); the links that may carry the
    /// least irradiance are pushed beyond it.
    pub pairs_per_link: f32,
    /// Shadow rays per pair whose source has an exact outline and is near enough for Lambert's
    /// integral, stratified over the part of the source above the element's horizon (rounded to
    /// a square: 4 is 2 × 2). Each ray weighs its point by the kernel over the kernel's sum, so
    /// one ray gives the visible fraction of the source's *area*: near a shadow, where the
    /// kernel varies across the source, that is biased (dark beside an occluder by 8 % of the
    /// pair's factor on average in the test room), and the bias falls as 1/rays. Far pairs
    /// (the point formula) take one ray: their kernel is about constant over the source.
    pub pair_rays: u32,
    /// Sample points (and shadow rays) per pair whose source has no exact outline (a cluster):
    /// its factor is sampled, not integrated.
    pub cluster_samples: u32,
}

impl Default for FinalGather {
    fn default() -> Self {
        FinalGather {
            pairs_per_link: 6.0,
            pair_rays: 4,
            cluster_samples: 2,
        }
    }
}

/// The gathered solution per element.
pub struct Gathered {
    /// B = E + ρH, W/m².
    pub radiosity: Vec<Rgb>,
    /// H, W/m².
    pub irradiance: Vec<Rgb>,
    /// The part of H from emission alone (the same factors gathering E), W/m².
    pub direct_irradiance: Vec<Rgb>,
    /// Shadow rays cast.
    pub rays: u64,
    /// Element–link pairs evaluated.
    pub pairs: u64,
}

/// Elements per cancellation check.
const CHUNK: usize = 4096;

/// Gathers every element from the links above it (`links` sorted by receiver, `offsets` their
/// runs per node), with `node_b` and `node_e` the nodes' radiosity and emission as the sweep
/// sends them, `sources` the point lights' first shot and `shares` the push's. `None` if
/// `progress` cancelled: the caller keeps the hierarchy's own solution.
#[allow(clippy::too_many_arguments)]
pub fn gather(
    settings: &FinalGather,
    tree: &Tree,
    mesh: &Mesh,
    links: &[Link],
    offsets: &[u32],
    node_b: &[Rgb],
    node_e: &[Rgb],
    sources: &Sources,
    shares: &[[f32; 2]],
    visibility: &Visibility,
    progress: &dyn Progress,
) -> Option<Gathered> {
    let n = mesh.elements.len();
    let gathered = select(tree, links, node_b, settings.pairs_per_link as f64 * links.len() as f64);
    // The rest of the coarse links, pushed as in the sweep (with light from point sources).
    let coarse_pushed = |i: usize| !gathered[i] && !tree.node(links[i].receiver).is_leaf();
    let (_, pushed) = sweep(tree, mesh, links, offsets, node_b, sources, shares, coarse_pushed);
    let (_, pushed_direct) = sweep(tree, mesh, links, offsets, node_e, sources, shares, coarse_pushed);

    // In leaf order: neighbouring elements share the links above them.
    let mut per_leaf: Vec<(Rgb, Rgb, u64, u64)> = Vec::with_capacity(n);
    for start in (0..n).step_by(CHUNK) {
        if progress.cancelled() {
            return None;
        }
        progress.stage("final gather", start as f32 / n as f32);
        let chunk: Vec<(Rgb, Rgb, u64, u64)> = (start..(start + CHUNK).min(n))
            .into_par_iter()
            .with_min_len(64)
            .map_init(Vec::new, |scratch, position| {
                let e = tree.leaf_elements[position];
                let (mut h, mut direct, mut rays, mut pairs) = (Rgb::ZERO, Rgb::ZERO, 0u64, 0u64);
                for_links_above(tree, offsets, position as u32, |i, own| {
                    let l = &links[i];
                    let f = if own {
                        l.transfer
                    } else if gathered[i] {
                        let (f, r) = pair_transfer(settings, visibility, tree, mesh, e, l.source, scratch);
                        rays += r;
                        pairs += 1;
                        f
                    } else {
                        return;
                    };
                    h += node_b[l.source.0 as usize] * f;
                    direct += node_e[l.source.0 as usize] * f;
                });
                (h, direct, rays, pairs)
            })
            .collect();
        per_leaf.extend(chunk);
    }
    let mut out = Gathered {
        radiosity: vec![Rgb::ZERO; n],
        irradiance: vec![Rgb::ZERO; n],
        direct_irradiance: vec![Rgb::ZERO; n],
        rays: 0,
        pairs: 0,
    };
    for (&e, (h, direct, rays, pairs)) in tree.leaf_elements.iter().zip(per_leaf) {
        let e = e.0 as usize;
        let element = &mesh.elements[e];
        let h = h + pushed[e];
        out.radiosity[e] = element.emission + element.reflectance * h;
        out.irradiance[e] = h;
        out.direct_irradiance[e] = direct + pushed_direct[e];
        out.rays += rays;
        out.pairs += pairs;
    }
    Some(out)
}

/// Per link (by index), whether it is gathered: every link into a coarse receiver, by
/// decreasing unoccluded irradiance B_s·F_rs, while the receivers' elements sum to at most
/// `budget` pairs. Ranked by the unoccluded factor, not the transfer: a link whose few rays
/// were all blocked by chance carries nothing, and the gather is what finds its light.
pub(crate) fn select(tree: &Tree, links: &[Link], node_b: &[Rgb], budget: f64) -> Vec<bool> {
    let mut coarse: Vec<(f32, u32, u32)> = links
        .iter()
        .enumerate()
        .filter(|(_, l)| !tree.node(l.receiver).is_leaf())
        .map(|(i, l)| {
            let (nr, ns) = (tree.node(l.receiver), tree.node(l.source));
            // The bound is max(F_rs, F_sr), and F_rs = F_sr·A_s/A_r.
            let unoccluded = l.bound * (ns.area / nr.area).min(1.0);
            (
                node_b[l.source.0 as usize].max_element() * unoccluded,
                nr.end - nr.first,
                i as u32,
            )
        })
        .collect();
    coarse.par_sort_unstable_by(|a, b| b.0.total_cmp(&a.0).then(a.2.cmp(&b.2)));
    let mut gathered = vec![false; links.len()];
    let mut spent = 0.0f64;
    for (_, elements, i) in coarse {
        if spent + elements as f64 > budget {
            break;
        }
        spent += elements as f64;
        gathered[i as usize] = true;
    }
    gathered
}

/// Calls `visit(link, own)` for every link (by index) whose receiver contains the leaf at
/// `position` in leaf order, root first; `own` for the leaf's own links.
fn for_links_above(tree: &Tree, offsets: &[u32], position: u32, mut visit: impl FnMut(usize, bool)) {
    let mut node = NodeId(0);
    loop {
        let children = tree.node(node).children();
        for i in offsets[node.0 as usize] as usize..offsets[node.0 as usize + 1] as usize {
            visit(i, children.is_none());
        }
        match children {
            None => return,
            Some([c0, c1]) => node = if position < tree.node(c0).end { c0 } else { c1 },
        }
    }
}

/// F(e → s) with visibility, from element `e`'s centre, and the rays cast. Deterministic per
/// (seed, e, s).
///
/// - A source with an exact outline (an element, or a planar node tiling a convex polygon):
///   Lambert's factor of the outline times the visible share of [`FinalGather::pair_rays`]
///   stratified rays (the full matrix's kernel), or the point formula A_s·cos·cos/(π r²) when
///   it is far (`FAR` source diagonals squared) and wholly above the horizon, times one shadow
///   ray to a random point of the source.
/// - Otherwise (a cluster): `cluster_samples` stratified points y of the source's elements,
///   each A_s·cos·cos/(π r² + A_y) times its shadow ray, averaged.
pub fn pair_transfer(
    settings: &FinalGather,
    visibility: &Visibility,
    tree: &Tree,
    mesh: &Mesh,
    e: ElementId,
    s: NodeId,
    scratch: &mut Vec<Vec3>,
) -> (f32, u64) {
    let receiver = &mesh.elements[e.0 as usize];
    let (x, nx) = (receiver.center, receiver.normal);
    let ns = tree.node(s);
    let mut rng = ray_cast::pair_rng(visibility.seed, 5, e.0 as u64, s.0 as u64);
    if let Some(outline) = tree.exact_outline(mesh, s) {
        let polygon = &*outline;
        if (x - polygon[0]).dot(ns.normal) <= 0.0 {
            return (0.0, 0);
        }
        if let Some(f) = far_factor(x, nx, ns, polygon) {
            let y = geometry::sample_cell(polygon, rng.random(), rng.random());
            let seen = visibility.unblocked(x + nx * visibility.epsilon, y + ns.normal * visibility.epsilon);
            return (if seen { f } else { 0.0 }, 1);
        }
        let source = ray_cast::Source {
            caster: visibility.caster,
            strata: ray_cast::strata_for(settings.pair_rays),
            epsilon: visibility.epsilon,
            adaptive: false,
        };
        return source.point_to_polygon(x, nx, polygon, ns.normal, &mut rng, scratch);
    }
    let k = settings.cluster_samples.max(1);
    let shift: f32 = rng.random();
    let (mut sum, mut rays) = (0.0f32, 0u64);
    for j in 0..k {
        let u = ((j as f32 + shift) / k as f32).min(1.0 - f32::EPSILON);
        let (y, ny, area_y) = sample_point(tree, mesh, s, u, &mut rng);
        let Some(f) = sampled_factor(x, nx, y, ny, ns.area, area_y) else {
            continue;
        };
        rays += 1;
        if visibility.unblocked(x + nx * visibility.epsilon, y + ny * visibility.epsilon) {
            sum += f;
        }
    }
    (sum / k as f32, rays)
}
