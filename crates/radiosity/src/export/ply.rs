//! Binary little-endian PLY of a [`BakedMesh`].
//!
//! ```text
//! ply
//! format binary_little_endian 1.0
//! comment radiosity <version>
//! comment <what the colours are: BakedMesh::description>
//! comment exposure_scale <k>
//! element vertex N
//! property float x            position, metres
//! property float y
//! property float z
//! property float nx           unit normal
//! property float ny
//! property float nz
//! property uchar red          displayed colour, 8-bit sRGB of k·B/π (clamped), as a PNG's pixels
//! property uchar green
//! property uchar blue
//! property float radiosity_r  the baked radiosity B, W/m²
//! property float radiosity_g
//! property float radiosity_b
//! element face M
//! property list uchar uint vertex_indices   one polygon (3 or 4 corners) per element, anticlockwise
//! end_header
//! ```
//!
//! Faces are the elements themselves (quads stay quads); vertices are those of the
//! [`BakedMesh`], split per surface (Gouraud) or per element (flat).

use super::BakedMesh;
use crate::render::image::encode_srgb;

/// The bytes of a `.ply` file.
pub fn to_ply(baked: &BakedMesh) -> Vec<u8> {
    let n = baked.positions.len();
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment radiosity {}\ncomment {}\ncomment exposure_scale {}\n\
         element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         property float radiosity_r\nproperty float radiosity_g\nproperty float radiosity_b\n\
         element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        env!("CARGO_PKG_VERSION"),
        baked.description(),
        baked.exposure_scale,
        baked.faces.len()
    );
    let mut out = Vec::with_capacity(header.len() + n * 39 + baked.faces.len() * 17);
    out.extend_from_slice(header.as_bytes());
    for v in 0..n {
        for x in baked.positions[v].iter().chain(&baked.normals[v]) {
            out.extend_from_slice(&x.to_le_bytes());
        }
        let c = baked.color(v);
        out.extend_from_slice(&[encode_srgb(c.x), encode_srgb(c.y), encode_srgb(c.z)]);
        for x in baked.radiosity[v].to_array() {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    for f in &baked.faces {
        out.push(f.len() as u8);
        for i in f {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    out
}
