//! Point and spot lights as sources: the irradiance I(ω)·cos θ / r² they deliver to a receiving
//! point, with one shadow ray (a point source casts sharp shadows). The point-source analogue of
//! a form factor: a point light's first shot in the radiosity solve.

use glam::Vec3;
use rayon::prelude::*;

use crate::color::Rgb;
use crate::mesh::Mesh;
use crate::prepared::{PointLight, PreparedScene};
use crate::ray::RayCaster;

/// Irradiance at `x` (unit normal `n`) from one light, W/m², with visibility.
pub fn irradiance(light: &PointLight, x: Vec3, n: Vec3, caster: &dyn RayCaster, epsilon: f32) -> Rgb {
    let d = light.position - x;
    let r2 = d.length_squared();
    let r = r2.sqrt();
    let cos = d.dot(n) / r;
    if cos <= 0.0 || r <= 2.0 * epsilon {
        return Rgb::ZERO;
    }
    let origin = x + n * epsilon;
    let to = light.position - origin;
    let dist = to.length();
    if caster.occluded(origin, to / dist, dist - epsilon) {
        return Rgb::ZERO;
    }
    light.intensity_toward(-d / r) * (cos / r2)
}

/// Irradiance from every point/spot light at every element's centre, W/m².
pub fn element_irradiance(scene: &PreparedScene, mesh: &Mesh) -> Vec<Rgb> {
    if scene.lights.is_empty() {
        return vec![Rgb::ZERO; mesh.elements.len()];
    }
    let epsilon = scene.ray_offset();
    mesh.elements
        .par_iter()
        .map(|e| {
            scene
                .lights
                .iter()
                .map(|l| irradiance(l, e.center, e.normal, scene.caster.as_ref(), epsilon))
                .sum()
        })
        .collect()
}
