//! Form factors against Howell's catalogue: the area-to-area factor between two unit squares
//! (opposed, C-11; sharing an edge at a right angle, C-14), integrated over the receiving square
//! by its elements' rows, and the irradiance under a square emitter (B-3, Lambert's contour
//! integral in closed form) at every floor element.

use super::{CaseOutput, Convergence, Level, Row, meshing, settings, solve, variant};
use crate::enums::{FormFactorMethod, Meshing, Solver};
use crate::mesh::ElementId;
use crate::prepared::PreparedScene;
use crate::scene::{MaterialDesc, SceneDescription, Shape};
use crate::testing::{catalogue, object};

pub const PARALLEL: &str = "howell-parallel";
pub const PERPENDICULAR: &str = "howell-perpendicular";
pub const EMITTER: &str = "square-emitter";

/// Two black (emitting) unit squares: `a` facing up at y = 0 over [0, 1] × [0, 1] in x, z, and `b`.
fn two_squares(b: Shape) -> SceneDescription {
    let a = Shape::Quad {
        corner: [0.0, 0.0, 1.0],
        edge_u: [1.0, 0.0, 0.0],
        edge_v: [0.0, 0.0, -1.0],
    };
    SceneDescription {
        // Emitting, as a scene must; the factors depend on the geometry alone.
        materials: vec![MaterialDesc::diffuse("black", [0.0; 3], [1.0; 3])],
        objects: vec![object("a", "black", a), object("b", "black", b)],
        ..Default::default()
    }
}

/// F(a → b) = Σ_i A_i Σ_{j ∈ b} F_ij / A_a over a's elements i: rows by the engine, so the sum
/// over b is its closed form and the error is the collocation over a.
fn area_factor(scene: &PreparedScene, h: f32, method: FormFactorMethod) -> f64 {
    let mesh = crate::testing::mesh(scene, h, 1.0);
    let s = settings(Solver::Jacobi, method);
    let engine = crate::form_factor::engine(scene, &mesh, s.form_factors);
    let mut row = vec![0.0f32; mesh.elements.len()];
    let (mut sum, mut area) = (0.0f64, 0.0f64);
    for (i, e) in mesh.elements.iter().enumerate().filter(|(_, e)| e.surface.0 == 0) {
        engine.element_row(ElementId(i as u32), &mut row);
        let to_b: f64 = mesh
            .elements
            .iter()
            .zip(&row)
            .filter(|(f, _)| f.surface.0 != 0)
            .map(|(_, &f)| f as f64)
            .sum();
        sum += e.area as f64 * to_b;
        area += e.area as f64;
    }
    sum / area
}

fn factor_case(name: &'static str, level: Level, b: Shape, expected: f64) -> Result<CaseOutput, crate::Error> {
    let scene = PreparedScene::new(&two_squares(b))?;
    let sizes: &[f32] = match level {
        Level::Quick => &[0.25, 0.125, 0.0625],
        Level::Full => &[0.25, 0.125, 0.0625, 0.03125],
    };
    let mut out = CaseOutput::default();
    for method in [FormFactorMethod::RayCast, FormFactorMethod::Hemicube] {
        let got: Vec<f64> = sizes.iter().map(|&h| area_factor(&scene, h, method)).collect();
        let finest = *sizes.last().unwrap_or(&1.0);
        let name_v = format!("{} h={finest}", method.name());
        // Ray-cast: exact over b, midpoint rule over a, whose error falls as h² (h/16 of the
        // square: about 0.1 % at the finest quick size; 0.3 % allows the edge singularity of
        // the perpendicular pair). Hemicube: 128² pixels per face, ΔF quantised per pixel along
        // the square's outline: 2 %.
        let tolerance = match method {
            FormFactorMethod::RayCast => 3e-3,
            FormFactorMethod::Hemicube => 2e-2,
        };
        out.rows.push(Row::new(
            name,
            &name_v,
            "area-to-area form factor",
            expected,
            *got.last().unwrap_or(&f64::NAN),
            tolerance,
        ));
        if method == FormFactorMethod::RayCast {
            let errors = got.iter().map(|g| ((g - expected) / expected).abs()).collect();
            out.convergence.push(Convergence::new(
                name,
                method.name(),
                "form factor",
                sizes.iter().map(|&h| h as f64).collect(),
                errors,
            ));
        }
    }
    Ok(out)
}

pub fn parallel(level: Level) -> Result<CaseOutput, crate::Error> {
    let b = Shape::Quad {
        corner: [0.0, 1.0, 0.0],
        edge_u: [1.0, 0.0, 0.0],
        edge_v: [0.0, 0.0, 1.0],
    };
    factor_case(PARALLEL, level, b, catalogue::parallel_rectangles(1.0, 1.0, 1.0))
}

pub fn perpendicular(level: Level) -> Result<CaseOutput, crate::Error> {
    // The wall z = 0 over [0, 1]² in x, y, facing +z: it shares the edge y = z = 0 with `a`.
    let b = Shape::Quad {
        corner: [0.0, 0.0, 0.0],
        edge_u: [1.0, 0.0, 0.0],
        edge_v: [0.0, 1.0, 0.0],
    };
    factor_case(
        PERPENDICULAR,
        level,
        b,
        catalogue::perpendicular_rectangles(1.0, 1.0, 1.0),
    )
}

/// A black 2 m floor at y = 0 and a black 1 m square emitter facing down at height `HEIGHT`
/// over [−0.5, 0.5]², E = 1 W/m².
const HEIGHT: f32 = 1.0;

pub fn emitter(level: Level) -> Result<CaseOutput, crate::Error> {
    let lamp = object(
        "lamp",
        "lamp",
        Shape::Quad {
            corner: [-0.5, HEIGHT, -0.5],
            edge_u: [1.0, 0.0, 0.0],
            edge_v: [0.0, 0.0, 1.0],
        },
    );
    let desc = crate::testing::floor_scene(
        MaterialDesc::diffuse("floor", [0.0; 3], [0.0; 3]),
        1.0,
        vec![MaterialDesc::diffuse("lamp", [0.0; 3], [1.0; 3])],
        vec![lamp],
        vec![],
    );
    let h = match level {
        Level::Quick => 0.2,
        Level::Full => 0.1,
    };
    let mut out = CaseOutput::default();
    for solver in [Solver::Progressive, Solver::Jacobi] {
        let mesh_settings = meshing(Meshing::Uniform, h, 0.5);
        let s = settings(solver, FormFactorMethod::RayCast);
        let (_, mesh, sol) = solve(&desc, &mesh_settings, &s)?;
        let (mut worst_err, mut worst) = (-1.0f64, (0.0, 0.0));
        for (e, hv) in mesh.elements.iter().zip(&sol.irradiance) {
            if e.surface.0 != 0 {
                continue;
            }
            let (x, z) = (e.center.x as f64, e.center.z as f64);
            let exact = catalogue::point_to_parallel_rectangle(-0.5 - x, 0.5 - x, -0.5 - z, 0.5 - z, HEIGHT as f64);
            let err = ((hv.x as f64 - exact) / exact).abs();
            if err > worst_err {
                worst_err = err;
                worst = (exact, hv.x as f64);
            }
        }
        // Unoccluded, the engine's factor is the contour integral itself (an atan good to f32
        // rounding), summed in f32 over the lamp's patches: 1e-4.
        out.rows.push(Row::new(
            EMITTER,
            &variant(solver, FormFactorMethod::RayCast, &mesh_settings),
            "worst floor irradiance H, W/m²",
            worst.0,
            worst.1,
            1e-4,
        ));
    }
    Ok(out)
}
