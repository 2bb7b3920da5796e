//! The WebSocket protocol: JSON commands from the page (validated by serde, unknown fields
//! refused), JSON status messages back, and binary frames for bulk data (little-endian, a
//! 4-byte tag first): `MESH` once per mesh, `RAD0` per update, `GRP0` per light group, `IMG0`
//! per rendered image. `web/app.js` decodes them.

use radiosity::color::luminance;
use radiosity::mesh::Mesh;
use radiosity::{Meshing, RenderMode, Rgb, Solution, Solver, ToneMap};
use serde::{Deserialize, Serialize};

/// Largest message the page may send, bytes: commands are small.
pub const MAX_MESSAGE_BYTES: usize = 16 * 1024;

/// A command from the page.
#[derive(Debug, Deserialize, PartialEq)]
#[serde(tag = "cmd", rename_all = "snake_case", deny_unknown_fields)]
pub enum Command {
    // Struct variants, so that unknown fields are refused (serde lets them through unit ones).
    Pause {},
    Resume {},
    /// One step (a shot) while paused.
    Step {},
    /// The page has shown the last update frame: the next may come (flow control, so that a
    /// slow page gets fewer, always the latest, updates instead of a backlog).
    Ack {},
    /// At most this many steps a second (to watch the shots one by one); `None`: flat out.
    Pace {
        shots_per_second: Option<f32>,
    },
    /// Mesh and solve again with other settings (those left out stay).
    Restart {
        solver: Option<Solver>,
        meshing: Option<Meshing>,
        element_size: Option<f32>,
    },
    /// Ray-trace the page's camera; answered by an `IMG0` frame with the same `id`.
    Render {
        id: u32,
        mode: RenderMode,
        camera: CameraMsg,
        width: u32,
        height: u32,
        /// Stops (radiance × 2^EV); `None`: auto.
        exposure: Option<f32>,
        tonemap: Option<ToneMap>,
    },
    /// The server's own B, H, area and reflectance of an element (a `element` message).
    Element {
        id: u32,
    },
    /// Change a material's diffuse reflectance; the solve goes on from the current solution
    /// (answered by an `edited` message and a `RHO0` frame, or an error).
    Reflectance {
        material: String,
        reflectance: [f32; 3],
    },
}

/// A camera as the page and the scene give it (vertical field of view in degrees).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraMsg {
    pub name: String,
    pub position: [f32; 3],
    pub look_at: [f32; 3],
    pub up: [f32; 3],
    pub fov_deg: f32,
}

impl CameraMsg {
    pub fn from_camera(c: &radiosity::Camera) -> Self {
        CameraMsg {
            name: c.name.clone(),
            position: c.position.to_array(),
            look_at: c.look_at.to_array(),
            up: c.up.to_array(),
            fov_deg: c.fov_deg,
        }
    }

    /// The library's camera, or why this one is not one.
    pub fn to_camera(&self) -> Result<radiosity::Camera, String> {
        let finite = |v: &[f32; 3]| v.iter().all(|x| x.is_finite());
        if !(finite(&self.position) && finite(&self.look_at) && finite(&self.up)) {
            return Err("camera coordinates must be finite".into());
        }
        if !(self.fov_deg > 0.5 && self.fov_deg < 179.0) {
            return Err("camera fov_deg must be between 0.5 and 179".into());
        }
        let (p, l, u) = (
            glam::Vec3::from(self.position),
            glam::Vec3::from(self.look_at),
            glam::Vec3::from(self.up),
        );
        let forward: glam::Vec3 = l - p;
        if forward.length() < 1e-6 || forward.cross(u).length() < 1e-6 * forward.length() {
            return Err("camera look_at must differ from position and not lie along up".into());
        }
        Ok(radiosity::Camera {
            name: self.name.chars().take(64).collect(),
            position: p,
            look_at: l,
            up: u,
            fov_deg: self.fov_deg,
        })
    }
}

/// Reads a text message from the page.
pub fn parse_command(text: &str) -> Result<Command, String> {
    if text.len() > MAX_MESSAGE_BYTES {
        return Err(format!("message of {} bytes exceeds {MAX_MESSAGE_BYTES}", text.len()));
    }
    serde_json::from_str(text).map_err(|e| format!("invalid command: {e}"))
}

/// The triangles the page draws: each element fanned from its first outline vertex, with the
/// element each triangle belongs to, and the element edges for the wireframe.
pub fn mesh_frame(mesh: &Mesh) -> Vec<u8> {
    let mut tris: Vec<u32> = Vec::new();
    let mut tri_element: Vec<u32> = Vec::new();
    let mut edges: Vec<u32> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for e in 0..mesh.elements.len() {
        let outline = mesh.outline(e);
        for k in 1..outline.len().saturating_sub(1) {
            tris.extend([outline[0].0, outline[k].0, outline[k + 1].0]);
            tri_element.push(e as u32);
        }
        for k in 0..outline.len() {
            let (a, b) = (outline[k].0, outline[(k + 1) % outline.len()].0);
            // Each shared edge once.
            if seen.insert((a.min(b), a.max(b))) {
                edges.extend([a, b]);
            }
        }
    }
    let rho: Vec<Rgb> = mesh.elements.iter().map(|e| e.reflectance).collect();
    let rho_vertex = mesh.vertex_average(&rho);
    let mut out = Frame::new(b"MESH");
    out.u32(mesh.vertices.len() as u32);
    out.u32(tri_element.len() as u32);
    out.u32(mesh.elements.len() as u32);
    out.u32((edges.len() / 2) as u32);
    for v in &mesh.vertices {
        out.f32s(&v.to_array());
    }
    tris.iter().for_each(|&i| out.u32(i));
    tri_element.iter().for_each(|&i| out.u32(i));
    rho_vertex.iter().for_each(|c| out.f32s(&c.to_array()));
    mesh.elements.iter().for_each(|e| out.f32(e.area));
    rho.iter().for_each(|c| out.f32s(&c.to_array()));
    edges.iter().for_each(|&i| out.u32(i));
    out.0
}

/// The reflectances after an edit: vertex-averaged ρ and ρ per element, as in `MESH`.
pub fn reflectance_frame(mesh: &Mesh) -> Vec<u8> {
    let rho: Vec<Rgb> = mesh.elements.iter().map(|e| e.reflectance).collect();
    let rho_vertex = mesh.vertex_average(&rho);
    let mut out = Frame::with_capacity(b"RHO0", 12 + 12 * (rho.len() + rho_vertex.len()));
    out.u32(mesh.vertices.len() as u32);
    out.u32(mesh.elements.len() as u32);
    rho_vertex.iter().for_each(|c| out.f32s(&c.to_array()));
    rho.iter().for_each(|c| out.f32s(&c.to_array()));
    out.0
}

/// A solution's values for the page: the vertex average of B (no ambient), B per element, the
/// ambient term, and irradiance H per element in the display unit (W/m², or lux).
pub fn solution_frame(tag: &[u8; 4], index: u32, mesh: &Mesh, solution: &Solution, photometric: bool) -> Vec<u8> {
    let nv = mesh.vertices.len();
    let ne = mesh.elements.len();
    let vertex_b = mesh.vertex_average(&solution.radiosity);
    let mut out = Frame::with_capacity(tag, 24 + nv * 12 + ne * 16);
    out.u32(index);
    out.u32(nv as u32);
    out.u32(ne as u32);
    out.f32s(&solution.ambient.to_array());
    vertex_b.iter().for_each(|c| out.f32s(&c.to_array()));
    solution.radiosity.iter().for_each(|c| out.f32s(&c.to_array()));
    solution
        .irradiance
        .iter()
        .for_each(|h| out.f32(irradiance_in_units(*h, photometric)));
    out.0
}

/// Irradiance as the page shows it: luminance of H in W/m², or illuminance in lux.
pub fn irradiance_in_units(h: Rgb, photometric: bool) -> f32 {
    if photometric {
        radiosity::photometry::luminous(h)
    } else {
        luminance(h)
    }
}

/// An `IMG0` frame: the request id and the PNG bytes.
pub fn image_frame(id: u32, png: &[u8]) -> Vec<u8> {
    let mut out = Frame::with_capacity(b"IMG0", 8 + png.len());
    out.u32(id);
    out.0.extend_from_slice(png);
    out.0
}

/// A little-endian byte buffer behind a tag.
struct Frame(Vec<u8>);

impl Frame {
    fn new(tag: &[u8; 4]) -> Self {
        Frame(tag.to_vec())
    }
    fn with_capacity(tag: &[u8; 4], n: usize) -> Self {
        let mut v = Vec::with_capacity(n);
        v.extend_from_slice(tag);
        Frame(v)
    }
    fn u32(&mut self, x: u32) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn f32(&mut self, x: f32) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn f32s(&mut self, xs: &[f32]) {
        xs.iter().for_each(|&x| self.f32(x));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_parse_and_unknown_fields_are_refused() {
        assert_eq!(parse_command(r#"{"cmd":"pause"}"#), Ok(Command::Pause {}));
        assert!(parse_command(r#"{"cmd":"pause","x":1}"#).is_err());
        assert!(parse_command(r#"{"cmd":"restart","solver":"nonsense"}"#).is_err());
        assert!(parse_command(r#"{"cmd":"rm -rf"}"#).is_err());
        assert!(parse_command("not json").is_err());
        let big = format!(r#"{{"cmd":"pause","pad":"{}"}}"#, "x".repeat(MAX_MESSAGE_BYTES));
        assert!(parse_command(&big).unwrap_err().contains("exceeds"));
        assert_eq!(
            parse_command(r#"{"cmd":"reflectance","material":"red","reflectance":[0.5,0.1,0.1]}"#),
            Ok(Command::Reflectance {
                material: "red".into(),
                reflectance: [0.5, 0.1, 0.1]
            })
        );
        assert!(parse_command(r#"{"cmd":"reflectance","material":"red","reflectance":[0.5,0.1]}"#).is_err());
        assert!(parse_command(r#"{"cmd":"reflectance","material":"red","reflectance":"white"}"#).is_err());
        assert_eq!(
            parse_command(r#"{"cmd":"restart","element_size":0.1}"#),
            Ok(Command::Restart {
                solver: None,
                meshing: None,
                element_size: Some(0.1)
            })
        );
    }

    #[test]
    fn degenerate_cameras_are_refused() {
        let mut c = CameraMsg {
            name: "c".into(),
            position: [0.0, 0.0, 0.0],
            look_at: [0.0, 0.0, -1.0],
            up: [0.0, 1.0, 0.0],
            fov_deg: 40.0,
        };
        assert!(c.to_camera().is_ok());
        c.look_at = [0.0, 1.0, 0.0];
        assert!(c.to_camera().is_err(), "looking along up");
        c.look_at = [0.0, 0.0, -1.0];
        c.position[0] = f32::NAN;
        assert!(c.to_camera().is_err(), "NaN position");
    }
}
