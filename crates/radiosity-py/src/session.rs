//! `Session`: a [`radiosity::Session`] for Python. Solving runs on a worker thread while the
//! calling thread, without the GIL, waits for it; between waits it takes the GIL to call the
//! progress callback and to check for Ctrl-C, so other Python threads run and a
//! `KeyboardInterrupt` stops the solve at its next check with the work so far kept.

use std::borrow::Cow;
use std::path::PathBuf;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, TryLockError};
use std::time::{Duration, Instant};

use numpy::ndarray::Array3;
use numpy::{IntoPyArray, PyArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use radiosity::enums::{RenderMode, Shading, VertexRadiosity};
use radiosity::export::{BakeSettings, BakedMesh, solution};
use radiosity::grid::{GridSettings, Region, WorkPlane};
use radiosity::ray::RayBackend;
use radiosity::render::Exposure;
use radiosity::solve::EnergyBalance;
use radiosity::{Event, ImageSettings, LinearImage, PreparedScene, ShadingSettings, Status, pipeline};

use crate::convert::{self, rgbs, scalars, vec3s};
use crate::errors::{RenderError, SolutionFileError, py_err, scene_error};
use crate::scene::{camera_from_py, camera_to_py};

/// What the solver last reported, for the progress callback.
#[derive(Clone, Debug, Default)]
struct Progress {
    iteration: usize,
    unshot_fraction: f32,
    stage: Option<(String, f32)>,
    round: usize,
    elements: usize,
}

/// A scene being solved, or a solved one: its mesh, solution, images, grids and files.
#[pyclass(module = "radiosity._radiosity", frozen)]
pub struct Session {
    inner: Mutex<Option<radiosity::Session>>,
    /// The session's own token, outside the lock: `cancel()` works while a solve holds it.
    cancel: radiosity::CancelToken,
    name: String,
}

fn status_name(s: Status) -> &'static str {
    match s {
        Status::Running => "running",
        Status::Finished => "finished",
        Status::Cancelled => "cancelled",
    }
}

fn closed() -> PyErr {
    PyRuntimeError::new_err("the session is closed")
}

impl Session {
    pub fn wrap(inner: radiosity::Session, name: String) -> Self {
        Session {
            cancel: inner.cancel_token(),
            inner: Mutex::new(Some(inner)),
            name,
        }
    }

    /// The session, locked; the lock is taken without the GIL so a thread holding it (a solve
    /// or a render in progress) can finish.
    fn lock<'a>(&'a self, py: Python<'_>) -> PyResult<MutexGuard<'a, Option<radiosity::Session>>> {
        let guard = self.wait_for_lock(py)?;
        if guard.is_none() {
            return Err(closed());
        }
        Ok(guard)
    }

    /// The lock, waited for without the GIL.
    fn wait_for_lock<'a>(&'a self, py: Python<'_>) -> PyResult<MutexGuard<'a, Option<radiosity::Session>>> {
        loop {
            match self.inner.try_lock() {
                Ok(guard) => return Ok(guard),
                Err(TryLockError::WouldBlock) => py.detach(|| std::thread::sleep(Duration::from_millis(2))),
                Err(TryLockError::Poisoned(_)) => return Err(closed()),
            }
        }
    }

    fn with<T>(&self, py: Python<'_>, f: impl FnOnce(&radiosity::Session) -> PyResult<T>) -> PyResult<T> {
        let guard = self.lock(py)?;
        f(guard.as_ref().ok_or_else(closed)?)
    }

    /// Runs the solve until `budget` or the end, calling `progress` every `interval`.
    fn drive(
        &self,
        py: Python<'_>,
        budget: Option<Duration>,
        progress: Option<&Bound<'_, PyAny>>,
        interval: Duration,
    ) -> PyResult<&'static str> {
        let mut guard = self.lock(py)?;
        let session = guard.as_mut().ok_or_else(closed)?;
        let shared = Arc::new(Mutex::new(Progress {
            elements: session.mesh().elements.len(),
            ..Progress::default()
        }));
        let seen = shared.clone();
        session.on_event(move |e| {
            let Ok(mut p) = seen.lock() else { return };
            match *e {
                Event::Iteration {
                    iteration,
                    unshot_fraction,
                } => {
                    p.iteration = iteration;
                    p.unshot_fraction = unshot_fraction;
                    p.stage = None;
                }
                Event::Stage { name, done } => p.stage = Some((name.to_string(), done)),
                Event::Refined { round, elements, .. } => {
                    p.round = round;
                    p.elements = elements;
                }
                Event::Meshed { elements, .. } => p.elements = elements,
                Event::Finished { .. } => {}
            }
        });
        self.cancel.reset();
        let cancel = self.cancel.clone();
        let start = Instant::now();
        let mut raised: Option<PyErr> = None;
        let mut interrupted = false;
        let done = (Mutex::new(false), Condvar::new());
        let result = std::thread::scope(|scope| {
            let worker = scope.spawn(|| {
                let r = match budget {
                    Some(b) => session.run_for(b),
                    None => session.run(),
                };
                if let Ok(mut d) = done.0.lock() {
                    *d = true;
                }
                done.1.notify_all();
                r
            });
            loop {
                let finished = py.detach(|| match done.0.lock() {
                    Ok(d) => done
                        .1
                        .wait_timeout_while(d, interval, |d| !*d)
                        .map(|(d, _)| *d)
                        .unwrap_or(true),
                    Err(_) => true,
                });
                if let Err(e) = py.check_signals() {
                    cancel.cancel();
                    if e.is_instance_of::<PyKeyboardInterrupt>(py) {
                        interrupted = true;
                    } else {
                        raised.get_or_insert(e);
                    }
                }
                if let Some(f) = progress
                    && raised.is_none()
                {
                    let p = shared.lock().map(|p| p.clone()).unwrap_or_default();
                    match progress_dict(py, &p, start.elapsed(), finished).and_then(|d| f.call1((d,))) {
                        // Returning False stops the solve, keeping its work.
                        Ok(r) if r.is_instance_of::<pyo3::types::PyBool>() && !r.is_truthy()? => cancel.cancel(),
                        Ok(_) => {}
                        Err(e) => {
                            cancel.cancel();
                            raised = Some(e);
                        }
                    }
                }
                if finished {
                    break;
                }
            }
            worker.join().map_err(|_| PyRuntimeError::new_err("the solve panicked"))
        })?;
        let status = result.map_err(py_err)?;
        if let Some(e) = raised {
            return Err(e);
        }
        if interrupted {
            let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
            PyErr::warn(
                py,
                &category,
                c"interrupted: the solve stopped and keeps its work so far (with the ambient term); run() goes on",
                1,
            )?;
        }
        Ok(status_name(status))
    }
}

fn progress_dict<'py>(
    py: Python<'py>,
    p: &Progress,
    elapsed: Duration,
    finished: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("iteration", p.iteration)?;
    d.set_item("unshot_fraction", p.unshot_fraction)?;
    d.set_item("elements", p.elements)?;
    d.set_item("round", p.round)?;
    d.set_item("stage", p.stage.as_ref().map(|s| s.0.clone()))?;
    d.set_item("stage_done", p.stage.as_ref().map(|s| s.1))?;
    d.set_item("seconds", elapsed.as_secs_f64())?;
    d.set_item("finished", finished)?;
    Ok(d)
}

/// The image keyword arguments of `render`, checked.
pub struct ImageArgs {
    pub settings: ImageSettings,
    /// Shading and vertex values given for this image (else the solve's display settings).
    shading: Option<Shading>,
    vertex_radiosity: Option<VertexRadiosity>,
    pub with_error: bool,
}

fn parse<T: std::str::FromStr<Err = String>>(key: &str, v: &Bound<'_, PyAny>) -> PyResult<T> {
    let text: String = v
        .extract()
        .map_err(|_| scene_error(format!("{key} must be a name (a str)")))?;
    text.parse().map_err(|e: String| scene_error(format!("{key}: {e}")))
}

impl ImageArgs {
    pub fn from_py(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let mut s = ImageSettings::default();
        let (mut shading, mut vertex_radiosity, mut with_error) = (None, None, false);
        if let Some(kw) = kwargs {
            for (k, v) in kw.iter() {
                let key: String = k.extract()?;
                if v.is_none() {
                    continue;
                }
                let count = |v: &Bound<'_, PyAny>| -> PyResult<u32> {
                    v.extract::<u32>()
                        .map_err(|_| scene_error(format!("{key} must be a whole number ≥ 0, got {v}")))
                };
                match key.as_str() {
                    "mode" => s.mode = parse::<RenderMode>(&key, &v)?,
                    "width" => s.width = count(&v)?,
                    "height" => s.height = count(&v)?,
                    "supersampling" => s.supersampling = count(&v)?,
                    "edge_supersampling" => s.edge_supersampling = count(&v)?,
                    "spp" => s.path_samples = count(&v)?,
                    "gather_rays" => s.gather_rays = count(&v)?,
                    "ambient" => s.ambient = v.extract()?,
                    "show_mesh" => s.show_mesh = v.extract()?,
                    "shading" => shading = Some(parse::<Shading>(&key, &v)?),
                    "vertex_radiosity" => vertex_radiosity = Some(parse::<VertexRadiosity>(&key, &v)?),
                    "with_error" => with_error = v.extract()?,
                    other => {
                        return Err(scene_error(format!(
                            "unknown image setting `{other}`; image settings are mode, width, height, supersampling, edge_supersampling, spp, gather_rays, shading, vertex_radiosity, ambient, show_mesh, with_error"
                        )));
                    }
                }
            }
        }
        s.check_memory().map_err(py_err)?;
        Ok(ImageArgs {
            settings: s,
            shading,
            vertex_radiosity,
            with_error,
        })
    }

    /// The image settings with the solve's display settings, where this image gives none.
    pub fn with_display(&self, mut display: ShadingSettings) -> ImageSettings {
        if let Some(v) = self.shading {
            display.shading = v;
        }
        if let Some(v) = self.vertex_radiosity {
            display.vertex_radiosity = v;
        }
        self.settings.with_display(&display)
    }
}

/// A camera by name (or the first one, or the framing default) or given from Python.
pub fn pick_camera(scene: &PreparedScene, camera: Option<&Bound<'_, PyAny>>) -> PyResult<radiosity::Camera> {
    match camera {
        None => Ok(pipeline::cameras_or_default(scene).remove(0)),
        Some(c) => match c.extract::<String>() {
            Ok(name) => {
                if name == "all" {
                    return Err(scene_error("render one camera at a time (got `all`)"));
                }
                Ok(pipeline::select_cameras(scene, Some(&name)).map_err(py_err)?.remove(0))
            }
            Err(_) => camera_from_py(c),
        },
    }
}

/// An image as an (h, w, 3) float32 array of linear radiance, W/(m²·sr); with the relative
/// standard error when asked.
pub fn image_result(py: Python<'_>, image: LinearImage, error: Option<f32>, with_error: bool) -> PyResult<Py<PyAny>> {
    let (w, h) = (image.width as usize, image.height as usize);
    let mut flat = Vec::with_capacity(3 * w * h);
    for p in &image.pixels {
        flat.extend_from_slice(&p.to_array());
    }
    let array = Array3::from_shape_vec((h, w, 3), flat)
        .expect("3 values per pixel")
        .into_pyarray(py)
        .into_any()
        .unbind();
    if with_error {
        Ok((array, error).into_pyobject(py)?.into_any().unbind())
    } else {
        Ok(array)
    }
}

/// A grid's error as the Python exception.
fn grid_error(e: radiosity::grid::GridError) -> PyErr {
    RenderError::new_err(crate::errors::message(&e))
}

/// The grid settings of a plane (`"y=0.8"`), a spacing and an optional region, with the
/// default sampling.
fn grid_settings(plane: &str, spacing: f32, region: Option<(f32, f32, f32, f32)>) -> PyResult<GridSettings> {
    let plane: WorkPlane = plane.parse().map_err(grid_error)?;
    Ok(GridSettings {
        region: region.map(|(u0, v0, u1, v1)| Region { u0, v0, u1, v1 }),
        ..GridSettings::new(plane, spacing)
    })
}

/// What a pickled session holds: its `.radsol` bytes and its name.
type Pickled<'py> = (Bound<'py, PyBytes>, String);

fn rgb_tuple(c: radiosity::Rgb) -> (f32, f32, f32) {
    (c.x, c.y, c.z)
}

#[pymethods]
impl Session {
    /// Changes a material's diffuse reflectance and goes on from the current solution (the
    /// difference as unshot radiosity); returns the number of elements changed.
    fn set_reflectance(&self, py: Python<'_>, material: &str, reflectance: [f32; 3]) -> PyResult<usize> {
        let mut guard = self.lock(py)?;
        let session = guard.as_mut().ok_or_else(closed)?;
        session.set_reflectance(material, reflectance).map_err(py_err)
    }

    /// One step: a progressive shot, a matrix sweep, the hierarchical solve or an adaptive
    /// round. Returns the status: `running`, `finished` or `cancelled`.
    fn step(&self, py: Python<'_>) -> PyResult<&'static str> {
        let mut guard = self.lock(py)?;
        let session = guard.as_mut().ok_or_else(closed)?;
        self.cancel.reset();
        let status = py.detach(|| session.step()).map_err(py_err)?;
        Ok(status_name(status))
    }

    /// Solves until the end, `timeout` seconds, a `cancel()`, a Ctrl-C (which keeps the work
    /// so far and warns) or a progress callback that returns `False` (or raises: the exception
    /// is re-raised after the solve stops). `progress(info)` gets a dict every `interval`
    /// seconds: iteration, unshot_fraction, elements, round, stage, stage_done, seconds,
    /// finished. Returns the status.
    #[pyo3(signature = (progress=None, timeout=None, interval=0.1))]
    fn run(
        &self,
        py: Python<'_>,
        progress: Option<&Bound<'_, PyAny>>,
        timeout: Option<f64>,
        interval: f64,
    ) -> PyResult<&'static str> {
        let budget = match timeout {
            None => None,
            Some(t) if t.is_finite() && t >= 0.0 => Some(Duration::from_secs_f64(t)),
            Some(t) => return Err(scene_error(format!("timeout {t} must be a number of seconds ≥ 0"))),
        };
        if !(interval.is_finite() && interval > 0.0) {
            return Err(scene_error(format!("interval {interval} must be positive seconds")));
        }
        self.drive(py, budget, progress, Duration::from_secs_f64(interval.min(60.0)))
    }

    /// Asks a solve in progress (on another thread) to stop at its next check.
    fn cancel(&self) {
        self.cancel.cancel();
    }

    /// `running`, `finished` or `cancelled`.
    #[getter]
    fn status(&self, py: Python<'_>) -> PyResult<&'static str> {
        self.with(py, |s| Ok(status_name(s.status())))
    }

    /// Shots or sweeps so far.
    #[getter]
    fn iteration(&self, py: Python<'_>) -> PyResult<usize> {
        self.with(py, |s| Ok(s.iteration()))
    }

    /// Unshot (progressive) or residual (matrix) power over emitted power.
    #[getter]
    fn unshot_fraction(&self, py: Python<'_>) -> PyResult<f32> {
        self.with(py, |s| Ok(s.solution().stats.unshot_fraction))
    }

    /// The unshot fraction after each iteration, (iterations,) float32.
    #[getter]
    fn history<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let h = self.with(py, |s| Ok(s.solution().stats.history.clone()))?;
        Ok(scalars(py, h).into_any())
    }

    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// The settings the scene is solved with, as a `[settings]` dict.
    #[getter]
    fn settings(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let file = self.with(py, |s| {
            let mut file = s.description().settings.clone();
            pipeline::write_stage_settings(&mut file, s.settings());
            Ok(file)
        })?;
        convert::settings_to_py(py, &file)
    }

    /// Element radiosity B, (n, 3) float32, W/m² (emission included, no ambient term).
    #[getter]
    fn radiosity<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.with(py, |s| Ok(rgbs(py, &s.solution().radiosity)))
    }

    /// Element irradiance H, (n, 3) float32, W/m²: B = E + ρH.
    #[getter]
    fn irradiance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.with(py, |s| Ok(rgbs(py, &s.solution().irradiance)))
    }

    /// The direct part of H (from emitters and point/spot lights), (n, 3) float32, W/m².
    #[getter]
    fn direct_irradiance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.with(py, |s| Ok(rgbs(py, &s.solution().direct_irradiance)))
    }

    /// Unshot radiosity ΔB (progressive) or the residual (matrix solvers), (n, 3), W/m².
    #[getter]
    fn unshot<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.with(py, |s| Ok(rgbs(py, &s.solution().unshot)))
    }

    /// The ambient term (Cohen et al. 1988), (3,) W/m²: B + ρ·ambient displays an
    /// unconverged solution at about its final brightness.
    #[getter]
    fn ambient<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let a = self.with(py, |s| Ok(s.solution().ambient))?;
        Ok(scalars(py, a.to_array().to_vec()).into_any())
    }

    /// Element areas, (n,) float32, m².
    #[getter]
    fn areas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let a = self.with(py, |s| Ok(s.mesh().elements.iter().map(|e| e.area).collect()))?;
        Ok(scalars(py, a).into_any())
    }

    /// Element centroids, (n, 3) float32, m.
    #[getter]
    fn centroids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.with(py, |s| {
            let e = &s.mesh().elements;
            Ok(vec3s(py, e.iter().map(|e| e.center.to_array())))
        })
    }

    /// Element unit normals, (n, 3) float32.
    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.with(py, |s| {
            let e = &s.mesh().elements;
            Ok(vec3s(py, e.iter().map(|e| e.normal.to_array())))
        })
    }

    /// Element reflectance ρ, (n, 3) float32.
    #[getter]
    fn reflectance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.with(py, |s| {
            let e = &s.mesh().elements;
            Ok(vec3s(py, e.iter().map(|e| e.reflectance.to_array())))
        })
    }

    /// Element emission E, (n, 3) float32, W/m².
    #[getter]
    fn emission<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        self.with(py, |s| {
            let e = &s.mesh().elements;
            Ok(vec3s(py, e.iter().map(|e| e.emission.to_array())))
        })
    }

    /// The patch (shooter) and the scene surface of each element, (n,) uint32 each.
    #[getter]
    fn element_ids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let (patch, surface) = self.with(py, |s| {
            let e = &s.mesh().elements;
            Ok((
                e.iter().map(|e| e.patch.0).collect::<Vec<u32>>(),
                e.iter().map(|e| e.surface.0).collect::<Vec<u32>>(),
            ))
        })?;
        let d = PyDict::new(py);
        d.set_item("patch", patch.into_pyarray(py))?;
        d.set_item("surface", surface.into_pyarray(py))?;
        Ok(d)
    }

    /// The mesh for display, ready for matplotlib, trimesh or pyvista: `vertices` (v, 3) m,
    /// `triangles` (t, 3) uint32, `normals` (v, 3), `radiosity` (v, 3) W/m² (displayed
    /// values: Gouraud vertex values, or each element's own with `shading="flat"`) and the
    /// element of each triangle.
    #[pyo3(signature = (shading=None, ambient=true))]
    fn display_mesh<'py>(&self, py: Python<'py>, shading: Option<&str>, ambient: bool) -> PyResult<Bound<'py, PyDict>> {
        let shading = shading
            .map(|s| s.parse::<Shading>().map_err(|e| scene_error(format!("shading: {e}"))))
            .transpose()?;
        let baked = self.with(py, |s| {
            let mut display = s.settings().display;
            if let Some(v) = shading {
                display.shading = v;
            }
            Ok(py.detach(|| {
                let (scene, mesh, solution) = (s.scene(), s.mesh(), s.solution());
                let gathered = pipeline::gathered_vertex_values(scene, mesh, &solution, &display, ambient);
                let settings = BakeSettings {
                    shading: display.shading,
                    ambient,
                    exposure: Exposure::Auto,
                };
                BakedMesh::with_vertex_values(mesh, &solution, &settings, gathered.as_deref())
            }))
        })?;
        let triangles = baked.triangles();
        let t = triangles.len() / 3;
        let d = PyDict::new(py);
        d.set_item("vertices", vec3s(py, baked.positions.iter().copied()))?;
        d.set_item(
            "triangles",
            numpy::ndarray::Array2::from_shape_vec((t, 3), triangles)
                .expect("3 corners per triangle")
                .into_pyarray(py),
        )?;
        d.set_item("normals", vec3s(py, baked.normals.iter().copied()))?;
        d.set_item("radiosity", rgbs(py, &baked.radiosity))?;
        Ok(d)
    }

    /// The scene's cameras (or one framing the scene when it has none), as dicts.
    #[getter]
    fn _cameras(&self, py: Python<'_>) -> PyResult<Vec<Py<PyAny>>> {
        let cameras = self.with(py, |s| Ok(s.cameras()))?;
        cameras.iter().map(|c| camera_to_py(py, c)).collect()
    }

    /// An image, (height, width, 3) float32 linear radiance W/(m²·sr), of `camera` (a name, a
    /// `Camera`, or `None` for the first), with the image settings of the package's `render`.
    #[pyo3(signature = (camera=None, image=None))]
    fn _render(
        &self,
        py: Python<'_>,
        camera: Option<&Bound<'_, PyAny>>,
        image: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Py<PyAny>> {
        let args = ImageArgs::from_py(image)?;
        let (image, error) = self.with(py, |s| {
            let camera = pick_camera(s.scene(), camera)?;
            let settings = args.with_display(s.settings().display);
            py.detach(|| s.render_estimate(&camera, &settings)).map_err(py_err)
        })?;
        image_result(py, image, error, args.with_error)
    }

    /// Illuminance (irradiance) on a work plane such as `"y=0.8"`: points `spacing` m apart
    /// over `region` (u0, v0, u1, v1), or the scene's bounds; `rows` (start, stop) computes a
    /// band of rows with the values the whole grid has there. Returns a dict of arrays: `u`,
    /// `v`, `points` (rows, cols, 3), `illuminance` and `direct` (rows, cols, 3), `luminance`
    /// (rows, cols), `inside` (rows, cols) and `units` ("lx" or "W/m²").
    #[pyo3(signature = (plane, spacing=0.25, region=None, light_rays=16, gather_rays=256, ambient=true, rows=None))]
    #[allow(clippy::too_many_arguments)]
    fn grid<'py>(
        &self,
        py: Python<'py>,
        plane: &str,
        spacing: f32,
        region: Option<(f32, f32, f32, f32)>,
        light_rays: u32,
        gather_rays: u32,
        ambient: bool,
        rows: Option<(usize, usize)>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let base = grid_settings(plane, spacing, region)?;
        let grid = self.with(py, |s| {
            let settings = GridSettings {
                light_rays,
                gather_rays,
                ambient,
                shading: s.settings().display.shading,
                seed: s.settings().display.seed,
                ..base
            };
            settings.validate().map_err(grid_error)?;
            let range = rows.map_or(0..usize::MAX, |(a, b)| a..b);
            py.detach(|| radiosity::grid::illuminance_grid_rows(s.scene(), s.mesh(), &s.solution(), &settings, range))
                .map_err(grid_error)
        })?;
        let (r, c) = (grid.rows(), grid.columns());
        let grid3 = |values: Vec<[f32; 3]>| -> PyResult<Bound<'py, PyAny>> {
            let flat: Vec<f32> = values.into_iter().flatten().collect();
            Ok(Array3::from_shape_vec((r, c, 3), flat)
                .expect("3 values per point")
                .into_pyarray(py)
                .into_any())
        };
        let d = PyDict::new(py);
        d.set_item("plane", plane.to_string())?;
        d.set_item("u", grid.u.clone().into_pyarray(py))?;
        d.set_item("v", grid.v.clone().into_pyarray(py))?;
        d.set_item("points", grid3(grid.points.iter().map(|p| p.to_array()).collect())?)?;
        d.set_item(
            "illuminance",
            grid3(grid.values.iter().map(|p| p.to_array()).collect())?,
        )?;
        d.set_item("direct", grid3(grid.direct.iter().map(|p| p.to_array()).collect())?)?;
        let luminance: Vec<f32> = (0..grid.points.len()).map(|i| grid.scalar(i)).collect();
        d.set_item(
            "luminance",
            numpy::ndarray::Array2::from_shape_vec((r, c), luminance)
                .expect("one value per point")
                .into_pyarray(py),
        )?;
        d.set_item(
            "inside",
            numpy::ndarray::Array2::from_shape_vec((r, c), grid.inside.clone())
                .expect("one value per point")
                .into_pyarray(py),
        )?;
        d.set_item("units", grid.units.symbol())?;
        Ok(d)
    }

    /// `(columns, rows)` of the grid `grid` makes for these arguments, without computing it.
    #[pyo3(signature = (plane, spacing=0.25, region=None))]
    fn grid_shape(
        &self,
        py: Python<'_>,
        plane: &str,
        spacing: f32,
        region: Option<(f32, f32, f32, f32)>,
    ) -> PyResult<(usize, usize)> {
        let settings = grid_settings(plane, spacing, region)?;
        self.with(py, |s| {
            radiosity::grid::point_count(&settings, s.scene().bounds).map_err(grid_error)
        })
    }

    /// Where the emitted power went, W per channel: `emitted` = `absorbed` + `unshot` +
    /// `escaped` (through openings: rays toward no surface) + `deficit` (the form factors'
    /// discretisation error), and `radiated` (Σ B·A); each also as a fraction of the emitted
    /// power (`*_fraction`, channel sums), and `warning`, the CLI's hint when the deficit
    /// exceeds 1 % (else `None`).
    #[getter]
    fn energy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let b = self.with(py, |s| {
            Ok(py.detach(|| EnergyBalance::of(s.scene(), s.mesh(), &s.solution())))
        })?;
        let d = PyDict::new(py);
        for (key, value) in [
            ("emitted", b.emitted),
            ("absorbed", b.absorbed),
            ("unshot", b.unshot),
            ("escaped", b.escaped),
            ("deficit", b.deficit),
            ("radiated", b.radiated),
        ] {
            d.set_item(key, rgb_tuple(value))?;
            if key != "emitted" {
                d.set_item(format!("{key}_fraction"), b.percent(value) / 100.0)?;
            }
        }
        d.set_item("warning", b.deficit_warning())?;
        Ok(d)
    }

    /// The CLI's summary of the solve (mesh, form factors, solver, energy).
    fn summary(&self, py: Python<'_>) -> PyResult<String> {
        self.with(py, |s| {
            Ok(py.detach(|| {
                let solution = s.solution();
                let balance = EnergyBalance::of(s.scene(), s.mesh(), &solution);
                pipeline::summary(s.mesh(), &solution, &s.settings().solve, &balance)
            }))
        })
    }

    /// Counts: elements, patches, vertices.
    #[getter]
    fn counts(&self, py: Python<'_>) -> PyResult<std::collections::HashMap<&'static str, usize>> {
        self.with(py, |s| {
            let m = s.mesh();
            Ok(std::collections::HashMap::from([
                ("elements", m.elements.len()),
                ("patches", m.patches.len()),
                ("vertices", m.vertices.len()),
            ]))
        })
    }

    /// Saves the solution as a `.radsol`, atomically; an unfinished one can be resumed.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        self.with(py, |s| py.detach(|| s.save(&path)).map_err(py_err))
    }

    /// The `.radsol` bytes `save` writes (how a session crosses to other processes).
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = self.with(py, |s| py.detach(|| s.encode()).map_err(py_err))?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// A session from `.radsol` bytes: finished, or going on where an unfinished one stopped.
    #[staticmethod]
    #[pyo3(signature = (data, name="solution"))]
    fn from_bytes(py: Python<'_>, data: &[u8], name: &str) -> PyResult<Session> {
        let inner = py
            .detach(|| -> Result<_, radiosity::Error> {
                let saved = solution::decode(data)?;
                radiosity::Session::resume(saved, RayBackend::DEFAULT)
            })
            .map_err(py_err)?;
        Ok(Session::wrap(inner, name.to_string()))
    }

    /// A session from a `.radsol` file (see `from_bytes`).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Session> {
        let name = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("solution")
            .to_string();
        let inner = py
            .detach(|| -> Result<_, radiosity::Error> {
                let saved = solution::read(&path)?;
                radiosity::Session::resume(saved, RayBackend::DEFAULT)
            })
            .map_err(|e| {
                let err = py_err(e);
                SolutionFileError::new_err(err.to_string())
            })?;
        Ok(Session::wrap(inner, name))
    }

    /// Bakes the solution into vertex colours and writes a `.glb` or `.ply` (as `radiosity
    /// export`); with `lightmap`, also an atlas beside it (`.lightmap.exr`, and in a `.glb` as
    /// TEXCOORD_1 with an embedded sRGB PNG). Returns what was written, with the atlas's fill
    /// rate and seam mismatch.
    #[pyo3(signature = (path, exposure="auto", shading=None, ambient=true, lightmap=false, texels_per_metre=128.0, lightmap_padding=2))]
    #[allow(clippy::too_many_arguments)]
    fn export<'py>(
        &self,
        py: Python<'py>,
        path: PathBuf,
        exposure: &str,
        shading: Option<&str>,
        ambient: bool,
        lightmap: bool,
        texels_per_metre: f32,
        lightmap_padding: u32,
    ) -> PyResult<Bound<'py, PyDict>> {
        use radiosity::export::lightmap::LightmapSettings;
        use radiosity::output::{self, EXPORT_EXTENSIONS};
        let exposure: Exposure = exposure
            .parse()
            .map_err(|e: String| scene_error(format!("exposure: {e}")))?;
        let shading = shading
            .map(|s| s.parse::<Shading>().map_err(|e| scene_error(format!("shading: {e}"))))
            .transpose()?;
        output::check(&path, "an export", &["glb", "ply"], &[]).map_err(py_err)?;
        debug_assert!(EXPORT_EXTENSIONS.contains(&"glb"));
        let map_path = path.with_extension("lightmap.exr");
        let lightmap = if lightmap {
            let settings = LightmapSettings {
                texels_per_metre,
                padding: lightmap_padding,
                ..Default::default()
            };
            settings
                .validate()
                .map_err(|e| scene_error(crate::errors::message(&e)))?;
            output::check(&map_path, "a lightmap", &["exr"], &[]).map_err(py_err)?;
            Some(settings)
        } else {
            None
        };
        let d = PyDict::new(py);
        self.with(py, |s| {
            let mut display = s.settings().display;
            if let Some(v) = shading {
                display.shading = v;
            }
            let bake = radiosity::session::Bake {
                display,
                ambient,
                exposure,
                lightmap,
            };
            let (baked, map) = py.detach(|| s.bake(&bake));
            if let Some(map) = &map {
                py.detach(|| map.image.save(&map_path, Exposure::Auto))
                    .map_err(py_err)?;
                let st = &map.stats;
                d.set_item("lightmap", map_path.clone())?;
                d.set_item("lightmap_size", (map.image.width, map.image.height))?;
                d.set_item("charts", st.charts)?;
                d.set_item("texels_per_metre", st.texels_per_metre)?;
                d.set_item("fill_rate", st.fill_rate)?;
                d.set_item("seam_mismatch", st.seam_mismatch)?;
                d.set_item("seam_mismatch_unstitched", st.seam_mismatch_unstitched)?;
            }
            py.detach(|| radiosity::export::write(&path, &baked)).map_err(py_err)?;
            d.set_item("path", path.clone())?;
            d.set_item("vertices", baked.positions.len())?;
            d.set_item("faces", baked.faces.len())?;
            d.set_item("exposure_scale", baked.exposure_scale)?;
            Ok(())
        })?;
        Ok(d)
    }

    /// Drops the mesh and solution now (also on leaving a `with` block).
    fn close(&self, py: Python<'_>) {
        self.cancel.cancel();
        if let Ok(mut guard) = self.wait_for_lock(py) {
            guard.take();
        }
    }

    #[getter]
    fn closed(&self, py: Python<'_>) -> bool {
        self.wait_for_lock(py).map(|g| g.is_none()).unwrap_or(true)
    }

    fn __enter__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    #[pyo3(signature = (*_args))]
    fn __exit__(&self, py: Python<'_>, _args: &Bound<'_, pyo3::types::PyTuple>) -> bool {
        self.close(py);
        false
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        match self.with(py, |s| {
            let m = s.mesh();
            let solution: Cow<'_, radiosity::Solution> = s.solution();
            Ok(format!(
                "Session('{}': {} solver, {} elements in {} patches, {} iterations, {}, unshot {:.3} %)",
                self.name,
                s.settings().solve.solver,
                m.elements.len(),
                m.patches.len(),
                s.iteration(),
                status_name(s.status()),
                100.0 * solution.stats.unshot_fraction
            ))
        }) {
            Ok(text) => text,
            Err(_) => format!("Session('{}': closed)", self.name),
        }
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Pickled<'py>)> {
        let py = slf.py();
        let this = slf.get();
        let rebuild = py.get_type::<Session>().getattr("from_bytes")?;
        Ok((rebuild, (this.to_bytes(py)?, this.name.clone())))
    }
}
