//! The stages wired together with one [`Settings`] value: what the CLI, the examples and the
//! benchmarks run. Each function reads only the previous stage's output.

use std::time::{Duration, Instant};

use crate::color::Rgb;
use crate::enums::{Meshing, Shading, VertexRadiosity};
use crate::error::SolveError;
use crate::form_factor::FormFactorSettings;
use crate::mesh::Mesh;
use crate::mesh::adaptive::{AdaptiveMesh, AdaptiveSettings};
use crate::mesh::discontinuity::{self, DiscontinuitySettings};
use crate::mesh::uniform::{self, UniformSettings};
use crate::prepared::{Camera, PreparedScene};
use crate::render::DisplayMesh;
use crate::scene::Settings;
use crate::solve::{self, EnergyBalance, Progress, Solution, SolveSettings, vertex_gather};

/// Default cap on the full form-factor matrix, bytes (8 GiB).
pub const DEFAULT_MATRIX_MEMORY_LIMIT: u64 = 8 << 30;
/// Default cap on progressive refinement's cached columns, bytes (2 GiB).
pub const DEFAULT_COLUMN_CACHE_LIMIT: u64 = 2 << 30;

/// The uniform meshing settings of a scene's settings.
pub fn mesh_settings(s: &Settings) -> UniformSettings {
    UniformSettings {
        element_size: s.element_size,
        patch_size: s.patch_size,
    }
}

/// Sets the prepared scene's uniform element and patch edges for about `target` elements, the
/// patch edge keeping its ratio to the element edge ([`uniform::sized_for`]); returns the
/// element count they give. The count cannot fall below one element per quad and per fan
/// triangle.
pub fn size_uniform_mesh(scene: &mut PreparedScene, target: usize) -> usize {
    let s = &scene.settings;
    let sized = uniform::sized_for(scene, target, s.patch_size / s.element_size);
    scene.settings.element_size = sized.element_size;
    scene.settings.patch_size = sized.patch_size;
    uniform::element_count(scene, sized)
}

/// The solve settings of a scene's settings.
pub fn solve_settings(s: &Settings) -> SolveSettings {
    SolveSettings {
        solver: s.solver,
        form_factors: FormFactorSettings {
            method: s.form_factors,
            shadow_rays: s.shadow_rays,
            hemicube_resolution: s.hemicube_resolution,
            seed: s.seed,
        },
        threshold: s.threshold,
        max_iterations: s.max_iterations,
        matrix_memory_limit: DEFAULT_MATRIX_MEMORY_LIMIT,
        column_cache_limit: DEFAULT_COLUMN_CACHE_LIMIT,
        hierarchical: crate::solve::hierarchical::HierarchicalSettings {
            epsilon: s.hierarchical_epsilon,
            min_area: s.hierarchical_min_area,
            tolerance: s.hierarchical_tolerance,
            final_gather: s
                .hierarchical_final_gather
                .then(crate::solve::hierarchical::final_gather::FinalGather::default),
        },
    }
}

/// The adaptive meshing settings of a scene's settings.
pub fn adaptive_settings(s: &Settings) -> AdaptiveSettings {
    AdaptiveSettings {
        relative_threshold: s.adaptive_threshold,
        absolute_threshold: s.adaptive_absolute,
        min_element_size: s.min_element_size,
        max_level: s.max_subdivisions,
        max_rounds: s.max_subdivisions as usize,
    }
}

/// The discontinuity meshing settings of a scene's settings (the rest at their defaults).
pub fn discontinuity_settings(s: &Settings) -> DiscontinuitySettings {
    DiscontinuitySettings::new(s.element_size, s.patch_size, s.min_element_size)
}

/// Meshes and solves a prepared scene: a uniform or discontinuity start mesh, then for the
/// adaptive kinds: solve, split where radiosity changes fast, re-solve, until nothing needs
/// splitting or the limits are reached. Returns the mesh, its solution and the time spent
/// meshing (solves excluded).
pub fn mesh_and_solve(
    scene: &PreparedScene,
    solve: &SolveSettings,
    progress: &dyn Progress,
) -> Result<(Mesh, Solution, Duration), SolveError> {
    let t = Instant::now();
    let mesh = match scene.settings.meshing {
        Meshing::Uniform | Meshing::Adaptive => uniform::mesh(scene, mesh_settings(&scene.settings)),
        Meshing::Discontinuity | Meshing::DiscontinuityAdaptive => {
            discontinuity::mesh(scene, &discontinuity_settings(&scene.settings))?.0
        }
    };
    let mut mesh_time = t.elapsed();
    let mut solution = solve::solve(scene, &mesh, solve, progress)?;
    if matches!(scene.settings.meshing, Meshing::Uniform | Meshing::Discontinuity) {
        return Ok((mesh, solution, mesh_time));
    }
    let adaptive = adaptive_settings(&scene.settings);
    let mut refining = AdaptiveMesh::new(mesh);
    for _ in 0..adaptive.max_rounds {
        if solution.stats.cancelled {
            break;
        }
        let t = Instant::now();
        let marked = if scene.settings.shading == Shading::Quadratic {
            // Quadratic elements: the value gathered at each centre against the quadratic
            // prediction there from the element's other nodes.
            let mesh = &refining.mesh;
            let (nodes, node_values) = vertex_gather::gather_quadratic(scene, mesh, &solution, true);
            let (observed, predicted): (Vec<Rgb>, Vec<Rgb>) = (0..mesh.elements.len())
                .map(|e| {
                    (
                        node_values[nodes.centre_node(e)],
                        nodes.centre_prediction(mesh, &node_values, e),
                    )
                })
                .unzip();
            refining.elements_to_refine_by(&observed, &predicted, &adaptive)
        } else {
            // The element's own value (its centre's, from the solve's ray-cast kernel) against
            // the Gouraud interpolation of the (averaged or gathered) corners there.
            let values: Vec<_> = (0..refining.mesh.elements.len())
                .map(|e| solution.display_radiosity(&refining.mesh, e, true))
                .collect();
            let vertex = match scene.settings.vertex_radiosity {
                VertexRadiosity::Average => refining.mesh.vertex_average(&values),
                VertexRadiosity::Gather => {
                    let gathered =
                        vertex_gather::gather(scene, &refining.mesh, &solution, &vertex_gather::settings_for(scene));
                    vertex_gather::display_values(&refining.mesh, &solution, &gathered, true)
                }
            };
            refining.elements_to_refine_with(&values, &vertex, &adaptive)
        };
        let split = refining.refine(&marked);
        mesh_time += t.elapsed();
        if split == 0 {
            break;
        }
        solution = solve::solve(scene, &refining.mesh, solve, progress)?;
    }
    Ok((refining.mesh, solution, mesh_time))
}

/// The display structure of a solution for `shading`: quadratic elements over gathered nodes,
/// Gouraud over gathered vertices (with `vertex_radiosity = "gather"`), or over averaged ones.
pub fn display_mesh<'a>(
    scene: &PreparedScene,
    mesh: &'a Mesh,
    solution: &Solution,
    shading: Shading,
    ambient: bool,
) -> DisplayMesh<'a> {
    let values = || {
        (0..mesh.elements.len())
            .map(|e| solution.display_radiosity(mesh, e, ambient))
            .collect()
    };
    match shading {
        Shading::Quadratic => {
            let (nodes, node_values) = vertex_gather::gather_quadratic(scene, mesh, solution, ambient);
            DisplayMesh::with_quadratic(mesh, values(), nodes, node_values)
        }
        Shading::Gouraud if scene.settings.vertex_radiosity == VertexRadiosity::Gather => {
            let gathered = vertex_gather::gather(scene, mesh, solution, &vertex_gather::settings_for(scene));
            DisplayMesh::with_vertex_values(
                mesh,
                values(),
                vertex_gather::display_values(mesh, solution, &gathered, ambient),
            )
        }
        _ => DisplayMesh::new(mesh, solution, ambient),
    }
}

/// A camera that frames the whole scene from its −z side, for scenes without cameras.
pub fn default_camera(scene: &PreparedScene) -> Camera {
    let (lo, hi) = scene.bounds;
    let centre = 0.5 * (lo + hi);
    let radius = 0.5 * (hi - lo).length();
    let fov_deg = 50.0f32;
    let distance = radius / (fov_deg.to_radians() * 0.5).sin();
    Camera {
        name: "default".into(),
        position: centre - glam::Vec3::Z * distance,
        look_at: centre,
        up: glam::Vec3::Y,
        fov_deg,
    }
}

/// A short human summary of a solve.
pub fn summary(mesh: &Mesh, solution: &Solution, settings: &SolveSettings) -> String {
    let s = &solution.stats;
    let b = EnergyBalance::of(mesh, solution);
    let pct = |x: glam::Vec3| 100.0 * solve::power_of(x) / solve::power_of(b.emitted).max(f32::MIN_POSITIVE);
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
         energy:        emitted {:.3} W = absorbed {:.1} % + unshot {:.1} % + escaped {:.1} %{hierarchy}",
        mesh.elements.len(),
        mesh.patches.len(),
        mesh.vertices.len(),
        settings.form_factors.method,
        s.rays,
        rays_per_s / 1e6,
        ff,
        s.form_factor_bytes as f64 / (1u64 << 20) as f64,
        settings.solver,
        s.iterations,
        s.solve_time.as_secs_f64(),
        if s.cancelled { " (interrupted)" } else { "" },
        100.0 * s.unshot_fraction,
        100.0 * settings.threshold,
        solve::power_of(b.emitted),
        pct(b.absorbed),
        pct(b.unshot),
        pct(b.escaped),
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
    /// Samples per pixel of the path tracer (rounded up to a square).
    pub path_samples: u32,
    pub shading: crate::enums::Shading,
    /// Ambient term for unconverged solutions.
    pub ambient: bool,
    /// Hemisphere rays per shading point for final gather.
    pub gather_rays: u32,
    pub seed: u64,
    /// Draw the element edges over the image (when a mesh is given).
    pub show_mesh: bool,
}

impl crate::enums::RenderMode {
    /// Whether the mode reads a radiosity solution (the others trace the scene alone).
    pub fn needs_solution(self) -> bool {
        use crate::enums::RenderMode::*;
        matches!(self, Radiosity | Indirect | Gather)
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
        gather_rays: s.gather_rays,
        shading: s.shading,
        ambient: s.ambient,
        seed: s.seed,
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
            let display = display_mesh(scene, mesh, solution, s.shading, s.ambient);
            let image = display.render(
                camera,
                &DisplaySettings {
                    width: s.width,
                    height: s.height,
                    supersampling: s.supersampling.max(1),
                    shading: s.shading,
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
}
