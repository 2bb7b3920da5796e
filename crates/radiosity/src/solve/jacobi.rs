//! Jacobi iteration on (I − ρF) B = E: B⁽ᵏ⁺¹⁾ = E + ρ F B⁽ᵏ⁾. Starting from B⁽⁰⁾ = E, sweep k
//! adds exactly the k-th bounce of light, so k sweeps give the k-bounce solution.

use rayon::prelude::*;

use super::matrix::{FormFactorMatrix, iterate};
use super::{Progress, Solution, SolveSettings, Sources};
use crate::color::Rgb;
use crate::mesh::Mesh;

/// Iterates until the residual power is below `settings.threshold` of the emitted power.
pub fn solve(
    mesh: &Mesh,
    f: &FormFactorMatrix,
    sources: &Sources,
    settings: &SolveSettings,
    progress: &dyn Progress,
) -> Solution {
    iterate(mesh, f, sources, settings, progress, |b, irradiance| {
        update(mesh, b, irradiance)
    })
}

/// One Jacobi sweep: B ← E + ρ H with H = F B of the previous iterate.
pub fn update(mesh: &Mesh, b: &mut Vec<Rgb>, irradiance: &[Rgb]) {
    *b = sweep(mesh, irradiance);
}

/// One Jacobi update from the irradiance H = F B of the previous iterate.
fn sweep(mesh: &Mesh, irradiance: &[Rgb]) -> Vec<Rgb> {
    mesh.elements
        .par_iter()
        .zip(irradiance.par_iter())
        .map(|(e, h)| e.emission + e.reflectance * *h)
        .collect()
}

/// Exactly `bounces` Jacobi sweeps from B = E: the radiosity of light that has bounced at most
/// that many times (the lecture's L_e + T L_e + … + Tᵏ L_e).
/// Point and spot lights arrive with the first bounce.
pub fn bounce_limited(mesh: &Mesh, f: &FormFactorMatrix, sources: &Sources, bounces: usize) -> Vec<Rgb> {
    let mut b: Vec<Rgb> = mesh.elements.iter().map(|e| e.emission).collect();
    for _ in 0..bounces {
        let h: Vec<Rgb> = (0..f.n)
            .into_par_iter()
            .map(|i| f.gather(i, &b) + sources.light_irradiance[i])
            .collect();
        b = sweep(mesh, &h);
    }
    b
}
