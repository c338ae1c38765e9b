//! Exact answers for small systems: the oracles every stochastic routine is tested against.
//!
//! * [`ground_states`], [`BoltzmannDistribution`] and [`free_energy`]: brute-force enumeration
//!   of a classical problem (at most [`MAX_ENUMERATED_SPINS`] spins);
//! * [`replica_distribution`]: the same for the replica Hamiltonian of a
//!   [`TrotterHamiltonian`](crate::TrotterHamiltonian) (replicas x spins at most
//!   [`MAX_ENUMERATED_SPINS`]), and [`replica_ln_partition`], its partition function for any
//!   number of replicas by the transfer matrix;
//! * [`quantum_ln_partition`] and [`quantum_free_energy`]: the transverse-field model by dense
//!   exact diagonalisation (at most [`MAX_DIAGONALISED_QUBITS`] qubits).
//!
//! States are numbered by their bits: in state index `b`, spin `i` is `+1` if bit `i` of `b` is
//! set and `-1` otherwise ([`spins_of_index`], [`index_of_spins`]). For replica stacks the bit of
//! spin `j` of replica `l` is `l * n + j`.

mod classical;
mod quantum;
mod replica;

pub use classical::{
    BoltzmannDistribution, GroundStates, MAX_ENUMERATED_SPINS, free_energy, ground_states,
    index_of_spins, spins_of_index,
};
pub use quantum::{MAX_DIAGONALISED_QUBITS, quantum_free_energy, quantum_ln_partition};
pub use replica::{replica_distribution, replica_ln_partition};

/// `ln sum_i exp(x_i)` without overflow.
pub(crate) fn ln_sum_exp(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let max = values.clone().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return max;
    }
    max + values.map(|x| (x - max).exp()).sum::<f64>().ln()
}
