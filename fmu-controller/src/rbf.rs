//! Gaussian radial basis functions (placeholder until the vectorised kernel lands).

use nalgebra::{DMatrix, DVector};

/// Evaluates `H_i(z) = exp(−‖z − c_i‖² / b²)` into `h` (`c_i` row `i` of `centers`).
pub fn rbf_basis(z: &[f64], centers: &DMatrix<f64>, width: f64, h: &mut DVector<f64>) {
    rbf_basis_libm(z, centers, width, h)
}

/// [`rbf_basis`] with the platform's `f64::exp`.
pub fn rbf_basis_libm(z: &[f64], centers: &DMatrix<f64>, width: f64, h: &mut DVector<f64>) {
    let b2 = width * width;
    for (i, hi) in h.iter_mut().enumerate() {
        let sq: f64 = z
            .iter()
            .enumerate()
            .map(|(j, zj)| (zj - centers[(i, j)]).powi(2))
            .sum();
        *hi = (-sq / b2).exp();
    }
}
