//! [`DWaveSampler`]: an [`ising_model::Sampler`] on a SAPI solver, so that every agent and
//! study can run on a QPU (or on the local server) instead of the built-in annealer.
//!
//! Each call embeds the logical problem (the identity when it already lies on the solver's
//! graph, a native placement with chains of one qubit when it is numbered on a Chimera lattice
//! the solver's Chimera, Pegasus or Zephyr graph can host, otherwise the heuristic; embeddings
//! are cached per logical graph), submits it, waits, and unembeds by majority vote. Energies
//! are recomputed on the logical problem.
//!
//! **Replicas.** A QPU returns one classical state per read. For a QBM that asks for `N_r`
//! replicas per read, `N_r` *consecutive independent reads* (raw answer mode) are stacked as
//! the replicas of one read, as the paper's code did on hardware: they are not Trotter slices of
//! one path, and their mutual coupling is unknown. The energy of a stacked read is the mean of
//! its replica energies (the classical part of `H_eff`). With `stack_by_energy` the reads are
//! sorted by energy first, so that a stack holds reads of neighbouring energy rank, as dimod's
//! `samples()` handed them to the paper's code.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::Duration;

use ising_model::topology::{Chimera, HardwareGraph, Topology};
use ising_model::{Ising, SampleInfo, SampleSet, Sampler, SamplerError};
use serde::{Deserialize, Serialize};

use crate::client::{Client, Job, decode_answer};
use crate::codec::{Answer, ProblemType};
use crate::embedding::{
    ChainStrength, EmbedParameters, EmbeddedProblem, Embedding, EmbeddingError, find_embedding,
};
use crate::error::{ClientError, Result};
use crate::solver::{SolverDescription, SolverFilter};

/// How a [`DWaveSampler`] samples, as written in a study's config (unknown keys rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DWaveSamplerConfig {
    /// Solver name or JSON filter; absent: the client configuration's solver.
    #[serde(default)]
    pub solver: Option<String>,
    /// Reads (replica stacks) per call.
    pub num_reads: usize,
    /// Consecutive raw reads stacked as the replicas of one read.
    #[serde(default = "one")]
    pub replicas: usize,
    /// `raw` or `histogram`; default raw (histogram answers lose the read order that stacking
    /// needs, so they require `replicas = 1`).
    #[serde(default)]
    pub answer_mode: AnswerMode,
    /// Annealing time in microseconds; absent: the solver's default.
    #[serde(default)]
    pub annealing_time: Option<f64>,
    /// Let the solver scale h and J into its ranges (SAPI's `auto_scale`, default true). With
    /// `false` the sampler scales the embedded problem into the ranges itself when needed.
    #[serde(default = "yes")]
    pub auto_scale: bool,
    /// Chain strength; absent: uniform torque compensation with prefactor 1.414.
    #[serde(default)]
    pub chain_strength: Option<f64>,
    /// Seed of the embedding heuristic.
    #[serde(default)]
    pub embedding_seed: u64,
    /// Overall deadline of one call in seconds; absent: the client's `polling_timeout`.
    #[serde(default)]
    pub deadline_s: Option<f64>,
    /// The Chimera lattice `[m, n, t]` the problems' variables are numbered on (a QBM's hidden
    /// units are: the studies set it from their layout). With it a problem is placed natively
    /// (chains of one qubit) on Chimera, Pegasus and Zephyr solvers alike; without it only
    /// problems numbered as the solver's own Chimera, or as a one-row block, are.
    #[serde(default)]
    pub problem_chimera: Option<[usize; 3]>,
    /// Sort each call's reads by energy, lowest first, before stacking them as replicas, as
    /// the paper's code did on hardware (dimod's `samples()` order); default: read order.
    #[serde(default)]
    pub stack_by_energy: bool,
}

fn one() -> usize {
    1
}

fn yes() -> bool {
    true
}

/// SAPI's answer modes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AnswerMode {
    /// One row per read, in read order.
    #[default]
    Raw,
    /// Unique rows with occurrence counts, by increasing energy.
    Histogram,
}

/// A logical graph: number of variables and its edges.
type GraphKey = (usize, Vec<(usize, usize)>);

/// A SAPI solver as an [`ising_model::Sampler`].
pub struct DWaveSampler {
    client: Client,
    solver: SolverDescription,
    graph: HardwareGraph,
    config: DWaveSamplerConfig,
    embeddings: Mutex<HashMap<GraphKey, Embedding>>,
    runtime: tokio::runtime::Runtime,
}

impl std::fmt::Debug for DWaveSampler {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DWaveSampler")
            .field("solver", &self.solver.identity.to_string())
            .field("config", &self.config)
            .finish_non_exhaustive()
    }
}

impl DWaveSampler {
    /// Connects: selects the solver (blocking; call it outside an async runtime).
    pub fn connect(client: Client, config: DWaveSamplerConfig) -> Result<Self> {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| ClientError::Config {
                field: "runtime".into(),
                detail: e.to_string(),
            })?;
        let filter = match &config.solver {
            Some(text) => SolverFilter::parse(text)?,
            None => client.config().solver.clone(),
        };
        let solver = runtime.block_on(client.select_solver(&filter))?;
        Self::with_solver(client, solver, config, runtime)
    }

    fn with_solver(
        client: Client,
        solver: SolverDescription,
        config: DWaveSamplerConfig,
        runtime: tokio::runtime::Runtime,
    ) -> Result<Self> {
        let invalid = |field: &str, detail: &str| ClientError::Config {
            field: format!("dwave.{field}"),
            detail: detail.into(),
        };
        if config.num_reads == 0 {
            return Err(invalid("num_reads", "must be at least 1"));
        }
        if config.replicas == 0 {
            return Err(invalid("replicas", "must be at least 1"));
        }
        if config.replicas > 1 && config.answer_mode == AnswerMode::Histogram {
            return Err(invalid(
                "answer_mode",
                "histogram answers cannot be stacked as replicas; use raw with replicas > 1",
            ));
        }
        if config.stack_by_energy && config.answer_mode == AnswerMode::Histogram {
            return Err(invalid(
                "stack_by_energy",
                "sorts raw reads before stacking; histogram answers are sorted by SAPI already",
            ));
        }
        if let Some([m, n, t]) = config.problem_chimera {
            Chimera::new(m, n, t).map_err(|e| invalid("problem_chimera", &e.to_string()))?;
        }
        let graph = solver.working_graph()?;
        Ok(DWaveSampler {
            client,
            solver,
            graph,
            config,
            embeddings: Mutex::new(HashMap::new()),
            runtime,
        })
    }

    /// The solver in use.
    pub fn solver(&self) -> &SolverDescription {
        &self.solver
    }

    /// Samples from an async context.
    pub async fn sample_async(&self, problem: &Ising, seed: u64) -> Result<SampleSet> {
        let mut sets = self.sample_batch_async(&[(problem, seed)]).await?;
        Ok(sets.remove(0))
    }

    /// Samples every `(problem, seed)` from an async context in one SAPI submission (one POST
    /// of all the problems, one polling loop), answers in the same order.
    pub async fn sample_batch_async(&self, problems: &[(&Ising, u64)]) -> Result<Vec<SampleSet>> {
        let mut embedded = Vec::with_capacity(problems.len());
        let mut jobs = Vec::with_capacity(problems.len());
        for &(problem, seed) in problems {
            let (e, job) = self.job(problem, seed)?;
            embedded.push(e);
            jobs.push(job);
        }
        if jobs.is_empty() {
            return Ok(Vec::new());
        }
        let deadline = self.config.deadline_s.map(Duration::from_secs_f64);
        let statuses = self
            .client
            .submit(&self.solver, &jobs)
            .await?
            .into_iter()
            .collect::<Result<Vec<_>>>()?;
        let ids: Vec<String> = statuses.iter().map(|s| s.id.clone()).collect();
        let values = self.client.wait(statuses, deadline).await;
        let mut sets = Vec::with_capacity(problems.len());
        for (((problem, _), embedded), (value, id)) in problems
            .iter()
            .zip(&embedded)
            .zip(values.into_iter().zip(ids))
        {
            let answer = decode_answer(&value?, ProblemType::Ising)?;
            let set = self.sample_set(problem, embedded, &answer)?;
            let mut info = set.info().clone();
            info.problem_id = Some(id);
            sets.push(set.with_info(info));
        }
        Ok(sets)
    }

    /// The embedded problem of `problem` and the SAPI job that samples it.
    fn job(&self, problem: &Ising, seed: u64) -> Result<(EmbeddedProblem, Job)> {
        let embedded = EmbeddedProblem::new(
            problem,
            self.embedding(problem)?,
            &self.graph,
            match self.config.chain_strength {
                Some(s) => ChainStrength::Fixed(s),
                None => ChainStrength::default(),
            },
        )
        .map_err(embedding_error)?;
        let physical = if self.config.auto_scale {
            embedded.physical().clone()
        } else {
            let props = &self.solver.properties;
            embedded
                .scaled_into(
                    props.h_range.unwrap_or([-1.0, 1.0]),
                    props.j_range.unwrap_or([-1.0, 1.0]),
                )
                .0
        };
        let reads = self.config.num_reads * self.config.replicas;
        let mut job = Job::new(physical).param("num_reads", reads).param(
            "answer_mode",
            match self.config.answer_mode {
                AnswerMode::Raw => "raw",
                AnswerMode::Histogram => "histogram",
            },
        );
        if !self.config.auto_scale {
            job = job.param("auto_scale", false);
        }
        if let Some(t) = self.config.annealing_time {
            job = job.param("annealing_time", t);
        }
        if self.solver.properties.parameters.contains_key("x_seed") {
            job = job.param("x_seed", seed);
        }
        Ok((embedded, job))
    }

    /// The embedding this sampler uses for `problem`'s graph (cached per graph): the identity
    /// on Chimera hardware, a native Chimera placement in Pegasus or Zephyr where the problem
    /// is numbered as Chimera and the working graph allows, otherwise the seeded heuristic.
    pub fn embedding(&self, problem: &Ising) -> Result<Embedding> {
        let key = (
            problem.num_spins(),
            problem
                .couplings()
                .iter()
                .map(|c| (c.i, c.j))
                .collect::<Vec<_>>(),
        );
        if let Some(found) = self
            .embeddings
            .lock()
            .ok()
            .and_then(|m| m.get(&key).cloned())
        {
            return Ok(found);
        }
        let embedding = Embedding::identity(problem, &self.graph)
            .or_else(|_| self.native_embedding(problem))
            .or_else(|_| {
                let params = EmbedParameters {
                    seed: self.config.embedding_seed,
                    ..EmbedParameters::default()
                };
                find_embedding(problem, &self.graph, &params)
            })
            .map_err(embedding_error)?;
        if let Ok(mut cache) = self.embeddings.lock() {
            cache.insert(key, embedding.clone());
        }
        Ok(embedding)
    }

    /// A Chimera-numbered problem placed on the solver's lattice with chains of one qubit.
    fn native_embedding(&self, problem: &Ising) -> std::result::Result<Embedding, EmbeddingError> {
        let topology = self.graph.topology();
        let source = match self.config.problem_chimera {
            Some([m, n, t]) => Chimera::new(m, n, t)?,
            // The paper's one-row QBM layouts are numbered alike in every Chimera with as many
            // columns, so the lattice's own numbering serves them.
            None => match topology {
                Topology::Chimera(c) => c,
                Topology::Pegasus(p) => p.nice_chimera(),
                Topology::Zephyr(z) => z.chimera(),
            },
        };
        match topology {
            Topology::Chimera(c) => {
                Embedding::chimera_in_chimera(problem, &source, &c, &self.graph)
            }
            Topology::Pegasus(p) => {
                Embedding::chimera_in_pegasus(problem, &source, &p, &self.graph)
            }
            Topology::Zephyr(z) => Embedding::chimera_in_zephyr(problem, &source, &z, &self.graph),
        }
    }

    fn sample_set(
        &self,
        problem: &Ising,
        embedded: &EmbeddedProblem,
        answer: &Answer,
    ) -> Result<SampleSet> {
        let logical = embedded.unembed(answer).map_err(embedding_error)?;
        let n = problem.num_spins();
        let replicas = self.config.replicas;
        let rows = answer.num_solutions();
        let stacks = if replicas > 1 { rows / replicas } else { rows };
        let mut reads: Vec<(f64, &[i8])> = logical
            .spins
            .chunks(n.max(1))
            .take(rows)
            .map(|s| problem.energy(s).map(|e| (e, s)))
            .collect::<std::result::Result<_, _>>()?;
        if self.config.stack_by_energy {
            // Stable: equal energies keep their read order.
            reads.sort_by(|a, b| a.0.total_cmp(&b.0));
        }
        reads.truncate(stacks * replicas);
        let spins: Vec<i8> = reads.iter().flat_map(|(_, s)| s.iter().copied()).collect();
        let replica_energies: Vec<f64> = reads.iter().map(|(e, _)| *e).collect();
        let energies: Vec<f64> = replica_energies
            .chunks(replicas)
            .map(|e| e.iter().sum::<f64>() / replicas as f64)
            .collect();
        let info = SampleInfo {
            sampler: self.solver.name().to_string(),
            timing_us: answer.timing.clone(),
            problem_id: None,
            chain_break_fraction: logical.chain_break_fraction,
            final_point: None,
        };
        let mut set = SampleSet::new(replicas, n, spins, energies)?
            .with_replica_energies(replica_energies)?;
        if self.config.answer_mode == AnswerMode::Histogram {
            set = set.with_occurrences(answer.num_occurrences.clone())?;
        }
        Ok(set.with_info(info))
    }
}

fn embedding_error(e: crate::embedding::EmbeddingError) -> ClientError {
    ClientError::ProblemStructure {
        solver: "(embedding)".into(),
        detail: e.to_string(),
    }
}

impl Sampler for DWaveSampler {
    /// The blocking adapter: runs [`DWaveSampler::sample_async`] on the sampler's own runtime.
    /// `seed` reaches the solver as `x_seed` only where the solver lists that parameter (the
    /// local server does; hardware does not, and ignores seeds).
    fn sample(&self, problem: &Ising, seed: u64) -> std::result::Result<SampleSet, SamplerError> {
        if tokio::runtime::Handle::try_current().is_ok() {
            return Err(SamplerError::new(
                self.solver.name(),
                "the blocking Sampler adapter was called inside an async runtime; use sample_async",
            ));
        }
        self.runtime
            .block_on(self.sample_async(problem, seed))
            .map_err(|e| SamplerError::new(self.solver.name(), e))
    }

    /// The whole batch in one SAPI submission (a FERL update's Q-values: one round trip instead
    /// of one per Q-value).
    fn sample_batch(
        &self,
        problems: &[(&Ising, u64)],
    ) -> std::result::Result<Vec<SampleSet>, SamplerError> {
        if tokio::runtime::Handle::try_current().is_ok() {
            return Err(SamplerError::new(
                self.solver.name(),
                "the blocking Sampler adapter was called inside an async runtime; use \
                 sample_batch_async",
            ));
        }
        self.runtime
            .block_on(self.sample_batch_async(problems))
            .map_err(|e| SamplerError::new(self.solver.name(), e))
    }
}
