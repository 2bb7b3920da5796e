//! Every ray against every triangle: slow, obviously right, the reference for the BVH backends.

use glam::Vec3;

use super::{Hit, RayCaster, Triangle, intersect_triangle};

/// Brute-force caster.
pub struct BruteForce {
    triangles: Vec<Triangle>,
}

impl BruteForce {
    pub fn new(triangles: &[Triangle]) -> Self {
        BruteForce {
            triangles: triangles.to_vec(),
        }
    }
}

impl RayCaster for BruteForce {
    fn occluded(&self, origin: Vec3, direction: Vec3, t_max: f32) -> bool {
        self.triangles
            .iter()
            .any(|t| intersect_triangle(t, origin, direction, t_max).is_some())
    }

    fn closest_hit(&self, origin: Vec3, direction: Vec3, t_max: f32) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for (i, tri) in self.triangles.iter().enumerate() {
            let limit = best.map_or(t_max, |b| b.t);
            if let Some((t, u, v)) = intersect_triangle(tri, origin, direction, limit) {
                best = Some(Hit {
                    t,
                    triangle: i as u32,
                    u,
                    v,
                });
            }
        }
        best
    }
}
