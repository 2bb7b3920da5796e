//! Direct light for the ray-traced passes: emitting surfaces (area lights) and point/spot lights.
//!
//! Diffuse direct irradiance from an area light is its exitance times the exact point-to-polygon
//! form factor times stratified shadow-ray visibility (the same estimator as the ray-cast form
//! factors, so direct light in the image matches the radiosity solve's first bounce).

use glam::Vec3;
use rand::Rng;

use crate::color::Rgb;
use crate::form_factor::{point_light, ray_cast::Source};
use crate::geometry;
use crate::prepared::{PreparedScene, SurfaceId};

/// A point sampled on an emitting surface.
#[derive(Clone, Copy, Debug)]
pub struct EmitterSample {
    pub point: Vec3,
    pub normal: Vec3,
    /// Emitted radiance L_e = E/π, W/(m²·sr).
    pub radiance: Rgb,
    /// Probability density of this point per unit area, including the choice of emitter, 1/m².
    pub pdf_area: f32,
    pub surface: SurfaceId,
}

/// The scene's light sources, ready for sampling.
pub struct Lights<'a> {
    scene: &'a PreparedScene,
    /// Emitting surfaces and the cumulative distribution of their power.
    emitters: Vec<SurfaceId>,
    cdf: Vec<f32>,
    /// Probability of choosing each emitter (by power), same order as `emitters`.
    choice: Vec<f32>,
    epsilon: f32,
}

impl<'a> Lights<'a> {
    pub fn new(scene: &'a PreparedScene) -> Self {
        let mut emitters = Vec::new();
        let mut power = Vec::new();
        for (i, s) in scene.surfaces.iter().enumerate() {
            let e = scene.materials[s.material.0 as usize].emission;
            let p = crate::solve::power_of(e) * s.area;
            if p > 0.0 {
                emitters.push(SurfaceId(i as u32));
                power.push(p);
            }
        }
        let total: f32 = power.iter().sum();
        let choice: Vec<f32> = power.iter().map(|p| p / total).collect();
        let mut acc = 0.0;
        let cdf = choice
            .iter()
            .map(|c| {
                acc += c;
                acc
            })
            .collect();
        Lights {
            scene,
            emitters,
            cdf,
            choice,
            epsilon: scene.ray_offset(),
        }
    }

    /// The emitting surfaces.
    pub fn emitters(&self) -> &[SurfaceId] {
        &self.emitters
    }

    /// Whether the segment from `from` (offset along `n`) to `to` is unblocked.
    pub fn visible(&self, from: Vec3, n: Vec3, to: Vec3) -> bool {
        let origin = from + n * self.epsilon;
        let d = to - origin;
        let dist = d.length();
        dist <= 2.0 * self.epsilon || !self.scene.caster.occluded(origin, d / dist, dist - 2.0 * self.epsilon)
    }

    /// Diffuse direct irradiance at `x` with unit normal `n`, W/m²: every area light by exact
    /// form factor × visibility from `strata²` shadow rays, every point/spot light by
    /// I(ω)·cos θ / r² with one shadow ray (sharp shadows).
    pub fn irradiance(&self, x: Vec3, n: Vec3, strata: u32, rng: &mut impl Rng) -> Rgb {
        self.area_irradiance(x, n, strata, rng) + self.point_irradiance(x, n)
    }

    /// The area lights' part of [`Lights::irradiance`].
    pub fn area_irradiance(&self, x: Vec3, n: Vec3, strata: u32, rng: &mut impl Rng) -> Rgb {
        let source = Source {
            caster: self.scene.caster.as_ref(),
            strata: strata.max(1),
            epsilon: self.epsilon,
            adaptive: false,
        };
        let mut scratch = Vec::new();
        let mut sum = Rgb::ZERO;
        for s in &self.emitters {
            let surface = &self.scene.surfaces[s.0 as usize];
            let m = &self.scene.materials[surface.material.0 as usize];
            let (f, _) = source.point_to_polygon(x, n, &surface.vertices, surface.normal, rng, &mut scratch);
            sum += m.emission * f;
        }
        sum
    }

    /// The point and spot lights' part of [`Lights::irradiance`].
    pub fn point_irradiance(&self, x: Vec3, n: Vec3) -> Rgb {
        self.scene
            .lights
            .iter()
            .map(|l| point_light::irradiance(l, x, n, self.scene.caster.as_ref(), self.epsilon))
            .sum()
    }

    /// A point on an emitter, the emitter chosen in proportion to its power and the point
    /// uniformly over its area. `u` holds three uniform numbers in [0, 1).
    pub fn sample_emitter(&self, u: [f32; 3]) -> Option<EmitterSample> {
        if self.emitters.is_empty() {
            return None;
        }
        let k = self.cdf.partition_point(|c| *c < u[0]).min(self.emitters.len() - 1);
        let id = self.emitters[k];
        let s = &self.scene.surfaces[id.0 as usize];
        let point = sample_polygon(&s.vertices, u[1], u[2]);
        Some(EmitterSample {
            point,
            normal: s.normal,
            radiance: self.scene.materials[s.material.0 as usize].emission / std::f32::consts::PI,
            pdf_area: self.choice[k] / s.area,
            surface: id,
        })
    }

    /// The area density [`Lights::sample_emitter`] gives to points of surface `s`, 1/m².
    pub fn emitter_pdf_area(&self, s: SurfaceId) -> f32 {
        match self.emitters.iter().position(|e| *e == s) {
            Some(k) => self.choice[k] / self.scene.surfaces[s.0 as usize].area,
            None => 0.0,
        }
    }
}

/// A uniformly distributed point of a convex polygon (fan triangle chosen by area).
pub fn sample_polygon(polygon: &[Vec3], u: f32, v: f32) -> Vec3 {
    if polygon.len() == 3 {
        return geometry::sample_cell(polygon, u, v);
    }
    // Quads too go through the fan, so non-parallelograms are sampled uniformly as well.
    let areas: Vec<f32> = (1..polygon.len() - 1)
        .map(|i| geometry::area(&[polygon[0], polygon[i], polygon[i + 1]]))
        .collect();
    let total: f32 = areas.iter().sum();
    let mut target = u * total;
    for (i, a) in areas.iter().enumerate() {
        if target < *a || i + 1 == areas.len() {
            let uu = (target / a.max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
            return geometry::sample_cell(&[polygon[0], polygon[i + 1], polygon[i + 2]], uu, v);
        }
        target -= a;
    }
    polygon[0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::*;
    use rand::SeedableRng;

    /// A floor with a point light 2 m above it and a tiny, dim emitter far away (scenes need one
    /// surface emitter or light; here the light suffices).
    fn point_light_scene(spot: bool) -> SceneDescription {
        let light = if spot {
            LightDesc::Spot {
                name: "spot".into(),
                position: [0.0, 2.0, 0.0],
                look_at: [0.0, 0.0, 0.0],
                power: Some([10.0, 20.0, 30.0]),
                lumens: None,
                candela: None,
                color: None,
                cone_deg: 40.0,
                falloff_deg: Some(20.0),
            }
        } else {
            crate::testing::point_light([0.0, 2.0, 0.0], [10.0, 20.0, 30.0])
        };
        let floor = MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]);
        crate::testing::floor_scene(floor, 3.0, vec![], vec![], vec![light])
    }

    #[test]
    fn point_light_irradiance_is_intensity_cos_over_r_squared() {
        let scene = crate::testing::prepare(&point_light_scene(false));
        let lights = Lights::new(&scene);
        let intensity = Rgb::new(10.0, 20.0, 30.0) / (4.0 * std::f32::consts::PI);
        let mut rng = rand_pcg::Pcg32::seed_from_u64(1);
        for (x, z) in [(0.0f32, 0.0f32), (1.0, 0.5), (-2.5, 2.0)] {
            let p = Vec3::new(x, 0.0, z);
            let r2 = x * x + z * z + 4.0;
            let expected = intensity * (2.0 / r2.sqrt()) / r2;
            let got = lights.irradiance(p, Vec3::Y, 4, &mut rng);
            assert!(
                (got - expected).length() < 1e-5 * expected.length(),
                "{p}: {got} vs {expected}"
            );
        }
    }

    #[test]
    fn spot_light_emits_its_power_and_cuts_off_at_the_cone() {
        let scene = crate::testing::prepare(&point_light_scene(true));
        let light = &scene.lights[0];
        let cone = light.spot.unwrap();
        // ∫ I(ω) dω = power: midpoint quadrature over θ of 2π sin θ · profile.
        let n = 20000;
        let omega: f64 = (0..n)
            .map(|k| {
                let th = (k as f64 + 0.5) / n as f64 * std::f64::consts::PI;
                let dir = (cone.axis * th.cos() as f32 + Vec3::X * th.sin() as f32).normalize();
                std::f64::consts::TAU * th.sin() * cone.profile(dir) as f64 * std::f64::consts::PI / n as f64
            })
            .sum();
        assert!(
            (omega as f32 - cone.solid_angle()).abs() < 1e-4,
            "{omega} vs {}",
            cone.solid_angle()
        );
        // Outside the 40° cone the floor is dark.
        let lights = Lights::new(&scene);
        let outside = Vec3::new(2.0 * 45f32.to_radians().tan(), 0.0, 0.0);
        assert_eq!(lights.point_irradiance(outside, Vec3::Y), Rgb::ZERO);
        let inside = Vec3::new(2.0 * 10f32.to_radians().tan(), 0.0, 0.0);
        let r2 = inside.length_squared() + 4.0;
        let expected = light.intensity * (2.0 / r2.sqrt()) / r2;
        assert!((lights.point_irradiance(inside, Vec3::Y) - expected).length() < 1e-5 * expected.length());
    }

    #[test]
    fn emitter_samples_are_uniform_with_the_right_density() {
        let scene = crate::testing::prepare(&crate::testing::closed_room(0.5));
        let lights = Lights::new(&scene);
        let s = lights.sample_emitter([0.3, 0.2, 0.7]).unwrap();
        // One emitter of 0.3 × 0.3 m²: density 1/0.09.
        assert!((s.pdf_area - 1.0 / 0.09).abs() < 1e-3);
        assert!((s.pdf_area - lights.emitter_pdf_area(s.surface)).abs() < 1e-6);
    }
}
