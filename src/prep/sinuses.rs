//! Dropping the paranasal sinuses from a CT airway mask (`--drop-sinuses`).
//!
//! A sinus is a **wide chamber joined to the nasal cavity through a narrow
//! ostium**; the nasal cavity is a network of thin slits (meatus 1–4 mm
//! wide) that opens into the wide nasopharynx through the wide choanae.
//! Method:
//! 1. *chambers* = the opening of the mask by a ball of radius
//!    [`SinusParams::core_radius_mm`] (3 mm, exact EDT): the places a 6 mm
//!    ball fits — sinuses, nasopharynx, sometimes the vestibule; each
//!    6-connected component of the opening is one chamber;
//! 2. *slits* = the rest of the mask; its largest 6-connected component is
//!    the nasal-cavity network;
//! 3. the **contact area** of each chamber with the network (voxel faces
//!    between them, in mm²) measures its mouth: a chamber whose contact is
//!    below [`SinusParams::max_ostium_mm2`] hangs on a narrow ostium and is
//!    dropped, with the slit components that touch only dropped chambers
//!    (the sinus's own recesses). The choanae (hundreds of mm²) keep the
//!    nasopharynx.

use super::PrepError;
use super::components::{self, Connectivity};
use super::morph::{self, BorderMode};
use crate::volume::Geometry;
use ndarray::Array3;
use serde::{Deserialize, Serialize};

/// Parameters of [`drop_sinuses`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SinusParams {
    /// Radius (mm) of the ball whose opening makes the chambers.
    pub core_radius_mm: f64,
    /// A chamber whose contact with the nasal network is below this (mm²) is a sinus.
    pub max_ostium_mm2: f64,
}

impl Default for SinusParams {
    fn default() -> Self {
        Self {
            core_radius_mm: 3.0,
            max_ostium_mm2: 40.0,
        }
    }
}

impl SinusParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), PrepError> {
        if !(self.core_radius_mm.is_finite() && self.core_radius_mm > 0.0) {
            return Err(PrepError::Param {
                field: "core_radius_mm",
                message: format!("{} must be > 0", self.core_radius_mm),
            });
        }
        if !(self.max_ostium_mm2.is_finite() && self.max_ostium_mm2 >= 0.0) {
            return Err(PrepError::Param {
                field: "max_ostium_mm2",
                message: format!("{} must be ≥ 0", self.max_ostium_mm2),
            });
        }
        Ok(())
    }
}

/// What [`drop_sinuses`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct SinusReport {
    /// Per chamber: (voxels, contact area with the network in mm², kept).
    pub chambers: Vec<(usize, f64, bool)>,
}

/// The mask without the chambers that hang on narrow ostia.
pub fn drop_sinuses(
    air: &Array3<bool>,
    g: &Geometry,
    params: &SinusParams,
) -> Result<(Array3<bool>, SinusReport), PrepError> {
    params.validate()?;
    let s = g.spacing();
    let sp = [s[0].0, s[1].0, s[2].0];
    let opened = morph::open(air, sp, params.core_radius_mm, BorderMode::Background);
    let ch = components::label(&opened, Connectivity::Six);
    let mut slits = air.clone();
    for (v, &o) in slits.iter_mut().zip(opened.iter()) {
        *v &= !o;
    }
    let sl = components::label(&slits, Connectivity::Six);
    let Some(network) = sl.largest() else {
        return Ok((air.clone(), SinusReport { chambers: Vec::new() }));
    };
    // Face areas per axis: the product of the other two spacings.
    let face = [sp[1] * sp[2], sp[0] * sp[2], sp[0] * sp[1]];
    let nch = ch.sizes.len();
    let mut contact = vec![0.0f64; nch];
    // Contacts of every slit component with every chamber (sparse).
    let mut touches: std::collections::HashMap<(u32, u32), f64> = Default::default();
    let (n0, n1, n2) = air.dim();
    for ((i, j, k), &c) in ch.labels.indexed_iter() {
        if c == 0 {
            continue;
        }
        for (a, (di, dj, dk)) in [(1i64, 0i64, 0i64), (0, 1, 0), (0, 0, 1)].iter().enumerate() {
            for sgn in [-1i64, 1] {
                let (x, y, z) = (i as i64 + sgn * di, j as i64 + sgn * dj, k as i64 + sgn * dk);
                if x < 0 || y < 0 || z < 0 || x >= n0 as i64 || y >= n1 as i64 || z >= n2 as i64 {
                    continue;
                }
                let t = sl.labels[[x as usize, y as usize, z as usize]];
                if t == 0 {
                    continue;
                }
                *touches.entry((t, c)).or_default() += face[a];
                if t == network {
                    contact[c as usize - 1] += face[a];
                }
            }
        }
    }
    let kept: Vec<bool> = contact.iter().map(|&a| a >= params.max_ostium_mm2).collect();
    // A slit component other than the network is kept when it touches a kept chamber.
    let mut keep_slit = vec![false; sl.sizes.len()];
    keep_slit[network as usize - 1] = true;
    for (&(t, c), _) in touches.iter() {
        if kept[c as usize - 1] {
            keep_slit[t as usize - 1] = true;
        }
    }
    let mut out = air.clone();
    for ((o, &c), &t) in out.iter_mut().zip(ch.labels.iter()).zip(sl.labels.iter()) {
        if !*o {
            continue;
        }
        *o = if c > 0 {
            kept[c as usize - 1]
        } else {
            t > 0 && keep_slit[t as usize - 1]
        };
    }
    let chambers = (0..nch)
        .map(|c| (ch.sizes[c], contact[c], kept[c]))
        .collect();
    Ok((out, SinusReport { chambers }))
}
