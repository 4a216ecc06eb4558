//! Kernels of the `register` and `average` stages on real slices: TPS-RPM
//! of one template slice (the symmetric P001 at y = 30 mm) to one subject
//! slice (P044 at y = 30 mm), and the TPS fit + backward warp of one slice.
//! Skipped with a message when ../shared is absent.

use criterion::{Criterion, criterion_group, criterion_main};
use rhinomorph::average::run::stack_grid;
use rhinomorph::average::warp::{SliceImage, warp_classes};
use rhinomorph::io::ReadLimits;
use rhinomorph::pipeline::prepare::{Input, prepare, read_stack};
use rhinomorph::register::{Deformation, RegisterParams, Tps2, decimate, register};
use rhinomorph::skeleton::SkeletonParams;
use rhinomorph::template::{TemplateParams, TemplateSlice, symmetrise};
use std::path::PathBuf;

#[path = "../common/mod.rs"]
mod common;
use common::shared;

fn benches(c: &mut Criterion) {
    let (Some(a), Some(b)) = (
        shared("data/nasalseg/labels/P001_seg.nrrd"),
        shared("data/nasalseg/labels/P044_seg.nrrd"),
    ) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let prep = |id: &str, p: &PathBuf| {
        prepare(
            id,
            p,
            Input::Labels(Default::default()),
            &Default::default(),
            &SkeletonParams::default(),
            dir.path(),
            &ReadLimits::default(),
            None,
        )
        .unwrap()
    };
    let (pa, pb) = (prep("P001", &a), prep("P044", &b));
    let sa = read_stack(&pa.stack_path).unwrap();
    let sb = read_stack(&pb.stack_path).unwrap();
    let at = |s: &rhinomorph::slice::SliceStack, y: f64| {
        (0..s.len())
            .find(|&i| (s.y_mm(i) - y).abs() < 1e-6)
            .unwrap()
    };
    let (ia, ib) = (at(&sa, 30.0), at(&sb, 30.0));
    let rp = RegisterParams::default();
    let t = TemplateSlice::build(
        symmetrise(
            sa.classes.index_axis(ndarray::Axis(1), ia),
            rhinomorph::skeleton::Side::Right,
        ),
        &rhinomorph::skeleton::slice_geometry(&sa),
        30.0,
        &SkeletonParams::default(),
        &TemplateParams::default(),
        rp.point_spacing_mm,
        rp.min_thickness_mm,
    )
    .unwrap();
    let target: Vec<([f64; 2], ())> = pb
        .skeleton
        .iter()
        .find(|s| (s.y_mm - 30.0).abs() < 1e-6)
        .unwrap()
        .points
        .iter()
        .map(|p| (p.xz, ()))
        .collect();
    let target: Vec<[f64; 2]> = decimate(&target, rp.point_spacing_mm)
        .into_iter()
        .map(|p| p.0)
        .collect();
    let d = Deformation::Tps { lambda: rp.lambda };
    let r = register(&t.points, &target, d, &rp.rpm);
    eprintln!(
        "TPS-RPM P001 (symmetric) → P044 at y = 30 mm: K = {} control points, N = {} template points, \
         M = {} target points; {} updates, mean distance {:.3} mm",
        t.control.len(),
        t.points.points.len(),
        target.len(),
        r.iterations,
        r.mean_dist_mm
    );
    c.bench_function("tps_rpm_real_slice_pair", |bch| {
        bch.iter(|| register(&t.points, &target, d, &rp.rpm))
    });
    let mean: Vec<[f64; 2]> = t.control.iter().map(|c| c.xz).collect();
    let img = SliceImage {
        classes: sb.classes.index_axis(ndarray::Axis(1), ib),
        grid: stack_grid(&sb),
    };
    let out = stack_grid(&sa);
    c.bench_function("tps_fit_and_warp_one_slice", |bch| {
        bch.iter(|| {
            let m = Tps2::fit(&mean, &r.control, 0.0).unwrap();
            warp_classes(&img, &out, &m, 4)
        })
    });
    // The map at every pixel (the `tps_warp` row of analyses/bench/peers.py).
    c.bench_function("tps_fit_and_warp_one_slice_every_pixel", |bch| {
        bch.iter(|| {
            let m = Tps2::fit(&mean, &r.control, 0.0).unwrap();
            warp_classes(&img, &out, &m, 1)
        })
    });
}

criterion_group! {
    name = register_benches;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(register_benches);
