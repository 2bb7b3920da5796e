//! Gouraud vertex values with the direct light evaluated at the vertex and the rest averaged:
//! the split of the lecture's "radiosity for indirect light, direct light re-traced", made at the
//! mesh vertices instead of at every pixel.
//!
//! Direct irradiance H_d(x) = Σ_lights I·cosθ/r²·V + Σ_emitting patches E_p·F(x → p) (the
//! [`Source`] kernel of the ray-cast engine, with shaft culling) is evaluated at every vertex
//! and at every element's centre. The element's indirect radiosity B_e − E_e − ρ_e·H_d(e) is
//! smooth, so averaging it to the vertices ([`Mesh::vertex_average`]) is accurate; the direct
//! part is steep next to shadows and contacts, where averaging elements that all lie on one
//! side of a vertex biases it. A vertex then shows
//!
//! B(v) = E(v) + ρ(v)·H_d(v) + average of the elements' indirect radiosity,
//!
//! and costs one point-to-polygon factor per emitting patch, against one per patch for a full
//! gather ([`super::vertex_gather`]). A vertex covered by a surface pressed against its own (the
//! floor under a mug's bottom, kept as a corner of an element straddling the contact line) sees
//! nothing itself: it gathers just outside the nearest edge of that surface, and one enclosed by
//! back faces takes the average of its elements' direct light.

use glam::Vec3;
use rayon::prelude::*;

use super::Solution;
use super::vertex_gather::{GatherPoint, gather_point};
use crate::color::Rgb;
use crate::enums::VertexRadiosity;
use crate::form_factor::point_light;
use crate::form_factor::ray_cast::{Source, Visibility, pair_rng, strata_for};
use crate::geometry;
use crate::mesh::{Mesh, VertexId, hidden};
use crate::prepared::PreparedScene;
use crate::ray::shaft::Shaft;

/// Settings of the direct-light gather.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VertexDirectSettings {
    /// Shadow rays per (point, emitting patch) pair, rounded to a square; adaptive (a quarter
    /// first) and skipped where the shaft is clear.
    pub rays: u32,
    pub seed: u64,
}

impl Default for VertexDirectSettings {
    fn default() -> Self {
        VertexDirectSettings { rays: 64, seed: 1 }
    }
}

/// Gathers (vertices and element centres, times emitting patches) up to which
/// [`VertexRadiosity::Auto`] evaluates the direct light at the vertices: about a second on a
/// laptop; a scene with thousands of emitting patches and 10⁵ elements would take minutes.
pub const AUTO_DIRECT_GATHERS: u64 = 1_000_000;

/// The vertex values `vertex_radiosity` stands for on `mesh`: [`VertexRadiosity::Auto`] becomes
/// `Direct` up to [`AUTO_DIRECT_GATHERS`] and `Average` beyond; the others stay.
pub fn resolve(vertex_radiosity: VertexRadiosity, mesh: &Mesh) -> VertexRadiosity {
    let emitting = mesh.patches.iter().filter(|p| p.emission.max_element() > 0.0).count() as u64;
    let points = (mesh.vertices.len() + mesh.elements.len()) as u64;
    match vertex_radiosity {
        VertexRadiosity::Auto if points * emitting <= AUTO_DIRECT_GATHERS => VertexRadiosity::Direct,
        VertexRadiosity::Auto => VertexRadiosity::Average,
        other => other,
    }
}

/// The default settings with `seed`.
pub fn settings_for(seed: u64) -> VertexDirectSettings {
    VertexDirectSettings {
        seed,
        ..Default::default()
    }
}

/// Direct irradiance at the vertices and element centres of a mesh, W/m².
#[derive(Clone, Debug, PartialEq)]
pub struct DirectLight {
    /// At each vertex of [`Mesh::vertices`] (zero for vertices no element uses).
    pub vertices: Vec<Rgb>,
    /// At each element's centre.
    pub elements: Vec<Rgb>,
    /// Shadow rays cast.
    pub rays: u64,
}

impl DirectLight {
    /// Checks one finite, non-negative value per vertex and per element.
    pub fn validate(&self, mesh: &Mesh) -> Result<(), String> {
        if self.vertices.len() != mesh.vertices.len() || self.elements.len() != mesh.elements.len() {
            return Err(format!(
                "{} vertex and {} element values for {} vertices and {} elements",
                self.vertices.len(),
                self.elements.len(),
                mesh.vertices.len(),
                mesh.elements.len()
            ));
        }
        match self
            .vertices
            .iter()
            .chain(&self.elements)
            .position(|h| !h.is_finite() || h.min_element() < 0.0)
        {
            Some(i) => Err(format!("value {i} is not finite and non-negative")),
            None => Ok(()),
        }
    }
}

/// Evaluates the direct irradiance at every vertex (at its [`gather_point`]) and element centre.
pub fn gather_direct(scene: &PreparedScene, mesh: &Mesh, settings: &VertexDirectSettings) -> DirectLight {
    let gatherer = DirectGatherer::new(scene, mesh, settings);
    let facing = hidden::facing_pairs(
        scene,
        hidden::HiddenSettings::default().contact_tolerance * scene.scale(),
    );
    // Where each vertex gathers: `None` for vertices no element uses, `Some(None)` for enclosed
    // ones.
    let points: Vec<Option<Option<GatherPoint>>> = (0..mesh.vertices.len())
        .into_par_iter()
        .with_min_len(64)
        .map(|v| gather_point(mesh, VertexId(v as u32)).map(|at| open_point(scene, &facing, &at)))
        .collect();
    // (point, normal, surface, generator key) of each gather.
    type Item = (Vec3, Vec3, crate::prepared::SurfaceId, u64);
    let gathered = |items: &[Item]| -> Vec<(Rgb, u64)> {
        items
            .par_iter()
            .with_min_len(16)
            .map_init(Scratch::default, |scratch, &(point, normal, surface, key)| {
                gatherer.at(point, normal, surface, key, scratch)
            })
            .collect()
    };
    let vertex_count = mesh.vertices.len() as u64;
    let centres: Vec<Item> = (mesh.elements.iter().zip(vertex_count..))
        .map(|(e, key)| (e.center, e.normal, e.surface, key))
        .collect();
    let at_elements = gathered(&centres);
    let elements: Vec<Rgb> = at_elements.iter().map(|r| r.0).collect();
    let open: Vec<Item> = (points.iter().zip(0..))
        .filter_map(|(at, v)| at.flatten().map(|at| (at.point, at.normal, at.surface, v)))
        .collect();
    let at_open = gathered(&open);
    // Enclosed vertices take the average of their elements' direct light; unused ones zero.
    let averaged = mesh.vertex_average(&elements);
    let mut vertices: Vec<Rgb> = (points.iter().zip(averaged))
        .map(|(at, h)| if matches!(at, Some(None)) { h } else { Rgb::ZERO })
        .collect();
    for (item, r) in open.iter().zip(&at_open) {
        vertices[item.3 as usize] = r.0;
    }
    DirectLight {
        vertices,
        elements,
        rays: at_elements.iter().chain(&at_open).map(|r| r.1).sum(),
    }
}

/// The values Gouraud display interpolates: E(v) + ρ(v)·H_d(v) + the average of the elements'
/// indirect radiosity, plus ρ(v)·ambient with `ambient`; never negative.
pub fn display_values(mesh: &Mesh, solution: &Solution, direct: &DirectLight, ambient: bool) -> Vec<Rgb> {
    let indirect: Vec<Rgb> = mesh
        .elements
        .iter()
        .enumerate()
        .map(|(i, e)| solution.radiosity[i] - e.emission - e.reflectance * direct.elements[i])
        .collect();
    let averaged = mesh.vertex_average(&indirect);
    (0..mesh.vertices.len())
        .map(|v| match mesh.elements_around(VertexId(v as u32)).first() {
            Some(e) => {
                let e = &mesh.elements[e.0 as usize];
                let mut b = e.emission + e.reflectance * direct.vertices[v] + averaged[v];
                if ambient {
                    b += e.reflectance * solution.ambient;
                }
                b.max(Rgb::ZERO)
            }
            None => Rgb::ZERO,
        })
        .collect()
}

/// Where vertex `at` gathers: at its own point when nothing covers it; just outside the contact
/// line where a surface pressed against its own (coplanar, facing the other way) covers it, so
/// that the part of a straddling element in the open runs from the contact line's value; `None`
/// under back faces (an open-bottomed block), where no open point is known.
fn open_point(scene: &PreparedScene, facing: &[Vec<u32>], at: &GatherPoint) -> Option<GatherPoint> {
    let covers = &facing[at.surface.0 as usize];
    // The first cover holding `p`, with the nearest point of its outline.
    let covering = |p: Vec3| {
        covers.iter().find_map(|&c| {
            let polygon = &scene.surfaces[c as usize].vertices;
            let (inside, edge) = geometry::inside_and_nearest_edge_point(polygon, p);
            inside.then_some((polygon, edge))
        })
    };
    let Some((polygon, edge_point)) = covering(at.point) else {
        return (!hidden::enclosed(scene, at.point, at.normal, 16)).then_some(*at);
    };
    let outward = match (edge_point - at.point).normalize_or_zero() {
        // On the contact line already: away from the cover's centre.
        Vec3::ZERO => (edge_point - geometry::centroid(polygon)).normalize_or_zero(),
        outward => outward,
    };
    let moved = edge_point + outward * (1e-4 * scene.scale());
    covering(moved).is_none().then_some(GatherPoint { point: moved, ..*at })
}

/// Per-thread storage.
#[derive(Default)]
struct Scratch {
    polygon: Vec<Vec3>,
    shaft: Shaft,
}

/// The emitting patches, the point lights and the kernel.
struct DirectGatherer<'a> {
    scene: &'a PreparedScene,
    mesh: &'a Mesh,
    emitters: Vec<usize>,
    source: Source<'a>,
    seed: u64,
}

impl<'a> DirectGatherer<'a> {
    fn new(scene: &'a PreparedScene, mesh: &'a Mesh, settings: &VertexDirectSettings) -> Self {
        DirectGatherer {
            scene,
            mesh,
            emitters: (0..mesh.patches.len())
                .filter(|&p| mesh.patches[p].emission.max_element() > 0.0)
                .collect(),
            source: Source {
                caster: scene.caster.as_ref(),
                strata: strata_for(settings.rays),
                epsilon: scene.ray_offset(),
                adaptive: true,
            },
            seed: settings.seed,
        }
    }

    /// H_d at `point` on `surface` (unit normal `normal`) and the rays cast.
    fn at(
        &self,
        point: Vec3,
        normal: Vec3,
        surface: crate::prepared::SurfaceId,
        key: u64,
        scratch: &mut Scratch,
    ) -> (Rgb, u64) {
        let scene = self.scene;
        let epsilon = self.source.epsilon;
        let mut rays = scene.lights.len() as u64;
        let mut h: Rgb = scene
            .lights
            .iter()
            .map(|l| point_light::irradiance(l, point, normal, scene.caster.as_ref(), epsilon))
            .sum();
        let origin = point + normal * epsilon;
        let blockers = scene.blockers();
        for &p in &self.emitters {
            let patch = &self.mesh.patches[p];
            if patch.surface == surface {
                continue;
            }
            let shaft = &mut scratch.shaft;
            let visibility = || {
                shaft.pyramid(origin, normal, &patch.polygon, patch.normal, 0.1 * epsilon);
                Visibility::choose(blockers.is_clear(shaft), true)
            };
            let mut rng = pair_rng(self.seed, 9, key, p as u64);
            let (f, r, _) = self.source.factor(
                point,
                normal,
                &patch.polygon,
                patch.normal,
                visibility,
                &mut rng,
                &mut scratch.polygon,
            );
            h += patch.emission * f;
            rays += r;
        }
        (h, rays)
    }
}

#[cfg(test)]
mod tests;
