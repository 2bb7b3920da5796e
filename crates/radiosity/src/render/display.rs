//! Displaying a radiosity solution directly (the lecture's "rendering after radiosity, step 1"):
//! primary rays against the mesh's elements, each hit shaded flat (its element's radiosity) or
//! Gouraud (vertex radiosities interpolated over the element; Gouraud 1971). A Lambertian
//! surface of radiosity B has radiance B/π.

use glam::Vec3;

use super::camera::CameraRays;
use super::filter::Filter;
use super::image::LinearImage;
use crate::color::Rgb;
use crate::enums::Shading;
use crate::geometry;
use crate::mesh::Mesh;
use crate::mesh::quadratic::QuadraticNodes;
use crate::prepared::Camera;
use crate::ray::{self, RayCaster, Triangle};
use crate::solve::Solution;

/// Display settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DisplaySettings {
    pub width: u32,
    pub height: u32,
    /// Samples per pixel along each axis (n² stratified samples per pixel).
    pub supersampling: u32,
    /// Samples per pixel along each axis on contrasty edges ([`super::pixels::edge_pixels`]: an
    /// emitter's outline); no more than `supersampling`: off.
    pub edge_supersampling: u32,
    pub shading: Shading,
    /// Pixel reconstruction filter of the stratified samples.
    pub filter: Filter,
}

/// The mesh triangulated for rays, with a value per element (usually the displayed radiosity,
/// W/m²) and its weighted average per vertex ([`Mesh::vertex_average`]) for Gouraud interpolation.
pub struct DisplayMesh<'a> {
    mesh: &'a Mesh,
    caster: Box<dyn RayCaster>,
    /// Element of each display triangle.
    triangle_element: Vec<u32>,
    element_values: Vec<Rgb>,
    vertex_values: Vec<Rgb>,
    /// Quadratic elements' nodes and their values, for [`Shading::Quadratic`].
    quadratic: Option<(QuadraticNodes, Vec<Rgb>)>,
}

/// A ray's closest element.
#[derive(Clone, Copy, Debug)]
pub struct ElementHit {
    pub element: usize,
    pub point: Vec3,
    pub t: f32,
    /// Whether the ray arrived at the element's front side.
    pub front: bool,
}

impl<'a> DisplayMesh<'a> {
    /// Builds the display structure for a solution on `mesh`: displayed radiosity per element.
    pub fn new(mesh: &'a Mesh, solution: &Solution, ambient: bool) -> Self {
        let values = (0..mesh.elements.len())
            .map(|e| solution.display_radiosity(mesh, e, ambient))
            .collect();
        Self::from_values(mesh, values)
    }

    /// Builds the structure for any per-element field (one value per element).
    pub fn from_values(mesh: &'a Mesh, element_values: Vec<Rgb>) -> Self {
        let mut triangles = Vec::with_capacity(mesh.elements.len() * 2);
        let mut triangle_element = Vec::with_capacity(mesh.elements.len() * 2);
        for (i, e) in mesh.elements.iter().enumerate() {
            let p = mesh.element_polygon(e);
            let c = p.as_slice();
            for k in 1..c.len() - 1 {
                triangles.push(Triangle {
                    a: c[0],
                    b: c[k],
                    c: c[k + 1],
                });
                triangle_element.push(i as u32);
            }
        }
        let caster = Box::new(ray::obvhs::ObvhsCaster::new(&triangles));
        let vertex_values = vertex_average(mesh, &element_values);
        DisplayMesh {
            mesh,
            caster,
            triangle_element,
            element_values,
            vertex_values,
            quadratic: None,
        }
    }

    /// Builds the structure with given Gouraud vertex values (e.g. gathered ones,
    /// [`crate::solve::vertex_gather`]) instead of the elements' average; one per mesh vertex.
    pub fn with_vertex_values(mesh: &'a Mesh, element_values: Vec<Rgb>, vertex_values: Vec<Rgb>) -> Self {
        assert_eq!(vertex_values.len(), mesh.vertices.len(), "one value per mesh vertex");
        DisplayMesh {
            vertex_values,
            ..Self::from_values(mesh, element_values)
        }
    }

    /// Builds the structure with quadratic elements: `node_values` has one value per node of
    /// `nodes` (vertex nodes first, which Gouraud shading then uses too).
    pub fn with_quadratic(
        mesh: &'a Mesh,
        element_values: Vec<Rgb>,
        nodes: QuadraticNodes,
        node_values: Vec<Rgb>,
    ) -> Self {
        assert_eq!(node_values.len(), nodes.len(), "one value per node");
        let vertex_values = node_values[..mesh.vertices.len()].to_vec();
        DisplayMesh {
            quadratic: Some((nodes, node_values)),
            ..Self::with_vertex_values(mesh, element_values, vertex_values)
        }
    }

    /// The mesh the field lives on.
    pub fn mesh(&self) -> &Mesh {
        self.mesh
    }

    /// Per-vertex values used by Gouraud shading.
    pub fn vertex_values(&self) -> &[Rgb] {
        &self.vertex_values
    }

    /// The closest element along a ray.
    pub fn hit(&self, origin: Vec3, direction: Vec3, t_max: f32) -> Option<ElementHit> {
        let hit = self.caster.closest_hit(origin, direction, t_max)?;
        let element = self.triangle_element[hit.triangle as usize] as usize;
        Some(ElementHit {
            element,
            point: origin + direction * hit.t,
            t: hit.t,
            front: self.mesh.elements[element].normal.dot(direction) < 0.0,
        })
    }

    /// The field's value at a hit, flat or Gouraud-interpolated.
    pub fn value(&self, hit: &ElementHit, shading: Shading) -> Rgb {
        match shading {
            Shading::Flat => self.element_values[hit.element],
            Shading::Gouraud => self.interpolate(hit.element, hit.point),
            Shading::Quadratic => match &self.quadratic {
                Some((nodes, values)) => nodes.interpolate(self.mesh, values, hit.element, hit.point),
                None => self.interpolate(hit.element, hit.point),
            },
        }
    }

    /// The value seen along a ray (zero on a surface's back), or `None` for a miss.
    pub fn radiosity_along(&self, origin: Vec3, direction: Vec3, shading: Shading) -> Option<Rgb> {
        let hit = self.hit(origin, direction, f32::INFINITY)?;
        Some(if hit.front {
            self.value(&hit, shading)
        } else {
            Rgb::ZERO
        })
    }

    /// A second per-element field on the same mesh, sharing this structure's BVH.
    pub fn field(&self, element_values: Vec<Rgb>) -> Field {
        Field {
            vertex_values: vertex_average(self.mesh, &element_values),
            element_values,
        }
    }

    /// A field's value at a hit, flat or Gouraud-interpolated.
    pub fn field_value(&self, field: &Field, hit: &ElementHit, shading: Shading) -> Rgb {
        match shading {
            Shading::Flat => field.element_values[hit.element],
            // A field has vertex values only: quadratic shading shows it by Gouraud.
            Shading::Gouraud | Shading::Quadratic => {
                self.interpolate_values(&field.vertex_values, hit.element, hit.point)
            }
        }
    }

    /// Gouraud interpolation of this structure's vertex values at a point of element `e`.
    pub fn interpolate(&self, e: usize, point: Vec3) -> Rgb {
        self.interpolate_values(&self.vertex_values, e, point)
    }

    /// Gouraud interpolation of `vertex_values` at a point of element `e`.
    pub fn interpolate_values(&self, vertex_values: &[Rgb], e: usize, point: Vec3) -> Rgb {
        if self.mesh.has_hanging(e) {
            return self.interpolate_outline(vertex_values, e, point);
        }
        let element = &self.mesh.elements[e];
        let ids = element.corner_ids();
        let value = |k: usize| vertex_values[ids[k].0 as usize];
        let poly = self.mesh.element_polygon(element);
        let c = poly.as_slice();
        match c.len() {
            3 => {
                let (u, v) = geometry::barycentric(c[0], c[1], c[2], point);
                value(0) * (1.0 - u - v) + value(1) * u + value(2) * v
            }
            _ => {
                let (u, v) = geometry::inverse_bilinear([c[0], c[1], c[2], c[3]], element.normal, point);
                (value(0) * (1.0 - u) + value(1) * u) * (1.0 - v) + (value(3) * (1.0 - u) + value(2) * u) * v
            }
        }
    }

    /// Interpolation over an element whose outline has hanging edge midpoints: a fan of
    /// triangles from the centre (valued at the corners' mean), so each edge interpolates
    /// piecewise linearly through its midpoint exactly as the finer neighbours do.
    fn interpolate_outline(&self, vertex_values: &[Rgb], e: usize, point: Vec3) -> Rgb {
        let outline = self.mesh.outline(e);
        let element = &self.mesh.elements[e];
        let corners = element.corner_ids();
        let centre_value = corners.iter().map(|v| vertex_values[v.0 as usize]).sum::<Rgb>() / corners.len() as f32;
        let centre = element.center;
        let mut best = (f32::MAX, Rgb::ZERO);
        for k in 0..outline.len() {
            let (a, b) = (outline[k], outline[(k + 1) % outline.len()]);
            let (pa, pb) = (self.mesh.vertices[a.0 as usize], self.mesh.vertices[b.0 as usize]);
            let (u, v) = geometry::barycentric(centre, pa, pb, point);
            let w = 1.0 - u - v;
            // The containing triangle has all weights ≥ 0; otherwise keep the least outside.
            let outside = (-u).max(-v).max(-w).max(0.0);
            if outside < best.0 {
                let value = centre_value * w + vertex_values[a.0 as usize] * u + vertex_values[b.0 as usize] * v;
                best = (outside, value);
                if outside == 0.0 {
                    break;
                }
            }
        }
        best.1
    }

    /// Renders one camera's image of radiance, W/(m²·sr).
    pub fn render(&self, camera: &Camera, settings: &DisplaySettings) -> LinearImage {
        let rays = CameraRays::new(camera, settings.width, settings.height);
        let (k, edge_k) = (settings.supersampling.max(1), settings.edge_supersampling);
        let value = |px: f32, py: f32| {
            let (o, d) = rays.ray(px, py);
            self.radiosity_along(o, d, settings.shading).unwrap_or(Rgb::ZERO) / std::f32::consts::PI
        };
        let dense = if edge_k > k {
            super::pixels::edge_pixels(settings.width, settings.height, |x, y| {
                value(x as f32 + 0.5, y as f32 + 0.5)
            })
        } else {
            Vec::new()
        };
        // Stratum centres, splatted through the filter like the ray-traced modes' samples; on
        // edges, the n-rooks lattice of Chiu, Shirley & Wang (1994): one sample in each of n²
        // strata and in each of the n² rows and columns, so that an edge along a pixel row or
        // column is resolved to 1/n² of a pixel, not 1/n.
        super::pixels::splat(settings.width, settings.height, &settings.filter, |x, y, emit| {
            let n = super::pixels::strata(&dense, settings.width, (x, y), k, edge_k);
            let rooks = n > k;
            let share = 1.0 / (n * n) as f32;
            for sy in 0..n {
                for sx in 0..n {
                    let (u, v) = if rooks {
                        (
                            (sx as f32 + (sy as f32 + 0.5) / n as f32) / n as f32,
                            (sy as f32 + (sx as f32 + 0.5) / n as f32) / n as f32,
                        )
                    } else {
                        ((sx as f32 + 0.5) / n as f32, (sy as f32 + 0.5) / n as f32)
                    };
                    let (px, py) = (x as f32 + u, y as f32 + v);
                    emit(px, py, value(px, py), share);
                }
            }
        })
        .image
    }
}

/// A per-element field and its per-vertex averages, for use with a [`DisplayMesh`].
#[derive(Clone, Debug)]
pub struct Field {
    pub element_values: Vec<Rgb>,
    pub vertex_values: Vec<Rgb>,
}

/// Per-vertex average of element values ([`Mesh::vertex_average`]).
pub fn vertex_average(mesh: &Mesh, element_values: &[Rgb]) -> Vec<Rgb> {
    mesh.vertex_average(element_values)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gouraud_is_continuous_across_shared_edges_and_exact_at_vertices() {
        let scene = crate::testing::prepare(&crate::testing::closed_room(0.5));
        let mesh = crate::testing::mesh(&scene, 0.1, 0.2);
        // Any per-element values: a smooth function plus noise, so vertices average unequal values.
        let values: Vec<Rgb> = mesh
            .elements
            .iter()
            .enumerate()
            .map(|(i, e)| Rgb::splat(e.center.x + 2.0 * e.center.y + (i % 7) as f32 * 0.1))
            .collect();
        let solution = Solution {
            radiosity: values.clone(),
            irradiance: values.clone(),
            direct_irradiance: values.clone(),
            light_power: Rgb::ZERO,
            unshot: vec![Rgb::ZERO; values.len()],
            ambient: Rgb::ZERO,
            stats: Default::default(),
        };
        let display = DisplayMesh::new(&mesh, &solution, false);
        for (ei, e) in mesh.elements.iter().enumerate() {
            let ids = e.corner_ids();
            for (k, v) in ids.iter().enumerate() {
                let p = mesh.vertices[v.0 as usize];
                let got = display.interpolate(ei, p);
                assert!((got - display.vertex_values()[v.0 as usize]).length() < 1e-4, "vertex");
                // The midpoint of each edge interpolates the two end values, whichever element
                // it is evaluated from: so neighbours agree along the whole shared edge.
                let w = ids[(k + 1) % ids.len()];
                let m = 0.5 * (p + mesh.vertices[w.0 as usize]);
                let expected = 0.5 * (display.vertex_values()[v.0 as usize] + display.vertex_values()[w.0 as usize]);
                let got = display.interpolate(ei, m);
                assert!(
                    (got - expected).length() < 1e-3,
                    "edge midpoint {ei} k={k} {got} {expected} corners {:?}",
                    mesh.element_polygon(e).as_slice()
                );
            }
        }
    }

    #[test]
    fn images_of_bounce_contributions_sum_to_the_image_of_their_sum() {
        // Display is linear in the element values (flat and Gouraud), so bounce images can be
        // shown separately and still add up to the bounce-limited solution's image.
        let scene = crate::testing::prepare(&crate::testing::closed_room(0.5));
        let mesh = crate::testing::mesh(&scene, 0.1, 0.2);
        let a: Vec<Rgb> = mesh.elements.iter().map(|e| Rgb::splat(e.center.x + 0.1)).collect();
        let b: Vec<Rgb> = mesh
            .elements
            .iter()
            .map(|e| Rgb::new(e.center.y, 0.3, e.center.z))
            .collect();
        let sum: Vec<Rgb> = a.iter().zip(&b).map(|(x, y)| *x + *y).collect();
        let camera = crate::prepared::Camera {
            name: "c".into(),
            position: Vec3::new(0.5, 0.5, 0.05),
            look_at: Vec3::new(0.5, 0.3, 1.0),
            up: Vec3::Y,
            fov_deg: 80.0,
        };
        for shading in [Shading::Flat, Shading::Gouraud] {
            let settings = DisplaySettings {
                width: 24,
                height: 24,
                supersampling: 2,
                // Linearity holds for one sample set; edge sampling picks samples by value.
                edge_supersampling: 0,
                shading,
                filter: Filter::default(),
            };
            let ia = DisplayMesh::from_values(&mesh, a.clone()).render(&camera, &settings);
            let ib = DisplayMesh::from_values(&mesh, b.clone()).render(&camera, &settings);
            let is = DisplayMesh::from_values(&mesh, sum.clone()).render(&camera, &settings);
            for ((x, y), s) in ia.pixels.iter().zip(&ib.pixels).zip(&is.pixels) {
                assert!((*x + *y - *s).abs().max_element() < 1e-5, "{shading:?}");
            }
        }
    }

    #[test]
    fn edge_supersampling_brings_a_bright_outline_to_dense_sampling() {
        // One element a hundred times brighter than the rest (an emitter's outline): 2 × 2 ray
        // centres quantise its coverage of an edge pixel to quarters; 8 × 8 where the first
        // pixels on the outline should come close to 64 × 64 everywhere (the brute-force twin).
        let scene = crate::testing::prepare(&crate::testing::closed_room(0.5));
        let mesh = crate::testing::mesh(&scene, 0.1, 0.2);
        // A floor element clear of the block, seen from above.
        let middle = Vec3::new(0.75, 0.0, 0.75);
        let bright = (0..mesh.elements.len())
            .filter(|&i| mesh.elements[i].normal.y > 0.9)
            .min_by(|&a, &b| {
                let d = |i: usize| (mesh.elements[i].center - middle).length_squared();
                d(a).total_cmp(&d(b))
            })
            .expect("a floor");
        let values: Vec<Rgb> = (0..mesh.elements.len())
            .map(|i| Rgb::splat(if i == bright { 100.0 } else { 1.0 }))
            .collect();
        let display = DisplayMesh::from_values(&mesh, values);
        let e = &mesh.elements[bright];
        // Looking down, turned and off-centre, so that no edge follows a pixel row or column.
        let shift = Vec3::new(0.013, 0.0, 0.021);
        let camera = Camera {
            name: "c".into(),
            position: e.center + shift + Vec3::Y * 0.6,
            look_at: e.center + shift,
            up: Vec3::new(0.3, 0.0, 1.0).normalize(),
            fov_deg: 40.0,
        };
        let render = |supersampling, edge_supersampling| {
            display.render(
                &camera,
                &DisplaySettings {
                    width: 48,
                    height: 48,
                    supersampling,
                    edge_supersampling,
                    shading: Shading::Flat,
                    filter: Filter::default(),
                },
            )
        };
        let reference = render(64, 0);
        let rmse = |image: &crate::render::LinearImage| {
            let se: f32 = image
                .pixels
                .iter()
                .zip(&reference.pixels)
                .map(|(a, b)| (*a - *b).x.powi(2))
                .sum();
            (se / image.pixels.len() as f32).sqrt()
        };
        let (plain, adaptive) = (rmse(&render(2, 0)), rmse(&render(2, 8)));
        eprintln!("RMSE against 64 × 64: 2 × 2 {plain:.4}, 2 × 2 then 8 × 8 at edges {adaptive:.4}");
        // About 40 of the 2304 pixels lie on the outline, each off by up to a quarter of the
        // contrast (100/π − 1/π) with 2 × 2 rays: RMSE of order 0.5.
        assert!(plain > 0.1, "the outline must be in view: {plain}");
        // 8 × 8 n-rooks resolve an edge to about 1/64 of a pixel where 2 × 2 centres err by
        // up to a quarter; what is left is the 64 × 64 reference's own error and the outline's
        // corners (about a tenth of the plain error here).
        assert!(adaptive < 0.3 * plain, "{adaptive} vs {plain}");
    }
}
