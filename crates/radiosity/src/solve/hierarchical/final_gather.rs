//! Final gather (Lischinski, Tampieri & Greenberg 1993, §5; Smits, Arvo & Greenberg 1994, §6):
//! one last bounce evaluated at element resolution from the converged hierarchy.
//!
//! A link into a coarse receiver carries one transfer for all of the receiver's elements, and
//! the push shares it out by area and reach. Inside such a receiver the true irradiance still
//! varies: with the factor to the source, and with shadows that the link's few rays did not
//! resolve (a floor under a desk, the ceiling above a hanging panel). Its few rays are also
//! shared by every element below, so their noise is one error over a whole area. The gather
//! re-evaluates every link above each element as an element-to-node pair from the element's
//! centre (the full matrix's receiving point) with its own shadow ray, and keeps each
//! source's converged radiosity:
//!
//! H_e = H_light,e + Σ_{links r ← s, r = e} T·B_s + Σ_{links r ← s, r ⊋ e} F(e → s)·V·B_s.
//!
//! What is left of the hierarchy's error is on the source side (a coarse source's radiosity is
//! its mean), attenuated by one reflection. Cost: one pair per element and link above it, which
//! grows as elements × depth.

use glam::Vec3;
use rand::Rng;
use rayon::prelude::*;

use super::link::{FAR, Link, Visibility};
use super::tree::{NodeId, Tree};
use crate::color::Rgb;
use crate::form_factor::ray_cast;
use crate::geometry;
use crate::mesh::{ElementId, Mesh};
use crate::solve::Progress;

/// Settings of the final gather.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FinalGather {
    /// Sample points (and shadow rays) per pair whose source has no exact outline (a cluster):
    /// its factor is sampled, not integrated.
    pub cluster_samples: u32,
    /// Links of less importance (bound on carried radiosity over the refinement threshold) are
    /// pushed as in the sweep instead of gathered per element.
    pub min_importance: f32,
}

impl Default for FinalGather {
    fn default() -> Self {
        FinalGather {
            cluster_samples: 2,
            min_importance: 0.1,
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
    pub rays: u64,
}

/// Elements per cancellation check.
const CHUNK: usize = 4096;

/// Gathers every element from the links above it (`links` sorted by receiver, `offsets` their
/// runs per node), with `node_b` and `node_e` the nodes' radiosity and emission (pulled as the
/// sweep sends them) and `light_irradiance` the point lights' first shot per element. `None`
/// if `progress` cancelled: the caller keeps the hierarchy's own solution.
#[allow(clippy::too_many_arguments)]
pub fn gather(
    settings: &FinalGather,
    tree: &Tree,
    mesh: &Mesh,
    links: &[Link],
    offsets: &[u32],
    node_b: &[Rgb],
    node_e: &[Rgb],
    light_irradiance: &[Rgb],
    visibility: &Visibility,
    shares: &[[f32; 2]],
    importance: impl Fn(&Link) -> f32 + Sync,
    progress: &dyn Progress,
) -> Option<Gathered> {
    let n = mesh.elements.len();
    let pushed_links: Vec<Link> = links
        .iter()
        .filter(|l| !tree.node(l.receiver).is_leaf() && importance(l) < settings.min_importance)
        .copied()
        .collect();
    let pushed_offsets = super::receiver_offsets(&pushed_links, tree.nodes.len());
    let dark = super::Sources::none(n);
    let (_, pushed) = super::sweep(tree, mesh, &pushed_links, &pushed_offsets, node_b, &dark, shares);
    let (_, pushed_direct) = super::sweep(tree, mesh, &pushed_links, &pushed_offsets, node_e, &dark, shares);
    let mut per_element: Vec<(Rgb, Rgb, u64)> = Vec::with_capacity(n);
    for start in (0..n).step_by(CHUNK) {
        if progress.cancelled() {
            return None;
        }
        let chunk: Vec<(Rgb, Rgb, u64)> = (start..(start + CHUNK).min(n))
            .into_par_iter()
            .with_min_len(64)
            .map_init(Vec::new, |scratch, e| {
                let mut h = (Rgb::ZERO, Rgb::ZERO, 0u64);
                for_links_above(tree, links, offsets, ElementId(e as u32), |l, own| {
                    if !own && importance(l) < settings.min_importance {
                        return;
                    }
                    let (f, rays) = if own {
                        (l.transfer, 0)
                    } else {
                        pair_transfer(settings, visibility, tree, mesh, ElementId(e as u32), l.source, scratch)
                    };
                    h.0 += node_b[l.source.0 as usize] * f;
                    h.1 += node_e[l.source.0 as usize] * f;
                    h.2 += rays;
                });
                h
            })
            .collect();
        per_element.extend(chunk);
    }
    let mut out = Gathered {
        radiosity: Vec::with_capacity(n),
        irradiance: Vec::with_capacity(n),
        direct_irradiance: Vec::with_capacity(n),
        rays: 0,
    };
    for (e, ((element, (h, direct, rays)), light)) in mesh.elements.iter().zip(per_element).zip(light_irradiance).enumerate() {
        let h = h + *light + pushed[e];
        let direct = direct + pushed_direct[e];
        out.radiosity.push(element.emission + element.reflectance * h);
        out.irradiance.push(h);
        out.direct_irradiance.push(direct + *light);
        out.rays += rays;
    }
    Some(out)
}

/// Calls `visit(link, own)` for every link whose receiver contains element `e`, root first;
/// `own` for the links of `e`'s leaf itself.
fn for_links_above(tree: &Tree, links: &[Link], offsets: &[u32], e: ElementId, mut visit: impl FnMut(&Link, bool)) {
    let leaf = tree.element_leaf[e.0 as usize];
    let position = tree.node(leaf).first;
    let mut node = NodeId(0);
    loop {
        let run = &links[offsets[node.0 as usize] as usize..offsets[node.0 as usize + 1] as usize];
        let children = tree.node(node).children();
        for l in run {
            visit(l, children.is_none());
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
///   Lambert's factor of the outline, or the point formula A_s·cos·cos/(π r²) when it is far
///   (beyond `FAR` source diagonals squared) and wholly above the horizon, times one shadow ray
///   to a random point of the source (of its part above the horizon when near).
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
    let source_element;
    let outline: Option<&[Vec3]> = match tree.leaf_element(s) {
        Some(es) => {
            source_element = mesh.element_polygon(&mesh.elements[es.0 as usize]);
            Some(source_element.as_slice())
        }
        None => tree.outline(s),
    };
    if let Some(polygon) = outline {
        if (x - polygon[0]).dot(ns.normal) <= 0.0 {
            return (0.0, 0);
        }
        let d = ns.center - x;
        let r2 = d.length_squared();
        if r2 > FAR * (ns.hi - ns.lo).length_squared() && polygon.iter().all(|v| (*v - x).dot(nx) > 0.0) {
            let f = ns.area * d.dot(nx) * (-d.dot(ns.normal)) / (std::f32::consts::PI * r2 * r2);
            let y = geometry::sample_cell(polygon, rng.random(), rng.random());
            let seen = visibility.unblocked(x + nx * visibility.epsilon, y + ns.normal * visibility.epsilon);
            return (if seen { f } else { 0.0 }, 1);
        }
        let source = ray_cast::Source {
            caster: visibility.caster,
            strata: 1,
            epsilon: visibility.epsilon,
        };
        return source.point_to_polygon(x, nx, polygon, ns.normal, &mut rng, scratch);
    }
    let k = settings.cluster_samples.max(1);
    let shift: f32 = rng.random();
    let (mut sum, mut rays) = (0.0f32, 0u64);
    for j in 0..k {
        let u = ((j as f32 + shift) / k as f32).min(1.0 - f32::EPSILON);
        let source = &mesh.elements[tree.element_at(s, u).0 as usize];
        let y = geometry::sample_cell(mesh.element_polygon(source).as_slice(), rng.random(), rng.random());
        let d = y - x;
        let r2 = d.length_squared();
        let (cx, cy) = (d.dot(nx), -d.dot(source.normal));
        if r2 <= 0.0 || cx <= 0.0 || cy <= 0.0 {
            continue;
        }
        rays += 1;
        if visibility.unblocked(x + nx * visibility.epsilon, y + source.normal * visibility.epsilon) {
            sum += ns.area * cx * cy / (r2 * (std::f32::consts::PI * r2 + source.area));
        }
    }
    (sum / k as f32, rays)
}
