//! The per-pixel loop shared by the ray-traced modes: rows in parallel, a deterministic random
//! generator per pixel (so images do not depend on thread count), jittered stratified samples.

use glam::Vec3;
use rand::Rng;
use rand_pcg::Pcg32;
use rayon::prelude::*;

use super::camera::CameraRays;
use super::filter::Filter;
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

/// Where the luminances at the pixel centres of a 3×3 neighbourhood differ by more than this
/// factor (largest over smallest: an emitter's outline, a hard shadow), its middle pixel is
/// sampled densely. Any straight edge through a pixel separates its centre from a neighbour's.
pub const EDGE_CONTRAST: f32 = 4.0;

/// Renders `samples` (rounded up to a square) jittered samples per pixel of `radiance(origin,
/// direction, rng)`, each splatted through `filter` ([`splat`]), returning the mean and its
/// standard error per pixel. Pixels that [`edge_pixels`] finds on a contrasty edge take
/// `edge_samples` (rounded up to a square) instead, when that is more.
#[allow(clippy::too_many_arguments)]
pub fn render<F>(
    camera: &Camera,
    width: u32,
    height: u32,
    samples: u32,
    edge_samples: u32,
    seed: u64,
    filter: &Filter,
    radiance: F,
) -> Estimate
where
    F: Fn(Vec3, Vec3, &mut Pcg32) -> Rgb + Sync,
{
    let rays = CameraRays::new(camera, width, height);
    let side = |n: u32| (n.max(1) as f32).sqrt().ceil() as u32;
    let (k, edge_k) = (side(samples), side(edge_samples));
    let finite = |l: Rgb| if l.is_finite() { l } else { Rgb::ZERO };
    let dense = if edge_k > k {
        edge_pixels(width, height, |x, y| {
            let mut rng = pair_rng(seed, 8, y as u64, x as u64);
            let (o, d) = rays.ray(x as f32 + 0.5, y as f32 + 0.5);
            finite(radiance(o, d, &mut rng))
        })
    } else {
        Vec::new()
    };
    let mut estimate = splat(width, height, filter, |x, y, emit| {
        let mut rng = pair_rng(seed, 7, y as u64, x as u64);
        let n = strata(&dense, width, (x, y), k, edge_k);
        let share = 1.0 / (n * n) as f32;
        for s in 0..n * n {
            let (sx, sy) = (s % n, s / n);
            let (ju, jv) = (rng.random::<f32>(), rng.random::<f32>());
            let (u, v) = if n > k {
                // Jittered n-rooks (Chiu, Shirley & Wang 1994): stratified in the n × n cells and
                // in the n² rows and columns, so an edge along a row is resolved to 1/n².
                (
                    (sx as f32 + (sy as f32 + ju) / n as f32) / n as f32,
                    (sy as f32 + (sx as f32 + jv) / n as f32) / n as f32,
                )
            } else {
                ((sx as f32 + ju) / n as f32, (sy as f32 + jv) / n as f32)
            };
            let (px, py) = (x as f32 + u, y as f32 + v);
            let (o, d) = rays.ray(px, py);
            emit(px, py, finite(radiance(o, d, &mut rng)), share);
        }
    });
    estimate.samples_per_pixel = k * k;
    estimate
}

/// The pixels on a contrasty edge: those whose 3×3 neighbourhood's values `centre(x, y)` (the
/// radiance at each pixel's centre) differ in luminance by more than [`EDGE_CONTRAST`].
pub fn edge_pixels(width: u32, height: u32, centre: impl Fn(u32, u32) -> Rgb + Sync) -> Vec<bool> {
    let (w, h) = (width as usize, height as usize);
    let lum: Vec<f32> = (0..w * h)
        .into_par_iter()
        .map(|i| crate::color::luminance(centre((i % w) as u32, (i / w) as u32)))
        .collect();
    (0..w * h)
        .into_par_iter()
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
            for ny in y.saturating_sub(1)..(y + 2).min(h) {
                for nx in x.saturating_sub(1)..(x + 2).min(w) {
                    let l = lum[ny * w + nx];
                    (lo, hi) = (lo.min(l), hi.max(l));
                }
            }
            hi > 0.0 && hi > EDGE_CONTRAST * lo
        })
        .collect()
}

/// Strata per side for pixel (`x`, `y`) of an image `width` wide: `edge_k` where `dense` (from
/// [`edge_pixels`]; empty: nowhere) marks it, else `k`.
pub fn strata(dense: &[bool], width: u32, (x, y): (u32, u32), k: u32, edge_k: u32) -> u32 {
    match dense.get((y * width + x) as usize) {
        Some(true) => edge_k.max(k),
        _ => k.max(1),
    }
}

/// Weighted sums of the samples splatted into one pixel.
#[derive(Clone, Copy, Default)]
struct Sums {
    /// Σ w L.
    wl: Rgb,
    /// Σ w.
    w: f32,
    /// Σ w², Σ w² L, Σ w² L²: the variance of the weighted mean.
    w2: f32,
    w2l: Rgb,
    w2l2: Rgb,
}

impl Sums {
    fn add(&mut self, w: f32, l: Rgb) {
        self.wl += w * l;
        self.w += w;
        let w2 = w * w;
        self.w2 += w2;
        self.w2l += w2 * l;
        self.w2l2 += w2 * l * l;
    }

    fn merge(&mut self, o: &Sums) {
        self.wl += o.wl;
        self.w += o.w;
        self.w2 += o.w2;
        self.w2l += o.w2l;
        self.w2l2 += o.w2l2;
    }

    /// The weighted mean and its standard error: Σ w²(L − m)² / (Σ w)² (the delta-method
    /// variance of a ratio estimator), scaled by n/(n − 1) with Kish's effective sample count
    /// n = (Σ w)² / Σ w², so equal weights give the usual unbiased sample variance over n.
    fn mean_and_error(&self) -> (Rgb, Rgb) {
        if self.w <= 0.0 {
            return (Rgb::ZERO, Rgb::ZERO);
        }
        let mean = self.wl / self.w;
        let n = self.w * self.w / self.w2;
        if n <= 1.0 + 1e-6 {
            return (mean, Rgb::ZERO);
        }
        let ss = (self.w2l2 - 2.0 * mean * self.w2l + mean * mean * self.w2).max(Rgb::ZERO);
        let var = ss / (self.w * self.w) * (n / (n - 1.0));
        (mean, var.map(f32::sqrt))
    }
}

/// Reconstructs an image from samples: `sample_pixel(x, y, emit)` makes pixel (x, y)'s samples,
/// calling `emit(px, py, radiance, share)` with image positions in pixels (pixel (x, y) covers
/// [x, x+1) × [y, y+1)) and the sample's share of its pixel (1/its pixel's sample count); each
/// sample is added to every pixel whose centre lies within the filter's radius with weight
/// share·f(dx)·f(dy), and each pixel is Σ w L / Σ w (zero where the weights sum to ≤ 0, which
/// Mitchell's negative lobes allow only for degenerate samples).
///
/// Rows are sampled in parallel into per-row buffers covering the rows they reach, which are
/// then summed in row order, so the image does not depend on the thread count. With the box of
/// radius 0.5 each pixel is exactly the plain mean of its own samples. `samples_per_pixel` of
/// the result is 0: the caller knows it.
pub fn splat<S>(width: u32, height: u32, filter: &Filter, sample_pixel: S) -> Estimate
where
    S: Fn(u32, u32, &mut dyn FnMut(f32, f32, Rgb, f32)) + Sync,
{
    let (w, h) = (width as usize, height as usize);
    let reach = filter.reach() as usize;
    let band = 2 * reach + 1;
    let mut sums = vec![Sums::default(); w * h];
    // Rows per parallel batch: about 64 MiB of row buffers at most.
    let batch = ((64usize << 20) / (std::mem::size_of::<Sums>() * band * w.max(1))).clamp(1, 1024);
    let mut y0 = 0;
    while y0 < h {
        let y1 = (y0 + batch).min(h);
        let buffers: Vec<(usize, Vec<Sums>)> = (y0..y1)
            .into_par_iter()
            .map(|y| {
                let first = y.saturating_sub(reach);
                let last = (y + reach).min(h - 1);
                let mut buf = vec![Sums::default(); (last - first + 1) * w];
                for x in 0..w {
                    sample_pixel(x as u32, y as u32, &mut |px, py, l, share| {
                        let xs = span(px, filter.radius, x, reach, w);
                        let ys = span(py, filter.radius, y, reach, h);
                        for ty in ys {
                            let fy = share * filter.weight(py - (ty as f32 + 0.5));
                            if fy == 0.0 {
                                continue;
                            }
                            let row = &mut buf[(ty - first) * w..(ty - first + 1) * w];
                            for tx in xs.clone() {
                                let fx = filter.weight(px - (tx as f32 + 0.5));
                                if fx != 0.0 {
                                    row[tx].add(fx * fy, l);
                                }
                            }
                        }
                    });
                }
                (first, buf)
            })
            .collect();
        for (first, buf) in buffers {
            for (dst, src) in sums[first * w..first * w + buf.len()].iter_mut().zip(&buf) {
                dst.merge(src);
            }
        }
        y0 = y1;
    }
    let mut image = LinearImage::new(width, height);
    let mut std_error = vec![Rgb::ZERO; w * h];
    for ((s, p), e) in sums.iter().zip(image.pixels.iter_mut()).zip(std_error.iter_mut()) {
        (*p, *e) = s.mean_and_error();
    }
    Estimate {
        image,
        std_error,
        samples_per_pixel: 0,
    }
}

/// Pixels along one axis whose centres may lie within `radius` of position `p`, for a sample of
/// pixel `own`: at most `reach` away from it and inside [0, size).
fn span(p: f32, radius: f32, own: usize, reach: usize, size: usize) -> std::ops::Range<usize> {
    let lo = ((p - 0.5 - radius).floor().max(0.0) as usize).max(own.saturating_sub(reach));
    let hi = (((p - 0.5 + radius).ceil().max(0.0) as usize) + 1)
        .min(own + reach + 1)
        .min(size);
    lo..hi.max(lo)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::enums::PixelFilter;

    fn camera() -> Camera {
        Camera {
            name: "c".into(),
            position: Vec3::ZERO,
            look_at: Vec3::new(0.0, 0.0, -1.0),
            up: Vec3::Y,
            fov_deg: 60.0,
        }
    }

    /// A noisy radiance with structure, so pixels and their errors differ.
    fn noisy(_o: Vec3, d: Vec3, rng: &mut Pcg32) -> Rgb {
        Rgb::new(d.x.abs() * 3.0, rng.random::<f32>(), if d.y > 0.1 { 2.0 } else { 0.5 })
    }

    fn filters() -> Vec<Filter> {
        let mut all: Vec<Filter> = PixelFilter::ALL.iter().map(|(k, _, _)| Filter::new(*k)).collect();
        all.push(Filter::with(PixelFilter::Gaussian, 1.5, 0.5, 0.0, 0.0));
        all.push(Filter::with(PixelFilter::Mitchell, 2.0, 0.0, 0.5, 0.0));
        all
    }

    #[test]
    fn the_half_pixel_box_is_the_plain_per_pixel_mean() {
        // The loop this module had before filters: each pixel the mean of the samples whose image
        // positions fall in it, with the unbiased sample variance over n as its squared standard
        // error. (A jitter offset of (k − 1 + u)/k can round to 1 in f32, putting the sample on
        // the next pixel's edge: it belongs there, so the samples are binned by position.)
        let (w, h, spp, seed) = (13u32, 9u32, 9u32, 5u64);
        let cam = camera();
        let rays = CameraRays::new(&cam, w, h);
        let got = render(&cam, w, h, spp, 0, seed, &Filter::pixel_box(), noisy);
        let mut bins = vec![Vec::new(); (w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                let mut rng = pair_rng(seed, 7, y as u64, x as u64);
                for s in 0..spp {
                    let px = x as f32 + ((s % 3) as f32 + rng.random::<f32>()) / 3.0;
                    let py = y as f32 + ((s / 3) as f32 + rng.random::<f32>()) / 3.0;
                    let (o, d) = rays.ray(px, py);
                    let l = noisy(o, d, &mut rng);
                    let (bx, by) = ((px as u32).min(w - 1), (py as u32).min(h - 1));
                    bins[(by * w + bx) as usize].push(l);
                }
            }
        }
        for (i, samples) in bins.iter().enumerate() {
            let n = samples.len() as f32;
            let mean = samples.iter().copied().sum::<Rgb>() / n;
            let sum2 = samples.iter().map(|l| *l * *l).sum::<Rgb>();
            // Summed in another order: equal to f32 rounding of a dozen terms.
            let close = |a: Rgb, b: Rgb| (a - b).abs().max_element() <= 1e-6 * (1.0 + b.abs().max_element());
            assert!(
                close(got.image.pixels[i], mean),
                "pixel {i}: {} vs {mean}",
                got.image.pixels[i]
            );
            let var = (sum2 / n - mean * mean) * (n / (n - 1.0));
            let err = (var.max(Rgb::ZERO) / n).map(f32::sqrt);
            assert!((got.std_error[i] - err).abs().max_element() < 1e-5 * (1.0 + err.max_element()));
        }
    }

    #[test]
    fn a_constant_image_stays_constant() {
        // Σ f L / Σ f with L = c is c whatever the weights (Mitchell's negative ones included),
        // up to f32 rounding of the sums.
        for f in filters() {
            let est = splat(11, 7, &f, |x, y, emit| {
                let mut rng = pair_rng(3, 1, y as u64, x as u64);
                for _ in 0..5 {
                    emit(
                        x as f32 + rng.random::<f32>(),
                        y as f32 + rng.random::<f32>(),
                        Rgb::new(0.25, 1.0, 4.0),
                        0.2,
                    );
                }
            });
            for p in &est.image.pixels {
                assert!(
                    (*p - Rgb::new(0.25, 1.0, 4.0)).abs().max_element() < 4e-6 * 4.0,
                    "{f:?}: {p}"
                );
            }
            assert!(
                est.std_error.iter().all(|e| e.max_element() < 1e-5),
                "{f:?}: no spread, no error"
            );
        }
    }

    #[test]
    fn images_do_not_depend_on_the_thread_count() {
        for f in filters() {
            let run = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                pool.install(|| render(&camera(), 17, 12, 4, 0, 9, &f, noisy))
            };
            let (one, four) = (run(1), run(4));
            assert_eq!(one.image.pixels, four.image.pixels, "{f:?}");
            assert_eq!(one.std_error, four.std_error, "{f:?}");
        }
    }

    /// ∫_{-r}^{t} of the normalised filter: the image of a unit step at distance t from a pixel
    /// centre (closed forms; Mitchell by a fine midpoint rule of the 1D cubic).
    fn step_response(f: &Filter, t: f64) -> f64 {
        let r = f.radius as f64;
        let t = t.clamp(-r, r);
        match f.kind {
            PixelFilter::Box => (t + r) / (2.0 * r),
            PixelFilter::Tent => {
                if t <= 0.0 {
                    0.5 * (1.0 + t / r).powi(2)
                } else {
                    1.0 - 0.5 * (1.0 - t / r).powi(2)
                }
            }
            PixelFilter::Gaussian => {
                let s = f.stddev as f64;
                let erf = |x: f64| libm::erf(x / (s * std::f64::consts::SQRT_2));
                let g_r = (-r * r / (2.0 * s * s)).exp();
                let part = s * (std::f64::consts::PI / 2.0).sqrt() * (erf(t) + erf(r)) - g_r * (t + r);
                part / f.integral()
            }
            PixelFilter::Mitchell => {
                let steps = 100_000;
                let h = (t + r) / steps as f64;
                (0..steps)
                    .map(|i| mitchell_norm(f, -r + (i as f64 + 0.5) * h) * h)
                    .sum()
            }
        }
    }

    fn mitchell_norm(f: &Filter, d: f64) -> f64 {
        super::super::filter::mitchell((2.0 * d / f.radius as f64) as f32, f.b, f.c) as f64 * 2.0 / f.radius as f64
    }

    #[test]
    fn a_half_plane_edge_is_the_step_convolved_with_the_filter() {
        // Radiance 1 left of x = 9.37 px, 0 right of it, sampled on a 64 × 64 grid of stratum
        // centres per pixel: each pixel is the filter's step response at the edge's offset from
        // its centre. The grid sums the filter with spacing 1/64 px; the error is at most about
        // one spacing times the filter's peak (≤ 1/(σ√2π) ≈ 0.8 /px): under 0.015.
        let edge = 9.37f32;
        for f in filters() {
            let k = 64;
            let est = splat(20, 3, &f, |x, y, emit| {
                for j in 0..k {
                    for i in 0..k {
                        let px = x as f32 + (i as f32 + 0.5) / k as f32;
                        let py = y as f32 + (j as f32 + 0.5) / k as f32;
                        emit(
                            px,
                            py,
                            Rgb::splat(if px < edge { 1.0 } else { 0.0 }),
                            1.0 / (k * k) as f32,
                        );
                    }
                }
            });
            for y in 0..3 {
                for x in 0..20 {
                    let expected = step_response(&f, (edge - (x as f32 + 0.5)) as f64) as f32;
                    let got = est.image.pixels[y * 20 + x].x;
                    assert!((got - expected).abs() < 0.015, "{f:?} pixel {x}: {got} vs {expected}");
                }
            }
        }
    }

    #[test]
    fn a_contrasty_edge_is_sampled_densely_and_only_there() {
        // Radiance 100 left of x = 9.37 px, 1 right of it, at stratum centres, 2 × 2 per pixel
        // and 16 × 16 where `edge_pixels` says, with the half-pixel box: each pixel is its own
        // mean, so the edge pixel's coverage is a sixteenth-step count, off by at most 1/32 of
        // the contrast, and every other pixel is exact with four rays. The centres at 8.5 and
        // 9.5 px straddle the edge: pixels 8 and 9 are dense, and no others.
        let edge = 9.37f32;
        let radiance = |px: f32| Rgb::splat(if px < edge { 100.0 } else { 1.0 });
        let dense = edge_pixels(20, 2, |x, _| radiance(x as f32 + 0.5));
        for x in 0..20 {
            assert_eq!(dense[x], x == 8 || x == 9, "pixel {x}");
            assert_eq!(dense[20 + x], dense[x], "row 1, pixel {x}");
        }
        let est = splat(20, 2, &Filter::pixel_box(), |x, y, emit| {
            let k = strata(&dense, 20, (x, y), 2, 16);
            for j in 0..k {
                for i in 0..k {
                    let (px, py) = (
                        x as f32 + (i as f32 + 0.5) / k as f32,
                        y as f32 + (j as f32 + 0.5) / k as f32,
                    );
                    emit(px, py, radiance(px), 1.0 / (k * k) as f32);
                }
            }
        });
        for x in 0..20 {
            let covered = (edge - x as f32).clamp(0.0, 1.0);
            let exact = 100.0 * covered + (1.0 - covered);
            let got = est.image.pixels[x].x;
            let tolerance = if x == 9 { 99.0 / 32.0 } else { 1e-4 };
            assert!((got - exact).abs() <= tolerance, "pixel {x}: {got} vs {exact}");
        }
    }

    #[test]
    fn a_densely_sampled_pixel_weighs_like_any_other() {
        // Pixels of an odd column take each of their 4 samples 16 times over (64 samples, each
        // with share 1/64): with shares, every filter must give exactly the image of 4 samples
        // per pixel (up to f32 rounding), though the dense pixels' samples reach their neighbours.
        for f in filters() {
            let image = |repeat_odd: bool| {
                splat(12, 5, &f, |x, y, emit| {
                    let mut rng = pair_rng(11, 2, y as u64, x as u64);
                    let repeat = if repeat_odd && x % 2 == 1 { 16 } else { 1 };
                    for _ in 0..4 {
                        let (px, py) = (x as f32 + rng.random::<f32>(), y as f32 + rng.random::<f32>());
                        let l = Rgb::new(px, py * py, (px * 3.0).sin() + 2.0);
                        for _ in 0..repeat {
                            emit(px, py, l, 1.0 / (4 * repeat) as f32);
                        }
                    }
                })
                .image
            };
            let (sparse, dense) = (image(false), image(true));
            for (a, b) in sparse.pixels.iter().zip(&dense.pixels) {
                assert!(
                    (*a - *b).abs().max_element() < 1e-4 * (1.0 + a.abs().max_element()),
                    "{f:?}: {a} vs {b}"
                );
            }
        }
    }
}
