//! The editable scene description: what a user writes in a scene file (TOML or JSON, one serde
//! model), or what code builds. It is plain data; [`crate::prepared`] turns it into geometry.

pub mod builtin;
pub mod description;
pub mod load;
pub mod office;
pub mod primitives;
pub mod validate;

pub use description::*;
pub use load::{
    GltfSource, Loaded, gltf_sources, load_file, load_file_with_warnings, parse_json, parse_toml, resolve_meshes,
};

impl crate::photometry::Units {
    /// The units of a scene: photometric when it gives any light or emitter in lumens, candela or
    /// lm/m², radiometric otherwise. (Here rather than in [`crate::photometry`], which sits below
    /// the scene stage.)
    pub fn of(desc: &SceneDescription) -> Self {
        if desc.is_photometric() {
            Self::Photometric
        } else {
            Self::Radiometric
        }
    }
}
