//! The number the tick is written in: `f64` for one episode, [`F4`] for four lanes of a
//! candidates' group (`batch`). An equation written once over [`Real`] is the scalar code's
//! and the lanes' alike, with the same bits in every lane: each operation is the IEEE one of
//! `f64` (`simd`'s promise), and a branch of the scalar code is a [`Real::Mask`] here, which a
//! scalar caller turns back into its `if` and a lane caller keeps per lane.

use crate::simd::{F4, M4};
use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

/// A number type of the tick: `f64`, or four lanes of it.
pub(crate) trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// A truth value per lane: `bool` for `f64`.
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask> + Not<Output = Self::Mask>;

    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    fn sqrt(self) -> Self;
    fn abs(self) -> Self;
    fn is_nan(self) -> Self::Mask;
    /// Neither infinite nor NaN.
    fn is_finite(self) -> Self::Mask;
    /// `f64::clamp` (bounds not NaN, `lo <= hi`): NaN stays NaN.
    fn clamp(self, lo: Self, hi: Self) -> Self;
    /// 1 above zero, -1 below, 0 at zero and for NaN (`signum` gives 1 for +0).
    fn sign_or_zero(self) -> Self;
    /// `signum` but 0 at zero: 1 above zero, -1 below, 0 at zero, NaN for NaN (friction's sign).
    fn signum_or_zero(self) -> Self;
    fn le(self, o: Self) -> Self::Mask;
    fn lt(self, o: Self) -> Self::Mask;
}

impl Real for f64 {
    type Mask = bool;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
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
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        f64::clamp(self, lo, hi)
    }
    #[inline(always)]
    fn sign_or_zero(self) -> Self {
        if self > 0.0 {
            1.0
        } else if self < 0.0 {
            -1.0
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn signum_or_zero(self) -> Self {
        if self == 0.0 { 0.0 } else { self.signum() }
    }
    #[inline(always)]
    fn le(self, o: Self) -> bool {
        self <= o
    }
    #[inline(always)]
    fn lt(self, o: Self) -> bool {
        self < o
    }
}

impl Real for F4 {
    type Mask = M4;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        F4::splat(x)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F4::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        F4::abs(self)
    }
    #[inline(always)]
    fn is_nan(self) -> M4 {
        F4::is_nan(self)
    }
    #[inline(always)]
    fn is_finite(self) -> M4 {
        self.abs().lt(F4::splat(f64::INFINITY))
    }
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        F4::clamp(self, lo, hi)
    }
    #[inline(always)]
    fn sign_or_zero(self) -> Self {
        F4::sign_or_zero(self)
    }
    #[inline(always)]
    fn signum_or_zero(self) -> Self {
        self.is_nan().select(F4::splat(f64::NAN), F4::sign_or_zero(self))
    }
    #[inline(always)]
    fn le(self, o: Self) -> M4 {
        F4::le(self, o)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> M4 {
        F4::lt(self, o)
    }
}

#[cfg(test)]
mod tests {
    use super::Real;
    use crate::simd::F4;

    /// The sign functions and the finiteness test in four lanes give the scalar ones' answers, signed
    /// zeros, infinities and NaN included.
    #[test]
    fn the_signs_in_lanes_are_the_scalar_signs() {
        let x = [2.5, -0.0, f64::NAN, -3e-300];
        for (lanes, scalar) in [
            (Real::sign_or_zero as fn(F4) -> F4, Real::sign_or_zero as fn(f64) -> f64),
            (Real::signum_or_zero, Real::signum_or_zero),
        ] {
            let mut got = [0.0; 4];
            lanes(F4::load(&x, 0)).store(&mut got, 0);
            assert_eq!(got.map(f64::to_bits), x.map(|x| scalar(x).to_bits()));
        }
        let odd = [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -0.0];
        for x in [x, odd] {
            let mut finite = [false; 4];
            Real::is_finite(F4::load(&x, 0)).store(&mut finite, 0);
            assert_eq!(finite, x.map(f64::is_finite), "{x:?}");
        }
        assert_eq!(f64::signum_or_zero(-0.0).to_bits(), 0.0f64.to_bits());
        assert!(f64::signum_or_zero(f64::NAN).is_nan());
    }
}
