//! The kernel's random stream: Xoshiro256++ with its state in plain words, so that the lane
//! kernel can hold the states of several reads side by side.
//!
//! Streams are created from `rand_xoshiro::Xoshiro256PlusPlus` generators (seeded there, jumped
//! there or by [`jumped`]'s table) and continue them exactly: the tests compare the outputs word
//! for word.

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The version of the annealer's stream contract: how a call's samples follow from its seed.
/// Under one version the same problem, parameters and seed give the same samples bit for bit
/// on every kernel (scalar, baseline, AVX2, AVX-512) and thread count; a new version changes
/// the samples (never their distribution), so results made under two versions are different
/// numbers. The studies record it beside each result folder's config and refuse to add runs
/// of one version to a folder of another.
///
/// **Version 2** (since 2026-12-24):
/// * Read `i` of a call seeded `s` owns the Xoshiro256++ stream of `seed_from_u64(s)` jumped
///   `i` times (2^128 words apart).
/// * A random initial state takes one word per 64 spins of the read's replica stack (bit `b`
///   of word `w`: spin `64 w + b` up).
/// * Sequential sweeps: one word per attempt, its top 52 bits the uniform `u` of the decision
///   `u < exp(-beta dE)` (downhill moves draw their word too).
/// * Random sites: one word per attempt. Its high 32 bits `h` choose the spin and the replica
///   (`h n = site 2^32 + r`, replica `= r N_r / 2^32`, both multiply-high: a uniform choice
///   among the `n N_r` pairs, bias below `n N_r / 2^32`); its low 32 bits are the uniform
///   (`u = (word mod 2^32) 2^-32`). Acceptance probabilities are thus resolved to `2^-32`: a
///   move of probability `p` is accepted with probability `ceil(p 2^32) 2^-32`.
/// * Colour classes: after the initial state, the read's stream gives one word per lane, and
///   lane `k` runs the stream of `seed_from_u64` of the `k`-th word; every attempt of a lane
///   takes one word of its stream, its top 52 bits the uniform.
/// * Every decision is libm's `u < exp(-x)` in `f64`, whatever the precision of `x`.
///
/// Version 1 (before 2026-12-24; results written then carry no version): random sites took
/// two words per attempt, the first's high and low halves for the site and the replica, the
/// second's top 52 bits for the uniform; everything else as in version 2.
pub const STREAM_CONTRACT: u32 = 2;

/// A Xoshiro256++ state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Stream {
    pub(crate) s: [u64; 4],
}

impl Stream {
    /// Continues `generator` from its current state.
    pub(crate) fn continuing(generator: &Xoshiro256PlusPlus) -> Self {
        let bytes = generator.state();
        let mut s = [0u64; 4];
        for (word, chunk) in s.iter_mut().zip(bytes.chunks_exact(8)) {
            let mut le = [0u8; 8];
            le.copy_from_slice(chunk);
            *word = u64::from_le_bytes(le);
        }
        Stream { s }
    }

    /// The next 64 random bits (the `++` scrambler of Blackman and Vigna).
    #[inline(always)]
    pub(crate) fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }
}

/// One Xoshiro256++ step of `L` streams held side by side (`rng[word][lane]`, as the lane
/// kernels keep them): every lane's next word, every state advanced. The same arithmetic as
/// [`Stream::next_u64`], lane by lane, in a loop the compiler vectorises.
#[inline(always)]
pub(crate) fn next_in_lanes<const L: usize>(rng: &mut [[u64; L]; 4]) -> [u64; L] {
    let mut bits = [0u64; L];
    let [s0, s1, s2, s3] = rng;
    for i in 0..L {
        let (a, b, c, d) = (s0[i], s1[i], s2[i], s3[i]);
        bits[i] = a.wrapping_add(d).rotate_left(23).wrapping_add(a);
        let t = b << 17;
        let c2 = c ^ a;
        let d2 = d ^ b;
        s1[i] = b ^ c2;
        s0[i] = a ^ d2;
        s2[i] = c2 ^ t;
        s3[i] = d2.rotate_left(45);
    }
    bits
}

/// Xoshiro256's jump (2^128 steps ahead, `rand_xoshiro`'s `jump`) as the linear map over GF(2)
/// that it is, tabulated four state bits at a time: entry `[p][v]` is the jumped image of the
/// state whose only set bits are `v` placed at bits `4p..4p + 4`. A jump is then 64 lookups and
/// XORs of independent loads instead of 256 dependent generator steps (about ten times fewer
/// instructions), with the same result bit for bit. 32 KiB, built once per process.
struct JumpTable {
    entries: Box<[[[u64; 4]; 16]; 64]>,
}

impl JumpTable {
    /// The process's table (built on first use from `rand_xoshiro`'s own jump of the 256 unit
    /// states, so that it is that jump by construction).
    fn get() -> &'static JumpTable {
        static TABLE: std::sync::OnceLock<JumpTable> = std::sync::OnceLock::new();
        TABLE.get_or_init(JumpTable::build)
    }

    fn build() -> JumpTable {
        let mut entries = Box::new([[[0u64; 4]; 16]; 64]);
        for (p, nibble) in entries.iter_mut().enumerate() {
            for bit in 0..4 {
                let image = unit_image(4 * p + bit);
                // Every value with `bit` as its highest set bit: the image of the lower bits
                // (already filled in) plus this bit's.
                for low in 0..1usize << bit {
                    let v = low | 1 << bit;
                    for w in 0..4 {
                        nibble[v][w] = nibble[low][w] ^ image[w];
                    }
                }
            }
        }
        JumpTable { entries }
    }

    /// The state `s` jumped.
    #[inline]
    fn jump(&self, s: [u64; 4]) -> [u64; 4] {
        let mut out = [0u64; 4];
        for (word, nibbles) in s.into_iter().zip(self.entries.chunks_exact(16)) {
            for (q, nibble) in nibbles.iter().enumerate() {
                let image = &nibble[((word >> (4 * q)) & 15) as usize];
                for (o, i) in out.iter_mut().zip(image) {
                    *o ^= i;
                }
            }
        }
        out
    }
}

/// The jumped image of the state whose only set bit is `bit` (word `bit / 64`, bit `bit % 64`).
fn unit_image(bit: usize) -> [u64; 4] {
    let mut words = [0u64; 4];
    words[bit / 64] = 1 << (bit % 64);
    let mut generator = Xoshiro256PlusPlus::from_seed(bytes_of(words));
    generator.jump();
    Stream::continuing(&generator).s
}

/// A state's words as `rand_xoshiro`'s seed bytes (little endian, word after word).
fn bytes_of(words: [u64; 4]) -> [u8; 32] {
    let mut bytes = [0u8; 32];
    for (chunk, word) in bytes.chunks_exact_mut(8).zip(words) {
        chunk.copy_from_slice(&word.to_le_bytes());
    }
    bytes
}

/// `generator` jumped 2^128 steps ahead, as `rand_xoshiro`'s `jump` does it (bit for bit: the
/// tests compare them), through the jump table. The annealer gives each read the stream of the
/// one before it jumped, so a call of 16 reads makes 15 jumps; through the table they cost
/// about a seventh of the loop of `jump`'s 256 steps.
pub(crate) fn jumped(generator: &Xoshiro256PlusPlus) -> Xoshiro256PlusPlus {
    let s = JumpTable::get().jump(Stream::continuing(generator).s);
    // A jump is invertible and a generator's state never zero, so the seed is never the zero
    // seed that `from_seed` would replace.
    Xoshiro256PlusPlus::from_seed(bytes_of(s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        #[test]
        fn the_jump_table_jumps_as_rand_xoshiro(words in any::<[u64; 4]>(), jumps in 1usize..4) {
            prop_assume!(words != [0; 4]);
            let mut reference = Xoshiro256PlusPlus::from_seed(bytes_of(words));
            let mut ours = reference.clone();
            for _ in 0..jumps {
                reference.jump();
                ours = jumped(&ours);
                prop_assert_eq!(&ours, &reference);
            }
            // And the streams go on alike.
            for _ in 0..8 {
                prop_assert_eq!(ours.next_u64(), reference.next_u64());
            }
        }
    }

    #[test]
    fn the_jump_table_jumps_seeded_generators_as_rand_xoshiro() {
        for seed in [0u64, 1, 2022, u64::MAX] {
            let mut reference = Xoshiro256PlusPlus::seed_from_u64(seed);
            let mut ours = reference.clone();
            for _ in 0..15 {
                reference.jump();
                ours = jumped(&ours);
                assert_eq!(ours, reference, "seed {seed}");
            }
        }
    }

    #[test]
    fn continues_rand_xoshiro_word_for_word() {
        for seed in [0u64, 1, 42, u64::MAX] {
            let mut reference = Xoshiro256PlusPlus::seed_from_u64(seed);
            reference.jump();
            let _ = reference.next_u64();
            let mut ours = Stream::continuing(&reference);
            for _ in 0..1000 {
                assert_eq!(ours.next_u64(), reference.next_u64());
            }
        }
    }
}
