use std::sync::{Arc, Mutex};

use super::*;
use crate::enums::FormFactorMethod;
use crate::testing;

/// The closed room with coarse elements: small enough for the matrix solvers.
fn room() -> (SceneDescription, StageSettings) {
    let desc = testing::closed_room(0.5);
    let mut settings = StageSettings::from_file(&desc.settings);
    settings.mesh.set_sizes(0.25, 0.5);
    settings.solve.threshold = 1e-3;
    settings.solve.form_factors.shadow_rays = 4;
    (desc, settings)
}

#[test]
fn stepping_gives_the_one_call_solve_of_every_solver() {
    for solver in [
        Solver::Progressive,
        Solver::Jacobi,
        Solver::GaussSeidel,
        Solver::Hierarchical,
    ] {
        let (desc, mut settings) = room();
        settings.solve.solver = solver;
        let mut session = Session::new(desc.clone(), &settings).unwrap();
        assert_eq!(session.run().unwrap(), Status::Finished, "{solver}");
        // The brute-force twin: mesh (and cull the hidden faces, as the session does) and solve in
        // one call each, no session.
        let scene = testing::prepare(&desc);
        let (mesh, _) = crate::mesh::hidden::cull(
            &scene,
            uniform::mesh(&scene, settings.mesh.uniform),
            &Default::default(),
        );
        let direct = solve::solve(&scene, &mesh, &settings.solve, &solve::Silent).unwrap();
        let stepped = session.snapshot();
        assert_eq!(session.mesh(), &mesh, "{solver}");
        assert_eq!(stepped.solution.radiosity, direct.radiosity, "{solver}");
        assert_eq!(stepped.solution.unshot, direct.unshot, "{solver}");
        assert_eq!(stepped.solution.stats.iterations, direct.stats.iterations, "{solver}");
    }
}

#[test]
fn a_stop_and_a_cancel_lose_nothing() {
    let (desc, settings) = room();
    let mut whole = Session::new(desc.clone(), &settings).unwrap();
    whole.run().unwrap();
    let whole = whole.snapshot();

    let mut parts = Session::new(desc, &settings).unwrap();
    let cancel = parts.cancel_token();
    cancel.cancel();
    assert_eq!(parts.run().unwrap(), Status::Cancelled);
    assert_eq!(parts.snapshot().iteration, 0, "a cancelled session shoots nothing");
    cancel.reset();
    for _ in 0..5 {
        assert_eq!(parts.step().unwrap(), Status::Running);
    }
    let early = parts.snapshot();
    assert_eq!(early.iteration, 5);
    assert!(early.unshot_fraction > whole.unshot_fraction);
    assert_eq!(
        parts.run_for(Duration::ZERO).unwrap(),
        Status::Running,
        "one step per call at least"
    );
    assert_eq!(parts.run().unwrap(), Status::Finished);
    let rest = parts.snapshot();
    assert_eq!(rest.solution.radiosity, whole.solution.radiosity);
    assert_eq!(rest.iteration, whole.iteration);
    assert_eq!(
        parts.step().unwrap(),
        Status::Finished,
        "a finished session stays finished"
    );
}

#[test]
fn events_arrive_in_order() {
    let (desc, mut settings) = room();
    settings.mesh.meshing = Meshing::Adaptive;
    settings.mesh.adaptive.max_rounds = 2;
    settings.mesh.adaptive.max_level = 2;
    let mut session = Session::new(desc, &settings).unwrap();
    let seen: Arc<Mutex<Vec<String>>> = Arc::default();
    let log = seen.clone();
    let iterations = Arc::new(Mutex::new(Vec::new()));
    let its = iterations.clone();
    session.on_event(move |e| {
        let kind = format!("{e:?}");
        log.lock()
            .unwrap()
            .push(kind.split([' ', '{']).next().unwrap_or("").to_string());
        if let Event::Iteration { iteration, .. } = e {
            its.lock().unwrap().push(*iteration);
        }
    });
    session.run().unwrap();
    let seen = seen.lock().unwrap();
    assert_eq!(seen.first().map(String::as_str), Some("Meshed"));
    assert_eq!(seen.last().map(String::as_str), Some("Finished"));
    assert_eq!(seen.iter().filter(|k| *k == "Finished").count(), 1);
    assert!(seen.iter().any(|k| k == "Refined"), "{seen:?}");
    let its = iterations.lock().unwrap();
    assert!(
        its.windows(2).all(|w| w[1] == w[0] + 1),
        "iterations count up across rounds"
    );
    assert_eq!(*its.last().unwrap(), session.snapshot().iteration);
}

#[test]
fn the_ambient_term_shows_an_early_furnace_at_its_final_brightness() {
    // In a closed box of uniform ρ every element's factors sum to 1, so after any number of
    // shots Σ(B + ρ·ambient)·A = E·A / (1 − ρ) exactly (Cohen et al. 1988, §4).
    let (e, rho) = (1.0f32, 0.6f32);
    let desc = testing::furnace_box(1.0, rho, e);
    let mut settings = StageSettings::from_file(&desc.settings);
    settings.mesh.set_sizes(0.25, 0.25);
    settings.solve.form_factors.method = FormFactorMethod::RayCast;
    let mut session = Session::new(desc, &settings).unwrap();
    for _ in 0..5 {
        session.step().unwrap();
    }
    let snap = session.snapshot();
    let mesh = session.mesh();
    let area: f32 = mesh.elements.iter().map(|el| el.area).sum();
    let mean = |ambient: bool| {
        (0..mesh.elements.len())
            .map(|i| snap.solution.display_radiosity(mesh, i, ambient).x * mesh.elements[i].area)
            .sum::<f32>()
            / area
    };
    let exact = e / (1.0 - rho);
    // 1 %: the ray-cast factors of an element sum to 1 within a few tenths of a percent.
    assert!((mean(true) - exact).abs() < 0.01 * exact, "{} vs {exact}", mean(true));
    assert!(
        mean(false) < 0.9 * exact,
        "five shots are far from converged: {}",
        mean(false)
    );
    // Vertex values average the displayed elements around them.
    let shown: Vec<f32> = (0..mesh.elements.len())
        .map(|i| snap.solution.display_radiosity(mesh, i, true).x)
        .collect();
    let (lo, hi) = shown
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
    assert_eq!(snap.vertex_radiosity.len(), mesh.vertices.len());
    assert!(
        snap.vertex_radiosity
            .iter()
            .all(|v| v.x >= lo - 1e-4 && v.x <= hi + 1e-4)
    );
}

#[test]
fn a_saved_session_comes_back_finished_with_its_solution() {
    let (desc, settings) = room();
    let mut session = Session::new(desc, &settings).unwrap();
    session.run().unwrap();
    let path = std::env::temp_dir().join(format!("radiosity-session-{}.radsol", std::process::id()));
    session.save(&path).unwrap();
    let saved = crate::export::solution::read(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    let mut back = Session::from_saved(saved, RayBackend::Obvhs).unwrap();
    assert_eq!(back.step().unwrap(), Status::Finished);
    assert_eq!(back.mesh(), session.mesh());
    assert_eq!(
        back.snapshot().solution.radiosity,
        session.snapshot().solution.radiosity
    );
    assert_eq!(
        back.settings().mesh.uniform,
        settings.mesh.uniform,
        "the saved scene says how it was meshed"
    );
}

#[test]
fn file_defaults_are_the_stage_defaults_and_write_back_inverts_from_file() {
    let file = crate::scene::Settings::default();
    assert_eq!(StageSettings::from_file(&file), StageSettings::default());
    let mut changed = crate::scene::Settings {
        element_size: 0.07,
        meshing: Meshing::DiscontinuityAdaptive,
        solver: Solver::GaussSeidel,
        shadow_rays: 9,
        hierarchical_final_gather: false,
        shading: crate::enums::Shading::Flat,
        ..file
    };
    let stages = StageSettings::from_file(&changed);
    let mut back = crate::scene::Settings::default();
    pipeline::write_stage_settings(&mut back, &stages);
    assert_eq!(StageSettings::from_file(&back), stages);
    changed.patch_size = 0.3;
    assert_ne!(StageSettings::from_file(&changed), stages);
}

#[test]
fn bad_settings_are_refused_before_meshing() {
    let (desc, mut settings) = room();
    settings.mesh.set_sizes(0.0, 0.5);
    let err = Session::new(desc.clone(), &settings).err().expect("refused");
    assert!(err.to_string().contains("element_size"), "{err}");
    let (_, mut settings) = room();
    settings.solve.form_factors.shadow_rays = 0;
    let err = Session::new(desc, &settings).err().expect("refused");
    assert!(err.to_string().contains("shadow_rays"), "{err}");
}

#[test]
fn a_checkpoint_resumes_to_the_uninterrupted_solution_bit_for_bit() {
    // Progressive and matrix solvers are deterministic for a seed (form-factor columns and rows
    // come from per-pair random streams), so a resumed solve must end bit for bit where an
    // uninterrupted one does; the hierarchical one starts over with the same seed.
    for (solver, steps) in [
        (Solver::Progressive, 7),
        (Solver::Jacobi, 2),
        (Solver::GaussSeidel, 2),
        (Solver::Hierarchical, 0),
    ] {
        let (desc, mut settings) = room();
        settings.solve.solver = solver;
        let mut whole = Session::new(desc.clone(), &settings).unwrap();
        whole.run().unwrap();
        let whole = whole.snapshot();

        let mut first = Session::new(desc, &settings).unwrap();
        for _ in 0..steps {
            assert_eq!(first.step().unwrap(), Status::Running, "{solver}");
        }
        let path = std::env::temp_dir().join(format!("radiosity-checkpoint-{solver}-{}.radsol", std::process::id()));
        first.save(&path).unwrap();
        let saved = crate::export::solution::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert!(
            saved.checkpoint.is_some(),
            "{solver}: an unfinished solve is saved as one"
        );
        let mut resumed = Session::resume(saved, RayBackend::Obvhs).unwrap();
        assert_eq!(resumed.snapshot().iteration, first.snapshot().iteration, "{solver}");
        assert_eq!(resumed.run().unwrap(), Status::Finished, "{solver}");
        let end = resumed.snapshot();
        assert_eq!(end.solution.radiosity, whole.solution.radiosity, "{solver}");
        assert_eq!(end.solution.unshot, whole.solution.unshot, "{solver}");
        assert_eq!(
            end.solution.direct_irradiance, whole.solution.direct_irradiance,
            "{solver}"
        );
        assert_eq!(end.iteration, whole.iteration, "{solver}");

        // Finished, it saves without a checkpoint and comes back finished.
        let path = std::env::temp_dir().join(format!("radiosity-finished-{solver}-{}.radsol", std::process::id()));
        resumed.save(&path).unwrap();
        let saved = crate::export::solution::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        assert!(saved.checkpoint.is_none(), "{solver}");
        assert_eq!(
            Session::resume(saved, RayBackend::Obvhs).unwrap().step().unwrap(),
            Status::Finished
        );
    }
}

#[test]
fn adaptive_checkpoints_are_refused_with_the_reason() {
    let (desc, mut settings) = room();
    settings.mesh.meshing = Meshing::Adaptive;
    let mut session = Session::new(desc, &settings).unwrap();
    session.step().unwrap();
    let path = std::env::temp_dir().join(format!("radiosity-adaptive-{}.radsol", std::process::id()));
    session.save(&path).unwrap();
    let saved = crate::export::solution::read(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    let err = Session::resume(saved, RayBackend::Obvhs).err().expect("refused");
    assert!(err.to_string().contains("adaptive meshing cannot be resumed"), "{err}");
}

/// Solves `desc` with `settings` from zero.
fn solved(desc: SceneDescription, settings: &StageSettings) -> Session {
    let mut s = Session::new(desc, settings).unwrap();
    assert_eq!(s.run().unwrap(), Status::Finished);
    s
}

#[test]
fn a_reflectance_change_goes_on_to_the_fresh_solve_of_the_new_scene() {
    // The independent twin: the scene with the new ρ solved from zero on the same mesh (the same
    // seeded form factors). Solved to 1e-6 of the emitted power unshot (residual for the matrix
    // solvers), the two differ by far less than the 1e-3 of the peak B asserted.
    for solver in [
        Solver::Progressive,
        Solver::Jacobi,
        Solver::GaussSeidel,
        Solver::Hierarchical,
    ] {
        for new_rho in [[0.7, 0.6, 0.55], [0.2, 0.3, 0.25]] {
            let (desc, mut settings) = room();
            settings.solve.solver = solver;
            settings.solve.threshold = 1e-6;
            let mut session = solved(desc.clone(), &settings);
            let before = session.iteration();
            let changed = session.set_reflectance("wall", new_rho).unwrap();
            let wall_elements = session
                .mesh()
                .elements
                .iter()
                .filter(|e| e.emission == Rgb::ZERO)
                .count();
            assert_eq!(changed, wall_elements, "{solver}: every wall element changes");
            assert_eq!(session.status(), Status::Running, "{solver}");
            assert_eq!(session.run().unwrap(), Status::Finished, "{solver}");
            if solver != Solver::Hierarchical {
                // (The hierarchical solver solves again as one step, by design.)
                assert!(
                    session.iteration() > before,
                    "{solver}: it goes on, it does not start over"
                );
            }
            assert_eq!(session.description().materials[0].reflectance, new_rho);

            let mut fresh_desc = desc.clone();
            fresh_desc.materials[0].reflectance = new_rho;
            let fresh = solved(fresh_desc, &settings);
            assert_eq!(session.mesh(), fresh.mesh(), "{solver}: the mesh carries the new ρ");
            let (a, b) = (session.solution(), fresh.solution());
            let peak = b.radiosity.iter().map(|c| c.max_element()).fold(0.0f32, f32::max);
            for (e, (x, y)) in a.radiosity.iter().zip(&b.radiosity).enumerate() {
                assert!(
                    (*x - *y).abs().max_element() <= 1e-3 * peak,
                    "{solver} ρ′ {new_rho:?}: element {e}: {x} vs fresh {y}"
                );
            }
        }
    }
}

#[test]
fn a_small_reflectance_change_needs_fewer_shots_than_a_new_solve() {
    // What going on from the current solution is for. A 5 % change of every wall's ρ leaves
    // about 5 % of the power unshot instead of all of it; the unshot power falls roughly
    // geometrically with the shots, so reaching the threshold t = 1e-3 takes about
    // ln(0.05/t)/ln(1/t) ≈ 0.57 of the shots from zero. At least a quarter fewer is asserted.
    let (desc, settings) = room();
    let mut session = solved(desc.clone(), &settings);
    let before = session.iteration();
    session.set_reflectance("wall", [0.525; 3]).unwrap();
    session.run().unwrap();
    let incremental = session.iteration() - before;
    let mut fresh_desc = desc;
    fresh_desc.materials[0].reflectance = [0.525; 3];
    let fresh = solved(fresh_desc, &settings).iteration();
    assert!(
        4 * incremental < 3 * fresh,
        "{incremental} shots after the change against {fresh} from zero"
    );
}

#[test]
fn a_furnace_follows_its_reflectance_up_and_down() {
    // The furnace's closed form B = E/(1 − ρ) after each change, the second one making the
    // unshot radiosity negative. The bounds are those of the solvers' furnace test on this mesh
    // (solve/tests.rs: ray-cast rows of a convex box sum to 1; 0.1 % for the mean, 0.2 % per
    // element).
    let desc = testing::furnace_box(1.0, 0.5, 1.0);
    let mut settings = StageSettings::from_file(&desc.settings);
    settings.mesh.set_sizes(0.2, 0.4);
    settings.solve.threshold = 1e-6;
    let mut session = solved(desc, &settings);
    for rho in [0.8f32, 0.2] {
        session.set_reflectance("furnace", [rho; 3]).unwrap();
        session.run().unwrap();
        let expected = 1.0 / (1.0 - rho);
        let (mean, worst) = testing::furnace_mean_and_worst(session.mesh(), &session.solution().radiosity, expected);
        assert!(
            (mean - expected).abs() < 1e-3 * expected,
            "ρ {rho}: mean {mean} vs {expected}"
        );
        assert!(worst < 2e-3, "ρ {rho}: worst element off by {worst}");
    }
}

#[test]
fn a_bad_reflectance_change_is_refused_and_changes_nothing() {
    let (desc, settings) = room();
    let mut session = solved(desc, &settings);
    let before = session.solution().into_owned();
    let e = session.set_reflectance("wall", [1.2, 0.5, 0.5]).unwrap_err();
    assert!(
        matches!(e.invalid_kind(), Some(Invalid::ReflectanceOutOfRange { .. })),
        "{e}"
    );
    assert!(e.to_string().contains("material[0].reflectance"), "{e}");
    let e = session.set_reflectance("marble", [0.5; 3]).unwrap_err();
    assert!(e.to_string().contains("wall, lamp"), "{e}");
    assert_eq!(session.status(), Status::Finished);
    assert_eq!(session.solution().radiosity, before.radiosity);
    assert_eq!(session.description().materials[0].reflectance, [0.5; 3]);
}

#[test]
fn a_loaded_solution_goes_on_after_a_reflectance_change() {
    // A .radsol has no solver state: the session goes on by progressive refinement from the
    // saved B and H, to the fresh solve's answer (tolerance as in the first test).
    let (desc, mut settings) = room();
    settings.solve.threshold = 1e-6;
    let session = solved(desc.clone(), &settings);
    let saved = crate::export::solution::decode(&session.encode().unwrap()).unwrap();
    let mut loaded = Session::from_saved(saved, RayBackend::Obvhs).unwrap();
    loaded.set_reflectance("wall", [0.6; 3]).unwrap();
    assert_eq!(loaded.run().unwrap(), Status::Finished);
    let mut fresh_desc = desc;
    fresh_desc.materials[0].reflectance = [0.6; 3];
    let fresh = solved(fresh_desc, &settings);
    let (a, b) = (loaded.solution(), fresh.solution());
    let peak = b.radiosity.iter().map(|c| c.max_element()).fold(0.0f32, f32::max);
    for (x, y) in a.radiosity.iter().zip(&b.radiosity) {
        assert!((*x - *y).abs().max_element() <= 1e-3 * peak, "{x} vs {y}");
    }
}
