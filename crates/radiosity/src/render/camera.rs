//! Primary rays of a pinhole camera.

use glam::Vec3;

use crate::prepared::Camera;

/// Ray generator for one camera and image size.
#[derive(Clone, Copy, Debug)]
pub struct CameraRays {
    origin: Vec3,
    forward: Vec3,
    right: Vec3,
    up: Vec3,
    /// tan(fov/2), for the vertical half-extent of the image plane at distance 1.
    tan_half: f32,
    width: u32,
    height: u32,
}

impl CameraRays {
    pub fn new(camera: &Camera, width: u32, height: u32) -> Self {
        let forward = (camera.look_at - camera.position).normalize();
        let right = forward.cross(camera.up).normalize();
        CameraRays {
            origin: camera.position,
            forward,
            right,
            up: right.cross(forward),
            tan_half: (camera.fov_deg.to_radians() * 0.5).tan(),
            width,
            height,
        }
    }

    /// The image position (pixels) a world point projects to, if it is in front of the camera:
    /// the inverse of [`CameraRays::ray`].
    pub fn project(&self, p: Vec3) -> Option<(f32, f32)> {
        let d = p - self.origin;
        let z = d.dot(self.forward);
        if z <= 1e-9 {
            return None;
        }
        let aspect = self.width as f32 / self.height as f32;
        let sx = d.dot(self.right) / z / (aspect * self.tan_half);
        let sy = d.dot(self.up) / z / self.tan_half;
        Some((
            0.5 * (sx + 1.0) * self.width as f32,
            0.5 * (1.0 - sy) * self.height as f32,
        ))
    }

    /// The camera's position.
    pub fn origin(&self) -> Vec3 {
        self.origin
    }

    /// The ray through image position (x, y) in pixels, (0, 0) the top-left corner.
    pub fn ray(&self, x: f32, y: f32) -> (Vec3, Vec3) {
        let aspect = self.width as f32 / self.height as f32;
        let sx = (2.0 * x / self.width as f32 - 1.0) * aspect * self.tan_half;
        let sy = (1.0 - 2.0 * y / self.height as f32) * self.tan_half;
        (self.origin, (self.forward + self.right * sx + self.up * sy).normalize())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_at_the_target_and_corners_span_the_fov() {
        let cam = Camera {
            name: "c".into(),
            position: Vec3::ZERO,
            look_at: Vec3::new(0.0, 0.0, 5.0),
            up: Vec3::Y,
            fov_deg: 60.0,
        };
        let rays = CameraRays::new(&cam, 200, 100);
        let (_, d) = rays.ray(100.0, 50.0);
        assert!((d - Vec3::Z).length() < 1e-6);
        let (_, top) = rays.ray(100.0, 0.0);
        assert!((top.angle_between(Vec3::Z).to_degrees() - 30.0).abs() < 1e-3);
        assert!(top.y > 0.0, "row 0 is the top of the image");
        // Right-handed: looking down +z with +y up, +x is on the left of the image.
        let (_, left) = rays.ray(0.0, 50.0);
        assert!(left.x > 0.0);
        // Projection inverts the ray through a pixel.
        let (o, d) = rays.ray(37.5, 81.25);
        let (x, y) = rays.project(o + d * 3.7).unwrap();
        assert!((x - 37.5).abs() < 1e-3 && (y - 81.25).abs() < 1e-3, "{x} {y}");
        assert!(rays.project(Vec3::new(0.0, 0.0, -1.0)).is_none());
    }
}
