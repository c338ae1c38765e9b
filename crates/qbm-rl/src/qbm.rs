//! The clamped quantum Boltzmann machine: hidden units on a Chimera graph, visible units (the
//! normalised state and action) coupled to them.
//!
//! Sign convention (DESIGN.md): the paper writes `H(v) = -sum w_ij v_i h_j - sum w_jk h_j h_k`,
//! so in D-Wave's convention the clamped problem is `h_j = -sum_i w_ij v_i`, `J_jk = -w_jk`.

use ising_model::Ising;
use ising_model::topology::Chimera;
use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};

/// Which hidden units each visible unit couples to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CouplingPattern {
    /// The paper's code: in unit cell `i`, the shore `8i + 4 (i mod 2) + {0..3}` takes every
    /// state input and the other shore every action input.
    #[default]
    Shores,
    /// Every visible unit to every hidden unit.
    Full,
}

/// The shape of a clamped QBM: its hidden graph and which visible unit couples where.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QbmLayout {
    hidden: usize,
    /// `(visible, hidden)` pairs with a weight, in weight order.
    visible_pairs: Vec<(usize, usize)>,
    /// Hidden-hidden couplers `(j, k)`, in weight order after the visible pairs.
    hidden_pairs: Vec<(usize, usize)>,
    state_dim: usize,
    action_dim: usize,
}

impl QbmLayout {
    /// Hidden units on `chimera(rows, cols, 4)`, `state_dim` state inputs, `action_dim` action
    /// inputs (visible index `i < state_dim` is a state input, the rest actions).
    pub fn chimera(
        rows: usize,
        cols: usize,
        state_dim: usize,
        action_dim: usize,
        pattern: CouplingPattern,
    ) -> Result<Self> {
        // At most 256 cells a side: 2^19 hidden units, beyond any annealer's graph.
        for (field, cells) in [("cell_rows", rows), ("cell_cols", cols)] {
            if !(1..=256).contains(&cells) {
                return Err(invalid(field, "must be in 1..=256", cells));
            }
        }
        let graph = Chimera::new(rows, cols, 4)?.graph();
        let hidden = graph.nodes().len();
        let mut visible_pairs = Vec::new();
        for v in 0..state_dim + action_dim {
            let is_state = v < state_dim;
            for cell in 0..rows * cols {
                let state_shore = 8 * cell + 4 * (cell % 2);
                let action_shore = 8 * cell + 4 * (1 - cell % 2);
                match pattern {
                    CouplingPattern::Shores => {
                        let shore = if is_state { state_shore } else { action_shore };
                        visible_pairs.extend((shore..shore + 4).map(|h| (v, h)));
                    }
                    CouplingPattern::Full => {
                        visible_pairs.extend((8 * cell..8 * cell + 8).map(|h| (v, h)))
                    }
                }
            }
        }
        if state_dim + action_dim == 0 {
            return Err(invalid("state_dim + action_dim", "must be at least 1", 0));
        }
        Ok(QbmLayout {
            hidden,
            visible_pairs,
            hidden_pairs: graph.edges().to_vec(),
            state_dim,
            action_dim,
        })
    }

    /// Hidden units.
    pub fn num_hidden(&self) -> usize {
        self.hidden
    }

    /// Visible units (state then action).
    pub fn num_visible(&self) -> usize {
        self.state_dim + self.action_dim
    }

    /// State inputs.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }

    /// Weights: visible-hidden then hidden-hidden.
    pub fn num_weights(&self) -> usize {
        self.visible_pairs.len() + self.hidden_pairs.len()
    }

    /// The visible-hidden pairs.
    pub fn visible_pairs(&self) -> &[(usize, usize)] {
        &self.visible_pairs
    }

    /// The hidden-hidden pairs.
    pub fn hidden_pairs(&self) -> &[(usize, usize)] {
        &self.hidden_pairs
    }
}

/// A clamped QBM: a layout and its weights.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClampedQbm {
    layout: QbmLayout,
    weights: Vec<f64>,
}

impl ClampedQbm {
    /// Weights uniform in `[-scale, scale]` from `rng`.
    pub fn random(layout: QbmLayout, scale: f64, rng: &mut Xoshiro256PlusPlus) -> Result<Self> {
        // The draw spans `2 scale`, which must be finite too.
        if !((2.0 * scale).is_finite() && scale >= 0.0) {
            return Err(invalid(
                "weight_scale",
                "must be non-negative and finite (and twice it finite)",
                scale,
            ));
        }
        let weights = (0..layout.num_weights())
            .map(|_| rng.random_range(-scale..=scale))
            .collect();
        Ok(ClampedQbm { layout, weights })
    }

    /// The layout.
    pub fn layout(&self) -> &QbmLayout {
        &self.layout
    }

    /// All weights (visible-hidden then hidden-hidden).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The Ising problem of the hidden units with the visible units clamped to `visible`:
    /// `h_j = -sum_i w_ij v_i`, `J_jk = -w_jk`.
    pub fn clamp(&self, visible: &[f64]) -> Result<Ising> {
        if visible.len() != self.layout.num_visible() {
            return Err(invalid(
                "visible input",
                &format!("must have {} values", self.layout.num_visible()),
                visible.len(),
            ));
        }
        if let Some(i) = visible.iter().position(|v| !v.is_finite()) {
            return Err(invalid(
                &format!("visible[{i}]"),
                "must be finite",
                visible[i],
            ));
        }
        let mut h = vec![0.0; self.layout.hidden];
        for (&(v, j), w) in self.layout.visible_pairs.iter().zip(&self.weights) {
            h[j] -= w * visible[v];
        }
        let offset = self.layout.visible_pairs.len();
        let couplings = self
            .layout
            .hidden_pairs
            .iter()
            .zip(&self.weights[offset..])
            .map(|(&(j, k), w)| (j, k, -w));
        Ok(Ising::new(h, couplings)?)
    }

    /// Moves every weight towards `other`'s: `w = (1 - tau) w + tau w_other` (Polyak).
    pub fn polyak_towards(&mut self, other: &ClampedQbm, tau: f64) {
        for (w, o) in self.weights.iter_mut().zip(&other.weights) {
            *w = (1.0 - tau) * *w + tau * o;
        }
    }

    /// Adds `step[k]` to weight `k`, each clipped to `[-clip, clip]` first.
    pub fn apply_update(&mut self, step: &[f64], clip: f64) {
        for (w, s) in self.weights.iter_mut().zip(step) {
            *w += s.clamp(-clip, clip);
        }
    }
}

/// What the annealer samples for a Q-value, and which free energy the Q-value is.
///
/// Write `H(v) = -sum w_ij v_i h_j - sum w_jk h_j h_k` for the clamped QBM (the paper's sign) and
/// `E'(v) = -H(v)` for its negation. All three models have the same gradient formula,
/// `dQ/dw_ij = v_i <h_j>`, `dQ/dw_jk = <h_j h_k>`, with `<.>` over the samples they draw:
///
/// * [`MinusFreeEnergy`](QModel::MinusFreeEnergy): sample `exp(-beta H)`, `Q = -F(H)`; exact for
///   Boltzmann samples (`dF/dw = <dH/dw>`). `Q >= S / beta >= 0` without a learned offset.
/// * [`NegatedSampling`](QModel::NegatedSampling): the paper authors' code. The annealer gets
///   the negated problem `E'` (their SPIN model `h_j = +sum w v`, `J = +w`, handed as its QUBO to
///   an annealer that turns it back into the same Ising problem) and the samples are evaluated
///   with `H`: `Q = -<H_eff> + S / beta`, about `min E' + S / beta` at low temperature, without
///   the Trotter normalisation. Not the free energy of anything sampled; kept to reproduce their
///   numbers.
/// * [`FreeEnergyOfNegated`](QModel::FreeEnergyOfNegated): the self-consistent counterpart of
///   the authors' model: sample `exp(-beta E')`, `Q = F(E')` (with the Trotter normalisation
///   of [`FreeEnergy`](crate::FreeEnergy)), so that `dQ/dw = <dE'/dw>` exactly; with one replica
///   and no field `Q <= min E' <= 0`, so positive returns need `learn_offset`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum QModel {
    /// Sample `H`, `Q = -F(H)`.
    #[default]
    MinusFreeEnergy,
    /// Sample `E' = -H`, `Q = -F` evaluated with `H` on those samples (the authors' code).
    NegatedSampling,
    /// Sample `E' = -H`, `Q = F(E')`.
    FreeEnergyOfNegated,
}

impl QModel {
    /// Whether the annealer gets the negated clamped problem `E' = -H`.
    pub fn samples_negated(self) -> bool {
        self != QModel::MinusFreeEnergy
    }
}

/// A Q-value and the estimate it came from (whose sample means the TD update uses).
#[derive(Debug, Clone, PartialEq)]
pub struct QValue {
    /// `Q(s, a)` under the [`QModel`].
    pub q: f64,
    /// The free-energy estimate and the sample means.
    pub estimate: crate::FreeEnergy,
}

impl ClampedQbm {
    /// Anneals the clamped problem of `visible` with `sampler` and estimates its free energy at
    /// `point` (the anneal's final point unless overridden; natural logarithms).
    pub fn free_energy(
        &self,
        visible: &[f64],
        sampler: &dyn ising_model::Sampler,
        seed: u64,
        point: impl Into<crate::FreeEnergyPoint>,
    ) -> Result<crate::FreeEnergy> {
        let problem = self.clamp(visible)?;
        let samples = sampler.sample(&problem, seed)?;
        let (beta, gamma) = point.into().resolve_for(samples.info())?;
        crate::FreeEnergy::estimate(&problem, &samples, beta, gamma, &self.layout.hidden_pairs)
    }

    /// The problem the annealer gets for `visible` under `model`: the clamped one, or its
    /// negation (every bias and coupling with the opposite sign, bit for bit).
    pub fn sampled_problem(&self, visible: &[f64], model: QModel) -> Result<Ising> {
        let problem = self.clamp(visible)?;
        Ok(negated_for(&problem, model).unwrap_or(problem))
    }

    /// The Q-value of `visible` under `model`: anneals [`sampled_problem`](Self::sampled_problem)
    /// and estimates the free energy the model names at `point` (the anneal's final point
    /// unless overridden), the entropy in `log`.
    pub fn q_value(
        &self,
        visible: &[f64],
        sampler: &dyn ising_model::Sampler,
        seed: u64,
        point: impl Into<crate::FreeEnergyPoint>,
        model: QModel,
        log: crate::LogBase,
    ) -> Result<QValue> {
        let mut values = self.q_values(&[(visible.to_vec(), seed)], sampler, point, model, log)?;
        Ok(values.remove(0))
    }

    /// [`q_value`](Self::q_value) of every `(visible, seed)` of `inputs`, the problems handed to
    /// the sampler as one batch ([`Sampler::sample_batch`](ising_model::Sampler::sample_batch)).
    pub fn q_values(
        &self,
        inputs: &[(Vec<f64>, u64)],
        sampler: &dyn ising_model::Sampler,
        point: impl Into<crate::FreeEnergyPoint>,
        model: QModel,
        log: crate::LogBase,
    ) -> Result<Vec<QValue>> {
        let point = point.into();
        let mut problems = Vec::with_capacity(inputs.len());
        for (visible, _) in inputs {
            let clamped = self.clamp(visible)?;
            let negated = negated_for(&clamped, model);
            problems.push((clamped, negated));
        }
        let batch: Vec<(&Ising, u64)> = problems
            .iter()
            .zip(inputs)
            .map(|((clamped, negated), (_, seed))| (negated.as_ref().unwrap_or(clamped), *seed))
            .collect();
        let sets = sampler.sample_batch(&batch)?;
        if sets.len() != problems.len() {
            return Err(invalid(
                "sample batch",
                &format!("must hold {} sample sets", problems.len()),
                sets.len(),
            ));
        }
        problems
            .iter()
            .zip(&sets)
            .map(|((clamped, negated), samples)| {
                let sampled = negated.as_ref().unwrap_or(clamped);
                self.q_of_samples(clamped, sampled, samples, point, model, log)
            })
            .collect()
    }

    /// The Q-value under `model` of `samples` of `sampled` (the problem
    /// [`sampled_problem`](Self::sampled_problem) gave for the clamped problem `clamped`), its
    /// free energy estimated at `point`: what [`q_values`](Self::q_values) does after the
    /// anneal, open to evaluating the same samples at several points.
    pub fn q_of_samples(
        &self,
        clamped: &Ising,
        sampled: &Ising,
        samples: &ising_model::SampleSet,
        point: impl Into<crate::FreeEnergyPoint>,
        model: QModel,
        log: crate::LogBase,
    ) -> Result<QValue> {
        let (evaluated, sign) = match model {
            QModel::MinusFreeEnergy | QModel::NegatedSampling => (clamped, -1.0),
            QModel::FreeEnergyOfNegated => (sampled, 1.0),
        };
        let (beta, gamma) = point.into().resolve_for(samples.info())?;
        let pairs = &self.layout.hidden_pairs;
        let estimate = crate::FreeEnergy::estimate_in(evaluated, samples, beta, gamma, pairs, log)?;
        // The authors' code had no Trotter normalisation in its free energy.
        let value = match model {
            QModel::NegatedSampling => estimate.value - estimate.trotter_constant,
            QModel::MinusFreeEnergy | QModel::FreeEnergyOfNegated => estimate.value,
        };
        Ok(QValue {
            q: sign * value,
            estimate,
        })
    }

    /// `dQ/dw` at `visible` from a free-energy estimate: `v_i <h_j>` for a visible-hidden
    /// weight, `<h_j h_k>` for a hidden-hidden one (Q = -F and dF/dw = <dH/dw>).
    pub fn q_gradient(&self, visible: &[f64], estimate: &crate::FreeEnergy) -> Vec<f64> {
        let mut gradient = Vec::with_capacity(self.weights.len());
        gradient.extend(
            self.layout
                .visible_pairs
                .iter()
                .map(|&(v, j)| visible[v] * estimate.mean_hidden[j]),
        );
        gradient.extend_from_slice(&estimate.mean_hidden_pairs);
        gradient
    }

    /// `dQ/dv` from a free-energy estimate, one entry per visible unit (state then action):
    /// `dQ/dv_i = sum_j w_ij <h_j>`, the envelope gradient. `Q` depends on `v` only through the
    /// clamped biases, so its derivative is the sample mean of the energy's derivative, as for
    /// the weights (exact for Boltzmann samples under every [`QModel`] but `NegatedSampling`,
    /// whose samples are not of the energy it evaluates).
    pub fn q_input_gradient(&self, estimate: &crate::FreeEnergy) -> Vec<f64> {
        let mut gradient = vec![0.0; self.layout.num_visible()];
        for (&(v, j), w) in self.layout.visible_pairs.iter().zip(&self.weights) {
            gradient[v] += w * estimate.mean_hidden[j];
        }
        gradient
    }

    /// `dQ/da`: the action inputs' part of [`q_input_gradient`](Self::q_input_gradient), what
    /// the hybrid actor-critic's actor follows.
    pub fn q_action_gradient(&self, estimate: &crate::FreeEnergy) -> Vec<f64> {
        self.q_input_gradient(estimate)
            .split_off(self.layout.state_dim)
    }

    /// The TD update of the paper (eq. 9): `w += lr * td_error * dQ/dw`, each weight's step
    /// clipped to `[-clip, clip]`.
    pub fn td_update(
        &mut self,
        visible: &[f64],
        estimate: &crate::FreeEnergy,
        td_error: f64,
        lr: f64,
        clip: f64,
    ) {
        let step: Vec<f64> = self
            .q_gradient(visible, estimate)
            .iter()
            .map(|g| lr * td_error * g)
            .collect();
        self.apply_update(&step, clip);
    }
}

/// The negation of the clamped `problem` (every bias and coupling, and the offset, with the
/// opposite sign) where `model` samples it, `None` where it samples `problem` itself.
fn negated_for(problem: &Ising, model: QModel) -> Option<Ising> {
    model.samples_negated().then(|| problem.negated())
}
