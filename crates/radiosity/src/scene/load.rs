//! Reading scene files: TOML or JSON (the same serde model), with errors that name the file,
//! the line and column, and the object; and mesh files (OBJ, glTF), alone or referenced by a
//! scene file's `[[mesh]]` tables.

use std::path::{Path, PathBuf};

use toml::de::{DeTable, DeValue};

use super::description::SceneDescription;
use super::validate::{self, PathError, Segment, ValuePath};
use crate::error::{Invalid, Location, SceneError};
use crate::import::{self, ImportOptions};

/// A loaded scene with the warnings of its imports (a missing MTL file or texture, clamped
/// values).
#[derive(Clone, Debug)]
pub struct Loaded {
    pub description: SceneDescription,
    pub warnings: Vec<String>,
}

/// Reads and checks a scene file; the format follows the extension: `.json`, `.obj`, `.gltf`,
/// `.glb`, else TOML. Meshes a scene file references are imported; their warnings are dropped
/// (see [`load_file_with_warnings`]).
pub fn load_file(path: &Path) -> Result<SceneDescription, SceneError> {
    load_file_with_warnings(path).map(|l| l.description)
}

/// [`load_file`], keeping the warnings of the imports.
pub fn load_file_with_warnings(path: &Path) -> Result<Loaded, SceneError> {
    let mut warnings = Vec::new();
    if import::is_mesh_file(path) {
        let imported = import::import_file(path, &import::file_label(path), &ImportOptions::default())?;
        // The import's warnings often say why a check fails (a missing MTL file has the
        // emission): they go with the error rather than being lost with the scene.
        let w: Vec<String> = imported
            .warnings
            .iter()
            .map(|w| format!("{}: {w}", path.display()))
            .collect();
        if !imported.has_emitter() {
            let message = "no emitter; add lights in a scene file that references this mesh";
            return Err(import::error(path, "scene", message).after_warnings(&w));
        }
        warnings.extend(w.iter().cloned());
        let description = imported.into_description();
        validate::check(&description).map_err(|e| invalid(e, Some(path.to_path_buf()), None).after_warnings(&w))?;
        return Ok(Loaded { description, warnings });
    }
    // The limits of mesh files: a regular file (not `/dev/zero` or a FIFO) of at most 512 MiB.
    let bytes = import::read_limited(path, &import::Limits::default())?;
    let source = String::from_utf8(bytes).map_err(|e| {
        let offset = e.utf8_error().valid_up_to();
        let text = String::from_utf8_lossy(&e.as_bytes()[..offset]);
        SceneError::Syntax {
            location: Location {
                file: Some(path.to_path_buf()),
                line_column: Some(line_column(&text, offset)),
                object: None,
            },
            message: "not UTF-8 text (is this a scene file?)".into(),
        }
    })?;
    let description = match path.extension().and_then(|e| e.to_str()) {
        Some("json") => json(&source, Some(path), &mut warnings),
        _ => toml(&source, Some(path), &mut warnings),
    }?;
    Ok(Loaded { description, warnings })
}

/// Parses and checks a TOML scene; meshes it references are read relative to the file's folder
/// (or the working directory).
pub fn parse_toml(source: &str, file: Option<&Path>) -> Result<SceneDescription, SceneError> {
    toml(source, file, &mut Vec::new())
}

fn toml(source: &str, file: Option<&Path>, warnings: &mut Vec<String>) -> Result<SceneDescription, SceneError> {
    let mut desc: SceneDescription = toml::from_str(source).map_err(|e| {
        let message = e.message().trim_end().to_string();
        let offset = e.span().map(|s| unknown_key_offset(source, s.start, &message));
        SceneError::Syntax {
            location: Location {
                file: file.map(Path::to_path_buf),
                line_column: offset.map(|o| line_column(source, o)),
                object: offset.and_then(|o| toml_object_at(source, o)),
            },
            message,
        }
    })?;
    let own = Own::of(&desc);
    let locate = |e: PathError| {
        let offset = if own.has(&e.path) {
            toml_offset(source, &e)
        } else {
            None
        };
        invalid(e, file.map(Path::to_path_buf), offset.map(|o| line_column(source, o)))
    };
    validate::check_object_names(&desc).map_err(locate)?;
    resolve(&mut desc, file, warnings, &locate).map_err(|e| e.after_warnings(warnings))?;
    validate::check(&desc).map_err(|e| locate(e).after_warnings(warnings))?;
    Ok(desc)
}

/// Parses and checks a JSON scene. Syntax errors carry a line and column; value errors name the
/// object path.
pub fn parse_json(source: &str, file: Option<&Path>) -> Result<SceneDescription, SceneError> {
    json(source, file, &mut Vec::new())
}

fn json(source: &str, file: Option<&Path>, warnings: &mut Vec<String>) -> Result<SceneDescription, SceneError> {
    let syntax = |e: &serde_json::Error, path: Option<String>| SceneError::Syntax {
        location: Location {
            file: file.map(Path::to_path_buf),
            line_column: Some((e.line(), e.column())),
            object: None,
        },
        message: match path {
            Some(p) => format!("at `{p}`: {}", strip_json_position(&e.to_string())),
            None => strip_json_position(&e.to_string()),
        },
    };
    // Through serde_path_to_error, so that a value error names its field (`object[2].shape.min`).
    let mut de = serde_json::Deserializer::from_str(source);
    let mut desc: SceneDescription = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let data = e.inner().is_data();
        let path = (data && e.path().iter().next().is_some()).then(|| e.path().to_string());
        syntax(e.inner(), path)
    })?;
    de.end().map_err(|e| syntax(&e, None))?;
    let locate = |e: PathError| invalid(e, file.map(Path::to_path_buf), None);
    validate::check_object_names(&desc).map_err(locate)?;
    resolve(&mut desc, file, warnings, &locate).map_err(|e| e.after_warnings(warnings))?;
    validate::check(&desc).map_err(|e| locate(e).after_warnings(warnings))?;
    Ok(desc)
}

/// Imports the meshes a description references (`[[mesh]]`, paths relative to `dir`) and
/// appends their pieces, with each mesh's transform and material overrides applied; the
/// description's `meshes` is emptied. Returns the imports' warnings.
pub fn resolve_meshes(desc: &mut SceneDescription, dir: &Path) -> Result<Vec<String>, SceneError> {
    let mut warnings = Vec::new();
    let file = dir.join("scene");
    resolve(desc, Some(&file), &mut warnings, &|e| invalid(e, None, None)).map_err(|e| e.after_warnings(&warnings))?;
    Ok(warnings)
}

fn resolve(
    desc: &mut SceneDescription,
    file: Option<&Path>,
    warnings: &mut Vec<String>,
    locate: &dyn Fn(PathError) -> SceneError,
) -> Result<(), SceneError> {
    let dir = file.and_then(Path::parent).unwrap_or(Path::new(""));
    for (i, mesh) in std::mem::take(&mut desc.meshes).into_iter().enumerate() {
        let at = ValuePath(vec![Segment::Key("mesh"), Segment::Index(i)]);
        let label = mesh
            .name
            .clone()
            .unwrap_or_else(|| import::file_label(Path::new(&mesh.file)));
        let err = |path: ValuePath, kind: Invalid| {
            locate(PathError {
                path,
                object: format!("mesh \"{label}\""),
                kind,
            })
        };
        let s = mesh.emission_scale;
        if !s.is_finite() || s < 0.0 {
            let mut path = at.clone();
            path.0.push(Segment::Key("emission_scale"));
            return Err(err(
                path,
                Invalid::OutOfRange {
                    what: "emission_scale",
                    requirement: "finite and ≥ 0",
                    value: s as f64,
                },
            ));
        }
        let path = dir.join(&mesh.file);
        let options = ImportOptions {
            emission_scale: s,
            ..Default::default()
        };
        let mut imported = import::import_file(&path, &label, &options)?;
        warnings.extend(imported.warnings.iter().map(|w| format!("{}: {w}", path.display())));
        // Overrides: imported material (by its name in the file) → a material of the scene file.
        let mut replace = std::collections::HashMap::new();
        for (from, to) in &mesh.materials {
            if !desc.materials.iter().any(|m| &m.name == to) {
                let mut path = at.clone();
                path.0.push(Segment::Key("materials"));
                let mut known: Vec<&str> = desc.materials.iter().map(|m| m.name.as_str()).collect();
                known.sort_unstable();
                return Err(err(
                    path,
                    Invalid::UnknownMaterial {
                        name: to.clone(),
                        known: if known.is_empty() {
                            "(none)".into()
                        } else {
                            known.join(", ")
                        },
                    },
                ));
            }
            match imported
                .materials
                .iter()
                .find(|m| imported.source_name(&m.name) == from)
            {
                Some(m) => {
                    replace.insert(m.name.clone(), to.clone());
                }
                None => warnings.push(format!(
                    "{}: override of material `{from}`, which the file does not define",
                    path.display()
                )),
            }
        }
        imported.materials.retain(|m| !replace.contains_key(&m.name));
        let world = mesh.transform.world_from_object();
        for mut o in imported.objects {
            if let Some(to) = replace.get(&o.material) {
                o.material = to.clone();
            }
            o.transform = mesh.transform.clone();
            desc.objects.push(o);
        }
        let point = |p: [f32; 3]| world.transform_point3(p.into()).to_array();
        let point = &point;
        for mut light in imported.lights {
            match &mut light {
                super::LightDesc::Point { position, look_at, .. } => {
                    *position = point(*position);
                    *look_at = look_at.map(point);
                }
                super::LightDesc::Spot { position, look_at, .. } => {
                    *position = point(*position);
                    *look_at = point(*look_at);
                }
            }
            desc.lights.push(light);
        }
        for mut camera in imported.cameras {
            camera.position = point(camera.position);
            camera.look_at = point(camera.look_at);
            camera.up = world.transform_vector3(camera.up.into()).to_array();
            desc.cameras.push(camera);
        }
        desc.materials.extend(imported.materials);
    }
    // IES files: read relative to the scene file, checked, and kept as text in the description.
    for light in &mut desc.lights {
        if let super::LightDesc::Point {
            name,
            ies: Some(file),
            ies_data: data @ None,
            ..
        } = light
        {
            let text =
                crate::photometry::ies::load_self_contained(&dir.join(&*file)).map_err(|source| SceneError::Ies {
                    light: name.clone(),
                    source,
                })?;
            *data = Some(text);
        }
    }
    Ok(())
}

/// How many materials, objects, cameras and lights the file itself wrote (imported ones follow).
struct Own {
    counts: [(&'static str, usize); 4],
}

impl Own {
    fn of(desc: &SceneDescription) -> Self {
        Own {
            counts: [
                ("material", desc.materials.len()),
                ("object", desc.objects.len()),
                ("camera", desc.cameras.len()),
                ("light", desc.lights.len()),
            ],
        }
    }

    /// Whether a path points into the file itself rather than into imported pieces.
    fn has(&self, path: &ValuePath) -> bool {
        match path.0.as_slice() {
            [Segment::Key(k), Segment::Index(i), ..] => self.counts.iter().all(|(key, n)| key != k || i < n),
            _ => true,
        }
    }
}

/// Checks a scene built in code (no file, so locations are object paths).
pub fn check_description(desc: &SceneDescription) -> Result<validate::Checked, SceneError> {
    validate::check(desc).map_err(|e| invalid(e, None, None))
}

fn invalid(e: PathError, file: Option<PathBuf>, line_column: Option<(usize, usize)>) -> SceneError {
    SceneError::Invalid {
        location: Location {
            file,
            line_column,
            object: Some(e.describe()),
        },
        kind: e.kind,
    }
}

/// serde_json appends " at line L column C" to its messages; the location says it already.
fn strip_json_position(message: &str) -> String {
    match message.rfind(" at line ") {
        Some(i) => message[..i].to_string(),
        None => message.to_string(),
    }
}

/// Byte offset of the value a path points to, following the path as far as the document goes.
fn toml_offset(source: &str, error: &PathError) -> Option<usize> {
    let root = DeTable::parse(source).ok()?;
    let root_span = root.span();
    let mut value = DeValue::Table(root.into_inner());
    let mut offset = None;
    for segment in &error.path.0 {
        let next = match segment {
            Segment::Key(k) => value.get(*k),
            Segment::Index(i) => value.get(*i),
        };
        match next {
            Some(v) => {
                offset = Some(v.span().start);
                value = v.get_ref().clone();
            }
            None => break,
        }
    }
    offset.or(Some(root_span.start))
}

/// The path, with the object's label, of the last key or value that starts at or before a byte
/// offset: what a deserialization error points at (an unknown key, a value of the wrong type) or
/// the table it belongs to. Parses leniently, so a document with a syntax error still names one.
fn toml_object_at(source: &str, offset: usize) -> Option<String> {
    let (root, _) = DeTable::parse_recoverable(source);
    let mut best = None;
    visit_toml(&DeValue::Table(root.into_inner()), "", "", offset, &mut best);
    best.map(|(_, path, label): (usize, String, String)| {
        if label.is_empty() {
            path
        } else {
            format!("{path} ({label})")
        }
    })
}

fn visit_toml(value: &DeValue, path: &str, label: &str, offset: usize, best: &mut Option<(usize, String, String)>) {
    // Ties go to the later, deeper node (an array of tables and its first element).
    let consider = |best: &mut Option<(usize, String, String)>, start: usize, path: &str, label: &str| {
        if start <= offset && best.as_ref().is_none_or(|(b, _, _)| start >= *b) {
            *best = Some((start, path.to_string(), label.to_string()));
        }
    };
    match value {
        DeValue::Table(table) => {
            for (key, v) in table.iter() {
                let p = if path.is_empty() {
                    key.get_ref().to_string()
                } else {
                    format!("{path}.{}", key.get_ref())
                };
                consider(best, key.span().start.min(v.span().start), &p, label);
                visit_toml(v.get_ref(), &p, label, offset, best);
            }
        }
        DeValue::Array(array) => {
            for (i, v) in array.iter().enumerate() {
                // Name the scene's objects as the checks do: `material "red"`, `object #2`.
                let own;
                let label = match (path, v.get_ref().get("name").map(|n| n.get_ref())) {
                    ("material" | "object" | "camera", Some(DeValue::String(name))) => {
                        own = format!("{path} \"{name}\"");
                        own.as_str()
                    }
                    ("object", _) => {
                        own = format!("object #{}", i + 1);
                        own.as_str()
                    }
                    _ => label,
                };
                let p = format!("{path}[{i}]");
                consider(best, v.span().start, &p, label);
                visit_toml(v.get_ref(), &p, label, offset, best);
            }
        }
        _ => {}
    }
}

/// For an unknown key in a table given in one piece (an inline table, an internally tagged
/// shape), toml points at the table; point at the key itself, the first of that name after it.
fn unknown_key_offset(source: &str, offset: usize, message: &str) -> usize {
    fn first_key_after(value: &DeValue, name: &str, offset: usize, found: &mut Option<usize>) {
        let children: Vec<_> = match value {
            DeValue::Table(table) => table
                .iter()
                .map(|(key, v)| {
                    let start = key.span().start;
                    if key.get_ref() == name && start >= offset && found.is_none_or(|f| start < f) {
                        *found = Some(start);
                    }
                    v
                })
                .collect(),
            DeValue::Array(array) => array.iter().collect(),
            _ => Vec::new(),
        };
        for v in children {
            first_key_after(v.get_ref(), name, offset, found);
        }
    }
    let Some(name) = message
        .strip_prefix("unknown field `")
        .and_then(|rest| rest.split('`').next())
    else {
        return offset;
    };
    let Ok(root) = DeTable::parse(source) else {
        return offset;
    };
    let mut found = None;
    first_key_after(&DeValue::Table(root.into_inner()), name, offset, &mut found);
    found.unwrap_or(offset)
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(source: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(source.len());
    while !source.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &source[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_column_counts_from_one() {
        assert_eq!(line_column("ab\ncd", 0), (1, 1));
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
        // Inside a multi-byte character: the character's own column, no panic.
        assert_eq!(line_column("\u{e9}x", 1), (1, 1));
        assert_eq!(line_column("ab", 99), (1, 3));
    }
}

/// A glTF file a scene's geometry came from: what an export needs to write that document again
/// with the baked light added ([`crate::export::gltf_keep`]).
#[derive(Clone, Debug, PartialEq)]
pub struct GltfSource {
    /// The `.gltf` or `.glb` file.
    pub file: PathBuf,
    /// The prefix of its objects' names (`LABEL/node`).
    pub label: String,
    /// Its placement in the scene (the `[[mesh]]` entry's transform; identity for a direct file).
    pub placement: glam::Affine3A,
}

/// The glTF files a scene's geometry is imported from: the file itself for a `.gltf`/`.glb`
/// scene, the `[[mesh]]` entries naming one for a TOML or JSON scene (read again, without
/// importing), none for anything else.
pub fn gltf_sources(path: &Path) -> Result<Vec<GltfSource>, SceneError> {
    let is_gltf = |p: &Path| {
        p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
    };
    if is_gltf(path) {
        return Ok(vec![GltfSource {
            file: path.to_path_buf(),
            label: import::file_label(path),
            placement: glam::Affine3A::IDENTITY,
        }]);
    }
    if import::is_mesh_file(path) || !path.is_file() {
        return Ok(Vec::new());
    }
    let bytes = import::read_limited(path, &import::Limits::default())?;
    let source = String::from_utf8_lossy(&bytes);
    let syntax = |message: String| SceneError::Syntax {
        location: Location {
            file: Some(path.to_path_buf()),
            line_column: None,
            object: None,
        },
        message,
    };
    let desc: SceneDescription = match path.extension().and_then(|e| e.to_str()) {
        Some("json") => serde_json::from_str(&source).map_err(|e| syntax(e.to_string()))?,
        _ => toml::from_str(&source).map_err(|e| syntax(e.to_string()))?,
    };
    let dir = path.parent().unwrap_or(Path::new(""));
    Ok(desc
        .meshes
        .iter()
        .filter(|m| is_gltf(Path::new(&m.file)))
        .map(|m| GltfSource {
            file: dir.join(&m.file),
            label: m.name.clone().unwrap_or_else(|| import::file_label(Path::new(&m.file))),
            placement: m.transform.world_from_object(),
        })
        .collect())
}
