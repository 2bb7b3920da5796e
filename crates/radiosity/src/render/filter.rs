//! Pixel reconstruction filters: how a sample at image position (x, y), in pixels, weighs into a
//! pixel whose centre is (dx, dy) away: f(dx)·f(dy), separable, zero beyond the radius. A pixel is
//! the weighted mean Σ f L / Σ f of the samples within the radius (pbrt's and Mitsuba 3's
//! convention), so the filter's scale does not matter to images; [`Filter::eval`] is normalised
//! to integrate to 1 all the same. The kinds and parameters are Mitsuba 3's `rfilter` plugins
//! (`box`, `tent`, `gaussian` with `stddev`, its radius 4·stddev) and pbrt's (Gaussian `sigma`
//! with its own `radius`; Mitchell `B`, `C`; Mitchell & Netravali 1988, "Reconstruction filters
//! in computer graphics").

pub use crate::enums::PixelFilter;

/// A pixel filter with its parameters, all in pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Filter {
    pub kind: PixelFilter,
    /// Half-width of the support, px (> 0).
    pub radius: f32,
    /// Gaussian standard deviation, px (Gaussian only).
    pub stddev: f32,
    /// Mitchell–Netravali B (Mitchell only).
    pub b: f32,
    /// Mitchell–Netravali C (Mitchell only).
    pub c: f32,
}

/// Mitsuba's Gaussian standard deviation, px.
pub const DEFAULT_STDDEV: f32 = PixelFilter::DEFAULT_STDDEV;
/// Mitchell and Netravali's recommended B = C = 1/3.
pub const DEFAULT_MITCHELL: f32 = PixelFilter::DEFAULT_MITCHELL;
/// The largest filter radius, px (a sample touches at most (2·8+1)² pixels).
pub const MAX_RADIUS: f32 = 8.0;

impl Filter {
    /// The filter of `kind` with its default parameters ([`Filter::default_radius`]).
    pub fn new(kind: PixelFilter) -> Self {
        Filter {
            kind,
            radius: Self::default_radius(kind, DEFAULT_STDDEV),
            stddev: DEFAULT_STDDEV,
            b: DEFAULT_MITCHELL,
            c: DEFAULT_MITCHELL,
        }
    }

    /// The box filter of radius 0.5 px: each pixel the plain mean of its own samples.
    pub fn pixel_box() -> Self {
        Self::new(PixelFilter::Box)
    }

    /// Mitsuba 3's defaults: box 0.5, tent 1, Gaussian 4·stddev, Mitchell 2 px.
    pub fn default_radius(kind: PixelFilter, stddev: f32) -> f32 {
        match kind {
            PixelFilter::Box => 0.5,
            PixelFilter::Tent => 1.0,
            PixelFilter::Gaussian => 4.0 * stddev,
            PixelFilter::Mitchell => 2.0,
        }
    }

    /// The filter of `kind`; `radius` 0 takes the kind's default for `stddev`.
    pub fn with(kind: PixelFilter, radius: f32, stddev: f32, b: f32, c: f32) -> Self {
        let radius = if radius > 0.0 {
            radius
        } else {
            Self::default_radius(kind, stddev)
        };
        Filter {
            kind,
            radius,
            stddev,
            b,
            c,
        }
    }

    /// Pixels on each side of a sample's own pixel that it may touch.
    pub fn reach(&self) -> u32 {
        (self.radius.min(MAX_RADIUS) + 0.5).ceil() as u32
    }

    /// The unnormalised 1D weight at offset `d` px from a pixel centre. The box's support is
    /// half-open, [-r, r), so with r = 0.5 every sample falls in exactly one pixel.
    pub fn weight(&self, d: f32) -> f32 {
        let r = self.radius;
        if !(-r..r).contains(&d) {
            return 0.0;
        }
        let a = d.abs();
        match self.kind {
            PixelFilter::Box => 1.0,
            PixelFilter::Tent => (1.0 - a / r).max(0.0),
            PixelFilter::Gaussian => {
                let g = |x: f32| (-x * x / (2.0 * self.stddev * self.stddev)).exp();
                (g(a) - g(r)).max(0.0)
            }
            PixelFilter::Mitchell => mitchell(2.0 * a / r, self.b, self.c),
        }
    }

    /// ∫ weight over the line, in closed form.
    pub fn integral(&self) -> f64 {
        let r = self.radius as f64;
        match self.kind {
            PixelFilter::Box => 2.0 * r,
            PixelFilter::Tent => r,
            PixelFilter::Gaussian => {
                let s = self.stddev as f64;
                let tail = (-r * r / (2.0 * s * s)).exp();
                s * (2.0 * std::f64::consts::PI).sqrt() * libm::erf(r / (s * std::f64::consts::SQRT_2)) - 2.0 * r * tail
            }
            // The cubic integrates to 1 over [-2, 2]; scaled to [-r, r] by r/2.
            PixelFilter::Mitchell => r / 2.0,
        }
    }

    /// The normalised 1D filter: [`Filter::weight`] / [`Filter::integral`], integrating to 1.
    pub fn eval(&self, d: f32) -> f32 {
        (self.weight(d) as f64 / self.integral()) as f32
    }
}

impl Default for Filter {
    /// The scene file's default ([`crate::scene::Settings`]).
    fn default() -> Self {
        Self::new(PixelFilter::DEFAULT)
    }
}

/// The Mitchell–Netravali cubic at |x| in [0, 2] (zero beyond), integrating to 1 over [-2, 2].
pub fn mitchell(x: f32, b: f32, c: f32) -> f32 {
    let x = x.abs();
    let (x2, x3) = (x * x, x * x * x);
    if x < 1.0 {
        ((12.0 - 9.0 * b - 6.0 * c) * x3 + (-18.0 + 12.0 * b + 6.0 * c) * x2 + (6.0 - 2.0 * b)) / 6.0
    } else if x < 2.0 {
        ((-b - 6.0 * c) * x3 + (6.0 * b + 30.0 * c) * x2 + (-12.0 * b - 48.0 * c) * x + (8.0 * b + 24.0 * c)) / 6.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn every() -> Vec<Filter> {
        let mut all: Vec<Filter> = PixelFilter::ALL.iter().map(|(k, _, _)| Filter::new(*k)).collect();
        all.push(Filter::with(PixelFilter::Gaussian, 1.5, 0.5, 0.0, 0.0)); // pbrt-v4's
        all.push(Filter::with(PixelFilter::Tent, 2.0, 0.5, 0.0, 0.0));
        all.push(Filter::with(PixelFilter::Mitchell, 3.0, 0.5, 0.0, 0.5)); // Catmull–Rom, wider
        all.push(Filter::with(PixelFilter::Box, 1.0, 0.5, 0.0, 0.0));
        all
    }

    #[test]
    fn filters_integrate_to_one() {
        // Midpoint rule with 200 000 steps over [-r, r]: error O(h²) on the smooth parts and O(h)
        // at the box's jumps, far below 1e-4.
        for f in every() {
            let steps = 200_000;
            let h = 2.0 * f.radius as f64 / steps as f64;
            let sum: f64 = (0..steps)
                .map(|i| f.eval((-f.radius as f64 + (i as f64 + 0.5) * h) as f32) as f64 * h)
                .sum();
            assert!((sum - 1.0).abs() < 1e-4, "{f:?}: ∫ = {sum}");
            assert_eq!(f.weight(f.radius), 0.0, "{f:?} zero at the radius");
            assert_eq!(f.weight(f.radius + 0.1), 0.0);
        }
    }

    #[test]
    fn mitchell_is_the_published_cubic() {
        // Mitchell & Netravali's conditions: value (6-2B)/6 at 0, B/6 at 1, 0 at 2, and the
        // B = 1, C = 0 case is the cubic B-spline (2/3 at 0, 1/6 at 1).
        let (b, c) = (1.0 / 3.0, 1.0 / 3.0);
        assert!((mitchell(0.0, b, c) - (6.0 - 2.0 * b) / 6.0).abs() < 1e-6);
        assert!((mitchell(1.0, b, c) - b / 6.0).abs() < 1e-6);
        assert!(mitchell(1.999_99, b, c).abs() < 1e-4);
        assert!((mitchell(0.0, 1.0, 0.0) - 2.0 / 3.0).abs() < 1e-6);
        assert!((mitchell(1.0, 1.0, 0.0) - 1.0 / 6.0).abs() < 1e-6);
        // The negative lobe between 1 and 2 for B = C = 1/3.
        assert!(mitchell(1.5, b, c) < 0.0);
    }

    #[test]
    fn names_parse() {
        for (kind, name, _) in PixelFilter::ALL {
            assert_eq!(name.parse::<PixelFilter>().unwrap(), *kind);
        }
        assert!("lanczos".parse::<PixelFilter>().is_err());
    }
}
