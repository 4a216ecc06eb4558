//! The paper's passage labelling against the synthetic cohort's ground truth
//! (issue 6): the segmentation and the per-voxel passage volume are sliced
//! through the same (true) alignment, every slice is labelled from the
//! segmentation alone, and per subject the share of cavity pixels whose
//! passage equals the truth is counted over the slices where the truth has
//! all three passages on that side. Target: ≥ 90 % per subject.

use rayon::prelude::*;
use rhinomorph::align::{Alignment, Landmarks, Plane};
use rhinomorph::phantom::PhantomParams;
use rhinomorph::phantom::cohort;
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::skeleton::{Passage, SkeletonParams, label_stack};
use rhinomorph::slice::{self, SliceParams};

/// Passage of a truth code `10·side + passage`.
fn truth_passage(code: u8) -> Passage {
    match code % 10 {
        1 => Passage::Inferior,
        2 => Passage::Middle,
        3 => Passage::Superior,
        _ => Passage::Common,
    }
}

struct Agreement {
    id: String,
    /// (agreeing, counted) pixels per side (right, left).
    sides: [(usize, usize); 2],
    /// Slices counted per side.
    slices: [usize; 2],
    /// Confusion: truth passage (rows I, M, S, C) × label (I, M, S, C).
    confusion: [[usize; 4]; 4],
}

fn index(p: Passage) -> usize {
    match p {
        Passage::Inferior => 0,
        Passage::Middle => 1,
        Passage::Superior => 2,
        Passage::Common => 3,
    }
}

fn measure(spec: &cohort::SubjectSpec, seed: u64) -> Agreement {
    let s = cohort::generate_one(spec, seed);
    let labels = rhinomorph::volume::Volume {
        data: s.rasters.seg.data.mapv(i32::from),
        geometry: s.rasters.seg.geometry,
    };
    let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
    let t = &s.truth;
    let lm = Landmarks {
        ams: t.ams,
        choana: t.choana,
        midsagittal: Plane {
            point: t.midsagittal.point,
            normal: t.midsagittal.normal,
        },
    };
    let a = Alignment::from_landmarks(&lm, 60.0).unwrap();
    let stack = slice::slice(&m, &a, &SliceParams::default()).unwrap();
    let truth = slice::sample_codes(&s.rasters.passages, &a, &stack);
    let out = label_stack(&stack, &SkeletonParams::default()).unwrap();
    let mut r = Agreement {
        id: spec.id.clone(),
        sides: [(0, 0); 2],
        slices: [0; 2],
        confusion: [[0; 4]; 4],
    };
    for (iy, lab) in out.iter().enumerate() {
        let tslice = truth.index_axis(ndarray::Axis(1), iy);
        let cslice = stack.classes.index_axis(ndarray::Axis(1), iy);
        for (k, side) in [1u8, 2].into_iter().enumerate() {
            let all_three = (1..=3).all(|p| tslice.iter().any(|&c| c == 10 * side + p));
            if !all_three {
                continue;
            }
            r.slices[k] += 1;
            for ((p, &c), &class) in tslice.indexed_iter().zip(cslice.iter()) {
                if class == 0 || c / 10 != side {
                    continue;
                }
                let want = truth_passage(c);
                let got = lab.passage[p].expect("every airway pixel is labelled");
                r.sides[k].1 += 1;
                if got == want {
                    r.sides[k].0 += 1;
                }
                r.confusion[index(want)][index(got)] += 1;
            }
        }
    }
    r
}

#[test]
fn passage_labels_agree_with_the_phantom_truth() {
    let specs = cohort::plan(Some(8), &[], &PhantomParams::default()).unwrap();
    let rows: Vec<Agreement> = specs.par_iter().map(|s| measure(s, 6)).collect();
    let mut worst = 1.0f64;
    for r in &rows {
        let (a, n) = (r.sides[0].0 + r.sides[1].0, r.sides[0].1 + r.sides[1].1);
        let share = a as f64 / n as f64;
        worst = worst.min(share);
        eprintln!(
            "{}: {:.1} % of {n} pixels (right {:.1} % over {} slices, left {:.1} % over {} slices); \
             truth rows I/M/S/C × label cols I/M/S/C {:?}",
            r.id,
            100.0 * share,
            100.0 * r.sides[0].0 as f64 / r.sides[0].1.max(1) as f64,
            r.slices[0],
            100.0 * r.sides[1].0 as f64 / r.sides[1].1.max(1) as f64,
            r.slices[1],
            r.confusion
        );
        assert!(
            r.slices[0] >= 10 && r.slices[1] >= 10,
            "{}: too few slices",
            r.id
        );
    }
    eprintln!("worst subject: {:.1} %", 100.0 * worst);
    assert!(
        worst >= 0.90,
        "worst subject agrees on {:.1} %",
        100.0 * worst
    );
}
