//! Binary little-endian PLY of a [`BakedMesh`].
//!
//! ```text
//! ply
//! format binary_little_endian 1.0
//! comment radiosity <version>
//! comment <what the colours are: BakedMesh::description>
//! comment red green blue: 8-bit sRGB of that colour; radiosity_r/g/b: B in W/m^2, linear, unclamped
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
//! property list uchar uint vertex_indices   triangles, anticlockwise: each element fanned (0,1,2), (0,2,3)
//! end_header
//! ```
//!
//! Faces are triangles, every element fanned from its first corner as in the `.glb` and the
//! display: a binary PLY whose face lists vary in length (triangles beside quads) is valid, but
//! `trimesh` reads binary lists of one length only. Vertices are those of the [`BakedMesh`],
//! split per surface (Gouraud) or per element (flat).
//!
//! The header is plain printable ASCII, one `comment` per line (what standard readers —
//! `plyfile`, `trimesh`, MeshLab — accept): [`comment`] replaces anything else.

use super::BakedMesh;
use crate::render::image::encode_srgb;

/// A header comment's text as one line of printable ASCII: other characters become `?`.
pub fn comment(text: &str) -> String {
    text.chars()
        .map(|c| if c == ' ' || c.is_ascii_graphic() { c } else { '?' })
        .collect()
}

/// The bytes of a `.ply` file.
pub fn to_ply(baked: &BakedMesh) -> Vec<u8> {
    let n = baked.positions.len();
    let triangles = baked.triangles();
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment radiosity {}\ncomment {}\n\
         comment red green blue: 8-bit sRGB of that colour; radiosity_r/g/b: B in W/m^2, linear, unclamped\n\
         comment exposure_scale {}\n\
         element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         property float radiosity_r\nproperty float radiosity_g\nproperty float radiosity_b\n\
         element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        env!("CARGO_PKG_VERSION"),
        comment(&baked.description()),
        baked.exposure_scale,
        triangles.len() / 3
    );
    let mut out = Vec::with_capacity(header.len() + n * 39 + triangles.len() / 3 * 13);
    out.extend_from_slice(header.as_bytes());
    for v in 0..n {
        for x in baked.positions[v].iter().chain(&baked.normals[v]) {
            out.extend_from_slice(&x.to_le_bytes());
        }
        let c = baked.display_color(v);
        out.extend_from_slice(&[encode_srgb(c.x), encode_srgb(c.y), encode_srgb(c.z)]);
        for x in baked.radiosity[v].to_array() {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    for t in triangles.chunks_exact(3) {
        out.push(3);
        for i in t {
            out.extend_from_slice(&i.to_le_bytes());
        }
    }
    out
}
