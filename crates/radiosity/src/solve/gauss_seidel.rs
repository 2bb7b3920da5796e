//! Gauss–Seidel iteration on (I − ρF) B = E: each B_i is updated in place from the newest
//! values of the others, B_i ← E_i + ρ_i Σ_{j≠i} F_ij B_j, converging in fewer sweeps than
//! Jacobi (Cohen & Greenberg 1985 used it for the hemicube radiosity matrix).

use std::time::Instant;

use super::matrix::{FormFactorMatrix, residual};
use super::{Progress, Solution, SolveSettings, SolveStats, ambient_term};
use crate::color::Rgb;
use crate::mesh::Mesh;

/// Sweeps until the residual power is below `settings.threshold` of the emitted power.
pub fn solve(mesh: &Mesh, f: &FormFactorMatrix, settings: &SolveSettings, progress: &dyn Progress) -> Solution {
    let start = Instant::now();
    let mut b: Vec<Rgb> = mesh.elements.iter().map(|e| e.emission).collect();
    let mut stats = SolveStats::default();
    let (mut r, mut irradiance, mut fraction) = residual(mesh, f, &b);
    while fraction >= settings.threshold && stats.iterations < settings.max_iterations {
        if progress.cancelled() {
            stats.cancelled = true;
            break;
        }
        for i in 0..f.n {
            let e = &mesh.elements[i];
            // F_ii = 0 for planar elements, so B_i's old value does not enter.
            b[i] = e.emission + e.reflectance * f.gather(i, &b);
        }
        (r, irradiance, fraction) = residual(mesh, f, &b);
        stats.iterations += 1;
        stats.history.push(fraction);
        progress.update(stats.iterations, fraction);
    }
    stats.unshot_fraction = fraction;
    stats.solve_time = start.elapsed();
    Solution {
        ambient: ambient_term(mesh, &r),
        radiosity: b,
        irradiance,
        unshot: r,
        stats,
    }
}
