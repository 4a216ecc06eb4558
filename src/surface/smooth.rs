//! Taubin λ|μ smoothing (G. Taubin, "A signal processing approach to fair
//! surface design", SIGGRAPH 1995): alternating a shrinking Laplacian step
//! (factor λ > 0) and an inflating one (μ < −λ), a low-pass filter that does
//! not shrink the surface the way plain Laplacian smoothing does.
//!
//! Umbrella operator with uniform weights over each vertex's edge
//! neighbours. Vertices can be held to a plane: a vertex flagged with plane
//! `k` only moves within `y = planes[k]` (the planar inlet and outlet caps),
//! and every other vertex is kept strictly between the lowest and highest
//! plane. After each λ|μ pair the enclosed volume is measured; when it has
//! changed by more than `max_volume_change` (a fraction) from the start the
//! last pair is undone and smoothing stops. Serial kernel.

/// What smoothing did.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SmoothReport {
    /// λ|μ pairs applied (≤ the requested number).
    pub iterations: usize,
    /// Enclosed volume before, mm³.
    pub volume_before_mm3: f64,
    /// Enclosed volume after, mm³.
    pub volume_after_mm3: f64,
    /// Whether the volume limit stopped smoothing early.
    pub stopped_by_volume: bool,
}

/// Unique edge neighbours of every vertex.
pub fn neighbours(n: usize, faces: &[[u32; 3]]) -> Vec<Vec<u32>> {
    let mut nb: Vec<Vec<u32>> = vec![Vec::new(); n];
    for t in faces {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            nb[a as usize].push(b);
            nb[b as usize].push(a);
        }
    }
    for v in &mut nb {
        v.sort_unstable();
        v.dedup();
    }
    nb
}

/// Signed volume (mm³) of triangles over `vertices` (about their centroid).
pub fn signed_volume(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> f64 {
    let n = vertices.len().max(1) as f64;
    let mut c = [0.0; 3];
    for v in vertices {
        for a in 0..3 {
            c[a] += v[a] / n;
        }
    }
    let mut six = 0.0;
    for t in faces {
        let [a, b, d] = t.map(|i| {
            let v = vertices[i as usize];
            [v[0] - c[0], v[1] - c[1], v[2] - c[2]]
        });
        six += a[0] * (b[1] * d[2] - b[2] * d[1])
            + a[1] * (b[2] * d[0] - b[0] * d[2])
            + a[2] * (b[0] * d[1] - b[1] * d[0]);
    }
    six / 6.0
}

/// Taubin-smooths `vertices` in place. `plane_of[v]` = `Some(k)` holds
/// vertex `v` on `y = planes[k]` (see the module docs).
#[allow(clippy::too_many_arguments)]
pub fn taubin(
    vertices: &mut [[f64; 3]],
    faces: &[[u32; 3]],
    plane_of: &[Option<usize>],
    planes: &[f64],
    lambda: f64,
    mu: f64,
    iterations: usize,
    max_volume_change: f64,
) -> SmoothReport {
    let nb = neighbours(vertices.len(), faces);
    let v0 = signed_volume(vertices, faces);
    let (ylo, yhi) = planes
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &y| {
            (l.min(y), h.max(y))
        });
    let inset = 1e-6 * (yhi - ylo).abs().max(1.0);
    let mut done = 0;
    let mut stopped = false;
    let mut scratch = vertices.to_vec();
    for _ in 0..iterations {
        let before = vertices.to_vec();
        for f in [lambda, mu] {
            for (i, nbrs) in nb.iter().enumerate() {
                let p = vertices[i];
                if nbrs.is_empty() {
                    scratch[i] = p;
                    continue;
                }
                let mut m = [0.0; 3];
                for &j in nbrs {
                    let q = vertices[j as usize];
                    for a in 0..3 {
                        m[a] += q[a];
                    }
                }
                let k = nbrs.len() as f64;
                let mut np = [0, 1, 2].map(|a| p[a] + f * (m[a] / k - p[a]));
                match plane_of[i] {
                    Some(pl) => np[1] = planes[pl],
                    None if planes.len() >= 2 => np[1] = np[1].clamp(ylo + inset, yhi - inset),
                    None => {}
                }
                scratch[i] = np;
            }
            vertices.copy_from_slice(&scratch);
        }
        let v = signed_volume(vertices, faces);
        if (v / v0 - 1.0).abs() > max_volume_change {
            vertices.copy_from_slice(&before);
            stopped = true;
            break;
        }
        done += 1;
    }
    SmoothReport {
        iterations: done,
        volume_before_mm3: v0,
        volume_after_mm3: signed_volume(vertices, faces),
        stopped_by_volume: stopped,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::marching::iso_surface;
    use crate::volume::Geometry;
    use ndarray::Array3;

    fn ball_mask(r: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let n = (2.0 * r) as usize + 5;
        let c = n as f64 / 2.0;
        let vol = Array3::from_shape_fn((n, n, n), |(i, j, k)| {
            let d =
                ((i as f64 - c).powi(2) + (j as f64 - c).powi(2) + (k as f64 - c).powi(2)).sqrt();
            if d <= r { 1.0 } else { 0.0 }
        });
        let m = iso_surface(&vol, &g, 0.5).unwrap();
        (m.vertices().to_vec(), m.faces().to_vec())
    }

    #[test]
    fn taubin_keeps_the_volume_where_laplacian_shrinks_it() {
        let (v, f) = ball_mask(8.0);
        let free = vec![None; v.len()];
        let mut t = v.clone();
        let r = taubin(&mut t, &f, &free, &[], 0.5, -0.53, 20, 1.0);
        let mut l = v.clone();
        let rl = taubin(&mut l, &f, &free, &[], 0.5, 0.0, 20, 1.0);
        let taubin_change = (r.volume_after_mm3 / r.volume_before_mm3 - 1.0).abs();
        let laplace_change = (rl.volume_after_mm3 / rl.volume_before_mm3 - 1.0).abs();
        assert_eq!(r.iterations, 20);
        assert!(
            taubin_change < 0.02,
            "Taubin changed the volume by {taubin_change}"
        );
        assert!(
            laplace_change > 0.05,
            "Laplacian only shrank by {laplace_change}"
        );
        // Smoothing makes the staircase rounder: the spread of vertex radii falls.
        let spread = |v: &[[f64; 3]]| {
            let c = v
                .iter()
                .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]])
                .map(|s| s / v.len() as f64);
            let r: Vec<f64> = v
                .iter()
                .map(|p| {
                    ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt()
                })
                .collect();
            let m = r.iter().sum::<f64>() / r.len() as f64;
            (r.iter().map(|x| (x - m).powi(2)).sum::<f64>() / r.len() as f64).sqrt()
        };
        assert!(
            spread(&t) < 0.6 * spread(&v),
            "{} vs {}",
            spread(&t),
            spread(&v)
        );
    }

    #[test]
    fn the_volume_limit_undoes_the_last_pair_and_planes_hold() {
        let (v, f) = ball_mask(6.0);
        let free = vec![None; v.len()];
        let mut l = v.clone();
        // Plain Laplacian with a 2 % limit stops early, within the limit.
        let r = taubin(&mut l, &f, &free, &[], 0.5, 0.0, 50, 0.02);
        assert!(r.stopped_by_volume && r.iterations < 50, "{r:?}");
        assert!((r.volume_after_mm3 / r.volume_before_mm3 - 1.0).abs() <= 0.02);
        // Vertices held to the plane y = 5 stay on it.
        let ymid = 5.0;
        let held: Vec<Option<usize>> = v.iter().map(|p| (p[1] < ymid).then_some(0)).collect();
        let mut h: Vec<[f64; 3]> = v
            .iter()
            .map(|p| if p[1] < ymid { [p[0], ymid, p[2]] } else { *p })
            .collect();
        let r = taubin(
            &mut h,
            &f,
            &held,
            &[ymid, 1e9],
            0.5,
            -0.53,
            5,
            f64::INFINITY,
        );
        assert_eq!(r.iterations, 5);
        for (p, k) in h.iter().zip(&held) {
            if k.is_some() {
                assert_eq!(p[1], ymid);
            }
        }
    }
}
