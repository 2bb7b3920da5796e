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
    let start = Instant::now();
    let n = mesh.elements.len();
    // Point and spot lights have already shot: their irradiance is the start of H.
    let mut radiosity = sources.initial_radiosity(mesh);
    let mut unshot = radiosity.clone();
    let mut irradiance = sources.light_irradiance.clone();
    let mut direct_irradiance = irradiance.clone();
    // Emission not yet shot, per element: what reaches receivers from it is direct light.
    let mut unshot_emission: Vec<Rgb> = mesh.elements.iter().map(|e| e.emission).collect();
    let emitted = sources.initial_power(mesh);
    let mut patch_unshot: Vec<Rgb> = mesh
        .patches
        .iter()
        .map(|p| {
            p.elements
                .clone()
                .map(|j| unshot[j as usize] * mesh.elements[j as usize].area)
                .sum()
        })
        .collect();

    let mut cache = ColumnCache::new(mesh.patches.len(), n, settings.column_cache_limit);
    let mut stats = SolveStats::default();
    let mut ff_time = std::time::Duration::ZERO;
    let mut total_unshot: f32 = patch_unshot.iter().map(|u| power(*u)).sum();

    while stats.iterations < settings.max_iterations {
        let fraction = if emitted > 0.0 { total_unshot / emitted } else { 0.0 };
        stats.unshot_fraction = fraction;
        if fraction < settings.threshold {
            break;
        }
        if progress.cancelled() {
            stats.cancelled = true;
            break;
        }
        let Some(p) = brightest(&patch_unshot) else { break };
        let patch = &mesh.patches[p.0 as usize];
        let delta_b = patch_unshot[p.0 as usize] / patch.area;
        let delta_e: Rgb = patch
            .elements
            .clone()
            .map(|j| unshot_emission[j as usize] * mesh.elements[j as usize].area)
            .sum::<Rgb>()
            / patch.area;

        let t = Instant::now();
        let column = cache.column(p, engine, &mut stats.rays);
        ff_time += t.elapsed();

        // The shooter's unshot radiosity is gone; receivers gain ρ ΔB_p F_jp.
        for j in patch.elements.clone() {
            unshot[j as usize] = Rgb::ZERO;
            unshot_emission[j as usize] = Rgb::ZERO;
        }
        radiosity
            .par_iter_mut()
            .zip(unshot.par_iter_mut())
            .zip(irradiance.par_iter_mut())
            .zip(direct_irradiance.par_iter_mut())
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
        patch_unshot
            .par_iter_mut()
            .zip(mesh.patches.par_iter())
            .for_each(|(pu, q)| {
                *pu = q
                    .elements
                    .clone()
                    .map(|j| unshot[j as usize] * mesh.elements[j as usize].area)
                    .sum();
            });
        total_unshot = patch_unshot.iter().map(|u| power(*u)).sum();
        stats.iterations += 1;
        let fraction = if emitted > 0.0 { total_unshot / emitted } else { 0.0 };
        stats.history.push(fraction);
        stats.unshot_fraction = fraction;
        progress.update(stats.iterations, fraction);
    }
    stats.form_factor_time = ff_time;
    stats.solve_time = start.elapsed().saturating_sub(ff_time);
    stats.form_factor_bytes = cache.peak_bytes;
    let ambient = ambient_term(mesh, &unshot);
    Solution {
        radiosity,
        irradiance,
        direct_irradiance,
        light_power: sources.light_power,
        unshot,
        ambient,
        stats,
    }
}

/// The patch with the most unshot power, if any has some.
fn brightest(patch_unshot: &[Rgb]) -> Option<PatchId> {
    let (i, best) = patch_unshot
        .iter()
        .enumerate()
        .map(|(i, u)| (i, power(*u)))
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
