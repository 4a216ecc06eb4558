//! The symmetric eigen-decomposition of the PCA on the system LAPACK
//! (feature `lapack`): `dsyevd` (divide and conquer) from the system
//! OpenBLAS (Debian `libopenblas-dev`, which ships LAPACK inside
//! `libopenblas.so`), declared here directly — two symbols, no binding
//! crates, so enabling the feature recompiles nothing but this crate (the
//! `ndarray-linalg` / `lax` route pulls `openblas-src`, whose build
//! dependency downloads through `ureq` with `aws-lc-sys`, and turns on
//! `num-complex` features that rebuild `nalgebra`, `ndarray` and their
//! dependents).
//!
//! The default build uses nalgebra's pure-Rust `SymmetricEigen`;
//! `tests/pca_lapack.rs` checks that both give the same PCA to 1e-10.

use nalgebra::{DMatrix, DVector};
use std::os::raw::c_char;

#[link(name = "openblas")]
unsafe extern "C" {
    fn dsyevd_(
        jobz: *const c_char,
        uplo: *const c_char,
        n: *const i32,
        a: *mut f64,
        lda: *const i32,
        w: *mut f64,
        work: *mut f64,
        lwork: *const i32,
        iwork: *mut i32,
        liwork: *const i32,
        info: *mut i32,
    );
}

/// Eigenvalues (ascending) and eigenvectors (columns) of the symmetric
/// matrix `a` by LAPACK `dsyevd`; `Err` with LAPACK's `info` when it fails
/// (the matrix is not finite, or `n` overflows a 32-bit LAPACK integer).
pub fn symmetric_eigen(a: DMatrix<f64>) -> Result<(DVector<f64>, DMatrix<f64>), String> {
    let n = a.nrows();
    assert_eq!(n, a.ncols(), "symmetric_eigen needs a square matrix");
    if n == 0 {
        return Ok((DVector::zeros(0), a));
    }
    if a.iter().any(|v| !v.is_finite()) {
        return Err("the matrix has non-finite entries".into());
    }
    let ni = i32::try_from(n).map_err(|_| format!("n = {n} is too large for LAPACK"))?;
    let mut a = a; // column-major, as LAPACK wants it
    let mut w = vec![0.0f64; n];
    let (jobz, uplo) = (b'V' as c_char, b'L' as c_char);
    let mut info = 0i32;
    // workspace query
    let mut wq = 0.0f64;
    let mut iwq = 0i32;
    let minus1 = -1i32;
    // SAFETY: every pointer refers to a live buffer of the size LAPACK is
    // told (n × n matrix with lda = n, n eigenvalues; the query writes one
    // value to each work pointer).
    unsafe {
        dsyevd_(
            &jobz,
            &uplo,
            &ni,
            a.as_mut_slice().as_mut_ptr(),
            &ni,
            w.as_mut_ptr(),
            &mut wq,
            &minus1,
            &mut iwq,
            &minus1,
            &mut info,
        );
    }
    if info != 0 {
        return Err(format!("dsyevd workspace query: info = {info}"));
    }
    let lwork = wq as i32;
    let liwork = iwq;
    let mut work = vec![0.0f64; lwork.max(1) as usize];
    let mut iwork = vec![0i32; liwork.max(1) as usize];
    // SAFETY: as above, with work buffers of the sizes the query returned.
    unsafe {
        dsyevd_(
            &jobz,
            &uplo,
            &ni,
            a.as_mut_slice().as_mut_ptr(),
            &ni,
            w.as_mut_ptr(),
            work.as_mut_ptr(),
            &lwork,
            iwork.as_mut_ptr(),
            &liwork,
            &mut info,
        );
    }
    if info != 0 {
        return Err(format!("dsyevd: info = {info}"));
    }
    Ok((DVector::from_vec(w), a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenpairs_reconstruct_the_matrix() {
        let a = DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 1.0]);
        let (w, v) = symmetric_eigen(a.clone()).unwrap();
        assert!(w[0] <= w[1] && w[1] <= w[2]);
        let r = &v * DMatrix::from_diagonal(&w) * v.transpose();
        assert!((r - a).amax() < 1e-13);
    }
}
