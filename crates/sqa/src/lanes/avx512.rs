//! The lane kernel written out for AVX-512: 16 reads in `f32` (one 512-bit register), 16 or 8
//! in `f64` (two registers, or one for a thread's last few reads). Which instructions it
//! takes per attempt, not how wide they are, sets its speed (an 8-read `f32` block in 256-bit
//! registers cost as much as a 16-read one), hence the pair of
//! registers in `f64`: it shares the loop, index and neighbour bookkeeping over 16 reads.
//! Random-site sweeps run here too (`Lines::random_sites`): each lane's own site and replica,
//! gathered spins, fields and imaginary-time neighbours, the lanes' decision, and a scalar
//! neighbour update per flipped lane.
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

mod wide;

use crate::lane::Line;
use crate::layout::{Layout, refresh_before, refresh_lane_fields, ring};
use crate::params::{Step, SweepOrder};
use crate::real::Real;

use wide::decide;
pub(super) use wide::{F32x16, F64x8, Pair, Wide};

/// Whether the kernel runs `layout` here: a CPU with the features, spins, and couplings whose
/// double is finite (the fused field update is exact only then, see `attempt`).
pub(super) fn runs<R: Real>(layout: &Layout<R>) -> bool {
    let finite_doubles = layout
        .coupling
        .iter()
        .all(|&c| R::from_f64(2.0 * c.to_f64()).to_f64().is_finite());
    available() && layout.n > 0 && finite_doubles
}

/// Whether this CPU runs the kernel.
pub(super) fn available() -> bool {
    crate::cpu::avx512f()
}

/// The block's state as the lane kernel holds it: `replicas x n` rows of spins and of fields,
/// and the four Xoshiro256++ words of every lane.
pub(super) struct BlockState<'a, W: Wide> {
    pub(super) replicas: usize,
    pub(super) spins: &'a mut [Line<W::Row>],
    pub(super) field: &'a mut [Line<W::Row>],
    pub(super) rng: &'a mut [W::Words; 4],
}

/// Runs the whole schedule on the block, or returns `false` (and touches nothing) where the CPU
/// lacks AVX-512 or the problem is not for this kernel (see [`runs`]).
pub(super) fn anneal<W: Wide>(
    state: BlockState<'_, W>,
    layout: &Layout<W::Real>,
    schedule: (&[Step], usize, SweepOrder),
) -> bool {
    if !runs(layout) {
        return false;
    }
    let BlockState {
        replicas,
        spins,
        field,
        rng,
    } = state;
    let mut block = Lines::<W> {
        replicas,
        spins,
        field,
    };
    block.check(layout);
    // SAFETY: `available()` checked every feature the function is compiled for.
    unsafe { block.anneal(rng, layout, schedule) };
    true
}

/// The block's rows.
struct Lines<'a, W: Wide> {
    replicas: usize,
    spins: &'a mut [Line<W::Row>],
    field: &'a mut [Line<W::Row>],
}

/// Xoshiro256++ for the lanes of shape `W`: each state word in `W::HALVES` registers of eight
/// lanes (the second unused where there are eight).
struct Generators<W> {
    s: [[__m512i; 2]; 4],
    shape: std::marker::PhantomData<W>,
}

impl<W: Wide> Generators<W> {
    #[target_feature(enable = "avx512f")]
    fn load(words: &[W::Words; 4]) -> Self {
        let mut s = [[_mm512_setzero_si512(); 2]; 4];
        for (regs, w) in s.iter_mut().zip(words) {
            for (h, reg) in regs.iter_mut().enumerate().take(W::HALVES) {
                // SAFETY: 8 words from offset 0 or 8 of a word array of 8 per half.
                *reg = unsafe { _mm512_loadu_si512(w.as_ref()[8 * h..8 * h + 8].as_ptr().cast()) };
            }
        }
        Generators {
            s,
            shape: std::marker::PhantomData,
        }
    }

    #[target_feature(enable = "avx512f")]
    fn store(&self, words: &mut [W::Words; 4]) {
        for (w, regs) in words.iter_mut().zip(&self.s) {
            for (h, &r) in regs.iter().enumerate().take(W::HALVES) {
                let out = &mut w.as_mut()[8 * h..8 * h + 8];
                // SAFETY: 8 words to a slice of 8.
                unsafe { _mm512_storeu_si512(out.as_mut_ptr().cast(), r) };
            }
        }
    }

    /// The next output of every lane, as (lanes 0-7, lanes 8-15).
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn next(&mut self) -> [__m512i; 2] {
        let mut out = [_mm512_setzero_si512(); 2];
        for (h, o) in out.iter_mut().enumerate().take(W::HALVES) {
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

impl<W: Wide> Lines<'_, W> {
    /// Checks what the attempts rely on to index without bounds checks: `replicas x n` rows,
    /// and CSR arrays that stay inside them.
    fn check(&self, layout: &Layout<W::Real>) {
        let rows = self.replicas * layout.n;
        assert!(self.spins.len() == rows && self.field.len() == rows);
        layout.assert_consistent();
    }

    #[target_feature(enable = "avx512f,fma")]
    fn anneal(
        &mut self,
        rng: &mut [W::Words; 4],
        layout: &Layout<W::Real>,
        (steps, sweeps_per_step, order): (&[Step], usize, SweepOrder),
    ) {
        let mut generators = Generators::load(rng);
        // SAFETY (all `Wide` calls here and below): compiled with the features they need.
        let inv_replicas = unsafe { W::splat(1.0 / self.replicas as f64) };
        for (t, step) in steps.iter().enumerate() {
            if refresh_before::<W::Real>(t) {
                refresh_lane_fields(layout, self.spins, self.field);
            }
            let lanes = unsafe {
                StepLanes {
                    beta: W::splat(step.beta),
                    w_plus: W::splat(step.w_plus),
                    inv_replicas,
                }
            };
            for _ in 0..sweeps_per_step {
                match (order, self.replicas > 1) {
                    // Colour classes run in `colour`; the annealer never sends them here.
                    (SweepOrder::Sequential | SweepOrder::ColourClasses, true) => {
                        self.sweep::<true>(layout, &lanes, &mut generators)
                    }
                    (SweepOrder::Sequential | SweepOrder::ColourClasses, false) => {
                        self.sweep::<false>(layout, &lanes, &mut generators)
                    }
                    (SweepOrder::RandomSite, true) => {
                        self.random_sites::<true>(layout, &lanes, &mut generators)
                    }
                    (SweepOrder::RandomSite, false) => {
                        self.random_sites::<false>(layout, &lanes, &mut generators)
                    }
                }
            }
        }
        generators.store(rng);
    }

    #[target_feature(enable = "avx512f,fma")]
    fn sweep<const QUANTUM: bool>(
        &mut self,
        layout: &Layout<W::Real>,
        step: &StepLanes<W::V>,
        generators: &mut Generators<W>,
    ) {
        let n = layout.n;
        let (spins, field) = (self.spins.as_mut_ptr(), self.field.as_mut_ptr());
        for l in 0..self.replicas {
            let (base, prev, next) = ring(l, self.replicas, n);
            // SAFETY: `base`, `prev` and `next` are multiples of `n` below `replicas x n`, the
            // length of both arrays (checked in `Lines::check`).
            let rows = unsafe {
                Rows {
                    spins: spins.add(base),
                    prev: spins.add(prev),
                    next: spins.add(next),
                    field: field.add(base),
                }
            };
            for j in 0..n {
                // SAFETY: `j < n`, and `layout` was checked in `Lines::check`.
                unsafe { attempt::<W, QUANTUM>(layout, &rows, j, step, generators) };
            }
        }
    }
}

impl<W: Wide> Lines<'_, W> {
    /// One sweep of `replicas x n` attempts at random sites: every lane draws its own site (and
    /// replica) and then its decision word, as the scalar kernel does; the lanes' spins, fields
    /// and imaginary-time neighbours are gathered, the decision is the lanes' one, and each
    /// flipped lane updates its own neighbours' fields in CSR order.
    #[target_feature(enable = "avx512f,fma")]
    fn random_sites<const QUANTUM: bool>(
        &mut self,
        layout: &Layout<W::Real>,
        step: &StepLanes<W::V>,
        generators: &mut Generators<W>,
    ) {
        let (n, replicas) = (layout.n, self.replicas);
        // Values from one row to the next: the lanes, and any padding of the line.
        let lanes = std::mem::size_of::<Line<W::Row>>() / std::mem::size_of::<W::Real>();
        let spins = self.spins.as_mut_ptr().cast::<W::Real>();
        let field = self.field.as_mut_ptr().cast::<W::Real>();
        let (sites, slices) = (
            _mm512_set1_epi64(n as i64),
            _mm512_set1_epi64(replicas as i64),
        );
        let (mut rows, mut bases) = ([0u64; 16], [0u64; 16]);
        let mut old = [W::Real::ZERO; 16];
        for _ in 0..n * replicas {
            // `layout::random_site` (stream contract 2: one word per attempt, the high half for
            // the site and replica, the low half for the decision), and the rows of the replica
            // and of its two imaginary-time neighbours, per lane.
            let words = generators.next();
            let scaled = words.map(|w| _mm512_mul_epu32(_mm512_srli_epi64::<32>(w), sites));
            let site = scaled.map(|p| _mm512_srli_epi64::<32>(p));
            let slice = scaled.map(|p| {
                if QUANTUM {
                    _mm512_srli_epi64::<32>(_mm512_mul_epu32(p, slices))
                } else {
                    _mm512_setzero_si512()
                }
            });
            let row_of = |l: [__m512i; 2]| {
                [0, 1].map(|h| _mm512_add_epi64(_mm512_mullox_epi64(l[h], sites), site[h]))
            };
            let row = if QUANTUM { row_of(slice) } else { site };
            // SAFETY: every site is below `n` and every replica below `replicas`, so every
            // element gathered lies in the `replicas x n` rows of `lanes` values each (checked
            // in `Lines::check`); the stores fill 16-entry arrays; the flipped lanes' indices are
            // below `lanes`, their neighbours below `n`; the features are enabled.
            unsafe {
                let s = W::gather(spins, row, lanes, 0);
                let f = W::gather(field, row, lanes, 0);
                let (_, delta) = energy_change::<W, QUANTUM>(s, f, step, || {
                    let last = _mm512_set1_epi64(replicas as i64 - 1);
                    let one = _mm512_set1_epi64(1);
                    let prev = slice.map(|l| {
                        let first = _mm512_cmpeq_epi64_mask(l, _mm512_setzero_si512());
                        _mm512_mask_blend_epi64(first, _mm512_sub_epi64(l, one), last)
                    });
                    let next = slice.map(|l| {
                        let end = _mm512_cmpeq_epi64_mask(l, last);
                        _mm512_maskz_mov_epi64(!end, _mm512_add_epi64(l, one))
                    });
                    W::vadd(
                        W::gather(spins, row_of(prev), lanes, 0),
                        W::gather(spins, row_of(next), lanes, 0),
                    )
                });
                let flip: u16 =
                    decide::<W>(delta, step.beta, words.map(|w| _mm512_slli_epi64::<32>(w))).into();
                if flip == 0 {
                    continue;
                }
                _mm512_storeu_si512(rows.as_mut_ptr().cast(), row[0]);
                _mm512_storeu_si512(rows[8..].as_mut_ptr().cast(), row[1]);
                if QUANTUM {
                    // (With one replica every base stays 0.)
                    let base = slice.map(|l| _mm512_mullox_epi64(l, sites));
                    _mm512_storeu_si512(bases.as_mut_ptr().cast(), base[0]);
                    _mm512_storeu_si512(bases[8..].as_mut_ptr().cast(), base[1]);
                }
                W::store_lanes(old.as_mut_ptr(), s);
                let mut pending = flip;
                while pending != 0 {
                    let i = pending.trailing_zeros() as usize;
                    pending &= pending - 1;
                    let (row, base) = (rows[i] as usize, bases[i] as usize);
                    let j = row - base;
                    let s = old[i];
                    *spins.add(row * lanes + i) = -s;
                    let change = -W::Real::TWO * s;
                    let (from, to) = (
                        *layout.start.get_unchecked(j),
                        *layout.start.get_unchecked(j + 1),
                    );
                    for e in from..to {
                        let k = *layout.neighbour.get_unchecked(e) as usize;
                        let f = field.add((base + k) * lanes + i);
                        // Exact as the generic `f + c J`: `c J` is exact (see `attempt`).
                        *f = change.fused_mul_add(*layout.coupling.get_unchecked(e), *f);
                    }
                }
            }
        }
    }
}

/// One replica's rows: its spins and fields, and the spins of its imaginary-time neighbours
/// (the same replica where there is one, the same row where there are two).
struct Rows<W: Wide> {
    spins: *mut Line<W::Row>,
    prev: *const Line<W::Row>,
    next: *const Line<W::Row>,
    field: *mut Line<W::Row>,
}

/// `(-2 s, dE)` for flipping spins `s` with cached fields `f`, the generic kernel's formula in
/// its order: `(-2 s) (f / N_r - w (s_prev + s_next))` with several replicas (`neighbours` gives
/// `s_prev + s_next`, asked only then), `(-2 s) f` with one.
///
/// # Safety
///
/// The CPU features of [`Wide`], and whatever `neighbours` needs.
#[inline(always)]
unsafe fn energy_change<W: Wide, const QUANTUM: bool>(
    s: W::V,
    f: W::V,
    step: &StepLanes<W::V>,
    neighbours: impl FnOnce() -> W::V,
) -> (W::V, W::V) {
    // SAFETY: the function's contract.
    unsafe {
        let minus_two_s = W::vmul(W::splat(-2.0), s);
        let delta = if QUANTUM {
            let inner = W::vsub(
                W::vmul(f, step.inv_replicas),
                W::vmul(step.w_plus, neighbours()),
            );
            W::vmul(minus_two_s, inner)
        } else {
            W::vmul(minus_two_s, f)
        };
        (minus_two_s, delta)
    }
}

/// One Metropolis attempt on spin `j` of the replica of `rows`, in every lane.
///
/// # Safety
///
/// `j < layout.n`, the four pointers valid for `layout.n` rows, the layout's CSR arrays
/// consistent with neighbours below `n` (`Lines::check` checks both), and the CPU features.
#[inline]
#[target_feature(enable = "avx512f,fma")]
unsafe fn attempt<W: Wide, const QUANTUM: bool>(
    layout: &Layout<W::Real>,
    rows: &Rows<W>,
    j: usize,
    step: &StepLanes<W::V>,
    generators: &mut Generators<W>,
) {
    // SAFETY: the function's contract.
    unsafe {
        let s = W::load(rows.spins.add(j));
        let f = W::load(rows.field.add(j));
        let (minus_two_s, delta) = energy_change::<W, QUANTUM>(s, f, step, || {
            W::vadd(W::load(rows.prev.add(j)), W::load(rows.next.add(j)))
        });
        let flip = decide::<W>(delta, step.beta, generators.next());
        W::store(rows.spins.add(j), W::negate_where(flip, s));
        let change = W::keep(flip, minus_two_s);
        let (from, to) = (
            *layout.start.get_unchecked(j),
            *layout.start.get_unchecked(j + 1),
        );
        for e in from..to {
            let row = rows.field.add(*layout.neighbour.get_unchecked(e) as usize);
            // `f + c J` with `c` in {0, +-2}: `c J` is exact (`runs` checked that `2 J`
            // is finite), so the fused form rounds exactly as the generic kernel's two steps.
            let coupling = W::splat(layout.coupling.get_unchecked(e).to_f64());
            W::store(row, W::vfma(change, coupling, W::load(row)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metropolis::test_draws;
    use crate::real::accepts;

    /// The draws of 16 lanes in two registers.
    #[target_feature(enable = "avx512f")]
    fn words(values: &[u64; 16]) -> [__m512i; 2] {
        // SAFETY: 8 words from offsets 0 and 8 of 16.
        unsafe {
            [
                _mm512_loadu_si512(values.as_ptr().cast()),
                _mm512_loadu_si512(values[8..].as_ptr().cast()),
            ]
        }
    }

    /// `exp_neg` and `decide` of shape `W` on up to 16 lanes given as `f64`, through a line.
    #[target_feature(enable = "avx512f,fma")]
    fn lanes_of<W: Wide>(x: &[f64; 16], beta: f64, bits: &[u64; 16]) -> ([f64; 16], u16) {
        // SAFETY: a row is an array of floats, for which all-zero bits are 0.0.
        let mut line = Line(unsafe { std::mem::zeroed::<W::Row>() });
        for (l, &v) in line.0.as_mut().iter_mut().zip(x) {
            *l = W::Real::from_f64(v);
        }
        // SAFETY: a valid line; the features are enabled.
        unsafe {
            let v = W::load(&line);
            let p = W::to_f64(wide::exp_neg::<W>(v));
            (p, decide::<W>(v, W::splat(beta), words(bits)).into())
        }
    }

    /// The lanes of shape `W`.
    fn width<W: Wide>() -> usize {
        std::mem::size_of::<W::Row>() / std::mem::size_of::<W::Real>()
    }

    /// Worst relative error of shape `W`'s approximation on [0, `to`].
    fn worst_error<W: Wide>(to: f64) -> f64 {
        let mut worst: f64 = 0.0;
        let points = (to / 1e-4) as usize;
        for start in (0..=points).step_by(16) {
            let x: [f64; 16] = std::array::from_fn(|i| {
                W::Real::from_f64((start + i).min(points) as f64 * 1e-4).to_f64()
            });
            // SAFETY: the callers checked `available()`.
            let (p, _) = unsafe { lanes_of::<W>(&x, 1.0, &[0; 16]) };
            for (&x, &p) in x.iter().zip(&p).take(width::<W>()) {
                let exact = (-x).exp();
                worst = worst.max(((p - exact) / exact).abs());
            }
        }
        worst
    }

    #[test]
    fn the_approximations_are_within_the_bounds_the_bands_assume() {
        if !available() {
            eprintln!("no AVX-512 on this CPU: the kernel is not used here");
            return;
        }
        // The bands (3e-5, 1e-9) are three times the bounds the decisions rely on.
        for (worst, bound) in [
            (worst_error::<F32x16>(80.0), 1e-5),
            (worst_error::<F64x8>(37.5), 3e-10),
            (worst_error::<Pair<F64x8>>(37.5), 3e-10),
        ] {
            assert!(
                worst < bound && worst > bound / 1000.0,
                "{worst:e} vs {bound:e}"
            );
        }
    }

    /// Checks shape `W`'s decisions against `real::accepts` for 16 energy changes.
    fn check_decisions<W: Wide>(delta: [f64; 16], beta: f64, bits: [u64; 16]) {
        // SAFETY: the callers checked `available()`.
        let (_, mask) = unsafe { lanes_of::<W>(&delta, beta, &bits) };
        for i in 0..width::<W>() {
            let d = W::Real::from_f64(delta[i]);
            // Not uphill (NaN included) flips, as in the scalar kernel.
            let uphill = d > W::Real::ZERO;
            let want = !uphill || accepts(W::Real::from_f64(beta) * d, bits[i]);
            assert_eq!(
                mask >> i & 1 == 1,
                want,
                "dE = {}, bits = {}",
                delta[i],
                bits[i]
            );
        }
    }

    /// Every check for one shape.
    fn decisions_of<W: Wide>() {
        let draws: Vec<(u64, u64)> = test_draws(400_000).collect();
        for chunk in draws.chunks_exact(16) {
            let delta = std::array::from_fn(|i| (chunk[i].0 % 5000) as f64 * 0.02 - 10.0);
            check_decisions::<W>(delta, 0.7, std::array::from_fn(|i| chunk[i].1));
        }
        // Uniforms right at exp(-x), where libm decides, below 2^-23, and past 37.5 and 745.
        for x in [0.1, 1.0, 7.3, 17.0, 30.0, 40.0, 60.0, 90.0, 744.0, 746.0] {
            let p = (-W::Real::from_f64(x).to_f64()).exp();
            let k = (p * (1u64 << 52) as f64) as u64;
            let bits = std::array::from_fn(|i| (k + i as u64).saturating_sub(8) << 12);
            check_decisions::<W>([x; 16], 1.0, bits);
            check_decisions::<W>([x; 16], 1.0, std::array::from_fn(|i| (i as u64) << 12));
        }
        check_decisions::<W>([f64::INFINITY; 16], 1.0, [0; 16]);
        check_decisions::<W>([f64::NAN; 16], 1.0, [0; 16]);
    }

    #[test]
    fn decisions_equal_the_scalar_kernels() {
        if !available() {
            eprintln!("no AVX-512 on this CPU: the kernel is not used here");
            return;
        }
        decisions_of::<F32x16>();
        decisions_of::<F64x8>();
        decisions_of::<Pair<F64x8>>();
    }
}
