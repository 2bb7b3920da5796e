//! `radiosity validate`: cases with known answers (closed forms, exact small systems, energy
//! identities), run over the solvers, form-factor methods and meshings each applies to. The
//! expected values come from the formulas in [`crate::testing::catalogue`] and from identities
//! written here, never from the solver; what is under test is the whole pipeline.
//!
//! Each case family has its file: `furnace` (B = E/(1 − ρ) in a closed box), `form_factors`
//! (Howell's parallel and perpendicular squares; the irradiance under a square emitter),
//! `enclosures` (a cube with one emitting face against its 6×6 system and Σ B·A = Φ/(1 − ρ);
//! a point light in a cube, mean irradiance Φ/(S(1 − ρ)); a room with boxes standing on the
//! floor where every surface emits, B = E/(1 − ρ) at every visible element).

mod enclosures;
mod form_factors;
mod furnace;

use std::time::Instant;

use serde::Serialize;

use crate::enums::{FormFactorMethod, Meshing, Solver};
use crate::mesh::{Mesh, MeshSettings};
use crate::prepared::PreparedScene;
use crate::scene::SceneDescription;
use crate::solve::{Silent, Solution, SolveSettings};

/// How much of each case runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Coarse meshes and the main solvers: the whole suite in well under a minute.
    Quick,
    /// Finer meshes, every solver and meshing a case applies to.
    Full,
}

/// One checked quantity.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Row {
    pub case: &'static str,
    /// Solver, form-factor method, meshing and sizes it ran with.
    pub variant: String,
    pub quantity: String,
    pub expected: f64,
    pub got: f64,
    /// |got − expected| / |expected|, or |got − expected| where the expected value is 0 (then
    /// the quantity is a fraction).
    pub error: f64,
    pub tolerance: f64,
    pub pass: bool,
}

impl Row {
    fn new(case: &'static str, variant: &str, quantity: &str, expected: f64, got: f64, tolerance: f64) -> Self {
        let error = if expected == 0.0 {
            (got - expected).abs()
        } else {
            ((got - expected) / expected).abs()
        };
        Row {
            case,
            variant: variant.into(),
            quantity: quantity.into(),
            expected,
            got,
            error,
            tolerance,
            // NaN fails.
            pass: error <= tolerance,
        }
    }
}

/// Errors of a smooth case under halving of the element size, and the observed order
/// log(e_k / e_{k+1}) / log(h_k / h_{k+1}) between successive sizes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Convergence {
    pub case: &'static str,
    pub variant: String,
    pub quantity: String,
    /// Element edges, m.
    pub sizes: Vec<f64>,
    pub errors: Vec<f64>,
    pub orders: Vec<f64>,
}

impl Convergence {
    fn new(case: &'static str, variant: &str, quantity: &str, sizes: Vec<f64>, errors: Vec<f64>) -> Self {
        let orders = (1..sizes.len())
            .map(|k| (errors[k - 1] / errors[k]).ln() / (sizes[k - 1] / sizes[k]).ln())
            .collect();
        Convergence {
            case,
            variant: variant.into(),
            quantity: quantity.into(),
            sizes,
            errors,
            orders,
        }
    }
}

/// What a case produced.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CaseOutput {
    pub rows: Vec<Row>,
    pub convergence: Vec<Convergence>,
}

/// A case of the suite: its name (for `--case`), what it checks, and its runner.
pub struct Case {
    pub name: &'static str,
    pub about: &'static str,
    run: fn(Level) -> Result<CaseOutput, crate::Error>,
}

/// The suite, in the order it runs.
pub const CASES: &[Case] = &[
    Case {
        name: furnace::NAME,
        about: "closed cube, every face emits E and reflects ρ: B = E/(1 − ρ) everywhere",
        run: furnace::run,
    },
    Case {
        name: enclosures::CUBE,
        about: "closed unit cube, floor emits: one element per face against its exact 6×6 system; Σ B·A = Φ/(1 − ρ) under refinement",
        run: enclosures::cube,
    },
    Case {
        name: form_factors::PARALLEL,
        about: "opposed unit squares 1 m apart: area-to-area factor against Howell C-11",
        run: form_factors::parallel,
    },
    Case {
        name: form_factors::PERPENDICULAR,
        about: "unit squares sharing an edge at a right angle: area-to-area factor against Howell C-14",
        run: form_factors::perpendicular,
    },
    Case {
        name: form_factors::EMITTER,
        about: "black floor under a 1 m square emitter: irradiance at every element against Lambert's closed form (Howell B-3)",
        run: form_factors::emitter,
    },
    Case {
        name: enclosures::POINT,
        about: "point light in a closed diffuse cube: mean irradiance Φ/(S(1 − ρ))",
        run: enclosures::point_light,
    },
    Case {
        name: enclosures::CONTACT,
        about: "closed room with two boxes on the floor, every surface emits: B = E/(1 − ρ) at every visible element, nothing escapes",
        run: enclosures::contact,
    },
];

/// The suite's results.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    pub level: Level,
    pub rows: Vec<Row>,
    pub convergence: Vec<Convergence>,
    /// Wall-clock time of the run, s.
    pub seconds: f64,
}

/// Why the suite could not run.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    #[error("unknown validation case `{name}`; the cases are: {known}")]
    UnknownCase { name: String, known: String },
    #[error("validation case `{case}` could not run")]
    Case {
        case: &'static str,
        #[source]
        source: Box<crate::Error>,
    },
}

/// Runs the cases named in `only` (all when empty) at `level`.
pub fn run(level: Level, only: &[String]) -> Result<Report, ValidateError> {
    for name in only {
        if !CASES.iter().any(|c| c.name == name) {
            return Err(ValidateError::UnknownCase {
                name: name.clone(),
                known: CASES.iter().map(|c| c.name).collect::<Vec<_>>().join(", "),
            });
        }
    }
    let t = Instant::now();
    let mut report = Report {
        level,
        rows: Vec::new(),
        convergence: Vec::new(),
        seconds: 0.0,
    };
    for case in CASES
        .iter()
        .filter(|c| only.is_empty() || only.iter().any(|n| n == c.name))
    {
        let out = (case.run)(level).map_err(|e| ValidateError::Case {
            case: case.name,
            source: Box::new(e),
        })?;
        report.rows.extend(out.rows);
        report.convergence.extend(out.convergence);
    }
    report.seconds = t.elapsed().as_secs_f64();
    Ok(report)
}

impl Report {
    /// Whether every row passed.
    pub fn passed(&self) -> bool {
        self.rows.iter().all(|r| r.pass)
    }

    /// Rows that failed.
    pub fn failures(&self) -> usize {
        self.rows.iter().filter(|r| !r.pass).count()
    }

    /// The report as a plain-text table, convergence orders and a summary line.
    pub fn table(&self) -> String {
        let header = [
            "case",
            "variant",
            "quantity",
            "expected",
            "got",
            "rel. error",
            "tolerance",
            "pass",
        ];
        let cells: Vec<[String; 8]> = self
            .rows
            .iter()
            .map(|r| {
                [
                    r.case.to_string(),
                    r.variant.clone(),
                    r.quantity.clone(),
                    format!("{:.6}", r.expected),
                    format!("{:.6}", r.got),
                    format!("{:.2e}", r.error),
                    format!("{:.1e}", r.tolerance),
                    if r.pass { "ok" } else { "FAIL" }.to_string(),
                ]
            })
            .collect();
        let mut width = header.map(str::len);
        for row in &cells {
            for (w, c) in width.iter_mut().zip(row) {
                *w = (*w).max(c.chars().count());
            }
        }
        let line = |row: &[String]| {
            let mut s = String::new();
            for (k, c) in row.iter().enumerate() {
                let pad = width[k] - c.chars().count();
                if (3..=6).contains(&k) {
                    s += &" ".repeat(pad);
                    s += c;
                } else {
                    s += c;
                    s += &" ".repeat(pad);
                }
                s += if k + 1 < row.len() { "  " } else { "" };
            }
            s.trim_end().to_string() + "\n"
        };
        let mut out = line(&header.map(String::from));
        out += &line(&width.map(|w| "-".repeat(w)));
        for row in &cells {
            out += &line(row);
        }
        if !self.convergence.is_empty() {
            out += "\nobserved convergence order (log-ratio of errors under halving the element size):\n";
            for c in &self.convergence {
                let steps: Vec<String> = c
                    .sizes
                    .iter()
                    .zip(&c.errors)
                    .map(|(h, e)| format!("h={h:.4}: {e:.2e}"))
                    .collect();
                let orders: Vec<String> = c.orders.iter().map(|o| format!("{o:.2}")).collect();
                out += &format!(
                    "  {} [{}] {}: {}; order {}\n",
                    c.case,
                    c.variant,
                    c.quantity,
                    steps.join(", "),
                    orders.join(", ")
                );
            }
        }
        out += &format!(
            "\n{} rows, {} failed, {:.1} s ({} run)\n",
            self.rows.len(),
            self.failures(),
            self.seconds,
            match self.level {
                Level::Quick => "quick",
                Level::Full => "full",
            }
        );
        out
    }

    /// The report as pretty JSON.
    pub fn to_json(&self) -> String {
        // Plain structs of strings, numbers and bools: serialisation cannot fail (NaN becomes null).
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

/// Solve settings for the suite: tight threshold, fixed seed, 16 shadow rays.
fn settings(solver: Solver, method: FormFactorMethod) -> SolveSettings {
    let mut s = crate::testing::solve_settings(solver, method, 1e-6);
    s.hierarchical.epsilon = HIERARCHICAL_EPSILON;
    s
}

/// The hierarchical solver's refinement threshold here: its errors are bounded by multiples of it.
const HIERARCHICAL_EPSILON: f32 = 0.01;

/// Uniform or discontinuity meshing of these element and patch edges, m.
fn meshing(meshing: Meshing, element_size: f32, patch_size: f32) -> MeshSettings {
    let mut m = MeshSettings::uniform(element_size, patch_size);
    m.meshing = meshing;
    m
}

/// A name for a variant.
fn variant(solver: Solver, method: FormFactorMethod, mesh: &MeshSettings) -> String {
    format!(
        "{} {} {} h={}",
        solver.name(),
        method.name(),
        mesh.meshing.name(),
        mesh.uniform.element_size
    )
}

/// Prepares, meshes and solves a case's scene.
fn solve(
    desc: &SceneDescription,
    mesh: &MeshSettings,
    solve: &SolveSettings,
) -> Result<(PreparedScene, Mesh, Solution), crate::Error> {
    let scene = PreparedScene::new(desc)?;
    let (mesh, solution, _) = crate::pipeline::mesh_and_solve(&scene, mesh, solve, &Silent)?;
    Ok((scene, mesh, solution))
}

/// Area-weighted mean and worst relative error of the red channel of `values` over the
/// elements that `pick` selects, against `expected`.
fn mean_and_worst(
    mesh: &Mesh,
    values: &[crate::color::Rgb],
    expected: f64,
    pick: impl Fn(&crate::mesh::Element) -> bool,
) -> (f64, f64) {
    let (mut sum, mut area, mut worst) = (0.0f64, 0.0f64, expected);
    for (e, v) in mesh.elements.iter().zip(values) {
        if pick(e) {
            sum += v.x as f64 * e.area as f64;
            area += e.area as f64;
            // The worst value itself, so the table shows which way it errs.
            if (v.x as f64 - expected).abs() > (worst - expected).abs() {
                worst = v.x as f64;
            }
        }
    }
    (sum / area, worst)
}

#[cfg(test)]
mod tests;
