//! Tessellation of shapes into planar convex polygons in object space.

use glam::Vec3;
use std::f32::consts::TAU;

use super::description::Shape;

/// A tessellated face: its polygon (anticlockwise seen from the front) and, for boxes, the
/// face's name so a per-face material can apply.
#[derive(Clone, Debug)]
pub struct Face {
    pub polygon: Vec<Vec3>,
    pub box_face: Option<&'static str>,
}

fn face(polygon: Vec<Vec3>) -> Face {
    Face {
        polygon,
        box_face: None,
    }
}

/// Upper bound on facets per shape, so a typo cannot exhaust memory.
pub const MAX_SEGMENTS: u32 = 4096;

/// Tessellates a shape. Segment counts must already be validated (≥ 3, ≤ [`MAX_SEGMENTS`]).
pub fn tessellate(shape: &Shape) -> Vec<Face> {
    match shape {
        Shape::Polygon { vertices } => vec![face(vertices.iter().map(|&v| v.into()).collect())],
        Shape::Quad { corner, edge_u, edge_v } => {
            let (c, u, v) = (Vec3::from(*corner), Vec3::from(*edge_u), Vec3::from(*edge_v));
            vec![face(vec![c, c + u, c + u + v, c + v])]
        }
        Shape::Box {
            min,
            max,
            inside,
            faces,
        } => box_faces(Vec3::from(*min), Vec3::from(*max), *inside)
            .into_iter()
            .filter(|f| !faces.omit.iter().any(|o| Some(o.as_str()) == f.box_face))
            .collect(),
        Shape::Sphere {
            center,
            radius,
            stacks,
            slices,
        } => sphere(Vec3::from(*center), *radius, *stacks, *slices),
        Shape::Cylinder {
            radius,
            height,
            slices,
            bottom,
            top,
            inside,
        } => cylinder(*radius, *height, *slices, *bottom, *top, *inside),
        Shape::Disk {
            radius,
            inner_radius,
            slices,
        } => disk(*radius, *inner_radius, *slices, 0.0, true),
        Shape::Torus {
            major_radius,
            minor_radius,
            arc_deg,
            segments,
            sides,
        } => torus(*major_radius, *minor_radius, *arc_deg, *segments, *sides),
    }
}

/// The six faces of an axis-aligned box, outward (or inward) facing, named as in `BoxFaces`.
pub fn box_faces(min: Vec3, max: Vec3, inside: bool) -> Vec<Face> {
    let p = |x: f32, y: f32, z: f32| {
        Vec3::new(
            if x > 0.5 { max.x } else { min.x },
            if y > 0.5 { max.y } else { min.y },
            if z > 0.5 { max.z } else { min.z },
        )
    };
    // Outward-facing, anticlockwise from outside.
    let quads: [(&'static str, [Vec3; 4]); 6] = [
        ("left", [p(0., 0., 0.), p(0., 0., 1.), p(0., 1., 1.), p(0., 1., 0.)]),
        ("right", [p(1., 0., 0.), p(1., 1., 0.), p(1., 1., 1.), p(1., 0., 1.)]),
        ("bottom", [p(0., 0., 0.), p(1., 0., 0.), p(1., 0., 1.), p(0., 0., 1.)]),
        ("top", [p(0., 1., 0.), p(0., 1., 1.), p(1., 1., 1.), p(1., 1., 0.)]),
        ("back", [p(0., 0., 0.), p(0., 1., 0.), p(1., 1., 0.), p(1., 0., 0.)]),
        ("front", [p(0., 0., 1.), p(1., 0., 1.), p(1., 1., 1.), p(0., 1., 1.)]),
    ];
    quads
        .into_iter()
        .map(|(name, q)| {
            let mut polygon = q.to_vec();
            if inside {
                polygon.reverse();
            }
            Face {
                polygon,
                box_face: Some(name),
            }
        })
        .collect()
}

fn sphere(center: Vec3, radius: f32, stacks: u32, slices: u32) -> Vec<Face> {
    let point = |i: u32, j: u32| {
        let theta = std::f32::consts::PI * i as f32 / stacks as f32;
        let phi = TAU * j as f32 / slices as f32;
        center + radius * Vec3::new(theta.sin() * phi.cos(), theta.cos(), -theta.sin() * phi.sin())
    };
    let mut faces = Vec::new();
    for i in 0..stacks {
        for j in 0..slices {
            let (a, b, c, d) = (point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1));
            let polygon = if i == 0 {
                vec![a, b, c]
            } else if i + 1 == stacks {
                vec![a, b, d]
            } else {
                vec![a, b, c, d]
            };
            faces.push(face(polygon));
        }
    }
    faces
}

fn ring(radius: f32, y: f32, slices: u32) -> Vec<Vec3> {
    (0..slices)
        .map(|j| {
            let phi = TAU * j as f32 / slices as f32;
            Vec3::new(radius * phi.cos(), y, -radius * phi.sin())
        })
        .collect()
}

fn cylinder(radius: f32, height: f32, slices: u32, bottom: bool, top: bool, inside: bool) -> Vec<Face> {
    let lower = ring(radius, 0.0, slices);
    let upper = ring(radius, height, slices);
    let n = slices as usize;
    let mut faces: Vec<Face> = (0..n)
        .map(|j| {
            let k = (j + 1) % n;
            let mut q = vec![lower[j], lower[k], upper[k], upper[j]];
            if inside {
                q.reverse();
            }
            face(q)
        })
        .collect();
    if bottom {
        faces.extend(disk(radius, 0.0, slices, 0.0, inside));
    }
    if top {
        faces.extend(disk(radius, 0.0, slices, height, !inside));
    }
    faces
}

/// A disk or annulus in the plane y = `y`, facing +y when `up`.
fn disk(radius: f32, inner_radius: f32, slices: u32, y: f32, up: bool) -> Vec<Face> {
    let outer = ring(radius, y, slices);
    let orient = |mut p: Vec<Vec3>| {
        if !up {
            p.reverse();
        }
        face(p)
    };
    if inner_radius <= 0.0 {
        return vec![orient(outer)];
    }
    let inner = ring(inner_radius, y, slices);
    let n = slices as usize;
    (0..n)
        .map(|j| {
            let k = (j + 1) % n;
            orient(vec![inner[j], outer[j], outer[k], inner[k]])
        })
        .collect()
}

fn torus(major: f32, minor: f32, arc_deg: f32, segments: u32, sides: u32) -> Vec<Face> {
    let arc = arc_deg.to_radians();
    let point = |i: u32, j: u32| {
        let phi = arc * i as f32 / segments as f32;
        let theta = TAU * j as f32 / sides as f32;
        let radial = Vec3::new(phi.cos(), 0.0, -phi.sin());
        radial * (major + minor * theta.cos()) + Vec3::Y * (minor * theta.sin())
    };
    let mut faces = Vec::new();
    for i in 0..segments {
        for j in 0..sides {
            let (a, b, c, d) = (point(i, j), point(i + 1, j), point(i + 1, j + 1), point(i, j + 1));
            faces.push(face(vec![a, b, c, d]));
        }
    }
    faces
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry;

    fn total_area(faces: &[Face]) -> f32 {
        faces.iter().map(|f| geometry::area(&f.polygon)).sum()
    }

    /// A closed surface's vector area is zero; outward normals point away from the centre.
    fn assert_closed_outward(faces: &[Face], center: Vec3) {
        let net: Vec3 = faces.iter().map(|f| geometry::vector_area2(&f.polygon)).sum();
        assert!(net.length() < 1e-3 * total_area(faces), "net vector area {net}");
        for f in faces {
            let n = geometry::normal(&f.polygon).unwrap();
            assert!(n.dot(geometry::centroid(&f.polygon) - center) > 0.0);
        }
    }

    #[test]
    fn box_is_closed_and_outward() {
        let faces = box_faces(Vec3::ZERO, Vec3::new(1.0, 2.0, 3.0), false);
        assert!((total_area(&faces) - 2.0 * (2.0 + 3.0 + 6.0)).abs() < 1e-4);
        assert_closed_outward(&faces, Vec3::new(0.5, 1.0, 1.5));
    }

    #[test]
    fn sphere_area_approaches_4_pi_r2() {
        let faces = sphere(Vec3::ZERO, 1.0, 64, 128);
        // Inscribed facets: area is below 4π and within 0.2 % of it at this resolution.
        let a = total_area(&faces);
        assert!(
            a < 4.0 * std::f32::consts::PI && a > 0.998 * 4.0 * std::f32::consts::PI,
            "{a}"
        );
        assert_closed_outward(&faces, Vec3::ZERO);
    }

    #[test]
    fn capped_cylinder_is_closed_and_outward() {
        let faces = cylinder(0.5, 2.0, 32, true, true, false);
        assert_closed_outward(&faces, Vec3::new(0.0, 1.0, 0.0));
    }

    #[test]
    fn torus_is_closed_and_faces_out_of_its_tube() {
        let faces = torus(2.0, 0.5, 360.0, 48, 16);
        let net: Vec3 = faces.iter().map(|f| geometry::vector_area2(&f.polygon)).sum();
        assert!(net.length() < 1e-3 * total_area(&faces));
        for f in &faces {
            let c = geometry::centroid(&f.polygon);
            let ring_point = Vec3::new(c.x, 0.0, c.z).normalize() * 2.0;
            assert!(geometry::normal(&f.polygon).unwrap().dot(c - ring_point) > 0.0);
        }
    }
}
