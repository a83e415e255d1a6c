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
//! special-case paths, ported as well; the AVX2 kernel flags such lanes and the RBF layer
//! recomputes them with [`exp`].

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

    #[cfg(test)]
    use super::*;

    /// `exp` of each lane of `x` (bit-identical to [`exp`](super::exp)); lanes outside
    /// `2⁻⁵⁴ ≤ |x| < 512` (or NaN) are recomputed by the scalar [`exp`](super::exp). The
    /// general form, kept as the reference of [`exp4_neg`] (what the RBF layers use).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cfg(test)]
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

    /// `2⁻⁵⁴` and `512` as bits: [`exp`](super::exp)'s fast path is `2⁻⁵⁴ ≤ |x| < 512`.
    const RANGE_LO: u64 = 0x3c90 << 48;
    const RANGE_HI: u64 = 512f64.to_bits();

    /// The constants of [`exp4_neg`] as whole 4-lane vectors in memory. Read through an opaque
    /// reference (`std::hint::black_box`), they are operands of the arithmetic itself instead of
    /// one broadcast instruction per constant and use (what splat constants compile to with
    /// AVX2 when the 16 vector registers do not hold them all).
    #[repr(C, align(32))]
    pub(crate) struct NegExpConsts([[u64; 4]; 11]);

    /// The one [`NegExpConsts`].
    pub(crate) static NEG_EXP_CONSTS: NegExpConsts = NegExpConsts([
        [(-INV_LN2_N).to_bits(); 4],
        [SHIFT.to_bits(); 4],
        [NEG_LN2_HI_N.to_bits(); 4],
        [NEG_LN2_LO_N.to_bits(); 4],
        [C2.to_bits(); 4],
        [C3.to_bits(); 4],
        [C4.to_bits(); 4],
        [C5.to_bits(); 4],
        [127; 4],
        // Range test as one signed compare: lo ≤ b < hi (unsigned) ⇔
        // (b − lo) ⊕ 2⁶³ < (hi − lo) ⊕ 2⁶³ (signed), i.e. b + (2⁶³ − lo) ≤ (hi − lo) ⊕ 2⁶³ − 1.
        [(1u64 << 63).wrapping_sub(RANGE_LO); 4],
        [((RANGE_HI - RANGE_LO) ^ (1 << 63)).wrapping_sub(1); 4],
    ]);

    /// `EXP_TAB`'s `tail` column on its own (`EXP_TAB[2i]`), so that the gather index is
    /// `ki mod 128` itself (no doubling).
    static TAIL: [u64; 128] = {
        let mut t = [0; 128];
        let mut i = 0;
        while i < 128 {
            t[i] = EXP_TAB[2 * i];
            i += 1;
        }
        t
    };

    /// `EXP_TAB`'s scale-bits column (`EXP_TAB[2i + 1]`).
    static SCALE_BITS: [u64; 128] = {
        let mut t = [0; 128];
        let mut i = 0;
        while i < 128 {
            t[i] = EXP_TAB[2 * i + 1];
            i += 1;
        }
        t
    };

    /// `exp(−y)` of each lane of `y` for `y ≥ +0` or NaN (the RBF layers' `sq/b²`), with
    /// [`exp4`]'s operations on `x = −y` (so its bits, glibc's bits): the negation is folded
    /// exactly, `fma(x, a, b) = fma(y, −a, b)` and `fma(k, c, x) = fmsub(k, c, y)` (the same
    /// exact products and sums, one rounding each). `|x| = y` there, so the fast-path test is on
    /// `y`'s bits directly (a NaN with the sign bit set fails it too).
    ///
    /// Returns the results and, as a second value, all ones in the lanes outside `2⁻⁵⁴ ≤ y < 512`
    /// or NaN: those result lanes are meaningless and the caller must recompute them with the
    /// scalar [`exp`](super::exp) of `−y`.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    #[allow(unused_unsafe)] // the intrinsics are safe here from Rust 1.87, unsafe before
    pub(crate) unsafe fn exp4_neg(y: __m256d, k: &NegExpConsts) -> (__m256d, __m256i) {
        // SAFETY: the caller guarantees AVX2 and FMA; the loads read whole 32-byte-aligned rows
        // of `k`; the gathers read TAIL and SCALE_BITS at ki mod 128 ≤ 127, in bounds.
        unsafe {
            let c = |i: usize| _mm256_load_pd(k.0[i].as_ptr() as *const f64);
            let ci = |i: usize| _mm256_load_si256(k.0[i].as_ptr() as *const __m256i);
            let kd = _mm256_fmadd_pd(y, c(0), c(1));
            let ki = _mm256_castpd_si256(kd);
            let kd = _mm256_sub_pd(kd, c(1));
            let r = _mm256_fmsub_pd(kd, c(2), y);
            let r = _mm256_fmadd_pd(kd, c(3), r);
            let idx = _mm256_and_si256(ki, ci(8));
            let top = _mm256_slli_epi64::<45>(ki);
            let tail = _mm256_i64gather_pd::<8>(TAIL.as_ptr() as *const f64, idx);
            let hi = _mm256_i64gather_epi64::<8>(SCALE_BITS.as_ptr() as *const i64, idx);
            let scale = _mm256_castsi256_pd(_mm256_add_epi64(hi, top));
            let r2 = _mm256_mul_pd(r, r);
            let p45 = _mm256_fmadd_pd(r, c(7), c(6));
            let p23 = _mm256_fmadd_pd(r, c(5), c(4));
            let tmp = _mm256_fmadd_pd(
                _mm256_mul_pd(r2, r2),
                p45,
                _mm256_fmadd_pd(p23, r2, _mm256_add_pd(tail, r)),
            );
            let e = _mm256_fmadd_pd(scale, tmp, scale);
            let out = _mm256_cmpgt_epi64(_mm256_add_epi64(_mm256_castpd_si256(y), ci(9)), ci(10));
            (e, out)
        }
    }

    /// Replaces the lanes of `y` not set in `mask` by the scalar `exp` of the lane of `x`.
    #[cfg(test)]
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

    /// `exp4_neg(y)` is the scalar `exp(−y)` in every lane it does not flag, and flags exactly
    /// the lanes outside the fast path `2⁻⁵⁴ ≤ y < 512` (and NaN).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_neg_kernel_equals_scalar() {
        use std::arch::x86_64::*;
        if !has_avx2_fma() {
            return;
        }
        let mut v: Vec<f64> = inputs().into_iter().map(f64::abs).collect();
        v.extend([
            -f64::NAN,
            f64::from_bits(0x3c90 << 48),
            512.0,
            511.999_999_999_999_9,
        ]);
        v.extend([
            f64::from_bits((0x3c90 << 48) - 1),
            f64::from_bits(512f64.to_bits() + 1),
        ]);
        while !v.len().is_multiple_of(4) {
            v.push(0.5);
        }
        for chunk in v.chunks_exact(4) {
            let (mut out, mut flags) = ([0.0f64; 4], [0i64; 4]);
            // SAFETY: AVX2 and FMA are available (checked above); 4-lane loads and stores.
            unsafe {
                let (y, f) = avx2::exp4_neg(_mm256_loadu_pd(chunk.as_ptr()), &avx2::NEG_EXP_CONSTS);
                _mm256_storeu_pd(out.as_mut_ptr(), y);
                _mm256_storeu_si256(flags.as_mut_ptr() as *mut __m256i, f);
            }
            for ((y, e), f) in chunk.iter().zip(out).zip(flags) {
                let fast = (f64::from_bits(0x3c90 << 48)..512.0).contains(y);
                assert_eq!(f, if fast { 0 } else { -1 }, "flag of {y:e}");
                if fast {
                    let want = exp(-y);
                    assert_eq!(
                        e.to_bits(),
                        want.to_bits(),
                        "exp4_neg({y:e}) = {e:e}, scalar {want:e}"
                    );
                }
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
