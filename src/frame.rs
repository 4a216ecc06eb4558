//! Units and coordinate frames as types (ARCHITECTURE.md, *Conventions*).
//!
//! Every position inside rhinomorph is in millimetres. Which frame a point lives
//! in is part of its type, so a scan-space point cannot be passed where an
//! aligned-frame point is expected:
//!
//! * [`Lps`] — scan space: +x patient left, +y posterior, +z superior (DICOM,
//!   ITK, NRRD `left-posterior-superior`). NIfTI and RAS-NRRD files are converted
//!   to this frame on read.
//! * [`Aligned`] — aligned anatomical space: origin at AMS, +y from AMS to the
//!   choana, +z superior, +x patient left. True size (the subject's own scale).
//! * [`Normalised`] — the aligned frame scaled so that AMS–choana = 60 mm.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::marker::PhantomData;

/// A length in millimetres.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Mm(pub f64);

impl fmt::Display for Mm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} mm", self.0)
    }
}

/// An area in square millimetres.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Mm2(pub f64);

/// A volume in cubic millimetres (1 mL = 1000 mm³).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Mm3(pub f64);

impl Mm3 {
    /// The same volume in millilitres.
    pub fn to_ml(self) -> f64 {
        self.0 / 1000.0
    }
}

/// Marker of a coordinate frame.
pub trait Frame: Copy + Clone + fmt::Debug + Send + Sync + 'static {
    /// Short name written in tables and JSON (`"LPS"`, `"aligned"`, …).
    const NAME: &'static str;
}

/// Scan space, left-posterior-superior, millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lps;
/// Aligned anatomical space at true size (origin AMS, +y towards the choana).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Aligned;
/// Aligned anatomical space scaled to AMS–choana = 60 mm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Normalised;

impl Frame for Lps {
    const NAME: &'static str = "LPS";
}
impl Frame for Aligned {
    const NAME: &'static str = "aligned";
}
impl Frame for Normalised {
    const NAME: &'static str = "normalised";
}

/// A point in millimetres in frame `F`.
#[derive(Clone, Copy, PartialEq)]
pub struct Point<F: Frame> {
    /// Coordinates in mm.
    pub mm: Vector3<f64>,
    _frame: PhantomData<F>,
}

impl<F: Frame> Point<F> {
    /// A point from its coordinates in mm.
    pub fn new(x: f64, y: f64, z: f64) -> Self {
        Self::from_vector(Vector3::new(x, y, z))
    }
    /// A point from a coordinate vector in mm.
    pub fn from_vector(mm: Vector3<f64>) -> Self {
        Self {
            mm,
            _frame: PhantomData,
        }
    }
    /// Euclidean distance to another point of the same frame.
    pub fn distance(&self, other: &Self) -> Mm {
        Mm((self.mm - other.mm).norm())
    }
    /// Coordinates as an array.
    pub fn to_array(&self) -> [f64; 3] {
        [self.mm.x, self.mm.y, self.mm.z]
    }
}

impl<F: Frame> fmt::Debug for Point<F> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}({:.4}, {:.4}, {:.4}) mm",
            F::NAME,
            self.mm.x,
            self.mm.y,
            self.mm.z
        )
    }
}

/// A scan-space point (LPS mm).
pub type LpsPoint = Point<Lps>;

/// Converts a right-anterior-superior coordinate vector (NIfTI world,
/// NRRD `right-anterior-superior`) to LPS: x and y change sign.
pub fn ras_to_lps(v: Vector3<f64>) -> Vector3<f64> {
    Vector3::new(-v.x, -v.y, v.z)
}

/// Inverse of [`ras_to_lps`] (the map is its own inverse).
pub fn lps_to_ras(v: Vector3<f64>) -> Vector3<f64> {
    ras_to_lps(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ras_lps_flip_is_an_involution() {
        let v = Vector3::new(1.5, -2.0, 3.25);
        assert_eq!(ras_to_lps(v), Vector3::new(-1.5, 2.0, 3.25));
        assert_eq!(lps_to_ras(ras_to_lps(v)), v);
    }

    #[test]
    fn distance_is_euclidean() {
        let a = LpsPoint::new(0.0, 0.0, 0.0);
        let b = LpsPoint::new(3.0, 4.0, 0.0);
        assert_eq!(a.distance(&b), Mm(5.0));
        assert_eq!(format!("{a:?}"), "LPS(0.0000, 0.0000, 0.0000) mm");
    }
}
