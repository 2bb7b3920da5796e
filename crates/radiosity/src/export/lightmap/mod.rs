//! Lightmaps: the displayed radiosity of every surface as a texture atlas (linear radiance B/π
//! in W/(m²·sr), written as EXR and embedded in a `.glb` as 8-bit sRGB), with each baked
//! vertex's atlas coordinates, laid out so a game engine can ship it.
//!
//! The stages, one file each:
//! - [`unwrap`]: charts grown over whole objects (adjacent surfaces within `chart_angle_deg` of a
//!   seed's normal), projected at one texel density (texels per metre), packed with gutters
//!   (`padding`) by the `crunch` rectangle packer;
//! - [`texels`]: each texel baked from sub-samples clamped into its chart's surfaces, skipping
//!   points inside objects (no light from under a resting block); the gutters dilated from the
//!   nearest chart texel; seams between charts of one smooth surface stitched.
//!
//! [`LightmapStats`] reports the atlas fill rate and the largest seam mismatch left.

pub mod texels;
pub mod unwrap;

use glam::{Vec2, Vec3};

use crate::color::Rgb;
use crate::enums::Shading;
use crate::geometry::orthonormal_basis;
use crate::mesh::Mesh;
use crate::prepared::{PreparedScene, SurfaceId};
use crate::render::{DisplayMesh, LinearImage};
use crate::solve::Solution;

pub use unwrap::{Atlas, Chart};

/// How a lightmap is unwrapped and baked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightmapSettings {
    /// Texel density, texels per metre, on every chart (lowered uniformly when the atlas would
    /// exceed `max_size`; [`LightmapStats::texels_per_metre`] says what was used).
    pub texels_per_metre: f32,
    /// Gutter texels around each chart's rectangle (beyond the one-texel bilinear ring), filled
    /// by dilation: 2 keeps bilinear filtering and the first mip level clean.
    pub padding: u32,
    /// Largest angle, degrees, between a chart's seed normal and any surface in the chart.
    pub chart_angle_deg: f32,
    /// Seams between charts are stitched where the two surfaces share a material and their
    /// normals are less than this many degrees apart (a smooth surface, not a crease).
    pub smooth_angle_deg: f32,
    /// Sub-samples per texel along each axis.
    pub supersampling: u32,
    /// Largest atlas side, texels.
    pub max_size: u32,
    /// Whether to stitch seams (off only to measure what stitching does).
    pub stitch: bool,
}

impl Default for LightmapSettings {
    fn default() -> Self {
        LightmapSettings {
            texels_per_metre: 128.0,
            padding: 2,
            chart_angle_deg: 30.0,
            smooth_angle_deg: 45.0,
            supersampling: 3,
            max_size: 8192,
            stitch: true,
        }
    }
}

impl LightmapSettings {
    /// Checks every value's range.
    pub fn validate(&self) -> Result<(), LightmapSettingsError> {
        let t = self.texels_per_metre;
        if !(t.is_finite() && t > 0.0 && t <= 10_000.0) {
            return Err(LightmapSettingsError::TexelsPerMetre(t));
        }
        if self.padding > 64 {
            return Err(LightmapSettingsError::Padding(self.padding));
        }
        for a in [self.chart_angle_deg, self.smooth_angle_deg] {
            if !(0.0..=89.0).contains(&a) {
                return Err(LightmapSettingsError::Angle(a));
            }
        }
        if !(1..=8).contains(&self.supersampling) {
            return Err(LightmapSettingsError::Supersampling(self.supersampling));
        }
        if !(16..=16384).contains(&self.max_size) {
            return Err(LightmapSettingsError::MaxSize(self.max_size));
        }
        Ok(())
    }
}

/// A lightmap setting out of range.
#[derive(Debug, PartialEq, thiserror::Error)]
pub enum LightmapSettingsError {
    #[error("texels per metre must be in (0, 10000], got {0}")]
    TexelsPerMetre(f32),
    #[error("lightmap padding must be at most 64 texels, got {0}")]
    Padding(u32),
    #[error("lightmap chart and smoothing angles must be in [0, 89] degrees, got {0}")]
    Angle(f32),
    #[error("lightmap supersampling must be 1 to 8, got {0}")]
    Supersampling(u32),
    #[error("lightmap atlas size must be 16 to 16384 texels, got {0}")]
    MaxSize(u32),
}

/// Figures of a baked atlas.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightmapStats {
    pub charts: usize,
    /// Texel density used, texels per metre.
    pub texels_per_metre: f32,
    /// Fraction of the atlas's area covered by charts (the surfaces' projected areas in texels
    /// over width × height).
    pub fill_rate: f32,
    /// Largest difference between the two sides' bilinear lookups along stitched seams,
    /// W/(m²·sr), after stitching and before it.
    pub seam_mismatch: f32,
    pub seam_mismatch_unstitched: f32,
    /// Seam sample points (every quarter texel along the stitched edges).
    pub seam_samples: usize,
    /// The brightest texel, W/(m²·sr) (the scale for the mismatch).
    pub peak: f32,
}

/// A surface's own isometric axes (for `TEXCOORD_0`, metres).
#[derive(Clone, Copy, Debug, PartialEq)]
struct SurfaceAxes {
    origin: Vec3,
    tangent: Vec3,
    bitangent: Vec3,
    lo: Vec2,
}

/// A baked lightmap atlas.
#[derive(Clone, Debug)]
pub struct Lightmap {
    /// Radiance B/π per texel, W/(m²·sr).
    pub image: LinearImage,
    /// The unwrap: charts and their places.
    pub atlas: Atlas,
    pub stats: LightmapStats,
    /// Which texels are chart texels (baked), not gutter or background.
    pub chart_texels: Vec<bool>,
    axes: Vec<SurfaceAxes>,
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
    /// `pipeline::display_mesh`) on every surface: each texel is the mean displayed value over
    /// its sub-samples, so a quadratic field is baked as such, not linearly.
    pub fn bake_display(
        scene: &PreparedScene,
        mesh: &Mesh,
        display: &DisplayMesh,
        shading: Shading,
        settings: &LightmapSettings,
    ) -> Self {
        let atlas = unwrap::unwrap(&scene.surfaces, settings);
        let (mut image, mut valid) = texels::bake_texels(scene, mesh, display, shading, &atlas, settings.supersampling);
        let chart_texels = valid.clone();
        let samples = texels::seams(scene, &atlas, settings.smooth_angle_deg.to_radians().cos());
        let seam_mismatch_unstitched = texels::seam_mismatch(&image, &samples);
        if settings.stitch {
            texels::stitch(&mut image, &valid, &samples, 200);
        }
        texels::dilate(&mut image, &mut valid, &atlas.charts);
        let tpm = atlas.texels_per_metre;
        let covered: f64 = atlas
            .charts
            .iter()
            .flat_map(|c| c.surfaces.iter().map(move |&s| (c, s)))
            .map(|(c, s)| {
                let surface = &scene.surfaces[s as usize];
                surface.area as f64 * surface.normal.dot(c.normal).abs() as f64
            })
            .sum::<f64>()
            * (tpm as f64).powi(2);
        let stats = LightmapStats {
            charts: atlas.charts.len(),
            texels_per_metre: tpm,
            fill_rate: (covered / (atlas.width as f64 * atlas.height as f64)) as f32,
            seam_mismatch: texels::seam_mismatch(&image, &samples),
            seam_mismatch_unstitched,
            seam_samples: samples.len(),
            peak: image.pixels.iter().map(|p| p.max_element()).fold(0.0, f32::max),
        };
        let axes = scene
            .surfaces
            .iter()
            .map(|s| {
                let (tangent, bitangent) = orthonormal_basis(s.normal);
                let origin = s.vertices[0];
                let lo = s
                    .vertices
                    .iter()
                    .map(|p| Vec2::new((*p - origin).dot(tangent), (*p - origin).dot(bitangent)))
                    .fold(Vec2::splat(f32::INFINITY), Vec2::min);
                SurfaceAxes {
                    origin,
                    tangent,
                    bitangent,
                    lo,
                }
            })
            .collect();
        Lightmap {
            image,
            atlas,
            stats,
            chart_texels,
            axes,
        }
    }

    /// Continuous atlas texel coordinates (texel centres at +0.5) of a point of surface `s`.
    pub fn texel(&self, s: SurfaceId, p: Vec3) -> Vec2 {
        let c = &self.atlas.charts[self.atlas.surface_chart[s.0 as usize] as usize];
        c.to_atlas(c.local(p, self.atlas.texels_per_metre))
    }

    /// Atlas coordinates in [0, 1]² (origin at the top-left) of a point of surface `s`.
    pub fn uv(&self, s: SurfaceId, p: Vec3) -> [f32; 2] {
        let t = self.texel(s, p);
        [t.x / self.image.width as f32, t.y / self.image.height as f32]
    }

    /// Coordinates of a point of surface `s` on the surface itself: metres along its own axes,
    /// from the corner of the surface's bounding rectangle (a material UV, isometric).
    pub fn surface_coords(&self, s: SurfaceId, p: Vec3) -> [f32; 2] {
        let a = &self.axes[s.0 as usize];
        let d = p - a.origin;
        [d.dot(a.tangent) - a.lo.x, d.dot(a.bitangent) - a.lo.y]
    }

    /// Bilinear lookup at atlas coordinates, W/(m²·sr), clamped to the edge.
    pub fn sample(&self, uv: [f32; 2]) -> Rgb {
        let at = Vec2::new(uv[0] * self.image.width as f32, uv[1] * self.image.height as f32);
        texels::bilinear_stencil(at, self.image.width, self.image.height)
            .iter()
            .map(|&(k, w)| self.image.pixels[k] * w)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{MaterialDesc, Shape};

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
        let rect = |c: &Chart| {
            let (w, h) = if c.rotated {
                (c.height, c.width)
            } else {
                (c.width, c.height)
            };
            (c.x, c.y, w, h)
        };
        for (a, ca) in map.atlas.charts.iter().enumerate() {
            let (ax, ay, aw, ah) = rect(ca);
            assert!(ax + aw <= map.image.width && ay + ah <= map.image.height);
            for cb in &map.atlas.charts[a + 1..] {
                let (bx, by, bw, bh) = rect(cb);
                let apart = ax + aw <= bx || bx + bw <= ax || ay + ah <= by || by + bh <= ay;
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

    /// The bilinear lookups, from either side, along the edge shared by surfaces `a` and `b`.
    fn along_edge(map: &Lightmap, scene: &PreparedScene, a: usize, b: usize) -> Vec<(Rgb, Rgb)> {
        let around = unwrap::edge_neighbours(&scene.surfaces);
        let &(_, [p, q]) = around[a]
            .iter()
            .find(|(t, _)| *t as usize == b)
            .expect("the surfaces share an edge");
        // Every 1/7 of a texel, off the corners (where a third surface may meet the edge).
        let n = ((p - q).length() * map.stats.texels_per_metre * 7.0) as usize;
        (1..n)
            .map(|k| {
                let x = p + (q - p) * (k as f32 / n as f32);
                (
                    map.sample(map.uv(SurfaceId(a as u32), x)),
                    map.sample(map.uv(SurfaceId(b as u32), x)),
                )
            })
            .collect()
    }

    #[test]
    fn texels_on_both_sides_of_a_stitched_seam_agree() {
        // The Cornell box's red wall is two coplanar triangles of one material, two objects, so
        // two charts sharing the diagonal edge: a seam through a flat wall.
        let (scene, mesh, solution) = solved_cornell_box(0.08);
        let find = |name: &str| scene.surfaces.iter().position(|s| s.object == name).unwrap();
        let (lower, upper) = (find("red wall (lower)"), find("red wall (upper)"));
        let settings = LightmapSettings {
            texels_per_metre: 64.0,
            ..Default::default()
        };
        let map = Lightmap::bake(&scene, &mesh, &solution, &settings, false);
        assert_ne!(map.atlas.surface_chart[lower], map.atlas.surface_chart[upper]);
        let raw = Lightmap::bake(
            &scene,
            &mesh,
            &solution,
            &LightmapSettings {
                stitch: false,
                ..settings
            },
            false,
        );
        // Tolerances are relative to the wall's own brightness along the edge.
        let raw_edge = along_edge(&raw, &scene, lower, upper);
        let local = raw_edge
            .iter()
            .map(|(a, b)| a.max(*b).max_element())
            .fold(0.0, f32::max);
        // Before stitching the sides differ (each triangle's Gouraud vertices average only its
        // own elements, and the texel grids differ): the test below can fail.
        let before = raw_edge
            .iter()
            .map(|(a, b)| (*a - *b).abs().max_element())
            .fold(0.0, f32::max);
        assert!(before > 0.01 * local, "{before} vs {local}");
        // After: within 0.1 % of the wall's brightness at every point, between the quarter-texel
        // samples that were stitched too (the lookups are bilinear, so agreement at samples a
        // quarter texel apart leaves only the bilinear cross term, measured here at 1/7 texel steps) —
        // under a quarter of an 8-bit step even where the wall is exposed to white.
        let stitched = along_edge(&map, &scene, lower, upper);
        for (a, b) in &stitched {
            assert!((*a - *b).abs().max_element() < 1e-3 * local, "{a} vs {b}, wall {local}");
        }
        assert!(map.stats.seam_samples > 0);
        // The stitched value is a compromise of the two sides, not something new: within the
        // range the unstitched sides span, plus 0.1 % of the wall's brightness.
        for ((a, b), (ra, rb)) in stitched.iter().zip(&raw_edge) {
            let (lo, hi) = (ra.min(*rb), ra.max(*rb));
            for v in [*a, *b] {
                let slack = Rgb::splat(1e-3 * local);
                assert!(
                    v.cmpge(lo - slack).all() && v.cmple(hi + slack).all(),
                    "{v} outside {lo}..{hi}"
                );
            }
        }
    }

    #[test]
    fn a_sphere_unwraps_into_few_charts_with_stitched_seams() {
        // A 16 × 24 facet sphere on a lit floor: charts grow over its facets (30° cones), so far
        // fewer charts than facets, and every seam between them is stitched.
        let desc = crate::testing::floor_scene(
            MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]),
            1.0,
            vec![MaterialDesc::diffuse("ball", [0.7; 3], [0.0; 3])],
            vec![crate::testing::object(
                "ball",
                "ball",
                Shape::Sphere {
                    center: [0.0, 0.4, 0.0],
                    radius: 0.3,
                    stacks: 16,
                    slices: 24,
                },
            )],
            vec![crate::testing::point_light([0.5, 1.5, 0.3], [40.0; 3])],
        );
        let scene = crate::testing::prepare(&desc);
        let mesh = crate::testing::mesh(&scene, 0.1, 0.2);
        let s = crate::testing::solve_settings(
            crate::enums::Solver::Progressive,
            crate::enums::FormFactorMethod::RayCast,
            1e-2,
        );
        let solution = crate::solve::solve(&scene, &mesh, &s, &crate::solve::Silent).unwrap();
        let settings = LightmapSettings {
            texels_per_metre: 64.0,
            ..Default::default()
        };
        let map = Lightmap::bake(&scene, &mesh, &solution, &settings, false);
        let facets = scene.surfaces.iter().filter(|s| s.object == "ball").count();
        let ball_charts: std::collections::HashSet<u32> = (0..scene.surfaces.len())
            .filter(|&s| scene.surfaces[s].object == "ball")
            .map(|s| map.atlas.surface_chart[s])
            .collect();
        assert!(
            facets >= 300 && ball_charts.len() * 10 < facets,
            "{} charts for {facets} facets",
            ball_charts.len()
        );
        // Every chart's members lie within 30° of its seed's normal.
        for c in &map.atlas.charts {
            for &s in &c.surfaces {
                assert!(scene.surfaces[s as usize].normal.dot(c.normal) >= 30f32.to_radians().cos() - 1e-6);
            }
        }
        // Seams between charts of the ball agree within one 8-bit step (1/255, 0.39 %) of the
        // peak exposed to white; where three charts meet at a vertex two seams pull at the same
        // texels, and 200 passes leave about half that (0.2 % measured).
        assert!(map.stats.seam_samples > 100, "{}", map.stats.seam_samples);
        assert!(map.stats.seam_mismatch_unstitched > 10.0 * map.stats.seam_mismatch);
        assert!(
            map.stats.seam_mismatch < map.stats.peak / 255.0,
            "{} vs peak {}",
            map.stats.seam_mismatch,
            map.stats.peak
        );
    }

    #[test]
    fn gutter_texels_equal_their_nearest_chart_texel() {
        let (scene, mesh, solution) = solved_cornell_box(0.1);
        let settings = LightmapSettings {
            texels_per_metre: 48.0,
            padding: 3,
            ..Default::default()
        };
        let map = Lightmap::bake(&scene, &mesh, &solution, &settings, false);
        let w = map.image.width as usize;
        let mut gutters = 0;
        for c in &map.atlas.charts {
            let (cw, ch) = if c.rotated {
                (c.height, c.width)
            } else {
                (c.width, c.height)
            };
            let texels: Vec<(i64, i64)> = (c.y..c.y + ch)
                .flat_map(|y| (c.x..c.x + cw).map(move |x| (x as i64, y as i64)))
                .collect();
            let chart: Vec<(i64, i64)> = texels
                .iter()
                .copied()
                .filter(|&(x, y)| map.chart_texels[y as usize * w + x as usize])
                .collect();
            assert!(!chart.is_empty());
            for &(x, y) in texels
                .iter()
                .filter(|&&(x, y)| !map.chart_texels[y as usize * w + x as usize])
            {
                gutters += 1;
                // Brute force: the chart texels at the least 4-connected (Manhattan) distance;
                // the gutter texel holds exactly one of their values.
                let d = |&(i, j): &(i64, i64)| (i - x).abs() + (j - y).abs();
                let least = chart.iter().map(d).min().unwrap();
                let value = map.image.pixels[y as usize * w + x as usize];
                assert!(
                    chart
                        .iter()
                        .filter(|t| d(t) == least)
                        .any(|&(i, j)| map.image.pixels[j as usize * w + i as usize] == value),
                    "gutter texel ({x}, {y}) is no nearest chart texel's value"
                );
            }
        }
        // Each rectangle has at least its padding ring of gutter.
        assert!(gutters > map.atlas.charts.len() * 4 * 3);
    }

    #[test]
    fn fill_rate_is_the_charts_area_over_the_atlas() {
        // One 1 m square at 32 texels/m: a 32 × 32 chart, one filter texel and 2 of padding each
        // side, so a 38 × 38 atlas of which 1024 texels are chart: 1024 / 1444.
        let desc = crate::testing::floor_scene(
            MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]),
            0.5,
            vec![],
            vec![],
            vec![crate::testing::point_light([0.0, 1.0, 0.0], [10.0; 3])],
        );
        let scene = crate::testing::prepare(&desc);
        let mesh = crate::testing::mesh(&scene, 0.1, 0.2);
        let s = crate::testing::solve_settings(
            crate::enums::Solver::Progressive,
            crate::enums::FormFactorMethod::RayCast,
            1e-2,
        );
        let solution = crate::solve::solve(&scene, &mesh, &s, &crate::solve::Silent).unwrap();
        let settings = LightmapSettings {
            texels_per_metre: 32.0,
            ..Default::default()
        };
        let map = Lightmap::bake(&scene, &mesh, &solution, &settings, false);
        assert_eq!((map.image.width, map.image.height), (38, 38));
        // Areas in f32: the quad's area is exact to ~1e-6.
        assert!(
            (map.stats.fill_rate - 1024.0 / 1444.0).abs() < 1e-4,
            "{}",
            map.stats.fill_rate
        );
        assert_eq!(map.stats.charts, 1);
        // The Cornell box, many charts of mixed sizes: the packer fills well over a third of
        // the atlas (charts plus their 3-texel margins are the rest), and never more than all.
        let (scene, mesh, solution) = solved_cornell_box(0.1);
        let map = Lightmap::bake(
            &scene,
            &mesh,
            &solution,
            &LightmapSettings {
                texels_per_metre: 64.0,
                ..settings
            },
            false,
        );
        assert!(
            map.stats.fill_rate > 0.4 && map.stats.fill_rate <= 1.0,
            "{}",
            map.stats.fill_rate
        );
    }

    #[test]
    fn no_texel_takes_light_from_under_a_resting_box() {
        // A 0.4 m box resting on a lit floor, uniform 5 cm elements, 32 texels/m (3 cm texels):
        // the box's edges cut through texels of the floor.
        let desc = crate::testing::floor_scene(
            MaterialDesc::diffuse("floor", [0.6; 3], [0.0; 3]),
            1.0,
            vec![MaterialDesc::diffuse("box", [0.6; 3], [0.0; 3])],
            vec![crate::testing::object(
                "box",
                "box",
                Shape::Box {
                    min: [-0.2, 0.0, -0.2],
                    max: [0.2, 0.4, 0.2],
                    inside: false,
                    faces: Default::default(),
                },
            )],
            vec![crate::testing::point_light([0.6, 1.2, 0.5], [60.0; 3])],
        );
        let scene = crate::testing::prepare(&desc);
        let mesh = crate::testing::mesh(&scene, 0.05, 0.1);
        let s = crate::testing::solve_settings(
            crate::enums::Solver::Progressive,
            crate::enums::FormFactorMethod::RayCast,
            1e-2,
        );
        let solution = crate::solve::solve(&scene, &mesh, &s, &crate::solve::Silent).unwrap();
        let settings = LightmapSettings {
            texels_per_metre: 32.0,
            ..Default::default()
        };
        let map = Lightmap::bake(&scene, &mesh, &solution, &settings, false);
        let floor = scene.surfaces.iter().position(|s| s.object == "floor").unwrap();
        let chart = &map.atlas.charts[map.atlas.surface_chart[floor] as usize];
        let tpm = map.stats.texels_per_metre;
        let half = 0.5 / tpm;
        // Every floor texel whose whole square lies under the box (|x|, |z| < 0.2 − half a texel
        // diagonal) is no chart texel: none of its sub-samples was kept.
        let (mut under, mut straddling) = (0, 0);
        for j in 0..chart.height {
            for i in 0..chart.width {
                let p = chart.lift(Vec2::new(i as f32 + 0.5, j as f32 + 0.5), &scene.surfaces[floor], tpm);
                let (x, y) = chart.atlas_texel(i, j);
                let k = (y * map.image.width + x) as usize;
                let reach = p.x.abs().max(p.z.abs());
                if reach < 0.2 - std::f32::consts::SQRT_2 * half {
                    under += 1;
                    assert!(!map.chart_texels[k], "texel ({i}, {j}) at {p} under the box was baked");
                } else if reach < 0.2 + half && map.chart_texels[k] {
                    straddling += 1;
                }
            }
        }
        assert!(under > 100 && straddling > 20, "{under} under, {straddling} straddling");
    }
}
