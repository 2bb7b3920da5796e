//! Meshing benchmark: error against a reference vs element count and time, for uniform meshes
//! of several sizes, adaptive, discontinuity and discontinuity + adaptive meshing, on the
//! Cornell box and the mug in a box.
//!
//! The reference is a very fine uniform mesh of the same scene, solved by the same solver and
//! form-factor engine and displayed the same way (Gouraud, 2×2 supersampling): the comparison
//! then measures the meshing error alone, free of Monte Carlo noise and of light paths that
//! radiosity does not model (the mug's specular highlight), which a path-traced reference
//! would mix in. It is computed once per scene and run. The error is the mean relative
//! per-pixel luminance difference (`LinearImage::mean_relative_error`).
//!
//! Adaptive runs use the scene's thresholds, and "tight" runs half of them.
//!
//! `cargo bench -p radiosity --bench meshing` (add `-- --quick` for a coarser reference and
//! fewer sizes).

use std::time::Instant;

use radiosity::enums::{Meshing, RenderMode, Shading};
use radiosity::pipeline::{self, ImageSettings};
use radiosity::prepared::PreparedScene;
use radiosity::render::LinearImage;
use radiosity::scene::builtin::builtin;
use radiosity::solve::Silent;

const WIDTH: u32 = 128;

struct Row {
    label: String,
    elements: usize,
    per_level: String,
    mesh_secs: f64,
    total_secs: f64,
    error: f32,
}

/// Meshes, solves and renders a built-in scene; `tight` halves the scene's adaptive thresholds.
fn run(name: &str, meshing: Meshing, size: f32, tight: bool) -> (LinearImage, Row) {
    let mut desc = builtin(name).expect("built-in scene");
    desc.settings.meshing = meshing;
    desc.settings.element_size = size;
    if tight {
        desc.settings.adaptive_threshold *= 0.5;
        desc.settings.adaptive_absolute *= 0.5;
    }
    desc.settings.threshold = 0.005;
    let t = Instant::now();
    let scene = PreparedScene::new(&desc).expect("built-in scene prepares");
    let (mesh, solution, mesh_time) =
        pipeline::mesh_and_solve(&scene, &pipeline::solve_settings(&scene.settings), &Silent).expect("solves");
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
    let image =
        pipeline::render_image(&scene, Some((&mesh, &solution)), &scene.cameras[0], &settings).expect("renders");
    let mut levels = Vec::new();
    for e in &mesh.elements {
        if levels.len() <= e.level as usize {
            levels.resize(e.level as usize + 1, 0usize);
        }
        levels[e.level as usize] += 1;
    }
    let row = Row {
        label: format!("{meshing} {size}{}", if tight { " tight" } else { "" }),
        elements: mesh.elements.len(),
        per_level: levels.iter().map(|c| c.to_string()).collect::<Vec<_>>().join("/"),
        mesh_secs: mesh_time.as_secs_f64(),
        total_secs,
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
    for name in ["cornell-box", "mug-in-a-box"] {
        let t = Instant::now();
        let (reference, r) = run(name, Meshing::Uniform, reference_size, false);
        println!(
            "\n{name}: reference uniform {reference_size} m, {} elements, {:.1} s",
            r.elements,
            t.elapsed().as_secs_f64()
        );
        let mut configs: Vec<(Meshing, f32, bool)> =
            uniform_sizes.iter().map(|s| (Meshing::Uniform, *s, false)).collect();
        configs.extend([
            (Meshing::Adaptive, 0.08, false),
            (Meshing::Adaptive, 0.08, true),
            (Meshing::Discontinuity, 0.08, false),
            (Meshing::Discontinuity, 0.04, false),
            (Meshing::DiscontinuityAdaptive, 0.08, false),
            (Meshing::DiscontinuityAdaptive, 0.08, true),
            (Meshing::DiscontinuityAdaptive, 0.04, false),
            (Meshing::DiscontinuityAdaptive, 0.04, true),
        ]);
        println!(
            "{:<28} {:>9} {:>22} {:>8} {:>8} {:>8}",
            "meshing, start size (m)", "elements", "per level", "mesh s", "total s", "error %"
        );
        let mut rows = Vec::new();
        for (meshing, size, tight) in configs {
            let (image, mut row) = run(name, meshing, size, tight);
            row.error = image.mean_relative_error(&reference);
            println!(
                "{:<28} {:>9} {:>22} {:>8.3} {:>8.2} {:>8.2}",
                row.label,
                row.elements,
                row.per_level,
                row.mesh_secs,
                row.total_secs,
                100.0 * row.error
            );
            rows.push((meshing, row));
        }
        // The goal: discontinuity + adaptive at the error of a fine uniform mesh with at most a
        // fifth of its elements. Compare each disc+adaptive run with the coarsest uniform mesh
        // that is at least as accurate.
        for (_, da) in rows.iter().filter(|(m, _)| *m == Meshing::DiscontinuityAdaptive) {
            let better = rows
                .iter()
                .filter(|(m, u)| *m == Meshing::Uniform && u.error <= da.error)
                .min_by_key(|(_, u)| u.elements);
            match better {
                Some((_, u)) => println!(
                    "{}: error {:.2} % with {} elements; uniform needs {} ({}) for {:.2} %: ratio 1/{:.1}",
                    da.label,
                    100.0 * da.error,
                    da.elements,
                    u.elements,
                    u.label,
                    100.0 * u.error,
                    u.elements as f64 / da.elements as f64
                ),
                None => println!(
                    "{}: error {:.2} % with {} elements, better than every uniform mesh run",
                    da.label,
                    100.0 * da.error,
                    da.elements
                ),
            }
        }
    }
}
