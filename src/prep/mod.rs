//! Stage `prep`: from an input volume to an airway mask (paper, *Airway
//! segmentation*): label maps to a mask with side identity, CT to an air mask
//! with the outside air removed by an opening with a 10 mm ball, and
//! optionally without the sinuses ([`mask::drop_chambers`]).

pub mod components;
pub mod edt;
pub mod islands;
pub mod mask;
pub mod morph;
pub mod oral;
pub mod score;
pub mod slits;
pub mod voxelize;

pub use mask::{AirwayClass, AirwayMask, LabelSpec, MaskParams};

use thiserror::Error;

/// Errors of the `prep` stage.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum PrepError {
    /// A parameter is out of range.
    #[error("parameter `{field}`: {message}")]
    Param {
        /// Parameter name.
        field: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The label values asked for are not in the file.
    #[error(
        "labels {missing:?} are not in the volume; labels present: {present:?} (set them with --labels R,L,NP)"
    )]
    MissingLabels {
        /// Labels asked for but absent.
        missing: Vec<i32>,
        /// Non-zero labels present.
        present: Vec<i32>,
    },
    /// No voxel is below the air threshold.
    #[error(
        "no air below {threshold} HU: is this a CT in Hounsfield units? try a higher --threshold"
    )]
    NoAir {
        /// The threshold used.
        threshold: f64,
    },
    /// No air is left once the outside air is removed.
    #[error(
        "no air connected to the nasal cavity at {threshold} HU once the outside air is removed; try a higher --threshold (e.g. -300)"
    )]
    NoCavity {
        /// The threshold used.
        threshold: f64,
    },
    /// A mesh input is clearly not closed.
    #[error(
        "the mesh is not closed: {boundary_edges} of its {edges} edges ({:.1} %) lie on open rims; close its holes (e.g. in MeshLab or 3D Slicer) before voxelising it", share * 100.0
    )]
    OpenMesh {
        /// Edges used by one triangle.
        boundary_edges: usize,
        /// All edges.
        edges: usize,
        /// Their share.
        share: f64,
    },
}
