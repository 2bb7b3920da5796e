//! Global illumination by the radiosity method.
//!
//! The pipeline runs one way, each stage reading only the previous stage's output:
//!
//! ```text
//! SceneDescription ──prepare──▶ PreparedScene ──mesh──▶ Mesh ──form factors──▶ solve ──▶ Solution ──▶ render
//!  (editable, serde)           (world polygons, BVH)    (patches, elements)                (B per element) (images)
//! ```
//!
//! See `ARCHITECTURE.md` at the repository root for the module map and the designs we rejected.

pub mod color;
pub mod enums;
pub mod error;
pub mod export;
pub mod form_factor;
pub mod gallery;
pub mod geometry;
pub mod grid;
pub mod import;
pub mod mesh;
pub mod photometry;
pub mod pipeline;
pub mod prepared;
pub mod ray;
pub mod render;
pub mod scene;
pub mod solve;
/// Test scenes with known answers and reference form factors, for the crate's own tests, benches
/// and examples; not part of the supported API.
#[doc(hidden)]
pub mod testing;

pub use color::Rgb;
pub use error::{Location, SceneError};
