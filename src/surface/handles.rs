//! Removal of small handles (genus) at the voxel level, before meshing.
//!
//! A handle of the airway surface is either a thin **air bridge** (air
//! joining two parts of the airway that are also joined elsewhere) or a thin
//! **tissue pillar** (tissue crossing the air, joined to the rest of the
//! tissue at both ends). Both are found the same way, on the air set `A` and
//! on its complement `T` (tissue, with everything outside the slab between
//! the cut planes counted as one connected outside):
//!
//! 1. **Thin parts.** `S \ open(S)` — what a per-slice morphological opening
//!    of `S` with a disc of diameter `X` removes (exact EDT erosion then
//!    dilation, [`crate::prep::edt`]; per slice because the slices are
//!    1 mm apart, coarser than `X` usually is) — split into 26-connected
//!    components `C`.
//! 2. **Bridges.** A component is a bridge when it is small (bounding box at
//!    most [`MAX_EXTENT_FACTOR`]·`X` on every axis), when the rest of `S`
//!    touches it in at least two pieces that are separate near it (the
//!    pieces of `S \ C` in `C`'s bounding box grown by two voxels that touch
//!    `C`), and when those pieces are still connected without `C` (one flood
//!    fill of `S \ C`). By Mayer–Vietoris such a removal lowers the first
//!    Betti number of `S` — and so the genus of the surface — by the number
//!    of pieces minus one, without disconnecting anything. A thin part that
//!    touches the rest in one piece (a fin, a thin sheet edge, a narrow
//!    meatus) is left alone.
//! 3. **Cut.** Air bridges are set to tissue (class 0); tissue pillars are
//!    set to air (the most frequent class of the air voxels next to them).
//!
//! The surface is then built from the edited stack and its genus compared
//! with the unedited one by the caller ([`super::surface_from_stack`]).
//!
//! Limits: the size is a thickness measured in the coronal slices only (a
//! bridge thin only along y, between slices, is not seen); a handle loop
//! longer than the bounding-box limit (a long thin channel or a long thin
//! pillar) is kept; the voxel topology (26-connected air, 6-connected
//! tissue) is close to but not the same as that of the interpolated
//! iso-surface, so the genus after is measured on the mesh, not assumed.
//! Serial kernel.

use crate::prep::edt::squared_edt;
use ndarray::Array3;
use serde::Serialize;

/// A bridge's bounding box may be at most this many times `X` on each axis.
pub const MAX_EXTENT_FACTOR: f64 = 4.0;

/// What handle removal did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HandleReport {
    /// The size below which handles are removed, true-size mm.
    pub max_size_mm: f64,
    /// Genus of the surface without removal.
    pub genus_before: Option<u64>,
    /// Genus of the surface after removal.
    pub genus_after: Option<u64>,
    /// Air bridges cut (set to tissue).
    pub air_bridges: usize,
    /// Tissue pillars cut (set to air).
    pub tissue_pillars: usize,
    /// Stack voxels set to tissue.
    pub voxels_to_tissue: usize,
    /// Stack voxels set to air.
    pub voxels_to_air: usize,
    /// Thin components examined (air, tissue).
    pub thin_components: [usize; 2],
    /// Whether the edit was undone because the genus did not fall.
    pub reverted: bool,
}

const N26: usize = 26;

fn offsets(six: bool) -> Vec<[i64; 3]> {
    let mut o = Vec::with_capacity(N26);
    for a in -1i64..=1 {
        for b in -1i64..=1 {
            for c in -1i64..=1 {
                let n = a.abs() + b.abs() + c.abs();
                if n > 0 && (!six || n == 1) {
                    o.push([a, b, c]);
                }
            }
        }
    }
    o
}

/// Per-slice opening of `s` (axis 1 = slices) with a disc of radius `r`
/// pixels: erosion by `r`, then dilation by `r + ½` pixel, so that the
/// pixel staircase of a smooth boundary is not left over as thin parts.
fn open_per_slice(s: &Array3<bool>, r: f64) -> Array3<bool> {
    let far = 1e6;
    let outside = s.mapv(|b| !b);
    let d_out = squared_edt(&outside, [1.0, far, 1.0]);
    let eroded = d_out.mapv(|d| d > r * r);
    let d_er = squared_edt(&eroded, [1.0, far, 1.0]);
    let rd = r + 0.5;
    let mut o = d_er.mapv(|d| d <= rd * rd);
    o.zip_mut_with(s, |a, &b| *a = *a && b);
    o
}

/// Labels 26-connected components of `mask` (u32::MAX = not in mask).
fn components(mask: &Array3<bool>) -> (Array3<u32>, Vec<Vec<[usize; 3]>>) {
    let dim = mask.dim();
    let mut lab = Array3::from_elem(dim, u32::MAX);
    let mut comps: Vec<Vec<[usize; 3]>> = Vec::new();
    let off = offsets(false);
    for ((i, j, k), &m) in mask.indexed_iter() {
        if !m || lab[[i, j, k]] != u32::MAX {
            continue;
        }
        let id = comps.len() as u32;
        let mut list = vec![[i, j, k]];
        lab[[i, j, k]] = id;
        let mut at = 0;
        while at < list.len() {
            let p = list[at];
            at += 1;
            for o in &off {
                if let Some(q) = step(p, *o, dim)
                    && mask[q]
                    && lab[q] == u32::MAX
                {
                    lab[q] = id;
                    list.push(q);
                }
            }
        }
        comps.push(list);
    }
    (lab, comps)
}

fn step(p: [usize; 3], o: [i64; 3], dim: (usize, usize, usize)) -> Option<[usize; 3]> {
    let d = [dim.0 as i64, dim.1 as i64, dim.2 as i64];
    let q = [0, 1, 2].map(|a| p[a] as i64 + o[a]);
    (0..3)
        .all(|a| q[a] >= 0 && q[a] < d[a])
        .then(|| q.map(|c| c as usize))
}

fn on_border(p: [usize; 3], dim: (usize, usize, usize)) -> bool {
    let d = [dim.0, dim.1, dim.2];
    (0..3).any(|a| p[a] == 0 || p[a] + 1 == d[a])
}

/// Whether the seeds are all connected in `s` (with `border_joined`: every
/// border voxel of `s` joined through the outside).
fn connected(s: &Array3<bool>, seeds: &[[usize; 3]], six: bool, border_joined: bool) -> bool {
    let dim = s.dim();
    let off = offsets(six);
    let mut seen = Array3::from_elem(dim, false);
    let mut todo = vec![seeds[0]];
    seen[seeds[0]] = true;
    let mut border_done = false;
    let mut left: Vec<[usize; 3]> = seeds[1..].to_vec();
    while let Some(p) = todo.pop() {
        if border_joined && !border_done && on_border(p, dim) {
            border_done = true;
            for ((i, j, k), &b) in s.indexed_iter() {
                let q = [i, j, k];
                if b && !seen[q] && on_border(q, dim) {
                    seen[q] = true;
                    todo.push(q);
                }
            }
        }
        for o in &off {
            if let Some(q) = step(p, *o, dim)
                && s[q]
                && !seen[q]
            {
                seen[q] = true;
                todo.push(q);
            }
        }
        left.retain(|q| !seen[*q]);
        if left.is_empty() {
            return true;
        }
    }
    left.is_empty()
}

/// Bridges of `s` thinner than `r` pixels (see the module docs): edits `s`
/// in place and returns the voxels removed from it, bridge by bridge.
fn cut_bridges(
    s: &mut Array3<bool>,
    r: f64,
    max_extent: [f64; 3],
    six: bool,
    border_joined: bool,
) -> (Vec<Vec<[usize; 3]>>, usize) {
    let dim = s.dim();
    let opened = open_per_slice(s, r);
    let mut thin = s.clone();
    thin.zip_mut_with(&opened, |a, &o| *a = *a && !o);
    let (_, comps) = components(&thin);
    let n_thin = comps.len();
    let off = offsets(six);
    let mut cut = Vec::new();
    for c in comps {
        let lo = [0, 1, 2].map(|a| c.iter().map(|p| p[a]).min().unwrap_or(0));
        let hi = [0, 1, 2].map(|a| c.iter().map(|p| p[a]).max().unwrap_or(0));
        if (0..3).any(|a| (hi[a] - lo[a] + 1) as f64 > max_extent[a]) {
            continue;
        }
        let d = [dim.0, dim.1, dim.2];
        let wlo = lo.map(|x| x.saturating_sub(2));
        let whi = [0, 1, 2].map(|a| (hi[a] + 2).min(d[a] - 1));
        let inside_w = |p: [usize; 3]| (0..3).all(|a| p[a] >= wlo[a] && p[a] <= whi[a]);
        for p in &c {
            s[*p] = false;
        }
        // Pieces of S \ C in the window that touch C.
        let mut piece: std::collections::HashMap<[usize; 3], u32> = Default::default();
        let mut seeds: Vec<[usize; 3]> = Vec::new();
        for p in &c {
            for o in &off {
                let Some(q) = step(*p, *o, dim) else { continue };
                if !s[q] || piece.contains_key(&q) {
                    continue;
                }
                // Flood the piece of q within the window.
                let id = seeds.len() as u32;
                seeds.push(q);
                let mut todo = vec![q];
                piece.insert(q, id);
                while let Some(x) = todo.pop() {
                    for o2 in &off {
                        if let Some(y) = step(x, *o2, dim)
                            && inside_w(y)
                            && s[y]
                            && !piece.contains_key(&y)
                        {
                            piece.insert(y, id);
                            todo.push(y);
                        }
                    }
                }
            }
        }
        let is_bridge = seeds.len() >= 2 && connected(s, &seeds, six, border_joined);
        if is_bridge {
            cut.push(c);
        } else {
            for p in &c {
                s[*p] = true;
            }
        }
    }
    (cut, n_thin)
}

/// Edits `classes` (axis 1 = slices `first..=last` are the slab) so that
/// air bridges and tissue pillars thinner than `size_px` pixels are cut
/// (module docs). `max_extent_px` = the bounding-box limit per axis, voxels.
/// Returns (air bridges, tissue pillars, voxels to tissue, voxels to air, thin components).
pub fn remove_handles(
    classes: &mut Array3<u8>,
    first: usize,
    last: usize,
    size_px: f64,
    max_extent_px: [f64; 3],
) -> (usize, usize, usize, usize, [usize; 2]) {
    let r = 0.5 * size_px;
    let slab = classes.slice(ndarray::s![.., first..=last, ..]).to_owned();
    let mut air = slab.mapv(|c| c != 0);
    let (air_cut, n_air) = cut_bridges(&mut air, r, max_extent_px, false, false);
    let mut tissue = air.mapv(|b| !b);
    let (tissue_cut, n_tissue) = cut_bridges(&mut tissue, r, max_extent_px, true, true);
    let mut out = slab.clone();
    let mut to_tissue = 0;
    for c in &air_cut {
        for p in c {
            out[*p] = 0;
            to_tissue += 1;
        }
    }
    let mut to_air = 0;
    let dim = out.dim();
    let off = offsets(false);
    for c in &tissue_cut {
        let mut count = [0usize; 256];
        for p in c {
            for o in &off {
                if let Some(q) = step(*p, *o, dim) {
                    count[slab[q] as usize] += 1;
                }
            }
        }
        let class = (1..256).max_by_key(|&k| (count[k], k)).unwrap_or(3) as u8;
        let class = if count[class as usize] == 0 { 3 } else { class };
        for p in c {
            out[*p] = class;
            to_air += 1;
        }
    }
    classes
        .slice_mut(ndarray::s![.., first..=last, ..])
        .assign(&out);
    (
        air_cut.len(),
        tissue_cut.len(),
        to_tissue,
        to_air,
        [n_air, n_tissue],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_thin_bar_between_two_blocks_joined_elsewhere_is_cut_a_fin_is_not() {
        // Two 6×6 blocks (x 2..8 and 14..20) over 10 slices, joined at the
        // back (slices 8, 9) by a full-width wall; a 2-pixel bar joins them
        // at slices 2..4 (a handle); a 2-pixel fin sticks out of the first
        // block's other side at the same slices (no handle).
        let mut c = Array3::<u8>::zeros((24, 10, 10));
        for ((i, j, k), v) in c.indexed_iter_mut() {
            let block = (2..8).contains(&i) || (14..20).contains(&i);
            let wall = j >= 8 && (2..20).contains(&i);
            let bar = (2..5).contains(&j) && (8..14).contains(&i) && (4..6).contains(&k);
            let fin = (2..5).contains(&j) && i < 2 && (4..6).contains(&k);
            if (2..8).contains(&k) && (block || wall) || bar || fin {
                *v = 1;
            }
        }
        let before = c.clone();
        let (air, tissue, to_t, to_a, _) = remove_handles(&mut c, 0, 9, 3.0, [40.0; 3]);
        assert_eq!((air, tissue, to_a), (1, 0, 0));
        // The bar (x 8..14) less the pixel at each end that the dilation by
        // r + ½ = 2 pixels from the blocks' eroded cores (x 3..7, 15..19)
        // gives back: 4 × 3 × 2 = 24 voxels.
        assert_eq!(to_t, 24);
        for j in 2..5 {
            assert_eq!(c[[11, j, 4]], 0);
        }
        // The fin and the blocks are untouched.
        assert_eq!(c[[0, 3, 4]], 1);
        assert_eq!(c[[4, 5, 4]], 1);
        // With X = 1.5 pixels (r = 0.75 < the bar's half-width) nothing changes.
        let mut d = before.clone();
        assert_eq!(remove_handles(&mut d, 0, 9, 1.5, [40.0; 3]).0, 0);
        assert_eq!(d, before);
        // A bounding-box limit below the bar's length keeps it too.
        let mut e = before;
        assert_eq!(remove_handles(&mut e, 0, 9, 3.0, [3.0, 40.0, 40.0]).0, 0);
    }
}
