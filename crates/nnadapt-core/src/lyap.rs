//! Continuous Lyapunov equation AᵀP + PA = −Q (eq. 12), for any Hurwitz A
//! and symmetric positive definite Q.

use nalgebra::DMatrix;

use crate::error::ConfigError;

/// Largest real part of the eigenvalues of A.
pub fn spectral_abscissa(a: &DMatrix<f64>) -> f64 {
    a.complex_eigenvalues().iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
}

/// Solves AᵀP + PA = −Q for P through the Kronecker form
/// (I ⊗ Aᵀ + Aᵀ ⊗ I) vec P = −vec Q, then symmetrises. Checks that A is
/// Hurwitz, Q symmetric positive definite, and that P comes out positive definite.
pub fn solve_lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>, ConfigError> {
    let n = a.nrows();
    if a.ncols() != n || q.nrows() != n || q.ncols() != n {
        return Err(ConfigError::new(
            "",
            format!("expected square A and Q of one size, got A {}×{}, Q {}×{}", a.nrows(), a.ncols(), q.nrows(), q.ncols()),
        ));
    }
    if a.iter().chain(q.iter()).any(|x| !x.is_finite()) {
        return Err(ConfigError::new("", "expected finite entries in A and Q"));
    }
    let abscissa = spectral_abscissa(a);
    if !(abscissa < 0.0) {
        return Err(ConfigError::new(
            "",
            format!("A_c = A − BK must be Hurwitz (all eigenvalues with negative real part); its largest real part is {abscissa}"),
        ));
    }
    if (q - q.transpose()).amax() > 1e-12 * q.amax().max(1.0) || q.clone().cholesky().is_none() {
        return Err(ConfigError::new("", "expected Q symmetric positive definite"));
    }
    let at = a.transpose();
    let eye = DMatrix::<f64>::identity(n, n);
    let lhs = eye.kronecker(&at) + at.kronecker(&eye);
    let rhs = DMatrix::from_iterator(n * n, 1, q.iter().map(|x| -x));
    let vec_p = lhs
        .lu()
        .solve(&rhs)
        .ok_or_else(|| ConfigError::new("", "the Lyapunov equation is singular for this A"))?;
    let p = DMatrix::from_column_slice(n, n, vec_p.as_slice());
    let p = (&p + p.transpose()) * 0.5;
    if p.clone().cholesky().is_none() {
        return Err(ConfigError::new("", "the solved P is not positive definite"));
    }
    Ok(p)
}

/// Residual ‖AᵀP + PA + Q‖_max, for checks.
pub fn residual(a: &DMatrix<f64>, p: &DMatrix<f64>, q: &DMatrix<f64>) -> f64 {
    (a.transpose() * p + p * a + q).amax()
}
