//! Wavefront OBJ with MTL materials, through `tobj`.
//!
//! - `Kd` is the reflectance ρ (clamped into [0, 0.999], with a warning); a material without
//!   `Kd` reflects 0.8.
//! - `Ke` is the radiant exitance E in W/m² (OBJ has no unit; this is the reading the importer
//!   picks), times [`ImportOptions::emission_scale`].
//! - `o` and `g` names become object names, `FILE/NAME`.
//! - Faces keep their winding unless the file's vertex normals disagree with it (the face is then
//!   reversed and counted in [`super::ImportReport::flipped`]).
//! - A missing MTL file is a warning; faces without a (known) material get the visible default.
//!
//! Before `tobj` reads a file, a pass over its lines enforces the [`Limits`] and checks every face
//! index, so those errors name their line; `tobj`'s own errors name the line it stopped at.

use std::cell::RefCell;
use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

use glam::Vec3;

use super::{Builder, ImportOptions, Imported, Limits, error, read_limited};
use crate::error::SceneError;

/// Reflectance of an MTL material that gives no `Kd`.
const DEFAULT_KD: [f32; 3] = [0.8; 3];

/// Imports an OBJ file and the MTL files it names (relative to its folder).
pub fn from_file(path: &Path, label: &str, options: &ImportOptions) -> Result<Imported, SceneError> {
    let bytes = read_limited(path, &options.limits)?;
    let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
    let load_mtl = |name: &str| -> Result<Option<(PathBuf, Vec<u8>)>, SceneError> {
        let mtl = dir.join(name);
        match read_limited(&mtl, &options.limits) {
            Ok(bytes) => Ok(Some((mtl, bytes))),
            Err(SceneError::Io { .. }) => Ok(None),
            Err(e) => Err(e),
        }
    };
    import(&bytes, path, label, &load_mtl, options)
}

/// Imports OBJ text from memory; `mtllib` lines are warned about (there is no folder to read them
/// from) and every face gets the default material. The entry point of the fuzz target.
pub fn from_bytes(bytes: &[u8], options: &ImportOptions) -> Result<Imported, SceneError> {
    import(bytes, Path::new("<memory>.obj"), "obj", &|_| Ok(None), options)
}

/// Reads an MTL file named by `mtllib`: its path and bytes, or `None` where it is missing.
pub type MtlLoader<'a> = dyn Fn(&str) -> Result<Option<(PathBuf, Vec<u8>)>, SceneError> + 'a;

/// Imports OBJ bytes; `load_mtl` reads the MTL files.
pub fn import(
    bytes: &[u8],
    file: &Path,
    label: &str,
    load_mtl: &MtlLoader,
    options: &ImportOptions,
) -> Result<Imported, SceneError> {
    let limits = &options.limits;
    if bytes.len() as u64 > limits.max_file_bytes {
        return Err(error(
            file,
            "file",
            format!(
                "{} bytes is more than the limit of {} bytes",
                bytes.len(),
                limits.max_file_bytes
            ),
        ));
    }
    let face_warnings = prescan(bytes, file, limits)?;

    let mut builder = Builder::new(file, label, limits);
    let warnings = RefCell::new(Vec::new());
    let mtl_error = RefCell::new(None);
    let material_loader = |p: &Path| -> tobj::MTLLoadResult {
        let name = p.to_string_lossy();
        match load_mtl(&name) {
            Ok(Some((mtl_path, mtl_bytes))) => {
                let mut reader = LineReader::new(&mtl_bytes);
                tobj::load_mtl_buf(&mut reader).inspect_err(|e| {
                    mtl_error.replace(Some(error(&mtl_path, reader.element(), e.to_string())));
                })
            }
            Ok(None) => {
                warnings.borrow_mut().push(format!(
                    "material library `{name}` not found; its materials get the default material"
                ));
                Err(tobj::LoadError::OpenFileFailed)
            }
            Err(e) => {
                mtl_error.replace(Some(e));
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    };
    let load_options = tobj::LoadOptions {
        triangulate: false,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = LineReader::new(bytes);
    let loaded = tobj::load_obj_buf(&mut reader, &load_options, material_loader);
    // Warnings so far (a missing MTL file, a dropped face) go with a later error.
    let mut so_far = face_warnings;
    so_far.extend(warnings.take());
    if let Some(e) = mtl_error.take() {
        return Err(e.after_warnings(&so_far));
    }
    let (models, materials) =
        loaded.map_err(|e| error(file, reader.element(), e.to_string()).after_warnings(&so_far))?;
    for w in so_far {
        builder.warn(w);
    }
    import_models(builder, &models, materials, options, file)
}

/// The models and materials `tobj` read, through the builder; an error comes with the
/// builder's warnings (see [`SceneError::after_warnings`]).
fn import_models(
    mut builder: Builder<'_>,
    models: &[tobj::Model],
    materials: Result<Vec<tobj::Material>, tobj::LoadError>,
    options: &ImportOptions,
    file: &Path,
) -> Result<Imported, SceneError> {
    let materials = materials.unwrap_or_default();
    let mut names = Vec::with_capacity(materials.len());
    for m in &materials {
        let kd = m.diffuse.unwrap_or(DEFAULT_KD);
        let ke = m.emissive.unwrap_or([0.0; 3]).map(|e| e * options.emission_scale);
        for (key, value) in [("Kd", kd), ("Ke", ke)] {
            if value.iter().any(|v| !v.is_finite()) {
                let e = error(
                    file,
                    format!("material `{}`", m.name),
                    format!("{key} {value:?} is not finite"),
                );
                return Err(e.after_warnings(&builder.take_warnings()));
            }
        }
        names.push(builder.material(&m.name, kd, ke));
    }

    let mut without_material = 0usize;
    for model in models {
        let mesh = &model.mesh;
        let object = if model.name.is_empty() || model.name == "unnamed_object" {
            "mesh"
        } else {
            model.name.as_str()
        };
        let material = match mesh.material_id.and_then(|i| names.get(i)) {
            Some(name) => name.clone(),
            None => {
                without_material += 1;
                builder.default_material()
            }
        };
        let arities: Vec<usize> = if mesh.face_arities.is_empty() {
            vec![3; mesh.indices.len() / 3]
        } else {
            mesh.face_arities.iter().map(|&a| a as usize).collect()
        };
        let has_normals = !mesh.normals.is_empty() && mesh.normal_indices.len() == mesh.indices.len();
        let fetch = |data: &[f32], i: u32| -> Vec3 {
            let i = i as usize * 3;
            data.get(i..i + 3).map_or(Vec3::NAN, Vec3::from_slice)
        };
        let mut start = 0usize;
        for arity in arities {
            let Some(corners) = mesh.indices.get(start..start + arity) else {
                break;
            };
            let vertices: Vec<Vec3> = corners.iter().map(|&i| fetch(&mesh.positions, i)).collect();
            let normals: Option<Vec<Vec3>> = has_normals.then(|| {
                mesh.normal_indices[start..start + arity]
                    .iter()
                    .map(|&i| fetch(&mesh.normals, i))
                    .collect()
            });
            if let Err(e) = builder.face(object, &material, &vertices, normals.as_deref()) {
                return Err(e.after_warnings(&builder.take_warnings()));
            }
            start += arity;
        }
    }
    if without_material > 0 {
        let default = builder.default_material();
        builder.warn(format!(
            "{without_material} group(s) have no known material (no `usemtl`, or a name no MTL file defines); they use `{default}`"
        ));
    }
    Ok(builder.finish())
}

/// Checks the limits and every face index before `tobj` allocates, naming the line, and that
/// the file is text. Returns warnings for faces of fewer than 3 vertices (dropped).
fn prescan(bytes: &[u8], file: &Path, limits: &Limits) -> Result<Vec<String>, SceneError> {
    let mut warnings = Vec::new();
    let lines = || bytes.split(|&b| b == b'\n');
    // Texture and normal indices count only where the file has any (tobj ignores them otherwise).
    let mut any_vt = false;
    let mut any_vn = false;
    for line in lines() {
        match first_word(line) {
            Some(b"vt") => any_vt = true,
            Some(b"vn") => any_vn = true,
            _ => {}
        }
    }
    let (mut v, mut vt, mut vn, mut faces) = (0usize, 0usize, 0usize, 0usize);
    for (number, line) in lines().enumerate() {
        let at = || format!("line {}", number + 1);
        // NUL or invalid UTF-8: an image, archive or other binary file with an .obj name.
        if line.contains(&0) || std::str::from_utf8(line).is_err() {
            return Err(error(file, at(), "not a text OBJ file (binary data)"));
        }
        let Some(word) = first_word(line) else { continue };
        let count = match word {
            b"v" => &mut v,
            b"vt" => &mut vt,
            b"vn" => &mut vn,
            b"f" | b"l" => &mut faces,
            _ => continue,
        };
        *count += 1;
        if v > limits.max_vertices || vt > limits.max_vertices || vn > limits.max_vertices {
            return Err(error(
                file,
                at(),
                format!("more than the limit of {} vertices", limits.max_vertices),
            ));
        }
        if faces > limits.max_faces {
            return Err(error(
                file,
                at(),
                format!("more than the limit of {} faces", limits.max_faces),
            ));
        }
        if word != b"f" && word != b"l" {
            continue;
        }
        let text = String::from_utf8_lossy(line);
        let corners: Vec<&str> = text.split_whitespace().skip(1).collect();
        if word == b"f" && corners.len() < 3 {
            warnings.push(format!(
                "{}: face with {} vertices dropped (a face needs at least 3)",
                at(),
                corners.len()
            ));
        }
        if corners.len() > limits.max_face_vertices {
            return Err(error(
                file,
                at(),
                format!(
                    "face has {} vertices, more than the limit of {}",
                    corners.len(),
                    limits.max_face_vertices
                ),
            ));
        }
        for corner in corners {
            let parts: Vec<&str> = corner.split('/').collect();
            if parts.len() > 3 {
                return Err(error(
                    file,
                    at(),
                    format!("face vertex `{corner}` has more than three indices"),
                ));
            }
            for (k, part) in parts.iter().enumerate() {
                let (what, defined, checked) = match k {
                    0 => ("vertex", v, true),
                    1 => ("texture coordinate", vt, any_vt),
                    _ => ("normal", vn, any_vn),
                };
                if part.is_empty() {
                    if k == 0 {
                        return Err(error(file, at(), format!("face vertex `{corner}` has no vertex index")));
                    }
                    continue;
                }
                let Ok(index) = part.parse::<i64>() else {
                    return Err(error(file, at(), format!("face index `{part}` is not an integer")));
                };
                if !checked {
                    continue;
                }
                let ok = match index {
                    0 => false,
                    i if i > 0 => i as u64 <= defined as u64,
                    i => i.unsigned_abs() <= defined as u64,
                };
                if !ok {
                    return Err(error(
                        file,
                        at(),
                        if index == 0 {
                            format!("{what} index 0: OBJ indices start at 1")
                        } else {
                            format!("{what} index {index} is out of range: {defined} defined before this line")
                        },
                    ));
                }
            }
        }
    }
    Ok(warnings)
}

fn first_word(line: &[u8]) -> Option<&[u8]> {
    line.split(|b| b.is_ascii_whitespace()).find(|w| !w.is_empty())
}

/// A reader over bytes that counts the lines handed out, so an error of `tobj` (which stops at
/// the line it cannot read) can name that line.
struct LineReader<'a> {
    data: &'a [u8],
    pos: usize,
    newlines: usize,
}

impl<'a> LineReader<'a> {
    fn new(data: &'a [u8]) -> Self {
        LineReader {
            data,
            pos: 0,
            newlines: 0,
        }
    }

    /// The line last read, as an element for messages.
    fn element(&self) -> String {
        let ends_line = self.pos > 0 && self.data[self.pos - 1] == b'\n';
        let line = if ends_line { self.newlines } else { self.newlines + 1 };
        format!("line {}", line.max(1))
    }
}

impl Read for LineReader<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = buf.len().min(self.data.len() - self.pos);
        buf[..n].copy_from_slice(&self.data[self.pos..self.pos + n]);
        self.consume(n);
        Ok(n)
    }
}

impl BufRead for LineReader<'_> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        Ok(&self.data[self.pos..])
    }
    fn consume(&mut self, n: usize) {
        let n = n.min(self.data.len() - self.pos);
        self.newlines += self.data[self.pos..self.pos + n]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        self.pos += n;
    }
}
