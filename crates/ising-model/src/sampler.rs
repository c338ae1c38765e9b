//! The seam between models and annealers: the [`Sampler`] trait and the [`SampleSet`] it returns.
//!
//! Who fills what:
//! * the simulated quantum annealer (`sqa`) returns every read's whole replica stack, the
//!   read's `H_eff` as its energy and each replica's Ising energy in `replica_energies`;
//! * simulated annealing (`sqa` with one replica) returns one replica per read and its Ising
//!   energy; `replica_energies` equals `energies`;
//! * a D-Wave solver (`dwave-client`) returns Ising energies and, in histogram mode, occurrence
//!   counts; "replicas" for a QBM are consecutive independent reads, stacked by the client.
//!
//! Consumers (the QBM in `qbm-rl`) need nothing else: they take `&dyn Sampler`.

use std::collections::BTreeMap;

use serde::Serialize;
use thiserror::Error;

use crate::error::{IsingError, Result};
use crate::ising::{Ising, check_spin_vector};

/// Draws low-energy samples of an Ising problem. Object-safe; shareable across threads.
pub trait Sampler: Send + Sync {
    /// Samples `problem`. Samplers that can be seeded (simulated annealers) are deterministic in
    /// `seed`: the same problem and seed give the same [`SampleSet`]; hardware ignores it.
    fn sample(&self, problem: &Ising, seed: u64) -> std::result::Result<SampleSet, SamplerError>;

    /// Samples every `(problem, seed)` of `problems`, answers in the same order: what
    /// [`sample`](Sampler::sample) gives for each, whatever the batching. The default samples
    /// them one by one; samplers with a cheaper way (one remote submission for all, threads)
    /// override it. Each problem keeps its own seed, so a batch gives the numbers of the same
    /// calls made one at a time.
    fn sample_batch(
        &self,
        problems: &[(&Ising, u64)],
    ) -> std::result::Result<Vec<SampleSet>, SamplerError> {
        problems
            .iter()
            .map(|&(problem, seed)| self.sample(problem, seed))
            .collect()
    }
}

/// A sampler's failure, whatever the sampler: its name and its own error as the source.
#[derive(Debug, Error)]
#[error("sampler {sampler} failed: {source}")]
pub struct SamplerError {
    sampler: String,
    #[source]
    source: Box<dyn std::error::Error + Send + Sync>,
}

impl SamplerError {
    /// Wraps a sampler's own error.
    pub fn new(
        sampler: impl Into<String>,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> Self {
        SamplerError {
            sampler: sampler.into(),
            source: source.into(),
        }
    }

    /// The failing sampler's name.
    pub fn sampler(&self) -> &str {
        &self.sampler
    }
}

/// What a sampler reports beside the samples.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct SampleInfo {
    /// The sampler's name (`"sqa"`, `"sa"`, a D-Wave solver's name).
    pub sampler: String,
    /// Timings in microseconds, by name (`"anneal"`, or SAPI's `qpu_access_time`, ...).
    pub timing_us: BTreeMap<String, f64>,
    /// A remote problem's id, if any.
    pub problem_id: Option<String>,
    /// For samples unembedded from hardware chains: per physical read, the fraction of chains
    /// that were broken (not all equal). Empty for samplers without chains.
    pub chain_break_fraction: Vec<f64>,
    /// The anneal's final point, whose (replica) Boltzmann distribution the samples
    /// approximate; `None` where the sampler cannot say (hardware, whose effective beta is a
    /// model choice).
    pub final_point: Option<FinalPoint>,
}

/// An anneal's last inverse temperature and transverse field (`gamma = 0` for SA; `beta`
/// infinite for a schedule that ends at `kT = 0`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FinalPoint {
    /// Inverse temperature.
    pub beta: f64,
    /// Transverse field.
    pub gamma: f64,
}

/// Samples of one problem: `reads x replicas x spins` spins in {-1, +1}, read-major, with an
/// energy per read and, optionally, per replica and occurrence counts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampleSet {
    num_replicas: usize,
    num_spins: usize,
    spins: Vec<i8>,
    energies: Vec<f64>,
    replica_energies: Option<Vec<f64>>,
    num_occurrences: Option<Vec<u64>>,
    info: SampleInfo,
}

impl SampleSet {
    /// Builds a sample set from `spins` (`energies.len()` reads of `num_replicas` replicas of
    /// `num_spins` spins each, read-major) and one energy per read.
    ///
    /// ```
    /// use ising_model::SampleSet;
    /// let set = SampleSet::new(2, 3, vec![1, 1, -1, 1, -1, -1], vec![-0.5])?;
    /// assert_eq!(set.replica(0, 1), &[1, -1, -1]);
    /// # Ok::<(), ising_model::IsingError>(())
    /// ```
    pub fn new(
        num_replicas: usize,
        num_spins: usize,
        spins: Vec<i8>,
        energies: Vec<f64>,
    ) -> Result<Self> {
        if num_replicas == 0 {
            return Err(IsingError::InvalidParameter {
                field: "num_replicas".into(),
                requirement: "must be at least 1".into(),
                value: "0".into(),
            });
        }
        check_spin_vector("spins", &spins, energies.len() * num_replicas * num_spins)?;
        Ok(SampleSet {
            num_replicas,
            num_spins,
            spins,
            energies,
            replica_energies: None,
            num_occurrences: None,
            info: SampleInfo::default(),
        })
    }

    /// Adds each replica's Ising energy (`reads x replicas`, read-major).
    pub fn with_replica_energies(mut self, energies: Vec<f64>) -> Result<Self> {
        self.check_len(
            "replica_energies",
            energies.len(),
            self.num_reads() * self.num_replicas,
        )?;
        self.replica_energies = Some(energies);
        Ok(self)
    }

    /// Adds occurrence counts (one per read, as in an aggregated answer), each at least 1.
    pub fn with_occurrences(mut self, counts: Vec<u64>) -> Result<Self> {
        self.check_len("num_occurrences", counts.len(), self.num_reads())?;
        if let Some(index) = counts.iter().position(|&c| c == 0) {
            return Err(IsingError::InvalidParameter {
                field: format!("num_occurrences[{index}]"),
                requirement: "must be at least 1".into(),
                value: "0".into(),
            });
        }
        self.num_occurrences = Some(counts);
        Ok(self)
    }

    /// Attaches the sampler's report.
    pub fn with_info(mut self, info: SampleInfo) -> Self {
        self.info = info;
        self
    }

    fn check_len(&self, what: &str, got: usize, expected: usize) -> Result<()> {
        if got == expected {
            Ok(())
        } else {
            Err(IsingError::LengthMismatch {
                what: what.into(),
                got,
                expected,
            })
        }
    }

    /// Number of reads (rows; with occurrence counts, distinct answers).
    pub fn num_reads(&self) -> usize {
        self.energies.len()
    }

    /// Replicas per read.
    pub fn num_replicas(&self) -> usize {
        self.num_replicas
    }

    /// Spins per replica.
    pub fn num_spins(&self) -> usize {
        self.num_spins
    }

    /// All spins, read-major.
    pub fn spins(&self) -> &[i8] {
        &self.spins
    }

    /// The replica stack of read `r` (`replicas x spins`, replica-major).
    ///
    /// # Panics
    /// If `r >= self.num_reads()`.
    pub fn read(&self, r: usize) -> &[i8] {
        let len = self.num_replicas * self.num_spins;
        &self.spins[r * len..(r + 1) * len]
    }

    /// Replica `l` of read `r`.
    ///
    /// # Panics
    /// If `r` or `l` is out of range.
    pub fn replica(&self, r: usize, l: usize) -> &[i8] {
        assert!(
            l < self.num_replicas,
            "replica {l} of {}",
            self.num_replicas
        );
        &self.read(r)[l * self.num_spins..(l + 1) * self.num_spins]
    }

    /// Iterates over the replica stacks of all reads.
    pub fn reads(&self) -> impl Iterator<Item = &[i8]> {
        self.spins
            .chunks_exact((self.num_replicas * self.num_spins).max(1))
            .take(self.num_reads())
    }

    /// One energy per read (see the module docs for which energy).
    pub fn energies(&self) -> &[f64] {
        &self.energies
    }

    /// Each replica's Ising energy, if the sampler reported them.
    pub fn replica_energies(&self) -> Option<&[f64]> {
        self.replica_energies.as_deref()
    }

    /// Occurrence counts, if the answer was aggregated.
    pub fn num_occurrences(&self) -> Option<&[u64]> {
        self.num_occurrences.as_deref()
    }

    /// How many times read `r` occurred (1 without counts).
    pub fn occurrences(&self, r: usize) -> u64 {
        self.num_occurrences.as_ref().map_or(1, |c| c[r])
    }

    /// Total number of samples, counting occurrences.
    pub fn total_occurrences(&self) -> u64 {
        self.num_occurrences
            .as_ref()
            .map_or(self.num_reads() as u64, |c| c.iter().sum())
    }

    /// The read of lowest energy and that energy; `None` for an empty set.
    pub fn lowest(&self) -> Option<(usize, f64)> {
        self.energies
            .iter()
            .copied()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// The sampler's report.
    pub fn info(&self) -> &SampleInfo {
        &self.info
    }
}

/// Checks a sample set against the problem it claims to sample (spin count).
pub fn check_matches(set: &SampleSet, problem: &Ising) -> Result<()> {
    if set.num_spins() == problem.num_spins() {
        Ok(())
    } else {
        Err(IsingError::LengthMismatch {
            what: "sample set spins".into(),
            got: set.num_spins(),
            expected: problem.num_spins(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Constant;

    impl Sampler for Constant {
        fn sample(
            &self,
            problem: &Ising,
            _seed: u64,
        ) -> std::result::Result<SampleSet, SamplerError> {
            let spins = vec![1i8; problem.num_spins()];
            let energy = problem
                .energy(&spins)
                .map_err(|e| SamplerError::new("constant", e))?;
            SampleSet::new(1, problem.num_spins(), spins, vec![energy])
                .map_err(|e| SamplerError::new("constant", e))
        }
    }

    #[test]
    fn the_trait_is_object_safe_and_errors_keep_their_source() {
        let sampler: &dyn Sampler = &Constant;
        let ising = Ising::new(vec![1.0, 2.0], [(0, 1, -1.0)]).unwrap();
        let set = sampler.sample(&ising, 7).unwrap();
        assert_eq!(set.energies(), &[2.0]);
        check_matches(&set, &ising).unwrap();
        // The default batch is the calls one by one, in order.
        let other = Ising::new(vec![-1.0, 0.5], []).unwrap();
        let batch = sampler.sample_batch(&[(&ising, 1), (&other, 2)]).unwrap();
        assert_eq!(batch.len(), 2);
        assert_eq!(batch[1], sampler.sample(&other, 2).unwrap());
        assert_eq!(batch[1].energies(), &[-0.5]);
        let err = SamplerError::new("sqa", IsingError::NoConvergence("x"));
        assert_eq!(err.sampler(), "sqa");
        assert!(std::error::Error::source(&err).is_some());
        assert!(err.to_string().contains("sqa"));
    }

    #[test]
    fn shapes_are_checked() {
        assert!(matches!(
            SampleSet::new(2, 3, vec![1; 5], vec![0.0]),
            Err(IsingError::LengthMismatch {
                got: 5,
                expected: 6,
                ..
            })
        ));
        assert!(SampleSet::new(0, 3, vec![], vec![]).is_err());
        assert!(SampleSet::new(1, 1, vec![0], vec![0.0]).is_err());
        let set = SampleSet::new(2, 2, vec![1, 1, -1, -1, 1, -1, -1, 1], vec![0.5, -1.0]).unwrap();
        assert!(set.clone().with_replica_energies(vec![0.0; 3]).is_err());
        assert!(set.clone().with_occurrences(vec![1]).is_err());
        assert!(set.clone().with_occurrences(vec![1, 0]).is_err());
        let counted = set.clone().with_occurrences(vec![3, 2]).unwrap();
        assert_eq!(counted.total_occurrences(), 5);
        assert_eq!(set.total_occurrences(), 2);
        assert_eq!(set.lowest(), Some((1, -1.0)));
        assert_eq!(set.replica(1, 0), &[1, -1]);
        assert_eq!(set.reads().count(), 2);
    }
}
