//! Built-in scenes, shipped as scene files in `scenes/` so they double as examples of the format.

use super::description::SceneDescription;
use super::load::parse_toml;
use crate::error::SceneError;

/// `(name, file contents, one-line description)` of every built-in scene.
pub const BUILTIN_SCENES: &[(&str, &str, &str)] = &[
    (
        "cornell-box",
        include_str!("../../scenes/cornell-box.toml"),
        "the Cornell box: published geometry, red and green walls, two blocks, a ceiling light",
    ),
    (
        "cornell-specular",
        include_str!("../../scenes/cornell-specular.toml"),
        "the Cornell box with a mirror block and a glass ball, for radiosity vs ray tracing",
    ),
    (
        "mug-in-a-box",
        include_str!("../../scenes/mug-in-a-box.toml"),
        "the lecture's POV-Ray scene: a mug in a box with a red, a yellow and four white walls",
    ),
];

/// A built-in scene by name.
pub fn builtin(name: &str) -> Result<SceneDescription, SceneError> {
    let (_, source, _) =
        BUILTIN_SCENES
            .iter()
            .find(|(n, _, _)| *n == name)
            .ok_or_else(|| SceneError::UnknownBuiltin {
                name: name.to_string(),
                known: BUILTIN_SCENES.iter().map(|(n, _, _)| *n).collect::<Vec<_>>().join(", "),
            })?;
    parse_toml(source, Some(std::path::Path::new(&format!("<built-in {name}>"))))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_scene_parses_and_checks() {
        for (name, _, _) in BUILTIN_SCENES {
            let scene = builtin(name).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(!scene.cameras.is_empty(), "{name} has a camera");
        }
    }

    #[test]
    fn unknown_builtin_lists_the_known_ones() {
        let e = builtin("nope").unwrap_err().to_string();
        assert!(e.contains("cornell-box") && e.contains("mug-in-a-box"), "{e}");
    }
}
