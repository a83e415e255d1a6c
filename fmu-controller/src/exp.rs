//! Our own `exp`, written from the mathematics, as a scalar function ([`exp`]) and as an
//! in-place slice form ([`exp_in_place`]) with a 4-lane AVX2 + FMA kernel chosen at run time.
//! The RBF layers use the slice form on their 32 and 64 arguments (see [`crate::rbf`]).
//!
//! # Method
//!
//! 1. **Range reduction.** `x = k·ln2 + r` with `k = round(x/ln2)`, so `|r| ≤ ln2/2` and
//!    `eˣ = 2ᵏ·eʳ`. `k` is rounded by adding `1.5·2⁵²` to `x·log₂e` (one FMA): the sum's low
//!    significand bits are then `k` itself, which later build `2ᵏ`. `ln2` is split
//!    Cody–Waite style into `LN2_HI` (42 significant bits, so `k·LN2_HI` is exact for `|k| < 2¹¹`)
//!    and `LN2_LO`: `r_hi = x − k·LN2_HI` is exact, `r = r_hi − k·LN2_LO` is rounded, and its
//!    rounding error is kept as `r_lo` (`|r_lo| ≤ 2⁻⁵⁵`), so the reduced argument is the
//!    double-double `r + r_lo`.
//! 2. **Polynomial.** `eʳ ≈ 1 + r + r²·P(r)` with `P(r) = C[0] + C[1]·r + … + C[10]·r¹⁰` and
//!    `C[0] = 1/2`: the minimax fit of the relative error on `|r| ≤ ln2/2` (relative error of
//!    the rounded coefficients 2⁻⁶⁰·⁰). `e^(r + r_lo) ≈ eʳ + r_lo·(1 + r)`.
//! 3. **Summation.** The two large terms are added without error: `1 + r = hi + lo` (Fast2Sum,
//!    `|r| < 1`), `r² = r2 + r2_err` (one FMA), `hi + r2/2 = s + s_lo` (Fast2Sum). The rest,
//!    `s_lo + lo + r2_err/2 + r_lo·(1 + r) + r³·(C[1] + … + C[10]·r⁹)` (at most 0.008), is
//!    rounded once and added to `s` last. The degree-9 polynomial in it is evaluated by
//!    Estrin's scheme (a shorter dependency chain than Horner's, the same accuracy here).
//! 4. **Scaling.** The sum is multiplied by `2ᵏ` built from the exponent bits (exact while the
//!    result is normal).
//!
//! The error before the last rounding is at most about 0.03 ulp, so the result is within about
//! 0.53 ulp of `eˣ` (0.5297 ulp was the worst seen against 60-digit `decimal`): the correctly
//! rounded value except when `eˣ` lies within that error of a midpoint between two doubles.
//! The constants come from `fmu-controller/tools/derive_exp.py`
//! (Python 3, standard library only: Remez exchange in exact `decimal` arithmetic); rerun it
//! from the repository root with `python3 fmu-controller/tools/derive_exp.py --check` (or
//! `--write` to regenerate `fmu-controller/tools/exp_constants.txt`, which the test
//! `constants_are_the_derivation` compares with the constants here bit for bit).
//!
//! # Range and special values
//!
//! The kernel covers `|x| < 708` (then `k ∈ [−1021, 1021]`: `2ᵏ` and the result are normal).
//! Outside it (`exp_outside_fast_range`, also the lanes of the AVX2 kernel that fall there)
//! the same kernel runs with `2ᵏ` applied in two steps: results above `f64::MAX` give `+∞`
//! (`x > 709.782712893384`), subnormal results are rounded twice (still ≤ 1 ulp), results below
//! half the smallest subnormal give `0` (`x < −745.1332191019411`); `NaN → NaN`, `+∞ → +∞`,
//! `−∞ → 0`, `exp(±0) = 1`, as `f64::exp`.
//!
//! # Bits, speed and accuracy
//!
//! The scalar form uses [`f64::mul_add`] for every FMA of the AVX2 form and both run the one
//! generic `exp_kernel`, so they give identical bits lane by lane on every CPU. Without FMA
//! hardware (or when not inlined into code compiled for FMA) `mul_add` is the libm `fma`
//! call: correct, only slower.
//!
//! Speed (min of 40 runs, AMD EPYC, 2026-12-21): `exp_in_place` of 64 arguments 118 ns; the
//! 64-node RBF layer 165 ns with it, 440 ns with `f64::exp` (`cargo bench -p bench`, rows
//! "RBF basis, 64 actor nodes").
//!
//! Measured against the platform's `f64::exp` (glibc 2.36, x86-64):
//! - `accuracy_against_the_platform_exp` (about 200 000 arguments over `[−745, 710]`, the RBF
//!   range, every binade, the special values): at most 1 ulp, 0.35 % of the results differ;
//! - `accuracy_long` (`cargo test -p fmu-controller --lib --release -- --ignored accuracy_long`,
//!   10⁷ random arguments over `[−745, 710]` and a dense grid of 10⁷ over the RBF range
//!   `[−60, 0]`): at most 1 ulp, 0.26 % (random) and 0.24 % (grid) of the results differ.
//!
//! Where the two differ, `f64::exp` is the correctly rounded one 3 times in 4 (checked against
//! 60-digit `decimal` on 1000 cases over `[−60, 10]`): glibc's error bound is 0.51 ulp, ours
//! about 0.53.

use std::ops::{Add, Mul, Neg, Sub};

/// `log₂e = 1/ln2`, rounded (the standard library's constant is that double; tested).
const LOG2_E: f64 = std::f64::consts::LOG2_E;
/// `ln2` rounded to 42 significant bits: `k·LN2_HI` is exact for `|k| < 2¹¹`.
const LN2_HI: f64 = 0.6931471805598903;
/// `ln2 − LN2_HI`, rounded.
const LN2_LO: f64 = 5.497923018708371e-14;
/// `P(r) = C[0] + C[1]·r + … + C[10]·r¹⁰`, with `eʳ ≈ 1 + r + r²·P(r)` on `|r| ≤ ln2/2`.
const C: [f64; 11] = [
    0.5,
    0.1666666666666668,
    0.041666666666666415,
    0.008333333333318543,
    0.0013888888889033114,
    0.00019841269893306225,
    2.4801587025840157e-05,
    2.755723748953178e-06,
    2.755752595618934e-07,
    2.5111234199214914e-08,
    2.083853534033606e-09,
];
/// `1.5·2⁵²`: adding it to `|t| < 2⁵¹` rounds `t` to an integer `k` and leaves `2⁵¹ + k` in the
/// significand bits.
const SHIFT: f64 = 6755399441055744.0;
/// The kernel's range `|x| < FAST_LIMIT`: `k ∈ [−1021, 1021]`, `2ᵏ` and `eˣ` normal.
const FAST_LIMIT: f64 = 708.0;

/// What [`exp_kernel`] needs of a number type: `f64` (scalar) or 4 AVX2 lanes. Every
/// operation rounds once, as IEEE 754 prescribes, so the two give the same bits.
trait Lanes:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self>
{
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// `self·a + b` with one rounding.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// `2ᵏ` for `shifted = SHIFT + k` (`k ∈ [−1022, 1023]`): `k + 1023` into the exponent field.
    fn pow2_of_shifted(shifted: Self) -> Self;
}

impl Lanes for f64 {
    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn pow2_of_shifted(shifted: Self) -> Self {
        // The low 12 bits of the significand are k mod 2¹² (2⁵¹ is a multiple of 2¹²).
        f64::from_bits((shifted.to_bits() << 52).wrapping_add(1023 << 52))
    }
}

/// `eˣ` split as `(m, shifted)`: `eˣ ≈ m·2ᵏ` with `m ∈ [0.7, 1.42]` and `shifted = SHIFT + k`
/// (see the module docs for the steps). Valid for `|x| < 2⁵⁰`.
#[inline(always)]
fn exp_split<V: Lanes>(x: V) -> (V, V) {
    let c = V::splat;
    let shifted = x.mul_add(c(LOG2_E), c(SHIFT));
    let k = shifted - c(SHIFT);
    let r_hi = k.mul_add(c(-LN2_HI), x); // exact (module docs)
    let r = k.mul_add(c(-LN2_LO), r_hi);
    // The rounding error of r: r_hi − r is exact when r_hi and r are within a factor 2
    // (Sterbenz), and off by at most 2⁻⁸⁷ otherwise (|r_hi − r| ≤ |k·LN2_LO| + 2⁻⁵⁵ < 2⁻³⁴).
    let r_lo = k.mul_add(c(-LN2_LO), r_hi - r);
    // eʳ ≈ (1 + r) + r²/2 + r³·(C[1] + C[2]·r + … + C[10]·r⁹) (C[0] = 1/2). The two large
    // terms are added exactly (as sums of two doubles), the small rest rounded once at the end.
    let hi = c(1.0) + r;
    let lo = (c(1.0) - hi) + r; // 1 + r = hi + lo exactly (Fast2Sum, |r| < 1)
    let r2 = r * r;
    let r2_err = r.mul_add(r, -r2); // r·r = r2 + r2_err exactly
    let half_r2 = c(C[0]) * r2; // exact
    let s = hi + half_r2;
    let s_lo = (hi - s) + half_r2; // hi + r2/2 = s + s_lo exactly (hi ≥ 0.65 > r2/2)
    // q = C[1] + C[2]·r + … + C[10]·r⁹ by Estrin's scheme (pairs, then powers r², r⁴, r⁸):
    // a dependency chain of 4 FMAs instead of Horner's 9, so more of the work runs in parallel.
    let pair = |i: usize| r.mul_add(c(C[i + 1]), c(C[i]));
    let r4 = r2 * r2;
    let q14 = pair(3).mul_add(r2, pair(1));
    let q58 = pair(7).mul_add(r2, pair(5));
    let q = pair(9).mul_add(r4 * r4, q58.mul_add(r4, q14));
    // The rest, ≤ 0.008: s_lo + lo + r2_err/2 + r_lo·(1 + r) + r³·q (e^(r + r_lo) ≈ eʳ + r_lo·eʳ).
    let rest = r_lo.mul_add(r, r_lo) + (s_lo + lo);
    let rest = r2_err.mul_add(c(C[0]), rest);
    let rest = (r2 * r).mul_add(q, rest);
    (s + rest, shifted)
}

/// `eˣ` for `|x| < FAST_LIMIT` (the kernel shared by the scalar and the AVX2 forms).
#[inline(always)]
fn exp_kernel<V: Lanes>(x: V) -> V {
    let (m, shifted) = exp_split(x);
    m * V::pow2_of_shifted(shifted)
}

/// `eˣ`, within 1 ulp of `f64::exp` (see the module docs for the method and the measured
/// accuracy); the same bits as [`exp_in_place`] on every CPU.
#[inline]
pub fn exp(x: f64) -> f64 {
    if x.abs() < FAST_LIMIT {
        exp_kernel(x)
    } else {
        exp_outside_fast_range(x)
    }
}

/// [`exp`] for `|x| ≥ FAST_LIMIT` and NaN: the special values, and the kernel with `2ᵏ`
/// applied in two steps (exact for normal results, one more rounding for subnormal ones).
#[cold]
#[inline(never)]
fn exp_outside_fast_range(x: f64) -> f64 {
    if x.is_nan() {
        return x + x; // quiet NaN
    }
    if x > 710.0 {
        return f64::INFINITY; // e⁷¹⁰ > f64::MAX; also +∞
    }
    if x < -746.0 {
        return 0.0; // e⁻⁷⁴⁶ < 2⁻¹⁰⁷⁵, half the smallest subnormal; also −∞
    }
    // 708 ≤ |x| ≤ 746: k ∈ [−1077, 1025]; 2ᵏ = 2^(k ∓ 64)·2^(±64), both normal.
    let (m, shifted) = exp_split(x);
    let k = (shifted - SHIFT) as i64;
    let pow2 = |e: i64| f64::from_bits(((e + 1023) as u64) << 52);
    let step = if k > 0 { 64 } else { -64 };
    m * pow2(k - step) * pow2(step)
}

/// Replaces every element of `v` by its [`exp`] (the same bits): 4 at a time with AVX2 + FMA
/// when the CPU has them (chosen at run time), one at a time otherwise.
pub fn exp_in_place(v: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        // SAFETY: the CPU has AVX2 and FMA.
        unsafe { avx2::exp_in_place(v) };
        return;
    }
    for x in v {
        *x = exp(*x);
    }
}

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

/// The 4-lane AVX2 + FMA form of [`exp_kernel`].
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use std::arch::x86_64::*;
    use std::ops::{Add, Mul, Neg, Sub};

    use super::{FAST_LIMIT, Lanes, exp_kernel, exp_outside_fast_range};

    /// Four `f64` lanes. Values exist only inside [`exp_in_place`], which runs only on a CPU
    /// with AVX2 and FMA: that is what makes the intrinsics in the operations sound.
    #[derive(Clone, Copy)]
    struct F64x4(__m256d);

    // SAFETY (every `unsafe` block of these impls): an `F64x4` exists only when the CPU has
    // AVX2 and FMA (see the type); the operations are always inlined into `exp_in_place`,
    // which is compiled for them.
    impl Add for F64x4 {
        type Output = Self;
        #[inline(always)]
        fn add(self, b: Self) -> Self {
            Self(unsafe { _mm256_add_pd(self.0, b.0) })
        }
    }
    impl Sub for F64x4 {
        type Output = Self;
        #[inline(always)]
        fn sub(self, b: Self) -> Self {
            Self(unsafe { _mm256_sub_pd(self.0, b.0) })
        }
    }
    impl Mul for F64x4 {
        type Output = Self;
        #[inline(always)]
        fn mul(self, b: Self) -> Self {
            Self(unsafe { _mm256_mul_pd(self.0, b.0) })
        }
    }
    impl Neg for F64x4 {
        type Output = Self;
        #[inline(always)]
        fn neg(self) -> Self {
            Self(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }
    impl Lanes for F64x4 {
        #[inline(always)]
        fn splat(v: f64) -> Self {
            Self(unsafe { _mm256_set1_pd(v) })
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            Self(unsafe { _mm256_fmadd_pd(self.0, a.0, b.0) })
        }
        #[inline(always)]
        fn pow2_of_shifted(shifted: Self) -> Self {
            // As for f64: the low 12 significand bits are k mod 2¹².
            Self(unsafe {
                let bits = _mm256_slli_epi64::<52>(_mm256_castpd_si256(shifted.0));
                _mm256_castsi256_pd(_mm256_add_epi64(bits, _mm256_set1_epi64x(1023 << 52)))
            })
        }
    }

    /// [`super::exp_in_place`] on AVX2 + FMA: whole blocks of 4, the last `len mod 4` elements
    /// padded to a block (so every element takes the same operations).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn exp_in_place(v: &mut [f64]) {
        let mut blocks = v.chunks_exact_mut(4);
        for block in &mut blocks {
            exp4(block.try_into().expect("a block of 4"));
        }
        let rest = blocks.into_remainder();
        if !rest.is_empty() {
            let mut block = [0.0; 4];
            block[..rest.len()].copy_from_slice(rest);
            exp4(&mut block);
            rest.copy_from_slice(&block[..rest.len()]);
        }
    }

    /// `exp` of 4 elements in place; lanes outside the kernel's range (rare in the RBF layers)
    /// are recomputed by the scalar special-case path.
    #[inline(always)]
    fn exp4(block: &mut [f64; 4]) {
        // SAFETY: only called from `exp_in_place` (AVX2 and FMA available, compiled for them);
        // the loads and stores access the 4 elements of `block` or of `x`.
        unsafe {
            let xv = _mm256_loadu_pd(block.as_ptr());
            let y = exp_kernel(F64x4(xv)).0;
            let abs = _mm256_andnot_pd(_mm256_set1_pd(-0.0), xv);
            let in_range =
                _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(abs, _mm256_set1_pd(FAST_LIMIT)));
            _mm256_storeu_pd(block.as_mut_ptr(), y);
            if in_range != 0b1111 {
                let mut x = [0.0; 4];
                _mm256_storeu_pd(x.as_mut_ptr(), xv);
                fix_lanes(block, &x, in_range);
            }
        }
    }

    /// Sets the lanes of `block` whose bit in `in_range` is clear to the `exp` of their
    /// argument in `x`, by the scalar special-case path (NaN fails the range test too).
    #[cold]
    #[inline(never)]
    fn fix_lanes(block: &mut [f64; 4], x: &[f64; 4], in_range: i32) {
        for (lane, (y, &x)) in block.iter_mut().zip(x).enumerate() {
            if in_range & (1 << lane) == 0 {
                *y = exp_outside_fast_range(x);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The derivation's output (`fmu-controller/tools/derive_exp.py --write`).
    const DERIVED: &str = include_str!("../tools/exp_constants.txt");

    #[test]
    fn constants_are_the_derivation() {
        let mut seen = 0;
        for line in DERIVED.lines().filter(|l| !l.starts_with('#')) {
            let mut f = line.split_whitespace();
            let (name, bits) = (f.next().unwrap(), f.next().unwrap());
            let bits = u64::from_str_radix(bits.trim_start_matches("0x"), 16).unwrap();
            let ours = match name {
                "LOG2_E" => LOG2_E,
                "LN2_HI" => LN2_HI,
                "LN2_LO" => LN2_LO,
                c => C[c.trim_start_matches('C').parse::<usize>().unwrap()],
            };
            assert_eq!(ours.to_bits(), bits, "{name}: source {ours:e}, derived");
            seen += 1;
        }
        assert_eq!(seen, 3 + C.len(), "every constant is derived");
        // What the reduction relies on: 11 trailing zero bits, the split sums to ln2.
        assert!(LN2_HI.to_bits().trailing_zeros() >= 11);
        assert_eq!(LN2_HI + LN2_LO, std::f64::consts::LN_2);
        assert_eq!(SHIFT, 1.5 * 2f64.powi(52));
    }

    /// The distance in ulps between two results (both finite or equal): for non-negative
    /// doubles the bit patterns are ordered like the values, across binades.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b || (a.is_nan() && b.is_nan()) {
            return 0;
        }
        assert!(a >= 0.0 && b >= 0.0, "{a:e} vs {b:e}");
        a.to_bits().abs_diff(b.to_bits())
    }

    /// A deterministic xorshift stream of uniform numbers in [0, 1).
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// Special values, the edges of the kernel's range, of overflow, of the subnormal range and
    /// of underflow (each with its neighbours), and the binade edges 2^e (−60 ≤ e ≤ 9).
    fn edges() -> Vec<f64> {
        let mut v = vec![
            0.0,
            -0.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            FAST_LIMIT,
            -FAST_LIMIT,
            709.782712893384,   // the largest x with a finite eˣ
            -708.3964185322641, // about ln(f64::MIN_POSITIVE): subnormal below
            -745.1332191019411, // the smallest x with eˣ > 0
            -744.4400719213812,
            710.0,
            -746.0,
            0.5 * std::f64::consts::LN_2,
            -0.5 * std::f64::consts::LN_2,
        ];
        for x in v.clone() {
            if x.is_finite() {
                v.extend([x.next_up(), x.next_down()]);
            }
        }
        for e in -60..=9 {
            let p = 2f64.powi(e);
            v.extend([
                p,
                -p,
                p.next_up(),
                -p.next_down(),
                p.next_down(),
                -p.next_up(),
            ]);
        }
        v
    }

    /// Max ulp difference from `f64::exp` and the number of results that differ.
    fn compare(args: impl IntoIterator<Item = f64>) -> (u64, usize, usize) {
        let (mut max, mut differ, mut n) = (0, 0, 0);
        for x in args {
            let d = ulps(exp(x), x.exp());
            assert!(d <= 1, "exp({x:e}) = {:e}, platform {:e}", exp(x), x.exp());
            max = max.max(d);
            differ += (d != 0) as usize;
            n += 1;
        }
        (max, differ, n)
    }

    #[test]
    fn by_hand() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-0.0), 1.0);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(709.782712893384), 1.7976931348622732e308);
        assert_eq!(exp(709.782712893384f64.next_up()), f64::INFINITY);
        assert_eq!(exp(-745.1332191019411), 5e-324);
        assert_eq!(exp((-745.1332191019411f64).next_down()), 0.0);
        assert_eq!(exp(1.0), std::f64::consts::E);
        assert_eq!(exp(std::f64::consts::LN_2), 2.0);
        assert!((exp(-1.25) - 0.286_504_796_860_190_1).abs() <= f64::EPSILON * 0.3);
        let tiny = exp(-740.0); // 4.2e-322, subnormal
        assert!(tiny > 0.0 && tiny < f64::MIN_POSITIVE && (tiny / 4.2e-322 - 1.0).abs() < 0.01);
    }

    /// About 200 000 arguments: uniform over [−745, 710], over the RBF range [−60, 0], over
    /// [−1, 1], each binade of |x| from 2⁻⁶⁰ to 2⁹, and the edges.
    #[test]
    fn accuracy_against_the_platform_exp() {
        let mut u = uniform(0x2545_f491_4f6c_dd1d);
        let mut args = edges();
        for _ in 0..40_000 {
            args.push(-745.0 + 1455.0 * u());
            args.push(-60.0 * u());
            args.push(2.0 * u() - 1.0);
            args.push(-708.0 - 37.5 * u()); // the subnormal and slow-path range
            let e = (u() * 70.0) as i32 - 60;
            args.push((1.0 + u()) * 2f64.powi(e) * if u() < 0.5 { 1.0 } else { -1.0 });
        }
        let (max, differ, n) = compare(args);
        eprintln!("{n} arguments: max {max} ulp, {differ} differ");
        assert!(n >= 200_000);
        assert!(differ * 100 < n, "{differ} of {n} differ"); // < 1 % (measured 0.35 %)
    }

    /// `cargo test -p fmu-controller --lib --release -- --ignored accuracy_long --nocapture`
    #[test]
    #[ignore = "long: 10^7 arguments"]
    fn accuracy_long() {
        let mut u = uniform(0x9e37_79b9_7f4a_7c15);
        let (max, differ, n) = compare((0..10_000_000).map(|_| -745.0 + 1455.0 * u()));
        eprintln!("random over [-745, 710]: {n} arguments, max {max} ulp, {differ} differ");
        let grid = (0..10_000_000).map(|i| -60.0 * i as f64 / 1e7);
        let (max, differ, n) = compare(grid);
        eprintln!("grid over [-60, 0]: {n} arguments, max {max} ulp, {differ} differ");
    }

    /// The slice form gives the scalar bits in every lane, for every length mod 4, with
    /// special values in any lane.
    #[test]
    fn in_place_equals_scalar() {
        let mut u = uniform(0x1234_5678_9abc_def1);
        let mut args = edges();
        args.extend((0..20_000).map(|_| -750.0 + 1470.0 * u()));
        args.extend((0..20_000).map(|_| -60.0 * u()));
        for len in 0..=9 {
            for start in (0..args.len().saturating_sub(len)).step_by(7) {
                let mut v = args[start..start + len].to_vec();
                exp_in_place(&mut v);
                for (x, y) in args[start..start + len].iter().zip(&v) {
                    let want = exp(*x);
                    assert!(
                        y.to_bits() == want.to_bits() || (y.is_nan() && want.is_nan()),
                        "len {len}: exp_in_place({x:e}) = {y:e}, exp {want:e}"
                    );
                }
            }
        }
    }
}
