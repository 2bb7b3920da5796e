//! The constrained Delaunay triangulation (spade) of a surface's cut patches: their outlines
//! through the lattice vertices, the discontinuity segments as constraints, and Steiner points
//! for the element size.

use std::collections::HashMap;

use glam::DVec2;
use spade::handles::FixedVertexHandle;
use spade::{ConstrainedDelaunayTriangulation, InsertionError, Point2, Triangulation};

use super::DiscontinuityKind;
use super::geometry2d::{cross, extend_to_boundary, inside_distance, segment_distance};
use super::repair::{collapse_short_edges, remove_slivers, split_along_seams};
use super::search::Receiver;
use crate::mesh::{Mesh, VertexId};

/// Why a surface cannot be triangulated.
#[derive(Debug, thiserror::Error)]
pub(super) enum TriangulationError {
    /// spade refused a point (a coordinate not finite, or too small or too large).
    #[error("{0:?}")]
    Insertion(#[from] InsertionError),
}

/// One surface's triangles: 2-D points and, per triangle, its corners and patch (local index).
pub(super) struct SurfaceTriangles {
    pub(super) points: Vec<DVec2>,
    /// The lattice vertex each point is (the points along cut patches' outlines).
    pub(super) lattice: Vec<Option<VertexId>>,
    pub(super) triangles: Vec<([usize; 3], usize)>,
}

/// A patch of the lattice as the triangulation sees it.
pub(super) struct PatchOutline {
    pub(super) polygon: Vec<DVec2>,
    /// Per edge (corner k to k + 1), the lattice vertices on it in order, both ends included:
    /// a cut patch's outline keeps them, so its uncut neighbours' elements fit without T-vertices.
    chains: Vec<Vec<(DVec2, VertexId)>>,
    /// Whether a discontinuity segment comes near: the patch is triangulated, else it keeps its
    /// uniform elements.
    pub(super) cut: bool,
}

/// The outlines of a surface's lattice patches (2-D), with the lattice vertices on each edge.
pub(super) fn outlines(r: &Receiver, lattice: &Mesh, patches: &[usize]) -> Vec<PatchOutline> {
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

pub(super) type Cdt = ConstrainedDelaunayTriangulation<Point2<f64>>;

/// Inserts `p`, reusing an existing vertex within `snap` (m).
pub(super) fn insert_snapped(
    cdt: &mut Cdt,
    inserted: &mut Vec<(DVec2, FixedVertexHandle)>,
    p: DVec2,
    snap: f64,
) -> Result<FixedVertexHandle, TriangulationError> {
    if let Some((_, h)) = inserted.iter().find(|(q, _)| q.distance(p) <= snap) {
        return Ok(*h);
    }
    let h = cdt.insert(Point2::new(p.x, p.y))?;
    inserted.push((p, h));
    Ok(h)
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
pub(super) fn triangulate(
    r: &Receiver,
    outlines: &[PatchOutline],
    segments: &[(DVec2, DVec2, DiscontinuityKind)],
) -> Result<SurfaceTriangles, TriangulationError> {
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
    let mut lattice_of: HashMap<usize, VertexId> = HashMap::new();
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
            cdt.insert(Point2::new(p.x, p.y))?;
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
