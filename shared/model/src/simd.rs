//! Four `f64` lanes in one register: the vector the lanes' hottest functions are written in
//! (`batch`'s tension distribution, `fuzzy`'s inference), over `wide::f64x4`.
//!
//! Why not arrays of lanes there: the compiler vectorises a loop over a group's 16 lanes four
//! registers at a time, so every intermediate quantity takes four of AVX2's sixteen registers
//! and goes to the stack between the loops (`CHANGELOG.md`'s lab notebook, "Four lanes in a
//! register"); on arrays of four it falls back to scalar code (the portable form this module
//! had before `wide`, arrays of four `f64`: 1.45 times the instructions, 7.66 against 5.31
//! million an episode of the paper's plant). Written in [`F4`], a function
//! keeps four lanes' intermediates in registers and loops over a group's quarters.
//!
//! Every operation is the IEEE one of the scalar code (`+ - * /`, `sqrt` and `mul_add`
//! correctly rounded, `abs` and negation on the sign bit, comparisons ordered, `clamp` as
//! `f64::clamp` with NaN passed through), so a lane's bits are the scalar code's; the test
//! holds every one to the scalar operation. `wide` gives one `__m256d` where the build has AVX
//! (the workspace builds for x86-64-v3) and narrower vectors or plain `f64`s elsewhere. This
//! module adds what the tick needs on top: negation on the sign bit (`wide`'s is `0 - x`,
//! which gives +0 for +0, not -0, and leaves a NaN's sign), `mul_add` rounded once also without FMA in hardware (`wide`'s
//! rounds twice there), `clamp` and the sliding term's sign as the scalar code has them, and
//! the masks as a type of their own.

use wide::{CmpGt, CmpLe, CmpLt, f64x4, i64x4};

/// Lanes in an [`F4`].
pub(crate) const WIDTH: usize = 4;

/// Four lanes of `f64`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct F4(f64x4);

/// Four lanes' truth values (all ones or all zeros per lane).
#[derive(Clone, Copy, Debug)]
pub(crate) struct M4(f64x4);

impl F4 {
    #[inline(always)]
    pub(crate) fn splat(x: f64) -> Self {
        Self(f64x4::splat(x))
    }
    /// Lanes `at..at + 4` of `x`.
    #[inline(always)]
    pub(crate) fn load(x: &[f64], at: usize) -> Self {
        let x = &x[at..at + WIDTH];
        Self(f64x4::new([x[0], x[1], x[2], x[3]]))
    }
    /// Into lanes `at..at + 4` of `x`.
    #[inline(always)]
    pub(crate) fn store(self, x: &mut [f64], at: usize) {
        x[at..at + WIDTH].copy_from_slice(self.0.as_array_ref());
    }
    /// Lane 0.
    #[inline(always)]
    pub(crate) fn first(self) -> f64 {
        self.0.as_array_ref()[0]
    }
    #[inline(always)]
    pub(crate) fn sqrt(self) -> Self {
        Self(self.0.sqrt())
    }
    /// `self * m + a` rounded once, as `f64::mul_add`.
    #[inline(always)]
    pub(crate) fn mul_add(self, m: Self, a: Self) -> Self {
        #[cfg(target_feature = "fma")]
        return Self(self.0.mul_add(m.0, a.0));
        #[cfg(not(target_feature = "fma"))]
        {
            let (x, m, a) = (self.0.as_array_ref(), m.0.as_array_ref(), a.0.as_array_ref());
            Self(f64x4::new(std::array::from_fn(|l| x[l].mul_add(m[l], a[l]))))
        }
    }
    #[inline(always)]
    pub(crate) fn abs(self) -> Self {
        Self(self.0.abs())
    }
    #[inline(always)]
    pub(crate) fn lt(self, o: Self) -> M4 {
        M4(self.0.cmp_lt(o.0))
    }
    #[inline(always)]
    pub(crate) fn gt(self, o: Self) -> M4 {
        M4(self.0.cmp_gt(o.0))
    }
    #[inline(always)]
    pub(crate) fn le(self, o: Self) -> M4 {
        M4(self.0.cmp_le(o.0))
    }
    #[inline(always)]
    pub(crate) fn is_nan(self) -> M4 {
        M4(self.0.is_nan())
    }
    /// `2^k` for lanes holding `k + 1.5 * 2^52` (`exp`'s shifter trick): the low bits of
    /// the number are `k`, put into the exponent field.
    #[inline(always)]
    pub(crate) fn pow2_of_shifted(self, shifter: f64) -> Self {
        let k = bytemuck::cast::<f64x4, i64x4>(self.0) - i64x4::splat(shifter.to_bits() as i64);
        Self(bytemuck::cast((k + i64x4::splat(1023)) << 52))
    }
    /// `f64::clamp` lane by lane (without its check that `lo <= hi`): below `lo` gives `lo`,
    /// above `hi` gives `hi`, NaN stays NaN.
    #[inline(always)]
    pub(crate) fn clamp(self, lo: Self, hi: Self) -> Self {
        let x = self.lt(lo).select(lo, self);
        x.gt(hi).select(hi, x)
    }
    /// The sliding term's sign: 1 above zero, -1 below, 0 at zero and for NaN.
    #[inline(always)]
    pub(crate) fn sign_or_zero(self) -> Self {
        let zero = F4::splat(0.0);
        let positive = self.gt(zero).select(F4::splat(1.0), zero);
        self.lt(zero).select(F4::splat(-1.0), positive)
    }
}

impl M4 {
    /// Every lane true.
    #[inline(always)]
    pub(crate) fn all() -> Self {
        Self(f64x4::splat(f64::from_bits(u64::MAX)))
    }
    /// `t` where true, `f` where false.
    #[inline(always)]
    pub(crate) fn select(self, t: F4, f: F4) -> F4 {
        F4(self.0.blend(t.0, f.0))
    }
    /// Lane `i` in bit `i`.
    #[inline(always)]
    pub(crate) fn bits(self) -> u32 {
        self.0.move_mask() as u32
    }
    /// Lane `l` of the mask into `out[at + l]`.
    #[inline(always)]
    pub(crate) fn store(self, out: &mut [bool], at: usize) {
        // The four truth values of every mask, looked up: a load and a store of four bytes.
        const SPREAD: [[bool; WIDTH]; 1 << WIDTH] = {
            let mut table = [[false; WIDTH]; 1 << WIDTH];
            let mut bits = 0;
            while bits < 1 << WIDTH {
                let mut l = 0;
                while l < WIDTH {
                    table[bits][l] = bits >> l & 1 == 1;
                    l += 1;
                }
                bits += 1;
            }
            table
        };
        out[at..at + WIDTH].copy_from_slice(&SPREAD[self.bits() as usize & ((1 << WIDTH) - 1)]);
    }
}

macro_rules! binary {
    ($type:ident, $trait:ident, $f:ident, $op:tt) => {
        impl std::ops::$trait for $type {
            type Output = $type;
            #[inline(always)]
            fn $f(self, o: $type) -> $type {
                $type(self.0 $op o.0)
            }
        }
    };
}
binary!(F4, Add, add, +);
binary!(F4, Sub, sub, -);
binary!(F4, Mul, mul, *);
binary!(F4, Div, div, /);
binary!(M4, BitAnd, bitand, &);
binary!(M4, BitOr, bitor, |);

impl std::ops::Neg for F4 {
    type Output = F4;
    #[inline(always)]
    fn neg(self) -> F4 {
        F4(self.0 ^ f64x4::splat(-0.0))
    }
}

impl std::ops::Not for M4 {
    type Output = M4;
    #[inline(always)]
    fn not(self) -> M4 {
        M4(self.0 ^ M4::all().0)
    }
}

#[cfg(test)]
mod tests {
    use super::{F4, M4};

    /// Every operation against the scalar one, bit by bit, on ordinary numbers, signed zeros,
    /// NaN and infinities.
    #[test]
    fn every_operation_gives_the_scalar_bits() {
        let lanes = |x: F4| {
            let mut out = [0.0; 4];
            x.store(&mut out, 0);
            out
        };
        let cases = [
            [1.5, -0.0, f64::NAN, 3e-300],
            [-2.25, 0.0, 7.0, f64::INFINITY],
            [1.0 / 3.0, -1e300, -0.5, f64::NEG_INFINITY],
        ];
        let same = |v: F4, f: &dyn Fn(usize) -> f64| {
            for (l, x) in lanes(v).into_iter().enumerate() {
                assert_eq!(x.to_bits(), f(l).to_bits(), "lane {l}");
            }
        };
        for a in cases {
            for b in cases {
                let (x, y) = (F4::load(&a, 0), F4::load(&b, 0));
                same(x + y, &|l| a[l] + b[l]);
                same(x - y, &|l| a[l] - b[l]);
                same(x * y, &|l| a[l] * b[l]);
                same(x / y, &|l| a[l] / b[l]);
                same(-x, &|l| -a[l]);
                same(x.abs(), &|l| a[l].abs());
                same(x.sqrt(), &|l| a[l].sqrt());
                same(x.mul_add(y, x), &|l| a[l].mul_add(b[l], a[l]));
                same(x.sign_or_zero(), &|l| {
                    if a[l] > 0.0 {
                        1.0
                    } else if a[l] < 0.0 {
                        -1.0
                    } else {
                        0.0
                    }
                });
                let (lo, hi) = (F4::splat(-1.0), F4::splat(1.0));
                same(x.clamp(lo, hi), &|l| a[l].clamp(-1.0, 1.0));
                let mut got = [false; 4];
                (x.lt(y) | (y.le(x) & !x.is_nan())).store(&mut got, 0);
                let want = |l: usize| a[l] < b[l] || (a[l] >= b[l] && !a[l].is_nan());
                assert_eq!(got, std::array::from_fn(want));
                (x.le(y) & !y.is_nan() | x.gt(y)).store(&mut got, 0);
                assert_eq!(
                    got,
                    std::array::from_fn(|l| (a[l] <= b[l] && !b[l].is_nan()) || a[l] > b[l])
                );
            }
        }
        assert_eq!(F4::load(&[2.5, 0.0, 0.0, 0.0], 0).first(), 2.5);
        let mut got = [false; 4];
        M4::all().store(&mut got, 0);
        assert_eq!(got, [true; 4]);
        let shifter = 6_755_399_441_055_744.0;
        let shifted = F4::load(&[-3.0, 0.0, 5.0, 1000.0], 0) + F4::splat(shifter);
        same(shifted.pow2_of_shifted(shifter), &|l| {
            [0.125, 1.0, 32.0, 2f64.powi(1000)][l]
        });
    }
}
