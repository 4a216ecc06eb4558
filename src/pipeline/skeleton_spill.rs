//! Subjects' skeleton points kept on disk while the average runs.
//!
//! The skeleton pixels are most of what the average holds per subject
//! (about 40 000 points of 24 bytes for a phantom subject, against a quarter
//! of that for the decimated registration targets), and only feature
//! matching at the very end reads them. So each subject's points go to a
//! temporary file as soon as the subject is prepared
//! ([`super::average::stage`]), and feature matching reads one subject back
//! at a time: memory stays flat in the number of subjects (issue 13's cost
//! curve; spilling only when the average started left every skeleton in
//! memory at once at the end of the per-subject stage, and the freed memory
//! stayed in the process: 1 thread, 287 → 398 MiB from 20 to 80 subjects). The file
//! holds the exact bits of every coordinate, so the features are the same
//! as from the skeleton in memory.
//!
//! File layout (little endian), per slice in order: point count `u32`, then
//! per point `x f64`, `z f64`, side `u8`, passage `u8`.

use crate::skeleton::label::{Passage, Side};
use crate::skeleton::stack::{SkeletonPoint, SliceSkeleton};
use anyhow::Context;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

const POINT_BYTES: usize = 18;

/// A temporary directory with one points file per subject; removed on drop.
pub struct SkeletonSpill {
    dir: tempfile::TempDir,
}

fn side_code(s: Side) -> u8 {
    match s {
        Side::Right => 0,
        Side::Left => 1,
        Side::Common => 2,
    }
}

fn side_of(c: u8) -> Option<Side> {
    Some(match c {
        0 => Side::Right,
        1 => Side::Left,
        2 => Side::Common,
        _ => return None,
    })
}

fn passage_code(p: Passage) -> u8 {
    match p {
        Passage::Inferior => 0,
        Passage::Middle => 1,
        Passage::Superior => 2,
        Passage::Common => 3,
    }
}

fn passage_of(c: u8) -> Option<Passage> {
    Some(match c {
        0 => Passage::Inferior,
        1 => Passage::Middle,
        2 => Passage::Superior,
        3 => Passage::Common,
        _ => return None,
    })
}

impl SkeletonSpill {
    /// A new spill in the system's temporary directory (`TMPDIR`).
    pub fn new() -> anyhow::Result<Self> {
        Ok(Self {
            dir: tempfile::Builder::new()
                .prefix("rhinomorph-skeletons")
                .tempdir()
                .context("creating a temporary directory for the subjects' skeletons")?,
        })
    }

    fn path(&self, k: usize) -> PathBuf {
        self.dir.path().join(format!("{k}.bin"))
    }

    /// Writes the points of subject `k`'s skeleton to disk and empties them
    /// in `skeleton` (every other field stays).
    pub fn put(&self, k: usize, skeleton: &mut [SliceSkeleton]) -> anyhow::Result<()> {
        let path = self.path(k);
        let file =
            std::fs::File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let mut w = BufWriter::new(file);
        for s in skeleton.iter() {
            let n = u32::try_from(s.points.len()).context("too many skeleton points")?;
            w.write_all(&n.to_le_bytes())?;
            for p in &s.points {
                w.write_all(&p.xz[0].to_le_bytes())?;
                w.write_all(&p.xz[1].to_le_bytes())?;
                w.write_all(&[side_code(p.side), passage_code(p.passage)])?;
            }
        }
        w.flush()
            .with_context(|| format!("writing {}", path.display()))?;
        for s in skeleton.iter_mut() {
            s.points = Vec::new();
        }
        Ok(())
    }

    /// Subject `k`'s skeleton: `stripped` (as left by [`Self::put`]) with
    /// its points read back.
    pub fn get(&self, k: usize, stripped: &[SliceSkeleton]) -> anyhow::Result<Vec<SliceSkeleton>> {
        let path = self.path(k);
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        let bad = || anyhow::anyhow!("{}: truncated or corrupt skeleton file", path.display());
        let mut at = 0usize;
        let mut take = |n: usize| -> anyhow::Result<&[u8]> {
            let s = bytes.get(at..at + n).ok_or_else(bad)?;
            at += n;
            Ok(s)
        };
        let f64_of = |b: &[u8]| f64::from_le_bytes(b.try_into().expect("8 bytes"));
        let mut out = stripped.to_vec();
        for s in out.iter_mut() {
            let n = u32::from_le_bytes(take(4)?.try_into().expect("4 bytes")) as usize;
            let raw = take(n * POINT_BYTES)?;
            s.points = raw
                .chunks_exact(POINT_BYTES)
                .map(|c| {
                    Some(SkeletonPoint {
                        xz: [f64_of(&c[0..8]), f64_of(&c[8..16])],
                        side: side_of(c[16])?,
                        passage: passage_of(c[17])?,
                    })
                })
                .collect::<Option<Vec<_>>>()
                .ok_or_else(bad)?;
        }
        anyhow::ensure!(at == bytes.len(), bad());
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn slice(y: f64, pts: &[([f64; 2], Side, Passage)]) -> SliceSkeleton {
        SliceSkeleton {
            y_mm: y,
            points: pts
                .iter()
                .map(|&(xz, side, passage)| SkeletonPoint { xz, side, passage })
                .collect(),
            branch_points: vec![(Side::Left, [1.0, 2.0])],
            airway_pixels: 7,
            no_branch_point: vec![Side::Right],
        }
    }

    #[test]
    fn points_come_back_bit_for_bit_and_the_rest_stays() {
        let original = vec![
            slice(
                0.0,
                &[
                    ([0.1 + 0.2, -1e-300], Side::Right, Passage::Inferior),
                    ([f64::MAX, 3.25], Side::Common, Passage::Common),
                ],
            ),
            slice(1.0, &[]),
            slice(2.0, &[([-7.125, 1.0 / 3.0], Side::Left, Passage::Superior)]),
        ];
        let spill = SkeletonSpill::new().unwrap();
        let mut other = vec![slice(5.0, &[([9.0, 9.0], Side::Left, Passage::Middle)])];
        spill.put(1, &mut other).unwrap();
        let mut s = original.clone();
        spill.put(0, &mut s).unwrap();
        assert!(s.iter().all(|sl| sl.points.is_empty()));
        assert_eq!(s[0].branch_points, original[0].branch_points);
        let back = spill.get(0, &s).unwrap();
        assert_eq!(back, original);
        for (a, b) in back.iter().zip(&original) {
            for (p, q) in a.points.iter().zip(&b.points) {
                assert_eq!(p.xz[0].to_bits(), q.xz[0].to_bits());
                assert_eq!(p.xz[1].to_bits(), q.xz[1].to_bits());
            }
        }
        assert_eq!(spill.get(1, &other).unwrap()[0].points.len(), 1);
    }

    #[test]
    fn a_truncated_file_is_an_error() {
        let spill = SkeletonSpill::new().unwrap();
        let mut s = vec![slice(0.0, &[([1.0, 2.0], Side::Right, Passage::Middle)])];
        spill.put(0, &mut s).unwrap();
        let p = spill.path(0);
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 1]).unwrap();
        let e = spill.get(0, &s).unwrap_err().to_string();
        assert!(e.contains("truncated or corrupt"), "{e}");
        // A wrong slice count (more slices than written) is caught too.
        std::fs::write(&p, &bytes).unwrap();
        let two = vec![s[0].clone(), s[0].clone()];
        assert!(spill.get(0, &two).is_err());
    }
}
