//! Two-subiteration thinning on a 256-entry lookup table.
//!
//! Both variants follow Zhang & Suen, *A fast parallel algorithm for thinning
//! digital patterns*, Communications of the ACM 27(3):236–239, 1984: each
//! iteration runs two parallel subiterations; in each one every foreground
//! pixel whose 8-neighbourhood is "deletable" for that subiteration (judged on
//! the image as it was at the start of the subiteration) is removed; the
//! iterations stop when a whole iteration removes nothing (the termination
//! used by scikit-image and by the usual statements of the algorithm).
//!
//! The neighbourhood of pixel `P1 = (i, j)` (column `i`, row `j`, rows top to
//! bottom) is coded as one byte, with Zhang & Suen's names:
//!
//! ```text
//!   P9 P2 P3        NW=1   N=2  NE=4
//!   P8 P1 P4   =     W=128  .    E=8
//!   P7 P6 P5        SW=64  S=32 SE=16
//! ```
//!
//! A lookup table maps the code to a class: bit 0 set = deletable in the first
//! subiteration, bit 1 set = deletable in the second.
//!
//! - [`Method::ZhangSuen`]: the table is computed from the published
//!   conditions: `2 ≤ B(P1) ≤ 6`, `A(P1) = 1`, and `P2·P4·P6 = 0`,
//!   `P4·P6·P8 = 0` (first subiteration) or `P2·P4·P8 = 0`, `P2·P6·P8 = 0`
//!   (second). `B` counts foreground neighbours, `A` counts 0→1 transitions
//!   in the circular sequence P2, P3, …, P9, P2.
//! - [`Method::Skimage`]: scikit-image 0.26 `skeletonize` for 2-D images uses
//!   the same iteration with its own hand-made table, for which no generating
//!   rule is published (scikit-image issue 6175 asks for one). We build it as
//!   the Zhang–Suen table plus the 25 entries in which scikit-image's table
//!   differs, listed in [`SKIMAGE_AMENDMENTS`] with what each group does. The
//!   result is checked bit for bit against scikit-image's output on the horse
//!   image (`tests/skeleton_thin.rs`) and on 200 random images by
//!   `analyses/ci/skimage_check.py`, which runs scikit-image itself.

use super::Method;
use ndarray::{Array2, ArrayView2};

/// Neighbour bits of the code (see the module docs).
pub const NW: u8 = 1;
/// North: `(i, j - 1)`.
pub const N: u8 = 2;
/// North-east: `(i + 1, j - 1)`.
pub const NE: u8 = 4;
/// East: `(i + 1, j)`.
pub const E: u8 = 8;
/// South-east: `(i + 1, j + 1)`.
pub const SE: u8 = 16;
/// South: `(i, j + 1)`.
pub const S: u8 = 32;
/// South-west: `(i - 1, j + 1)`.
pub const SW: u8 = 64;
/// West: `(i - 1, j)`.
pub const W: u8 = 128;

/// Class bit: deletable in the first subiteration.
pub const FIRST: u8 = 1;
/// Class bit: deletable in the second subiteration.
pub const SECOND: u8 = 2;

/// Zhang & Suen's class of one neighbourhood code, from the published conditions.
pub const fn zhang_suen_class(code: u8) -> u8 {
    // P2..P9 in the paper's circular order.
    let bits = [N, NE, E, SE, S, SW, W, NW];
    let mut p = [0u8; 8];
    let mut k = 0;
    while k < 8 {
        p[k] = (code & bits[k] != 0) as u8;
        k += 1;
    }
    let (p2, p4, p6, p8) = (p[0], p[2], p[4], p[6]);
    let mut b = 0;
    let mut a = 0;
    let mut k = 0;
    while k < 8 {
        b += p[k];
        if p[k] == 0 && p[(k + 1) % 8] == 1 {
            a += 1;
        }
        k += 1;
    }
    if !(2 <= b && b <= 6 && a == 1) {
        return 0;
    }
    let mut class = 0;
    if p2 * p4 * p6 == 0 && p4 * p6 * p8 == 0 {
        class |= FIRST;
    }
    if p2 * p4 * p8 == 0 && p2 * p6 * p8 == 0 {
        class |= SECOND;
    }
    class
}

/// The entries (code, class) where scikit-image 0.26's table differs from
/// [`zhang_suen_class`]. Groups:
///
/// 1. *Corner pixels* (two 4-neighbours at a right angle, e.g. `N|E`, maybe
///    with diagonals on the outside): `A = 2` so Zhang–Suen keeps them, yet
///    the neighbours stay 8-connected without P1. scikit-image deletes them:
///    this removes the staircase pixels and leaves curves whose pixels have
///    exactly two neighbours.
/// 2. *Two adjacent neighbours* (the tip of a two-pixel-wide stroke):
///    deletable in one subiteration only, or kept, so a stroke of width two
///    keeps one pixel per row.
/// 3. *Three neighbours round a corner* (`N|NE|E` …): one subiteration only.
pub const SKIMAGE_AMENDMENTS: [(u8, u8); 25] = [
    // 1. corners
    (N | E, FIRST | SECOND),
    (E | S, FIRST | SECOND),
    (N | W, FIRST | SECOND),
    (S | W, FIRST | SECOND),
    (NW | N | E, FIRST),
    (N | NE | W, FIRST),
    (NW | W | S, FIRST),
    (N | W | SW, FIRST),
    (N | NE | W | SW, FIRST),
    (N | E | SE, SECOND),
    (E | S | SW, SECOND),
    (W | S | SE, SECOND),
    (NE | E | S | SW, SECOND),
    // 2. two adjacent neighbours
    (NW | N, FIRST),
    (N | NE, FIRST),
    (NE | E, FIRST),
    (E | SE, SECOND),
    (S | SW, SECOND),
    (SW | W, SECOND),
    (SE | S, 0),
    (NW | W, 0),
    // 3. three neighbours round a corner
    (N | NE | E, FIRST),
    (NW | N | W, FIRST),
    (E | SE | S, SECOND),
    (S | SW | W, SECOND),
];

const fn build_zhang_suen() -> [u8; 256] {
    let mut t = [0u8; 256];
    let mut c = 0;
    while c < 256 {
        t[c] = zhang_suen_class(c as u8);
        c += 1;
    }
    t
}

const fn build_skimage() -> [u8; 256] {
    let mut t = build_zhang_suen();
    let mut k = 0;
    while k < SKIMAGE_AMENDMENTS.len() {
        let (code, class) = SKIMAGE_AMENDMENTS[k];
        t[code as usize] = class;
        k += 1;
    }
    t
}

/// Lookup table of [`Method::ZhangSuen`].
pub static ZHANG_SUEN_LUT: [u8; 256] = build_zhang_suen();
/// Lookup table of [`Method::Skimage`].
pub static SKIMAGE_LUT: [u8; 256] = build_skimage();

/// The lookup table of a method.
pub fn lut(method: Method) -> &'static [u8; 256] {
    match method {
        Method::Skimage => &SKIMAGE_LUT,
        Method::ZhangSuen => &ZHANG_SUEN_LUT,
    }
}

/// Neighbourhood code of `(i, j)` in `mask` (outside = background).
pub fn neighbour_code(mask: ArrayView2<bool>, i: usize, j: usize) -> u8 {
    let (n0, n1) = mask.dim();
    let at = |di: isize, dj: isize| -> bool {
        let (a, b) = (i as isize + di, j as isize + dj);
        a >= 0 && b >= 0 && (a as usize) < n0 && (b as usize) < n1 && mask[[a as usize, b as usize]]
    };
    let mut code = 0;
    for (bit, di, dj) in OFFSETS {
        if at(di, dj) {
            code |= bit;
        }
    }
    code
}

/// (bit, di, dj) of the eight neighbours.
const OFFSETS: [(u8, isize, isize); 8] = [
    (NW, -1, -1),
    (N, 0, -1),
    (NE, 1, -1),
    (E, 1, 0),
    (SE, 1, 1),
    (S, 0, 1),
    (SW, -1, 1),
    (W, -1, 0),
];

/// Thins a binary image (`true` = foreground) to its skeleton.
///
/// Array contract: any `[[i, j]]` boolean array (column `i`, row `j`, see the
/// module docs); the result has the same shape and is a subset of the input.
/// Serial kernel; callers parallelise over slices.
pub fn thin(mask: ArrayView2<bool>, method: Method) -> Array2<bool> {
    let table = lut(method);
    let (n0, n1) = mask.dim();
    // Padded, row-major buffer: one background pixel all round.
    let stride = n0 + 2;
    let mut buf = vec![0u8; stride * (n1 + 2)];
    let mut live: Vec<usize> = Vec::new();
    for j in 0..n1 {
        for i in 0..n0 {
            if mask[[i, j]] {
                let p = (j + 1) * stride + i + 1;
                buf[p] = 1;
                live.push(p);
            }
        }
    }
    let s = stride as isize;
    let offs: [isize; 8] = [-s - 1, -s, -s + 1, 1, s + 1, s, s - 1, -1];
    let mut remove: Vec<usize> = Vec::new();
    loop {
        let mut removed_any = false;
        for pass in [FIRST, SECOND] {
            remove.clear();
            for &p in &live {
                let mut code = 0u8;
                for (k, &o) in offs.iter().enumerate() {
                    code |= buf[(p as isize + o) as usize] << k;
                }
                if table[code as usize] & pass != 0 {
                    remove.push(p);
                }
            }
            if !remove.is_empty() {
                removed_any = true;
                for &p in &remove {
                    buf[p] = 0;
                }
                live.retain(|&p| buf[p] != 0);
            }
        }
        if !removed_any {
            break;
        }
    }
    Array2::from_shape_fn((n0, n1), |(i, j)| buf[(j + 1) * stride + i + 1] != 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn art(rows: &[&str]) -> Array2<bool> {
        let h = rows.len();
        let w = rows[0].len();
        Array2::from_shape_fn((w, h), |(i, j)| rows[j].as_bytes()[i] == b'#')
    }

    #[test]
    fn zhang_suen_table_matches_hand_worked_entries() {
        // Isolated pixel and end points (B < 2) are kept.
        assert_eq!(ZHANG_SUEN_LUT[0], 0);
        assert_eq!(ZHANG_SUEN_LUT[N as usize], 0);
        // Two adjacent neighbours N, NE: B = 2, A = 1, deletable in both.
        assert_eq!(ZHANG_SUEN_LUT[(N | NE) as usize], FIRST | SECOND);
        // N and E: A = 2, kept.
        assert_eq!(ZHANG_SUEN_LUT[(N | E) as usize], 0);
        // South-east boundary point (E, SE, S, SW, W): P4·P6·P8 ≠ 0 -> not first;
        // P2 = 0 -> second.
        assert_eq!(ZHANG_SUEN_LUT[(E | SE | S | SW | W) as usize], SECOND);
        // North-west boundary point: first only.
        assert_eq!(ZHANG_SUEN_LUT[(N | NE | E | W | NW) as usize], FIRST);
        // Interior (B = 8) kept.
        assert_eq!(ZHANG_SUEN_LUT[255], 0);
        let count = |t: &[u8; 256], c: u8| t.iter().filter(|&&x| x == c).count();
        assert_eq!(
            [0, 1, 2, 3].map(|c| count(&ZHANG_SUEN_LUT, c)),
            [216, 6, 6, 28]
        );
    }

    #[test]
    fn skimage_table_differs_in_exactly_the_amendments() {
        let differing = (0..256)
            .filter(|&c| SKIMAGE_LUT[c] != ZHANG_SUEN_LUT[c])
            .count();
        assert_eq!(differing, SKIMAGE_AMENDMENTS.len());
        let count = |c: u8| SKIMAGE_LUT.iter().filter(|&&x| x == c).count();
        assert_eq!([0, 1, 2, 3].map(count), [205, 16, 15, 20]);
    }

    #[test]
    fn a_thick_bar_thins_to_a_line() {
        let m = art(&[
            "..........",
            ".########.",
            ".########.",
            ".########.",
            "..........",
        ]);
        for method in [Method::Skimage, Method::ZhangSuen] {
            let s = thin(m.view(), method);
            // One pixel per interior column, inside the bar.
            for i in 3..7 {
                let n = (0..5).filter(|&j| s[[i, j]]).count();
                assert_eq!(n, 1, "{method:?} col {i}");
                assert!(!s[[i, 0]] && !s[[i, 4]]);
            }
        }
    }

    #[test]
    fn border_pixels_see_background_outside() {
        let m = Array2::from_elem((3, 3), true);
        let s = thin(m.view(), Method::ZhangSuen);
        assert_eq!(s.iter().filter(|&&b| b).count(), 1);
        assert!(s[[1, 1]]);
        assert_eq!(neighbour_code(m.view(), 0, 0), E | SE | S);
    }

    #[test]
    fn skimage_curves_have_two_neighbours_per_pixel() {
        // A 4-connected staircase: Zhang–Suen keeps the corner pixels.
        let m = art(&["##....", ".##...", "..##..", "...##.", "....##"]);
        let zs = thin(m.view(), Method::ZhangSuen);
        let sk = thin(m.view(), Method::Skimage);
        for s in [&zs, &sk] {
            assert!(s.iter().zip(m.iter()).all(|(&a, &b)| !a || b));
            assert!(s.iter().any(|&b| b));
        }
        // Every interior skeleton pixel of the skimage result has two neighbours.
        for ((i, j), &v) in sk.indexed_iter() {
            if v {
                let k = neighbour_code(sk.view(), i, j).count_ones();
                assert!(k <= 2, "pixel ({i},{j}) has {k} neighbours");
            }
        }
    }
}
