use radiosity::enums::{FormFactorMethod, Meshing, Solver};
use radiosity::scene::*;
fn main() {
    let rays: u32 = std::env::args().nth(1).unwrap().parse().unwrap();
    let meshing = if std::env::args().nth(2).as_deref() == Some("d") {
        Meshing::Discontinuity
    } else {
        Meshing::Uniform
    };
    let solid = |name: &str, min: [f32; 3], max: [f32; 3]| {
        radiosity::testing::object(
            name,
            "all",
            Shape::Box {
                min,
                max,
                inside: false,
                faces: BoxFaces::default(),
            },
        )
    };
    let desc = SceneDescription {
        materials: vec![MaterialDesc::diffuse("all", [0.5; 3], [1.0; 3])],
        objects: vec![
            radiosity::testing::object(
                "room",
                "all",
                Shape::Box {
                    min: [0.0; 3],
                    max: [2.0; 3],
                    inside: true,
                    faces: BoxFaces::default(),
                },
            ),
            solid("low box", [0.3, 0.0, 0.35], [0.85, 0.5, 0.9]),
            solid("tall box", [1.1, 0.0, 0.7], [1.65, 0.9, 1.3]),
        ],
        ..Default::default()
    };
    let scene = radiosity::PreparedScene::new(&desc).unwrap();
    let mut m = radiosity::MeshSettings::uniform(0.2, 0.4);
    m.meshing = meshing;
    let mut s = radiosity::testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-6);
    s.form_factors.shadow_rays = rays;
    let (mesh, sol, _) = radiosity::pipeline::mesh_and_solve(&scene, &m, &s, &radiosity::solve::Silent).unwrap();
    let mut v: Vec<(f32, usize)> = sol
        .radiosity
        .iter()
        .enumerate()
        .map(|(i, b)| ((b.x - 2.0) / 2.0, i))
        .collect();
    v.sort_by(|a, b| b.0.abs().total_cmp(&a.0.abs()));
    for &(err, i) in v.iter().take(8) {
        let e = &mesh.elements[i];
        println!(
            "err {err:+.5} center {:?} normal {:?} area {:.5} surface {}",
            e.center, e.normal, e.area, scene.surfaces[e.surface.0 as usize].object
        );
    }
    let over = v.iter().filter(|x| x.0.abs() > 2e-3).count();
    println!("rays {rays}: {} elements, {over} over 0.2 %", mesh.elements.len());
}
