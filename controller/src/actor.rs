//! The actor: an RBF estimate `f̂ = Waᵀ·Ha(X)` of the model mismatch, trained on the residual with
//! a critic-gated step.

use nalgebra::{DMatrix, DVector};

/// Critic gate of the actor's learning rate: `g(φ) = 1 + κ·tanh(−φ)`.
#[inline(always)]
pub fn actor_gate(phi: f64, kappa: f64) -> f64 {
    1.0 + kappa * (-phi).tanh()
}

/// One actor update written into `wa_new` (`Na × n`, no allocation):
///
/// ```text
/// Wa ← clip(Wa + [la·g(φ)·Ha·(2·Qe·e)ᵀ − σ·Wa]·h, ±Wa_max),   g(φ) = 1 + κ·tanh(−φ)
/// ```
///
/// `qe` is the diagonal of `Qe`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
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
    assert_eq!(
        wa.shape(),
        wa_new.shape(),
        "Wa and the new Wa must have one shape"
    );
    let la_gate = la * actor_gate(phi, kappa);
    let na = wa.nrows();
    let ha = &ha.as_slice()[..na];
    // Column-major: column j holds the weights of output j. On slices, so the inner loop has no
    // bounds checks and vectorises (through nalgebra's iterators it cost about 3 800
    // instructions a step of the helicopter's 64 × 2 weights, on slices about 400).
    let old = wa.as_slice().chunks_exact(na);
    let new = wa_new.as_mut_slice().chunks_exact_mut(na);
    for (j, (col_old, col_new)) in old.zip(new).enumerate() {
        let grad = 2.0 * (qe[j] * e[j]);
        for ((w_new, &w), &hai) in col_new.iter_mut().zip(col_old).zip(ha) {
            let dw = la_gate * (hai * grad) - sigma * w;
            *w_new = (w + dw * h).clamp(-wa_max, wa_max);
        }
    }
}

/// Compensation `f̂ = clip(Waᵀ·Ha, ±fhat_max)` written into `fhat` (length `n`).
#[inline(always)]
pub fn compensation(wa: &DMatrix<f64>, ha: &DVector<f64>, fhat_max: f64, fhat: &mut DVector<f64>) {
    let ha = ha.as_slice();
    let columns = wa.as_slice().chunks_exact(wa.nrows().max(1));
    for (f, column) in fhat.iter_mut().zip(columns) {
        *f = crate::critic::dot(column, ha).clamp(-fhat_max, fhat_max);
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
    fn compensation_is_clipped_product() {
        let wa = DMatrix::from_row_slice(3, 2, &[1.0, 10.0, 2.0, 20.0, 3.0, 30.0]);
        let ha = DVector::from_vec(vec![1.0, 0.5, 0.25]);
        let mut f = DVector::zeros(2);
        compensation(&wa, &ha, 20.0, &mut f);
        assert_eq!(f[0], 2.75);
        assert_eq!(f[1], 20.0); // 27.5 clipped
    }
}
