//! Ising problems and everything an annealer needs to know about them.
//!
//! `ising-model` is the foundation of the workspace: every other crate describes its problems
//! with these types.
//!
//! * [`Ising`] and [`Qubo`]: classical problems in D-Wave's sign convention,
//!   `E(s) = sum h_i s_i + sum J_ij s_i s_j`, with an exact conversion between the two forms.
//! * [`topology`]: the Chimera, Pegasus and Zephyr hardware graphs with D-Wave's own qubit
//!   numbering, coordinates, the native Chimera-in-Pegasus and Chimera-in-Zephyr embeddings, and
//!   defective (working) subgraphs.
//! * [`TrotterHamiltonian`]: the transverse-field model in its Suzuki-Trotter replica form, the
//!   Hamiltonian a simulated quantum annealer samples and a QBM's free energy is made of.
//! * [`Sampler`] and [`SampleSet`]: the seam between models and annealers (simulated or D-Wave).
//! * [`exact`]: brute-force and exact-diagonalisation oracles for small systems, public so that
//!   the tests of every other crate can check their stochastic estimates against exact answers.
//!
//! The crate does no I/O, no Monte Carlo and knows nothing of async.
//!
//! ```
//! use ising_model::{exact, topology::Chimera, Ising, TrotterHamiltonian};
//!
//! // A frustrated problem on the 16 qubits of two Chimera unit cells.
//! let graph = Chimera::new(1, 2, 4)?.graph();
//! let couplings = graph.edges().iter().map(|&(a, b)| (a, b, if (a + b) % 3 == 0 { 1.0 } else { -1.0 }));
//! let ising = Ising::new(vec![0.1; 16], couplings)?;
//!
//! let ground = exact::ground_states(&ising)?;
//! assert!(ising.energy(&ground.states[0])? <= ising.energy(&[1; 16])?);
//!
//! // Its replica form with 4 Trotter slices, and the energy of a replica stack.
//! let trotter = TrotterHamiltonian::new(&ising, 4, 1.0, 0.5)?;
//! let stack = ground.states[0].repeat(4);
//! assert!(trotter.energy(&stack)? < ground.energy);
//! # Ok::<(), ising_model::IsingError>(())
//! ```

mod error;
pub mod exact;
mod ising;
mod qubo;
pub mod sampler;
pub mod topology;
mod trotter;

pub use error::{IsingError, Result};
pub use ising::{Coupling, Ising, IsingData};
pub use qubo::Qubo;
pub use sampler::{FinalPoint, SampleInfo, SampleSet, Sampler, SamplerError};
pub use trotter::{TrotterHamiltonian, replica_coupling};
