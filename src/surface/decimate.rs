//! Decimation of a closed, patched surface to a target triangle count by
//! **quadric edge collapse** (M. Garland & P. S. Heckbert, "Surface
//! simplification using quadric error metrics", SIGGRAPH 1997).
//!
//! Every vertex carries the sum of the area-weighted plane quadrics of its
//! triangles; the edge of least error is collapsed first (a 4-ary heap with
//! lazy invalidation by per-vertex version stamps), the kept vertex placed
//! at the quadric's minimiser when that is allowed, otherwise at an end.
//!
//! Constraints that keep the result CFD-ready (ours, on top of the paper):
//! * **Patches.** Every face has a label (the patch). A vertex whose faces
//!   carry more than one label is a *rim* vertex; with three or more it is a
//!   corner and never moves. A vertex can only be removed into a neighbour
//!   whose label set contains its own; a rim vertex only along a rim edge
//!   (an edge between faces of two labels) and then onto the other end's
//!   position, so patch boundaries stay shared and on their curve. Rim edges
//!   add Garland–Heckbert's boundary quadrics (a plane through the edge,
//!   perpendicular to the cap, weighted ×[`BOUNDARY_WEIGHT`]) so that the
//!   rim keeps its shape. An edge between two rim vertices that is not a rim
//!   edge is never collapsed (it would pinch a patch).
//! * **Planes.** Vertices flagged on a cut plane stay on it: two such
//!   vertices merge only on the same plane, at a point of the plane; a free
//!   vertex merges into a plane vertex only at the plane vertex's position;
//!   free vertices are kept strictly between the lowest and highest plane.
//!   No face of the free label (the wall) may get all three vertices on one
//!   plane, so caps stay exactly the faces on their plane.
//! * **Manifold.** The link condition (the two ends share exactly the two
//!   apex vertices of the edge's faces), applied to the whole mesh and to
//!   each of the two patches of a rim edge; no face may flip (its normal
//!   turn by more than ~78°) or fall below a triangle quality of
//!   [`MIN_QUALITY`] (unless it was already worse).
//! * **Self-intersections** cannot be excluded locally: after decimation the
//!   result is tested ([`super::check::self_intersecting_faces`]); the
//!   original vertices that ended in or next to an intersecting triangle
//!   are locked (never moved) and the decimation is run again from the
//!   start, at most [`MAX_ROUNDS`] times.
//!
//! Serial kernel (the final intersection test is parallel).

use super::check;
use serde::Serialize;
use std::cmp::Ordering;

/// Weight of a rim edge's boundary quadric relative to the face quadrics.
pub const BOUNDARY_WEIGHT: f64 = 10.0;
/// Smallest triangle quality `4√3·area / Σ edge²` (1 = equilateral) a
/// collapse may create.
pub const MIN_QUALITY: f64 = 0.05;
/// Decimation runs (the first and the re-runs with vertices locked).
pub const MAX_ROUNDS: usize = 4;

/// What decimation did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DecimationReport {
    /// The requested triangle count.
    pub target_triangles: usize,
    /// Triangles before.
    pub triangles_before: usize,
    /// Triangles after.
    pub triangles_after: usize,
    /// Vertices before.
    pub vertices_before: usize,
    /// Vertices after.
    pub vertices_after: usize,
    /// Enclosed volume before, mm³.
    pub volume_before_mm3: f64,
    /// Enclosed volume after, mm³.
    pub volume_after_mm3: f64,
    /// Relative volume change.
    pub volume_change: f64,
    /// Decimation runs (1 = no self-intersection had to be undone).
    pub rounds: usize,
    /// Original vertices locked against intersections in the last run.
    pub locked_vertices: usize,
    /// Self-intersecting faces left after the last run.
    pub self_intersecting_faces: usize,
}

/// A decimated surface: vertices, faces, their labels, vertex planes.
#[derive(Debug, Clone)]
pub struct Decimated {
    /// Positions, mm.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles (same orientation as the input).
    pub faces: Vec<[u32; 3]>,
    /// Label of every face (the input's labels, carried).
    pub labels: Vec<u8>,
    /// Plane of every vertex (as the input's).
    pub plane_of: Vec<Option<usize>>,
    /// Indices of faces that intersect another one (empty = none).
    pub self_intersecting: Vec<usize>,
    /// Measurements.
    pub report: DecimationReport,
}

/// Symmetric 4×4 quadric: a00 a01 a02 a11 a12 a22 b0 b1 b2 c, with
/// error(x) = xᵀAx + 2bᵀx + c.
#[derive(Debug, Clone, Copy, Default)]
struct Quadric([f64; 10]);

impl Quadric {
    fn plane(n: [f64; 3], d: f64, w: f64) -> Self {
        Quadric([
            w * n[0] * n[0],
            w * n[0] * n[1],
            w * n[0] * n[2],
            w * n[1] * n[1],
            w * n[1] * n[2],
            w * n[2] * n[2],
            w * d * n[0],
            w * d * n[1],
            w * d * n[2],
            w * d * d,
        ])
    }
    fn add(&mut self, o: &Quadric) {
        for k in 0..10 {
            self.0[k] += o.0[k];
        }
    }
    fn sum(&self, o: &Quadric) -> Quadric {
        let mut q = *self;
        q.add(o);
        q
    }
    fn eval(&self, p: [f64; 3]) -> f64 {
        let q = &self.0;
        let [x, y, z] = p;
        (q[0] * x * x
            + q[3] * y * y
            + q[5] * z * z
            + 2.0 * (q[1] * x * y + q[2] * x * z + q[4] * y * z)
            + 2.0 * (q[6] * x + q[7] * y + q[8] * z)
            + q[9])
            .max(0.0)
    }
    /// The minimiser, when A is well conditioned.
    fn optimum(&self) -> Option<[f64; 3]> {
        let q = &self.0;
        let a = nalgebra::Matrix3::new(q[0], q[1], q[2], q[1], q[3], q[4], q[2], q[4], q[5]);
        let tr = q[0] + q[3] + q[5];
        if tr.is_nan() || tr <= 0.0 || a.determinant().abs() < 1e-6 * tr * tr * tr {
            return None;
        }
        let x = a.try_inverse()? * nalgebra::Vector3::new(-q[6], -q[7], -q[8]);
        Some([x.x, x.y, x.z])
    }
    /// The minimiser on the plane y = `y0`, when well conditioned.
    fn optimum_on_y(&self, y0: f64) -> Option<[f64; 3]> {
        let q = &self.0;
        let a = nalgebra::Matrix2::new(q[0], q[2], q[2], q[5]);
        let tr = q[0] + q[5];
        if tr.is_nan() || tr <= 0.0 || a.determinant().abs() < 1e-6 * tr * tr {
            return None;
        }
        let rhs = nalgebra::Vector2::new(-(q[6] + q[1] * y0), -(q[8] + q[4] * y0));
        let x = a.try_inverse()? * rhs;
        Some([x.x, y0, x.y])
    }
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
fn norm(a: V3) -> f64 {
    dot(a, a).sqrt()
}
fn quality(p: [V3; 3]) -> f64 {
    let n = cross(sub(p[1], p[0]), sub(p[2], p[0]));
    let l = dot(sub(p[1], p[0]), sub(p[1], p[0]))
        + dot(sub(p[2], p[1]), sub(p[2], p[1]))
        + dot(sub(p[0], p[2]), sub(p[0], p[2]));
    if l > 0.0 {
        2.0 * 3f64.sqrt() * norm(n) / l
    } else {
        0.0
    }
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    cost: f64,
    a: u32,
    b: u32,
    va: u32,
    vb: u32,
}
impl PartialEq for Candidate {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Candidate {}
impl PartialOrd for Candidate {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Candidate {
    // Smallest cost first (BinaryHeap is a max-heap); ties by index for determinism.
    fn cmp(&self, o: &Self) -> Ordering {
        o.cost
            .total_cmp(&self.cost)
            .then_with(|| o.a.cmp(&self.a))
            .then_with(|| o.b.cmp(&self.b))
    }
}

/// A max-heap with four children per node: half the depth of a binary
/// heap, and a node's children share a cache line or two, which matters
/// for the millions of candidates of a full-resolution surface (the binary
/// heap's `pop` was a quarter of the export's time). Pops in the same
/// order as `std::collections::BinaryHeap` for a total order.
struct QuadHeap<T> {
    items: Vec<T>,
}

impl<T: Ord> QuadHeap<T> {
    /// A heap of `items` (bottom-up heapify, linear time).
    fn from_vec(items: Vec<T>) -> Self {
        let mut h = Self { items };
        let n = h.items.len();
        if n > 1 {
            for i in (0..=(n - 2) / 4).rev() {
                h.sift_down(i);
            }
        }
        h
    }

    fn push(&mut self, item: T) {
        self.items.push(item);
        let mut i = self.items.len() - 1;
        while i > 0 {
            let parent = (i - 1) / 4;
            if self.items[i] <= self.items[parent] {
                break;
            }
            self.items.swap(i, parent);
            i = parent;
        }
    }

    fn pop(&mut self) -> Option<T> {
        let last = self.items.pop()?;
        if self.items.is_empty() {
            return Some(last);
        }
        let top = std::mem::replace(&mut self.items[0], last);
        self.sift_down(0);
        Some(top)
    }

    fn sift_down(&mut self, mut i: usize) {
        let n = self.items.len();
        loop {
            let first = 4 * i + 1;
            if first >= n {
                return;
            }
            let mut best = first;
            for c in first + 1..(first + 4).min(n) {
                if self.items[c] > self.items[best] {
                    best = c;
                }
            }
            if self.items[best] <= self.items[i] {
                return;
            }
            self.items.swap(i, best);
            i = best;
        }
    }
}

/// A planned collapse: `remove` goes into `keep`, which moves to `target`.
#[derive(Debug, Clone, Copy)]
struct Plan {
    keep: u32,
    remove: u32,
    target: V3,
    cost: f64,
}

struct State<'a> {
    pos: Vec<V3>,
    faces: Vec<[u32; 3]>,
    labels: &'a [u8],
    face_alive: Vec<bool>,
    vf: Vec<Vec<u32>>,
    q: Vec<Quadric>,
    mask: Vec<u32>,
    plane_of: &'a [Option<usize>],
    planes: &'a [f64],
    locked: &'a [bool],
    version: Vec<u32>,
    parent: Vec<u32>,
    wall_label: u8,
    ylo: f64,
    yhi: f64,
    inset: f64,
}

impl State<'_> {
    fn edge_faces(&self, a: u32, b: u32) -> Vec<u32> {
        self.vf[a as usize]
            .iter()
            .copied()
            .filter(|&f| self.faces[f as usize].contains(&b))
            .collect()
    }

    fn neighbours(&self, v: u32, label: Option<u8>) -> Vec<u32> {
        let mut n: Vec<u32> = self.vf[v as usize]
            .iter()
            .filter(|&&f| label.is_none_or(|l| self.labels[f as usize] == l))
            .flat_map(|&f| self.faces[f as usize])
            .filter(|&w| w != v)
            .collect();
        n.sort_unstable();
        n.dedup();
        n
    }

    fn apex(&self, f: u32, a: u32, b: u32) -> u32 {
        *self.faces[f as usize]
            .iter()
            .find(|&&w| w != a && w != b)
            .unwrap_or(&a)
    }

    fn clamp_free(&self, mut p: V3) -> V3 {
        if self.planes.len() >= 2 {
            p[1] = p[1].clamp(self.ylo + self.inset, self.yhi - self.inset);
        }
        p
    }

    /// Where to collapse edge a–b, and at what cost (rules of the module docs).
    fn plan(&self, a: u32, b: u32) -> Option<Plan> {
        let (ua, ub) = (a as usize, b as usize);
        if self.locked[ua] || self.locked[ub] {
            return None;
        }
        if let (Some(x), Some(y)) = (self.plane_of[ua], self.plane_of[ub])
            && x != y
        {
            return None;
        }
        let ef = self.edge_faces(a, b);
        if ef.len() != 2 {
            return None;
        }
        let rim_edge = self.labels[ef[0] as usize] != self.labels[ef[1] as usize];
        let q = self.q[ua].sum(&self.q[ub]);
        let (ma, mb) = (self.mask[ua], self.mask[ub]);
        let rim = |m: u32| m.count_ones() > 1;
        let corner = |m: u32| m.count_ones() > 2;
        // Both interior to the same patch, on the same plane (or none): free placement.
        if ma == mb && !rim(ma) && self.plane_of[ua] == self.plane_of[ub] {
            let (pa, pb) = (self.pos[ua], self.pos[ub]);
            let mid = [0, 1, 2].map(|k| 0.5 * (pa[k] + pb[k]));
            let len = norm(sub(pa, pb));
            let opt = match self.plane_of[ua] {
                Some(k) => q.optimum_on_y(self.planes[k]),
                None => q.optimum().map(|p| self.clamp_free(p)),
            }
            .filter(|p| norm(sub(*p, mid)) <= 2.0 * len);
            let mut best: Option<(f64, V3)> = None;
            for p in opt.into_iter().chain([mid, pa, pb]) {
                let c = q.eval(p);
                if best.is_none_or(|(bc, _)| c < bc) {
                    best = Some((c, p));
                }
            }
            let (cost, target) = best?;
            return Some(Plan {
                keep: a,
                remove: b,
                target,
                cost,
            });
        }
        let mut best: Option<Plan> = None;
        for (r, k) in [(a, b), (b, a)] {
            let (mr, mk) = (self.mask[r as usize], self.mask[k as usize]);
            if mr & !mk != 0 || corner(mr) {
                continue;
            }
            if rim(mr) && !rim_edge {
                continue;
            }
            if let Some(pr) = self.plane_of[r as usize]
                && self.plane_of[k as usize] != Some(pr)
            {
                continue;
            }
            let target = self.pos[k as usize];
            let cost = q.eval(target);
            if best.is_none_or(|p| cost < p.cost) {
                best = Some(Plan {
                    keep: k,
                    remove: r,
                    target,
                    cost,
                });
            }
        }
        best
    }

    /// Topological and geometric checks of a plan on the current mesh.
    fn feasible(&self, p: &Plan) -> bool {
        let (k, r) = (p.keep, p.remove);
        let ef = self.edge_faces(k, r);
        if ef.len() != 2 {
            return false;
        }
        // Link condition on the whole mesh.
        let nk = self.neighbours(k, None);
        let nr = self.neighbours(r, None);
        let common = nk.iter().filter(|w| nr.contains(w)).count();
        if common != 2 {
            return false;
        }
        let apexes = [self.apex(ef[0], k, r), self.apex(ef[1], k, r)];
        if apexes[0] == apexes[1] {
            return false;
        }
        // A closed mesh must not shrink to a tetrahedron or less.
        if nk.len() + nr.len() <= 6 {
            return false;
        }
        // Link condition within each patch of a rim edge.
        let (l0, l1) = (self.labels[ef[0] as usize], self.labels[ef[1] as usize]);
        if l0 != l1 {
            for (l, f) in [(l0, ef[0]), (l1, ef[1])] {
                let a = self.neighbours(k, Some(l));
                let b = self.neighbours(r, Some(l));
                let c: Vec<u32> = a.iter().copied().filter(|w| b.contains(w)).collect();
                if c != [self.apex(f, k, r)] {
                    return false;
                }
            }
        }
        // Faces that stay: no flip, no sliver, no wall face flat on a plane.
        for &v in &[k, r] {
            for &f in &self.vf[v as usize] {
                let t = self.faces[f as usize];
                if t.contains(&k) && t.contains(&r) {
                    continue;
                }
                let old = t.map(|i| self.pos[i as usize]);
                let new = t.map(|i| {
                    if i == k || i == r {
                        p.target
                    } else {
                        self.pos[i as usize]
                    }
                });
                let n0 = cross(sub(old[1], old[0]), sub(old[2], old[0]));
                let n1 = cross(sub(new[1], new[0]), sub(new[2], new[0]));
                if dot(n0, n1) <= 0.2 * norm(n0) * norm(n1) {
                    return false;
                }
                if quality(new) < MIN_QUALITY.min(quality(old)) {
                    return false;
                }
                if self.labels[f as usize] == self.wall_label {
                    let pl = t.map(|i| {
                        let j = if i == r { k } else { i };
                        self.plane_of[j as usize]
                    });
                    if pl[0].is_some() && pl[0] == pl[1] && pl[1] == pl[2] {
                        return false;
                    }
                }
            }
        }
        true
    }

    fn collapse(&mut self, p: &Plan) {
        let (k, r) = (p.keep as usize, p.remove as usize);
        let rf = std::mem::take(&mut self.vf[r]);
        for f in rf {
            let fu = f as usize;
            if !self.face_alive[fu] {
                continue;
            }
            if self.faces[fu].contains(&p.keep) {
                self.face_alive[fu] = false;
                for w in self.faces[fu] {
                    if w as usize != r {
                        self.vf[w as usize].retain(|&g| g != f);
                    }
                }
            } else {
                for w in &mut self.faces[fu] {
                    if *w as usize == r {
                        *w = p.keep;
                    }
                }
                self.vf[k].push(f);
            }
        }
        self.pos[k] = p.target;
        let qr = self.q[r];
        self.q[k].add(&qr);
        self.version[k] += 1;
        self.version[r] += 1;
        self.parent[r] = p.keep;
    }

    fn push_edges(&self, v: u32, heap: &mut QuadHeap<Candidate>) {
        for w in self.neighbours(v, None) {
            let (a, b) = (v.min(w), v.max(w));
            if let Some(p) = self.plan(a, b) {
                heap.push(Candidate {
                    cost: p.cost,
                    a,
                    b,
                    va: self.version[a as usize],
                    vb: self.version[b as usize],
                });
            }
        }
    }
}

/// One decimation run with `locked` vertices; returns the compacted mesh
/// and, per input vertex, its final (compacted) vertex.
#[allow(clippy::too_many_arguments)]
fn run(
    vertices: &[V3],
    faces: &[[u32; 3]],
    labels: &[u8],
    plane_of: &[Option<usize>],
    planes: &[f64],
    wall_label: u8,
    target: usize,
    locked: &[bool],
) -> (Decimated, Vec<u32>) {
    let n = vertices.len();
    let mut vf: Vec<Vec<u32>> = vec![Vec::new(); n];
    for (f, t) in faces.iter().enumerate() {
        for &v in t {
            vf[v as usize].push(f as u32);
        }
    }
    let mut q = vec![Quadric::default(); n];
    let mut mask = vec![0u32; n];
    let mut edge_face: std::collections::HashMap<(u32, u32), u32> =
        std::collections::HashMap::with_capacity(faces.len() * 3 / 2);
    for (f, t) in faces.iter().enumerate() {
        let p = t.map(|i| vertices[i as usize]);
        let nrm = cross(sub(p[1], p[0]), sub(p[2], p[0]));
        let l = norm(nrm);
        for &v in t {
            mask[v as usize] |= 1 << labels[f].min(31);
        }
        if l > 0.0 {
            let u = nrm.map(|c| c / l);
            let qf = Quadric::plane(u, -dot(u, p[0]), 0.5 * l);
            for &v in t {
                q[v as usize].add(&qf);
            }
        }
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            let key = (a.min(b), a.max(b));
            if let Some(g) = edge_face.remove(&key) {
                // Rim edge: boundary quadric perpendicular to the cap face.
                if labels[g as usize] != labels[f] {
                    let cap = if labels[f] != wall_label {
                        f
                    } else {
                        g as usize
                    };
                    let c = faces[cap].map(|i| vertices[i as usize]);
                    let cn = cross(sub(c[1], c[0]), sub(c[2], c[0]));
                    let (pa, pb) = (vertices[a as usize], vertices[b as usize]);
                    let e = sub(pb, pa);
                    let bn = cross(e, cn);
                    let bl = norm(bn);
                    if bl > 0.0 {
                        let u = bn.map(|c| c / bl);
                        let qb = Quadric::plane(u, -dot(u, pa), BOUNDARY_WEIGHT * dot(e, e));
                        q[a as usize].add(&qb);
                        q[b as usize].add(&qb);
                    }
                }
            } else {
                edge_face.insert(key, f as u32);
            }
        }
    }
    drop(edge_face);
    let (ylo, yhi) = planes
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &y| {
            (l.min(y), h.max(y))
        });
    let mut st = State {
        pos: vertices.to_vec(),
        faces: faces.to_vec(),
        labels,
        face_alive: vec![true; faces.len()],
        vf,
        q,
        mask,
        plane_of,
        planes,
        locked,
        version: vec![0; n],
        parent: (0..n as u32).collect(),
        wall_label,
        ylo,
        yhi,
        inset: 1e-6 * (yhi - ylo).abs().max(1.0),
    };
    let mut initial = Vec::with_capacity(faces.len() * 3 / 2);
    for t in faces {
        for e in 0..3 {
            let (a, b) = (t[e], t[(e + 1) % 3]);
            if a < b
                && let Some(p) = st.plan(a, b)
            {
                initial.push(Candidate {
                    cost: p.cost,
                    a,
                    b,
                    va: 0,
                    vb: 0,
                });
            }
        }
    }
    let mut heap = QuadHeap::from_vec(initial);
    let mut alive = faces.len();
    while alive > target {
        let Some(c) = heap.pop() else { break };
        if st.version[c.a as usize] != c.va || st.version[c.b as usize] != c.vb {
            continue;
        }
        let Some(p) = st.plan(c.a, c.b) else {
            continue;
        };
        if !st.feasible(&p) {
            continue;
        }
        st.collapse(&p);
        alive -= 2;
        st.push_edges(p.keep, &mut heap);
    }
    // Compact.
    let mut new_index = vec![u32::MAX; n];
    let mut out_v = Vec::new();
    let mut out_plane = Vec::new();
    let mut out_f = Vec::with_capacity(alive);
    let mut out_l = Vec::with_capacity(alive);
    for (f, t) in st.faces.iter().enumerate() {
        if !st.face_alive[f] {
            continue;
        }
        let t = t.map(|i| {
            if new_index[i as usize] == u32::MAX {
                new_index[i as usize] = out_v.len() as u32;
                out_v.push(st.pos[i as usize]);
                out_plane.push(plane_of[i as usize]);
            }
            new_index[i as usize]
        });
        out_f.push(t);
        out_l.push(labels[f]);
    }
    // Final vertex of every input vertex (following the collapse chain).
    let mut parent = st.parent;
    let final_of: Vec<u32> = (0..n)
        .map(|v| {
            let mut x = v;
            while parent[x] as usize != x {
                x = parent[x] as usize;
            }
            let root = x;
            let mut y = v;
            while parent[y] as usize != root {
                let nx = parent[y] as usize;
                parent[y] = root as u32;
                y = nx;
            }
            new_index[root]
        })
        .collect();
    let report = DecimationReport {
        target_triangles: target,
        triangles_before: faces.len(),
        triangles_after: out_f.len(),
        vertices_before: n,
        vertices_after: out_v.len(),
        volume_before_mm3: 0.0,
        volume_after_mm3: 0.0,
        volume_change: 0.0,
        rounds: 1,
        locked_vertices: locked.iter().filter(|&&l| l).count(),
        self_intersecting_faces: 0,
    };
    (
        Decimated {
            vertices: out_v,
            faces: out_f,
            labels: out_l,
            plane_of: out_plane,
            self_intersecting: Vec::new(),
            report,
        },
        final_of,
    )
}

/// Decimates a closed, consistently oriented 2-manifold to at most `target`
/// triangles (fewer cannot always be reached: the constraints of the module
/// docs may stop it earlier). `labels` = patch of every face
/// (`wall_label` = the free patch), `plane_of[v]` = the plane vertex `v`
/// lies on (`y = planes[k]`).
pub fn decimate(
    vertices: &[[f64; 3]],
    faces: &[[u32; 3]],
    labels: &[u8],
    plane_of: &[Option<usize>],
    planes: &[f64],
    wall_label: u8,
    target: usize,
) -> Decimated {
    let volume_before = super::smooth::signed_volume(vertices, faces);
    let mut locked = vec![false; vertices.len()];
    let mut rounds = 0;
    loop {
        rounds += 1;
        let (mut d, final_of) = run(
            vertices, faces, labels, plane_of, planes, wall_label, target, &locked,
        );
        let hits = if d.faces.len() < faces.len() {
            check::self_intersecting_faces(&d.vertices, &d.faces)
        } else {
            Vec::new()
        };
        if hits.is_empty() || rounds >= MAX_ROUNDS {
            let v = super::smooth::signed_volume(&d.vertices, &d.faces);
            d.report.volume_before_mm3 = volume_before;
            d.report.volume_after_mm3 = v;
            d.report.volume_change = v / volume_before - 1.0;
            d.report.rounds = rounds;
            d.report.self_intersecting_faces = hits.len();
            d.self_intersecting = hits;
            return d;
        }
        // Lock the input vertices that ended in an intersecting triangle or
        // its one-ring.
        let mut bad = vec![false; d.vertices.len()];
        for &f in &hits {
            for &v in &d.faces[f] {
                bad[v as usize] = true;
            }
        }
        let ring: Vec<bool> = {
            let mut r = bad.clone();
            for t in &d.faces {
                if t.iter().any(|&v| bad[v as usize]) {
                    for &v in t {
                        r[v as usize] = true;
                    }
                }
            }
            r
        };
        for (o, &fv) in final_of.iter().enumerate() {
            if fv != u32::MAX && ring[fv as usize] {
                locked[o] = true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quad_heap_pops_in_the_order_of_the_binary_heap() {
        let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x % 1000
        };
        let start: Vec<u64> = (0..777).map(|_| next()).collect();
        let mut q = QuadHeap::from_vec(start.clone());
        let mut b = std::collections::BinaryHeap::from(start);
        for round in 0..3000 {
            if round % 3 == 0 {
                let v = next();
                q.push(v);
                b.push(v);
            } else {
                assert_eq!(q.pop(), b.pop());
            }
        }
        while let Some(v) = b.pop() {
            assert_eq!(q.pop(), Some(v));
        }
        assert_eq!(q.pop(), None);
    }
    use crate::surface::marching::iso_surface;
    use crate::volume::Geometry;
    use ndarray::Array3;

    #[test]
    fn quadric_of_three_planes_is_minimised_at_their_corner() {
        let mut q = Quadric::plane([1.0, 0.0, 0.0], -1.0, 1.0);
        q.add(&Quadric::plane([0.0, 1.0, 0.0], -2.0, 1.0));
        q.add(&Quadric::plane([0.0, 0.0, 1.0], 3.0, 1.0));
        let p = q.optimum().unwrap();
        assert!((p[0] - 1.0).abs() < 1e-12 && (p[1] - 2.0).abs() < 1e-12);
        assert!((p[2] + 3.0).abs() < 1e-12);
        assert!(q.eval(p) < 1e-20);
        // Distance² to the three planes at the origin: 1 + 4 + 9.
        assert!((q.eval([0.0; 3]) - 14.0).abs() < 1e-12);
        // Two planes only: singular, no optimum; on y = 2 the x–z optimum exists.
        let two = Quadric::plane([1.0, 0.0, 0.0], -1.0, 1.0).sum(&Quadric::plane(
            [0.0, 0.0, 1.0],
            3.0,
            1.0,
        ));
        assert!(two.optimum().is_none());
        let p = two.optimum_on_y(2.0).unwrap();
        assert!((p[0] - 1.0).abs() < 1e-12 && p[1] == 2.0 && (p[2] + 3.0).abs() < 1e-12);
    }

    #[test]
    fn a_ball_decimates_to_the_target_closed_with_its_volume() {
        let g = Geometry::from_spacing([0.5; 3], [0.0; 3]).unwrap();
        let vol = Array3::from_shape_fn((41, 41, 41), |(i, j, k)| {
            let d =
                ((i as f64 - 20.0).powi(2) + (j as f64 - 20.0).powi(2) + (k as f64 - 20.0).powi(2))
                    .sqrt();
            16.0 - d
        });
        let m = iso_surface(&vol, &g, 0.0).unwrap();
        let n = m.faces().len();
        let labels = vec![0u8; n];
        let planes = vec![None; m.vertices().len()];
        let d = decimate(m.vertices(), m.faces(), &labels, &planes, &[], 0, n / 10);
        let r = &d.report;
        assert!(
            r.triangles_after <= n / 10 && r.triangles_after + 4 >= n / 10,
            "{r:?}"
        );
        assert!(r.volume_change.abs() < 0.005, "{r:?}");
        assert_eq!(r.self_intersecting_faces, 0);
        let t = crate::mesh::TriMesh::new(d.vertices.clone(), d.faces.clone())
            .unwrap()
            .topology();
        assert!(t.closed && t.consistently_oriented, "{t:?}");
        assert_eq!(check::genus(&d.faces), Some(0));
        // Every vertex within 0.05 mm of the sphere of radius 8 mm.
        for p in &d.vertices {
            let r = ((p[0] - 10.0).powi(2) + (p[1] - 10.0).powi(2) + (p[2] - 10.0).powi(2)).sqrt();
            assert!((r - 8.0).abs() < 0.05, "{r}");
        }
    }
}
