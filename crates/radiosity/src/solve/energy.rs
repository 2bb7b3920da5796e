//! Where the emitted power went: absorbed by surfaces, still unshot, or escaped through the
//! scene's openings. In a closed scene escaped power is the form factors' error.

use crate::color::Rgb;
use crate::mesh::Mesh;

use super::Solution;

/// Power budget of a solution, W per channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyBalance {
    /// Σ E·A plus the point/spot lights' power.
    pub emitted: Rgb,
    /// Σ (1 − ρ)·H·A.
    pub absorbed: Rgb,
    /// Σ ΔB·A: power not yet distributed (or the matrix residual's).
    pub unshot: Rgb,
    /// emitted − absorbed − unshot: left the scene (open scenes) or lost to form-factor error.
    pub escaped: Rgb,
    /// Σ B·A: total power leaving all surfaces.
    pub radiated: Rgb,
}

impl EnergyBalance {
    pub fn of(mesh: &Mesh, solution: &Solution) -> Self {
        let mut b = EnergyBalance {
            emitted: Rgb::ZERO,
            absorbed: Rgb::ZERO,
            unshot: Rgb::ZERO,
            escaped: Rgb::ZERO,
            radiated: Rgb::ZERO,
        };
        for (i, e) in mesh.elements.iter().enumerate() {
            b.emitted += e.emission * e.area;
            b.absorbed += (Rgb::ONE - e.reflectance) * solution.irradiance[i] * e.area;
            b.unshot += solution.unshot[i] * e.area;
            b.radiated += solution.radiosity[i] * e.area;
        }
        b.emitted += solution.light_power;
        b.escaped = b.emitted - b.absorbed - b.unshot;
        b
    }
}
