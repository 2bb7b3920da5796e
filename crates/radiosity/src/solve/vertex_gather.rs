//! Radiosity at the mesh vertices by point gathering (Wallace, Elmquist & Haines 1989, "A ray
//! tracing algorithm for progressive radiosity"; Lischinski, Tampieri & Greenberg 1992 evaluate
//! the radiosity at the mesh nodes the same way). After a solve, each vertex v gathers
//!
//! B(v) = E(v) + ρ(v) · [Σ_lights I·cosθ/r² · V + Σ_sources B_s · F(v → s)],
//!
//! with F the exact unoccluded point-to-polygon factor times shadow-ray visibility (the
//! [`Source`] kernel of the ray-cast engine) and the point/spot lights of
//! [`point_light`]. The sources are the solution's patches,
//! except that a patch near the vertex (closer than `near_factor` × its diameter) is replaced
//! by its elements: there a patch's one mean radiosity would misstate the variation the vertex
//! sees (the wall next to a floor corner), while far away it is as good and much cheaper.
//!
//! Unlike averaging element values to the vertices ([`Mesh::vertex_average`]), the value is
//! evaluated at the vertex itself, so it is not biased at surface borders and contact corners
//! where the elements around a vertex all lie on one side of it.

use glam::Vec3;
use rayon::prelude::*;

use super::Solution;
use crate::color::Rgb;
use crate::form_factor::point_light;
use crate::form_factor::ray_cast::{Source, pair_rng};
use crate::mesh::quadratic::QuadraticNodes;
use crate::mesh::{Mesh, VertexId};
use crate::prepared::PreparedScene;

/// Settings of vertex gathering.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VertexGatherSettings {
    /// Shadow rays per (vertex, non-emitting source) pair, rounded to a square.
    pub rays: u32,
    /// Shadow rays per (vertex, emitting source) pair, rounded to a square: direct light
    /// makes the penumbrae, so it gets more.
    pub emitter_rays: u32,
    /// Shadow rays per (vertex, element of a near non-emitting patch) pair: each element is a
    /// small share of what the vertex gathers and their noise averages out over many.
    pub element_rays: u32,
    /// A patch whose centre is closer to the vertex than this many patch diameters is
    /// gathered element by element.
    pub near_factor: f32,
    /// Seed of the shadow-ray jitter; each (vertex, source) pair has its own generator.
    pub seed: u64,
}

impl Default for VertexGatherSettings {
    fn default() -> Self {
        VertexGatherSettings {
            rays: 16,
            emitter_rays: 64,
            element_rays: 4,
            near_factor: 1.0,
            seed: 1,
        }
    }
}

/// Gathered radiosity per mesh vertex.
#[derive(Clone, Debug, PartialEq)]
pub struct GatheredVertices {
    /// B at each vertex of [`Mesh::vertices`], W/m² (zero for vertices no element uses).
    pub radiosity: Vec<Rgb>,
    /// Shadow rays cast.
    pub rays: u64,
}

impl GatheredVertices {
    /// Checks one finite, non-negative value per vertex of `mesh`.
    pub fn validate(&self, mesh: &Mesh) -> Result<(), String> {
        if self.radiosity.len() != mesh.vertices.len() {
            return Err(format!(
                "{} vertex values for {} vertices",
                self.radiosity.len(),
                mesh.vertices.len()
            ));
        }
        match self
            .radiosity
            .iter()
            .position(|b| !b.is_finite() || b.min_element() < 0.0)
        {
            Some(v) => Err(format!(
                "vertex {v}: radiosity {:?} is not finite and non-negative",
                self.radiosity[v]
            )),
            None => Ok(()),
        }
    }
}

/// A patch as a gathering source.
struct PatchSource {
    /// Area-weighted mean radiosity of its elements, W/m².
    radiosity: Rgb,
    /// Twice the largest centre-to-corner distance, m.
    diameter: f32,
    emits: bool,
}

/// Gathers the radiosity at every vertex of `mesh` from `solution` (without the ambient term).
pub fn gather(
    scene: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
    settings: &VertexGatherSettings,
) -> GatheredVertices {
    let gatherer = Gatherer::new(scene, mesh, solution, settings);
    let results: Vec<(Rgb, u64)> = (0..mesh.vertices.len())
        .into_par_iter()
        .with_min_len(16)
        .map_init(Vec::new, |scratch, v| match gather_point(mesh, VertexId(v as u32)) {
            Some(at) => gatherer.at(&at, v as u64, scratch),
            None => (Rgb::ZERO, 0),
        })
        .collect();
    GatheredVertices {
        rays: results.iter().map(|r| r.1).sum(),
        radiosity: results.into_iter().map(|r| r.0).collect(),
    }
}

/// Gathers the radiosity at every node of the quadratic elements `nodes` over `mesh` (vertex
/// nodes exactly as [`gather`] does; the others on their own element's side). One value per
/// node, W/m², and the shadow rays cast.
pub fn gather_nodes(
    scene: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
    settings: &VertexGatherSettings,
    nodes: &QuadraticNodes,
) -> GatheredVertices {
    let gatherer = Gatherer::new(scene, mesh, solution, settings);
    let results: Vec<(Rgb, u64)> = (0..nodes.len())
        .into_par_iter()
        .with_min_len(16)
        .map_init(Vec::new, |scratch, n| {
            let at = match nodes.owner[n] {
                u32::MAX => gather_point(mesh, VertexId(n as u32)),
                e => Some(element_gather_point(mesh, e as usize, nodes.positions[n])),
            };
            match at {
                Some(at) => gatherer.at(&at, n as u64, scratch),
                None => (Rgb::ZERO, 0),
            }
        })
        .collect();
    GatheredVertices {
        rays: results.iter().map(|r| r.1).sum(),
        radiosity: results.into_iter().map(|r| r.0).collect(),
    }
}

/// The sources of one gather: the solution's patches (and their elements near a point), the
/// point lights, and the three ray budgets.
struct Gatherer<'a> {
    scene: &'a PreparedScene,
    mesh: &'a Mesh,
    solution: &'a Solution,
    settings: &'a VertexGatherSettings,
    patches: Vec<PatchSource>,
    indirect: Source<'a>,
    direct: Source<'a>,
    near: Source<'a>,
    epsilon: f32,
}

impl<'a> Gatherer<'a> {
    fn new(
        scene: &'a PreparedScene,
        mesh: &'a Mesh,
        solution: &'a Solution,
        settings: &'a VertexGatherSettings,
    ) -> Self {
        let strata = |rays: u32| (rays.max(1) as f32).sqrt().round().max(1.0) as u32;
        let epsilon = scene.ray_offset();
        let indirect = Source {
            caster: scene.caster.as_ref(),
            strata: strata(settings.rays),
            epsilon,
            adaptive: false,
        };
        let patches = mesh
            .patches
            .iter()
            .map(|p| {
                let (mut sum, mut area) = (Rgb::ZERO, 0.0f32);
                for e in p.elements.clone() {
                    let a = mesh.elements[e as usize].area;
                    sum += solution.radiosity[e as usize] * a;
                    area += a;
                }
                PatchSource {
                    radiosity: if area > 0.0 { sum / area } else { Rgb::ZERO },
                    diameter: 2.0 * p.polygon.iter().map(|c| (*c - p.center).length()).fold(0.0, f32::max),
                    emits: p.emission.max_element() > 0.0,
                }
            })
            .collect();
        Gatherer {
            scene,
            mesh,
            solution,
            settings,
            patches,
            direct: Source {
                strata: strata(settings.emitter_rays),
                ..indirect
            },
            near: Source {
                strata: strata(settings.element_rays),
                ..indirect
            },
            indirect,
            epsilon,
        }
    }

    /// B at one gathering point and the rays cast; `key` seeds its generators.
    fn at(&self, at: &GatherPoint, key: u64, scratch: &mut Vec<Vec3>) -> (Rgb, u64) {
        let (scene, mesh, settings) = (self.scene, self.mesh, self.settings);
        let mut rays = 0u64;
        let mut h: Rgb = scene
            .lights
            .iter()
            .map(|l| point_light::irradiance(l, at.point, at.normal, scene.caster.as_ref(), self.epsilon))
            .sum();
        rays += scene.lights.len() as u64;
        for (pi, (p, ps)) in mesh.patches.iter().zip(&self.patches).enumerate() {
            if p.surface == at.surface {
                continue; // a planar surface sends nothing to its own points
            }
            let source = if ps.emits { &self.direct } else { &self.indirect };
            if (p.center - at.point).length() >= settings.near_factor * ps.diameter {
                if ps.radiosity.max_element() <= 0.0 {
                    continue;
                }
                let mut rng = pair_rng(settings.seed, 7, key, pi as u64);
                let (f, r) = source.point_to_polygon(at.point, at.normal, &p.polygon, p.normal, &mut rng, scratch);
                h += ps.radiosity * f;
                rays += r;
                continue;
            }
            let source = if ps.emits { &self.direct } else { &self.near };
            for j in p.elements.clone() {
                let b = self.solution.radiosity[j as usize];
                if b.max_element() <= 0.0 {
                    continue;
                }
                let e = &mesh.elements[j as usize];
                let polygon = mesh.element_polygon(e);
                let mut rng = pair_rng(settings.seed, 8, key, j as u64);
                let (f, r) =
                    source.point_to_polygon(at.point, at.normal, polygon.as_slice(), e.normal, &mut rng, scratch);
                h += b * f;
                rays += r;
            }
        }
        (at.emission + at.reflectance * h, rays)
    }
}

/// The values Gouraud display interpolates: the gathered B per vertex, plus ρ(v)·ambient with
/// `ambient` (as [`Solution::display_radiosity`] adds to elements).
pub fn display_values(mesh: &Mesh, solution: &Solution, gathered: &GatheredVertices, ambient: bool) -> Vec<Rgb> {
    (0..mesh.vertices.len())
        .map(|v| {
            let b = gathered.radiosity[v];
            match (ambient, mesh.elements_around(VertexId(v as u32)).first()) {
                (true, Some(e)) => b + mesh.elements[e.0 as usize].reflectance * solution.ambient,
                _ => b,
            }
        })
        .collect()
}

/// [`display_values`] for the nodes of quadratic elements: the gathered B per node, plus
/// ρ·ambient (the node's element's ρ) with `ambient`.
pub fn node_display_values(
    mesh: &Mesh,
    solution: &Solution,
    gathered: &GatheredVertices,
    nodes: &QuadraticNodes,
    ambient: bool,
) -> Vec<Rgb> {
    let vertices = display_values(mesh, solution, gathered, ambient);
    (0..nodes.len())
        .map(|n| match (n < vertices.len(), nodes.owner[n]) {
            (true, _) => vertices[n],
            (false, e) if ambient => gathered.radiosity[n] + mesh.elements[e as usize].reflectance * solution.ambient,
            (false, _) => gathered.radiosity[n],
        })
        .collect()
}

/// Quadratic elements over `mesh` and their display values: the node layout, gathered at every
/// node with `settings` ([`gather_nodes`], [`node_display_values`]).
pub fn gather_quadratic(
    scene: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
    settings: &VertexGatherSettings,
    ambient: bool,
) -> (QuadraticNodes, Vec<Rgb>) {
    let nodes = QuadraticNodes::new(mesh);
    let gathered = gather_nodes(scene, mesh, solution, settings, &nodes);
    let values = node_display_values(mesh, solution, &gathered, &nodes, ambient);
    (nodes, values)
}

/// The default ray counts with `seed`.
pub fn settings_for(seed: u64) -> VertexGatherSettings {
    VertexGatherSettings {
        seed,
        ..Default::default()
    }
}

/// Where and with what material a vertex gathers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GatherPoint {
    /// The vertex moved a tiny step toward its elements (m): the side it belongs to.
    pub point: Vec3,
    pub normal: Vec3,
    pub surface: crate::prepared::SurfaceId,
    pub reflectance: Rgb,
    /// W/m².
    pub emission: Rgb,
}

/// Fraction of the way from a vertex to the mean centre of its elements that the gathering
/// point moves. Copies of a vertex along a contact line (one per side, same position) then
/// gather on their own side, and a vertex on a surface's border does not sit exactly on the
/// edge of the surface it meets (where the point-to-polygon factor is singular).
pub const INSET: f32 = 1e-3;

/// The gathering point of vertex `v`, or `None` when no element uses it.
pub fn gather_point(mesh: &Mesh, v: VertexId) -> Option<GatherPoint> {
    let around = mesh.elements_around(v);
    let first = &mesh.elements[around.first()?.0 as usize];
    let centre = around.iter().map(|e| mesh.elements[e.0 as usize].center).sum::<Vec3>() / around.len() as f32;
    let p = mesh.vertices[v.0 as usize];
    Some(GatherPoint {
        point: p + (centre - p) * INSET,
        normal: first.normal,
        surface: first.surface,
        reflectance: first.reflectance,
        emission: first.emission,
    })
}

/// The gathering point of a node at `point` of element `e`, moved a tiny step toward its centre.
pub fn element_gather_point(mesh: &Mesh, e: usize, point: Vec3) -> GatherPoint {
    let element = &mesh.elements[e];
    GatherPoint {
        point: point + (element.center - point) * INSET,
        normal: element.normal,
        surface: element.surface,
        reflectance: element.reflectance,
        emission: element.emission,
    }
}

#[cfg(test)]
mod tests;
