//! The generated office: a room with a square grid of desk cells (a desk on four legs, a chair,
//! a shelf unit, all boxes) under ceiling light panels, meshed to about a requested number of
//! elements. The scale scene of hierarchical radiosity (`radiosity render office --size N`).
//!
//! `size` is the target element count of the uniform mesh. The grid has
//! round(√(size / 4000)) cells a side (1 cell up to 9 k elements, 16 × 16 at a million), each
//! 3 m square; the element size is then chosen by bisection on the exact uniform-meshing count
//! of every face, so the mesh meets the target within a few percent (the tests check 25 %).
//! The scene selects the hierarchical solver with ε = 0.1.

use super::description::*;
use crate::error::SceneError;

/// Smallest and largest target element count.
pub const SIZE_RANGE: (usize, usize) = (200, 20_000_000);
/// The target when none is given.
pub const DEFAULT_SIZE: usize = 10_000;
/// Edge of a desk cell, m.
const CELL: f32 = 3.0;
/// Ceiling height, m.
const HEIGHT: f32 = 3.0;
/// Patch edge over element edge (progressive refinement's shooters).
const PATCH_ELEMENTS: f32 = 4.0;

/// The office scene for about `size` elements.
pub fn office(size: usize) -> Result<SceneDescription, SceneError> {
    if !(SIZE_RANGE.0..=SIZE_RANGE.1).contains(&size) {
        return Err(SceneError::GeneratorSize {
            name: "office".into(),
            size,
            min: SIZE_RANGE.0,
            max: SIZE_RANGE.1,
        });
    }
    let side = ((size as f64 / 4000.0).sqrt().round() as usize).max(1);
    let mut objects = Vec::new();
    let (width, depth) = (side as f32 * CELL, side as f32 * CELL);
    objects.push(boxed(
        "room",
        "wall",
        [0.0, 0.0, 0.0],
        [width, HEIGHT, depth],
        true,
        &[],
    ));
    for i in 0..side {
        for k in 0..side {
            cell(&mut objects, i, k, i as f32 * CELL, k as f32 * CELL);
        }
    }
    let element_size = element_size_for(&objects, size);
    let mat =
        |name: &str, reflectance: [f32; 3], emission: f32| MaterialDesc::diffuse(name, reflectance, [emission; 3]);
    let centre = [0.5 * width, 0.8, 0.5 * depth];
    Ok(SceneDescription {
        settings: Settings {
            element_size,
            patch_size: element_size * PATCH_ELEMENTS,
            solver: crate::enums::Solver::Hierarchical,
            // Coarser than the default: a million elements in about a minute on two cores.
            hierarchical_epsilon: 0.1,
            // The final gather re-casts every coarse link per element; the links' own rays only
            // settle the sources' radiosity, for which 4 are enough (10k office, ε 0.1: 1.9 %
            // error with the gather at 4 rays against 2.6 % without it at 16).
            shadow_rays: 4,
            ..Settings::default()
        },
        materials: vec![
            mat("wall", [0.7, 0.7, 0.68], 0.0),
            mat("floor", [0.35, 0.3, 0.25], 0.0),
            mat("ceiling", [0.8, 0.8, 0.8], 0.0),
            mat("desk", [0.6, 0.45, 0.3], 0.0),
            mat("chair", [0.2, 0.25, 0.5], 0.0),
            mat("shelf", [0.55, 0.55, 0.5], 0.0),
            mat("panel", [0.8, 0.8, 0.8], 40.0),
        ],
        objects,
        cameras: vec![CameraDesc {
            name: "corner".into(),
            position: [0.15 * width + 0.3, 2.4, 0.1 * depth + 0.2],
            look_at: centre,
            up: [0.0, 1.0, 0.0],
            fov_deg: 70.0,
        }],
        ..Default::default()
    })
}

/// One desk cell with its corner at (x, z): desk, chair, shelf and a ceiling panel.
fn cell(objects: &mut Vec<ObjectDesc>, i: usize, k: usize, x: f32, z: f32) {
    let id = |what: &str| format!("{what} {i},{k}");
    // Desk: a 1.6 × 0.8 m top 0.75 m high on four 5 cm legs.
    let (dx0, dz0, dx1, dz1) = (x + 0.7, z + 0.9, x + 2.3, z + 1.7);
    objects.push(boxed(
        &id("desk top"),
        "desk",
        [dx0, 0.72, dz0],
        [dx1, 0.75, dz1],
        false,
        &[],
    ));
    for (n, (lx, lz)) in [
        (dx0, dz0),
        (dx1 - 0.05, dz0),
        (dx0, dz1 - 0.05),
        (dx1 - 0.05, dz1 - 0.05),
    ]
    .into_iter()
    .enumerate()
    {
        objects.push(boxed(
            &id(&format!("desk leg {n}")),
            "desk",
            [lx, 0.0, lz],
            [lx + 0.05, 0.72, lz + 0.05],
            false,
            &["top", "bottom"],
        ));
    }
    // Chair in front of the desk: seat, back, four legs.
    let (cx0, cz0) = (x + 1.275, z + 1.9);
    objects.push(boxed(
        &id("chair seat"),
        "chair",
        [cx0, 0.45, cz0],
        [cx0 + 0.45, 0.5, cz0 + 0.45],
        false,
        &[],
    ));
    objects.push(boxed(
        &id("chair back"),
        "chair",
        [cx0, 0.5, cz0 + 0.4],
        [cx0 + 0.45, 1.0, cz0 + 0.45],
        false,
        &["bottom"],
    ));
    for (n, (lx, lz)) in [
        (cx0, cz0),
        (cx0 + 0.41, cz0),
        (cx0, cz0 + 0.41),
        (cx0 + 0.41, cz0 + 0.41),
    ]
    .into_iter()
    .enumerate()
    {
        objects.push(boxed(
            &id(&format!("chair leg {n}")),
            "chair",
            [lx, 0.0, lz],
            [lx + 0.04, 0.45, lz + 0.04],
            false,
            &["top", "bottom"],
        ));
    }
    // Shelf unit: two sides, a top and four shelves, 0.4 deep, 1.2 wide, 1.8 high.
    let (sx0, sz0, sx1, sz1) = (x + 0.1, z + 0.3, x + 0.5, z + 1.5);
    for (n, (a, b)) in [(sz0, sz0 + 0.02), (sz1 - 0.02, sz1)].into_iter().enumerate() {
        objects.push(boxed(
            &id(&format!("shelf side {n}")),
            "shelf",
            [sx0, 0.0, a],
            [sx1, 1.8, b],
            false,
            &["bottom"],
        ));
    }
    for (n, y) in [0.1f32, 0.5, 0.9, 1.3, 1.78].into_iter().enumerate() {
        objects.push(boxed(
            &id(&format!("shelf board {n}")),
            "shelf",
            [sx0, y, sz0 + 0.02],
            [sx1, y + 0.02, sz1 - 0.02],
            false,
            &[],
        ));
    }
    // A 1.2 × 0.6 m light panel just below the ceiling, facing down.
    objects.push(ObjectDesc {
        name: Some(id("panel")),
        material: "panel".into(),
        shape: Shape::Quad {
            corner: [x + 0.9, HEIGHT - 0.01, z + 1.2],
            edge_u: [1.2, 0.0, 0.0],
            edge_v: [0.0, 0.0, 0.6],
        },
        transform: Transform::default(),
        two_sided: false,
    });
}

fn boxed(name: &str, material: &str, min: [f32; 3], max: [f32; 3], inside: bool, omit: &[&str]) -> ObjectDesc {
    let faces = if inside {
        // The room: floor and ceiling in their own materials.
        BoxFaces {
            bottom: Some("floor".into()),
            top: Some("ceiling".into()),
            ..Default::default()
        }
    } else {
        BoxFaces {
            omit: omit.iter().map(|s| s.to_string()).collect(),
            ..Default::default()
        }
    };
    ObjectDesc {
        name: Some(name.into()),
        material: material.into(),
        shape: Shape::Box {
            min,
            max,
            inside,
            faces,
        },
        transform: Transform::default(),
        two_sided: false,
    }
}

/// Edge lengths of every rectangle the objects make (box faces not omitted, quads).
fn rectangles(objects: &[ObjectDesc]) -> Vec<(f32, f32)> {
    let mut out = Vec::new();
    for o in objects {
        match &o.shape {
            Shape::Box { min, max, faces, .. } => {
                let d = [max[0] - min[0], max[1] - min[1], max[2] - min[2]];
                for (face, dims) in [
                    ("left", (d[1], d[2])),
                    ("right", (d[1], d[2])),
                    ("bottom", (d[0], d[2])),
                    ("top", (d[0], d[2])),
                    ("back", (d[0], d[1])),
                    ("front", (d[0], d[1])),
                ] {
                    if !faces.omit.iter().any(|f| f == face) {
                        out.push(dims);
                    }
                }
            }
            Shape::Quad { edge_u, edge_v, .. } => {
                let len = |v: &[f32; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                out.push((len(edge_u), len(edge_v)));
            }
            _ => {}
        }
    }
    out
}

/// Elements uniform meshing makes of a `a × b` rectangle (the patch-then-element rounding of
/// [`crate::mesh::uniform`]).
fn quad_elements(a: f32, b: f32, element_size: f32, patch_size: f32) -> usize {
    let cells = |len: f32| {
        let patches = (len / patch_size).ceil().max(1.0);
        (patches * (len / patches / element_size).ceil().max(1.0)) as usize
    };
    cells(a) * cells(b)
}

/// Element count of the objects' uniform mesh at `element_size`.
pub fn element_count(objects: &[ObjectDesc], element_size: f32) -> usize {
    rectangles(objects)
        .iter()
        .map(|&(a, b)| quad_elements(a, b, element_size, element_size * PATCH_ELEMENTS))
        .sum()
}

/// The element size whose mesh has about `target` elements (bisection: the count falls as the
/// size grows).
fn element_size_for(objects: &[ObjectDesc], target: usize) -> f32 {
    let (mut lo, mut hi) = (1e-3f32, 4.0f32);
    for _ in 0..40 {
        let mid = (lo * hi).sqrt();
        if element_count(objects, mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn office_meets_its_element_target_and_validates() {
        for target in [1_000usize, 5_000, 20_000] {
            let desc = office(target).unwrap();
            let scene = crate::testing::prepare(&desc);
            let mesh = crate::mesh::uniform::mesh(&scene, crate::pipeline::mesh_settings(&desc.settings).uniform);
            let n = mesh.elements.len();
            // The count is that of the same rectangles the mesher cuts; faces of at least one
            // element each make the bisection's steps coarse at small sizes: 25 % covers them.
            assert!(
                (n as f64 / target as f64 - 1.0).abs() < 0.25,
                "target {target}: {n} elements"
            );
            assert_eq!(
                n,
                element_count(&desc.objects, desc.settings.element_size),
                "the count is exact"
            );
        }
        let big = office(1_000_000).unwrap();
        assert_eq!(
            big.objects.iter().filter(|o| o.material == "panel").count(),
            256,
            "16 × 16 cells"
        );
    }

    #[test]
    fn office_size_out_of_range_is_a_typed_error() {
        assert!(matches!(office(10), Err(SceneError::GeneratorSize { size: 10, .. })));
    }
}
