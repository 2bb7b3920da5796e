use glam::Vec3;

use super::*;
use crate::enums::{FormFactorMethod, Meshing, Shading, Solver};
use crate::mesh::quadratic::QuadraticNodes;
use crate::scene::{BoxFaces, MaterialDesc, SceneDescription, Shape};
use crate::testing;

const LIGHT: [f32; 3] = [0.31, 0.8, 0.23];
const POWER: f32 = 20.0;
const RHO: f32 = 0.5;

fn solve(desc: &SceneDescription, element_size: f32, patch_size: f32) -> (PreparedScene, Mesh, Solution) {
    let scene = testing::prepare(desc);
    let mesh = testing::mesh(&scene, element_size, patch_size);
    let s = testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-5);
    let solution = crate::solve::solve(&scene, &mesh, &s, &crate::solve::Silent).unwrap();
    (scene, mesh, solution)
}

/// ρ·I·cosθ/r² on the floor (y = 0) under the light, with I = Φ/4π: computed from the scene's
/// numbers, not from the code under test.
fn closed_form(x: Vec3) -> f32 {
    let d = Vec3::from(LIGHT) - x;
    let r2 = d.length_squared();
    RHO * POWER / (4.0 * std::f32::consts::PI) * (d.y / r2.sqrt()) / r2
}

fn floor_of(scene: &PreparedScene) -> crate::prepared::SurfaceId {
    crate::prepared::SurfaceId(scene.surfaces.iter().position(|s| s.object == "floor").unwrap() as u32)
}

/// Relative error of per-vertex values against the closed form, split into vertices on the
/// floor's border and inside it: (max border, max interior).
fn floor_errors(mesh: &Mesh, values: &[Rgb], half: f32) -> (f32, f32) {
    let (mut border, mut interior) = (0.0f32, 0.0f32);
    for (v, p) in mesh.vertices.iter().enumerate() {
        let exact = closed_form(*p);
        let err = (values[v].x - exact).abs() / exact;
        if p.x.abs().max(p.z.abs()) > half - 1e-4 {
            border = border.max(err);
        } else {
            interior = interior.max(err);
        }
    }
    (border, interior)
}

/// The floor of half-width `half` m lit by the point lamp alone.
fn lamp_over_floor(half: f32) -> SceneDescription {
    testing::floor_scene(
        MaterialDesc::diffuse("floor", [RHO; 3], [0.0; 3]),
        half,
        vec![],
        vec![],
        vec![testing::point_light(LIGHT, [POWER; 3])],
    )
}

#[test]
fn point_light_over_a_plane_gathers_the_closed_form_at_every_vertex_including_borders() {
    let half = 1.0;
    let desc = lamp_over_floor(half);
    let (scene, mesh, solution) = solve(&desc, 0.1, 0.5);
    let gathered = gather(&scene, &mesh, &solution, &VertexGatherSettings::default());
    gathered.validate(&mesh).unwrap();
    let (border, interior) = floor_errors(&mesh, &gathered.radiosity, half);
    // The only deviations are the gathering point's inset (1e-3 of ~0.07 m, so r changes by
    // < 1e-4 relative, E ∝ r⁻³ by < 3e-4) and f32 rounding.
    assert!(
        border < 1e-3 && interior < 1e-3,
        "gathered: border {border}, interior {interior}"
    );
    let values: Vec<Rgb> = (0..mesh.elements.len())
        .map(|e| solution.display_radiosity(&mesh, e, false))
        .collect();
    let (avg_border, _) = floor_errors(&mesh, &mesh.vertex_average(&values), half);
    // Averaging takes a border vertex's value from element centres 0.035–0.05 m inward, where
    // E ∝ cosθ/r² differs by a few per cent at this light distance: measurably worse.
    assert!(
        avg_border > 0.01 && avg_border > 10.0 * border,
        "averaging border error {avg_border}"
    );
}

#[test]
fn exports_bake_the_gathered_values_when_given() {
    let half = 1.0;
    let desc = lamp_over_floor(half);
    let (scene, mesh, solution) = solve(&desc, 0.2, 0.5);
    let gathered = gather(&scene, &mesh, &solution, &VertexGatherSettings::default());
    let values = display_values(&mesh, &solution, &gathered, false);
    let settings = crate::export::BakeSettings {
        ambient: false,
        ..Default::default()
    };
    let baked = crate::export::BakedMesh::with_vertex_values(&mesh, &solution, &settings, Some(&values));
    let averaged = crate::export::BakedMesh::new(&mesh, &solution, &settings);
    let worst = |b: &crate::export::BakedMesh| {
        b.positions
            .iter()
            .zip(&b.radiosity)
            .map(|(p, r)| {
                let exact = closed_form(Vec3::from(*p));
                (r.x - exact).abs() / exact
            })
            .fold(0.0f32, f32::max)
    };
    // As in the display test: the gathered values are the closed form to 1e-3; averaged ones
    // are off by per cent at the border.
    assert!(worst(&baked) < 1e-3, "baked gathered: {}", worst(&baked));
    assert!(worst(&averaged) > 0.01, "baked averaged: {}", worst(&averaged));
}

#[test]
fn furnace_box_vertices_gather_the_analytic_radiosity() {
    let (rho, emission) = (0.5, 1.0);
    let (scene, mesh, solution) = solve(&testing::furnace_box(1.0, rho, emission), 0.25, 0.5);
    let gathered = gather(&scene, &mesh, &solution, &VertexGatherSettings::default());
    gathered.validate(&mesh).unwrap();
    let exact = emission / (1.0 - rho);
    for (v, b) in gathered.radiosity.iter().enumerate() {
        // B(v) = E + ρ Σ B_s F_s: the factors of a closed box sum to 1 exactly (analytic) and
        // nothing occludes; the solve stops at 1e-5 unshot, so 1e-3 covers f32 sums.
        assert!((b.x - exact).abs() < 1e-3 * exact, "vertex {v}: {} vs {exact}", b.x);
    }
}

const OCC_HALF: f32 = 0.2;
const OCC_Y: f32 = 0.4;

#[test]
fn vertices_in_an_occluders_shadow_get_no_direct_light() {
    // A black occluder: nothing interreflects, so a shadowed vertex's exact radiosity is 0.
    let occluder = testing::object(
        "occluder",
        "black",
        Shape::Quad {
            corner: [LIGHT[0] - OCC_HALF, OCC_Y, LIGHT[2] - OCC_HALF],
            edge_u: [2.0 * OCC_HALF, 0.0, 0.0],
            edge_v: [0.0, 0.0, 2.0 * OCC_HALF],
        },
    );
    let desc = testing::floor_scene(
        MaterialDesc::diffuse("floor", [RHO; 3], [0.0; 3]),
        1.0,
        vec![MaterialDesc::diffuse("black", [0.0; 3], [0.0; 3])],
        vec![occluder],
        vec![testing::point_light(LIGHT, [POWER; 3])],
    );
    let (scene, mesh, solution) = solve(&desc, 0.1, 0.5);
    let gathered = gather(&scene, &mesh, &solution, &VertexGatherSettings::default());
    let floor = floor_of(&scene);
    let l = Vec3::from(LIGHT);
    let (mut shadowed, mut lit) = (0, 0);
    for (v, p) in mesh.vertices.iter().enumerate() {
        if mesh.elements[mesh.elements_around(VertexId(v as u32))[0].0 as usize].surface != floor {
            continue;
        }
        // Where the segment to the light crosses the occluder's plane, with a 1 cm margin.
        let at = *p + (l - *p) * (OCC_Y / l.y);
        let m = (at.x - l.x).abs().max((at.z - l.z).abs());
        if m < OCC_HALF - 0.01 {
            assert_eq!(gathered.radiosity[v], Rgb::ZERO, "shadowed vertex {v} at {p}");
            shadowed += 1;
        } else if m > OCC_HALF + 0.01 {
            let exact = closed_form(*p);
            assert!((gathered.radiosity[v].x - exact).abs() < 1e-3 * exact, "lit vertex {v}");
            lit += 1;
        }
    }
    assert!(shadowed >= 9 && lit > 100, "{shadowed} shadowed, {lit} lit");
}

#[test]
fn each_side_of_a_contact_line_gathers_its_own_light() {
    // A box on the floor, discontinuity-meshed: the floor's vertices along the footprint are
    // those of the lit side only.
    let (x0, x1, z0, z1) = (-0.17, 0.13, -0.08, 0.19);
    let block = testing::object(
        "block",
        "grey",
        Shape::Box {
            min: [x0, 0.0, z0],
            max: [x1, 0.25, z1],
            inside: false,
            faces: BoxFaces::default(),
        },
    );
    let mut desc = testing::floor_scene(
        MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]),
        0.5,
        vec![MaterialDesc::diffuse("grey", [0.5; 3], [0.0; 3])],
        vec![block],
        vec![testing::point_light([0.31, 0.9, 0.23], [20.0; 3])],
    );
    desc.settings.meshing = Meshing::Discontinuity;
    desc.settings.element_size = 0.1;
    desc.settings.patch_size = 0.25;
    let scene = testing::prepare(&desc);
    let s = testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-4);
    let (mesh, solution, _) = crate::pipeline::mesh_and_solve(
        &scene,
        &crate::pipeline::mesh_settings(&desc.settings),
        &s,
        &crate::solve::Silent,
    )
    .unwrap();
    let gathered = gather(&scene, &mesh, &solution, &VertexGatherSettings::default());
    let floor = floor_of(&scene);
    // The floor under the box is culled (mesh::hidden), so the footprint's outline keeps only
    // the outside copies of its vertices: each gathers the room's light, none lies inside.
    let tol = 1e-5;
    let (mut on_line, mut inside) = (0, 0);
    for a in 0..mesh.vertices.len() {
        if gather_point(&mesh, VertexId(a as u32)).is_none_or(|g| g.surface != floor) {
            continue;
        }
        let p = mesh.vertices[a];
        let within = p.x > x0 - tol && p.x < x1 + tol && p.z > z0 - tol && p.z < z1 + tol;
        let strictly = p.x > x0 + tol && p.x < x1 - tol && p.z > z0 + tol && p.z < z1 - tol;
        if strictly {
            inside += 1;
        } else if within {
            assert!(
                gathered.radiosity[a].x > 0.0,
                "vertex {a} on the footprint's outline is dark"
            );
            on_line += 1;
        }
    }
    assert_eq!(inside, 0, "floor vertices left under the box");
    assert!(on_line >= 8, "only {on_line} vertices on the footprint's outline");
}

#[test]
fn patch_sources_far_away_agree_with_gathering_every_element() {
    // The brute-force twin: every source gathered element by element (near_factor = ∞).
    let (scene, mesh, solution) = solve(&testing::closed_room(0.6), 0.1, 0.25);
    let fast = gather(&scene, &mesh, &solution, &VertexGatherSettings::default());
    let brute = gather(
        &scene,
        &mesh,
        &solution,
        &VertexGatherSettings {
            near_factor: f32::INFINITY,
            ..Default::default()
        },
    );
    let mean = |v: &[Rgb]| v.iter().map(|b| b.x as f64).sum::<f64>() / v.len() as f64;
    let scale = mean(&brute.radiosity) as f32;
    for (v, (f, b)) in fast.radiosity.iter().zip(&brute.radiosity).enumerate() {
        // A patch ≥ 1 diameter away subtends a small solid angle over which the radiosity
        // of a closed diffuse room varies slowly; the difference is that variation times ρ and
        // the patch's share of the factor, plus shadow-ray noise of the two estimates (16
        // to 4 rays per element): a few per cent of the mean radiosity at most.
        assert!(
            (f.x - b.x).abs() < 0.05 * scale,
            "vertex {v}: {} vs brute force {}",
            f.x,
            b.x
        );
    }
    assert!(brute.rays > fast.rays);
}

#[test]
fn quadratic_elements_show_the_lamp_on_a_coarse_mesh_far_better_than_gouraud() {
    let half = 1.0;
    let desc = lamp_over_floor(half);
    let (scene, mesh, solution) = solve(&desc, 0.25, 0.5);
    let settings = VertexGatherSettings::default();
    let nodes = QuadraticNodes::new(&mesh);
    let gathered = gather_nodes(&scene, &mesh, &solution, &settings, &nodes);
    assert_eq!(gathered.radiosity.len(), nodes.len());
    // Every node, not only the vertices, gathers the closed form (same bound as the vertices).
    let node_error = nodes
        .positions
        .iter()
        .zip(&gathered.radiosity)
        .map(|(p, b)| (b.x - closed_form(*p)).abs() / closed_form(*p))
        .fold(0.0f32, f32::max);
    assert!(node_error < 1e-3, "node error {node_error}");
    let element_values: Vec<Rgb> = (0..mesh.elements.len())
        .map(|e| solution.display_radiosity(&mesh, e, false))
        .collect();
    let values = node_display_values(&mesh, &solution, &gathered, &nodes, false);
    let display = crate::render::DisplayMesh::with_quadratic(&mesh, element_values, nodes, values);
    // Mean relative error over a 50 × 50 grid of the floor, against ρ·I·cosθ/r².
    let error = |shading| {
        let (mut sum, k) = (0.0f64, 50);
        for i in 0..k {
            for j in 0..k {
                let p = Vec3::new(
                    -half + 2.0 * half * (i as f32 + 0.5) / k as f32,
                    0.0,
                    -half + 2.0 * half * (j as f32 + 0.5) / k as f32,
                );
                let hit = display.hit(p + Vec3::Y, -Vec3::Y, 2.0).unwrap();
                sum += ((display.value(&hit, shading).x - closed_form(p)).abs() / closed_form(p)) as f64;
            }
        }
        (sum / (k * k) as f64) as f32
    };
    let (gouraud, quadratic) = (error(Shading::Gouraud), error(Shading::Quadratic));
    // The lamp is 0.8 m up over 0.25 m elements: linear interpolation of cosθ/r² errs by a few
    // per cent (h²·f''/8); quadratic interpolation by the third-order term, an order less.
    assert!(gouraud > 0.005, "gouraud {gouraud}");
    assert!(quadratic < 0.2 * gouraud, "quadratic {quadratic} vs gouraud {gouraud}");
}
