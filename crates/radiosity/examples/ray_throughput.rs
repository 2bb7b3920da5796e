//! Occlusion-ray throughput of each compiled-in ray-casting backend on a ~100k-triangle room.
//!
//! The room is a closed 20 × 5 × 20 m box holding a 14 × 14 grid of tessellated spheres, each
//! above a small box on the floor. Rays run between random points inside the room, with
//! `t_max` the distance between them, as the visibility rays of form factors do.
//!
//! ```text
//! cargo run --release -p radiosity --example ray_throughput [--features embree]
//! ```

use std::time::Instant;

use glam::Vec3;
use radiosity::ray::{self, RayBackend, RayCaster, Triangle};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

const ROOM: Vec3 = Vec3::new(20.0, 5.0, 20.0);
const GRID: u32 = 14;
const STACKS: u32 = 16;
const SLICES: u32 = 16;
const RAYS_ONE_CORE: usize = 1_000_000;
const RAYS_ALL_CORES: usize = 4_000_000;
const RAYS_COMPARED: usize = 10_000;

/// The two triangles of each face of an axis-aligned box, inward facing for the room itself.
fn push_box(out: &mut Vec<Triangle>, min: Vec3, max: Vec3, inside: bool) {
    for face in radiosity::scene::primitives::box_faces(min, max, inside) {
        let p = &face.polygon;
        for i in 1..p.len() - 1 {
            out.push(Triangle {
                a: p[0],
                b: p[i],
                c: p[i + 1],
            });
        }
    }
}

/// A UV sphere of `2 · STACKS · SLICES` triangles (those at the poles degenerate).
fn push_sphere(out: &mut Vec<Triangle>, center: Vec3, radius: f32) {
    let point = |i: u32, j: u32| {
        let theta = std::f32::consts::PI * i as f32 / STACKS as f32;
        let phi = std::f32::consts::TAU * j as f32 / SLICES as f32;
        center + radius * Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin())
    };
    for i in 0..STACKS {
        for j in 0..SLICES {
            let (a, b, c, d) = (point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1));
            out.push(Triangle { a, b, c });
            out.push(Triangle { a, b: c, c: d });
        }
    }
}

fn room() -> Vec<Triangle> {
    let mut tris = Vec::new();
    push_box(&mut tris, Vec3::ZERO, ROOM, true);
    let cell = ROOM.x / GRID as f32;
    for gx in 0..GRID {
        for gz in 0..GRID {
            let x = (gx as f32 + 0.5) * cell;
            let z = (gz as f32 + 0.5) * cell;
            let half = 0.2 * cell;
            push_box(
                &mut tris,
                Vec3::new(x - half, 0.0, z - half),
                Vec3::new(x + half, 0.6, z + half),
                false,
            );
            let y = 1.2 + 2.5 * ((gx * 7 + gz * 3) % 5) as f32 / 4.0;
            push_sphere(&mut tris, Vec3::new(x, y, z), 0.3 * cell);
        }
    }
    tris
}

/// (origin, unit direction, t_max) between two random points inside the room.
fn random_rays(n: usize) -> Vec<(Vec3, Vec3, f32)> {
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(42);
    let mut point = || {
        Vec3::new(
            rng.random_range(0.01..ROOM.x - 0.01),
            rng.random_range(0.01..ROOM.y - 0.01),
            rng.random_range(0.01..ROOM.z - 0.01),
        )
    };
    (0..n)
        .map(|_| {
            let (p, q) = (point(), point());
            let d = q - p;
            let len = d.length();
            (p, d / len, len)
        })
        .collect()
}

fn main() {
    let tris = room();
    let rays = random_rays(RAYS_ALL_CORES);
    println!(
        "{} triangles, {} rays; {} rayon threads",
        tris.len(),
        rays.len(),
        rayon::current_num_threads()
    );

    let backends: Vec<RayBackend> = [RayBackend::Obvhs, RayBackend::Embree]
        .into_iter()
        .filter(|&b| !matches!(ray::build(b, &[]), Err(ray::RayError::NotCompiled(_))))
        .collect();

    println!(
        "\n{:<8} {:>12} {:>16} {:>18} {:>10}",
        "backend", "build (ms)", "M rays/s 1 core", "M rays/s all cores", "occluded"
    );
    let mut answers: Vec<(RayBackend, Vec<bool>)> = Vec::new();
    for backend in backends {
        let start = Instant::now();
        let caster = match ray::build(backend, &tris) {
            Ok(c) => c,
            Err(e) => {
                println!("{backend:<8} failed to build: {e}");
                continue;
            }
        };
        let build_ms = start.elapsed().as_secs_f64() * 1e3;
        let caster: &dyn RayCaster = caster.as_ref();

        let one = &rays[..RAYS_ONE_CORE];
        let start = Instant::now();
        let occluded_one = one.iter().filter(|&&(o, d, t)| caster.occluded(o, d, t)).count();
        let one_core = one.len() as f64 / start.elapsed().as_secs_f64() / 1e6;

        let start = Instant::now();
        let occluded_all = rays.par_iter().filter(|&&(o, d, t)| caster.occluded(o, d, t)).count();
        let all_cores = rays.len() as f64 / start.elapsed().as_secs_f64() / 1e6;

        println!(
            "{:<8} {:>12.1} {:>16.2} {:>18.2} {:>9.1}%",
            backend.name(),
            build_ms,
            one_core,
            all_cores,
            100.0 * occluded_all as f64 / rays.len() as f64
        );
        debug_assert!(occluded_one <= occluded_all);
        let compared = rays[..RAYS_COMPARED]
            .iter()
            .map(|&(o, d, t)| caster.occluded(o, d, t))
            .collect();
        answers.push((backend, compared));
    }

    if let Some(((first, reference), rest)) = answers.split_first() {
        for (backend, answer) in rest {
            let mismatches = reference.iter().zip(answer).filter(|(a, b)| a != b).count();
            println!("\n{first} vs {backend}: {mismatches} of {RAYS_COMPARED} occlusion answers differ");
        }
    }
}
