//! Inside/outside of a closed triangle mesh on a voxel grid (mesh input,
//! `--kind mesh`).
//!
//! Method: **ray parity along the three grid axes, majority vote**. For each
//! axis, every lattice line through the voxel centres is intersected with
//! the triangles (in continuous index space, so any grid orientation works);
//! a voxel centre is inside for that axis when an odd number of hits lies
//! before it. A voxel is inside when at least two of the three axes say so:
//! a small hole lets a few lines of one axis leak, the other two outvote
//! them. Lines are offset by a tiny irrational fraction of a voxel so that
//! they never pass exactly through a mesh vertex or edge (a mesh made on the
//! same lattice, e.g. by [`crate::surface::marching`], has its vertices on
//! lattice lines).
//!
//! A mesh with more than [`VoxelizeParams::max_boundary_share`] of its edges
//! on a boundary (open rims) is refused: parity is meaningless for it.

use super::PrepError;
use crate::mesh::TriMesh;
use crate::volume::Geometry;
use nalgebra::Vector3;
use ndarray::Array3;
use serde::{Deserialize, Serialize};

/// Parameters of the voxelisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VoxelizeParams {
    /// Grid spacing (mm, isotropic).
    pub spacing_mm: f64,
    /// Margin around the mesh's bounding box (mm).
    pub margin_mm: f64,
    /// Largest share of boundary edges accepted (0.001 = 0.1 %: a cut through
    /// a 300 000-triangle airway leaves ≈ 0.2 %, a few missing triangles far less).
    pub max_boundary_share: f64,
}

impl Default for VoxelizeParams {
    fn default() -> Self {
        Self {
            spacing_mm: 0.5,
            margin_mm: 2.0,
            max_boundary_share: 0.001,
        }
    }
}

impl VoxelizeParams {
    /// Checks ranges.
    pub fn validate(&self) -> Result<(), PrepError> {
        if !(self.spacing_mm.is_finite() && self.spacing_mm >= 0.05 && self.spacing_mm <= 5.0) {
            return Err(PrepError::Param {
                field: "spacing_mm",
                message: format!("{} mm is outside 0.05…5", self.spacing_mm),
            });
        }
        if !(self.margin_mm.is_finite() && self.margin_mm >= 0.0) {
            return Err(PrepError::Param {
                field: "margin_mm",
                message: format!("{} must be ≥ 0", self.margin_mm),
            });
        }
        Ok(())
    }
}

/// The axis-aligned LPS grid holding the mesh with the margin.
pub fn grid_for(mesh: &TriMesh, params: &VoxelizeParams) -> (Geometry, [usize; 3]) {
    let (lo, hi) = mesh.bbox();
    let h = params.spacing_mm;
    let mut origin = [0.0; 3];
    let mut sizes = [0usize; 3];
    for a in 0..3 {
        let o = ((lo[a] - params.margin_mm) / h).floor();
        origin[a] = o * h;
        sizes[a] = (((hi[a] + params.margin_mm) / h).ceil() - o) as usize + 1;
    }
    (
        Geometry::from_spacing([h; 3], origin).expect("positive spacing"),
        sizes,
    )
}

/// Refuses a clearly open mesh.
pub fn check_closed(mesh: &TriMesh, params: &VoxelizeParams) -> Result<(), PrepError> {
    let t = mesh.topology();
    let share = t.boundary_edges as f64 / t.edges.max(1) as f64;
    if share > params.max_boundary_share {
        return Err(PrepError::OpenMesh {
            boundary_edges: t.boundary_edges,
            edges: t.edges,
            share,
        });
    }
    Ok(())
}

/// Inside/outside of `mesh` at the voxel centres of (`geometry`, `sizes`).
pub fn voxelize(mesh: &TriMesh, geometry: &Geometry, sizes: [usize; 3]) -> Array3<bool> {
    let verts: Vec<Vector3<f64>> = mesh
        .vertices()
        .iter()
        .map(|v| geometry.world_to_index(&crate::frame::LpsPoint::new(v[0], v[1], v[2])))
        .collect();
    let mut votes = Array3::<u8>::zeros((sizes[0], sizes[1], sizes[2]));
    // Irrational offsets of the lines (fractions of a voxel).
    let eps = [
        1.234_567e-4 * std::f64::consts::SQRT_2,
        2.345_678e-4 * std::f64::consts::PI,
    ];
    for a in 0..3 {
        let (b, c) = ((a + 1) % 3, (a + 2) % 3);
        let (nb, nc) = (sizes[b], sizes[c]);
        let mut hits: Vec<Vec<f64>> = vec![Vec::new(); nb * nc];
        for f in mesh.faces() {
            let p = f.map(|i| verts[i as usize]);
            let bmin = p.iter().map(|q| q[b]).fold(f64::INFINITY, f64::min);
            let bmax = p.iter().map(|q| q[b]).fold(f64::NEG_INFINITY, f64::max);
            let cmin = p.iter().map(|q| q[c]).fold(f64::INFINITY, f64::min);
            let cmax = p.iter().map(|q| q[c]).fold(f64::NEG_INFINITY, f64::max);
            let jb0 = (bmin - eps[0]).ceil().max(0.0) as usize;
            let jc0 = (cmin - eps[1]).ceil().max(0.0) as usize;
            let jb1 = ((bmax - eps[0]).floor()).min(nb as f64 - 1.0);
            let jc1 = ((cmax - eps[1]).floor()).min(nc as f64 - 1.0);
            if jb1 < 0.0 || jc1 < 0.0 {
                continue;
            }
            // 2-D barycentric set-up in the (b, c) plane.
            let (x0, y0) = (p[0][b], p[0][c]);
            let (x1, y1) = (p[1][b], p[1][c]);
            let (x2, y2) = (p[2][b], p[2][c]);
            let det = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0);
            if det == 0.0 {
                continue; // parallel to the lines
            }
            for jb in jb0..=jb1 as usize {
                for jc in jc0..=jc1 as usize {
                    let (x, y) = (jb as f64 + eps[0], jc as f64 + eps[1]);
                    let l1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) / det;
                    let l2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) / det;
                    let l0 = 1.0 - l1 - l2;
                    if l0 < 0.0 || l1 < 0.0 || l2 < 0.0 {
                        continue;
                    }
                    hits[jb * nc + jc].push(l0 * p[0][a] + l1 * p[1][a] + l2 * p[2][a]);
                }
            }
        }
        for jb in 0..nb {
            for jc in 0..nc {
                let h = &mut hits[jb * nc + jc];
                if h.is_empty() {
                    continue;
                }
                h.sort_by(f64::total_cmp);
                let mut next = 0;
                for i in 0..sizes[a] {
                    while next < h.len() && h[next] < i as f64 {
                        next += 1;
                    }
                    if next % 2 == 1 {
                        let mut idx = [0usize; 3];
                        idx[a] = i;
                        idx[b] = jb;
                        idx[c] = jc;
                        votes[idx] += 1;
                    }
                }
            }
        }
    }
    votes.mapv(|v| v >= 2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::marching::mask_surface;

    #[test]
    fn a_mask_surface_voxelises_back_to_the_mask_even_with_a_hole() {
        let g = Geometry::from_spacing([0.6, 0.6, 1.5], [1.0, -2.0, 3.0]).unwrap();
        let m = Array3::from_shape_fn((30, 25, 12), |(i, j, k)| {
            let (x, y, z) = (i as f64 - 14.0, j as f64 - 12.0, (k as f64 - 6.0) * 2.5);
            x * x + y * y + z * z < 100.0 || (i > 3 && i < 8 && j > 2 && j < 20 && k > 2)
        });
        let mesh = mask_surface(&m, &g).unwrap();
        assert!(mesh.topology().closed);
        check_closed(&mesh, &VoxelizeParams::default()).unwrap();
        let back = voxelize(&mesh, &g, [30, 25, 12]);
        assert_eq!(back, m);
        // Drop a few triangles: a small hole is outvoted.
        let faces: Vec<[u32; 3]> = mesh.faces()[3..].to_vec();
        let holed = TriMesh::new(mesh.vertices().to_vec(), faces).unwrap();
        let back = voxelize(&holed, &g, [30, 25, 12]);
        let diff = back.iter().zip(m.iter()).filter(|(a, b)| a != b).count();
        assert!(diff <= 2, "{diff} voxels differ");
        // Half the mesh: refused.
        let n = mesh.faces().len() / 2;
        let half = TriMesh::new(mesh.vertices().to_vec(), mesh.faces()[..n].to_vec()).unwrap();
        let e = check_closed(&half, &VoxelizeParams::default()).unwrap_err();
        assert!(e.to_string().contains("not closed"), "{e}");
    }
}
