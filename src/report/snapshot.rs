//! A small, committable snapshot of a study report (`demo --snapshot DIR`):
//! `run.json`, the CSV tables, one file per figure and an `index.html` whose
//! every link resolves inside the snapshot. Stacks, meshes and Parquet files
//! are left out; so are CSV tables larger than [`SnapshotOptions::max_table_bytes`]
//! (the page of the snapshot lists only what it holds).
//!
//! Each figure is taken as SVG unless the SVG is larger than
//! [`SnapshotOptions::max_svg_bytes`] (contact sheets drawn pixel by pixel
//! are), in which case the PNG is taken when it is smaller.

use super::index::{IndexOptions, write_index_with};
use crate::io::{FileError, FileResult, atomic};
use std::path::{Path, PathBuf};

/// Size limits of a snapshot.
#[derive(Debug, Clone, PartialEq)]
pub struct SnapshotOptions {
    /// CSV tables larger than this are left out (bytes).
    pub max_table_bytes: u64,
    /// SVG figures larger than this are replaced by their PNG when it is smaller (bytes).
    pub max_svg_bytes: u64,
}

impl Default for SnapshotOptions {
    fn default() -> Self {
        Self {
            max_table_bytes: 200 << 10,
            max_svg_bytes: 300 << 10,
        }
    }
}

/// What a snapshot holds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Snapshot {
    /// Files written, relative to the snapshot folder.
    pub files: Vec<PathBuf>,
    /// Tables left out for size (relative paths in the source).
    pub left_out: Vec<PathBuf>,
    /// Total bytes written.
    pub bytes: u64,
}

fn copy(from: &Path, to: &Path) -> FileResult<u64> {
    let b = std::fs::read(from).map_err(|e| FileError::new(from, e))?;
    atomic::write_bytes(to, &b)?;
    Ok(b.len() as u64)
}

fn list(dir: &Path, ext: &str) -> FileResult<Vec<PathBuf>> {
    let mut v = Vec::new();
    let rd = match std::fs::read_dir(dir) {
        Ok(r) => r,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(v),
        Err(e) => return Err(FileError::new(dir, e)),
    };
    for e in rd {
        let p = e.map_err(|e| FileError::new(dir, e))?.path();
        let name = p
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned());
        if p.is_file() && !name.starts_with('.') && p.extension().is_some_and(|x| x == ext) {
            v.push(p);
        }
    }
    v.sort();
    Ok(v)
}

fn size(p: &Path) -> u64 {
    std::fs::metadata(p).map_or(u64::MAX, |m| m.len())
}

/// Writes a snapshot of the report folder `from` into `to`: replaces
/// `to/tables/`, `to/figures/`, `to/run.json` and `to/index.html` (other
/// files in `to`, e.g. a README, are kept).
pub fn write_snapshot(from: &Path, to: &Path, options: &SnapshotOptions) -> FileResult<Snapshot> {
    let mut snap = Snapshot::default();
    for sub in ["tables", "figures"] {
        let d = to.join(sub);
        if d.is_dir() {
            std::fs::remove_dir_all(&d).map_err(|e| FileError::new(&d, e))?;
        }
    }
    let put = |src: &Path, rel: PathBuf, snap: &mut Snapshot| -> FileResult<()> {
        snap.bytes += copy(src, &to.join(&rel))?;
        snap.files.push(rel);
        Ok(())
    };
    if from.join("run.json").is_file() {
        put(&from.join("run.json"), "run.json".into(), &mut snap)?;
    }
    for csv in list(&from.join("tables"), "csv")? {
        let rel = Path::new("tables").join(csv.file_name().unwrap_or_default());
        if size(&csv) > options.max_table_bytes {
            snap.left_out.push(rel);
        } else {
            put(&csv, rel, &mut snap)?;
        }
    }
    let fig = from.join("figures");
    let mut stems: Vec<String> = list(&fig, "svg")?
        .into_iter()
        .chain(list(&fig, "png")?)
        .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .collect();
    stems.sort();
    stems.dedup();
    for stem in stems {
        let svg = fig.join(format!("{stem}.svg"));
        let png = fig.join(format!("{stem}.png"));
        let (s, p) = (size(&svg), size(&png));
        let pick = if svg.is_file() && (s <= options.max_svg_bytes || p >= s) {
            svg
        } else {
            png
        };
        let rel = Path::new("figures").join(pick.file_name().unwrap_or_default());
        put(&pick, rel, &mut snap)?;
    }
    let note = format!(
        "Snapshot of the report (tables as CSV, one file per figure; stacks, meshes and Parquet files left out{}). \
         Regenerate with `rhinomorph demo --snapshot {}`.",
        if snap.left_out.is_empty() {
            String::new()
        } else {
            format!(
                "; also left out for size: {}",
                snap.left_out
                    .iter()
                    .map(|p| p.to_string_lossy().into_owned())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        },
        to.display()
    );
    let index = write_index_with(
        to,
        &IndexOptions {
            title: None,
            note: Some(note),
        },
    )?;
    snap.bytes += size(&index);
    snap.files.push("index.html".into());
    Ok(snap)
}
