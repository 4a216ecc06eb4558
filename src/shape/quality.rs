//! Quality of the linear (PCA) shape model as a function of the number of
//! modes M: compactness, generalisation and specificity (Davies, Twining,
//! Cootes, Waterton & Taylor 2002, "A minimum description length approach to
//! statistical shape modeling", IEEE TMI 21:525; Styner et al. 2003,
//! "Evaluation of 3D correspondence methods for model building", IPMI;
//! ShapeWorks' "Evaluation" panel computes the same three curves).
//!
//! Shapes are the n aligned (Procrustes, tangent-space) configurations as
//! vectors `x_i` of length p·k; distances are Euclidean in that space
//! (Procrustes units: the configurations have unit centroid size).
//!
//! - **compactness** `C(M) = Σ_{m ≤ M} λ_m / Σ_m λ_m`: the fraction of the
//!   total shape variance the first M modes hold (Davies et al. give the
//!   unnormalised sum; the fraction is the same curve on a 0–1 scale).
//!   Higher is better.
//! - **generalisation** `G(M) = (1/n) Σ_i ‖x_i − x̂_i(M)‖`, leave-one-out:
//!   the model (mean and the first M modes) is rebuilt from the other n − 1
//!   shapes and `x_i` is reconstructed from its projection on those modes.
//!   The configurations keep the alignment of the full GPA (not re-aligned
//!   per fold, as in Styner et al.'s evaluation). M ≤ n − 2 (the most modes
//!   n − 1 shapes have). Lower is better.
//! - **specificity** `S(M) = (1/N) Σ_j min_i ‖y_j − x_i‖`: N shapes are
//!   sampled from the model, `y_j = x̄ + Σ_{m ≤ M} b_{jm} √λ_m φ_m` with
//!   `b ~ N(0, 1)` drawn from a ChaCha8 stream seeded by `seed`, and each is
//!   compared with its nearest training shape. Lower is better (the model
//!   generates shapes like the training ones).
//!
//! `model_quality.csv`: modes, compactness, generalisation, specificity
//! (generalisation empty above n − 2 modes).

use super::pca::{Pca, PcaParams, pca};
use super::{Config, ShapeError, ShapeResult};
use crate::report::plot::{FONT, Figure, palette};
use crate::report::table::Table;
use nalgebra::{DMatrix, DVector};
use plotters::coord::Shift;
use plotters::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Parameters of the model-quality evaluation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QualityParams {
    /// Most modes evaluated (fewer when the model has fewer).
    pub max_modes: usize,
    /// Random shapes drawn for the specificity (Davies et al.: 1000).
    pub samples: usize,
    /// Seed of the samples.
    pub seed: u64,
}

impl Default for QualityParams {
    fn default() -> Self {
        Self {
            max_modes: 20,
            samples: 1000,
            seed: 1,
        }
    }
}

impl QualityParams {
    /// Checks the values.
    pub fn validate(&self) -> ShapeResult<()> {
        if self.max_modes == 0 || self.samples == 0 {
            return Err(ShapeError::Params(
                "model quality needs max_modes ≥ 1 and samples ≥ 1".into(),
            ));
        }
        Ok(())
    }
}

/// One row of `model_quality.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct QualityRow {
    /// Number of modes M.
    pub modes: usize,
    /// Fraction of variance in the first M modes.
    pub compactness: f64,
    /// Mean leave-one-out reconstruction error (None when M > n − 2).
    pub generalisation: Option<f64>,
    /// Mean distance of model samples to their nearest training shape.
    pub specificity: f64,
}

fn vectors(configs: &[Config]) -> Vec<DVector<f64>> {
    let x = super::pca::two_d_array(configs);
    (0..x.nrows()).map(|i| x.row(i).transpose()).collect()
}

/// Standard normal deviate (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Compactness, generalisation and specificity for M = 1 … (see the module
/// docs), from the aligned configurations and their PCA.
pub fn model_quality(
    configs: &[Config],
    model: &Pca,
    params: &QualityParams,
) -> ShapeResult<Vec<QualityRow>> {
    params.validate()?;
    let n = configs.len();
    if n < 3 {
        return Err(ShapeError::TooFewSpecimens {
            what: "a model-quality evaluation",
            needed: 3,
            found: n,
        });
    }
    let modes = model.components().min(params.max_modes);
    let x = vectors(configs);
    let loo_modes = modes.min(n - 2);
    // generalisation: per left-out shape, the reconstruction error for every M
    let loo: Vec<Vec<f64>> = (0..n)
        .into_par_iter()
        .map(|i| -> ShapeResult<Vec<f64>> {
            let rest: Vec<Config> = configs
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(_, c)| c.clone())
                .collect();
            let m = pca(&rest, &PcaParams::default())?;
            let d = &x[i] - &m.mean;
            let mut recon = DVector::zeros(d.len());
            let mut out = Vec::with_capacity(loo_modes);
            for k in 0..loo_modes {
                if k < m.components() {
                    let v = m.loadings.column(k);
                    recon += v * v.dot(&d);
                }
                out.push((&d - &recon).norm());
            }
            Ok(out)
        })
        .collect::<ShapeResult<_>>()?;
    // specificity: the same standard-normal coefficients for every M
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let b = DMatrix::from_fn(params.samples, modes, |_, _| normal(&mut rng));
    let spec: Vec<Vec<f64>> = (0..params.samples)
        .into_par_iter()
        .map(|j| {
            let mut y = model.mean.clone();
            (0..modes)
                .map(|k| {
                    y += model.loadings.column(k) * (b[(j, k)] * model.eigenvalues[k].sqrt());
                    x.iter()
                        .map(|xi| (&y - xi).norm())
                        .fold(f64::INFINITY, f64::min)
                })
                .collect()
        })
        .collect();
    let mut cum = 0.0;
    Ok((0..modes)
        .map(|k| {
            cum += model.proportions[k];
            QualityRow {
                modes: k + 1,
                compactness: cum,
                generalisation: (k < loo_modes)
                    .then(|| loo.iter().map(|r| r[k]).sum::<f64>() / n as f64),
                specificity: spec.iter().map(|r| r[k]).sum::<f64>() / params.samples as f64,
            }
        })
        .collect())
}

/// `model_quality.csv`.
pub fn table(rows: &[QualityRow]) -> Table {
    Table::new("model_quality")
        .with("modes", rows.iter().map(|r| r.modes).collect::<Vec<_>>())
        .with(
            "compactness",
            rows.iter().map(|r| r.compactness).collect::<Vec<_>>(),
        )
        .with(
            "generalisation",
            rows.iter().map(|r| r.generalisation).collect::<Vec<_>>(),
        )
        .with(
            "specificity",
            rows.iter().map(|r| r.specificity).collect::<Vec<_>>(),
        )
}

/// The three curves against the number of modes: compactness (%) on the
/// left, generalisation and specificity (Procrustes distance) on the right.
#[derive(Debug, Clone)]
pub struct QualityFigure {
    /// The evaluation.
    pub rows: Vec<QualityRow>,
    /// Title.
    pub title: String,
}

fn e<E: std::fmt::Display>(x: E) -> String {
    x.to_string()
}

impl Figure for QualityFigure {
    fn size(&self) -> (u32, u32) {
        (1200, 520)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let root = root.titled(&self.title, (FONT, 22)).map_err(e)?;
        let (left, right) = root.split_horizontally(560);
        let m = self.rows.len().max(1) as f64;
        let xr = 0.5..(m + 0.5);
        let labels = self.rows.len().clamp(1, 20);
        // compactness
        let mut c = ChartBuilder::on(&left)
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(65)
            .caption("compactness", (FONT, 18))
            .build_cartesian_2d(xr.clone(), 0f64..100.0)
            .map_err(e)?;
        c.configure_mesh()
            .x_desc("modes")
            .y_desc("cumulative shape variance (%)")
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_labels(labels)
            .x_label_formatter(&|v| format!("{}", v.round() as i64))
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(WHITE)
            .draw()
            .map_err(e)?;
        let col = palette(0);
        let pts: Vec<(f64, f64)> = self
            .rows
            .iter()
            .map(|r| (r.modes as f64, 100.0 * r.compactness))
            .collect();
        c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
            .map_err(e)?;
        c.draw_series(pts.into_iter().map(|p| Circle::new(p, 4, col.filled())))
            .map_err(e)?;
        // generalisation and specificity
        let ymax = self
            .rows
            .iter()
            .flat_map(|r| [r.generalisation.unwrap_or(0.0), r.specificity])
            .fold(0.0f64, f64::max)
            .max(1e-9)
            * 1.1;
        let mut c = ChartBuilder::on(&right)
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .caption("generalisation and specificity", (FONT, 18))
            .build_cartesian_2d(xr, 0f64..ymax)
            .map_err(e)?;
        c.configure_mesh()
            .x_desc("modes")
            .y_desc("mean Procrustes distance")
            .x_labels(labels)
            .x_label_formatter(&|v| format!("{}", v.round() as i64))
            .y_label_formatter(&|v| format!("{v:.3}"))
            .label_style((FONT, 15))
            .axis_desc_style((FONT, 17))
            .light_line_style(WHITE)
            .draw()
            .map_err(e)?;
        type Series<'a> = (&'a str, Vec<(f64, f64)>, RGBColor);
        let series: [Series; 2] = [
            (
                "generalisation (leave-one-out)",
                self.rows
                    .iter()
                    .filter_map(|r| r.generalisation.map(|g| (r.modes as f64, g)))
                    .collect(),
                palette(1),
            ),
            (
                "specificity (model samples)",
                self.rows
                    .iter()
                    .map(|r| (r.modes as f64, r.specificity))
                    .collect(),
                palette(2),
            ),
        ];
        for (name, pts, col) in series {
            c.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                .map_err(e)?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
            c.draw_series(pts.into_iter().map(|p| Circle::new(p, 4, col.filled())))
                .map_err(e)?;
        }
        c.configure_series_labels()
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()
            .map_err(e)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Shapes on a 2-mode linear model plus tiny noise.
    fn two_mode_shapes(n: usize) -> Vec<Config> {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let base = Config::from_row_slice(5, 2, &[0., 0., 1., 0., 1., 1., 0., 1., 0.5, 0.5]);
        let m1 = Config::from_row_slice(5, 2, &[0.1, 0., -0.1, 0., 0., 0., 0., 0., 0., 0.]);
        let m2 = Config::from_row_slice(5, 2, &[0., 0., 0., 0., 0., 0.1, 0., -0.1, 0., 0.]);
        (0..n)
            .map(|_| {
                let (a, b) = (normal(&mut rng), 0.5 * normal(&mut rng));
                let mut c = &base + &m1 * a + &m2 * b;
                for v in c.iter_mut() {
                    *v += 1e-4 * normal(&mut rng);
                }
                c
            })
            .collect()
    }

    #[test]
    fn a_two_mode_population_is_captured_by_two_modes() {
        let shapes = two_mode_shapes(30);
        let model = pca(&shapes, &PcaParams::default()).unwrap();
        let q = model_quality(&shapes, &model, &QualityParams::default()).unwrap();
        assert!(q.len() >= 4);
        // compactness rises to ~1 at two modes
        assert!(q[0].compactness > 0.7 && q[0].compactness < 0.9, "{q:?}");
        assert!(q[1].compactness > 0.999, "{q:?}");
        // generalisation: error drops to the noise level at two modes
        let g: Vec<f64> = q.iter().map(|r| r.generalisation.unwrap()).collect();
        assert!(g[0] > 0.03 && g[1] < 1e-3, "{g:?}");
        assert!(g.windows(2).all(|w| w[1] <= w[0] + 1e-12));
        // specificity: samples spread further as modes are added (Davies
        // et al.: it rises with M), and modes of noise add nothing
        assert!(q[0].specificity < q[1].specificity, "{q:?}");
        assert!((q[3].specificity - q[1].specificity).abs() < 1e-3 * q[1].specificity);
        // seeded
        let again = model_quality(&shapes, &model, &QualityParams::default()).unwrap();
        assert_eq!(q, again);
        // a hand check of generalisation at M = 1 for shape 0
        let rest: Vec<Config> = shapes[1..].to_vec();
        let m = pca(&rest, &PcaParams::default()).unwrap();
        let x0 = DVector::from_fn(10, |j, _| shapes[0][(j / 2, j % 2)]);
        let d = &x0 - &m.mean;
        let v = m.loadings.column(0);
        let err = (&d - v * v.dot(&d)).norm();
        assert!(err > 0.0 && err < 3.0 * g[0]);
    }
}
