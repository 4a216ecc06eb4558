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
//!   floor: height = the 5th percentile of the heights of the cavity voxels in
//!   the anterior third of the cavity (the anterior nasal floor); anteriority =
//!   the most anterior 1 mm bin (from the 2nd-percentile front of the cavity)
//!   whose lowest voxel lies within 1.5 mm of that floor height — in front of
//!   it the vestibule floor rises; each averaged over the two sides, heights
//!   along the plane's superior direction. A surrogate, not the bone point.

use super::AlignError;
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

    // Septum points: equidistant from both cavities, close to both.
    let s = g.spacing();
    let sp = [s[0].0, s[1].0, s[2].0];
    let dr = edt(&d.mapv(|v| v == AirwayClass::Right as u8), sp);
    let dl = edt(&d.mapv(|v| v == AirwayClass::Left as u8), sp);
    let tol = (sp[0] * sp[0] + sp[1] * sp[1] + sp[2] * sp[2]).sqrt();
    let mut pts = Vec::new();
    for ((idx, &v), (&a, &b)) in d.indexed_iter().zip(dr.iter().zip(dl.iter())) {
        if v == 0 && (a - b).abs() <= tol && a < 10.0 && b < 10.0 {
            pts.push(world(mask, idx.0, idx.1, idx.2));
        }
    }
    if pts.len() < 20 {
        return Err(AlignError::NoSeptum(pts.len()));
    }
    let c = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in &pts {
        let q = p - c;
        cov += q * q.transpose();
    }
    let eig = cov.symmetric_eigen();
    let imin = (0..3)
        .min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]))
        .unwrap();
    let mut normal: Vector3<f64> = eig.eigenvectors.column(imin).into_owned().normalize();
    // Point to patient left: towards the left cavity.
    let centroid = |cls: AirwayClass| {
        let mut s = Vector3::zeros();
        let mut n = 0.0;
        for (idx, &v) in d.indexed_iter() {
            if v == cls as u8 {
                s += world(mask, idx.0, idx.1, idx.2);
                n += 1.0;
            }
        }
        s / n
    };
    let cl = centroid(AirwayClass::Left);
    let cr = centroid(AirwayClass::Right);
    if normal.dot(&(cl - cr)) < 0.0 {
        normal = -normal;
    }

    // In-plane axes: superior = LPS +z projected on the plane; anterior = −y projected.
    let proj = |v: Vector3<f64>| (v - normal * normal.dot(&v)).normalize();
    let sup = proj(Vector3::z());
    let ant = normal.cross(&sup).normalize(); // left × superior = anterior (LPS)
    let ant = if ant.y > 0.0 { -ant } else { ant };
    let mut fronts = Vec::new();
    let mut heights = Vec::new();
    for cls in [AirwayClass::Right, AirwayClass::Left] {
        let mut hs: Vec<(f64, f64)> = Vec::new(); // (height, anteriority)
        for (idx, &v) in d.indexed_iter() {
            if v == cls as u8 {
                let p = world(mask, idx.0, idx.1, idx.2);
                hs.push((sup.dot(&p), ant.dot(&p)));
            }
        }
        let mut a: Vec<f64> = hs.iter().map(|h| h.1).collect();
        a.sort_by(|x, y| y.total_cmp(x)); // most anterior first
        let front = a[(a.len() as f64 * 0.02) as usize];
        let back = a[(a.len() as f64 * 0.98) as usize];
        let third = front - (front - back) / 3.0;
        let mut z: Vec<f64> = hs.iter().filter(|h| h.1 >= third).map(|h| h.0).collect();
        z.sort_by(f64::total_cmp);
        let floor = z[(z.len() as f64 * 0.05) as usize];
        // The anterior end of the floor: the most anterior 1 mm bin whose lowest
        // voxel is within 1.5 mm of the floor height (the vestibule rises in front).
        let nbins = ((front - back).max(1.0)).ceil() as usize + 1;
        let mut low = vec![f64::INFINITY; nbins];
        for h in &hs {
            if h.1 <= front && h.1 >= back {
                let b = ((front - h.1).floor() as usize).min(nbins - 1);
                low[b] = low[b].min(h.0);
            }
        }
        let b = low.iter().position(|&l| l <= floor + 1.5).unwrap_or(0);
        fronts.push(front - b as f64 - 0.5);
        heights.push(floor);
    }
    let front = 0.5 * (fronts[0] + fronts[1]);
    let height = 0.5 * (heights[0] + heights[1]);
    // The point on the plane with these in-plane coordinates.
    let ams = c + sup * (height - sup.dot(&c)) + ant * (front - ant.dot(&c));
    let ams = ams - normal * normal.dot(&(ams - c));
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
