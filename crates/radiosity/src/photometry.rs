//! Photometric units: lumens, candela, lux and lm/m² from and to the renderer's radiometric
//! watts, by one convention.
//!
//! The renderer works in RGB watts. A photometric quantity (luminous flux in lm, intensity in cd,
//! exitance in lm/m², illuminance in lx) is the matching radiometric RGB quantity weighed by the
//! Rec. 709 luminance of its colour and scaled by the luminous efficacy K = 683 lm/W:
//!
//! ```text
//! luminous = 683 lm/W × (0.2126 r + 0.7152 g + 0.0722 b)        (radiometric r, g, b)
//! ```
//!
//! So a light of `lumens` Φ_v and colour c gets the radiometric power c · Φ_v / (683 · Y(c)) W:
//! the RGB split follows the colour and the luminance gives back Φ_v. The same holds for candela
//! (W/sr), lm/m² (W/m² of exitance) and lux (W/m² of irradiance).
//!
//! This is a convention, not a measurement: 683 lm/W is exact only for monochromatic light at
//! 555 nm (540 THz); real white sources have 250–350 lm per radiant watt. RGB channels are not
//! spectra, so the convention only makes the numbers a lighting designer types in (and reads
//! back) consistent with each other: lumens in, lux out, whatever K is.

pub mod ies;

use glam::Vec3;

use crate::color::{Rgb, luminance};

/// Luminous efficacy of the convention, lm/W (exact at 555 nm only).
pub const LUMINOUS_EFFICACY: f32 = 683.0;

/// The default colour of a photometric light or emitter: white, Y = 1.
pub const WHITE: [f32; 3] = [1.0, 1.0, 1.0];

/// The radiometric RGB quantity (W, W/sr, W/m²) of a luminous quantity (lm, cd, lm/m²) of colour
/// `color`: `color · luminous / (683 · Y(color))`. The colour must have positive luminance.
pub fn radiometric(luminous: f32, color: [f32; 3]) -> Rgb {
    let c = Rgb::from(color);
    c * (luminous / (LUMINOUS_EFFICACY * luminance(c)))
}

/// The luminous quantity (lm, cd, lx, lm/m²) of a radiometric RGB one: 683 · Y(value).
pub fn luminous(radiometric: Rgb) -> f32 {
    LUMINOUS_EFFICACY * luminance(radiometric)
}

/// The units results are reported in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Units {
    /// W/m² (irradiance).
    Radiometric,
    /// lx = lm/m² (illuminance), by [`luminous`].
    Photometric,
}

impl Units {
    /// The symbol of an illuminance (or irradiance) in these units, in ASCII: `lx` or `W/m^2`.
    pub fn symbol(self) -> &'static str {
        match self {
            Units::Radiometric => "W/m^2",
            Units::Photometric => "lx",
        }
    }

    /// An irradiance E (W/m², RGB) in these units, per channel: E itself, or 683·E per channel
    /// (so that the luminance of the result is the illuminance in lux).
    pub fn convert(self, irradiance: Rgb) -> Rgb {
        match self {
            Units::Radiometric => irradiance,
            Units::Photometric => irradiance * LUMINOUS_EFFICACY,
        }
    }
}

/// The cone of a spot light: full intensity within `cos_falloff` of the axis, smoothly (in
/// cos θ) down to zero at `cos_cone`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotCone {
    pub axis: Vec3,
    pub cos_cone: f32,
    pub cos_falloff: f32,
}

impl SpotCone {
    /// Relative intensity in [0, 1] toward the unit direction `dir` from the light.
    pub fn profile(&self, dir: Vec3) -> f32 {
        let mu = dir.dot(self.axis);
        if mu >= self.cos_falloff {
            1.0
        } else if mu <= self.cos_cone {
            0.0
        } else {
            let t = (mu - self.cos_cone) / (self.cos_falloff - self.cos_cone);
            t * t * (3.0 - 2.0 * t)
        }
    }

    /// ∫ profile dω over the sphere, sr: 2π[(1 − cos_falloff) + (cos_falloff − cos_cone)/2],
    /// since the smoothstep in cos θ integrates to one half over its interval.
    pub fn solid_angle(&self) -> f32 {
        std::f32::consts::TAU * ((1.0 - self.cos_falloff) + 0.5 * (self.cos_falloff - self.cos_cone))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lumens_to_watts_and_back() {
        // White: Y(1, 1, 1) = 1, so 683 lm is 1 W per channel.
        let w = radiometric(683.0, WHITE);
        assert!((w - Rgb::ONE).abs().max_element() < 1e-6, "{w}");
        // A coloured light keeps its colour's ratios and gives back its lumens.
        let c = [1.0, 0.5, 0.25];
        let w = radiometric(1600.0, c);
        assert!((w.y / w.x - 0.5).abs() < 1e-6 && (w.z / w.x - 0.25).abs() < 1e-6);
        assert!((luminous(w) - 1600.0).abs() < 1600.0 * 1e-6, "{}", luminous(w));
        // The scale of the colour does not matter.
        assert!((radiometric(1600.0, [2.0, 1.0, 0.5]) - w).abs().max_element() < 1e-6);
        // Pure green: Y = 0.7152, so 683 lm of green is 1/0.7152 W in g only.
        let g = radiometric(683.0, [0.0, 1.0, 0.0]);
        assert!((g.y - 1.0 / 0.7152).abs() < 1e-5 && g.x == 0.0 && g.z == 0.0);
    }

    /// A floor lit by one light: prepared, so the conversions are the ones the renderer uses.
    fn prepared_light(light: crate::scene::LightDesc) -> crate::prepared::PointLight {
        let floor = crate::scene::MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]);
        let desc = crate::testing::floor_scene(floor, 1.0, vec![], vec![], vec![light]);
        assert!(desc.is_photometric());
        let scene = crate::testing::prepare(&desc);
        assert!(scene.photometric);
        scene.lights[0].clone()
    }

    fn point(lumens: Option<f32>, candela: Option<f32>, color: Option<[f32; 3]>) -> crate::scene::LightDesc {
        crate::scene::LightDesc::Point {
            name: "bulb".into(),
            position: [0.0, 1.0, 0.0],
            power: None,
            lumens,
            candela,
            color,
            ies: None,
            look_at: None,
            rotation_deg: None,
            ies_data: None,
        }
    }

    fn close(a: Rgb, b: Rgb) -> bool {
        (a - b).abs().max_element() <= 1e-6 * b.abs().max_element()
    }

    #[test]
    fn point_light_lumens_are_watts_times_683() {
        // 1000 lm of white: 1000/683 W per channel, and I = Φ/(4π).
        let l = prepared_light(point(Some(1000.0), None, None));
        assert!(close(l.power, Rgb::splat(1000.0 / 683.0)), "{}", l.power);
        assert!(close(l.intensity, l.power / (4.0 * std::f32::consts::PI)));
        assert!((luminous(l.power) - 1000.0).abs() < 1e-3);
    }

    #[test]
    fn point_light_candela_is_lumens_over_four_pi() {
        // I = 100 cd of a warm colour: Φ = 4π·I lm, I = 100/(683·Y(c)) · c W/sr.
        let c = [1.0, 0.8, 0.6];
        let l = prepared_light(point(None, Some(100.0), Some(c)));
        let y = 0.2126 + 0.7152 * 0.8 + 0.0722 * 0.6;
        assert!(
            close(l.intensity, Rgb::from(c) * (100.0 / (683.0 * y))),
            "{}",
            l.intensity
        );
        assert!((luminous(l.intensity) - 100.0).abs() < 1e-4);
        let flux = luminous(l.power);
        assert!((flux - 4.0 * std::f32::consts::PI * 100.0).abs() < 1e-3, "{flux}");
        // And the same light given in lumens: the same watts.
        let same = prepared_light(point(Some(4.0 * std::f32::consts::PI * 100.0), None, Some(c)));
        assert!(close(same.power, l.power) && close(same.intensity, l.intensity));
    }

    #[test]
    fn spot_light_candela_is_its_axis_intensity_and_lumens_fill_its_cone() {
        let spot = |lumens, candela| crate::scene::LightDesc::Spot {
            name: "spot".into(),
            position: [0.0, 2.0, 0.0],
            look_at: [0.0, 0.0, 0.0],
            power: None,
            lumens,
            candela,
            color: None,
            cone_deg: 30.0,
            falloff_deg: Some(20.0),
        };
        let l = prepared_light(spot(None, Some(500.0)));
        let omega = l.spot.unwrap().solid_angle();
        assert!((luminous(l.intensity) - 500.0).abs() < 1e-3);
        assert!((luminous(l.power) - 500.0 * omega).abs() < 1e-3 * omega);
        let l = prepared_light(spot(Some(800.0), None));
        assert!((luminous(l.power) - 800.0).abs() < 1e-3);
        assert!((luminous(l.intensity) - 800.0 / omega).abs() < 1e-3);
    }

    #[test]
    fn emitter_lumens_per_square_metre_are_watts_per_square_metre_times_683() {
        let mut m = crate::scene::MaterialDesc::diffuse("panel", [0.5; 3], [0.0; 3]);
        m.emission_lm_m2 = Some(2000.0);
        let w = Rgb::from(m.radiant_emission());
        assert!(close(w, Rgb::splat(2000.0 / 683.0)), "{w}");
        m.emission_color = Some([0.2, 0.4, 1.0]);
        let w = Rgb::from(m.radiant_emission());
        assert!((luminous(w) - 2000.0).abs() < 1e-2 && (w.x / w.z - 0.2).abs() < 1e-6);
        // Prepared: the material's exitance is in W/m², and the scene reports in lux.
        let desc = crate::testing::floor_scene(m, 1.0, vec![], vec![], vec![]);
        let scene = crate::testing::prepare(&desc);
        assert!(scene.photometric && close(scene.materials[0].emission, w));
        assert_eq!(Units::of(&desc), Units::Photometric);
    }
}
