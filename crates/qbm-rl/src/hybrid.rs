//! The paper's hybrid actor-critic (a classical actor, a clamped-QBM critic) and its classical
//! twin DDPG, as [`ActorCritic`] agents that differ only in the critic.

use ising_model::Sampler;
use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::actor_critic::{ActorCritic, ActorCriticConfig, Batch, Critic, MlpCritic};
use crate::agent::Context;
use crate::error::{Result, check_finite};
use crate::free_energy::{FreeEnergyPoint, LogBase, PointSource};
use crate::qbm::{ClampedQbm, CouplingPattern, QModel, QValue, QbmLayout};

/// How the actor gets `dQ/da` from the QBM critic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ActionGradient {
    /// The envelope gradient `sum_j w_ij <h_j>` from one anneal per sample
    /// ([`ClampedQbm::q_action_gradient`]).
    #[default]
    Analytic,
    /// Central differences of Q in each action component: `2 dim(A)` anneals per sample.
    FiniteDifference,
}

/// Settings of the QBM critic (TOML, unknown keys rejected). Defaults: the authors' committed
/// SQA runs (3 x 3 cells, weights uniform in [-1, 1], per-weight clip 1, analytic `dQ/da`), on
/// the self-consistent free energy of the sampled (negated) problem.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QbmCriticConfig {
    /// Chimera unit-cell rows of the hidden graph.
    pub cell_rows: usize,
    /// Chimera unit-cell columns.
    pub cell_cols: usize,
    /// How visible units couple to hidden ones (the authors': every state input to every
    /// cell's state shore, every action input to every action shore).
    pub pattern: CouplingPattern,
    /// Initial weights uniform in `[-scale, scale]`.
    pub weight_scale: f64,
    /// Per-weight clip of each update step.
    pub clip: f64,
    /// What is sampled and which free energy is Q.
    pub q_model: QModel,
    /// The entropy's logarithm (the authors' code: `ten`).
    pub entropy_log: LogBase,
    /// Where the free energy is evaluated (see [`FreeEnergyPoint`]).
    pub free_energy_point: PointSource,
    /// The free energy's inverse temperature (override, or a checked statement).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub free_energy_beta: Option<f64>,
    /// The free energy's transverse field (override, or a checked statement).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub free_energy_gamma: Option<f64>,
    /// How the actor's `dQ/da` is computed.
    pub action_gradient: ActionGradient,
    /// The step of the finite differences, in action units.
    pub fd_epsilon: f64,
}

impl Default for QbmCriticConfig {
    fn default() -> Self {
        QbmCriticConfig {
            cell_rows: 3,
            cell_cols: 3,
            pattern: CouplingPattern::Shores,
            weight_scale: 1.0,
            clip: 1.0,
            q_model: QModel::FreeEnergyOfNegated,
            entropy_log: LogBase::Natural,
            free_energy_point: PointSource::Sampler,
            free_energy_beta: None,
            free_energy_gamma: None,
            action_gradient: ActionGradient::Analytic,
            fd_epsilon: 0.05,
        }
    }
}

impl QbmCriticConfig {
    fn check(&self) -> Result<()> {
        check_finite(
            &[("weight_scale", self.weight_scale), ("clip", self.clip)],
            false,
        )?;
        check_finite(&[("fd_epsilon", self.fd_epsilon)], true)?;
        for (field, value) in [
            ("free_energy_beta", self.free_energy_beta),
            ("free_energy_gamma", self.free_energy_gamma),
        ] {
            if let Some(v) = value {
                check_finite(&[(field, v)], field == "free_energy_beta")?;
            }
        }
        Ok(())
    }

    /// Where the critic's free energies are evaluated.
    pub fn point(&self) -> FreeEnergyPoint {
        FreeEnergyPoint {
            source: self.free_energy_point,
            beta: self.free_energy_beta,
            gamma: self.free_energy_gamma,
        }
    }
}

/// The hybrid agent's critic: `Q(s, a)` is the free energy of a clamped QBM whose visible units
/// are the state and the action, estimated from the sampler's anneals.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct QbmCritic {
    config: QbmCriticConfig,
    online: ClampedQbm,
    target: ClampedQbm,
    state_dim: usize,
}

const QBM_CRITIC: &str = "QBM critic";

impl QbmCritic {
    /// A fresh critic; the target starts as a copy.
    pub fn new(
        config: QbmCriticConfig,
        state_dim: usize,
        action_dim: usize,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        config.check()?;
        let layout = QbmLayout::chimera(
            config.cell_rows,
            config.cell_cols,
            state_dim,
            action_dim,
            config.pattern,
        )?;
        let online = ClampedQbm::random(layout, config.weight_scale, rng)?;
        Ok(QbmCritic {
            target: online.clone(),
            online,
            config,
            state_dim,
        })
    }

    /// The online QBM.
    pub fn qbm(&self) -> &ClampedQbm {
        &self.online
    }

    fn visible(state: &[f64], action: &[f64]) -> Vec<f64> {
        state.iter().chain(action).copied().collect()
    }

    fn evaluate(
        &self,
        target: bool,
        visibles: Vec<Vec<f64>>,
        sampler: &dyn Sampler,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Vec<QValue>> {
        let qbm = if target { &self.target } else { &self.online };
        let inputs: Vec<(Vec<f64>, u64)> =
            visibles.into_iter().map(|v| (v, rng.random())).collect();
        let c = &self.config;
        qbm.q_values(&inputs, sampler, c.point(), c.q_model, c.entropy_log)
    }

    /// `Q(s, a)` of the online QBM for each pair, one anneal each.
    pub fn q_values(
        &self,
        states: &[Vec<f64>],
        actions: &[Vec<f64>],
        cx: &mut Context<'_>,
    ) -> Result<Vec<f64>> {
        let sampler = cx.sampler(QBM_CRITIC)?;
        let visibles = states
            .iter()
            .zip(actions)
            .map(|(s, a)| Self::visible(s, a))
            .collect();
        Ok(self
            .evaluate(false, visibles, sampler, cx.rng)?
            .into_iter()
            .map(|q| q.q)
            .collect())
    }
}

impl Critic for QbmCritic {
    fn name(&self) -> &str {
        QBM_CRITIC
    }

    fn actor_gradient_first(&self) -> bool {
        true
    }

    /// Sample by sample, as the authors' code: `Q(s_j, a_j)` from a fresh anneal of the online
    /// QBM (which earlier samples have already moved), the TD target from the target QBM at
    /// `(s'_j, mu'(s'_j))` (one batch of anneals: the target does not change here; none for a
    /// terminal), and `w += lr * td_error * dQ/dw`, each step clipped.
    fn learn(
        &mut self,
        batch: &Batch,
        next_actions: &[Vec<f64>],
        discount: f64,
        lr: f64,
        cx: &mut Context<'_>,
    ) -> Result<()> {
        let sampler = cx.sampler(QBM_CRITIC)?;
        let bootstrapped: Vec<usize> = (0..batch.states.len())
            .filter(|&j| !batch.terminals[j])
            .collect();
        let next_visibles = bootstrapped
            .iter()
            .map(|&j| Self::visible(&batch.next_states[j], &next_actions[j]))
            .collect();
        let next_q = self.evaluate(true, next_visibles, sampler, cx.rng)?;
        let mut future = vec![0.0; batch.states.len()];
        for (&j, q) in bootstrapped.iter().zip(&next_q) {
            future[j] = q.q;
        }
        for (j, future) in future.iter().enumerate() {
            let visible = Self::visible(&batch.states[j], &batch.actions[j]);
            let current = self
                .evaluate(false, vec![visible.clone()], sampler, cx.rng)?
                .remove(0);
            let td_error = batch.rewards[j] + discount * future - current.q;
            self.online
                .td_update(&visible, &current.estimate, td_error, lr, self.config.clip);
        }
        Ok(())
    }

    fn action_gradients(
        &mut self,
        states: &[Vec<f64>],
        actions: &[Vec<f64>],
        cx: &mut Context<'_>,
    ) -> Result<Vec<Vec<f64>>> {
        let sampler = cx.sampler(QBM_CRITIC)?;
        match self.config.action_gradient {
            ActionGradient::Analytic => {
                let visibles = states
                    .iter()
                    .zip(actions)
                    .map(|(s, a)| Self::visible(s, a))
                    .collect();
                let values = self.evaluate(false, visibles, sampler, cx.rng)?;
                Ok(values
                    .iter()
                    .map(|q| self.online.q_action_gradient(&q.estimate))
                    .collect())
            }
            ActionGradient::FiniteDifference => {
                let eps = self.config.fd_epsilon;
                let dim = actions.first().map_or(0, Vec::len);
                let mut visibles = Vec::with_capacity(2 * dim * states.len());
                for (s, a) in states.iter().zip(actions) {
                    for k in 0..dim {
                        for sign in [1.0, -1.0] {
                            let mut shifted = a.clone();
                            shifted[k] += sign * eps;
                            visibles.push(Self::visible(s, &shifted));
                        }
                    }
                }
                let values = self.evaluate(false, visibles, sampler, cx.rng)?;
                Ok(values
                    .chunks_exact(2 * dim.max(1))
                    .map(|pairs| {
                        pairs
                            .chunks_exact(2)
                            .map(|pm| (pm[0].q - pm[1].q) / (2.0 * eps))
                            .collect()
                    })
                    .collect())
            }
        }
    }

    fn update_target(&mut self, tau: f64) {
        self.target.polyak_towards(&self.online, tau);
    }
}

impl QbmCritic {
    /// State inputs of the critic.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }

    /// Where its free energies are evaluated.
    pub fn free_energy_point(&self) -> FreeEnergyPoint {
        self.config.point()
    }
}

/// Settings of the hybrid actor-critic: `[hybrid.agent]` (the actor-critic loop) and
/// `[hybrid.critic]` (the QBM).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct HybridConfig {
    /// Actor, exploration, replay, schedules, targets.
    pub agent: ActorCriticConfig,
    /// The QBM critic.
    pub critic: QbmCriticConfig,
}

/// Settings of DDPG: `[ddpg.agent]` and `[ddpg.critic]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DdpgConfig {
    /// Actor, exploration, replay, schedules, targets.
    pub agent: ActorCriticConfig,
    /// The MLP critic.
    pub critic: MlpCriticConfig,
}

impl Default for DdpgConfig {
    fn default() -> Self {
        DdpgConfig {
            agent: ActorCriticConfig {
                // The authors' classical DDPG kept its learning rates constant.
                actor_lr_end: 1e-3,
                critic_lr_end: 1e-3,
                ..ActorCriticConfig::default()
            },
            critic: MlpCriticConfig::default(),
        }
    }
}

/// DDPG's critic network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MlpCriticConfig {
    /// Hidden layer widths (ReLU) on `concat(s, a)`.
    pub layers: Vec<usize>,
}

impl Default for MlpCriticConfig {
    fn default() -> Self {
        MlpCriticConfig {
            layers: vec![400, 300],
        }
    }
}

/// The hybrid actor-critic: a classical actor with a clamped-QBM critic.
pub type HybridActorCritic = ActorCritic<QbmCritic>;

/// DDPG: the same actor-critic with an MLP critic.
pub type Ddpg = ActorCritic<MlpCritic>;

impl ActorCritic<QbmCritic> {
    /// A fresh hybrid agent (actor first, then the critic, from `rng`).
    pub fn hybrid(
        config: HybridConfig,
        state_dim: usize,
        action_dim: usize,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        config.agent.check()?;
        let mut actor_rng = rng.clone();
        rng.jump();
        let critic = QbmCritic::new(config.critic, state_dim, action_dim, rng)?;
        ActorCritic::with_critic(config.agent, critic, state_dim, action_dim, &mut actor_rng)
    }
}

impl ActorCritic<MlpCritic> {
    /// A fresh DDPG agent.
    pub fn ddpg(
        config: DdpgConfig,
        state_dim: usize,
        action_dim: usize,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        config.agent.check()?;
        let mut actor_rng = rng.clone();
        rng.jump();
        let critic = MlpCritic::new(state_dim, action_dim, &config.critic.layers, rng)?;
        ActorCritic::with_critic(config.agent, critic, state_dim, action_dim, &mut actor_rng)
    }
}
