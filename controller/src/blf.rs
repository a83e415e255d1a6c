//! Barrier Lyapunov function term, regularised control allocation and the control law of
//! docs/design.md §3.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The allocation matrix could not be factorised (a pivot that is not positive and finite), or
/// its solution is not finite. With `ω > 0` and a finite `Gc` this does not happen:
/// `P = Gc·Gcᵀ + ω·I` is symmetric positive definite.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[error(
    "allocation matrix P = Gc·Gcᵀ + ω·I is singular or not finite (pivot {pivot} at column {column})"
)]
pub struct SingularAllocation {
    /// 0-based column of the failing pivot (or of the non-finite solution entry).
    pub column: usize,
    /// The pivot value found.
    pub pivot: f64,
}

/// Fraction of `kb` at which `z1` is clipped inside the BLF term.
pub const BLF_CLIP: f64 = 0.999;

/// Barrier Lyapunov term written into `blf` (no allocation):
///
/// ```text
/// blf_i = z_i / (kb_i² − z_i²),   z_i = clip(z1_i, ±0.999·kb_i)
/// ```
///
/// The clip keeps the term finite at and beyond the barrier (only for this term: the tracking
/// error itself is not clipped).
#[inline(always)]
pub fn blf_term(z1: &DVector<f64>, kb: &DVector<f64>, blf: &mut DVector<f64>) {
    for ((b, &z1), &k) in blf.iter_mut().zip(z1.iter()).zip(kb.iter()) {
        let z = z1.clamp(-BLF_CLIP * k, BLF_CLIP * k);
        *b = z / (k * k - z * z);
    }
}

/// Solves `A·x = b` for a symmetric positive definite `A` in place: `A` is overwritten by its
/// Cholesky factor `L` (lower triangle, `A = L·Lᵀ`), `b` by `x`. No allocation.
///
/// # Errors
/// A pivot `a_jj − Σ_k L_jk²` that is not positive and finite (`A` is not positive definite), or
/// a non-finite solution.
#[inline(always)]
pub fn cholesky_solve_in_place(
    a: &mut DMatrix<f64>,
    b: &mut DVector<f64>,
) -> Result<(), SingularAllocation> {
    let n = a.nrows();
    assert_eq!(
        (a.ncols(), b.len()),
        (n, n),
        "A must be n×n and b of length n"
    );
    // Column-major slices: A_ij at a[j·n + i] (no nalgebra index checks in the loops).
    let a = a.as_mut_slice();
    let b = b.as_mut_slice();
    for j in 0..n {
        let pivot = a[j * n + j] - (0..j).map(|k| a[k * n + j] * a[k * n + j]).sum::<f64>();
        if !(pivot > 0.0 && pivot.is_finite()) {
            return Err(SingularAllocation { column: j, pivot });
        }
        let l_jj = pivot.sqrt();
        a[j * n + j] = l_jj;
        for i in j + 1..n {
            let s = a[j * n + i] - (0..j).map(|k| a[k * n + i] * a[k * n + j]).sum::<f64>();
            a[j * n + i] = s / l_jj;
        }
    }
    // L·y = b, then Lᵀ·x = y.
    for i in 0..n {
        b[i] = (b[i] - (0..i).map(|k| a[k * n + i] * b[k]).sum::<f64>()) / a[i * n + i];
    }
    for i in (0..n).rev() {
        b[i] = (b[i] - (i + 1..n).map(|k| a[i * n + k] * b[k]).sum::<f64>()) / a[i * n + i];
    }
    match b.iter().position(|x| !x.is_finite()) {
        Some(column) => Err(SingularAllocation {
            column,
            pivot: b[column],
        }),
        None => Ok(()),
    }
}

/// Preallocated workspace of the control law for `n` positions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlfControl {
    blf: DVector<f64>,
    p: DMatrix<f64>,
    rhs: DVector<f64>,
}

impl BlfControl {
    /// Workspace for `n` positions (the inputs `m` come from the `gc` passed to
    /// [`BlfControl::control`]).
    pub fn new(n: usize) -> Self {
        Self {
            blf: DVector::zeros(n),
            p: DMatrix::zeros(n, n),
            rhs: DVector::zeros(n),
        }
    }

    /// The BLF term of the last [`BlfControl::control`] call.
    pub fn blf(&self) -> &DVector<f64> {
        &self.blf
    }

    /// The control law, written into `u` (length `m`, no allocation):
    ///
    /// ```text
    /// P   = Gc·Gcᵀ + ω·I
    /// rhs = −blf − K2·z2 − (Fc + f̂) + α̇
    /// u   = clip(Gcᵀ·P⁻¹·rhs, ±u_max)
    /// ```
    ///
    /// with `K2 = diag(k2)`, `blf` = [`blf_term`]`(z1, kb)`, `Fc`, `Gc` the controller's model at
    /// the current state and `f̂` the compensation. `P` is solved by
    /// [`cholesky_solve_in_place`]; a singular `Gc` is fine (`P = ω·I` then), a failed solve is
    /// an error, never a NaN.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn control(
        &mut self,
        z1: &DVector<f64>,
        z2: &DVector<f64>,
        alpha_dot: &DVector<f64>,
        fc: &DVector<f64>,
        fhat: &DVector<f64>,
        gc: &DMatrix<f64>,
        k2: &DVector<f64>,
        kb: &DVector<f64>,
        omega: f64,
        u_max: f64,
        u: &mut DVector<f64>,
    ) -> Result<(), SingularAllocation> {
        let (n, m) = gc.shape();
        blf_term(z1, kb, &mut self.blf);
        // Column-major Gc: G_ik at g[k·n + i].
        let g = gc.as_slice();
        let p = self.p.as_mut_slice();
        for i in 0..n {
            for j in 0..n {
                p[j * n + i] = (0..m).map(|k| g[k * n + i] * g[k * n + j]).sum();
            }
            p[i * n + i] += omega;
            self.rhs[i] = -self.blf[i] - k2[i] * z2[i] - (fc[i] + fhat[i]) + alpha_dot[i];
        }
        cholesky_solve_in_place(&mut self.p, &mut self.rhs)?;
        let rhs = self.rhs.as_slice();
        for (k, uk) in u.as_mut_slice().iter_mut().enumerate() {
            let v: f64 = (0..n).map(|i| g[k * n + i] * rhs[i]).sum();
            *uk = v.max(-u_max).min(u_max);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: &[f64]) -> DVector<f64> {
        DVector::from_column_slice(x)
    }

    #[test]
    fn blf_term_by_hand_and_clipped_near_the_barrier() {
        let kb = v(&[0.5, 1.6]);
        let mut blf = DVector::zeros(2);
        // Inside: 0.25/(0.25 − 0.0625) = 4/3; −0.8/(2.56 − 0.64) = −0.41666…
        blf_term(&v(&[0.25, -0.8]), &kb, &mut blf);
        assert!((blf[0] - 4.0 / 3.0).abs() < 1e-15);
        assert!((blf[1] + 0.8 / 1.92).abs() < 1e-15);
        // Just inside the clip: not clipped.
        blf_term(&v(&[0.499, -1.5]), &kb, &mut blf);
        assert_eq!(blf[0], 0.499 / (0.25 - 0.499 * 0.499));
        // At and beyond the barrier: z1 clipped to ±0.999·kb.
        let at = 0.999 * 0.5;
        let cap0 = at / (0.25 - at * at);
        let at1 = 0.999 * 1.6;
        let cap1 = -at1 / (1.6 * 1.6 - at1 * at1);
        for z in [0.4999, 0.5, 0.7, 1e300] {
            blf_term(&v(&[z, -z * 100.0]), &kb, &mut blf);
            if z > at {
                assert_eq!(blf[0], cap0, "z = {z}");
            }
            assert_eq!(blf[1], cap1, "z = {z}");
        }
        assert!((cap0 - 999.499_749_874_9).abs() < 1e-9, "{cap0}");
    }

    #[test]
    fn cholesky_solve_by_hand_and_against_nalgebra() {
        // [[4, 2], [2, 3]]·x = [2, 1] → x = [0.5, 0].
        let mut a = DMatrix::from_row_slice(2, 2, &[4.0, 2.0, 2.0, 3.0]);
        let mut b = v(&[2.0, 1.0]);
        cholesky_solve_in_place(&mut a, &mut b).unwrap();
        assert!((b[0] - 0.5).abs() < 1e-15 && b[1].abs() < 1e-15, "{b}");
        // 3×3 SPD against nalgebra's LU.
        let g = DMatrix::from_row_slice(3, 3, &[2.0, -1.0, 0.5, 4.0, 1.0, -2.0, -1.0, 3.0, 7.0]);
        let m = &g * g.transpose() + DMatrix::identity(3, 3) * 0.01;
        let rhs = v(&[1.0, -2.0, 3.0]);
        let want = m.clone().lu().solve(&rhs).unwrap();
        let (mut a, mut b) = (m.clone(), rhs.clone());
        cholesky_solve_in_place(&mut a, &mut b).unwrap();
        assert!((&b - &want).amax() < 1e-12 * want.amax(), "{b} vs {want}");
        // Not positive definite: the failing column and its pivot are reported.
        let mut a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        let mut b = v(&[1.0, 1.0]);
        let err = cholesky_solve_in_place(&mut a, &mut b).unwrap_err();
        assert_eq!(err.column, 1);
        assert!(err.pivot <= 0.0, "{err:?}");
        let mut a = DMatrix::from_row_slice(1, 1, &[f64::NAN]);
        assert!(cholesky_solve_in_place(&mut a, &mut v(&[1.0])).is_err());
    }

    #[test]
    fn allocation_with_a_zero_column_is_finite_and_by_hand() {
        // Gc = [[2, 0], [0, 0]] (second input and second axis dead). P = [[4 + ω, 0], [0, ω]].
        // z1 = 0 (blf = 0), z2 = 0, α̇ = [1, 1], Fc = f̂ = 0: rhs = [1, 1].
        // P⁻¹·rhs = [1/(4 + ω), 1/ω]; u = Gcᵀ·that = [2/(4 + ω), 0].
        let omega = 0.01;
        let gc = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 0.0]);
        let zero = DVector::zeros(2);
        let mut law = BlfControl::new(2);
        let mut u = DVector::zeros(2);
        law.control(
            &zero,
            &zero,
            &v(&[1.0, 1.0]),
            &zero,
            &zero,
            &gc,
            &v(&[2.0, 1.5]),
            &v(&[0.5, 1.6]),
            omega,
            50.0,
            &mut u,
        )
        .unwrap();
        assert!((u[0] - 2.0 / (4.0 + omega)).abs() < 1e-15, "{u}");
        assert_eq!(u[1], 0.0);
        // All-zero Gc: P = ω·I, u = 0.
        let gc = DMatrix::zeros(2, 2);
        law.control(
            &zero,
            &zero,
            &v(&[1.0, 1.0]),
            &zero,
            &zero,
            &gc,
            &v(&[2.0, 1.5]),
            &v(&[0.5, 1.6]),
            omega,
            50.0,
            &mut u,
        )
        .unwrap();
        assert_eq!(u.as_slice(), &[0.0, 0.0]);
    }

    #[test]
    fn control_law_by_hand_with_clipping() {
        // Gc = I, ω = 1: P = 2·I, u = rhs/2. z1 = [0.25, 0] → blf = [4/3, 0];
        // z2 = [1, 2], K2 = diag(2, 1.5): K2·z2 = [2, 3]; Fc = [1, 0], f̂ = [0.5, −1]; α̇ = [10, 0].
        // rhs = [−4/3 − 2 − 1.5 + 10, 0 − 3 + 1 + 0] = [5.1666…, −2]; u = [2.5833…, −1].
        let gc = DMatrix::identity(2, 2);
        let mut law = BlfControl::new(2);
        let mut u = DVector::zeros(2);
        let args = (v(&[0.25, 0.0]), v(&[1.0, 2.0]), v(&[10.0, 0.0]));
        law.control(
            &args.0,
            &args.1,
            &args.2,
            &v(&[1.0, 0.0]),
            &v(&[0.5, -1.0]),
            &gc,
            &v(&[2.0, 1.5]),
            &v(&[0.5, 1.6]),
            1.0,
            50.0,
            &mut u,
        )
        .unwrap();
        assert!((u[0] - (10.0 - 4.0 / 3.0 - 3.5) / 2.0).abs() < 1e-15);
        assert!((u[1] + 1.0).abs() < 1e-15);
        law.control(
            &args.0,
            &args.1,
            &args.2,
            &v(&[1.0, 0.0]),
            &v(&[0.5, -1.0]),
            &gc,
            &v(&[2.0, 1.5]),
            &v(&[0.5, 1.6]),
            1.0,
            0.5,
            &mut u,
        )
        .unwrap();
        assert_eq!(u.as_slice(), &[0.5, -0.5]);
    }
}
