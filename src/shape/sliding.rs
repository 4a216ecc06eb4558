//! Sliding semilandmarks: one sliding step of a configuration against a
//! reference, along curve tangents and surface tangent planes.
//!
//! Bending-energy criterion (Bookstein 1997; Gunz, Mitteroecker & Bookstein
//! 2005): with `U` the (p·k) × m matrix of sliding directions (one column per
//! direction, unit length), `L_k = I_k ⊗ L⁻¹_pp` the bending-energy matrix of
//! the reference and `y_c = vec(y − ref)`, the slid configuration is
//! `y − U (Uᵀ L_k U)⁻¹ Uᵀ L_k y_c` — the displacement along the allowed
//! directions that minimises the bending energy of the thin-plate spline from
//! the reference to the specimen. The Procrustes-distance criterion replaces
//! `L_k` by the identity (`y − U Uᵀ y_c`).
//!
//! This is geomorph's `semilandmarks.slide.BE` / `semilandmarks.slide.ProcD`
//! (geomorph 4.0.8, `geomorph.support.code.r`); directions come from
//! `tangents` (curves: the unit vector from `before` to `after`) and
//! `getSurfPCs` (surfaces: the first two principal axes of the five nearest
//! points). Sliding moves points along straight tangents: the slid points lie
//! on the tangents, not exactly on the curves.
//!
//! **Planar groups** ([`Sliders::planes`], our extension for configurations
//! made of coronal slices): the bending-energy matrix is block-diagonal, one
//! block per group, each the 2-D TPS bending-energy matrix of the group's
//! reference points in their (x, z) coordinates. The energy is then
//! `Σ_g vec(y_g − ref_g)ᵀ (I_3 ⊗ L_g) vec(y_g − ref_g)` — each slice's
//! displacement field bent over its own plane — and the sliding system
//! splits into one small system per group, so the cost grows linearly with
//! the number of slices instead of cubically with the number of points. A
//! group whose reference points are too few or collinear for a 2-D spline
//! (fewer than 4 points) slides by Procrustes distance instead. Points in no
//! group do not slide and carry no energy.

use super::data::Sliders;
use super::{Config, ShapeError, ShapeResult};
use nalgebra::{DMatrix, DVector};

/// A direction a point may move along: 0-based point index and unit vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Direction {
    /// The point.
    pub point: usize,
    /// Unit direction (length k).
    pub dir: DVector<f64>,
}

/// The thin-plate-spline kernel: `r² log r` in 2-D, `r` in 3-D (geomorph
/// `Ltemplate`; the 2-D form `r² log r²` differs by a factor 2 that cancels).
pub fn tps_kernel(r: f64, k: usize) -> f64 {
    if k == 2 {
        if r > 0.0 { r * r * r.ln() } else { 0.0 }
    } else {
        r
    }
}

/// The full TPS system matrix `L = [[K, Q], [Qᵀ, 0]]`, `Q = [1, ref]`.
pub fn tps_system(reference: &Config) -> DMatrix<f64> {
    let (p, k) = reference.shape();
    let mut l = DMatrix::zeros(p + k + 1, p + k + 1);
    for i in 0..p {
        for j in (i + 1)..p {
            let r = (reference.row(i) - reference.row(j)).norm();
            let v = tps_kernel(r, k);
            l[(i, j)] = v;
            l[(j, i)] = v;
        }
        l[(i, p)] = 1.0;
        l[(p, i)] = 1.0;
        for d in 0..k {
            l[(i, p + 1 + d)] = reference[(i, d)];
            l[(p + 1 + d, i)] = reference[(i, d)];
        }
    }
    l
}

/// The bending-energy matrix of a reference: the p × p upper-left block of
/// `L⁻¹` (geomorph `Ltemplate`). Errors when points coincide or all lie on a
/// line (2-D) / plane (3-D).
pub fn bending_energy_matrix(reference: &Config) -> ShapeResult<DMatrix<f64>> {
    let p = reference.nrows();
    let l = tps_system(reference);
    let inv = l.lu().try_inverse().ok_or_else(|| {
        ShapeError::Singular(
            "the thin-plate-spline matrix of the reference is singular \
             (coincident or collinear points)"
                .into(),
        )
    })?;
    Ok(inv.view((0, 0), (p, p)).into_owned())
}

/// Bending energy of the spline from `reference` to `y`: `vec(y − ref)ᵀ L_k
/// vec(y − ref)` with `lmat` from [`bending_energy_matrix`] (unit-free when
/// both are of unit size).
pub fn bending_energy(y: &Config, reference: &Config, lmat: &DMatrix<f64>) -> f64 {
    let yc = y - reference;
    let ly = lmat * &yc;
    yc.component_mul(&ly).sum()
}

/// Curve directions of `y` (geomorph `tangents(..., scaled = TRUE)`): for each
/// slider, the unit vector from `before` to `after`. A zero-length tangent
/// gives no direction (the point stays fixed), as geomorph drops zero columns.
pub fn curve_directions(sliders: &Sliders, y: &Config) -> Vec<Direction> {
    sliders
        .curves
        .iter()
        .filter_map(|s| {
            let t = (y.row(s.after) - y.row(s.before)).transpose();
            let n = t.norm();
            (n > 0.0).then(|| Direction {
                point: s.slide,
                dir: t / n,
            })
        })
        .collect()
}

/// Surface directions of `y` (geomorph `getSurfPCs`): for each surface point,
/// the first two principal axes of it and its four nearest points (each
/// oriented by the principal axes of the whole configuration).
pub fn surface_directions(surfaces: &[usize], y: &Config) -> Vec<Direction> {
    let (p, k) = y.shape();
    if surfaces.is_empty() || k != 3 {
        return Vec::new();
    }
    let centred = |m: &DMatrix<f64>| {
        let mean = m.row_mean();
        let mut c = m.clone();
        for mut r in c.row_iter_mut() {
            r -= &mean;
        }
        c
    };
    let whole = centred(y).svd(false, true);
    let Some(vt_all) = whole.v_t else {
        return Vec::new();
    };
    let mut out = Vec::with_capacity(2 * surfaces.len());
    for &s in surfaces {
        let mut d: Vec<(f64, usize)> = (0..p).map(|j| ((y.row(j) - y.row(s)).norm(), j)).collect();
        d.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let take: Vec<usize> = d.iter().take(5.min(p)).map(|x| x.1).collect();
        let local = centred(&y.select_rows(take.iter()));
        let svd = local.svd(false, true);
        let Some(vt) = svd.v_t else { continue };
        if vt.nrows() < 2 {
            continue;
        }
        for r in 0..2 {
            // geomorph: s = sign(diag(crossprod(V, pc))), row r scaled by s[r]
            let dot: f64 = (0..k).map(|j| vt_all[(j, r)] * vt[(j, r)]).sum();
            let sign = if dot < 0.0 { -1.0 } else { 1.0 };
            let dir = vt.row(r).transpose() * sign;
            if dir.norm() > 0.0 {
                out.push(Direction { point: s, dir });
            }
        }
    }
    out
}

/// All sliding directions of `y` (curves, then surfaces).
pub fn directions(sliders: &Sliders, y: &Config) -> Vec<Direction> {
    let mut d = curve_directions(sliders, y);
    d.extend(surface_directions(&sliders.surfaces, y));
    d
}

/// One bending-energy slide of `y` against `reference` (see the module docs).
pub fn slide_be(
    y: &Config,
    dirs: &[Direction],
    reference: &Config,
    lmat: &DMatrix<f64>,
) -> ShapeResult<Config> {
    let m = dirs.len();
    if m == 0 {
        return Ok(y.clone());
    }
    let yc = y - reference;
    let ly = lmat * &yc; // p × k: (L_k y_c) arranged as a matrix
    let mid = DMatrix::from_fn(m, m, |a, b| {
        lmat[(dirs[a].point, dirs[b].point)] * dirs[a].dir.dot(&dirs[b].dir)
    });
    let rhs = DVector::from_fn(m, |a, _| {
        let da = &dirs[a];
        (0..y.ncols()).map(|d| da.dir[d] * ly[(da.point, d)]).sum()
    });
    let c = match mid.clone().cholesky() {
        Some(ch) => ch.solve(&rhs),
        None => mid.lu().solve(&rhs).ok_or_else(|| {
            ShapeError::Singular("bending energy along the sliding directions".into())
        })?,
    };
    let mut out = y.clone();
    for (a, da) in dirs.iter().enumerate() {
        for d in 0..y.ncols() {
            out[(da.point, d)] -= c[a] * da.dir[d];
        }
    }
    Ok(out)
}

/// The per-group 2-D bending-energy matrices of `reference` (see the module
/// docs): `None` for a group that cannot carry a spline.
pub fn plane_matrices(planes: &[Vec<usize>], reference: &Config) -> Vec<Option<DMatrix<f64>>> {
    planes
        .iter()
        .map(|g| {
            if g.len() < 4 {
                return None;
            }
            let xz = Config::from_fn(g.len(), 2, |i, d| reference[(g[i], 2 * d)]);
            bending_energy_matrix(&xz).ok()
        })
        .collect()
}

/// Rows `idx` of `y`.
fn rows(y: &Config, idx: &[usize]) -> Config {
    y.select_rows(idx.iter())
}

/// Total planar bending energy of `y` against `reference` with the
/// matrices of [`plane_matrices`] (groups without a matrix: Procrustes SS).
pub fn plane_bending_energy(
    y: &Config,
    reference: &Config,
    planes: &[Vec<usize>],
    mats: &[Option<DMatrix<f64>>],
) -> f64 {
    planes
        .iter()
        .zip(mats)
        .map(|(g, l)| {
            let (yg, rg) = (rows(y, g), rows(reference, g));
            match l {
                Some(l) => bending_energy(&yg, &rg, l),
                None => (yg - rg).norm_squared(),
            }
        })
        .sum()
}

/// One bending-energy slide of `y` with planar groups: each group's points
/// slide along their directions against its own 2-D energy.
pub fn slide_be_planes(
    y: &Config,
    dirs: &[Direction],
    reference: &Config,
    planes: &[Vec<usize>],
    mats: &[Option<DMatrix<f64>>],
) -> ShapeResult<Config> {
    let p = y.nrows();
    let mut group = vec![usize::MAX; p];
    let mut local = vec![0; p];
    for (g, pts) in planes.iter().enumerate() {
        for (i, &l) in pts.iter().enumerate() {
            group[l] = g;
            local[l] = i;
        }
    }
    let mut by_group: Vec<Vec<Direction>> = vec![Vec::new(); planes.len()];
    for d in dirs {
        let g = group[d.point];
        if g != usize::MAX {
            by_group[g].push(Direction {
                point: local[d.point],
                dir: d.dir.clone(),
            });
        }
    }
    let mut out = y.clone();
    for ((g, gd), l) in planes.iter().zip(&by_group).zip(mats) {
        if gd.is_empty() {
            continue;
        }
        let (yg, rg) = (rows(y, g), rows(reference, g));
        let slid = match l {
            Some(l) => slide_be(&yg, gd, &rg, l)?,
            None => slide_procd(&yg, gd, &rg),
        };
        for (i, &pt) in g.iter().enumerate() {
            out.set_row(pt, &slid.row(i));
        }
    }
    Ok(out)
}

/// One Procrustes-distance slide: remove the component of `y − ref` along
/// each direction (geomorph `semilandmarks.slide.ProcD`: `y − U Uᵀ y_c`).
pub fn slide_procd(y: &Config, dirs: &[Direction], reference: &Config) -> Config {
    let yc = y - reference;
    let mut out = y.clone();
    for da in dirs {
        let proj: f64 = (0..y.ncols()).map(|d| da.dir[d] * yc[(da.point, d)]).sum();
        for d in 0..y.ncols() {
            out[(da.point, d)] -= proj * da.dir[d];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::data::Slider;

    fn square_with_mid() -> Config {
        // a unit square with a point on the middle of the bottom edge
        Config::from_row_slice(5, 2, &[0., 0., 1., 0., 1., 1., 0., 1., 0.5, 0.])
    }

    #[test]
    fn bending_energy_is_zero_for_affine_maps_and_positive_otherwise() {
        let r = square_with_mid();
        let l = bending_energy_matrix(&r).unwrap();
        let a = nalgebra::Matrix2::new(1.3, 0.2, -0.1, 0.9);
        let mut y = &r * a.transpose();
        for mut row in y.row_iter_mut() {
            row[0] += 0.3;
        }
        let y = Config::from_iterator(5, 2, y.iter().copied());
        assert!(bending_energy(&y, &r, &l).abs() < 1e-12);
        let mut bent = r.clone();
        bent[(4, 1)] = 0.2;
        assert!(bending_energy(&bent, &r, &l) > 1e-3);
    }

    #[test]
    fn sliding_a_displaced_point_back_along_its_tangent_removes_the_bend() {
        let r = square_with_mid();
        let l = bending_energy_matrix(&r).unwrap();
        let mut y = r.clone();
        y[(4, 0)] = 0.7; // moved along the bottom edge only
        let s = Sliders {
            curves: vec![Slider {
                before: 0,
                slide: 4,
                after: 1,
            }],
            surfaces: vec![],
            planes: vec![],
        };
        let dirs = curve_directions(&s, &y);
        let be0 = bending_energy(&y, &r, &l);
        let slid = slide_be(&y, &dirs, &r, &l).unwrap();
        assert!(be0 > 1e-4);
        assert!(bending_energy(&slid, &r, &l) < 1e-20);
        assert!((slid[(4, 0)] - 0.5).abs() < 1e-12 && slid[(4, 1)].abs() < 1e-15);
        let pd = slide_procd(&y, &dirs, &r);
        assert!((pd[(4, 0)] - 0.5).abs() < 1e-15);
    }

    #[test]
    fn planar_groups_slide_each_slice_against_its_own_energy() {
        // two coronal slices (y = 0 and y = 1) holding the same square with a
        // mid-edge point; in each, the mid point is displaced along its edge
        let mut r = Config::zeros(10, 3);
        for s in 0..2 {
            for (i, (x, z)) in [(0., 0.), (1., 0.), (1., 1.), (0., 1.), (0.5, 0.)]
                .iter()
                .enumerate()
            {
                r[(5 * s + i, 0)] = *x;
                r[(5 * s + i, 1)] = s as f64;
                r[(5 * s + i, 2)] = *z;
            }
        }
        let mut y = r.clone();
        y[(4, 0)] = 0.7;
        y[(9, 0)] = 0.2;
        let planes = vec![(0..5).collect::<Vec<_>>(), (5..10).collect()];
        let s = Sliders {
            curves: vec![
                Slider {
                    before: 0,
                    slide: 4,
                    after: 1,
                },
                Slider {
                    before: 5,
                    slide: 9,
                    after: 6,
                },
            ],
            surfaces: vec![],
            planes: planes.clone(),
        };
        s.validate(10, 3).unwrap();
        let mats = plane_matrices(&planes, &r);
        assert!(mats.iter().all(Option::is_some));
        let be0 = plane_bending_energy(&y, &r, &planes, &mats);
        let slid = slide_be_planes(&y, &curve_directions(&s, &y), &r, &planes, &mats).unwrap();
        assert!(be0 > 1e-4);
        assert!(plane_bending_energy(&slid, &r, &planes, &mats) < 1e-20);
        assert!((slid[(4, 0)] - 0.5).abs() < 1e-12 && (slid[(9, 0)] - 0.5).abs() < 1e-12);
        // the points stay in their slice planes
        assert!(slid[(4, 1)].abs() < 1e-15 && (slid[(9, 1)] - 1.0).abs() < 1e-15);
        // a slider whose tangent leaves its group is rejected
        let bad = Sliders {
            curves: vec![Slider {
                before: 0,
                slide: 4,
                after: 6,
            }],
            ..s
        };
        assert!(bad.validate(10, 3).is_err());
    }

    #[test]
    fn coincident_reference_points_are_a_singular_error() {
        let r = Config::from_row_slice(3, 2, &[0., 0., 0., 0., 1., 1.]);
        assert!(matches!(
            bending_energy_matrix(&r),
            Err(ShapeError::Singular(_))
        ));
    }
}
