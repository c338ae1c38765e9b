//! The colour-class sweep: the spins of one replica split into classes of mutually uncoupled
//! spins, and every class attempted [`LANES`] spins at a time in vector lanes.
//!
//! Spins of one class do not interact within their replica, and their imaginary-time
//! neighbours sit in other replicas, which do not change while the class is attempted. So the
//! energy change of every spin of a class can be computed before any of them flips, and
//! attempting them all at once is the same Markov chain as a sequential sweep in class order:
//! every single-spin Metropolis update satisfies detailed balance for the Boltzmann
//! distribution of `H_eff`, and so does their product. It is its own [`crate::SweepOrder`] all
//! the same (`ColourClasses`): the visiting order and the random draws differ from
//! `Sequential`, so the numbers do, and the oracle tests check it on its own.
//!
//! Layout: the spins are relabelled class by class ([`Colouring`]), every class padded to a
//! multiple of [`LANES`] with ghost spins (no bias, no coupling; they flip freely and are
//! dropped from the result), so that a lane block is a contiguous, aligned run of one class.
//! Energy changes, draws and decisions run in lanes; the flips that were accepted then update
//! their neighbours' cached fields one after the other, in lane order.
//!
//! Draws: lane `k` has its own Xoshiro256++ stream, seeded (as `seed_from_u64`) from the
//! `k`-th word its read's stream gives after the initial state; every lane block consumes one
//! word of every lane's stream. Only the read's seed decides the numbers: the same code is
//! compiled for the baseline CPU, AVX2 and AVX-512 ([`crate::Kernel`]), and they agree bit for
//! bit (the fast `exp` may differ by a rounding, and the decision band hands such cases to
//! libm, see [`crate::metropolis`]).
//!
//! Colouring: a bipartite problem (Chimera, a clamped QBM's hidden layer) gets its two
//! classes by breadth-first search; any other gets a greedy colouring in decreasing order of
//! degree. Dense problems get many small classes and waste lanes on ghosts: for them the
//! sequential sweep is faster.

use ising_model::Ising;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::dispatch::Kernel;
use crate::kernel::FlipObserver;
use crate::lane::decide;
use crate::layout::{Layout, Replicas, refresh_before, ring};
use crate::params::Step;
use crate::real::Real;
use crate::stream::Stream;

#[cfg(target_arch = "x86_64")]
mod avx2;

/// Spins per lane block (and the padding of every class).
pub(crate) const LANES: usize = 8;

/// A relabelling of a problem's spins class by class: position `p` of the padded layout holds
/// spin `spin_at[p]` (or a ghost), and class `c` is the positions `classes[c]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Colouring {
    /// The problem's spin at every padded position, `None` for a ghost.
    pub(crate) spin_at: Vec<Option<usize>>,
    /// The padded position of every spin of the problem.
    pub(crate) position: Vec<usize>,
    /// The classes as position ranges, each a multiple of [`LANES`] long.
    pub(crate) classes: Vec<(usize, usize)>,
}

impl Colouring {
    /// Colours `ising`'s interaction graph: two classes if it is bipartite, else greedily.
    pub(crate) fn of(ising: &Ising) -> Self {
        let n = ising.num_spins();
        let colour = two_colouring(ising).unwrap_or_else(|| greedy_colouring(ising));
        let count = colour.iter().map(|&c| c + 1).max().unwrap_or(0);
        let mut spin_at = Vec::with_capacity(n + count * LANES);
        let mut position = vec![0; n];
        let mut classes = Vec::with_capacity(count);
        for c in 0..count {
            let from = spin_at.len();
            for (j, _) in colour.iter().enumerate().filter(|&(_, &k)| k == c) {
                position[j] = spin_at.len();
                spin_at.push(Some(j));
            }
            while !spin_at.len().is_multiple_of(LANES) {
                spin_at.push(None);
            }
            classes.push((from, spin_at.len()));
        }
        Colouring {
            spin_at,
            position,
            classes,
        }
    }

    /// Spins of the padded layout (ghosts included).
    pub(crate) fn padded_len(&self) -> usize {
        self.spin_at.len()
    }

    /// Loads a replica stack in the problem's order (`replicas x n`) into the padded state
    /// (ghosts up) and computes its fields.
    pub(crate) fn load<R: Real>(&self, layout: &Layout<R>, stack: &[i8], state: &mut Replicas<R>) {
        let (n, padded) = (self.position.len(), self.padded_len());
        for (l, replica) in state.spins.chunks_exact_mut(padded.max(1)).enumerate() {
            for (s, spin) in replica.iter_mut().zip(&self.spin_at) {
                let value = spin.map_or(1, |j| stack[l * n + j]);
                *s = R::from_f64(f64::from(value));
            }
        }
        state.refresh_fields(layout);
    }

    /// Writes the padded state back in the problem's order, as `i8` spins.
    pub(crate) fn write<R: Real>(&self, state: &Replicas<R>, out: &mut [i8]) {
        let (n, padded) = (self.position.len(), self.padded_len());
        for (l, replica) in state.spins.chunks_exact(padded.max(1)).enumerate() {
            for (j, &p) in self.position.iter().enumerate() {
                out[l * n + j] = if replica[p] > R::ZERO { 1 } else { -1 };
            }
        }
    }
}

/// A two-colouring of the interaction graph by breadth-first search, `None` if it has an odd
/// cycle.
fn two_colouring(ising: &Ising) -> Option<Vec<usize>> {
    let n = ising.num_spins();
    let mut colour = vec![usize::MAX; n];
    let mut queue = std::collections::VecDeque::new();
    for root in 0..n {
        if colour[root] != usize::MAX {
            continue;
        }
        colour[root] = 0;
        queue.push_back(root);
        while let Some(i) = queue.pop_front() {
            for (j, _) in ising.neighbours(i) {
                if colour[j] == usize::MAX {
                    colour[j] = 1 - colour[i];
                    queue.push_back(j);
                } else if colour[j] == colour[i] {
                    return None;
                }
            }
        }
    }
    Some(colour)
}

/// Welsh and Powell's greedy colouring: spins in decreasing order of degree (ties by index),
/// each the smallest colour none of its coloured neighbours has.
fn greedy_colouring(ising: &Ising) -> Vec<usize> {
    let n = ising.num_spins();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| (std::cmp::Reverse(ising.neighbours(i).count()), i));
    let mut colour = vec![usize::MAX; n];
    let mut taken = Vec::new();
    for i in order {
        taken.clear();
        taken.extend(
            ising
                .neighbours(i)
                .map(|(j, _)| colour[j])
                .filter(|&c| c != usize::MAX),
        );
        taken.sort_unstable();
        taken.dedup();
        colour[i] = taken
            .iter()
            .enumerate()
            .find(|&(k, &c)| k != c)
            .map_or(taken.len(), |(k, _)| k);
    }
    colour
}

/// The draws of the [`LANES`] lanes: Xoshiro256++ states, word-major (`rng[word][lane]`).
pub(crate) struct LaneStreams {
    pub(crate) rng: [[u64; LANES]; 4],
}

impl LaneStreams {
    /// Seeds every lane's stream from the next word of the read's stream.
    pub(crate) fn seeded(read: &mut Stream) -> Self {
        let mut rng = [[0u64; LANES]; 4];
        for lane in 0..LANES {
            let generator = Xoshiro256PlusPlus::seed_from_u64(read.next_u64());
            let stream = Stream::continuing(&generator);
            for (word, &s) in rng.iter_mut().zip(&stream.s) {
                word[lane] = s;
            }
        }
        LaneStreams { rng }
    }

    /// The next word of every lane's stream, by the step `G`.
    #[inline(always)]
    fn next<G: LaneDraws>(&mut self) -> [u64; LANES] {
        // SAFETY: `anneal_body` is instantiated with `G = Avx2` only in kernels compiled with
        // AVX2, which run only where the CPU has it.
        #[allow(unsafe_code)]
        unsafe {
            G::next(&mut self.rng)
        }
    }
}

/// One Xoshiro256++ step of every lane: the next words, the states advanced.
#[allow(unsafe_code)]
pub(crate) trait LaneDraws {
    /// # Safety
    /// The CPU has every feature the implementation needs ([`Portable`]: none).
    unsafe fn next(rng: &mut [[u64; LANES]; 4]) -> [u64; LANES];
}

/// The step in portable code, for every CPU.
pub(crate) struct Portable;

#[allow(unsafe_code)]
impl LaneDraws for Portable {
    #[inline(always)]
    unsafe fn next(rng: &mut [[u64; LANES]; 4]) -> [u64; LANES] {
        crate::stream::next_in_lanes(rng)
    }
}

/// One anneal of one read: the whole schedule with colour-class sweeps, on the padded layout,
/// by the colour code of `kernel` (the scalar kernel's is the baseline build; the hand-written
/// AVX2 anneal takes `f64` reads without an observer).
#[allow(unsafe_code)]
pub(crate) fn anneal<R: Real, O: FlipObserver>(
    kernel: Kernel,
    (run, shared): (ClassRun<'_, R>, &Shared),
    state: &mut Replicas<R>,
    rng: &mut LaneStreams,
    observer: &mut O,
) {
    #[cfg(target_arch = "x86_64")]
    if kernel == Kernel::Avx2 && !O::WATCHES && written_f64(run, shared, state, rng) {
        return;
    }
    match kernel {
        // SAFETY: the annealer runs `Avx2` and `Avx512` only where `Kernel::runs_here` found
        // every feature these builds are compiled for.
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx2 => unsafe { anneal_avx2(run, state, rng, observer) },
        #[cfg(target_arch = "x86_64")]
        Kernel::Avx512 => unsafe { anneal_avx512(run, state, rng, observer) },
        _ => anneal_body::<R, O, Portable, false>(run, state, rng, observer),
    }
}

/// The hand-written AVX2 kernel (`colour/avx2.rs`), where the read is in `f64`; `false`
/// (nothing touched) otherwise.
#[cfg(target_arch = "x86_64")]
fn written_f64<R: Real>(
    run: ClassRun<'_, R>,
    shared: &Shared,
    state: &mut Replicas<R>,
    rng: &mut LaneStreams,
) -> bool {
    use std::any::Any;
    let (Some(state), Some(layout)) = (
        (state as &mut dyn Any).downcast_mut::<Replicas<f64>>(),
        (run.layout as &dyn Any).downcast_ref::<Layout<f64>>(),
    ) else {
        return false;
    };
    let run = ClassRun {
        layout,
        classes: run.classes,
        steps: run.steps,
        sweeps_per_step: run.sweeps_per_step,
    };
    avx2::written::anneal(run, state, rng, &shared.written);
    true
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn anneal_avx2<R: Real, O: FlipObserver>(
    run: ClassRun<'_, R>,
    state: &mut Replicas<R>,
    rng: &mut LaneStreams,
    observer: &mut O,
) {
    anneal_body::<R, O, avx2::Avx2, true>(run, state, rng, observer);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
fn anneal_avx512<R: Real, O: FlipObserver>(
    run: ClassRun<'_, R>,
    state: &mut Replicas<R>,
    rng: &mut LaneStreams,
    observer: &mut O,
) {
    anneal_body::<R, O, avx2::Avx2, true>(run, state, rng, observer);
}

/// What the reads of one call (one worker's) share beyond [`ClassRun`], made on the first
/// read that needs it: the hand-written AVX2 kernel's plan (its blocks and their field
/// updates).
#[derive(Default)]
pub(crate) struct Shared {
    #[cfg(target_arch = "x86_64")]
    written: std::cell::OnceCell<avx2::written::Plan>,
}

/// What one read's anneal reads: the padded layout, its classes, the schedule.
#[derive(Clone, Copy)]
pub(crate) struct ClassRun<'a, R> {
    pub(crate) layout: &'a Layout<R>,
    pub(crate) classes: &'a [(usize, usize)],
    pub(crate) steps: &'a [Step],
    pub(crate) sweeps_per_step: usize,
}

/// A step's parameters in the kernel's precision.
struct Sweep<'a, R> {
    layout: &'a Layout<R>,
    beta: R,
    w_plus: R,
    inv_replicas: R,
}

#[inline(always)]
fn anneal_body<R: Real, O: FlipObserver, G: LaneDraws, const FMA: bool>(
    run: ClassRun<'_, R>,
    state: &mut Replicas<R>,
    rng: &mut LaneStreams,
    observer: &mut O,
) {
    let layout = run.layout;
    if layout.n == 0 {
        return;
    }
    let replicas = state.replicas;
    let inv_replicas = R::from_f64(1.0 / replicas as f64);
    for (t, step) in run.steps.iter().enumerate() {
        if refresh_before::<R>(t) {
            state.refresh_fields(layout);
        }
        let sweep = Sweep {
            layout,
            beta: R::from_f64(step.beta),
            w_plus: R::from_f64(step.w_plus),
            inv_replicas,
        };
        for _ in 0..run.sweeps_per_step {
            for l in 0..replicas {
                let offsets = ring(l, replicas, layout.n);
                for &(from, to) in run.classes {
                    for start in (from..to).step_by(LANES) {
                        if replicas > 1 {
                            sweep.block::<O, G, true, FMA>(
                                state, offsets, start, rng, step, observer,
                            );
                        } else {
                            sweep.block::<O, G, false, FMA>(
                                state, offsets, start, rng, step, observer,
                            );
                        }
                    }
                }
            }
        }
    }
}

impl<R: Real> Sweep<'_, R> {
    /// Attempts the [`LANES`] spins of one class at positions `start..start + LANES` of the
    /// replica at offset `base` (imaginary-time neighbours at `prev` and `next`).
    #[inline(always)]
    fn block<O: FlipObserver, G: LaneDraws, const QUANTUM: bool, const FMA: bool>(
        &self,
        state: &mut Replicas<R>,
        (base, prev, next): (usize, usize, usize),
        start: usize,
        rng: &mut LaneStreams,
        step: &Step,
        observer: &mut O,
    ) {
        let at = base + start;
        let mut delta = [R::ZERO; LANES];
        {
            let s = &state.spins[at..at + LANES];
            let f = &state.field[at..at + LANES];
            if QUANTUM {
                let sp = &state.spins[prev + start..prev + start + LANES];
                let sn = &state.spins[next + start..next + start + LANES];
                for i in 0..LANES {
                    let neighbours = sp[i] + sn[i];
                    delta[i] =
                        -R::TWO * s[i] * (f[i] * self.inv_replicas - self.w_plus * neighbours);
                }
            } else {
                for i in 0..LANES {
                    delta[i] = -R::TWO * s[i] * f[i];
                }
            }
        }
        let flip = decide::<R, LANES, FMA>(&delta, &rng.next::<G>(), self.beta);
        let mut mask = 0u32;
        for (i, &f) in flip.iter().enumerate() {
            mask |= u32::from(f) << i;
        }
        if O::WATCHES {
            self.flip_watched(state, (base, start), mask, (step, &delta), observer);
        } else {
            self.flip(state, (base, start), mask);
        }
    }

    /// Flips the spins of `mask` (lanes of the block at `start` of the replica at `base`) and
    /// updates their neighbours' fields, in lane order.
    #[inline(always)]
    fn flip(&self, state: &mut Replicas<R>, (base, start): (usize, usize), mut mask: u32) {
        let layout = self.layout;
        let n = layout.n;
        // Local slices: the compiler need not reload the vectors' headers after every store.
        let (first, neighbour, coupling) = (
            &layout.start[..],
            &layout.neighbour[..],
            &layout.coupling[..],
        );
        let spins = &mut state.spins[base..base + n];
        let field = &mut state.field[base..base + n];
        while mask != 0 {
            let j = start + mask.trailing_zeros() as usize;
            mask &= mask - 1;
            let s = spins[j];
            spins[j] = -s;
            let change = -R::TWO * s;
            let (from, to) = (first[j], first[j + 1]);
            for (&k, &c) in neighbour[from..to].iter().zip(&coupling[from..to]) {
                field[k as usize] = field[k as usize] + change * c;
            }
        }
    }

    /// [`Self::flip`] with the observer told of every flip (tests).
    #[cold]
    fn flip_watched<O: FlipObserver>(
        &self,
        state: &mut Replicas<R>,
        (base, start): (usize, usize),
        mut mask: u32,
        (step, delta): (&Step, &[R; LANES]),
        observer: &mut O,
    ) {
        while mask != 0 {
            let i = mask.trailing_zeros() as usize;
            self.flip(state, (base, start), 1 << i);
            mask &= mask - 1;
            observer.accepted(state, step, base + start + i, delta[i].to_f64());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ising_model::topology::Chimera;

    #[test]
    fn every_lane_continues_its_own_xoshiro_stream_in_every_kernel() {
        let mut read = Stream::continuing(&Xoshiro256PlusPlus::seed_from_u64(5));
        let mut lanes = LaneStreams::seeded(&mut read);
        let mut read = Stream::continuing(&Xoshiro256PlusPlus::seed_from_u64(5));
        let mut references: Vec<Stream> = (0..LANES)
            .map(|_| Stream::continuing(&Xoshiro256PlusPlus::seed_from_u64(read.next_u64())))
            .collect();
        let avx2 = crate::Kernel::Avx2.runs_here();
        for step in 0..1000 {
            let mut copy = LaneStreams { rng: lanes.rng };
            let words = lanes.next::<Portable>();
            #[cfg(target_arch = "x86_64")]
            if avx2 {
                assert_eq!(copy.next::<avx2::Avx2>(), words, "step {step}");
                assert_eq!(copy.rng, lanes.rng);
            }
            let _ = (&mut copy, avx2);
            for (lane, reference) in references.iter_mut().enumerate() {
                assert_eq!(
                    words[lane],
                    reference.next_u64(),
                    "lane {lane}, step {step}"
                );
            }
        }
    }

    #[test]
    fn chimera_is_two_classes_of_alternating_shores() {
        let graph = Chimera::new(2, 3, 4).unwrap().graph();
        let edges: Vec<_> = graph.edges().iter().map(|&(a, b)| (a, b, 1.0)).collect();
        let ising = Ising::new(vec![0.0; 48], edges).unwrap();
        let colouring = Colouring::of(&ising);
        assert_eq!(colouring.classes, vec![(0, 24), (24, 48)]);
        for &ising_model::Coupling { i, j, .. } in ising.couplings() {
            let class = |s: usize| usize::from(colouring.position[s] >= 24);
            assert_ne!(
                class(i),
                class(j),
                "coupled spins {i} and {j} share a class"
            );
        }
    }

    #[test]
    fn odd_cycles_get_a_proper_greedy_colouring_with_padding() {
        // A triangle with a pendant spin: three colours, each class padded to LANES.
        let ising = Ising::new(
            vec![0.0; 4],
            [(0, 1, 1.0), (1, 2, 1.0), (0, 2, 1.0), (2, 3, 1.0)],
        )
        .unwrap();
        let colouring = Colouring::of(&ising);
        assert_eq!(colouring.classes.len(), 3);
        assert!(
            colouring
                .classes
                .iter()
                .all(|&(a, b)| a % LANES == 0 && (b - a) % LANES == 0 && b > a)
        );
        let class_of = |s: usize| {
            colouring
                .classes
                .iter()
                .position(|&(a, b)| (a..b).contains(&colouring.position[s]))
        };
        for &ising_model::Coupling { i, j, .. } in ising.couplings() {
            assert_ne!(class_of(i), class_of(j), "{i} and {j}");
        }
        assert_eq!(colouring.spin_at.iter().flatten().count(), 4);
        for (j, &p) in colouring.position.iter().enumerate() {
            assert_eq!(colouring.spin_at[p], Some(j));
        }
    }
}
