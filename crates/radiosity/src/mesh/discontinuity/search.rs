//! The discontinuity search: on one receiving surface, the contact (D0) segments where other
//! surfaces meet its plane and the shadow (D1/D2) segments that point sources cast, culled by
//! shadow rays on both sides, then capped and deduplicated.

use glam::{DVec2, Vec3};

use super::geometry2d::{PlaneFrame, PlaneSection, clip_segment, on_boundary, plane_section, project_from_point};
use super::{DiscontinuityKind, DiscontinuitySettings};
use crate::prepared::{PreparedScene, SurfaceId};

/// A point source of direct light as seen by the discontinuity search.
#[derive(Clone, Copy, Debug)]
pub(super) struct Source {
    position: Vec3,
    /// The emitting surface the source is a vertex of (it does not shadow itself).
    surface: Option<SurfaceId>,
    /// Whether the source lights a point (its front side, its spot cone).
    light: usize,
}

pub(super) fn sources(scene: &PreparedScene) -> Vec<Source> {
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
                l.profile((x - l.position).normalize_or_zero()) > 0.0
            }
        }
    }
}

/// Per-surface search context.
pub(super) struct Receiver<'a> {
    pub(super) scene: &'a PreparedScene,
    pub(super) id: SurfaceId,
    pub(super) frame: PlaneFrame,
    pub(super) polygon: Vec<DVec2>,
    /// m.
    pub(super) tolerance: f32,
    pub(super) settings: &'a DiscontinuitySettings,
}

impl Receiver<'_> {
    /// Whether `source` lights the point at 2-D `q` of the receiver (shadow ray included).
    fn lit(&self, source: &Source, q: DVec2) -> bool {
        let x = self.frame.to_3d(q);
        if !source.reaches(self.scene, x) {
            return false;
        }
        let epsilon = self.scene.ray_offset();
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
pub(super) struct SurfaceSegments {
    pub(super) segments: Vec<(DVec2, DVec2, DiscontinuityKind)>,
    pub(super) culled: usize,
    pub(super) capped: bool,
}

pub(super) fn surface_segments(r: &Receiver, sources: &[Source]) -> SurfaceSegments {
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

pub(super) fn receiver<'a>(
    scene: &'a PreparedScene,
    id: SurfaceId,
    settings: &'a DiscontinuitySettings,
) -> Receiver<'a> {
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
