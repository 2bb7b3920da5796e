//! The two-pass method (Wallace, Cohen & Greenberg 1987; Sillion & Puech 1989): the radiosity
//! solution carries the diffuse D* paths, ray tracing adds direct light and the specular S paths.
//! [`super::indirect`] and [`super::gather`] differ only in where indirect diffuse light comes from.

use glam::Vec3;
use rand::Rng;
use rand_pcg::Pcg32;

use super::display::{DisplayMesh, ElementHit, Field};
use super::lights::Lights;
use super::optics;
use super::pixels::{self, Estimate};
use crate::color::Rgb;
use crate::enums::Shading;
use crate::geometry::cosine_hemisphere;
use crate::mesh::Mesh;
use crate::prepared::{Camera, Material, PreparedScene};
use crate::solve::Solution;

const INV_PI: f32 = std::f32::consts::FRAC_1_PI;

/// Settings shared by the two-pass modes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoPassSettings {
    /// Jittered primary rays per pixel.
    pub samples_per_pixel: u32,
    /// Jittered primary rays per pixel on contrasty edges ([`pixels::edge_pixels`]: an
    /// emitter's outline, a hard shadow); 0: never more.
    pub edge_samples_per_pixel: u32,
    /// √(shadow rays) per area light per shading point.
    pub light_strata: u32,
    /// Hemisphere rays per shading point (final gather only; rounded up to a square).
    pub gather_rays: u32,
    /// Most specular bounces.
    pub max_depth: u32,
    pub shading: Shading,
    /// Add the progressive-refinement ambient term to an unconverged solution's indirect light.
    pub ambient: bool,
    pub seed: u64,
    /// Pixel reconstruction filter of the jittered samples.
    pub filter: crate::render::filter::Filter,
}

impl Default for TwoPassSettings {
    fn default() -> Self {
        TwoPassSettings {
            samples_per_pixel: 4,
            edge_samples_per_pixel: 64,
            light_strata: 3,
            gather_rays: 64,
            max_depth: 8,
            shading: Shading::Gouraud,
            ambient: true,
            seed: 1,
            filter: crate::render::filter::Filter::pixel_box(),
        }
    }
}

/// Where indirect diffuse irradiance at a shading point comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IndirectLight {
    /// The solution's indirect irradiance H − H_direct, interpolated over the mesh.
    Interpolated,
    /// Gathered over the hemisphere with the solution's reflected radiosity B − E as emission.
    Gathered,
}

/// A two-pass renderer over one scene, mesh and solution.
pub struct TwoPass<'a> {
    scene: &'a PreparedScene,
    lights: Lights<'a>,
    mesh: DisplayMesh<'a>,
    /// Indirect irradiance per element, W/m².
    indirect: Field,
    /// Reflected radiosity B − E per element, W/m²: what a gather ray sees.
    reflected: Field,
    source: IndirectLight,
    settings: TwoPassSettings,
    epsilon: f32,
}

impl<'a> TwoPass<'a> {
    pub fn new(
        scene: &'a PreparedScene,
        mesh: &'a Mesh,
        solution: &Solution,
        source: IndirectLight,
        settings: TwoPassSettings,
    ) -> Self {
        let ambient = if settings.ambient { solution.ambient } else { Rgb::ZERO };
        let indirect = (0..mesh.elements.len())
            .map(|i| (solution.irradiance[i] - solution.direct_irradiance[i]).max(Rgb::ZERO) + ambient)
            .collect();
        let reflected = reflected_radiosity(mesh, solution, ambient);
        let display = DisplayMesh::from_values(mesh, reflected.clone());
        TwoPass {
            scene,
            lights: Lights::new(scene),
            indirect: display.field(indirect),
            reflected: display.field(reflected),
            mesh: display,
            source,
            settings,
            epsilon: scene.ray_offset(),
        }
    }

    /// Renders one camera: mean radiance per pixel, W/(m²·sr), with its standard error.
    pub fn render(&self, camera: &Camera, width: u32, height: u32) -> Estimate {
        pixels::render(
            camera,
            width,
            height,
            self.settings.samples_per_pixel,
            self.settings.edge_samples_per_pixel,
            self.settings.seed,
            &self.settings.filter,
            |o, d, rng| self.radiance(o, d, 0, rng),
        )
    }

    /// Radiance arriving along a ray, W/(m²·sr).
    pub fn radiance(&self, origin: Vec3, direction: Vec3, depth: u32, rng: &mut Pcg32) -> Rgb {
        let Some(hit) = self.mesh.hit(origin, direction, f32::INFINITY) else {
            return Rgb::ZERO;
        };
        let element = &self.mesh.mesh().elements[hit.element];
        let material = self.scene.material(element.surface);
        let n = element.normal;
        let mut l = Rgb::ZERO;
        if hit.front {
            l += material.emission * INV_PI;
            if material.reflectance.max_element() > 0.0 {
                let direct = self.lights.irradiance(hit.point, n, self.settings.light_strata, rng);
                let indirect = match self.source {
                    IndirectLight::Interpolated => self.mesh.field_value(&self.indirect, &hit, self.settings.shading),
                    IndirectLight::Gathered => self.gather(hit.point, n, rng),
                };
                l += material.reflectance * INV_PI * (direct + indirect);
            }
            if material.specular > 0.0 {
                l += self.highlight(&hit, n, direction, material, rng);
            }
        }
        if depth < self.settings.max_depth {
            l += self.specular(&hit, n, direction, material, depth, rng);
        }
        l
    }

    /// Indirect irradiance at `x` by final gathering (see [`gather_irradiance`]), W/m².
    fn gather(&self, x: Vec3, n: Vec3, rng: &mut Pcg32) -> Rgb {
        gather_irradiance(
            &self.mesh,
            &self.reflected,
            x,
            n,
            self.settings.gather_rays,
            self.epsilon,
            self.settings.shading,
            rng,
        )
    }

    /// Phong highlight of point lights (exact) and area lights (sampled), W/(m²·sr).
    fn highlight(&self, hit: &ElementHit, n: Vec3, direction: Vec3, m: &Material, rng: &mut Pcg32) -> Rgb {
        let mirror = optics::reflect(direction, n);
        let mut l = Rgb::ZERO;
        for light in &self.scene.lights {
            let to = light.position - hit.point;
            let r2 = to.length_squared();
            let w = to / r2.sqrt();
            let cos = w.dot(n);
            if cos > 0.0 && self.lights.visible(hit.point, n, light.position) {
                l += light.intensity_toward(-w)
                    * (m.specular * optics::phong_lobe(mirror, w, m.specular_exponent) * cos / r2);
            }
        }
        let samples = self.settings.light_strata.max(1).pow(2);
        for _ in 0..samples {
            let Some(s) = self.lights.sample_emitter([rng.random(), rng.random(), rng.random()]) else {
                break;
            };
            let to = s.point - hit.point;
            let r2 = to.length_squared();
            let w = to / r2.sqrt();
            let (cos, cos_l) = (w.dot(n), -w.dot(s.normal));
            if cos > 0.0 && cos_l > 0.0 && self.lights.visible(hit.point, n, s.point) {
                let g = cos * cos_l / r2 / s.pdf_area;
                l +=
                    s.radiance * (m.specular * optics::phong_lobe(mirror, w, m.specular_exponent) * g / samples as f32);
            }
        }
        l
    }

    /// Mirror reflection and Fresnel-weighted dielectric reflection/refraction.
    fn specular(&self, hit: &ElementHit, n: Vec3, d: Vec3, m: &Material, depth: u32, rng: &mut Pcg32) -> Rgb {
        let mut l = Rgb::ZERO;
        if hit.front && m.mirror.max_element() > 0.0 {
            let r = optics::reflect(d, n);
            l += m.mirror * self.radiance(hit.point + n * self.epsilon, r, depth + 1, rng);
        }
        if m.transmission.max_element() > 0.0 {
            let (facing, eta_i, eta_t) = if hit.front { (n, 1.0, m.ior) } else { (-n, m.ior, 1.0) };
            let cos_i = -d.dot(facing);
            let f = optics::fresnel_dielectric(cos_i, eta_i, eta_t);
            let r = optics::reflect(d, facing);
            let mut t = m.transmission * (f * self.radiance(hit.point + facing * self.epsilon, r, depth + 1, rng));
            if let Some(refracted) = optics::refract(d, facing, eta_i, eta_t) {
                t += m.transmission
                    * ((1.0 - f) * self.radiance(hit.point - facing * self.epsilon, refracted, depth + 1, rng));
            }
            l += t;
        }
        l
    }
}

/// Reflected radiosity B − E per element (plus ρ·`ambient`), W/m²: what a gather ray sees, the
/// emitters' own emission left to direct light.
pub(crate) fn reflected_radiosity(mesh: &Mesh, solution: &Solution, ambient: Rgb) -> Vec<Rgb> {
    mesh.elements
        .iter()
        .enumerate()
        .map(|(i, e)| (solution.radiosity[i] - e.emission).max(Rgb::ZERO) + e.reflectance * ambient)
        .collect()
}

/// Indirect irradiance at `x` (unit normal `n`) by final gathering: `rays` (rounded up to a
/// square) stratified cosine-distributed rays, each seeing the `reflected` field (B − E) of the
/// element it hits on its front, so H ≈ mean(B − E), W/m².
#[allow(clippy::too_many_arguments)]
pub(crate) fn gather_irradiance(
    mesh: &DisplayMesh,
    reflected: &Field,
    x: Vec3,
    n: Vec3,
    rays: u32,
    epsilon: f32,
    shading: Shading,
    rng: &mut impl Rng,
) -> Rgb {
    let k = (rays.max(1) as f32).sqrt().ceil() as u32;
    let origin = x + n * epsilon;
    let mut sum = Rgb::ZERO;
    for j in 0..k {
        for i in 0..k {
            let u1 = (i as f32 + rng.random::<f32>()) / k as f32;
            let u2 = (j as f32 + rng.random::<f32>()) / k as f32;
            let d = cosine_hemisphere(n, u1, u2);
            if let Some(h) = mesh.hit(origin, d, f32::INFINITY)
                && h.front
            {
                sum += mesh.field_value(reflected, &h, shading);
            }
        }
    }
    sum / (k * k) as f32
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::*;
    use crate::color::luminance;
    use crate::enums::{FormFactorMethod, Solver};
    use crate::render::path::{PathSettings, PathTracer};
    use crate::testing;

    /// Mean over pixels of |a − b| / b (luminance), and of the combined relative standard error.
    fn compare(a: &Estimate, reference: &Estimate) -> (f32, f32) {
        let lum = crate::color::luminance;
        let (mut err, mut sigma, mut n) = (0.0f64, 0.0f64, 0usize);
        for i in 0..a.image.pixels.len() {
            let r = lum(reference.image.pixels[i]);
            if r <= 1e-4 {
                continue;
            }
            err += ((lum(a.image.pixels[i]) - r).abs() / r) as f64;
            let s = (lum(a.std_error[i]).powi(2) + lum(reference.std_error[i]).powi(2)).sqrt() / r;
            sigma += s as f64;
            n += 1;
        }
        ((err / n as f64) as f32, (sigma / n as f64) as f32)
    }

    #[test]
    fn gather_and_indirect_converge_to_the_path_traced_reference() {
        let scene = testing::prepare(&testing::closed_room(0.5));
        let mesh = testing::mesh(&scene, 0.04, 0.12);
        let solution = crate::solve::solve(
            &scene,
            &mesh,
            &testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-4),
            &crate::solve::Silent,
        )
        .unwrap();
        let camera = Camera {
            name: "inside".into(),
            position: Vec3::new(0.5, 0.55, 0.02),
            look_at: Vec3::new(0.45, 0.3, 1.0),
            up: Vec3::Y,
            fov_deg: 80.0,
        };
        let (w, h) = (16, 16);
        let reference = PathTracer::new(&scene).render(
            &camera,
            w,
            h,
            &PathSettings {
                samples_per_pixel: 2048,
                max_depth: 32,
                seed: 9,
                ..Default::default()
            },
        );
        for (source, bias) in [(IndirectLight::Gathered, 0.03), (IndirectLight::Interpolated, 0.04)] {
            let settings = TwoPassSettings {
                samples_per_pixel: 64,
                gather_rays: 16,
                light_strata: 2,
                ..Default::default()
            };
            let r = TwoPass::new(&scene, &mesh, &solution, source, settings).render(&camera, w, h);
            let (err, sigma) = compare(&r, &reference);
            eprintln!("{source:?}: mean relative error {err:.4}, combined σ {sigma:.4}");
            // Both estimates are noisy: the mean absolute difference of two unbiased estimates is
            // about √(2/π)·σ ≤ σ. What remains is the radiosity solution's own error in the
            // indirect light (centre-point form factors, constant elements): a few percent of the
            // pixel, since indirect light is about a third of it here.
            assert!(
                err < bias + 3.0 * sigma,
                "{source:?}: error {err} vs allowance {bias} + 3σ ({sigma})"
            );
            // Averaged over the image, the noise falls by √pixels and the bias shows: the mean
            // brightness must match within 1 % (radiosity error in the indirect third of it) + 4σ.
            let (mean, mean_ref) = (luminance(r.image.mean()), luminance(reference.image.mean()));
            let n = r.image.pixels.len() as f32;
            let sigma_mean = (r
                .std_error
                .iter()
                .chain(&reference.std_error)
                .map(|e| luminance(*e).powi(2))
                .sum::<f32>())
            .sqrt()
                / n;
            let rel = (mean - mean_ref).abs() / mean_ref;
            eprintln!(
                "{source:?}: image mean {mean:.5} vs {mean_ref:.5} ({rel:.4}, σ {:.4})",
                sigma_mean / mean_ref
            );
            assert!(
                rel < 0.01 + 4.0 * sigma_mean / mean_ref,
                "{source:?}: image mean off by {rel}"
            );
        }
    }
}
