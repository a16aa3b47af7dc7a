//! Sums over short vectors (a network's 9 or 27 weights) in four lanes:
//! element k goes to lane k mod 4 and the lanes are added pairwise at the
//! end, so a sum waits on 1/4 of the add latency. With AVX where the CPU has
//! it (the compiler pairs the two sums of one pass wrongly when left to
//! itself); both forms add in the same order and give the same bits. The
//! tensor product by a factor of three values, twelve products at a time with
//! AVX. And the finiteness test of a whole state, as one integer reduction.

use crate::fastmath::Elementary;
use crate::real::{F64s, Real};

/// The number type of the controllers' generic bodies: [`Real`] with its elementary functions
/// and the four-lane sums below (f64 with its AVX2 form, [`F64s`] with the portable one).
pub trait LaneReal: Elementary {
    /// (Σ a_k b_k, Σ a_k²) in the four partial sums of [`dot_and_norm2`].
    fn dot_and_norm2(a: &[Self], b: &[Self]) -> (Self, Self);
    /// out[m] = [left_m · r_0, left_m · r_1, left_m · r_2] ([`outer3`]).
    #[inline(always)]
    fn outer3(left: &[Self], r: [Self; 3], out: &mut [[Self; 3]]) {
        outer3_r(left, r, out)
    }
}

impl LaneReal for f64 {
    #[inline(always)]
    fn dot_and_norm2(a: &[Self], b: &[Self]) -> (Self, Self) {
        dot_and_norm2(a, b)
    }
    #[inline(always)]
    fn outer3(left: &[Self], r: [Self; 3], out: &mut [[Self; 3]]) {
        outer3(left, r, out)
    }
}

impl<const N: usize> LaneReal for F64s<N>
where
    F64s<N>: Real,
{
    #[inline(always)]
    fn dot_and_norm2(a: &[Self], b: &[Self]) -> (Self, Self) {
        dot_and_norm2_r(a, b)
    }
}

/// (Σ a_k b_k, Σ a_k²) in one pass.
#[inline(always)]
pub fn dot_and_norm2(a: &[f64], b: &[f64]) -> (f64, f64) {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    #[cfg(target_arch = "x86_64")]
    {
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for.
            return unsafe { avx::dot_and_norm2(a, b) };
        }
    }
    dot_and_norm2_r(a, b)
}

/// [`dot_and_norm2`] for any [`Real`] (lanes): element k to partial sum k mod 4.
#[inline(always)]
pub fn dot_and_norm2_r<R: Real>(a: &[R], b: &[R]) -> (R, R) {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let z = R::splat(0.0);
    let (mut d, mut q) = ([z; 4], [z; 4]);
    let ((ca, ra), (cb, rb)) = (a.as_chunks::<4>(), b.as_chunks::<4>());
    for (x, y) in ca.iter().zip(cb) {
        for l in 0..4 {
            d[l] = x[l].mul_add(y[l], d[l]);
            q[l] = x[l].mul_add(x[l], q[l]);
        }
    }
    for (l, (x, y)) in ra.iter().zip(rb).enumerate() {
        d[l] = x.mul_add(*y, d[l]);
        q[l] = x.mul_add(*x, q[l]);
    }
    (sum_lanes(d), sum_lanes(q))
}

/// The tensor product of `left` with three values, left slowest: out[m][k] = left_m · r_k
/// for m < min(left.len(), out.len()). With AVX where the CPU has it: four left values give
/// twelve products in three full-width multiplies, the same products as row by row
/// (`outer3_r`), so the same bits.
#[inline(always)]
pub fn outer3(left: &[f64], r: [f64; 3], out: &mut [[f64; 3]]) {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::cpu::has_avx2_fma() {
            // SAFETY: the CPU has the features the function is compiled for.
            return unsafe { avx::outer3(left, r, out) };
        }
    }
    outer3_r(left, r, out)
}

/// [`outer3`] for any [`Real`] (lanes), row by row.
#[inline(always)]
pub fn outer3_r<R: Real>(left: &[R], r: [R; 3], out: &mut [[R; 3]]) {
    for (row, &a) in out.iter_mut().zip(left) {
        *row = [a * r[0], a * r[1], a * r[2]];
    }
}

/// Σ a_k².
#[inline(always)]
pub fn norm2(a: &[f64]) -> f64 {
    dot_and_norm2(a, a).1
}

/// a_k ← f(k, a_k) for every k, and Σ of the new a_k², in the lanes of [`norm2`]: the same
/// bits as writing first and summing after, in one pass.
#[inline(always)]
pub fn map_and_norm2<R: Real>(a: &mut [R], f: impl Fn(usize, R) -> R) -> R {
    let mut q = [R::splat(0.0); 4];
    let (chunks, rest) = a.as_chunks_mut::<4>();
    for (c, x) in chunks.iter_mut().enumerate() {
        for l in 0..4 {
            x[l] = f(4 * c + l, x[l]);
            q[l] = x[l].mul_add(x[l], q[l]);
        }
    }
    let at = 4 * chunks.len();
    for (l, x) in rest.iter_mut().enumerate() {
        *x = f(at + l, *x);
        let v = *x;
        q[l] = v.mul_add(v, q[l]);
    }
    sum_lanes(q)
}

/// Whether f(a_k, b_k) is finite for every k. A double is not finite exactly when its
/// eleven exponent bits are all set; (bits & EXP) + 2⁵² then carries into bit 63. The OR of
/// those sums over k is an integer reduction, which the compiler vectorises (a sum of
/// doubles it may not reorder).
#[inline(always)]
pub fn all_finite_with(a: &[f64], b: &[f64], f: impl Fn(f64, f64) -> f64) -> bool {
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut bad = 0u64;
    for k in 0..n {
        bad |= (f(a[k], b[k]).to_bits() & EXP) + (1 << 52);
    }
    bad >> 63 == 0
}

/// Whether every element is finite.
#[inline(always)]
pub fn all_finite(a: &[f64]) -> bool {
    all_finite_with(a, a, |x, _| x)
}

#[inline(always)]
fn sum_lanes<R: Real>(l: [R; 4]) -> R {
    (l[0] + l[1]) + (l[2] + l[3])
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    /// Lane masks for a tail of 0..4 elements: masked lanes load +0 and keep
    /// their partial sums (a fused +0·+0 would turn a −0 partial sum, which an
    /// underflowing negative product can leave, into +0).
    static TAIL: [[i64; 4]; 4] = [[0, 0, 0, 0], [-1, 0, 0, 0], [-1, -1, 0, 0], [-1, -1, -1, 0]];

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) unsafe fn dot_and_norm2(a: &[f64], b: &[f64]) -> (f64, f64) {
        let ((ca, ra), (cb, rb)) = (a.as_chunks::<4>(), b.as_chunks::<4>());
        let (mut d, mut q) = (_mm256_setzero_pd(), _mm256_setzero_pd());
        for (x, y) in ca.iter().zip(cb) {
            // SAFETY: each chunk is 4 f64 (unaligned loads).
            let (x, y) = unsafe { (_mm256_loadu_pd(x.as_ptr()), _mm256_loadu_pd(y.as_ptr())) };
            d = _mm256_fmadd_pd(x, y, d);
            q = _mm256_fmadd_pd(x, x, q);
        }
        if !ra.is_empty() {
            // SAFETY: the mask enables exactly the ra.len() = rb.len() < 4 elements there are.
            let (x, y, mask) = unsafe {
                let mask = _mm256_loadu_si256(TAIL[ra.len()].as_ptr().cast());
                (_mm256_maskload_pd(ra.as_ptr(), mask), _mm256_maskload_pd(rb.as_ptr(), mask), _mm256_castsi256_pd(mask))
            };
            d = _mm256_blendv_pd(d, _mm256_fmadd_pd(x, y, d), mask);
            q = _mm256_blendv_pd(q, _mm256_fmadd_pd(x, x, q), mask);
        }
        // [d0+d1, q0+q1, d2+d3, q2+q3], then the halves added: (d0+d1)+(d2+d3), as `sum_lanes`.
        let h = _mm256_hadd_pd(d, q);
        let s = _mm_add_pd(_mm256_castpd256_pd128(h), _mm256_extractf128_pd::<1>(h));
        (_mm_cvtsd_f64(s), _mm_cvtsd_f64(_mm_unpackhi_pd(s, s)))
    }

    #[target_feature(enable = "avx2,fma")]
    #[inline]
    pub(super) unsafe fn outer3(left: &[f64], r: [f64; 3], out: &mut [[f64; 3]]) {
        // Twelve products of four left values: (l0 l0 l0 l1)(r0 r1 r2 r0), (l1 l1 l2 l2)(r1 r2 r0 r1),
        // (l2 l3 l3 l3)(r2 r0 r1 r2).
        let rv = [_mm256_setr_pd(r[0], r[1], r[2], r[0]), _mm256_setr_pd(r[1], r[2], r[0], r[1]), _mm256_setr_pd(r[2], r[0], r[1], r[2])];
        let ((l4, l1), (o12, o3)) = (left.as_chunks::<4>(), out.as_chunks_mut::<4>());
        for (l, o) in l4.iter().zip(o12.iter_mut()) {
            // SAFETY: l holds 4 f64 and o 12, contiguous (unaligned loads and stores).
            unsafe {
                let l = _mm256_loadu_pd(l.as_ptr());
                let p = [
                    _mm256_mul_pd(_mm256_permute4x64_pd::<0b01_00_00_00>(l), rv[0]),
                    _mm256_mul_pd(_mm256_permute4x64_pd::<0b10_10_01_01>(l), rv[1]),
                    _mm256_mul_pd(_mm256_permute4x64_pd::<0b11_11_11_10>(l), rv[2]),
                ];
                for (k, p) in p.into_iter().enumerate() {
                    _mm256_storeu_pd(o.as_mut_ptr().cast::<f64>().add(4 * k), p);
                }
            }
        }
        // The rest (fewer than four left values), row by row.
        super::outer3_r(l1, r, o3);
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn all_finite_finds_any_nan_or_infinity() {
        for n in 0..12 {
            let ok = vec![1.5; n];
            assert!(super::all_finite(&ok), "n = {n}");
            for k in 0..n {
                for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                    let mut v = ok.clone();
                    v[k] = bad;
                    assert!(!super::all_finite(&v), "n = {n}, k = {k}, {bad}");
                }
            }
        }
        // Through f: a finite x and rate whose step overflows.
        assert!(!super::all_finite_with(&[1.0, 1e308], &[0.0, 1e308], |x, y| x + 10.0 * y));
    }

    /// The tensor product by three values, twelve at a time with AVX and row by row: the same
    /// bits, for every left length (blocks of four and the rest), signed zeros, subnormal and
    /// overflowing products, and NaN.
    #[test]
    fn outer3_forms_give_the_same_bits() {
        let pool = [0.7, -1.3, 0.0, -0.0, 1e-300, 3e200, f64::NAN, f64::INFINITY, 2.5e-10, -4.0, 1.0 / 3.0];
        let r = [1e-20, -0.0, 7e150];
        for len in 0..14 {
            let left: Vec<f64> = (0..len).map(|m| pool[(3 * m + len) % pool.len()]).collect();
            let (mut a, mut b) = (vec![[9.0; 3]; len], vec![[9.0; 3]; len]);
            super::outer3(&left, r, &mut a);
            super::outer3_r(&left, r, &mut b);
            let bits = |v: &[[f64; 3]]| v.iter().flatten().map(|z| z.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b), "len {len}");
            for (row, l) in b.iter().zip(&left) {
                for (o, rk) in row.iter().zip(&r) {
                    assert_eq!(o.to_bits(), (l * rk).to_bits());
                }
            }
        }
    }

    /// Every sign and exponent, with the smallest, a middle and the largest mantissa: the
    /// bit test says "finite" exactly where `f64::is_finite` does.
    #[test]
    fn all_finite_agrees_with_is_finite_on_every_exponent() {
        for sign in [0u64, 1 << 63] {
            for exp in 0..2048u64 {
                for mant in [0u64, 1, 1 << 51, (1 << 52) - 1] {
                    let x = f64::from_bits(sign | (exp << 52) | mant);
                    assert_eq!(super::all_finite(&[1.0, x, 2.0]), x.is_finite(), "{:#x}", x.to_bits());
                }
            }
        }
    }

    /// The write-and-measure pass of the put-back sums as `norm2` does, to the bit (both of
    /// `norm2`'s forms), at any length and scale.
    #[test]
    fn map_and_norm2_is_norm2_bit_for_bit() {
        let mut next = crate::test_rng::uniform(0x0bad_cafe_f00d_d00d);
        for n in 0..64 {
            for scale in [1e-300, 1e-3, 1.0, 1e150] {
                let a: Vec<f64> = (0..n).map(|_| scale * next()).collect();
                let b: Vec<f64> = (0..n).map(|_| next()).collect();
                let mut m = a.clone();
                let got = super::map_and_norm2(&mut m, |k, x| x + 0.5 * b[k]);
                let want: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x + 0.5 * y).collect();
                assert_eq!(m, want);
                assert_eq!(got.to_bits(), super::norm2(&want).to_bits(), "n = {n}, scale {scale}");
                let mut q = [0.0; 4];
                for (k, x) in want.iter().enumerate() {
                    q[k % 4] = x.mul_add(*x, q[k % 4]);
                }
                assert_eq!(got.to_bits(), super::sum_lanes(q).to_bits(), "n = {n}, scale {scale}");
            }
        }
    }

    #[test]
    fn both_forms_give_the_same_bits() {
        let mut next = crate::test_rng::uniform(0x2545_f491_4f6c_dd1d);
        for n in 0..40 {
            let a: Vec<f64> = (0..n).map(|_| next()).collect();
            let b: Vec<f64> = (0..n).map(|_| next()).collect();
            let fast = super::dot_and_norm2(&a, &b);
            let (mut d, mut q) = ([0.0; 4], [0.0; 4]);
            // Fused, element k into partial sum k mod 4.
            for k in 0..n {
                d[k % 4] = a[k].mul_add(b[k], d[k % 4]);
                q[k % 4] = a[k].mul_add(a[k], q[k % 4]);
            }
            assert_eq!(fast.0.to_bits(), super::sum_lanes(d).to_bits(), "n = {n}");
            assert_eq!(fast.1.to_bits(), super::sum_lanes(q).to_bits(), "n = {n}");
        }
        // Products that underflow to −0 leave −0 partial sums; a tail must not turn them into
        // +0 (the AVX form's masked lanes keep theirs). From n = 4 every partial sum is −0,
        // and so is the sum, in both forms.
        for n in 1..12 {
            let (a, b) = (vec![1e-200; n], vec![-1e-200; n]);
            let (fast, generic) = (super::dot_and_norm2(&a, &b), super::dot_and_norm2_r::<f64>(&a, &b));
            assert_eq!(fast.0.to_bits(), generic.0.to_bits(), "n = {n}");
            assert_eq!(fast.0.is_sign_negative(), n >= 4, "n = {n}");
        }
    }

    /// `Real::mul_add` rounds once, in every lane: (1 + 2^k ε)(1 − 2^k ε) − 1 is −4^k ε²
    /// exactly, where a·b + c rounded twice gives 0.
    #[test]
    fn mul_add_is_fused_in_every_lane() {
        use crate::real::{F64s, Real};
        let e = f64::EPSILON;
        let (a, b) = (|k: usize| 1.0 + (1u64 << k) as f64 * e, |k: usize| 1.0 - (1u64 << k) as f64 * e);
        let exact = |k: usize| -((1u64 << (2 * k)) as f64) * e * e;
        assert_eq!(a(0) * b(0) - 1.0, 0.0);
        assert_eq!(Real::mul_add(a(0), b(0), -1.0), exact(0));
        let got = <F64s<4> as Real>::from_fn(a).mul_add(F64s::from_fn(b), F64s::splat(-1.0));
        for k in 0..4 {
            assert_eq!(got.lane(k), exact(k), "lane {k}");
        }
    }
}
