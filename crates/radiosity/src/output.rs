//! Checks on an output path made before any long work: a known extension, a folder that
//! exists, and not one of the inputs (so `solve s.toml -o s.toml` cannot replace the scene).

use std::path::{Path, PathBuf};

/// Why an output path is refused.
#[derive(Debug, thiserror::Error)]
pub enum OutputPathError {
    #[error("{file}: unsupported extension for {what} (use {expected})", file = .file.display())]
    Extension {
        file: PathBuf,
        what: &'static str,
        expected: String,
    },
    #[error("{file}: folder {dir} does not exist", file = .file.display(), dir = .dir.display())]
    NoFolder { file: PathBuf, dir: PathBuf },
    #[error("{file}: is an input of this command; writing it would replace it", file = .file.display())]
    IsInput { file: PathBuf },
}

/// Image outputs: 8-bit sRGB PNG, linear EXR and HDR.
pub const IMAGE_EXTENSIONS: &[&str] = &["png", "exr", "hdr"];
/// Baked exports: binary glTF, PLY, and the scene as OBJ.
pub const EXPORT_EXTENSIONS: &[&str] = &["glb", "ply", "obj"];

/// Checks that `path` ends in one of `extensions` (any case; empty: any), that its folder
/// exists, and that it is none of `inputs`.
pub fn check(path: &Path, what: &'static str, extensions: &[&str], inputs: &[&Path]) -> Result<(), OutputPathError> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    if !extensions.is_empty() && !ext.is_some_and(|e| extensions.contains(&e.as_str())) {
        return Err(OutputPathError::Extension {
            file: path.to_path_buf(),
            what,
            expected: extensions
                .iter()
                .map(|e| format!(".{e}"))
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(OutputPathError::NoFolder {
            file: path.to_path_buf(),
            dir: dir.to_path_buf(),
        });
    }
    let same = |input: &Path| match (std::fs::canonicalize(path), std::fs::canonicalize(input)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if inputs.iter().any(|i| same(i)) {
        return Err(OutputPathError::IsInput {
            file: path.to_path_buf(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_bad_extension_missing_folder_and_the_input() {
        let dir = std::env::temp_dir().join(format!("radiosity-output-check-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let scene = dir.join("s.toml");
        std::fs::write(&scene, "").unwrap();
        assert!(check(&dir.join("a.png"), "an image", IMAGE_EXTENSIONS, &[&scene]).is_ok());
        assert!(check(&dir.join("a.PNG"), "an image", IMAGE_EXTENSIONS, &[]).is_ok());
        assert!(matches!(
            check(&dir.join("a.jpg"), "an image", IMAGE_EXTENSIONS, &[]),
            Err(OutputPathError::Extension { .. })
        ));
        assert!(matches!(
            check(&dir.join("nodir/a.png"), "an image", IMAGE_EXTENSIONS, &[]),
            Err(OutputPathError::NoFolder { .. })
        ));
        // The same file by another spelling of its path.
        let other = dir.join(".").join("s.toml");
        assert!(matches!(
            check(&other, "a solution", &[], &[&scene]),
            Err(OutputPathError::IsInput { .. })
        ));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
