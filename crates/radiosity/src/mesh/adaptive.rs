//! Adaptive meshing (Cohen, Greenberg, Immel & Brock 1986, "An efficient radiosity approach for
//! realistic image synthesis"): after a solve, split the elements across which the displayed
//! radiosity changes by more than a threshold, re-solve, repeat. Elements split into four
//! (quads at edge midpoints and centre, triangles at edge midpoints); neighbours are kept within
//! one level of each other (2:1 balance), and the display includes each hanging edge midpoint,
//! so the displayed mesh has no T-vertices.

use std::collections::{HashMap, HashSet};

use glam::Vec3;

use super::{Element, Mesh, VertexId};
use crate::color::{Rgb, luminance};
use crate::geometry;

/// Settings of adaptive refinement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveSettings {
    /// Split where the element's radiosity and the Gouraud interpolation of its vertex
    /// radiosities at its centre differ by more than this fraction of the larger…
    pub relative_threshold: f32,
    /// …and by more than this much, W/m² (luminance of radiosity).
    pub absolute_threshold: f32,
    /// Do not split elements whose longest edge is below twice this, m.
    pub min_element_size: f32,
    /// Most splits of a start element.
    pub max_level: u8,
    /// Most solve–refine rounds.
    pub max_rounds: usize,
    /// Which interpolation the element's own value is judged against.
    pub criterion: Criterion,
}

/// What adaptive refinement compares each element's value with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Criterion {
    /// The Gouraud interpolation at its centre of its corner values, made as displayed.
    Gouraud(crate::enums::VertexRadiosity),
    /// The quadratic prediction at its centre from its other nodes (Lischinski et al. 1992).
    Quadratic,
}

impl Criterion {
    /// The criterion that judges what `shading` with `vertex_radiosity` displays.
    pub fn for_display(shading: crate::enums::Shading, vertex_radiosity: crate::enums::VertexRadiosity) -> Self {
        match shading {
            crate::enums::Shading::Quadratic => Criterion::Quadratic,
            _ => Criterion::Gouraud(vertex_radiosity),
        }
    }
}

impl Default for AdaptiveSettings {
    fn default() -> Self {
        AdaptiveSettings {
            relative_threshold: 0.25,
            absolute_threshold: 0.1,
            min_element_size: 0.005,
            max_level: 4,
            max_rounds: 4,
            criterion: Criterion::Gouraud(crate::enums::VertexRadiosity::Auto),
        }
    }
}

type Edge = (u32, u32);

fn edge(a: VertexId, b: VertexId) -> Edge {
    (a.0.min(b.0), a.0.max(b.0))
}

/// A mesh under refinement, with the bookkeeping that keeps split edges consistent.
///
/// A start mesh may hold copies of a vertex at one position on one surface (discontinuity
/// meshing splits vertices along value discontinuities); balance and hanging vertices look
/// edges up by position class, so splitting one side of such a seam is seen by the other.
#[derive(Clone, Debug)]
pub struct AdaptiveMesh {
    pub mesh: Mesh,
    /// Midpoint vertex of every edge that has been split.
    midpoints: HashMap<Edge, VertexId>,
    /// The edge each half-edge came from, by position class.
    parent_edge: HashMap<Edge, Edge>,
    /// Per vertex, the first vertex of its surface at the same position.
    class: Vec<u32>,
    /// The midpoints of split edges, by the edge's position classes.
    class_midpoints: HashMap<Edge, Vec<VertexId>>,
}

impl AdaptiveMesh {
    /// Starts from a (uniform or discontinuity) mesh.
    pub fn new(mesh: Mesh) -> Self {
        let mut class: Vec<u32> = (0..mesh.vertices.len() as u32).collect();
        let mut first: HashMap<(u32, [u32; 3]), u32> = HashMap::new();
        for e in &mesh.elements {
            for v in e.corner_ids() {
                let p = mesh.vertices[v.0 as usize];
                let key = (e.surface.0, [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]);
                class[v.0 as usize] = *first.entry(key).or_insert(v.0);
            }
        }
        AdaptiveMesh {
            mesh,
            midpoints: HashMap::new(),
            parent_edge: HashMap::new(),
            class,
            class_midpoints: HashMap::new(),
        }
    }

    /// An edge by the position classes of its ends.
    fn canonical(&self, a: VertexId, b: VertexId) -> Edge {
        edge(VertexId(self.class[a.0 as usize]), VertexId(self.class[b.0 as usize]))
    }

    fn push_vertex(&mut self, p: Vec3, class: Option<u32>) -> VertexId {
        self.mesh.vertices.push(p);
        let id = self.mesh.vertices.len() as u32 - 1;
        self.class.push(class.unwrap_or(id));
        VertexId(id)
    }

    /// Elements per subdivision level.
    pub fn elements_per_level(&self) -> Vec<usize> {
        let mut counts = Vec::new();
        for e in &self.mesh.elements {
            let l = e.level as usize;
            if counts.len() <= l {
                counts.resize(l + 1, 0);
            }
            counts[l] += 1;
        }
        counts
    }

    /// Marks the elements to split given per-element displayed radiosity (W/m²).
    pub fn elements_to_refine(&self, values: &[Rgb], s: &AdaptiveSettings) -> Vec<bool> {
        self.elements_to_refine_with(values, &self.mesh.vertex_average(values), s)
    }

    /// [`Self::elements_to_refine`] with given Gouraud vertex values (averaged or gathered).
    pub fn elements_to_refine_with(&self, values: &[Rgb], vertex: &[Rgb], s: &AdaptiveSettings) -> Vec<bool> {
        let interpolated: Vec<Rgb> = self
            .mesh
            .elements
            .iter()
            .map(|e| {
                let corners = e.corner_ids();
                corners.iter().map(|v| vertex[v.0 as usize]).sum::<Rgb>() / corners.len() as f32
            })
            .collect();
        self.elements_to_refine_by(values, &interpolated, s)
    }

    /// Marks the elements whose `observed` value (W/m², e.g. at the centre) and the value the
    /// display `predicted` there differ by more than both thresholds (in luminance), among
    /// those above the size and level limits.
    pub fn elements_to_refine_by(&self, observed: &[Rgb], predicted: &[Rgb], s: &AdaptiveSettings) -> Vec<bool> {
        self.mesh
            .elements
            .iter()
            .enumerate()
            .map(|(i, e)| {
                if e.level >= s.max_level || longest_edge(&self.mesh, e) < 2.0 * s.min_element_size {
                    return false;
                }
                let (own, shown) = (luminance(observed[i]), luminance(predicted[i]));
                let diff = (own - shown).abs();
                diff > s.absolute_threshold && diff > s.relative_threshold * own.max(shown)
            })
            .collect()
    }

    pub fn refine(&mut self, marked: &[bool]) -> usize {
        let mut split = marked.to_vec();
        self.balance(&mut split);
        let count = split.iter().filter(|s| **s).count();
        if count == 0 {
            return 0;
        }
        let old = std::mem::take(&mut self.mesh.elements);
        let mut elements = Vec::with_capacity(old.len() + 3 * count);
        for p in 0..self.mesh.patches.len() {
            let range = self.mesh.patches[p].elements.clone();
            let start = elements.len() as u32;
            for i in range {
                let e = &old[i as usize];
                if split[i as usize] {
                    self.split(e, &mut elements);
                } else {
                    elements.push(e.clone());
                }
            }
            self.mesh.patches[p].elements = start..elements.len() as u32;
        }
        self.mesh.elements = elements;
        self.update_hanging();
        self.mesh.build_adjacency();
        count
    }

    /// Adds to `split` every element that would otherwise end two levels coarser than a neighbour.
    fn balance(&self, split: &mut [bool]) {
        let mut by_edge: HashMap<Edge, Vec<usize>> = HashMap::new();
        for (i, e) in self.mesh.elements.iter().enumerate() {
            for (a, b) in edges(e) {
                by_edge.entry(self.canonical(a, b)).or_default().push(i);
            }
        }
        loop {
            let mut changed = false;
            for (i, e) in self.mesh.elements.iter().enumerate() {
                if !split[i] {
                    continue;
                }
                // e goes to level + 1: a coarser neighbour across a half edge must split too.
                for (a, b) in edges(e) {
                    if let Some(parent) = self.parent_edge.get(&self.canonical(a, b)) {
                        for &c in by_edge.get(parent).into_iter().flatten() {
                            if self.mesh.elements[c].level < e.level && !split[c] {
                                split[c] = true;
                                changed = true;
                            }
                        }
                    }
                }
            }
            if !changed {
                break;
            }
        }
    }

    fn midpoint(&mut self, a: VertexId, b: VertexId) -> VertexId {
        let key = edge(a, b);
        if let Some(m) = self.midpoints.get(&key) {
            return *m;
        }
        let p = 0.5 * (self.mesh.vertices[a.0 as usize] + self.mesh.vertices[b.0 as usize]);
        let parent = self.canonical(a, b);
        // The other side of a seam may have split this edge already: same position, same class.
        let twin = self
            .class_midpoints
            .get(&parent)
            .and_then(|list| list.first())
            .map(|t| self.class[t.0 as usize]);
        let m = self.push_vertex(p, twin);
        self.midpoints.insert(key, m);
        self.class_midpoints.entry(parent).or_default().push(m);
        let (am, mb) = (self.canonical(a, m), self.canonical(m, b));
        self.parent_edge.insert(am, parent);
        self.parent_edge.insert(mb, parent);
        m
    }

    fn split(&mut self, e: &Element, out: &mut Vec<Element>) {
        let c = e.corner_ids().to_vec();
        let n = c.len();
        let mids: Vec<VertexId> = (0..n).map(|k| self.midpoint(c[k], c[(k + 1) % n])).collect();
        let children: Vec<Vec<VertexId>> = if n == 4 {
            let p: Vec<Vec3> = c.iter().map(|v| self.mesh.vertices[v.0 as usize]).collect();
            let centre = self.push_vertex(geometry::sample_cell(&p, 0.5, 0.5), None);
            vec![
                vec![c[0], mids[0], centre, mids[3]],
                vec![mids[0], c[1], mids[1], centre],
                vec![centre, mids[1], c[2], mids[2]],
                vec![mids[3], centre, mids[2], c[3]],
            ]
        } else {
            vec![
                vec![c[0], mids[0], mids[2]],
                vec![mids[0], c[1], mids[1]],
                vec![mids[2], mids[1], c[2]],
                vec![mids[0], mids[1], mids[2]],
            ]
        };
        for ids in children {
            let pos: Vec<Vec3> = ids.iter().map(|v| self.mesh.vertices[v.0 as usize]).collect();
            let mut corners = [VertexId(0); 4];
            corners[..ids.len()].copy_from_slice(&ids);
            out.push(Element {
                corners,
                corner_count: ids.len() as u8,
                center: geometry::centroid(&pos),
                area: geometry::area(&pos),
                level: e.level + 1,
                ..e.clone()
            });
        }
    }

    /// Records, for every element edge that a finer neighbour has split, its midpoint. Across a
    /// seam the neighbour's midpoint is a copy of this side's: this side lists its own, at the
    /// same position, so the two sides' values stay apart.
    fn update_hanging(&mut self) {
        let used: HashSet<VertexId> = self
            .mesh
            .elements
            .iter()
            .flat_map(|e| e.corner_ids().to_vec())
            .collect();
        let mut hanging = Vec::with_capacity(self.mesh.elements.len());
        for i in 0..self.mesh.elements.len() {
            let e = self.mesh.elements[i].clone();
            let mut h = [None; 4];
            for (k, (a, b)) in edges(&e).enumerate() {
                if let Some(m) = self.midpoints.get(&edge(a, b)).copied().filter(|m| used.contains(m)) {
                    h[k] = Some(m);
                    continue;
                }
                let split_across = self
                    .class_midpoints
                    .get(&self.canonical(a, b))
                    .is_some_and(|list| list.iter().any(|m| used.contains(m)));
                if split_across {
                    h[k] = Some(self.midpoint(a, b));
                }
            }
            hanging.push(h);
        }
        self.mesh.hanging = hanging;
    }
}

fn edges(e: &Element) -> impl Iterator<Item = (VertexId, VertexId)> + '_ {
    let c = e.corner_ids();
    (0..c.len()).map(move |k| (c[k], c[(k + 1) % c.len()]))
}

fn longest_edge(mesh: &Mesh, e: &Element) -> f32 {
    edges(e)
        .map(|(a, b)| (mesh.vertices[a.0 as usize] - mesh.vertices[b.0 as usize]).length())
        .fold(0.0, f32::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::enums::{FormFactorMethod, Meshing, Solver};
    use crate::form_factor::analytic;
    use crate::render::DisplayMesh;
    use crate::scene::*;
    use crate::testing;

    /// A 1 m square floor (ρ = 0.5) under a 0.2 m square emitter (ρ = 0) 0.1 m above its
    /// centre: nothing interreflects, so the floor's exact radiosity is ρ·E·F(x → emitter).
    fn plates() -> SceneDescription {
        let lamp = testing::object(
            "lamp",
            "lamp",
            Shape::Quad {
                corner: [-0.1, 0.1, -0.1],
                edge_u: [0.2, 0.0, 0.0],
                edge_v: [0.0, 0.0, 0.2],
            },
        );
        testing::floor_scene(
            MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]),
            0.5,
            vec![MaterialDesc::diffuse("lamp", [0.0; 3], [100.0; 3])],
            vec![lamp],
            vec![],
        )
    }

    /// Mean |displayed − exact| / mean exact over a 60 × 60 grid of floor points, for a mesh
    /// and solution of the plates shown by Gouraud over averaged vertices.
    fn plate_error(scene: &crate::prepared::PreparedScene, mesh: &Mesh, solution: &crate::solve::Solution) -> f32 {
        display_error(
            scene,
            &DisplayMesh::new(mesh, solution, false),
            crate::enums::Shading::Gouraud,
        )
    }

    /// [`plate_error`] of any display of the plates.
    fn display_error(
        scene: &crate::prepared::PreparedScene,
        display: &DisplayMesh,
        shading: crate::enums::Shading,
    ) -> f32 {
        let lamp = scene.surfaces.iter().find(|s| s.object == "lamp").unwrap();
        let (mut err, mut total) = (0.0f64, 0.0f64);
        let k = 60;
        for i in 0..k {
            for j in 0..k {
                let p = Vec3::new(
                    -0.5 + (i as f32 + 0.5) / k as f32,
                    0.0,
                    -0.5 + (j as f32 + 0.5) / k as f32,
                );
                let exact = 0.5 * 100.0 * analytic::point_to_polygon(p, Vec3::Y, &lamp.vertices, &mut Vec::new());
                // From below, so the lamp does not get in the way; the floor is hit from its back.
                let hit = display.hit(p - Vec3::Y, Vec3::Y, 2.0).unwrap();
                err += (display.value(&hit, shading).x - exact).abs() as f64;
                total += exact as f64;
            }
        }
        (err / total) as f32
    }

    fn solve_plates(meshing: Meshing, element_size: f32) -> (f32, usize, Mesh) {
        solve_plates_with(meshing, element_size, 0.02, 0.05, 4)
    }

    fn solve_plates_with(meshing: Meshing, element_size: f32, rel: f32, abs: f32, levels: u8) -> (f32, usize, Mesh) {
        let mut desc = plates();
        desc.settings.element_size = element_size;
        desc.settings.patch_size = element_size;
        desc.settings.meshing = meshing;
        desc.settings.adaptive_threshold = rel;
        desc.settings.adaptive_absolute = abs;
        desc.settings.min_element_size = 0.002;
        desc.settings.max_subdivisions = levels;
        // The error measured is that of Gouraud over averaged vertices: refine for that display.
        desc.settings.vertex_radiosity = crate::enums::VertexRadiosity::Average;
        let scene = testing::prepare(&desc);
        let s = testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-4);
        let (mesh, solution, _) = crate::pipeline::mesh_and_solve(
            &scene,
            &crate::pipeline::mesh_settings(&desc.settings),
            &s,
            &crate::solve::Silent,
        )
        .unwrap();
        mesh.validate().unwrap();
        let floor_elements = mesh.elements.iter().filter(|e| e.emission == Rgb::ZERO).count();
        (plate_error(&scene, &mesh, &solution), floor_elements, mesh)
    }

    #[test]
    fn uniform_and_adaptive_meshing_of_the_plates_converge_to_the_analytic_radiosity() {
        let uniform: Vec<(f32, usize)> = [0.2, 0.1, 0.05]
            .iter()
            .map(|&h| {
                let (e, n, _) = solve_plates(Meshing::Uniform, h);
                (e, n)
            })
            .collect();
        eprintln!("uniform (error, floor elements): {uniform:?}");
        // Gouraud interpolation of centre-sampled radiosity: error O(h²) where B is smooth, so
        // each halving of h must at least halve the error.
        for w in uniform.windows(2) {
            assert!(w[1].0 < 0.5 * w[0].0, "{uniform:?}");
        }
        // Tighter thresholds: more elements, less error.
        let adaptive: Vec<(f32, usize)> = [(0.1, 0.3), (0.05, 0.1), (0.01, 0.02)]
            .iter()
            .map(|&(rel, abs)| {
                let (e, n, mesh) = solve_plates_with(Meshing::Adaptive, 0.2, rel, abs, 4);
                assert!(mesh.elements.iter().any(|e| e.level > 0), "something was refined");
                (e, n)
            })
            .collect();
        eprintln!("adaptive (error, floor elements): {adaptive:?}");
        for w in adaptive.windows(2) {
            assert!(w[1].0 < w[0].0 && w[1].1 > w[0].1, "{adaptive:?}");
        }
        // Starting from 25 elements, the tightest setting is within 4 % of the exact field.
        assert!(adaptive[2].0 < 0.04, "{adaptive:?}");
        // And refinement where it matters beats refinement everywhere: the loosest adaptive
        // mesh is more accurate than the 400-element uniform mesh, with fewer elements.
        assert!(
            adaptive[0].0 < uniform[2].0 && adaptive[0].1 < uniform[2].1,
            "{adaptive:?} vs {uniform:?}"
        );
    }

    /// [`display_error`] with gathered values: Gouraud over gathered vertices, or quadratic
    /// elements over gathered nodes.
    fn gathered_plate_error(
        scene: &crate::prepared::PreparedScene,
        mesh: &Mesh,
        solution: &crate::solve::Solution,
        shading: crate::enums::Shading,
    ) -> f32 {
        use crate::solve::vertex_gather;
        let values: Vec<Rgb> = (0..mesh.elements.len())
            .map(|e| solution.display_radiosity(mesh, e, false))
            .collect();
        let display = if shading == crate::enums::Shading::Quadratic {
            let (nodes, node_values) =
                vertex_gather::gather_quadratic(scene, mesh, solution, &vertex_gather::settings_for(1), false);
            DisplayMesh::with_quadratic(mesh, values, nodes, node_values)
        } else {
            let gathered = vertex_gather::gather(scene, mesh, solution, &vertex_gather::settings_for(1));
            let vertex = vertex_gather::display_values(mesh, solution, &gathered, false);
            DisplayMesh::with_vertex_values(mesh, values, vertex)
        };
        display_error(scene, &display, shading)
    }

    #[test]
    fn adaptive_quadratic_elements_reach_a_smaller_error_with_fewer_elements_than_gouraud() {
        use crate::enums::{Shading, VertexRadiosity};
        let run = |shading: Shading| {
            let mut desc = plates();
            desc.settings.element_size = 0.2;
            desc.settings.patch_size = 0.2;
            desc.settings.meshing = Meshing::Adaptive;
            desc.settings.adaptive_threshold = 0.05;
            desc.settings.adaptive_absolute = 0.1;
            desc.settings.min_element_size = 0.002;
            desc.settings.max_subdivisions = 4;
            desc.settings.vertex_radiosity = VertexRadiosity::Gather;
            desc.settings.shading = shading;
            let scene = testing::prepare(&desc);
            let s = testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-4);
            let (mesh, solution, _) = crate::pipeline::mesh_and_solve(
                &scene,
                &crate::pipeline::mesh_settings(&desc.settings),
                &s,
                &crate::solve::Silent,
            )
            .unwrap();
            mesh.validate().unwrap();
            let floor = mesh.elements.iter().filter(|e| e.emission == Rgb::ZERO).count();
            (gathered_plate_error(&scene, &mesh, &solution, shading), floor)
        };
        let (gouraud, quadratic) = (run(Shading::Gouraud), run(Shading::Quadratic));
        eprintln!("(error, floor elements): gouraud {gouraud:?}, quadratic {quadratic:?}");
        // The same thresholds on each display's own error estimate: quadratic elements meet them
        // with fewer splits, and their display is still more accurate (third- against
        // second-order interpolation of the smooth lamp field). Both against the analytic field.
        assert!(quadratic.1 < gouraud.1, "{quadratic:?} vs {gouraud:?}");
        assert!(quadratic.0 < gouraud.0, "{quadratic:?} vs {gouraud:?}");
    }

    #[test]
    fn refined_mesh_has_no_t_vertices_and_gouraud_is_continuous_across_every_edge() {
        let (_, _, mesh) = solve_plates(Meshing::Adaptive, 0.2);
        // `validate` includes the brute-force T-vertex check.
        mesh.validate().unwrap();
        assert!(!mesh.hanging.is_empty() && (0..mesh.elements.len()).any(|e| mesh.has_hanging(e)));
        // Any element values; at every point of every shared edge both sides interpolate alike.
        let values: Vec<Rgb> = mesh
            .elements
            .iter()
            .enumerate()
            .map(|(i, e)| Rgb::splat(e.center.x * 3.0 + (i % 5) as f32))
            .collect();
        let display = DisplayMesh::from_values(&mesh, values);
        let mut checked = 0;
        for (i, e) in mesh.elements.iter().enumerate() {
            let outline = mesh.outline(i);
            for k in 0..outline.len() {
                let (a, b) = (
                    mesh.vertices[outline[k].0 as usize],
                    mesh.vertices[outline[(k + 1) % outline.len()].0 as usize],
                );
                for t in [0.25f32, 0.5, 0.75] {
                    let p = a.lerp(b, t);
                    let here = display.interpolate(i, p);
                    // The neighbour across this edge: the other element whose outline has both ends.
                    for (j, _) in mesh
                        .elements
                        .iter()
                        .enumerate()
                        .filter(|(j, f)| *j != i && f.surface == e.surface)
                    {
                        let o = mesh.outline(j);
                        if o.contains(&outline[k]) && o.contains(&outline[(k + 1) % outline.len()]) {
                            let there = display.interpolate(j, p);
                            assert!(
                                (here - there).length() < 1e-3,
                                "elements {i} and {j} differ at {p}: {here} vs {there}"
                            );
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert!(checked > 100, "{checked} shared-edge points checked");
    }

    #[test]
    fn balance_keeps_neighbours_within_one_level() {
        let (_, _, mesh) = solve_plates(Meshing::Adaptive, 0.2);
        // Every hanging midpoint belongs to finer elements exactly one level down.
        for (i, e) in mesh.elements.iter().enumerate() {
            for m in mesh.hanging.get(i).into_iter().flatten().flatten() {
                for f in mesh.elements_around(*m) {
                    let level = mesh.elements[f.0 as usize].level;
                    assert!(
                        level == e.level || level == e.level + 1,
                        "levels {} and {level}",
                        e.level
                    );
                }
            }
        }
    }
}
