//! `radiosity`: render scenes by the radiosity method.
//!
//! With no arguments it renders the built-in Cornell box to `cornell-box.png`.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, builder::PossibleValuesParser};
use indicatif::{ProgressBar, ProgressStyle};

use radiosity::enums::{FormFactorMethod, Meshing, RenderMode, Shading, Solver, VertexRadiosity};
use radiosity::export;
use radiosity::pipeline;
use radiosity::prepared::PreparedScene;
use radiosity::ray::RayBackend;
use radiosity::render::{Exposure, ToneMap};
use radiosity::scene::{
    self, SceneDescription,
    builtin::{BUILTIN_SCENES, GENERATED_SCENES},
};
use radiosity::solve::Progress;

#[derive(Parser)]
#[command(
    name = "radiosity",
    version,
    about = "Global illumination by the radiosity method",
    long_about = "Global illumination by the radiosity method: meshes a scene into patches and \
                  elements, computes form factors with visibility, solves B = E + ρFB, and renders \
                  the viewpoint-independent solution from any number of cameras.\n\n\
                  With no command, renders the built-in Cornell box to cornell-box.png."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Solve a scene (or load a saved solution) and render it to an image (PNG, EXR or HDR by
    /// extension).
    Render(Box<RenderArgs>),
    /// Solve a scene and save the solution (.radsol) for `render --solution` and `export`.
    Solve(Box<SolveArgs>),
    /// Bake a solution (a .radsol, or a scene solved now) into a .glb or .ply with vertex colours.
    Export(Box<ExportArgs>),
    /// Illuminance on a work plane: a CSV of grid points and a false-colour PNG with a legend.
    Grid(Box<GridArgs>),
    /// List the built-in scenes.
    Scenes,
    /// Render the lecture's comparison pictures from the built-in scenes into OUT_DIR, with an
    /// index.html showing them side by side with their settings and timings.
    Gallery(GalleryArgs),
}

#[derive(Args)]
struct GridArgs {
    #[command(flatten)]
    scene: SceneArgs,

    /// The work plane: `y=H` (horizontal at height H m, facing up), or `x=…`/`z=…` (facing +x/+z).
    #[arg(long, allow_hyphen_values = true)]
    plane: String,

    /// Distance between grid points, m.
    #[arg(long, default_value_t = 0.25)]
    spacing: f32,

    /// The rectangle to cover, `u0,v0,u1,v1` in the plane's axes (x,z for `y=…`; z,y for `x=…`;
    /// x,y for `z=…`). Defaults to the scene's bounds.
    #[arg(long, allow_hyphen_values = true)]
    region: Option<String>,

    /// CSV output (x, y, z, illuminance r, g, b and luminance). Defaults to SCENE-grid.csv.
    #[arg(short, long)]
    output: Option<PathBuf>,

    /// False-colour PNG output. Defaults to the CSV's name with `.png`.
    #[arg(long)]
    png: Option<PathBuf>,

    /// Shadow rays per area light per grid point (rounded to a square).
    #[arg(long, default_value_t = 16)]
    light_rays: u32,

    /// Hemisphere rays per grid point for indirect light (rounded up to a square).
    #[arg(long, default_value_t = 256)]
    gather_rays: u32,

    /// Do not add the ambient term to an unconverged progressive solution.
    #[arg(long)]
    no_ambient: bool,
}

#[derive(Args)]
struct GalleryArgs {
    /// Folder for the images and index.html (created if missing).
    out_dir: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 320)]
    width: u32,
    /// Image height in pixels.
    #[arg(long, default_value_t = 320)]
    height: u32,
    /// Samples per pixel of the path-traced references.
    #[arg(long, default_value_t = 256)]
    spp: u32,
    /// Hemisphere rays per shading point for final gather.
    #[arg(long, default_value_t = 64)]
    gather_rays: u32,
}

/// Where the scene comes from and how it is meshed and solved: shared by `render`, `solve` and
/// `export`.
#[derive(Args)]
struct SceneArgs {
    /// A scene file (.toml or .json), a mesh file with emitters (.obj, .gltf, .glb), or the name
    /// of a built-in scene (see `radiosity scenes`); `export` also takes a saved solution
    /// (.radsol). Defaults to `cornell-box`.
    scene: Option<String>,

    /// Target element count: a generated scene (`office`) picks its desk grid and element size
    /// to meet it; any other scene its uniform element and patch edge (keeping their ratio).
    #[arg(long)]
    size: Option<usize>,

    /// How to solve B = E + ρFB.
    #[arg(long, value_parser = PossibleValuesParser::new(Solver::names()))]
    solver: Option<String>,

    /// How to compute form factors.
    #[arg(long = "form-factors", value_parser = PossibleValuesParser::new(FormFactorMethod::names()))]
    form_factors: Option<String>,

    /// Largest element edge in metres (uniform meshing of receivers).
    #[arg(long)]
    element_size: Option<f32>,

    /// Largest patch edge in metres (shooters of progressive refinement).
    #[arg(long)]
    patch_size: Option<f32>,

    /// Stop when unshot (or residual) power falls below this fraction of the emitted power.
    #[arg(long)]
    threshold: Option<f32>,

    /// Most shots (progressive) or sweeps (matrix solvers).
    #[arg(long)]
    max_iterations: Option<usize>,

    /// Shadow rays per element–patch pair (ray-cast form factors).
    #[arg(long)]
    shadow_rays: Option<u32>,

    /// Hemicube top-face resolution in pixels.
    #[arg(long)]
    hemicube_resolution: Option<u32>,

    /// Seed for every random choice.
    #[arg(long)]
    seed: Option<u64>,

    /// Meshing: uniform; adaptive (split where radiosity changes fast, re-solve); discontinuity
    /// (shadow outlines and contact lines as element edges); discontinuity-adaptive (both).
    #[arg(long, value_parser = PossibleValuesParser::new(Meshing::names()))]
    meshing: Option<String>,

    /// Gouraud vertex radiosities (and the adaptive criterion's): average of the elements
    /// around each vertex, or gathered at the vertex from lights and the solution.
    #[arg(long, value_parser = PossibleValuesParser::new(VertexRadiosity::names()))]
    vertex_radiosity: Option<String>,

    /// Adaptive meshing: relative threshold on the interpolation error of an element.
    #[arg(long)]
    adaptive_threshold: Option<f32>,

    /// Adaptive meshing: absolute threshold, W/m².
    #[arg(long)]
    adaptive_absolute: Option<f32>,

    /// Adaptive meshing: smallest element edge, metres.
    #[arg(long)]
    min_element_size: Option<f32>,

    /// Adaptive meshing: most splits of a start element.
    #[arg(long)]
    max_subdivisions: Option<u8>,

    /// Hierarchical solver: refine a link while the radiosity it may carry exceeds this fraction
    /// of the mean initial radiosity (smaller: more links, less error).
    #[arg(long)]
    hierarchical_epsilon: Option<f32>,

    /// Hierarchical solver: do not split nodes of at most this area, m².
    #[arg(long)]
    hierarchical_min_area: Option<f32>,

    /// Hierarchical solver: stop when no element's radiosity changes by more than this fraction
    /// of the mean radiosity in an iteration.
    #[arg(long)]
    hierarchical_tolerance: Option<f32>,

    /// Hierarchical solver: after convergence, gather every element from the links above it
    /// (one more bounce at element resolution: less error, about twice the time) [default: true].
    #[arg(long)]
    hierarchical_final_gather: Option<bool>,

    /// Largest full form-factor matrix to allocate, in GiB (matrix solvers) [default: 8].
    #[arg(long)]
    matrix_memory_gib: Option<f64>,

    /// Ray-casting backend.
    #[arg(long, default_value = "obvhs", value_parser = PossibleValuesParser::new(RayBackend::names()))]
    ray_backend: String,

    /// No progress bar.
    #[arg(short, long)]
    quiet: bool,
}

impl SceneArgs {
    /// The options that change the solve, by flag, where given: they make no sense for a
    /// solution that is already solved.
    fn solve_options_given(&self) -> Vec<&'static str> {
        [
            ("--solver", self.solver.is_some()),
            ("--form-factors", self.form_factors.is_some()),
            ("--element-size", self.element_size.is_some()),
            ("--patch-size", self.patch_size.is_some()),
            ("--threshold", self.threshold.is_some()),
            ("--max-iterations", self.max_iterations.is_some()),
            ("--shadow-rays", self.shadow_rays.is_some()),
            ("--hemicube-resolution", self.hemicube_resolution.is_some()),
            ("--seed", self.seed.is_some()),
            ("--matrix-memory-gib", self.matrix_memory_gib.is_some()),
            ("--meshing", self.meshing.is_some()),
            ("--adaptive-threshold", self.adaptive_threshold.is_some()),
            ("--adaptive-absolute", self.adaptive_absolute.is_some()),
            ("--min-element-size", self.min_element_size.is_some()),
            ("--max-subdivisions", self.max_subdivisions.is_some()),
            ("--size", self.size.is_some()),
            ("--hierarchical-epsilon", self.hierarchical_epsilon.is_some()),
            ("--hierarchical-min-area", self.hierarchical_min_area.is_some()),
            ("--hierarchical-tolerance", self.hierarchical_tolerance.is_some()),
            ("--hierarchical-final-gather", self.hierarchical_final_gather.is_some()),
        ]
        .into_iter()
        .filter_map(|(flag, given)| given.then_some(flag))
        .collect()
    }

    fn scene_spec(&self) -> &str {
        self.scene.as_deref().unwrap_or("cornell-box")
    }

    fn backend(&self) -> Result<RayBackend> {
        self.ray_backend.parse().map_err(anyhow::Error::msg)
    }
}

#[derive(Args)]
struct RenderArgs {
    #[command(flatten)]
    scene: SceneArgs,

    /// Render a saved solution (from `radiosity solve`) instead of solving a scene.
    #[arg(long, value_name = "FILE.radsol", conflicts_with = "scene")]
    solution: Option<PathBuf>,

    /// Output image; `.png` is sRGB with exposure, `.exr`/`.hdr` linear radiance in W/(m²·sr).
    /// Defaults to SCENE.png. With several cameras, `-CAMERA` is added before the extension.
    #[arg(short, long)]
    output: Option<PathBuf>,

    /// Camera to render: a camera name from the scene, or `all`. Defaults to the first camera.
    #[arg(long)]
    camera: Option<String>,

    /// Display shading.
    #[arg(long, value_parser = PossibleValuesParser::new(Shading::names()))]
    shading: Option<String>,

    /// Image width in pixels.
    #[arg(long, default_value_t = 512)]
    width: u32,

    /// Image height in pixels.
    #[arg(long, default_value_t = 512)]
    height: u32,

    /// Supersampling: N×N primary rays per pixel.
    #[arg(long, default_value_t = 2)]
    supersampling: u32,

    /// How to make the image from the solution (or, for `whitted` and `path`, from the scene alone).
    #[arg(long, default_value = "radiosity", value_parser = PossibleValuesParser::new(RenderMode::names()))]
    render: String,

    /// Samples per pixel of the path tracer (`--render path`).
    #[arg(long, default_value_t = 256)]
    spp: u32,

    /// Hemisphere rays per shading point for final gather (`--render gather`).
    #[arg(long, default_value_t = 64)]
    gather_rays: u32,

    /// Exposure for PNG output: `auto`, or EV stops (radiance × 2^EV).
    #[arg(long, default_value = "auto", allow_hyphen_values = true)]
    exposure: String,

    /// Draw the element edges over the image.
    #[arg(long)]
    show_mesh: bool,

    /// Tone curve for PNG output.
    #[arg(long, default_value = "clamp", value_parser = PossibleValuesParser::new(ToneMap::names()))]
    tonemap: String,

    /// Do not add the ambient term to an unconverged progressive solution.
    #[arg(long)]
    no_ambient: bool,
}

#[derive(Args)]
struct SolveArgs {
    #[command(flatten)]
    scene: SceneArgs,

    /// The saved solution (.radsol); defaults to SCENE.radsol.
    #[arg(short, long)]
    output: Option<PathBuf>,
}

#[derive(Args)]
struct ExportArgs {
    #[command(flatten)]
    scene: SceneArgs,

    /// Output: `.glb` (binary glTF 2.0) or `.ply` (binary PLY), with the solution baked into
    /// vertex colours; or `.obj` (+ `.mtl`), the scene's surfaces and materials.
    #[arg(short, long)]
    output: PathBuf,

    /// `gouraud`: vertex radiosities averaged over the elements around each vertex; `flat`: every
    /// element its own vertices and colour. Defaults to the scene's shading.
    #[arg(long, value_parser = PossibleValuesParser::new(Shading::names()))]
    shading: Option<String>,

    /// Exposure of the baked colours: `auto`, or EV stops (radiance × 2^EV).
    #[arg(long, default_value = "auto", allow_hyphen_values = true)]
    exposure: String,

    /// Do not add the ambient term to an unconverged progressive solution.
    #[arg(long)]
    no_ambient: bool,

    /// Also bake a lightmap atlas (OUTPUT with `.lightmap.exr`: linear radiance B/π, as
    /// `--shading` displays it) and put its coordinates in the .glb as TEXCOORD_0.
    #[arg(long)]
    lightmap: bool,

    /// Lightmap resolution, texels per metre.
    #[arg(long, default_value_t = 128.0)]
    texels_per_metre: f32,
}

/// `println!` that ends the process quietly when stdout is closed (`radiosity … | head`).
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write;
        if writeln!(std::io::stdout(), $($t)*).is_err() {
            std::process::exit(0);
        }
    }};
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Scenes) => {
            for (name, _, about) in BUILTIN_SCENES {
                say!("{name:14} {about}");
            }
            for (name, about) in GENERATED_SCENES {
                say!("{name:14} {about}");
            }
            Ok(())
        }
        Some(Command::Render(args)) => render(*args),
        Some(Command::Solve(args)) => solve(*args),
        Some(Command::Export(args)) => export(*args),
        Some(Command::Gallery(args)) => gallery(args),
        Some(Command::Grid(args)) => grid(*args),
        None => match Cli::parse_from(["radiosity", "render"]).command {
            Some(Command::Render(args)) => render(*args),
            _ => bail!("internal error: the default `render` command did not parse"),
        },
    }
}

/// The scene of `spec` and its name. A generated scene meets `size` itself; for any other the
/// size is returned, for the uniform mesh to meet once the scene is prepared.
fn load_scene(spec: &str, size: Option<usize>) -> Result<(SceneDescription, String, Option<usize>)> {
    let path = Path::new(spec);
    let is_file_like = path.extension().is_some() || path.exists();
    if is_file_like {
        let loaded = scene::load_file_with_warnings(path)?;
        for w in &loaded.warnings {
            eprintln!("warning: {w}");
        }
        let desc = loaded.description;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
        return Ok((desc, stem, size));
    }
    if scene::builtin::GENERATED_SCENES.iter().any(|(name, _)| *name == spec) {
        return Ok((scene::builtin::builtin_sized(spec, size)?, spec.to_string(), None));
    }
    Ok((scene::builtin::builtin(spec)?, spec.to_string(), size))
}

/// Largest `--size` of a scene that is not generated (the office's limit too).
const MAX_MESH_SIZE: usize = radiosity::scene::office::SIZE_RANGE.1;

/// Sets the uniform element and patch edges for about `target` elements (the patch edge keeps
/// its ratio to the element edge), printing what they give.
fn size_mesh(scene: &mut PreparedScene, target: usize) {
    let n = pipeline::size_uniform_mesh(scene, target);
    say!(
        "mesh size:     {n} uniform elements for --size {target}: element edge {:.4} m, patch edge {:.4} m",
        scene.settings.element_size,
        scene.settings.patch_size
    );
    // Past this, a solver other than the hierarchical one takes minutes to hours.
    const LARGE: usize = 50_000;
    if n > LARGE && scene.settings.solver != Solver::Hierarchical {
        eprintln!(
            "note: {n} elements: {}'s form factors grow as patches × elements; `--solver hierarchical` grows linearly",
            scene.settings.solver
        );
    }
    if n as f64 > 1.25 * target as f64 {
        eprintln!(
            "warning: --size {target} is below what the scene's {} surfaces allow (one element per quad and per fan triangle): meshed to {n}",
            scene.surfaces.len()
        );
    }
}

fn apply_overrides(desc: &mut SceneDescription, args: &SceneArgs) -> Result<()> {
    let s = &mut desc.settings;
    // Options named like the settings they override: numbers copied, names parsed.
    macro_rules! copy {
        ($($field:ident),+) => {
            $(if let Some(v) = args.$field {
                s.$field = v;
            })+
        };
    }
    macro_rules! parse {
        ($($field:ident),+) => {
            $(if let Some(v) = &args.$field {
                s.$field = v.parse().map_err(anyhow::Error::msg)?;
            })+
        };
    }
    parse!(solver, form_factors, meshing, vertex_radiosity);
    if let Some(v) = args.element_size {
        s.element_size = v;
        if args.patch_size.is_none() {
            s.patch_size = s.patch_size.max(v);
        }
    }
    copy!(
        patch_size,
        threshold,
        max_iterations,
        shadow_rays,
        hemicube_resolution,
        seed,
        adaptive_threshold,
        adaptive_absolute,
        min_element_size,
        max_subdivisions,
        hierarchical_epsilon,
        hierarchical_min_area,
        hierarchical_tolerance,
        hierarchical_final_gather
    );
    // The overridden settings go through the same checks as a scene file's.
    scene::load::check_description(desc).context("invalid option")?;
    Ok(())
}

/// Progress bar plus Ctrl-C: the solver stops at the next iteration and keeps its work.
struct CliProgress {
    bar: ProgressBar,
    stop: Arc<AtomicBool>,
}

impl Progress for CliProgress {
    fn update(&self, iteration: usize, unshot_fraction: f32) {
        self.bar.set_position(iteration as u64);
        self.bar.set_message(format!("unshot {:.3} %", 100.0 * unshot_fraction));
    }
    fn stage(&self, name: &str, done: f32) {
        self.bar.set_message(format!("{name} {:.0} %", 100.0 * done));
    }
    fn cancelled(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

fn parse_exposure(text: &str) -> Result<Exposure> {
    Ok(match text {
        "auto" => Exposure::Auto,
        ev => Exposure::Ev(
            ev.parse()
                .with_context(|| format!("--exposure: `{ev}` is neither `auto` nor a number"))?,
        ),
    })
}

/// A mesh and its solution, solved now or loaded from a file.
type Solved = (radiosity::mesh::Mesh, radiosity::solve::Solution);

/// Reads a saved solution and prepares its scene, printing what it holds.
fn load_solution(path: &Path, backend: RayBackend) -> Result<(PreparedScene, Solved)> {
    let t = Instant::now();
    let saved = export::solution::read(path)?;
    let scene = saved.prepare(backend).with_context(|| path.display().to_string())?;
    say!(
        "solution:      {} ({} surfaces, {} lights, read and prepared in {:.3} s)",
        path.display(),
        scene.surfaces.len(),
        scene.lights.len(),
        t.elapsed().as_secs_f64()
    );
    say!(
        "{}",
        pipeline::summary(&saved.mesh, &saved.solution, &pipeline::solve_settings(&scene.settings))
    );
    Ok((scene, (saved.mesh, saved.solution)))
}

/// Loads the scene of SceneArgs with its overrides and prepares it, printing a line.
fn prepare_scene(args: &SceneArgs) -> Result<(SceneDescription, PreparedScene, String)> {
    let (mut desc, stem, mesh_target) = load_scene(args.scene_spec(), args.size)?;
    if let Some(target) = mesh_target {
        if args.element_size.is_some() || args.patch_size.is_some() {
            bail!(
                "--size sets the element and patch size of {stem}: give --size or --element-size/--patch-size, not both"
            );
        }
        if !(1..=MAX_MESH_SIZE).contains(&target) {
            bail!("--size {target} is out of range: 1 to {MAX_MESH_SIZE} elements");
        }
    }
    apply_overrides(&mut desc, args)?;
    if args.matrix_memory_gib.is_some_and(|g| g.is_nan() || g <= 0.0) {
        bail!("--matrix-memory-gib must be positive");
    }
    let t = Instant::now();
    let mut scene = PreparedScene::with_backend(&desc, args.backend()?)?;
    say!(
        "scene:         {stem} ({} surfaces, {} lights, prepared in {:.3} s)",
        scene.surfaces.len(),
        scene.lights.len(),
        t.elapsed().as_secs_f64()
    );
    if let Some(target) = mesh_target {
        size_mesh(&mut scene, target);
        // A saved solution's scene then says how it was meshed.
        desc.settings.element_size = scene.settings.element_size;
        desc.settings.patch_size = scene.settings.patch_size;
    }
    Ok((desc, scene, stem))
}

fn refuse_solve_options(args: &SceneArgs, what: &str) -> Result<()> {
    let given = args.solve_options_given();
    if !given.is_empty() {
        bail!(
            "{} would change the solve, but {what} is solved already: solve the scene again instead",
            given.join(", ")
        );
    }
    Ok(())
}

fn render(args: RenderArgs) -> Result<()> {
    let exposure = parse_exposure(&args.exposure)?;
    if args.width == 0 || args.height == 0 || args.width > 16384 || args.height > 16384 {
        bail!("--width and --height must be between 1 and 16384");
    }
    let mode: RenderMode = args.render.parse().map_err(anyhow::Error::msg)?;
    let tone_map: ToneMap = args.tonemap.parse().map_err(anyhow::Error::msg)?;
    let (scene, solved, stem) = match &args.solution {
        Some(path) => {
            refuse_solve_options(&args.scene, "a saved solution")?;
            let (mut scene, solved) = load_solution(path, args.scene.backend()?)?;
            // How vertex values are displayed does not change the saved solve.
            if let Some(v) = &args.scene.vertex_radiosity {
                scene.settings.vertex_radiosity = v.parse().map_err(anyhow::Error::msg)?;
            }
            let stem = path
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("solution")
                .to_string();
            (scene, Some(solved), stem)
        }
        None => {
            let (_, mut scene, stem) = prepare_scene(&args.scene)?;
            // Quadratic shading also changes what adaptive refinement checks.
            if let Some(v) = &args.shading {
                scene.settings.shading = v.parse().map_err(anyhow::Error::msg)?;
            }
            let solved = if mode.needs_solution() || args.show_mesh {
                Some(solve_scene(&scene, &stem, &args.scene)?)
            } else {
                None
            };
            (scene, solved, stem)
        }
    };
    let mut cameras = scene.cameras.clone();
    if cameras.is_empty() {
        cameras.push(pipeline::default_camera(&scene));
    }
    let chosen: Vec<_> = match args.camera.as_deref() {
        None => vec![cameras[0].clone()],
        Some("all") => cameras.clone(),
        Some(name) => match cameras.iter().find(|c| c.name == name) {
            Some(c) => vec![c.clone()],
            None => bail!(
                "no camera `{name}` in the scene; cameras: {}",
                cameras.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join(", ")
            ),
        },
    };
    let shading = match &args.shading {
        Some(v) => v.parse().map_err(anyhow::Error::msg)?,
        None => scene.settings.shading,
    };

    let image_settings = pipeline::ImageSettings {
        mode,
        width: args.width,
        height: args.height,
        supersampling: args.supersampling.clamp(1, 16),
        path_samples: args.spp.clamp(1, 1 << 20),
        shading,
        ambient: !args.no_ambient,
        gather_rays: args.gather_rays.clamp(1, 1 << 16),
        seed: scene.settings.seed,
        show_mesh: args.show_mesh,
    };
    let base = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{stem}.png")));
    for camera in &chosen {
        let t = Instant::now();
        let (image, error) =
            pipeline::render_estimate(&scene, solved.as_ref().map(|(m, s)| (m, s)), camera, &image_settings)?;
        let path = if chosen.len() > 1 {
            with_suffix(&base, &camera.name)
        } else {
            base.clone()
        };
        image.save_with(&path, exposure, tone_map)?;
        say!(
            "image:         {} ({}×{}, camera `{}`, {} mode, {} shading, {:.3} s)",
            path.display(),
            args.width,
            args.height,
            camera.name,
            mode,
            image_settings.shading,
            t.elapsed().as_secs_f64()
        );
        if let Some(e) = error {
            say!(
                "convergence:   mean relative standard error of the pixels {:.2} %",
                100.0 * e
            );
        }
    }
    Ok(())
}

fn solve(args: SolveArgs) -> Result<()> {
    let (desc, scene, stem) = prepare_scene(&args.scene)?;
    let (mesh, solution) = solve_scene(&scene, &stem, &args.scene)?;
    let path = args.output.unwrap_or_else(|| PathBuf::from(format!("{stem}.radsol")));
    let t = Instant::now();
    export::solution::write(&path, &desc, &scene, &mesh, &solution)?;
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    say!(
        "solution:      {} ({:.2} MiB, written in {:.3} s)",
        path.display(),
        bytes as f64 / (1u64 << 20) as f64,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

fn export(args: ExportArgs) -> Result<()> {
    let exposure = parse_exposure(&args.exposure)?;
    let spec = args.scene.scene_spec();
    if args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
        // Geometry and materials only: no solve needed.
        let scene = if Path::new(spec).extension().is_some_and(|e| e == "radsol") {
            load_solution(Path::new(spec), args.scene.backend()?)?.0
        } else {
            prepare_scene(&args.scene)?.1
        };
        export::obj::write(&args.output, &scene)?;
        say!(
            "export:        {} and its .mtl ({} surfaces)",
            args.output.display(),
            scene.surfaces.len()
        );
        return Ok(());
    }
    let (mut scene, (mesh, solution)) = if Path::new(spec).extension().is_some_and(|e| e == "radsol") {
        refuse_solve_options(&args.scene, "a saved solution")?;
        load_solution(Path::new(spec), args.scene.backend()?)?
    } else {
        let (_, scene, stem) = prepare_scene(&args.scene)?;
        let solved = solve_scene(&scene, &stem, &args.scene)?;
        (scene, solved)
    };
    if args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) {
        export::obj::write(&args.output, &scene)?;
        say!(
            "export:        {} and its .mtl ({} surfaces)",
            args.output.display(),
            scene.surfaces.len()
        );
        return Ok(());
    }
    let shading = match &args.shading {
        Some(v) => v.parse().map_err(anyhow::Error::msg)?,
        None => scene.settings.shading,
    };
    let t = Instant::now();
    let vertex_radiosity = match &args.scene.vertex_radiosity {
        Some(v) => v.parse().map_err(anyhow::Error::msg)?,
        None => scene.settings.vertex_radiosity,
    };
    // How vertex values are made does not change the solve (a saved one included).
    scene.settings.vertex_radiosity = vertex_radiosity;
    let gathered = ((vertex_radiosity == VertexRadiosity::Gather && shading == Shading::Gouraud)
        || shading == Shading::Quadratic)
        .then(|| {
            let g = radiosity::solve::vertex_gather::gather(
                &scene,
                &mesh,
                &solution,
                &radiosity::solve::vertex_gather::settings_for(&scene),
            );
            radiosity::solve::vertex_gather::display_values(&mesh, &solution, &g, !args.no_ambient)
        });
    let baked = export::BakedMesh::with_vertex_values(
        &mesh,
        &solution,
        &export::BakeSettings {
            shading,
            ambient: !args.no_ambient,
            exposure,
        },
        gathered.as_deref(),
    );
    let baked = if args.lightmap {
        if !(args.texels_per_metre.is_finite() && args.texels_per_metre > 0.0 && args.texels_per_metre <= 10_000.0) {
            bail!("--texels-per-metre must be in (0, 10000]");
        }
        let settings = export::lightmap::LightmapSettings {
            texels_per_metre: args.texels_per_metre,
            ..Default::default()
        };
        // Texels show what the display shows: flat, Gouraud (averaged or gathered) or quadratic.
        let display = pipeline::display_mesh(&scene, &mesh, &solution, shading, !args.no_ambient);
        let map = export::lightmap::Lightmap::bake_display(&scene, &mesh, &display, shading, &settings);
        let path = args.output.with_extension("lightmap.exr");
        map.image.save(&path, Exposure::Auto)?;
        say!(
            "lightmap:      {} ({}×{} texels)",
            path.display(),
            map.image.width,
            map.image.height
        );
        baked.with_lightmap(&map)
    } else {
        baked
    };
    export::write(&args.output, &baked)?;
    say!(
        "export:        {} ({} vertices, {} faces, {} shading, exposure scale {:.4}, {:.3} s)",
        args.output.display(),
        baked.positions.len(),
        baked.faces.len(),
        shading,
        baked.exposure_scale,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Meshes and solves, with a progress bar and Ctrl-C handling, and prints the summary.
fn solve_scene(scene: &PreparedScene, stem: &str, args: &SceneArgs) -> Result<Solved> {
    let mut solve_settings = pipeline::solve_settings(&scene.settings);
    if let Some(gib) = args.matrix_memory_gib {
        solve_settings.matrix_memory_limit = (gib * (1u64 << 30) as f64) as u64;
    }
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        // Without a handler (e.g. one already installed) Ctrl-C simply ends the process.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed));
    }
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {prefix} {pos} iterations, {msg}")
            .expect("static template"),
    );
    bar.set_prefix(format!("{} {}", scene.settings.solver, stem));
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    let progress = CliProgress { bar, stop };
    let (mesh, solution, mesh_time) = pipeline::mesh_and_solve(scene, &solve_settings, &progress)?;
    progress.bar.finish_and_clear();
    say!(
        "meshing:       {}, {:.3} s",
        scene.settings.meshing,
        mesh_time.as_secs_f64()
    );
    say!("{}", pipeline::summary(&mesh, &solution, &solve_settings));
    if solution.stats.cancelled {
        say!("interrupted:   using the solution so far (with the ambient term)");
    }
    Ok((mesh, solution))
}

fn grid(args: GridArgs) -> Result<()> {
    use radiosity::grid::{GridSettings, Region, WorkPlane, illuminance_grid};
    // Check the grid's own options before the (long) solve.
    let plane: WorkPlane = args.plane.parse().context("--plane")?;
    let region: Option<Region> = args.region.as_deref().map(str::parse).transpose().context("--region")?;
    if !(args.spacing.is_finite() && args.spacing > 0.0) {
        bail!("--spacing must be a positive number of metres, got {}", args.spacing);
    }
    let (_, scene, stem) = prepare_scene(&args.scene)?;
    let (mesh, solution) = solve_scene(&scene, &stem, &args.scene)?;
    let settings = GridSettings {
        region,
        light_rays: args.light_rays.clamp(1, 1 << 12),
        gather_rays: args.gather_rays.clamp(1, 1 << 16),
        shading: scene.settings.shading,
        ambient: !args.no_ambient,
        seed: scene.settings.seed,
        ..GridSettings::new(plane, args.spacing)
    };
    let t = Instant::now();
    let grid = illuminance_grid(&scene, &mesh, &solution, &settings)?;
    let csv = args.output.unwrap_or_else(|| PathBuf::from(format!("{stem}-grid.csv")));
    let png = args.png.unwrap_or_else(|| csv.with_extension("png"));
    grid.save_csv(&csv)?;
    grid.save_png(&png)?;
    let (u, v) = plane.in_plane_names();
    say!(
        "grid:          {} × {} points on {plane} ({u} {:.3}…{:.3} m, {v} {:.3}…{:.3} m, spacing {} m), {:.3} s",
        grid.columns(),
        grid.rows(),
        grid.u[0],
        grid.u[grid.u.len() - 1],
        grid.v[0],
        grid.v[grid.v.len() - 1],
        args.spacing,
        t.elapsed().as_secs_f64()
    );
    let s = grid.summary;
    let unit = s.units.symbol();
    let what = match s.units {
        radiosity::photometry::Units::Photometric => "illuminance:",
        radiosity::photometry::Units::Radiometric => "irradiance:",
    };
    say!(
        "{what:<15}min {} {unit}, max {} {unit}, mean {} {unit}",
        radiosity::grid::short(s.min),
        radiosity::grid::short(s.max),
        radiosity::grid::short(s.mean)
    );
    say!("uniformity:    U0 = min/mean = {:.3}", s.uniformity);
    say!("output:        {} and {}", csv.display(), png.display());
    Ok(())
}

fn gallery(args: GalleryArgs) -> Result<()> {
    if args.width == 0 || args.height == 0 || args.width > 8192 || args.height > 8192 {
        bail!("--width and --height must be between 1 and 8192");
    }
    let settings = radiosity::gallery::GallerySettings {
        width: args.width,
        height: args.height,
        path_samples: args.spp.clamp(1, 1 << 20),
        gather_rays: args.gather_rays.clamp(1, 1 << 16),
    };
    let t = Instant::now();
    let entries = radiosity::gallery::build(&args.out_dir, &settings, &mut |line| say!("  {line}"))?;
    say!(
        "gallery:       {} images and index.html in {} ({:.1} s)",
        entries.len(),
        args.out_dir.display(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `out.png` + `front` → `out-front.png`.
fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("image");
    let ext = path.extension().and_then(|s| s.to_str()).unwrap_or("png");
    let safe: String = suffix
        .chars()
        .map(|c| if c.is_alphanumeric() || c == '-' { c } else { '_' })
        .collect();
    path.with_file_name(format!("{stem}-{safe}.{ext}"))
}
