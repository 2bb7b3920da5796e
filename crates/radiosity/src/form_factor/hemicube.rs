//! Hemicube form factors (Cohen & Greenberg 1985). Placeholder until the rasterizer lands.

use super::{FormFactorEngine, FormFactorSettings};
use crate::mesh::{ElementId, Mesh, PatchId};
use crate::prepared::PreparedScene;

/// Hemicube engine.
pub struct HemicubeEngine<'a> {
    _scene: &'a PreparedScene,
    _mesh: &'a Mesh,
    _settings: FormFactorSettings,
}

impl<'a> HemicubeEngine<'a> {
    pub fn new(scene: &'a PreparedScene, mesh: &'a Mesh, settings: FormFactorSettings) -> Self {
        HemicubeEngine {
            _scene: scene,
            _mesh: mesh,
            _settings: settings,
        }
    }
}

impl FormFactorEngine for HemicubeEngine<'_> {
    fn element_to_patch_column(&self, _p: PatchId, _out: &mut [f32]) -> u64 {
        0
    }
    fn element_row(&self, _i: ElementId, _out: &mut [f32]) -> u64 {
        0
    }
}
