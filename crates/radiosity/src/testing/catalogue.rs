//! Closed-form form factors from the catalogue (Howell, "A Catalog of Radiation Heat Transfer
//! Configuration Factors"), used as independent references by tests and benchmarks.

use std::f64::consts::PI;

/// Differential area to a coaxial parallel disk of radius `r` at distance `h` (Howell B-13).
pub fn point_to_coaxial_disk(r: f64, h: f64) -> f64 {
    r * r / (r * r + h * h)
}

/// Between directly opposed parallel rectangles `a × b` a distance `c` apart (Howell C-11).
pub fn parallel_rectangles(a: f64, b: f64, c: f64) -> f64 {
    let (x, y) = (a / c, b / c);
    let (x2, y2) = (x * x, y * y);
    2.0 / (PI * x * y)
        * ((((1.0 + x2) * (1.0 + y2)) / (1.0 + x2 + y2)).sqrt().ln()
            + x * (1.0 + y2).sqrt() * (x / (1.0 + y2).sqrt()).atan()
            + y * (1.0 + x2).sqrt() * (y / (1.0 + x2).sqrt()).atan()
            - x * x.atan()
            - y * y.atan())
}

/// From a rectangle `width × common` to a perpendicular rectangle `height × common` sharing the
/// edge of length `common` (Howell C-14).
pub fn perpendicular_rectangles(width: f64, height: f64, common: f64) -> f64 {
    let (w, h) = (width / common, height / common);
    let (w2, h2) = (w * w, h * h);
    let s = (w2 + h2).sqrt();
    let log_term = (((1.0 + w2) * (1.0 + h2)) / (1.0 + w2 + h2)).ln()
        + w2 * ((w2 * (1.0 + w2 + h2)) / ((1.0 + w2) * (w2 + h2))).ln()
        + h2 * ((h2 * (1.0 + h2 + w2)) / ((1.0 + h2) * (h2 + w2))).ln();
    (w * (1.0 / w).atan() + h * (1.0 / h).atan() - s * (1.0 / s).atan() + 0.25 * log_term) / (PI * w)
}

/// Differential area to a parallel rectangle `a × b` at distance `c`, the area's normal passing
/// through a corner of the rectangle (Howell B-3).
pub fn point_to_parallel_rectangle_corner(a: f64, b: f64, c: f64) -> f64 {
    let (x, y) = (a / c, b / c);
    let (sx, sy) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * PI)
}

/// Differential area at the origin, facing a parallel plane at distance `c`, to the rectangle
/// [x0, x1] × [z0, z1] of that plane (coordinates relative to the foot of the normal), by signed
/// superposition of four corner rectangles of [`point_to_parallel_rectangle_corner`].
pub fn point_to_parallel_rectangle(x0: f64, x1: f64, z0: f64, z1: f64, c: f64) -> f64 {
    let g = |x: f64, z: f64| x.signum() * z.signum() * point_to_parallel_rectangle_corner(x.abs(), z.abs(), c);
    g(x1, z1) - g(x0, z1) - g(x1, z0) + g(x0, z0)
}
