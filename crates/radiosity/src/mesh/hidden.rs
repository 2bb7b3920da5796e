//! Contact culling: the parts of surfaces pressed face to face against another surface (the
//! floor under a box standing on it, the box's own bottom, two boxes side by side) see nothing
//! but the back of the other surface, so they can neither receive nor send light. Left in the
//! mesh they leak: a patch half under a box shoots the average of a lit and a dark half, and a
//! box's bottom sends its emission through the floor as "escaped" power.
//!
//! After any mesher, [`cull`] finds, for each surface, the other surfaces coplanar with it and
//! facing the opposite way, clips every element by their polygons (both convex), and
//! - removes elements covered entirely (patches left empty go too, and unused vertices), so
//!   they neither shoot nor receive and are out of the energy report;
//! - moves the centre of a partly covered element (one straddling a contact line) to the
//!   centroid of its uncovered part, so it receives at a point that sees the room;
//! - splits a patch that lost some elements into one patch per kept element, so that no
//!   shooting polygon includes a covered part (its factors would be sampled through the
//!   occluder, and a hemicube's eye could sit under it).
//!
//! The same holds inside a solid whose bottom is left open (the Cornell box's blocks are five
//! polygons on the floor): a point of the floor there sees only back faces. Such points are
//! found by rays (a ray along the normal, then a few cosine-distributed ones, all hitting back
//! faces); an element is removed when its centre and its corners (pulled 1 % toward the centre)
//! are all enclosed, and a straddling one receives at the mean of its open sample points.
//!
//! Discontinuity meshing cuts elements along contact lines, so there the culled region is exact;
//! on a uniform lattice the straddling elements keep their covered part.

use std::collections::HashMap;

use glam::Vec3;
use rayon::prelude::*;

use super::{Mesh, PatchId, VertexId};
use crate::geometry;
use crate::prepared::PreparedScene;

/// Settings of contact culling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HiddenSettings {
    /// Plane distance below which two surfaces count as pressed together, as a fraction of the
    /// scene's bounding-box diagonal (as discontinuity meshing's contact tolerance).
    pub contact_tolerance: f32,
    /// Covered share of an element's area above which it is removed.
    pub cull_fraction: f32,
    /// Rays per sample point for the enclosed test (after the one along the normal).
    pub enclosure_rays: u32,
}

impl Default for HiddenSettings {
    fn default() -> Self {
        HiddenSettings {
            // Above f32 noise (~1e-6 of the scene after a few operations), well below a gap.
            contact_tolerance: 1e-4,
            // Sliver parts under 0.1 % of an element are clipping noise along the contact line.
            cull_fraction: 0.999,
            // One ray along the normal settles almost every open point; 16 more (4 × 4 strata)
            // make a point that sees any front face through a gap of a few degrees open.
            enclosure_rays: 16,
        }
    }
}

/// What culling did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HiddenStats {
    /// Elements removed (entirely covered).
    pub culled_elements: usize,
    /// Patches removed (all their elements covered).
    pub culled_patches: usize,
    /// Patches that lost some elements, split into one patch per kept element.
    pub split_patches: usize,
    /// Elements kept with a covered part (their centre moved).
    pub partly_covered: usize,
    /// Elements removed because they lie inside a solid (every ray meets a back face).
    pub enclosed_elements: usize,
    /// m² removed.
    pub culled_area: f64,
}

/// For each surface, the other surfaces pressed against it face to face: coplanar within
/// `tolerance` m, normals opposite, bounding boxes overlapping.
pub fn facing_pairs(scene: &PreparedScene, tolerance: f32) -> Vec<Vec<u32>> {
    // Planes keyed by quantised normal and offset; a pair has keys (n, d) and (−n, −d). Offsets
    // are looked up in the neighbouring bins too, so a pair straddling a bin edge is found.
    let bin = (tolerance * 4.0).max(f32::MIN_POSITIVE);
    let key = |n: Vec3, d: f32| {
        let q = |x: f32| (x * 1000.0).round() as i32;
        ([q(n.x), q(n.y), q(n.z)], (d / bin).round() as i64)
    };
    let mut planes: HashMap<([i32; 3], i64), Vec<u32>> = HashMap::new();
    let offsets: Vec<f32> = scene.surfaces.iter().map(|s| s.normal.dot(s.vertices[0])).collect();
    for (i, s) in scene.surfaces.iter().enumerate() {
        planes.entry(key(s.normal, offsets[i])).or_default().push(i as u32);
    }
    let bounds: Vec<(Vec3, Vec3)> = scene
        .surfaces
        .iter()
        .map(|s| {
            let lo = s.vertices.iter().copied().fold(Vec3::splat(f32::INFINITY), Vec3::min);
            let hi = s
                .vertices
                .iter()
                .copied()
                .fold(Vec3::splat(f32::NEG_INFINITY), Vec3::max);
            (lo - Vec3::splat(tolerance), hi + Vec3::splat(tolerance))
        })
        .collect();
    scene
        .surfaces
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let (n, k) = key(-s.normal, -offsets[i]);
            let mut out = Vec::new();
            for dk in -1..=1 {
                for &j in planes.get(&(n, k + dk)).map_or(&[][..], |v| v.as_slice()) {
                    let t = &scene.surfaces[j as usize];
                    let opposite = s.normal.dot(t.normal) < -0.9999;
                    let coplanar = (offsets[i] + offsets[j as usize]).abs() <= tolerance;
                    let (a, b) = (bounds[i], bounds[j as usize]);
                    let overlap = a.0.cmple(b.1).all() && b.0.cmple(a.1).all();
                    if j as usize != i && opposite && coplanar && overlap && !out.contains(&j) {
                        out.push(j);
                    }
                }
            }
            out
        })
        .collect()
}

/// The part of a convex `polygon` inside the convex `cover` (anticlockwise about `cover_normal`,
/// in the same plane within tolerance): its area (m²) and centroid, by clipping the polygon to
/// each of the cover's edges (Sutherland–Hodgman).
pub fn covered_part(polygon: &[Vec3], cover: &[Vec3], cover_normal: Vec3) -> (f32, Vec3) {
    let mut part = polygon.to_vec();
    let mut next = Vec::with_capacity(polygon.len() + cover.len());
    for k in 0..cover.len() {
        let (a, b) = (cover[k], cover[(k + 1) % cover.len()]);
        geometry::clip_to_half_space(&part, a, cover_normal.cross(b - a), &mut next);
        std::mem::swap(&mut part, &mut next);
        if part.len() < 3 {
            return (0.0, Vec3::ZERO);
        }
    }
    (geometry::area(&part), geometry::centroid(&part))
}

/// Whether a point (on a surface of normal `normal`) sees only back faces: a ray along the
/// normal, then `rays` cosine-distributed ones on a stratified grid, all hit a surface from
/// behind. A ray that escapes or meets a front face makes it open.
pub fn enclosed(scene: &PreparedScene, point: Vec3, normal: Vec3, rays: u32) -> bool {
    let origin = point + normal * scene.ray_offset();
    let reach = 2.0 * scene.scale();
    let behind = |d: Vec3| {
        scene.caster.closest_hit(origin, d, reach).is_some_and(|hit| {
            let s = scene.triangle_surface[hit.triangle as usize];
            scene.surfaces[s.0 as usize].normal.dot(d) > 0.0
        })
    };
    if !behind(normal) {
        return false;
    }
    let side = (rays as f32).sqrt().ceil().max(1.0) as u32;
    (0..side * side).all(|k| {
        let (a, b) = (k / side, k % side);
        let u1 = (a as f32 + 0.5) / side as f32;
        let u2 = (b as f32 + 0.5) / side as f32;
        behind(geometry::cosine_hemisphere(normal, u1, u2))
    })
}

/// Removes the elements pressed against another surface and moves the centres of those partly
/// covered (see the [module docs](self)). A mesh with no contacts comes back unchanged.
pub fn cull(scene: &PreparedScene, mut mesh: Mesh, settings: &HiddenSettings) -> (Mesh, HiddenStats) {
    let pairs = facing_pairs(scene, settings.contact_tolerance * scene.scale());
    let mut stats = HiddenStats::default();
    let mut keep = vec![true; mesh.elements.len()];
    // Enclosed points first (rays, in parallel): per element, its open sample points' mean, or
    // None when all are enclosed.
    let open_points: Vec<Option<Option<Vec3>>> = mesh
        .elements
        .par_iter()
        .map(|e| {
            let c = e.center;
            let mut points = vec![c];
            points.extend(
                e.corner_ids()
                    .iter()
                    .map(|v| c + (mesh.vertices[v.0 as usize] - c) * 0.99),
            );
            let open: Vec<Vec3> = points
                .iter()
                .copied()
                .filter(|&p| !enclosed(scene, p, e.normal, settings.enclosure_rays))
                .collect();
            if open.len() == points.len() {
                None
            } else if open.is_empty() {
                Some(None)
            } else {
                Some(Some(open.iter().copied().sum::<Vec3>() / open.len() as f32))
            }
        })
        .collect();
    for (i, e) in mesh.elements.iter_mut().enumerate() {
        match open_points[i] {
            None => {}
            Some(None) => {
                keep[i] = false;
                stats.enclosed_elements += 1;
                stats.culled_elements += 1;
                stats.culled_area += e.area as f64;
                continue;
            }
            Some(Some(p)) => {
                e.center = p;
                stats.partly_covered += 1;
            }
        }
        let covers = &pairs[e.surface.0 as usize];
        if covers.is_empty() {
            continue;
        }
        let polygon: Vec<Vec3> = e.corner_ids().iter().map(|v| mesh.vertices[v.0 as usize]).collect();
        let (mut covered, mut moment) = (0.0f32, Vec3::ZERO);
        for &c in covers {
            let t = &scene.surfaces[c as usize];
            let (a, centroid) = covered_part(&polygon, &t.vertices, t.normal);
            covered += a;
            moment += centroid * a;
        }
        if covered >= settings.cull_fraction * e.area {
            keep[i] = false;
            stats.culled_elements += 1;
            stats.culled_area += e.area as f64;
        } else if covered > (1.0 - settings.cull_fraction) * e.area {
            let full = geometry::centroid(&polygon);
            e.center = (full * e.area - moment) / (e.area - covered);
            stats.partly_covered += 1;
        }
    }
    if stats.culled_elements == 0 {
        return (mesh, stats);
    }
    // Rebuild: kept elements in their patches' order, patches renumbered, vertices compacted.
    let old = std::mem::take(&mut mesh.elements);
    let old_hanging = std::mem::take(&mut mesh.hanging);
    let old_patches = std::mem::take(&mut mesh.patches);
    let old_vertices = std::mem::take(&mut mesh.vertices);
    let mut vertex_map: Vec<Option<VertexId>> = vec![None; old_vertices.len()];
    let mut map_vertex = |v: VertexId, vertices: &mut Vec<Vec3>| {
        *vertex_map[v.0 as usize].get_or_insert_with(|| {
            vertices.push(old_vertices[v.0 as usize]);
            VertexId(vertices.len() as u32 - 1)
        })
    };
    for patch in old_patches {
        let kept: Vec<u32> = patch.elements.clone().filter(|&e| keep[e as usize]).collect();
        if kept.is_empty() {
            stats.culled_patches += 1;
            continue;
        }
        // A patch that lost elements would shoot through its whole polygon, covered part
        // included: its kept elements become patches of their own, so every shooting polygon
        // is open to the room.
        let groups: Vec<Vec<u32>> = if kept.len() < patch.elements.len() {
            stats.split_patches += 1;
            kept.iter().map(|&e| vec![e]).collect()
        } else {
            vec![kept]
        };
        for group in groups {
            let pid = PatchId(mesh.patches.len() as u32);
            let start = mesh.elements.len() as u32;
            let mut piece = patch.clone();
            if group.len() < patch.elements.len() {
                let e = &old[group[0] as usize];
                piece.polygon = e.corner_ids().iter().map(|v| old_vertices[v.0 as usize]).collect();
                piece.area = e.area;
                piece.center = e.center;
            }
            for &e in &group {
                let mut element = old[e as usize].clone();
                for k in 0..element.corner_count as usize {
                    element.corners[k] = map_vertex(element.corners[k], &mut mesh.vertices);
                }
                element.patch = pid;
                mesh.elements.push(element);
                if let Some(h) = old_hanging.get(e as usize) {
                    let mapped = (*h).map(|m| m.map(|v| map_vertex(v, &mut mesh.vertices)));
                    mesh.hanging.push(mapped);
                }
            }
            piece.elements = start..mesh.elements.len() as u32;
            mesh.patches.push(piece);
        }
    }
    mesh.build_adjacency();
    (mesh, stats)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::*;
    use crate::testing;

    /// A square floor of 2 m with a 0.4 m cube standing on it (bottom face included).
    fn box_on_floor() -> PreparedScene {
        let desc = testing::floor_scene(
            MaterialDesc::diffuse("floor", [0.5; 3], [1.0; 3]),
            1.0,
            vec![],
            vec![testing::object(
                "cube",
                "floor",
                Shape::Box {
                    min: [-0.2, 0.0, -0.2],
                    max: [0.2, 0.4, 0.2],
                    inside: false,
                    faces: BoxFaces::default(),
                },
            )],
            vec![],
        );
        testing::prepare(&desc)
    }

    #[test]
    fn the_floor_under_a_box_and_the_box_bottom_are_removed_and_nothing_else() {
        let scene = box_on_floor();
        // 0.1 m elements in 0.2 m patches: the 0.4 m footprint is exactly 16 floor elements.
        let mesh = testing::mesh(&scene, 0.1, 0.2);
        let before: f64 = mesh.elements.iter().map(|e| e.area as f64).sum();
        let (culled, stats) = cull(&scene, mesh, &HiddenSettings::default());
        culled.validate().unwrap();
        // The covered area is the footprint twice (floor under it and the bottom): 2 × 0.16 m².
        assert!((stats.culled_area - 0.32).abs() < 1e-5, "{stats:?}");
        let after: f64 = culled.elements.iter().map(|e| e.area as f64).sum();
        assert!((before - after - 0.32).abs() < 1e-4);
        assert_eq!(stats.partly_covered, 0);
        // No kept element has its centre strictly inside the footprint at floor level.
        for e in &culled.elements {
            let c = e.center;
            assert!(
                !(c.y.abs() < 1e-6 && c.x.abs() < 0.2 - 1e-4 && c.z.abs() < 0.2 - 1e-4),
                "{c}"
            );
        }
    }

    #[test]
    fn straddling_elements_receive_at_the_centroid_of_their_open_part() {
        let scene = box_on_floor();
        // 0.3 m elements on [-1, 1]: cells span [-0.4, -0.1], [-0.1, 0.2], …; the footprint
        // [-0.2, 0.2]² cuts cells, so some are partly covered.
        let mesh = testing::mesh(&scene, 2.0 / 7.0, 2.0 / 7.0);
        let (culled, stats) = cull(&scene, mesh, &HiddenSettings::default());
        culled.validate().unwrap();
        assert!(stats.partly_covered > 0);
        for e in culled.elements.iter().filter(|e| e.center.y.abs() < 1e-6) {
            let c = e.center;
            // The open part's centroid is outside the footprint (by geometry: it is the
            // centroid of a convex cell minus a corner or a strip of it).
            assert!(c.x.abs() >= 0.2 - 1e-5 || c.z.abs() >= 0.2 - 1e-5, "{c}");
        }
    }

    #[test]
    fn the_floor_inside_an_open_bottomed_block_is_enclosed_and_removed() {
        // `closed_room`: a 1 m room, a block over [0.2, 0.5] × [0.3, 0.6] without its bottom,
        // and a lamp 1 mm under the ceiling. On the 0.1 m lattice the block's footprint is
        // exactly 9 floor elements, each seeing only the block's inner (back) faces.
        let scene = testing::prepare(&testing::closed_room(0.5));
        let mesh = testing::mesh(&scene, 0.1, 0.1);
        let (culled, stats) = cull(&scene, mesh, &HiddenSettings::default());
        culled.validate().unwrap();
        let floor: Vec<_> = culled
            .elements
            .iter()
            .filter(|e| e.normal.y > 0.999 && e.center.y < 1e-6)
            .collect();
        assert_eq!(floor.len(), 100 - 9, "{stats:?}");
        for e in floor {
            let c = e.center;
            assert!(!(c.x > 0.2 && c.x < 0.5 && c.z > 0.3 && c.z < 0.6), "{c}");
        }
        // The ceiling over the lamp (0.3 × 0.3 m, 1 mm above its back) is enclosed as well:
        // 9 more whole elements at most, straddlers kept.
        assert!(
            stats.enclosed_elements >= 9 && stats.enclosed_elements <= 18,
            "{stats:?}"
        );
    }

    #[test]
    fn a_clipped_square_has_the_closed_form_area_and_centroid() {
        let square = [
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(1.0, 0.0, -1.0),
            Vec3::new(0.0, 0.0, -1.0),
        ];
        // Cover [0.5, 2] × [-2, 0.5] in x, z facing down (anticlockwise about −y).
        let cover = [
            Vec3::new(0.5, 0.0, 0.5),
            Vec3::new(0.5, 0.0, -2.0),
            Vec3::new(2.0, 0.0, -2.0),
            Vec3::new(2.0, 0.0, 0.5),
        ];
        let (a, c) = covered_part(&square, &cover, Vec3::NEG_Y);
        assert!(
            (a - 0.5).abs() < 1e-6 && (c - Vec3::new(0.75, 0.0, -0.5)).length() < 1e-6,
            "{a} {c}"
        );
    }
}
