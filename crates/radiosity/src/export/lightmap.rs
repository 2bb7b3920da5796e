//! Lightmaps: every surface's displayed radiosity as a texture, packed into one atlas (linear
//! radiance B/π in W/(m²·sr), written as EXR), with each baked vertex's atlas coordinates — so
//! a game engine can light the model without vertex colours' resolution limit.
//!
//! Each planar surface is parameterised by its own orthonormal basis, so texels are square in
//! metres (up to the per-side cap); rectangles are packed in shelves (sorted by height) with one
//! texel of padding filled from the nearest covered texel, so bilinear filtering does not bleed.

use glam::Vec3;

use crate::color::Rgb;
use crate::enums::Shading;
use crate::geometry::orthonormal_basis;
use crate::mesh::Mesh;
use crate::prepared::{PreparedScene, SurfaceId};
use crate::render::{DisplayMesh, LinearImage};
use crate::solve::Solution;

/// Resolution of a lightmap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightmapSettings {
    /// Texels per metre along each surface axis.
    pub texels_per_metre: f32,
    /// Width of the atlas, texels.
    pub atlas_width: u32,
    /// Most texels along a surface's side (larger surfaces get coarser texels).
    pub max_side: u32,
}

impl Default for LightmapSettings {
    fn default() -> Self {
        LightmapSettings {
            texels_per_metre: 128.0,
            atlas_width: 2048,
            max_side: 512,
        }
    }
}

impl LightmapSettings {
    /// Checks the texel density.
    pub fn validate(&self) -> Result<(), LightmapSettingsError> {
        let t = self.texels_per_metre;
        if !(t.is_finite() && t > 0.0 && t <= 10_000.0) {
            return Err(LightmapSettingsError { texels_per_metre: t });
        }
        Ok(())
    }
}

/// A texel density outside (0, 10000] texels per metre.
#[derive(Debug, thiserror::Error)]
#[error("texels per metre must be in (0, 10000], got {texels_per_metre}")]
pub struct LightmapSettingsError {
    pub texels_per_metre: f32,
}

/// One surface's place in the atlas.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chart {
    /// Top-left texel of the rectangle (padding included) and its size.
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
    origin: Vec3,
    tangent: Vec3,
    bitangent: Vec3,
    u0: f32,
    v0: f32,
    /// Texels per metre along each axis.
    scale_u: f32,
    scale_v: f32,
}

impl Chart {
    /// Atlas texel coordinates (continuous, texel centres at +0.5) of a point of the surface.
    fn texel(&self, p: Vec3) -> (f32, f32) {
        let d = p - self.origin;
        (
            self.x as f32 + 1.0 + (d.dot(self.tangent) - self.u0) * self.scale_u,
            self.y as f32 + 1.0 + (d.dot(self.bitangent) - self.v0) * self.scale_v,
        )
    }

    /// The surface point at the centre of texel (i, j) of this chart (padding at 0 and width − 1).
    fn point(&self, i: u32, j: u32) -> Vec3 {
        let u = self.u0 + (i as f32 - 0.5) / self.scale_u;
        let v = self.v0 + (j as f32 - 0.5) / self.scale_v;
        self.origin + self.tangent * u + self.bitangent * v
    }
}

/// A baked lightmap atlas.
#[derive(Clone, Debug)]
pub struct Lightmap {
    /// Radiance B/π per texel, W/(m²·sr).
    pub image: LinearImage,
    /// One chart per surface, by surface id.
    pub charts: Vec<Chart>,
}

impl Lightmap {
    /// Bakes the displayed radiosity (Gouraud over averaged vertices, with the ambient term if
    /// asked) of every surface.
    pub fn bake(
        scene: &PreparedScene,
        mesh: &Mesh,
        solution: &Solution,
        settings: &LightmapSettings,
        ambient: bool,
    ) -> Self {
        let display = DisplayMesh::new(mesh, solution, ambient);
        Self::bake_display(scene, mesh, &display, Shading::Gouraud, settings)
    }

    /// Bakes what `display` shows with `shading` (e.g. gathered vertices or quadratic elements,
    /// `pipeline::display_mesh`) on every surface: each texel is the displayed value at its
    /// centre, so a quadratic field is baked as such, not linearly.
    pub fn bake_display(
        scene: &PreparedScene,
        mesh: &Mesh,
        display: &DisplayMesh,
        shading: Shading,
        settings: &LightmapSettings,
    ) -> Self {
        let mut charts: Vec<Chart> = scene
            .surfaces
            .iter()
            .map(|s| {
                let (tangent, bitangent) = orthonormal_basis(s.normal);
                let origin = s.vertices[0];
                let (mut lo, mut hi) = (glam::Vec2::splat(f32::INFINITY), glam::Vec2::splat(f32::NEG_INFINITY));
                for p in &s.vertices {
                    let q = glam::Vec2::new((*p - origin).dot(tangent), (*p - origin).dot(bitangent));
                    lo = lo.min(q);
                    hi = hi.max(q);
                }
                let size = (hi - lo).max(glam::Vec2::splat(1e-6));
                let side = |len: f32| ((len * settings.texels_per_metre).ceil() as u32).clamp(1, settings.max_side);
                let (w, h) = (side(size.x), side(size.y));
                Chart {
                    x: 0,
                    y: 0,
                    width: w + 2,
                    height: h + 2,
                    origin,
                    tangent,
                    bitangent,
                    u0: lo.x,
                    v0: lo.y,
                    scale_u: w as f32 / size.x,
                    scale_v: h as f32 / size.y,
                }
            })
            .collect();
        // Shelf packing, tallest first.
        let width = settings
            .atlas_width
            .max(charts.iter().map(|c| c.width).max().unwrap_or(1));
        let mut order: Vec<usize> = (0..charts.len()).collect();
        order.sort_by_key(|&i| std::cmp::Reverse(charts[i].height));
        let (mut x, mut y, mut shelf) = (0u32, 0u32, 0u32);
        for &i in &order {
            let c = &mut charts[i];
            if x + c.width > width {
                x = 0;
                y += shelf;
                shelf = 0;
            }
            c.x = x;
            c.y = y;
            x += c.width;
            shelf = shelf.max(c.height);
        }
        let height = (y + shelf).max(1);

        let mut image = LinearImage::new(width, height);
        let mut covered = vec![false; (width * height) as usize];
        let offset = 1e-3 * scene.scale();
        for (s, c) in charts.iter().enumerate() {
            let n = scene.surfaces[s].normal;
            for j in 1..c.height - 1 {
                for i in 1..c.width - 1 {
                    let p = c.point(i, j);
                    // Down onto the surface from just in front of it; the element must be this
                    // surface's (texels outside the polygon stay uncovered).
                    let Some(hit) = display.hit(p + n * offset, -n, 2.0 * offset) else {
                        continue;
                    };
                    if mesh.elements[hit.element].surface != SurfaceId(s as u32) {
                        continue;
                    }
                    let k = ((c.y + j) * width + c.x + i) as usize;
                    image.pixels[k] = display.value(&hit, shading) / std::f32::consts::PI;
                    covered[k] = true;
                }
            }
        }
        dilate(&mut image, &mut covered, &charts);
        Lightmap { image, charts }
    }

    /// Atlas coordinates in [0, 1]² (origin at the top-left) of a point of surface `s`.
    pub fn uv(&self, s: SurfaceId, p: Vec3) -> [f32; 2] {
        let (x, y) = self.charts[s.0 as usize].texel(p);
        [x / self.image.width as f32, y / self.image.height as f32]
    }

    /// Coordinates of a point of surface `s` on the surface itself: metres along its chart's
    /// axes, from the corner of the surface's bounding rectangle (a material UV, before packing).
    pub fn surface_coords(&self, s: SurfaceId, p: Vec3) -> [f32; 2] {
        let c = &self.charts[s.0 as usize];
        let d = p - c.origin;
        [d.dot(c.tangent) - c.u0, d.dot(c.bitangent) - c.v0]
    }

    /// Bilinear lookup at atlas coordinates, W/(m²·sr).
    pub fn sample(&self, uv: [f32; 2]) -> Rgb {
        let (w, h) = (self.image.width as i64, self.image.height as i64);
        let x = uv[0] * w as f32 - 0.5;
        let y = uv[1] * h as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let at = |i: i64, j: i64| self.image.pixels[(j.clamp(0, h - 1) * w + i.clamp(0, w - 1)) as usize];
        let (i, j) = (x0 as i64, y0 as i64);
        (at(i, j) * (1.0 - fx) + at(i + 1, j) * fx) * (1.0 - fy)
            + (at(i, j + 1) * (1.0 - fx) + at(i + 1, j + 1) * fx) * fy
    }
}

/// Fills uncovered texels of each chart from covered 4-neighbours, repeatedly, so filtering at
/// polygon edges and in the padding sees the surface's own values.
fn dilate(image: &mut LinearImage, covered: &mut [bool], charts: &[Chart]) {
    let w = image.width as usize;
    for c in charts {
        for _ in 0..(c.width.max(c.height)) {
            let mut changed = false;
            for j in c.y..c.y + c.height {
                for i in c.x..c.x + c.width {
                    let k = j as usize * w + i as usize;
                    if covered[k] {
                        continue;
                    }
                    let (mut sum, mut n) = (Rgb::ZERO, 0);
                    for (di, dj) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                        let (ni, nj) = (i as i64 + di, j as i64 + dj);
                        if ni < c.x as i64
                            || nj < c.y as i64
                            || ni >= (c.x + c.width) as i64
                            || nj >= (c.y + c.height) as i64
                        {
                            continue;
                        }
                        let nk = nj as usize * w + ni as usize;
                        if covered[nk] {
                            sum += image.pixels[nk];
                            n += 1;
                        }
                    }
                    if n > 0 {
                        image.pixels[k] = sum / n as f32;
                        covered[k] = true;
                        changed = true;
                    }
                }
            }
            if !changed {
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Cornell box meshed uniformly (patches twice the element size) and solved to 1 %.
    fn solved_cornell_box(element_size: f32) -> (PreparedScene, Mesh, Solution) {
        let desc = crate::scene::builtin::builtin("cornell-box").unwrap();
        let scene = crate::testing::prepare(&desc);
        let mesh = crate::testing::mesh(&scene, element_size, 2.0 * element_size);
        let s = crate::testing::solve_settings(
            crate::enums::Solver::Progressive,
            crate::enums::FormFactorMethod::RayCast,
            1e-2,
        );
        let solution = crate::solve::solve(&scene, &mesh, &s, &crate::solve::Silent).unwrap();
        (scene, mesh, solution)
    }

    #[test]
    fn lightmap_reproduces_the_display_and_charts_do_not_overlap() {
        let (scene, mesh, solution) = solved_cornell_box(0.08);
        let map = Lightmap::bake(&scene, &mesh, &solution, &LightmapSettings::default(), false);
        for (a, ca) in map.charts.iter().enumerate() {
            assert!(ca.x + ca.width <= map.image.width && ca.y + ca.height <= map.image.height);
            for cb in &map.charts[a + 1..] {
                let apart = ca.x + ca.width <= cb.x
                    || cb.x + cb.width <= ca.x
                    || ca.y + ca.height <= cb.y
                    || cb.y + cb.height <= ca.y;
                assert!(apart, "charts overlap");
            }
        }
        // At every element centre, the atlas (bilinear) gives the displayed radiance: the Gouraud
        // field is bilinear inside an element and the texels (128/m on 8 cm elements) sample it
        // densely, so bilinear lookup is within 2 % of the brightest value.
        let values: Vec<Rgb> = (0..mesh.elements.len()).map(|e| solution.radiosity[e]).collect();
        let display = DisplayMesh::from_values(&mesh, values);
        let peak = solution.radiosity.iter().map(|b| b.max_element()).fold(0.0, f32::max) / std::f32::consts::PI;
        for (i, e) in mesh.elements.iter().enumerate() {
            let uv = map.uv(e.surface, e.center);
            assert!((0.0..=1.0).contains(&uv[0]) && (0.0..=1.0).contains(&uv[1]));
            let expected = display.interpolate(i, e.center) / std::f32::consts::PI;
            let got = map.sample(uv);
            assert!(
                (got - expected).abs().max_element() < 0.02 * peak,
                "element {i}: {got} vs {expected}"
            );
        }
    }

    #[test]
    fn lightmap_bakes_quadratic_elements_as_displayed() {
        let (scene, mesh, solution) = solved_cornell_box(0.12);
        let display = crate::pipeline::display_mesh(
            &scene,
            &mesh,
            &solution,
            &crate::render::ShadingSettings {
                shading: Shading::Quadratic,
                ..Default::default()
            },
            false,
        );
        let map = Lightmap::bake_display(
            &scene,
            &mesh,
            &display,
            Shading::Quadratic,
            &LightmapSettings::default(),
        );
        // At points inside every element the atlas gives the quadratic display's value (not the
        // Gouraud one): 128 texels/m on 12 cm elements sample the quadratic densely, so bilinear
        // lookup is within 2 % of the brightest value, and the test point is off any texel centre.
        let peak = map.image.pixels.iter().map(|p| p.max_element()).fold(0.0, f32::max);
        let (mut to_quadratic, mut to_gouraud, mut checked) = (0.0f64, 0.0f64, 0);
        for (i, e) in mesh.elements.iter().enumerate() {
            let p = e.center + 0.3 * (mesh.vertices[e.corners[0].0 as usize] - e.center);
            // Skip the ceiling above the light, 0.5 mm behind it.
            let Some(hit) = display
                .hit(p + e.normal * 1e-3, -e.normal, 1e-2)
                .filter(|h| h.element == i)
            else {
                continue;
            };
            checked += 1;
            let expected = display.value(&hit, Shading::Quadratic) / std::f32::consts::PI;
            let gouraud = display.value(&hit, Shading::Gouraud) / std::f32::consts::PI;
            let got = map.sample(map.uv(e.surface, p));
            assert!(
                (got - expected).abs().max_element() < 0.02 * peak,
                "element {i}: {got} vs {expected}"
            );
            to_quadratic += (got - expected).abs().max_element() as f64;
            to_gouraud += (got - gouraud).abs().max_element() as f64;
        }
        // And it is the quadratic field that was baked: the texels are, on the whole, far closer
        // to it than to the Gouraud interpolation of the same vertex nodes.
        assert!(to_quadratic < 0.5 * to_gouraud, "{to_quadratic} vs {to_gouraud}");
        assert!(
            checked > mesh.elements.len() * 9 / 10,
            "{checked} of {}",
            mesh.elements.len()
        );
    }
}
