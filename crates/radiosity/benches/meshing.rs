//! Meshing benchmark: error against a reference vs element count and time, for uniform meshes
//! of several sizes, adaptive, discontinuity and discontinuity + adaptive meshing, on the
//! Cornell box and the mug in a box.
//!
//! The reference is a very fine uniform mesh of the same scene, solved by the same solver and
//! form-factor engine and displayed by Gouraud shading (2×2 supersampling) with averaged or,
//! with `--gathered-reference`, gathered vertex values (the gathered one has no border bias;
//! an averaged reference penalises gathered candidates for its own bias): the comparison
//! then measures the meshing error alone, free of Monte Carlo noise and of light paths that
//! radiosity does not model (the mug's specular highlight), which a path-traced reference
//! would mix in. It is computed once per scene and run. The error is the mean relative
//! per-pixel luminance difference (`LinearImage::mean_relative_error`).
//!
//! Adaptive runs use the scene's thresholds, and "tight" runs half of them; "no segments" is
//! the discontinuity triangulation without discontinuities (a diagnostic).
//!
//! Every run is displayed three ways: Gouraud from vertex values averaged from the elements,
//! Gouraud from vertex values gathered at the vertices (`solve::vertex_gather`), and quadratic
//! elements (`mesh::quadratic`: gathered at corners, edge midpoints and centres); adaptive runs
//! use the same values in their criterion. `--gathered-reference` or `--quadratic-reference`
//! displays the reference that way too; `--only NAME` runs one scene. `--threshold F` sets the
//! unshot fraction every solve runs to (default 0.005).
//!
//! `cargo bench -p radiosity --bench meshing` (add `-- --quick` for a coarser reference and
//! fewer sizes).

use std::time::Instant;

use radiosity::enums::{Meshing, RenderMode, Shading, VertexRadiosity};
use radiosity::mesh::discontinuity::{self, DiscontinuitySettings};
use radiosity::pipeline::{self, ImageSettings};
use radiosity::prepared::PreparedScene;
use radiosity::render::LinearImage;
use radiosity::scene::builtin::builtin;
use radiosity::solve::{self, Silent};

const WIDTH: u32 = 128;

struct Row {
    label: String,
    elements: usize,
    per_level: String,
    mesh_secs: f64,
    total_secs: f64,
    /// Seconds gathering the vertex radiosities for display (0 when averaged).
    gather_secs: f64,
    error: f32,
}

/// How a run differs from the scene's settings.
#[derive(Clone, Copy, PartialEq)]
enum Variant {
    Plain,
    /// Half the scene's adaptive thresholds.
    Tight,
    /// Discontinuity meshing with no segments: the same triangulation over the patch lattice
    /// alone (a diagnostic: what triangles cost or gain without discontinuities).
    NoSegments,
}

/// How a run is displayed (and what its adaptive criterion uses).
#[derive(Clone, Copy, PartialEq)]
enum Display {
    /// Gouraud from vertex values averaged from the elements.
    Averaged,
    /// Gouraud from vertex values gathered at the vertices.
    Gathered,
    /// Quadratic elements: gathered at corners, edge midpoints and centres.
    Quadratic,
}

impl Display {
    const ALL: [Display; 3] = [Display::Averaged, Display::Gathered, Display::Quadratic];

    fn name(self) -> &'static str {
        match self {
            Display::Averaged => "averaged Gouraud",
            Display::Gathered => "gathered Gouraud",
            Display::Quadratic => "quadratic",
        }
    }
}

/// Meshes, solves and renders a built-in scene.
fn run(name: &str, meshing: Meshing, size: f32, variant: Variant, display: Display) -> (LinearImage, Row) {
    let tight = variant == Variant::Tight;
    let mut desc = builtin(name).expect("built-in scene");
    desc.settings.meshing = meshing;
    desc.settings.vertex_radiosity = match display {
        Display::Averaged => VertexRadiosity::Average,
        _ => VertexRadiosity::Gather,
    };
    let shading = match display {
        Display::Quadratic => Shading::Quadratic,
        _ => Shading::Gouraud,
    };
    desc.settings.shading = shading;
    desc.settings.element_size = size;
    if tight {
        desc.settings.adaptive_threshold *= 0.5;
        desc.settings.adaptive_absolute *= 0.5;
    }
    desc.settings.threshold = threshold();
    let t = Instant::now();
    let scene = PreparedScene::new(&desc).expect("built-in scene prepares");
    let solve_settings = pipeline::solve_settings(&desc.settings);
    let (mesh, solution, mesh_time) = if variant == Variant::NoSegments {
        let t = Instant::now();
        let settings = DiscontinuitySettings {
            max_segments_per_surface: 0,
            ..pipeline::mesh_settings(&desc.settings).discontinuity
        };
        let (mesh, _) = discontinuity::mesh(&scene, &settings).expect("meshes");
        let mesh_time = t.elapsed();
        let solution = solve::solve(&scene, &mesh, &solve_settings, &Silent).expect("solves");
        (mesh, solution, mesh_time)
    } else {
        pipeline::mesh_and_solve(
            &scene,
            &pipeline::mesh_settings(&desc.settings),
            &solve_settings,
            &Silent,
        )
        .expect("solves")
    };
    let total_secs = t.elapsed().as_secs_f64();
    let settings = ImageSettings {
        mode: RenderMode::Radiosity,
        width: WIDTH,
        height: WIDTH,
        supersampling: 2,
        // Off, as when the figures in docs/benchmarks.md were recorded.
        edge_supersampling: 0,
        path_samples: 1,
        shading,
        vertex_radiosity: radiosity::enums::VertexRadiosity::Average,
        ambient: false,
        gather_rays: 0,
        seed: 1,
        show_mesh: false,
        filter: Default::default(),
    };
    let t = Instant::now();
    let image =
        pipeline::render_image(&scene, Some((&mesh, &solution)), &scene.cameras[0], &settings).expect("renders");
    let gather_secs = if display != Display::Averaged {
        t.elapsed().as_secs_f64()
    } else {
        0.0
    };
    let mut levels = Vec::new();
    for e in &mesh.elements {
        if levels.len() <= e.level as usize {
            levels.resize(e.level as usize + 1, 0usize);
        }
        levels[e.level as usize] += 1;
    }
    let row = Row {
        label: format!(
            "{meshing} {size}{}",
            match variant {
                Variant::Plain => "",
                Variant::Tight => " tight",
                Variant::NoSegments => " no segments",
            }
        ),
        elements: mesh.elements.len(),
        per_level: levels.iter().map(|c| c.to_string()).collect::<Vec<_>>().join("/"),
        mesh_secs: mesh_time.as_secs_f64(),
        total_secs,
        gather_secs,
        error: 0.0,
    };
    (image, row)
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let (reference_size, uniform_sizes): (f32, &[f32]) = if quick {
        (0.01, &[0.08, 0.04, 0.02])
    } else {
        (0.006, &[0.08, 0.04, 0.02, 0.012])
    };
    let reference_display = if std::env::args().any(|a| a == "--quadratic-reference") {
        Display::Quadratic
    } else if std::env::args().any(|a| a == "--gathered-reference") {
        Display::Gathered
    } else {
        Display::Averaged
    };
    let only = std::env::args().skip_while(|a| a != "--only").nth(1);
    for name in ["cornell-box", "mug-in-a-box"] {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let t = Instant::now();
        let (reference, r) = run(
            name,
            Meshing::Uniform,
            reference_size,
            Variant::Plain,
            reference_display,
        );
        println!(
            "\n{name}: reference uniform {reference_size} m ({} display), {} elements, {:.1} s",
            reference_display.name(),
            r.elements,
            t.elapsed().as_secs_f64()
        );
        use Variant::*;
        let mut configs: Vec<(Meshing, f32, Variant)> =
            uniform_sizes.iter().map(|s| (Meshing::Uniform, *s, Plain)).collect();
        configs.extend([
            (Meshing::Adaptive, 0.08, Plain),
            (Meshing::Adaptive, 0.08, Tight),
            (Meshing::Discontinuity, 0.04, NoSegments),
            (Meshing::Discontinuity, 0.08, Plain),
            (Meshing::Discontinuity, 0.04, Plain),
            (Meshing::DiscontinuityAdaptive, 0.08, Plain),
            (Meshing::DiscontinuityAdaptive, 0.08, Tight),
            (Meshing::DiscontinuityAdaptive, 0.04, Plain),
            (Meshing::DiscontinuityAdaptive, 0.04, Tight),
        ]);
        print!("{:<34}", "meshing, start size (m)");
        for d in Display::ALL {
            print!(" | {:^35}", d.name());
        }
        println!();
        print!("{:<34}", "");
        for _ in Display::ALL {
            print!(
                " | {:>9} {:>8} {:>8} {:>7}",
                "elements", "total s", "gather s", "error %"
            );
        }
        println!();
        let mut rows: Vec<(Meshing, Vec<Row>)> = Vec::new();
        for (meshing, size, variant) in configs {
            let mut row = Vec::new();
            let mut line = String::new();
            for d in Display::ALL {
                let (image, mut r) = run(name, meshing, size, variant, d);
                r.error = image.mean_relative_error(&reference);
                if line.is_empty() {
                    line = format!("{:<34}", r.label);
                }
                line += &format!(
                    " | {:>9} {:>8.2} {:>8.2} {:>7.2}",
                    r.elements,
                    r.total_secs,
                    r.gather_secs,
                    100.0 * r.error
                );
                row.push(r);
            }
            let levels: Vec<&str> = row.iter().map(|r| r.per_level.as_str()).collect();
            let mesh_secs: Vec<String> = row.iter().map(|r| format!("{:.2}", r.mesh_secs)).collect();
            println!(
                "{line}   levels {}, mesh s {}",
                levels.join(" / "),
                mesh_secs.join(" / ")
            );
            rows.push((meshing, row));
        }
        // The goal: discontinuity + adaptive at the error of a fine uniform mesh with at most a
        // fifth of its elements. The uniform element count for the same error is interpolated
        // log-linearly between the two uniform runs that bracket it (error ~ elements^-k).
        let uniform = |d: usize| {
            let mut u: Vec<&Row> = rows
                .iter()
                .filter(|(m, _)| *m == Meshing::Uniform)
                .map(|(_, r)| &r[d])
                .collect();
            u.sort_by_key(|r| r.elements);
            u
        };
        for (_, r) in rows.iter().filter(|(m, _)| *m == Meshing::DiscontinuityAdaptive) {
            for (candidate, versus) in [(0, 0), (1, 1), (2, 1), (2, 2)] {
                let what = format!(
                    "{} vs uniform {}",
                    Display::ALL[candidate].name(),
                    Display::ALL[versus].name()
                );
                print_equal_error(&r[candidate], &uniform(versus), &what);
            }
        }
    }
}

/// The unshot fraction every solve runs to.
fn threshold() -> f32 {
    std::env::args()
        .skip_while(|a| a != "--threshold")
        .nth(1)
        .map_or(0.005, |t| t.parse().expect("--threshold F"))
}

/// Prints how many elements a uniform mesh needs for `da`'s error, interpolated.
fn print_equal_error(da: &Row, uniform: &[&Row], what: &str) {
    let bracket = uniform
        .windows(2)
        .find(|w| w[0].error >= da.error && da.error >= w[1].error);
    match bracket {
        Some(w) => {
            let (e0, e1) = (w[0].error.ln() as f64, w[1].error.ln() as f64);
            let (n0, n1) = ((w[0].elements as f64).ln(), (w[1].elements as f64).ln());
            let t = if e0 == e1 {
                0.0
            } else {
                (da.error.ln() as f64 - e0) / (e1 - e0)
            };
            let needed = (n0 + t * (n1 - n0)).exp();
            println!(
                "{} ({what}): {:.2} % with {} elements; uniform needs ≈ {:.0}: {:.2}× the elements (goal ≤ 0.2×)",
                da.label,
                100.0 * da.error,
                da.elements,
                needed,
                da.elements as f64 / needed
            );
        }
        None => println!(
            "{} ({what}): {:.2} % with {} elements, outside the uniform runs' error range",
            da.label,
            100.0 * da.error,
            da.elements
        ),
    }
}
