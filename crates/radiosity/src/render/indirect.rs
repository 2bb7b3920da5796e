//! "Rendering after radiosity, step 2": the solution supplies indirect light only, interpolated
//! over the mesh; direct light from every source is re-traced per pixel (stratified shadow rays
//! to area lights: soft shadows; one ray to point lights: sharp shadows), so a coarse mesh still
//! gives crisp shadows. Specular surfaces are traced (the two-pass method).

use super::two_pass::{IndirectLight, TwoPass, TwoPassSettings};
use crate::mesh::Mesh;
use crate::prepared::PreparedScene;
use crate::solve::Solution;

/// The indirect-mode renderer.
pub fn renderer<'a>(
    scene: &'a PreparedScene,
    mesh: &'a Mesh,
    solution: &Solution,
    settings: TwoPassSettings,
) -> TwoPass<'a> {
    TwoPass::new(scene, mesh, solution, IndirectLight::Interpolated, settings)
}
