//! The lightmap UV unwrap: charts grown over whole objects, each projected onto its plane at one
//! texel density, packed into one atlas by `crunch`'s rectangle packer.
//!
//! Why not xatlas: the only binding on crates.io, `xatlas-rs` 0.1.3 (2019), ships bindings
//! generated on Windows (MSVC-mangled `link_name`s), so it compiles its C++ here but does not
//! link on Linux. The charts are therefore grown here, in the manner of xatlas's and Lévy et al.'s
//! ("Least squares conformal maps", 2002) region growing, but with planar projection only, which
//! never folds a chart whose faces all face its axis and gives every vertex one coordinate.
//!
//! - **Segmentation** ([`segment`]): the largest unassigned surface seeds a chart; surfaces of the
//!   same object sharing an edge join it (breadth first) while their normal stays within
//!   `chart_angle_deg` of the seed's, so a tessellated sphere or cylinder becomes a few charts,
//!   not one per facet, and texel density varies by at most 1/cos of that angle.
//! - **Projection**: onto the plane normal to the seed's normal, the first axis along the seed's
//!   longest edge (so boxes' charts are axis-aligned rectangles), at `texels_per_metre`; the
//!   chart's lower corner falls on a texel corner.
//! - **Packing** ([`pack`]): each chart's rectangle (its texels, one more texel each side for the
//!   bilinear footprint, then `padding` texels of gutter) into the smallest near-square atlas
//!   `crunch` fills, rotations allowed; over `max_size` texels a side, the density is lowered.

use std::collections::HashMap;

use glam::{Vec2, Vec3};

use super::LightmapSettings;
use crate::prepared::Surface;

/// One chart: surfaces projected onto one plane, with its place in the atlas.
#[derive(Clone, Debug, PartialEq)]
pub struct Chart {
    /// The surfaces (indices into the prepared scene's surfaces) in the chart.
    pub surfaces: Vec<u32>,
    /// Unit normal of the projection plane (the seed surface's normal).
    pub normal: Vec3,
    /// Unit axes of the plane: texel columns along `tangent`, rows along `bitangent`.
    pub tangent: Vec3,
    pub bitangent: Vec3,
    /// Lower corner of the chart's bounding rectangle, metres along (tangent, bitangent).
    pub lo: Vec2,
    /// Texels from the rectangle's edge to the chart's lower corner (filter ring plus padding).
    pub margin: u32,
    /// The chart's rectangle in its own texel axes (columns, rows), margins included.
    pub width: u32,
    pub height: u32,
    /// Top-left texel of the rectangle in the atlas.
    pub x: u32,
    pub y: u32,
    /// Whether the packer turned the rectangle a quarter turn (chart columns are atlas rows).
    pub rotated: bool,
}

impl Chart {
    /// Continuous chart texel coordinates (texel centres at +0.5) of a point's projection.
    pub fn local(&self, p: Vec3, texels_per_metre: f32) -> Vec2 {
        let q = Vec2::new(p.dot(self.tangent), p.dot(self.bitangent)) - self.lo;
        q * texels_per_metre + Vec2::splat(self.margin as f32)
    }

    /// Continuous atlas texel coordinates of chart texel coordinates.
    pub fn to_atlas(&self, local: Vec2) -> Vec2 {
        let l = if self.rotated {
            Vec2::new(local.y, local.x)
        } else {
            local
        };
        l + Vec2::new(self.x as f32, self.y as f32)
    }

    /// Atlas texel index (column, row) of the chart texel (i, j).
    pub fn atlas_texel(&self, i: u32, j: u32) -> (u32, u32) {
        if self.rotated {
            (self.x + j, self.y + i)
        } else {
            (self.x + i, self.y + j)
        }
    }

    /// The point of surface `s` (its plane) that projects to chart texel coordinates `local`.
    pub fn lift(&self, local: Vec2, s: &Surface, texels_per_metre: f32) -> Vec3 {
        let m = (local - Vec2::splat(self.margin as f32)) / texels_per_metre + self.lo;
        let q = self.tangent * m.x + self.bitangent * m.y;
        let h = (s.vertices[0] - q).dot(s.normal) / self.normal.dot(s.normal);
        q + self.normal * h
    }
}

/// The atlas layout: charts, each surface's chart, the atlas size and the density used.
#[derive(Clone, Debug, PartialEq)]
pub struct Atlas {
    pub charts: Vec<Chart>,
    /// The chart of each surface.
    pub surface_chart: Vec<u32>,
    pub width: u32,
    pub height: u32,
    /// Texels per metre actually used (the setting, or less when the atlas had to shrink).
    pub texels_per_metre: f32,
}

/// Unwraps and packs the surfaces.
pub fn unwrap(surfaces: &[Surface], settings: &LightmapSettings) -> Atlas {
    let groups = segment(surfaces, settings.chart_angle_deg.to_radians().cos());
    let mut density = settings.texels_per_metre;
    loop {
        let mut charts: Vec<Chart> = groups
            .iter()
            .map(|g| project(surfaces, g, density, settings.padding))
            .collect();
        // A chart larger than the atlas may be, or an atlas that does not fit: coarser texels.
        let fits = charts
            .iter()
            .all(|c| c.width <= settings.max_size && c.height <= settings.max_size);
        if fits && let Some((width, height)) = pack(&mut charts, settings.max_size) {
            let mut surface_chart = vec![0; surfaces.len()];
            for (k, c) in charts.iter().enumerate() {
                for &s in &c.surfaces {
                    surface_chart[s as usize] = k as u32;
                }
            }
            return Atlas {
                charts,
                surface_chart,
                width,
                height,
                texels_per_metre: density,
            };
        }
        density *= 0.8;
    }
}

/// Groups surfaces into charts: breadth-first growth from the largest unassigned surface over
/// shared edges within one object, each member's normal within the cone `dot ≥ cos_angle` of
/// the seed's. Returns surface indices per chart, seed first.
pub fn segment(surfaces: &[Surface], cos_angle: f32) -> Vec<Vec<u32>> {
    let neighbours = edge_neighbours(surfaces);
    let mut order: Vec<usize> = (0..surfaces.len()).collect();
    order.sort_by(|&a, &b| surfaces[b].area.total_cmp(&surfaces[a].area).then(a.cmp(&b)));
    let mut assigned = vec![false; surfaces.len()];
    let mut charts = Vec::new();
    for &seed in &order {
        if assigned[seed] {
            continue;
        }
        assigned[seed] = true;
        let n = surfaces[seed].normal;
        let mut chart = vec![seed as u32];
        let mut k = 0;
        while k < chart.len() {
            let s = chart[k] as usize;
            k += 1;
            for &(t, _) in &neighbours[s] {
                let t = t as usize;
                if !assigned[t] && surfaces[t].object == surfaces[seed].object && surfaces[t].normal.dot(n) >= cos_angle
                {
                    assigned[t] = true;
                    chart.push(t as u32);
                }
            }
        }
        charts.push(chart);
    }
    charts
}

/// A surface across an edge, and the edge's endpoints.
pub type Neighbour = (u32, [Vec3; 2]);

/// For each surface, the surfaces sharing one of its edges (both endpoints within 1e-5 of the
/// scene's extent), with the edge's endpoints: `(other surface, [a, b])`.
pub fn edge_neighbours(surfaces: &[Surface]) -> Vec<Vec<Neighbour>> {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for p in surfaces.iter().flat_map(|s| &s.vertices) {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let cell = ((hi - lo).max_element() * 1e-5).max(f32::MIN_POSITIVE);
    let key = |p: Vec3| ((p - lo) / cell).round().as_ivec3().to_array();
    let mut edges: HashMap<([i32; 3], [i32; 3]), Vec<Neighbour>> = HashMap::new();
    for (i, s) in surfaces.iter().enumerate() {
        let k = s.vertices.len();
        for e in 0..k {
            let (a, b) = (s.vertices[e], s.vertices[(e + 1) % k]);
            let (ka, kb) = (key(a), key(b));
            let id = if ka <= kb { (ka, kb) } else { (kb, ka) };
            edges.entry(id).or_default().push((i as u32, [a, b]));
        }
    }
    let mut out = vec![Vec::new(); surfaces.len()];
    for sides in edges.values() {
        for (x, &(s, edge)) in sides.iter().enumerate() {
            for (y, &(t, _)) in sides.iter().enumerate() {
                if x != y && s != t {
                    out[s as usize].push((t, edge));
                }
            }
        }
    }
    for n in &mut out {
        n.sort_by_key(|(t, _)| *t);
    }
    out
}

/// A chart's plane, axes, bounds and rectangle size (unpacked).
fn project(surfaces: &[Surface], group: &[u32], texels_per_metre: f32, padding: u32) -> Chart {
    let seed = &surfaces[group[0] as usize];
    let normal = seed.normal.normalize();
    let k = seed.vertices.len();
    let longest = (0..k)
        .map(|e| seed.vertices[(e + 1) % k] - seed.vertices[e])
        .max_by(|a, b| a.length_squared().total_cmp(&b.length_squared()))
        .unwrap_or(Vec3::X);
    let tangent = (longest - normal * longest.dot(normal))
        .try_normalize()
        .unwrap_or_else(|| crate::geometry::orthonormal_basis(normal).0);
    let bitangent = normal.cross(tangent);
    let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
    for &s in group {
        for p in &surfaces[s as usize].vertices {
            let q = Vec2::new(p.dot(tangent), p.dot(bitangent));
            lo = lo.min(q);
            hi = hi.max(q);
        }
    }
    let margin = 1 + padding;
    let side = |len: f32| ((len * texels_per_metre).ceil() as u32).max(1) + 2 * margin;
    Chart {
        surfaces: group.to_vec(),
        normal,
        tangent,
        bitangent,
        lo,
        margin,
        width: side(hi.x - lo.x),
        height: side(hi.y - lo.y),
        x: 0,
        y: 0,
        rotated: false,
    }
}

/// Packs the charts' rectangles into the smallest atlas found, near-square, at most `max_size`
/// a side: sides grow by 5 % from the square of the total area until `crunch` fits them all.
/// Returns the atlas size (cropped to what is used), or `None` when even `max_size` is too small.
pub fn pack(charts: &mut [Chart], max_size: u32) -> Option<(u32, u32)> {
    let area: u64 = charts.iter().map(|c| c.width as u64 * c.height as u64).sum();
    let widest = charts.iter().map(|c| c.width.max(c.height)).max().unwrap_or(1);
    let mut side = ((area as f64).sqrt().ceil() as u32).max(widest);
    loop {
        let s = side.min(max_size) as usize;
        let items = charts
            .iter()
            .enumerate()
            .map(|(k, c)| crunch::Item::new(k, c.width as usize, c.height as usize, crunch::Rotation::Allowed));
        if let Ok(packed) = crunch::pack(crunch::Rect::of_size(s, s), items) {
            let (mut w, mut h) = (1, 1);
            for item in packed {
                let c = &mut charts[item.data];
                c.rotated = item.rect.w as u32 != c.width;
                c.x = item.rect.x as u32;
                c.y = item.rect.y as u32;
                w = w.max(c.x + item.rect.w as u32);
                h = h.max(c.y + item.rect.h as u32);
            }
            return Some((w, h));
        }
        if s >= max_size as usize {
            return None;
        }
        side = side + side / 20 + 1;
    }
}
