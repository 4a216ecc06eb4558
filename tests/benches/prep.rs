//! Kernels of the `prep`, `align` and `slice` stages on one real CT case
//! (P001 of ../shared/data/nasalseg; skipped with a message when absent).

use criterion::{Criterion, criterion_group, criterion_main};
use rhinomorph::align::{Alignment, ct as ct_lm, landmarks};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::edt::squared_edt;
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::prep::morph::{self, BorderMode};
use rhinomorph::prep::slits::{self, SlitParams};
use rhinomorph::slice::{self, SliceParams};

#[path = "../common/mod.rs"]
mod common;
use common::shared;

fn benches(c: &mut Criterion) {
    let (Some(ct_path), Some(lab_path)) = (
        shared("data/nasalseg/ct/P001_img.nrrd"),
        shared("data/nasalseg/labels/P001_seg.nrrd"),
    ) else {
        return;
    };
    let ct = io::read_volume(&ct_path, &ReadLimits::default())
        .unwrap()
        .to_f32();
    let s = ct.geometry.spacing();
    let sp = [s[0].0, s[1].0, s[2].0];
    let air = ct.data.mapv(|hu| hu < -400.0);
    let mut g = c.benchmark_group("prep_P001_ct_153x205x52");
    g.sample_size(10);
    g.bench_function("exact_edt_anisotropic", |b| {
        b.iter(|| squared_edt(&air, sp))
    });
    g.bench_function("opening_10mm_ball", |b| {
        b.iter(|| morph::open(&air, sp, 10.0, BorderMode::Foreground))
    });
    g.bench_function("ct_airway_mask", |b| {
        b.iter(|| mask::from_ct(&ct, &MaskParams::default()).unwrap())
    });
    // The `drop_sinuses` option: chambers and islands, then (after the
    // landmarks) the mouth's air, the roof cells and the slit growth.
    let (air_mask, _) = mask::from_ct(&ct, &MaskParams::default()).unwrap();
    g.bench_function("ct_drop_sinuses", |b| {
        b.iter(|| ct_lm::drop_sinuses(&air_mask, &MaskParams::default()).unwrap())
    });
    let dropped = ct_lm::drop_sinuses(&air_mask, &MaskParams::default())
        .unwrap()
        .0;
    g.bench_function("ct_landmarks_floor_ams", |b| {
        b.iter(|| ct_lm::from_ct_with(&ct, &dropped, ct_lm::CtAms::Floor).unwrap())
    });
    let ct_landmarks = ct_lm::from_ct_with(&ct, &dropped, ct_lm::CtAms::Floor).unwrap();
    g.bench_function("ct_roof_cells", |b| {
        b.iter(|| ct_lm::drop_roof_cells(&dropped, &ct_landmarks))
    });
    g.bench_function("ct_mouth_air_dijkstra", |b| {
        b.iter(|| {
            rhinomorph::prep::oral::drop_oral_air(
                &dropped,
                ct_landmarks.ams.into(),
                ct_landmarks.choana.into(),
                ct_landmarks.midsagittal.normal.into(),
                &rhinomorph::prep::oral::OralParams::default(),
            )
        })
    });
    g.bench_function("ct_slit_growth", |b| {
        b.iter(|| slits::grow_into_slits(&dropped, &ct, &SlitParams::default(), slits::unsided))
    });
    let labels = io::read_volume(&lab_path, &ReadLimits::default())
        .unwrap()
        .to_labels()
        .unwrap();
    let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
    let lm = landmarks::from_label_mask(&m).unwrap();
    let a = Alignment::from_landmarks(&lm, 60.0).unwrap();
    g.bench_function("landmarks_from_labels", |b| {
        b.iter(|| landmarks::from_label_mask(&m).unwrap())
    });
    g.bench_function("slice_stack_1mm_0.25mm", |b| {
        b.iter(|| slice::slice(&m, &a, &SliceParams::default()).unwrap())
    });
    g.finish();
}

criterion_group!(prep, benches);
criterion_main!(prep);
