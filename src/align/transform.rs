//! The 7-degree-of-freedom alignment (paper, *3D mesh model alignment*): AMS
//! at the origin, AMS→choana along +y, +x patient left (the mid-sagittal
//! normal made orthogonal to y, which fixes the roll the paper leaves free),
//! +z = x × y superior; a uniform scale brings AMS–choana to 60 mm.

use super::AlignError;
use super::landmarks::Landmarks;
use crate::frame::{Aligned, LpsPoint, Normalised, Point};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

/// Scan space (LPS) to the aligned frames.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Alignment {
    /// AMS in LPS mm (the origin of the aligned frame).
    pub ams_lps: [f64; 3],
    /// Rows: the aligned x, y, z axes as LPS unit vectors.
    pub rotation: [[f64; 3]; 3],
    /// True AMS–choana distance in mm.
    pub ams_choana_mm: f64,
    /// 60 / ams_choana_mm.
    pub scale_factor: f64,
}

/// Target AMS–choana distance of the normalised frame (paper: 60 mm).
pub const NORMALISED_AMS_CHOANA_MM: f64 = 60.0;

impl Alignment {
    /// The alignment defined by the landmarks, scaled to `target_mm` (60 mm).
    pub fn from_landmarks(lm: &Landmarks, target_mm: f64) -> Result<Self, AlignError> {
        super::landmarks::lm_check(lm)?;
        let ams = Vector3::from(lm.ams);
        let y = (Vector3::from(lm.choana) - ams).normalize();
        let n = Vector3::from(lm.midsagittal.normal);
        let x = n - y * n.dot(&y);
        if x.norm() < 0.2 {
            return Err(AlignError::DegenerateFrame);
        }
        let x = x.normalize();
        let z = x.cross(&y);
        let d = lm.ams_choana_mm();
        Ok(Self {
            ams_lps: lm.ams,
            rotation: [[x.x, x.y, x.z], [y.x, y.y, y.z], [z.x, z.y, z.z]],
            ams_choana_mm: d,
            scale_factor: target_mm / d,
        })
    }

    fn r(&self) -> Matrix3<f64> {
        Matrix3::from_fn(|i, j| self.rotation[i][j])
    }

    /// Scan point to the true-size aligned frame.
    pub fn to_aligned(&self, p: &LpsPoint) -> Point<Aligned> {
        Point::from_vector(self.r() * (p.mm - Vector3::from(self.ams_lps)))
    }
    /// Scan point to the normalised frame.
    pub fn to_normalised(&self, p: &LpsPoint) -> Point<Normalised> {
        Point::from_vector(self.r() * (p.mm - Vector3::from(self.ams_lps)) * self.scale_factor)
    }
    /// Normalised point back to scan space.
    pub fn normalised_to_lps(&self, p: &Point<Normalised>) -> LpsPoint {
        LpsPoint::from_vector(
            self.r().transpose() * (p.mm / self.scale_factor) + Vector3::from(self.ams_lps),
        )
    }
}
