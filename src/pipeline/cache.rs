//! The stage cache of `rhinomorph run`: content-addressed entries under
//! `DIR/cache/<stage>/<key>/`.
//!
//! A key is the SHA-256 of everything the stage's result depends on — the
//! bytes of its input files (per-subject stages) or the keys of the entries
//! it reads (population stages), its parameters and the crate version — so a
//! parameter change recomputes exactly the stages that read it.
//!
//! An entry is a folder of files plus `manifest.json`, which lists every
//! file with its size and SHA-256 and carries the SHA-256 of that list. An
//! entry is built in a temporary folder beside its place and renamed into
//! place only when complete, so a run killed at any moment leaves either
//! no entry or a whole one (and, at worst, a `.tmp-*` folder that is never
//! read and is removed by the next run). Every file is checked against the
//! manifest when the entry is read: a missing, truncated or altered file
//! makes the entry corrupt — it is logged, deleted and recomputed, never
//! used.

use crate::io::atomic;
use anyhow::Context;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// The file in every entry listing its files and their checksums.
pub const MANIFEST: &str = "manifest.json";

/// Lower-case hex of a digest.
fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of bytes, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Builds a cache key from labelled parts (the label keeps `a`+`bc` apart
/// from `ab`+`c`).
#[derive(Clone)]
pub struct KeyBuilder(Sha256);

impl KeyBuilder {
    /// A key for `stage`, salted with the crate version and the digest of
    /// the sources it was built from (`build.rs`): a build whose code
    /// differs may compute differently, so it never reuses another build's
    /// entries.
    pub fn new(stage: &str) -> Self {
        let mut h = Sha256::new();
        h.update(b"rhinomorph-cache-v1\0");
        h.update(env!("CARGO_PKG_VERSION").as_bytes());
        h.update(b"\0");
        h.update(env!("RHINOMORPH_SOURCE_ID").as_bytes());
        h.update(b"\0");
        h.update(stage.as_bytes());
        h.update(b"\0");
        Self(h)
    }

    /// Adds a labelled text part.
    pub fn text(mut self, label: &str, value: &str) -> Self {
        self.0.update((label.len() as u64).to_le_bytes());
        self.0.update(label.as_bytes());
        self.0.update((value.len() as u64).to_le_bytes());
        self.0.update(value.as_bytes());
        self
    }

    /// Adds a labelled serialisable part (parameters) as JSON.
    pub fn json<T: Serialize>(self, label: &str, value: &T) -> Self {
        let v = serde_json::to_string(value).expect("parameters serialise");
        self.text(label, &v)
    }

    /// The key, lower-case hex.
    pub fn finish(self) -> String {
        hex(&self.0.finalize())
    }
}

/// One file of an entry.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct FileSum {
    /// Path relative to the entry folder, `/`-separated.
    pub path: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256, lower-case hex.
    pub sha256: String,
}

/// `manifest.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Manifest {
    key: String,
    files: Vec<FileSum>,
    /// SHA-256 of `key` and the JSON of `files`.
    checksum: String,
}

fn list_checksum(key: &str, files: &[FileSum]) -> String {
    let body = serde_json::to_string(files).expect("file list serialises");
    sha256_hex(format!("{key}\0{body}").as_bytes())
}

/// A whole, verified entry.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Its folder.
    pub dir: PathBuf,
    /// Its files (manifest excluded), sorted by path.
    pub files: Vec<FileSum>,
}

impl Entry {
    /// A file of the entry.
    pub fn path(&self, rel: &str) -> PathBuf {
        self.dir.join(rel)
    }

    /// Copies every file of the entry into `dest` (same relative paths),
    /// each atomically. `skip` filters out files by relative path. Files of
    /// [`LINK_MIN_BYTES`] or more (meshes, stacks) are hard-linked where the
    /// file system allows: an entry's files are never written again, and a
    /// twin edited in place is caught by the checksum on the next lookup.
    pub fn copy_into(&self, dest: &Path, skip: impl Fn(&str) -> bool) -> anyhow::Result<()> {
        for f in &self.files {
            if skip(&f.path) {
                continue;
            }
            let src = self.dir.join(&f.path);
            let size = std::fs::metadata(&src)
                .with_context(|| format!("reading cache file {}", src.display()))?
                .len();
            if size >= LINK_MIN_BYTES {
                atomic::link_or_copy(&src, &dest.join(&f.path))?;
                continue;
            }
            let bytes = std::fs::read(&src)
                .with_context(|| format!("reading cache file {}", src.display()))?;
            atomic::write_bytes(&dest.join(&f.path), &bytes)?;
        }
        Ok(())
    }
}

/// Size from which [`Entry::copy_into`] links instead of copying (1 MiB):
/// the meshes of a real study are hundreds of MB, kept once on disk
/// instead of twice; small tables are copied, so editing one in place
/// never touches the cache.
pub const LINK_MIN_BYTES: u64 = 1 << 20;

/// What a lookup found.
#[derive(Debug)]
pub enum Lookup {
    /// A whole entry whose files match their checksums.
    Hit(Entry),
    /// No entry.
    Miss,
    /// An entry that failed verification (it has been deleted); the reason.
    Corrupt(String),
}

/// The cache of one output folder.
#[derive(Debug, Clone)]
pub struct Cache {
    root: PathBuf,
}

impl Cache {
    /// The cache under `root` (usually `DIR/cache`); removes the temporary
    /// folders a killed run may have left.
    pub fn open(root: impl Into<PathBuf>) -> anyhow::Result<Self> {
        let cache = Self::open_shared(root)?;
        if let Ok(stages) = std::fs::read_dir(&cache.root) {
            for s in stages.flatten() {
                let Ok(entries) = std::fs::read_dir(s.path()) else {
                    continue;
                };
                for e in entries.flatten() {
                    if e.file_name().to_string_lossy().starts_with(".tmp-") {
                        let _ = std::fs::remove_dir_all(e.path());
                    }
                }
            }
        }
        Ok(cache)
    }

    /// The cache under `root` without [`Cache::open`]'s clean-up, for
    /// `rhinomorph map` and `reduce`: several of them may work in one cache
    /// at the same time (a workflow engine runs the maps in parallel), and
    /// another process's temporary folder is not a killed run's. The next
    /// `rhinomorph run` removes what a killed map or reduce left.
    pub fn open_shared(root: impl Into<PathBuf>) -> anyhow::Result<Self> {
        let root = root.into();
        std::fs::create_dir_all(&root).with_context(|| format!("creating {}", root.display()))?;
        Ok(Self { root })
    }

    /// The cache's folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The folder of an entry.
    pub fn dir(&self, stage: &str, key: &str) -> PathBuf {
        self.root.join(stage).join(key)
    }

    /// Looks an entry up and verifies every file against its manifest.
    pub fn lookup(&self, stage: &str, key: &str) -> Lookup {
        let dir = self.dir(stage, key);
        if !dir.exists() {
            return Lookup::Miss;
        }
        match verify(&dir, key) {
            Ok(files) => Lookup::Hit(Entry { dir, files }),
            Err(why) => {
                tracing::warn!(
                    "cache entry {} is corrupt ({why}); deleted, recomputing",
                    dir.display()
                );
                let _ = std::fs::remove_dir_all(&dir);
                Lookup::Corrupt(why)
            }
        }
    }

    /// Builds an entry: `fill` writes its files into an empty temporary
    /// folder; then the manifest is written and the folder renamed into
    /// place. On error nothing is left behind.
    pub fn store<T>(
        &self,
        stage: &str,
        key: &str,
        fill: impl FnOnce(&Path) -> anyhow::Result<T>,
    ) -> anyhow::Result<(T, Entry)> {
        let parent = self.root.join(stage);
        std::fs::create_dir_all(&parent)
            .with_context(|| format!("creating {}", parent.display()))?;
        let tmp = atomic::dir_builder()
            .prefix(&format!(".tmp-{key}-"))
            .tempdir_in(&parent)
            .with_context(|| format!("creating a temporary folder in {}", parent.display()))?;
        let value = fill(tmp.path())?;
        let files = sum_files(tmp.path())?;
        let m = Manifest {
            key: key.to_string(),
            checksum: list_checksum(key, &files),
            files: files.clone(),
        };
        atomic::write_bytes(
            &tmp.path().join(MANIFEST),
            serde_json::to_string_pretty(&m)
                .expect("manifest serialises")
                .as_bytes(),
        )?;
        let dir = self.dir(stage, key);
        if dir.exists() {
            std::fs::remove_dir_all(&dir)
                .with_context(|| format!("removing the old entry {}", dir.display()))?;
        }
        let tmp = tmp.keep();
        std::fs::rename(&tmp, &dir)
            .with_context(|| format!("renaming {} to {}", tmp.display(), dir.display()))?;
        Ok((value, Entry { dir, files }))
    }
}

/// Every file under `dir` (manifest excluded) with its checksum, sorted.
fn sum_files(dir: &Path) -> anyhow::Result<Vec<FileSum>> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).with_context(|| format!("listing {}", d.display()))? {
            let e = e?;
            let p = e.path();
            if e.file_type()?.is_dir() {
                todo.push(p);
                continue;
            }
            let rel = p
                .strip_prefix(dir)
                .expect("under dir")
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join("/");
            if rel == MANIFEST {
                continue;
            }
            let bytes = std::fs::read(&p).with_context(|| format!("reading {}", p.display()))?;
            out.push(FileSum {
                path: rel,
                bytes: bytes.len() as u64,
                sha256: sha256_hex(&bytes),
            });
        }
    }
    out.sort_by(|a, b| a.path.cmp(&b.path));
    Ok(out)
}

/// Checks an entry folder against its manifest; the file list, or why not.
fn verify(dir: &Path, key: &str) -> Result<Vec<FileSum>, String> {
    let text = std::fs::read(dir.join(MANIFEST)).map_err(|e| format!("no manifest: {e}"))?;
    let m: Manifest =
        serde_json::from_slice(&text).map_err(|e| format!("unreadable manifest: {e}"))?;
    if m.key != key {
        return Err(format!("manifest key {} is not the entry's", m.key));
    }
    if m.checksum != list_checksum(&m.key, &m.files) {
        return Err("manifest checksum mismatch".into());
    }
    for f in &m.files {
        let p = dir.join(&f.path);
        let bytes = std::fs::read(&p).map_err(|e| format!("{}: {e}", f.path))?;
        if bytes.len() as u64 != f.bytes {
            return Err(format!(
                "{}: {} bytes, the manifest says {}",
                f.path,
                bytes.len(),
                f.bytes
            ));
        }
        if sha256_hex(&bytes) != f.sha256 {
            return Err(format!("{}: checksum mismatch", f.path));
        }
    }
    Ok(m.files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_separate_parts_and_change_with_params() {
        let a = KeyBuilder::new("s").text("x", "ab").text("y", "c").finish();
        let b = KeyBuilder::new("s").text("x", "a").text("y", "bc").finish();
        assert_ne!(a, b);
        assert_eq!(
            a,
            KeyBuilder::new("s").text("x", "ab").text("y", "c").finish()
        );
        assert_ne!(
            a,
            KeyBuilder::new("t").text("x", "ab").text("y", "c").finish()
        );
        assert_eq!(a.len(), 64);
    }

    #[test]
    fn store_lookup_and_corruption_is_detected_and_deleted() {
        let d = tempfile::tempdir().unwrap();
        let c = Cache::open(d.path()).unwrap();
        assert!(matches!(c.lookup("st", "k1"), Lookup::Miss));
        let (v, e) = c
            .store("st", "k1", |p| {
                std::fs::create_dir_all(p.join("sub"))?;
                std::fs::write(p.join("sub/a.txt"), b"hello")?;
                std::fs::write(p.join("b.bin"), [1u8, 2, 3])?;
                Ok(7)
            })
            .unwrap();
        assert_eq!(v, 7);
        assert_eq!(
            e.files.iter().map(|f| f.path.as_str()).collect::<Vec<_>>(),
            ["b.bin", "sub/a.txt"]
        );
        let Lookup::Hit(h) = c.lookup("st", "k1") else {
            panic!("expected a hit")
        };
        assert_eq!(std::fs::read(h.path("sub/a.txt")).unwrap(), b"hello");
        let out = d.path().join("out");
        h.copy_into(&out, |p| p == "b.bin").unwrap();
        assert!(out.join("sub/a.txt").exists() && !out.join("b.bin").exists());
        // Same size, other bytes: only the checksum tells.
        std::fs::write(h.path("sub/a.txt"), b"hellp").unwrap();
        assert!(matches!(c.lookup("st", "k1"), Lookup::Corrupt(w) if w.contains("checksum")));
        assert!(!c.dir("st", "k1").exists());
        // Truncated.
        c.store("st", "k2", |p| Ok(std::fs::write(p.join("x"), b"12345")?))
            .unwrap();
        std::fs::write(c.dir("st", "k2").join("x"), b"12").unwrap();
        assert!(matches!(c.lookup("st", "k2"), Lookup::Corrupt(w) if w.contains("bytes")));
        // A failed fill leaves nothing; a killed run's temporary folder is
        // removed on the next open and never read.
        assert!(
            c.store("st", "k3", |p| -> anyhow::Result<()> {
                std::fs::write(p.join("x"), b"1")?;
                anyhow::bail!("stage failed")
            })
            .is_err()
        );
        assert!(matches!(c.lookup("st", "k3"), Lookup::Miss));
        std::fs::create_dir_all(d.path().join("st/.tmp-k4-abc")).unwrap();
        Cache::open(d.path()).unwrap();
        assert!(!d.path().join("st/.tmp-k4-abc").exists());
        // An entry without a manifest (never renamed into place by this
        // code, but a user may copy folders) is corrupt.
        std::fs::create_dir_all(c.dir("st", "k5")).unwrap();
        assert!(matches!(c.lookup("st", "k5"), Lookup::Corrupt(_)));
    }
}
