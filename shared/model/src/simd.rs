//! Four `f64` lanes in one register: the vector the lanes' hottest functions are written in
//! (`batch`'s tension distribution, `fuzzy`'s inference).
//!
//! Why not arrays of lanes there: the compiler vectorises a loop over a group's 16 lanes four
//! registers at a time, so every intermediate quantity takes four of AVX2's sixteen registers
//! and goes to the stack between the loops (`CHANGELOG.md`'s lab notebook, "Four lanes in a register"); on
//! arrays of four it falls back to scalar code. Written in [`F4`], a function keeps four
//! lanes' intermediates in registers and loops over a group's quarters.
//!
//! Every operation is the IEEE one of the scalar code (`+ - * /`, `sqrt` and `mul_add`
//! correctly rounded, `abs` and negation on the sign bit, comparisons ordered, `clamp` as
//! `f64::clamp` with NaN passed through), so a lane's bits are the scalar code's. With AVX2 and
//! FMA (the workspace builds for x86-64-v3) it is one `__m256d`; elsewhere four `f64`s, the
//! same bits for about 1.45 times the instructions (the compiler makes scalar code of them:
//! 7.66 against 5.31 million an episode of the paper's plant, measured with FMA in hardware;
//! without it `mul_add` is a call to libm, slower still). The tests hold both forms to the
//! scalar operations.

/// Lanes in an [`F4`].
pub(crate) const WIDTH: usize = 4;

/// What both forms build on their own operations: `clamp`, the sliding term's sign, a
/// mask into truth values, the mask operators.
macro_rules! derived {
    () => {
        impl F4 {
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

        // The operator traits through the inherent methods, so that both forms read the same.
        impl std::ops::BitAnd for M4 {
            type Output = M4;
            #[inline(always)]
            fn bitand(self, o: M4) -> M4 {
                self.and(o)
            }
        }
        impl std::ops::BitOr for M4 {
            type Output = M4;
            #[inline(always)]
            fn bitor(self, o: M4) -> M4 {
                self.or(o)
            }
        }
        impl std::ops::Not for M4 {
            type Output = M4;
            #[inline(always)]
            fn not(self) -> M4 {
                M4::not(self)
            }
        }
    };
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
mod avx {
    use super::WIDTH;
    use std::arch::x86_64::*;

    /// Four lanes of `f64`.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct F4(pub(super) __m256d);

    /// Four lanes' truth values (all ones or all zeros per lane).
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct M4(pub(super) __m256d);

    // SAFETY (every `unsafe` below): the intrinsics need AVX, AVX2 (the 64-bit integer lanes of
    // `pow2_of_shifted`) and FMA (`mul_add`), which this module is compiled only with; loads and stores go through slices whose bounds are checked
    // first.
    impl F4 {
        #[inline(always)]
        pub(crate) fn splat(x: f64) -> Self {
            Self(unsafe { _mm256_set1_pd(x) })
        }
        /// Lanes `at..at + 4` of `x`.
        #[inline(always)]
        pub(crate) fn load(x: &[f64], at: usize) -> Self {
            let x = &x[at..at + 4];
            Self(unsafe { _mm256_loadu_pd(x.as_ptr()) })
        }
        /// Into lanes `at..at + 4` of `x`.
        #[inline(always)]
        pub(crate) fn store(self, x: &mut [f64], at: usize) {
            let x = &mut x[at..at + 4];
            unsafe { _mm256_storeu_pd(x.as_mut_ptr(), self.0) }
        }
        /// Lane 0.
        #[inline(always)]
        pub(crate) fn first(self) -> f64 {
            unsafe { _mm256_cvtsd_f64(self.0) }
        }
        #[inline(always)]
        pub(crate) fn sqrt(self) -> Self {
            Self(unsafe { _mm256_sqrt_pd(self.0) })
        }
        /// `self * m + a` rounded once, as `f64::mul_add`.
        #[inline(always)]
        pub(crate) fn mul_add(self, m: Self, a: Self) -> Self {
            Self(unsafe { _mm256_fmadd_pd(self.0, m.0, a.0) })
        }
        #[inline(always)]
        pub(crate) fn abs(self) -> Self {
            Self(unsafe { _mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0) })
        }
        #[inline(always)]
        pub(crate) fn lt(self, o: Self) -> M4 {
            M4(unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        pub(crate) fn gt(self, o: Self) -> M4 {
            M4(unsafe { _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        pub(crate) fn le(self, o: Self) -> M4 {
            M4(unsafe { _mm256_cmp_pd::<_CMP_LE_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        pub(crate) fn ge(self, o: Self) -> M4 {
            M4(unsafe { _mm256_cmp_pd::<_CMP_GE_OQ>(self.0, o.0) })
        }
        #[inline(always)]
        pub(crate) fn is_nan(self) -> M4 {
            M4(unsafe { _mm256_cmp_pd::<_CMP_UNORD_Q>(self.0, self.0) })
        }
        /// `2^k` for lanes holding `k + 1.5 * 2^52` (`exp`'s shifter trick): the low bits of
        /// the number are `k`, put into the exponent field.
        #[inline(always)]
        pub(crate) fn pow2_of_shifted(self, shifter: f64) -> Self {
            unsafe {
                let k = _mm256_sub_epi64(
                    _mm256_castpd_si256(self.0),
                    _mm256_set1_epi64x(shifter.to_bits() as i64),
                );
                let e = _mm256_slli_epi64::<52>(_mm256_add_epi64(k, _mm256_set1_epi64x(1023)));
                Self(_mm256_castsi256_pd(e))
            }
        }
    }

    impl M4 {
        /// Every lane true.
        #[inline(always)]
        pub(crate) fn all() -> Self {
            Self(unsafe { _mm256_castsi256_pd(_mm256_set1_epi64x(-1)) })
        }
        #[inline(always)]
        pub(crate) fn select(self, t: F4, f: F4) -> F4 {
            F4(unsafe { _mm256_blendv_pd(f.0, t.0, self.0) })
        }
        /// Lane `i` in bit `i`.
        #[inline(always)]
        pub(crate) fn bits(self) -> u32 {
            (unsafe { _mm256_movemask_pd(self.0) }) as u32
        }
        #[inline(always)]
        pub(crate) fn and(self, o: Self) -> Self {
            Self(unsafe { _mm256_and_pd(self.0, o.0) })
        }
        #[inline(always)]
        pub(crate) fn or(self, o: Self) -> Self {
            Self(unsafe { _mm256_or_pd(self.0, o.0) })
        }
        #[inline(always)]
        pub(crate) fn not(self) -> Self {
            Self(unsafe { _mm256_xor_pd(self.0, _mm256_castsi256_pd(_mm256_set1_epi64x(-1))) })
        }
    }

    macro_rules! binary {
        ($trait:ident, $f:ident, $intrinsic:ident) => {
            impl std::ops::$trait for F4 {
                type Output = F4;
                #[inline(always)]
                fn $f(self, o: F4) -> F4 {
                    F4(unsafe { $intrinsic(self.0, o.0) })
                }
            }
        };
    }
    binary!(Add, add, _mm256_add_pd);
    binary!(Sub, sub, _mm256_sub_pd);
    binary!(Mul, mul, _mm256_mul_pd);
    binary!(Div, div, _mm256_div_pd);

    impl std::ops::Neg for F4 {
        type Output = F4;
        #[inline(always)]
        fn neg(self) -> F4 {
            F4(unsafe { _mm256_xor_pd(self.0, _mm256_set1_pd(-0.0)) })
        }
    }

    derived!();
}

// Compiled everywhere, so that the tests compare it with the AVX one where that is used.
#[cfg_attr(
    all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"),
    allow(dead_code)
)]
mod portable {
    use super::WIDTH;
    /// Four lanes of `f64`.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct F4(pub(super) [f64; 4]);

    /// Four lanes' truth values.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct M4(pub(super) [bool; 4]);

    impl F4 {
        #[inline(always)]
        fn map(self, f: impl Fn(f64) -> f64) -> Self {
            Self(self.0.map(f))
        }
        #[inline(always)]
        fn test(self, o: Self, f: impl Fn(f64, f64) -> bool) -> M4 {
            M4(std::array::from_fn(|l| f(self.0[l], o.0[l])))
        }
        #[inline(always)]
        pub(crate) fn splat(x: f64) -> Self {
            Self([x; 4])
        }
        /// Lanes `at..at + 4` of `x`.
        #[inline(always)]
        pub(crate) fn load(x: &[f64], at: usize) -> Self {
            Self(std::array::from_fn(|l| x[at + l]))
        }
        /// Into lanes `at..at + 4` of `x`.
        #[inline(always)]
        pub(crate) fn store(self, x: &mut [f64], at: usize) {
            x[at..at + 4].copy_from_slice(&self.0);
        }
        /// Lane 0.
        #[inline(always)]
        pub(crate) fn first(self) -> f64 {
            self.0[0]
        }
        #[inline(always)]
        pub(crate) fn sqrt(self) -> Self {
            self.map(f64::sqrt)
        }
        /// `self * m + a` rounded once, as `f64::mul_add`.
        #[inline(always)]
        pub(crate) fn mul_add(self, m: Self, a: Self) -> Self {
            Self(std::array::from_fn(|l| self.0[l].mul_add(m.0[l], a.0[l])))
        }
        #[inline(always)]
        pub(crate) fn abs(self) -> Self {
            self.map(f64::abs)
        }
        #[inline(always)]
        pub(crate) fn lt(self, o: Self) -> M4 {
            self.test(o, |a, b| a < b)
        }
        #[inline(always)]
        pub(crate) fn gt(self, o: Self) -> M4 {
            self.test(o, |a, b| a > b)
        }
        #[inline(always)]
        pub(crate) fn le(self, o: Self) -> M4 {
            self.test(o, |a, b| a <= b)
        }
        #[inline(always)]
        pub(crate) fn ge(self, o: Self) -> M4 {
            self.test(o, |a, b| a >= b)
        }
        #[inline(always)]
        pub(crate) fn is_nan(self) -> M4 {
            self.test(self, |a, _| a.is_nan())
        }
        /// `2^k` for lanes holding `k + 1.5 * 2^52` (`exp`'s shifter trick).
        #[inline(always)]
        pub(crate) fn pow2_of_shifted(self, shifter: f64) -> Self {
            self.map(|t| f64::from_bits(t.to_bits().wrapping_sub(shifter.to_bits()).wrapping_add(1023) << 52))
        }
    }

    impl M4 {
        /// Every lane true.
        #[inline(always)]
        pub(crate) fn all() -> Self {
            Self([true; 4])
        }
        #[inline(always)]
        pub(crate) fn select(self, t: F4, f: F4) -> F4 {
            F4(std::array::from_fn(|l| if self.0[l] { t.0[l] } else { f.0[l] }))
        }
        /// Lane `i` in bit `i`.
        #[inline(always)]
        pub(crate) fn bits(self) -> u32 {
            (0..4).map(|l| u32::from(self.0[l]) << l).sum()
        }
        #[inline(always)]
        pub(crate) fn and(self, o: Self) -> Self {
            Self(std::array::from_fn(|l| self.0[l] & o.0[l]))
        }
        #[inline(always)]
        pub(crate) fn or(self, o: Self) -> Self {
            Self(std::array::from_fn(|l| self.0[l] | o.0[l]))
        }
        #[inline(always)]
        pub(crate) fn not(self) -> Self {
            Self(self.0.map(|b| !b))
        }
    }

    macro_rules! binary {
        ($trait:ident, $f:ident, $op:tt) => {
            impl std::ops::$trait for F4 {
                type Output = F4;
                #[inline(always)]
                fn $f(self, o: F4) -> F4 {
                    F4(std::array::from_fn(|l| self.0[l] $op o.0[l]))
                }
            }
        };
    }
    binary!(Add, add, +);
    binary!(Sub, sub, -);
    binary!(Mul, mul, *);
    binary!(Div, div, /);

    impl std::ops::Neg for F4 {
        type Output = F4;
        #[inline(always)]
        fn neg(self) -> F4 {
            self.map(|x| -x)
        }
    }

    derived!();
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
pub(crate) use avx::{F4, M4};
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma")))]
pub(crate) use portable::{F4, M4};

#[cfg(test)]
mod tests {
    /// Every operation of a form against the scalar one, bit by bit, on ordinary numbers, signed
    /// zeros, NaN and infinities.
    macro_rules! gives_the_scalar_bits {
        ($name:ident, $form:ident) => {
            #[test]
            fn $name() {
                use super::$form::{F4, M4};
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
                        (x.lt(y) | (x.ge(y) & !x.is_nan())).store(&mut got, 0);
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
        };
    }

    #[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma"))]
    gives_the_scalar_bits!(the_avx_form_gives_the_scalar_bits, avx);
    gives_the_scalar_bits!(the_portable_form_gives_the_scalar_bits, portable);
}
