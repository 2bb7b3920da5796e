//! The scene's openings: for each element the fraction of its cosine-weighted hemisphere that
//! sees no surface, and for each point/spot light the fraction of its power sent toward no
//! surface, both by casting rays. Light leaving that way escapes whatever the form factors say,
//! so the energy report can tell it from the form factors' discretisation error.

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg32;
use rayon::prelude::*;

use crate::color::Rgb;
use crate::geometry;
use crate::mesh::Mesh;
use crate::prepared::PreparedScene;

/// Rays cast for all elements together, at most (each element gets between 4 and 64).
pub const ELEMENT_RAY_BUDGET: usize = 4 << 20;

/// Directions cast from each point/spot light (a 64 × 64 stratified sphere).
pub const LIGHT_RAYS: usize = 64 * 64;

/// Open fractions of a scene's elements and lights, each in [0, 1].
#[derive(Clone, Debug, PartialEq)]
pub struct Openings {
    /// Per element: the cosine-weighted share of its hemisphere whose rays hit nothing.
    pub elements: Vec<f32>,
    /// Per light of [`PreparedScene::lights`]: the share of its power whose rays hit nothing.
    pub lights: Vec<f32>,
    /// Σ power·open / Σ power over the lights, per channel: the lights' escaping share.
    pub light_share: Rgb,
}

impl Openings {
    /// Casts stratified rays (deterministic: seeded by element index) from points spread over
    /// each element and from each light.
    pub fn of(scene: &PreparedScene, mesh: &Mesh) -> Self {
        let n = mesh.elements.len().max(1);
        let side = ((ELEMENT_RAY_BUDGET / n) as f64).sqrt().floor().clamp(2.0, 8.0) as usize;
        let reach = 2.0 * scene.scale();
        let offset = scene.ray_offset();
        let elements = mesh
            .elements
            .par_iter()
            .enumerate()
            .map(|(i, e)| {
                let polygon = mesh.element_polygon(e);
                let corners = polygon.as_slice();
                let mut rng = Pcg32::seed_from_u64(0x09e7_1495 ^ i as u64);
                let mut open = 0usize;
                for a in 0..side {
                    for b in 0..side {
                        // Directions stratified on (a, b); positions on (b, a) so that each row
                        // of directions is spread over the element.
                        let (u1, u2) = cell(a, b, side, &mut rng);
                        let (pu, pv) = cell(b, (a + b) % side, side, &mut rng);
                        let p = geometry::sample_cell(corners, pu, pv);
                        let d = geometry::cosine_hemisphere(e.normal, u1, u2);
                        if !scene.caster.occluded(p + e.normal * offset, d, reach) {
                            open += 1;
                        }
                    }
                }
                open as f32 / (side * side) as f32
            })
            .collect();
        let lights = scene
            .lights
            .iter()
            .map(|light| {
                let mut rng = Pcg32::seed_from_u64(0x1167_7e5c);
                let side = (LIGHT_RAYS as f64).sqrt() as usize;
                let (mut total, mut open) = (0.0f64, 0.0f64);
                for a in 0..side {
                    for b in 0..side {
                        // Uniform on the sphere: z = 1 − 2u, φ = 2πv; weighted by the profile.
                        let (u, v) = cell(a, b, side, &mut rng);
                        let z = 1.0 - 2.0 * u;
                        let r = (1.0 - z * z).max(0.0).sqrt();
                        let phi = std::f32::consts::TAU * v;
                        let d = Vec3::new(r * phi.cos(), z, r * phi.sin());
                        let w = light.profile(d) as f64;
                        if w == 0.0 {
                            continue;
                        }
                        total += w;
                        if !scene.caster.occluded(light.position, d, reach) {
                            open += w;
                        }
                    }
                }
                if total > 0.0 { (open / total) as f32 } else { 0.0 }
            })
            .collect::<Vec<f32>>();
        let (mut sent, mut total) = (Rgb::ZERO, Rgb::ZERO);
        for (light, open) in scene.lights.iter().zip(&lights) {
            sent += light.power * *open;
            total += light.power;
        }
        let light_share = Rgb::from_array(std::array::from_fn(|c| {
            if total[c] > 0.0 { sent[c] / total[c] } else { 0.0 }
        }));
        Openings {
            elements,
            lights,
            light_share,
        }
    }
}

/// A jittered point of cell (a, b) of a `side` × `side` grid over the unit square.
fn cell(a: usize, b: usize, side: usize, rng: &mut Pcg32) -> (f32, f32) {
    let s = side as f32;
    (
        ((a as f32 + rng.random::<f32>()) / s).min(1.0 - f32::EPSILON),
        ((b as f32 + rng.random::<f32>()) / s).min(1.0 - f32::EPSILON),
    )
}
