//! Planar convex polygons in 3-D: the geometric kernels shared by every stage, with the
//! coordinates of a point in a triangle or quad and the sampling of cells and hemispheres.
//! Units are metres; normals follow the right-hand rule on the vertex order.

use glam::Vec3;

/// Newell's normal: twice the vector area of a (planar or nearly planar) polygon. Computed
/// relative to the first vertex, so small polygons far from the origin keep their precision.
pub fn vector_area2(polygon: &[Vec3]) -> Vec3 {
    let Some(&origin) = polygon.first() else {
        return Vec3::ZERO;
    };
    let mut n = Vec3::ZERO;
    for (i, a) in polygon.iter().enumerate() {
        let b = polygon[(i + 1) % polygon.len()];
        n += (*a - origin).cross(b - origin);
    }
    n
}

/// Area in m².
pub fn area(polygon: &[Vec3]) -> f32 {
    0.5 * vector_area2(polygon).length()
}

/// Unit normal, or `None` for a polygon with (numerically) zero area.
pub fn normal(polygon: &[Vec3]) -> Option<Vec3> {
    let n = vector_area2(polygon);
    let len = n.length();
    let scale = polygon
        .iter()
        .map(|p| (*p - polygon[0]).length_squared())
        .fold(0.0f32, f32::max)
        .max(1e-30);
    if len <= 1e-10 * scale || !len.is_finite() {
        None
    } else {
        Some(n / len)
    }
}

/// Area-weighted centroid.
pub fn centroid(polygon: &[Vec3]) -> Vec3 {
    let mut c = Vec3::ZERO;
    let mut total = 0.0;
    for i in 1..polygon.len().saturating_sub(1) {
        let a = area(&[polygon[0], polygon[i], polygon[i + 1]]);
        c += a * (polygon[0] + polygon[i] + polygon[i + 1]) / 3.0;
        total += a;
    }
    if total > 0.0 {
        c / total
    } else {
        polygon.iter().copied().sum::<Vec3>() / polygon.len().max(1) as f32
    }
}

/// The point of the convex planar polygon `polygon` nearest to `p`, a point of its plane: `p`
/// itself when inside (either winding), else the nearest point of its boundary.
pub fn nearest_point_in_convex(polygon: &[Vec3], p: Vec3) -> Vec3 {
    match inside_and_nearest_edge_point(polygon, p) {
        (true, _) => p,
        (false, nearest) => nearest,
    }
}

/// Whether `p`, a point of the convex planar polygon's plane, lies inside `polygon` (either
/// winding; on the boundary counts), and the nearest point of its boundary.
pub fn inside_and_nearest_edge_point(polygon: &[Vec3], p: Vec3) -> (bool, Vec3) {
    let n = vector_area2(polygon);
    let k = polygon.len();
    let mut inside = true;
    let (mut nearest, mut nearest_d2) = (p, f32::INFINITY);
    for (i, &a) in polygon.iter().enumerate() {
        let e = polygon[(i + 1) % k] - a;
        inside &= e.cross(p - a).dot(n) >= 0.0;
        let t = ((p - a).dot(e) / e.length_squared().max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
        let q = a + e * t;
        let d2 = (q - p).length_squared();
        if d2 < nearest_d2 {
            (nearest, nearest_d2) = (q, d2);
        }
    }
    (inside, nearest)
}

/// Largest distance (m) of a vertex from the plane through the centroid with the polygon's normal,
/// with the index of that vertex.
pub fn planarity_error(polygon: &[Vec3], n: Vec3) -> (usize, f32) {
    let c = centroid(polygon);
    polygon
        .iter()
        .enumerate()
        .map(|(i, p)| (i, (p - c).dot(n).abs()))
        .fold((0, 0.0), |best, x| if x.1 > best.1 { x } else { best })
}

/// The first vertex where the polygon turns the wrong way (is not convex), if any.
pub fn non_convex_vertex(polygon: &[Vec3], n: Vec3) -> Option<usize> {
    let k = polygon.len();
    let size = polygon
        .iter()
        .map(|p| (*p - polygon[0]).length())
        .fold(0.0f32, f32::max);
    (0..k).find(|&i| {
        let a = polygon[(i + k - 1) % k];
        let b = polygon[i];
        let c = polygon[(i + 1) % k];
        (b - a).cross(c - b).dot(n) < -1e-6 * size * size
    })
}

/// Clips a convex polygon to the open half-space `dot(x - origin, n) > 0` (Sutherland–Hodgman,
/// one plane). A polygon lying in the plane clips to nothing.
pub fn clip_to_half_space(polygon: &[Vec3], origin: Vec3, n: Vec3, out: &mut Vec<Vec3>) {
    out.clear();
    let k = polygon.len();
    for i in 0..k {
        let a = polygon[i];
        let b = polygon[(i + 1) % k];
        let da = (a - origin).dot(n);
        let db = (b - origin).dot(n);
        if da > 0.0 {
            out.push(a);
        }
        if (da > 0.0) != (db > 0.0) {
            let t = da / (da - db);
            out.push(a + (b - a) * t);
        }
    }
}

/// An orthonormal basis `(tangent, bitangent)` completing the unit vector `n`
/// (Duff et al. 2017, "Building an orthonormal basis, revisited").
pub fn orthonormal_basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// Maps a point of the unit square to a point of a triangle or a (planar, convex) quad, uniformly
/// in area for triangles and parallelograms (bilinear for other quads).
pub fn sample_cell(corners: &[Vec3], u: f32, v: f32) -> Vec3 {
    match corners.len() {
        3 => {
            let su = u.sqrt();
            corners[0] * (1.0 - su) + corners[1] * (su * (1.0 - v)) + corners[2] * (su * v)
        }
        4 => {
            let bottom = corners[0].lerp(corners[1], u);
            let top = corners[3].lerp(corners[2], u);
            bottom.lerp(top, v)
        }
        _ => {
            // Fan: choose a triangle in proportion to its area.
            let areas: Vec<f32> = (1..corners.len() - 1)
                .map(|i| area(&[corners[0], corners[i], corners[i + 1]]))
                .collect();
            let total: f32 = areas.iter().sum();
            let mut target = u * total;
            for (i, a) in areas.iter().enumerate() {
                if target <= *a || i + 1 == areas.len() {
                    let uu = (target / a.max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
                    return sample_cell(&[corners[0], corners[i + 1], corners[i + 2]], uu, v);
                }
                target -= a;
            }
            corners[0]
        }
    }
}

/// Barycentric (u, v) of `p` in triangle (a, b, c): p ≈ (1 − u − v) a + u b + v c.
pub fn barycentric(a: Vec3, b: Vec3, c: Vec3, p: Vec3) -> (f32, f32) {
    let (e1, e2, d) = (b - a, c - a, p - a);
    let (d11, d12, d22) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
    let (d1, d2) = (d.dot(e1), d.dot(e2));
    let det = d11 * d22 - d12 * d12;
    if det.abs() < 1e-30 {
        return (0.0, 0.0);
    }
    ((d22 * d1 - d12 * d2) / det, (d11 * d2 - d12 * d1) / det)
}

/// Bilinear coordinates (u, v) ∈ [0, 1]² of `p` in the planar quad `q` (the inverse of
/// [`sample_cell`] for quads), by solving the quadratic in v in the quad's plane.
pub fn inverse_bilinear(q: [Vec3; 4], normal: Vec3, p: Vec3) -> (f32, f32) {
    let (t, b) = orthonormal_basis(normal);
    let to2 = |x: Vec3| glam::Vec2::new((x - q[0]).dot(t), (x - q[0]).dot(b));
    let (a, bb, c, d, pp) = (to2(q[0]), to2(q[1]), to2(q[2]), to2(q[3]), to2(p));
    let e = bb - a;
    let f = d - a;
    let g = a - bb + c - d;
    let h = pp - a;
    let cross = |x: glam::Vec2, y: glam::Vec2| x.x * y.y - x.y * y.x;
    let k2 = cross(g, f);
    let k1 = cross(e, f) + cross(h, g);
    let k0 = cross(h, e);
    // Numerically stable roots of k2 v² + k1 v + k0 = 0 (no cancellation when k2 → 0, as for
    // parallelograms): q = −(k1 + sign(k1)·√disc)/2, roots q/k2 and k0/q.
    let disc = (k1 * k1 - 4.0 * k0 * k2).max(0.0).sqrt();
    let q = -0.5 * (k1 + disc.copysign(k1));
    let near = if q != 0.0 { k0 / q } else { 0.0 };
    let far = if k2 != 0.0 { q / k2 } else { f32::INFINITY };
    let v = if (-1e-3..=1.001).contains(&near) || !(-1e-3..=1.001).contains(&far) {
        near
    } else {
        far
    };
    let denom = e + g * v;
    let num = h - f * v;
    let u = if denom.x.abs() > denom.y.abs() {
        num.x / denom.x
    } else {
        num.y / denom.y
    };
    (u.clamp(0.0, 1.0), v.clamp(0.0, 1.0))
}

/// Cosine-weighted direction on the hemisphere around `n` from two uniform numbers in [0, 1)
/// (Malley's method: uniform on the disk, projected up); pdf = cos θ / π.
pub fn cosine_hemisphere(n: Vec3, u1: f32, u2: f32) -> Vec3 {
    let r = u1.sqrt();
    let phi = std::f32::consts::TAU * u2;
    let (t, b) = orthonormal_basis(n);
    let z = (1.0 - u1).max(0.0).sqrt();
    (t * (r * phi.cos()) + b * (r * phi.sin()) + n * z).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_square() -> Vec<Vec3> {
        vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ]
    }

    #[test]
    fn nearest_point_in_a_square_is_the_point_inside_and_the_clamped_point_outside() {
        let square = unit_square();
        let mut reversed = square.clone();
        reversed.reverse();
        for polygon in [&square, &reversed] {
            let inside = Vec3::new(0.3, 0.6, 0.0);
            assert_eq!(nearest_point_in_convex(polygon, inside), inside);
            // Beyond an edge: the foot on that edge; beyond a corner: the corner.
            let edge = nearest_point_in_convex(polygon, Vec3::new(0.25, -2.0, 0.0));
            assert!((edge - Vec3::new(0.25, 0.0, 0.0)).length() < 1e-6, "{edge}");
            let corner = nearest_point_in_convex(polygon, Vec3::new(3.0, 2.0, 0.0));
            assert!((corner - Vec3::new(1.0, 1.0, 0.0)).length() < 1e-6, "{corner}");
        }
    }

    #[test]
    fn square_area_normal_centroid() {
        let s = unit_square();
        assert!((area(&s) - 1.0).abs() < 1e-6);
        assert!((normal(&s).unwrap() - Vec3::Z).length() < 1e-6);
        assert!((centroid(&s) - Vec3::new(0.5, 0.5, 0.0)).length() < 1e-6);
    }

    #[test]
    fn clipping_halves_the_square() {
        let mut out = Vec::new();
        clip_to_half_space(&unit_square(), Vec3::new(0.5, 0.0, 0.0), Vec3::X, &mut out);
        assert!((area(&out) - 0.5).abs() < 1e-6);
    }

    #[test]
    fn basis_is_orthonormal() {
        for n in [Vec3::Z, -Vec3::Z, Vec3::new(0.3, -0.4, 0.5).normalize()] {
            let (t, b) = orthonormal_basis(n);
            assert!(t.dot(b).abs() < 1e-6 && t.dot(n).abs() < 1e-6 && b.dot(n).abs() < 1e-6);
            assert!((t.length() - 1.0).abs() < 1e-5 && (b.length() - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn concave_polygon_is_found() {
        let p = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(1.0, 0.3, 0.0),
            Vec3::new(2.0, 2.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
        ];
        assert_eq!(non_convex_vertex(&p, Vec3::Z), Some(2));
        assert_eq!(non_convex_vertex(&unit_square(), Vec3::Z), None);
    }

    #[test]
    fn inverse_bilinear_inverts_sample_cell() {
        let q = [
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(2.0, 0.1, 1.0),
            Vec3::new(1.6, 1.5, 1.0),
            Vec3::new(-0.2, 1.0, 1.0),
        ];
        let n = normal(&q).unwrap();
        for (u, v) in [(0.1, 0.2), (0.5, 0.5), (0.9, 0.05), (0.0, 1.0), (0.77, 0.91)] {
            let p = sample_cell(&q, u, v);
            let (iu, iv) = inverse_bilinear(q, n, p);
            assert!(
                (iu - u).abs() < 1e-4 && (iv - v).abs() < 1e-4,
                "({u}, {v}) -> ({iu}, {iv})"
            );
        }
    }

    #[test]
    fn cosine_samples_have_the_cosine_mean() {
        // E[cos θ] under pdf cos θ/π is 2/3.
        let n = Vec3::new(0.3, -0.5, 0.8).normalize();
        let k = 64;
        let mut sum = 0.0;
        for i in 0..k {
            for j in 0..k {
                let d = cosine_hemisphere(n, (i as f32 + 0.5) / k as f32, (j as f32 + 0.5) / k as f32);
                assert!(d.dot(n) >= 0.0);
                sum += d.dot(n);
            }
        }
        assert!((sum / (k * k) as f32 - 2.0 / 3.0).abs() < 1e-3);
    }
}
