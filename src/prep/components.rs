//! Connected components of a binary volume (6- or 26-connectivity), by a
//! breadth-first flood fill. Components are numbered 1, 2, … in order of their
//! first voxel in file order, so the numbering is deterministic.

use ndarray::Array3;
use std::collections::VecDeque;

/// Voxel adjacency.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Connectivity {
    /// Faces only.
    Six,
    /// Faces, edges and corners.
    TwentySix,
}

/// Component labels (0 = background) and each component's voxel count
/// (`sizes[c - 1]` for component `c`).
#[derive(Debug, Clone, PartialEq)]
pub struct Components {
    /// Label per voxel.
    pub labels: Array3<u32>,
    /// Voxels per component.
    pub sizes: Vec<usize>,
}

impl Components {
    /// Label of the largest component (ties: the lower label), if any.
    pub fn largest(&self) -> Option<u32> {
        let mut best: Option<(usize, u32)> = None;
        for (i, &s) in self.sizes.iter().enumerate() {
            if best.is_none_or(|(bs, _)| s > bs) {
                best = Some((s, i as u32 + 1));
            }
        }
        best.map(|b| b.1)
    }
    /// Mask of the components for which `keep(label, size)` is true.
    pub fn select(&self, keep: impl Fn(u32, usize) -> bool) -> Array3<bool> {
        let flags: Vec<bool> = (0..self.sizes.len())
            .map(|i| keep(i as u32 + 1, self.sizes[i]))
            .collect();
        self.labels.mapv(|l| l > 0 && flags[l as usize - 1])
    }
}

fn offsets(c: Connectivity) -> Vec<[isize; 3]> {
    let mut v = Vec::new();
    for a in -1isize..=1 {
        for b in -1isize..=1 {
            for d in -1isize..=1 {
                let n = a.abs() + b.abs() + d.abs();
                if n == 0 || (c == Connectivity::Six && n > 1) {
                    continue;
                }
                v.push([a, b, d]);
            }
        }
    }
    v
}

/// Labels the connected components of `set`.
pub fn label(set: &Array3<bool>, connectivity: Connectivity) -> Components {
    let dim = set.dim();
    let mut labels = Array3::<u32>::zeros(dim);
    let mut sizes = Vec::new();
    let offs = offsets(connectivity);
    let mut queue = VecDeque::new();
    // Iterate in file order (axis 0 fastest) for a deterministic numbering.
    for k in 0..dim.2 {
        for j in 0..dim.1 {
            for i in 0..dim.0 {
                if !set[[i, j, k]] || labels[[i, j, k]] != 0 {
                    continue;
                }
                let id = sizes.len() as u32 + 1;
                let mut count = 0usize;
                labels[[i, j, k]] = id;
                queue.push_back([i, j, k]);
                while let Some(p) = queue.pop_front() {
                    count += 1;
                    for o in &offs {
                        let q = [
                            p[0] as isize + o[0],
                            p[1] as isize + o[1],
                            p[2] as isize + o[2],
                        ];
                        if q[0] < 0 || q[1] < 0 || q[2] < 0 {
                            continue;
                        }
                        let q = [q[0] as usize, q[1] as usize, q[2] as usize];
                        if q[0] >= dim.0 || q[1] >= dim.1 || q[2] >= dim.2 {
                            continue;
                        }
                        if set[q] && labels[q] == 0 {
                            labels[q] = id;
                            queue.push_back(q);
                        }
                    }
                }
                sizes.push(count);
            }
        }
    }
    Components { labels, sizes }
}

/// The voxels of `set` connected (within `set`) to any voxel of `seeds`.
pub fn connected_to(
    set: &Array3<bool>,
    seeds: &Array3<bool>,
    connectivity: Connectivity,
) -> Array3<bool> {
    let c = label(set, connectivity);
    let mut hit = vec![false; c.sizes.len()];
    for (l, &s) in c.labels.iter().zip(seeds.iter()) {
        if s && *l > 0 {
            hit[*l as usize - 1] = true;
        }
    }
    c.select(|l, _| hit[l as usize - 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_voxels_join_only_with_26_connectivity() {
        let mut s = Array3::from_elem((3, 3, 3), false);
        s[[0, 0, 0]] = true;
        s[[1, 1, 1]] = true;
        s[[2, 2, 0]] = true;
        let six = label(&s, Connectivity::Six);
        assert_eq!(six.sizes, vec![1, 1, 1]);
        let all = label(&s, Connectivity::TwentySix);
        assert_eq!(all.sizes, vec![3]);
        assert_eq!(all.largest(), Some(1));
        let mut seeds = Array3::from_elem((3, 3, 3), false);
        seeds[[2, 2, 0]] = true;
        let c = connected_to(&s, &seeds, Connectivity::Six);
        assert_eq!(c.iter().filter(|v| **v).count(), 1);
    }
}
