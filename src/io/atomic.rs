//! Atomic output: every file is written to a temporary name in its target
//! directory and renamed into place, so a crash never leaves half a file.

use super::error::{FileError, FileResult, Problem};
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically, creating parent directories.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> FileResult<()> {
    write_with(path, |w| w.write_all(bytes))
}

/// Calls `fill` on a temporary file beside `path`, then renames it to `path`.
/// On error the temporary file is removed and `path` is left untouched.
pub fn write_with<F>(path: &Path, fill: F) -> FileResult<()>
where
    F: FnOnce(&mut std::io::BufWriter<&mut std::fs::File>) -> std::io::Result<()>,
{
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(|e| FileError::new(path, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(|e| FileError::new(path, e))?;
    {
        let mut w = std::io::BufWriter::new(tmp.as_file_mut());
        fill(&mut w).map_err(|e| FileError::new(path, e))?;
        w.flush().map_err(|e| FileError::new(path, e))?;
    }
    tmp.as_file()
        .sync_all()
        .map_err(|e| FileError::new(path, e))?;
    tmp.persist(path)
        .map_err(|e| FileError::new(path, Problem::Io(e.error)))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_no_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        let err = write_with(&target, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("disk full"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("out.csv"));
        assert!(!target.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        write_bytes(&target, b"whole").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"whole");
    }
}
