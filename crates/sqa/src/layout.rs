//! A problem as the kernels read it ([`Layout`]: biases and CSR adjacency in the kernel's
//! precision), a read's state ([`Replicas`]: its replica stack and cached local fields), and
//! the index helpers every kernel shares.

use ising_model::Ising;

use crate::error::SqaError;
use crate::lane::{Line, WIDE};
use crate::real::Real;
use crate::stream::Stream;

/// A problem laid out once per anneal call for the kernel: biases and CSR adjacency, the
/// couplings in the kernel's precision `R`.
pub(crate) struct Layout<R> {
    pub(crate) n: usize,
    h: Vec<f64>,
    pub(crate) start: Vec<usize>,
    pub(crate) neighbour: Vec<u32>,
    pub(crate) coupling: Vec<R>,
}

impl<R: Real> Layout<R> {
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
                coupling.push(R::from_f64(value));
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

    /// Checks what the vector kernels rely on to index without bounds checks: `n + 1` row
    /// starts, non-decreasing and inside the neighbour arrays, as many couplings as
    /// neighbours, every neighbour below `n`.
    ///
    /// # Panics
    ///
    /// If any of it fails (a bug in the layout's construction, never a user's input).
    pub(crate) fn assert_consistent(&self) {
        let (n, edges) = (self.n, self.neighbour.len());
        assert!(self.start.len() == n + 1 && self.coupling.len() == edges);
        assert!(self.start.windows(2).all(|w| w[0] <= w[1]) && self.start[n] <= edges);
        assert!(self.neighbour.iter().all(|&k| (k as usize) < n));
    }

    /// The layout of `ising` relabelled (spin `spin_at[p]` at position `p`, `None` a ghost
    /// without bias or coupling; spin `j` at `position[j]`), neighbours in the problem's CSR
    /// order: a colouring's padded layout.
    pub(crate) fn relabelled(ising: &Ising, spin_at: &[Option<usize>], position: &[usize]) -> Self {
        let n = spin_at.len();
        let mut start = Vec::with_capacity(n + 1);
        let mut neighbour = Vec::new();
        let mut coupling = Vec::new();
        let mut h = Vec::with_capacity(n);
        start.push(0);
        for spin in spin_at {
            if let &Some(i) = spin {
                for (j, value) in ising.neighbours(i) {
                    let p = position[j];
                    neighbour.push(u32::try_from(p).unwrap_or(u32::MAX));
                    coupling.push(R::from_f64(value));
                }
            }
            h.push(spin.map_or(0.0, |i| ising.h()[i]));
            start.push(neighbour.len());
        }
        Layout {
            n,
            h,
            start,
            neighbour,
            coupling,
        }
    }

    /// An error naming the first bias or coupling of `ising` that overflows `R` (only `f32`
    /// can: the problem's values are finite `f64`).
    pub(crate) fn check_range(ising: &Ising) -> Result<(), SqaError> {
        let fits = |x: f64| R::from_f64(x).to_f64().is_finite();
        let name = std::any::type_name::<R>();
        let advice = "choose precision = \"f64\" or rescale the problem";
        if let Some((i, h)) = ising.h().iter().enumerate().find(|(_, h)| !fits(**h)) {
            return Err(SqaError::Precision(format!(
                "h[{i}] = {h:e} overflows {name}; {advice}"
            )));
        }
        for i in 0..ising.num_spins() {
            if let Some((j, value)) = ising.neighbours(i).find(|&(j, v)| j > i && !fits(v)) {
                return Err(SqaError::Precision(format!(
                    "J[{i}, {j}] = {value:e} overflows {name}; {advice}"
                )));
            }
        }
        Ok(())
    }

    #[cfg(test)]
    pub(crate) fn num_spins(&self) -> usize {
        self.n
    }

    /// The local field `h_j + sum_k J_jk s_k` of spin `j` summed in `f64` (with the couplings
    /// as the kernel holds them), from `spin(k)`.
    #[inline(always)]
    pub(crate) fn field_in_f64(&self, j: usize, spin: impl Fn(usize) -> f64) -> f64 {
        let mut f = self.h[j];
        for (k, coupling) in self.neighbours_in_f64(j) {
            f += coupling * spin(k);
        }
        f
    }

    /// `h_j` in `f64`.
    #[inline(always)]
    pub(crate) fn bias(&self, j: usize) -> f64 {
        self.h[j]
    }

    /// Spin `j`'s neighbours and couplings (widened to `f64`), in CSR order.
    #[inline(always)]
    pub(crate) fn neighbours_in_f64(&self, j: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (from, to) = (self.start[j], self.start[j + 1]);
        self.neighbour[from..to]
            .iter()
            .zip(&self.coupling[from..to])
            .map(|(&k, &c)| (k as usize, c.to_f64()))
    }
}

/// The replica stack of one read and its cached local fields.
pub(crate) struct Replicas<R> {
    pub(crate) replicas: usize,
    pub(crate) spins: Vec<R>,
    pub(crate) field: Vec<R>,
}

impl<R: Real> Replicas<R> {
    pub(crate) fn new(replicas: usize, n: usize) -> Self {
        Replicas {
            replicas,
            spins: vec![R::from_f64(1.0); replicas * n],
            field: vec![R::ZERO; replicas * n],
        }
    }

    /// Sets every spin from the read's generator: one bit per spin.
    pub(crate) fn randomise(&mut self, layout: &Layout<R>, rng: &mut Stream) {
        random_spins(&mut self.spins, rng, R::from_f64(1.0), R::from_f64(-1.0));
        self.refresh_fields(layout);
    }

    /// Sets the stack from `stack` (`replicas x n` spins in {-1, +1}).
    pub(crate) fn set(&mut self, layout: &Layout<R>, stack: &[i8]) {
        for (s, &v) in self.spins.iter_mut().zip(stack) {
            *s = R::from_f64(f64::from(v));
        }
        self.refresh_fields(layout);
    }

    /// Recomputes every cached field, summed in `f64` and then rounded to `R`.
    pub(crate) fn refresh_fields(&mut self, layout: &Layout<R>) {
        let n = layout.n;
        for l in 0..self.replicas {
            let spins = &self.spins[l * n..(l + 1) * n];
            for j in 0..n {
                let f = layout.field_in_f64(j, |k| spins[k].to_f64());
                self.field[l * n + j] = R::from_f64(f);
            }
        }
    }

    /// Writes the stack as `i8` spins.
    pub(crate) fn write(&self, out: &mut [i8]) {
        for (o, &s) in out.iter_mut().zip(&self.spins) {
            *o = if s > R::ZERO { 1 } else { -1 };
        }
    }
}

/// Random spins (`up` or `down`) from `rng`: one word per 64 spins, bit `b` for spin `b`; every
/// sweep order draws a read's initial stack this way, so all start from the same state.
pub(crate) fn random_spins<T: Copy>(spins: &mut [T], rng: &mut Stream, up: T, down: T) {
    for chunk in spins.chunks_mut(64) {
        let bits = rng.next_u64();
        for (b, s) in chunk.iter_mut().enumerate() {
            *s = if (bits >> b) & 1 == 1 { up } else { down };
        }
    }
}

/// Whether the cached fields are recomputed before step `t` (never in `f64`).
#[inline(always)]
pub(crate) fn refresh_before<R: Real>(t: usize) -> bool {
    t > 0 && t.is_multiple_of(R::REFRESH_EVERY)
}

/// Offsets of replica `l` and of its two imaginary-time neighbours (periodic).
#[inline(always)]
pub(crate) fn ring(l: usize, replicas: usize, n: usize) -> (usize, usize, usize) {
    let prev = if l == 0 { replicas - 1 } else { l - 1 };
    let next = if l + 1 == replicas { 0 } else { l + 1 };
    (l * n, prev * n, next * n)
}

/// The spin and replica of a random-site attempt from its word (stream contract 2, see
/// [`crate::STREAM_CONTRACT`]): the high 32 bits `h` scaled by `n` give the site as the high
/// word of `h n` and, from its low word scaled by `replicas`, the replica. Together that is
/// `h n N_r / 2^32` split into `site N_r + replica`: a uniform choice among the `n N_r` pairs
/// (multiply-high, bias below `n N_r / 2^32`). With one replica it is always 0.
#[inline(always)]
pub(crate) fn random_site(word: u64, n: usize, replicas: usize) -> (usize, usize) {
    let scaled = (word >> 32) * n as u64;
    let replica = ((scaled & 0xffff_ffff) * replicas as u64) >> 32;
    ((scaled >> 32) as usize, replica as usize)
}

/// The decision bits of a random-site attempt's word (stream contract 2): its low 32 bits on
/// top, so that the decision's uniform (`metropolis::uniform`, the top 52 bits) is
/// `(word mod 2^32) 2^-32` exactly, and the `f32` test's 23-bit one its top 23 bits.
#[inline(always)]
pub(crate) fn decision_bits(word: u64) -> u64 {
    word << 32
}

/// Recomputes the cached fields of `replicas x n` rows of up to [`WIDE`] lanes as the scalar
/// kernel does: the same `f64` sums in CSR order, every lane at once, then rounded to `R`.
pub(crate) fn refresh_lane_fields<R: Real, T: AsRef<[R]> + AsMut<[R]>>(
    layout: &Layout<R>,
    spins: &[Line<T>],
    field: &mut [Line<T>],
) {
    let n = layout.n;
    for (replica_spins, replica_field) in spins.chunks(n.max(1)).zip(field.chunks_mut(n.max(1))) {
        for (j, row) in replica_field.iter_mut().enumerate() {
            let mut sum = [layout.bias(j); WIDE];
            for (k, coupling) in layout.neighbours_in_f64(j) {
                for (s, &spin) in sum.iter_mut().zip(replica_spins[k].0.as_ref()) {
                    *s += coupling * spin.to_f64();
                }
            }
            for (f, &s) in row.0.as_mut().iter_mut().zip(&sum) {
                *f = R::from_f64(s);
            }
        }
    }
}
