//! The free energy of a clamped QBM from samples, and the statistics its gradient needs.
//!
//! With R reads, each a replica stack `c`, at the annealer's final `beta` and `Gamma`:
//!
//! ```text
//! <H_eff> = mean over reads of H_eff(c)
//! S       = -sum_c P(c) ln P(c),      P(c) the empirical frequency of the distinct stacks
//! F       = <H_eff> - S / beta - ln(A^(n N_r)) / beta
//! ```
//!
//! The last term is the Suzuki-Trotter normalisation ([`TrotterHamiltonian::ln_prefactor`]): with
//! it `F` estimates the quantum free energy `-ln Tr exp(-beta H) / beta`, not only the replica
//! sum's. It does not depend on the state or the weights, but a TD target sees it: for 16 hidden
//! units, 5 replicas, `beta = Gamma = 0.5` it is +239.5, the mean size of the replica coupling
//! term `-w_plus sum s s` it cancels. It is 0 for one replica without a field (SA), and taken
//! as 0 for several replicas without a field, where the replicas are independent reads.
//!
//! (`H_eff` of whichever problem is passed in; which one, and the sign that makes it a Q-value,
//! is the [`QModel`](crate::QModel)'s choice.)
//!
//! Natural logarithms by default; [`LogBase::Ten`] computes `S` with base-10 logarithms as the
//! paper's code did (its `beta` then acts as `beta ln 10` on the entropy term; its `w_plus` used
//! base 10 too, which matters only with several replicas and a final field, never in its runs).
//! For samples drawn exactly from the Boltzmann distribution of `H_eff`, this plug-in estimate
//! equals `F + KL(P || p) / beta`: never below the true free energy, and above it by about
//! `(K - 1) / (2 R beta)` for `K` states of non-negligible weight.

use std::collections::HashMap;

use ising_model::{Ising, SampleSet, TrotterHamiltonian};
use serde::{Deserialize, Serialize};

use crate::error::Result;

/// The logarithm of the entropy estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LogBase {
    /// `ln`: the free energy of statistical physics.
    #[default]
    Natural,
    /// `log10`, as the paper's code computed `S`.
    Ten,
}

/// The estimate and the sample means the TD update uses.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeEnergy {
    /// `F = <H_eff> - S / beta + trotter_constant`.
    pub value: f64,
    /// `<H_eff>`.
    pub mean_energy: f64,
    /// `S`, in the estimate's [`LogBase`].
    pub entropy: f64,
    /// `-ln_prefactor / beta`, the Suzuki-Trotter normalisation (natural log).
    pub trotter_constant: f64,
    /// `<h_j>` over reads and replicas, per hidden unit.
    pub mean_hidden: Vec<f64>,
    /// `<h_j h_k>` over reads and replicas, per hidden pair of the layout.
    pub mean_hidden_pairs: Vec<f64>,
}

impl FreeEnergy {
    /// `-F`: the Q-value under [`QModel::MinusFreeEnergy`](crate::QModel::MinusFreeEnergy)
    /// (the other models' Q-values come from [`ClampedQbm::q_value`](crate::ClampedQbm::q_value)).
    pub fn q(&self) -> f64 {
        -self.value
    }

    /// Estimates from `samples` of `problem` at the final `beta`, `gamma` of the anneal;
    /// occurrence counts (aggregated answers) weigh their reads.
    pub fn estimate(
        problem: &Ising,
        samples: &SampleSet,
        beta: f64,
        gamma: f64,
        hidden_pairs: &[(usize, usize)],
    ) -> Result<Self> {
        Self::estimate_in(
            problem,
            samples,
            beta,
            gamma,
            hidden_pairs,
            LogBase::Natural,
        )
    }

    /// [`estimate`](Self::estimate) with the entropy in `log`.
    pub fn estimate_in(
        problem: &Ising,
        samples: &SampleSet,
        beta: f64,
        gamma: f64,
        hidden_pairs: &[(usize, usize)],
        log: LogBase,
    ) -> Result<Self> {
        ising_model::sampler::check_matches(samples, problem)?;
        let (replicas, n) = (samples.num_replicas(), samples.num_spins());
        let trotter = TrotterHamiltonian::new(problem, replicas, beta, gamma)?;
        let total = samples.total_occurrences() as f64;
        let mut counts: HashMap<&[i8], u64> = HashMap::new();
        let mut mean_energy = 0.0;
        let mut mean_hidden = vec![0.0; n];
        let mut mean_hidden_pairs = vec![0.0; hidden_pairs.len()];
        for (r, stack) in samples.reads().enumerate() {
            let weight = samples.occurrences(r);
            *counts.entry(stack).or_default() += weight;
            let w = weight as f64 / total;
            mean_energy += w * trotter.energy(stack)?;
            let per_replica = w / replicas as f64;
            for slice in stack.chunks_exact(n.max(1)) {
                for (m, &s) in mean_hidden.iter_mut().zip(slice) {
                    *m += per_replica * f64::from(s);
                }
                for (m, &(j, k)) in mean_hidden_pairs.iter_mut().zip(hidden_pairs) {
                    *m += per_replica * f64::from(slice[j] * slice[k]);
                }
            }
        }
        let entropy = -counts
            .values()
            .map(|&c| {
                let p = c as f64 / total;
                match log {
                    LogBase::Natural => p * p.ln(),
                    LogBase::Ten => p * p.log10(),
                }
            })
            .sum::<f64>();
        let trotter_constant = if replicas > 1 && gamma == 0.0 {
            0.0
        } else {
            -trotter.ln_prefactor()? / beta
        };
        Ok(FreeEnergy {
            value: mean_energy - entropy / beta + trotter_constant,
            mean_energy,
            entropy,
            trotter_constant,
            mean_hidden,
            mean_hidden_pairs,
        })
    }
}
