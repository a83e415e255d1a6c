//! The actor: an RBF estimate `f̂ = Waᵀ·Ha(X)` of the model mismatch, trained on the residual with
//! a critic-gated step.

use nalgebra::{DMatrix, DVector};

/// Critic gate of the actor's learning rate: `g(φ) = 1 + κ·tanh(−φ)`.
pub fn actor_gate(phi: f64, kappa: f64) -> f64 {
    1.0 + kappa * (-phi).tanh()
}

/// One actor update written into `wa_new` (`Na × n`, no allocation):
///
/// ```text
/// Wa ← clip(Wa + [la·g(φ)·Ha·(2·Qe·e)ᵀ − σ·Wa]·h, ±Wa_max),   g(φ) = 1 + κ·tanh(−φ)
/// ```
///
/// `qe` is the diagonal of `Qe`. Evaluated in numpy's order:
/// `Wa_ij + ((la·g)·(Ha_i·(2·(q_j·e_j))) − σ·Wa_ij)·h`.
#[allow(clippy::too_many_arguments)]
pub fn actor_update(
    wa: &DMatrix<f64>,
    ha: &DVector<f64>,
    e: &DVector<f64>,
    qe: &DVector<f64>,
    phi: f64,
    la: f64,
    kappa: f64,
    sigma: f64,
    h: f64,
    wa_max: f64,
    wa_new: &mut DMatrix<f64>,
) {
    let la_gate = la * actor_gate(phi, kappa);
    for j in 0..wa.ncols() {
        let grad = 2.0 * (qe[j] * e[j]);
        let col_old = wa.column(j);
        let mut col_new = wa_new.column_mut(j);
        for i in 0..wa.nrows() {
            let w = col_old[i];
            let dw = la_gate * (ha[i] * grad) - sigma * w;
            col_new[i] = (w + dw * h).clamp(-wa_max, wa_max);
        }
    }
}

/// `Σ_i w_i·h_i` in the order of OpenBLAS's `dgemv_n` for a 2-row matrix (what numpy's
/// `Wa.T @ Ha` calls for `n = 2`): per group of four terms
/// `t += fma(w_i, h_i, w_{i+1}·h_{i+1})`, `t += fma(w_{i+2}, h_{i+2}, w_{i+3}·h_{i+3})`, the
/// tail fused one by one. Bit-identical to numpy 2.4 / scipy-openblas 0.3.31 for the default
/// `Na = 64`, `n = 2`; a faithful dot product otherwise.
pub fn gemv_column(w: &[f64], h: &[f64]) -> f64 {
    debug_assert_eq!(w.len(), h.len());
    let n = w.len();
    let mut t = 0.0;
    let mut i = 0;
    while i + 4 <= n {
        t += w[i].mul_add(h[i], w[i + 1] * h[i + 1]);
        t += w[i + 2].mul_add(h[i + 2], w[i + 3] * h[i + 3]);
        i += 4;
    }
    while i < n {
        t = w[i].mul_add(h[i], t);
        i += 1;
    }
    t
}

/// Compensation `f̂ = clip(Waᵀ·Ha, ±fhat_max)` written into `fhat` (length `n`); each component
/// `Σ_i Wa_ij·Ha_i` is [`gemv_column`].
pub fn compensation(wa: &DMatrix<f64>, ha: &DVector<f64>, fhat_max: f64, fhat: &mut DVector<f64>) {
    let na = wa.nrows();
    let w = wa.as_slice(); // column-major: column j is w[j·Na .. (j+1)·Na]
    for (j, fj) in fhat.iter_mut().enumerate() {
        let s = gemv_column(&w[j * na..(j + 1) * na], ha.as_slice());
        *fj = s.clamp(-fhat_max, fhat_max);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gate_by_hand() {
        assert_eq!(actor_gate(0.0, 1.0), 1.0);
        assert!((actor_gate(1.0, 0.5) - (1.0 - 0.5 * 1f64.tanh())).abs() < 1e-16);
        assert!(actor_gate(-1e9, 1.0) == 2.0);
    }

    #[test]
    fn one_update_by_hand() {
        // Na = 2, n = 2; Wa = [[1, 0], [0, -1]], Ha = [0.5, 1], e = [0.1, -0.2], Qe = I,
        // φ = 0 (gate 1), la = 2, σ = 0.5, h = 0.1.
        // grad = [0.2, -0.4]; la·Ha·gradᵀ = [[0.2, -0.4], [0.4, -0.8]]
        // dWa = that − 0.5·Wa = [[-0.3, -0.4], [0.4, -0.3]]; Wa + 0.1·dWa:
        let wa = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let ha = DVector::from_vec(vec![0.5, 1.0]);
        let e = DVector::from_vec(vec![0.1, -0.2]);
        let qe = DVector::from_vec(vec![1.0, 1.0]);
        let mut wa_new = DMatrix::zeros(2, 2);
        actor_update(
            &wa,
            &ha,
            &e,
            &qe,
            0.0,
            2.0,
            1.0,
            0.5,
            0.1,
            100.0,
            &mut wa_new,
        );
        let expected = [[0.97, -0.04], [0.04, -1.03]];
        for i in 0..2 {
            for j in 0..2 {
                assert!((wa_new[(i, j)] - expected[i][j]).abs() < 1e-15, "{i},{j}");
            }
        }
        // Clipping.
        actor_update(
            &wa,
            &ha,
            &e,
            &qe,
            0.0,
            2.0,
            1.0,
            0.5,
            0.1,
            0.99,
            &mut wa_new,
        );
        assert_eq!(wa_new[(0, 0)], 0.97);
        assert_eq!(wa_new[(1, 1)], -0.99);
    }

    #[test]
    fn gemv_column_is_a_dot_product() {
        for n in [0, 1, 3, 4, 7, 64] {
            let w: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin()).collect();
            let h: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).cos()).collect();
            let exact: f64 = w.iter().zip(&h).map(|(a, b)| a * b).sum();
            assert!((gemv_column(&w, &h) - exact).abs() < 1e-14, "n = {n}");
        }
    }

    #[test]
    fn compensation_is_clipped_product() {
        let wa = DMatrix::from_row_slice(3, 2, &[1.0, 10.0, 2.0, 20.0, 3.0, 30.0]);
        let ha = DVector::from_vec(vec![1.0, 0.5, 0.25]);
        let mut f = DVector::zeros(2);
        compensation(&wa, &ha, 20.0, &mut f);
        assert_eq!(f[0], 2.75);
        assert_eq!(f[1], 20.0); // 27.5 clipped
    }
}
