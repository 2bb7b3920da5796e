//! The full n × n form-factor matrix F_ij over elements, for the matrix solvers. Its memory
//! grows as n²: assembly refuses, before allocating, a matrix larger than the limit.

use std::time::Instant;

use rayon::prelude::*;

use crate::color::Rgb;
use crate::error::SolveError;
use crate::form_factor::FormFactorEngine;
use crate::mesh::{ElementId, Mesh};

use super::{Progress, Solution, SolveSettings, SolveStats, Sources, ambient_term};

/// Dense row-major F_ij (f32).
pub struct FormFactorMatrix {
    pub n: usize,
    pub values: Vec<f32>,
    /// Shadow rays cast to assemble it.
    pub rays: u64,
}

impl FormFactorMatrix {
    /// Bytes the matrix for `n` elements needs.
    pub fn bytes_for(n: usize) -> u64 {
        (n as u64).saturating_mul(n as u64).saturating_mul(4)
    }

    /// Assembles every row with the engine, in parallel. Stops with [`SolveError::Cancelled`]
    /// if `progress` asks to.
    pub fn assemble(
        mesh: &Mesh,
        engine: &dyn FormFactorEngine,
        limit_bytes: u64,
        progress: &dyn Progress,
    ) -> Result<Self, SolveError> {
        let n = mesh.elements.len();
        let needed = Self::bytes_for(n);
        if needed > limit_bytes {
            return Err(SolveError::MatrixTooLarge {
                elements: n,
                needed_bytes: needed,
                needed_gib: needed as f64 / (1u64 << 30) as f64,
                limit_bytes,
            });
        }
        if let Some(available) = crate::memory::available_bytes()
            && needed > available
        {
            return Err(SolveError::OutOfMemory {
                what: "the full form-factor matrix",
                elements: n,
                needed_bytes: needed,
                available_bytes: available,
            });
        }
        // Fallible, so that a limit the check above cannot see (`ulimit -v`, a container's
        // cgroup, memory taken meanwhile) is an error rather than an abort.
        let mut values = Vec::new();
        values
            .try_reserve_exact(n * n)
            .map_err(|_| SolveError::AllocationFailed {
                what: "the full form-factor matrix",
                elements: n,
                needed_bytes: needed,
            })?;
        values.resize(n * n, 0.0f32);
        let done = std::sync::atomic::AtomicUsize::new(0);
        let rays = values
            .par_chunks_mut(n)
            .enumerate()
            .map(|(i, row)| {
                if progress.cancelled() {
                    return 0;
                }
                done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                engine.element_row(ElementId(i as u32), row)
            })
            .sum();
        let rows_done = done.into_inner();
        if rows_done < n {
            return Err(SolveError::Cancelled { rows_done, rows: n });
        }
        Ok(FormFactorMatrix { n, values, rays })
    }

    pub fn row(&self, i: usize) -> &[f32] {
        &self.values[i * self.n..(i + 1) * self.n]
    }

    pub fn bytes(&self) -> u64 {
        Self::bytes_for(self.n)
    }

    /// Σ_j F_ij B_j: the irradiance at element i, W/m².
    pub fn gather(&self, i: usize, b: &[Rgb]) -> Rgb {
        let mut sum = glam::DVec3::ZERO;
        for (f, bj) in self.row(i).iter().zip(b) {
            if *f != 0.0 {
                sum += (*bj * *f).as_dvec3();
            }
        }
        sum.as_vec3()
    }
}

/// Residual r = E + ρ (F B + H_light) − B per element, its power Σ|r|·A as a fraction of the
/// initial power, and the irradiance H = F B + H_light.
pub(crate) fn residual(mesh: &Mesh, f: &FormFactorMatrix, sources: &Sources, b: &[Rgb]) -> (Vec<Rgb>, Vec<Rgb>, f32) {
    let irradiance: Vec<Rgb> = (0..f.n)
        .into_par_iter()
        .map(|i| f.gather(i, b) + sources.light_irradiance[i])
        .collect();
    let r: Vec<Rgb> = mesh
        .elements
        .iter()
        .zip(&irradiance)
        .zip(b)
        .map(|((e, h), b)| (e.emission + e.reflectance * *h - *b).abs())
        .collect();
    let emitted = sources.initial_power(mesh);
    let res: f32 = mesh
        .elements
        .iter()
        .zip(&r)
        .map(|(e, r)| super::power(*r) * e.area)
        .sum();
    (r, irradiance, if emitted > 0.0 { res / emitted } else { 0.0 })
}

/// The sweep loop of the matrix solvers: from B = E, `sweep(B, F·B)` updates B until the
/// residual power falls below `settings.threshold` of the emitted power, the sweep limit is
/// reached, or the caller cancels. Records the residual after every sweep.
pub(crate) fn iterate(
    mesh: &Mesh,
    f: &FormFactorMatrix,
    sources: &Sources,
    settings: &SolveSettings,
    progress: &dyn Progress,
    mut sweep: impl FnMut(&mut Vec<Rgb>, &[Rgb]),
) -> Solution {
    let mut sweeps = Sweeps::new(mesh, f, sources);
    while sweeps.step(mesh, f, sources, settings, progress, &mut sweep) {
        progress.update(sweeps.stats.iterations, sweeps.stats.unshot_fraction);
    }
    sweeps.solution(mesh, f, sources)
}

/// The state of a matrix solver between sweeps: the iterate B, its residual and irradiance.
pub struct Sweeps {
    b: Vec<Rgb>,
    r: Vec<Rgb>,
    irradiance: Vec<Rgb>,
    /// Sweeps so far, the residual history and the time spent sweeping.
    pub stats: SolveStats,
}

impl Sweeps {
    /// B = E + ρ H_light, before the first sweep.
    pub fn new(mesh: &Mesh, f: &FormFactorMatrix, sources: &Sources) -> Self {
        let start = Instant::now();
        let b = sources.initial_radiosity(mesh);
        let (r, irradiance, fraction) = residual(mesh, f, sources, &b);
        let stats = SolveStats {
            unshot_fraction: fraction,
            solve_time: start.elapsed(),
            ..SolveStats::default()
        };
        Sweeps {
            b,
            r,
            irradiance,
            stats,
        }
    }

    /// The state after `stats.iterations` sweeps that gave `b`: sweeping on gives exactly what
    /// the solve would have given had it not stopped.
    pub fn resume(mesh: &Mesh, f: &FormFactorMatrix, sources: &Sources, b: Vec<Rgb>, stats: SolveStats) -> Self {
        let (r, irradiance, fraction) = residual(mesh, f, sources, &b);
        Sweeps {
            b,
            r,
            irradiance,
            stats: SolveStats {
                unshot_fraction: fraction,
                cancelled: false,
                ..stats
            },
        }
    }

    /// The residual again after the mesh's reflectances changed: sweeping on from the current B
    /// converges to the new solution.
    pub fn reflectance_changed(&mut self, mesh: &Mesh, f: &FormFactorMatrix, sources: &Sources) {
        let fraction;
        (self.r, self.irradiance, fraction) = residual(mesh, f, sources, &self.b);
        self.stats.unshot_fraction = fraction;
    }

    /// One sweep `sweep(B, F·B)`, unless the residual is below the threshold, the sweep limit
    /// is reached or `progress` asks to stop; returns whether it swept.
    pub fn step(
        &mut self,
        mesh: &Mesh,
        f: &FormFactorMatrix,
        sources: &Sources,
        settings: &SolveSettings,
        progress: &dyn Progress,
        sweep: &mut dyn FnMut(&mut Vec<Rgb>, &[Rgb]),
    ) -> bool {
        let stats = &mut self.stats;
        if stats.unshot_fraction < settings.threshold || stats.iterations >= settings.max_iterations {
            return false;
        }
        if progress.cancelled() {
            stats.cancelled = true;
            return false;
        }
        stats.cancelled = false;
        let start = Instant::now();
        sweep(&mut self.b, &self.irradiance);
        let fraction;
        (self.r, self.irradiance, fraction) = residual(mesh, f, sources, &self.b);
        stats.iterations += 1;
        stats.history.push(fraction);
        stats.unshot_fraction = fraction;
        stats.solve_time += start.elapsed();
        true
    }

    /// The solution as it stands; the residual stands in for the unshot radiosity.
    pub fn solution(&self, mesh: &Mesh, f: &FormFactorMatrix, sources: &Sources) -> Solution {
        let emission: Vec<Rgb> = mesh.elements.iter().map(|e| e.emission).collect();
        let direct_irradiance = (0..f.n)
            .into_par_iter()
            .map(|i| f.gather(i, &emission) + sources.light_irradiance[i])
            .collect();
        Solution {
            ambient: ambient_term(mesh, &self.r),
            radiosity: self.b.clone(),
            irradiance: self.irradiance.clone(),
            direct_irradiance,
            light_power: sources.light_power,
            unshot: self.r.clone(),
            stats: self.stats.clone(),
        }
    }
}
