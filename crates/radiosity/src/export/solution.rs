//! Saved solutions: the `.radsol` format, version 2 (version 1 files are read too).
//!
//! A `.radsol` file holds everything needed to show a solve again without solving: the mesh, the
//! per-element fields of the [`Solution`], its key statistics, and the [`SceneDescription`] it came
//! from (with the options it was solved with), so the ray-traced modes can rebuild the prepared
//! scene. The full description is in `docs/radsol.md`; in short, all integers little-endian:
//!
//! ```text
//! offset size  field
//!      0    6  magic  b"RADSOL"
//!      6    4  u32    format version (2; 1 has no checkpoint section)
//!     10    4  u32    vertex count
//!     14    4  u32    element count
//!     18    4  u32    patch count
//!     22    8  u64    payload length in bytes
//!     30    4  u32    CRC-32 (IEEE, as in zip/PNG) of the payload
//!     34    …  payload: a postcard-encoded `Body` (serde, varint integers, f32 as 4 raw LE bytes),
//!                then (version 2) an `Option` of the checkpoint record of an unfinished solve
//! ```
//!
//! The header's counts are checked against [`MAX_ELEMENTS`], [`MAX_VERTICES`] and
//! [`MAX_PATCHES`] before anything is decoded, the payload length against the file length, and the
//! checksum against the payload; after decoding, every array length must match the header, every
//! number must be finite, every index in range, and [`Mesh::validate`] must pass. Any failure is
//! a [`SolutionFileError`]; reading never panics on a bad file.
//!
//! The scene description is stored as JSON text inside the payload: its enums are internally
//! tagged (`type = "box"`), which non-self-describing encodings such as postcard cannot read back.
//!
//! Writing is atomic: the bytes go to a temporary file in the destination's folder, are flushed to
//! disk (`fsync`), and the file is renamed over the destination.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::color::Rgb;
use crate::mesh::{Element, Mesh, Patch, PatchId, VertexId};
use crate::prepared::{PreparedScene, SurfaceId};
use crate::scene::SceneDescription;
use crate::solve::{Solution, SolveStats};

/// The six bytes every `.radsol` file starts with.
pub const MAGIC: [u8; 6] = *b"RADSOL";
/// The format version this build writes; it reads this one and version 1.
pub const VERSION: u32 = 2;
/// Length of the fixed header, bytes.
pub const HEADER_LEN: usize = 34;
/// Most elements a file may declare (refused before anything is allocated).
pub const MAX_ELEMENTS: u32 = 50_000_000;
/// Most vertices a file may declare.
pub const MAX_VERTICES: u32 = 4 * MAX_ELEMENTS;
/// Most patches a file may declare (a patch holds at least one element).
pub const MAX_PATCHES: u32 = MAX_ELEMENTS;
/// Most corners of a patch polygon.
pub const MAX_PATCH_CORNERS: usize = 64;

/// What a `.radsol` file holds, decoded and checked.
#[derive(Clone, Debug, PartialEq)]
pub struct SavedSolution {
    /// The scene as solved (scene file plus the command line's overrides).
    pub scene: SceneDescription,
    /// Number of surfaces of the prepared scene the mesh was made from.
    pub surface_count: u32,
    pub mesh: Mesh,
    pub solution: Solution,
    /// What an unfinished solve needs to go on (`None`: the solve finished).
    pub checkpoint: Option<Checkpoint>,
}

/// The state of an unfinished solve beyond its [`Solution`]: with it, a resumed progressive
/// solve goes on bit for bit as if it had not stopped.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// Emission each element has not shot yet, W/m² (progressive refinement's direct-light
    /// bookkeeping; empty for the other solvers).
    pub unshot_emission: Vec<Rgb>,
}

impl SavedSolution {
    /// Prepares the stored scene and checks that it matches the mesh (same number of surfaces).
    pub fn prepare(&self, backend: crate::ray::RayBackend) -> Result<PreparedScene, SolutionFileError> {
        let scene =
            PreparedScene::with_backend(&self.scene, backend).map_err(|e| SolutionFileError::Scene(e.to_string()))?;
        if scene.surfaces.len() != self.surface_count as usize {
            return Err(SolutionFileError::SceneMismatch {
                scene_surfaces: scene.surfaces.len(),
                mesh_surfaces: self.surface_count as usize,
            });
        }
        Ok(scene)
    }
}

/// Errors reading or writing a `.radsol` file.
#[derive(Debug, thiserror::Error)]
pub enum SolutionFileError {
    #[error("{file}", file = .file.display())]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("not a radiosity solution file (it does not start with `RADSOL`)")]
    NotASolution,
    #[error("solution file format version {found} is not supported (this build reads versions 1 to {supported})")]
    UnsupportedVersion { found: u32, supported: u32 },
    #[error("solution file is truncated: {expected} bytes expected, {actual} present")]
    Truncated { expected: u64, actual: u64 },
    #[error("solution file has {extra} bytes after its payload")]
    TrailingBytes { extra: u64 },
    #[error("solution file declares {count} {what}, more than the limit of {limit}")]
    TooLarge { what: &'static str, count: u64, limit: u64 },
    #[error("solution file is corrupt: payload checksum {actual:#010x} does not match the header's {expected:#010x}")]
    Checksum { expected: u32, actual: u32 },
    #[error("solution file is corrupt: cannot decode its payload: {0}")]
    Decode(String),
    #[error("solution file is inconsistent: {what} has {actual} entries, {expected} expected")]
    LengthMismatch {
        what: &'static str,
        expected: u64,
        actual: u64,
    },
    #[error("solution file is inconsistent: {0}")]
    Invalid(String),
    #[error("solution file's mesh is invalid: {0}")]
    InvalidMesh(String),
    #[error("solution file's scene is invalid: {0}")]
    Scene(String),
    #[error("solution file's scene has {scene_surfaces} surfaces but its mesh was made from {mesh_surfaces}")]
    SceneMismatch {
        scene_surfaces: usize,
        mesh_surfaces: usize,
    },
    #[error("cannot encode the solution: {0}")]
    Encode(String),
}

// ---- The payload's serde model (mirror structs, so the file layout does not follow the library's
// types by accident). Field order is the encoding order; changing it needs a new version.

#[derive(Serialize, Deserialize)]
struct Body {
    /// The scene description as JSON.
    scene_json: String,
    surface_count: u32,
    vertices: Vec<[f32; 3]>,
    elements: Vec<ElementRecord>,
    patches: Vec<PatchRecord>,
    radiosity: Vec<[f32; 3]>,
    irradiance: Vec<[f32; 3]>,
    direct_irradiance: Vec<[f32; 3]>,
    unshot: Vec<[f32; 3]>,
    ambient: [f32; 3],
    light_power: [f32; 3],
    stats: StatsRecord,
}

#[derive(Serialize, Deserialize)]
struct ElementRecord {
    corners: [u32; 4],
    corner_count: u8,
    center: [f32; 3],
    normal: [f32; 3],
    area: f32,
    patch: u32,
    surface: u32,
    reflectance: [f32; 3],
    emission: [f32; 3],
    /// Adaptive subdivision level.
    level: u8,
    /// Hanging edge-midpoint vertex per edge, `u32::MAX` for none.
    hanging: [u32; 4],
}

#[derive(Serialize, Deserialize)]
struct PatchRecord {
    polygon: Vec<[f32; 3]>,
    center: [f32; 3],
    normal: [f32; 3],
    area: f32,
    surface: u32,
    elements_start: u32,
    elements_end: u32,
    reflectance: [f32; 3],
    emission: [f32; 3],
}

#[derive(Serialize, Deserialize)]
struct StatsRecord {
    iterations: u64,
    form_factor_time_ns: u64,
    solve_time_ns: u64,
    rays: u64,
    unshot_fraction: f32,
    history: Vec<f32>,
    form_factor_bytes: u64,
    cancelled: bool,
}

#[derive(Serialize, Deserialize)]
struct CheckpointRecord {
    unshot_emission: Vec<[f32; 3]>,
}

fn arr(v: Rgb) -> [f32; 3] {
    v.to_array()
}

fn arrs(v: &[Rgb]) -> Vec<[f32; 3]> {
    v.iter().map(|c| c.to_array()).collect()
}

fn nanos(d: Duration) -> u64 {
    d.as_nanos().min(u64::MAX as u128) as u64
}

/// Encodes a finished solve as the bytes of a `.radsol` file.
pub fn encode(
    scene: &SceneDescription,
    prepared: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
) -> Result<Vec<u8>, SolutionFileError> {
    encode_with(scene, prepared, mesh, solution, None)
}

/// Encodes a solve, unfinished when `checkpoint` is given.
pub fn encode_with(
    scene: &SceneDescription,
    prepared: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
    checkpoint: Option<&Checkpoint>,
) -> Result<Vec<u8>, SolutionFileError> {
    let n = mesh.elements.len();
    if let Some(c) = checkpoint {
        let len = c.unshot_emission.len();
        if len != 0 && len != n {
            return Err(SolutionFileError::LengthMismatch {
                what: "unshot_emission",
                expected: n as u64,
                actual: len as u64,
            });
        }
    }
    for (what, len) in [
        ("radiosity", solution.radiosity.len()),
        ("irradiance", solution.irradiance.len()),
        ("direct_irradiance", solution.direct_irradiance.len()),
        ("unshot", solution.unshot.len()),
    ] {
        if len != n {
            return Err(SolutionFileError::LengthMismatch {
                what,
                expected: n as u64,
                actual: len as u64,
            });
        }
    }
    check_count("elements", n as u64, MAX_ELEMENTS)?;
    check_count("vertices", mesh.vertices.len() as u64, MAX_VERTICES)?;
    check_count("patches", mesh.patches.len() as u64, MAX_PATCHES)?;
    let s = &solution.stats;
    let body = Body {
        scene_json: serde_json::to_string(scene).map_err(|e| SolutionFileError::Encode(e.to_string()))?,
        surface_count: prepared.surfaces.len() as u32,
        vertices: arrs(&mesh.vertices),
        elements: mesh
            .elements
            .iter()
            .enumerate()
            .map(|(i, e)| ElementRecord {
                level: e.level,
                hanging: mesh
                    .hanging
                    .get(i)
                    .map_or([u32::MAX; 4], |h| h.map(|m| m.map_or(u32::MAX, |v| v.0))),
                corners: e.corners.map(|v| v.0),
                corner_count: e.corner_count,
                center: arr(e.center),
                normal: arr(e.normal),
                area: e.area,
                patch: e.patch.0,
                surface: e.surface.0,
                reflectance: arr(e.reflectance),
                emission: arr(e.emission),
            })
            .collect(),
        patches: mesh
            .patches
            .iter()
            .map(|p| PatchRecord {
                polygon: arrs(&p.polygon),
                center: arr(p.center),
                normal: arr(p.normal),
                area: p.area,
                surface: p.surface.0,
                elements_start: p.elements.start,
                elements_end: p.elements.end,
                reflectance: arr(p.reflectance),
                emission: arr(p.emission),
            })
            .collect(),
        radiosity: arrs(&solution.radiosity),
        irradiance: arrs(&solution.irradiance),
        direct_irradiance: arrs(&solution.direct_irradiance),
        unshot: arrs(&solution.unshot),
        ambient: arr(solution.ambient),
        light_power: arr(solution.light_power),
        stats: StatsRecord {
            iterations: s.iterations as u64,
            form_factor_time_ns: nanos(s.form_factor_time),
            solve_time_ns: nanos(s.solve_time),
            rays: s.rays,
            unshot_fraction: s.unshot_fraction,
            history: s.history.clone(),
            form_factor_bytes: s.form_factor_bytes,
            cancelled: s.cancelled,
        },
    };
    let record = checkpoint.map(|c| CheckpointRecord {
        unshot_emission: arrs(&c.unshot_emission),
    });
    let payload = postcard::to_allocvec(&(body, record)).map_err(|e| SolutionFileError::Encode(e.to_string()))?;
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(mesh.vertices.len() as u32).to_le_bytes());
    out.extend_from_slice(&(n as u32).to_le_bytes());
    out.extend_from_slice(&(mesh.patches.len() as u32).to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Writes a solve to `path` atomically (temporary file in the same folder, fsync, rename).
pub fn write(
    path: &Path,
    scene: &SceneDescription,
    prepared: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
) -> Result<(), SolutionFileError> {
    write_with(path, scene, prepared, mesh, solution, None)
}

/// [`write()`] of a solve, unfinished when `checkpoint` is given.
pub fn write_with(
    path: &Path,
    scene: &SceneDescription,
    prepared: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
    checkpoint: Option<&Checkpoint>,
) -> Result<(), SolutionFileError> {
    let bytes = encode_with(scene, prepared, mesh, solution, checkpoint)?;
    write_atomically(path, &bytes).map_err(|source| SolutionFileError::Io {
        file: path.to_path_buf(),
        source,
    })
}

/// Writes `bytes` to `path` atomically: [`crate::output::write_atomically`].
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    crate::output::write_bytes_atomically(path, bytes)
}

/// Reads and checks a `.radsol` file.
pub fn read(path: &Path) -> Result<SavedSolution, SolutionFileError> {
    let bytes = std::fs::read(path).map_err(|source| SolutionFileError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    decode(&bytes)
}

fn check_count(what: &'static str, count: u64, limit: u32) -> Result<(), SolutionFileError> {
    if count > limit as u64 {
        return Err(SolutionFileError::TooLarge {
            what,
            count,
            limit: limit as u64,
        });
    }
    Ok(())
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

/// Decodes and checks the bytes of a `.radsol` file.
pub fn decode(bytes: &[u8]) -> Result<SavedSolution, SolutionFileError> {
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        return Err(SolutionFileError::NotASolution);
    }
    if bytes.len() < 10 {
        return Err(SolutionFileError::Truncated {
            expected: HEADER_LEN as u64,
            actual: bytes.len() as u64,
        });
    }
    let version = u32_at(bytes, 6);
    if version != VERSION && version != 1 {
        return Err(SolutionFileError::UnsupportedVersion {
            found: version,
            supported: VERSION,
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(SolutionFileError::Truncated {
            expected: HEADER_LEN as u64,
            actual: bytes.len() as u64,
        });
    }
    let (nv, ne, np) = (u32_at(bytes, 10), u32_at(bytes, 14), u32_at(bytes, 18));
    check_count("elements", ne as u64, MAX_ELEMENTS)?;
    check_count("vertices", nv as u64, MAX_VERTICES)?;
    check_count("patches", np as u64, MAX_PATCHES)?;
    let payload_len = u64::from_le_bytes(bytes[22..30].try_into().expect("8 bytes"));
    let expected_crc = u32_at(bytes, 30);
    let available = (bytes.len() - HEADER_LEN) as u64;
    if payload_len > available {
        return Err(SolutionFileError::Truncated {
            // A hostile length near u64::MAX must not overflow.
            expected: (HEADER_LEN as u64).saturating_add(payload_len),
            actual: bytes.len() as u64,
        });
    }
    if payload_len < available {
        return Err(SolutionFileError::TrailingBytes {
            extra: available - payload_len,
        });
    }
    let payload = &bytes[HEADER_LEN..];
    let actual_crc = crc32fast::hash(payload);
    if actual_crc != expected_crc {
        return Err(SolutionFileError::Checksum {
            expected: expected_crc,
            actual: actual_crc,
        });
    }
    // postcard pre-allocates at most a small, bounded amount per length prefix (serde's cautious
    // size hint), so a hostile length cannot make it allocate before the bytes are there.
    let (body, rest): (Body, &[u8]) =
        postcard::take_from_bytes(payload).map_err(|e| SolutionFileError::Decode(e.to_string()))?;
    let (record, rest): (Option<CheckpointRecord>, &[u8]) = if version == 1 {
        (None, rest)
    } else {
        postcard::take_from_bytes(rest).map_err(|e| SolutionFileError::Decode(e.to_string()))?
    };
    if !rest.is_empty() {
        return Err(SolutionFileError::TrailingBytes {
            extra: rest.len() as u64,
        });
    }
    let mut saved = from_body(body, nv, ne, np)?;
    if let Some(r) = record {
        let len = r.unshot_emission.len();
        if len != 0 {
            expect_len("unshot_emission", len, ne)?;
        }
        finite_all("unshot emission of element", &r.unshot_emission)?;
        saved.checkpoint = Some(Checkpoint {
            unshot_emission: r.unshot_emission.into_iter().map(Rgb::from).collect(),
        });
    }
    Ok(saved)
}

fn expect_len(what: &'static str, actual: usize, expected: u32) -> Result<(), SolutionFileError> {
    if actual != expected as usize {
        return Err(SolutionFileError::LengthMismatch {
            what,
            expected: expected as u64,
            actual: actual as u64,
        });
    }
    Ok(())
}

fn finite(what: &str, index: usize, values: &[f32]) -> Result<(), SolutionFileError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(SolutionFileError::Invalid(format!("{what} {index} is not finite")))
    }
}

fn finite_all(what: &str, values: &[[f32; 3]]) -> Result<(), SolutionFileError> {
    for (i, v) in values.iter().enumerate() {
        finite(what, i, v)?;
    }
    Ok(())
}

fn from_body(body: Body, nv: u32, ne: u32, np: u32) -> Result<SavedSolution, SolutionFileError> {
    expect_len("vertices", body.vertices.len(), nv)?;
    expect_len("elements", body.elements.len(), ne)?;
    expect_len("patches", body.patches.len(), np)?;
    expect_len("radiosity", body.radiosity.len(), ne)?;
    expect_len("irradiance", body.irradiance.len(), ne)?;
    expect_len("direct_irradiance", body.direct_irradiance.len(), ne)?;
    expect_len("unshot", body.unshot.len(), ne)?;
    finite_all("vertex", &body.vertices)?;
    finite_all("radiosity of element", &body.radiosity)?;
    finite_all("irradiance of element", &body.irradiance)?;
    finite_all("direct irradiance of element", &body.direct_irradiance)?;
    finite_all("unshot radiosity of element", &body.unshot)?;
    finite("ambient", 0, &body.ambient)?;
    finite("light power", 0, &body.light_power)?;
    let surfaces = body.surface_count;
    let mut elements = Vec::with_capacity(body.elements.len());
    let mut hanging = Vec::with_capacity(body.elements.len());
    for (i, e) in body.elements.iter().enumerate() {
        if !(3..=4).contains(&e.corner_count) {
            return Err(SolutionFileError::Invalid(format!(
                "element {i} has {} corners",
                e.corner_count
            )));
        }
        // Unused corners too: the adjacency is rebuilt from them only up to corner_count, but a
        // stored out-of-range id is a sign of corruption all the same.
        if let Some(v) = e.corners.iter().find(|v| **v >= nv) {
            return Err(SolutionFileError::Invalid(format!(
                "element {i}: vertex {v} out of range"
            )));
        }
        if e.patch >= np || e.surface >= surfaces {
            return Err(SolutionFileError::Invalid(format!(
                "element {i}: patch {} or surface {} out of range",
                e.patch, e.surface
            )));
        }
        for (what, v) in [
            ("center", &e.center),
            ("normal", &e.normal),
            ("reflectance", &e.reflectance),
            ("emission", &e.emission),
        ] {
            finite(&format!("element {what} of"), i, v)?;
        }
        finite("element area of", i, &[e.area])?;
        if e.hanging.iter().any(|&m| m != u32::MAX && m >= nv) {
            return Err(SolutionFileError::Invalid(format!(
                "element {i}: hanging vertex out of range"
            )));
        }
        hanging.push(e.hanging.map(|m| (m != u32::MAX).then_some(VertexId(m))));
        elements.push(Element {
            level: e.level,
            corners: e.corners.map(VertexId),
            corner_count: e.corner_count,
            center: e.center.into(),
            normal: e.normal.into(),
            area: e.area,
            patch: PatchId(e.patch),
            surface: SurfaceId(e.surface),
            reflectance: e.reflectance.into(),
            emission: e.emission.into(),
        });
    }
    let mut patches = Vec::with_capacity(body.patches.len());
    for (i, p) in body.patches.into_iter().enumerate() {
        if p.polygon.len() < 3 || p.polygon.len() > MAX_PATCH_CORNERS {
            return Err(SolutionFileError::Invalid(format!(
                "patch {i} has {} corners",
                p.polygon.len()
            )));
        }
        if p.surface >= surfaces || p.elements_start > p.elements_end || p.elements_end > ne {
            return Err(SolutionFileError::Invalid(format!(
                "patch {i}: surface {} or elements {}..{} out of range",
                p.surface, p.elements_start, p.elements_end
            )));
        }
        finite_all("patch corner", &p.polygon)?;
        for v in [&p.center, &p.normal, &p.reflectance, &p.emission] {
            finite("patch", i, v)?;
        }
        if !(p.area.is_finite() && p.area > 0.0) {
            return Err(SolutionFileError::Invalid(format!(
                "patch {i}: area {} is not positive",
                p.area
            )));
        }
        patches.push(Patch {
            polygon: p.polygon.into_iter().map(Into::into).collect(),
            center: p.center.into(),
            normal: p.normal.into(),
            area: p.area,
            surface: SurfaceId(p.surface),
            elements: p.elements_start..p.elements_end,
            reflectance: p.reflectance.into(),
            emission: p.emission.into(),
        });
    }
    let mut mesh = Mesh {
        vertices: body.vertices.into_iter().map(Into::into).collect(),
        elements,
        patches,
        vertex_element_start: Vec::new(),
        vertex_elements: Vec::new(),
        hanging: if hanging.iter().flatten().any(Option::is_some) {
            hanging
        } else {
            Vec::new()
        },
    };
    mesh.build_adjacency();
    mesh.validate().map_err(SolutionFileError::InvalidMesh)?;

    let scene: SceneDescription =
        serde_json::from_str(&body.scene_json).map_err(|e| SolutionFileError::Scene(e.to_string()))?;
    crate::scene::load::check_description(&scene).map_err(|e| SolutionFileError::Scene(e.to_string()))?;

    let s = body.stats;
    finite("unshot fraction", 0, &[s.unshot_fraction])?;
    let to_rgb = |v: Vec<[f32; 3]>| v.into_iter().map(Rgb::from).collect::<Vec<_>>();
    let solution = Solution {
        radiosity: to_rgb(body.radiosity),
        irradiance: to_rgb(body.irradiance),
        direct_irradiance: to_rgb(body.direct_irradiance),
        light_power: body.light_power.into(),
        unshot: to_rgb(body.unshot),
        ambient: body.ambient.into(),
        stats: SolveStats {
            iterations: usize::try_from(s.iterations)
                .map_err(|_| SolutionFileError::Invalid(format!("{} iterations", s.iterations)))?,
            form_factor_time: Duration::from_nanos(s.form_factor_time_ns),
            solve_time: Duration::from_nanos(s.solve_time_ns),
            rays: s.rays,
            unshot_fraction: s.unshot_fraction,
            history: s.history,
            form_factor_bytes: s.form_factor_bytes,
            cancelled: s.cancelled,
            hierarchy: None,
        },
    };
    Ok(SavedSolution {
        scene,
        surface_count: surfaces,
        mesh,
        solution,
        checkpoint: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn solved() -> (SceneDescription, PreparedScene, Mesh, Solution) {
        let desc = crate::testing::closed_room(0.5);
        let scene = crate::testing::prepare(&desc);
        let mesh = crate::testing::mesh(&scene, 0.25, 0.5);
        let settings = crate::pipeline::solve_settings(&desc.settings);
        let solution = crate::solve::solve(&scene, &mesh, &settings, &crate::solve::Silent).unwrap();
        (desc, scene, mesh, solution)
    }

    #[test]
    fn header_layout_is_as_documented() {
        let (desc, scene, mesh, solution) = solved();
        let bytes = encode(&desc, &scene, &mesh, &solution).unwrap();
        assert_eq!(&bytes[..6], b"RADSOL");
        assert_eq!(u32_at(&bytes, 6), 2);
        assert_eq!(u32_at(&bytes, 10) as usize, mesh.vertices.len());
        assert_eq!(u32_at(&bytes, 14) as usize, mesh.elements.len());
        assert_eq!(u32_at(&bytes, 18) as usize, mesh.patches.len());
        let len = u64::from_le_bytes(bytes[22..30].try_into().unwrap());
        assert_eq!(len as usize, bytes.len() - 34);
        assert_eq!(u32_at(&bytes, 30), crc32fast::hash(&bytes[34..]));
    }

    #[test]
    fn version_1_files_still_read_and_a_checkpoint_round_trips() {
        let (desc, scene, mesh, solution) = solved();
        let v2 = encode(&desc, &scene, &mesh, &solution).unwrap();
        // A version 1 file is the same payload without the trailing checkpoint option, which
        // postcard writes as one zero byte for `None`.
        assert_eq!(v2.last(), Some(&0));
        let payload = &v2[HEADER_LEN..v2.len() - 1];
        let mut v1 = v2[..HEADER_LEN].to_vec();
        v1[6..10].copy_from_slice(&1u32.to_le_bytes());
        v1[22..30].copy_from_slice(&(payload.len() as u64).to_le_bytes());
        v1[30..34].copy_from_slice(&crc32fast::hash(payload).to_le_bytes());
        v1.extend_from_slice(payload);
        let old = decode(&v1).unwrap();
        let new = decode(&v2).unwrap();
        assert_eq!(old, new);
        assert!(old.checkpoint.is_none());

        let checkpoint = Checkpoint {
            unshot_emission: (0..mesh.elements.len()).map(|i| Rgb::splat(i as f32)).collect(),
        };
        let bytes = encode_with(&desc, &scene, &mesh, &solution, Some(&checkpoint)).unwrap();
        assert_eq!(decode(&bytes).unwrap().checkpoint, Some(checkpoint));
        // A version 1 header over a version 2 payload leaves bytes over.
        let mut wrong = bytes.clone();
        wrong[6..10].copy_from_slice(&1u32.to_le_bytes());
        assert!(matches!(decode(&wrong), Err(SolutionFileError::TrailingBytes { .. })));
    }

    #[test]
    fn hostile_counts_are_refused_before_decoding() {
        let (desc, scene, mesh, solution) = solved();
        let mut bytes = encode(&desc, &scene, &mesh, &solution).unwrap();
        bytes[14..18].copy_from_slice(&(MAX_ELEMENTS + 1).to_le_bytes());
        assert!(matches!(
            decode(&bytes),
            Err(SolutionFileError::TooLarge { what: "elements", .. })
        ));
    }
}
