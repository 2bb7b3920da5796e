//! Saving a solve and baking it for other programs.
//!
//! - [`solution`]: the `.radsol` saved solution (mesh, per-element fields, stats and the scene),
//!   which `radiosity render --solution` shows again without solving;
//! - [`gltf`]: a binary glTF 2.0 (`.glb`) of the mesh with the solution baked into vertex colours
//!   (`COLOR_0`, clamped to [0, 1]) and the HDR radiosity (`_RADIOSITY`), optionally with a
//!   lightmap atlas embedded as an 8-bit sRGB PNG on `TEXCOORD_1`;
//! - [`gltf_keep`]: the glTF document a scene was imported from, written again with `COLOR_0` and
//!   `_RADIOSITY` added to its primitives;
//! - [`ply`]: a binary little-endian PLY with the same vertices, float radiosity and 8-bit sRGB;
//! - [`mitsuba`]: the prepared scene (not a solution) as a Mitsuba 3 scene, XML with PLY meshes,
//!   to render the same scene with another renderer.
//!
//! Both baked formats come from one [`BakedMesh`]: what is baked is the *displayed* radiosity
//! B (W/m², with the ambient term if asked) of each vertex, as the Gouraud display computes it
//! ([`vertex_average`]: the inverse-square-distance weighted average of the elements around the vertex), and the
//! displayed colour is the radiance B/π (W/(m²·sr)) times an exposure scale, clamped to [0, 1] —
//! the same mapping as a PNG image's (`--tonemap clamp`) before its sRGB curve. Clamping, not a
//! tone curve, so that the 8-bit colours of the PLY, the `COLOR_0` of the glTF and the lightmap
//! PNG are one mapping, exact below white; the unclamped values stay in the HDR radiosity.

pub mod gltf;
pub mod gltf_keep;
pub mod lightmap;
pub mod mitsuba;
pub mod obj;
pub mod ply;
pub mod solution;

use std::path::{Path, PathBuf};

use crate::color::Rgb;
use crate::enums::Shading;
use crate::mesh::Mesh;
use crate::render::display::vertex_average;
use crate::render::{Exposure, LinearImage};
use crate::solve::Solution;

pub use solution::{SavedSolution, SolutionFileError};

crate::enums::named_enum! {
    /// What `export` writes.
    pub enum ExportFormat {
        /// Binary glTF 2.0 with the baked solution.
        Glb => ("glb", "binary glTF 2.0 with the solution in vertex colours"),
        /// Binary PLY with the baked solution.
        Ply => ("ply", "binary PLY with the solution in vertex colours and float radiosity"),
        /// The scene as OBJ and MTL.
        Obj => ("obj", "the scene's surfaces and materials as OBJ + MTL (no solve)"),
        /// The scene as a Mitsuba 3 XML scene with PLY meshes.
        Mitsuba => ("mitsuba", "the scene as a Mitsuba 3 scene: .xml with one .ply per material (no solve)"),
    }
}

impl ExportFormat {
    /// The format an output extension names (any case), if any.
    pub fn from_extension(path: &Path) -> Option<Self> {
        match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
            "glb" => Some(ExportFormat::Glb),
            "ply" => Some(ExportFormat::Ply),
            "obj" => Some(ExportFormat::Obj),
            "xml" => Some(ExportFormat::Mitsuba),
            _ => None,
        }
    }

    /// The output extension the format writes.
    pub fn extension(self) -> &'static str {
        match self {
            ExportFormat::Glb => "glb",
            ExportFormat::Ply => "ply",
            ExportFormat::Obj => "obj",
            ExportFormat::Mitsuba => "xml",
        }
    }
}

/// How a solution is baked into vertices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BakeSettings {
    /// Gouraud: one vertex per mesh vertex (mesh vertices are per surface already, so colour is
    /// continuous within a surface and splits at surface boundaries), carrying the vertex's
    /// inverse-square-distance weighted average radiosity. Flat: every element gets its own corner vertices carrying
    /// the element's radiosity.
    pub shading: Shading,
    /// Add the ambient term ρ·ambient of an unconverged progressive solution (as the display does).
    pub ambient: bool,
    /// Exposure of the displayed colour; `Auto` maps the 97th percentile of the vertices'
    /// radiance luminance to 0.9, as [`LinearImage::exposure_scale`] does for images.
    pub exposure: Exposure,
}

impl Default for BakeSettings {
    fn default() -> Self {
        BakeSettings {
            shading: Shading::Gouraud,
            ambient: true,
            exposure: Exposure::Auto,
        }
    }
}

/// A solution baked onto triangles, ready to write.
#[derive(Clone, Debug, PartialEq)]
pub struct BakedMesh {
    pub positions: Vec<[f32; 3]>,
    /// Unit normals (each vertex lies on one planar surface).
    pub normals: Vec<[f32; 3]>,
    /// Displayed radiosity B at each vertex, W/m².
    pub radiosity: Vec<Rgb>,
    /// Polygons: the corners of each element, anticlockwise about its normal (3 or 4).
    pub faces: Vec<Vec<u32>>,
    /// The surface each vertex lies on.
    pub surfaces: Vec<u32>,
    /// The lightmap baked from the same solution, with each vertex's coordinates
    /// ([`BakedMesh::with_lightmap`]).
    pub lightmap: Option<BakedLightmap>,
    /// Multiplies radiance B/π into the displayed linear colour.
    pub exposure_scale: f32,
    pub shading: Shading,
    pub ambient: bool,
}

impl BakedMesh {
    /// Bakes a solution on its mesh.
    pub fn new(mesh: &Mesh, solution: &Solution, settings: &BakeSettings) -> Self {
        Self::with_vertex_values(mesh, solution, settings, None)
    }

    /// Bakes a solution with given Gouraud vertex values (one per mesh vertex, e.g. gathered
    /// ones from [`crate::solve::vertex_gather::display_values`]) instead of the elements' average.
    pub fn with_vertex_values(
        mesh: &Mesh,
        solution: &Solution,
        settings: &BakeSettings,
        vertex_values: Option<&[Rgb]>,
    ) -> Self {
        let element_values: Vec<Rgb> = (0..mesh.elements.len())
            .map(|e| solution.display_radiosity(mesh, e, settings.ambient))
            .collect();
        let (mut positions, mut normals, mut radiosity, mut faces) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut surfaces = Vec::new();
        match settings.shading {
            // Vertex colours are linear over triangles: quadratic shading exports its vertex nodes.
            Shading::Gouraud | Shading::Quadratic => {
                let vertex_values = match vertex_values {
                    Some(v) if v.len() == mesh.vertices.len() => v.to_vec(),
                    _ => vertex_average(mesh, &element_values),
                };
                // Keep the vertices some element uses, in mesh order.
                let mut new_index = vec![u32::MAX; mesh.vertices.len()];
                for e in &mesh.elements {
                    for v in e.corner_ids() {
                        let slot = &mut new_index[v.0 as usize];
                        if *slot == u32::MAX {
                            *slot = 0;
                        }
                    }
                }
                for (v, slot) in new_index.iter_mut().enumerate() {
                    if *slot == 0 {
                        *slot = positions.len() as u32;
                        positions.push(mesh.vertices[v].to_array());
                        let around = mesh.elements_around(crate::mesh::VertexId(v as u32));
                        let first = around.first().map(|e| &mesh.elements[e.0 as usize]);
                        let n = first.map(|e| e.normal).unwrap_or(glam::Vec3::Y);
                        surfaces.push(first.map_or(0, |e| e.surface.0));
                        normals.push(n.normalize_or_zero().to_array());
                        radiosity.push(vertex_values[v]);
                    }
                }
                for (i, e) in mesh.elements.iter().enumerate() {
                    if !mesh.has_hanging(i) {
                        faces.push(e.corner_ids().iter().map(|v| new_index[v.0 as usize]).collect());
                        continue;
                    }
                    // An element with hanging edge midpoints (adaptive meshes): a fan from a
                    // centre vertex valued at its corners' mean, as the display interpolates, so
                    // the baked mesh has no T-vertices either.
                    let corners = e.corner_ids();
                    let centre = positions.len() as u32;
                    positions.push(e.center.to_array());
                    normals.push(e.normal.normalize_or_zero().to_array());
                    surfaces.push(e.surface.0);
                    radiosity
                        .push(corners.iter().map(|v| vertex_values[v.0 as usize]).sum::<Rgb>() / corners.len() as f32);
                    let outline = mesh.outline(i);
                    for k in 0..outline.len() {
                        let (a, b) = (outline[k], outline[(k + 1) % outline.len()]);
                        faces.push(vec![centre, new_index[a.0 as usize], new_index[b.0 as usize]]);
                    }
                }
            }
            Shading::Flat => {
                for (i, e) in mesh.elements.iter().enumerate() {
                    let mut face = Vec::with_capacity(4);
                    for v in e.corner_ids() {
                        face.push(positions.len() as u32);
                        positions.push(mesh.vertices[v.0 as usize].to_array());
                        normals.push(e.normal.normalize_or_zero().to_array());
                        surfaces.push(e.surface.0);
                        radiosity.push(element_values[i]);
                    }
                    faces.push(face);
                }
            }
        }
        let radiance = LinearImage {
            width: radiosity.len() as u32,
            height: 1,
            pixels: radiosity.iter().map(|b| *b / std::f32::consts::PI).collect(),
        };
        let exposure_scale = radiance.exposure_scale(settings.exposure);
        BakedMesh {
            positions,
            normals,
            radiosity,
            faces,
            surfaces,
            lightmap: None,
            exposure_scale,
            shading: settings.shading,
            ambient: settings.ambient,
        }
    }

    /// Adds a lightmap atlas baked from the same solution: its texels and each vertex's
    /// coordinates in it (and on its surface).
    pub fn with_lightmap(mut self, map: &lightmap::Lightmap) -> Self {
        let at = |f: &dyn Fn(crate::prepared::SurfaceId, glam::Vec3) -> [f32; 2]| -> Vec<[f32; 2]> {
            self.positions
                .iter()
                .zip(&self.surfaces)
                .map(|(p, s)| f(crate::prepared::SurfaceId(*s), glam::Vec3::from(*p)))
                .collect()
        };
        let atlas_uv = at(&|s, p| map.uv(s, p));
        let surface_uv = at(&|s, p| map.surface_coords(s, p));
        self.lightmap = Some(BakedLightmap {
            image: map.image.clone(),
            atlas_uv,
            surface_uv,
        });
        self
    }

    /// The exposed linear colour of vertex `v`, unclamped: radiance B/π times the exposure scale.
    pub fn color(&self, v: usize) -> Rgb {
        self.radiosity[v] / std::f32::consts::PI * self.exposure_scale
    }

    /// The displayed linear colour of vertex `v`: [`BakedMesh::color`] clamped to [0, 1] (what
    /// `COLOR_0` holds, and what the PLY's 8-bit sRGB encodes).
    pub fn display_color(&self, v: usize) -> Rgb {
        self.color(v).clamp(Rgb::ZERO, Rgb::ONE)
    }

    /// Triangle corner indices: each polygon fanned from its first corner (0,1,2), (0,2,3) — the
    /// same split as the ray-traced display.
    pub fn triangles(&self) -> Vec<u32> {
        let mut out = Vec::with_capacity(self.faces.len() * 6);
        for f in &self.faces {
            for k in 1..f.len().saturating_sub(1) {
                out.extend_from_slice(&[f[0], f[k], f[k + 1]]);
            }
        }
        out
    }

    /// One line of plain ASCII stating what the colours are, for the files' metadata.
    pub fn description(&self) -> String {
        format!(
            "vertex colour = linear radiance B/pi in W/(m^2 sr) x exposure scale {}, clamped to [0, 1], where B is \
             the {} displayed radiosity in W/m^2{}",
            self.exposure_scale,
            match self.shading {
                Shading::Gouraud =>
                    "Gouraud vertex (average of the adjacent elements', weighted by 1/distance^2 to their centres)",
                Shading::Flat => "flat (per-element)",
                Shading::Quadratic =>
                    "gathered vertex (the corner nodes of quadratic elements, linear in between here)",
            },
            if self.ambient {
                " including the ambient term"
            } else {
                ""
            }
        )
    }
}

/// A lightmap atlas as baked into an export.
#[derive(Clone, Debug, PartialEq)]
pub struct BakedLightmap {
    /// Linear radiance B/π per texel, W/(m²·sr) (the `.lightmap.exr`; the `.glb` embeds it as
    /// 8-bit sRGB after the mesh's exposure scale).
    pub image: LinearImage,
    /// Atlas coordinates in [0, 1]² of each vertex, origin at the image's top-left (glTF's
    /// convention): `TEXCOORD_1`.
    pub atlas_uv: Vec<[f32; 2]>,
    /// Coordinates of each vertex on its own surface, metres along the surface's lightmap axes
    /// (from the corner of its bounding rectangle): `TEXCOORD_0`, for tiling material textures.
    pub surface_uv: Vec<[f32; 2]>,
}

/// Errors writing an export.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{file}", file = .file.display())]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: unsupported export extension (use .glb or .ply)", file = .file.display())]
    UnsupportedFormat { file: PathBuf },
    #[error("the export is too large for its format: {0}")]
    TooLarge(String),
    #[error("{file}: cannot write this glTF again with the baked light: {message}", file = .file.display())]
    Source { file: PathBuf, message: String },
    #[error("could not build the glTF document: {0}")]
    Document(String),
    #[error("could not encode the lightmap as PNG: {0}")]
    Image(#[from] image::ImageError),
}

/// Writes a `.glb` of the glTF document `source` with the light of `baked` added
/// ([`gltf_keep`]), atomically.
pub fn write_keeping(
    path: &Path,
    source: &crate::scene::GltfSource,
    scene: &crate::prepared::PreparedScene,
    baked: &BakedMesh,
) -> Result<(), ExportError> {
    let bytes = gltf_keep::to_glb(source, scene, baked)?;
    crate::output::write_bytes_atomically(path, &bytes).map_err(|source| ExportError::Io {
        file: path.to_path_buf(),
        source,
    })
}

/// Writes a baked mesh; the format follows the extension (`.glb` or `.ply`). The file is written
/// atomically.
pub fn write(path: &Path, baked: &BakedMesh) -> Result<(), ExportError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let bytes = match ext.as_deref() {
        Some("glb") => gltf::to_glb(baked)?,
        Some("ply") => ply::to_ply(baked),
        _ => {
            return Err(ExportError::UnsupportedFormat {
                file: path.to_path_buf(),
            });
        }
    };
    crate::output::write_bytes_atomically(path, &bytes).map_err(|source| ExportError::Io {
        file: path.to_path_buf(),
        source,
    })
}
