//! Illuminance on a work plane: the lighting designer's question "how much light reaches the
//! desks?", answered on a regular grid of points over an axis-aligned plane.
//!
//! The work plane is virtual: it casts no shadow and reflects nothing. At each grid point with
//! the plane's normal n (the +axis direction: `y=0.8` faces up),
//!
//! - **direct** irradiance is re-traced from every light: area emitters by the exact
//!   point-to-polygon form factor × stratified shadow-ray visibility, point and spot lights by
//!   I(ω)·cos θ / r² with a shadow ray ([`Lights::irradiance`]);
//! - **indirect** irradiance is gathered over the hemisphere against the radiosity solution:
//!   cosine-distributed rays, each seeing the reflected radiosity B − E of the element it hits, so
//!   E_indirect ≈ mean(B − E) (the two-pass renderers' final gather).
//!
//! Values are irradiance in W/m², or illuminance in lux (683 lm/W × Rec. 709 luminance, see
//! [`crate::photometry`]) when the scene gives any light in photometric units. The summary is
//! over the scalar value (the luminance of the RGB irradiance, in the same units): minimum,
//! maximum, mean and the uniformity U₀ = min / mean of lighting standards (EN 12464-1).
//!
//! Grid points inside a solid object (rays along most axis directions meet back faces) are
//! still computed (they get no light from outside) but left out of the summary and drawn grey.

use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use glam::Vec3;
use rayon::prelude::*;

use crate::color::{Rgb, luminance};
use crate::enums::Shading;
use crate::form_factor::ray_cast::{pair_rng, strata_for};
use crate::mesh::Mesh;
use crate::photometry::Units;
use crate::prepared::PreparedScene;
use crate::render::display::DisplayMesh;
use crate::render::lights::Lights;
use crate::render::two_pass::{gather_irradiance, reflected_radiosity};
use crate::solve::Solution;

/// Most grid points a grid may have.
pub const MAX_POINTS: usize = 4_000_000;

/// An axis-aligned plane `axis = offset` whose normal points along +axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorkPlane {
    /// 0 for x, 1 for y, 2 for z.
    pub axis: usize,
    /// Position along the axis, m.
    pub offset: f32,
}

const AXES: [&str; 3] = ["x", "y", "z"];

impl WorkPlane {
    /// The horizontal plane at height `y`, facing up.
    pub fn horizontal(y: f32) -> Self {
        WorkPlane { axis: 1, offset: y }
    }

    /// The unit normal, +axis.
    pub fn normal(&self) -> Vec3 {
        let mut n = Vec3::ZERO;
        n[self.axis] = 1.0;
        n
    }

    /// The in-plane axes (u, v) grid coordinates and regions are given in: (x, z) for a y-plane
    /// (a plan), (z, y) for an x-plane, (x, y) for a z-plane.
    pub fn in_plane_axes(&self) -> (usize, usize) {
        match self.axis {
            0 => (2, 1),
            1 => (0, 2),
            _ => (0, 1),
        }
    }

    /// The names of the in-plane axes, e.g. `("x", "z")`.
    pub fn in_plane_names(&self) -> (&'static str, &'static str) {
        let (u, v) = self.in_plane_axes();
        (AXES[u], AXES[v])
    }

    /// The world point of in-plane coordinates (u, v).
    pub fn point(&self, u: f32, v: f32) -> Vec3 {
        let (a, b) = self.in_plane_axes();
        let mut p = Vec3::ZERO;
        p[self.axis] = self.offset;
        p[a] = u;
        p[b] = v;
        p
    }
}

impl fmt::Display for WorkPlane {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}={}", AXES[self.axis], self.offset)
    }
}

impl FromStr for WorkPlane {
    type Err = GridError;

    /// `x=…`, `y=…` or `z=…` (metres; spaces allowed around `=`).
    fn from_str(s: &str) -> Result<Self, GridError> {
        let bad = |reason: &str| GridError::BadPlane {
            text: s.to_string(),
            reason: reason.to_string(),
        };
        let (axis, value) = s
            .split_once('=')
            .ok_or_else(|| bad("expected AXIS=OFFSET, e.g. y=0.8"))?;
        let axis = match axis.trim().to_ascii_lowercase().as_str() {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return Err(bad("the axis must be x, y or z")),
        };
        let offset: f32 = value.trim().parse().map_err(|_| bad("the offset is not a number"))?;
        if !offset.is_finite() {
            return Err(bad("the offset is not finite"));
        }
        Ok(WorkPlane { axis, offset })
    }
}

/// A rectangle in the plane's (u, v) coordinates ([`WorkPlane::in_plane_axes`]), m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Region {
    pub u0: f32,
    pub v0: f32,
    pub u1: f32,
    pub v1: f32,
}

impl FromStr for Region {
    type Err = GridError;

    /// `u0,v0,u1,v1` with u0 ≤ u1 and v0 ≤ v1, e.g. `x0,z0,x1,z1` on a y-plane.
    fn from_str(s: &str) -> Result<Self, GridError> {
        let bad = |reason: &str| GridError::BadRegion {
            text: s.to_string(),
            reason: reason.to_string(),
        };
        let values: Vec<f32> = s
            .split(',')
            .map(|t| t.trim().parse::<f32>())
            .collect::<Result<_, _>>()
            .map_err(|_| bad("expected four numbers u0,v0,u1,v1"))?;
        let [u0, v0, u1, v1] = values[..] else {
            return Err(bad("expected four numbers u0,v0,u1,v1"));
        };
        let region = Region { u0, v0, u1, v1 };
        region.check().map_err(|e| bad(&e))?;
        Ok(region)
    }
}

impl Region {
    fn check(&self) -> Result<(), String> {
        if ![self.u0, self.v0, self.u1, self.v1].iter().all(|x| x.is_finite()) {
            return Err("a corner is not finite".into());
        }
        if self.u1 < self.u0 || self.v1 < self.v0 {
            return Err("the second corner must not be below the first (u0 ≤ u1, v0 ≤ v1)".into());
        }
        Ok(())
    }
}

/// Settings of a grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSettings {
    pub plane: WorkPlane,
    /// The rectangle to cover; `None` for the scene's bounds in the plane's axes.
    pub region: Option<Region>,
    /// Distance between grid points, m.
    pub spacing: f32,
    /// Shadow rays per area light per point (rounded to a square).
    pub light_rays: u32,
    /// Hemisphere rays per point for indirect light (rounded up to a square).
    pub gather_rays: u32,
    /// How gather rays read the solution: one value per element, or interpolated.
    pub shading: Shading,
    /// Add the ambient term of an unconverged progressive solution to indirect light.
    pub ambient: bool,
    pub seed: u64,
}

impl GridSettings {
    /// A grid over the scene's bounds on `plane` with the default sampling.
    pub fn new(plane: WorkPlane, spacing: f32) -> Self {
        GridSettings {
            plane,
            region: None,
            spacing,
            light_rays: 16,
            gather_rays: 256,
            shading: Shading::Gouraud,
            ambient: true,
            seed: 1,
        }
    }

    /// Checks the spacing, the ray counts and the region (the point count needs the scene: see
    /// [`illuminance_grid`]).
    pub fn validate(&self) -> Result<(), GridError> {
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(GridError::BadSpacing { value: self.spacing });
        }
        for (what, value, max) in [
            ("light rays", self.light_rays, 1 << 12),
            ("gather rays", self.gather_rays, 1 << 16),
        ] {
            if !(1..=max).contains(&value) {
                return Err(GridError::BadRays { what, value, max });
            }
        }
        if let Some(r) = self.region {
            r.check().map_err(|reason| GridError::BadRegion {
                text: format!("{},{},{},{}", r.u0, r.v0, r.u1, r.v1),
                reason,
            })?;
        }
        Ok(())
    }
}

/// Minimum, maximum, mean and uniformity of a grid's scalar values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridSummary {
    pub units: Units,
    pub points: usize,
    pub min: f32,
    pub max: f32,
    pub mean: f32,
    /// U₀ = min / mean (0 when the mean is 0).
    pub uniformity: f32,
}

impl GridSummary {
    /// The summary of a list of values.
    pub fn of(values: &[f32], units: Units) -> Self {
        let min = values.iter().copied().fold(f32::INFINITY, f32::min);
        let max = values.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mean = (values.iter().map(|&v| v as f64).sum::<f64>() / values.len().max(1) as f64) as f32;
        GridSummary {
            units,
            points: values.len(),
            min,
            max,
            mean,
            uniformity: if mean > 0.0 { min / mean } else { 0.0 },
        }
    }
}

impl fmt::Display for GridSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let u = self.units.symbol();
        write!(
            f,
            "{} points: min {} {u}, max {} {u}, mean {} {u}, uniformity U0 = min/mean {:.3}",
            self.points,
            short(self.min),
            short(self.max),
            short(self.mean),
            self.uniformity
        )
    }
}

/// The computed grid: points row by row (v outer, u inner), each with its irradiance.
#[derive(Clone, Debug)]
pub struct IlluminanceGrid {
    pub plane: WorkPlane,
    pub units: Units,
    /// Grid coordinates along u (columns) and v (rows), m.
    pub u: Vec<f32>,
    pub v: Vec<f32>,
    /// World positions, `v.len() × u.len()`, row-major.
    pub points: Vec<Vec3>,
    /// Total (direct + indirect) per channel, in `units` ([`Units::convert`]).
    pub values: Vec<Rgb>,
    /// The direct part of `values`.
    pub direct: Vec<Rgb>,
    /// Whether each point lies inside a solid object (left out of the summary).
    pub inside: Vec<bool>,
    /// Over the points outside objects (all points if every one is inside).
    pub summary: GridSummary,
}

impl IlluminanceGrid {
    pub fn columns(&self) -> usize {
        self.u.len()
    }

    pub fn rows(&self) -> usize {
        self.v.len()
    }

    /// The scalar value of point `i`: the luminance of its RGB value (lux, or W/m²).
    pub fn scalar(&self, i: usize) -> f32 {
        luminance(self.values[i])
    }

    /// The CSV text: a header naming the units, then one line per point.
    pub fn write_csv(&self, out: &mut impl Write) -> std::io::Result<()> {
        let u = self.units.symbol();
        writeln!(
            out,
            "x [m],y [m],z [m],illuminance_r [{u}],illuminance_g [{u}],illuminance_b [{u}],illuminance [{u}]"
        )?;
        for (i, (p, e)) in self.points.iter().zip(&self.values).enumerate() {
            writeln!(
                out,
                "{},{},{},{},{},{},{}",
                p.x,
                p.y,
                p.z,
                e.x,
                e.y,
                e.z,
                self.scalar(i)
            )?;
        }
        Ok(())
    }

    /// Writes [`Self::write_csv`] to a file, atomically ([`crate::output::write_atomically`]).
    pub fn save_csv(&self, path: &Path) -> Result<(), GridError> {
        crate::output::write_atomically(path, |mut out| self.write_csv(&mut out)).map_err(|source| GridError::Io {
            file: path.to_path_buf(),
            source,
        })
    }

    /// The false-colour picture ([`heat_map`]) as PNG bytes.
    pub fn png_bytes(&self, path: &Path) -> Result<Vec<u8>, GridError> {
        let mut bytes = std::io::Cursor::new(Vec::new());
        heat_map(self)
            .write_to(&mut bytes, image::ImageFormat::Png)
            .map_err(|source| GridError::Image {
                file: path.to_path_buf(),
                source,
            })?;
        Ok(bytes.into_inner())
    }

    /// The false-colour picture ([`heat_map`]) as a PNG, written atomically.
    pub fn save_png(&self, path: &Path) -> Result<(), GridError> {
        let bytes = self.png_bytes(path)?;
        crate::output::write_bytes_atomically(path, &bytes).map_err(|source| GridError::Io {
            file: path.to_path_buf(),
            source,
        })
    }
}

/// The region a grid covers: its own, or the scene's `bounds` in the plane's axes.
pub fn grid_region(settings: &GridSettings, bounds: (Vec3, Vec3)) -> Result<Region, GridError> {
    let plane = settings.plane;
    Ok(match settings.region {
        Some(r) => {
            r.check().map_err(|reason| GridError::BadRegion {
                text: format!("{},{},{},{}", r.u0, r.v0, r.u1, r.v1),
                reason,
            })?;
            r
        }
        None => {
            let (a, b) = plane.in_plane_axes();
            let (lo, hi) = bounds;
            Region {
                u0: lo[a],
                v0: lo[b],
                u1: hi[a],
                v1: hi[b],
            }
        }
    })
}

/// The grid's columns and rows over the scene's `bounds` (or the settings' region), without
/// making them: checked before a solve. Refuses a bad spacing or region, and more than
/// [`MAX_POINTS`] points (counted in wide integers, so no count overflows).
pub fn point_count(settings: &GridSettings, bounds: (Vec3, Vec3)) -> Result<(usize, usize), GridError> {
    settings.validate()?;
    let region = grid_region(settings, bounds)?;
    let (a, b) = settings.plane.in_plane_names();
    let u = axis_count(a, region.u0, region.u1, settings.spacing)?;
    let v = axis_count(b, region.v0, region.v1, settings.spacing)?;
    if u.saturating_mul(v) > MAX_POINTS as u64 {
        // The exact product where it fits, else the real one in floating point (the integer
        // counts saturate at 2⁶⁴ − 1).
        let width = |a: f32, b: f32| ((b as f64 - a as f64).max(0.0) / settings.spacing as f64).max(1.0);
        let count = match u.checked_mul(v) {
            Some(n) => n as f64,
            None => width(region.u0, region.u1) * width(region.v0, region.v1),
        };
        return Err(GridError::TooManyPoints {
            count,
            limit: MAX_POINTS,
        });
    }
    Ok((u as usize, v as usize))
}

/// A count for messages: exact below 10¹⁵, else in scientific notation.
fn approx(count: f64) -> String {
    if count < 1e15 {
        format!("{count:.0}")
    } else {
        format!("about {count:.2e}")
    }
}

/// [`axis_points`]' count for [a, b] (the same arithmetic), as a 64-bit integer.
fn axis_count(axis: &'static str, a: f32, b: f32, spacing: f32) -> Result<u64, GridError> {
    let width = (b - a).max(0.0);
    if !width.is_finite() {
        return Err(GridError::InfiniteExtent { axis, from: a, to: b });
    }
    // `as` saturates from floats: 2·10³⁰ m at 0.25 m is u64::MAX, which the limit then refuses.
    Ok(((width / spacing + 1e-4).floor() as u64).max(1))
}

/// Computes the grid for a solved scene.
pub fn illuminance_grid(
    scene: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
    settings: &GridSettings,
) -> Result<IlluminanceGrid, GridError> {
    illuminance_grid_rows(scene, mesh, solution, settings, 0..usize::MAX)
}

/// The rows `rows` (clamped to the grid's) of [`illuminance_grid`], with the same values: each
/// point's random numbers are seeded by its index in the whole grid, so bands computed apart
/// (on other machines) and stacked equal the whole grid. The summary covers these rows only.
pub fn illuminance_grid_rows(
    scene: &PreparedScene,
    mesh: &Mesh,
    solution: &Solution,
    settings: &GridSettings,
    rows: std::ops::Range<usize>,
) -> Result<IlluminanceGrid, GridError> {
    let plane = settings.plane;
    point_count(settings, scene.bounds)?;
    let region = grid_region(settings, scene.bounds)?;
    let u = axis_points(region.u0, region.u1, settings.spacing);
    let all_v = axis_points(region.v0, region.v1, settings.spacing);
    let rows = rows.start.min(all_v.len())..rows.end.min(all_v.len());
    let first_point = rows.start * u.len();
    let v = all_v[rows].to_vec();
    let count = u.len() * v.len();
    let mut points: Vec<Vec3> = Vec::new();
    points.try_reserve_exact(count).map_err(|_| GridError::OutOfMemory {
        what: "points",
        bytes: (count * std::mem::size_of::<Vec3>()) as u64,
    })?;
    points.extend(v.iter().flat_map(|&b| u.iter().map(move |&a| plane.point(a, b))));

    let lights = Lights::new(scene);
    let ambient = if settings.ambient { solution.ambient } else { Rgb::ZERO };
    let reflected_values = reflected_radiosity(mesh, solution, ambient);
    let display = DisplayMesh::from_values(mesh, reflected_values.clone());
    let reflected = display.field(reflected_values);
    let epsilon = scene.ray_offset();
    let n = plane.normal();
    let strata = strata_for(settings.light_rays);
    let inside: Vec<bool> = points.par_iter().map(|&p| inside_solid(&display, p)).collect();
    let (direct, total): (Vec<Rgb>, Vec<Rgb>) = points
        .par_iter()
        .enumerate()
        .map(|(i, &p)| {
            let mut rng = pair_rng(settings.seed, 11, (first_point + i) as u64, 0);
            let direct = lights.irradiance(p, n, strata, &mut rng);
            let indirect = gather_irradiance(
                &display,
                &reflected,
                p,
                n,
                settings.gather_rays,
                epsilon,
                settings.shading,
                &mut rng,
            );
            (direct, direct + indirect)
        })
        .unzip();
    let units = if scene.photometric {
        Units::Photometric
    } else {
        Units::Radiometric
    };
    let values: Vec<Rgb> = total.into_iter().map(|e| units.convert(e)).collect();
    let direct = direct.into_iter().map(|e| units.convert(e)).collect();
    let mut scalars: Vec<f32> = values
        .iter()
        .zip(&inside)
        .filter(|(_, inside)| !**inside)
        .map(|(e, _)| luminance(*e))
        .collect();
    if scalars.is_empty() {
        scalars = values.iter().map(|e| luminance(*e)).collect();
    }
    Ok(IlluminanceGrid {
        plane,
        units,
        summary: GridSummary::of(&scalars, units),
        u,
        v,
        points,
        values,
        direct,
        inside,
    })
}

/// Whether `p` is enclosed: rays along at least four of ±x, ±y, ±z meet the back of a surface
/// first (four, not six, so that a block standing on the floor without a bottom face counts).
fn inside_solid(display: &DisplayMesh, p: Vec3) -> bool {
    [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z]
        .iter()
        .filter(|&&d| display.hit(p, d, f32::INFINITY).is_some_and(|h| !h.front))
        .count()
        >= 4
}

/// Points `spacing` apart across [a, b], centred: the centres of `spacing`-wide cells, as many
/// as fit (at least one, at the middle).
pub fn axis_points(a: f32, b: f32, spacing: f32) -> Vec<f32> {
    let width = (b - a).max(0.0);
    let n = ((width / spacing + 1e-4).floor() as usize).max(1);
    let start = a + 0.5 * (width - (n - 1) as f32 * spacing);
    (0..n).map(|i| start + i as f32 * spacing).collect()
}

/// Errors of grids.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    #[error("work plane `{text}`: {reason} (e.g. `y=0.8`: the plane y = 0.8 m, facing +y)")]
    BadPlane { text: String, reason: String },
    #[error("region `{text}`: {reason} (e.g. `0,0,4,3`: u0,v0,u1,v1 in metres)")]
    BadRegion { text: String, reason: String },
    #[error("grid spacing must be a positive number of metres, got {value}")]
    BadSpacing { value: f32 },
    #[error("{what} {value} is out of range: 1 to {max}")]
    BadRays { what: &'static str, value: u32, max: u32 },
    #[error("the grid would have {} points, more than {limit}; use a larger spacing or a smaller region", approx(*.count))]
    TooManyPoints { count: f64, limit: usize },
    #[error("the grid's extent along {axis} ({from} to {to} m) is not a finite width")]
    InfiniteExtent { axis: &'static str, from: f32, to: f32 },
    #[error("the grid's {what} ({bytes} bytes) cannot be allocated")]
    OutOfMemory { what: &'static str, bytes: u64 },
    #[error("{file}: cannot write", file = .file.display())]
    Io {
        file: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: cannot encode image", file = .file.display())]
    Image {
        file: PathBuf,
        #[source]
        source: image::ImageError,
    },
}

// --- The false-colour picture -------------------------------------------------------------------

/// Viridis (van der Walt & Smith 2015) at nine evenly spaced points, sRGB 8-bit: perceptually
/// uniform, readable in grey and by colour-blind viewers.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 44, 122],
    [59, 81, 139],
    [44, 113, 142],
    [33, 144, 141],
    [39, 173, 129],
    [92, 200, 99],
    [170, 220, 50],
    [253, 231, 37],
];

/// The colour of t ∈ [0, 1] on the map (linear between the table's points).
pub fn colour_map(t: f32) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (VIRIDIS.len() - 1) as f32;
    let i = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - i as f32;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    [0, 1, 2].map(|k| (a[k] as f32 + f * (b[k] as f32 - a[k] as f32)).round() as u8)
}

/// Where the parts of the heat map go, in pixels. The map's cells are `cell` pixels square; the
/// legend bar stands to its right, the text (title, min, max, mean, U₀) below.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HeatMapLayout {
    pub cell: u32,
    pub width: u32,
    pub height: u32,
    pub map_width: u32,
    pub map_height: u32,
    /// Height of the legend bar (at least [`HeatMapLayout::MIN_BAR`]).
    pub bar_height: u32,
}

impl HeatMapLayout {
    /// Margin around everything.
    pub const MARGIN: u32 = 16;
    /// The longer side of the map aims at this many pixels.
    pub const TARGET: u32 = 480;
    /// Cells are between these sizes.
    pub const MIN_CELL: u32 = 2;
    pub const MAX_CELL: u32 = 48;
    /// Gap, bar, gap and labels (10 characters of 8 px) to the right of the map.
    pub const LEGEND_WIDTH: u32 = 16 + 20 + 6 + 80;
    pub const MIN_BAR: u32 = 160;
    /// Six lines of 2× text (16 px + 4 px) under a 12 px gap.
    pub const TEXT_HEIGHT: u32 = 12 + 6 * 20;
    /// The text lines are at most 24 characters of 16 px.
    pub const TEXT_WIDTH: u32 = 24 * 16;

    /// The layout of a grid of `columns × rows` points.
    pub fn new(columns: usize, rows: usize) -> Self {
        let longest = columns.max(rows).max(1) as u32;
        let cell = (Self::TARGET / longest).clamp(Self::MIN_CELL, Self::MAX_CELL);
        let map_width = columns as u32 * cell;
        let map_height = rows as u32 * cell;
        let bar_height = map_height.max(Self::MIN_BAR);
        HeatMapLayout {
            cell,
            width: 2 * Self::MARGIN + (map_width + Self::LEGEND_WIDTH).max(Self::TEXT_WIDTH),
            height: 2 * Self::MARGIN + bar_height + Self::TEXT_HEIGHT,
            map_width,
            map_height,
            bar_height,
        }
    }
}

/// The grid as a false-colour picture: one square per point on a colour scale from 0 to the
/// maximum (viridis; points inside objects grey), a legend bar, and the minimum, maximum, mean and
/// U₀ written below. A
/// y-plane is drawn as a plan (+x right, +z down); vertical planes with +y up.
pub fn heat_map(grid: &IlluminanceGrid) -> image::RgbImage {
    let (columns, rows) = (grid.columns(), grid.rows());
    let layout = HeatMapLayout::new(columns, rows);
    let mut img = image::RgbImage::from_pixel(layout.width, layout.height, image::Rgb([255, 255, 255]));
    let m = HeatMapLayout::MARGIN;
    let s = grid.summary;
    let scale = if s.max > 0.0 { s.max } else { 1.0 };
    let plan = grid.plane.axis == 1;
    for r in 0..rows {
        // Image row `r` shows grid row `r` on a plan, the reversed order (v up) otherwise.
        let row = if plan { r } else { rows - 1 - r };
        for c in 0..columns {
            let i = row * columns + c;
            let colour = if grid.inside[i] {
                [160, 160, 160]
            } else {
                colour_map(grid.scalar(i) / scale)
            };
            fill(
                &mut img,
                m + c as u32 * layout.cell,
                m + r as u32 * layout.cell,
                layout.cell,
                layout.cell,
                colour,
            );
        }
    }
    let bar_h = layout.bar_height;
    legend(&mut img, m + layout.map_width + 16, m, bar_h, s.max);
    // Text: what, then the summary.
    let unit = grid.units.symbol();
    let what = match grid.units {
        Units::Photometric => "illuminance",
        Units::Radiometric => "irradiance",
    };
    let lines = [
        format!("{what} {}", grid.plane),
        format!("min  {} {unit}", short(s.min)),
        format!("max  {} {unit}", short(s.max)),
        format!("mean {} {unit}", short(s.mean)),
        format!("U0   {:.3} (min/mean)", s.uniformity),
        match grid.inside.iter().filter(|i| **i).count() {
            0 => String::new(),
            k => format!("{k} inside objects (grey)"),
        },
    ];
    let y0 = m + bar_h + 12;
    for (i, line) in lines.iter().enumerate() {
        text(&mut img, m, y0 + 20 * i as u32, 2, line);
    }
    img
}

/// A false-colour legend at (`x`, `y`): the bar from 0 (bottom) to `max` (top), `height` pixels
/// high, with five labels on its right.
pub(crate) fn legend(img: &mut image::RgbImage, x: u32, y: u32, height: u32, max: f32) {
    for row in 0..height {
        let t = 1.0 - row as f32 / (height - 1).max(1) as f32;
        fill(img, x, y + row, 20, 1, colour_map(t));
    }
    for k in 0..5 {
        let t = k as f32 / 4.0;
        let tick = y + ((1.0 - t) * (height - 1) as f32) as u32;
        fill(img, x + 20, tick, 4, 1, [0, 0, 0]);
        let label_y = tick.saturating_sub(4).clamp(y, y + height - 8);
        text(img, x + 26, label_y, 1, &short(t * max));
    }
}

pub(crate) fn fill(img: &mut image::RgbImage, x: u32, y: u32, w: u32, h: u32, colour: [u8; 3]) {
    for yy in y..(y + h).min(img.height()) {
        for xx in x..(x + w).min(img.width()) {
            img.put_pixel(xx, yy, image::Rgb(colour));
        }
    }
}

/// Writes ASCII text in black with the 8×8 bitmap font, each font pixel `scale` pixels square;
/// what falls outside the image is cut off.
pub(crate) fn text(img: &mut image::RgbImage, x: u32, y: u32, scale: u32, s: &str) {
    for (i, ch) in s.chars().enumerate() {
        let glyph = font8x8::legacy::BASIC_LEGACY[if ch.is_ascii() { ch as usize } else { b'?' as usize }];
        let gx = x + i as u32 * 8 * scale;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                // Bit 0 is the leftmost pixel.
                if bits & (1 << col) != 0 {
                    fill(img, gx + col * scale, y + row as u32 * scale, scale, scale, [0, 0, 0]);
                }
            }
        }
    }
}

/// A number in at most 9 characters with 4 significant digits: `1234`, `12.35`, `0.001235`,
/// `1.235e6`.
pub fn short(x: f32) -> String {
    let a = x.abs();
    if a == 0.0 || !a.is_finite() {
        return format!("{x}");
    }
    if !(1e-3..1e5).contains(&a) {
        return format!("{x:.3e}");
    }
    let digits = (3 - a.log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_counts_are_known_before_the_points_and_huge_ones_are_refused() {
        let bounds = (Vec3::ZERO, Vec3::new(4.0, 2.8, 3.0));
        let at = |spacing: f32, region: Option<Region>| {
            point_count(
                &GridSettings {
                    region,
                    ..GridSettings::new(WorkPlane::horizontal(0.8), spacing)
                },
                bounds,
            )
        };
        // A y-plane spans x (4 m) and z (3 m): 4 / 0.5 = 8 columns, 3 / 0.5 = 6 rows.
        assert_eq!(at(0.5, None).unwrap(), (8, 6));
        assert_eq!(axis_points(0.0, 4.0, 0.5).len(), 8);
        // 1 nm over 4 m × 3 m is 1.2·10¹⁹ points: refused, not allocated.
        assert!(matches!(at(1e-9, None), Err(GridError::TooManyPoints { .. })));
        // A 2·10³⁰ m square at 0.25 m is finite but about 6·10⁶¹ points.
        let huge = Region {
            u0: -1e30,
            v0: -1e30,
            u1: 1e30,
            v1: 1e30,
        };
        let e = at(0.25, Some(huge)).unwrap_err();
        assert!(matches!(e, GridError::TooManyPoints { .. }), "{e}");
        assert!(e.to_string().contains("4000000"), "{e}");
        // ±3·10³⁸ m: the width overflows f32 to infinity.
        let infinite = Region {
            u0: -3e38,
            v0: 0.0,
            u1: 3e38,
            v1: 1.0,
        };
        assert!(matches!(
            at(0.25, Some(infinite)),
            Err(GridError::InfiniteExtent { .. })
        ));
        assert!(matches!(at(0.0, None), Err(GridError::BadSpacing { .. })));
    }

    #[test]
    fn planes_parse_and_bad_ones_are_refused() {
        assert_eq!("y=0.8".parse::<WorkPlane>().unwrap(), WorkPlane::horizontal(0.8));
        assert_eq!(
            " X = -1.5 ".parse::<WorkPlane>().unwrap(),
            WorkPlane { axis: 0, offset: -1.5 }
        );
        assert_eq!("z=2".parse::<WorkPlane>().unwrap().normal(), Vec3::Z);
        for bad in ["", "y", "y=", "w=1", "y=abc", "y=inf", "0.8", "y=0.8=1", "xy=1"] {
            let e = bad.parse::<WorkPlane>().unwrap_err();
            assert!(matches!(e, GridError::BadPlane { .. }), "{bad}: {e}");
            assert!(e.to_string().contains(&format!("`{bad}`")), "{e}");
        }
    }

    #[test]
    fn regions_parse_and_bad_ones_are_refused() {
        let r: Region = "0, -1, 4, 3.5".parse().unwrap();
        assert_eq!(
            r,
            Region {
                u0: 0.0,
                v0: -1.0,
                u1: 4.0,
                v1: 3.5
            }
        );
        for bad in ["", "1,2,3", "1,2,3,4,5", "a,b,c,d", "4,0,0,3", "0,3,4,0", "0,0,nan,1"] {
            assert!(
                matches!(bad.parse::<Region>(), Err(GridError::BadRegion { .. })),
                "{bad}"
            );
        }
    }

    #[test]
    fn axis_points_are_centred_cells() {
        let p = axis_points(0.0, 4.0, 0.25);
        assert_eq!(p.len(), 16);
        assert!((p[0] - 0.125).abs() < 1e-6 && (p[15] - 3.875).abs() < 1e-6);
        // A width that is not a multiple: as many as fit, centred.
        let p = axis_points(0.0, 1.0, 0.3);
        assert_eq!(p.len(), 3);
        assert!((p[0] - 0.2).abs() < 1e-6 && (p[2] - 0.8).abs() < 1e-6);
        // A degenerate extent: one point in the middle.
        assert_eq!(axis_points(2.0, 2.0, 0.5), vec![2.0]);
    }

    #[test]
    fn summary_and_short_numbers() {
        let s = GridSummary::of(&[100.0, 200.0, 300.0], Units::Photometric);
        assert_eq!((s.min, s.max, s.mean), (100.0, 300.0, 200.0));
        assert!((s.uniformity - 0.5).abs() < 1e-6);
        assert_eq!(short(1234.4), "1234");
        assert_eq!(short(12.345), "12.35");
        assert_eq!(short(0.0012346), "0.001235");
        assert_eq!(short(0.0), "0");
        assert!(short(123456.0).contains('e'));
        assert_eq!(colour_map(0.0), VIRIDIS[0]);
        assert_eq!(colour_map(1.0), VIRIDIS[8]);
    }

    use crate::enums::{FormFactorMethod, Solver};
    use crate::scene::*;
    use crate::testing::{self, catalogue};

    fn solved(desc: &SceneDescription) -> (PreparedScene, Mesh, Solution) {
        let scene = testing::prepare(desc);
        let mesh = testing::mesh(&scene, 0.25, 0.5);
        let settings = testing::solve_settings(Solver::Progressive, FormFactorMethod::RayCast, 1e-4);
        let solution = crate::solve::solve(&scene, &mesh, &settings, &crate::solve::Silent).unwrap();
        (scene, mesh, solution)
    }

    /// A lone 1 m square emitter at y = 2 facing down, E = 100 W/m², ρ = 0: nothing else in
    /// the scene, so no indirect light and nothing in the way.
    fn lone_emitter() -> SceneDescription {
        SceneDescription {
            materials: vec![MaterialDesc::diffuse("lamp", [0.0; 3], [100.0; 3])],
            objects: vec![testing::object(
                "lamp",
                "lamp",
                Shape::Quad {
                    corner: [-0.5, 2.0, -0.5],
                    edge_u: [1.0, 0.0, 0.0],
                    edge_v: [0.0, 0.0, 1.0],
                },
            )],
            ..Default::default()
        }
    }

    fn region(a: f32) -> Option<Region> {
        Some(Region {
            u0: -a,
            v0: -a,
            u1: a,
            v1: a,
        })
    }

    #[test]
    fn lone_square_emitter_gives_exitance_times_the_closed_form_factor() {
        let (scene, mesh, solution) = solved(&lone_emitter());
        let settings = GridSettings {
            region: region(1.5),
            ..GridSettings::new(WorkPlane::horizontal(0.8), 0.25)
        };
        let grid = illuminance_grid(&scene, &mesh, &solution, &settings).unwrap();
        assert_eq!((grid.columns(), grid.rows()), (12, 12));
        assert_eq!(grid.units, Units::Radiometric);
        let peak = 100.0 * catalogue::point_to_parallel_rectangle(-0.5, 0.5, -0.5, 0.5, 1.2);
        let mut worst = 0.0f64;
        for (i, p) in grid.points.iter().enumerate() {
            assert_eq!(p.y, 0.8);
            let (x, z) = (p.x as f64, p.z as f64);
            // Howell's closed form, independent of the contour integral the renderer uses.
            let expected = 100.0 * catalogue::point_to_parallel_rectangle(-0.5 - x, 0.5 - x, -0.5 - z, 0.5 - z, 1.2);
            let got = grid.values[i];
            // No indirect light at all: ρ = 0 and the emitter's reflected radiosity is zero.
            assert_eq!(got, grid.direct[i]);
            for c in 0..3 {
                // f32 geometry and atan2 in the contour integral: a few ulps (measured 2e-7); the visibility
                // ratio is exactly 1 (every shadow ray arrives). Relative to the peak so that the
                // dim corners, where F is small, are not held to more digits than f32 has.
                let err = (got[c] as f64 - expected).abs() / peak;
                worst = worst.max(err);
                assert!(
                    err < 2e-6,
                    "{p}: {} vs {expected} (error {err:.2e} of the peak)",
                    got[c]
                );
            }
        }
        eprintln!("lone emitter: worst error {worst:.2e} of the peak {peak:.4} W/m²");
        let s = grid.summary;
        assert!(
            (s.max as f64 - peak).abs() / peak < 0.05,
            "max {} vs centre {peak}",
            s.max
        );
        assert!(s.min > 0.0 && s.min < s.mean && s.mean < s.max);
        assert!((s.uniformity - s.min / s.mean).abs() < 1e-6);
    }

    #[test]
    fn point_light_in_candela_gives_intensity_cos_over_r_squared_in_lux() {
        let floor = MaterialDesc::diffuse("floor", [0.5; 3], [0.0; 3]);
        let light = LightDesc::Point {
            name: "bulb".into(),
            position: [0.3, 2.0, -0.2],
            power: None,
            lumens: None,
            candela: Some(1000.0),
            color: Some([1.0, 0.8, 0.6]),
            ies: None,
            look_at: None,
            rotation_deg: None,
            ies_data: None,
        };
        let (scene, mesh, solution) = solved(&testing::floor_scene(floor, 3.0, vec![], vec![], vec![light]));
        assert!(scene.photometric);
        let settings = GridSettings {
            region: region(2.0),
            ..GridSettings::new(WorkPlane::horizontal(0.8), 0.5)
        };
        let grid = illuminance_grid(&scene, &mesh, &solution, &settings).unwrap();
        assert_eq!(grid.units, Units::Photometric);
        assert_eq!(grid.points.len(), 64);
        let mut worst = 0.0f64;
        for (i, p) in grid.points.iter().enumerate() {
            let d = glam::DVec3::new(0.3, 2.0, -0.2) - p.as_dvec3();
            let r2 = d.length_squared();
            let expected = 1000.0 * (d.y / r2.sqrt()) / r2;
            // The floor is below the plane, the plane faces up: no indirect light reaches it.
            let got = grid.scalar(i) as f64;
            let err = (got - expected).abs() / expected;
            worst = worst.max(err);
            // f32 arithmetic throughout (measured 2.5e-7, a few ulps); 683 and the luminance weights cancel
            // up to rounding.
            assert!(err < 2e-6, "{p}: {got} lx vs {expected} lx");
        }
        eprintln!("candela point light: worst relative error {worst:.2e}");
    }

    #[test]
    fn csv_has_a_header_with_units_and_a_row_per_point_and_the_png_its_layout() {
        let (scene, mesh, solution) = solved(&lone_emitter());
        let settings = GridSettings {
            region: Some(Region {
                u0: -1.0,
                v0: -0.5,
                u1: 1.0,
                v1: 0.5,
            }),
            gather_rays: 16,
            ..GridSettings::new(WorkPlane::horizontal(0.0), 0.125)
        };
        let grid = illuminance_grid(&scene, &mesh, &solution, &settings).unwrap();
        assert_eq!((grid.columns(), grid.rows()), (16, 8));
        let mut csv = Vec::new();
        grid.write_csv(&mut csv).unwrap();
        let csv = String::from_utf8(csv).unwrap();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "x [m],y [m],z [m],illuminance_r [W/m^2],illuminance_g [W/m^2],illuminance_b [W/m^2],illuminance [W/m^2]"
        );
        let rows: Vec<Vec<f32>> = lines
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), 128);
        for (row, (p, e)) in rows.iter().zip(grid.points.iter().zip(&grid.values)) {
            assert_eq!(row.len(), 7);
            assert_eq!([row[0], row[1], row[2]], p.to_array());
            assert_eq!([row[3], row[4], row[5]], e.to_array());
            assert!((row[6] - luminance(*e)).abs() <= 1e-6 * row[6].abs());
        }

        let dir = std::env::temp_dir().join(format!("radiosity-grid-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("grid.png");
        grid.save_png(&path).unwrap();
        let img = image::open(&path).unwrap().to_rgb8();
        // 16 × 8 points: cells of 480 / 16 = 30 px, a 480 × 240 map.
        let layout = HeatMapLayout::new(16, 8);
        assert_eq!(layout.cell, 30);
        let width = 2 * 16 + 480 + HeatMapLayout::LEGEND_WIDTH;
        let height = 2 * 16 + 240 + HeatMapLayout::TEXT_HEIGHT;
        assert_eq!(img.dimensions(), (width, height));
        assert_eq!((layout.width, layout.height), (width, height));
        // The brightest cell is the top of the colour map; the text is there (black pixels).
        let brightest = (0..grid.points.len())
            .max_by(|&a, &b| grid.scalar(a).total_cmp(&grid.scalar(b)))
            .unwrap();
        let (c, r) = ((brightest % 16) as u32, (brightest / 16) as u32);
        assert_eq!(img.get_pixel(16 + 30 * c + 15, 16 + 30 * r + 15).0, VIRIDIS[8]);
        let text_area = (16..height - 16).flat_map(|y| (0..width).map(move |x| (x, y)));
        assert!(text_area.filter(|&(x, y)| img.get_pixel(x, y).0 == [0, 0, 0]).count() > 200);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_bad_spacing_or_too_many_points_is_refused() {
        let (scene, mesh, solution) = solved(&lone_emitter());
        for spacing in [0.0, -1.0, f32::NAN] {
            let settings = GridSettings::new(WorkPlane::horizontal(0.8), spacing);
            assert!(matches!(
                illuminance_grid(&scene, &mesh, &solution, &settings),
                Err(GridError::BadSpacing { .. })
            ));
        }
        let settings = GridSettings {
            region: region(1000.0),
            ..GridSettings::new(WorkPlane::horizontal(0.8), 0.01)
        };
        assert!(matches!(
            illuminance_grid(&scene, &mesh, &solution, &settings),
            Err(GridError::TooManyPoints { .. })
        ));
    }

    #[test]
    fn points_inside_a_block_are_marked_and_left_out_of_the_summary() {
        // The closed room's block spans x 0.2–0.5, z 0.3–0.6 up to y = 0.4, without a bottom.
        let (scene, mesh, solution) = solved(&testing::closed_room(0.5));
        let settings = GridSettings {
            gather_rays: 16,
            ..GridSettings::new(WorkPlane::horizontal(0.2), 0.1)
        };
        let grid = illuminance_grid(&scene, &mesh, &solution, &settings).unwrap();
        for (i, p) in grid.points.iter().enumerate() {
            let in_block = (0.2..0.5).contains(&p.x) && (0.3..0.6).contains(&p.z);
            assert_eq!(grid.inside[i], in_block, "{p}");
        }
        let outside: Vec<f32> = (0..grid.points.len())
            .filter(|&i| !grid.inside[i])
            .map(|i| grid.scalar(i))
            .collect();
        assert_eq!(grid.summary, GridSummary::of(&outside, Units::Radiometric));
        assert!(grid.summary.min > 0.0);
    }

    #[test]
    fn bands_of_rows_stacked_equal_the_whole_grid() {
        // Bands are what a cluster computes apart; each point's random numbers follow its index
        // in the whole grid, so the stacked bands must equal the grid exactly, bit for bit.
        let (scene, mesh, solution) = solved(&testing::closed_room(0.5));
        let settings = GridSettings {
            gather_rays: 16,
            ..GridSettings::new(WorkPlane::horizontal(0.2), 0.1)
        };
        let whole = illuminance_grid(&scene, &mesh, &solution, &settings).unwrap();
        assert!(whole.rows() >= 4);
        let mut values = Vec::new();
        let mut v = Vec::new();
        for rows in [0..1, 1..3, 3..usize::MAX] {
            let band = illuminance_grid_rows(&scene, &mesh, &solution, &settings, rows).unwrap();
            assert_eq!(band.u, whole.u);
            values.extend(band.values);
            v.extend(band.v);
        }
        assert_eq!(v, whole.v);
        assert_eq!(values, whole.values);
        let empty = illuminance_grid_rows(&scene, &mesh, &solution, &settings, 99..120).unwrap();
        assert_eq!(empty.rows(), 0);
    }
}
