use std::collections::HashSet;

use glam::{DVec2, Vec3};

use super::*;
use crate::color::Rgb;
use crate::enums::{FormFactorMethod, Meshing, Solver};
use crate::render::DisplayMesh;
use crate::scene::*;
use crate::testing;

// ------------------------------------------------------------------------------------------
// Kernels
// ------------------------------------------------------------------------------------------

fn floor_frame() -> PlaneFrame {
    let floor = [
        Vec3::new(-1.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, -1.0),
        Vec3::new(-1.0, 0.0, -1.0),
    ];
    PlaneFrame::of_polygon(&floor, Vec3::Y)
}

#[test]
fn frame_round_trips_and_keeps_orientation() {
    let f = floor_frame();
    assert!((f.u.cross(f.w) - f.normal).length() < 1e-6);
    for p in [Vec3::new(0.3, 0.0, -0.7), Vec3::new(-1.0, 0.0, 1.0)] {
        assert!((f.to_3d(f.to_2d(p)) - p).length() < 1e-6);
    }
    assert!((f.height(Vec3::new(0.2, 0.4, 0.1)) - 0.4).abs() < 1e-6);
}

#[test]
fn plane_section_of_crossing_touching_coplanar_and_behind_polygons() {
    let f = floor_frame();
    // A wall x = 0.25 from y = −0.5 to 0.5: crosses the floor along z ∈ [−0.5, 0.5].
    let wall = [
        Vec3::new(0.25, -0.5, -0.5),
        Vec3::new(0.25, -0.5, 0.5),
        Vec3::new(0.25, 0.5, 0.5),
        Vec3::new(0.25, 0.5, -0.5),
    ];
    let PlaneSection::Segment(a, b) = plane_section(&wall, &f, 1e-5) else {
        panic!("expected a segment")
    };
    let (lo, hi) = if a.z < b.z { (a, b) } else { (b, a) };
    assert!((lo - Vec3::new(0.25, 0.0, -0.5)).length() < 1e-6 && (hi - Vec3::new(0.25, 0.0, 0.5)).length() < 1e-6);
    // The same wall standing on the floor (bottom edge 5e-6 above it: within the tolerance).
    let standing = wall.map(|p| Vec3::new(p.x, p.y.max(5e-6), p.z));
    assert!(matches!(plane_section(&standing, &f, 1e-5), PlaneSection::Segment(..)));
    // Wholly below, touching from behind: no effect on the lit side.
    let below = wall.map(|p| Vec3::new(p.x, p.y.min(0.0), p.z));
    assert_eq!(plane_section(&below, &f, 1e-5), PlaneSection::Miss);
    // A box bottom lying on the floor.
    let bottom = wall.map(|p| Vec3::new(p.z, 3e-6, p.y));
    assert_eq!(plane_section(&bottom, &f, 1e-5), PlaneSection::Coplanar);
    // Touching at one vertex only.
    let tip = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(0.1, 0.3, 0.0),
        Vec3::new(0.0, 0.3, 0.1),
    ];
    assert_eq!(plane_section(&tip, &f, 1e-5), PlaneSection::Miss);
}

#[test]
fn segment_clipping_agrees_with_brute_force_sampling() {
    // A convex pentagon, anticlockwise.
    let poly = [
        DVec2::new(0.0, 0.0),
        DVec2::new(2.0, 0.0),
        DVec2::new(2.5, 1.0),
        DVec2::new(1.0, 2.0),
        DVec2::new(-0.5, 1.0),
    ];
    let cases = [
        (DVec2::new(-1.0, 0.5), DVec2::new(3.0, 0.7)),
        (DVec2::new(1.0, -1.0), DVec2::new(1.2, 3.0)),
        (DVec2::new(0.5, 0.5), DVec2::new(1.5, 1.0)),
        (DVec2::new(-2.0, -2.0), DVec2::new(-1.0, 3.0)),
        (DVec2::new(3.0, 3.0), DVec2::new(-1.0, 2.8)),
    ];
    for (a, b) in cases {
        // Brute force: the inside parameter interval from 10⁴ samples.
        let n = 10_000;
        let inside: Vec<f64> = (0..=n)
            .map(|i| i as f64 / n as f64)
            .filter(|t| inside_distance(a + (b - a) * *t, &poly) >= 0.0)
            .collect();
        match clip_segment(a, b, &poly) {
            None => assert!(inside.len() <= 1, "{a} {b}"),
            Some((p, q)) => {
                let (t0, t1) = (inside[0], *inside.last().unwrap());
                // One sample step of slack.
                let len = (b - a).length();
                assert!((p - (a + (b - a) * t0)).length() <= 1.5 * len / n as f64, "{a} {b}");
                assert!((q - (a + (b - a) * t1)).length() <= 1.5 * len / n as f64, "{a} {b}");
            }
        }
    }
}

#[test]
fn boundary_segments_and_inside_distance() {
    let square = [
        DVec2::new(0.0, 0.0),
        DVec2::new(1.0, 0.0),
        DVec2::new(1.0, 1.0),
        DVec2::new(0.0, 1.0),
    ];
    assert!(on_boundary(DVec2::new(0.2, 1e-7), DVec2::new(0.8, 0.0), &square, 1e-6));
    assert!(!on_boundary(DVec2::new(0.2, 0.0), DVec2::new(0.8, 0.1), &square, 1e-6));
    assert!((inside_distance(DVec2::new(0.3, 0.4), &square) - 0.3).abs() < 1e-12);
    assert!((inside_distance(DVec2::new(1.2, 0.5), &square) + 0.2).abs() < 1e-12);
}

#[test]
fn projection_from_a_point_is_the_similar_triangle_shadow() {
    let f = floor_frame();
    let light = Vec3::new(0.1, 2.0, -0.2);
    // A square at height 0.5; each corner's shadow lies where the ray from the light through
    // it meets y = 0: light + (c − light)·2/(2 − 0.5).
    let square = [
        Vec3::new(-0.2, 0.5, -0.2),
        Vec3::new(0.2, 0.5, -0.2),
        Vec3::new(0.2, 0.5, 0.2),
        Vec3::new(-0.2, 0.5, 0.2),
    ];
    let mut out = Vec::new();
    project_from_point(light, &square, &f, &mut out);
    assert_eq!(out.len(), 4);
    for (c, s) in square.iter().zip(&out) {
        let expected = light + (*c - light) * (2.0 / 1.5);
        assert!((expected - *s).length() < 1e-5, "{expected} vs {s}");
    }
    // Above the light: nothing between, no shadow.
    let high = square.map(|p| p + Vec3::Y * 2.0);
    project_from_point(light, &high, &f, &mut out);
    assert!(out.is_empty());
    // Straddling the light's height: only the part below is projected (finitely).
    let tilted = [
        Vec3::new(-0.2, 1.0, 0.5),
        Vec3::new(0.2, 1.0, 0.5),
        Vec3::new(0.2, 3.0, 0.5),
        Vec3::new(-0.2, 3.0, 0.5),
    ];
    project_from_point(light, &tilted, &f, &mut out);
    assert!(!out.is_empty() && out.iter().all(|p| p.is_finite() && p.y.abs() < 1e-4));
}

fn twice_area(points: &[DVec2], f: [usize; 3]) -> f64 {
    let (a, b, c) = (points[f[0]], points[f[1]], points[f[2]]);
    (b - a).x * (c - a).y - (b - a).y * (c - a).x
}

/// Brute force: no corner of any triangle lies within `relative`·|edge| of the interior of an
/// edge of a triangle it is not a corner of.
fn no_corner_on_foreign_edge(points: &[DVec2], faces: &[[usize; 3]], relative: f64) -> bool {
    faces.iter().all(|f| {
        (0..3).all(|k| {
            let (a, b) = (points[f[k]], points[f[(k + 1) % 3]]);
            let e = b - a;
            (0..points.len()).filter(|v| !f.contains(v)).all(|v| {
                let p = points[v];
                let t = (p - a).dot(e) / e.length_squared();
                let off = (a + e * t).distance(p);
                t <= 0.0 || t >= 1.0 || off > relative * e.length() || faces.iter().all(|g| !g.contains(&v))
            })
        })
    })
}

#[test]
fn sliver_is_flipped_into_two_sound_triangles() {
    // The unit square; E lies 1e-9 m beside the diagonal A–C, making the cap A, C, E.
    let points = [
        DVec2::new(0.0, 0.0),
        DVec2::new(1.0, 0.0),
        DVec2::new(1.0, 1.0),
        DVec2::new(0.0, 1.0),
        DVec2::new(0.5, 0.5 + 1e-9),
    ];
    let mut faces = vec![[0, 1, 2], [0, 2, 4], [0, 4, 3], [4, 2, 3]];
    assert!(faces.iter().all(|f| twice_area(&points, *f) > 0.0));
    assert!(!no_corner_on_foreign_edge(&points, &faces, 1e-4));
    remove_slivers(&points, &mut faces, 1e-4, 0.0);
    assert_eq!(faces.len(), 4);
    assert!(faces.iter().all(|f| twice_area(&points, *f) > 1e-3));
    let total: f64 = faces.iter().map(|f| 0.5 * twice_area(&points, *f)).sum();
    assert!((total - 1.0).abs() < 1e-12);
    assert!(no_corner_on_foreign_edge(&points, &faces, 1e-4));
}

#[test]
fn short_edge_collapses_into_a_sound_triangulation() {
    // The unit square around a centre split into E and F, 1e-7 m apart.
    let points = [
        DVec2::new(0.0, 0.0),
        DVec2::new(1.0, 0.0),
        DVec2::new(1.0, 1.0),
        DVec2::new(0.0, 1.0),
        DVec2::new(0.5, 0.5),
        DVec2::new(0.5 + 1e-7, 0.5),
    ];
    let mut faces = vec![[0, 1, 5], [1, 2, 5], [2, 4, 5], [2, 3, 4], [3, 0, 4], [0, 5, 4]];
    assert!(faces.iter().all(|f| twice_area(&points, *f) > 0.0));
    collapse_short_edges(&points, &mut faces, 1e-3);
    // F (the later point) merges into E: the square's four triangles around E remain.
    assert_eq!(faces.len(), 4);
    assert!(
        faces
            .iter()
            .all(|f| !f.contains(&5) && f.contains(&4) && twice_area(&points, *f) > 0.0)
    );
    let total: f64 = faces.iter().map(|f| 0.5 * twice_area(&points, *f)).sum();
    assert!((total - 1.0).abs() < 1e-12);
}

#[test]
fn steiner_points_keep_clear_of_lines_and_fill_the_polygon() {
    let square = [
        DVec2::new(0.0, 0.0),
        DVec2::new(1.0, 0.0),
        DVec2::new(1.0, 1.0),
        DVec2::new(0.0, 1.0),
    ];
    let lines = [(DVec2::new(0.0, 0.37), DVec2::new(1.0, 0.52))];
    let (spacing, clearance) = (0.1, 0.03);
    let points = steiner_points(&square, &lines, spacing, clearance);
    assert_eq!(points.len(), 2);
    // Along the 1.01 m line: 10 interior points, none near another line (there is none).
    assert_eq!(points[0].len(), 10);
    for p in &points[1] {
        assert!(inside_distance(*p, &square) > clearance);
        assert!(segment_distance(*p, lines[0].0, lines[0].1) >= clearance);
    }
    // A triangular lattice of spacing s has 2/(√3 s²) points per m²; the clear band and the
    // border take some: between half and all of that.
    let density = 2.0 / (3f64.sqrt() * spacing * spacing);
    assert!(points[1].len() as f64 > 0.5 * density && (points[1].len() as f64) < density);
}

// ------------------------------------------------------------------------------------------
// Scenes
// ------------------------------------------------------------------------------------------

const LIGHT: [f32; 3] = [0.13, 1.5, 0.07];
const POWER: f32 = 40.0;
/// The occluder: a 0.4 m square at y = 0.5 centred at (0.05, −0.03), facing the floor.
const OCC_CENTRE: [f32; 2] = [0.05, -0.03];
const OCC_HALF: f32 = 0.2;
const OCC_Y: f32 = 0.5;
const FLOOR_RHO: f32 = 0.5;

/// A 2 m floor (ρ = 0.5) under a black square occluder and a point light: nothing
/// interreflects, so the floor's exact radiosity is ρ·I·cosθ/r² where the light is seen, else 0.
fn shadow_scene() -> SceneDescription {
    let occluder = testing::object(
        "occluder",
        "black",
        Shape::Quad {
            corner: [OCC_CENTRE[0] - OCC_HALF, OCC_Y, OCC_CENTRE[1] - OCC_HALF],
            edge_u: [2.0 * OCC_HALF, 0.0, 0.0],
            edge_v: [0.0, 0.0, 2.0 * OCC_HALF],
        },
    );
    testing::floor_scene(
        MaterialDesc::diffuse("floor", [FLOOR_RHO; 3], [0.0; 3]),
        1.0,
        vec![MaterialDesc::diffuse("black", [0.0; 3], [0.0; 3])],
        vec![occluder],
        vec![testing::point_light(LIGHT, [POWER; 3])],
    )
}

/// The exact floor radiosity at `x` (y = 0), computed independently of the mesher: shadowed
/// iff the segment to the light crosses the occluder square.
fn exact_radiosity(x: Vec3) -> f32 {
    let l = Vec3::from(LIGHT);
    let at = x + (l - x) * (OCC_Y / l.y);
    if (at.x - OCC_CENTRE[0]).abs() < OCC_HALF && (at.z - OCC_CENTRE[1]).abs() < OCC_HALF {
        return 0.0;
    }
    let d = l - x;
    let r2 = d.length_squared();
    let intensity = POWER / (4.0 * std::f32::consts::PI);
    FLOOR_RHO * intensity * (d.y / r2.sqrt()) / r2
}

/// The shadow outline: the occluder's corners projected from the light onto y = 0.
fn shadow_outline() -> [Vec3; 4] {
    let l = Vec3::from(LIGHT);
    let s = l.y / (l.y - OCC_Y);
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].map(|(dx, dz)| {
        let c = Vec3::new(OCC_CENTRE[0] + dx * OCC_HALF, OCC_Y, OCC_CENTRE[1] + dz * OCC_HALF);
        l + (c - l) * s
    })
}

fn floor_of(scene: &crate::prepared::PreparedScene) -> SurfaceId {
    SurfaceId(scene.surfaces.iter().position(|s| s.object == "floor").unwrap() as u32)
}

fn with_meshing(mut desc: SceneDescription, meshing: Meshing, element_size: f32, patch_size: f32) -> SceneDescription {
    desc.settings.meshing = meshing;
    desc.settings.element_size = element_size;
    desc.settings.patch_size = patch_size;
    desc.settings.min_element_size = 0.005;
    desc
}

fn solve(desc: &SceneDescription) -> (crate::prepared::PreparedScene, Mesh, crate::solve::Solution) {
    let scene = testing::prepare(desc);
    let s = testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-4);
    let (mesh, solution, _) = crate::pipeline::mesh_and_solve(
        &scene,
        &crate::pipeline::mesh_settings(&desc.settings),
        &s,
        &crate::solve::Silent,
    )
    .unwrap();
    mesh.validate().unwrap();
    (scene, mesh, solution)
}

/// Distance from `p` to segment `a`–`b`, m.
fn segment_distance3(p: Vec3, a: Vec3, b: Vec3) -> f32 {
    let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
    (a + (b - a) * t - p).length()
}

/// Total length of the distinct element edges of `surface` lying on segment `a`–`b`.
fn covered_length(mesh: &Mesh, surface: SurfaceId, a: Vec3, b: Vec3, tolerance: f32) -> f32 {
    let mut seen = HashSet::new();
    let mut total = 0.0;
    for e in mesh.elements.iter().filter(|e| e.surface == surface) {
        let c = e.corner_ids();
        for k in 0..c.len() {
            let (u, v) = (c[k], c[(k + 1) % c.len()]);
            if !seen.insert((u.0.min(v.0), u.0.max(v.0))) {
                continue;
            }
            let (p, q) = (mesh.vertices[u.0 as usize], mesh.vertices[v.0 as usize]);
            if segment_distance3(p, a, b) <= tolerance && segment_distance3(q, a, b) <= tolerance {
                total += (q - p).length();
            }
        }
    }
    total
}

/// Points of an element for averaging a field over it: centroids of a regular split of its
/// triangles (fan from corner 0) into m² similar triangles, each with its area.
fn element_samples(mesh: &Mesh, e: &Element, m: usize) -> Vec<(Vec3, f32)> {
    let poly = mesh.element_polygon(e);
    let c = poly.as_slice();
    let mut out = Vec::new();
    for t in 1..c.len() - 1 {
        let (a, b, d) = (c[0], c[t], c[t + 1]);
        let at = |i: usize, j: usize| a + (b - a) * (i as f32 / m as f32) + (d - a) * (j as f32 / m as f32);
        for j in 0..m {
            for i in 0..m - j {
                let tri = [at(i, j), at(i + 1, j), at(i, j + 1)];
                out.push((geometry::centroid(&tri), geometry::area(&tri)));
                if i + j + 1 < m {
                    let tri = [at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
                    out.push((geometry::centroid(&tri), geometry::area(&tri)));
                }
            }
        }
    }
    out
}

/// Σ A·|B − exact mean| / Σ A·exact mean over the floor elements whose centroid lies within
/// `margin` of the shadow's bounding box: the solution's error around the shadow.
fn shadow_region_error(mesh: &Mesh, solution: &crate::solve::Solution, floor: SurfaceId, margin: f32) -> f32 {
    let outline = shadow_outline();
    let (lo, hi) = outline
        .iter()
        .fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(l, h), p| {
            (l.min(*p), h.max(*p))
        });
    let (mut err, mut total) = (0.0f64, 0.0f64);
    for (i, e) in mesh.elements.iter().enumerate() {
        let c = e.center;
        if e.surface != floor
            || c.x < lo.x - margin
            || c.x > hi.x + margin
            || c.z < lo.z - margin
            || c.z > hi.z + margin
        {
            continue;
        }
        let samples = element_samples(mesh, e, 8);
        let area: f32 = samples.iter().map(|s| s.1).sum();
        let exact = samples.iter().map(|(p, a)| exact_radiosity(*p) * a).sum::<f32>() / area;
        err += (e.area * (solution.radiosity[i].x - exact).abs()) as f64;
        total += (e.area * exact) as f64;
    }
    (err / total) as f32
}

// ------------------------------------------------------------------------------------------
// Meshes
// ------------------------------------------------------------------------------------------

#[test]
fn point_light_shadow_outline_is_made_of_mesh_edges() {
    let desc = with_meshing(shadow_scene(), Meshing::Discontinuity, 0.1, 0.5);
    let scene = testing::prepare(&desc);
    let (mesh, stats) = mesh(&scene, &pipeline_settings(&desc)).unwrap();
    mesh.validate().unwrap();
    assert!(stats.shadow >= 4, "{stats:?}");
    let floor = floor_of(&scene);
    let outline = shadow_outline();
    // Vertices come from f64 plane coordinates rounded to f32 (~1e-7 m at 1 m) after an f32
    // projection (a few 1e-7 m): 1e-5 m is far above that and far below the 0.1 m elements.
    let tolerance = 1e-5;
    for k in 0..4 {
        let (a, b) = (outline[k], outline[(k + 1) % 4]);
        let covered = covered_length(&mesh, floor, a, b, tolerance);
        assert!(
            (covered - (b - a).length()).abs() < 1e-3 * (b - a).length(),
            "edge {k}: {covered} of {}",
            (b - a).length()
        );
        // The uniform lattice, for contrast, does not follow the outline.
        let uniform = testing::mesh(&scene, 0.1, 0.5);
        assert!(covered_length(&uniform, floor, a, b, tolerance) < 0.5 * (b - a).length());
    }
}

fn pipeline_settings(desc: &crate::scene::SceneDescription) -> DiscontinuitySettings {
    crate::pipeline::mesh_settings(&desc.settings).discontinuity
}

#[test]
fn discontinuity_meshing_beats_uniform_in_the_shadow_at_equal_element_count() {
    let (scene, mesh, solution) = solve(&with_meshing(shadow_scene(), Meshing::Discontinuity, 0.1, 0.5));
    let floor_id = floor_of(&scene);
    let n_disc = mesh.elements.iter().filter(|e| e.surface == floor_id).count();
    // A uniform n × n floor with n² within 10 % of the discontinuity mesh's count (the 1e-4
    // keeps ceil(2 m / size) at n despite rounding).
    let n = (n_disc as f32).sqrt().round();
    let size = 2.0 / n * (1.0 + 1e-4);
    let (uscene, umesh, usolution) = solve(&with_meshing(shadow_scene(), Meshing::Uniform, size, size));
    let ufloor = floor_of(&uscene);
    let n_uniform = umesh.elements.iter().filter(|e| e.surface == ufloor).count();
    assert!(
        (n_uniform as f32 - n_disc as f32).abs() <= 0.1 * n_disc as f32,
        "{n_uniform} vs {n_disc}"
    );
    let disc_error = shadow_region_error(&mesh, &solution, floor_id, 0.15);
    let uniform_error = shadow_region_error(&umesh, &usolution, ufloor, 0.15);
    eprintln!(
        "shadow region error: discontinuity {disc_error:.4} ({n_disc} elements), uniform {uniform_error:.4} ({n_uniform})"
    );
    // Elements that straddle the outline carry errors of order one; without them what is left
    // is the smooth variation of I cosθ/r² over an element sampled at its centre.
    assert!(disc_error < 0.5 * uniform_error, "{disc_error} vs {uniform_error}");
}

/// Fraction of an element's area inside the axis-aligned footprint `[x0, x1] × [z0, z1]`.
fn inside_fraction(mesh: &Mesh, e: &Element, (x0, x1, z0, z1): (f32, f32, f32, f32)) -> f32 {
    let mut poly = mesh.element_polygon(e).as_slice().to_vec();
    let mut out = Vec::new();
    for (origin, n) in [
        (Vec3::new(x0, 0.0, 0.0), Vec3::X),
        (Vec3::new(x1, 0.0, 0.0), -Vec3::X),
        (Vec3::new(0.0, 0.0, z0), Vec3::Z),
        (Vec3::new(0.0, 0.0, z1), -Vec3::Z),
    ] {
        geometry::clip_to_half_space(&poly, origin, n, &mut out);
        std::mem::swap(&mut poly, &mut out);
        if poly.len() < 3 {
            return 0.0;
        }
    }
    geometry::area(&poly) / e.area
}

const BOX: (f32, f32, f32, f32) = (-0.17, 0.13, -0.08, 0.19);

fn box_scene() -> SceneDescription {
    let block = testing::object(
        "block",
        "grey",
        Shape::Box {
            min: [BOX.0, 0.0, BOX.2],
            max: [BOX.1, 0.25, BOX.3],
            inside: false,
            faces: BoxFaces::default(),
        },
    );
    testing::floor_scene(
        MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]),
        0.5,
        vec![MaterialDesc::diffuse("grey", [0.5; 3], [0.0; 3])],
        vec![block],
        vec![testing::point_light([0.31, 0.9, 0.23], [20.0; 3])],
    )
}

#[test]
fn box_footprint_is_not_straddled_and_is_culled() {
    let (scene, mesh, solution) = solve(&with_meshing(box_scene(), Meshing::Discontinuity, 0.1, 0.25));
    let floor = floor_of(&scene);
    let lit: Vec<f32> = mesh
        .elements
        .iter()
        .enumerate()
        .filter(|(_, e)| e.surface == floor)
        .map(|(i, _)| solution.radiosity[i].x)
        .collect();
    let mean_lit = lit.iter().sum::<f32>() / lit.len() as f32;
    let mut under = 0;
    for (i, e) in mesh.elements.iter().enumerate().filter(|(_, e)| e.surface == floor) {
        let f = inside_fraction(&mesh, e, BOX);
        // Vertices lie within ~1e-6 m of the footprint lines, so a sliver of at most
        // perimeter × 1e-6 m can fall on the wrong side: far below 1e-3 of any element.
        assert!(
            !(1e-3..=1.0 - 1e-3).contains(&f),
            "element {i} straddles the footprint ({f})"
        );
        if f > 0.5 {
            under += 1;
            // No path reaches the floor under a closed box: the shadow ray hits the box, its
            // faces show the floor their backs, and the coplanar bottom has a zero factor. So
            // the value is exactly zero; 1e-6 of the lit mean only allows for rounding.
            assert!(
                solution.radiosity[i].x <= 1e-6 * mean_lit,
                "element {i} under the box: {}",
                solution.radiosity[i].x
            );
        }
    }
    // The floor under the box is culled (mesh::hidden): the kept floor is the floor less the
    // footprint exactly, since no element straddles it.
    assert_eq!(under, 0, "{under} elements left under the box");
    let kept: f32 = mesh
        .elements
        .iter()
        .filter(|e| e.surface == floor)
        .map(|e| e.area)
        .sum();
    let footprint = (BOX.1 - BOX.0) * (BOX.3 - BOX.2);
    // f32 sums of a few hundred areas of about 1e-2 m².
    assert!((kept - (1.0 - footprint)).abs() < 1e-4, "{kept} m² of floor kept");
    // The uniform lattice, for contrast, straddles the footprint.
    let uniform = testing::mesh(&scene, 0.1, 0.25);
    assert!(
        uniform
            .elements
            .iter()
            .filter(|e| e.surface == floor)
            .any(|e| (0.01..0.99).contains(&inside_fraction(&uniform, e, BOX)))
    );
}

const WALL_X: f32 = 0.07;

fn wall_scene() -> SceneDescription {
    let wall = testing::object(
        "wall",
        "grey",
        Shape::Quad {
            corner: [WALL_X, -0.2, -0.6],
            edge_u: [0.0, 0.0, 1.2],
            edge_v: [0.0, 0.8, 0.0],
        },
    );
    testing::floor_scene(
        MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]),
        0.5,
        vec![MaterialDesc::diffuse("grey", [0.5; 3], [0.0; 3])],
        vec![wall],
        vec![testing::point_light([-0.3, 0.5, 0.05], [20.0; 3])],
    )
}

/// Floor area on the far side of the wall (x > WALL_X) that elements with direct light cover, m².
fn leaked_area(mesh: &Mesh, solution: &crate::solve::Solution, floor: SurfaceId) -> f32 {
    mesh.elements
        .iter()
        .enumerate()
        .filter(|(i, e)| e.surface == floor && solution.direct_irradiance[*i].x > 0.0)
        .map(|(_, e)| {
            let mut out = Vec::new();
            geometry::clip_to_half_space(mesh.element_polygon(e).as_slice(), Vec3::X * WALL_X, Vec3::X, &mut out);
            if out.len() < 3 { 0.0 } else { geometry::area(&out) }
        })
        .sum()
}

#[test]
fn wall_through_the_floor_lets_no_light_under_it() {
    let (scene, mesh, solution) = solve(&with_meshing(wall_scene(), Meshing::Discontinuity, 0.1, 0.25));
    let floor = floor_of(&scene);
    let dark: Vec<usize> = (0..mesh.elements.len())
        .filter(|&i| mesh.elements[i].surface == floor && mesh.elements[i].center.x > WALL_X)
        .collect();
    assert!(dark.len() >= 10);
    for &i in &dark {
        // Sharp shadow ray from the centre: zero, exactly, if the centre is behind the wall.
        assert_eq!(solution.direct_irradiance[i], Rgb::ZERO, "element {i}");
        // And no element reaches across the wall line (1e-5 m: f32 rounding of the vertices).
        for v in mesh.elements[i].corner_ids() {
            assert!(
                mesh.vertices[v.0 as usize].x > WALL_X - 1e-5,
                "element {i} straddles the wall"
            );
        }
    }
    // Lit elements cover no floor behind the wall beyond rounding slivers (perimeter × 1e-6 m).
    let leak = leaked_area(&mesh, &solution, floor);
    assert!(leak < 1e-5, "{leak} m² lit behind the wall");
    // Uniform meshing, for contrast, leaks: its lattice does not meet x = 0.07.
    let (uscene, umesh, usolution) = solve(&with_meshing(wall_scene(), Meshing::Uniform, 0.1, 0.25));
    assert!(leaked_area(&umesh, &usolution, floor_of(&uscene)) > 1e-3);
}

/// At every point of every edge shared by two elements of a surface, both interpolate alike.
fn assert_gouraud_continuous(mesh: &Mesh) {
    let values: Vec<Rgb> = mesh
        .elements
        .iter()
        .enumerate()
        .map(|(i, e)| Rgb::splat(e.center.x * 3.0 + e.center.z + (i % 7) as f32))
        .collect();
    let display = DisplayMesh::from_values(mesh, values);
    let by_edge = testing::elements_by_edge(mesh);
    let mut checked = 0;
    for ((a, b), elements) in &by_edge {
        if elements.len() != 2 {
            continue;
        }
        let (pa, pb) = (mesh.vertices[*a as usize], mesh.vertices[*b as usize]);
        for t in [0.25f32, 0.5, 0.75] {
            let p = pa.lerp(pb, t);
            let (x, y) = (display.interpolate(elements[0], p), display.interpolate(elements[1], p));
            // Both are the same linear blend of two vertex values (~1–10). A wrong vertex would
            // differ by the `i % 7` term (order 1); f32 rounding in the inverse bilinear map of
            // quads and the barycentrics of thin triangles (slivers of 1e-6 m² beside the
            // blocks' feet, measured 1.2e-3) stays below 5e-3 of the value.
            assert!(
                (x - y).length() < 5e-3 * x.length().max(1.0),
                "elements {elements:?} differ at {p}: {x} vs {y}"
            );
            checked += 1;
        }
    }
    assert!(checked > 300, "{checked}");
}

#[test]
fn discontinuity_mesh_and_its_refinement_validate_and_interpolate_continuously() {
    let desc = with_meshing(shadow_scene(), Meshing::Discontinuity, 0.1, 0.5);
    let scene = testing::prepare(&desc);
    let (start, _) = mesh(&scene, &pipeline_settings(&desc)).unwrap();
    start.validate().unwrap();
    assert_gouraud_continuous(&start);
    // Every floor triangle in exactly one lattice patch: the patches' elements cover them.
    let mut desc = with_meshing(shadow_scene(), Meshing::DiscontinuityAdaptive, 0.1, 0.5);
    desc.settings.adaptive_threshold = 0.05;
    desc.settings.adaptive_absolute = 0.01;
    let (_, refined, _) = solve(&desc);
    assert!(refined.elements.iter().any(|e| e.level > 0), "nothing was refined");
    assert!(refined.elements.len() > start.elements.len());
    // `validate` includes the brute-force T-vertex check; hanging midpoints appear.
    refined.validate().unwrap();
    assert!((0..refined.elements.len()).any(|e| refined.has_hanging(e)));
    assert_gouraud_continuous(&refined);
}

#[test]
fn cornell_box_discontinuity_mesh_validates_with_contacts_and_shadows() {
    let mut desc = crate::scene::builtin::builtin("cornell-box").unwrap();
    desc.settings.element_size = 0.05;
    let scene = testing::prepare(&desc);
    let (mesh, stats) = mesh(&scene, &pipeline_settings(&desc)).unwrap();
    mesh.validate().unwrap();
    let surface_area: f32 = scene.surfaces.iter().map(|s| s.area).sum();
    let element_area: f32 = mesh.elements.iter().map(|e| e.area).sum();
    assert!((surface_area - element_area).abs() < 1e-3 * surface_area);
    // Each block stands on the floor on four side faces: at least 8 contact lines; the area
    // light casts shadows from each of its 4 corners.
    assert!(stats.contact >= 8 && stats.shadow >= 16, "{stats:?}");
    let floor = floor_of(&scene);
    let floor_segments = discontinuities(&scene, floor, &pipeline_settings(&desc));
    assert!(
        floor_segments
            .iter()
            .filter(|d| d.kind == DiscontinuityKind::Contact)
            .count()
            >= 8
    );
}

#[test]
fn builtin_scenes_mesh_validly_at_several_sizes_without_exploding() {
    for name in ["cornell-box", "mug-in-a-box"] {
        for size in [0.1f32, 0.05, 0.03] {
            let mut desc = crate::scene::builtin::builtin(name).unwrap();
            desc.settings.element_size = size;
            let scene = testing::prepare(&desc);
            let (mesh, stats) = mesh(&scene, &pipeline_settings(&desc)).unwrap();
            mesh.validate().unwrap_or_else(|e| panic!("{name} at {size} m: {e}"));
            assert!(stats.contact > 0 && stats.shadow > 0, "{name}: {stats:?}");
            // Steiner points are spaced for triangles of the uniform element's area; the
            // discontinuities add elements along them, but not more than the uniform count again
            // (plus the small surfaces' few, whose lattice is a single element).
            let uniform = testing::mesh(&scene, size, desc.settings.patch_size);
            assert!(
                mesh.elements.len() < 2 * uniform.elements.len() + 8 * scene.surfaces.len(),
                "{name} at {size} m: {} vs uniform {}",
                mesh.elements.len(),
                uniform.elements.len()
            );
        }
    }
}

#[test]
fn contact_lines_have_their_own_vertices_on_each_side_even_after_refinement() {
    for meshing in [Meshing::Discontinuity, Meshing::DiscontinuityAdaptive] {
        let mut desc = with_meshing(box_scene(), meshing, 0.1, 0.25);
        desc.settings.adaptive_threshold = 0.05;
        desc.settings.adaptive_absolute = 0.01;
        let (scene, mesh, solution) = solve(&desc);
        let floor = floor_of(&scene);
        if meshing == Meshing::DiscontinuityAdaptive {
            assert!(mesh.elements.iter().any(|e| e.level > 0), "nothing was refined");
        }
        // `solve` validated the mesh (no T-vertices, areas, adjacency). Now: no floor vertex
        // is shared by an element under the box and one outside it…
        let mut side: std::collections::HashMap<u32, bool> = std::collections::HashMap::new();
        for i in 0..mesh.elements.len() {
            let e = &mesh.elements[i];
            if e.surface != floor {
                continue;
            }
            let under = inside_fraction(&mesh, e, BOX) > 0.5;
            for v in mesh.outline(i) {
                let previous = *side.entry(v.0).or_insert(under);
                assert_eq!(
                    previous, under,
                    "vertex {} shared across the footprint ({meshing})",
                    v.0
                );
            }
        }
        // …so Gouraud values under the box are exactly zero (no lit element contributes) and
        // those of the lit floor along the footprint are not pulled toward zero.
        let values: Vec<Rgb> = (0..mesh.elements.len())
            .map(|e| solution.display_radiosity(&mesh, e, false))
            .collect();
        let vertex = mesh.vertex_average(&values);
        for (v, under) in &side {
            if *under {
                assert_eq!(vertex[*v as usize], Rgb::ZERO, "vertex {v} under the box ({meshing})");
            } else {
                assert!(
                    vertex[*v as usize].x > 0.0,
                    "vertex {v} outside the box is dark ({meshing})"
                );
            }
        }
    }
}

#[test]
fn cornell_box_discontinuity_adaptive_mesh_validates() {
    let mut desc = with_meshing(
        crate::scene::builtin::builtin("cornell-box").unwrap(),
        Meshing::DiscontinuityAdaptive,
        0.1,
        0.14,
    );
    desc.settings.max_subdivisions = 2;
    // `solve` validates: the seams at the blocks' feet and the splits beside them included.
    let (_, mesh, _) = solve(&desc);
    assert!(mesh.elements.iter().any(|e| e.level > 0));
    assert_gouraud_continuous(&mesh);
}
