//! The kernel's random stream: Xoshiro256++ with its state in plain words, so that the lane
//! kernel can hold the states of several reads side by side.
//!
//! Streams are created from `rand_xoshiro::Xoshiro256PlusPlus` generators (seeded and jumped
//! there) and continue them exactly: the tests compare the outputs word for word.

use rand_xoshiro::Xoshiro256PlusPlus;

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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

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
