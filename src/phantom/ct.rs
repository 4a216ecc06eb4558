//! A CT-like HU volume of a phantom subject, so that CT air removal and CT
//! landmarks are tested against ground truth.
//!
//! On the subject's grid extended [`FACE_AIR_MM`] towards anterior (LPS −y),
//! with the airway voxelised on it ([`super::raster::voxelise_on`]):
//! * **air** (−1000 HU): the airway, and everything in front of the **face**,
//!   the plane of aligned y = y₀ + [`NOSTRIL_MM`] (y₀ = the front of the
//!   vestibule): the vestibule pokes through the face over that length, so
//!   the outside air is connected to the cavity through the two nostrils —
//!   the situation external-air removal exists for;
//! * **soft tissue** (40 HU) everywhere else behind the face (mucosa,
//!   septum, the head);
//! * **bone** (700 HU): a shell 1–3 mm from the airway behind AMS
//!   (aligned y > 0, the bony cavity walls, the palate under the floor) —
//!   except the septum above the floor (|x| < 2 mm), which stays soft like
//!   the cartilaginous septum — and
//!   the **anterior nasal spine**: a midline bar |x| ≤ 1 mm, 1.5 mm thick
//!   with its top at the floor level z = 0, from AMS (its tip, y = 0) to
//!   y = 15 mm. So AMS is the spine's tip on the nasal floor, as in a CT.

use super::model::Model;
use super::raster::{grid_for, voxelise_on};
use crate::prep::edt::edt;
use crate::volume::{Geometry, Volume};
use nalgebra::Vector3;

/// HU of air.
pub const AIR_HU: f32 = -1000.0;
/// HU of soft tissue.
pub const TISSUE_HU: f32 = 40.0;
/// HU of bone.
pub const BONE_HU: f32 = 700.0;
/// Extra field of view in front of the face (mm).
pub const FACE_AIR_MM: f64 = 30.0;
/// Length of the vestibule in front of the face plane (mm).
pub const NOSTRIL_MM: f64 = 2.0;

/// Half width of the septum kept soft (cartilage) above the floor (mm).
pub const SEPTUM_SOFT_MM: f64 = 2.0;

/// The CT phantom of a model and its airway on the same grid (`true` = airway).
pub fn ct_volume(model: &Model, spacing: [f64; 3]) -> (Volume<f32>, ndarray::Array3<bool>) {
    let (g0, s0) = grid_for(model, spacing);
    let extra = (FACE_AIR_MM / spacing[1]).ceil() as usize;
    let origin = g0.origin - Vector3::new(0.0, extra as f64 * spacing[1], 0.0);
    let g = Geometry::from_spacing(spacing, [origin.x, origin.y, origin.z]).expect("spacing > 0");
    let sizes = [s0[0], s0[1] + extra, s0[2]];
    let seg = voxelise_on(model, g, sizes).seg;
    let airway = seg.data.mapv(|v| v != 0);
    let dist = edt(&airway, spacing);
    let pose = &model.subject.pose;
    let y_face = model.y0 + NOSTRIL_MM;
    let mut hu = ndarray::Array3::<f32>::from_elem(airway.dim(), TISSUE_HU);
    for ((idx, v), (&air, &d)) in hu.indexed_iter_mut().zip(airway.iter().zip(dist.iter())) {
        let p = g
            .index_to_world(Vector3::new(idx.0 as f64, idx.1 as f64, idx.2 as f64))
            .mm;
        let a = pose.to_aligned(p);
        *v = if air || a.y < y_face {
            AIR_HU
        } else if (a.y > 0.0
            && d > 1.0
            && d <= 3.0
            && !(a.x.abs() < SEPTUM_SOFT_MM && a.z > model.floor_z(a.y) - 0.5))
            || (a.x.abs() <= 1.0 && a.z <= 0.0 && a.z >= -1.5 && a.y >= 0.0 && a.y <= 15.0)
        {
            BONE_HU
        } else {
            TISSUE_HU
        };
    }
    (
        Volume {
            data: hu,
            geometry: g,
        },
        airway,
    )
}
