//! Actor-critic agents for continuous actions: one [`ActorCritic`] loop (exploration, replay,
//! update schedule, targets) over a [`Critic`], so that the hybrid actor-critic (a clamped-QBM
//! critic, [`QbmCritic`](crate::QbmCritic)) and DDPG (an MLP critic,
//! [`MlpCritic`](crate::MlpCritic)) differ only in the critic.
//!
//! One update, for a batch of `B` transitions: the target actor proposes `mu'(s')`; the critic
//! learns towards `r + gamma (1 - done) Q'(s', mu'(s'))` (a time-limit truncation is not a
//! terminal); the actor follows `dQ/da` at `(s, mu(s))`, read from the critic before its update
//! (the hybrid agent, as the paper authors' code) or after it (DDPG, as Stable-Baselines3); then
//! both targets move by Polyak averaging with their own factors.

use beamline_envs::Action;
use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::agent::{Agent, Context, Progress};
use crate::error::{Result, check_counts, check_finite, check_fractions, invalid};
use crate::mlp::{Activation, Adam, Mlp};
use crate::replay::{ReplayBuffer, Transition};

/// When the agents learn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum UpdateSchedule {
    /// At the end of each episode, one update per step the episode took (the paper authors'
    /// code), once the random exploration steps are over.
    #[default]
    EpisodeEnd,
    /// One update after every step once the random exploration steps are over (DDPG's way).
    EveryStep,
}

/// Which clock the actor's learning-rate decay runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum LrClock {
    /// Environment steps, as the critic's.
    #[default]
    Steps,
    /// Actor updates (the authors' Keras optimiser: it barely decays).
    Updates,
}

/// What the actor-critic agents share: the actor, exploration, replay, schedules, targets
/// (TOML, unknown keys rejected). Defaults: the paper authors' committed SQA runs (Feb. 2022).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActorCriticConfig {
    /// Hidden layer widths of the actor (ReLU; tanh output). Empty is meant and allowed: a
    /// linear actor `tanh(W s + b)` with no hidden layer, the shape of a linear correction such
    /// as AWAKE's SVD baseline (an ablation of the paper's 400-300 actor, not a mistake).
    pub actor_layers: Vec<usize>,
    /// Actor learning rate (Adam) at the start and at the end of training (linear decay).
    pub actor_lr_start: f64,
    /// Actor learning rate at the end.
    pub actor_lr_end: f64,
    /// The clock of the actor's decay.
    pub actor_lr_clock: LrClock,
    /// Critic learning rate at the start (linear decay over the training's steps).
    pub critic_lr_start: f64,
    /// Critic learning rate at the end.
    pub critic_lr_end: f64,
    /// Discount.
    pub discount: f64,
    /// Polyak factor of the target actor.
    pub tau_actor: f64,
    /// Polyak factor of the target critic.
    pub tau_critic: f64,
    /// Replay capacity.
    pub buffer_size: usize,
    /// Replay batch size.
    pub batch_size: usize,
    /// Draw batches with replacement (the authors' code); otherwise distinct transitions.
    pub with_replacement: bool,
    /// Uniformly random actions for this many first steps.
    pub random_steps: usize,
    /// Gaussian action noise sigma at the start and at the end of training (linear decay).
    pub noise_start: f64,
    /// Noise sigma at the end.
    pub noise_end: f64,
    /// Add the noise to random actions too (the authors' code).
    pub noise_on_random: bool,
    /// Probability of a uniformly random action after the exploration steps, at the start and
    /// at the end (linear decay).
    pub epsilon_start: f64,
    /// Epsilon at the end.
    pub epsilon_end: f64,
    /// The share of training over which the noise and epsilon decay from their start to their
    /// end values, in (0, 1]; they stay at the end values after it (default 1: the whole
    /// training, as the authors' code decays them). The paper's "fraction of training period"
    /// of exploration.
    #[serde(skip_serializing_if = "is_whole_training")]
    pub exploration_fraction: f64,
    /// When updates happen.
    pub updates: UpdateSchedule,
    /// Elementwise clip of the actor's batch gradient (`inf`: none; in JSON, which has no
    /// infinity, `null` reads as `inf`).
    #[serde(deserialize_with = "infinite_if_null")]
    pub actor_grad_clip: f64,
}

/// A number, or `null` (JSON's only way to write the infinite clip) as infinity.
fn infinite_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

impl Default for ActorCriticConfig {
    fn default() -> Self {
        ActorCriticConfig {
            actor_layers: vec![400, 300],
            actor_lr_start: 1e-3,
            actor_lr_end: 5e-5,
            actor_lr_clock: LrClock::Steps,
            critic_lr_start: 1e-3,
            critic_lr_end: 5e-5,
            discount: 0.99,
            tau_actor: 0.01,
            tau_critic: 0.01,
            buffer_size: 1_000_000,
            batch_size: 32,
            with_replacement: true,
            random_steps: 0,
            noise_start: 0.2,
            noise_end: 0.0,
            noise_on_random: true,
            epsilon_start: 0.0,
            epsilon_end: 0.0,
            exploration_fraction: 1.0,
            updates: UpdateSchedule::EpisodeEnd,
            actor_grad_clip: f64::INFINITY,
        }
    }
}

impl ActorCriticConfig {
    /// Every value in range, or an error naming the field and the value.
    pub(crate) fn check(&self) -> Result<()> {
        check_counts(&[
            ("batch_size", self.batch_size),
            ("buffer_size", self.buffer_size),
        ])?;
        if let Some(i) = self.actor_layers.iter().position(|&w| w == 0) {
            return Err(invalid(
                &format!("actor_layers[{i}]"),
                "must be at least 1",
                0,
            ));
        }
        check_fractions(&[
            ("discount", self.discount),
            ("tau_actor", self.tau_actor),
            ("tau_critic", self.tau_critic),
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
        ])?;
        check_finite(
            &[
                ("actor_lr_start", self.actor_lr_start),
                ("actor_lr_end", self.actor_lr_end),
                ("critic_lr_start", self.critic_lr_start),
                ("critic_lr_end", self.critic_lr_end),
                ("noise_start", self.noise_start),
                ("noise_end", self.noise_end),
            ],
            false,
        )?;
        if !(self.exploration_fraction > 0.0 && self.exploration_fraction <= 1.0) {
            return Err(invalid(
                "exploration_fraction",
                "must be in (0, 1]",
                self.exploration_fraction,
            ));
        }
        if self.actor_grad_clip.is_nan() || self.actor_grad_clip <= 0.0 {
            return Err(invalid(
                "actor_grad_clip",
                "must be positive (inf: no clip)",
                self.actor_grad_clip,
            ));
        }
        Ok(())
    }
}

/// Whether an exploration share is the whole training (the default, left out of configs
/// written back so that configs from before the key existed resolve to the same text).
fn is_whole_training(fraction: &f64) -> bool {
    *fraction == 1.0
}

/// The steps of a training of `total` steps over which exploration decays: `fraction` of them,
/// rounded up (exactly `total` for the whole training).
fn exploration_span(fraction: f64, total: usize) -> usize {
    if fraction >= 1.0 {
        total
    } else {
        ((total as f64) * fraction).ceil() as usize
    }
}

/// `x0 -> x_end` linearly over `total` steps, then `x_end` (Keras' `PolynomialDecay` of power 1).
pub fn polynomial_decay(start: f64, end: f64, step: usize, total: usize) -> f64 {
    let progress = (step.min(total) as f64) / (total.max(1) as f64);
    (start - end) * (1.0 - progress) + end
}

/// One batch as the critics see it.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// States, one per transition.
    pub states: Vec<Vec<f64>>,
    /// Actions taken.
    pub actions: Vec<Vec<f64>>,
    /// Rewards.
    pub rewards: Vec<f64>,
    /// Next states.
    pub next_states: Vec<Vec<f64>>,
    /// Terminal flags (truncation is not terminal).
    pub terminals: Vec<bool>,
}

/// The critic half of an actor-critic agent.
pub trait Critic {
    /// The critic's name in errors (`"QBM critic"`).
    fn name(&self) -> &str;

    /// Whether the actor's gradient is read before the critic's update (the hybrid agent) or
    /// after it (DDPG).
    fn actor_gradient_first(&self) -> bool;

    /// One update towards `r + discount (1 - done) Q'(s', next_action)` at learning rate `lr`.
    fn learn(
        &mut self,
        batch: &Batch,
        next_actions: &[Vec<f64>],
        discount: f64,
        lr: f64,
        cx: &mut Context<'_>,
    ) -> Result<()>;

    /// `dQ/da` of the online critic at each `(state, action)`.
    fn action_gradients(
        &mut self,
        states: &[Vec<f64>],
        actions: &[Vec<f64>],
        cx: &mut Context<'_>,
    ) -> Result<Vec<Vec<f64>>>;

    /// Moves the target critic towards the online one.
    fn update_target(&mut self, tau: f64);
}

/// A deterministic policy network `s -> tanh(...)` in `[-1, 1]^dim(A)`, its target and Adam.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Actor {
    online: Mlp,
    target: Mlp,
    adam: Adam,
    /// The batch gradient of the last ascent (one entry per parameter, overwritten by each):
    /// kept so that an update allocates and clears no parameter-sized buffer.
    gradient: Vec<f64>,
}

impl Actor {
    /// A fresh actor (PyTorch's default initialisation), the target a copy.
    pub fn new(
        state_dim: usize,
        action_dim: usize,
        layers: &[usize],
        lr: f64,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        crate::error::check_layers("actor_layers", layers)?;
        let online = Mlp::relu(state_dim, layers, action_dim, Activation::Tanh, rng)?;
        Ok(Actor {
            target: online.clone(),
            adam: Adam::new(online.num_params(), lr),
            gradient: vec![0.0; online.num_params()],
            online,
        })
    }

    /// `mu(s)` for each state (online or target network).
    pub fn actions(&mut self, states: &[Vec<f64>], target: bool) -> Vec<Vec<f64>> {
        let net = if target {
            &mut self.target
        } else {
            &mut self.online
        };
        let dim = net.output_size();
        let input: Vec<f64> = states.iter().flatten().copied().collect();
        net.forward(&input, states.len())
            .chunks_exact(dim)
            .map(<[f64]>::to_vec)
            .collect()
    }

    /// One Adam step up `mean_b dQ/da_b . dmu(s_b)/dtheta` (the loss `-mean Q(s, mu(s))`), the
    /// batch gradient clipped elementwise to `[-clip, clip]`.
    pub fn ascend(&mut self, states: &[Vec<f64>], dq_da: &[Vec<f64>], lr: f64, clip: f64) {
        let n = states.len() as f64;
        let input: Vec<f64> = states.iter().flatten().copied().collect();
        self.online.forward(&input, states.len());
        let output_gradient: Vec<f64> = dq_da.iter().flatten().map(|g| -g / n).collect();
        self.online.backward(&output_gradient, &mut self.gradient);
        self.gradient
            .iter_mut()
            .for_each(|g| *g = g.clamp(-clip, clip));
        self.adam.set_lr(lr);
        self.adam.step(self.online.params_mut(), &self.gradient);
    }

    /// Moves the target towards the online network.
    pub fn update_target(&mut self, tau: f64) {
        self.target.polyak_towards(&self.online, tau);
    }
}

/// An actor-critic agent: an [`Actor`], a [`Critic`], replay, exploration and the update
/// schedule of [`ActorCriticConfig`]. It implements [`Agent`] for continuous actions.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ActorCritic<C> {
    config: ActorCriticConfig,
    actor: Actor,
    critic: C,
    buffer: ReplayBuffer,
    action_dim: usize,
    /// Steps of the current episode (for end-of-episode updates).
    episode_steps: usize,
    updates: usize,
    name: String,
}

impl<C: Critic> ActorCritic<C> {
    /// An agent of `critic` with a fresh actor for `state_dim` observations and `action_dim`
    /// action components in `[-1, 1]`.
    pub fn with_critic(
        config: ActorCriticConfig,
        critic: C,
        state_dim: usize,
        action_dim: usize,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        config.check()?;
        if action_dim == 0 {
            return Err(invalid("action_dim", "must be at least 1", 0));
        }
        let actor = Actor::new(
            state_dim,
            action_dim,
            &config.actor_layers,
            config.actor_lr_start,
            rng,
        )?;
        Ok(ActorCritic {
            name: format!("actor-critic with {}", critic.name()),
            buffer: ReplayBuffer::new(config.buffer_size),
            config,
            actor,
            critic,
            action_dim,
            episode_steps: 0,
            updates: 0,
        })
    }

    /// The critic.
    pub fn critic(&self) -> &C {
        &self.critic
    }

    /// Updates made so far.
    pub fn num_updates(&self) -> usize {
        self.updates
    }

    /// The online actor's action in `state`, no noise.
    pub fn policy(&mut self, state: &[f64]) -> Vec<f64> {
        self.actor.actions(&[state.to_vec()], false).remove(0)
    }

    fn batch(&self, rng: &mut Xoshiro256PlusPlus) -> Result<Batch> {
        let drawn = if self.config.with_replacement {
            self.buffer.sample(self.config.batch_size, rng)
        } else {
            self.buffer.sample_distinct(self.config.batch_size, rng)
        };
        let mut batch = Batch {
            states: Vec::with_capacity(drawn.len()),
            actions: Vec::with_capacity(drawn.len()),
            rewards: Vec::with_capacity(drawn.len()),
            next_states: Vec::with_capacity(drawn.len()),
            terminals: Vec::with_capacity(drawn.len()),
        };
        for t in drawn {
            batch.states.push(t.state.clone());
            batch.actions.push(self.continuous(&t.action)?.to_vec());
            batch.rewards.push(t.reward);
            batch.next_states.push(t.next_state.clone());
            batch.terminals.push(t.terminal);
        }
        Ok(batch)
    }

    fn continuous<'a>(&self, action: &'a Action) -> Result<&'a [f64]> {
        match action {
            Action::Continuous(a) if a.len() == self.action_dim => Ok(a),
            other => Err(invalid(
                "action",
                &format!(
                    "must be {} continuous values for the {}",
                    self.action_dim, self.name
                ),
                format!("{other:?}"),
            )),
        }
    }

    /// One update: critic and actor from a replay batch, then both targets.
    fn update(&mut self, progress: Progress, cx: &mut Context<'_>) -> Result<()> {
        let c = &self.config;
        let critic_lr = polynomial_decay(
            c.critic_lr_start,
            c.critic_lr_end,
            progress.step + 1,
            progress.total,
        );
        let actor_clock = match c.actor_lr_clock {
            LrClock::Steps => progress.step + 1,
            LrClock::Updates => self.updates,
        };
        let actor_lr = polynomial_decay(
            c.actor_lr_start,
            c.actor_lr_end,
            actor_clock,
            progress.total,
        );
        let (discount, clip) = (c.discount, c.actor_grad_clip);
        let batch = self.batch(cx.rng)?;
        let next_actions = self.actor.actions(&batch.next_states, true);
        let proposed = self.actor.actions(&batch.states, false);
        // The hybrid agent reads dQ/da from the critic before its update, DDPG after it.
        let dq_da = if self.critic.actor_gradient_first() {
            let dq_da = self.critic.action_gradients(&batch.states, &proposed, cx)?;
            self.critic
                .learn(&batch, &next_actions, discount, critic_lr, cx)?;
            dq_da
        } else {
            self.critic
                .learn(&batch, &next_actions, discount, critic_lr, cx)?;
            self.critic.action_gradients(&batch.states, &proposed, cx)?
        };
        self.actor.ascend(&batch.states, &dq_da, actor_lr, clip);
        self.critic.update_target(self.config.tau_critic);
        self.actor.update_target(self.config.tau_actor);
        self.updates += 1;
        Ok(())
    }

    fn learning(&self, progress: Progress) -> bool {
        progress.step + 1 > self.config.random_steps
    }
}

/// A standard normal deviate (Box-Muller).
fn gaussian(rng: &mut Xoshiro256PlusPlus) -> f64 {
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

impl<C: Critic> Agent for ActorCritic<C> {
    fn name(&self) -> &str {
        &self.name
    }

    fn act(&mut self, state: &[f64], progress: Progress, cx: &mut Context<'_>) -> Result<Action> {
        let c = &self.config;
        let span = exploration_span(c.exploration_fraction, progress.total);
        let epsilon = polynomial_decay(c.epsilon_start, c.epsilon_end, progress.step, span);
        let sigma = polynomial_decay(c.noise_start, c.noise_end, progress.step, span);
        let u: f64 = cx.rng.random();
        let random = progress.step < c.random_steps || u < epsilon;
        let mut action = if random {
            (0..self.action_dim)
                .map(|_| cx.rng.random_range(-1.0..=1.0))
                .collect()
        } else {
            self.policy(state)
        };
        if !random || self.config.noise_on_random {
            for a in &mut action {
                *a = (*a + sigma * gaussian(cx.rng)).clamp(-1.0, 1.0);
            }
        }
        Ok(Action::Continuous(action))
    }

    fn observe(
        &mut self,
        transition: Transition,
        progress: Progress,
        cx: &mut Context<'_>,
    ) -> Result<()> {
        self.continuous(&transition.action)?;
        self.buffer.push(transition);
        self.episode_steps += 1;
        if self.config.updates == UpdateSchedule::EveryStep && self.learning(progress) {
            self.update(progress, cx)?;
        }
        Ok(())
    }

    fn end_episode(&mut self, progress: Progress, cx: &mut Context<'_>) -> Result<()> {
        let steps = std::mem::take(&mut self.episode_steps);
        if self.config.updates == UpdateSchedule::EpisodeEnd && self.learning(progress) {
            for _ in 0..steps {
                self.update(progress, cx)?;
            }
        }
        Ok(())
    }

    fn greedy(&mut self, state: &[f64], _cx: &mut Context<'_>) -> Result<Action> {
        Ok(Action::Continuous(self.policy(state)))
    }
}

/// DDPG's critic: an MLP on `concat(s, a)`, Adam, mean squared TD error, a target copy.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct MlpCritic {
    online: Mlp,
    target: Mlp,
    adam: Adam,
    state_dim: usize,
}

impl MlpCritic {
    /// `concat(s, a) -> layers (ReLU) -> 1`.
    pub fn new(
        state_dim: usize,
        action_dim: usize,
        layers: &[usize],
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        crate::error::check_layers("layers", layers)?;
        let online = Mlp::relu(state_dim + action_dim, layers, 1, Activation::Identity, rng)?;
        Ok(MlpCritic {
            target: online.clone(),
            adam: Adam::new(online.num_params(), 1e-3),
            online,
            state_dim,
        })
    }

    fn input(states: &[Vec<f64>], actions: &[Vec<f64>]) -> Vec<f64> {
        states
            .iter()
            .zip(actions)
            .flat_map(|(s, a)| s.iter().chain(a).copied())
            .collect()
    }

    /// `Q(s, a)` of the online network for each pair.
    pub fn q_values(&mut self, states: &[Vec<f64>], actions: &[Vec<f64>]) -> Vec<f64> {
        let input = Self::input(states, actions);
        self.online.forward(&input, states.len()).to_vec()
    }
}

impl Critic for MlpCritic {
    fn name(&self) -> &str {
        "MLP critic"
    }

    fn actor_gradient_first(&self) -> bool {
        false
    }

    fn learn(
        &mut self,
        batch: &Batch,
        next_actions: &[Vec<f64>],
        discount: f64,
        lr: f64,
        _cx: &mut Context<'_>,
    ) -> Result<()> {
        let n = batch.states.len();
        let next = Self::input(&batch.next_states, next_actions);
        let next_q = self.target.forward(&next, n).to_vec();
        let targets: Vec<f64> = (0..n)
            .map(|j| {
                let future = if batch.terminals[j] { 0.0 } else { next_q[j] };
                batch.rewards[j] + discount * future
            })
            .collect();
        let q = self.q_values(&batch.states, &batch.actions);
        // Mean squared error: dL/dq = 2 (q - y) / n.
        let output_gradient: Vec<f64> = q
            .iter()
            .zip(&targets)
            .map(|(q, y)| 2.0 * (q - y) / n as f64)
            .collect();
        let mut gradient = vec![0.0; self.online.num_params()];
        self.online.backward(&output_gradient, &mut gradient);
        self.adam.set_lr(lr);
        self.adam.step(self.online.params_mut(), &gradient);
        Ok(())
    }

    fn action_gradients(
        &mut self,
        states: &[Vec<f64>],
        actions: &[Vec<f64>],
        _cx: &mut Context<'_>,
    ) -> Result<Vec<Vec<f64>>> {
        let n = states.len();
        let width = self.online.input_size();
        let input = Self::input(states, actions);
        self.online.forward(&input, n);
        let mut dx = vec![0.0; width * n];
        self.online.input_gradient(&vec![1.0; n], &mut dx);
        Ok(dx
            .chunks_exact(width)
            .map(|column| column[self.state_dim..].to_vec())
            .collect())
    }

    fn update_target(&mut self, tau: f64) {
        self.target.polyak_towards(&self.online, tau);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exploration_decays_over_its_share_of_training_then_stays() {
        // The whole training: exactly the total, so the default changes no number.
        assert_eq!(exploration_span(1.0, 150), 150);
        assert_eq!(exploration_span(0.5, 101), 51);
        assert_eq!(exploration_span(0.1, 7), 1);
        let span = exploration_span(0.4, 50);
        assert_eq!(span, 20);
        assert_eq!(polynomial_decay(0.2, 0.0, 10, span), 0.1);
        assert_eq!(polynomial_decay(0.2, 0.0, 20, span), 0.0);
        assert_eq!(polynomial_decay(0.2, 0.0, 45, span), 0.0);
        for bad in [0.0, -0.1, 1.5, f64::NAN] {
            let config = ActorCriticConfig {
                exploration_fraction: bad,
                ..ActorCriticConfig::default()
            };
            let err = config.check().unwrap_err().to_string();
            assert!(err.contains("exploration_fraction"), "{bad}: {err}");
        }
        // Left out of a config written back while it is the default.
        let text = toml::to_string(&ActorCriticConfig::default()).unwrap();
        assert!(!text.contains("exploration_fraction"), "{text}");
        let config = ActorCriticConfig {
            exploration_fraction: 0.5,
            ..ActorCriticConfig::default()
        };
        assert!(
            toml::to_string(&config)
                .unwrap()
                .contains("exploration_fraction = 0.5")
        );
    }
}
