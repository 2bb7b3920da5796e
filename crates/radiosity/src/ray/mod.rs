//! Ray casting behind a small trait, so the acceleration structure can change.
//!
//! Backends: [`obvhs::ObvhsCaster`] (pure Rust, 8-wide compressed BVH), [`brute_force::BruteForce`]
//! (every triangle, the tests' reference) and, with the `embree` feature, Intel Embree 3, which
//! is then the default ([`RayBackend::DEFAULT`]).

pub mod brute_force;
#[cfg(feature = "embree")]
pub mod embree;
pub mod obvhs;
pub mod shaft;

use glam::Vec3;

/// A triangle in world space, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Triangle {
    pub a: Vec3,
    pub b: Vec3,
    pub c: Vec3,
}

/// The closest intersection along a ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) direction, m.
    pub t: f32,
    /// Index of the triangle in the list the caster was built from.
    pub triangle: u32,
    /// Barycentric coordinates of the hit: point = (1 − u − v)·a + u·b + v·c.
    pub u: f32,
    pub v: f32,
}

/// Occlusion and closest-hit queries. Directions are unit vectors; only hits with
/// `0 < t < t_max` count. Implementations are thread-safe.
pub trait RayCaster: Send + Sync {
    /// Whether anything lies between `origin` and `origin + t_max · direction`.
    fn occluded(&self, origin: Vec3, direction: Vec3, t_max: f32) -> bool;
    /// The closest hit before `t_max`, if any.
    fn closest_hit(&self, origin: Vec3, direction: Vec3, t_max: f32) -> Option<Hit>;
}

crate::enums::named_enum! {
    /// Which ray-casting backend to build.
    pub enum RayBackend {
        /// obvhs 8-wide compressed BVH (pure Rust).
        Obvhs => ("obvhs", "obvhs 8-wide compressed BVH (pure Rust; the default without the embree feature)"),
        /// Every triangle for every ray: the reference for tests.
        BruteForce => ("brute-force", "test every triangle (reference for tests; slow)"),
        /// Intel Embree 3 (cargo feature `embree`).
        Embree => ("embree", "Intel Embree 3 (needs the `embree` cargo feature and libembree; the default with it)"),
    }
}

impl RayBackend {
    /// The backend scenes get unless told otherwise: Embree where it is compiled in (the
    /// `embree` cargo feature, which links the system's `libembree3`), obvhs otherwise.
    pub const DEFAULT: RayBackend = if cfg!(feature = "embree") {
        RayBackend::Embree
    } else {
        RayBackend::Obvhs
    };
}

/// Errors building a ray caster.
#[derive(Debug, thiserror::Error)]
pub enum RayError {
    #[error("the {0} backend is not compiled in (build the radiosity crate with its `embree` feature)")]
    NotCompiled(RayBackend),
    #[error("ray backend failed: {0}")]
    Backend(String),
}

/// Builds a caster of the chosen backend over `triangles`.
pub fn build(backend: RayBackend, triangles: &[Triangle]) -> Result<Box<dyn RayCaster>, RayError> {
    match backend {
        RayBackend::Obvhs => Ok(Box::new(obvhs::ObvhsCaster::new(triangles))),
        RayBackend::BruteForce => Ok(Box::new(brute_force::BruteForce::new(triangles))),
        #[cfg(feature = "embree")]
        RayBackend::Embree => Ok(Box::new(embree::EmbreeCaster::new(triangles)?)),
        #[cfg(not(feature = "embree"))]
        RayBackend::Embree => Err(RayError::NotCompiled(RayBackend::Embree)),
    }
}

/// Möller–Trumbore ray–triangle intersection (Möller & Trumbore 1997): `(t, u, v)` for a hit
/// with `t_min < t < t_max`, from either side.
#[inline]
pub fn intersect_triangle(tri: &Triangle, origin: Vec3, direction: Vec3, t_max: f32) -> Option<(f32, f32, f32)> {
    let e1 = tri.b - tri.a;
    let e2 = tri.c - tri.a;
    let p = direction.cross(e2);
    let det = e1.dot(p);
    if det.abs() < 1e-20 {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - tri.a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = direction.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 0.0 && t < t_max).then_some((t, u, v))
}

#[cfg(test)]
mod tests;
