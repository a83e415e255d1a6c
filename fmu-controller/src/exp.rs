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
//! [`exp`] and the AVX2 kernel perform exactly these operations (an FMA is exact-then-rounded
//! in hardware and in software alike), so they return glibc's bits on every machine — also on
//! a CPU without FMA, where glibc itself would pick its non-FMA variant and could differ by an
//! ulp. The constants and the table are glibc's `__exp_data` (the same numbers as
//! optimized-routines' `exp_data.c` for `N = 128`). The tests compare [`exp`] and the kernel
//! with the platform's `f64::exp` bit for bit on x86-64 glibc with FMA.
//!
//! Arguments outside `2⁻⁵⁴ ≤ |x| < 512` (tiny, huge, subnormal results, ±∞, NaN) take glibc's
//! special-case paths, ported as well; the AVX2 kernel hands such lanes to [`exp`].

/// `N/ln2` with `N = 128` (glibc `__exp_data.invln2N`).
const INV_LN2_N: f64 = f64::from_bits(0x4067_1547_652b_82fe);
/// `−ln2/N`, high part (trailing zeros so `kd·NEG_LN2_HI_N` is exact).
const NEG_LN2_HI_N: f64 = f64::from_bits(0xbf76_2e42_fefa_0000);
/// `−ln2/N`, low part.
const NEG_LN2_LO_N: f64 = f64::from_bits(0xbd0c_f79a_bc9e_3b3a);
/// `0x1.8p52`: adding it rounds to an integer held in the low mantissa bits.
const SHIFT: f64 = f64::from_bits(0x4338_0000_0000_0000);
/// Polynomial coefficients `C2..C5` (glibc `__exp_data.poly`).
const C2: f64 = f64::from_bits(0x3fdf_ffff_ffff_fdbd);
const C3: f64 = f64::from_bits(0x3fc5_5555_5555_543c);
const C4: f64 = f64::from_bits(0x3fa5_5555_cf17_2b91);
const C5: f64 = f64::from_bits(0x3f81_1111_67a4_d017);
/// Table size `N`.
const N: u64 = 128;
/// Exponent field of `2⁻⁵⁴`: below it `exp(x)` is `1 + x`.
const TOP_TINY: u32 = 0x3c9;
/// Exponent field of `512`: from it on the scale may leave the normal range.
const TOP_512: u32 = 0x408;
/// Exponent field of `1024`: from it on the result is 0 or ∞.
const TOP_1024: u32 = 0x409;

/// `2^(k/N) ≈ H[k]·(1 + T[k])`: `TAB[2k] = bits(T[k])`, `TAB[2k+1] = bits(H[k]) − (k << 52)/N`
/// (glibc `__exp_data.tab`, optimized-routines `exp_data.c`, `N = 128`).
#[rustfmt::skip]
static TAB: [u64; 2 * N as usize] = [
    0x0000000000000000, 0x3ff0000000000000,
    0x3c9b3b4f1a88bf6e, 0x3feff63da9fb3335,
    0xbc7160139cd8dc5d, 0x3fefec9a3e778061,
    0xbc905e7a108766d1, 0x3fefe315e86e7f85,
    0x3c8cd2523567f613, 0x3fefd9b0d3158574,
    0xbc8bce8023f98efa, 0x3fefd06b29ddf6de,
    0x3c60f74e61e6c861, 0x3fefc74518759bc8,
    0x3c90a3e45b33d399, 0x3fefbe3ecac6f383,
    0x3c979aa65d837b6d, 0x3fefb5586cf9890f,
    0x3c8eb51a92fdeffc, 0x3fefac922b7247f7,
    0x3c3ebe3d702f9cd1, 0x3fefa3ec32d3d1a2,
    0xbc6a033489906e0b, 0x3fef9b66affed31b,
    0xbc9556522a2fbd0e, 0x3fef9301d0125b51,
    0xbc5080ef8c4eea55, 0x3fef8abdc06c31cc,
    0xbc91c923b9d5f416, 0x3fef829aaea92de0,
    0x3c80d3e3e95c55af, 0x3fef7a98c8a58e51,
    0xbc801b15eaa59348, 0x3fef72b83c7d517b,
    0xbc8f1ff055de323d, 0x3fef6af9388c8dea,
    0x3c8b898c3f1353bf, 0x3fef635beb6fcb75,
    0xbc96d99c7611eb26, 0x3fef5be084045cd4,
    0x3c9aecf73e3a2f60, 0x3fef54873168b9aa,
    0xbc8fe782cb86389d, 0x3fef4d5022fcd91d,
    0x3c8a6f4144a6c38d, 0x3fef463b88628cd6,
    0x3c807a05b0e4047d, 0x3fef3f49917ddc96,
    0x3c968efde3a8a894, 0x3fef387a6e756238,
    0x3c875e18f274487d, 0x3fef31ce4fb2a63f,
    0x3c80472b981fe7f2, 0x3fef2b4565e27cdd,
    0xbc96b87b3f71085e, 0x3fef24dfe1f56381,
    0x3c82f7e16d09ab31, 0x3fef1e9df51fdee1,
    0xbc3d219b1a6fbffa, 0x3fef187fd0dad990,
    0x3c8b3782720c0ab4, 0x3fef1285a6e4030b,
    0x3c6e149289cecb8f, 0x3fef0cafa93e2f56,
    0x3c834d754db0abb6, 0x3fef06fe0a31b715,
    0x3c864201e2ac744c, 0x3fef0170fc4cd831,
    0x3c8fdd395dd3f84a, 0x3feefc08b26416ff,
    0xbc86a3803b8e5b04, 0x3feef6c55f929ff1,
    0xbc924aedcc4b5068, 0x3feef1a7373aa9cb,
    0xbc9907f81b512d8e, 0x3feeecae6d05d866,
    0xbc71d1e83e9436d2, 0x3feee7db34e59ff7,
    0xbc991919b3ce1b15, 0x3feee32dc313a8e5,
    0x3c859f48a72a4c6d, 0x3feedea64c123422,
    0xbc9312607a28698a, 0x3feeda4504ac801c,
    0xbc58a78f4817895b, 0x3feed60a21f72e2a,
    0xbc7c2c9b67499a1b, 0x3feed1f5d950a897,
    0x3c4363ed60c2ac11, 0x3feece086061892d,
    0x3c9666093b0664ef, 0x3feeca41ed1d0057,
    0x3c6ecce1daa10379, 0x3feec6a2b5c13cd0,
    0x3c93ff8e3f0f1230, 0x3feec32af0d7d3de,
    0x3c7690cebb7aafb0, 0x3feebfdad5362a27,
    0x3c931dbdeb54e077, 0x3feebcb299fddd0d,
    0xbc8f94340071a38e, 0x3feeb9b2769d2ca7,
    0xbc87deccdc93a349, 0x3feeb6daa2cf6642,
    0xbc78dec6bd0f385f, 0x3feeb42b569d4f82,
    0xbc861246ec7b5cf6, 0x3feeb1a4ca5d920f,
    0x3c93350518fdd78e, 0x3feeaf4736b527da,
    0x3c7b98b72f8a9b05, 0x3feead12d497c7fd,
    0x3c9063e1e21c5409, 0x3feeab07dd485429,
    0x3c34c7855019c6ea, 0x3feea9268a5946b7,
    0x3c9432e62b64c035, 0x3feea76f15ad2148,
    0xbc8ce44a6199769f, 0x3feea5e1b976dc09,
    0xbc8c33c53bef4da8, 0x3feea47eb03a5585,
    0xbc845378892be9ae, 0x3feea34634ccc320,
    0xbc93cedd78565858, 0x3feea23882552225,
    0x3c5710aa807e1964, 0x3feea155d44ca973,
    0xbc93b3efbf5e2228, 0x3feea09e667f3bcd,
    0xbc6a12ad8734b982, 0x3feea012750bdabf,
    0xbc6367efb86da9ee, 0x3fee9fb23c651a2f,
    0xbc80dc3d54e08851, 0x3fee9f7df9519484,
    0xbc781f647e5a3ecf, 0x3fee9f75e8ec5f74,
    0xbc86ee4ac08b7db0, 0x3fee9f9a48a58174,
    0xbc8619321e55e68a, 0x3fee9feb564267c9,
    0x3c909ccb5e09d4d3, 0x3feea0694fde5d3f,
    0xbc7b32dcb94da51d, 0x3feea11473eb0187,
    0x3c94ecfd5467c06b, 0x3feea1ed0130c132,
    0x3c65ebe1abd66c55, 0x3feea2f336cf4e62,
    0xbc88a1c52fb3cf42, 0x3feea427543e1a12,
    0xbc9369b6f13b3734, 0x3feea589994cce13,
    0xbc805e843a19ff1e, 0x3feea71a4623c7ad,
    0xbc94d450d872576e, 0x3feea8d99b4492ed,
    0x3c90ad675b0e8a00, 0x3feeaac7d98a6699,
    0x3c8db72fc1f0eab4, 0x3feeace5422aa0db,
    0xbc65b6609cc5e7ff, 0x3feeaf3216b5448c,
    0x3c7bf68359f35f44, 0x3feeb1ae99157736,
    0xbc93091fa71e3d83, 0x3feeb45b0b91ffc6,
    0xbc5da9b88b6c1e29, 0x3feeb737b0cdc5e5,
    0xbc6c23f97c90b959, 0x3feeba44cbc8520f,
    0xbc92434322f4f9aa, 0x3feebd829fde4e50,
    0xbc85ca6cd7668e4b, 0x3feec0f170ca07ba,
    0x3c71affc2b91ce27, 0x3feec49182a3f090,
    0x3c6dd235e10a73bb, 0x3feec86319e32323,
    0xbc87c50422622263, 0x3feecc667b5de565,
    0x3c8b1c86e3e231d5, 0x3feed09bec4a2d33,
    0xbc91bbd1d3bcbb15, 0x3feed503b23e255d,
    0x3c90cc319cee31d2, 0x3feed99e1330b358,
    0x3c8469846e735ab3, 0x3feede6b5579fdbf,
    0xbc82dfcd978e9db4, 0x3feee36bbfd3f37a,
    0x3c8c1a7792cb3387, 0x3feee89f995ad3ad,
    0xbc907b8f4ad1d9fa, 0x3feeee07298db666,
    0xbc55c3d956dcaeba, 0x3feef3a2b84f15fb,
    0xbc90a40e3da6f640, 0x3feef9728de5593a,
    0xbc68d6f438ad9334, 0x3feeff76f2fb5e47,
    0xbc91eee26b588a35, 0x3fef05b030a1064a,
    0x3c74ffd70a5fddcd, 0x3fef0c1e904bc1d2,
    0xbc91bdfbfa9298ac, 0x3fef12c25bd71e09,
    0x3c736eae30af0cb3, 0x3fef199bdd85529c,
    0x3c8ee3325c9ffd94, 0x3fef20ab5fffd07a,
    0x3c84e08fd10959ac, 0x3fef27f12e57d14b,
    0x3c63cdaf384e1a67, 0x3fef2f6d9406e7b5,
    0x3c676b2c6c921968, 0x3fef3720dcef9069,
    0xbc808a1883ccb5d2, 0x3fef3f0b555dc3fa,
    0xbc8fad5d3ffffa6f, 0x3fef472d4a07897c,
    0xbc900dae3875a949, 0x3fef4f87080d89f2,
    0x3c74a385a63d07a7, 0x3fef5818dcfba487,
    0xbc82919e2040220f, 0x3fef60e316c98398,
    0x3c8e5a50d5c192ac, 0x3fef69e603db3285,
    0x3c843a59ac016b4b, 0x3fef7321f301b460,
    0xbc82d52107b43e1f, 0x3fef7c97337b9b5f,
    0xbc892ab93b470dc9, 0x3fef864614f5a129,
    0x3c74b604603a88d3, 0x3fef902ee78b3ff6,
    0x3c83c5ec519d7271, 0x3fef9a51fbc74c83,
    0xbc8ff7128fd391f0, 0x3fefa4afa2a490da,
    0xbc8dae98e223747d, 0x3fefaf482d8e67f1,
    0x3c8ec3bc41aa2008, 0x3fefba1bee615a27,
    0x3c842b94c3a9eb32, 0x3fefc52b376bba97,
    0x3c8a64a931d185ee, 0x3fefd0765b6e4540,
    0xbc8e37bae43be3ed, 0x3fefdbfdad9cbe14,
    0x3c77893b4d91cd9d, 0x3fefe7c1819e90d8,
    0x3c5305c14160cc89, 0x3feff3c22b8f71f1,
];

/// glibc's `specialcase`: the scale `2^(k/N)` left the normal range (`|x| ≥ 512`, result near
/// overflow or subnormal).
#[cold]
fn special_case(tmp: f64, sbits: u64, ki: u64) -> f64 {
    if ki & 0x8000_0000 == 0 {
        // k > 0: the exponent of the scale might have overflowed by ≤ 460.
        let scale = f64::from_bits(sbits.wrapping_sub(1009 << 52));
        return f64::from_bits(0x7f00_0000_0000_0000) * scale.mul_add(tmp, scale); // 0x1p1009
    }
    // k < 0: round in the normal range first to avoid a double rounding into the subnormals.
    let scale = f64::from_bits(sbits.wrapping_add(1022 << 52));
    let st = scale * tmp;
    let mut y = scale + st;
    if y < 1.0 {
        let lo = (scale - y) + st;
        let hi = 1.0 + y;
        let lo = ((1.0 - hi) + y) + lo;
        y = (hi + lo) - 1.0;
        if y == 0.0 {
            y = 0.0; // no −0
        }
    }
    f64::MIN_POSITIVE * y // 0x1p-1022
}

/// The large-argument and non-finite cases of glibc's `exp` (`|x| ≥ 1024`, NaN).
#[cold]
fn out_of_range(x: f64, abstop: u32) -> f64 {
    debug_assert!(abstop >= TOP_1024);
    if x == f64::NEG_INFINITY {
        0.0
    } else if abstop >= 0x7ff {
        1.0 + x // +∞ or NaN
    } else if x.is_sign_negative() {
        0.0 // underflow
    } else {
        f64::INFINITY // overflow
    }
}

/// `exp(x)`, bit-identical to glibc's x86-64 `__exp_fma` (see the module docs), on any CPU.
///
/// Uses `f64::mul_add`, a hardware FMA when compiled for or inlined into code with the `fma`
/// target feature and an exact software FMA otherwise; the result is the same either way.
#[inline]
pub fn exp(x: f64) -> f64 {
    let abstop = ((x.to_bits() >> 52) & 0x7ff) as u32;
    let mut special = false;
    if abstop.wrapping_sub(TOP_TINY) >= TOP_512 - TOP_TINY {
        if abstop < TOP_TINY {
            return 1.0 + x; // |x| < 2⁻⁵⁴ (0 included)
        }
        if abstop >= TOP_1024 {
            return out_of_range(x, abstop);
        }
        special = true; // 512 ≤ |x| < 1024
    }
    let kd = x.mul_add(INV_LN2_N, SHIFT);
    let ki = kd.to_bits();
    let kd = kd - SHIFT;
    let r = kd.mul_add(NEG_LN2_HI_N, x);
    let r = kd.mul_add(NEG_LN2_LO_N, r);
    let idx = 2 * (ki % N) as usize;
    let top = ki << (52 - 7);
    let tail = f64::from_bits(TAB[idx]);
    let sbits = TAB[idx + 1].wrapping_add(top);
    let r2 = r * r;
    let tmp = (r2 * r2).mul_add(r.mul_add(C5, C4), r.mul_add(C3, C2).mul_add(r2, tail + r));
    if special {
        return special_case(tmp, sbits, ki);
    }
    let scale = f64::from_bits(sbits);
    scale.mul_add(tmp, scale)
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

/// The 4-lane AVX2 form of [`exp`]: same operations lane by lane, so the same bits.
#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2 {
    use std::arch::x86_64::*;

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
        // SAFETY: the caller guarantees AVX2 and FMA; the gathers read TAB at indices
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
            let tab = TAB.as_ptr() as *const f64;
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
