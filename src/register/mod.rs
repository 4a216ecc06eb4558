//! Stage `register`: per-slice non-rigid registration of the template's
//! skeleton to each subject's (paper, *Matching procedure*): a thin-plate
//! spline carried by the template's control points ([`tps`]) fitted by
//! TPS-RPM ([`rpm`]).

pub mod rpm;
pub mod tps;

pub use rpm::{Deformation, Registration, RpmParams, TemplatePoints, register};
pub use tps::{ControlBasis, Tps2, TpsError};

use crate::study::ParamError;
use serde::{Deserialize, Serialize};

/// Parameters of the `register` stage (`[register]` in a study file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegisterParams {
    /// Final λ of the annealing used for the average (dimensionless,
    /// coordinates in mm of the normalised frame). Chosen on the synthetic
    /// cohort: on the 20-subject demo cohort λ = 10 gave the highest pooled
    /// Dice (mean over slices 0.80; 0.79 at λ = 1 and 100, 0.71 at 0.01,
    /// rigid 0.70, none 0.71; README, *Choosing λ*).
    pub lambda: f64,
    /// The λ values of the overlap-vs-stiffness study (paper Fig. 16), from
    /// very soft to very stiff; `rigid` and `none` are always added.
    pub lambdas: Vec<f64>,
    /// Target skeleton pixels are thinned to one point per cell of this size
    /// (mm) before matching, and so are the template's.
    pub point_spacing_mm: f64,
    /// A template slice whose control points spread less than this across
    /// their best-fitting line is registered and warped rigidly (mm).
    pub min_thickness_mm: f64,
    /// Annealing and softassign.
    pub rpm: RpmParams,
}

impl Default for RegisterParams {
    fn default() -> Self {
        Self {
            lambda: 10.0,
            lambdas: vec![0.01, 0.1, 1.0, 10.0, 100.0],
            point_spacing_mm: 0.75,
            min_thickness_mm: 2.0,
            rpm: RpmParams::default(),
        }
    }
}

impl RegisterParams {
    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |field, message: String| {
            Err(ParamError {
                section: "register",
                field,
                message,
            })
        };
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return bad(
                "lambda",
                format!("{} must be a finite number ≥ 0", self.lambda),
            );
        }
        if self.lambdas.is_empty() {
            return bad("lambdas", "must hold at least one λ".into());
        }
        if let Some(l) = self.lambdas.iter().find(|l| !(l.is_finite() && **l >= 0.0)) {
            return bad(
                "lambdas",
                format!("every λ must be a finite number ≥ 0, got {l}"),
            );
        }
        if !(self.point_spacing_mm.is_finite() && self.point_spacing_mm > 0.0) {
            return bad(
                "point_spacing_mm",
                format!("{} must be > 0", self.point_spacing_mm),
            );
        }
        self.rpm.validate().map_err(|message| ParamError {
            section: "register",
            field: "rpm",
            message,
        })
    }
}

/// Thins a point set to one point per square cell of side `cell_mm` (the
/// point closest to the cell's mean), in a deterministic order (cells in
/// row-major order of their index). Labels travel with their points.
pub fn decimate<L: Copy>(points: &[([f64; 2], L)], cell_mm: f64) -> Vec<([f64; 2], L)> {
    use std::collections::BTreeMap;
    let mut cells: BTreeMap<(i64, i64), Vec<usize>> = BTreeMap::new();
    for (i, (p, _)) in points.iter().enumerate() {
        let key = (
            (p[0] / cell_mm).floor() as i64,
            (p[1] / cell_mm).floor() as i64,
        );
        cells.entry(key).or_default().push(i);
    }
    cells
        .values()
        .map(|idx| {
            let n = idx.len() as f64;
            let m = idx.iter().fold([0.0, 0.0], |s, &i| {
                [s[0] + points[i].0[0] / n, s[1] + points[i].0[1] / n]
            });
            let best = idx
                .iter()
                .copied()
                .min_by(|&a, &b| {
                    let d = |i: usize| {
                        (points[i].0[0] - m[0]).powi(2) + (points[i].0[1] - m[1]).powi(2)
                    };
                    d(a).total_cmp(&d(b)).then(a.cmp(&b))
                })
                .expect("cells are not empty");
            points[best]
        })
        .collect()
}
