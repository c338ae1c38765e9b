//! An Ising problem spread over an embedding's chains, and the way back.

use std::collections::BTreeMap;

use ising_model::Ising;
use ising_model::topology::HardwareGraph;

use super::{Embedding, EmbeddingError};
use crate::codec::{Answer, ProblemType, StructuredProblem};

/// How strongly the qubits of a chain are tied together.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ChainStrength {
    /// A fixed coupling magnitude.
    Fixed(f64),
    /// `prefactor x RMS(J) x sqrt(mean degree)` ([`uniform_torque_compensation`]).
    UniformTorqueCompensation {
        /// 1.414 by default, as in dwave-system.
        prefactor: f64,
    },
}

impl Default for ChainStrength {
    fn default() -> Self {
        ChainStrength::UniformTorqueCompensation { prefactor: 1.414 }
    }
}

/// `prefactor x sqrt(sum J^2 / #J) x sqrt(2 #J / n)`, or 1 without couplings.
pub fn uniform_torque_compensation(problem: &Ising, prefactor: f64) -> f64 {
    let couplings = problem.couplings();
    if couplings.is_empty() {
        return 1.0;
    }
    let count = couplings.len() as f64;
    let rms = (couplings.iter().map(|c| c.value * c.value).sum::<f64>() / count).sqrt();
    let mean_degree = 2.0 * count / problem.num_spins() as f64;
    prefactor * rms * mean_degree.sqrt()
}

/// A logical problem embedded on hardware: the physical problem, its embedding and the chain
/// strength used.
#[derive(Debug, Clone, PartialEq)]
pub struct EmbeddedProblem {
    physical: StructuredProblem,
    embedding: Embedding,
    chain_strength: f64,
}

/// Logical samples from physical ones.
#[derive(Debug, Clone, PartialEq)]
pub struct Unembedded {
    /// `num_solutions x n` logical spins, row-major.
    pub spins: Vec<i8>,
    /// Per solution, the fraction of chains that were not all equal.
    pub chain_break_fraction: Vec<f64>,
}

impl EmbeddedProblem {
    /// Spreads `problem` over `embedding` in `target`: `h_v / L` on each of the `L` qubits of
    /// `v`'s chain, `J_uv` split evenly over the couplers between the two chains, and
    /// `-chain_strength` on every coupler inside a chain, with `chain_strength` per chain
    /// coupler added to the offset so that intact chains reproduce the logical energy.
    pub fn new(
        problem: &Ising,
        embedding: Embedding,
        target: &HardwareGraph,
        strength: ChainStrength,
    ) -> Result<Self, EmbeddingError> {
        embedding.check(problem, target)?;
        let chain_strength = match strength {
            ChainStrength::Fixed(s) => s,
            ChainStrength::UniformTorqueCompensation { prefactor } => {
                uniform_torque_compensation(problem, prefactor)
            }
        };
        if !(chain_strength.is_finite() && chain_strength >= 0.0) {
            return Err(EmbeddingError::Invalid(format!(
                "chain strength {chain_strength} must be finite and non-negative"
            )));
        }
        let mut linear = Vec::new();
        let mut quadratic: BTreeMap<(usize, usize), f64> = BTreeMap::new();
        let mut offset = problem.offset();
        for (v, chain) in embedding.chains().iter().enumerate() {
            let share = problem.h()[v] / chain.len() as f64;
            linear.extend(chain.iter().map(|&q| (q, share)));
            for pair in embedding.chain_couplers(v, target) {
                *quadratic.entry(pair).or_insert(0.0) -= chain_strength;
                offset += chain_strength;
            }
        }
        for c in problem.couplings() {
            let couplers = embedding.couplers_between(c.i, c.j, target);
            let share = c.value / couplers.len() as f64;
            for pair in couplers {
                *quadratic.entry(pair).or_insert(0.0) += share;
            }
        }
        let physical = StructuredProblem::new(
            ProblemType::Ising,
            linear,
            quadratic.into_iter().map(|((a, b), j)| (a, b, j)),
            offset,
        )
        .map_err(|e| EmbeddingError::Invalid(e.to_string()))?;
        Ok(EmbeddedProblem {
            physical,
            embedding,
            chain_strength,
        })
    }

    /// The physical problem.
    pub fn physical(&self) -> &StructuredProblem {
        &self.physical
    }

    /// The embedding.
    pub fn embedding(&self) -> &Embedding {
        &self.embedding
    }

    /// The chain strength used.
    pub fn chain_strength(&self) -> f64 {
        self.chain_strength
    }

    /// The physical problem divided by the smallest factor that brings every `h` into
    /// `h_range` and every `J` into `j_range`, and that factor (1 when it already fits).
    pub fn scaled_into(&self, h_range: [f64; 2], j_range: [f64; 2]) -> (StructuredProblem, f64) {
        let ratio = |v: f64, [lo, hi]: [f64; 2]| {
            if v > 0.0 { v / hi } else { v / lo }
        };
        let factor = self
            .physical
            .linear()
            .values()
            .map(|&h| ratio(h, h_range))
            .chain(
                self.physical
                    .quadratic()
                    .values()
                    .map(|&j| ratio(j, j_range)),
            )
            .fold(1.0f64, f64::max);
        if factor == 1.0 {
            return (self.physical.clone(), 1.0);
        }
        let scaled = StructuredProblem::new(
            ProblemType::Ising,
            self.physical
                .linear()
                .iter()
                .map(|(&q, &h)| (q, h / factor)),
            self.physical
                .quadratic()
                .iter()
                .map(|(&(a, b), &j)| (a, b, j / factor)),
            self.physical.offset / factor,
        );
        match scaled {
            Ok(problem) => (problem, factor),
            Err(_) => (self.physical.clone(), 1.0),
        }
    }

    /// Majority vote over each chain (ties to +1), with the fraction of broken chains per
    /// solution.
    pub fn unembed(&self, answer: &Answer) -> Result<Unembedded, EmbeddingError> {
        let position: BTreeMap<usize, usize> = answer
            .active_variables
            .iter()
            .enumerate()
            .map(|(i, &q)| (q, i))
            .collect();
        let chains: Vec<Vec<usize>> = self
            .embedding
            .chains()
            .iter()
            .map(|chain| {
                chain
                    .iter()
                    .map(|q| {
                        position.get(q).copied().ok_or_else(|| {
                            EmbeddingError::Invalid(format!("qubit {q} is missing from the answer"))
                        })
                    })
                    .collect()
            })
            .collect::<Result<_, _>>()?;
        let n = chains.len();
        let mut spins = Vec::with_capacity(answer.num_solutions() * n);
        let mut fractions = Vec::with_capacity(answer.num_solutions());
        for r in 0..answer.num_solutions() {
            let row = answer.solution(r);
            let mut broken = 0usize;
            for chain in &chains {
                let sum: i32 = chain.iter().map(|&i| i32::from(row[i])).sum();
                if sum.unsigned_abs() as usize != chain.len() {
                    broken += 1;
                }
                spins.push(if sum >= 0 { 1 } else { -1 });
            }
            fractions.push(if n == 0 {
                0.0
            } else {
                broken as f64 / n as f64
            });
        }
        Ok(Unembedded {
            spins,
            chain_break_fraction: fractions,
        })
    }
}
