//! The critic: a TD-trained RBF estimate `Ĵ(X) = Wc·Hc(X)` of the long-term mismatch cost.

use nalgebra::DVector;

/// Result of one critic update ([`critic_update`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticStep {
    /// `J = Wc·Hp`, the value at the previous features with the weights before the update.
    pub j: f64,
    /// `Jn = Wc·Hn`, the value at the new features with the weights before the update.
    pub jn: f64,
    /// TD residual `φ = I·h + γ·(Jn − J)`.
    pub phi: f64,
    /// Reported estimate `Ĵ = max(0, J)`.
    pub j_hat: f64,
}

/// Instantaneous residual cost `I = eᵀ·Qe·e` with diagonal `Qe` (`qe` its diagonal), in
/// numpy's order `(e @ Qe) @ e`: `w_i = e_i·q_i`, then the fused chain
/// `fma(w_{n−1}, e_{n−1}, … fma(w_1, e_1, w_0·e_0))` (OpenBLAS `ddot` for short vectors).
#[inline(always)]
pub fn residual_cost(e: &DVector<f64>, qe: &DVector<f64>) -> f64 {
    let mut cost = 0.0;
    for (i, (&ei, &qi)) in e.as_slice().iter().zip(qe.as_slice()).enumerate() {
        let w = ei * qi;
        cost = if i == 0 { w * ei } else { w.mul_add(ei, cost) };
    }
    cost
}

/// `Σ x_i·y_i` in the summation order of OpenBLAS's `ddot` kernel for AVX-512 (SkylakeX; what
/// numpy's `a @ b` calls on the reference machine): blocks of 32 into four 8-lane fused
/// accumulators, folded to 4 lanes, blocks of 8 into those, the four accumulators summed,
/// then the lanes pairwise; the tail (`n mod 16`) fused one by one. Bit-identical to numpy
/// for `n` a multiple of 32 (the default `Nc = 32`, checked against numpy 2.4 /
/// scipy-openblas 0.3.31); a faithful dot product for any `n`.
///
/// Written lane by lane so that, inlined into code compiled for AVX2 + FMA (the controller's
/// sample), the 8-lane accumulators become 256-bit FMAs; the operations per lane are the same.
#[inline(always)]
pub fn dot_blas(x: &[f64], y: &[f64]) -> f64 {
    assert_eq!(x.len(), y.len(), "dot_blas: lengths differ");
    let n = x.len();
    let n16 = n & !15;
    let n32 = n16 & !31;
    let mut dot = 0.0;
    if n16 > 0 {
        // acc8[8·r + l]: accumulator r ∈ 0..4, lane l ∈ 0..8.
        let mut acc8 = [0.0f64; 32];
        for (xb, yb) in x[..n32].chunks_exact(32).zip(y[..n32].chunks_exact(32)) {
            for ((a, &xj), &yj) in acc8.iter_mut().zip(xb).zip(yb) {
                *a = xj.mul_add(yj, *a);
            }
        }
        // acc4[4·r + l] = lanes l and l + 4 of accumulator r.
        let mut acc4 = [0.0f64; 16];
        for (k, a) in acc4.iter_mut().enumerate() {
            let (r, l) = (k / 4, k % 4);
            *a = acc8[8 * r + l] + acc8[8 * r + l + 4];
        }
        // Blocks of 8 into accumulators 0 and 1.
        for (xb, yb) in x[n32..n16].chunks_exact(8).zip(y[n32..n16].chunks_exact(8)) {
            for ((a, &xj), &yj) in acc4[..8].iter_mut().zip(xb).zip(yb) {
                *a = xj.mul_add(yj, *a);
            }
        }
        let mut s = [0.0f64; 4];
        for (l, sl) in s.iter_mut().enumerate() {
            *sl = ((acc4[l] + acc4[4 + l]) + acc4[8 + l]) + acc4[12 + l];
        }
        dot = (s[0] + s[2]) + (s[1] + s[3]);
    }
    for (&xj, &yj) in x[n16..].iter().zip(&y[n16..]) {
        dot = yj.mul_add(xj, dot);
    }
    dot
}

/// [`dot_blas`] in AVX2 intrinsics, the same lanes and the same order (so the same bits): the
/// 8-lane accumulators of a block of 32 are two 4-lane registers each (`V_q`, elements `4q..4q+4`
/// of the block, `q ∈ 0..8`), folded as `A_r = V_{2r} + V_{2r+1}`; blocks of 8 into `A_0`, `A_1`;
/// `S = ((A_0 + A_1) + A_2) + A_3`; `(s_0 + s_2) + (s_1 + s_3)` as the 128-bit halves added,
/// then the two lanes; the tail fused one by one. What LLVM makes of the lane-by-lane form is
/// 128-bit FMAs with blends and spills (~120 instructions for 32 elements, ~30 here).
///
/// Always inlined, without `target_feature` of its own, into the controller's AVX2 sample.
///
/// # Safety
/// The CPU must support AVX2 and FMA, and the caller must be compiled for them.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unused_unsafe)] // the intrinsics are safe here from Rust 1.87, unsafe before
pub(crate) unsafe fn dot_blas_avx2(x: &[f64], y: &[f64]) -> f64 {
    use std::arch::x86_64::*;
    assert_eq!(x.len(), y.len(), "dot_blas: lengths differ");
    let n = x.len();
    let n16 = n & !15;
    let n32 = n16 & !31;
    let mut dot = 0.0;
    if n16 > 0 {
        let (xp, yp) = (x.as_ptr(), y.as_ptr());
        // SAFETY: AVX2 and FMA (caller); every load reads [i, i + 4) with i + 4 ≤ n16 ≤ n.
        unsafe {
            let ld = |p: *const f64, i: usize| _mm256_loadu_pd(p.add(i));
            let mut v = [_mm256_setzero_pd(); 8];
            let mut i = 0;
            while i < n32 {
                for (q, vq) in v.iter_mut().enumerate() {
                    *vq = _mm256_fmadd_pd(ld(xp, i + 4 * q), ld(yp, i + 4 * q), *vq);
                }
                i += 32;
            }
            let mut a = [0; 4].map(|_| _mm256_setzero_pd());
            for (r, ar) in a.iter_mut().enumerate() {
                *ar = _mm256_add_pd(v[2 * r], v[2 * r + 1]);
            }
            while i < n16 {
                a[0] = _mm256_fmadd_pd(ld(xp, i), ld(yp, i), a[0]);
                a[1] = _mm256_fmadd_pd(ld(xp, i + 4), ld(yp, i + 4), a[1]);
                i += 8;
            }
            let s = _mm256_add_pd(_mm256_add_pd(_mm256_add_pd(a[0], a[1]), a[2]), a[3]);
            let p = _mm_add_pd(_mm256_castpd256_pd128(s), _mm256_extractf128_pd::<1>(s));
            dot = _mm_cvtsd_f64(_mm_add_sd(p, _mm_unpackhi_pd(p, p)));
        }
    }
    for (&xj, &yj) in x[n16..].iter().zip(&y[n16..]) {
        dot = yj.mul_add(xj, dot);
    }
    dot
}

/// One TD update of the critic weights, written into `wc_new` (no allocation):
///
/// ```text
/// J  = Wc·Hp,   Jn = Wc·Hn,   φ = I·h + γ·(Jn − J)
/// Wc ← clip(Wc + lc·φ·Hp/(1 + ‖Hp‖²)·h, ±Wc_max),   Ĵ = max(0, J)
/// ```
///
/// `hp` are the stored features of the previous sample (all zeros at the first update, so the
/// weights do not move then), `hn` the features of the new sample, `cost` = `I` =
/// [`residual_cost`]. The dot products are [`dot_blas`]; the element update is evaluated as numpy
/// does: `((lc·φ)·Hp_i)/norm·h`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn critic_update(
    wc: &DVector<f64>,
    hp: &DVector<f64>,
    hn: &DVector<f64>,
    cost: f64,
    h: f64,
    gamma: f64,
    lc: f64,
    wc_max: f64,
    wc_new: &mut DVector<f64>,
) -> CriticStep {
    // SAFETY: AVX2 = false uses no CPU feature beyond the baseline.
    unsafe { critic_update_on::<false>(wc, hp, hn, cost, h, gamma, lc, wc_max, wc_new).0 }
}

/// [`critic_update`] with the dot products in AVX2 ([`dot_blas_avx2`]) if `AVX2`, else
/// [`dot_blas`]; they agree bit for bit. Also returns whether a new weight is NaN: clipped to
/// the finite `±Wc_max`, the weights are finite exactly when none is (the controller's
/// finiteness check, folded into the update loop).
///
/// # Safety
/// With `AVX2 = true` the CPU must support AVX2 and FMA and the caller must be compiled for
/// them (this is always inlined).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn critic_update_on<const AVX2: bool>(
    wc: &DVector<f64>,
    hp: &DVector<f64>,
    hn: &DVector<f64>,
    cost: f64,
    h: f64,
    gamma: f64,
    lc: f64,
    wc_max: f64,
    wc_new: &mut DVector<f64>,
) -> (CriticStep, bool) {
    let dot = |a: &[f64], b: &[f64]| {
        #[cfg(target_arch = "x86_64")]
        if AVX2 {
            // SAFETY: the caller's contract for AVX2 = true.
            return unsafe { dot_blas_avx2(a, b) };
        }
        dot_blas(a, b)
    };
    let (wc_s, hp_s) = (wc.as_slice(), hp.as_slice());
    let j = dot(wc_s, hp_s);
    let jn = dot(wc_s, hn.as_slice());
    let phi = cost * h + gamma * (jn - j);
    let norm = 1.0 + dot(hp_s, hp_s);
    let lc_phi = lc * phi;
    let wc_new = wc_new.as_mut_slice();
    let mut nan = false;
    for ((w_new, &w), &hpi) in wc_new.iter_mut().zip(wc.as_slice()).zip(hp.as_slice()) {
        let v = (w + lc_phi * hpi / norm * h).clamp(-wc_max, wc_max);
        nan |= v.is_nan();
        *w_new = v;
    }
    // Python's max(0.0, J): 0.0 unless J > 0.
    let j_hat = if j > 0.0 { j } else { 0.0 };
    (CriticStep { j, jn, phi, j_hat }, nan)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_blas_is_a_dot_product() {
        for n in [0, 1, 2, 5, 16, 31, 32, 33, 64, 100] {
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let y: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
            let exact: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
            assert!((dot_blas(&x, &y) - exact).abs() < 1e-13, "n = {n}");
        }
        // n = 32: the lane structure, by hand with exactly representable products.
        let x: Vec<f64> = (0..32).map(|i| (1u64 << i) as f64).collect();
        let y = vec![1.0; 32];
        assert_eq!(dot_blas(&x, &y), (u32::MAX as f64));
    }

    /// The AVX2 form gives [`dot_blas`]'s bits, for lengths with and without whole blocks.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn dot_blas_avx2_equals_dot_blas() {
        if !crate::exp::has_avx2_fma() {
            return;
        }
        for n in [
            0, 1, 7, 8, 15, 16, 17, 24, 31, 32, 33, 40, 48, 63, 64, 65, 100, 128,
        ] {
            for seed in 0..20 {
                let x: Vec<f64> = (0..n)
                    .map(|i| ((i * 7 + seed) as f64 * 0.37).sin() * 1e3)
                    .collect();
                let y: Vec<f64> = (0..n)
                    .map(|i| ((i + 3 * seed) as f64 * 0.11).cos())
                    .collect();
                // SAFETY: AVX2 and FMA are available (checked above).
                let v = unsafe { dot_blas_avx2(&x, &y) };
                assert_eq!(v.to_bits(), dot_blas(&x, &y).to_bits(), "n = {n}");
            }
        }
    }

    /// The NaN flag of `critic_update_on` is set exactly when a new weight is NaN.
    #[test]
    fn nan_flag_reports_nan_weights() {
        let wc = DVector::from_vec(vec![0.3, -0.7, 0.1]);
        let hn = DVector::from_vec(vec![0.2, 0.4, 0.6]);
        let mut wc_new = DVector::zeros(3);
        for (hp, cost, want) in [
            (vec![0.1, 0.2, 0.3], 1.5, false),
            (vec![0.1, 0.2, 0.3], f64::INFINITY, false), // clipped to ±Wc_max: finite
            (vec![0.0, 0.2, 0.3], f64::NAN, true),
            (vec![f64::NAN, 0.2, 0.3], 1.5, true),
        ] {
            let hp = DVector::from_vec(hp);
            // SAFETY: AVX2 = false uses no CPU feature beyond the baseline.
            let (_, nan) = unsafe {
                critic_update_on::<false>(&wc, &hp, &hn, cost, 1e-3, 0.9, 5.0, 100.0, &mut wc_new)
            };
            assert_eq!(nan, want, "{hp}");
            assert_eq!(nan, wc_new.iter().any(|w| w.is_nan()));
        }
    }

    #[test]
    fn cost_is_weighted_square() {
        let e = DVector::from_vec(vec![0.5, -2.0]);
        let q = DVector::from_vec(vec![1.0, 0.25]);
        assert_eq!(residual_cost(&e, &q), 0.25 + 1.0);
    }

    #[test]
    fn one_update_by_hand() {
        // Wc = [1, -2], Hp = [0.5, 0.25], Hn = [1, 0], I = 2, h = 0.1, γ = 0.5, lc = 2.
        // J = 0.5 − 0.5 = 0, Jn = 1, φ = 0.2 + 0.5 = 0.7, norm = 1 + 0.3125 = 1.3125
        // ΔWc = 2·0.7·Hp/1.3125·0.1 → [0.0533…, 0.02666…]
        let wc = DVector::from_vec(vec![1.0, -2.0]);
        let hp = DVector::from_vec(vec![0.5, 0.25]);
        let hn = DVector::from_vec(vec![1.0, 0.0]);
        let mut wc_new = DVector::zeros(2);
        let s = critic_update(&wc, &hp, &hn, 2.0, 0.1, 0.5, 2.0, 100.0, &mut wc_new);
        assert_eq!(s.j, 0.0);
        assert_eq!(s.jn, 1.0);
        assert!((s.phi - 0.7).abs() < 1e-15);
        assert_eq!(s.j_hat, 0.0);
        assert!((wc_new[0] - (1.0 + 1.4 * 0.5 / 1.3125 * 0.1)).abs() < 1e-15);
        assert!((wc_new[1] - (-2.0 + 1.4 * 0.25 / 1.3125 * 0.1)).abs() < 1e-15);
        assert!((wc_new[0] - 1.053_333_333_333_333_3).abs() < 1e-15);

        // Clipping at ±Wc_max, and Ĵ = J when positive.
        let hp = DVector::from_vec(vec![1.0, 0.0]);
        let s = critic_update(&wc, &hp, &hn, 2.0, 0.1, 0.5, 2.0, 1.01, &mut wc_new);
        assert_eq!(s.j, 1.0);
        assert_eq!(s.j_hat, 1.0);
        assert_eq!(wc_new[0], 1.01);
        assert_eq!(wc_new[1], -1.01);
    }

    #[test]
    fn zero_previous_features_leave_weights_unchanged() {
        let wc = DVector::from_vec(vec![0.3, -0.7, 0.1]);
        let hp = DVector::zeros(3);
        let hn = DVector::from_vec(vec![0.2, 0.4, 0.6]);
        let mut wc_new = DVector::zeros(3);
        let s = critic_update(&wc, &hp, &hn, 1.5, 0.001, 0.999, 5.0, 100.0, &mut wc_new);
        assert_eq!(wc_new, wc);
        assert_eq!(s.j, 0.0);
        assert_eq!(s.j_hat, 0.0);
        // Jn = 0.06 − 0.28 + 0.06 = −0.16
        assert!((s.jn + 0.16).abs() < 1e-16);
        assert!((s.phi - (1.5 * 0.001 - 0.999 * 0.16)).abs() < 1e-16);
    }
}
