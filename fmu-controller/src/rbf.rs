//! Gaussian radial basis functions.

use nalgebra::{DMatrix, DVector};

/// Evaluates the Gaussian RBF layer at `z` into `h` (no allocation):
///
/// ```text
/// H_i(z) = exp(−‖z − c_i‖² / b²),   c_i = row i of `centers`
/// ```
///
/// The operation order is numpy's `exp(-sum((z - centers)**2, axis=1) / width**2)`: per row the
/// squared differences are summed left to right, negated, divided by `width·width`, then `exp`.
///
/// `z` has one entry per column of `centers`; `h` has one entry per row.
pub fn rbf_basis(z: &[f64], centers: &DMatrix<f64>, width: f64, h: &mut DVector<f64>) {
    debug_assert_eq!(z.len(), centers.ncols());
    debug_assert_eq!(h.len(), centers.nrows());
    let b2 = width * width;
    let nrows = centers.nrows();
    let c = centers.as_slice(); // column-major: c[j * nrows + i] = centers[(i, j)]
    for (i, hi) in h.iter_mut().enumerate() {
        let mut sq = 0.0;
        for (j, &zj) in z.iter().enumerate() {
            let d = zj - c[j * nrows + i];
            sq += d * d;
        }
        *hi = (-sq / b2).exp();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_centres_by_hand() {
        // z = [1, 2]; c1 = [1, 2] (distance 0), c2 = [0, 0] (‖·‖² = 5); b = 2 → exp(-5/4).
        let centers = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 0.0, 0.0]);
        let mut h = DVector::zeros(2);
        rbf_basis(&[1.0, 2.0], &centers, 2.0, &mut h);
        assert_eq!(h[0], 1.0);
        assert_eq!(h[1], (-1.25f64).exp());
        assert!((h[1] - 0.286_504_796_860_190_1).abs() < 1e-16);
    }

    #[test]
    fn four_dimensional_row_sum_order() {
        // ‖z − c‖² = 0.01 + 0.04 + 0.09 + 0.16 summed left to right, width 0.8.
        let centers = DMatrix::from_row_slice(1, 4, &[0.0, 0.0, 0.0, 0.0]);
        let mut h = DVector::zeros(1);
        rbf_basis(&[0.1, -0.2, 0.3, -0.4], &centers, 0.8, &mut h);
        let sq = ((0.1f64 * 0.1 + 0.2 * 0.2) + 0.3 * 0.3) + 0.4 * 0.4;
        assert_eq!(h[0], (-sq / (0.8 * 0.8)).exp());
    }
}
