//! Comparing two images of one view, A against a reference B: per-channel RMSE, the mean relative
//! error in luminance, the per-channel ratio of means, optionally without the emitters and the
//! edges, and a false-colour picture of |A − B|.
//!
//! Images are read as linear RGB: EXR and Radiance HDR as they are (radiance, W/(m²·sr)); 8- and
//! 16-bit PNG through the sRGB curve back to linear (their exposure is unknown, so compare PNGs
//! only with PNGs of the same exposure).
//!
//! Masks are computed from the reference B alone, so that A's noise or bias cannot move them:
//! - **emitters**: pixels of B whose luminance is at least [`EMITTER_FRACTION`] of B's largest;
//! - **edges**: pixels where B's luminance, smoothed by a 3×3 box (against the noise of a path
//!   traced reference), differs from a 4-neighbour's by more than [`EDGE_CONTRAST`] of the larger
//!   of the two, and their 4-neighbours (an edge pixel's value depends on where in it the edge
//!   falls, i.e. on the pixel filter, which differs between renderers).

use std::path::{Path, PathBuf};

use crate::color::{Rgb, luminance};
use crate::render::LinearImage;

/// Pixels of the reference at least this fraction of its brightest luminance count as emitters.
pub const EMITTER_FRACTION: f32 = 0.5;
/// Relative luminance step between neighbours (of the 3×3-smoothed reference) that marks an edge.
pub const EDGE_CONTRAST: f32 = 0.25;
/// Luminance of the reference below which a pixel is left out of the relative error, W/(m²·sr).
pub const RELATIVE_FLOOR: f32 = 1e-4;

crate::enums::named_enum! {
    /// Which pixels a comparison leaves out.
    pub enum CompareMask {
        /// Every pixel counts.
        None => ("none", "compare every pixel"),
        /// Leave out the directly seen emitters.
        Emitters => ("emitters", "leave out pixels at least half as bright as the reference's brightest"),
        /// Leave out the edges.
        Edges => ("edges", "leave out pixels at luminance steps of the (3x3 smoothed) reference and beside them"),
        /// Both.
        Both => ("both", "leave out emitters and edges"),
    }
}

/// The figures of a comparison of A against the reference B, over the pixels the mask keeps.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Comparison {
    pub width: u32,
    pub height: u32,
    /// Pixels compared (not masked).
    pub pixels: usize,
    /// Pixels left out by the mask.
    pub masked: usize,
    /// √(mean (A − B)²) per channel, in the images' units.
    pub rmse: [f32; 3],
    /// Mean over the compared pixels with reference luminance above [`RELATIVE_FLOOR`] of
    /// |Y(A) − Y(B)| / Y(B).
    pub mean_relative_error: f32,
    /// Mean of A and of B per channel over the compared pixels.
    pub mean_a: [f32; 3],
    pub mean_b: [f32; 3],
    /// mean(A) / mean(B) per channel (NaN where B's mean is 0).
    pub ratio_of_means: [f32; 3],
}

/// Errors reading or comparing images.
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    #[error("{file}: cannot read the image", file = .file.display())]
    Read {
        file: PathBuf,
        #[source]
        source: image::ImageError,
    },
    #[error("the images differ in size: {a_width}×{a_height} against {b_width}×{b_height}")]
    Size {
        a_width: u32,
        a_height: u32,
        b_width: u32,
        b_height: u32,
    },
    #[error("{file}", file = .file.display())]
    Write {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("could not encode the difference image: {0}")]
    Encode(#[from] image::ImageError),
}

/// sRGB-encoded value in [0, 1] → linear (IEC 61966-2-1).
pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// Reads an EXR, HDR or PNG as a linear image (see the module docs for PNG).
pub fn read_image(path: &Path) -> Result<LinearImage, CompareError> {
    let read = |source| CompareError::Read {
        file: path.to_path_buf(),
        source,
    };
    let img = image::ImageReader::open(path)
        .map_err(|e| read(image::ImageError::IoError(e)))?
        .with_guessed_format()
        .map_err(|e| read(image::ImageError::IoError(e)))?
        .decode()
        .map_err(read)?;
    let encoded = !matches!(img.color(), image::ColorType::Rgb32F | image::ColorType::Rgba32F);
    let rgb = img.to_rgb32f();
    let decode = |v: f32| if encoded { srgb_to_linear(v) } else { v };
    Ok(LinearImage {
        width: rgb.width(),
        height: rgb.height(),
        pixels: rgb
            .pixels()
            .map(|p| Rgb::new(decode(p[0]), decode(p[1]), decode(p[2])))
            .collect(),
    })
}

/// Which pixels of `reference` the mask leaves out (true: left out), row-major.
pub fn mask(reference: &LinearImage, which: CompareMask) -> Vec<bool> {
    let n = reference.pixels.len();
    let mut out = vec![false; n];
    let lum: Vec<f32> = reference.pixels.iter().map(|p| luminance(*p)).collect();
    if matches!(which, CompareMask::Emitters | CompareMask::Both) {
        let max = lum.iter().copied().fold(0.0f32, f32::max);
        if max > 0.0 {
            for (o, l) in out.iter_mut().zip(&lum) {
                *o |= *l >= EMITTER_FRACTION * max;
            }
        }
    }
    if matches!(which, CompareMask::Edges | CompareMask::Both) {
        let (w, h) = (reference.width as usize, reference.height as usize);
        let smooth = box3(&lum, w, h);
        let mut edge = vec![false; n];
        let step = |a: f32, b: f32| (a - b).abs() > EDGE_CONTRAST * a.max(b);
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if x + 1 < w && step(smooth[i], smooth[i + 1]) {
                    edge[i] = true;
                    edge[i + 1] = true;
                }
                if y + 1 < h && step(smooth[i], smooth[i + w]) {
                    edge[i] = true;
                    edge[i + w] = true;
                }
            }
        }
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let near = edge[i]
                    || (x > 0 && edge[i - 1])
                    || (x + 1 < w && edge[i + 1])
                    || (y > 0 && edge[i - w])
                    || (y + 1 < h && edge[i + w]);
                out[i] |= near;
            }
        }
    }
    out
}

/// The 3×3 box average of a w×h field (fewer neighbours at the border).
fn box3(v: &[f32], w: usize, h: usize) -> Vec<f32> {
    let mut out = vec![0.0; v.len()];
    for y in 0..h {
        for x in 0..w {
            let (mut s, mut k) = (0.0, 0);
            for yy in y.saturating_sub(1)..(y + 2).min(h) {
                for xx in x.saturating_sub(1)..(x + 2).min(w) {
                    s += v[yy * w + xx];
                    k += 1;
                }
            }
            out[y * w + x] = s / k as f32;
        }
    }
    out
}

/// Compares `a` against the reference `b` over the pixels `mask` keeps.
pub fn compare(a: &LinearImage, b: &LinearImage, which: CompareMask) -> Result<Comparison, CompareError> {
    if (a.width, a.height) != (b.width, b.height) {
        return Err(CompareError::Size {
            a_width: a.width,
            a_height: a.height,
            b_width: b.width,
            b_height: b.height,
        });
    }
    let masked = mask(b, which);
    let (mut sq, mut sa, mut sb) = ([0.0f64; 3], [0.0f64; 3], [0.0f64; 3]);
    let (mut rel, mut rel_n, mut n) = (0.0f64, 0usize, 0usize);
    for ((pa, pb), m) in a.pixels.iter().zip(&b.pixels).zip(&masked) {
        if *m {
            continue;
        }
        n += 1;
        for c in 0..3 {
            let d = (pa[c] - pb[c]) as f64;
            sq[c] += d * d;
            sa[c] += pa[c] as f64;
            sb[c] += pb[c] as f64;
        }
        let yb = luminance(*pb);
        if yb > RELATIVE_FLOOR {
            rel += ((luminance(*pa) - yb).abs() / yb) as f64;
            rel_n += 1;
        }
    }
    let per = |s: [f64; 3]| s.map(|x| if n > 0 { (x / n as f64) as f32 } else { 0.0 });
    let (mean_a, mean_b) = (per(sa), per(sb));
    Ok(Comparison {
        width: a.width,
        height: a.height,
        pixels: n,
        masked: masked.len() - n,
        rmse: per(sq).map(f32::sqrt),
        mean_relative_error: if rel_n > 0 { (rel / rel_n as f64) as f32 } else { 0.0 },
        mean_a,
        mean_b,
        ratio_of_means: [0, 1, 2].map(|c| {
            if mean_b[c] != 0.0 {
                mean_a[c] / mean_b[c]
            } else {
                f32::NAN
            }
        }),
    })
}

/// The false-colour picture of |Y(A) − Y(B)| (luminance, the images' units): viridis from 0 to
/// the 99th percentile of the compared pixels (brighter ones saturate), masked pixels grey, each
/// pixel drawn as a square of an integer size so the picture is at least 256 pixels across, with a
/// legend bar and the figures below. Both images must have the same size.
pub fn difference_image(a: &LinearImage, b: &LinearImage, which: CompareMask, stats: &Comparison) -> image::RgbImage {
    use crate::grid::{colour_map, fill, short, text};
    let (w, h) = (a.width, a.height);
    let masked = mask(b, which);
    let diff: Vec<f32> = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(pa, pb)| (luminance(*pa) - luminance(*pb)).abs())
        .collect();
    let mut kept: Vec<f32> = diff
        .iter()
        .zip(&masked)
        .filter(|(_, m)| !**m)
        .map(|(d, _)| *d)
        .collect();
    kept.sort_by(f32::total_cmp);
    let top = kept
        .get(((kept.len() as f32 * 0.99) as usize).min(kept.len().saturating_sub(1)))
        .copied()
        .filter(|t| *t > 0.0)
        .unwrap_or(1.0);
    let cell = (256 / w.max(h).max(1)).max(1);
    let margin = 16;
    let (map_w, map_h) = (w * cell, h * cell);
    let bar_h = map_h.max(160);
    let lines = [
        "|Y(A) - Y(B)|".to_string(),
        format!(
            "RMSE {} {} {}",
            short(stats.rmse[0]),
            short(stats.rmse[1]),
            short(stats.rmse[2])
        ),
        format!("rel. err {}", short(stats.mean_relative_error)),
        format!(
            "A/B {} {} {}",
            short(stats.ratio_of_means[0]),
            short(stats.ratio_of_means[1]),
            short(stats.ratio_of_means[2])
        ),
        format!("mask {which}: {} px (grey)", stats.masked),
    ];
    let text_w = lines.iter().map(|l| l.len() as u32 * 8).max().unwrap_or(0);
    let width = 2 * margin + (map_w + 16 + 20 + 6 + 80).max(text_w);
    let height = 2 * margin + bar_h + 12 + lines.len() as u32 * 12;
    let mut img = image::RgbImage::from_pixel(width, height, image::Rgb([255, 255, 255]));
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let colour = if masked[i] {
                [160, 160, 160]
            } else {
                colour_map(diff[i] / top)
            };
            fill(&mut img, margin + x * cell, margin + y * cell, cell, cell, colour);
        }
    }
    crate::grid::legend(&mut img, margin + map_w + 16, margin, bar_h, top);
    let y0 = margin + bar_h + 12;
    for (i, line) in lines.iter().enumerate() {
        text(&mut img, margin, y0 + 12 * i as u32, 1, line);
    }
    img
}

/// Writes [`difference_image`] as a PNG, atomically.
pub fn write_difference(
    path: &Path,
    a: &LinearImage,
    b: &LinearImage,
    which: CompareMask,
    stats: &Comparison,
) -> Result<(), CompareError> {
    let img = difference_image(a, b, which, stats);
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)?;
    crate::output::write_bytes_atomically(path, &bytes).map_err(|source| CompareError::Write {
        file: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests;
