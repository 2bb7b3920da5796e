//! The lightmap's texels: what each one is baked from, the gutter filled by dilation, and the
//! seams between charts stitched.
//!
//! - **Baking** ([`bake_texels`]): every texel within √2 texels of a chart's surfaces (all that a
//!   bilinear lookup inside the chart can touch) is the mean of n×n sub-samples over its square;
//!   each sub-sample is clamped into the nearest surface of the chart (so border texels take the
//!   surface's own values, not the neighbour's) and skipped when it lies inside an object (the
//!   first surface along the normal is met from behind: under a block resting on the floor), so a
//!   texel straddling a contact line holds only the visible side's light. Texels with no sample
//!   left are not chart texels.
//! - **Dilation** ([`dilate`]): every other texel of a chart's rectangle (its gutter, and texels
//!   under resting objects) takes the value of its nearest chart texel (4-connected distance,
//!   within the rectangle), so bilinear filtering and the first mip levels see no black.
//! - **Seams** ([`seams`], [`stitch`]): an edge shared by surfaces in two charts, of one material
//!   and meeting at less than `smooth_angle_deg` (a smooth surface, not a crease, where the light
//!   really is continuous), is sampled every quarter texel; the chart texels under both bilinear
//!   lookups are moved, by Kaczmarz's projections (least change), until both sides agree — the
//!   approach of Unity's and ands/lightmapper's seam stitching. [`seam_mismatch`] is the largest
//!   difference left.

use glam::{Vec2, Vec3};
use rayon::prelude::*;

use super::unwrap::{Atlas, Chart, edge_neighbours};
use crate::color::Rgb;
use crate::enums::Shading;
use crate::mesh::Mesh;
use crate::prepared::{PreparedScene, SurfaceId};
use crate::render::{DisplayMesh, LinearImage};

/// Texels within this distance (in texels) of a chart's surfaces are baked: a bilinear lookup at
/// a point of the chart reads the four texels whose centres are within √2 of it.
const FOOTPRINT: f32 = std::f32::consts::SQRT_2 + 1e-3;

/// Bakes the chart texels of every chart: radiance B/π, W/(m²·sr), and which texels are chart
/// texels (the others are left zero for [`dilate`]).
pub fn bake_texels(
    scene: &PreparedScene,
    mesh: &Mesh,
    display: &DisplayMesh,
    shading: Shading,
    atlas: &Atlas,
    supersampling: u32,
) -> (LinearImage, Vec<bool>) {
    let tpm = atlas.texels_per_metre;
    let n = supersampling.max(1);
    // Rays start this far in front of the sub-sample (the display's BVH misses hits much
    // closer than this; a coplanar surface, such as a box's bottom on the floor, is behind it).
    let offset = 1e-3 * scene.scale();
    let baked: Vec<Vec<(u32, u32, Rgb)>> = atlas
        .charts
        .par_iter()
        .map(|chart| {
            let polygons: Vec<Vec<Vec2>> = chart
                .surfaces
                .iter()
                .map(|&s| {
                    scene.surfaces[s as usize]
                        .vertices
                        .iter()
                        .map(|p| chart.local(*p, tpm))
                        .collect()
                })
                .collect();
            let nearest = |c: Vec2| -> (usize, Vec2, f32) {
                let mut best = (0, c, f32::INFINITY);
                for (k, poly) in polygons.iter().enumerate() {
                    let q = nearest_in_convex(poly, c);
                    let d = (q - c).length();
                    if d < best.2 {
                        best = (k, q, d);
                    }
                }
                best
            };
            let mut out = Vec::new();
            for j in 0..chart.height {
                for i in 0..chart.width {
                    let c = Vec2::new(i as f32 + 0.5, j as f32 + 0.5);
                    if nearest(c).2 > FOOTPRINT {
                        continue;
                    }
                    let (mut sum, mut count) = (Rgb::ZERO, 0);
                    for sy in 0..n {
                        for sx in 0..n {
                            let p = Vec2::new(i as f32, j as f32)
                                + Vec2::new((sx as f32 + 0.5) / n as f32, (sy as f32 + 0.5) / n as f32);
                            let (k, q, _) = nearest(p);
                            // Just inside the polygon, so the ray below finds this surface's element.
                            let q = q + (centroid(&polygons[k]) - q).normalize_or_zero() * 1e-3;
                            let s = chart.surfaces[k] as usize;
                            let surface = &scene.surfaces[s];
                            let point = chart.lift(q, surface, tpm);
                            let nrm = surface.normal;
                            if inside_object(scene, point + nrm * offset, nrm) {
                                continue;
                            }
                            let Some(hit) = display.hit(point + nrm * offset, -nrm, 2.0 * offset) else {
                                continue;
                            };
                            if mesh.elements[hit.element].surface != SurfaceId(s as u32) {
                                continue;
                            }
                            sum += display.value(&hit, shading);
                            count += 1;
                        }
                    }
                    if count > 0 {
                        out.push((i, j, sum / count as f32 / std::f32::consts::PI));
                    }
                }
            }
            out
        })
        .collect();
    let mut image = LinearImage::new(atlas.width, atlas.height);
    let mut valid = vec![false; image.pixels.len()];
    for (chart, texels) in atlas.charts.iter().zip(baked) {
        for (i, j, value) in texels {
            let (x, y) = chart.atlas_texel(i, j);
            let k = (y * atlas.width + x) as usize;
            image.pixels[k] = value;
            valid[k] = true;
        }
    }
    (image, valid)
}

/// Whether a point (just off a surface, on its front) is inside an object: the first surface
/// along `direction` (the surface's normal) is met from its back.
fn inside_object(scene: &PreparedScene, origin: Vec3, direction: Vec3) -> bool {
    scene
        .caster
        .closest_hit(origin, direction, f32::INFINITY)
        .is_some_and(|hit| {
            let s = scene.triangle_surface[hit.triangle as usize];
            scene.surfaces[s.0 as usize].normal.dot(direction) > 0.0
        })
}

/// The point of a convex polygon (either winding) nearest to `p`: `p` itself when inside.
pub fn nearest_in_convex(polygon: &[Vec2], p: Vec2) -> Vec2 {
    let k = polygon.len();
    let area2: f32 = (0..k).map(|i| polygon[i].perp_dot(polygon[(i + 1) % k])).sum();
    let mut inside = true;
    let (mut nearest, mut nearest_d2) = (p, f32::INFINITY);
    for i in 0..k {
        let (a, b) = (polygon[i], polygon[(i + 1) % k]);
        let e = b - a;
        inside &= e.perp_dot(p - a) * area2 >= 0.0;
        let t = ((p - a).dot(e) / e.length_squared().max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
        let q = a + e * t;
        let d2 = (q - p).length_squared();
        if d2 < nearest_d2 {
            (nearest, nearest_d2) = (q, d2);
        }
    }
    if inside { p } else { nearest }
}

fn centroid(polygon: &[Vec2]) -> Vec2 {
    polygon.iter().copied().sum::<Vec2>() / polygon.len().max(1) as f32
}

/// Fills every non-chart texel of each chart's rectangle with its nearest chart texel's value
/// (breadth first from all chart texels at once, 4-neighbours, within the rectangle); marks
/// them valid. A rectangle with no chart texel stays as it is.
pub fn dilate(image: &mut LinearImage, valid: &mut [bool], charts: &[Chart]) {
    let w = image.width as usize;
    for c in charts {
        let (cw, ch) = if c.rotated {
            (c.height, c.width)
        } else {
            (c.width, c.height)
        };
        let (x0, y0) = (c.x as usize, c.y as usize);
        let mut frontier: Vec<(usize, usize)> = Vec::new();
        for y in y0..y0 + ch as usize {
            for x in x0..x0 + cw as usize {
                if valid[y * w + x] {
                    frontier.push((x, y));
                }
            }
        }
        while !frontier.is_empty() {
            let mut next = Vec::new();
            for &(x, y) in &frontier {
                let value = image.pixels[y * w + x];
                let around = [(x.wrapping_sub(1), y), (x + 1, y), (x, y.wrapping_sub(1)), (x, y + 1)];
                for (nx, ny) in around {
                    if nx < x0 || ny < y0 || nx >= x0 + cw as usize || ny >= y0 + ch as usize {
                        continue;
                    }
                    let k = ny * w + nx;
                    if !valid[k] {
                        valid[k] = true;
                        image.pixels[k] = value;
                        next.push((nx, ny));
                    }
                }
            }
            frontier = next;
        }
    }
}

/// One point of a stitched seam: the bilinear stencils (texel index, weight) that look it up on
/// either side.
#[derive(Clone, Debug)]
pub struct SeamSample {
    pub point: Vec3,
    pub sides: [[(usize, f32); 4]; 2],
}

/// The samples of every stitched seam: edges shared by surfaces in different charts, of one
/// material, whose normals are within `cos_smooth` (dot product) of each other; every quarter texel
/// along each edge.
pub fn seams(scene: &PreparedScene, atlas: &Atlas, cos_smooth: f32) -> Vec<SeamSample> {
    let tpm = atlas.texels_per_metre;
    let mut out = Vec::new();
    for (a, around) in edge_neighbours(&scene.surfaces).iter().enumerate() {
        for &(b, [p, q]) in around {
            let b = b as usize;
            let (ca, cb) = (atlas.surface_chart[a] as usize, atlas.surface_chart[b] as usize);
            let (sa, sb) = (&scene.surfaces[a], &scene.surfaces[b]);
            if a > b || ca == cb || sa.material != sb.material || sa.normal.dot(sb.normal) < cos_smooth {
                continue;
            }
            let count = ((p - q).length() * tpm * 4.0).ceil().max(2.0) as usize;
            for k in 0..count {
                let point = p + (q - p) * ((k as f32 + 0.5) / count as f32);
                let stencil = |c: &Chart| bilinear_stencil(c.to_atlas(c.local(point, tpm)), atlas.width, atlas.height);
                out.push(SeamSample {
                    point,
                    sides: [stencil(&atlas.charts[ca]), stencil(&atlas.charts[cb])],
                });
            }
        }
    }
    out
}

/// The four texels (index, weight) a bilinear lookup at continuous atlas texel coordinates
/// reads, clamped to the image's edge.
pub fn bilinear_stencil(at: Vec2, width: u32, height: u32) -> [(usize, f32); 4] {
    let (w, h) = (width as i64, height as i64);
    let (x, y) = (at.x - 0.5, at.y - 0.5);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let idx = |i: i64, j: i64| (j.clamp(0, h - 1) * w + i.clamp(0, w - 1)) as usize;
    let (i, j) = (x0 as i64, y0 as i64);
    [
        (idx(i, j), (1.0 - fx) * (1.0 - fy)),
        (idx(i + 1, j), fx * (1.0 - fy)),
        (idx(i, j + 1), (1.0 - fx) * fy),
        (idx(i + 1, j + 1), fx * fy),
    ]
}

fn lookup(image: &LinearImage, stencil: &[(usize, f32); 4]) -> Rgb {
    stencil.iter().map(|&(k, w)| image.pixels[k] * w).sum()
}

/// Moves chart texels until both sides of every seam sample agree: each pass projects every
/// sample's difference away by the least change of the texels under both lookups (an
/// orthogonal projection: Kaczmarz's method, which converges). Samples reading a non-chart texel are left alone.
pub fn stitch(image: &mut LinearImage, valid: &[bool], samples: &[SeamSample], passes: u32) {
    let usable: Vec<&SeamSample> = samples
        .iter()
        .filter(|s| s.sides.iter().flatten().all(|&(k, w)| w == 0.0 || valid[k]))
        .collect();
    for _ in 0..passes {
        let mut worst = 0.0f32;
        for s in &usable {
            let d = lookup(image, &s.sides[0]) - lookup(image, &s.sides[1]);
            worst = worst.max(d.abs().max_element());
            // The orthogonal projection onto "side 0 − side 1 = 0" (an oblique one, e.g. half the
            // difference to each side, need not converge).
            let norm: f32 = s.sides.iter().flatten().map(|(_, w)| w * w).sum();
            if norm <= 0.0 {
                continue;
            }
            for (side, sign) in [(0, -1.0f32), (1, 1.0)] {
                for &(k, w) in &s.sides[side] {
                    image.pixels[k] += d * (sign * w / norm);
                }
            }
        }
        if worst < 1e-7 {
            break;
        }
    }
}

/// The largest difference, over all seam samples and channels, between the two sides'
/// bilinear lookups, W/(m²·sr).
pub fn seam_mismatch(image: &LinearImage, samples: &[SeamSample]) -> f32 {
    samples
        .iter()
        .map(|s| {
            (lookup(image, &s.sides[0]) - lookup(image, &s.sides[1]))
                .abs()
                .max_element()
        })
        .fold(0.0, f32::max)
}
