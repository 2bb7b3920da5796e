//! Hemicube form factors (Cohen & Greenberg 1985, "The hemi-cube: a radiosity solution for
//! complex environments").
//!
//! A unit half-cube is set up over a differential area: a top face of `res × res` pixels at
//! distance 1 along the normal and four half-height side faces of `res × res/2` pixels. Every
//! polygon of the scene is rasterised onto the faces with a z-buffer, so each pixel records the
//! nearest polygon in its direction; the form factor to a polygon is the sum of the precomputed
//! delta form factors of its pixels (Nusselt's analogue on a cube instead of a hemisphere).
//!
//! The file has three parts: the engine (settings and mesh driver), the pure kernel
//! [`Hemicube`] with its scratch buffers, and the rasteriser of one face.

use std::cell::RefCell;

use glam::{Mat3, Vec2, Vec3};
use rayon::prelude::*;

use super::{FormFactorEngine, FormFactorSettings};
use crate::geometry::{clip_to_half_space, orthonormal_basis, vector_area2};
use crate::mesh::{ElementId, ElementPolygon, Mesh, PatchId};
use crate::prepared::PreparedScene;

// ---------------------------------------------------------------------------------------------
// Engine
// ---------------------------------------------------------------------------------------------

/// Hemicube engine: one hemicube per patch (columns) or per element (rows), rendering every
/// element of the mesh. Casts no shadow rays.
pub struct HemicubeEngine<'a> {
    mesh: &'a Mesh,
    hemicube: Hemicube,
    /// Every element's corners, in element order: the items rendered.
    polygons: Vec<ElementPolygon>,
    /// Offset of the hemicube's eye from the surface along its normal, m.
    epsilon: f32,
}

impl<'a> HemicubeEngine<'a> {
    pub fn new(scene: &'a PreparedScene, mesh: &'a Mesh, settings: FormFactorSettings) -> Self {
        let epsilon = scene.ray_offset();
        HemicubeEngine {
            mesh,
            hemicube: Hemicube::new(settings.hemicube_resolution).with_near(0.1 * epsilon),
            polygons: mesh.elements.iter().map(|e| mesh.element_polygon(e)).collect(),
            epsilon,
        }
    }

    /// The kernel in use.
    pub fn hemicube(&self) -> &Hemicube {
        &self.hemicube
    }
}

thread_local! {
    /// Per-thread scratch for rows (which callers run in parallel, one row per call).
    static ROW_SCRATCH: RefCell<HemicubeScratch> = RefCell::new(HemicubeScratch::default());
}

impl FormFactorEngine for HemicubeEngine<'_> {
    fn element_to_patch_column(&self, p: PatchId, out: &mut [f32]) -> u64 {
        let patch = &self.mesh.patches[p.0 as usize];
        let origin = patch.center + patch.normal * self.epsilon;
        out.fill(0.0);
        // One call per shooting step: a fresh scratch is negligible next to the rendering.
        let mut scratch = HemicubeScratch::default();
        self.hemicube
            .form_factors_parallel(origin, patch.normal, &self.polygons, &mut scratch, out);
        // Reciprocity: F(j → p) = F(p → j) · A_p / A_j.
        for (f, e) in out.iter_mut().zip(&self.mesh.elements) {
            *f = if e.patch == p { 0.0 } else { *f * patch.area / e.area };
        }
        0
    }

    fn element_row(&self, i: ElementId, out: &mut [f32]) -> u64 {
        let e = &self.mesh.elements[i.0 as usize];
        let origin = e.center + e.normal * self.epsilon;
        out.fill(0.0);
        ROW_SCRATCH.with_borrow_mut(|scratch| {
            self.hemicube
                .form_factors(origin, e.normal, &self.polygons, scratch, out);
        });
        out[i.0 as usize] = 0.0;
        0
    }
}

// ---------------------------------------------------------------------------------------------
// Kernel
// ---------------------------------------------------------------------------------------------

/// Marks a pixel that sees no polygon.
const EMPTY: u32 = u32::MAX;

/// The hemicube's pixel grid and delta form factors (dimensionless).
///
/// The top face covers `[-1, 1]²` at height 1, `resolution × resolution` pixels, with
/// ΔF = ΔA / (π (x² + y² + 1)²). Each side face covers `[-1, 1] × [0, 1]` at distance 1,
/// `resolution × resolution/2` pixels, with ΔF = z ΔA / (π (y² + z² + 1)²), z the height
/// above the base. ΔA = (2 / resolution)². The delta factors are normalised so that all of
/// them (top plus four sides) sum to exactly 1 (up to f32 rounding), so a closed environment
/// gets a row sum of 1.
#[derive(Clone, Debug)]
pub struct Hemicube {
    resolution: u32,
    /// Top face, row-major (`y` rows of `x` pixels).
    top: Vec<f32>,
    /// One side face (the four are alike), row-major (`z` rows from the base up).
    side: Vec<f32>,
    /// Near clipping distance in front of the eye, m.
    near: f32,
}

/// One face: right, up, forward in the hemicube frame (tangent, bitangent, normal), and
/// whether it is a side (upper half only).
type FaceAxes = ([f32; 3], [f32; 3], [f32; 3], bool);

/// The top face, then the sides towards +t, −t, +b, −b.
const FACES: [FaceAxes; 5] = [
    ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], false),
    ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], true),
    ([0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], true),
    ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0], true),
    ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0], true),
];

impl Hemicube {
    /// A hemicube with `resolution` pixels across the top face, rounded up to an even number
    /// ≥ 2 so that the side faces hold whole rows.
    pub fn new(resolution: u32) -> Self {
        let res = resolution.max(2).next_multiple_of(2);
        let n = res as usize;
        let step = 2.0 / res as f64;
        let da = step * step;
        let centre = |i: usize| -1.0 + (i as f64 + 0.5) * step;
        let mut top = Vec::with_capacity(n * n);
        for j in 0..n {
            for i in 0..n {
                let (x, y) = (centre(i), centre(j));
                top.push(da / (std::f64::consts::PI * (x * x + y * y + 1.0).powi(2)));
            }
        }
        let mut side = Vec::with_capacity(n * n / 2);
        for j in 0..n / 2 {
            for i in 0..n {
                let (y, z) = (centre(i), (j as f64 + 0.5) * step);
                side.push(z * da / (std::f64::consts::PI * (y * y + z * z + 1.0).powi(2)));
            }
        }
        let total: f64 = top.iter().sum::<f64>() + 4.0 * side.iter().sum::<f64>();
        Hemicube {
            resolution: res,
            top: top.iter().map(|f| (f / total) as f32).collect(),
            side: side.iter().map(|f| (f / total) as f32).collect(),
            near: 1e-6,
        }
    }

    /// Sets the near clipping distance (m): geometry closer to the eye than this is ignored.
    pub fn with_near(mut self, near: f32) -> Self {
        self.near = near.max(f32::MIN_POSITIVE);
        self
    }

    /// Pixels across the top face.
    pub fn resolution(&self) -> u32 {
        self.resolution
    }

    /// Sum of all delta form factors (1 up to rounding).
    pub fn total(&self) -> f64 {
        self.top.iter().map(|&f| f as f64).sum::<f64>() + 4.0 * self.side.iter().map(|&f| f as f64).sum::<f64>()
    }

    /// Adds to `out[k]` the form factor from the differential area at `origin` (unit `normal`)
    /// to the convex planar polygon `polygons[k]`, with visibility among the polygons resolved
    /// by a z-buffer. A polygon counts only from its front (the side its vertex order's
    /// right-hand normal points to). Sequential; `scratch` is reused across calls.
    pub fn form_factors<P: AsRef<[Vec3]>>(
        &self,
        origin: Vec3,
        normal: Vec3,
        polygons: &[P],
        scratch: &mut HemicubeScratch,
        out: &mut [f32],
    ) {
        let frame = Frame::new(normal);
        scratch.prepare(self.resolution as usize);
        for (f, face) in scratch.faces.iter_mut().enumerate() {
            self.face(f).render(&frame, origin, polygons, face);
        }
        self.accumulate(scratch, out);
    }

    /// As [`form_factors`](Self::form_factors), rasterising the five faces in parallel; the
    /// result is identical (the sums are taken in a fixed order afterwards).
    pub fn form_factors_parallel<P: AsRef<[Vec3]> + Sync>(
        &self,
        origin: Vec3,
        normal: Vec3,
        polygons: &[P],
        scratch: &mut HemicubeScratch,
        out: &mut [f32],
    ) {
        let frame = Frame::new(normal);
        scratch.prepare(self.resolution as usize);
        scratch
            .faces
            .par_iter_mut()
            .enumerate()
            .for_each(|(f, face)| self.face(f).render(&frame, origin, polygons, face));
        self.accumulate(scratch, out);
    }

    fn face(&self, f: usize) -> Face {
        let (right, up, forward, is_side) = FACES[f];
        Face {
            axes: [Vec3::from(right), Vec3::from(up), Vec3::from(forward)],
            is_side,
            resolution: self.resolution as usize,
            near: self.near,
        }
    }

    /// Sums the delta factors per item id into `out`, in f64, face by face in order.
    fn accumulate(&self, scratch: &mut HemicubeScratch, out: &mut [f32]) {
        let sums = &mut scratch.sums;
        sums.clear();
        sums.resize(out.len(), 0.0);
        for (f, face) in scratch.faces.iter().enumerate() {
            let delta = if FACES[f].3 { &self.side } else { &self.top };
            for (&id, &df) in face.ids.iter().zip(delta) {
                if id != EMPTY {
                    sums[id as usize] += df as f64;
                }
            }
        }
        for (o, s) in out.iter_mut().zip(sums.iter()) {
            *o += *s as f32;
        }
    }
}

/// Reusable buffers of one hemicube evaluation: per face an item id and a depth per pixel,
/// plus clipping buffers, and per item a sum.
#[derive(Clone, Debug, Default)]
pub struct HemicubeScratch {
    faces: [FaceScratch; 5],
    sums: Vec<f64>,
}

impl HemicubeScratch {
    fn prepare(&mut self, res: usize) {
        for (f, face) in self.faces.iter_mut().enumerate() {
            let pixels = if FACES[f].3 { res * res / 2 } else { res * res };
            face.ids.clear();
            face.ids.resize(pixels, EMPTY);
            face.depth.clear();
            face.depth.resize(pixels, f32::INFINITY);
        }
    }
}

#[derive(Clone, Debug, Default)]
struct FaceScratch {
    ids: Vec<u32>,
    /// Distance from the eye along the pixel's ray, m.
    depth: Vec<f32>,
    a: Vec<Vec3>,
    b: Vec<Vec3>,
    projected: Vec<Vec2>,
}

/// The hemicube frame in world space: world → (tangent, bitangent, normal) coordinates.
struct Frame {
    to_local: Mat3,
}

impl Frame {
    fn new(normal: Vec3) -> Self {
        let (t, b) = orthonormal_basis(normal);
        Frame {
            to_local: Mat3::from_cols(t, b, normal).transpose(),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// One face: clip, project, fill
// ---------------------------------------------------------------------------------------------

struct Face {
    /// Right, up, forward in the hemicube frame.
    axes: [Vec3; 3],
    is_side: bool,
    resolution: usize,
    near: f32,
}

impl Face {
    fn render<P: AsRef<[Vec3]>>(&self, frame: &Frame, origin: Vec3, polygons: &[P], s: &mut FaceScratch) {
        // World → face coordinates (right, up, forward), eye at 0.
        let to_face = Mat3::from_cols(self.axes[0], self.axes[1], self.axes[2]).transpose() * frame.to_local;
        // The frustum: |x| < z, y < z, and y > -z (top) or y > 0 (side); z > near.
        let planes: [(Vec3, Vec3); 5] = [
            (Vec3::ZERO, Vec3::new(-1.0, 0.0, 1.0)),
            (Vec3::ZERO, Vec3::new(1.0, 0.0, 1.0)),
            (Vec3::ZERO, Vec3::new(0.0, -1.0, 1.0)),
            (
                Vec3::ZERO,
                if self.is_side {
                    Vec3::Y
                } else {
                    Vec3::new(0.0, 1.0, 1.0)
                },
            ),
            (Vec3::new(0.0, 0.0, self.near), Vec3::Z),
        ];
        for (id, polygon) in polygons.iter().enumerate() {
            let polygon = polygon.as_ref();
            if polygon.len() < 3 {
                continue;
            }
            s.a.clear();
            s.a.extend(polygon.iter().map(|&p| to_face * (p - origin)));
            // Plane m·x = h of the whole polygon; the eye (0) must be in front: −h > 0.
            let m = vector_area2(&s.a);
            let h = m.dot(s.a[0]);
            if h.is_nan() || h >= 0.0 || m.length_squared() == 0.0 {
                continue;
            }
            // Clip to the frustum, skipping planes that keep the whole polygon.
            let mut culled = false;
            for &(o, n) in &planes {
                let outside = s.a.iter().filter(|&&p| (p - o).dot(n) <= 0.0).count();
                if outside == s.a.len() {
                    culled = true;
                    break;
                }
                if outside > 0 {
                    clip_to_half_space(&s.a, o, n, &mut s.b);
                    std::mem::swap(&mut s.a, &mut s.b);
                    if s.a.len() < 3 {
                        culled = true;
                        break;
                    }
                }
            }
            if culled {
                continue;
            }
            s.projected.clear();
            s.projected.extend(s.a.iter().map(|p| Vec2::new(p.x / p.z, p.y / p.z)));
            self.fill(id as u32, m, h, s);
        }
    }

    /// Writes `id` into the pixels whose centres lie inside the projected convex polygon and
    /// whose current depth is larger than the polygon's along the pixel's ray.
    fn fill(&self, id: u32, m: Vec3, h: f32, s: &mut FaceScratch) {
        let poly = &s.projected;
        let k = poly.len();
        // Orientation of the projected polygon, so edge functions are ≥ 0 inside.
        let mut area2 = 0.0;
        for i in 0..k {
            area2 += poly[i].perp_dot(poly[(i + 1) % k]);
        }
        if area2 == 0.0 {
            return;
        }
        let sign = area2.signum();
        let (mut lo, mut hi) = (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY));
        for p in poly {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let res = self.resolution;
        let rows = if self.is_side { res / 2 } else { res };
        let v0 = if self.is_side { 0.0 } else { -1.0 };
        let step = 2.0 / res as f32;
        // Pixel i has centre base + (i + ½)·step; the range of those whose centres lie in [a, b].
        let span = |a: f32, b: f32, base: f32, n: usize| {
            let first = ((a - base) / step - 0.5).ceil().max(0.0);
            let last = ((b - base) / step - 0.5).floor().min(n as f32 - 1.0);
            (first <= last).then_some((first as usize, last as usize))
        };
        let (Some((i0, i1)), Some((j0, j1))) = (span(lo.x, hi.x, -1.0, res), span(lo.y, hi.y, v0, rows)) else {
            return;
        };
        for j in j0..=j1 {
            let v = v0 + (j as f32 + 0.5) * step;
            for i in i0..=i1 {
                let u = -1.0 + (i as f32 + 0.5) * step;
                let q = Vec2::new(u, v);
                let inside = (0..k).all(|e| {
                    let a = poly[e];
                    let b = poly[(e + 1) % k];
                    sign * (b - a).perp_dot(q - a) >= 0.0
                });
                if !inside {
                    continue;
                }
                // Ray x = t·(u, v, 1) meets m·x = h at t = h / (m·d); distance t·|d|.
                let d = Vec3::new(u, v, 1.0);
                let md = m.dot(d);
                if md.is_nan() || md >= 0.0 {
                    continue;
                }
                let depth = h / md * d.length();
                let pixel = j * res + i;
                if depth < s.depth[pixel] {
                    s.depth[pixel] = depth;
                    s.ids[pixel] = id;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::form_factor::analytic;
    use crate::mesh::uniform::{self, UniformSettings};
    use crate::testing::{self, catalogue};

    /// The rectangle `[x0, x1] × [y0, y1]` at height `z`, facing −z (towards the origin).
    fn rect(x0: f32, x1: f32, y0: f32, y1: f32, z: f32) -> Vec<Vec3> {
        vec![
            Vec3::new(x0, y0, z),
            Vec3::new(x0, y1, z),
            Vec3::new(x1, y1, z),
            Vec3::new(x1, y0, z),
        ]
    }

    /// Hemicube factor from `origin` (normal `n`) to each polygon.
    fn hemicube(res: u32, origin: Vec3, n: Vec3, polygons: &[Vec<Vec3>]) -> Vec<f32> {
        let mut out = vec![0.0; polygons.len()];
        Hemicube::new(res).form_factors(origin, n, polygons, &mut HemicubeScratch::default(), &mut out);
        out
    }

    fn exact(origin: Vec3, n: Vec3, polygon: &[Vec3]) -> f32 {
        analytic::point_to_polygon(origin, n, polygon, &mut Vec::new())
    }

    /// Worst-case aliasing bound for a polygon whose projection onto the top face has
    /// perimeter `perimeter` (face units, the face being 2 wide): each pixel the boundary
    /// crosses may be wrongly in or out, there are at most perimeter·res/2 + 4 of them per
    /// face touched, and each weighs at most ΔF_max = ΔA/π = 4/(π res²).
    /// Hemicube errors against the analytic factor at resolutions 32, 64, 128, 256, each
    /// checked against the aliasing bound for the projected `perimeter` over `faces` faces.
    fn errors_by_resolution(name: &str, normal: Vec3, polygon: &[Vec3], perimeter: f32, faces: f32) -> Vec<f32> {
        let want = exact(Vec3::ZERO, normal, polygon);
        [32, 64, 128, 256]
            .into_iter()
            .map(|res| {
                let got = hemicube(res, Vec3::ZERO, normal, &[polygon.to_vec()])[0];
                let err = (got - want).abs();
                eprintln!("{name} res {res}: hemicube {got} analytic {want} error {err:.2e}");
                assert!(
                    err < aliasing_bound(res, perimeter, faces),
                    "{name} res {res}: error {err}"
                );
                err
            })
            .collect()
    }

    fn aliasing_bound(res: u32, perimeter: f32, faces: f32) -> f32 {
        let r = res as f32;
        (perimeter * r / 2.0 + 4.0 * faces) * 4.0 / (std::f32::consts::PI * r * r)
    }

    #[test]
    fn delta_factors_sum_to_one() {
        for res in [8, 33, 128] {
            let h = Hemicube::new(res);
            assert_eq!(h.resolution() % 2, 0);
            // f32 storage of ~3·res² values: rounding of each is ≤ 6e-8 relative.
            assert!((h.total() - 1.0).abs() < 1e-6, "{res}: {}", h.total());
        }
    }

    #[test]
    fn point_to_square_matches_analytic() {
        // An off-centre unit square at height 1: top face only.
        let square = rect(-0.3, 0.7, -0.2, 0.8, 1.0);
        // Projection onto the top face is the square itself: perimeter 4.
        let errors = errors_by_resolution("square", Vec3::Z, &square, 4.0, 1.0);
        assert!(errors[3] < errors[0], "{errors:?}");
    }

    #[test]
    fn point_to_tilted_polygons_matches_analytic() {
        // A tilted triangle spanning the top and two side faces, and a wall crossing the
        // horizon (clipped at the base plane) on one side face.
        let mut triangle = vec![
            Vec3::new(2.0, -1.0, 0.3),
            Vec3::new(0.4, 1.5, 1.0),
            Vec3::new(-0.8, -0.6, 1.6),
        ];
        let n = crate::geometry::normal(&triangle).unwrap();
        if n.dot(-triangle[0]) < 0.0 {
            triangle.reverse();
        }
        let wall = vec![
            Vec3::new(1.0, -0.5, -0.5),
            Vec3::new(1.0, -0.5, 0.8),
            Vec3::new(1.0, 0.7, 0.8),
            Vec3::new(1.0, 0.7, -0.5),
        ];
        let normal = Vec3::new(0.1, -0.2, 1.0).normalize();
        for (name, poly) in [("triangle", triangle), ("wall", wall)] {
            // Projected perimeters are under 8 face units over at most 3 faces.
            let errors = errors_by_resolution(name, normal, &poly, 8.0, 3.0);
            assert!(errors[3] < errors[0], "{name}: {errors:?}");
        }
    }

    #[test]
    fn opposed_unit_squares_match_the_catalogue() {
        // Receiver [0,1]² at z = 0 facing +z, source above at z = 1 facing down. F(A→B) is
        // the area average of the point factor; 6×6 Gauss points on the smooth integrand.
        let source = rect(0.0, 1.0, 0.0, 1.0, 1.0);
        let (x, w) = analytic::gauss_legendre(6);
        let want = catalogue::parallel_rectangles(1.0, 1.0, 1.0);
        let (mut quadrature, mut exact_quadrature) = (0.0f64, 0.0f64);
        let h = Hemicube::new(256);
        let mut scratch = HemicubeScratch::default();
        for (i, &u) in x.iter().enumerate() {
            for (j, &v) in x.iter().enumerate() {
                let p = Vec3::new(u as f32, v as f32, 0.0);
                let mut out = [0.0];
                h.form_factors(p, Vec3::Z, std::slice::from_ref(&source), &mut scratch, &mut out);
                quadrature += w[i] * w[j] * out[0] as f64;
                exact_quadrature += w[i] * w[j] * exact(p, Vec3::Z, &source) as f64;
            }
        }
        eprintln!("opposed squares: hemicube {quadrature} analytic quadrature {exact_quadrature} catalogue {want}");
        assert!((want - 0.19982).abs() < 1e-5);
        // The quadrature itself (exact point factors) must already be close: 6 points per axis
        // on an integrand smooth over the square.
        let quadrature_error = (exact_quadrature - want).abs();
        assert!(quadrature_error < 1e-4, "quadrature error {quadrature_error}");
        // The hemicube adds at most its worst-case aliasing per point (a unit square at height
        // 1 projects to perimeter 4 on the top face; some points see it on the sides too).
        let bound = quadrature_error + aliasing_bound(256, 4.0, 3.0) as f64;
        assert!((quadrature - want).abs() < bound, "{quadrature} vs {want}");
    }

    #[test]
    fn blocker_hides_half_the_source() {
        // Source [−1,1]² at z = 2; blocker [0.1, 0.7] × [−0.7, 0.7] at z = 1. Seen from the
        // origin the blocker's shadow on the source is x ∈ [0.2, 1.4], y ∈ [−1.4, 1.4], so the
        // visible part of the source is x ∈ [−1, 0.2].
        let source = rect(-1.0, 1.0, -1.0, 1.0, 2.0);
        let blocker = rect(0.1, 0.7, -0.7, 0.7, 1.0);
        let visible = rect(-1.0, 0.2, -1.0, 1.0, 2.0);
        let want_source = exact(Vec3::ZERO, Vec3::Z, &visible);
        let want_blocker = exact(Vec3::ZERO, Vec3::Z, &blocker);
        for res in [64, 256] {
            for order in [[0, 1], [1, 0]] {
                let items = [source.clone(), blocker.clone()];
                let items = [items[order[0]].clone(), items[order[1]].clone()];
                let got = hemicube(res, Vec3::ZERO, Vec3::Z, &items);
                let (f_source, f_blocker) = (
                    got[order.iter().position(|&k| k == 0).unwrap()],
                    got[order.iter().position(|&k| k == 1).unwrap()],
                );
                eprintln!(
                    "blocker res {res}: source {f_source} vs {want_source}, blocker {f_blocker} vs {want_blocker}"
                );
                // Visible source part projects to a 0.6 × 1 rectangle (perimeter 3.2), the
                // blocker to 0.6 × 1.4 (perimeter 4).
                assert!(
                    (f_source - want_source).abs() < aliasing_bound(res, 3.2, 1.0),
                    "{f_source}"
                );
                assert!(
                    (f_blocker - want_blocker).abs() < aliasing_bound(res, 4.0, 1.0),
                    "{f_blocker}"
                );
            }
        }
        // Without the blocker the whole source is seen.
        let whole = hemicube(256, Vec3::ZERO, Vec3::Z, std::slice::from_ref(&source))[0];
        assert!((whole - exact(Vec3::ZERO, Vec3::Z, &source)).abs() < aliasing_bound(256, 4.0, 1.0));
    }

    #[test]
    fn back_faces_are_skipped() {
        let mut square = rect(-0.5, 0.5, -0.5, 0.5, 1.0);
        square.reverse();
        assert_eq!(hemicube(32, Vec3::ZERO, Vec3::Z, &[square])[0], 0.0);
    }

    fn furnace() -> (crate::prepared::PreparedScene, Mesh) {
        let scene = testing::prepare(&testing::furnace_box(1.0, 0.5, 1.0));
        let mesh = uniform::mesh(
            &scene,
            UniformSettings {
                element_size: 1.0 / 3.0,
                patch_size: 1.0,
            },
        );
        (scene, mesh)
    }

    fn settings(res: u32) -> FormFactorSettings {
        FormFactorSettings {
            method: crate::enums::FormFactorMethod::Hemicube,
            shadow_rays: 1,
            adaptive_shadow_rays: false,
            shaft_culling: false,
            hemicube_resolution: res,
            seed: 0,
        }
    }

    /// The element whose centre is nearest `p`.
    fn element_at(mesh: &Mesh, p: Vec3) -> usize {
        (0..mesh.elements.len())
            .min_by(|&a, &b| {
                let da = (mesh.elements[a].center - p).length();
                let db = (mesh.elements[b].center - p).length();
                da.total_cmp(&db)
            })
            .unwrap()
    }

    #[test]
    fn closed_box_row_sums_to_one() {
        let (scene, mesh) = furnace();
        assert_eq!(mesh.elements.len(), 54);
        let engine = HemicubeEngine::new(&scene, &mesh, settings(128));
        let i = element_at(&mesh, Vec3::new(0.5, 0.5, 0.0));
        let mut row = vec![0.0; mesh.elements.len()];
        engine.element_row(ElementId(i as u32), &mut row);
        let sum: f64 = row.iter().map(|&f| f as f64).sum();
        eprintln!("box row sum {sum}");
        // Every pixel sees some element of the closed box and the delta factors sum to 1, so
        // only f32 rounding (~1e-6) and a handful of pixels lost on shared edges could differ;
        // allow ten pixels of the largest delta factor, 10·4/(π·128²) ≈ 7.8e-4.
        assert!(
            (sum - 1.0).abs() < 10.0 * 4.0 / (std::f64::consts::PI * 128.0 * 128.0),
            "{sum}"
        );
        // Its own face is invisible.
        for (j, e) in mesh.elements.iter().enumerate() {
            if e.surface == mesh.elements[i].surface {
                assert_eq!(row[j], 0.0);
            }
        }
    }

    #[test]
    fn closed_box_rows_are_reciprocal() {
        let (scene, mesh) = furnace();
        let res = 256;
        let engine = HemicubeEngine::new(&scene, &mesh, settings(res));
        // Pairs (c, σ(c)) under isometries σ of the cube that are involutions, so the point
        // factors at element centres are exactly reciprocal: the floor-ceiling mirror
        // z → 1 − z, and (x, y, z) → (1 − z, y, 1 − x) swapping the floor and the x = 1 wall.
        let t = 1.0 / 6.0;
        let mirror = |p: Vec3| Vec3::new(p.x, p.y, 1.0 - p.z);
        let swap = |p: Vec3| Vec3::new(1.0 - p.z, p.y, 1.0 - p.x);
        let pairs = [
            (Vec3::new(0.5, 0.5, 0.0), mirror(Vec3::new(0.5, 0.5, 0.0))),
            (Vec3::new(t, t, 0.0), mirror(Vec3::new(t, t, 0.0))),
            (Vec3::new(0.5, 0.5, 0.0), swap(Vec3::new(0.5, 0.5, 0.0))),
            (Vec3::new(t, 1.0 - t, 0.0), swap(Vec3::new(t, 1.0 - t, 0.0))),
        ];
        let n = mesh.elements.len();
        let (mut row_i, mut row_j) = (vec![0.0; n], vec![0.0; n]);
        for (a, b) in pairs {
            let (i, j) = (element_at(&mesh, a), element_at(&mesh, b));
            engine.element_row(ElementId(i as u32), &mut row_i);
            engine.element_row(ElementId(j as u32), &mut row_j);
            let (ai, aj) = (mesh.elements[i].area, mesh.elements[j].area);
            let (fij, fji) = (ai * row_i[j], aj * row_j[i]);
            let rel = (fij - fji).abs() / fij.max(fji);
            eprintln!("box reciprocity {a} ↔ {b}: {fij} vs {fji}, relative {rel:.2e}");
            // Each side's only error is aliasing: a pixel-centre-sampled edge is off by at most
            // half a pixel, so a projected n-pixel-wide square is off by ≤ 4·n/2 of its n² pixels
            // (2/n relative), both sides 4/n. The smallest projection here, a 1/3 m element
            // seen obliquely from ≈ 1.2 m, is still ≥ 16 pixels wide at res 256: 4/n ≤ 0.25.
            // (Measured: ≤ 4e-3; exactly 0 for the mirror pairs, whose pixel grids coincide.)
            assert!(rel < 0.25, "{rel}");
        }
    }

    #[test]
    fn column_is_deterministic_and_reciprocal() {
        // The column is the kernel's F(p → j) from the patch centre scaled by A_p / A_j.
        let (scene, mesh) = furnace();
        let engine = HemicubeEngine::new(&scene, &mesh, settings(64));
        let p = mesh.elements[element_at(&mesh, Vec3::new(0.5, 0.5, 0.0))].patch;
        let n = mesh.elements.len();
        let (mut c1, mut c2) = (vec![0.0; n], vec![0.0; n]);
        engine.element_to_patch_column(p, &mut c1);
        engine.element_to_patch_column(p, &mut c2);
        assert_eq!(c1, c2);
        let patch = &mesh.patches[p.0 as usize];
        let mut f = vec![0.0; n];
        engine.hemicube().form_factors(
            patch.center + patch.normal * engine.epsilon,
            patch.normal,
            &engine.polygons,
            &mut HemicubeScratch::default(),
            &mut f,
        );
        for (j, e) in mesh.elements.iter().enumerate() {
            if e.patch == p {
                assert_eq!(c1[j], 0.0);
            } else {
                // Same eye, same pixels, parallel or not: equal up to f32 rounding.
                let want = f[j] * patch.area / e.area;
                assert!((c1[j] - want).abs() <= 1e-6 * want, "{j}: {} vs {want}", c1[j]);
            }
        }
        // Σ_j A_j F(j → p) = A_p Σ_j F(p → j) = A_p in a closed box (row sums to 1 ± 1e-6).
        let power: f64 = c1.iter().zip(&mesh.elements).map(|(f, e)| (f * e.area) as f64).sum();
        assert!((power - patch.area as f64).abs() < 1e-5 * patch.area as f64, "{power}");
    }
}
