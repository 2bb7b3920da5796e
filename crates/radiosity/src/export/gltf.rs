//! Binary glTF 2.0 (`.glb`) of a [`BakedMesh`], written by hand.
//!
//! Layout (GLB 2.0): a 12-byte header (`glTF`, version 2, total length), a JSON chunk (padded with
//! spaces to 4 bytes) and a BIN chunk (padded with zeros) holding, one buffer view each, in order:
//!
//! | attribute | type | content |
//! | --- | --- | --- |
//! | `POSITION` | VEC3 float | vertex positions, metres (the scene's axes; glTF is +y up) |
//! | `NORMAL` | VEC3 float | unit normal of the vertex's surface |
//! | `COLOR_0` | VEC3 float | linear displayed colour: radiance B/π, W/(m²·sr), × `exposure_scale` |
//! | `_RADIOSITY` | VEC3 float | the baked radiosity B itself, W/m² (application-specific attribute) |
//! | indices | SCALAR u32 | triangles: each element fanned (0,1,2), (0,2,3) |
//!
//! One mesh with one triangle primitive and one `KHR_materials_unlit` material (white base colour,
//! so viewers show `COLOR_0` as it is); the node and scene hold just that mesh. `asset.extras`
//! states the mapping: `color_0` (the sentence of [`BakedMesh::description`]), `exposure_scale`,
//! `shading`, `ambient`.
//!
//! A GPU interpolates colours linearly over the two triangles of a quad element, where the
//! renderer interpolates bilinearly over the quad; both agree at the vertices.

use serde_json::json;

use super::{BakedMesh, ExportError};

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;

/// The bytes of a `.glb` file.
pub fn to_glb(baked: &BakedMesh) -> Result<Vec<u8>, ExportError> {
    let n = baked.positions.len();
    let indices = baked.triangles();
    let colors: Vec<[f32; 3]> = (0..n).map(|v| baked.color(v).to_array()).collect();
    let radiosity: Vec<[f32; 3]> = baked.radiosity.iter().map(|b| b.to_array()).collect();

    let mut bin: Vec<u8> = Vec::with_capacity(n * 48 + indices.len() * 4);
    let mut views = Vec::new();
    let mut push_view = |bin: &mut Vec<u8>, bytes: Vec<u8>, target: u32| {
        views.push(json!({
            "buffer": 0,
            "byteOffset": bin.len(),
            "byteLength": bytes.len(),
            "target": target,
        }));
        bin.extend_from_slice(&bytes);
    };
    let vec3_bytes = |v: &[[f32; 3]]| v.iter().flatten().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    push_view(&mut bin, vec3_bytes(&baked.positions), ARRAY_BUFFER);
    push_view(&mut bin, vec3_bytes(&baked.normals), ARRAY_BUFFER);
    push_view(&mut bin, vec3_bytes(&colors), ARRAY_BUFFER);
    push_view(&mut bin, vec3_bytes(&radiosity), ARRAY_BUFFER);
    push_view(
        &mut bin,
        indices.iter().flat_map(|i| i.to_le_bytes()).collect(),
        ELEMENT_ARRAY_BUFFER,
    );
    if let Some(uv) = &baked.texcoords {
        push_view(
            &mut bin,
            uv.iter().flatten().flat_map(|x| x.to_le_bytes()).collect(),
            ARRAY_BUFFER,
        );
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
    if baked.texcoords.is_some() {
        accessors.push(json!({ "bufferView": 5, "componentType": FLOAT, "count": n, "type": "VEC2" }));
    }
    let mut doc = json!({
        "asset": {
            "version": "2.0",
            "generator": concat!("radiosity ", env!("CARGO_PKG_VERSION")),
            "extras": {
                "color_0": baked.description(),
                "exposure_scale": baked.exposure_scale,
                "shading": baked.shading.name(),
                "ambient": baked.ambient,
                "radiosity_attribute": "_RADIOSITY: displayed radiosity B, W/m^2",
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
        }],
        "materials": [{
            "name": "baked radiosity",
            "pbrMetallicRoughness": { "baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0 },
            "extensions": { "KHR_materials_unlit": {} },
        }],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{ "byteLength": bin.len() }],
    });
    if baked.texcoords.is_some() {
        doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = json!(5);
        doc["asset"]["extras"]["texcoord_0"] =
            json!("lightmap atlas coordinates (the .lightmap.exr beside this file: linear radiance B/pi, W/(m^2 sr))");
    }
    let mut json_bytes = serde_json::to_vec(&doc).expect("a JSON value serialises");
    while !json_bytes.len().is_multiple_of(4) {
        json_bytes.push(b' ');
    }
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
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
