//! Atomic file replacement: every file the workspace writes (retain files, reports,
//! summaries, CSV) goes through [`write_atomic`].
//!
//! # Guarantees
//! - The bytes go to a temporary file beside the target (`<name>.tmp`, same directory, so
//!   the same file system), which is `fsync`ed, renamed over the target, and then the
//!   directory is `fsync`ed so the rename itself is durable. POSIX `rename` replaces the
//!   directory entry atomically: after a crash or a kill at any moment the target is either
//!   the old file or the new one, never a mix.
//! - When a step fails the target is untouched (unless only the final directory `fsync`
//!   failed, after the rename) and the temporary file is removed; the error names the path
//!   that failed and the step.
//! - One writer per target at a time: two concurrent writers of the same path share the
//!   temporary name.
//!
//! File I/O is not for the scan's hot path; callers write between scans. Nothing here panics.

use std::io::Write as _;
use std::path::{Path, PathBuf};

/// The step of [`write_atomic`] that failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WriteStep {
    /// The target has no file name (e.g. `/` or `dir/..`).
    Name,
    /// Creating the temporary file.
    Create,
    /// Writing or `fsync`ing the temporary file.
    Write,
    /// Renaming the temporary file over the target.
    Rename,
    /// `fsync`ing the directory after the rename (the new file is in place, but its entry
    /// may not survive a power loss).
    SyncDir,
}

impl std::fmt::Display for WriteStep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            WriteStep::Name => "name a file to write",
            WriteStep::Create => "create the temporary file",
            WriteStep::Write => "write the temporary file",
            WriteStep::Rename => "rename the temporary file over the target",
            WriteStep::SyncDir => "sync the directory",
        })
    }
}

/// Why [`write_atomic`] failed: the path it failed on (the temporary file for
/// [`WriteStep::Create`] and [`WriteStep::Write`], the target for [`WriteStep::Name`] and
/// [`WriteStep::Rename`], the directory for [`WriteStep::SyncDir`]) and the I/O error.
#[derive(Debug, thiserror::Error)]
#[error("{}: cannot {step}", file.display())]
pub struct WriteError {
    /// The path the failing step worked on.
    pub file: PathBuf,
    /// The failing step.
    pub step: WriteStep,
    /// The I/O error.
    #[source]
    pub source: std::io::Error,
}

/// Replace the file at `path` with `bytes` atomically (see the module header).
///
/// # Errors
/// [`WriteError`] naming the path and the step that failed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let fail = |file: &Path, step| {
        let file = file.to_owned();
        move |source| WriteError { file, step, source }
    };
    let Some(name) = path.file_name() else {
        return Err(fail(path, WriteStep::Name)(std::io::Error::from(
            std::io::ErrorKind::InvalidInput,
        )));
    };
    let mut tmp_name = name.to_os_string();
    tmp_name.push(".tmp");
    let tmp = path.with_file_name(tmp_name);
    let mut file = std::fs::File::create(&tmp).map_err(fail(&tmp, WriteStep::Create))?;
    let written = file
        .write_all(bytes)
        .and_then(|()| file.sync_all())
        .map_err(fail(&tmp, WriteStep::Write));
    drop(file);
    if let Err(e) =
        written.and_then(|()| std::fs::rename(&tmp, path).map_err(fail(path, WriteStep::Rename)))
    {
        // The target is untouched; do not leave a partial temporary file behind either (a
        // failure to remove it is secondary to the error reported).
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(fail(dir, WriteStep::SyncDir))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("runtime-fsio-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch dir");
        dir
    }

    #[test]
    fn replaces_the_file_and_leaves_no_temporary() {
        let dir = scratch("replace");
        let file = dir.join("a.json");
        write_atomic(&file, b"old").expect("first write");
        write_atomic(&file, b"new contents").expect("second write");
        assert_eq!(std::fs::read(&file).expect("read"), b"new contents");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .expect("list")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, ["a.json"]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_missing_directory_is_an_error_naming_the_path_and_creates_nothing() {
        let dir = scratch("missing");
        let file = dir.join("no-such-dir").join("report.json");
        let e = write_atomic(&file, b"x").expect_err("no directory");
        assert_eq!(e.step, WriteStep::Create);
        assert_eq!(e.source.kind(), std::io::ErrorKind::NotFound);
        let message = e.to_string();
        assert!(
            message.starts_with(
                &dir.join("no-such-dir")
                    .join("report.json.tmp")
                    .display()
                    .to_string()
            ),
            "{message}"
        );
        assert!(!dir.join("no-such-dir").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_intact() {
        // The temporary name is taken by a directory, so creating the temporary file fails
        // (for every user, root included, unlike a read-only directory).
        let dir = scratch("blocked-tmp");
        let file = dir.join("weights.retain");
        write_atomic(&file, b"generation 1").expect("first write");
        std::fs::create_dir(dir.join("weights.retain.tmp")).expect("block the temporary");
        let e = write_atomic(&file, b"generation 2").expect_err("blocked");
        assert_eq!(e.step, WriteStep::Create);
        assert_eq!(e.file, dir.join("weights.retain.tmp"));
        assert_eq!(std::fs::read(&file).expect("read"), b"generation 1");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_failed_rename_leaves_the_target_and_removes_the_temporary() {
        // The target is a directory with an entry: no file can be renamed over it.
        let dir = scratch("blocked-target");
        let target = dir.join("out");
        std::fs::create_dir(&target).expect("target dir");
        std::fs::write(target.join("keep"), b"kept").expect("entry");
        let e = write_atomic(&target, b"x").expect_err("rename over a directory");
        assert_eq!(e.step, WriteStep::Rename);
        assert_eq!(e.file, target);
        assert!(e.to_string().starts_with(&target.display().to_string()));
        assert_eq!(std::fs::read(target.join("keep")).expect("read"), b"kept");
        assert!(!dir.join("out.tmp").exists(), "temporary file left behind");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_path_without_a_file_name_is_refused() {
        let e = write_atomic(Path::new("/"), b"x").expect_err("no name");
        assert_eq!(e.step, WriteStep::Name);
        assert_eq!(e.source.kind(), std::io::ErrorKind::InvalidInput);
    }
}
