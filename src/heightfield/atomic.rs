//! Atomic file replacement for every heightfield writer.

use super::HeightfieldError;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Write `bytes` to `path` through a temporary file in the same folder (flushed and
/// synced, then renamed over `path`), so `path` holds either its old or its new
/// contents, never a part. The temporary file is removed when anything fails.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), HeightfieldError> {
    write_atomic_with(path, |f| {
        f.write_all(bytes).map_err(|source| HeightfieldError::Io {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// `.<name>.<pid>.<ext>` beside `path` (in `.` for a bare name): where a write keeps
/// its temporary files. Errors for a path with no file name.
pub(crate) fn hidden_sibling(path: &Path, ext: &str) -> Result<PathBuf, HeightfieldError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().ok_or_else(|| {
        HeightfieldError::InvalidParameter(format!("{}: not a file name", path.display()))
    })?;
    Ok(dir.join(format!(
        ".{}.{}.{ext}",
        name.to_string_lossy(),
        std::process::id()
    )))
}

/// [`write_atomic`] for a writer that streams: `write` fills the temporary file (any
/// seeks allowed), which is then synced and renamed over `path`; on any error the
/// temporary file is removed and `path` keeps its old contents.
pub fn write_atomic_with<E: From<HeightfieldError>>(
    path: &Path,
    write: impl FnOnce(&mut std::fs::File) -> Result<(), E>,
) -> Result<(), E> {
    let err = |p: &Path| {
        let p = p.to_path_buf();
        move |source| HeightfieldError::Io { path: p, source }
    };
    let tmp = hidden_sibling(path, "tmp")?;
    let result: Result<(), E> = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(err(&tmp))?;
        write(&mut f)?;
        f.sync_all().map_err(err(&tmp))?;
        drop(f);
        std::fs::rename(&tmp, path).map_err(err(path))?;
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
