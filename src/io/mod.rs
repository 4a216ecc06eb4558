//! Readers and writers. No algorithm lives here: files in, typed data out.
//!
//! Every reader returns a [`FileError`] naming the file and the problem, and
//! checks what a header claims against [`ReadLimits`] before allocating.

pub mod atomic;
pub mod error;
pub mod finite;
pub mod landmarks;
pub mod limits;
pub mod mesh;
pub mod nifti;
pub mod nrrd;
pub mod openfoam;
pub mod pbm;
pub mod png;

pub use error::{FileError, FileResult, Problem};
pub use limits::ReadLimits;

use crate::volume::{AnyVolume, Raster};
use std::path::Path;

/// Refuses float samples that are NaN or infinite: no stage has a meaning for
/// them (a CT threshold, a label, a distance), so they are reported where they
/// enter, with their count and the first one's index (file order, 0-based).
pub fn check_finite(raster: &Raster) -> Result<(), Problem> {
    fn scan<'a>(it: impl Iterator<Item = (Vec<usize>, f64)> + 'a) -> Result<(), Problem> {
        let mut first = None;
        let mut n = 0u64;
        for (idx, v) in it {
            if !v.is_finite() {
                n += 1;
                first.get_or_insert((idx, v));
            }
        }
        match first {
            None => Ok(()),
            Some((idx, v)) => Err(Problem::Content(format!(
                "{n} float sample(s) are NaN or infinite (the first, {v}, at index {idx:?}); \
                 rhinomorph needs finite values (replace them, e.g. by the background value)"
            ))),
        }
    }
    use crate::volume::{AnyImage, AnyVolume};
    match raster {
        Raster::Volume(AnyVolume::F32(v)) => scan(
            v.data
                .indexed_iter()
                .map(|((i, j, k), &x)| (vec![i, j, k], f64::from(x))),
        ),
        Raster::Volume(AnyVolume::F64(v)) => scan(
            v.data
                .indexed_iter()
                .map(|((i, j, k), &x)| (vec![i, j, k], x)),
        ),
        Raster::Image(AnyImage::F32(v)) => scan(
            v.data
                .indexed_iter()
                .map(|((i, j), &x)| (vec![i, j], f64::from(x))),
        ),
        Raster::Image(AnyImage::F64(v)) => {
            scan(v.data.indexed_iter().map(|((i, j), &x)| (vec![i, j], x)))
        }
        _ => Ok(()),
    }
}

/// File formats recognised by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RasterFormat {
    /// `.nrrd`, `.nhdr`, `.seg.nrrd`
    Nrrd,
    /// `.nii`, `.nii.gz`
    Nifti,
}

impl RasterFormat {
    /// The format a file name implies, if it is a raster format.
    pub fn from_path(path: &Path) -> Option<Self> {
        let name = path.file_name()?.to_string_lossy().to_ascii_lowercase();
        if name.ends_with(".nrrd") || name.ends_with(".nhdr") {
            Some(Self::Nrrd)
        } else if name.ends_with(".nii") || name.ends_with(".nii.gz") {
            Some(Self::Nifti)
        } else {
            None
        }
    }
}

/// Reads a 2-D or 3-D raster (NRRD or NIfTI-1), geometry in LPS mm.
pub fn read_raster(path: impl AsRef<Path>, limits: &ReadLimits) -> FileResult<Raster> {
    let path = path.as_ref();
    match RasterFormat::from_path(path) {
        Some(RasterFormat::Nrrd) => Ok(nrrd::read(path, limits)?.raster),
        Some(RasterFormat::Nifti) => nifti::read(path, limits),
        None => Err(FileError::new(
            path,
            Problem::Unsupported(
                "file type (rasters are read from .nrrd, .nhdr, .seg.nrrd, .nii, .nii.gz)".into(),
            ),
        )),
    }
}

/// Reads a 3-D volume; a 2-D file is an error that says so.
pub fn read_volume(path: impl AsRef<Path>, limits: &ReadLimits) -> FileResult<AnyVolume> {
    let path = path.as_ref();
    read_raster(path, limits)?
        .into_volume()
        .map_err(|e| FileError::new(path, e))
}

/// Writes a 3-D volume as NRRD (gzip) or NIfTI-1 depending on the file name, atomically.
pub fn write_volume(path: impl AsRef<Path>, volume: &AnyVolume) -> FileResult<()> {
    let path = path.as_ref();
    match RasterFormat::from_path(path) {
        Some(RasterFormat::Nifti) => nifti::write(path, volume),
        _ => nrrd::write(
            path,
            &Raster::Volume(volume.clone()),
            &nrrd::WriteOptions::default(),
        ),
    }
}
