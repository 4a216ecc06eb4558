//! Automatic landmarks from a label map (paper, *3D mesh model alignment*):
//! AMS, choana and the mid-sagittal (septum) plane, in LPS mm.
//!
//! The paper locates AMS and choana by hand on bone. From labels alone we use
//! documented surrogates, each a robust statistic of many voxels so that it
//! does not move when the volume is resampled or stored with a flipped axis:
//!
//! * **mid-sagittal plane**: the least-squares plane through the septum
//!   points — non-airway voxels about equidistant (|d_R − d_L| ≤ one voxel
//!   diagonal) from the right and left cavities and within 10 mm of both —
//!   with its normal pointing to patient left (towards the left cavity);
//! * **choana**: the centroid of the interface between the cavity labels and
//!   the nasopharynx label (midpoints of face-adjacent voxel pairs);
//! * **AMS**: on the mid-sagittal plane, at the anterior end of the nasal
//!   floor, where the vestibule floor starts to rise (see [`super::ams`] for
//!   the rule and its measured limitation). A surrogate, not the bone point.

use super::AlignError;
use super::ams::{PlaneAxes, floor_end_head_frame};
use crate::frame::LpsPoint;
use crate::prep::edt::edt;
use crate::prep::{AirwayClass, AirwayMask};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

/// The mid-sagittal plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Plane {
    /// A point on the plane, LPS mm.
    pub point: [f64; 3],
    /// Unit normal, pointing to patient left.
    pub normal: [f64; 3],
}

/// The landmarks of one subject.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Landmarks {
    /// Tip of the anterior maxillary spine, LPS mm.
    pub ams: [f64; 3],
    /// Where the choanae meet at the start of the nasopharynx, LPS mm.
    pub choana: [f64; 3],
    /// The septum plane.
    pub midsagittal: Plane,
}

impl Landmarks {
    /// AMS–choana distance in mm.
    pub fn ams_choana_mm(&self) -> f64 {
        LpsPoint::new(self.ams[0], self.ams[1], self.ams[2])
            .distance(&LpsPoint::new(
                self.choana[0],
                self.choana[1],
                self.choana[2],
            ))
            .0
    }
}

fn world(mask: &AirwayMask, i: usize, j: usize, k: usize) -> Vector3<f64> {
    mask.classes
        .geometry
        .index_to_world(Vector3::new(i as f64, j as f64, k as f64))
        .mm
}

/// Finds AMS, choana and the mid-sagittal plane in a label-derived mask.
pub fn from_label_mask(mask: &AirwayMask) -> Result<Landmarks, AlignError> {
    let g = mask.classes.geometry;
    let d = &mask.classes.data;
    let (n0, n1, n2) = d.dim();
    let count = |c: AirwayClass| d.iter().filter(|v| **v == c as u8).count();
    for (c, name) in [
        (AirwayClass::Right, "right cavity"),
        (AirwayClass::Left, "left cavity"),
        (AirwayClass::Nasopharynx, "nasopharynx"),
    ] {
        if count(c) == 0 {
            return Err(AlignError::Missing(name));
        }
    }
    // Choana: centroid of the cavity/nasopharynx interface.
    let mut sum = Vector3::zeros();
    let mut n = 0usize;
    let np = AirwayClass::Nasopharynx as u8;
    let is_cav = |v: u8| v == AirwayClass::Right as u8 || v == AirwayClass::Left as u8;
    for k in 0..n2 {
        for j in 0..n1 {
            for i in 0..n0 {
                let a = d[[i, j, k]];
                if a != np && !is_cav(a) {
                    continue; // neither side of an interface
                }
                for (di, dj, dk) in [(1, 0, 0), (0, 1, 0), (0, 0, 1)] {
                    let (ii, jj, kk) = (i + di, j + dj, k + dk);
                    if ii >= n0 || jj >= n1 || kk >= n2 {
                        continue;
                    }
                    let b = d[[ii, jj, kk]];
                    if (a == np && is_cav(b)) || (b == np && is_cav(a)) {
                        sum += 0.5 * (world(mask, i, j, k) + world(mask, ii, jj, kk));
                        n += 1;
                    }
                }
            }
        }
    }
    if n == 0 {
        return Err(AlignError::NoInterface);
    }
    let choana = sum / n as f64;

    let (c, normal) = septum_plane(
        &d.mapv(|v| v == AirwayClass::Right as u8),
        &d.mapv(|v| v == AirwayClass::Left as u8),
        &g,
    )?;
    let axes = PlaneAxes::new(c, normal);
    let ams = floor_end_head_frame(mask, &axes, &choana)
        .ok_or(AlignError::Missing("anterior nasal floor"))?;
    let lm = Landmarks {
        ams: [ams.x, ams.y, ams.z],
        choana: [choana.x, choana.y, choana.z],
        midsagittal: Plane {
            point: [c.x, c.y, c.z],
            normal: [normal.x, normal.y, normal.z],
        },
    };
    lm_check(&lm)?;
    Ok(lm)
}

/// The mid-sagittal plane between two cavity sets (scan grid `g`): the
/// least-squares plane through the septum points — voxels in neither set
/// about equidistant (|d_R − d_L| ≤ one voxel diagonal) from both and within
/// 10 mm of both — with its normal pointing from `right` to `left`.
/// Returns (point, unit normal), LPS mm.
pub fn septum_plane(
    right: &ndarray::Array3<bool>,
    left: &ndarray::Array3<bool>,
    g: &crate::volume::Geometry,
) -> Result<(Vector3<f64>, Vector3<f64>), AlignError> {
    septum_plane_excluding(right, left, None, 10.0, 0.0, g)
}

/// [`septum_plane`] with the voxels of `exclude` never taken as septum
/// points, septum points within `reach_mm` of both sets, and — when
/// `trim_mm > 0` — two refits without the points farther than `trim_mm`
/// from the previous plane (robust to stray equidistant tissue).
pub fn septum_plane_excluding(
    right: &ndarray::Array3<bool>,
    left: &ndarray::Array3<bool>,
    exclude: Option<&ndarray::Array3<bool>>,
    reach_mm: f64,
    trim_mm: f64,
    g: &crate::volume::Geometry,
) -> Result<(Vector3<f64>, Vector3<f64>), AlignError> {
    let w = |i: usize, j: usize, k: usize| {
        g.index_to_world(Vector3::new(i as f64, j as f64, k as f64))
            .mm
    };
    let s = g.spacing();
    let sp = [s[0].0, s[1].0, s[2].0];
    let dr = edt(right, sp);
    let dl = edt(left, sp);
    let tol = (sp[0] * sp[0] + sp[1] * sp[1] + sp[2] * sp[2]).sqrt();
    let mut pts = Vec::new();
    // In array order (ndarray's `Zip` walks standard-layout arrays so).
    ndarray::Zip::indexed(&dr)
        .and(&dl)
        .and(right)
        .and(left)
        .for_each(|idx, &a, &b, &r, &l| {
            if !r
                && !l
                && (a - b).abs() <= tol
                && a < reach_mm
                && b < reach_mm
                && !exclude.is_some_and(|e| e[idx])
            {
                pts.push(w(idx.0, idx.1, idx.2));
            }
        });
    if pts.len() < 20 {
        return Err(AlignError::NoSeptum(pts.len()));
    }
    let fit = |pts: &[Vector3<f64>]| {
        let c = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
        let mut cov = Matrix3::zeros();
        for p in pts {
            let q = p - c;
            cov += q * q.transpose();
        }
        let eig = cov.symmetric_eigen();
        let imin = (0..3)
            .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
            .unwrap();
        let n: Vector3<f64> = eig.eigenvectors.column(imin).into_owned().normalize();
        (c, n)
    };
    let (mut c, mut normal) = fit(&pts);
    if trim_mm > 0.0 {
        for _ in 0..2 {
            let kept: Vec<Vector3<f64>> = pts
                .iter()
                .copied()
                .filter(|p| normal.dot(&(p - c)).abs() <= trim_mm)
                .collect();
            if kept.len() < 20 {
                break;
            }
            (c, normal) = fit(&kept);
        }
    }
    let centroid = |set: &ndarray::Array3<bool>| {
        let mut s = Vector3::zeros();
        let mut n = 0.0;
        ndarray::Zip::indexed(set).for_each(|idx, &v| {
            if v {
                s += w(idx.0, idx.1, idx.2);
                n += 1.0;
            }
        });
        s / n
    };
    if normal.dot(&(centroid(left) - centroid(right))) < 0.0 {
        normal = -normal;
    }
    Ok((c, normal))
}

/// Refuses implausible landmarks (also used for user-given ones).
pub fn lm_check(lm: &Landmarks) -> Result<(), AlignError> {
    let d = lm.ams_choana_mm();
    if !d.is_finite() || d < 20.0 {
        return Err(AlignError::TooClose {
            ams: lm.ams,
            choana: lm.choana,
            distance_mm: d,
        });
    }
    if lm.ams[1] > lm.choana[1] {
        return Err(AlignError::AmsPosterior {
            ams: lm.ams,
            choana: lm.choana,
        });
    }
    Ok(())
}

/// Refuses landmarks outside the field of view of a grid (`sizes` voxels,
/// half a voxel of margin around the voxel centres).
pub fn check_inside(
    lm: &Landmarks,
    g: &crate::volume::Geometry,
    sizes: [usize; 3],
) -> Result<(), AlignError> {
    let mut pts = vec![("AMS", lm.ams), ("choana", lm.choana)];
    pts.push(("midsagittal", lm.midsagittal.point));
    for (name, p) in pts {
        let f = g.world_to_index(&LpsPoint::new(p[0], p[1], p[2]));
        let inside = (0..3).all(|a| f[a] >= -0.5 && f[a] <= sizes[a] as f64 - 0.5);
        if !inside {
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for c in 0..8usize {
                let q = g
                    .index_to_world(Vector3::new(
                        ((c & 1) * (sizes[0] - 1)) as f64,
                        (((c >> 1) & 1) * (sizes[1] - 1)) as f64,
                        (((c >> 2) & 1) * (sizes[2] - 1)) as f64,
                    ))
                    .mm;
                for a in 0..3 {
                    lo[a] = lo[a].min(q[a]);
                    hi[a] = hi[a].max(q[a]);
                }
            }
            return Err(AlignError::Outside {
                name: name.to_string(),
                point: p,
                lo,
                hi,
            });
        }
    }
    Ok(())
}
