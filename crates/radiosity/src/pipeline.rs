//! The stages wired together: the scene file's flat `[settings]` split into each stage's
//! settings ([`StageSettings`]), meshing and solving to the end ([`mesh_and_solve`], or step by
//! step with [`crate::Session`]), display and images. Each function reads only the previous
//! stage's output.

use std::time::Duration;

use crate::color::Rgb;
use crate::enums::{Shading, Solver, VertexRadiosity};
use crate::error::SolveError;
use crate::form_factor::FormFactorSettings;
use crate::mesh::adaptive::{AdaptiveSettings, Criterion};
use crate::mesh::discontinuity::DiscontinuitySettings;
use crate::mesh::uniform::{self, UniformSettings};
use crate::mesh::{Mesh, MeshSettings};
use crate::options::SettingError;
use crate::prepared::{Camera, PreparedScene};
use crate::render::{DisplayMesh, ShadingSettings};
use crate::scene::Settings;
use crate::solve::hierarchical::{HierarchicalSettings, final_gather::FinalGather};
use crate::solve::{self, EnergyBalance, Progress, Solution, SolveSettings, vertex_direct, vertex_gather};

pub use crate::solve::{DEFAULT_COLUMN_CACHE_LIMIT, DEFAULT_MATRIX_MEMORY_LIMIT};

/// The settings of every stage, each with its own `Default` and `validate()`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageSettings {
    pub mesh: MeshSettings,
    pub solve: SolveSettings,
    /// How element radiosities become displayed values (images, exports, lightmaps).
    pub display: ShadingSettings,
}

impl StageSettings {
    /// The stages' settings of a scene file's flat `[settings]`: the one place that maps keys
    /// to stages ([`crate::options::OPTIONS`] says which key steers which stage).
    pub fn from_file(s: &Settings) -> Self {
        StageSettings {
            mesh: mesh_settings(s),
            solve: solve_settings(s),
            display: shading_settings(s),
        }
    }

    /// Checks every stage's settings.
    pub fn validate(&self) -> Result<(), SettingError> {
        self.mesh.validate()?;
        self.solve.validate()
    }
}

/// The meshing settings of a scene's settings. Adaptive refinement judges what `shading` and
/// `vertex_radiosity` display.
pub fn mesh_settings(s: &Settings) -> MeshSettings {
    MeshSettings {
        meshing: s.meshing,
        uniform: UniformSettings {
            element_size: s.element_size,
            patch_size: s.patch_size,
        },
        adaptive: AdaptiveSettings {
            relative_threshold: s.adaptive_threshold,
            absolute_threshold: s.adaptive_absolute,
            min_element_size: s.min_element_size,
            max_level: s.max_subdivisions,
            max_rounds: s.max_subdivisions as usize,
            criterion: Criterion::for_display(s.shading, s.vertex_radiosity),
        },
        discontinuity: DiscontinuitySettings::new(s.element_size, s.patch_size, s.min_element_size),
    }
}

/// The solve settings of a scene's settings.
pub fn solve_settings(s: &Settings) -> SolveSettings {
    SolveSettings {
        solver: s.solver,
        form_factors: FormFactorSettings {
            method: s.form_factors,
            shadow_rays: s.shadow_rays,
            adaptive_shadow_rays: s.adaptive_shadow_rays,
            shaft_culling: s.shaft_culling,
            hemicube_resolution: s.hemicube_resolution,
            seed: s.seed,
        },
        threshold: s.threshold,
        max_iterations: s.max_iterations,
        matrix_memory_limit: DEFAULT_MATRIX_MEMORY_LIMIT,
        column_cache_limit: DEFAULT_COLUMN_CACHE_LIMIT,
        hierarchical: HierarchicalSettings {
            epsilon: s.hierarchical_epsilon,
            min_area: s.hierarchical_min_area,
            tolerance: s.hierarchical_tolerance,
            final_gather: s.hierarchical_final_gather.then(FinalGather::default),
        },
    }
}

/// The display settings of a scene's settings.
pub fn shading_settings(s: &Settings) -> ShadingSettings {
    ShadingSettings {
        shading: s.shading,
        vertex_radiosity: s.vertex_radiosity,
        seed: s.seed,
        filter: crate::render::filter::Filter::with(s.filter, s.filter_radius, s.filter_stddev, s.filter_b, s.filter_c),
    }
}

/// Writes the stages' settings back into a scene file's `[settings]` (a saved solution's scene
/// then says how it was meshed and solved). The inverse of [`StageSettings::from_file`] for
/// every key it maps.
pub fn write_stage_settings(file: &mut Settings, st: &StageSettings) {
    let (m, s, d) = (&st.mesh, &st.solve, &st.display);
    file.meshing = m.meshing;
    file.element_size = m.uniform.element_size;
    file.patch_size = m.uniform.patch_size;
    file.adaptive_threshold = m.adaptive.relative_threshold;
    file.adaptive_absolute = m.adaptive.absolute_threshold;
    file.min_element_size = m.adaptive.min_element_size;
    file.max_subdivisions = m.adaptive.max_level;
    file.solver = s.solver;
    file.form_factors = s.form_factors.method;
    file.shadow_rays = s.form_factors.shadow_rays;
    file.adaptive_shadow_rays = s.form_factors.adaptive_shadow_rays;
    file.shaft_culling = s.form_factors.shaft_culling;
    file.hemicube_resolution = s.form_factors.hemicube_resolution;
    file.seed = s.form_factors.seed;
    file.threshold = s.threshold;
    file.max_iterations = s.max_iterations;
    file.hierarchical_epsilon = s.hierarchical.epsilon;
    file.hierarchical_min_area = s.hierarchical.min_area;
    file.hierarchical_tolerance = s.hierarchical.tolerance;
    file.hierarchical_final_gather = s.hierarchical.final_gather.is_some();
    file.shading = d.shading;
    file.vertex_radiosity = d.vertex_radiosity;
    file.filter = d.filter.kind;
    file.filter_radius = d.filter.radius;
    file.filter_stddev = d.filter.stddev;
    file.filter_b = d.filter.b;
    file.filter_c = d.filter.c;
}

/// Sets the uniform element and patch edges for about `target` elements, the patch edge
/// keeping its ratio to the element edge ([`uniform::sized_for`]); returns the element count
/// they give. The count cannot fall below one element per quad and per fan triangle.
pub fn size_uniform_mesh(scene: &PreparedScene, mesh: &mut MeshSettings, target: usize) -> usize {
    let u = mesh.uniform;
    let sized = uniform::sized_for(scene, target, u.patch_size / u.element_size);
    mesh.set_sizes(sized.element_size, sized.patch_size);
    uniform::element_count(scene, sized)
}

/// Most elements a mesh may have: element ids are 32-bit.
pub const MAX_ELEMENTS: u64 = u32::MAX as u64;

/// Bytes an element of the start mesh takes at least, for [`estimate_resources`]: the element,
/// about one vertex, four colours of the solve and display (radiosity, unshot power, vertex
/// value, displayed value), and the ray caster's two triangles with their bounds (about 64
/// bytes each). A lower bound: the solvers' own buffers come on top.
pub const BYTES_PER_ELEMENT: u64 = (std::mem::size_of::<crate::mesh::Element>()
    + std::mem::size_of::<glam::Vec3>()
    + 4 * std::mem::size_of::<Rgb>()
    + 2 * 64) as u64;

/// What a solve will need, estimated before meshing ([`estimate_resources`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ResourceEstimate {
    /// Elements of the start mesh (uniform lattice; adaptive refinement adds to it later).
    /// Saturates at `u64::MAX`.
    pub elements: u64,
    /// Bytes of the start mesh and its solve, at least ([`BYTES_PER_ELEMENT`] per element).
    pub mesh_bytes: u64,
    /// Bytes of the full form-factor matrix, for the matrix solvers.
    pub matrix_bytes: Option<u64>,
}

/// Estimates the start mesh and the full matrix of a solve without meshing or allocating: the
/// exact uniform element count ([`uniform::element_count`]) for uniform and adaptive start
/// meshes; for discontinuity meshing the uniform lattice of its element size, which its
/// element count compares with away from shadows.
pub fn estimate_resources(scene: &PreparedScene, settings: &StageSettings) -> ResourceEstimate {
    use crate::enums::{Meshing, Solver};
    let m = &settings.mesh;
    let lattice = match m.meshing {
        Meshing::Uniform | Meshing::Adaptive => m.uniform,
        _ => UniformSettings {
            element_size: m.discontinuity.element_size,
            patch_size: m.discontinuity.patch_size,
        },
    };
    let elements = uniform::element_count(scene, lattice) as u64;
    let matrix_bytes = matches!(settings.solve.solver, Solver::Jacobi | Solver::GaussSeidel)
        .then(|| elements.saturating_mul(elements).saturating_mul(4));
    ResourceEstimate {
        elements,
        mesh_bytes: elements.saturating_mul(BYTES_PER_ELEMENT),
        matrix_bytes,
    }
}

/// [`estimate_resources`], refused where it exceeds a limit: more than [`MAX_ELEMENTS`]
/// elements, a mesh or matrix larger than the memory available now
/// ([`crate::memory::available_bytes`], where the platform tells), or a matrix larger than
/// the solve's `matrix_memory_limit`. Made before meshing, so that an impossible request fails
/// at once with the estimate and the limit.
pub fn check_resources(scene: &PreparedScene, settings: &StageSettings) -> Result<ResourceEstimate, SolveError> {
    let e = estimate_resources(scene, settings);
    if e.elements > MAX_ELEMENTS {
        return Err(SolveError::MeshTooLarge {
            elements: e.elements,
            limit: MAX_ELEMENTS,
        });
    }
    let available = crate::memory::available_bytes();
    if let Some(available) = available
        && e.mesh_bytes > available
    {
        return Err(SolveError::OutOfMemory {
            what: "the mesh",
            elements: e.elements as usize,
            needed_bytes: e.mesh_bytes,
            available_bytes: available,
        });
    }
    if let Some(bytes) = e.matrix_bytes {
        let limit = settings.solve.matrix_memory_limit;
        if bytes > limit {
            return Err(SolveError::MatrixTooLarge {
                elements: e.elements as usize,
                needed_bytes: bytes,
                needed_gib: crate::memory::gib(bytes),
                limit_bytes: limit,
            });
        }
        if let Some(available) = available
            && bytes.saturating_add(e.mesh_bytes) > available
        {
            return Err(SolveError::OutOfMemory {
                what: "the full form-factor matrix",
                elements: e.elements as usize,
                needed_bytes: bytes,
                available_bytes: available.saturating_sub(e.mesh_bytes),
            });
        }
    }
    Ok(e)
}

/// Meshes and solves a prepared scene to the end: a uniform or discontinuity start mesh, then
/// for the adaptive kinds: solve, split where radiosity changes fast, re-solve, until nothing
/// needs splitting or the limits are reached. Returns the mesh, its solution and the time spent
/// meshing (solves excluded). [`crate::Session`] does the same step by step.
pub fn mesh_and_solve(
    scene: &PreparedScene,
    mesh: &MeshSettings,
    solve: &SolveSettings,
    progress: &dyn Progress,
) -> Result<(Mesh, Solution, Duration), SolveError> {
    crate::session::drive(scene, mesh, solve, progress)
}

/// The display structure of a solution: quadratic elements over gathered nodes, Gouraud over
/// gathered vertices (with `vertex_radiosity = "gather"`), or over averaged ones.
pub fn display_mesh<'a>(
    scene: &PreparedScene,
    mesh: &'a Mesh,
    solution: &Solution,
    display: &ShadingSettings,
    ambient: bool,
) -> DisplayMesh<'a> {
    let values = || {
        (0..mesh.elements.len())
            .map(|e| solution.display_radiosity(mesh, e, ambient))
            .collect()
    };
    match display.shading {
        Shading::Quadratic => {
            let gather = vertex_gather::settings_for(display.seed);
            let (nodes, node_values) = vertex_gather::gather_quadratic(scene, mesh, solution, &gather, ambient);
            DisplayMesh::with_quadratic(mesh, values(), nodes, node_values)
        }
        Shading::Gouraud => match gouraud_vertex_values(scene, mesh, solution, display, ambient) {
            Some(vertex) => DisplayMesh::with_vertex_values(mesh, values(), vertex),
            None => DisplayMesh::new(mesh, solution, ambient),
        },
        Shading::Flat => DisplayMesh::new(mesh, solution, ambient),
    }
}

/// Gouraud's vertex values when they are not the plain average of the elements (which
/// [`DisplayMesh::new`] and [`Mesh::vertex_average`] give, and this returns `None` for):
/// gathered at each vertex, or direct light there and the rest averaged, as
/// `display.vertex_radiosity` resolves on `mesh`.
pub fn gouraud_vertex_values(
    scene: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
    display: &ShadingSettings,
    ambient: bool,
) -> Option<Vec<Rgb>> {
    match vertex_direct::resolve(display.vertex_radiosity, mesh) {
        VertexRadiosity::Gather => {
            let g = vertex_gather::gather(scene, mesh, solution, &vertex_gather::settings_for(display.seed));
            Some(vertex_gather::display_values(mesh, solution, &g, ambient))
        }
        VertexRadiosity::Direct => {
            let direct = vertex_direct::gather_direct(scene, mesh, &vertex_direct::settings_for(display.seed));
            Some(vertex_direct::display_values(mesh, solution, &direct, ambient))
        }
        VertexRadiosity::Average | VertexRadiosity::Auto => None,
    }
}

/// The vertex values the display shows where they are not averaged from the elements
/// ([`gouraud_vertex_values`]; gathered nodes for quadratic elements), else `None`, for exports
/// that bake them.
pub fn gathered_vertex_values(
    scene: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
    display: &ShadingSettings,
    ambient: bool,
) -> Option<Vec<Rgb>> {
    match display.shading {
        Shading::Gouraud => gouraud_vertex_values(scene, mesh, solution, display, ambient),
        Shading::Quadratic => {
            let g = vertex_gather::gather(scene, mesh, solution, &vertex_gather::settings_for(display.seed));
            Some(vertex_gather::display_values(mesh, solution, &g, ambient))
        }
        Shading::Flat => None,
    }
}

/// The scene's cameras, or [`default_camera`] when it has none.
pub fn cameras_or_default(scene: &PreparedScene) -> Vec<Camera> {
    if scene.cameras.is_empty() {
        vec![default_camera(scene)]
    } else {
        scene.cameras.clone()
    }
}

/// The cameras `choice` names: the first when `None`, every one for `all`, else the one of
/// that name.
pub fn select_cameras(scene: &PreparedScene, choice: Option<&str>) -> Result<Vec<Camera>, RenderError> {
    let cameras = cameras_or_default(scene);
    match choice {
        None => Ok(vec![cameras[0].clone()]),
        Some("all") => Ok(cameras),
        Some(name) => match cameras.iter().find(|c| c.name == name) {
            Some(c) => Ok(vec![c.clone()]),
            None => Err(RenderError::NoCamera {
                name: name.to_string(),
                cameras: cameras.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join(", "),
            }),
        },
    }
}

/// A camera for scenes without cameras: one that frames the whole scene from its −z side, or,
/// for a closed room (the outside camera's ray toward the centre meets the back of a wall first),
/// one inside the room ([`room_camera`]).
pub fn default_camera(scene: &PreparedScene) -> Camera {
    let (lo, hi) = scene.bounds;
    let centre = 0.5 * (lo + hi);
    let radius = 0.5 * (hi - lo).length();
    let fov_deg = 50.0f32;
    let distance = radius / (fov_deg.to_radians() * 0.5).sin();
    let outside = Camera {
        name: "default".into(),
        position: centre - glam::Vec3::Z * distance,
        look_at: centre,
        up: glam::Vec3::Y,
        fov_deg,
    };
    let toward = (centre - outside.position).normalize_or_zero();
    match first_hit_faces(scene, outside.position, toward, 2.0 * distance) {
        Some(false) => room_camera(scene).unwrap_or(outside),
        _ => outside,
    }
}

/// Whether the first surface along a ray faces it (`Some(true)`: its front, which a camera
/// sees; `Some(false)`: its back), or `None` where the ray meets nothing.
fn first_hit_faces(scene: &PreparedScene, origin: glam::Vec3, direction: glam::Vec3, t_max: f32) -> Option<bool> {
    let hit = scene.caster.closest_hit(origin, direction, t_max)?;
    let surface = scene.triangle_surface[hit.triangle as usize];
    Some(scene.surfaces[surface.0 as usize].normal.dot(direction) < 0.0)
}

/// A camera inside a closed room: at the centre of the scene's bounds, looking along the
/// longest horizontal axis (x or z), moved back toward the wall behind it by half the free
/// distance so that more of the room is in view. `None` where the centre is not enclosed
/// (a ray along one of ±x, ±y, ±z meets nothing or the back of a surface first, as inside a
/// solid object).
pub fn room_camera(scene: &PreparedScene) -> Option<Camera> {
    use glam::Vec3;
    let (lo, hi) = scene.bounds;
    let centre = 0.5 * (lo + hi);
    let reach = 2.0 * (hi - lo).length().max(f32::MIN_POSITIVE);
    let enclosed = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z]
        .iter()
        .all(|&d| first_hit_faces(scene, centre, d, reach) == Some(true));
    if !enclosed {
        return None;
    }
    let size = hi - lo;
    let view = if size.x >= size.z { Vec3::X } else { Vec3::Z };
    let behind = scene.caster.closest_hit(centre, -view, reach).map_or(0.0, |h| h.t);
    let position = centre - view * (0.5 * behind);
    Some(Camera {
        name: "default".into(),
        position,
        look_at: position + view,
        up: Vec3::Y,
        fov_deg: 70.0,
    })
}

/// A short human summary of a solve, with its energy balance (from [`EnergyBalance::of`]).
pub fn summary(mesh: &Mesh, solution: &Solution, settings: &SolveSettings, b: &EnergyBalance) -> String {
    let s = &solution.stats;
    let pct = |x: glam::Vec3| b.percent(x);
    let ff = s.form_factor_time.as_secs_f64();
    let rays_per_s = if ff > 0.0 { s.rays as f64 / ff } else { 0.0 };
    let mut levels = Vec::new();
    for e in &mesh.elements {
        if levels.len() <= e.level as usize {
            levels.resize(e.level as usize + 1, 0usize);
        }
        levels[e.level as usize] += 1;
    }
    let per_level = if levels.len() > 1 {
        format!(
            " (per level: {})",
            levels.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(", ")
        )
    } else {
        String::new()
    };
    let hierarchy = match s.hierarchy {
        Some(h) => format!(
            "\nhierarchy:     {} nodes, {} links ({:.1} per element), {:.1} MiB of nodes and links, {} links split, {} element–link pairs gathered",
            h.nodes,
            h.links,
            h.links as f64 / mesh.elements.len().max(1) as f64,
            h.bytes as f64 / (1u64 << 20) as f64,
            h.refinements,
            h.gathered_pairs
        ),
        None => String::new(),
    };
    format!(
        "mesh:          {} elements in {} patches, {} vertices{per_level}\n\
         form factors:  {} ({} shadow rays, {:.2} M rays/s), {:.3} s, {:.1} MiB held\n\
         solve:         {} with {} iterations, {:.3} s{}\n\
         unshot:        {:.3} % of emitted power (threshold {:.3} %)\n\
         energy:        emitted {:.3} W = absorbed {:.1} % + unshot {:.1} % + escaped through openings {:.1} % + form-factor deficit {:.1} %{hierarchy}",
        mesh.elements.len(),
        mesh.patches.len(),
        mesh.vertices.len(),
        settings.form_factors.method,
        s.rays,
        rays_per_s / 1e6,
        ff,
        s.form_factor_bytes as f64 / (1u64 << 20) as f64,
        match settings.solver {
            Solver::Auto => format!(
                "{} (auto: {} element–patch pairs)",
                solve::resolve_solver(Solver::Auto, mesh),
                mesh.patches.len() as u64 * mesh.elements.len() as u64
            ),
            solver => solver.to_string(),
        },
        s.iterations,
        s.solve_time.as_secs_f64(),
        if s.cancelled { " (interrupted)" } else { "" },
        100.0 * s.unshot_fraction,
        100.0 * settings.threshold,
        solve::power_of(b.emitted),
        pct(b.absorbed),
        pct(b.unshot),
        pct(b.escaped),
        pct(b.deficit),
    )
}

/// Settings of an image, whatever the mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImageSettings {
    pub mode: crate::enums::RenderMode,
    pub width: u32,
    pub height: u32,
    /// N×N jittered primary rays per pixel.
    pub supersampling: u32,
    /// N×N primary rays in pixels on contrasty edges ([`crate::render::pixels::edge_pixels`]:
    /// an emitter's outline), in the radiosity and two-pass modes; no more than
    /// `supersampling`: off.
    pub edge_supersampling: u32,
    /// Samples per pixel of the path tracer (rounded up to a square).
    pub path_samples: u32,
    pub shading: crate::enums::Shading,
    /// Gouraud vertex values of `radiosity` mode: averaged or gathered.
    pub vertex_radiosity: VertexRadiosity,
    /// Ambient term for unconverged solutions.
    pub ambient: bool,
    /// Hemisphere rays per shading point for final gather.
    pub gather_rays: u32,
    pub seed: u64,
    /// Draw the element edges over the image (when a mesh is given).
    pub show_mesh: bool,
    /// Pixel reconstruction filter of every mode.
    pub filter: crate::render::filter::Filter,
}

/// Largest image side, pixels.
pub const MAX_IMAGE_SIDE: u32 = 16384;

impl Default for ImageSettings {
    /// The CLI's defaults: 512×512 radiosity display, 2×2 rays per pixel, Gouraud.
    fn default() -> Self {
        ImageSettings {
            mode: crate::enums::RenderMode::Radiosity,
            width: 512,
            height: 512,
            supersampling: 2,
            edge_supersampling: 8,
            path_samples: 256,
            shading: Shading::Gouraud,
            vertex_radiosity: VertexRadiosity::Auto,
            ambient: true,
            gather_rays: 64,
            seed: 1,
            show_mesh: false,
            filter: crate::render::filter::Filter::default(),
        }
    }
}

impl ImageSettings {
    /// With the display settings of a solve (shading, vertex values, seed).
    pub fn with_display(self, display: &ShadingSettings) -> Self {
        ImageSettings {
            shading: display.shading,
            vertex_radiosity: display.vertex_radiosity,
            seed: display.seed,
            filter: display.filter,
            ..self
        }
    }

    /// The display settings this image uses.
    pub fn display(&self) -> ShadingSettings {
        ShadingSettings {
            shading: self.shading,
            vertex_radiosity: self.vertex_radiosity,
            seed: self.seed,
            filter: self.filter,
        }
    }

    /// Bytes an image of this size takes at least while it is rendered and encoded: linear
    /// radiance and its standard error (12 bytes each per pixel), the 8-bit or float copy the
    /// encoder reads (up to 12), and the encoded file (up to 12).
    pub fn image_bytes(&self) -> u64 {
        self.width as u64 * self.height as u64 * 48
    }

    /// [`ImageSettings::validate`], and the image's memory ([`ImageSettings::image_bytes`])
    /// against the memory available now: checked before a solve.
    pub fn check_memory(&self) -> Result<(), RenderError> {
        self.validate()?;
        let bytes = self.image_bytes();
        match crate::memory::available_bytes() {
            Some(available) if bytes > available => Err(RenderError::OutOfMemory {
                width: self.width,
                height: self.height,
                bytes,
                available,
            }),
            _ => Ok(()),
        }
    }

    /// Checks sizes and sample counts.
    pub fn validate(&self) -> Result<(), RenderError> {
        let check = |what: &'static str, value: u32, max: u32| {
            if (1..=max).contains(&value) {
                Ok(())
            } else {
                Err(RenderError::OutOfRange { what, value, max })
            }
        };
        check("width", self.width, MAX_IMAGE_SIDE)?;
        check("height", self.height, MAX_IMAGE_SIDE)?;
        check("supersampling", self.supersampling, 16)?;
        if self.edge_supersampling > 0 {
            check("edge supersampling", self.edge_supersampling, 16)?;
        }
        check("path samples per pixel", self.path_samples, 1 << 20)?;
        check("gather rays", self.gather_rays, 1 << 16)?;
        let f = &self.filter;
        for (key, value) in [
            ("filter_radius", f.radius),
            ("filter_stddev", f.stddev),
            ("filter_b", f.b),
            ("filter_c", f.c),
        ] {
            crate::options::check_setting(key, value as f64)?;
        }
        if f.radius <= 0.0 {
            return Err(RenderError::Setting(crate::options::SettingError {
                key: "filter_radius",
                kind: crate::error::Invalid::OutOfRange {
                    what: "filter_radius",
                    requirement: "> 0 px",
                    value: f.radius as f64,
                },
            }));
        }
        Ok(())
    }
}

/// Renders one camera in the chosen mode. `solved` must hold the mesh and solution for the
/// modes that need one ([`crate::enums::RenderMode::needs_solution`]).
pub fn render_image(
    scene: &PreparedScene,
    solved: Option<(&Mesh, &Solution)>,
    camera: &Camera,
    s: &ImageSettings,
) -> Result<crate::render::LinearImage, RenderError> {
    render_estimate(scene, solved, camera, s).map(|(image, _)| image)
}

/// [`render_estimate`] and, with `show_mesh`, the element edges drawn over the image.
fn with_mesh_overlay(
    solved: Option<(&Mesh, &Solution)>,
    camera: &Camera,
    s: &ImageSettings,
    (mut image, error): (crate::render::LinearImage, Option<f32>),
) -> (crate::render::LinearImage, Option<f32>) {
    if let (true, Some((mesh, _))) = (s.show_mesh, solved) {
        let display = crate::render::DisplayMesh::from_values(mesh, vec![crate::Rgb::ZERO; mesh.elements.len()]);
        crate::render::overlay::draw_mesh(&mut image, &display, camera, 0.6);
    }
    (image, error)
}

/// [`render_image`] with the Monte Carlo modes' convergence estimate: the mean relative
/// standard error of the pixels (`None` for deterministic modes).
pub fn render_estimate(
    scene: &PreparedScene,
    solved: Option<(&Mesh, &Solution)>,
    camera: &Camera,
    s: &ImageSettings,
) -> Result<(crate::render::LinearImage, Option<f32>), RenderError> {
    let rendered = render_modes(scene, solved, camera, s)?;
    Ok(with_mesh_overlay(solved, camera, s, rendered))
}

fn render_modes(
    scene: &PreparedScene,
    solved: Option<(&Mesh, &Solution)>,
    camera: &Camera,
    s: &ImageSettings,
) -> Result<(crate::render::LinearImage, Option<f32>), RenderError> {
    use crate::enums::RenderMode;
    use crate::render::{DisplaySettings, gather, indirect, two_pass::TwoPassSettings};
    let two_pass = TwoPassSettings {
        samples_per_pixel: s.supersampling.max(1).pow(2),
        edge_samples_per_pixel: s.edge_supersampling.pow(2),
        gather_rays: s.gather_rays,
        shading: s.shading,
        ambient: s.ambient,
        seed: s.seed,
        filter: s.filter,
        ..Default::default()
    };
    let need = || solved.ok_or(RenderError::NeedsSolution(s.mode));
    let estimate = |e: crate::render::pixels::Estimate| {
        let error = e.mean_relative_error();
        (e.image, Some(error))
    };
    Ok(match s.mode {
        RenderMode::Radiosity => {
            let (mesh, solution) = need()?;
            let display = display_mesh(scene, mesh, solution, &s.display(), s.ambient);
            let image = display.render(
                camera,
                &DisplaySettings {
                    width: s.width,
                    height: s.height,
                    supersampling: s.supersampling.max(1),
                    edge_supersampling: s.edge_supersampling,
                    shading: s.shading,
                    filter: s.filter,
                },
            );
            (image, None)
        }
        RenderMode::Indirect => {
            let (mesh, solution) = need()?;
            estimate(indirect::renderer(scene, mesh, solution, two_pass).render(camera, s.width, s.height))
        }
        RenderMode::Gather => {
            let (mesh, solution) = need()?;
            estimate(gather::renderer(scene, mesh, solution, two_pass).render(camera, s.width, s.height))
        }
        RenderMode::Whitted => {
            use crate::render::whitted::{WhittedSettings, WhittedTracer};
            let settings = WhittedSettings {
                use_ambient: s.ambient,
                supersampling: s.supersampling.max(1),
                seed: s.seed,
                filter: s.filter,
                ..WhittedSettings::for_scene(scene)
            };
            (
                WhittedTracer::new(scene, settings).render(camera, s.width, s.height),
                None,
            )
        }
        RenderMode::Path => {
            use crate::render::path::{PathSettings, PathTracer};
            let settings = PathSettings {
                samples_per_pixel: s.path_samples.max(1),
                seed: s.seed,
                filter: s.filter,
                ..Default::default()
            };
            estimate(PathTracer::new(scene).render(camera, s.width, s.height, &settings))
        }
    })
}

/// Errors of [`render_image`].
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("render mode `{0}` needs a radiosity solution")]
    NeedsSolution(crate::enums::RenderMode),
    #[error("no camera `{name}` in the scene; cameras: {cameras}")]
    NoCamera { name: String, cameras: String },
    #[error("{what} {value} is out of range: 1 to {max}")]
    OutOfRange { what: &'static str, value: u32, max: u32 },
    #[error(transparent)]
    Setting(#[from] crate::options::SettingError),
    #[error(
        "a {width}×{height} image needs about {bytes} bytes ({gib:.1} GiB) to render and encode, more than the {available} bytes available now",
        gib = crate::memory::gib(*.bytes)
    )]
    OutOfMemory {
        width: u32,
        height: u32,
        bytes: u64,
        available: u64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::enums::Solver;

    fn prepare(toml: &str) -> PreparedScene {
        PreparedScene::new(&crate::scene::parse_toml(toml, None).unwrap()).unwrap()
    }

    /// A closed 4 m × 2.8 m × 3 m room (faces inward) with a point light and no camera.
    const ROOM: &str = r#"
[[material]]
name = "wall"
reflectance = [0.6, 0.6, 0.6]

[[object]]
name = "room"
material = "wall"
shape = { type = "box", min = [0, 0, 0], max = [4, 2.8, 3], inside = true }

[[light]]
type = "point"
name = "bulb"
position = [2, 2.5, 1.5]
power = [100, 100, 100]
"#;

    #[test]
    fn the_default_camera_of_a_closed_room_is_inside_and_an_open_scene_is_framed_from_outside() {
        let room = prepare(ROOM);
        let c = default_camera(&room);
        let (lo, hi) = room.bounds;
        assert!(
            c.position.cmpgt(lo).all() && c.position.cmplt(hi).all(),
            "{:?}",
            c.position
        );
        // x (4 m) is the longest horizontal side: the camera looks along +x.
        assert!((c.look_at - c.position).normalize().dot(glam::Vec3::X) > 0.999);
        // The same box facing outward is a solid block: framed from outside, on its −z side.
        let block = prepare(&ROOM.replace("inside = true", "inside = false"));
        let c = default_camera(&block);
        assert!(c.position.z < block.bounds.0.z, "{:?}", c.position);
        assert!(room_camera(&block).is_none());
    }

    #[test]
    fn meshes_and_matrices_beyond_the_limits_are_refused_before_meshing() {
        let room = prepare(ROOM);
        let mut settings = StageSettings::default();
        settings.mesh.set_sizes(0.5, 1.0);
        // 4 × 3 m floor and ceiling: 8 × 6 elements each; 4 × 2.8 walls: 8 × 6 (2.8 / 0.5 rounds
        // up); 3 × 2.8 walls: 6 × 6. 2·48 + 2·48 + 2·36 = 264.
        let e = check_resources(&room, &settings).unwrap();
        assert_eq!(e.elements, 264);
        assert_eq!(e.mesh_bytes, 264 * BYTES_PER_ELEMENT);
        assert_eq!(e.matrix_bytes, None);
        // 1 nm elements: about 4·10¹⁹ elements, far past 2³² − 1 (the count saturates, no panic).
        settings.mesh.set_sizes(1e-9, 1e-9);
        let err = check_resources(&room, &settings).unwrap_err();
        assert!(matches!(err, SolveError::MeshTooLarge { .. }), "{err}");
        assert!(err.to_string().contains(&MAX_ELEMENTS.to_string()), "{err}");
        // The full matrix is n² × 4 bytes, over the matrix limit given.
        settings.mesh.set_sizes(0.5, 1.0);
        settings.solve.solver = Solver::Jacobi;
        settings.solve.matrix_memory_limit = 1000;
        match check_resources(&room, &settings).unwrap_err() {
            SolveError::MatrixTooLarge { needed_bytes, .. } => assert_eq!(needed_bytes, 264 * 264 * 4),
            other => panic!("{other}"),
        }
    }
}
