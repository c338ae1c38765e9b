//! FERL Q-learning: the Q-function is the negative free energy of a clamped QBM.

use beamline_envs::Action;
use ising_model::Sampler;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::agent::{Agent, Context, Progress, discrete};
use crate::error::{Result, check_counts, check_finite, check_fractions, invalid};
use crate::free_energy::{FreeEnergyPoint, LogBase, PointSource};
use crate::qbm::{ClampedQbm, CouplingPattern, QModel, QValue, QbmLayout};
use crate::replay::{
    ReplayBuffer, Transition, epsilon_greedy, linear_schedule, linspace_at, paper_code_epsilon,
};

/// How the target QBM starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TargetInit {
    /// A copy of the online QBM (DQN's way).
    #[default]
    Copy,
    /// Its own random weights, drawn after the online QBM's (the paper's code).
    Independent,
}

/// The shape of the epsilon and learning-rate schedules over a training of `T` steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Schedules {
    /// Epsilon linear from start to end over `exploration_fraction * T` steps (reached at that
    /// step), the learning rate linear over `T` steps (reached at step `T`, one past the last).
    #[default]
    Linear,
    /// The paper code's numpy arrays indexed by the step: epsilon `linspace(start, end,
    /// int(exploration_fraction * T))` then `end`; the learning rate `linspace(lr_start, lr_end,
    /// T)`. Both reach their end values exactly, epsilon earlier than `Linear`'s.
    NumpyLinspace,
}

/// When the action of the next step is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum NextAction {
    /// At the start of the next step, after this step's update and target update.
    #[default]
    AfterUpdate,
    /// Right after the environment step, before the update, with this step's epsilon and the
    /// QBM as it was (the paper's code); a new episode's first action is chosen at its start.
    BeforeUpdate,
}

/// Settings of a FERL agent (TOML, unknown keys rejected). Defaults: `configs/study-a.toml`'s
/// self-consistent QBM (`free-energy-of-negated`, natural logs) with the paper authors' tuned
/// hyperparameters, weights in `[-10, 10]`, terminals bootstrapped as in the paper's runs;
/// `configs/study-a-paper-code.toml`
/// switches on every mechanism of the authors' code (`q_model`, `bootstrap_terminal`,
/// `weight_scale`, `target_init`, `schedules`, `entropy_log`, `next_action`). The free energy's
/// point is the sampler's final one unless `free_energy_beta`/`_gamma` override it: with the
/// paper code's SA (to `kT = 0`) set [`with_paper_beta`](Self::with_paper_beta).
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
    /// Where the free energy is evaluated: `sampler` (the anneal's final point, default) or
    /// `override` (`free_energy_beta` and `free_energy_gamma`; needed on hardware, and the paper
    /// code's beta = 0.746 after an SA schedule that ends colder).
    pub free_energy_point: PointSource,
    /// The free energy's inverse temperature: the override, or (with `sampler`) a statement
    /// that is checked against the sampler's final beta.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub free_energy_beta: Option<f64>,
    /// The transverse field of the free energy's replica Hamiltonian (SA: 0), as
    /// `free_energy_beta`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub free_energy_gamma: Option<f64>,
    /// Learn a constant added to every Q-value (`Q = Q_model + b`, `b += lr * td_error`). The
    /// `minus-free-energy` model needs it for negative returns such as TT24's: its `Q = -F(H)`
    /// is never below `S / beta >= 0` (an Ising energy without offset has a minimum <= 0). The
    /// negated models reach negative values by themselves.
    pub learn_offset: bool,
    /// What is sampled and which free energy is Q (see [`QModel`]; the paper's code:
    /// `negated-sampling`).
    pub q_model: QModel,
    /// The logarithm of the entropy (the paper's code: `ten`).
    pub entropy_log: LogBase,
    /// How the target QBM starts (the paper's code: `independent`).
    pub target_init: TargetInit,
    /// The schedules' shape (the paper's code: `numpy-linspace`).
    pub schedules: Schedules,
    /// When the next action is chosen (the paper's code: `before-update`).
    pub next_action: NextAction,
}

impl Default for FerlConfig {
    fn default() -> Self {
        FerlConfig {
            cell_rows: 1,
            cell_cols: 2,
            pattern: CouplingPattern::Shores,
            weight_scale: 10.0,
            lr_start: 0.04778,
            lr_end: 0.000201,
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
            bootstrap_terminal: true,
            clip: 10.0,
            free_energy_point: PointSource::Sampler,
            free_energy_beta: None,
            free_energy_gamma: None,
            learn_offset: false,
            q_model: QModel::FreeEnergyOfNegated,
            entropy_log: LogBase::Natural,
            target_init: TargetInit::Copy,
            schedules: Schedules::NumpyLinspace,
            next_action: NextAction::AfterUpdate,
        }
    }
}

impl FerlConfig {
    /// These settings with the free energy at the paper code's `beta = 0.746`, `Gamma = 0`: the
    /// override its SA schedule (to `kT = 0`) needs.
    pub fn with_paper_beta(self) -> Self {
        FerlConfig {
            free_energy_point: PointSource::Override,
            free_energy_beta: Some(0.746),
            free_energy_gamma: Some(0.0),
            ..self
        }
    }

    fn check(&self) -> Result<()> {
        check_fractions(&[
            ("discount", self.discount),
            ("exploration_fraction", self.exploration_fraction),
            ("tau", self.tau),
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
        ])?;
        check_finite(
            &[
                ("lr_start", self.lr_start),
                ("lr_end", self.lr_end),
                ("clip", self.clip),
            ],
            false,
        )?;
        if let Some(gamma) = self.free_energy_gamma {
            check_finite(&[("free_energy_gamma", gamma)], false)?;
        }
        if let Some(beta) = self.free_energy_beta {
            check_finite(&[("free_energy_beta", beta)], true)?;
        }
        check_counts(&[
            ("batch_size", self.batch_size),
            ("target_update_every", self.target_update_every),
            ("buffer_size", self.buffer_size),
        ])
    }
}

/// A FERL Q-learning agent for discrete actions; it implements [`Agent`] (train it with a
/// [`Trainer`](crate::Trainer)).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct FerlAgent {
    config: FerlConfig,
    online: ClampedQbm,
    target: ClampedQbm,
    offset: f64,
    target_offset: f64,
    num_actions: usize,
    buffer: ReplayBuffer,
    /// The next step's action, when chosen before the update.
    chosen: Option<usize>,
}

const NAME: &str = "FERL";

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
        let online = ClampedQbm::random(layout.clone(), config.weight_scale, rng)?;
        let target = match config.target_init {
            TargetInit::Copy => online.clone(),
            TargetInit::Independent => ClampedQbm::random(layout, config.weight_scale, rng)?,
        };
        Ok(FerlAgent {
            target,
            online,
            buffer: ReplayBuffer::new(config.buffer_size),
            config,
            num_actions,
            offset: 0.0,
            target_offset: 0.0,
            chosen: None,
        })
    }

    /// The online QBM.
    pub fn qbm(&self) -> &ClampedQbm {
        &self.online
    }

    /// The target QBM.
    pub fn target_qbm(&self) -> &ClampedQbm {
        &self.target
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

    /// Where its free energies are evaluated.
    pub fn free_energy_point(&self) -> FreeEnergyPoint {
        FreeEnergyPoint {
            source: self.config.free_energy_point,
            beta: self.config.free_energy_beta,
            gamma: self.config.free_energy_gamma,
        }
    }

    /// Q-values of `inputs` (visible units and anneal seeds) from `qbm`, in one sampler batch.
    fn evaluate(
        &self,
        qbm: &ClampedQbm,
        inputs: &[(Vec<f64>, u64)],
        sampler: &dyn Sampler,
    ) -> Result<Vec<QValue>> {
        let c = &self.config;
        let point = self.free_energy_point();
        qbm.q_values(inputs, sampler, point, c.q_model, c.entropy_log)
    }

    /// Every action's visible units in `state`, each with a seed from `rng`.
    fn action_inputs(&self, state: &[f64], rng: &mut Xoshiro256PlusPlus) -> Vec<(Vec<f64>, u64)> {
        (0..self.num_actions)
            .map(|a| (self.visible(state, a), rng.random()))
            .collect()
    }

    /// Q-values of every action in `state`, from the QBM the configuration reads them from.
    pub fn q_values(
        &self,
        state: &[f64],
        sampler: &dyn Sampler,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Vec<f64>> {
        let (qbm, offset) = self.reader();
        let inputs = self.action_inputs(state, rng);
        let values = self.evaluate(qbm, &inputs, sampler)?;
        Ok(values.iter().map(|v| v.q + offset).collect())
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

    /// Epsilon and learning rate at step `t` of `total`.
    fn schedules(&self, t: usize, total: usize) -> (f64, f64) {
        let c = &self.config;
        match c.schedules {
            Schedules::Linear => (
                linear_schedule(
                    c.epsilon_start,
                    c.epsilon_end,
                    c.exploration_fraction,
                    t,
                    total,
                ),
                linear_schedule(c.lr_start, c.lr_end, 1.0, t, total),
            ),
            Schedules::NumpyLinspace => (
                paper_code_epsilon(
                    c.epsilon_start,
                    c.epsilon_end,
                    c.exploration_fraction,
                    t,
                    total,
                ),
                linspace_at(c.lr_start, c.lr_end, total, t),
            ),
        }
    }

    /// An epsilon-greedy action in `state`.
    fn explore(&self, state: &[f64], epsilon: f64, cx: &mut Context<'_>) -> Result<usize> {
        let sampler = cx.sampler(NAME)?;
        epsilon_greedy(epsilon, self.num_actions, cx.rng, |rng| {
            self.greedy_action(state, sampler, rng)
        })
    }

    /// One TD update over a batch of replay (or the latest transition).
    fn learn(&mut self, lr: f64, cx: &mut Context<'_>) -> Result<()> {
        let batch: Vec<Transition> = if self.config.replay {
            self.buffer
                .sample_distinct(self.config.batch_size, cx.rng)
                .into_iter()
                .cloned()
                .collect()
        } else {
            self.buffer.last().cloned().into_iter().collect()
        };
        let sampler = cx.sampler(NAME)?;
        if self.config.q_from_target {
            // Every Q-value of the update comes from the target QBM, which the update does not
            // change: the whole batch goes to the sampler at once, the seeds drawn in the order
            // of the one-by-one update (per transition: current, then each next action).
            let mut inputs = Vec::new();
            let mut bootstraps = Vec::with_capacity(batch.len());
            for t in &batch {
                inputs.push((
                    self.visible(&t.state, self.index(&t.action)?),
                    cx.rng.random(),
                ));
                let bootstrap = self.bootstraps(t);
                if bootstrap {
                    inputs.extend(self.action_inputs(&t.next_state, cx.rng));
                }
                bootstraps.push(bootstrap);
            }
            let values = self.evaluate(&self.target, &inputs, sampler)?;
            let mut values = values.into_iter();
            for (t, bootstrap) in batch.iter().zip(bootstraps) {
                let current = values.next().ok_or_else(short_batch)?;
                let next: Vec<QValue> = if bootstrap {
                    values.by_ref().take(self.num_actions).collect()
                } else {
                    Vec::new()
                };
                self.td_step(t, &current, &next, lr)?;
            }
        } else {
            for t in &batch {
                let (qbm, _) = self.reader();
                let current_input = [(
                    self.visible(&t.state, self.index(&t.action)?),
                    cx.rng.random(),
                )];
                let current = self.evaluate(qbm, &current_input, sampler)?.remove(0);
                let next = if self.bootstraps(t) {
                    let inputs = self.action_inputs(&t.next_state, cx.rng);
                    self.evaluate(&self.target, &inputs, sampler)?
                } else {
                    Vec::new()
                };
                self.td_step(t, &current, &next, lr)?;
            }
        }
        Ok(())
    }

    fn index(&self, action: &Action) -> Result<usize> {
        discrete(action, NAME, self.num_actions)
    }

    /// Whether the TD target of `t` bootstraps from its next state.
    fn bootstraps(&self, t: &Transition) -> bool {
        !t.terminal || self.config.bootstrap_terminal
    }

    /// The TD update of one transition from its current Q-value and the target's Q-values of
    /// the next state's actions (none: not bootstrapped).
    fn td_step(
        &mut self,
        t: &Transition,
        current: &QValue,
        next: &[QValue],
        lr: f64,
    ) -> Result<()> {
        let (_, current_offset) = self.reader();
        let future = if next.is_empty() {
            0.0
        } else {
            next.iter()
                .map(|q| q.q + self.target_offset)
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let td_error = t.reward + self.config.discount * future - (current.q + current_offset);
        let visible = self.visible(&t.state, self.index(&t.action)?);
        self.online
            .td_update(&visible, &current.estimate, td_error, lr, self.config.clip);
        if self.config.learn_offset {
            self.offset += (lr * td_error).clamp(-self.config.clip, self.config.clip);
        }
        Ok(())
    }
}

fn short_batch() -> crate::RlError {
    invalid(
        "sample batch",
        "must hold a sample set per problem",
        "fewer",
    )
}

impl Agent for FerlAgent {
    fn name(&self) -> &str {
        NAME
    }

    fn act(&mut self, state: &[f64], progress: Progress, cx: &mut Context<'_>) -> Result<Action> {
        let action = match self.chosen.take() {
            Some(a) => a,
            None => {
                let (epsilon, _) = self.schedules(progress.step, progress.total);
                self.explore(state, epsilon, cx)?
            }
        };
        Ok(Action::Discrete(action))
    }

    fn observe(
        &mut self,
        transition: Transition,
        progress: Progress,
        cx: &mut Context<'_>,
    ) -> Result<()> {
        self.index(&transition.action)?;
        let (epsilon, lr) = self.schedules(progress.step, progress.total);
        let goes_on = !(transition.terminal || transition.truncated);
        let next = (self.config.next_action == NextAction::BeforeUpdate && goes_on)
            .then(|| transition.next_state.clone());
        self.buffer.push(transition);
        if let Some(next) = next {
            self.chosen = Some(self.explore(&next, epsilon, cx)?);
        }
        self.learn(lr, cx)?;
        if (progress.step + 1).is_multiple_of(self.config.target_update_every) {
            self.target.polyak_towards(&self.online, self.config.tau);
            self.target_offset =
                (1.0 - self.config.tau) * self.target_offset + self.config.tau * self.offset;
        }
        Ok(())
    }

    fn greedy(&mut self, state: &[f64], cx: &mut Context<'_>) -> Result<Action> {
        let sampler = cx.sampler(NAME)?;
        Ok(Action::Discrete(
            self.greedy_action(state, sampler, cx.rng)?,
        ))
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use beamline_envs::{Env, Tt24};
    use ising_model::{Ising, SampleSet, SamplerError};
    use sqa::{AnnealParameters, Annealer};
    use std::sync::Mutex;

    /// The paper code's annealer, recording every problem it is given.
    struct Recording {
        inner: Annealer,
        problems: Mutex<Vec<Ising>>,
    }

    impl Recording {
        fn new() -> Self {
            let mut params = AnnealParameters::paper_ferl_simulated_annealing();
            params.steps = 20;
            params.num_reads = 4;
            Recording {
                inner: Annealer::new(params).unwrap(),
                problems: Mutex::new(Vec::new()),
            }
        }

        fn problems(&self) -> Vec<Ising> {
            self.problems.lock().unwrap().clone()
        }
    }

    impl Sampler for Recording {
        fn sample(
            &self,
            problem: &Ising,
            seed: u64,
        ) -> std::result::Result<SampleSet, SamplerError> {
            self.problems.lock().unwrap().push(problem.clone());
            self.inner.sample(problem, seed)
        }
    }

    /// TT24 with every episode starting at observation -0.75: one kick from there neither
    /// reaches the objective nor loses the beam.
    struct FixedStart(Tt24);

    impl Env for FixedStart {
        fn observation_space(&self) -> beamline_envs::Space {
            self.0.observation_space()
        }
        fn action_space(&self) -> beamline_envs::Space {
            self.0.action_space()
        }
        fn reset(&mut self, _: &mut Xoshiro256PlusPlus) -> beamline_envs::Result<Vec<f64>> {
            self.0.reset_to_observation(-0.75)
        }
        fn step(
            &mut self,
            action: &beamline_envs::Action,
        ) -> beamline_envs::Result<beamline_envs::Step> {
            self.0.step(action)
        }
        fn current_reward(&self) -> beamline_envs::Result<f64> {
            self.0.current_reward()
        }
    }

    fn agent(config: FerlConfig, seed: u64) -> (FerlAgent, Xoshiro256PlusPlus) {
        let mut rng = agent_rng(seed, 0);
        let config = config.with_paper_beta();
        (FerlAgent::new(config, 1, 2, &mut rng).unwrap(), rng)
    }

    #[test]
    fn the_target_starts_as_a_copy_or_with_its_own_weights() {
        let (copy, _) = agent(FerlConfig::default(), 3);
        assert_eq!(copy.target_qbm(), copy.qbm());
        let independent = FerlConfig {
            target_init: TargetInit::Independent,
            weight_scale: 5.0,
            ..FerlConfig::default()
        };
        let (own, _) = agent(independent, 3);
        // The online QBM is drawn first either way (same seed, same scale): only the target
        // differs.
        let (copy5, _) = agent(
            FerlConfig {
                weight_scale: 5.0,
                ..FerlConfig::default()
            },
            3,
        );
        assert_eq!(own.qbm(), copy5.qbm());
        assert_ne!(own.target_qbm().weights(), own.qbm().weights());
        // weight_scale bounds both: uniform in [-5, 5], so (52 weights) some beyond 4 (the chance
        // of none is 0.8^52 ~ 1e-5 per QBM).
        for qbm in [own.qbm(), own.target_qbm()] {
            assert!(qbm.weights().iter().all(|w| w.abs() <= 5.0));
            assert!(qbm.weights().iter().any(|w| w.abs() > 4.0));
        }
    }

    #[test]
    fn the_agent_follows_the_schedule_shape_it_is_given() {
        // T = 10: numpy-linspace epsilon reaches 0 at step int(7.66) - 1 = 6 and the learning
        // rate its end value at the last step; the linear shapes are still on their way there.
        let numpy = FerlConfig {
            schedules: Schedules::NumpyLinspace,
            ..FerlConfig::default()
        };
        let (with_arrays, _) = agent(numpy.clone(), 1);
        assert_eq!(with_arrays.schedules(0, 10), (1.0, numpy.lr_start));
        assert_eq!(with_arrays.schedules(6, 10).0, 0.0);
        assert_eq!(with_arrays.schedules(9, 10).1, numpy.lr_end);
        let linear = FerlConfig {
            schedules: Schedules::Linear,
            ..numpy
        };
        let (with_lines, _) = agent(linear.clone(), 1);
        assert!(with_lines.schedules(6, 10).0 > 0.1);
        assert!(with_lines.schedules(9, 10).1 > linear.lr_end);
    }

    #[test]
    fn terminal_transitions_bootstrap_only_when_asked() {
        let terminal = Transition {
            state: vec![0.5],
            action: Action::Discrete(1),
            reward: -20.0,
            next_state: vec![0.4],
            terminal: true,
            truncated: false,
        };
        for (bootstrap, anneals) in [(false, 1), (true, 3)] {
            let config = FerlConfig {
                bootstrap_terminal: bootstrap,
                ..FerlConfig::default()
            };
            let (mut agent, mut rng) = agent(config, 5);
            agent.buffer.push(terminal.clone());
            let recording = Recording::new();
            let sampler = crate::CountingSampler::new(&recording);
            agent
                .learn(0.01, &mut Context::new(Some(&sampler), &mut rng))
                .unwrap();
            assert_eq!(sampler.calls(), anneals);
            // The future Q-values are read at the next state (visible 0.4) from the target.
            let problems = recording.problems();
            if bootstrap {
                let expected = agent
                    .target
                    .sampled_problem(&[0.4, -1.0], agent.config.q_model)
                    .unwrap();
                assert_eq!(problems[1], expected);
            }
        }
    }

    #[test]
    fn the_next_action_is_chosen_before_or_after_the_update() {
        // Greedy throughout, one transition per update. Calls, after the first action's two:
        // after-update: learn (current, two next), then the next action's two from the updated
        // target; before-update: the next action's two from the target as it was, then learn,
        // whose two next-state calls see that same target and problem.
        for next_action in [NextAction::AfterUpdate, NextAction::BeforeUpdate] {
            let config = FerlConfig {
                epsilon_start: 0.0,
                epsilon_end: 0.0,
                replay: false,
                next_action,
                ..FerlConfig::default()
            };
            let (mut agent, mut rng) = agent(config, 7);
            let mut env = FixedStart(Tt24::paper().unwrap());
            let sampler = Recording::new();
            crate::Trainer::new(&mut env, 2)
                .with_sampler(&sampler)
                .train(&mut agent, &mut rng, &mut ())
                .unwrap();
            let p = sampler.problems();
            assert!(p.len() >= 2 + 3 + 2, "{}", p.len());
            match next_action {
                NextAction::BeforeUpdate => {
                    assert!(!p[..2].contains(&p[2]), "the next state's, not the first's");
                    assert_eq!(&p[2..4], &p[5..7]);
                }
                NextAction::AfterUpdate => {
                    // Right after the first choice comes the update: its current Q is one of
                    // the two problems just sampled; the next choice sees the updated target.
                    assert!(p[..2].contains(&p[2]));
                    assert_ne!(&p[3..5], &p[5..7]);
                }
            }
        }
    }
}
