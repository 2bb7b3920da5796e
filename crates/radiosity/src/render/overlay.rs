//! `--show-mesh`: element edges drawn over any image, where the camera sees them.

use super::camera::CameraRays;
use super::display::DisplayMesh;
use super::image::LinearImage;
use crate::prepared::Camera;

/// Darkens the pixels on visible element edges (the displayed outlines, hanging midpoints
/// included) to `1 − opacity` of their value.
pub fn draw_mesh(image: &mut LinearImage, display: &DisplayMesh, camera: &Camera, opacity: f32) {
    let rays = CameraRays::new(camera, image.width, image.height);
    let mesh = display.mesh();
    let eye = rays.origin();
    let keep = (1.0 - opacity).clamp(0.0, 1.0);
    let mut marked = vec![false; image.pixels.len()];
    for e in 0..mesh.elements.len() {
        let outline = mesh.outline(e);
        let normal = mesh.elements[e].normal;
        // Seen from behind, a one-sided element shows nothing of its own.
        if normal.dot(mesh.elements[e].center - eye) >= 0.0 {
            continue;
        }
        for k in 0..outline.len() {
            let a = mesh.vertices[outline[k].0 as usize];
            let b = mesh.vertices[outline[(k + 1) % outline.len()].0 as usize];
            let (Some(pa), Some(pb)) = (rays.project(a), rays.project(b)) else {
                continue;
            };
            let pixels = ((pa.0 - pb.0).hypot(pa.1 - pb.1) * 2.0).ceil().clamp(1.0, 4096.0) as usize;
            for s in 0..=pixels {
                let p = a.lerp(b, s as f32 / pixels as f32);
                let Some((x, y)) = rays.project(p) else { continue };
                if x < 0.0 || y < 0.0 || x >= image.width as f32 || y >= image.height as f32 {
                    continue;
                }
                let to = p - eye;
                let dist = to.length();
                // Visible if nothing lies in front of the edge point (within a relative margin
                // for the neighbouring element that shares the edge).
                let visible = display
                    .hit(eye, to / dist, dist * (1.0 + 1e-4))
                    .is_none_or(|h| h.t >= dist * (1.0 - 1e-3));
                if visible {
                    marked[y as usize * image.width as usize + x as usize] = true;
                }
            }
        }
    }
    for (p, m) in image.pixels.iter_mut().zip(&marked) {
        if *m {
            *p *= keep;
        }
    }
}
