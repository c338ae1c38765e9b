//! The colour kernel's AVX2 parts: the lanes' Xoshiro256++ step in AVX2 registers (for the
//! generic body's AVX2 build, which `f32` reads take), and [`written`], the whole anneal of an
//! `f64` read written out by hand. The compiler's code for the portable step (in
//! [`super::Portable`]) moves every lane to a general register for its two 64-bit rotations,
//! which AVX2 lacks; here each rotation is a shift pair in vector registers. Integer arithmetic
//! only: the words are those of the portable step, bit for bit (a test compares them).

#![allow(unsafe_code)]

use std::arch::x86_64::*;

use super::classes::{LANES, LaneDraws};

/// The AVX2 step, for kernels compiled with AVX2.
pub(crate) struct Avx2;

impl LaneDraws for Avx2 {
    #[inline(always)]
    unsafe fn next(rng: &mut [[u64; LANES]; 4]) -> [u64; LANES] {
        // SAFETY: the caller runs on a CPU with AVX2 (the trait's contract).
        unsafe { next_avx2(rng) }
    }
}

/// `x` rotated left by `K` bits (`L = 64 - K`).
#[inline(always)]
fn rotate<const K: i32, const L: i32>(x: __m256i) -> __m256i {
    // SAFETY: only reached from `next_avx2`, which needs AVX2 of its callers.
    unsafe { _mm256_or_si256(_mm256_slli_epi64::<K>(x), _mm256_srli_epi64::<L>(x)) }
}

#[target_feature(enable = "avx2")]
#[inline]
unsafe fn next_avx2(rng: &mut [[u64; LANES]; 4]) -> [u64; LANES] {
    let mut out = [0u64; LANES];
    for half in 0..LANES / 4 {
        let at = 4 * half;
        // SAFETY: every pointer is to four words inside one of the arrays (`at + 4 <= LANES`);
        // unaligned loads and stores.
        unsafe {
            let word = |w: &[u64; LANES]| _mm256_loadu_si256(w[at..].as_ptr().cast());
            let (a, b, c, d) = (word(&rng[0]), word(&rng[1]), word(&rng[2]), word(&rng[3]));
            let sum = _mm256_add_epi64(a, d);
            let result = _mm256_add_epi64(rotate::<23, 41>(sum), a);
            let t = _mm256_slli_epi64::<17>(b);
            let c2 = _mm256_xor_si256(c, a);
            let d2 = _mm256_xor_si256(d, b);
            let store =
                |w: &mut [u64; LANES], v| _mm256_storeu_si256(w[at..].as_mut_ptr().cast(), v);
            store(&mut rng[1], _mm256_xor_si256(b, c2));
            store(&mut rng[0], _mm256_xor_si256(a, d2));
            store(&mut rng[2], _mm256_xor_si256(c2, t));
            store(&mut rng[3], rotate::<45, 19>(d2));
            _mm256_storeu_si256(out[at..].as_mut_ptr().cast(), result);
        }
    }
    out
}

/// One read's colour-class anneal written out for AVX2 in `f64`: the generic body's algorithm
/// operation for operation where the result depends on it (bit-identical samples; the colour
/// tests compare every kernel with the baseline one), with what the lane kernel of
/// `lanes/avx2.rs` does: the lanes' decision words drawn ahead of the blocks (two Xoshiro chains
/// in registers), the decision a vector mask (its `exp` of degree 4 with a wider band), the
/// block's spins written with one store. The flips' field updates (`f + c J`, unfused, in lane
/// order, as the generic body) run per block and target ([`Neighbourhood`]): each run of four
/// fields the block couples into is loaded once, gets every lane's term (zero where the lane
/// did not flip) in a register, and is stored once, without a branch on which lanes flipped.
/// Visiting the flipped lanes one by one instead, with a store and a reload per neighbour, was
/// a quarter slower: that chain of stores, reloads and mispredicted loops was the anneal's
/// critical path.
pub(crate) mod written {
    use std::arch::x86_64::*;

    use crate::colour::classes::{ClassRun, LANES, LaneStreams};
    use crate::lanes::avx2::{StepLanes, Xoshiro4};
    use crate::layout::{Replicas, ring};

    /// Blocks whose words are drawn ahead at a time.
    const CHUNK: usize = 32;

    /// What the reads of one call share: the blocks of a sweep (replica by replica, class by
    /// class) and their field updates, built, and the layout checked, by the first read.
    pub(crate) struct Plan {
        neighbourhood: Neighbourhood,
        blocks: Vec<BlockAt>,
    }

    impl Plan {
        /// # Panics
        ///
        /// If the layout's CSR arrays or its classes are inconsistent (the kernel indexes
        /// without bounds checks through them).
        fn of(run: ClassRun<'_, f64>, replicas: usize) -> Self {
            let layout = run.layout;
            let n = layout.n;
            layout.assert_consistent();
            assert!(run.classes.iter().all(|&(from, to)| {
                from <= to && to <= n && from % LANES == 0 && to % LANES == 0
            }));
            let mut blocks = Vec::new();
            for l in 0..replicas {
                let rows = ring(l, replicas, n);
                for &(from, to) in run.classes {
                    blocks.extend((from..to).step_by(LANES).map(|start| (rows, start)));
                }
            }
            Plan {
                neighbourhood: Neighbourhood::of(layout),
                blocks,
            }
        }
    }

    /// Runs the whole schedule on one read, with the call's `plan` (built here on the first
    /// read).
    ///
    /// # Panics
    ///
    /// If the state or the layout's CSR arrays are inconsistent (they index without bounds
    /// checks there), or the CPU lacks AVX2 and FMA, or `plan` was built for another layout or
    /// replica count.
    pub(crate) fn anneal(
        run: ClassRun<'_, f64>,
        state: &mut Replicas<f64>,
        rng: &mut LaneStreams,
        plan: &std::cell::OnceCell<Plan>,
    ) {
        let n = run.layout.n;
        assert!(crate::cpu::avx2());
        assert!(state.spins.len() == state.replicas * n && state.field.len() == state.spins.len());
        if n == 0 {
            return;
        }
        let plan = plan.get_or_init(|| Plan::of(run, state.replicas));
        assert_eq!(plan.blocks.len(), state.replicas * n / LANES);
        // SAFETY: AVX2 and FMA were found; the state was checked here, and the layout's CSR
        // arrays and classes by `Plan::of`.
        unsafe {
            if state.replicas > 1 {
                sweeps::<true>(run, &plan.neighbourhood, state, rng, &plan.blocks);
            } else {
                sweeps::<false>(run, &plan.neighbourhood, state, rng, &plan.blocks);
            }
        }
    }

    /// A block: its replica's offsets (itself, previous, next) and its first position.
    type BlockAt = ((usize, usize, usize), usize);

    /// A lane of a block and its four couplings into a target.
    pub(crate) type Term = (usize, [f64; 4]);

    /// Every block's field updates, so that a block's flips take the same work whichever
    /// lanes flipped (no branch on them: the accepted flips' counts and lanes are random), and
    /// each field is loaded and stored once per block.
    ///
    /// A block's neighbours are grouped into aligned runs of four positions, its *targets*
    /// (a Chimera cell's opposite shore is one; the BFS colouring keeps a shore's four spins
    /// side by side), each with the block's lanes that couple into it, in lane order, and
    /// their four couplings (0 where a position of the run is not the lane's neighbour). A
    /// target's fields are loaded, each lane's `c J` added in lane order (`c = -2 s` if the
    /// lane flipped, `+0` if not), and stored: each neighbour's field gets its flips' terms in
    /// lane order, one `f + c J` each, as in the generic body, and every other addition is of
    /// a signed zero, which changes no field but a zero's sign (`-0 + 0 = +0`). No decision
    /// reads that sign: a zero field makes `dE` a zero (not uphill: accepted), or leaves
    /// `dE = (-2 s) (+-0 / N_r - w (s_prev + s_next))` what it is. The layout has no duplicate
    /// neighbours (`Ising::new` refuses duplicate pairs), and a block's targets lie in other
    /// classes than its own (classes are aligned to [`LANES`]), so no flip touches a field its
    /// class reads.
    pub(crate) struct Neighbourhood {
        /// Block `b`'s targets: `targets[first_target[b]..first_target[b + 1]]`.
        first_target: Vec<usize>,
        /// A target's first position and its lanes' terms, `terms[from..to]`.
        targets: Vec<(usize, usize, usize)>,
        terms: Vec<Term>,
    }

    impl Neighbourhood {
        /// # Panics
        ///
        /// If the layout's length is not a multiple of [`LANES`] (the colour layout's is).
        pub(crate) fn of(layout: &crate::layout::Layout<f64>) -> Self {
            let n = layout.n;
            assert!(n.is_multiple_of(LANES));
            let (mut first_target, mut targets, mut terms) = (vec![0], Vec::new(), Vec::new());
            for start in (0..n).step_by(LANES) {
                // The block's targets in the order of their first lane's CSR order, each
                // with its lanes' couplings.
                let mut block: Vec<(usize, Vec<Term>)> = Vec::new();
                for lane in 0..LANES {
                    for (k, c) in layout.neighbours_in_f64(start + lane) {
                        let first = k - k % 4;
                        let t = match block.iter().position(|t| t.0 == first) {
                            Some(t) => t,
                            None => {
                                block.push((first, Vec::new()));
                                block.len() - 1
                            }
                        };
                        let lanes = &mut block[t].1;
                        if lanes.last().is_none_or(|&(l, _)| l != lane) {
                            lanes.push((lane, [0.0; 4]));
                        }
                        if let Some(last) = lanes.last_mut() {
                            last.1[k % 4] = c;
                        }
                    }
                }
                for (first, lanes) in block {
                    targets.push((first, terms.len(), terms.len() + lanes.len()));
                    terms.extend(lanes);
                }
                first_target.push(targets.len());
            }
            Neighbourhood {
                first_target,
                targets,
                terms,
            }
        }

        /// Block `b`'s targets: first position and `(lane, couplings)` terms.
        #[cfg(test)]
        pub(crate) fn targets_of(&self, b: usize) -> Vec<(usize, &[Term])> {
            self.targets[self.first_target[b]..self.first_target[b + 1]]
                .iter()
                .map(|&(first, from, to)| (first, &self.terms[from..to]))
                .collect()
        }
    }

    #[target_feature(enable = "avx2,fma")]
    unsafe fn sweeps<const QUANTUM: bool>(
        run: ClassRun<'_, f64>,
        neighbourhood: &Neighbourhood,
        state: &mut Replicas<f64>,
        rng: &mut LaneStreams,
        blocks: &[BlockAt],
    ) {
        let mut words = [[_mm256_setzero_si256(); 2]; CHUNK];
        let (spins, field) = (state.spins.as_mut_ptr(), state.field.as_mut_ptr());
        for step in run.steps {
            let lanes = StepLanes::of(step, state.replicas);
            for _ in 0..run.sweeps_per_step {
                for chunk in blocks.chunks(CHUNK) {
                    Xoshiro4::in_pairs(&mut rng.rng, chunk.len(), |a, g, state| {
                        words[a][g] = state.next();
                    });
                    for (&block, w) in chunk.iter().zip(&words) {
                        // SAFETY: every block lies in the state (its classes were checked), and
                        // the CSR arrays were checked by `anneal`.
                        unsafe {
                            attempt::<QUANTUM>(neighbourhood, (spins, field), block, &lanes, w)
                        };
                    }
                }
            }
        }
    }

    /// The eight spins of one block attempted at once, then, if any flipped, the fields of
    /// every target of the block ([`Neighbourhood`]).
    ///
    /// # Safety
    ///
    /// AVX2 and FMA; the block inside the state's rows, `neighbourhood` built from the layout.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn attempt<const QUANTUM: bool>(
        neighbourhood: &Neighbourhood,
        (spins, field): (*mut f64, *mut f64),
        ((base, prev, next), start): BlockAt,
        step: &StepLanes,
        words: &[__m256i; 2],
    ) {
        let mut flipped = 0u32;
        let mut changes = [0f64; LANES];
        let sign = _mm256_set1_pd(-0.0);
        for (g, &bits) in words.iter().enumerate() {
            // SAFETY: positions `start + 4 g..start + 4 g + 4` of three replicas, inside the
            // state (the caller's contract); `changes` holds eight values.
            unsafe {
                let at = start + 4 * g;
                let s = _mm256_loadu_pd(spins.add(base + at));
                let f = _mm256_loadu_pd(field.add(base + at));
                let (minus_two_s, delta) = step.energy_change::<QUANTUM>(s, f, || {
                    _mm256_add_pd(
                        _mm256_loadu_pd(spins.add(prev + at)),
                        _mm256_loadu_pd(spins.add(next + at)),
                    )
                });
                let (mut accept, unsure) = step.decide(delta, bits);
                if _mm256_movemask_pd(unsure) != 0 {
                    accept = step.decide_with_libm(delta, bits, accept, unsure);
                }
                _mm256_storeu_pd(
                    spins.add(base + at),
                    _mm256_xor_pd(s, _mm256_and_pd(accept, sign)),
                );
                // `-2 s` where the spin flipped, +0 where not.
                let change = _mm256_and_pd(accept, minus_two_s);
                _mm256_storeu_pd(changes[4 * g..].as_mut_ptr(), change);
                flipped |= _mm256_movemask_pd(accept) as u32;
            }
        }
        if flipped == 0 {
            return;
        }
        let block = start / LANES;
        // SAFETY: `block` is one of the layout's blocks (`start < n`, a multiple of LANES), and
        // `Neighbourhood::of` built its targets from the layout `anneal` checked, each four
        // positions inside the `n`, so every field updated is in the replica's rows; every
        // term's lane is below LANES.
        unsafe {
            let block_targets = (
                *neighbourhood.first_target.get_unchecked(block),
                *neighbourhood.first_target.get_unchecked(block + 1),
            );
            let targets = neighbourhood.targets.as_ptr();
            let terms = neighbourhood.terms.as_ptr();
            let field = field.add(base);
            for t in block_targets.0..block_targets.1 {
                let (first, first_term, end) = *targets.add(t);
                let f = field.add(first);
                let mut sum = _mm256_loadu_pd(f);
                for e in first_term..end {
                    let (lane, couplings) = &*terms.add(e);
                    let change = _mm256_broadcast_sd(changes.get_unchecked(*lane));
                    let term = _mm256_mul_pd(change, _mm256_loadu_pd(couplings.as_ptr()));
                    sum = _mm256_add_pd(sum, term);
                }
                _mm256_storeu_pd(f, sum);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use ising_model::Ising;
    use ising_model::topology::Chimera;

    use super::written::Neighbourhood;
    use crate::colour::classes::{Colouring, LANES};
    use crate::layout::Layout;

    /// Every position's neighbours as the block targets give them, `(neighbour, coupling
    /// bits)` sorted per position; and checks that each target's lanes are in lane order.
    fn target_neighbours(n: &Neighbourhood, layout: &Layout<f64>) -> Vec<Vec<(usize, u64)>> {
        let mut all = vec![Vec::new(); layout.n];
        for b in 0..layout.n / LANES {
            for (first, terms) in n.targets_of(b) {
                assert_eq!(first % 4, 0, "block {b}: targets are aligned");
                assert!(terms.windows(2).all(|w| w[0].0 < w[1].0), "block {b}");
                for &(lane, couplings) in terms {
                    for (i, c) in couplings.iter().enumerate() {
                        if c.to_bits() != 0 {
                            all[b * LANES + lane].push((first + i, c.to_bits()));
                        }
                    }
                }
            }
        }
        for list in &mut all {
            list.sort_unstable();
        }
        all
    }

    fn csr(layout: &Layout<f64>, j: usize) -> Vec<(usize, u64)> {
        let mut all: Vec<_> = layout
            .neighbours_in_f64(j)
            .map(|(k, c)| (k, c.to_bits()))
            .collect();
        all.sort_unstable();
        all
    }

    #[test]
    fn a_chimera_block_updates_each_shore_it_touches_once_and_keeps_every_neighbour() {
        let graph = Chimera::new(3, 3, 4).unwrap().graph();
        let couplings: Vec<_> = graph
            .edges()
            .iter()
            .enumerate()
            .map(|(k, &(a, b))| (a, b, 0.5 + (k as f64 * 0.37).sin().abs()))
            .collect();
        let ising = Ising::new(vec![0.1; 72], couplings).unwrap();
        let colouring = Colouring::of(&ising);
        let layout = Layout::relabelled(&ising, &colouring.spin_at, &colouring.position);
        let neighbourhood = Neighbourhood::of(&layout);
        assert_eq!(layout.n, 80, "two classes of 36 spins, each padded to 40");
        let kept = target_neighbours(&neighbourhood, &layout);
        for (j, kept) in kept.iter().enumerate() {
            assert_eq!(kept, &csr(&layout, j), "position {j}");
        }
        let class = |p: usize| usize::from(p >= 40);
        for b in 0..layout.n / LANES {
            let targets = neighbourhood.targets_of(b);
            let firsts: std::collections::BTreeSet<_> = targets.iter().map(|t| t.0).collect();
            assert_eq!(firsts.len(), targets.len(), "block {b}: each run once");
            assert!(targets.iter().all(|t| class(t.0) != class(b * LANES)));
            // A block of two shores of two cells touches at most those cells' two opposite
            // shores and, per shore, the same shore of at most two neighbouring cells, every
            // one by all four lanes of a shore (or of both: the first cell's opposite shore
            // is the second's left neighbour).
            assert!(targets.len() <= 6, "block {b}: {targets:?}");
            let real = (0..LANES)
                .filter(|&l| colouring.spin_at[b * LANES + l].is_some())
                .count();
            if real == LANES {
                assert!(
                    targets.iter().all(|t| t.1.len() % 4 == 0),
                    "block {b}: {targets:?}"
                );
            }
        }
    }

    #[test]
    fn an_irregular_graph_keeps_every_neighbour_once() {
        // Spin 0 couples to 8..12 and 13, spin 1 to 9, 10 and 15: two targets, run 8 by lanes
        // 0 and 1, run 12 by both; the block of spins 8..16 couples back into run 0.
        let ising = Ising::new(
            vec![0.0; 16],
            [
                (0, 8, 1.0),
                (0, 9, 2.0),
                (0, 10, 3.0),
                (0, 11, 4.0),
                (0, 13, 5.0),
                (1, 10, 6.0),
                (1, 15, 7.0),
                (1, 9, 8.0),
            ],
        )
        .unwrap();
        let layout = Layout::<f64>::new(&ising);
        let neighbourhood = Neighbourhood::of(&layout);
        let zero: &[super::written::Term] = &[(0, [1.0, 2.0, 3.0, 4.0]), (1, [0.0, 8.0, 6.0, 0.0])];
        let twelve: &[super::written::Term] =
            &[(0, [0.0, 5.0, 0.0, 0.0]), (1, [0.0, 0.0, 0.0, 7.0])];
        assert_eq!(neighbourhood.targets_of(0), vec![(8, zero), (12, twelve)]);
        assert_eq!(neighbourhood.targets_of(1).len(), 1);
        assert_eq!(neighbourhood.targets_of(1)[0].0, 0);
        for (j, kept) in target_neighbours(&neighbourhood, &layout)
            .iter()
            .enumerate()
        {
            assert_eq!(kept, &csr(&layout, j), "{j}");
        }
    }
}
