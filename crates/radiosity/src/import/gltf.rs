//! glTF 2.0 (`.gltf` with its buffers, or `.glb`), through the `gltf` crate.
//!
//! Units. glTF's photometric quantities are read as their radiometric counterparts, one for one
//! (no 683 lm/W): this keeps the balance between emissive surfaces and punctual lights that the
//! file's author saw, and it is the reading renderers that work in "RGB watts" use.
//! - Reflectance ρ = base colour factor (RGB) × the average of the base-colour texture, where one
//!   is given and decodes (PNG, EXR, HDR; sRGB texels linearised first); else the factor alone,
//!   with a warning. Clamped into [0, 0.999]. Metallic, roughness and other maps are ignored.
//! - Emission: emissive factor × `KHR_materials_emissive_strength` is read as a radiance
//!   L in W/(m²·sr) of a Lambertian emitter, so the exitance is E = π·L W/m².
//! - `KHR_lights_punctual` point lights: intensity (candela) × colour is read as a radiant
//!   intensity I in W/sr, so the power is 4π·I W. Spot lights: the same I on the axis, with
//!   `cone_deg` = outer cone angle and `falloff_deg` = inner cone angle; power is I times the solid
//!   angle of that cone profile ([`crate::photometry::SpotCone::solid_angle`]), so the prepared
//!   light's intensity on the axis is I again. `range` is ignored; directional lights are skipped.
//! - Emissive exitance and light powers are multiplied by [`ImportOptions::emission_scale`].
//! - Perspective cameras: position, view direction (−z) and up (+y) from the node's world
//!   transform, `fov_deg` from `yfov`. Orthographic cameras are skipped.
//!
//! Node transforms are composed down the default scene (or the first, or all root nodes);
//! nodes whose transform mirrors get their triangles' winding reversed, as glTF prescribes.

use std::collections::HashMap;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use ::gltf::accessor::{DataType, Dimensions};
use ::gltf::khr_lights_punctual::Kind;
use ::gltf::mesh::Mode;
use glam::{Mat4, Vec3};

use super::{Builder, ImportOptions, Imported, Limits, error, read_limited};
use crate::error::SceneError;
use crate::photometry::SpotCone;
use crate::scene::description::{CameraDesc, LightDesc};

/// Deepest node hierarchy followed (a cycle would otherwise recurse forever).
const MAX_DEPTH: usize = 128;
/// Most node instances visited (a node can be reached along many paths).
const MAX_NODE_VISITS: usize = 1_000_000;

/// Imports a `.gltf` or `.glb` file; external buffers and images are read relative to its folder.
pub fn from_file(path: &Path, label: &str, options: &ImportOptions) -> Result<Imported, SceneError> {
    let bytes = read_limited(path, &options.limits)?;
    let dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
    import(&bytes, path, label, Some(&dir), options)
}

/// Imports glTF or GLB bytes from memory (external files cannot be read: an external buffer is an
/// error, an external image a warning). The entry point of the fuzz target.
pub fn from_bytes(bytes: &[u8], options: &ImportOptions) -> Result<Imported, SceneError> {
    import(bytes, Path::new("<memory>.gltf"), "gltf", None, options)
}

/// Imports glTF bytes; `dir` is where relative URIs point, if anywhere.
pub fn import(
    bytes: &[u8],
    file: &Path,
    label: &str,
    dir: Option<&Path>,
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
    // The gltf crate subtracts the header size from the GLB length unchecked; check it here.
    if let Some(header) = bytes.strip_prefix(b"glTF") {
        let length = header
            .get(4..8)
            .map(|l| u32::from_le_bytes([l[0], l[1], l[2], l[3]]) as usize);
        if length.is_none_or(|l| l < 12 || l > bytes.len()) {
            return Err(error(
                file,
                "GLB header",
                format!(
                    "length {length:?} is not between 12 and the file's {} bytes",
                    bytes.len()
                ),
            ));
        }
    }
    let ::gltf::Gltf { document, blob } =
        ::gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| error(file, "document", e.to_string()))?;
    // gltf-json's validation reads a primitive's POSITION accessor before it checks the index
    // (it panics on a missing one), so check those indices first.
    let root = document.as_json();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, primitive) in mesh.primitives.iter().enumerate() {
            let position = primitive
                .attributes
                .get(&::gltf::json::validation::Checked::Valid(::gltf::Semantic::Positions));
            if let Some(index) = position.filter(|i| i.value() >= root.accessors.len()) {
                return Err(error(
                    file,
                    format!("mesh {m} primitive {p}"),
                    format!(
                        "POSITION accessor {} does not exist ({} accessors)",
                        index.value(),
                        root.accessors.len()
                    ),
                ));
            }
        }
    }
    let document =
        ::gltf::Document::from_json(document.into_json()).map_err(|e| error(file, "document", e.to_string()))?;
    let ctx = Context { dir, limits };

    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let element = format!("buffer {}", buffer.index());
        let data = match buffer.source() {
            ::gltf::buffer::Source::Bin => blob
                .clone()
                .ok_or_else(|| error(file, &element, "refers to the GLB binary chunk, which is missing"))?,
            ::gltf::buffer::Source::Uri(uri) => ctx.uri(uri).map_err(|m| error(file, &element, m))?,
        };
        if data.len() < buffer.length() {
            return Err(error(
                file,
                &element,
                format!(
                    "has {} bytes, fewer than the {} it declares",
                    data.len(),
                    buffer.length()
                ),
            ));
        }
        buffers.push(data);
    }

    let mut b = Builder::new(file, label, limits);
    let mut texture_cache: HashMap<usize, Option<[f32; 3]>> = HashMap::new();
    let mut materials = Vec::new();
    for m in document.materials() {
        let index = m.index().unwrap_or(0);
        let name = m.name().map_or_else(|| format!("material{index}"), str::to_string);
        let pbr = m.pbr_metallic_roughness();
        let factor = pbr.base_color_factor();
        let mut reflectance = [factor[0], factor[1], factor[2]];
        if let Some(info) = pbr.base_color_texture() {
            let image = info.texture().source();
            let average = *texture_cache
                .entry(image.index())
                .or_insert_with(|| match ctx.texture_average(&image, &buffers) {
                    Ok(avg) => Some(avg),
                    Err(message) => {
                        b.warn(format!(
                            "material `{name}`: base-colour texture (image {}) skipped, using the factor alone: {message}",
                            image.index()
                        ));
                        None
                    }
                });
            if let Some(avg) = average {
                reflectance = [0, 1, 2].map(|k| reflectance[k] * avg[k]);
            }
        }
        let strength = m.emissive_strength().unwrap_or(1.0);
        let emission = m
            .emissive_factor()
            .map(|e| std::f32::consts::PI * e * strength * options.emission_scale);
        if m.emissive_texture().is_some() {
            b.warn(format!("material `{name}`: emissive texture ignored"));
        }
        if reflectance.iter().chain(&emission).any(|v| !v.is_finite()) {
            return Err(error(file, format!("material {index} `{name}`"), "non-finite colour"));
        }
        materials.push(b.material(&name, reflectance, emission));
    }

    let roots: Vec<::gltf::Node> = match document.default_scene().or_else(|| document.scenes().next()) {
        Some(scene) => scene.nodes().collect(),
        None => {
            let mut child = vec![false; document.nodes().len()];
            for node in document.nodes() {
                for c in node.children() {
                    child[c.index()] = true;
                }
            }
            document.nodes().filter(|n| !child[n.index()]).collect()
        }
    };
    let mut stack: Vec<(::gltf::Node, Mat4, usize)> = roots.into_iter().rev().map(|n| (n, Mat4::IDENTITY, 0)).collect();
    let mut visits = 0usize;
    while let Some((node, parent, depth)) = stack.pop() {
        visits += 1;
        let element = format!("node {}", node.index());
        if depth > MAX_DEPTH {
            return Err(error(
                file,
                element,
                format!("node hierarchy deeper than {MAX_DEPTH} (a cycle?)"),
            ));
        }
        if visits > MAX_NODE_VISITS {
            return Err(error(
                file,
                element,
                format!("more than {MAX_NODE_VISITS} node instances"),
            ));
        }
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        let node_name = node
            .name()
            .map_or_else(|| format!("node{}", node.index()), str::to_string);
        if let Some(mesh) = node.mesh() {
            let object = match node.name().or(mesh.name()) {
                Some(n) => n.to_string(),
                None => format!("mesh{}", mesh.index()),
            };
            for primitive in mesh.primitives() {
                let element = format!("mesh {} primitive {}", mesh.index(), primitive.index());
                let material = match primitive.material().index().and_then(|i| materials.get(i)) {
                    Some(name) => name.clone(),
                    None => b.default_material(),
                };
                ctx.primitive(&mut b, &primitive, &buffers, world, &object, &material)
                    .map_err(|m| error(file, element, m))??;
            }
        }
        if let Some(camera) = node.camera() {
            let name = camera
                .name()
                .map_or_else(|| format!("camera{}", camera.index()), str::to_string);
            match camera.projection() {
                ::gltf::camera::Projection::Perspective(p) => {
                    let (position, forward, up) = frame(world);
                    let fov_deg = p.yfov().to_degrees();
                    if forward.is_some() && (fov_deg > 0.0 && fov_deg < 180.0) {
                        let name = b.unique_name("camera", &name);
                        b.camera(CameraDesc {
                            name,
                            position: position.to_array(),
                            look_at: (position + forward.unwrap_or(Vec3::NEG_Z)).to_array(),
                            up: up.to_array(),
                            fov_deg,
                        });
                    } else {
                        b.warn(format!(
                            "camera `{name}` ({node_name}): degenerate transform or field of view; skipped"
                        ));
                    }
                }
                ::gltf::camera::Projection::Orthographic(_) => {
                    b.warn(format!(
                        "camera `{name}` ({node_name}): orthographic cameras are not supported; skipped"
                    ));
                }
            }
        }
        if let Some(light) = node.light() {
            let name = light
                .name()
                .map_or_else(|| format!("light{}", light.index()), str::to_string);
            let intensity = light.color().map(|c| c * light.intensity() * options.emission_scale);
            let (position, forward, _) = frame(world);
            if light.range().is_some() {
                b.warn(format!(
                    "light `{name}`: range ignored (lights fall off with 1/r² without cut-off)"
                ));
            }
            let usable = intensity.iter().all(|i| i.is_finite() && *i >= 0.0)
                && intensity.iter().any(|&i| i > 0.0)
                && position.is_finite();
            match light.kind() {
                Kind::Directional => {
                    b.warn(format!("light `{name}`: directional lights are not supported; skipped"));
                }
                _ if !usable => {
                    b.warn(format!(
                        "light `{name}`: zero, negative or non-finite intensity; skipped"
                    ));
                }
                Kind::Point => {
                    let name = b.unique_name("light", &name);
                    b.light(LightDesc::point(
                        &name,
                        position.to_array(),
                        intensity.map(|i| 4.0 * std::f32::consts::PI * i),
                    ));
                }
                Kind::Spot {
                    inner_cone_angle,
                    outer_cone_angle,
                } => {
                    let cone_deg = outer_cone_angle.to_degrees().clamp(0.01, 90.0);
                    let falloff_deg = inner_cone_angle.to_degrees().clamp(0.0, cone_deg);
                    let Some(axis) = forward else {
                        b.warn(format!("light `{name}`: degenerate transform; skipped"));
                        continue;
                    };
                    if !(cone_deg.is_finite() && falloff_deg.is_finite()) {
                        b.warn(format!("light `{name}`: non-finite cone angles; skipped"));
                        continue;
                    }
                    let cone = SpotCone {
                        axis,
                        cos_cone: cone_deg.to_radians().cos(),
                        cos_falloff: falloff_deg.to_radians().cos(),
                    };
                    let name = b.unique_name("light", &name);
                    b.light(LightDesc::Spot {
                        name,
                        position: position.to_array(),
                        look_at: (position + axis).to_array(),
                        power: Some(intensity.map(|i| i * cone.solid_angle())),
                        lumens: None,
                        candela: None,
                        color: None,
                        cone_deg,
                        falloff_deg: Some(falloff_deg),
                    });
                }
            }
        }
        for child in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((child, world, depth + 1));
        }
    }
    Ok(b.finish())
}

/// Position, unit view direction (−z) and up (+y) of a node's frame; the direction is `None`
/// where the transform collapses it.
fn frame(world: Mat4) -> (Vec3, Option<Vec3>, Vec3) {
    let position = world.transform_point3(Vec3::ZERO);
    let forward = world.transform_vector3(Vec3::NEG_Z).try_normalize();
    let up = world.transform_vector3(Vec3::Y).try_normalize().unwrap_or(Vec3::Y);
    (position, forward, up)
}

/// The bytes a buffer or image URI names (a `data:` URI or a file relative to `dir`), within
/// `limits`; for exports that write a document again.
pub(crate) fn uri_bytes(dir: &Path, uri: &str, limits: &Limits) -> Result<Vec<u8>, String> {
    Context { dir: Some(dir), limits }.uri(uri)
}

struct Context<'a> {
    dir: Option<&'a Path>,
    limits: &'a Limits,
}

impl Context<'_> {
    /// The bytes of a `data:` URI or of a file relative to the glTF file.
    fn uri(&self, uri: &str) -> Result<Vec<u8>, String> {
        if let Some(rest) = uri.strip_prefix("data:") {
            let (header, payload) = rest.split_once(',').ok_or("data URI without a comma")?;
            if !header.ends_with(";base64") {
                return Err("data URI is not base64".into());
            }
            if payload.len() as u64 / 4 * 3 > self.limits.max_file_bytes {
                return Err(format!(
                    "data URI holds more than the limit of {} bytes",
                    self.limits.max_file_bytes
                ));
            }
            return base64_decode(payload).ok_or_else(|| "data URI is not valid base64".into());
        }
        if uri.contains("://") {
            return Err(format!("URI `{uri}`: only data URIs and relative paths are supported"));
        }
        let Some(dir) = self.dir else {
            return Err(format!(
                "URI `{uri}` names an external file, which an in-memory import cannot read"
            ));
        };
        let path: PathBuf = dir.join(percent_decode(uri));
        read_limited(&path, self.limits).map_err(|e| e.to_string())
    }

    /// Average linear RGB of an image.
    fn texture_average(&self, image: &::gltf::Image, buffers: &[Vec<u8>]) -> Result<[f32; 3], String> {
        let bytes: Vec<u8> = match image.source() {
            ::gltf::image::Source::View { view, .. } => view_bytes(&view, buffers)?.to_vec(),
            ::gltf::image::Source::Uri { uri, .. } => self.uri(uri)?,
        };
        let mut reader = image::ImageReader::new(Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| e.to_string())?;
        let mut limits = image::Limits::default();
        limits.max_image_width = Some(16384);
        limits.max_image_height = Some(16384);
        limits.max_alloc = Some(self.limits.max_file_bytes.min(1 << 30));
        reader.limits(limits);
        let decoded = reader.decode().map_err(|e| e.to_string())?;
        let srgb = !matches!(decoded.color(), image::ColorType::Rgb32F | image::ColorType::Rgba32F);
        let rgb = decoded.to_rgb32f();
        let pixels = rgb.as_raw().len() / 3;
        if pixels == 0 {
            return Err("empty image".into());
        }
        // At most about a million samples, evenly spaced.
        let step = (pixels / (1 << 20)).max(1);
        let mut sum = [0.0f64; 3];
        let mut n = 0usize;
        for p in rgb.as_raw().chunks_exact(3).step_by(step) {
            for k in 0..3 {
                let v = if srgb { srgb_to_linear(p[k]) } else { p[k] };
                sum[k] += v.max(0.0) as f64;
            }
            n += 1;
        }
        Ok(sum.map(|s| (s / n as f64) as f32))
    }

    /// Adds a primitive's triangles. The outer error is a message about this primitive; the
    /// inner one a limit of the whole file.
    fn primitive(
        &self,
        b: &mut Builder,
        primitive: &::gltf::Primitive,
        buffers: &[Vec<u8>],
        world: Mat4,
        object: &str,
        material: &str,
    ) -> Result<Result<(), SceneError>, String> {
        let mode = primitive.mode();
        if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
            b.warn(format!(
                "{object}: primitive {} is {mode:?}, not triangles; skipped",
                primitive.index()
            ));
            return Ok(Ok(()));
        }
        let positions = primitive
            .get(&::gltf::Semantic::Positions)
            .ok_or("no POSITION attribute")?;
        if positions.data_type() != DataType::F32 || positions.dimensions() != Dimensions::Vec3 {
            return Err(format!("POSITION accessor {} is not float VEC3", positions.index()));
        }
        let points: Vec<Vec3> = self
            .elements(&positions, buffers, 12)?
            .map(|e| Vec3::from_array([0, 4, 8].map(|o| f32::from_le_bytes([e[o], e[o + 1], e[o + 2], e[o + 3]]))))
            .map(|p| world.transform_point3(p))
            .collect();
        let indices: Vec<u32> = match primitive.indices() {
            None => (0..points.len() as u32).collect(),
            Some(acc) => {
                if acc.dimensions() != Dimensions::Scalar {
                    return Err(format!("index accessor {} is not SCALAR", acc.index()));
                }
                let size = match acc.data_type() {
                    DataType::U8 => 1,
                    DataType::U16 => 2,
                    DataType::U32 => 4,
                    t => return Err(format!("index accessor {} has component type {t:?}", acc.index())),
                };
                let indices: Vec<u32> = self
                    .elements(&acc, buffers, size)?
                    .map(|e| match size {
                        1 => e[0] as u32,
                        2 => u16::from_le_bytes([e[0], e[1]]) as u32,
                        _ => u32::from_le_bytes([e[0], e[1], e[2], e[3]]),
                    })
                    .collect();
                if let Some((k, &i)) = indices.iter().enumerate().find(|(_, i)| **i as usize >= points.len()) {
                    return Err(format!(
                        "index {k} (accessor {}) is {i}, but there are only {} vertices",
                        acc.index(),
                        points.len()
                    ));
                }
                indices
            }
        };
        let n = indices.len();
        let triangles: Vec<[u32; 3]> = match mode {
            Mode::Triangles => indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
            Mode::TriangleStrip => (0..n.saturating_sub(2))
                .map(|i| {
                    if i % 2 == 0 {
                        [indices[i], indices[i + 1], indices[i + 2]]
                    } else {
                        [indices[i + 1], indices[i], indices[i + 2]]
                    }
                })
                .collect(),
            _ => (1..n.saturating_sub(1))
                .map(|i| [indices[0], indices[i], indices[i + 1]])
                .collect(),
        };
        if triangles.len() > self.limits.max_faces {
            return Err(format!(
                "{} triangles, more than the limit of {}",
                triangles.len(),
                self.limits.max_faces
            ));
        }
        let mirrored = world.determinant() < 0.0;
        for t in triangles {
            let mut v = t.map(|i| points[i as usize]);
            if mirrored {
                v.swap(1, 2);
            }
            if let Err(e) = b.face(object, material, &v, None) {
                return Ok(Err(e));
            }
        }
        Ok(Ok(()))
    }

    /// The elements of an accessor (each `size` bytes), checked against its view and buffer.
    fn elements<'b>(
        &self,
        accessor: &::gltf::Accessor,
        buffers: &'b [Vec<u8>],
        size: usize,
    ) -> Result<impl Iterator<Item = &'b [u8]> + use<'b>, String> {
        let at = || format!("accessor {}", accessor.index());
        if accessor.sparse().is_some() {
            return Err(format!("{}: sparse accessors are not supported", at()));
        }
        let count = accessor.count();
        if count > self.limits.max_vertices {
            return Err(format!(
                "{}: {count} elements, more than the limit of {}",
                at(),
                self.limits.max_vertices
            ));
        }
        let view = accessor
            .view()
            .ok_or_else(|| format!("{}: no buffer view (all-zero accessors are not supported)", at()))?;
        let data = view_bytes(&view, buffers)?;
        let stride = view.stride().unwrap_or(size);
        if stride < size {
            return Err(format!(
                "{}: stride {stride} is smaller than an element ({size} bytes)",
                at()
            ));
        }
        let start = accessor.offset();
        let end = match count {
            0 => Some(start),
            _ => (count - 1)
                .checked_mul(stride)
                .and_then(|s| s.checked_add(start))
                .and_then(|s| s.checked_add(size)),
        };
        if end.is_none_or(|e| e > data.len()) {
            return Err(format!(
                "{}: {count} elements of {size} bytes from offset {start} with stride {stride} run past its buffer view ({} bytes)",
                at(),
                data.len()
            ));
        }
        Ok((0..count).map(move |i| &data[start + i * stride..start + i * stride + size]))
    }
}

/// The bytes of a buffer view, checked against its buffer.
fn view_bytes<'b>(view: &::gltf::buffer::View, buffers: &'b [Vec<u8>]) -> Result<&'b [u8], String> {
    let buffer = buffers
        .get(view.buffer().index())
        .ok_or_else(|| format!("buffer view {}: no buffer {}", view.index(), view.buffer().index()))?;
    view.offset()
        .checked_add(view.length())
        .and_then(|end| buffer.get(view.offset()..end))
        .ok_or_else(|| {
            format!(
                "buffer view {}: bytes {}..+{} run past buffer {} ({} bytes)",
                view.index(),
                view.offset(),
                view.length(),
                view.buffer().index(),
                buffer.len()
            )
        })
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Decodes standard base64 (with or without padding); `None` on any other character.
fn base64_decode(text: &str) -> Option<Vec<u8>> {
    let value = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            _ => return None,
        } as u32)
    };
    let body = text.trim_end_matches('=').as_bytes();
    let mut out = Vec::with_capacity(body.len() / 4 * 3 + 2);
    for chunk in body.chunks(4) {
        if chunk.len() == 1 {
            return None;
        }
        let mut bits = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            bits |= value(c)? << (18 - 6 * i);
        }
        let bytes = bits.to_be_bytes();
        out.extend_from_slice(&bytes[1..chunk.len()]);
    }
    Some(out)
}

/// Decodes `%XX` escapes of a relative URI.
fn percent_decode(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%'
            && let Some(v) = uri.get(i + 1..i + 3).and_then(|h| u8::from_str_radix(h, 16).ok())
        {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_round_trips_known_text() {
        assert_eq!(base64_decode("TWFu").unwrap(), b"Man");
        assert_eq!(base64_decode("TWE=").unwrap(), b"Ma");
        assert_eq!(base64_decode("TQ==").unwrap(), b"M");
        assert_eq!(base64_decode("").unwrap(), b"");
        assert!(base64_decode("T").is_none());
        assert!(base64_decode("TW!u").is_none());
        assert_eq!(percent_decode("my%20room.bin"), "my room.bin");
        assert_eq!(percent_decode("100%"), "100%");
    }
}
