//! Rendering a solution: the solution is viewpoint independent, so one solve serves any number
//! of cameras.

pub mod camera;
pub mod display;
pub mod image;
pub mod lights;
pub mod optics;
pub mod path;
pub mod pixels;
pub mod trace;

pub use camera::CameraRays;
pub use display::{DisplayMesh, DisplaySettings};
pub use image::{Exposure, LinearImage};
