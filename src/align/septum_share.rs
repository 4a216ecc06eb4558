//! How much of a coronal plane's height the nasal septum still divides:
//! the choana rule of [`super::track`].
//!
//! Behind the point where the two cavities first meet, the septum's free
//! posterior edge (the vomer) still divides the upper part of the airway
//! for a few millimetres. The NasalSeg annotators put the cut between the
//! cavity labels and the nasopharynx label about where half of that height
//! is open. On the 9 cases with a CT, the first plane behind the tracked
//! join whose share is below 0.5 lies 0.0–1.8 mm from the label cut along y
//! (mean 0.53 mm; the join itself 0.0–5.3 mm in front of it, mean 1.58).
//! On the 27 label maps made unsided (`tests/choana_rule.rs`), whose
//! cavities the annotators keep apart up to the cut, the rule lies
//! −1.9…+3.0 mm from it (mean |Δ| 0.67 mm; the join 0.55 mm) and mends the
//! joins that come early (P044 −2.0 → +0.2 mm, P105 −1.6 → +0.6 mm).

use super::ams::PlaneAxes;
use nalgebra::Vector3;
use ndarray::Array2;

/// Lateral reach (mm) from the mid-sagittal plane within which a row must
/// hold air on both sides to count.
pub const SIDE_REACH_MM: f64 = 12.0;

/// Half-width of the midline band, in lateral pixels: a row is divided by
/// the septum when none of its air lies within this of the plane.
const MIDLINE_HALF_PX: f64 = 1.5;

/// Of the rows of `air` (pixel lines across the plane, one per step of the
/// in-plane axis nearer the head's up) that hold air within
/// [`SIDE_REACH_MM`] on both sides of the mid-sagittal plane, the share
/// whose air leaves the midline band free (tissue there: the septum).
/// `at(i, j)` is the LPS position (mm) of pixel (i, j) and `spacing` the
/// pixel size (mm) along the two array axes. A plane with no such row has
/// share 0.
pub fn septum_share(
    air: &Array2<bool>,
    at: impl Fn(usize, usize) -> Vector3<f64>,
    spacing: [f64; 2],
    axes: &PlaneAxes,
) -> f64 {
    let (n0, n1) = air.dim();
    if n0 == 0 || n1 == 0 {
        return 0.0;
    }
    let up = |i: usize, j: usize| axes.sup.dot(&at(i, j));
    // The array axis that steps along the head's up indexes the rows.
    let rows_on_axis0 =
        n0 > 1 && (n1 < 2 || (up(1, 0) - up(0, 0)).abs() > (up(0, 1) - up(0, 0)).abs());
    let (rows, cols, lateral_px) = if rows_on_axis0 {
        (n0, n1, spacing[1])
    } else {
        (n1, n0, spacing[0])
    };
    let band = MIDLINE_HALF_PX * lateral_px;
    let (mut open_both, mut divided) = (0usize, 0usize);
    for r in 0..rows {
        let (mut right, mut left, mut mid) = (false, false, false);
        for c in 0..cols {
            let (i, j) = if rows_on_axis0 { (r, c) } else { (c, r) };
            if !air[[i, j]] {
                continue;
            }
            let u = axes.normal.dot(&(at(i, j) - axes.point));
            if u.abs() <= band {
                mid = true;
            } else if u.abs() <= SIDE_REACH_MM {
                if u < 0.0 {
                    right = true;
                } else {
                    left = true;
                }
            }
        }
        if right && left {
            open_both += 1;
            if !mid {
                divided += 1;
            }
        }
    }
    if open_both == 0 {
        0.0
    } else {
        divided as f64 / open_both as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 41 × 30 plane of 0.5 × 1 mm pixels (x across, z up), the
    /// mid-sagittal plane at x = 10 mm.
    fn plane() -> (
        Array2<bool>,
        impl Fn(usize, usize) -> Vector3<f64>,
        PlaneAxes,
    ) {
        let at = |i: usize, j: usize| Vector3::new(0.5 * i as f64, 0.0, j as f64);
        let axes = PlaneAxes::new(Vector3::new(10.0, 0.0, 0.0), Vector3::x());
        (Array2::from_elem((41, 30), false), at, axes)
    }

    #[test]
    fn the_share_counts_the_rows_the_septum_still_divides() {
        let (mut air, at, axes) = plane();
        // Air 2–8 mm either side of the plane in rows 0–19; a septum 2 mm
        // thick (x 9–11 mm) in rows 0–14 only, air across it in rows 15–19.
        for j in 0..20 {
            for i in 0..41 {
                let x = 0.5 * i as f64;
                let side = (2.0..=8.0).contains(&(x - 10.0).abs());
                let open = j >= 15 && (x - 10.0).abs() < 2.0;
                air[[i, j]] = side || open;
            }
        }
        let share = septum_share(&air, &at, [0.5, 1.0], &axes);
        assert!((share - 15.0 / 20.0).abs() < 1e-12, "{share}");
        // A row with air on one side only does not count.
        for i in 0..20 {
            air[[i, 25]] = true;
        }
        assert!((septum_share(&air, &at, [0.5, 1.0], &axes) - 0.75).abs() < 1e-12);
        // No row with air on both sides: 0.
        assert_eq!(
            septum_share(&Array2::from_elem((41, 30), false), &at, [0.5, 1.0], &axes),
            0.0
        );
    }

    #[test]
    fn rows_follow_the_axis_that_steps_up_whichever_it_is() {
        let (mut air, _, axes) = plane();
        for j in 0..10 {
            for i in 0..41 {
                air[[i, j]] = (2.0..=8.0).contains(&(0.5 * i as f64 - 10.0).abs());
            }
        }
        let at = |i: usize, j: usize| Vector3::new(0.5 * i as f64, 0.0, j as f64);
        let transposed = air.t().to_owned();
        let at_t = |i: usize, j: usize| at(j, i);
        assert_eq!(septum_share(&air, at, [0.5, 1.0], &axes), 1.0);
        assert_eq!(septum_share(&transposed, at_t, [1.0, 0.5], &axes), 1.0);
    }
}
