//! Sets `RHINOMORPH_SOURCE_ID`: a 64-bit FNV-1a digest of the sources the
//! binary is built from (`src/`, the embedded demo study, `Cargo.toml`,
//! `Cargo.lock`). It salts the stage cache (`pipeline::cache`), so a build
//! whose code differs never reuses entries another build wrote, even at the
//! same crate version.
use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    let mut paths = Vec::new();
    files(Path::new("src"), &mut paths);
    for f in ["analyses/demo.toml", "Cargo.toml", "Cargo.lock"] {
        paths.push(PathBuf::from(f));
    }
    paths.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h ^= u64::from(*b);
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for p in &paths {
        // Path separators normalised so that the id does not depend on the OS.
        eat(p.to_string_lossy().replace('\\', "/").as_bytes());
        eat(&[0]);
        eat(&std::fs::read(p).unwrap_or_default());
        eat(&[0]);
    }
    println!("cargo:rustc-env=RHINOMORPH_SOURCE_ID={h:016x}");
    for p in ["src", "analyses/demo.toml", "Cargo.toml", "Cargo.lock"] {
        println!("cargo:rerun-if-changed={p}");
    }
}
