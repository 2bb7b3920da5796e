//! Hierarchical radiosity at scale on the generated office: time, peak memory, links and error
//! against a reference, per element count, side by side with progressive refinement and the
//! full matrix as far as each fits.
//!
//! `cargo bench -p radiosity --bench hierarchical` (1k, 10k, 100k, 1M elements; add
//! `-- --quick` for 1k and 10k only, `-- --sizes 1000,50000` for others, `-- --scene FILE`
//! (a scene or mesh file, or a built-in name) for any scene instead of the office, its uniform
//! mesh sized to each element count as `radiosity render FILE --size N` does, and
//! `-- --reference-up-to N` for references and comparisons past 20k elements: at most 56k,
//! where the matrix fills the children's 12 GiB, and slow: on 2 cores at 50k a one-ray matrix
//! took 6.5 minutes, the reference casts 4 rays per pair, and progressive's runs take longer).
//! Each configuration runs in a child process, so its peak memory (VmHWM: resident high-water
//! mark of the whole process, mesh and scene included) is its own.
//!
//! Error: Σ|B − B_ref|·A / Σ B_ref·A over the elements of the same mesh. The reference, up to
//! 20k elements (or `--reference-up-to`), is the system every solver here approximates: the
//! full element-to-element matrix (4 shadow rays per pair, its own random stream) solved by
//! Gauss–Seidel. Progressive refinement runs to decreasing unshot thresholds with 1, 4 and 16
//! shadow rays per pair, the hierarchical solver to decreasing ε with at most 2, 4 and 16 per
//! link and its final gather (4 only without a reference), and at 4 without the gather;
//! "× vs progressive" is progressive's time to the hierarchical run's error over the
//! hierarchical time: progressive's time is interpolated (log-log) along the frontier of its
//! runs at any ray count; "≤" where even its cheapest run is more exact, "none as good" where
//! no run is as exact. (Earlier versions took the cheapest progressive run at or below the
//! error, which credits progressive with the next, more exact run's time, and before that used
//! 16 rays for progressive only and a hierarchical reference: both flattered the hierarchical
//! solver.)

use std::io::Write;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

use radiosity::Rgb;
use radiosity::enums::Solver;
use radiosity::mesh::MeshSettings;
use radiosity::mesh::uniform;
use radiosity::pipeline;
use radiosity::prepared::PreparedScene;
use radiosity::scene::SceneDescription;
use radiosity::scene::builtin::builtin;
use radiosity::scene::load::load_file;
use radiosity::scene::office::office;
use radiosity::solve::matrix::FormFactorMatrix;
use radiosity::solve::{self, Silent};

/// Most bytes of form factors a child may hold (the full matrix of the reference).
const MATRIX_LIMIT: u64 = 12 << 30;

/// One configuration: a solver and its accuracy knob (ε, or the unshot/residual threshold).
#[derive(Clone, Debug)]
struct Config {
    /// `office` (generated at the size), or a scene file or built-in meshed to the size.
    scene: String,
    size: usize,
    solver: Solver,
    knob: f32,
    /// Shadow rays per pair (progressive, matrix) or most per link (hierarchical).
    rays: u32,
    /// Write the solution as this size's reference instead of comparing against it.
    reference: bool,
    /// Hierarchical: the final gather after convergence (the default).
    gather: bool,
}

/// What a child reports.
#[derive(Clone, Debug)]
struct Outcome {
    elements: usize,
    seconds: f64,
    peak_mib: f64,
    links: u64,
    iterations: usize,
    error: Option<f64>,
}

fn reference_path(scene: &str, size: usize) -> PathBuf {
    let name: String = scene
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    std::env::temp_dir().join(format!("radiosity-bench-hier-ref-{name}-{size}.f32"))
}

/// The scene of a configuration, prepared, with its uniform mesh sized to `size` elements
/// unless it is the generated office (which meets the size itself); or what is wrong with it.
fn prepare(scene: &str, size: usize) -> Result<(SceneDescription, PreparedScene, MeshSettings), String> {
    let desc = if scene == "office" {
        office(size).map_err(|e| e.to_string())?
    } else if std::path::Path::new(scene).exists() {
        load_file(std::path::Path::new(scene)).map_err(|e| e.to_string())?
    } else {
        builtin(scene).map_err(|e| e.to_string())?
    };
    let prepared = PreparedScene::new(&desc).map_err(|e| format!("{scene}: {e}"))?;
    let mut mesh = pipeline::mesh_settings(&desc.settings);
    if scene != "office" {
        pipeline::size_uniform_mesh(&prepared, &mut mesh, size);
    }
    Ok((desc, prepared, mesh))
}

/// Prints a bad argument's or scene's error and exits, as the CLI does.
fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    std::process::exit(2)
}

fn peak_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// Runs one configuration in this process and prints its RESULT line.
fn child(c: &Config) {
    let (desc, scene, mesh_settings) = prepare(&c.scene, c.size).unwrap_or_else(|e| fail(&e));
    let mut settings = pipeline::solve_settings(&desc.settings);
    settings.solver = c.solver;
    match c.solver {
        Solver::Hierarchical => settings.hierarchical.epsilon = c.knob,
        _ => settings.threshold = c.knob,
    }
    settings.form_factors.shadow_rays = c.rays;
    if !c.gather {
        settings.hierarchical.final_gather = None;
    }
    if c.reference {
        // Its own random stream: no candidate shares the reference's visibility samples.
        settings.form_factors.seed ^= 0x9E37_79B9_7F4A_7C15;
    }
    settings.max_iterations = 1_000_000;
    settings.matrix_memory_limit = MATRIX_LIMIT;
    let t = Instant::now();
    let mesh = uniform::mesh(&scene, mesh_settings.uniform);
    let sol = solve::solve(&scene, &mesh, &settings, &Silent).expect("solves");
    let seconds = t.elapsed().as_secs_f64();
    let path = reference_path(&c.scene, c.size);
    let error = if c.reference {
        let bytes: Vec<u8> = sol
            .radiosity
            .iter()
            .flat_map(|b| b.to_array())
            .flat_map(f32::to_le_bytes)
            .collect();
        std::fs::write(&path, bytes).expect("writes the reference");
        None
    } else {
        std::fs::read(&path).ok().map(|bytes| {
            let reference: Vec<Rgb> = bytes
                .chunks_exact(12)
                .map(|c| {
                    let f = |k: usize| f32::from_le_bytes(c[k..k + 4].try_into().unwrap());
                    Rgb::new(f(0), f(4), f(8))
                })
                .collect();
            assert_eq!(reference.len(), mesh.elements.len(), "reference of the same mesh");
            let (mut num, mut den) = (0.0f64, 0.0f64);
            for ((e, b), r) in mesh.elements.iter().zip(&sol.radiosity).zip(&reference) {
                num += (solve::power_of((*b - *r).abs()) * e.area) as f64;
                den += (solve::power_of(*r) * e.area) as f64;
            }
            num / den
        })
    };
    println!(
        "RESULT {} {} {} {} {} {}",
        mesh.elements.len(),
        seconds,
        peak_mib(),
        sol.stats.hierarchy.map_or(0, |h| h.links),
        sol.stats.iterations,
        error.map_or("-".into(), |e| e.to_string()),
    );
}

/// Runs a configuration in a child process.
fn run(c: &Config) -> Option<Outcome> {
    let exe = std::env::current_exe().expect("bench executable");
    let out = Command::new(exe)
        .args([
            "--child",
            &c.scene,
            &c.size.to_string(),
            c.solver.name(),
            &c.knob.to_string(),
            &c.rays.to_string(),
            if c.reference { "ref" } else { "cmp" },
            if c.gather { "gather" } else { "alone" },
        ])
        .output()
        .expect("runs the child");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find_map(|l| l.strip_prefix("RESULT "))?;
    let f: Vec<&str> = line.split_whitespace().collect();
    Some(Outcome {
        elements: f[0].parse().ok()?,
        seconds: f[1].parse().ok()?,
        peak_mib: f[2].parse().ok()?,
        links: f[3].parse().ok()?,
        iterations: f[4].parse().ok()?,
        error: f[5].parse().ok(),
    })
}

/// Progressive refinement's time to a given error.
enum ProgressiveTime {
    /// Log-log interpolated between the two runs of its time-error frontier around the error.
    Interpolated(f64),
    /// Its cheapest run is already more exact: at most this long.
    AtMost(f64),
    /// No run is that exact.
    NoneAsGood,
}

/// Progressive's time to `error` from its runs (any ray count): the frontier of runs that no
/// other run beats in both time and error, interpolated linearly in log time over log error (a
/// run at or below the error alone, as before, credits progressive with the next, more exact
/// run's time).
fn progressive_time_at(runs: &[Outcome], error: f64) -> ProgressiveTime {
    let mut points: Vec<(f64, f64)> = runs.iter().filter_map(|r| r.error.map(|e| (e, r.seconds))).collect();
    points.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Frontier, from most exact to cheapest: each next point must be faster.
    let mut frontier: Vec<(f64, f64)> = Vec::new();
    for p in points {
        if frontier.last().is_none_or(|last| p.1 < last.1) {
            frontier.push(p);
        }
    }
    let Some(&(best, _)) = frontier.first() else {
        return ProgressiveTime::NoneAsGood;
    };
    if error < best {
        return ProgressiveTime::NoneAsGood;
    }
    let &(cheapest_error, cheapest) = frontier.last().expect("non-empty");
    if error >= cheapest_error {
        return ProgressiveTime::AtMost(cheapest);
    }
    let k = frontier
        .iter()
        .position(|p| p.0 > error)
        .expect("error below the cheapest run's");
    let ((e0, t0), (e1, t1)) = (frontier[k - 1], frontier[k]);
    let w = (error.ln() - e0.ln()) / (e1.ln() - e0.ln());
    ProgressiveTime::Interpolated((t0.ln() + w * (t1.ln() - t0.ln())).exp())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let Some(i) = args.iter().position(|a| a == "--child") {
        let c = Config {
            scene: args[i + 1].clone(),
            size: args[i + 2].parse().expect("size"),
            solver: args[i + 3].parse().expect("solver"),
            knob: args[i + 4].parse().expect("knob"),
            rays: args[i + 5].parse().expect("rays"),
            reference: args[i + 6] == "ref",
            gather: args[i + 7] == "gather",
        };
        child(&c);
        return;
    }
    let quick = args.iter().any(|a| a == "--quick");
    let scene = match args.iter().position(|a| a == "--scene") {
        Some(i) => args
            .get(i + 1)
            .cloned()
            .unwrap_or_else(|| fail("--scene needs a scene file or built-in name")),
        None => "office".to_string(),
    };
    println!("scene: {scene}");
    let sizes: Vec<usize> = match args.iter().position(|a| a == "--sizes") {
        Some(i) => args
            .get(i + 1)
            .map(|list| {
                list.split(',')
                    .map(|n| {
                        n.parse()
                            .unwrap_or_else(|_| fail(&format!("--sizes: `{n}` is not an element count")))
                    })
                    .collect()
            })
            .unwrap_or_else(|| fail("--sizes needs a list such as 1000,50000")),
        None if quick => vec![1_000, 10_000],
        None => vec![1_000, 10_000, 100_000, 1_000_000],
    };
    // The full matrix of the largest reference must fit a child.
    let reference_up_to: usize = match args.iter().position(|a| a == "--reference-up-to") {
        Some(i) => args
            .get(i + 1)
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| fail("--reference-up-to needs an element count such as 50000")),
        None => 20_000,
    };
    if FormFactorMatrix::bytes_for(reference_up_to) > MATRIX_LIMIT {
        fail(&format!(
            "--reference-up-to {reference_up_to}: its full matrix would exceed the {} GiB a child may hold",
            MATRIX_LIMIT >> 30
        ));
    }
    // Bad input stops here with its error, not as a child that prints no result: the office
    // checks each size, any other scene loads once.
    let checked = if scene == "office" {
        sizes
            .iter()
            .try_for_each(|&size| office(size).map(drop).map_err(|e| e.to_string()))
    } else {
        prepare(&scene, sizes.first().copied().unwrap_or(1)).map(drop)
    };
    if let Err(e) = checked {
        fail(&e);
    }
    println!(
        "threads: {} (set RAYON_NUM_THREADS to change)",
        rayon::current_num_threads()
    );
    println!(
        "{:>9} {:>13} {:>8} {:>5} {:>6} {:>9} {:>9} {:>10} {:>6} {:>8} {:>15}",
        "elements",
        "solver",
        "knob",
        "rays",
        "gather",
        "time s",
        "peak MiB",
        "links",
        "iters",
        "error %",
        "× vs progressive"
    );
    let print = |c: &Config, o: &Outcome, ratio: &str| {
        println!(
            "{:>9} {:>13} {:>8} {:>5} {:>6} {:>9.2} {:>9.0} {:>10} {:>6} {:>8} {:>15}",
            o.elements,
            c.solver.name(),
            c.knob,
            c.rays,
            if c.solver == Solver::Hierarchical {
                if c.gather { "yes" } else { "no" }
            } else {
                "-"
            },
            o.seconds,
            o.peak_mib,
            o.links,
            o.iterations,
            o.error.map_or("-".into(), |e| format!("{:.2}", 100.0 * e)),
            ratio
        );
        std::io::stdout().flush().ok();
    };
    for &size in &sizes {
        let _ = std::fs::remove_file(reference_path(&scene, size));
        // The reference is the system both solvers approximate: the full element matrix, solved
        // by Gauss–Seidel (n² floats: 1.6 GB at 20k elements), on its own random stream.
        let with_reference = size <= reference_up_to;
        if with_reference {
            let reference = Config {
                scene: scene.clone(),
                size,
                solver: Solver::GaussSeidel,
                knob: 1e-5,
                rays: 4,
                reference: true,
                gather: false,
            };
            if let Some(o) = run(&reference) {
                print(&reference, &o, "reference");
            }
        }
        // Progressive to decreasing thresholds, with 1, 4 and 16 shadow rays per pair: the
        // comparison takes whichever is cheapest for an error.
        let mut progressive: Vec<Outcome> = Vec::new();
        if with_reference {
            for rays in [1, 4, 16] {
                for threshold in [0.1f32, 0.05, 0.03, 0.02, 0.01, 0.005, 0.003] {
                    let c = Config {
                        scene: scene.clone(),
                        size,
                        solver: Solver::Progressive,
                        knob: threshold,
                        rays,
                        reference: false,
                        gather: false,
                    };
                    if let Some(o) = run(&c) {
                        print(&c, &o, "");
                        progressive.push(o);
                    }
                }
            }
        }
        let epsilons: &[f32] = match size {
            // 1 and 0.5 reach progressive's cheapest errors (2–4 % at 10k).
            _ if with_reference => &[1.0, 0.5, 0.3, 0.1, 0.05, 0.02, 0.01, 0.005],
            0..=200_000 => &[0.1, 0.05],
            _ => &[0.1],
        };
        // Like progressive, at several ray counts: fewer rays per link and a smaller ε is the
        // cheaper way to low errors, more rays the cheaper way to moderate ones. With the final
        // gather (the default) and, at 4 rays, without it (what the gather adds).
        let runs: &[(u32, bool)] = if with_reference {
            &[(2, true), (4, true), (16, true), (4, false)]
        } else {
            &[(4, true)]
        };
        for &(rays, gather) in runs {
            for &epsilon in epsilons {
                let c = Config {
                    scene: scene.clone(),
                    size,
                    solver: Solver::Hierarchical,
                    knob: epsilon,
                    rays,
                    reference: false,
                    gather,
                };
                if let Some(o) = run(&c) {
                    let ratio = match (o.error, progressive.is_empty()) {
                        (_, true) | (None, _) => "-".into(),
                        (Some(e), false) => match progressive_time_at(&progressive, e) {
                            ProgressiveTime::Interpolated(t) => format!("{:.2}×", t / o.seconds),
                            ProgressiveTime::AtMost(t) => format!("≤ {:.2}×", t / o.seconds),
                            ProgressiveTime::NoneAsGood => "none as good".into(),
                        },
                    };
                    print(&c, &o, &ratio);
                }
            }
        }
    }
}
