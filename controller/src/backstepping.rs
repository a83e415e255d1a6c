//! Backstepping error variables of docs/design.md §3.

use nalgebra::DVector;

/// Backstepping errors and the derivative of the virtual control, written into `z1`, `z2`,
/// `alpha_dot` (length `n` each, no allocation), with `K1 = diag(k1)`:
///
/// ```text
/// z1 = x1 − xd
/// α  = −K1·z1 + ẋd          (virtual control: the desired x2)
/// z2 = x2 − α
/// α̇  = −K1·(x2 − ẋd) + ẍd
/// ```
///
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn backstepping(
    x1: &[f64],
    x2: &[f64],
    xd: &[f64],
    dxd: &[f64],
    ddxd: &[f64],
    k1: &DVector<f64>,
    z1: &mut DVector<f64>,
    z2: &mut DVector<f64>,
    alpha_dot: &mut DVector<f64>,
) {
    for i in 0..z1.len() {
        let z1_i = x1[i] - xd[i];
        let alpha_i = -k1[i] * z1_i + dxd[i];
        z1[i] = z1_i;
        z2[i] = x2[i] - alpha_i;
        alpha_dot[i] = -k1[i] * (x2[i] - dxd[i]) + ddxd[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn by_hand() {
        // x1 = [1, 2], x2 = [3, 4], xd = [0.5, 1], ẋd = [1, -1], ẍd = [0.25, 0.5], K1 = diag(2, 3)
        // z1 = [0.5, 1]; α = [-1 + 1, -3 - 1] = [0, -4]; z2 = [3, 8];
        // α̇ = [-2·2 + 0.25, -3·5 + 0.5] = [-3.75, -14.5]
        let k1 = DVector::from_vec(vec![2.0, 3.0]);
        let (mut z1, mut z2, mut ad) = (DVector::zeros(2), DVector::zeros(2), DVector::zeros(2));
        backstepping(
            &[1.0, 2.0],
            &[3.0, 4.0],
            &[0.5, 1.0],
            &[1.0, -1.0],
            &[0.25, 0.5],
            &k1,
            &mut z1,
            &mut z2,
            &mut ad,
        );
        assert_eq!(z1.as_slice(), &[0.5, 1.0]);
        assert_eq!(z2.as_slice(), &[3.0, 8.0]);
        assert_eq!(ad.as_slice(), &[-3.75, -14.5]);
    }
}
