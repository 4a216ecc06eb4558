//! Iso-surface of a scalar volume by **marching cubes** (Lorensen & Cline,
//! "Marching cubes: a high resolution 3D surface construction algorithm",
//! SIGGRAPH 1987, Computer Graphics 21(4):163) with a **face-consistent**
//! case table generated here, and the ambiguous faces decided by the
//! **asymptotic decider** (Nielson & Hamann, "The asymptotic decider:
//! resolving the ambiguity in marching cubes", IEEE Visualization 1991).
//!
//! The table is not copied from anywhere: for each of the 256 inside/outside
//! configurations of a cube's corners (and each decision on its ambiguous
//! faces) [`case`] builds the iso-polygons from the faces. A face has 0, 2
//! or 4 crossed edges; with 2 they are joined by one segment, with 4 (two
//! inside corners on a diagonal) the segments cut off either the two inside
//! corners (*separated*) or the two outside ones (*joined*). Each segment is
//! directed so that, seen from outside the cube, the inside corners lie on
//! its left, hence every crossed edge is entered by one segment and left by
//! the other (it lies on two faces) and the segments close into loops, wound
//! counter-clockwise seen from outside the surface. A loop is triangulated by
//! the smallest-area triangulation over edge midpoints in which no diagonal
//! lies in a face of the cube (so no triangle lies in a cube face, where it
//! would overlap the neighbour's or a planar cap's).
//!
//! The decision on an ambiguous face is made from the four values of that
//! face alone: with `a`, `d` the inside and `b`, `c` the outside values
//! (minus the level), the bilinear interpolant's saddle is inside, and the
//! inside corners are joined, when `a·d > b·c` (Nielson & Hamann's test
//! without its division). The two cubes sharing a face compute the same
//! product, so they agree: each crossing vertex lies on a lattice edge and
//! is shared by the four cubes around it, each face segment by the two cubes
//! on the face, and the surface is a closed 2-manifold with as many
//! components as the loops make. Unlike the tetrahedra of [`super::marching`]
//! the result does not depend on the lattice's orientation, and it has about
//! a third of the triangles (axis edges only).
//!
//! Contract as [`super::marching::iso_surface_padded`]: `values[[i, j, k]]`
//! on `geometry` (any direction matrix); inside = value > `level`; below
//! the level outside the array (one layer of padding), an edge to the
//! padding along axis `a` crossed at `pad_fraction[a]` (0 = on the last
//! lattice plane: planar caps). Output in LPS mm, triangles wound
//! counter-clockwise seen from outside (positive
//! [`TriMesh::signed_volume`]). Serial kernel.

use super::marching::{CubeVisitor, MixedCubes, NONE, Slab};
use crate::mesh::{MeshError, TriMesh};
use crate::volume::Geometry;
use nalgebra::Vector3;
use ndarray::Array3;
use std::sync::OnceLock;

/// The iso-surface `value = level` of `values` on `geometry`, with a chosen
/// crossing position towards the padding (see the module docs and
/// [`super::marching::iso_surface_padded`]; `[0.5; 3]` crosses at half an
/// edge). The export reaches it through [`super::Extractor`].
pub fn iso_surface_padded(
    values: &Array3<f64>,
    geometry: &Geometry,
    level: f64,
    pad_fraction: [f64; 3],
) -> Result<TriMesh, MeshError> {
    let (verts, faces) = extract(values, geometry, level, pad_fraction);
    TriMesh::new(verts, faces)
}

// ------------------------------------------------------------ cube geometry
//
// Corner c = bits x, y, z of its offset. Edge e = 4 a + r along axis a, with
// r = bit u + 2 · bit v of its lower corner on the two other axes u < v.
// Face f = 2 a + s: the corners with bit a = s, outward normal (2 s − 1) e_a.

/// The two other axes of `a`, ascending.
const fn others(a: usize) -> (usize, usize) {
    match a {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

/// Lower and upper corner of edge `e`.
const fn edge_corners(e: usize) -> (usize, usize) {
    let a = e / 4;
    let (u, v) = others(a);
    let lo = ((e & 1) << u) | (((e >> 1) & 1) << v);
    (lo, lo | (1 << a))
}

/// The edges lying in face `f`.
fn face_edges(f: usize) -> [usize; 4] {
    let (a, s) = (f / 2, f % 2);
    let mut out = [0; 4];
    let mut n = 0;
    for e in 0..12 {
        let (lo, _) = edge_corners(e);
        if e / 4 != a && (lo >> a) & 1 == s {
            out[n] = e;
            n += 1;
        }
    }
    out
}

/// The corners of face `f` in the order (0, 0), (1, 0), (0, 1), (1, 1) of
/// its two in-plane axes.
fn face_corners(f: usize) -> [usize; 4] {
    let (a, s) = (f / 2, f % 2);
    let (u, v) = others(a);
    [0, 1, 2, 3].map(|r| (s << a) | ((r & 1) << u) | (((r >> 1) & 1) << v))
}

/// The two faces edge `e` lies in.
fn edge_faces(e: usize) -> [usize; 2] {
    let (lo, _) = edge_corners(e);
    let (u, v) = others(e / 4);
    [2 * u + ((lo >> u) & 1), 2 * v + ((lo >> v) & 1)]
}

fn corner_pos(c: usize) -> Vector3<f64> {
    Vector3::new((c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64)
}

fn midpoint(e: usize) -> Vector3<f64> {
    let (lo, hi) = edge_corners(e);
    (corner_pos(lo) + corner_pos(hi)) * 0.5
}

// ------------------------------------------------------------ the case table

/// The iso-polygons of one cube configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// Closed loops of crossed edges (edge ids 0 … 11), each wound
    /// counter-clockwise seen from outside the surface.
    pub loops: Vec<Vec<u8>>,
    /// Triangles of the loops (edge ids, or [`CENTRE`]), same winding.
    pub triangles: Vec<[u8; 3]>,
    /// Edges (bit e) of the one loop triangulated as a fan around the
    /// cube's centre vertex (0 = none).
    pub centre: u16,
}

/// The faces of `code` with four crossed edges (bit `f` for face `f`).
pub fn ambiguous_faces(code: u8) -> u8 {
    let inside = |c: usize| (code >> c) & 1 == 1;
    let mut m = 0;
    for f in 0..6 {
        let n = face_edges(f)
            .iter()
            .filter(|&&e| {
                let (lo, hi) = edge_corners(e);
                inside(lo) != inside(hi)
            })
            .count();
        if n == 4 {
            m |= 1 << f;
        }
    }
    m
}

/// The iso-polygons of inside bits `code` (corner `c` inside when bit `c`
/// is set) with the inside corners of ambiguous face `f` joined when bit `f`
/// of `joined` is set (ignored on the other faces). See the module docs.
pub fn case(code: u8, joined: u8) -> Case {
    let inside = |c: usize| (code >> c) & 1 == 1;
    let crossed = |e: usize| {
        let (lo, hi) = edge_corners(e);
        inside(lo) != inside(hi)
    };
    // next[e]: the crossed edge the loop goes to from e.
    let mut next = [u8::MAX; 12];
    let mut link = |from: usize, to: usize| {
        assert_eq!(next[from], u8::MAX, "edge {from} left twice (code {code})");
        next[from] = to as u8;
    };
    for f in 0..6 {
        let (a, s) = (f / 2, f % 2);
        let mut normal = Vector3::zeros();
        normal[a] = 2.0 * s as f64 - 1.0;
        // Direct e1 → e2 so that points on the inside side (x, sign +1) or
        // on the outside side (sign −1) lie to the left seen from outside.
        let mut segment = |e1: usize, e2: usize, x: Vector3<f64>, sign: f64| {
            let (m1, m2) = (midpoint(e1), midpoint(e2));
            let left = (m2 - m1).cross(&normal).dot(&(x - (m1 + m2) * 0.5)) * sign;
            debug_assert!(left != 0.0);
            if left > 0.0 {
                link(e1, e2);
            } else {
                link(e2, e1);
            }
        };
        let edges: Vec<usize> = face_edges(f).into_iter().filter(|&e| crossed(e)).collect();
        let corners = face_corners(f);
        match edges.len() {
            0 => {}
            2 => {
                let ins: Vec<usize> = corners.into_iter().filter(|&c| inside(c)).collect();
                let x = ins.iter().map(|&c| corner_pos(c)).sum::<Vector3<f64>>() / ins.len() as f64;
                segment(edges[0], edges[1], x, 1.0);
            }
            4 => {
                // Cut off the two corners of one state: the outside ones
                // when the inside corners are joined.
                let cut_inside = (joined >> f) & 1 == 0;
                for c in corners {
                    if inside(c) != cut_inside {
                        continue;
                    }
                    let at: Vec<usize> = face_edges(f)
                        .into_iter()
                        .filter(|&e| {
                            let (lo, hi) = edge_corners(e);
                            lo == c || hi == c
                        })
                        .collect();
                    let sign = if cut_inside { 1.0 } else { -1.0 };
                    segment(at[0], at[1], corner_pos(c), sign);
                }
            }
            n => unreachable!("{n} crossed edges on a face"),
        }
    }
    let mut loops = Vec::new();
    let mut seen = [false; 12];
    for start in 0..12 {
        if !crossed(start) || seen[start] {
            continue;
        }
        let mut l = Vec::new();
        let mut e = start;
        while !seen[e] {
            seen[e] = true;
            l.push(e as u8);
            e = next[e] as usize;
            assert!(e < 12, "open loop (code {code})");
        }
        assert_eq!(e, start, "loop does not close on its start (code {code})");
        loops.push(l);
    }
    let mut triangles = Vec::new();
    let mut centre = 0u16;
    for l in &loops {
        match triangulate(l) {
            Some(t) => triangles.extend(t),
            None => {
                // A fan around a vertex inside the cube (the loop's mean).
                assert_eq!(centre, 0, "two loops need a centre (code {code})");
                for k in 0..l.len() {
                    centre |= 1 << l[k];
                    triangles.push([CENTRE, l[k], l[(k + 1) % l.len()]]);
                }
            }
        }
    }
    Case {
        loops,
        triangles,
        centre,
    }
}

/// The id standing for a cube's centre vertex in [`Case::triangles`]: the
/// mean of the vertices of [`Case::centre`]'s edges.
pub const CENTRE: u8 = 12;

/// Smallest-area triangulation of a loop (over edge midpoints) in which no
/// diagonal joins two edges of one cube face (a diagonal in a face would lie
/// in the face, on the neighbour cube's side as well, where the neighbour's
/// triangles could use or cross it). `None` when every triangulation needs
/// such a diagonal (some loops of 8, 9 and 12 edges).
#[allow(clippy::needless_range_loop)] // the DP reads best[i][k] and best[k][j]
fn triangulate(l: &[u8]) -> Option<Vec<[u8; 3]>> {
    let n = l.len();
    let share = |i: usize, j: usize| {
        let (a, b) = (edge_faces(l[i] as usize), edge_faces(l[j] as usize));
        a.iter().any(|f| b.contains(f))
    };
    let adjacent = |i: usize, j: usize| j == i + 1 || (i == 0 && j == n - 1);
    let chord_ok = |i: usize, j: usize| adjacent(i, j) || !share(i, j);
    let area = |i: usize, j: usize, k: usize| {
        let (a, b, c) = (
            midpoint(l[i] as usize),
            midpoint(l[j] as usize),
            midpoint(l[k] as usize),
        );
        0.5 * (b - a).cross(&(c - a)).norm()
    };
    // best[i][j]: least area of the sub-polygon i … j (i < j) and its apex,
    // None = impossible.
    let mut best = vec![vec![None::<(f64, usize)>; n]; n];
    for i in 0..n - 1 {
        best[i][i + 1] = Some((0.0, usize::MAX));
    }
    for len in 2..n {
        for i in 0..n - len {
            let j = i + len;
            if !chord_ok(i, j) {
                continue;
            }
            let mut b: Option<(f64, usize)> = None;
            for k in i + 1..j {
                if let (Some((x, _)), Some((y, _))) = (best[i][k], best[k][j]) {
                    let c = x + y + area(i, k, j);
                    if b.is_none_or(|(bc, _)| c < bc - 1e-12) {
                        b = Some((c, k));
                    }
                }
            }
            best[i][j] = b;
        }
    }
    best[0][n - 1]?;
    let mut out = Vec::new();
    let mut todo = vec![(0, n - 1)];
    while let Some((i, j)) = todo.pop() {
        if j == i + 1 {
            continue;
        }
        let k = best[i][j].expect("feasible").1;
        out.push([l[i], l[k], l[j]]);
        todo.push((i, k));
        todo.push((k, j));
    }
    Some(out)
}

/// All cases: triangles of `(code, joined & ambiguous[code])` at
/// `tris[start[64 code + joined] .. start[64 code + joined + 1]]`.
struct Table {
    start: Vec<u32>,
    tris: Vec<[u8; 3]>,
    /// [`Case::centre`] of each entry.
    centre: Vec<u16>,
    ambiguous: [u8; 256],
}

fn table() -> &'static Table {
    static T: OnceLock<Table> = OnceLock::new();
    T.get_or_init(|| {
        let mut start = Vec::with_capacity(256 * 64 + 1);
        let mut tris = Vec::new();
        let mut centre = vec![0u16; 256 * 64];
        let mut ambiguous = [0u8; 256];
        for code in 0..=255u8 {
            let amb = ambiguous_faces(code);
            ambiguous[code as usize] = amb;
            for joined in 0..64u8 {
                start.push(tris.len() as u32);
                if joined & !amb == 0 {
                    let c = case(code, joined);
                    tris.extend(c.triangles);
                    centre[64 * code as usize + joined as usize] = c.centre;
                }
            }
        }
        start.push(tris.len() as u32);
        Table {
            start,
            tris,
            centre,
            ambiguous,
        }
    })
}

// ------------------------------------------------------------ extraction

/// Vertex slots per lattice point in a slab: the three axis edges.
const SLOTS: usize = 3;

/// The raw vertices and triangles (before [`TriMesh::new`] merges coincident
/// vertices and drops degenerate triangles). Cubes in the order of
/// [`MixedCubes::visit`], triangles of a cube in table order; a crossing
/// vertex is created the first time a cube asks for it, and stored at its
/// edge's lower end and axis in the slab of that end's plane.
fn extract(
    values: &Array3<f64>,
    geometry: &Geometry,
    level: f64,
    pad_fraction: [f64; 3],
) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
    let (n0, n1, n2) = values.dim();
    let mut verts: Vec<[f64; 3]> = Vec::new();
    let mut faces: Vec<[u32; 3]> = Vec::new();
    if n0 == 0 || n1 == 0 || n2 == 0 {
        return (verts, faces);
    }
    let values = values.as_standard_layout();
    let data = values.as_slice().expect("standard layout");
    let cubes = MixedCubes::new(data, [n0, n1, n2], level);
    let (p0, p1) = (n0 + 2, n1 + 2);
    // About 2 triangles and 1 new vertex per mixed cube on smooth fields.
    let n_mixed = cubes.count();
    verts.reserve(n_mixed + n_mixed / 4);
    faces.reserve(2 * n_mixed + n_mixed / 4);
    let mut v = Visitor {
        data,
        dims: [n0 as i64, n1 as i64, n2 as i64],
        pad_fraction,
        geometry,
        level,
        p0,
        table: table(),
        slabs: [Slab::new(p0 * p1 * SLOTS), Slab::new(p0 * p1 * SLOTS)],
        verts: &mut verts,
        faces: &mut faces,
    };
    cubes.visit(&mut v);
    (verts, faces)
}

struct Visitor<'a> {
    data: &'a [f64],
    dims: [i64; 3],
    pad_fraction: [f64; 3],
    geometry: &'a Geometry,
    level: f64,
    p0: usize,
    table: &'static Table,
    slabs: [Slab; 2],
    verts: &'a mut Vec<[f64; 3]>,
    faces: &'a mut Vec<[u32; 3]>,
}

/// Edge corners and face corners as tables for the inner loop.
const EDGE_CORNERS: [(usize, usize); 12] = {
    let mut t = [(0, 0); 12];
    let mut e = 0;
    while e < 12 {
        t[e] = edge_corners(e);
        e += 1;
    }
    t
};

impl Visitor<'_> {
    fn val(&self, q: [i64; 3]) -> f64 {
        let d = self.dims;
        if q[0] < 0 || q[1] < 0 || q[2] < 0 || q[0] >= d[0] || q[1] >= d[1] || q[2] >= d[2] {
            f64::NEG_INFINITY
        } else {
            self.data[((q[0] * d[1] + q[1]) * d[2] + q[2]) as usize]
        }
    }

    /// Crossing fraction towards a padded lattice point.
    fn pad_s(&self, q: [i64; 3]) -> f64 {
        let mut s = f64::INFINITY;
        for ((&x, &n), &f) in q.iter().zip(&self.dims).zip(&self.pad_fraction) {
            if x < 0 || x >= n {
                s = s.min(f);
            }
        }
        if s.is_finite() { s } else { 0.5 }
    }
}

impl CubeVisitor for Visitor<'_> {
    fn layer(&mut self, k: i64) {
        // Plane k + 1 is new; its slab held plane k − 1, which is done.
        self.slabs[((k + 2) & 1) as usize].clear();
    }

    #[inline]
    fn cube(&mut self, o: [i64; 3], code: u32) {
        let p: [[i64; 3]; 8] = std::array::from_fn(|c| {
            [
                o[0] + (c & 1) as i64,
                o[1] + ((c >> 1) & 1) as i64,
                o[2] + ((c >> 2) & 1) as i64,
            ]
        });
        let v: [f64; 8] = std::array::from_fn(|c| self.val(p[c]));
        let amb = self.table.ambiguous[code as usize];
        let mut joined = 0u32;
        if amb != 0 {
            for f in 0..6 {
                if (amb >> f) & 1 == 0 {
                    continue;
                }
                // Corners (0,0), (1,0), (0,1), (1,1) of the face; the inside
                // pair is a diagonal. Same products in both cubes of the face.
                let c = face_corners(f);
                let w = c.map(|c| v[c] - self.level);
                let (d1, d2) = (w[0] * w[3], w[1] * w[2]);
                let (pin, pout) = if (code >> c[0]) & 1 == 1 {
                    (d1, d2)
                } else {
                    (d2, d1)
                };
                if pin > pout {
                    joined |= 1 << f;
                }
            }
        }
        let idx = 64 * code as usize + joined as usize;
        let (s0, s1) = (
            self.table.start[idx] as usize,
            self.table.start[idx + 1] as usize,
        );
        let centre = self.table.centre[idx];
        let mut c_id = NONE;
        if centre != 0 {
            // The mean of the loop's vertices (made first: they exist or are
            // made now, in edge order).
            let mut m = [0.0; 3];
            let mut n = 0.0;
            for e in 0..12 {
                if (centre >> e) & 1 == 1 {
                    let id = self.vertex(e, &p, &v, code);
                    let w = self.verts[id as usize];
                    for a in 0..3 {
                        m[a] += w[a];
                    }
                    n += 1.0;
                }
            }
            self.verts.push(m.map(|x| x / n));
            c_id = (self.verts.len() - 1) as u32;
        }
        for t in s0..s1 {
            let tri = self.table.tris[t];
            let ids = tri.map(|e| {
                if e == CENTRE {
                    c_id
                } else {
                    self.vertex(e as usize, &p, &v, code)
                }
            });
            self.faces.push(ids);
        }
    }
}

impl Visitor<'_> {
    /// The vertex on edge `e` of the cube with corners `p`, values `v`.
    #[inline]
    fn vertex(&mut self, e: usize, p: &[[i64; 3]; 8], v: &[f64; 8], code: u32) -> u32 {
        let (lo, hi) = EDGE_CORNERS[e];
        let q = p[lo];
        let slab = ((q[2] + 1) & 1) as usize;
        let at = ((q[1] + 1) as usize * self.p0 + (q[0] + 1) as usize) * SLOTS + e / 4;
        let id = self.slabs[slab].ids[at];
        if id != NONE {
            return id;
        }
        // a inside, b outside; crossing at fraction s from a.
        let (a, b) = if (code >> lo) & 1 == 1 {
            (lo, hi)
        } else {
            (hi, lo)
        };
        let (va, vb) = (v[a], v[b]);
        let s = if vb.is_finite() {
            ((va - self.level) / (va - vb)).clamp(0.0, 1.0)
        } else {
            // Padding: half way by default, as for a 0/1 mask.
            self.pad_s(p[b])
        };
        let pa = Vector3::new(p[a][0] as f64, p[a][1] as f64, p[a][2] as f64);
        let pb = Vector3::new(p[b][0] as f64, p[b][1] as f64, p[b][2] as f64);
        let w = self.geometry.index_to_world(pa + (pb - pa) * s).mm;
        self.verts.push([w.x, w.y, w.z]);
        let id = (self.verts.len() - 1) as u32;
        let sl = &mut self.slabs[slab];
        sl.ids[at] = id;
        sl.touched.push(at as u32);
        id
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::{HashMap, HashSet};

    /// Closed, consistently oriented, and every vertex's triangles form one
    /// fan (its link is one cycle).
    fn assert_closed_two_manifold(m: &TriMesh) -> Result<(), String> {
        let t = m.topology();
        if !(t.closed && t.consistently_oriented) {
            return Err(format!("{t:?}"));
        }
        let mut link: HashMap<u32, HashMap<u32, u32>> = HashMap::new();
        for f in m.faces() {
            for k in 0..3 {
                let (a, b, c) = (f[k], f[(k + 1) % 3], f[(k + 2) % 3]);
                if link.entry(a).or_default().insert(b, c).is_some() {
                    return Err(format!("vertex {a}: two triangles leave it along {b}"));
                }
            }
        }
        for (v, l) in &link {
            let start = *l.keys().next().unwrap();
            let (mut x, mut n) = (start, 0);
            loop {
                x = l[&x];
                n += 1;
                if x == start || n > l.len() {
                    break;
                }
            }
            if n != l.len() {
                return Err(format!("vertex {v}: more than one fan"));
            }
        }
        Ok(())
    }

    #[test]
    fn every_case_is_closed_loops_using_each_crossed_edge_once() {
        let mut max_loop = 0;
        let mut polygons = 0;
        let mut centred = 0;
        for code in 0..=255u8 {
            let amb = ambiguous_faces(code);
            let inside = |c: usize| (code >> c) & 1 == 1;
            let crossed: Vec<u8> = (0..12u8)
                .filter(|&e| {
                    let (lo, hi) = edge_corners(e as usize);
                    inside(lo) != inside(hi)
                })
                .collect();
            for joined in 0..64u8 {
                if joined & !amb != 0 {
                    continue;
                }
                let c = case(code, joined);
                // Each crossed edge in exactly one loop, once.
                let mut used: Vec<u8> = c.loops.concat();
                used.sort_unstable();
                assert_eq!(used, crossed, "code {code:#04x} joined {joined:#04x}");
                // Consecutive loop edges share a face (a face segment).
                for l in &c.loops {
                    assert!(l.len() >= 3);
                    max_loop = max_loop.max(l.len());
                    polygons += 1;
                    for k in 0..l.len() {
                        let (a, b) = (l[k] as usize, l[(k + 1) % l.len()] as usize);
                        let fa = edge_faces(a);
                        assert!(edge_faces(b).iter().any(|f| fa.contains(f)));
                    }
                }
                // n − 2 triangles per loop (n around a centre), covering
                // each loop edge once in the loop's direction and each
                // diagonal or spoke once each way.
                let expect: usize = c
                    .loops
                    .iter()
                    .map(|l| {
                        let fan = l.iter().all(|&e| (c.centre >> e) & 1 == 1);
                        if fan {
                            centred += 1;
                            assert!(l.len() >= 8, "code {code:#04x}: {l:?}");
                            l.len()
                        } else {
                            assert!(l.iter().all(|&e| (c.centre >> e) & 1 == 0));
                            l.len() - 2
                        }
                    })
                    .sum();
                assert_eq!(c.triangles.len(), expect);
                let mut directed = HashSet::new();
                for t in &c.triangles {
                    for k in 0..3 {
                        assert!(directed.insert((t[k], t[(k + 1) % 3])), "code {code:#04x}");
                    }
                }
                for l in &c.loops {
                    for k in 0..l.len() {
                        let (a, b) = (l[k], l[(k + 1) % l.len()]);
                        assert!(directed.remove(&(a, b)), "code {code:#04x}: rim {a}->{b}");
                    }
                }
                for &(a, b) in &directed {
                    assert!(directed.contains(&(b, a)), "code {code:#04x}: diagonal");
                }
                // No triangle side joins two edges of one face unless it is
                // the loop's segment on that face (checked above: every
                // other side is a diagonal used both ways, or a spoke).
                for t in &c.triangles {
                    for k in 0..3 {
                        let (a, b) = (t[k], t[(k + 1) % 3]);
                        if a == CENTRE || b == CENTRE {
                            continue;
                        }
                        let rim = c.loops.iter().any(|l| {
                            (0..l.len()).any(|i| {
                                let (x, y) = (l[i], l[(i + 1) % l.len()]);
                                (x, y) == (a, b) || (x, y) == (b, a)
                            })
                        });
                        let fa = edge_faces(a as usize);
                        let shared = edge_faces(b as usize).iter().any(|f| fa.contains(f));
                        assert!(rim || !shared, "code {code:#04x}: side {a}-{b} in a face");
                    }
                }
            }
            // Complement symmetry: flipping inside and outside with the
            // opposite decisions gives the same loops reversed.
            for joined in 0..64u8 {
                if joined & !amb != 0 {
                    continue;
                }
                let a = case(code, joined);
                let b = case(!code, !joined & amb);
                let canon = |ls: &[Vec<u8>], rev: bool| {
                    let mut out: Vec<Vec<u8>> = ls
                        .iter()
                        .map(|l| {
                            let mut l = l.clone();
                            if rev {
                                l.reverse();
                            }
                            let m = l.iter().enumerate().min_by_key(|x| x.1).unwrap().0;
                            l.rotate_left(m);
                            l
                        })
                        .collect();
                    out.sort();
                    out
                };
                assert_eq!(canon(&a.loops, false), canon(&b.loops, true), "{code:#04x}");
            }
        }
        assert_eq!(case(0, 0).loops.len(), 0);
        assert_eq!(case(1, 0).loops, vec![vec![0, 4, 8]]);
        // The checkerboard: four corner triangles, around the inside
        // corners when its faces separate them, around the outside ones
        // when they join them.
        let corners = |c: &Case| {
            let mut v: Vec<u8> = c
                .loops
                .iter()
                .map(|l| {
                    assert_eq!(l.len(), 3);
                    let (a, b) = edge_corners(l[0] as usize);
                    let (x, y) = edge_corners(l[1] as usize);
                    if a == x || a == y { a as u8 } else { b as u8 }
                })
                .collect();
            v.sort_unstable();
            v
        };
        assert_eq!(corners(&case(0x69, 0)), vec![0, 3, 5, 6]);
        assert_eq!(corners(&case(0x69, 0x3f)), vec![1, 2, 4, 7]);
        assert_eq!(max_loop, 12);
        assert!(polygons > 1000, "{polygons}");
        // The loops no face-free triangulation exists for (8, 9 and 12 edges).
        assert_eq!(centred, 116, "{centred}");
    }

    /// One loop's vector area (midpoint positions) points from the inside
    /// corners to the outside ones for every unambiguous case with one loop.
    #[test]
    fn loops_are_wound_counter_clockwise_seen_from_outside() {
        let mut checked = 0;
        for code in 1..255u8 {
            if ambiguous_faces(code) != 0 {
                continue;
            }
            let c = case(code, 0);
            if c.loops.len() != 1 {
                continue;
            }
            let mut area = Vector3::zeros();
            for t in &c.triangles {
                let [a, b, d] = t.map(|e| {
                    if e == CENTRE {
                        Vector3::new(0.5, 0.5, 0.5)
                    } else {
                        midpoint(e as usize)
                    }
                });
                area += (b - a).cross(&(d - a));
            }
            let (mut cin, mut cout, mut ni, mut no) = (Vector3::zeros(), Vector3::zeros(), 0, 0);
            for k in 0..8 {
                if (code >> k) & 1 == 1 {
                    cin += corner_pos(k);
                    ni += 1;
                } else {
                    cout += corner_pos(k);
                    no += 1;
                }
            }
            let dir = cout / no as f64 - cin / ni as f64;
            assert!(area.dot(&dir) > 0.0, "code {code:#04x}");
            checked += 1;
        }
        assert!(checked > 100, "{checked}");
    }

    /// Every configuration in a 2 × 2 × 2 field (its one cube inside the
    /// padding) and in 3 × 3 × 3 random fields, with decisions both ways,
    /// gives a closed, oriented 2-manifold of positive volume.
    #[test]
    fn every_configuration_in_a_field_is_a_closed_outward_two_manifold() {
        use rand::{RngExt, SeedableRng};
        let g = Geometry::from_spacing([1.0, 0.7, 1.3], [0.5, -1.0, 2.0]).unwrap();
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut joined_seen = 0;
        for code in 1..=255u32 {
            for trial in 0..6 {
                let vol = Array3::from_shape_fn((2, 2, 2), |(i, j, k)| {
                    let c = i | (j << 1) | (k << 2);
                    let m = if trial == 0 {
                        1.0
                    } else {
                        r.random_range(0.05..1.0)
                    };
                    if (code >> c) & 1 == 1 { m } else { -m }
                });
                for pad in [[0.5; 3], [0.5, 0.0, 0.5]] {
                    let m = iso_surface_padded(&vol, &g, 0.0, pad).unwrap();
                    assert_closed_two_manifold(&m)
                        .unwrap_or_else(|e| panic!("code {code:#04x} {vol:?}: {e}"));
                    assert!(m.signed_volume().0 > 0.0, "code {code:#04x}");
                }
                if ambiguous_faces(code as u8) != 0 {
                    joined_seen += 1;
                }
            }
        }
        assert!(joined_seen > 100);
        for _ in 0..300 {
            let vol = Array3::from_shape_fn((3, 4, 3), |_| r.random_range(-1.0..1.0));
            let m = iso_surface_padded(&vol, &g, 0.0, [0.5, 0.0, 0.5]);
            if let Ok(m) = m {
                assert_closed_two_manifold(&m).unwrap_or_else(|e| panic!("{vol:?}: {e}"));
                assert!(m.signed_volume().0 > 0.0);
            }
        }
    }

    #[test]
    fn a_ball_gives_a_closed_outward_surface_of_the_right_volume() {
        let g = Geometry::from_spacing([0.5, 0.5, 1.0], [0.0; 3]).unwrap();
        let c = [10.0, 10.0, 10.0];
        let r = 6.0;
        let vol = Array3::from_shape_fn((41, 41, 21), |(i, j, k)| {
            let p = [i as f64 * 0.5, j as f64 * 0.5, k as f64];
            let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
            r - d
        });
        let m = iso_surface_padded(&vol, &g, 0.0, [0.5; 3]).unwrap();
        assert_closed_two_manifold(&m).unwrap();
        let v = m.signed_volume().0;
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        assert!((v - exact).abs() / exact < 0.02, "{v} vs {exact}");
        // One vertex per crossed axis edge, no more: a third of the
        // tetrahedra's triangles.
        let tets = super::super::marching::iso_surface(&vol, &g, 0.0).unwrap();
        let ratio = tets.faces().len() as f64 / m.faces().len() as f64;
        assert!((2.5..3.6).contains(&ratio), "{ratio}");
    }

    /// The field of a real airway (NasalSeg P001, as `surface_from_stack`
    /// builds it): a closed, oriented 2-manifold without self-intersections,
    /// of the tetrahedra's volume to 0.5 %, with about a third of their
    /// triangles.
    #[test]
    fn a_nasalseg_field_gives_a_closed_two_manifold_without_self_intersections() {
        use crate::surface::{check, marching, test_field};
        let Some(f) = test_field::p001() else { return };
        let (values, g) = f.sampled(1);
        let (i_in, i_out) = (f.i_in, f.i_out);
        let y_in = f.stack.y_mm(i_in) * f.k;
        let pad = [0.5, 0.0, 0.5];
        let cubes = iso_surface_padded(&values, &g, 0.0, pad).unwrap();
        let tets = marching::iso_surface_padded(&values, &g, 0.0, pad).unwrap();
        assert_closed_two_manifold(&cubes).unwrap();
        assert_eq!(cubes.repairs().merged_vertices, 0);
        assert_eq!(cubes.repairs().dropped_degenerate_faces, 0);
        let (vc, vt) = (cubes.signed_volume().0, tets.signed_volume().0);
        assert!(vc > 0.0 && (vc / vt - 1.0).abs() < 0.005, "{vc} vs {vt}");
        let ratio = tets.faces().len() as f64 / cubes.faces().len() as f64;
        assert!((2.8..3.4).contains(&ratio), "{ratio}");
        assert!(cubes.faces().len() > 100_000, "{}", cubes.faces().len());
        let bad = check::self_intersecting_faces(cubes.vertices(), cubes.faces());
        assert!(bad.is_empty(), "{} faces intersect", bad.len());
        // The caps are flat on the first and last slices' planes.
        let y_out = g
            .index_to_world(Vector3::new(0.0, (i_out - i_in) as f64, 0.0))
            .mm
            .y;
        let on = |y: f64| {
            let n = cubes.vertices().iter().filter(|v| (v[1] - y).abs() < 1e-9);
            n.count()
        };
        assert!(on(y_in) > 100 && on(y_out) > 100);
    }
}
