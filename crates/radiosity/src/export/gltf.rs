//! Binary glTF 2.0 (`.glb`) of a [`BakedMesh`], written by hand; it passes the Khronos glTF
//! Validator with no errors (`scripts/check-exports.sh` runs it on the built-in scenes).
//!
//! Layout (GLB 2.0): a 12-byte header (`glTF`, version 2, total length), a JSON chunk (padded with
//! spaces to 4 bytes) and a BIN chunk (padded with zeros) holding, one buffer view each, in order
//! (each view starts on a 4-byte boundary):
//!
//! | attribute | type | content |
//! | --- | --- | --- |
//! | `POSITION` | VEC3 float | vertex positions, metres (the scene's axes; glTF is +y up) |
//! | `NORMAL` | VEC3 float | unit normal of the vertex's surface |
//! | `COLOR_0` | VEC3 float | linear displayed colour: radiance B/π, W/(m²·sr), × `exposure_scale`, clamped to [0, 1] |
//! | `_RADIOSITY` | VEC3 float | the baked radiosity B itself, W/m², linear and unclamped (application-specific attribute) |
//! | indices | SCALAR u32 | triangles: each element fanned (0,1,2), (0,2,3) |
//!
//! With a lightmap ([`BakedMesh::with_lightmap`]), three more views follow:
//!
//! | attribute | type | content |
//! | --- | --- | --- |
//! | `TEXCOORD_0` | VEC2 float | the vertex's coordinates on its own surface, metres (a material UV; glTF wants `TEXCOORD_0` before `TEXCOORD_1`) |
//! | `TEXCOORD_1` | VEC2 float | the vertex's lightmap atlas coordinates, origin top-left |
//! | image | PNG | the atlas as 8-bit sRGB of radiance × `exposure_scale`, clamped (the mapping of `COLOR_0`) |
//!
//! One mesh with one triangle primitive and one `KHR_materials_unlit` material (white base colour,
//! so viewers show `COLOR_0` as it is); the node and scene hold just that mesh. `asset.extras`
//! states the mapping: `color_0` (the sentence of [`BakedMesh::description`]), `exposure_scale`,
//! `shading`, `ambient`, `radiosity_attribute`; the mesh's `extras` say the same per attribute.
//!
//! The lightmap is texture 0 (image 0, embedded in the BIN chunk, linear filtering, clamped to
//! edge), bound as the material's `emissiveTexture` with `texCoord` 1 and `emissiveFactor` 1: in
//! core glTF terms it *is* the light leaving the surface. An unlit material shows only its base
//! colour, so glTF viewers still show `COLOR_0`; engines take the texture as a light map on the
//! second UV set (three.js: `material.lightMap` with `channel = 1`; Godot: the emission texture on
//! UV2), as `docs/cli.md` describes. The material's and the asset's `extras.lightmap` say so, and
//! name the HDR atlas beside the file (`<name>.lightmap.exr`, linear radiance, no exposure).
//!
//! A GPU interpolates colours linearly over the two triangles of a quad element, where the
//! renderer interpolates bilinearly over the quad; both agree at the vertices.

use serde_json::json;

use super::{BakedMesh, ExportError};
use crate::render::LinearImage;
use crate::render::image::encode_srgb;

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const LINEAR: u32 = 9729;
const CLAMP_TO_EDGE: u32 = 33071;

/// How the embedded lightmap is encoded, for the files' `extras`.
const LIGHTMAP_ENCODING: &str = "8-bit sRGB PNG of linear radiance B/pi in W/(m^2 sr) x exposure_scale, clamped to \
     [0, 1] (the mapping of COLOR_0); texture 0, on TEXCOORD_1, bound as the unlit material's emissiveTexture \
     (texCoord 1): use it as a light map on the second UV set (three.js: material.lightMap with texture.channel = 1 \
     and lightMapIntensity = pi on the unlit material, vertexColors off)";

/// The bytes of a `.glb` file.
pub fn to_glb(baked: &BakedMesh) -> Result<Vec<u8>, ExportError> {
    let n = baked.positions.len();
    let indices = baked.triangles();
    let colors: Vec<[f32; 3]> = (0..n).map(|v| baked.display_color(v).to_array()).collect();
    let radiosity: Vec<[f32; 3]> = baked.radiosity.iter().map(|b| b.to_array()).collect();

    let mut bin: Vec<u8> = Vec::with_capacity(n * 48 + indices.len() * 4);
    let mut views = Vec::new();
    let mut push_view = |bin: &mut Vec<u8>, bytes: Vec<u8>, target: Option<u32>| {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let mut view = json!({ "buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len() });
        if let Some(target) = target {
            view["target"] = json!(target);
        }
        views.push(view);
        bin.extend_from_slice(&bytes);
    };
    let vec3_bytes = |v: &[[f32; 3]]| v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    let vec2_bytes = |v: &[[f32; 2]]| v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    push_view(&mut bin, vec3_bytes(&baked.positions), Some(ARRAY_BUFFER));
    push_view(&mut bin, vec3_bytes(&baked.normals), Some(ARRAY_BUFFER));
    push_view(&mut bin, vec3_bytes(&colors), Some(ARRAY_BUFFER));
    push_view(&mut bin, vec3_bytes(&radiosity), Some(ARRAY_BUFFER));
    push_view(
        &mut bin,
        indices.iter().flat_map(|i| i.to_le_bytes()).collect(),
        Some(ELEMENT_ARRAY_BUFFER),
    );
    if let Some(map) = &baked.lightmap {
        push_view(&mut bin, vec2_bytes(&map.surface_uv), Some(ARRAY_BUFFER));
        push_view(&mut bin, vec2_bytes(&map.atlas_uv), Some(ARRAY_BUFFER));
        push_view(&mut bin, lightmap_png(&map.image, baked.exposure_scale)?, None);
    }

    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for p in &baked.positions {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if n == 0 {
        (lo, hi) = ([0.0; 3], [0.0; 3]);
    }
    let vec3 = |view: usize| json!({ "bufferView": view, "componentType": FLOAT, "count": n, "type": "VEC3" });
    let vec2 = |view: usize| json!({ "bufferView": view, "componentType": FLOAT, "count": n, "type": "VEC2" });
    let mut position = vec3(0);
    position["min"] = json!(lo);
    position["max"] = json!(hi);
    let mut accessors = vec![
        position,
        vec3(1),
        vec3(2),
        vec3(3),
        json!({ "bufferView": 4, "componentType": UNSIGNED_INT, "count": indices.len(), "type": "SCALAR" }),
    ];
    let mut doc = json!({
        "asset": {
            "version": "2.0",
            "generator": concat!("radiosity ", env!("CARGO_PKG_VERSION")),
            "extras": {
                "color_0": baked.description(),
                "exposure_scale": baked.exposure_scale,
                "shading": baked.shading.name(),
                "ambient": baked.ambient,
                "radiosity_attribute": "_RADIOSITY: displayed radiosity B, W/m^2, linear, unclamped",
            },
        },
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{ "nodes": [0] }],
        "nodes": [{ "mesh": 0, "name": "radiosity" }],
        "meshes": [{
            "name": "radiosity",
            "primitives": [{
                "attributes": { "POSITION": 0, "NORMAL": 1, "COLOR_0": 2, "_RADIOSITY": 3 },
                "indices": 4,
                "material": 0,
                "mode": 4,
            }],
            "extras": {
                "COLOR_0": "display colour: linear radiance B/pi x exposure_scale (asset.extras), clamped to [0, 1]",
                "_RADIOSITY": "HDR radiosity B, W/m^2, linear, float VEC3",
            },
        }],
        "materials": [{
            "name": "baked radiosity",
            "pbrMetallicRoughness": { "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0 },
            "extensions": { "KHR_materials_unlit": {} },
        }],
        "accessors": [],
        "bufferViews": [],
        "buffers": [],
    });
    if baked.lightmap.is_some() {
        accessors.push(vec2(5));
        accessors.push(vec2(6));
        let attributes = &mut doc["meshes"][0]["primitives"][0]["attributes"];
        attributes["TEXCOORD_0"] = json!(5);
        attributes["TEXCOORD_1"] = json!(6);
        let mesh_extras = &mut doc["meshes"][0]["extras"];
        mesh_extras["TEXCOORD_0"] = json!("coordinates on the vertex's own surface, metres");
        mesh_extras["TEXCOORD_1"] = json!("lightmap atlas coordinates (texture 0), origin top-left");
        doc["images"] = json!([{ "bufferView": 7, "mimeType": "image/png", "name": "lightmap" }]);
        doc["samplers"] =
            json!([{ "magFilter": LINEAR, "minFilter": LINEAR, "wrapS": CLAMP_TO_EDGE, "wrapT": CLAMP_TO_EDGE }]);
        doc["textures"] = json!([{ "source": 0, "sampler": 0, "name": "lightmap" }]);
        let material = &mut doc["materials"][0];
        material["emissiveTexture"] = json!({ "index": 0, "texCoord": 1 });
        material["emissiveFactor"] = json!([1.0, 1.0, 1.0]);
        let lightmap = json!({
            "texture": 0,
            "texcoord": 1,
            "encoding": LIGHTMAP_ENCODING,
            "hdr": "<this file's name>.lightmap.exr beside it: linear radiance B/pi, W/(m^2 sr), no exposure, same atlas",
        });
        material["extras"] = json!({ "lightmap": lightmap.clone() });
        doc["asset"]["extras"]["lightmap"] = lightmap;
    }
    doc["accessors"] = json!(accessors);
    doc["bufferViews"] = json!(views);
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    doc["buffers"] = json!([{ "byteLength": bin.len() }]);
    glb(serde_json::to_vec(&doc).expect("a JSON value serialises"), bin)
}

/// A GLB file of a JSON document and its binary chunk (padded here).
pub(crate) fn glb(mut json_bytes: Vec<u8>, mut bin: Vec<u8>) -> Result<Vec<u8>, ExportError> {
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.len();
    let total32 = u32::try_from(total)
        .map_err(|_| ExportError::TooLarge(format!("a .glb holds at most 4 GiB, this needs {total} bytes")))?;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total32.to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok(out)
}

/// The lightmap as an 8-bit sRGB PNG: radiance × `scale`, clamped, through the sRGB curve.
fn lightmap_png(image: &LinearImage, scale: f32) -> Result<Vec<u8>, ExportError> {
    let mut rgb = image::RgbImage::new(image.width, image.height);
    for (p, q) in image.pixels.iter().zip(rgb.pixels_mut()) {
        let c = *p * scale;
        *q = image::Rgb([encode_srgb(c.x), encode_srgb(c.y), encode_srgb(c.z)]);
    }
    let mut bytes = Vec::new();
    rgb.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)?;
    Ok(bytes)
}
