//! Exact, unoccluded form factor from a differential area to a polygon: Lambert's contour
//! integral (Lambert 1760; in graphics Baum, Rushmeier & Winget 1989; Nusselt's analogue).
//!
//! F(dA → P) = 1/(2π) · Σ_k γ_k · n · (R_k × R_{k+1}) / |R_k × R_{k+1}|,
//! with R_k the unit vectors from the point to the polygon's vertices and γ_k the angle between
//! consecutive ones. The polygon is first clipped to the point's upper hemisphere.

use glam::Vec3;

use crate::geometry::clip_to_half_space;

/// Form factor (dimensionless, in [0, 1]) from a differential area at `point` with unit normal
/// `normal` to the convex polygon `polygon`, without occlusion. Only the part of the polygon
/// above the point's tangent plane counts; the polygon's own facing is ignored (callers cull
/// back faces). `scratch` is reused to avoid allocation in hot loops.
pub fn point_to_polygon(point: Vec3, normal: Vec3, polygon: &[Vec3], scratch: &mut Vec<Vec3>) -> f32 {
    clip_to_half_space(polygon, point, normal, scratch);
    contour_integral(point, normal, scratch)
}

/// The contour integral for a polygon already wholly above the tangent plane.
pub fn contour_integral(point: Vec3, normal: Vec3, polygon: &[Vec3]) -> f32 {
    let k = polygon.len();
    if k < 3 {
        return 0.0;
    }
    // Each vertex's direction once (not twice, as the start and the end of an edge).
    let first = (polygon[0] - point).normalize_or_zero();
    let mut a = first;
    let mut sum = 0.0f64;
    for i in 0..k {
        let b = if i + 1 < k {
            (polygon[i + 1] - point).normalize_or_zero()
        } else {
            first
        };
        let cross = a.cross(b);
        let len = cross.length();
        if len >= 1e-12 {
            let gamma = upper_atan2(len, a.dot(b));
            sum += (gamma * normal.dot(cross) / len) as f64;
        }
        a = b;
    }
    ((sum / (2.0 * std::f64::consts::PI)).abs() as f32).min(1.0)
}

/// atan2(y, x) for y ≥ 0, in [0, π]: the angle between two directions from the length of their
/// cross product and their dot product. atan on [0, 1] is r·P(r²), P of degree 7 interpolating
/// atan(√t)/√t at Chebyshev nodes of t ∈ [0, 1] (relative error 1.2e-7, about f32's rounding;
/// half the cost of libm's `atan2f`, which was a tenth of a hierarchical solve).
fn upper_atan2(y: f32, x: f32) -> f32 {
    const P: [f32; 8] = [
        0.999_999_9,
        -0.333_318_13,
        0.199_669_62,
        -0.140_032_9,
        0.098_688_65,
        -0.058_829_75,
        0.023_780_52,
        -0.004_559_792,
    ];
    let ax = x.abs();
    let (lo, hi) = if y <= ax { (y, ax) } else { (ax, y) };
    if hi <= 0.0 {
        return 0.0;
    }
    let r = lo / hi;
    let t = r * r;
    let p = P.iter().rev().fold(0.0f32, |acc, &c| acc * t + c);
    let mut angle = r * p;
    if y > ax {
        angle = std::f32::consts::FRAC_PI_2 - angle;
    }
    if x < 0.0 {
        angle = std::f32::consts::PI - angle;
    }
    angle
}

/// Area-to-area form factor F(A → B) by Gauss–Legendre quadrature of [`point_to_polygon`]
/// over `a` (`order × order` points per triangle of a fan of `a`). Converges quickly for
/// separated polygons, slowly (logarithmic singularity) for polygons sharing an edge.
pub fn polygon_to_polygon(a: &[Vec3], b: &[Vec3], order: usize) -> f64 {
    let normal_a = crate::geometry::normal(a).unwrap_or(Vec3::Z);
    let (nodes, weights) = gauss_legendre(order);
    let mut scratch = Vec::new();
    let mut integral = 0.0f64;
    let mut total_area = 0.0f64;
    for t in 1..a.len() - 1 {
        let (p0, p1, p2) = (a[0], a[t], a[t + 1]);
        let tri_area = 0.5 * (p1 - p0).cross(p2 - p0).length() as f64;
        total_area += tri_area;
        // Collapsed square (Duffy) map: (u, v) ∈ [0,1]² → p0 + u(p1 - p0) + uv(p2 - p1), Jacobian 2·area·u.
        for (i, &u) in nodes.iter().enumerate() {
            for (j, &v) in nodes.iter().enumerate() {
                let p = p0 + (p1 - p0) * u as f32 + (p2 - p1) * (u * v) as f32;
                let f = point_to_polygon(p, normal_a, b, &mut scratch) as f64;
                integral += weights[i] * weights[j] * 2.0 * tri_area * u * f;
            }
        }
    }
    integral / total_area
}

/// Gauss–Legendre nodes and weights on [0, 1] (Golub–Welsch free: Newton on P_n).
pub fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut nodes = Vec::with_capacity(n);
    let mut weights = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pn1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (x * pn - pn1) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        nodes.push(0.5 * (1.0 - x));
        weights.push(1.0 / ((1.0 - x * x) * dp * dp));
    }
    (nodes, weights)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::catalogue;

    fn square(z: f32) -> Vec<Vec3> {
        vec![
            Vec3::new(0.0, 0.0, z),
            Vec3::new(1.0, 0.0, z),
            Vec3::new(1.0, 1.0, z),
            Vec3::new(0.0, 1.0, z),
        ]
    }

    #[test]
    fn upper_atan2_matches_the_library_to_f32_rounding() {
        // Against f64 atan2 over all quadrants of the upper half plane, near 0, π/2 and π:
        // within 4e-7 rad absolute (a few f32 ulps of π) and 4e-7 relative for small angles.
        let mut worst_abs = 0.0f64;
        let mut worst_rel = 0.0f64;
        for i in 0..=2000 {
            let phi = std::f64::consts::PI * i as f64 / 2000.0;
            for scale in [1e-6f64, 1.0, 3e5] {
                let (y, x) = ((phi.sin() * scale).max(0.0) as f32, (phi.cos() * scale) as f32);
                let exact = (y as f64).atan2(x as f64);
                let got = upper_atan2(y, x) as f64;
                worst_abs = worst_abs.max((got - exact).abs());
                if exact > 0.0 && exact < 0.5 {
                    worst_rel = worst_rel.max((got - exact).abs() / exact);
                }
            }
        }
        for tiny in [1e-30f32, 1e-12, 1e-6] {
            let got = upper_atan2(tiny, 1.0) as f64;
            worst_rel = worst_rel.max((got - tiny as f64).abs() / tiny as f64);
        }
        assert!(worst_abs < 4e-7, "worst absolute error {worst_abs}");
        assert!(worst_rel < 4e-7, "worst relative error {worst_rel}");
        assert_eq!(upper_atan2(0.0, 0.0), 0.0);
        assert_eq!(upper_atan2(0.0, -1.0), std::f32::consts::PI);
    }

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        let (x, w) = gauss_legendre(5);
        // Exact for degree ≤ 9: ∫₀¹ t⁹ dt = 0.1.
        let s: f64 = x.iter().zip(&w).map(|(x, w)| w * x.powi(9)).sum();
        assert!((s - 0.1).abs() < 1e-13, "{s}");
    }

    #[test]
    fn point_to_coaxial_disk_matches_closed_form() {
        // Differential area to a coaxial disk of radius r at height h: F = r²/(r² + h²).
        // The disk is an inscribed regular n-gon, so its factor lies between that of the disk of
        // the n-gon's inradius r·cos(π/n) and the disk of radius r.
        let (r, h, n) = (0.7f32, 1.3f32, 256);
        let polygon: Vec<Vec3> = (0..n)
            .map(|k| {
                let a = std::f32::consts::TAU * k as f32 / n as f32;
                Vec3::new(r * a.cos(), r * a.sin(), h)
            })
            .collect();
        let f = point_to_polygon(Vec3::ZERO, Vec3::Z, &polygon, &mut Vec::new()) as f64;
        let upper = catalogue::point_to_coaxial_disk(r as f64, h as f64);
        let lower = catalogue::point_to_coaxial_disk(r as f64 * (std::f64::consts::PI / n as f64).cos(), h as f64);
        assert!(f <= upper + 1e-6 && f >= lower - 1e-6, "{lower} ≤ {f} ≤ {upper}");
    }

    #[test]
    fn opposed_unit_squares_match_the_catalogue() {
        // Catalogue (Howell C-11): two directly opposed unit squares 1 apart, F = 0.19982.
        let f = polygon_to_polygon(
            &square(0.0),
            &{
                let mut s = square(1.0);
                s.reverse();
                s
            },
            8,
        );
        let exact = catalogue::parallel_rectangles(1.0, 1.0, 1.0);
        assert!((exact - 0.19982).abs() < 1e-5, "closed form {exact}");
        // Smooth integrand: 8×8 Gauss points per triangle are good to ~1e-6; f32 kernels ~1e-6.
        assert!((f - exact).abs() < 2e-5, "quadrature {f} vs {exact}");
    }

    #[test]
    fn perpendicular_squares_sharing_an_edge_match_the_catalogue() {
        // Catalogue (Howell C-14): perpendicular unit squares with a common edge, F = 0.20004.
        let floor = square(0.0);
        let wall = vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 0.0),
        ];
        let exact = catalogue::perpendicular_rectangles(1.0, 1.0, 1.0);
        assert!((exact - 0.20004).abs() < 1e-5, "closed form {exact}");
        let f = polygon_to_polygon(&floor, &wall, 24);
        // The integrand has a log singularity at the shared edge; 24 points leave ~1e-4.
        assert!((f - exact).abs() < 3e-4, "quadrature {f} vs {exact}");
    }

    #[test]
    fn reciprocity_of_area_factors() {
        // A_i F_ij = A_j F_ji for a unit square and a tilted rectangle (areas 1 and 0.5).
        let a = square(0.0);
        let b = vec![
            Vec3::new(0.2, 0.3, 1.0),
            Vec3::new(0.2, 1.3, 1.4),
            Vec3::new(0.7, 1.3, 1.4),
            Vec3::new(0.7, 0.3, 1.0),
        ];
        let area_b = crate::geometry::area(&b) as f64;
        let fab = polygon_to_polygon(&a, &b, 10);
        let fba = polygon_to_polygon(&b, &a, 10);
        assert!(
            (fab * 1.0 - fba * area_b).abs() < 1e-5 * fab,
            "{fab} vs {}",
            fba * area_b
        );
    }

    #[test]
    fn whole_hemisphere_of_a_closed_cube_sums_to_one() {
        // From a point on the floor of a closed unit cube the five other faces fill its hemisphere.
        let p = Vec3::new(0.3, 0.6, 0.0);
        let faces = crate::scene::primitives::box_faces(Vec3::ZERO, Vec3::ONE, true);
        let sum: f32 = faces
            .iter()
            .map(|f| point_to_polygon(p, Vec3::Z, &f.polygon, &mut Vec::new()))
            .sum();
        assert!((sum - 1.0).abs() < 1e-5, "{sum}");
    }
}
