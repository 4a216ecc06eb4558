//! `rhinomorph inspect`: what a file holds, as JSON or readable text.

use crate::io::{self, FileResult, ReadLimits};
use crate::volume::Raster;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Largest number of distinct integer values for which per-label counts are listed.
pub const MAX_LABELS: usize = 256;

/// Summary of a raster file (the `inspect --json` document).
#[derive(Debug, Clone, Serialize)]
pub struct RasterSummary {
    /// The file as given.
    pub file: String,
    /// `"image"` (2-D) or `"volume"` (3-D).
    pub kind: &'static str,
    /// Number of axes.
    pub dimension: usize,
    /// Samples per axis.
    pub sizes: Vec<usize>,
    /// One row per axis: the step in mm of that axis (NRRD `space directions`), LPS.
    pub directions: Vec<Vec<f64>>,
    /// Norms of the direction rows.
    pub spacing_mm: Vec<f64>,
    /// Centre of the first voxel, LPS mm.
    pub origin_mm: Vec<f64>,
    /// Always `"LPS"` for volumes (files are converted on read); `"image"` for 2-D images.
    pub frame: &'static str,
    /// Sample type (`int16`, `float`, …).
    #[serde(rename = "type")]
    pub scalar_type: &'static str,
    /// Volume of one voxel in mm³ (area of one pixel for images).
    pub voxel_volume_mm3: f64,
    /// Non-zero value → voxel count, for integer rasters with ≤ 256 distinct values.
    pub labels: Option<BTreeMap<String, u64>>,
    /// Non-zero value → volume in mL (volumes only, same condition as `labels`).
    pub label_volumes_ml: Option<BTreeMap<String, f64>>,
    /// Slicer `.seg.nrrd` segments, when present.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub segments: Vec<io::nrrd::Segment>,
}

/// Reads and summarises a raster file.
pub fn inspect_raster(path: &Path, limits: &ReadLimits) -> FileResult<RasterSummary> {
    let (raster, segments) = match io::RasterFormat::from_path(path) {
        Some(io::RasterFormat::Nrrd) => {
            let f = io::nrrd::read(path, limits)?;
            (f.raster, f.segments)
        }
        _ => (io::read_raster(path, limits)?, Vec::new()),
    };
    Ok(summarise(path, &raster, segments))
}

fn summarise(path: &Path, raster: &Raster, segments: Vec<io::nrrd::Segment>) -> RasterSummary {
    let file = path.display().to_string();
    match raster {
        Raster::Volume(v) => {
            let g = v.geometry();
            let counts = v.label_counts(MAX_LABELS);
            let vv = g.voxel_volume().0;
            RasterSummary {
                file,
                kind: "volume",
                dimension: 3,
                sizes: v.sizes().to_vec(),
                directions: g.direction_rows().iter().map(|r| r.to_vec()).collect(),
                spacing_mm: g.spacing().iter().map(|s| s.0).collect(),
                origin_mm: g.origin.iter().copied().collect(),
                frame: "LPS",
                scalar_type: v.scalar_type().nrrd_name(),
                voxel_volume_mm3: vv,
                label_volumes_ml: counts.as_ref().map(|c| {
                    c.iter()
                        .map(|(k, n)| (k.to_string(), *n as f64 * vv / 1000.0))
                        .collect()
                }),
                labels: counts.map(|c| c.into_iter().map(|(k, n)| (k.to_string(), n)).collect()),
                segments,
            }
        }
        Raster::Image(im) => {
            let g = im.geometry();
            let counts = im.label_counts(MAX_LABELS);
            RasterSummary {
                file,
                kind: "image",
                dimension: 2,
                sizes: im.sizes().to_vec(),
                directions: (0..2)
                    .map(|a| g.directions.column(a).iter().copied().collect())
                    .collect(),
                spacing_mm: g.spacing().iter().map(|s| s.0).collect(),
                origin_mm: g.origin.iter().copied().collect(),
                frame: "image",
                scalar_type: im.scalar_type().nrrd_name(),
                voxel_volume_mm3: g.directions.determinant().abs(),
                labels: counts.map(|c| c.into_iter().map(|(k, n)| (k.to_string(), n)).collect()),
                label_volumes_ml: None,
                segments,
            }
        }
    }
}

impl RasterSummary {
    /// Readable multi-line text (the non-JSON `inspect` output).
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: {}-D {} of {}",
            self.file, self.dimension, self.kind, self.scalar_type
        );
        let _ = writeln!(s, "  sizes       {:?}", self.sizes);
        let _ = writeln!(s, "  spacing     {:?} mm", self.spacing_mm);
        let _ = writeln!(s, "  origin      {:?} mm ({})", self.origin_mm, self.frame);
        for (a, d) in self.directions.iter().enumerate() {
            let _ = writeln!(s, "  direction {a} {d:?}");
        }
        match (&self.labels, &self.label_volumes_ml) {
            (Some(l), vols) => {
                let _ = writeln!(s, "  labels      {} non-zero values", l.len());
                for (k, n) in l {
                    let ml = vols
                        .as_ref()
                        .and_then(|v| v.get(k))
                        .map(|v| format!(" = {v:.3} mL"))
                        .unwrap_or_default();
                    let _ = writeln!(s, "    {k:>6}: {n} voxels{ml}");
                }
            }
            (None, _) => {
                let _ = writeln!(s, "  labels      (not a label map)");
            }
        }
        for seg in &self.segments {
            let _ = writeln!(
                s,
                "  segment {} `{}` = label {} (layer {})",
                seg.index, seg.name, seg.label_value, seg.layer
            );
        }
        s
    }
}
