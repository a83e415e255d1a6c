//! Our own `exp`, written from the mathematics, as a scalar function ([`exp`]) and as an
//! in-place slice form ([`exp_in_place`]) with a 4-lane AVX2 + FMA kernel chosen at run time.
//! The RBF layers use the slice form on their 32 and 64 arguments (see [`crate::rbf`]).
//!
//! # Method
//!
//! A table-driven reduction (Tang's method): with `N = 64`,
//! `x = n·ln2/N + r = (64k + j)·ln2/64 + r` and `eˣ = 2ᵏ · 2^(j/64) · eʳ`.
//!
//! 1. **Range reduction.** `n = round(x·64/ln2)`, rounded by adding `1.5·2⁵²` to
//!    `x·INV_STEP` (one FMA): the sum's low significand bits are then `n` itself, whose low 6
//!    bits are `j` and the others `k = ⌊n/64⌋`. `ln2/64` is split Cody–Waite style into
//!    `STEP_HI` (36 significant bits, so `n·STEP_HI` is exact for `|n| < 2¹⁷`) and `STEP_LO`:
//!    `r_hi = x − n·STEP_HI` is exact (Sterbenz: `x` and `n·STEP_HI` are within a factor 2
//!    when `n ≠ 0`), `r = r_hi − n·STEP_LO` is rounded once. `|r| ≤ ln2/128 < 2⁻⁷·⁵`, so that
//!    rounding (≤ 2⁻⁶¹) is 1/500 ulp of the result.
//! 2. **Table.** `2^(j/64) = T_HI[j] + T_LO[j]` (two doubles, to about 2⁻¹⁰⁶), 64 entries
//!    derived in exact decimal arithmetic (`controller/tools/exp_table.rs`).
//! 3. **Polynomial.** `eʳ − 1 ≈ p = r + r²·P(r)`, `P(r) = C[0] + C[1]·r + … + C[4]·r⁴` with
//!    `C[0] = 1/2`: the minimax fit of the relative error of `1 + p` on `|r| ≤ ln2/128`
//!    (2⁻⁷⁰ with the rounded coefficients; degree 3 would give 2⁻⁵⁷·⁹, up to 0.03 ulp, and
//!    measurably more results differing from `f64::exp`), by Estrin's scheme.
//! 4. **Summation.** `2^(j/64)·eʳ ≈ T_HI + (T_HI·p + T_LO)`: the small term (≤ 0.011) is
//!    rounded once by an FMA, then added to `T_HI`. The result `m ∈ [0.99, 2)`.
//! 5. **Scaling.** `k` is added to `m`'s exponent field (an integer addition: exact while the
//!    result is normal).
//!
//! The error before the last rounding is at most about 0.01 ulp (the rounding of the small
//! term 0.005, `T_LO·p` left out 0.003, `r` 0.002), so the result is within about 0.51 ulp
//! of `eˣ`: the correctly rounded value except when `eˣ` lies within that
//! error of a midpoint between two doubles. The constants and the table come from
//! `controller/tools/derive_exp.py` (Python 3, standard library only: Remez exchange in
//! exact `decimal` arithmetic); rerun it from the repository root with
//! `python3 controller/tools/derive_exp.py --check` (or `--write` to regenerate
//! `controller/tools/exp_constants.txt`, which the test `constants_are_the_derivation`
//! compares with the constants here bit for bit, and `exp_table.rs`, which the test
//! `table_is_two_to_the_j_over_64` checks independently in double-double arithmetic).
//!
//! # Range and special values
//!
//! The kernel covers `|x| < 708` (then `k ∈ [−1022, 1021]` and the result is normal).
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
//! Cost (callgrind, `bench`'s `floor` binary, 2026-12-21): the AVX2 loop takes about 40
//! instructions per block of 4 (two gathers, 9 FMAs; LLVM rematerialises some of the 13
//! constants for want of registers), about 10 per value; the two RBF layers of a
//! closed-loop step (96 nodes, exponents and `exp` fused, see [`crate::rbf`]) about 1 520
//! instructions, against about 2 560 with the previous Cody–Waite kernel (degree-12
//! polynomial, about 16 per value) and separate passes.
//!
//! Measured against the platform's `f64::exp` (glibc 2.36, x86-64):
//! - `accuracy_against_the_platform_exp` (about 200 000 arguments over `[−745, 710]`, the RBF
//!   range, every binade, the special values): at most 1 ulp, 0.30 % of the results differ;
//! - `accuracy_long` (`cargo test -p helicopter-controller --lib --release -- --ignored accuracy_long`,
//!   10⁷ random arguments over `[−745, 710]` and a dense grid of 10⁷ over the RBF range
//!   `[−60, 0]`): at most 1 ulp, 0.19 % (random) and 0.18 % (grid) of the results differ.
//!
//! (The previous kernel, bounded by about 0.53 ulp: 0.35 %, 0.26 % and 0.24 %.) glibc's error
//! bound is 0.51 ulp, ours about 0.51: where the two differ, either may be the correctly
//! rounded one (not re-checked against `decimal` for this kernel).

use std::ops::{Add, Mul, Neg, Sub};

/// `N/ln2` rounded, `N = 64` table entries per binade (`64·log₂e` exactly).
const INV_STEP: f64 = 92.33248261689366;
/// `ln2/64` rounded to 36 significant bits: `n·STEP_HI` is exact for `|n| < 2¹⁷`.
const STEP_HI: f64 = 0.010830424696223417;
/// `ln2/64 − STEP_HI`, rounded.
const STEP_LO: f64 = 2.572804622327669e-14;
/// `log₂ N`: the low 6 bits of `n` index the table, the others are `k`.
const TABLE_BITS: u32 = 6;
/// `P(r) = C[0] + C[1]·r + … + C[4]·r⁴`, with `eʳ ≈ 1 + r + r²·P(r)` on `|r| ≤ ln2/128`.
const C: [f64; 5] = [
    0.5,
    0.16666666666657895,
    0.04166666666669546,
    0.00833334199085512,
    0.0013888884817627148,
];
// T_HI[j] + T_LO[j] = 2^(j/64), written by the derivation script.
include!("../tools/exp_table.rs");
/// `1.5·2⁵²`: adding it to `|t| < 2⁵¹` rounds `t` to an integer `n` and leaves `2⁵¹ + n` in the
/// significand bits.
const SHIFT: f64 = 6755399441055744.0;
/// The kernel's range `|x| < FAST_LIMIT`: `k ∈ [−1022, 1021]`, `eˣ` normal.
const FAST_LIMIT: f64 = 708.0;

/// What [`exp_kernel`] needs of a number type: `f64` (scalar) or 4 AVX2 lanes. Every
/// operation rounds once, as IEEE 754 prescribes, or is exact, so the two give the same bits.
trait Lanes:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Neg<Output = Self>
{
    /// Every lane `v`.
    fn splat(v: f64) -> Self;
    /// `self·a + b` with one rounding.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// `table[n mod 64]` for `shifted = SHIFT + n`.
    fn lookup(shifted: Self, table: &[f64; 64]) -> Self;
    /// `y·2ᵏ` for `shifted = SHIFT + n`, `k = ⌊n/64⌋`, by adding `k` to the exponent field:
    /// exact while `y` and the result are normal.
    fn scale_by_pow2(y: Self, shifted: Self) -> Self;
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
    fn lookup(shifted: Self, table: &[f64; 64]) -> Self {
        // The low significand bits are n mod 2⁵¹; 2⁵¹ is a multiple of 64.
        table[(shifted.to_bits() & 63) as usize]
    }
    #[inline(always)]
    fn scale_by_pow2(y: Self, shifted: Self) -> Self {
        // (bits >> 6) ends in the bits of ⌊n/64⌋ (the bits of SHIFT above bit 5 end in 12
        // zeros), so << 52 leaves k mod 2¹² in the exponent field.
        let k_field = (shifted.to_bits() >> TABLE_BITS) << 52;
        f64::from_bits(y.to_bits().wrapping_add(k_field))
    }
}

/// `eˣ` split as `(m, shifted)`: `eˣ ≈ m·2ᵏ` with `m ∈ [0.99, 2)`, `shifted = SHIFT + n`,
/// `k = ⌊n/64⌋` (see the module docs for the steps). Valid for `|x| < 2⁴⁴`.
#[inline(always)]
fn exp_split<V: Lanes>(x: V) -> (V, V) {
    let c = V::splat;
    let shifted = x.mul_add(c(INV_STEP), c(SHIFT));
    let n = shifted - c(SHIFT);
    let r_hi = n.mul_add(c(-STEP_HI), x); // exact (module docs)
    let r = n.mul_add(c(-STEP_LO), r_hi); // |r| ≤ ln2/128, rounding error ≤ 2⁻⁶¹
    // eʳ − 1 ≈ p = r + r²·P(r), P by Estrin's scheme: (C0 + C1·r) + r²·((C2 + C3·r) + r²·C4).
    let r2 = r * r;
    let p_lo = r.mul_add(c(C[1]), c(C[0]));
    let p_hi = r2.mul_add(c(C[4]), r.mul_add(c(C[3]), c(C[2])));
    let p = r2.mul_add(p_hi.mul_add(r2, p_lo), r);
    // 2^(j/64)·eʳ ≈ T_HI + (T_HI·p + T_LO): the small term rounded once, then the one sum
    // (T_LO·p, below 2⁻⁶⁰, is left out).
    let t_hi = V::lookup(shifted, &T_HI);
    let t_lo = V::lookup(shifted, &T_LO);
    (t_hi + t_hi.mul_add(p, t_lo), shifted)
}

/// `eˣ` for `|x| < FAST_LIMIT` (the kernel shared by the scalar and the AVX2 forms).
#[inline(always)]
fn exp_kernel<V: Lanes>(x: V) -> V {
    let (m, shifted) = exp_split(x);
    V::scale_by_pow2(m, shifted)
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
    // 708 ≤ |x| ≤ 746: k ∈ [−1077, 1024]; 2ᵏ = 2^(k ∓ 64)·2^(±64), both normal.
    let (m, shifted) = exp_split(x);
    let k = ((shifted - SHIFT) as i64) >> TABLE_BITS; // ⌊n/64⌋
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
        fn lookup(shifted: Self, table: &[f64; 64]) -> Self {
            // As for f64: the low 6 significand bits are n mod 64, which the gather reads
            // within the table.
            Self(unsafe {
                let j = _mm256_and_si256(_mm256_castpd_si256(shifted.0), _mm256_set1_epi64x(63));
                _mm256_i64gather_pd::<8>(table.as_ptr(), j)
            })
        }
        #[inline(always)]
        fn scale_by_pow2(y: Self, shifted: Self) -> Self {
            // As for f64: (bits >> 6) << 52 is k mod 2¹² in the exponent field.
            Self(unsafe {
                let bits = _mm256_castpd_si256(shifted.0);
                let k_field = _mm256_slli_epi64::<52>(_mm256_srli_epi64::<6>(bits));
                _mm256_castsi256_pd(_mm256_add_epi64(_mm256_castpd_si256(y.0), k_field))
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

    /// `exp` of 4 elements in place.
    #[inline(always)]
    fn exp4(block: &mut [f64; 4]) {
        // SAFETY: only called from `exp_in_place` (AVX2 and FMA available, compiled for them);
        // the load reads the 4 elements of `block`.
        unsafe { exp4_into(_mm256_loadu_pd(block.as_ptr()), block) }
    }

    /// `exp` of the 4 lanes of `x` into `out`, the bits of [`super::exp`] in every lane; lanes
    /// outside the kernel's range (rare in the RBF layers) are recomputed by the scalar
    /// special-case path. For callers that have the arguments in a register (the RBF layer).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA, and the caller must be compiled for them (this is
    /// inlined into it).
    #[inline(always)]
    pub(crate) unsafe fn exp4_into(x: __m256d, out: &mut [f64; 4]) {
        // SAFETY: the caller's contract; the store writes the 4 elements of `out`.
        unsafe {
            // Not |x| < FAST_LIMIT (NaN included): one compare and one test on the fast path.
            let abs = _mm256_andnot_pd(_mm256_set1_pd(-0.0), x);
            let outside = _mm256_cmp_pd::<_CMP_NLT_UQ>(abs, _mm256_set1_pd(FAST_LIMIT));
            let y = exp_kernel(F64x4(x)).0;
            if _mm256_testz_pd(outside, outside) == 0 {
                fix_lanes(out, x, y, _mm256_movemask_pd(outside));
            } else {
                _mm256_storeu_pd(out.as_mut_ptr(), y);
            }
        }
    }

    /// Stores the kernel's results `y` into `out` except in the lanes whose bit in `outside` is
    /// set, which get the `exp` of their argument (that lane of `x`) by the scalar
    /// special-case path.
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA.
    #[cold]
    #[inline(never)]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn fix_lanes(out: &mut [f64; 4], x: __m256d, y: __m256d, outside: i32) {
        let (mut args, mut kernel) = ([0.0; 4], [0.0; 4]);
        // SAFETY: stores 4 doubles into each array (the CPU has AVX, the caller's contract).
        unsafe {
            _mm256_storeu_pd(args.as_mut_ptr(), x);
            _mm256_storeu_pd(kernel.as_mut_ptr(), y);
        }
        for (lane, o) in out.iter_mut().enumerate() {
            *o = if outside & (1 << lane) != 0 {
                exp_outside_fast_range(args[lane])
            } else {
                kernel[lane]
            };
        }
    }
}

/// [`exp`] of 4 AVX2 lanes into `out` (see `avx2::exp4_into`).
#[cfg(target_arch = "x86_64")]
pub(crate) use avx2::exp4_into;

#[cfg(test)]
mod tests {
    use super::*;

    /// The derivation's output (`controller/tools/derive_exp.py --write`).
    const DERIVED: &str = include_str!("../tools/exp_constants.txt");

    #[test]
    fn constants_are_the_derivation() {
        let mut seen = 0;
        for line in DERIVED.lines().filter(|l| !l.starts_with('#')) {
            let mut f = line.split_whitespace();
            let (name, bits) = (f.next().unwrap(), f.next().unwrap());
            let bits = u64::from_str_radix(bits.trim_start_matches("0x"), 16).unwrap();
            let ours = match name {
                "INV_STEP" => INV_STEP,
                "STEP_HI" => STEP_HI,
                "STEP_LO" => STEP_LO,
                c => C[c.trim_start_matches('C').parse::<usize>().unwrap()],
            };
            assert_eq!(ours.to_bits(), bits, "{name}: source {ours:e}, derived");
            seen += 1;
        }
        assert_eq!(seen, 3 + C.len(), "every constant is derived");
        // What the reduction relies on: 17 trailing zero bits, the split sums to ln2/64.
        assert_eq!(INV_STEP, 64.0 * std::f64::consts::LOG2_E);
        assert!(STEP_HI.to_bits().trailing_zeros() >= 17);
        assert_eq!(STEP_HI + STEP_LO, std::f64::consts::LN_2 / 64.0);
        assert_eq!(SHIFT, 1.5 * 2f64.powi(52));
        assert_eq!((SHIFT.to_bits() >> TABLE_BITS) & 0xfff, 0);
    }

    /// `a·b` of two double-doubles `(hi, lo)` (relative error about 2⁻¹⁰⁴).
    fn dd_mul((ah, al): (f64, f64), (bh, bl): (f64, f64)) -> (f64, f64) {
        let p = ah * bh;
        let e = ah.mul_add(bh, -p) + (ah * bl + al * bh);
        let hi = p + e;
        (hi, e - (hi - p))
    }

    /// The committed table, checked independently of the script: `T_HI[j]` is within 1 ulp of
    /// `2f64.powf(j/64)` and is `2^(j/64)` rounded to nearest (`|T_LO| ≤ ulp/2`), and
    /// `(T_HI + T_LO)⁶⁴ = 2ʲ` to 2⁻⁹⁴ in double-double arithmetic (six squarings; a table
    /// error ε shows up as 64·ε).
    #[test]
    fn table_is_two_to_the_j_over_64() {
        for j in 0..64 {
            let (hi, lo) = (T_HI[j], T_LO[j]);
            let want = 2f64.powf(j as f64 / 64.0);
            assert!(
                hi.to_bits().abs_diff(want.to_bits()) <= 1,
                "T_HI[{j}] = {hi:e}"
            );
            let half_ulp = (hi.next_up() - hi) / 2.0;
            assert!(
                lo.abs() <= half_ulp,
                "T_LO[{j}] = {lo:e} is not a rounding error"
            );
            let mut t = (hi, lo);
            for _ in 0..6 {
                t = dd_mul(t, t);
            }
            let two_j = 2f64.powi(j as i32);
            let rel = ((t.0 - two_j) + t.1) / two_j;
            assert!(
                rel.abs() < 2f64.powi(-94),
                "T[{j}]^64 = 2^{j}·(1 + {rel:e})"
            );
        }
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
        assert!(differ * 100 < n, "{differ} of {n} differ"); // < 1 % (measured 0.30 %)
    }

    /// `cargo test -p helicopter-controller --lib --release -- --ignored accuracy_long --nocapture`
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
