//! Kernels of the `surface` stage on the average of the 27 NasalSeg cases
//! (the stack `target/bench-average/stacks/average.nrrd` written by
//! `analyses/bench/average_hyperfine.sh`, or `$RHINOMORPH_BENCH_AVERAGE`):
//! the iso-surface (marching cubes, and marching tetrahedra) of the
//! signed-distance field alone,
//! and the whole `surface_from_stack` (field, iso-surface, components, Taubin
//! smoothing with the self-intersection repair, checks). When the average is
//! absent the stack of the real case P001 is used instead (said on stderr);
//! when ../shared is absent too the bench is skipped with a message.
//!
//! Run with `cargo test --release --bench surface -- --bench --noplot`.

use criterion::{Criterion, criterion_group, criterion_main};
use rhinomorph::align::{Alignment, landmarks};
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::pipeline::prepare::read_stack_scaled;
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::slice::{self, SliceParams, SliceStack};
use rhinomorph::surface::{SurfaceParams, cubes, cut_slices, field, marching, surface_from_stack};
use rhinomorph::volume::Geometry;
use std::hint::black_box;
use std::path::PathBuf;

#[path = "../common/mod.rs"]
mod common;
use common::shared;

/// The average stack and its true AMS–choana distance, or P001's stack.
fn input() -> Option<(String, SliceStack, f64)> {
    let avg = std::env::var_os("RHINOMORPH_BENCH_AVERAGE")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("target/bench-average/stacks/average.nrrd")
        });
    if avg.exists() {
        let (s, ams) = read_stack_scaled(&avg).unwrap();
        return Some(("average27".into(), s, ams));
    }
    eprintln!(
        "{} is absent (run analyses/bench/average_hyperfine.sh): using P001's stack",
        avg.display()
    );
    let path = shared("data/nasalseg/labels/P001_seg.nrrd")?;
    let labels = io::read_volume(&path, &ReadLimits::default())
        .unwrap()
        .to_labels()
        .unwrap();
    let m = mask::from_labels(&labels, &MaskParams::default()).unwrap();
    let a = Alignment::from_landmarks(&landmarks::from_label_mask(&m).unwrap(), 60.0).unwrap();
    let s = slice::slice(&m, &a, &SliceParams::default()).unwrap();
    Some(("P001".into(), s, a.ams_choana_mm))
}

fn benches(c: &mut Criterion) {
    let Some((name, stack, ams)) = input() else {
        return;
    };
    let p = SurfaceParams::default();
    // The field exactly as surface_from_stack builds it.
    let k = ams / 60.0;
    let (i_in, i_out) = cut_slices(&stack, &p).unwrap();
    let values = field::signed_distance(&stack, i_in, i_out, k, p.distance_clamp_mm);
    let px = stack.pixel_mm * k;
    let origin = [
        stack.origin_mm[0] * k,
        stack.y_mm(i_in) * k,
        stack.origin_mm[2] * k,
    ];
    let g = Geometry::from_spacing([px, stack.spacing_mm * k, px], origin).unwrap();
    let m = cubes::iso_surface_padded(&values, &g, 0.0, [0.5, 0.0, 0.5]).unwrap();
    let (a, b, d) = values.dim();
    eprintln!(
        "surface of {name}: field {a}x{b}x{d}, {} triangles before smoothing",
        m.faces().len()
    );
    let mut gr = c.benchmark_group(format!("surface_{name}"));
    gr.sample_size(10);
    gr.bench_function("marching_cubes_field", |bch| {
        bch.iter(|| cubes::iso_surface_padded(black_box(&values), &g, 0.0, [0.5, 0.0, 0.5]))
    });
    gr.bench_function("marching_tetrahedra_field", |bch| {
        bch.iter(|| marching::iso_surface_padded(black_box(&values), &g, 0.0, [0.5, 0.0, 0.5]))
    });
    gr.bench_function("surface_from_stack_with_taubin", |bch| {
        bch.iter(|| surface_from_stack(black_box(&stack), ams, &p).unwrap())
    });
    gr.finish();
}

criterion_group!(surface, benches);
criterion_main!(surface);
