//! Iso-surface of a scalar volume as a closed, outward-oriented [`TriMesh`].
//!
//! Algorithm: **marching tetrahedra** (Doi & Koide, IEICE Trans. E74:214,
//! 1991) — every cube of the voxel-centre lattice is split into six
//! tetrahedra along its main diagonal (the Freudenthal/Kuhn subdivision,
//! which matches on shared faces), and each tetrahedron is cut by the plane
//! pieces where the linear interpolant crosses the iso level. Unlike the
//! cube table of classic marching cubes there is no ambiguous case, so the
//! surface is watertight by construction: each crossing vertex lies on a
//! lattice edge (axis edges, face and cube diagonals) and is shared by every
//! tetrahedron using that edge. The volume is treated as below the level
//! outside the array (one layer of padding), so the surface is closed.
//!
//! The CFD export uses marching cubes ([`super::cubes`], about a third of
//! the triangles on the same field) unless
//! [`super::SurfaceParams::extractor`] asks for these tetrahedra; the lattice
//! sweep over mixed cubes ([`MixedCubes`]) is shared by both.
//!
//! Array contract: `values[[i, j, k]]` on `geometry` (any direction matrix);
//! "inside" = value > `level`. Output in LPS mm, triangles wound
//! counter-clockwise seen from outside (normals point from inside to
//! outside, positive [`TriMesh::signed_volume`]). For a 0/1 mask with level
//! 0.5 the vertices are edge midpoints: every inside voxel centre is inside
//! the surface and every outside one outside. Serial kernel.

use crate::mesh::{MeshError, TriMesh};
use crate::volume::Geometry;
use nalgebra::Vector3;
use ndarray::Array3;

/// The six tetrahedra of the unit cube (corner `c` = bits x, y, z), all
/// sharing the diagonal 0–7.
const TETS: [[usize; 4]; 6] = [
    [0, 1, 3, 7],
    [0, 3, 2, 7],
    [0, 2, 6, 7],
    [0, 6, 4, 7],
    [0, 4, 5, 7],
    [0, 5, 1, 7],
];

/// The iso-surface `value = level` of `values` on `geometry`.
pub fn iso_surface(
    values: &Array3<f64>,
    geometry: &Geometry,
    level: f64,
) -> Result<TriMesh, MeshError> {
    iso_surface_padded(values, geometry, level, [0.5; 3])
}

/// [`iso_surface`] with a chosen crossing position towards the padding:
/// an edge from an inside lattice point to a padded one (outside the array
/// along axis `a`) is crossed at fraction `pad_fraction[a]` of its length
/// (the smallest over the axes it leaves the array by). `0.5` everywhere is
/// [`iso_surface`]; `0.0` along an axis closes the surface exactly on the
/// first and last lattice planes of that axis, so the ends are planar caps
/// (the cut planes of [`crate::surface`]'s inlet and outlet). Vertices that
/// coincide there are merged and the resulting degenerate triangles dropped
/// by [`TriMesh::new`].
pub fn iso_surface_padded(
    values: &Array3<f64>,
    geometry: &Geometry,
    level: f64,
    pad_fraction: [f64; 3],
) -> Result<TriMesh, MeshError> {
    let (verts, faces) = extract(values, geometry, level, pad_fraction);
    TriMesh::new(verts, faces)
}

/// Slots per lattice point in an edge slab: the seven edge directions
/// `d = 1 … 7` (bits x, y, z of the offset to the upper end; slot 0 unused).
const SLOTS: usize = 8;
/// An edge without a vertex yet.
pub(super) const NONE: u32 = u32::MAX;

/// Vertex ids of the crossed edges whose lower end lies on one lattice plane
/// `k`, indexed by `(j + 1) · (n0 + 2) + (i + 1)` and the edge direction.
pub(super) struct Slab {
    pub(super) ids: Vec<u32>,
    /// Entries set since the last clear (cheaper to reset than the whole slab).
    pub(super) touched: Vec<u32>,
}

impl Slab {
    /// A slab of `entries` (lattice points × edge slots) without vertices.
    pub(super) fn new(entries: usize) -> Self {
        Self {
            ids: vec![NONE; entries],
            touched: Vec::new(),
        }
    }
    pub(super) fn clear(&mut self) {
        for &t in &self.touched {
            self.ids[t as usize] = NONE;
        }
        self.touched.clear();
    }
}

/// The mixed cubes of a padded lattice (corners on both sides of the
/// level), visited in a fixed order: `k` outermost, `i` innermost. Shared by
/// marching tetrahedra and [`super::cubes`].
///
/// Cubes whose eight corners are on one side are skipped by one bit of a
/// precomputed mask (63 cubes along k per word, from bit columns of the
/// padded inside mask).
pub(super) struct MixedCubes {
    /// Inside bits of the padded lattice (p = index + 1) by columns along k:
    /// word `q` of column (p_i, p_j) holds the planes p_k = 63 q … 63 q + 63,
    /// so consecutive words overlap by one plane and the two planes of a cube
    /// are always in one word. Layout [q][p_j][p_i]: a sweep along i reads
    /// consecutive words.
    bits: Vec<u64>,
    /// Bit b of `mixed[at(q, p_j, p_i)]` for the cube whose lower corner is
    /// (p_i, p_j, 63 q + b), b < 63.
    mixed: Vec<u64>,
    dims: [usize; 3],
}

/// What a sweep over [`MixedCubes`] does at each cube layer and cube.
pub(super) trait CubeVisitor {
    /// Cube layer `k` (planes `k` and `k + 1`, −1 … n2 − 1) begins; called
    /// for every layer, mixed cubes or not.
    fn layer(&mut self, k: i64);
    /// The mixed cube with lower corner `o` (array index, −1 … n − 1 per
    /// axis) and inside bits `code` (corner `c` = bits x, y, z of its offset).
    fn cube(&mut self, o: [i64; 3], code: u32);
}

impl MixedCubes {
    /// The mixed cubes of `data` (standard layout, shape `dims`, all > 0):
    /// inside = value > `level`, below the level outside the array.
    pub(super) fn new(data: &[f64], dims: [usize; 3], level: f64) -> Self {
        let [n0, n1, n2] = dims;
        let (p0, p1, p2) = (n0 + 2, n1 + 2, n2 + 2);
        let nw = (p2 - 2) / 63 + 1;
        let at = |q: usize, pj: usize, pi: usize| (q * p1 + pj) * p0 + pi;
        let mut bits = vec![0u64; nw * p1 * p0];
        for i in 0..n0 {
            for j in 0..n1 {
                let src = &data[(i * n1 + j) * n2..][..n2];
                for q in 0..nw {
                    let mut w = 0u64;
                    for b in 0..64 {
                        let pk = 63 * q + b;
                        if (1..=n2).contains(&pk) {
                            w |= u64::from(src[pk - 1] > level) << b;
                        }
                    }
                    bits[at(q, j + 1, i + 1)] = w;
                }
            }
        }
        let mut mixed = vec![0u64; nw * p1 * p0];
        for q in 0..nw {
            for pj in 0..p1 - 1 {
                for pi in 0..p0 - 1 {
                    let (a, b, c, d) = (
                        bits[at(q, pj, pi)],
                        bits[at(q, pj, pi + 1)],
                        bits[at(q, pj + 1, pi)],
                        bits[at(q, pj + 1, pi + 1)],
                    );
                    let (all, any) = (a & b & c & d, a | b | c | d);
                    let uniform = (all & (all >> 1)) | (!any & !(any >> 1));
                    mixed[at(q, pj, pi)] = !uniform & ((1u64 << 63) - 1);
                }
            }
        }
        Self { bits, mixed, dims }
    }

    /// Number of mixed cubes.
    pub(super) fn count(&self) -> usize {
        self.mixed.iter().map(|m| m.count_ones() as usize).sum()
    }

    /// Visits every layer and every mixed cube in order.
    pub(super) fn visit(&self, v: &mut impl CubeVisitor) {
        let [n0, n1, n2] = self.dims;
        let (p0, p1) = (n0 + 2, n1 + 2);
        let at = |q: usize, pj: usize, pi: usize| (q * p1 + pj) * p0 + pi;
        let bits = &self.bits;
        for k in -1..n2 as i64 {
            v.layer(k);
            let pk = (k + 1) as usize;
            let (q, b) = (pk / 63, pk % 63);
            for j in -1..n1 as i64 {
                let pj = (j + 1) as usize;
                let row = &self.mixed[at(q, pj, 0)..at(q, pj, p0 - 1)];
                for (pi, &m) in row.iter().enumerate() {
                    if (m >> b) & 1 == 0 {
                        continue;
                    }
                    let column = |pj: usize, pi: usize| ((bits[at(q, pj, pi)] >> b) & 3) as u32;
                    let (c0, c1, c2, c3) = (
                        column(pj, pi),
                        column(pj, pi + 1),
                        column(pj + 1, pi),
                        column(pj + 1, pi + 1),
                    );
                    // Corner bits x, y, z: columns 0–3 at plane k, + 4 at k + 1.
                    let code = (c0 & 1)
                        | ((c1 & 1) << 1)
                        | ((c2 & 1) << 2)
                        | ((c3 & 1) << 3)
                        | ((c0 >> 1) << 4)
                        | ((c1 >> 1) << 5)
                        | ((c2 >> 1) << 6)
                        | ((c3 >> 1) << 7);
                    v.cube([pi as i64 - 1, j, k], code);
                }
            }
        }
    }
}

/// The raw vertices and triangles (before [`TriMesh::new`] merges coincident
/// vertices and drops degenerate triangles).
///
/// Cubes are visited in the order of [`MixedCubes::visit`], the six
/// tetrahedra of a cube in [`TETS`] order, and a crossing vertex is created
/// the first time one of its tetrahedra asks for it, so the output order is
/// fixed by the lattice alone. Each lattice edge joins a corner `c` to
/// `c | d` (the Kuhn tetrahedra are chains of corners), so it is stored at
/// its lower end and direction `d` in the slab of that end's plane: cube
/// layer `k` uses the planes `k` and `k + 1` only.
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
    let dims = [n0 as i64, n1 as i64, n2 as i64];
    let cubes = MixedCubes::new(data, [n0, n1, n2], level);
    let (p0, p1) = (n0 + 2, n1 + 2);
    let pad_s = |q: [i64; 3]| -> f64 {
        let mut s = f64::INFINITY;
        for a in 0..3 {
            if q[a] < 0 || q[a] >= dims[a] {
                s = s.min(pad_fraction[a]);
            }
        }
        if s.is_finite() { s } else { 0.5 }
    };
    let val = |q: [i64; 3]| -> f64 {
        if q[0] < 0 || q[1] < 0 || q[2] < 0 || q[0] >= dims[0] || q[1] >= dims[1] || q[2] >= dims[2]
        {
            f64::NEG_INFINITY
        } else {
            data[(q[0] as usize * n1 + q[1] as usize) * n2 + q[2] as usize]
        }
    };
    // About 3.5 triangles and 1.8 new vertices per mixed cube on smooth fields.
    let n_mixed = cubes.count();
    verts.reserve(2 * n_mixed);
    faces.reserve(4 * n_mixed);
    struct Tets<'a, V, P> {
        val: V,
        pad_s: P,
        geometry: &'a Geometry,
        level: f64,
        p0: usize,
        slabs: [Slab; 2],
        verts: &'a mut Vec<[f64; 3]>,
        faces: &'a mut Vec<[u32; 3]>,
    }
    impl<V: Fn([i64; 3]) -> f64, P: Fn([i64; 3]) -> f64> CubeVisitor for Tets<'_, V, P> {
        fn layer(&mut self, k: i64) {
            // Plane k + 1 is new; its slab held plane k − 1, which is done.
            self.slabs[((k + 2) & 1) as usize].clear();
        }
        fn cube(&mut self, o: [i64; 3], code: u32) {
            cube(
                o,
                code,
                &self.val,
                &self.pad_s,
                self.geometry,
                self.level,
                self.p0,
                &mut self.slabs,
                self.verts,
                self.faces,
            );
        }
    }
    let mut t = Tets {
        val,
        pad_s,
        geometry,
        level,
        p0,
        slabs: [Slab::new(p0 * p1 * SLOTS), Slab::new(p0 * p1 * SLOTS)],
        verts: &mut verts,
        faces: &mut faces,
    };
    cubes.visit(&mut t);
    (verts, faces)
}

/// The triangles of one mixed cube (lower corner `o`, inside bits `code`).
#[allow(clippy::too_many_arguments)]
#[inline]
fn cube(
    o: [i64; 3],
    code: u32,
    val: &impl Fn([i64; 3]) -> f64,
    pad_s: &impl Fn([i64; 3]) -> f64,
    geometry: &Geometry,
    level: f64,
    p0: usize,
    slabs: &mut [Slab; 2],
    verts: &mut Vec<[f64; 3]>,
    faces: &mut Vec<[u32; 3]>,
) {
    let corner = |c: usize| {
        [
            o[0] + (c & 1) as i64,
            o[1] + ((c >> 1) & 1) as i64,
            o[2] + ((c >> 2) & 1) as i64,
        ]
    };
    let p: [[i64; 3]; 8] = std::array::from_fn(corner);
    let v: [f64; 8] = std::array::from_fn(|c| val(p[c]));
    let mut world: [Option<Vector3<f64>>; 8] = [None; 8];
    let mut vid = |a: usize, b: usize, verts: &mut Vec<[f64; 3]>| -> u32 {
        // a inside, b outside; the edge is stored at its lower end.
        let (lo, d) = if a & b == a { (a, b ^ a) } else { (b, a ^ b) };
        let q = p[lo];
        let slab = &mut slabs[((q[2] + 1) & 1) as usize];
        let at = (((q[1] + 1) as usize * p0 + (q[0] + 1) as usize) * SLOTS) + d;
        let id = slab.ids[at];
        if id != NONE {
            return id;
        }
        // Crossing at fraction s from a.
        let (va, vb) = (v[a], v[b]);
        let s = if vb.is_finite() {
            ((va - level) / (va - vb)).clamp(0.0, 1.0)
        } else {
            // Padding: half way by default, as for a 0/1 mask.
            pad_s(p[b])
        };
        let pa = Vector3::new(p[a][0] as f64, p[a][1] as f64, p[a][2] as f64);
        let pb = Vector3::new(p[b][0] as f64, p[b][1] as f64, p[b][2] as f64);
        let w = geometry.index_to_world(pa + (pb - pa) * s).mm;
        verts.push([w.x, w.y, w.z]);
        let id = (verts.len() - 1) as u32;
        slab.ids[at] = id;
        slab.touched.push(at as u32);
        id
    };
    for t in &TETS {
        let mut ins = [0usize; 4];
        let mut outs = [0usize; 4];
        let (mut ni, mut no) = (0, 0);
        for &c in t {
            if (code >> c) & 1 == 1 {
                ins[ni] = c;
                ni += 1;
            } else {
                outs[no] = c;
                no += 1;
            }
        }
        if ni == 0 || no == 0 {
            continue;
        }
        let mut tris = [[0u32; 3]; 2];
        let nt = if ni == 1 {
            let lone = ins[0];
            tris[0] = [
                vid(lone, outs[0], verts),
                vid(lone, outs[1], verts),
                vid(lone, outs[2], verts),
            ];
            1
        } else if no == 1 {
            let lone = outs[0];
            tris[0] = [
                vid(ins[0], lone, verts),
                vid(ins[1], lone, verts),
                vid(ins[2], lone, verts),
            ];
            1
        } else {
            let (a, b) = (ins[0], ins[1]);
            let (c, d) = (outs[0], outs[1]);
            let ac = vid(a, c, verts);
            let ad = vid(a, d, verts);
            let bc = vid(b, c, verts);
            let bd = vid(b, d, verts);
            // Quad ac–ad–bd–bc around the tetrahedron.
            tris[0] = [ac, ad, bd];
            tris[1] = [ac, bd, bc];
            2
        };
        // Orient: normal from the inside corners to the outside ones.
        let mut centre = |cs: &[usize]| {
            let mut s = Vector3::zeros();
            for &c in cs {
                let w = *world[c].get_or_insert_with(|| {
                    geometry
                        .index_to_world(Vector3::new(
                            p[c][0] as f64,
                            p[c][1] as f64,
                            p[c][2] as f64,
                        ))
                        .mm
                });
                s += w;
            }
            s / cs.len() as f64
        };
        let dir = centre(&outs[..no]) - centre(&ins[..ni]);
        for &tri in &tris[..nt] {
            let [a, b, c] = tri.map(|x| Vector3::from(verts[x as usize]));
            let n = (b - a).cross(&(c - a));
            if n.dot(&dir) >= 0.0 {
                faces.push(tri);
            } else {
                faces.push([tri[0], tri[2], tri[1]]);
            }
        }
    }
}

/// The surface of a binary mask (level 0.5 of its 0/1 indicator).
pub fn mask_surface(mask: &Array3<bool>, geometry: &Geometry) -> Result<TriMesh, MeshError> {
    iso_surface(&mask.mapv(|b| if b { 1.0 } else { 0.0 }), geometry, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    /// The previous implementation (edge → vertex `HashMap`, allocation per
    /// tetrahedron), kept as the reference the slab version must reproduce
    /// bit for bit.
    fn reference_raw(
        values: &Array3<f64>,
        geometry: &Geometry,
        level: f64,
        pad_fraction: [f64; 3],
    ) -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let (n0, n1, n2) = values.dim();
        let dims = [n0 as i64, n1 as i64, n2 as i64];
        let pad_s = |q: [i64; 3]| -> f64 {
            let mut s = f64::INFINITY;
            for a in 0..3 {
                if q[a] < 0 || q[a] >= dims[a] {
                    s = s.min(pad_fraction[a]);
                }
            }
            if s.is_finite() { s } else { 0.5 }
        };
        // Padded lattice index p ∈ [-1, n]: value below the level outside.
        let val = |i: i64, j: i64, k: i64| -> f64 {
            if i < 0 || j < 0 || k < 0 || i >= n0 as i64 || j >= n1 as i64 || k >= n2 as i64 {
                f64::NEG_INFINITY
            } else {
                values[[i as usize, j as usize, k as usize]]
            }
        };
        let key = |i: i64, j: i64, k: i64| -> u64 {
            ((i + 1) as u64) | (((j + 1) as u64) << 21) | (((k + 1) as u64) << 42)
        };
        let mut verts: Vec<[f64; 3]> = Vec::new();
        let mut ids: HashMap<(u64, u64), u32> = HashMap::new();
        let mut faces: Vec<[u32; 3]> = Vec::new();
        let corner = |c: usize| [(c & 1) as i64, ((c >> 1) & 1) as i64, ((c >> 2) & 1) as i64];
        for k in -1..n2 as i64 {
            for j in -1..n1 as i64 {
                for i in -1..n0 as i64 {
                    let mut p = [[0i64; 3]; 8];
                    let mut v = [0.0f64; 8];
                    let mut any_in = false;
                    let mut any_out = false;
                    for c in 0..8 {
                        let o = corner(c);
                        p[c] = [i + o[0], j + o[1], k + o[2]];
                        v[c] = val(p[c][0], p[c][1], p[c][2]);
                        if v[c] > level {
                            any_in = true;
                        } else {
                            any_out = true;
                        }
                    }
                    if !(any_in && any_out) {
                        continue;
                    }
                    for t in &TETS {
                        let inside: Vec<usize> =
                            t.iter().copied().filter(|&c| v[c] > level).collect();
                        let outside: Vec<usize> =
                            t.iter().copied().filter(|&c| v[c] <= level).collect();
                        if inside.is_empty() || outside.is_empty() {
                            continue;
                        }
                        let mut vid = |a: usize, b: usize| -> u32 {
                            let (ka, kb) = (
                                key(p[a][0], p[a][1], p[a][2]),
                                key(p[b][0], p[b][1], p[b][2]),
                            );
                            let e = (ka.min(kb), ka.max(kb));
                            *ids.entry(e).or_insert_with(|| {
                                // a inside, b outside: crossing at fraction s from a.
                                let (va, vb) = (v[a], v[b]);
                                let s = if vb.is_finite() {
                                    ((va - level) / (va - vb)).clamp(0.0, 1.0)
                                } else {
                                    // Padding: half way by default, as for a 0/1 mask.
                                    pad_s(p[b])
                                };
                                let pa =
                                    Vector3::new(p[a][0] as f64, p[a][1] as f64, p[a][2] as f64);
                                let pb =
                                    Vector3::new(p[b][0] as f64, p[b][1] as f64, p[b][2] as f64);
                                let w = geometry.index_to_world(pa + (pb - pa) * s).mm;
                                verts.push([w.x, w.y, w.z]);
                                (verts.len() - 1) as u32
                            })
                        };
                        let mut tris: Vec<[u32; 3]> = Vec::new();
                        match (inside.len(), outside.len()) {
                            (1, 3) | (3, 1) => {
                                let (lone, others) = if inside.len() == 1 {
                                    (inside[0], &outside)
                                } else {
                                    (outside[0], &inside)
                                };
                                let e: Vec<u32> = others
                                    .iter()
                                    .map(|&o| {
                                        if inside.len() == 1 {
                                            vid(lone, o)
                                        } else {
                                            vid(o, lone)
                                        }
                                    })
                                    .collect();
                                tris.push([e[0], e[1], e[2]]);
                            }
                            _ => {
                                let (a, b) = (inside[0], inside[1]);
                                let (c, d) = (outside[0], outside[1]);
                                let (ac, ad, bc, bd) = (vid(a, c), vid(a, d), vid(b, c), vid(b, d));
                                // Quad ac–ad–bd–bc around the tetrahedron.
                                tris.push([ac, ad, bd]);
                                tris.push([ac, bd, bc]);
                            }
                        }
                        // Orient: normal from the inside corners to the outside ones.
                        let centre = |cs: &[usize]| {
                            let mut s = Vector3::zeros();
                            for &c in cs {
                                let w = geometry
                                    .index_to_world(Vector3::new(
                                        p[c][0] as f64,
                                        p[c][1] as f64,
                                        p[c][2] as f64,
                                    ))
                                    .mm;
                                s += w;
                            }
                            s / cs.len() as f64
                        };
                        let dir = centre(&outside) - centre(&inside);
                        for tri in tris {
                            let [a, b, c] = tri.map(|x| Vector3::from(verts[x as usize]));
                            let n = (b - a).cross(&(c - a));
                            if n.dot(&dir) >= 0.0 {
                                faces.push(tri);
                            } else {
                                faces.push([tri[0], tri[2], tri[1]]);
                            }
                        }
                    }
                }
            }
        }
        (verts, faces)
    }

    #[test]
    fn a_ball_gives_a_closed_outward_surface_of_the_right_volume() {
        let g = Geometry::from_spacing([0.5, 0.5, 1.0], [0.0; 3]).unwrap();
        let c = [10.0, 10.0, 10.0];
        let r = 6.0;
        let vol = Array3::from_shape_fn((41, 41, 21), |(i, j, k)| {
            let p = [i as f64 * 0.5, j as f64 * 0.5, k as f64];
            let d = ((p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)).sqrt();
            r - d // > 0 inside
        });
        let m = iso_surface(&vol, &g, 0.0).unwrap();
        let t = m.topology();
        assert!(t.closed && t.consistently_oriented, "{t:?}");
        let v = m.signed_volume().0;
        let exact = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        assert!((v - exact).abs() / exact < 0.02, "{v} vs {exact}");
    }

    #[test]
    fn a_mask_touching_the_border_and_with_diagonal_voxels_is_closed() {
        let g = Geometry::from_spacing([1.0; 3], [0.0; 3]).unwrap();
        let mut m = Array3::from_elem((4, 4, 4), false);
        m[[0, 0, 0]] = true;
        m[[1, 1, 1]] = true;
        m[[3, 3, 3]] = true;
        m[[2, 3, 3]] = true;
        let s = mask_surface(&m, &g).unwrap();
        let t = s.topology();
        assert!(t.closed && t.consistently_oriented, "{t:?}");
        assert!(s.signed_volume().0 > 0.0);
    }

    /// Raw output of both implementations, compared bit for bit.
    fn assert_same(values: &Array3<f64>, g: &Geometry, level: f64, pad: [f64; 3]) -> usize {
        let (v0, f0) = reference_raw(values, g, level, pad);
        let (v1, f1) = extract(values, g, level, pad);
        assert_eq!(v0.len(), v1.len(), "vertex count");
        for (n, (a, b)) in v0.iter().zip(&v1).enumerate() {
            assert_eq!(
                a.map(f64::to_bits),
                b.map(f64::to_bits),
                "vertex {n}: {a:?} vs {b:?}"
            );
        }
        assert_eq!(f0, f1, "faces");
        f1.len()
    }

    #[test]
    fn slab_extraction_equals_the_hashmap_reference_on_random_fields() {
        use nalgebra::{Matrix3, Rotation3};
        use rand::{RngExt, SeedableRng};
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        // A rotated, mirrored, anisotropic direction matrix as well as a plain one.
        let rot = Rotation3::from_euler_angles(0.3, -0.7, 1.1).into_inner();
        let tilted = Geometry::new(
            rot * Matrix3::from_diagonal(&Vector3::new(-0.4, 0.9, 1.7)),
            Vector3::new(10.0, -3.5, 2.25),
        )
        .unwrap();
        let plain = Geometry::from_spacing([0.5, 1.5, 0.25], [-1.0, 2.0, 3.0]).unwrap();
        let mut triangles = 0;
        for dim in [(9, 7, 11), (1, 5, 4), (16, 3, 1), (12, 12, 12)] {
            // Continuous values, and coarsely quantised ones (values equal to
            // the level, crossings at s = 0 or 1, coincident vertices), with
            // a few −∞ samples.
            let smooth = Array3::from_shape_fn(dim, |_| r.random_range(-1.0..1.0));
            let steps = Array3::from_shape_fn(dim, |_| match r.random_range(0..40) {
                0 => f64::NEG_INFINITY,
                _ => (r.random_range(-2i32..=2) as f64) * 0.5,
            });
            // NaN is outside and crossed half way, as −∞ (the reference
            // panicked on NaN: such a corner was in neither of its lists).
            let nan = steps.mapv(|v| if v == f64::NEG_INFINITY { f64::NAN } else { v });
            assert_eq!(
                extract(&nan, &tilted, 0.0, [0.5; 3]),
                extract(&steps, &tilted, 0.0, [0.5; 3])
            );
            for values in [&smooth, &steps] {
                for g in [&plain, &tilted] {
                    for (level, pad) in [
                        (0.0, [0.5; 3]),
                        (0.0, [0.5, 0.0, 0.5]),
                        (0.5, [0.0; 3]),
                        (-0.25, [0.3, 0.7, 1.0]),
                    ] {
                        triangles += assert_same(values, g, level, pad);
                    }
                }
            }
            // A standard-layout copy of a transposed field is the same field.
            let t = smooth.clone().reversed_axes();
            let c = t.as_standard_layout().to_owned();
            assert_eq!(
                extract(&t, &plain, 0.1, [0.5; 3]),
                extract(&c, &plain, 0.1, [0.5; 3])
            );
        }
        assert!(triangles > 20_000, "{triangles} triangles compared");
    }

    #[test]
    fn slab_extraction_equals_the_hashmap_reference_on_a_nasalseg_field() {
        use crate::surface::test_field;
        let Some(f) = test_field::p001() else { return };
        // The field as surface_from_stack builds it (field_step 1 and 2).
        for step in [1, 2] {
            let (values, g) = f.sampled(step);
            let n = assert_same(&values, &g, 0.0, [0.5, 0.0, 0.5]);
            assert!(n > 20_000 * (3 - step), "step {step}: {n} triangles");
            // And the finished mesh.
            let (v, f) = reference_raw(&values, &g, 0.0, [0.5, 0.0, 0.5]);
            let old = TriMesh::new(v, f).unwrap();
            let new = iso_surface_padded(&values, &g, 0.0, [0.5, 0.0, 0.5]).unwrap();
            assert_eq!(old.vertices(), new.vertices());
            assert_eq!(old.faces(), new.faces());
        }
    }
}
