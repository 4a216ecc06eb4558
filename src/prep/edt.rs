//! Exact Euclidean distance transform with anisotropic spacing.
//!
//! Felzenszwalb & Huttenlocher, "Distance Transforms of Sampled Functions",
//! Theory of Computing 8:415–428 (2012): the squared distance is separable, so
//! one pass per axis computes the lower envelope of parabolas
//! `f(q) + (s·(p − q))²` along every line, with `s` the spacing of that axis in
//! mm. The result is exact (no chamfer approximation) for any spacing.
//!
//! Array contract: `features` is a `bool` volume indexed `[[i, j, k]]`;
//! the output holds, for every voxel, the squared distance in mm² to the
//! nearest `true` voxel (`f64::INFINITY` when there is none). Serial kernel.

use ndarray::{Array3, ArrayViewMut1, Axis};

/// Squared Euclidean distance (mm²) from every voxel to the nearest feature voxel.
pub fn squared_edt(features: &Array3<bool>, spacing_mm: [f64; 3]) -> Array3<f64> {
    let mut d = features.mapv(|f| if f { 0.0 } else { f64::INFINITY });
    let n_max = *features.shape().iter().max().unwrap_or(&0);
    let mut scratch = Scratch::new(n_max);
    for (axis, &s) in spacing_mm.iter().enumerate() {
        let s2 = s * s;
        for lane in d.lanes_mut(Axis(axis)) {
            transform_line(lane, s2, &mut scratch);
        }
    }
    d
}

/// Euclidean distance (mm) from every voxel to the nearest feature voxel.
pub fn edt(features: &Array3<bool>, spacing_mm: [f64; 3]) -> Array3<f64> {
    squared_edt(features, spacing_mm).mapv_into(f64::sqrt)
}

struct Scratch {
    f: Vec<f64>,
    v: Vec<usize>,
    z: Vec<f64>,
}

impl Scratch {
    fn new(n: usize) -> Self {
        Self {
            f: vec![0.0; n],
            v: vec![0; n],
            z: vec![0.0; n + 1],
        }
    }
}

/// One 1-D pass: `line[p] ← min_q line[q] + s2·(p − q)²`.
fn transform_line(mut line: ArrayViewMut1<f64>, s2: f64, sc: &mut Scratch) {
    let n = line.len();
    if n == 0 {
        return;
    }
    for (dst, src) in sc.f.iter_mut().zip(line.iter()) {
        *dst = *src;
    }
    let f = &sc.f[..n];
    // Lower envelope over the finite samples only.
    let mut k: isize = -1;
    for q in 0..n {
        if !f[q].is_finite() {
            continue;
        }
        loop {
            if k < 0 {
                k = 0;
                sc.v[0] = q;
                sc.z[0] = f64::NEG_INFINITY;
                sc.z[1] = f64::INFINITY;
                break;
            }
            let vk = sc.v[k as usize];
            // Intersection of the parabolas rooted at q and vk.
            let s = ((f[q] + s2 * (q * q) as f64) - (f[vk] + s2 * (vk * vk) as f64))
                / (2.0 * s2 * (q as f64 - vk as f64));
            if s <= sc.z[k as usize] {
                k -= 1;
                continue;
            }
            k += 1;
            sc.v[k as usize] = q;
            sc.z[k as usize] = s;
            sc.z[k as usize + 1] = f64::INFINITY;
            break;
        }
    }
    if k < 0 {
        return; // no feature on this line: stays infinite
    }
    let mut j = 0usize;
    for p in 0..n {
        while sc.z[j + 1] < p as f64 {
            j += 1;
        }
        let q = sc.v[j];
        let dp = p as f64 - q as f64;
        line[p] = f[q] + s2 * dp * dp;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(features: &Array3<bool>, s: [f64; 3]) -> Array3<f64> {
        let pts: Vec<[usize; 3]> = features
            .indexed_iter()
            .filter(|(_, f)| **f)
            .map(|(i, _)| [i.0, i.1, i.2])
            .collect();
        Array3::from_shape_fn(features.dim(), |(i, j, k)| {
            pts.iter()
                .map(|p| {
                    let d = [
                        (p[0] as f64 - i as f64) * s[0],
                        (p[1] as f64 - j as f64) * s[1],
                        (p[2] as f64 - k as f64) * s[2],
                    ];
                    d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
                })
                .fold(f64::INFINITY, f64::min)
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn equals_brute_force_on_random_anisotropic_volumes(
            dims in (1usize..9, 1usize..9, 1usize..7),
            density in 0.0f64..0.3,
            seed in any::<u64>(),
            s in (0.3f64..2.0, 0.3f64..2.0, 0.5f64..3.0),
        ) {
            use rand::{RngExt, SeedableRng};
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let f = Array3::from_shape_fn(dims, |_| rng.random::<f64>() < density);
            let sp = [s.0, s.1, s.2];
            let fast = squared_edt(&f, sp);
            let slow = brute(&f, sp);
            for (a, b) in fast.iter().zip(slow.iter()) {
                prop_assert!((a == b) || (a - b).abs() <= 1e-9 * b.max(1.0), "{a} vs {b}");
            }
        }
    }

    #[test]
    fn single_point_gives_anisotropic_distances() {
        let mut f = Array3::from_elem((5, 5, 5), false);
        f[[2, 2, 2]] = true;
        let d = edt(&f, [0.5, 1.0, 2.0]);
        assert_eq!(d[[2, 2, 2]], 0.0);
        assert_eq!(d[[4, 2, 2]], 1.0);
        assert_eq!(d[[2, 4, 2]], 2.0);
        assert_eq!(d[[2, 2, 4]], 4.0);
        assert!((d[[3, 3, 3]] - (0.25f64 + 1.0 + 4.0).sqrt()).abs() < 1e-12);
        let none = edt(&Array3::from_elem((2, 2, 2), false), [1.0; 3]);
        assert!(none.iter().all(|v| v.is_infinite()));
    }
}
