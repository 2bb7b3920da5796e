//! Time per image of every render mode on the Cornell box, and the error of final gather and of
//! path tracing against a long path-traced reference at equal time.
//!
//! `cargo bench -p radiosity --bench render_modes` (`-- --quick` for a smaller reference).

use std::time::Instant;

use radiosity::color::luminance;
use radiosity::enums::RenderMode;
use radiosity::pipeline::{self, ImageSettings};
use radiosity::prepared::PreparedScene;
use radiosity::render::LinearImage;
use radiosity::scene::builtin::builtin;
use radiosity::solve::Silent;

/// Mean over pixels of |image − reference| / reference (luminance; pixels with signal).
fn mean_relative_error(image: &LinearImage, reference: &LinearImage) -> f64 {
    let (mut sum, mut n) = (0.0, 0);
    for (a, r) in image.pixels.iter().zip(&reference.pixels) {
        let r = luminance(*r) as f64;
        if r > 1e-4 {
            sum += (luminance(*a) as f64 - r).abs() / r;
            n += 1;
        }
    }
    sum / n as f64
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let desc = builtin("cornell-box").expect("built-in scene");
    let scene = PreparedScene::new(&desc).expect("prepares");
    let t = Instant::now();
    let (mesh, solution, _) = pipeline::mesh_and_solve(
        &scene,
        &pipeline::mesh_settings(&desc.settings),
        &pipeline::solve_settings(&desc.settings),
        &Silent,
    )
    .expect("solves");
    println!(
        "threads: {}; solve: {} elements to {:.2} % unshot in {:.2} s",
        rayon::current_num_threads(),
        mesh.elements.len(),
        100.0 * solution.stats.unshot_fraction,
        t.elapsed().as_secs_f64()
    );
    let camera = &scene.cameras[0];
    let settings = |mode, size, path_samples| ImageSettings {
        mode,
        width: size,
        height: size,
        supersampling: 2,
        edge_supersampling: ImageSettings::default().edge_supersampling,
        path_samples,
        shading: desc.settings.shading,
        vertex_radiosity: desc.settings.vertex_radiosity,
        ambient: true,
        gather_rays: 64,
        seed: 1,
        show_mesh: false,
        filter: radiosity::pipeline::shading_settings(&desc.settings).filter,
    };
    let time = |s: &ImageSettings| {
        let t = Instant::now();
        let image = pipeline::render_image(&scene, Some((&mesh, &solution)), camera, s).expect("renders");
        (image, t.elapsed().as_secs_f64())
    };

    println!("\n512×512, 2×2 primary rays per pixel (path: 64 spp)");
    println!("{:>10} {:>10}", "mode", "seconds");
    for mode in [
        RenderMode::Radiosity,
        RenderMode::Indirect,
        RenderMode::Gather,
        RenderMode::Whitted,
        RenderMode::Path,
    ] {
        let (_, secs) = time(&settings(mode, 512, 64));
        println!("{:>10} {:>10.2}", mode.name(), secs);
    }

    let size = 128;
    let reference_spp = if quick { 1024 } else { 8192 };
    let (reference, ref_secs) = time(&settings(RenderMode::Path, size, reference_spp));
    println!("\n{size}×{size}: reference path render, {reference_spp} spp, {ref_secs:.1} s");
    let (gather, gather_secs) = time(&settings(RenderMode::Gather, size, 0));
    let (indirect, indirect_secs) = time(&settings(RenderMode::Indirect, size, 0));
    // Path tracing with the samples that fit in final gather's time.
    let (probe, probe_secs) = time(&settings(RenderMode::Path, size, 16));
    let _ = probe;
    let equal_spp = ((16.0 * gather_secs / probe_secs) as u32).max(1);
    let (path, path_secs) = time(&settings(RenderMode::Path, size, equal_spp));
    println!("{:>22} {:>8} {:>22}", "image", "seconds", "mean relative error");
    println!(
        "{:>22} {:>8.2} {:>22.4}",
        "gather (64 rays, 4 spp)",
        gather_secs,
        mean_relative_error(&gather, &reference)
    );
    println!(
        "{:>22} {:>8.2} {:>22.4}",
        "indirect (4 spp)",
        indirect_secs,
        mean_relative_error(&indirect, &reference)
    );
    println!(
        "{:>22} {:>8.2} {:>22.4}",
        format!("path (~{equal_spp} spp)"),
        path_secs,
        mean_relative_error(&path, &reference)
    );
}
