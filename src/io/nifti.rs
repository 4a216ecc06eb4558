//! NIfTI-1 (`.nii`, `.nii.gz`) read and write, with the `nifti` crate for the
//! header and the writer.
//!
//! World frame: NIfTI's world is RAS. The voxel-to-world map is chosen as in
//! the NIfTI-1 standard (`nifti1.h`, "methods 2 and 3"): the sform when
//! `sform_code > 0`, else the qform (quaternion + pixdim + qfac) when
//! `qform_code > 0`, else pixdim on the diagonal (method 1, no orientation:
//! read as RAS, with a warning). It is then converted to LPS by negating x and y.
//! The samples are read here, not by the crate, so that the header's claim is
//! checked against [`ReadLimits`] before any buffer is allocated and a
//! compressed stream is never inflated past what the header claims.
//!
//! Writing stores the geometry in the sform (`sform_code` 1, scanner) and, when
//! the direction matrix is orthogonal, also in the qform. NIfTI stores these as
//! `f32`: geometry survives a round trip exactly only when its numbers are
//! `f32`-representable (NRRD keeps full `f64`).

use super::error::{FileError, FileResult, Problem};
use super::limits::ReadLimits;
use crate::frame::ras_to_lps;
use crate::volume::{
    AnyImage, AnyVolume, Geometry, Geometry2, Image, Raster, Scalar, ScalarType, Volume,
};
use flate2::read::MultiGzDecoder;
use nalgebra::{Matrix2, Matrix3, Quaternion, UnitQuaternion, Vector2, Vector3};
use nifti::writer::WriterOptions;
use nifti::{NiftiHeader, NiftiType};
use num_traits::FromPrimitive;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

fn format(message: impl Into<String>) -> Problem {
    Problem::Format {
        format: "NIfTI-1",
        message: message.into(),
    }
}

fn is_gzip(path: &Path) -> std::io::Result<bool> {
    let mut magic = [0u8; 2];
    let mut f = File::open(path)?;
    let n = f.read(&mut magic)?;
    Ok(n == 2 && magic == [0x1f, 0x8b])
}

/// Reads a `.nii` or `.nii.gz` file (gzip is detected from the bytes).
pub fn read(path: impl AsRef<Path>, limits: &ReadLimits) -> FileResult<Raster> {
    let path = path.as_ref();
    read_inner(path, limits)
        .and_then(|r| super::check_finite(&r).map(|()| r))
        .map_err(|p| FileError::new(path, p))
}

fn read_inner(path: &Path, limits: &ReadLimits) -> Result<Raster, Problem> {
    let file = BufReader::new(File::open(path)?);
    let mut stream: Box<dyn Read> = if is_gzip(path)? {
        Box::new(MultiGzDecoder::new(file))
    } else {
        Box::new(file)
    };
    let mut head = vec![0u8; 348];
    stream.read_exact(&mut head).map_err(|e| match e.kind() {
        std::io::ErrorKind::UnexpectedEof => format("shorter than the 348-byte header"),
        _ => Problem::Compression(e.to_string()),
    })?;
    let size_le = i32::from_le_bytes(head[0..4].try_into().unwrap());
    let size_be = i32::from_be_bytes(head[0..4].try_into().unwrap());
    if size_le == 540 || size_be == 540 {
        return Err(Problem::Unsupported(
            "NIfTI-2 files (convert to NIfTI-1 or NRRD)".into(),
        ));
    }
    if size_le != 348 && size_be != 348 {
        return Err(format(format!("sizeof_hdr is {size_le}, expected 348")));
    }
    let h = NiftiHeader::from_reader(&head[..]).map_err(|e| format(e.to_string()))?;
    if &h.magic != b"n+1\0" && &h.magic != b"ni1\0" {
        return Err(format("magic is neither `n+1` nor `ni1`"));
    }
    if &h.magic == b"ni1\0" {
        return Err(Problem::Unsupported(
            "detached .hdr/.img pairs (give a single .nii)".into(),
        ));
    }
    let ndim = h.dim[0] as usize;
    if !(1..=7).contains(&ndim) {
        return Err(Problem::Field {
            field: "dim[0]".into(),
            message: format!("{ndim} is not in 1..7"),
        });
    }
    let dims: Vec<usize> = h.dim[1..=ndim].iter().map(|&d| d as usize).collect();
    if dims.contains(&0) || h.dim[1..=ndim].iter().any(|&d| (d as i16) < 1) {
        return Err(Problem::Field {
            field: "dim".into(),
            message: format!("{:?} has an axis < 1", &h.dim[1..=ndim]),
        });
    }
    // Trailing axes of size 1 are dropped; a 4-D series is refused.
    let mut spatial: Vec<usize> = dims.clone();
    while spatial.len() > 2 && *spatial.last().unwrap() == 1 {
        spatial.pop();
    }
    if spatial.len() > 3 {
        return Err(Problem::Unsupported(format!(
            "{}-D data {:?} (rhinomorph reads 2-D and 3-D)",
            spatial.len(),
            dims
        )));
    }
    if spatial.len() == 1 {
        spatial.push(1);
    }
    let claimed = dims.iter().map(|&d| d as u128).product::<u128>();
    if claimed > limits.max_voxels as u128 {
        return Err(Problem::TooLarge {
            claimed,
            limit: limits.max_voxels,
        });
    }
    let scalar = match NiftiType::from_i16(h.datatype) {
        Some(NiftiType::Int8) => ScalarType::Int8,
        Some(NiftiType::Uint8) => ScalarType::Uint8,
        Some(NiftiType::Int16) => ScalarType::Int16,
        Some(NiftiType::Uint16) => ScalarType::Uint16,
        Some(NiftiType::Int32) => ScalarType::Int32,
        Some(NiftiType::Uint32) => ScalarType::Uint32,
        Some(NiftiType::Float32) => ScalarType::Float32,
        Some(NiftiType::Float64) => ScalarType::Float64,
        _ => {
            return Err(Problem::Field {
                field: "datatype".into(),
                message: format!("code {} is not supported", h.datatype),
            });
        }
    };
    let vox_offset = h.vox_offset;
    if !(vox_offset.is_finite() && vox_offset >= 348.0) {
        return Err(Problem::Field {
            field: "vox_offset".into(),
            message: format!("{vox_offset} is before the end of the header"),
        });
    }
    std::io::copy(
        &mut (&mut stream).take(vox_offset as u64 - 348),
        &mut std::io::sink(),
    )?;
    let n = claimed as usize;
    let expected = n as u64 * scalar.size() as u64;
    let bytes = super::limits::read_at_most(&mut stream, expected + 1)
        .map_err(|e| Problem::Compression(e.to_string()))?;
    if (bytes.len() as u64) < expected {
        return Err(Problem::Truncated {
            expected,
            actual: bytes.len() as u64,
        });
    }
    if (bytes.len() as u64) > expected {
        return Err(Problem::TooMuchData { expected });
    }
    let little = h.endianness == nifti::Endianness::Little;
    let (dirs, origin) = lps_affine(&h)?;
    let slope = h.scl_slope as f64;
    let inter = h.scl_inter as f64;
    let scaled = slope.is_finite() && slope != 0.0 && (slope != 1.0 || inter != 0.0);
    macro_rules! build {
        ($t:ty, $variant:ident) => {{
            let s: Vec<$t> = bytes
                .chunks_exact(std::mem::size_of::<$t>())
                .map(|c| <$t>::from_bytes(c, little))
                .collect();
            if scaled {
                let s: Vec<f32> = s
                    .into_iter()
                    .map(|v| (v.to_f64() * slope + inter) as f32)
                    .collect();
                make(
                    spatial.as_slice(),
                    s,
                    &dirs,
                    &origin,
                    |v| Raster::Volume(AnyVolume::F32(v)),
                    |i| Raster::Image(AnyImage::F32(i)),
                )
            } else {
                make(
                    spatial.as_slice(),
                    s,
                    &dirs,
                    &origin,
                    |v| Raster::Volume(AnyVolume::$variant(v)),
                    |i| Raster::Image(AnyImage::$variant(i)),
                )
            }
        }};
    }
    match scalar {
        ScalarType::Int8 => build!(i8, I8),
        ScalarType::Uint8 => build!(u8, U8),
        ScalarType::Int16 => build!(i16, I16),
        ScalarType::Uint16 => build!(u16, U16),
        ScalarType::Int32 => build!(i32, I32),
        ScalarType::Uint32 => build!(u32, U32),
        ScalarType::Float32 => build!(f32, F32),
        ScalarType::Float64 => build!(f64, F64),
    }
}

fn make<T: Scalar>(
    sizes: &[usize],
    samples: Vec<T>,
    dirs: &Matrix3<f64>,
    origin: &Vector3<f64>,
    vol: impl FnOnce(Volume<T>) -> Raster,
    img: impl FnOnce(Image<T>) -> Raster,
) -> Result<Raster, Problem> {
    if sizes.len() == 3 {
        let g = Geometry::new(*dirs, *origin)?;
        Ok(vol(Volume::from_file_order(
            [sizes[0], sizes[1], sizes[2]],
            samples,
            g,
        )?))
    } else {
        let g = Geometry2 {
            directions: Matrix2::new(dirs[(0, 0)], dirs[(0, 1)], dirs[(1, 0)], dirs[(1, 1)]),
            origin: Vector2::new(origin[0], origin[1]),
        };
        Ok(img(Image::from_file_order(
            [sizes[0], sizes[1]],
            samples,
            g,
        )?))
    }
}

/// Direction matrix (columns = axis steps) and origin in LPS mm.
fn lps_affine(h: &NiftiHeader) -> Result<(Matrix3<f64>, Vector3<f64>), Problem> {
    let (d_ras, o_ras) = if h.sform_code > 0 {
        let r = [h.srow_x, h.srow_y, h.srow_z];
        (
            Matrix3::from_fn(|i, j| r[i][j] as f64),
            Vector3::new(r[0][3] as f64, r[1][3] as f64, r[2][3] as f64),
        )
    } else if h.qform_code > 0 {
        let pix = [h.pixdim[1] as f64, h.pixdim[2] as f64, h.pixdim[3] as f64];
        if pix.iter().any(|p| !p.is_finite() || *p <= 0.0) {
            return Err(Problem::Field {
                field: "pixdim".into(),
                message: format!("spacings {pix:?} must be positive"),
            });
        }
        let qfac = if h.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let (b, c, d) = (h.quatern_b as f64, h.quatern_c as f64, h.quatern_d as f64);
        let a2 = 1.0 - (b * b + c * c + d * d);
        if !(a2.is_finite()) || a2 < -1e-6 {
            return Err(Problem::Field {
                field: "quatern_b/c/d".into(),
                message: "not a unit quaternion".into(),
            });
        }
        let q = UnitQuaternion::from_quaternion(Quaternion::new(a2.max(0.0).sqrt(), b, c, d));
        let r = q.to_rotation_matrix().into_inner();
        let s = Matrix3::from_diagonal(&Vector3::new(pix[0], pix[1], pix[2] * qfac));
        (
            r * s,
            Vector3::new(h.quatern_x as f64, h.quatern_y as f64, h.quatern_z as f64),
        )
    } else {
        tracing::warn!("NIfTI file has neither sform nor qform; reading pixdim as RAS spacing");
        let pix = Vector3::new(h.pixdim[1] as f64, h.pixdim[2] as f64, h.pixdim[3] as f64)
            .map(|p| if p > 0.0 && p.is_finite() { p } else { 1.0 });
        (Matrix3::from_diagonal(&pix), Vector3::zeros())
    };
    let flip = Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0));
    let d = flip * d_ras;
    let o = ras_to_lps(o_ras);
    if d.iter().chain(o.iter()).any(|v| !v.is_finite()) {
        return Err(Problem::Field {
            field: "srow/quatern".into(),
            message: "non-finite geometry".into(),
        });
    }
    Ok((d, o))
}

/// Writes a 3-D volume as NIfTI-1 (`.nii`, or gzip when the name ends in `.gz`), atomically.
pub fn write(path: impl AsRef<Path>, volume: &AnyVolume) -> FileResult<()> {
    let path = path.as_ref();
    let g = volume.geometry();
    let flip = Matrix3::from_diagonal(&Vector3::new(-1.0, -1.0, 1.0));
    let d_ras = flip * g.directions;
    let o_ras = ras_to_lps(g.origin);
    let mut header = NiftiHeader::default();
    let row = |r: usize| {
        [
            d_ras[(r, 0)] as f32,
            d_ras[(r, 1)] as f32,
            d_ras[(r, 2)] as f32,
            o_ras[r] as f32,
        ]
    };
    header.srow_x = row(0);
    header.srow_y = row(1);
    header.srow_z = row(2);
    header.sform_code = nifti::XForm::ScannerAnat as i16;
    let spacing = g.spacing();
    header.pixdim[1] = spacing[0].0 as f32;
    header.pixdim[2] = spacing[1].0 as f32;
    header.pixdim[3] = spacing[2].0 as f32;
    // qform (NIfTI-1 method 2) only for orthogonal axes: R = D_ras · diag(1/spacing),
    // with qfac = -1 when R is a reflection.
    let mut r = Matrix3::from_columns(&[0, 1, 2].map(|a| d_ras.column(a) / spacing[a].0));
    if (r.transpose() * r - Matrix3::identity()).abs().max() < 1e-9 {
        let qfac = if r.determinant() < 0.0 {
            r.column_mut(2).neg_mut();
            -1.0
        } else {
            1.0
        };
        let q = UnitQuaternion::from_matrix(&r);
        let q = if q.w < 0.0 {
            UnitQuaternion::new_unchecked(-q.into_inner())
        } else {
            q
        };
        header.pixdim[0] = qfac;
        header.quatern_b = q.i as f32;
        header.quatern_c = q.j as f32;
        header.quatern_d = q.k as f32;
        header.quatern_x = o_ras[0] as f32;
        header.quatern_y = o_ras[1] as f32;
        header.quatern_z = o_ras[2] as f32;
        header.qform_code = nifti::XForm::ScannerAnat as i16;
    } else {
        header.pixdim[0] = 1.0;
        header.qform_code = 0;
    }
    header.xyzt_units = 2; // millimetres
    let gz = path.extension().is_some_and(|e| e == "gz");
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| FileError::new(path, e))?;
    let tmp = super::atomic::file_builder()
        .prefix(".rhinomorph-")
        .suffix(if gz { ".nii.gz" } else { ".nii" })
        .tempfile_in(dir)
        .map_err(|e| FileError::new(path, e))?;
    let tmp_path = tmp.path().to_path_buf();
    let opts = WriterOptions::new(&tmp_path)
        .reference_header(&header)
        .compress(gz);
    let result = crate::dispatch_scalar!(AnyVolume, volume, v => opts.write_nifti(&v.data));
    result.map_err(|e| FileError::new(path, Problem::Content(format!("NIfTI writer: {e}"))))?;
    tmp.persist(path)
        .map_err(|e| FileError::new(path, Problem::Io(e.error)))?;
    Ok(())
}
