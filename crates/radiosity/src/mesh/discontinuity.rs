//! Discontinuity meshing (Heckbert 1992, "Discontinuity meshing for radiosity"; Lischinski,
//! Tampieri & Greenberg 1992, "Discontinuity meshing for accurate radiosity"): before solving,
//! find on every surface the segments where radiosity will change abruptly and make them mesh
//! edges, so no element straddles a shadow boundary or a contact line.
//!
//! - **D0** (value discontinuities): where another surface touches or passes through this one
//!   (a box standing on the floor, a wall through the floor): the other polygon's section by
//!   this surface's plane. These stop light and shadow leaks.
//! - **D1/D2** (derivative discontinuities): shadow outlines. A point or spot light casts the
//!   central projection of each occluder's edges; an emitting polygon casts, from each of its
//!   vertices, the same projection (the EV events bounding umbra and penumbra). Only the part of
//!   an occluder between the source and the receiver is projected, and a candidate survives only
//!   where shadow rays on its two sides disagree about the source's visibility (so edges inside a
//!   shadow, or hidden by another occluder, are culled).
//!
//! Meshing starts from the uniform mesh. Patches that no segment comes near keep their uniform
//! elements; the others are triangulated together, in the surface's plane, by a constrained
//! Delaunay triangulation (the `spade` crate) whose constraints are those patches' outlines
//! (through the lattice vertices on them, so the uncut neighbours fit without T-vertices; every
//! triangle falls in one patch, and patches stay the convex shooters the solver expects) and the
//! discontinuity segments, with Steiner points for the element size. Vertices are shared within a
//! surface except along D0 lines, where each side has its own (value discontinuities: Gouraud
//! shading must not blend across them); D1/D2 lines keep shared vertices.

use glam::{DVec2, Vec3};
use rayon::prelude::*;
use spade::handles::FixedVertexHandle;
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

use super::uniform::{self, UniformSettings};
use super::{Element, Mesh, Patch, PatchId, VertexId};
pub use crate::error::DiscontinuityError;
use crate::geometry;
use crate::prepared::{PreparedScene, SurfaceId};

/// Settings of discontinuity meshing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiscontinuitySettings {
    /// Element size, m: patches away from discontinuities get uniform elements of this size;
    /// in the others Steiner points are spaced for triangles of about `element_size²` (the area
    /// of a uniform element), so element counts compare with uniform meshing.
    pub element_size: f32,
    /// Largest patch edge, m: the patch lattice of uniform meshing (raised to `element_size`).
    pub patch_size: f32,
    /// Discontinuity segments shorter than this are dropped, m.
    pub min_element_size: f32,
    /// Distance below which points count as touching or coincident, as a fraction of the
    /// scene's bounding-box diagonal.
    pub contact_tolerance: f32,
    /// Most discontinuity segments per surface: contact lines first, then the longest shadow
    /// lines, so that big scenes do not explode.
    pub max_segments_per_surface: usize,
    /// Points along a shadow candidate at which visibility is tested on both sides.
    pub visibility_samples: usize,
}

impl DiscontinuitySettings {
    /// Defaults for the given element, patch and minimum element sizes (m).
    pub fn new(element_size: f32, patch_size: f32, min_element_size: f32) -> Self {
        DiscontinuitySettings {
            element_size,
            patch_size,
            min_element_size,
            // 1e-4 of the scene: above float noise (f32 coordinates carry ~1e-7 relative error,
            // a few operations ~1e-6) and well below any modelled gap.
            contact_tolerance: 1e-4,
            max_segments_per_surface: 256,
            visibility_samples: 8,
        }
    }
}

/// What kind of discontinuity a segment is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DiscontinuityKind {
    /// D0: another surface touches or crosses this one.
    Contact,
    /// D1/D2: a shadow boundary cast by a point light or an emitter vertex.
    Shadow,
}

/// A discontinuity segment on a surface, world space, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Discontinuity {
    pub a: Vec3,
    pub b: Vec3,
    pub kind: DiscontinuityKind,
}

/// What the discontinuity search found, summed over the scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DiscontinuityStats {
    /// Contact (D0) segments kept.
    pub contact: usize,
    /// Shadow (D1/D2) segments kept.
    pub shadow: usize,
    /// Shadow candidates dropped because visibility did not change across them.
    pub culled: usize,
    /// Surfaces that had more segments than the cap.
    pub capped_surfaces: usize,
}

// ---------------------------------------------------------------------------------------------
// Pure kernels
// ---------------------------------------------------------------------------------------------

/// An orthonormal frame of a surface's plane: 2-D coordinates `(x, y)` along `u` and `w`
/// from `origin`, with `u × w = normal`, so anticlockwise about the normal is anticlockwise in 2-D.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneFrame {
    pub origin: Vec3,
    pub u: Vec3,
    pub w: Vec3,
    pub normal: Vec3,
}

impl PlaneFrame {
    /// The frame of a polygon with unit normal `normal`: origin at its first vertex, `u` along
    /// its first edge. Precondition: the first edge has non-zero length.
    pub fn of_polygon(polygon: &[Vec3], normal: Vec3) -> Self {
        let e = polygon[1] - polygon[0];
        let u = (e - normal * e.dot(normal)).normalize();
        PlaneFrame {
            origin: polygon[0],
            u,
            w: normal.cross(u),
            normal,
        }
    }

    /// 2-D coordinates of the projection of `p` onto the plane, m.
    pub fn to_2d(&self, p: Vec3) -> DVec2 {
        let d = p - self.origin;
        DVec2::new(d.dot(self.u) as f64, d.dot(self.w) as f64)
    }

    /// The point of the plane at 2-D coordinates `q`.
    pub fn to_3d(&self, q: DVec2) -> Vec3 {
        self.origin + self.u * q.x as f32 + self.w * q.y as f32
    }

    /// Signed distance of `p` from the plane, positive in front, m.
    pub fn height(&self, p: Vec3) -> f32 {
        (p - self.origin).dot(self.normal)
    }
}

/// How a convex polygon meets a plane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlaneSection {
    /// It does not reach the plane's front side, or meets the plane in at most a point.
    Miss,
    /// All its vertices lie within the tolerance of the plane.
    Coplanar,
    /// It crosses or touches the plane along this segment (on the plane).
    Segment(Vec3, Vec3),
}

/// The section of a convex polygon by the frame's plane, counting vertices within `tolerance`
/// (m) of the plane as on it. A polygon wholly behind the plane (touching it from behind
/// included) misses: it cannot change the light on the front side.
pub fn plane_section(polygon: &[Vec3], frame: &PlaneFrame, tolerance: f32) -> PlaneSection {
    let h: Vec<f32> = polygon
        .iter()
        .map(|p| {
            let d = frame.height(*p);
            if d.abs() <= tolerance { 0.0 } else { d }
        })
        .collect();
    if h.iter().all(|d| *d == 0.0) {
        return PlaneSection::Coplanar;
    }
    if !h.iter().any(|d| *d > 0.0) {
        return PlaneSection::Miss;
    }
    let n = polygon.len();
    let mut points = Vec::with_capacity(4);
    for i in 0..n {
        let j = (i + 1) % n;
        if h[i] == 0.0 {
            points.push(polygon[i]);
        }
        if (h[i] > 0.0 && h[j] < 0.0) || (h[i] < 0.0 && h[j] > 0.0) {
            let t = h[i] / (h[i] - h[j]);
            points.push(polygon[i].lerp(polygon[j], t));
        }
    }
    // The section of a convex polygon is a segment: its two farthest points.
    let mut best = (0.0f32, Vec3::ZERO, Vec3::ZERO);
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            let d = (*a - *b).length();
            if d > best.0 {
                best = (d, *a, *b);
            }
        }
    }
    if best.0 <= tolerance {
        return PlaneSection::Miss;
    }
    let flatten = |p: Vec3| p - frame.normal * frame.height(p);
    PlaneSection::Segment(flatten(best.1), flatten(best.2))
}

fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// The part of segment `a`–`b` inside the convex polygon (anticlockwise), 2-D
/// (Cyrus & Beck 1978); `None` if nothing of positive length is inside.
pub fn clip_segment(a: DVec2, b: DVec2, polygon: &[DVec2]) -> Option<(DVec2, DVec2)> {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (i, p) in polygon.iter().enumerate() {
        let e = polygon[(i + 1) % polygon.len()] - *p;
        // Inside is left of each edge: cross(e, x − p) ≥ 0 along x = a + t·d.
        let num = cross(e, a - *p);
        let den = cross(e, d);
        if den == 0.0 {
            if num < 0.0 {
                return None;
            }
        } else {
            let t = -num / den;
            if den > 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 < t1).then(|| (a + d * t0, a + d * t1))
}

/// Distance from `p` to the line through `a` and `b`, 2-D.
fn line_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let e = b - a;
    cross(e, p - a).abs() / e.length().max(f64::MIN_POSITIVE)
}

/// Whether both ends of a segment lie within `tolerance` of the same edge line of the polygon:
/// the segment runs along the boundary, which is an edge of the mesh already.
pub fn on_boundary(a: DVec2, b: DVec2, polygon: &[DVec2], tolerance: f64) -> bool {
    (0..polygon.len()).any(|i| {
        let (p, q) = (polygon[i], polygon[(i + 1) % polygon.len()]);
        line_distance(a, p, q) <= tolerance && line_distance(b, p, q) <= tolerance
    })
}

/// How far `p` lies inside the convex polygon (anticlockwise), m: the smallest distance to an
/// edge line, negative outside.
pub fn inside_distance(p: DVec2, polygon: &[DVec2]) -> f64 {
    (0..polygon.len())
        .map(|i| {
            let (a, b) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            let e = b - a;
            cross(e, p - a) / e.length().max(f64::MIN_POSITIVE)
        })
        .fold(f64::INFINITY, f64::min)
}

/// The shadow the convex `occluder` casts from the point `source` onto the frame's plane: the
/// part of the occluder strictly between the plane and the source's height, projected
/// centrally from the source onto the plane (empty if nothing is between). Precondition: the
/// source is in front of the plane.
pub fn project_from_point(source: Vec3, occluder: &[Vec3], frame: &PlaneFrame, out: &mut Vec<Vec3>) {
    out.clear();
    let hs = frame.height(source);
    let mut front = Vec::new();
    geometry::clip_to_half_space(occluder, frame.origin, frame.normal, &mut front);
    // Stop just short of the source's height, where the projection goes to infinity.
    let mut between = Vec::new();
    geometry::clip_to_half_space(
        &front,
        frame.origin + frame.normal * (hs * (1.0 - 1e-3)),
        -frame.normal,
        &mut between,
    );
    for p in &between {
        let hp = frame.height(*p);
        let t = hs / (hs - hp);
        let x = source + (*p - source) * t;
        out.push(x - frame.normal * frame.height(x));
    }
}

/// Extends an end of segment `a`–`b` (2-D) that lies within `reach` of a polygon edge line
/// outward by `reach`, so that it crosses the boundary robustly and the triangulation splits
/// the boundary at the crossing instead of leaving a sliver.
fn extend_to_boundary(a: DVec2, b: DVec2, polygon: &[DVec2], reach: f64) -> (DVec2, DVec2) {
    let dir = (b - a).normalize_or_zero();
    let near =
        |p: DVec2| (0..polygon.len()).any(|i| line_distance(p, polygon[i], polygon[(i + 1) % polygon.len()]) <= reach);
    let a2 = if near(a) { a - dir * (2.0 * reach) } else { a };
    let b2 = if near(b) { b + dir * (2.0 * reach) } else { b };
    (a2, b2)
}

// ---------------------------------------------------------------------------------------------
// Discontinuity search
// ---------------------------------------------------------------------------------------------

/// A point source of direct light as seen by the discontinuity search.
#[derive(Clone, Copy, Debug)]
struct Source {
    position: Vec3,
    /// The emitting surface the source is a vertex of (it does not shadow itself).
    surface: Option<SurfaceId>,
    /// Whether the source lights a point (its front side, its spot cone).
    light: usize,
}

fn sources(scene: &PreparedScene) -> Vec<Source> {
    let mut out: Vec<Source> = scene
        .lights
        .iter()
        .enumerate()
        .map(|(i, l)| Source {
            position: l.position,
            surface: None,
            light: i,
        })
        .collect();
    for (s, surface) in scene.surfaces.iter().enumerate() {
        if scene.material(SurfaceId(s as u32)).emission.max_element() > 0.0 {
            out.extend(surface.vertices.iter().map(|v| Source {
                position: *v,
                surface: Some(SurfaceId(s as u32)),
                light: usize::MAX,
            }));
        }
    }
    out
}

impl Source {
    /// Whether the source sends light to `x` at all (emitter front side, spot cone), ignoring
    /// occlusion.
    fn reaches(&self, scene: &PreparedScene, x: Vec3) -> bool {
        match self.surface {
            Some(s) => (x - self.position).dot(scene.surfaces[s.0 as usize].normal) > 0.0,
            None => {
                let l = &scene.lights[self.light];
                l.spot
                    .is_none_or(|c| c.profile((x - l.position).normalize_or_zero()) > 0.0)
            }
        }
    }
}

/// Per-surface search context.
struct Receiver<'a> {
    scene: &'a PreparedScene,
    id: SurfaceId,
    frame: PlaneFrame,
    polygon: Vec<DVec2>,
    /// m.
    tolerance: f32,
    settings: &'a DiscontinuitySettings,
}

impl Receiver<'_> {
    /// Whether `source` lights the point at 2-D `q` of the receiver (shadow ray included).
    fn lit(&self, source: &Source, q: DVec2) -> bool {
        let x = self.frame.to_3d(q);
        if !source.reaches(self.scene, x) {
            return false;
        }
        let epsilon = 1e-5 * self.scene.scale();
        let origin = x + self.frame.normal * epsilon;
        let d = source.position - origin;
        let dist = d.length();
        dist > 2.0 * epsilon && !self.scene.caster.occluded(origin, d / dist, dist - epsilon)
    }

    /// The pieces of candidate `a`–`b` across which `source`'s visibility changes: tested at
    /// `visibility_samples` points, each with two shadow rays a small offset to either side.
    fn visible_pieces(&self, source: &Source, a: DVec2, b: DVec2) -> Vec<(DVec2, DVec2)> {
        let k = self.settings.visibility_samples.max(1);
        let d = b - a;
        // Offset to either side: well above the float noise of the projection, well below the
        // element size.
        let delta = (1e-3 * self.scene.scale() as f64).min(0.25 * self.settings.min_element_size as f64);
        let side = d.perp().normalize_or_zero() * delta;
        let boundary: Vec<bool> = (0..k)
            .map(|i| {
                let x = a + d * ((i as f64 + 0.5) / k as f64);
                self.lit(source, x + side) != self.lit(source, x - side)
            })
            .collect();
        let mut pieces = Vec::new();
        let mut i = 0;
        while i < k {
            if !boundary[i] {
                i += 1;
                continue;
            }
            let start = i;
            while i < k && boundary[i] {
                i += 1;
            }
            let t0 = if start == 0 { 0.0 } else { start as f64 / k as f64 };
            let t1 = if i == k { 1.0 } else { i as f64 / k as f64 };
            pieces.push((a + d * t0, a + d * t1));
        }
        pieces
    }

    /// Clips a 3-D segment on the plane to the receiver; `None` if too short or on its boundary.
    fn clipped(&self, a: Vec3, b: Vec3) -> Option<(DVec2, DVec2)> {
        let (a, b) = clip_segment(self.frame.to_2d(a), self.frame.to_2d(b), &self.polygon)?;
        let min_len = (self.settings.min_element_size.max(self.tolerance)) as f64;
        if (b - a).length() < min_len || on_boundary(a, b, &self.polygon, self.tolerance as f64) {
            return None;
        }
        Some((a, b))
    }

    /// Contact (D0) segments: sections of the other surfaces by this plane.
    fn contacts(&self, out: &mut Vec<(DVec2, DVec2, DiscontinuityKind)>) {
        for (s, other) in self.scene.surfaces.iter().enumerate() {
            if s == self.id.0 as usize {
                continue;
            }
            match plane_section(&other.vertices, &self.frame, self.tolerance) {
                PlaneSection::Miss => {}
                PlaneSection::Segment(a, b) => {
                    if let Some((a, b)) = self.clipped(a, b) {
                        out.push((a, b, DiscontinuityKind::Contact));
                    }
                }
                PlaneSection::Coplanar => {
                    let v = &other.vertices;
                    for i in 0..v.len() {
                        let (a, b) = (v[i], v[(i + 1) % v.len()]);
                        let flat = |p: Vec3| p - self.frame.normal * self.frame.height(p);
                        if let Some((a, b)) = self.clipped(flat(a), flat(b)) {
                            out.push((a, b, DiscontinuityKind::Contact));
                        }
                    }
                }
            }
        }
    }

    /// Shadow (D1/D2) segments cast by every source; returns the number of culled candidates.
    fn shadows(&self, sources: &[Source], out: &mut Vec<(DVec2, DVec2, DiscontinuityKind)>) -> usize {
        let mut culled = 0;
        let mut shadow = Vec::new();
        let (lo, hi) = self.polygon.iter().fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        for source in sources {
            if source.surface == Some(self.id) || self.frame.height(source.position) <= self.tolerance {
                continue;
            }
            for (s, occluder) in self.scene.surfaces.iter().enumerate() {
                if s == self.id.0 as usize || source.surface == Some(SurfaceId(s as u32)) {
                    continue;
                }
                project_from_point(source.position, &occluder.vertices, &self.frame, &mut shadow);
                if shadow.len() < 3 {
                    continue;
                }
                let flat: Vec<DVec2> = shadow.iter().map(|p| self.frame.to_2d(*p)).collect();
                // Bounding boxes first: most shadows miss most receivers.
                let (slo, shi) = flat.iter().fold(
                    (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
                    |(l, h), p| (l.min(*p), h.max(*p)),
                );
                if shi.x < lo.x || shi.y < lo.y || slo.x > hi.x || slo.y > hi.y {
                    continue;
                }
                for i in 0..shadow.len() {
                    let Some((a, b)) = self.clipped(shadow[i], shadow[(i + 1) % shadow.len()]) else {
                        continue;
                    };
                    let pieces = self.visible_pieces(source, a, b);
                    if pieces.is_empty() {
                        culled += 1;
                    }
                    for (a, b) in pieces {
                        if (b - a).length() >= self.settings.min_element_size as f64 {
                            out.push((a, b, DiscontinuityKind::Shadow));
                        }
                    }
                }
            }
        }
        culled
    }
}

/// Segments of one surface (2-D in its frame), capped and without near-duplicates.
struct SurfaceSegments {
    segments: Vec<(DVec2, DVec2, DiscontinuityKind)>,
    culled: usize,
    capped: bool,
}

fn surface_segments(r: &Receiver, sources: &[Source]) -> SurfaceSegments {
    let mut all = Vec::new();
    r.contacts(&mut all);
    let culled = r.shadows(sources, &mut all);
    // Contacts first, then longest first.
    all.sort_by(|x, y| {
        (x.2 != DiscontinuityKind::Contact)
            .cmp(&(y.2 != DiscontinuityKind::Contact))
            .then((y.1 - y.0).length().total_cmp(&(x.1 - x.0).length()))
    });
    let snap = r.tolerance as f64;
    let same = |p: &(DVec2, DVec2, DiscontinuityKind), q: &(DVec2, DVec2, DiscontinuityKind)| {
        (p.0.distance(q.0) <= snap && p.1.distance(q.1) <= snap)
            || (p.0.distance(q.1) <= snap && p.1.distance(q.0) <= snap)
    };
    let mut kept: Vec<(DVec2, DVec2, DiscontinuityKind)> = Vec::new();
    let mut capped = false;
    for s in all {
        if kept.iter().any(|k| same(k, &s)) {
            continue;
        }
        if kept.len() >= r.settings.max_segments_per_surface {
            capped = true;
            break;
        }
        kept.push(s);
    }
    SurfaceSegments {
        segments: kept,
        culled,
        capped,
    }
}

/// The discontinuity segments the mesher would use on surface `surface`, in world space.
pub fn discontinuities(
    scene: &PreparedScene,
    surface: SurfaceId,
    settings: &DiscontinuitySettings,
) -> Vec<Discontinuity> {
    let receiver = receiver(scene, surface, settings);
    surface_segments(&receiver, &sources(scene))
        .segments
        .into_iter()
        .map(|(a, b, kind)| Discontinuity {
            a: receiver.frame.to_3d(a),
            b: receiver.frame.to_3d(b),
            kind,
        })
        .collect()
}

fn receiver<'a>(scene: &'a PreparedScene, id: SurfaceId, settings: &'a DiscontinuitySettings) -> Receiver<'a> {
    let surface = &scene.surfaces[id.0 as usize];
    let frame = PlaneFrame::of_polygon(&surface.vertices, surface.normal);
    Receiver {
        scene,
        id,
        polygon: surface.vertices.iter().map(|p| frame.to_2d(*p)).collect(),
        frame,
        tolerance: settings.contact_tolerance * scene.scale(),
        settings,
    }
}

// ---------------------------------------------------------------------------------------------
// Triangulation and driver
// ---------------------------------------------------------------------------------------------

/// One surface's triangles: 2-D points and, per triangle, its corners and patch (local index).
struct SurfaceTriangles {
    points: Vec<DVec2>,
    /// The lattice vertex each point is (the points along cut patches' outlines).
    lattice: Vec<Option<VertexId>>,
    triangles: Vec<([usize; 3], usize)>,
}

/// A patch of the lattice as the triangulation sees it.
struct PatchOutline {
    polygon: Vec<DVec2>,
    /// Per edge (corner k to k + 1), the lattice vertices on it in order, both ends included:
    /// a cut patch's outline keeps them, so its uncut neighbours' elements fit without T-vertices.
    chains: Vec<Vec<(DVec2, VertexId)>>,
    /// Whether a discontinuity segment comes near: the patch is triangulated, else it keeps its
    /// uniform elements.
    cut: bool,
}

/// Whether segment `a`–`b` enters the convex polygon or passes within `margin` of it.
fn touches(a: DVec2, b: DVec2, polygon: &[DVec2], margin: f64) -> bool {
    clip_segment(a, b, polygon).is_some()
        || (0..polygon.len()).any(|i| {
            let (p, q) = (polygon[i], polygon[(i + 1) % polygon.len()]);
            segment_distance(a, p, q) < margin
                || segment_distance(b, p, q) < margin
                || segment_distance(p, a, b) < margin
                || segment_distance(q, a, b) < margin
        })
}

type Cdt = ConstrainedDelaunayTriangulation<Point2<f64>>;

/// Inserts `p`, reusing an existing vertex within `snap` (m).
fn insert_snapped(
    cdt: &mut Cdt,
    inserted: &mut Vec<(DVec2, FixedVertexHandle)>,
    p: DVec2,
    snap: f64,
) -> Result<FixedVertexHandle, String> {
    if let Some((_, h)) = inserted.iter().find(|(q, _)| q.distance(p) <= snap) {
        return Ok(*h);
    }
    let h = cdt.insert(Point2::new(p.x, p.y)).map_err(|e| format!("{e:?}"))?;
    inserted.push((p, h));
    Ok(h)
}

/// Distance from `p` to segment `a`–`b`, 2-D.
fn segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let e = b - a;
    let t = ((p - a).dot(e) / e.length_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
    (a + e * t).distance(p)
}

/// Steiner points for a surface: points every `spacing` along each constraint line (not
/// within `clearance` of another line) and a triangular lattice of that spacing inside the
/// polygon (not within `clearance` of any line), so the Delaunay triangles come out near
/// equilateral with edges about `spacing` long.
pub fn steiner_points(polygon: &[DVec2], lines: &[(DVec2, DVec2)], spacing: f64, clearance: f64) -> Vec<Vec<DVec2>> {
    let near = |p: DVec2, skip: usize| {
        lines
            .iter()
            .enumerate()
            .any(|(i, (a, b))| i != skip && segment_distance(p, *a, *b) < clearance)
    };
    let mut out: Vec<Vec<DVec2>> = lines
        .iter()
        .enumerate()
        .map(|(i, (a, b))| {
            let n = ((b - a).length() / spacing).ceil().max(1.0) as usize;
            (1..n)
                .map(|k| *a + (*b - *a) * (k as f64 / n as f64))
                .filter(|p| !near(*p, i))
                .collect()
        })
        .collect();
    let (lo, hi) = polygon.iter().fold(
        (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
        |(l, h), p| (l.min(*p), h.max(*p)),
    );
    let row = spacing * 3f64.sqrt() / 2.0;
    let mut interior = Vec::new();
    let mut j = 0;
    loop {
        let y = lo.y + row * (j as f64 + 0.5);
        if y >= hi.y {
            break;
        }
        let mut x = lo.x + spacing * (if j % 2 == 0 { 0.25 } else { 0.75 });
        while x < hi.x {
            let p = DVec2::new(x, y);
            if inside_distance(p, polygon) > clearance && !near(p, usize::MAX) {
                interior.push(p);
            }
            x += spacing;
        }
        j += 1;
    }
    out.push(interior);
    out
}

/// Constrained Delaunay triangulation of a surface's cut patches: their outlines (through the
/// lattice vertices on them) and the segments as constraints, with Steiner points for the
/// element size; triangles outside the cut patches and degenerate slivers are left out.
fn triangulate(
    r: &Receiver,
    outlines: &[PatchOutline],
    segments: &[(DVec2, DVec2, DiscontinuityKind)],
) -> Result<SurfaceTriangles, String> {
    let s = r.settings;
    let snap = r.tolerance as f64;
    let cut: Vec<usize> = (0..outlines.len()).filter(|p| outlines[*p].cut).collect();
    // Lines to keep Steiner points clear of: cut patches' edges, then the segments.
    let mut lines: Vec<(DVec2, DVec2)> = Vec::new();
    for &p in &cut {
        let polygon = &outlines[p].polygon;
        for i in 0..polygon.len() {
            lines.push((polygon[i], polygon[(i + 1) % polygon.len()]));
        }
    }
    let first_segment = lines.len();
    for (a, b, _) in segments {
        lines.push(extend_to_boundary(*a, *b, &r.polygon, 4.0 * snap));
    }
    // Equilateral triangles of area element_size² have edges √(4/√3) element_size.
    let spacing = s.element_size as f64 * (4.0 / 3f64.sqrt()).sqrt();
    let clearance = 0.3 * spacing;
    let steiner = steiner_points(&r.polygon, &lines, spacing, clearance);
    let mut cdt = Cdt::new();
    let mut inserted = Vec::new();
    let mut lattice_of: std::collections::HashMap<usize, VertexId> = std::collections::HashMap::new();
    for &p in &cut {
        for chain in &outlines[p].chains {
            let mut prev: Option<FixedVertexHandle> = None;
            for (q, id) in chain {
                let h = insert_snapped(&mut cdt, &mut inserted, *q, snap)?;
                lattice_of.entry(h.index()).or_insert(*id);
                if let Some(a) = prev.filter(|a| *a != h && !cdt.exists_constraint(*a, h)) {
                    cdt.add_constraint_and_split(a, h, |p| p);
                }
                prev = Some(h);
            }
        }
    }
    for (i, (a, b)) in lines.iter().enumerate().skip(first_segment) {
        let mut prev = insert_snapped(&mut cdt, &mut inserted, *a, snap)?;
        let last = insert_snapped(&mut cdt, &mut inserted, *b, snap)?;
        for p in steiner[i].iter().copied() {
            let h = insert_snapped(&mut cdt, &mut inserted, p, snap)?;
            if h != prev {
                cdt.add_constraint_and_split(prev, h, |p| p);
            }
            prev = h;
        }
        if prev != last {
            cdt.add_constraint_and_split(prev, last, |p| p);
        }
    }
    for p in steiner.last().into_iter().flatten() {
        if cut
            .iter()
            .any(|c| inside_distance(*p, &outlines[*c].polygon) > clearance)
        {
            cdt.insert(Point2::new(p.x, p.y)).map_err(|e| format!("{e:?}"))?;
        }
    }
    let points: Vec<DVec2> = cdt
        .vertices()
        .map(|v| DVec2::new(v.position().x, v.position().y))
        .collect();
    let faces: Vec<[usize; 3]> = cdt
        .inner_faces()
        .map(|f| f.vertices().map(|v| v.fix().index()))
        .collect();
    // Slivers thinner than this have no reliable normal in f32 (see `geometry::normal`).
    let min_height = 1e-6 * r.scene.scale() as f64;
    // The cut patch a triangle lies in (the one its centroid is deepest inside), if any; caps
    // along a cut patch's outline (lattice points a rounding error off the line) count as in,
    // for the sliver pass below to flip or drop.
    let home = |f: &[usize; 3]| {
        let centroid = (points[f[0]] + points[f[1]] + points[f[2]]) / 3.0;
        cut.iter()
            .map(|p| (*p, inside_distance(centroid, &outlines[*p].polygon)))
            .max_by(|x, y| x.1.total_cmp(&y.1))
            .filter(|(_, depth)| *depth > -min_height)
            .map(|(p, _)| p)
    };
    // Only the cut patches' triangles (the hull may span uncut ones and extended segment ends).
    let mut faces: Vec<[usize; 3]> = faces.into_iter().filter(|f| home(f).is_some()).collect();
    // Constraints crossing near a point leave clusters of points closer than the snap distance,
    // whose tiny triangles have no reliable normal in f32: collapse those edges.
    collapse_short_edges(&points, &mut faces, snap);
    // Nearly concurrent constraints cross in clusters of points a few µm apart: flip away the
    // caps whose corner lies (within f32 rounding) on the opposite edge, which would read as
    // T-vertices once the points are rounded to f32.
    remove_slivers(&points, &mut faces, 1e-4, 1e-6 * r.scene.scale() as f64);
    let mut triangles = Vec::new();
    for ids in faces {
        let [a, b, c] = ids.map(|i| points[i]);
        let twice_area = cross(b - a, c - a);
        let longest = a.distance(b).max(b.distance(c)).max(c.distance(a));
        if twice_area <= 0.0 || twice_area / longest < min_height {
            continue;
        }
        if let Some(patch) = home(&ids) {
            triangles.push((ids, patch));
        }
    }
    let mut lattice: Vec<Option<VertexId>> = (0..points.len()).map(|i| lattice_of.get(&i).copied()).collect();
    let mut points = points;
    // Contact lines are value discontinuities: each side gets its own vertices there, so
    // Gouraud shading does not blend the lit floor with the floor under a box.
    let contacts: Vec<(DVec2, DVec2)> = segments
        .iter()
        .filter(|x| x.2 == DiscontinuityKind::Contact)
        .map(|x| (x.0, x.1))
        .collect();
    let on_contact = |p: DVec2, q: DVec2| {
        contacts
            .iter()
            .any(|(a, b)| segment_distance(p, *a, *b) <= snap && segment_distance(q, *a, *b) <= snap)
    };
    split_along_seams(&mut points, &mut lattice, &mut triangles, on_contact);
    Ok(SurfaceTriangles {
        points,
        lattice,
        triangles,
    })
}

/// Gives each side of a seam its own copies of the vertices on it: around every vertex, the
/// triangles (anticlockwise, indices into `points`) that meet across non-seam edges form a
/// sector; the first sector keeps the vertex (and its lattice id), each other sector gets a copy
/// at the same position. `is_seam(p, q)` says whether the edge between two positions is a seam.
pub fn split_along_seams(
    points: &mut Vec<DVec2>,
    lattice: &mut Vec<Option<VertexId>>,
    triangles: &mut [([usize; 3], usize)],
    is_seam: impl Fn(DVec2, DVec2) -> bool,
) {
    let mut around: Vec<Vec<usize>> = vec![Vec::new(); points.len()];
    for (t, (f, _)) in triangles.iter().enumerate() {
        for v in f {
            around[*v].push(t);
        }
    }
    for v in 0..around.len() {
        let incident = &around[v];
        let seam_here = incident.iter().any(|t| {
            let f = triangles[*t].0;
            f.iter().any(|w| *w != v && is_seam(points[v], points[*w]))
        });
        if !seam_here || incident.len() < 2 {
            continue;
        }
        // Sectors: union of incident triangles sharing a non-seam edge (v, w).
        let mut sector: Vec<usize> = (0..incident.len()).collect();
        fn root(s: &mut [usize], mut i: usize) -> usize {
            while s[i] != i {
                s[i] = s[s[i]];
                i = s[i];
            }
            i
        }
        for i in 0..incident.len() {
            for j in i + 1..incident.len() {
                let (fi, fj) = (triangles[incident[i]].0, triangles[incident[j]].0);
                let joined = fi
                    .iter()
                    .any(|w| *w != v && fj.contains(w) && !is_seam(points[v], points[*w]));
                if joined {
                    let (a, b) = (root(&mut sector, i), root(&mut sector, j));
                    sector[a.max(b)] = a.min(b);
                }
            }
        }
        let roots: Vec<usize> = (0..incident.len()).map(|i| root(&mut sector, i)).collect();
        let mut copy_of: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
        let keep = roots[0];
        for (i, r) in roots.iter().enumerate() {
            if *r == keep {
                continue;
            }
            let copy = *copy_of.entry(*r).or_insert_with(|| {
                points.push(points[v]);
                lattice.push(None);
                points.len() - 1
            });
            for c in triangles[incident[i]].0.iter_mut() {
                if *c == v {
                    *c = copy;
                }
            }
        }
    }
}

/// Collapses the edges of a triangulation (anticlockwise triangles) shorter than `min_length`
/// (m) into their lower-numbered end (for the mesher: the earlier inserted point), one at a
/// time and only where the result is still a triangulation: the ends' common neighbours are
/// the apexes of the triangles on the edge (the link condition) and no triangle turns over.
pub fn collapse_short_edges(points: &[DVec2], faces: &mut Vec<[usize; 3]>, min_length: f64) {
    for _ in 0..8 {
        let mut around: Vec<Vec<usize>> = vec![Vec::new(); points.len()];
        for (t, f) in faces.iter().enumerate() {
            for v in f {
                around[*v].push(t);
            }
        }
        let mut dead = vec![false; faces.len()];
        let mut changed = false;
        for t in 0..faces.len() {
            for k in 0..3 {
                if dead[t] {
                    break;
                }
                let f = faces[t];
                let (a, b) = (f[k], f[(k + 1) % 3]);
                if points[a].distance(points[b]) >= min_length {
                    continue;
                }
                let (keep, gone) = (a.min(b), a.max(b));
                let live =
                    |v: usize, dead: &[bool]| around[v].iter().copied().filter(|t| !dead[*t]).collect::<Vec<_>>();
                let (at_keep, at_gone) = (live(keep, &dead), live(gone, &dead));
                let shared: Vec<usize> = at_gone.iter().copied().filter(|t| faces[*t].contains(&keep)).collect();
                let apexes: std::collections::HashSet<usize> = shared
                    .iter()
                    .flat_map(|t| faces[*t])
                    .filter(|v| *v != keep && *v != gone)
                    .collect();
                let neighbours = |list: &[usize], me: usize| -> std::collections::HashSet<usize> {
                    list.iter().flat_map(|t| faces[*t]).filter(|v| *v != me).collect()
                };
                let common: std::collections::HashSet<usize> = neighbours(&at_keep, keep)
                    .intersection(&neighbours(&at_gone, gone))
                    .copied()
                    .collect();
                if common != apexes {
                    continue;
                }
                let moved: Vec<(usize, [usize; 3])> = at_gone
                    .iter()
                    .filter(|t| !shared.contains(t))
                    .map(|t| (*t, faces[*t].map(|v| if v == gone { keep } else { v })))
                    .collect();
                let positive = |x: &[usize; 3]| cross(points[x[1]] - points[x[0]], points[x[2]] - points[x[0]]) > 0.0;
                if !moved.iter().all(|(_, f)| positive(f)) {
                    continue;
                }
                for t in &shared {
                    dead[*t] = true;
                }
                for (t, f) in moved {
                    faces[t] = f;
                    around[keep].push(t);
                }
                changed = true;
            }
        }
        let mut i = 0;
        faces.retain(|_| {
            i += 1;
            !dead[i - 1]
        });
        if !changed {
            break;
        }
    }
}

/// Removes caps from a triangulation (triangles anticlockwise, indices into `points`): a
/// triangle whose corner lies within `relative`·|edge| + `absolute` (m) of the opposite edge's
/// interior is flipped with its neighbour across that edge into two triangles sharing the
/// corner (Lawson's flip), or dropped if that edge is on the hull (a zero-area bump). Afterwards
/// no corner lies that close to another triangle's edge, so none reads as a T-vertex.
pub fn remove_slivers(points: &[DVec2], faces: &mut Vec<[usize; 3]>, relative: f64, absolute: f64) {
    for _ in 0..16 {
        let mut by_edge = std::collections::HashMap::with_capacity(3 * faces.len());
        for (t, f) in faces.iter().enumerate() {
            for k in 0..3 {
                by_edge.insert((f[k], f[(k + 1) % 3]), t);
            }
        }
        let mut touched = vec![false; faces.len()];
        let mut dead = vec![false; faces.len()];
        let mut changed = false;
        for t in 0..faces.len() {
            if touched[t] {
                continue;
            }
            for k in 0..3 {
                let f = faces[t];
                let (a, b, c) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
                let (pa, pb, pc) = (points[a], points[b], points[c]);
                let e = pc - pb;
                let len2 = e.length_squared();
                let len = len2.sqrt();
                let height = cross(e, pa - pb) / len.max(f64::MIN_POSITIVE);
                let along = (pa - pb).dot(e) / len2.max(f64::MIN_POSITIVE);
                if height >= relative * len + absolute || !(0.0..=1.0).contains(&along) {
                    continue;
                }
                match by_edge.get(&(c, b)) {
                    None => {
                        dead[t] = true;
                        touched[t] = true;
                        changed = true;
                    }
                    Some(&u) if !touched[u] => {
                        let g = faces[u];
                        let w = (0..3).map(|j| g[j]).find(|v| *v != b && *v != c).unwrap_or(a);
                        let (t1, t2) = ([a, b, w], [a, w, c]);
                        let positive =
                            |x: [usize; 3]| cross(points[x[1]] - points[x[0]], points[x[2]] - points[x[0]]) > 0.0;
                        if w != a && positive(t1) && positive(t2) {
                            faces[t] = t1;
                            faces[u] = t2;
                            touched[t] = true;
                            touched[u] = true;
                            changed = true;
                        }
                    }
                    Some(_) => {}
                }
                if touched[t] {
                    break;
                }
            }
        }
        let mut i = 0;
        faces.retain(|_| {
            i += 1;
            !dead[i - 1]
        });
        if !changed {
            break;
        }
    }
}

/// The outlines of a surface's lattice patches (2-D), with the lattice vertices on each edge.
fn outlines(r: &Receiver, lattice: &Mesh, patches: &[usize]) -> Vec<PatchOutline> {
    let snap = r.tolerance as f64;
    patches
        .iter()
        .map(|&p| {
            let patch = &lattice.patches[p];
            let polygon: Vec<DVec2> = patch.polygon.iter().map(|q| r.frame.to_2d(*q)).collect();
            let mut ids: Vec<VertexId> = patch
                .elements
                .clone()
                .flat_map(|e| lattice.elements[e as usize].corner_ids().to_vec())
                .collect();
            ids.sort_unstable();
            ids.dedup();
            let chains = (0..polygon.len())
                .map(|k| {
                    let (a, b) = (polygon[k], polygon[(k + 1) % polygon.len()]);
                    let e = b - a;
                    let mut on: Vec<(f64, DVec2, VertexId)> = ids
                        .iter()
                        .map(|v| (r.frame.to_2d(lattice.vertices[v.0 as usize]), *v))
                        .filter(|(q, _)| segment_distance(*q, a, b) <= snap)
                        .map(|(q, v)| ((q - a).dot(e) / e.length_squared(), q, v))
                        .collect();
                    on.sort_by(|x, y| x.0.total_cmp(&y.0));
                    on.into_iter().map(|(_, q, v)| (q, v)).collect()
                })
                .collect();
            PatchOutline {
                polygon,
                chains,
                cut: false,
            }
        })
        .collect()
}

/// Meshes every surface with its discontinuities as element edges: patches that no
/// discontinuity comes near keep their uniform elements; the others are triangulated together.
pub fn mesh(
    scene: &PreparedScene,
    settings: &DiscontinuitySettings,
) -> Result<(Mesh, DiscontinuityStats), DiscontinuityError> {
    let patch_size = settings.patch_size.max(settings.element_size);
    let lattice = uniform::mesh(
        scene,
        UniformSettings {
            element_size: settings.element_size,
            patch_size,
        },
    );
    let mut by_surface: Vec<Vec<usize>> = vec![Vec::new(); scene.surfaces.len()];
    for (i, p) in lattice.patches.iter().enumerate() {
        by_surface[p.surface.0 as usize].push(i);
    }
    let sources = sources(scene);
    type SurfaceResult = Result<(Vec<bool>, Option<SurfaceTriangles>, DiscontinuityStats), DiscontinuityError>;
    let results: Vec<SurfaceResult> = (0..scene.surfaces.len())
        .into_par_iter()
        .map(|s| {
            let r = receiver(scene, SurfaceId(s as u32), settings);
            let found = surface_segments(&r, &sources);
            let mut outlines = outlines(&r, &lattice, &by_surface[s]);
            // Segment points (ends, crossings, Steiner points) lie on the segment: a patch it
            // does not come within a few snap distances of gets none on its outline.
            let margin = 4.0 * r.tolerance as f64;
            for o in &mut outlines {
                o.cut = found
                    .segments
                    .iter()
                    .any(|(a, b, _)| touches(*a, *b, &o.polygon, margin));
            }
            let contact = found
                .segments
                .iter()
                .filter(|x| x.2 == DiscontinuityKind::Contact)
                .count();
            let stats = DiscontinuityStats {
                contact,
                shadow: found.segments.len() - contact,
                culled: found.culled,
                capped_surfaces: found.capped as usize,
            };
            let cut: Vec<bool> = outlines.iter().map(|o| o.cut).collect();
            if !cut.iter().any(|c| *c) {
                return Ok((cut, None, stats));
            }
            let triangles =
                triangulate(&r, &outlines, &found.segments).map_err(|reason| DiscontinuityError::Triangulation {
                    surface: s as u32,
                    reason,
                })?;
            Ok((cut, Some(triangles), stats))
        })
        .collect();
    let mut mesh = Mesh::default();
    let mut stats = DiscontinuityStats::default();
    let mut from_lattice: Vec<Option<VertexId>> = vec![None; lattice.vertices.len()];
    for (s, result) in results.into_iter().enumerate() {
        let (cut, tris, found) = result?;
        stats.contact += found.contact;
        stats.shadow += found.shadow;
        stats.culled += found.culled;
        stats.capped_surfaces += found.capped_surfaces;
        let id = SurfaceId(s as u32);
        let surface = &scene.surfaces[s];
        let frame = PlaneFrame::of_polygon(&surface.vertices, surface.normal);
        let material = scene.material(id);
        let mut lattice_vertex = |v: VertexId, mesh: &mut Mesh| {
            *from_lattice[v.0 as usize].get_or_insert_with(|| {
                mesh.vertices.push(lattice.vertices[v.0 as usize]);
                VertexId(mesh.vertices.len() as u32 - 1)
            })
        };
        let mut vertex_of = vec![None::<VertexId>; tris.as_ref().map_or(0, |t| t.points.len())];
        for (local, &p) in by_surface[s].iter().enumerate() {
            let patch = &lattice.patches[p];
            let pid = PatchId(mesh.patches.len() as u32);
            let start = mesh.elements.len() as u32;
            match tris.as_ref().filter(|_| cut[local]) {
                None => {
                    for e in patch.elements.clone() {
                        let mut element = lattice.elements[e as usize].clone();
                        for k in 0..element.corner_count as usize {
                            element.corners[k] = lattice_vertex(element.corners[k], &mut mesh);
                        }
                        element.patch = pid;
                        mesh.elements.push(element);
                    }
                }
                Some(tris) => {
                    for (ids, _) in tris.triangles.iter().filter(|(_, p)| *p == local) {
                        let mut corners = [VertexId(0); 4];
                        for (k, i) in ids.iter().enumerate() {
                            corners[k] = match tris.lattice[*i] {
                                Some(v) => lattice_vertex(v, &mut mesh),
                                None => *vertex_of[*i].get_or_insert_with(|| {
                                    mesh.vertices.push(frame.to_3d(tris.points[*i]));
                                    VertexId(mesh.vertices.len() as u32 - 1)
                                }),
                            };
                        }
                        let pos = [corners[0], corners[1], corners[2]].map(|v| mesh.vertices[v.0 as usize]);
                        mesh.elements.push(Element {
                            corners,
                            corner_count: 3,
                            center: geometry::centroid(&pos),
                            normal: surface.normal,
                            area: geometry::area(&pos),
                            patch: pid,
                            surface: id,
                            reflectance: material.reflectance,
                            emission: material.emission,
                            level: 0,
                        });
                    }
                }
            }
            mesh.patches.push(Patch {
                elements: start..mesh.elements.len() as u32,
                ..patch.clone()
            });
        }
    }
    mesh.build_adjacency();
    Ok((mesh, stats))
}

#[cfg(test)]
mod tests;
