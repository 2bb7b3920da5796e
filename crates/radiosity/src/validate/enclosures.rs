//! Closed enclosures, where light has nowhere to go: a cube with one emitting face (its exact
//! 6×6 system at one element per face, and Σ B·A = Φ/(1 − ρ) at every refinement), a point
//! light in a cube (mean irradiance Φ/(S(1 − ρ))), and a room with boxes standing on its floor
//! where every surface emits (B = E/(1 − ρ) at every visible point; nothing escapes).

use super::{CaseOutput, Convergence, Level, Row, mean_and_worst, meshing, settings, solve, variant};
use crate::enums::{FormFactorMethod, Meshing, Solver};
use crate::scene::{BoxFaces, MaterialDesc, SceneDescription, Shape};
use crate::solve::energy::EnergyBalance;
use crate::testing::{catalogue, object};

pub const CUBE: &str = "emitting-floor-cube";
pub const POINT: &str = "point-light-cube";
pub const CONTACT: &str = "contact-room";

const RHO: f32 = 0.5;

/// A closed unit cube seen from inside, reflectance ρ, its bottom face emitting 1 W/m².
fn cube_scene() -> SceneDescription {
    SceneDescription {
        materials: vec![
            MaterialDesc::diffuse("wall", [RHO; 3], [0.0; 3]),
            MaterialDesc::diffuse("lamp", [RHO; 3], [1.0; 3]),
        ],
        objects: vec![object(
            "cube",
            "wall",
            Shape::Box {
                min: [0.0; 3],
                max: [1.0; 3],
                inside: true,
                faces: BoxFaces {
                    bottom: Some("lamp".into()),
                    ..Default::default()
                },
            },
        )],
        ..Default::default()
    }
}

/// Solves the 3 × 3 system `a x = b` (LU with partial pivoting, nalgebra); NaN if singular.
fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
    let m = nalgebra::Matrix3::from_fn(|i, j| a[i][j]);
    match m.lu().solve(&nalgebra::Vector3::from(b)) {
        Some(x) => [x[0], x[1], x[2]],
        None => [f64::NAN; 3],
    }
}

/// The cube's 6×6 system at one element per face, collocated at face centres as the solvers
/// are: F(centre → opposite face) by Howell B-3 (four corner rectangles), F(centre → each side)
/// = (1 − that)/4 since the five other faces close the hemisphere. By symmetry the four sides
/// are equal, so three unknowns: floor b, top t, side s.
/// b = E + ρ(F_o t + 4F_a s), t = ρ(F_o b + 4F_a s), s = ρ(F_a b + F_a t + (F_o + 2F_a) s).
fn cube_exact(rho: f64) -> [f64; 3] {
    let fo = catalogue::point_to_parallel_rectangle(-0.5, 0.5, -0.5, 0.5, 1.0);
    let fa = (1.0 - fo) / 4.0;
    solve3(
        [
            [1.0, -rho * fo, -4.0 * rho * fa],
            [-rho * fo, 1.0, -4.0 * rho * fa],
            [-rho * fa, -rho * fa, 1.0 - rho * (fo + 2.0 * fa)],
        ],
        [1.0, 0.0, 0.0],
    )
}

pub fn cube(level: Level) -> Result<CaseOutput, crate::Error> {
    let desc = cube_scene();
    let exact = cube_exact(RHO as f64);
    let mut out = CaseOutput::default();
    let solvers: &[Solver] = match level {
        Level::Quick => &[Solver::Progressive, Solver::Jacobi],
        Level::Full => &[Solver::Progressive, Solver::Jacobi, Solver::GaussSeidel],
    };
    for &solver in solvers {
        let mesh_settings = meshing(Meshing::Uniform, 1.0, 1.0);
        let mut s = settings(solver, FormFactorMethod::RayCast);
        // The leak under test is systematic and sits along the contact lines; the shadow rays'
        // sampling error is random and anywhere (±0.7 % per element at 16 rays per pair, of
        // either sign, falling as 1/√rays: 0.04 % at 256). 256 rays keep it under the bound.
        s.form_factors.shadow_rays = 256;
        let (_, mesh, sol) = solve(&desc, &mesh_settings, &s)?;
        let name = variant(solver, FormFactorMethod::RayCast, &mesh_settings);
        for (label, k, pick) in [
            ("floor B (6×6 system), W/m²", 0, 1.0f32),
            ("top B (6×6 system), W/m²", 1, -1.0),
            ("side B (6×6 system), W/m²", 2, 0.0),
        ] {
            let (got, _) = mean_and_worst(&mesh, &sol.radiosity, exact[k], |e| (e.normal.y - pick).abs() < 1e-3);
            // The engine's unoccluded factors are the closed form to f32 rounding, and the
            // iteration stops at 1e-6 of the power unshot: 1e-4.
            out.rows.push(Row::new(CUBE, &name, label, exact[k], got, 1e-4));
        }
    }
    // Σ B·A = Φ/(1 − ρ) at every element size (Φ = 1 W here), while the floor's mean B
    // converges: its observed order from successive differences (no closed form for the limit).
    let sizes: &[f32] = match level {
        Level::Quick => &[0.25, 0.125, 0.0625],
        Level::Full => &[0.25, 0.125, 0.0625, 0.03125],
    };
    let mut floor = Vec::new();
    for &h in sizes {
        let mesh_settings = meshing(Meshing::Uniform, h, 4.0 * h);
        let s = settings(Solver::Progressive, FormFactorMethod::RayCast);
        let (scene, mesh, sol) = solve(&desc, &mesh_settings, &s)?;
        let balance = EnergyBalance::of(&scene, &mesh, &sol);
        let radiated = (balance.radiated.x + balance.unshot.x / (1.0 - RHO)) as f64;
        // Ray-cast rows of a convex box sum to one: power is conserved to f32 sums, 1e-3.
        out.rows.push(Row::new(
            CUBE,
            &variant(Solver::Progressive, FormFactorMethod::RayCast, &mesh_settings),
            "Σ B·A, W (Φ/(1 − ρ))",
            1.0 / (1.0 - RHO as f64),
            radiated,
            1e-3,
        ));
        floor.push(mean_and_worst(&mesh, &sol.radiosity, 1.0, |e| e.normal.y > 0.999).0);
    }
    if floor.len() >= 3 {
        let diffs: Vec<f64> = floor.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
        out.convergence.push(Convergence::new(
            CUBE,
            "progressive ray-cast uniform",
            "floor mean B, |B_h − B_2h|",
            sizes[1..].iter().map(|&h| h as f64).collect(),
            diffs,
        ));
    }
    Ok(out)
}

pub fn point_light(level: Level) -> Result<CaseOutput, crate::Error> {
    let power = 10.0f32;
    let mut desc = crate::testing::furnace_box(1.0, RHO, 0.0);
    desc.lights
        .push(crate::testing::point_light([0.3, 0.6, 0.45], [power; 3]));
    let expected = power as f64 / (6.0 * (1.0 - RHO as f64));
    let (sizes, solvers): (&[f32], &[Solver]) = match level {
        Level::Quick => (&[0.2, 0.1], &[Solver::Progressive, Solver::Jacobi]),
        Level::Full => (
            &[0.2, 0.1, 0.05],
            &[
                Solver::Progressive,
                Solver::Jacobi,
                Solver::GaussSeidel,
                Solver::Hierarchical,
            ],
        ),
    };
    let mut out = CaseOutput::default();
    for &solver in solvers {
        for method in [FormFactorMethod::RayCast, FormFactorMethod::Hemicube] {
            let mut errors = Vec::new();
            for &h in sizes {
                let mesh_settings = meshing(Meshing::Uniform, h, 2.0 * h);
                let (_, mesh, sol) = solve(&desc, &mesh_settings, &settings(solver, method))?;
                let (mean, _) = mean_and_worst(&mesh, &sol.irradiance, expected, |_| true);
                errors.push(((mean - expected) / expected).abs());
                if h == *sizes.last().unwrap_or(&h) {
                    // The bounces conserve power (rows sum to one; hierarchical within ε); the
                    // light's first shot samples I·cosθ/r² at element centres, a midpoint rule
                    // whose error falls as (h/d)², d ≥ 0.3 m to the nearest face: 1 % at 0.1 m.
                    let tol = if solver == Solver::Hierarchical {
                        1e-2 + super::HIERARCHICAL_EPSILON as f64
                    } else {
                        1e-2
                    };
                    out.rows.push(Row::new(
                        POINT,
                        &variant(solver, method, &mesh_settings),
                        "mean irradiance H, W/m²",
                        expected,
                        mean,
                        tol,
                    ));
                }
            }
            if solver == Solver::Progressive && method == FormFactorMethod::RayCast && sizes.len() >= 2 {
                out.convergence.push(Convergence::new(
                    POINT,
                    "progressive ray-cast uniform",
                    "mean irradiance",
                    sizes.iter().map(|&h| h as f64).collect(),
                    errors,
                ));
            }
        }
    }
    Ok(out)
}

/// A closed 2 m room and two boxes standing on its floor (bottoms included), every surface
/// emitting 1 W/m² and reflecting ρ.
pub fn contact_room() -> SceneDescription {
    let solid = |name: &str, min: [f32; 3], max: [f32; 3]| {
        object(
            name,
            "all",
            Shape::Box {
                min,
                max,
                inside: false,
                faces: BoxFaces::default(),
            },
        )
    };
    SceneDescription {
        materials: vec![MaterialDesc::diffuse("all", [RHO; 3], [1.0; 3])],
        objects: vec![
            object(
                "room",
                "all",
                Shape::Box {
                    min: [0.0; 3],
                    max: [2.0; 3],
                    inside: true,
                    faces: BoxFaces::default(),
                },
            ),
            solid("low box", [0.3, 0.0, 0.35], [0.85, 0.5, 0.9]),
            solid("tall box", [1.1, 0.0, 0.7], [1.65, 0.9, 1.3]),
        ],
        ..Default::default()
    }
}

pub fn contact(level: Level) -> Result<CaseOutput, crate::Error> {
    let desc = contact_room();
    let expected = 1.0 / (1.0 - RHO as f64);
    let (h, runs): (f32, &[(Meshing, Solver)]) = match level {
        Level::Quick => (
            0.2,
            &[
                (Meshing::Uniform, Solver::Progressive),
                (Meshing::Discontinuity, Solver::Progressive),
            ],
        ),
        Level::Full => (
            0.1,
            &[
                (Meshing::Uniform, Solver::Progressive),
                (Meshing::Uniform, Solver::Jacobi),
                (Meshing::Uniform, Solver::GaussSeidel),
                (Meshing::Discontinuity, Solver::Progressive),
                (Meshing::Discontinuity, Solver::Jacobi),
            ],
        ),
    };
    let mut out = CaseOutput::default();
    for &(m, solver) in runs {
        let mesh_settings = meshing(m, h, 2.0 * h);
        let mut s = settings(solver, FormFactorMethod::RayCast);
        // The leak under test is systematic and sits along the contact lines; the shadow rays'
        // sampling error is random and anywhere (±0.7 % per element at 16 rays per pair, of
        // either sign, falling as 1/√rays: 0.04 % at 256). 256 rays keep it under the bound.
        s.form_factors.shadow_rays = 256;
        let (scene, mesh, sol) = solve(&desc, &mesh_settings, &s)?;
        let name = format!(
            "{} rays=256",
            variant(solver, FormFactorMethod::RayCast, &mesh_settings)
        );
        let (mean, worst) = mean_and_worst(&mesh, &sol.radiosity, expected, |_| true);
        let balance = EnergyBalance::of(&scene, &mesh, &sol);
        let escaped = (balance.escaped.x / balance.emitted.x) as f64;
        // Every visible point sees only surfaces of B = E/(1 − ρ): the receiver-centred
        // factors tile its hemisphere, the shadow rays' visibility splits it between occluder
        // and occluded: 0.2 % (the bound).
        out.rows
            .push(Row::new(CONTACT, &name, "mean B, W/m²", expected, mean, 2e-3));
        out.rows
            .push(Row::new(CONTACT, &name, "worst element B, W/m²", expected, worst, 2e-3));
        // A closed room: nothing sees the outside; the openings' rays may graze a contact
        // line, 0.1 % of the emitted power.
        out.rows
            .push(Row::new(CONTACT, &name, "escaped / emitted", 0.0, escaped, 1e-3));
    }
    Ok(out)
}

#[cfg(test)]
pub(super) fn cube_exact_for_tests(rho: f64) -> [f64; 3] {
    cube_exact(rho)
}
