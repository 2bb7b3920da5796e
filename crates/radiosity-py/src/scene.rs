//! `Scene`: an editable scene description (from a file, a built-in name, a dict or numpy
//! arrays) with its settings; `solve` starts a [`crate::session::Session`] on it.

use std::collections::HashMap;
use std::path::Path;

use numpy::{PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use radiosity::enums::RenderMode;
use radiosity::ray::RayBackend;
use radiosity::scene::description::{CameraDesc, MaterialDesc, ObjectDesc, Settings, Shape, Transform};
use radiosity::scene::{self, SceneDescription};
use radiosity::{PreparedScene, StageSettings, pipeline};
use serde_json::Value;

use crate::convert;
use crate::errors::{py_err, scene_error};
use crate::session::{self, ImageArgs};

/// A scene description with its settings: what a scene file holds. Immutable: the `with_*`
/// methods return a new scene.
#[pyclass(module = "radiosity._radiosity", frozen)]
#[derive(Clone)]
pub struct Scene {
    pub description: SceneDescription,
    pub name: String,
    /// A target element count for the uniform mesh (`size=`), for scenes that are not generated.
    pub mesh_target: Option<usize>,
}

/// A camera given from Python: any object with `position`, `look_at`, `up`, `fov_deg` and
/// `name` attributes (the package's `Camera`).
pub fn camera_from_py(camera: &Bound<'_, PyAny>) -> PyResult<radiosity::Camera> {
    let vec = |attr: &str| -> PyResult<glam::Vec3> {
        let v: [f32; 3] = camera
            .getattr(attr)?
            .extract()
            .map_err(|_| scene_error(format!("camera.{attr} must be three numbers (x, y, z in metres)")))?;
        if v.iter().any(|x| !x.is_finite()) {
            return Err(scene_error(format!("camera.{attr} {v:?} is not finite")));
        }
        Ok(glam::Vec3::from(v))
    };
    let fov_deg: f32 = camera.getattr("fov_deg")?.extract()?;
    let name: String = camera.getattr("name")?.extract()?;
    let (position, look_at, up) = (vec("position")?, vec("look_at")?, vec("up")?);
    if !(fov_deg > 0.0 && fov_deg < 180.0) {
        return Err(scene_error(format!(
            "camera `{name}`: fov_deg {fov_deg} is outside (0, 180) degrees"
        )));
    }
    if (look_at - position).length_squared() == 0.0 {
        return Err(scene_error(format!("camera `{name}`: look_at equals position")));
    }
    if (look_at - position).cross(up).length_squared() == 0.0 {
        return Err(scene_error(format!(
            "camera `{name}`: up is parallel to the view direction"
        )));
    }
    Ok(radiosity::Camera {
        name,
        position,
        look_at,
        up,
        fov_deg,
    })
}

pub fn camera_to_py(py: Python<'_>, c: &radiosity::Camera) -> PyResult<Py<PyAny>> {
    let d = PyDict::new(py);
    d.set_item("name", &c.name)?;
    d.set_item("position", c.position.to_array())?;
    d.set_item("look_at", c.look_at.to_array())?;
    d.set_item("up", c.up.to_array())?;
    d.set_item("fov_deg", c.fov_deg)?;
    Ok(d.into_any().unbind())
}

impl Scene {
    /// The scene with `overrides` (a `[settings]` key → value dict) applied and checked as a
    /// scene file's settings are; `size` and `matrix_memory_gib` are taken out by the caller.
    fn overridden(&self, overrides: &HashMap<String, Value>) -> PyResult<(SceneDescription, Vec<String>)> {
        let mut desc = self.description.clone();
        let warnings = apply_settings(&mut desc.settings, overrides)?;
        scene::load::check_description(&desc).map_err(py_err)?;
        Ok((desc, warnings))
    }
}

/// Applies `[settings]` overrides by key: each value is checked on its own, so an error names
/// its key. An element size alone raises the patch size to it (as on the command line).
pub fn apply_settings(settings: &mut Settings, overrides: &HashMap<String, Value>) -> PyResult<Vec<String>> {
    let mut warnings = Vec::new();
    let mut table = serde_json::to_value(&*settings).map_err(|e| scene_error(e.to_string()))?;
    let known: Vec<&str> = radiosity::options::OPTIONS.iter().map(|o| o.key).collect();
    let mut keys: Vec<&String> = overrides.keys().collect();
    keys.sort();
    for key in keys {
        if !known.contains(&key.as_str()) {
            return Err(scene_error(format!(
                "unknown setting `{key}`; settings are {}, size and matrix_memory_gib",
                known.join(", ")
            )));
        }
        let value = &overrides[key];
        table[key.as_str()] = value.clone();
        serde_json::from_value::<Settings>(table.clone())
            .map_err(|e| scene_error(format!("setting `{key}` = {value}: {e}")))?;
    }
    let mut new: Settings = serde_json::from_value(table).map_err(|e| scene_error(e.to_string()))?;
    match (
        overrides.contains_key("element_size"),
        overrides.contains_key("patch_size"),
    ) {
        (true, true) if new.patch_size < new.element_size => {
            return Err(scene_error(format!(
                "patch_size {} is smaller than element_size {}: a patch is cut into elements, so its edge must be at least the element's",
                new.patch_size, new.element_size
            )));
        }
        (true, false) if new.patch_size < new.element_size => {
            warnings.push(format!(
                "element_size {} is larger than the scene's patch_size {}: patch size raised to it",
                new.element_size, new.patch_size
            ));
            new.patch_size = new.element_size;
        }
        _ => {}
    }
    *settings = new;
    Ok(warnings)
}

/// Python keyword arguments as JSON values by key.
pub fn kwargs_to_json(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<HashMap<String, Value>> {
    let mut out = HashMap::new();
    if let Some(kw) = kwargs {
        for (k, v) in kw.iter() {
            let key: String = k.extract()?;
            if v.is_none() {
                continue;
            }
            let value = convert::py_to_json(&key, &v)?;
            out.insert(key, value);
        }
    }
    Ok(out)
}

fn warn_all(py: Python<'_>, warnings: &[String]) -> PyResult<()> {
    for w in warnings {
        let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
        PyErr::warn(py, &category, &std::ffi::CString::new(w.as_str())?, 2)?;
    }
    Ok(())
}

/// The rows of a float array as 3-vectors, with array-and-index errors.
fn rows3(name: &str, a: &PyReadonlyArray2<'_, f64>) -> PyResult<Vec<[f32; 3]>> {
    let view = a.as_array();
    if view.ncols() != 3 {
        return Err(scene_error(format!(
            "{name} must have shape (n, 3), got (n, {})",
            view.ncols()
        )));
    }
    let mut out = Vec::with_capacity(view.nrows());
    for (i, row) in view.rows().into_iter().enumerate() {
        for (k, x) in row.iter().enumerate() {
            if !x.is_finite() {
                return Err(scene_error(format!(
                    "{name}[{i}, {k}] is {x}: every value must be finite"
                )));
            }
        }
        out.push([row[0] as f32, row[1] as f32, row[2] as f32]);
    }
    Ok(out)
}

#[pymethods]
impl Scene {
    /// A scene file (.toml, .json), a mesh file with emitters (.obj, .gltf, .glb) or a
    /// built-in scene by name; `size` is a generated scene's element count (`office`) or any
    /// other scene's target element count for its uniform mesh.
    #[staticmethod]
    #[pyo3(signature = (spec, size=None))]
    fn load(py: Python<'_>, spec: &str, size: Option<usize>) -> PyResult<Scene> {
        use radiosity::scene::builtin::GENERATED_SCENES;
        let path = Path::new(spec);
        if path.extension().is_some() || path.exists() {
            let loaded = py.detach(|| scene::load_file_with_warnings(path)).map_err(py_err)?;
            warn_all(py, &loaded.warnings)?;
            let name = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
            return Ok(Scene {
                description: loaded.description,
                name,
                mesh_target: size,
            });
        }
        if GENERATED_SCENES.iter().any(|(name, _)| *name == spec) {
            let description = py
                .detach(|| scene::builtin::builtin_sized(spec, size))
                .map_err(py_err)?;
            return Ok(Scene {
                description,
                name: spec.to_string(),
                mesh_target: None,
            });
        }
        Ok(Scene {
            description: scene::builtin::builtin(spec).map_err(py_err)?,
            name: spec.to_string(),
            mesh_target: size,
        })
    }

    /// A scene from the JSON text of a scene-file dict (`Scene.from_dict` in Python).
    #[staticmethod]
    #[pyo3(signature = (text, name="dict"))]
    fn _from_json(text: &str, name: &str) -> PyResult<Scene> {
        let description = scene::load::parse_json(text, None).map_err(py_err)?;
        Ok(Scene {
            description,
            name: name.to_string(),
            mesh_target: None,
        })
    }

    /// A scene of polygons from arrays: `vertices` (n, 3) in metres; polygon `p` has the
    /// vertex indices `indices[starts[p]..starts[p + 1]]`; per-polygon `reflectance` and
    /// `emission` (W/m²), (m, 3) each. Polygons with equal reflectance and emission share a
    /// material. Errors name the array and the index.
    #[staticmethod]
    #[pyo3(signature = (vertices, indices, starts, reflectance, emission, cameras, name, two_sided))]
    #[allow(clippy::too_many_arguments)]
    fn _from_arrays(
        vertices: PyReadonlyArray2<'_, f64>,
        indices: PyReadonlyArray1<'_, i64>,
        starts: PyReadonlyArray1<'_, i64>,
        reflectance: PyReadonlyArray2<'_, f64>,
        emission: PyReadonlyArray2<'_, f64>,
        cameras: Vec<Bound<'_, PyAny>>,
        name: &str,
        two_sided: bool,
    ) -> PyResult<Scene> {
        let vertices = rows3("vertices", &vertices)?;
        let rho = rows3("reflectance", &reflectance)?;
        let emit = rows3("emission", &emission)?;
        let indices = indices.as_array();
        let starts = starts.as_array();
        let polygons = starts.len().saturating_sub(1);
        if rho.len() != polygons || emit.len() != polygons {
            return Err(scene_error(format!(
                "faces has {polygons} polygons but reflectance has {} rows and emission {}",
                rho.len(),
                emit.len()
            )));
        }
        for (i, (r, e)) in rho.iter().zip(&emit).enumerate() {
            for k in 0..3 {
                if !(0.0..1.0).contains(&r[k]) {
                    return Err(scene_error(format!(
                        "reflectance[{i}, {k}] = {} is outside [0, 1): a surface cannot reflect all (or more than all) the light it receives",
                        r[k]
                    )));
                }
                if e[k] < 0.0 {
                    return Err(scene_error(format!("emission[{i}, {k}] = {} is negative", e[k])));
                }
            }
        }
        let mut materials: Vec<MaterialDesc> = Vec::new();
        let mut by_value: HashMap<[u32; 6], usize> = HashMap::new();
        let mut objects = Vec::with_capacity(polygons);
        for p in 0..polygons {
            let (a, b) = (starts[p], starts[p + 1]);
            if a < 0 || b < a || b as usize > indices.len() {
                return Err(scene_error(format!("faces[{p}]: bad index range {a}..{b}")));
            }
            let mut corners = Vec::with_capacity((b - a) as usize);
            for &v in indices.slice(numpy::ndarray::s![a as usize..b as usize]) {
                if v < 0 || v as usize >= vertices.len() {
                    return Err(scene_error(format!(
                        "faces[{p}] refers to vertex {v}, but vertices has {} rows",
                        vertices.len()
                    )));
                }
                corners.push(vertices[v as usize]);
            }
            let key = [
                rho[p][0].to_bits(),
                rho[p][1].to_bits(),
                rho[p][2].to_bits(),
                emit[p][0].to_bits(),
                emit[p][1].to_bits(),
                emit[p][2].to_bits(),
            ];
            let m = *by_value.entry(key).or_insert_with(|| {
                materials.push(MaterialDesc::diffuse(&format!("m{}", materials.len()), rho[p], emit[p]));
                materials.len() - 1
            });
            objects.push(ObjectDesc {
                name: Some(format!("faces[{p}]")),
                material: materials[m].name.clone(),
                shape: Shape::Polygon { vertices: corners },
                transform: Transform::default(),
                two_sided,
            });
        }
        let cameras = cameras
            .iter()
            .map(|c| {
                let c = camera_from_py(c)?;
                Ok(CameraDesc {
                    name: c.name,
                    position: c.position.to_array(),
                    look_at: c.look_at.to_array(),
                    up: c.up.to_array(),
                    fov_deg: c.fov_deg,
                })
            })
            .collect::<PyResult<Vec<_>>>()?;
        let description = SceneDescription {
            materials,
            objects,
            cameras,
            ..Default::default()
        };
        scene::load::check_description(&description).map_err(py_err)?;
        Ok(Scene {
            description,
            name: name.to_string(),
            mesh_target: None,
        })
    }

    /// The scene with other `[settings]` (keyword arguments named like the scene file's keys),
    /// checked as a scene file's are.
    #[pyo3(signature = (**settings))]
    fn with_settings(&self, py: Python<'_>, settings: Option<&Bound<'_, PyDict>>) -> PyResult<Scene> {
        let mut overrides = kwargs_to_json(settings)?;
        let size = take_size(&mut overrides)?;
        if overrides.contains_key("matrix_memory_gib") {
            return Err(scene_error(
                "matrix_memory_gib is not a scene setting: give it to solve()",
            ));
        }
        let (description, warnings) = self.overridden(&overrides)?;
        warn_all(py, &warnings)?;
        Ok(Scene {
            description,
            name: self.name.clone(),
            mesh_target: size.or(self.mesh_target),
        })
    }

    /// Starts a solve: checks the settings (keyword arguments override the scene's), prepares
    /// the scene and meshes it. The session is then stepped or run.
    #[pyo3(signature = (**settings))]
    fn session(&self, py: Python<'_>, settings: Option<&Bound<'_, PyDict>>) -> PyResult<session::Session> {
        let mut overrides = kwargs_to_json(settings)?;
        let size = take_size(&mut overrides)?.or(self.mesh_target);
        let matrix_gib = match overrides.remove("matrix_memory_gib") {
            Some(v) => match v.as_f64() {
                Some(g) if g.is_finite() && g > 0.0 => Some(g),
                _ => return Err(scene_error(format!("matrix_memory_gib must be positive, got {v}"))),
            },
            None => None,
        };
        if size.is_some() && (overrides.contains_key("element_size") || overrides.contains_key("patch_size")) {
            return Err(scene_error(
                "size sets the element and patch size: give size or element_size/patch_size, not both",
            ));
        }
        let (description, warnings) = self.overridden(&overrides)?;
        warn_all(py, &warnings)?;
        let mut stage = StageSettings::from_file(&description.settings);
        if let Some(g) = matrix_gib {
            stage.solve.matrix_memory_limit = (g * (1u64 << 30) as f64) as u64;
        }
        let inner = py
            .detach(|| -> Result<radiosity::Session, radiosity::Error> {
                let prepared = PreparedScene::with_backend(&description, RayBackend::DEFAULT)?;
                if let Some(target) = size {
                    if target == 0 {
                        return Err(radiosity::SolveError::EmptyMesh.into());
                    }
                    pipeline::size_uniform_mesh(&prepared, &mut stage.mesh, target);
                }
                pipeline::check_resources(&prepared, &stage)?;
                radiosity::Session::with_prepared(description, prepared, &stage)
            })
            .map_err(py_err)?;
        Ok(session::Session::wrap(inner, self.name.clone()))
    }

    /// Renders the scene alone (no solve) in a mode that needs none: `whitted` or `path`.
    #[pyo3(signature = (camera=None, image=None))]
    fn render(
        &self,
        py: Python<'_>,
        camera: Option<&Bound<'_, PyAny>>,
        image: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Py<PyAny>> {
        let args = ImageArgs::from_py(image)?;
        if args.settings.mode.needs_solution() || args.settings.show_mesh {
            return Err(scene_error(format!(
                "{} mode needs a solution: solve the scene first (scene.solve().render(...))",
                args.settings.mode
            )));
        }
        debug_assert!(matches!(args.settings.mode, RenderMode::Whitted | RenderMode::Path));
        let description = &self.description;
        let prepared = py
            .detach(|| PreparedScene::with_backend(description, RayBackend::DEFAULT))
            .map_err(py_err)?;
        let camera = session::pick_camera(&prepared, camera)?;
        let settings = args.with_display(radiosity::pipeline::shading_settings(&description.settings));
        let (image, error) = py
            .detach(|| pipeline::render_estimate(&prepared, None, &camera, &settings))
            .map_err(py_err)?;
        session::image_result(py, image, error, args.with_error)
    }

    /// The scene as the dict of a scene file (what `Scene.from_dict` reads).
    fn _to_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.description).map_err(|e| scene_error(e.to_string()))
    }

    /// The scene's `[settings]` as a dict.
    #[getter]
    fn settings(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        convert::settings_to_py(py, &self.description.settings)
    }

    #[getter]
    fn name(&self) -> &str {
        &self.name
    }

    /// The target element count given with `size=`, if any.
    #[getter]
    fn size(&self) -> Option<usize> {
        self.mesh_target
    }

    /// The scene's cameras, as dicts (the package wraps them in `Camera`).
    #[getter]
    fn _cameras(&self, py: Python<'_>) -> PyResult<Vec<Py<PyAny>>> {
        self.description
            .cameras
            .iter()
            .map(|c| {
                camera_to_py(
                    py,
                    &radiosity::Camera {
                        name: c.name.clone(),
                        position: c.position.into(),
                        look_at: c.look_at.into(),
                        up: c.up.into(),
                        fov_deg: c.fov_deg,
                    },
                )
            })
            .collect()
    }

    /// Counts of what the scene holds.
    #[getter]
    fn counts(&self) -> HashMap<&'static str, usize> {
        let d = &self.description;
        HashMap::from([
            ("materials", d.materials.len()),
            ("objects", d.objects.len()),
            ("cameras", d.cameras.len()),
            ("lights", d.lights.len()),
        ])
    }

    fn __repr__(&self) -> String {
        let d = &self.description;
        let s = &d.settings;
        format!(
            "Scene('{}': {} objects, {} materials, {} lights, {} cameras; {} meshing, element_size {} m, {} solver)",
            self.name,
            d.objects.len(),
            d.materials.len(),
            d.lights.len(),
            d.cameras.len(),
            s.meshing,
            s.element_size,
            s.solver
        )
    }

    fn __reduce__(&self, py: Python<'_>) -> PyResult<(Py<PyAny>, PickledScene)> {
        let rebuild = py.get_type::<Scene>().getattr("_rebuild")?;
        Ok((
            rebuild.unbind(),
            (self._to_json()?, self.name.clone(), self.mesh_target),
        ))
    }

    /// Rebuilds a pickled scene.
    #[staticmethod]
    fn _rebuild(text: &str, name: &str, size: Option<usize>) -> PyResult<Scene> {
        let description: SceneDescription =
            serde_json::from_str(text).map_err(|e| scene_error(format!("a pickled scene: {e}")))?;
        Ok(Scene {
            description,
            name: name.to_string(),
            mesh_target: size,
        })
    }
}

/// What a pickled scene holds: its description as JSON, its name and its target size.
type PickledScene = (String, String, Option<usize>);

/// Takes `size` (a target element count) out of the overrides.
fn take_size(overrides: &mut HashMap<String, Value>) -> PyResult<Option<usize>> {
    match overrides.remove("size") {
        None => Ok(None),
        Some(v) => match v.as_u64() {
            Some(n) if (1..=radiosity::scene::office::SIZE_RANGE.1 as u64).contains(&n) => Ok(Some(n as usize)),
            _ => Err(scene_error(format!(
                "size {v} is out of range: 1 to {} elements",
                radiosity::scene::office::SIZE_RANGE.1
            ))),
        },
    }
}
