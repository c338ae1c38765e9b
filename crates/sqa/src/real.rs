//! The arithmetic of the kernels: `f64` (the default) or `f32` (opt-in `precision = "f32"`).
//!
//! Both kernels, scalar and lane, are generic over [`Real`], so that for either precision they
//! do the same operations in the same order and stay bit-identical to each other.
//!
//! Whatever the precision, a Metropolis decision is exactly `u < exp(-x)` with `u` the 52-bit
//! uniform of the attempt's draw and `exp` libm's in `f64`, for the `x = beta dE` the kernel
//! computed in its precision. The fast tests only decide where they are sure:
//! * `f64`: the degree-8 approximation with a relative band of `1e-9` ([`crate::metropolis`]);
//! * `f32`: a degree-5 approximation in `f32` (relative error below `1e-5`, a test checks it)
//!   against the 23-bit uniform `u23 <= u < u23 + 2^-23`, with a relative band of `3e-5`; so a
//!   probability below about `2^-23` always goes to libm, and tiny acceptance probabilities are
//!   not over-estimated by the short uniform.
//!
//! What `f32` changes is `dE` itself: fields accumulate in `f32` (relative rounding about
//! `6e-8` per accepted neighbour flip), and are recomputed (summed in `f64` from the kernel's
//! own `f32` couplings) every [`Real::REFRESH_EVERY`] steps so that the drift stays bounded.

use std::ops::{Add, Mul, Neg, Sub};

use crate::metropolis::{clamped_probability, sure_decision, uniform};

/// A kernel's floating-point type.
pub(crate) trait Real:
    Copy
    + Default
    + PartialOrd
    + Send
    + Sync
    + std::fmt::Debug
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
{
    /// 0.
    const ZERO: Self;
    /// 2.
    const TWO: Self;
    /// Steps between exact recomputations of the cached fields (`usize::MAX`: never).
    const REFRESH_EVERY: usize;
    /// Whether a thread's share and its last few reads use narrow lane blocks (see
    /// `lanes::NARROW`).
    const NARROW_BLOCKS: bool;

    /// Rounds an `f64` to this type.
    fn from_f64(x: f64) -> Self;

    /// Widens to `f64` (exact).
    fn to_f64(self) -> f64;

    /// `self * b + c` with one rounding.
    fn fused_mul_add(self, b: Self, c: Self) -> Self;

    /// The fast two-sided test of `u < exp(-x)` for `x > 0` from the attempt's draw:
    /// `(below, unsure)`; where `unsure`, libm decides. `FMA` only in code compiled with it.
    fn sure_decision<const FMA: bool>(bits: u64, x: Self) -> (bool, bool);
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const TWO: Self = 2.0;
    const REFRESH_EVERY: usize = usize::MAX;
    const NARROW_BLOCKS: bool = true;

    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x
    }

    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }

    #[inline(always)]
    fn fused_mul_add(self, b: Self, c: Self) -> Self {
        self.mul_add(b, c)
    }

    #[inline(always)]
    fn sure_decision<const FMA: bool>(bits: u64, x: Self) -> (bool, bool) {
        sure_decision(uniform(bits), clamped_probability::<FMA>(x))
    }
}

/// Relative half-width of the `f32` band (3 times the approximation's error bound).
const BAND_F32: f32 = 3e-5;

/// `2^-23`: the spacing of the 23-bit uniforms.
const ULP_23: f32 = 1.0 / 8_388_608.0;

/// `1.5 * 2^23`: adding it rounds a small `f32` to an integer in the low mantissa bits.
const ROUNDING_F32: f32 = 12_582_912.0;

impl Real for f32 {
    const ZERO: Self = 0.0;
    const TWO: Self = 2.0;
    const REFRESH_EVERY: usize = 16;
    const NARROW_BLOCKS: bool = false;

    #[inline(always)]
    fn from_f64(x: f64) -> Self {
        x as f32
    }

    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }

    #[inline(always)]
    fn fused_mul_add(self, b: Self, c: Self) -> Self {
        self.mul_add(b, c)
    }

    #[inline(always)]
    fn sure_decision<const FMA: bool>(bits: u64, x: Self) -> (bool, bool) {
        // The top 23 bits of the draw: u23 <= u < u23 + 2^-23 for the 52-bit u of the same bits.
        let u23 = f32::from_bits(0x3f80_0000 | (bits >> 41) as u32) - 1.0;
        // Above 80, exp(-x) < 2^-115 and only u23 = 0 can be below: it goes to libm (also for
        // x = +inf at kT = 0, where libm's answer is "never").
        let p = approx_exp_neg_f32::<FMA>(x.min(80.0));
        let below = u23 + ULP_23 < p * (1.0 - BAND_F32);
        let unsure = !below & (u23 < p * (1.0 + BAND_F32));
        (below, unsure)
    }
}

/// `a * b + c`, fused where the caller is compiled for FMA (`FMA = true`), else two roundings.
#[inline(always)]
pub(crate) fn mul_add<R: Real, const FMA: bool>(a: R, b: R, c: R) -> R {
    if FMA {
        a.fused_mul_add(b, c)
    } else {
        a * b + c
    }
}

/// `exp(-x)` for `0 <= x <= 80` in `f32`: `2^-k exp(-t)`, `|t| <= ln(2) / 2`, `exp(-t)` by its
/// degree-5 Taylor polynomial. Relative error below `1e-5`: truncation at most
/// `0.347^6 / 720 * e^0.347 < 3.4e-6`, and the rounding of `x log2(e)` in `f32` moves `t` by at
/// most half an ulp of 116 (`3.8e-6`), a relative `2.7e-6` in the result, plus a few roundings.
#[inline(always)]
pub(crate) fn approx_exp_neg_f32<const FMA: bool>(x: f32) -> f32 {
    let y = x * std::f32::consts::LOG2_E;
    let shifted = y + ROUNDING_F32;
    let k = shifted - ROUNDING_F32;
    let z = (k - y) * std::f32::consts::LN_2;
    let z2 = z * z;
    let p01 = 1.0 + z;
    let p23 = mul_add::<f32, FMA>(z, 1.0 / 6.0, 0.5);
    let p45 = mul_add::<f32, FMA>(z, 1.0 / 120.0, 1.0 / 24.0);
    let q = mul_add::<f32, FMA>(p23, z2, p01);
    let poly = mul_add::<f32, FMA>(p45, z2 * z2, q);
    let octaves = shifted.to_bits() & 0xff; // k, an integer in 0..=116
    f32::from_bits(0x3f80_0000u32.wrapping_sub(octaves << 23)) * poly
}

/// Whether an uphill move with `x = beta dE > 0` is accepted: exactly
/// `uniform(bits) < f64::exp(-x)`, whatever the precision of `x`.
#[inline(always)]
pub(crate) fn accepts<R: Real>(x: R, bits: u64) -> bool {
    let (below, unsure) = R::sure_decision::<false>(bits, x);
    if unsure {
        uniform(bits) < (-x.to_f64()).exp()
    } else {
        below
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_f32_approximation_is_within_its_error_bound() {
        let (mut worst, mut worst_fused): (f64, f64) = (0.0, 0.0);
        for k in 0..=800_000 {
            let x = k as f32 * 1e-4;
            let exact = (-f64::from(x)).exp();
            let rel = |p: f32| ((f64::from(p) - exact) / exact).abs();
            worst = worst.max(rel(approx_exp_neg_f32::<false>(x)));
            worst_fused = worst_fused.max(rel(approx_exp_neg_f32::<true>(x)));
        }
        assert!(
            worst < 1e-5 && worst_fused < 1e-5,
            "{worst:e} {worst_fused:e}"
        );
        assert!(
            worst > 1e-7,
            "the bound is tight enough to mean something: {worst:e}"
        );
    }

    #[test]
    fn f32_decisions_equal_libm_decisions_on_the_52_bit_uniform() {
        let mut accepted = 0;
        for (k, bits) in crate::metropolis::test_draws(2_000_000) {
            let x = (k % 9000) as f32 * 0.01 + 1e-6;
            let libm = uniform(bits) < (-f64::from(x)).exp();
            assert_eq!(accepts(x, bits), libm, "x = {x}, bits = {bits}");
            accepted += usize::from(libm);
        }
        assert!(accepted > 10_000);
        // Probabilities below 2^-23: the short uniform alone would accept u23 = 0 far too often.
        for x in [17.0f32, 20.0, 30.0, 60.0] {
            let p = (-f64::from(x)).exp();
            let k = (p * (1u64 << 52) as f64) as u64;
            for b in [0, 1, k.saturating_sub(1), k, k + 1, k + 2, 1 << 20] {
                let bits = b << 12;
                assert_eq!(accepts(x, bits), uniform(bits) < p, "x = {x}, k = {b}");
            }
        }
        assert!(!accepts(f32::INFINITY, 0));
        assert!(accepts(90.0f32, 0) && !accepts(90.0f32, 1 << 12));
    }
}
