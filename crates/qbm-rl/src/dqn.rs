//! DQN with Stable-Baselines3's semantics: an MLP Q-network, Adam, Huber loss, replay, a
//! target network updated by Polyak averaging every `target_update_interval` steps, a linear
//! epsilon schedule, `learning_starts` and `train_freq`, gradient norm clipping.

use beamline_envs::Action;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::agent::{Agent, Context, Progress, discrete};
use crate::error::{Result, check_counts, check_finite, check_fractions, invalid};
use crate::ferl::argmax;
use crate::mlp::{Activation, Adam, Mlp};
use crate::replay::{ReplayBuffer, Transition, epsilon_greedy, linear_schedule};

/// Settings of a DQN agent (TOML, unknown keys rejected). Defaults: the paper authors' code.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DqnConfig {
    /// Hidden layer widths (ReLU).
    pub layers: Vec<usize>,
    /// Adam learning rate.
    pub lr: f64,
    /// Discount.
    pub discount: f64,
    /// Polyak factor of the target update.
    pub tau: f64,
    /// Target update every this many environment steps.
    pub target_update_interval: usize,
    /// Replay batch size.
    pub batch_size: usize,
    /// Replay capacity (1 with batch 1: no replay, the latest transition only).
    pub buffer_size: usize,
    /// Steps before learning starts.
    pub learning_starts: usize,
    /// Learn every this many steps.
    pub train_freq: usize,
    /// Exploration: epsilon over this fraction of training.
    pub exploration_fraction: f64,
    /// Initial epsilon.
    pub epsilon_start: f64,
    /// Final epsilon.
    pub epsilon_end: f64,
    /// Gradient norm clip.
    pub max_grad_norm: f64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            layers: vec![8, 8],
            lr: 0.0286,
            discount: 0.759,
            tau: 1.3e-4,
            target_update_interval: 30,
            batch_size: 80,
            buffer_size: 10_000,
            learning_starts: 0,
            train_freq: 1,
            exploration_fraction: 0.989,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            max_grad_norm: 10.0,
        }
    }
}

impl DqnConfig {
    /// Every value in range, or an error naming the field and the value.
    fn check(&self) -> Result<()> {
        check_counts(&[
            ("batch_size", self.batch_size),
            ("buffer_size", self.buffer_size),
            ("train_freq", self.train_freq),
            ("target_update_interval", self.target_update_interval),
        ])?;
        if let Some(i) = self.layers.iter().position(|&w| w == 0) {
            return Err(invalid(&format!("layers[{i}]"), "must be at least 1", 0));
        }
        check_fractions(&[
            ("discount", self.discount),
            ("tau", self.tau),
            ("exploration_fraction", self.exploration_fraction),
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
        ])?;
        check_finite(
            &[("lr", self.lr), ("max_grad_norm", self.max_grad_norm)],
            true,
        )
    }
}

/// A DQN agent for discrete actions; it implements [`Agent`] (train it with a
/// [`Trainer`](crate::Trainer)).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct DqnAgent {
    config: DqnConfig,
    q: Mlp,
    target: Mlp,
    adam: Adam,
    num_actions: usize,
    buffer: ReplayBuffer,
}

const NAME: &str = "DQN";

impl DqnAgent {
    /// A fresh agent.
    pub fn new(
        config: DqnConfig,
        state_dim: usize,
        num_actions: usize,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        config.check()?;
        if num_actions < 2 {
            return Err(invalid("num_actions", "must be at least 2", num_actions));
        }
        crate::error::check_layers("layers", &config.layers)?;
        let q = Mlp::relu(
            state_dim,
            &config.layers,
            num_actions,
            Activation::Identity,
            rng,
        )?;
        let adam = Adam::new(q.num_params(), config.lr);
        Ok(DqnAgent {
            target: q.clone(),
            q,
            adam,
            buffer: ReplayBuffer::new(config.buffer_size),
            config,
            num_actions,
        })
    }

    /// Number of weights and biases of the Q-network.
    pub fn num_params(&self) -> usize {
        self.q.num_params()
    }

    /// The greedy action.
    pub fn greedy_action(&mut self, state: &[f64]) -> usize {
        argmax(self.q.forward(state, 1))
    }

    /// One gradient step on the Huber loss of a batch.
    fn learn(&mut self, rng: &mut Xoshiro256PlusPlus) -> Result<()> {
        let batch = self.buffer.sample(self.config.batch_size, rng);
        let (n, dim) = (batch.len(), self.q.input_size());
        let next: Vec<f64> = batch
            .iter()
            .flat_map(|t| t.next_state.iter().copied())
            .collect();
        let next_q = self.target.forward(&next, n).to_vec();
        let targets: Vec<f64> = batch
            .iter()
            .zip(next_q.chunks_exact(self.num_actions))
            .map(|(t, q)| {
                t.reward
                    + if t.terminal {
                        0.0
                    } else {
                        self.config.discount * q.iter().copied().fold(f64::NEG_INFINITY, f64::max)
                    }
            })
            .collect();
        let states: Vec<f64> = batch.iter().flat_map(|t| t.state.iter().copied()).collect();
        debug_assert_eq!(states.len(), n * dim);
        let q = self.q.forward(&states, n).to_vec();
        // Huber loss (delta 1), mean over the batch: dL/dq = clip(q - target, -1, 1) / n.
        let mut output_gradient = vec![0.0; q.len()];
        for (k, (t, target)) in batch.iter().zip(&targets).enumerate() {
            let i = k * self.num_actions + discrete(&t.action, NAME, self.num_actions)?;
            output_gradient[i] = (q[i] - target).clamp(-1.0, 1.0) / n as f64;
        }
        let mut gradient = vec![0.0; self.q.num_params()];
        self.q.backward(&output_gradient, &mut gradient);
        let norm = gradient.iter().map(|g| g * g).sum::<f64>().sqrt();
        if norm > self.config.max_grad_norm {
            let scale = self.config.max_grad_norm / norm;
            gradient.iter_mut().for_each(|g| *g *= scale);
        }
        self.adam.step(self.q.params_mut(), &gradient);
        Ok(())
    }
}

impl Agent for DqnAgent {
    fn name(&self) -> &str {
        NAME
    }

    fn act(&mut self, state: &[f64], progress: Progress, cx: &mut Context<'_>) -> Result<Action> {
        let c = &self.config;
        let epsilon = linear_schedule(
            c.epsilon_start,
            c.epsilon_end,
            c.exploration_fraction,
            progress.step,
            progress.total,
        );
        let n = self.num_actions;
        let action = epsilon_greedy(epsilon, n, cx.rng, |_| Ok(self.greedy_action(state)))?;
        Ok(Action::Discrete(action))
    }

    fn observe(
        &mut self,
        transition: Transition,
        progress: Progress,
        cx: &mut Context<'_>,
    ) -> Result<()> {
        discrete(&transition.action, NAME, self.num_actions)?;
        self.buffer.push(transition);
        let t = progress.step + 1;
        if t > self.config.learning_starts && t.is_multiple_of(self.config.train_freq) {
            self.learn(cx.rng)?;
        }
        if t.is_multiple_of(self.config.target_update_interval) {
            self.target.polyak_towards(&self.q, self.config.tau);
        }
        Ok(())
    }

    fn greedy(&mut self, state: &[f64], _cx: &mut Context<'_>) -> Result<Action> {
        Ok(Action::Discrete(self.greedy_action(state)))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn bad_settings_are_refused_by_name() {
        let bad: [(&str, DqnConfig); 6] = [
            (
                "lr",
                DqnConfig {
                    lr: f64::NAN,
                    ..Default::default()
                },
            ),
            (
                "lr",
                DqnConfig {
                    lr: 0.0,
                    ..Default::default()
                },
            ),
            (
                "max_grad_norm",
                DqnConfig {
                    max_grad_norm: f64::INFINITY,
                    ..Default::default()
                },
            ),
            (
                "epsilon_start",
                DqnConfig {
                    epsilon_start: 5.0,
                    ..Default::default()
                },
            ),
            (
                "layers[1]",
                DqnConfig {
                    layers: vec![8, 0],
                    ..Default::default()
                },
            ),
            (
                "buffer_size",
                DqnConfig {
                    buffer_size: 0,
                    ..Default::default()
                },
            ),
        ];
        for (field, config) in bad {
            let mut rng = crate::agent_rng(1, 0);
            let err = DqnAgent::new(config, 1, 2, &mut rng)
                .unwrap_err()
                .to_string();
            assert!(err.contains(field), "{field}: {err}");
        }
        assert!(DqnAgent::new(DqnConfig::default(), 1, 2, &mut crate::agent_rng(1, 0)).is_ok());
    }
}
