//! Shared by the fuzz targets: the readers take paths, so each input is
//! written to a scratch file (in /dev/shm when present) with the extension
//! the reader dispatches on, then read with small limits.

use rhinomorph::io::ReadLimits;
use std::path::PathBuf;

/// Limits small enough that a claimed size is refused quickly.
pub fn limits() -> ReadLimits {
    ReadLimits {
        max_voxels: 1 << 22,
        max_header_bytes: 1 << 16,
    }
}

/// Writes `data` to a per-process scratch file named `case.<ext>`.
pub fn scratch(ext: &str, data: &[u8]) -> PathBuf {
    let root = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let dir = root.join(format!("rhinomorph-cargo-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(format!("case.{ext}"));
    std::fs::write(&p, data).unwrap();
    p
}

/// Checks the rule every reader follows: an error names the file.
pub fn names_file<E: std::fmt::Display>(r: Result<(), E>, p: &std::path::Path) {
    if let Err(e) = r {
        let msg = e.to_string();
        let dir = p.parent().unwrap().to_string_lossy().to_string();
        assert!(msg.contains(&dir), "error does not name the file: {msg}");
    }
}
