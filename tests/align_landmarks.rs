//! Automatic landmarks on the real label cases: plausible and repeatable.

mod common;

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use rhinomorph::align::{Alignment, landmarks};
use rhinomorph::frame::LpsPoint;
use rhinomorph::io::{self, ReadLimits};
use rhinomorph::prep::mask::{self, MaskParams};
use rhinomorph::volume::{Geometry, Volume};

fn lm_of(labels: &Volume<i32>) -> landmarks::Landmarks {
    let m = mask::from_labels(labels, &MaskParams::default()).unwrap();
    landmarks::from_label_mask(&m).unwrap()
}

fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    (Vector3::from(a) - Vector3::from(b)).norm()
}

/// The same label map stored with axis 0 reversed (the world is unchanged).
fn flip_axis0(v: &Volume<i32>) -> Volume<i32> {
    let n0 = v.data.shape()[0];
    let mut data = v.data.clone();
    data.invert_axis(ndarray::Axis(0));
    let data = data.as_standard_layout().to_owned();
    let mut d = v.geometry.directions;
    let origin = v
        .geometry
        .index_to_world(Vector3::new((n0 - 1) as f64, 0.0, 0.0))
        .mm;
    d.set_column(0, &(-v.geometry.directions.column(0)));
    Volume {
        data,
        geometry: Geometry::new(d, origin).unwrap(),
    }
}

/// Nearest-neighbour resampling onto an isotropic grid of `h` mm.
fn resample_iso(v: &Volume<i32>, h: f64) -> Volume<i32> {
    let g = v.geometry;
    let n = v.sizes();
    let corners: Vec<Vector3<f64>> = (0..8)
        .map(|c| {
            g.index_to_world(Vector3::new(
                ((c & 1) * (n[0] - 1)) as f64,
                (((c >> 1) & 1) * (n[1] - 1)) as f64,
                (((c >> 2) & 1) * (n[2] - 1)) as f64,
            ))
            .mm
        })
        .collect();
    let lo = corners
        .iter()
        .fold(Vector3::repeat(f64::MAX), |a, b| a.inf(b));
    let hi = corners
        .iter()
        .fold(Vector3::repeat(f64::MIN), |a, b| a.sup(b));
    let m = ((hi - lo) / h).map(|x| x.floor() as usize + 1);
    let ng = Geometry::new(Matrix3::identity() * h, lo).unwrap();
    let data = ndarray::Array3::from_shape_fn((m.x, m.y, m.z), |(i, j, k)| {
        let p = ng.index_to_world(Vector3::new(i as f64, j as f64, k as f64));
        let idx = g.world_to_index(&p).map(|x| x.round());
        if idx
            .iter()
            .zip(n.iter())
            .any(|(x, &s)| *x < 0.0 || *x >= s as f64)
        {
            0
        } else {
            v.data[[idx.x as usize, idx.y as usize, idx.z as usize]]
        }
    });
    Volume { data, geometry: ng }
}

#[test]
fn landmarks_on_every_real_case_are_plausible_and_align_exactly() {
    let Some(root) = common::shared("data/nasalseg/labels") else {
        return;
    };
    let mut paths: Vec<_> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    paths.sort();
    assert_eq!(paths.len(), 27);
    paths.par_iter().for_each(|p| {
        let labels = io::read_volume(p, &ReadLimits::default())
            .unwrap()
            .to_labels()
            .unwrap();
        let lm = lm_of(&labels);
        let d = lm.ams_choana_mm();
        assert!(
            (40.0..=80.0).contains(&d),
            "{}: AMS–choana {d} mm",
            p.display()
        );
        let n = Vector3::from(lm.midsagittal.normal);
        assert!(
            n.x > 0.9,
            "{}: normal {n:?} should point to patient left",
            p.display()
        );
        let a = Alignment::from_landmarks(&lm, 60.0).unwrap();
        let ams = a.to_normalised(&LpsPoint::new(lm.ams[0], lm.ams[1], lm.ams[2]));
        let ch = a.to_normalised(&LpsPoint::new(lm.choana[0], lm.choana[1], lm.choana[2]));
        assert!(ams.mm.norm() < 0.01, "AMS at the origin");
        assert!(
            (ch.mm - Vector3::new(0.0, 60.0, 0.0)).norm() < 0.01,
            "choana at (0, 60, 0): {ch:?}"
        );
        let back = a.normalised_to_lps(&ch);
        assert!((back.mm - Vector3::from(lm.choana)).norm() < 1e-9);
    });
}

#[test]
fn landmarks_do_not_move_with_resampling_or_a_flipped_axis() {
    let Some(root) = common::shared("data/nasalseg/labels") else {
        return;
    };
    // All 27 cases (`IDS=P001,P020` for a few). Measured: AMS moves ≤ 1.0 mm
    // (P059), choana ≤ 0.82 mm (P001).
    let ids: Vec<String> = match std::env::var("IDS") {
        Ok(s) => s.split(',').map(String::from).collect(),
        Err(_) => {
            let mut ids: Vec<String> = std::fs::read_dir(&root)
                .unwrap()
                .filter_map(|e| {
                    let name = e.unwrap().file_name().into_string().unwrap();
                    name.strip_suffix("_seg.nrrd").map(String::from)
                })
                .collect();
            ids.sort();
            assert_eq!(ids.len(), 27);
            ids
        }
    };
    ids.par_iter().for_each(|id| {
        let labels = io::read_volume(root.join(format!("{id}_seg.nrrd")), &ReadLimits::default())
            .unwrap()
            .to_labels()
            .unwrap();
        let base = lm_of(&labels);
        let flipped = lm_of(&flip_axis0(&labels));
        let iso = lm_of(&resample_iso(&labels, 0.8));
        for (what, other) in [("flipped", flipped), ("0.8 mm iso", iso)] {
            let da = dist(base.ams, other.ams);
            let dc = dist(base.choana, other.choana);
            eprintln!("{id} {what}: AMS moved {da:.3} mm, choana {dc:.3} mm");
            assert!(
                da < 1.5 && dc < 1.5,
                "{id} {what}: AMS moved {da} mm, choana {dc} mm"
            );
        }
    });
}
