//! Linear radiance images and their output: PNG (sRGB, 8-bit, exposed) and linear EXR / Radiance
//! HDR (unexposed radiance, W/(m²·sr)).

use std::path::Path;

use crate::color::{Rgb, luminance};
use crate::error::OutputError;

/// A linear RGB image, row-major from the top-left, radiance W/(m²·sr).
#[derive(Clone, Debug, PartialEq)]
pub struct LinearImage {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Rgb>,
}

crate::enums::named_enum! {
    /// How exposed linear values become display values for 8-bit output.
    pub enum ToneMap {
        /// Clip at 1.
        Clamp => ("clamp", "clip exposed values at 1 (colours exact up to white)"),
        /// A filmic curve: highlights roll off instead of clipping.
        Filmic => ("filmic", "filmic curve (Narkowicz's ACES fit): highlights roll off instead of clipping"),
    }
}

/// The filmic curve of [`ToneMap::Filmic`]: Narkowicz's 2015 fit of the ACES reference
/// rendering transform, x(2.51x + 0.03) / (x(2.43x + 0.59) + 0.14), clamped to [0, 1].
pub fn filmic(x: f32) -> f32 {
    let x = x.max(0.0);
    (x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0)
}

/// How radiance maps to display values for 8-bit output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Exposure {
    /// Scale so that the 97th percentile of the image's luminance maps to display white (0.9).
    Auto,
    /// Multiply radiance by 2^EV.
    Ev(f32),
}

impl std::str::FromStr for Exposure {
    type Err = String;
    /// `auto`, or EV stops as a number.
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "auto" => Ok(Exposure::Auto),
            ev => ev
                .parse()
                .ok()
                .filter(|v: &f32| v.is_finite())
                .map(Exposure::Ev)
                .ok_or_else(|| format!("`{ev}` is neither `auto` nor a number")),
        }
    }
}

impl LinearImage {
    /// A black image. Panics where `width × height` pixels do not fit in memory: see
    /// [`LinearImage::try_new`].
    pub fn new(width: u32, height: u32) -> Self {
        LinearImage {
            width,
            height,
            pixels: vec![Rgb::ZERO; width as usize * height as usize],
        }
    }

    /// A black image, or an error where its pixels cannot be allocated.
    pub fn try_new(width: u32, height: u32) -> Result<Self, std::collections::TryReserveError> {
        let n = width as usize * height as usize;
        let mut pixels = Vec::new();
        pixels.try_reserve_exact(n)?;
        pixels.resize(n, Rgb::ZERO);
        Ok(LinearImage { width, height, pixels })
    }

    /// Whether every pixel is black (all channels 0, or not a number).
    pub fn is_black(&self) -> bool {
        self.pixels.iter().all(|p| !(p.x > 0.0 || p.y > 0.0 || p.z > 0.0))
    }

    /// Mean radiance over all pixels.
    pub fn mean(&self) -> Rgb {
        self.pixels.iter().copied().sum::<Rgb>() / self.pixels.len().max(1) as f32
    }

    /// Mean over pixels of |self − reference| / reference in luminance, over the pixels where
    /// the reference has signal: an image's error against a reference render.
    pub fn mean_relative_error(&self, reference: &LinearImage) -> f32 {
        let (mut sum, mut n) = (0.0f64, 0usize);
        for (a, r) in self.pixels.iter().zip(&reference.pixels) {
            let r = luminance(*r) as f64;
            if r > 1e-4 {
                sum += (luminance(*a) as f64 - r).abs() / r;
                n += 1;
            }
        }
        if n == 0 { 0.0 } else { (sum / n as f64) as f32 }
    }

    /// The linear scale factor an exposure setting gives for this image.
    pub fn exposure_scale(&self, exposure: Exposure) -> f32 {
        match exposure {
            Exposure::Ev(ev) => 2f32.powf(ev),
            Exposure::Auto => {
                let mut l: Vec<f32> = self.pixels.iter().map(|p| luminance(*p)).filter(|l| *l > 0.0).collect();
                if l.is_empty() {
                    return 1.0;
                }
                let k = ((l.len() - 1) as f32 * 0.97) as usize;
                let (_, p97, _) = l.select_nth_unstable_by(k, f32::total_cmp);
                0.9 / p97.max(1e-12)
            }
        }
    }

    /// 8-bit sRGB after exposure (clamped).
    pub fn to_srgb8(&self, exposure: Exposure) -> image::RgbImage {
        self.to_srgb8_with(exposure, ToneMap::Clamp)
    }

    /// 8-bit sRGB after exposure and a tone curve.
    pub fn to_srgb8_with(&self, exposure: Exposure, tone_map: ToneMap) -> image::RgbImage {
        let scale = self.exposure_scale(exposure);
        let curve = |x: f32| match tone_map {
            ToneMap::Clamp => x,
            ToneMap::Filmic => filmic(x),
        };
        let mut out = image::RgbImage::new(self.width, self.height);
        for (p, q) in self.pixels.iter().zip(out.pixels_mut()) {
            let c = *p * scale;
            *q = image::Rgb([
                encode_srgb(curve(c.x)),
                encode_srgb(curve(c.y)),
                encode_srgb(curve(c.z)),
            ]);
        }
        out
    }

    /// Writes the image; the format follows the extension: `.png` (sRGB with exposure),
    /// `.exr` or `.hdr` (linear radiance, exposure not applied).
    pub fn save(&self, path: &Path, exposure: Exposure) -> Result<(), OutputError> {
        self.save_with(path, exposure, ToneMap::Clamp)
    }

    /// [`LinearImage::save`] with a tone curve for PNG output. The file is encoded in memory
    /// and written atomically ([`crate::output::write_atomically`]): a failed write leaves an
    /// existing file as it was.
    pub fn save_with(&self, path: &Path, exposure: Exposure, tone_map: ToneMap) -> Result<(), OutputError> {
        let bytes = self.encode(path, exposure, tone_map)?;
        crate::output::write_bytes_atomically(path, &bytes).map_err(|source| OutputError::Io {
            file: path.to_path_buf(),
            source,
        })
    }

    /// The bytes of the file [`LinearImage::save_with`] writes; the format follows the
    /// extension of `path`.
    pub fn encode(&self, path: &Path, exposure: Exposure, tone_map: ToneMap) -> Result<Vec<u8>, OutputError> {
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        let image_error = |source| OutputError::Image {
            file: path.to_path_buf(),
            source,
        };
        let (image, format) = match ext.as_deref() {
            Some("png") => (
                image::DynamicImage::ImageRgb8(self.to_srgb8_with(exposure, tone_map)),
                image::ImageFormat::Png,
            ),
            Some(e @ ("exr" | "hdr")) => {
                let mut data = Vec::new();
                try_reserve(&mut data, self.pixels.len().saturating_mul(3), path)?;
                data.extend(self.pixels.iter().flat_map(|p| p.to_array()));
                let img = image::Rgb32FImage::from_raw(self.width, self.height, data).ok_or_else(|| {
                    OutputError::PixelCount {
                        file: path.to_path_buf(),
                        pixels: self.pixels.len(),
                        width: self.width,
                        height: self.height,
                    }
                })?;
                let format = if e == "exr" {
                    image::ImageFormat::OpenExr
                } else {
                    image::ImageFormat::Hdr
                };
                (image::DynamicImage::ImageRgb32F(img), format)
            }
            _ => {
                return Err(OutputError::UnsupportedFormat {
                    file: path.to_path_buf(),
                });
            }
        };
        let mut bytes = std::io::Cursor::new(Vec::new());
        image.write_to(&mut bytes, format).map_err(image_error)?;
        Ok(bytes.into_inner())
    }
}

/// Reserves `n` more elements, or says the image is too large for memory.
fn try_reserve<T>(v: &mut Vec<T>, n: usize, path: &Path) -> Result<(), OutputError> {
    v.try_reserve_exact(n).map_err(|_| OutputError::OutOfMemory {
        file: path.to_path_buf(),
        bytes: n as u64 * std::mem::size_of::<T>() as u64,
    })
}

/// Linear [0, 1] to 8-bit sRGB (IEC 61966-2-1 transfer curve).
pub fn encode_srgb(linear: f32) -> u8 {
    let c = linear.clamp(0.0, 1.0);
    let v = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (v * 255.0 + 0.5) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_curve_end_points_and_mid_grey() {
        assert_eq!(encode_srgb(0.0), 0);
        assert_eq!(encode_srgb(1.0), 255);
        // 18 % grey is sRGB 118 (0.4613 · 255 = 117.6).
        assert_eq!(encode_srgb(0.18), 118);
    }

    #[test]
    fn filmic_curve_matches_its_formula_and_rolls_off() {
        for x in [0.0f64, 0.05, 0.18, 0.5, 1.0, 4.0] {
            let expected = (x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14)).min(1.0);
            assert!((filmic(x as f32) as f64 - expected).abs() < 1e-6, "{x}");
        }
        // Monotone, and highlights approach (never pass) white instead of clipping early.
        let mut last = 0.0;
        for k in 0..1000 {
            let y = filmic(k as f32 * 0.01);
            assert!(y >= last);
            last = y;
        }
        assert!(filmic(2.0) < 1.0 && filmic(2.0) > filmic(1.0));
    }

    #[test]
    fn hdr_formats_round_trip_linear_values() {
        let mut img = LinearImage::new(3, 2);
        img.pixels[4] = Rgb::new(12.5, 0.25, 3.0);
        let dir = std::env::temp_dir().join(format!("radiosity-image-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for ext in ["exr", "hdr"] {
            let path = dir.join(format!("t.{ext}"));
            img.save(&path, Exposure::Auto).unwrap();
            let back = image::open(&path).unwrap().to_rgb32f();
            assert_eq!(back.dimensions(), (3, 2));
            let p = back.get_pixel(1, 1).0;
            // EXR stores f32 (exact here); Radiance HDR shares an 8-bit exponent: ~1 % error.
            let tol = if ext == "exr" { 1e-6 } else { 0.01 };
            for (a, b) in p.iter().zip([12.5, 0.25, 3.0]) {
                assert!((a - b).abs() <= tol * 12.5, "{ext}: {p:?}");
            }
        }
        assert!(matches!(
            img.save(&dir.join("t.bmp"), Exposure::Auto),
            Err(OutputError::UnsupportedFormat { .. })
        ));
        std::fs::remove_dir_all(&dir).ok();
    }
}
