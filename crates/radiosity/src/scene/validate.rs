//! Checks a scene description value by value and turns its objects into world-space polygons.
//! Every problem is reported with the path of the offending value, which the loader maps to a
//! line and column of the source file.

use std::collections::HashMap;
use std::fmt;

use glam::Vec3;

use super::description::*;
use super::primitives::{self, MAX_SEGMENTS};
use crate::error::Invalid;
use crate::geometry;

/// One step of a path into the scene document.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Segment {
    Key(&'static str),
    Index(usize),
}

/// A path into the scene document, e.g. `material[1].reflectance[0]`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ValuePath(pub Vec<Segment>);

impl ValuePath {
    fn key(&self, k: &'static str) -> ValuePath {
        let mut p = self.clone();
        p.0.push(Segment::Key(k));
        p
    }
    fn index(&self, i: usize) -> ValuePath {
        let mut p = self.clone();
        p.0.push(Segment::Index(i));
        p
    }
}

impl fmt::Display for ValuePath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Segment::Key(k) if i == 0 => write!(f, "{k}")?,
                Segment::Key(k) => write!(f, ".{k}")?,
                Segment::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

/// A problem at a path, with a human label of the object it belongs to.
#[derive(Clone, Debug, PartialEq)]
pub struct PathError {
    pub path: ValuePath,
    /// E.g. `object[3] "tall block"`.
    pub object: String,
    pub kind: Invalid,
}

impl PathError {
    /// The object label followed by the path, for messages.
    pub fn describe(&self) -> String {
        if self.object.is_empty() {
            self.path.to_string()
        } else {
            format!("{} ({})", self.path, self.object)
        }
    }
}

/// A planar convex polygon in world space, ready for preparation.
#[derive(Clone, Debug)]
pub struct WorldPolygon {
    pub vertices: Vec<Vec3>,
    pub normal: Vec3,
    pub material: usize,
    pub object: usize,
}

/// The checked scene: world polygons and name lookups.
#[derive(Clone, Debug)]
pub struct Checked {
    pub polygons: Vec<WorldPolygon>,
}

type Result<T> = std::result::Result<T, PathError>;

struct Checker<'a> {
    object: String,
    _desc: &'a SceneDescription,
}

impl Checker<'_> {
    fn err(&self, path: ValuePath, kind: Invalid) -> PathError {
        PathError {
            path,
            object: self.object.clone(),
            kind,
        }
    }

    fn finite(&self, path: &ValuePath, what: &'static str, values: &[f32]) -> Result<()> {
        for (i, &v) in values.iter().enumerate() {
            if !v.is_finite() {
                let p = if values.len() > 1 { path.index(i) } else { path.clone() };
                return Err(self.err(p, Invalid::NonFinite { what, value: v }));
            }
        }
        Ok(())
    }

    fn positive(&self, path: ValuePath, what: &'static str, v: f32) -> Result<()> {
        self.finite(&path, what, &[v])?;
        if v <= 0.0 {
            return Err(self.err(
                path,
                Invalid::OutOfRange {
                    what,
                    requirement: "> 0",
                    value: v as f64,
                },
            ));
        }
        Ok(())
    }

    fn in_range(&self, path: ValuePath, what: &'static str, requirement: &'static str, v: f64, ok: bool) -> Result<()> {
        if !ok || !v.is_finite() {
            return Err(self.err(
                path,
                Invalid::OutOfRange {
                    what,
                    requirement,
                    value: v,
                },
            ));
        }
        Ok(())
    }

    fn segments(&self, path: ValuePath, what: &'static str, n: u32) -> Result<()> {
        self.in_range(
            path,
            what,
            "between 3 and 4096",
            n as f64,
            (3..=MAX_SEGMENTS).contains(&n),
        )
    }
}

/// Refuses two objects of a scene file with the same name, as two materials or cameras are
/// refused. Run on the file's own objects, before meshes are imported: an imported mesh gives
/// each of its faces its object's name.
pub fn check_object_names(desc: &SceneDescription) -> Result<()> {
    let c = Checker {
        object: String::new(),
        _desc: desc,
    };
    let mut names: HashMap<&str, usize> = HashMap::new();
    for (i, o) in desc.objects.iter().enumerate() {
        let Some(name) = &o.name else { continue };
        if names.insert(name.as_str(), i).is_some() {
            let c = Checker {
                object: format!("object \"{name}\""),
                ..c
            };
            return Err(c.err(
                ValuePath::default().key("object").index(i).key("name"),
                Invalid::DuplicateName {
                    kind: "object",
                    name: name.clone(),
                },
            ));
        }
    }
    Ok(())
}

/// Checks every value of the description and builds its world polygons.
pub fn check(desc: &SceneDescription) -> Result<Checked> {
    let root = ValuePath::default();
    let mut c = Checker {
        object: String::new(),
        _desc: desc,
    };
    check_settings(&c, &desc.settings, root.key("settings"))?;
    if let Some((i, mesh)) = desc.meshes.iter().enumerate().next() {
        return Err(c.err(
            root.key("mesh").index(i).key("file"),
            Invalid::UnresolvedMesh {
                file: mesh.file.clone(),
            },
        ));
    }

    let mut materials: HashMap<&str, usize> = HashMap::new();
    for (i, m) in desc.materials.iter().enumerate() {
        let path = root.key("material").index(i);
        c.object = format!("material \"{}\"", m.name);
        if materials.insert(m.name.as_str(), i).is_some() {
            return Err(c.err(
                path.key("name"),
                Invalid::DuplicateName {
                    kind: "material",
                    name: m.name.clone(),
                },
            ));
        }
        c.finite(&path.key("reflectance"), "reflectance", &m.reflectance)?;
        for (k, &r) in m.reflectance.iter().enumerate() {
            if !(0.0..1.0).contains(&r) {
                return Err(c.err(
                    path.key("reflectance").index(k),
                    Invalid::ReflectanceOutOfRange { value: r },
                ));
            }
        }
        c.finite(&path.key("emission"), "emission", &m.emission)?;
        for (k, &e) in m.emission.iter().enumerate() {
            if e < 0.0 {
                return Err(c.err(path.key("emission").index(k), Invalid::NegativeEmission { value: e }));
            }
        }
        check_photometric_emission(&c, m, &path)?;
        check_optics(&c, m, &path)?;
    }
    let known = || {
        let mut names: Vec<&str> = desc.materials.iter().map(|m| m.name.as_str()).collect();
        names.sort_unstable();
        if names.is_empty() {
            "(none)".to_string()
        } else {
            names.join(", ")
        }
    };
    let lookup = |c: &Checker, path: ValuePath, name: &str| -> Result<usize> {
        materials.get(name).copied().ok_or_else(|| {
            c.err(
                path,
                Invalid::UnknownMaterial {
                    name: name.to_string(),
                    known: known(),
                },
            )
        })
    };

    let mut polygons = Vec::new();
    for (i, o) in desc.objects.iter().enumerate() {
        let path = root.key("object").index(i);
        c.object = match &o.name {
            Some(n) => format!("object \"{n}\""),
            None => format!("object #{}", i + 1),
        };
        let material = lookup(&c, path.key("material"), &o.material)?;
        let t = &o.transform;
        let tp = path.key("transform");
        c.finite(&tp.key("translate"), "translation", &t.translate)?;
        c.finite(&tp.key("rotate_deg"), "rotation", &t.rotate_deg)?;
        c.finite(&tp.key("scale"), "scale", &t.scale)?;
        for (k, &s) in t.scale.iter().enumerate() {
            if s == 0.0 {
                return Err(c.err(
                    tp.key("scale").index(k),
                    Invalid::OutOfRange {
                        what: "scale",
                        requirement: "non-zero",
                        value: 0.0,
                    },
                ));
            }
        }
        let sp = path.key("shape");
        check_shape(&c, &o.shape, &sp)?;
        let mut face_material = HashMap::new();
        if let Shape::Box { faces, .. } = &o.shape {
            let fp = sp.key("faces");
            for (name, value) in [
                ("left", &faces.left),
                ("right", &faces.right),
                ("bottom", &faces.bottom),
                ("top", &faces.top),
                ("back", &faces.back),
                ("front", &faces.front),
            ] {
                if let Some(m) = value {
                    let key: &'static str = name;
                    face_material.insert(name, lookup(&c, fp.key(key), m)?);
                }
            }
            for (k, name) in faces.omit.iter().enumerate() {
                if !["left", "right", "bottom", "top", "back", "front"].contains(&name.as_str()) {
                    return Err(c.err(
                        fp.key("omit").index(k),
                        Invalid::BadBox {
                            reason: format!("`{name}` is not a box face (left, right, bottom, top, back, front)"),
                        },
                    ));
                }
            }
        }
        let world_from_object = t.world_from_object();
        // A mirroring transform flips the winding; restore front faces.
        let mirrored = t.scale.iter().filter(|s| **s < 0.0).count() % 2 == 1;
        for (f, face) in primitives::tessellate(&o.shape).into_iter().enumerate() {
            let vertices: Vec<Vec3> = face
                .polygon
                .iter()
                .map(|&p| world_from_object.transform_point3(p))
                .collect();
            let vpath = match &o.shape {
                Shape::Polygon { .. } => sp.key("vertices"),
                _ => sp.clone(),
            };
            // Check in the order written, so vertex numbers in messages match the file.
            let mut normal = check_polygon(&c, &vertices, &vpath, f)?;
            let mut vertices = vertices;
            if mirrored {
                vertices.reverse();
                normal = -normal;
            }
            let m = face
                .box_face
                .and_then(|n| face_material.get(n).copied())
                .unwrap_or(material);
            polygons.push(WorldPolygon {
                vertices: vertices.clone(),
                normal,
                material: m,
                object: i,
            });
            if o.two_sided {
                let mut back = vertices;
                back.reverse();
                polygons.push(WorldPolygon {
                    vertices: back,
                    normal: -normal,
                    material: m,
                    object: i,
                });
            }
        }
    }

    let mut cameras: HashMap<&str, usize> = HashMap::new();
    for (i, cam) in desc.cameras.iter().enumerate() {
        let path = root.key("camera").index(i);
        c.object = format!("camera \"{}\"", cam.name);
        if cameras.insert(cam.name.as_str(), i).is_some() {
            return Err(c.err(
                path.key("name"),
                Invalid::DuplicateName {
                    kind: "camera",
                    name: cam.name.clone(),
                },
            ));
        }
        c.finite(&path.key("position"), "camera position", &cam.position)?;
        c.finite(&path.key("look_at"), "camera look_at", &cam.look_at)?;
        c.finite(&path.key("up"), "camera up", &cam.up)?;
        let forward = Vec3::from(cam.look_at) - Vec3::from(cam.position);
        if forward.length() < 1e-6 {
            return Err(c.err(
                path.key("look_at"),
                Invalid::BadCamera {
                    reason: "look_at equals position".into(),
                },
            ));
        }
        if forward.normalize().cross(Vec3::from(cam.up)).length() < 1e-4 {
            return Err(c.err(
                path.key("up"),
                Invalid::BadCamera {
                    reason: format!(
                        "up {:?} is zero or parallel to the viewing direction {:?}",
                        cam.up,
                        forward.normalize().to_array()
                    ),
                },
            ));
        }
        c.in_range(
            path.key("fov_deg"),
            "fov_deg",
            "in (0, 180) degrees",
            cam.fov_deg as f64,
            cam.fov_deg > 0.0 && cam.fov_deg < 180.0,
        )?;
    }

    let mut lights: HashMap<&str, usize> = HashMap::new();
    for (i, light) in desc.lights.iter().enumerate() {
        let path = root.key("light").index(i);
        c.object = format!("light \"{}\"", light.name());
        if lights.insert(light.name(), i).is_some() {
            return Err(c.err(
                path.key("name"),
                Invalid::DuplicateName {
                    kind: "light",
                    name: light.name().to_string(),
                },
            ));
        }
        check_light(&c, light, &path)?;
    }

    c.object = String::new();
    if polygons.is_empty() {
        return Err(c.err(root.key("object"), Invalid::NoSurfaces));
    }
    let emits = |m: usize| desc.materials[m].radiant_emission().iter().any(|&e| e > 0.0);
    if desc.lights.is_empty() && !polygons.iter().any(|p| emits(p.material)) {
        return Err(c.err(root, Invalid::NoEmitter));
    }
    Ok(Checked { polygons })
}

fn check_optics(c: &Checker, m: &MaterialDesc, path: &ValuePath) -> Result<()> {
    c.finite(&path.key("specular"), "specular", &[m.specular])?;
    c.in_range(
        path.key("specular"),
        "specular",
        "in [0, 1)",
        m.specular as f64,
        (0.0..1.0).contains(&m.specular),
    )?;
    c.in_range(
        path.key("specular_exponent"),
        "specular_exponent",
        "in [1, 10000]",
        m.specular_exponent as f64,
        (1.0..=10000.0).contains(&m.specular_exponent),
    )?;
    for (key, values) in [("mirror", &m.mirror), ("transmission", &m.transmission)] {
        c.finite(&path.key(key), key, values)?;
        for (k, &v) in values.iter().enumerate() {
            c.in_range(
                path.key(key).index(k),
                key,
                "in [0, 1]",
                v as f64,
                (0.0..=1.0).contains(&v),
            )?;
        }
    }
    c.in_range(
        path.key("ior"),
        "ior",
        "in [1, 4]",
        m.ior as f64,
        (1.0..=4.0).contains(&m.ior),
    )?;
    c.in_range(
        path.key("ambient"),
        "ambient",
        "in [0, 1]",
        m.ambient as f64,
        (0.0..=1.0).contains(&m.ambient),
    )?;
    for channel in 0..3 {
        let total = m.reflectance[channel] + m.specular + m.mirror[channel] + m.transmission[channel];
        // A small allowance for decimal inputs that sum to exactly 1 on paper.
        if total > 1.0 + 1e-6 {
            return Err(c.err(path.clone(), Invalid::NotEnergyConserving { channel, total }));
        }
    }
    Ok(())
}

/// `emission_lm_m2` instead of a non-zero `emission`, with an optional `emission_color`.
fn check_photometric_emission(c: &Checker, m: &MaterialDesc, path: &ValuePath) -> Result<()> {
    match m.emission_lm_m2 {
        Some(lm) => {
            if m.emission.iter().any(|&e| e != 0.0) {
                return Err(c.err(
                    path.key("emission_lm_m2"),
                    Invalid::ConflictingKeys {
                        first: "emission",
                        second: "emission_lm_m2",
                    },
                ));
            }
            c.finite(&path.key("emission_lm_m2"), "emission_lm_m2", &[lm])?;
            if lm < 0.0 {
                return Err(c.err(path.key("emission_lm_m2"), Invalid::NegativeEmission { value: lm }));
            }
            if let Some(color) = m.emission_color {
                check_color(c, path.key("emission_color"), color)?;
            }
        }
        None if m.emission_color.is_some() => {
            return Err(c.err(
                path.key("emission_color"),
                Invalid::KeyWithout {
                    key: "emission_color",
                    needs: "emission_lm_m2 (emission is already RGB)",
                },
            ));
        }
        None => {}
    }
    Ok(())
}

/// The colour of a photometric quantity: finite, non-negative, of positive luminance.
fn check_color(c: &Checker, path: ValuePath, color: [f32; 3]) -> Result<()> {
    c.finite(&path, "colour", &color)?;
    if color.iter().any(|&v| v < 0.0) || crate::color::luminance(color.into()) <= 0.0 {
        return Err(c.err(path, Invalid::ColorWithoutLuminance { value: color }));
    }
    Ok(())
}

/// An IES luminaire: its output comes from the file, so no power, lumens or candela.
fn check_ies_light(
    c: &Checker,
    light: &LightDesc,
    path: &ValuePath,
    position: &[f32; 3],
    look_at: Option<[f32; 3]>,
    rotation_deg: Option<f32>,
) -> Result<()> {
    let k = light.output_keys();
    for (key, given) in [
        ("power", k.power.is_some()),
        ("lumens", k.lumens.is_some()),
        ("candela", k.candela.is_some()),
    ] {
        if given {
            return Err(c.err(
                path.key(key),
                Invalid::BadLight {
                    reason: format!("an IES luminaire takes its output from the file, not `{key}`"),
                },
            ));
        }
    }
    if let Some(color) = k.color {
        check_color(c, path.key("color"), color)?;
    }
    if let Some(look_at) = look_at {
        c.finite(&path.key("look_at"), "light look_at", &look_at)?;
        if (Vec3::from(look_at) - Vec3::from(*position)).length() < 1e-6 {
            return Err(c.err(
                path.key("look_at"),
                Invalid::BadLight {
                    reason: "look_at equals position".into(),
                },
            ));
        }
    }
    if let Some(r) = rotation_deg {
        c.finite(&path.key("rotation_deg"), "rotation_deg", &[r])?;
    }
    Ok(())
}

fn check_light(c: &Checker, light: &LightDesc, path: &ValuePath) -> Result<()> {
    let bad = |key: &'static str, reason: String| Err(c.err(path.key(key), Invalid::BadLight { reason }));
    let position = match light {
        LightDesc::Point { position, .. } | LightDesc::Spot { position, .. } => position,
    };
    c.finite(&path.key("position"), "light position", position)?;
    if let LightDesc::Point {
        look_at, rotation_deg, ..
    } = light
    {
        if light.is_ies() {
            return check_ies_light(c, light, path, position, *look_at, *rotation_deg);
        }
        for (key, given) in [("look_at", look_at.is_some()), ("rotation_deg", rotation_deg.is_some())] {
            if given {
                return Err(c.err(path.key(key), Invalid::KeyWithout { key, needs: "ies" }));
            }
        }
    }
    // Exactly one of power, lumens, candela; `color` only with the photometric two.
    const ALLOWED: &str = "power (W), lumens (lm) or candela (cd)";
    let OutputKeys {
        power,
        lumens,
        candela,
        color,
    } = light.output_keys();
    let given: Vec<&'static str> = [
        ("power", power.is_some()),
        ("lumens", lumens.is_some()),
        ("candela", candela.is_some()),
    ]
    .into_iter()
    .filter_map(|(k, g)| g.then_some(k))
    .collect();
    match given.as_slice() {
        [] => return Err(c.err(path.clone(), Invalid::MissingKey { allowed: ALLOWED })),
        [_] => {}
        [first, second, ..] => {
            return Err(c.err(path.key(second), Invalid::ConflictingKeys { first, second }));
        }
    }
    if let Some(power) = power {
        c.finite(&path.key("power"), "light power", &power)?;
        if power.iter().any(|&p| p < 0.0) {
            return bad("power", format!("power {power:?} W has a negative channel"));
        }
        if power.iter().all(|&p| p == 0.0) {
            return bad("power", "power is zero: the light emits nothing".into());
        }
        if color.is_some() {
            return Err(c.err(
                path.key("color"),
                Invalid::KeyWithout {
                    key: "color",
                    needs: "lumens or candela (power is already RGB)",
                },
            ));
        }
    }
    if let Some(lm) = lumens {
        c.positive(path.key("lumens"), "lumens", lm)?;
    }
    if let Some(cd) = candela {
        c.positive(path.key("candela"), "candela", cd)?;
    }
    if let Some(color) = color {
        check_color(c, path.key("color"), color)?;
    }
    if let LightDesc::Spot {
        look_at,
        cone_deg,
        falloff_deg,
        ..
    } = light
    {
        c.finite(&path.key("look_at"), "spot look_at", look_at)?;
        if (Vec3::from(*look_at) - Vec3::from(*position)).length() < 1e-6 {
            return bad("look_at", "look_at equals position".into());
        }
        c.in_range(
            path.key("cone_deg"),
            "cone_deg",
            "in (0, 90] degrees",
            *cone_deg as f64,
            *cone_deg > 0.0 && *cone_deg <= 90.0,
        )?;
        if let Some(f) = falloff_deg {
            c.in_range(
                path.key("falloff_deg"),
                "falloff_deg",
                "in [0, cone_deg] degrees",
                *f as f64,
                *f >= 0.0 && f <= cone_deg,
            )?;
        }
    }
    Ok(())
}

fn check_settings(c: &Checker, s: &Settings, path: ValuePath) -> Result<()> {
    for (key, value) in s.numbers() {
        crate::options::check(key, value).map_err(|kind| c.err(path.key(key), kind))?;
    }
    Ok(())
}

fn check_shape(c: &Checker, shape: &Shape, path: &ValuePath) -> Result<()> {
    match shape {
        Shape::Polygon { vertices } => {
            let vp = path.key("vertices");
            if vertices.len() < 3 {
                return Err(c.err(
                    vp,
                    Invalid::DegeneratePolygon {
                        reason: format!("{} vertices; a polygon needs at least 3", vertices.len()),
                    },
                ));
            }
            if vertices.len() > MAX_SEGMENTS as usize {
                return Err(c.err(
                    vp,
                    Invalid::DegeneratePolygon {
                        reason: format!("{} vertices; at most {MAX_SEGMENTS} are allowed", vertices.len()),
                    },
                ));
            }
            for (i, v) in vertices.iter().enumerate() {
                c.finite(&vp.index(i), "vertex coordinate", v)?;
            }
        }
        Shape::Quad { corner, edge_u, edge_v } => {
            c.finite(&path.key("corner"), "corner", corner)?;
            c.finite(&path.key("edge_u"), "edge_u", edge_u)?;
            c.finite(&path.key("edge_v"), "edge_v", edge_v)?;
        }
        Shape::Box { min, max, .. } => {
            c.finite(&path.key("min"), "box min", min)?;
            c.finite(&path.key("max"), "box max", max)?;
            for k in 0..3 {
                if max[k] <= min[k] {
                    return Err(c.err(
                        path.key("max").index(k),
                        Invalid::BadBox {
                            reason: format!("max[{k}] = {} is not greater than min[{k}] = {}", max[k], min[k]),
                        },
                    ));
                }
            }
        }
        Shape::Sphere {
            center,
            radius,
            stacks,
            slices,
        } => {
            c.finite(&path.key("center"), "sphere center", center)?;
            c.positive(path.key("radius"), "radius", *radius)?;
            c.in_range(
                path.key("stacks"),
                "stacks",
                "between 2 and 4096",
                *stacks as f64,
                (2..=MAX_SEGMENTS).contains(stacks),
            )?;
            c.segments(path.key("slices"), "slices", *slices)?;
        }
        Shape::Cylinder {
            radius, height, slices, ..
        } => {
            c.positive(path.key("radius"), "radius", *radius)?;
            c.positive(path.key("height"), "height", *height)?;
            c.segments(path.key("slices"), "slices", *slices)?;
        }
        Shape::Disk {
            radius,
            inner_radius,
            slices,
        } => {
            c.positive(path.key("radius"), "radius", *radius)?;
            c.finite(&path.key("inner_radius"), "inner_radius", &[*inner_radius])?;
            c.in_range(
                path.key("inner_radius"),
                "inner_radius",
                "in [0, radius)",
                *inner_radius as f64,
                *inner_radius >= 0.0 && inner_radius < radius,
            )?;
            c.segments(path.key("slices"), "slices", *slices)?;
        }
        Shape::Torus {
            major_radius,
            minor_radius,
            arc_deg,
            segments,
            sides,
        } => {
            c.positive(path.key("major_radius"), "major_radius", *major_radius)?;
            c.positive(path.key("minor_radius"), "minor_radius", *minor_radius)?;
            c.in_range(
                path.key("minor_radius"),
                "minor_radius",
                "less than major_radius",
                *minor_radius as f64,
                minor_radius < major_radius,
            )?;
            c.in_range(
                path.key("arc_deg"),
                "arc_deg",
                "in (0, 360]",
                *arc_deg as f64,
                *arc_deg > 0.0 && *arc_deg <= 360.0,
            )?;
            c.segments(path.key("segments"), "segments", *segments)?;
            c.segments(path.key("sides"), "sides", *sides)?;
        }
    }
    Ok(())
}

/// Largest world coordinate, m (as for imported meshes): beyond it f32 positions are too coarse
/// for the ray offsets and element sizes of a room-scale scene.
pub const MAX_COORDINATE: f32 = 1e9;

/// Checks a world polygon: coordinates in range, non-degenerate, not self-intersecting, planar,
/// convex. Returns its unit normal.
fn check_polygon(c: &Checker, vertices: &[Vec3], path: &ValuePath, face: usize) -> Result<Vec3> {
    // Tessellated shapes have no vertex list in the file: point at the shape.
    let vertex = |i: usize| match path.0.last() {
        Some(Segment::Key("vertices")) => path.index(i),
        _ => path.clone(),
    };
    for (i, v) in vertices.iter().enumerate() {
        if let Some(&value) = v.to_array().iter().find(|x| x.abs() > MAX_COORDINATE) {
            return Err(c.err(
                vertex(i),
                Invalid::CoordinateOutOfRange {
                    vertex: i,
                    value,
                    limit: MAX_COORDINATE,
                },
            ));
        }
    }
    let crossing = |n: Vec3| {
        crossing_edges(vertices, n).map(|(i, j)| {
            let k = vertices.len();
            c.err(
                path.clone(),
                Invalid::SelfIntersectingPolygon {
                    first: i,
                    first_end: (i + 1) % k,
                    second: j,
                    second_end: (j + 1) % k,
                },
            )
        })
    };
    let size = vertices
        .iter()
        .map(|p| (*p - vertices[0]).length())
        .fold(0.0f32, f32::max);
    let at = |what: &str| {
        if face == 0 {
            what.to_string()
        } else {
            format!("{what} (facet {face})")
        }
    };
    for i in 0..vertices.len() {
        let j = (i + 1) % vertices.len();
        if (vertices[i] - vertices[j]).length() <= 1e-6 * size.max(1e-30) {
            return Err(c.err(
                vertex(j),
                Invalid::DegeneratePolygon {
                    reason: at(&format!("vertices {i} and {j} coincide")),
                },
            ));
        }
    }
    let Some(n) = geometry::normal(vertices) else {
        // Signed areas that cancel: a bow-tie, unless the vertices really lie on one line.
        if let Some(plane) = spanned_normal(vertices, size)
            && let Some(e) = crossing(plane)
        {
            return Err(e);
        }
        return Err(c.err(
            path.clone(),
            Invalid::DegeneratePolygon {
                reason: at("zero area (collinear vertices)"),
            },
        ));
    };
    let (v, distance_m) = geometry::planarity_error(vertices, n);
    // Tolerance: f32 coordinates carry ~1e-7 relative error; 1e-4 of the polygon's size leaves
    // room for transformed input while catching visibly bent polygons.
    if distance_m > 1e-4 * size + 1e-7 {
        return Err(c.err(vertex(v), Invalid::NonPlanarPolygon { vertex: v, distance_m }));
    }
    if let Some(v) = geometry::non_convex_vertex(vertices, n) {
        if let Some(e) = crossing(n) {
            return Err(e);
        }
        return Err(c.err(vertex(v), Invalid::NonConvexPolygon { vertex: v }));
    }
    Ok(n)
}

/// The unit normal of the plane that vertex 0 and two others span best, or `None` when every
/// vertex lies within 1e-6 of `size` of one line.
fn spanned_normal(vertices: &[Vec3], size: f32) -> Option<Vec3> {
    let mut best = Vec3::ZERO;
    for i in 1..vertices.len() {
        for j in i + 1..vertices.len() {
            let n = (vertices[i] - vertices[0]).cross(vertices[j] - vertices[0]);
            if n.length_squared() > best.length_squared() {
                best = n;
            }
        }
    }
    // |cross| = base × height: a height under 1e-6 of the size is collinear at f32 precision.
    (best.length() > 1e-6 * size * size).then(|| best.normalize())
}

/// The first two non-adjacent edges (by start vertex) that properly cross, projected onto the
/// plane of normal `n`.
fn crossing_edges(vertices: &[Vec3], n: Vec3) -> Option<(usize, usize)> {
    let (t, b) = geometry::orthonormal_basis(n);
    let p: Vec<(f64, f64)> = vertices.iter().map(|v| (v.dot(t) as f64, v.dot(b) as f64)).collect();
    let k = p.len();
    let orient = |a: (f64, f64), b: (f64, f64), c: (f64, f64)| (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0);
    for i in 0..k {
        for j in i + 2..k {
            if i == 0 && j == k - 1 {
                continue;
            }
            let (a, b2, c2, d) = (p[i], p[(i + 1) % k], p[j], p[(j + 1) % k]);
            let (o1, o2) = (orient(a, b2, c2), orient(a, b2, d));
            let (o3, o4) = (orient(c2, d, a), orient(c2, d, b2));
            if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
                return Some((i, j));
            }
        }
    }
    None
}
