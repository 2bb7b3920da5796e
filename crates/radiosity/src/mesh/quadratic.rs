//! Quadratic elements (Lischinski, Tampieri & Greenberg 1992, "Discontinuity meshing for
//! accurate radiosity", §5): besides its corners, every element carries a node at each edge
//! midpoint and one at its centre, where radiosity is gathered (`solve::vertex_gather`), and the
//! display interpolates quadratically through them. Smooth variation, which linear (Gouraud)
//! interpolation only follows with many elements, is then reproduced to third order, and what
//! remains is the error at discontinuities, which discontinuity and adaptive meshing resolve.
//!
//! Layout, per element:
//! - a quad without hanging vertices is the 9-node biquadratic Lagrange element over its
//!   bilinear parametrisation (corners, edge midpoints, centre at (½, ½));
//! - a triangle without hanging vertices is the 6-node quadratic triangle (the centre node is
//!   only a check point, see [`QuadraticNodes::centre_prediction`]);
//! - an element with hanging vertices (a finer neighbour split one of its edges) is a fan of
//!   6-node triangles from its centre over its outline, with nodes halfway along each spoke.
//!
//! Edge nodes are shared by the two elements on an edge (keyed by the edge's end vertices,
//! outline edges included), so the interpolant restricted to an edge is the same parabola from
//! both sides: the display is continuous across every edge, hanging ones included.

use std::collections::HashMap;

use glam::Vec3;

use super::{Mesh, VertexId};
use crate::color::Rgb;
use crate::geometry;

/// The nodes of the quadratic elements over one mesh.
///
/// Node indices: `0..vertices` are the mesh's vertices (same index), then edge nodes, then the
/// elements' centre and spoke nodes.
#[derive(Clone, Debug)]
pub struct QuadraticNodes {
    /// Every node's position, m.
    pub positions: Vec<Vec3>,
    /// The element each non-vertex node was made for (it gathers on that element's side);
    /// `u32::MAX` for vertex nodes.
    pub owner: Vec<u32>,
    /// Per element: its centre node.
    centre: Vec<u32>,
    /// Per element: the start of its ring in `ring` (length = outline length).
    ring_start: Vec<u32>,
    /// Per outline position k of each element: the node on edge (o_k, o_{k+1}).
    ring: Vec<u32>,
    /// Per outline position k of each fan element: the node halfway from the centre to o_k
    /// (`u32::MAX` for elements that are not fans).
    spokes: Vec<u32>,
}

impl QuadraticNodes {
    /// Lays out the nodes of every element of `mesh`.
    pub fn new(mesh: &Mesh) -> Self {
        let mut positions = mesh.vertices.clone();
        let mut owner = vec![u32::MAX; positions.len()];
        let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
        let n = mesh.elements.len();
        let (mut centre, mut ring_start) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let (mut ring, mut spokes) = (Vec::with_capacity(4 * n), Vec::with_capacity(4 * n));
        let push = |positions: &mut Vec<Vec3>, owner: &mut Vec<u32>, p: Vec3, e: usize| {
            positions.push(p);
            owner.push(e as u32);
            positions.len() as u32 - 1
        };
        for e in 0..mesh.elements.len() {
            let outline = mesh.outline(e);
            let c = centre_point(mesh, e);
            centre.push(push(&mut positions, &mut owner, c, e));
            ring_start.push(ring.len() as u32);
            let fan = mesh.has_hanging(e);
            for k in 0..outline.len() {
                let (a, b) = (outline[k], outline[(k + 1) % outline.len()]);
                let key = (a.0.min(b.0), a.0.max(b.0));
                let mid = 0.5 * (mesh.vertices[a.0 as usize] + mesh.vertices[b.0 as usize]);
                let node = *edges
                    .entry(key)
                    .or_insert_with(|| push(&mut positions, &mut owner, mid, e));
                ring.push(node);
                spokes.push(if fan {
                    push(&mut positions, &mut owner, 0.5 * (c + mesh.vertices[a.0 as usize]), e)
                } else {
                    u32::MAX
                });
            }
        }
        QuadraticNodes {
            positions,
            owner,
            centre,
            ring_start,
            ring,
            spokes,
        }
    }

    /// Number of nodes (vertices included).
    pub fn len(&self) -> usize {
        self.positions.len()
    }

    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    /// Checks the layout against `mesh`: one centre and one ring entry per outline edge for
    /// every element, every node index in range, each edge node at its edge's midpoint.
    pub fn validate(&self, mesh: &Mesh) -> Result<(), String> {
        if self.centre.len() != mesh.elements.len() || self.ring_start.len() != mesh.elements.len() {
            return Err("one centre and ring per element".into());
        }
        if self.positions.len() != self.owner.len() {
            return Err("one owner per node".into());
        }
        for e in 0..mesh.elements.len() {
            let outline = mesh.outline(e);
            let start = self.ring_start[e] as usize;
            let end = self.ring_start.get(e + 1).map_or(self.ring.len(), |s| *s as usize);
            if end - start != outline.len() {
                return Err(format!(
                    "element {e}: ring of {} for an outline of {}",
                    end - start,
                    outline.len()
                ));
            }
            for k in 0..outline.len() {
                let (a, b) = (outline[k], outline[(k + 1) % outline.len()]);
                let node = self.ring[start + k] as usize;
                let mid = 0.5 * (mesh.vertices[a.0 as usize] + mesh.vertices[b.0 as usize]);
                let p = self
                    .positions
                    .get(node)
                    .ok_or(format!("element {e}: edge node {node} out of range"))?;
                if (*p - mid).length() > 1e-6 * (1.0 + mid.length()) {
                    return Err(format!("element {e}: edge node {node} is not at its edge's midpoint"));
                }
            }
        }
        Ok(())
    }

    /// The quadratic interpolation of node `values` at `point` of element `e` (a point in the
    /// element's plane, inside or on it).
    pub fn interpolate(&self, mesh: &Mesh, values: &[Rgb], e: usize, point: Vec3) -> Rgb {
        if mesh.has_hanging(e) {
            return self.interpolate_fan(mesh, values, e, point);
        }
        let element = &mesh.elements[e];
        let ring = self.ring(e);
        let value = |node: u32| values[node as usize];
        let vertex = |v: VertexId| values[v.0 as usize];
        let ids = element.corner_ids();
        let p = mesh.element_polygon(element);
        let c = p.as_slice();
        if c.len() == 3 {
            let (u, v) = geometry::barycentric(c[0], c[1], c[2], point);
            return quadratic_triangle(
                [vertex(ids[0]), vertex(ids[1]), vertex(ids[2])],
                [value(ring[0]), value(ring[1]), value(ring[2])],
                [1.0 - u - v, u, v],
            );
        }
        let (u, v) = geometry::inverse_bilinear([c[0], c[1], c[2], c[3]], element.normal, point);
        let (lu, lv) = (lagrange(u), lagrange(v));
        // Node (i, j) at (u, v) = (i/2, j/2).
        let grid = [
            [vertex(ids[0]), value(ring[3]), vertex(ids[3])],
            [value(ring[0]), value(self.centre[e]), value(ring[2])],
            [vertex(ids[1]), value(ring[1]), vertex(ids[2])],
        ];
        let mut sum = Rgb::ZERO;
        for (i, row) in grid.iter().enumerate() {
            for (j, node) in row.iter().enumerate() {
                sum += *node * (lu[i] * lv[j]);
            }
        }
        sum
    }

    /// A fan element: the 6-node triangle (centre, o_k, o_{k+1}) that holds the point.
    fn interpolate_fan(&self, mesh: &Mesh, values: &[Rgb], e: usize, point: Vec3) -> Rgb {
        let outline = mesh.outline(e);
        let ring = self.ring(e);
        let spokes = &self.spokes[self.ring_start[e] as usize..][..outline.len()];
        let centre = self.positions[self.centre[e] as usize];
        let value = |node: u32| values[node as usize];
        let mut best = (f32::MAX, Rgb::ZERO);
        for k in 0..outline.len() {
            let k1 = (k + 1) % outline.len();
            let (a, b) = (outline[k], outline[k1]);
            let (pa, pb) = (mesh.vertices[a.0 as usize], mesh.vertices[b.0 as usize]);
            let (u, v) = geometry::barycentric(centre, pa, pb, point);
            let w = 1.0 - u - v;
            let outside = (-u).max(-v).max(-w).max(0.0);
            if outside < best.0 {
                let corners = [value(self.centre[e]), value(a.0), value(b.0)];
                let mids = [value(spokes[k]), value(ring[k]), value(spokes[k1])];
                best = (outside, quadratic_triangle(corners, mids, [w, u, v]));
                if outside == 0.0 {
                    break;
                }
            }
        }
        best.1
    }

    /// The value at element `e`'s centre predicted from its other nodes: the 8-node serendipity
    /// quad (½ Σ edge midpoints − ¼ Σ corners) or the 6-node triangle at its centroid
    /// (4/9 Σ midpoints − 1/9 Σ corners), with a hanging vertex as the midpoint of its edge.
    /// Its difference from the value gathered at the centre estimates the interpolation error.
    pub fn centre_prediction(&self, mesh: &Mesh, values: &[Rgb], e: usize) -> Rgb {
        let element = &mesh.elements[e];
        let ids = element.corner_ids();
        let outline = mesh.outline(e);
        let ring = self.ring(e);
        // The midpoint value of each corner-to-corner edge.
        let mut mids = [Rgb::ZERO; 4];
        let mut k = 0;
        for (edge, mid) in mids.iter_mut().enumerate().take(ids.len()) {
            debug_assert_eq!(outline[k], ids[edge]);
            let hanging = mesh.hanging.get(e).and_then(|h| h[edge]);
            *mid = match hanging {
                Some(m) => {
                    k += 2;
                    values[m.0 as usize]
                }
                None => {
                    k += 1;
                    values[ring[k - 1] as usize]
                }
            };
        }
        let corners: Rgb = ids.iter().map(|v| values[v.0 as usize]).sum();
        let mids: Rgb = mids.iter().take(ids.len()).copied().sum();
        if ids.len() == 3 {
            mids * (4.0 / 9.0) - corners * (1.0 / 9.0)
        } else {
            mids * 0.5 - corners * 0.25
        }
    }

    /// The centre node of element `e`.
    pub fn centre_node(&self, e: usize) -> usize {
        self.centre[e] as usize
    }

    fn ring(&self, e: usize) -> &[u32] {
        let start = self.ring_start[e] as usize;
        let end = self.ring_start.get(e + 1).map_or(self.ring.len(), |s| *s as usize);
        &self.ring[start..end]
    }
}

/// The centre node's position: the mean of the corners (the bilinear centre of a quad).
fn centre_point(mesh: &Mesh, e: usize) -> Vec3 {
    let p = mesh.element_polygon(&mesh.elements[e]);
    let c = p.as_slice();
    match c.len() {
        4 => geometry::sample_cell(c, 0.5, 0.5),
        _ => c.iter().copied().sum::<Vec3>() / c.len() as f32,
    }
}

/// The 1-D quadratic Lagrange basis on nodes 0, ½, 1 at `t`.
pub fn lagrange(t: f32) -> [f32; 3] {
    [2.0 * (t - 0.5) * (t - 1.0), -4.0 * t * (t - 1.0), 2.0 * t * (t - 0.5)]
}

/// The 6-node quadratic triangle at barycentric `l`: corner nodes c_i and edge nodes
/// m_i on edge (i, i+1).
pub fn quadratic_triangle(c: [Rgb; 3], m: [Rgb; 3], l: [f32; 3]) -> Rgb {
    let mut sum = Rgb::ZERO;
    for i in 0..3 {
        let j = (i + 1) % 3;
        sum += c[i] * (l[i] * (2.0 * l[i] - 1.0)) + m[i] * (4.0 * l[i] * l[j]);
    }
    sum
}

#[cfg(test)]
mod tests;
