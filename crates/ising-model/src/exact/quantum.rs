use faer::{Mat, Side};

use crate::error::{IsingError, Result, finite};
use crate::ising::Ising;

use super::classical::spins_of_index;
use super::ln_sum_exp;

/// The largest number of qubits the diagonalising oracles accept (a 1024 x 1024 matrix).
pub const MAX_DIAGONALISED_QUBITS: usize = 10;

/// Eigenvalues, in nondecreasing order, of a real symmetric `2^n x 2^n` matrix given by entry.
pub(super) fn symmetric_eigenvalues(
    dim: usize,
    entry: impl Fn(usize, usize) -> f64,
) -> Result<Vec<f64>> {
    let matrix = Mat::<f64>::from_fn(dim, dim, entry);
    matrix
        .self_adjoint_eigenvalues(Side::Lower)
        .map_err(|_| IsingError::NoConvergence("self-adjoint eigenvalue decomposition"))
}

/// `ln Tr exp(-beta H)` of the transverse-field model
/// `H = sum h_i Z_i + sum J_ij Z_i Z_j - Gamma sum X_i` (plus the problem's offset), by dense
/// exact diagonalisation of the `2^n x 2^n` Hamiltonian.
pub fn quantum_ln_partition(ising: &Ising, beta: f64, gamma: f64) -> Result<f64> {
    let n = ising.num_spins();
    if n > MAX_DIAGONALISED_QUBITS {
        return Err(IsingError::TooLarge {
            method: "quantum_ln_partition",
            got: n,
            max: MAX_DIAGONALISED_QUBITS,
        });
    }
    finite(|| "beta".into(), beta)?;
    finite(|| "gamma".into(), gamma)?;
    if beta <= 0.0 {
        return Err(IsingError::InvalidParameter {
            field: "beta".into(),
            requirement: "must be positive".into(),
            value: beta.to_string(),
        });
    }
    let dim = 1usize << n;
    let mut spins = vec![0i8; n];
    let diagonal: Vec<f64> = (0..dim)
        .map(|b| {
            spins_of_index(b, &mut spins);
            ising.energy_unchecked(&spins)
        })
        .collect();
    // Z_i is diagonal in the bit basis; X_i flips bit i, so <b|X_i|b'> = 1 iff b ^ b' = 1 << i.
    let eigenvalues = symmetric_eigenvalues(dim, |r, c| {
        if r == c {
            diagonal[r]
        } else if (r ^ c).is_power_of_two() {
            -gamma
        } else {
            0.0
        }
    })?;
    Ok(ln_sum_exp(eigenvalues.iter().map(|e| -beta * e)))
}

/// The quantum free energy `-ln Tr exp(-beta H) / beta` (see [`quantum_ln_partition`]).
pub fn quantum_free_energy(ising: &Ising, beta: f64, gamma: f64) -> Result<f64> {
    Ok(-quantum_ln_partition(ising, beta, gamma)? / beta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact::free_energy;

    #[test]
    fn one_free_qubit_by_hand() {
        // H = h Z - Gamma X has eigenvalues +-sqrt(h^2 + Gamma^2).
        let (h, gamma, beta) = (0.6f64, 0.8f64, 1.7f64);
        let ising = Ising::new(vec![h], []).unwrap();
        let r = (h * h + gamma * gamma).sqrt();
        let expected = (2.0 * (beta * r).cosh()).ln();
        assert!((quantum_ln_partition(&ising, beta, gamma).unwrap() - expected).abs() < 1e-13);
    }

    #[test]
    fn independent_qubits_multiply_and_gamma_zero_is_classical() {
        let ising = Ising::new(vec![0.3, -1.1, 0.5], [(0, 1, 0.4), (1, 2, -0.9)])
            .unwrap()
            .with_offset(0.25)
            .unwrap();
        let classical = free_energy(&ising, 1.3).unwrap();
        assert!((quantum_free_energy(&ising, 1.3, 0.0).unwrap() - classical).abs() < 1e-12);
        let free = Ising::new(vec![0.6, 0.6], []).unwrap();
        let single = Ising::new(vec![0.6], []).unwrap();
        let two = quantum_ln_partition(&free, 0.9, 0.4).unwrap();
        let one = quantum_ln_partition(&single, 0.9, 0.4).unwrap();
        assert!((two - 2.0 * one).abs() < 1e-12);
        assert!(quantum_ln_partition(&Ising::new(vec![0.0; 11], []).unwrap(), 1.0, 1.0).is_err());
    }
}
