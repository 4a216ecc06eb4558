//! `run.json`: what a run did — versions, parameters, seed, input hashes,
//! per-stage timings, per-subject status (ARCHITECTURE.md, *output contract*).

use crate::io::{FileError, FileResult, atomic};
use serde::Serialize;
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::Path;
use std::time::Instant;

/// One input file and its content hash.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct InputHash {
    /// Path as given.
    pub path: String,
    /// Size in bytes.
    pub bytes: u64,
    /// SHA-256 of the content, lower-case hex.
    pub sha256: String,
}

/// Wall time of one stage.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StageTiming {
    /// Stage name.
    pub stage: String,
    /// Seconds.
    pub seconds: f64,
}

/// Outcome for one subject.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct SubjectStatus {
    /// Subject id.
    pub subject: String,
    /// `ok`, `failed` or `excluded`.
    pub status: String,
    /// Why it failed or was excluded (empty when ok).
    pub reason: String,
}

/// The `run.json` document.
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    /// Always `"rhinomorph"`.
    pub tool: &'static str,
    /// Crate version.
    pub version: &'static str,
    /// Digest of the sources of this build (`build.rs`; it salts the cache).
    pub source_id: &'static str,
    /// The command that ran (`demo`, `run`, `shape`, …).
    pub command: String,
    /// Seed of every random step.
    pub seed: Option<u64>,
    /// Parameters of every stage.
    pub params: serde_json::Value,
    /// Inputs with their hashes.
    pub inputs: Vec<InputHash>,
    /// Per-stage wall time.
    pub timings: Vec<StageTiming>,
    /// Per-subject outcome.
    pub subjects: Vec<SubjectStatus>,
    /// Threads rayon used.
    pub threads: usize,
    /// Per stage of `run`: cache use and the summary line (empty for the
    /// single-stage commands).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub stages: Vec<StageRecord>,
    /// The study's warnings (the average's: slices that did not register, a
    /// near-tie medoid, …), shown in the report.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

/// What one stage of `run` did.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StageRecord {
    /// Stage name.
    pub stage: String,
    /// Entries taken from the cache.
    pub cached: usize,
    /// Entries computed.
    pub computed: usize,
    /// Subjects (or, for a population stage, 1) that failed.
    pub failed: usize,
    /// Cache entries found corrupt (deleted and recomputed).
    pub corrupt: usize,
    /// The stage's summary line.
    pub summary: String,
}

impl RunRecord {
    /// An empty record for `command`.
    pub fn new(command: impl Into<String>) -> Self {
        Self {
            tool: "rhinomorph",
            version: env!("CARGO_PKG_VERSION"),
            source_id: env!("RHINOMORPH_SOURCE_ID"),
            command: command.into(),
            seed: None,
            params: serde_json::Value::Null,
            inputs: Vec::new(),
            timings: Vec::new(),
            subjects: Vec::new(),
            threads: rayon::current_num_threads(),
            stages: Vec::new(),
            warnings: Vec::new(),
        }
    }

    /// Runs `f`, recording its wall time under `stage`.
    pub fn time<T>(&mut self, stage: &str, f: impl FnOnce() -> T) -> T {
        let t = Instant::now();
        let out = f();
        self.timings.push(StageTiming {
            stage: stage.to_string(),
            seconds: t.elapsed().as_secs_f64(),
        });
        out
    }

    /// Hashes an input file and records it.
    pub fn add_input(&mut self, path: &Path) -> FileResult<()> {
        self.inputs.push(hash_file(path)?);
        Ok(())
    }

    /// Writes the record as pretty JSON, atomically.
    pub fn write(&self, path: &Path) -> FileResult<()> {
        let text = serde_json::to_string_pretty(self).expect("RunRecord serialises");
        atomic::write_bytes(path, text.as_bytes())
    }
}

/// SHA-256 of a file, streamed.
pub fn hash_file(path: &Path) -> FileResult<InputHash> {
    let mut f = std::fs::File::open(path).map_err(|e| FileError::new(path, e))?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 16];
    let mut bytes = 0u64;
    loop {
        let n = f.read(&mut buf).map_err(|e| FileError::new(path, e))?;
        if n == 0 {
            break;
        }
        bytes += n as u64;
        hasher.update(&buf[..n]);
    }
    let digest = hasher.finalize();
    Ok(InputHash {
        path: path.display().to_string(),
        bytes,
        sha256: digest.iter().map(|b| format!("{b:02x}")).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_of_known_content() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("abc.txt");
        std::fs::write(&p, b"abc").unwrap();
        let h = hash_file(&p).unwrap();
        assert_eq!(
            h.sha256,
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(h.bytes, 3);
        let mut r = RunRecord::new("test");
        r.add_input(&p).unwrap();
        let x = r.time("stage", || 2 + 2);
        assert_eq!(x, 4);
        let out = dir.path().join("run.json");
        r.write(&out).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
        assert_eq!(v["timings"][0]["stage"], "stage");
        assert_eq!(v["inputs"][0]["sha256"], h.sha256);
    }
}
