//! Thinning benchmarks: the scikit-image horse (400 × 328) with both methods.
//! A whole real coronal stack is added once the slicing stage exists.

use criterion::{Criterion, criterion_group, criterion_main};
use rhinomorph::io::{ReadLimits, pbm};
use rhinomorph::skeleton::{Method, thin};
use std::hint::black_box;

fn horse(c: &mut Criterion) {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/reference-data/skimage-horse/horse.pbm");
    let Ok(img) = pbm::read(&path, &ReadLimits::default()) else {
        eprintln!("SKIPPED: {} is absent", path.display());
        return;
    };
    for method in [Method::Skimage, Method::ZhangSuen] {
        c.bench_function(&format!("thin horse 400x328 {}", method.name()), |b| {
            b.iter(|| thin(black_box(img.data.view()), method))
        });
    }
}

criterion_group!(benches, horse);
criterion_main!(benches);
