//! # Shape statistics: a geometric-morphometrics engine
//!
//! The design (ARCHITECTURE.md, "shape") treats registered control points as
//! landmark / semilandmark data for Procrustes and PCA shape-variation
//! analysis. The reference implementation users compare against is the R
//! package **geomorph** (Adams, Collyer & Kaliontzopoulou; version 4.0.8):
//! its definitions are followed here and its numbers reproduced
//! (`tests/shape_geomorph.rs` compares against
//! `../shared/reference-data/geomorph-expected`).
//!
//! One submodule per analysis:
//! - [`data`]: landmark sets, slider (curve) tables and group tables in the long
//!   CSV layout (`specimen, specimen_name, landmark, x, y[, z]`), 2-D and 3-D;
//! - [`gpa`]: generalised Procrustes analysis as `geomorph::gpagen` (partial
//!   Procrustes, principal axes, tangent projection), converged or
//!   geomorph-compatible;
//! - [`sliding`]: sliding semilandmarks along curves (and surfaces) minimising
//!   bending energy (Bookstein 1997) or Procrustes distance;
//! - [`pca`]: PCA of the Procrustes residuals as `geomorph::gm.prcomp`, through
//!   the n × n Gram matrix when n < p·k;
//! - [`tps`]: thin-plate splines in 2-D and 3-D (deformation grids);
//! - [`formula`] and [`anova`]: model formulas (`shape ~ a * b`) checked against
//!   the group table, and the sequential (type I) sums of squares of a
//!   Procrustes ANOVA;
//! - [`rrpp`]: residual randomisation (RRPP) for the ANOVA's Z and P;
//! - [`pairwise`]: distances between group means (RRPP `pairwise`) and
//!   morphological disparity (geomorph `morphol.disparity`);
//! - [`symmetry`]: bilateral asymmetry of symmetric objects (geomorph
//!   `bilat.symmetry(object.sym = TRUE)`): symmetric and asymmetric
//!   components, directional and fluctuating asymmetry;
//! - [`quality`]: compactness, generalisation and specificity of the PCA
//!   model against the number of modes;
//! - [`nasal`]: the nasal configuration of a study — registered control
//!   points of every template slice in 3-D, sliders within the slice planes,
//!   left/right pairs from the symmetric template;
//! - [`analysis`]: the whole analysis on in-memory data (used by the CLI);
//! - [`tables`]: the output-contract tables;
//! - [`export`]: the TPS file format (`LM=`, `ID=`) read by geomorph
//!   `readland.tps` and MorphoJ;
//! - [`figures`]: PC scatter with 95 % ellipses, scree plot, mean shape with
//!   ±2 SD vectors, TPS deformation grid.
//!
//! Coordinates are p × k matrices (`nalgebra::DMatrix`), landmark i is row
//! i − 1. Procrustes coordinates are unitless (unit centroid size); centroid
//! sizes keep the input units.

pub mod analysis;
pub mod anova;
pub mod data;
pub mod export;
pub mod figures;
pub mod formula;
pub mod gpa;
#[cfg(feature = "lapack")]
pub mod lapack;
pub mod nasal;
pub mod pairwise;
pub mod pca;
pub mod quality;
pub mod rrpp;
pub mod sliding;
pub mod symmetry;
pub mod tables;
pub mod tps;

pub use data::{Groups, LandmarkSet, Slider, Sliders};
pub use gpa::{Compat, GpaParams, GpaResult, SlideCriterion, gpa};
pub use pca::{Pca, PcaParams, pca};

use thiserror::Error;

/// A configuration: p landmarks × k coordinates.
pub type Config = nalgebra::DMatrix<f64>;

/// What can go wrong in the shape stage (inputs are checked before any
/// computation; no stage panics on bad data).
#[derive(Debug, Error)]
pub enum ShapeError {
    /// Fewer specimens than the analysis needs.
    #[error("{what} needs at least {needed} specimens, got {found}")]
    TooFewSpecimens {
        /// The analysis.
        what: &'static str,
        /// Minimum.
        needed: usize,
        /// Present.
        found: usize,
    },
    /// Configurations of different sizes.
    #[error(
        "specimen `{specimen}` has {found_p} points in {found_k} dimensions, \
         but the first specimen has {p} points in {k} dimensions"
    )]
    PointCount {
        /// The offending specimen.
        specimen: String,
        /// Points found.
        found_p: usize,
        /// Dimensions found.
        found_k: usize,
        /// Points expected.
        p: usize,
        /// Dimensions expected.
        k: usize,
    },
    /// Only 2-D and 3-D coordinates are supported.
    #[error("coordinates must be 2-D or 3-D, got {0} dimensions")]
    Dimension(usize),
    /// A coordinate is NaN or infinite.
    #[error("specimen `{specimen}`, landmark {landmark}: coordinate is not a finite number")]
    NonFinite {
        /// The specimen.
        specimen: String,
        /// 1-based landmark number.
        landmark: usize,
    },
    /// A configuration whose points all coincide (centroid size 0).
    #[error("specimen `{0}` has centroid size 0 (all points coincide)")]
    Degenerate(String),
    /// A slider row names a landmark that does not exist or is inconsistent.
    #[error("sliders row {row}: {message}")]
    Slider {
        /// 1-based row of the slider table.
        row: usize,
        /// What is wrong.
        message: String,
    },
    /// A model formula that cannot be parsed.
    #[error("formula `{formula}`: {message}")]
    Formula {
        /// The formula text.
        formula: String,
        /// What is wrong.
        message: String,
    },
    /// A formula term that is not a column of the group table.
    #[error("formula term `{term}` is not a column of the groups file (columns: {columns})")]
    UnknownTerm {
        /// The term.
        term: String,
        /// The available columns, comma-separated.
        columns: String,
    },
    /// A group level with a single specimen (no within-group variation).
    #[error(
        "group `{level}` of column `{column}` has only one specimen ({specimen}); \
         every group needs at least two"
    )]
    SingletonGroup {
        /// Column of the groups file.
        column: String,
        /// The level.
        level: String,
        /// Its only specimen.
        specimen: String,
    },
    /// A specimen of the landmark file missing from the groups file.
    #[error("specimen `{0}` of the landmark file is not in the groups file")]
    MissingGroup(String),
    /// Invalid parameters.
    #[error("invalid parameter: {0}")]
    Params(String),
    /// A linear system that has no solution (e.g. coincident landmarks in a
    /// thin-plate spline).
    #[error("singular system: {0}")]
    Singular(String),
}

/// Result of the shape stage.
pub type ShapeResult<T> = Result<T, ShapeError>;
