//! Typed errors of the library. Every scene error carries a [`Location`]: the file, the line and
//! column where the source format can tell it, and the path of the object inside the scene.

use std::fmt;
use std::path::PathBuf;

/// Where in a scene a problem is.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Location {
    /// The scene file, if the scene came from one.
    pub file: Option<PathBuf>,
    /// 1-based line and column in the file, where known.
    pub line_column: Option<(usize, usize)>,
    /// Path of the offending value inside the scene and its object, e.g.
    /// `material[2].reflectance[0] (material "red")`.
    pub object: Option<String>,
}

impl Location {
    /// A location naming only an object path.
    pub fn object(path: impl Into<String>) -> Self {
        Location {
            object: Some(path.into()),
            ..Default::default()
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut wrote = false;
        if let Some(file) = &self.file {
            write!(f, "{}", file.display())?;
            wrote = true;
        }
        if let Some((line, column)) = self.line_column {
            write!(f, "{}{line}:{column}", if wrote { ":" } else { "line " })?;
            wrote = true;
        }
        if let Some(object) = &self.object {
            write!(f, "{}{object}", if wrote { ": " } else { "" })?;
            wrote = true;
        }
        if !wrote {
            f.write_str("<scene>")?;
        }
        Ok(())
    }
}

/// What is wrong with a value of an otherwise well-formed scene.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Invalid {
    #[error(
        "reflectance {value} is outside [0, 1): a surface cannot reflect all (or more than all) the light it receives"
    )]
    ReflectanceOutOfRange { value: f32 },
    #[error("emission {value} is negative")]
    NegativeEmission { value: f32 },
    #[error("{what} is not a finite number ({value})")]
    NonFinite { what: &'static str, value: f32 },
    #[error("polygon is degenerate: {reason}")]
    DegeneratePolygon { reason: String },
    #[error("polygon is not planar: vertex {vertex} is {distance_m:.3e} m off the plane of the others")]
    NonPlanarPolygon { vertex: usize, distance_m: f32 },
    #[error("polygon is not convex at vertex {vertex}")]
    NonConvexPolygon { vertex: usize },
    #[error("polygon is self-intersecting: its edge {first}–{first_end} crosses its edge {second}–{second_end}")]
    SelfIntersectingPolygon {
        first: usize,
        first_end: usize,
        second: usize,
        second_end: usize,
    },
    #[error(
        "vertex {vertex} has a coordinate {value:e} m, outside the supported range ±{limit:e} m (positions are single precision: far out, neighbouring vertices merge)"
    )]
    CoordinateOutOfRange { vertex: usize, value: f32, limit: f32 },
    #[error("unknown material `{name}`; defined materials: {known}")]
    UnknownMaterial { name: String, known: String },
    #[error("mesh `{file}` was not imported: load the scene with `load_file` or call `resolve_meshes`")]
    UnresolvedMesh { file: String },
    #[error("{kind} name `{name}` is defined twice")]
    DuplicateName { kind: &'static str, name: String },
    #[error("the scene has no emitter: no light, and no material with emission > 0 is used by any surface")]
    NoEmitter,
    #[error(
        "reflectance + specular + mirror + transmission = {total} in channel {channel}: a surface cannot scatter more light than it receives"
    )]
    NotEnergyConserving { channel: usize, total: f32 },
    #[error("`{first}` and `{second}` are both given; they are alternatives, give only one")]
    ConflictingKeys { first: &'static str, second: &'static str },
    #[error("give one of {allowed}")]
    MissingKey { allowed: &'static str },
    #[error("`{key}` applies only with {needs}")]
    KeyWithout { key: &'static str, needs: &'static str },
    #[error(
        "colour {value:?} must have non-negative channels and a positive luminance (0.2126 r + 0.7152 g + 0.0722 b) to carry lumens"
    )]
    ColorWithoutLuminance { value: [f32; 3] },
    #[error("light is invalid: {reason}")]
    BadLight { reason: String },
    #[error("the scene has no surfaces")]
    NoSurfaces,
    #[error("box is invalid: {reason}")]
    BadBox { reason: String },
    #[error("camera is invalid: {reason}")]
    BadCamera { reason: String },
    #[error("{what} must be {requirement}, got {value}")]
    OutOfRange {
        what: &'static str,
        requirement: &'static str,
        value: f64,
    },
}

/// Errors from reading and preparing a scene.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: cannot read", file = .file.display())]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{location}: {message}")]
    Syntax { location: Location, message: String },
    #[error("{location}: {kind}")]
    Invalid { location: Location, kind: Invalid },
    /// A mesh file (OBJ/MTL, glTF) that cannot be imported; `element` names the line (OBJ, MTL)
    /// or the mesh, primitive, accessor or buffer (glTF).
    #[error("{file}: {element}: {message}", file = .file.display())]
    Import {
        file: PathBuf,
        element: String,
        message: String,
    },
    #[error("unknown built-in scene `{name}`; built-in scenes: {known}")]
    UnknownBuiltin { name: String, known: String },
    #[error("generated scene `{name}`: size {size} is outside {min}..={max} elements")]
    GeneratorSize {
        name: String,
        size: usize,
        min: usize,
        max: usize,
    },
    #[error("scene `{name}` is not generated, so it takes no size; generated scenes: {generated}")]
    NotGenerated { name: String, generated: String },
    /// An error that came after warnings which may explain it (a missing MTL file): reads as
    /// the error; [`SceneError::warnings`] gives the warnings, to print first.
    #[error(transparent)]
    AfterWarnings(Box<Warned>),
    /// A light's IES file that cannot be read or is malformed (the source says where).
    #[error("light \"{light}\": bad IES file")]
    Ies {
        light: String,
        #[source]
        source: crate::photometry::ies::IesError,
    },
}

/// An error with the warnings issued before it (see [`SceneError::AfterWarnings`]).
#[derive(Debug)]
pub struct Warned {
    pub warnings: Vec<String>,
    pub error: SceneError,
}

impl std::fmt::Display for Warned {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.error.fmt(f)
    }
}

impl std::error::Error for Warned {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        std::error::Error::source(&self.error)
    }
}

impl SceneError {
    /// `self` with `warnings` (issued before it) attached; no change when there are none.
    pub fn after_warnings(self, warnings: &[String]) -> SceneError {
        if warnings.is_empty() {
            return self;
        }
        match self {
            SceneError::AfterWarnings(mut w) => {
                let mut all = warnings.to_vec();
                all.append(&mut w.warnings);
                w.warnings = all;
                SceneError::AfterWarnings(w)
            }
            error => SceneError::AfterWarnings(Box::new(Warned {
                warnings: warnings.to_vec(),
                error,
            })),
        }
    }

    /// The warnings issued before this error (empty for most errors).
    pub fn warnings(&self) -> &[String] {
        match self {
            SceneError::AfterWarnings(w) => &w.warnings,
            _ => &[],
        }
    }

    /// The error itself, without the warnings before it.
    pub fn without_warnings(&self) -> &SceneError {
        match self {
            SceneError::AfterWarnings(w) => &w.error,
            e => e,
        }
    }

    /// The semantic problem, if this is a validation error.
    pub fn invalid_kind(&self) -> Option<&Invalid> {
        match self.without_warnings() {
            SceneError::Invalid { kind, .. } => Some(kind),
            _ => None,
        }
    }

    /// The location, if the error has one.
    pub fn location(&self) -> Option<&Location> {
        match self.without_warnings() {
            SceneError::Syntax { location, .. } | SceneError::Invalid { location, .. } => Some(location),
            _ => None,
        }
    }
}

/// Errors from solving.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error(
        "the full form-factor matrix for {elements} elements needs {needed_bytes} bytes ({needed_gib:.1} GiB), more than the limit of {limit_bytes} bytes; use the progressive or hierarchical solver, or a larger element size"
    )]
    MatrixTooLarge {
        elements: usize,
        needed_bytes: u64,
        needed_gib: f64,
        limit_bytes: u64,
    },
    #[error(
        "{what} for {elements} elements needs {needed_bytes} bytes ({needed_gib:.1} GiB), but only {available_bytes} bytes ({available_gib:.1} GiB) are available; use the progressive or hierarchical solver, or a larger element size",
        needed_gib = crate::memory::gib(*.needed_bytes),
        available_gib = crate::memory::gib(*.available_bytes)
    )]
    OutOfMemory {
        what: &'static str,
        elements: usize,
        needed_bytes: u64,
        available_bytes: u64,
    },
    #[error(
        "{what} for {elements} elements needs {needed_bytes} bytes ({needed_gib:.1} GiB), and the system refused to allocate them (a memory limit such as `ulimit -v`, or too little free memory); use the progressive or hierarchical solver, or a larger element size",
        needed_gib = crate::memory::gib(*.needed_bytes)
    )]
    AllocationFailed {
        what: &'static str,
        elements: usize,
        needed_bytes: u64,
    },
    #[error("the mesh would have about {elements} elements, more than the limit of {limit}; use a larger element size")]
    MeshTooLarge { elements: u64, limit: u64 },
    #[error("the mesh has no elements")]
    EmptyMesh,
    #[error(transparent)]
    Discontinuity(#[from] DiscontinuityError),
    #[error("interrupted while assembling the form-factor matrix ({rows_done} of {rows} rows)")]
    Cancelled { rows_done: usize, rows: usize },
}

/// Errors of discontinuity meshing ([`crate::mesh::discontinuity`]). Defined here, below the
/// mesh stage, so that [`SolveError`] can carry it; the mesh module re-exports it.
#[derive(Debug, thiserror::Error)]
pub enum DiscontinuityError {
    #[error("discontinuity meshing: surface {surface} cannot be triangulated: {reason}")]
    Triangulation { surface: u32, reason: String },
}

/// Errors from writing images.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{file}: unsupported image extension (use .png, .exr or .hdr)", file = .file.display())]
    UnsupportedFormat { file: PathBuf },
    #[error("{file}: cannot encode image", file = .file.display())]
    Image {
        file: PathBuf,
        #[source]
        source: image::ImageError,
    },
    #[error("{file}: cannot write", file = .file.display())]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: the image needs {bytes} bytes to encode, more than the memory available", file = .file.display())]
    OutOfMemory { file: PathBuf, bytes: u64 },
    #[error("{file}: {pixels} pixels do not make a {width}×{height} image", file = .file.display())]
    PixelCount {
        file: PathBuf,
        pixels: usize,
        width: u32,
        height: u32,
    },
}
