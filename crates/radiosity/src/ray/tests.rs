//! Backends against the brute-force reference on random rays in a closed room with boxes.

use glam::Vec3;
use rand::{Rng, SeedableRng};

use super::*;

/// A closed room with two boxes inside: surfaces on the scene bounds, as in every real room.
pub(crate) fn room_triangles() -> Vec<Triangle> {
    let mut faces = crate::scene::primitives::box_faces(Vec3::ZERO, Vec3::new(4.0, 3.0, 5.0), true);
    faces.extend(crate::scene::primitives::box_faces(
        Vec3::new(0.5, 0.0, 0.5),
        Vec3::new(1.5, 1.0, 2.0),
        false,
    ));
    faces.extend(crate::scene::primitives::box_faces(
        Vec3::new(2.5, 0.0, 3.0),
        Vec3::new(3.2, 2.0, 3.6),
        false,
    ));
    faces
        .iter()
        .flat_map(|f| {
            (1..f.polygon.len() - 1).map(move |i| Triangle {
                a: f.polygon[0],
                b: f.polygon[i],
                c: f.polygon[i + 1],
            })
        })
        .collect()
}

pub(crate) fn check_against_brute_force(backend: RayBackend) {
    let tris = room_triangles();
    let reference = BruteForce::new(&tris);
    let caster = build(backend, &tris).unwrap();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
    let mut hits = 0;
    for _ in 0..5000 {
        let o = Vec3::new(
            rng.random_range(0.01..3.99),
            rng.random_range(0.01..2.99),
            rng.random_range(0.01..4.99),
        );
        let d = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize();
        let t_max = rng.random_range(0.1..6.0);
        let want = reference.closest_hit(o, d, t_max);
        let got = caster.closest_hit(o, d, t_max);
        assert_eq!(want.is_some(), got.is_some(), "{o} {d} {t_max}");
        if let (Some(w), Some(g)) = (want, got) {
            hits += 1;
            // The same hit distance to f32 rounding; the triangle may differ only at shared edges.
            assert!((w.t - g.t).abs() < 1e-4, "{w:?} {g:?}");
            if w.triangle != g.triangle {
                let p = o + d * w.t;
                let on_edge = [w.u, w.v, 1.0 - w.u - w.v].iter().any(|b| b.abs() < 1e-3);
                assert!(on_edge, "different triangles away from an edge at {p}");
            }
        }
        assert_eq!(reference.occluded(o, d, t_max), caster.occluded(o, d, t_max));
    }
    assert!(hits > 1000, "the test rays hit something ({hits})");
}

use brute_force::BruteForce;

#[test]
fn obvhs_agrees_with_brute_force() {
    check_against_brute_force(RayBackend::Obvhs);
}

#[cfg(feature = "embree")]
#[test]
fn embree_agrees_with_brute_force() {
    check_against_brute_force(RayBackend::Embree);
}

#[test]
fn moller_trumbore_barycentrics() {
    let tri = Triangle {
        a: Vec3::ZERO,
        b: Vec3::X,
        c: Vec3::Y,
    };
    let (t, u, v) = intersect_triangle(&tri, Vec3::new(0.25, 0.5, 1.0), -Vec3::Z, 10.0).unwrap();
    assert!((t - 1.0).abs() < 1e-6 && (u - 0.25).abs() < 1e-6 && (v - 0.5).abs() < 1e-6);
    assert!(intersect_triangle(&tri, Vec3::new(0.25, 0.5, 1.0), -Vec3::Z, 0.5).is_none());
}

#[test]
fn axis_aligned_rays_with_negative_zero_components_hit() {
    // A regression: obvhs's slab test misreads −0.0 direction components.
    let tris = room_triangles();
    let reference = BruteForce::new(&tris);
    let caster = build(RayBackend::Obvhs, &tris).unwrap();
    for d in [
        Vec3::new(-0.0, 1.0, -0.0),
        Vec3::new(0.0, -1.0, -0.0),
        Vec3::new(-0.0, -0.0, 1.0),
        Vec3::new(1.0, -0.0, 0.0),
    ] {
        let o = Vec3::new(2.1, 1.7, 2.3);
        let want = reference.closest_hit(o, d, 100.0).map(|h| h.t);
        let got = caster.closest_hit(o, d, 100.0).map(|h| h.t);
        assert!(want.is_some() && got.is_some(), "{d}: {want:?} vs {got:?}");
        assert!((want.unwrap() - got.unwrap()).abs() < 1e-5);
        assert!(caster.occluded(o, d, 100.0));
    }
}
