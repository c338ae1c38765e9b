//! The AWAKE trajectory-correction environment, nominal or with seeded machine errors.
//!
//! Physics: corrector settings `k` (rad) give the trajectory `x = R (g_c . k)` (m) at the BPMs
//! (`R` the line's response, with quadrupole errors when set; `g_c` corrector calibrations);
//! the BPMs read `g_b . x + noise`. Observation: the readings divided by
//! [`Awake::observation_scale_m`] (the largest reading reachable from initial settings, so
//! initial observations lie in [-1, 1]) and clipped to [-1, 1]. Action: `a` in [-1, 1]^n (n
//! correctors: 10 on TT43) adds `a * max_kick` to the settings. Reward: `-rms(readings)` in mm
//! (scale factor 1). The episode terminates when the rms falls below the objective or rises
//! above `loss_factor` times it, and is truncated after `max_steps` (10) steps.

use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use super::optics::{AwakeLine, ElementSelection, Plane, ResponseMatrix};
use crate::env::{Action, Env, Space, Step, StepInfo, continuous_action};
use crate::error::{EnvError, Result, invalid};
use crate::wrappers::StepLimit;

/// Errors of the "real machine" stand-in, drawn once from `seed` (Gaussian, relative sigmas).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MachineErrors {
    /// Relative rms error of each quadrupole's gradient.
    pub quad_gradient_rel: f64,
    /// Rms noise of each BPM reading, mm (drawn afresh at every reading).
    pub bpm_noise_mm: f64,
    /// Relative rms calibration error of each BPM.
    pub bpm_calibration_rel: f64,
    /// Relative rms calibration error of each corrector.
    pub corrector_calibration_rel: f64,
    /// Seed of the drawn errors.
    pub seed: u64,
}

/// Settings of the AWAKE environment (TOML-loadable, unknown keys rejected).
///
/// `optics`, `bpms` and `correctors` are left out of the serialized form while they are the
/// defaults, so that a config that does not name them writes what it wrote before they existed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AwakeConfig {
    /// Plane.
    pub plane: Plane,
    /// A MAD-X TWISS table (TFS) of the line to steer, read by [`Awake::new`] (a relative path
    /// is relative to the working directory); `None`: the shipped TT43 table.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub optics: Option<std::path::PathBuf>,
    /// The line's BPMs (default: every `MONITOR`).
    #[serde(skip_serializing_if = "ElementSelection::is_monitors")]
    pub bpms: ElementSelection,
    /// The line's correctors (default: every `KICKER`).
    #[serde(skip_serializing_if = "ElementSelection::is_kickers")]
    pub correctors: ElementSelection,
    /// Success when the rms trajectory is below this, mm (the paper: 1.6; hardware study: 2.0).
    pub objective_mm: f64,
    /// Beam lost when the rms exceeds this multiple of the objective.
    pub loss_factor: f64,
    /// Largest kick of one action component, and of initial settings, urad.
    pub max_kick_urad: f64,
    /// Draw initial states only with an rms worse than the objective.
    pub initial_worse_than_objective: bool,
    /// Episodes are truncated after this many steps.
    pub max_steps: usize,
    /// Machine errors (all zero: the nominal line).
    pub errors: MachineErrors,
}

impl Default for AwakeConfig {
    fn default() -> Self {
        AwakeConfig {
            plane: Plane::Horizontal,
            optics: None,
            bpms: ElementSelection::monitors(),
            correctors: ElementSelection::kickers(),
            objective_mm: 1.6,
            loss_factor: 15.0,
            max_kick_urad: 300.0,
            initial_worse_than_objective: false,
            max_steps: 10,
            errors: MachineErrors::default(),
        }
    }
}

/// Normal deviate by Box-Muller from two uniforms.
fn gaussian(rng: &mut Xoshiro256PlusPlus) -> f64 {
    let u: f64 = 1.0 - rng.random::<f64>();
    let v: f64 = rng.random();
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
}

/// The AWAKE electron-line environment.
///
/// ```
/// use beamline_envs::{Action, Awake, AwakeConfig, Env, SvdCorrector};
/// use rand::SeedableRng;
/// let mut env = Awake::new(AwakeConfig::default())?;
/// let svd = SvdCorrector::new(env.nominal_response(), 0.0)?;
/// let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
/// let obs = env.reset(&mut rng)?;
/// // The SVD correction as a hand-written policy: one step to the objective.
/// let step = env.step(&svd.action(&env, &obs))?;
/// assert!(step.terminated && step.reward > -1.6);
/// # Ok::<(), beamline_envs::EnvError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Awake {
    config: AwakeConfig,
    nominal: ResponseMatrix,
    actual: ResponseMatrix,
    bpm_gain: Vec<f64>,
    corrector_gain: Vec<f64>,
    scale: f64,
    settings: Option<Vec<f64>>,
    noise: Xoshiro256PlusPlus,
    readings: Vec<f64>,
    limit: StepLimit,
}

impl Awake {
    /// The line these settings name (the shipped TT43 line unless `optics` names a file; see
    /// [`AwakeLine::from_config`]) with these settings (validated); machine errors are drawn
    /// here.
    pub fn new(config: AwakeConfig) -> Result<Self> {
        let line = AwakeLine::from_config(&config)?;
        Self::with_line(config, &line)
    }

    /// As [`Awake::new`] on a line already built from `config` (by [`AwakeLine::from_config`],
    /// or from the same file's text once by [`AwakeLine::from_text`]): environments made
    /// this way share one reading of the file. `config`'s `optics`, `bpms` and `correctors`
    /// are not consulted; its `plane` must be the line's.
    pub fn with_line(config: AwakeConfig, line: &AwakeLine) -> Result<Self> {
        let name = |p: Plane| format!("{p:?}").to_lowercase();
        if config.plane != line.plane() {
            return Err(invalid(
                "plane",
                &format!("must be the line's plane ({})", name(line.plane())),
                name(config.plane),
            ));
        }
        for (field, value) in [
            ("objective_mm", config.objective_mm),
            ("max_kick_urad", config.max_kick_urad),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(field, "must be positive and finite", value));
            }
        }
        if !(config.loss_factor.is_finite() && config.loss_factor > 1.0) {
            return Err(invalid(
                "loss_factor",
                "must be above 1",
                config.loss_factor,
            ));
        }
        let e = &config.errors;
        for (field, value) in [
            ("errors.quad_gradient_rel", e.quad_gradient_rel),
            ("errors.bpm_noise_mm", e.bpm_noise_mm),
            ("errors.bpm_calibration_rel", e.bpm_calibration_rel),
            (
                "errors.corrector_calibration_rel",
                e.corrector_calibration_rel,
            ),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(invalid(field, "must be non-negative and finite", value));
            }
        }
        let limit = StepLimit::new("max_steps", config.max_steps)?;
        let nominal = line.response();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(e.seed);
        let quad_errors: Vec<f64> = (0..line.num_quadrupoles())
            .map(|_| e.quad_gradient_rel * gaussian(&mut rng))
            .collect();
        let actual = if e.quad_gradient_rel > 0.0 {
            line.tracked_response(&quad_errors)?
        } else {
            nominal.clone()
        };
        let bpm_gain = (0..nominal.rows())
            .map(|_| 1.0 + e.bpm_calibration_rel * gaussian(&mut rng))
            .collect();
        let corrector_gain = (0..nominal.cols())
            .map(|_| 1.0 + e.corrector_calibration_rel * gaussian(&mut rng))
            .collect();
        let max_kick = config.max_kick_urad * 1e-6;
        let scale = (0..nominal.rows())
            .map(|i| {
                (0..nominal.cols())
                    .map(|j| nominal.get(i, j).abs())
                    .sum::<f64>()
                    * max_kick
            })
            .fold(0.0, f64::max);
        Ok(Awake {
            config,
            nominal,
            actual,
            bpm_gain,
            corrector_gain,
            scale,
            settings: None,
            noise: Xoshiro256PlusPlus::seed_from_u64(0),
            readings: Vec::new(),
            limit,
        })
    }

    /// The response of the nominal optics (what a model-based correction knows).
    pub fn nominal_response(&self) -> &ResponseMatrix {
        &self.nominal
    }

    /// Normalisation of observations: observation = reading (m) / this.
    pub fn observation_scale_m(&self) -> f64 {
        self.scale
    }

    /// Kick of an action component of 1, rad.
    pub fn max_kick_rad(&self) -> f64 {
        self.config.max_kick_urad * 1e-6
    }

    /// The settings.
    pub fn config(&self) -> &AwakeConfig {
        &self.config
    }

    fn read(&mut self, settings: &[f64]) -> Vec<f64> {
        let kicks: Vec<f64> = settings
            .iter()
            .zip(&self.corrector_gain)
            .map(|(k, g)| k * g)
            .collect();
        let noise_m = self.config.errors.bpm_noise_mm * 1e-3;
        let trajectory = self.actual.apply(&kicks);
        trajectory
            .iter()
            .zip(&self.bpm_gain)
            .map(|(x, g)| {
                g * x
                    + if noise_m > 0.0 {
                        noise_m * gaussian(&mut self.noise)
                    } else {
                        0.0
                    }
            })
            .collect()
    }

    fn rms_mm(readings: &[f64]) -> f64 {
        (readings.iter().map(|x| x * x).sum::<f64>() / readings.len() as f64).sqrt() * 1e3
    }

    fn observe(&self) -> Vec<f64> {
        self.readings
            .iter()
            .map(|x| (x / self.scale).clamp(-1.0, 1.0))
            .collect()
    }
}

impl Env for Awake {
    fn observation_space(&self) -> Space {
        Space::unit_box(self.nominal.rows())
    }

    fn action_space(&self) -> Space {
        Space::unit_box(self.nominal.cols())
    }

    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> Result<Vec<f64>> {
        self.noise = Xoshiro256PlusPlus::seed_from_u64(rng.random());
        let max = self.max_kick_rad();
        for _ in 0..10_000 {
            let settings: Vec<f64> = (0..self.nominal.cols())
                .map(|_| rng.random_range(-max..=max))
                .collect();
            let readings = self.read(&settings);
            if !self.config.initial_worse_than_objective
                || Self::rms_mm(&readings) >= self.config.objective_mm
            {
                self.readings = readings;
                self.settings = Some(settings);
                self.limit.steps = 0;
                return Ok(self.observe());
            }
        }
        Err(invalid(
            "initial_worse_than_objective",
            "needs initial states worse than the objective",
            "none in 10000 draws",
        ))
    }

    fn step(&mut self, action: &Action) -> Result<Step> {
        let a = continuous_action(action, self.nominal.cols())?.to_vec();
        let mut settings = self.settings.take().ok_or(EnvError::NeedsReset(
            "before reset or after the episode ended",
        ))?;
        let max = self.max_kick_rad();
        for (k, a) in settings.iter_mut().zip(&a) {
            *k += a * max;
        }
        self.readings = self.read(&settings);
        let rms = Self::rms_mm(&self.readings);
        let info = if rms < self.config.objective_mm {
            StepInfo::ObjectiveReached
        } else if rms > self.config.loss_factor * self.config.objective_mm {
            StepInfo::BeamLost
        } else {
            StepInfo::Running
        };
        let terminated = info != StepInfo::Running;
        let observation = self.observe();
        let mut step = Step {
            observation,
            reward: -rms,
            terminated,
            truncated: false,
            info,
        };
        self.limit.count(&mut step);
        if !(terminated || step.truncated) {
            self.settings = Some(settings);
        }
        Ok(step)
    }

    fn current_reward(&self) -> Result<f64> {
        if self.readings.is_empty() {
            return Err(EnvError::NeedsReset("before the first reset"));
        }
        Ok(-Self::rms_mm(&self.readings))
    }
}
