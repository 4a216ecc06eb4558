//! Stage `average`: mean control points, backward warping of every subject's
//! slice images into the common frame, per-pixel coverage counts, the median
//! mask (the average geometry), the frequency atlas and the overlap metrics
//! (paper, *Matching procedure* steps 2–4, *Geometry results*, Fig. 16).
//!
//! For slice `j`, the mean control points are `Ȳⱼ = (1/K) Σₖ Yₖⱼ` over the
//! subjects registered there. Subject `k`'s **binary slice image** (not its
//! skeleton) is carried to the common frame by the backward map
//! `p ↦ Tₖⱼ(p)`, `Tₖⱼ` the interpolating thin-plate spline `Ȳⱼ → Yₖⱼ`
//! (rigid fit for the `rigid` baseline, identity for `none`), sampled
//! bilinearly (class weights of the four neighbours; airway when the airway
//! weight ≥ 0.5, the class of largest weight). `Tₖⱼ` is evaluated exactly on
//! a coarse lattice every `warp_grid_px` pixels and bilinearly interpolated
//! in between (the spline is smooth; the error is measured in the tests).
//! Counts are accumulated subject by subject, so memory holds one subject
//! and the counts, never all images.
//!
//! - **Median mask**: pixels covered by at least `median_fraction · nⱼ`
//!   subjects (paper: n/2), `nⱼ` the subjects warped at slice `j`; its class
//!   is the most frequent one. With `filter_sigma_mm > 0` the frequency is
//!   first smoothed by a Gaussian of that σ (the paper's "filter").
//! - **Overlap** per slice: `jaccard = #(c = n) / #(c ≥ 1)` and the pooled
//!   pairwise Dice `Σ c(c−1) / ((n−1) Σ c)`.

pub mod agreement;
pub mod compare;
pub mod features;
pub mod run;
pub mod warp;

use crate::register::{Deformation, Registration, Tps2};
use crate::study::ParamError;
use ndarray::{Array2, Array3, Axis};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Parameters of the average (`[average]` in a study file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AverageParams {
    /// A pixel is in the average when at least this fraction of the subjects
    /// cover it (paper: n/2).
    pub median_fraction: f64,
    /// σ of the Gaussian applied to the frequency before the median, mm
    /// (the paper's "filter"; 0 = none).
    pub filter_sigma_mm: f64,
    /// The warp is evaluated exactly every this many pixels and interpolated between.
    pub warp_grid_px: usize,
    /// Feature matching (paper Table 1).
    pub features: features::FeatureParams,
}

impl Default for AverageParams {
    fn default() -> Self {
        Self {
            median_fraction: 0.5,
            filter_sigma_mm: 0.0,
            warp_grid_px: 4,
            features: features::FeatureParams::default(),
        }
    }
}

impl AverageParams {
    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |field, message: String| {
            Err(ParamError {
                section: "average",
                field,
                message,
            })
        };
        if !(self.median_fraction > 0.0 && self.median_fraction <= 1.0) {
            return bad(
                "median_fraction",
                format!("{} must be in (0, 1]", self.median_fraction),
            );
        }
        if !(self.filter_sigma_mm.is_finite() && self.filter_sigma_mm >= 0.0) {
            return bad(
                "filter_sigma_mm",
                format!("{} must be ≥ 0", self.filter_sigma_mm),
            );
        }
        if self.warp_grid_px == 0 || self.warp_grid_px > 64 {
            return bad(
                "warp_grid_px",
                format!("{} must be in 1..=64", self.warp_grid_px),
            );
        }
        Ok(())
    }
}

/// Mean of the registered control points per slice (`None` where no subject
/// was registered). `regs[k][j]` is subject `k`'s registration of slice `j`.
pub fn mean_control(
    regs: &[Vec<Option<Registration>>],
    slices: usize,
) -> Vec<Option<Vec<[f64; 2]>>> {
    (0..slices)
        .map(|j| {
            let ok: Vec<&Registration> = regs
                .iter()
                .filter_map(|r| r.get(j).and_then(|x| x.as_ref()))
                .filter(|r| r.failure.is_none())
                .collect();
            let first = ok.first()?;
            let mut m = vec![[0.0, 0.0]; first.control.len()];
            for r in &ok {
                for (a, c) in m.iter_mut().zip(&r.control) {
                    a[0] += c[0];
                    a[1] += c[1];
                }
            }
            let n = ok.len() as f64;
            Some(m.into_iter().map(|a| [a[0] / n, a[1] / n]).collect())
        })
        .collect()
}

/// The backward map `Ȳ → Y` of one subject's slice for a deformation family.
pub fn backward_map(
    mean: &[[f64; 2]],
    subject: &[[f64; 2]],
    deformation: Deformation,
) -> Option<Tps2> {
    match deformation {
        Deformation::None => Some(Tps2::affine([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]])),
        Deformation::Rigid => {
            let (r, t) = warp::rigid(mean, subject)?;
            Some(Tps2::affine(t, r))
        }
        Deformation::Tps { .. } => Tps2::fit(mean, subject, 0.0)
            .ok()
            .or_else(|| warp::rigid(mean, subject).map(|(r, t)| Tps2::affine(t, r))),
    }
}

/// Per-pixel coverage counts on the template's slice grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Coverage {
    /// Counts per class 1..=4 (`AirwayClass` right, left, nasopharynx, air):
    /// `counts[c − 1][[ix, j, iz]]`.
    pub counts: [Array3<u16>; 4],
    /// Subjects warped into each slice.
    pub subjects: Vec<u32>,
    /// Grid: first pixel centre `(x0, z0)` and pixel size, mm.
    pub grid: warp::Grid,
    /// Slice positions, mm.
    pub y_mm: Vec<f64>,
}

impl Coverage {
    /// Empty counts for `y_mm.len()` slices on `grid`.
    pub fn new(grid: warp::Grid, y_mm: Vec<f64>) -> Self {
        let shape = (grid.nx, y_mm.len(), grid.nz);
        Self {
            counts: std::array::from_fn(|_| Array3::zeros(shape)),
            subjects: vec![0; y_mm.len()],
            grid,
            y_mm,
        }
    }

    /// Adds one subject: `images[j]` is its slice at `y_mm[j]` (`None` where
    /// it has none), `maps[j]` the backward map (`None` = not warped there).
    pub fn add(
        &mut self,
        images: &[Option<warp::SliceImage<'_>>],
        maps: &[Option<Tps2>],
        grid_px: usize,
    ) {
        let grid = self.grid;
        let warped: Vec<Option<Array2<u8>>> = (0..self.y_mm.len())
            .into_par_iter()
            .map(|j| {
                let (img, map) = (images.get(j)?.as_ref()?, maps.get(j)?.as_ref()?);
                Some(warp::warp_classes(img, &grid, map, grid_px))
            })
            .collect();
        for (j, w) in warped.into_iter().enumerate() {
            let Some(w) = w else { continue };
            self.subjects[j] += 1;
            for ((ix, iz), &c) in w.indexed_iter() {
                if c > 0 {
                    self.counts[(c - 1) as usize][[ix, j, iz]] += 1;
                }
            }
        }
    }

    /// Total coverage count of slice `j`, `[[ix, iz]]`.
    pub fn total(&self, j: usize) -> Array2<u16> {
        let mut t = self.counts[0].index_axis(Axis(1), j).to_owned();
        for c in &self.counts[1..] {
            t += &c.index_axis(Axis(1), j);
        }
        t
    }

    /// Overlap of slice `j`: (jaccard, dice); `None` with fewer than two subjects.
    pub fn overlap(&self, j: usize) -> Option<(f64, f64)> {
        let n = self.subjects[j] as u64;
        if n < 2 {
            return None;
        }
        let t = self.total(j);
        let (mut all, mut any, mut sc, mut scc) = (0u64, 0u64, 0u64, 0u64);
        for &c in t.iter() {
            let c = c as u64;
            if c >= 1 {
                any += 1;
            }
            if c == n {
                all += 1;
            }
            sc += c;
            scc += c * c.saturating_sub(1);
        }
        if any == 0 {
            return None;
        }
        Some((
            all as f64 / any as f64,
            scc as f64 / ((n - 1) as f64 * sc as f64),
        ))
    }

    /// Frequency `count / n` per slice, `[[ix, j, iz]]` (0 where n = 0),
    /// smoothed in-plane by a Gaussian of `sigma_mm` when > 0.
    pub fn frequency(&self, sigma_mm: f64) -> Array3<f32> {
        let shape = (self.grid.nx, self.y_mm.len(), self.grid.nz);
        let mut f = Array3::<f32>::zeros(shape);
        for j in 0..self.y_mm.len() {
            let n = self.subjects[j];
            if n == 0 {
                continue;
            }
            let mut s = self.total(j).mapv(|c| c as f32 / n as f32);
            if sigma_mm > 0.0 {
                s = warp::gaussian(&s, sigma_mm / self.grid.pixel_mm);
            }
            f.index_axis_mut(Axis(1), j).assign(&s);
        }
        f
    }

    /// The median mask: classes `[[ix, j, iz]]` where the (filtered)
    /// frequency ≥ `fraction`, each the most frequent class there (ties to
    /// the lower class value).
    pub fn median(&self, fraction: f64, sigma_mm: f64) -> Array3<u8> {
        let f = self.frequency(sigma_mm);
        let mut out = Array3::<u8>::zeros(f.dim());
        for ((ix, j, iz), &v) in f.indexed_iter() {
            if self.subjects[j] == 0 || (v as f64) < fraction - 1e-6 {
                continue;
            }
            let mut best = 0u8;
            let mut bc = 0u16;
            for c in 0..4 {
                let k = self.counts[c][[ix, j, iz]];
                if k > bc {
                    bc = k;
                    best = c as u8 + 1;
                }
            }
            // A pixel that only the filter brought in (no subject covers it)
            // stays out: it has no class.
            out[[ix, j, iz]] = best;
        }
        out
    }
}
