//! The actor: an RBF estimate `f̂ = Waᵀ·Ha(X)` of the model mismatch, trained on the residual with
//! a critic-gated step.

use nalgebra::{DMatrix, DVector};

/// Critic gate of the actor's learning rate: `g(φ) = 1 + κ·tanh(−φ)`.
#[inline]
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
#[inline(always)]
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
    actor_update_gated(wa, ha, e, qe, la_gate, sigma, h, wa_max, wa_new);
}

/// [`actor_update`] with the gated rate `la·g(φ)` already computed (the controller computes it
/// before the actor's RBF layer, so that `tanh`'s latency overlaps that work).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn actor_update_gated(
    wa: &DMatrix<f64>,
    ha: &DVector<f64>,
    e: &DVector<f64>,
    qe: &DVector<f64>,
    la_gate: f64,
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
    let na = wa.nrows();
    let ha = &ha.as_slice()[..na];
    let n = wa.ncols();
    let (e, qe) = (&e.as_slice()[..n], &qe.as_slice()[..n]);
    // Column-major: column j is [j·Na, (j + 1)·Na).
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

/// `Σ_i w_i·h_i` in the order of OpenBLAS's `dgemv_n` for a 2-row matrix (what numpy's
/// `Wa.T @ Ha` calls for `n = 2`): per group of four terms
/// `t += fma(w_i, h_i, w_{i+1}·h_{i+1})`, `t += fma(w_{i+2}, h_{i+2}, w_{i+3}·h_{i+3})`, the
/// tail fused one by one. Bit-identical to numpy 2.4 / scipy-openblas 0.3.31 for the default
/// `Na = 64`, `n = 2`; a faithful dot product otherwise.
#[inline(always)]
pub fn gemv_column(w: &[f64], h: &[f64]) -> f64 {
    assert_eq!(w.len(), h.len(), "gemv_column: lengths differ");
    let n4 = w.len() & !3;
    let mut t = 0.0;
    for (wb, hb) in w[..n4].chunks_exact(4).zip(h[..n4].chunks_exact(4)) {
        t += wb[0].mul_add(hb[0], wb[1] * hb[1]);
        t += wb[2].mul_add(hb[2], wb[3] * hb[3]);
    }
    for (&wi, &hi) in w[n4..].iter().zip(&h[n4..]) {
        t = wi.mul_add(hi, t);
    }
    t
}

/// Two [`gemv_column`]s over the same `h` in one pass (their serial sums interleaved, so the
/// two dependency chains overlap); each result is exactly its [`gemv_column`].
#[inline(always)]
fn gemv_columns2(w0: &[f64], w1: &[f64], h: &[f64]) -> (f64, f64) {
    assert!(
        w0.len() == h.len() && w1.len() == h.len(),
        "gemv: lengths differ"
    );
    let n4 = h.len() & !3;
    let (mut t0, mut t1) = (0.0, 0.0);
    let blocks = w0[..n4]
        .chunks_exact(4)
        .zip(w1[..n4].chunks_exact(4))
        .zip(h[..n4].chunks_exact(4));
    for ((a, b), hb) in blocks {
        t0 += a[0].mul_add(hb[0], a[1] * hb[1]);
        t1 += b[0].mul_add(hb[0], b[1] * hb[1]);
        t0 += a[2].mul_add(hb[2], a[3] * hb[3]);
        t1 += b[2].mul_add(hb[2], b[3] * hb[3]);
    }
    for ((&a, &b), &hi) in w0[n4..].iter().zip(&w1[n4..]).zip(&h[n4..]) {
        t0 = a.mul_add(hi, t0);
        t1 = b.mul_add(hi, t1);
    }
    (t0, t1)
}

/// Compensation `f̂ = clip(Waᵀ·Ha, ±fhat_max)` written into `fhat` (length `n`); each component
/// `Σ_i Wa_ij·Ha_i` is [`gemv_column`].
#[inline(always)]
pub fn compensation(wa: &DMatrix<f64>, ha: &DVector<f64>, fhat_max: f64, fhat: &mut DVector<f64>) {
    let na = wa.nrows();
    let w = wa.as_slice(); // column-major: column j is w[j·Na .. (j+1)·Na]
    let ha = ha.as_slice();
    let fhat = fhat.as_mut_slice();
    let mut j = 0;
    while j + 2 <= fhat.len() {
        let (s0, s1) = gemv_columns2(&w[j * na..(j + 1) * na], &w[(j + 1) * na..(j + 2) * na], ha);
        fhat[j] = s0.clamp(-fhat_max, fhat_max);
        fhat[j + 1] = s1.clamp(-fhat_max, fhat_max);
        j += 2;
    }
    if j < fhat.len() {
        let s = gemv_column(&w[j * na..(j + 1) * na], ha);
        fhat[j] = s.clamp(-fhat_max, fhat_max);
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
    fn paired_columns_equal_single_columns() {
        for n in [0, 1, 3, 4, 7, 64, 65] {
            let w0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin()).collect();
            let w1: Vec<f64> = (0..n).map(|i| (i as f64 * 1.7).cos() * 1e3).collect();
            let h: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).cos()).collect();
            let (a, b) = gemv_columns2(&w0, &w1, &h);
            assert_eq!(a.to_bits(), gemv_column(&w0, &h).to_bits(), "n = {n}");
            assert_eq!(b.to_bits(), gemv_column(&w1, &h).to_bits(), "n = {n}");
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
