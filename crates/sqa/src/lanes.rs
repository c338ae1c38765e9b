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
//! fill at least a narrow block or a kernel is forced. Which code runs a block is the route's
//! decision (`crate::route`); [`WrittenLanes`] says what the hand-written kernels take.

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx512;

use crate::lane::{Line, NARROW, WIDE, decide};
use crate::layout::{
    Layout, Replicas, decision_bits, random_site, refresh_before, refresh_lane_fields, ring,
};
use crate::params::{Step, SweepOrder};
use crate::real::Real;
use crate::route::LaneCode;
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
    /// kernel's `random_site` step: one word, its high half for the site and replica, its low
    /// half for the decision): spins and fields gathered per lane, energy changes and
    /// decisions in lanes, the flipped lanes' neighbours updated one lane at a time.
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
            let (j, l) = random_site(words[i], n, if QUANTUM { replicas } else { 1 });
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
        let flip = decide::<R, L, FMA>(&delta, &words.map(decision_bits), step.beta);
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

    /// Runs the whole schedule on all lanes with `code`, the route's code for this block
    /// (`crate::route`): it runs only where the CPU has the code's features and, for the
    /// hand-written kernels, where [`WrittenLanes`] said they fit.
    #[allow(unsafe_code)]
    pub(crate) fn anneal(&mut self, layout: &Layout<R>, run: Schedule<'_>, code: LaneCode)
    where
        R: WrittenLanes<L>,
    {
        let (steps, sweeps_per_step, order) = run;
        match code {
            LaneCode::Avx512Written => R::avx512(self, layout, run),
            LaneCode::Avx2Written => R::avx2(self, layout, run),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the route gives this code only on a CPU with AVX2 and FMA (an `Avx2` or
            // `Avx512` kernel, which `Kernel::runs_here` checked).
            LaneCode::Avx2Compiled => unsafe {
                self.anneal_avx2(layout, steps, sweeps_per_step, order)
            },
            _ => self.anneal_body::<false>(layout, steps, sweeps_per_step, order),
        }
    }
}

/// A schedule as the lane kernels take it: the steps, sweeps per step, the sweep order.
pub(crate) type Schedule<'a> = (&'a [Step], usize, SweepOrder);

/// The hand-written lane kernels of a precision at block width `L`: whether each takes a
/// layout, and running it. A precision and width without such a kernel says it fits nothing,
/// so the route never asks it to run (its `avx2` and `avx512` then panic).
pub(crate) trait WrittenLanes<const L: usize>: Real {
    /// Whether the hand-written AVX-512 kernel runs blocks of `L` reads of `layout` here.
    fn avx512_fits(layout: &Layout<Self>) -> bool {
        let _ = layout;
        false
    }

    /// Whether the hand-written AVX2 kernel runs blocks of `L` reads of `layout` here.
    fn avx2_fits(layout: &Layout<Self>, replicas: usize) -> bool {
        let _ = (layout, replicas);
        false
    }

    /// Runs the AVX-512 kernel on the block.
    fn avx512(block: &mut LaneBlock<Self, L>, layout: &Layout<Self>, run: Schedule<'_>) {
        let _ = (block, layout, run);
        unreachable!("no hand-written AVX-512 lane kernel of this shape: the route never asks");
    }

    /// Runs the AVX2 kernel on the block.
    fn avx2(block: &mut LaneBlock<Self, L>, layout: &Layout<Self>, run: Schedule<'_>) {
        let _ = (block, layout, run);
        unreachable!("no hand-written AVX2 lane kernel of this shape: the route never asks");
    }
}

/// `f32` reads have the AVX-512 kernel in wide blocks (one 512-bit register of 16 lanes), no
/// narrow blocks and no hand-written AVX2 kernel.
impl WrittenLanes<WIDE> for f32 {
    fn avx512_fits(layout: &Layout<f32>) -> bool {
        avx512_fits(layout)
    }

    fn avx512(block: &mut LaneBlock<f32, WIDE>, layout: &Layout<f32>, run: Schedule<'_>) {
        #[cfg(target_arch = "x86_64")]
        block.run_avx512::<avx512::F32x16>(layout, run);
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (block, layout, run);
    }
}

impl WrittenLanes<NARROW> for f32 {}

/// `f64` reads have both hand-written kernels in both widths (the AVX-512 one as one register
/// of 8 lanes or a pair).
impl WrittenLanes<NARROW> for f64 {
    fn avx512_fits(layout: &Layout<f64>) -> bool {
        avx512_fits(layout)
    }

    fn avx2_fits(layout: &Layout<f64>, replicas: usize) -> bool {
        avx2_fits(layout, NARROW, replicas)
    }

    fn avx512(block: &mut LaneBlock<f64, NARROW>, layout: &Layout<f64>, run: Schedule<'_>) {
        #[cfg(target_arch = "x86_64")]
        block.run_avx512::<avx512::F64x8>(layout, run);
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (block, layout, run);
    }

    fn avx2(block: &mut LaneBlock<f64, NARROW>, layout: &Layout<f64>, run: Schedule<'_>) {
        block.run_avx2(layout, run);
    }
}

impl WrittenLanes<WIDE> for f64 {
    fn avx512_fits(layout: &Layout<f64>) -> bool {
        avx512_fits(layout)
    }

    fn avx2_fits(layout: &Layout<f64>, replicas: usize) -> bool {
        avx2_fits(layout, WIDE, replicas)
    }

    fn avx512(block: &mut LaneBlock<f64, WIDE>, layout: &Layout<f64>, run: Schedule<'_>) {
        #[cfg(target_arch = "x86_64")]
        block.run_avx512::<avx512::Pair<avx512::F64x8>>(layout, run);
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (block, layout, run);
    }

    fn avx2(block: &mut LaneBlock<f64, WIDE>, layout: &Layout<f64>, run: Schedule<'_>) {
        block.run_avx2(layout, run);
    }
}

/// Whether the AVX-512 lane kernel runs `layout` here (CPU, spins, couplings whose double is
/// finite).
fn avx512_fits<R: Real>(layout: &Layout<R>) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        avx512::runs(layout)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = layout;
        false
    }
}

/// Whether the AVX2 lane kernel runs blocks of `lanes` reads of `layout` here.
fn avx2_fits(layout: &Layout<f64>, lanes: usize, replicas: usize) -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        avx2::runs(layout, lanes, replicas)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let _ = (layout, lanes, replicas);
        false
    }
}

impl<R: Real, const L: usize> LaneBlock<R, L> {
    /// The AVX-512 kernel of shape `W` on this block (whose rows are `W`'s).
    #[cfg(target_arch = "x86_64")]
    fn run_avx512<W>(&mut self, layout: &Layout<R>, run: Schedule<'_>)
    where
        W: avx512::Wide<Real = R, Row = [R; L], Words = [u64; L]>,
    {
        let state = avx512::BlockState::<W> {
            replicas: self.replicas,
            spins: &mut self.spins,
            field: &mut self.field,
            rng: &mut self.rng,
        };
        let ran = avx512::anneal(state, layout, run);
        assert!(
            ran,
            "the route sends a block to the AVX-512 kernel only where it runs"
        );
    }
}

impl<const L: usize> LaneBlock<f64, L> {
    /// The hand-written AVX2 kernel on this block.
    fn run_avx2(&mut self, layout: &Layout<f64>, (steps, sweeps_per_step, order): Schedule<'_>) {
        #[cfg(target_arch = "x86_64")]
        {
            let state = avx2::BlockState {
                replicas: self.replicas,
                spins: &mut self.spins,
                field: &mut self.field,
                rng: &mut self.rng,
            };
            avx2::anneal(state, layout, steps, (sweeps_per_step, order));
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (layout, steps, sweeps_per_step, order);
    }
}

/// A step's parameters in the kernel's precision.
struct Sweep<R> {
    beta: R,
    w_plus: R,
    inv_replicas: R,
}
