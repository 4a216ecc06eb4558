//! Atomic output: every file is written to a temporary name in its target
//! directory and renamed into place, so a crash never leaves half a file.

use super::error::{FileError, FileResult, Problem};
use std::io::Write;
use std::path::Path;

/// A temporary-file builder whose files get the mode of an ordinary file
/// (0666 less the umask, so usually 0644) instead of tempfile's private 0600:
/// the renamed output must be readable like any file the user writes.
pub fn file_builder<'a>() -> tempfile::Builder<'a, 'a> {
    let mut b = tempfile::Builder::new();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b
}

/// A temporary-folder builder with the mode of an ordinary folder (0777 less
/// the umask, usually 0755), for folders renamed into place (cache entries).
pub fn dir_builder<'a>() -> tempfile::Builder<'a, 'a> {
    let mut b = tempfile::Builder::new();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o777));
    }
    b
}

/// Whether `name` is a temporary name of this module's writers
/// (`.NAME.XXXXXX.tmp`) or of the NIfTI writer (`.rhinomorph-XXXXXX.nii[.gz]`).
pub fn is_temporary_name(name: &str) -> bool {
    name.starts_with('.')
        && (name.ends_with(".tmp")
            || (name.starts_with(".rhinomorph-")
                && (name.ends_with(".nii") || name.ends_with(".nii.gz"))))
}

/// Removes, under `dir` (recursively), the temporary files a killed writer
/// left (see [`is_temporary_name`]); returns how many. Another process
/// writing into the same folder at the same time would lose its temporary
/// files: one run per output folder.
pub fn remove_stale(dir: &Path) -> usize {
    let mut n = 0;
    let Ok(rd) = std::fs::read_dir(dir) else {
        return 0;
    };
    for e in rd.flatten() {
        let p = e.path();
        let Ok(t) = e.file_type() else { continue };
        if t.is_dir() {
            n += remove_stale(&p);
        } else if is_temporary_name(&e.file_name().to_string_lossy())
            && std::fs::remove_file(&p).is_ok()
        {
            n += 1;
        }
    }
    n
}

/// Writes `bytes` to `path` atomically, creating parent directories.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> FileResult<()> {
    write_with(path, |w| w.write_all(bytes))
}

/// Puts the file `src` at `dest` atomically, as a hard link when `src` and
/// `dest` share a file system (no second copy of the bytes on disk) and
/// otherwise as a copy. `src` must never be written in place afterwards
/// (every writer here replaces files by renaming, which leaves a linked
/// twin untouched).
pub fn link_or_copy(src: &Path, dest: &Path) -> FileResult<()> {
    let dir = match dest.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(|e| FileError::new(dest, e))?;
    if same_file(src, dest) {
        // Already linked (a rerun): renaming a link onto its twin would do
        // nothing and leave the temporary link behind.
        return Ok(());
    }
    let name = dest
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let linked = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .make_in(dir, |tmp| std::fs::hard_link(src, tmp));
    match linked {
        Ok(tmp) => tmp
            .persist(dest)
            .map(|_| ())
            .map_err(|e| FileError::new(dest, Problem::Io(e.error))),
        Err(_) => {
            let bytes = std::fs::read(src).map_err(|e| FileError::new(src, e))?;
            write_bytes(dest, &bytes)
        }
    }
}

/// Whether `a` and `b` name the same file (one inode on one device).
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(a), std::fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (a, b);
        false
    }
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
    let mut tmp = file_builder()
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
    fn a_linked_file_survives_its_twin_being_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let src = dir.path().join("cache/a.bin");
        write_bytes(&src, b"cached bytes").unwrap();
        let dest = dir.path().join("out/sub/a.bin");
        link_or_copy(&src, &dest).unwrap();
        assert_eq!(std::fs::read(&dest).unwrap(), b"cached bytes");
        // Replacing the output (as every writer here does) leaves the cache.
        write_bytes(&dest, b"new").unwrap();
        assert_eq!(std::fs::read(&src).unwrap(), b"cached bytes");
        // Again over an existing file, then over its own link (a rerun):
        // no temporaries left behind.
        link_or_copy(&src, &dest).unwrap();
        link_or_copy(&src, &dest).unwrap();
        assert_eq!(std::fs::read(&dest).unwrap(), b"cached bytes");
        assert_eq!(remove_stale(dir.path()), 0);
        #[cfg(unix)]
        {
            use std::os::unix::fs::MetadataExt;
            let (a, b) = (src.metadata().unwrap(), dest.metadata().unwrap());
            assert_eq!((a.dev(), a.ino()), (b.dev(), b.ino()), "a hard link");
        }
    }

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

    #[test]
    fn stale_temporaries_are_found_and_only_they() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("a/b")).unwrap();
        for f in [
            ".csa.csv.Ab12Cd.tmp",
            "a/b/.x.glb.zzzzzz.tmp",
            "a/.rhinomorph-q1w2e3.nii.gz",
        ] {
            std::fs::write(dir.path().join(f), b"half").unwrap();
        }
        for f in [
            "keep.tmp",
            ".hidden",
            "a/csa.csv",
            "a/b/.rhinomorph-notes.txt",
        ] {
            std::fs::write(dir.path().join(f), b"user").unwrap();
        }
        assert_eq!(remove_stale(dir.path()), 3);
        let mut left = Vec::new();
        for f in [
            "keep.tmp",
            ".hidden",
            "a/csa.csv",
            "a/b/.rhinomorph-notes.txt",
        ] {
            left.push(dir.path().join(f).exists());
        }
        assert_eq!(left, [true; 4]);
        assert_eq!(remove_stale(dir.path()), 0);
    }

    /// Outputs get the mode of an ordinary file (0666 & !umask), not 0600.
    #[cfg(unix)]
    #[test]
    fn written_files_have_the_mode_of_ordinary_files() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain");
        std::fs::write(&plain, b"x").unwrap();
        let atomic = dir.path().join("atomic");
        write_bytes(&atomic, b"x").unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&atomic), mode(&plain));
        assert_ne!(mode(&atomic), 0o600, "umask {:o}", mode(&plain));
        let d = dir_builder().tempdir_in(dir.path()).unwrap();
        let plain_dir = dir.path().join("plain_dir");
        std::fs::create_dir(&plain_dir).unwrap();
        assert_eq!(mode(d.path()), mode(&plain_dir));
    }
}
