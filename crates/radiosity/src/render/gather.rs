//! "Rendering after radiosity, step 4": final gather. Direct light is re-traced per pixel and
//! indirect light is gathered over the hemisphere with the solution's reflected radiosity as
//! emission, every patch a light source (Reichert 1992; Lischinski et al. 1993), so a coarse mesh
//! suffices. Specular surfaces are traced (the two-pass method).

use super::two_pass::{IndirectLight, TwoPass, TwoPassSettings};
use crate::mesh::Mesh;
use crate::prepared::PreparedScene;
use crate::solve::Solution;

/// The final-gather renderer.
pub fn renderer<'a>(
    scene: &'a PreparedScene,
    mesh: &'a Mesh,
    solution: &Solution,
    settings: TwoPassSettings,
) -> TwoPass<'a> {
    TwoPass::new(scene, mesh, solution, IndirectLight::Gathered, settings)
}
