//! Branch-free elementary functions for the hot paths, written so that a loop
//! over a few values vectorises; every caller on every path uses these same
//! functions, so the fixed-size and dynamic paths agree to the last bit.
//!
//! - [`exp`]: Cody–Waite reduction x = k ln2 + r, |r| ≤ ln2/2, a degree-13
//!   Taylor polynomial (truncation < 5e-18 relative), and 2^k built from the
//!   exponent bits (the polynomial by Estrin's scheme). Accurate to a few ulp on [−708, 709]; below −708 it returns
//!   0 (the RBF factors are normalised with a max-shift, so such values only
//!   ever stand for "negligible").
//! - [`sin_cos4`]: four sines and cosines at once: x = k π/2 + r with a
//!   three-part Cody–Waite π/2, fdlibm's kernels on |r| ≤ π/4, the quadrant
//!   by selection. Within 2 ulp of libm for |x| ≤ 1e5; larger or non-finite
//!   arguments go to libm.
//!
//! Both evaluate with fused multiply-adds ([`Real::mul_add`]): one instruction in the
//! AVX2/FMA builds the hot paths run, libm's `fma` (same bits, slower) in a baseline build.

use crate::real::{F64s, Real};

/// The elementary functions of a [`Real`] type, for the bodies generic over it: f64 takes the
/// functions below (with their run-time AVX2 choice), [`F64s`] the same kernels lane by lane.
pub trait Elementary: Real {
    /// (sin, cos) of three angles (a trajectory's two joints and their difference):
    /// [`sin_cos4`] on (x0, x1, x2, 0) for each trajectory.
    fn sin_cos3(x: [Self; 3]) -> ([Self; 3], [Self; 3]);
    /// The sines of four angles of each trajectory: [`sin_cos4`]'s first half; only the
    /// first `m` are asked for (the rest are 0 and may be left unevaluated).
    fn sin4(x: [Self; 4], m: usize) -> [Self; 4];
    /// [`sin_cos4`] of four angles of each trajectory (a chain's joints, four at a time);
    /// only the first `m` are asked for (the rest are 0 and may be left unevaluated).
    fn sin_cos4_of(x: [Self; 4], m: usize) -> ([Self; 4], [Self; 4]);
    /// z ← exp(z) element by element ([`exp_r`]).
    fn exp_in_place(z: &mut [Self]);
    /// [`exp_r`] of K values, by value and inlined: in the caller's instruction set (for K = 4
    /// on one trajectory its AVX2/FMA instance vectorises the four), with no trip through memory.
    #[inline(always)]
    fn expn<const K: usize>(mut z: [Self; K]) -> [Self; K] {
        // A loop, not `map`: `map` is a function of its own that need not be inlined (and is
        // then compiled for the baseline instruction set, its multiply-adds calls to libm).
        for v in z.iter_mut() {
            *v = exp_r(*v);
        }
        z
    }
}

impl Elementary for f64 {
    #[inline(always)]
    fn sin_cos3([a, b, c]: [Self; 3]) -> ([Self; 3], [Self; 3]) {
        let (s, co) = sin_cos4([a, b, c, 0.0]);
        ([s[0], s[1], s[2]], [co[0], co[1], co[2]])
    }
    #[inline(always)]
    fn sin4(x: [Self; 4], _m: usize) -> [Self; 4] {
        sin_cos4(x).0
    }
    #[inline(always)]
    fn sin_cos4_of(x: [Self; 4], _m: usize) -> ([Self; 4], [Self; 4]) {
        sin_cos4(x)
    }
    #[inline(always)]
    fn exp_in_place(z: &mut [Self]) {
        exp_in_place(z)
    }
}

/// Lane group g (lanes 4g … 4g + 3) of v: the kernels' four, as they lie in v.
#[inline(always)]
fn quad<const N: usize>(v: &F64s<N>, g: usize) -> [f64; 4] {
    v.0.as_chunks::<4>().0[g]
}

#[inline(always)]
fn quad_mut<const N: usize>(v: &mut F64s<N>, g: usize) -> &mut [f64; 4] {
    &mut v.0.as_chunks_mut::<4>().0[g]
}

impl<const N: usize> Elementary for F64s<N>
where
    F64s<N>: Real,
{
    #[inline(always)]
    fn sin_cos3(x: [Self; 3]) -> ([Self; 3], [Self; 3]) {
        let (mut s, mut c) = ([Self::default(); 3], [Self::default(); 3]);
        if x.iter().all(|v| (0..N / 4).all(|g| sin_cos4_in_range(quad(v, g)))) {
            // Each lane's value through the same kernel as the scalar call's, four lanes per call.
            for j in 0..3 {
                for g in 0..N / 4 {
                    (*quad_mut(&mut s[j], g), *quad_mut(&mut c[j], g)) = sin_cos4_kernel(quad(&x[j], g));
                }
            }
            return (s, c);
        }
        // Some angle beyond the kernel's range: each trajectory's own scalar call (libm for it).
        for k in 0..N {
            let (sk, ck) = sin_cos4([x[0].0[k], x[1].0[k], x[2].0[k], 0.0]);
            for j in 0..3 {
                s[j].0[k] = sk[j];
                c[j].0[k] = ck[j];
            }
        }
        (s, c)
    }
    #[inline(always)]
    fn sin4(x: [Self; 4], m: usize) -> [Self; 4] {
        let mut s = [Self::default(); 4];
        // The zeros past m are in range, as in the scalar call.
        if x[..m].iter().all(|v| (0..N / 4).all(|g| sin_cos4_in_range(quad(v, g)))) {
            for j in 0..m {
                for g in 0..N / 4 {
                    *quad_mut(&mut s[j], g) = sin_cos4_kernel(quad(&x[j], g)).0;
                }
            }
            return s;
        }
        // As in `sin_cos3`: each trajectory's own scalar call where some angle is out of range.
        for k in 0..N {
            let sk = sin_cos4([x[0].0[k], x[1].0[k], x[2].0[k], x[3].0[k]]).0;
            for j in 0..4 {
                s[j].0[k] = sk[j];
            }
        }
        s
    }
    #[inline(always)]
    fn sin_cos4_of(x: [Self; 4], m: usize) -> ([Self; 4], [Self; 4]) {
        let (mut s, mut c) = ([Self::default(); 4], [Self::default(); 4]);
        // The zeros past m are in range, as in the scalar call.
        if x[..m].iter().all(|v| (0..N / 4).all(|g| sin_cos4_in_range(quad(v, g)))) {
            for j in 0..m {
                for g in 0..N / 4 {
                    (*quad_mut(&mut s[j], g), *quad_mut(&mut c[j], g)) = sin_cos4_kernel(quad(&x[j], g));
                }
            }
            return (s, c);
        }
        // As in `sin_cos3`: each trajectory's own scalar call where some angle is out of range.
        for k in 0..N {
            let (sk, ck) = sin_cos4([x[0].0[k], x[1].0[k], x[2].0[k], x[3].0[k]]);
            for j in 0..4 {
                (s[j].0[k], c[j].0[k]) = (sk[j], ck[j]);
            }
        }
        (s, c)
    }
    #[inline(always)]
    fn exp_in_place(z: &mut [Self]) {
        for v in z.iter_mut() {
            *v = exp_r(*v);
        }
    }
}

const LOG2E: f64 = std::f64::consts::LOG2_E;
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;
/// 1.5·2^52: adding it rounds to an integer held in the low mantissa bits.
const SHIFTER: f64 = 6_755_399_441_055_744.0;

#[inline(always)]
pub fn exp(x: f64) -> f64 {
    exp_r(x)
}

/// [`exp`] lane by lane: the same operations, so lane k has the bits of `exp(x_k)`.
#[inline(always)]
pub fn exp_r<R: Real>(x: R) -> R {
    let c = R::splat;
    let xc = x.clamp(-708.0, 709.0);
    // Fused multiply-adds throughout (one rounding each, as every caller's).
    let t = xc.mul_add(c(LOG2E), c(SHIFTER));
    let k = t - c(SHIFTER);
    let r = (-k).mul_add(c(LN2_LO), (-k).mul_add(c(LN2_HI), xc));
    // 1/n! for n = 0 … 13, by Estrin's scheme: a short dependency chain
    // (the RBF factors sit on the critical path of every RK4 stage).
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = c(1.0) + r;
    let p23 = r.mul_add(c(1.0 / 6.0), c(0.5));
    let p45 = r.mul_add(c(1.0 / 120.0), c(1.0 / 24.0));
    let p67 = r.mul_add(c(1.0 / 5_040.0), c(1.0 / 720.0));
    let p89 = r.mul_add(c(1.0 / 362_880.0), c(1.0 / 40_320.0));
    let p1011 = r.mul_add(c(1.0 / 39_916_800.0), c(1.0 / 3_628_800.0));
    let p1213 = r.mul_add(c(1.0 / 6_227_020_800.0), c(1.0 / 479_001_600.0));
    let p03 = r2.mul_add(p23, p01);
    let p47 = r2.mul_add(p67, p45);
    let p811 = r2.mul_add(p1011, p89);
    let p07 = r4.mul_add(p47, p03);
    let p813 = r4.mul_add(p1213, p811);
    let p = r8.mul_add(p813, p07);
    // The low bits of t hold k (two's complement); only the low 11 bits of k + 1023 survive the shift.
    let scale = t.map(|t| f64::from_bits(t.to_bits().wrapping_add(1023) << 52));
    let y = p * scale;
    R::select(x.lt(c(-708.0)), c(0.0), y)
}

/// z ← exp(z) for every element; with AVX2 and FMA where the CPU has them
/// (checked at run time, so one build serves every x86-64 machine).
#[inline]
pub fn exp_in_place(z: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU supports the features this function is compiled for.
            unsafe { exp_in_place_avx2(z) };
            return;
        }
    }
    for v in z.iter_mut() {
        *v = exp(*v);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn exp_in_place_avx2(z: &mut [f64]) {
    // The same scalar code, compiled with wider vectors and fused multiply-adds.
    for v in z.iter_mut() {
        *v = exp(*v);
    }
}

// fdlibm's π/2 in three 33-bit parts (k·P1 and k·P2 are exact for |k| < 2^20).
const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e0;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_3: f64 = 2.022_266_248_711_166_455_80e-21;
const PIO2_3T: f64 = 8.478_427_660_368_899_569_97e-32;
// fdlibm __kernel_sin (S1..S6) / __kernel_cos (C1..C6) coefficients on [−π/4, π/4].
const S: [f64; 6] = [
    -1.666_666_666_666_663_243_48e-1, 8.333_333_333_322_489_461_24e-3, -1.984_126_982_985_794_931_34e-4,
    2.755_731_370_707_006_767_89e-6, -2.505_076_025_340_686_341_95e-8, 1.589_690_995_211_550_102_21e-10,
];
const C: [f64; 6] = [
    4.166_666_666_666_660_190_37e-2, -1.388_888_888_887_410_957_49e-3, 2.480_158_728_947_672_941_78e-5,
    -2.755_731_435_139_066_330_35e-7, 2.087_572_321_298_174_827_90e-9, -1.135_964_755_778_819_482_65e-11,
];
/// Above this |x| the reduction above loses accuracy: libm takes over.
const TRIG_MAX: f64 = 1e5;

/// (sin x_k, cos x_k) for four arguments; with AVX2 and FMA where the CPU has them, as
/// [`exp_in_place`]: its fused multiply-adds are then instructions, not calls to libm's `fma`,
/// for the callers that are not compiled for FMA themselves (a plant's model outside the
/// loop, the other controllers' step through the C ABI).
#[inline(always)]
pub fn sin_cos4(x: [f64; 4]) -> ([f64; 4], [f64; 4]) {
    if !sin_cos4_in_range(x) {
        return sin_cos4_libm(x);
    }
    #[cfg(target_arch = "x86_64")]
    {
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU supports the features this function is compiled for.
            return unsafe { sin_cos4_kernel_avx2(x[0], x[1], x[2], x[3]) };
        }
    }
    sin_cos4_kernel(x)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
unsafe fn sin_cos4_kernel_avx2(x0: f64, x1: f64, x2: f64, x3: f64) -> ([f64; 4], [f64; 4]) {
    // Four arguments, not an array: they come in registers. An array comes through memory, as four
    // narrow stores the kernel's one wide load waits on (docs/performance.md, "Values through registers").
    sin_cos4_kernel([x0, x1, x2, x3])
}

/// Whether every argument is one [`sin_cos4_kernel`] serves (else libm).
#[inline(always)]
pub(crate) fn sin_cos4_in_range(x: [f64; 4]) -> bool {
    x.iter().all(|v| v.abs() <= TRIG_MAX)
}

/// [`sin_cos4`] for arguments in range: element by element, the same operations for each.
#[inline(always)]
pub(crate) fn sin_cos4_kernel(x: [f64; 4]) -> ([f64; 4], [f64; 4]) {
    let (mut s, mut c) = ([0.0; 4], [0.0; 4]);
    for j in 0..4 {
        // Fused multiply-adds as in `exp`.
        let t = x[j].mul_add(FRAC_2_PI, SHIFTER); // k = round(x·2/π) in the low mantissa bits
        let nk = SHIFTER - t; // −k, exactly
        let r = nk.mul_add(PIO2_3, nk.mul_add(PIO2_2, nk.mul_add(PIO2_1, x[j])));
        let r = nk.mul_add(PIO2_3T, r);
        let z = r * r;
        let (z2, z4) = (z * z, z * z * z * z);
        // The kernels' polynomials in z by Estrin's scheme (short dependency chains).
        let ps = (r * z).mul_add(estrin6(z, z2, z4, &S), r);
        let hz = 0.5 * z;
        let w = 1.0 - hz;
        let pc = w + z2.mul_add(estrin6(z, z2, z4, &C), (1.0 - w) - hz);
        // Quadrant k mod 4: sin x = (s, c, −s, −c), cos x = (c, −s, −c, s).
        // From the bits of t (two's complement, as in `exp`): no float-to-int conversion.
        let q = t.to_bits() & 3;
        let (sv, cv) = if q & 1 == 0 { (ps, pc) } else { (pc, ps) };
        s[j] = if q & 2 == 0 { sv } else { -sv };
        c[j] = if (q + 1) & 2 == 0 { cv } else { -cv };
    }
    (s, c)
}

/// c0 + c1 z + … + c5 z⁵ by Estrin's scheme, given z² and z⁴.
#[inline(always)]
fn estrin6(z: f64, z2: f64, z4: f64, c: &[f64; 6]) -> f64 {
    z4.mul_add(z.mul_add(c[5], c[4]), z2.mul_add(z.mul_add(c[3], c[2]), z.mul_add(c[1], c[0])))
}

#[cold]
#[inline(never)]
fn sin_cos4_libm(x: [f64; 4]) -> ([f64; 4], [f64; 4]) {
    let (mut s, mut c) = ([0.0; 4], [0.0; 4]);
    for j in 0..4 {
        (s[j], c[j]) = x[j].sin_cos();
    }
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::{exp, sin_cos4};

    #[test]
    fn matches_libm_to_a_few_ulp() {
        let mut worst: f64 = 0.0;
        let n = 200_000;
        for i in 0..=n {
            let x = -708.0 + 717.0 * i as f64 / n as f64;
            let (a, b) = (exp(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        // 4 ulp of 1.0 = 8.9e-16.
        assert!(worst < 8.9e-16, "worst relative error {worst:e}");
        assert_eq!(exp(0.0), 1.0);
        assert_eq!(exp(-800.0), 0.0);
    }

    /// Within 2 ulp of libm (which is itself within 1 ulp of the truth) on
    /// the range the reduction serves, exact at 0, and libm beyond it.
    #[test]
    fn sin_cos4_matches_libm() {
        let ulp = |v: f64| (f64::from_bits(v.abs().to_bits() + 1) - v.abs()).max(f64::MIN_POSITIVE);
        let mut worst: f64 = 0.0;
        let n = 400_000;
        for i in 0..n {
            let base = -1e3 + 2e3 * i as f64 / n as f64;
            let x = [base, base * 1e-3, base * 1e2, base + 0.5];
            let (s, c) = sin_cos4(x);
            for j in 0..4 {
                let (s0, c0) = x[j].sin_cos();
                worst = worst.max((s[j] - s0).abs() / ulp(s0)).max((c[j] - c0).abs() / ulp(c0));
            }
        }
        assert!(worst <= 2.0, "worst difference {worst} ulp");
        // Near multiples of π/2, where the reduction cancels.
        for k in -200..200 {
            let x0 = k as f64 * std::f64::consts::FRAC_PI_2;
            for x in [x0, x0 + 1e-9, x0 - 3e-13] {
                let (s, c) = sin_cos4([x; 4]);
                assert!((s[0] - x.sin()).abs() <= 2e-16 && (c[0] - x.cos()).abs() <= 2e-16, "x = {x}");
            }
        }
        assert_eq!(sin_cos4([0.0; 4]), ([0.0; 4], [1.0; 4]));
        let (s, c) = sin_cos4([1e7, f64::NAN, 0.0, 0.0]);
        assert_eq!((s[0], c[0]), 1e7_f64.sin_cos());
        assert!(s[1].is_nan() && c[1].is_nan());
    }
}
