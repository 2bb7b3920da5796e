//! The mesh: every surface split into patches (the shooters of progressive refinement), each
//! patch split into elements (the receivers), two levels as in Cohen et al. 1986 ("substructuring").
//! Elements of one surface share vertices so radiosity can be interpolated across them.

pub mod adaptive;
pub mod discontinuity;
pub mod hidden;
pub mod quadratic;
pub mod uniform;

use std::ops::Range;

use glam::Vec3;

use crate::color::Rgb;
use crate::enums::Meshing;
use crate::options::{SettingError, check_setting};
use crate::prepared::SurfaceId;

/// Settings of the meshing stage: which mesher, and each mesher's own settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshSettings {
    pub meshing: Meshing,
    /// The start mesh of `uniform` and `adaptive`, and the patch lattice of the others.
    pub uniform: uniform::UniformSettings,
    /// Refinement rounds of `adaptive` and `discontinuity-adaptive`.
    pub adaptive: adaptive::AdaptiveSettings,
    /// The start mesh of `discontinuity` and `discontinuity-adaptive`.
    pub discontinuity: discontinuity::DiscontinuitySettings,
}

impl MeshSettings {
    /// Uniform elements and patches of these edges, m, with the other meshers' defaults.
    pub fn uniform(element_size: f32, patch_size: f32) -> Self {
        let min_element_size = 0.004;
        MeshSettings {
            meshing: Meshing::Uniform,
            uniform: uniform::UniformSettings {
                element_size,
                patch_size,
            },
            adaptive: adaptive::AdaptiveSettings {
                relative_threshold: 0.1,
                absolute_threshold: 0.05,
                min_element_size,
                max_level: 3,
                max_rounds: 3,
                criterion: adaptive::Criterion::Gouraud(crate::enums::VertexRadiosity::Auto),
            },
            discontinuity: discontinuity::DiscontinuitySettings::new(element_size, patch_size, min_element_size),
        }
    }

    /// Sets the element and patch edges of every mesher, m.
    pub fn set_sizes(&mut self, element_size: f32, patch_size: f32) {
        self.uniform.element_size = element_size;
        self.uniform.patch_size = patch_size;
        self.discontinuity.element_size = element_size;
        self.discontinuity.patch_size = patch_size;
    }

    /// Checks every value against its rule in [`crate::options`].
    pub fn validate(&self) -> Result<(), SettingError> {
        let a = &self.adaptive;
        check_setting("element_size", self.uniform.element_size as f64)?;
        check_setting("patch_size", self.uniform.patch_size as f64)?;
        check_setting("adaptive_threshold", a.relative_threshold as f64)?;
        check_setting("adaptive_absolute", a.absolute_threshold as f64)?;
        check_setting("min_element_size", a.min_element_size as f64)?;
        check_setting("max_subdivisions", a.max_level as f64)?;
        check_setting("element_size", self.discontinuity.element_size as f64)?;
        check_setting("patch_size", self.discontinuity.patch_size as f64)?;
        check_setting("min_element_size", self.discontinuity.min_element_size as f64)
    }
}

impl Default for MeshSettings {
    /// The scene file's defaults.
    fn default() -> Self {
        MeshSettings::uniform(0.05, 0.25)
    }
}

/// Index of an element in [`Mesh::elements`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ElementId(pub u32);

/// Index of a patch in [`Mesh::patches`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PatchId(pub u32);

/// Index of a vertex in [`Mesh::vertices`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VertexId(pub u32);

/// A receiver: a planar triangle or convex quad with one radiosity value.
#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    /// Corner vertices, anticlockwise about `normal`; `corners[3]` is unused for triangles.
    pub corners: [VertexId; 4],
    pub corner_count: u8,
    pub center: Vec3,
    pub normal: Vec3,
    /// m².
    pub area: f32,
    pub patch: PatchId,
    pub surface: SurfaceId,
    pub reflectance: Rgb,
    /// Radiant exitance, W/m².
    pub emission: Rgb,
    /// Subdivision level: 0 for the start mesh, +1 per adaptive split.
    pub level: u8,
}

impl Element {
    /// The corner vertex ids in order.
    pub fn corner_ids(&self) -> &[VertexId] {
        &self.corners[..self.corner_count as usize]
    }
}

/// A shooter: a planar triangle or convex quad covering a contiguous run of elements.
#[derive(Clone, Debug, PartialEq)]
pub struct Patch {
    /// Corner positions, anticlockwise about `normal`.
    pub polygon: Vec<Vec3>,
    pub center: Vec3,
    pub normal: Vec3,
    /// m².
    pub area: f32,
    pub surface: SurfaceId,
    pub elements: Range<u32>,
    pub reflectance: Rgb,
    pub emission: Rgb,
}

/// Patches and elements of a whole scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    pub vertices: Vec<Vec3>,
    pub elements: Vec<Element>,
    pub patches: Vec<Patch>,
    /// Elements around each vertex: `vertex_elements[vertex_element_start[v]..vertex_element_start[v + 1]]`.
    pub vertex_element_start: Vec<u32>,
    pub vertex_elements: Vec<ElementId>,
    /// Per element, the vertex in the middle of each edge (corner k to k + 1) where a finer
    /// neighbour has one: the display includes it, so the displayed mesh has no T-vertices.
    /// Empty when no element has any (uniform meshes).
    pub hanging: Vec<[Option<VertexId>; 4]>,
}

impl Mesh {
    /// The corner positions of an element.
    pub fn element_polygon(&self, e: &Element) -> ElementPolygon {
        let mut p = [Vec3::ZERO; 4];
        for (k, v) in e.corner_ids().iter().enumerate() {
            p[k] = self.vertices[v.0 as usize];
        }
        ElementPolygon {
            corners: p,
            count: e.corner_count,
        }
    }

    /// The elements sharing a vertex.
    pub fn elements_around(&self, v: VertexId) -> &[ElementId] {
        let s = self.vertex_element_start[v.0 as usize] as usize;
        let e = self.vertex_element_start[v.0 as usize + 1] as usize;
        &self.vertex_elements[s..e]
    }

    /// The element's display outline: its corners with any hanging edge midpoints between them.
    pub fn outline(&self, e: usize) -> Vec<VertexId> {
        let element = &self.elements[e];
        let ids = element.corner_ids();
        let mut out = Vec::with_capacity(8);
        for (k, v) in ids.iter().enumerate() {
            out.push(*v);
            if let Some(m) = self.hanging.get(e).and_then(|h| h[k]) {
                out.push(m);
            }
        }
        out
    }

    /// Average of per-element values around each vertex, weighted by the inverse square
    /// distance from the vertex to each element's centre (the Gouraud vertex values). On a
    /// uniform lattice every neighbour weighs the same; next to a coarser element, the finer
    /// neighbours (whose centres are closer) count more.
    pub fn vertex_average(&self, element_values: &[Rgb]) -> Vec<Rgb> {
        (0..self.vertices.len())
            .map(|v| {
                let p = self.vertices[v];
                let (mut sum, mut weight) = (Rgb::ZERO, 0.0f32);
                for e in self.elements_around(VertexId(v as u32)) {
                    let element = &self.elements[e.0 as usize];
                    let w = 1.0 / (element.center - p).length_squared().max(1e-20);
                    sum += element_values[e.0 as usize] * w;
                    weight += w;
                }
                if weight > 0.0 { sum / weight } else { Rgb::ZERO }
            })
            .collect()
    }

    /// Whether element `e` has hanging vertices on its edges.
    pub fn has_hanging(&self, e: usize) -> bool {
        self.hanging.get(e).is_some_and(|h| h.iter().any(Option::is_some))
    }

    /// Builds the vertex → element adjacency from the elements' outlines.
    pub(crate) fn build_adjacency(&mut self) {
        let n = self.vertices.len();
        let mut counts = vec![0u32; n + 1];
        let outlines: Vec<Vec<VertexId>> = (0..self.elements.len()).map(|e| self.outline(e)).collect();
        for outline in &outlines {
            for v in outline {
                counts[v.0 as usize + 1] += 1;
            }
        }
        for i in 0..n {
            counts[i + 1] += counts[i];
        }
        let mut fill = counts.clone();
        let mut adj = vec![ElementId(0); counts[n] as usize];
        for (i, outline) in outlines.iter().enumerate() {
            for v in outline {
                let slot = &mut fill[v.0 as usize];
                adj[*slot as usize] = ElementId(i as u32);
                *slot += 1;
            }
        }
        self.vertex_element_start = counts;
        self.vertex_elements = adj;
    }

    /// Bytes held by the mesh (for memory reports).
    pub fn heap_bytes(&self) -> usize {
        self.vertices.len() * std::mem::size_of::<Vec3>()
            + self.elements.len() * std::mem::size_of::<Element>()
            + self
                .patches
                .iter()
                .map(|p| std::mem::size_of::<Patch>() + p.polygon.len() * 12)
                .sum::<usize>()
            + self.vertex_element_start.len() * 4
            + self.vertex_elements.len() * 4
    }

    /// Checks the mesh's invariants: indices in range, positive areas, elements flat on their
    /// patch's plane and within it, each patch's elements partitioning it (areas add up),
    /// vertices used by only one surface, and the adjacency consistent.
    pub fn validate(&self) -> Result<(), String> {
        let nv = self.vertices.len() as u32;
        let mut covered = 0u32;
        let mut vertex_surface: Vec<Option<SurfaceId>> = vec![None; self.vertices.len()];
        for (pi, p) in self.patches.iter().enumerate() {
            if p.elements.start != covered {
                return Err(format!(
                    "patch {pi}: elements start at {} instead of {covered}",
                    p.elements.start
                ));
            }
            covered = p.elements.end;
            let mut sum = 0.0f64;
            let size = p.area.sqrt();
            for ei in p.elements.clone() {
                let e = self
                    .elements
                    .get(ei as usize)
                    .ok_or_else(|| format!("patch {pi}: element {ei} out of range"))?;
                if e.patch.0 as usize != pi || e.surface != p.surface {
                    return Err(format!("element {ei}: patch/surface do not match patch {pi}"));
                }
                if e.area.is_nan() || e.area <= 0.0 {
                    return Err(format!("element {ei}: area {} is not positive", e.area));
                }
                if !(3..=4).contains(&e.corner_count) {
                    return Err(format!("element {ei}: {} corners", e.corner_count));
                }
                for v in e.corner_ids() {
                    if v.0 >= nv {
                        return Err(format!("element {ei}: vertex {} out of range", v.0));
                    }
                    let pos = self.vertices[v.0 as usize];
                    if (pos - p.center).dot(p.normal).abs() > 1e-4 * size + 1e-6 {
                        return Err(format!("element {ei}: vertex {} off the patch plane", v.0));
                    }
                    match vertex_surface[v.0 as usize] {
                        None => vertex_surface[v.0 as usize] = Some(e.surface),
                        Some(s) if s != e.surface => {
                            return Err(format!("vertex {} shared by surfaces {} and {}", v.0, s.0, e.surface.0));
                        }
                        _ => {}
                    }
                }
                let poly = self.element_polygon(e);
                let a = crate::geometry::area(poly.as_slice());
                if (a - e.area).abs() > 1e-3 * e.area {
                    return Err(format!("element {ei}: stored area {} but polygon area {a}", e.area));
                }
                if crate::geometry::normal(poly.as_slice()).is_none_or(|n| n.dot(p.normal) < 0.999) {
                    return Err(format!("element {ei}: normal disagrees with its patch"));
                }
                sum += e.area as f64;
            }
            if (sum - p.area as f64).abs() > 1e-3 * p.area as f64 {
                return Err(format!("patch {pi}: elements cover {sum} m² of {} m²", p.area));
            }
        }
        if covered as usize != self.elements.len() {
            return Err(format!("patches cover {covered} of {} elements", self.elements.len()));
        }
        if self.vertex_element_start.len() != self.vertices.len() + 1 {
            return Err("adjacency not built".into());
        }
        for v in 0..self.vertices.len() {
            for e in self.elements_around(VertexId(v as u32)) {
                if !self.outline(e.0 as usize).contains(&VertexId(v as u32)) {
                    return Err(format!("adjacency lists element {} at vertex {v} it lacks", e.0));
                }
            }
        }
        self.validate_no_t_vertices()
    }

    /// Brute force: no vertex used by a surface's elements lies inside an element edge of that
    /// surface unless the element's outline includes it or a copy at its position (no
    /// T-vertices in the display).
    pub fn validate_no_t_vertices(&self) -> Result<(), String> {
        let mut by_surface: std::collections::HashMap<SurfaceId, Vec<u32>> = std::collections::HashMap::new();
        for e in &self.elements {
            let list = by_surface.entry(e.surface).or_default();
            list.extend(e.corner_ids().iter().map(|v| v.0));
        }
        for list in by_surface.values_mut() {
            list.sort_unstable();
            list.dedup();
        }
        for (i, e) in self.elements.iter().enumerate() {
            let outline = self.outline(i);
            let ids = e.corner_ids();
            for k in 0..ids.len() {
                let (a, b) = (
                    self.vertices[ids[k].0 as usize],
                    self.vertices[ids[(k + 1) % ids.len()].0 as usize],
                );
                let len = (b - a).length();
                for &v in &by_surface[&e.surface] {
                    let p = self.vertices[v as usize];
                    let t = (p - a).dot(b - a) / (len * len);
                    if t <= 1e-4 || t >= 1.0 - 1e-4 {
                        continue;
                    }
                    let off = (a + (b - a) * t - p).length();
                    // The outline may hold this vertex or its copy at the same position (each
                    // side of a value discontinuity has its own vertices).
                    if off < 1e-5 * len && !outline.iter().any(|o| o.0 == v || self.vertices[o.0 as usize] == p) {
                        return Err(format!("element {i}: T-vertex {v} on edge {k} not in its outline"));
                    }
                }
            }
        }
        Ok(())
    }
}

/// An element's corners by value (no allocation).
#[derive(Clone, Copy, Debug)]
pub struct ElementPolygon {
    pub corners: [Vec3; 4],
    pub count: u8,
}

impl ElementPolygon {
    pub fn as_slice(&self) -> &[Vec3] {
        &self.corners[..self.count as usize]
    }
}

impl AsRef<[Vec3]> for ElementPolygon {
    fn as_ref(&self) -> &[Vec3] {
        self.as_slice()
    }
}
