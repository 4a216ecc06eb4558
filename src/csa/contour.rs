//! Boundary contours of a region of a binary slice image and their length
//! (the *wetted perimeter* of a cross-section).
//!
//! Algorithm:
//! 1. **Marching squares** (Lorensen & Cline's 2-D case) on the lattice of
//!    pixel centres at level ½: every pair of 4-neighbour pixels of which one
//!    is inside gives a contour vertex at their midpoint; each 2 × 2 cell joins
//!    its crossing vertices by segments. Saddle cells (diagonal pixels inside)
//!    keep the inside pixels joined, i.e. the region is 8-connected, as the
//!    skeleton treats it. The image is padded by outside pixels, so every
//!    contour is a closed loop.
//! 2. **Taubin λ|μ smoothing** of each loop (Taubin, *A signal processing
//!    approach to fair surface design*, SIGGRAPH 1995; λ = 0.6307,
//!    μ = −0.6732, pass-band k ≈ 0.1): the marching-squares polygon of a
//!    digitised curve zig-zags around it (its raw length overestimates a
//!    circle's by about 5 %), the smoothing removes the zig-zag — a
//!    high-frequency signal along the loop — without shrinking the curve.
//! 3. The length of each smoothed segment counts with the weight of its end
//!    vertices: a vertex is **wetted** when the outside pixel of its pixel
//!    pair is tissue (not airway), so boundaries shared with another passage
//!    of the same airway do not count (a segment between a wetted and an
//!    internal vertex counts half).
//!
//! Array contract: `inside[[i, j]]` and `airway[[i, j]]` on the same grid
//! (`inside` ⊆ `airway` is expected but not required), square pixels; lengths
//! in pixel units (multiply by the pixel size). Serial kernel.

use ndarray::ArrayView2;
use std::collections::HashMap;

/// Smoothing iterations used for the wetted perimeter (chosen on digitised
/// discs of r = 8–80 px: raw marching squares is 5.9 % long on average,
/// 10 λ|μ pairs leave a mean bias of +0.5 % and at most 1.9 %).
pub const SMOOTHING_ITERATIONS: usize = 10;

/// Taubin's shrink factor.
const TAUBIN_LAMBDA: f64 = 0.6307;
/// Taubin's inflate factor.
const TAUBIN_MU: f64 = -0.6732;

/// Lengths of the boundary of a region, pixel units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContourLength {
    /// Length of the whole boundary.
    pub total: f64,
    /// Length of the part that borders tissue (the wetted perimeter).
    pub wetted: f64,
    /// Number of closed loops (outer boundaries and holes).
    pub loops: usize,
}

/// One closed contour: vertices (pixel coordinates, `[i, j]`), whether
/// each is wetted, and the inside pixel of its pixel pair.
#[derive(Debug, Clone, PartialEq)]
pub struct Loop {
    /// Vertex positions, in order along the loop.
    pub points: Vec<[f64; 2]>,
    /// Wetted flag per vertex.
    pub wetted: Vec<bool>,
    /// The inside pixel of each vertex's pixel pair.
    pub pixel: Vec<[usize; 2]>,
}

/// Key of a pixel-pair edge: (kind 0 = along i, 1 = along j, i, j) of its
/// lower pixel, indices shifted by one for the padding.
type EdgeKey = (u8, i64, i64);

/// The closed marching-squares contours of `inside` (see the module docs).
pub fn loops(inside: ArrayView2<bool>, airway: ArrayView2<bool>) -> Vec<Loop> {
    let (ni, nj) = inside.dim();
    let at = |i: i64, j: i64| -> bool {
        i >= 0
            && j >= 0
            && (i as usize) < ni
            && (j as usize) < nj
            && inside[[i as usize, j as usize]]
    };
    let tissue = |i: i64, j: i64| -> bool {
        !(i >= 0
            && j >= 0
            && (i as usize) < ni
            && (j as usize) < nj
            && airway[[i as usize, j as usize]])
    };
    // Vertex table: position, wetted, neighbours.
    let mut index: HashMap<EdgeKey, usize> = HashMap::new();
    let mut pos: Vec<[f64; 2]> = Vec::new();
    let mut wet: Vec<bool> = Vec::new();
    let mut pix: Vec<[usize; 2]> = Vec::new();
    let mut nbr: Vec<[usize; 2]> = Vec::new();
    let mut deg: Vec<u8> = Vec::new();
    let vertex = |key: EdgeKey,
                  index: &mut HashMap<EdgeKey, usize>,
                  pos: &mut Vec<[f64; 2]>,
                  wet: &mut Vec<bool>,
                  pix: &mut Vec<[usize; 2]>,
                  nbr: &mut Vec<[usize; 2]>,
                  deg: &mut Vec<u8>|
     -> usize {
        *index.entry(key).or_insert_with(|| {
            let (kind, i, j) = key;
            let (a, b) = if kind == 0 {
                ((i, j), (i + 1, j))
            } else {
                ((i, j), (i, j + 1))
            };
            let (inn, out) = if at(a.0, a.1) { (a, b) } else { (b, a) };
            let p = if kind == 0 {
                [i as f64 + 0.5, j as f64]
            } else {
                [i as f64, j as f64 + 0.5]
            };
            pos.push(p);
            wet.push(tissue(out.0, out.1));
            pix.push([inn.0 as usize, inn.1 as usize]);
            nbr.push([usize::MAX; 2]);
            deg.push(0);
            pos.len() - 1
        })
    };
    let link = |a: usize, b: usize, nbr: &mut Vec<[usize; 2]>, deg: &mut Vec<u8>| {
        for (u, v) in [(a, b), (b, a)] {
            let d = deg[u] as usize;
            debug_assert!(d < 2, "marching-squares vertex with more than two segments");
            nbr[u][d.min(1)] = v;
            deg[u] += 1;
        }
    };
    for j in -1..nj as i64 {
        for i in -1..ni as i64 {
            let c = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
            let n_in = c.iter().filter(|&&x| x).count();
            if n_in == 0 || n_in == 4 {
                continue;
            }
            // Cell edges: bottom (c0–c1), right (c1–c2), top (c3–c2), left (c0–c3).
            let keys: [EdgeKey; 4] = [(0, i, j), (1, i + 1, j), (0, i, j + 1), (1, i, j)];
            let crossing = [c[0] != c[1], c[1] != c[2], c[3] != c[2], c[0] != c[3]];
            let mut v = [usize::MAX; 4];
            for e in 0..4 {
                if crossing[e] {
                    v[e] = vertex(
                        keys[e], &mut index, &mut pos, &mut wet, &mut pix, &mut nbr, &mut deg,
                    );
                }
            }
            if n_in == 2 && c[0] == c[2] {
                // Saddle: keep the inside diagonal joined (8-connected region).
                if c[0] {
                    link(v[0], v[1], &mut nbr, &mut deg); // cuts off c1
                    link(v[2], v[3], &mut nbr, &mut deg); // cuts off c3
                } else {
                    link(v[0], v[3], &mut nbr, &mut deg); // cuts off c0
                    link(v[1], v[2], &mut nbr, &mut deg); // cuts off c2
                }
            } else {
                let e: Vec<usize> = (0..4).filter(|&e| crossing[e]).map(|e| v[e]).collect();
                link(e[0], e[1], &mut nbr, &mut deg);
            }
        }
    }
    // Walk the loops in vertex-creation order (deterministic).
    let mut seen = vec![false; pos.len()];
    let mut out = Vec::new();
    for start in 0..pos.len() {
        if seen[start] {
            continue;
        }
        let mut lp = Loop {
            points: Vec::new(),
            wetted: Vec::new(),
            pixel: Vec::new(),
        };
        let (mut prev, mut cur) = (usize::MAX, start);
        loop {
            seen[cur] = true;
            lp.points.push(pos[cur]);
            lp.wetted.push(wet[cur]);
            lp.pixel.push(pix[cur]);
            let next = if nbr[cur][0] != prev {
                nbr[cur][0]
            } else {
                nbr[cur][1]
            };
            prev = cur;
            cur = next;
            if cur == start || seen[cur] {
                break;
            }
        }
        out.push(lp);
    }
    out
}

/// Taubin λ|μ smoothing of a closed polygon, `iterations` λ–μ pairs.
pub fn taubin(points: &mut [[f64; 2]], iterations: usize) {
    let n = points.len();
    if n < 3 {
        return;
    }
    let mut next = points.to_vec();
    for _ in 0..iterations {
        for f in [TAUBIN_LAMBDA, TAUBIN_MU] {
            for k in 0..n {
                let a = points[(k + n - 1) % n];
                let b = points[(k + 1) % n];
                let p = points[k];
                next[k] = [
                    p[0] + f * (0.5 * (a[0] + b[0]) - p[0]),
                    p[1] + f * (0.5 * (a[1] + b[1]) - p[1]),
                ];
            }
            points.copy_from_slice(&next);
        }
    }
}

/// Boundary lengths of `inside` (pixel units) after `smoothing` Taubin
/// iterations (see the module docs).
pub fn contour_length(
    inside: ArrayView2<bool>,
    airway: ArrayView2<bool>,
    smoothing: usize,
) -> ContourLength {
    let mut out = ContourLength::default();
    for mut lp in loops(inside, airway) {
        taubin(&mut lp.points, smoothing);
        let n = lp.points.len();
        out.loops += 1;
        for k in 0..n {
            let (a, b) = (lp.points[k], lp.points[(k + 1) % n]);
            let len = (a[0] - b[0]).hypot(a[1] - b[1]);
            let w = (lp.wetted[k] as u8 + lp.wetted[(k + 1) % n] as u8) as f64 / 2.0;
            out.total += len;
            out.wetted += w * len;
        }
    }
    out
}

/// The wetted boundary length of `inside` split among owners (pixel
/// units): each smoothed segment's length goes half to the owner of each end
/// vertex's inside pixel, and only for wetted vertices, so the parts add up
/// to [`ContourLength::wetted`] exactly. `owner` maps a pixel to an index
/// below `owners`.
pub fn wetted_by_owner(
    inside: ArrayView2<bool>,
    airway: ArrayView2<bool>,
    smoothing: usize,
    owners: usize,
    owner: impl Fn([usize; 2]) -> usize,
) -> Vec<f64> {
    let mut out = vec![0.0; owners];
    for mut lp in loops(inside, airway) {
        taubin(&mut lp.points, smoothing);
        let n = lp.points.len();
        for k in 0..n {
            let k1 = (k + 1) % n;
            let (a, b) = (lp.points[k], lp.points[k1]);
            let len = (a[0] - b[0]).hypot(a[1] - b[1]);
            for v in [k, k1] {
                if lp.wetted[v] {
                    out[owner(lp.pixel[v])] += 0.5 * len;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    fn disc(r_px: f64, c: [f64; 2], n: usize) -> Array2<bool> {
        Array2::from_shape_fn((n, n), |(i, j)| {
            (i as f64 - c[0]).hypot(j as f64 - c[1]) <= r_px
        })
    }

    /// Paper-scale discs: r from 2 to 20 mm at the default 0.25 mm pixel
    /// (8–80 px), centres at seeded sub-pixel offsets; the raw
    /// marching-squares length is ~5 % long, the smoothed one within 2 %.
    #[test]
    fn disc_perimeter_within_two_percent() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut worst, mut raw_mean, mut k) = (0.0f64, 0.0, 0.0);
        for r_mm in 2..=20 {
            let r = r_mm as f64 / 0.25;
            for _ in 0..6 {
                let n = (2.0 * r) as usize + 8;
                let c = [
                    n as f64 / 2.0 + rng.random::<f64>(),
                    n as f64 / 2.0 + rng.random::<f64>(),
                ];
                let d = disc(r, c, n);
                let l = contour_length(d.view(), d.view(), SMOOTHING_ITERATIONS);
                let circ = 2.0 * std::f64::consts::PI * r;
                worst = worst.max((l.total / circ - 1.0).abs());
                assert_eq!(l.loops, 1);
                assert_eq!(
                    l.total, l.wetted,
                    "the whole boundary of an isolated disc is wall"
                );
                raw_mean += contour_length(d.view(), d.view(), 0).total / circ - 1.0;
                k += 1.0;
            }
        }
        assert!(worst < 0.02, "worst relative perimeter error {worst}");
        assert!(
            raw_mean / k > 0.04,
            "raw marching squares should be ~5 % long"
        );
    }

    /// A 2 × 2 block split into a left and right column: each column's
    /// wetted boundary leaves out the shared middle edge.
    #[test]
    fn shared_boundaries_are_not_wetted() {
        // 12 × 6 rectangle of airway; left half is the region.
        let airway = Array2::from_shape_fn((16, 10), |(i, j)| {
            (2..14).contains(&i) && (2..8).contains(&j)
        });
        let left = Array2::from_shape_fn((16, 10), |(i, j)| {
            (2..8).contains(&i) && (2..8).contains(&j)
        });
        let whole = contour_length(left.view(), left.view(), 0);
        let part = contour_length(left.view(), airway.view(), 0);
        // Raw polygon of a 6 × 6 block: sides of 5 px plus 4 corner cuts of √2/2.
        let expect = 4.0 * 5.0 + 4.0 * std::f64::consts::FRAC_1_SQRT_2;
        assert!((whole.total - expect).abs() < 1e-12, "{}", whole.total);
        assert_eq!(part.total, whole.total);
        // The shared side (5 px) and half of its two corner cuts are internal.
        let wetted = expect - 5.0 - 2.0 * 0.5 * std::f64::consts::FRAC_1_SQRT_2;
        assert!(
            (part.wetted - wetted).abs() < 1e-12,
            "{} vs {wetted}",
            part.wetted
        );
    }

    /// A ring has two loops; one pixel is a diamond of four half-diagonals;
    /// diagonal pixels are one 8-connected region.
    #[test]
    fn loops_of_small_images() {
        let ring = Array2::from_shape_fn((9, 9), |(i, j)| {
            let d = (i as f64 - 4.0).hypot(j as f64 - 4.0);
            (2.0..=3.5).contains(&d)
        });
        assert_eq!(loops(ring.view(), ring.view()).len(), 2);
        let mut one = Array2::from_elem((3, 3), false);
        one[[1, 1]] = true;
        let l = contour_length(one.view(), one.view(), 0);
        assert_eq!(l.loops, 1);
        assert!((l.total - 2.0 * std::f64::consts::SQRT_2).abs() < 1e-12);
        let mut diag = Array2::from_elem((4, 4), false);
        diag[[1, 1]] = true;
        diag[[2, 2]] = true;
        assert_eq!(loops(diag.view(), diag.view()).len(), 1);
        let empty = Array2::from_elem((4, 4), false);
        assert_eq!(
            contour_length(empty.view(), empty.view(), 10),
            ContourLength::default()
        );
    }
}
