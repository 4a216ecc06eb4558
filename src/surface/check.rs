//! Mesh checks a CFD mesher needs: connected components, genus and
//! self-intersections.
//!
//! * Components: faces joined through shared vertices (union–find).
//! * Genus of a closed, connected, orientable surface from the Euler
//!   characteristic, `g = (2 − (V − E + F)) / 2`.
//! * Self-intersections: every pair of triangles that share no vertex and
//!   whose bounding boxes overlap (found through a uniform grid of cell size
//!   ~ twice the mean edge length) is tested with Möller's interval test
//!   (T. Möller, "A fast triangle-triangle intersection test", J. Graphics
//!   Tools 2:25, 1997); coplanar pairs are tested in 2-D (edge crossings and
//!   containment, strictly). Pairs sharing one vertex are tested by whether
//!   an edge opposite the shared vertex crosses the other triangle (or, when
//!   coplanar, by the 2-D overlap); pairs sharing an edge meet only on it
//!   unless folded flat onto each other, which is tested. Parallel over
//!   triangles (rayon).

use rayon::prelude::*;
use std::collections::HashMap;

/// Faces grouped into vertex-connected components (component per face, count).
pub fn components(n_vertices: usize, faces: &[[u32; 3]]) -> (Vec<usize>, usize) {
    let mut parent: Vec<usize> = (0..n_vertices).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    for t in faces {
        let a = find(&mut parent, t[0] as usize);
        for &o in &t[1..] {
            let b = find(&mut parent, o as usize);
            if a != b {
                parent[b] = a;
            }
        }
    }
    let mut id: HashMap<usize, usize> = HashMap::new();
    let comp = faces
        .iter()
        .map(|t| {
            let r = find(&mut parent, t[0] as usize);
            let n = id.len();
            *id.entry(r).or_insert(n)
        })
        .collect();
    (comp, id.len())
}

/// Euler characteristic V − E + F of the triangles (over used vertices).
pub fn euler_characteristic(faces: &[[u32; 3]]) -> i64 {
    let mut edges: Vec<(u32, u32)> = faces
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]))))
        .collect();
    edges.sort_unstable();
    edges.dedup();
    let mut verts: Vec<u32> = faces.iter().flatten().copied().collect();
    verts.sort_unstable();
    verts.dedup();
    verts.len() as i64 - edges.len() as i64 + faces.len() as i64
}

/// Genus of one closed orientable component (`None` when χ is odd or > 2).
pub fn genus(faces: &[[u32; 3]]) -> Option<u64> {
    let chi = euler_characteristic(faces);
    (chi <= 2 && (2 - chi) % 2 == 0).then(|| ((2 - chi) / 2) as u64)
}

type V3 = [f64; 3];

fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Whether two triangles intersect (touching counts only beyond `eps`).
pub fn triangles_intersect(t1: [V3; 3], t2: [V3; 3]) -> bool {
    let scale = t1
        .iter()
        .chain(t2.iter())
        .flat_map(|p| p.iter())
        .fold(0.0f64, |m, c| m.max(c.abs()))
        .max(1.0);
    let eps = 1e-12 * scale;
    let n2 = cross(sub(t2[1], t2[0]), sub(t2[2], t2[0]));
    let d1 = t1.map(|p| dot(n2, sub(p, t2[0])));
    let l2 = dot(n2, n2).sqrt();
    let tol2 = eps * l2.max(1e-300);
    if d1.iter().all(|&d| d > tol2) || d1.iter().all(|&d| d < -tol2) {
        return false;
    }
    let n1 = cross(sub(t1[1], t1[0]), sub(t1[2], t1[0]));
    let l1 = dot(n1, n1).sqrt();
    let tol1 = eps * l1.max(1e-300);
    let d2 = t2.map(|p| dot(n1, sub(p, t1[0])));
    if d2.iter().all(|&d| d > tol1) || d2.iter().all(|&d| d < -tol1) {
        return false;
    }
    if d1.iter().all(|d| d.abs() <= tol2) {
        return coplanar_overlap(t1, t2, n2);
    }
    // Intervals of both triangles on the line of intersection of the planes.
    let dir = cross(n1, n2);
    let interval = |t: [V3; 3], d: [f64; 3]| -> Option<(f64, f64)> {
        let proj = t.map(|p| dot(dir, p));
        let mut pts = Vec::with_capacity(3);
        for k in 0..3 {
            let (i, j) = (k, (k + 1) % 3);
            if d[i].abs() <= 0.0 {
                pts.push(proj[i]);
            }
            if (d[i] > 0.0 && d[j] < 0.0) || (d[i] < 0.0 && d[j] > 0.0) {
                let s = d[i] / (d[i] - d[j]);
                pts.push(proj[i] + s * (proj[j] - proj[i]));
            }
        }
        if pts.is_empty() {
            return None;
        }
        let lo = pts.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = pts.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        Some((lo, hi))
    };
    let snap = |d: [f64; 3], tol: f64| d.map(|x| if x.abs() <= tol { 0.0 } else { x });
    let (Some(a), Some(b)) = (interval(t1, snap(d1, tol2)), interval(t2, snap(d2, tol1))) else {
        return false;
    };
    let ld = dot(dir, dir).sqrt();
    let tol = eps * ld * scale;
    a.0 < b.1 - tol && b.0 < a.1 - tol
}

fn coplanar_overlap(t1: [V3; 3], t2: [V3; 3], n: V3) -> bool {
    // Project onto the plane's dominant axes.
    let ax = (0..3)
        .max_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
        .unwrap_or(2);
    let (u, v) = match ax {
        0 => (1, 2),
        1 => (2, 0),
        _ => (0, 1),
    };
    let p1 = t1.map(|p| [p[u], p[v]]);
    let p2 = t2.map(|p| [p[u], p[v]]);
    let orient = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    };
    // Proper edge crossings.
    for i in 0..3 {
        for j in 0..3 {
            let (a, b) = (p1[i], p1[(i + 1) % 3]);
            let (c, d) = (p2[j], p2[(j + 1) % 3]);
            let (o1, o2) = (orient(a, b, c), orient(a, b, d));
            let (o3, o4) = (orient(c, d, a), orient(c, d, b));
            if o1 * o2 < 0.0 && o3 * o4 < 0.0 {
                return true;
            }
        }
    }
    let inside = |t: [[f64; 2]; 3], p: [f64; 2]| {
        let s = [
            orient(t[0], t[1], p),
            orient(t[1], t[2], p),
            orient(t[2], t[0], p),
        ];
        s.iter().all(|&x| x > 0.0) || s.iter().all(|&x| x < 0.0)
    };
    let c1 = [0, 1].map(|a| (p1[0][a] + p1[1][a] + p1[2][a]) / 3.0);
    let c2 = [0, 1].map(|a| (p2[0][a] + p2[1][a] + p2[2][a]) / 3.0);
    inside(p2, c1) || inside(p1, c2)
}

/// Whether segment `p`–`q` crosses the interior of triangle `t` (strictly).
pub fn segment_hits_triangle(p: V3, q: V3, t: [V3; 3]) -> bool {
    let orient = |a: V3, b: V3, c: V3, d: V3| dot(sub(a, d), cross(sub(b, d), sub(c, d)));
    let scale = [p, q, t[0], t[1], t[2]]
        .iter()
        .flat_map(|v| v.iter())
        .fold(0.0f64, |m, c| m.max(c.abs()))
        .max(1.0);
    let eps = 1e-12 * scale * scale * scale;
    let (s1, s2) = (orient(t[0], t[1], t[2], p), orient(t[0], t[1], t[2], q));
    if !((s1 > eps && s2 < -eps) || (s1 < -eps && s2 > eps)) {
        return false;
    }
    let e = [
        orient(p, q, t[0], t[1]),
        orient(p, q, t[1], t[2]),
        orient(p, q, t[2], t[0]),
    ];
    e.iter().all(|&x| x > eps) || e.iter().all(|&x| x < -eps)
}

fn coplanar(a: [V3; 3], b: [V3; 3]) -> bool {
    let n = cross(sub(a[1], a[0]), sub(a[2], a[0]));
    let l = dot(n, n).sqrt();
    let size = [a[1], a[2], b[0], b[1], b[2]]
        .iter()
        .map(|p| dot(sub(*p, a[0]), sub(*p, a[0])).sqrt())
        .fold(0.0f64, f64::max);
    l > 0.0
        && b.iter()
            .all(|p| dot(n, sub(*p, a[0])).abs() <= 1e-9 * l * size.max(1e-300))
}

/// Two triangles sharing an edge overlap (beyond the edge) only when they
/// are coplanar with their third vertices on the same side of the edge (a
/// triangle folded onto its neighbour, as tangential drift in a flat region
/// can make).
fn folded_onto(a: &[u32; 3], ta: [V3; 3], b: &[u32; 3], tb: [V3; 3]) -> bool {
    let (Some(ka), Some(kb)) = (
        (0..3).find(|&k| !b.contains(&a[k])),
        (0..3).find(|&k| !a.contains(&b[k])),
    ) else {
        return false;
    };
    if !coplanar(ta, tb) {
        return false;
    }
    let (p, q) = (ta[(ka + 1) % 3], ta[(ka + 2) % 3]);
    let e = sub(q, p);
    dot(cross(e, sub(ta[ka], p)), cross(e, sub(tb[kb], p))) > 0.0
}

/// Two triangles sharing exactly one vertex intersect beyond it when the
/// edge opposite the shared vertex of one crosses the other (the planes
/// meet in a line through the shared vertex; the shorter of the two
/// segments it cuts from the triangles ends on an opposite edge).
fn shared_vertex_intersect(a: &[u32; 3], ta: [V3; 3], b: &[u32; 3], tb: [V3; 3]) -> bool {
    let opposite = |f: &[u32; 3], t: [V3; 3], other: &[u32; 3]| -> (V3, V3) {
        let k = (0..3).find(|&k| other.contains(&f[k])).unwrap_or(0);
        (t[(k + 1) % 3], t[(k + 2) % 3])
    };
    if coplanar(ta, tb) {
        let n = cross(sub(ta[1], ta[0]), sub(ta[2], ta[0]));
        return coplanar_overlap(ta, tb, n);
    }
    let (p, q) = opposite(a, ta, b);
    let (r, s) = opposite(b, tb, a);
    segment_hits_triangle(p, q, tb) || segment_hits_triangle(r, s, ta)
}

/// Indices of the faces that intersect another face: pairs sharing no
/// vertex by the full test, pairs sharing one vertex by the opposite-edge
/// test, pairs sharing an edge by the fold test. Ascending.
pub fn self_intersecting_faces(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<usize> {
    let all: Vec<usize> = (0..faces.len()).collect();
    self_intersecting_faces_touching(vertices, faces, &all)
}

/// The faces of [`self_intersecting_faces`] that lie in a pair with at
/// least one face of `candidates`, each pair tested from both sides as
/// there. When only the candidates moved since a check that found nothing
/// else, this is that check's result at a fraction of the cost (the
/// revert rounds of [`super::surface_from_stack`]). Ascending.
pub fn self_intersecting_faces_touching(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    candidates: &[usize],
) -> Vec<usize> {
    if faces.is_empty() || candidates.is_empty() {
        return Vec::new();
    }
    let grid = FaceGrid::new(vertices, faces);
    let mut is_candidate = vec![false; faces.len()];
    for &f in candidates {
        is_candidate[f] = true;
    }
    let per_candidate: Vec<(bool, Vec<u32>)> = candidates
        .par_iter()
        .map(|&f| {
            let t = faces[f];
            let tri = t.map(|i| vertices[i as usize]);
            let (lo, hi) = grid.boxes[f];
            let (a, b) = (grid.cell_of(lo), grid.cell_of(hi));
            let mut hit = false;
            let mut others = Vec::new();
            for i in a[0]..=b[0] {
                for j in a[1]..=b[1] {
                    for k in a[2]..=b[2] {
                        for &g in grid.cell([i, j, k]) {
                            let g = g as usize;
                            if g == f || (hit && is_candidate[g]) {
                                continue;
                            }
                            let (lo2, hi2) = grid.boxes[g];
                            if (0..3).any(|x| lo2[x] > hi[x] || hi2[x] < lo[x]) {
                                continue;
                            }
                            // Each pair once: in the cell holding the low
                            // corner of the two boxes' overlap.
                            let corner = [0, 1, 2].map(|x| lo[x].max(lo2[x]));
                            if grid.cell_of(corner) != [i, j, k] {
                                continue;
                            }
                            let u = faces[g];
                            let shared = u.iter().filter(|x| t.contains(x)).count();
                            if shared == 3 {
                                continue;
                            }
                            let tri2 = u.map(|i| vertices[i as usize]);
                            if !hit && pair_intersects(&t, tri, &u, tri2, shared) {
                                hit = true;
                            }
                            if !is_candidate[g] && pair_intersects(&u, tri2, &t, tri, shared) {
                                others.push(g as u32);
                            }
                        }
                    }
                }
            }
            (hit, others)
        })
        .collect();
    let mut hits = vec![false; faces.len()];
    for (&f, (hit, others)) in candidates.iter().zip(&per_candidate) {
        hits[f] |= *hit;
        for &g in others {
            hits[g as usize] = true;
        }
    }
    (0..faces.len()).filter(|&f| hits[f]).collect()
}

/// Whether triangle `t` (`tri`) meets `u` (`tri2`) beyond what they share
/// (`shared` vertices), seen from `t` (the tests are not exactly symmetric
/// in rounding).
fn pair_intersects(t: &[u32; 3], tri: [V3; 3], u: &[u32; 3], tri2: [V3; 3], shared: usize) -> bool {
    match shared {
        2 => folded_onto(t, tri, u, tri2),
        1 => shared_vertex_intersect(t, tri, u, tri2),
        _ => triangles_intersect(tri, tri2),
    }
}

/// A uniform grid over the faces' bounding boxes, cell ≈ twice the mean
/// edge length, stored flat (CSR): the faces of cell `c` are
/// `items[start[c]..start[c + 1]]`.
struct FaceGrid {
    boxes: Vec<(V3, V3)>,
    origin: V3,
    cell: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
}

impl FaceGrid {
    /// Cells at most this many per face (a larger cell beyond it).
    const MAX_CELLS_PER_FACE: f64 = 4.0;

    fn new(vertices: &[[f64; 3]], faces: &[[u32; 3]]) -> Self {
        let boxes: Vec<(V3, V3)> = faces
            .iter()
            .map(|t| {
                let p = t.map(|i| vertices[i as usize]);
                let lo = [0, 1, 2].map(|a| p[0][a].min(p[1][a]).min(p[2][a]));
                let hi = [0, 1, 2].map(|a| p[0][a].max(p[1][a]).max(p[2][a]));
                (lo, hi)
            })
            .collect();
        let mut edge_sum = 0.0;
        for t in faces {
            for k in 0..3 {
                let d = sub(vertices[t[k] as usize], vertices[t[(k + 1) % 3] as usize]);
                edge_sum += dot(d, d).sqrt();
            }
        }
        let mut origin = [f64::INFINITY; 3];
        let mut top = [f64::NEG_INFINITY; 3];
        for (lo, hi) in &boxes {
            for a in 0..3 {
                origin[a] = origin[a].min(lo[a]);
                top[a] = top[a].max(hi[a]);
            }
        }
        let extent = [0, 1, 2].map(|a| (top[a] - origin[a]).max(0.0));
        let mut cell = (2.0 * edge_sum / (3 * faces.len()) as f64).max(1e-9);
        let count = |c: f64| extent.map(|e| (e / c).floor() + 1.0);
        let n = count(cell);
        let cells = n[0] * n[1] * n[2];
        let budget = Self::MAX_CELLS_PER_FACE * faces.len() as f64 + 64.0;
        if cells.is_nan() || cells > budget {
            cell *= (cells / budget).cbrt() * 1.01;
        }
        let n = count(cell);
        let dims = n.map(|x| (x as usize).max(1));
        let mut grid = FaceGrid {
            boxes,
            origin,
            cell,
            dims,
            start: Vec::new(),
            items: Vec::new(),
        };
        let total = dims[0] * dims[1] * dims[2];
        let mut count_in = vec![0u32; total + 1];
        for (lo, hi) in &grid.boxes {
            grid.for_cells(*lo, *hi, |c| count_in[c + 1] += 1);
        }
        for c in 0..total {
            count_in[c + 1] += count_in[c];
        }
        let mut fill = count_in.clone();
        let mut items = vec![0u32; count_in[total] as usize];
        for (f, (lo, hi)) in grid.boxes.iter().enumerate() {
            grid.for_cells(*lo, *hi, |c| {
                items[fill[c] as usize] = f as u32;
                fill[c] += 1;
            });
        }
        grid.start = count_in;
        grid.items = items;
        grid
    }

    /// The cell holding point `p` (clamped to the grid).
    fn cell_of(&self, p: V3) -> [usize; 3] {
        [0, 1, 2].map(|a| {
            let x = ((p[a] - self.origin[a]) / self.cell).floor();
            if x <= 0.0 {
                0
            } else {
                (x as usize).min(self.dims[a] - 1)
            }
        })
    }

    fn flat(&self, c: [usize; 3]) -> usize {
        (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]
    }

    fn for_cells(&self, lo: V3, hi: V3, mut visit: impl FnMut(usize)) {
        let (a, b) = (self.cell_of(lo), self.cell_of(hi));
        for i in a[0]..=b[0] {
            for j in a[1]..=b[1] {
                for k in a[2]..=b[2] {
                    visit(self.flat([i, j, k]));
                }
            }
        }
    }

    fn cell(&self, c: [usize; 3]) -> &[u32] {
        let f = self.flat(c);
        &self.items[self.start[f] as usize..self.start[f + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::tests::cuboid;

    /// Two `n × n` height-field sheets, z = h(x, y) and z = gap + h'(x, y),
    /// with deterministic bumps; faces of the second sheet come second.
    fn two_sheets(n: usize, gap: f64) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let mut v = Vec::new();
        let mut f = Vec::new();
        for sheet in 0..2 {
            let base = v.len() as u32;
            for i in 0..n {
                for j in 0..n {
                    let (x, y) = (i as f64, j as f64);
                    let h = 0.3 * ((1.7 * x + 0.3 * sheet as f64).sin() * (1.1 * y).cos());
                    v.push([x, y, sheet as f64 * gap + h]);
                }
            }
            let id = |i: usize, j: usize| base + (i * n + j) as u32;
            for i in 0..n - 1 {
                for j in 0..n - 1 {
                    f.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                    f.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
                }
            }
        }
        (v, f)
    }

    /// All pairs, from both sides: the definition the grid must reproduce.
    fn brute_force(v: &[[f64; 3]], f: &[[u32; 3]]) -> Vec<usize> {
        (0..f.len())
            .filter(|&a| {
                let ta = f[a].map(|i| v[i as usize]);
                (0..f.len()).any(|b| {
                    let shared = f[b].iter().filter(|x| f[a].contains(x)).count();
                    let tb = f[b].map(|i| v[i as usize]);
                    b != a && shared < 3 && pair_intersects(&f[a], ta, &f[b], tb, shared)
                })
            })
            .collect()
    }

    #[test]
    fn grid_check_equals_all_pairs_and_the_touching_check_after_a_move() {
        let (mut v, f) = two_sheets(14, 1.5);
        assert!(self_intersecting_faces(&v, &f).is_empty());
        assert!(brute_force(&v, &f).is_empty());
        // Push a patch of the upper sheet through the lower one.
        let n = 14;
        let mut moved = vec![false; v.len()];
        for i in 4..8 {
            for j in 5..9 {
                let w = n * n + i * n + j;
                v[w][2] -= 2.2 + 0.1 * (i + j) as f64;
                moved[w] = true;
            }
        }
        let full = self_intersecting_faces(&v, &f);
        assert!(full.len() > 20, "{} faces", full.len());
        assert!(full.iter().any(|&x| x < f.len() / 2) && full.iter().any(|&x| x >= f.len() / 2));
        assert_eq!(full, brute_force(&v, &f));
        let candidates: Vec<usize> = (0..f.len())
            .filter(|&t| f[t].iter().any(|&w| moved[w as usize]))
            .collect();
        assert_eq!(self_intersecting_faces_touching(&v, &f, &candidates), full);
        // A degenerate extent (all faces in one plane) still builds a grid.
        let flat: Vec<[f64; 3]> = v.iter().map(|p| [p[0], p[1], 0.0]).collect();
        let lower = &f[..f.len() / 2];
        assert!(self_intersecting_faces(&flat, lower).is_empty());
    }

    #[test]
    fn intersection_test_on_known_pairs() {
        let a = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]];
        // Pierces a.
        let b = [[0.5, 0.5, -1.0], [0.5, 0.5, 1.0], [3.0, 3.0, 0.5]];
        assert!(triangles_intersect(a, b));
        // Parallel, above.
        let c = a.map(|p| [p[0], p[1], 0.1]);
        assert!(!triangles_intersect(a, c));
        // Crosses the plane of a outside a.
        let d = [[5.0, 5.0, -1.0], [5.0, 5.0, 1.0], [6.0, 6.0, 0.0]];
        assert!(!triangles_intersect(a, d));
        // Coplanar overlapping and coplanar disjoint.
        let e = [[0.5, 0.5, 0.0], [3.0, 0.5, 0.0], [0.5, 3.0, 0.0]];
        assert!(triangles_intersect(a, e));
        let f = [[5.0, 0.0, 0.0], [6.0, 0.0, 0.0], [5.0, 1.0, 0.0]];
        assert!(!triangles_intersect(a, f));
    }

    #[test]
    fn triangles_sharing_a_vertex_intersect_only_when_one_passes_through_the_other() {
        let v = [0.0, 0.0, 0.0];
        let a = [v, [2.0, 0.0, 0.0], [0.0, 2.0, 0.0]];
        // Shares v, dips through a's interior.
        let b = [v, [1.0, 1.0, -0.5], [0.5, 0.5, 0.5]];
        assert!(shared_vertex_intersect(&[0, 1, 2], a, &[0, 3, 4], b));
        // Shares v, stays above.
        let c = [v, [1.0, 1.0, 0.5], [0.5, 0.2, 0.5]];
        assert!(!shared_vertex_intersect(&[0, 1, 2], a, &[0, 3, 4], c));
        // A fan around a vertex (neighbours of a closed mesh) does not intersect.
        let d = [v, [0.0, 2.0, 0.0], [-2.0, 0.0, 0.5]];
        assert!(!shared_vertex_intersect(&[0, 1, 2], a, &[0, 6, 5], d));
        // Coplanar, sharing v, overlapping / beside.
        let e = [v, [1.5, 1.0, 0.0], [1.0, 1.5, 0.0]];
        assert!(shared_vertex_intersect(&[0, 1, 2], a, &[0, 7, 8], e));
        let f = [v, [-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0]];
        assert!(!shared_vertex_intersect(&[0, 1, 2], a, &[0, 7, 8], f));
        // Folded onto the neighbour across edge v–(2,0,0) / beside it.
        let g = [v, [2.0, 0.0, 0.0], [1.0, 0.5, 0.0]];
        assert!(folded_onto(&[0, 1, 2], a, &[0, 1, 9], g));
        let h = [v, [2.0, 0.0, 0.0], [1.0, -0.5, 0.0]];
        assert!(!folded_onto(&[0, 1, 2], a, &[0, 1, 9], h));
    }

    #[test]
    fn two_interpenetrating_boxes_self_intersect_one_box_does_not() {
        let (v, f) = cuboid(2.0, 2.0, 2.0);
        assert!(self_intersecting_faces(&v, &f).is_empty());
        assert_eq!(genus(&f), Some(0));
        let (comp, n) = components(v.len(), &f);
        assert_eq!((n, comp.len()), (1, 12));
        let mut v2 = v.clone();
        v2.extend(v.iter().map(|p| [p[0] + 1.0, p[1] + 1.0, p[2] + 1.0]));
        let mut f2 = f.clone();
        f2.extend(f.iter().map(|t| t.map(|i| i + 8)));
        assert!(!self_intersecting_faces(&v2, &f2).is_empty());
        assert_eq!(components(v2.len(), &f2).1, 2);
    }
}
