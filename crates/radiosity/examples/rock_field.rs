//! Writes a mesh file of many small triangles for `radiosity render FILE --size N` and the
//! hierarchical bench's `--scene FILE`: a closed 4 × 3 × 4 m room lit by a 1 m² ceiling
//! panel, its floor covered by `ROCKS` icosahedra (20 triangles each) of 1.5–3 cm radius on a
//! jittered grid, each just clear of the floor. Every rock is twenty input surfaces smaller
//! than an element: the case clustering is for.
//!
//! ```text
//! cargo run --release -p radiosity --example rock_field -- 2500 rocks.obj
//! cargo bench -p radiosity --bench hierarchical -- --scene rocks.obj --sizes 100000
//! ```

use std::fmt::Write as _;
use std::path::Path;

use glam::Vec3;
use rand::{Rng, SeedableRng};

/// Room extent, m.
const ROOM: Vec3 = Vec3::new(4.0, 3.0, 4.0);

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(rocks), Some(out)) = (args.get(1), args.get(2)) else {
        return Err("usage: rock_field ROCKS OUT.obj".into());
    };
    let rocks: usize = rocks.parse().map_err(|e| format!("ROCKS: {e}"))?;
    let out = Path::new(out);
    let mtl = out.with_extension("mtl");
    let mut obj = String::new();
    let mtl_name = mtl.file_name().and_then(|n| n.to_str()).ok_or("OUT has no file name")?;
    writeln!(obj, "mtllib {mtl_name}")?;
    let mut vertices = 0usize;
    // A polygon, counter-clockwise seen from the side it faces.
    let mut face = |obj: &mut String, corners: &[Vec3]| -> std::fmt::Result {
        for p in corners {
            writeln!(obj, "v {} {} {}", p.x, p.y, p.z)?;
        }
        let ids: Vec<String> = (1..=corners.len()).map(|i| (vertices + i).to_string()).collect();
        vertices += corners.len();
        writeln!(obj, "f {}", ids.join(" "))
    };
    let (w, h, d) = (ROOM.x, ROOM.y, ROOM.z);
    let v = Vec3::new;
    writeln!(obj, "o room\nusemtl floor")?;
    face(&mut obj, &[v(0., 0., 0.), v(0., 0., d), v(w, 0., d), v(w, 0., 0.)])?;
    writeln!(obj, "usemtl wall")?;
    for quad in [
        [v(0., h, 0.), v(w, h, 0.), v(w, h, d), v(0., h, d)],
        [v(0., 0., 0.), v(w, 0., 0.), v(w, h, 0.), v(0., h, 0.)],
        [v(0., 0., d), v(0., h, d), v(w, h, d), v(w, 0., d)],
        [v(0., 0., 0.), v(0., h, 0.), v(0., h, d), v(0., 0., d)],
        [v(w, 0., 0.), v(w, 0., d), v(w, h, d), v(w, h, 0.)],
    ] {
        face(&mut obj, &quad)?;
    }
    writeln!(obj, "o light\nusemtl light")?;
    let y = h - 0.01;
    face(
        &mut obj,
        &[v(1.5, y, 1.5), v(2.5, y, 1.5), v(2.5, y, 2.5), v(1.5, y, 2.5)],
    )?;
    writeln!(obj, "o rocks\nusemtl rock")?;
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let ico = [
        v(-1., t, 0.),
        v(1., t, 0.),
        v(-1., -t, 0.),
        v(1., -t, 0.),
        v(0., -1., t),
        v(0., 1., t),
        v(0., -1., -t),
        v(0., 1., -t),
        v(t, 0., -1.),
        v(t, 0., 1.),
        v(-t, 0., -1.),
        v(-t, 0., 1.),
    ];
    let faces = [
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let side = (rocks as f64).sqrt().ceil().max(1.0) as usize;
    let cell = 3.6 / side as f32;
    let mut rng = rand_pcg::Pcg32::seed_from_u64(7);
    for k in 0..rocks {
        let (i, j) = (k / side, k % side);
        let radius = cell * rng.random_range(0.2..0.4);
        let jitter = |rng: &mut rand_pcg::Pcg32| rng.random_range(-0.05..0.05) * cell;
        // The icosahedron's lowest vertex is 0.85 radii below its centre: clear of the floor.
        let centre = v(
            0.2 + (i as f32 + 0.5) * cell + jitter(&mut rng),
            0.9 * radius,
            0.2 + (j as f32 + 0.5) * cell + jitter(&mut rng),
        );
        let scale = radius / (1.0 + t * t).sqrt();
        for f in faces {
            let mut tri = f.map(|q| centre + ico[q] * scale);
            let normal = (tri[1] - tri[0]).cross(tri[2] - tri[0]);
            if normal.dot((tri[0] + tri[1] + tri[2]) / 3.0 - centre) < 0.0 {
                tri.swap(1, 2);
            }
            face(&mut obj, &tri)?;
        }
    }
    std::fs::write(out, obj).map_err(|e| format!("{}: {e}", out.display()))?;
    std::fs::write(
        &mtl,
        "# Kd: diffuse reflectance, Ke: exitance, W/m²\n\
         newmtl wall\nKd 0.7 0.7 0.68\nKe 0 0 0\n\n\
         newmtl floor\nKd 0.4 0.35 0.3\nKe 0 0 0\n\n\
         newmtl rock\nKd 0.55 0.5 0.45\nKe 0 0 0\n\n\
         newmtl light\nKd 0.8 0.8 0.8\nKe 60 58 52\n",
    )
    .map_err(|e| format!("{}: {e}", mtl.display()))?;
    println!(
        "{}: {} triangles in {rocks} rocks, and {} (room and panel quads)",
        out.display(),
        20 * rocks,
        mtl.display()
    );
    Ok(())
}
