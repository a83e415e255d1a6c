//! Bit-exact ports of the glibc `libm` functions the models rely on, as glibc 2.28+ computes
//! them on x86-64 CPUs with FMA (the `__exp_fma` / `__pow_fma` / `__sincos_fma` variants its
//! ifunc selects there; read from the disassembly of glibc 2.36's `libm.so.6`):
//!
//! - [`exp`]: the RBF layers' `exp` (the learning controller vectorises it, see
//!   `learning_controller::exp`);
//! - [`pow2`]: `pow(x, 2.0)`, what Python's `x**2` is, which [`square_as_pow`] needs in the few
//!   percent of cases where `x·x` may round differently;
//! - [`sin_cos`] (and [`sin_cos_wide`], [`sin_cos_call`]): `sin` and `cos` for the helicopter's
//!   pitch angle and the reference's phase;
//! - [`tanh`] (with a private `expm1`): the actor's critic gate.
//!
//! `exp` and `pow` are Szabolcs Nagy's table-driven kernels from ARM's optimized-routines
//! (`math/exp.c`, `math/pow.c`, `exp_data.c`, `pow_log_data.c`; MIT / Apache-2.0 WITH
//! LLVM-exception), `sin`/`cos` the IBM Accurate Mathematical Library's (`s_sin.c`,
//! `s_sincos.c`), `tanh`/`expm1` fdlibm's (`s_tanh.c`, `s_expm1.c`), with glibc's tables and its compiler's FMA contractions. Every FMA here is
//! `f64::mul_add`: a hardware FMA when compiled for it and an exact software one otherwise, the
//! same result, so these return glibc's bits on every CPU (glibc itself would use its non-FMA
//! variants on a CPU without FMA, which can differ by an ulp). Tested against the platform's
//! `f64::exp`, `f64::powf`, `f64::sin`, `f64::cos`, `f64::tanh` and `f64::exp_m1` bit for bit
//! on x86-64 glibc with FMA.
//!
//! [`square_as_pow`]: crate::helicopter::square_as_pow

/// `N/ln2` with `N = 128` (glibc `__exp_data.invln2N`).
pub const INV_LN2_N: f64 = f64::from_bits(0x4067_1547_652b_82fe);
/// `−ln2/N`, high part (trailing zeros so `kd·NEG_LN2_HI_N` is exact).
pub const NEG_LN2_HI_N: f64 = f64::from_bits(0xbf76_2e42_fefa_0000);
/// `−ln2/N`, low part.
pub const NEG_LN2_LO_N: f64 = f64::from_bits(0xbd0c_f79a_bc9e_3b3a);
/// `0x1.8p52`: adding it rounds to an integer held in the low mantissa bits.
pub const SHIFT: f64 = f64::from_bits(0x4338_0000_0000_0000);
/// Polynomial coefficient `C2` of `exp` (glibc `__exp_data.poly`).
pub const C2: f64 = f64::from_bits(0x3fdf_ffff_ffff_fdbd);
/// `exp` polynomial coefficient `C3`.
pub const C3: f64 = f64::from_bits(0x3fc5_5555_5555_543c);
/// `exp` polynomial coefficient `C4`.
pub const C4: f64 = f64::from_bits(0x3fa5_5555_cf17_2b91);
/// `exp` polynomial coefficient `C5`.
pub const C5: f64 = f64::from_bits(0x3f81_1111_67a4_d017);
/// Table size `N`.
pub const N: u64 = 128;
/// Exponent field of `2⁻⁵⁴`: below it `exp(x)` is `1 + x`.
const TOP_TINY: u32 = 0x3c9;
/// Exponent field of `512`: from it on the scale may leave the normal range.
const TOP_512: u32 = 0x408;
/// Exponent field of `1024`: from it on the result is 0 or ∞.
const TOP_1024: u32 = 0x409;

/// `2^(k/N) ≈ H[k]·(1 + T[k])`: `TAB[2k] = bits(T[k])`, `TAB[2k+1] = bits(H[k]) − (k << 52)/N`
/// (glibc `__exp_data.tab`, optimized-routines `exp_data.c`, `N = 128`).
#[rustfmt::skip]
pub static EXP_TAB: [u64; 2 * N as usize] = [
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
    let tail = f64::from_bits(EXP_TAB[idx]);
    let sbits = EXP_TAB[idx + 1].wrapping_add(top);
    let r2 = r * r;
    let tmp = (r2 * r2).mul_add(r.mul_add(C5, C4), r.mul_add(C3, C2).mul_add(r2, tail + r));
    if special {
        return special_case(tmp, sbits, ki);
    }
    let scale = f64::from_bits(sbits);
    scale.mul_add(tmp, scale)
}

/// `ln2` high part (glibc `__pow_log_data.ln2hi`).
const POW_LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fefa_3800);
/// `ln2` low part.
const POW_LN2_LO: f64 = f64::from_bits(0x3d2e_f357_93c7_6730);
/// `log1p` polynomial `A[0..7]` of `pow`'s `log_inline` (scaled as glibc stores them).
const POW_A: [f64; 7] = [
    f64::from_bits(0xbfe0_0000_0000_0000),
    f64::from_bits(0xbfe5_5555_5555_5560),
    f64::from_bits(0x3fe0_0000_0000_0006),
    f64::from_bits(0x3fe9_9999_9959_554e),
    f64::from_bits(0xbfe5_5555_5529_a47a),
    f64::from_bits(0xbff2_495b_9b48_45e9),
    f64::from_bits(0x3ff0_002b_8b26_3fc3),
];
/// `pow`'s `log_inline` splits `[OFF, 2·OFF)` into 128 subintervals.
const POW_OFF: u64 = 0x3fe6_9555_0000_0000;

/// `(1/c, log c, log c tail)` per subinterval (glibc `__pow_log_data.tab`, without its pad).
#[rustfmt::skip]
static POW_LOG_TAB: [(u64, u64, u64); 128] = [
    (0x3ff6a00000000000, 0xbfd62c82f2b9c800, 0x3cfab42428375680),
    (0x3ff6800000000000, 0xbfd5d1bdbf580800, 0xbd1ca508d8e0f720),
    (0x3ff6600000000000, 0xbfd5767717455800, 0xbd2362a4d5b6506d),
    (0x3ff6400000000000, 0xbfd51aad872df800, 0xbce684e49eb067d5),
    (0x3ff6200000000000, 0xbfd4be5f95777800, 0xbd041b6993293ee0),
    (0x3ff6000000000000, 0xbfd4618bc21c6000, 0x3d13d82f484c84cc),
    (0x3ff5e00000000000, 0xbfd404308686a800, 0x3cdc42f3ed820b3a),
    (0x3ff5c00000000000, 0xbfd3a64c55694800, 0x3d20b1c686519460),
    (0x3ff5a00000000000, 0xbfd347dd9a988000, 0x3d25594dd4c58092),
    (0x3ff5800000000000, 0xbfd2e8e2bae12000, 0x3d267b1e99b72bd8),
    (0x3ff5600000000000, 0xbfd2895a13de8800, 0x3d15ca14b6cfb03f),
    (0x3ff5600000000000, 0xbfd2895a13de8800, 0x3d15ca14b6cfb03f),
    (0x3ff5400000000000, 0xbfd22941fbcf7800, 0xbd165a242853da76),
    (0x3ff5200000000000, 0xbfd1c898c1699800, 0xbd1fafbc68e75404),
    (0x3ff5000000000000, 0xbfd1675cababa800, 0x3d1f1fc63382a8f0),
    (0x3ff4e00000000000, 0xbfd1058bf9ae4800, 0xbd26a8c4fd055a66),
    (0x3ff4c00000000000, 0xbfd0a324e2739000, 0xbd0c6bee7ef4030e),
    (0x3ff4a00000000000, 0xbfd0402594b4d000, 0xbcf036b89ef42d7f),
    (0x3ff4a00000000000, 0xbfd0402594b4d000, 0xbcf036b89ef42d7f),
    (0x3ff4800000000000, 0xbfcfb9186d5e4000, 0x3d0d572aab993c87),
    (0x3ff4600000000000, 0xbfcef0adcbdc6000, 0x3d2b26b79c86af24),
    (0x3ff4400000000000, 0xbfce27076e2af000, 0xbd172f4f543fff10),
    (0x3ff4200000000000, 0xbfcd5c216b4fc000, 0x3d21ba91bbca681b),
    (0x3ff4000000000000, 0xbfcc8ff7c79aa000, 0x3d27794f689f8434),
    (0x3ff4000000000000, 0xbfcc8ff7c79aa000, 0x3d27794f689f8434),
    (0x3ff3e00000000000, 0xbfcbc286742d9000, 0x3d194eb0318bb78f),
    (0x3ff3c00000000000, 0xbfcaf3c94e80c000, 0x3cba4e633fcd9066),
    (0x3ff3a00000000000, 0xbfca23bc1fe2b000, 0xbd258c64dc46c1ea),
    (0x3ff3a00000000000, 0xbfca23bc1fe2b000, 0xbd258c64dc46c1ea),
    (0x3ff3800000000000, 0xbfc9525a9cf45000, 0xbd2ad1d904c1d4e3),
    (0x3ff3600000000000, 0xbfc87fa06520d000, 0x3d2bbdbf7fdbfa09),
    (0x3ff3400000000000, 0xbfc7ab890210e000, 0x3d2bdb9072534a58),
    (0x3ff3400000000000, 0xbfc7ab890210e000, 0x3d2bdb9072534a58),
    (0x3ff3200000000000, 0xbfc6d60fe719d000, 0xbd10e46aa3b2e266),
    (0x3ff3000000000000, 0xbfc5ff3070a79000, 0xbd1e9e439f105039),
    (0x3ff3000000000000, 0xbfc5ff3070a79000, 0xbd1e9e439f105039),
    (0x3ff2e00000000000, 0xbfc526e5e3a1b000, 0xbd20de8b90075b8f),
    (0x3ff2c00000000000, 0xbfc44d2b6ccb8000, 0x3d170cc16135783c),
    (0x3ff2c00000000000, 0xbfc44d2b6ccb8000, 0x3d170cc16135783c),
    (0x3ff2a00000000000, 0xbfc371fc201e9000, 0x3cf178864d27543a),
    (0x3ff2800000000000, 0xbfc29552f81ff000, 0xbd248d301771c408),
    (0x3ff2600000000000, 0xbfc1b72ad52f6000, 0xbd2e80a41811a396),
    (0x3ff2600000000000, 0xbfc1b72ad52f6000, 0xbd2e80a41811a396),
    (0x3ff2400000000000, 0xbfc0d77e7cd09000, 0x3d0a699688e85bf4),
    (0x3ff2400000000000, 0xbfc0d77e7cd09000, 0x3d0a699688e85bf4),
    (0x3ff2200000000000, 0xbfbfec9131dbe000, 0xbd2575545ca333f2),
    (0x3ff2000000000000, 0xbfbe27076e2b0000, 0x3d2a342c2af0003c),
    (0x3ff2000000000000, 0xbfbe27076e2b0000, 0x3d2a342c2af0003c),
    (0x3ff1e00000000000, 0xbfbc5e548f5bc000, 0xbd1d0c57585fbe06),
    (0x3ff1c00000000000, 0xbfba926d3a4ae000, 0x3d253935e85baac8),
    (0x3ff1c00000000000, 0xbfba926d3a4ae000, 0x3d253935e85baac8),
    (0x3ff1a00000000000, 0xbfb8c345d631a000, 0x3d137c294d2f5668),
    (0x3ff1a00000000000, 0xbfb8c345d631a000, 0x3d137c294d2f5668),
    (0x3ff1800000000000, 0xbfb6f0d28ae56000, 0xbd269737c93373da),
    (0x3ff1600000000000, 0xbfb51b073f062000, 0x3d1f025b61c65e57),
    (0x3ff1600000000000, 0xbfb51b073f062000, 0x3d1f025b61c65e57),
    (0x3ff1400000000000, 0xbfb341d7961be000, 0x3d2c5edaccf913df),
    (0x3ff1400000000000, 0xbfb341d7961be000, 0x3d2c5edaccf913df),
    (0x3ff1200000000000, 0xbfb16536eea38000, 0x3d147c5e768fa309),
    (0x3ff1000000000000, 0xbfaf0a30c0118000, 0x3d2d599e83368e91),
    (0x3ff1000000000000, 0xbfaf0a30c0118000, 0x3d2d599e83368e91),
    (0x3ff0e00000000000, 0xbfab42dd71198000, 0x3d1c827ae5d6704c),
    (0x3ff0e00000000000, 0xbfab42dd71198000, 0x3d1c827ae5d6704c),
    (0x3ff0c00000000000, 0xbfa77458f632c000, 0xbd2cfc4634f2a1ee),
    (0x3ff0c00000000000, 0xbfa77458f632c000, 0xbd2cfc4634f2a1ee),
    (0x3ff0a00000000000, 0xbfa39e87b9fec000, 0x3cf502b7f526feaa),
    (0x3ff0a00000000000, 0xbfa39e87b9fec000, 0x3cf502b7f526feaa),
    (0x3ff0800000000000, 0xbf9f829b0e780000, 0xbd2980267c7e09e4),
    (0x3ff0800000000000, 0xbf9f829b0e780000, 0xbd2980267c7e09e4),
    (0x3ff0600000000000, 0xbf97b91b07d58000, 0xbd288d5493faa639),
    (0x3ff0400000000000, 0xbf8fc0a8b0fc0000, 0xbcdf1e7cf6d3a69c),
    (0x3ff0400000000000, 0xbf8fc0a8b0fc0000, 0xbcdf1e7cf6d3a69c),
    (0x3ff0200000000000, 0xbf7fe02a6b100000, 0xbd19e23f0dda40e4),
    (0x3ff0200000000000, 0xbf7fe02a6b100000, 0xbd19e23f0dda40e4),
    (0x3ff0000000000000, 0x0000000000000000, 0x0000000000000000),
    (0x3ff0000000000000, 0x0000000000000000, 0x0000000000000000),
    (0x3fefc00000000000, 0x3f80101575890000, 0xbd10c76b999d2be8),
    (0x3fef800000000000, 0x3f90205658938000, 0xbd23dc5b06e2f7d2),
    (0x3fef400000000000, 0x3f98492528c90000, 0xbd2aa0ba325a0c34),
    (0x3fef000000000000, 0x3fa0415d89e74000, 0x3d0111c05cf1d753),
    (0x3feec00000000000, 0x3fa466aed42e0000, 0xbd2c167375bdfd28),
    (0x3fee800000000000, 0x3fa894aa149fc000, 0xbd197995d05a267d),
    (0x3fee400000000000, 0x3faccb73cdddc000, 0xbd1a68f247d82807),
    (0x3fee200000000000, 0x3faeea31c006c000, 0xbd0e113e4fc93b7b),
    (0x3fede00000000000, 0x3fb1973bd1466000, 0xbd25325d560d9e9b),
    (0x3feda00000000000, 0x3fb3bdf5a7d1e000, 0x3d2cc85ea5db4ed7),
    (0x3fed600000000000, 0x3fb5e95a4d97a000, 0xbd2c69063c5d1d1e),
    (0x3fed400000000000, 0x3fb700d30aeac000, 0x3cec1e8da99ded32),
    (0x3fed000000000000, 0x3fb9335e5d594000, 0x3d23115c3abd47da),
    (0x3fecc00000000000, 0x3fbb6ac88dad6000, 0xbd1390802bf768e5),
    (0x3feca00000000000, 0x3fbc885801bc4000, 0x3d2646d1c65aacd3),
    (0x3fec600000000000, 0x3fbec739830a2000, 0xbd2dc068afe645e0),
    (0x3fec400000000000, 0x3fbfe89139dbe000, 0xbd2534d64fa10afd),
    (0x3fec000000000000, 0x3fc1178e8227e000, 0x3d21ef78ce2d07f2),
    (0x3febe00000000000, 0x3fc1aa2b7e23f000, 0x3d2ca78e44389934),
    (0x3feba00000000000, 0x3fc2d1610c868000, 0x3d039d6ccb81b4a1),
    (0x3feb800000000000, 0x3fc365fcb0159000, 0x3cc62fa8234b7289),
    (0x3feb400000000000, 0x3fc4913d8333b000, 0x3d25837954fdb678),
    (0x3feb200000000000, 0x3fc527e5e4a1b000, 0x3d2633e8e5697dc7),
    (0x3feae00000000000, 0x3fc6574ebe8c1000, 0x3d19cf8b2c3c2e78),
    (0x3feac00000000000, 0x3fc6f0128b757000, 0xbd25118de59c21e1),
    (0x3feaa00000000000, 0x3fc7898d85445000, 0xbd1c661070914305),
    (0x3fea600000000000, 0x3fc8beafeb390000, 0xbd073d54aae92cd1),
    (0x3fea400000000000, 0x3fc95a5adcf70000, 0x3d07f22858a0ff6f),
    (0x3fea000000000000, 0x3fca93ed3c8ae000, 0xbd28724350562169),
    (0x3fe9e00000000000, 0x3fcb31d8575bd000, 0xbd0c358d4eace1aa),
    (0x3fe9c00000000000, 0x3fcbd087383be000, 0xbd2d4bc4595412b6),
    (0x3fe9a00000000000, 0x3fcc6ffbc6f01000, 0xbcf1ec72c5962bd2),
    (0x3fe9600000000000, 0x3fcdb13db0d49000, 0xbd2aff2af715b035),
    (0x3fe9400000000000, 0x3fce530effe71000, 0x3cc212276041f430),
    (0x3fe9200000000000, 0x3fcef5ade4dd0000, 0xbcca211565bb8e11),
    (0x3fe9000000000000, 0x3fcf991c6cb3b000, 0x3d1bcbecca0cdf30),
    (0x3fe8c00000000000, 0x3fd07138604d5800, 0x3cf89cdb16ed4e91),
    (0x3fe8a00000000000, 0x3fd0c42d67616000, 0x3d27188b163ceae9),
    (0x3fe8800000000000, 0x3fd1178e8227e800, 0xbd2c210e63a5f01c),
    (0x3fe8600000000000, 0x3fd16b5ccbacf800, 0x3d2b9acdf7a51681),
    (0x3fe8400000000000, 0x3fd1bf99635a6800, 0x3d2ca6ed5147bdb7),
    (0x3fe8200000000000, 0x3fd214456d0eb800, 0x3d0a87deba46baea),
    (0x3fe7e00000000000, 0x3fd2bef07cdc9000, 0x3d2a9cfa4a5004f4),
    (0x3fe7c00000000000, 0x3fd314f1e1d36000, 0xbd28e27ad3213cb8),
    (0x3fe7a00000000000, 0x3fd36b6776be1000, 0x3d116ecdb0f177c8),
    (0x3fe7800000000000, 0x3fd3c25277333000, 0x3d183b54b606bd5c),
    (0x3fe7600000000000, 0x3fd419b423d5e800, 0x3d08e436ec90e09d),
    (0x3fe7400000000000, 0x3fd4718dc271c800, 0xbd2f27ce0967d675),
    (0x3fe7200000000000, 0x3fd4c9e09e173000, 0xbd2e20891b0ad8a4),
    (0x3fe7000000000000, 0x3fd522ae0738a000, 0x3d2ebe708164c759),
    (0x3fe6e00000000000, 0x3fd57bf753c8d000, 0x3d1fadedee5d40ef),
    (0x3fe6c00000000000, 0x3fd5d5bddf596000, 0xbd0a0b2a08a465dc),
];

/// glibc `pow`'s `log_inline`: `log(x)` as `hi + lo` for the bits `ix` of a positive normal `x`.
#[inline(always)]
fn log_inline(ix: u64) -> (f64, f64) {
    let tmp = ix.wrapping_sub(POW_OFF);
    let i = ((tmp >> (52 - 7)) % 128) as usize;
    let k = ((tmp as i64) >> 52) as i32;
    let iz = ix.wrapping_sub(tmp & (0xfff << 52));
    let z = f64::from_bits(iz);
    let kd = f64::from(k);
    let (invc, logc, logctail) = POW_LOG_TAB[i];
    let (invc, logc, logctail) = (
        f64::from_bits(invc),
        f64::from_bits(logc),
        f64::from_bits(logctail),
    );
    // log(x) = k·ln2 + log(c) + log1p(z/c − 1), r = z/c − 1 exact.
    let r = z.mul_add(invc, -1.0);
    let t1 = kd.mul_add(POW_LN2_HI, logc);
    let t2 = t1 + r;
    let lo1 = kd.mul_add(POW_LN2_LO, logctail);
    let lo2 = (t1 - t2) + r;
    let a = &POW_A;
    let ar = r * a[0];
    let ar2 = r * ar;
    let ar3 = r * ar2;
    let hi = t2 + ar2;
    let lo3 = ar.mul_add(r, -ar2);
    let lo4 = (t2 - hi) + ar2;
    let q = ar2.mul_add(
        ar2.mul_add(r.mul_add(a[6], a[5]), r.mul_add(a[4], a[3])),
        r.mul_add(a[2], a[1]),
    );
    let lo = ar3.mul_add(q, ((lo1 + lo2) + lo3) + lo4);
    let y = hi + lo;
    (y, (hi - y) + lo)
}

/// glibc `pow`'s `exp_inline(x, xtail, 0)` on its main path (`2⁻⁵⁴ ≤ |x| < 512`; `None`
/// outside it).
#[inline(always)]
fn exp_inline(x: f64, xtail: f64) -> Option<f64> {
    let abstop = ((x.to_bits() >> 52) & 0x7ff) as u32;
    if abstop.wrapping_sub(TOP_TINY) >= TOP_512 - TOP_TINY {
        return None;
    }
    let kd = x.mul_add(INV_LN2_N, SHIFT);
    let ki = kd.to_bits();
    let kd = kd - SHIFT;
    let r = kd.mul_add(NEG_LN2_HI_N, x);
    let r = kd.mul_add(NEG_LN2_LO_N, r) + xtail;
    let idx = 2 * (ki % N) as usize;
    let top = ki << (52 - 7);
    let tail = f64::from_bits(EXP_TAB[idx]);
    let scale = f64::from_bits(EXP_TAB[idx + 1].wrapping_add(top));
    let r2 = r * r;
    let tmp = (r2 * r2).mul_add(r.mul_add(C5, C4), r.mul_add(C3, C2).mul_add(r2, tail + r));
    Some(scale.mul_add(tmp, scale))
}

/// `pow(x, 2.0)`, bit-identical to glibc's x86-64 `__pow_fma` (see the module docs), on any
/// CPU: the port for normal `x` with `2⁻⁵⁴ ≤ |2·log|x|| < 512` (about `|x|` in
/// `[1.5e-111, 6.6e110]`), the platform's `powf` for the rest (zero, subnormal, huge, ±∞, NaN
/// and `|x|` within `2⁻⁵⁵` of 1), where glibc takes its special-case paths.
///
/// Out of line (it is the rare path of [`square_as_pow`](crate::helicopter::square_as_pow)),
/// compiled for FMA when the CPU has it.
#[inline(never)]
pub fn pow2(x: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if crate::integrator::has_fma() {
        // SAFETY: the CPU has FMA.
        return unsafe { pow2_fma(x) };
    }
    pow2_body(x)
}

/// [`pow2`] compiled for FMA.
///
/// # Safety
/// The CPU must support FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
unsafe fn pow2_fma(x: f64) -> f64 {
    pow2_body(x)
}

#[inline(always)]
fn pow2_body(x: f64) -> f64 {
    // y = 2 is an even integer: glibc computes pow(|x|, 2) for negative x (sign bias 0).
    let ix = x.to_bits() & !(1 << 63);
    let topx = (ix >> 52) as u32;
    if topx != 0 && topx < 0x7ff {
        let (hi, lo) = log_inline(ix);
        let ehi = 2.0 * hi;
        let elo = 2.0f64.mul_add(lo, 2.0f64.mul_add(hi, -ehi));
        if let Some(p) = exp_inline(ehi, elo) {
            return p;
        }
    }
    // `black_box` keeps LLVM from rewriting pow(x, 2.0) as x * x.
    x.powf(std::hint::black_box(2.0))
}

/// `0x1.8p45`: adding it to `|x| < 2` rounds to a multiple of `1/128` held in the low bits.
const SC_BIG: f64 = f64::from_bits(0x42c8_0000_0000_0000);
/// `sin` polynomial on the table's residual (IBM Accurate Mathematical Library `sn3`, `sn5`).
const SN3: f64 = f64::from_bits(0xbfc5_5555_5555_5515);
const SN5: f64 = f64::from_bits(0x3f81_1110_e829_872f);
/// `cos` polynomial on the table's residual (`cs2`, `cs4`, `cs6`).
const CS2: f64 = f64::from_bits(0x3fe0_0000_0000_0000);
const CS4: f64 = f64::from_bits(0xbfa5_5555_5555_5535);
const CS6: f64 = f64::from_bits(0x3f56_c16b_edd9_e239);
/// Taylor coefficients of `sin` for `|x| < 0.126` (`s1` … `s5`).
const S1: f64 = f64::from_bits(0xbfc5_5555_5555_5555);
const S2: f64 = f64::from_bits(0x3f81_1111_1111_0ece);
const S3: f64 = f64::from_bits(0xbf2a_01a0_19db_08b8);
const S4: f64 = f64::from_bits(0x3ec7_1de2_7b9a_7ed9);
const S5: f64 = f64::from_bits(0xbe5a_ddff_c2fc_df59);

/// `sin`, `sin` tail, `cos`, `cos` tail at `i/128`, `i = 0 … 109` (glibc `__sincostab`).
#[rustfmt::skip]
static SINCOS_TAB: [u64; 440] = [
    0x0000000000000000, 0x0000000000000000, 0x3ff0000000000000, 0x0000000000000000,
    0x3f7fffeaaaaeeeef, 0xbc1e45e2ec67b77c, 0x3fefffc000155552, 0x3c8f4a01a0196dae,
    0x3f8fffaaaaeeeed5, 0xbc02ab639a9f0777, 0x3fefff000155549f, 0x3c828a28a03a5ef3,
    0x3f97ff7001033255, 0x3bfefe2b51527336, 0x3feffdc006bff7e6, 0x3c8ae6dae86977bd,
    0x3f9ffeaaaeeee86f, 0xbc3cd406fb224ae2, 0x3feffc00155527d3, 0xbc83b54492d89b5b,
    0x3fa3feb2b12d45d5, 0x3c34ec54203d1c11, 0x3feff9c03414a7ba, 0x3c6991f4be6c59bf,
    0x3fa7fdc01032fba9, 0xbc4599bdf46e997a, 0x3feff7006bfdf99f, 0xbc78b3b560648d5f,
    0x3fabfc6d78586dac, 0x3c18e4fd03dbf236, 0x3feff3c0c8103a31, 0x3c74856dbddc0e66,
    0x3faffaaaeeed4edb, 0xbc42d16d32684b69, 0x3feff0015549f4d3, 0x3c8328387b99426f,
    0x3fb1fc343d808bef, 0xbc5f3d32e6f3be4f, 0x3fefebc222a8ef9f, 0x3c57934934f54c77,
    0x3fb3facb12d1755b, 0xbc5921915299468c, 0x3fefe7034129ef6f, 0xbc6cbf4337c96f97,
    0x3fb5f911fd10b737, 0xbc50184f02be9102, 0x3fefe1c4c3c873eb, 0xbc35a9c9057c4a02,
    0x3fb7f701032550e4, 0x3c3afc2d1800501a, 0x3fefdc06bf7e6b9b, 0x3c831902b535f8db,
    0x3fb9f4902d55d1f9, 0x3c52696d7eac1dc1, 0x3fefd5c94b43e000, 0xbc62e768cb4f92f9,
    0x3fbbf1b78568391d, 0x3c5e91841dea4cc8, 0x3fefcf0c800e99b1, 0x3c6ea3d786d186ac,
    0x3fbdee6f16c1cce6, 0xbc450f8e2fb71673, 0x3fefc7d078d1bc88, 0x3c8075d2447db685,
    0x3fbfeaaeee86ee36, 0xbc4afcb2bcc6f03b, 0x3fefc015527d5bd3, 0x3c8b68f35094efb8,
    0x3fc0f3378ddd71d1, 0x3c6d8468724f0f9e, 0x3fefb7db2bfe0695, 0x3c821dadf4f65ab1,
    0x3fc1f0d3d7afceaf, 0xbc66ef95099769a5, 0x3fefaf22263c4bd3, 0xbc552ace133a2769,
    0x3fc2ee285e4ab88f, 0xbc6e4d0f05dee058, 0x3fefa5ea641c36f2, 0x3c404da6ed17cc7c,
    0x3fc3eb312c5d66cb, 0x3c647d666b66cb91, 0x3fef9c340a7cc428, 0x3c8c5b6b063b7462,
    0x3fc4e7ea4dc5f27b, 0x3c5949db2ac072fc, 0x3fef91ff40374d01, 0xbc67d03f4d3a9e4c,
    0x3fc5e44fcfa126f3, 0xbc66f443063f89b6, 0x3fef874c2e1eecf6, 0xbc8c6514e1332b16,
    0x3fc6e05dc05a4d4c, 0xbbd32c5c8b81c940, 0x3fef7c1afeffde24, 0xbc78f55bc47540b1,
    0x3fc7dc102fbaf2b5, 0x3c45ab50e23c97c3, 0x3fef706bdf9ece1c, 0xbc8698c80c36dcb4,
    0x3fc8d7632efaa944, 0xbc620fa262cbb953, 0x3fef643efeb82acd, 0x3c76b00ac1fe28ac,
    0x3fc9d252d0cec312, 0x3c59c43d80b1137d, 0x3fef57948cff6797, 0x3c6e3a0d3e03b1d5,
    0x3fcaccdb297a0765, 0xbc59883b57d6cdeb, 0x3fef4a6cbd1e3a79, 0x3c813df0edaebb57,
    0x3fcbc6f84edc6199, 0x3c69c1a56a7b0cab, 0x3fef3cc7c3b3d16e, 0xbc621a3ad28a3494,
    0x3fccc0a6588289a3, 0xbc6868d09bc87c6b, 0x3fef2ea5d753ffed, 0x3c8cc4215f56d583,
    0x3fcdb9e15fb5a5d0, 0xbc632e20d6cc6fc2, 0x3fef20073086649f, 0x3c7b940416c1984b,
    0x3fceb2a57f8ae5a3, 0xbc60be06af572ceb, 0x3fef10ec09c5873b, 0x3c8d9072762c1283,
    0x3fcfaaeed4f31577, 0xbc615d88508e32b8, 0x3fef01549f7deea1, 0x3c8d3c1e99e5cafd,
    0x3fd0515cbf65155c, 0xbc79b8c29dfd8ec8, 0x3feef141300d2f26, 0xbc82aa1b08ded372,
    0x3fd0cd00cef36436, 0xbc79fb0a0c93e2b5, 0x3feee0b1fbc0f11c, 0xbc4bfd2380bbc3b1,
    0x3fd14861aa94ddeb, 0xbc6be881b5b615a4, 0x3feecfa744d5efa1, 0xbc556d0a4af541d0,
    0x3fd1c37d64c6b876, 0x3c746076fe0dcff5, 0x3feebe214f76efa8, 0xbc802f9f12ba543e,
    0x3fd23e52111aaf36, 0xbc74f080334eff18, 0x3feeac2061bbaf4f, 0x3c62c1d53e94658d,
    0x3fd2b8ddc43eb49f, 0x3c61553899f2d807, 0x3fee99a4c3a7cd83, 0xbc82264b1bc53ce8,
    0x3fd3331e94049f87, 0x3c7e0cb6b40c302c, 0x3fee86aebf29a9ed, 0x3c89397afdbb58a7,
    0x3fd3ad129769d3d8, 0x3c003d5504878398, 0x3fee733ea0193d40, 0xbc86428b3546ce13,
    0x3fd426b7e69ee697, 0xbc7f09c75705c59f, 0x3fee5f54b436e9d0, 0x3c87eb0fd02fc8bc,
    0x3fd4a00c9b0f3d20, 0x3c7823ba6bb08ead, 0x3fee4af14b2a449c, 0xbc868ca02e8a6833,
    0x3fd5190ecf68a77a, 0x3c7b357155eef0f3, 0x3fee3614b680d6a5, 0xbc727793aa015237,
    0x3fd591bc9fa2f597, 0x3c67c74bac3fe0cb, 0x3fee20bf49acd6c1, 0xbc5660aec7ef636c,
    0x3fd60a1429078775, 0x3c5b1fd80ba89133, 0x3fee0af15a03dbce, 0x3c5fe8e702771ae6,
    0x3fd682138a38d7f7, 0xbc7d889202444aad, 0x3fedf4ab3ebd875e, 0xbc8e2d8a7e6736c4,
    0x3fd6f9b8e33a0255, 0x3c742bc14ee9da0d, 0x3feddded50f228d6, 0xbc6e80c8d42ba2bf,
    0x3fd7710255764214, 0xbc66ead7314bb6ce, 0x3fedc6b7eb995912, 0x3c54b364776dcd35,
    0x3fd7e7ee03c86d4e, 0xbc7b63bcdabf5af2, 0x3fedaf0b6b888e83, 0x3c8a249e2b5e5cea,
    0x3fd85e7a12826949, 0x3c78a40e9b5face0, 0x3fed96e82f71a9dc, 0x3c8ff61bd5d2039d,
    0x3fd8d4a4a774992f, 0x3c744a02ea766326, 0x3fed7e4e97e17b4a, 0xbc63b770352bed94,
    0x3fd94a6be9f546c5, 0xbc769ce13e683f58, 0x3fed653f073e4040, 0xbc876236434bec37,
    0x3fd9bfce02e80510, 0x3c709e39a320b0a4, 0x3fed4bb9e1c619e0, 0x3c8f34bb77858f61,
    0x3fda34c91cc50cca, 0xbc5a310e3b50cecd, 0x3fed31bf8d8d7c06, 0x3c7e60dd3089cbdd,
    0x3fdaa95b63a09277, 0xbc66293eb13c0381, 0x3fed1750727d94f0, 0x3c80d52b1ec1a48e,
    0x3fdb1d8305321617, 0xbc7ae242cb99f519, 0x3fecfc6cfa52ad9f, 0x3c88b5b5508f2a0d,
    0x3fdb913e30dbac43, 0xbc7e38ad2f6c3ff1, 0x3fece115909a82e5, 0x3c81f139bb31109a,
    0x3fdc048b17b140a3, 0x3c619fe6757e9fa7, 0x3fecc54aa2b2972e, 0x3c64ee162ba83a98,
    0x3fdc7767ec7fd19e, 0xbc5eb14d1a3d5826, 0x3feca90c9fc67d0b, 0xbc646a81485e3462,
    0x3fdce9d2e3d4a51f, 0xbc62fc8a12dae298, 0x3fec8c5bf8ce1a84, 0x3c7ab3d1a1590123,
    0x3fdd5bca34047661, 0x3c728a44a75fc29c, 0x3fec6f39208be53b, 0xbc8741dbfbaadb42,
    0x3fddcd4c15329c9a, 0x3c70d4c6e171fd9a, 0x3fec51a48b8b175e, 0xbc61bbb43b9aa880,
    0x3fde3e56c1582a69, 0xbc50a4821099f88f, 0x3fec339eb01ddd81, 0xbc8caaf5ee82c5c0,
    0x3fdeaee8744b05f0, 0xbc5789b43c9b027d, 0x3fec1528065b7d50, 0xbc8892111312e828,
    0x3fdf1eff6bc4f97b, 0x3c717212f8a7525c, 0x3febf641081e7536, 0x3c8b7bd71628a9a1,
    0x3fdf8e99e76abc97, 0x3c59d950af2d00a3, 0x3febd6ea310294f5, 0x3c731bbcc88c109d,
    0x3fdffdb628d2f57a, 0x3c6f4a992e905b6a, 0x3febb723fe630f32, 0x3c772bd2452d0a39,
    0x3fe0362939c69955, 0xbc82d8cd78397b01, 0x3feb96eeef58840e, 0x3c545a3cc78fade0,
    0x3fe06d3686946e5b, 0x3c83f5ae4538ff1b, 0x3feb764b84b704c2, 0xbc8f5848c21b389b,
    0x3fe0a4021e9e1001, 0xbc86f643a13914f6, 0x3feb553a410c104e, 0x3c58ff7947027a16,
    0x3fe0da8b26b5672e, 0xbc8a58def0bee909, 0x3feb33bba89c8948, 0x3c8ea6a51d1f6ca9,
    0x3fe110d0c4b69c3b, 0x3c8d918998809981, 0x3feb11d04162a4c6, 0x3c71dd561efbc0c2,
    0x3fe146d21f8b7f82, 0x3c7bf9535e2739a8, 0x3feaef78930bd275, 0xbc7f836279746f94,
    0x3fe17c8e5f2eedb0, 0x3c635e57102e2488, 0x3feaccb526f69de5, 0x3c88fb6a8dd6b6cc,
    0x3fe1b204acb02fdd, 0xbc5f190c70cbb5ff, 0x3feaa98688308913, 0xbc0b83d607cd5070,
    0x3fe1e7343236574c, 0x3c722a3fa4f41d5a, 0x3fea85ed4373e02d, 0x3c69be06385ec792,
    0x3fe21c1c1b0394cf, 0x3c5e5b324b23aa31, 0x3fea61e9e72586af, 0x3c858330e2fd453f,
    0x3fe250bb93788bbb, 0x3c7ea3d02457bcce, 0x3fea3d7d0352bdcf, 0xbc868dbaeca19669,
    0x3fe28511c917a067, 0xbc801df1d9a16b70, 0x3fea18a729aee445, 0x3c395e25736c0358,
    0x3fe2b91dea88421e, 0xbc8fa371db216ab0, 0x3fe9f368ed912f85, 0xbc81d200c5791606,
    0x3fe2ecdf279a3082, 0x3c8d3557e0e7e37e, 0x3fe9cdc2e3f25e5c, 0x3c83f99112993f62,
    0x3fe32054b148bc4f, 0x3c8f6b42095a135b, 0x3fe9a7b5a36a6514, 0x3c8722cfcc9fa7a9,
    0x3fe3537db9be0367, 0x3c6b327e7af040f0, 0x3fe98141c42e1310, 0x3c8d1ff80488f08d,
    0x3fe386597456282b, 0xbc710fada93b07a8, 0x3fe95a67e00cb1fd, 0xbc80befda21f862d,
    0x3fe3b8e715a2840a, 0xbc797653a7d2f07b, 0x3fe93328926d9e92, 0xbc8bb77003600cda,
    0x3fe3eb25d36cd53a, 0xbc5be570e1570fc0, 0x3fe90b84784ddaf7, 0xbc70feb10ab93b87,
    0x3fe41d14e4ba6790, 0x3c84608fd287ecf5, 0x3fe8e37c303d9ad1, 0xbc6463a4b53d4bf8,
    0x3fe44eb381cf386b, 0xbc83ed6c1e6a5505, 0x3fe8bb105a5dc900, 0x3c8863e03e9474c1,
    0x3fe48000e431159f, 0xbc8b194a7463ed10, 0x3fe89241985d871f, 0x3c8c48d9c413ed84,
    0x3fe4b0fc46aab761, 0x3c20da05738cc59a, 0x3fe869108d77a6c6, 0x3c7338ffe2bfe9dd,
    0x3fe4e1a4e54ed51b, 0xbc8a492f89b7c76a, 0x3fe83f7dde701ca0, 0xbc4152cf609bc6e8,
    0x3fe511f9fd7b351c, 0xbc85c0e861c48831, 0x3fe8158a31916d5d, 0xbc6de8b90b8228de,
    0x3fe541facddbb724, 0x3c7232c28520d391, 0x3fe7eb362eaa1488, 0x3c5a1d65a4a5959f,
    0x3fe571a6966d59b3, 0x3c5c843b4d0fb198, 0x3fe7c0827f09e54f, 0xbc6c73d6d72aee68,
    0x3fe5a0fc98813a12, 0xbc8d82e2b7d4227b, 0x3fe7956fcd7f6543, 0xbc8ab276e9d45ae4,
    0x3fe5cffc16bf8f0d, 0x3c896cb370eb578a, 0x3fe769fec655211f, 0xbc6827d5cf8c68c5,
    0x3fe5fea4552a9e57, 0x3c80b6cef7ee20b7, 0x3fe73e30174efba1, 0xbc65d3ae3d94ad5f,
    0x3fe62cf49921ac79, 0xbc8edd9855b6241a, 0x3fe712046fa77678, 0x3c8425b0a5029c81,
    0x3fe65aec2963e755, 0x3c8126f96b71053c, 0x3fe6e57c800cf55e, 0x3c860286dedbd0a6,
    0x3fe6888a4e134b2f, 0xbc86b7d37644d5e6, 0x3fe6b898fa9efb5d, 0x3c715ac786ccf4b2,
    0x3fe6b5ce50b7821a, 0xbc65d5158f702e0f, 0x3fe68b5a92eb6253, 0xbc89a91ad985f89c,
    0x3fe6e2b77c40bde1, 0xbc70e729857fad53, 0x3fe65dc1fdeb8cba, 0xbc597c1b47337c77,
    0x3fe70f451d0a8c40, 0x3c697ede3885770d, 0x3fe62fcff20191c7, 0x3c6d9143895756ef,
    0x3fe73b7680dea578, 0xbc72248306dc12a2, 0x3fe6018526f563df, 0x3c846ca5e0e432d0,
    0x3fe7674af6f7b524, 0x3c7e9d3f94ac84a8, 0x3fe5d2e255f1f17a, 0x3c80314104c8892b,
    0x3fe792c1d0041d52, 0xbc8abf05eeb354eb, 0x3fe5a3e839824077, 0x3c8428aa2759be62,
    0x3fe7bdda5e28b3c2, 0x3c4ad1197ccd0393, 0x3fe574978d8e83f2, 0x3c8f4714af282d23,
    0x3fe7e893f5037959, 0x3c80eefbaa650c4c, 0x3fe544f10f592ca5, 0xbc8e7ae8e6c7a62f,
    0x3fe812ede9ae4ba4, 0xbc87830adf402dda, 0x3fe514f57d7bf3da, 0x3c747a108073c259,
];

/// `π/2` high part (IBM `hp0`).
const HP0: f64 = f64::from_bits(0x3ff9_21fb_5444_2d18);
/// `π/2 − HP0` (IBM `hp1`).
const HP1: f64 = f64::from_bits(0x3c91_a626_3314_5c07);
/// `2/π` (IBM `hpinv`).
const HPINV: f64 = f64::from_bits(0x3fe4_5f30_6dc9_c883);
/// `0x1.8p52`: adding it rounds to an integer held in the low mantissa bits (IBM `toint`).
const TOINT: f64 = f64::from_bits(0x4338_0000_0000_0000);
/// `π/2` split into `MP1 + MP2 + PP3 + PP4` (IBM `mp1`, `mp2`, `pp3`, `pp4`), the first three
/// with trailing zeros so `xn·MPi` is exact for the `|xn| < 2^26` of `reduce_sincos`.
const MP1: f64 = f64::from_bits(0x3ff9_21fb_5800_0000);
const MP2: f64 = f64::from_bits(0xbe4d_de97_3c00_0000);
const PP3: f64 = f64::from_bits(0xbc8c_b3b3_9800_0000);
const PP4: f64 = f64::from_bits(0xbacd_747f_23e3_2ed7);

/// High word of `|x|` from which glibc leaves `do_sin(x, 0)`/`do_cos(x, 0)` (0.85546875).
const K_SMALL_END: u32 = 0x3feb_6000;
/// High word of `|x|` from which glibc leaves the reduction around `π/2` (about 2.426265).
const K_MIDDLE_END: u32 = 0x4003_68fd;
/// High word of `|x|` from which glibc takes `__branred` (about 105414350).
const K_REDUCE_END: u32 = 0x4199_21fb;

/// The table node nearest `|a|` (`|a| < 0.85546875`): `(|a| − node, sn, ssn, cs, ccs)`.
#[inline(always)]
fn sincos_node(aa: f64) -> (f64, [f64; 4]) {
    let u = SC_BIG + aa;
    let i = ((u.to_bits() as u32) << 2) as usize;
    // The low bits of u are round(|a|·128) ≤ 109 for every caller (|a| < 109.5/128: see
    // `sin_cos_wide`), so i + 4 ≤ 440.
    debug_assert!(i + 4 <= SINCOS_TAB.len(), "|a| = {aa:e}");
    // SAFETY: in bounds, as just argued (saves the bounds check on every evaluation).
    let t = unsafe { SINCOS_TAB.get_unchecked(i..i + 4) };
    (
        aa - (u - SC_BIG),
        [
            f64::from_bits(t[0]),
            f64::from_bits(t[1]),
            f64::from_bits(t[2]),
            f64::from_bits(t[3]),
        ],
    )
}

/// glibc's `do_sin(a, da)`: `sin(a + da)` for `|a| < 0.85546875` with a tail `da`, with GCC's
/// FMA contractions (as in `__sincos_fma` of glibc 2.36). `xs` and `t` are
/// [`sincos_node`]`(|a|)`, shared with [`do_cos`].
#[inline(always)]
fn do_sin(a: f64, da: f64, xs: f64, t: [f64; 4]) -> f64 {
    if a.abs() < 0.126 {
        // TAYLOR_SIN(a², a, da)
        let xx = a * a;
        let p = xx.mul_add(xx.mul_add(xx.mul_add(xx.mul_add(S5, S4), S3), S2), S1);
        return a + xx.mul_add(p.mul_add(a, -(0.5 * da)), da);
    }
    let [sn, ssn, cs, ccs] = t;
    let dx = if a > 0.0 { da } else { -da };
    let xx = xs * xs;
    let s = (xx * xs).mul_add(xx.mul_add(SN5, SN3), dx) + xs;
    let c = dx.mul_add(xs, xx * xx.mul_add(xx.mul_add(CS6, CS4), CS2));
    let cor = s.mul_add(cs, (-c).mul_add(sn, s.mul_add(ccs, ssn)));
    (sn + cor).copysign(a)
}

/// glibc's `do_cos(a, da)`: `cos(a + da)`, as [`do_sin`].
#[inline(always)]
fn do_cos(a: f64, da: f64, xs: f64, t: [f64; 4]) -> f64 {
    let [sn, ssn, cs, ccs] = t;
    let xc = xs + if a < 0.0 { -da } else { da };
    let xx = xc * xc;
    let s = (xc * xx).mul_add(xx.mul_add(SN5, SN3), xc);
    let c = xx * xx.mul_add(xx.mul_add(CS6, CS4), CS2);
    let cor = (-s).mul_add(sn, (-c).mul_add(cs, (-ssn).mul_add(s, ccs)));
    cor + cs
}

/// glibc's `reduce_sincos`: `x = n·π/2 + (a + da)` for `|x| < 105414350`, as `(a, da, n mod 4)`.
#[inline(always)]
fn reduce_sincos(x: f64) -> (f64, f64, u64) {
    let t = x.mul_add(HPINV, TOINT);
    let xn = t - TOINT;
    let n = t.to_bits() & 3;
    let y = (-xn).mul_add(MP2, (-xn).mul_add(MP1, x));
    // t1 = xn·pp3; t2 = y − t1; db = (y − t2) − t1, each `− xn·c` contracted into an FMA.
    let t2 = (-xn).mul_add(PP3, y);
    let db = (-xn).mul_add(PP3, y - t2);
    let b = (-xn).mul_add(PP4, t2);
    (b, db + (-xn).mul_add(PP4, t2 - b), n)
}

/// [`sin_cos`] outside `2^-27 ≤ |x| < 0.85546875` (out of line, so the pitch-range fast path
/// stays small).
#[cold]
#[inline(never)]
fn sin_cos_outside(x: f64) -> (f64, f64) {
    sin_cos_call(x)
}

/// [`sin_cos_wide`] as a call, compiled for FMA when the CPU has it: the same bits, for callers
/// that are not compiled for FMA themselves (where the inlined kernels would go through a
/// software FMA). A leaf function, so the call costs little more than the FMA check.
#[inline(never)]
pub fn sin_cos_call(x: f64) -> (f64, f64) {
    #[cfg(target_arch = "x86_64")]
    if crate::integrator::has_fma() {
        // SAFETY: the CPU has FMA.
        return unsafe { sin_cos_wide_fma(x) };
    }
    sin_cos_wide(x)
}

/// [`sin_cos_wide`] compiled for FMA.
///
/// # Safety
/// The CPU must support FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "fma")]
unsafe fn sin_cos_wide_fma(x: f64) -> (f64, f64) {
    sin_cos_wide(x)
}

/// glibc's `__branred` range (`|x| ≥ 105414350`), ±∞ and NaN: the platform's `sin`/`cos`.
#[cold]
#[inline(never)]
fn sin_cos_platform(x: f64) -> (f64, f64) {
    (x.sin(), x.cos())
}

/// `(sin x, cos x)` for `2^-27 ≤ |x| < 0.85546875`: `do_sin(x, 0)`, `do_cos(x, 0)`.
#[inline(always)]
fn sin_cos_small(x: f64) -> (f64, f64) {
    let (xs, t) = sincos_node(x.abs());
    let [sn, ssn, cs, ccs] = t;
    let sin = if x.abs() < 0.126 {
        // TAYLOR_SIN(x², x, 0)
        let xx = x * x;
        let p = xx.mul_add(xx.mul_add(xx.mul_add(xx.mul_add(S5, S4), S3), S2), S1);
        let t1 = x.mul_add(p, -0.0);
        x + t1.mul_add(xx, 0.0)
    } else {
        // do_sin(x, 0) on |x|, then the sign of x. glibc adds a signed zero `dx` (+0 for
        // x > 0, −0 otherwise) in two places, `s = fma(xx·xs, p, dx) + xs` and
        // `c = fma(dx, xs, xx·q)`; both are left out here, which changes no bits: `dx` can only
        // decide the sign of an exact zero, and that zero is then added to `xs` (`s`: `xs` is
        // never −0, see below, so ±0 + xs is the same either way) or `dx·xs = ±0` is added to
        // `xx·q ≥ +0` (`c`: the sum is `xx·q`, +0 included).
        let xx = xs * xs;
        let s = (xx * xs) * xx.mul_add(SN5, SN3) + xs;
        let c = xx * xx.mul_add(xx.mul_add(CS6, CS4), CS2);
        let cor = s.mul_add(cs, (-c).mul_add(sn, s.mul_add(ccs, ssn)));
        (sn + cor).copysign(x)
    };
    // do_cos(x, 0). glibc's argument is `xs + dx` with a signed zero `dx`; `xs = |x| − n/128`
    // is a nonzero number or +0 (an exact difference of equal numbers rounds to +0), never −0,
    // so `xs + dx == xs` bit for bit.
    let xc = xs;
    let xx = xc * xc;
    let s = (xc * xx).mul_add(xx.mul_add(SN5, SN3), xc);
    let c = xx * xx.mul_add(xx.mul_add(CS6, CS4), CS2);
    let cor = (-s).mul_add(sn, (-c).mul_add(cs, (-ssn).mul_add(s, ccs)));
    (sin, cor + cs)
}

/// `(sin x, cos x)`, bit-identical to glibc's x86-64 `__sincos_fma` — and so to its `sin` and
/// `cos` (glibc's `sincos` runs the same code as the two; LLVM turns a `sin` and a `cos` of the
/// same argument into one `sincos` call anyway) — on any CPU.
///
/// The port covers `|x| < 105414350`, everything glibc computes without its multi-precision
/// `__branred` reduction, in the IBM Accurate Mathematical Library's three ranges:
/// - `|x| < 0.85546875` (the helicopter's pitch angles): `do_sin(x, 0)` and `do_cos(x, 0)`:
///   `|x|` split into the nearest multiple of 1/128 (table of sin, cos and their tails) and a
///   residual with short polynomials, the sine by a Taylor polynomial for `|x| < 0.126`;
/// - `|x| < 2.426265`: the same kernels on `π/2 − |x|` as a double-double `a + da`;
/// - `|x| < 105414350`: `x − n·π/2` with `π/2` in four parts (`reduce_sincos`), then the
///   kernels on the quadrant's `±a ± da`.
///
/// GCC's FMA contractions are read from the disassembly of glibc 2.36's `__sincos_fma`. Larger
/// arguments, ±∞ and NaN go to the platform's `sin`/`cos`.
///
/// Always inlined, so it compiles with the caller's FMA; only the first range is inlined, the
/// others are a call to [`sin_cos_call`]. [`sin_cos_wide`] inlines them all.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let k = ((x.to_bits() >> 32) as u32) & 0x7fff_ffff;
    // One unsigned range check for 2^-27 ≤ |x| < 0.85546875; the other cases out of line.
    if k.wrapping_sub(0x3e40_0000) >= K_SMALL_END - 0x3e40_0000 {
        return sin_cos_outside(x);
    }
    sin_cos_small(x)
}

/// [`sin_cos`] with every ported range inlined (only `|x| ≥ 105414350`, ±∞ and NaN call out):
/// the same bits, for callers whose arguments are mostly beyond the pitch range, such as a
/// reference's phase `Ωt`. Compiles with the caller's FMA (slowly, through a software FMA,
/// without one).
#[inline(always)]
pub fn sin_cos_wide(x: f64) -> (f64, f64) {
    let k = ((x.to_bits() >> 32) as u32) & 0x7fff_ffff;
    if k < K_SMALL_END {
        if k < 0x3e40_0000 {
            return (x, 1.0); // |x| < 2^-27 (±0 and subnormals included)
        }
        return sin_cos_small(x);
    }
    if k < K_MIDDLE_END {
        // sin x = ±cos(π/2 − |x|), cos x = sin(π/2 − |x|), with π/2 − |x| as a + da.
        // |a| ≤ 0x1.368fdp1 − π/2 < 0.85546 < 109.5/128, within the table.
        let y = HP0 - x.abs();
        let a = y + HP1;
        let da = (y - a) + HP1;
        let (xs, t) = sincos_node(a.abs());
        return (do_cos(a, da, xs, t).copysign(x), do_sin(a, da, xs, t));
    }
    if k < K_REDUCE_END {
        // |a| ≤ π/4 + |x|·2^-54 < 101.5/128.
        let (b, db, n) = reduce_sincos(x);
        // Quadrants 1 and 2 negate the argument, odd quadrants swap sine and cosine, and
        // quadrants 2 and 3 negate the cosine kernel's result (glibc's `__sincos`).
        let (a, da) = if n == 1 || n == 2 { (-b, -db) } else { (b, db) };
        let (xs, t) = sincos_node(a.abs());
        let s = do_sin(a, da, xs, t);
        let c = do_cos(a, da, xs, t);
        let c = if n & 2 != 0 { -c } else { c };
        return if n & 1 != 0 { (c, s) } else { (s, c) };
    }
    sin_cos_platform(x)
}

/// `ln2` high part, trailing zeros so `k·LN2_HI` is exact (fdlibm `ln2_hi`).
const EXPM1_LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
/// `ln2` low part (fdlibm `ln2_lo`).
const EXPM1_LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// `1/ln2` (fdlibm `invln2`).
const EXPM1_INV_LN2: f64 = f64::from_bits(0x3ff7_1547_652b_82fe);
/// `expm1` overflow threshold (fdlibm `o_threshold`, about 709.78).
const EXPM1_O_THRESHOLD: f64 = f64::from_bits(0x4086_2e42_fefa_39ef);
/// Scaled coefficients `Q1 … Q5` of fdlibm's rational `expm1` kernel.
const EXPM1_Q: [f64; 5] = [
    f64::from_bits(0xbfa1_1111_1111_10f4),
    f64::from_bits(0x3f5a_01a0_19fe_5585),
    f64::from_bits(0xbf14_ce19_9eaa_dbb7),
    f64::from_bits(0x3ed0_cfca_86e6_5239),
    f64::from_bits(0xbe8a_fdb7_6e09_c32d),
];

/// `y` with `k` added to its exponent field (fdlibm's `SET_HIGH_WORD(y, high + (k << 20))`,
/// wrapping like glibc's unsigned high word).
#[inline(always)]
fn add_to_exponent(y: f64, k: i32) -> f64 {
    let b = y.to_bits();
    let high = ((b >> 32) as u32).wrapping_add((k as u32) << 20);
    f64::from_bits((u64::from(high) << 32) | (b & 0xffff_ffff))
}

/// `expm1(x) = eˣ − 1`, bit-identical to glibc 2.36's x86-64 `__expm1_fma` (fdlibm's
/// `s_expm1.c`, with GCC's FMA contractions read from the disassembly), on any CPU.
#[inline(always)]
fn expm1(x: f64) -> f64 {
    let hw = (x.to_bits() >> 32) as u32;
    let negative = hw & 0x8000_0000 != 0;
    let hx = hw & 0x7fff_ffff;
    if hx >= 0x4043_687a {
        // |x| ≥ 56·ln2
        if hx >= 0x4086_2e42 {
            if hx >= 0x7ff0_0000 {
                if x.is_nan() {
                    return x + x;
                }
                return if negative { -1.0 } else { x }; // expm1(±∞) = −1, +∞
            }
            if x > EXPM1_O_THRESHOLD {
                return f64::INFINITY; // overflow (glibc: huge·huge)
            }
        }
        if negative {
            return -1.0; // glibc: tiny − 1
        }
    }
    expm1_reduced(x, hx, negative)
}

/// [`expm1`] below its huge-argument filter (`|x| < 56·ln2`, or `x` positive and at most the
/// overflow threshold); `hx` and `negative` are the high word of `|x|` and the sign of `x`.
#[inline(always)]
fn expm1_reduced(x: f64, hx: u32, negative: bool) -> f64 {
    // Argument reduction x = k·ln2 + (hi − lo), with the rounding error of hi − lo in c.
    let (x, c, k) = if hx > 0x3fd6_2e42 {
        // |x| > ln2/2
        let (hi, lo, k) = if hx < 0x3ff0_a2b2 {
            // |x| < 1.5·ln2
            if negative {
                (x + EXPM1_LN2_HI, -EXPM1_LN2_LO, -1)
            } else {
                (x - EXPM1_LN2_HI, EXPM1_LN2_LO, 1)
            }
        } else {
            // Not contracted: glibc rounds invln2·x, then adds ±0.5, then truncates.
            let k = (EXPM1_INV_LN2 * x + if negative { -0.5 } else { 0.5 }) as i32;
            let t = f64::from(k);
            ((-t).mul_add(EXPM1_LN2_HI, x), t * EXPM1_LN2_LO, k)
        };
        let r = hi - lo;
        (r, (hi - r) - lo, k)
    } else if hx < 0x3c90_0000 {
        return x; // |x| < 2^-54 (glibc: x − ((huge + x) − (huge + x)), which is x, ±0 kept)
    } else {
        (x, 0.0, 0)
    };
    let q = &EXPM1_Q;
    let hfx = 0.5 * x;
    let hxs = x * hfx;
    let r1 = hxs.mul_add(q[0], 1.0);
    let h2 = hxs * hxs;
    let r2 = hxs.mul_add(q[2], q[1]);
    let h4 = h2 * h2;
    let r3 = hxs.mul_add(q[4], q[3]);
    let r1 = h4.mul_add(r3, h2.mul_add(r2, r1));
    let t = (-r1).mul_add(hfx, 3.0);
    let e = hxs * ((r1 - t) / (-x).mul_add(t, 6.0));
    if k == 0 {
        return x - e.mul_add(x, -hxs); // c is 0
    }
    let e = (e - c).mul_add(x, -c) - hxs;
    match k {
        -1 => 0.5f64.mul_add(x - e, -0.5),
        1 if x < -0.25 => (e - (x + 0.5)) * -2.0,
        1 => (x - e).mul_add(2.0, 1.0),
        _ if !(-1..=56).contains(&k) => add_to_exponent(1.0 - (e - x), k) - 1.0,
        _ if k < 20 => {
            let t = f64::from_bits(u64::from(0x3ff0_0000_u32 - (0x20_0000 >> k)) << 32); // 1 − 2^-k
            add_to_exponent(t - (e - x), k)
        }
        _ => {
            let t = f64::from_bits(u64::from((0x3ff - k as u32) << 20) << 32); // 2^-k
            add_to_exponent((x - (e + t)) + 1.0, k)
        }
    }
}

/// `tanh(x)`, bit-identical to glibc 2.36's x86-64 `tanh` (fdlibm's `s_tanh.c`, compiled
/// without FMA, calling the `__expm1_fma` its ifunc selects, ported as a private `expm1`), on
/// any CPU.
///
/// Always inlined, so the `expm1` kernel compiles with the caller's FMA (a software FMA, the
/// same bits, slowly, without one).
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    let bits = x.to_bits();
    let jx = (bits >> 32) as u32;
    let ix = jx & 0x7fff_ffff;
    let positive = jx & 0x8000_0000 == 0;
    if ix >= 0x7ff0_0000 {
        // tanh(±∞) = ±1, tanh(NaN) = NaN, as glibc computes them.
        return if positive {
            1.0 / x + 1.0
        } else {
            1.0 / x - 1.0
        };
    }
    let ax = x.abs();
    // glibc's branches, the common 2^-55 ≤ |x| < 1 first in one unsigned range check.
    let z = if ix.wrapping_sub(0x3c80_0000) < 0x3ff0_0000 - 0x3c80_0000 {
        // −2|x| is in (−2, −2^-54]: below expm1's huge-argument filter.
        let y = -2.0 * ax;
        let t = expm1_reduced(y, (y.to_bits() >> 32) as u32 & 0x7fff_ffff, true);
        -t / (t + 2.0)
    } else if ix < 0x4036_0000 {
        // |x| < 22
        if bits << 1 == 0 {
            return x; // ±0
        }
        if ix < 0x3c80_0000 {
            return x * (1.0 + x); // |x| < 2^-55
        }
        // 1 ≤ |x| < 22
        let t = expm1(ax + ax);
        1.0 - 2.0 / (t + 2.0)
    } else {
        1.0 // |x| ≥ 22 (glibc: 1 − tiny)
    };
    if positive { z } else { -z }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn xorshift(s: &mut u64) -> u64 {
        *s ^= *s << 13;
        *s ^= *s >> 7;
        *s ^= *s << 17;
        *s
    }

    /// Whether `f64::exp`/`powf` are glibc's FMA variants here, so the ports must match them.
    fn platform_is_glibc_fma() -> bool {
        #[cfg(all(target_arch = "x86_64", target_os = "linux", target_env = "gnu"))]
        {
            std::arch::is_x86_feature_detected!("fma")
                && std::arch::is_x86_feature_detected!("avx2")
        }
        #[cfg(not(all(target_arch = "x86_64", target_os = "linux", target_env = "gnu")))]
        {
            false
        }
    }

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    #[test]
    fn exp_by_hand_and_special_cases() {
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-0.0), 1.0);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(1000.0), f64::INFINITY);
        assert_eq!(exp(-1000.0), 0.0);
        assert!((exp(1.0) - std::f64::consts::E).abs() <= 3.0 * f64::EPSILON);
        let tiny = exp(-740.0);
        assert!(tiny > 0.0 && tiny < f64::MIN_POSITIVE);
    }

    #[test]
    fn exp_matches_the_platform_exp() {
        let exact = platform_is_glibc_fma();
        let mut s = 0x2545_f491_4f6c_dd1d_u64;
        let check = |x: f64| {
            let (ours, libm) = (exp(x), x.exp());
            if exact {
                assert!(same(ours, libm), "exp({x:e}) = {ours:e}, libm {libm:e}");
            } else if libm.is_finite() && libm > 1e-300 {
                assert!(
                    (ours - libm).abs() <= 2.0 * f64::EPSILON * libm,
                    "exp({x:e})"
                );
            }
        };
        for x in [
            0.0,
            512.0,
            -512.0,
            709.78,
            -708.4,
            -745.13,
            -746.0,
            2e-17,
            f64::MAX,
        ] {
            check(x);
            check(-x);
        }
        for _ in 0..400_000 {
            let u = (xorshift(&mut s) >> 11) as f64 / (1u64 << 53) as f64;
            check(-60.0 * u);
            check(-750.0 * u);
            check(f64::from_bits(xorshift(&mut s)));
        }
    }

    #[test]
    fn pow2_by_hand_and_special_cases() {
        for x in [0.0, -0.0, 1.0, -1.0, 3.0, 0.5, 1e-200, 5e-324, f64::MAX] {
            assert_eq!(pow2(x), x * x, "{x:e}");
        }
        assert_eq!(pow2(f64::INFINITY), f64::INFINITY);
        assert_eq!(pow2(f64::NEG_INFINITY), f64::INFINITY);
        assert!(pow2(f64::NAN).is_nan());
        assert_eq!(pow2(-7.0), 49.0);
    }

    /// Bit for bit with glibc's `pow(x, 2.0)`: random bit patterns, every binade, and above all
    /// the near-midpoint squares for which `square_as_pow` calls it.
    #[test]
    fn pow2_matches_the_platform_pow() {
        let exact = platform_is_glibc_fma();
        let mut s = 0x9e37_79b9_7f4a_7c15_u64;
        let (mut near_midpoint, mut n) = (0usize, 0u32);
        while near_midpoint < 200_000 {
            let bits = xorshift(&mut s);
            let x = match n % 3 {
                0 => f64::from_bits(bits),
                1 => {
                    (1.0 + (bits >> 12) as f64 / (1u64 << 52) as f64)
                        * 2f64.powi((n % 80) as i32 - 40)
                }
                _ => 1.0 - (bits >> 11) as f64 / (1u64 << 53) as f64 * 0.01,
            };
            n += 1;
            let r = x * x;
            let residual = x.mul_add(x, -r);
            let ulp = f64::from_bits(r.to_bits().wrapping_add(1)) - r;
            near_midpoint += usize::from((0.5 * ulp - residual.abs()).abs() < 0.05 * ulp);
            let (ours, libm) = (pow2(x), x.powf(std::hint::black_box(2.0)));
            if exact {
                assert!(same(ours, libm), "pow({x:e}, 2) = {ours:e}, libm {libm:e}");
            } else if libm.is_finite() && libm > 1e-300 {
                assert!((ours - libm).abs() <= f64::EPSILON * libm, "pow({x:e}, 2)");
            }
        }
    }

    /// Bit for bit with glibc's `sin` and `cos` called separately (and with its `sincos`),
    /// over the ported range, its edges and beyond.
    #[test]
    fn sin_cos_matches_the_platform() {
        let exact = platform_is_glibc_fma();
        let mut s = 0x0bad_5eed_1234_5678_u64;
        let check = |x: f64| {
            let (ours_s, ours_c) = sin_cos(x);
            let (libm_s, libm_c) = (std::hint::black_box(x).sin(), std::hint::black_box(x).cos());
            if exact {
                assert!(
                    same(ours_s, libm_s),
                    "sin({x:e}) = {ours_s:e}, libm {libm_s:e}"
                );
                assert!(
                    same(ours_c, libm_c),
                    "cos({x:e}) = {ours_c:e}, libm {libm_c:e}"
                );
            } else {
                assert!((ours_s - libm_s).abs() <= 2.0 * f64::EPSILON, "sin({x:e})");
                assert!((ours_c - libm_c).abs() <= 2.0 * f64::EPSILON, "cos({x:e})");
            }
        };
        for x in [
            0.0,
            1e-300,
            5e-324,
            3.7e-9,
            7.45e-9,
            7.46e-9,
            0.125,
            0.126,
            0.12600000000000003,
            0.5,
            0.85546875,
            0.8554687499999999,
            1.0,
            2.5,
            100.0,
            f64::MAX,
        ] {
            check(x);
            check(-x);
        }
        check(f64::NAN);
        check(f64::INFINITY);
        // The table nodes n/128 themselves (residual xs = +0) and their neighbours.
        for n in 1..=109 {
            let node = f64::from(n) / 128.0;
            for x in [
                node,
                f64::from_bits(node.to_bits() - 1),
                f64::from_bits(node.to_bits() + 1),
            ] {
                check(x);
                check(-x);
            }
        }
        for _ in 0..1_000_000 {
            let u = (xorshift(&mut s) >> 11) as f64 / (1u64 << 53) as f64;
            check(1.8 * u - 0.9);
            check(0.26 * u - 0.13);
            check((u - 0.5) * 2f64.powi((xorshift(&mut s) % 40) as i32 - 38));
        }
    }

    /// glibc's own `sincos` (what LLVM calls for a `sin` and a `cos` of one argument).
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    fn libm_sincos(x: f64) -> (f64, f64) {
        unsafe extern "C" {
            fn sincos(x: f64, s: *mut f64, c: *mut f64);
        }
        let (mut s, mut c) = (0.0, 0.0);
        // SAFETY: glibc's `sincos` writes one double through each pointer, both valid.
        unsafe { sincos(x, &mut s, &mut c) };
        (s, c)
    }

    /// [`sin_cos_wide`] inlined into FMA code, as the reference uses it.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    fn sin_cos_wide_fma_inlined(x: f64) -> (f64, f64) {
        sin_cos_wide(x)
    }

    /// Checks [`sin_cos`] (its out-of-line ranges compiled for FMA), [`sin_cos_wide`] inlined
    /// into FMA code and, every `soft_every`-th call, [`sin_cos_wide`] without FMA (a software
    /// `fma`) against glibc's `sin`, `cos` and `sincos`: bit for bit on glibc with FMA, within
    /// 2 ulp-ish elsewhere.
    struct WideCheck {
        exact: bool,
        fma: bool,
        calls: u64,
        soft_every: u64,
    }

    impl WideCheck {
        fn new(soft_every: u64) -> Self {
            #[cfg(target_arch = "x86_64")]
            let fma = std::arch::is_x86_feature_detected!("fma");
            #[cfg(not(target_arch = "x86_64"))]
            let fma = false;
            Self {
                exact: platform_is_glibc_fma(),
                fma,
                calls: 0,
                soft_every,
            }
        }

        fn check(&mut self, x: f64) {
            let libm = (std::hint::black_box(x).sin(), std::hint::black_box(x).cos());
            let mut ours = vec![("sin_cos", sin_cos(x))];
            #[cfg(target_arch = "x86_64")]
            if self.fma {
                // SAFETY: the CPU has FMA.
                ours.push(("sin_cos_wide (FMA)", unsafe { sin_cos_wide_fma_inlined(x) }));
            }
            if self.calls.is_multiple_of(self.soft_every) {
                ours.push(("sin_cos_wide (no FMA)", sin_cos_wide(x)));
            }
            self.calls += 1;
            for (name, (s, c)) in ours {
                if self.exact {
                    assert!(
                        same(s, libm.0),
                        "{name}: sin({x:e}) = {s:e}, libm {:e}",
                        libm.0
                    );
                    assert!(
                        same(c, libm.1),
                        "{name}: cos({x:e}) = {c:e}, libm {:e}",
                        libm.1
                    );
                } else {
                    let tol = 4.0 * f64::EPSILON;
                    assert!(
                        (s - libm.0).abs() <= tol || s.is_nan(),
                        "{name}: sin({x:e})"
                    );
                    assert!(
                        (c - libm.1).abs() <= tol || c.is_nan(),
                        "{name}: cos({x:e})"
                    );
                }
            }
            #[cfg(all(target_os = "linux", target_env = "gnu"))]
            if self.exact {
                let (s, c) = libm_sincos(x);
                assert!(same(s, libm.0) && same(c, libm.1), "glibc sincos({x:e})");
            }
        }

        fn check_pm(&mut self, x: f64) {
            self.check(x);
            self.check(-x);
        }

        /// `x` and its `ulps` neighbours on either side, both signs.
        fn check_around(&mut self, x: f64, ulps: u64) {
            let b = x.abs().to_bits();
            for j in 0..=ulps {
                self.check_pm(f64::from_bits(b + j));
                if b >= j {
                    self.check_pm(f64::from_bits(b - j));
                }
            }
        }
    }

    /// Special values and the edges of every range, bit for bit.
    #[test]
    fn sin_cos_wide_specials_and_range_edges() {
        let mut w = WideCheck::new(1);
        for x in [
            0.0,
            5e-324,
            1e-310,
            f64::MIN_POSITIVE,
            1e-300,
            f64::MAX,
            f64::INFINITY,
            f64::NAN,
            f64::from_bits(0x7ff0_0000_0000_0001), // signalling NaN pattern
            f64::from_bits(0x7fff_ffff_ffff_ffff),
            std::f64::consts::FRAC_PI_2,
            std::f64::consts::PI,
            std::f64::consts::TAU,
            1e8,
            105_414_350.0,
            1e22,
        ] {
            w.check_pm(x);
        }
        // The high words where glibc changes method: 2^-26, 2^-27, 0.85546875, 2.426265,
        // 105414350, ∞.
        for k in [
            0x3e40_0000_u64,
            0x3e50_0000,
            0x3feb_6000,
            0x4003_68fd,
            0x4199_21fb,
            0x7ff0_0000,
        ] {
            w.check_around(f64::from_bits(k << 32), 300);
            w.check_around(f64::from_bits((k << 32) - 1), 300);
        }
        // Where the Taylor branch (|a| < 0.126) starts and ends in the middle range
        // (a = π/2 − |x|) and around quadrant centres.
        for x in [
            std::f64::consts::FRAC_PI_2 - 0.126,
            std::f64::consts::FRAC_PI_2 + 0.126,
        ] {
            w.check_around(x, 2000);
        }
        for n in 1..200 {
            let c = f64::from(n) * std::f64::consts::FRAC_PI_2;
            w.check_around(c - 0.126, 50);
            w.check_around(c + 0.126, 50);
            // Table nodes of the residual: c ± j/128.
            for j in 1..=101 {
                w.check_around(c + f64::from(j) / 128.0, 2);
                w.check_around(c - f64::from(j) / 128.0, 2);
            }
        }
    }

    /// The doubles nearest the multiples of π/2 (where the reduced argument is tiniest and
    /// the reduction's tail `da` matters most), all the way up to the `__branred` range.
    #[test]
    fn sin_cos_wide_near_multiples_of_half_pi() {
        let mut w = WideCheck::new(7);
        let mut s = 0x5eed_0f9a_1177_u64;
        let near = |n: f64, w: &mut WideCheck| {
            // n·π/2 in double-double, then its nearest doubles.
            let hi = n * std::f64::consts::FRAC_PI_2;
            let lo = n.mul_add(std::f64::consts::FRAC_PI_2, -hi) + n * HP1;
            w.check_around(hi + lo, 3);
        };
        for n in 1..300_000 {
            near(f64::from(n), &mut w);
        }
        for _ in 0..300_000 {
            let n = (xorshift(&mut s) % 67_108_000) as f64;
            near(n, &mut w);
        }
    }

    /// Random arguments over every ported range, magnitudes log-uniform to the `__branred`
    /// range, and random bit patterns.
    #[test]
    fn sin_cos_wide_matches_the_platform() {
        let mut w = WideCheck::new(5);
        let mut s = 0xfeed_beef_0123_4567_u64;
        for _ in 0..1_500_000 {
            let u = (xorshift(&mut s) >> 11) as f64 / (1u64 << 53) as f64;
            w.check(5.0 * u - 2.5);
            w.check(60.0 * u - 30.0);
            w.check((u - 0.5) * 2.2e8);
            let e = (xorshift(&mut s) % 58) as i32 - 30; // 2^-30 … 2^27
            w.check((u - 0.5) * 2f64.powi(e));
            w.check(f64::from_bits(xorshift(&mut s)));
        }
    }

    /// The reference's phases Ω·t with t = k·1 ms (and t = k/1000, and t accumulated),
    /// k up to 10^6 (1000 s), for the default Ω and a few others.
    #[test]
    fn sin_cos_wide_on_reference_phases() {
        let mut w = WideCheck::new(3);
        for omega in [
            crate::reference::DEFAULT_OMEGA,
            2.0,
            0.5,
            0.3,
            7.0,
            0.1 * std::f64::consts::TAU,
        ] {
            let mut acc = 0.0;
            for k in 0..=1_000_000u32 {
                let kf = f64::from(k);
                w.check(omega * (kf * 1e-3));
                if k % 4 == 0 {
                    w.check(omega * (kf / 1000.0));
                    w.check(omega * acc);
                }
                acc += 1e-3;
            }
        }
    }

    /// Checks [`tanh`] and [`expm1`] against the platform's, bit for bit on glibc with FMA,
    /// each both inlined into FMA code and without FMA (a software `fma`).
    struct HyperbolicCheck {
        exact: bool,
        fma: bool,
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "fma")]
    fn tanh_expm1_fma(x: f64) -> (f64, f64) {
        (tanh(x), expm1(x))
    }

    impl HyperbolicCheck {
        fn new() -> Self {
            #[cfg(target_arch = "x86_64")]
            let fma = std::arch::is_x86_feature_detected!("fma");
            #[cfg(not(target_arch = "x86_64"))]
            let fma = false;
            Self {
                exact: platform_is_glibc_fma(),
                fma,
            }
        }

        fn check(&self, x: f64) {
            let libm = (
                std::hint::black_box(x).tanh(),
                std::hint::black_box(x).exp_m1(),
            );
            let mut ours = vec![("no FMA", (tanh(x), expm1(x)))];
            #[cfg(target_arch = "x86_64")]
            if self.fma {
                // SAFETY: the CPU has FMA.
                ours.push(("FMA", unsafe { tanh_expm1_fma(x) }));
            }
            for (name, (t, e)) in ours {
                if self.exact {
                    assert!(
                        same(t, libm.0),
                        "{name}: tanh({x:e}) = {t:e}, libm {:e}",
                        libm.0
                    );
                    assert!(
                        same(e, libm.1),
                        "{name}: expm1({x:e}) = {e:e}, libm {:e}",
                        libm.1
                    );
                } else {
                    assert!(
                        (t - libm.0).abs() <= 2.0 * f64::EPSILON || t.is_nan(),
                        "tanh({x:e})"
                    );
                    assert!(
                        (e - libm.1).abs() <= 2.0 * f64::EPSILON * libm.1.abs().max(1.0)
                            || !libm.1.is_finite(),
                        "expm1({x:e})"
                    );
                }
            }
        }

        fn check_around(&self, x: f64, ulps: u64) {
            let b = x.abs().to_bits();
            for j in 0..=ulps {
                for bits in [b + j, b.saturating_sub(j)] {
                    self.check(f64::from_bits(bits));
                    self.check(-f64::from_bits(bits));
                }
            }
        }
    }

    #[test]
    fn tanh_and_expm1_by_hand_and_special_cases() {
        assert_eq!(tanh(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(tanh(-0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(tanh(f64::INFINITY), 1.0);
        assert_eq!(tanh(f64::NEG_INFINITY), -1.0);
        assert_eq!(tanh(30.0), 1.0);
        assert_eq!(tanh(-1e300), -1.0);
        assert_eq!(tanh(5e-324), 5e-324);
        assert!(tanh(f64::NAN).is_nan());
        assert!((tanh(0.5) - 0.46211715726000974).abs() <= f64::EPSILON);
        assert_eq!(expm1(-0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(expm1(f64::NEG_INFINITY), -1.0);
        assert_eq!(expm1(f64::INFINITY), f64::INFINITY);
        assert_eq!(expm1(710.0), f64::INFINITY);
        assert_eq!(expm1(-50.0), -1.0);
        assert!(expm1(f64::NAN).is_nan());
        assert!((expm1(1.0) - (std::f64::consts::E - 1.0)).abs() <= 2.0 * f64::EPSILON);
    }

    /// The edges of every branch of `tanh` and `expm1`, subnormals, ±0, ±∞ and NaN.
    #[test]
    fn tanh_and_expm1_edges_match_the_platform() {
        let w = HyperbolicCheck::new();
        for x in [
            0.0,
            5e-324,
            1e-310,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::INFINITY,
            f64::NAN,
            f64::from_bits(0x7ff0_0000_0000_0001),
            EXPM1_O_THRESHOLD,
            709.0,
            -745.2,
        ] {
            w.check(x);
            w.check(-x);
        }
        // High words where tanh (2^-55, 1, 22, ∞) and expm1 (2^-54, ln2/2, 1.5·ln2, 56·ln2,
        // 709.78) change branch.
        for k in [
            0x3c80_0000_u64,
            0x3ff0_0000,
            0x4036_0000,
            0x7ff0_0000,
            0x3c90_0000,
            0x3fd6_2e42,
            0x3fd6_2e43,
            0x3ff0_a2b2,
            0x4043_687a,
            0x4086_2e42,
        ] {
            w.check_around(f64::from_bits(k << 32), 200);
            w.check_around(f64::from_bits((k << 32) - 1), 200);
        }
        // Where expm1's k changes (x = (k ± ½)·ln2) and its scaling branches switch
        // (k = ±1, ±2, 19/20, 56/57), and the corresponding tanh arguments x/2.
        for k in -60..=1030 {
            let x = (f64::from(k) + 0.5) * std::f64::consts::LN_2;
            w.check_around(x, 20);
            w.check_around(0.5 * x, 20);
        }
        w.check_around(-0.25, 50);
    }

    /// Random arguments over the ranges tanh and expm1 treat differently.
    #[test]
    fn tanh_and_expm1_match_the_platform() {
        let w = HyperbolicCheck::new();
        let mut s = 0x7a4e_11ee_d00d_5eed_u64;
        for _ in 0..1_000_000 {
            let u = (xorshift(&mut s) >> 11) as f64 / (1u64 << 53) as f64;
            w.check(4.0 * u - 2.0);
            w.check(50.0 * u - 25.0);
            w.check(1500.0 * u - 750.0);
            let e = (xorshift(&mut s) % 70) as i32 - 60; // 2^-60 … 2^10
            w.check((u - 0.5) * 2f64.powi(e));
            w.check(f64::from_bits(xorshift(&mut s)));
        }
    }
}
