//! Pipeline benchmark on the Cornell box at about 1k, 10k and 50k elements: form-factor time,
//! solve time to 1 % unshot power, shadow-ray throughput of the form-factor stage against the
//! BVH's raw occlusion throughput on random rays, and peak heap memory.
//!
//! `cargo bench -p radiosity --bench pipeline` (add `-- --quick` for 1k and 10k only, and
//! `-- --shadow-rays N` to override the scene's shadow rays per pair).

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use glam::Vec3;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

use radiosity::enums::{FormFactorMethod, Solver};
use radiosity::mesh::uniform::{self, UniformSettings};
use radiosity::pipeline;
use radiosity::prepared::PreparedScene;
use radiosity::scene::builtin::builtin;
use radiosity::solve::{self, Silent};

/// Counts live heap bytes and their peak.
struct Counting;
static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(live, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn reset_peak() {
    PEAK.store(LIVE.load(Ordering::Relaxed), Ordering::Relaxed);
}

fn mib(bytes: usize) -> f64 {
    bytes as f64 / (1 << 20) as f64
}

/// Occlusion rays per second between random points in the scene's bounds, on all threads.
fn raw_throughput(scene: &PreparedScene) -> f64 {
    let (lo, hi) = scene.bounds;
    let n = 2_000_000usize;
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
    let rays: Vec<(Vec3, Vec3, f32)> = (0..n)
        .map(|_| {
            let mut p = || lo + (hi - lo) * Vec3::new(rng.random(), rng.random(), rng.random());
            let (a, b) = (p(), p());
            let d = b - a;
            (a, d.normalize(), d.length())
        })
        .collect();
    let t = Instant::now();
    let hits: usize = rays
        .par_iter()
        .with_min_len(4096)
        .filter(|(o, d, t)| scene.caster.occluded(*o, *d, *t))
        .count();
    let secs = t.elapsed().as_secs_f64();
    std::hint::black_box(hits);
    n as f64 / secs
}

/// The element size that gives about `target` elements.
fn element_size_for(scene: &PreparedScene, patch_size: f32, target: usize) -> f32 {
    let (mut lo, mut hi) = (0.001f32, 0.5f32);
    for _ in 0..30 {
        let mid = (lo * hi).sqrt();
        let n = uniform::element_count(
            scene,
            UniformSettings {
                element_size: mid,
                patch_size,
            },
        );
        if n > target { lo = mid } else { hi = mid }
    }
    hi
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let shadow_rays: Option<u32> = args
        .iter()
        .position(|a| a == "--shadow-rays")
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok());
    let desc = builtin("cornell-box").expect("built-in scene");
    let scene = PreparedScene::new(&desc).expect("built-in scene prepares");
    println!("threads: {}", rayon::current_num_threads());
    let raw = raw_throughput(&scene);
    println!(
        "raw occlusion throughput (random rays in the box): {:.2} M rays/s\n",
        raw / 1e6
    );
    println!(
        "{:>9} {:>8} {:>7} {:>9} {:>9} {:>9} {:>7} {:>8} {:>9} {:>7} {:>9}",
        "solver",
        "elements",
        "patches",
        "ff s",
        "solve s",
        "total s",
        "shots",
        "unshot%",
        "M rays/s",
        "of raw",
        "peak MiB"
    );
    let mut cases: Vec<(Solver, FormFactorMethod, usize)> = vec![
        (Solver::Progressive, FormFactorMethod::RayCast, 1_000),
        (Solver::Progressive, FormFactorMethod::Hemicube, 1_000),
        (Solver::GaussSeidel, FormFactorMethod::RayCast, 1_000),
        (Solver::Progressive, FormFactorMethod::RayCast, 10_000),
        (Solver::Progressive, FormFactorMethod::Hemicube, 10_000),
    ];
    if !quick {
        cases.push((Solver::Progressive, FormFactorMethod::RayCast, 50_000));
    }
    for (solver, method, target) in cases {
        let mut settings = desc.settings.clone();
        settings.solver = solver;
        settings.form_factors = method;
        settings.threshold = 0.01;
        if let Some(n) = shadow_rays {
            settings.shadow_rays = n;
        }
        settings.element_size = element_size_for(&scene, settings.patch_size, target);
        let mesh_settings = pipeline::mesh_settings(&settings).uniform;
        let solve_settings = pipeline::solve_settings(&settings);
        reset_peak();
        let base = LIVE.load(Ordering::Relaxed);
        let t = Instant::now();
        let mesh = uniform::mesh(&scene, mesh_settings);
        let sol = solve::solve(&scene, &mesh, &solve_settings, &Silent).expect("solves");
        let total = t.elapsed().as_secs_f64();
        let peak = PEAK.load(Ordering::Relaxed) - base;
        let s = &sol.stats;
        let ff = s.form_factor_time.as_secs_f64();
        let rate = if s.rays > 0 { s.rays as f64 / ff } else { 0.0 };
        println!(
            "{:>9} {:>8} {:>7} {:>9.3} {:>9.3} {:>9.3} {:>7} {:>8.3} {:>9.2} {:>6.0}% {:>9.1}   ({})",
            solver.name(),
            mesh.elements.len(),
            mesh.patches.len(),
            ff,
            s.solve_time.as_secs_f64(),
            total,
            s.iterations,
            100.0 * s.unshot_fraction,
            rate / 1e6,
            100.0 * rate / raw,
            mib(peak),
            method.name(),
        );
    }
}
