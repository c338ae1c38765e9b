//! The lane kernel written out for AVX-512: one 512-bit register of reads, 16 in `f32` or 8 in
//! `f64`.
//!
//! It is the generic lane kernel's algorithm, operation for operation where the result depends
//! on it, so it stays bit-identical to the scalar kernel (the lane tests compare them on this
//! path whenever the CPU has AVX-512). What the compiler did not do with the generic code, and
//! this does:
//! * the reads' Xoshiro256++ states live in registers for the whole anneal instead of going
//!   through memory at every attempt;
//! * the decision stays a mask register end to end (no `bool` arrays on the stack), and the
//!   approximation of `exp(-x)` runs on all lanes at once (in `f32`, not in two halves);
//! * `2^-k` of the approximation is one `vscalef`, its rounding one `vrndscale`;
//! * spins and fields sit in 64-byte aligned lines (one cache line per row of reads).
//!
//! Operations whose rounding matters are the generic kernel's, in its order: `dE` as
//! `(-2 s) (f / N_r - w (s_prev + s_next))` with separate multiplies and subtractions, and a
//! neighbour's field as `f + c J`, fused, which rounds exactly as the multiply and add (the
//! change `c` is 0 or +-2, so `c J` is exact wherever `2 J` is finite; other problems take the
//! generic kernel). The approximations of `exp(-x)` are fused too; their variant changes no
//! decision (the bands hand every doubtful case to libm).
//!
//! Everything here runs only behind [`anneal`], after [`available`] found the CPU features;
//! the `unsafe fn`s of [`Wide`] rely on that.

#![allow(unsafe_code)]

use std::arch::x86_64::*;
use std::ops::{BitAnd, BitOr, Not};

use crate::kernel::{Layout, refresh_before, ring};
use crate::metropolis::uniform;
use crate::params::Step;
use crate::real::Real;

/// One row of a block: spin `j` of one replica (or its field) in every read, on one cache line.
#[repr(C, align(64))]
#[derive(Clone, Copy)]
pub(super) struct Line<T>(T);

/// Whether this CPU runs the kernel.
pub(super) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
}

/// A precision's vector arithmetic on one 512-bit register.
///
/// # Safety
///
/// Every `unsafe fn` needs AVX-512F and FMA: call them only from functions compiled with those
/// features, entered after [`available`].
pub(super) trait Wide: Real {
    /// Registers per Xoshiro256++ state word (eight 64-bit words each): reads per register / 8.
    const HALVES: usize;
    /// A row as the generic lane kernel holds it: `[Self; LANES]`.
    type Row: Copy + AsRef<[Self]> + AsMut<[Self]>;
    /// One generator state word in every lane: `[u64; LANES]`.
    type Words: AsRef<[u64]> + AsMut<[u64]>;
    /// `LANES` values.
    type V: Copy;
    /// One bit per lane.
    type Mask: Copy
        + PartialEq
        + BitAnd<Output = Self::Mask>
        + BitOr<Output = Self::Mask>
        + Not<Output = Self::Mask>;

    /// Loads a row (`row` valid for reads).
    unsafe fn load(row: *const Line<Self::Row>) -> Self::V;
    /// Stores a row (`row` valid for writes).
    unsafe fn store(row: *mut Line<Self::Row>, v: Self::V);
    /// Every lane `x`.
    unsafe fn splat(x: Self) -> Self::V;
    /// `a + b`.
    unsafe fn vadd(a: Self::V, b: Self::V) -> Self::V;
    /// `a - b`.
    unsafe fn vsub(a: Self::V, b: Self::V) -> Self::V;
    /// `a * b`.
    unsafe fn vmul(a: Self::V, b: Self::V) -> Self::V;
    /// `a * b + c` with one rounding.
    unsafe fn vfma(a: Self::V, b: Self::V, c: Self::V) -> Self::V;
    /// `-v` in the lanes of `m`, `v` elsewhere (a sign flip: exact).
    unsafe fn negate_where(m: Self::Mask, v: Self::V) -> Self::V;
    /// `v` in the lanes of `m`, `+0` elsewhere.
    unsafe fn keep(m: Self::Mask, v: Self::V) -> Self::V;
    /// Which lanes flip for energy changes `delta` at `beta` with the attempt's draws: those
    /// not uphill, and the uphill ones with `u < exp(-beta dE)` for the 52-bit uniform `u`,
    /// exactly as `real::accepts` decides.
    unsafe fn decide(delta: Self::V, beta: Self::V, bits: [__m512i; 2]) -> Self::Mask;
}

/// The block's state as the generic lane kernel holds it: `replicas x n` rows of spins and of
/// fields, and the four Xoshiro256++ words of every lane.
pub(super) struct BlockState<'a, R: Wide> {
    pub(super) replicas: usize,
    pub(super) spins: &'a mut [R::Row],
    pub(super) field: &'a mut [R::Row],
    pub(super) rng: &'a mut [R::Words; 4],
}

/// Runs the whole schedule on the block, or returns `false` (and touches nothing) where the CPU
/// lacks AVX-512.
pub(super) fn anneal<R: Wide>(
    state: BlockState<'_, R>,
    layout: &Layout<R>,
    steps: &[Step],
    sweeps_per_step: usize,
) -> bool {
    if !available() || layout.n == 0 {
        return false;
    }
    // Couplings so large that `2 J` overflows: the generic kernel (see `attempt`).
    if !layout
        .coupling
        .iter()
        .all(|&c| R::from_f64(2.0 * c.to_f64()).to_f64().is_finite())
    {
        return false;
    }
    let mut block = Lines::<R>::new(&state, layout);
    // SAFETY: `available()` checked every feature the function is compiled for.
    unsafe { block.anneal(state.rng, layout, steps, sweeps_per_step) };
    for (row, line) in state.spins.iter_mut().zip(&block.spins) {
        *row = line.0;
    }
    for (row, line) in state.field.iter_mut().zip(&block.field) {
        *row = line.0;
    }
    true
}

/// The block in aligned lines.
struct Lines<R: Wide> {
    replicas: usize,
    spins: Vec<Line<R::Row>>,
    field: Vec<Line<R::Row>>,
}

/// Xoshiro256++ for the lanes: each state word in `halves` registers of eight lanes (the second
/// unused in `f64`).
struct Generators {
    s: [[__m512i; 2]; 4],
    halves: usize,
}

impl Generators {
    #[target_feature(enable = "avx512f")]
    fn load(words: &[impl AsRef<[u64]>; 4]) -> Self {
        let mut s = [[_mm512_setzero_si512(); 2]; 4];
        let halves = words[0].as_ref().len() / 8;
        for (regs, w) in s.iter_mut().zip(words) {
            for (h, reg) in regs.iter_mut().enumerate().take(halves) {
                // SAFETY: 8 words from offset 0 or 8 of a word array of 8 per half.
                *reg = unsafe { _mm512_loadu_si512(w.as_ref()[8 * h..8 * h + 8].as_ptr().cast()) };
            }
        }
        Generators { s, halves }
    }

    #[target_feature(enable = "avx512f")]
    fn store(&self, words: &mut [impl AsMut<[u64]>; 4]) {
        for (w, regs) in words.iter_mut().zip(&self.s) {
            for (h, &r) in regs.iter().enumerate().take(self.halves) {
                let out = &mut w.as_mut()[8 * h..8 * h + 8];
                // SAFETY: 8 words to a slice of 8.
                unsafe { _mm512_storeu_si512(out.as_mut_ptr().cast(), r) };
            }
        }
    }

    /// The next output of every lane, as (lanes 0-7, lanes 8-15); `HALVES` is 1 or 2.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn next<const HALVES: usize>(&mut self) -> [__m512i; 2] {
        let mut out = [_mm512_setzero_si512(); 2];
        for (h, o) in out.iter_mut().enumerate().take(HALVES) {
            let [a, b, c, d] = [self.s[0][h], self.s[1][h], self.s[2][h], self.s[3][h]];
            *o = _mm512_add_epi64(_mm512_rol_epi64::<23>(_mm512_add_epi64(a, d)), a);
            let t = _mm512_slli_epi64::<17>(b);
            let c2 = _mm512_xor_si512(c, a);
            let d2 = _mm512_xor_si512(d, b);
            self.s[1][h] = _mm512_xor_si512(b, c2);
            self.s[0][h] = _mm512_xor_si512(a, d2);
            self.s[2][h] = _mm512_xor_si512(c2, t);
            self.s[3][h] = _mm512_rol_epi64::<45>(d2);
        }
        out
    }
}

/// A step's parameters, broadcast.
struct StepLanes<V> {
    beta: V,
    w_plus: V,
    inv_replicas: V,
}

impl<R: Wide> Lines<R> {
    /// Copies the block into aligned lines, after checking what the attempts rely on to index
    /// without bounds checks: `replicas x n` rows, and CSR arrays that stay inside them.
    fn new(state: &BlockState<'_, R>, layout: &Layout<R>) -> Self {
        let (n, edges) = (layout.n, layout.neighbour.len());
        let rows = state.replicas * n;
        assert!(state.spins.len() == rows && state.field.len() == rows);
        assert!(layout.start.len() == n + 1 && layout.coupling.len() == edges);
        assert!(layout.start.windows(2).all(|w| w[0] <= w[1]) && layout.start[n] <= edges);
        assert!(layout.neighbour.iter().all(|&k| (k as usize) < n));
        let lines = |rows: &[R::Row]| rows.iter().map(|&r| Line(r)).collect::<Vec<_>>();
        Lines {
            replicas: state.replicas,
            spins: lines(state.spins),
            field: lines(state.field),
        }
    }

    #[target_feature(enable = "avx512f,fma")]
    fn anneal(
        &mut self,
        rng: &mut [R::Words; 4],
        layout: &Layout<R>,
        steps: &[Step],
        sweeps_per_step: usize,
    ) {
        let mut generators = Generators::load(rng);
        // SAFETY (all `Wide` calls here and below): compiled with the features they need.
        let inv_replicas = unsafe { R::splat(R::from_f64(1.0 / self.replicas as f64)) };
        for (t, step) in steps.iter().enumerate() {
            if refresh_before::<R>(t) {
                self.refresh_fields(layout);
            }
            let lanes = unsafe {
                StepLanes {
                    beta: R::splat(R::from_f64(step.beta)),
                    w_plus: R::splat(R::from_f64(step.w_plus)),
                    inv_replicas,
                }
            };
            for _ in 0..sweeps_per_step {
                match (self.replicas > 1, R::HALVES) {
                    (true, 2) => self.sweep::<true, 2>(layout, &lanes, &mut generators),
                    (true, _) => self.sweep::<true, 1>(layout, &lanes, &mut generators),
                    (false, 2) => self.sweep::<false, 2>(layout, &lanes, &mut generators),
                    (false, _) => self.sweep::<false, 1>(layout, &lanes, &mut generators),
                }
            }
        }
        generators.store(rng);
    }

    /// The generic kernel's refresh: every field summed in `f64` in CSR order, then rounded.
    fn refresh_fields(&mut self, layout: &Layout<R>) {
        let n = layout.n;
        for l in 0..self.replicas {
            let spins = &self.spins[l * n..(l + 1) * n];
            for j in 0..n {
                let mut sum = [layout.bias(j); 16];
                for (k, coupling) in layout.neighbours_in_f64(j) {
                    for (s, &spin) in sum.iter_mut().zip(spins[k].0.as_ref()) {
                        *s += coupling * spin.to_f64();
                    }
                }
                let field = self.field[l * n + j].0.as_mut();
                for (f, &s) in field.iter_mut().zip(&sum) {
                    *f = R::from_f64(s);
                }
            }
        }
    }

    #[target_feature(enable = "avx512f,fma")]
    fn sweep<const QUANTUM: bool, const HALVES: usize>(
        &mut self,
        layout: &Layout<R>,
        step: &StepLanes<R::V>,
        generators: &mut Generators,
    ) {
        let n = layout.n;
        let (spins, field) = (self.spins.as_mut_ptr(), self.field.as_mut_ptr());
        for l in 0..self.replicas {
            let (base, prev, next) = ring(l, self.replicas, n);
            // SAFETY: `base`, `prev` and `next` are multiples of `n` below `replicas x n`, the
            // length of both arrays (checked in `Lines::new`).
            let rows = unsafe {
                Rows {
                    spins: spins.add(base),
                    prev: spins.add(prev),
                    next: spins.add(next),
                    field: field.add(base),
                }
            };
            for j in 0..n {
                // SAFETY: `j < n`, and `layout` was checked in `Lines::new`.
                unsafe { attempt::<R, QUANTUM, HALVES>(layout, &rows, j, step, generators) };
            }
        }
    }
}

/// One replica's rows: its spins and fields, and the spins of its imaginary-time neighbours
/// (the same replica where there is one, the same row where there are two).
struct Rows<R: Wide> {
    spins: *mut Line<R::Row>,
    prev: *const Line<R::Row>,
    next: *const Line<R::Row>,
    field: *mut Line<R::Row>,
}

/// One Metropolis attempt on spin `j` of the replica of `rows`, in every lane.
///
/// # Safety
///
/// `j < layout.n`, the four pointers valid for `layout.n` rows, the layout's CSR arrays
/// consistent with neighbours below `n` (`Lines::new` checks both), and the CPU features.
#[inline]
#[target_feature(enable = "avx512f,fma")]
unsafe fn attempt<R: Wide, const QUANTUM: bool, const HALVES: usize>(
    layout: &Layout<R>,
    rows: &Rows<R>,
    j: usize,
    step: &StepLanes<R::V>,
    generators: &mut Generators,
) {
    // SAFETY: the function's contract.
    unsafe {
        let s = R::load(rows.spins.add(j));
        let f = R::load(rows.field.add(j));
        let minus_two_s = R::vmul(R::splat(-R::TWO), s);
        let delta = if QUANTUM {
            let neighbours = R::vadd(R::load(rows.prev.add(j)), R::load(rows.next.add(j)));
            let inner = R::vsub(
                R::vmul(f, step.inv_replicas),
                R::vmul(step.w_plus, neighbours),
            );
            R::vmul(minus_two_s, inner)
        } else {
            R::vmul(minus_two_s, f)
        };
        let flip = R::decide(delta, step.beta, generators.next::<HALVES>());
        R::store(rows.spins.add(j), R::negate_where(flip, s));
        let change = R::keep(flip, minus_two_s);
        let (from, to) = (
            *layout.start.get_unchecked(j),
            *layout.start.get_unchecked(j + 1),
        );
        for e in from..to {
            let row = rows.field.add(*layout.neighbour.get_unchecked(e) as usize);
            // `f + c J` with `c` in {0, +-2}: `c J` is exact (`Lines::new` checked that `2 J`
            // is finite), so the fused form rounds exactly as the generic kernel's two steps.
            let coupling = R::splat(*layout.coupling.get_unchecked(e));
            R::store(row, R::vfma(change, coupling, R::load(row)));
        }
    }
}

/// Relative half-width of the `f32` band, as in `real.rs`.
const BAND_F32: f32 = 3e-5;
/// `2^-23`.
const ULP_23: f32 = 1.0 / 8_388_608.0;
/// Relative half-width of the `f64` band, as in `metropolis.rs`.
const BAND_F64: f64 = 1e-9;

impl Wide for f32 {
    const HALVES: usize = 2;
    type Row = [f32; 16];
    type Words = [u64; 16];
    type V = __m512;
    type Mask = __mmask16;

    #[inline(always)]
    unsafe fn load(row: *const Line<Self::Row>) -> __m512 {
        // SAFETY: a line is 16 `f32` on a 64-byte boundary, what the load reads.
        unsafe { _mm512_load_ps(row.cast()) }
    }
    #[inline(always)]
    unsafe fn store(row: *mut Line<Self::Row>, v: __m512) {
        // SAFETY: as in `load`, for writing.
        unsafe { _mm512_store_ps(row.cast(), v) }
    }
    #[inline(always)]
    unsafe fn splat(x: f32) -> __m512 {
        unsafe { _mm512_set1_ps(x) }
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
    unsafe fn decide(delta: __m512, beta: __m512, bits: [__m512i; 2]) -> __mmask16 {
        // SAFETY: compiled with the features they need (this function's contract).
        unsafe { decide_f32(delta, beta, bits) }
    }
}

impl Wide for f64 {
    const HALVES: usize = 1;
    type Row = [f64; 8];
    type Words = [u64; 8];
    type V = __m512d;
    type Mask = __mmask8;

    #[inline(always)]
    unsafe fn load(row: *const Line<Self::Row>) -> __m512d {
        // SAFETY: a line is 8 `f64` on a 64-byte boundary, what the load reads.
        unsafe { _mm512_load_pd(row.cast()) }
    }
    #[inline(always)]
    unsafe fn store(row: *mut Line<Self::Row>, v: __m512d) {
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
    unsafe fn decide(delta: __m512d, beta: __m512d, bits: [__m512i; 2]) -> __mmask8 {
        // SAFETY: compiled with the features they need (this function's contract).
        unsafe { decide_f64(delta, beta, bits[0]) }
    }
}

/// `exp(-x)` for `0 <= x <= 80` in all lanes: `2^k' e^z` with `k' = round(-x log2 e)` and
/// `z = -x - k' ln 2` (one rounding), `|z| <= ln(2) / 2`, `e^z` by its degree-5 Taylor
/// polynomial in Horner's form (fewest instructions: this kernel is bound by their number),
/// `2^k'` by `vscalefps`. The error bound of `real::approx_exp_neg_f32` holds (a test checks it).
#[inline]
#[target_feature(enable = "avx512f,fma")]
fn exp_neg_f32(x: __m512) -> __m512 {
    let c = _mm512_set1_ps;
    let y = _mm512_mul_ps(x, c(-std::f32::consts::LOG2_E));
    let k = _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(y);
    let z = _mm512_fnmsub_ps(k, c(std::f32::consts::LN_2), x);
    let mut poly = _mm512_fmadd_ps(z, c(1.0 / 120.0), c(1.0 / 24.0));
    for coefficient in [1.0 / 6.0, 0.5, 1.0, 1.0] {
        poly = _mm512_fmadd_ps(poly, z, c(coefficient));
    }
    _mm512_scalef_ps(poly, k)
}

/// `exp(-x)` for `0 <= x <= 37.5` in all lanes: as [`exp_neg_f32`], with the degree-8
/// polynomial of `metropolis::approx_exp_neg` (relative error below `3e-10`, a test checks it).
#[inline]
#[target_feature(enable = "avx512f,fma")]
fn exp_neg_f64(x: __m512d) -> __m512d {
    let c = _mm512_set1_pd;
    let y = _mm512_mul_pd(x, c(-std::f64::consts::LOG2_E));
    let k = _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(y);
    let z = _mm512_fnmsub_pd(k, c(std::f64::consts::LN_2), x);
    let mut poly = _mm512_fmadd_pd(z, c(1.0 / 40320.0), c(1.0 / 5040.0));
    for coefficient in [
        1.0 / 720.0,
        1.0 / 120.0,
        1.0 / 24.0,
        1.0 / 6.0,
        0.5,
        1.0,
        1.0,
    ] {
        poly = _mm512_fmadd_pd(poly, z, c(coefficient));
    }
    _mm512_scalef_pd(poly, k)
}

/// The `f32` decision of `real.rs`: the 23-bit uniforms (top 23 bits of each draw) against the
/// degree-5 approximation inside a relative band of `3e-5`, libm in the band.
#[inline]
#[target_feature(enable = "avx512f,fma")]
fn decide_f32(delta: __m512, beta: __m512, bits: [__m512i; 2]) -> __mmask16 {
    // The high 32-bit halves of the 16 words, in lane order, shifted to 23 bits.
    let odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
    let high = _mm512_permutex2var_epi32(bits[0], odd, bits[1]);
    let one = _mm512_set1_epi32(0x3f80_0000);
    let mantissa = _mm512_or_si512(_mm512_srli_epi32::<9>(high), one);
    let u23 = _mm512_sub_ps(_mm512_castsi512_ps(mantissa), _mm512_set1_ps(1.0));
    let x = _mm512_mul_ps(beta, delta);
    // Above 80 only u23 = 0 can be below: libm decides (also for x = +inf).
    let p = exp_neg_f32(_mm512_min_ps(x, _mm512_set1_ps(80.0)));
    let below = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(
        _mm512_add_ps(u23, _mm512_set1_ps(ULP_23)),
        _mm512_mul_ps(p, _mm512_set1_ps(1.0 - BAND_F32)),
    );
    let inside =
        _mm512_cmp_ps_mask::<_CMP_LT_OQ>(u23, _mm512_mul_ps(p, _mm512_set1_ps(1.0 + BAND_F32)));
    let uphill = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(delta, _mm512_setzero_ps());
    let flip = !uphill | below;
    let unsure = uphill & inside & !below;
    if unsure == 0 {
        return flip;
    }
    let mut xs = [0f32; 16];
    // SAFETY: 16 floats into an array of 16.
    unsafe { _mm512_storeu_ps(xs.as_mut_ptr(), x) };
    decide_with_libm(flip, unsure, bits, |i| f64::from(xs[i]))
}

/// The `f64` decision of `metropolis.rs`: the 52-bit uniform against the degree-8
/// approximation (0 from `x = 745`) inside a relative band of `1e-9`, libm in the band.
#[inline]
#[target_feature(enable = "avx512f,fma")]
fn decide_f64(delta: __m512d, beta: __m512d, bits: __m512i) -> __mmask8 {
    let one = _mm512_set1_epi64(0x3ff0_0000_0000_0000);
    let mantissa = _mm512_or_si512(_mm512_srli_epi64::<12>(bits), one);
    let u = _mm512_sub_pd(_mm512_castsi512_pd(mantissa), _mm512_set1_pd(1.0));
    let x = _mm512_mul_pd(beta, delta);
    let approx = exp_neg_f64(_mm512_min_pd(x, _mm512_set1_pd(37.5)));
    let finite = _mm512_cmp_pd_mask::<_CMP_LT_OQ>(x, _mm512_set1_pd(745.0));
    let p = _mm512_maskz_mov_pd(finite, approx);
    let below =
        _mm512_cmp_pd_mask::<_CMP_LT_OQ>(u, _mm512_mul_pd(p, _mm512_set1_pd(1.0 - BAND_F64)));
    let inside =
        _mm512_cmp_pd_mask::<_CMP_LT_OQ>(u, _mm512_mul_pd(p, _mm512_set1_pd(1.0 + BAND_F64)));
    let uphill = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(delta, _mm512_setzero_pd());
    let flip = !uphill | below;
    let unsure = uphill & inside & !below;
    if unsure == 0 {
        return flip;
    }
    let mut xs = [0f64; 8];
    // SAFETY: 8 doubles into an array of 8.
    unsafe { _mm512_storeu_pd(xs.as_mut_ptr(), x) };
    decide_with_libm(flip.into(), unsure.into(), [bits, bits], |i| xs[i]) as __mmask8
}

/// The lanes in `unsure` decided by libm on their 52-bit uniforms, `x(i)` the lane's
/// `beta dE`; the other lanes keep `flip`.
#[cold]
#[target_feature(enable = "avx512f")]
fn decide_with_libm(flip: u16, unsure: u16, bits: [__m512i; 2], x: impl Fn(usize) -> f64) -> u16 {
    let mut words = [0u64; 16];
    // SAFETY: 16 words into an array of 16.
    unsafe {
        _mm512_storeu_si512(words.as_mut_ptr().cast(), bits[0]);
        _mm512_storeu_si512(words[8..].as_mut_ptr().cast(), bits[1]);
    }
    let mut decided = flip & !unsure;
    for (i, &w) in words.iter().enumerate() {
        if unsure >> i & 1 == 1 && uniform(w) < (-x(i)).exp() {
            decided |= 1 << i;
        }
    }
    decided
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::metropolis::test_draws;
    use crate::real::accepts;

    /// The `f32` kernel's lanes.
    const LANES: usize = 16;

    #[target_feature(enable = "avx512f")]
    fn words(values: &[u64; LANES]) -> [__m512i; 2] {
        // SAFETY: 8 words from offsets 0 and 8 of 16.
        unsafe {
            [
                _mm512_loadu_si512(values.as_ptr().cast()),
                _mm512_loadu_si512(values[8..].as_ptr().cast()),
            ]
        }
    }

    /// `exp_neg` of both precisions at 16 points.
    #[target_feature(enable = "avx512f,fma")]
    fn exp_both(x: &[f32; LANES]) -> ([f32; LANES], [f64; LANES]) {
        let (mut single, mut double) = ([0f32; LANES], [0f64; LANES]);
        let wide = x.map(f64::from);
        // SAFETY: whole arrays of the sizes the loads and stores read and write.
        unsafe {
            _mm512_storeu_ps(
                single.as_mut_ptr(),
                exp_neg_f32(_mm512_loadu_ps(x.as_ptr())),
            );
            for h in 0..2 {
                let v = exp_neg_f64(_mm512_loadu_pd(wide[8 * h..].as_ptr()));
                _mm512_storeu_pd(double[8 * h..].as_mut_ptr(), v);
            }
        }
        (single, double)
    }

    /// Both precisions' decisions for 16 lanes (the `f64` kernel in two registers).
    #[target_feature(enable = "avx512f,fma")]
    fn decide_both(delta: &[f32; LANES], beta: f32, bits: &[u64; LANES]) -> (u16, u16) {
        let wide = delta.map(f64::from);
        let w = words(bits);
        // SAFETY: whole arrays of the sizes the loads read.
        unsafe {
            let single = decide_f32(_mm512_loadu_ps(delta.as_ptr()), _mm512_set1_ps(beta), w);
            let beta = _mm512_set1_pd(f64::from(beta));
            let lo = decide_f64(_mm512_loadu_pd(wide.as_ptr()), beta, w[0]);
            let hi = decide_f64(_mm512_loadu_pd(wide[8..].as_ptr()), beta, w[1]);
            (single, u16::from(lo) | u16::from(hi) << 8)
        }
    }

    #[test]
    fn the_approximations_are_within_the_bounds_the_bands_assume() {
        if !available() {
            eprintln!("no AVX-512 on this CPU: the kernel is not used here");
            return;
        }
        let (mut worst_f32, mut worst_f64): (f64, f64) = (0.0, 0.0);
        for start in (0..800_000).step_by(LANES) {
            let x: [f32; LANES] = std::array::from_fn(|i| (start + i) as f32 * 1e-4);
            // SAFETY: `available()` checked the features.
            let (single, double) = unsafe { exp_both(&x) };
            for i in 0..LANES {
                let exact = (-f64::from(x[i])).exp();
                worst_f32 = worst_f32.max(((f64::from(single[i]) - exact) / exact).abs());
                if x[i] <= 37.5 {
                    worst_f64 = worst_f64.max(((double[i] - exact) / exact).abs());
                }
            }
        }
        // The bands (3e-5, 1e-9) are three times the bounds the decisions rely on.
        assert!(worst_f32 < 1e-5 && worst_f32 > 1e-7, "f32: {worst_f32:e}");
        assert!(worst_f64 < 3e-10 && worst_f64 > 1e-13, "f64: {worst_f64:e}");
    }

    #[test]
    fn decisions_equal_the_scalar_kernels() {
        if !available() {
            eprintln!("no AVX-512 on this CPU: the kernel is not used here");
            return;
        }
        let check = |delta: [f32; LANES], beta: f32, bits: [u64; LANES]| {
            // SAFETY: `available()` checked the features.
            let (single, double) = unsafe { decide_both(&delta, beta, &bits) };
            for i in 0..LANES {
                // Not uphill (NaN included) flips, as in the scalar kernel.
                let uphill = delta[i] > 0.0;
                let want = !uphill || accepts(beta * delta[i], bits[i]);
                assert_eq!(
                    single >> i & 1 == 1,
                    want,
                    "f32: dE = {}, bits = {}",
                    delta[i],
                    bits[i]
                );
                let x = f64::from(beta) * f64::from(delta[i]);
                let want = !uphill || accepts(x, bits[i]);
                assert_eq!(
                    double >> i & 1 == 1,
                    want,
                    "f64: dE = {}, bits = {}",
                    delta[i],
                    bits[i]
                );
            }
        };
        let draws: Vec<(u64, u64)> = test_draws(400_000).collect();
        for chunk in draws.chunks_exact(LANES) {
            let delta = std::array::from_fn(|i| (chunk[i].0 % 5000) as f32 * 0.02 - 10.0);
            check(delta, 0.7, std::array::from_fn(|i| chunk[i].1));
        }
        // Uniforms right at exp(-x), where libm decides, below 2^-23, and past 37.5 and 745.
        for x in [0.1f32, 1.0, 7.3, 17.0, 30.0, 40.0, 60.0, 90.0, 744.0, 746.0] {
            let p = (-f64::from(x)).exp();
            let k = (p * (1u64 << 52) as f64) as u64;
            let bits = std::array::from_fn(|i| (k + i as u64).saturating_sub(8) << 12);
            check([x; LANES], 1.0, bits);
            check([x; LANES], 1.0, std::array::from_fn(|i| (i as u64) << 12));
        }
        check([f32::INFINITY; LANES], 1.0, [0; LANES]);
        check([f32::NAN; LANES], 1.0, [0; LANES]);
    }
}
