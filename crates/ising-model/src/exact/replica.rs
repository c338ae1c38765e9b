use crate::error::{IsingError, Result};
use crate::trotter::TrotterHamiltonian;

use super::classical::{BoltzmannDistribution, spins_of_index};
use super::ln_sum_exp;
use super::quantum::{MAX_DIAGONALISED_QUBITS, symmetric_eigenvalues};

/// The exact Boltzmann distribution `exp(-beta H_eff(s)) / Z` over all replica stacks, by
/// enumeration (state bit `l * n + j` is spin `j` of replica `l`).
pub fn replica_distribution(trotter: &TrotterHamiltonian<'_>) -> Result<BoltzmannDistribution> {
    BoltzmannDistribution::enumerate(trotter.stack_len(), trotter.beta(), |stack| {
        trotter.energy_unchecked(stack)
    })
}

/// `ln sum_s exp(-beta H_eff(s))` over all replica stacks, for any number of replicas, by the
/// transfer matrix along imaginary time.
///
/// With `D = diag exp(-beta E(s) / N_r)` and `K[s, s'] = exp(beta w_plus s . s')`, the sum is
/// `Tr (D K)^N_r = Tr (D^1/2 K D^1/2)^N_r = sum_i lambda_i^N_r` for `N_r >= 2` (each slice
/// meets its two neighbours, and for `N_r = 2` the pair twice, as `H_eff` counts it). `K` is a
/// tensor power of the positive definite `[[e^B, e^-B], [e^-B, e^B]]`, so every `lambda_i > 0`.
/// For `N_r = 1` it is the classical `ln Z` at `beta`.
pub fn replica_ln_partition(trotter: &TrotterHamiltonian<'_>) -> Result<f64> {
    let ising = trotter.ising();
    let n = ising.num_spins();
    if n > MAX_DIAGONALISED_QUBITS {
        return Err(IsingError::TooLarge {
            method: "replica_ln_partition",
            got: n,
            max: MAX_DIAGONALISED_QUBITS,
        });
    }
    let (beta, replicas) = (trotter.beta(), trotter.replicas());
    let dim = 1usize << n;
    let mut spins = vec![0i8; n];
    let energies: Vec<f64> = (0..dim)
        .map(|b| {
            spins_of_index(b, &mut spins);
            ising.energy_unchecked(&spins)
        })
        .collect();
    if replicas == 1 {
        return Ok(ln_sum_exp(energies.iter().map(|e| -beta * e)));
    }
    let ln_d: Vec<f64> = energies
        .iter()
        .map(|e| -beta * e / replicas as f64)
        .collect();
    let b = beta * trotter.w_plus();
    // Subtract the largest exponent before exponentiating; it comes back as replicas * shift.
    let shift = ln_d.iter().copied().fold(f64::NEG_INFINITY, f64::max) + n as f64 * b;
    let eigenvalues = symmetric_eigenvalues(dim, |r, c| {
        // s . s' over n spins = n - 2 (number of differing spins).
        let overlap = n as f64 - 2.0 * f64::from((r ^ c).count_ones());
        (0.5 * (ln_d[r] + ln_d[c]) + b * overlap - shift).exp()
    })?;
    let ln_terms = eigenvalues
        .iter()
        .filter(|&&l| l > 0.0)
        .map(|l| replicas as f64 * l.ln());
    Ok(replicas as f64 * shift + ln_sum_exp(ln_terms))
}
