//! Stage `csa`: cross-sectional area per passage (paper, *Per-passage CSA
//! calculation*, Figs. 14, 18, 19).
//!
//! "The different parts are labelled separately and the number of pixels
//! with each label counted": per slice, per side (right / left / common) and
//! per passage (inferior / middle / superior / common, plus `total` per
//! side), the **area** is the pixel count times the pixel area, so the
//! passages of a side sum to its total exactly. Added for CFD users: the
//! **wetted perimeter** — the length of the side's boundary contour that
//! borders tissue, from marching squares smoothed by Taubin λ|μ
//! ([`contour`]), split among the passages by the pixel inside each contour
//! vertex (so a boundary shared with another passage or side is not wall,
//! and the passages' perimeters add up to the side's) — and the **hydraulic
//! diameter** `4A / P`.
//!
//! Units (ARCHITECTURE.md): positions `y_mm` in the normalised frame (AMS–
//! choana = 60 mm, so subjects line up); areas and lengths in true size —
//! the normalised values times `s²` and `s`, `s = ams_choana_mm / 60` (the
//! alignment is a similarity, so the scale is isotropic).
//!
//! The population summary across subjects is [`population`].

pub mod contour;
pub mod population;

use crate::skeleton::{Passage, Side, SliceLabels};
use ndarray::{Array2, ArrayView2};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of the CSA stage.
#[derive(Debug, Error, PartialEq)]
pub enum CsaError {
    /// A parameter is out of range.
    #[error("csa parameter `{field}`: {problem}")]
    Param {
        /// Field name.
        field: &'static str,
        /// What is wrong.
        problem: String,
    },
    /// Inputs disagree.
    #[error("csa input: {0}")]
    Input(String),
}

/// Parameters of the CSA stage (the paper gives none: these are ours).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CsaParams {
    /// Taubin λ|μ pairs applied to each boundary contour before its length
    /// is taken ([`contour::SMOOTHING_ITERATIONS`]); 0 = raw marching squares.
    pub smoothing_iterations: usize,
}

impl Default for CsaParams {
    fn default() -> Self {
        Self {
            smoothing_iterations: contour::SMOOTHING_ITERATIONS,
        }
    }
}

impl CsaParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), CsaError> {
        if self.smoothing_iterations > 1000 {
            return Err(CsaError::Param {
                field: "smoothing_iterations",
                problem: format!("{} is more than 1000", self.smoothing_iterations),
            });
        }
        Ok(())
    }
}

/// The `passage` column of `csa.csv`: a passage, or the side's total.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Part {
    /// One passage.
    Passage(Passage),
    /// The whole side.
    Total,
}

impl Part {
    /// Name as written in tables.
    pub fn name(self) -> &'static str {
        match self {
            Part::Passage(p) => p.name(),
            Part::Total => "total",
        }
    }
    /// Parts in table order.
    pub const ALL: [Part; 5] = [
        Part::Passage(Passage::Inferior),
        Part::Passage(Passage::Middle),
        Part::Passage(Passage::Superior),
        Part::Passage(Passage::Common),
        Part::Total,
    ];
}

/// Sides in table order.
pub const SIDES: [Side; 3] = [Side::Right, Side::Left, Side::Common];

/// One row of `csa.csv` (without the subject).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CsaRow {
    /// Slice position, mm (normalised frame).
    pub y_mm: f64,
    /// Side.
    pub side: Side,
    /// Passage or total.
    pub part: Part,
    /// Pixel count.
    pub pixels: usize,
    /// Area, mm² (true size).
    pub area_mm2: f64,
    /// Wetted perimeter, mm (true size).
    pub perimeter_mm: f64,
    /// Hydraulic diameter 4A/P, mm (true size); `None` when P = 0.
    pub hydraulic_diameter_mm: Option<f64>,
}

/// Per-pixel side and passage of one slice: the labelling of the `skeleton`
/// stage, or a ground truth in the same form.
#[derive(Debug, Clone, Copy)]
pub struct SliceParts<'a> {
    /// Side of each airway pixel (`None` outside).
    pub side: ArrayView2<'a, Option<Side>>,
    /// Passage of each airway pixel (`None` outside).
    pub passage: ArrayView2<'a, Option<Passage>>,
}

impl<'a> From<&'a SliceLabels> for SliceParts<'a> {
    fn from(l: &'a SliceLabels) -> Self {
        Self {
            side: l.side.view(),
            passage: l.passage.view(),
        }
    }
}

/// Measures one slice (pixel size `pixel_mm` in the normalised frame, true
/// size = normalised × `scale`): a row for every side and part with at
/// least one pixel, in the order of [`SIDES`] and [`Part::ALL`].
pub fn measure_slice(
    parts: SliceParts<'_>,
    y_mm: f64,
    pixel_mm: f64,
    scale: f64,
    params: &CsaParams,
) -> Result<Vec<CsaRow>, CsaError> {
    if parts.side.dim() != parts.passage.dim() {
        return Err(CsaError::Input(format!(
            "side labels {:?} and passage labels {:?} differ in shape",
            parts.side.dim(),
            parts.passage.dim()
        )));
    }
    if !(pixel_mm > 0.0 && pixel_mm.is_finite() && scale > 0.0 && scale.is_finite()) {
        return Err(CsaError::Input(format!(
            "pixel size {pixel_mm} mm and scale {scale} must be positive and finite"
        )));
    }
    let airway: Array2<bool> = parts.side.mapv(|s| s.is_some());
    let len_mm = pixel_mm * scale;
    let part_index = |p: Option<Passage>| match p.unwrap_or(Passage::Common) {
        Passage::Inferior => 0,
        Passage::Middle => 1,
        Passage::Superior => 2,
        Passage::Common => 3,
    };
    let mut rows = Vec::new();
    for side in SIDES {
        let inside: Array2<bool> = parts.side.mapv(|s| s == Some(side));
        let mut pixels = [0usize; 5];
        for (s, p) in parts.side.iter().zip(parts.passage.iter()) {
            if *s == Some(side) {
                pixels[part_index(*p)] += 1;
                pixels[4] += 1;
            }
        }
        if pixels[4] == 0 {
            continue;
        }
        // One contour per side; its wetted length is split among passages.
        let mut wetted = contour::wetted_by_owner(
            inside.view(),
            airway.view(),
            params.smoothing_iterations,
            4,
            |[i, j]| part_index(parts.passage[[i, j]]),
        );
        wetted.push(wetted.iter().sum());
        for (k, part) in Part::ALL.into_iter().enumerate() {
            if pixels[k] == 0 {
                continue;
            }
            let area_mm2 = pixels[k] as f64 * len_mm * len_mm;
            let perimeter_mm = wetted[k] * len_mm;
            rows.push(CsaRow {
                y_mm,
                side,
                part,
                pixels: pixels[k],
                area_mm2,
                perimeter_mm,
                hydraulic_diameter_mm: (perimeter_mm > 0.0).then(|| 4.0 * area_mm2 / perimeter_mm),
            });
        }
    }
    Ok(rows)
}

/// Side and passage images of a ground-truth passage code slice (codes
/// `10·side + passage` of `phantom::raster::passage_code`: side 1 right,
/// 2 left, 3 common; passage 1 inferior, 2 middle, 3 superior, 4 common;
/// 0 outside).
pub fn parts_from_codes(codes: ArrayView2<u8>) -> (Array2<Option<Side>>, Array2<Option<Passage>>) {
    let side = codes.mapv(|c| match c / 10 {
        1 => Some(Side::Right),
        2 => Some(Side::Left),
        3 => Some(Side::Common),
        _ => None,
    });
    let passage = codes.mapv(|c| match (c / 10, c % 10) {
        (1..=3, 1) => Some(Passage::Inferior),
        (1..=3, 2) => Some(Passage::Middle),
        (1..=3, 3) => Some(Passage::Superior),
        (1..=3, _) => Some(Passage::Common),
        _ => None,
    });
    (side, passage)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ASCII art: `.` outside, `i`/`m`/`s`/`c` right-side passages, `L`
    /// left common; columns are x (axis 0), rows z (axis 1).
    fn parse(art: &str) -> (Array2<Option<Side>>, Array2<Option<Passage>>) {
        let lines: Vec<&str> = art
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .collect();
        let (nx, nz) = (lines[0].len(), lines.len());
        let mut side = Array2::from_elem((nx, nz), None);
        let mut passage = Array2::from_elem((nx, nz), None);
        for (j, l) in lines.iter().enumerate() {
            for (i, ch) in l.chars().enumerate() {
                let (s, p) = match ch {
                    'i' => (Side::Right, Passage::Inferior),
                    'm' => (Side::Right, Passage::Middle),
                    's' => (Side::Right, Passage::Superior),
                    'c' => (Side::Right, Passage::Common),
                    'L' => (Side::Left, Passage::Common),
                    _ => continue,
                };
                side[[i, j]] = Some(s);
                passage[[i, j]] = Some(p);
            }
        }
        (side, passage)
    }

    #[test]
    fn passages_sum_to_the_total_and_scale_is_true_size() {
        let (side, passage) = parse(
            "
            ..........
            .sss...LL.
            .mms...LL.
            .mmi...LL.
            .iii......
            ..........",
        );
        let p = SliceParts {
            side: side.view(),
            passage: passage.view(),
        };
        let rows = measure_slice(p, 12.0, 0.5, 1.2, &CsaParams::default()).unwrap();
        let get = |s: Side, part: Part| rows.iter().find(|r| r.side == s && r.part == part);
        let right: usize = [Passage::Inferior, Passage::Middle, Passage::Superior]
            .iter()
            .map(|&q| get(Side::Right, Part::Passage(q)).unwrap().pixels)
            .sum();
        assert_eq!(right, 12);
        assert_eq!(get(Side::Right, Part::Total).unwrap().pixels, 12);
        assert!(get(Side::Right, Part::Passage(Passage::Common)).is_none());
        let l = get(Side::Left, Part::Total).unwrap();
        assert_eq!(l.pixels, 6);
        // 6 px of (0.5 mm · 1.2)² = 2.16 mm².
        assert!((l.area_mm2 - 6.0 * 0.36).abs() < 1e-12);
        assert_eq!(l.y_mm, 12.0);
        // Raw contour of a 2 × 3 block: sides of 1, 2, 1, 2 px and four corner cuts of √2/2.
        let raw = measure_slice(
            p,
            12.0,
            0.5,
            1.2,
            &CsaParams {
                smoothing_iterations: 0,
            },
        )
        .unwrap();
        let lr = raw
            .iter()
            .find(|r| r.side == Side::Left && r.part == Part::Total)
            .unwrap();
        let expect = (6.0 + 4.0 * std::f64::consts::FRAC_1_SQRT_2) * 0.6;
        assert!(
            (lr.perimeter_mm - expect).abs() < 1e-12,
            "{}",
            lr.perimeter_mm
        );
        assert!((lr.hydraulic_diameter_mm.unwrap() - 4.0 * 2.16 / expect).abs() < 1e-12);
        // The passages' wetted perimeters add up to the side's.
        let sum: f64 = rows
            .iter()
            .filter(|r| r.side == Side::Right && r.part != Part::Total)
            .map(|r| r.perimeter_mm)
            .sum();
        let total = rows
            .iter()
            .find(|r| r.side == Side::Right && r.part == Part::Total)
            .unwrap()
            .perimeter_mm;
        assert!((sum - total).abs() < 1e-9, "{sum} vs {total}");
    }

    /// A digitised disc: hydraulic diameter within 2 % of 2r.
    #[test]
    fn disc_hydraulic_diameter() {
        for r_mm in [2.0, 5.0, 11.0, 20.0] {
            let px = 0.25;
            let n = (2.0 * r_mm / px) as usize + 8;
            let c = n as f64 / 2.0 + 0.3;
            let side = Array2::from_shape_fn((n, n), |(i, j)| {
                ((i as f64 - c).hypot(j as f64 - c) * px <= r_mm).then_some(Side::Left)
            });
            let passage = side.mapv(|s| s.map(|_| Passage::Common));
            let p = SliceParts {
                side: side.view(),
                passage: passage.view(),
            };
            let rows = measure_slice(p, 0.0, px, 1.0, &CsaParams::default()).unwrap();
            let t = rows.iter().find(|r| r.part == Part::Total).unwrap();
            let dh = t.hydraulic_diameter_mm.unwrap();
            assert!((dh / (2.0 * r_mm) - 1.0).abs() < 0.02, "r {r_mm}: Dh {dh}");
            let per = t.perimeter_mm / (2.0 * std::f64::consts::PI * r_mm);
            assert!((per - 1.0).abs() < 0.02, "r {r_mm}: P ratio {per}");
        }
    }

    #[test]
    fn truth_codes_become_parts() {
        let codes = ndarray::arr2(&[[0u8, 11, 12], [23, 34, 99]]);
        let (s, p) = parts_from_codes(codes.view());
        assert_eq!(s[[0, 1]], Some(Side::Right));
        assert_eq!(p[[0, 2]], Some(Passage::Middle));
        assert_eq!(s[[1, 0]], Some(Side::Left));
        assert_eq!(p[[1, 0]], Some(Passage::Superior));
        assert_eq!(
            (s[[1, 1]], p[[1, 1]]),
            (Some(Side::Common), Some(Passage::Common))
        );
        assert_eq!((s[[0, 0]], s[[1, 2]]), (None, None));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let side = Array2::from_elem((3, 3), None);
        let passage = Array2::from_elem((3, 2), None);
        let p = SliceParts {
            side: side.view(),
            passage: passage.view(),
        };
        assert!(measure_slice(p, 0.0, 0.25, 1.0, &CsaParams::default()).is_err());
        assert!(
            CsaParams {
                smoothing_iterations: 5000
            }
            .validate()
            .is_err()
        );
    }
}
