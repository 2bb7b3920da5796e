//! Form-factor engines against closed forms: exact unoccluded values, a half-blocked source,
//! row sums of a closed box, reciprocity, and the BVH against brute-force visibility.

// Matrix code reads best with index loops.
#![allow(clippy::needless_range_loop)]

use glam::Vec3;

use super::ray_cast::{RayCastEngine, Source, pair_rng};
use super::*;
use crate::geometry;
use crate::mesh::ElementId;
use crate::ray::{RayBackend, Triangle, brute_force::BruteForce};
use crate::testing;

fn square(center: Vec3, half: f32, facing_down: bool) -> Vec<Vec3> {
    let mut s = vec![
        center + Vec3::new(-half, -half, 0.0),
        center + Vec3::new(half, -half, 0.0),
        center + Vec3::new(half, half, 0.0),
        center + Vec3::new(-half, half, 0.0),
    ];
    if facing_down {
        s.reverse();
    }
    s
}

fn triangles(polygon: &[Vec3]) -> Vec<Triangle> {
    (1..polygon.len() - 1)
        .map(|i| Triangle {
            a: polygon[0],
            b: polygon[i],
            c: polygon[i + 1],
        })
        .collect()
}

#[test]
fn unoccluded_ray_cast_equals_the_analytic_factor() {
    let source = square(Vec3::new(0.1, -0.2, 1.0), 0.5, true);
    let caster = BruteForce::new(&triangles(&source));
    let s = Source {
        caster: &caster,
        strata: 4,
        epsilon: 1e-5,
        adaptive: false,
    };
    let p = Vec3::new(0.3, 0.2, 0.0);
    let exact = analytic::point_to_polygon(p, Vec3::Z, &source, &mut Vec::new());
    let (f, rays) = s.point_to_polygon(
        p,
        Vec3::Z,
        &source,
        -Vec3::Z,
        &mut pair_rng(1, 0, 0, 0),
        &mut Vec::new(),
    );
    assert_eq!(rays, 16);
    // The source itself is never an occluder: every ray stops short of it.
    assert!((f - exact).abs() < 1e-6, "{f} vs {exact}");
}

#[test]
fn half_blocked_source_converges_to_the_visible_factor() {
    // Source: a unit square 1 m above the receiving point, facing down. Blocker: a plate just
    // under it hiding everything with x < 0 (seen from the off-axis point its shadow edge is a
    // line on the source; the visible part is the source clipped by the plane through the point
    // and the blocker's edge).
    let p = Vec3::new(0.2, 0.1, 0.0);
    let source = square(Vec3::new(0.0, 0.0, 1.0), 0.5, true);
    let blocker = vec![
        Vec3::new(-0.8, -0.8, 0.99),
        Vec3::new(0.0, -0.8, 0.99),
        Vec3::new(0.0, 0.8, 0.99),
        Vec3::new(-0.8, 0.8, 0.99),
    ];
    let caster = BruteForce::new(&triangles(&blocker));
    let edge_point = Vec3::new(0.0, 0.0, 0.99);
    let mut plane_normal = Vec3::Y.cross(edge_point - p).normalize();
    if plane_normal.x < 0.0 {
        plane_normal = -plane_normal;
    }
    let mut visible = Vec::new();
    geometry::clip_to_half_space(&source, p, plane_normal, &mut visible);
    let exact = analytic::point_to_polygon(p, Vec3::Z, &visible, &mut Vec::new());

    let mean_error = |strata: u32| {
        let s = Source {
            caster: &caster,
            strata,
            epsilon: 1e-5,
            adaptive: false,
        };
        let seeds = 20;
        (0..seeds)
            .map(|seed| {
                let (f, _) = s.point_to_polygon(
                    p,
                    Vec3::Z,
                    &source,
                    -Vec3::Z,
                    &mut pair_rng(seed, 0, 0, 0),
                    &mut Vec::new(),
                );
                (f - exact).abs() / exact
            })
            .sum::<f32>()
            / seeds as f32
    };
    let (coarse, fine) = (mean_error(2), mean_error(16));
    // Jittered k×k strata: only the ~k strata the shadow edge crosses are uncertain, so the
    // relative error is about 1/(2k^1.5): 18 % at k = 2, 0.8 % at k = 16 per estimate.
    assert!(fine < 0.01, "16×16 rays: mean relative error {fine}");
    assert!(fine < coarse / 4.0, "error falls with samples: {coarse} → {fine}");
}

#[test]
fn rows_of_a_closed_box_sum_to_one() {
    let scene = testing::prepare(&testing::furnace_box(1.0, 0.5, 1.0));
    let mesh = testing::mesh(&scene, 0.25, 0.5);
    let engine = RayCastEngine::new(
        &scene,
        &mesh,
        testing::solve_settings(
            crate::enums::Solver::Jacobi,
            crate::enums::FormFactorMethod::RayCast,
            1e-3,
        )
        .form_factors,
    );
    let mut row = vec![0.0; mesh.elements.len()];
    for i in 0..mesh.elements.len() {
        engine.element_row(ElementId(i as u32), &mut row);
        let sum: f32 = row.iter().sum();
        // Convex and unoccluded: the clipped polygons tile the hemisphere exactly; f32 error only.
        assert!((sum - 1.0).abs() < 1e-4, "row {i} sums to {sum}");
    }
}

#[test]
fn element_factors_are_reciprocal_for_separated_pairs() {
    let scene = testing::prepare(&testing::closed_room(0.5));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let settings = testing::solve_settings(
        crate::enums::Solver::Jacobi,
        crate::enums::FormFactorMethod::RayCast,
        1e-3,
    );
    let engine = RayCastEngine::new(&scene, &mesh, settings.form_factors);
    let n = mesh.elements.len();
    let rows: Vec<Vec<f32>> = (0..n)
        .map(|i| {
            let mut r = vec![0.0; n];
            engine.element_row(ElementId(i as u32), &mut r);
            r
        })
        .collect();
    let mut worst = 0.0f32;
    let mut checked = 0;
    for i in 0..n {
        for j in (i + 1)..n {
            let (ei, ej) = (&mesh.elements[i], &mesh.elements[j]);
            let d = (ei.center - ej.center).length();
            // Centre-point factors are exact to O((size/distance)²) where cosθ·cosθ'/r² varies
            // smoothly over both elements: at ≥ 5 element sizes and away from grazing angles
            // (cos > 0.3, where the kernel's relative variation stays below size/(d·cos)).
            let dir = (ej.center - ei.center) / d;
            if d < 0.5 || rows[i][j] == 0.0 || dir.dot(ei.normal) < 0.3 || -dir.dot(ej.normal) < 0.3 {
                continue;
            }
            let (a, b) = (ei.area * rows[i][j], ej.area * rows[j][i]);
            // Unoccluded pairs only: partial visibility adds sampling noise of its own.
            let unoccluded_ij = analytic::point_to_polygon(
                ei.center,
                ei.normal,
                mesh.element_polygon(ej).as_slice(),
                &mut Vec::new(),
            );
            let unoccluded_ji = analytic::point_to_polygon(
                ej.center,
                ej.normal,
                mesh.element_polygon(ei).as_slice(),
                &mut Vec::new(),
            );
            if (rows[i][j] - unoccluded_ij).abs() > 1e-6 || (rows[j][i] - unoccluded_ji).abs() > 1e-6 {
                continue;
            }
            worst = worst.max((a - b).abs() / a.max(b));
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked} pairs");
    // Relative variation of the kernel over an element ≈ size/(d·cos) ≤ 0.1/(0.5·0.3) ≈ 0.67
    // at first order, but it cancels between the two ends to second order: (0.67)²/… ≈ 5 %.
    assert!(worst < 0.05, "worst reciprocity error {worst}");
}

#[test]
fn bvh_visibility_matches_brute_force_visibility() {
    let desc = testing::closed_room(0.5);
    let fast = testing::prepare(&desc);
    let slow = crate::prepared::PreparedScene::with_backend(&desc, RayBackend::BruteForce).unwrap();
    let mesh = testing::mesh(&fast, 0.1, 0.2);
    let settings = testing::solve_settings(
        crate::enums::Solver::Progressive,
        crate::enums::FormFactorMethod::RayCast,
        1e-3,
    )
    .form_factors;
    let (a, b) = (
        RayCastEngine::new(&fast, &mesh, settings),
        RayCastEngine::new(&slow, &mesh, settings),
    );
    let n = mesh.elements.len();
    for p in (0..mesh.patches.len()).step_by(7) {
        let (mut ca, mut cb) = (vec![0.0; n], vec![0.0; n]);
        let ra = a.element_to_patch_column(crate::mesh::PatchId(p as u32), &mut ca);
        let rb = b.element_to_patch_column(crate::mesh::PatchId(p as u32), &mut cb);
        assert_eq!(ra, rb);
        // Same seeds, same rays: identical answers unless a ray grazes an edge.
        let differing = ca.iter().zip(&cb).filter(|(x, y)| (*x - *y).abs() > 1e-6).count();
        assert!(differing <= n / 1000, "patch {p}: {differing} factors differ");
    }
}

#[test]
fn adaptive_visibility_settles_unanimous_pairs_with_the_pilot() {
    let p = Vec3::new(0.2, 0.1, 0.0);
    let source = square(Vec3::new(0.0, 0.0, 1.0), 0.5, true);
    let exact = analytic::point_to_polygon(p, Vec3::Z, &source, &mut Vec::new());
    let estimate = |blocker: &[Vec3]| {
        let caster = BruteForce::new(&triangles(blocker));
        let s = Source {
            caster: &caster,
            strata: 4,
            epsilon: 1e-5,
            adaptive: true,
        };
        s.point_to_polygon(
            p,
            Vec3::Z,
            &source,
            -Vec3::Z,
            &mut pair_rng(3, 0, 0, 0),
            &mut Vec::new(),
        )
    };
    // Wholly visible (the only triangles are far behind the receiver): the pilot's 2 × 2 rays
    // all arrive, and the factor is the exact unoccluded one.
    let (f, rays) = estimate(&square(Vec3::new(0.0, 0.0, -5.0), 0.5, false));
    assert_eq!(rays, 4);
    assert!((f - exact).abs() < 1e-6, "{f} vs {exact}");
    // Wholly hidden behind a plate larger than the source's shadow: none arrives.
    let (f, rays) = estimate(&square(Vec3::new(0.0, 0.0, 0.5), 2.0, true));
    assert_eq!((f, rays), (0.0, 4));
    // Half hidden (everything with x < 0): the pilot disagrees and all 4 × 4 rays are cast.
    let half = [
        Vec3::new(-0.8, -0.8, 0.99),
        Vec3::new(0.0, -0.8, 0.99),
        Vec3::new(0.0, 0.8, 0.99),
        Vec3::new(-0.8, 0.8, 0.99),
    ];
    let (f, rays) = estimate(&half);
    assert_eq!(rays, 16);
    assert!(f > 0.2 * exact && f < 0.8 * exact, "{f} of {exact}");
}

#[test]
fn adaptive_visibility_matches_full_sampling_with_fewer_rays() {
    // The brute-force twin: every pair with 16 rays against the adaptive pilot, both measured
    // against 1024 rays per pair, over columns of a room with boxes (partial visibility).
    let scene = testing::prepare(&testing::closed_room(0.5));
    let mesh = testing::mesh(&scene, 0.1, 0.2);
    let base = testing::solve_settings(
        crate::enums::Solver::Progressive,
        crate::enums::FormFactorMethod::RayCast,
        1e-3,
    )
    .form_factors;
    let engine = |shadow_rays, adaptive_shadow_rays| {
        RayCastEngine::new(
            &scene,
            &mesh,
            FormFactorSettings {
                shadow_rays,
                adaptive_shadow_rays,
                ..base
            },
        )
    };
    let (reference, full, coarse, adaptive) = (
        engine(1024, false),
        engine(16, false),
        engine(4, false),
        engine(16, true),
    );
    let n = mesh.elements.len();
    let mut total = 0.0f64;
    // Area-weighted absolute error of 16 rays, 4 rays and the adaptive 4-then-16, and rays cast.
    let mut error = [0.0f64; 3];
    let mut rays = [0u64; 3];
    for p in (0..mesh.patches.len()).step_by(5) {
        let p = crate::mesh::PatchId(p as u32);
        let mut r = vec![0.0; n];
        reference.element_to_patch_column(p, &mut r);
        for (k, e) in [&full, &coarse, &adaptive].into_iter().enumerate() {
            let mut c = vec![0.0; n];
            rays[k] += e.element_to_patch_column(p, &mut c);
            for j in 0..n {
                let area = mesh.elements[j].area as f64;
                error[k] += (c[j] - r[j]).abs() as f64 * area;
                if k == 0 {
                    total += r[j] as f64 * area;
                }
            }
        }
    }
    let [full, coarse, adaptive] = error.map(|e| e / total);
    eprintln!(
        "error (rays): 16 {full:.5} ({}), 4 {coarse:.5} ({}), adaptive {adaptive:.5} ({})",
        rays[0], rays[1], rays[2]
    );
    assert!((rays[2] as f64) < 0.6 * rays[0] as f64, "{rays:?}");
    // Partly visible pairs get the same 4 × 4 stratification either way; the adaptive error
    // grows only by pairs whose pilot missed a blocker covering under a quarter of the source,
    // so it lies between the errors of 16 rays and of the pilot's 4 alone.
    assert!(adaptive < coarse, "adaptive {adaptive} vs 4 rays {coarse}");
    assert!(adaptive < 2.0 * full, "adaptive {adaptive} vs 16 rays {full}");
}

#[test]
fn shaft_culling_changes_no_factor_and_casts_fewer_rays() {
    // Brute-force twin: a clear shaft stands for rays that would all arrive, and every other pair
    // casts the same seeded rays, so columns and rows must agree exactly.
    let scene = testing::prepare(&crate::scene::builtin::builtin("cornell-box").unwrap());
    let mesh = testing::mesh(&scene, 0.1, 0.25);
    let base = testing::solve_settings(
        crate::enums::Solver::Progressive,
        crate::enums::FormFactorMethod::RayCast,
        1e-3,
    )
    .form_factors;
    let engine = |shaft_culling| RayCastEngine::new(&scene, &mesh, FormFactorSettings { shaft_culling, ..base });
    // Equal, but for grazing pairs: a receiver within about 1° of the source's plane (the Cornell
    // box's walls are slightly folded; a floor element sees a block's side edge-on). Their rays
    // meet the source's own surface short of the target, as rounding at a grazing angle moves
    // the hit by more than the ray offset, where the shaft rightly finds nothing in between.
    let grazing = |receiver: Vec3, source: &[Vec3], source_normal: Vec3| {
        let centre = geometry::centroid(source);
        (receiver - centre).dot(source_normal).abs() < 0.02 * (receiver - centre).length()
    };
    let (culled, plain) = (engine(true), engine(false));
    let n = mesh.elements.len();
    let (mut fewer, mut all) = (0u64, 0u64);
    let mut worst_grazing = 0.0f32;
    for p in 0..mesh.patches.len() {
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        fewer += culled.element_to_patch_column(crate::mesh::PatchId(p as u32), &mut a);
        all += plain.element_to_patch_column(crate::mesh::PatchId(p as u32), &mut b);
        let source = &mesh.patches[p];
        for (j, (x, y)) in a.iter().zip(&b).enumerate() {
            let graze = grazing(mesh.elements[j].center, &source.polygon, source.normal);
            assert!(
                x == y || graze,
                "column of patch {p}, element {j}: {x} with culling, {y} without"
            );
        }
    }
    for i in (0..n).step_by(17) {
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        culled.element_row(crate::mesh::ElementId(i as u32), &mut a);
        plain.element_row(crate::mesh::ElementId(i as u32), &mut b);
        for (j, (x, y)) in a.iter().zip(&b).enumerate() {
            let e = &mesh.elements[j];
            let graze = grazing(mesh.elements[i].center, mesh.element_polygon(e).as_slice(), e.normal);
            worst_grazing = worst_grazing.max((x - y).abs());
            assert!(
                x == y || graze,
                "row of element {i}, element {j}: {x} with culling, {y} without"
            );
        }
    }
    // Grazing pairs see their source edge-on: their factors are tiny, and so is what culling
    // changes.
    assert!(worst_grazing < 1e-4, "grazing pairs differ by up to {worst_grazing}");
    // Many pairs in a box with two blocks see each other whole.
    assert!(fewer * 4 < all * 3, "{fewer} rays with culling, {all} without");
}
