//! Simulated quantum annealing by path-integral Monte Carlo.
//!
//! The free energy of every QBM evaluation in the workspace comes from this crate. An
//! [`Annealer`] samples the replica (Suzuki-Trotter) Hamiltonian of an [`ising_model::Ising`]
//! problem: `N_r` Trotter slices coupled along imaginary time by
//! [`ising_model::replica_coupling`], a fixed inverse temperature, and a transverse field
//! driven by a [`Schedule`] over the annealing steps, with Metropolis sweeps (sequential or at
//! random sites) at every step. With one replica and a schedule of the temperature or inverse
//! temperature the same engine is classical simulated annealing.
//!
//! Reads are independent and seeded from `(seed, read)` alone, so the numbers do not depend on
//! the number of threads. How the samples follow from the seed is the versioned
//! [`STREAM_CONTRACT`]. [`Annealer`] implements [`ising_model::Sampler`].
//!
//! Speed: every spin's local field is cached, so a rejected attempt costs O(1); the Metropolis
//! test uses a fast `exp` approximation with libm as the referee in a narrow band, so every
//! decision is exactly `u < exp(-x)`; with sequential and random-site sweeps, reads run 8 or 16
//! at a time in vector lanes (hand-written AVX-512 and AVX2 kernels where the CPU has them, else
//! the compiler's code), bit-identical to the scalar kernel. Measurements against openjij and
//! dwave-samplers, per machine and date: `docs/PERFORMANCE.md` (`cargo xtask-release
//! bench-peers`).
//!
//! One read of a sparse problem (a clamped QBM critic: 1 read of 72-128 spins) leaves the read
//! lanes idle; `SweepOrder::ColourClasses` vectorises within the read instead: the spins of a
//! replica in classes of mutually uncoupled spins (two for Chimera), each class attempted
//! eight spins at a time with a stream per lane. Same equilibrium, its own chain, several times
//! faster than the sequential order's single read.
//!
//! Kernels: every call runs the fastest code path this CPU has ([`Kernel::best`]);
//! [`Annealer::with_kernel`] forces one, for checks and benchmarks, and
//! [`Kernel::force_for_process`] forces one for every annealer of a process (the workspace's
//! binaries force the one the environment variable `SQA_KERNEL` names: `scalar`, `baseline`,
//! `avx2`, `avx512`; an annealer never reads the environment itself). Which code path a call takes is
//! decided in one place, `route.rs`. All of them give the same
//! numbers bit for bit (the tests compare every kernel the CPU runs with the scalar one). On
//! an AVX2 CPU, hand-written AVX2 kernels run `f64` random sites (the paper's FERL anneal, 16
//! reads of 16 spins), sequential sweeps in blocks of 8 reads and colour classes.
//!
//! Precision: `precision = "f64"` (the default) or `"f32"` ([`Precision`]). In `f32` the spins,
//! cached fields and energy changes are single precision (about 1.5 times faster); decisions
//! stay exactly libm's `u < exp(-x)` on the 52-bit uniform for the `f32` energy change, and the
//! fields are recomputed from scratch every 16 steps. A bias or coupling that overflows `f32`
//! is an error. The kernels are generic over the precision, so scalar and lane kernels stay
//! bit-identical in both.
//!
//! ```
//! use ising_model::{topology::Chimera, Ising};
//! use sqa::{AnnealParameters, Annealer, Annealing, Precision, Schedule, SweepOrder};
//!
//! // A ferromagnet on two Chimera unit cells.
//! let graph = Chimera::new(1, 2, 4)?.graph();
//! let ising = Ising::new(vec![0.0; 16], graph.edges().iter().map(|&(a, b)| (a, b, -1.0)))?;
//! let annealer = Annealer::new(AnnealParameters {
//!     num_reads: 8, replicas: 5, steps: 1000, sweeps_per_step: 1,
//!     sweep: SweepOrder::Sequential, threads: 1, precision: Precision::F64,
//!     annealing: Annealing::TransverseField {
//!         beta: 4.0, gamma: Schedule::Linear { start: 3.0, end: 0.05 },
//!     },
//! })?;
//! let samples = annealer.anneal(&ising, 42)?;
//! let stack = samples.read(0); // 5 replicas x 16 spins
//! assert_eq!(stack.len(), 5 * 16);
//! // At the end of the anneal every replica of every read is a ground state.
//! assert!(samples.replica_energies().unwrap().iter().all(|&e| e == -36.0));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod annealer;
mod colour;
mod cpu;
mod dispatch;
mod error;
mod kernel;
mod lane;
mod lanes;
mod layout;
mod metropolis;
mod params;
mod real;
mod route;
mod schedule;
mod stream;

pub use annealer::Annealer;
pub use dispatch::{KERNEL_VARIABLE, Kernel};
pub use error::{Result, SqaError};
pub use params::{AnnealParameters, Annealing, Precision, SweepOrder};
pub use schedule::Schedule;
pub use stream::STREAM_CONTRACT;

#[cfg(test)]
mod checks;

// Lets the shared test helpers (`tests/common`) name this crate `sqa` from its unit tests too.
#[cfg(test)]
extern crate self as sqa;
