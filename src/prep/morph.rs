//! Binary morphology by Euclidean balls, done with the exact distance
//! transform ([`super::edt`]) rather than a sliding structuring element, so
//! the ball is exact in millimetres for anisotropic voxels.
//!
//! * erosion by a ball of radius r: voxels farther than r from the background
//!   (voxels outside the array count as foreground for the erosion, i.e. the
//!   image border does not erode — see [`BorderMode`]);
//! * dilation by r: voxels within r of the set;
//! * opening = dilation of the erosion: the union of all r-balls that fit
//!   inside the set.

use super::edt::squared_edt;
use ndarray::{Array3, Zip};

/// How the outside of the array is treated by an erosion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BorderMode {
    /// Outside is background: the set is eroded from the array border.
    Background,
    /// Outside continues the set: the border does not erode (right for air that
    /// continues beyond a cropped field of view).
    Foreground,
}

/// Voxels whose distance to the complement is greater than `r_mm`.
pub fn erode(
    set: &Array3<bool>,
    spacing_mm: [f64; 3],
    r_mm: f64,
    border: BorderMode,
) -> Array3<bool> {
    let complement = set.mapv(|v| !v);
    let d2 = match border {
        BorderMode::Foreground => squared_edt(&complement, spacing_mm),
        BorderMode::Background => {
            // Pad by one voxel of background so the border counts as complement.
            let (a, b, c) = set.dim();
            let mut padded = Array3::from_elem((a + 2, b + 2, c + 2), true);
            padded
                .slice_mut(ndarray::s![1..a + 1, 1..b + 1, 1..c + 1])
                .assign(&complement);
            let d = squared_edt(&padded, spacing_mm);
            d.slice(ndarray::s![1..a + 1, 1..b + 1, 1..c + 1])
                .to_owned()
        }
    };
    let r2 = r_mm * r_mm;
    d2.mapv(|d| d > r2)
}

/// Voxels within `r_mm` of the set.
pub fn dilate(set: &Array3<bool>, spacing_mm: [f64; 3], r_mm: f64) -> Array3<bool> {
    let r2 = r_mm * r_mm;
    squared_edt(set, spacing_mm).mapv(|d| d <= r2)
}

/// Opening by a ball of radius `r_mm`: the union of the balls that fit in the set.
/// With [`BorderMode::Foreground`] the set is taken to continue beyond the
/// array (padded by `r_mm` on every side), so balls partly outside the field
/// of view count — air cut by the crop is opened like air inside it.
pub fn open(
    set: &Array3<bool>,
    spacing_mm: [f64; 3],
    r_mm: f64,
    border: BorderMode,
) -> Array3<bool> {
    let (a, b, c) = set.dim();
    let pad = match border {
        BorderMode::Foreground => spacing_mm.map(|s| (r_mm / s).ceil() as usize + 2),
        BorderMode::Background => [0; 3],
    };
    let mut padded = Array3::from_elem(
        (a + 2 * pad[0], b + 2 * pad[1], c + 2 * pad[2]),
        border == BorderMode::Foreground,
    );
    let inner = ndarray::s![pad[0]..pad[0] + a, pad[1]..pad[1] + b, pad[2]..pad[2] + c];
    padded.slice_mut(inner).assign(set);
    let core = erode(&padded, spacing_mm, r_mm, BorderMode::Background);
    let opened = dilate(&core, spacing_mm, r_mm);
    let mut out = opened.slice(inner).to_owned();
    // The dilated core never leaves the set (up to round-off at exactly r).
    Zip::from(&mut out).and(set).for_each(|o, &s| *o &= s);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opening_removes_a_thin_channel_and_keeps_a_fat_room() {
        // A 21×21×21 room joined to a 3-voxel-wide corridor.
        let mut set = Array3::from_elem((40, 21, 21), false);
        set.slice_mut(ndarray::s![0..21, .., ..]).fill(true);
        set.slice_mut(ndarray::s![21..40, 9..12, 9..12]).fill(true);
        let o = open(&set, [1.0; 3], 5.0, BorderMode::Foreground);
        assert!(o[[10, 10, 10]], "room centre kept");
        assert!(!o[[30, 10, 10]], "corridor removed");
        assert!(
            o.iter().zip(set.iter()).all(|(a, b)| !*a || *b),
            "opening is inside the set"
        );
        // Idempotent.
        let oo = open(&o, [1.0; 3], 5.0, BorderMode::Foreground);
        assert_eq!(o, oo);
        // A slab 4 voxels thick at the array border: too thin for a 5 mm ball
        // inside the array, but open when the set continues beyond the border.
        let mut slab = Array3::from_elem((30, 30, 30), false);
        slab.slice_mut(ndarray::s![0..4, .., ..]).fill(true);
        assert!(
            open(&slab, [1.0; 3], 5.0, BorderMode::Foreground)
                .iter()
                .zip(slab.iter())
                .all(|(a, b)| a == b)
        );
        assert!(
            open(&slab, [1.0; 3], 5.0, BorderMode::Background)
                .iter()
                .all(|v| !v)
        );
    }

    #[test]
    fn anisotropic_erosion_uses_millimetres() {
        let set = Array3::from_elem((41, 41, 7), true);
        // Border as background: along z (2 mm voxels) the centre is 4 voxels = 8 mm
        // from the first outside voxel; along x and y it is 21 × 0.5 = 10.5 mm.
        let e = erode(&set, [0.5, 0.5, 2.0], 7.9, BorderMode::Background);
        assert!(e[[20, 20, 3]]);
        let e = erode(&set, [0.5, 0.5, 2.0], 8.0, BorderMode::Background);
        assert!(!e[[20, 20, 3]]);
        // With the border as foreground nothing erodes.
        assert!(
            erode(&set, [0.5, 0.5, 2.0], 100.0, BorderMode::Foreground)
                .iter()
                .all(|v| *v)
        );
    }
}
