//! The Metropolis acceptance test `u < exp(-x)`, fast, vectorisable, and with exactly libm's
//! answers.
//!
//! Most attempts of an anneal are uphill and need `exp(-x)`. [`approx_exp_neg`] evaluates it as
//! `2^-k exp(-t)` with `k = round(x log2 e)` and `|t| <= ln(2) / 2`, `exp(-t)` by its degree-8
//! Taylor polynomial in Estrin's form (a short dependency chain): truncation below
//! `0.347^9 / 9! * e^0.35 < 3e-10`, rounding far below that, so a relative error below `3e-10`,
//! checked by a test. Only when the uniform `u` falls within `1e-9` (relative) of the
//! approximation, about once in `10^9` uphill attempts, is libm's `exp` asked. So every decision
//! is the one `u < f64::exp(-x)` would make, whichever variant of the approximation ran (with
//! or without fused multiply-adds), and the scalar and lane kernels agree bit for bit.

/// `a * b + c`, fused where the caller is compiled for FMA (`FMA = true`), else two roundings.
#[inline(always)]
fn mul_add<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

/// Relative half-width of the band within which libm decides (over 3 times the error bound).
const BAND: f64 = 1e-9;

/// The uniform `u = k 2^-52` in [0, 1) of the top 52 bits of a generator output, built in the
/// mantissa (`1.k - 1`): exact, and vectorisable without an integer-to-float conversion.
#[inline(always)]
pub(crate) fn uniform(bits: u64) -> f64 {
    f64::from_bits(0x3ff0_0000_0000_0000 | (bits >> 12)) - 1.0
}

/// `1.5 * 2^52`: adding it rounds a small double to an integer held in the low mantissa bits.
pub(crate) const ROUNDING: f64 = 6_755_399_441_055_744.0;

/// `exp(-x)` for `0 <= x <= 37.5`, relative error below `3e-10`, without branches or calls.
/// `FMA = true` only in code compiled with the `fma` target feature.
#[inline(always)]
pub(crate) fn approx_exp_neg<const FMA: bool>(x: f64) -> f64 {
    let y = x * std::f64::consts::LOG2_E;
    let shifted = y + ROUNDING;
    let k = shifted - ROUNDING;
    let z = (k - y) * std::f64::consts::LN_2; // z = -t
    // sum_{i <= 8} z^i / i!, Estrin: pairs, then quadruples, then the z^8 term.
    let z2 = z * z;
    let z4 = z2 * z2;
    let p01 = 1.0 + z;
    let p23 = mul_add::<FMA>(z, 1.0 / 6.0, 0.5);
    let p45 = mul_add::<FMA>(z, 1.0 / 120.0, 1.0 / 24.0);
    let p67 = mul_add::<FMA>(z, 1.0 / 5040.0, 1.0 / 720.0);
    let q0 = mul_add::<FMA>(p23, z2, p01);
    let q1 = mul_add::<FMA>(p67, z2, p45);
    let q1 = mul_add::<FMA>(z4, 1.0 / 40320.0, q1);
    let poly = mul_add::<FMA>(q1, z4, q0);
    let octaves = shifted.to_bits() & 0xff; // k, an integer in 0..=55
    f64::from_bits(0x3ff0_0000_0000_0000 - (octaves << 52)) * poly
}

/// The two-sided test against the approximation `p`: `Some(decision)` when `u` is clearly
/// below or above it, `None` in the narrow band where libm must decide.
#[inline(always)]
pub(crate) fn sure_decision(u: f64, p: f64) -> (bool, bool) {
    let below = u < p * (1.0 - BAND);
    let unsure = !below & (u < p * (1.0 + BAND));
    (below, unsure)
}

/// `exp(-x)` approximated for any `x > 0`: evaluated at `min(x, 37.5)` (for `x > 37.5`,
/// `exp(-x) < 2^-52`, so only `u = 0` is below either value: the decision is unchanged), and 0
/// for `x >= 745` or `+inf` (`kT = 0`), where libm's `exp(-x)` is 0 and nothing is accepted.
#[inline(always)]
pub(crate) fn clamped_probability<const FMA: bool>(x: f64) -> f64 {
    let p = approx_exp_neg::<FMA>(x.min(37.5));
    if x < 745.0 { p } else { 0.0 }
}

/// `count` pseudo-random words from a fixed LCG with their index, for the decision tests.
#[cfg(test)]
pub(crate) fn test_draws(count: u64) -> impl Iterator<Item = (u64, u64)> {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    (0..count).map(move |k| {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (k, state)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::accepts;

    #[test]
    fn approximation_is_within_its_error_bound() {
        let (mut worst, mut worst_fused): (f64, f64) = (0.0, 0.0);
        for k in 0..=375_000 {
            let x = k as f64 * 1e-4;
            let exact = (-x).exp();
            worst = worst.max(((approx_exp_neg::<false>(x) - exact) / exact).abs());
            worst_fused = worst_fused.max(((approx_exp_neg::<true>(x) - exact) / exact).abs());
        }
        assert!(
            worst < 3e-10 && worst_fused < 3e-10,
            "worst relative errors {worst:e}, {worst_fused:e}"
        );
        assert!(
            worst > 1e-12,
            "the bound is tight enough to be meaningful: {worst:e}"
        );
    }

    #[test]
    fn decisions_equal_libm_decisions() {
        let mut accepted = 0;
        for (k, bits) in test_draws(2_000_000) {
            let x = (k % 4000) as f64 * 0.01 + 1e-9;
            let libm = uniform(bits) < (-x).exp();
            assert_eq!(accepts(x, bits), libm, "x = {x}, bits = {bits}");
            accepted += usize::from(libm);
        }
        assert!(accepted > 10_000);
        // Right at the boundary, where the band hands the decision to libm.
        for x in [0.1f64, 1.0, 7.3, 30.0] {
            let p = (-x).exp();
            let k = (p * (1u64 << 52) as f64) as u64;
            for b in k.saturating_sub(2)..k + 2 {
                let bits = b << 12;
                assert_eq!(accepts(x, bits), uniform(bits) < p, "x = {x}, k = {b}");
            }
        }
        assert_eq!(uniform(u64::MAX), 1.0 - f64::EPSILON);
        assert!(!accepts(f64::INFINITY, 0) && !accepts(800.0f64, 0));
        assert!(accepts(40.0, 0) && !accepts(40.0, 1 << 12) && accepts(40.0, (1 << 12) - 1));
    }
}
