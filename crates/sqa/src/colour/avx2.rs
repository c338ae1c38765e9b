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
/// their neighbours' fields (`f + c J`, unfused, as the generic body).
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
                sweeps::<true>(run, state, rng, &blocks);
            } else {
                sweeps::<false>(run, state, rng, &blocks);
            }
        }
    }

    /// A block: its replica's offsets (itself, previous, next) and its first position.
    type BlockAt = ((usize, usize, usize), usize);

    #[target_feature(enable = "avx2,fma")]
    unsafe fn sweeps<const QUANTUM: bool>(
        run: ClassRun<'_, f64>,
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
                        unsafe { attempt::<QUANTUM>(run, (spins, field), block, &lanes, w) };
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
        run: ClassRun<'_, f64>,
        (spins, field): (*mut f64, *mut f64),
        ((base, prev, next), start): BlockAt,
        step: &StepLanes,
        words: &[__m256i; 2],
    ) {
        let layout = run.layout;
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
        while flip != 0 {
            let i = flip.trailing_zeros() as usize;
            flip &= flip - 1;
            let j = start + i;
            let change = -2.0 * old[i];
            // SAFETY: `j < n` and the CSR arrays were checked, so every neighbour's field is in
            // the replica's rows.
            unsafe {
                let (from, to) = (
                    *layout.start.get_unchecked(j),
                    *layout.start.get_unchecked(j + 1),
                );
                for e in from..to {
                    let f = field.add(base + *layout.neighbour.get_unchecked(e) as usize);
                    *f += change * *layout.coupling.get_unchecked(e);
                }
            }
        }
    }
}
