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

use crate::kernel::FlipObserver;
use crate::lane::decide;
use crate::layout::{Layout, Replicas, refresh_before, ring};
use crate::params::Step;
use crate::real::Real;
use crate::route::ColourCode;

#[cfg(target_arch = "x86_64")]
mod avx2;
mod classes;

pub(crate) use classes::{ClassRun, Colouring, LANES, LaneDraws, LaneStreams, Portable};

/// One anneal of one read: the whole schedule with colour-class sweeps, on the padded layout,
/// by `code`, the route's colour code (`crate::route`): it runs only where the CPU has the
/// code's features, the hand-written AVX2 anneal only for `f64` reads without an observer.
#[allow(unsafe_code)]
pub(crate) fn anneal<R: WrittenColour, O: FlipObserver>(
    code: ColourCode,
    (run, shared): (ClassRun<'_, R>, &Shared),
    state: &mut Replicas<R>,
    rng: &mut LaneStreams,
    observer: &mut O,
) {
    match code {
        ColourCode::Avx2Written => R::avx2(run, shared, state, rng),
        // SAFETY: the route gives these codes only on a CPU with every feature the builds are
        // compiled for (an `Avx2` or `Avx512` kernel, which `Kernel::runs_here` checked).
        #[cfg(target_arch = "x86_64")]
        ColourCode::Avx2Compiled => unsafe { anneal_avx2(run, state, rng, observer) },
        #[cfg(target_arch = "x86_64")]
        ColourCode::Avx512Compiled => unsafe { anneal_avx512(run, state, rng, observer) },
        _ => anneal_body::<R, O, Portable, false>(run, state, rng, observer),
    }
}

/// The hand-written colour anneal of a precision: `f64` has one (AVX2), `f32` none, so the
/// route never asks for it (it then panics).
pub(crate) trait WrittenColour: Real {
    /// Runs the hand-written AVX2 anneal on one read.
    fn avx2(
        run: ClassRun<'_, Self>,
        shared: &Shared,
        state: &mut Replicas<Self>,
        rng: &mut LaneStreams,
    ) {
        let _ = (run, shared, state, rng);
        unreachable!("no hand-written colour anneal in this precision: the route never asks");
    }
}

impl WrittenColour for f32 {}

impl WrittenColour for f64 {
    fn avx2(
        run: ClassRun<'_, f64>,
        shared: &Shared,
        state: &mut Replicas<f64>,
        rng: &mut LaneStreams,
    ) {
        #[cfg(target_arch = "x86_64")]
        avx2::written::anneal(run, state, rng, &shared.written);
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (run, shared, state, rng);
    }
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
    use crate::stream::Stream;
    use ising_model::Ising;
    use ising_model::topology::Chimera;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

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
