//! Test scenes with known answers and closed-form references, shared by unit tests, examples
//! and benchmarks.

pub mod catalogue;

use crate::prepared::PreparedScene;
use crate::scene::*;

/// Prepares a description that is known to be valid.
pub fn prepare(desc: &SceneDescription) -> PreparedScene {
    PreparedScene::new(desc).unwrap_or_else(|e| panic!("test scene does not prepare: {e}"))
}

fn material(name: &str, reflectance: f32, emission: f32) -> MaterialDesc {
    MaterialDesc::diffuse(name, [reflectance; 3], [emission; 3])
}

/// A `2·half_size` m square floor at y = 0 facing up, of material `floor`, lit only by `lights`
/// and the `extra` objects (whose materials must be in `materials`).
pub fn floor_scene(
    floor: MaterialDesc,
    half_size: f32,
    materials: Vec<MaterialDesc>,
    extra: Vec<ObjectDesc>,
    lights: Vec<LightDesc>,
) -> SceneDescription {
    let name = floor.name.clone();
    let mut objects = vec![object(
        "floor",
        &name,
        Shape::Quad {
            corner: [-half_size, 0.0, half_size],
            edge_u: [2.0 * half_size, 0.0, 0.0],
            edge_v: [0.0, 0.0, -2.0 * half_size],
        },
    )];
    objects.extend(extra);
    let mut all = vec![floor];
    all.extend(materials);
    SceneDescription {
        materials: all,
        objects,
        lights,
        ..Default::default()
    }
}

/// A point light.
pub fn point_light(position: [f32; 3], power: [f32; 3]) -> LightDesc {
    LightDesc::point("bulb", position, power)
}

/// A named object with the identity transform.
pub fn object(name: &str, material: &str, shape: Shape) -> ObjectDesc {
    ObjectDesc {
        name: Some(name.into()),
        material: material.into(),
        shape,
        transform: Transform::default(),
        two_sided: false,
    }
}

/// One emitting triangle (0.7 m legs) facing +z and a floor quad below it, for meshing tests.
pub fn single_triangle_scene() -> SceneDescription {
    SceneDescription {
        materials: vec![material("lamp", 0.5, 1.0)],
        objects: vec![object(
            "triangle",
            "lamp",
            Shape::Polygon {
                vertices: vec![[0.0, 0.0, 0.0], [0.7, 0.0, 0.0], [0.0, 0.7, 0.0]],
            },
        )],
        ..Default::default()
    }
}

/// A closed `size`-edged cube seen from inside, every face emitting `emission` W/m² and
/// reflecting `reflectance`: the furnace, where B = E / (1 − ρ) everywhere.
pub fn furnace_box(size: f32, reflectance: f32, emission: f32) -> SceneDescription {
    SceneDescription {
        materials: vec![material("furnace", reflectance, emission)],
        objects: vec![object(
            "box",
            "furnace",
            Shape::Box {
                min: [0.0; 3],
                max: [size; 3],
                inside: true,
                faces: BoxFaces::default(),
            },
        )],
        ..Default::default()
    }
}

/// A closed 1 m room of uniform reflectance ρ with an emitting square on the ceiling and a
/// box on the floor (occlusion, contact edges): total power Σ B·A = Φ_e / (1 − ρ).
pub fn closed_room(reflectance: f32) -> SceneDescription {
    SceneDescription {
        materials: vec![material("wall", reflectance, 0.0), material("lamp", reflectance, 10.0)],
        objects: [
            room_and_lamp([1.0; 3], [0.35, 0.999, 0.35], 0.3).to_vec(),
            vec![object(
                "block",
                "wall",
                Shape::Box {
                    min: [0.2, 0.0, 0.3],
                    max: [0.5, 0.4, 0.6],
                    inside: false,
                    faces: BoxFaces {
                        omit: vec!["bottom".into()],
                        ..Default::default()
                    },
                },
            )],
        ]
        .concat(),
        ..Default::default()
    }
}

/// A closed room from the origin to `size` of material `wall`, seen from inside, and a square
/// `lamp` of edge `lamp_edge` facing down from `lamp_corner`.
fn room_and_lamp(size: [f32; 3], lamp_corner: [f32; 3], lamp_edge: f32) -> [ObjectDesc; 2] {
    [
        object(
            "room",
            "wall",
            Shape::Box {
                min: [0.0; 3],
                max: size,
                inside: true,
                faces: BoxFaces::default(),
            },
        ),
        object(
            "lamp",
            "lamp",
            Shape::Quad {
                corner: lamp_corner,
                edge_u: [lamp_edge, 0.0, 0.0],
                edge_v: [0.0, 0.0, lamp_edge],
            },
        ),
    ]
}

/// `cubes` cubes of 0.1 m edge on a jittered grid filling a closed 4 × 3 × 4 m room of
/// uniform reflectance ρ, lit by a 1 m² ceiling square: many small surfaces, each one element
/// when the element size exceeds 0.1 m (the case clustering is for). Closed, so Σ B·A =
/// Φ_e / (1 − ρ) as in [`closed_room`].
pub fn cube_soup(cubes: usize, reflectance: f32) -> SceneDescription {
    let mut objects = room_and_lamp([4.0, 3.0, 4.0], [1.5, 2.999, 1.5], 1.0).to_vec();
    // A cube grid over the room's lower 2.4 m, cells ≥ 0.2 m so cubes never touch; a fixed
    // jitter (a hash of the index) keeps them off one lattice.
    let side = (cubes as f64).cbrt().ceil() as usize;
    let cell = [3.6 / side as f32, 2.4 / side as f32, 3.6 / side as f32];
    for k in 0..cubes {
        let (i, j, l) = (k % side, (k / side) % side, k / (side * side));
        let jitter = |salt: u64| {
            let h = (k as u64 ^ salt).wrapping_mul(0x9E37_79B9_7F4A_7C15);
            ((h >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.5
        };
        let at = [
            0.2 + (i as f32 + 0.5 + jitter(1)) * cell[0],
            0.1 + (j as f32 + 0.5 + jitter(2)) * cell[1],
            0.2 + (l as f32 + 0.5 + jitter(3)) * cell[2],
        ];
        objects.push(object(
            &format!("cube {k}"),
            "wall",
            Shape::Box {
                min: [at[0] - 0.05, at[1] - 0.05, at[2] - 0.05],
                max: [at[0] + 0.05, at[1] + 0.05, at[2] + 0.05],
                inside: false,
                faces: BoxFaces::default(),
            },
        ));
    }
    SceneDescription {
        materials: vec![material("wall", reflectance, 0.0), material("lamp", reflectance, 10.0)],
        objects,
        ..Default::default()
    }
}

/// Solve settings for tests: tight threshold, generous limits.
pub fn solve_settings(
    solver: crate::enums::Solver,
    method: crate::enums::FormFactorMethod,
    threshold: f32,
) -> crate::solve::SolveSettings {
    crate::solve::SolveSettings {
        solver,
        form_factors: crate::form_factor::FormFactorSettings {
            method,
            shadow_rays: 16,
            adaptive_shadow_rays: true,
            shaft_culling: true,
            hemicube_resolution: 128,
            seed: 1,
        },
        threshold,
        max_iterations: 1_000_000,
        matrix_memory_limit: 1 << 30,
        column_cache_limit: 1 << 30,
        hierarchical: Default::default(),
    }
}

/// Uniform mesh of a prepared scene.
pub fn mesh(scene: &PreparedScene, element_size: f32, patch_size: f32) -> crate::mesh::Mesh {
    let m = crate::mesh::uniform::mesh(
        scene,
        crate::mesh::uniform::UniformSettings {
            element_size,
            patch_size,
        },
    );
    m.validate().unwrap_or_else(|e| panic!("test mesh is invalid: {e}"));
    m
}

/// The elements on each undirected outline edge of a mesh, keyed by its end vertex ids (lower
/// first): two on an edge shared across a conforming seam, one on a border or a hanging side.
pub fn elements_by_edge(mesh: &crate::mesh::Mesh) -> std::collections::HashMap<(u32, u32), Vec<usize>> {
    let mut by_edge: std::collections::HashMap<(u32, u32), Vec<usize>> = std::collections::HashMap::new();
    for e in 0..mesh.elements.len() {
        let o = mesh.outline(e);
        for k in 0..o.len() {
            let (a, b) = (o[k].0, o[(k + 1) % o.len()].0);
            by_edge.entry((a.min(b), a.max(b))).or_default().push(e);
        }
    }
    by_edge
}

/// Furnace statistics of a solution's red channel against the uniform radiosity `expected`:
/// the area-weighted mean B (W/m²) and the worst element's relative error.
pub fn furnace_mean_and_worst(mesh: &crate::mesh::Mesh, radiosity: &[crate::color::Rgb], expected: f32) -> (f32, f32) {
    let total: f32 = mesh.elements.iter().map(|e| e.area).sum();
    let mean = mesh
        .elements
        .iter()
        .zip(radiosity)
        .map(|(e, b)| b.x * e.area)
        .sum::<f32>()
        / total;
    let worst = radiosity
        .iter()
        .map(|b| (b.x - expected).abs() / expected)
        .fold(0.0, f32::max);
    (mean, worst)
}
