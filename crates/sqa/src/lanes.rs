//! The lane kernel: `L` reads annealed in lockstep, one read per vector lane (blocks of
//! [`WIDE`] reads, and [`NARROW`] for a thread's last few).
//!
//! Every lane runs exactly the scalar kernel's algorithm on its own read (same sweep order,
//! same arithmetic in the same order, the same random draws: one word per attempt), so a
//! read's result does not depend on whether it ran in a lane or alone; a test compares them
//! bit for bit. What changes is that nothing depends on a data-dependent branch: the accept
//! decision becomes a mask, a rejected move adds zero to the neighbours' fields, and the
//! compiler vectorises the loops over lanes. On CPUs with AVX-512 the blocks run the
//! hand-written kernel of `lanes/avx512.rs` instead (same numbers, about twice as fast).
//! Random-site sweeps (different sites in different reads) run in lanes too: spins and fields
//! gathered per lane, the energy changes, draws and decisions in lanes, the flipped lanes'
//! neighbours one lane at a time; in the AVX-512 kernel, and on AVX2 CPUs in the hand-written
//! kernel of `lanes/avx2.rs` (`f64`) or the generic one's AVX2 build (`f32`), when the reads
//! fill at least a narrow block ([`random_site_lanes`] says when) or a kernel is forced.

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;

use std::any::Any;

use crate::dispatch::Kernel;
use crate::lane::{Line, NARROW, WIDE, decide};
use crate::layout::{Layout, Replicas, below, refresh_before, refresh_lane_fields, ring};
use crate::params::{Step, SweepOrder};
use crate::real::Real;
use crate::stream::Stream;

/// The replica stacks, cached fields and generator states of `L` reads, lane-interleaved.
pub(crate) struct LaneBlock<R, const L: usize> {
    replicas: usize,
    spins: Vec<Line<[R; L]>>,
    field: Vec<Line<[R; L]>>,
    rng: [[u64; L]; 4],
}

impl<R: Real, const L: usize> LaneBlock<R, L> {
    pub(crate) fn new(replicas: usize, n: usize) -> Self {
        LaneBlock {
            replicas,
            spins: vec![Line([R::ZERO; L]); replicas * n],
            field: vec![Line([R::ZERO; L]); replicas * n],
            rng: [[0; L]; 4],
        }
    }

    /// Loads lane `lane` from a scalar read state and its stream.
    pub(crate) fn load(&mut self, lane: usize, read: &Replicas<R>, stream: &Stream) {
        for (row, &s) in self.spins.iter_mut().zip(&read.spins) {
            row[lane] = s;
        }
        for (row, &f) in self.field.iter_mut().zip(&read.field) {
            row[lane] = f;
        }
        for (word, &s) in self.rng.iter_mut().zip(&stream.s) {
            word[lane] = s;
        }
    }

    /// Writes lane `lane`'s replica stack as `i8` spins.
    pub(crate) fn write(&self, lane: usize, out: &mut [i8]) {
        for (o, row) in out.iter_mut().zip(&self.spins) {
            *o = if row[lane] > R::ZERO { 1 } else { -1 };
        }
    }

    /// One Metropolis attempt on spin `j` of the replica at `offsets`, in every lane.
    #[inline(always)]
    fn attempt<const QUANTUM: bool, const FMA: bool>(
        &mut self,
        layout: &Layout<R>,
        (base, prev, next): (usize, usize, usize),
        j: usize,
        step: &Sweep<R>,
    ) {
        let idx = base + j;
        let (s, f) = (self.spins[idx], self.field[idx]);
        let mut delta = [R::ZERO; L];
        if QUANTUM {
            let (sp, sn) = (self.spins[prev + j], self.spins[next + j]);
            for i in 0..L {
                let neighbours = sp[i] + sn[i];
                delta[i] = -R::TWO * s[i] * (f[i] * step.inv_replicas - step.w_plus * neighbours);
            }
        } else {
            for i in 0..L {
                delta[i] = -R::TWO * s[i] * f[i];
            }
        }
        // Xoshiro256++ in every lane, one draw per attempt as in the scalar kernel (no blends).
        let flip = decide::<R, L, FMA>(&delta, &self.draw(), step.beta);
        let mut change = [R::ZERO; L];
        let row = &mut self.spins[idx];
        for i in 0..L {
            // A flip adds -2 s (the new spin is exactly -s), a rejection nothing.
            change[i] = if flip[i] { -R::TWO * s[i] } else { R::ZERO };
            row[i] = if flip[i] { -s[i] } else { s[i] };
        }
        let (from, to) = (layout.start[j], layout.start[j + 1]);
        let field = &mut self.field[base..base + layout.n];
        for (&k, &coupling) in layout.neighbour[from..to]
            .iter()
            .zip(&layout.coupling[from..to])
        {
            let row = &mut field[k as usize];
            for i in 0..L {
                row[i] = row[i] + change[i] * coupling;
            }
        }
    }

    #[inline(always)]
    fn sweep<const QUANTUM: bool, const FMA: bool>(&mut self, layout: &Layout<R>, step: &Sweep<R>) {
        let n = layout.n;
        for l in 0..self.replicas {
            let offsets = ring(l, self.replicas, n);
            for j in 0..n {
                self.attempt::<QUANTUM, FMA>(layout, offsets, j, step);
            }
        }
    }

    /// The next word of every lane's Xoshiro256++ stream.
    #[inline(always)]
    fn draw(&mut self) -> [u64; L] {
        crate::stream::next_in_lanes(&mut self.rng)
    }

    /// One random-site attempt in every lane, each at its own site and replica (the scalar
    /// kernel's `random_site` step: a word for the site, a word for the decision): spins and
    /// fields gathered per lane, energy changes and decisions in lanes, the flipped lanes'
    /// neighbours updated one lane at a time.
    #[inline(always)]
    fn random_site_attempt<const QUANTUM: bool, const FMA: bool>(
        &mut self,
        layout: &Layout<R>,
        step: &Sweep<R>,
    ) {
        let (n, replicas) = (layout.n, self.replicas);
        let words = self.draw();
        let (mut row, mut base) = ([0usize; L], [0usize; L]);
        let (mut s, mut delta) = ([R::ZERO; L], [R::ZERO; L]);
        for i in 0..L {
            let j = below(words[i] >> 32, n);
            let l = if QUANTUM {
                below(words[i] & 0xffff_ffff, replicas)
            } else {
                0
            };
            let (b, prev, next) = ring(l, replicas, n);
            (base[i], row[i]) = (b, b + j);
            s[i] = self.spins[b + j][i];
            let f = self.field[b + j][i];
            delta[i] = if QUANTUM {
                let neighbours = self.spins[prev + j][i] + self.spins[next + j][i];
                -R::TWO * s[i] * (f * step.inv_replicas - step.w_plus * neighbours)
            } else {
                -R::TWO * s[i] * f
            };
        }
        let flip = decide::<R, L, FMA>(&delta, &self.draw(), step.beta);
        for i in (0..L).filter(|&i| flip[i]) {
            self.spins[row[i]][i] = -s[i];
            let change = -R::TWO * s[i];
            let j = row[i] - base[i];
            let (from, to) = (layout.start[j], layout.start[j + 1]);
            for (&k, &coupling) in layout.neighbour[from..to]
                .iter()
                .zip(&layout.coupling[from..to])
            {
                let cell = &mut self.field[base[i] + k as usize][i];
                *cell = *cell + change * coupling;
            }
        }
    }

    #[inline(always)]
    fn random_sites<const QUANTUM: bool, const FMA: bool>(
        &mut self,
        layout: &Layout<R>,
        step: &Sweep<R>,
    ) {
        for _ in 0..layout.n * self.replicas {
            self.random_site_attempt::<QUANTUM, FMA>(layout, step);
        }
    }

    #[inline(always)]
    fn anneal_body<const FMA: bool>(
        &mut self,
        layout: &Layout<R>,
        steps: &[Step],
        sweeps_per_step: usize,
        order: SweepOrder,
    ) {
        if layout.n == 0 {
            return;
        }
        let inv_replicas = R::from_f64(1.0 / self.replicas as f64);
        for (t, step) in steps.iter().enumerate() {
            if refresh_before::<R>(t) {
                refresh_lane_fields(layout, &self.spins, &mut self.field);
            }
            let sweep = Sweep {
                beta: R::from_f64(step.beta),
                w_plus: R::from_f64(step.w_plus),
                inv_replicas,
            };
            for _ in 0..sweeps_per_step {
                match (order, self.replicas > 1) {
                    (SweepOrder::RandomSite, true) => {
                        self.random_sites::<true, FMA>(layout, &sweep)
                    }
                    (SweepOrder::RandomSite, false) => {
                        self.random_sites::<false, FMA>(layout, &sweep)
                    }
                    (_, true) => self.sweep::<true, FMA>(layout, &sweep),
                    (_, false) => self.sweep::<false, FMA>(layout, &sweep),
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn anneal_avx2(
        &mut self,
        layout: &Layout<R>,
        steps: &[Step],
        sweeps_per_step: usize,
        order: SweepOrder,
    ) {
        self.anneal_body::<true>(layout, steps, sweeps_per_step, order);
    }

    /// Runs the whole schedule on all lanes with `kernel` (one this CPU runs, not `Scalar`):
    /// for `Avx512` the hand-written kernel of `lanes/avx512.rs` where the block is one of its
    /// shapes; for `Avx2` (and `Avx512` otherwise) random sites in the hand-written kernel of
    /// `lanes/avx2.rs` where the block is one of its shapes, the compiler's code for AVX2 for
    /// the rest; for `Baseline` the compiler's code for the baseline CPU. Random sites pay in
    /// lanes only where [`random_site_lanes`] says so.
    #[allow(unsafe_code)]
    pub(crate) fn anneal(
        &mut self,
        layout: &Layout<R>,
        (steps, sweeps_per_step, order): (&[Step], usize, SweepOrder),
        kernel: Kernel,
    ) {
        #[cfg(target_arch = "x86_64")]
        if kernel == Kernel::Avx512 && self.anneal_wide(layout, (steps, sweeps_per_step, order)) {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if kernel >= Kernel::Avx2 && avx2() {
            if self.anneal_avx2_kernel(layout, steps, (sweeps_per_step, order)) {
                return;
            }
            // SAFETY: the CPU supports AVX2 and FMA, the features the function is compiled for.
            return unsafe { self.anneal_avx2(layout, steps, sweeps_per_step, order) };
        }
        let _ = kernel;
        self.anneal_body::<false>(layout, steps, sweeps_per_step, order);
    }
}

impl<R: Real, const L: usize> LaneBlock<R, L> {
    /// The AVX-512 kernel, where this block is one of its shapes (16 reads in `f32`, 8 or 16 in
    /// `f64`) and the CPU has it.
    #[cfg(target_arch = "x86_64")]
    fn anneal_wide(&mut self, layout: &Layout<R>, run: (&[Step], usize, SweepOrder)) -> bool {
        use avx512::{F32x16, F64x8, Pair};
        let (block, layout) = (self as &mut dyn Any, layout as &dyn Any);
        try_shape::<F32x16, f32, 16>(block, layout, run)
            .or_else(|| try_shape::<F64x8, f64, 8>(block, layout, run))
            .or_else(|| try_shape::<Pair<F64x8>, f64, 16>(block, layout, run))
            .unwrap_or(false)
    }
}

impl<R: Real, const L: usize> LaneBlock<R, L> {
    /// The hand-written AVX2 kernel, where this block is one of its shapes (random sites: 8 or
    /// 16 reads in `f64`; sequential sweeps: 8) and the CPU has it; `false` (nothing touched)
    /// otherwise.
    #[cfg(target_arch = "x86_64")]
    fn anneal_avx2_kernel(
        &mut self,
        layout: &Layout<R>,
        steps: &[Step],
        sweeps: (usize, SweepOrder),
    ) -> bool {
        let (block, layout) = (self as &mut dyn Any, layout as &dyn Any);
        let Some(layout) = layout.downcast_ref::<Layout<f64>>() else {
            return false;
        };
        fn run<const W: usize>(
            block: &mut dyn Any,
            layout: &Layout<f64>,
            run: (&[Step], (usize, SweepOrder)),
        ) -> bool {
            let Some(block) = block.downcast_mut::<LaneBlock<f64, W>>() else {
                return false;
            };
            if !avx2::runs(layout, W, block.replicas) {
                return false;
            }
            let state = avx2::BlockState {
                replicas: block.replicas,
                spins: &mut block.spins,
                field: &mut block.field,
                rng: &mut block.rng,
            };
            avx2::anneal(state, layout, run.0, run.1);
            true
        }
        // Sequential sweeps come here in narrow blocks only (the annealer's block plan): two
        // narrow blocks take 3.2 ns per update for 16 reads of 128 spins x 5 replicas on the
        // development machine, where one wide block takes 3.6 here and 3.5 in the compiler's
        // code (a narrow one 6.3 there).
        (sweeps.1 == SweepOrder::RandomSite && run::<WIDE>(block, layout, (steps, sweeps)))
            || run::<NARROW>(block, layout, (steps, sweeps))
    }
}

/// Runs the AVX-512 kernel of shape `W` if `block` and `layout` are of its type (`None` if
/// not; `Some(false)` if the CPU lacks it).
#[cfg(target_arch = "x86_64")]
fn try_shape<W, R: Real, const L: usize>(
    block: &mut dyn Any,
    layout: &dyn Any,
    run: (&[Step], usize, SweepOrder),
) -> Option<bool>
where
    W: avx512::Wide<Real = R, Row = [R; L], Words = [u64; L]>,
{
    let block = block.downcast_mut::<LaneBlock<R, L>>()?;
    let layout = layout.downcast_ref::<Layout<R>>()?;
    let state = avx512::BlockState::<W> {
        replicas: block.replicas,
        spins: &mut block.spins,
        field: &mut block.field,
        rng: &mut block.rng,
    };
    Some(avx512::anneal(state, layout, run))
}

/// Whether lane blocks anneal `layout` with random-site sweeps faster than the scalar kernel
/// (`reads` in the call, no kernel forced): where the AVX-512 kernel runs it, or on an AVX2
/// CPU when the reads fill at least a narrow block (each lane costs about what a scalar read
/// does there: spare lanes would be paid for in full; and on the baseline CPU the scalar
/// kernel is as fast).
pub(crate) fn random_site_lanes<R: Real>(layout: &Layout<R>, reads: usize) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        (Kernel::best() == Kernel::Avx512 && avx512::runs(layout)) || (avx2() && reads >= NARROW)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (layout, reads);
        false
    }
}

/// Whether this CPU has AVX2 and FMA (the generic lane kernel's and the colour kernel's AVX2
/// builds).
#[cfg(target_arch = "x86_64")]
pub(crate) fn avx2() -> bool {
    std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
}

/// A step's parameters in the kernel's precision.
struct Sweep<R> {
    beta: R,
    w_plus: R,
    inv_replicas: R,
}
