use glam::Vec3;

use super::*;
use crate::geometry;
use crate::mesh::adaptive::AdaptiveMesh;
use crate::testing;

/// A quadratic polynomial of world position.
fn quadratic(p: Vec3) -> f32 {
    1.0 + 0.3 * p.x - 0.2 * p.y + 0.5 * p.z + 0.7 * p.x * p.x - 0.4 * p.x * p.z
        + 0.6 * p.z * p.z
        + 0.2 * p.y * p.y
        + 0.3 * p.x * p.y
}

/// A quartic one, with the x²z² term that neither the 8-node quad nor the 6-node triangle has.
fn quartic(p: Vec3) -> f32 {
    quadratic(p) + 40.0 * p.x * p.x * p.z * p.z
}

/// A floor (quads) under a tilted triangle (triangles) meshed uniformly, with every third element
/// split so that neighbours have hanging vertices.
fn mixed_mesh() -> Mesh {
    let triangle = testing::object(
        "triangle",
        "grey",
        crate::scene::Shape::Polygon {
            vertices: vec![[-0.3, 0.2, 0.1], [0.4, 0.3, 0.0], [0.0, 0.6, -0.3]],
        },
    );
    let desc = testing::floor_scene(
        crate::scene::MaterialDesc::diffuse("floor", [0.5; 3], [1.0; 3]),
        0.5,
        vec![crate::scene::MaterialDesc::diffuse("grey", [0.5; 3], [0.0; 3])],
        vec![triangle],
        vec![],
    );
    let scene = testing::prepare(&desc);
    let mut refining = AdaptiveMesh::new(testing::mesh(&scene, 0.1, 0.2));
    let marked: Vec<bool> = (0..refining.mesh.elements.len()).map(|i| i % 3 == 0).collect();
    refining.refine(&marked);
    let mesh = refining.mesh;
    mesh.validate().unwrap();
    assert!(mesh.elements.iter().any(|e| e.corner_count == 3), "triangles covered");
    assert!(mesh.elements.iter().any(|e| e.corner_count == 4), "quads covered");
    assert!(
        (0..mesh.elements.len()).any(|e| mesh.has_hanging(e)),
        "hanging vertices covered"
    );
    mesh
}

fn values_of(nodes: &QuadraticNodes, f: impl Fn(Vec3) -> f32) -> Vec<Rgb> {
    nodes.positions.iter().map(|p| Rgb::splat(f(*p))).collect()
}

/// Points spread over element `e`.
fn points_in(mesh: &Mesh, e: usize) -> Vec<Vec3> {
    let polygon = mesh.element_polygon(&mesh.elements[e]);
    let mut out = Vec::new();
    for u in [0.1f32, 0.37, 0.5, 0.81] {
        for v in [0.07f32, 0.44, 0.93] {
            out.push(geometry::sample_cell(polygon.as_slice(), u, v));
        }
    }
    out
}

#[test]
fn layout_is_valid_and_counts_one_node_per_vertex_edge_and_centre() {
    let mesh = mixed_mesh();
    let nodes = QuadraticNodes::new(&mesh);
    nodes.validate(&mesh).unwrap();
    // Distinct outline edges, counted independently of the layout.
    let edges = testing::elements_by_edge(&mesh).len();
    let spokes: usize = (0..mesh.elements.len())
        .filter(|&e| mesh.has_hanging(e))
        .map(|e| mesh.outline(e).len())
        .sum();
    assert_eq!(nodes.len(), mesh.vertices.len() + edges + mesh.elements.len() + spokes);
}

#[test]
fn quadratic_fields_are_reproduced_exactly_in_every_kind_of_element() {
    let mesh = mixed_mesh();
    let nodes = QuadraticNodes::new(&mesh);
    let values = values_of(&nodes, quadratic);
    let mut worst = 0.0f32;
    for e in 0..mesh.elements.len() {
        for p in points_in(&mesh, e) {
            let shown = nodes.interpolate(&mesh, &values, e, p).x;
            worst = worst.max((shown - quadratic(p)).abs() / quadratic(p).abs());
        }
    }
    // The quadratic Lagrange spaces on these parallelograms and triangles contain every
    // quadratic polynomial: only f32 rounding remains (values ≈ 1, a few dozen operations).
    assert!(worst < 1e-5, "worst relative error {worst}");
}

#[test]
fn interpolation_is_continuous_across_every_edge_including_hanging_ones() {
    let mesh = mixed_mesh();
    let nodes = QuadraticNodes::new(&mesh);
    // Values that are no polynomial: continuity must come from the shared nodes alone.
    let values: Vec<Rgb> = (0..nodes.len())
        .map(|n| Rgb::splat(((n as f32 * 12.9898).sin() * 43_758.547).fract().abs()))
        .collect();
    let sides = testing::elements_by_edge(&mesh);
    let mut shared = 0;
    for ((a, b), elements) in &sides {
        if elements.len() < 2 {
            continue;
        }
        assert_eq!(elements.len(), 2, "an edge between at most two elements");
        shared += 1;
        let (pa, pb) = (mesh.vertices[*a as usize], mesh.vertices[*b as usize]);
        for t in [0.0f32, 0.13, 0.5, 0.77, 1.0] {
            let p = pa + (pb - pa) * t;
            let one = nodes.interpolate(&mesh, &values, elements[0], p).x;
            let other = nodes.interpolate(&mesh, &values, elements[1], p).x;
            // Both evaluate the parabola through the same three nodes; f32 rounding only.
            assert!((one - other).abs() < 1e-4, "edge ({a}, {b}) at {t}: {one} vs {other}");
        }
    }
    assert!(shared > 50, "{shared} shared edges");
}

#[test]
fn centre_prediction_is_exact_for_quadratics_and_sees_quartic_terms() {
    let mesh = mixed_mesh();
    let nodes = QuadraticNodes::new(&mesh);
    let (q, c) = (values_of(&nodes, quadratic), values_of(&nodes, quartic));
    let (mut worst_q, mut largest_c) = (0.0f32, 0.0f32);
    for e in 0..mesh.elements.len() {
        let centre = nodes.positions[nodes.centre_node(e)];
        worst_q = worst_q.max((nodes.centre_prediction(&mesh, &q, e).x - quadratic(centre)).abs());
        largest_c = largest_c.max((nodes.centre_prediction(&mesh, &c, e).x - quartic(centre)).abs());
    }
    // Serendipity quads and quadratic triangles reproduce quadratics: rounding only. On a
    // 0.1 m floor quad, 40·Δx²Δz² is 40·(h/2)⁴ = 2.5e-4 at every corner and 0 at the centre
    // and edge midpoints, so the prediction misses by 2.5e-4 (the smaller split quads by 1/16).
    assert!(worst_q < 1e-5, "quadratic: {worst_q}");
    assert!(largest_c > 2e-4, "quartic: {largest_c}");
}
