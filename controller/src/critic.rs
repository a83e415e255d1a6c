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

/// `Σ a_i·b_i` summed in four interleaved partial sums (`i mod 4`), added at the end: the four
/// chains are independent, so the sum vectorises and does not wait on one addition at a time
/// (a single running sum of the controller's 32- and 64-term products cost about 700
/// instructions a step of the helicopter, this about 200). A faithful dot product; the order
/// is fixed, so the result is the same on every CPU.
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "dot: lengths differ");
    let mut acc = [0.0f64; 4];
    let (a4, b4) = (a.chunks_exact(4), b.chunks_exact(4));
    let (a_rest, b_rest) = (a4.remainder(), b4.remainder());
    for (x, y) in a4.zip(b4) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    for (l, (x, y)) in a_rest.iter().zip(b_rest).enumerate() {
        acc[l] += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Instantaneous residual cost `I = eᵀ·Qe·e` with diagonal `Qe` (`qe` its diagonal).
#[inline(always)]
pub fn residual_cost(e: &DVector<f64>, qe: &DVector<f64>) -> f64 {
    e.iter().zip(qe.iter()).map(|(ei, qi)| ei * qi * ei).sum()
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
/// [`residual_cost`].
#[allow(clippy::too_many_arguments)]
#[inline(always)]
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
    // On slices: through nalgebra's iterators the update loop does not vectorise.
    let (wc, hp, hn) = (wc.as_slice(), hp.as_slice(), hn.as_slice());
    let j = dot(wc, hp);
    let jn = dot(wc, hn);
    let phi = cost * h + gamma * (jn - j);
    let step = lc * phi / (1.0 + dot(hp, hp)) * h;
    for ((w_new, &w), &hpi) in wc_new.as_mut_slice().iter_mut().zip(wc).zip(hp) {
        *w_new = (w + step * hpi).clamp(-wc_max, wc_max);
    }
    CriticStep {
        j,
        jn,
        phi,
        j_hat: j.max(0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_is_a_dot_product_for_every_length() {
        for n in [0, 1, 2, 3, 4, 5, 7, 8, 31, 32, 33, 64] {
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let y: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
            let plain: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
            assert!((dot(&x, &y) - plain).abs() < 1e-14, "n = {n}");
        }
        // Exactly representable products: exact.
        let x: Vec<f64> = (0..10).map(|i| f64::from(1u32 << i)).collect();
        assert_eq!(dot(&x, &[1.0; 10]), 1023.0);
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
