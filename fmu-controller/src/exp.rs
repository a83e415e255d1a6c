//! `exp` for the RBF layers: bit-identical to glibc's x86-64 `exp` (the FMA variant
//! `__exp_fma` that glibc ≥ 2.28 selects on every CPU with AVX2 and FMA), as a scalar function
//! and as a 4-lane AVX2 kernel.
//!
//! # Why a port, and why this one
//!
//! The 96 `exp` calls of the two RBF layers were the largest single cost of a closed-loop step
//! (about 50 instructions each through the PLT, the errno wrapper and the ifunc'd kernel, and
//! they block vectorising the layer). A vectorised `exp` from a crate (e.g. `sleef`-style
//! kernels) would be ≤ 1 ulp but round differently from glibc now and then, moving the closed
//! loop away from the bits it has now. Porting glibc's own algorithm keeps every bit: glibc's
//! `exp` is Szabolcs Nagy's table-driven kernel from ARM's optimized-routines
//! (`math/exp.c`, `math/exp_data.c`, MIT / Apache-2.0-with-LLVM-exception; error
//! < 0.51 ulp): `x = k·ln2/N + r` with `N = 128`, `2^(k/N)` from a 128-entry table of
//! `(tail, scale bits)`, a degree-5 polynomial in `r`. glibc compiles it with `-mfma -mavx2`
//! for `__exp_fma`, and GCC contracts these products into FMAs (read from the disassembly of
//! glibc 2.36's `libm.so.6`):
//!
//! ```text
//! kd  = fma(x, N/ln2, 0x1.8p52);  ki = bits(kd);  kd −= 0x1.8p52
//! r   = fma(kd, −ln2hi/N, x);  r = fma(kd, −ln2lo/N, r)
//! tmp = fma(r2·r2, fma(r, C5, C4), fma(fma(r, C3, C2), r2, tail + r)),  r2 = r·r
//! exp = fma(scale, tmp, scale),  scale = bits(T[2i+1] + (ki << 45)),  tail = T[2i],  i = ki mod N
//! ```
//!
//! [`exp`] (the scalar port, [`dynamics::glibc::exp`], re-exported here; the constants and
//! the table live there too) and the AVX2 kernel perform exactly these operations (an FMA is
//! exact-then-rounded
//! in hardware and in software alike), so they return glibc's bits on every machine — also on
//! a CPU without FMA, where glibc itself would pick its non-FMA variant and could differ by an
//! ulp. The constants and the table are glibc's `__exp_data` (the same numbers as
//! optimized-routines' `exp_data.c` for `N = 128`). The tests compare [`exp`] and the kernel
//! with the platform's `f64::exp` bit for bit on x86-64 glibc with FMA.
//!
//! Arguments outside `2⁻⁵⁴ ≤ |x| < 512` (tiny, huge, subnormal results, ±∞, NaN) take glibc's
//! special-case paths, ported as well; the AVX2 kernel hands such lanes to [`exp`].

pub use dynamics::glibc::exp;

/// Whether the CPU has AVX2 and FMA (cached by the standard library after the first call).
#[inline]
pub fn has_avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The 4-lane AVX2 form of [`exp`]: same operations lane by lane, so the same bits.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use std::arch::x86_64::*;

    use dynamics::glibc::{C2, C3, C4, C5, EXP_TAB, INV_LN2_N, NEG_LN2_HI_N, NEG_LN2_LO_N, SHIFT};

    use super::*;

    /// `exp` of each lane of `x` (bit-identical to [`exp`](super::exp)); lanes outside
    /// `2⁻⁵⁴ ≤ |x| < 512` (or NaN) are recomputed by the scalar [`exp`](super::exp).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    #[allow(unused_unsafe)] // the intrinsics are safe here from Rust 1.87, unsafe before
    pub(crate) unsafe fn exp4(x: __m256d) -> __m256d {
        // SAFETY: the caller guarantees AVX2 and FMA; the gathers read EXP_TAB at indices
        // 2·(ki mod 128) and 2·(ki mod 128) + 1 ≤ 255, in bounds for every lane.
        unsafe {
            let ax = _mm256_andnot_pd(_mm256_set1_pd(-0.0), x);
            let in_range = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GE_OQ>(ax, _mm256_set1_pd(f64::from_bits(0x3c90 << 48))),
                _mm256_cmp_pd::<_CMP_LT_OQ>(ax, _mm256_set1_pd(512.0)),
            );
            let shift = _mm256_set1_pd(SHIFT);
            let kd = _mm256_fmadd_pd(x, _mm256_set1_pd(INV_LN2_N), shift);
            let ki = _mm256_castpd_si256(kd);
            let kd = _mm256_sub_pd(kd, shift);
            let r = _mm256_fmadd_pd(kd, _mm256_set1_pd(NEG_LN2_HI_N), x);
            let r = _mm256_fmadd_pd(kd, _mm256_set1_pd(NEG_LN2_LO_N), r);
            let idx = _mm256_slli_epi64::<1>(_mm256_and_si256(ki, _mm256_set1_epi64x(127)));
            let top = _mm256_slli_epi64::<45>(ki);
            let tab = EXP_TAB.as_ptr() as *const f64;
            let tail = _mm256_i64gather_pd::<8>(tab, idx);
            let hi = _mm256_i64gather_epi64::<8>(tab.add(1) as *const i64, idx);
            let scale = _mm256_castsi256_pd(_mm256_add_epi64(hi, top));
            let r2 = _mm256_mul_pd(r, r);
            let p45 = _mm256_fmadd_pd(r, _mm256_set1_pd(C5), _mm256_set1_pd(C4));
            let p23 = _mm256_fmadd_pd(r, _mm256_set1_pd(C3), _mm256_set1_pd(C2));
            let tmp = _mm256_fmadd_pd(
                _mm256_mul_pd(r2, r2),
                p45,
                _mm256_fmadd_pd(p23, r2, _mm256_add_pd(tail, r)),
            );
            let y = _mm256_fmadd_pd(scale, tmp, scale);
            if _mm256_movemask_pd(in_range) == 0xf {
                return y;
            }
            fix_lanes(x, y, _mm256_movemask_pd(in_range))
        }
    }

    /// Replaces the lanes of `y` not set in `mask` by the scalar `exp` of the lane of `x`.
    #[cold]
    #[target_feature(enable = "avx2,fma")]
    #[allow(unused_unsafe)]
    unsafe fn fix_lanes(x: __m256d, y: __m256d, mask: i32) -> __m256d {
        let (mut xs, mut ys) = ([0.0f64; 4], [0.0f64; 4]);
        // SAFETY: AVX2 is available (caller); the stores write 4 lanes into 4-element arrays.
        unsafe {
            _mm256_storeu_pd(xs.as_mut_ptr(), x);
            _mm256_storeu_pd(ys.as_mut_ptr(), y);
        }
        for l in 0..4 {
            if mask & (1 << l) == 0 {
                ys[l] = exp(xs[l]);
            }
        }
        // SAFETY: as above; the load reads 4 lanes of a 4-element array.
        unsafe { _mm256_loadu_pd(ys.as_ptr()) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic xorshift stream.
    fn xorshift(s: &mut u64) -> u64 {
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        *s
    }

    /// Inputs over the whole range that matters: the RBF arguments (−sq/b², mostly in
    /// [−60, 0]), every binade from 2⁻⁶⁰ to 2¹¹, the special cases and their edges.
    fn inputs() -> Vec<f64> {
        let mut v = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            5e-324,
            f64::from_bits(0x3c90 << 48),
            -f64::from_bits(0x3c90 << 48),
            f64::from_bits((0x3c90 << 48) - 1),
            512.0,
            -512.0,
            f64::from_bits(512f64.to_bits() - 1),
            -f64::from_bits(512f64.to_bits() - 1),
            1024.0,
            -1024.0,
            709.782712893384,
            709.7827128933841,
            -708.3964185322641,
            -708.4,
            -744.4400719213812,
            -745.1332191019411,
            -745.1332191019412,
            -746.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MAX,
            -f64::MAX,
        ];
        let mut s = 0x2545_f491_4f6c_dd1d_u64;
        for _ in 0..300_000 {
            let u = (xorshift(&mut s) >> 11) as f64 / (1u64 << 53) as f64;
            v.push(-60.0 * u);
            v.push(-0.05 * u);
            let e = (xorshift(&mut s) % 72) as i32 - 60;
            let sign = if xorshift(&mut s) & 1 == 0 { 1.0 } else { -1.0 };
            v.push(sign * (1.0 + u) * 2f64.powi(e));
            v.push(-750.0 * u);
        }
        v
    }

    #[test]
    fn by_hand() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-0.0), 1.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(1000.0), f64::INFINITY);
        assert_eq!(exp(-1000.0), 0.0);
        assert!((exp(1.0) - std::f64::consts::E).abs() <= f64::EPSILON * 3.0);
        assert!((exp(-1.25) - 0.286_504_796_860_190_1).abs() < 1e-16);
        // Subnormal results and the rounding path of special_case.
        let tiny = exp(-740.0);
        assert!(tiny > 0.0 && tiny < f64::MIN_POSITIVE);
        assert!((tiny / 4.2e-322 - 1.0).abs() < 0.01, "{tiny:e}");
    }

    /// On x86-64 glibc with FMA, `f64::exp` is glibc's `__exp_fma`: the port must agree with
    /// it bit for bit (elsewhere it is still a < 0.51 ulp `exp`: checked loosely).
    #[test]
    fn matches_the_platform_exp() {
        let exact = cfg!(all(
            target_arch = "x86_64",
            target_os = "linux",
            target_env = "gnu"
        )) && has_avx2_fma();
        for x in inputs() {
            let (ours, libm) = (exp(x), x.exp());
            if exact {
                assert!(
                    ours.to_bits() == libm.to_bits() || (ours.is_nan() && libm.is_nan()),
                    "exp({x:e}) = {ours:e}, libm {libm:e}"
                );
            } else if libm.is_finite() && libm > 1e-300 {
                assert!(
                    (ours - libm).abs() <= 2.0 * f64::EPSILON * libm,
                    "exp({x:e})"
                );
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_kernel_equals_scalar() {
        use std::arch::x86_64::*;
        if !has_avx2_fma() {
            return;
        }
        let v = inputs();
        for chunk in v.chunks_exact(4) {
            let mut out = [0.0f64; 4];
            // SAFETY: AVX2 and FMA are available (checked above); 4-lane loads and stores.
            unsafe {
                let y = avx2::exp4(_mm256_loadu_pd(chunk.as_ptr()));
                _mm256_storeu_pd(out.as_mut_ptr(), y);
            }
            for (x, y) in chunk.iter().zip(out) {
                let want = exp(*x);
                assert!(
                    y.to_bits() == want.to_bits() || (y.is_nan() && want.is_nan()),
                    "exp4({x:e}) = {y:e}, scalar {want:e}"
                );
            }
        }
    }
}
