//! FERL Q-learning: the Q-function is the negative free energy of a clamped QBM.

use beamline_envs::Env;
use ising_model::Sampler;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};
use crate::free_energy::FreeEnergy;
use crate::qbm::{ClampedQbm, CouplingPattern, QbmLayout};
use crate::replay::{Interaction, ReplayBuffer, Transition, epsilon_greedy, linear_schedule};

/// Settings of a FERL agent (TOML, unknown keys rejected). Defaults: the paper authors' tuned
/// set as their code computes it, except `lr_start` (0.005 instead of 0.0478) and
/// `learn_offset`, which this self-consistent QBM needs (see `configs/study-a.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FerlConfig {
    /// Chimera unit-cell rows of the hidden graph.
    pub cell_rows: usize,
    /// Chimera unit-cell columns.
    pub cell_cols: usize,
    /// How visible units couple to hidden ones.
    pub pattern: CouplingPattern,
    /// Initial weights uniform in `[-scale, scale]`.
    pub weight_scale: f64,
    /// Learning rate at the start and the end (linear over training).
    pub lr_start: f64,
    /// Learning rate at the end of training.
    pub lr_end: f64,
    /// Discount.
    pub discount: f64,
    /// Exploration: epsilon from `epsilon_start` to `epsilon_end` over this fraction of training.
    pub exploration_fraction: f64,
    /// Initial epsilon.
    pub epsilon_start: f64,
    /// Final epsilon.
    pub epsilon_end: f64,
    /// Polyak factor of the target QBM update.
    pub tau: f64,
    /// Target update every this many steps.
    pub target_update_every: usize,
    /// Experience replay (batches of distinct transitions, uniformly drawn, as the paper's
    /// code) or the latest transition only.
    pub replay: bool,
    /// Replay capacity.
    pub buffer_size: usize,
    /// Replay batch size.
    pub batch_size: usize,
    /// Read every Q-value (action choice, current and next) from the target QBM, as the
    /// paper's code does; otherwise action choice and current Q from the online QBM.
    pub q_from_target: bool,
    /// Bootstrap from terminal states too (the paper's code ignored the terminal flag).
    pub bootstrap_terminal: bool,
    /// Per-weight update clip.
    pub clip: f64,
    /// The inverse temperature of the free energy.
    pub free_energy_beta: f64,
    /// The transverse field of the free energy's replica Hamiltonian (0 for SA).
    pub free_energy_gamma: f64,
    /// Learn a constant added to every Q-value (`Q = -F + b`, `b += lr * td_error`). Without it
    /// Q is never below `S / beta >= 0` (the minimum of an Ising energy without offset is <= 0),
    /// so negative returns, as TT24's, cannot be represented; the paper's code escaped this only
    /// by sampling a different Hamiltonian (its QUBO) than the one its free energy evaluates.
    pub learn_offset: bool,
    /// Sample the QUBO with the weights' coefficients, as the paper's code did, while
    /// evaluating this QBM's Hamiltonian (see `ClampedQbm::paper_code_free_energy`).
    pub paper_code_sampling: bool,
}

impl Default for FerlConfig {
    fn default() -> Self {
        FerlConfig {
            cell_rows: 1,
            cell_cols: 2,
            pattern: CouplingPattern::Shores,
            weight_scale: 1.0,
            lr_start: 0.005,
            lr_end: 0.0002,
            discount: 0.756,
            exploration_fraction: 0.766,
            epsilon_start: 1.0,
            epsilon_end: 0.0,
            tau: 0.4008,
            target_update_every: 1,
            replay: true,
            buffer_size: 10_000,
            batch_size: 32,
            q_from_target: true,
            bootstrap_terminal: false,
            clip: 10.0,
            free_energy_beta: 0.746,
            free_energy_gamma: 0.0,
            learn_offset: true,
            paper_code_sampling: false,
        }
    }
}

impl FerlConfig {
    fn check(&self) -> Result<()> {
        for (field, v) in [
            ("discount", self.discount),
            ("exploration_fraction", self.exploration_fraction),
            ("tau", self.tau),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(invalid(field, "must be in [0, 1]", v));
            }
        }
        if !(self.free_energy_beta.is_finite() && self.free_energy_beta > 0.0) {
            return Err(invalid(
                "free_energy_beta",
                "must be positive and finite",
                self.free_energy_beta,
            ));
        }
        for (field, v) in [
            ("batch_size", self.batch_size),
            ("target_update_every", self.target_update_every),
            ("buffer_size", self.buffer_size),
        ] {
            if v == 0 {
                return Err(invalid(field, "must be at least 1", 0));
            }
        }
        Ok(())
    }
}

/// A FERL Q-learning agent for discrete actions.
#[derive(Debug, Clone)]
pub struct FerlAgent {
    config: FerlConfig,
    online: ClampedQbm,
    target: ClampedQbm,
    offset: f64,
    target_offset: f64,
    num_actions: usize,
}

/// What training reports.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrainingLog {
    /// Environment steps taken.
    pub steps: usize,
    /// Episodes finished.
    pub episodes: usize,
    /// Sampler calls (anneals) made.
    pub anneals: usize,
}

impl FerlAgent {
    /// A fresh agent for `state_dim` observations and `num_actions` discrete actions (encoded as
    /// one visible unit from -1 to +1).
    pub fn new(
        config: FerlConfig,
        state_dim: usize,
        num_actions: usize,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        config.check()?;
        if num_actions < 2 {
            return Err(invalid("num_actions", "must be at least 2", num_actions));
        }
        let layout = QbmLayout::chimera(
            config.cell_rows,
            config.cell_cols,
            state_dim,
            1,
            config.pattern,
        )?;
        let online = ClampedQbm::random(layout, config.weight_scale, rng)?;
        Ok(FerlAgent {
            target: online.clone(),
            online,
            config,
            num_actions,
            offset: 0.0,
            target_offset: 0.0,
        })
    }

    /// The online QBM.
    pub fn qbm(&self) -> &ClampedQbm {
        &self.online
    }

    fn visible(&self, state: &[f64], action: usize) -> Vec<f64> {
        let mut v = state.to_vec();
        v.push(-1.0 + 2.0 * action as f64 / (self.num_actions - 1) as f64);
        v
    }

    /// The QBM and offset that Q-values for actions and current estimates are read from.
    fn reader(&self) -> (&ClampedQbm, f64) {
        if self.config.q_from_target {
            (&self.target, self.target_offset)
        } else {
            (&self.online, self.offset)
        }
    }

    fn point(&self) -> (f64, f64) {
        (self.config.free_energy_beta, self.config.free_energy_gamma)
    }

    fn evaluate(
        &self,
        qbm: &ClampedQbm,
        state: &[f64],
        action: usize,
        sampler: &dyn Sampler,
        seed: u64,
    ) -> Result<FreeEnergy> {
        let visible = self.visible(state, action);
        if self.config.paper_code_sampling {
            qbm.paper_code_free_energy(&visible, sampler, seed, self.point())
        } else {
            qbm.free_energy(&visible, sampler, seed, self.point())
        }
    }

    /// Q-values of every action in `state`, from the QBM the configuration reads them from.
    pub fn q_values(
        &self,
        state: &[f64],
        sampler: &dyn Sampler,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Vec<f64>> {
        let (qbm, offset) = self.reader();
        (0..self.num_actions)
            .map(|a| Ok(self.evaluate(qbm, state, a, sampler, rng.random())?.q() + offset))
            .collect()
    }

    /// The greedy action (ties to the lowest index).
    pub fn greedy_action(
        &self,
        state: &[f64],
        sampler: &dyn Sampler,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<usize> {
        let q = self.q_values(state, sampler, rng)?;
        Ok(argmax(&q))
    }

    /// Trains for `steps` environment steps.
    pub fn train(
        &mut self,
        env: &mut dyn Env,
        sampler: &dyn Sampler,
        steps: usize,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<TrainingLog> {
        let mut log = TrainingLog::default();
        let mut buffer = ReplayBuffer::new(self.config.buffer_size);
        let mut interaction = Interaction::default();
        for t in 0..steps {
            let c = &self.config;
            let epsilon = linear_schedule(
                c.epsilon_start,
                c.epsilon_end,
                c.exploration_fraction,
                t,
                steps,
            );
            interaction.step(env, &mut buffer, rng, |s, rng| {
                epsilon_greedy(epsilon, self.num_actions, rng, |rng| {
                    log.anneals += self.num_actions;
                    self.greedy_action(s, sampler, rng)
                })
            })?;
            let lr = linear_schedule(self.config.lr_start, self.config.lr_end, 1.0, t, steps);
            log.anneals += self.learn(&buffer, sampler, lr, rng)?;
            if (t + 1) % self.config.target_update_every == 0 {
                self.target.polyak_towards(&self.online, self.config.tau);
                self.target_offset =
                    (1.0 - self.config.tau) * self.target_offset + self.config.tau * self.offset;
            }
            log.steps += 1;
        }
        log.episodes = interaction.episodes;
        Ok(log)
    }

    /// One TD update over a batch (or the latest transition); returns the anneals made.
    fn learn(
        &mut self,
        buffer: &ReplayBuffer,
        sampler: &dyn Sampler,
        lr: f64,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<usize> {
        let batch: Vec<Transition> = if self.config.replay {
            buffer
                .sample_distinct(self.config.batch_size, rng)
                .into_iter()
                .cloned()
                .collect()
        } else {
            buffer.last().cloned().into_iter().collect()
        };
        let mut anneals = 0;
        for t in &batch {
            let (current_qbm, current_offset) = self.reader();
            let current = self.evaluate(current_qbm, &t.state, t.action, sampler, rng.random())?;
            anneals += 1;
            let future = if t.terminal && !self.config.bootstrap_terminal {
                0.0
            } else {
                let mut best = f64::NEG_INFINITY;
                for a in 0..self.num_actions {
                    let q = self
                        .evaluate(&self.target, &t.next_state, a, sampler, rng.random())?
                        .q();
                    best = best.max(q + self.target_offset);
                    anneals += 1;
                }
                best
            };
            let td_error =
                t.reward + self.config.discount * future - (current.q() + current_offset);
            let visible = self.visible(&t.state, t.action);
            self.online
                .td_update(&visible, &current, td_error, lr, self.config.clip);
            if self.config.learn_offset {
                self.offset += (lr * td_error).clamp(-self.config.clip, self.config.clip);
            }
        }
        Ok(anneals)
    }
}

/// Index of the largest value (ties to the lowest index; NaN never wins).
pub fn argmax(values: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate() {
        if v > values[best] {
            best = i;
        }
    }
    best
}

/// A reproducible stream for an agent from a study seed and a run index.
pub fn agent_rng(seed: u64, run: u64) -> Xoshiro256PlusPlus {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    for _ in 0..run {
        rng.jump();
    }
    rng
}
