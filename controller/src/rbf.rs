//! Gaussian radial basis functions.
//!
//! A layer is `H_i(z) = exp(−‖z − c_i‖²/b²)` for the centres `c_i` (the rows of an `Nc × dim`
//! matrix). [`rbf_basis`] computes all the arguments `−‖z − c_i‖²/b²` first, then their
//! exponentials in one [`exp_in_place`] call; with AVX2 + FMA both in one pass, 4 nodes at a
//! time, each block's exponentials taken in registers (the same bits, see [`crate::exp`]).
//! [`rbf_basis_libm`] is the same with the platform's `f64::exp`, kept as the reference.

use nalgebra::{DMatrix, DVector};

use crate::exp::exp_in_place;

/// Evaluates the Gaussian RBF layer at `z` into `h` (no allocation):
///
/// ```text
/// H_i(z) = exp(−‖z − c_i‖² / b²),   c_i = row i of `centers`,  b = `width`
/// ```
///
/// Per node the squared differences are summed over the coordinates in order, negated and
/// divided by `width·width` (numpy's `exp(-sum((z - centers)**2, axis=1) / width**2)`), then
/// exponentiated by [`crate::exp::exp`] (within 1 ulp of `f64::exp`).
///
/// # Panics
/// If `z` does not have one entry per column of `centers` or `h` one entry per row.
pub fn rbf_basis(z: &[f64], centers: &DMatrix<f64>, width: f64, h: &mut DVector<f64>) {
    #[cfg(target_arch = "x86_64")]
    if crate::exp::has_avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA.
        unsafe { exponents_avx2::<true>(z, centers, width, h) };
        return;
    }
    exponents(z, centers, width, h);
    exp_in_place(h.as_mut_slice());
}

/// [`rbf_basis`] with the platform's `f64::exp` (libm): the reference form.
///
/// # Panics
/// As [`rbf_basis`].
pub fn rbf_basis_libm(z: &[f64], centers: &DMatrix<f64>, width: f64, h: &mut DVector<f64>) {
    exponents(z, centers, width, h);
    for hi in h.iter_mut() {
        *hi = hi.exp();
    }
}

/// [`exponents`] with AVX2, 4 nodes per register, and with `EXP` their exponentials too (the
/// bits of [`exp_in_place`] on the exponents: the rest of [`rbf_basis`]). The 4 partial sums
/// stay in a register over all the coordinates and are scaled (and exponentiated) before the
/// one store, instead of `h` being loaded and stored once per coordinate and once more for the
/// exponentials. The operations and their order per node are those of [`exponents`]
/// (`0 + d₀²` is `d₀²` exactly: a square is never `−0`), so the bits are too.
///
/// # Safety
/// The CPU must support AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exponents_avx2<const EXP: bool>(
    z: &[f64],
    centers: &DMatrix<f64>,
    width: f64,
    h: &mut DVector<f64>,
) {
    assert_eq!(z.len(), centers.ncols(), "z must have one entry per column");
    assert_eq!(h.len(), centers.nrows(), "h must have one entry per row");
    let (h, nodes) = (h.as_mut_slice(), centers.nrows());
    let (c, blocks) = (centers.as_slice(), nodes / 4);
    let scale = -1.0 / (width * width);
    // A fixed dimension unrolls the loop over the coordinates (the controllers' 2n = 2, 4, 6).
    // SAFETY (all four calls): the CPU has AVX2 and FMA (the caller's contract); the slices
    // have the lengths the callee requires (checked above: z.len() columns, h.len() rows).
    unsafe {
        match z.len() {
            2 => exponent_blocks::<2, EXP>(z.try_into().unwrap(), c, scale, h),
            4 => exponent_blocks::<4, EXP>(z.try_into().unwrap(), c, scale, h),
            6 => exponent_blocks::<6, EXP>(z.try_into().unwrap(), c, scale, h),
            _ => exponent_blocks_any::<EXP>(z, c, scale, h),
        }
    }
    for (i, hi) in h.iter_mut().enumerate().skip(4 * blocks) {
        let mut sq = 0.0;
        for (j, &zj) in z.iter().enumerate() {
            let d = zj - c[j * nodes + i];
            sq += d * d;
        }
        *hi = if EXP {
            crate::exp::exp(sq * scale)
        } else {
            sq * scale
        };
    }
}

/// Writes the 4 results `v` of a block to `out`: stored, or with `EXP` exponentiated.
///
/// # Safety
/// The CPU must support AVX2 and FMA, and the caller must be compiled for them.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn emit<const EXP: bool>(v: std::arch::x86_64::__m256d, out: &mut [f64]) {
    let out: &mut [f64; 4] = out.try_into().expect("a block of 4");
    // SAFETY: the caller's contract; the store writes the 4 elements of `out`.
    unsafe {
        if EXP {
            crate::exp::exp4_into(v, out);
        } else {
            std::arch::x86_64::_mm256_storeu_pd(out.as_mut_ptr(), v);
        }
    }
}

/// The first `4·⌊len/4⌋` elements of [`exponents_avx2`] for a point of dimension `D`:
/// `h[i] = scale·‖z − c_i‖²`, `c` the column-major centres (`D` columns of `h.len()` rows).
///
/// # Safety
/// The CPU must support AVX2; `c.len() = D·h.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn exponent_blocks<const D: usize, const EXP: bool>(
    z: &[f64; D],
    c: &[f64],
    scale: f64,
    h: &mut [f64],
) {
    use std::arch::x86_64::*;

    let nodes = h.len();
    // SAFETY: the loads read c[j·nodes + i..][..4] and the stores write h[i..][..4] with
    // i + 4 ≤ nodes and j < D (c.len() = D·nodes); the CPU has AVX2 (the caller's contract).
    unsafe {
        let zv: [__m256d; D] = std::array::from_fn(|j| _mm256_set1_pd(z[j]));
        let scale_v = _mm256_set1_pd(scale);
        for i in (0..nodes / 4).map(|b| 4 * b) {
            let square = |j: usize| {
                let d = _mm256_sub_pd(zv[j], _mm256_loadu_pd(c.as_ptr().add(j * nodes + i)));
                _mm256_mul_pd(d, d)
            };
            let sq = (1..D).fold(square(0), |sq, j| _mm256_add_pd(sq, square(j)));
            emit::<EXP>(_mm256_mul_pd(sq, scale_v), &mut h[i..i + 4]);
        }
    }
}

/// [`exponent_blocks`] for any dimension (the coordinates in a run-time loop).
///
/// # Safety
/// The CPU must support AVX2; `c.len() = z.len()·h.len()`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exponent_blocks_any<const EXP: bool>(z: &[f64], c: &[f64], scale: f64, h: &mut [f64]) {
    use std::arch::x86_64::*;

    let nodes = h.len();
    // SAFETY: as in `exponent_blocks`, with j < z.len().
    unsafe {
        let scale_v = _mm256_set1_pd(scale);
        for i in (0..nodes / 4).map(|b| 4 * b) {
            let square = |j: usize| {
                let column = _mm256_loadu_pd(c.as_ptr().add(j * nodes + i));
                let d = _mm256_sub_pd(_mm256_set1_pd(z[j]), column);
                _mm256_mul_pd(d, d)
            };
            // 0 + d₀² is d₀² (a square is never −0); with no coordinate, 0.
            let sq = match z.len() {
                0 => _mm256_setzero_pd(),
                n => (1..n).fold(square(0), |sq, j| _mm256_add_pd(sq, square(j))),
            };
            emit::<EXP>(_mm256_mul_pd(sq, scale_v), &mut h[i..i + 4]);
        }
    }
}

/// `h_i = −‖z − c_i‖²/b²`. The centres are column-major, so the loop over the nodes is the
/// inner one: it reads one contiguous column per coordinate (and vectorises).
#[inline(always)]
fn exponents(z: &[f64], centers: &DMatrix<f64>, width: f64, h: &mut DVector<f64>) {
    assert_eq!(z.len(), centers.ncols(), "z must have one entry per column");
    assert_eq!(h.len(), centers.nrows(), "h must have one entry per row");
    let (h, nodes) = (h.as_mut_slice(), centers.nrows());
    h.fill(0.0);
    for (j, &zj) in z.iter().enumerate() {
        let column = &centers.as_slice()[j * nodes..][..nodes];
        for (sq, &c) in h.iter_mut().zip(column) {
            let d = zj - c;
            *sq += d * d;
        }
    }
    // One multiplication by −1/b² instead of a division per node (a vector division costs about
    // ten times a multiplication); the result differs from `−sq/b²` by at most an ulp.
    let scale = -1.0 / (width * width);
    for sq in h.iter_mut() {
        *sq *= scale;
    }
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
        assert!((h[1] - 0.286_504_796_860_190_1).abs() <= 0.3 * f64::EPSILON);
    }

    #[test]
    fn four_dimensional_row_sum_order() {
        // ‖z − c‖² = 0.01 + 0.04 + 0.09 + 0.16 summed left to right, width 0.8.
        let centers = DMatrix::from_row_slice(1, 4, &[0.0, 0.0, 0.0, 0.0]);
        let mut h = DVector::zeros(1);
        rbf_basis_libm(&[0.1, -0.2, 0.3, -0.4], &centers, 0.8, &mut h);
        let sq = ((0.1f64 * 0.1 + 0.2 * 0.2) + 0.3 * 0.3) + 0.4 * 0.4;
        assert_eq!(h[0], (-sq / (0.8 * 0.8)).exp());
    }

    /// [`rbf_basis`] is within 1 ulp of [`rbf_basis_libm`] node by node (the bound of
    /// [`crate::exp::exp`]), for node counts that are and are not multiples of 4, near and far
    /// from the centres (far: the arguments leave `exp`'s fast range and results underflow).
    #[test]
    fn agrees_with_the_libm_form() {
        let mut s = 0x1234_5678_9abc_def1_u64;
        let mut u = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for (rows, width) in [
            (32, 0.8),
            (64, 20.0),
            (7, 0.05),
            (1, 1.0),
            (13, 3.0),
            (0, 1.0),
        ] {
            let centers = DMatrix::from_fn(rows, 4, |_, _| 2.0 * u());
            for scale in [0.0, 0.1, 1.0, 30.0, 1e3] {
                let z: Vec<f64> = (0..4).map(|_| scale * u()).collect();
                let (mut ours, mut libm) = (DVector::zeros(rows), DVector::zeros(rows));
                rbf_basis(&z, &centers, width, &mut ours);
                rbf_basis_libm(&z, &centers, width, &mut libm);
                for i in 0..rows {
                    let ulps = ours[i].to_bits().abs_diff(libm[i].to_bits());
                    assert!(
                        ulps <= 1,
                        "rows {rows}, node {i}: {} vs {}",
                        ours[i],
                        libm[i]
                    );
                    assert!(ours[i] >= 0.0 && ours[i] <= 1.0);
                }
            }
        }
    }

    /// The AVX2 form of the exponents gives the bits of the portable one, and the fused form of
    /// [`rbf_basis`] those of the exponents followed by [`exp_in_place`], for node counts that
    /// are and are not multiples of 4 and for 0 to 5 coordinates.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_exponents_equal_the_portable_ones() {
        if !crate::exp::has_avx2_fma() {
            return;
        }
        let mut s = 0x9e37_79b9_7f4a_7c15_u64;
        let mut u = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for rows in [0, 1, 3, 4, 5, 32, 63, 64] {
            for dim in 0..=5 {
                let centers = DMatrix::from_fn(rows, dim, |_, _| 3.0 * u());
                let z: Vec<f64> = (0..dim).map(|_| 3.0 * u()).collect();
                let width = 0.1 + 5.0 * u().abs();
                let (mut a, mut b) = (DVector::zeros(rows), DVector::zeros(rows));
                exponents(&z, &centers, width, &mut a);
                // SAFETY: the CPU has AVX2 and FMA (checked above).
                unsafe { exponents_avx2::<false>(&z, &centers, width, &mut b) };
                for i in 0..rows {
                    assert_eq!(
                        a[i].to_bits(),
                        b[i].to_bits(),
                        "exponent: rows {rows}, dim {dim}, node {i}"
                    );
                }
                // The fused form is the exponents followed by `exp_in_place`.
                exp_in_place(a.as_mut_slice());
                rbf_basis(&z, &centers, width, &mut b);
                for i in 0..rows {
                    assert_eq!(
                        a[i].to_bits(),
                        b[i].to_bits(),
                        "basis: rows {rows}, dim {dim}, node {i}"
                    );
                }
            }
        }
    }

    #[test]
    #[should_panic(expected = "one entry per column")]
    fn rejects_a_point_of_the_wrong_dimension() {
        let mut h = DVector::zeros(3);
        rbf_basis(&[0.0; 3], &DMatrix::zeros(3, 4), 1.0, &mut h);
    }

    #[test]
    #[should_panic(expected = "one entry per row")]
    fn rejects_an_output_of_the_wrong_length() {
        let mut h = DVector::zeros(2);
        rbf_basis(&[0.0; 4], &DMatrix::zeros(3, 4), 1.0, &mut h);
    }
}
