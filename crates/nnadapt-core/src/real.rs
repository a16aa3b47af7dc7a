//! The number type of the bodies that run one trajectory or several at once
//! (docs/performance.md, "Trajectories in lanes"): [`Real`] is `f64` (one lane,
//! the scalar path) or [`F64x4`] (four independent trajectories, one per lane).
//!
//! Every operation is the IEEE operation of f64 applied lane by lane, in the
//! same order, and Rust never contracts a·b + c into a fused multiply-add, so
//! lane k of an `F64x4` body gives the same bits as the `f64` body run on
//! trajectory k alone. Branches become masks and [`Real::select`]; a rare slow
//! path (a far-from-centres guard, a bisection) runs lane by lane on the
//! scalar code. The elementary functions over these types are in [`crate::fastmath`]
//! ([`crate::fastmath::Elementary`]), the sums in [`crate::lanes`] ([`crate::lanes::LaneReal`]).

use core::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

/// A comparison's result: `bool` for one lane, [`M4`] for four.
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

/// Four f64 lanes: four trajectories. Plain arrays, lane by lane: the compiler
/// turns each operation into one AVX2 instruction where the caller is compiled for it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(transparent)]
pub struct F64x4(pub [f64; 4]);

/// Four lanes' comparison results: all bits set (true) or none (false) per lane, the
/// form AVX2's compares write and its blends read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(transparent)]
pub struct M4(pub [u64; 4]);

#[inline(always)]
fn m(b: bool) -> u64 {
    (b as u64).wrapping_neg()
}

macro_rules! lanewise {
    ($a:expr, $b:expr, |$x:ident, $y:ident| $e:expr) => {{
        let (a, b) = ($a, $b);
        [
            {
                let ($x, $y) = (a[0], b[0]);
                $e
            },
            {
                let ($x, $y) = (a[1], b[1]);
                $e
            },
            {
                let ($x, $y) = (a[2], b[2]);
                $e
            },
            {
                let ($x, $y) = (a[3], b[3]);
                $e
            },
        ]
    }};
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt, $atr:ident, $af:ident) => {
        impl $tr for F64x4 {
            type Output = F64x4;
            #[inline(always)]
            fn $f(self, o: F64x4) -> F64x4 {
                F64x4(lanewise!(self.0, o.0, |x, y| x $op y))
            }
        }
        impl $atr for F64x4 {
            #[inline(always)]
            fn $af(&mut self, o: F64x4) {
                *self = *self $op o;
            }
        }
    };
}
binop!(Add, add, +, AddAssign, add_assign);
binop!(Sub, sub, -, SubAssign, sub_assign);
binop!(Mul, mul, *, MulAssign, mul_assign);

impl Div for F64x4 {
    type Output = F64x4;
    #[inline(always)]
    fn div(self, o: F64x4) -> F64x4 {
        F64x4(lanewise!(self.0, o.0, |x, y| x / y))
    }
}

impl Neg for F64x4 {
    type Output = F64x4;
    #[inline(always)]
    fn neg(self) -> F64x4 {
        F64x4(self.0.map(|x| -x))
    }
}

impl BitAnd for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitand(self, o: M4) -> M4 {
        M4(lanewise!(self.0, o.0, |x, y| x & y))
    }
}
impl BitOr for M4 {
    type Output = M4;
    #[inline(always)]
    fn bitor(self, o: M4) -> M4 {
        M4(lanewise!(self.0, o.0, |x, y| x | y))
    }
}
impl Not for M4 {
    type Output = M4;
    #[inline(always)]
    fn not(self) -> M4 {
        M4(lanewise!(self.0, self.0, |x, _y| !x))
    }
}

impl Mask for M4 {
    #[inline(always)]
    fn test(self, k: usize) -> bool {
        self.0[k] != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        ((self.0[0] | self.0[1]) | (self.0[2] | self.0[3])) != 0
    }
    #[inline(always)]
    fn all(self) -> bool {
        ((self.0[0] & self.0[1]) & (self.0[2] & self.0[3])) != 0
    }
}

impl Real for F64x4 {
    type Mask = M4;
    const LANES: usize = 4;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        F64x4([x; 4])
    }
    #[inline(always)]
    fn lane(self, k: usize) -> f64 {
        self.0[k]
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        F64x4([f(0), f(1), f(2), f(3)])
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        F64x4(self.0.map(f))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F64x4(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F64x4(self.0.map(f64::abs))
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        F64x4(lanewise!(self.0, o.0, |x, y| x.max(y)))
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        F64x4(lanewise!(self.0, o.0, |x, y| x.min(y)))
    }
    #[inline(always)]
    fn clamp(self, lo: f64, hi: f64) -> Self {
        F64x4(self.0.map(|x| x.clamp(lo, hi)))
    }
    #[inline(always)]
    fn lt(self, o: Self) -> M4 {
        M4(lanewise!(self.0, o.0, |x, y| m(x < y)))
    }
    #[inline(always)]
    fn le(self, o: Self) -> M4 {
        M4(lanewise!(self.0, o.0, |x, y| m(x <= y)))
    }
    #[inline(always)]
    fn gt(self, o: Self) -> M4 {
        M4(lanewise!(self.0, o.0, |x, y| m(x > y)))
    }
    #[inline(always)]
    fn ge(self, o: Self) -> M4 {
        M4(lanewise!(self.0, o.0, |x, y| m(x >= y)))
    }
    #[inline(always)]
    fn is_finite(self) -> M4 {
        M4(lanewise!(self.0, self.0, |x, _y| m(x.is_finite())))
    }
    #[inline(always)]
    fn select(mask: M4, a: Self, b: Self) -> Self {
        // Bitwise, so that it compiles to a blend, not to branches.
        let pick = |k: usize| f64::from_bits((a.0[k].to_bits() & mask.0[k]) | (b.0[k].to_bits() & !mask.0[k]));
        F64x4([pick(0), pick(1), pick(2), pick(3)])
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

/// A slice of 4n f64 seen as n `F64x4` (element j of lane k at 4j + k): the
/// packed layout of four trajectories' vectors.
#[inline(always)]
pub fn as_x4(v: &[f64]) -> &[F64x4] {
    let (chunks, rest) = v.as_chunks::<4>();
    debug_assert!(rest.is_empty());
    // SAFETY: F64x4 is repr(transparent) over [f64; 4].
    unsafe { core::slice::from_raw_parts(chunks.as_ptr().cast::<F64x4>(), chunks.len()) }
}

/// [`as_x4`], mutable.
#[inline(always)]
pub fn as_x4_mut(v: &mut [f64]) -> &mut [F64x4] {
    let (chunks, rest) = v.as_chunks_mut::<4>();
    debug_assert!(rest.is_empty());
    let n = chunks.len();
    // SAFETY: F64x4 is repr(transparent) over [f64; 4].
    unsafe { core::slice::from_raw_parts_mut(chunks.as_mut_ptr().cast::<F64x4>(), n) }
}
