//! `radiosity`: render scenes by the radiosity method.
//!
//! A thin shell over the library: flags are parsed into the library's types (its enums are
//! `clap::ValueEnum`s, its option docs are the help texts), every output path is checked before
//! the solve, and the solve runs in a [`radiosity::Session`] whose events drive the progress bar.
//!
//! With no arguments it renders the built-in Cornell box to `cornell-box.png`.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};

use radiosity::enums::{Meshing, Shading, Solver};
use radiosity::export::ExportFormat;
use radiosity::grid::WorkPlane;
use radiosity::output::{self, EXPORT_EXTENSIONS, IMAGE_EXTENSIONS};
use radiosity::render::Exposure;
use radiosity::scene::{
    self, SceneDescription,
    builtin::{BUILTIN_SCENES, GENERATED_SCENES},
};
use radiosity::solve::EnergyBalance;
use radiosity::{CancelToken, Event, ImageSettings, PreparedScene, Session, StageSettings, Status, export, pipeline};

mod args;

use args::*;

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
    install_signal_handlers();
    if let Err(e) = run() {
        // Warnings that came before the error may explain it (a missing MTL file).
        let before = e
            .chain()
            .filter_map(|c| c.downcast_ref::<radiosity::SceneError>())
            .find(|s| !s.warnings().is_empty());
        for w in before.map(|s| s.warnings()).unwrap_or_default() {
            eprintln!("warning: {w}");
        }
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
    if INTERRUPTS.load(Ordering::SeqCst) > 0 {
        // Interrupted: the outputs hold the work so far, and the status says it was cut short.
        std::process::exit(130);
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
        Some(Command::Validate(args)) => validate(args),
        Some(Command::View(args)) => view(*args),
        Some(Command::Grid(args)) => grid(*args),
        Some(Command::Compare(args)) => compare(*args),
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
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string();
        return Ok((loaded.description, stem, size));
    }
    if GENERATED_SCENES.iter().any(|(name, _)| *name == spec) {
        return Ok((scene::builtin::builtin_sized(spec, size)?, spec.to_string(), None));
    }
    Ok((scene::builtin::builtin(spec)?, spec.to_string(), size))
}

/// Largest `--size` of a scene that is not generated (the office's limit too).
const MAX_MESH_SIZE: usize = radiosity::scene::office::SIZE_RANGE.1;

/// A scene loaded, overridden, checked and prepared, with its stages' settings: everything
/// before the mesh.
struct Prepared {
    desc: SceneDescription,
    scene: PreparedScene,
    settings: StageSettings,
    stem: String,
}

/// Loads the scene of SceneArgs with its overrides and prepares it, printing a line. `shading`
/// is the display's (quadratic display also makes adaptive meshing judge quadratic elements).
fn prepare_scene(args: &SceneArgs, shading: Option<Shading>) -> Result<Prepared> {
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
    let file_patch_size = desc.settings.patch_size;
    args.apply(&mut desc.settings);
    check_patch_size(args, file_patch_size, &desc.settings)?;
    if let Some(shading) = shading {
        desc.settings.shading = shading;
    }
    // The overridden settings go through the same checks as a scene file's.
    scene::load::check_description(&desc).context("invalid option")?;
    let mut settings = StageSettings::from_file(&desc.settings);
    if let Some(gib) = args.matrix_memory_gib {
        if !(gib.is_finite() && gib > 0.0) {
            bail!("--matrix-memory-gib must be positive");
        }
        settings.solve.matrix_memory_limit = (gib * (1u64 << 30) as f64) as u64;
    }
    let t = Instant::now();
    let scene = PreparedScene::with_backend(&desc, args.ray_backend)?;
    say!(
        "scene:         {stem} ({} surfaces, {} lights, prepared in {:.3} s)",
        scene.surfaces.len(),
        scene.lights.len(),
        t.elapsed().as_secs_f64()
    );
    if let Some(target) = mesh_target {
        size_mesh(&scene, &mut settings, target);
    }
    check_resources(&scene, &settings)?;
    Ok(Prepared {
        desc,
        scene,
        settings,
        stem,
    })
}

/// The patch-size rule: patches are cut into elements, so a patch edge below the element edge
/// is raised to it. Both given as flags, that is a contradiction and an error; otherwise
/// (the scene's own `patch_size`, or the default, under `--element-size`) a warning says so.
fn check_patch_size(args: &SceneArgs, file_patch_size: f32, s: &scene::Settings) -> Result<()> {
    if let (Some(element), Some(patch)) = (args.element_size, args.patch_size)
        && patch < element
    {
        bail!(
            "--patch-size {patch} is smaller than --element-size {element}: a patch is cut into elements, so its edge must be at least the element's"
        );
    }
    if args.element_size.is_some() && args.patch_size.is_none() && s.patch_size > file_patch_size {
        eprintln!(
            "warning: --element-size {} is larger than the scene's patch_size {file_patch_size}: patch size raised to {}",
            s.element_size, s.patch_size
        );
    } else if s.patch_size < s.element_size {
        eprintln!(
            "warning: patch_size {} is smaller than element_size {}: patches are meshed with the element size",
            s.patch_size, s.element_size
        );
    }
    Ok(())
}

/// Refuses, before meshing, a mesh or full matrix that exceeds the element limit, the memory
/// available or `--matrix-memory-gib` ([`pipeline::check_resources`]), with a hint.
fn check_resources(scene: &PreparedScene, settings: &StageSettings) -> Result<()> {
    pipeline::check_resources(scene, settings).map_err(|e| {
        let hint = match e {
            radiosity::SolveError::MatrixTooLarge { .. } => {
                "use --solver progressive, --solver hierarchical or a larger --element-size"
            }
            radiosity::SolveError::OutOfMemory { what, .. } if what.contains("matrix") => {
                "use --solver progressive, --solver hierarchical or a larger --element-size"
            }
            // The mesh's own message says what to change.
            _ => return anyhow::Error::from(e),
        };
        anyhow::Error::from(e).context(hint)
    })?;
    Ok(())
}

/// Sets the uniform element and patch edges for about `target` elements (the patch edge keeps
/// its ratio to the element edge), printing what they give.
fn size_mesh(scene: &PreparedScene, settings: &mut StageSettings, target: usize) {
    let n = pipeline::size_uniform_mesh(scene, &mut settings.mesh, target);
    say!(
        "mesh size:     {n} uniform elements for --size {target}: element edge {:.4} m, patch edge {:.4} m",
        settings.mesh.uniform.element_size,
        settings.mesh.uniform.patch_size
    );
    // Past this, a solver other than the hierarchical one takes minutes to hours.
    const LARGE: usize = 50_000;
    let solver = settings.solve.solver;
    if n > LARGE && !matches!(solver, Solver::Hierarchical | Solver::Auto) {
        eprintln!(
            "note: {n} elements: {solver}'s form factors grow as patches × elements; `--solver hierarchical` grows linearly"
        );
    }
    if n as f64 > 1.25 * target as f64 {
        eprintln!(
            "warning: --size {target} is below what the scene's {} surfaces allow (one element per quad and per fan triangle): meshed to {n}",
            scene.surfaces.len()
        );
    }
}

/// Ctrl-C presses so far: the first stops a running solve (which keeps its work), the second,
/// or a first with no solve running, ends the process at once; either way the exit status is 130.
static INTERRUPTS: AtomicUsize = AtomicUsize::new(0);

/// The cancel token of the solve running now, if any.
static SOLVING: Mutex<Option<CancelToken>> = Mutex::new(None);

/// Exit status after SIGTERM: 128 + 15, as a shell reports a process the signal ended.
const EXIT_TERMINATED: i32 = 143;

/// Marks a solve as running (for Ctrl-C) until dropped.
struct Solving;

impl Solving {
    fn new(token: CancelToken) -> Self {
        *SOLVING.lock().unwrap_or_else(|e| e.into_inner()) = Some(token);
        Solving
    }
}

impl Drop for Solving {
    fn drop(&mut self) {
        *SOLVING.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }
}

/// Ends the process at once with `status`, first removing the temporary files of writes in
/// progress (the files they would replace stay as they were).
fn abandon_writes_and_exit(status: i32) -> ! {
    output::remove_temp_files();
    std::process::exit(status)
}

/// Ctrl-C (SIGINT) and SIGTERM for the whole run. SIGTERM is blocked in every thread (they
/// inherit the mask, so this runs before any starts) and taken by one waiting thread, which
/// abandons the writes in progress and exits 143. Ctrl-C is `ctrlc`'s thread: see
/// [`INTERRUPTS`].
fn install_signal_handlers() {
    use nix::sys::signal::{SigSet, Signal};
    let mut term = SigSet::empty();
    term.add(Signal::SIGTERM);
    if term.thread_block().is_ok() {
        std::thread::spawn(move || {
            if term.wait().is_ok() {
                abandon_writes_and_exit(EXIT_TERMINATED);
            }
        });
    }
    // Without a handler (one could not be installed) Ctrl-C simply ends the process.
    let _ = ctrlc::set_handler(|| {
        let first = INTERRUPTS.fetch_add(1, Ordering::SeqCst) == 0;
        let solving = SOLVING.lock().ok().and_then(|s| s.clone());
        match solving {
            Some(token) if first => token.cancel(),
            _ => abandon_writes_and_exit(130),
        }
    });
}

/// Where and how often a long solve saves itself.
struct Checkpointing {
    path: PathBuf,
    every: Duration,
}

/// Meshes and solves in a session (see [`drive`]).
fn solve_scene(p: Prepared, quiet: bool, checkpoint: Option<&Checkpointing>) -> Result<Session> {
    let session = Session::with_prepared(p.desc, p.scene, &p.settings)?;
    drive(session, &p.stem, quiet, checkpoint)
}

/// Runs a session to its end with a progress bar and Ctrl-C handling, saving it atomically at
/// each checkpoint period, and prints the summary.
fn drive(mut session: Session, stem: &str, quiet: bool, checkpoint: Option<&Checkpointing>) -> Result<Session> {
    let _solving = Solving::new(session.cancel_token());
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new_spinner()
    };
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {prefix} {pos} iterations, {msg}")
            .expect("static template"),
    );
    bar.set_prefix(format!("{} {stem}", session.settings().solve.solver));
    bar.enable_steady_tick(std::time::Duration::from_millis(120));
    let shown = bar.clone();
    session.on_event(move |e| match *e {
        Event::Iteration {
            iteration,
            unshot_fraction,
        } => {
            shown.set_position(iteration as u64);
            shown.set_message(format!("unshot {:.3} %", 100.0 * unshot_fraction));
        }
        Event::Stage { name, done } => shown.set_message(format!("{name} {:.0} %", 100.0 * done)),
        Event::Refined { round, elements, .. } => {
            shown.set_message(format!("adaptive round {round}: {elements} elements"))
        }
        _ => {}
    });
    let hint = |e: radiosity::SolveError| {
        let too_large = matches!(e, radiosity::SolveError::MatrixTooLarge { .. });
        let e = anyhow::Error::from(e);
        if too_large {
            e.context("use --solver progressive, --solver hierarchical or a larger --element-size")
        } else {
            e
        }
    };
    loop {
        let status = match checkpoint {
            Some(c) => session.run_for(c.every).map_err(hint)?,
            None => session.run().map_err(hint)?,
        };
        match (status, checkpoint) {
            (Status::Running, Some(c)) => {
                session.save(&c.path)?;
                bar.println(format!(
                    "checkpoint:    {} after {} iterations",
                    c.path.display(),
                    session.iteration()
                ));
            }
            _ => break,
        }
    }
    bar.finish_and_clear();
    say!(
        "meshing:       {}, {:.3} s",
        session.settings().mesh.meshing,
        session.mesh_time().as_secs_f64()
    );
    print_summary(&session);
    if session.status() == Status::Cancelled {
        say!("interrupted:   using the solution so far (with the ambient term)");
    }
    Ok(session)
}

/// Reads an unfinished solve saved by a checkpoint (or an interrupted `solve`) and goes on with
/// it to the end; a finished one is just read.
fn resume(path: &Path, args: &SceneArgs, checkpoint: Option<&Checkpointing>) -> Result<Session> {
    let given = args.solve_options_given();
    if !given.is_empty() {
        bail!(
            "{} would change the solve, but --resume goes on with the saved settings",
            given.join(", ")
        );
    }
    let saved = export::solution::read(path)?;
    let unfinished = saved.checkpoint.is_some();
    let session = Session::resume(saved, args.ray_backend).with_context(|| path.display().to_string())?;
    say!(
        "resume:        {} ({}, {} iterations so far)",
        path.display(),
        if unfinished { "unfinished" } else { "finished" },
        session.iteration()
    );
    drive(session, &stem_of(path), args.quiet, checkpoint)
}

/// The checkpointing of `--checkpoint-every SECONDS`, into `path`.
fn checkpointing(every: Option<f64>, path: &Path, settings: Option<&StageSettings>) -> Result<Option<Checkpointing>> {
    let Some(seconds) = every else { return Ok(None) };
    if !(seconds.is_finite() && seconds > 0.0) {
        bail!("--checkpoint-every must be a positive number of seconds, got {seconds}");
    }
    if let Some(s) = settings
        && !matches!(s.mesh.meshing, Meshing::Uniform | Meshing::Discontinuity)
    {
        bail!(
            "--checkpoint-every works with uniform and discontinuity meshing, not {} (adaptive rounds cannot be resumed)",
            s.mesh.meshing
        );
    }
    Ok(Some(Checkpointing {
        path: path.to_path_buf(),
        every: Duration::from_secs_f64(seconds),
    }))
}

/// Reads a saved solution into a finished session, printing what it holds.
fn load_solution(path: &Path, args: &SceneArgs) -> Result<Session> {
    let given = args.solve_options_given();
    if !given.is_empty() {
        bail!(
            "{} would change the solve, but a saved solution is solved already: solve the scene again instead",
            given.join(", ")
        );
    }
    let t = Instant::now();
    let saved = export::solution::read(path)?;
    let session = Session::from_saved(saved, args.ray_backend).with_context(|| path.display().to_string())?;
    say!(
        "solution:      {} ({} surfaces, {} lights, read and prepared in {:.3} s)",
        path.display(),
        session.scene().surfaces.len(),
        session.scene().lights.len(),
        t.elapsed().as_secs_f64()
    );
    print_summary(&session);
    Ok(session)
}

/// Prints the solve's summary and energy balance, and warns of a form-factor deficit.
fn print_summary(session: &Session) {
    let solution = session.solution();
    let balance = EnergyBalance::of(session.scene(), session.mesh(), &solution);
    say!(
        "{}",
        pipeline::summary(session.mesh(), &solution, &session.settings().solve, &balance)
    );
    if let Some(w) = balance.deficit_warning() {
        eprintln!("warning: {w}");
    }
}

/// What an image is made from: a solved session, or the scene alone (Whitted, path tracing).
enum Source {
    Solved(Box<Session>),
    Scene(Box<PreparedScene>, radiosity::ShadingSettings),
}

fn is_radsol(spec: &str) -> bool {
    Path::new(spec).extension().is_some_and(|e| e == "radsol")
}

fn stem_of(path: &Path) -> String {
    path.file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("solution")
        .to_string()
}

fn render(args: RenderArgs) -> Result<()> {
    let mut image_settings = ImageSettings {
        mode: args.render,
        width: args.width,
        height: args.height,
        supersampling: args.supersampling,
        edge_supersampling: args.edge_supersampling,
        path_samples: args.spp,
        ambient: !args.no_ambient,
        gather_rays: args.gather_rays,
        show_mesh: args.show_mesh,
        ..ImageSettings::default()
    };
    image_settings.check_memory()?;
    let stem = match (&args.solution, &args.resume) {
        (Some(path), _) | (_, Some(path)) => stem_of(path),
        _ => load_stem(args.scene.scene_spec()),
    };
    let base = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{stem}.png")));
    let mut inputs = args.scene.inputs();
    inputs.extend(args.solution.clone());
    inputs.extend(args.resume.clone());
    output::check(
        &base,
        "an image",
        IMAGE_EXTENSIONS,
        &inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
    )?;
    let source = match (&args.solution, &args.resume) {
        (Some(path), _) => Source::Solved(Box::new(load_solution(path, &args.scene)?)),
        (_, Some(path)) => Source::Solved(Box::new(resume(path, &args.scene, None)?)),
        _ => {
            let prepared = prepare_scene(&args.scene, args.shading)?;
            if args.render.needs_solution() || args.show_mesh {
                Source::Solved(Box::new(solve_scene(prepared, args.scene.quiet, None)?))
            } else {
                // Whitted and path tracing read the scene alone: nothing to mesh or solve.
                Source::Scene(Box::new(prepared.scene), prepared.settings.display)
            }
        }
    };
    // How vertex values are displayed does not change the solve (a saved one included).
    let mut display = match &source {
        Source::Solved(session) => session.settings().display,
        Source::Scene(_, display) => *display,
    };
    if let Some(v) = args.scene.vertex_radiosity {
        display.vertex_radiosity = v;
    }
    if let Some(shading) = args.shading {
        display.shading = shading;
    }
    display.filter = args.scene.filter_over(display.filter);
    image_settings = image_settings.with_display(&display);
    image_settings.validate()?;
    let scene = match &source {
        Source::Solved(session) => session.scene(),
        Source::Scene(scene, _) => scene.as_ref(),
    };
    let cameras = pipeline::select_cameras(scene, args.camera.as_deref())?;
    for camera in &cameras {
        let t = Instant::now();
        let (image, error) = match &source {
            Source::Solved(session) => session.render_estimate(camera, &image_settings)?,
            Source::Scene(scene, _) => pipeline::render_estimate(scene, None, camera, &image_settings)?,
        };
        let path = if cameras.len() > 1 {
            with_suffix(&base, &camera.name)
        } else {
            base.clone()
        };
        image.save_with(&path, args.exposure, args.tonemap)?;
        warn_if_black(&image, scene, &camera.name);
        say!(
            "image:         {} ({}×{}, camera `{}`, {} mode, {}, {:.3} s)",
            path.display(),
            args.width,
            args.height,
            camera.name,
            args.render,
            shading_name(&source, &image_settings),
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

/// Warns when an image is entirely black although the scene emits: the camera is probably
/// outside a closed room or facing away from everything lit.
fn warn_if_black(image: &radiosity::LinearImage, scene: &PreparedScene, camera: &str) {
    let emitted = scene.emitted_power();
    if image.is_black() && emitted.max_element() > 0.0 {
        eprintln!(
            "warning: the image of camera `{camera}` is entirely black although the scene emits light: the camera may be outside a closed room, behind a wall, or facing away from the lit surfaces"
        );
    }
}

/// The name outputs default to: a file's stem, or the built-in scene's name.
fn load_stem(spec: &str) -> String {
    let path = Path::new(spec);
    if path.extension().is_some() || path.exists() {
        path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene").to_string()
    } else {
        spec.to_string()
    }
}

fn solve(args: SolveArgs) -> Result<()> {
    let path = match (&args.output, &args.resume) {
        (Some(out), _) => out.clone(),
        (None, Some(resumed)) => resumed.clone(),
        (None, None) => PathBuf::from(format!("{}.radsol", load_stem(args.scene.scene_spec()))),
    };
    // Resuming may write over its own checkpoint (atomically): the scene is the only input to
    // keep safe.
    let inputs = if args.resume.is_some() {
        Vec::new()
    } else {
        args.scene.inputs()
    };
    output::check(
        &path,
        "a solution",
        &["radsol"],
        &inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
    )?;
    let session = match &args.resume {
        Some(resumed) => {
            let checkpoint = checkpointing(args.checkpoint_every, &path, None)?;
            resume(resumed, &args.scene, checkpoint.as_ref())?
        }
        None => {
            let prepared = prepare_scene(&args.scene, None)?;
            let checkpoint = checkpointing(args.checkpoint_every, &path, Some(&prepared.settings))?;
            solve_scene(prepared, args.scene.quiet, checkpoint.as_ref())?
        }
    };
    let t = Instant::now();
    session.save(&path)?;
    if session.status() != Status::Finished {
        say!(
            "unfinished:    `radiosity solve --resume {}` goes on from here",
            path.display()
        );
    }
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    say!(
        "solution:      {} ({:.2} MiB, written in {:.3} s)",
        path.display(),
        bytes as f64 / (1u64 << 20) as f64,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

fn compare(args: CompareArgs) -> Result<()> {
    if let Some(diff) = &args.diff {
        output::check(
            diff,
            "a difference image",
            &["png"],
            &[args.a.as_path(), args.b.as_path()],
        )?;
    }
    let a = radiosity::compare::read_image(&args.a)?;
    let b = radiosity::compare::read_image(&args.b)?;
    let c = radiosity::compare::compare(&a, &b, args.mask)?;
    if let Some(diff) = &args.diff {
        radiosity::compare::write_difference(diff, &a, &b, args.mask, &c)?;
    }
    if args.json {
        println!("{}", serde_json::to_string(&c)?);
        return Ok(());
    }
    let rgb = |v: [f32; 3]| format!("{:.6} {:.6} {:.6}", v[0], v[1], v[2]);
    println!(
        "pixels:        {} compared, {} masked ({})",
        c.pixels, c.masked, args.mask
    );
    println!("mean A:        {}", rgb(c.mean_a));
    println!("mean B:        {}", rgb(c.mean_b));
    println!("A/B of means:  {}", rgb(c.ratio_of_means));
    println!("RMSE:          {}", rgb(c.rmse));
    println!(
        "mean rel. err: {:.4} (luminance, where B > {})",
        c.mean_relative_error,
        radiosity::compare::RELATIVE_FLOOR
    );
    if let Some(diff) = &args.diff {
        println!("difference:    {}", diff.display());
    }
    Ok(())
}

fn export(args: ExportArgs) -> Result<()> {
    let spec = args.scene.scene_spec();
    let inputs = args.scene.inputs();
    output::check(
        &args.output,
        "an export",
        EXPORT_EXTENSIONS,
        &inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
    )?;
    let format = ExportFormat::from_extension(&args.output);
    if let Some(wanted) = args.format
        && format != Some(wanted)
    {
        bail!(
            "{}: --format {wanted} writes a .{} file",
            args.output.display(),
            wanted.extension()
        );
    }
    if format == Some(ExportFormat::Mitsuba) {
        if args.width == 0 || args.height == 0 || args.spp == 0 {
            bail!("--width, --height and --spp must be at least 1 for the Mitsuba sensors");
        }
        // Geometry, materials, lights and cameras only: no solve needed.
        let (scene, filter) = if is_radsol(spec) {
            let session = load_solution(Path::new(spec), &args.scene)?;
            let filter = session.settings().display.filter;
            (session.into_solved().0, filter)
        } else {
            let prepared = prepare_scene(&args.scene, args.shading)?;
            (prepared.scene, prepared.settings.display.filter)
        };
        let settings = export::mitsuba::MitsubaSettings {
            width: args.width,
            height: args.height,
            spp: args.spp,
            filter,
        };
        if !export::mitsuba::mitsuba_rfilter(&filter).2 {
            say!(
                "note:          Mitsuba 3 fixes the {} filter's radius: the sensors use its own, not {} px",
                filter.kind,
                filter.radius
            );
        }
        let written = export::mitsuba::write(&args.output, &scene, &settings)?;
        say!(
            "export:        {} and {} meshes beside it ({} surfaces, {} cameras, {} point/spot lights)",
            args.output.display(),
            written.len() - 1,
            scene.surfaces.len(),
            scene.cameras.len(),
            scene.lights.len()
        );
        if scene.materials.iter().any(|m| m.specular > 0.0) {
            say!("note:          Mitsuba 3 has no Phong lobe: the materials' highlights are left out");
        }
        return Ok(());
    }
    let obj = format == Some(ExportFormat::Obj);
    if obj {
        output::check(
            &args.output.with_extension("mtl"),
            "an export",
            &["mtl"],
            &inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        )?;
    }
    if args.lightmap {
        args.lightmap_settings().validate()?;
        output::check(
            &args.output.with_extension("lightmap.exr"),
            "a lightmap",
            &["exr"],
            &inputs.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        )?;
    }
    if obj {
        // Geometry and materials only: no solve needed.
        let scene = if is_radsol(spec) {
            load_solution(Path::new(spec), &args.scene)?.into_solved().0
        } else {
            prepare_scene(&args.scene, args.shading)?.scene
        };
        export::obj::write(&args.output, &scene)?;
        say!(
            "export:        {} and its .mtl ({} surfaces)",
            args.output.display(),
            scene.surfaces.len()
        );
        return Ok(());
    }
    let session = if is_radsol(spec) {
        load_solution(Path::new(spec), &args.scene)?
    } else {
        solve_scene(prepare_scene(&args.scene, args.shading)?, args.scene.quiet, None)?
    };
    let mut display = session.settings().display;
    if let Some(shading) = args.shading {
        display.shading = shading;
    }
    // How vertex values are made does not change the solve (a saved one included).
    if let Some(v) = args.scene.vertex_radiosity {
        display.vertex_radiosity = v;
    }
    let t = Instant::now();
    let ambient = !args.no_ambient;
    let (baked, lightmap) = session.bake(&radiosity::session::Bake {
        display,
        ambient,
        exposure: args.exposure,
        lightmap: args.lightmap.then(|| args.lightmap_settings()),
    });
    if let Some(map) = lightmap {
        let path = args.output.with_extension("lightmap.exr");
        map.image.save(&path, Exposure::Auto)?;
        let st = &map.stats;
        let percent = |x: f32| if st.peak > 0.0 { 100.0 * x / st.peak } else { 0.0 };
        say!(
            "lightmap:      {} ({}×{} texels, {} charts, {} texels/m, fill rate {:.1} %)",
            path.display(),
            map.image.width,
            map.image.height,
            st.charts,
            st.texels_per_metre,
            100.0 * st.fill_rate
        );
        say!(
            "seams:         {} samples stitched, largest mismatch {:.3e} W/(m²·sr) = {:.3} % of the peak texel ({:.3} % before stitching)",
            st.seam_samples,
            st.seam_mismatch,
            percent(st.seam_mismatch),
            percent(st.seam_mismatch_unstitched)
        );
    }
    let glb = args.output.extension().is_some_and(|e| e.eq_ignore_ascii_case("glb"));
    let sources = if glb && !args.flat && !args.lightmap && !is_radsol(spec) {
        radiosity::scene::gltf_sources(Path::new(spec))?
    } else {
        Vec::new()
    };
    if let Some(source) = sources.first() {
        export::write_keeping(&args.output, source, session.scene(), &baked)?;
        say!(
            "export:        {} keeps {} (its nodes, materials and textures; COLOR_0 and _RADIOSITY added), the other surfaces as node `{}`",
            args.output.display(),
            source.file.display(),
            export::gltf_keep::SCENE_SURFACES_NODE
        );
        say!(
            "               {} shading, exposure scale {:.4}, {:.3} s",
            display.shading,
            baked.exposure_scale,
            t.elapsed().as_secs_f64()
        );
        return Ok(());
    }
    export::write(&args.output, &baked)?;
    say!(
        "export:        {} ({} vertices, {} faces, {} shading, exposure scale {:.4}, {:.3} s)",
        args.output.display(),
        baked.positions.len(),
        baked.faces.len(),
        display.shading,
        baked.exposure_scale,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

fn grid(args: GridArgs) -> Result<()> {
    use radiosity::grid::{GridSettings, illuminance_grid};
    let stem = load_stem(args.scene.scene_spec());
    let csv = args.output.unwrap_or_else(|| PathBuf::from(format!("{stem}-grid.csv")));
    let png = args.png.unwrap_or_else(|| csv.with_extension("png"));
    let inputs = args.scene.inputs();
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    output::check(&csv, "a grid", &["csv"], &inputs)?;
    output::check(&png, "a grid picture", &["png"], &inputs)?;
    let mut settings = GridSettings {
        region: args.region,
        light_rays: args.light_rays,
        gather_rays: args.gather_rays,
        ambient: !args.no_ambient,
        ..GridSettings::new(args.plane, args.spacing)
    };
    settings.validate()?;
    let prepared = prepare_scene(&args.scene, None)?;
    // The grid's size and region are checked before the solve, without making the points.
    let bounds = prepared.scene.bounds;
    radiosity::grid::point_count(&settings, bounds)?;
    warn_if_plane_outside(args.plane, bounds.0.to_array(), bounds.1.to_array());
    let session = solve_scene(prepared, args.scene.quiet, None)?;
    settings.shading = session.settings().display.shading;
    settings.seed = session.settings().display.seed;
    let t = Instant::now();
    let solution = session.solution();
    let grid = illuminance_grid(session.scene(), session.mesh(), &solution, &settings)?;
    grid.save_csv(&csv)?;
    grid.save_png(&png)?;
    let plane = args.plane;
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
    if s.max <= 0.0 {
        eprintln!(
            "warning: every value of the grid is zero: no lit surface or light is visible from the work plane {plane} (is it outside the scene, or facing away from the light?)"
        );
    }
    say!("output:        {} and {}", csv.display(), png.display());
    Ok(())
}

/// Warns when the work plane lies outside the scene's bounds: every point would get no light
/// from the scene's surfaces but the direct light, usually all zeros.
fn warn_if_plane_outside(plane: WorkPlane, lo: [f32; 3], hi: [f32; 3]) {
    let (a, b) = (lo[plane.axis], hi[plane.axis]);
    if plane.offset < a || plane.offset > b {
        eprintln!(
            "warning: the work plane {plane} is outside the scene, whose {} extent is {a}…{b} m",
            ["x", "y", "z"][plane.axis]
        );
    }
}

fn gallery(args: GalleryArgs) -> Result<()> {
    let settings = radiosity::gallery::GallerySettings {
        width: args.width,
        height: args.height,
        path_samples: args.spp,
        gather_rays: args.gather_rays,
    };
    settings.validate()?;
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

fn validate(args: ValidateArgs) -> Result<()> {
    use radiosity::validate::{self, Level};
    if args.list {
        for case in validate::CASES {
            say!("{:22} {}", case.name, case.about);
        }
        return Ok(());
    }
    let level = if args.quick { Level::Quick } else { Level::Full };
    let report = validate::run(level, &args.cases)?;
    if args.json {
        say!("{}", report.to_json());
    } else {
        say!("{}", report.table().trim_end());
    }
    if !report.passed() {
        bail!("{} of {} validation rows failed", report.failures(), report.rows.len());
    }
    Ok(())
}

fn view(args: ViewArgs) -> Result<()> {
    let (session, name) = match &args.solution {
        Some(path) => (load_solution(path, &args.scene)?, stem_of(path)),
        None => {
            let p = prepare_scene(&args.scene, None)?;
            let t = Instant::now();
            let stem = p.stem.clone();
            let session = Session::with_prepared(p.desc, p.scene, &p.settings)?;
            let m = session.mesh();
            say!(
                "mesh:          {} elements, {} vertices, {:.3} s",
                m.elements.len(),
                m.vertices.len(),
                t.elapsed().as_secs_f64()
            );
            (session, stem)
        }
    };
    let config = radiosity_viewer::ViewerConfig {
        listen: args.listen,
        port: args.port,
        name,
    };
    // The first Ctrl-C stops the server cleanly (exit status 0); a second ends the process.
    let stop = CancelToken::new();
    let _serving = Solving::new(stop.clone());
    radiosity_viewer::serve(session, &config, stop, |viewer| {
        say!("view:          {}", viewer.url);
        if viewer.token.is_some() {
            say!("access:        the URL's token is required; share it only with who may see the scene");
        }
        if !args.no_open {
            open_browser(&viewer.url);
        }
        say!("               Ctrl-C stops the server");
    })?;
    // Ctrl-C is how a server is meant to stop: not an interruption (exit status 0, not 130).
    INTERRUPTS.store(0, Ordering::SeqCst);
    Ok(())
}

/// Opens `url` in the default browser, where there is a desktop to show it on.
fn open_browser(url: &str) {
    let program = if cfg!(target_os = "macos") {
        Some(("open", vec![url]))
    } else if cfg!(windows) {
        Some(("cmd", vec!["/C", "start", "", url]))
    } else if std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some() {
        Some(("xdg-open", vec![url]))
    } else {
        None
    };
    let Some((program, args)) = program else {
        say!("               no display: open the URL in a browser");
        return;
    };
    let spawned = std::process::Command::new(program)
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn();
    if spawned.is_err() {
        say!("               could not start {program}: open the URL in a browser");
    }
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

/// The shading of an image as the summary names it: Gouraud says where its vertex values come
/// from when the radiosity display uses them (`auto` resolved on the solution's mesh).
fn shading_name(source: &Source, settings: &radiosity::ImageSettings) -> String {
    let gouraud = settings.shading == radiosity::Shading::Gouraud && settings.mode == radiosity::RenderMode::Radiosity;
    match source {
        Source::Solved(session) if gouraud => {
            let vertex = radiosity::solve::vertex_direct::resolve(settings.vertex_radiosity, session.mesh());
            let auto = match settings.vertex_radiosity {
                radiosity::VertexRadiosity::Auto => " (auto)",
                _ => "",
            };
            format!("{} shading over {vertex} vertices{auto}", settings.shading)
        }
        _ => format!("{} shading", settings.shading),
    }
}
