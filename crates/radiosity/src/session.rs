//! The solve session: one value that owns a scene, its mesh and the solver's state, and drives
//! meshing and solving step by step. Every front end stands on it: the CLI's progress bar,
//! Python callbacks, the live viewer and checkpoints all consume its [`Event`]s and
//! [`Snapshot`]s.
//!
//! A step is one shot of progressive refinement, one sweep of a matrix solver (the first step
//! assembles the matrix), the whole hierarchical solve, or one round of adaptive refinement.
//! Between steps the caller may look at the solution, render it, save it, or stop.
//!
//! ```no_run
//! use radiosity::{Session, StageSettings, scene};
//! let description = scene::builtin::builtin("cornell-box")?;
//! let settings = StageSettings::from_file(&description.settings);
//! let mut session = Session::new(description, &settings)?;
//! session.on_event(|e| eprintln!("{e:?}"));
//! session.run()?;
//! println!("unshot {:.3} %", 100.0 * session.snapshot().unshot_fraction);
//! # Ok::<(), radiosity::Error>(())
//! ```

use std::borrow::Cow;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::color::Rgb;
use crate::enums::{Meshing, Solver};
use crate::error::{Invalid, Location, SceneError, SolveError};
use crate::export::solution::{Checkpoint, SavedSolution, SolutionFileError};
use crate::form_factor;
use crate::mesh::adaptive::{AdaptiveMesh, Criterion};
use crate::mesh::{Mesh, MeshSettings, discontinuity, uniform};
use crate::pipeline::{self, ImageSettings, RenderError, StageSettings};
use crate::prepared::{Camera, PreparedScene};
use crate::ray::RayBackend;
use crate::render::LinearImage;
use crate::scene::SceneDescription;
use crate::solve::matrix::{FormFactorMatrix, Sweeps};
use crate::solve::progressive::{Shooter, Shot};
use crate::solve::{self, Progress, Solution, SolveSettings, Sources, vertex_gather};

/// A cloneable stop request: set it from any thread (a Ctrl-C handler, a button, a timer) and
/// the session stops at the next check, keeping the work done so far. Long single steps
/// (matrix assembly, the hierarchical solve, form-factor columns) check it inside too.
#[derive(Clone, Debug, Default)]
pub struct CancelToken(Arc<AtomicBool>);

impl CancelToken {
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the session to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether a stop was asked for.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Withdraws the request, so a stopped session can go on.
    pub fn reset(&self) {
        self.0.store(false, Ordering::Relaxed);
    }
}

/// What a session reports while it works, in order: `Meshed`, then per step `Iteration`s (and
/// `Stage`s inside long steps), `Refined` after each adaptive round, and `Finished` once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event<'a> {
    /// The start mesh (or a refined one) is ready.
    Meshed {
        elements: usize,
        patches: usize,
        vertices: usize,
        seconds: f64,
    },
    /// Part of a long step (form-factor matrix rows, the final gather), `done` from 0 to 1.
    Stage { name: &'a str, done: f32 },
    /// One shot or sweep is done; the unshot (or residual) power as a fraction of the emitted.
    Iteration { iteration: usize, unshot_fraction: f32 },
    /// An adaptive round split `split` elements, leaving `elements`.
    Refined {
        round: usize,
        split: usize,
        elements: usize,
    },
    /// The solve ended: converged, at a limit, or cancelled.
    Finished {
        iterations: usize,
        unshot_fraction: f32,
        cancelled: bool,
    },
}

/// Where a session stands after a call.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// More steps would change the solution.
    Running,
    /// Converged, or at the iteration or refinement limits: more steps change nothing.
    Finished,
    /// Stopped by the [`CancelToken`]; [`CancelToken::reset`] and another call go on.
    Cancelled,
}

/// The solution at one moment, owned, so it can be kept, sent to another thread or saved.
#[derive(Clone, Debug)]
pub struct Snapshot {
    /// B, H, unshot ΔB per element and the ambient term (W/m²), with the solve's figures.
    pub solution: Solution,
    /// Displayed radiosity per mesh vertex, W/m²: the average of the elements around it,
    /// with the ambient term (what Gouraud display of an unconverged solution shows).
    pub vertex_radiosity: Vec<Rgb>,
    /// Shots or sweeps so far, over all adaptive rounds.
    pub iteration: usize,
    /// Unshot (progressive) or residual (matrix solvers) power over emitted power.
    pub unshot_fraction: f32,
    /// Adaptive rounds done.
    pub round: usize,
    pub status: Status,
}

type Observer = Box<dyn Fn(&Event) + Send + Sync>;

/// A scene being meshed and solved. See the [module docs](self).
pub struct Session {
    description: SceneDescription,
    scene: PreparedScene,
    settings: StageSettings,
    driver: Driver,
    cancel: CancelToken,
    observer: Option<Observer>,
}

impl Session {
    /// Checks the settings, prepares the scene and makes its start mesh.
    pub fn new(description: SceneDescription, settings: &StageSettings) -> Result<Self, crate::Error> {
        let scene = PreparedScene::new(&description)?;
        Self::with_prepared(description, scene, settings)
    }

    /// [`Session::new`] with a scene prepared already (another ray backend, say); `scene` must
    /// be prepared from `description`.
    pub fn with_prepared(
        description: SceneDescription,
        scene: PreparedScene,
        settings: &StageSettings,
    ) -> Result<Self, crate::Error> {
        settings.validate()?;
        let driver = Driver::new(&scene, &settings.mesh, &settings.solve)?;
        Ok(Session {
            description,
            scene,
            settings: *settings,
            driver,
            cancel: CancelToken::new(),
            observer: None,
        })
    }

    /// A finished session over a saved solution (`.radsol`): render, export or save it; its
    /// settings are those it was solved with.
    pub fn from_saved(saved: SavedSolution, backend: RayBackend) -> Result<Self, crate::Error> {
        let scene = saved.prepare(backend)?;
        let settings = StageSettings::from_file(&saved.scene.settings);
        Ok(Session {
            description: saved.scene,
            scene,
            settings,
            driver: Driver::loaded(saved.mesh, saved.solution),
            cancel: CancelToken::new(),
            observer: None,
        })
    }

    /// A session that goes on from a saved solution: a checkpoint of an unfinished solve goes on
    /// where it stopped (progressive and matrix solvers: bit for bit as if it had not stopped;
    /// the hierarchical solver, solved as one step, starts over with the same seed), and a
    /// finished one is as [`Session::from_saved`]. Adaptive meshing cannot be resumed.
    pub fn resume(saved: SavedSolution, backend: RayBackend) -> Result<Self, crate::Error> {
        let Some(checkpoint) = saved.checkpoint.clone() else {
            return Self::from_saved(saved, backend);
        };
        let scene = saved.prepare(backend)?;
        let settings = StageSettings::from_file(&saved.scene.settings);
        settings.validate()?;
        let driver = Driver::resumed(&scene, saved.mesh, saved.solution, checkpoint, &settings)?;
        Ok(Session {
            description: saved.scene,
            scene,
            settings,
            driver,
            cancel: CancelToken::new(),
            observer: None,
        })
    }

    /// Calls `f` with every [`Event`] from now on (from the thread that steps the session, and
    /// from worker threads inside long steps: `f` must be cheap).
    pub fn on_event(&mut self, f: impl Fn(&Event) + Send + Sync + 'static) {
        let f: Observer = Box::new(f);
        f(&self.driver.meshed_event());
        self.observer = Some(f);
    }

    /// The token that stops this session.
    pub fn cancel_token(&self) -> CancelToken {
        self.cancel.clone()
    }

    /// One step (a shot, a sweep, an adaptive round: see the [module docs](self)).
    pub fn step(&mut self) -> Result<Status, SolveError> {
        let relay = Relay {
            observer: self.observer.as_deref(),
            cancel: &self.cancel,
        };
        self.driver
            .step(&self.scene, &self.settings.solve, &relay, &|e: &Event| relay.emit(*e))
    }

    /// Steps until `budget` has passed (checked between steps), the solve ends or is cancelled.
    pub fn run_for(&mut self, budget: Duration) -> Result<Status, SolveError> {
        let start = Instant::now();
        loop {
            let status = self.step()?;
            if status != Status::Running || start.elapsed() >= budget {
                return Ok(status);
            }
        }
    }

    /// Steps until the solve ends or is cancelled.
    pub fn run(&mut self) -> Result<Status, SolveError> {
        self.run_for(Duration::MAX)
    }

    /// The current solution and where the solve stands.
    pub fn snapshot(&self) -> Snapshot {
        let solution = self.driver.solution().into_owned();
        let mesh = self.driver.mesh();
        let displayed: Vec<Rgb> = (0..mesh.elements.len())
            .map(|e| solution.display_radiosity(mesh, e, true))
            .collect();
        Snapshot {
            vertex_radiosity: mesh.vertex_average(&displayed),
            iteration: self.driver.iterations(),
            unshot_fraction: solution.stats.unshot_fraction,
            round: self.driver.round,
            status: self.driver.status,
            solution,
        }
    }

    /// Renders `camera` from the current solution.
    pub fn render(&self, camera: &Camera, settings: &ImageSettings) -> Result<LinearImage, RenderError> {
        let solution = self.driver.solution();
        pipeline::render_image(&self.scene, Some((self.driver.mesh(), &solution)), camera, settings)
    }

    /// [`Session::render`] with the Monte Carlo modes' mean relative standard error of the
    /// pixels (`None` for deterministic modes).
    pub fn render_estimate(
        &self,
        camera: &Camera,
        settings: &ImageSettings,
    ) -> Result<(LinearImage, Option<f32>), RenderError> {
        let solution = self.driver.solution();
        pipeline::render_estimate(&self.scene, Some((self.driver.mesh(), &solution)), camera, settings)
    }

    /// Saves the current solution as a `.radsol` ([`crate::export::solution`]), atomically; an
    /// unfinished one is marked so and carries what [`Session::resume`] needs to go on.
    pub fn save(&self, path: &Path) -> Result<(), SolutionFileError> {
        let bytes = self.encode()?;
        crate::export::solution::write_atomically(path, &bytes).map_err(|source| SolutionFileError::Io {
            file: path.to_path_buf(),
            source,
        })
    }

    /// The bytes [`Session::save`] writes: a `.radsol` in memory, to send to another process
    /// ([`crate::export::solution::decode`] and [`Session::resume`] read it back).
    pub fn encode(&self) -> Result<Vec<u8>, SolutionFileError> {
        let mut description = self.description.clone();
        // The saved scene says how it was meshed and solved.
        pipeline::write_stage_settings(&mut description.settings, &self.settings);
        let checkpoint = self.driver.checkpoint();
        crate::export::solution::encode_with(
            &description,
            &self.scene,
            self.driver.mesh(),
            &self.driver.solution(),
            checkpoint.as_ref(),
        )
    }

    /// Bakes the current solution into vertex colours as the display settings show it (with
    /// the ambient term) and writes a `.glb` or `.ply` ([`crate::export`]).
    pub fn export(&self, path: &Path, exposure: crate::render::Exposure) -> Result<(), crate::Error> {
        let (baked, _) = self.bake(&Bake {
            display: self.settings.display,
            ambient: true,
            exposure,
            lightmap: None,
        });
        Ok(crate::export::write(path, &baked)?)
    }

    /// The current solution baked as `bake.display` shows it: vertex values (gathered ones
    /// where the display gathers) and, with `bake.lightmap`, a lightmap atlas whose
    /// coordinates the baked mesh carries. Write them with [`crate::export::write`] and
    /// [`LinearImage::save`].
    pub fn bake(&self, bake: &Bake) -> (crate::export::BakedMesh, Option<crate::export::lightmap::Lightmap>) {
        let (scene, mesh, solution) = (&self.scene, self.driver.mesh(), self.driver.solution());
        let gathered = pipeline::gathered_vertex_values(scene, mesh, &solution, &bake.display, bake.ambient);
        let settings = crate::export::BakeSettings {
            shading: bake.display.shading,
            ambient: bake.ambient,
            exposure: bake.exposure,
        };
        let baked = crate::export::BakedMesh::with_vertex_values(mesh, &solution, &settings, gathered.as_deref());
        match &bake.lightmap {
            None => (baked, None),
            Some(lightmap) => {
                // Texels show what the display shows: flat, Gouraud (averaged or gathered) or quadratic.
                let shown = pipeline::display_mesh(scene, mesh, &solution, &bake.display, bake.ambient);
                let map = crate::export::lightmap::Lightmap::bake_display(
                    scene,
                    mesh,
                    &shown,
                    bake.display.shading,
                    lightmap,
                );
                (baked.with_lightmap(&map), Some(map))
            }
        }
    }

    /// The scene as described (editable, serde).
    pub fn description(&self) -> &SceneDescription {
        &self.description
    }

    /// The prepared scene: surfaces, materials, lights, cameras, the ray caster.
    pub fn scene(&self) -> &PreparedScene {
        &self.scene
    }

    /// The settings of every stage.
    pub fn settings(&self) -> &StageSettings {
        &self.settings
    }

    /// The current mesh (it changes with adaptive rounds).
    pub fn mesh(&self) -> &Mesh {
        self.driver.mesh()
    }

    /// The scene's cameras, or one that frames the whole scene when it has none.
    pub fn cameras(&self) -> Vec<Camera> {
        pipeline::cameras_or_default(&self.scene)
    }

    /// Seconds spent meshing (start mesh and adaptive rounds).
    pub fn mesh_time(&self) -> Duration {
        self.driver.mesh_time
    }

    /// The mesh and the current solution, giving up the session.
    pub fn into_solved(self) -> (PreparedScene, Mesh, Solution) {
        let (mesh, solution) = self.driver.into_parts();
        (self.scene, mesh, solution)
    }

    /// The current solution, borrowed where the solver holds one (cheaper than a
    /// [`Session::snapshot`]).
    pub fn solution(&self) -> Cow<'_, Solution> {
        self.driver.solution()
    }

    /// Where the solve stands.
    pub fn status(&self) -> Status {
        self.driver.status
    }

    /// Shots or sweeps so far, over all adaptive rounds.
    pub fn iteration(&self) -> usize {
        self.driver.iterations()
    }

    /// Changes the diffuse reflectance ρ of material `material` (of the description, so a save
    /// keeps it) and goes on from the current solution instead of from zero: progressive
    /// refinement gets each changed element's difference E + ρ′H − B as unshot radiosity
    /// (negative where ρ decreased), the matrix solvers sweep on from the current B, the
    /// hierarchical solver solves again, and a loaded solution goes on by progressive
    /// refinement. Returns the number of elements changed; the status is then `Running` until
    /// the solve converges again. The new ρ is checked as a scene file's would be.
    pub fn set_reflectance(&mut self, material: &str, reflectance: [f32; 3]) -> Result<usize, SceneError> {
        let Some(k) = self.description.materials.iter().position(|m| m.name == material) else {
            let known: Vec<&str> = self.description.materials.iter().map(|m| m.name.as_str()).collect();
            return Err(SceneError::Invalid {
                location: Location::object(format!("material `{material}`")),
                kind: Invalid::UnknownMaterial {
                    name: material.to_string(),
                    known: known.join(", "),
                },
            });
        };
        let mut changed = self.description.clone();
        changed.materials[k].reflectance = reflectance;
        crate::scene::load::check_description(&changed)?;
        self.description = changed;
        let rho = Rgb::from(reflectance);
        let mut on_surface = vec![false; self.scene.surfaces.len()];
        for (m, mat) in self.scene.materials.iter_mut().enumerate() {
            if mat.name == material {
                mat.reflectance = rho;
                for (flag, surface) in on_surface.iter_mut().zip(&self.scene.surfaces) {
                    *flag |= surface.material.0 as usize == m;
                }
            }
        }
        Ok(self
            .driver
            .set_reflectance(&self.scene, &self.settings.solve, &on_surface, rho))
    }
}

/// What [`Session::bake`] makes.
#[derive(Clone, Copy, Debug)]
pub struct Bake {
    /// How element radiosities become displayed values (flat, Gouraud, quadratic).
    pub display: crate::render::ShadingSettings,
    /// Add the ambient term of an unconverged progressive solution.
    pub ambient: bool,
    /// Exposure of the 8-bit colours (vertex colours, the lightmap's PNG).
    pub exposure: crate::render::Exposure,
    /// Also bake a lightmap atlas with these settings (checked by their `validate()`).
    pub lightmap: Option<crate::export::lightmap::LightmapSettings>,
}

/// Why a checkpoint cannot be resumed.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    #[error(
        "a solve with {0} meshing cannot be resumed (its refinement rounds are not saved); use uniform or discontinuity meshing"
    )]
    Adaptive(Meshing),
    #[error("the checkpoint of a {0} solve lacks its {1}")]
    Incomplete(&'static str, &'static str),
}

/// Forwards solver progress to the observer and the cancel token to the solver.
struct Relay<'a> {
    observer: Option<&'a (dyn Fn(&Event) + Send + Sync)>,
    cancel: &'a CancelToken,
}

impl Relay<'_> {
    fn emit(&self, e: Event) {
        if let Some(f) = self.observer {
            f(&e);
        }
    }
}

impl Progress for Relay<'_> {
    fn update(&self, iteration: usize, unshot_fraction: f32) {
        self.emit(Event::Iteration {
            iteration,
            unshot_fraction,
        });
    }
    fn stage(&self, name: &str, done: f32) {
        self.emit(Event::Stage { name, done });
    }
    fn cancelled(&self) -> bool {
        self.cancel.is_cancelled()
    }
}

/// Lends an existing [`Progress`] to the driver (for [`pipeline::mesh_and_solve`]).
struct Lent<'a>(&'a dyn Progress);

impl Progress for Lent<'_> {
    fn update(&self, iteration: usize, unshot_fraction: f32) {
        self.0.update(iteration, unshot_fraction)
    }
    fn stage(&self, name: &str, done: f32) {
        self.0.stage(name, done)
    }
    fn cancelled(&self) -> bool {
        self.0.cancelled()
    }
}

/// The mesh: fixed, or under adaptive refinement.
enum MeshState {
    Fixed(Mesh),
    Refining(AdaptiveMesh),
}

impl MeshState {
    fn mesh(&self) -> &Mesh {
        match self {
            MeshState::Fixed(m) => m,
            MeshState::Refining(a) => &a.mesh,
        }
    }
}

/// The solver's state on the current mesh.
enum SolverState {
    Progressive(Box<Shooter>),
    /// The matrix (once assembled) and the sweeps on it.
    Matrix {
        matrix: Option<(FormFactorMatrix, Duration)>,
        sweeps: Option<Sweeps>,
        /// The saved solution of a resumed solve: the current one until the matrix is
        /// assembled again, then swept on from its iterate.
        resume_from: Option<Box<Solution>>,
    },
    /// Solved as one step.
    Hierarchical(Option<Solution>),
    /// Read from a file: nothing left to solve.
    Loaded(Solution),
}

/// Meshing and solving as steps, borrowing the scene per call so its owner can hold both.
pub(crate) struct Driver {
    mesh_settings: MeshSettings,
    mesh: MeshState,
    sources: Sources,
    solver: SolverState,
    /// Adaptive rounds done.
    round: usize,
    /// Iterations of the solves on earlier adaptive meshes.
    iterations_before: usize,
    mesh_time: Duration,
    status: Status,
}

impl Driver {
    pub(crate) fn new(scene: &PreparedScene, mesh: &MeshSettings, solve: &SolveSettings) -> Result<Self, SolveError> {
        let t = Instant::now();
        let start_mesh = match mesh.meshing {
            Meshing::Uniform | Meshing::Adaptive => uniform::mesh(scene, mesh.uniform),
            Meshing::Discontinuity | Meshing::DiscontinuityAdaptive => {
                discontinuity::mesh(scene, &mesh.discontinuity)?.0
            }
        };
        // Faces pressed against each other neither shoot nor receive (see `mesh::hidden`).
        let (start_mesh, _) = crate::mesh::hidden::cull(scene, start_mesh, &Default::default());
        if start_mesh.elements.is_empty() {
            return Err(SolveError::EmptyMesh);
        }
        let state = match mesh.meshing {
            Meshing::Uniform | Meshing::Discontinuity => MeshState::Fixed(start_mesh),
            Meshing::Adaptive | Meshing::DiscontinuityAdaptive => MeshState::Refining(AdaptiveMesh::new(start_mesh)),
        };
        let mesh_time = t.elapsed();
        let (sources, solver) = Self::start(scene, state.mesh(), solve);
        Ok(Driver {
            mesh_settings: *mesh,
            mesh: state,
            sources,
            solver,
            round: 0,
            iterations_before: 0,
            mesh_time,
            status: Status::Running,
        })
    }

    /// The point lights' first shot and a fresh solver on `mesh`.
    fn start(scene: &PreparedScene, mesh: &Mesh, solve: &SolveSettings) -> (Sources, SolverState) {
        let sources = Sources {
            light_irradiance: form_factor::point_light::element_irradiance(scene, mesh),
            light_power: scene.lights.iter().map(|l| l.power).sum(),
        };
        let solver = match solve::resolve_solver(solve.solver, mesh) {
            Solver::Auto | Solver::Progressive => {
                SolverState::Progressive(Box::new(Shooter::new(mesh, &sources, solve)))
            }
            Solver::Jacobi | Solver::GaussSeidel => SolverState::Matrix {
                matrix: None,
                sweeps: None,
                resume_from: None,
            },
            Solver::Hierarchical => SolverState::Hierarchical(None),
        };
        (sources, solver)
    }

    /// The solution before the first step: E + ρH_light, all of it unshot.
    fn initial_solution(&self) -> Solution {
        let (mesh, sources) = (self.mesh.mesh(), &self.sources);
        let b = sources.initial_radiosity(mesh);
        Solution {
            irradiance: sources.light_irradiance.clone(),
            direct_irradiance: sources.light_irradiance.clone(),
            light_power: sources.light_power,
            ambient: solve::ambient_term(mesh, &b),
            unshot: b.clone(),
            radiosity: b,
            stats: solve::SolveStats {
                unshot_fraction: 1.0,
                ..Default::default()
            },
        }
    }

    /// A driver over a mesh solved already.
    fn loaded(mesh: Mesh, solution: Solution) -> Self {
        Driver {
            mesh_settings: MeshSettings::default(),
            sources: Sources::none(mesh.elements.len()),
            mesh: MeshState::Fixed(mesh),
            solver: SolverState::Loaded(solution),
            round: 0,
            iterations_before: 0,
            mesh_time: Duration::ZERO,
            status: Status::Finished,
        }
    }

    /// A driver that goes on from a checkpoint; see [`Session::resume`].
    fn resumed(
        scene: &PreparedScene,
        mesh: Mesh,
        solution: Solution,
        checkpoint: Checkpoint,
        settings: &StageSettings,
    ) -> Result<Self, ResumeError> {
        if !matches!(settings.mesh.meshing, Meshing::Uniform | Meshing::Discontinuity) {
            return Err(ResumeError::Adaptive(settings.mesh.meshing));
        }
        let solve = &settings.solve;
        let (sources, fresh) = Self::start(scene, &mesh, solve);
        let solver = match fresh {
            SolverState::Progressive(_) => {
                if checkpoint.unshot_emission.len() != mesh.elements.len() {
                    return Err(ResumeError::Incomplete("progressive", "unshot emission"));
                }
                SolverState::Progressive(Box::new(Shooter::resume(
                    &mesh,
                    &sources,
                    solve,
                    &solution,
                    checkpoint.unshot_emission,
                )))
            }
            SolverState::Matrix { .. } => SolverState::Matrix {
                matrix: None,
                sweeps: None,
                resume_from: Some(Box::new(solution)),
            },
            other => other,
        };
        Ok(Driver {
            mesh_settings: settings.mesh,
            mesh: MeshState::Fixed(mesh),
            sources,
            solver,
            round: 0,
            iterations_before: 0,
            mesh_time: Duration::ZERO,
            status: Status::Running,
        })
    }

    /// Sets ρ on the elements and patches of the surfaces flagged in `on_surface` and lets the
    /// solver go on from where it stands; see [`Session::set_reflectance`].
    fn set_reflectance(
        &mut self,
        scene: &PreparedScene,
        solve: &SolveSettings,
        on_surface: &[bool],
        rho: Rgb,
    ) -> usize {
        let mesh = match &mut self.mesh {
            MeshState::Fixed(m) => m,
            MeshState::Refining(a) => &mut a.mesh,
        };
        let mut changed = Vec::new();
        for (j, e) in mesh.elements.iter_mut().enumerate() {
            if on_surface[e.surface.0 as usize] {
                e.reflectance = rho;
                changed.push(j as u32);
            }
        }
        for p in mesh.patches.iter_mut().filter(|p| on_surface[p.surface.0 as usize]) {
            p.reflectance = rho;
        }
        if changed.is_empty() {
            return 0;
        }
        let mesh = self.mesh.mesh();
        match &mut self.solver {
            SolverState::Progressive(shooter) => shooter.reflectance_changed(mesh, &changed),
            SolverState::Matrix {
                matrix: Some((f, _)),
                sweeps: Some(sweeps),
                ..
            } => sweeps.reflectance_changed(mesh, f, &self.sources),
            // Not swept yet: the sweeps start (or resume) with the new ρ.
            SolverState::Matrix { .. } => {}
            SolverState::Hierarchical(solved) => *solved = None,
            SolverState::Loaded(solution) => {
                let (sources, _) = Self::start(scene, mesh, solve);
                let unshot_emission = vec![Rgb::ZERO; mesh.elements.len()];
                let mut shooter = Shooter::resume(mesh, &sources, solve, solution, unshot_emission);
                shooter.reflectance_changed(mesh, &changed);
                self.sources = sources;
                self.solver = SolverState::Progressive(Box::new(shooter));
            }
        }
        self.status = Status::Running;
        changed.len()
    }

    /// What a saved unfinished solve needs to go on; `None` once finished.
    fn checkpoint(&self) -> Option<Checkpoint> {
        if self.status == Status::Finished {
            return None;
        }
        let unshot_emission = match &self.solver {
            SolverState::Progressive(shooter) => shooter.unshot_emission().to_vec(),
            _ => Vec::new(),
        };
        Some(Checkpoint { unshot_emission })
    }

    fn meshed_event(&self) -> Event<'static> {
        let m = self.mesh();
        Event::Meshed {
            elements: m.elements.len(),
            patches: m.patches.len(),
            vertices: m.vertices.len(),
            seconds: self.mesh_time.as_secs_f64(),
        }
    }

    pub(crate) fn mesh(&self) -> &Mesh {
        self.mesh.mesh()
    }

    /// The mesh and its solution, moved out where the state holds one.
    pub(crate) fn into_parts(self) -> (Mesh, Solution) {
        let solution = match self.solver {
            SolverState::Hierarchical(Some(solution)) | SolverState::Loaded(solution) => solution,
            _ => self.solution().into_owned(),
        };
        let mesh = match self.mesh {
            MeshState::Fixed(m) => m,
            MeshState::Refining(a) => a.mesh,
        };
        (mesh, solution)
    }

    pub(crate) fn mesh_time(&self) -> Duration {
        self.mesh_time
    }

    /// The solution of the current mesh as it stands (borrowed where the state holds one).
    pub(crate) fn solution(&self) -> Cow<'_, Solution> {
        let mesh = self.mesh.mesh();
        match &self.solver {
            SolverState::Progressive(s) => Cow::Owned(s.solution(mesh)),
            SolverState::Matrix {
                matrix: Some((f, ff_time)),
                sweeps: Some(sweeps),
                ..
            } => {
                let mut solution = sweeps.solution(mesh, f, &self.sources);
                solution.stats.form_factor_time = *ff_time;
                solution.stats.rays = f.rays;
                solution.stats.form_factor_bytes = f.bytes();
                Cow::Owned(solution)
            }
            SolverState::Matrix {
                resume_from: Some(saved),
                ..
            } => Cow::Borrowed(saved),
            SolverState::Hierarchical(Some(solution)) | SolverState::Loaded(solution) => Cow::Borrowed(solution),
            _ => Cow::Owned(self.initial_solution()),
        }
    }

    /// Shots or sweeps so far, without building the solution.
    fn iterations(&self) -> usize {
        self.iterations_before
            + match &self.solver {
                SolverState::Progressive(s) => s.stats.iterations,
                SolverState::Matrix { sweeps: Some(w), .. } => w.stats.iterations,
                SolverState::Matrix {
                    resume_from: Some(saved),
                    ..
                } => saved.stats.iterations,
                SolverState::Hierarchical(Some(s)) | SolverState::Loaded(s) => s.stats.iterations,
                _ => 0,
            }
    }

    /// One step; see [`Session::step`].
    pub(crate) fn step(
        &mut self,
        scene: &PreparedScene,
        solve: &SolveSettings,
        progress: &dyn Progress,
        sink: &dyn Fn(&Event),
    ) -> Result<Status, SolveError> {
        if self.status == Status::Finished {
            return Ok(Status::Finished);
        }
        let mesh = self.mesh.mesh();
        let stepped = match &mut self.solver {
            SolverState::Progressive(shooter) => {
                let engine = form_factor::engine(scene, mesh, solve.form_factors);
                let shot = shooter.shoot(mesh, engine.as_ref(), solve, progress);
                if shot == Shot::Shot {
                    progress.update(
                        self.iterations_before + shooter.stats.iterations,
                        shooter.stats.unshot_fraction,
                    );
                }
                (shot == Shot::Shot, shooter.stats.cancelled)
            }
            SolverState::Matrix {
                matrix,
                sweeps,
                resume_from,
            } => {
                if matrix.is_none() {
                    let t = Instant::now();
                    let engine = form_factor::engine(scene, mesh, solve.form_factors);
                    match FormFactorMatrix::assemble(mesh, engine.as_ref(), solve.matrix_memory_limit, progress) {
                        Ok(f) => *matrix = Some((f, t.elapsed())),
                        Err(SolveError::Cancelled { .. }) => {
                            self.status = Status::Cancelled;
                            return Ok(self.status);
                        }
                        Err(e) => return Err(e),
                    }
                }
                let (f, _) = matrix.as_ref().expect("assembled above");
                let sweeps = sweeps.get_or_insert_with(|| match resume_from.take() {
                    Some(saved) => Sweeps::resume(mesh, f, &self.sources, saved.radiosity, saved.stats),
                    None => Sweeps::new(mesh, f, &self.sources),
                });
                let sources = &self.sources;
                let swept = match solve.solver {
                    Solver::Jacobi => sweeps.step(mesh, f, sources, solve, progress, &mut |b, h| {
                        solve::jacobi::update(mesh, b, h)
                    }),
                    _ => sweeps.step(mesh, f, sources, solve, progress, &mut |b, _| {
                        solve::gauss_seidel::update(mesh, f, sources, b)
                    }),
                };
                if swept {
                    progress.update(
                        self.iterations_before + sweeps.stats.iterations,
                        sweeps.stats.unshot_fraction,
                    );
                }
                (swept, sweeps.stats.cancelled)
            }
            SolverState::Loaded(_) => (false, false),
            SolverState::Hierarchical(solved) => {
                if progress.cancelled() {
                    (false, true)
                } else {
                    let solution = solve::hierarchical::solve(scene, mesh, &self.sources, solve, progress);
                    let cancelled = solution.stats.cancelled;
                    *solved = Some(solution);
                    // Solved as a whole: the next step refines or finishes.
                    (!cancelled, cancelled)
                }
            }
        };
        self.status = match stepped {
            (_, true) => Status::Cancelled,
            (true, _) if !matches!(self.solver, SolverState::Hierarchical(_)) => Status::Running,
            _ => self.refine_round(scene, solve, sink)?,
        };
        if self.status != Status::Running {
            let s = self.solution();
            sink(&Event::Finished {
                iterations: self.iterations_before + s.stats.iterations,
                unshot_fraction: s.stats.unshot_fraction,
                cancelled: self.status == Status::Cancelled,
            });
        }
        Ok(self.status)
    }

    /// After a solve on the current mesh: an adaptive round (split, re-solve from scratch), or
    /// the end.
    fn refine_round(
        &mut self,
        scene: &PreparedScene,
        solve: &SolveSettings,
        sink: &dyn Fn(&Event),
    ) -> Result<Status, SolveError> {
        let adaptive = self.mesh_settings.adaptive;
        let MeshState::Refining(refining) = &self.mesh else {
            return Ok(Status::Finished);
        };
        if self.round >= adaptive.max_rounds {
            return Ok(Status::Finished);
        }
        let solution = self.solution().into_owned();
        let t = Instant::now();
        let marked = marks(scene, refining, &solution, &adaptive, solve.form_factors.seed);
        let MeshState::Refining(refining) = &mut self.mesh else {
            unreachable!("matched above")
        };
        let split = refining.refine(&marked);
        self.mesh_time += t.elapsed();
        self.round += 1;
        sink(&Event::Refined {
            round: self.round,
            split,
            elements: refining.mesh.elements.len(),
        });
        if split == 0 {
            return Ok(Status::Finished);
        }
        self.iterations_before += solution.stats.iterations;
        let (sources, solver) = Self::start(scene, &refining.mesh, solve);
        (self.sources, self.solver) = (sources, solver);
        Ok(Status::Running)
    }
}

/// The elements an adaptive round splits: those whose value differs from the interpolation
/// the criterion names.
fn marks(
    scene: &PreparedScene,
    refining: &AdaptiveMesh,
    solution: &Solution,
    adaptive: &crate::mesh::adaptive::AdaptiveSettings,
    seed: u64,
) -> Vec<bool> {
    let mesh = &refining.mesh;
    let gather = vertex_gather::settings_for(seed);
    match adaptive.criterion {
        Criterion::Quadratic => {
            // The value gathered at each centre against the quadratic prediction there from the
            // element's other nodes.
            let (nodes, node_values) = vertex_gather::gather_quadratic(scene, mesh, solution, &gather, true);
            let (observed, predicted): (Vec<Rgb>, Vec<Rgb>) = (0..mesh.elements.len())
                .map(|e| {
                    (
                        node_values[nodes.centre_node(e)],
                        nodes.centre_prediction(mesh, &node_values, e),
                    )
                })
                .unzip();
            refining.elements_to_refine_by(&observed, &predicted, adaptive)
        }
        Criterion::Gouraud(vertex_radiosity) => {
            // The element's own value (its centre's, from the solve's ray-cast kernel) against
            // the Gouraud interpolation of the (averaged or gathered) corners there.
            let values: Vec<_> = (0..mesh.elements.len())
                .map(|e| solution.display_radiosity(mesh, e, true))
                .collect();
            let display = crate::render::ShadingSettings {
                vertex_radiosity,
                seed,
                ..Default::default()
            };
            let vertex = pipeline::gouraud_vertex_values(scene, mesh, solution, &display, true)
                .unwrap_or_else(|| mesh.vertex_average(&values));
            refining.elements_to_refine_with(&values, &vertex, adaptive)
        }
    }
}

/// Meshes and solves to the end with `progress` (see [`pipeline::mesh_and_solve`]).
pub(crate) fn drive(
    scene: &PreparedScene,
    mesh: &MeshSettings,
    solve: &SolveSettings,
    progress: &dyn Progress,
) -> Result<(Mesh, Solution, Duration), SolveError> {
    let mut driver = Driver::new(scene, mesh, solve)?;
    let lent = Lent(progress);
    while driver.step(scene, solve, &lent, &|_| {})? == Status::Running {}
    let mesh_time = driver.mesh_time();
    let (mesh, solution) = driver.into_parts();
    Ok((mesh, solution, mesh_time))
}

#[cfg(test)]
mod tests;
