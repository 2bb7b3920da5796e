//! The prepared scene: world-space planar convex surfaces with resolved materials, triangles
//! for ray casting with their BVH, and cameras. Built once from a [`SceneDescription`]; read-only
//! afterwards. It holds no settings: each later stage takes its own.

use std::sync::OnceLock;

use glam::Vec3;

use crate::color::Rgb;
use crate::error::SceneError;
use crate::geometry;
use crate::ray::{self, RayBackend, RayCaster, Triangle, shaft::Blockers};
use crate::scene::{LightDesc, LightOutput, SceneDescription, load::check_description};

pub use crate::photometry::SpotCone;

/// Index of a material in [`PreparedScene::materials`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MaterialId(pub u32);

/// Index of a surface in [`PreparedScene::surfaces`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SurfaceId(pub u32);

/// A Lambertian material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Diffuse reflectance ρ, each channel in [0, 1).
    pub reflectance: Rgb,
    /// Radiant exitance E, W/m².
    pub emission: Rgb,
    /// Phong highlight strength and exponent (ray-traced passes).
    pub specular: f32,
    pub specular_exponent: f32,
    /// Mirror reflectance (ray-traced passes).
    pub mirror: Rgb,
    /// Dielectric transmittance and index of refraction (ray-traced passes).
    pub transmission: Rgb,
    pub ior: f32,
    /// Constant-ambient coefficient (Whitted mode's scanline look).
    pub ambient: f32,
}

impl Material {
    /// Whether the material scatters any light specularly (mirror, glass or highlight).
    pub fn is_specular(&self) -> bool {
        self.mirror.max_element() > 0.0 || self.transmission.max_element() > 0.0
    }
}

/// A point light, or a spot light when `spot` is set.
#[derive(Clone, Debug, PartialEq)]
pub struct PointLight {
    pub name: String,
    pub position: Vec3,
    /// Emitted power, W per channel.
    pub power: Rgb,
    /// Radiant intensity on the axis (everywhere for a point light), W/sr.
    pub intensity: Rgb,
    pub spot: Option<SpotCone>,
    /// An IES LM-63 luminaire: `intensity` is then the radiant intensity of one candela of
    /// its colour, W/sr per cd, and the file's table scales it per direction.
    pub ies: Option<std::sync::Arc<crate::photometry::ies::IesLight>>,
}

impl PointLight {
    /// Radiant intensity toward the unit direction `dir` from the light, W/sr.
    pub fn intensity_toward(&self, dir: Vec3) -> Rgb {
        self.intensity * self.profile(dir)
    }

    /// `intensity`'s factor toward the unit direction `dir`: 1 for a point light, the cone's
    /// profile in [0, 1] for a spot, the table's candela for an IES luminaire.
    pub fn profile(&self, dir: Vec3) -> f32 {
        match (&self.spot, &self.ies) {
            (_, Some(ies)) => ies.candela(dir),
            (Some(cone), None) => cone.profile(dir),
            (None, None) => 1.0,
        }
    }

    /// An IES luminaire at `position` aimed along `aim`, turned `rotation_deg` about it, of
    /// colour `color`: power from the table's lumens ([`crate::photometry::ies::IesProfile::lumens`]).
    pub fn ies(name: &str, position: Vec3, light: crate::photometry::ies::IesLight, color: [f32; 3]) -> Self {
        let per_candela = crate::photometry::radiometric(1.0, color);
        PointLight {
            name: name.to_string(),
            position,
            power: per_candela * light.profile.lumens() as f32,
            intensity: per_candela,
            spot: None,
            ies: Some(std::sync::Arc::new(light)),
        }
    }
}

/// One planar convex polygon, front side toward `normal`.
#[derive(Clone, Debug)]
pub struct Surface {
    pub vertices: Vec<Vec3>,
    pub normal: Vec3,
    /// m².
    pub area: f32,
    pub material: MaterialId,
    /// Name of the object it came from.
    pub object: String,
}

/// A pinhole camera in world space.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    pub name: String,
    pub position: Vec3,
    pub look_at: Vec3,
    pub up: Vec3,
    /// Vertical field of view, degrees.
    pub fov_deg: f32,
}

/// The prepared scene.
pub struct PreparedScene {
    pub materials: Vec<Material>,
    pub surfaces: Vec<Surface>,
    pub cameras: Vec<Camera>,
    pub lights: Vec<PointLight>,
    /// Fan triangulation of the surfaces, in surface order.
    pub triangles: Vec<Triangle>,
    /// The surface each triangle belongs to.
    pub triangle_surface: Vec<SurfaceId>,
    /// Ray caster over `triangles`.
    pub caster: Box<dyn RayCaster>,
    /// Axis-aligned bounds `(min, max)`, m.
    pub bounds: (Vec3, Vec3),
    /// Whether the description gave any output in lm, cd or lm/m² (results are then in lux).
    pub photometric: bool,
    /// The surfaces under a BVH for shaft culling, built on first use.
    blockers: OnceLock<Blockers>,
}

impl PreparedScene {
    /// Checks and prepares a description with the default ray backend ([`RayBackend::DEFAULT`]).
    pub fn new(desc: &SceneDescription) -> Result<Self, PrepareError> {
        Self::with_backend(desc, RayBackend::DEFAULT)
    }

    /// Checks and prepares a description with a chosen ray backend.
    pub fn with_backend(desc: &SceneDescription, backend: RayBackend) -> Result<Self, PrepareError> {
        let checked = check_description(desc)?;
        let materials: Vec<Material> = desc
            .materials
            .iter()
            .map(|m| Material {
                name: m.name.clone(),
                reflectance: m.reflectance.into(),
                emission: m.radiant_emission().into(),
                specular: m.specular,
                specular_exponent: m.specular_exponent,
                mirror: m.mirror.into(),
                transmission: m.transmission.into(),
                ior: m.ior,
                ambient: m.ambient,
            })
            .collect();
        let surfaces: Vec<Surface> = checked
            .polygons
            .into_iter()
            .map(|p| Surface {
                area: geometry::area(&p.vertices),
                normal: p.normal,
                material: MaterialId(p.material as u32),
                object: desc.objects[p.object]
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("object #{}", p.object + 1)),
                vertices: p.vertices,
            })
            .collect();
        let mut triangles = Vec::new();
        let mut triangle_surface = Vec::new();
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for (s, surface) in surfaces.iter().enumerate() {
            let v = &surface.vertices;
            for p in v {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
            for i in 1..v.len() - 1 {
                triangles.push(Triangle {
                    a: v[0],
                    b: v[i],
                    c: v[i + 1],
                });
                triangle_surface.push(SurfaceId(s as u32));
            }
        }
        let caster = ray::build(backend, &triangles)?;
        let cameras = desc
            .cameras
            .iter()
            .map(|c| Camera {
                name: c.name.clone(),
                position: c.position.into(),
                look_at: c.look_at.into(),
                up: c.up.into(),
                fov_deg: c.fov_deg,
            })
            .collect();
        let lights = desc
            .lights
            .iter()
            .map(prepare_light)
            .collect::<Result<_, SceneError>>()?;
        Ok(PreparedScene {
            materials,
            surfaces,
            cameras,
            lights,
            triangles,
            triangle_surface,
            caster,
            bounds: (lo, hi),
            photometric: desc.is_photometric(),
            blockers: OnceLock::new(),
        })
    }

    /// The material of a surface.
    pub fn material(&self, s: SurfaceId) -> &Material {
        &self.materials[self.surfaces[s.0 as usize].material.0 as usize]
    }

    /// Length of the bounding box's diagonal, m: the scale for ray offsets.
    pub fn scale(&self) -> f32 {
        (self.bounds.1 - self.bounds.0).length().max(1e-6)
    }

    /// How far a ray starts off the surface it leaves, m: 1e-5 of [`scale`](Self::scale), so it
    /// does not hit that surface again. Every stage that casts rays offsets them by this.
    pub fn ray_offset(&self) -> f32 {
        1e-5 * self.scale()
    }

    /// The surfaces under a BVH for shaft queries ([`crate::ray::shaft`]), built on first use.
    pub fn blockers(&self) -> &Blockers {
        self.blockers
            .get_or_init(|| Blockers::new(self.surfaces.iter().map(|s| (s.vertices.as_slice(), s.normal))))
    }

    /// Total emitted power Σ E·A of the surfaces plus the lights' power, W per channel.
    pub fn emitted_power(&self) -> Rgb {
        self.surfaces
            .iter()
            .map(|s| self.materials[s.material.0 as usize].emission * s.area)
            .sum::<Rgb>()
            + self.lights.iter().map(|l| l.power).sum::<Rgb>()
    }
}

fn prepare_light(desc: &LightDesc) -> Result<PointLight, SceneError> {
    if let LightDesc::Point {
        name,
        position,
        color,
        ies,
        look_at,
        rotation_deg,
        ies_data,
        ..
    } = desc
        && desc.is_ies()
    {
        use crate::photometry::ies;
        let err = |source| SceneError::Ies {
            light: name.clone(),
            source,
        };
        // Loaded scenes carry the text; one built in code may name a file (relative to the
        // working directory).
        let profile = match (ies_data, ies) {
            (Some(text), _) => {
                let label = std::path::PathBuf::from(ies.as_deref().unwrap_or("ies_data"));
                let no_files = |p: &std::path::Path| {
                    Err(std::io::Error::other(format!(
                        "{}: `ies_data` must include its tilt data (TILT=INCLUDE)",
                        p.display()
                    )))
                };
                ies::parse(text, &label, &no_files).map_err(err)?
            }
            (None, Some(file)) => ies::load(std::path::Path::new(file)).map_err(err)?,
            (None, None) => unreachable!("is_ies"),
        };
        let position = Vec3::from(*position);
        let aim = look_at.map_or(-Vec3::Y, |t| Vec3::from(t) - position);
        let placed = ies::IesLight::new(profile, aim, rotation_deg.unwrap_or(0.0));
        return Ok(PointLight::ies(
            name,
            position,
            placed,
            color.unwrap_or(crate::photometry::WHITE),
        ));
    }
    // Power and on-axis intensity are related by the solid angle the light fills (weighted by
    // its profile): 4π sr for a point light.
    let (position, spot) = match desc {
        LightDesc::Point { position, .. } => (position, None),
        LightDesc::Spot {
            position,
            look_at,
            cone_deg,
            falloff_deg,
            ..
        } => (
            position,
            Some(SpotCone {
                axis: (Vec3::from(*look_at) - Vec3::from(*position)).normalize(),
                cos_cone: cone_deg.to_radians().cos(),
                cos_falloff: falloff_deg.unwrap_or(*cone_deg).to_radians().cos(),
            }),
        ),
    };
    let solid_angle = spot.map_or(4.0 * std::f32::consts::PI, |c| c.solid_angle());
    let (power, intensity) = match desc.output() {
        LightOutput::Power(p) => (Rgb::from(p), Rgb::from(p) / solid_angle),
        LightOutput::Intensity(i) => (Rgb::from(i) * solid_angle, Rgb::from(i)),
    };
    Ok(PointLight {
        name: desc.name().to_string(),
        position: (*position).into(),
        power,
        intensity,
        spot,
        ies: None,
    })
}

/// Errors preparing a scene: a bad scene, or a ray backend that cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Ray(#[from] ray::RayError),
}
