//! Progressive refinement radiosity (Cohen, Chen, Wallace & Greenberg 1988, "A progressive
//! refinement approach to fast radiosity image generation").
//!
//! Patches shoot, elements receive: each step picks the patch with the most unshot power ΔB·A
//! and distributes it, ΔB_j += ρ_j ΔB_p F_jp for every element j, with F_jp from the
//! form-factor engine (computed when a patch first shoots, then cached while memory allows).

use std::time::Instant;

use rayon::prelude::*;

use super::{Progress, Solution, SolveSettings, SolveStats, Sources, ambient_term, power};
use crate::color::Rgb;
use crate::form_factor::FormFactorEngine;
use crate::mesh::{Mesh, PatchId};

/// Runs progressive refinement until the unshot power is below `settings.threshold` of the
/// emitted power, `settings.max_iterations` shots, or the caller cancels.
pub fn solve(
    mesh: &Mesh,
    engine: &dyn FormFactorEngine,
    sources: &Sources,
    settings: &SolveSettings,
    progress: &dyn Progress,
) -> Solution {
    let mut shooter = Shooter::new(mesh, sources, settings);
    while shooter.shoot(mesh, engine, settings, progress) == Shot::Shot {
        progress.update(shooter.stats.iterations, shooter.stats.unshot_fraction);
    }
    shooter.solution(mesh)
}

/// What one call of [`Shooter::shoot`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shot {
    /// One patch shot.
    Shot,
    /// Nothing shot: converged, at the shot limit, or cancelled (`stats.cancelled`).
    Done,
}

/// The state of progressive refinement between shots: radiosity and unshot radiosity per
/// element, and the cached form-factor columns. Owns everything, so a caller may stop after
/// any shot, look at [`Shooter::solution`], and go on.
pub struct Shooter {
    radiosity: Vec<Rgb>,
    unshot: Vec<Rgb>,
    irradiance: Vec<Rgb>,
    direct_irradiance: Vec<Rgb>,
    /// Emission not yet shot, per element: what reaches receivers from it is direct light.
    unshot_emission: Vec<Rgb>,
    patch_unshot: Vec<Rgb>,
    total_unshot: f32,
    emitted: f32,
    light_power: Rgb,
    cache: ColumnCache,
    /// Shots so far, rays, times and the unshot history.
    pub stats: SolveStats,
    ff_time: std::time::Duration,
    solve_time: std::time::Duration,
}

impl Shooter {
    /// The state before the first shot: point and spot lights have already shot (their
    /// irradiance is the start of H), every element's E + ρH is unshot.
    pub fn new(mesh: &Mesh, sources: &Sources, settings: &SolveSettings) -> Self {
        let radiosity = sources.initial_radiosity(mesh);
        let unshot = radiosity.clone();
        let irradiance = sources.light_irradiance.clone();
        let patch_unshot: Vec<Rgb> = mesh.patches.iter().map(|p| unshot_power(mesh, &unshot, p)).collect();
        let total_unshot = patch_unshot.iter().map(|u| magnitude(*u)).sum();
        let emitted = sources.initial_power(mesh);
        let stats = SolveStats {
            unshot_fraction: if emitted > 0.0 { total_unshot / emitted } else { 0.0 },
            ..SolveStats::default()
        };
        Shooter {
            direct_irradiance: irradiance.clone(),
            irradiance,
            unshot_emission: mesh.elements.iter().map(|e| e.emission).collect(),
            radiosity,
            unshot,
            patch_unshot,
            total_unshot,
            emitted,
            light_power: sources.light_power,
            cache: ColumnCache::new(mesh.patches.len(), mesh.elements.len(), settings.column_cache_limit),
            stats,
            ff_time: std::time::Duration::ZERO,
            solve_time: std::time::Duration::ZERO,
        }
    }

    /// The state of a solve stopped after `solution.stats.iterations` shots, from its solution
    /// and the emission not yet shot ([`Shooter::unshot_emission`]): shooting on gives exactly
    /// what the solve would have given had it not stopped. The column cache starts empty.
    pub fn resume(
        mesh: &Mesh,
        sources: &Sources,
        settings: &SolveSettings,
        solution: &Solution,
        unshot_emission: Vec<Rgb>,
    ) -> Self {
        let mut shooter = Shooter::new(mesh, sources, settings);
        let unshot = &solution.unshot;
        shooter.patch_unshot = mesh.patches.iter().map(|p| unshot_power(mesh, unshot, p)).collect();
        shooter.total_unshot = shooter.patch_unshot.iter().map(|u| magnitude(*u)).sum();
        shooter.radiosity = solution.radiosity.clone();
        shooter.unshot = solution.unshot.clone();
        shooter.irradiance = solution.irradiance.clone();
        shooter.direct_irradiance = solution.direct_irradiance.clone();
        shooter.unshot_emission = unshot_emission;
        shooter.ff_time = solution.stats.form_factor_time;
        shooter.solve_time = solution.stats.solve_time;
        shooter.stats = SolveStats {
            cancelled: false,
            hierarchy: None,
            ..solution.stats.clone()
        };
        shooter
    }

    /// Emission each element has not shot yet, W/m² (what a checkpoint keeps besides the
    /// solution).
    pub fn unshot_emission(&self) -> &[Rgb] {
        &self.unshot_emission
    }

    /// Shoots the patch with the most unshot power, unless the unshot fraction is below the
    /// threshold, the shot limit is reached or `progress` asks to stop.
    pub fn shoot(
        &mut self,
        mesh: &Mesh,
        engine: &dyn FormFactorEngine,
        settings: &SolveSettings,
        progress: &dyn Progress,
    ) -> Shot {
        let start = Instant::now();
        let stats = &mut self.stats;
        if stats.iterations >= settings.max_iterations || stats.unshot_fraction < settings.threshold {
            return Shot::Done;
        }
        if progress.cancelled() {
            stats.cancelled = true;
            return Shot::Done;
        }
        stats.cancelled = false;
        let Some(p) = largest(&self.patch_unshot) else {
            return Shot::Done;
        };
        let patch = &mesh.patches[p.0 as usize];
        let delta_b = self.patch_unshot[p.0 as usize] / patch.area;
        let delta_e: Rgb = patch
            .elements
            .clone()
            .map(|j| self.unshot_emission[j as usize] * mesh.elements[j as usize].area)
            .sum::<Rgb>()
            / patch.area;

        let t = Instant::now();
        let column = self.cache.column(p, engine, &mut stats.rays);
        let ff = t.elapsed();
        self.ff_time += ff;

        // The shooter's unshot radiosity is gone; receivers gain ρ ΔB_p F_jp.
        for j in patch.elements.clone() {
            self.unshot[j as usize] = Rgb::ZERO;
            self.unshot_emission[j as usize] = Rgb::ZERO;
        }
        self.radiosity
            .par_iter_mut()
            .zip(self.unshot.par_iter_mut())
            .zip(self.irradiance.par_iter_mut())
            .zip(self.direct_irradiance.par_iter_mut())
            .zip(column.par_iter())
            .enumerate()
            .with_min_len(256)
            .for_each(|(j, ((((b, u), h), hd), f))| {
                if *f > 0.0 {
                    let dh = delta_b * *f;
                    let dr = mesh.elements[j].reflectance * dh;
                    *h += dh;
                    *hd += delta_e * *f;
                    *b += dr;
                    *u += dr;
                }
            });
        let unshot = &self.unshot;
        self.patch_unshot
            .par_iter_mut()
            .zip(mesh.patches.par_iter())
            .for_each(|(pu, q)| *pu = unshot_power(mesh, unshot, q));
        self.total_unshot = self.patch_unshot.iter().map(|u| magnitude(*u)).sum();
        stats.iterations += 1;
        let fraction = if self.emitted > 0.0 {
            self.total_unshot / self.emitted
        } else {
            0.0
        };
        stats.history.push(fraction);
        stats.unshot_fraction = fraction;
        self.solve_time += start.elapsed().saturating_sub(ff);
        Shot::Shot
    }

    /// Goes on after the reflectance of `changed` elements was changed in `mesh` (nothing else):
    /// each keeps the irradiance H it has gathered, so its radiosity becomes E + ρ′H, and the
    /// difference from the old B joins its unshot radiosity, negative where ρ decreased.
    /// Shooting on then converges to the solution with ρ′ from where the solve stands, instead
    /// of from zero (the cached form-factor columns do not depend on ρ and are kept).
    pub fn reflectance_changed(&mut self, mesh: &Mesh, changed: &[u32]) {
        for &j in changed {
            let (j, e) = (j as usize, &mesh.elements[j as usize]);
            let b = e.emission + e.reflectance * self.irradiance[j];
            self.unshot[j] += b - self.radiosity[j];
            self.radiosity[j] = b;
        }
        let unshot = &self.unshot;
        self.patch_unshot = mesh.patches.iter().map(|p| unshot_power(mesh, unshot, p)).collect();
        self.total_unshot = self.patch_unshot.iter().map(|u| magnitude(*u)).sum();
        self.stats.unshot_fraction = if self.emitted > 0.0 {
            self.total_unshot / self.emitted
        } else {
            0.0
        };
    }

    /// The solution as it stands, with the ambient term of what is still unshot.
    pub fn solution(&self, mesh: &Mesh) -> Solution {
        let mut stats = self.stats.clone();
        stats.form_factor_time = self.ff_time;
        stats.solve_time = self.solve_time;
        stats.form_factor_bytes = self.cache.peak_bytes;
        Solution {
            radiosity: self.radiosity.clone(),
            irradiance: self.irradiance.clone(),
            direct_irradiance: self.direct_irradiance.clone(),
            light_power: self.light_power,
            ambient: ambient_term(mesh, &self.unshot),
            unshot: self.unshot.clone(),
            stats,
        }
    }
}

/// A patch's unshot power Σ ΔB_j·A_j over its elements, W per channel (summed in element order,
/// so every caller gets the same bits).
fn unshot_power(mesh: &Mesh, unshot: &[Rgb], patch: &crate::mesh::Patch) -> Rgb {
    patch
        .elements
        .clone()
        .map(|j| unshot[j as usize] * mesh.elements[j as usize].area)
        .sum()
}

/// Size of an unshot power whose channels may be negative (after a reflectance decreased), W:
/// the sum of their magnitudes (the power itself when none is negative).
fn magnitude(u: Rgb) -> f32 {
    power(u.abs())
}

/// The patch with the largest unshot power, positive or negative, if any has some.
fn largest(patch_unshot: &[Rgb]) -> Option<PatchId> {
    let (i, best) = patch_unshot
        .iter()
        .enumerate()
        .map(|(i, u)| (i, magnitude(*u)))
        .fold((0, 0.0f32), |a, b| if b.1 > a.1 { b } else { a });
    (best > 0.0).then_some(PatchId(i as u32))
}

/// Form-factor columns F(· → p), computed once per shooting patch and kept while they fit.
struct ColumnCache {
    columns: Vec<Option<Box<[f32]>>>,
    scratch: Vec<f32>,
    elements: usize,
    bytes: u64,
    limit: u64,
    peak_bytes: u64,
}

impl ColumnCache {
    fn new(patches: usize, elements: usize, limit: u64) -> Self {
        ColumnCache {
            columns: vec![None; patches],
            scratch: vec![0.0; elements],
            elements,
            bytes: 0,
            limit,
            peak_bytes: 0,
        }
    }

    fn column(&mut self, p: PatchId, engine: &dyn FormFactorEngine, rays: &mut u64) -> &[f32] {
        let i = p.0 as usize;
        let column_bytes = (self.elements * 4) as u64;
        if self.columns[i].is_none() {
            if self.bytes + column_bytes <= self.limit {
                let mut c = vec![0.0f32; self.elements].into_boxed_slice();
                *rays += engine.element_to_patch_column(p, &mut c);
                self.columns[i] = Some(c);
                self.bytes += column_bytes;
                self.peak_bytes = self.peak_bytes.max(self.bytes);
            } else {
                *rays += engine.element_to_patch_column(p, &mut self.scratch);
                self.peak_bytes = self.peak_bytes.max(self.bytes + column_bytes);
                return &self.scratch;
            }
        }
        self.columns[i].as_deref().unwrap_or(&self.scratch)
    }
}
