//! Shaft culling (Haines & Wallace 1991, "Shaft culling for efficient ray-traced radiosity"): a
//! convex volume that holds every segment between a source and a receiver, and a bounding-volume
//! hierarchy over the scene's convex polygons that finds the polygons that may cross it. A pair
//! whose shaft no polygon crosses is wholly visible, so its form factor needs no shadow rays.
//!
//! The shaft here is the convex hull of the two point sets, bounded by its axis-aligned box and by
//! one supporting plane per candidate face direction (each set's own plane, and every plane
//! through an edge of one set and a vertex of the other): the hull's faces are among them, so for
//! two convex polygons, or a polygon and a point, the planes kept are the hull itself. A polygon is
//! a possible blocker unless it lies wholly outside one of those planes or wholly on one side of
//! its own plane; the test is conservative, never the other way.

use std::time::Duration;

use crate::geometry;
use glam::{Vec3, Vec3A};
use obvhs::{Boundable, BvhBuildParams, aabb::Aabb, bvh2::Bvh2, bvh2::builder::build_bvh2};

/// The half-space `normal · x ≤ limit`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct HalfSpace {
    normal: Vec3,
    limit: f32,
}

/// The convex hull of two planar, convex point sets (a polygon or a single point each), as
/// supporting half-spaces and a box. Rebuilt in place ([`Shaft::set`]) to reuse its storage.
#[derive(Clone, Debug, Default)]
pub struct Shaft {
    points: Vec<Vec3>,
    planes: Vec<HalfSpace>,
    lo: Vec3,
    hi: Vec3,
    /// Slack, m: a polygon that reaches less than this far into the shaft does not count.
    tolerance: f32,
}

impl Shaft {
    /// The hull of `a` and `b`, each planar and convex with unit normal `*_normal` (for a single
    /// point, the normal of the surface it lies on). `tolerance`, m, is the rounding slack of the
    /// tests: far below the ray offset.
    pub fn set(&mut self, a: &[Vec3], a_normal: Vec3, b: &[Vec3], b_normal: Vec3, tolerance: f32) {
        self.reset(a, b, tolerance);
        self.add_support(a_normal, a[0]);
        self.add_support(b_normal, b[0]);
        for (edges, vertices) in [(a, b), (b, a)] {
            if edges.len() < 2 {
                continue;
            }
            for (i, &start) in edges.iter().enumerate() {
                let end = edges[(i + 1) % edges.len()];
                for &v in vertices {
                    let n = (end - start).cross(v - start);
                    let length = n.length();
                    if length > 1e-12 {
                        self.add_support(n / length, start);
                    }
                }
            }
        }
    }

    /// The hull of the point `apex` (on a surface of unit normal `apex_normal`) and the convex
    /// polygon `base` (unit normal `base_normal`): a pyramid, whose side planes through the apex
    /// and each base edge are all faces, so they need no support test. Same as
    /// [`Shaft::set`] with a one-point set, at less cost.
    pub fn pyramid(&mut self, apex: Vec3, apex_normal: Vec3, base: &[Vec3], base_normal: Vec3, tolerance: f32) {
        self.reset(base, &[apex], tolerance);
        self.add_support(base_normal, base[0]);
        self.add_support(apex_normal, apex);
        let inside = geometry::centroid(base);
        for (i, &start) in base.iter().enumerate() {
            let end = base[(i + 1) % base.len()];
            let n = (end - start).cross(apex - start);
            let length = n.length();
            let n = n / length.max(1e-30);
            let side = n.dot(inside - start);
            // With the apex (nearly) in the base's plane the side is unclear: leave the plane out.
            if length > 1e-12 && side.abs() > 1e-6 * (inside - start).length() {
                let n = if side > 0.0 { -n } else { n };
                self.planes.push(HalfSpace {
                    normal: n,
                    limit: n.dot(start),
                });
            }
        }
    }

    /// Starts over with the points of `a` and `b`, their box and no planes.
    fn reset(&mut self, a: &[Vec3], b: &[Vec3], tolerance: f32) {
        self.points.clear();
        self.points.extend_from_slice(a);
        self.points.extend_from_slice(b);
        self.planes.clear();
        self.tolerance = tolerance;
        (self.lo, self.hi) = bounds(&self.points);
    }

    /// Keeps the plane with unit normal `n` through `on` where it bounds the hull (on the side
    /// that has every point); planes that cut through the hull are dropped.
    fn add_support(&mut self, n: Vec3, on: Vec3) {
        let c = n.dot(on);
        let (lo, hi) = self
            .points
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), p| {
                let d = n.dot(*p);
                (lo.min(d), hi.max(d))
            });
        if c >= hi - self.tolerance {
            self.planes.push(HalfSpace { normal: n, limit: hi });
        }
        if c <= lo + self.tolerance {
            self.planes.push(HalfSpace { normal: -n, limit: -lo });
        }
    }

    /// Whether the axis-aligned box `lo..hi` lies wholly outside the shaft.
    pub fn excludes_box(&self, lo: Vec3, hi: Vec3) -> bool {
        let t = self.tolerance;
        if (lo - self.hi).max_element() >= -t || (self.lo - hi).max_element() >= -t {
            return true;
        }
        self.planes.iter().any(|h| {
            // The box's corner furthest into the half-space.
            let nearest = Vec3::select(h.normal.cmpge(Vec3::ZERO), lo, hi);
            h.normal.dot(nearest) >= h.limit - t
        })
    }

    /// Whether the convex `polygon` (unit normal `normal`) cannot cross the shaft's inside: it
    /// lies outside one of the shaft's planes, or the shaft lies on one side of its plane.
    pub fn excludes_polygon(&self, polygon: &[Vec3], normal: Vec3) -> bool {
        let t = self.tolerance;
        let outside = |n: Vec3, limit: f32| polygon.iter().all(|v| n.dot(*v) >= limit - t);
        if self.planes.iter().any(|h| outside(h.normal, h.limit)) {
            return true;
        }
        let c = normal.dot(polygon[0]);
        let in_front = self.points.iter().all(|p| normal.dot(*p) >= c - t);
        let behind = self.points.iter().all(|p| normal.dot(*p) <= c + t);
        in_front || behind
    }
}

/// A polygon's padded box, as the BVH builder's primitive.
struct Bounded(Aabb);

impl Boundable for Bounded {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

/// The scene's convex polygons under a binary BVH, for shaft queries.
pub struct Blockers {
    bvh: Bvh2,
    /// Polygon `i`'s corners: `vertices[start[i]..start[i + 1]]`.
    vertices: Vec<Vec3>,
    start: Vec<u32>,
    normals: Vec<Vec3>,
    /// Polygon `i`'s axis-aligned box `(min, max)`, m.
    boxes: Vec<(Vec3, Vec3)>,
}

impl Blockers {
    /// Builds the hierarchy over convex, planar polygons with unit normals.
    pub fn new<'p>(polygons: impl IntoIterator<Item = (&'p [Vec3], Vec3)>) -> Self {
        let mut vertices = Vec::new();
        let mut start = vec![0];
        let mut normals = Vec::new();
        for (polygon, normal) in polygons {
            vertices.extend_from_slice(polygon);
            start.push(vertices.len() as u32);
            normals.push(normal);
        }
        let boxes = (0..normals.len())
            .map(|i| bounds(&vertices[start[i] as usize..start[i + 1] as usize]))
            .collect();
        let mut blockers = Blockers {
            bvh: Bvh2::default(),
            vertices,
            start,
            normals,
            boxes,
        };
        if blockers.normals.is_empty() {
            return blockers;
        }
        let (lo, hi) = bounds(&blockers.vertices);
        // Padded as in the ray caster: the builder mis-sorts boxes that lie on the scene bounds.
        let pad = Vec3A::splat(1e-4 * (hi - lo).max_element().max(1e-6));
        let padded: Vec<Bounded> = (blockers.boxes.iter())
            .map(|&(lo, hi)| Bounded(Aabb::new(Vec3A::from(lo) - pad, Vec3A::from(hi) + pad)))
            .collect();
        blockers.bvh = build_bvh2(&padded, BvhBuildParams::medium_build(), &mut Duration::default());
        blockers
    }

    /// The number of polygons.
    pub fn len(&self) -> usize {
        self.normals.len()
    }

    pub fn is_empty(&self) -> bool {
        self.normals.is_empty()
    }

    fn polygon(&self, i: usize) -> &[Vec3] {
        &self.vertices[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Whether polygon `i` may cross the shaft.
    pub fn may_block(&self, shaft: &Shaft, i: u32) -> bool {
        let (lo, hi) = self.boxes[i as usize];
        !shaft.excludes_box(lo, hi) && !shaft.excludes_polygon(self.polygon(i as usize), self.normals[i as usize])
    }

    /// Appends to `out` every polygon that may cross the shaft (indices in input order).
    pub fn candidates(&self, shaft: &Shaft, out: &mut Vec<u32>) {
        self.traverse(shaft, |i| {
            out.push(i);
            true
        });
    }

    /// Whether no polygon may cross the shaft.
    pub fn is_clear(&self, shaft: &Shaft) -> bool {
        let mut clear = true;
        self.traverse(shaft, |_| {
            clear = false;
            false
        });
        clear
    }

    /// Calls `found` for each polygon that may cross the shaft until it returns false.
    fn traverse(&self, shaft: &Shaft, mut found: impl FnMut(u32) -> bool) {
        let nodes = &self.bvh.nodes;
        if nodes.is_empty() {
            return;
        }
        let mut stack = vec![0u32];
        while let Some(n) = stack.pop() {
            let node = &nodes[n as usize];
            if shaft.excludes_box(node.aabb().min.into(), node.aabb().max.into()) {
                continue;
            }
            if node.is_leaf() {
                let first = node.first_index as usize;
                for &i in &self.bvh.primitive_indices[first..first + node.prim_count as usize] {
                    if self.may_block(shaft, i) && !found(i) {
                        return;
                    }
                }
            } else {
                stack.push(node.first_index);
                stack.push(node.first_index + 1);
            }
        }
    }

    /// Checks the hierarchy: every polygon is in exactly one leaf, inside its leaf's box and
    /// every ancestor's, and its stored box is its bounds.
    pub fn validate(&self) -> Result<(), String> {
        let mut seen = vec![0u32; self.len()];
        if let Some(root) = self.bvh.nodes.first() {
            let mut stack = vec![(0u32, *root.aabb())];
            while let Some((n, parent)) = stack.pop() {
                let node = &self.bvh.nodes[n as usize];
                let b = *node.aabb();
                if (b.min - parent.min).min_element() < -1e-6 || (parent.max - b.max).min_element() < -1e-6 {
                    return Err(format!("node {n} is not inside its parent's box"));
                }
                if node.is_leaf() {
                    let first = node.first_index as usize;
                    for &i in &self.bvh.primitive_indices[first..first + node.prim_count as usize] {
                        let (lo, hi) = bounds(self.polygon(i as usize));
                        if self.boxes[i as usize] != (lo, hi) {
                            return Err(format!("polygon {i}: stored box is not its bounds"));
                        }
                        if (Vec3A::from(lo) - b.min).min_element() < 0.0
                            || (b.max - Vec3A::from(hi)).min_element() < 0.0
                        {
                            return Err(format!("polygon {i} sticks out of leaf {n}"));
                        }
                        seen[i as usize] += 1;
                    }
                } else {
                    stack.push((node.first_index, b));
                    stack.push((node.first_index + 1, b));
                }
            }
        }
        match seen.iter().position(|&c| c != 1) {
            Some(i) => Err(format!("polygon {i} is in {} leaves", seen[i])),
            None => Ok(()),
        }
    }
}

fn bounds(polygon: &[Vec3]) -> (Vec3, Vec3) {
    polygon.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    )
}

#[cfg(test)]
mod tests;
