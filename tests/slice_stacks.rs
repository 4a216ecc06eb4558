//! Coronal slicing of real label cases: areas integrate to the volume, and a
//! pose change made through the header alone does not change the stack.

mod common;

use nalgebra::{Rotation3, Vector3};
use rayon::prelude::*;
use rhinomorph::align::{Alignment, Landmarks, Plane, landmarks};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::slice::{self, SliceParams};
use rhinomorph::volume::{Geometry, Volume};

fn load(id: &str) -> Option<Volume<i32>> {
    let p = common::shared(&format!("data/nasalseg/labels/{id}_seg.nrrd"))?;
    Some(
        io::read_volume(p, &ReadLimits::default())
            .unwrap()
            .to_labels()
            .unwrap(),
    )
}

#[test]
fn slice_areas_integrate_to_the_aligned_volume() {
    let ids = ["P001", "P016", "P044", "P087", "P127"];
    ids.par_iter().for_each(|id| {
        let Some(labels) = load(id) else { return };
        let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
        let lm = landmarks::from_label_mask(&m).unwrap();
        let a = Alignment::from_landmarks(&lm, 60.0).unwrap();
        let stack = slice::slice(&m, &a, &SliceParams::default()).unwrap();
        // Allowed up to 0.5 % of the airway outside the default grid:
        // measured 0 except P016 (353 voxels laterally, 0.35 %) with the
        // step-top AMS and the z range −76…54 mm (session 10).
        let airway = m.count();
        eprintln!(
            "{id}: {} of {airway} airway voxels outside the slice grid",
            stack.clipped_voxels
        );
        assert!(
            stack.clipped_voxels * 200 <= airway,
            "{id}: {} airway voxels outside the slice grid",
            stack.clipped_voxels
        );
        let area_sum: f64 =
            (0..stack.len()).map(|i| stack.area_mm2(i)).sum::<f64>() * stack.spacing_mm;
        let volume = m.volume_mm3() * a.scale_factor.powi(3);
        let rel = (area_sum - volume).abs() / volume;
        eprintln!(
            "{id}: Σ area × spacing = {area_sum:.0} mm³, aligned volume {volume:.0} mm³ ({:.2} %)",
            100.0 * rel
        );
        assert!(rel < 0.03, "{id}: {area_sum} vs {volume}");
        // Side identity survives: both cavities and the nasopharynx appear.
        for c in 1..=3u8 {
            assert!(
                stack.classes.iter().any(|v| *v == c),
                "{id}: class {c} missing from the stack"
            );
        }
    });
}

#[test]
fn a_pose_change_through_the_header_gives_the_same_stack() {
    let Some(labels) = load("P001") else { return };
    let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
    let lm = landmarks::from_label_mask(&m).unwrap();
    let a = Alignment::from_landmarks(&lm, 60.0).unwrap();
    let base = slice::slice(&m, &a, &SliceParams::default()).unwrap();
    // Rotate the scan 12° about an oblique axis and translate it, in the header only.
    let r = Rotation3::from_axis_angle(
        &nalgebra::Unit::new_normalize(Vector3::new(0.3, -0.5, 0.8)),
        12f64.to_radians(),
    );
    let t = Vector3::new(14.0, -31.5, 7.25);
    let g = m.classes.geometry;
    let moved_geometry = Geometry::new(r.matrix() * g.directions, r * g.origin + t).unwrap();
    let mut moved = m.clone();
    moved.classes.geometry = moved_geometry;
    let mv = |p: [f64; 3]| {
        let q = r * Vector3::from(p) + t;
        [q.x, q.y, q.z]
    };
    let n = r * Vector3::from(lm.midsagittal.normal);
    let lm2 = Landmarks {
        ams: mv(lm.ams),
        choana: mv(lm.choana),
        midsagittal: Plane {
            point: mv(lm.midsagittal.point),
            normal: [n.x, n.y, n.z],
        },
    };
    let a2 = Alignment::from_landmarks(&lm2, 60.0).unwrap();
    let other = slice::slice(&moved, &a2, &SliceParams::default()).unwrap();
    assert_eq!(base.classes.dim(), other.classes.dim());
    let total = base.classes.iter().filter(|c| **c != 0).count();
    let differ = base
        .classes
        .iter()
        .zip(other.classes.iter())
        .filter(|(x, y)| x != y)
        .count();
    let frac = differ as f64 / total as f64;
    eprintln!(
        "pose change: {differ} of {total} airway pixels differ ({:.4} %)",
        100.0 * frac
    );
    assert!(frac < 0.01, "{frac}");
    // The automatic landmarks of the moved copy agree with the analytic ones.
    let lm3 = landmarks::from_label_mask(&moved).unwrap();
    for (x, y) in [(lm3.ams, lm2.ams), (lm3.choana, lm2.choana)] {
        assert!(
            (Vector3::from(x) - Vector3::from(y)).norm() < 1.5,
            "{x:?} vs {y:?}"
        );
    }
}
