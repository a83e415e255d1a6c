//! Gaussian radial basis functions.
//!
//! [`rbf_basis`] evaluates a layer with the AVX2 kernel when the CPU has AVX2 and FMA
//! (4 nodes per instruction, [`exp`](crate::exp) vectorised) and with the scalar loop otherwise;
//! both perform the same operations in the same order and give the same bits.
//! [`rbf_basis_libm`] is the plain loop on the platform's `f64::exp`, kept as the reference
//! (identical results on x86-64 glibc with FMA, see [`crate::exp`]).

use nalgebra::{DMatrix, DVector};

use crate::exp::exp;

/// Evaluates the Gaussian RBF layer at `z` into `h` (no allocation):
///
/// ```text
/// H_i(z) = exp(−‖z − c_i‖² / b²),   c_i = row i of `centers`
/// ```
///
/// The operation order is numpy's `exp(-sum((z - centers)**2, axis=1) / width**2)`: per row the
/// squared differences are summed left to right, negated, divided by `width·width`, then `exp`
/// ([`crate::exp::exp`], glibc's bits).
///
/// `z` has one entry per column of `centers`; `h` has one entry per row.
pub fn rbf_basis(z: &[f64], centers: &DMatrix<f64>, width: f64, h: &mut DVector<f64>) {
    #[cfg(target_arch = "x86_64")]
    if crate::exp::has_avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA.
        unsafe { rbf_basis_avx2(z, centers, width, h) };
        return;
    }
    rbf_basis_scalar(z, centers, width, h);
}

/// [`rbf_basis`] without the AVX2 kernel (the fallback, and the form inlined into callers
/// compiled for a baseline CPU).
#[inline]
pub fn rbf_basis_scalar(z: &[f64], centers: &DMatrix<f64>, width: f64, h: &mut DVector<f64>) {
    layer(z, centers, width, h, exp);
}

/// [`rbf_basis`] with the platform's `f64::exp` (libm): the reference form.
pub fn rbf_basis_libm(z: &[f64], centers: &DMatrix<f64>, width: f64, h: &mut DVector<f64>) {
    layer(z, centers, width, h, f64::exp);
}

#[inline(always)]
fn layer(
    z: &[f64],
    centers: &DMatrix<f64>,
    width: f64,
    h: &mut DVector<f64>,
    exp: impl Fn(f64) -> f64,
) {
    assert_eq!(z.len(), centers.ncols(), "z must have one entry per column");
    assert_eq!(h.len(), centers.nrows(), "h must have one entry per row");
    let b2 = width * width;
    let nrows = centers.nrows();
    let c = centers.as_slice(); // column-major: c[j * nrows + i] = centers[(i, j)]
    for (i, hi) in h.as_mut_slice().iter_mut().enumerate() {
        let mut sq = 0.0;
        for (j, &zj) in z.iter().enumerate() {
            let d = zj - c[j * nrows + i];
            sq += d * d;
        }
        *hi = exp(-sq / b2);
    }
}

/// The AVX2 form of [`rbf_basis`]: four nodes at a time (the centres are column-major, so the
/// four values of one coordinate are contiguous), the same operations per node; the last
/// `rows mod 4` nodes by the scalar loop.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2,fma")]
pub(crate) unsafe fn rbf_basis_avx2(
    z: &[f64],
    centers: &DMatrix<f64>,
    width: f64,
    h: &mut DVector<f64>,
) {
    let k = std::hint::black_box(&crate::exp::avx2::NEG_EXP_CONSTS);
    // SAFETY: the caller guarantees AVX2 and FMA.
    unsafe { layer_avx2(z, centers, width, h, k) };
}

/// Two RBF layers at the same `z` (the critic's and the actor's) in one call: each is exactly
/// [`rbf_basis_avx2`] (so the same bits); one call, one set of constants, `z` broadcast once.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2,fma")]
#[allow(clippy::too_many_arguments)]
pub(crate) unsafe fn rbf_basis2_avx2(
    z: &[f64],
    centers_a: &DMatrix<f64>,
    width_a: f64,
    h_a: &mut DVector<f64>,
    centers_b: &DMatrix<f64>,
    width_b: f64,
    h_b: &mut DVector<f64>,
) {
    let k = std::hint::black_box(&crate::exp::avx2::NEG_EXP_CONSTS);
    // SAFETY: the caller guarantees AVX2 and FMA.
    unsafe {
        layer_avx2(z, centers_a, width_a, h_a, k);
        layer_avx2(z, centers_b, width_b, h_b, k);
    }
}

/// One layer of [`rbf_basis_avx2`]. Per node the operations of [`layer`]: `sq` summed left to
/// right, then `exp(−sq/b²)` as [`exp4_neg`](crate::exp::avx2::exp4_neg) of `y = sq/b²`
/// (`(−sq)/b² = −(sq/b²)` exactly: division rounds symmetrically). Nodes outside `exp`'s fast
/// path are only flagged in the loop; if there is any, the whole layer is recomputed by the
/// scalar [`layer`] (the same bits, glibc's special cases), so the loop has no branch per block.
///
/// Always inlined (without `target_feature` of its own: that would forbid `inline(always)`)
/// into [`rbf_basis_avx2`] and [`rbf_basis2_avx2`], which are compiled for AVX2 + FMA: one
/// prologue and one set of constants for both layers instead of a call per layer.
///
/// # Safety
/// The CPU must support AVX2 and FMA, and the caller must be compiled for them.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unused_unsafe)] // the intrinsics are safe here from Rust 1.87, unsafe before
unsafe fn layer_avx2(
    z: &[f64],
    centers: &DMatrix<f64>,
    width: f64,
    h: &mut DVector<f64>,
    k: &crate::exp::avx2::NegExpConsts,
) {
    use std::arch::x86_64::*;

    use crate::exp::avx2::exp4_neg;
    assert_eq!(z.len(), centers.ncols(), "z must have one entry per column");
    assert_eq!(h.len(), centers.nrows(), "h must have one entry per row");
    let b2 = width * width;
    let nrows = centers.nrows();
    let c = centers.as_slice();
    let hs = h.as_mut_slice();
    let mut i = 0;
    let end = nrows & !3; // the last whole block of 4 nodes ends here
    // SAFETY: AVX2 and FMA are available (caller). Every load reads c[j·nrows + i ..][..4]
    // with j < ncols and i + 4 ≤ end ≤ nrows, inside the ncols·nrows centres; every store writes
    // hs[i..i + 4] with i + 4 ≤ nrows = hs.len().
    let flagged = unsafe {
        let b2v = _mm256_set1_pd(b2);
        let mut flags = _mm256_setzero_si256();
        if let &[z0, z1, z2, z3] = z {
            // The helicopter's state dimension: coordinates broadcast once, the sum unrolled.
            let zv = [z0, z1, z2, z3].map(|zj| _mm256_set1_pd(zj));
            let cp = c.as_ptr();
            while i < end {
                let mut sq = _mm256_setzero_pd();
                for (j, &zj) in zv.iter().enumerate() {
                    let d = _mm256_sub_pd(zj, _mm256_loadu_pd(cp.add(j * nrows + i)));
                    sq = _mm256_add_pd(sq, _mm256_mul_pd(d, d));
                }
                let (e, out) = exp4_neg(_mm256_div_pd(sq, b2v), k);
                _mm256_storeu_pd(hs.as_mut_ptr().add(i), e);
                flags = _mm256_or_si256(flags, out);
                i += 4;
            }
        } else {
            while i < end {
                let mut sq = _mm256_setzero_pd();
                for (j, &zj) in z.iter().enumerate() {
                    let cj = _mm256_loadu_pd(c.as_ptr().add(j * nrows + i));
                    let d = _mm256_sub_pd(_mm256_set1_pd(zj), cj);
                    sq = _mm256_add_pd(sq, _mm256_mul_pd(d, d));
                }
                let (e, out) = exp4_neg(_mm256_div_pd(sq, b2v), k);
                _mm256_storeu_pd(hs.as_mut_ptr().add(i), e);
                flags = _mm256_or_si256(flags, out);
                i += 4;
            }
        }
        _mm256_testz_si256(flags, flags) == 0
    };
    if i < nrows {
        layer_tail(z, c, nrows, b2, hs, i);
    }
    if flagged {
        layer_cold(z, centers, width, h);
    }
}

/// Nodes `first..` of a layer by the scalar loop (the last `rows mod 4` after the AVX2 blocks).
/// Out of line: inlined, its constants were set up (and kept in registers) even when there is
/// no tail, as for the default 32 and 64 nodes.
#[inline(never)]
fn layer_tail(z: &[f64], c: &[f64], nrows: usize, b2: f64, h: &mut [f64], first: usize) {
    for (k, hk) in h.iter_mut().enumerate().skip(first) {
        let mut sq = 0.0;
        for (j, &zj) in z.iter().enumerate() {
            let d = zj - c[j * nrows + k];
            sq += d * d;
        }
        *hk = exp(-sq / b2);
    }
}

/// The scalar layer, for the rare sample with a node outside `exp`'s fast path.
#[cold]
#[inline(never)]
fn layer_cold(z: &[f64], centers: &DMatrix<f64>, width: f64, h: &mut DVector<f64>) {
    layer(z, centers, width, h, exp);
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

    /// The three forms agree bit for bit (libm only where `f64::exp` is glibc's FMA variant),
    /// for node counts that are and are not multiples of 4, near and far from the centres.
    #[test]
    fn kernels_agree() {
        let mut s = 0x1234_5678_9abc_def1_u64;
        let mut u = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let glibc_fma =
            cfg!(all(target_os = "linux", target_env = "gnu")) && crate::exp::has_avx2_fma();
        for (rows, width) in [(32, 0.8), (64, 20.0), (7, 0.05), (1, 1.0), (13, 3.0)] {
            let centers = DMatrix::from_fn(rows, 4, |_, _| 2.0 * u());
            for scale in [0.0, 0.1, 1.0, 30.0, 1e3] {
                let z: Vec<f64> = (0..4).map(|_| scale * u()).collect();
                let (mut a, mut b, mut c) = (
                    DVector::zeros(rows),
                    DVector::zeros(rows),
                    DVector::zeros(rows),
                );
                rbf_basis(&z, &centers, width, &mut a);
                rbf_basis_scalar(&z, &centers, width, &mut b);
                rbf_basis_libm(&z, &centers, width, &mut c);
                for i in 0..rows {
                    assert_eq!(a[i].to_bits(), b[i].to_bits(), "rows {rows}, node {i}");
                    if glibc_fma {
                        assert_eq!(a[i].to_bits(), c[i].to_bits(), "rows {rows}, node {i}");
                    }
                }
            }
        }
    }
}
