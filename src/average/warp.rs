//! Backward warping of a slice image by a spline, and small image helpers.

use crate::register::Tps2;
use ndarray::{Array2, ArrayView2};

/// A fixed pixel grid of coronal slices: pixel `(ix, iz)` at
/// `(x0 + ix·pixel, z0 + iz·pixel)` mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grid {
    /// x of the first pixel centre, mm.
    pub x0_mm: f64,
    /// z of the first pixel centre, mm.
    pub z0_mm: f64,
    /// Pixel size, mm.
    pub pixel_mm: f64,
    /// Pixels along x.
    pub nx: usize,
    /// Pixels along z.
    pub nz: usize,
}

impl Grid {
    /// Position of pixel `(ix, iz)`, mm.
    pub fn position(&self, ix: f64, iz: f64) -> [f64; 2] {
        [
            self.x0_mm + ix * self.pixel_mm,
            self.z0_mm + iz * self.pixel_mm,
        ]
    }
}

/// One subject slice to warp: classes `[[ix, iz]]` on `grid`.
#[derive(Debug, Clone, Copy)]
pub struct SliceImage<'a> {
    /// Classes (0 background).
    pub classes: ArrayView2<'a, u8>,
    /// Its grid.
    pub grid: Grid,
}

/// `x.floor()` for |x| < 2⁵² without the libm call the baseline x86-64
/// target makes (no `roundsd` before SSE4.1): the same value.
#[inline]
fn floor(x: f64) -> f64 {
    let t = x as i64 as f64;
    if t > x { t - 1.0 } else { t }
}

/// Bilinear class sampling at a position in mm: airway when the summed
/// weight of non-zero classes is ≥ 0.5, then the class of largest weight.
pub fn sample(img: &SliceImage<'_>, p: [f64; 2]) -> u8 {
    let g = img.grid;
    let fx = (p[0] - g.x0_mm) / g.pixel_mm;
    let fz = (p[1] - g.z0_mm) / g.pixel_mm;
    if !(fx > -1.0 && fz > -1.0 && fx < g.nx as f64 && fz < g.nz as f64) {
        return 0;
    }
    let (bx, bz) = (floor(fx), floor(fz));
    // Four equal neighbours (most of a slice: tissue or the inside of a
    // passage) give that class whatever the weights: the same answer as
    // the weighted vote below, without it.
    let (i, k) = (bx as i64, bz as i64);
    if i >= 0 && k >= 0 && i + 1 < g.nx as i64 && k + 1 < g.nz as i64 {
        let (i, k) = (i as usize, k as usize);
        let c = img.classes[[i, k]];
        if img.classes[[i + 1, k]] == c
            && img.classes[[i, k + 1]] == c
            && img.classes[[i + 1, k + 1]] == c
        {
            return c.min(4);
        }
    }
    let (tx, tz) = (fx - bx, fz - bz);
    let mut w = [0.0f64; 5];
    for (dx, wx) in [(0, 1.0 - tx), (1, tx)] {
        for (dz, wz) in [(0, 1.0 - tz), (1, tz)] {
            let (ix, iz) = (bx as i64 + dx, bz as i64 + dz);
            if ix < 0 || iz < 0 || ix >= g.nx as i64 || iz >= g.nz as i64 {
                continue;
            }
            let c = img.classes[[ix as usize, iz as usize]].min(4) as usize;
            w[c] += wx * wz;
        }
    }
    if w[1] + w[2] + w[3] + w[4] < 0.5 {
        return 0;
    }
    let mut best = 1;
    for c in 2..5 {
        if w[c] > w[best] {
            best = c;
        }
    }
    best as u8
}

/// Which cells of the coarse lattice (`coarse[[a, b]]`: the mapped
/// positions of the lattice nodes, mm) can sample a non-zero class of
/// `img`: a cell's pixels interpolate its four corners bilinearly, so their
/// positions lie within the corners' bounding box, and [`sample`] at `f`
/// (pixel units) reads only pixels `⌊f⌋` and `⌊f⌋ + 1`. A cell whose box
/// misses the non-zero pixels' box grown by one pixel (and a safety margin
/// for rounding) samples only background. `None` when `img` is all
/// background. Skipping those cells leaves the warp unchanged, bit for bit.
fn live_cells(img: &SliceImage<'_>, coarse: &Array2<[f64; 2]>) -> Option<Array2<bool>> {
    let (mut lo, mut hi) = ([usize::MAX; 2], [0usize; 2]);
    for ((i, k), &c) in img.classes.indexed_iter() {
        if c != 0 {
            lo = [lo[0].min(i), lo[1].min(k)];
            hi = [hi[0].max(i), hi[1].max(k)];
        }
    }
    if lo[0] == usize::MAX {
        return None;
    }
    const MARGIN_PX: f64 = 0.01;
    let g = img.grid;
    let (na, nb) = coarse.dim();
    let cells = |n: usize| n.saturating_sub(1).max(1);
    Some(Array2::from_shape_fn((cells(na), cells(nb)), |(a, b)| {
        let (a1, b1) = ((a + 1).min(na - 1), (b + 1).min(nb - 1));
        let (mut fmin, mut fmax) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in [
            coarse[[a, b]],
            coarse[[a1, b]],
            coarse[[a, b1]],
            coarse[[a1, b1]],
        ] {
            let f = [(p[0] - g.x0_mm) / g.pixel_mm, (p[1] - g.z0_mm) / g.pixel_mm];
            for d in 0..2 {
                fmin[d] = fmin[d].min(f[d]);
                fmax[d] = fmax[d].max(f[d]);
            }
        }
        // A non-finite corner makes every pixel of its cell non-finite, which
        // samples background; `min`/`max` ignore NaN.
        (0..2).all(|d| {
            !(fmax[d] < lo[d] as f64 - 1.0 - MARGIN_PX || fmin[d] >= hi[d] as f64 + 1.0 + MARGIN_PX)
        })
    }))
}

/// Warps `img` onto `out`: output pixel `p` takes the class sampled at
/// `map(p)`. The map is evaluated every `step` pixels (and at the last row
/// and column) and bilinearly interpolated in between.
pub fn warp_classes(img: &SliceImage<'_>, out: &Grid, map: &Tps2, step: usize) -> Array2<u8> {
    let step = step.max(1);
    let nodes = |n: usize| -> Vec<usize> {
        let mut v: Vec<usize> = (0..n).step_by(step).collect();
        if *v.last().unwrap_or(&0) != n - 1 {
            v.push(n - 1);
        }
        v
    };
    let (xs, zs) = (nodes(out.nx), nodes(out.nz));
    let nodes: Vec<[f64; 2]> = xs
        .iter()
        .flat_map(|&x| zs.iter().map(move |&z| out.position(x as f64, z as f64)))
        .collect();
    let coarse = Array2::from_shape_vec((xs.len(), zs.len()), map.apply_many(&nodes))
        .expect("one mapped node per grid node");
    let mut res = Array2::<u8>::zeros((out.nx, out.nz));
    let Some(live) = live_cells(img, &coarse) else {
        return res; // an empty image
    };
    let mut ax = 0;
    for ix in 0..out.nx {
        while ax + 1 < xs.len() - 1 && xs[ax + 1] <= ix {
            ax += 1;
        }
        let (x0, x1) = (xs[ax], xs[(ax + 1).min(xs.len() - 1)]);
        let tx = if x1 > x0 {
            (ix - x0) as f64 / (x1 - x0) as f64
        } else {
            0.0
        };
        let mut bz = 0;
        for iz in 0..out.nz {
            while bz + 1 < zs.len() - 1 && zs[bz + 1] <= iz {
                bz += 1;
            }
            let (z0, z1) = (zs[bz], zs[(bz + 1).min(zs.len() - 1)]);
            let tz = if z1 > z0 {
                (iz - z0) as f64 / (z1 - z0) as f64
            } else {
                0.0
            };
            if !live[[ax, bz]] {
                continue; // maps off the image's classes: background
            }
            let b1 = (bz + 1).min(zs.len() - 1);
            let a1 = (ax + 1).min(xs.len() - 1);
            let q = |d: usize| {
                (1.0 - tx) * (1.0 - tz) * coarse[[ax, bz]][d]
                    + tx * (1.0 - tz) * coarse[[a1, bz]][d]
                    + (1.0 - tx) * tz * coarse[[ax, b1]][d]
                    + tx * tz * coarse[[a1, b1]][d]
            };
            res[[ix, iz]] = sample(img, [q(0), q(1)]);
        }
    }
    res
}

/// Least-squares rigid map (rotation, translation) from `from` to `to`:
/// `(R as rows, t)` with `to ≈ R from + t`; `None` for fewer than two points.
pub fn rigid(from: &[[f64; 2]], to: &[[f64; 2]]) -> Option<([[f64; 2]; 2], [f64; 2])> {
    if from.len() < 2 || from.len() != to.len() {
        return None;
    }
    let n = from.len() as f64;
    let mean = |p: &[[f64; 2]]| {
        let s = p.iter().fold([0.0, 0.0], |s, q| [s[0] + q[0], s[1] + q[1]]);
        [s[0] / n, s[1] / n]
    };
    let (cf, ct) = (mean(from), mean(to));
    let (mut a, mut b) = (0.0, 0.0);
    for (f, t) in from.iter().zip(to) {
        let (fx, fz) = (f[0] - cf[0], f[1] - cf[1]);
        let (tx, tz) = (t[0] - ct[0], t[1] - ct[1]);
        a += fx * tx + fz * tz;
        b += fx * tz - fz * tx;
    }
    let ang = b.atan2(a);
    let (c, s) = (ang.cos(), ang.sin());
    let r = [[c, -s], [s, c]];
    let t = [
        ct[0] - (c * cf[0] - s * cf[1]),
        ct[1] - (s * cf[0] + c * cf[1]),
    ];
    Some((r, t))
}

/// Separable Gaussian filter of σ `sigma_px` pixels (kernel radius 3σ, zero outside).
pub fn gaussian(img: &Array2<f32>, sigma_px: f64) -> Array2<f32> {
    let r = (3.0 * sigma_px).ceil() as i64;
    let k: Vec<f64> = (-r..=r)
        .map(|d| (-(d * d) as f64 / (2.0 * sigma_px * sigma_px)).exp())
        .collect();
    let ks: f64 = k.iter().sum();
    let (nx, nz) = img.dim();
    let pass = |src: &Array2<f32>, along_x: bool| {
        Array2::from_shape_fn((nx, nz), |(i, j)| {
            let mut acc = 0.0;
            for (o, w) in k.iter().enumerate() {
                let d = o as i64 - r;
                let (a, b) = if along_x {
                    (i as i64 + d, j as i64)
                } else {
                    (i as i64, j as i64 + d)
                };
                if a >= 0 && b >= 0 && (a as usize) < nx && (b as usize) < nz {
                    acc += w * src[[a as usize, b as usize]] as f64;
                }
            }
            (acc / ks) as f32
        })
    };
    pass(&pass(img, true), false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize) -> Grid {
        Grid {
            x0_mm: -(n as f64 - 1.0) / 8.0,
            z0_mm: -(n as f64 - 1.0) / 8.0,
            pixel_mm: 0.25,
            nx: n,
            nz: n,
        }
    }

    /// The weighted vote of [`sample`] without its shortcut.
    fn sample_by_vote(img: &SliceImage<'_>, p: [f64; 2]) -> u8 {
        let g = img.grid;
        let fx = (p[0] - g.x0_mm) / g.pixel_mm;
        let fz = (p[1] - g.z0_mm) / g.pixel_mm;
        if !(fx > -1.0 && fz > -1.0 && fx < g.nx as f64 && fz < g.nz as f64) {
            return 0;
        }
        let (bx, bz) = (fx.floor(), fz.floor());
        let (tx, tz) = (fx - bx, fz - bz);
        let mut w = [0.0f64; 5];
        for (dx, wx) in [(0, 1.0 - tx), (1, tx)] {
            for (dz, wz) in [(0, 1.0 - tz), (1, tz)] {
                let (ix, iz) = (bx as i64 + dx, bz as i64 + dz);
                if ix < 0 || iz < 0 || ix >= g.nx as i64 || iz >= g.nz as i64 {
                    continue;
                }
                w[img.classes[[ix as usize, iz as usize]].min(4) as usize] += wx * wz;
            }
        }
        if w[1] + w[2] + w[3] + w[4] < 0.5 {
            return 0;
        }
        (1..5).fold(1, |b, c| if w[c] > w[b] { c } else { b }) as u8
    }

    #[test]
    fn the_equal_neighbour_shortcut_gives_the_vote() {
        let g = grid(23);
        // Blocks of equal classes (values up to 6, clamped to 4) with edges.
        let img = Array2::from_shape_fn((23, 23), |(i, j)| ((i / 4 + 2 * (j / 3)) % 7) as u8);
        let s = SliceImage {
            classes: img.view(),
            grid: g,
        };
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        let mut unit = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let span = 23.0 * 0.25 + 1.0;
        for _ in 0..200_000 {
            let p = [g.x0_mm - 0.5 + span * unit(), g.z0_mm - 0.5 + span * unit()];
            assert_eq!(sample(&s, p), sample_by_vote(&s, p), "{p:?}");
        }
    }

    #[test]
    fn identity_warp_reproduces_the_image() {
        let g = grid(41);
        let img = Array2::from_shape_fn((41, 41), |(i, j)| {
            if (i * 7 + j * 3) % 5 == 0 {
                (i % 4 + 1) as u8
            } else {
                0
            }
        });
        let s = SliceImage {
            classes: img.view(),
            grid: g,
        };
        let id = Tps2::affine([0.0, 0.0], [[1.0, 0.0], [0.0, 1.0]]);
        assert_eq!(warp_classes(&s, &g, &id, 4), img);
    }

    #[test]
    fn translation_by_whole_pixels_shifts_the_image() {
        let g = grid(41);
        let img = Array2::from_shape_fn((41, 41), |(i, j)| {
            u8::from((10..20).contains(&i) && (5..30).contains(&j))
        });
        let s = SliceImage {
            classes: img.view(),
            grid: g,
        };
        // Backward map p ↦ p + (0.5 mm, 0): output = input shifted by −2 px in x.
        let t = Tps2::affine([0.5, 0.0], [[1.0, 0.0], [0.0, 1.0]]);
        let w = warp_classes(&s, &g, &t, 4);
        for i in 0..39 {
            for j in 0..41 {
                assert_eq!(w[[i, j]], img[[i + 2, j]], "at {i},{j}");
            }
        }
    }

    /// Cells that map off the image's classes are skipped: at step 1 the
    /// warp still equals its definition, the class sampled at the mapped
    /// position of every pixel, for a small blob under a bent map.
    #[test]
    fn skipping_cells_off_the_classes_leaves_the_warp_as_defined() {
        let src = vec![
            [-6.0, -6.0],
            [6.0, -6.0],
            [6.0, 6.0],
            [-6.0, 6.0],
            [1.0, 0.5],
        ];
        let dst = vec![
            [-6.5, -5.2],
            [6.4, -6.3],
            [5.1, 6.6],
            [-6.2, 5.7],
            [2.2, -0.4],
        ];
        let map = Tps2::fit(&src, &dst, 0.0).unwrap();
        let g = grid(61);
        let img = Array2::from_shape_fn((61, 61), |(i, j)| {
            let p = g.position(i as f64, j as f64);
            let d2 = (p[0] - 2.0).powi(2) + (p[1] + 1.0).powi(2);
            if d2 < 1.0 { 2 } else { u8::from(d2 < 2.5) }
        });
        let s = SliceImage {
            classes: img.view(),
            grid: g,
        };
        let warped = warp_classes(&s, &g, &map, 1);
        let defined = Array2::from_shape_fn((61, 61), |(i, j)| {
            sample(&s, map.apply(g.position(i as f64, j as f64)))
        });
        assert_eq!(warped, defined);
        assert!(warped.iter().filter(|c| **c == 2).count() > 20);
        // Most of the lattice is skipped (step 4: 16 x 16 cells).
        let nodes: Vec<usize> = (0..61).step_by(4).collect();
        let coarse = Array2::from_shape_fn((nodes.len(), nodes.len()), |(a, b)| {
            map.apply(g.position(nodes[a] as f64, nodes[b] as f64))
        });
        let live = live_cells(&s, &coarse).unwrap();
        let n_live = live.iter().filter(|l| **l).count();
        assert!(
            n_live > 0 && n_live * 4 < live.len(),
            "{n_live} of {} live",
            live.len()
        );
        let empty = Array2::<u8>::zeros((61, 61));
        let e = SliceImage {
            classes: empty.view(),
            grid: g,
        };
        assert!(live_cells(&e, &coarse).is_none());
        assert_eq!(warp_classes(&e, &g, &map, 4), empty);
    }

    #[test]
    fn coarse_lattice_matches_exact_evaluation_of_a_smooth_spline() {
        // A spline through displaced control points; compare the coarse
        // (step 4) and exact (step 1) warps of a disc.
        let src = vec![
            [-4.0, -4.0],
            [4.0, -4.0],
            [4.0, 4.0],
            [-4.0, 4.0],
            [0.0, 0.0],
            [2.0, -1.0],
        ];
        let dst = vec![
            [-4.3, -3.8],
            [4.2, -4.1],
            [3.7, 4.4],
            [-4.1, 3.9],
            [0.4, -0.3],
            [2.1, -1.5],
        ];
        let map = Tps2::fit(&src, &dst, 0.0).unwrap();
        let g = grid(61);
        let img = Array2::from_shape_fn((61, 61), |(i, j)| {
            let p = g.position(i as f64, j as f64);
            u8::from(p[0] * p[0] + p[1] * p[1] < 36.0)
        });
        let s = SliceImage {
            classes: img.view(),
            grid: g,
        };
        let exact = warp_classes(&s, &g, &map, 1);
        let coarse = warp_classes(&s, &g, &map, 4);
        let differ = exact
            .iter()
            .zip(coarse.iter())
            .filter(|(a, b)| a != b)
            .count();
        let area = exact.iter().filter(|c| **c > 0).count();
        assert!(area > 1000);
        assert!(differ * 200 < area, "{differ} of {area} pixels differ");
    }

    #[test]
    fn rigid_fit_recovers_a_rotation() {
        let from = vec![[0.0, 0.0], [3.0, 0.0], [0.0, 2.0], [1.0, 1.0]];
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        let to: Vec<_> = from
            .iter()
            .map(|p| [c * p[0] - s * p[1] + 1.0, s * p[0] + c * p[1] - 2.0])
            .collect();
        let (r, t) = rigid(&from, &to).unwrap();
        assert!((r[0][0] - c).abs() < 1e-12 && (r[1][0] - s).abs() < 1e-12);
        assert!((t[0] - 1.0).abs() < 1e-12 && (t[1] + 2.0).abs() < 1e-12);
    }

    #[test]
    fn fast_floor_is_floor() {
        for i in -40_000..40_000 {
            for x in [
                i as f64 / 37.0,
                i as f64 * 0.25,
                -0.0,
                1e-300,
                -1e-300,
                4e15 + 0.5,
            ] {
                assert_eq!(
                    floor(x).to_bits() & !(1 << 63),
                    x.floor().to_bits() & !(1 << 63),
                    "{x}"
                );
                assert_eq!(floor(x), x.floor(), "{x}");
            }
        }
    }
}
