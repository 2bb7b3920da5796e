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
//! Every run is displayed twice: Gouraud from vertex values averaged from the elements, and
//! from vertex values gathered at the vertices (`solve::vertex_gather`); adaptive runs use the
//! same vertex values in their criterion. `--gathered-reference` gathers the reference's
//! vertices too; `--only NAME` runs one scene.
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

/// Meshes, solves and renders a built-in scene.
fn run(name: &str, meshing: Meshing, size: f32, variant: Variant, vertex: VertexRadiosity) -> (LinearImage, Row) {
    let tight = variant == Variant::Tight;
    let mut desc = builtin(name).expect("built-in scene");
    desc.settings.meshing = meshing;
    desc.settings.vertex_radiosity = vertex;
    desc.settings.element_size = size;
    if tight {
        desc.settings.adaptive_threshold *= 0.5;
        desc.settings.adaptive_absolute *= 0.5;
    }
    desc.settings.threshold = 0.005;
    let t = Instant::now();
    let scene = PreparedScene::new(&desc).expect("built-in scene prepares");
    let solve_settings = pipeline::solve_settings(&scene.settings);
    let (mesh, solution, mesh_time) = if variant == Variant::NoSegments {
        let t = Instant::now();
        let settings = DiscontinuitySettings {
            max_segments_per_surface: 0,
            ..pipeline::discontinuity_settings(&scene.settings)
        };
        let (mesh, _) = discontinuity::mesh(&scene, &settings).expect("meshes");
        let mesh_time = t.elapsed();
        let solution = solve::solve(&scene, &mesh, &solve_settings, &Silent).expect("solves");
        (mesh, solution, mesh_time)
    } else {
        pipeline::mesh_and_solve(&scene, &solve_settings, &Silent).expect("solves")
    };
    let total_secs = t.elapsed().as_secs_f64();
    let settings = ImageSettings {
        mode: RenderMode::Radiosity,
        width: WIDTH,
        height: WIDTH,
        supersampling: 2,
        path_samples: 1,
        shading: Shading::Gouraud,
        ambient: false,
        gather_rays: 0,
        seed: 1,
        show_mesh: false,
    };
    let t = Instant::now();
    let image =
        pipeline::render_image(&scene, Some((&mesh, &solution)), &scene.cameras[0], &settings).expect("renders");
    let gather_secs = if vertex == VertexRadiosity::Gather {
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
    let reference_vertex = if std::env::args().any(|a| a == "--gathered-reference") {
        VertexRadiosity::Gather
    } else {
        VertexRadiosity::Average
    };
    let only = std::env::args().skip_while(|a| a != "--only").nth(1);
    for name in ["cornell-box", "mug-in-a-box"] {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let t = Instant::now();
        let (reference, r) = run(name, Meshing::Uniform, reference_size, Variant::Plain, reference_vertex);
        println!(
            "\n{name}: reference uniform {reference_size} m ({reference_vertex} vertex radiosity), {} elements, {:.1} s",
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
        println!(
            "{:<34} {:>9} {:>8} {:>8} | {:>9} {:>8} {:>8} {:>8}",
            "meshing, start size (m)", "elements", "total s", "error %", "elements", "total s", "gather s", "error %"
        );
        println!("{:<34} {:^27} | {:^36}", "", "averaged vertices", "gathered vertices");
        let mut rows: Vec<(Meshing, Row, Row)> = Vec::new();
        for (meshing, size, variant) in configs {
            let (image, mut a) = run(name, meshing, size, variant, VertexRadiosity::Average);
            a.error = image.mean_relative_error(&reference);
            let (image, mut g) = run(name, meshing, size, variant, VertexRadiosity::Gather);
            g.error = image.mean_relative_error(&reference);
            println!(
                "{:<34} {:>9} {:>8.2} {:>8.2} | {:>9} {:>8.2} {:>8.2} {:>8.2}   mesh s {:.2} / {:.2}, levels {} / {}",
                a.label,
                a.elements,
                a.total_secs,
                100.0 * a.error,
                g.elements,
                g.total_secs,
                g.gather_secs,
                100.0 * g.error,
                a.mesh_secs,
                g.mesh_secs,
                a.per_level,
                g.per_level,
            );
            rows.push((meshing, a, g));
        }
        // The goal: discontinuity + adaptive at the error of a fine uniform mesh with at most a
        // fifth of its elements. The uniform element count for the same error is interpolated
        // log-linearly between the two uniform runs that bracket it (error ~ elements^-k):
        // against uniform meshes displayed the same way, and against averaged uniform meshes
        // (the display the goal was first measured with).
        let uniform = |gathered: bool| {
            let mut u: Vec<&Row> = rows
                .iter()
                .filter(|(m, _, _)| *m == Meshing::Uniform)
                .map(|(_, a, g)| if gathered { g } else { a })
                .collect();
            u.sort_by_key(|r| r.elements);
            u
        };
        for (_, a, g) in rows.iter().filter(|(m, _, _)| *m == Meshing::DiscontinuityAdaptive) {
            for (da, versus, what) in [
                (a, uniform(false), "averaged vs averaged uniform"),
                (g, uniform(true), "gathered vs gathered uniform"),
                (g, uniform(false), "gathered vs averaged uniform"),
            ] {
                print_equal_error(da, &versus, what);
            }
        }
    }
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
