//! Pure kernels of specular optics, shared by the ray-traced passes (cosine-weighted hemisphere
//! sampling is [`crate::geometry::cosine_hemisphere`]).
//! Directions are unit vectors; `incident` points toward the surface, results away from it.

use glam::Vec3;

/// Mirror reflection of `incident` about the unit normal `n` (law of reflection).
pub fn reflect(incident: Vec3, n: Vec3) -> Vec3 {
    incident - 2.0 * incident.dot(n) * n
}

/// Refraction of `incident` through a surface with unit normal `n` facing the incident side,
/// from index `eta_i` into `eta_t` (Snell's law, η_i sin θ_i = η_t sin θ_t); `None` past the
/// critical angle (total internal reflection).
pub fn refract(incident: Vec3, n: Vec3, eta_i: f32, eta_t: f32) -> Option<Vec3> {
    let eta = eta_i / eta_t;
    let cos_i = -incident.dot(n);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t > 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((eta * incident + (eta * cos_i - cos_t) * n).normalize())
}

/// Unpolarised Fresnel reflectance of a dielectric interface for incidence cosine `cos_i`
/// (≥ 0), from index `eta_i` into `eta_t`: the mean of the s- and p-polarised reflectances.
/// Returns 1 for total internal reflection.
pub fn fresnel_dielectric(cos_i: f32, eta_i: f32, eta_t: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin_t = eta_i / eta_t * (1.0 - cos_i * cos_i).max(0.0).sqrt();
    if sin_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin_t * sin_t).max(0.0).sqrt();
    let r_s = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
    let r_p = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
    0.5 * (r_s * r_s + r_p * r_p)
}

/// Modified (energy-normalised) Phong lobe value for exponent `exponent` between the mirror
/// direction `mirror` and `direction`: (n + 2)/(2π) · cosⁿ α (Lafortune & Willems 1994).
pub fn phong_lobe(mirror: Vec3, direction: Vec3, exponent: f32) -> f32 {
    let c = mirror.dot(direction).max(0.0);
    (exponent + 2.0) / std::f32::consts::TAU * c.powf(exponent)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_keeps_the_angle_and_the_plane() {
        let n = Vec3::Z;
        let i = Vec3::new(0.6, 0.0, -0.8);
        let r = reflect(i, n);
        assert!((r - Vec3::new(0.6, 0.0, 0.8)).length() < 1e-6);
        // Angle of incidence equals angle of reflection, and r lies in the plane of i and n.
        assert!(((-i).dot(n) - r.dot(n)).abs() < 1e-6);
        assert!(i.cross(n).dot(r).abs() < 1e-6);
    }

    #[test]
    fn refraction_obeys_snell_and_total_internal_reflection_past_critical() {
        let n = Vec3::Z;
        for deg in [0.0f32, 10.0, 30.0, 60.0, 85.0] {
            let th = deg.to_radians();
            let i = Vec3::new(th.sin(), 0.0, -th.cos());
            let t = refract(i, n, 1.0, 1.5).unwrap();
            let sin_t = t.cross(-n).length();
            assert!((1.0 * th.sin() - 1.5 * sin_t).abs() < 1e-5, "{deg}°");
            assert!(t.z < 0.0, "goes through");
        }
        // From glass to air the critical angle is asin(1/1.5) = 41.81°.
        let critical = (1.0f32 / 1.5).asin();
        for (th, tir) in [(critical - 0.01, false), (critical + 0.01, true)] {
            let i = Vec3::new(th.sin(), 0.0, -th.cos());
            assert_eq!(refract(i, n, 1.5, 1.0).is_none(), tir);
            assert_eq!(fresnel_dielectric(th.cos(), 1.5, 1.0) == 1.0, tir);
        }
    }

    #[test]
    fn fresnel_at_normal_incidence_and_brewster() {
        // Normal incidence: ((n1 − n2)/(n1 + n2))² = 0.04 for glass.
        assert!((fresnel_dielectric(1.0, 1.0, 1.5) - 0.04).abs() < 1e-6);
        // Brewster's angle atan(n2/n1): p-polarised reflectance vanishes, so the unpolarised
        // value is half the s-polarised one, R_s = sin²(θ_i − θ_t)/sin²(θ_i + θ_t).
        let tb = 1.5f32.atan();
        let tt = (tb.sin() / 1.5).asin();
        let rs = ((tb - tt).sin() / (tb + tt).sin()).powi(2);
        assert!((fresnel_dielectric(tb.cos(), 1.0, 1.5) - 0.5 * rs).abs() < 1e-5);
        // Grazing incidence reflects everything.
        assert!(fresnel_dielectric(0.0, 1.0, 1.5) > 0.999);
    }
}
