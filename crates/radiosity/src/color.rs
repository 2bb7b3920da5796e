//! Colour as linear RGB triples.

/// Linear RGB. Depending on context the unit is W/m² (radiosity, radiant exitance, irradiance),
/// W/(m²·sr) (radiance) or a dimensionless ratio (reflectance ρ).
pub type Rgb = glam::Vec3;

/// Rec. 709 luminance weights of a linear RGB value.
pub fn luminance(c: Rgb) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}
