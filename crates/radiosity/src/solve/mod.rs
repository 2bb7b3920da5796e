//! Solving B_i = E_i + ρ_i Σ_j F_ij B_j for the element radiosities.
//!
//! - [`progressive`]: progressive refinement (Cohen, Chen, Wallace & Greenberg 1988);
//! - [`jacobi`] and [`gauss_seidel`]: iterations on the full matrix of [`matrix`];
//! - [`hierarchical`]: hierarchical radiosity with clustering (Hanrahan et al. 1991, Sillion 1995).
//!
//! [`vertex_gather`] then evaluates the radiosity at the mesh vertices by gathering from the solution.

pub mod energy;
pub mod gauss_seidel;
pub mod hierarchical;
pub mod jacobi;
pub mod matrix;
pub mod openings;
pub mod progressive;
pub mod vertex_direct;
pub mod vertex_gather;

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

pub use energy::EnergyBalance;

use crate::color::Rgb;
use crate::enums::Solver;
use crate::error::SolveError;
use crate::form_factor::{self, FormFactorSettings};
use crate::mesh::Mesh;
use crate::prepared::PreparedScene;

/// Settings of a solve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveSettings {
    pub solver: Solver,
    pub form_factors: FormFactorSettings,
    /// Stop when the unshot (progressive) or residual (matrix) power falls below this
    /// fraction of the emitted power.
    pub threshold: f32,
    /// Most shots (progressive) or sweeps (matrix).
    pub max_iterations: usize,
    /// Largest full form-factor matrix the matrix solvers may allocate, bytes.
    pub matrix_memory_limit: u64,
    /// Largest cache of form-factor columns progressive refinement keeps, bytes.
    pub column_cache_limit: u64,
    /// Refinement threshold, minimum area and tolerance of the hierarchical solver.
    pub hierarchical: hierarchical::HierarchicalSettings,
}

/// Default cap on the full form-factor matrix, bytes (8 GiB).
pub const DEFAULT_MATRIX_MEMORY_LIMIT: u64 = 8 << 30;
/// Default cap on progressive refinement's cached columns, bytes (2 GiB).
pub const DEFAULT_COLUMN_CACHE_LIMIT: u64 = 2 << 30;

impl Default for SolveSettings {
    /// The scene file's defaults.
    fn default() -> Self {
        SolveSettings {
            solver: Solver::Auto,
            form_factors: FormFactorSettings {
                method: crate::enums::FormFactorMethod::RayCast,
                shadow_rays: 16,
                adaptive_shadow_rays: true,
                shaft_culling: true,
                hemicube_resolution: 128,
                seed: 1,
            },
            threshold: 0.01,
            max_iterations: 100_000,
            matrix_memory_limit: DEFAULT_MATRIX_MEMORY_LIMIT,
            column_cache_limit: DEFAULT_COLUMN_CACHE_LIMIT,
            hierarchical: hierarchical::HierarchicalSettings::default(),
        }
    }
}

impl SolveSettings {
    /// Checks every value against its rule in [`crate::options`].
    pub fn validate(&self) -> Result<(), crate::options::SettingError> {
        use crate::options::check_setting;
        let h = &self.hierarchical;
        check_setting("threshold", self.threshold as f64)?;
        check_setting("max_iterations", self.max_iterations as f64)?;
        check_setting("shadow_rays", self.form_factors.shadow_rays as f64)?;
        check_setting("hemicube_resolution", self.form_factors.hemicube_resolution as f64)?;
        check_setting("hierarchical_epsilon", h.epsilon as f64)?;
        check_setting("hierarchical_min_area", h.min_area as f64)?;
        check_setting("hierarchical_tolerance", h.tolerance as f64)
    }
}

/// The result of a solve: one radiosity per element and what it took.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution {
    /// B per element, W/m² (includes emission).
    pub radiosity: Vec<Rgb>,
    /// Incident irradiance H per element, W/m² (B = E + ρ H).
    pub irradiance: Vec<Rgb>,
    /// The part of H that comes straight from emitters and point/spot lights, W/m²: H − direct
    /// is the indirect (interreflected) irradiance.
    pub direct_irradiance: Vec<Rgb>,
    /// Power of the point/spot lights, W (their share of the energy balance).
    pub light_power: Rgb,
    /// Unshot radiosity ΔB per element, W/m² (progressive), or the residual (matrix solvers).
    pub unshot: Vec<Rgb>,
    /// The ambient term of Cohen et al. 1988, W/m²: displaying B + ρ·ambient shows an
    /// unconverged solution at about its final brightness.
    pub ambient: Rgb,
    pub stats: SolveStats,
}

impl Solution {
    /// The radiosity to display for element `e`, with or without the ambient term.
    pub fn display_radiosity(&self, mesh: &Mesh, e: usize, with_ambient: bool) -> Rgb {
        if with_ambient {
            self.radiosity[e] + mesh.elements[e].reflectance * self.ambient
        } else {
            self.radiosity[e]
        }
    }
}

/// Figures of a solve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SolveStats {
    /// Shots or sweeps done.
    pub iterations: usize,
    pub form_factor_time: Duration,
    pub solve_time: Duration,
    /// Shadow rays cast for form factors.
    pub rays: u64,
    /// Unshot (or residual) power as a fraction of emitted power, at the end.
    pub unshot_fraction: f32,
    /// The same after each iteration.
    pub history: Vec<f32>,
    /// Bytes of form factors held (matrix or column cache) at the peak.
    pub form_factor_bytes: u64,
    /// Stopped early by the caller.
    pub cancelled: bool,
    /// Nodes, links and bytes of the hierarchical solver (`None` for the others).
    pub hierarchy: Option<hierarchical::HierarchyStats>,
}

/// Receives progress and may ask the solver to stop (it then returns what it has).
pub trait Progress: Sync {
    /// After each iteration: the iteration count and the unshot (residual) fraction.
    fn update(&self, _iteration: usize, _unshot_fraction: f32) {}
    /// During a pass after the iterations (the hierarchical solver's final gather): its name and
    /// the fraction of it done, 0 to 1.
    fn stage(&self, _name: &str, _done: f32) {}
    /// Whether to stop now.
    fn cancelled(&self) -> bool {
        false
    }
}

/// Progress that reports nothing and never stops.
pub struct Silent;
impl Progress for Silent {}

/// Progress that stops once a flag is set (e.g. by Ctrl-C).
pub struct StopFlag<'a>(pub &'a AtomicBool);
impl Progress for StopFlag<'_> {
    fn cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// What drives the system besides surface emission: irradiance from point and spot lights at
/// each element (their first shot), and their power.
#[derive(Clone, Debug)]
pub struct Sources {
    pub light_irradiance: Vec<Rgb>,
    pub light_power: Rgb,
}

impl Sources {
    /// No point or spot lights.
    pub fn none(elements: usize) -> Self {
        Sources {
            light_irradiance: vec![Rgb::ZERO; elements],
            light_power: Rgb::ZERO,
        }
    }

    /// The first-shot radiosity E + ρ·H_light per element, W/m².
    pub fn initial_radiosity(&self, mesh: &Mesh) -> Vec<Rgb> {
        mesh.elements
            .iter()
            .zip(&self.light_irradiance)
            .map(|(e, h)| e.emission + e.reflectance * *h)
            .collect()
    }

    /// Σ (E + ρ·H_light)·A: the power the solve starts with, W (scalar).
    pub fn initial_power(&self, mesh: &Mesh) -> f32 {
        self.initial_radiosity(mesh)
            .iter()
            .zip(&mesh.elements)
            .map(|(b, e)| power_of(*b) * e.area)
            .sum()
    }
}

/// Solves with the chosen solver.
pub fn solve(
    scene: &PreparedScene,
    mesh: &Mesh,
    settings: &SolveSettings,
    progress: &dyn Progress,
) -> Result<Solution, SolveError> {
    if mesh.elements.is_empty() {
        return Err(SolveError::EmptyMesh);
    }
    let engine = form_factor::engine(scene, mesh, settings.form_factors);
    let sources = Sources {
        light_irradiance: form_factor::point_light::element_irradiance(scene, mesh),
        light_power: scene.lights.iter().map(|l| l.power).sum(),
    };
    match resolve_solver(settings.solver, mesh) {
        Solver::Auto | Solver::Progressive => {
            Ok(progressive::solve(mesh, engine.as_ref(), &sources, settings, progress))
        }
        Solver::Hierarchical => Ok(hierarchical::solve(scene, mesh, &sources, settings, progress)),
        Solver::Jacobi | Solver::GaussSeidel => {
            let start = std::time::Instant::now();
            let matrix =
                matrix::FormFactorMatrix::assemble(mesh, engine.as_ref(), settings.matrix_memory_limit, progress)?;
            let ff_time = start.elapsed();
            let mut solution = if settings.solver == Solver::Jacobi {
                jacobi::solve(mesh, &matrix, &sources, settings, progress)
            } else {
                gauss_seidel::solve(mesh, &matrix, &sources, settings, progress)
            };
            solution.stats.form_factor_time = ff_time;
            solution.stats.rays = matrix.rays;
            solution.stats.form_factor_bytes = matrix.bytes();
            Ok(solution)
        }
    }
}

/// Element–patch pairs (patches × elements) up to which [`Solver::Auto`] picks progressive
/// refinement: its form factors cost one pair each (a few seconds at this size on a laptop),
/// while hierarchical radiosity's links grow linearly with the elements.
pub const AUTO_PROGRESSIVE_PAIRS: u64 = 20_000_000;

/// The solver that runs for `solver` on `mesh`: [`Solver::Auto`] becomes progressive refinement
/// up to [`AUTO_PROGRESSIVE_PAIRS`] element–patch pairs and hierarchical radiosity beyond; the
/// others stay as they are.
pub fn resolve_solver(solver: Solver, mesh: &Mesh) -> Solver {
    match solver {
        Solver::Auto if (mesh.patches.len() as u64) * (mesh.elements.len() as u64) <= AUTO_PROGRESSIVE_PAIRS => {
            Solver::Progressive
        }
        Solver::Auto => Solver::Hierarchical,
        other => other,
    }
}

/// Scalar power of an RGB value: the channel sum, W (what "most unshot energy" ranks by).
pub fn power_of(c: Rgb) -> f32 {
    c.x + c.y + c.z
}

pub(crate) use power_of as power;

/// The ambient term (Cohen et al. 1988, §4): the unshot power spread uniformly, times the
/// interreflection factor 1 / (1 − ρ_avg) with area-weighted average reflectance.
pub(crate) fn ambient_term(mesh: &Mesh, unshot: &[Rgb]) -> Rgb {
    let total_area: f32 = mesh.elements.iter().map(|e| e.area).sum();
    let rho_avg: Rgb = mesh.elements.iter().map(|e| e.reflectance * e.area).sum::<Rgb>() / total_area;
    let unshot_avg: Rgb = mesh.elements.iter().zip(unshot).map(|(e, u)| *u * e.area).sum::<Rgb>() / total_area;
    unshot_avg / (Rgb::ONE - rho_avg)
}

#[cfg(test)]
mod tests;
