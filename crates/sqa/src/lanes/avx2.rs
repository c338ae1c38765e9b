//! The lane kernel written out for AVX2 (`f64`), for CPUs without AVX-512 (Zen 3 and older,
//! most laptops): random-site sweeps in blocks of 8 or 16 reads (the paper's FERL anneal, 16
//! reads x 180 steps of 16 attempts on 16 spins, runs here), and sequential sweeps in blocks of
//! 8 reads (the route splits sequential `f64` reads into such blocks on AVX2 CPUs: faster than
//! blocks of 16), in groups of four lanes.
//!
//! It is the generic lane kernel's algorithm, operation for operation where the result depends
//! on it, so it stays bit-identical to the scalar kernel (the lane tests compare them whenever
//! the CPU has AVX2). What the compiler did not do with the generic code, and this does:
//! * the lanes' draws for the next 32 attempts are made ahead of them (they do not depend on
//!   the spins), two groups' Xoshiro256++ chains at a time in registers, the rotations as shift
//!   pairs (AVX2 has no 64-bit rotation; the compiler moved every lane to a general register
//!   for them); sites, replicas and offsets are computed there too, in vector registers;
//! * random sites: spins, fields and imaginary-time neighbours come in with `vgatherqpd`, and
//!   with one replica the rows hold `s f` instead of `f` during the anneal (one gather per
//!   attempt instead of two, exact both ways as `s` is +-1); the decision is a bit mask, and
//!   only the flipped lanes are visited (by their bits), for their scalar neighbour updates;
//! * sequential sweeps: the decision stays a vector mask end to end, and the neighbours' fields
//!   are updated with one fused multiply-add per group of four lanes;
//! * `2^-k` of the `exp` approximation is built in the exponent bits.
//!
//! Operations whose rounding matters are the generic kernel's, in its order: `dE` as
//! `(-2 s) (f / N_r - w (s_prev + s_next))` (or `(-2 s) f` with one replica) with separate
//! multiplies and subtractions, a neighbour's field as `f + c J` (unfused for random sites;
//! fused for sequential sweeps, exact there because `c J` is, see `Block::sequential_attempt`).
//! The approximation of `exp(-x)` is fused; its variant changes no decision (the band hands
//! every doubtful case to libm, [`crate::metropolis`]).
//!
//! Tried and dropped: deciding in the log domain (thresholds `-ln u` made with the draws, so
//! that no `exp` sits between one flip and the next decision): the logarithm's division cost
//! more than the shorter chain saved, in random sites and in sequential sweeps alike.
//!
//! Everything here runs only behind [`anneal`], after [`crate::cpu::avx2`] found the CPU
//! features.

#![allow(unsafe_code)]

use std::arch::x86_64::*;

use crate::lane::Line;
use crate::layout::{Layout, ring};
use crate::metropolis::ROUNDING;
use crate::params::{Step, SweepOrder};

/// Most groups of four lanes in a block (16 reads).
const GROUPS: usize = 4;

/// Relative half-width of the band where libm decides: 3.6 times the error bound of
/// [`exp_neg`] (`8.4e-5`). Wider than the scalar kernel's (`1e-9`, for its degree-8
/// polynomial), which changes no decision, only how often libm is asked: for about `6e-4 p`
/// of the uphill attempts of acceptance probability `p`.
const BAND: f64 = 3e-4;

/// Whether this kernel runs a lane block of `lanes` reads on `layout`: a block of 8 or 16 `f64`
/// reads, spins, offsets that fit the gathers' 32-bit products, and couplings whose double is
/// finite (the sequential sweep's fused field update is exact only then, see
/// `Block::sequential_attempt`; `Ising::new` refuses the others anyway).
pub(super) fn runs(layout: &Layout<f64>, lanes: usize, replicas: usize) -> bool {
    (lanes == 8 || lanes == 16)
        && layout.n > 0
        && (replicas * layout.n * lanes) < (1 << 31)
        && layout.coupling.iter().all(|&c| (2.0 * c).is_finite())
        && crate::cpu::avx2()
}

/// The block's state as the lane kernel holds it: `replicas x n` rows of `L` spins and of `L`
/// fields, and the four Xoshiro256++ words of every lane.
pub(super) struct BlockState<'a, const L: usize> {
    pub(super) replicas: usize,
    pub(super) spins: &'a mut [Line<[f64; L]>],
    pub(super) field: &'a mut [Line<[f64; L]>],
    pub(super) rng: &'a mut [[u64; L]; 4],
}

/// Runs the whole schedule on the block: random sites, or sequential sweeps (the colour order
/// never comes here).
///
/// # Panics
///
/// If the block's rows or the layout's CSR arrays are inconsistent (they index without bounds
/// checks), or the CPU lacks AVX2 and FMA, or [`runs`] does not hold.
pub(super) fn anneal<const L: usize>(
    state: BlockState<'_, L>,
    layout: &Layout<f64>,
    steps: &[Step],
    (sweeps_per_step, order): (usize, SweepOrder),
) {
    let BlockState {
        replicas,
        spins,
        field,
        rng,
    } = state;
    assert!(runs(layout, L, replicas));
    let n = layout.n;
    assert!(spins.len() == replicas * n && field.len() == replicas * n);
    layout.assert_consistent();
    // With one replica the rows hold `s f` instead of `f` during the anneal (one gather per
    // attempt instead of two; see `Block::attempt`): exact both ways, as `s` is +-1.
    let signed = |spins: &[Line<[f64; L]>], field: &mut [Line<[f64; L]>]| {
        for (s, f) in spins.iter().zip(field.iter_mut()) {
            for (&s, f) in s.iter().zip(f.iter_mut()) {
                *f *= s;
            }
        }
    };
    let random = order == SweepOrder::RandomSite;
    if random && replicas == 1 {
        signed(spins, field);
    }
    let block = Block::<L> {
        replicas,
        n,
        spins: spins.as_mut_ptr().cast(),
        field: field.as_mut_ptr().cast(),
    };
    // SAFETY: `runs` found AVX2 and FMA; the rows and the CSR arrays were checked above.
    unsafe {
        match (random, replicas > 1) {
            (true, true) => block.anneal::<true>(rng, layout, steps, sweeps_per_step),
            (true, false) => block.anneal::<false>(rng, layout, steps, sweeps_per_step),
            (false, true) => block.sequential::<true>(rng, layout, steps, sweeps_per_step),
            (false, false) => block.sequential::<false>(rng, layout, steps, sweeps_per_step),
        }
    }
    if random && replicas == 1 {
        signed(spins, field);
    }
}

/// The block's rows as raw pointers: `replicas x n` rows of `L` values each.
struct Block<const L: usize> {
    replicas: usize,
    n: usize,
    spins: *mut f64,
    field: *mut f64,
}

/// A step's parameters in every lane.
pub(crate) struct StepLanes {
    beta: __m256d,
    w_plus: __m256d,
    inv_replicas: __m256d,
}

impl StepLanes {
    /// `step`'s inverse temperature and replica coupling, and `1 / N_r`, in four lanes each.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn of(step: &Step, replicas: usize) -> Self {
        StepLanes {
            beta: _mm256_set1_pd(step.beta),
            w_plus: _mm256_set1_pd(step.w_plus),
            inv_replicas: _mm256_set1_pd(1.0 / replicas as f64),
        }
    }

    /// `(-2 s, dE)` for flipping spins `s` with cached fields `f`, the generic kernel's formula
    /// in its order: `(-2 s) (f / N_r - w (s_prev + s_next))` with several replicas
    /// (`neighbours` gives `s_prev + s_next`, asked only then), `(-2 s) f` with one.
    #[inline(always)]
    pub(crate) fn energy_change<const QUANTUM: bool>(
        &self,
        s: __m256d,
        f: __m256d,
        neighbours: impl FnOnce() -> __m256d,
    ) -> (__m256d, __m256d) {
        // SAFETY: the callers are compiled with AVX2 (all of this crate's AVX2 code is).
        unsafe {
            let minus_two_s = _mm256_mul_pd(_mm256_set1_pd(-2.0), s);
            let delta = if QUANTUM {
                let inner = _mm256_sub_pd(
                    _mm256_mul_pd(f, self.inv_replicas),
                    _mm256_mul_pd(self.w_plus, neighbours()),
                );
                _mm256_mul_pd(minus_two_s, inner)
            } else {
                _mm256_mul_pd(minus_two_s, f)
            };
            (minus_two_s, delta)
        }
    }

    /// [`decide_lanes`] at this step's inverse temperature.
    #[inline(always)]
    pub(crate) fn decide(&self, delta: __m256d, bits: __m256i) -> (__m256d, __m256d) {
        decide_lanes(delta, self.beta, bits)
    }

    /// [`decide_four_with_libm`] at this step's inverse temperature.
    #[inline(always)]
    pub(crate) fn decide_with_libm(
        &self,
        delta: __m256d,
        bits: __m256i,
        accept: __m256d,
        unsure: __m256d,
    ) -> __m256d {
        // SAFETY: the callers are compiled with AVX2 (all of this crate's AVX2 code is).
        unsafe { decide_four_with_libm(delta, self.beta, bits, accept, unsure) }
    }
}

/// Attempts whose draws are made ahead of them at a time (their buffers stay in L1).
const CHUNK: usize = 32;

/// The draws of up to [`CHUNK`] attempts in every lane, made before the attempts (they do not
/// depend on the spins): per attempt and group of four lanes, the offset of the lane's spin in
/// the block's values (`row L + lane`), its site, the offsets of the same site in the two
/// imaginary-time neighbours (several replicas only), and the decision word.
struct Draws {
    at: [[__m256i; GROUPS]; CHUNK],
    site: [[__m256i; GROUPS]; CHUNK],
    prev: [[__m256i; GROUPS]; CHUNK],
    next: [[__m256i; GROUPS]; CHUNK],
    bits: [[__m256i; GROUPS]; CHUNK],
}

impl<const L: usize> Block<L> {
    /// Groups of four lanes in the block.
    const G: usize = L / 4;

    /// # Safety
    ///
    /// AVX2 and FMA; `self` and `layout` as [`anneal`] checked them.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn anneal<const QUANTUM: bool>(
        &self,
        rng: &mut [[u64; L]; 4],
        layout: &Layout<f64>,
        steps: &[Step],
        sweeps_per_step: usize,
    ) {
        let zero = _mm256_setzero_si256();
        let mut draws = Draws {
            at: [[zero; GROUPS]; CHUNK],
            site: [[zero; GROUPS]; CHUNK],
            prev: [[zero; GROUPS]; CHUNK],
            next: [[zero; GROUPS]; CHUNK],
            bits: [[zero; GROUPS]; CHUNK],
        };
        let attempts = self.n * self.replicas;
        for step in steps {
            let lanes = StepLanes::of(step, self.replicas);
            for _ in 0..sweeps_per_step {
                for first in (0..attempts).step_by(CHUNK) {
                    let count = CHUNK.min(attempts - first);
                    self.draw::<QUANTUM>(rng, &mut draws, count);
                    for a in 0..count {
                        // SAFETY: the function's contract; `draw` filled attempt `a`.
                        unsafe { self.attempt::<QUANTUM>(layout, &lanes, &draws, a) };
                    }
                }
            }
        }
    }

    /// Sequential sweeps: spin after spin of replica after replica, one decision word per
    /// attempt, drawn ahead a chunk at a time.
    ///
    /// # Safety
    ///
    /// As [`Self::anneal`].
    #[target_feature(enable = "avx2,fma")]
    unsafe fn sequential<const QUANTUM: bool>(
        &self,
        rng: &mut [[u64; L]; 4],
        layout: &Layout<f64>,
        steps: &[Step],
        sweeps_per_step: usize,
    ) {
        let mut bits = [[_mm256_setzero_si256(); GROUPS]; CHUNK];
        let n = self.n;
        for step in steps {
            let lanes = StepLanes::of(step, self.replicas);
            for _ in 0..sweeps_per_step {
                for l in 0..self.replicas {
                    let rows = ring(l, self.replicas, n);
                    for first in (0..n).step_by(CHUNK) {
                        let count = CHUNK.min(n - first);
                        self.draw_words(rng, &mut bits, count);
                        for (a, words) in bits.iter().enumerate().take(count) {
                            // SAFETY: the function's contract; `first + a < n`.
                            unsafe {
                                self.sequential_attempt::<QUANTUM>(
                                    layout,
                                    &lanes,
                                    rows,
                                    first + a,
                                    words,
                                )
                            };
                        }
                    }
                }
            }
        }
    }

    /// The decision words of the next `count` attempts of every lane.
    #[target_feature(enable = "avx2")]
    fn draw_words(
        &self,
        rng: &mut [[u64; L]; 4],
        bits: &mut [[__m256i; GROUPS]; CHUNK],
        count: usize,
    ) {
        Xoshiro4::in_pairs(rng, count, |a, g, state| bits[a][g] = state.next());
    }

    /// One sequential attempt on spin `j` of the replica at `base` (imaginary-time neighbours at
    /// `prev` and `next`) in every lane: the generic kernel's `attempt`, with the neighbours'
    /// fields as `f + c J` fused (`c` is 0 or +-2, so `c J` is exact: `runs` checked that `2 J`
    /// is finite, and the fused form rounds as the generic kernel's two steps). The annealer
    /// sends sequential sweeps here in blocks of 8 reads only: two of them are 10 % faster
    /// than one of 16 (its rows are two cache lines, and the lanes of 16 crowd the registers).
    ///
    /// # Safety
    ///
    /// As [`Self::anneal`], and `j < n`.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn sequential_attempt<const QUANTUM: bool>(
        &self,
        layout: &Layout<f64>,
        step: &StepLanes,
        (base, prev, next): (usize, usize, usize),
        j: usize,
        bits: &[__m256i; GROUPS],
    ) {
        let mut change = [_mm256_setzero_pd(); GROUPS];
        let sign = _mm256_set1_pd(-0.0);
        for g in 0..Self::G {
            // SAFETY: `base + j`, `prev + j` and `next + j` are rows below `replicas x n` (the
            // caller's contract), and `4 g + 4 <= L` values of each.
            unsafe {
                let at = |row: usize| (row + j) * L + 4 * g;
                let s = _mm256_loadu_pd(self.spins.add(at(base)));
                let f = _mm256_loadu_pd(self.field.add(at(base)));
                let (minus_two_s, delta) = step.energy_change::<QUANTUM>(s, f, || {
                    _mm256_add_pd(
                        _mm256_loadu_pd(self.spins.add(at(prev))),
                        _mm256_loadu_pd(self.spins.add(at(next))),
                    )
                });
                let (mut accept, unsure) = step.decide(delta, bits[g]);
                if _mm256_movemask_pd(unsure) != 0 {
                    accept = step.decide_with_libm(delta, bits[g], accept, unsure);
                }
                // A flip negates the spin (its sign bit) and adds `-2 s` to the neighbours.
                _mm256_storeu_pd(
                    self.spins.add(at(base)),
                    _mm256_xor_pd(s, _mm256_and_pd(accept, sign)),
                );
                change[g] = _mm256_and_pd(accept, minus_two_s);
            }
        }
        // SAFETY: `j < n` and the CSR arrays as `anneal` checked them.
        let (from, to) = unsafe {
            (
                *layout.start.get_unchecked(j),
                *layout.start.get_unchecked(j + 1),
            )
        };
        for e in from..to {
            // SAFETY: every neighbour is below `n`, so its row is inside the replica's rows.
            unsafe {
                let row = self
                    .field
                    .add((base + *layout.neighbour.get_unchecked(e) as usize) * L);
                let coupling = _mm256_set1_pd(*layout.coupling.get_unchecked(e));
                for (g, &c) in change.iter().enumerate().take(Self::G) {
                    let f = row.add(4 * g);
                    _mm256_storeu_pd(f, _mm256_fmadd_pd(c, coupling, _mm256_loadu_pd(f)));
                }
            }
        }
    }

    /// The draws of the next `count` attempts of every lane, as the scalar kernel makes them
    /// (stream contract 2: one word per attempt, its high half for the site and replica, its
    /// low half for the decision), with the sites, replicas and offsets they give.
    #[target_feature(enable = "avx2")]
    fn draw<const QUANTUM: bool>(&self, rng: &mut [[u64; L]; 4], draws: &mut Draws, count: usize) {
        let sites = _mm256_set1_epi64x(self.n as i64);
        let slices = _mm256_set1_epi64x(self.replicas as i64);
        let line = _mm256_set1_epi64x(L as i64);
        let last = _mm256_set1_epi64x(self.replicas as i64 - 1);
        let one = _mm256_set1_epi64x(1);
        // `layout::random_site`: `h n` of the high half `h`, its high word the site, its low
        // word times `replicas` (`mul_epu32` takes the low words) the replica's high word.
        // The offset of `site` in replica `slice`, in lanes `4 g..4 g + 4`.
        let at = |slice: __m256i, site: __m256i, g: usize| {
            let lane = _mm256_add_epi64(
                _mm256_setr_epi64x(0, 1, 2, 3),
                _mm256_set1_epi64x(4 * g as i64),
            );
            let row = _mm256_add_epi64(_mm256_mul_epu32(slice, sites), site);
            _mm256_add_epi64(_mm256_mul_epu32(row, line), lane)
        };
        Xoshiro4::in_pairs(rng, count, |a, g, state| {
            let word = state.next();
            let scaled = _mm256_mul_epu32(_mm256_srli_epi64::<32>(word), sites);
            let site = _mm256_srli_epi64::<32>(scaled);
            draws.site[a][g] = site;
            if QUANTUM {
                let slice = _mm256_srli_epi64::<32>(_mm256_mul_epu32(scaled, slices));
                let first = _mm256_cmpeq_epi64(slice, _mm256_setzero_si256());
                let end = _mm256_cmpeq_epi64(slice, last);
                let prev = _mm256_blendv_epi8(_mm256_sub_epi64(slice, one), last, first);
                let next = _mm256_andnot_si256(end, _mm256_add_epi64(slice, one));
                draws.at[a][g] = at(slice, site, g);
                draws.prev[a][g] = at(prev, site, g);
                draws.next[a][g] = at(next, site, g);
            } else {
                draws.at[a][g] = at(_mm256_setzero_si256(), site, g);
            }
            // `layout::decision_bits`.
            draws.bits[a][g] = _mm256_slli_epi64::<32>(word);
        });
    }

    /// Attempt `a` of the draws in every lane, each at its own site and replica: spins, fields
    /// (and imaginary-time neighbours) gathered, energy changes and decisions in lanes, the
    /// flipped lanes' neighbours one lane at a time.
    ///
    /// # Safety
    ///
    /// As [`Self::anneal`], and attempt `a` drawn by [`Self::draw`].
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn attempt<const QUANTUM: bool>(
        &self,
        layout: &Layout<f64>,
        step: &StepLanes,
        draws: &Draws,
        a: usize,
    ) {
        let mut s = [_mm256_setzero_pd(); GROUPS];
        let mut delta = [_mm256_setzero_pd(); GROUPS];
        let minus_two = _mm256_set1_pd(-2.0);
        for g in 0..Self::G {
            // SAFETY: every site is below `n` and every replica below `replicas`, so every
            // element gathered lies in the `replicas x n` rows of `L` values (checked by the
            // caller), and `runs` keeps the offsets below 2^31.
            let f = unsafe { _mm256_i64gather_pd::<8>(self.field, draws.at[a][g]) };
            if !QUANTUM {
                // One replica: the row holds `s f`, and `-2 (s f)` is `(-2 s) f` exactly (both
                // products are exact up to overflow, which they share).
                delta[g] = _mm256_mul_pd(minus_two, f);
                continue;
            }
            // SAFETY: as above.
            let spin = unsafe { _mm256_i64gather_pd::<8>(self.spins, draws.at[a][g]) };
            s[g] = spin;
            // SAFETY (the closure): as above, for the same site in the neighbouring replicas.
            delta[g] = step
                .energy_change::<QUANTUM>(spin, f, || unsafe {
                    _mm256_add_pd(
                        _mm256_i64gather_pd::<8>(self.spins, draws.prev[a][g]),
                        _mm256_i64gather_pd::<8>(self.spins, draws.next[a][g]),
                    )
                })
                .1;
        }
        let flip = decide::<L>(&delta, step.beta, &draws.bits[a]);
        if flip == 0 {
            return;
        }
        let mut old = [0f64; L];
        for g in (0..Self::G).filter(|_| QUANTUM) {
            // SAFETY: four doubles at `4 g < L`.
            unsafe { _mm256_storeu_pd(old[4 * g..].as_mut_ptr(), s[g]) };
        }
        // SAFETY: `Draws` holds words; the arrays of one attempt are `L` words long at least.
        let (at, site) = unsafe {
            (
                &*draws.at[a].as_ptr().cast::<[u64; L]>(),
                &*draws.site[a].as_ptr().cast::<[u64; L]>(),
            )
        };
        let mut pending = flip;
        while pending != 0 {
            let i = pending.trailing_zeros() as usize;
            pending &= pending - 1;
            // SAFETY: `i < L`, every offset inside the rows and every neighbour below `n`
            // (checked by the caller), so the neighbours' offsets are inside the rows too.
            unsafe {
                if QUANTUM {
                    self.flip(layout, at[i] as usize, site[i] as usize, old[i]);
                } else {
                    self.flip_signed(layout, at[i] as usize, site[i] as usize);
                }
            }
        }
    }

    /// [`Self::flip`] where the rows hold `s f` (one replica): the flipped spin's own value
    /// changes sign (its field does not change), and a neighbour's `s_k f_k` becomes
    /// `s_k f_k + s_k (c J)`, which is `s_k (f_k + c J)` exactly (`s_k` is +-1 and rounding to
    /// nearest is symmetric), so the fields are those of the generic kernel, signs aside.
    ///
    /// # Safety
    ///
    /// As [`Self::flip`].
    #[inline(always)]
    unsafe fn flip_signed(&self, layout: &Layout<f64>, at: usize, j: usize) {
        // SAFETY: the function's contract.
        unsafe {
            let s = *self.spins.add(at);
            *self.spins.add(at) = -s;
            *self.field.add(at) = -*self.field.add(at);
            let change = -2.0 * s;
            let first = at - j * L;
            let (from, to) = (
                *layout.start.get_unchecked(j),
                *layout.start.get_unchecked(j + 1),
            );
            for e in from..to {
                let k = first + *layout.neighbour.get_unchecked(e) as usize * L;
                *self.field.add(k) +=
                    *self.spins.add(k) * (change * *layout.coupling.get_unchecked(e));
            }
        }
    }

    /// Flips the spin at offset `at` (spin `j` of its replica, in its lane; it was `s`) and
    /// adds the change to its neighbours' fields in CSR order, `f + c J` as the generic kernel.
    ///
    /// # Safety
    ///
    /// `at` an offset of [`Draws`] for site `j`, and the layout's CSR arrays as [`anneal`]
    /// checked them.
    #[inline(always)]
    unsafe fn flip(&self, layout: &Layout<f64>, at: usize, j: usize, s: f64) {
        // SAFETY: the function's contract.
        unsafe {
            *self.spins.add(at) = -s;
            let change = -2.0 * s;
            let first = at - j * L; // the lane's spin 0 of the same replica
            let (from, to) = (
                *layout.start.get_unchecked(j),
                *layout.start.get_unchecked(j + 1),
            );
            for e in from..to {
                let k = *layout.neighbour.get_unchecked(e) as usize;
                let f = self.field.add(first + k * L);
                *f += change * *layout.coupling.get_unchecked(e);
            }
        }
    }
}

/// Xoshiro256++ for four lanes in registers: the four state words of lanes `4 g..4 g + 4`.
pub(crate) struct Xoshiro4([__m256i; 4]);

impl Xoshiro4 {
    /// Calls `each(a, g, generator)` for every attempt `a` below `count` and every group `g` of
    /// the `L / 4` groups of lanes (an even number), two groups at a time: their generators in
    /// registers, two independent chains of steps, stored back at the end.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn in_pairs<const L: usize>(
        rng: &mut [[u64; L]; 4],
        count: usize,
        mut each: impl FnMut(usize, usize, &mut Xoshiro4),
    ) {
        for pair in (0..L / 4).step_by(2) {
            let mut states = [Xoshiro4::load(rng, pair), Xoshiro4::load(rng, pair + 1)];
            for a in 0..count {
                for (h, state) in states.iter_mut().enumerate() {
                    each(a, pair + h, state);
                }
            }
            states[0].store(rng, pair);
            states[1].store(rng, pair + 1);
        }
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn load<const L: usize>(words: &[[u64; L]; 4], g: usize) -> Self {
        // By reference: `words.map` would copy all `4 L` words first (a `memcpy` per load).
        let word = |w: &[u64; L]| {
            // SAFETY: four words at `4 g < L` (the callers' groups).
            unsafe { _mm256_loadu_si256(w[4 * g..4 * g + 4].as_ptr().cast()) }
        };
        Xoshiro4([
            word(&words[0]),
            word(&words[1]),
            word(&words[2]),
            word(&words[3]),
        ])
    }

    #[inline]
    #[target_feature(enable = "avx2")]
    fn store<const L: usize>(&self, words: &mut [[u64; L]; 4], g: usize) {
        for (w, &s) in words.iter_mut().zip(&self.0) {
            // SAFETY: four words at `4 g < L`.
            unsafe { _mm256_storeu_si256(w[4 * g..4 * g + 4].as_mut_ptr().cast(), s) };
        }
    }

    /// The next word of every lane's stream (`stream::next_in_lanes`, bit for bit).
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(crate) fn next(&mut self) -> __m256i {
        let rotate = |x: __m256i, k: i32| match k {
            23 => _mm256_or_si256(_mm256_slli_epi64::<23>(x), _mm256_srli_epi64::<41>(x)),
            _ => _mm256_or_si256(_mm256_slli_epi64::<45>(x), _mm256_srli_epi64::<19>(x)),
        };
        let [a, b, c, d] = self.0;
        let word = _mm256_add_epi64(rotate(_mm256_add_epi64(a, d), 23), a);
        let t = _mm256_slli_epi64::<17>(b);
        let c2 = _mm256_xor_si256(c, a);
        let d2 = _mm256_xor_si256(d, b);
        self.0 = [
            _mm256_xor_si256(a, d2),
            _mm256_xor_si256(b, c2),
            _mm256_xor_si256(c2, t),
            rotate(d2, 45),
        ];
        word
    }
}

/// The Metropolis decisions of the lanes as a bit mask (lane `i` is bit `i`): downhill and flat
/// moves always, uphill ones by the fast two-sided test, libm in its band (exactly
/// `lanes::decide`).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn decide<const L: usize>(
    delta: &[__m256d; GROUPS],
    beta: __m256d,
    bits: &[__m256i; GROUPS],
) -> u32 {
    let (mut flip, mut unsure_uphill) = (0u32, 0u32);
    for g in 0..L / 4 {
        let (accept, unsure) = decide_lanes(delta[g], beta, bits[g]);
        flip |= (_mm256_movemask_pd(accept) as u32) << (4 * g);
        unsure_uphill |= (_mm256_movemask_pd(unsure) as u32) << (4 * g);
    }
    if unsure_uphill != 0 {
        flip = decide_with_libm::<L>(delta, beta, bits, flip, unsure_uphill);
    }
    flip
}

/// The decisions of four lanes as masks: `(accepted, unsure)`, where the uphill moves whose
/// draw fell in the band are unsure (libm decides them).
#[inline(always)]
fn decide_lanes(delta: __m256d, beta: __m256d, bits: __m256i) -> (__m256d, __m256d) {
    // SAFETY: the callers are compiled with AVX2 and FMA (all of this module's are).
    unsafe {
        let x = _mm256_mul_pd(beta, delta);
        // Not uphill: `dE <= 0`, or NaN (which only a flat or downhill move can give).
        let flat_or_downhill = _mm256_cmp_pd::<_CMP_NGT_UQ>(delta, _mm256_setzero_pd());
        // `clamped_probability`: the approximation at `min(x, 37.5)`, 0 from 745 on (and for
        // NaN, which only a flat or downhill move can give).
        let p = exp_neg(_mm256_min_pd(x, _mm256_set1_pd(37.5)));
        let p = _mm256_and_pd(p, _mm256_cmp_pd::<_CMP_LT_OQ>(x, _mm256_set1_pd(745.0)));
        // `uniform`: the top 52 bits as `1.k - 1`.
        let one = _mm256_set1_epi64x(0x3ff0_0000_0000_0000);
        let u = _mm256_sub_pd(
            _mm256_castsi256_pd(_mm256_or_si256(_mm256_srli_epi64::<12>(bits), one)),
            _mm256_set1_pd(1.0),
        );
        let below = _mm256_cmp_pd::<_CMP_LT_OQ>(u, _mm256_mul_pd(p, _mm256_set1_pd(1.0 - BAND)));
        let within = _mm256_cmp_pd::<_CMP_LT_OQ>(u, _mm256_mul_pd(p, _mm256_set1_pd(1.0 + BAND)));
        let accept = _mm256_or_pd(flat_or_downhill, below);
        // Uphill, not below and within: `within` and not accepted.
        let unsure = _mm256_andnot_pd(accept, within);
        (accept, unsure)
    }
}

/// Libm's decisions for the `unsure` lanes of four, the others' `accept` kept (masks).
#[cold]
#[target_feature(enable = "avx2")]
fn decide_four_with_libm(
    delta: __m256d,
    beta: __m256d,
    bits: __m256i,
    accept: __m256d,
    unsure: __m256d,
) -> __m256d {
    let mut d = [_mm256_setzero_pd(); GROUPS];
    let mut b = [_mm256_setzero_si256(); GROUPS];
    (d[0], b[0]) = (delta, bits);
    let decided = decide_with_libm::<4>(
        &d,
        beta,
        &b,
        _mm256_movemask_pd(accept) as u32,
        _mm256_movemask_pd(unsure) as u32,
    );
    let lane = |i: u32| if decided & (1 << i) != 0 { -1 } else { 0 };
    _mm256_castsi256_pd(_mm256_setr_epi64x(lane(0), lane(1), lane(2), lane(3)))
}

/// The rare lanes whose draw fell in the fast test's band: libm decides, on the 52-bit uniform.
#[cold]
#[target_feature(enable = "avx2")]
fn decide_with_libm<const L: usize>(
    delta: &[__m256d; GROUPS],
    beta: __m256d,
    bits: &[__m256i; GROUPS],
    mut flip: u32,
    unsure: u32,
) -> u32 {
    let (mut d, mut b) = ([0f64; 16], [0u64; 16]);
    for g in 0..L / 4 {
        // SAFETY: four values at `4 g < 16`.
        unsafe {
            _mm256_storeu_pd(d[4 * g..].as_mut_ptr(), delta[g]);
            _mm256_storeu_si256(b[4 * g..].as_mut_ptr().cast(), bits[g]);
        }
    }
    let beta = _mm256_cvtsd_f64(beta);
    for i in (0..L).filter(|&i| unsure & (1 << i) != 0) {
        let accepted = crate::metropolis::uniform(b[i]) < (-(beta * d[i])).exp();
        flip = (flip & !(1 << i)) | (u32::from(accepted) << i);
    }
    flip
}

/// `exp(-x)` in four lanes for `0 <= x <= 37.5`, as `metropolis::approx_exp_neg` but with the
/// degree-4 Taylor polynomial of `exp(z)`, `|z| <= ln(2) / 2` (four constants fewer to keep in
/// registers, four operations fewer): relative error below `|z|^5 / 120 e^(2 |z|) < 8.4e-5`
/// (a test checks it against libm).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn exp_neg(x: __m256d) -> __m256d {
    let splat = _mm256_set1_pd;
    let rounding = splat(ROUNDING);
    let y = _mm256_mul_pd(x, splat(std::f64::consts::LOG2_E));
    let shifted = _mm256_add_pd(y, rounding);
    let k = _mm256_sub_pd(shifted, rounding);
    let z = _mm256_mul_pd(_mm256_sub_pd(k, y), splat(std::f64::consts::LN_2));
    let z2 = _mm256_mul_pd(z, z);
    let p01 = _mm256_add_pd(splat(1.0), z);
    let p23 = _mm256_fmadd_pd(z, splat(1.0 / 6.0), splat(0.5));
    let q0 = _mm256_fmadd_pd(p23, z2, p01);
    let poly = _mm256_fmadd_pd(_mm256_mul_pd(z2, z2), splat(1.0 / 24.0), q0);
    // 2^-k in the exponent bits: k, an integer in 0..=55, is `shifted`'s bits less those of
    // `rounding`, so the exponent field `1023 - k` is `rounding's bits + 1023 - shifted's
    // bits` (mod 2^12: the shift drops the rest).
    let exponent = _mm256_sub_epi64(
        _mm256_set1_epi64x(ROUNDING.to_bits().wrapping_add(1023) as i64),
        _mm256_castpd_si256(shifted),
    );
    let scale = _mm256_slli_epi64::<52>(exponent);
    _mm256_mul_pd(_mm256_castsi256_pd(scale), poly)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metropolis::test_draws;

    #[test]
    fn the_lanes_decide_as_the_scalar_test() {
        if !crate::cpu::avx2() {
            return;
        }
        // Energy changes of every kind: downhill, flat, uphill across the approximation's range,
        // beyond its clamp and beyond 745, at finite and infinite beta, and draws in the band.
        let mut cases = Vec::new();
        for (k, bits) in test_draws(40_000) {
            let delta = ((k % 4001) as f64 - 1000.0) * 0.01;
            cases.push((delta, bits));
        }
        for x in [0.3f64, 2.0, 11.5] {
            // Draws at the approximation itself: libm decides them.
            let p = (-x).exp();
            let k = (p * (1u64 << 52) as f64) as u64;
            for b in [k.saturating_sub(1), k, k + 1] {
                cases.push((x, b << 12));
            }
        }
        cases.extend([(800.0, 0), (f64::NAN, 5 << 12), (0.0, u64::MAX), (-0.0, 7)]);
        for beta in [1.0, 0.5, f64::INFINITY] {
            for chunk in cases.chunks(16) {
                let mut d = [0f64; 16];
                let mut b = [0u64; 16];
                for (i, &(delta, bits)) in chunk.iter().enumerate() {
                    (d[i], b[i]) = (delta, bits);
                }
                let flip = lanes_of(&d, beta, &b);
                let expected = crate::lane::decide::<f64, 16, false>(&d, &b, beta);
                for i in 0..chunk.len() {
                    assert_eq!(
                        flip & (1 << i) != 0,
                        expected[i],
                        "dE {}, beta {beta}, bits {}",
                        d[i],
                        b[i]
                    );
                }
            }
        }
    }

    #[test]
    fn the_exp_approximation_is_within_its_error_bound() {
        if !crate::cpu::avx2() {
            return;
        }
        let mut worst: f64 = 0.0;
        for k in 0..=93_750 {
            let x = [k as f64 * 4e-4, 0.0, 37.5, 1e-9 * k as f64];
            // SAFETY: AVX2 and FMA were found above.
            let lanes = unsafe { exp4(x) };
            for (l, &x) in lanes.iter().zip(&x) {
                let exact = (-x).exp();
                worst = worst.max(((l - exact) / exact).abs());
            }
        }
        assert!(worst < 8.4e-5, "worst relative error {worst:e}");
        assert!(
            worst > 1e-5,
            "the bound is tight enough to mean something: {worst:e}"
        );
        const { assert!(BAND > 3.0 * 8.4e-5) };
    }

    #[target_feature(enable = "avx2,fma")]
    fn exp4(x: [f64; 4]) -> [f64; 4] {
        let mut out = [0f64; 4];
        // SAFETY: four doubles in and out.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), exp_neg(_mm256_loadu_pd(x.as_ptr()))) };
        out
    }

    /// `decide` on 16 lanes given as arrays.
    fn lanes_of(delta: &[f64; 16], beta: f64, bits: &[u64; 16]) -> u32 {
        #[target_feature(enable = "avx2,fma")]
        fn run(delta: &[f64; 16], beta: f64, bits: &[u64; 16]) -> u32 {
            let mut d = [_mm256_setzero_pd(); GROUPS];
            let mut b = [_mm256_setzero_si256(); GROUPS];
            for g in 0..GROUPS {
                // SAFETY: four values at `4 g < 16`.
                unsafe {
                    d[g] = _mm256_loadu_pd(delta[4 * g..].as_ptr());
                    b[g] = _mm256_loadu_si256(bits[4 * g..].as_ptr().cast());
                }
            }
            decide::<16>(&d, _mm256_set1_pd(beta), &b)
        }
        // SAFETY: the callers checked AVX2 and FMA.
        unsafe { run(delta, beta, bits) }
    }
}
