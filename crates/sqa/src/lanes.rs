//! The lane kernel: `LANES` reads annealed in lockstep, one read per vector lane.
//!
//! Every lane runs exactly the scalar kernel's algorithm on its own read (same sweep order,
//! same arithmetic in the same order, the same random draws: one word per attempt), so a
//! read's result does not depend on whether it ran in
//! a lane or alone; a test compares them bit for bit. What changes is that nothing depends on
//! a data-dependent branch: the accept decision becomes a mask, a rejected move adds zero to
//! the neighbours' fields, and the compiler vectorises the loops over lanes. Only sequential
//! sweeps run here; random-site sweeps visit different sites in different reads.

use crate::kernel::{Layout, Replicas, ring};
use crate::metropolis::{clamped_probability, sure_decision, uniform};
use crate::params::Step;
use crate::stream::Stream;

/// Reads per block.
pub(crate) const LANES: usize = 8;

type Lanes = [f64; LANES];

/// The replica stacks, cached fields and generator states of `LANES` reads, lane-interleaved.
pub(crate) struct LaneBlock {
    replicas: usize,
    spins: Vec<Lanes>,
    field: Vec<Lanes>,
    rng: [[u64; LANES]; 4],
}

impl LaneBlock {
    pub(crate) fn new(replicas: usize, n: usize) -> Self {
        LaneBlock {
            replicas,
            spins: vec![[0.0; LANES]; replicas * n],
            field: vec![[0.0; LANES]; replicas * n],
            rng: [[0; LANES]; 4],
        }
    }

    /// Loads lane `lane` from a scalar read state and its stream.
    pub(crate) fn load(&mut self, lane: usize, read: &Replicas, stream: &Stream) {
        for (row, &s) in self.spins.iter_mut().zip(&read.spins) {
            row[lane] = s;
        }
        for (row, &f) in self.field.iter_mut().zip(&read.field) {
            row[lane] = f;
        }
        for (word, &s) in self.rng.iter_mut().zip(&stream.s) {
            word[lane] = s;
        }
    }

    /// Writes lane `lane`'s replica stack as `i8` spins.
    pub(crate) fn write(&self, lane: usize, out: &mut [i8]) {
        for (o, row) in out.iter_mut().zip(&self.spins) {
            *o = if row[lane] > 0.0 { 1 } else { -1 };
        }
    }

    /// One Metropolis attempt on spin `j` of the replica at `offsets`, in every lane.
    #[inline(always)]
    fn attempt<const QUANTUM: bool, const FMA: bool>(
        &mut self,
        layout: &Layout,
        (base, prev, next): (usize, usize, usize),
        j: usize,
        step: &Step,
        inv_replicas: f64,
    ) {
        let idx = base + j;
        let (s, f) = (self.spins[idx], self.field[idx]);
        let mut delta = [0.0; LANES];
        if QUANTUM {
            let (sp, sn) = (self.spins[prev + j], self.spins[next + j]);
            for i in 0..LANES {
                let neighbours = sp[i] + sn[i];
                delta[i] = -2.0 * s[i] * (f[i] * inv_replicas - step.w_plus * neighbours);
            }
        } else {
            for i in 0..LANES {
                delta[i] = -2.0 * s[i] * f[i];
            }
        }
        // Xoshiro256++ in every lane, one draw per attempt as in the scalar kernel (no blends).
        let mut bits = [0u64; LANES];
        let mut flip = [0.0; LANES];
        let mut unsure_anywhere = false;
        let [s0, s1, s2, s3] = &mut self.rng;
        for i in 0..LANES {
            let uphill = delta[i] > 0.0;
            let (a, b, c, d) = (s0[i], s1[i], s2[i], s3[i]);
            bits[i] = a.wrapping_add(d).rotate_left(23).wrapping_add(a);
            let t = b << 17;
            let c2 = c ^ a;
            let d2 = d ^ b;
            s1[i] = b ^ c2;
            s0[i] = a ^ d2;
            s2[i] = c2 ^ t;
            s3[i] = d2.rotate_left(45);
            let (below, unsure) = sure_decision(
                uniform(bits[i]),
                clamped_probability::<FMA>(step.beta * delta[i]),
            );
            flip[i] = f64::from(u8::from(!uphill | below));
            unsure_anywhere |= uphill & unsure;
        }
        if unsure_anywhere {
            self.decide_with_libm(&delta, &bits, step.beta, &mut flip);
        }
        let mut change = [0.0; LANES];
        let row = &mut self.spins[idx];
        for i in 0..LANES {
            row[i] = s[i] - 2.0 * s[i] * flip[i];
            change[i] = -2.0 * s[i] * flip[i];
        }
        let (from, to) = (layout.start[j], layout.start[j + 1]);
        let field = &mut self.field[base..base + layout.n];
        for (&k, &coupling) in layout.neighbour[from..to]
            .iter()
            .zip(&layout.coupling[from..to])
        {
            let row = &mut field[k as usize];
            for i in 0..LANES {
                row[i] += change[i] * coupling;
            }
        }
    }

    /// The rare lanes whose uniform fell in the approximation's band: libm decides.
    #[cold]
    fn decide_with_libm(&self, delta: &Lanes, bits: &[u64; LANES], beta: f64, flip: &mut Lanes) {
        for i in 0..LANES {
            if delta[i] > 0.0 {
                let accept = uniform(bits[i]) < (-(beta * delta[i])).exp();
                flip[i] = f64::from(u8::from(accept));
            }
        }
    }

    #[inline(always)]
    fn sweep<const QUANTUM: bool, const FMA: bool>(
        &mut self,
        layout: &Layout,
        step: &Step,
        inv_replicas: f64,
    ) {
        let n = layout.n;
        for l in 0..self.replicas {
            let offsets = ring(l, self.replicas, n);
            for j in 0..n {
                self.attempt::<QUANTUM, FMA>(layout, offsets, j, step, inv_replicas);
            }
        }
    }

    #[inline(always)]
    fn anneal_body<const FMA: bool>(
        &mut self,
        layout: &Layout,
        steps: &[Step],
        sweeps_per_step: usize,
    ) {
        if layout.n == 0 {
            return;
        }
        let inv_replicas = 1.0 / self.replicas as f64;
        for step in steps {
            for _ in 0..sweeps_per_step {
                if self.replicas > 1 {
                    self.sweep::<true, FMA>(layout, step, inv_replicas);
                } else {
                    self.sweep::<false, FMA>(layout, step, inv_replicas);
                }
            }
        }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,fma")]
    fn anneal_avx512(&mut self, layout: &Layout, steps: &[Step], sweeps_per_step: usize) {
        self.anneal_body::<true>(layout, steps, sweeps_per_step);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn anneal_avx2(&mut self, layout: &Layout, steps: &[Step], sweeps_per_step: usize) {
        self.anneal_body::<true>(layout, steps, sweeps_per_step);
    }

    /// Runs the whole schedule on all lanes, with the widest vector instructions the CPU has.
    #[allow(unsafe_code)]
    pub(crate) fn anneal(&mut self, layout: &Layout, steps: &[Step], sweeps_per_step: usize) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports every feature the function is compiled for.
                return unsafe { self.anneal_avx512(layout, steps, sweeps_per_step) };
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the CPU supports AVX2 and FMA, the features the function is compiled for.
                return unsafe { self.anneal_avx2(layout, steps, sweeps_per_step) };
            }
        }
        self.anneal_body::<false>(layout, steps, sweeps_per_step);
    }
}
