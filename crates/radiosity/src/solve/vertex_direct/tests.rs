//! Direct light at vertices against the closed form of a point under a parallel rectangle, in
//! the open, in a shadow and under a surface lying on the floor.

use super::*;
use crate::scene::Shape;
use crate::testing;

/// Factor from a point to a parallel rectangle of sides a × b at height h with one corner
/// straight above it (Howell's catalogue, configuration B-3).
fn corner_rectangle(a: f32, b: f32, h: f32) -> f32 {
    let (x, y) = (a / h, b / h);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * std::f32::consts::PI)
}

/// The factor from a floor point (px, 0, pz) to the square light [x0, x1] × [z0, z1] at height
/// h, by adding and subtracting corner rectangles.
fn under_light(px: f32, pz: f32, (x0, x1, z0, z1): (f32, f32, f32, f32), h: f32) -> f32 {
    let part = |dx: f32, dz: f32| dx.signum() * dz.signum() * corner_rectangle(dx.abs(), dz.abs(), h);
    part(x1 - px, z1 - pz) - part(x0 - px, z1 - pz) - part(x1 - px, z0 - pz) + part(x0 - px, z0 - pz)
}

const LIGHT: (f32, f32, f32, f32) = (-0.25, 0.25, -0.25, 0.25);
const HEIGHT: f32 = 1.0;
const EXITANCE: f32 = 10.0;

/// A 2 m floor under a 0.5 m square light at 1 m (facing down), and `extra` objects.
fn floor_scene(mut extra: Vec<crate::scene::ObjectDesc>) -> PreparedScene {
    use crate::scene::MaterialDesc;
    extra.push(testing::object(
        "light",
        "light",
        Shape::Quad {
            corner: [LIGHT.0, HEIGHT, LIGHT.2],
            edge_u: [LIGHT.1 - LIGHT.0, 0.0, 0.0],
            edge_v: [0.0, 0.0, LIGHT.3 - LIGHT.2],
        },
    ));
    let desc = testing::floor_scene(
        MaterialDesc::diffuse("white", [0.5; 3], [0.0; 3]),
        1.0,
        vec![MaterialDesc::diffuse("light", [0.0; 3], [EXITANCE; 3])],
        extra,
        Vec::new(),
    );
    testing::prepare(&desc)
}

fn lit(scene: &PreparedScene) -> (Mesh, DirectLight) {
    let mesh = testing::mesh(scene, 0.1, 0.5);
    let direct = gather_direct(scene, &mesh, &VertexDirectSettings::default());
    direct.validate(&mesh).unwrap();
    (mesh, direct)
}

fn floor_vertices<'m>(mesh: &'m Mesh, scene: &'m PreparedScene) -> impl Iterator<Item = (usize, Vec3)> + 'm {
    (0..mesh.vertices.len()).filter_map(move |v| {
        let e = mesh.elements_around(VertexId(v as u32)).first()?;
        let e = &mesh.elements[e.0 as usize];
        (scene.material(e.surface).emission.max_element() == 0.0 && e.normal.y > 0.5).then_some((v, mesh.vertices[v]))
    })
}

#[test]
fn open_floor_vertices_get_the_closed_form_with_no_rays() {
    let scene = floor_scene(Vec::new());
    let (mesh, direct) = lit(&scene);
    let mut checked = 0;
    for (v, p) in floor_vertices(&mesh, &scene) {
        let want = EXITANCE * under_light(p.x, p.z, LIGHT, HEIGHT);
        // The gathering point sits 1e-3 of the way to the element centres (≤ 0.1 mm here); f32.
        let got = direct.vertices[v].x;
        assert!(
            (got - want).abs() <= 2e-3 * want + 1e-5,
            "vertex at {p}: {got} vs {want}"
        );
        checked += 1;
    }
    assert!(checked > 100);
    // Nothing stands between floor and light: every shaft is clear.
    assert_eq!(direct.rays, 0);
}

#[test]
fn a_blocker_darkens_the_vertices_below_it_and_no_others() {
    // A 0.3 m plate halfway up under the light's centre, facing down.
    let plate = testing::object(
        "plate",
        "white",
        Shape::Quad {
            corner: [-0.15, 0.5, -0.15],
            edge_u: [0.3, 0.0, 0.0],
            edge_v: [0.0, 0.0, 0.3],
        },
    );
    let scene = floor_scene(vec![plate]);
    let (mesh, direct) = lit(&scene);
    let (mut umbra, mut open) = (0, 0);
    for (v, p) in floor_vertices(&mesh, &scene) {
        let got = direct.vertices[v].x;
        let unoccluded = EXITANCE * under_light(p.x, p.z, LIGHT, HEIGHT);
        // Halfway up, a ray from (x, 0) to the light's edge at 0.25 m passes at x/2 + 0.125:
        // inside the plate's 0.15 m for |x| ≤ 0.05, where the whole light is hidden.
        if p.x.abs() < 0.05 && p.z.abs() < 0.05 && p.y.abs() < 1e-3 {
            assert!(got == 0.0, "umbra vertex at {p}: {got}");
            umbra += 1;
        }
        // Beyond 0.8 m the pyramid to the light passes the plate's height at ≥ 0.3 m: the plate
        // is outside the shaft, so the value is exact, with no rays.
        if p.x.abs() > 0.8 || p.z.abs() > 0.8 {
            assert!(
                (got - unoccluded).abs() <= 2e-3 * unoccluded + 1e-5,
                "open vertex at {p}: {got} vs {unoccluded}"
            );
            open += 1;
        }
    }
    assert!(umbra >= 1 && open > 50, "{umbra} umbra, {open} open vertices");
    assert!(direct.rays > 0);
}

#[test]
fn vertices_under_a_mat_take_the_light_at_the_mat_edge() {
    // A mat lying on the floor, facing down: it covers the floor vertices under it and hides
    // nothing above the floor. A covered vertex shows the light just outside the nearest edge.
    let mat = testing::object(
        "mat",
        "white",
        Shape::Quad {
            corner: [-0.33, 0.0, -0.33],
            edge_u: [0.6, 0.0, 0.0],
            edge_v: [0.0, 0.0, 0.6],
        },
    );
    let scene = floor_scene(vec![mat]);
    let (mesh, direct) = lit(&scene);
    let mut covered = 0;
    for (v, p) in floor_vertices(&mesh, &scene) {
        let inside = (-0.33..0.27).contains(&p.x) && (-0.33..0.27).contains(&p.z);
        if !inside || p.y.abs() > 1e-3 {
            continue;
        }
        let edge = [
            (p.x + 0.33, -0.33, p.z),
            (0.27 - p.x, 0.27, p.z),
            (p.z + 0.33, p.x, -0.33),
            (0.27 - p.z, p.x, 0.27),
        ]
        .into_iter()
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .unwrap();
        let want = EXITANCE * under_light(edge.1, edge.2, LIGHT, HEIGHT);
        let got = direct.vertices[v].x;
        // The mat's edge point is moved 1e-4 of the scene (0.3 mm) outward.
        assert!(
            (got - want).abs() <= 5e-3 * want,
            "covered vertex at {p}: {got} vs {want} at the edge"
        );
        covered += 1;
    }
    assert!(covered >= 16, "{covered} covered vertices");
}

#[test]
fn auto_is_direct_while_the_gather_is_small_and_average_beyond() {
    let scene = floor_scene(Vec::new());
    let mesh = testing::mesh(&scene, 0.1, 0.5);
    let emitting = mesh.patches.iter().filter(|p| p.emission.max_element() > 0.0).count() as u64;
    assert!(emitting >= 1);
    assert!((mesh.vertices.len() + mesh.elements.len()) as u64 * emitting <= AUTO_DIRECT_GATHERS);
    assert_eq!(resolve(VertexRadiosity::Auto, &mesh), VertexRadiosity::Direct);
    // The same emitting patch many times over: past the budget, averaged vertices.
    let mut many = mesh.clone();
    let light = many
        .patches
        .iter()
        .find(|p| p.emission.max_element() > 0.0)
        .unwrap()
        .clone();
    let copies = AUTO_DIRECT_GATHERS as usize / (many.vertices.len() + many.elements.len()) + 1;
    many.patches.extend(std::iter::repeat_n(light, copies));
    assert_eq!(resolve(VertexRadiosity::Auto, &many), VertexRadiosity::Average);
    for v in [
        VertexRadiosity::Average,
        VertexRadiosity::Gather,
        VertexRadiosity::Direct,
    ] {
        assert_eq!(resolve(v, &many), v, "an explicit choice stays");
    }
}
