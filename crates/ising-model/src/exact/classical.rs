use crate::error::{IsingError, Result};
use crate::ising::Ising;

use super::ln_sum_exp;

/// The largest number of spins the enumerating oracles accept (2^20 states).
pub const MAX_ENUMERATED_SPINS: usize = 20;

/// Writes the spins of state `index` into `out` (bit `i` set means `s_i = +1`).
pub fn spins_of_index(index: usize, out: &mut [i8]) {
    for (i, s) in out.iter_mut().enumerate() {
        *s = if (index >> i) & 1 == 1 { 1 } else { -1 };
    }
}

/// The state index of a spin vector (the inverse of [`spins_of_index`]).
pub fn index_of_spins(spins: &[i8]) -> usize {
    spins
        .iter()
        .enumerate()
        .filter(|&(_, &s)| s > 0)
        .map(|(i, _)| 1usize << i)
        .sum()
}

fn check_enumerable(method: &'static str, spins: usize) -> Result<()> {
    if spins > MAX_ENUMERATED_SPINS {
        return Err(IsingError::TooLarge {
            method,
            got: spins,
            max: MAX_ENUMERATED_SPINS,
        });
    }
    Ok(())
}

/// The lowest energy of a problem and every state that attains it.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundStates {
    /// The ground-state energy.
    pub energy: f64,
    /// All ground states, in increasing state index. States within `1e-9 (1 + |E_0|)` of the
    /// lowest energy count as degenerate (rounding of the energy sums is far below that).
    pub states: Vec<Vec<i8>>,
}

/// The ground states of `ising` by enumerating all `2^n` states.
pub fn ground_states(ising: &Ising) -> Result<GroundStates> {
    let n = ising.num_spins();
    check_enumerable("ground_states", n)?;
    let mut spins = vec![0i8; n];
    let energies: Vec<f64> = (0..1usize << n)
        .map(|b| {
            spins_of_index(b, &mut spins);
            ising.energy_unchecked(&spins)
        })
        .collect();
    let energy = energies.iter().copied().fold(f64::INFINITY, f64::min);
    let tolerance = 1e-9 * (1.0 + energy.abs());
    let states = energies
        .iter()
        .enumerate()
        .filter(|&(_, &e)| e <= energy + tolerance)
        .map(|(b, _)| {
            let mut s = vec![0i8; n];
            spins_of_index(b, &mut s);
            s
        })
        .collect();
    Ok(GroundStates { energy, states })
}

/// The exact Boltzmann distribution `P(s) = exp(-beta E(s)) / Z` over all `2^n` states.
#[derive(Debug, Clone, PartialEq)]
pub struct BoltzmannDistribution {
    beta: f64,
    energies: Vec<f64>,
    probabilities: Vec<f64>,
    ln_partition: f64,
}

impl BoltzmannDistribution {
    /// Enumerates the `2^num_spins` states of an energy function at inverse temperature `beta`.
    pub fn enumerate(
        num_spins: usize,
        beta: f64,
        mut energy: impl FnMut(&[i8]) -> f64,
    ) -> Result<Self> {
        check_enumerable("BoltzmannDistribution::enumerate", num_spins)?;
        if !(beta.is_finite() && beta > 0.0) {
            return Err(IsingError::InvalidParameter {
                field: "beta".into(),
                requirement: "must be positive and finite".into(),
                value: beta.to_string(),
            });
        }
        let mut spins = vec![0i8; num_spins];
        let energies: Vec<f64> = (0..1usize << num_spins)
            .map(|b| {
                spins_of_index(b, &mut spins);
                energy(&spins)
            })
            .collect();
        let ln_partition = ln_sum_exp(energies.iter().map(|e| -beta * e));
        let probabilities = energies
            .iter()
            .map(|e| (-beta * e - ln_partition).exp())
            .collect();
        Ok(BoltzmannDistribution {
            beta,
            energies,
            probabilities,
            ln_partition,
        })
    }

    /// The distribution of a classical problem.
    pub fn of_ising(ising: &Ising, beta: f64) -> Result<Self> {
        Self::enumerate(ising.num_spins(), beta, |s| ising.energy_unchecked(s))
    }

    /// The inverse temperature.
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// The energy of every state, by state index.
    pub fn energies(&self) -> &[f64] {
        &self.energies
    }

    /// The probability of every state, by state index.
    pub fn probabilities(&self) -> &[f64] {
        &self.probabilities
    }

    /// The probability of one state.
    ///
    /// # Panics
    /// If `spins` is longer than the enumerated system.
    pub fn probability(&self, spins: &[i8]) -> f64 {
        self.probabilities[index_of_spins(spins)]
    }

    /// `ln Z`.
    pub fn ln_partition(&self) -> f64 {
        self.ln_partition
    }

    /// The free energy `F = -ln Z / beta`.
    pub fn free_energy(&self) -> f64 {
        -self.ln_partition / self.beta
    }

    /// The thermal mean energy `<E>`.
    pub fn mean_energy(&self) -> f64 {
        self.energies
            .iter()
            .zip(&self.probabilities)
            .map(|(e, p)| e * p)
            .sum()
    }

    /// The entropy `S = -sum P ln P` (natural log), so that `F = <E> - S / beta`.
    pub fn entropy(&self) -> f64 {
        -self
            .probabilities
            .iter()
            .filter(|&&p| p > 0.0)
            .map(|p| p * p.ln())
            .sum::<f64>()
    }
}

/// The classical free energy `-ln Z / beta` of `ising`.
pub fn free_energy(ising: &Ising, beta: f64) -> Result<f64> {
    Ok(BoltzmannDistribution::of_ising(ising, beta)?.free_energy())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_convention_round_trips() {
        let mut s = [0i8; 4];
        spins_of_index(0b1010, &mut s);
        assert_eq!(s, [-1, 1, -1, 1]);
        assert_eq!(index_of_spins(&s), 0b1010);
    }

    #[test]
    fn two_spins_by_hand() {
        // E = -s0 s1: ground states (+,+) and (-,-); Z = 2e^b + 2e^-b.
        let ising = Ising::new(vec![0.0, 0.0], [(0, 1, -1.0)]).unwrap();
        let ground = ground_states(&ising).unwrap();
        assert_eq!(ground.energy, -1.0);
        assert_eq!(ground.states, vec![vec![-1, -1], vec![1, 1]]);
        let beta = 0.7f64;
        let dist = BoltzmannDistribution::of_ising(&ising, beta).unwrap();
        let z = 2.0 * beta.exp() + 2.0 * (-beta).exp();
        assert!((dist.ln_partition() - z.ln()).abs() < 1e-14);
        assert!((dist.probability(&[1, 1]) - beta.exp() / z).abs() < 1e-14);
        assert!((dist.mean_energy() + beta.tanh()).abs() < 1e-14);
        let f = dist.mean_energy() - dist.entropy() / beta;
        assert!((f - dist.free_energy()).abs() < 1e-13);
        assert!((free_energy(&ising, beta).unwrap() + z.ln() / beta).abs() < 1e-14);
    }

    #[test]
    fn large_or_cold_systems_stay_finite() {
        let ising = Ising::new(vec![100.0; 3], []).unwrap();
        let dist = BoltzmannDistribution::of_ising(&ising, 50.0).unwrap();
        assert!((dist.free_energy() + 300.0).abs() < 1e-9);
        assert!((dist.probabilities().iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let big = Ising::new(vec![0.0; 21], []).unwrap();
        assert!(matches!(
            ground_states(&big),
            Err(IsingError::TooLarge { got: 21, .. })
        ));
        assert!(BoltzmannDistribution::of_ising(&ising, 0.0).is_err());
    }
}
