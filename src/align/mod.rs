//! Stage `align`: landmarks (AMS, choana, mid-sagittal plane) and the
//! 7-degree-of-freedom alignment to the normalised frame.

pub mod air;
pub mod ams;
pub mod atlas;
pub mod ct;
pub mod landmarks;
pub mod septum_share;
pub mod track;
pub mod transform;

pub use landmarks::{Landmarks, Plane};
pub use transform::Alignment;

use thiserror::Error;

/// Errors of the `align` stage.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AlignError {
    /// A structure needed for a landmark is absent.
    #[error("the mask has no {0}: landmarks need the right and left cavities and the nasopharynx")]
    Missing(&'static str),
    /// Cavities and nasopharynx never touch.
    #[error("the cavities and the nasopharynx do not touch: no choana interface")]
    NoInterface,
    /// Too few septum points for a plane.
    #[error("only {0} septum points between the cavities: cannot fit the mid-sagittal plane")]
    NoSeptum(usize),
    /// AMS and choana too close.
    #[error("AMS {ams:?} and choana {choana:?} are {distance_mm:.1} mm apart (< 20 mm)")]
    TooClose {
        /// AMS, LPS mm.
        ams: [f64; 3],
        /// Choana, LPS mm.
        choana: [f64; 3],
        /// Their distance.
        distance_mm: f64,
    },
    /// AMS lies posterior of the choana.
    #[error("AMS {ams:?} is posterior of the choana {choana:?} (LPS y must be smaller)")]
    AmsPosterior {
        /// AMS, LPS mm.
        ams: [f64; 3],
        /// Choana, LPS mm.
        choana: [f64; 3],
    },
    /// A landmark lies outside the scan's field of view.
    #[error(
        "landmark {name} at {point:?} (LPS mm) lies outside the volume, which spans {lo:?} … {hi:?}"
    )]
    Outside {
        /// Landmark name.
        name: String,
        /// Its position, LPS mm.
        point: [f64; 3],
        /// Smallest LPS corner of the volume (voxel centres).
        lo: [f64; 3],
        /// Largest LPS corner.
        hi: [f64; 3],
    },
    /// The mid-sagittal normal is parallel to AMS→choana.
    #[error("the mid-sagittal normal is nearly parallel to AMS→choana")]
    DegenerateFrame,
}
