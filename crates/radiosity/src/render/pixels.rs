//! The per-pixel loop shared by the ray-traced modes: rows in parallel, a deterministic random
//! generator per pixel (so images do not depend on thread count), jittered stratified samples.

use glam::Vec3;
use rand::Rng;
use rand_pcg::Pcg32;
use rayon::prelude::*;

use super::camera::CameraRays;
use super::image::LinearImage;
use crate::color::Rgb;
use crate::form_factor::ray_cast::pair_rng;
use crate::prepared::Camera;

/// Per-pixel statistics of a Monte Carlo render.
#[derive(Clone, Debug)]
pub struct Estimate {
    /// Mean radiance per pixel, W/(m²·sr).
    pub image: LinearImage,
    /// Standard error of each pixel's mean (per channel), W/(m²·sr).
    pub std_error: Vec<Rgb>,
    pub samples_per_pixel: u32,
}

impl Estimate {
    /// Mean over pixels of the relative standard error of luminance (pixels with signal only):
    /// the render's convergence estimate.
    pub fn mean_relative_error(&self) -> f32 {
        let (mut sum, mut count) = (0.0f64, 0usize);
        for (p, e) in self.image.pixels.iter().zip(&self.std_error) {
            let l = crate::color::luminance(*p);
            if l > 1e-6 {
                sum += (crate::color::luminance(*e) / l) as f64;
                count += 1;
            }
        }
        if count == 0 { 0.0 } else { (sum / count as f64) as f32 }
    }
}

/// Renders `samples` (rounded up to a square) jittered samples per pixel of `radiance(origin,
/// direction, rng)`, returning the mean and its standard error per pixel.
pub fn render<F>(camera: &Camera, width: u32, height: u32, samples: u32, seed: u64, radiance: F) -> Estimate
where
    F: Fn(Vec3, Vec3, &mut Pcg32) -> Rgb + Sync,
{
    let rays = CameraRays::new(camera, width, height);
    let k = (samples.max(1) as f32).sqrt().ceil() as u32;
    let n = k * k;
    let mut image = LinearImage::new(width, height);
    let mut std_error = vec![Rgb::ZERO; (width * height) as usize];
    image
        .pixels
        .par_chunks_mut(width as usize)
        .zip(std_error.par_chunks_mut(width as usize))
        .enumerate()
        .for_each(|(y, (row, err_row))| {
            for (x, (pixel, err)) in row.iter_mut().zip(err_row.iter_mut()).enumerate() {
                let mut rng = pair_rng(seed, 7, y as u64, x as u64);
                let (mut sum, mut sum2) = (Rgb::ZERO, Rgb::ZERO);
                for s in 0..n {
                    let (sx, sy) = (s % k, s / k);
                    let px = x as f32 + (sx as f32 + rng.random::<f32>()) / k as f32;
                    let py = y as f32 + (sy as f32 + rng.random::<f32>()) / k as f32;
                    let (o, d) = rays.ray(px, py);
                    let l = radiance(o, d, &mut rng);
                    let l = if l.is_finite() { l } else { Rgb::ZERO };
                    sum += l;
                    sum2 += l * l;
                }
                let mean = sum / n as f32;
                *pixel = mean;
                if n > 1 {
                    let var = ((sum2 / n as f32 - mean * mean) * (n as f32 / (n - 1) as f32)).max(Rgb::ZERO);
                    *err = (var / n as f32).map(f32::sqrt);
                }
            }
        });
    Estimate {
        image,
        std_error,
        samples_per_pixel: n,
    }
}
