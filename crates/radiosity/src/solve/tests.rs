//! Solvers against closed forms (furnace, closed-box energy) and against a direct dense solve
//! of the very same system.

// Matrix code reads best with index loops.
#![allow(clippy::needless_range_loop)]

use nalgebra::{DMatrix, DVector};

use super::matrix::FormFactorMatrix;
use super::*;
use crate::enums::{FormFactorMethod, Solver};
use crate::form_factor::FormFactorEngine;
use crate::mesh::{ElementId, PatchId};
use crate::testing;

const SOLVERS: [Solver; 3] = [Solver::Progressive, Solver::Jacobi, Solver::GaussSeidel];

#[test]
fn furnace_gives_e_over_one_minus_rho_with_every_solver() {
    let (rho, e) = (0.6f32, 2.0f32);
    let scene = testing::prepare(&testing::furnace_box(1.0, rho, e));
    let mesh = testing::mesh(&scene, 0.2, 0.4);
    let expected = e / (1.0 - rho);
    for method in [FormFactorMethod::RayCast, FormFactorMethod::Hemicube] {
        for solver in SOLVERS {
            let s = testing::solve_settings(solver, method, 1e-6);
            let sol = solve(&scene, &mesh, &s, &Silent).unwrap();
            let (mean, worst) = testing::furnace_mean_and_worst(&mesh, &sol.radiosity, expected);
            // Power: hemicube delta factors are normalised to sum to 1 and ray-cast rows of a
            // convex box sum to 1, so no power is lost or made; 0.1 % covers f32 accumulation.
            assert!(
                (mean - expected).abs() / expected < 1e-3,
                "{solver:?} {method:?}: mean B {mean} vs {expected}"
            );
            // Per element: receiver-centred factors (ray-cast, every matrix row) tile each
            // receiver's hemisphere exactly, so B is uniform to 0.2 %. A shooting hemicube at a
            // patch centre gives F(p → j)·A_p/A_j, whose reciprocity error for elements next to
            // the shooter is of order one (Cohen et al. 1988 §5): allow 15 % there.
            let tolerance = if solver == Solver::Progressive && method == FormFactorMethod::Hemicube {
                0.15
            } else {
                2e-3
            };
            assert!(worst < tolerance, "{solver:?} {method:?}: worst element off by {worst}");
        }
    }
}

/// Serves progressive refinement's columns from an assembled element matrix, when every patch
/// is a single element: so all three solvers see the identical F.
struct MatrixEngine<'a> {
    f: &'a FormFactorMatrix,
    patch_element: Vec<usize>,
}

impl FormFactorEngine for MatrixEngine<'_> {
    fn element_to_patch_column(&self, p: PatchId, out: &mut [f32]) -> u64 {
        let k = self.patch_element[p.0 as usize];
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.f.row(j)[k];
        }
        0
    }
    fn element_row(&self, i: ElementId, out: &mut [f32]) -> u64 {
        out.copy_from_slice(self.f.row(i.0 as usize));
        0
    }
}

#[test]
fn iterative_solvers_agree_with_a_direct_dense_solve() {
    let scene = testing::prepare(&testing::closed_room(0.7));
    // Patch size = element size: each patch is one element.
    let mesh = testing::mesh(&scene, 0.25, 0.25);
    assert_eq!(mesh.patches.len(), mesh.elements.len());
    let settings = testing::solve_settings(Solver::Jacobi, FormFactorMethod::RayCast, 1e-7);
    let engine = crate::form_factor::engine(&scene, &mesh, settings.form_factors);
    let f = FormFactorMatrix::assemble(&mesh, engine.as_ref(), 1 << 30, &Silent).unwrap();
    let twin = MatrixEngine {
        f: &f,
        patch_element: mesh.patches.iter().map(|p| p.elements.start as usize).collect(),
    };
    let n = mesh.elements.len();

    // Direct LU solve of (I − ρF) B = E per channel, in f64.
    let mut direct = vec![Rgb::ZERO; n];
    for c in 0..3 {
        let a = DMatrix::from_fn(n, n, |i, j| {
            let rho = mesh.elements[i].reflectance[c] as f64;
            (if i == j { 1.0 } else { 0.0 }) - rho * f.row(i)[j] as f64
        });
        let e = DVector::from_fn(n, |i, _| mesh.elements[i].emission[c] as f64);
        let b = a.lu().solve(&e).expect("I − ρF is non-singular for ρ < 1");
        for i in 0..n {
            direct[i][c] = b[i] as f32;
        }
    }

    let none = Sources::none(n);
    let progressive = progressive::solve(&mesh, &twin, &none, &settings, &Silent);
    let jacobi = jacobi::solve(&mesh, &f, &none, &settings, &Silent);
    let gauss_seidel = gauss_seidel::solve(&mesh, &f, &none, &settings, &Silent);
    let max_b = direct.iter().map(|b| b.max_element()).fold(0.0, f32::max);
    for (name, sol) in [
        ("progressive", &progressive),
        ("jacobi", &jacobi),
        ("gauss-seidel", &gauss_seidel),
    ] {
        // Stopped at 1e-7 of the emitted power unshot; what remains can raise any element by
        // at most about that fraction of the brightest radiosity over (1 − ρ); 1e-4 relative to
        // the brightest element is far above that and far below any real disagreement.
        for i in 0..n {
            let d = (sol.radiosity[i] - direct[i]).abs().max_element();
            assert!(
                d < 1e-4 * max_b,
                "{name} element {i}: {} vs direct {}",
                sol.radiosity[i],
                direct[i]
            );
        }
    }
    assert!(
        gauss_seidel.stats.iterations < jacobi.stats.iterations,
        "Gauss–Seidel converges faster"
    );
}

#[test]
fn closed_room_radiates_emitted_power_over_one_minus_rho() {
    // In a closed scene of uniform ρ every emitted watt leaves surfaces 1 + ρ + ρ² + … times:
    // Σ B·A = Φ_e / (1 − ρ), whatever the geometry.
    let rho = 0.5;
    let scene = testing::prepare(&testing::closed_room(rho));
    let mesh = testing::mesh(&scene, 0.05, 0.2);
    let s = testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-4);
    let sol = solve(&scene, &mesh, &s, &Silent).unwrap();
    let balance = EnergyBalance::of(&scene, &mesh, &sol);
    let expected = balance.emitted / (1.0 - rho);
    let total = balance.radiated + balance.unshot / (1.0 - rho);
    let err = ((total - expected) / expected).abs().max_element();
    // Errors: centre-point form factors break reciprocity by O((element/distance)²) near the
    // room's edges, and 16 shadow rays per pair leave visibility noise of a few percent per
    // pair that largely averages out over thousands of pairs. 1 % bounds both at this mesh.
    assert!(err < 0.01, "radiated {total} vs Φ/(1 − ρ) = {expected} (err {err})");
    // And the budget closes: no ray leaves a closed room, so nothing escapes (a ray slipping
    // through a seam between two walls would count: 1e-4 allows a few of the ~10⁵ rays), and
    // the form-factor deficit is bounded by the same 1 % as the radiated power.
    assert!((balance.escaped / balance.emitted).max_element() < 1e-4, "{balance:?}");
    assert!(
        (balance.deficit / balance.emitted).abs().max_element() < 0.01,
        "{balance:?}"
    );
}

/// A 1 m square emitter (E = 1 W/m², ρ = 0) facing down `height` m above a 1 m square floor of
/// reflectance `rho`: nothing else, so all that leaves toward no surface escapes.
fn square_lamp_over_floor(height: f32, rho: f32) -> crate::scene::SceneDescription {
    use crate::scene::{MaterialDesc, Shape};
    let lamp = testing::object(
        "lamp",
        "lamp",
        Shape::Quad {
            corner: [-0.5, height, -0.5],
            edge_u: [1.0, 0.0, 0.0],
            edge_v: [0.0, 0.0, 1.0],
        },
    );
    testing::floor_scene(
        MaterialDesc::diffuse("floor", [rho; 3], [0.0; 3]),
        0.5,
        vec![MaterialDesc::diffuse("lamp", [0.0; 3], [1.0; 3])],
        vec![lamp],
        vec![],
    )
}

#[test]
fn open_scene_escapes_one_minus_the_analytic_form_factor() {
    // Two opposed unit squares a distance c apart, F from Howell's catalogue (C-11), the same
    // both ways. The lamp sends A·E; F of it reaches the floor, which sends ρ·F·A·E, all of
    // which either returns to the black lamp (F) or escapes (1 − F). Escaped: A·E·(1 − F)(1 + ρF).
    let (c, rho) = (0.5f32, 0.5f32);
    let f = testing::catalogue::parallel_rectangles(1.0, 1.0, c as f64) as f32;
    let expected = (1.0 - f) * (1.0 + rho * f);
    let scene = testing::prepare(&square_lamp_over_floor(c, rho));
    let mesh = testing::mesh(&scene, 0.05, 0.25);
    for method in [FormFactorMethod::RayCast, FormFactorMethod::Hemicube] {
        let s = testing::solve_settings(Solver::Progressive, method, 1e-6);
        let sol = solve(&scene, &mesh, &s, &Silent).unwrap();
        let b = EnergyBalance::of(&scene, &mesh, &sol);
        let escaped = b.escaped.x / b.emitted.x;
        let deficit = b.deficit.x / b.emitted.x;
        eprintln!("{method}: F {f}, escaped {escaped} vs (1 − F)(1 + ρF) = {expected}, deficit {deficit}");
        // The open fraction is estimated with 64 stratified rays on each of 800 elements
        // (statistical error ~0.1 % of the total), and the floor's radiosity comes from
        // centre-point form factors (midpoint-rule error ~0.1 % at 5 cm elements 0.5 m away):
        // 1 % of the emitted power is well above both and far below the escaped 70 %.
        assert!(
            (escaped - expected).abs() < 0.01,
            "{method}: escaped {escaped} vs {expected}"
        );
        // What is not absorbed, unshot or escaped is the form factors' own error, small here.
        assert!(deficit.abs() < 0.01, "{method}: deficit {deficit}");
    }
}

#[test]
fn matrix_too_large_is_refused_before_allocating() {
    let scene = testing::prepare(&testing::furnace_box(1.0, 0.5, 1.0));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let mut s = testing::solve_settings(Solver::Jacobi, FormFactorMethod::RayCast, 1e-3);
    s.matrix_memory_limit = 1000;
    let err = solve(&scene, &mesh, &s, &Silent).unwrap_err();
    let needed = (mesh.elements.len() as u64).pow(2) * 4;
    match err {
        crate::error::SolveError::MatrixTooLarge { needed_bytes, .. } => assert_eq!(needed_bytes, needed),
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn progressive_stops_when_cancelled_and_keeps_its_work() {
    struct AfterThree(std::sync::atomic::AtomicUsize);
    impl Progress for AfterThree {
        fn update(&self, i: usize, _: f32) {
            self.0.store(i, std::sync::atomic::Ordering::Relaxed);
        }
        fn cancelled(&self) -> bool {
            self.0.load(std::sync::atomic::Ordering::Relaxed) >= 3
        }
    }
    let scene = testing::prepare(&testing::closed_room(0.5));
    let mesh = testing::mesh(&scene, 0.1, 0.2);
    let s = testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-6);
    let sol = solve(&scene, &mesh, &s, &AfterThree(0.into())).unwrap();
    assert!(sol.stats.cancelled && sol.stats.iterations == 3);
    // Three shots have lit the room; unshot power has fallen from 100 %.
    assert!(sol.stats.unshot_fraction < 1.0);
    assert!(sol.radiosity.iter().filter(|b| b.max_element() > 0.0).count() > mesh.elements.len() / 2);
}

/// A 4 m square floor (ρ = 0.5) under a point light 1.5 m up, plus a small dim emitter far off
/// to the side facing away from the floor (so it adds nothing).
fn floor_under_point_light() -> crate::scene::SceneDescription {
    let floor = crate::scene::MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]);
    testing::floor_scene(
        floor,
        2.0,
        vec![],
        vec![],
        vec![testing::point_light([0.3, 1.5, -0.2], [40.0, 30.0, 20.0])],
    )
}

#[test]
fn point_light_first_shot_gives_i_cos_over_r_squared_with_every_solver() {
    let scene = testing::prepare(&floor_under_point_light());
    let mesh = testing::mesh(&scene, 0.25, 0.5);
    let light = &scene.lights[0];
    let intensity = light.power / (4.0 * std::f32::consts::PI);
    for solver in SOLVERS {
        let s = testing::solve_settings(solver, FormFactorMethod::RayCast, 1e-6);
        let sol = solve(&scene, &mesh, &s, &Silent).unwrap();
        for (i, e) in mesh.elements.iter().enumerate() {
            let d = light.position - e.center;
            let expected = intensity * (d.y / d.length()) / d.length_squared();
            // A lone plane does not see itself: all irradiance is direct, exact to f32.
            assert!((sol.irradiance[i] - expected).abs().max_element() < 1e-5 * expected.max_element());
            assert!((sol.direct_irradiance[i] - expected).abs().max_element() < 1e-5 * expected.max_element());
            assert!((sol.radiosity[i] - 0.5 * expected).abs().max_element() < 1e-5 * expected.max_element());
        }
        // Light escaping the open floor is accounted for as escaped, not lost: the light sends
        // Ω/4π of its power to the floor (Ω the floor's solid angle from it), the floor sees
        // nothing and sends all it reflects away: escaped = P·(1 − (1 − ρ)·Ω/4π).
        let b = EnergyBalance::of(&scene, &mesh, &sol);
        assert_eq!(b.emitted, light.power);
        let h = light.position.y as f64;
        let corner = |x: f64, z: f64| (x * z / (h * (h * h + x * x + z * z).sqrt())).atan();
        let (x0, x1) = (-2.0 - light.position.x as f64, 2.0 - light.position.x as f64);
        let (z0, z1) = (-2.0 - light.position.z as f64, 2.0 - light.position.z as f64);
        let omega = corner(x1, z1) - corner(x0, z1) - corner(x1, z0) + corner(x0, z0);
        let share = omega / (4.0 * std::f64::consts::PI);
        let expected = 1.0 - 0.5 * share;
        let escaped = (b.escaped.x / b.emitted.x) as f64;
        // 4096 stratified directions from the light put ~0.1 % noise on its open share, and the
        // floor's Σ H·A is a midpoint rule over 0.25 m elements 1.5 m from the light (~0.5 %
        // of the floor's share): 0.5 % of the power covers both.
        assert!(
            (escaped - expected).abs() < 5e-3,
            "{solver}: escaped {escaped} vs {expected}"
        );
    }
}

#[test]
fn direct_and_indirect_irradiance_split_agrees_between_solvers() {
    let scene = testing::prepare(&testing::closed_room(0.6));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let p = solve(
        &scene,
        &mesh,
        &testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-5),
        &Silent,
    )
    .unwrap();
    let g = solve(
        &scene,
        &mesh,
        &testing::solve_settings(Solver::GaussSeidel, FormFactorMethod::RayCast, 1e-5),
        &Silent,
    )
    .unwrap();
    let lamp = testing::closed_room(0.6).materials[1].emission[0];
    let mut worst = 0.0f32;
    for i in 0..mesh.elements.len() {
        // Direct light never exceeds the total, and indirect is what is left.
        assert!(p.direct_irradiance[i].x <= p.irradiance[i].x * (1.0 + 1e-5) + 1e-6);
        // Progressive gathers direct light from the lamp patch columns, Gauss–Seidel from the
        // element rows F·E: independent estimates of the same quantity. Their difference is
        // visibility sampling noise near the block's shadow edges; 2 % of the lamp's exitance
        // bounds it at 16 shadow rays per pair.
        worst = worst.max((p.direct_irradiance[i].x - g.direct_irradiance[i].x).abs() / lamp);
    }
    assert!(
        worst < 0.02,
        "direct irradiance differs by up to {worst} of the lamp exitance"
    );
}

#[test]
fn bounce_limited_sweeps_add_up_to_the_converged_solution() {
    let scene = testing::prepare(&testing::closed_room(0.5));
    let mesh = testing::mesh(&scene, 0.1, 0.1);
    let settings = testing::solve_settings(Solver::GaussSeidel, FormFactorMethod::RayCast, 1e-7);
    let engine = crate::form_factor::engine(&scene, &mesh, settings.form_factors);
    let f = FormFactorMatrix::assemble(&mesh, engine.as_ref(), 1 << 30, &Silent).unwrap();
    let none = Sources::none(mesh.elements.len());
    let converged = gauss_seidel::solve(&mesh, &f, &none, &settings, &Silent);
    // Zero bounces: only emitters.
    let b0 = jacobi::bounce_limited(&mesh, &f, &none, 0);
    for (b, e) in b0.iter().zip(&mesh.elements) {
        assert_eq!(*b, e.emission);
    }
    // One bounce: E + ρ·H_direct, where progressive refinement estimated H_direct independently
    // (from patch columns, not element rows); 2 % of the lamp's exitance covers the visibility noise.
    let b1 = jacobi::bounce_limited(&mesh, &f, &none, 1);
    let p = solve(
        &scene,
        &mesh,
        &testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-4),
        &Silent,
    )
    .unwrap();
    for (i, e) in mesh.elements.iter().enumerate() {
        let expected = e.emission + e.reflectance * p.direct_irradiance[i];
        assert!(
            (b1[i] - expected).abs().max_element() < 0.5 * 0.02 * 10.0,
            "element {i}"
        );
    }
    // Each further bounce adds ρ^k-decaying light; with ρ = 0.5, 40 bounces leave < 1e-12 of it.
    let all = jacobi::bounce_limited(&mesh, &f, &none, 40);
    let max_b = converged.radiosity.iter().map(|b| b.max_element()).fold(0.0, f32::max);
    for (a, c) in all.iter().zip(&converged.radiosity) {
        assert!((*a - *c).abs().max_element() < 1e-4 * max_b);
    }
}

#[test]
fn auto_solver_is_progressive_up_to_the_pair_budget_and_hierarchical_beyond() {
    use crate::solve::{AUTO_PROGRESSIVE_PAIRS, resolve_solver};
    let scene = testing::prepare(&crate::scene::builtin::builtin("cornell-box").unwrap());
    let mesh = testing::mesh(&scene, 0.05, 0.25);
    assert_eq!(resolve_solver(Solver::Auto, &mesh), Solver::Progressive);
    // Copies of one patch and element: only the counts matter. √(2·10⁷) ≈ 4472.1.
    let sized = |patches: usize, elements: usize| crate::mesh::Mesh {
        patches: vec![mesh.patches[0].clone(); patches],
        elements: vec![mesh.elements[0].clone(); elements],
        ..Default::default()
    };
    const { assert!(4472 * 4472 <= AUTO_PROGRESSIVE_PAIRS && 4473 * 4473 > AUTO_PROGRESSIVE_PAIRS) };
    assert_eq!(resolve_solver(Solver::Auto, &sized(4472, 4472)), Solver::Progressive);
    assert_eq!(resolve_solver(Solver::Auto, &sized(4473, 4473)), Solver::Hierarchical);
    for solver in [
        Solver::Progressive,
        Solver::Jacobi,
        Solver::GaussSeidel,
        Solver::Hierarchical,
    ] {
        assert_eq!(
            resolve_solver(solver, &sized(4473, 4473)),
            solver,
            "an explicit choice stays"
        );
    }
}
