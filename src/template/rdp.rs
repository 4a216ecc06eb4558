//! Ramer–Douglas–Peucker polyline simplification (Ramer 1972; Douglas &
//! Peucker 1973; paper, *Matching procedure*, Fig. 12): the vertices kept
//! are the template's control points.

/// Distance from `p` to the segment `a`–`b`.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let d = [b[0] - a[0], b[1] - a[1]];
    let l2 = d[0] * d[0] + d[1] * d[1];
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let q = [a[0] + t * d[0], a[1] + t * d[1]];
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()
}

/// Indices of the vertices of `line` kept by RDP with tolerance `epsilon`
/// (same units as the points), first and last always included, in order.
/// A closed curve is passed with its first point repeated at the end.
/// Iterative (no recursion depth limit); ties go to the first farthest point.
pub fn simplify(line: &[[f64; 2]], epsilon: f64) -> Vec<usize> {
    let n = line.len();
    if n <= 2 {
        return (0..n).collect();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((s, e)) = stack.pop() {
        let (mut best, mut dmax) = (0, -1.0);
        for i in s + 1..e {
            let d = segment_distance(line[i], line[s], line[e]);
            if d > dmax {
                dmax = d;
                best = i;
            }
        }
        if dmax > epsilon {
            keep[best] = true;
            stack.push((s, best));
            stack.push((best, e));
        }
    }
    (0..n).filter(|&i| keep[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_line_keeps_its_ends() {
        let l: Vec<_> = (0..20).map(|i| [i as f64, 2.0 * i as f64]).collect();
        assert_eq!(simplify(&l, 0.1), vec![0, 19]);
    }

    #[test]
    fn corner_is_kept_and_noise_below_epsilon_dropped() {
        // An L with 0.2 noise: one corner at index 10.
        let mut l: Vec<[f64; 2]> = (0..=10).map(|i| [i as f64, 0.0]).collect();
        l.extend((1..=10).map(|i| [10.0, i as f64]));
        l[5][1] = 0.2;
        assert_eq!(simplify(&l, 0.5), vec![0, 10, 20]);
        // With a smaller ε the bump is kept too.
        assert_eq!(simplify(&l, 0.17), vec![0, 5, 10, 20]);
    }

    #[test]
    fn every_dropped_vertex_is_within_epsilon() {
        let l: Vec<_> = (0..200)
            .map(|i| {
                let t = i as f64 * 0.05;
                [t * 3.0, (t * 1.7).sin() * 4.0 + (t * 5.1).cos()]
            })
            .collect();
        for eps in [0.05, 0.5, 2.0] {
            let k = simplify(&l, eps);
            for w in k.windows(2) {
                for i in w[0]..w[1] {
                    assert!(segment_distance(l[i], l[w[0]], l[w[1]]) <= eps + 1e-12);
                }
            }
        }
        assert!(simplify(&l, 0.05).len() > simplify(&l, 2.0).len());
    }
}
