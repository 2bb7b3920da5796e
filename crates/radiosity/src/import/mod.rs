//! Importing real scenes: OBJ/MTL ([`obj`]) and glTF 2.0 ([`gltf`]) files become scene-model
//! pieces — [`MaterialDesc`]s, one [`ObjectDesc`] with a [`Shape::Polygon`] per face,
//! [`LightDesc`]s and [`CameraDesc`]s — that a [`SceneDescription`] takes as they are, so every
//! check of a scene file applies to them.
//!
//! Faces are cleaned on the way in: faces with a non-finite (or absurdly large) coordinate,
//! faces of zero area and exact duplicates are dropped, planar convex faces are kept whole and
//! the rest triangulated; [`ImportReport`] counts each. Problems that do not stop the import (a
//! missing MTL file or texture) are returned as warnings. Limits on the file size and the vertex
//! and face counts keep a hostile file from exhausting memory.
//!
//! Units: lengths are taken as metres. The OBJ importer reads `Kd` as reflectance and `Ke` as
//! radiant exitance in W/m²; the glTF importer reads photometric quantities as their radiometric
//! counterparts (see [`gltf`]). [`ImportOptions::emission_scale`] multiplies every emitter.

pub mod gltf;
pub mod obj;

use std::collections::HashMap;
use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::error::SceneError;
use crate::geometry;
use crate::scene::description::{CameraDesc, LightDesc, MaterialDesc, ObjectDesc, SceneDescription, Shape, Transform};
use crate::scene::primitives::MAX_SEGMENTS;

/// Reflectance of the material given to faces whose material is missing: a grey with a magenta
/// cast, visible in a render without being mistaken for a real surface.
pub const DEFAULT_REFLECTANCE: [f32; 3] = [0.6, 0.3, 0.6];

/// Largest reflectance an import keeps; larger values are clamped to it, with a warning.
pub const MAX_REFLECTANCE: f32 = 0.999;

/// Coordinates beyond this (m) are treated like non-finite ones: their faces are dropped.
const MAX_COORDINATE: f32 = 1e9;

/// Non-convex faces with more vertices than this are fan-triangulated instead of ear-clipped
/// (ear clipping is quadratic or worse).
const MAX_EAR_CLIP_VERTICES: usize = 256;

/// Bounds on what an import may read and build.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Largest file (mesh, MTL, buffer or texture) read, bytes.
    pub max_file_bytes: u64,
    /// Most vertices (OBJ `v` lines, glTF accessor elements) in one file.
    pub max_vertices: usize,
    /// Most faces (OBJ `f` lines, glTF triangles, imported polygons) in one file.
    pub max_faces: usize,
    /// Most vertices of one OBJ face.
    pub max_face_vertices: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_file_bytes: 512 << 20,
            max_vertices: 10_000_000,
            max_faces: 10_000_000,
            max_face_vertices: MAX_SEGMENTS as usize,
        }
    }
}

/// How to import.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImportOptions {
    /// Factor on every emitter: OBJ `Ke`, glTF emissive exitance and punctual-light power.
    pub emission_scale: f32,
    pub limits: Limits,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            emission_scale: 1.0,
            limits: Limits::default(),
        }
    }
}

/// What happened to the faces of a file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ImportReport {
    /// Polygons imported (one object each).
    pub polygons: usize,
    /// Faces that were not planar and convex (or had too many vertices), split into triangles.
    pub triangulated: usize,
    /// Faces whose winding disagreed with the file's vertex normals, reversed.
    pub flipped: usize,
    /// Faces dropped for a non-finite or out-of-range coordinate.
    pub dropped_non_finite: usize,
    /// Faces (or triangles of a split face) dropped for zero area.
    pub dropped_degenerate: usize,
    /// Faces dropped because the same polygon, with the same orientation, came before.
    pub dropped_duplicate: usize,
}

impl fmt::Display for ImportReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} polygons ({} faces triangulated, {} flipped to match the normals); dropped {} non-finite, {} zero-area, {} duplicate faces",
            self.polygons,
            self.triangulated,
            self.flipped,
            self.dropped_non_finite,
            self.dropped_degenerate,
            self.dropped_duplicate
        )
    }
}

/// The pieces of an imported file, with names prefixed by the file's label (`room.obj/wall`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Imported {
    pub materials: Vec<MaterialDesc>,
    pub objects: Vec<ObjectDesc>,
    pub lights: Vec<LightDesc>,
    pub cameras: Vec<CameraDesc>,
    /// Problems that did not stop the import.
    pub warnings: Vec<String>,
    pub report: ImportReport,
    /// The label the names are prefixed with.
    pub label: String,
}

impl Imported {
    /// The material's name as the file gives it (without the label prefix).
    pub fn source_name<'a>(&self, material: &'a str) -> &'a str {
        material
            .strip_prefix(self.label.as_str())
            .and_then(|rest| rest.strip_prefix('/'))
            .unwrap_or(material)
    }

    /// A scene of the pieces alone, with default settings: what `radiosity render room.obj` uses.
    pub fn into_description(self) -> SceneDescription {
        SceneDescription {
            materials: self.materials,
            objects: self.objects,
            cameras: self.cameras,
            lights: self.lights,
            ..Default::default()
        }
    }

    /// Whether any light or any used material emits.
    pub fn has_emitter(&self) -> bool {
        let emits: Vec<&str> = self
            .materials
            .iter()
            .filter(|m| m.emission.iter().any(|&e| e > 0.0))
            .map(|m| m.name.as_str())
            .collect();
        !self.lights.is_empty() || self.objects.iter().any(|o| emits.contains(&o.material.as_str()))
    }
}

/// Whether the path names a file an importer reads (by extension).
pub fn is_mesh_file(path: &Path) -> bool {
    matches!(extension(path).as_deref(), Some("obj" | "gltf" | "glb"))
}

fn extension(path: &Path) -> Option<String> {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase)
}

/// Imports an `.obj`, `.gltf` or `.glb` file; names are prefixed with `label`.
pub fn import_file(path: &Path, label: &str, options: &ImportOptions) -> Result<Imported, SceneError> {
    match extension(path).as_deref() {
        Some("obj") => obj::from_file(path, label, options),
        Some("gltf" | "glb") => gltf::from_file(path, label, options),
        _ => Err(error(path, "file", "unknown mesh format (use .obj, .gltf or .glb)")),
    }
}

pub(crate) fn error(file: &Path, element: impl Into<String>, message: impl Into<String>) -> SceneError {
    SceneError::Import {
        file: file.to_path_buf(),
        element: element.into(),
        message: message.into(),
    }
}

/// Reads a regular file of at most `limits.max_file_bytes`.
pub(crate) fn read_limited(path: &Path, limits: &Limits) -> Result<Vec<u8>, SceneError> {
    let io = |source| SceneError::Io {
        file: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(error(path, "file", "not a regular file"));
    }
    let too_big = |n: u64| {
        error(
            path,
            "file",
            format!(
                "{n} bytes is more than the limit of {} bytes for a scene or mesh file",
                limits.max_file_bytes
            ),
        )
    };
    if meta.len() > limits.max_file_bytes {
        return Err(too_big(meta.len()));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .map_err(io)?
        .take(limits.max_file_bytes + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > limits.max_file_bytes {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// A file's name, for labels and messages.
pub fn file_label(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// Collects the pieces of one file and cleans its faces.
pub(crate) struct Builder<'a> {
    file: PathBuf,
    limits: &'a Limits,
    out: Imported,
    /// Hash of a face's canonical vertex cycle → indices of the objects with that hash.
    seen: HashMap<u64, Vec<usize>>,
    names: HashMap<(&'static str, String), usize>,
    default_material: Option<String>,
}

impl<'a> Builder<'a> {
    pub(crate) fn new(file: &Path, label: &str, limits: &'a Limits) -> Self {
        Builder {
            file: file.to_path_buf(),
            limits,
            out: Imported {
                label: label.to_string(),
                ..Default::default()
            },
            seen: HashMap::new(),
            names: HashMap::new(),
            default_material: None,
        }
    }

    pub(crate) fn warn(&mut self, message: impl Into<String>) {
        self.out.warnings.push(message.into());
    }

    /// The warnings so far, for an error that ends the import.
    pub(crate) fn take_warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.out.warnings)
    }

    /// A unique, label-prefixed name of a kind (`material`, `camera`, `light`).
    pub(crate) fn unique_name(&mut self, kind: &'static str, name: &str) -> String {
        let base = format!("{}/{name}", self.out.label);
        let n = self.names.entry((kind, base.clone())).or_insert(0);
        *n += 1;
        if *n == 1 { base } else { format!("{base}#{n}") }
    }

    /// Adds a material, clamping reflectance into [0, `MAX_REFLECTANCE`] and emission to ≥ 0 with
    /// a warning; returns its full name.
    pub(crate) fn material(&mut self, name: &str, reflectance: [f32; 3], emission: [f32; 3]) -> String {
        let full = self.unique_name("material", name);
        let clamped = reflectance.map(|r| r.clamp(0.0, MAX_REFLECTANCE));
        if clamped != reflectance {
            self.warn(format!(
                "material `{name}`: reflectance {reflectance:?} clamped into [0, {MAX_REFLECTANCE}]"
            ));
        }
        let emission_ok = emission.map(|e| e.max(0.0));
        if emission_ok != emission {
            self.warn(format!("material `{name}`: negative emission {emission:?} set to 0"));
        }
        self.out
            .materials
            .push(MaterialDesc::diffuse(&full, clamped, emission_ok));
        full
    }

    /// The visible default material, added on first use.
    pub(crate) fn default_material(&mut self) -> String {
        if let Some(name) = &self.default_material {
            return name.clone();
        }
        let name = self.material("default", DEFAULT_REFLECTANCE, [0.0; 3]);
        self.default_material = Some(name.clone());
        name
    }

    pub(crate) fn light(&mut self, light: LightDesc) {
        self.out.lights.push(light);
    }

    pub(crate) fn camera(&mut self, camera: CameraDesc) {
        self.out.cameras.push(camera);
    }

    /// Adds one face of `object` (a name inside the file) with material `material` (a full name).
    /// `normals`, when the file gives one per vertex, decide the orientation. Fails only when the
    /// file has more polygons than the limit.
    pub(crate) fn face(
        &mut self,
        object: &str,
        material: &str,
        vertices: &[Vec3],
        normals: Option<&[Vec3]>,
    ) -> Result<(), SceneError> {
        if vertices
            .iter()
            .any(|v| !v.is_finite() || v.abs().max_element() > MAX_COORDINATE)
        {
            self.out.report.dropped_non_finite += 1;
            return Ok(());
        }
        let Some((mut polygon, n)) = clean(vertices) else {
            self.out.report.dropped_degenerate += 1;
            return Ok(());
        };
        let mut n = n;
        if let Some(normals) = normals {
            let sum: Vec3 = normals.iter().copied().filter(|v| v.is_finite()).sum();
            if sum.dot(n) < 0.0 {
                polygon.reverse();
                n = -n;
                self.out.report.flipped += 1;
            }
        }
        if polygon.len() == 3 || (polygon.len() <= MAX_SEGMENTS as usize && planar_convex(&polygon, n)) {
            return self.emit(object, material, polygon);
        }
        self.out.report.triangulated += 1;
        for [a, b, c] in triangulate(&polygon, n) {
            match clean(&[polygon[a], polygon[b], polygon[c]]) {
                Some((t, _)) => self.emit(object, material, t)?,
                None => self.out.report.dropped_degenerate += 1,
            }
        }
        Ok(())
    }

    fn emit(&mut self, object: &str, material: &str, polygon: Vec<Vec3>) -> Result<(), SceneError> {
        let canonical = canonical_cycle(&polygon);
        let hash = {
            use std::hash::{Hash, Hasher};
            let mut h = std::collections::hash_map::DefaultHasher::new();
            canonical.hash(&mut h);
            h.finish()
        };
        let same = self.seen.get(&hash).is_some_and(|objects| {
            objects.iter().any(|&o| match &self.out.objects[o].shape {
                Shape::Polygon { vertices } => {
                    let v: Vec<Vec3> = vertices.iter().map(|&p| p.into()).collect();
                    canonical_cycle(&v) == canonical
                }
                _ => false,
            })
        });
        if same {
            self.out.report.dropped_duplicate += 1;
            return Ok(());
        }
        if self.out.objects.len() >= self.limits.max_faces {
            return Err(error(
                &self.file,
                "file",
                format!("more than the limit of {} polygons", self.limits.max_faces),
            ));
        }
        self.seen.entry(hash).or_default().push(self.out.objects.len());
        self.out.objects.push(ObjectDesc {
            name: Some(format!("{}/{object}", self.out.label)),
            material: material.to_string(),
            shape: Shape::Polygon {
                vertices: polygon.iter().map(|v| v.to_array()).collect(),
            },
            transform: Transform::default(),
            two_sided: false,
        });
        self.out.report.polygons += 1;
        Ok(())
    }

    /// The pieces; a report joins the warnings where faces were dropped, flipped or split.
    pub(crate) fn finish(mut self) -> Imported {
        let r = self.out.report;
        if r.triangulated + r.flipped + r.dropped_non_finite + r.dropped_degenerate + r.dropped_duplicate > 0 {
            self.out.warnings.push(r.to_string());
        }
        self.out
    }
}

/// The polygon without consecutive (near-)coincident vertices, with its unit normal; `None` if
/// fewer than three vertices remain or the area is (numerically) zero. The tolerances are ten
/// times stricter than the scene checks', so what passes here passes there after a transform.
fn clean(vertices: &[Vec3]) -> Option<(Vec<Vec3>, Vec3)> {
    let size = extent(vertices);
    if size == 0.0 || !size.is_finite() {
        return None;
    }
    let mut out: Vec<Vec3> = Vec::with_capacity(vertices.len());
    for &v in vertices {
        if out.last().is_none_or(|&last| (v - last).length() > 1e-5 * size) {
            out.push(v);
        }
    }
    while out.len() > 1 && (out[0] - out[out.len() - 1]).length() <= 1e-5 * size {
        out.pop();
    }
    if out.len() < 3 {
        return None;
    }
    let area2 = geometry::vector_area2(&out);
    let len = area2.length();
    if !len.is_finite() || len <= 1e-7 * size * size {
        return None;
    }
    Some((out, area2 / len))
}

fn extent(vertices: &[Vec3]) -> f32 {
    vertices
        .iter()
        .map(|p| (*p - vertices[0]).length())
        .fold(0.0f32, f32::max)
}

fn planar_convex(polygon: &[Vec3], n: Vec3) -> bool {
    let size = extent(polygon);
    let (_, distance) = geometry::planarity_error(polygon, n);
    distance <= 1e-5 * size && geometry::non_convex_vertex(polygon, n).is_none()
}

/// The vertex cycle as bit patterns, rotated to start at its smallest vertex (same orientation).
fn canonical_cycle(polygon: &[Vec3]) -> Vec<[u32; 3]> {
    let bits: Vec<[u32; 3]> = polygon.iter().map(|v| v.to_array().map(f32::to_bits)).collect();
    let start = (0..bits.len()).min_by_key(|&i| bits[i]).unwrap_or(0);
    bits[start..].iter().chain(&bits[..start]).copied().collect()
}

/// Splits a simple polygon (planar or nearly) into triangles with its winding, by ear clipping
/// in the plane most nearly perpendicular to `n`; falls back to a fan for large or
/// self-intersecting polygons.
fn triangulate(polygon: &[Vec3], n: Vec3) -> Vec<[usize; 3]> {
    let k = polygon.len();
    let fan =
        |from: &[usize]| -> Vec<[usize; 3]> { (1..from.len() - 1).map(|i| [from[0], from[i], from[i + 1]]).collect() };
    let all: Vec<usize> = (0..k).collect();
    if k > MAX_EAR_CLIP_VERTICES {
        return fan(&all);
    }
    // Drop the axis along which n is largest; flip so the projection runs anticlockwise.
    let a = n.abs();
    let (u, v) = if a.x >= a.y && a.x >= a.z {
        (1, 2)
    } else if a.y >= a.z {
        (2, 0)
    } else {
        (0, 1)
    };
    let sign = n[3 - u - v].signum();
    let p: Vec<[f32; 2]> = polygon.iter().map(|q| [q[u], q[v] * sign]).collect();
    let cross = |o: [f32; 2], a: [f32; 2], b: [f32; 2]| (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
    let mut ring = all;
    let mut out = Vec::with_capacity(k - 2);
    while ring.len() > 3 {
        let m = ring.len();
        let ear = (0..m).find(|&i| {
            let (ia, ib, ic) = (ring[(i + m - 1) % m], ring[i], ring[(i + 1) % m]);
            let (pa, pb, pc) = (p[ia], p[ib], p[ic]);
            if cross(pa, pb, pc) <= 0.0 {
                return false;
            }
            !ring.iter().any(|&j| {
                j != ia
                    && j != ib
                    && j != ic
                    && cross(pa, pb, p[j]) >= 0.0
                    && cross(pb, pc, p[j]) >= 0.0
                    && cross(pc, pa, p[j]) >= 0.0
            })
        });
        match ear {
            Some(i) => {
                out.push([ring[(i + m - 1) % m], ring[i], ring[(i + 1) % m]]);
                ring.remove(i);
            }
            None => {
                out.extend(fan(&ring));
                return out;
            }
        }
    }
    out.push([ring[0], ring[1], ring[2]]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ear_clipping_splits_an_l_shape_into_triangles_of_its_area() {
        // An L of area 3 in the z = 0 plane, anticlockwise seen from +z.
        let l: Vec<Vec3> = [[0., 0.], [2., 0.], [2., 1.], [1., 1.], [1., 2.], [0., 2.]]
            .iter()
            .map(|&[x, y]| Vec3::new(x, y, 0.0))
            .collect();
        let tris = triangulate(&l, Vec3::Z);
        assert_eq!(tris.len(), 4);
        let mut total = 0.0;
        for [a, b, c] in tris {
            let n = (l[b] - l[a]).cross(l[c] - l[a]);
            assert!(n.z > 0.0, "every triangle keeps the winding");
            total += 0.5 * n.length();
        }
        assert!((total - 3.0).abs() < 1e-6);
    }

    #[test]
    fn clean_drops_repeated_vertices_and_zero_area() {
        let tri = [Vec3::ZERO, Vec3::X, Vec3::X, Vec3::Y];
        let (p, n) = clean(&tri).unwrap();
        assert_eq!(p.len(), 3);
        assert_eq!(n, Vec3::Z);
        assert!(clean(&[Vec3::ZERO, Vec3::X, 2.0 * Vec3::X]).is_none());
    }
}
