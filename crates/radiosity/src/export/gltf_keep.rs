//! A `.glb` that keeps the glTF document a scene was imported from and adds the baked light to
//! it, instead of writing a new flat mesh ([`super::gltf`]).
//!
//! The input document is read with the `gltf` crate's `json` types, edited and written again, so
//! its nodes (names, transforms, hierarchy), meshes, materials, textures, samplers, cameras,
//! extensions and extras stay as they were. Its buffers are copied into the GLB binary chunk
//! (buffer views moved accordingly) and external or `data:` images embedded there too.
//!
//! Added to every triangle primitive reached from the scene (the one the import reads):
//! - `COLOR_0` (or the first free `COLOR_n` when the model has its own vertex colours): float
//!   VEC3, the displayed colour radiance B/π × `exposure_scale`, clamped to [0, 1] — the mapping of
//!   the flat export;
//! - `_RADIOSITY`: float VEC3, the displayed radiosity B in W/m², linear and unclamped.
//!
//! Each vertex is baked where it lies in the scene (its node's world transform after the
//! `[[mesh]]` placement): on every triangle of the primitive that uses it, the baked mesh is
//! sampled at the vertex on that triangle's own surface (the nearest baked triangle with the same
//! orientation, interpolated linearly as a GPU shows it), and the samples are averaged. A mesh
//! used by several nodes is copied for each further node, since each instance is lit differently.
//!
//! With a `[[mesh]]` placement other than the identity, the document's root nodes go under a new
//! root node holding that placement (named after the mesh's label), so the file's world is the
//! scene's. The scene's other surfaces (a room around the model, other imported files) follow as
//! one more root node, `radiosity: scene surfaces`, written as the flat export writes them (an
//! unlit material showing `COLOR_0`). `asset.extras.radiosity` states the mapping and the
//! exposure scale.

use std::collections::HashMap;
use std::path::Path;

use ::gltf::json::{self, Index};
use glam::{Mat4, Vec3};
use serde_json::json;

use super::{BakedMesh, ExportError};
use crate::color::Rgb;
use crate::prepared::PreparedScene;
use crate::scene::GltfSource;

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
/// Deepest node hierarchy followed, as the import.
const MAX_DEPTH: usize = 128;
/// Most node instances visited, as the import.
const MAX_NODE_VISITS: usize = 1_000_000;
/// Name of the node holding the scene's surfaces that are not the glTF's.
pub const SCENE_SURFACES_NODE: &str = "radiosity: scene surfaces";

/// The bytes of a `.glb`: `source`'s document with the light of `baked` (baked on `scene`'s mesh)
/// added to its primitives, and the scene's other surfaces as a flat mesh.
pub fn to_glb(source: &GltfSource, scene: &PreparedScene, baked: &BakedMesh) -> Result<Vec<u8>, ExportError> {
    let err = |message: String| ExportError::Source {
        file: source.file.clone(),
        message,
    };
    let limits = crate::import::Limits::default();
    let bytes = crate::import::read_limited(&source.file, &limits).map_err(|e| err(e.to_string()))?;
    let dir = source.file.parent().unwrap_or(Path::new(""));
    let ::gltf::Gltf { document, blob } = ::gltf::Gltf::from_slice(&bytes).map_err(|e| err(e.to_string()))?;

    let mut buffers = Vec::new();
    for buffer in document.buffers() {
        let data = match buffer.source() {
            ::gltf::buffer::Source::Bin => blob.clone().ok_or_else(|| err("no GLB binary chunk".into()))?,
            ::gltf::buffer::Source::Uri(uri) => {
                crate::import::gltf::uri_bytes(dir, uri, &limits).map_err(|m| err(format!("buffer: {m}")))?
            }
        };
        if data.len() < buffer.length() {
            return Err(err(format!("buffer {} is shorter than it declares", buffer.index())));
        }
        buffers.push(data);
    }

    // Which surfaces are the glTF's: its objects are named `LABEL/…`.
    let prefix = format!("{}/", source.label);
    let ours: Vec<bool> = scene.surfaces.iter().map(|s| s.object.starts_with(&prefix)).collect();
    let is_ours = |s: u32| ours.get(s as usize).copied().unwrap_or(false);
    let lookup = Lookup::new(baked, &is_ours);

    // The node instances with a mesh, in the import's order, with their world transforms.
    let placement = Mat4::from(source.placement);
    let roots: Vec<usize> = match document.default_scene().or_else(|| document.scenes().next()) {
        Some(s) => s.nodes().map(|n| n.index()).collect(),
        None => {
            let mut child = vec![false; document.nodes().len()];
            for node in document.nodes() {
                for c in node.children() {
                    child[c.index()] = true;
                }
            }
            (0..child.len()).filter(|&i| !child[i]).collect()
        }
    };
    let nodes: Vec<::gltf::Node> = document.nodes().collect();
    let mut instances: Vec<(usize, usize, Mat4)> = Vec::new();
    let mut stack: Vec<(usize, Mat4, usize)> = roots.iter().rev().map(|&n| (n, placement, 0)).collect();
    let mut visits = 0usize;
    while let Some((n, parent, depth)) = stack.pop() {
        visits += 1;
        if depth > MAX_DEPTH || visits > MAX_NODE_VISITS {
            return Err(err("node hierarchy too deep or too large (a cycle?)".into()));
        }
        let node = &nodes[n];
        let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            instances.push((n, mesh.index(), world));
        }
        for c in node.children().collect::<Vec<_>>().into_iter().rev() {
            stack.push((c.index(), world, depth + 1));
        }
    }

    // Values per vertex of each primitive instance, read from the original document.
    let mut baked_prims: Vec<(usize, usize, usize, Vec<Rgb>)> = Vec::new(); // (node, mesh, primitive, B)
    for &(n, m, world) in &instances {
        let mesh = document
            .meshes()
            .nth(m)
            .ok_or_else(|| err(format!("node {n}: no mesh {m}")))?;
        for primitive in mesh.primitives() {
            let mode = primitive.mode();
            if !matches!(
                mode,
                ::gltf::mesh::Mode::Triangles | ::gltf::mesh::Mode::TriangleStrip | ::gltf::mesh::Mode::TriangleFan
            ) {
                continue;
            }
            let reader = primitive.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
            let Some(positions) = reader.read_positions() else {
                continue;
            };
            let points: Vec<Vec3> = positions.map(|p| world.transform_point3(Vec3::from(p))).collect();
            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..points.len() as u32).collect(),
            };
            if indices.iter().any(|&i| i as usize >= points.len()) {
                return Err(err(format!(
                    "mesh {m} primitive {}: index out of range",
                    primitive.index()
                )));
            }
            let values = vertex_values(&points, &triangles(mode, &indices), world.determinant() < 0.0, &lookup);
            baked_prims.push((n, m, primitive.index(), values));
        }
    }

    // Edit the document.
    let mut root = document.into_json();
    let mut bin: Vec<u8> = Vec::new();
    let mut bases = Vec::new();
    for (data, buffer) in buffers.iter().zip(&root.buffers) {
        pad4(&mut bin);
        bases.push(bin.len() as u64);
        bin.extend_from_slice(&data[..buffer.byte_length.0 as usize]);
    }
    for view in &mut root.buffer_views {
        let base = bases.get(view.buffer.value()).copied().unwrap_or(0);
        view.byte_offset = Some(json::validation::USize64(base + view.byte_offset.map_or(0, |o| o.0)));
        view.buffer = Index::new(0);
    }
    // External and data-URI images into the binary chunk; one that cannot be read keeps its URI.
    for i in 0..root.images.len() {
        let Some(uri) = root.images[i].uri.clone() else {
            continue;
        };
        let Ok(data) = crate::import::gltf::uri_bytes(dir, &uri, &limits) else {
            continue;
        };
        let mime = match data.get(..4) {
            Some([0x89, b'P', b'N', b'G']) => "image/png",
            Some([0xFF, 0xD8, 0xFF, _]) => "image/jpeg",
            _ => continue,
        };
        let view = push_view(&mut root, &mut bin, &data, None)?;
        let image = &mut root.images[i];
        image.uri = None;
        image.buffer_view = Some(view);
        image.mime_type = Some(json::image::MimeType(mime.into()));
    }

    let mut mesh_of_node: HashMap<usize, usize> = HashMap::new();
    let mut used_mesh = vec![false; root.meshes.len()];
    for (n, m, p, values) in &baked_prims {
        let target = match mesh_of_node.get(n) {
            Some(&t) => t,
            None => {
                let t = if used_mesh[*m] {
                    let copy = root.meshes[*m].clone();
                    root.push(copy).value()
                } else {
                    used_mesh[*m] = true;
                    *m
                };
                root.nodes[*n].mesh = Some(Index::new(t as u32));
                mesh_of_node.insert(*n, t);
                t
            }
        };
        let colors: Vec<[f32; 3]> = values.iter().map(|b| display(*b, baked.exposure_scale)).collect();
        let radiosity: Vec<[f32; 3]> = values.iter().map(|b| b.to_array()).collect();
        let color = push_vec3(&mut root, &mut bin, &colors, false)?;
        let hdr = push_vec3(&mut root, &mut bin, &radiosity, false)?;
        let attributes = &mut root.meshes[target].primitives[*p].attributes;
        let set = (0..)
            .find(|k| !attributes.contains_key(&json::validation::Checked::Valid(json::mesh::Semantic::Colors(*k))))
            .unwrap_or(0);
        attributes.insert(
            json::validation::Checked::Valid(json::mesh::Semantic::Colors(set)),
            color,
        );
        attributes.insert(
            json::validation::Checked::Valid(json::mesh::Semantic::Extras("RADIOSITY".into())),
            hdr,
        );
    }

    // The wrapper node with the placement, and the scene's other surfaces.
    let scene_index = root.scene.map_or(0, |s| s.value());
    if root.scenes.is_empty() {
        let scene: json::Scene = from_value(json!({ "nodes": roots }))?;
        root.push(scene);
        root.scene = Some(Index::new(0));
    }
    let mut scene_roots: Vec<Index<json::Node>> = root.scenes[scene_index].nodes.clone();
    if source.placement != glam::Affine3A::IDENTITY {
        let (scale, rotation, translation) = placement.to_scale_rotation_translation();
        let wrapper: json::Node = from_value(json!({
            "name": source.label,
            "children": scene_roots,
            "translation": translation.to_array(),
            "rotation": rotation.normalize().to_array(),
            "scale": scale.to_array(),
        }))?;
        scene_roots = vec![root.push(wrapper)];
    }
    let others = subset(baked, &|s| !is_ours(s));
    if !others.faces.is_empty() {
        let node = push_flat_mesh(&mut root, &mut bin, &others)?;
        scene_roots.push(node);
        let unlit = "KHR_materials_unlit".to_string();
        if !root.extensions_used.contains(&unlit) {
            root.extensions_used.push(unlit);
        }
    }
    root.scenes[scene_index].nodes = scene_roots;

    let note = json!({
        "color_0": format!(
            "{}; COLOR_0 (or the first free COLOR_n) added to the model's primitives, with _RADIOSITY",
            baked.description()
        ),
        "exposure_scale": baked.exposure_scale,
        "radiosity_attribute": "_RADIOSITY: displayed radiosity B, W/m^2, linear, unclamped",
        "units": "metres; radiosity W/m^2; colour radiance W/(m^2 sr) x exposure_scale",
        "scene_surfaces_node": SCENE_SURFACES_NODE,
    });
    let mut extras = match root
        .asset
        .extras
        .as_ref()
        .map(|r| serde_json::from_str::<serde_json::Value>(r.get()))
    {
        Some(Ok(serde_json::Value::Object(map))) => serde_json::Value::Object(map),
        _ => json!({}),
    };
    extras["radiosity"] = note;
    root.asset.extras = Some(serde_json::value::to_raw_value(&extras).map_err(|e| err(e.to_string()))?);

    pad4(&mut bin);
    root.buffers = vec![from_value(json!({ "byteLength": bin.len() }))?];
    let json_bytes = root.to_vec().map_err(|e| err(e.to_string()))?;
    super::gltf::glb(json_bytes, bin)
}

/// The displayed colour of radiosity `b`: B/π × `scale`, clamped to [0, 1].
fn display(b: Rgb, scale: f32) -> [f32; 3] {
    (b / std::f32::consts::PI * scale).clamp(Rgb::ZERO, Rgb::ONE).to_array()
}

/// Triangles of a primitive's index list, as the import reads them.
fn triangles(mode: ::gltf::mesh::Mode, indices: &[u32]) -> Vec<[u32; 3]> {
    let n = indices.len();
    match mode {
        ::gltf::mesh::Mode::TriangleStrip => (0..n.saturating_sub(2))
            .map(|i| {
                if i % 2 == 0 {
                    [indices[i], indices[i + 1], indices[i + 2]]
                } else {
                    [indices[i + 1], indices[i], indices[i + 2]]
                }
            })
            .collect(),
        ::gltf::mesh::Mode::TriangleFan => (1..n.saturating_sub(1))
            .map(|i| [indices[0], indices[i], indices[i + 1]])
            .collect(),
        _ => indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    }
}

/// Each vertex's radiosity: the mean of the baked mesh sampled at it on each of its triangles'
/// surfaces (the surface under the triangle's centroid, so that coplanar neighbours, which
/// Gouraud shading keeps apart, are not mixed up); a vertex on no usable triangle takes the
/// nearest baked point.
fn vertex_values(points: &[Vec3], tris: &[[u32; 3]], mirrored: bool, lookup: &Lookup) -> Vec<Rgb> {
    let mut sum = vec![Rgb::ZERO; points.len()];
    let mut count = vec![0u32; points.len()];
    for t in tris {
        let [a, b, c] = t.map(|i| points[i as usize]);
        let mut normal = (b - a).cross(c - a);
        if mirrored {
            normal = -normal;
        }
        let Some(normal) = normal.try_normalize() else {
            continue;
        };
        let Some((_, surface)) = lookup.at((a + b + c) / 3.0, Some(normal), None) else {
            continue;
        };
        for &i in t {
            if let Some((v, _)) = lookup.at(points[i as usize], Some(normal), Some(surface)) {
                sum[i as usize] += v;
                count[i as usize] += 1;
            }
        }
    }
    (0..points.len())
        .map(|i| match count[i] {
            0 => lookup.at(points[i], None, None).map_or(Rgb::ZERO, |(v, _)| v),
            c => sum[i] / c as f32,
        })
        .collect()
}

/// The baked triangles of some surfaces in a uniform grid, for sampling the baked radiosity at
/// points on them.
struct Lookup<'a> {
    baked: &'a BakedMesh,
    tris: Vec<[u32; 3]>,
    normals: Vec<Vec3>,
    origin: Vec3,
    cell: f32,
    cells: HashMap<[i32; 3], Vec<u32>>,
}

impl<'a> Lookup<'a> {
    fn new(baked: &'a BakedMesh, keep: &dyn Fn(u32) -> bool) -> Self {
        let p = |i: u32| Vec3::from(baked.positions[i as usize]);
        let tris: Vec<[u32; 3]> = baked
            .triangles()
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .filter(|t| keep(baked.surfaces[t[0] as usize]))
            .collect();
        let normals = tris.iter().map(|t| Vec3::from(baked.normals[t[0] as usize])).collect();
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        let mut mean_size = 0.0;
        for t in &tris {
            let (a, b) = t.iter().fold((lo, hi), |(l, h), &i| (l.min(p(i)), h.max(p(i))));
            (lo, hi) = (a, b);
            let (tl, th) = t.iter().fold(
                (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(l, h), &i| (l.min(p(i)), h.max(p(i))),
            );
            mean_size += (th - tl).max_element() / tris.len() as f32;
        }
        let extent = (hi - lo).max_element().max(1e-6);
        // About a triangle a cell, at most 256 cells along the longest side.
        let cell = mean_size.max(extent / 256.0).max(1e-6);
        let eps = 1e-4 * cell;
        let mut cells: HashMap<[i32; 3], Vec<u32>> = HashMap::new();
        let key = |q: Vec3| ((q - lo) / cell).floor().as_ivec3().to_array();
        for (k, t) in tris.iter().enumerate() {
            let (tl, th) = t.iter().fold(
                (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(l, h), &i| (l.min(p(i)), h.max(p(i))),
            );
            let (a, b) = (key(tl - eps), key(th + eps));
            for x in a[0]..=b[0] {
                for y in a[1]..=b[1] {
                    for z in a[2]..=b[2] {
                        cells.entry([x, y, z]).or_default().push(k as u32);
                    }
                }
            }
        }
        Lookup {
            baked,
            tris,
            normals,
            origin: lo,
            cell,
            cells,
        }
    }

    /// The baked radiosity at the nearest point to `q` on a triangle facing `normal` and of
    /// `surface` (any, if `None`), with that triangle's surface: the triangles of `q`'s cell
    /// first, all of them if none there fits.
    fn at(&self, q: Vec3, normal: Option<Vec3>, surface: Option<u32>) -> Option<(Rgb, u32)> {
        let fits = |k: u32| {
            let t = self.tris[k as usize];
            normal.is_none_or(|n| self.normals[k as usize].dot(n) > 0.9)
                && surface.is_none_or(|s| self.baked.surfaces[t[0] as usize] == s)
        };
        let key = ((q - self.origin) / self.cell).floor().as_ivec3().to_array();
        let best = |candidates: &mut dyn Iterator<Item = u32>| {
            candidates
                .filter(|&k| fits(k))
                .map(|k| {
                    let t = self.tris[k as usize];
                    let [a, b, c] = t.map(|i| Vec3::from(self.baked.positions[i as usize]));
                    let w = closest_barycentric(q, a, b, c);
                    let point = a * w[0] + b * w[1] + c * w[2];
                    (q.distance_squared(point), t, w)
                })
                .min_by(|x, y| x.0.total_cmp(&y.0))
        };
        let near = self
            .cells
            .get(&key)
            .and_then(|list| best(&mut list.iter().copied()))
            .filter(|(d2, _, _)| d2.sqrt() <= 1e-3 * self.cell);
        let (_, t, w) = near.or_else(|| best(&mut (0..self.tris.len() as u32)))?;
        let r = |i: usize| self.baked.radiosity[t[i] as usize];
        Some((
            r(0) * w[0] + r(1) * w[1] + r(2) * w[2],
            self.baked.surfaces[t[0] as usize],
        ))
    }
}

/// Barycentric weights of the point of triangle `abc` nearest to `p` (Ericson, *Real-Time
/// Collision Detection*, 5.1.5).
fn closest_barycentric(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> [f32; 3] {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return [0.0, 1.0, 0.0];
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return [1.0 - v, v, 0.0];
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return [0.0, 0.0, 1.0];
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return [1.0 - w, 0.0, w];
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return [0.0, 1.0 - w, w];
    }
    let denom = va + vb + vc;
    if denom.abs() < f32::MIN_POSITIVE {
        return [1.0, 0.0, 0.0];
    }
    let (v, w) = (vb / denom, vc / denom);
    [1.0 - v - w, v, w]
}

/// The faces (and their vertices) of the baked mesh whose surface `keep` keeps.
fn subset(baked: &BakedMesh, keep: &dyn Fn(u32) -> bool) -> BakedMesh {
    let mut out = BakedMesh {
        positions: Vec::new(),
        normals: Vec::new(),
        radiosity: Vec::new(),
        faces: Vec::new(),
        surfaces: Vec::new(),
        lightmap: None,
        ..baked.clone()
    };
    let mut new_index = vec![u32::MAX; baked.positions.len()];
    for face in &baked.faces {
        if face.first().is_none_or(|&v| !keep(baked.surfaces[v as usize])) {
            continue;
        }
        let mut f = Vec::with_capacity(face.len());
        for &v in face {
            let slot = &mut new_index[v as usize];
            if *slot == u32::MAX {
                *slot = out.positions.len() as u32;
                out.positions.push(baked.positions[v as usize]);
                out.normals.push(baked.normals[v as usize]);
                out.radiosity.push(baked.radiosity[v as usize]);
                out.surfaces.push(baked.surfaces[v as usize]);
            }
            f.push(*slot);
        }
        out.faces.push(f);
    }
    out
}

/// Adds a flat baked mesh (as [`super::gltf`] writes it) as a new root node; returns the node.
fn push_flat_mesh(
    root: &mut json::Root,
    bin: &mut Vec<u8>,
    baked: &BakedMesh,
) -> Result<Index<json::Node>, ExportError> {
    let n = baked.positions.len();
    let colors: Vec<[f32; 3]> = (0..n).map(|v| baked.display_color(v).to_array()).collect();
    let radiosity: Vec<[f32; 3]> = baked.radiosity.iter().map(|b| b.to_array()).collect();
    let position = push_vec3(root, bin, &baked.positions, true)?;
    let normal = push_vec3(root, bin, &baked.normals, false)?;
    let color = push_vec3(root, bin, &colors, false)?;
    let hdr = push_vec3(root, bin, &radiosity, false)?;
    let indices = baked.triangles();
    let bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
    let view = push_view(root, bin, &bytes, Some(ELEMENT_ARRAY_BUFFER))?;
    let accessor: json::Accessor = from_value(json!({
        "bufferView": view, "componentType": UNSIGNED_INT, "count": indices.len(), "type": "SCALAR",
    }))?;
    let index_accessor = root.push(accessor);
    let material: json::Material = from_value(json!({
        "name": "baked radiosity",
        "pbrMetallicRoughness": { "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0 },
        "extensions": { "KHR_materials_unlit": {} },
    }))?;
    let material = root.push(material);
    let mesh: json::Mesh = from_value(json!({
        "name": SCENE_SURFACES_NODE,
        "primitives": [{
            "attributes": { "POSITION": position, "NORMAL": normal, "COLOR_0": color, "_RADIOSITY": hdr },
            "indices": index_accessor,
            "material": material,
            "mode": 4,
        }],
    }))?;
    let mesh = root.push(mesh);
    let node: json::Node = from_value(json!({ "name": SCENE_SURFACES_NODE, "mesh": mesh }))?;
    Ok(root.push(node))
}

/// Adds a float VEC3 accessor (with its view), with min and max if asked (positions need them).
fn push_vec3(
    root: &mut json::Root,
    bin: &mut Vec<u8>,
    values: &[[f32; 3]],
    bounds: bool,
) -> Result<Index<json::Accessor>, ExportError> {
    let bytes: Vec<u8> = values.iter().flatten().flat_map(|x| x.to_le_bytes()).collect();
    let view = push_view(root, bin, &bytes, Some(ARRAY_BUFFER))?;
    let mut accessor = json!({ "bufferView": view, "componentType": FLOAT, "count": values.len(), "type": "VEC3" });
    if bounds {
        let (mut lo, mut hi) = ([0.0f32; 3], [0.0f32; 3]);
        if let Some(first) = values.first() {
            (lo, hi) = (*first, *first);
        }
        for v in values {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        accessor["min"] = json!(lo);
        accessor["max"] = json!(hi);
    }
    let accessor: json::Accessor = from_value(accessor)?;
    Ok(root.push(accessor))
}

/// Appends bytes to the binary chunk (on a 4-byte boundary) as a new buffer view of buffer 0.
fn push_view(
    root: &mut json::Root,
    bin: &mut Vec<u8>,
    bytes: &[u8],
    target: Option<u32>,
) -> Result<Index<json::buffer::View>, ExportError> {
    pad4(bin);
    let mut view = json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len() });
    if let Some(target) = target {
        view["target"] = json!(target);
    }
    bin.extend_from_slice(bytes);
    let view: json::buffer::View = from_value(view)?;
    Ok(root.push(view))
}

fn pad4(bin: &mut Vec<u8>) {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
}

/// A typed glTF JSON object from a JSON value this module builds.
fn from_value<T: serde::de::DeserializeOwned>(value: serde_json::Value) -> Result<T, ExportError> {
    serde_json::from_value(value).map_err(|e| ExportError::Document(e.to_string()))
}
