//! The actor: an RBF estimate `f̂ = Waᵀ·Ha(X)` of the model mismatch, trained on the residual with
//! a critic-gated step.

use nalgebra::{DMatrix, DVector};

/// Critic gate of the actor's learning rate: `g(φ) = 1 + κ·tanh(−φ)`.
///
/// `tanh` is [`dynamics::glibc::tanh`], glibc's bits (what numpy's are) without the libm call.
/// Always inlined, so it compiles with the caller's FMA (the controller's AVX2 + FMA sample;
/// elsewhere through a software FMA, the same bits).
#[inline(always)]
pub fn actor_gate(phi: f64, kappa: f64) -> f64 {
    1.0 + kappa * dynamics::glibc::tanh(-phi)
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

/// [`actor_update_gated`] followed by the unclipped compensation sums `Σ_i Wa_new,ij·Ha_i`
/// ([`gemv_column`] order) for `n = 2`, in one AVX2 pass over the rows: the new weights of a
/// block of 4 rows are used for the sums while still in registers. Element-wise the update is
/// `Wa_ij + ((la·g)·(Ha_i·grad_j) − σ·Wa_ij)·h`, clipped, as in [`actor_update_gated`] (no FMA:
/// each product and sum rounded on its own, so the same bits); the sums keep [`gemv_column`]'s
/// per-column order, `t_j += fma(w_i, h_i, w_{i+1}·h_{i+1})`, `t_j += fma(w_{i+2}, …)` with the
/// two columns in the two lanes of one 128-bit register.
///
/// `wa`, `wa_new` are column-major `Na × 2`, `grad_j = 2·(q_j·e_j)`. Returns the two sums and
/// whether a new weight is NaN: with a finite `wa_max` (the configuration is validated) a
/// clipped weight is NaN or finite, so that is the finiteness check of `Wa` for free.
///
/// # Safety
/// The CPU must support AVX2 and FMA, and the caller must be compiled for them (this is
/// always inlined).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(clippy::too_many_arguments)]
#[allow(unused_unsafe)] // the intrinsics are safe here from Rust 1.87, unsafe before
pub(crate) unsafe fn actor_update_compensation2_avx2(
    wa: &[f64],
    ha: &[f64],
    grad: [f64; 2],
    la_gate: f64,
    sigma: f64,
    h: f64,
    wa_max: f64,
    wa_new: &mut [f64],
) -> ([f64; 2], bool) {
    use std::arch::x86_64::*;
    let na = ha.len();
    assert!(
        wa.len() == 2 * na && wa_new.len() == 2 * na,
        "Wa, Ha and the new Wa must be Na x 2, Na and Na x 2"
    );
    let (w0, w1) = wa.split_at(na);
    let (n0, n1) = wa_new.split_at_mut(na);
    let end = na & !3;
    let update = |w: f64, hg: f64| (w + (la_gate * hg - sigma * w) * h).clamp(-wa_max, wa_max);
    let mut i = 0;
    // SAFETY: AVX2 and FMA (caller); every load and store is [i, i + 4) with i + 4 ≤ end ≤ na,
    // inside ha, w0, w1, n0, n1 (each of length na).
    let (mut t, mut nan) = unsafe {
        let (lg, sg, hv) = (
            _mm256_set1_pd(la_gate),
            _mm256_set1_pd(sigma),
            _mm256_set1_pd(h),
        );
        let (lo, hi) = (_mm256_set1_pd(-wa_max), _mm256_set1_pd(wa_max));
        let (g0, g1) = (_mm256_set1_pd(grad[0]), _mm256_set1_pd(grad[1]));
        // max(lo, x) then min(hi, ·): x when x is NaN or inside, as f64::clamp.
        let upd = |w: __m256d, hg: __m256d| {
            let dw = _mm256_sub_pd(_mm256_mul_pd(lg, hg), _mm256_mul_pd(sg, w));
            _mm256_min_pd(
                hi,
                _mm256_max_pd(lo, _mm256_add_pd(w, _mm256_mul_pd(dw, hv))),
            )
        };
        let mut t = _mm_setzero_pd();
        let mut nan = _mm256_setzero_pd();
        while i < end {
            let hb = _mm256_loadu_pd(ha.as_ptr().add(i));
            let a = upd(_mm256_loadu_pd(w0.as_ptr().add(i)), _mm256_mul_pd(hb, g0));
            let b = upd(_mm256_loadu_pd(w1.as_ptr().add(i)), _mm256_mul_pd(hb, g1));
            _mm256_storeu_pd(n0.as_mut_ptr().add(i), a);
            _mm256_storeu_pd(n1.as_mut_ptr().add(i), b);
            nan = _mm256_or_pd(nan, _mm256_cmp_pd::<_CMP_UNORD_Q>(a, b));
            // Even rows [a_i, b_i, a_{i+2}, b_{i+2}], odd rows [a_{i+1}, b_{i+1}, …] and the
            // matching h: u = [fma(a_i, h_i, a_{i+1}·h_{i+1}), the same for b, then rows
            // i+2, i+3]: both columns' terms, in the order of their sums.
            let even = _mm256_unpacklo_pd(a, b);
            let odd = _mm256_unpackhi_pd(a, b);
            let h_even = _mm256_movedup_pd(hb);
            let h_odd = _mm256_permute_pd::<0b1111>(hb);
            let u = _mm256_fmadd_pd(even, h_even, _mm256_mul_pd(odd, h_odd));
            t = _mm_add_pd(t, _mm256_castpd256_pd128(u));
            t = _mm_add_pd(t, _mm256_extractf128_pd::<1>(u));
            i += 4;
        }
        let mut tt = [0.0; 2];
        _mm_storeu_pd(tt.as_mut_ptr(), t);
        (tt, _mm256_movemask_pd(nan) != 0)
    };
    for k in end..na {
        let a = update(w0[k], ha[k] * grad[0]);
        let b = update(w1[k], ha[k] * grad[1]);
        n0[k] = a;
        n1[k] = b;
        nan |= a.is_nan() | b.is_nan();
        t[0] = a.mul_add(ha[k], t[0]);
        t[1] = b.mul_add(ha[k], t[1]);
    }
    (t, nan)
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

    /// The ported `tanh` keeps the gate the platform's bits (`dynamics::glibc` tests `tanh`
    /// itself on millions of arguments).
    #[test]
    fn gate_matches_the_platform_tanh() {
        let mut s = 0x1357_9bdf_2468_ace0_u64;
        for k in 0..200_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            let phi = match k % 3 {
                0 => 3.0 * u - 0.5,
                1 => 40.0 * u - 20.0,
                _ => u * 2f64.powi((k % 60) - 50),
            };
            for kappa in [1.0, 0.5, 2.5] {
                let want = 1.0 + kappa * std::hint::black_box(-phi).tanh();
                let got = actor_gate(phi, kappa);
                #[cfg(all(target_os = "linux", target_env = "gnu", target_arch = "x86_64"))]
                if std::arch::is_x86_feature_detected!("fma") {
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "phi = {phi:e}, kappa = {kappa}"
                    );
                    continue;
                }
                assert!((got - want).abs() <= 4.0 * f64::EPSILON, "phi = {phi:e}");
            }
        }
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

    /// The fused AVX2 pass gives the bits of `actor_update_gated` and of `gemv_column` on the
    /// new weights, and reports NaN exactly when a new weight is NaN.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn fused_update_and_sums_equal_the_separate_steps() {
        if !crate::exp::has_avx2_fma() {
            return;
        }
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut u = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for na in [1, 3, 4, 5, 8, 13, 64, 67] {
            for (wa_max, e_scale) in [(100.0, 1.0), (0.05, 50.0), (100.0, f64::INFINITY)] {
                let wa = DMatrix::from_fn(na, 2, |_, _| 0.1 * u());
                let ha = DVector::from_fn(na, |i, _| if i == 1 { 0.0 } else { u().abs() });
                let e = DVector::from_vec(vec![e_scale * u(), u()]);
                let qe = DVector::from_vec(vec![1.0, 0.5]);
                let (la_gate, sigma, h) = (3.0 * u().abs(), 0.01, 1e-3);
                let mut want = DMatrix::zeros(na, 2);
                actor_update_gated(&wa, &ha, &e, &qe, la_gate, sigma, h, wa_max, &mut want);
                let grad = [2.0 * (qe[0] * e[0]), 2.0 * (qe[1] * e[1])];
                let mut got = DMatrix::zeros(na, 2);
                // SAFETY: AVX2 and FMA are available (checked above).
                let (sums, nan) = unsafe {
                    actor_update_compensation2_avx2(
                        wa.as_slice(),
                        ha.as_slice(),
                        grad,
                        la_gate,
                        sigma,
                        h,
                        wa_max,
                        got.as_mut_slice(),
                    )
                };
                let bits = |m: &DMatrix<f64>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&got), bits(&want), "na = {na}, wa_max = {wa_max}");
                assert_eq!(nan, want.iter().any(|w| w.is_nan()), "na = {na}");
                for (j, sum) in sums.iter().enumerate() {
                    let col = &want.as_slice()[j * na..(j + 1) * na];
                    let s = gemv_column(col, ha.as_slice());
                    assert!(sum.to_bits() == s.to_bits() || (sum.is_nan() && s.is_nan()));
                }
            }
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
