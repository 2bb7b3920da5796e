//! Unbiased path tracing with next-event estimation: the complete L(D|S)*E reference against
//! which the radiosity renders (which capture only L D* E) are judged.
//!
//! The estimator solves the rendering equation (Kajiya 1986),
//!
//! L(x, ω_o) = L_e(x, ω_o) + ∫ f(x, ω_i, ω_o) L(x', −ω_i) cos θ_i dω_i,
//!
//! by a random walk from the camera. At each surface vertex:
//!
//! * **Next-event estimation** (direct light): every point/spot light is connected by a shadow
//!   ray (delta lights can only be reached this way), and one point on an emitting surface is
//!   sampled by [`Lights::sample_emitter`] (emitter by power, point uniform in area), its area
//!   density converted to solid angle, p_ω = p_A · r² / cos θ_y. Only the non-delta part of the
//!   BSDF (Lambertian ρ/π plus the Phong lobe) is evaluated there.
//! * **Continuation**: one scattering component is chosen at random in proportion to its
//!   weight (diffuse ρ, Phong strength, mirror colour, dielectric transmittance, each by its
//!   largest channel); the remaining probability is absorption, which ends the path. Diffuse and
//!   Phong together form one mixture whose direction density is
//!   p(ω) = P_d cos θ/π + P_s p_Phong(ω); mirror and dielectric are delta reflections/refractions.
//! * **Emission found by the continuation** is added with weight 1 after a delta bounce or
//!   from the camera. After a diffuse/Phong bounce it is either skipped
//!   ([`LightStrategy::NextEvent`], since next-event estimation already counted it) or
//!   weighted by the power heuristic against the light-sampling density
//!   ([`LightStrategy::Mis`], Veach & Guibas 1995; Veach 1997 ch. 9). Both are unbiased: for every
//!   path the weights of the strategies that can produce it sum to one.
//!
//! Surfaces are one-sided for emission, diffuse, Phong and mirror reflection: a ray arriving at
//! the back of a surface sees no emission and is absorbed unless the surface transmits.
//! Dielectrics (transmission > 0) work from both sides; entering from the front goes from index 1
//! into `ior`. Refraction scales radiance by (η_i/η_t)² (radiance/η² is what is conserved across
//! an interface; Veach 1997 §5.2), which cancels for a closed object seen and lit from outside.
//!
//! Termination: absorption in the component choice, Russian roulette on the path throughput after
//! [`ROULETTE_DEPTH`] bounces (both unbiased), and a hard cap of `max_depth` scattering vertices
//! (the only bias: light that needs more bounces is lost; with albedo a it is a fraction of
//! order a^(max_depth+1) of the total).
//!
//! Convergence: each pixel's estimate is the mean of `samples_per_pixel` independent paths, so its
//! standard error (reported per pixel by [`pixels::render`]) falls as 1/√spp; quadrupling the
//! samples halves [`pixels::Estimate::mean_relative_error`].

use std::f32::consts::{PI, TAU};

use glam::Vec3;
use rand::Rng;

use super::lights::Lights;
use super::optics;
use super::pixels::{self, Estimate};
use super::trace;
use crate::color::Rgb;
use crate::geometry::{cosine_hemisphere, orthonormal_basis};
use crate::prepared::{Camera, Material, PreparedScene};

/// Bounces after which Russian roulette on the throughput starts.
pub const ROULETTE_DEPTH: u32 = 3;

/// Settings of a path-traced render.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathSettings {
    /// Paths per pixel (rounded up to a square for stratified pixel jitter).
    pub samples_per_pixel: u32,
    /// Largest number of scattering vertices along a path; 0 shows emitters only, 1 direct light.
    pub max_depth: u32,
    /// Seed of every random choice; same seed, same image (independent of thread count).
    pub seed: u64,
    /// Pixel reconstruction filter of the jittered samples.
    pub filter: crate::render::filter::Filter,
}

impl Default for PathSettings {
    fn default() -> Self {
        PathSettings {
            samples_per_pixel: 64,
            max_depth: 16,
            seed: 1,
            filter: crate::render::filter::Filter::pixel_box(),
        }
    }
}

/// How emission reached by a diffuse/Phong continuation is combined with next-event estimation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LightStrategy {
    /// Multiple importance sampling, power heuristic (β = 2) between light and BSDF sampling.
    #[default]
    Mis,
    /// Next-event estimation only: emission found by a diffuse/Phong continuation is skipped.
    NextEvent,
}

/// The path tracer for one prepared scene.
pub struct PathTracer<'a> {
    scene: &'a PreparedScene,
    lights: Lights<'a>,
    epsilon: f32,
    strategy: LightStrategy,
}

/// How the ray arriving at a vertex was generated: decides the weight of emission found there.
#[derive(Clone, Copy, Debug)]
enum Arrival {
    /// From the camera or a delta (mirror, dielectric) bounce: emission counts in full.
    Delta,
    /// From the diffuse/Phong mixture with this solid-angle density, 1/sr.
    Glossy(f32),
}

impl<'a> PathTracer<'a> {
    pub fn new(scene: &'a PreparedScene) -> Self {
        PathTracer {
            scene,
            lights: Lights::new(scene),
            epsilon: scene.ray_offset(),
            strategy: LightStrategy::default(),
        }
    }

    /// The same tracer with another way of combining light and BSDF sampling.
    pub fn with_strategy(mut self, strategy: LightStrategy) -> Self {
        self.strategy = strategy;
        self
    }

    /// Renders the camera's view: mean radiance and its standard error per pixel, W/(m²·sr).
    pub fn render(&self, camera: &Camera, width: u32, height: u32, settings: &PathSettings) -> Estimate {
        let depth = settings.max_depth;
        pixels::render(
            camera,
            width,
            height,
            settings.samples_per_pixel,
            0,
            settings.seed,
            &settings.filter,
            |o, d, rng| self.radiance_to_depth(o, d, depth, rng),
        )
    }

    /// Renders `passes` independent passes of `settings.samples_per_pixel` each (seeds
    /// `seed, seed + 1, …`), calling `callback(pass, estimate)` with the running combination after
    /// each, and returns the final one. The combined standard error falls as 1/√(passes).
    pub fn render_progressive(
        &self,
        camera: &Camera,
        width: u32,
        height: u32,
        settings: &PathSettings,
        passes: u32,
        mut callback: impl FnMut(u32, &Estimate),
    ) -> Estimate {
        let pass_settings = |pass: u32| PathSettings {
            seed: settings.seed.wrapping_add(pass as u64),
            ..*settings
        };
        let mut total = self.render(camera, width, height, &pass_settings(0));
        callback(0, &total);
        for pass in 1..passes {
            let e = self.render(camera, width, height, &pass_settings(pass));
            total = combine(&total, &e);
            callback(pass, &total);
        }
        total
    }

    /// Radiance arriving at `origin` from `direction` (toward the scene), W/(m²·sr), one random
    /// path of at most the default [`PathSettings::max_depth`] bounces.
    pub fn radiance(&self, origin: Vec3, direction: Vec3, rng: &mut impl Rng) -> Rgb {
        self.radiance_to_depth(origin, direction, PathSettings::default().max_depth, rng)
    }

    /// [`PathTracer::radiance`] with at most `max_depth` scattering vertices.
    pub fn radiance_to_depth(&self, origin: Vec3, direction: Vec3, max_depth: u32, rng: &mut impl Rng) -> Rgb {
        let mut sum = Rgb::ZERO;
        let mut beta = Rgb::ONE;
        let (mut o, mut d) = (origin, direction);
        let mut arrival = Arrival::Delta;
        for bounce in 0..=max_depth {
            let Some(hit) = trace::closest_surface(self.scene, o, d) else {
                break;
            };
            let m = hit.material;
            if hit.front && m.emission.max_element() > 0.0 {
                let weight = match (arrival, self.strategy) {
                    (Arrival::Delta, _) => 1.0,
                    (Arrival::Glossy(_), LightStrategy::NextEvent) => 0.0,
                    (Arrival::Glossy(pdf_bsdf), LightStrategy::Mis) => {
                        let cos_y = -hit.normal.dot(d);
                        let pdf_light =
                            solid_angle_pdf(self.lights.emitter_pdf_area(hit.surface), hit.t * hit.t, cos_y);
                        power_heuristic(pdf_bsdf, pdf_light)
                    }
                };
                sum += beta * m.emission * (weight / PI);
            }
            if bounce == max_depth {
                break;
            }
            let n = hit.facing_normal();
            let lobes = Lobes::of(m, hit.front);
            let mirror_dir = optics::reflect(d, n);
            if lobes.glossy() > 0.0 {
                sum += beta * self.direct_light(hit.point, n, mirror_dir, m, &lobes, rng);
            }
            let Some((next, weight, next_arrival)) = self.scatter(d, n, hit.front, mirror_dir, m, &lobes, rng) else {
                break;
            };
            beta *= weight;
            if !beta.is_finite() || beta.max_element() <= 0.0 {
                break;
            }
            if bounce + 1 >= ROULETTE_DEPTH {
                let q = beta.max_element().min(1.0);
                if rng.random::<f32>() >= q {
                    break;
                }
                beta /= q;
            }
            let side = if next.dot(hit.normal) > 0.0 {
                hit.normal
            } else {
                -hit.normal
            };
            o = hit.point + side * self.epsilon;
            d = next;
            arrival = next_arrival;
        }
        if sum.is_finite() { sum } else { Rgb::ZERO }
    }

    /// Chooses a scattering component and samples the next direction: `(direction, throughput
    /// weight f·cos/p divided by the choice probability, how it arrives)`, or `None` when the
    /// path is absorbed.
    #[allow(clippy::too_many_arguments)]
    fn scatter(
        &self,
        d: Vec3,
        n: Vec3,
        front: bool,
        mirror_dir: Vec3,
        m: &Material,
        lobes: &Lobes,
        rng: &mut impl Rng,
    ) -> Option<(Vec3, Rgb, Arrival)> {
        let u = rng.random::<f32>();
        let (u1, u2) = (rng.random::<f32>(), rng.random::<f32>());
        let glossy = lobes.glossy();
        if u < glossy {
            let wi = if u < lobes.diffuse {
                cosine_hemisphere(n, u1, u2)
            } else {
                sample_phong(mirror_dir, m.specular_exponent, u1, u2)
            };
            let cos = wi.dot(n);
            if cos <= 0.0 {
                return None;
            }
            let pdf = lobes.glossy_pdf(n, mirror_dir, wi, m.specular_exponent);
            if pdf.is_nan() || pdf <= 0.0 {
                return None;
            }
            Some((wi, glossy_brdf(m, mirror_dir, wi) * (cos / pdf), Arrival::Glossy(pdf)))
        } else if u < glossy + lobes.mirror {
            Some((mirror_dir, m.mirror / lobes.mirror, Arrival::Delta))
        } else if u < glossy + lobes.mirror + lobes.dielectric {
            let (eta_i, eta_t) = if front { (1.0, m.ior) } else { (m.ior, 1.0) };
            let weight = m.transmission / lobes.dielectric;
            let fresnel = optics::fresnel_dielectric(-d.dot(n), eta_i, eta_t);
            // The Fresnel choice between reflection and refraction cancels the Fresnel factor.
            if u1 >= fresnel
                && let Some(t) = optics::refract(d, n, eta_i, eta_t)
            {
                let scale = (eta_i / eta_t) * (eta_i / eta_t);
                return Some((t, weight * scale, Arrival::Delta));
            }
            Some((mirror_dir, weight, Arrival::Delta))
        } else {
            None
        }
    }

    /// Next-event estimate of the direct light reflected by the non-delta BSDF at `x` (front
    /// normal `n`) toward the viewer, W/(m²·sr): every point/spot light, plus one emitter sample.
    fn direct_light(&self, x: Vec3, n: Vec3, mirror_dir: Vec3, m: &Material, lobes: &Lobes, rng: &mut impl Rng) -> Rgb {
        let mut sum = Rgb::ZERO;
        for light in &self.scene.lights {
            let to = light.position - x;
            let r2 = to.length_squared();
            if r2 <= 0.0 {
                continue;
            }
            let w = to / r2.sqrt();
            let cos = n.dot(w);
            if cos <= 0.0 || !self.lights.visible(x, n, light.position) {
                continue;
            }
            sum += glossy_brdf(m, mirror_dir, w) * light.intensity_toward(-w) * (cos / r2);
        }
        let u = [rng.random::<f32>(), rng.random::<f32>(), rng.random::<f32>()];
        if let Some(s) = self.lights.sample_emitter(u) {
            let to = s.point - x;
            let d2 = to.length_squared();
            let w = to / d2.sqrt();
            let (cos_x, cos_y) = (n.dot(w), -s.normal.dot(w));
            if d2 > 0.0 && cos_x > 0.0 && cos_y > 0.0 && s.pdf_area > 0.0 && self.lights.visible(x, n, s.point) {
                let pdf_light = solid_angle_pdf(s.pdf_area, d2, cos_y);
                let weight = match self.strategy {
                    LightStrategy::NextEvent => 1.0,
                    LightStrategy::Mis => {
                        power_heuristic(pdf_light, lobes.glossy_pdf(n, mirror_dir, w, m.specular_exponent))
                    }
                };
                sum += glossy_brdf(m, mirror_dir, w) * s.radiance * (cos_x * weight / pdf_light);
            }
        }
        sum
    }
}

/// Probabilities of choosing each scattering component at a vertex: proportional to each
/// component's largest channel, scaled down only if they sum past 1. Absorption takes the rest.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lobes {
    pub diffuse: f32,
    pub phong: f32,
    pub mirror: f32,
    pub dielectric: f32,
}

impl Lobes {
    /// The component probabilities of material `m` hit from the front (`front`) or the back
    /// (where only a dielectric scatters).
    pub fn of(m: &Material, front: bool) -> Self {
        let side = if front { 1.0 } else { 0.0 };
        let w = [
            side * m.reflectance.max_element().max(0.0),
            side * m.specular.max(0.0),
            side * m.mirror.max_element().max(0.0),
            m.transmission.max_element().max(0.0),
        ];
        let scale = 1.0 / w.iter().sum::<f32>().max(1.0);
        Lobes {
            diffuse: w[0] * scale,
            phong: w[1] * scale,
            mirror: w[2] * scale,
            dielectric: w[3] * scale,
        }
    }

    /// Probability of choosing the diffuse/Phong mixture.
    pub fn glossy(&self) -> f32 {
        self.diffuse + self.phong
    }

    /// Solid-angle density, 1/sr, with which the continuation produces direction `wi` above the
    /// surface (normal `n`) through the diffuse/Phong mixture: P_d cos θ/π + P_s p_Phong(wi).
    pub fn glossy_pdf(&self, n: Vec3, mirror_dir: Vec3, wi: Vec3, exponent: f32) -> f32 {
        let cos = n.dot(wi).max(0.0);
        let mut p = self.diffuse * cos / PI;
        if self.phong > 0.0 {
            p += self.phong * phong_pdf(mirror_dir, wi, exponent);
        }
        p
    }
}

/// The non-delta BSDF of a material's front side, 1/sr: Lambertian ρ/π plus the modified
/// Phong lobe `specular · (n + 2)/(2π) cosⁿ α` (Lafortune & Willems 1994), α the angle between
/// `wi` and the mirror direction of the viewing ray.
pub fn glossy_brdf(m: &Material, mirror_dir: Vec3, wi: Vec3) -> Rgb {
    let mut f = m.reflectance / PI;
    if m.specular > 0.0 {
        f += Rgb::splat(m.specular * optics::phong_lobe(mirror_dir, wi, m.specular_exponent));
    }
    f
}

/// A direction about `mirror_dir` with density (n + 1)/(2π) cosⁿ α (α the angle to
/// `mirror_dir`), from two uniform numbers in [0, 1): cos α = u1^(1/(n+1)).
pub fn sample_phong(mirror_dir: Vec3, exponent: f32, u1: f32, u2: f32) -> Vec3 {
    let cos_a = (1.0 - u1).powf(1.0 / (exponent + 1.0));
    let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
    let phi = TAU * u2;
    let (t, b) = orthonormal_basis(mirror_dir);
    (t * (sin_a * phi.cos()) + b * (sin_a * phi.sin()) + mirror_dir * cos_a).normalize()
}

/// The solid-angle density of [`sample_phong`], 1/sr.
pub fn phong_pdf(mirror_dir: Vec3, wi: Vec3, exponent: f32) -> f32 {
    let c = mirror_dir.dot(wi).max(0.0);
    (exponent + 1.0) / TAU * c.powf(exponent)
}

/// Area density p_A (1/m²) of a point at squared distance `d2` whose surface makes cosine
/// `cos_y` with the ray, as a solid-angle density seen from the other end, 1/sr: p_A r²/cos θ_y.
pub fn solid_angle_pdf(pdf_area: f32, d2: f32, cos_y: f32) -> f32 {
    if cos_y <= 0.0 { 0.0 } else { pdf_area * d2 / cos_y }
}

/// Veach's power heuristic (β = 2) weight of a strategy with density `a` against one with `b`:
/// a²/(a² + b²), computed through the ratio so large densities do not overflow.
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    if a.is_nan() || a <= 0.0 {
        return 0.0;
    }
    let r = b / a;
    if r.is_finite() { 1.0 / (1.0 + r * r) } else { 0.0 }
}

/// Two independent estimates of the same image as one: sample-weighted means, standard errors
/// combined as σ² = Σ (n_i/N)² σ_i².
pub fn combine(a: &Estimate, b: &Estimate) -> Estimate {
    let (na, nb) = (a.samples_per_pixel as f32, b.samples_per_pixel as f32);
    let n = na + nb;
    let (wa, wb) = (na / n, nb / n);
    let mut image = a.image.clone();
    for (p, q) in image.pixels.iter_mut().zip(&b.image.pixels) {
        *p = *p * wa + *q * wb;
    }
    let std_error = a
        .std_error
        .iter()
        .zip(&b.std_error)
        .map(|(ea, eb)| (*ea * *ea * (wa * wa) + *eb * *eb * (wb * wb)).map(f32::sqrt))
        .collect();
    Estimate {
        image,
        std_error,
        samples_per_pixel: a.samples_per_pixel + b.samples_per_pixel,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg32;

    fn camera(position: [f32; 3], look_at: [f32; 3], fov_deg: f32) -> Camera {
        Camera {
            name: "test".into(),
            position: position.into(),
            look_at: look_at.into(),
            up: Vec3::Y,
            fov_deg,
        }
    }

    /// Mean of the image and its standard error (pixels are independent, so the variances of
    /// the pixel means add).
    fn image_mean(e: &Estimate) -> (Rgb, Rgb) {
        let k = e.image.pixels.len() as f32;
        let var: Rgb = e.std_error.iter().map(|s| *s * *s).sum();
        (e.image.mean(), var.map(f32::sqrt) / k)
    }

    /// Mean and standard error of `n` independent paths through one camera ray.
    fn ray_mean(tracer: &PathTracer, o: Vec3, target: Vec3, depth: u32, n: u32, seed: u64) -> (Rgb, Rgb) {
        let mut rng = Pcg32::seed_from_u64(seed);
        let d = (target - o).normalize();
        let (mut s, mut s2) = (Rgb::ZERO, Rgb::ZERO);
        for _ in 0..n {
            let l = tracer.radiance_to_depth(o, d, depth, &mut rng);
            s += l;
            s2 += l * l;
        }
        let mean = s / n as f32;
        let var = ((s2 / n as f32 - mean * mean) * (n as f32 / (n - 1) as f32)).max(Rgb::ZERO);
        (mean, (var / n as f32).map(f32::sqrt))
    }

    /// Asserts |mean − exact| < 4σ + `bias` per channel. 4σ: a correct estimator fails by chance
    /// with probability ≈ 6·10⁻⁵ per check (normal tails; the sample means here average
    /// thousands of paths, so the central limit theorem applies).
    fn assert_within(what: &str, mean: Rgb, sigma: Rgb, exact: Rgb, bias: f32) {
        for c in 0..3 {
            let err = (mean[c] - exact[c]).abs();
            assert!(
                err < 4.0 * sigma[c] + bias,
                "{what}: channel {c}: {} vs exact {} (σ = {}, error {:.2}σ)",
                mean[c],
                exact[c],
                sigma[c],
                err / sigma[c]
            );
        }
        eprintln!("{what}: mean {mean} exact {exact} σ {sigma}");
    }

    fn furnace(reflectance: f32, mirror: f32, emission: f32) -> PreparedScene {
        let mut desc = crate::testing::furnace_box(1.0, reflectance, emission);
        desc.materials[0].mirror = [mirror; 3];
        crate::testing::prepare(&desc)
    }

    /// White furnace: a closed box whose every face emits E and reflects a (diffuse ρ plus mirror
    /// m) has uniform radiance L = E/π + a·L, so L = E/(π(1 − a)) along every camera ray. Checks
    /// the image mean at 4σ; the bias allowance covers the depth cap (paths of more than 16
    /// bounces carry a fraction a¹⁷ ≤ 1.3·10⁻⁵ of L at a ≤ 0.5) and f32 summation (~10⁻⁶ L).
    ///
    /// Next-event estimation alone is unbiased here too, but in a box its variance is infinite:
    /// where two faces meet, G = cos θ_x cos θ_y / r² sampled uniformly in area has a second
    /// moment ∫ G² dA ~ ∫ dr/r³ that diverges at the edge, so the sample σ understates the error
    /// (the mean is carried by rare large samples and is usually a little low). It is checked to
    /// 3 % only; MIS bounds those samples' weights, which is why it passes the 4σ check.
    #[test]
    fn white_furnace_radiance_is_e_over_pi_one_minus_albedo() {
        let cam = camera([0.5, 0.5, 0.5], [0.8, 0.3, 1.0], 90.0);
        for (rho, mirror) in [(0.5, 0.0), (0.3, 0.2)] {
            let scene = furnace(rho, mirror, 1.0);
            let exact = Rgb::splat(1.0 / (PI * (1.0 - rho - mirror)));
            for strategy in [LightStrategy::Mis, LightStrategy::NextEvent] {
                let tracer = PathTracer::new(&scene).with_strategy(strategy);
                let settings = PathSettings {
                    samples_per_pixel: 64,
                    ..Default::default()
                };
                let e = tracer.render(&cam, 16, 16, &settings);
                let (mean, sigma) = image_mean(&e);
                let what = format!("furnace ρ = {rho}, mirror = {mirror}, {strategy:?}");
                match strategy {
                    LightStrategy::Mis => assert_within(&what, mean, sigma, exact, 2e-5 * exact.x),
                    LightStrategy::NextEvent => assert_within(&what, mean, Rgb::ZERO, exact, 0.03 * exact.x),
                }
            }
        }
    }

    fn closed_box(material: MaterialDesc) -> SceneDescription {
        SceneDescription {
            materials: vec![material],
            objects: vec![ObjectDesc {
                name: Some("box".into()),
                material: material_name(),
                shape: Shape::Box {
                    min: [0.0; 3],
                    max: [1.0; 3],
                    inside: true,
                    faces: BoxFaces::default(),
                },
                transform: Transform::default(),
                two_sided: false,
            }],
            // Outside the box: the scene is valid, but no light can get in.
            lights: vec![LightDesc::point("outside", [2.0, 0.5, 0.5], [100.0; 3])],
            ..Default::default()
        }
    }

    fn material_name() -> String {
        "inside".into()
    }

    /// Energy is never created: a closed box with nothing emitting inside renders exactly
    /// black, whether its inside is a perfect mirror (paths that never absorb, cut by the depth
    /// cap) or ρ = 0.9 diffuse (shadow rays to the light outside are all blocked).
    #[test]
    fn closed_box_without_emitters_inside_is_black() {
        let mut mirror = MaterialDesc::diffuse(&material_name(), [0.0; 3], [0.0; 3]);
        mirror.mirror = [1.0; 3];
        let diffuse = MaterialDesc::diffuse(&material_name(), [0.9; 3], [0.0; 3]);
        let cam = camera([0.3, 0.6, 0.4], [0.9, 0.2, 0.7], 100.0);
        for m in [mirror, diffuse] {
            let scene = crate::testing::prepare(&closed_box(m));
            let e = PathTracer::new(&scene).render(
                &cam,
                12,
                12,
                &PathSettings {
                    samples_per_pixel: 4,
                    ..Default::default()
                },
            );
            assert!(e.image.pixels.iter().all(|p| *p == Rgb::ZERO), "light leaked in");
        }
    }

    /// A floor of diffuse ρ (and optional Phong highlight) under a point light at height 2 m, and
    /// a tiny far-away emitter facing away (the floor cannot see it).
    fn point_light_floor(specular: f32) -> SceneDescription {
        let mut floor = MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]);
        floor.specular = specular;
        floor.specular_exponent = 8.0;
        crate::testing::floor_scene(
            floor,
            3.0,
            vec![],
            vec![],
            vec![crate::testing::point_light([0.0, 2.0, 0.0], [10.0, 20.0, 30.0])],
        )
    }

    /// Direct light from a point light: L = f · I cos θ / r² with I = Φ/(4π), f = ρ/π (plus the
    /// Phong lobe toward the light). The floor sees nothing else, so every path returns exactly
    /// this (next-event estimation of a delta light has no variance); tolerance: f32 rounding.
    #[test]
    fn point_light_direct_radiance_is_exact() {
        for specular in [0.0, 0.3] {
            let scene = crate::testing::prepare(&point_light_floor(specular));
            let tracer = PathTracer::new(&scene);
            let light = Vec3::new(0.0, 2.0, 0.0);
            let intensity = Rgb::new(10.0, 20.0, 30.0) / (4.0 * PI);
            let eye = Vec3::new(1.5, 1.0, -2.0);
            let mut rng = Pcg32::seed_from_u64(3);
            for target in [
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(0.8, 0.0, -0.5),
                Vec3::new(-1.0, 0.0, 1.2),
            ] {
                let d = (target - eye).normalize();
                let to = light - target;
                let r2 = to.length_squared();
                let w = to / r2.sqrt();
                let mirror_dir = optics::reflect(d, Vec3::Y);
                let f = 0.5 / PI + specular * optics::phong_lobe(mirror_dir, w, 8.0);
                let exact = intensity * (f * w.y / r2);
                for _ in 0..64 {
                    let l = tracer.radiance(eye, d, &mut rng);
                    assert!(
                        (l - exact).abs().max_element() < 1e-5 * exact.max_element(),
                        "{target}: {l} vs {exact}"
                    );
                }
            }
        }
    }

    /// A 0.5 m square emitter (E = 10 W/m², ρ = 0) 1 m above a ρ = 0.5 floor, facing down.
    fn area_light_floor() -> SceneDescription {
        let lamp = crate::testing::object(
            "lamp",
            "lamp",
            Shape::Quad {
                corner: [-0.25, 1.0, -0.25],
                edge_u: [0.5, 0.0, 0.0],
                edge_v: [0.0, 0.0, 0.5],
            },
        );
        crate::testing::floor_scene(
            MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]),
            3.0,
            vec![MaterialDesc::diffuse("lamp", [0.0; 3], [10.0; 3])],
            vec![lamp],
            vec![],
        )
    }

    /// Direct light from an area emitter: the floor's radiance is ρ/π · E · F(point → square),
    /// F the exact unoccluded point-to-polygon form factor. Only one-bounce paths exist (the lamp
    /// is black, the floor sees nothing else), so this is the complete answer. 4σ over 4096
    /// paths per point; allowance 10⁻⁴ relative for f32 summation and the analytic F.
    #[test]
    fn area_light_direct_radiance_matches_the_form_factor() {
        let scene = crate::testing::prepare(&area_light_floor());
        let lamp = scene.surfaces.iter().find(|s| s.object == "lamp").unwrap();
        let eye = Vec3::new(0.4, 0.6, -1.8);
        let mut scratch = Vec::new();
        for strategy in [LightStrategy::Mis, LightStrategy::NextEvent] {
            let tracer = PathTracer::new(&scene).with_strategy(strategy);
            for (i, target) in [Vec3::ZERO, Vec3::new(0.6, 0.0, 0.3), Vec3::new(-1.5, 0.0, 1.0)]
                .into_iter()
                .enumerate()
            {
                let f = crate::form_factor::analytic::point_to_polygon(target, Vec3::Y, &lamp.vertices, &mut scratch);
                assert!(f > 0.0);
                let exact = Rgb::splat(0.5 / PI * 10.0 * f);
                let (mean, sigma) = ray_mean(&tracer, eye, target, 16, 4096, 10 + i as u64);
                assert_within(&format!("{strategy:?} at {target}"), mean, sigma, exact, 1e-4 * exact.x);
            }
        }
    }

    /// The two ways of combining light and BSDF sampling estimate the same image, here a
    /// closed room with glossy (Phong) walls, a mirror block and a glass pane (all components):
    /// image means agree within 4σ of their difference.
    #[test]
    fn mis_and_next_event_agree_with_every_component() {
        let mut desc = crate::testing::closed_room(0.5);
        desc.materials[0].reflectance = [0.4, 0.5, 0.3];
        desc.materials[0].specular = 0.3;
        desc.materials[0].specular_exponent = 12.0;
        let mut glass = MaterialDesc::diffuse("glass", [0.0; 3], [0.0; 3]);
        glass.transmission = [0.9; 3];
        let mut chrome = MaterialDesc::diffuse("chrome", [0.1; 3], [0.0; 3]);
        chrome.mirror = [0.8; 3];
        desc.materials.extend([glass, chrome]);
        desc.objects[2].material = "chrome".into();
        desc.objects.push(ObjectDesc {
            name: Some("pane".into()),
            material: "glass".into(),
            shape: Shape::Quad {
                corner: [0.6, 0.0, 0.2],
                edge_u: [0.0, 0.7, 0.0],
                edge_v: [0.0, 0.0, 0.6],
            },
            transform: Transform::default(),
            two_sided: false,
        });
        let scene = crate::testing::prepare(&desc);
        let cam = camera([0.9, 0.8, 0.05], [0.3, 0.2, 0.8], 80.0);
        let settings = PathSettings {
            samples_per_pixel: 64,
            ..Default::default()
        };
        let a = PathTracer::new(&scene).render(&cam, 24, 24, &settings);
        let b = PathTracer::new(&scene).with_strategy(LightStrategy::NextEvent).render(
            &cam,
            24,
            24,
            &PathSettings { seed: 2, ..settings },
        );
        let ((ma, sa), (mb, sb)) = (image_mean(&a), image_mean(&b));
        let sigma = (sa * sa + sb * sb).map(f32::sqrt);
        assert!(ma.min_element() > 0.0);
        assert_within("MIS − NEE", ma - mb, sigma, Rgb::ZERO, 1e-5 * ma.max_element());
    }

    #[test]
    fn phong_samples_have_the_stated_density() {
        // ∫ p dω = 1 by midpoint quadrature in α, and samples lie within the lobe.
        let n = 8.0;
        let k = 20000;
        let total: f32 = (0..k)
            .map(|i| {
                let a = (i as f32 + 0.5) / k as f32 * PI / 2.0;
                let w = Vec3::new(a.sin(), 0.0, a.cos());
                phong_pdf(Vec3::Z, w, n) * TAU * a.sin() * (PI / 2.0 / k as f32)
            })
            .sum();
        assert!((total - 1.0).abs() < 1e-3, "{total}");
        // E[cos α] = (n + 1)/(n + 2) under the density.
        let m = 64;
        let mut sum = 0.0;
        for i in 0..m {
            for j in 0..m {
                let w = sample_phong(Vec3::Z, n, (i as f32 + 0.5) / m as f32, (j as f32 + 0.5) / m as f32);
                sum += w.z;
            }
        }
        assert!((sum / (m * m) as f32 - (n + 1.0) / (n + 2.0)).abs() < 1e-3);
    }

    #[test]
    fn progressive_passes_shrink_the_error() {
        let scene = crate::testing::prepare(&crate::testing::closed_room(0.5));
        let cam = camera([0.5, 0.5, 0.05], [0.5, 0.4, 1.0], 70.0);
        let settings = PathSettings {
            samples_per_pixel: 4,
            ..Default::default()
        };
        let mut errors = Vec::new();
        let e = PathTracer::new(&scene)
            .render_progressive(&cam, 16, 16, &settings, 4, |_, e| errors.push(e.mean_relative_error()));
        assert_eq!(e.samples_per_pixel, 16);
        // Four passes: about half the error of one.
        assert!(errors[3] < 0.7 * errors[0], "{errors:?}");
    }
}
