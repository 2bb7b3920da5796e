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

/// `(name, one-line description)` of the generated built-in scenes, which take a size.
pub const GENERATED_SCENES: &[(&str, &str)] = &[(
    "office",
    "generated office: a grid of desks, chairs and shelves (boxes) under ceiling panels; --size N elements (default 10000)",
)];

/// A built-in scene by name; generated scenes at their default size.
pub fn builtin(name: &str) -> Result<SceneDescription, SceneError> {
    builtin_sized(name, None)
}

/// A built-in scene by name, with the size of a generated scene (target element count).
/// A size for a scene that is not generated is refused.
pub fn builtin_sized(name: &str, size: Option<usize>) -> Result<SceneDescription, SceneError> {
    if name == "office" {
        return super::office::office(size.unwrap_or(super::office::DEFAULT_SIZE));
    }
    if size.is_some() {
        return Err(SceneError::NotGenerated {
            name: name.to_string(),
            generated: GENERATED_SCENES.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
        });
    }
    let (_, source, _) =
        BUILTIN_SCENES
            .iter()
            .find(|(n, _, _)| *n == name)
            .ok_or_else(|| SceneError::UnknownBuiltin {
                name: name.to_string(),
                known: BUILTIN_SCENES
                    .iter()
                    .map(|(n, _, _)| *n)
                    .chain(GENERATED_SCENES.iter().map(|(n, _)| *n))
                    .collect::<Vec<_>>()
                    .join(", "),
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
    fn sizes_go_to_generated_scenes_only() {
        assert!(builtin_sized("office", Some(2_000)).is_ok());
        let e = builtin_sized("cornell-box", Some(2_000)).unwrap_err();
        assert!(matches!(e, SceneError::NotGenerated { .. }), "{e}");
        assert!(e.to_string().contains("office"), "{e}");
    }

    #[test]
    fn unknown_builtin_lists_the_known_ones() {
        let e = builtin("nope").unwrap_err().to_string();
        assert!(e.contains("cornell-box") && e.contains("mug-in-a-box"), "{e}");
    }
}
