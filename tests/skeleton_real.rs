//! Passage labelling of whole real coronal stacks (three NasalSeg label
//! cases, sliced as `rhinomorph slice` does): every airway pixel gets a
//! passage, a side with a main branch point has all three passages, and the
//! main branch point is found where the middle meatus exists (posterior
//! turbinate region) and not in the vestibule / valve region, where the
//! airway is mostly a single slit. The vestibule and valve region is y < 5
//! mm: since session 10 AMS is the top of the floor's step down into the
//! vestibule, 2–16 mm behind the earlier trough-front AMS (8 of the 9 CT
//! cases 7–16 mm), so the region once at y < 15 mm now lies further forward. Measured:
//! at 35 ≤ y < 60 mm 90 / 96 / 100 % (P001 / P044 / P127) of the sides have a branch point; at
//! y < 5 mm 9.4 / 1.9 / 2.2 % (P001's right valve region is a wide blob
//! whose skeleton forks into its corners, which the rules cannot tell from
//! a meatus). The full table
//! over the 27 cases is printed by `examples/passages_real.rs`.

mod common;

/// The vestibule and valve region: y < 5 mm of the normalised frame.
const FRONT_MM: f64 = 5.0;

use rayon::prelude::*;
use rhinomorph::align::{Alignment, landmarks};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::skeleton::{Passage, Side, SkeletonParams, label_stack};
use rhinomorph::slice::{self, SliceParams};

/// (sides in slices with y < 5, of them with a branch point,
///  sides in slices with 35 ≤ y < 60, of them with a branch point)
fn fractions(id: &str) -> Option<[usize; 4]> {
    let p = common::shared(&format!("data/nasalseg/labels/{id}_seg.nrrd"))?;
    let labels = io::read_volume(p, &ReadLimits::default())
        .unwrap()
        .to_labels()
        .unwrap();
    let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
    let a = Alignment::from_landmarks(&landmarks::from_label_mask(&m).unwrap(), 60.0).unwrap();
    let stack = slice::slice(&m, &a, &SliceParams::default()).unwrap();
    let out = label_stack(&stack, &SkeletonParams::default()).unwrap();
    let mut c = [0usize; 4];
    for (i, lab) in out.iter().enumerate() {
        let s = stack.slice(i);
        for (v, p) in s.iter().zip(lab.passage.iter()) {
            assert_eq!(*v != 0, p.is_some(), "{id} slice {i}");
        }
        let y = stack.y_mm(i);
        for side in lab.sides.iter().filter(|s| s.side != Side::Common) {
            let hit = side.main_branch_point.is_some();
            if hit {
                for want in [Passage::Inferior, Passage::Middle, Passage::Superior] {
                    assert!(
                        side.passage.iter().any(|p| *p == Some(want)),
                        "{id} y = {y}: {want:?} missing on the {:?} side",
                        side.side
                    );
                }
            }
            let k = if y < FRONT_MM {
                0
            } else if (35.0..60.0).contains(&y) {
                2
            } else {
                continue;
            };
            c[k] += 1;
            c[k + 1] += hit as usize;
        }
    }
    Some(c)
}

#[test]
fn branch_points_where_the_middle_meatus_is() {
    let ids = ["P001", "P044", "P127"];
    let rows: Vec<(&str, Option<[usize; 4]>)> =
        ids.par_iter().map(|id| (*id, fractions(id))).collect();
    let mut checks = Vec::new();
    for (id, c) in rows {
        let Some(c) = c else { return };
        let front = c[1] as f64 / c[0] as f64;
        let back = c[3] as f64 / c[2] as f64;
        eprintln!(
            "{id}: branch point in {:.1} % of {} sides at y < {FRONT_MM} mm, {:.1} % of {} at 35 ≤ y < 60 mm",
            100.0 * front,
            c[0],
            100.0 * back,
            c[2]
        );
        checks.push((id, front, back));
    }
    for (id, front, back) in checks {
        // P001 measured 9.4 % (5 of 53 sides) with the step-top AMS.
        assert!(front <= 0.2, "{id}: {front}");
        assert!(back >= 0.85, "{id}: {back}");
    }
}
