//! Gauss–Seidel iteration on (I − ρF) B = E: each B_i is updated in place from the newest
//! values of the others, B_i ← E_i + ρ_i Σ_{j≠i} F_ij B_j, converging in fewer sweeps than
//! Jacobi (Cohen & Greenberg 1985 used it for the hemicube radiosity matrix).

use super::matrix::{FormFactorMatrix, iterate};
use super::{Progress, Solution, SolveSettings, Sources};
use crate::color::Rgb;
use crate::mesh::Mesh;

/// Sweeps until the residual power is below `settings.threshold` of the emitted power.
pub fn solve(
    mesh: &Mesh,
    f: &FormFactorMatrix,
    sources: &Sources,
    settings: &SolveSettings,
    progress: &dyn Progress,
) -> Solution {
    iterate(mesh, f, sources, settings, progress, |b, _| update(mesh, f, sources, b))
}

/// One Gauss–Seidel sweep over the elements in order, in place.
pub fn update(mesh: &Mesh, f: &FormFactorMatrix, sources: &Sources, b: &mut [Rgb]) {
    for (i, e) in mesh.elements.iter().enumerate() {
        // F_ii = 0 for planar elements, so B_i's old value does not enter.
        b[i] = e.emission + e.reflectance * (f.gather(i, b) + sources.light_irradiance[i]);
    }
}
