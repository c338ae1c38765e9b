//! TT24-T4 target steering: one dipole, one BPM, one target (1-D, two discrete actions).
//!
//! Physics (linear optics from `data/tt24_t4_target_steering_twiss.csv`): a dipole kick
//! angle `theta` (rad) moves the beam at the BPM by `R12_bpm theta` and at the target by
//! `R12_target theta`, with `R12 = sqrt(beta_1 beta_2) sin(mu_2 - mu_1)`, mu taken as radians as
//! the paper's code does (42.92 m/rad and 9.128 m/rad). The beam at the target is Gaussian with
//! `sigma = sqrt(emittance beta_target)` (0.306 mm); the intensity on target is the fraction of
//! it within `[-3 sigma, 3 sigma]` of the target centre.
//!
//! Observation: the BPM reading divided by the half-width of the observation box
//! ([`Tt24::observation_scale_m`], `box_margin` times the BPM reading at the largest initial
//! angle). Actions: 0 kicks by `+kick`, 1 by `-kick`. Reward: `-100 (1 - intensity)`.

use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::env::{Action, Env, Space, Step, StepInfo, discrete_action};
use crate::error::{EnvError, Result, invalid};
use crate::wrappers::StepLimit;

const TWISS_CSV: &str = include_str!("../data/tt24_t4_target_steering_twiss.csv");

/// The two linear response coefficients of the line and the beam size on target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tt24Optics {
    /// Dipole to BPM, m/rad.
    pub r12_bpm: f64,
    /// Dipole to target, m/rad.
    pub r12_target: f64,
    /// Beta function at the target, m.
    pub beta_target: f64,
}

impl Tt24Optics {
    /// The optics of the paper's line (the bundled Twiss file).
    pub fn paper() -> Result<Self> {
        Self::from_csv(TWISS_CSV)
    }

    /// Reads the Twiss CSV (`element,beta_m,alpha,d_unused,mu_rad_as_used`, rows for the
    /// dipole, the BPM and the target).
    pub fn from_csv(text: &str) -> Result<Self> {
        let mut rows = std::collections::BTreeMap::new();
        for (number, line) in text.lines().enumerate().skip(1) {
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != 5 {
                return Err(EnvError::Parse {
                    file: "tt24 twiss".into(),
                    line: number + 1,
                    message: format!("{} fields, expected 5", fields.len()),
                });
            }
            let number_at = |col: usize, name: &str| -> Result<f64> {
                fields[col].trim().parse().map_err(|_| EnvError::Parse {
                    file: "tt24 twiss".into(),
                    line: number + 1,
                    message: format!("column {name}: {:?} is not a number", fields[col]),
                })
            };
            rows.insert(
                fields[0].to_owned(),
                (number_at(1, "beta_m")?, number_at(4, "mu_rad_as_used")?),
            );
        }
        let get = |name: &str| {
            rows.get(name).copied().ok_or_else(|| EnvError::Parse {
                file: "tt24 twiss".into(),
                line: 0,
                message: format!("no row {name}"),
            })
        };
        let (dipole, bpm, target) = (get("MSSB_dipole")?, get("BPM")?, get("TARGET")?);
        let r12 = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0).sqrt() * (b.1 - a.1).sin();
        Ok(Tt24Optics {
            r12_bpm: r12(dipole, bpm),
            r12_target: r12(dipole, target),
            beta_target: target.0,
        })
    }
}

/// Settings of the TT24-T4 environment (TOML-loadable, unknown keys rejected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tt24Config {
    /// Dipole kick of one action, urad.
    pub kick_urad: f64,
    /// Initial angles are uniform in `[-max, max]`, urad.
    pub max_initial_angle_urad: f64,
    /// The observation box is this many times the BPM range of the initial angles.
    pub box_margin: f64,
    /// The episode succeeds when the intensity passes this fraction of its maximum.
    pub objective_fraction: f64,
    /// Geometric emittance, m.
    pub emittance_m: f64,
    /// Draw initial states only outside the objective region.
    pub initial_outside_objective: bool,
    /// Episodes are truncated after this many steps (the paper's FERL runs: 15).
    pub max_steps: usize,
}

impl Default for Tt24Config {
    fn default() -> Self {
        Tt24Config {
            kick_urad: 15.0,
            max_initial_angle_urad: 140.0,
            box_margin: 1.05,
            objective_fraction: 0.85,
            emittance_m: 1.1725e-8,
            initial_outside_objective: false,
            max_steps: 15,
        }
    }
}

/// The TT24-T4 target-steering environment.
///
/// ```
/// use beamline_envs::{Action, Env, Tt24};
/// use rand::SeedableRng;
/// let mut env = Tt24::paper()?;
/// let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
/// let mut obs = env.reset(&mut rng)?;
/// // A hand-written policy: kick towards the centre until the episode ends.
/// loop {
///     let step = env.step(&Action::Discrete(if obs[0] > 0.0 { 1 } else { 0 }))?;
///     obs = step.observation;
///     if step.terminated || step.truncated { break; }
/// }
/// assert!(env.current_reward()? > -100.0 * (1.0 - 0.85 * 0.9973));
/// # Ok::<(), beamline_envs::EnvError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Tt24 {
    optics: Tt24Optics,
    config: Tt24Config,
    sigma: f64,
    angle: Option<f64>,
    last_reward: f64,
    limit: StepLimit,
}

impl Tt24 {
    /// The paper's line with default settings.
    pub fn paper() -> Result<Self> {
        Self::new(Tt24Optics::paper()?, Tt24Config::default())
    }

    /// A line with the given optics and settings (validated).
    pub fn new(optics: Tt24Optics, config: Tt24Config) -> Result<Self> {
        for (field, value) in [
            ("kick_urad", config.kick_urad),
            ("max_initial_angle_urad", config.max_initial_angle_urad),
            ("emittance_m", config.emittance_m),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(field, "must be positive and finite", value));
            }
        }
        if !(config.box_margin.is_finite() && config.box_margin >= 1.0) {
            return Err(invalid(
                "box_margin",
                "must be at least 1",
                config.box_margin,
            ));
        }
        if !(config.objective_fraction > 0.0 && config.objective_fraction < 1.0) {
            return Err(invalid(
                "objective_fraction",
                "must be in (0, 1)",
                config.objective_fraction,
            ));
        }
        let sigma = (config.emittance_m * optics.beta_target).sqrt();
        let limit = StepLimit::new("max_steps", config.max_steps)?;
        Ok(Tt24 {
            optics,
            config,
            sigma,
            angle: None,
            last_reward: f64::NAN,
            limit,
        })
    }

    /// The optics.
    pub fn optics(&self) -> Tt24Optics {
        self.optics
    }

    /// Rms beam size on target, m.
    pub fn sigma_m(&self) -> f64 {
        self.sigma
    }

    /// Half-width of the observation box, m of BPM reading: observation = reading / this.
    pub fn observation_scale_m(&self) -> f64 {
        self.config.box_margin * self.optics.r12_bpm * self.config.max_initial_angle_urad * 1e-6
    }

    /// Fraction of the beam within 3 sigma of the target centre, for a beam centred at
    /// `x` (m) on the target: `(erf((3 sigma - x) / (sigma sqrt 2)) + erf((3 sigma + x) / (sigma sqrt 2))) / 2`.
    pub fn intensity_at(&self, x: f64) -> f64 {
        let s = self.sigma * std::f64::consts::SQRT_2;
        0.5 * (libm::erf((3.0 * self.sigma - x) / s) + libm::erf((3.0 * self.sigma + x) / s))
    }

    /// The largest intensity, `erf(3 / sqrt 2)` (0.9973).
    pub fn max_intensity(&self) -> f64 {
        self.intensity_at(0.0)
    }

    fn intensity_of_angle(&self, angle: f64) -> f64 {
        self.intensity_at(self.optics.r12_target * angle)
    }

    fn reached(&self, angle: f64) -> bool {
        self.intensity_of_angle(angle) >= self.config.objective_fraction * self.max_intensity()
    }

    fn observe(&self, angle: f64) -> Vec<f64> {
        vec![self.optics.r12_bpm * angle / self.observation_scale_m()]
    }

    /// Starts an episode at the normalised `observation` (in `[-1, 1]`) instead of a random one.
    pub fn reset_to_observation(&mut self, observation: f64) -> Result<Vec<f64>> {
        if !(observation.is_finite() && observation.abs() <= 1.0) {
            return Err(invalid("observation", "must be in [-1, 1]", observation));
        }
        self.angle = Some(self.angle_of_observation(observation));
        self.limit.steps = 0;
        Ok(vec![observation])
    }

    /// The dipole angle (rad) of a normalised observation.
    pub fn angle_of_observation(&self, observation: f64) -> f64 {
        observation * self.observation_scale_m() / self.optics.r12_bpm
    }

    /// The share of states from which `policy` takes the optimal action: `states` observations
    /// evenly spread over the observation box; of those outside the objective region, the
    /// optimal action is the one that moves the beam towards the target centre (for `x > 0`,
    /// action 1). States inside the objective region are not counted.
    pub fn optimality(&self, states: usize, mut policy: impl FnMut(&[f64]) -> usize) -> f64 {
        self.grid_share(states, |_, observation, angle| {
            let best = if angle > 0.0 { 1 } else { 0 };
            policy(&[observation]) == best
        })
    }

    /// Observation `k` of the optimality grid of `states` evenly spread over the box.
    fn grid_observation(k: usize, states: usize) -> f64 {
        -1.0 + 2.0 * (k as f64 + 0.5) / states as f64
    }

    /// The share of the grid's states outside the objective region for which `right(k,
    /// observation, angle)` holds (1 if there are none).
    fn grid_share(&self, states: usize, mut right: impl FnMut(usize, f64, f64) -> bool) -> f64 {
        let (mut counted, mut hits) = (0usize, 0usize);
        for k in 0..states {
            let observation = Self::grid_observation(k, states);
            let angle = self.angle_of_observation(observation);
            if self.reached(angle) {
                continue;
            }
            counted += 1;
            hits += usize::from(right(k, observation, angle));
        }
        if counted == 0 {
            1.0
        } else {
            hits as f64 / counted as f64
        }
    }
}

/// How the exact MDP solution treats the states where an episode ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Terminals {
    /// A lost beam or a reached objective ends the episode: nothing follows.
    Honoured,
    /// The return continues past them as if the episode went on (the paper's code, whose TD
    /// target ignored the terminal flag).
    Bootstrapped,
}

impl Tt24 {
    /// The return-optimal action (or `None` for a tie within `1e-9`) in each state of the
    /// optimality grid (`states` observations as in [`optimality`](Self::optimality)), for the
    /// discounted MDP of this line with `discount` and `terminals`.
    ///
    /// The actions move the angle by exactly one kick, so the states reachable from a grid state
    /// form a lattice `theta + k kick`: value iteration on that lattice (wide enough to cover three
    /// observation boxes; past its ends a state is taken to keep its reward for ever) solves the
    /// MDP exactly, without discretisation error. The episode's step limit is not part of the
    /// state and is not modelled (truncation bootstraps).
    pub fn optimal_actions(
        &self,
        states: usize,
        discount: f64,
        terminals: Terminals,
    ) -> Vec<Option<usize>> {
        (0..states)
            .map(|k| {
                let angle = self.angle_of_observation(Self::grid_observation(k, states));
                self.optimal_action_at(angle, discount, terminals)
            })
            .collect()
    }

    fn optimal_action_at(&self, angle: f64, discount: f64, terminals: Terminals) -> Option<usize> {
        let kick = self.config.kick_urad * 1e-6;
        let half = (3.0 * self.angle_of_observation(1.0) / kick).ceil() as i64 + 1;
        // Lattice index i is the angle `angle + (i - half) kick`, i in 0..n. Reward and whether
        // the episode ends on arriving at index j, for j in -1..=n (stored at j + 1), once.
        let n = (2 * half + 1) as usize;
        let arrivals: Vec<(f64, bool)> = (-1..=n as i64)
            .map(|j| {
                let a = angle + (j - half) as f64 * kick;
                let ends = terminals == Terminals::Honoured
                    && (self.observe(a)[0].abs() > 1.0 || self.reached(a));
                (-100.0 * (1.0 - self.intensity_of_angle(a)), ends)
            })
            .collect();
        let mut value = vec![0.0; n];
        // The return of stepping to lattice index j (j may be just past the lattice).
        let backup = |value: &[f64], j: i64| {
            let (r, ends) = arrivals[(j + 1) as usize];
            if ends {
                r
            } else if j < 0 || j >= n as i64 {
                r / (1.0 - discount)
            } else {
                r + discount * value[j as usize]
            }
        };
        // Action 0 raises the angle by one kick, action 1 lowers it (as `step`).
        for _ in 0..10_000 {
            let mut change: f64 = 0.0;
            for i in 0..n {
                let best = backup(&value, i as i64 + 1).max(backup(&value, i as i64 - 1));
                change = change.max((best - value[i]).abs());
                value[i] = best;
            }
            if change < 1e-12 {
                break;
            }
        }
        let centre = half;
        let (up, down) = (backup(&value, centre + 1), backup(&value, centre - 1));
        if (up - down).abs() < 1e-9 {
            None
        } else if up > down {
            Some(0)
        } else {
            Some(1)
        }
    }

    /// The share of the optimality grid's states outside the objective region (those
    /// [`optimality`](Self::optimality) counts) where `policy` takes the return-optimal action of
    /// [`optimal_actions`](Self::optimal_actions); ties count as optimal either way.
    pub fn return_optimality(
        &self,
        states: usize,
        discount: f64,
        terminals: Terminals,
        mut policy: impl FnMut(&[f64]) -> usize,
    ) -> f64 {
        let best = self.optimal_actions(states, discount, terminals);
        self.grid_share(states, |k, observation, _| {
            let chosen = policy(&[observation]);
            best[k].is_none_or(|b| b == chosen)
        })
    }
}

impl Env for Tt24 {
    fn observation_space(&self) -> Space {
        Space::unit_box(1)
    }

    fn action_space(&self) -> Space {
        Space::Discrete(2)
    }

    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> Result<Vec<f64>> {
        let max = self.config.max_initial_angle_urad * 1e-6;
        for _ in 0..10_000 {
            let angle = rng.random_range(-max..=max);
            if !(self.config.initial_outside_objective && self.reached(angle)) {
                self.angle = Some(angle);
                self.limit.steps = 0;
                return Ok(self.observe(angle));
            }
        }
        Err(invalid(
            "initial_outside_objective",
            "needs initial angles outside the objective region",
            "none found in 10000 draws",
        ))
    }

    fn step(&mut self, action: &Action) -> Result<Step> {
        let a = discrete_action(action, 2)?;
        let angle = self.angle.ok_or(EnvError::NeedsReset(
            "before reset or after the episode ended",
        ))?;
        let kick = self.config.kick_urad * 1e-6 * if a == 0 { 1.0 } else { -1.0 };
        let angle = angle + kick;
        let observation = self.observe(angle);
        let reward = -100.0 * (1.0 - self.intensity_of_angle(angle));
        let info = if observation[0].abs() > 1.0 {
            StepInfo::BeamLost
        } else if self.reached(angle) {
            StepInfo::ObjectiveReached
        } else {
            StepInfo::Running
        };
        let terminated = info != StepInfo::Running;
        let mut step = Step {
            observation,
            reward,
            terminated,
            truncated: false,
            info,
        };
        self.limit.count(&mut step);
        self.angle = if terminated || step.truncated {
            None
        } else {
            Some(angle)
        };
        self.last_reward = reward;
        Ok(step)
    }

    fn current_reward(&self) -> Result<f64> {
        match self.angle {
            Some(angle) => Ok(-100.0 * (1.0 - self.intensity_of_angle(angle))),
            None if self.last_reward.is_nan() => {
                Err(EnvError::NeedsReset("before the first reset"))
            }
            None => Ok(self.last_reward),
        }
    }
}

/// The binary-discrete variant of the paper's appendix: the normalised BPM reading binned into
/// `2^bits` equal bins over the observation box and observed as `bits` bits (most significant
/// first, each 0.0 or 1.0).
#[derive(Debug, Clone)]
pub struct Tt24Binary {
    env: Tt24,
    bits: usize,
}

impl Tt24Binary {
    /// Wraps a TT24 environment; `bits` in 1..=16 (the paper: 8).
    pub fn new(env: Tt24, bits: usize) -> Result<Self> {
        if !(1..=16).contains(&bits) {
            return Err(invalid("bits", "must be in 1..=16", bits));
        }
        Ok(Tt24Binary { env, bits })
    }

    /// The wrapped continuous environment.
    pub fn inner(&self) -> &Tt24 {
        &self.env
    }

    /// The bits of a normalised observation.
    pub fn encode(&self, observation: f64) -> Vec<f64> {
        let bins = 1usize << self.bits;
        let bin =
            (((observation + 1.0) / 2.0 * bins as f64).floor().max(0.0) as usize).min(bins - 1);
        (0..self.bits)
            .rev()
            .map(|b| ((bin >> b) & 1) as f64)
            .collect()
    }
}

impl Env for Tt24Binary {
    fn observation_space(&self) -> Space {
        Space::MultiBinary(self.bits)
    }

    fn action_space(&self) -> Space {
        Space::Discrete(2)
    }

    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> Result<Vec<f64>> {
        let observation = self.env.reset(rng)?;
        Ok(self.encode(observation[0]))
    }

    fn step(&mut self, action: &Action) -> Result<Step> {
        let mut step = self.env.step(action)?;
        step.observation = self.encode(step.observation[0]);
        Ok(step)
    }

    fn current_reward(&self) -> Result<f64> {
        self.env.current_reward()
    }
}
