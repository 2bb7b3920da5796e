//! Reading scene files: TOML or JSON (the same serde model), with errors that name the file,
//! the line and column, and the object.

use std::path::{Path, PathBuf};

use toml::de::{DeTable, DeValue};

use super::description::SceneDescription;
use super::validate::{self, PathError, Segment};
use crate::error::{Location, SceneError};

/// Reads and checks a scene file; the format follows the extension (`.toml` or `.json`).
pub fn load_file(path: &Path) -> Result<SceneDescription, SceneError> {
    let source = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    match path.extension().and_then(|e| e.to_str()) {
        Some("json") => parse_json(&source, Some(path)),
        _ => parse_toml(&source, Some(path)),
    }
}

/// Parses and checks a TOML scene.
pub fn parse_toml(source: &str, file: Option<&Path>) -> Result<SceneDescription, SceneError> {
    let desc: SceneDescription = toml::from_str(source).map_err(|e| SceneError::Syntax {
        location: Location {
            file: file.map(Path::to_path_buf),
            line_column: e.span().map(|s| line_column(source, s.start)),
            object: None,
        },
        message: e.message().trim_end().to_string(),
    })?;
    validate::check(&desc).map_err(|e| {
        let offset = toml_offset(source, &e);
        invalid(e, file.map(Path::to_path_buf), offset.map(|o| line_column(source, o)))
    })?;
    Ok(desc)
}

/// Parses and checks a JSON scene. Syntax errors carry a line and column; value errors name the
/// object path.
pub fn parse_json(source: &str, file: Option<&Path>) -> Result<SceneDescription, SceneError> {
    let desc: SceneDescription = serde_json::from_str(source).map_err(|e| SceneError::Syntax {
        location: Location {
            file: file.map(Path::to_path_buf),
            line_column: Some((e.line(), e.column())),
            object: None,
        },
        message: strip_json_position(&e.to_string()),
    })?;
    validate::check(&desc).map_err(|e| invalid(e, file.map(Path::to_path_buf), None))?;
    Ok(desc)
}

/// Checks a scene built in code (no file, so locations are object paths).
pub fn check_description(desc: &SceneDescription) -> Result<validate::Checked, SceneError> {
    validate::check(desc).map_err(|e| invalid(e, None, None))
}

fn invalid(e: PathError, file: Option<PathBuf>, line_column: Option<(usize, usize)>) -> SceneError {
    SceneError::Invalid {
        location: Location {
            file,
            line_column,
            object: Some(e.describe()),
        },
        kind: e.kind,
    }
}

/// serde_json appends " at line L column C" to its messages; the location says it already.
fn strip_json_position(message: &str) -> String {
    match message.rfind(" at line ") {
        Some(i) => message[..i].to_string(),
        None => message.to_string(),
    }
}

/// Byte offset of the value a path points to, following the path as far as the document goes.
fn toml_offset(source: &str, error: &PathError) -> Option<usize> {
    let root = DeTable::parse(source).ok()?;
    let root_span = root.span();
    let mut value = DeValue::Table(root.into_inner());
    let mut offset = None;
    for segment in &error.path.0 {
        let next = match segment {
            Segment::Key(k) => value.get(*k),
            Segment::Index(i) => value.get(*i),
        };
        match next {
            Some(v) => {
                offset = Some(v.span().start);
                value = v.get_ref().clone();
            }
            None => break,
        }
    }
    offset.or(Some(root_span.start))
}

/// 1-based line and column (in characters) of a byte offset.
fn line_column(source: &str, offset: usize) -> (usize, usize) {
    let before = &source[..offset.min(source.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_column_counts_from_one() {
        assert_eq!(line_column("ab\ncd", 0), (1, 1));
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
    }
}
