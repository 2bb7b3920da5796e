//! Where the emitted power went: absorbed by surfaces, still unshot, escaped through the
//! scene's openings (toward no surface, by [`Openings`]), and the rest, the form factors'
//! deficit: with exact form factors every element's row sums to one minus its open fraction,
//! so what is left is discretisation error (positive: power lost, negative: power created).

use crate::color::Rgb;
use crate::mesh::Mesh;
use crate::prepared::PreparedScene;

use super::openings::Openings;
use super::{Solution, power_of};

/// A deficit above this fraction of the emitted power gets a warning.
pub const DEFICIT_WARNING: f32 = 0.01;

/// Power budget of a solution, W per channel: emitted = absorbed + unshot + escaped + deficit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnergyBalance {
    /// Σ E·A plus the point/spot lights' power.
    pub emitted: Rgb,
    /// Σ (1 − ρ)·H·A.
    pub absorbed: Rgb,
    /// Σ ΔB·A: power not yet distributed (or the matrix residual's).
    pub unshot: Rgb,
    /// Left through openings: Σ open·(B − ΔB)·A (the power each element has sent) plus each
    /// light's power times its open fraction. Zero in a closed scene.
    pub escaped: Rgb,
    /// emitted − absorbed − unshot − escaped: lost (> 0) or created (< 0) by the form factors'
    /// discretisation.
    pub deficit: Rgb,
    /// Σ B·A: total power leaving all surfaces.
    pub radiated: Rgb,
}

impl EnergyBalance {
    /// The balance, casting rays for the scene's openings.
    pub fn of(scene: &PreparedScene, mesh: &Mesh, solution: &Solution) -> Self {
        Self::with_openings(mesh, solution, &Openings::of(scene, mesh))
    }

    /// The balance with openings already found for this mesh and the scene's lights.
    pub fn with_openings(mesh: &Mesh, solution: &Solution, openings: &Openings) -> Self {
        let mut b = EnergyBalance {
            emitted: Rgb::ZERO,
            absorbed: Rgb::ZERO,
            unshot: Rgb::ZERO,
            escaped: Rgb::ZERO,
            deficit: Rgb::ZERO,
            radiated: Rgb::ZERO,
        };
        for (i, e) in mesh.elements.iter().enumerate() {
            b.emitted += e.emission * e.area;
            b.absorbed += (Rgb::ONE - e.reflectance) * solution.irradiance[i] * e.area;
            b.unshot += solution.unshot[i] * e.area;
            b.radiated += solution.radiosity[i] * e.area;
            let sent = (solution.radiosity[i] - solution.unshot[i]).max(Rgb::ZERO);
            b.escaped += sent * (e.area * openings.elements[i]);
        }
        b.emitted += solution.light_power;
        b.escaped += solution.light_power * openings.light_share;
        b.deficit = b.emitted - b.absorbed - b.unshot - b.escaped;
        b
    }

    /// `x` as a percentage of the emitted power (channel sums).
    pub fn percent(&self, x: Rgb) -> f32 {
        100.0 * power_of(x) / power_of(self.emitted).max(f32::MIN_POSITIVE)
    }

    /// The warning for a deficit over [`DEFICIT_WARNING`] of the emitted power, if any.
    pub fn deficit_warning(&self) -> Option<String> {
        let pct = self.percent(self.deficit);
        (pct.abs() > 100.0 * DEFICIT_WARNING).then(|| {
            format!(
                "the form factors {} {:.1} % of the emitted power (discretisation error, not light through openings): refine the mesh (a smaller --element-size / element_size) or use --meshing discontinuity",
                if pct > 0.0 { "lose" } else { "create" },
                pct.abs()
            )
        })
    }
}
