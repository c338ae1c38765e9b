//! The vector types of the AVX-512 kernel, one per block shape: [`F32x16`] and [`F64x8`] fill a
//! 512-bit register, [`Pair`] puts two side by side (16 reads in `f64`).
//!
//! The Metropolis decision is written once, over [`Wide`] ([`decide`]), with each precision's
//! constants: the `f32` test of `real.rs` (23-bit uniform, degree-5 approximation, band `3e-5`)
//! and the `f64` test of `metropolis.rs` (52-bit uniform, degree 8, band `1e-9`).

use std::arch::x86_64::*;
use std::ops::{BitAnd, BitOr, Not};

use crate::lane::Line;
use crate::metropolis::uniform;
use crate::real::Real;

/// A block shape's vector arithmetic.
///
/// # Safety
///
/// Every `unsafe fn` needs AVX-512F and FMA: call them only from functions compiled with those
/// features, entered after `avx512::available`.
pub(crate) trait Wide: 'static {
    /// The precision.
    type Real: Real;
    /// 512-bit registers per Xoshiro256++ state word (eight lanes of 64 bits each).
    const HALVES: usize;
    /// A row as the generic lane kernel holds it: `[Self::Real; lanes]`.
    type Row: Copy + AsRef<[Self::Real]> + AsMut<[Self::Real]>;
    /// One generator state word in every lane: `[u64; lanes]`.
    type Words: AsRef<[u64]> + AsMut<[u64]>;
    /// One value per lane.
    type V: Copy;
    /// One bit per lane.
    type Mask: Copy
        + PartialEq
        + Into<u16>
        + BitAnd<Output = Self::Mask>
        + BitOr<Output = Self::Mask>
        + Not<Output = Self::Mask>;

    /// Relative half-width of the band where libm decides (three times the approximation's
    /// error bound).
    const BAND: f64;
    /// Spacing of the fast uniform: it lies within `[u, u + ULP)` of the 52-bit one.
    const ULP: f64;
    /// Where the approximation is clamped: above it only a uniform of 0 can be below `exp(-x)`.
    const CLAMP: f64;
    /// From here on `exp(-x)` counts as 0 (`+inf`: never).
    const ZERO_FROM: f64;
    /// The Taylor coefficients of `e^z` from the highest degree down to `z^0`.
    const TAYLOR: &'static [f64];

    /// Loads a row (`row` valid for reads).
    unsafe fn load(row: *const Line<Self::Row>) -> Self::V;
    /// Stores a row (`row` valid for writes).
    unsafe fn store(row: *mut Line<Self::Row>, v: Self::V);
    /// Every lane `x` (rounded to the precision).
    unsafe fn splat(x: f64) -> Self::V;
    /// `a + b`.
    unsafe fn vadd(a: Self::V, b: Self::V) -> Self::V;
    /// `a - b`.
    unsafe fn vsub(a: Self::V, b: Self::V) -> Self::V;
    /// `a * b`.
    unsafe fn vmul(a: Self::V, b: Self::V) -> Self::V;
    /// `a * b + c`, one rounding.
    unsafe fn vfma(a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// `-(a * b) - c`, one rounding.
    unsafe fn vfnms(a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// `min(a, b)` (`b` where `a` is NaN).
    unsafe fn vmin(a: Self::V, b: Self::V) -> Self::V;
    /// Rounds to the nearest integer.
    unsafe fn round(v: Self::V) -> Self::V;
    /// `v 2^k` for integral `k`.
    unsafe fn scale(v: Self::V, k: Self::V) -> Self::V;
    /// `a < b`, false where either is NaN.
    unsafe fn lt(a: Self::V, b: Self::V) -> Self::Mask;
    /// `-v` in the lanes of `m`, `v` elsewhere (a sign flip: exact).
    unsafe fn negate_where(m: Self::Mask, v: Self::V) -> Self::V;
    /// `v` in the lanes of `m`, `+0` elsewhere.
    unsafe fn keep(m: Self::Mask, v: Self::V) -> Self::V;
    /// The fast uniforms of the draws (lanes 0-7 in `bits[0]`, 8-15 in `bits[1]`).
    unsafe fn fast_uniform(bits: [__m512i; 2]) -> Self::V;
    /// Element `sites[i] * row_len + first_lane + i` of `base` in lane `i` (the lanes' own
    /// entries of rows `sites[i]`; sites as 64-bit lanes, 0-7 in `sites[0]`, 8-15 in
    /// `sites[1]`); every element read must be valid.
    unsafe fn gather(
        base: *const Self::Real,
        sites: [__m512i; 2],
        row_len: usize,
        first_lane: usize,
    ) -> Self::V;
    /// The lanes as `f64`.
    unsafe fn to_f64(v: Self::V) -> [f64; 16];
    /// Stores the lanes to `out` (valid for as many values as there are lanes).
    unsafe fn store_lanes(out: *mut Self::Real, v: Self::V);
    /// The mask of the low bits of `bits`.
    fn mask_from(bits: u16) -> Self::Mask;
}

/// `exp(-x)` for `0 <= x <= CLAMP`: `2^k e^z` with `k = round(-x log2 e)` and
/// `z = -x - k ln 2` (one rounding), `|z| <= ln(2) / 2`, `e^z` by the Taylor polynomial in
/// Horner's form (fewest instructions: the kernel is bound by their number), `2^k` by
/// `vscalef`. The error bounds the bands assume hold (a test checks them).
#[inline(always)]
pub(crate) unsafe fn exp_neg<W: Wide>(x: W::V) -> W::V {
    // SAFETY: the caller's features (this function's contract).
    unsafe {
        let k = W::round(W::vmul(x, W::splat(-std::f64::consts::LOG2_E)));
        let z = W::vfnms(k, W::splat(std::f64::consts::LN_2), x);
        let mut poly = W::splat(W::TAYLOR[0]);
        for &c in &W::TAYLOR[1..] {
            poly = W::vfma(poly, z, W::splat(c));
        }
        W::scale(poly, k)
    }
}

/// Which lanes flip for energy changes `delta` at `beta` with the attempt's draws: those not
/// uphill (NaN included), and the uphill ones with `u < exp(-beta dE)` for the 52-bit uniform
/// `u` of the draw, exactly as `real::accepts` decides: the fast test where it is sure, libm
/// in the band.
///
/// # Safety
///
/// The CPU features of [`Wide`].
#[inline(always)]
pub(crate) unsafe fn decide<W: Wide>(delta: W::V, beta: W::V, bits: [__m512i; 2]) -> W::Mask {
    // SAFETY: the function's contract.
    unsafe {
        let u = W::fast_uniform(bits);
        let x = W::vmul(beta, delta);
        let mut p = exp_neg::<W>(W::vmin(x, W::splat(W::CLAMP)));
        if W::ZERO_FROM.is_finite() {
            p = W::keep(W::lt(x, W::splat(W::ZERO_FROM)), p);
        }
        let top = if W::ULP > 0.0 {
            W::vadd(u, W::splat(W::ULP))
        } else {
            u
        };
        let below = W::lt(top, W::vmul(p, W::splat(1.0 - W::BAND)));
        let inside = W::lt(u, W::vmul(p, W::splat(1.0 + W::BAND)));
        let uphill = W::lt(W::splat(0.0), delta);
        let flip = !uphill | below;
        let unsure = uphill & inside & !below;
        if unsure.into() == 0 {
            return flip;
        }
        let decided = decide_with_libm(flip.into(), unsure.into(), bits, &W::to_f64(x));
        W::mask_from(decided)
    }
}

/// The lanes in `unsure` decided by libm on their 52-bit uniforms (`x` the lanes' `beta dE`);
/// the other lanes keep `flip`.
#[cold]
#[target_feature(enable = "avx512f")]
fn decide_with_libm(flip: u16, unsure: u16, bits: [__m512i; 2], x: &[f64; 16]) -> u16 {
    let mut words = [0u64; 16];
    // SAFETY: 16 words into an array of 16.
    unsafe {
        _mm512_storeu_si512(words.as_mut_ptr().cast(), bits[0]);
        _mm512_storeu_si512(words[8..].as_mut_ptr().cast(), bits[1]);
    }
    let mut decided = flip & !unsure;
    for (i, &w) in words.iter().enumerate() {
        if unsure >> i & 1 == 1 && uniform(w) < (-x[i]).exp() {
            decided |= 1 << i;
        }
    }
    decided
}

/// 16 reads in `f32`.
pub(crate) struct F32x16;

/// 8 reads in `f64`.
pub(crate) struct F64x8;

/// The `f32` Taylor coefficients of degree 5 (`real::approx_exp_neg_f32`).
const TAYLOR_5: [f64; 6] = [1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0];

/// The `f64` Taylor coefficients of degree 8 (`metropolis::approx_exp_neg`).
const TAYLOR_8: [f64; 9] = [
    1.0 / 40320.0,
    1.0 / 5040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
    1.0,
    1.0,
];

/// The top 23 bits of each of the eight words of `bits` as 32-bit integers.
#[inline(always)]
unsafe fn top_23_bits(bits: __m512i) -> __m256i {
    // SAFETY: the caller's features.
    unsafe { _mm512_cvtepi64_epi32(_mm512_srli_epi64::<41>(bits)) }
}

impl Wide for F32x16 {
    type Real = f32;
    const HALVES: usize = 2;
    type Row = [f32; 16];
    type Words = [u64; 16];
    type V = __m512;
    type Mask = __mmask16;
    const BAND: f64 = 3e-5;
    const ULP: f64 = 1.0 / 8_388_608.0;
    const CLAMP: f64 = 80.0;
    const ZERO_FROM: f64 = f64::INFINITY;
    const TAYLOR: &'static [f64] = &TAYLOR_5;

    #[inline(always)]
    unsafe fn load(row: *const Line<[f32; 16]>) -> __m512 {
        // SAFETY: a line is 16 `f32` on a 64-byte boundary, what the load reads.
        unsafe { _mm512_load_ps(row.cast()) }
    }
    #[inline(always)]
    unsafe fn store(row: *mut Line<[f32; 16]>, v: __m512) {
        // SAFETY: as in `load`, for writing.
        unsafe { _mm512_store_ps(row.cast(), v) }
    }
    #[inline(always)]
    unsafe fn splat(x: f64) -> __m512 {
        unsafe { _mm512_set1_ps(x as f32) }
    }
    #[inline(always)]
    unsafe fn vadd(a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_add_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn vsub(a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_sub_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn vmul(a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_mul_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn vfma(a: __m512, b: __m512, c: __m512) -> __m512 {
        unsafe { _mm512_fmadd_ps(a, b, c) }
    }
    #[inline(always)]
    unsafe fn vfnms(a: __m512, b: __m512, c: __m512) -> __m512 {
        unsafe { _mm512_fnmsub_ps(a, b, c) }
    }
    #[inline(always)]
    unsafe fn vmin(a: __m512, b: __m512) -> __m512 {
        unsafe { _mm512_min_ps(a, b) }
    }
    #[inline(always)]
    unsafe fn round(v: __m512) -> __m512 {
        unsafe { _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(v) }
    }
    #[inline(always)]
    unsafe fn scale(v: __m512, k: __m512) -> __m512 {
        unsafe { _mm512_scalef_ps(v, k) }
    }
    #[inline(always)]
    unsafe fn lt(a: __m512, b: __m512) -> __mmask16 {
        unsafe { _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b) }
    }
    #[inline(always)]
    unsafe fn negate_where(m: __mmask16, v: __m512) -> __m512 {
        unsafe {
            let bits = _mm512_castps_si512(v);
            let flipped = _mm512_mask_xor_epi32(bits, m, bits, _mm512_set1_epi32(i32::MIN));
            _mm512_castsi512_ps(flipped)
        }
    }
    #[inline(always)]
    unsafe fn keep(m: __mmask16, v: __m512) -> __m512 {
        unsafe { _mm512_maskz_mov_ps(m, v) }
    }
    #[inline(always)]
    unsafe fn fast_uniform(bits: [__m512i; 2]) -> __m512 {
        // The 23-bit uniform `1.m - 1` built in the mantissa, as in `real.rs`.
        unsafe {
            let top = _mm512_inserti64x4::<1>(
                _mm512_castsi256_si512(top_23_bits(bits[0])),
                top_23_bits(bits[1]),
            );
            let one = _mm512_set1_epi32(0x3f80_0000);
            _mm512_sub_ps(
                _mm512_castsi512_ps(_mm512_or_si512(top, one)),
                _mm512_set1_ps(1.0),
            )
        }
    }
    #[inline(always)]
    unsafe fn gather(
        base: *const f32,
        sites: [__m512i; 2],
        row_len: usize,
        first: usize,
    ) -> __m512 {
        unsafe {
            let lo = _mm512_cvtepi64_epi32(sites[0]);
            let hi = _mm512_cvtepi64_epi32(sites[1]);
            let rows = _mm512_inserti64x4::<1>(_mm512_castsi256_si512(lo), hi);
            let lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
            let offset = _mm512_add_epi32(lanes, _mm512_set1_epi32(first as i32));
            let index = _mm512_add_epi32(
                _mm512_mullo_epi32(rows, _mm512_set1_epi32(row_len as i32)),
                offset,
            );
            _mm512_i32gather_ps::<4>(index, base)
        }
    }
    #[inline(always)]
    unsafe fn store_lanes(out: *mut f32, v: __m512) {
        unsafe { _mm512_storeu_ps(out, v) }
    }
    #[inline(always)]
    unsafe fn to_f64(v: __m512) -> [f64; 16] {
        let mut lanes = [0f32; 16];
        // SAFETY: 16 floats into an array of 16.
        unsafe { _mm512_storeu_ps(lanes.as_mut_ptr(), v) };
        lanes.map(f64::from)
    }
    #[inline(always)]
    fn mask_from(bits: u16) -> Self::Mask {
        bits
    }
}

impl Wide for F64x8 {
    type Real = f64;
    const HALVES: usize = 1;
    type Row = [f64; 8];
    type Words = [u64; 8];
    type V = __m512d;
    type Mask = __mmask8;
    const BAND: f64 = 1e-9;
    const ULP: f64 = 0.0;
    const CLAMP: f64 = 37.5;
    const ZERO_FROM: f64 = 745.0;
    const TAYLOR: &'static [f64] = &TAYLOR_8;

    #[inline(always)]
    unsafe fn load(row: *const Line<[f64; 8]>) -> __m512d {
        // SAFETY: a line is 8 `f64` on a 64-byte boundary, what the load reads.
        unsafe { _mm512_load_pd(row.cast()) }
    }
    #[inline(always)]
    unsafe fn store(row: *mut Line<[f64; 8]>, v: __m512d) {
        // SAFETY: as in `load`, for writing.
        unsafe { _mm512_store_pd(row.cast(), v) }
    }
    #[inline(always)]
    unsafe fn splat(x: f64) -> __m512d {
        unsafe { _mm512_set1_pd(x) }
    }
    #[inline(always)]
    unsafe fn vadd(a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_add_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn vsub(a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_sub_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn vmul(a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_mul_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn vfma(a: __m512d, b: __m512d, c: __m512d) -> __m512d {
        unsafe { _mm512_fmadd_pd(a, b, c) }
    }
    #[inline(always)]
    unsafe fn vfnms(a: __m512d, b: __m512d, c: __m512d) -> __m512d {
        unsafe { _mm512_fnmsub_pd(a, b, c) }
    }
    #[inline(always)]
    unsafe fn vmin(a: __m512d, b: __m512d) -> __m512d {
        unsafe { _mm512_min_pd(a, b) }
    }
    #[inline(always)]
    unsafe fn round(v: __m512d) -> __m512d {
        unsafe { _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(v) }
    }
    #[inline(always)]
    unsafe fn scale(v: __m512d, k: __m512d) -> __m512d {
        unsafe { _mm512_scalef_pd(v, k) }
    }
    #[inline(always)]
    unsafe fn lt(a: __m512d, b: __m512d) -> __mmask8 {
        unsafe { _mm512_cmp_pd_mask::<_CMP_LT_OQ>(a, b) }
    }
    #[inline(always)]
    unsafe fn negate_where(m: __mmask8, v: __m512d) -> __m512d {
        unsafe {
            let bits = _mm512_castpd_si512(v);
            let flipped = _mm512_mask_xor_epi64(bits, m, bits, _mm512_set1_epi64(i64::MIN));
            _mm512_castsi512_pd(flipped)
        }
    }
    #[inline(always)]
    unsafe fn keep(m: __mmask8, v: __m512d) -> __m512d {
        unsafe { _mm512_maskz_mov_pd(m, v) }
    }
    #[inline(always)]
    unsafe fn fast_uniform(bits: [__m512i; 2]) -> __m512d {
        // The 52-bit uniform itself (`metropolis::uniform`): exact.
        unsafe {
            let one = _mm512_set1_epi64(0x3ff0_0000_0000_0000);
            let mantissa = _mm512_or_si512(_mm512_srli_epi64::<12>(bits[0]), one);
            _mm512_sub_pd(_mm512_castsi512_pd(mantissa), _mm512_set1_pd(1.0))
        }
    }
    #[inline(always)]
    unsafe fn gather(
        base: *const f64,
        sites: [__m512i; 2],
        row_len: usize,
        first: usize,
    ) -> __m512d {
        unsafe {
            let lanes = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 6, 7);
            let offset = _mm512_add_epi64(lanes, _mm512_set1_epi64(first as i64));
            let index = _mm512_add_epi64(
                _mm512_mullox_epi64(sites[0], _mm512_set1_epi64(row_len as i64)),
                offset,
            );
            _mm512_i64gather_pd::<8>(index, base)
        }
    }
    #[inline(always)]
    unsafe fn store_lanes(out: *mut f64, v: __m512d) {
        unsafe { _mm512_storeu_pd(out, v) }
    }
    #[inline(always)]
    unsafe fn to_f64(v: __m512d) -> [f64; 16] {
        let mut lanes = [0f64; 16];
        // SAFETY: 8 doubles into the first 8 of 16.
        unsafe { _mm512_storeu_pd(lanes.as_mut_ptr(), v) };
        lanes
    }
    #[inline(always)]
    fn mask_from(bits: u16) -> Self::Mask {
        bits as u8
    }
}

/// Two registers of shape `W` side by side: 16 reads, lanes 0-7 in the first.
pub(crate) struct Pair<W>(std::marker::PhantomData<W>);

/// The second half of a pair's row.
#[inline(always)]
fn second_half<W: Wide, T>(row: *const T) -> *const Line<W::Row> {
    row.cast::<u8>()
        .wrapping_add(std::mem::size_of::<W::Row>())
        .cast()
}

/// Splits a pair's mask into its halves' masks.
#[inline(always)]
fn halves<W: Wide>(m: u16) -> (W::Mask, W::Mask) {
    (W::mask_from(m & 0xff), W::mask_from(m >> 8))
}

impl<W: Wide<Words = [u64; 8]>> Wide for Pair<W>
where
    [W::Real; 16]: Copy + AsRef<[W::Real]> + AsMut<[W::Real]>,
{
    type Real = W::Real;
    const HALVES: usize = 2;
    type Row = [W::Real; 16];
    type Words = [u64; 16];
    type V = [W::V; 2];
    type Mask = u16;
    const BAND: f64 = W::BAND;
    const ULP: f64 = W::ULP;
    const CLAMP: f64 = W::CLAMP;
    const ZERO_FROM: f64 = W::ZERO_FROM;
    const TAYLOR: &'static [f64] = W::TAYLOR;

    #[inline(always)]
    unsafe fn load(row: *const Line<Self::Row>) -> Self::V {
        // SAFETY: both halves lie inside the row.
        unsafe { [W::load(row.cast()), W::load(second_half::<W, _>(row))] }
    }
    #[inline(always)]
    unsafe fn store(row: *mut Line<Self::Row>, v: Self::V) {
        // SAFETY: both halves lie inside the row.
        unsafe {
            W::store(row.cast(), v[0]);
            W::store(second_half::<W, _>(row).cast_mut(), v[1]);
        }
    }
    #[inline(always)]
    unsafe fn splat(x: f64) -> Self::V {
        unsafe { [W::splat(x); 2] }
    }
    #[inline(always)]
    unsafe fn vadd(a: Self::V, b: Self::V) -> Self::V {
        unsafe { [W::vadd(a[0], b[0]), W::vadd(a[1], b[1])] }
    }
    #[inline(always)]
    unsafe fn vsub(a: Self::V, b: Self::V) -> Self::V {
        unsafe { [W::vsub(a[0], b[0]), W::vsub(a[1], b[1])] }
    }
    #[inline(always)]
    unsafe fn vmul(a: Self::V, b: Self::V) -> Self::V {
        unsafe { [W::vmul(a[0], b[0]), W::vmul(a[1], b[1])] }
    }
    #[inline(always)]
    unsafe fn vfma(a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        unsafe { [W::vfma(a[0], b[0], c[0]), W::vfma(a[1], b[1], c[1])] }
    }
    #[inline(always)]
    unsafe fn vfnms(a: Self::V, b: Self::V, c: Self::V) -> Self::V {
        unsafe { [W::vfnms(a[0], b[0], c[0]), W::vfnms(a[1], b[1], c[1])] }
    }
    #[inline(always)]
    unsafe fn vmin(a: Self::V, b: Self::V) -> Self::V {
        unsafe { [W::vmin(a[0], b[0]), W::vmin(a[1], b[1])] }
    }
    #[inline(always)]
    unsafe fn round(v: Self::V) -> Self::V {
        unsafe { [W::round(v[0]), W::round(v[1])] }
    }
    #[inline(always)]
    unsafe fn scale(v: Self::V, k: Self::V) -> Self::V {
        unsafe { [W::scale(v[0], k[0]), W::scale(v[1], k[1])] }
    }
    #[inline(always)]
    unsafe fn lt(a: Self::V, b: Self::V) -> u16 {
        unsafe { W::lt(a[0], b[0]).into() | W::lt(a[1], b[1]).into() << 8 }
    }
    #[inline(always)]
    unsafe fn negate_where(m: u16, v: Self::V) -> Self::V {
        let (lo, hi) = halves::<W>(m);
        unsafe { [W::negate_where(lo, v[0]), W::negate_where(hi, v[1])] }
    }
    #[inline(always)]
    unsafe fn keep(m: u16, v: Self::V) -> Self::V {
        let (lo, hi) = halves::<W>(m);
        unsafe { [W::keep(lo, v[0]), W::keep(hi, v[1])] }
    }
    #[inline(always)]
    unsafe fn fast_uniform(bits: [__m512i; 2]) -> Self::V {
        unsafe { [W::fast_uniform([bits[0]; 2]), W::fast_uniform([bits[1]; 2])] }
    }
    #[inline(always)]
    unsafe fn gather(
        base: *const W::Real,
        sites: [__m512i; 2],
        row_len: usize,
        first: usize,
    ) -> Self::V {
        unsafe {
            [
                W::gather(base, [sites[0]; 2], row_len, first),
                W::gather(base, [sites[1]; 2], row_len, first + 8),
            ]
        }
    }
    #[inline(always)]
    unsafe fn store_lanes(out: *mut W::Real, v: Self::V) {
        unsafe {
            W::store_lanes(out, v[0]);
            W::store_lanes(out.add(8), v[1]);
        }
    }
    #[inline(always)]
    unsafe fn to_f64(v: Self::V) -> [f64; 16] {
        let (lo, hi) = unsafe { (W::to_f64(v[0]), W::to_f64(v[1])) };
        std::array::from_fn(|i| if i < 8 { lo[i] } else { hi[i - 8] })
    }
    #[inline(always)]
    fn mask_from(bits: u16) -> u16 {
        bits
    }
}
