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
use std::collections::HashMap;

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
                    let inside: Vec<usize> = t.iter().copied().filter(|&c| v[c] > level).collect();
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
                            let pa = Vector3::new(p[a][0] as f64, p[a][1] as f64, p[a][2] as f64);
                            let pb = Vector3::new(p[b][0] as f64, p[b][1] as f64, p[b][2] as f64);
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
    TriMesh::new(verts, faces)
}

/// The surface of a binary mask (level 0.5 of its 0/1 indicator).
pub fn mask_surface(mask: &Array3<bool>, geometry: &Geometry) -> Result<TriMesh, MeshError> {
    iso_surface(&mask.mapv(|b| if b { 1.0 } else { 0.0 }), geometry, 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
