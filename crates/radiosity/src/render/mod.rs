//! Rendering a solution: the solution is viewpoint independent, so one solve serves any number
//! of cameras.

pub mod camera;
pub mod display;
pub mod filter;
pub mod gather;
pub mod image;
pub mod indirect;
pub mod lights;
pub mod optics;
pub mod overlay;
pub mod path;
pub mod pixels;
pub mod trace;
pub mod two_pass;
pub mod whitted;

pub use camera::CameraRays;
pub use display::{DisplayMesh, DisplaySettings};
pub use image::{Exposure, LinearImage, ToneMap};

/// How element radiosities become displayed values: the display stage's settings of a solve,
/// used by images, exports and lightmaps alike.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShadingSettings {
    pub shading: crate::enums::Shading,
    /// Gouraud vertex values: averaged from the elements, gathered at each vertex, direct light at
    /// each vertex and the rest averaged, or (the default) `auto`: direct where that is cheap.
    pub vertex_radiosity: crate::enums::VertexRadiosity,
    /// Seed of the vertex gather's shadow rays and of pixel jitter.
    pub seed: u64,
    /// Pixel reconstruction filter of every render mode.
    pub filter: filter::Filter,
}

impl Default for ShadingSettings {
    /// The scene file's defaults.
    fn default() -> Self {
        ShadingSettings {
            shading: crate::enums::Shading::Gouraud,
            vertex_radiosity: crate::enums::VertexRadiosity::Auto,
            seed: 1,
            filter: filter::Filter::default(),
        }
    }
}
