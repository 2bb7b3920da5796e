//! Repairs of a 2-D triangulation before it becomes mesh elements: collapsing edges shorter
//! than the snap distance, flipping away caps that would read as T-vertices, and splitting the
//! vertices along seams (contact lines) so each side has its own.

use std::collections::{HashMap, HashSet};

use glam::DVec2;

use super::geometry2d::cross;
use crate::mesh::VertexId;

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
        let mut copy_of: HashMap<usize, usize> = HashMap::new();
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
                let apexes: HashSet<usize> = shared
                    .iter()
                    .flat_map(|t| faces[*t])
                    .filter(|v| *v != keep && *v != gone)
                    .collect();
                let neighbours = |list: &[usize], me: usize| -> HashSet<usize> {
                    list.iter().flat_map(|t| faces[*t]).filter(|v| *v != me).collect()
                };
                let common: HashSet<usize> = neighbours(&at_keep, keep)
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
        let mut by_edge = HashMap::with_capacity(3 * faces.len());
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
