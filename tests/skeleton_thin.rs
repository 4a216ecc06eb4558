//! Thinning: Zhang–Suen against a straightforward reference implementation,
//! scikit-image's skeleton of the horse, and the invariants of a skeleton.

mod common;

use ndarray::Array2;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rhinomorph::io::{ReadLimits, pbm};
use rhinomorph::skeleton::{Method, thin};

/// Zhang & Suen (1984) written out as in the paper: `img[row][col]`, the
/// neighbours P2..P9 named, both subiterations marking then deleting,
/// repeated until an iteration deletes nothing. Outside the image = 0.
fn reference_zhang_suen(img: &Array2<bool>) -> Array2<bool> {
    let (w, h) = img.dim();
    let mut a: Vec<Vec<u8>> = (0..h)
        .map(|r| (0..w).map(|c| img[[c, r]] as u8).collect())
        .collect();
    let px = |a: &Vec<Vec<u8>>, r: isize, c: isize| -> u8 {
        if r < 0 || c < 0 || r >= h as isize || c >= w as isize {
            0
        } else {
            a[r as usize][c as usize]
        }
    };
    loop {
        let mut changed = false;
        for step in 0..2 {
            let mut marked = Vec::new();
            for r in 0..h as isize {
                for c in 0..w as isize {
                    if px(&a, r, c) == 0 {
                        continue;
                    }
                    let p2 = px(&a, r - 1, c);
                    let p3 = px(&a, r - 1, c + 1);
                    let p4 = px(&a, r, c + 1);
                    let p5 = px(&a, r + 1, c + 1);
                    let p6 = px(&a, r + 1, c);
                    let p7 = px(&a, r + 1, c - 1);
                    let p8 = px(&a, r, c - 1);
                    let p9 = px(&a, r - 1, c - 1);
                    let seq = [p2, p3, p4, p5, p6, p7, p8, p9, p2];
                    let b: u8 = seq[..8].iter().sum();
                    let transitions = seq.windows(2).filter(|x| x[0] == 0 && x[1] == 1).count();
                    let ok = if step == 0 {
                        p2 * p4 * p6 == 0 && p4 * p6 * p8 == 0
                    } else {
                        p2 * p4 * p8 == 0 && p2 * p6 * p8 == 0
                    };
                    if (2..=6).contains(&b) && transitions == 1 && ok {
                        marked.push((r as usize, c as usize));
                    }
                }
            }
            for &(r, c) in &marked {
                a[r][c] = 0;
            }
            changed |= !marked.is_empty();
        }
        if !changed {
            break;
        }
    }
    Array2::from_shape_fn((w, h), |(c, r)| a[r][c] == 1)
}

/// 8-connected components of a binary image.
fn components(img: &Array2<bool>) -> usize {
    let (w, h) = img.dim();
    let mut seen = Array2::from_elem((w, h), false);
    let mut n = 0;
    for start in img.indexed_iter().filter(|(_, v)| **v).map(|(p, _)| p) {
        if seen[start] {
            continue;
        }
        n += 1;
        let mut stack = vec![start];
        seen[start] = true;
        while let Some((i, j)) = stack.pop() {
            for di in -1isize..=1 {
                for dj in -1isize..=1 {
                    let (a, b) = (i as isize + di, j as isize + dj);
                    if a >= 0 && b >= 0 && (a as usize) < w && (b as usize) < h {
                        let q = (a as usize, b as usize);
                        if img[q] && !seen[q] {
                            seen[q] = true;
                            stack.push(q);
                        }
                    }
                }
            }
        }
    }
    n
}

/// A seeded random test image: noise of some density, or blobs (noise
/// dilated a few times), so that both thin and thick shapes occur.
fn random_image(w: usize, h: usize, seed: u64, density: f64, blobs: bool) -> Array2<bool> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut img = Array2::from_shape_fn((w, h), |_| rng.random::<f64>() < density);
    if blobs {
        for _ in 0..2 {
            let prev = img.clone();
            img = Array2::from_shape_fn((w, h), |(i, j)| {
                let mut k = 0;
                for di in -1isize..=1 {
                    for dj in -1isize..=1 {
                        let (a, b) = (i as isize + di, j as isize + dj);
                        if a >= 0
                            && b >= 0
                            && (a as usize) < w
                            && (b as usize) < h
                            && prev[[a as usize, b as usize]]
                        {
                            k += 1;
                        }
                    }
                }
                k >= 3
            });
        }
    }
    img
}

fn image_strategy() -> impl Strategy<Value = Array2<bool>> {
    (
        1usize..40,
        1usize..40,
        any::<u64>(),
        0.05f64..0.95,
        any::<bool>(),
    )
        .prop_map(|(w, h, s, d, b)| random_image(w, h, s, d, b))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn zhang_suen_matches_the_reference(img in image_strategy()) {
        prop_assert_eq!(thin(img.view(), Method::ZhangSuen), reference_zhang_suen(&img));
    }

    #[test]
    fn skeleton_is_inside_and_idempotent(img in image_strategy()) {
        for method in [Method::Skimage, Method::ZhangSuen] {
            let s = thin(img.view(), method);
            prop_assert!(s.iter().zip(img.iter()).all(|(&a, &b)| !a || b), "{:?} outside input", method);
            prop_assert_eq!(&thin(s.view(), method), &s, "{:?} not idempotent", method);
        }
    }

    #[test]
    fn skimage_keeps_the_components(img in image_strategy()) {
        let s = thin(img.view(), Method::Skimage);
        prop_assert_eq!(components(&s), components(&img));
    }
}

fn horse(name: &str) -> Option<Array2<bool>> {
    let p = common::shared(&format!("reference-data/skimage-horse/{name}"))?;
    Some(pbm::read(&p, &ReadLimits::default()).unwrap().data)
}

#[test]
fn skimage_reproduces_the_horse_skeleton_bit_for_bit() {
    let (Some(h), Some(expected)) = (horse("horse.pbm"), horse("horse_skeletonize.pbm")) else {
        return;
    };
    assert_eq!(h.dim(), (400, 328));
    assert_eq!(h.iter().filter(|&&b| b).count(), 43_412);
    let s = thin(h.view(), Method::Skimage);
    let differ = s
        .iter()
        .zip(expected.iter())
        .filter(|(a, b)| a != b)
        .count();
    assert_eq!(differ, 0, "{differ} pixels differ from scikit-image");
    assert_eq!(s.iter().filter(|&&b| b).count(), 1_197);
}

#[test]
fn zhang_suen_on_the_horse_matches_the_reference() {
    let Some(h) = horse("horse.pbm") else { return };
    let s = thin(h.view(), Method::ZhangSuen);
    assert_eq!(s, reference_zhang_suen(&h));
    let n = s.iter().filter(|&&b| b).count();
    eprintln!("zhang-suen horse skeleton: {n} pixels");
    // The classic algorithm keeps staircase pixels that scikit-image removes.
    assert!(n > 1_197, "{n}");
}
