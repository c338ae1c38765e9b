//! The Metropolis acceptance test `u < exp(-x)`, fast, vectorisable, and with exactly libm's
//! answers.
//!
//! Most attempts of an anneal are uphill and need `exp(-x)`. [`approx_exp_neg`] evaluates it as
//! `2^-k exp(-t)` with `k = round(x log2 e)` and `|t| <= ln(2) / 2`, `exp(-t)` by its degree-11
//! Taylor polynomial: truncation below `0.347^12 / 12! * e^0.35 < 1e-14`, rounding (of
//! `x log2 e` for `x < 38`, and of the Horner steps) below `1e-14`, so a relative error below
//! `2e-14`, checked by a test. Only when the uniform `u` falls within `1e-13` (relative) of the
//! approximation, about once in `10^13` attempts, is libm's `exp` asked. So every decision is
//! the one `u < f64::exp(-x)` would make, and the scalar and lane kernels, which both decide
//! this way, agree bit for bit.

/// Relative half-width of the band within which libm decides.
const BAND: f64 = 1e-13;

/// The uniform `u = k 2^-52` in [0, 1) of the top 52 bits of a generator output, built in the
/// mantissa (`1.k - 1`): exact, and vectorisable without an integer-to-float conversion.
#[inline(always)]
pub(crate) fn uniform(bits: u64) -> f64 {
    f64::from_bits(0x3ff0_0000_0000_0000 | (bits >> 12)) - 1.0
}

/// `1.5 * 2^52`: adding it rounds a small double to an integer held in the low mantissa bits.
const ROUNDING: f64 = 6_755_399_441_055_744.0;

/// `1 / i!` for the Taylor polynomial, highest order first.
const INVERSE_FACTORIALS: [f64; 12] = [
    1.0 / 39_916_800.0,
    1.0 / 3_628_800.0,
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    1.0 / 2.0,
    1.0,
    1.0,
];

/// `exp(-x)` for `0 <= x <= 37.5`, relative error below `2e-14`, without branches or calls.
#[inline(always)]
pub(crate) fn approx_exp_neg(x: f64) -> f64 {
    let y = x * std::f64::consts::LOG2_E;
    let shifted = y + ROUNDING;
    let k = shifted - ROUNDING;
    let t = (y - k) * std::f64::consts::LN_2;
    // exp(-t) = sum (-t)^i / i!, Horner in -t.
    let minus_t = -t;
    let mut poly = INVERSE_FACTORIALS[0];
    for &c in &INVERSE_FACTORIALS[1..] {
        poly = poly * minus_t + c;
    }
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
pub(crate) fn clamped_probability(x: f64) -> f64 {
    let p = approx_exp_neg(x.min(37.5));
    if x < 745.0 { p } else { 0.0 }
}

/// Whether an uphill move with `x = beta dE > 0` is accepted, given a generator output:
/// exactly `u < f64::exp(-x)` with `u = uniform(bits)`.
#[inline(always)]
pub(crate) fn accepts(x: f64, bits: u64) -> bool {
    let u = uniform(bits);
    let (below, unsure) = sure_decision(u, clamped_probability(x));
    if unsure { u < (-x).exp() } else { below }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn approximation_is_within_its_error_bound() {
        let mut worst: f64 = 0.0;
        for k in 0..=375_000 {
            let x = k as f64 * 1e-4;
            let exact = (-x).exp();
            worst = worst.max(((approx_exp_neg(x) - exact) / exact).abs());
        }
        assert!(worst < 2e-14, "worst relative error {worst:e}");
    }

    #[test]
    fn decisions_equal_libm_decisions() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut accepted = 0;
        for k in 0..2_000_000u64 {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let bits = state;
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
        assert!(!accepts(f64::INFINITY, 0) && !accepts(800.0, 0));
        assert!(accepts(40.0, 0) && !accepts(40.0, 1 << 12) && accepts(40.0, (1 << 12) - 1));
    }
}
