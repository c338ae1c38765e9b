//! The Suzuki-Trotter replica partition function, with its constant prefactor, converges to
//! the quantum partition function as the number of replicas grows, with error ~ 1 / N_r^2.

#![allow(clippy::unwrap_used)] // test helpers: a panic is the failure report

use ising_model::exact::{quantum_ln_partition, replica_distribution, replica_ln_partition};
use ising_model::{Ising, TrotterHamiltonian};

/// A fixed random-looking 4-qubit problem with frustrated couplings and fields of both signs.
fn problem() -> Ising {
    Ising::new(
        vec![0.31, -0.52, 0.17, -0.08],
        [
            (0, 1, 0.9),
            (1, 2, -0.6),
            (2, 3, 0.75),
            (0, 3, -0.45),
            (0, 2, 0.3),
        ],
    )
    .unwrap()
    .with_offset(0.2)
    .unwrap()
}

#[test]
fn transfer_matrix_equals_enumeration_of_h_eff() {
    // The transfer matrix is checked against the replica Hamiltonian summed state by state,
    // so the convergence test below really is about H_eff, not about the transfer matrix.
    let ising = Ising::new(vec![0.4, -0.3, 0.1], [(0, 1, 0.8), (1, 2, -0.5)]).unwrap();
    for replicas in 1..=5 {
        let trotter = TrotterHamiltonian::new(&ising, replicas, 1.2, 0.9).unwrap();
        let enumerated = replica_distribution(&trotter).unwrap().ln_partition();
        let transfer = replica_ln_partition(&trotter).unwrap();
        assert!(
            (enumerated - transfer).abs() < 1e-11 * enumerated.abs().max(1.0),
            "N_r = {replicas}: {enumerated} vs {transfer}"
        );
    }
}

#[test]
fn replica_partition_function_converges_as_one_over_replicas_squared() {
    let ising = problem();
    let (beta, gamma) = (1.5, 0.8);
    let exact = quantum_ln_partition(&ising, beta, gamma).unwrap();
    let error = |replicas| {
        let trotter = TrotterHamiltonian::new(&ising, replicas, beta, gamma).unwrap();
        replica_ln_partition(&trotter).unwrap() + trotter.ln_prefactor().unwrap() - exact
    };
    let errors: Vec<f64> = [4, 16, 64].into_iter().map(error).collect();
    // The leading error term is C / N_r^2 (the first-order term cancels in the trace), so
    // quadrupling N_r divides the error by 16; higher orders (C' / N_r^4) make the ratio at
    // N_r = 4 -> 16 deviate by at most a few per cent here. Accept 16 +- 25 %.
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!(
            (12.0..20.0).contains(&ratio),
            "errors {errors:?}, ratio {ratio}"
        );
    }
    // At N_r = 64 the error predicted from N_r = 4 is errors[0] / 256; the floating-point
    // error of the eigenvalue sums (~1e-13) is far below it.
    eprintln!("ln Z error at N_r = 4, 16, 64: {errors:?}");
    let predicted = errors[0].abs() / 256.0;
    assert!(errors[2].abs() < 1.25 * predicted, "errors {errors:?}");
    assert!(errors[2].abs() < 1e-3, "errors {errors:?}");
}
