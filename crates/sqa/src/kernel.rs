//! The Metropolis kernel: one anneal of one read over a replica stack, allocation-free.
//!
//! The state of a read is its replica stack `spins[l * n + j]` (as `+-1.0`) and, for every
//! spin of every replica, its cached local field `field[l * n + j] = h_j + sum_k J_jk s[l][k]`.
//! An attempt reads the cached field, so a rejected move costs O(1); only an accepted flip
//! touches the spin's neighbours in its own replica.
//!
//! Flipping `s = s[l][j]` changes `H_eff` (see `ising_model::TrotterHamiltonian`) by
//!
//! ```text
//! dE = -2 s (field[l][j] / N_r - w_plus (s[l-1][j] + s[l+1][j])),
//! ```
//!
//! because `(1/N_r) E(s[l])` changes by `-2 s field / N_r` and the replica term
//! `-w_plus s (s[l-1][j] + s[l+1][j])` changes sign. With one replica the second term is absent.
//! The move is accepted with probability `min(1, exp(-beta dE))`.

use crate::layout::{Layout, Replicas, decision_bits, random_site, refresh_before, ring};
use crate::params::{Step, SweepOrder};
use crate::real::{Real, accepts};
use crate::stream::Stream;

/// Watches accepted flips; the production observer does nothing and compiles away.
pub(crate) trait FlipObserver {
    /// Whether `accepted` does anything (kernels skip the bookkeeping it needs where not).
    const WATCHES: bool = true;

    /// Called after every accepted flip of stack entry `index` with the new state and the
    /// flip's `dE`.
    fn accepted<R: Real>(&mut self, state: &Replicas<R>, step: &Step, index: usize, delta: f64);
}

/// The no-op observer of production anneals.
pub(crate) struct Unobserved;

impl FlipObserver for Unobserved {
    const WATCHES: bool = false;

    #[inline(always)]
    fn accepted<R: Real>(&mut self, _: &Replicas<R>, _: &Step, _: usize, _: f64) {}
}

/// What stays fixed during one sweep: the problem and the step's parameters.
struct Sweep<'a, R> {
    layout: &'a Layout<R>,
    beta: R,
    w_plus: R,
    inv_replicas: R,
}

impl<R: Real> Sweep<'_, R> {
    /// One Metropolis attempt on spin `j` of the replica at offset `base = l * n`, whose
    /// imaginary-time neighbours sit at offsets `prev` and `next`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn attempt<const QUANTUM: bool, O: FlipObserver>(
        &self,
        state: &mut Replicas<R>,
        (base, prev, next): (usize, usize, usize),
        j: usize,
        step: &Step,
        bits: u64,
        observer: &mut O,
    ) {
        let idx = base + j;
        let s = state.spins[idx];
        let delta = if QUANTUM {
            let neighbours = state.spins[prev + j] + state.spins[next + j];
            -R::TWO * s * (state.field[idx] * self.inv_replicas - self.w_plus * neighbours)
        } else {
            -R::TWO * s * state.field[idx]
        };
        // Downhill and flat moves are always accepted; the caller drew the attempt's word all
        // the same, so that every attempt consumes one word of the stream, as in the lane
        // kernels.
        if delta > R::ZERO && !accepts(self.beta * delta, bits) {
            return;
        }
        state.spins[idx] = -s;
        let change = -R::TWO * s;
        let layout = self.layout;
        let (from, to) = (layout.start[j], layout.start[j + 1]);
        let field = &mut state.field[base..base + layout.n];
        for (&k, &coupling) in layout.neighbour[from..to]
            .iter()
            .zip(&layout.coupling[from..to])
        {
            field[k as usize] = field[k as usize] + change * coupling;
        }
        observer.accepted(state, step, idx, delta.to_f64());
    }

    fn sequential<const QUANTUM: bool, O: FlipObserver>(
        &self,
        state: &mut Replicas<R>,
        step: &Step,
        rng: &mut Stream,
        observer: &mut O,
    ) {
        let (n, replicas) = (self.layout.n, state.replicas);
        for l in 0..replicas {
            let offsets = ring(l, replicas, n);
            for j in 0..n {
                let bits = rng.next_u64();
                self.attempt::<QUANTUM, O>(state, offsets, j, step, bits, observer);
            }
        }
    }

    fn random_site<const QUANTUM: bool, O: FlipObserver>(
        &self,
        state: &mut Replicas<R>,
        step: &Step,
        rng: &mut Stream,
        observer: &mut O,
    ) {
        let (n, replicas) = (self.layout.n, state.replicas);
        // Stream contract 2: one word per attempt, its high half choosing the spin and the
        // replica, its low half the decision's uniform.
        for _ in 0..n * replicas {
            let word = rng.next_u64();
            let (j, l) = random_site(word, n, if QUANTUM { replicas } else { 1 });
            let offsets = ring(l, replicas, n);
            self.attempt::<QUANTUM, O>(state, offsets, j, step, decision_bits(word), observer);
        }
    }
}

/// Runs the whole schedule on one read.
pub(crate) fn anneal<R: Real, O: FlipObserver>(
    layout: &Layout<R>,
    state: &mut Replicas<R>,
    (steps, sweeps_per_step, order): (&[Step], usize, SweepOrder),
    rng: &mut Stream,
    observer: &mut O,
) {
    if layout.n == 0 {
        return;
    }
    let quantum = state.replicas > 1;
    let inv_replicas = R::from_f64(1.0 / state.replicas as f64);
    for (t, step) in steps.iter().enumerate() {
        if refresh_before::<R>(t) {
            state.refresh_fields(layout);
        }
        let sweep = Sweep {
            layout,
            beta: R::from_f64(step.beta),
            w_plus: R::from_f64(step.w_plus),
            inv_replicas,
        };
        for _ in 0..sweeps_per_step {
            match (order, quantum) {
                // Colour classes run in `colour`; the annealer never sends them here.
                (SweepOrder::Sequential | SweepOrder::ColourClasses, true) => {
                    sweep.sequential::<true, O>(state, step, rng, observer)
                }
                (SweepOrder::Sequential | SweepOrder::ColourClasses, false) => {
                    sweep.sequential::<false, O>(state, step, rng, observer)
                }
                (SweepOrder::RandomSite, true) => {
                    sweep.random_site::<true, O>(state, step, rng, observer)
                }
                (SweepOrder::RandomSite, false) => {
                    sweep.random_site::<false, O>(state, step, rng, observer)
                }
            }
        }
    }
}
