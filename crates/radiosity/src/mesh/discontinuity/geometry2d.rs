//! The 2-D geometry kit of discontinuity meshing: a surface's plane frame, sections of
//! polygons by it, central projections onto it, and segment–polygon tests in its coordinates.

use glam::{DVec2, Vec3};

use crate::geometry;

/// An orthonormal frame of a surface's plane: 2-D coordinates `(x, y)` along `u` and `w`
/// from `origin`, with `u × w = normal`, so anticlockwise about the normal is anticlockwise in 2-D.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneFrame {
    pub origin: Vec3,
    pub u: Vec3,
    pub w: Vec3,
    pub normal: Vec3,
}

impl PlaneFrame {
    /// The frame of a polygon with unit normal `normal`: origin at its first vertex, `u` along
    /// its first edge. Precondition: the first edge has non-zero length.
    pub fn of_polygon(polygon: &[Vec3], normal: Vec3) -> Self {
        let e = polygon[1] - polygon[0];
        let u = (e - normal * e.dot(normal)).normalize();
        PlaneFrame {
            origin: polygon[0],
            u,
            w: normal.cross(u),
            normal,
        }
    }

    /// 2-D coordinates of the projection of `p` onto the plane, m.
    pub fn to_2d(&self, p: Vec3) -> DVec2 {
        let d = p - self.origin;
        DVec2::new(d.dot(self.u) as f64, d.dot(self.w) as f64)
    }

    /// The point of the plane at 2-D coordinates `q`.
    pub fn to_3d(&self, q: DVec2) -> Vec3 {
        self.origin + self.u * q.x as f32 + self.w * q.y as f32
    }

    /// Signed distance of `p` from the plane, positive in front, m.
    pub fn height(&self, p: Vec3) -> f32 {
        (p - self.origin).dot(self.normal)
    }
}

/// How a convex polygon meets a plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlaneSection {
    /// It does not reach the plane's front side, or meets the plane in at most a point.
    Miss,
    /// All its vertices lie within the tolerance of the plane.
    Coplanar,
    /// It crosses or touches the plane along this segment (on the plane).
    Segment(Vec3, Vec3),
}

/// The section of a convex polygon by the frame's plane, counting vertices within `tolerance`
/// (m) of the plane as on it. A polygon wholly behind the plane (touching it from behind
/// included) misses: it cannot change the light on the front side.
pub fn plane_section(polygon: &[Vec3], frame: &PlaneFrame, tolerance: f32) -> PlaneSection {
    let h: Vec<f32> = polygon
        .iter()
        .map(|p| {
            let d = frame.height(*p);
            if d.abs() <= tolerance { 0.0 } else { d }
        })
        .collect();
    if h.iter().all(|d| *d == 0.0) {
        return PlaneSection::Coplanar;
    }
    if !h.iter().any(|d| *d > 0.0) {
        return PlaneSection::Miss;
    }
    let n = polygon.len();
    let mut points = Vec::with_capacity(4);
    for i in 0..n {
        let j = (i + 1) % n;
        if h[i] == 0.0 {
            points.push(polygon[i]);
        }
        if (h[i] > 0.0 && h[j] < 0.0) || (h[i] < 0.0 && h[j] > 0.0) {
            let t = h[i] / (h[i] - h[j]);
            points.push(polygon[i].lerp(polygon[j], t));
        }
    }
    // The section of a convex polygon is a segment: its two farthest points.
    let mut best = (0.0f32, Vec3::ZERO, Vec3::ZERO);
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            let d = (*a - *b).length();
            if d > best.0 {
                best = (d, *a, *b);
            }
        }
    }
    if best.0 <= tolerance {
        return PlaneSection::Miss;
    }
    let flatten = |p: Vec3| p - frame.normal * frame.height(p);
    PlaneSection::Segment(flatten(best.1), flatten(best.2))
}

pub(super) fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// The part of segment `a`–`b` inside the convex polygon (anticlockwise), 2-D
/// (Cyrus & Beck 1978); `None` if nothing of positive length is inside.
pub fn clip_segment(a: DVec2, b: DVec2, polygon: &[DVec2]) -> Option<(DVec2, DVec2)> {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (i, p) in polygon.iter().enumerate() {
        let e = polygon[(i + 1) % polygon.len()] - *p;
        // Inside is left of each edge: cross(e, x − p) ≥ 0 along x = a + t·d.
        let num = cross(e, a - *p);
        let den = cross(e, d);
        if den == 0.0 {
            if num < 0.0 {
                return None;
            }
        } else {
            let t = -num / den;
            if den > 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 < t1).then(|| (a + d * t0, a + d * t1))
}

/// Distance from `p` to the line through `a` and `b`, 2-D.
pub(super) fn line_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let e = b - a;
    cross(e, p - a).abs() / e.length().max(f64::MIN_POSITIVE)
}

/// Whether both ends of a segment lie within `tolerance` of the same edge line of the polygon:
/// the segment runs along the boundary, which is an edge of the mesh already.
pub fn on_boundary(a: DVec2, b: DVec2, polygon: &[DVec2], tolerance: f64) -> bool {
    (0..polygon.len()).any(|i| {
        let (p, q) = (polygon[i], polygon[(i + 1) % polygon.len()]);
        line_distance(a, p, q) <= tolerance && line_distance(b, p, q) <= tolerance
    })
}

/// How far `p` lies inside the convex polygon (anticlockwise), m: the smallest distance to an
/// edge line, negative outside.
pub fn inside_distance(p: DVec2, polygon: &[DVec2]) -> f64 {
    (0..polygon.len())
        .map(|i| {
            let (a, b) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            let e = b - a;
            cross(e, p - a) / e.length().max(f64::MIN_POSITIVE)
        })
        .fold(f64::INFINITY, f64::min)
}

/// The shadow the convex `occluder` casts from the point `source` onto the frame's plane: the
/// part of the occluder strictly between the plane and the source's height, projected
/// centrally from the source onto the plane (empty if nothing is between). Precondition: the
/// source is in front of the plane.
pub fn project_from_point(source: Vec3, occluder: &[Vec3], frame: &PlaneFrame, out: &mut Vec<Vec3>) {
    out.clear();
    let hs = frame.height(source);
    let mut front = Vec::new();
    geometry::clip_to_half_space(occluder, frame.origin, frame.normal, &mut front);
    // Stop just short of the source's height, where the projection goes to infinity.
    let mut between = Vec::new();
    geometry::clip_to_half_space(
        &front,
        frame.origin + frame.normal * (hs * (1.0 - 1e-3)),
        -frame.normal,
        &mut between,
    );
    for p in &between {
        let hp = frame.height(*p);
        let t = hs / (hs - hp);
        let x = source + (*p - source) * t;
        out.push(x - frame.normal * frame.height(x));
    }
}

/// Extends an end of segment `a`–`b` (2-D) that lies within `reach` of a polygon edge line
/// outward by `reach`, so that it crosses the boundary robustly and the triangulation splits
/// the boundary at the crossing instead of leaving a sliver.
pub(super) fn extend_to_boundary(a: DVec2, b: DVec2, polygon: &[DVec2], reach: f64) -> (DVec2, DVec2) {
    let dir = (b - a).normalize_or_zero();
    let near =
        |p: DVec2| (0..polygon.len()).any(|i| line_distance(p, polygon[i], polygon[(i + 1) % polygon.len()]) <= reach);
    let a2 = if near(a) { a - dir * (2.0 * reach) } else { a };
    let b2 = if near(b) { b + dir * (2.0 * reach) } else { b };
    (a2, b2)
}

/// Whether segment `a`–`b` enters the convex polygon or passes within `margin` of it.
pub(super) fn touches(a: DVec2, b: DVec2, polygon: &[DVec2], margin: f64) -> bool {
    clip_segment(a, b, polygon).is_some()
        || (0..polygon.len()).any(|i| {
            let (p, q) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            segment_distance(a, p, q) < margin
                || segment_distance(b, p, q) < margin
                || segment_distance(p, a, b) < margin
                || segment_distance(q, a, b) < margin
        })
}

/// Distance from `p` to segment `a`–`b`, 2-D.
pub(super) fn segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let e = b - a;
    let t = ((p - a).dot(e) / e.length_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
    (a + e * t).distance(p)
}
