//! Form factors F_ij with visibility: the fraction of the energy leaving i that arrives at j.
//!
//! Engines answer two questions, one per solver family:
//! - a **column** for progressive refinement: F(element j → patch p) for every element j, the
//!   factor that spreads patch p's unshot radiosity to the receivers (ΔB_j = ρ_j ΔB_p F_jp);
//! - a **row** for the full matrix: F(element i → element j) for every element j.

pub mod analytic;
pub mod hemicube;
pub mod point_light;
pub mod ray_cast;

use crate::enums::FormFactorMethod;
use crate::mesh::{ElementId, Mesh, PatchId};
use crate::prepared::PreparedScene;

/// Settings shared by the form-factor engines.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FormFactorSettings {
    pub method: FormFactorMethod,
    /// Shadow rays per pair for ray-cast visibility; rounded to the nearest square ≥ 1.
    pub shadow_rays: u32,
    /// Ray-cast visibility: a pilot of a quarter of the rays first, the rest only for pairs the
    /// pilot finds partly visible ([`ray_cast::Source::adaptive`]).
    pub adaptive_shadow_rays: bool,
    /// Ray-cast visibility: pairs whose shaft no surface crosses take no shadow rays
    /// ([`crate::ray::shaft`]).
    pub shaft_culling: bool,
    /// Hemicube top-face resolution, pixels.
    pub hemicube_resolution: u32,
    pub seed: u64,
}

/// A form-factor engine over one prepared scene and its mesh.
pub trait FormFactorEngine: Sync {
    /// Writes F(element j → patch `p`) for every element j into `out` (one per element) and
    /// returns the number of shadow rays cast. Parallel inside.
    fn element_to_patch_column(&self, p: PatchId, out: &mut [f32]) -> u64;

    /// Writes F(element `i` → element j) for every element j into `out` and returns the number
    /// of shadow rays cast. Sequential: callers run rows in parallel.
    fn element_row(&self, i: ElementId, out: &mut [f32]) -> u64;
}

/// Builds the engine for `settings.method`.
pub fn engine<'a>(
    scene: &'a PreparedScene,
    mesh: &'a Mesh,
    settings: FormFactorSettings,
) -> Box<dyn FormFactorEngine + 'a> {
    match settings.method {
        FormFactorMethod::RayCast => Box::new(ray_cast::RayCastEngine::new(scene, mesh, settings)),
        FormFactorMethod::Hemicube => Box::new(hemicube::HemicubeEngine::new(scene, mesh, settings)),
    }
}

#[cfg(test)]
mod tests;
