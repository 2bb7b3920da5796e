//! Ray queries against the prepared scene's surfaces, for the ray-traced passes.

use glam::Vec3;

use crate::prepared::{Material, PreparedScene, SurfaceId};

/// A ray's closest intersection with a surface.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceHit<'a> {
    pub point: Vec3,
    /// Distance along the ray, m.
    pub t: f32,
    /// The surface's geometric normal (its front side).
    pub normal: Vec3,
    /// Whether the ray arrived at the front side.
    pub front: bool,
    pub surface: SurfaceId,
    pub material: &'a Material,
}

impl SurfaceHit<'_> {
    /// The normal on the side the ray came from.
    pub fn facing_normal(&self) -> Vec3 {
        if self.front { self.normal } else { -self.normal }
    }
}

/// The closest surface hit along a ray, if any.
pub fn closest_surface<'a>(scene: &'a PreparedScene, origin: Vec3, direction: Vec3) -> Option<SurfaceHit<'a>> {
    let hit = scene.caster.closest_hit(origin, direction, f32::INFINITY)?;
    let surface = scene.triangle_surface[hit.triangle as usize];
    let s = &scene.surfaces[surface.0 as usize];
    Some(SurfaceHit {
        point: origin + direction * hit.t,
        t: hit.t,
        normal: s.normal,
        front: s.normal.dot(direction) < 0.0,
        surface,
        material: &scene.materials[s.material.0 as usize],
    })
}

/// Ray offset from surfaces for a scene, m: [`PreparedScene::ray_offset`].
pub fn epsilon(scene: &PreparedScene) -> f32 {
    scene.ray_offset()
}
