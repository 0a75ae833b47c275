//! Small dense linear algebra on flat row-major buffers, allocation-free for
//! the integrator's inner loop, generic over the arithmetic.

use crate::real::{Mask, Real};

/// A matrix that could not be factorised (not positive definite or not finite).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NotPositiveDefinite;

/// Cholesky factorisation `A = L Lᵀ` in place (n×n, row-major; only the
/// lower triangle is read and written). The mask is clear in lanes whose
/// matrix is not positive definite or not finite; those lanes go on with a
/// unit pivot, so they stay finite, and their results are to be discarded.
#[inline(always)]
pub fn cholesky_factor<R: Real>(a: &mut [R], n: usize) -> R::Mask {
    let mut ok = R::Mask::splat(true);
    let one = R::splat(1.0);
    for j in 0..n {
        let mut diag = a[j * n + j];
        for k in 0..j {
            diag -= a[j * n + k] * a[j * n + k];
        }
        // `diag > 0` is false for NaN; `finite` rejects +inf.
        let good = diag.gt(R::zero()) & diag.finite();
        ok = ok & good;
        let l_jj = R::select(good, diag, one).sqrt();
        a[j * n + j] = l_jj;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / l_jj;
        }
    }
    ok
}

/// Solves `L Lᵀ x = b` with the factor of [`cholesky_factor`]; `b` becomes x.
#[inline(always)]
pub fn cholesky_solve_factored<R: Real>(l: &[R], n: usize, b: &mut [R]) {
    // Forward substitution L y = b, then back substitution Lᵀ x = y.
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i * n + k] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// LU factorisation `A = L U` in place without pivoting (n×n, row-major,
/// full; L has a unit diagonal). Meant for matrices dominated by a
/// symmetric positive definite part, as the stiff integrator's
/// `M/(hγ) + K + hγP` is; the mask is clear in lanes where a pivot is zero
/// or not finite (those go on with a unit pivot and are to be discarded).
#[inline(always)]
pub fn lu_factor<R: Real>(a: &mut [R], n: usize) -> R::Mask {
    let mut ok = R::Mask::splat(true);
    let one = R::splat(1.0);
    for k in 0..n {
        let pivot = a[k * n + k];
        let good = pivot.abs().gt(R::zero()) & pivot.finite();
        ok = ok & good;
        let pivot = R::select(good, pivot, one);
        a[k * n + k] = pivot;
        for i in k + 1..n {
            let l = a[i * n + k] / pivot;
            a[i * n + k] = l;
            for j in k + 1..n {
                let u = a[k * n + j];
                a[i * n + j] -= l * u;
            }
        }
    }
    ok
}

/// Solves `L U x = b` with the factors of [`lu_factor`]; `b` becomes x.
#[inline(always)]
pub fn lu_solve<R: Real>(lu: &[R], n: usize, b: &mut [R]) {
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= lu[i * n + k] * b[k];
        }
        b[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= lu[i * n + k] * b[k];
        }
        b[i] = s / lu[i * n + i];
    }
}

/// Solves `A x = b` for symmetric positive definite `A` (n×n, row-major; only
/// the lower triangle is read) by Cholesky. `A` is overwritten by its factor
/// and `b` by the solution.
pub fn cholesky_solve(a: &mut [f64], n: usize, b: &mut [f64]) -> Result<(), NotPositiveDefinite> {
    if !cholesky_factor(a, n) {
        return Err(NotPositiveDefinite);
    }
    cholesky_solve_factored(a, n, b);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_known_system() {
        let mut a = vec![4.0, 2.0, 0.6, 2.0, 5.0, 1.0, 0.6, 1.0, 3.0];
        let x = [1.0, -2.0, 0.5];
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| a[i * 3 + j] * x[j]).sum())
            .collect();
        cholesky_solve(&mut a, 3, &mut b).unwrap();
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14, "{b:?}");
        }
    }

    #[test]
    fn lu_solves_a_nonsymmetric_system() {
        let mut a = vec![5.0, 1.0, -0.5, 2.0, 4.0, 1.0, -1.0, 0.3, 3.0];
        let x = [0.7, -1.3, 2.0];
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| a[i * 3 + j] * x[j]).sum())
            .collect();
        assert!(lu_factor(&mut a, 3));
        lu_solve(&a, 3, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14, "{b:?}");
        }
        let mut singular = vec![0.0f64, 1.0, 1.0, 0.0];
        assert!(!lu_factor(&mut singular, 2));
        let mut nan = vec![f64::NAN, 0.0, 0.0, 1.0];
        assert!(!lu_factor(&mut nan, 2));
    }

    #[test]
    fn rejects_indefinite_and_nan() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        assert!(cholesky_solve(&mut a, 2, &mut [1.0, 1.0]).is_err());
        let mut a = vec![f64::NAN, 0.0, 0.0, 1.0];
        assert!(cholesky_solve(&mut a, 2, &mut [1.0, 1.0]).is_err());
    }
}
