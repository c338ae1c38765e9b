//! The `f32` lane kernel written out for AVX-512: 16 reads, one per lane of a 512-bit register.
//!
//! It is the generic lane kernel's algorithm, operation for operation where the result depends
//! on it, so it stays bit-identical to the scalar kernel (the lane tests compare them on this
//! path whenever the CPU has AVX-512). What the compiler did not do with the generic code, and
//! this does:
//! * the 16 reads' Xoshiro256++ states live in eight registers for the whole anneal instead of
//!   going through memory at every attempt;
//! * the decision stays a mask register end to end (no `bool` arrays on the stack); the
//!   approximation of `exp(-x)` runs on all 16 lanes at once, not in two halves;
//! * `2^-k` of the approximation is one `vscalefps`, its rounding one `vrndscaleps`;
//! * spins and fields sit in 64-byte aligned lines (one cache line per row of 16 reads).
//!
//! Operations whose rounding matters are the generic kernel's, in its order: `dE` as
//! `(-2 s) (f / N_r - w (s_prev + s_next))` with separate multiplies and subtractions, and a
//! neighbour's field as `f + c J` with a multiply and an add. Only the approximation of
//! `exp(-x)` uses fused multiply-adds, and its variant does not change any decision (the band
//! hands every doubtful case to libm).

#![allow(unsafe_code)]

use std::arch::x86_64::*;

use crate::kernel::{Layout, refresh_before, ring};
use crate::metropolis::uniform;
use crate::params::Step;

/// Reads per block: one 512-bit register of `f32`.
pub(super) const LANES: usize = 16;

/// One row of the block: spin `j` of one replica (or its field) in all 16 reads, on one cache
/// line.
#[repr(C, align(64))]
#[derive(Clone, Copy)]
struct Line([f32; LANES]);

impl Line {
    #[inline(always)]
    fn load(&self) -> __m512 {
        // SAFETY: a `Line` is 16 `f32` on a 64-byte boundary, exactly what the load reads.
        unsafe { _mm512_load_ps(self.0.as_ptr()) }
    }

    #[inline(always)]
    fn store(&mut self, value: __m512) {
        // SAFETY: as in `load`, for writing.
        unsafe { _mm512_store_ps(self.0.as_mut_ptr(), value) }
    }
}

/// Whether this CPU runs the kernel.
pub(super) fn available() -> bool {
    std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("fma")
}

/// The block's state as the generic lane kernel holds it: `replicas x n` rows of spins and of
/// fields, and the four Xoshiro256++ words of every lane.
pub(super) struct BlockState<'a> {
    pub(super) replicas: usize,
    pub(super) spins: &'a mut [[f32; LANES]],
    pub(super) field: &'a mut [[f32; LANES]],
    pub(super) rng: &'a mut [[u64; LANES]; 4],
}

/// Runs the whole schedule on the block, or returns `false` (and touches nothing) where the CPU
/// lacks AVX-512.
pub(super) fn anneal(
    state: BlockState<'_>,
    layout: &Layout<f32>,
    steps: &[Step],
    sweeps_per_step: usize,
) -> bool {
    if !available() || layout.n == 0 {
        return false;
    }
    let lines = |rows: &[[f32; LANES]]| rows.iter().map(|&r| Line(r)).collect::<Vec<_>>();
    let mut block = Lines {
        replicas: state.replicas,
        spins: lines(state.spins),
        field: lines(state.field),
    };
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
struct Lines {
    replicas: usize,
    spins: Vec<Line>,
    field: Vec<Line>,
}

/// Xoshiro256++ for 16 lanes: each of the four state words in two registers (lanes 0-7, 8-15).
struct Generators {
    s: [[__m512i; 2]; 4],
}

impl Generators {
    #[target_feature(enable = "avx512f")]
    fn load(words: &[[u64; LANES]; 4]) -> Self {
        let half = |w: &[u64; LANES], h: usize| {
            // SAFETY: 8 words from offset 0 or 8 of a 16-word array.
            unsafe { _mm512_loadu_si512(w[8 * h..].as_ptr().cast()) }
        };
        Generators {
            s: std::array::from_fn(|k| [half(&words[k], 0), half(&words[k], 1)]),
        }
    }

    #[target_feature(enable = "avx512f")]
    fn store(&self, words: &mut [[u64; LANES]; 4]) {
        for (w, regs) in words.iter_mut().zip(&self.s) {
            for (h, &r) in regs.iter().enumerate() {
                // SAFETY: 8 words to offset 0 or 8 of a 16-word array.
                unsafe { _mm512_storeu_si512(w[8 * h..].as_mut_ptr().cast(), r) };
            }
        }
    }

    /// The next output of every lane, as (lanes 0-7, lanes 8-15).
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn next(&mut self) -> [__m512i; 2] {
        std::array::from_fn(|h| {
            let [a, b, c, d] = [self.s[0][h], self.s[1][h], self.s[2][h], self.s[3][h]];
            let out = _mm512_add_epi64(_mm512_rol_epi64::<23>(_mm512_add_epi64(a, d)), a);
            let t = _mm512_slli_epi64::<17>(b);
            let c2 = _mm512_xor_si512(c, a);
            let d2 = _mm512_xor_si512(d, b);
            self.s[1][h] = _mm512_xor_si512(b, c2);
            self.s[0][h] = _mm512_xor_si512(a, d2);
            self.s[2][h] = _mm512_xor_si512(c2, t);
            self.s[3][h] = _mm512_rol_epi64::<45>(d2);
            out
        })
    }
}

/// A step's parameters, broadcast.
struct StepLanes {
    beta: __m512,
    w_plus: __m512,
    inv_replicas: __m512,
}

/// Relative half-width of the band, as in `real.rs`.
const BAND: f32 = 3e-5;
/// `2^-23`.
const ULP_23: f32 = 1.0 / 8_388_608.0;

/// `exp(-x)` for `0 <= x <= 80` in all lanes: the degree-5 approximation of
/// `real::approx_exp_neg_f32` (fused variant).
#[inline]
#[target_feature(enable = "avx512f,fma")]
fn exp_neg(x: __m512) -> __m512 {
    let y = _mm512_mul_ps(x, _mm512_set1_ps(std::f32::consts::LOG2_E));
    let k = _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(y);
    let z = _mm512_mul_ps(_mm512_sub_ps(k, y), _mm512_set1_ps(std::f32::consts::LN_2));
    let z2 = _mm512_mul_ps(z, z);
    let p01 = _mm512_add_ps(_mm512_set1_ps(1.0), z);
    let p23 = _mm512_fmadd_ps(z, _mm512_set1_ps(1.0 / 6.0), _mm512_set1_ps(0.5));
    let p45 = _mm512_fmadd_ps(z, _mm512_set1_ps(1.0 / 120.0), _mm512_set1_ps(1.0 / 24.0));
    let q = _mm512_fmadd_ps(p23, z2, p01);
    let poly = _mm512_fmadd_ps(p45, _mm512_mul_ps(z2, z2), q);
    // poly * 2^-k in one instruction.
    _mm512_scalef_ps(poly, _mm512_sub_ps(_mm512_setzero_ps(), k))
}

/// The 23-bit uniforms `u23` of the 16 draws (the top 23 bits of each word, as in `real.rs`).
#[inline]
#[target_feature(enable = "avx512f")]
fn uniform_23(bits: [__m512i; 2]) -> __m512 {
    // The high 32-bit halves of the 16 words, in lane order.
    let odd = _mm512_setr_epi32(1, 3, 5, 7, 9, 11, 13, 15, 17, 19, 21, 23, 25, 27, 29, 31);
    let high = _mm512_permutex2var_epi32(bits[0], odd, bits[1]);
    let mantissa = _mm512_or_si512(_mm512_srli_epi32::<9>(high), _mm512_set1_epi32(0x3f80_0000));
    _mm512_sub_ps(_mm512_castsi512_ps(mantissa), _mm512_set1_ps(1.0))
}

impl Lines {
    #[target_feature(enable = "avx512f,fma")]
    fn anneal(
        &mut self,
        rng: &mut [[u64; LANES]; 4],
        layout: &Layout<f32>,
        steps: &[Step],
        sweeps_per_step: usize,
    ) {
        let mut generators = Generators::load(rng);
        let inv_replicas = _mm512_set1_ps((1.0 / self.replicas as f64) as f32);
        for (t, step) in steps.iter().enumerate() {
            if refresh_before::<f32>(t) {
                self.refresh_fields(layout);
            }
            let lanes = StepLanes {
                beta: _mm512_set1_ps(step.beta as f32),
                w_plus: _mm512_set1_ps(step.w_plus as f32),
                inv_replicas,
            };
            for _ in 0..sweeps_per_step {
                if self.replicas > 1 {
                    self.sweep::<true>(layout, &lanes, &mut generators);
                } else {
                    self.sweep::<false>(layout, &lanes, &mut generators);
                }
            }
        }
        generators.store(rng);
    }

    /// The generic kernel's refresh: every field summed in `f64` in CSR order, then rounded.
    fn refresh_fields(&mut self, layout: &Layout<f32>) {
        let n = layout.n;
        for l in 0..self.replicas {
            let spins = &self.spins[l * n..(l + 1) * n];
            for j in 0..n {
                let mut sum = [layout.bias(j); LANES];
                for (k, coupling) in layout.neighbours_in_f64(j) {
                    for (s, &spin) in sum.iter_mut().zip(&spins[k].0) {
                        *s += coupling * f64::from(spin);
                    }
                }
                self.field[l * n + j] = Line(sum.map(|s| s as f32));
            }
        }
    }

    #[target_feature(enable = "avx512f,fma")]
    fn sweep<const QUANTUM: bool>(
        &mut self,
        layout: &Layout<f32>,
        step: &StepLanes,
        generators: &mut Generators,
    ) {
        let n = layout.n;
        for l in 0..self.replicas {
            let offsets = ring(l, self.replicas, n);
            for j in 0..n {
                self.attempt::<QUANTUM>(layout, offsets, j, step, generators);
            }
        }
    }

    /// One Metropolis attempt on spin `j` of the replica at `offsets`, in all 16 lanes.
    #[inline]
    #[target_feature(enable = "avx512f,fma")]
    fn attempt<const QUANTUM: bool>(
        &mut self,
        layout: &Layout<f32>,
        (base, prev, next): (usize, usize, usize),
        j: usize,
        step: &StepLanes,
        generators: &mut Generators,
    ) {
        let idx = base + j;
        let s = self.spins[idx].load();
        let f = self.field[idx].load();
        let minus_two_s = _mm512_mul_ps(_mm512_set1_ps(-2.0), s);
        let delta = if QUANTUM {
            let neighbours =
                _mm512_add_ps(self.spins[prev + j].load(), self.spins[next + j].load());
            let inner = _mm512_sub_ps(
                _mm512_mul_ps(f, step.inv_replicas),
                _mm512_mul_ps(step.w_plus, neighbours),
            );
            _mm512_mul_ps(minus_two_s, inner)
        } else {
            _mm512_mul_ps(minus_two_s, f)
        };
        let flip = decide(delta, step.beta, generators.next());
        let (bits_of_s, sign) = (_mm512_castps_si512(s), _mm512_set1_epi32(i32::MIN));
        let flipped = _mm512_mask_xor_epi32(bits_of_s, flip, bits_of_s, sign);
        self.spins[idx].store(_mm512_castsi512_ps(flipped));
        let change = _mm512_maskz_mov_ps(flip, minus_two_s);
        let (from, to) = (layout.start[j], layout.start[j + 1]);
        let field = &mut self.field[base..base + layout.n];
        for (&k, &coupling) in layout.neighbour[from..to]
            .iter()
            .zip(&layout.coupling[from..to])
        {
            let row = &mut field[k as usize];
            let term = _mm512_mul_ps(change, _mm512_set1_ps(coupling));
            row.store(_mm512_add_ps(row.load(), term));
        }
    }
}

/// Which lanes flip: every lane whose move is not uphill, and an uphill one where
/// `u < exp(-beta dE)` for the 52-bit uniform `u` of its draw (the fast test where it is sure,
/// libm in the band), exactly as `real::accepts`.
#[inline]
#[target_feature(enable = "avx512f,fma")]
fn decide(delta: __m512, beta: __m512, bits: [__m512i; 2]) -> __mmask16 {
    let u23 = uniform_23(bits);
    let x = _mm512_mul_ps(beta, delta);
    let p = exp_neg(_mm512_min_ps(x, _mm512_set1_ps(80.0)));
    let below = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(
        _mm512_add_ps(u23, _mm512_set1_ps(ULP_23)),
        _mm512_mul_ps(p, _mm512_set1_ps(1.0 - BAND)),
    );
    let inside =
        _mm512_cmp_ps_mask::<_CMP_LT_OQ>(u23, _mm512_mul_ps(p, _mm512_set1_ps(1.0 + BAND)));
    let uphill = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(delta, _mm512_setzero_ps());
    let flip = !uphill | below;
    let unsure = uphill & inside & !below;
    if unsure != 0 {
        decide_with_libm(flip, unsure, bits, x)
    } else {
        flip
    }
}

/// The lanes in `unsure` decided by libm on their 52-bit uniforms, as the generic kernel does.
#[cold]
#[target_feature(enable = "avx512f")]
fn decide_with_libm(
    flip: __mmask16,
    unsure: __mmask16,
    bits: [__m512i; 2],
    x: __m512,
) -> __mmask16 {
    let mut words = [0u64; LANES];
    let mut xs = [0f32; LANES];
    // SAFETY: 16 words and 16 floats into arrays of exactly that size.
    unsafe {
        _mm512_storeu_si512(words.as_mut_ptr().cast(), bits[0]);
        _mm512_storeu_si512(words[8..].as_mut_ptr().cast(), bits[1]);
        _mm512_storeu_ps(xs.as_mut_ptr(), x);
    }
    let mut decided = flip & !unsure;
    for i in 0..LANES {
        if unsure >> i & 1 == 1 && uniform(words[i]) < (-f64::from(xs[i])).exp() {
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

    /// 16 lanes from arrays.
    #[target_feature(enable = "avx512f")]
    fn lanes(values: &[f32; LANES]) -> __m512 {
        // SAFETY: 16 floats.
        unsafe { _mm512_loadu_ps(values.as_ptr()) }
    }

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

    #[target_feature(enable = "avx512f")]
    fn unpack(v: __m512) -> [f32; LANES] {
        let mut out = [0f32; LANES];
        // SAFETY: 16 floats.
        unsafe { _mm512_storeu_ps(out.as_mut_ptr(), v) };
        out
    }

    #[test]
    fn the_approximation_is_within_the_bound_the_band_assumes() {
        if !available() {
            eprintln!("no AVX-512 on this CPU: the kernel is not used here");
            return;
        }
        let mut worst: f64 = 0.0;
        for start in (0..800_000).step_by(LANES) {
            let x: [f32; LANES] = std::array::from_fn(|i| (start + i) as f32 * 1e-4);
            // SAFETY: `available()` checked the features.
            let p = unsafe { unpack(exp_neg(lanes(&x))) };
            for (&x, &p) in x.iter().zip(&p) {
                let exact = (-f64::from(x)).exp();
                worst = worst.max(((f64::from(p) - exact) / exact).abs());
            }
        }
        // The band (3e-5) is three times the bound the decisions rely on (1e-5).
        assert!(
            worst < 1e-5 && worst > 1e-7,
            "worst relative error {worst:e}"
        );
    }

    #[test]
    fn decisions_equal_the_scalar_kernels() {
        if !available() {
            eprintln!("no AVX-512 on this CPU: the kernel is not used here");
            return;
        }
        let check = |delta: [f32; LANES], beta: f32, bits: [u64; LANES]| {
            // SAFETY: `available()` checked the features.
            let mask = unsafe { decide(lanes(&delta), _mm512_set1_ps(beta), words(&bits)) };
            for i in 0..LANES {
                // Not uphill (NaN included) flips, as in the scalar kernel.
                let uphill = delta[i] > 0.0;
                let scalar = !uphill || accepts(beta * delta[i], bits[i]);
                assert_eq!(
                    mask >> i & 1 == 1,
                    scalar,
                    "dE = {}, bits = {}",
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
        // Uniforms right at exp(-x), where libm decides, and below 2^-23.
        for x in [0.1f32, 1.0, 7.3, 17.0, 30.0, 60.0, 90.0] {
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
