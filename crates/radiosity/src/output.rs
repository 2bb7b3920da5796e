//! Everything about output files: checks on an output path made before any long work (a known
//! extension, a folder that exists, and not one of the inputs, so `solve s.toml -o s.toml`
//! cannot replace the scene), and [`write_atomically`], the one writer every output goes
//! through, so that a failed write leaves the previous file exactly as it was.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// The suffix of the temporary files [`write_atomically`] writes beside a target:
/// `.NAME.PID.N.radiosity-tmp`.
pub const TEMP_SUFFIX: &str = ".radiosity-tmp";

/// Temporary files being written now, for [`remove_temp_files`].
static LIVE_TEMPS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
static NEXT_TEMP: AtomicU64 = AtomicU64::new(0);
/// Set by [`remove_temp_files`]: the process is ending, no new temporary file may be made.
static CLOSING: AtomicBool = AtomicBool::new(false);

/// Removes the temporary files of writes still in progress, and makes later writes fail
/// before they create one. For a handler that is about to end the process (Ctrl-C, SIGTERM)
/// and runs on a thread of its own (as `ctrlc`'s and the CLI's do), not in a signal handler:
/// it waits for a writer's brief hold of the list. Without it, an interrupted write leaves its
/// temporary file behind (the next write to the same target removes it, see
/// [`write_atomically`]).
pub fn remove_temp_files() {
    CLOSING.store(true, Ordering::SeqCst);
    remove_temp_files_under(Path::new(""));
}

/// [`remove_temp_files`] for the temporary files under `dir` (all of them for an empty path).
fn remove_temp_files_under(dir: &Path) {
    let mut live = LIVE_TEMPS.lock().unwrap_or_else(|e| e.into_inner());
    live.retain(|tmp| {
        if tmp.starts_with(dir) {
            let _ = std::fs::remove_file(tmp);
            false
        } else {
            true
        }
    });
}

/// Creates the temporary file and lists it, under the list's lock, so that
/// [`remove_temp_files`] either removes it or runs first and refuses it.
fn create_registered(tmp: &Path) -> std::io::Result<std::fs::File> {
    let mut live = LIVE_TEMPS.lock().unwrap_or_else(|e| e.into_inner());
    if CLOSING.load(Ordering::SeqCst) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::Interrupted,
            "the process is ending",
        ));
    }
    let file = std::fs::OpenOptions::new().write(true).create_new(true).open(tmp)?;
    live.push(tmp.to_path_buf());
    Ok(file)
}

fn unregister(tmp: &Path) {
    let mut live = LIVE_TEMPS.lock().unwrap_or_else(|e| e.into_inner());
    live.retain(|p| p != tmp);
}

/// Writes a file the way a database would: `write` fills a buffered temporary file in the
/// target's own folder; every write, the flush and an fsync are checked; the temporary file is
/// then renamed over the target (a reader sees the old file or the whole new one, never a
/// part) and the folder synced. On any error the temporary file is removed and the target is
/// left exactly as it was.
///
/// A symbolic link is followed: the file it points to is replaced and the link kept. A target
/// that exists but is not a regular file (`/dev/null`, `/dev/stdout`, a FIFO) cannot be
/// replaced by a rename, so it is written in place, every error still checked.
///
/// Temporary files left by a process that was killed during a write (SIGKILL, or a signal
/// without [`remove_temp_files`]) are removed by the next write to the same target.
pub fn write_atomically<F>(path: &Path, write: F) -> std::io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    // Follow symbolic links to the file they name (a dangling link: to the file it would make).
    let target = resolve_links(path);
    if let Ok(meta) = std::fs::metadata(&target)
        && !meta.is_file()
    {
        if meta.is_dir() {
            return Err(std::io::Error::new(std::io::ErrorKind::IsADirectory, "is a folder"));
        }
        let file = std::fs::OpenOptions::new().write(true).open(&target)?;
        let mut out = std::io::BufWriter::new(file);
        write(&mut out)?;
        out.flush()?;
        return Ok(());
    }
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    sweep_stale_temps(&dir, &name);
    let tmp = dir.join(format!(
        ".{name}.{}.{}{TEMP_SUFFIX}",
        std::process::id(),
        NEXT_TEMP.fetch_add(1, Ordering::Relaxed)
    ));
    let file = create_registered(&tmp)?;
    let result = (|| {
        let mut out = std::io::BufWriter::new(file);
        write(&mut out)?;
        out.flush()?;
        let file = out.into_inner().map_err(|e| e.into_error())?;
        // Keep the permissions of the file being replaced.
        if let Ok(meta) = std::fs::metadata(&target) {
            file.set_permissions(meta.permissions())?;
        }
        file.sync_all()?;
        drop(file);
        std::fs::rename(&tmp, &target)?;
        // Make the rename itself durable where the platform allows syncing a folder.
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    unregister(&tmp);
    result
}

/// [`write_atomically`] of bytes already in memory.
pub fn write_bytes_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomically(path, |out| out.write_all(bytes))
}

/// `path` with every symbolic link along it followed (at most 40, like the kernel); where a
/// link dangles, the path it names.
fn resolve_links(path: &Path) -> PathBuf {
    let mut current = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::read_link(&current) {
            Ok(next) => {
                current = match current.parent() {
                    Some(dir) if next.is_relative() => dir.join(next),
                    _ => next,
                };
            }
            Err(_) => break,
        }
    }
    current
}

/// Removes `.NAME.PID.N.radiosity-tmp` (and older `.NAME.PID.tmp`) files in `dir` whose process is gone (Linux, where
/// `/proc` tells; elsewhere nothing is removed).
fn sweep_stale_temps(dir: &Path, name: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let prefix = format!(".{name}.");
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(rest) = file_name
            .to_str()
            .and_then(|f| f.strip_prefix(&prefix))
            // Also the `.NAME.PID.tmp` of versions before this suffix.
            .and_then(|f| f.strip_suffix(TEMP_SUFFIX).or_else(|| f.strip_suffix(".tmp")))
        else {
            continue;
        };
        let Some(pid) = rest.split('.').next().and_then(|p| p.parse::<u32>().ok()) else {
            continue;
        };
        if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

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
/// Exports: baked binary glTF and PLY, and the scene as OBJ or as a Mitsuba 3 XML scene.
pub const EXPORT_EXTENSIONS: &[&str] = &["glb", "ply", "obj", "xml"];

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

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("radiosity-output-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// The names in `dir` that look like temporary files of [`write_atomically`].
    fn temps(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(TEMP_SUFFIX) || n.ends_with(".tmp"))
            .collect()
    }

    #[test]
    fn a_write_that_fails_midway_keeps_the_old_file_and_no_temp() {
        let dir = temp_dir("fail");
        let path = dir.join("keep.png");
        std::fs::write(&path, b"the good old file").unwrap();
        let result = write_atomically(&path, |out| {
            out.write_all(&[0u8; 100_000])?;
            Err(std::io::Error::other("injected failure"))
        });
        assert_eq!(result.unwrap_err().to_string(), "injected failure");
        assert_eq!(std::fs::read(&path).unwrap(), b"the good old file");
        assert!(temps(&dir).is_empty(), "{:?}", temps(&dir));
        // A write that succeeds replaces it whole.
        write_bytes_atomically(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert!(temps(&dir).is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_symlink_is_followed_and_kept_and_a_device_is_written_in_place() {
        let dir = temp_dir("link");
        let real = dir.join("real.csv");
        let link = dir.join("link.csv");
        std::fs::write(&real, b"old").unwrap();
        std::os::unix::fs::symlink(&real, &link).unwrap();
        write_bytes_atomically(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read(&real).unwrap(), b"new");
        // `/dev/full` accepts the open and fails the write (ENOSPC): an error, nothing left.
        if Path::new("/dev/full").exists() {
            let full = dir.join("full.png");
            std::os::unix::fs::symlink("/dev/full", &full).unwrap();
            let err = write_bytes_atomically(&full, &[1u8; 10_000]).unwrap_err();
            assert_eq!(err.raw_os_error(), Some(28), "{err}"); // ENOSPC on Linux
        }
        write_bytes_atomically(Path::new("/dev/null"), b"discarded").unwrap();
        assert!(temps(&dir).is_empty());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn temps_of_dead_processes_are_swept_by_the_next_write() {
        if !Path::new("/proc/self").exists() {
            eprintln!("skipped: no /proc to tell live processes");
            return;
        }
        let dir = temp_dir("sweep");
        let path = dir.join("x.radsol");
        // Process ids stay below 2²², the kernel's largest pid_max: 4294967294 is never alive.
        let stale = dir.join(format!(".x.radsol.4294967294.0{TEMP_SUFFIX}"));
        let legacy = dir.join(".x.radsol.4294967294.tmp");
        let other = dir.join(format!(".y.radsol.4294967294.0{TEMP_SUFFIX}"));
        for p in [&stale, &legacy, &other] {
            std::fs::write(p, b"partial").unwrap();
        }
        write_bytes_atomically(&path, b"done").unwrap();
        assert!(!stale.exists() && !legacy.exists());
        // Another target's temporary file is that target's business.
        assert!(other.exists());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn remove_temp_files_removes_the_live_ones() {
        let dir = temp_dir("live");
        let path = dir.join("a.hdr");
        let mut seen = Vec::new();
        let _ = write_atomically(&path, |out| {
            out.write_all(b"partial")?;
            out.flush()?;
            seen = temps(&dir);
            // What a signal handler does before the process ends (here only this test's, as
            // other tests write at the same time).
            remove_temp_files_under(&dir);
            Err(std::io::Error::other("interrupted"))
        });
        assert_eq!(seen.len(), 1, "{seen:?}");
        assert!(temps(&dir).is_empty());
        assert!(!path.exists());
        std::fs::remove_dir_all(&dir).ok();
    }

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
