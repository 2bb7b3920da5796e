//! The default backend: obvhs's 8-wide compressed BVH (Ylitie, Karras & Laine 2017), built with
//! PLOC (Meister & Bittner 2018).
//!
//! obvhs's builder mis-sorts primitives that lie exactly on the scene bounds (every wall of a
//! closed room does), which cut traversal speed about five-fold in our measurements; padding each
//! triangle's box by 1e-4 of the scene's size avoids it and costs nothing measurable.

use std::time::Duration;

use glam::{Vec3, Vec3A};
use obvhs::{
    Boundable, BvhBuildParams,
    aabb::Aabb,
    cwbvh::{CwBvh, builder::build_cwbvh},
    ray::{Ray, RayHit},
    triangle::Triangle as ObTriangle,
};

use super::{Hit, RayCaster, Triangle};

/// A triangle with its bounding box padded, as the BVH builder's primitive.
struct Padded {
    tri: ObTriangle,
    pad: f32,
}

impl Boundable for Padded {
    fn aabb(&self) -> Aabb {
        let b = self.tri.aabb();
        Aabb::new(b.min - Vec3A::splat(self.pad), b.max + Vec3A::splat(self.pad))
    }
}

/// obvhs-backed caster. Triangles are stored in BVH order.
pub struct ObvhsCaster {
    bvh: CwBvh,
    /// Triangles in BVH leaf order.
    triangles: Vec<Triangle>,
    /// Original index of each triangle in `triangles`.
    original: Vec<u32>,
}

impl ObvhsCaster {
    pub fn new(triangles: &[Triangle]) -> Self {
        if triangles.is_empty() {
            return ObvhsCaster {
                bvh: CwBvh::default(),
                triangles: Vec::new(),
                original: Vec::new(),
            };
        }
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for t in triangles {
            for p in [t.a, t.b, t.c] {
                lo = lo.min(p);
                hi = hi.max(p);
            }
        }
        let pad = 1e-4 * (hi - lo).max_element().max(1e-6);
        let prims: Vec<Padded> = triangles
            .iter()
            .map(|t| Padded {
                tri: ObTriangle {
                    v0: t.a.into(),
                    v1: t.b.into(),
                    v2: t.c.into(),
                },
                pad,
            })
            .collect();
        let bvh = build_cwbvh(&prims, BvhBuildParams::medium_build(), &mut Duration::default());
        let original = bvh.primitive_indices.clone();
        let ordered = original.iter().map(|&i| triangles[i as usize]).collect();
        ObvhsCaster {
            bvh,
            triangles: ordered,
            original,
        }
    }
}

impl RayCaster for ObvhsCaster {
    fn occluded(&self, origin: Vec3, direction: Vec3, t_max: f32) -> bool {
        if self.triangles.is_empty() {
            return false;
        }
        let ray = Ray::new(origin.into(), positive_zeros(direction).into(), 0.0, t_max);
        !self
            .bvh
            .ray_traverse_miss(ray, |ray, id| intersect(&self.triangles[id], ray))
    }

    fn closest_hit(&self, origin: Vec3, direction: Vec3, t_max: f32) -> Option<Hit> {
        if self.triangles.is_empty() {
            return None;
        }
        let ray = Ray::new(origin.into(), positive_zeros(direction).into(), 0.0, t_max);
        let mut hit = RayHit::none();
        if !self
            .bvh
            .ray_traverse(ray, &mut hit, |ray, id| intersect(&self.triangles[id], ray))
        {
            return None;
        }
        let id = hit.primitive_id as usize;
        // Barycentrics from our own intersector, consistent with the brute-force reference.
        let (_, u, v) = super::intersect_triangle(&self.triangles[id], origin, direction, f32::INFINITY)
            .unwrap_or((hit.t, 0.0, 0.0));
        Some(Hit {
            t: hit.t,
            triangle: self.original[id],
            u,
            v,
        })
    }
}

/// obvhs picks a slab's near side from `direction < 0` but inverts `-0.0` to `-1/ε`, so a
/// component of negative zero makes every box miss (rays straight along an axis, e.g. `-n` for
/// an axis-aligned normal). Adding `+0.0` turns `-0.0` into `+0.0` and changes nothing else.
#[inline]
fn positive_zeros(direction: Vec3) -> Vec3 {
    direction + Vec3::ZERO
}

/// Distance to a hit in (tmin, tmax), or infinity: the form obvhs's traversal expects.
#[inline]
fn intersect(tri: &Triangle, ray: &Ray) -> f32 {
    match super::intersect_triangle(tri, ray.origin.into(), ray.direction.into(), ray.tmax) {
        Some((t, _, _)) if t > ray.tmin => t,
        _ => f32::INFINITY,
    }
}
