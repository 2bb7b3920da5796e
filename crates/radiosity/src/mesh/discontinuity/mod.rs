//! Discontinuity meshing (Heckbert 1992, "Discontinuity meshing for radiosity"; Lischinski,
//! Tampieri & Greenberg 1992, "Discontinuity meshing for accurate radiosity"): before solving,
//! find on every surface the segments where radiosity will change abruptly and make them mesh
//! edges, so no element straddles a shadow boundary or a contact line.
//!
//! - **D0** (value discontinuities): where another surface touches or passes through this one
//!   (a box standing on the floor, a wall through the floor): the other polygon's section by
//!   this surface's plane. These stop light and shadow leaks.
//! - **D1/D2** (derivative discontinuities): shadow outlines. A point or spot light casts the
//!   central projection of each occluder's edges; an emitting polygon casts, from each of its
//!   vertices, the same projection (the EV events bounding umbra and penumbra). Only the part of
//!   an occluder between the source and the receiver is projected, and a candidate survives only
//!   where shadow rays on its two sides disagree about the source's visibility (so edges inside a
//!   shadow, or hidden by another occluder, are culled).
//!
//! Meshing starts from the uniform mesh. Patches that no segment comes near keep their uniform
//! elements; the others are triangulated together, in the surface's plane, by a constrained
//! Delaunay triangulation (the `spade` crate) whose constraints are those patches' outlines
//! (through the lattice vertices on them, so the uncut neighbours fit without T-vertices; every
//! triangle falls in one patch, and patches stay the convex shooters the solver expects) and the
//! discontinuity segments, with Steiner points for the element size. Vertices are shared within a
//! surface except along D0 lines, where each side has its own (value discontinuities: Gouraud
//! shading must not blend across them); D1/D2 lines keep shared vertices.
//!
//! The parts: `geometry2d` (the plane frame and the 2-D kit), `search` (the segments of one
//! surface), `triangulate` (the constrained triangulation of its cut patches), `repair` (edge
//! collapses, cap flips and seam splits of that triangulation); this module holds the settings
//! and the driver, [`mesh`].

mod geometry2d;
mod repair;
mod search;
mod triangulate;

use glam::Vec3;
use rayon::prelude::*;

#[cfg(test)]
use self::geometry2d::segment_distance;
use self::geometry2d::touches;
pub use self::geometry2d::{
    PlaneFrame, PlaneSection, clip_segment, inside_distance, on_boundary, plane_section, project_from_point,
};
pub use self::repair::{collapse_short_edges, remove_slivers, split_along_seams};
use self::search::{receiver, sources, surface_segments};
pub use self::triangulate::steiner_points;
use self::triangulate::{SurfaceTriangles, outlines, triangulate};
use super::uniform::{self, UniformSettings};
use super::{Element, Mesh, Patch, PatchId, VertexId};
pub use crate::error::DiscontinuityError;
use crate::geometry;
use crate::prepared::{PreparedScene, SurfaceId};

/// Settings of discontinuity meshing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscontinuitySettings {
    /// Element size, m: patches away from discontinuities get uniform elements of this size;
    /// in the others Steiner points are spaced for triangles of about `element_size²` (the area
    /// of a uniform element), so element counts compare with uniform meshing.
    pub element_size: f32,
    /// Largest patch edge, m: the patch lattice of uniform meshing (raised to `element_size`).
    pub patch_size: f32,
    /// Discontinuity segments shorter than this are dropped, m.
    pub min_element_size: f32,
    /// Distance below which points count as touching or coincident, as a fraction of the
    /// scene's bounding-box diagonal.
    pub contact_tolerance: f32,
    /// Most discontinuity segments per surface: contact lines first, then the longest shadow
    /// lines, so that big scenes do not explode.
    pub max_segments_per_surface: usize,
    /// Points along a shadow candidate at which visibility is tested on both sides.
    pub visibility_samples: usize,
}

impl DiscontinuitySettings {
    /// Defaults for the given element, patch and minimum element sizes (m).
    pub fn new(element_size: f32, patch_size: f32, min_element_size: f32) -> Self {
        DiscontinuitySettings {
            element_size,
            patch_size,
            min_element_size,
            // 1e-4 of the scene: above float noise (f32 coordinates carry ~1e-7 relative error,
            // a few operations ~1e-6) and well below any modelled gap.
            contact_tolerance: 1e-4,
            max_segments_per_surface: 256,
            visibility_samples: 8,
        }
    }
}

/// What kind of discontinuity a segment is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DiscontinuityKind {
    /// D0: another surface touches or crosses this one.
    Contact,
    /// D1/D2: a shadow boundary cast by a point light or an emitter vertex.
    Shadow,
}

/// A discontinuity segment on a surface, world space, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Discontinuity {
    pub a: Vec3,
    pub b: Vec3,
    pub kind: DiscontinuityKind,
}

/// What the discontinuity search found, summed over the scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DiscontinuityStats {
    /// Contact (D0) segments kept.
    pub contact: usize,
    /// Shadow (D1/D2) segments kept.
    pub shadow: usize,
    /// Shadow candidates dropped because visibility did not change across them.
    pub culled: usize,
    /// Surfaces that had more segments than the cap.
    pub capped_surfaces: usize,
}

/// The discontinuity segments the mesher would use on surface `surface`, in world space.
pub fn discontinuities(
    scene: &PreparedScene,
    surface: SurfaceId,
    settings: &DiscontinuitySettings,
) -> Vec<Discontinuity> {
    let receiver = receiver(scene, surface, settings);
    surface_segments(&receiver, &sources(scene))
        .segments
        .into_iter()
        .map(|(a, b, kind)| Discontinuity {
            a: receiver.frame.to_3d(a),
            b: receiver.frame.to_3d(b),
            kind,
        })
        .collect()
}

/// Meshes every surface with its discontinuities as element edges: patches that no
/// discontinuity comes near keep their uniform elements; the others are triangulated together.
pub fn mesh(
    scene: &PreparedScene,
    settings: &DiscontinuitySettings,
) -> Result<(Mesh, DiscontinuityStats), DiscontinuityError> {
    let patch_size = settings.patch_size.max(settings.element_size);
    let lattice = uniform::mesh(
        scene,
        UniformSettings {
            element_size: settings.element_size,
            patch_size,
        },
    );
    let mut by_surface: Vec<Vec<usize>> = vec![Vec::new(); scene.surfaces.len()];
    for (i, p) in lattice.patches.iter().enumerate() {
        by_surface[p.surface.0 as usize].push(i);
    }
    let sources = sources(scene);
    type SurfaceResult = Result<(Vec<bool>, Option<SurfaceTriangles>, DiscontinuityStats), DiscontinuityError>;
    let results: Vec<SurfaceResult> = (0..scene.surfaces.len())
        .into_par_iter()
        .map(|s| {
            let r = receiver(scene, SurfaceId(s as u32), settings);
            let found = surface_segments(&r, &sources);
            let mut outlines = outlines(&r, &lattice, &by_surface[s]);
            // Segment points (ends, crossings, Steiner points) lie on the segment: a patch it
            // does not come within a few snap distances of gets none on its outline.
            let margin = 4.0 * r.tolerance as f64;
            for o in &mut outlines {
                o.cut = found
                    .segments
                    .iter()
                    .any(|(a, b, _)| touches(*a, *b, &o.polygon, margin));
            }
            let contact = found
                .segments
                .iter()
                .filter(|x| x.2 == DiscontinuityKind::Contact)
                .count();
            let stats = DiscontinuityStats {
                contact,
                shadow: found.segments.len() - contact,
                culled: found.culled,
                capped_surfaces: found.capped as usize,
            };
            let cut: Vec<bool> = outlines.iter().map(|o| o.cut).collect();
            if !cut.iter().any(|c| *c) {
                return Ok((cut, None, stats));
            }
            let triangles =
                triangulate(&r, &outlines, &found.segments).map_err(|reason| DiscontinuityError::Triangulation {
                    surface: s as u32,
                    reason: reason.to_string(),
                })?;
            Ok((cut, Some(triangles), stats))
        })
        .collect();
    let mut mesh = Mesh::default();
    let mut stats = DiscontinuityStats::default();
    let mut from_lattice: Vec<Option<VertexId>> = vec![None; lattice.vertices.len()];
    for (s, result) in results.into_iter().enumerate() {
        let (cut, tris, found) = result?;
        stats.contact += found.contact;
        stats.shadow += found.shadow;
        stats.culled += found.culled;
        stats.capped_surfaces += found.capped_surfaces;
        let id = SurfaceId(s as u32);
        let surface = &scene.surfaces[s];
        let frame = PlaneFrame::of_polygon(&surface.vertices, surface.normal);
        let material = scene.material(id);
        let mut lattice_vertex = |v: VertexId, mesh: &mut Mesh| {
            *from_lattice[v.0 as usize].get_or_insert_with(|| {
                mesh.vertices.push(lattice.vertices[v.0 as usize]);
                VertexId(mesh.vertices.len() as u32 - 1)
            })
        };
        let mut vertex_of = vec![None::<VertexId>; tris.as_ref().map_or(0, |t| t.points.len())];
        for (local, &p) in by_surface[s].iter().enumerate() {
            let patch = &lattice.patches[p];
            let pid = PatchId(mesh.patches.len() as u32);
            let start = mesh.elements.len() as u32;
            match tris.as_ref().filter(|_| cut[local]) {
                None => {
                    for e in patch.elements.clone() {
                        let mut element = lattice.elements[e as usize].clone();
                        for k in 0..element.corner_count as usize {
                            element.corners[k] = lattice_vertex(element.corners[k], &mut mesh);
                        }
                        element.patch = pid;
                        mesh.elements.push(element);
                    }
                }
                Some(tris) => {
                    for (ids, _) in tris.triangles.iter().filter(|(_, p)| *p == local) {
                        let mut corners = [VertexId(0); 4];
                        for (k, i) in ids.iter().enumerate() {
                            corners[k] = match tris.lattice[*i] {
                                Some(v) => lattice_vertex(v, &mut mesh),
                                None => *vertex_of[*i].get_or_insert_with(|| {
                                    mesh.vertices.push(frame.to_3d(tris.points[*i]));
                                    VertexId(mesh.vertices.len() as u32 - 1)
                                }),
                            };
                        }
                        let pos = [corners[0], corners[1], corners[2]].map(|v| mesh.vertices[v.0 as usize]);
                        mesh.elements.push(Element {
                            corners,
                            corner_count: 3,
                            center: geometry::centroid(&pos),
                            normal: surface.normal,
                            area: geometry::area(&pos),
                            patch: pid,
                            surface: id,
                            reflectance: material.reflectance,
                            emission: material.emission,
                            level: 0,
                        });
                    }
                }
            }
            mesh.patches.push(Patch {
                elements: start..mesh.elements.len() as u32,
                ..patch.clone()
            });
        }
    }
    mesh.build_adjacency();
    Ok((mesh, stats))
}

#[cfg(test)]
mod tests;
