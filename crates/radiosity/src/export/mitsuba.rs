//! Writing a prepared scene as a Mitsuba 3 scene (Jakob et al. 2022, "Mitsuba 3 renderer",
//! <https://mitsuba-renderer.org>): `scene.xml` with `<scene version="3.0.0">`, and one binary
//! little-endian PLY per material beside it (`scene-<k>-<material>.ply`: world-space triangles,
//! each surface fanned from its first corner, anticlockwise about its normal, so Mitsuba's
//! geometric normal is the surface's front).
//!
//! What maps to what:
//!
//! - **Diffuse reflectance ρ** → `diffuse` with `reflectance` ρ (both one-sided, as the path
//!   tracer's surfaces are).
//! - **Mirror colour** and **dielectric transmittance** (with `ior`) → `conductor` with
//!   `material="none"` and `specular_reflectance`, and `dielectric` (`int_ior`, `ext_ior` 1,
//!   `specular_reflectance` = `specular_transmittance` = the transmittance). A material with
//!   several of them becomes nested `blendbsdf`s whose weights are the path tracer's lobe
//!   probabilities (each lobe's largest channel over their sum) with each lobe's colour divided by
//!   its weight, so the sum ρ/π + mirror + dielectric is the same BSDF. The Phong highlight has
//!   no Mitsuba 3 equivalent and is left out (the only approximation for materials).
//! - **Emission**: E is radiant exitance (W/m²) of a Lambertian emitter, so the `area` emitter's
//!   `radiance` is E/π, W/(m²·sr).
//! - **Point lights** → `point` with `intensity` I (W/sr, = Φ/4π). **Spot lights** → `spot` with
//!   the same on-axis intensity and `cutoff_angle` = the edge (acos of `cos_cone`). Mitsuba falls
//!   off linearly in the angle from `beam_width` to the edge, the project smoothly in cos θ from
//!   `cos_falloff` ([`crate::photometry::SpotCone::profile`]); `beam_width` is widened from the
//!   project's full-intensity angle until the power is the same ([`matched_beam_width`]), so only
//!   the ramp's shape differs.
//! - **Cameras** → one `perspective` sensor each (in scene order; Mitsuba renders the first
//!   unless told otherwise), vertical `fov` with `fov_axis="y"`, a `lookat` transform, an
//!   `hdrfilm` of the requested size with the pixel filter of [`mitsuba_rfilter`], and an
//!   `independent` sampler of the requested samples per pixel.
//! - An `integrator` `path` with `max_depth` −1 (unbounded, Russian roulette), the estimator the
//!   project's path tracer uses.
//!
//! Values of a photometric scene (lm, cd, lux) are written as they are in the prepared scene,
//! so Mitsuba's images are then in the same photometric units as the project's.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use glam::Vec3;
use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};

use super::ExportError;
use crate::color::Rgb;
use crate::enums::PixelFilter;
use crate::prepared::{Camera, Material, PointLight, PreparedScene};
use crate::render::filter::Filter;

/// What the exported sensors render.
#[derive(Clone, Debug, PartialEq)]
pub struct MitsubaSettings {
    /// Film size, pixels.
    pub width: u32,
    pub height: u32,
    /// Samples per pixel of the `independent` sampler.
    pub spp: u32,
    /// The project's pixel filter, mapped by [`mitsuba_rfilter`].
    pub filter: Filter,
}

impl Default for MitsubaSettings {
    fn default() -> Self {
        MitsubaSettings {
            width: 512,
            height: 512,
            spp: 256,
            filter: Filter::default(),
        }
    }
}

/// Mitsuba 3's `rfilter` for a project pixel filter: the plugin of the same name with its
/// parameters (`tent`: `radius`; `gaussian`: `stddev`; `mitchell`: `B`, `C`), and whether it is
/// the same filter. Mitsuba fixes some supports (box 0.5 px, Gaussian 4·stddev, Mitchell 2 px),
/// so a project filter with another radius maps to the nearest plugin, not an equal one.
pub fn mitsuba_rfilter(filter: &Filter) -> (&'static str, Vec<(&'static str, f32)>, bool) {
    let near = |a: f32, b: f32| (a - b).abs() <= 1e-4 * b;
    match filter.kind {
        PixelFilter::Box => ("box", vec![], near(filter.radius, 0.5)),
        PixelFilter::Tent => ("tent", vec![("radius", filter.radius)], true),
        PixelFilter::Gaussian => (
            "gaussian",
            vec![("stddev", filter.stddev)],
            near(filter.radius, 4.0 * filter.stddev),
        ),
        PixelFilter::Mitchell => (
            "mitchell",
            vec![("B", filter.b), ("C", filter.c)],
            near(filter.radius, 2.0),
        ),
    }
}

/// ∫ profile dω / 2π of Mitsuba's spot (full intensity to `beam`, then (c − θ)/(c − b) down to
/// zero at `cutoff`, radians, 0 ≤ beam ≤ cutoff ≤ π): (1 − cos b) + [(c − b) cos b − (sin c −
/// sin b)]/(c − b), the ring integrated by parts.
pub fn mitsuba_spot_power(beam: f64, cutoff: f64) -> f64 {
    let (b, c) = (beam, cutoff);
    let ring = if c - b > 1e-9 {
        ((c - b) * b.cos() - (c.sin() - b.sin())) / (c - b)
    } else {
        0.0
    };
    (1.0 - b.cos()) + ring
}

/// The same for the project's spot (smoothstep in cos θ between the same angles):
/// (1 − cos b) + (cos b − cos c)/2, as [`crate::photometry::SpotCone::solid_angle`] / 2π.
pub fn project_spot_power(beam: f64, cutoff: f64) -> f64 {
    (1.0 - beam.cos()) + 0.5 * (beam.cos() - cutoff.cos())
}

/// Mitsuba's `beam_width` (radians) that gives a spot with the project's edge `cutoff` and
/// full-intensity angle `beam` the same power: Mitsuba's linear-in-angle ramp from the same
/// beam carries less ([`mitsuba_spot_power`] < [`project_spot_power`]), so the beam widens
/// until they agree (bisection; the power grows with the beam). Same on-axis intensity, same
/// edge, same power; only the shape of the ramp differs.
pub fn matched_beam_width(beam: f64, cutoff: f64) -> f64 {
    let target = project_spot_power(beam, cutoff);
    let (mut lo, mut hi) = (beam.min(cutoff), cutoff);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if mitsuba_spot_power(mid, cutoff) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The mesh files of an export: (file name beside the XML, material index, PLY bytes).
pub type MeshFiles = Vec<(String, usize, Vec<u8>)>;

/// The XML text and the PLY files of a scene, the XML naming the PLYs by `stem-<k>-<name>.ply`.
pub fn to_mitsuba(scene: &PreparedScene, stem: &str, settings: &MitsubaSettings) -> (String, MeshFiles) {
    let meshes = mesh_files(scene, stem);
    let xml = scene_xml(scene, &meshes, settings);
    (xml, meshes)
}

/// Writes `path` (.xml) and its PLY files beside it, each atomically; the PLYs first, so a new
/// XML never names a mesh that failed to write.
pub fn write(path: &Path, scene: &PreparedScene, settings: &MitsubaSettings) -> Result<Vec<PathBuf>, ExportError> {
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("scene");
    let (xml, meshes) = to_mitsuba(scene, stem, settings);
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut written = Vec::new();
    for (name, _, bytes) in &meshes {
        let p = dir.join(name);
        crate::output::write_bytes_atomically(&p, bytes).map_err(|source| ExportError::Io {
            file: p.clone(),
            source,
        })?;
        written.push(p);
    }
    crate::output::write_bytes_atomically(path, xml.as_bytes()).map_err(|source| ExportError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    written.push(path.to_path_buf());
    Ok(written)
}

// --- Meshes ------------------------------------------------------------------------------------

/// A name usable in a file name and an XML id: ASCII letters, digits, `-` and `_`.
fn safe_name(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() { "material".into() } else { s }
}

/// One PLY per material that some surface uses, in material order.
fn mesh_files(scene: &PreparedScene, stem: &str) -> MeshFiles {
    let mut out = Vec::new();
    for (k, m) in scene.materials.iter().enumerate() {
        let surfaces: Vec<&Vec<Vec3>> = scene
            .surfaces
            .iter()
            .filter(|s| s.material.0 as usize == k)
            .map(|s| &s.vertices)
            .collect();
        if surfaces.is_empty() {
            continue;
        }
        let name = format!("{}-{k}-{}.ply", safe_name(stem), safe_name(&m.name));
        out.push((name, k, ply_bytes(&surfaces, &m.name)));
    }
    out
}

/// Binary little-endian PLY: float x, y, z per vertex; triangles as `list uchar uint`, each
/// polygon fanned (0, 1, 2), (0, 2, 3), … in its own (anticlockwise) order.
pub fn ply_bytes(polygons: &[&Vec<Vec3>], material: &str) -> Vec<u8> {
    let vertices: usize = polygons.iter().map(|p| p.len()).sum();
    let faces: usize = polygons.iter().map(|p| p.len().saturating_sub(2)).sum();
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment radiosity {} Mitsuba export, material {}\n\
         element vertex {vertices}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {faces}\nproperty list uchar uint vertex_indices\nend_header\n",
        env!("CARGO_PKG_VERSION"),
        super::ply::comment(material),
    )
    .into_bytes();
    for p in polygons {
        for v in p.iter() {
            for c in v.to_array() {
                out.extend_from_slice(&c.to_le_bytes());
            }
        }
    }
    let mut first = 0u32;
    for p in polygons {
        for k in 1..p.len().saturating_sub(1) {
            out.push(3);
            for i in [first, first + k as u32, first + k as u32 + 1] {
                out.extend_from_slice(&i.to_le_bytes());
            }
        }
        first += p.len() as u32;
    }
    out
}

// --- XML ---------------------------------------------------------------------------------------

/// An XML element under construction: name, attributes, children.
struct Node {
    name: &'static str,
    attributes: Vec<(&'static str, String)>,
    children: Vec<Node>,
}

impl Node {
    fn new(name: &'static str) -> Self {
        Node {
            name,
            attributes: Vec::new(),
            children: Vec::new(),
        }
    }

    fn attr(mut self, key: &'static str, value: impl Into<String>) -> Self {
        self.attributes.push((key, value.into()));
        self
    }

    fn child(mut self, node: Node) -> Self {
        self.children.push(node);
        self
    }

    /// `<TAG name="NAME" value="VALUE"/>`.
    fn value(tag: &'static str, name: &str, value: impl Into<String>) -> Self {
        Node::new(tag).attr("name", name).attr("value", value)
    }

    fn write(&self, w: &mut Writer<Vec<u8>>) -> std::io::Result<()> {
        let start = BytesStart::new(self.name).with_attributes(self.attributes.iter().map(|(k, v)| (*k, v.as_str())));
        if self.children.is_empty() {
            return w.write_event(Event::Empty(start));
        }
        w.write_event(Event::Start(start))?;
        for c in &self.children {
            c.write(w)?;
        }
        w.write_event(Event::End(BytesEnd::new(self.name)))
    }
}

fn rgb(name: &str, c: Rgb) -> Node {
    Node::value("rgb", name, format!("{}, {}, {}", c.x, c.y, c.z))
}

fn float(name: &str, x: f32) -> Node {
    Node::value("float", name, x.to_string())
}

fn lookat(origin: Vec3, target: Vec3, up: Vec3) -> Node {
    let v = |p: Vec3| format!("{}, {}, {}", p.x, p.y, p.z);
    Node::new("transform").attr("name", "to_world").child(
        Node::new("lookat")
            .attr("origin", v(origin))
            .attr("target", v(target))
            .attr("up", v(up)),
    )
}

/// The BSDF of a material: one lobe, or nested `blendbsdf`s (see the module docs).
fn bsdf(m: &Material) -> Node {
    let diffuse = |c: Rgb| Node::new("bsdf").attr("type", "diffuse").child(rgb("reflectance", c));
    let mirror = |c: Rgb| {
        Node::new("bsdf")
            .attr("type", "conductor")
            .child(Node::value("string", "material", "none"))
            .child(rgb("specular_reflectance", c))
    };
    let glass = |c: Rgb| {
        Node::new("bsdf")
            .attr("type", "dielectric")
            .child(float("int_ior", m.ior))
            .child(float("ext_ior", 1.0))
            .child(rgb("specular_reflectance", c))
            .child(rgb("specular_transmittance", c))
    };
    type Lobe<'a> = (f32, Rgb, &'a dyn Fn(Rgb) -> Node);
    let mut lobes: Vec<Lobe> = Vec::new();
    for (colour, make) in [
        (m.reflectance, &diffuse as &dyn Fn(Rgb) -> Node),
        (m.mirror, &mirror),
        (m.transmission, &glass),
    ] {
        let w = colour.max_element().max(0.0);
        if w > 0.0 {
            lobes.push((w, colour, make));
        }
    }
    if lobes.is_empty() {
        return diffuse(Rgb::ZERO);
    }
    let total: f32 = lobes.iter().map(|l| l.0).sum();
    // With shares p_i = w_i / total, the mixture of lobes i.. is M_i = (p_i/P_i) lobe_i(c_i/p_i) +
    // (P_{i+1}/P_i) M_{i+1}, P_i = Σ_{j≥i} p_j: a blend of weight P_{i+1}/P_i. M_0 = Σ lobe_i(c_i),
    // since every lobe is linear in its colour.
    let (w_last, c_last, make_last) = lobes[lobes.len() - 1];
    let mut node = make_last(c_last / (w_last / total));
    let mut rest = w_last;
    for &(w, c, make) in lobes[..lobes.len() - 1].iter().rev() {
        let share = rest / (rest + w);
        node = Node::new("bsdf")
            .attr("type", "blendbsdf")
            .child(float("weight", share))
            .child(make(c / (w / total)))
            .child(node);
        rest += w;
    }
    node
}

fn shape(file: &str, m: &Material) -> Node {
    let mut s = Node::new("shape")
        .attr("type", "ply")
        .child(Node::value("string", "filename", file))
        .child(Node::value("boolean", "face_normals", "true"))
        .child(bsdf(m));
    if m.emission.max_element() > 0.0 {
        s = s.child(
            Node::new("emitter")
                .attr("type", "area")
                .child(rgb("radiance", m.emission / std::f32::consts::PI)),
        );
    }
    s
}

fn light(l: &PointLight) -> Node {
    match &l.spot {
        None => Node::new("emitter")
            .attr("type", "point")
            .child(rgb("intensity", l.intensity))
            .child(
                Node::new("point")
                    .attr("name", "position")
                    .attr("x", l.position.x.to_string())
                    .attr("y", l.position.y.to_string())
                    .attr("z", l.position.z.to_string()),
            ),
        Some(cone) => {
            let up = if cone.axis.y.abs() < 0.9 { Vec3::Y } else { Vec3::X };
            let beam = (cone.cos_falloff.clamp(-1.0, 1.0) as f64).acos();
            let cutoff = (cone.cos_cone.clamp(-1.0, 1.0) as f64).acos();
            Node::new("emitter")
                .attr("type", "spot")
                .child(rgb("intensity", l.intensity))
                .child(float("cutoff_angle", cutoff.to_degrees() as f32))
                .child(float(
                    "beam_width",
                    matched_beam_width(beam, cutoff).to_degrees() as f32,
                ))
                .child(lookat(l.position, l.position + cone.axis, up))
        }
    }
}

fn sensor(c: &Camera, settings: &MitsubaSettings) -> Node {
    let (kind, params, _) = mitsuba_rfilter(&settings.filter);
    let mut filter = Node::new("rfilter").attr("type", kind);
    for (name, x) in params {
        filter = filter.child(float(name, x));
    }
    Node::new("sensor")
        .attr("type", "perspective")
        .attr("id", safe_name(&c.name))
        .child(float("fov", c.fov_deg))
        .child(Node::value("string", "fov_axis", "y"))
        .child(lookat(c.position, c.look_at, c.up))
        .child(Node::new("sampler").attr("type", "independent").child(Node::value(
            "integer",
            "sample_count",
            settings.spp.to_string(),
        )))
        .child(
            Node::new("film")
                .attr("type", "hdrfilm")
                .child(Node::value("integer", "width", settings.width.to_string()))
                .child(Node::value("integer", "height", settings.height.to_string()))
                .child(Node::value("string", "pixel_format", "rgb"))
                .child(filter),
        )
}

fn scene_xml(scene: &PreparedScene, meshes: &MeshFiles, settings: &MitsubaSettings) -> String {
    let mut root = Node::new("scene").attr("version", "3.0.0").child(
        Node::new("integrator")
            .attr("type", "path")
            .child(Node::value("integer", "max_depth", "-1")),
    );
    for c in &scene.cameras {
        root = root.child(sensor(c, settings));
    }
    for (file, k, _) in meshes {
        root = root.child(shape(file, &scene.materials[*k]));
    }
    for l in &scene.lights {
        root = root.child(light(l));
    }
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    // Writing into a Vec cannot fail.
    let _ = w.write_event(Event::Decl(BytesDecl::new("1.0", Some("utf-8"), None)));
    let _ = w
        .get_mut()
        .write_all(b"\n<!-- radiosity Mitsuba 3 export: see export/mitsuba.rs for what maps to what -->");
    let _ = root.write(&mut w);
    let mut text = String::from_utf8_lossy(&w.into_inner()).into_owned();
    text.push('\n');
    text
}

#[cfg(test)]
mod tests;
