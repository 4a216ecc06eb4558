//! Landmarks from an airway mask **without side labels** (CT air mask, a
//! voxelised mesh): the septum plane, the choana and the AMS surrogate
//! surrogate, from the mask's geometry alone.
//!
//! * **Mid-sagittal plane**: when the air between the nostrils and the
//!   choanae falls apart into two components ([`split_by_components`]), the
//!   septum plane between them as for labels; otherwise start from the plane
//!   x = median x of the air
//!   (LPS +x normal); split the air into right and left by the current plane
//!   and fit the septum plane between the halves ([`super::landmarks::septum_plane`]),
//!   from the second round on ignoring candidate points within 6 mm of air that crosses the current
//!   plane (the nasopharynx, sinuses across the midline: there the "equidistant"
//!   points only echo the current plane), taking only points within 5 mm of
//!   both halves (the septum is thin) and refitting twice without the points
//!   more than 3 mm off the plane; three rounds.
//! * **Choana**: the posterior end of the septum, i.e. the anterior edge of
//!   the air that lies *on* the plane behind the cavity: the mid-sagittal
//!   section of the mask is sampled at 0.5 mm, its most posterior air
//!   component (by mean anteriority) of at least 20 mm² is the nasopharynx, and its anterior edge (2nd percentile
//!   of anteriority) is the choana's position along the plane. The choana is
//!   the centroid of the coronal cut of the air 1 mm behind that edge,
//!   restricted to the cut's component that holds the nasopharynx
//!   (both choanae, not the sinuses).
//! * **AMS**: the label surrogate ([`super::ams`]) on the two halves.
//! * When the two cavities can be tracked through the coronal planes
//!   ([`super::track`]), the choana is the tracked one
//!   ([`plane_and_choana`]); the section rule above is the fallback.

use super::AlignError;
use super::ams::{self, PlaneAxes};
use super::landmarks::{Landmarks, Plane, septum_plane_excluding};
use crate::prep::edt::edt;
use crate::prep::{AirwayClass, AirwayMask};
use crate::volume::Volume;
use nalgebra::Vector3;

fn world(g: &crate::volume::Geometry, i: usize, j: usize, k: usize) -> Vector3<f64> {
    g.index_to_world(Vector3::new(i as f64, j as f64, k as f64))
        .mm
}

/// The mask with its air split into right / left classes by a plane.
pub fn split_by_plane(mask: &AirwayMask, point: Vector3<f64>, normal: Vector3<f64>) -> AirwayMask {
    let g = mask.classes.geometry;
    let mut data = mask.classes.data.clone();
    for (idx, v) in data.indexed_iter_mut() {
        if *v != 0 {
            let s = normal.dot(&(world(&g, idx.0, idx.1, idx.2) - point));
            *v = if s < 0.0 {
                AirwayClass::Right as u8
            } else {
                AirwayClass::Left as u8
            };
        }
    }
    AirwayMask {
        classes: Volume { data, geometry: g },
    }
}

/// The mid-sagittal plane of an unsided airway mask (point, normal to patient left).
pub fn plane(mask: &AirwayMask) -> Result<(Vector3<f64>, Vector3<f64>), AlignError> {
    if let Some((right, left)) = split_by_components(mask) {
        if let Ok(p) = super::landmarks::septum_plane(&right, &left, &mask.classes.geometry) {
            return Ok(p);
        }
    }
    plane_by_rounds(mask)
}

/// The two nasal cavities as separate components: the air between the 15th
/// and 50th percentiles of LPS y (behind the nostrils, in front of the
/// choanae, where the septum separates the sides) falls apart into the two
/// sides; accepted when its two largest 6-connected components each hold at
/// least a quarter of that air. Right = the one at smaller LPS x.
pub fn split_by_components(
    mask: &AirwayMask,
) -> Option<(ndarray::Array3<bool>, ndarray::Array3<bool>)> {
    let g = mask.classes.geometry;
    let d = &mask.classes.data;
    let mut ys: Vec<f64> = d
        .indexed_iter()
        .filter(|(_, v)| **v != 0)
        .map(|(idx, _)| world(&g, idx.0, idx.1, idx.2).y)
        .collect();
    if ys.len() < 100 {
        return None;
    }
    ys.sort_by(f64::total_cmp);
    let (y0, y1) = (ys[ys.len() * 15 / 100], ys[ys.len() / 2]);
    let mut slab = d.mapv(|v| v != 0);
    for (idx, v) in slab.indexed_iter_mut() {
        if *v {
            let y = world(&g, idx.0, idx.1, idx.2).y;
            *v = y >= y0 && y <= y1;
        }
    }
    let total = slab.iter().filter(|v| **v).count();
    let c = crate::prep::components::label(&slab, crate::prep::components::Connectivity::Six);
    let mut order: Vec<usize> = (0..c.sizes.len()).collect();
    order.sort_by(|a, b| c.sizes[*b].cmp(&c.sizes[*a]));
    if order.len() < 2 || c.sizes[order[1]] * 4 < total {
        return None;
    }
    let (a, b) = (order[0] as u32 + 1, order[1] as u32 + 1);
    let mean_x = |id: u32| {
        let (mut s, mut n) = (0.0, 0.0);
        for (idx, &l) in c.labels.indexed_iter() {
            if l == id {
                s += world(&g, idx.0, idx.1, idx.2).x;
                n += 1.0;
            }
        }
        s / n
    };
    let (r, l) = if mean_x(a) < mean_x(b) {
        (a, b)
    } else {
        (b, a)
    };
    Some((c.labels.mapv(|v| v == r), c.labels.mapv(|v| v == l)))
}

/// The plane by rounds of split-and-fit (when the sides are not separate components).
fn plane_by_rounds(mask: &AirwayMask) -> Result<(Vector3<f64>, Vector3<f64>), AlignError> {
    let g = mask.classes.geometry;
    let d = &mask.classes.data;
    let mut xs: Vec<(f64, Vector3<f64>)> = d
        .indexed_iter()
        .filter(|(_, v)| **v != 0)
        .map(|(idx, _)| {
            let p = world(&g, idx.0, idx.1, idx.2);
            (p.x, p)
        })
        .collect();
    if xs.len() < 100 {
        return Err(AlignError::Missing("airway"));
    }
    xs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut point = xs[xs.len() / 2].1;
    let mut normal = Vector3::x();
    let s = g.spacing();
    let sp = [s[0].0, s[1].0, s[2].0];
    let voxel = sp.iter().fold(0.0f64, |m, v| m.max(*v));
    for round in 0..3 {
        let mut right = d.mapv(|_| false);
        let mut left = right.clone();
        let mut crossing = right.clone();
        for (idx, &v) in d.indexed_iter() {
            if v == 0 {
                continue;
            }
            let s = normal.dot(&(world(&g, idx.0, idx.1, idx.2) - point));
            if s < 0.0 {
                right[idx] = true;
            } else {
                left[idx] = true;
            }
            if s.abs() < 0.6 * voxel {
                crossing[idx] = true;
            }
        }
        let near_crossing = edt(&crossing, sp).mapv(|x| x < 6.0);
        let (c, n) = septum_plane_excluding(
            &right,
            &left,
            (round > 0).then_some(&near_crossing),
            5.0,
            3.0,
            &g,
        )?;
        point = c;
        normal = n;
    }
    Ok((point, normal))
}

/// Sampled mid-sagittal section: (a, h) lattice of `step` mm, true = air.
struct Section2 {
    a0: f64,
    h0: f64,
    na: usize,
    nh: usize,
    air: Vec<bool>,
}

/// 4-connected components of a 2-D boolean lattice (row-major `n0 × n1`).
fn components2(air: &[bool], n0: usize, n1: usize) -> (Vec<u32>, Vec<usize>) {
    let mut lab = vec![0u32; air.len()];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for start in 0..air.len() {
        if !air[start] || lab[start] != 0 {
            continue;
        }
        let id = sizes.len() as u32 + 1;
        let mut n = 0;
        lab[start] = id;
        stack.push(start);
        while let Some(p) = stack.pop() {
            n += 1;
            let (i, j) = (p / n1, p % n1);
            let mut nb = Vec::with_capacity(4);
            if i > 0 {
                nb.push(p - n1);
            }
            if i + 1 < n0 {
                nb.push(p + n1);
            }
            if j > 0 {
                nb.push(p - 1);
            }
            if j + 1 < n1 {
                nb.push(p + 1);
            }
            for q in nb {
                if air[q] && lab[q] == 0 {
                    lab[q] = id;
                    stack.push(q);
                }
            }
        }
        sizes.push(n);
    }
    (lab, sizes)
}

/// In-plane bounds (a, h) of the mask's voxels.
fn bounds(mask: &AirwayMask, axes: &PlaneAxes) -> ([f64; 2], [f64; 2]) {
    let g = mask.classes.geometry;
    let (mut a, mut h) = (
        [f64::INFINITY, f64::NEG_INFINITY],
        [f64::INFINITY, f64::NEG_INFINITY],
    );
    for (idx, &v) in mask.classes.data.indexed_iter() {
        if v != 0 {
            let p = world(&g, idx.0, idx.1, idx.2);
            let (x, y) = (axes.ant.dot(&p), axes.sup.dot(&p));
            a = [a[0].min(x), a[1].max(x)];
            h = [h[0].min(y), h[1].max(y)];
        }
    }
    (a, h)
}

fn any_air(mask: &AirwayMask, p: &Vector3<f64>) -> bool {
    let mut s = 0.0;
    for c in [
        AirwayClass::Right,
        AirwayClass::Left,
        AirwayClass::Nasopharynx,
        AirwayClass::Air,
    ] {
        s += ams::indicator_at(mask, c as u8, p);
    }
    s >= 0.5
}

/// The choana of an unsided mask with a known plane (LPS mm).
pub fn choana(mask: &AirwayMask, axes: &PlaneAxes) -> Result<Vector3<f64>, AlignError> {
    let (ab, hb) = bounds(mask, axes);
    let step = 0.5;
    let na = ((ab[1] - ab[0]) / step).ceil() as usize + 1;
    let nh = ((hb[1] - hb[0]) / step).ceil() as usize + 1;
    let mut air = vec![false; na * nh];
    for ia in 0..na {
        for ih in 0..nh {
            let p = axes.at(ab[0] + ia as f64 * step, hb[0] + ih as f64 * step, 0.0);
            air[ia * nh + ih] = any_air(mask, &p);
        }
    }
    let sec = Section2 {
        a0: ab[0],
        h0: hb[0],
        na,
        nh,
        air,
    };
    let (lab, sizes) = components2(&sec.air, sec.na, sec.nh);
    let min_px = (20.0 / (step * step)) as usize;
    // The most posterior component of at least 20 mm² (by mean anteriority):
    // the nasopharynx.
    let mut best: Option<(f64, u32)> = None;
    for (c, &n) in sizes.iter().enumerate() {
        if n < min_px {
            continue;
        }
        let id = c as u32 + 1;
        let mean_a = (0..sec.na * sec.nh)
            .filter(|&p| lab[p] == id)
            .map(|p| (p / sec.nh) as f64)
            .sum::<f64>()
            / n as f64;
        if best.is_none_or(|b| mean_a < b.0) {
            best = Some((mean_a, id));
        }
    }
    let (_, np) = best.ok_or(AlignError::NoInterface)?;
    let mut a_np: Vec<f64> = (0..sec.na * sec.nh)
        .filter(|&p| lab[p] == np)
        .map(|p| sec.a0 + (p / sec.nh) as f64 * step)
        .collect();
    a_np.sort_by(|x, y| y.total_cmp(x));
    let a_ch = a_np[(a_np.len() as f64 * 0.02) as usize];
    // Coronal cut 1 mm behind the edge: (u, h) lattice.
    let a_cut = a_ch - 1.0;
    let nu = (80.0 / step) as usize + 1;
    let mut cut = vec![false; nu * sec.nh];
    for iu in 0..nu {
        for ih in 0..sec.nh {
            let p = axes.at(a_cut, sec.h0 + ih as f64 * step, -40.0 + iu as f64 * step);
            cut[iu * sec.nh + ih] = any_air(mask, &p);
        }
    }
    let (clab, _) = components2(&cut, nu, sec.nh);
    // The component holding the nasopharynx's midline pixels at this cut.
    let ia_cut = ((a_cut - sec.a0) / step).round() as usize;
    let iu_mid = nu / 2;
    let mut pick = 0u32;
    for ih in 0..sec.nh {
        if ia_cut < sec.na && lab[ia_cut * sec.nh + ih] == np && clab[iu_mid * sec.nh + ih] != 0 {
            pick = clab[iu_mid * sec.nh + ih];
            break;
        }
    }
    if pick == 0 {
        return Err(AlignError::NoInterface);
    }
    let (mut su, mut sh, mut n) = (0.0, 0.0, 0.0);
    for iu in 0..nu {
        for ih in 0..sec.nh {
            if clab[iu * sec.nh + ih] == pick {
                su += -40.0 + iu as f64 * step;
                sh += sec.h0 + ih as f64 * step;
                n += 1.0;
            }
        }
    }
    Ok(axes.at(a_ch, sh / n, su / n))
}

/// The septum plane (point, normal) and the choana of an unsided mask, with
/// the tracked cavities when tracking succeeds ([`super::track`]). The plane
/// is [`plane`]'s (refitting it between the tracked cavities, as for labels,
/// was tried: 11.9° off the label plane on NasalSeg P044, 6.8° without); the
/// choana is the tracked one, or else the mid-sagittal section's ([`choana`]).
#[allow(clippy::type_complexity)]
pub fn plane_and_choana(
    mask: &AirwayMask,
) -> Result<
    (
        Vector3<f64>,
        Vector3<f64>,
        Vector3<f64>,
        Option<super::track::Tracked>,
    ),
    AlignError,
> {
    let (c0, n0) = plane(mask)?;
    if let Ok(t) = super::track::track(mask, &PlaneAxes::new(c0, n0)) {
        let ch = t.choana;
        return Ok((c0, n0, ch, Some(t)));
    }
    let ch = choana(mask, &PlaneAxes::new(c0, n0))?;
    Ok((c0, n0, ch, None))
}

/// All landmarks of an unsided airway mask: plane, choana, surrogate AMS.
pub fn from_air_mask(mask: &AirwayMask) -> Result<Landmarks, AlignError> {
    let (c, n, ch, _) = plane_and_choana(mask)?;
    let axes = PlaneAxes::new(c, n);
    let sided = split_by_plane(mask, c, n);
    let ams = ams::floor_end(&sided, &axes).ok_or(AlignError::Missing("anterior nasal floor"))?;
    let lm = Landmarks {
        ams: [ams.x, ams.y, ams.z],
        choana: [ch.x, ch.y, ch.z],
        midsagittal: Plane {
            point: [c.x, c.y, c.z],
            normal: [n.x, n.y, n.z],
        },
    };
    super::landmarks::lm_check(&lm)?;
    Ok(lm)
}
