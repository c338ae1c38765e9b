//! The colour kernel's AVX2 parts: the lanes' Xoshiro256++ step in AVX2 registers (for the
//! generic body's AVX2 build, which `f32` reads take), and [`written`], the whole anneal of an
//! `f64` read written out by hand. The compiler's code for the portable step (in
//! [`super::Portable`]) moves every lane to a general register for its two 64-bit rotations,
//! which AVX2 lacks; here each rotation is a shift pair in vector registers. Integer arithmetic
//! only: the words are those of the portable step, bit for bit (a test compares them).

#![allow(unsafe_code)]

use std::arch::x86_64::*;

use super::{LANES, LaneDraws};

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
/// operation for operation where the result depends on it (bit-identical; the colour tests
/// compare every kernel with the baseline one), with what the lane kernel of
/// `lanes/avx2.rs` does: the lanes' decision words drawn ahead of the blocks (two Xoshiro chains
/// in registers), the decision a vector mask (its `exp` of degree 4 with a wider band), the
/// block's spins written with one store, and only the flipped lanes visited, in lane order, for
/// their neighbours' fields (`f + c J`, unfused, as the generic body). A flipped spin's
/// neighbours that fill an aligned run of four positions (a Chimera cell's opposite shore: the
/// BFS colouring keeps a shore's four spins side by side) take one vector update
/// ([`Neighbourhood`]); every field still receives the flips' changes in lane order, one
/// `f + c J` each, so the fields are the generic body's bit for bit.
pub(crate) mod written {
    use super::*;
    use crate::colour::{ClassRun, LANES, LaneStreams};
    use crate::kernel::{Replicas, ring};
    use crate::lanes::avx2::{StepLanes, Xoshiro4};

    /// Blocks whose words are drawn ahead at a time.
    const CHUNK: usize = 32;

    /// Runs the whole schedule on one read.
    ///
    /// # Panics
    ///
    /// If the state or the layout's CSR arrays are inconsistent (they index without bounds
    /// checks there), or the CPU lacks AVX2 and FMA.
    pub(crate) fn anneal(run: ClassRun<'_, f64>, state: &mut Replicas<f64>, rng: &mut LaneStreams) {
        let layout = run.layout;
        let n = layout.n;
        assert!(crate::lanes::avx2());
        assert!(state.spins.len() == state.replicas * n && state.field.len() == state.spins.len());
        layout.assert_consistent();
        assert!(
            run.classes.iter().all(|&(from, to)| {
                from <= to && to <= n && from % LANES == 0 && to % LANES == 0
            })
        );
        if n == 0 {
            return;
        }
        let neighbourhood = Neighbourhood::of(layout);
        // Every block of a sweep: the replica's offsets and the block's first position.
        let mut blocks = Vec::new();
        for l in 0..state.replicas {
            let rows = ring(l, state.replicas, n);
            for &(from, to) in run.classes {
                blocks.extend((from..to).step_by(LANES).map(|start| (rows, start)));
            }
        }
        // SAFETY: AVX2 and FMA were found; the state and the CSR arrays were checked.
        unsafe {
            if state.replicas > 1 {
                sweeps::<true>(run, &neighbourhood, state, rng, &blocks);
            } else {
                sweeps::<false>(run, &neighbourhood, state, rng, &blocks);
            }
        }
    }

    /// A block: its replica's offsets (itself, previous, next) and its first position.
    type BlockAt = ((usize, usize, usize), usize);

    /// Every position's neighbours for the flips' field updates, split into aligned runs of
    /// four positions that are all neighbours (`quad`: the run's first position and its four
    /// couplings) and the rest (`single`: position and coupling), each list in CSR order.
    /// Position `j`'s are `quads[quad_start[j]..quad_start[j + 1]]` and
    /// `singles[single_start[j]..single_start[j + 1]]`. A flip adds to each neighbour's field
    /// once, whichever list holds it, so the split changes no sum (the layout has no
    /// duplicate neighbours: `Ising::new` refuses duplicate pairs).
    pub(crate) struct Neighbourhood {
        quad_start: Vec<usize>,
        quads: Vec<(usize, [f64; 4])>,
        single_start: Vec<usize>,
        singles: Vec<(usize, f64)>,
    }

    impl Neighbourhood {
        pub(crate) fn of(layout: &crate::kernel::Layout<f64>) -> Self {
            let n = layout.n;
            let mut quad_start = Vec::with_capacity(n + 1);
            let mut single_start = Vec::with_capacity(n + 1);
            let (mut quads, mut singles) = (Vec::new(), Vec::new());
            quad_start.push(0);
            single_start.push(0);
            let mut run: Vec<(usize, f64)> = Vec::new();
            for j in 0..n {
                let (from, to) = (layout.start[j], layout.start[j + 1]);
                let list = || {
                    layout.neighbour[from..to]
                        .iter()
                        .zip(&layout.coupling[from..to])
                        .map(|(&k, &c)| (k as usize, c))
                };
                let mut in_quads = vec![false; to - from];
                for (e, (k, _)) in list().enumerate() {
                    let first = k - k % 4;
                    if k % 4 != 0 || in_quads[e] {
                        continue;
                    }
                    run.clear();
                    run.extend(list().filter(|&(m, _)| (first..first + 4).contains(&m)));
                    if run.len() == 4 {
                        let mut couplings = [0.0; 4];
                        for &(m, c) in &run {
                            couplings[m - first] = c;
                        }
                        quads.push((first, couplings));
                        for (flag, (m, _)) in in_quads.iter_mut().zip(list()) {
                            *flag |= (first..first + 4).contains(&m);
                        }
                    }
                }
                singles.extend(
                    list()
                        .zip(&in_quads)
                        .filter(|&(_, &q)| !q)
                        .map(|(pair, _)| pair),
                );
                quad_start.push(quads.len());
                single_start.push(singles.len());
            }
            Neighbourhood {
                quad_start,
                quads,
                single_start,
                singles,
            }
        }

        #[cfg(test)]
        pub(crate) fn quads_of(&self, j: usize) -> &[(usize, [f64; 4])] {
            &self.quads[self.quad_start[j]..self.quad_start[j + 1]]
        }

        #[cfg(test)]
        pub(crate) fn singles_of(&self, j: usize) -> &[(usize, f64)] {
            &self.singles[self.single_start[j]..self.single_start[j + 1]]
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

    /// The eight spins of one block attempted at once, then the flipped ones' neighbours.
    ///
    /// # Safety
    ///
    /// AVX2 and FMA; the block inside the state's rows, the CSR arrays consistent.
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn attempt<const QUANTUM: bool>(
        neighbourhood: &Neighbourhood,
        (spins, field): (*mut f64, *mut f64),
        ((base, prev, next), start): BlockAt,
        step: &StepLanes,
        words: &[__m256i; 2],
    ) {
        let mut flip = 0u32;
        let mut old = [0f64; LANES];
        let sign = _mm256_set1_pd(-0.0);
        for (g, &bits) in words.iter().enumerate() {
            // SAFETY: positions `start + 4 g..start + 4 g + 4` of three replicas, inside the
            // state (the caller's contract); `old` holds eight values.
            unsafe {
                let at = start + 4 * g;
                let s = _mm256_loadu_pd(spins.add(base + at));
                let f = _mm256_loadu_pd(field.add(base + at));
                let (_, delta) = step.energy_change::<QUANTUM>(s, f, || {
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
                _mm256_storeu_pd(old[4 * g..].as_mut_ptr(), s);
                flip |= (_mm256_movemask_pd(accept) as u32) << (4 * g);
            }
        }
        if flip == 0 {
            return;
        }
        // Local pointers: the stores below cannot make the compiler reload them.
        let Neighbourhood {
            quad_start,
            quads,
            single_start,
            singles,
        } = neighbourhood;
        let (quad_start, quads) = (quad_start.as_ptr(), quads.as_ptr());
        let (single_start, singles) = (single_start.as_ptr(), singles.as_ptr());
        let field = field.wrapping_add(base);
        while flip != 0 {
            let i = flip.trailing_zeros() as usize;
            flip &= flip - 1;
            let j = start + i;
            let change = -2.0 * old[i];
            // SAFETY: `j < n`, and `Neighbourhood::of` built both lists from the layout
            // `anneal` checked, so every neighbour's field (four for a quad) is in the
            // replica's rows.
            unsafe {
                let changes = _mm256_set1_pd(change);
                for q in *quad_start.add(j)..*quad_start.add(j + 1) {
                    let (first, couplings) = &*quads.add(q);
                    let f = field.add(*first);
                    let terms = _mm256_mul_pd(changes, _mm256_loadu_pd(couplings.as_ptr()));
                    _mm256_storeu_pd(f, _mm256_add_pd(_mm256_loadu_pd(f), terms));
                }
                for e in *single_start.add(j)..*single_start.add(j + 1) {
                    let (k, coupling) = *singles.add(e);
                    *field.add(k) += change * coupling;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use ising_model::Ising;
    use ising_model::topology::Chimera;

    use super::written::Neighbourhood;
    use crate::colour::Colouring;
    use crate::kernel::Layout;

    /// Every position's neighbours from both lists, as `(neighbour, coupling bits)` sorted.
    fn split_neighbours(n: &Neighbourhood, j: usize) -> Vec<(usize, u64)> {
        let mut all: Vec<(usize, u64)> = n
            .quads_of(j)
            .iter()
            .flat_map(|&(first, c)| (0..4).map(move |i| (first + i, c[i].to_bits())))
            .chain(n.singles_of(j).iter().map(|&(k, c)| (k, c.to_bits())))
            .collect();
        all.sort_unstable();
        all
    }

    #[test]
    fn a_chimera_cells_opposite_shore_is_one_quad_and_every_neighbour_is_kept_once() {
        let graph = Chimera::new(3, 3, 4).unwrap().graph();
        let couplings: Vec<_> = graph
            .edges()
            .iter()
            .enumerate()
            .map(|(k, &(a, b))| (a, b, (k as f64 * 0.37).sin()))
            .collect();
        let ising = Ising::new(vec![0.1; 72], couplings).unwrap();
        let colouring = Colouring::of(&ising);
        let layout = Layout::relabelled(&ising, &colouring);
        let neighbourhood = Neighbourhood::of(&layout);
        assert_eq!(layout.n, 80, "two classes of 36 spins, each padded to 40");
        for j in 0..layout.n {
            let mut csr: Vec<(usize, u64)> = layout
                .neighbours_in_f64(j)
                .map(|(k, c)| (k, c.to_bits()))
                .collect();
            csr.sort_unstable();
            assert_eq!(split_neighbours(&neighbourhood, j), csr, "position {j}");
            // Every qubit couples to the four of its cell's other shore, side by side in the
            // other class: one aligned quad; the couplers to other cells stay single.
            let quads = neighbourhood.quads_of(j);
            if colouring.spin_at[j].is_none() {
                assert!(quads.is_empty() && csr.is_empty(), "ghost {j}");
                continue;
            }
            assert_eq!(quads.len(), 1, "position {j}");
            assert_eq!(quads[0].0 % 4, 0);
            assert!(neighbourhood.singles_of(j).len() <= 2);
        }
    }

    #[test]
    fn an_irregular_graph_keeps_every_neighbour_once() {
        // Spin 0 couples to 4..8 (a quad) and 9; spin 1 to 4, 5, 6 (no quad: 7 missing).
        let ising = Ising::new(
            vec![0.0; 10],
            [
                (0, 4, 1.0),
                (0, 5, 2.0),
                (0, 6, 3.0),
                (0, 7, 4.0),
                (0, 9, 5.0),
                (1, 4, 6.0),
                (1, 5, 7.0),
                (1, 6, 8.0),
            ],
        )
        .unwrap();
        let layout = Layout::<f64>::new(&ising);
        let neighbourhood = Neighbourhood::of(&layout);
        assert_eq!(neighbourhood.quads_of(0), &[(4, [1.0, 2.0, 3.0, 4.0])]);
        assert_eq!(neighbourhood.singles_of(0), &[(9, 5.0)]);
        assert!(neighbourhood.quads_of(1).is_empty());
        assert_eq!(neighbourhood.singles_of(1), &[(4, 6.0), (5, 7.0), (6, 8.0)]);
        for j in 0..10 {
            let mut csr: Vec<_> = layout
                .neighbours_in_f64(j)
                .map(|(k, c)| (k, c.to_bits()))
                .collect();
            csr.sort_unstable();
            assert_eq!(split_neighbours(&neighbourhood, j), csr);
        }
    }
}
