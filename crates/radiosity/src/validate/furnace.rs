//! The white furnace: a closed cube whose faces all emit E and reflect ρ. Every point sees only
//! the walls, so B = E + ρB and B = E/(1 − ρ) exactly everywhere, whatever the geometry.

use super::{CaseOutput, Level, Row, mean_and_worst, meshing, settings, solve, variant};
use crate::enums::{FormFactorMethod, Meshing, Solver};

pub const NAME: &str = "furnace";

/// Reflectance and emission (W/m²) of the faces.
const RHO: f32 = 0.5;
const E: f32 = 1.0;

pub fn run(level: Level) -> Result<CaseOutput, crate::Error> {
    let desc = crate::testing::furnace_box(1.0, RHO, E);
    let expected = (E / (1.0 - RHO)) as f64;
    let mut out = CaseOutput::default();
    let (meshings, solvers): (&[Meshing], &[Solver]) = match level {
        Level::Quick => (&[Meshing::Uniform], &[Solver::Progressive, Solver::Jacobi]),
        Level::Full => (
            &[Meshing::Uniform, Meshing::Discontinuity],
            &[
                Solver::Progressive,
                Solver::Jacobi,
                Solver::GaussSeidel,
                Solver::Hierarchical,
            ],
        ),
    };
    for &m in meshings {
        let mesh_settings = meshing(m, 0.2, 0.4);
        for &solver in solvers {
            for method in [FormFactorMethod::RayCast, FormFactorMethod::Hemicube] {
                let s = settings(solver, method);
                let (_, mesh, sol) = solve(&desc, &mesh_settings, &s)?;
                let (mean, worst) = mean_and_worst(&mesh, &sol.radiosity, expected, |_| true);
                let name = variant(solver, method, &mesh_settings);
                // Mean: ray-cast rows of a convex box and normalised hemicube delta factors
                // both sum to one, so power is conserved up to f32 sums (0.1 %); the
                // hierarchical solver's transfers conserve it on average within ε.
                let mean_tol = if solver == Solver::Hierarchical {
                    super::HIERARCHICAL_EPSILON as f64
                } else {
                    1e-3
                };
                // Per element: receiver-centred factors tile each hemisphere exactly (0.2 %);
                // a shooting hemicube at a patch centre gives F(p → j)·A_p/A_j, whose
                // reciprocity error next to the shooter is of order one (Cohen et al. 1988 §5),
                // 15 %; hierarchical elements inherit their node's coverage, within 10ε.
                let worst_tol = match (solver, method) {
                    (Solver::Hierarchical, _) => 10.0 * super::HIERARCHICAL_EPSILON as f64,
                    (Solver::Progressive, FormFactorMethod::Hemicube) => 0.15,
                    _ => 2e-3,
                };
                out.rows
                    .push(Row::new(NAME, &name, "mean B, W/m²", expected, mean, mean_tol));
                out.rows.push(Row::new(
                    NAME,
                    &name,
                    "worst element B, W/m²",
                    expected,
                    worst,
                    worst_tol,
                ));
            }
        }
    }
    Ok(out)
}
