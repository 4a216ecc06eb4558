//! `rhinomorph fix-headers`: give label maps the geometry of the CT image of
//! the same case.
//!
//! Label maps exported from segmentation tools sometimes carry a wrong header
//! while their voxels are right (NasalSeg v2: 12 label headers with z flipped
//! or 1.0 mm slices instead of 1.5 mm; see `../shared/data/nasalseg/README.md`).
//! The CT image of the case is then the authority: a label file whose
//! geometry (space directions = spacing and direction, space origin; LPS mm)
//! differs from the image's is rewritten with the image's geometry and the
//! same voxel values in the same file order. The sizes must agree, otherwise
//! nothing can be fixed and the pair is a [`HeaderError::Sizes`] naming both
//! files.
//!
//! **Pairing rule.** A case id is the file name up to its first `_` or `.`
//! (the subject id of the output contract: `P001_seg.nrrd` ↔ `P001_img.nrrd`,
//! `case7.nii.gz` ↔ `case7_ct.nrrd`). LABELS and IMAGES are each a file or a
//! folder (its raster files — `.nrrd`, `.nhdr`, `.nii`, `.nii.gz` — not
//! recursive): two files are paired as given; otherwise each label is paired
//! with the image of the same id, a label without one is reported as
//! [`HeaderStatus::NoImage`], and two images with one id are an error.
//!
//! NRRD labels keep their encoding (raw or gzip), their Slicer segments and
//! their `key:=value` pairs; NIfTI labels are written as NIfTI. Every file is
//! written atomically ([`crate::io::atomic`]).

use crate::io::{self, FileError, RasterFormat, ReadLimits};
use crate::volume::{AnyVolume, Geometry, Raster};
use serde::Serialize;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Largest difference (mm) between two direction or origin entries still
/// taken as the same geometry (headers print a handful of decimals).
pub const TOLERANCE_MM: f64 = 1e-4;

/// Why labels could not be checked or fixed.
#[derive(Debug, Error)]
pub enum HeaderError {
    /// A file could not be read or written (named in the error).
    #[error(transparent)]
    File(#[from] FileError),
    /// Label and image sizes differ: no header change can fix that.
    #[error(
        "{label}: sizes {label_sizes:?} differ from {image_sizes:?} of the image {image}; only a header with the same voxel grid can be fixed"
    )]
    Sizes {
        /// The label file.
        label: PathBuf,
        /// The image file.
        image: PathBuf,
        /// Sizes of the label.
        label_sizes: [usize; 3],
        /// Sizes of the image.
        image_sizes: [usize; 3],
    },
    /// Two images with one case id.
    #[error(
        "{first} and {second} both have case id `{id}` (pairing is by id: file name up to its first `_` or `.`)"
    )]
    DuplicateId {
        /// The id.
        id: String,
        /// One file.
        first: PathBuf,
        /// The other.
        second: PathBuf,
    },
    /// A path that is neither a raster file nor a folder, or a folder without rasters.
    #[error("{path}: {message}")]
    Input {
        /// The path.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The fixed file would replace its input and `in_place` was not asked for.
    #[error(
        "{0}: writing there would overwrite the input (give another output folder or ask for in-place)"
    )]
    WouldOverwrite(PathBuf),
}

/// Outcome for one label file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HeaderStatus {
    /// Geometry differed and was replaced by the image's (written, or to be
    /// written on a dry run).
    Fixed,
    /// Geometry already equals the image's.
    Consistent,
    /// Sizes differ from the image's: not fixable.
    Mismatch,
    /// No image with this case id.
    NoImage,
}

impl HeaderStatus {
    /// Text for the terminal report.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Fixed => "fixed",
            Self::Consistent => "already consistent",
            Self::Mismatch => "mismatch",
            Self::NoImage => "no image",
        }
    }
}

/// One line of the report.
#[derive(Debug, Clone, Serialize)]
pub struct HeaderReport {
    /// Case id.
    pub id: String,
    /// The label file.
    pub label: PathBuf,
    /// The image it was compared with.
    pub image: Option<PathBuf>,
    /// Outcome.
    pub status: HeaderStatus,
    /// What differed (`spacing`, `direction`, `origin` with values) or why it is a mismatch.
    pub differences: Vec<String>,
    /// The file written (`None` on a dry run or when nothing was to fix).
    pub written: Option<PathBuf>,
}

/// Where fixed files go.
#[derive(Debug, Clone, PartialEq)]
pub enum Destination {
    /// Write nothing: only report.
    DryRun,
    /// Write `DIR/<label file name>`.
    Folder(PathBuf),
    /// Replace the label files themselves.
    InPlace,
}

fn raster_files(path: &Path) -> Result<Vec<PathBuf>, HeaderError> {
    if path.is_file() {
        return Ok(vec![path.to_path_buf()]);
    }
    if !path.is_dir() {
        return Err(HeaderError::Input {
            path: path.to_path_buf(),
            message: "neither a file nor a folder".into(),
        });
    }
    let mut v = Vec::new();
    for e in std::fs::read_dir(path).map_err(|e| FileError::new(path, e))? {
        let p = e.map_err(|e| FileError::new(path, e))?.path();
        if p.is_file() && RasterFormat::from_path(&p).is_some() {
            v.push(p);
        }
    }
    v.sort();
    if v.is_empty() {
        return Err(HeaderError::Input {
            path: path.to_path_buf(),
            message: "no .nrrd, .nhdr, .nii or .nii.gz files in this folder".into(),
        });
    }
    Ok(v)
}

fn case_id(p: &Path) -> String {
    crate::study::subject_id_from_path(p).unwrap_or_else(|| p.display().to_string())
}

/// Pairs label files with image files by the pairing rule of the module docs.
pub fn pair(labels: &Path, images: &Path) -> Result<Vec<(PathBuf, Option<PathBuf>)>, HeaderError> {
    let ls = raster_files(labels)?;
    let is = raster_files(images)?;
    if labels.is_file() && images.is_file() {
        return Ok(vec![(ls[0].clone(), Some(is[0].clone()))]);
    }
    let mut by_id: std::collections::BTreeMap<String, PathBuf> = Default::default();
    for i in is {
        let id = case_id(&i);
        if let Some(first) = by_id.get(&id) {
            return Err(HeaderError::DuplicateId {
                id,
                first: first.clone(),
                second: i,
            });
        }
        by_id.insert(id, i);
    }
    Ok(ls
        .into_iter()
        .map(|l| {
            let img = by_id.get(&case_id(&l)).cloned();
            (l, img)
        })
        .collect())
}

/// Differences between two geometries beyond [`TOLERANCE_MM`], as readable
/// text (empty = the same geometry).
pub fn differences(label: &Geometry, image: &Geometry) -> Vec<String> {
    let mut out = Vec::new();
    let fmt = |v: &[f64]| {
        format!(
            "({})",
            v.iter()
                .map(|x| format!("{x:.4}"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let (sl, si) = (label.spacing(), image.spacing());
    let sl = [sl[0].0, sl[1].0, sl[2].0];
    let si = [si[0].0, si[1].0, si[2].0];
    if sl
        .iter()
        .zip(&si)
        .any(|(a, b)| (a - b).abs() > TOLERANCE_MM)
    {
        out.push(format!("spacing {} → {} mm", fmt(&sl), fmt(&si)));
    }
    for a in 0..3 {
        let dl = label.directions.column(a) / sl[a];
        let di = image.directions.column(a) / si[a];
        if (dl - di).abs().max() > 1e-6 {
            out.push(format!(
                "direction of axis {} {} → {}",
                a + 1,
                fmt(dl.as_slice()),
                fmt(di.as_slice())
            ));
        }
    }
    if (label.origin - image.origin).abs().max() > TOLERANCE_MM {
        out.push(format!(
            "origin {} → {} mm",
            fmt(label.origin.as_slice()),
            fmt(image.origin.as_slice())
        ));
    }
    out
}

fn set_geometry(v: &mut AnyVolume, g: Geometry) {
    crate::dispatch_scalar!(AnyVolume, v, x => x.geometry = g)
}

/// Checks one label file against one image and, when they differ and
/// `dest` asks for it, writes the label with the image's geometry.
pub fn fix_one(
    label: &Path,
    image: &Path,
    dest: &Destination,
    limits: &ReadLimits,
) -> Result<HeaderReport, HeaderError> {
    let img = io::read_volume(image, limits)?;
    let format = RasterFormat::from_path(label);
    let (mut vol, nrrd_opts) = match format {
        Some(RasterFormat::Nrrd) => {
            let f = io::nrrd::read(label, limits)?;
            let v = f
                .raster
                .into_volume()
                .map_err(|e| FileError::new(label, e))?;
            let opts = io::nrrd::WriteOptions {
                raw: f.encoding == io::nrrd::Encoding::Raw,
                segments: f.segments,
                key_values: f.key_values,
            };
            (v, Some(opts))
        }
        _ => (io::read_volume(label, limits)?, None),
    };
    let mut report = HeaderReport {
        id: case_id(label),
        label: label.to_path_buf(),
        image: Some(image.to_path_buf()),
        status: HeaderStatus::Consistent,
        differences: Vec::new(),
        written: None,
    };
    if vol.sizes() != img.sizes() {
        return Err(HeaderError::Sizes {
            label: label.to_path_buf(),
            image: image.to_path_buf(),
            label_sizes: vol.sizes(),
            image_sizes: img.sizes(),
        });
    }
    report.differences = differences(vol.geometry(), img.geometry());
    if report.differences.is_empty() {
        return Ok(report);
    }
    report.status = HeaderStatus::Fixed;
    let target = match dest {
        Destination::DryRun => return Ok(report),
        Destination::InPlace => label.to_path_buf(),
        Destination::Folder(d) => {
            let t = d.join(label.file_name().unwrap_or_default());
            let same = match (t.canonicalize(), label.canonicalize()) {
                (Ok(a), Ok(b)) => a == b,
                _ => false,
            };
            if same {
                return Err(HeaderError::WouldOverwrite(t));
            }
            t
        }
    };
    set_geometry(&mut vol, *img.geometry());
    match nrrd_opts {
        Some(opts) => io::nrrd::write(&target, &Raster::Volume(vol), &opts)?,
        None => io::write_volume(&target, &vol)?,
    }
    report.written = Some(target);
    Ok(report)
}

/// Runs [`fix_one`] on every pair of [`pair`]: one report per label file.
/// A size mismatch is reported as [`HeaderStatus::Mismatch`] (its message in
/// `differences`) and the other files go on; read and write errors stop.
pub fn fix_headers(
    labels: &Path,
    images: &Path,
    dest: &Destination,
    limits: &ReadLimits,
) -> Result<Vec<HeaderReport>, HeaderError> {
    let mut out = Vec::new();
    for (label, image) in pair(labels, images)? {
        let Some(image) = image else {
            out.push(HeaderReport {
                id: case_id(&label),
                label,
                image: None,
                status: HeaderStatus::NoImage,
                differences: Vec::new(),
                written: None,
            });
            continue;
        };
        match fix_one(&label, &image, dest, limits) {
            Ok(r) => out.push(r),
            Err(e @ HeaderError::Sizes { .. }) => out.push(HeaderReport {
                id: case_id(&label),
                label,
                image: Some(image),
                status: HeaderStatus::Mismatch,
                differences: vec![e.to_string()],
                written: None,
            }),
            Err(e) => return Err(e),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Volume;
    use nalgebra::{Matrix3, Vector3};
    use ndarray::Array3;

    fn vol(g: Geometry, n: [usize; 3]) -> AnyVolume {
        let data =
            Array3::from_shape_fn((n[0], n[1], n[2]), |(i, j, k)| (i + 2 * j + 3 * k) as i16);
        AnyVolume::I16(Volume { data, geometry: g })
    }

    #[test]
    fn differences_name_what_changed() {
        let a = Geometry::from_spacing([0.5, 0.5, 1.5], [1.0, 2.0, 3.0]).unwrap();
        let b = Geometry::new(
            Matrix3::from_diagonal(&Vector3::new(0.5, 0.5, -1.0)),
            Vector3::new(1.0, 2.0, 3.00001),
        )
        .unwrap();
        let d = differences(&b, &a);
        assert_eq!(d.len(), 2, "{d:?}");
        assert!(d[0].starts_with("spacing (0.5000, 0.5000, 1.0000) → (0.5000, 0.5000, 1.5000)"));
        assert!(d[1].starts_with("direction of axis 3 (0.0000, 0.0000, -1.0000)"));
        assert!(differences(&a, &a).is_empty());
    }

    #[test]
    fn nifti_label_is_fixed_and_sizes_must_agree() {
        let dir = tempfile::tempdir().unwrap();
        let good = Geometry::from_spacing([0.6, 0.6, 1.5], [-10.0, 5.0, 20.0]).unwrap();
        let bad = Geometry::from_spacing([0.6, 0.6, 1.0], [0.0, 0.0, 0.0]).unwrap();
        let img = dir.path().join("img");
        let lab = dir.path().join("lab");
        std::fs::create_dir_all(&img).unwrap();
        std::fs::create_dir_all(&lab).unwrap();
        io::write_volume(img.join("C1_ct.nii.gz"), &vol(good, [4, 5, 6])).unwrap();
        io::write_volume(lab.join("C1_seg.nii.gz"), &vol(bad, [4, 5, 6])).unwrap();
        io::write_volume(img.join("C2_ct.nii"), &vol(good, [4, 5, 6])).unwrap();
        io::write_volume(lab.join("C2_seg.nii"), &vol(bad, [4, 5, 7])).unwrap();
        io::write_volume(lab.join("C3_seg.nii"), &vol(bad, [4, 5, 6])).unwrap();
        let out = dir.path().join("out");
        let r = fix_headers(
            &lab,
            &img,
            &Destination::Folder(out.clone()),
            &ReadLimits::default(),
        )
        .unwrap();
        let st: Vec<_> = r.iter().map(|r| (r.id.as_str(), r.status)).collect();
        assert_eq!(
            st,
            [
                ("C1", HeaderStatus::Fixed),
                ("C2", HeaderStatus::Mismatch),
                ("C3", HeaderStatus::NoImage)
            ]
        );
        assert!(
            r[1].differences[0].contains("C2_seg.nii") && r[1].differences[0].contains("C2_ct.nii")
        );
        let fixed = io::read_volume(out.join("C1_seg.nii.gz"), &ReadLimits::default()).unwrap();
        assert!(differences(fixed.geometry(), &good).is_empty());
        let before = vol(bad, [4, 5, 6]);
        match (&fixed, &before) {
            (AnyVolume::I16(a), AnyVolume::I16(b)) => assert_eq!(a.data, b.data),
            _ => panic!("type changed"),
        }
        // Only C1 was written; the inputs are untouched.
        assert_eq!(std::fs::read_dir(&out).unwrap().count(), 1);
        let again = io::read_volume(lab.join("C1_seg.nii.gz"), &ReadLimits::default()).unwrap();
        assert!(!differences(again.geometry(), &good).is_empty());
        // Writing into the labels' own folder is refused without in-place.
        let e = fix_headers(
            &lab,
            &img,
            &Destination::Folder(lab.clone()),
            &ReadLimits::default(),
        )
        .unwrap_err();
        assert!(matches!(e, HeaderError::WouldOverwrite(_)), "{e}");
    }
}
