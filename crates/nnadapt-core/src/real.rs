//! The number type of the bodies that run one trajectory or several at once
//! (docs/performance.md, "Trajectories in lanes"): [`Real`] is `f64` (one lane,
//! the scalar path) or [`F64s`] (N independent trajectories, one per lane:
//! [`F64x4`] for AVX2, [`F64x8`] for AVX-512).
//!
//! Every operation is the IEEE operation of f64 applied lane by lane, in the
//! same order, and Rust never contracts a·b + c into a fused multiply-add by
//! itself: where a body fuses one, it says so ([`Real::mul_add`], one rounding,
//! the same in every lane and on every instruction set). So lane k of an `F64s`
//! body gives the same bits as the `f64` body run on trajectory k alone. Branches become masks and [`Real::select`]; a rare slow
//! path (a far-from-centres guard, a bisection) runs lane by lane on the
//! scalar code. The elementary functions over these types are in [`crate::fastmath`]
//! ([`crate::fastmath::Elementary`]), the sums in [`crate::lanes`] ([`crate::lanes::LaneReal`]).

use core::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

/// A comparison's result: `bool` for one lane, [`Ms`] for several.
pub trait Mask: Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self> {
    /// Whether lane k is set.
    fn test(self, k: usize) -> bool;
    fn any(self) -> bool;
    fn all(self) -> bool;
}

/// f64, or several f64 in lanes. See the module's doc for the bit-for-bit rule.
pub trait Real:
    Copy
    + Send
    + Sync
    + core::fmt::Debug
    + PartialEq
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    type Mask: Mask;
    /// Number of trajectories in one value.
    const LANES: usize;
    fn splat(x: f64) -> Self;
    /// Lane k.
    fn lane(self, k: usize) -> f64;
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// f(lane) in every lane (bit manipulations of the elementary functions).
    fn map(self, f: impl Fn(f64) -> f64) -> Self;
    fn sqrt(self) -> Self;
    /// self·a + b rounded once (IEEE fusedMultiplyAdd, lane by lane). One instruction where
    /// the code is compiled for FMA (the loop's AVX2 copies); elsewhere libm's `fma`, slower
    /// but with the same bits.
    fn mul_add(self, a: Self, b: Self) -> Self;
    fn abs(self) -> Self;
    /// f64::max and f64::min lane by lane (NaN loses).
    fn max(self, o: Self) -> Self;
    fn min(self, o: Self) -> Self;
    /// f64::clamp lane by lane (NaN stays NaN).
    fn clamp(self, lo: f64, hi: f64) -> Self;
    fn lt(self, o: Self) -> Self::Mask;
    fn le(self, o: Self) -> Self::Mask;
    fn gt(self, o: Self) -> Self::Mask;
    fn ge(self, o: Self) -> Self::Mask;
    fn is_finite(self) -> Self::Mask;
    /// `a` where the mask is set, `b` elsewhere.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// `f` on lane k of `v` as f64 values (a rare path run on the scalar code), written back.
    fn with_lane(v: &mut [Self], k: usize, f: impl FnOnce(&mut [f64]));
    /// Called at the end of each iteration of a loop over `&mut [Self]`. A no-op, except for
    /// packs of 8 on x86: an empty `asm!` that LLVM's loop vectoriser cannot widen, so an
    /// AVX-512 caller (nnadapt-sim's `run_pack8_avx512`) keeps one 512-bit operation per element
    /// instead of gathering and scattering across elements (docs/performance.md, "A VM with
    /// AVX-512"). Changes no value.
    #[inline(always)]
    fn element_done() {}
}

impl Mask for bool {
    #[inline(always)]
    fn test(self, _k: usize) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
}

impl Real for f64 {
    type Mask = bool;
    const LANES: usize = 1;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn lane(self, _k: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        f(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        f64::min(self, o)
    }
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Self {
        f64::clamp(self, lo, hi)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn ge(self, o: Self) -> bool {
        self >= o
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn with_lane(v: &mut [Self], _k: usize, f: impl FnOnce(&mut [f64])) {
        f(v)
    }
}

/// N f64 lanes: N trajectories. Plain arrays, lane by lane: the compiler turns each
/// operation into one vector instruction (or two) where the caller is compiled for it.
/// The lane count is a type parameter, as storage is: [`F64x4`] for AVX2, [`F64x8`] for
/// AVX-512 (the counts [`Real`] is implemented for; the elementary functions' kernels take
/// four lanes at a time).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(transparent)]
pub struct F64s<const N: usize>(pub [f64; N]);

/// Four trajectories (AVX2's f64 lanes).
pub type F64x4 = F64s<4>;
/// Eight trajectories (AVX-512's f64 lanes).
pub type F64x8 = F64s<8>;

impl<const N: usize> Default for F64s<N> {
    #[inline(always)]
    fn default() -> Self {
        F64s([0.0; N])
    }
}

/// N lanes' comparison results: all bits set (true) or none (false) per lane, the
/// form vector compares write and blends read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub struct Ms<const N: usize>(pub [u64; N]);

/// [`F64x4`]'s mask.
pub type M4 = Ms<4>;

#[inline(always)]
fn m(b: bool) -> u64 {
    (b as u64).wrapping_neg()
}

/// The operations of `F64s<N>` and `Ms<N>` for one lane count, each written out element by
/// element: straight-line code that the compiler's SLP vectoriser turns into whole vector
/// operations. (Generic over N with `array::from_fn`, a sixth of a 4-lane pack's arithmetic
/// came out in 128-bit halves: callgrind, 3c, 2026-12-24.)
macro_rules! lanes {
    ($n:literal; $($k:literal)*) => {
        impl Add for F64s<$n> {
            type Output = Self;
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                F64s([$(self.0[$k] + o.0[$k]),*])
            }
        }
        impl Sub for F64s<$n> {
            type Output = Self;
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                F64s([$(self.0[$k] - o.0[$k]),*])
            }
        }
        impl Mul for F64s<$n> {
            type Output = Self;
            #[inline(always)]
            fn mul(self, o: Self) -> Self {
                F64s([$(self.0[$k] * o.0[$k]),*])
            }
        }
        impl Div for F64s<$n> {
            type Output = Self;
            #[inline(always)]
            fn div(self, o: Self) -> Self {
                F64s([$(self.0[$k] / o.0[$k]),*])
            }
        }
        impl AddAssign for F64s<$n> {
            #[inline(always)]
            fn add_assign(&mut self, o: Self) {
                *self = *self + o;
            }
        }
        impl SubAssign for F64s<$n> {
            #[inline(always)]
            fn sub_assign(&mut self, o: Self) {
                *self = *self - o;
            }
        }
        impl MulAssign for F64s<$n> {
            #[inline(always)]
            fn mul_assign(&mut self, o: Self) {
                *self = *self * o;
            }
        }
        impl Neg for F64s<$n> {
            type Output = Self;
            #[inline(always)]
            fn neg(self) -> Self {
                F64s([$(-self.0[$k]),*])
            }
        }
        impl BitAnd for Ms<$n> {
            type Output = Self;
            #[inline(always)]
            fn bitand(self, o: Self) -> Self {
                Ms([$(self.0[$k] & o.0[$k]),*])
            }
        }
        impl BitOr for Ms<$n> {
            type Output = Self;
            #[inline(always)]
            fn bitor(self, o: Self) -> Self {
                Ms([$(self.0[$k] | o.0[$k]),*])
            }
        }
        impl Not for Ms<$n> {
            type Output = Self;
            #[inline(always)]
            fn not(self) -> Self {
                Ms([$(!self.0[$k]),*])
            }
        }
        impl Mask for Ms<$n> {
            #[inline(always)]
            fn test(self, k: usize) -> bool {
                self.0[k] != 0
            }
            #[inline(always)]
            fn any(self) -> bool {
                (0 $(| self.0[$k])*) != 0
            }
            #[inline(always)]
            fn all(self) -> bool {
                (u64::MAX $(& self.0[$k])*) != 0
            }
        }
        impl Real for F64s<$n> {
            type Mask = Ms<$n>;
            const LANES: usize = $n;
            #[inline(always)]
            fn element_done() {
                // No memory, no stack, no flags: only a call the loop vectoriser cannot widen.
                #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
                if $n == 8 {
                    // SAFETY: an empty template touches no register, memory, stack or flags, as the options promise.
                    unsafe { core::arch::asm!("", options(nomem, nostack, preserves_flags)) }
                }
            }
            #[inline(always)]
            fn splat(x: f64) -> Self {
                F64s([x; $n])
            }
            #[inline(always)]
            fn lane(self, k: usize) -> f64 {
                self.0[k]
            }
            #[inline(always)]
            fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
                F64s([$(f($k)),*])
            }
            #[inline(always)]
            fn map(self, f: impl Fn(f64) -> f64) -> Self {
                F64s([$(f(self.0[$k])),*])
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                F64s([$(self.0[$k].sqrt()),*])
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                F64s([$(self.0[$k].mul_add(a.0[$k], b.0[$k])),*])
            }
            #[inline(always)]
            fn abs(self) -> Self {
                F64s([$(self.0[$k].abs()),*])
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                F64s([$(self.0[$k].max(o.0[$k])),*])
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                F64s([$(self.0[$k].min(o.0[$k])),*])
            }
            #[inline(always)]
            fn clamp(self, lo: f64, hi: f64) -> Self {
                F64s([$(self.0[$k].clamp(lo, hi)),*])
            }
            #[inline(always)]
            fn lt(self, o: Self) -> Ms<$n> {
                Ms([$(m(self.0[$k] < o.0[$k])),*])
            }
            #[inline(always)]
            fn le(self, o: Self) -> Ms<$n> {
                Ms([$(m(self.0[$k] <= o.0[$k])),*])
            }
            #[inline(always)]
            fn gt(self, o: Self) -> Ms<$n> {
                Ms([$(m(self.0[$k] > o.0[$k])),*])
            }
            #[inline(always)]
            fn ge(self, o: Self) -> Ms<$n> {
                Ms([$(m(self.0[$k] >= o.0[$k])),*])
            }
            #[inline(always)]
            fn is_finite(self) -> Ms<$n> {
                Ms([$(m(self.0[$k].is_finite())),*])
            }
            #[inline(always)]
            fn select(mask: Ms<$n>, a: Self, b: Self) -> Self {
                // Bitwise, so that it compiles to a blend, not to branches.
                F64s([$(f64::from_bits((a.0[$k].to_bits() & mask.0[$k]) | (b.0[$k].to_bits() & !mask.0[$k]))),*])
            }
            #[cold]
            fn with_lane(v: &mut [Self], k: usize, f: impl FnOnce(&mut [f64])) {
                // Batch runs only (packs are not the real-time path): a buffer of the lane's values.
                let mut lane: Vec<f64> = v.iter().map(|x| x.0[k]).collect();
                f(&mut lane);
                for (x, y) in v.iter_mut().zip(lane) {
                    x.0[k] = y;
                }
            }
        }
    };
}
lanes!(4; 0 1 2 3);
lanes!(8; 0 1 2 3 4 5 6 7);

/// A slice of Nn f64 seen as n `F64s<N>` (element j of lane k at Nj + k): the
/// packed layout of N trajectories' vectors.
#[inline(always)]
pub fn as_lanes<const N: usize>(v: &[f64]) -> &[F64s<N>] {
    let (chunks, rest) = v.as_chunks::<N>();
    debug_assert!(rest.is_empty());
    // SAFETY: F64s<N> is repr(transparent) over [f64; N].
    unsafe { core::slice::from_raw_parts(chunks.as_ptr().cast::<F64s<N>>(), chunks.len()) }
}

/// [`as_lanes`], mutable.
#[inline(always)]
pub fn as_lanes_mut<const N: usize>(v: &mut [f64]) -> &mut [F64s<N>] {
    let (chunks, rest) = v.as_chunks_mut::<N>();
    debug_assert!(rest.is_empty());
    let n = chunks.len();
    // SAFETY: F64s<N> is repr(transparent) over [f64; N].
    unsafe { core::slice::from_raw_parts_mut(chunks.as_mut_ptr().cast::<F64s<N>>(), n) }
}
