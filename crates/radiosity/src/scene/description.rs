//! The serde model of a scene file. Lengths are metres, angles degrees, emission W/m² (or lm/m²,
//! and light output lm or cd, converted by [`crate::photometry`]).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::enums::{FormFactorMethod, Meshing, PixelFilter, Shading, Solver, VertexRadiosity};

/// A whole scene: materials, objects, cameras and settings.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneDescription {
    /// Meshing, form-factor and solver settings; the CLI may override each.
    #[serde(default)]
    pub settings: Settings,
    #[serde(default, rename = "material")]
    pub materials: Vec<MaterialDesc>,
    #[serde(default, rename = "object")]
    pub objects: Vec<ObjectDesc>,
    #[serde(default, rename = "camera")]
    pub cameras: Vec<CameraDesc>,
    /// Point and spot lights (besides emitting surfaces).
    #[serde(default, rename = "light")]
    pub lights: Vec<LightDesc>,
    /// Mesh files (OBJ/MTL, glTF) to import; [`crate::scene::load_file`] replaces each by its
    /// materials, objects, lights and cameras before the checks.
    #[serde(default, rename = "mesh", skip_serializing_if = "Vec::is_empty")]
    pub meshes: Vec<MeshDesc>,
}

/// A mesh file to import: `.obj` (with its `.mtl`), `.gltf` or `.glb`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshDesc {
    /// Path of the file, relative to the scene file's folder.
    pub file: String,
    /// Prefix of the imported names (`NAME/wall`); defaults to the file name.
    #[serde(default)]
    pub name: Option<String>,
    /// Placement of the whole file in the scene (after the file's own node transforms).
    #[serde(default)]
    pub transform: Transform,
    /// Imported material name (as in the MTL or glTF file) → a material of this scene file.
    #[serde(default)]
    pub materials: BTreeMap<String, String>,
    /// Factor on every emitter of the file: OBJ `Ke` (read as W/m²), glTF emissive exitance and
    /// punctual-light power.
    #[serde(default = "one")]
    pub emission_scale: f32,
}

fn one() -> f32 {
    1.0
}

impl SceneDescription {
    /// Whether any light or material gives its output in photometric units (lm, cd, lm/m²): then
    /// results are reported in lux.
    pub fn is_photometric(&self) -> bool {
        self.lights.iter().any(LightDesc::is_photometric) || self.materials.iter().any(|m| m.emission_lm_m2.is_some())
    }
}

/// The scene file's `[settings]`: one flat table of every stage's options (documented in
/// [`crate::options::OPTIONS`]), with the defaults a first render should use.
/// `pipeline::StageSettings::from_file` splits it into each stage's own settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// Largest element edge, m (uniform meshing of receivers).
    pub element_size: f32,
    /// Largest patch edge, m (shooters of progressive refinement); at least `element_size`.
    pub patch_size: f32,
    pub meshing: Meshing,
    /// Adaptive meshing: split elements across which displayed radiosity varies by more than
    /// this fraction of its largest value…
    pub adaptive_threshold: f32,
    /// …and by more than this, W/m².
    pub adaptive_absolute: f32,
    /// Adaptive meshing: smallest element edge, m.
    pub min_element_size: f32,
    /// Adaptive meshing: most splits of a start element (each split quarters it).
    pub max_subdivisions: u8,
    pub solver: Solver,
    pub form_factors: FormFactorMethod,
    /// Progressive refinement stops when unshot power falls below this fraction of the emitted
    /// power; matrix solvers stop when the residual's power falls below it.
    pub threshold: f32,
    /// Upper bound on shots (progressive) or sweeps (matrix solvers).
    pub max_iterations: usize,
    /// Shadow rays per element–patch pair for ray-cast visibility (rounded to a square).
    pub shadow_rays: u32,
    /// Ray-cast visibility: a quarter of the shadow rays first, the rest only where they
    /// disagree.
    pub adaptive_shadow_rays: bool,
    /// Ray-cast visibility: no shadow rays for pairs whose shaft no surface crosses.
    pub shaft_culling: bool,
    /// Hemicube top-face resolution in pixels.
    pub hemicube_resolution: u32,
    /// Seed of every random choice (shadow-ray jitter); same seed, same image.
    pub seed: u64,
    pub shading: Shading,
    /// Hierarchical solver: refine a link while the radiosity it may carry exceeds this fraction
    /// of the scene's mean initial radiosity.
    pub hierarchical_epsilon: f32,
    /// Hierarchical solver: nodes of at most this area are not split, m² (0: down to elements).
    pub hierarchical_min_area: f32,
    /// Hierarchical solver: stop when no element's radiosity changes by more than this fraction
    /// of the mean radiosity in an iteration.
    pub hierarchical_tolerance: f32,
    /// Hierarchical solver: after convergence, gather every element from the links above it
    /// (one more bounce at element resolution; costs about as much as the solve).
    pub hierarchical_final_gather: bool,
    /// Gouraud vertex values (and the adaptive criterion's): averaged or gathered.
    pub vertex_radiosity: VertexRadiosity,
    /// Pixel reconstruction filter of every render mode.
    pub filter: PixelFilter,
    /// Filter radius, px; 0 takes the filter's default ([`crate::render::filter::Filter::default_radius`]).
    pub filter_radius: f32,
    /// Gaussian filter's standard deviation, px.
    pub filter_stddev: f32,
    /// Mitchell filter's B.
    pub filter_b: f32,
    /// Mitchell filter's C.
    pub filter_c: f32,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            element_size: 0.05,
            patch_size: 0.25,
            meshing: Meshing::Uniform,
            adaptive_threshold: 0.1,
            adaptive_absolute: 0.05,
            min_element_size: 0.004,
            max_subdivisions: 3,
            solver: Solver::Auto,
            form_factors: FormFactorMethod::RayCast,
            threshold: 0.01,
            max_iterations: 100_000,
            shadow_rays: 16,
            adaptive_shadow_rays: true,
            shaft_culling: true,
            hemicube_resolution: 128,
            seed: 1,
            shading: Shading::Gouraud,
            hierarchical_epsilon: 0.05,
            hierarchical_min_area: 0.0,
            hierarchical_tolerance: 1e-3,
            hierarchical_final_gather: true,
            vertex_radiosity: VertexRadiosity::Auto,
            filter: crate::enums::PixelFilter::DEFAULT,
            filter_radius: 0.0,
            filter_stddev: crate::enums::PixelFilter::DEFAULT_STDDEV,
            filter_b: crate::enums::PixelFilter::DEFAULT_MITCHELL,
            filter_c: crate::enums::PixelFilter::DEFAULT_MITCHELL,
        }
    }
}

impl Settings {
    /// The numeric settings by key, for the rules of [`crate::options`].
    pub fn numbers(&self) -> [(&'static str, f64); 17] {
        [
            ("element_size", self.element_size as f64),
            ("patch_size", self.patch_size as f64),
            ("adaptive_threshold", self.adaptive_threshold as f64),
            ("adaptive_absolute", self.adaptive_absolute as f64),
            ("min_element_size", self.min_element_size as f64),
            ("max_subdivisions", self.max_subdivisions as f64),
            ("threshold", self.threshold as f64),
            ("max_iterations", self.max_iterations as f64),
            ("shadow_rays", self.shadow_rays as f64),
            ("hemicube_resolution", self.hemicube_resolution as f64),
            ("hierarchical_epsilon", self.hierarchical_epsilon as f64),
            ("hierarchical_min_area", self.hierarchical_min_area as f64),
            ("hierarchical_tolerance", self.hierarchical_tolerance as f64),
            ("filter_radius", self.filter_radius as f64),
            ("filter_stddev", self.filter_stddev as f64),
            ("filter_b", self.filter_b as f64),
            ("filter_c", self.filter_c as f64),
        ]
    }
}

/// A Lambertian material.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDesc {
    pub name: String,
    /// Diffuse reflectance ρ per RGB channel, each in [0, 1).
    pub reflectance: [f32; 3],
    /// Emitted radiant exitance E per RGB channel, W/m², each ≥ 0.
    #[serde(default)]
    pub emission: [f32; 3],
    /// Emitted luminous exitance, lm/m², instead of a non-zero `emission`; converted to W/m² by
    /// [`crate::photometry::radiometric`] with `emission_color`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emission_lm_m2: Option<f32>,
    /// Colour of `emission_lm_m2` (only the channels' ratios matter); white by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emission_color: Option<[f32; 3]>,
    /// Strength of a Phong highlight (like POV-Ray's `finish { specular }`), in [0, 1); used by
    /// the ray-traced passes, not by the radiosity solve.
    #[serde(default)]
    pub specular: f32,
    /// Phong exponent of the highlight, in [1, 10000].
    #[serde(default = "default_specular_exponent")]
    pub specular_exponent: f32,
    /// Mirror reflectance per channel, in [0, 1]; ray-traced passes only.
    #[serde(default)]
    pub mirror: [f32; 3],
    /// Transmittance of a dielectric per channel, in [0, 1], split into reflection and refraction
    /// by the Fresnel equations at index of refraction `ior`; ray-traced passes only.
    #[serde(default)]
    pub transmission: [f32; 3],
    /// Index of refraction (relative to the medium on the normal's side), in [1, 4].
    #[serde(default = "default_ior")]
    pub ior: f32,
    /// Constant-ambient coefficient for the scanline look (POV-Ray `ambient`), in [0, 1];
    /// used only by the Whitted mode's ambient comparison.
    #[serde(default)]
    pub ambient: f32,
}

fn default_specular_exponent() -> f32 {
    20.0
}
fn default_ior() -> f32 {
    1.5
}

impl MaterialDesc {
    /// A Lambertian material with no specular parts.
    pub fn diffuse(name: &str, reflectance: [f32; 3], emission: [f32; 3]) -> Self {
        MaterialDesc {
            name: name.to_string(),
            reflectance,
            emission,
            emission_lm_m2: None,
            emission_color: None,
            specular: 0.0,
            specular_exponent: default_specular_exponent(),
            mirror: [0.0; 3],
            transmission: [0.0; 3],
            ior: default_ior(),
            ambient: 0.0,
        }
    }

    /// The radiant exitance, W/m² per channel: `emission`, or `emission_lm_m2` converted.
    pub fn radiant_emission(&self) -> [f32; 3] {
        match self.emission_lm_m2 {
            Some(lm) => {
                crate::photometry::radiometric(lm, self.emission_color.unwrap_or(crate::photometry::WHITE)).to_array()
            }
            None => self.emission,
        }
    }
}

/// A light that is not a surface: a point light, or a spot light with a cone. Its output is
/// exactly one of `power` (W per channel), `lumens` (luminous flux) or `candela` (luminous
/// intensity, on the axis for a spot), the photometric ones in the colour `color`
/// (see [`crate::photometry`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LightDesc {
    /// Emits uniformly in all directions, or as an IES LM-63 file says.
    Point {
        name: String,
        position: [f32; 3],
        #[serde(default, skip_serializing_if = "Option::is_none")]
        power: Option<[f32; 3]>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lumens: Option<f32>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        candela: Option<f32>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        color: Option<[f32; 3]>,
        /// An IES LM-63 file, relative to the scene file: the light's candela per direction and
        /// its lumens ([`crate::photometry::ies`]); then it takes none of power, lumens, candela.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        ies: Option<String>,
        /// The point the IES luminaire's nadir (0° vertical) aims at; straight below by default.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        look_at: Option<[f32; 3]>,
        /// The IES luminaire's turn about its aim, degrees (its 0° horizontal plane starts at
        /// world +x projected off the aim, or +z for an aim along x).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rotation_deg: Option<f32>,
        /// The IES file's text, filled in when the scene file is loaded (so a saved solution
        /// carries it); may be given instead of `ies`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        ies_data: Option<String>,
    },
    /// Emits into a cone around `look_at`: full intensity within `falloff_deg` of the axis,
    /// fading smoothly to zero at `cone_deg`. `power` and `lumens` count only what leaves
    /// through the cone.
    Spot {
        name: String,
        position: [f32; 3],
        look_at: [f32; 3],
        #[serde(default, skip_serializing_if = "Option::is_none")]
        power: Option<[f32; 3]>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        lumens: Option<f32>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        candela: Option<f32>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        color: Option<[f32; 3]>,
        /// Half-angle of the cone's edge, degrees, in (0, 90].
        cone_deg: f32,
        /// Half-angle where the fall-off begins, degrees, in [0, cone_deg]; defaults to `cone_deg`.
        #[serde(default)]
        falloff_deg: Option<f32>,
    },
}

/// A light's output keys as written: `power` (W), `lumens`, `candela` and `color`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OutputKeys {
    pub power: Option<[f32; 3]>,
    pub lumens: Option<f32>,
    pub candela: Option<f32>,
    pub color: Option<[f32; 3]>,
}

/// What a light's output is given as, converted to radiometric units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LightOutput {
    /// Emitted power, W per channel (from `power` or `lumens`).
    Power([f32; 3]),
    /// Radiant intensity (on the axis for a spot), W/sr per channel (from `candela`).
    Intensity([f32; 3]),
}

impl LightDesc {
    /// A point light of `power` W per channel.
    pub fn point(name: &str, position: [f32; 3], power: [f32; 3]) -> Self {
        LightDesc::Point {
            name: name.into(),
            position,
            power: Some(power),
            lumens: None,
            candela: None,
            color: None,
            ies: None,
            look_at: None,
            rotation_deg: None,
            ies_data: None,
        }
    }

    /// An IES luminaire at `position` with the LM-63 text `data`, aimed straight down.
    pub fn ies(name: &str, position: [f32; 3], data: String) -> Self {
        let mut light = Self::point(name, position, [0.0; 3]);
        if let LightDesc::Point { power, ies_data, .. } = &mut light {
            (*power, *ies_data) = (None, Some(data));
        }
        light
    }

    /// Whether the light is an IES luminaire (`ies` or `ies_data` given).
    pub fn is_ies(&self) -> bool {
        matches!(self, LightDesc::Point { ies, ies_data, .. } if ies.is_some() || ies_data.is_some())
    }

    pub fn name(&self) -> &str {
        match self {
            LightDesc::Point { name, .. } | LightDesc::Spot { name, .. } => name,
        }
    }

    /// The output keys as given.
    pub fn output_keys(&self) -> OutputKeys {
        match self {
            LightDesc::Point {
                power,
                lumens,
                candela,
                color,
                ..
            }
            | LightDesc::Spot {
                power,
                lumens,
                candela,
                color,
                ..
            } => OutputKeys {
                power: *power,
                lumens: *lumens,
                candela: *candela,
                color: *color,
            },
        }
    }

    /// The light's output in radiometric units (zero power if none is given: validation
    /// rejects that).
    pub fn output(&self) -> LightOutput {
        let k = self.output_keys();
        let color = k.color.unwrap_or(crate::photometry::WHITE);
        match (k.power, k.lumens, k.candela) {
            (Some(p), _, _) => LightOutput::Power(p),
            (None, Some(lm), _) => LightOutput::Power(crate::photometry::radiometric(lm, color).to_array()),
            (None, None, Some(cd)) => LightOutput::Intensity(crate::photometry::radiometric(cd, color).to_array()),
            (None, None, None) => LightOutput::Power([0.0; 3]),
        }
    }

    /// Whether the output is given in photometric units (`lumens`, `candela` or an IES file).
    pub fn is_photometric(&self) -> bool {
        let k = self.output_keys();
        k.lumens.is_some() || k.candela.is_some() || self.is_ies()
    }
}

/// One object: a shape, its material and where it stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectDesc {
    /// A name for messages and summaries.
    #[serde(default)]
    pub name: Option<String>,
    /// Name of a material in `material`.
    pub material: String,
    pub shape: Shape,
    #[serde(default)]
    pub transform: Transform,
    /// Also emit the surfaces facing the other way (for thin objects seen from both sides).
    #[serde(default)]
    pub two_sided: bool,
}

/// The closed set of shapes; curved ones are tessellated to planar convex polygons.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Shape {
    /// A planar convex polygon; its front faces the side from which the vertices run anticlockwise.
    Polygon { vertices: Vec<[f32; 3]> },
    /// A parallelogram `corner, corner + edge_u, corner + edge_u + edge_v, corner + edge_v`;
    /// its normal is `edge_u × edge_v`.
    Quad {
        corner: [f32; 3],
        edge_u: [f32; 3],
        edge_v: [f32; 3],
    },
    /// An axis-aligned box in object space; faces point outward, or inward with `inside` (a room).
    Box {
        min: [f32; 3],
        max: [f32; 3],
        #[serde(default)]
        inside: bool,
        /// Per-face material overrides.
        #[serde(default)]
        faces: BoxFaces,
    },
    /// A sphere tessellated into `stacks × slices` facets.
    Sphere {
        center: [f32; 3],
        radius: f32,
        #[serde(default = "default_stacks")]
        stacks: u32,
        #[serde(default = "default_slices")]
        slices: u32,
    },
    /// A cylinder around the object's +y axis, from y = 0 to `height`.
    Cylinder {
        radius: f32,
        height: f32,
        #[serde(default = "default_slices")]
        slices: u32,
        /// Close the bottom (y = 0) with a disk.
        #[serde(default = "yes")]
        bottom: bool,
        /// Close the top (y = height) with a disk.
        #[serde(default = "yes")]
        top: bool,
        /// Normals point toward the axis (the inside of a tube).
        #[serde(default)]
        inside: bool,
    },
    /// A disk (or annulus with `inner_radius`) in the object's y = 0 plane, facing +y.
    Disk {
        radius: f32,
        #[serde(default)]
        inner_radius: f32,
        #[serde(default = "default_slices")]
        slices: u32,
    },
    /// A torus (or an arc of one, from 0 to `arc_deg` around +y) in the y = 0 plane.
    Torus {
        major_radius: f32,
        minor_radius: f32,
        #[serde(default = "default_arc")]
        arc_deg: f32,
        #[serde(default = "default_slices")]
        segments: u32,
        #[serde(default = "default_sides")]
        sides: u32,
    },
}

fn default_stacks() -> u32 {
    12
}
fn default_slices() -> u32 {
    24
}
fn default_sides() -> u32 {
    8
}
fn default_arc() -> f32 {
    360.0
}
fn yes() -> bool {
    true
}

/// Material overrides for the six faces of a box, by the axis direction each face looks along
/// from outside: `left` −x, `right` +x, `bottom` −y, `top` +y, `back` −z, `front` +z.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxFaces {
    pub left: Option<String>,
    pub right: Option<String>,
    pub bottom: Option<String>,
    pub top: Option<String>,
    pub back: Option<String>,
    pub front: Option<String>,
    /// Leave these faces out (e.g. `["front"]` for a Cornell box open toward the camera).
    #[serde(default)]
    pub omit: Vec<String>,
}

/// Object-to-world placement: scale, then rotate about x, y, z (degrees), then translate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Transform {
    pub translate: [f32; 3],
    pub rotate_deg: [f32; 3],
    pub scale: [f32; 3],
}

impl Default for Transform {
    fn default() -> Self {
        Transform {
            translate: [0.0; 3],
            rotate_deg: [0.0; 3],
            scale: [1.0; 3],
        }
    }
}

impl Transform {
    /// The affine map from object space to world space.
    pub fn world_from_object(&self) -> glam::Affine3A {
        let r = self.rotate_deg.map(f32::to_radians);
        glam::Affine3A::from_scale_rotation_translation(
            self.scale.into(),
            glam::Quat::from_euler(glam::EulerRot::ZYX, r[2], r[1], r[0]),
            self.translate.into(),
        )
    }
}

/// A pinhole camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDesc {
    pub name: String,
    pub position: [f32; 3],
    pub look_at: [f32; 3],
    #[serde(default = "default_up")]
    pub up: [f32; 3],
    /// Vertical field of view, degrees, in (0, 180).
    #[serde(default = "default_fov")]
    pub fov_deg: f32,
}

fn default_up() -> [f32; 3] {
    [0.0, 1.0, 0.0]
}
fn default_fov() -> f32 {
    40.0
}
