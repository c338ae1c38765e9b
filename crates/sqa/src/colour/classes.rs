//! The colour kernel's data: the relabelling of a problem class by class ([`Colouring`]), the
//! lanes' own Xoshiro256++ streams ([`LaneStreams`]) and their step ([`LaneDraws`]), and what
//! one read's anneal reads ([`ClassRun`]).

use ising_model::Ising;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::layout::{Layout, Replicas};
use crate::params::Step;
use crate::real::Real;
use crate::stream::Stream;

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
    pub(crate) fn next<G: LaneDraws>(&mut self) -> [u64; LANES] {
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

/// What one read's anneal reads: the padded layout, its classes, the schedule.
#[derive(Clone, Copy)]
pub(crate) struct ClassRun<'a, R> {
    pub(crate) layout: &'a Layout<R>,
    pub(crate) classes: &'a [(usize, usize)],
    pub(crate) steps: &'a [Step],
    pub(crate) sweeps_per_step: usize,
}
