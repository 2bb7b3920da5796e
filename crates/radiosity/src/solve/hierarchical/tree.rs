//! The node hierarchy of hierarchical radiosity: planar nodes over each surface's elements
//! (Hanrahan, Salzman & Aupperle 1991 use a quadtree per input polygon; here a binary split of
//! the elements at the median of their centres along the longest axis, which on a uniform
//! lattice alternates axes like a quadtree), and volume clusters above the surfaces (Smits,
//! Arvo & Greenberg 1994; Sillion 1995) from the same median split of surface bounds.
//!
//! Nodes are stored in pre-order, so a parent's index is below its children's, and each node's
//! elements are a contiguous run of [`Tree::leaf_elements`]. The mesh's elements are the leaves.

use glam::Vec3;

use crate::mesh::{ElementId, ElementPolygon, Mesh};
use crate::prepared::SurfaceId;

/// Index of a node in [`Tree::nodes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

/// No child.
const NONE: u32 = u32::MAX;

/// One node: a set of coplanar elements of one surface (planar) or of several surfaces (cluster).
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// Bounds of the node's element polygons, m.
    pub lo: Vec3,
    pub hi: Vec3,
    /// Area-weighted centroid of the elements, m (on the plane for planar nodes).
    pub center: Vec3,
    /// Unit normal of a planar node; zero for a cluster.
    pub normal: Vec3,
    /// Total element area, m².
    pub area: f32,
    /// Largest reflectance channel of any element below (the oracle's bound on ρ).
    pub rho_max: f32,
    /// Children, or `[NONE; 2]` for a leaf.
    children: [u32; 2],
    /// The node's elements: `leaf_elements[first..end]`.
    pub first: u32,
    pub end: u32,
    /// The surface of a planar node; `u32::MAX` for a cluster.
    surface: u32,
}

impl Node {
    pub fn is_leaf(&self) -> bool {
        self.children[0] == NONE
    }
    pub fn is_cluster(&self) -> bool {
        self.surface == NONE
    }
    pub fn children(&self) -> Option<[NodeId; 2]> {
        (!self.is_leaf()).then(|| [NodeId(self.children[0]), NodeId(self.children[1])])
    }
    pub fn surface(&self) -> Option<SurfaceId> {
        (!self.is_cluster()).then_some(SurfaceId(self.surface))
    }
}

/// A node's exact outline ([`Tree::exact_outline`]): a leaf's element polygon by value, or an
/// inner node's tiled outline by reference.
#[derive(Clone, Copy, Debug)]
pub enum Outline<'a> {
    Element(ElementPolygon),
    Tiled(&'a [Vec3]),
}

impl std::ops::Deref for Outline<'_> {
    type Target = [Vec3];
    fn deref(&self) -> &[Vec3] {
        match self {
            Outline::Element(polygon) => polygon.as_slice(),
            Outline::Tiled(points) => points,
        }
    }
}

/// The hierarchy over a mesh.
#[derive(Clone, Debug, Default)]
pub struct Tree {
    /// Pre-order: `nodes[0]` is the root.
    pub nodes: Vec<Node>,
    /// Elements in leaf order.
    pub leaf_elements: Vec<ElementId>,
    /// The leaf node of each element.
    pub element_leaf: Vec<NodeId>,
    /// Cumulative element area in leaf order, m² (length elements + 1): sampling a point of a
    /// node in proportion to area.
    pub leaf_area_cdf: Vec<f64>,
    /// The outline of each inner planar node whose elements tile a convex polygon (its convex
    /// hull has the node's area), anticlockwise about its normal:
    /// `outline_points[outline_start[i]..outline_start[i + 1]]`, empty for other nodes.
    pub outline_start: Vec<u32>,
    pub outline_points: Vec<Vec3>,
    /// Per node, the fewest nodes with an exact outline it splits into: 1 for a node that has
    /// one ([`Tree::has_exact_outline`]), else the sum over its children (a box's cluster: its
    /// faces).
    pub outlined_parts: Vec<u32>,
}

impl Tree {
    /// Builds the hierarchy over every element of `mesh` (which must have at least one).
    pub fn build(mesh: &Mesh) -> Tree {
        let n = mesh.elements.len();
        let mut by_surface: Vec<u32> = (0..n as u32).collect();
        by_surface.sort_by_key(|&e| (mesh.elements[e as usize].surface, e));
        // Runs of one surface.
        let mut runs: Vec<(usize, usize)> = Vec::new();
        let mut start = 0;
        for i in 1..=n {
            if i == n
                || mesh.elements[by_surface[i] as usize].surface != mesh.elements[by_surface[start] as usize].surface
            {
                runs.push((start, i));
                start = i;
            }
        }
        let run_centers: Vec<Vec3> = runs
            .iter()
            .map(|&(a, b)| {
                let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
                for &e in &by_surface[a..b] {
                    lo = lo.min(mesh.elements[e as usize].center);
                    hi = hi.max(mesh.elements[e as usize].center);
                }
                0.5 * (lo + hi)
            })
            .collect();
        let mut builder = Builder {
            mesh,
            tree: Tree {
                nodes: Vec::with_capacity(2 * n),
                leaf_elements: Vec::with_capacity(n),
                element_leaf: vec![NodeId(0); n],
                leaf_area_cdf: Vec::new(),
                outline_start: Vec::new(),
                outline_points: Vec::new(),
                outlined_parts: Vec::new(),
            },
            hulls: Vec::new(),
        };
        let mut run_ids: Vec<u32> = (0..runs.len() as u32).collect();
        builder.cluster(&mut run_ids, &runs, &run_centers, &mut by_surface);
        let mut tree = builder.tree;
        let mut start = Vec::with_capacity(tree.nodes.len() + 1);
        start.push(0u32);
        for i in 0..tree.nodes.len() {
            if let Some(h) = builder.hulls.get(i).and_then(|h| h.as_ref()) {
                tree.outline_points.extend_from_slice(h);
            }
            start.push(tree.outline_points.len() as u32);
        }
        tree.outline_start = start;
        let mut cdf = Vec::with_capacity(n + 1);
        let mut sum = 0.0f64;
        cdf.push(0.0);
        for e in &tree.leaf_elements {
            sum += mesh.elements[e.0 as usize].area as f64;
            cdf.push(sum);
        }
        tree.leaf_area_cdf = cdf;
        tree.outlined_parts = vec![1; tree.nodes.len()];
        for i in (0..tree.nodes.len()).rev() {
            if let Some([a, b]) = tree.nodes[i].children()
                && !tree.has_exact_outline(NodeId(i as u32))
            {
                tree.outlined_parts[i] = tree.outlined_parts[a.0 as usize] + tree.outlined_parts[b.0 as usize];
            }
        }
        tree
    }

    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.0 as usize]
    }

    /// The convex polygon an inner planar node's elements tile, if they tile one.
    pub fn outline(&self, id: NodeId) -> Option<&[Vec3]> {
        let (a, b) = (
            self.outline_start[id.0 as usize] as usize,
            self.outline_start[id.0 as usize + 1] as usize,
        );
        (b > a).then(|| &self.outline_points[a..b])
    }

    /// A node's exact outline, where it has one: its element's polygon for a leaf, or the convex
    /// polygon an inner planar node's elements tile ([`Tree::outline`]).
    pub fn exact_outline(&self, mesh: &Mesh, id: NodeId) -> Option<Outline<'_>> {
        match self.leaf_element(id) {
            Some(e) => Some(Outline::Element(mesh.element_polygon(&mesh.elements[e.0 as usize]))),
            None => self.outline(id).map(Outline::Tiled),
        }
    }

    /// Whether [`Tree::exact_outline`] has one for the node (without building it).
    pub fn has_exact_outline(&self, id: NodeId) -> bool {
        self.node(id).is_leaf() || self.outline(id).is_some()
    }

    /// The element of a leaf node.
    pub fn leaf_element(&self, id: NodeId) -> Option<ElementId> {
        let n = self.node(id);
        n.is_leaf().then(|| self.leaf_elements[n.first as usize])
    }

    /// The element containing the point at area fraction `u` ∈ [0, 1) of node `id`'s elements.
    pub fn element_at(&self, id: NodeId, u: f32) -> ElementId {
        let n = self.node(id);
        let (a, b) = (n.first as usize, n.end as usize);
        if b - a == 1 {
            return self.leaf_elements[a];
        }
        let target = self.leaf_area_cdf[a] + (self.leaf_area_cdf[b] - self.leaf_area_cdf[a]) * u as f64;
        // First k in a..b with cdf[k + 1] > target.
        let k = a + self.leaf_area_cdf[a + 1..=b].partition_point(|&c| c <= target);
        self.leaf_elements[k.min(b - 1)]
    }

    /// Whether the point at area fraction `u` of node `id` (as in [`Tree::element_at`]) lies in
    /// its first child; false for a leaf.
    pub fn in_first_child(&self, id: NodeId, u: f32) -> bool {
        let n = self.node(id);
        let Some([c0, _]) = n.children() else {
            return false;
        };
        let (a, b) = (n.first as usize, n.end as usize);
        let target = self.leaf_area_cdf[a] + (self.leaf_area_cdf[b] - self.leaf_area_cdf[a]) * u as f64;
        target < self.leaf_area_cdf[self.node(c0).end as usize]
    }

    /// Bytes held by the tree.
    pub fn heap_bytes(&self) -> usize {
        self.nodes.capacity() * std::mem::size_of::<Node>()
            + self.leaf_elements.capacity() * 4
            + self.element_leaf.capacity() * 4
            + self.leaf_area_cdf.capacity() * 8
            + self.outline_start.capacity() * 4
            + self.outline_points.capacity() * 12
            + self.outlined_parts.capacity() * 4
    }

    /// Checks the invariants: pre-order with two children per inner node, leaf ranges nested and
    /// partitioning the elements, one element per leaf, areas and bounds adding up, planar nodes
    /// on one surface, clusters over at least two surfaces.
    pub fn validate(&self, mesh: &Mesh) -> Result<(), String> {
        let n = mesh.elements.len();
        if self.leaf_elements.len() != n || self.element_leaf.len() != n {
            return Err("leaf arrays do not match the element count".into());
        }
        let mut seen = vec![false; n];
        for (k, e) in self.leaf_elements.iter().enumerate() {
            if std::mem::replace(&mut seen[e.0 as usize], true) {
                return Err(format!("element {} appears twice", e.0));
            }
            let leaf = self.node(self.element_leaf[e.0 as usize]);
            if !leaf.is_leaf() || leaf.first as usize != k {
                return Err(format!("element {} maps to the wrong leaf", e.0));
            }
        }
        if self.outlined_parts.len() != self.nodes.len() {
            return Err("outlined parts do not match the node count".into());
        }
        let root = self.nodes.first().ok_or("no root")?;
        if root.first != 0 || root.end as usize != n {
            return Err("root does not cover every element".into());
        }
        for (i, node) in self.nodes.iter().enumerate() {
            let tol = 1e-4 * node.area.max(1e-12) + 1e-9;
            match node.children() {
                None => {
                    if node.end != node.first + 1 {
                        return Err(format!("leaf {i} holds {} elements", node.end - node.first));
                    }
                    if self.outlined_parts[i] != 1 {
                        return Err(format!("leaf {i}: {} outlined parts, not 1", self.outlined_parts[i]));
                    }
                    let e = &mesh.elements[self.leaf_elements[node.first as usize].0 as usize];
                    if (e.area - node.area).abs() > tol || node.surface != e.surface.0 {
                        return Err(format!("leaf {i} disagrees with its element"));
                    }
                }
                Some([a, b]) => {
                    let (ca, cb) = (self.node(a), self.node(b));
                    if a.0 as usize <= i || b.0 as usize <= i {
                        return Err(format!("node {i}: children are not after it"));
                    }
                    if ca.first != node.first || ca.end != cb.first || cb.end != node.end {
                        return Err(format!("node {i}: children's ranges do not split it"));
                    }
                    if (ca.area + cb.area - node.area).abs() > tol {
                        return Err(format!("node {i}: children's areas do not add up"));
                    }
                    for c in [ca, cb] {
                        if c.lo.cmplt(node.lo).any() || c.hi.cmpgt(node.hi).any() {
                            return Err(format!("node {i}: a child is outside its bounds"));
                        }
                    }
                    let parts = if self.has_exact_outline(NodeId(i as u32)) {
                        1
                    } else {
                        self.outlined_parts[a.0 as usize] + self.outlined_parts[b.0 as usize]
                    };
                    if self.outlined_parts[i] != parts {
                        return Err(format!(
                            "node {i}: {} outlined parts, not {parts}",
                            self.outlined_parts[i]
                        ));
                    }
                    match node.surface() {
                        Some(s) if ca.surface() != Some(s) || cb.surface() != Some(s) => {
                            return Err(format!("planar node {i}: a child is on another surface"));
                        }
                        None if ca.surface().is_some() && ca.surface() == cb.surface() => {
                            return Err(format!("cluster {i} holds a single surface"));
                        }
                        _ => {}
                    }
                }
            }
        }
        Ok(())
    }
}

struct Builder<'a> {
    mesh: &'a Mesh,
    tree: Tree,
    /// Per node while building: the convex hull of its elements' corners (planar nodes, while
    /// at most [`MAX_OUTLINE`] corners), kept for inner nodes whose elements tile it.
    hulls: Vec<Option<Vec<Vec3>>>,
}

/// Most corners of a stored outline.
const MAX_OUTLINE: usize = 8;

impl Builder<'_> {
    fn push_placeholder(&mut self) -> usize {
        self.set_hull(self.tree.nodes.len(), None);
        self.tree.nodes.push(Node {
            lo: Vec3::ZERO,
            hi: Vec3::ZERO,
            center: Vec3::ZERO,
            normal: Vec3::ZERO,
            area: 0.0,
            rho_max: 0.0,
            children: [NONE; 2],
            first: 0,
            end: 0,
            surface: NONE,
        });
        self.tree.nodes.len() - 1
    }

    /// A node over the joined children `a` and `b`.
    fn join(&mut self, id: usize, a: usize, b: usize, surface: u32, normal: Vec3) {
        let (na, nb) = (&self.tree.nodes[a], &self.tree.nodes[b]);
        let area = na.area + nb.area;
        let node = Node {
            lo: na.lo.min(nb.lo),
            hi: na.hi.max(nb.hi),
            center: (na.center * na.area + nb.center * nb.area) / area,
            normal,
            area,
            rho_max: na.rho_max.max(nb.rho_max),
            children: [a as u32, b as u32],
            first: na.first,
            end: nb.end,
            surface,
        };
        self.tree.nodes[id] = node;
    }

    /// Clusters over the surface runs `ids` (indices into `runs`).
    fn cluster(&mut self, ids: &mut [u32], runs: &[(usize, usize)], centers: &[Vec3], order: &mut [u32]) -> usize {
        if ids.len() == 1 {
            let (a, b) = runs[ids[0] as usize];
            return self.planar(&mut order[a..b]);
        }
        let id = self.push_placeholder();
        let mid = split_at_median(ids, |r| centers[r as usize]);
        let (left, right) = ids.split_at_mut(mid);
        let a = self.cluster(left, runs, centers, order);
        let b = self.cluster(right, runs, centers, order);
        self.join(id, a, b, NONE, Vec3::ZERO);
        id
    }

    /// Planar nodes over elements of one surface.
    fn planar(&mut self, elements: &mut [u32]) -> usize {
        let mesh = self.mesh;
        if elements.len() == 1 {
            let e = &mesh.elements[elements[0] as usize];
            let poly = mesh.element_polygon(e);
            let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
            for p in poly.as_slice() {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
            let k = self.tree.leaf_elements.len() as u32;
            self.tree.leaf_elements.push(ElementId(elements[0]));
            self.tree.nodes.push(Node {
                lo,
                hi,
                center: e.center,
                normal: e.normal,
                area: e.area,
                rho_max: e.reflectance.max_element(),
                children: [NONE; 2],
                first: k,
                end: k + 1,
                surface: e.surface.0,
            });
            let id = self.tree.nodes.len() - 1;
            self.tree.element_leaf[elements[0] as usize] = NodeId(id as u32);
            self.set_hull(id, Some(poly.as_slice().to_vec()));
            return id;
        }
        let id = self.push_placeholder();
        let mid = split_at_median(elements, |e| mesh.elements[e as usize].center);
        let (left, right) = elements.split_at_mut(mid);
        let a = self.planar(left);
        let b = self.planar(right);
        let first = &mesh.elements[elements[0] as usize];
        self.join(id, a, b, first.surface.0, first.normal);
        let hull = match (self.hull(a), self.hull(b)) {
            (Some(ha), Some(hb)) => {
                let points: Vec<Vec3> = ha.iter().chain(hb).copied().collect();
                convex_hull(&points, first.normal).filter(|h| h.len() <= MAX_OUTLINE)
            }
            _ => None,
        };
        // Only a hull the elements fill is the node's outline.
        let tiles = hull.as_ref().is_some_and(|h| {
            (crate::geometry::area(h) - self.tree.nodes[id].area).abs() <= 1e-4 * self.tree.nodes[id].area
        });
        self.set_hull(id, if tiles { hull } else { None });
        // Leaves' polygons are the elements': only inner outlines are kept.
        for c in [a, b] {
            if self.tree.nodes[c].is_leaf() {
                self.hulls[c] = None;
            }
        }
        id
    }

    fn hull(&self, id: usize) -> Option<&Vec<Vec3>> {
        self.hulls.get(id).and_then(|h| h.as_ref())
    }

    fn set_hull(&mut self, id: usize, hull: Option<Vec<Vec3>>) {
        if self.hulls.len() <= id {
            self.hulls.resize(id + 1, None);
        }
        self.hulls[id] = hull;
    }
}

/// The convex hull of coplanar points (Andrew's monotone chain in the plane with unit
/// `normal`), anticlockwise about it, collinear points dropped; `None` if degenerate.
pub fn convex_hull(points: &[Vec3], normal: Vec3) -> Option<Vec<Vec3>> {
    let (u, v) = normal.any_orthonormal_pair();
    let origin = *points.first()?;
    let mut p: Vec<(f64, f64, usize)> = points
        .iter()
        .enumerate()
        .map(|(i, q)| ((*q - origin).dot(u) as f64, (*q - origin).dot(v) as f64, i))
        .collect();
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let scale = p
        .iter()
        .map(|q| q.0.abs().max(q.1.abs()))
        .fold(0.0, f64::max)
        .max(1e-30);
    let cross = |o: &(f64, f64, usize), a: &(f64, f64, usize), b: &(f64, f64, usize)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    // Turns smaller than this (relative to the extent squared) count as straight.
    let straight = 1e-9 * scale * scale;
    let mut hull: Vec<(f64, f64, usize)> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64, usize)>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= straight {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop();
    }
    if hull.len() < 3 {
        return None;
    }
    let mut out: Vec<Vec3> = hull.iter().map(|q| points[q.2]).collect();
    // u × v = normal, so anticlockwise in (u, v) is anticlockwise about the normal.
    if u.cross(v).dot(normal) < 0.0 {
        out.reverse();
    }
    Some(out)
}

/// Reorders `items` into two halves along the longest axis of their positions, split near the
/// median but between distinct coordinates (items within a relative 1e-5 of the split value stay
/// together), so a lattice is cut between rows and its halves stay rectangles. Deterministic
/// (ties broken by index). Returns the size of the first half.
fn split_at_median(items: &mut [u32], position: impl Fn(u32) -> Vec3) -> usize {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for &i in items.iter() {
        lo = lo.min(position(i));
        hi = hi.max(position(i));
    }
    let extent = hi - lo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let coord = |i: u32| position(i)[axis];
    let mid = items.len() / 2;
    items.select_nth_unstable_by(mid, |&a, &b| coord(a).total_cmp(&coord(b)).then(a.cmp(&b)));
    let m = coord(items[mid]);
    let tol = 1e-5 * extent[axis];
    let below = partition(&mut items[..mid], |i| coord(i) < m - tol);
    let within = mid + partition(&mut items[mid..], |i| coord(i) <= m + tol);
    // Put the items at the split value on the side that leaves the halves most even.
    let candidates = [below, within].into_iter().filter(|&k| k > 0 && k < items.len());
    candidates.min_by_key(|&k| k.abs_diff(mid)).unwrap_or(mid)
}

/// Moves the items satisfying `pred` to the front (order otherwise deterministic); their count.
fn partition(items: &mut [u32], pred: impl Fn(u32) -> bool) -> usize {
    let mut k = 0;
    for j in 0..items.len() {
        if pred(items[j]) {
            items.swap(k, j);
            k += 1;
        }
    }
    k
}
