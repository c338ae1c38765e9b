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

use rand::Rng;
use rand_xoshiro::Xoshiro256PlusPlus;

use ising_model::Ising;

use crate::params::{Step, SweepOrder};

/// A problem laid out once per anneal call for the kernel: biases and CSR adjacency.
pub(crate) struct Layout {
    n: usize,
    h: Vec<f64>,
    start: Vec<usize>,
    neighbour: Vec<u32>,
    coupling: Vec<f64>,
}

impl Layout {
    pub(crate) fn new(ising: &Ising) -> Self {
        let n = ising.num_spins();
        let mut start = Vec::with_capacity(n + 1);
        let mut neighbour = Vec::new();
        let mut coupling = Vec::new();
        start.push(0);
        for i in 0..n {
            for (j, value) in ising.neighbours(i) {
                // Graphs above 4 billion spins are not a concern of a Monte Carlo annealer.
                neighbour.push(u32::try_from(j).unwrap_or(u32::MAX));
                coupling.push(value);
            }
            start.push(neighbour.len());
        }
        Layout {
            n,
            h: ising.h().to_vec(),
            start,
            neighbour,
            coupling,
        }
    }

    #[cfg(test)]
    pub(crate) fn num_spins(&self) -> usize {
        self.n
    }
}

/// The replica stack of one read and its cached local fields.
pub(crate) struct Replicas {
    replicas: usize,
    spins: Vec<f64>,
    field: Vec<f64>,
}

impl Replicas {
    pub(crate) fn new(replicas: usize, n: usize) -> Self {
        Replicas {
            replicas,
            spins: vec![1.0; replicas * n],
            field: vec![0.0; replicas * n],
        }
    }

    /// Sets every spin from the read's generator: one bit per spin.
    pub(crate) fn randomise(&mut self, layout: &Layout, rng: &mut Xoshiro256PlusPlus) {
        for chunk in self.spins.chunks_mut(64) {
            let bits = rng.next_u64();
            for (b, s) in chunk.iter_mut().enumerate() {
                *s = if (bits >> b) & 1 == 1 { 1.0 } else { -1.0 };
            }
        }
        self.refresh_fields(layout);
    }

    /// Sets the stack from `stack` (`replicas x n` spins in {-1, +1}).
    pub(crate) fn set(&mut self, layout: &Layout, stack: &[i8]) {
        for (s, &v) in self.spins.iter_mut().zip(stack) {
            *s = f64::from(v);
        }
        self.refresh_fields(layout);
    }

    fn refresh_fields(&mut self, layout: &Layout) {
        let n = layout.n;
        for l in 0..self.replicas {
            let spins = &self.spins[l * n..(l + 1) * n];
            for j in 0..n {
                let mut f = layout.h[j];
                for e in layout.start[j]..layout.start[j + 1] {
                    f += layout.coupling[e] * spins[layout.neighbour[e] as usize];
                }
                self.field[l * n + j] = f;
            }
        }
    }

    /// Writes the stack as `i8` spins.
    pub(crate) fn write(&self, out: &mut [i8]) {
        for (o, &s) in out.iter_mut().zip(&self.spins) {
            *o = if s > 0.0 { 1 } else { -1 };
        }
    }

    #[cfg(test)]
    pub(crate) fn spins(&self) -> &[f64] {
        &self.spins
    }

    #[cfg(test)]
    pub(crate) fn fields(&self) -> &[f64] {
        &self.field
    }
}

/// Watches accepted flips; the production observer does nothing and compiles away.
pub(crate) trait FlipObserver {
    /// Called after every accepted flip of stack entry `index` with the new state and the
    /// flip's `dE`.
    fn accepted(&mut self, state: &Replicas, step: &Step, index: usize, delta: f64);
}

/// The no-op observer of production anneals.
pub(crate) struct Unobserved;

impl FlipObserver for Unobserved {
    #[inline(always)]
    fn accepted(&mut self, _: &Replicas, _: &Step, _: usize, _: f64) {}
}

/// `2^-53`: turns the top 53 bits of a generator output into a uniform in [0, 1).
const UNIT: f64 = 1.0 / (1u64 << 53) as f64;

/// Metropolis acceptance of an uphill move with `x = beta dE > 0`.
///
/// Exact with respect to `u < exp(-x)` for a uniform `u` on the grid `k 2^-53`: for
/// `x > 37.5`, `exp(-x) < 2^-53`, so only `u = 0` is below it, which this decides without
/// calling `exp` (the common case late in an anneal); `x = +inf` (`kT = 0`) never accepts.
#[inline(always)]
fn accept_uphill(x: f64, rng: &mut Xoshiro256PlusPlus) -> bool {
    let bits = rng.next_u64() >> 11;
    if x > 37.5 {
        bits == 0 && x < 745.0
    } else {
        (bits as f64) * UNIT < (-x).exp()
    }
}

/// One Metropolis attempt on spin `j` of the replica at offset `base = l * n`, whose
/// imaginary-time neighbours sit at offsets `prev` and `next`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn attempt<const QUANTUM: bool, O: FlipObserver>(
    layout: &Layout,
    state: &mut Replicas,
    base: usize,
    prev: usize,
    next: usize,
    j: usize,
    step: &Step,
    inv_replicas: f64,
    rng: &mut Xoshiro256PlusPlus,
    observer: &mut O,
) {
    let idx = base + j;
    let s = state.spins[idx];
    let delta = if QUANTUM {
        let neighbours = state.spins[prev + j] + state.spins[next + j];
        -2.0 * s * (state.field[idx] * inv_replicas - step.w_plus * neighbours)
    } else {
        -2.0 * s * state.field[idx]
    };
    if delta > 0.0 && !accept_uphill(step.beta * delta, rng) {
        return;
    }
    state.spins[idx] = -s;
    let change = -2.0 * s;
    for e in layout.start[j]..layout.start[j + 1] {
        state.field[base + layout.neighbour[e] as usize] += change * layout.coupling[e];
    }
    observer.accepted(state, step, idx, delta);
}

/// Offsets of replica `l` and of its two imaginary-time neighbours (periodic).
#[inline(always)]
fn ring(l: usize, replicas: usize, n: usize) -> (usize, usize, usize) {
    let prev = if l == 0 { replicas - 1 } else { l - 1 };
    let next = if l + 1 == replicas { 0 } else { l + 1 };
    (l * n, prev * n, next * n)
}

fn sweep_sequential<const QUANTUM: bool, O: FlipObserver>(
    layout: &Layout,
    state: &mut Replicas,
    step: &Step,
    rng: &mut Xoshiro256PlusPlus,
    observer: &mut O,
) {
    let (n, replicas) = (layout.n, state.replicas);
    let inv = 1.0 / replicas as f64;
    for l in 0..replicas {
        let (base, prev, next) = ring(l, replicas, n);
        for j in 0..n {
            attempt::<QUANTUM, O>(layout, state, base, prev, next, j, step, inv, rng, observer);
        }
    }
}

/// Uniform integer in `0..range` from 32 random bits (multiply-high; bias below `range / 2^32`).
#[inline(always)]
fn below(bits32: u64, range: usize) -> usize {
    ((bits32 * range as u64) >> 32) as usize
}

fn sweep_random<const QUANTUM: bool, O: FlipObserver>(
    layout: &Layout,
    state: &mut Replicas,
    step: &Step,
    rng: &mut Xoshiro256PlusPlus,
    observer: &mut O,
) {
    let (n, replicas) = (layout.n, state.replicas);
    let inv = 1.0 / replicas as f64;
    for _ in 0..n * replicas {
        let r = rng.next_u64();
        let j = below(r >> 32, n);
        let l = if QUANTUM {
            below(r & 0xffff_ffff, replicas)
        } else {
            0
        };
        let (base, prev, next) = ring(l, replicas, n);
        attempt::<QUANTUM, O>(layout, state, base, prev, next, j, step, inv, rng, observer);
    }
}

/// Runs the whole schedule on one read.
pub(crate) fn anneal<O: FlipObserver>(
    layout: &Layout,
    state: &mut Replicas,
    steps: &[Step],
    sweeps_per_step: usize,
    order: SweepOrder,
    rng: &mut Xoshiro256PlusPlus,
    observer: &mut O,
) {
    if layout.n == 0 {
        return;
    }
    let quantum = state.replicas > 1;
    for step in steps {
        for _ in 0..sweeps_per_step {
            match (order, quantum) {
                (SweepOrder::Sequential, true) => {
                    sweep_sequential::<true, O>(layout, state, step, rng, observer)
                }
                (SweepOrder::Sequential, false) => {
                    sweep_sequential::<false, O>(layout, state, step, rng, observer)
                }
                (SweepOrder::RandomSite, true) => {
                    sweep_random::<true, O>(layout, state, step, rng, observer)
                }
                (SweepOrder::RandomSite, false) => {
                    sweep_random::<false, O>(layout, state, step, rng, observer)
                }
            }
        }
    }
}
