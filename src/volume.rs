//! Rasters that carry their geometry: 3-D volumes and 2-D images.
//!
//! Array contract: a [`Volume<T>`] holds an `ndarray::Array3<T>` of shape
//! `(n0, n1, n2)` indexed `[[i, j, k]]` in file order (axis 0 is the fastest
//! axis of an NRRD/NIfTI file), stored column-major so reading and writing is a
//! plain copy. Beside it a [`Geometry`] maps voxel indices to scan space (LPS mm):
//! `world = origin + D · (i, j, k)ᵀ`, where column `a` of `D` is the NRRD
//! `space directions` vector of axis `a`. Directions may be oblique and need not
//! be orthogonal; only an invertible `D` is accepted.

use crate::frame::{LpsPoint, Mm, Mm3};
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use ndarray::{Array2, Array3};
use serde::Serialize;
use std::collections::BTreeMap;
use thiserror::Error;

/// Errors about geometry or array shape.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum VolumeError {
    /// The direction matrix cannot be inverted (a zero or repeated axis).
    #[error("space directions are singular (determinant {0:e}): axes must be independent")]
    SingularDirections(f64),
    /// A direction or origin entry is NaN or infinite.
    #[error("geometry contains a non-finite number")]
    NonFiniteGeometry,
    /// The array does not have the number of elements the sizes claim.
    #[error("data hold {actual} samples but the sizes {sizes:?} need {expected}")]
    ShapeMismatch {
        /// Sizes per axis.
        sizes: Vec<usize>,
        /// Product of sizes.
        expected: usize,
        /// Samples present.
        actual: usize,
    },
    /// A 2-D image was given where a 3-D volume is required, or the reverse.
    #[error("expected a {expected}-D raster but the file holds a {actual}-D one")]
    WrongDimension {
        /// Dimension required by the caller.
        expected: usize,
        /// Dimension found in the file.
        actual: usize,
    },
}

/// Voxel-to-world map of a 3-D volume, in LPS millimetres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    /// Column `a` is the step in mm (LPS) from voxel `a` index `n` to `n + 1`.
    pub directions: Matrix3<f64>,
    /// World position (LPS mm) of the centre of voxel (0, 0, 0).
    pub origin: Vector3<f64>,
}

impl Geometry {
    /// Validated constructor: finite entries and an invertible direction matrix.
    pub fn new(directions: Matrix3<f64>, origin: Vector3<f64>) -> Result<Self, VolumeError> {
        if directions
            .iter()
            .chain(origin.iter())
            .any(|v| !v.is_finite())
        {
            return Err(VolumeError::NonFiniteGeometry);
        }
        let det = directions.determinant();
        // Relative test: a 0.001 mm voxel is fine, a rank-deficient matrix is not.
        let scale = directions.column_iter().map(|c| c.norm()).product::<f64>();
        if scale == 0.0 || (det / scale).abs() < 1e-9 {
            return Err(VolumeError::SingularDirections(det));
        }
        Ok(Self { directions, origin })
    }

    /// Axis-aligned geometry with the given spacing (mm) and origin.
    pub fn from_spacing(spacing: [f64; 3], origin: [f64; 3]) -> Result<Self, VolumeError> {
        Self::new(
            Matrix3::from_diagonal(&Vector3::from(spacing)),
            Vector3::from(origin),
        )
    }

    /// The array axis whose step is most nearly along the LPS direction
    /// `dir`, and the sign of that step along it (+1: the index grows
    /// towards `dir`).
    pub fn axis_along(&self, dir: Vector3<f64>) -> (usize, f64) {
        let mut best = (0, 0.0, 1.0);
        for k in 0..3 {
            let c = self.directions.column(k);
            let along = c.dot(&dir) / (c.norm() * dir.norm());
            if along.abs() > best.1 {
                best = (k, along.abs(), along.signum());
            }
        }
        (best.0, best.2)
    }

    /// World position (LPS mm) of a continuous voxel index.
    pub fn index_to_world(&self, index: Vector3<f64>) -> LpsPoint {
        LpsPoint::from_vector(self.origin + self.directions * index)
    }

    /// Continuous voxel index of a world position (LPS mm).
    pub fn world_to_index(&self, p: &LpsPoint) -> Vector3<f64> {
        // Invertibility is guaranteed by the constructor.
        let inv = self
            .directions
            .try_inverse()
            .expect("Geometry directions are invertible by construction");
        inv * (p.mm - self.origin)
    }

    /// Voxel spacing per axis: the norms of the direction vectors.
    pub fn spacing(&self) -> [Mm; 3] {
        let c = |a: usize| Mm(self.directions.column(a).norm());
        [c(0), c(1), c(2)]
    }

    /// Volume of one voxel (|det D|).
    pub fn voxel_volume(&self) -> Mm3 {
        Mm3(self.directions.determinant().abs())
    }

    /// Direction rows as written in NRRD `space directions` (one vector per axis).
    pub fn direction_rows(&self) -> [[f64; 3]; 3] {
        let c = |a: usize| {
            let v = self.directions.column(a);
            [v[0], v[1], v[2]]
        };
        [c(0), c(1), c(2)]
    }
}

/// A 3-D raster with its geometry.
#[derive(Debug, Clone, PartialEq)]
pub struct Volume<T> {
    /// Samples, indexed `[[i, j, k]]` in file order.
    pub data: Array3<T>,
    /// Voxel-to-LPS map.
    pub geometry: Geometry,
}

impl<T: Clone> Volume<T> {
    /// Builds a volume from samples in file order (axis 0 fastest).
    pub fn from_file_order(
        sizes: [usize; 3],
        samples: Vec<T>,
        geometry: Geometry,
    ) -> Result<Self, VolumeError> {
        let expected = sizes.iter().product();
        if samples.len() != expected {
            return Err(VolumeError::ShapeMismatch {
                sizes: sizes.to_vec(),
                expected,
                actual: samples.len(),
            });
        }
        use ndarray::ShapeBuilder;
        let data = Array3::from_shape_vec((sizes[0], sizes[1], sizes[2]).f(), samples)
            .expect("length checked above");
        Ok(Self { data, geometry })
    }

    /// Samples in file order (axis 0 fastest).
    pub fn to_file_order(&self) -> Vec<T> {
        self.data.t().iter().cloned().collect()
    }

    /// Sizes per axis.
    pub fn sizes(&self) -> [usize; 3] {
        let s = self.data.shape();
        [s[0], s[1], s[2]]
    }
}

/// Geometry of a 2-D image: pixel index to a 2-D plane position in mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry2 {
    /// Column `a` is the step in mm along image axis `a`.
    pub directions: Matrix2<f64>,
    /// Position of the centre of pixel (0, 0).
    pub origin: Vector2<f64>,
}

impl Geometry2 {
    /// Unit pixels at the origin (images without geometry, e.g. PBM or PNG).
    pub fn unit() -> Self {
        Self {
            directions: Matrix2::identity(),
            origin: Vector2::zeros(),
        }
    }
    /// Pixel spacing per axis.
    pub fn spacing(&self) -> [Mm; 2] {
        [
            Mm(self.directions.column(0).norm()),
            Mm(self.directions.column(1).norm()),
        ]
    }
}

/// A 2-D raster, indexed `[[i, j]]` with `i` the fastest file axis (the image
/// column, x) and `j` the row (y, top to bottom for PBM and PNG).
#[derive(Debug, Clone, PartialEq)]
pub struct Image<T> {
    /// Pixels.
    pub data: Array2<T>,
    /// Pixel-to-plane map.
    pub geometry: Geometry2,
}

impl<T: Clone> Image<T> {
    /// Builds an image from samples in file order (axis 0 fastest).
    pub fn from_file_order(
        sizes: [usize; 2],
        samples: Vec<T>,
        geometry: Geometry2,
    ) -> Result<Self, VolumeError> {
        let expected = sizes[0] * sizes[1];
        if samples.len() != expected {
            return Err(VolumeError::ShapeMismatch {
                sizes: sizes.to_vec(),
                expected,
                actual: samples.len(),
            });
        }
        use ndarray::ShapeBuilder;
        let data = Array2::from_shape_vec((sizes[0], sizes[1]).f(), samples)
            .expect("length checked above");
        Ok(Self { data, geometry })
    }
    /// Samples in file order.
    pub fn to_file_order(&self) -> Vec<T> {
        self.data.t().iter().cloned().collect()
    }
}

/// The scalar types rhinomorph reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ScalarType {
    /// signed 8-bit
    Int8,
    /// unsigned 8-bit
    Uint8,
    /// signed 16-bit
    Int16,
    /// unsigned 16-bit
    Uint16,
    /// signed 32-bit
    Int32,
    /// unsigned 32-bit
    Uint32,
    /// IEEE single
    Float32,
    /// IEEE double
    Float64,
}

impl ScalarType {
    /// Bytes per sample.
    pub fn size(self) -> usize {
        match self {
            Self::Int8 | Self::Uint8 => 1,
            Self::Int16 | Self::Uint16 => 2,
            Self::Int32 | Self::Uint32 | Self::Float32 => 4,
            Self::Float64 => 8,
        }
    }
    /// Canonical NRRD type name.
    pub fn nrrd_name(self) -> &'static str {
        match self {
            Self::Int8 => "int8",
            Self::Uint8 => "uint8",
            Self::Int16 => "int16",
            Self::Uint16 => "uint16",
            Self::Int32 => "int32",
            Self::Uint32 => "uint32",
            Self::Float32 => "float",
            Self::Float64 => "double",
        }
    }
    /// Whether samples are integers (label volumes must be).
    pub fn is_integer(self) -> bool {
        !matches!(self, Self::Float32 | Self::Float64)
    }
}

/// A sample type of a raster.
pub trait Scalar: Copy + Send + Sync + PartialEq + std::fmt::Debug + 'static {
    /// Its type tag.
    const TYPE: ScalarType;
    /// The value as f64 (exact for every type but large u32/i32 in f32 math).
    fn to_f64(self) -> f64;
    /// The value as an integer label, `None` for floating types.
    fn to_label(self) -> Option<i64>;
    /// Little-endian bytes of one sample appended to `out`.
    fn write_le(self, out: &mut Vec<u8>);
    /// One sample from its bytes in the given byte order.
    fn from_bytes(b: &[u8], little_endian: bool) -> Self;
}

macro_rules! impl_scalar {
    ($t:ty, $tag:ident, $is_int:expr) => {
        impl Scalar for $t {
            const TYPE: ScalarType = ScalarType::$tag;
            fn to_f64(self) -> f64 {
                self as f64
            }
            fn to_label(self) -> Option<i64> {
                if $is_int { Some(self as i64) } else { None }
            }
            fn write_le(self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
            fn from_bytes(b: &[u8], little_endian: bool) -> Self {
                let arr = b.try_into().expect("caller passes exactly size_of bytes");
                if little_endian {
                    <$t>::from_le_bytes(arr)
                } else {
                    <$t>::from_be_bytes(arr)
                }
            }
        }
    };
}
impl_scalar!(i8, Int8, true);
impl_scalar!(u8, Uint8, true);
impl_scalar!(i16, Int16, true);
impl_scalar!(u16, Uint16, true);
impl_scalar!(i32, Int32, true);
impl_scalar!(u32, Uint32, true);
impl_scalar!(f32, Float32, false);
impl_scalar!(f64, Float64, false);

/// Calls `$body` with `$v` bound to the typed payload of an [`AnyVolume`] or [`AnyImage`].
#[macro_export]
macro_rules! dispatch_scalar {
    ($enum:ident, $value:expr, $v:ident => $body:expr) => {
        match $value {
            $enum::I8($v) => $body,
            $enum::U8($v) => $body,
            $enum::I16($v) => $body,
            $enum::U16($v) => $body,
            $enum::I32($v) => $body,
            $enum::U32($v) => $body,
            $enum::F32($v) => $body,
            $enum::F64($v) => $body,
        }
    };
}

macro_rules! any_raster {
    ($name:ident, $inner:ident, $doc:literal) => {
        #[doc = $doc]
        #[derive(Debug, Clone, PartialEq)]
        #[allow(missing_docs)]
        pub enum $name {
            I8($inner<i8>),
            U8($inner<u8>),
            I16($inner<i16>),
            U16($inner<u16>),
            I32($inner<i32>),
            U32($inner<u32>),
            F32($inner<f32>),
            F64($inner<f64>),
        }

        impl $name {
            /// Sample type.
            pub fn scalar_type(&self) -> ScalarType {
                fn tag<T: Scalar>(_: &$inner<T>) -> ScalarType {
                    T::TYPE
                }
                dispatch_scalar!($name, self, v => tag(v))
            }
            /// Count of voxels per non-zero integer value, when the raster is of an
            /// integer type and holds at most `max_distinct` distinct values
            /// (zero included); `None` otherwise.
            pub fn label_counts(&self, max_distinct: usize) -> Option<BTreeMap<i64, u64>> {
                dispatch_scalar!($name, self, v => count_labels(v.data.iter().copied(), max_distinct))
            }
            /// A copy with samples converted to f64.
            pub fn to_f64(&self) -> $inner<f64> {
                dispatch_scalar!($name, self, v => $inner {
                    data: v.data.mapv(|s| s.to_f64()),
                    geometry: v.geometry,
                })
            }
            /// A copy with samples converted to f32 (through f64: CT in HU).
            pub fn to_f32(&self) -> $inner<f32> {
                dispatch_scalar!($name, self, v => $inner {
                    data: v.data.mapv(|s| s.to_f64() as f32),
                    geometry: v.geometry,
                })
            }
        }
    };
}
any_raster!(
    AnyVolume,
    Volume,
    "A 3-D volume of any supported sample type."
);
any_raster!(AnyImage, Image, "A 2-D image of any supported sample type.");

impl AnyVolume {
    /// Geometry of the volume.
    pub fn geometry(&self) -> &Geometry {
        dispatch_scalar!(AnyVolume, self, v => &v.geometry)
    }
    /// Sizes per axis.
    pub fn sizes(&self) -> [usize; 3] {
        dispatch_scalar!(AnyVolume, self, v => v.sizes())
    }
    /// Integer samples as `i32` labels; floating volumes are refused
    /// (a label map must hold integers).
    pub fn to_labels(&self) -> Option<Volume<i32>> {
        if !self.scalar_type().is_integer() {
            return None;
        }
        Some(dispatch_scalar!(AnyVolume, self, v => Volume {
            data: v.data.mapv(|s| s.to_label().unwrap_or(0).clamp(i32::MIN as i64, i32::MAX as i64) as i32),
            geometry: v.geometry,
        }))
    }
}

impl AnyImage {
    /// Geometry of the image.
    pub fn geometry(&self) -> &Geometry2 {
        dispatch_scalar!(AnyImage, self, v => &v.geometry)
    }
    /// Sizes per axis.
    pub fn sizes(&self) -> [usize; 2] {
        dispatch_scalar!(AnyImage, self, v => { let s = v.data.shape(); [s[0], s[1]] })
    }
    /// Foreground mask: non-zero samples are `true`.
    pub fn to_mask(&self) -> Image<bool> {
        dispatch_scalar!(AnyImage, self, v => Image {
            data: v.data.mapv(|s| s.to_f64() != 0.0),
            geometry: v.geometry,
        })
    }
}

/// What a raster file holds: a 2-D image or a 3-D volume.
#[derive(Debug, Clone, PartialEq)]
pub enum Raster {
    /// A 2-D image.
    Image(AnyImage),
    /// A 3-D volume.
    Volume(AnyVolume),
}

impl Raster {
    /// Number of axes.
    pub fn dimension(&self) -> usize {
        match self {
            Self::Image(_) => 2,
            Self::Volume(_) => 3,
        }
    }
    /// The volume, or an error saying a 2-D file was given where a volume is required.
    pub fn into_volume(self) -> Result<AnyVolume, VolumeError> {
        match self {
            Self::Volume(v) => Ok(v),
            Self::Image(_) => Err(VolumeError::WrongDimension {
                expected: 3,
                actual: 2,
            }),
        }
    }
    /// The image, or an error saying a 3-D file was given where an image is required.
    pub fn into_image(self) -> Result<AnyImage, VolumeError> {
        match self {
            Self::Image(v) => Ok(v),
            Self::Volume(_) => Err(VolumeError::WrongDimension {
                expected: 2,
                actual: 3,
            }),
        }
    }
}

fn count_labels<T: Scalar>(
    samples: impl Iterator<Item = T>,
    max_distinct: usize,
) -> Option<BTreeMap<i64, u64>> {
    let mut counts: BTreeMap<i64, u64> = BTreeMap::new();
    for s in samples {
        let l = s.to_label()?;
        *counts.entry(l).or_insert(0) += 1;
        if counts.len() > max_distinct {
            return None;
        }
    }
    counts.remove(&0);
    Some(counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn oblique() -> Geometry {
        let d = Matrix3::new(0.5, 0.125, 0.0, -0.25, 0.75, 0.0, 0.0, 0.0625, 1.5);
        Geometry::new(d, Vector3::new(-10.0, 20.0, 5.0)).unwrap()
    }

    #[test]
    fn index_world_round_trip_on_oblique_geometry() {
        let g = oblique();
        let idx = Vector3::new(3.0, -2.5, 7.25);
        let w = g.index_to_world(idx);
        let back = g.world_to_index(&w);
        assert_relative_eq!(back, idx, epsilon = 1e-12);
        // Column 0 is the step of axis 0.
        let step = g.index_to_world(Vector3::new(1.0, 0.0, 0.0)).mm - g.origin;
        assert_relative_eq!(step, Vector3::new(0.5, -0.25, 0.0));
        assert_relative_eq!(g.voxel_volume().0, (0.5 * 0.75 + 0.25 * 0.125) * 1.5);
    }

    #[test]
    fn singular_and_non_finite_geometry_is_refused() {
        let d = Matrix3::new(1.0, 2.0, 0.0, 2.0, 4.0, 0.0, 0.0, 0.0, 1.0);
        assert!(matches!(
            Geometry::new(d, Vector3::zeros()),
            Err(VolumeError::SingularDirections(_))
        ));
        assert_eq!(
            Geometry::from_spacing([1.0, f64::NAN, 1.0], [0.0; 3]),
            Err(VolumeError::NonFiniteGeometry)
        );
    }

    #[test]
    fn file_order_is_axis0_fastest() {
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let v = Volume::from_file_order([2, 3, 1], (0..6).collect::<Vec<i16>>(), g).unwrap();
        assert_eq!(v.data[[1, 0, 0]], 1);
        assert_eq!(v.data[[0, 1, 0]], 2);
        assert_eq!(v.data[[1, 2, 0]], 5);
        assert_eq!(v.to_file_order(), (0..6).collect::<Vec<i16>>());
        assert!(matches!(
            Volume::from_file_order([2, 3, 2], vec![0i16; 6], g),
            Err(VolumeError::ShapeMismatch { expected: 12, .. })
        ));
    }

    #[test]
    fn label_counts_skip_zero_and_give_up_past_the_limit() {
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let v = AnyVolume::I16(Volume::from_file_order([4, 1, 1], vec![0i16, 3, 3, 5], g).unwrap());
        let c = v.label_counts(256).unwrap();
        assert_eq!(c.into_iter().collect::<Vec<_>>(), vec![(3, 2), (5, 1)]);
        assert!(v.label_counts(2).is_none());
        let f = AnyVolume::F32(Volume::from_file_order([1, 1, 1], vec![1.0f32], g).unwrap());
        assert!(f.label_counts(256).is_none());
        assert!(f.to_labels().is_none());
    }
}
