//! The tracked choana ([`rhinomorph::align::track`]) on the 27 real label
//! maps made unsided (every label 3, 4, 5 voxel plain air, as a CT's air
//! mask is), against the label choana (the centroid of the annotators'
//! cut between labels 3/4 and 5), along the label AMS → choana axis.
//!
//! The annotators keep a gap between labels 3 and 4 up to their cut, so on
//! these masks the join lies at the cut or behind it, and the septum-share
//! rule then looks behind the cut for the plane where less than half of
//! the height is divided. The rule was chosen on the 9 CT cases; this
//! checks it does not move the choana far on the 27 label cases.

mod common;

use nalgebra::Vector3;
use rayon::prelude::*;
use rhinomorph::align::{air, ams::PlaneAxes, landmarks, track};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::AirwayMask;
use rhinomorph::prep::mask::{self, MaskParams};

/// (join, septum-share rule) offsets (mm, + = behind) of the tracked choana
/// from the label choana along the AMS → choana axis.
fn offsets(path: &std::path::Path) -> (f64, f64) {
    let labels = io::read_volume(path, &ReadLimits::default())
        .unwrap()
        .to_labels()
        .unwrap();
    let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
    let lm = landmarks::from_label_mask(&m).unwrap();
    let unsided = AirwayMask::unsided(&m.airway(), m.classes.geometry);
    let (c, n) = air::plane(&unsided).unwrap();
    let axes = PlaneAxes::new(c, n);
    let axis = (Vector3::from(lm.choana) - Vector3::from(lm.ams)).normalize();
    let off = |share: f64| {
        let t = track::track_with(&unsided, &axes, share)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        (t.choana - Vector3::from(lm.choana)).dot(&axis)
    };
    (off(2.0), off(track::CHOANA_SEPTUM_SHARE))
}

#[test]
fn the_tracked_choana_of_the_label_masks_stays_near_the_annotators_cut() {
    let Some(root) = common::shared("data/nasalseg/labels") else {
        return;
    };
    let files = common::label_files(&root);
    assert_eq!(files.len(), 27);
    let offs: Vec<(f64, f64)> = files.par_iter().map(|p| offsets(p)).collect();
    for (p, (j, s)) in files.iter().zip(&offs) {
        println!(
            "{}: join {j:+.2} mm, septum share < {}: {s:+.2} mm",
            p.file_name().unwrap().to_string_lossy(),
            track::CHOANA_SEPTUM_SHARE
        );
    }
    let mean_abs = |f: fn(&(f64, f64)) -> f64| offs.iter().map(|o| f(o).abs()).sum::<f64>() / 27.0;
    let (mj, ms) = (mean_abs(|o| o.0), mean_abs(|o| o.1));
    let worst = offs.iter().map(|o| o.1.abs()).fold(0.0, f64::max);
    println!("mean |offset|: join {mj:.2} mm, rule {ms:.2} mm; worst rule {worst:.2} mm");
    // The rule never lies in front of the join.
    for (j, s) in &offs {
        assert!(s >= &(j - 1e-9), "rule {s} in front of the join {j}");
    }
    // Measured: mean 0.67 mm (the join 0.55), worst 2.99 mm (P087).
    assert!(ms <= 1.0, "mean |offset| {ms:.2} mm");
    assert!(worst <= 3.5, "worst {worst:.2} mm");
}
