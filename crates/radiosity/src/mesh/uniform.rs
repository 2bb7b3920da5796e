//! Uniform meshing: each surface is cut into patches no larger than the patch size, each patch
//! into elements no larger than the element size, on one lattice per surface so that elements
//! share vertices across patch boundaries.
//!
//! Quads are cut bilinearly into `nu × nv` cells; triangles (and the fan triangles of larger
//! polygons) into `n²` similar triangles.

use std::collections::HashMap;

use glam::Vec3;

use super::{Element, ElementId, Mesh, Patch, PatchId, VertexId};
use crate::geometry;
use crate::prepared::{PreparedScene, SurfaceId};

/// Settings of uniform meshing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UniformSettings {
    /// Largest element edge, m.
    pub element_size: f32,
    /// Largest patch edge, m (raised to `element_size` if smaller).
    pub patch_size: f32,
}

/// Meshes every surface of the scene.
pub fn mesh(scene: &PreparedScene, settings: UniformSettings) -> Mesh {
    let patch_size = settings.patch_size.max(settings.element_size);
    let mut builder = Builder {
        mesh: Mesh::default(),
        index: HashMap::new(),
    };
    for (s, surface) in scene.surfaces.iter().enumerate() {
        builder.index.clear();
        let id = SurfaceId(s as u32);
        let v = &surface.vertices;
        match lattice(v, patch_size, settings.element_size) {
            Lattice::Quad { patches, elements } => {
                builder.quad(scene, id, [v[0], v[1], v[2], v[3]], patches, elements);
            }
            Lattice::Fan { patches, per_patch } => {
                for i in 1..v.len() - 1 {
                    builder.triangle(scene, id, [v[0], v[i], v[i + 1]], patches, per_patch);
                }
            }
        }
    }
    let mut mesh = builder.mesh;
    mesh.build_adjacency();
    mesh
}

/// The number of elements [`mesh`] makes, without making them (nor allocating): saturates at
/// `usize::MAX` where sizes far too small for any memory would overflow the count.
pub fn element_count(scene: &PreparedScene, settings: UniformSettings) -> usize {
    let patch_size = settings.patch_size.max(settings.element_size);
    scene
        .surfaces
        .iter()
        .map(|surface| lattice(&surface.vertices, patch_size, settings.element_size).elements(surface.vertices.len()))
        .fold(0usize, usize::saturating_add)
}

/// Settings for about `target` elements: the element edge found by bisection on the exact
/// [`element_count`], the patch edge `patch_elements` times it (at least 1). The count cannot
/// fall below one element per quad and per fan triangle, nor is it continuous in the edge (it
/// steps where a lattice gains a row), so check [`element_count`] of the result where it
/// matters.
pub fn sized_for(scene: &PreparedScene, target: usize, patch_elements: f32) -> UniformSettings {
    let ratio = if patch_elements.is_finite() {
        patch_elements.max(1.0)
    } else {
        1.0
    };
    let at = |element_size: f32| UniformSettings {
        element_size,
        patch_size: element_size * ratio,
    };
    // Every surface fits in the scene's diagonal, so an edge that long gives the fewest elements;
    // a millionth of it cuts the largest surface alone into about 10¹² elements, beyond any target.
    let (mut lo, mut hi) = (scene.scale() * 1e-6, scene.scale());
    for _ in 0..48 {
        let mid = (lo * hi).sqrt();
        if element_count(scene, at(mid)) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // `hi` meets the target from below; `lo`, just finer, exceeds it: take the nearer.
    let (below, above) = (element_count(scene, at(hi)), element_count(scene, at(lo)));
    if above.abs_diff(target) < below.abs_diff(target) {
        at(lo)
    } else {
        at(hi)
    }
}

/// How a surface is cut: the shared logic of [`mesh`] and [`element_count`].
enum Lattice {
    /// A quad: patches along its two sides, and elements per patch along each.
    Quad { patches: [usize; 2], elements: [usize; 2] },
    /// Any other polygon, as a fan of triangles, each cut into `patches²` patches of
    /// `per_patch²` elements (on the lattice of the polygon's longest edge or diagonal).
    Fan { patches: usize, per_patch: usize },
}

impl Lattice {
    /// Elements of a polygon of `vertices` corners cut this way.
    fn elements(&self, vertices: usize) -> usize {
        match *self {
            Lattice::Quad { patches, elements } => patches[0]
                .saturating_mul(elements[0])
                .saturating_mul(patches[1])
                .saturating_mul(elements[1]),
            Lattice::Fan { patches, per_patch } => {
                let side = patches.saturating_mul(per_patch);
                vertices.saturating_sub(2).saturating_mul(side.saturating_mul(side))
            }
        }
    }
}

/// Cells of at most `size` along a length, at least one (`as` saturates: an absurd ratio gives
/// `usize::MAX`, never a wrapped count).
fn cells(length: f32, size: f32) -> usize {
    (length / size).ceil().max(1.0) as usize
}

fn lattice(v: &[Vec3], patch_size: f32, element_size: f32) -> Lattice {
    if v.len() == 4 {
        let len_u = (v[1] - v[0]).length().max((v[2] - v[3]).length());
        let len_v = (v[3] - v[0]).length().max((v[2] - v[1]).length());
        let patches = [cells(len_u, patch_size), cells(len_v, patch_size)];
        let elements = [
            cells(len_u / patches[0] as f32, element_size),
            cells(len_v / patches[1] as f32, element_size),
        ];
        return Lattice::Quad { patches, elements };
    }
    let longest = (1..v.len().saturating_sub(1))
        .flat_map(|i| {
            [
                (v[i] - v[0]).length(),
                (v[i + 1] - v[i]).length(),
                (v[i + 1] - v[0]).length(),
            ]
        })
        .fold(0.0f32, f32::max);
    let patches = cells(longest, patch_size);
    Lattice::Fan {
        patches,
        per_patch: cells(longest / patches as f32, element_size),
    }
}

struct Builder {
    mesh: Mesh,
    /// Vertex lookup by exact position within the current surface.
    index: HashMap<[u32; 3], VertexId>,
}

impl Builder {
    fn vertex(&mut self, p: Vec3) -> VertexId {
        let key = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
        let vertices = &mut self.mesh.vertices;
        *self.index.entry(key).or_insert_with(|| {
            vertices.push(p);
            VertexId(vertices.len() as u32 - 1)
        })
    }

    fn begin_patch(&mut self, scene: &PreparedScene, surface: SurfaceId, polygon: Vec<Vec3>) -> PatchId {
        let material = scene.material(surface);
        let normal = scene.surfaces[surface.0 as usize].normal;
        let start = self.mesh.elements.len() as u32;
        self.mesh.patches.push(Patch {
            center: geometry::centroid(&polygon),
            area: geometry::area(&polygon),
            polygon,
            normal,
            surface,
            elements: start..start,
            reflectance: material.reflectance,
            emission: material.emission,
        });
        PatchId(self.mesh.patches.len() as u32 - 1)
    }

    fn element(&mut self, scene: &PreparedScene, patch: PatchId, corners: &[Vec3]) {
        let ids: Vec<VertexId> = corners.iter().map(|&p| self.vertex(p)).collect();
        let p = &mut self.mesh.patches[patch.0 as usize];
        let mut c = [VertexId(0); 4];
        c[..ids.len()].copy_from_slice(&ids);
        let material = scene.material(p.surface);
        self.mesh.elements.push(Element {
            corners: c,
            corner_count: ids.len() as u8,
            center: geometry::centroid(corners),
            normal: p.normal,
            area: geometry::area(corners),
            patch,
            surface: p.surface,
            reflectance: material.reflectance,
            emission: material.emission,
            level: 0,
        });
        p.elements.end = self.mesh.elements.len() as u32;
    }

    /// A quad cut into `patches[0] × patches[1]` patches of `elements[0] × elements[1]` each.
    fn quad(
        &mut self,
        scene: &PreparedScene,
        surface: SurfaceId,
        q: [Vec3; 4],
        patches: [usize; 2],
        elements: [usize; 2],
    ) {
        let ([pu, pv], [eu, ev]) = (patches, elements);
        let (nu, nv) = (pu * eu, pv * ev);
        let at = |i: usize, j: usize| geometry::sample_cell(&q, i as f32 / nu as f32, j as f32 / nv as f32);
        for pj in 0..pv {
            for pi in 0..pu {
                let (i0, j0) = (pi * eu, pj * ev);
                let polygon = vec![at(i0, j0), at(i0 + eu, j0), at(i0 + eu, j0 + ev), at(i0, j0 + ev)];
                let patch = self.begin_patch(scene, surface, polygon);
                for j in j0..j0 + ev {
                    for i in i0..i0 + eu {
                        self.element(scene, patch, &[at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]);
                    }
                }
            }
        }
    }

    /// A triangle cut into `patches²` patches of `per_patch²` elements each.
    fn triangle(&mut self, scene: &PreparedScene, surface: SurfaceId, t: [Vec3; 3], patches: usize, per_patch: usize) {
        let n = patches * per_patch;
        let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
        let at = |i: usize, j: usize| t[0] + e1 * (i as f32 / n as f32) + e2 * (j as f32 / n as f32);
        let coarse = |i: usize, j: usize| t[0] + e1 * (i as f32 / patches as f32) + e2 * (j as f32 / patches as f32);
        let k = per_patch;
        for pj in 0..patches {
            for pi in 0..patches - pj {
                // The upward coarse triangle at (pi, pj) and, if present, the downward one.
                for down in [false, true] {
                    if down && pi + pj + 1 >= patches {
                        continue;
                    }
                    let polygon = if down {
                        vec![coarse(pi + 1, pj), coarse(pi + 1, pj + 1), coarse(pi, pj + 1)]
                    } else {
                        vec![coarse(pi, pj), coarse(pi + 1, pj), coarse(pi, pj + 1)]
                    };
                    let patch = self.begin_patch(scene, surface, polygon);
                    for lj in 0..k {
                        for li in 0..k {
                            let (i, j) = (pi * k + li, pj * k + lj);
                            // The fine triangles at (li, lj) lie in the coarse upward triangle iff
                            // all their lattice corners satisfy li + lj <= k, else in the downward one.
                            if (li + lj < k) != down {
                                self.element(scene, patch, &[at(i, j), at(i + 1, j), at(i, j + 1)]);
                            }
                            if (li + lj + 2 <= k) != down {
                                self.element(scene, patch, &[at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]);
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Element ids of a patch.
pub fn patch_elements(mesh: &Mesh, p: PatchId) -> impl Iterator<Item = ElementId> {
    mesh.patches[p.0 as usize].elements.clone().map(ElementId)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;

    #[test]
    fn cornell_box_mesh_is_valid_and_covers_every_surface() {
        let scene = testing::prepare(&crate::scene::builtin::builtin("cornell-box").unwrap());
        let mesh = mesh(
            &scene,
            UniformSettings {
                element_size: 0.05,
                patch_size: 0.15,
            },
        );
        mesh.validate().unwrap();
        let surface_area: f32 = scene.surfaces.iter().map(|s| s.area).sum();
        let element_area: f32 = mesh.elements.iter().map(|e| e.area).sum();
        assert!((surface_area - element_area).abs() < 1e-4 * surface_area);
        // No element edge is longer than the element size (quads: allow the diagonal-free bound).
        for e in &mesh.elements {
            let p = mesh.element_polygon(e);
            let s = p.as_slice();
            for k in 0..s.len() {
                assert!((s[k] - s[(k + 1) % s.len()]).length() <= 0.05 + 1e-5);
            }
        }
    }

    #[test]
    fn triangles_share_lattice_vertices() {
        // A triangle cut into n² elements has (n+1)(n+2)/2 distinct vertices.
        let scene = testing::prepare(&testing::single_triangle_scene());
        let mesh = mesh(
            &scene,
            UniformSettings {
                element_size: 0.1,
                patch_size: 0.3,
            },
        );
        mesh.validate().unwrap();
        let tri_elements = mesh.elements.iter().filter(|e| e.surface == SurfaceId(0)).count();
        let n = (tri_elements as f64).sqrt().round() as usize;
        assert_eq!(n * n, tri_elements);
        let used: std::collections::HashSet<_> = mesh
            .elements
            .iter()
            .filter(|e| e.surface == SurfaceId(0))
            .flat_map(|e| e.corner_ids().to_vec())
            .collect();
        assert_eq!(used.len(), (n + 1) * (n + 2) / 2);
    }

    /// Every built-in scene: quads, fans of triangles (disks, polygons) and tessellated
    /// primitives.
    fn builtin_scenes() -> Vec<(&'static str, PreparedScene)> {
        crate::scene::builtin::BUILTIN_SCENES
            .iter()
            .map(|(name, _, _)| (*name, testing::prepare(&crate::scene::builtin::builtin(name).unwrap())))
            .collect()
    }

    #[test]
    fn element_count_is_what_the_mesher_makes() {
        for (name, scene) in builtin_scenes() {
            for (element_size, patch_size) in [(0.3, 0.3), (0.1, 0.35), (0.04, 0.1), (0.013, 0.5)] {
                let settings = UniformSettings {
                    element_size: element_size * scene.scale(),
                    patch_size: patch_size * scene.scale(),
                };
                assert_eq!(
                    element_count(&scene, settings),
                    mesh(&scene, settings).elements.len(),
                    "{name} at {settings:?}"
                );
            }
        }
    }

    #[test]
    fn sized_for_meets_the_target_or_the_fewest_the_surfaces_allow() {
        for (name, scene) in builtin_scenes() {
            // The fewest: one element per quad, one per fan triangle.
            let fewest: usize = scene
                .surfaces
                .iter()
                .map(|s| if s.vertices.len() == 4 { 1 } else { s.vertices.len() - 2 })
                .sum();
            let coarse = sized_for(&scene, 1, 4.0);
            assert_eq!(mesh(&scene, coarse).elements.len(), fewest, "{name}");
            for target in [2_500usize, 30_000] {
                let settings = sized_for(&scene, target, 4.0);
                assert_eq!(settings.patch_size, 4.0 * settings.element_size);
                let n = mesh(&scene, settings).elements.len();
                // Brute force: the count nearest the target over 4000 edges a factor 1.001
                // apart around the one found. Lattices step together (the Cornell box's five
                // equal walls gain a row at the same edge), so nothing near the target may
                // exist, but the search must find the nearest count there is.
                let nearest = (-2000..2000)
                    .map(|k| {
                        let edge = settings.element_size * 1.001f32.powi(k);
                        element_count(
                            &scene,
                            UniformSettings {
                                element_size: edge,
                                patch_size: 4.0 * edge,
                            },
                        )
                    })
                    .min_by_key(|c| c.abs_diff(target))
                    .unwrap();
                assert!(
                    n.abs_diff(target) <= nearest.abs_diff(target),
                    "{name}: {n} elements for {target}, {nearest} reachable"
                );
                // And the lattices of dozens of surfaces step finely enough for 12 %.
                assert!(
                    (n as f64 / target as f64 - 1.0).abs() < 0.12,
                    "{name}: {n} elements for {target}"
                );
            }
        }
    }
}
