//! The lanes' Xoshiro256++ step in AVX2 registers. The compiler's code for the portable step
//! (in [`super::Portable`]) moves every lane to a general register for its two 64-bit
//! rotations, which AVX2 lacks; here each rotation is a shift pair in vector registers. Integer
//! arithmetic only: the words are those of the portable step, bit for bit (a test compares
//! them).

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
