//! Barrier Lyapunov function term, regularised control allocation and the control law of
//! DESIGN §3.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The allocation matrix could not be inverted (a zero or non-finite pivot), or its solution is
/// not finite. With `ω > 0` and a finite `Gc` this does not happen: `P = Gc·Gcᵀ + ω·I` is SPD.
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

/// `Σ_k a_k·b_k` for `k = 0..len` as the fused chain `fma(a_{len−1}, b_{len−1}, … fma(a_1, b_1,
/// a_0·b_0))`: the order of OpenBLAS's kernels on the tiny products of the control law (`Gc·u`,
/// `Gc·Gcᵀ`, `Gcᵀ·v`, `‖e‖²`), bit-identical to numpy on the reference machine for 2×2.
/// `terms(k)` gives `(a_k, b_k)`; 0 for `len = 0`.
#[inline(always)]
pub fn fma_chain(len: usize, terms: impl Fn(usize) -> (f64, f64)) -> f64 {
    if len == 0 {
        return 0.0;
    }
    let (a, b) = terms(0);
    let mut s = a * b;
    for k in 1..len {
        let (a, b) = terms(k);
        s = a.mul_add(b, s);
    }
    s
}

/// `Σ_k a_k·b_k` as the fused chain from the *last* term: `fma(a_0, b_0, … fma(a_{len−2},
/// b_{len−2}, a_{len−1}·b_{len−1}))`: the order of OpenBLAS's `dgemv_t` kernel on a row-major
/// matrix times a vector (numpy's `G @ u`), bit-identical for 2×2 on the reference machine.
#[inline(always)]
pub fn fma_chain_rev(len: usize, terms: impl Fn(usize) -> (f64, f64)) -> f64 {
    if len == 0 {
        return 0.0;
    }
    let (a, b) = terms(len - 1);
    let mut s = a * b;
    for k in (0..len - 1).rev() {
        let (a, b) = terms(k);
        s = a.mul_add(b, s);
    }
    s
}

/// Fraction of `kb` at which `z1` is clipped inside the BLF term.
pub const BLF_CLIP: f64 = 0.999;

/// Barrier Lyapunov term written into `blf` (no allocation):
///
/// ```text
/// z̃1_i  = clip(z1_i, ±0.999·kb_i)
/// blf_i = z̃1_i / (kb_i² − z̃1_i²)
/// ```
///
/// The clipping applies to this term only (the caller's `z1` is unchanged), so the term stays
/// finite at and beyond the barrier: at most `0.999/(0.001999·kb_i)`.
#[inline(always)]
pub fn blf_term(z1: &DVector<f64>, kb: &DVector<f64>, blf: &mut DVector<f64>) {
    for i in 0..z1.len() {
        let k = kb[i];
        let z = z1[i].max(-BLF_CLIP * k).min(BLF_CLIP * k);
        blf[i] = z / (k * k - z * z);
    }
}

/// Solves `A·x = b` in place by LU with partial pivoting, in the operation order of OpenBLAS's
/// `dgesv` (what `numpy.linalg.solve` calls): left-looking `getf2` (first row of largest
/// magnitude as pivot, the column below scaled by the reciprocal of the pivot, the update
/// `a_ij − t` with `t` a fused chain), then `trsv` with the unit lower and the upper factor in
/// axpy form (`b_r = fma(−x_i, a_ri, b_r)`, division by the diagonal). For 2×2 this is
/// bit-identical to numpy 2.4 / scipy-openblas 0.3.31 on the reference machine.
/// `a` is overwritten by its factors, `b` by the solution, `piv` (length `n`) by the row
/// interchanges. No allocation.
#[inline(always)]
pub fn lu_solve_in_place(
    a: &mut DMatrix<f64>,
    piv: &mut [usize],
    b: &mut DVector<f64>,
) -> Result<(), SingularAllocation> {
    let n = a.nrows();
    debug_assert_eq!(a.ncols(), n);
    debug_assert_eq!(piv.len(), n);
    debug_assert_eq!(b.len(), n);
    for j in 0..n {
        // Apply the earlier interchanges to column j.
        for (i, &p) in piv.iter().enumerate().take(j) {
            if p != i {
                a.swap((i, j), (p, j));
            }
        }
        // U part of column j above the diagonal: unit-lower forward solve (dot form).
        for i in 1..j {
            let s = fma_chain(i, |k| (a[(i, k)], a[(k, j)]));
            a[(i, j)] -= s;
        }
        // Rows j.. : a[i][j] −= Σ_k a[i][k]·a[k][j] (gemv).
        if j > 0 {
            for i in j..n {
                let t = fma_chain(j, |k| (a[(i, k)], a[(k, j)]));
                a[(i, j)] -= t;
            }
        }
        // Pivot: first row of largest magnitude.
        let mut p = j;
        let mut max = a[(j, j)].abs();
        for i in j + 1..n {
            if a[(i, j)].abs() > max {
                p = i;
                max = a[(i, j)].abs();
            }
        }
        piv[j] = p;
        let pivot = a[(p, j)];
        if pivot == 0.0 || !pivot.is_finite() {
            return Err(SingularAllocation { column: j, pivot });
        }
        if p != j {
            for k in 0..=j {
                a.swap((j, k), (p, k));
            }
        }
        if pivot.abs() >= f64::MIN_POSITIVE {
            let r = 1.0 / pivot;
            for i in j + 1..n {
                a[(i, j)] *= r;
            }
        } else {
            for i in j + 1..n {
                a[(i, j)] /= pivot;
            }
        }
    }
    // Row interchanges of b, then L·y = b (unit, axpy form), then U·x = y (axpy form).
    for (i, &p) in piv.iter().enumerate() {
        if p != i {
            b.swap_rows(i, p);
        }
    }
    for i in 0..n {
        let t = -b[i];
        for r in i + 1..n {
            b[r] = t.mul_add(a[(r, i)], b[r]);
        }
    }
    for i in (0..n).rev() {
        b[i] /= a[(i, i)];
        let t = -b[i];
        for r in 0..i {
            b[r] = t.mul_add(a[(r, i)], b[r]);
        }
    }
    for (column, &x) in b.iter().enumerate() {
        if !x.is_finite() {
            return Err(SingularAllocation { column, pivot: x });
        }
    }
    Ok(())
}

/// Preallocated workspace of the control law for `n` positions and `m` inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlfControl {
    blf: DVector<f64>,
    p: DMatrix<f64>,
    rhs: DVector<f64>,
    piv: Vec<usize>,
}

impl BlfControl {
    /// Workspace for `n` positions (the inputs `m` come from the `gc` passed to
    /// [`BlfControl::control`]).
    pub fn new(n: usize) -> Self {
        Self {
            blf: DVector::zeros(n),
            p: DMatrix::zeros(n, n),
            rhs: DVector::zeros(n),
            piv: vec![0; n],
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
    /// the current state and `f̂` the compensation. `P` is solved by [`lu_solve_in_place`]; a
    /// singular `Gc` is fine (`P = ω·I` then), a failed solve is an error, never a NaN.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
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
        // The 2×2 path on fixed-size arrays: one length check per vector here, none per entry.
        fn two(v: &DVector<f64>) -> Option<&[f64; 2]> {
            v.as_slice().try_into().ok()
        }
        let g = <&[f64; 4]>::try_from(gc.as_slice()).ok();
        let ins = (
            two(z1),
            two(z2),
            two(alpha_dot),
            two(fc),
            two(fhat),
            two(k2),
            two(kb),
        );
        if gc.shape() == (2, 2)
            && self.blf.len() == 2
            && let (Some(g), (Some(z1), Some(z2), Some(ad), Some(fc), Some(fh), Some(k2), Some(kb))) =
                (g, ins)
            && let Ok(u) = <&mut [f64; 2]>::try_from(u.as_mut_slice())
        {
            return self.control_2x2(z1, z2, ad, fc, fh, g, k2, kb, omega, u_max, u);
        }
        self.control_generic(z1, z2, alpha_dot, fc, fhat, gc, k2, kb, omega, u_max, u)
    }

    /// [`control`](Self::control) for `n = m = 2` (the helicopter) on scalars: the operations
    /// of the general path ([`blf_term`], the `fma_chain` products, [`lu_solve_in_place`]
    /// unrolled for 2×2) in the same order, so the same bits and the same workspace (tested).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn control_2x2(
        &mut self,
        z1: &[f64; 2],
        z2: &[f64; 2],
        alpha_dot: &[f64; 2],
        fc: &[f64; 2],
        fhat: &[f64; 2],
        gc: &[f64; 4],
        k2: &[f64; 2],
        kb: &[f64; 2],
        omega: f64,
        u_max: f64,
        u: &mut [f64; 2],
    ) -> Result<(), SingularAllocation> {
        // Column-major Gc: gc[0] = G00, gc[1] = G10, gc[2] = G01, gc[3] = G11.
        let [g00, g10, g01, g11] = *gc;
        let mut blf = [0.0; 2];
        for (i, b) in blf.iter_mut().enumerate() {
            let k = kb[i];
            let z = z1[i].max(-BLF_CLIP * k).min(BLF_CLIP * k);
            *b = z / (k * k - z * z);
        }
        self.blf.as_mut_slice()[..2].copy_from_slice(&blf);
        // P = Gc·Gcᵀ + ω·I, entries as fma_chain(2, ·).
        let mut a00 = g01.mul_add(g01, g00 * g00) + omega;
        let mut a01 = g01.mul_add(g11, g00 * g10);
        let mut a10 = g11.mul_add(g01, g10 * g00);
        let mut a11 = g11.mul_add(g11, g10 * g10) + omega;
        let mut b = [0.0; 2];
        for (i, bi) in b.iter_mut().enumerate() {
            let f = fc[i] + fhat[i];
            *bi = ((-blf[i] - k2[i] * z2[i]) - f) + alpha_dot[i];
        }
        // lu_solve_in_place for n = 2: column 0.
        let p0 = usize::from(a10.abs() > a00.abs());
        let pivot = if p0 == 1 { a10 } else { a00 };
        if pivot == 0.0 || !pivot.is_finite() {
            self.store_2x2([a00, a10, a01, a11], [p0, 0], b);
            return Err(SingularAllocation { column: 0, pivot });
        }
        if p0 == 1 {
            std::mem::swap(&mut a00, &mut a10);
        }
        if pivot.abs() >= f64::MIN_POSITIVE {
            a10 *= 1.0 / pivot;
        } else {
            a10 /= pivot;
        }
        // Column 1: the interchange, the update, the pivot.
        if p0 == 1 {
            std::mem::swap(&mut a01, &mut a11);
        }
        a11 -= a10 * a01;
        if a11 == 0.0 || !a11.is_finite() {
            self.store_2x2([a00, a10, a01, a11], [p0, 1], b);
            return Err(SingularAllocation {
                column: 1,
                pivot: a11,
            });
        }
        // b: interchange, L·y = b, U·x = y.
        if p0 == 1 {
            b.swap(0, 1);
        }
        b[1] = (-b[0]).mul_add(a10, b[1]);
        b[1] /= a11;
        b[0] = (-b[1]).mul_add(a01, b[0]);
        b[0] /= a00;
        self.store_2x2([a00, a10, a01, a11], [p0, 1], b);
        for (column, &x) in b.iter().enumerate() {
            if !x.is_finite() {
                return Err(SingularAllocation { column, pivot: x });
            }
        }
        // u = clip(Gcᵀ·x, ±u_max), entries as fma_chain(2, ·).
        let u0 = g10.mul_add(b[1], g00 * b[0]);
        let u1 = g11.mul_add(b[1], g01 * b[0]);
        *u = [u0.max(-u_max).min(u_max), u1.max(-u_max).min(u_max)];
        Ok(())
    }

    /// The 2×2 workspace as the general path leaves it: `P`'s factors (column-major
    /// `[a00, a10, a01, a11]`), the interchanges and the solution.
    #[inline(always)]
    fn store_2x2(&mut self, a: [f64; 4], piv: [usize; 2], b: [f64; 2]) {
        let p = self.p.as_mut_slice();
        p[..4].copy_from_slice(&a);
        self.piv[..2].copy_from_slice(&piv);
        self.rhs.as_mut_slice()[..2].copy_from_slice(&b);
    }

    /// [`control`](Self::control) for any `n`, `m`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn control_generic(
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
        let n = gc.nrows();
        let m = gc.ncols();
        blf_term(z1, kb, &mut self.blf);
        for i in 0..n {
            for j in 0..n {
                let s = fma_chain(m, |k| (gc[(i, k)], gc[(j, k)]));
                self.p[(i, j)] = if i == j { s + omega } else { s };
            }
        }
        for i in 0..n {
            let f = fc[i] + fhat[i];
            self.rhs[i] = ((-self.blf[i] - k2[i] * z2[i]) - f) + alpha_dot[i];
        }
        lu_solve_in_place(&mut self.p, &mut self.piv, &mut self.rhs)?;
        for j in 0..m {
            let s = fma_chain(n, |i| (gc[(i, j)], self.rhs[i]));
            u[j] = s.max(-u_max).min(u_max);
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
    fn lu_solve_by_hand() {
        // [[1, 2], [3, 4]]·x = [5, 6] → x = [−4, 4.5]; the pivot is row 2.
        let mut a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 4.0]);
        let mut b = v(&[5.0, 6.0]);
        let mut piv = [0; 2];
        lu_solve_in_place(&mut a, &mut piv, &mut b).unwrap();
        assert_eq!(piv, [1, 1]);
        assert!(
            (b[0] + 4.0).abs() < 1e-14 && (b[1] - 4.5).abs() < 1e-14,
            "{b}"
        );
        // 3×3 against nalgebra's LU.
        let m = DMatrix::from_row_slice(3, 3, &[2.0, -1.0, 0.5, 4.0, 1.0, -2.0, -1.0, 3.0, 7.0]);
        let rhs = v(&[1.0, -2.0, 3.0]);
        let want = m.clone().lu().solve(&rhs).unwrap();
        let (mut a, mut b, mut piv) = (m.clone(), rhs.clone(), [0; 3]);
        lu_solve_in_place(&mut a, &mut piv, &mut b).unwrap();
        assert!((&b - &want).amax() < 1e-14, "{b} vs {want}");
        // Singular.
        let mut a = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 4.0]);
        let mut b = v(&[1.0, 1.0]);
        assert!(lu_solve_in_place(&mut a, &mut piv[..2], &mut b).is_err());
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
        assert_eq!(u[0], 2.0 * (1.0 / (4.0 + omega)));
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

    /// The 2×2 path equals the general one bit for bit: voltages, errors and workspace, over
    /// random well- and ill-conditioned allocations (both pivot orders, zero and tiny pivots).
    #[test]
    fn two_by_two_path_equals_the_general_one() {
        let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut u01 = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let (mut fast, mut general) = (BlfControl::new(2), BlfControl::new(2));
        for k in 0..100_000 {
            let scale = [1.0, 1e-3, 1e3, 1e-160, 0.0][k % 5];
            let mut gc = DMatrix::from_fn(2, 2, |_, _| u01() * scale);
            if k % 7 == 0 {
                let c = u01();
                gc[(1, 0)] = c * gc[(0, 0)];
                gc[(1, 1)] = c * gc[(0, 1)];
            }
            let omega = [0.01, 0.0, 1e-300][k % 3];
            let r = |f: &mut dyn FnMut() -> f64, a: f64| v(&[a * f(), a * f()]);
            let (z1, z2, ad) = (r(&mut u01, 0.6), r(&mut u01, 3.0), r(&mut u01, 50.0));
            let (fc, fhat) = (r(&mut u01, 10.0), r(&mut u01, 20.0));
            let (k2, kb) = (v(&[2.0, 1.5]), v(&[0.5, 1.6]));
            let (mut ua, mut ub) = (DVector::zeros(2), DVector::zeros(2));
            let a = fast.control(
                &z1, &z2, &ad, &fc, &fhat, &gc, &k2, &kb, omega, 50.0, &mut ua,
            );
            let b = general.control_generic(
                &z1, &z2, &ad, &fc, &fhat, &gc, &k2, &kb, omega, 50.0, &mut ub,
            );
            match (a, b) {
                (Ok(()), Ok(())) => {
                    assert_eq!(ua.map(f64::to_bits), ub.map(f64::to_bits), "k = {k}");
                    assert_eq!(fast, general, "k = {k}");
                }
                (Err(ea), Err(eb)) => {
                    assert_eq!(ea.column, eb.column, "k = {k}");
                    assert_eq!(ea.pivot.to_bits(), eb.pivot.to_bits(), "k = {k}");
                }
                (a, b) => panic!("k = {k}: {a:?} vs {b:?}"),
            }
        }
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
