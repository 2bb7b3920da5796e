//! Rendering a solution: the solution is viewpoint independent, so one solve serves any number
//! of cameras.

pub mod camera;
pub mod display;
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
