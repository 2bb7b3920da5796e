//! Whitted ray tracing (T. Whitted, "An improved illumination model for shaded display",
//! Communications of the ACM 23(6), 1980): the classic picture with sharp shadows, perfect
//! mirrors, Fresnel-weighted refraction and a constant ambient term in place of interreflected
//! diffuse light — the "scanline / ray-traced with constant ambient" look that radiosity improves
//! on.
//!
//! At a hit point x on the front side of a surface, seen along the unit direction `d`, the
//! radiance returned (W/(m²·sr), per channel) is
//!
//! ```text
//! L = E/π                                                    emission (front side only)
//!   + Σ_lights (ρ/π + k_s·phong(r, ω_l)) · I(−ω_l)·cos θ_l / r_l² · V(x, light)
//!   + k_a · ρ · E_a / π                                      constant ambient (if enabled)
//!   + M · L(x, reflect(d))                                   perfect mirror
//!   + T · [F · L(x, reflect(d)) + (1 − F) · L(x, refract(d))] dielectric (both sides)
//! ```
//!
//! with ρ the diffuse reflectance, k_s and `phong` the material's energy-normalised Phong
//! highlight ([`super::optics::phong_lobe`]) about the mirror direction r of the view, I the radiant
//! intensity of each light toward x, V one shadow ray (sharp shadows), k_a the material's ambient
//! coefficient, E_a the ambient irradiance ([`WhittedSettings::ambient`]), M the mirror
//! reflectance, T the transmittance and F the unpolarised Fresnel reflectance of the interface.
//!
//! Light sources are the point and spot lights, plus every emitting surface treated as a point
//! light at its area centroid with the intensity of a Lambertian emitter of exitance E and area A,
//! I(θ_e) = E·A·cos θ_e / π (θ_e from the emitter's normal). One shadow ray per light per hit.
//!
//! The back side of an opaque surface is black. A surface with transmission separates air
//! (index 1, on its normal's side) from a dielectric of index `ior` (behind it), so hits on
//! either side refract; its diffuse, highlight, ambient, emission and mirror terms apply on the
//! front side only. Rays that leave the scene return black.

use std::f32::consts::PI;

use glam::Vec3;

use super::image::LinearImage;
use super::lights::Lights;
use super::optics::{fresnel_dielectric, phong_lobe, reflect, refract};
use super::pixels;
use super::trace::{self, SurfaceHit};
use crate::color::Rgb;
use crate::geometry;
use crate::prepared::{Camera, Material, PreparedScene, SurfaceId};

/// Settings of a Whitted render.
#[derive(Clone, Debug, PartialEq)]
pub struct WhittedSettings {
    /// Recursion limit: the camera ray has depth 0, each mirror, reflected or refracted ray one
    /// more than its parent; hits at `max_depth` are shaded locally but spawn no further rays.
    pub max_depth: u32,
    /// Constant ambient irradiance E_a, W/m² per channel: each front-side hit adds the radiance
    /// k_a·ρ·E_a/π of a Lambertian surface of reflectance k_a·ρ under uniform irradiance E_a
    /// (k_a = [`Material::ambient`]). See [`scene_ambient`] for the default.
    pub ambient: Rgb,
    /// Whether to add the constant ambient term at all.
    pub use_ambient: bool,
    /// Samples per pixel side: `supersampling²` jittered samples per pixel.
    pub supersampling: u32,
    /// Seed of the sub-pixel jitter; same seed, same image.
    pub seed: u64,
    /// Pixel reconstruction filter of the jittered samples.
    pub filter: crate::render::filter::Filter,
}

impl WhittedSettings {
    /// Depth 8, one sample per pixel, ambient on with the scene's [`scene_ambient`].
    pub fn for_scene(scene: &PreparedScene) -> Self {
        WhittedSettings {
            max_depth: 8,
            ambient: scene_ambient(scene),
            use_ambient: true,
            supersampling: 1,
            seed: 1,
            filter: crate::render::filter::Filter::pixel_box(),
        }
    }
}

/// The default ambient irradiance of a scene, W/m² per channel: the total emitted power
/// Φ_e = Σ E·A (surfaces) + Σ Φ (point and spot lights) spread uniformly over the total surface
/// area, E_a = Φ_e / Σ A — the mean irradiance the emitters' first bounce would give if it
/// reached every surface evenly.
pub fn scene_ambient(scene: &PreparedScene) -> Rgb {
    let area: f32 = scene.surfaces.iter().map(|s| s.area).sum();
    if area > 0.0 {
        scene.emitted_power() / area
    } else {
        Rgb::ZERO
    }
}

/// An emitting surface reduced to a point light at its centroid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmitterPoint {
    /// The surface's area centroid, m.
    pub position: Vec3,
    /// The emitting (front) side's unit normal.
    pub normal: Vec3,
    /// Exitance times area, E·A, W per channel: the surface's emitted power.
    pub power: Rgb,
    pub surface: SurfaceId,
}

/// Radiant intensity of a Lambertian emitter of power Φ = E·A toward a direction at cosine
/// `cos_e` from its normal, W/sr: I = Φ·cos θ_e / π (zero behind it). Integrates to Φ over the
/// front hemisphere.
pub fn lambertian_intensity(power: Rgb, cos_e: f32) -> Rgb {
    power * (cos_e.max(0.0) / PI)
}

/// Irradiance from a point source of intensity I at distance² `r2`, arriving at cosine `cos`
/// from the receiver's normal, W/m²: E = I·cos θ / r² (inverse-square law).
pub fn point_irradiance(intensity: Rgb, cos: f32, r2: f32) -> Rgb {
    intensity * (cos.max(0.0) / r2)
}

/// The material's local BRDF for the Whitted model, 1/sr: ρ/π + k_s·phong(r, ω_l), with r the
/// mirror direction of the view and ω_l the unit direction toward the light.
pub fn local_brdf(m: &Material, view_mirror: Vec3, to_light: Vec3) -> Rgb {
    let highlight = if m.specular > 0.0 {
        m.specular * phong_lobe(view_mirror, to_light, m.specular_exponent)
    } else {
        0.0
    };
    m.reflectance / PI + Rgb::splat(highlight)
}

/// Constant ambient radiance of a front-side hit, W/(m²·sr): k_a·ρ·E_a/π.
pub fn ambient_radiance(m: &Material, ambient: Rgb) -> Rgb {
    m.ambient * m.reflectance * ambient / PI
}

/// The two refractive indices at a dielectric interface: (η_i, η_t) for a ray arriving on the
/// front (from air into the material) or the back side (from the material out into air).
pub fn interface_indices(front: bool, ior: f32) -> (f32, f32) {
    if front { (1.0, ior) } else { (ior, 1.0) }
}

/// Whitted ray tracer over a prepared scene.
pub struct WhittedTracer<'a> {
    scene: &'a PreparedScene,
    lights: Lights<'a>,
    emitters: Vec<EmitterPoint>,
    settings: WhittedSettings,
    epsilon: f32,
}

impl<'a> WhittedTracer<'a> {
    pub fn new(scene: &'a PreparedScene, settings: WhittedSettings) -> Self {
        let emitters = scene
            .surfaces
            .iter()
            .enumerate()
            .filter_map(|(i, s)| {
                let e = scene.materials[s.material.0 as usize].emission;
                (e.max_element() > 0.0).then(|| EmitterPoint {
                    position: geometry::centroid(&s.vertices),
                    normal: s.normal,
                    power: e * s.area,
                    surface: SurfaceId(i as u32),
                })
            })
            .collect();
        WhittedTracer {
            scene,
            lights: Lights::new(scene),
            emitters,
            settings,
            epsilon: scene.ray_offset(),
        }
    }

    pub fn settings(&self) -> &WhittedSettings {
        &self.settings
    }

    /// The emitting surfaces as point lights.
    pub fn emitter_points(&self) -> &[EmitterPoint] {
        &self.emitters
    }

    /// Radiance arriving at `origin` from the unit direction `-direction` (the camera ray's
    /// value), W/(m²·sr).
    pub fn radiance(&self, origin: Vec3, direction: Vec3) -> Rgb {
        self.trace(origin, direction, 0)
    }

    /// Renders the camera's view, `supersampling²` jittered samples per pixel.
    pub fn render(&self, camera: &Camera, width: u32, height: u32) -> LinearImage {
        let k = self.settings.supersampling.max(1);
        pixels::render(
            camera,
            width,
            height,
            k * k,
            0,
            self.settings.seed,
            &self.settings.filter,
            |o, d, _| self.radiance(o, d),
        )
        .image
    }

    fn trace(&self, origin: Vec3, direction: Vec3, depth: u32) -> Rgb {
        let Some(hit) = trace::closest_surface(self.scene, origin, direction) else {
            return Rgb::ZERO;
        };
        let m = hit.material;
        let transmissive = m.transmission.max_element() > 0.0;
        if !hit.front && !transmissive {
            return Rgb::ZERO;
        }
        let mut l = Rgb::ZERO;
        if hit.front {
            l += m.emission / PI + self.direct(&hit, direction);
            if self.settings.use_ambient {
                l += ambient_radiance(m, self.settings.ambient);
            }
        }
        if depth >= self.settings.max_depth {
            return l;
        }
        let n = hit.facing_normal();
        let reflected = reflect(direction, n);
        let above = hit.point + n * self.epsilon;
        if hit.front && m.mirror.max_element() > 0.0 {
            l += m.mirror * self.trace(above, reflected, depth + 1);
        }
        if transmissive {
            let (eta_i, eta_t) = interface_indices(hit.front, m.ior);
            let (f, refracted) = match refract(direction, n, eta_i, eta_t) {
                Some(t) => (fresnel_dielectric(-direction.dot(n), eta_i, eta_t), Some(t)),
                None => (1.0, None), // total internal reflection
            };
            let mut sum = f * self.trace(above, reflected, depth + 1);
            if let Some(t) = refracted {
                sum += (1.0 - f) * self.trace(hit.point - n * self.epsilon, t, depth + 1);
            }
            l += m.transmission * sum;
        }
        l
    }

    /// Direct light at a front-side hit: every point/spot light and every emitter's centroid,
    /// one shadow ray each.
    fn direct(&self, hit: &SurfaceHit, direction: Vec3) -> Rgb {
        let m = hit.material;
        if m.reflectance.max_element() <= 0.0 && m.specular <= 0.0 {
            return Rgb::ZERO;
        }
        let (x, n) = (hit.point, hit.normal);
        let view_mirror = reflect(direction, n);
        let mut sum = Rgb::ZERO;
        let mut add = |position: Vec3, intensity: &dyn Fn(Vec3) -> Rgb| {
            let d = position - x;
            let r2 = d.length_squared();
            let w = d / r2.sqrt();
            let cos = w.dot(n);
            if cos <= 0.0 {
                return;
            }
            let i = intensity(w);
            if i.max_element() <= 0.0 || !self.lights.visible(x, n, position) {
                return;
            }
            sum += local_brdf(m, view_mirror, w) * point_irradiance(i, cos, r2);
        };
        for light in &self.scene.lights {
            add(light.position, &|w| light.intensity_toward(-w));
        }
        for e in &self.emitters {
            if e.surface != hit.surface {
                add(e.position, &|w| lambertian_intensity(e.power, -w.dot(e.normal)));
            }
        }
        sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::*;

    fn quad(name: &str, material: &str, corner: [f32; 3], edge_u: [f32; 3], edge_v: [f32; 3]) -> ObjectDesc {
        ObjectDesc {
            name: Some(name.into()),
            material: material.into(),
            shape: Shape::Quad { corner, edge_u, edge_v },
            transform: Transform::default(),
            two_sided: false,
        }
    }

    fn close(got: Rgb, expected: Rgb, rel: f32) -> bool {
        (got - expected).abs().max_element() <= rel * expected.abs().max_element().max(1e-30)
    }

    /// The floor (6 m square at y = 0, facing up, ρ = (0.5, 0.6, 0.7), k_a = 0.3), a point
    /// light 2 m above the origin, a 0.2 m occluder at y = 1 over x ∈ [0.4, 0.6] (shadow around
    /// x = 1 on the floor) and a wall at x = 2.5 facing +x, away from the light.
    fn floor_scene() -> SceneDescription {
        let mut floor = MaterialDesc::diffuse("floor", [0.5, 0.6, 0.7], [0.0; 3]);
        floor.ambient = 0.3;
        SceneDescription {
            materials: vec![floor, MaterialDesc::diffuse("grey", [0.5; 3], [0.0; 3])],
            objects: vec![
                quad("floor", "floor", [-3.0, 0.0, 3.0], [6.0, 0.0, 0.0], [0.0, 0.0, -6.0]),
                quad("occluder", "grey", [0.4, 1.0, 0.1], [0.2, 0.0, 0.0], [0.0, 0.0, -0.2]),
                quad("wall", "floor", [2.5, 0.0, -1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]),
            ],
            lights: vec![LightDesc::point("bulb", [0.0, 2.0, 0.0], [10.0, 20.0, 30.0])],
            ..Default::default()
        }
    }

    fn settings(scene: &PreparedScene, use_ambient: bool) -> WhittedSettings {
        WhittedSettings {
            use_ambient,
            ..WhittedSettings::for_scene(scene)
        }
    }

    /// A camera ray hitting floor point p from up and to the side (clear of the occluder).
    fn look_at_floor(tracer: &WhittedTracer, p: Vec3) -> Rgb {
        let away = Vec3::new(1.0, 1.0, 0.5).normalize();
        tracer.radiance(p + away * 2.0, -away)
    }

    #[test]
    fn point_light_on_a_diffuse_floor_and_a_sharp_shadow() {
        let scene = crate::testing::prepare(&floor_scene());
        let rho = Rgb::new(0.5, 0.6, 0.7);
        let intensity = Rgb::new(10.0, 20.0, 30.0) / (4.0 * PI);
        // Default ambient: 60 W spread over 36 + 0.04 + 2 m² (per channel 10, 20, 30 W).
        let e_a = Rgb::new(10.0, 20.0, 30.0) / 38.04;
        assert!(close(scene_ambient(&scene), e_a, 1e-6), "{}", scene_ambient(&scene));
        let ambient = 0.3 * rho * e_a / PI;
        for use_ambient in [false, true] {
            let tracer = WhittedTracer::new(&scene, settings(&scene, use_ambient));
            let extra = if use_ambient { ambient } else { Rgb::ZERO };
            for (x, z) in [(0.0f32, 0.0f32), (1.0, -1.5), (-2.5, 2.0)] {
                let r2 = x * x + z * z + 4.0;
                let expected = rho / PI * intensity * (2.0 / r2.sqrt()) / r2 + extra;
                let got = look_at_floor(&tracer, Vec3::new(x, 0.0, z));
                // Same products in another order: a few f32 roundings, < 1e-6 relative.
                assert!(close(got, expected, 1e-6), "({x}, {z}): {got} vs {expected}");
            }
            // Under the occluder (the line to the light crosses y = 1 at x ∈ [0.4, 0.6]).
            for (x, z) in [(1.0f32, 0.0f32), (1.1, 0.1)] {
                let got = look_at_floor(&tracer, Vec3::new(x, 0.0, z));
                if use_ambient {
                    assert!(close(got, ambient, 1e-6), "({x}, {z}): {got} vs {ambient}");
                } else {
                    assert_eq!(got, Rgb::ZERO, "({x}, {z}) is in full shadow");
                }
            }
        }
    }

    #[test]
    fn constant_ambient_is_all_an_unlit_surface_gets() {
        let scene = crate::testing::prepare(&floor_scene());
        // The wall at x = 2.5 faces +x, away from the light at x = 0: no direct light.
        let (origin, direction) = (Vec3::new(4.0, 0.5, 0.2), Vec3::new(-1.0, 0.1, -0.1).normalize());
        let off = WhittedTracer::new(&scene, settings(&scene, false));
        assert_eq!(off.radiance(origin, direction), Rgb::ZERO);
        let s = WhittedSettings {
            ambient: Rgb::new(0.25, 0.5, 1.0),
            ..settings(&scene, true)
        };
        let on = WhittedTracer::new(&scene, s);
        let expected = 0.3 * Rgb::new(0.5, 0.6, 0.7) * Rgb::new(0.25, 0.5, 1.0) / PI;
        assert!(close(on.radiance(origin, direction), expected, 1e-6));
        // The back of the wall (seen from the light's side) is black even with ambient on.
        assert_eq!(on.radiance(Vec3::new(1.0, 0.5, 0.2), Vec3::X), Rgb::ZERO);
    }

    #[test]
    fn emitters_light_like_lambertian_point_sources_and_glow_on_the_front() {
        let mut desc = floor_scene();
        desc.lights.clear();
        desc.materials
            .push(MaterialDesc::diffuse("lamp", [0.0; 3], [5.0, 4.0, 3.0]));
        // 0.2 m square at y = 1.5 facing down, centred over (0.1, 1.5, -0.1).
        desc.objects
            .push(quad("lamp", "lamp", [0.0, 1.5, -0.2], [0.2, 0.0, 0.0], [0.0, 0.0, 0.2]));
        let scene = crate::testing::prepare(&desc);
        let tracer = WhittedTracer::new(&scene, settings(&scene, false));
        assert_eq!(tracer.emitter_points().len(), 1);
        let c = Vec3::new(0.1, 1.5, -0.1);
        for p in [Vec3::new(-1.0, 0.0, 0.5), Vec3::new(-0.5, 0.0, -1.5)] {
            let d = c - p;
            let r = d.length();
            // cos θ at the floor and cos θ_e at the lamp are both 1.5/r.
            let intensity = Rgb::new(5.0, 4.0, 3.0) * 0.04 * (1.5 / r) / PI;
            let expected = Rgb::new(0.5, 0.6, 0.7) / PI * intensity * (1.5 / r) / (r * r);
            let got = look_at_floor(&tracer, p);
            assert!(close(got, expected, 2e-6), "{p}: {got} vs {expected}");
        }
        // Seen directly from below: E/π; from above: its black back.
        let below = tracer.radiance(Vec3::new(0.1, 1.0, -0.1), Vec3::Y);
        assert!(close(below, Rgb::new(5.0, 4.0, 3.0) / PI, 1e-6), "{below}");
        assert_eq!(tracer.radiance(Vec3::new(0.1, 2.0, -0.1), -Vec3::Y), Rgb::ZERO);
    }

    #[test]
    fn a_mirror_shows_the_wall_point_at_the_mirrored_ray() {
        let mut mirror = MaterialDesc::diffuse("mirror", [0.0; 3], [0.0; 3]);
        mirror.mirror = [1.0; 3];
        let desc = SceneDescription {
            materials: vec![mirror, MaterialDesc::diffuse("wall", [0.6, 0.4, 0.2], [0.0; 3])],
            objects: vec![
                // Mirror in x = 0 facing +x, wall in x = 2 facing −x, both 4 m squares.
                quad("mirror", "mirror", [0.0, -2.0, -2.0], [0.0, 4.0, 0.0], [0.0, 0.0, 4.0]),
                quad("wall", "wall", [2.0, -2.0, -2.0], [0.0, 0.0, 4.0], [0.0, 4.0, 0.0]),
            ],
            lights: vec![LightDesc::point("bulb", [1.0, 1.0, 0.5], [50.0; 3])],
            ..Default::default()
        };
        let scene = crate::testing::prepare(&desc);
        let tracer = WhittedTracer::new(&scene, settings(&scene, false));
        let eye = Vec3::new(1.5, -0.3, 0.2);
        let m = Vec3::new(0.0, 0.4, -0.3);
        let via_mirror = tracer.radiance(eye, (m - eye).normalize());
        // The reflected ray is the line from the eye's mirror image through m; it meets the
        // wall x = 2 at q. Look at q directly from elsewhere (a diffuse point looks the same
        // from everywhere) and compare with the closed form there.
        let image = Vec3::new(-eye.x, eye.y, eye.z);
        let q = image + (m - image) * ((2.0 - image.x) / (m.x - image.x));
        let viewer = Vec3::new(1.0, -1.0, 0.0);
        let direct = tracer.radiance(viewer, (q - viewer).normalize());
        let light = Vec3::new(1.0, 1.0, 0.5);
        let r2 = (light - q).length_squared();
        let exact = Rgb::new(0.6, 0.4, 0.2) / PI * Rgb::splat(50.0 / (4.0 * PI)) * ((2.0 - light.x) / r2.sqrt()) / r2;
        assert!(close(direct, exact, 1e-6), "{direct} vs {exact}");
        // The reflected ray starts ε off the mirror along its normal, which moves its wall hit
        // by ε·|d_t|/|d_n| (d_t, d_n: tangential and normal parts of its direction); the
        // radiance ∝ cos θ/r² changes by at most ~3/r per metre moved. Here ε ≈ 6e-5 m,
        // |d_t|/|d_n| ≈ 0.57, r ≈ 1.6 m: ≲ 7e-5 relative.
        let eps = scene.ray_offset();
        let d = (q - m).normalize();
        let shift = eps * (1.0 - d.x * d.x).sqrt() / d.x.abs();
        let tol = 3.0 * shift / r2.sqrt() + 1e-6;
        assert!(
            close(via_mirror, direct, tol),
            "{via_mirror} vs {direct} (tolerance {tol})"
        );
    }

    /// A 0.1 m thick glass slab (20 m wide, ior 1.5, transmission 1) in z ∈ [−0.05, 0.05] and
    /// emitting walls (ρ = 0, E = (3, 2, 1) W/m²) facing it at z = 1 and, if `both`, z = −1.
    fn slab_scene(both: bool) -> SceneDescription {
        let mut glass = MaterialDesc::diffuse("glass", [0.0; 3], [0.0; 3]);
        glass.transmission = [1.0; 3];
        glass.ior = 1.5;
        let mut objects = vec![
            ObjectDesc {
                name: Some("slab".into()),
                material: "glass".into(),
                shape: Shape::Box {
                    min: [-10.0, -10.0, -0.05],
                    max: [10.0, 10.0, 0.05],
                    inside: false,
                    faces: BoxFaces::default(),
                },
                transform: Transform::default(),
                two_sided: false,
            },
            quad("back", "lamp", [-20.0, -20.0, 1.0], [0.0, 40.0, 0.0], [40.0, 0.0, 0.0]),
        ];
        if both {
            objects.push(quad(
                "front",
                "lamp",
                [-20.0, -20.0, -1.0],
                [40.0, 0.0, 0.0],
                [0.0, 40.0, 0.0],
            ));
        }
        SceneDescription {
            materials: vec![glass, MaterialDesc::diffuse("lamp", [0.0; 3], [3.0, 2.0, 1.0])],
            objects,
            ..Default::default()
        }
    }

    /// Unpolarised Fresnel reflectance from the angle form of the Fresnel equations,
    /// R_s = sin²(θi − θt)/sin²(θi + θt), R_p = tan²(θi − θt)/tan²(θi + θt), in f64.
    fn fresnel_angles(theta_i: f64, n_i: f64, n_t: f64) -> f64 {
        let theta_t = (n_i / n_t * theta_i.sin()).asin();
        let rs = ((theta_i - theta_t).sin() / (theta_i + theta_t).sin()).powi(2);
        let rp = ((theta_i - theta_t).tan() / (theta_i + theta_t).tan()).powi(2);
        0.5 * (rs + rp)
    }

    #[test]
    fn glass_slab_at_normal_incidence_passes_one_minus_r_squared() {
        let scene = crate::testing::prepare(&slab_scene(false));
        let radiance = Rgb::new(3.0, 2.0, 1.0) / PI;
        let r = ((1.5f64 - 1.0) / (1.5 + 1.0)).powi(2); // 0.04
        let (origin, direction) = (Vec3::new(0.3, 0.2, -0.5), Vec3::Z);
        for max_depth in [1u32, 2, 3, 4, 8, 9] {
            let s = WhittedSettings {
                max_depth,
                ..settings(&scene, false)
            };
            let got = WhittedTracer::new(&scene, s).radiance(origin, direction);
            // Entering (depth 1) and leaving (depth 2) the glass, the wall is seen at depth 2;
            // each further round trip inside adds R² and two levels: the wall is reached at
            // depths 2 + 2k ≤ max_depth with weight (1 − R)²·R^{2k}. Nothing lies in front
            // of the slab, so its front reflection adds nothing.
            let k_max = max_depth.saturating_sub(2) / 2;
            let series: f64 = if max_depth < 2 {
                0.0
            } else {
                (0..=k_max).map(|k| (1.0 - r).powi(2) * r.powi(2 * k as i32)).sum()
            };
            let expected = radiance * series as f32;
            assert!(close(got, expected, 1e-5), "depth {max_depth}: {got} vs {expected}");
            if max_depth >= 8 {
                // Within R⁸ ≈ 7e-12 of the untruncated (1 − R)²/(1 − R²) = (1 − R)/(1 + R).
                let infinite = radiance * ((1.0 - r) / (1.0 + r)) as f32;
                assert!(close(got, infinite, 1e-5), "{got} vs {infinite}");
            }
        }
    }

    #[test]
    fn inside_glass_past_the_critical_angle_only_reflected_paths_remain() {
        let scene = crate::testing::prepare(&slab_scene(true));
        let radiance = Rgb::new(3.0, 2.0, 1.0) / PI;
        let critical = (1.0f64 / 1.5).asin().to_degrees(); // 41.81°
        for max_depth in [1u32, 2, 8] {
            let s = WhittedSettings {
                max_depth,
                ..settings(&scene, false)
            };
            let tracer = WhittedTracer::new(&scene, s);
            for deg in [0.0f64, 20.0, 35.0, 40.0, critical + 1.0, 60.0, 80.0] {
                let th = deg.to_radians() as f32;
                let got = tracer.radiance(Vec3::ZERO, Vec3::new(th.sin(), 0.0, th.cos()));
                if deg > critical {
                    // Every internal hit reflects totally; the light outside is never reached.
                    assert_eq!(got, Rgb::ZERO, "{deg}°, depth {max_depth}");
                } else {
                    // Internal hit j = 0 … max_depth − 1 sends (1 − F)·F^j out to an emitting
                    // wall (both walls glow alike): Σ = 1 − F^max_depth; 1 − F at depth 1.
                    let f = if deg == 0.0 {
                        0.04
                    } else {
                        fresnel_angles(deg.to_radians(), 1.5, 1.0)
                    };
                    let expected = radiance * (1.0 - f.powi(max_depth as i32)) as f32;
                    // f32 cos θ_i (relative error ~1e-7) moves F by |dF/dcos|·1e-7, which stays
                    // below 1e-5 up to 40°, 1.8° short of the critical angle.
                    assert!(
                        close(got, expected, 1e-5),
                        "{deg}°, depth {max_depth}: {got} vs {expected}"
                    );
                }
            }
        }
    }

    #[test]
    fn cornell_box_renders_finite_and_deterministic() {
        let desc = builtin::builtin("cornell-box").unwrap();
        let scene = crate::testing::prepare(&desc);
        let tracer = WhittedTracer::new(&scene, WhittedSettings::for_scene(&scene));
        let a = tracer.render(&scene.cameras[0], 32, 32);
        assert!(a.pixels.iter().all(|p| p.is_finite() && p.min_element() >= 0.0));
        assert!(a.mean().max_element() > 0.0);
        assert_eq!(a, tracer.render(&scene.cameras[0], 32, 32));
    }
}
