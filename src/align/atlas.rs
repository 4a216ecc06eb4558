//! An occupancy atlas of the airway in the normalised frame: for each 2 mm
//! bin of (normalised y, normalised z, distance from the mid-sagittal
//! plane), how many of a set of reference label maps hold airway there. A
//! CT mask may then drop its air where fewer than a few references have
//! any ([`AirwayAtlas::drop_rare`]): the ethmoid cells and other rooms that
//! the per-plane rules of [`crate::prep::islands`] cannot tell from the
//! cavity (they join it inside a coronal plane) lie where the annotated
//! airways of other people do not reach.
//!
//! This is a population prior, the probabilistic-atlas idea of atlas-based
//! segmentation (e.g. Cabezas et al. 2011, *Comput. Methods Programs
//! Biomed.* 104:e158): the references must be other people than the
//! subjects it is applied to, or an agreement with their labels measures
//! nothing. The NasalSeg CT study (`analyses/nasalseg-ct.toml`) builds it
//! from the 18 NasalSeg label maps that have no CT.
//!
//! Bins: the normalised frame of [`super::transform::Alignment`] (AMS at
//! the origin, AMS–choana scaled to 60 mm; y posterior, z superior), the
//! lateral coordinate is the distance from the subject's own mid-sagittal
//! plane, in the same scale (both sides pooled). A reference counts once
//! in every bin that holds at least one of its airway voxels.

use super::AlignError;
use super::landmarks::Landmarks;
use super::transform::{Alignment, NORMALISED_AMS_CHOANA_MM};
use crate::frame::LpsPoint;
use crate::prep::AirwayMask;
use nalgebra::Vector3;

/// Bin edge, normalised mm.
pub const ATLAS_BIN_MM: f64 = 2.0;
/// Lowest normalised (y, z, lateral) the atlas covers, mm.
const ORIGIN_MM: [f64; 3] = [-40.0, -80.0, 0.0];
/// Bins along (y, z, lateral): 200 × 160 × 60 mm.
const BINS: [usize; 3] = [100, 80, 30];

/// Fewest references (of the atlas) that must hold airway in a bin for a
/// CT's air there to stay ([`AirwayAtlas::drop_rare`]). Measured on the 9
/// NasalSeg CT cases with the atlas of the other 18 (session 23, native
/// grid, Dice of the finished mask with labels 3–5): at least 2 / 3 / 4 / 5
/// of 18 give a mean of 0.8763 / 0.8769 / 0.8767 / 0.8758 against 0.8679
/// without the atlas (Python prototype); 1.5 or 3 mm bins 0.8766 / 0.8756.
/// The CT study's agreement with the label study (`tests/run_ct.rs`):
/// 0.8490 / 0.8507 / 0.8504 / 0.8518 with 2 / 3 / 4 / 5, 0.8428 without.
pub const ATLAS_MIN_SUBJECTS: u16 = 3;

/// Reference counts per bin (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct AirwayAtlas {
    counts: Vec<u16>,
    /// References added.
    pub subjects: u16,
}

impl Default for AirwayAtlas {
    fn default() -> Self {
        Self::new()
    }
}

/// Where a scan point falls in the atlas's coordinates: normalised y and z,
/// and the distance from the mid-sagittal plane in the normalised scale.
struct AtlasFrame {
    alignment: Alignment,
    point: Vector3<f64>,
    normal: Vector3<f64>,
}

impl AtlasFrame {
    fn of(lm: &Landmarks) -> Result<Self, AlignError> {
        let alignment = Alignment::from_landmarks(lm, NORMALISED_AMS_CHOANA_MM)?;
        Ok(Self {
            alignment,
            point: Vector3::from(lm.midsagittal.point),
            normal: Vector3::from(lm.midsagittal.normal).normalize(),
        })
    }
    /// (normalised y, normalised z, lateral) of an LPS point, mm.
    fn coords(&self, p: Vector3<f64>) -> [f64; 3] {
        let q = self.alignment.to_normalised(&LpsPoint::from_vector(p)).mm;
        let lateral = self.normal.dot(&(p - self.point)).abs() * self.alignment.scale_factor;
        [q.y, q.z, lateral]
    }
}

impl AirwayAtlas {
    /// An atlas of no reference.
    pub fn new() -> Self {
        Self {
            counts: vec![0; BINS[0] * BINS[1] * BINS[2]],
            subjects: 0,
        }
    }

    fn bin(c: [f64; 3]) -> Option<usize> {
        let mut idx = [0usize; 3];
        for a in 0..3 {
            let b = ((c[a] - ORIGIN_MM[a]) / ATLAS_BIN_MM).floor();
            if !(b >= 0.0 && b < BINS[a] as f64) {
                return None;
            }
            idx[a] = b as usize;
        }
        Some((idx[0] * BINS[1] + idx[1]) * BINS[2] + idx[2])
    }

    /// Adds one reference: its airway mask (any non-zero class) and its
    /// landmarks.
    pub fn add(&mut self, mask: &AirwayMask, lm: &Landmarks) -> Result<(), AlignError> {
        let f = AtlasFrame::of(lm)?;
        let g = mask.classes.geometry;
        let mut seen = vec![false; self.counts.len()];
        for (idx, &v) in mask.classes.data.indexed_iter() {
            if v == 0 {
                continue;
            }
            let p = g
                .index_to_world(Vector3::new(idx.0 as f64, idx.1 as f64, idx.2 as f64))
                .mm;
            if let Some(b) = Self::bin(f.coords(p)) {
                seen[b] = true;
            }
        }
        for (c, s) in self.counts.iter_mut().zip(seen) {
            *c += u16::from(s);
        }
        self.subjects += 1;
        Ok(())
    }

    /// The atlas of these label maps (labels as `spec` says, landmarks
    /// found as the label path finds them, [`super::landmarks::from_label_mask`]).
    /// An error names the file that cannot be read or has no landmarks.
    pub fn from_label_files(
        files: &[std::path::PathBuf],
        spec: crate::prep::LabelSpec,
        limits: &crate::io::ReadLimits,
    ) -> anyhow::Result<Self> {
        use anyhow::Context;
        use rayon::prelude::*;
        let params = crate::prep::MaskParams {
            labels: spec,
            ..Default::default()
        };
        let one = |f: &std::path::PathBuf| -> anyhow::Result<Self> {
            let what = || format!("atlas reference {}", f.display());
            let lv = crate::io::read_volume(f, limits)
                .with_context(what)?
                .to_labels()
                .with_context(|| format!("{}: a label map must hold integers", what()))?;
            let m = crate::prep::mask::from_labels(&lv, &params).with_context(what)?;
            let lm = super::landmarks::from_label_mask(&m).with_context(what)?;
            let mut a = Self::new();
            a.add(&m, &lm).with_context(what)?;
            Ok(a)
        };
        // In file order, so that 1 and N threads give the same atlas.
        let parts: Vec<anyhow::Result<Self>> = files.par_iter().map(one).collect();
        let mut atlas = Self::new();
        for p in parts {
            let p = p?;
            for (c, d) in atlas.counts.iter_mut().zip(&p.counts) {
                *c += d;
            }
            atlas.subjects += p.subjects;
        }
        Ok(atlas)
    }

    /// How many references hold airway in the bin of these atlas
    /// coordinates (0 outside the atlas).
    fn count(&self, c: [f64; 3]) -> u16 {
        Self::bin(c).map_or(0, |b| self.counts[b])
    }

    /// `mask` without the air, in front of the choana and above the AMS
    /// (normalised y < 60 mm, z > 0), whose bin fewer than `min_subjects`
    /// references hold; also the number of voxels dropped. Behind the
    /// choana and below the AMS the references differ in how far the
    /// annotators went (the pharynx, the nostrils) rather than in anatomy,
    /// so nothing is dropped there. Nothing is dropped when the landmarks
    /// give no frame.
    pub fn drop_rare(
        &self,
        mask: &AirwayMask,
        lm: &Landmarks,
        min_subjects: u16,
    ) -> (AirwayMask, usize) {
        let Ok(f) = AtlasFrame::of(lm) else {
            return (mask.clone(), 0);
        };
        let g = mask.classes.geometry;
        let mut data = mask.classes.data.clone();
        let mut dropped = 0usize;
        for (idx, v) in data.indexed_iter_mut() {
            if *v == 0 {
                continue;
            }
            let p = g
                .index_to_world(Vector3::new(idx.0 as f64, idx.1 as f64, idx.2 as f64))
                .mm;
            let c = f.coords(p);
            if c[0] < NORMALISED_AMS_CHOANA_MM && c[1] > 0.0 && self.count(c) < min_subjects {
                *v = 0;
                dropped += 1;
            }
        }
        (
            AirwayMask {
                classes: crate::volume::Volume { data, geometry: g },
            },
            dropped,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::align::landmarks::Plane;
    use crate::volume::Geometry;
    use ndarray::{Array3, s};

    /// 1 mm voxels; AMS at (20, 10, 10), choana 60 mm behind it (scale 1),
    /// plane x = 20.
    fn landmarks() -> Landmarks {
        Landmarks {
            ams: [20.0, 10.0, 10.0],
            choana: [20.0, 70.0, 10.0],
            midsagittal: Plane {
                point: [20.0, 40.0, 10.0],
                normal: [1.0, 0.0, 0.0],
            },
        }
    }

    fn mask_of(air: &Array3<bool>) -> AirwayMask {
        AirwayMask::unsided(air, Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap())
    }

    /// Three references hold a cavity (x 14–25, y 10–69, z 10–29); a
    /// subject has it too, and a cell beside it (x 30–33, y 20–23, z 20–23:
    /// 10–13 mm lateral, where no reference reaches), air below the AMS
    /// (z 5–9) and air behind the choana (y 72–75), both outside every
    /// reference too. With 3 references needed the cell goes (64 voxels)
    /// and the rest stays; with 4 every voxel in front of the choana and
    /// above the AMS goes.
    #[test]
    fn air_where_too_few_references_reach_is_dropped_in_front_of_the_choana_above_the_ams() {
        let mut cavity = Array3::from_elem((40, 80, 40), false);
        cavity.slice_mut(s![14..26, 10..70, 10..30]).fill(true);
        let mut atlas = AirwayAtlas::new();
        for _ in 0..3 {
            atlas.add(&mask_of(&cavity), &landmarks()).unwrap();
        }
        assert_eq!(atlas.subjects, 3);
        let mut subject = cavity.clone();
        subject.slice_mut(s![30..34, 20..24, 20..24]).fill(true); // cell
        subject.slice_mut(s![16..20, 20..24, 5..9]).fill(true); // below the AMS
        subject.slice_mut(s![16..20, 72..76, 12..16]).fill(true); // behind the choana
        let m = mask_of(&subject);
        let before = subject.iter().filter(|v| **v).count();
        let (kept, n) = atlas.drop_rare(&m, &landmarks(), 3);
        assert_eq!(n, 64);
        assert!(
            kept.classes
                .data
                .slice(s![30..34, 20..24, 20..24])
                .iter()
                .all(|v| *v == 0)
        );
        assert_eq!(
            kept.classes.data.iter().filter(|v| **v != 0).count(),
            before - 64
        );
        // The cavity's voxels above the AMS (z 10 is on the AMS level, not above).
        let (_, all) = atlas.drop_rare(&m, &landmarks(), 4);
        assert_eq!(all, 64 + 12 * 60 * 19);
    }

    /// A reference that is not a label map, or has no airway, is an error
    /// naming its file.
    #[test]
    fn a_bad_reference_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let junk = dir.path().join("P900_seg.nrrd");
        std::fs::write(&junk, b"NRRD0004\nnot a header\n").unwrap();
        let e = AirwayAtlas::from_label_files(
            std::slice::from_ref(&junk),
            Default::default(),
            &Default::default(),
        )
        .unwrap_err();
        let msg = format!("{e:#}");
        assert!(
            msg.contains("atlas reference") && msg.contains("P900_seg.nrrd"),
            "{msg}"
        );
        let empty = dir.path().join("P901_seg.nrrd");
        let v = crate::volume::AnyVolume::U8(crate::volume::Volume {
            data: Array3::from_elem((8, 8, 8), 0u8),
            geometry: Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap(),
        });
        crate::io::write_volume(&empty, &v).unwrap();
        let e = AirwayAtlas::from_label_files(&[empty], Default::default(), &Default::default())
            .unwrap_err();
        assert!(format!("{e:#}").contains("P901_seg.nrrd"), "{e:#}");
    }

    /// A reference counts once per bin however many voxels it has there,
    /// and a frame-less landmark set leaves the mask alone.
    #[test]
    fn a_reference_counts_once_per_bin_and_a_degenerate_frame_drops_nothing() {
        let mut one = Array3::from_elem((40, 80, 40), false);
        one.slice_mut(s![20..22, 20..22, 20..22]).fill(true); // 8 voxels, 1 bin
        let mut atlas = AirwayAtlas::new();
        atlas.add(&mask_of(&one), &landmarks()).unwrap();
        assert_eq!(atlas.counts.iter().map(|c| u32::from(*c)).sum::<u32>(), 1);
        let mut bad = landmarks();
        bad.choana = bad.ams;
        assert!(atlas.add(&mask_of(&one), &bad).is_err());
        let (m, n) = atlas.drop_rare(&mask_of(&one), &bad, 3);
        assert_eq!(n, 0);
        assert_eq!(m.classes.data.iter().filter(|v| **v != 0).count(), 8);
    }
}
