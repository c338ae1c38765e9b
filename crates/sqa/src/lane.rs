//! Lane helpers every lane kernel shares: the block widths, the cache-line row of `L` lanes,
//! and the Metropolis decision of `L` lanes at once (exactly the scalar kernel's `accepts`).

use crate::metropolis::uniform;
use crate::real::Real;

/// Reads per wide block (both precisions): one 512-bit register in `f32`, two in `f64`.
pub(crate) const WIDE: usize = 16;

/// Reads per narrow block, for the last few reads of a thread in `f64` (where it costs about
/// 0.6 of a wide block; in `f32` as much as a wide one, so `f32` has none, see
/// [`Real::NARROW_BLOCKS`]).
pub(crate) const NARROW: usize = 8;

/// One row of a block: spin `j` of one replica (or its field) in every read, on 64-byte
/// boundaries (one cache line per row of 16 `f32` or 8 `f64`).
#[repr(C, align(64))]
#[derive(Clone, Copy)]
pub(crate) struct Line<T>(pub(crate) T);

impl<T> std::ops::Deref for Line<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.0
    }
}

impl<T> std::ops::DerefMut for Line<T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.0
    }
}

/// The Metropolis decisions of `L` lanes from their energy changes and draws: downhill and
/// flat moves always, uphill ones by the fast two-sided test, libm in its band (exactly the
/// scalar kernel's `accepts`).
#[inline(always)]
pub(crate) fn decide<R: Real, const L: usize, const FMA: bool>(
    delta: &[R; L],
    bits: &[u64; L],
    beta: R,
) -> [bool; L] {
    let mut flip = [false; L];
    let mut unsure_anywhere = false;
    for i in 0..L {
        let uphill = delta[i] > R::ZERO;
        let (below, unsure) = R::sure_decision::<FMA>(bits[i], beta * delta[i]);
        flip[i] = !uphill | below;
        unsure_anywhere |= uphill & unsure;
    }
    if unsure_anywhere {
        decide_with_libm(delta, bits, beta, &mut flip);
    }
    flip
}

/// The rare lanes whose draw fell in the fast test's band: libm decides, on the 52-bit uniform.
#[cold]
fn decide_with_libm<R: Real, const L: usize>(
    delta: &[R; L],
    bits: &[u64; L],
    beta: R,
    flip: &mut [bool; L],
) {
    for i in 0..L {
        if delta[i] > R::ZERO {
            flip[i] = uniform(bits[i]) < (-(beta * delta[i]).to_f64()).exp();
        }
    }
}
