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
pub mod compare;
pub mod enums;
pub mod error;
pub mod export;
pub mod form_factor;
pub mod gallery;
pub mod geometry;
pub mod grid;
pub mod import;
pub mod memory;
pub mod mesh;
pub mod options;
pub mod output;
pub mod photometry;
pub mod pipeline;
pub mod prepared;
pub mod ray;
pub mod render;
pub mod scene;
pub mod session;
pub mod solve;
/// Test scenes with known answers and reference form factors, for the crate's own tests, benches
/// and examples; not part of the supported API.
#[doc(hidden)]
pub mod testing;
pub mod validate;

pub use color::Rgb;
pub use enums::{FormFactorMethod, Meshing, PixelFilter, RenderMode, Shading, Solver, VertexRadiosity};
pub use error::{Location, SceneError, SolveError};
pub use mesh::{Mesh, MeshSettings};
pub use pipeline::{ImageSettings, RenderError, StageSettings};
pub use prepared::{Camera, PreparedScene};
pub use render::{Exposure, LinearImage, ShadingSettings, ToneMap};
pub use scene::{SceneDescription, load_file};
pub use session::{CancelToken, Event, Session, Snapshot, Status};
pub use solve::{Solution, SolveSettings};

/// Every error of the library, for callers that go through several stages (a scene loaded,
/// solved, rendered and saved). Each stage also has its own error type.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Prepare(#[from] prepared::PrepareError),
    /// The setting's error is in the message, not a `source()`, so that a printed chain does
    /// not repeat it.
    #[error("invalid settings: {0}")]
    Setting(options::SettingError),
    #[error(transparent)]
    Solve(#[from] SolveError),
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Resume(#[from] session::ResumeError),
    #[error(transparent)]
    SolutionFile(#[from] export::solution::SolutionFileError),
    #[error(transparent)]
    Export(#[from] export::ExportError),
    #[error(transparent)]
    Output(#[from] error::OutputError),
    #[error(transparent)]
    OutputPath(#[from] output::OutputPathError),
}

impl From<options::SettingError> for Error {
    fn from(e: options::SettingError) -> Self {
        Error::Setting(e)
    }
}
