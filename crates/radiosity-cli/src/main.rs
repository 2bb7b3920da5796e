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

use radiosity::enums::{FormFactorMethod, RenderMode, Shading, Solver};
use radiosity::pipeline;
use radiosity::prepared::PreparedScene;
use radiosity::ray::RayBackend;
use radiosity::render::Exposure;
use radiosity::scene::{self, SceneDescription, builtin::BUILTIN_SCENES};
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
    /// Solve a scene and render it to an image (PNG, EXR or HDR by extension).
    Render(Box<RenderArgs>),
    /// List the built-in scenes.
    Scenes,
    /// Render the lecture's comparison pictures from the built-in scenes into OUT_DIR, with an
    /// index.html showing them side by side with their settings and timings.
    Gallery(GalleryArgs),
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

#[derive(Args)]
struct RenderArgs {
    /// A scene file (.toml or .json), a mesh file with emitters (.obj, .gltf, .glb), or the name of
    /// a built-in scene (see `radiosity scenes`).
    #[arg(default_value = "cornell-box")]
    scene: String,

    /// Output image; `.png` is sRGB with exposure, `.exr`/`.hdr` linear radiance in W/(m²·sr).
    /// Defaults to SCENE.png. With several cameras, `-CAMERA` is added before the extension.
    #[arg(short, long)]
    output: Option<PathBuf>,

    /// Camera to render: a camera name from the scene, or `all`. Defaults to the first camera.
    #[arg(long)]
    camera: Option<String>,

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

    /// Do not add the ambient term to an unconverged progressive solution.
    #[arg(long)]
    no_ambient: bool,

    /// Ray-casting backend.
    #[arg(long, default_value = "obvhs", value_parser = PossibleValuesParser::new(RayBackend::names()))]
    ray_backend: String,

    /// Largest full form-factor matrix to allocate, in GiB (matrix solvers).
    #[arg(long, default_value_t = 8.0)]
    matrix_memory_gib: f64,

    /// No progress bar.
    #[arg(short, long)]
    quiet: bool,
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
            Ok(())
        }
        Some(Command::Render(args)) => render(*args),
        Some(Command::Gallery(args)) => gallery(args),
        None => match Cli::parse_from(["radiosity", "render"]).command {
            Some(Command::Render(args)) => render(*args),
            _ => unreachable!("`render` parses as the render command"),
        },
    }
}

fn load_scene(spec: &str) -> Result<(SceneDescription, String)> {
    let path = Path::new(spec);
    let is_file_like = path.extension().is_some() || path.exists();
    if is_file_like {
        let loaded = scene::load_file_with_warnings(path)?;
        for w in &loaded.warnings {
            eprintln!("warning: {w}");
        }
        let desc = loaded.description;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
        return Ok((desc, stem));
    }
    Ok((scene::builtin::builtin(spec)?, spec.to_string()))
}

fn apply_overrides(desc: &mut SceneDescription, args: &RenderArgs) -> Result<()> {
    let s = &mut desc.settings;
    if let Some(v) = &args.solver {
        s.solver = v.parse().map_err(anyhow::Error::msg)?;
    }
    if let Some(v) = &args.form_factors {
        s.form_factors = v.parse().map_err(anyhow::Error::msg)?;
    }
    if let Some(v) = &args.shading {
        s.shading = v.parse().map_err(anyhow::Error::msg)?;
    }
    if let Some(v) = args.element_size {
        s.element_size = v;
        if args.patch_size.is_none() {
            s.patch_size = s.patch_size.max(v);
        }
    }
    if let Some(v) = args.patch_size {
        s.patch_size = v;
    }
    if let Some(v) = args.threshold {
        s.threshold = v;
    }
    if let Some(v) = args.max_iterations {
        s.max_iterations = v;
    }
    if let Some(v) = args.shadow_rays {
        s.shadow_rays = v;
    }
    if let Some(v) = args.hemicube_resolution {
        s.hemicube_resolution = v;
    }
    if let Some(v) = args.seed {
        s.seed = v;
    }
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
    fn cancelled(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

fn render(args: RenderArgs) -> Result<()> {
    let (mut desc, stem) = load_scene(&args.scene)?;
    apply_overrides(&mut desc, &args)?;
    let exposure = match args.exposure.as_str() {
        "auto" => Exposure::Auto,
        ev => Exposure::Ev(
            ev.parse()
                .with_context(|| format!("--exposure: `{ev}` is neither `auto` nor a number"))?,
        ),
    };
    if args.width == 0 || args.height == 0 || args.width > 16384 || args.height > 16384 {
        bail!("--width and --height must be between 1 and 16384");
    }
    if args.matrix_memory_gib.is_nan() || args.matrix_memory_gib <= 0.0 {
        bail!("--matrix-memory-gib must be positive");
    }
    let backend: RayBackend = args.ray_backend.parse().map_err(anyhow::Error::msg)?;

    let t = Instant::now();
    let scene = PreparedScene::with_backend(&desc, backend)?;
    let prepare_time = t.elapsed();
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

    let mode: RenderMode = args.render.parse().map_err(anyhow::Error::msg)?;
    say!(
        "scene:         {stem} ({} surfaces, {} lights, prepared in {:.3} s)",
        scene.surfaces.len(),
        scene.lights.len(),
        prepare_time.as_secs_f64()
    );
    let solved = if mode.needs_solution() {
        Some(solve_scene(&scene, &stem, &args)?)
    } else {
        None
    };

    let image_settings = pipeline::ImageSettings {
        mode,
        width: args.width,
        height: args.height,
        supersampling: args.supersampling.clamp(1, 16),
        path_samples: args.spp.clamp(1, 1 << 20),
        shading: scene.settings.shading,
        ambient: !args.no_ambient,
        gather_rays: args.gather_rays.clamp(1, 1 << 16),
        seed: scene.settings.seed,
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
        image.save(&path, exposure)?;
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

/// Meshes and solves, with a progress bar and Ctrl-C handling, and prints the summary.
fn solve_scene(
    scene: &PreparedScene,
    stem: &str,
    args: &RenderArgs,
) -> Result<(radiosity::mesh::Mesh, radiosity::solve::Solution)> {
    let mut solve_settings = pipeline::solve_settings(&scene.settings);
    solve_settings.matrix_memory_limit = (args.matrix_memory_gib * (1u64 << 30) as f64) as u64;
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
    say!("meshing:       uniform, {:.3} s", mesh_time.as_secs_f64());
    say!("{}", pipeline::summary(&mesh, &solution, &solve_settings));
    if solution.stats.cancelled {
        say!("interrupted:   rendering the solution so far (with the ambient term)");
    }
    Ok((mesh, solution))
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
