//! The deformable-template average on the synthetic cohort (issue 7
//! acceptance, on a cohort small enough for CI: 10 subjects).

use rhinomorph::average::AverageParams;
use rhinomorph::io::ReadLimits;
use rhinomorph::phantom::{GroupSpec, PhantomParams, cohort};
use rhinomorph::pipeline::average::{AverageOutcome, AverageStudy, run};
use rhinomorph::pipeline::prepare::{Input, read_stack};
use rhinomorph::prep::mask::LabelSpec;
use rhinomorph::register::RegisterParams;
use rhinomorph::template::{TemplateParams, slice_key};
use std::collections::BTreeMap;
use std::path::Path;

fn study(dir: &Path, n: usize, lambdas: Vec<f64>) -> (AverageStudy, Vec<cohort::Written>) {
    let groups = GroupSpec::parse_list(&format!("A:{n}")).unwrap();
    let specs = cohort::plan(None, &groups, &PhantomParams::default()).unwrap();
    let written = cohort::generate_and_write(&dir.join("in"), &specs, 2016, &|| {}).unwrap();
    let s = AverageStudy {
        subjects: written
            .iter()
            .map(|w| (w.spec.id.clone(), w.seg_path.clone()))
            .collect(),
        input: Input::Labels(LabelSpec::default()),
        slice: Default::default(),
        skeleton: Default::default(),
        template: TemplateParams::default(),
        register: RegisterParams {
            lambda: 10.0,
            lambdas,
            ..Default::default()
        },
        average: AverageParams::default(),
        out: dir.join("out"),
        limits: ReadLimits::default(),
        truth_passages: written
            .iter()
            .map(|w| {
                let p = w
                    .seg_path
                    .with_file_name(format!("{}_passages.nrrd", w.spec.id));
                assert!(p.exists());
                (w.spec.id.clone(), p)
            })
            .collect(),
    };
    (s, written)
}

/// Airway area (pixels) per slice position of a stack file.
fn areas(path: &Path) -> BTreeMap<i64, usize> {
    let s = read_stack(path).unwrap();
    (0..s.len())
        .map(|i| {
            let a = s
                .classes
                .index_axis(ndarray::Axis(1), i)
                .iter()
                .filter(|c| **c != 0)
                .count();
            (slice_key(s.y_mm(i), s.spacing_mm), a)
        })
        .collect()
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    let pos = q * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    v[lo] + (v[hi] - v[lo]) * (pos - lo as f64)
}

fn check(o: &AverageOutcome, s: &AverageStudy, written: &[cohort::Written]) {
    assert!(
        o.failed.is_empty(),
        "{:?}",
        o.failed.first().map(|f| &f.reason)
    );
    // Area of the average within the population's p10–p90.
    let subj: Vec<BTreeMap<i64, usize>> = o.prepared.iter().map(|p| areas(&p.stack_path)).collect();
    let avg = areas(&s.out.join("stacks").join("average.nrrd"));
    let (mut inside, mut total) = (0, 0);
    for (k, a) in &avg {
        let mut v: Vec<f64> = subj
            .iter()
            .map(|m| *m.get(k).unwrap_or(&0) as f64)
            .collect();
        if v.iter().filter(|x| **x > 0.0).count() < v.len() / 2 {
            continue; // a position most subjects do not reach
        }
        let (p10, p90) = (percentile(&mut v, 0.1), percentile(&mut v, 0.9));
        total += 1;
        let ok = *a as f64 >= p10 && *a as f64 <= p90;
        if !ok {
            println!("  y = {k} mm: average {a} px, population p10 {p10:.0} p90 {p90:.0}");
        }
        inside += usize::from(ok);
    }
    let share = inside as f64 / total as f64;
    println!(
        "average area within p10–p90 at {inside} of {total} positions ({:.1} %)",
        100.0 * share
    );
    assert!(share >= 0.9);
    // Deformation beats rigid.
    let dice = |label: &str| -> BTreeMap<i64, f64> {
        o.overlap
            .iter()
            .filter(|r| r.lambda == label)
            .filter_map(|r| r.overlap.map(|v| (slice_key(r.y_mm, 1.0), v.1)))
            .collect()
    };
    let rigid = dice("rigid");
    let best = s
        .register
        .lambdas
        .iter()
        .map(|l| {
            let d = dice(&format!("{l}"));
            let wins = d
                .iter()
                .filter(|(k, v)| rigid.get(*k).is_some_and(|r| *v > r))
                .count();
            (l, wins, d.len())
        })
        .max_by_key(|x| x.1)
        .unwrap();
    println!(
        "best λ = {}: Dice above rigid at {} of {} positions",
        best.0, best.1, best.2
    );
    assert!(best.1 as f64 >= 0.8 * best.2 as f64);
    // Features matched on subjects without built-in anomalies.
    let plain: Vec<&str> = written
        .iter()
        .filter(|w| w.truth.features.congestion.kind == "none")
        .map(|w| w.spec.id.as_str())
        .collect();
    let rows: Vec<_> = o
        .features
        .iter()
        .filter(|r| plain.contains(&r.subject.as_str()))
        .collect();
    let matched = rows.iter().filter(|r| r.matched()).count();
    println!(
        "features matched: {matched} of {} (subject, side, feature, region) rows on {} plain subjects",
        rows.len(),
        plain.len()
    );
    for r in rows.iter().filter(|r| !r.matched()) {
        println!(
            "  not matched: {} {:?} {} {} ({:.2} of {} slices)",
            r.subject, r.side, r.feature, r.region, r.matched_fraction, r.slices
        );
    }
    assert!(matched as f64 >= 0.9 * rows.len() as f64);
    // Landmark agreement.
    for r in &o.agreement {
        if r.name == "ams" || r.name == "choana" {
            println!(
                "{}: {:.2} mm (average at {:.2?}, mean {:.2?})",
                r.name,
                r.distance_mm(),
                r.average,
                r.mean
            );
            assert!(
                r.distance_mm() <= 1.5,
                "{} {:.2} mm",
                r.name,
                r.distance_mm()
            );
        }
    }
    let branch: Vec<f64> = o
        .agreement
        .iter()
        .filter(|r| r.name.starts_with("branch") && r.n * 2 >= o.prepared.len())
        .map(|r| r.distance_mm())
        .collect();
    let mean = branch.iter().sum::<f64>() / branch.len().max(1) as f64;
    println!(
        "branch points: mean distance {mean:.2} mm over {} slice/side pairs",
        branch.len()
    );
    assert!(!branch.is_empty() && mean <= 1.5);
}

#[test]
fn average_of_the_synthetic_cohort() {
    let dir = tempfile::tempdir().unwrap();
    let (s, written) = study(dir.path(), 10, vec![1.0, 10.0]);
    let o = run(&s).unwrap();
    check(&o, &s, &written);
    for f in [
        "overlap",
        "average_sheet",
        "average_atlas",
        "features_matched",
    ] {
        assert!(s.out.join("figures").join(format!("{f}.png")).exists());
    }
    for t in [
        "overlap",
        "registration",
        "feature_matching",
        "landmark_agreement",
        "control_points",
    ] {
        assert!(s.out.join("tables").join(format!("{t}.csv")).exists());
    }
}

#[test]
fn average_is_identical_with_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let (mut s, _) = study(dir.path(), 4, vec![10.0]);
    // One bad subject (a truncated file) must not sink the study.
    let bad = dir.path().join("BAD_seg.nrrd");
    let good = std::fs::read(&s.subjects[0].1).unwrap();
    std::fs::write(&bad, &good[..good.len() / 2]).unwrap();
    s.subjects.push(("BAD".into(), bad));
    let run_in = |threads: usize, out: &str| {
        let mut s = s.clone();
        s.out = dir.path().join(out);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let o = pool.install(|| run(&s)).unwrap();
        assert_eq!(o.prepared.len(), 4);
        assert_eq!(o.failed.len(), 1);
        assert_eq!(o.failed[0].id, "BAD");
        assert!(
            o.failed[0].reason.contains("BAD_seg.nrrd"),
            "{}",
            o.failed[0].reason
        );
        std::fs::read(s.out.join("stacks").join("average.nrrd")).unwrap()
    };
    let a = run_in(1, "one");
    let b = run_in(2, "two");
    assert_eq!(a, b, "average.nrrd differs between 1 and 2 threads");
    let ta = std::fs::read(dir.path().join("one/tables/control_points.csv")).unwrap();
    let tb = std::fs::read(dir.path().join("two/tables/control_points.csv")).unwrap();
    assert_eq!(ta, tb);
}

/// First and last slice key of a stack file that holds airway.
fn key_range(path: &Path) -> (i64, i64) {
    let a = areas(path);
    let mut held = a.iter().filter(|(_, n)| **n > 0).map(|(k, _)| *k);
    let first = held.next().expect("airway in the stack");
    (first, held.next_back().unwrap_or(first))
}

/// `[template] extent`: by default the average covers the slice positions
/// where at least half of the subjects have airway, whatever the template
/// subject's own extent; `extent = "template"` keeps the template's.
#[test]
fn the_average_covers_where_half_the_subjects_have_airway() {
    use rhinomorph::template::Extent;
    let dir = tempfile::tempdir().unwrap();
    let (mut s, _) = study(dir.path(), 6, vec![10.0]);
    s.template.extent = Extent::Template;
    let o = run(&s).unwrap();
    let ranges: Vec<(String, (i64, i64))> = o
        .prepared
        .iter()
        .map(|p| (p.id.clone(), key_range(&p.stack_path)))
        .collect();
    // The population's range, counted here from the subjects' stacks.
    let (lo, hi) = (-200..200)
        .filter(|k| {
            2 * ranges
                .iter()
                .filter(|(_, r)| (r.0..=r.1).contains(k))
                .count()
                >= 6
        })
        .fold((i64::MAX, i64::MIN), |(a, b), k| (a.min(k), b.max(k)));
    // The subject whose extent differs most from it becomes the template.
    let (id, own) = ranges
        .iter()
        .max_by_key(|(_, r)| (r.0 - lo).abs() + (r.1 - hi).abs())
        .unwrap()
        .clone();
    println!(
        "population y {lo}…{hi}; template {id} y {}…{}",
        own.0, own.1
    );
    assert_ne!(own, (lo, hi), "the cohort's extents all agree: no test");
    s.template.subject = Some(id);
    let avg = s.out.join("stacks").join("average.nrrd");
    run(&s).unwrap();
    assert_eq!(key_range(&avg), own, "extent = template");
    s.template.extent = Extent::Population;
    let o = run(&s).unwrap();
    assert_eq!(key_range(&avg), (lo, hi), "extent = population");
    assert_eq!(o.template.len() as i64, hi - lo + 1);
}
