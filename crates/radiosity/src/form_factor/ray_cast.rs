//! Ray-cast form factors (Wallace, Elmquist & Haines 1989): the exact unoccluded
//! point-to-polygon factor of [`analytic`], times the fraction of stratified,
//! jittered shadow rays from the receiving point to the source that arrive unblocked.

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg32;
use rayon::prelude::*;

use super::{FormFactorEngine, FormFactorSettings, analytic};
use crate::geometry;
use crate::mesh::{ElementId, Mesh, PatchId};
use crate::prepared::PreparedScene;
use crate::ray::RayCaster;
use crate::ray::shaft::{Blockers, Shaft};

/// Ray-cast engine.
pub struct RayCastEngine<'a> {
    scene: &'a PreparedScene,
    mesh: &'a Mesh,
    strata: u32,
    adaptive: bool,
    /// The surfaces for shaft culling, or `None` to cast rays for every pair.
    blockers: Option<&'a Blockers>,
    seed: u64,
    /// Ray offset from surfaces, m.
    epsilon: f32,
}

impl<'a> RayCastEngine<'a> {
    pub fn new(scene: &'a PreparedScene, mesh: &'a Mesh, settings: FormFactorSettings) -> Self {
        RayCastEngine {
            scene,
            mesh,
            strata: strata_for(settings.shadow_rays),
            adaptive: settings.adaptive_shadow_rays,
            blockers: settings.shaft_culling.then(|| scene.blockers()),
            seed: settings.seed,
            epsilon: scene.ray_offset(),
        }
    }

    fn source(&self) -> Source<'_> {
        Source {
            caster: self.scene.caster.as_ref(),
            strata: self.strata,
            epsilon: self.epsilon,
            adaptive: self.adaptive,
        }
    }

    /// Shaft tests' slack, m: a tenth of the ray offset.
    fn shaft_tolerance(&self) -> f32 {
        0.1 * self.epsilon
    }

    /// F(element j → patch `p`) for the elements j of receiving patch `q`, written to `out`.
    fn patch_pair_column(&self, p: PatchId, q: PatchId, out: &mut [f32], scratch: &mut ColumnScratch) -> u64 {
        let source_patch = &self.mesh.patches[p.0 as usize];
        let receiver = &self.mesh.patches[q.0 as usize];
        let faces = |a: &[Vec3], n: Vec3, b: &[Vec3]| b.iter().any(|v| (*v - a[0]).dot(n) > 0.0);
        if p == q
            || !faces(&source_patch.polygon, source_patch.normal, &receiver.polygon)
            || !faces(&receiver.polygon, receiver.normal, &source_patch.polygon)
        {
            // Every element lies behind the source or has the source below its horizon.
            out.fill(0.0);
            return 0;
        }
        let source = self.source();
        let tolerance = self.shaft_tolerance();
        // Candidate blockers of the whole receiving patch: the shaft from its polygon, lifted to
        // the ray origins, to the source holds every element's shaft.
        let ColumnScratch {
            shaft,
            lifted,
            candidates,
            polygon,
        } = scratch;
        candidates.clear();
        if let Some(blockers) = self.blockers {
            lifted.clear();
            lifted.extend(receiver.polygon.iter().map(|v| *v + receiver.normal * self.epsilon));
            shaft.set(
                &source_patch.polygon,
                source_patch.normal,
                lifted,
                receiver.normal,
                tolerance,
            );
            blockers.candidates(shaft, candidates);
        }
        let emits = source_patch.emission.max_element() > 0.0;
        let mut rays = 0;
        for (k, f) in out.iter_mut().enumerate() {
            let j = receiver.elements.start as usize + k;
            let e = &self.mesh.elements[j];
            let visibility = || {
                let clear = self.blockers.is_some_and(|blockers| {
                    candidates.is_empty()
                        || candidates.len() <= MAX_ELEMENT_CANDIDATES && {
                            let origin = e.center + e.normal * self.epsilon;
                            shaft.pyramid(origin, e.normal, &source_patch.polygon, source_patch.normal, tolerance);
                            !candidates.iter().any(|&c| blockers.may_block(shaft, c))
                        }
                });
                Visibility::choose(clear, emits)
            };
            let mut rng = pair_rng(self.seed, 1, j as u64, p.0 as u64);
            let (ff, r, _) = source.factor(
                e.center,
                e.normal,
                &source_patch.polygon,
                source_patch.normal,
                visibility,
                &mut rng,
                polygon,
            );
            *f = ff;
            rays += r;
        }
        rays
    }
}

/// Per-thread storage of [`RayCastEngine::patch_pair_column`].
#[derive(Default)]
struct ColumnScratch {
    shaft: Shaft,
    lifted: Vec<Vec3>,
    candidates: Vec<u32>,
    polygon: Vec<Vec3>,
}

impl FormFactorEngine for RayCastEngine<'_> {
    fn element_to_patch_column(&self, p: PatchId, out: &mut [f32]) -> u64 {
        // One task per receiving patch: its elements share one shaft's candidate blockers.
        let mut groups = Vec::with_capacity(self.mesh.patches.len());
        let mut rest = out;
        for (q, patch) in self.mesh.patches.iter().enumerate() {
            let (head, tail) = rest.split_at_mut(patch.elements.len());
            groups.push((PatchId(q as u32), head));
            rest = tail;
        }
        groups
            .into_par_iter()
            .map_init(ColumnScratch::default, |scratch, (q, out)| {
                self.patch_pair_column(p, q, out, scratch)
            })
            .sum()
    }

    fn element_row(&self, i: ElementId, out: &mut [f32]) -> u64 {
        let receiver = &self.mesh.elements[i.0 as usize];
        let source = self.source();
        let origin = receiver.center + receiver.normal * self.epsilon;
        let mut scratch = Vec::new();
        let mut shaft = Shaft::default();
        let mut rays = 0;
        for patch in &self.mesh.patches {
            // A source patch whose shaft to this receiver no surface crosses: all its elements
            // are wholly visible, since each lies inside the patch. Tested once, for the first
            // element that gets past the factor's facing tests.
            let mut patch_clear = None;
            let emits = patch.emission.max_element() > 0.0;
            for j in patch.elements.clone() {
                let j = j as usize;
                let f = &mut out[j];
                if j == i.0 as usize {
                    *f = 0.0;
                    continue;
                }
                let e = &self.mesh.elements[j];
                let polygon = self.mesh.element_polygon(e);
                let mut rng = pair_rng(self.seed, 2, i.0 as u64, j as u64);
                let visibility = || {
                    let clear = *patch_clear.get_or_insert_with(|| {
                        self.blockers.is_some_and(|blockers| {
                            shaft.pyramid(
                                origin,
                                receiver.normal,
                                &patch.polygon,
                                patch.normal,
                                self.shaft_tolerance(),
                            );
                            blockers.is_clear(&shaft)
                        })
                    });
                    Visibility::choose(clear, emits)
                };
                let (ff, r, _) = source.factor(
                    receiver.center,
                    receiver.normal,
                    polygon.as_slice(),
                    e.normal,
                    visibility,
                    &mut rng,
                    &mut scratch,
                );
                *f = ff;
                rays += r;
            }
        }
        rays
    }
}

/// How a pair's visibility is found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Visibility {
    /// Shadow rays: the pilot, and the rest where it disagrees.
    Rays,
    /// As `Rays`, but a pair whose unoccluded factor is below [`SMALL_FACTOR`] keeps the
    /// pilot's estimate: for sources that do not emit, whose share of what a receiver gathers is
    /// then as small.
    RaysOrPilot,
    /// Known unoccluded (a clear shaft): no rays.
    Clear,
}

impl Visibility {
    /// `Clear` for a clear shaft; else all the rays for an emitting source, and `RaysOrPilot`
    /// for one that does not emit.
    pub fn choose(clear: bool, source_emits: bool) -> Self {
        match (clear, source_emits) {
            (true, _) => Visibility::Clear,
            (false, true) => Visibility::Rays,
            (false, false) => Visibility::RaysOrPilot,
        }
    }
}

/// Unoccluded factor below which a partly visible pair from a non-emitting source keeps the
/// pilot's visibility ([`Visibility::RaysOrPilot`]): such a source fills under 0.1 % of the
/// receiver's hemisphere, so the pilot's 2×2-stratified estimate moves the receiver by far less
/// than the solve's own stopping threshold (1 % of the power by default).
pub const SMALL_FACTOR: f32 = 1e-3;

/// Receiving patches with more candidate blockers than this skip the per-element shaft test
/// and cast rays: so many candidates rarely all miss a smaller shaft.
const MAX_ELEMENT_CANDIDATES: usize = 16;

/// A deterministic generator per (receiver, source) pair, so results do not depend on the
/// order or thread in which pairs are computed.
pub fn pair_rng(seed: u64, tag: u64, a: u64, b: u64) -> Pcg32 {
    let mut h = seed ^ 0x9E37_79B9_7F4A_7C15;
    for x in [tag, a, b] {
        h = (h ^ x).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h ^= h >> 31;
    }
    Pcg32::seed_from_u64(h)
}

/// Strata per side of the square grid for about `rays` shadow rays per pair: the nearest square,
/// at least one ray.
pub fn strata_for(rays: u32) -> u32 {
    (rays.max(1) as f32).sqrt().round().max(1.0) as u32
}

/// The kernel: shadow-ray settings against one ray caster.
pub struct Source<'a> {
    pub caster: &'a dyn RayCaster,
    /// √(rays per pair).
    pub strata: u32,
    /// Ray offset, m.
    pub epsilon: f32,
    /// Adaptive visibility: a pilot of (k/2)² rays first, the rest only where the pilot
    /// disagrees (even k ≥ 4; otherwise every pair gets k² rays).
    pub adaptive: bool,
}

impl Source<'_> {
    /// Form factor from the differential area at `point` (unit normal `normal`) to the convex
    /// `polygon` whose front faces `polygon_normal`, with visibility; and the rays cast.
    pub fn point_to_polygon(
        &self,
        point: Vec3,
        normal: Vec3,
        polygon: &[Vec3],
        polygon_normal: Vec3,
        rng: &mut impl Rng,
        scratch: &mut Vec<Vec3>,
    ) -> (f32, u64) {
        let (f, rays, _) = self.point_to_polygon_open(point, normal, polygon, polygon_normal, rng, scratch);
        (f, rays)
    }

    /// [`Source::point_to_polygon`], also returning the unoccluded factor (0 where the source
    /// faces away or lies below the horizon).
    pub fn point_to_polygon_open(
        &self,
        point: Vec3,
        normal: Vec3,
        polygon: &[Vec3],
        polygon_normal: Vec3,
        rng: &mut impl Rng,
        scratch: &mut Vec<Vec3>,
    ) -> (f32, u64, f32) {
        self.factor(
            point,
            normal,
            polygon,
            polygon_normal,
            || Visibility::Rays,
            rng,
            scratch,
        )
    }

    /// The factor with visibility found as `visibility` says: `(factor, rays cast, unoccluded
    /// factor)`. `visibility` is asked only for pairs that face each other with a positive
    /// unoccluded factor, so a shaft test behind it costs nothing for the others.
    #[allow(clippy::too_many_arguments)]
    pub fn factor(
        &self,
        point: Vec3,
        normal: Vec3,
        polygon: &[Vec3],
        polygon_normal: Vec3,
        visibility: impl FnOnce() -> Visibility,
        rng: &mut impl Rng,
        scratch: &mut Vec<Vec3>,
    ) -> (f32, u64, f32) {
        // The source emits from its front only.
        if (point - polygon[0]).dot(polygon_normal) <= 0.0 {
            return (0.0, 0, 0.0);
        }
        // Wholly below the receiver's horizon: nothing to clip or integrate.
        if polygon.iter().all(|v| (*v - point).dot(normal) <= 0.0) {
            return (0.0, 0, 0.0);
        }
        let unoccluded = analytic::point_to_polygon(point, normal, polygon, scratch);
        if unoccluded <= 0.0 {
            return (0.0, 0, 0.0);
        }
        let visibility = visibility();
        if visibility == Visibility::Clear {
            return (unoccluded, 0, unoccluded);
        }
        // Visibility: the fraction of the source's differential form factor that shadow rays to
        // stratified, jittered points reach, each sample weighted by cosθ·cosθ'/r² (a ratio
        // estimator that converges to the visible factor, not just the visible area).
        let origin = point + normal * self.epsilon;
        let k = self.strata;
        let mut tally = Tally::default();
        let mut cast = |si: u32, sj: u32, tally: &mut Tally| {
            let u = (si as f32 + rng.random::<f32>()) / k as f32;
            let v = (sj as f32 + rng.random::<f32>()) / k as f32;
            let target = geometry::sample_cell(polygon, u, v);
            let d = target - origin;
            let r2 = d.length_squared();
            let w = d.dot(normal).max(0.0) * (-d.dot(polygon_normal)).max(0.0) / (r2 * r2);
            if w.is_nan() || w <= 0.0 {
                return;
            }
            tally.add(w, self.unblocked(origin, target));
        };
        if self.adaptive && k >= 4 && k.is_multiple_of(2) {
            // The pilot: one ray in one fine cell of every 2×2 block; where all agree, the
            // pair is wholly visible or wholly hidden and the other rays would change nothing.
            for bj in 0..k / 2 {
                for bi in 0..k / 2 {
                    let (si, sj) = pilot_cell(bi, bj);
                    cast(si, sj, &mut tally);
                }
            }
            if let Some(all) = tally.unanimous() {
                return (if all { unoccluded } else { 0.0 }, tally.rays, unoccluded);
            }
            if visibility == Visibility::RaysOrPilot && unoccluded < SMALL_FACTOR && tally.total > 0.0 {
                return (unoccluded * tally.visible / tally.total, tally.rays, unoccluded);
            }
            for sj in 0..k {
                for si in 0..k {
                    if pilot_cell(si / 2, sj / 2) != (si, sj) {
                        cast(si, sj, &mut tally);
                    }
                }
            }
        } else {
            for sj in 0..k {
                for si in 0..k {
                    cast(si, sj, &mut tally);
                }
            }
        }
        let Tally {
            total,
            visible,
            mut rays,
            ..
        } = tally;
        if total <= 0.0 {
            // Only a sliver of the source is above the horizon: one ray to its centroid.
            let target = geometry::centroid(scratch);
            rays += 1;
            return (
                unoccluded * self.unblocked(origin, target) as u32 as f32,
                rays,
                unoccluded,
            );
        }
        (unoccluded * visible / total, rays, unoccluded)
    }

    fn unblocked(&self, origin: Vec3, target: Vec3) -> bool {
        let d = target - origin;
        let dist = d.length();
        dist <= self.epsilon || !self.caster.occluded(origin, d / dist, dist - self.epsilon)
    }
}

/// The fine cell of 2×2 block (`bi`, `bj`) that holds the pilot ray of adaptive visibility: a
/// fixed pattern that varies from block to block, so the pilot spreads over the source and the
/// pilot rays remain part of a jittered k×k stratification.
fn pilot_cell(bi: u32, bj: u32) -> (u32, u32) {
    (2 * bi + ((bi + bj) & 1), 2 * bj + (bi & 1))
}

/// Shadow-ray weights so far: total and unblocked, and how many rays were cast and arrived.
#[derive(Default)]
struct Tally {
    total: f32,
    visible: f32,
    rays: u64,
    arrived: u64,
}

impl Tally {
    fn add(&mut self, weight: f32, unblocked: bool) {
        self.total += weight;
        self.rays += 1;
        if unblocked {
            self.visible += weight;
            self.arrived += 1;
        }
    }

    /// `Some(true)` if every ray arrived, `Some(false)` if none did, `None` if they disagree or
    /// none was cast.
    fn unanimous(&self) -> Option<bool> {
        match self.arrived {
            _ if self.rays == 0 => None,
            0 => Some(false),
            a if a == self.rays => Some(true),
            _ => None,
        }
    }
}
