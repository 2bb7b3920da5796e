//! Shafts against brute force: every segment between the two sets lies inside; a shaft found
//! clear lets every shadow ray through (tested against every triangle); the BVH finds exactly the
//! candidates a scan of all polygons finds.

use glam::Vec3;
use rand::{Rng, SeedableRng};

use super::*;
use crate::ray::RayCaster;
use crate::ray::brute_force::BruteForce;
use crate::testing;

fn square(centre: Vec3, half: f32, facing_up: bool) -> Vec<Vec3> {
    let c = |x: f32, y: f32| centre + Vec3::new(x, y, 0.0);
    let ccw = vec![c(-half, -half), c(half, -half), c(half, half), c(-half, half)];
    if facing_up {
        ccw
    } else {
        ccw.into_iter().rev().collect()
    }
}

fn random_point_in(polygon: &[Vec3], rng: &mut impl Rng) -> Vec3 {
    crate::geometry::sample_cell(polygon, rng.random(), rng.random())
}

fn inside(shaft: &Shaft, p: Vec3, slack: f32) -> bool {
    (p - shaft.lo).min_element() >= -slack
        && (shaft.hi - p).min_element() >= -slack
        && shaft.planes.iter().all(|h| h.normal.dot(p) <= h.limit + slack)
}

#[test]
fn every_segment_between_the_sets_lies_inside_the_shaft() {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let mut shaft = Shaft::default();
    for trial in 0..200 {
        // A random quad and a random second set: a quad, or a point (the pyramid).
        let frame = |rng: &mut rand_pcg::Pcg64Mcg| {
            let n = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize();
            let (u, v) = crate::geometry::orthonormal_basis(n);
            let o = Vec3::new(
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
            );
            let (a, b) = (rng.random_range(0.1..1.0), rng.random_range(0.1..1.0));
            (vec![o, o + u * a, o + u * a + v * b, o + v * b], n)
        };
        let (a, na) = frame(&mut rng);
        let (b, nb) = frame(&mut rng);
        let apex = b[0];
        if trial % 2 == 0 {
            shaft.set(&a, na, &b, nb, 1e-6);
        } else {
            shaft.pyramid(apex, nb, &a, na, 1e-6);
        }
        assert!(!shaft.planes.is_empty());
        for _ in 0..200 {
            let p = random_point_in(&a, &mut rng);
            let q = if trial % 2 == 0 {
                random_point_in(&b, &mut rng)
            } else {
                apex
            };
            let x = p.lerp(q, rng.random());
            // f32 rounding of points a few metres out.
            assert!(inside(&shaft, x, 1e-5), "trial {trial}: {x} outside");
        }
    }
}

#[test]
fn the_shaft_between_facing_squares_is_their_hull() {
    // Two unit squares 1 m apart: the hull is the unit cube.
    let floor = square(Vec3::ZERO, 0.5, true);
    let ceiling = square(Vec3::Z, 0.5, false);
    let mut shaft = Shaft::default();
    shaft.set(&ceiling, -Vec3::Z, &floor, Vec3::Z, 1e-6);
    let blocker = |centre: Vec3, half: f32| {
        let b = square(centre, half, true);
        let (lo, hi) = bounds(&b);
        !shaft.excludes_box(lo, hi) && !shaft.excludes_polygon(&b, Vec3::Z)
    };
    assert!(blocker(Vec3::new(0.0, 0.0, 0.5), 0.1), "in the middle");
    assert!(
        blocker(Vec3::new(0.55, 0.0, 0.5), 0.1),
        "reaching 0.05 m in from the side"
    );
    assert!(!blocker(Vec3::new(0.65, 0.0, 0.5), 0.1), "0.05 m beside the hull");
    // A wall in a side face's plane, and the floor's own plane, touch but do not cross.
    let wall = vec![
        Vec3::new(0.5, -0.5, 0.0),
        Vec3::new(0.5, 0.5, 0.0),
        Vec3::new(0.5, 0.5, 1.0),
        Vec3::new(0.5, -0.5, 1.0),
    ];
    assert!(shaft.excludes_polygon(&wall, -Vec3::X));
    assert!(shaft.excludes_polygon(&square(Vec3::new(2.0, 0.0, 0.0), 2.0, true), Vec3::Z));
    // Sheared: the top square moved 1 m along x. A blocker under the middle of the slant is in,
    // one under the bottom square's far corner but above the slant is out.
    let moved = square(Vec3::new(1.0, 0.0, 1.0), 0.5, false);
    shaft.set(&moved, -Vec3::Z, &floor, Vec3::Z, 1e-6);
    let b = square(Vec3::new(0.5, 0.0, 0.5), 0.05, true);
    assert!(!shaft.excludes_polygon(&b, Vec3::Z));
    let b = square(Vec3::new(-0.4, 0.0, 0.8), 0.05, true);
    let (lo, hi) = bounds(&b);
    assert!(shaft.excludes_box(lo, hi) || shaft.excludes_polygon(&b, Vec3::Z));
}

/// The Cornell box's surfaces, mesh and a brute-force caster over its triangles.
fn cornell() -> (crate::prepared::PreparedScene, crate::mesh::Mesh, BruteForce) {
    let scene = testing::prepare(&crate::scene::builtin::builtin("cornell-box").unwrap());
    let mesh = testing::mesh(&scene, 0.1, 0.25);
    let caster = BruteForce::new(&scene.triangles);
    (scene, mesh, caster)
}

#[test]
fn a_clear_shaft_lets_every_shadow_ray_through() {
    let (scene, mesh, caster) = cornell();
    let blockers = scene.blockers();
    blockers.validate().unwrap();
    let eps = scene.ray_offset();
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(11);
    let mut shaft = Shaft::default();
    let (mut clear, mut pairs, mut blocked_when_not_clear) = (0, 0, 0);
    for (pi, source) in mesh.patches.iter().enumerate() {
        for e in mesh.elements.iter().step_by(5) {
            if e.patch.0 as usize == pi {
                continue;
            }
            let origin = e.center + e.normal * eps;
            // Pairs that face each other, as the engine casts rays for. Grazing ones (a source in
            // the receiver's plane) have no factor, and their rays meet the source's own
            // surface by rounding.
            let height = |a: &[Vec3], n: Vec3, p: Vec3| a.iter().map(|v| (*v - p).dot(n)).fold(f32::MIN, f32::max);
            if height(&source.polygon, e.normal, e.center) < 1e-3
                || height(&[e.center], source.normal, source.polygon[0]) < 1e-3
            {
                continue;
            }
            pairs += 1;
            shaft.pyramid(origin, e.normal, &source.polygon, source.normal, 0.1 * eps);
            let is_clear = blockers.is_clear(&shaft);
            let any_blocked = (0..32).any(|_| {
                let target = random_point_in(&source.polygon, &mut rng);
                let d = target - origin;
                let dist = d.length();
                // A ray that grazes a slightly folded wall can meet the source's own surface just
                // short of its target: that is the source, not a blocker.
                caster
                    .closest_hit(origin, d / dist, dist - eps)
                    .is_some_and(|hit| scene.triangle_surface[hit.triangle as usize] != source.surface)
            });
            if is_clear {
                clear += 1;
                assert!(
                    !any_blocked,
                    "patch {pi}, element at {}: clear shaft, blocked ray",
                    e.center
                );
            } else if any_blocked {
                blocked_when_not_clear += 1;
            }
        }
    }
    // The test bites: many pairs in a box with two blocks are clear, and many of the rest are
    // really blocked.
    assert!(clear * 3 > pairs, "{clear} clear of {pairs}");
    assert!(
        blocked_when_not_clear * 10 > pairs - clear,
        "{blocked_when_not_clear} of {}",
        pairs - clear
    );
}

#[test]
fn bvh_candidates_are_those_a_scan_of_every_polygon_finds() {
    let (scene, mesh, _) = cornell();
    let blockers = scene.blockers();
    let mut shaft = Shaft::default();
    let mut found = Vec::new();
    let mut nonempty = 0;
    for a in mesh.patches.iter().step_by(3) {
        for b in mesh.patches.iter().step_by(5) {
            shaft.set(&a.polygon, a.normal, &b.polygon, b.normal, 1e-6);
            found.clear();
            blockers.candidates(&shaft, &mut found);
            found.sort_unstable();
            let scan: Vec<u32> = (0..blockers.len() as u32)
                .filter(|&i| blockers.may_block(&shaft, i))
                .collect();
            assert_eq!(found, scan);
            assert_eq!(blockers.is_clear(&shaft), scan.is_empty());
            nonempty += !scan.is_empty() as usize;
        }
    }
    assert!(nonempty > 0);
}
