//! Links between nodes and their pure kernels: the unoccluded form-factor estimate with its
//! refinement bound, and the visibility estimate from shadow rays.
//!
//! A link `receiver ← source` carries F(receiver → source): the irradiance it adds to the
//! receiver is F·B_source. Estimates (Hanrahan, Salzman & Aupperle 1991, §4; clusters after
//! Sillion 1995):
//! - a planar receiver and a source that is an element, or a planar node whose elements tile a
//!   convex outline: Lambert's exact point-to-polygon factor from the receiver's centre (the
//!   full-matrix engine's kernel), so fully refined links reproduce the element matrix;
//! - otherwise the source as a disk facing the receiver, F ≈ A_s·k_r·k_s / (π d² + A_s), with
//!   k = cos θ at a planar node's centre and k = ¼ for a cluster (the *isotropic* cluster: a
//!   randomly oriented surface set shows a quarter of its area in every direction on average).
//!
//! The refinement bound replaces each k by an upper bound (1 for a cluster, the largest cosine
//! toward the other node's bounding box for a planar node), takes the largest exact factor
//! from the receiver's centre, corners and the point under the source where the source has an
//! outline (the disk formula at those points when the source is far, see `FAR_BOUND`), and
//! multiplies by max(1, A_r/A_s) (F_sr = F_rs·A_r/A_s is what shrinks when the receiver is
//! split).

use glam::Vec3;
use rand::Rng;

use super::tree::{Node, NodeId, Tree};
use crate::form_factor::{analytic, ray_cast};
use crate::geometry;
use crate::mesh::Mesh;
use crate::prepared::PreparedScene;
use crate::ray::RayCaster;

/// A link: the receiver gathers `transfer · B(source)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Link {
    pub receiver: NodeId,
    pub source: NodeId,
    /// F(receiver → source) with visibility: what the gather uses.
    pub transfer: f32,
    /// The part of `transfer` from receiver points in its first child (0 for a leaf receiver).
    pub first_part: f32,
    /// Upper bound on the unoccluded factor, max(F_rs, F_sr), for the refinement oracle.
    pub bound: f32,
    /// Shadow rays (sample pairs) the visibility was estimated with; 0 before it was.
    pub rays: u16,
    /// Some of those rays were blocked and some were not: the link straddles a shadow.
    pub partial: bool,
    /// The nodes are closer than the receiver's size ([`Estimate::near`]).
    pub near: bool,
}

/// How much more a partially visible link weighs in the oracle. A visible link's transfer errs
/// by a fraction of what it carries (the factor's variation over the receiver); at a shadow
/// boundary the hidden part of the receiver gets light it should not get at all, and re-emits it
/// toward surfaces it cannot see: such links are refined down to ε/8.
pub const PARTIAL_WEIGHT: f32 = 8.0;

/// How much more a pair of outlined nodes closer than the receiver's size weighs in the oracle.
/// Across such a receiver the factor varies by a multiple of its mean (toward a shared edge it
/// grows without bound), and the push shares the mean out evenly. Splitting every such pair
/// whatever its source's radiosity (as pairs without outlines must be) made a sixth of the 10k
/// office's links (8 % of its rays) at ε 0.3; weighing it 16 times keeps the error within the
/// seeds' spread there and in the mug in a box (4 times: +0.2 points in the mug at ε 0.3).
pub const NEAR_WEIGHT: f32 = 16.0;

/// Squared distance over the source's squared box diagonal beyond which sampled transfers use the
/// point formula instead of Lambert's contour integral.
pub(crate) const FAR: f32 = 16.0;

/// The same ratio for the refinement bound's factors at the receiver's centre and corners: a
/// bound need not be exact, and beyond ~1.4 source diagonals the disk formula and Lambert's
/// integral split the same links (10k office: 0.05 % of links differ, error unchanged, −10 % CPU
/// against 16).
const FAR_BOUND: f32 = 2.0;

/// Probe rays per element for [`reach_profile`].
pub const REACH_RAYS: u32 = 16;

/// Bytes of one stored link.
pub const LINK_BYTES: usize = std::mem::size_of::<Link>();

/// The unoccluded estimate of a candidate link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// F(receiver → source) without occlusion.
    pub form_factor: f32,
    /// max(F_rs, F_sr) with bounded cosines; infinite for a pair that must be split (a
    /// cluster's self-link, or a pair closer than its size without outlines).
    pub bound: f32,
    /// Outlined nodes closer than the receiver's size: the oracle weighs the pair
    /// [`NEAR_WEIGHT`] times more.
    pub near: bool,
}

/// The unoccluded estimate for `r ← s`, or `None` when no energy can pass: a planar node's
/// self-link, two nodes of one surface, or one node wholly behind a planar other.
///
/// The exact factors at the receiver's centre and corners only raise the bound, so when the
/// cheap bound (disk formula, bounded cosines) already exceeds `split_above` (the bound at which
/// the caller splits the link) they are skipped: the link is split either way, and its form
/// factor is then the disk estimate. `f32::INFINITY` always computes them.
pub fn estimate(
    tree: &Tree,
    mesh: &Mesh,
    r: NodeId,
    s: NodeId,
    scratch: &mut Vec<Vec3>,
    tol: f32,
    split_above: f32,
) -> Option<Estimate> {
    let (nr, ns) = (tree.node(r), tree.node(s));
    if r == s {
        return nr.is_cluster().then_some(Estimate {
            form_factor: 0.0,
            bound: f32::INFINITY,
            near: false,
        });
    }
    if !nr.is_cluster() && nr.surface() == ns.surface() {
        return None;
    }
    // Largest signed distance of a box corner in front of a plane.
    let front = |lo: Vec3, hi: Vec3, point: Vec3, normal: Vec3| -> f32 {
        let far = Vec3::select(normal.cmpge(Vec3::ZERO), hi, lo);
        (far - point).dot(normal)
    };
    if !nr.is_cluster() && front(ns.lo, ns.hi, nr.center, nr.normal) <= tol {
        return None;
    }
    if !ns.is_cluster() && front(nr.lo, nr.hi, ns.center, ns.normal) <= tol {
        return None;
    }
    let d = ns.center - nr.center;
    let dist2 = d.length_squared().max(1e-20);
    let dir = d / dist2.sqrt();
    // Largest cosine from a planar node's centre toward the other node's box (its corners and
    // centre: exact for the box's directions when the box is small against the distance).
    let cos_bound = |point: Vec3, normal: Vec3, lo: Vec3, hi: Vec3, to_centre: f32| -> f32 {
        // The largest d/|v| over corners in front (d = v·n > 0), compared squared: one root.
        let c = to_centre.clamp(0.0, 1.0);
        let mut c2 = c * c;
        for k in 0..8 {
            let corner = Vec3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            let v = corner - point;
            let d = v.dot(normal);
            let l2 = v.length_squared();
            if d > 0.0 && d * d > c2 * l2 {
                c2 = d * d / l2;
            }
        }
        c2.sqrt().min(1.0)
    };
    let (k_r, kb_r) = if nr.is_cluster() {
        (0.25, 1.0)
    } else {
        let c = dir.dot(nr.normal);
        (c.max(0.0), cos_bound(nr.center, nr.normal, ns.lo, ns.hi, c))
    };
    let (k_s, kb_s) = if ns.is_cluster() {
        (0.25, 1.0)
    } else {
        let c = -dir.dot(ns.normal);
        (c.max(0.0), cos_bound(ns.center, ns.normal, nr.lo, nr.hi, c))
    };
    let disk = ns.area / (std::f32::consts::PI * dist2 + ns.area);
    let mut form_factor = disk * k_r * k_s;
    let mut bound = disk * kb_r * kb_s;
    // Without an exact outline the transfer is sampled with the point-to-disk kernel, whose
    // 1/r² peak makes few samples hopeless when the nodes are about as large as their distance
    // (a 48 m room's coarse links lost or made tens of percent of the power): such a pair must
    // be split (Sillion 1995 separates clusters the same way). With an outline the source's size
    // does not matter. The receiver's still does: its centre and corners no longer bound a
    // factor that peaks somewhere inside it. A receiver with an outline is bounded where the
    // factor peaks too (see below), so such a pair is only weighed more ([`NEAR_WEIGHT`]).
    let exact = !nr.is_cluster() && tree.has_exact_outline(s);
    let receiver_size2 = (nr.hi - nr.lo).length_squared();
    let closer_than_receiver = receiver_size2 > dist2;
    let (split, near) = match (exact, tree.has_exact_outline(r)) {
        (true, true) => (false, closer_than_receiver),
        (true, false) => (closer_than_receiver, false),
        (false, _) => (receiver_size2.max((ns.hi - ns.lo).length_squared()) > dist2, false),
    };
    let finish = |bound: f32| {
        if split {
            f32::INFINITY
        } else {
            bound * (nr.area / ns.area).max(1.0)
        }
    };
    let cheap = finish(bound);
    let weight = if near { NEAR_WEIGHT } else { 1.0 };
    if weight * cheap > split_above {
        return Some(Estimate {
            form_factor,
            bound: cheap,
            near,
        });
    }
    if !nr.is_cluster() {
        // An exact outline of the source: Lambert's integral from the receiver's centre.
        if let Some(outline) = tree.exact_outline(mesh, s) {
            let polygon = &*outline;
            let source_size2 = (ns.hi - ns.lo).length_squared();
            let at = |x: Vec3, scratch: &mut Vec<Vec3>| {
                let d = ns.center - x;
                let r2 = d.length_squared();
                if r2 > FAR_BOUND * source_size2 {
                    // Far: the disk formula with the cosines at x (enough for a bound; the
                    // contour integrals were a third of the solve).
                    let (cr, cs) = (d.dot(nr.normal).max(0.0), (-d.dot(ns.normal)).max(0.0));
                    ns.area * cr * cs / (r2 * (std::f32::consts::PI * r2 + ns.area))
                } else if (x - polygon[0]).dot(ns.normal) > 0.0 {
                    analytic::point_to_polygon(x, nr.normal, polygon, scratch)
                } else {
                    0.0
                }
            };
            form_factor = at(nr.center, scratch);
            bound = bound.max(form_factor);
            // The factor varies over the receiver: take the largest at its corners (pulled 10 %
            // toward the centre, off any edge it shares with the source), so links next to a
            // contact edge, where the factor peaks, are refined.
            // And where it peaks inside the receiver: under the source, at the foot of the
            // source's centre on the receiver's plane, or the receiver's point nearest to it
            // (pulled in like the corners).
            if let Some(receiver_outline) = tree.exact_outline(mesh, r) {
                for corner in receiver_outline.iter() {
                    bound = bound.max(at(nr.center + 0.9 * (*corner - nr.center), scratch));
                }
                let foot = ns.center - nr.normal * (ns.center - nr.center).dot(nr.normal);
                let nearest = geometry::nearest_point_in_convex(&receiver_outline, foot);
                let peak = if nearest == foot {
                    foot
                } else {
                    nr.center + 0.9 * (nearest - nr.center)
                };
                bound = bound.max(at(peak, scratch));
            }
        }
    }
    Some(Estimate {
        form_factor,
        bound: finish(bound),
        near,
    })
}

/// Shadow-ray settings of the visibility kernel.
pub struct Visibility<'a> {
    pub caster: &'a dyn RayCaster,
    /// Ray offset from surfaces, m.
    pub epsilon: f32,
    pub seed: u64,
}

impl Visibility<'_> {
    /// F(r → s) with visibility for the link `r ← s` from `rays` shadow rays, and the rays cast.
    ///
    /// - A leaf receiver and a source with an outline (an element, or a planar node tiling a
    ///   convex polygon): the full-matrix engine's kernel, Lambert's factor from the element's
    ///   centre times stratified, jittered shadow rays weighted by cos·cos/r² (Wallace et al.
    ///   1989), with the engine's per-pair seed for element pairs, so fully refined links are the
    ///   matrix's F_ij bit for bit.
    /// - Otherwise a Monte Carlo average over the receiver: `rays` points x stratified over its
    ///   elements (area-uniform, each with its own element's normal, so clusters are *oriented*,
    ///   not isotropic), each paired with a stratified point y of the source for one shadow ray;
    ///   a sample gives Lambert's factor from x to the source's outline (the point formula
    ///   A_s·cos·cos/(π r²) when the source is far and wholly above x's horizon), or, without an
    ///   outline, A_s·cos·cos/(π r² + A_y) toward y (A_y: the area of y's element). Unbiased over the
    ///   receiver where a centre estimate is not (parts of a receiver may see a source its
    ///   centre cannot).
    ///
    /// Deterministic per (seed, r, s).
    pub fn transfer(
        &self,
        tree: &Tree,
        mesh: &Mesh,
        r: NodeId,
        s: NodeId,
        rays: u32,
        scratch: &mut Vec<Vec3>,
    ) -> (f32, u64, bool, f32) {
        let source_outline = tree.exact_outline(mesh, s);
        let outline = source_outline.as_deref();
        let ns = tree.node(s);
        if let (Some(er), Some(polygon)) = (tree.leaf_element(r), outline) {
            let a = &mesh.elements[er.0 as usize];
            let source = ray_cast::Source {
                caster: self.caster,
                strata: ray_cast::strata_for(rays),
                epsilon: self.epsilon,
                adaptive: false,
            };
            let mut rng = match tree.leaf_element(s) {
                Some(es) => ray_cast::pair_rng(self.seed, 2, er.0 as u64, es.0 as u64),
                None => ray_cast::pair_rng(self.seed, 3, r.0 as u64, s.0 as u64),
            };
            let (f, cast, open) =
                source.point_to_polygon_open(a.center, a.normal, polygon, ns.normal, &mut rng, scratch);
            // Partial when the visible share of the kernel's weight is strictly between 0 and 1.
            return (f, cast, f > 0.0 && f < open * (1.0 - 1e-5), 0.0);
        }
        let mut rng = ray_cast::pair_rng(self.seed, 3, r.0 as u64, s.0 as u64);
        let n = rays.max(1);
        let shift = rng.random_range(0..n);
        let (mut sum, mut first, mut cast, mut visible) = (0.0f64, 0.0f64, 0u64, 0u64);
        for k in 0..n {
            let ux = (k as f32 + rng.random::<f32>()) / n as f32;
            let in_first = tree.in_first_child(r, ux);
            let (x, nx, _) = sample_point(tree, mesh, r, ux, &mut rng);
            let ky = (k + shift) % n;
            let uy = (ky as f32 + rng.random::<f32>()) / n as f32;
            let (y, ny, f) = match outline {
                Some(polygon) => {
                    if (x - polygon[0]).dot(ns.normal) <= 0.0 {
                        continue;
                    }
                    if let Some(f) = far_factor(x, nx, ns, polygon) {
                        // The point formula (10k office: −3 to −8 % CPU, error unchanged to
                        // 0.01 %).
                        (geometry::sample_cell(polygon, uy, rng.random()), ns.normal, f)
                    } else {
                        // Lambert's factor of the part above x's horizon; it leaves that part in
                        // `scratch`, where the shadow ray aims (aiming anywhere on the source and
                        // skipping targets below the horizon biased receivers at an angle low).
                        let f = analytic::point_to_polygon(x, nx, polygon, scratch);
                        if f <= 0.0 || scratch.len() < 3 {
                            continue;
                        }
                        (geometry::sample_cell(scratch, uy, rng.random()), ns.normal, f)
                    }
                }
                None => {
                    let (y, ny, ay) = sample_point(tree, mesh, s, uy, &mut rng);
                    let Some(f) = sampled_factor(x, nx, y, ny, ns.area, ay) else {
                        continue;
                    };
                    (y, ny, f)
                }
            };
            cast += 1;
            if self.unblocked(x + nx * self.epsilon, y + ny * self.epsilon) {
                sum += f as f64;
                if in_first {
                    first += f as f64;
                }
                visible += 1;
            }
        }
        let n = n as f64;
        (
            (sum / n) as f32,
            cast,
            visible > 0 && visible < cast,
            (first / n) as f32,
        )
    }

    /// Whether the segment between two points (already offset from their surfaces) is clear.
    pub(crate) fn unblocked(&self, from: Vec3, to: Vec3) -> bool {
        let d = to - from;
        let dist = d.length();
        dist <= self.epsilon || !self.caster.occluded(from, d / dist, dist - self.epsilon)
    }
}

/// The point of node `n` at area fraction `u` (then uniform in its element), the normal there
/// and the element's area, m².
pub(crate) fn sample_point(tree: &Tree, mesh: &Mesh, n: NodeId, u: f32, rng: &mut impl Rng) -> (Vec3, Vec3, f32) {
    let e = &mesh.elements[tree.element_at(n, u).0 as usize];
    let polygon = mesh.element_polygon(e);
    let p = geometry::sample_cell(polygon.as_slice(), rng.random(), rng.random());
    (p, e.normal, e.area)
}

/// The point formula A_s·cos·cos/(π r²) from `x` (unit normal `nx`) to the planar node `ns`
/// with outline `polygon`, where it holds: the node farther than `FAR` source diagonals
/// (squared) and wholly above x's horizon; `None` otherwise (Lambert's integral is needed).
pub(crate) fn far_factor(x: Vec3, nx: Vec3, ns: &Node, polygon: &[Vec3]) -> Option<f32> {
    let d = ns.center - x;
    let r2 = d.length_squared();
    (r2 > FAR * (ns.hi - ns.lo).length_squared() && polygon.iter().all(|v| (*v - x).dot(nx) > 0.0))
        .then(|| ns.area * d.dot(nx) * (-d.dot(ns.normal)) / (std::f32::consts::PI * r2 * r2))
}

/// The sampled kernel from `x` (normal `nx`) toward a point `y` (normal `ny`) of a source of
/// area `area`, m²: A_s·cos·cos/(π r² + A_y), the sampled element (area `area_y`) as a disk
/// bounding the kernel near y (regularising by the whole node's area instead biased far links
/// low by A_s/(πr² + A_s)); `None` where the two do not face each other.
pub(crate) fn sampled_factor(x: Vec3, nx: Vec3, y: Vec3, ny: Vec3, area: f32, area_y: f32) -> Option<f32> {
    let d = y - x;
    let r2 = d.length_squared();
    let (cx, cy) = (d.dot(nx), -d.dot(ny));
    (r2 > 0.0 && cx > 0.0 && cy > 0.0).then(|| area * cx * cy / (r2 * (std::f32::consts::PI * r2 + area_y)))
}

/// Shadow rays for a link of importance `q` (its bound on transferred radiosity over the
/// refinement threshold): linear in q up to `max_rays`, at least one.
pub fn rays_for(q: f32, max_rays: u32) -> u32 {
    if q.is_nan() {
        return 1;
    }
    ((max_rays as f32 * q).ceil() as u32).clamp(1, max_rays.max(1))
}

/// Distance bins of a [`ReachProfile`]: bin k holds the reach at `d0`·2^k.
pub const REACH_BINS: usize = 12;

/// An element's reach at the distances d0·2^k (k < [`REACH_BINS`]): per bin, the fraction of
/// cosine-weighted directions from the element that travel farther than that before meeting a
/// surface. A direction that meets the back of a surface never reaches (no light comes from
/// behind a surface); one that leaves the scene reaches every distance.
pub type ReachProfile = [f32; REACH_BINS];

/// The [`ReachProfile`] of element `e` from `rays` stratified cosine-weighted directions (rounded
/// up to a square) at jittered points of the element; `d0` is bin 0's distance, m, and `epsilon`
/// the ray offset, m. Deterministic per (seed, e).
///
/// Light from far sources reaches the part of a receiver that sees far: a floor under a desk, or
/// a ceiling cavity above a hanging panel (whose unlit back it faces), is shadowed from all of
/// them at once, which no coarse link resolves. The hierarchy shares coarse light by reach.
pub fn reach_profile(
    scene: &PreparedScene,
    mesh: &Mesh,
    e: usize,
    rays: u32,
    seed: u64,
    epsilon: f32,
    d0: f32,
) -> ReachProfile {
    let element = &mesh.elements[e];
    let polygon = mesh.element_polygon(element);
    let mut rng = ray_cast::pair_rng(seed, 4, e as u64, 0);
    let strata = (rays.max(1) as f32).sqrt().ceil() as u32;
    let n = strata * strata;
    let mut reached = [0u32; REACH_BINS];
    for k in 0..n {
        let p = geometry::sample_cell(polygon.as_slice(), rng.random(), rng.random());
        let u1 = ((k % strata) as f32 + rng.random::<f32>()) / strata as f32;
        let u2 = ((k / strata) as f32 + rng.random::<f32>()) / strata as f32;
        let d = geometry::cosine_hemisphere(element.normal, u1, u2);
        let distance = match scene.caster.closest_hit(p + element.normal * epsilon, d, f32::INFINITY) {
            None => f32::INFINITY,
            Some(hit) => {
                let surface = scene.triangle_surface[hit.triangle as usize];
                if scene.surfaces[surface.0 as usize].normal.dot(d) > 0.0 {
                    continue;
                }
                hit.t
            }
        };
        let mut bin_distance = d0;
        for r in &mut reached {
            if distance <= bin_distance {
                break;
            }
            *r += 1;
            bin_distance *= 2.0;
        }
    }
    reached.map(|r| r as f32 / n as f32)
}
