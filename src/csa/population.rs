//! The population band of a CSA quantity per position (`csa_population.csv`):
//! per side, part and slice position, the number of subjects with that part
//! there, their mean and the 10th, 50th and 90th percentiles, and where the
//! average geometry falls within them.
//!
//! Choices: a subject counts at a position only where it has the part (a
//! row in `csa.csv`): a middle meatus that is not split off in a slice is
//! not an area of zero. Percentiles are R's type 7 (linear interpolation of
//! the order statistics, `quantile()`'s default, numpy's `linear`). The
//! percentile of the average is the mid-rank one, `100 · (#below + ½ #equal) / n`.

use super::{CsaRow, Part};
use crate::skeleton::Side;
use std::collections::BTreeMap;

/// Summary of one position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PopulationRow {
    /// Side.
    pub side: Side,
    /// Passage or total.
    pub part: Part,
    /// Position, mm (normalised frame).
    pub y_mm: f64,
    /// Subjects with this part here.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// 10th percentile.
    pub p10: f64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// The average geometry's value here, when it has the part.
    pub average: Option<f64>,
    /// Mid-rank percentile (0–100) of the average within the subjects.
    pub average_percentile: Option<f64>,
}

impl PopulationRow {
    /// True when the average lies within [p10, p90].
    pub fn average_in_band(&self) -> Option<bool> {
        self.average.map(|a| a >= self.p10 && a <= self.p90)
    }
}

/// Quantile `q` ∈ [0, 1] of ascending `sorted` values (R type 7).
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    let h = (n - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(n - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Mid-rank percentile (0–100) of `x` among ascending `sorted`.
pub fn percentile_of(sorted: &[f64], x: f64) -> f64 {
    let below = sorted.iter().filter(|&&v| v < x).count() as f64;
    let equal = sorted.iter().filter(|&&v| v == x).count() as f64;
    100.0 * (below + 0.5 * equal) / sorted.len() as f64
}

/// A position: side index, part, y in µm (so that positions of stacks on
/// one grid coincide).
type Key = (u8, Part, i64);

/// The values seen at one position: side, y (mm) and one value per subject.
type Seen = (Side, f64, Vec<f64>);

/// Key of a row's position.
fn key(row: &CsaRow) -> Key {
    let s = match row.side {
        Side::Right => 0,
        Side::Left => 1,
        Side::Common => 2,
    };
    (s, row.part, (row.y_mm * 1000.0).round() as i64)
}

/// Accumulates the values of one quantity subject by subject.
#[derive(Debug, Clone)]
pub struct Accumulator {
    value: fn(&CsaRow) -> Option<f64>,
    values: BTreeMap<Key, Seen>,
}

impl Accumulator {
    /// An empty accumulator of the quantity `value` picks from a row.
    pub fn new(value: fn(&CsaRow) -> Option<f64>) -> Self {
        Self {
            value,
            values: BTreeMap::new(),
        }
    }

    /// Adds one subject's rows.
    pub fn add(&mut self, rows: &[CsaRow]) {
        for r in rows {
            if let Some(v) = (self.value)(r) {
                self.values
                    .entry(key(r))
                    .or_insert_with(|| (r.side, r.y_mm, Vec::new()))
                    .2
                    .push(v);
            }
        }
    }

    /// The summary per position (sides, parts and positions in table
    /// order), with the average's rows placed in it.
    pub fn summarise(&self, average: Option<&[CsaRow]>) -> Vec<PopulationRow> {
        let avg: BTreeMap<_, f64> = average
            .unwrap_or(&[])
            .iter()
            .filter_map(|r| (self.value)(r).map(|v| (key(r), v)))
            .collect();
        self.values
            .iter()
            .map(|(k, (side, y_mm, v))| {
                let mut s = v.clone();
                s.sort_by(f64::total_cmp);
                let a = avg.get(k).copied();
                PopulationRow {
                    side: *side,
                    part: k.1,
                    y_mm: *y_mm,
                    n: s.len(),
                    mean: s.iter().sum::<f64>() / s.len() as f64,
                    p10: quantile(&s, 0.1),
                    p50: quantile(&s, 0.5),
                    p90: quantile(&s, 0.9),
                    average: a,
                    average_percentile: a.map(|a| percentile_of(&s, a)),
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::skeleton::Passage;

    #[test]
    fn quantiles_match_r_type_7() {
        // R: quantile(c(1, 2, 4, 8, 16), c(.1, .5, .9)) = 1.4 4 12.8
        let s = [1.0, 2.0, 4.0, 8.0, 16.0];
        assert!((quantile(&s, 0.1) - 1.4).abs() < 1e-12);
        assert_eq!(quantile(&s, 0.5), 4.0);
        assert!((quantile(&s, 0.9) - 12.8).abs() < 1e-12);
        assert_eq!(quantile(&[3.0], 0.9), 3.0);
        assert_eq!(percentile_of(&s, 4.0), 50.0);
        assert_eq!(percentile_of(&s, 100.0), 100.0);
        assert_eq!(percentile_of(&s, 0.0), 0.0);
    }

    fn row(y: f64, side: Side, part: Part, area: f64) -> CsaRow {
        CsaRow {
            y_mm: y,
            side,
            part,
            pixels: 1,
            area_mm2: area,
            perimeter_mm: 1.0,
            hydraulic_diameter_mm: Some(4.0 * area),
        }
    }

    #[test]
    fn bands_per_position_count_only_subjects_with_the_part() {
        let mut acc = Accumulator::new(|r| Some(r.area_mm2));
        let mid = Part::Passage(Passage::Middle);
        for a in [10.0, 20.0, 30.0] {
            acc.add(&[
                row(1.0, Side::Right, Part::Total, a),
                row(2.0, Side::Right, mid, a / 10.0),
            ]);
        }
        acc.add(&[row(1.0, Side::Right, Part::Total, 40.0)]);
        let avg = [row(1.0, Side::Right, Part::Total, 25.0)];
        let out = acc.summarise(Some(&avg));
        assert_eq!(out.len(), 2);
        let t = out.iter().find(|r| r.part == Part::Total).unwrap();
        assert_eq!(t.n, 4);
        assert_eq!(t.mean, 25.0);
        assert_eq!(t.p50, 25.0);
        assert_eq!(t.average_percentile, Some(50.0));
        assert_eq!(t.average_in_band(), Some(true));
        let m = out.iter().find(|r| r.part == mid).unwrap();
        assert_eq!((m.n, m.average), (3, None));
    }
}
