//! The synthetic cohort's ground truth is consistent with its volumes
//! (issue 4 acceptance).

mod common;

use nalgebra::Vector3;
use rhinomorph::phantom::cohort::{self, SubjectSpec};
use rhinomorph::phantom::model::{Congestion, Pose, Side};
use rhinomorph::phantom::raster::{LEFT_CAVITY, NASOPHARYNX, RIGHT_CAVITY};
use rhinomorph::phantom::{Dist, GroupSpec, PhantomParams};
use rhinomorph::volume::Volume;

fn spec(index: usize, params: PhantomParams) -> SubjectSpec {
    SubjectSpec {
        id: format!("S{:03}", index + 1),
        group: "all".into(),
        index,
        params,
    }
}

/// Nearest-voxel label at an aligned point.
fn label_at(seg: &Volume<u8>, pose: &Pose, a: Vector3<f64>) -> u8 {
    let p = rhinomorph::frame::LpsPoint::from_vector(pose.to_lps(a));
    let idx = seg.geometry.world_to_index(&p);
    let s = seg.sizes();
    let r: Vec<i64> = (0..3).map(|k| idx[k].round() as i64).collect();
    if (0..3).any(|k| r[k] < 0 || r[k] >= s[k] as i64) {
        return 0;
    }
    seg.data[[r[0] as usize, r[1] as usize, r[2] as usize]]
}

#[test]
fn every_airway_voxel_has_a_passage_label_of_its_side() {
    let p = PhantomParams::default();
    let mut seen = std::collections::BTreeSet::new();
    for i in 0..4 {
        let s = cohort::generate_one(&spec(i, p.clone()), 11);
        let seg = &s.rasters.seg;
        let pas = &s.rasters.passages;
        assert_eq!(seg.sizes(), pas.sizes());
        assert_eq!(seg.geometry, pas.geometry);
        for (v, q) in seg.data.iter().zip(pas.data.iter()) {
            let ok = match *v {
                0 => *q == 0,
                RIGHT_CAVITY => (11..=14).contains(q),
                LEFT_CAVITY => (21..=24).contains(q),
                NASOPHARYNX => *q == 34,
                _ => false,
            };
            assert!(ok, "{}: seg {v} with passage {q}", s.spec.id);
            seen.insert(*q);
        }
    }
    // All nine codes occur (0 = background).
    assert_eq!(
        seen.into_iter().collect::<Vec<_>>(),
        vec![0, 11, 12, 13, 14, 21, 22, 23, 24, 34]
    );
}

#[test]
fn landmarks_agree_with_the_volumes() {
    let p = PhantomParams::default();
    for i in 0..6 {
        let s = cohort::generate_one(&spec(i, p.clone()), 5);
        let t = &s.truth;
        let pose = &s.model.subject.pose;
        let ams = Vector3::from(t.ams);
        let choana = Vector3::from(t.choana);
        let n = Vector3::from(t.midsagittal.normal);
        // AMS on the septum plane, choana on it too (symmetric choanal section).
        assert!((ams - Vector3::from(t.midsagittal.point)).dot(&n).abs() < 1e-9);
        assert!(
            (choana - ams).dot(&n).abs() < 0.05,
            "{}",
            (choana - ams).dot(&n)
        );
        assert!((n.norm() - 1.0).abs() < 1e-12);
        // AMS anterior of the choana: along the posed anterior→posterior axis,
        // and in LPS y (smaller y = anterior) since rotations are ≤ 15°.
        let ap = pose.rotation * Vector3::y();
        assert!((choana - ams).dot(&ap) > 49.0);
        assert!(ams.y < choana.y - 40.0);
        assert!((50.0..=70.0).contains(&t.ams_choana_mm));
        // AMS lies between the two cavity floors: right cavity just to the
        // right (aligned −x), left just to the left, air-free just below.
        let a = Vector3::new(0.0, 3.0, 1.5);
        let right = label_at(&s.rasters.seg, pose, a + Vector3::new(-2.4, 0.0, 0.0));
        let left = label_at(&s.rasters.seg, pose, a + Vector3::new(2.4, 0.0, 0.0));
        assert_eq!((right, left), (RIGHT_CAVITY, LEFT_CAVITY), "{}", s.spec.id);
        assert_eq!(
            label_at(&s.rasters.seg, pose, Vector3::new(-3.0, 3.0, -1.6)),
            0
        );
        // The choana is the centroid of the 3/4 → 5 interface of the volume:
        // midpoints of face-adjacent voxel pairs with one cavity and one
        // nasopharynx label.
        let seg = &s.rasters.seg;
        let sz = seg.sizes();
        let (mut sum, mut cnt) = (Vector3::zeros(), 0.0);
        for k in 0..sz[2] {
            for j in 0..sz[1] {
                for i in 0..sz[0] {
                    let v = seg.data[[i, j, k]];
                    if v != RIGHT_CAVITY && v != LEFT_CAVITY {
                        continue;
                    }
                    for d in [
                        [1i64, 0, 0],
                        [0, 1, 0],
                        [0, 0, 1],
                        [-1, 0, 0],
                        [0, -1, 0],
                        [0, 0, -1],
                    ] {
                        let q = [i as i64 + d[0], j as i64 + d[1], k as i64 + d[2]];
                        if (0..3).any(|a| q[a] < 0 || q[a] >= sz[a] as i64) {
                            continue;
                        }
                        if seg.data[[q[0] as usize, q[1] as usize, q[2] as usize]] == NASOPHARYNX {
                            let m = Vector3::new(
                                i as f64 + d[0] as f64 / 2.0,
                                j as f64 + d[1] as f64 / 2.0,
                                k as f64 + d[2] as f64 / 2.0,
                            );
                            sum += seg.geometry.index_to_world(m).mm;
                            cnt += 1.0;
                        }
                    }
                }
            }
        }
        let c = sum / cnt;
        assert!(
            (c - choana).norm() < 1.0,
            "{}: interface centroid {c:?} vs truth {choana:?}",
            s.spec.id
        );
    }
}

/// Number of 8-connected components of `label` in LPS coronal plane j.
fn components_in_plane(seg: &Volume<u8>, label: u8, j: usize) -> usize {
    let s = seg.sizes();
    let mut seen = vec![false; s[0] * s[2]];
    let mut n = 0;
    for k0 in 0..s[2] {
        for i0 in 0..s[0] {
            if seen[k0 * s[0] + i0] || seg.data[[i0, j, k0]] != label {
                continue;
            }
            n += 1;
            let mut stack = vec![(i0, k0)];
            seen[k0 * s[0] + i0] = true;
            while let Some((i, k)) = stack.pop() {
                for di in -1i64..=1 {
                    for dk in -1i64..=1 {
                        let (a, b) = (i as i64 + di, k as i64 + dk);
                        if a < 0 || b < 0 || a >= s[0] as i64 || b >= s[2] as i64 {
                            continue;
                        }
                        let (a, b) = (a as usize, b as usize);
                        if !seen[b * s[0] + a] && seg.data[[a, j, b]] == label {
                            seen[b * s[0] + a] = true;
                            stack.push((a, b));
                        }
                    }
                }
            }
        }
    }
    n
}

#[test]
fn a_broken_passage_is_disconnected_in_coronal_slices() {
    let p = PhantomParams::default();
    let sp = spec(0, p.clone());
    let mut broken = cohort::draw(&sp, 3);
    let side = Side::Right;
    let l = broken.ams_choana_mm;
    broken.congestion = Congestion::Broken {
        side,
        y0_mm: 0.4 * l,
        y1_mm: 0.6 * l,
    };
    let mut intact = broken.clone();
    intact.congestion = Congestion::None;
    let multi = |sub: &cohort::Subject| {
        let seg = &sub.rasters.seg;
        (0..seg.sizes()[1])
            .filter(|&j| components_in_plane(seg, RIGHT_CAVITY, j) > 1)
            .count()
    };
    let b = cohort::build(&sp, broken);
    let i = cohort::build(&sp, intact);
    let (nb, ni) = (multi(&b), multi(&i));
    assert_eq!(b.truth.features.congestion.kind, "broken");
    assert!(
        nb >= 5 && nb > ni + 4,
        "multi-component slices: broken {nb}, intact {ni}"
    );
}

/// Septum position measured on the volume: at aligned (y, z) rows, the
/// midpoint between the right cavity's most medial voxel and the left
/// cavity's, sampled along the aligned x axis every 0.05 mm.
fn measured_septum_mm(s: &cohort::Subject) -> f64 {
    let m = &s.model;
    let pose = &m.subject.pose;
    let l = m.length();
    let mut acc = Vec::new();
    for ty in [0.42, 0.45, 0.48, 0.51] {
        let y = ty * l;
        let zf = m.floor_z(y);
        let roof = m.roof_height(y);
        for q in [0.4, 0.5, 0.6] {
            let z = zf + q * roof;
            let (mut r_max, mut l_min) = (f64::NEG_INFINITY, f64::INFINITY);
            for ix in -200..=200 {
                let x = ix as f64 * 0.05;
                match label_at(&s.rasters.seg, pose, Vector3::new(x, y, z)) {
                    RIGHT_CAVITY if x < 6.0 => r_max = r_max.max(x),
                    LEFT_CAVITY if x > -6.0 => l_min = l_min.min(x),
                    _ => {}
                }
            }
            acc.push(0.5 * (r_max + l_min));
        }
    }
    acc.iter().sum::<f64>() / acc.len() as f64
}

fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, var.sqrt())
}

fn group_difference(spec_text: &str, seed: u64) -> (f64, f64, Vec<(f64, f64)>) {
    let base = PhantomParams {
        septal_deviation_mm: Dist::new(0.0, 0.5, -5.0, 5.0),
        ..Default::default()
    };
    let groups = GroupSpec::parse_list(spec_text).unwrap();
    let specs = cohort::plan(None, &groups, &base).unwrap();
    let mut by_group: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    let mut pairs = Vec::new();
    for sp in &specs {
        let s = cohort::generate_one(sp, seed);
        let measured = measured_septum_mm(&s);
        pairs.push((measured, s.truth.features.septal_deviation_mm));
        by_group.entry(sp.group.clone()).or_default().push(measured);
    }
    let (ma, sa) = mean_sd(&by_group["A"]);
    let (mb, sb) = mean_sd(&by_group["B"]);
    let se = (sa * sa / by_group["A"].len() as f64 + sb * sb / by_group["B"].len() as f64).sqrt();
    (mb - ma, se, pairs)
}

#[test]
fn two_groups_differ_by_the_requested_septal_deviation_on_the_volumes() {
    let (diff, se, pairs) = group_difference("A:8,B:8:septal_deviation_mm=+3", 21);
    // Each subject's septum, measured on the voxels, is where its parameter says.
    for (measured, truth) in &pairs {
        assert!(
            (measured - truth).abs() < 0.35,
            "measured {measured} vs truth {truth}"
        );
    }
    assert!(se < 0.4, "standard error {se}");
    assert!(
        (diff - 3.0).abs() < 3.0 * se + 0.1,
        "difference {diff} ± {se}, expected 3"
    );
    // A null cohort: no difference beyond chance.
    let (diff0, se0, _) = group_difference("A:8,B:8:septal_deviation_mm=+0", 21);
    assert!(
        diff0.abs() < 3.0 * se0 + 0.1,
        "null difference {diff0} ± {se0}"
    );
}

#[test]
fn same_seed_gives_identical_files_for_any_thread_count() {
    let groups = GroupSpec::parse_list("A:3,B:2:passage_width_scale=+0.1").unwrap();
    let specs = cohort::plan(None, &groups, &PhantomParams::default()).unwrap();
    let run = |threads: usize, seed: u64| {
        let dir = tempfile::tempdir().unwrap();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| cohort::generate_and_write(dir.path(), &specs, seed, &|| {}))
            .unwrap();
        let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read(e.path()).unwrap(),
                )
            })
            .collect();
        files.sort();
        files
    };
    let a = run(1, 42);
    let b = run(3, 42);
    assert_eq!(
        a.len(),
        5 * 3 + 2,
        "{:?}",
        a.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    for (fa, fb) in a.iter().zip(&b) {
        assert_eq!(fa.0, fb.0);
        assert!(fa.1 == fb.1, "{} differs between 1 and 3 threads", fa.0);
    }
    let c = run(1, 43);
    assert!(
        a.iter().zip(&c).any(|(x, y)| x.1 != y.1),
        "another seed gives another cohort"
    );
}

#[test]
fn cli_writes_the_cohort_and_refuses_bad_specs() {
    let dir = tempfile::tempdir().unwrap();
    let out = common::bin()
        .args([
            "-q",
            "phantom",
            "--seed",
            "3",
            "--groups",
            "A:1,B:1:septal_deviation_mm=+2",
            "--out",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "S001_seg.nrrd",
        "S002_passages.nrrd",
        "S002_truth.json",
        "groups.csv",
    ] {
        assert!(dir.path().join(f).exists(), "{f}");
    }
    let csv = std::fs::read_to_string(dir.path().join("groups.csv")).unwrap();
    assert!(
        csv.starts_with("subject,group,true_ams_choana_mm,septal_deviation_mm"),
        "{csv}"
    );
    assert!(csv.contains("S002,B,"));
    // The written seg reads back with the reader of the crate.
    let v =
        rhinomorph::io::read_volume(dir.path().join("S001_seg.nrrd"), &Default::default()).unwrap();
    let counts = v.label_counts(16).unwrap();
    assert_eq!(counts.keys().copied().collect::<Vec<_>>(), vec![3, 4, 5]);
    let bad = common::bin()
        .args(["phantom", "--n", "3", "--groups", "A:1,B:1", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let e = String::from_utf8_lossy(&bad.stderr);
    assert!(e.contains("2 subjects but --n is 3"), "{e}");
}

#[test]
fn cavity_volumes_are_in_the_real_range() {
    // NasalSeg: labels 3 + 4 hold 16–31 mL in the 27 cases.
    let p = PhantomParams::default();
    for i in 0..6 {
        let s = cohort::generate_one(&spec(i, p.clone()), 8);
        let vox = s.rasters.seg.geometry.voxel_volume().0 / 1000.0;
        let count = |l: u8| s.rasters.seg.data.iter().filter(|v| **v == l).count() as f64 * vox;
        let cav = count(3) + count(4);
        assert!(
            (15.0..=30.0).contains(&cav),
            "{}: cavity {cav} mL",
            s.spec.id
        );
        let np = count(5);
        assert!(
            (5.0..=25.0).contains(&np),
            "{}: nasopharynx {np} mL",
            s.spec.id
        );
    }
}
