//! The editable scene description: what a user writes in a scene file (TOML or JSON, one serde
//! model), or what code builds. It is plain data; [`crate::prepared`] turns it into geometry.

pub mod builtin;
pub mod description;
pub mod load;
pub mod office;
pub mod primitives;
pub mod validate;

pub use description::*;
pub use load::{Loaded, load_file, load_file_with_warnings, parse_json, parse_toml, resolve_meshes};
