//! Thinning benchmarks: the scikit-image horse (400 × 328) with both methods,
//! and a whole real coronal stack (P001 of ../shared/data/nasalseg, default
//! slice grid): thinning every slice, serially, and labelling every slice
//! (`label_stack`, rayon over slices). Skipped with a message when the
//! shared data are absent.

use criterion::{Criterion, criterion_group, criterion_main};
use rhinomorph::align::{Alignment, landmarks};
use rhinomorph::io::{self, ReadLimits, pbm};
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::skeleton::{Method, SkeletonParams, label_stack, thin};
use rhinomorph::slice::{self, SliceParams};
use std::hint::black_box;

#[path = "../common/mod.rs"]
mod common;
use common::shared;

fn horse(c: &mut Criterion) {
    let Some(path) = shared("reference-data/skimage-horse/horse.pbm") else {
        return;
    };
    let img = pbm::read(&path, &ReadLimits::default()).unwrap();
    for method in [Method::Skimage, Method::ZhangSuen] {
        c.bench_function(&format!("thin horse 400x328 {}", method.name()), |b| {
            b.iter(|| thin(black_box(img.data.view()), method))
        });
    }
}

fn real_stack(c: &mut Criterion) {
    let Some(path) = shared("data/nasalseg/labels/P001_seg.nrrd") else {
        return;
    };
    let labels = io::read_volume(&path, &ReadLimits::default())
        .unwrap()
        .to_labels()
        .unwrap();
    let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
    let a = Alignment::from_landmarks(&landmarks::from_label_mask(&m).unwrap(), 60.0).unwrap();
    let stack = slice::slice(&m, &a, &SliceParams::default()).unwrap();
    let masks: Vec<_> = (0..stack.len())
        .map(|i| stack.slice(i).mapv(|c| c != 0))
        .collect();
    let (nx, ny, nz) = stack.classes.dim();
    let mut g = c.benchmark_group("real stack");
    g.sample_size(10);
    for method in [Method::Skimage, Method::ZhangSuen] {
        g.bench_function(
            format!("thin P001 {ny} slices {nx}x{nz} {}", method.name()),
            |b| {
                b.iter(|| {
                    for s in &masks {
                        black_box(thin(black_box(s.view()), method));
                    }
                })
            },
        );
    }
    let params = SkeletonParams::default();
    g.bench_function(format!("label_stack P001 {ny} slices"), |b| {
        b.iter(|| label_stack(black_box(&stack), &params).unwrap())
    });
    g.finish();
}

criterion_group!(benches, horse, real_stack);
criterion_main!(benches);
