//! Skeletons of coronal cross-sections and the paper's per-passage labelling.
//!
//! Paper sections *Anatomical description of the individual nasal cavities*
//! (the medial axis by Zhang–Suen thinning) and *Per-passage CSA calculation*
//! (main branch point, branches cut at r = 3 mm, inferior / middle rules,
//! curve-by-curve then pixel-by-pixel labelling).
//!
//! - [`thin`]: binary thinning on a 256-entry lookup table, two variants
//!   ([`Method::Skimage`], the default, and [`Method::ZhangSuen`]).
//! - [`graph`]: the skeleton as a graph of end points, branch points and the
//!   pixel curves between them, with spur pruning by length in mm.
//! - [`label`]: right / left / common side split and the passage labels
//!   (inferior, middle, superior, common) of every mask pixel.
//! - [`stack`]: the labels of every slice of a coronal slice stack.
//!
//! # Array contract
//! Images are [`crate::volume::Image`]s indexed `[[i, j]]`. For thinning the
//! image is read like a picture: `i` is the column, `j` the row, and the
//! "north" neighbour of `(i, j)` is `(i, j - 1)` (the previous row), as in
//! PBM/PNG files and in scikit-image's `[row, col]` arrays. Pixels outside the
//! image are background. For labelling, a coronal slice is in the *slice
//! frame*: the image geometry maps pixel `(i, j)` to a plane position
//! `(x, z)` in mm, `x` = patient left positive (the mid-sagittal plane is
//! `x = 0`) and `z` = superior positive; see [`label`].

pub mod graph;
pub mod label;
pub mod stack;
pub mod thin;

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use graph::{Curve, Node, NodeKind, SkeletonGraph};
pub use label::{
    CavityLabels, LabelWarning, Passage, Side, SideLabels, SliceLabels, label_passages,
    label_slice, split_sides,
};
pub use stack::{label_stack, label_stack_slice, slice_geometry, slice_images};
pub use thin::thin;

/// Which thinning algorithm to run.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// scikit-image 0.26 `skeletonize` (2-D): Zhang–Suen's two subiterations on
    /// scikit-image's lookup table, which also removes staircase pixels, so that
    /// every curve pixel has exactly two neighbours (what the paper relies on).
    #[default]
    Skimage,
    /// The classic two-subiteration algorithm of Zhang & Suen, *A fast parallel
    /// algorithm for thinning digital patterns*, CACM 27(3), 1984, as published.
    ZhangSuen,
}

impl Method {
    /// The name used on the command line and in study files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Skimage => "skimage",
            Self::ZhangSuen => "zhang-suen",
        }
    }
}

/// Parameters of the skeleton stage.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SkeletonParams {
    /// Thinning algorithm (`"skimage"` or `"zhang-suen"`).
    pub method: Method,
    /// Spurs (curves from an end point to a branch point) shorter than this
    /// are removed before labelling, in mm. The paper is silent; 1 mm removes
    /// the one- and two-pixel spurs that boundary noise gives at typical CT
    /// pixel sizes (0.3–0.8 mm) without touching meatuses. 0 disables pruning.
    pub prune_spur_mm: f64,
    /// The three branches at the main branch point are cut at this distance
    /// from it before the inferior/middle rules are applied (paper: r = 3 mm).
    pub branch_cut_mm: f64,
    /// A branch point is a main-branch-point candidate only when three of
    /// its arms reach farther from it than its distance to the airway wall
    /// (the local half-width) plus this, in mm. The paper is silent; a spur
    /// from a bulge of one passage ends at the wall and fails, a meatus
    /// leaving the passage passes. 1 mm (four 0.25 mm slice pixels) is a
    /// margin for the staircase of the pixel wall; on the NasalSeg slices it
    /// removed the branch points that sat on bulges and floor corners
    /// (`examples/passages_real.rs`, README). 0 still applies the wall test.
    pub branch_min_excess_mm: f64,
}

impl Default for SkeletonParams {
    fn default() -> Self {
        Self {
            method: Method::Skimage,
            prune_spur_mm: 1.0,
            branch_cut_mm: 3.0,
            branch_min_excess_mm: 1.0,
        }
    }
}

impl SkeletonParams {
    /// Checks every field; the error names the field.
    pub fn validate(&self) -> Result<(), SkeletonError> {
        let check = |field: &'static str, v: f64, positive: bool| {
            if !v.is_finite() || v < 0.0 || (positive && v == 0.0) {
                Err(SkeletonError::InvalidParam {
                    field,
                    message: format!(
                        "must be a finite number {} mm, got {v}",
                        if positive { "> 0" } else { ">= 0" }
                    ),
                })
            } else {
                Ok(())
            }
        };
        check("prune_spur_mm", self.prune_spur_mm, false)?;
        check("branch_cut_mm", self.branch_cut_mm, true)?;
        check("branch_min_excess_mm", self.branch_min_excess_mm, false)?;
        Ok(())
    }
}

/// Errors of the skeleton stage.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SkeletonError {
    /// A parameter is out of range.
    #[error("skeleton parameter `{field}`: {message}")]
    InvalidParam {
        /// Field name as in the study file.
        field: &'static str,
        /// What was expected.
        message: String,
    },
    /// Two images that must share a grid do not.
    #[error("{what}: shape {actual:?} differs from the mask's {expected:?}")]
    ShapeMismatch {
        /// Which input.
        what: &'static str,
        /// The mask's shape.
        expected: [usize; 2],
        /// The other input's shape.
        actual: [usize; 2],
    },
    /// The image geometry cannot be used to measure distances.
    #[error("image geometry: {0}")]
    Geometry(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_values_and_valid() {
        let p = SkeletonParams::default();
        assert_eq!(p.method, Method::Skimage);
        assert_eq!(p.branch_cut_mm, 3.0);
        p.validate().unwrap();
    }

    #[test]
    fn serde_names_match_the_cli() {
        let p: SkeletonParams = toml::from_str("method = \"zhang-suen\"").unwrap();
        assert_eq!(p.method, Method::ZhangSuen);
        assert_eq!(p.branch_cut_mm, 3.0);
        let p: SkeletonParams = toml::from_str("method = \"skimage\"").unwrap();
        assert_eq!(p.method, Method::Skimage);
        assert!(toml::from_str::<SkeletonParams>("method = \"zhang\"").is_err());
        use clap::ValueEnum;
        let names: Vec<String> = Method::value_variants()
            .iter()
            .map(|m| m.to_possible_value().unwrap().get_name().to_string())
            .collect();
        assert_eq!(names, ["skimage", "zhang-suen"]);
        assert_eq!(Method::ZhangSuen.name(), "zhang-suen");
    }

    #[test]
    fn validate_names_the_field() {
        let p = SkeletonParams {
            branch_cut_mm: 0.0,
            ..Default::default()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("branch_cut_mm"), "{e}");
        let p = SkeletonParams {
            prune_spur_mm: f64::NAN,
            ..Default::default()
        };
        assert!(
            p.validate()
                .unwrap_err()
                .to_string()
                .contains("prune_spur_mm")
        );
    }
}
