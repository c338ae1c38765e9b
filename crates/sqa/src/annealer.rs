//! The annealer: validated parameters, seeding, threads, and the `Sampler` implementation.

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use ising_model::{Ising, SampleInfo, SampleSet, Sampler, SamplerError, TrotterHamiltonian};

use crate::colour::{self, Colouring, WrittenColour};
use crate::dispatch::Kernel;
use crate::error::{Result, SqaError};
use crate::kernel::{self, FlipObserver, Unobserved};
use crate::lane::{NARROW, WIDE};
use crate::lanes::{LaneBlock, WrittenLanes};
use crate::layout::{Layout, Replicas};
use crate::params::{AnnealParameters, Annealing, Precision, Step, SweepOrder, plan};
use crate::real::Real;
use crate::route::{self, ByWidth, ColourCode, LaneCode, Lanes, Route};
use crate::stream::Stream;

/// A precision with every kernel the route may pick: the hand-written lane kernels' answers in
/// both widths and the hand-written colour anneal's (`f32` and `f64` both).
pub(crate) trait Kernels:
    Real + WrittenLanes<NARROW> + WrittenLanes<WIDE> + WrittenColour
{
}

impl<R: Real + WrittenLanes<NARROW> + WrittenLanes<WIDE> + WrittenColour> Kernels for R {}

/// One worker's share of a call: its reads' spins, generators, energies and replica energies,
/// and its flip observer.
type Chunk<'a, O> = (
    &'a mut [i8],
    &'a mut [Xoshiro256PlusPlus],
    &'a mut [f64],
    &'a mut [f64],
    O,
);

/// A simulated quantum annealer (or, with one replica and a temperature schedule, a simulated
/// annealer) with validated parameters. Cheap to share: `anneal` takes `&self`.
///
/// Read `i` of a call with seed `s` draws from its own Xoshiro256++ stream, the stream of
/// `seed_from_u64(s)` jumped `i` times (2^128 draws apart), so results are identical whatever
/// the number of threads.
#[derive(Debug, Clone)]
pub struct Annealer {
    params: AnnealParameters,
    steps: Vec<Step>,
    /// The kernel forced by `with_kernel` or for the process; `None`: the fastest for each call.
    kernel: Option<Kernel>,
}

impl Annealer {
    /// Validates the parameters; the error names the first offending field. The kernel forced
    /// for the process ([`Kernel::force_for_process`]; binaries force the one `SQA_KERNEL`
    /// names), if any, is forced for every call; else each call runs the fastest.
    pub fn new(params: AnnealParameters) -> Result<Self> {
        let steps = plan(&params)?;
        let kernel = Kernel::forced_for_process();
        Ok(Annealer {
            params,
            steps,
            kernel,
        })
    }

    /// The same annealer with `kernel` forced for every call (the numbers stay the same: every
    /// kernel is bit-identical to the scalar one); an error if this CPU cannot run it.
    pub fn with_kernel(mut self, kernel: Kernel) -> Result<Self> {
        self.kernel = Some(kernel.checked("with_kernel")?);
        Ok(self)
    }

    /// The kernel the calls use where they can: the forced one, else the fastest this CPU runs
    /// (calls the kernel has no path for run a slower one: a random-site anneal of fewer than
    /// eight reads runs scalar unless a kernel is forced).
    pub fn kernel(&self) -> Kernel {
        self.kernel.unwrap_or_else(Kernel::best)
    }

    /// Parses, checks and validates a TOML document.
    pub fn from_toml(text: &str) -> Result<Self> {
        Self::new(AnnealParameters::from_toml(text)?)
    }

    /// The parameters.
    pub fn parameters(&self) -> &AnnealParameters {
        &self.params
    }

    /// The inverse temperature and transverse field at the last step: the point whose replica
    /// Hamiltonian the samples approximate (for SA, `Gamma = 0` and the last `beta`).
    pub fn final_point(&self) -> (f64, f64) {
        let last = self.steps[self.steps.len() - 1];
        (last.beta, last.gamma)
    }

    /// Anneals `problem` from random initial states.
    pub fn anneal(&self, problem: &Ising, seed: u64) -> Result<SampleSet> {
        self.run(problem, seed, None, self.kernel, &mut || Unobserved)
    }

    /// Anneals `problem` from the given initial state: `n` spins (copied to every replica) or a
    /// whole replica stack of `replicas x n` spins, used for every read.
    pub fn anneal_from(&self, problem: &Ising, seed: u64, initial: &[i8]) -> Result<SampleSet> {
        let n = problem.num_spins();
        let replicas = self.params.replicas;
        let stack = if initial.len() == n {
            initial.repeat(replicas)
        } else if initial.len() == n * replicas {
            initial.to_vec()
        } else {
            return Err(SqaError::InitialState(format!(
                "has {} spins; expected {n} (one replica) or {} ({replicas} replicas of {n})",
                initial.len(),
                n * replicas
            )));
        };
        if let Some(i) = stack.iter().position(|&s| s != 1 && s != -1) {
            return Err(SqaError::InitialState(format!(
                "spin {} is {}; spins must be -1 or +1",
                i % initial.len(),
                stack[i]
            )));
        }
        self.run(problem, seed, Some(&stack), self.kernel, &mut || Unobserved)
    }

    fn threads(&self) -> usize {
        let wanted = match self.params.threads {
            0 => std::thread::available_parallelism().map_or(1, usize::from),
            t => t,
        };
        wanted.clamp(1, self.params.num_reads)
    }

    /// The whole call: per-read generators, reads split over threads in contiguous blocks,
    /// energies from scratch at the end. `kernel` forces a kernel (`None`: the fastest where it
    /// pays; same results either way); observers see only reads of the scalar kernel and of
    /// the colour kernel's builds. `observer` makes one per worker (tests).
    pub(crate) fn run<O: FlipObserver + Send>(
        &self,
        problem: &Ising,
        seed: u64,
        initial: Option<&[i8]>,
        kernel: Option<Kernel>,
        observer: &mut (dyn FnMut() -> O + Send),
    ) -> Result<SampleSet> {
        match self.params.precision {
            Precision::F64 => self.run_in::<f64, O>(problem, seed, initial, kernel, observer),
            Precision::F32 => self.run_in::<f32, O>(problem, seed, initial, kernel, observer),
        }
    }

    /// [`Self::run`] in precision `R`.
    fn run_in<R: Kernels, O: FlipObserver + Send>(
        &self,
        problem: &Ising,
        seed: u64,
        initial: Option<&[i8]>,
        kernel: Option<Kernel>,
        observer: &mut (dyn FnMut() -> O + Send),
    ) -> Result<SampleSet> {
        Layout::<R>::check_range(problem)?;
        // Colour-class sweeps anneal the problem relabelled class by class (one layout either
        // way, built once per call).
        let colouring =
            (self.params.sweep == SweepOrder::ColourClasses).then(|| Colouring::of(problem));
        let layout = match &colouring {
            Some(colouring) => {
                Layout::<R>::relabelled(problem, &colouring.spin_at, &colouring.position)
            }
            None => Layout::<R>::new(problem),
        };
        let (reads, replicas, n) = (
            self.params.num_reads,
            self.params.replicas,
            problem.num_spins(),
        );
        let stack_len = replicas * n;
        let mut generators = Vec::with_capacity(reads);
        let mut stream = Xoshiro256PlusPlus::seed_from_u64(seed);
        for read in 0..reads {
            generators.push(stream.clone());
            if read + 1 < reads {
                stream = crate::stream::jumped(&stream);
            }
        }
        let mut spins = vec![0i8; reads * stack_len];
        let schedule = (
            self.steps.as_slice(),
            self.params.sweeps_per_step,
            self.params.sweep,
        );
        // Which code anneals: the route of the call's facts (`crate::route`). What the
        // hand-written lane kernels take of the layout (a scan of its couplings) matters only to
        // a lane route on a vector kernel, and is asked only there.
        let chosen = kernel.unwrap_or_else(Kernel::best);
        let lane_facts = matches!(chosen, Kernel::Avx2 | Kernel::Avx512)
            && self.params.sweep != SweepOrder::ColourClasses;
        let (avx512_fits, avx2_fits) = if lane_facts {
            let avx512 = <R as WrittenLanes<WIDE>>::avx512_fits(&layout);
            let avx512_fits = ByWidth {
                narrow: avx512 && <R as WrittenLanes<NARROW>>::avx512_fits(&layout),
                wide: avx512,
            };
            let avx2_fits = ByWidth {
                narrow: <R as WrittenLanes<NARROW>>::avx2_fits(&layout, replicas),
                wide: <R as WrittenLanes<WIDE>>::avx2_fits(&layout, replicas),
            };
            (avx512_fits, avx2_fits)
        } else {
            (ByWidth::default(), ByWidth::default())
        };
        let route = route::route(&route::Call {
            kernel: chosen,
            forced: kernel.is_some(),
            precision: self.params.precision,
            sweep: self.params.sweep,
            spins: n,
            reads,
            watched: O::WATCHES,
            avx512_fits,
            avx2_fits,
        });
        // Anneals one read from its generator with the scalar kernel.
        let scalar =
            |state: &mut Replicas<R>, out: &mut [i8], rng: &Xoshiro256PlusPlus, obs: &mut O| {
                let mut stream = Stream::continuing(rng);
                Self::prepare(&layout, state, initial, &mut stream);
                kernel::anneal(&layout, state, schedule, &mut stream, obs);
                state.write(out);
            };
        // Anneals a contiguous block of reads, L at a time where it can, with state buffers
        // allocated once per block and reused read after read.
        let block = |out: &mut [i8], rngs: &mut [Xoshiro256PlusPlus], obs: &mut O| {
            // The colour route keeps its own padded state; the others share this one.
            let state = || Replicas::new(replicas, n);
            match (route, &colouring) {
                (Route::Colour(code), Some(colouring)) => {
                    let run = ColourRun {
                        colouring,
                        layout: &layout,
                        initial,
                        schedule,
                        code,
                    };
                    run.reads(out, rngs, replicas, obs);
                }
                (Route::Lanes(lanes), _) => {
                    let plan = BlockPlan {
                        layout: &layout,
                        initial,
                        schedule,
                        lanes,
                    };
                    plan.lane_groups(&mut state(), out, rngs);
                }
                _ => {
                    let mut state = state();
                    for (read_out, rng) in out.chunks_mut(stack_len.max(1)).zip(rngs.iter()) {
                        scalar(&mut state, read_out, rng, obs);
                    }
                }
            }
        };
        // Each worker also attaches its reads' energies, recomputed from the final spins with
        // `ising-model`'s definitions.
        let trotter = self.final_hamiltonian(problem)?;
        let mut energies = vec![problem.offset(); reads];
        let mut replica_energies = vec![problem.offset(); reads * replicas];
        let work = |(out, rngs, e, r, mut obs): Chunk<'_, O>| {
            block(out, rngs, &mut obs);
            Self::energies(problem, &trotter, out, e, r)
        };
        let threads = self.threads();
        // Where lanes run, threads get whole narrow blocks (spare lanes are annealed for
        // nothing), as evenly as that allows.
        let unit = if R::NARROW_BLOCKS { NARROW } else { WIDE };
        let per_thread = if matches!(route, Route::Lanes(_)) {
            reads.div_ceil(unit).div_ceil(threads) * unit
        } else {
            reads.div_ceil(threads)
        };
        let chunks = spins
            .chunks_mut((per_thread * stack_len).max(1))
            .zip(generators.chunks_mut(per_thread))
            .zip(energies.chunks_mut(per_thread))
            .zip(replica_energies.chunks_mut(per_thread * replicas))
            .map(|(((out, rngs), e), r)| (out, rngs, e, r, observer()));
        if threads == 1 {
            for chunk in chunks {
                work(chunk)?;
            }
        } else {
            std::thread::scope(|scope| {
                let handles: Vec<_> = chunks
                    .map(|chunk| {
                        let work = &work;
                        scope.spawn(move || work(chunk))
                    })
                    .collect();
                handles
                    .into_iter()
                    .try_for_each(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            })?;
        }
        self.sample_set(problem, spins, energies, replica_energies)
    }

    /// Sets a read's initial state: given, or drawn from the read's stream.
    fn prepare<R: Real>(
        layout: &Layout<R>,
        state: &mut Replicas<R>,
        initial: Option<&[i8]>,
        stream: &mut Stream,
    ) {
        match initial {
            Some(stack) => state.set(layout, stack),
            None => state.randomise(layout, stream),
        }
    }

    /// The replica Hamiltonian at the last step, whose energies the samples carry (for one
    /// replica `H_eff` does not depend on beta, and any positive beta will do).
    fn final_hamiltonian<'p>(&self, problem: &'p Ising) -> Result<TrotterHamiltonian<'p>> {
        let (beta, gamma) = self.final_point();
        let beta = if self.params.replicas == 1 || !beta.is_finite() {
            1.0
        } else {
            beta
        };
        Ok(TrotterHamiltonian::new(
            problem,
            self.params.replicas,
            beta,
            gamma,
        )?)
    }

    /// The effective and per-replica energies of the reads in `spins` (left at the offset for
    /// a problem without spins).
    fn energies(
        problem: &Ising,
        trotter: &TrotterHamiltonian<'_>,
        spins: &[i8],
        energies: &mut [f64],
        replica_energies: &mut [f64],
    ) -> Result<()> {
        let n = problem.num_spins();
        if n == 0 {
            return Ok(());
        }
        let replicas = trotter.replicas();
        for ((stack, e), r) in spins
            .chunks_exact(replicas * n)
            .zip(energies)
            .zip(replica_energies.chunks_exact_mut(replicas))
        {
            *e = trotter.energy_and_slices(stack, r)?;
        }
        Ok(())
    }

    fn sample_set(
        &self,
        problem: &Ising,
        spins: Vec<i8>,
        energies: Vec<f64>,
        replica_energies: Vec<f64>,
    ) -> Result<SampleSet> {
        let (beta, gamma) = self.final_point();
        let info = SampleInfo {
            sampler: self.name().to_owned(),
            final_point: Some(ising_model::FinalPoint { beta, gamma }),
            ..SampleInfo::default()
        };
        Ok(
            SampleSet::new(self.params.replicas, problem.num_spins(), spins, energies)?
                .with_replica_energies(replica_energies)?
                .with_info(info),
        )
    }

    fn name(&self) -> &'static str {
        match self.params.annealing {
            Annealing::TransverseField { .. } => "sqa",
            _ => "sa",
        }
    }
}

/// What the lane blocks of one call share: the problem's layout, the initial state (if given)
/// and the schedule.
struct BlockPlan<'a, R> {
    layout: &'a Layout<R>,
    initial: Option<&'a [i8]>,
    schedule: (&'a [Step], usize, SweepOrder),
    /// The codes of the blocks.
    lanes: Lanes,
}

impl<R: Kernels> BlockPlan<'_, R> {
    /// Anneals reads in lane blocks: `WIDE` at a time, and (in `f64`) a last group of `NARROW`
    /// or fewer in a narrow block (cheaper than a wide one with mostly spare lanes); sequential
    /// sweeps in `f64` on the AVX2 kernel in narrow blocks only (two of them take less time
    /// than a wide one there, see `lanes/avx2.rs`). The lane width does not change the numbers.
    fn lane_groups(&self, state: &mut Replicas<R>, out: &mut [i8], rngs: &[Xoshiro256PlusPlus]) {
        let tail = rngs.len() % WIDE;
        let wide = if R::NARROW_BLOCKS && self.lanes.narrow_only {
            0
        } else if R::NARROW_BLOCKS && tail > 0 && tail <= NARROW {
            rngs.len() - tail
        } else {
            rngs.len()
        };
        let (wide_out, narrow_out) = out.split_at_mut(wide * state.spins.len());
        self.groups::<WIDE>(state, wide_out, &rngs[..wide], self.lanes.wide);
        self.groups::<NARROW>(state, narrow_out, &rngs[wide..], self.lanes.narrow);
    }

    /// Anneals reads `W` at a time in lane blocks; the buffers are allocated once and reused.
    /// A short last group fills its spare lanes with copies of its first read; they are annealed
    /// and thrown away.
    fn groups<const W: usize>(
        &self,
        state: &mut Replicas<R>,
        out: &mut [i8],
        rngs: &[Xoshiro256PlusPlus],
        code: LaneCode,
    ) where
        R: WrittenLanes<W>,
    {
        if rngs.is_empty() {
            return;
        }
        let layout = self.layout;
        let stack_len = state.spins.len();
        let mut block = LaneBlock::<R, W>::new(state.replicas, layout.n);
        for (outs, group_rngs) in out.chunks_mut((W * stack_len).max(1)).zip(rngs.chunks(W)) {
            for lane in 0..W {
                let rng = group_rngs.get(lane).unwrap_or(&group_rngs[0]);
                let mut stream = Stream::continuing(rng);
                Annealer::prepare(layout, state, self.initial, &mut stream);
                block.load(lane, state, &stream);
            }
            block.anneal(layout, self.schedule, code);
            for (lane, read_out) in outs.chunks_mut(stack_len).enumerate() {
                block.write(lane, read_out);
            }
        }
    }
}

/// What the reads of one call share with colour-class sweeps: the colouring, the padded
/// layout, the initial state (if given), the schedule and the kernel.
struct ColourRun<'a, R> {
    colouring: &'a Colouring,
    layout: &'a Layout<R>,
    initial: Option<&'a [i8]>,
    schedule: (&'a [Step], usize, SweepOrder),
    code: ColourCode,
}

impl<R: Kernels> ColourRun<'_, R> {
    /// Anneals a contiguous block of reads one after the other, with one padded state.
    fn reads<O: FlipObserver>(
        &self,
        out: &mut [i8],
        rngs: &[Xoshiro256PlusPlus],
        replicas: usize,
        observer: &mut O,
    ) {
        let n = self.colouring.position.len();
        let stack_len = replicas * n;
        let mut state = Replicas::new(replicas, self.colouring.padded_len());
        let mut stack = vec![0i8; stack_len];
        let run = colour::ClassRun {
            layout: self.layout,
            classes: &self.colouring.classes,
            steps: self.schedule.0,
            sweeps_per_step: self.schedule.1,
        };
        let shared = colour::Shared::default();
        for (read_out, rng) in out.chunks_mut(stack_len.max(1)).zip(rngs) {
            let mut stream = Stream::continuing(rng);
            match self.initial {
                Some(given) => stack.copy_from_slice(given),
                None => crate::layout::random_spins(&mut stack, &mut stream, 1, -1),
            }
            self.colouring.load(self.layout, &stack, &mut state);
            let mut lanes = colour::LaneStreams::seeded(&mut stream);
            colour::anneal(self.code, (run, &shared), &mut state, &mut lanes, observer);
            self.colouring.write(&state, read_out);
        }
    }
}

impl Sampler for Annealer {
    fn sample(&self, problem: &Ising, seed: u64) -> std::result::Result<SampleSet, SamplerError> {
        self.anneal(problem, seed)
            .map_err(|e| SamplerError::new(self.name(), e))
    }
}
