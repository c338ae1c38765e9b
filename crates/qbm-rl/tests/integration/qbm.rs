//! The clamped QBM: layout, clamping signs, the free-energy estimator against the exact free
//! energy, and the TD update.

#![allow(clippy::unwrap_used)]

use ising_model::exact::{BoltzmannDistribution, free_energy};
use qbm_rl::{ClampedQbm, CouplingPattern, FreeEnergy, LogBase, QModel, QbmLayout};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use sqa::{AnnealParameters, Annealer, Annealing, Schedule, SweepOrder};

fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

#[test]
fn paper_layout_has_52_weights_on_the_right_shores() {
    let layout = QbmLayout::chimera(1, 2, 1, 1, CouplingPattern::Shores).unwrap();
    assert_eq!((layout.num_hidden(), layout.num_weights()), (16, 52));
    let state: Vec<usize> = layout
        .visible_pairs()
        .iter()
        .filter(|p| p.0 == 0)
        .map(|p| p.1)
        .collect();
    let action: Vec<usize> = layout
        .visible_pairs()
        .iter()
        .filter(|p| p.0 == 1)
        .map(|p| p.1)
        .collect();
    assert_eq!(state, vec![0, 1, 2, 3, 12, 13, 14, 15]);
    assert_eq!(action, vec![4, 5, 6, 7, 8, 9, 10, 11]);
    let full = QbmLayout::chimera(1, 2, 1, 1, CouplingPattern::Full).unwrap();
    assert_eq!(full.num_weights(), 2 * 16 + 36);
}

#[test]
fn clamping_follows_the_sign_convention() {
    let layout = QbmLayout::chimera(1, 1, 1, 1, CouplingPattern::Shores).unwrap();
    let qbm = ClampedQbm::random(layout, 0.5, &mut rng(3)).unwrap();
    let visible = [0.4, -1.0];
    let problem = qbm.clamp(&visible).unwrap();
    let layout = qbm.layout();
    let mut h = vec![0.0; 8];
    for (&(v, j), w) in layout.visible_pairs().iter().zip(qbm.weights()) {
        h[j] -= w * visible[v];
    }
    assert_eq!(problem.h(), h.as_slice());
    let offset = layout.visible_pairs().len();
    for (&(j, k), w) in layout.hidden_pairs().iter().zip(&qbm.weights()[offset..]) {
        assert_eq!(problem.coupling(j, k), Some(-w));
    }
    assert!(qbm.clamp(&[0.1]).is_err());
    assert!(
        qbm.clamp(&[f64::NAN, 1.0])
            .unwrap_err()
            .to_string()
            .starts_with("visible[0]")
    );
}

/// An annealer that holds `beta` fixed: an equilibrium sampler of the classical problem.
fn equilibrium_sampler(beta: f64, reads: usize) -> Annealer {
    Annealer::new(AnnealParameters {
        precision: Default::default(),
        num_reads: reads,
        replicas: 1,
        steps: 60,
        sweeps_per_step: 1,
        sweep: SweepOrder::Sequential,
        threads: 0,
        annealing: Annealing::InverseTemperature {
            beta: Schedule::Linear {
                start: beta,
                end: beta,
            },
        },
    })
    .unwrap()
}

#[test]
fn estimate_matches_the_exact_classical_free_energy() {
    // One Chimera cell (8 hidden units, 256 states) at N_r = 1, beta = 1. For exact Boltzmann
    // samples the plug-in estimate is F + KL(P_hat || p) / beta >= F, and KL is about
    // (K - 1) / (2 R) = 255 / 400000 = 6.4e-4 with a standard deviation of about
    // sqrt(2 (K - 1)) / (2 R) = 5.6e-5; allow [F - 1e-9, F + 3 (K - 1) / (2 R beta)].
    let layout = QbmLayout::chimera(1, 1, 1, 1, CouplingPattern::Shores).unwrap();
    let qbm = ClampedQbm::random(layout, 0.6, &mut rng(5)).unwrap();
    let visible = [0.35, 1.0];
    let beta = 1.0;
    let reads = 200_000;
    let estimate = qbm
        .free_energy(&visible, &equilibrium_sampler(beta, reads), 11, (beta, 0.0))
        .unwrap();
    let exact = free_energy(&qbm.clamp(&visible).unwrap(), beta).unwrap();
    let bias = 255.0 / (2.0 * reads as f64 * beta);
    let excess = estimate.value - exact;
    eprintln!(
        "F estimate {:.6}, exact {exact:.6}, excess {excess:.2e} (expected about {bias:.2e})",
        estimate.value
    );
    assert!(
        excess > -1e-9 && excess < 3.0 * bias,
        "excess {excess:e}, bias scale {bias:e}"
    );
    // Base-10 logarithms would be off by S (1 - 1 / ln 10), far outside that band.
    assert!(estimate.entropy * (1.0 - 1.0 / std::f64::consts::LN_10) > 100.0 * bias);
    // The sample means agree with the exact ones too (5 standard errors of a +-1 mean).
    let dist = BoltzmannDistribution::of_ising(&qbm.clamp(&visible).unwrap(), beta).unwrap();
    let mut spins = [0i8; 8];
    for j in 0..8 {
        let exact_mean: f64 = dist
            .probabilities()
            .iter()
            .enumerate()
            .map(|(b, p)| {
                ising_model::exact::spins_of_index(b, &mut spins);
                p * f64::from(spins[j])
            })
            .sum();
        assert!(
            (estimate.mean_hidden[j] - exact_mean).abs() < 5.0 / (reads as f64).sqrt(),
            "<h_{j}>"
        );
    }
}

#[test]
fn occurrence_counts_weigh_reads() {
    let ising = ising_model::Ising::new(vec![1.0, -1.0], [(0, 1, 0.5)]).unwrap();
    let plain =
        ising_model::SampleSet::new(1, 2, vec![1, 1, 1, 1, -1, 1], vec![1.0, 1.0, -1.5]).unwrap();
    let counted = ising_model::SampleSet::new(1, 2, vec![1, 1, -1, 1], vec![1.0, -1.5])
        .unwrap()
        .with_occurrences(vec![2, 1])
        .unwrap();
    let a = FreeEnergy::estimate(&ising, &plain, 1.0, 0.0, &[(0, 1)]).unwrap();
    let b = FreeEnergy::estimate(&ising, &counted, 1.0, 0.0, &[(0, 1)]).unwrap();
    assert!(
        (a.value - b.value).abs() < 1e-12
            && (a.entropy - (1.5f64.ln() * 2.0 / 3.0 + 3f64.ln() / 3.0)).abs() < 1e-12
    );
    assert_eq!(a.mean_hidden, b.mean_hidden);
}

#[test]
fn td_update_moves_q_towards_its_target() {
    // A fixed transition; Q before and after the update is evaluated with the same seed
    // (common random numbers), so the change is the update's, not the sampler's noise.
    let layout = QbmLayout::chimera(1, 2, 1, 1, CouplingPattern::Shores).unwrap();
    let mut qbm = ClampedQbm::random(layout, 0.2, &mut rng(8)).unwrap();
    let sampler = equilibrium_sampler(0.746, 4000);
    let visible = [0.5, 1.0];
    for target in [5.0, -5.0] {
        let before = qbm
            .free_energy(&visible, &sampler, 1, (0.746, 0.0))
            .unwrap();
        let mut updated = qbm.clone();
        updated.td_update(&visible, &before, target - before.q(), 0.01, 10.0);
        let after = updated
            .free_energy(&visible, &sampler, 1, (0.746, 0.0))
            .unwrap();
        eprintln!("target {target}: Q {:.4} -> {:.4}", before.q(), after.q());
        assert!((target - after.q()).abs() < (target - before.q()).abs());
        qbm = updated;
    }
}

/// A sampler that records every problem it is given and passes it on.
struct Recording<S> {
    inner: S,
    problems: std::sync::Mutex<Vec<ising_model::Ising>>,
}

impl<S: ising_model::Sampler> ising_model::Sampler for Recording<S> {
    fn sample(
        &self,
        problem: &ising_model::Ising,
        seed: u64,
    ) -> Result<ising_model::SampleSet, ising_model::SamplerError> {
        self.problems.lock().unwrap().push(problem.clone());
        self.inner.sample(problem, seed)
    }
}

#[test]
fn negated_models_sample_the_negated_problem_bit_for_bit() {
    let layout = QbmLayout::chimera(1, 2, 1, 1, CouplingPattern::Shores).unwrap();
    let qbm = ClampedQbm::random(layout, 5.0, &mut rng(12)).unwrap();
    let visible = [0.3, -1.0];
    let clamped = qbm.clamp(&visible).unwrap();
    let sampler = Recording {
        inner: equilibrium_sampler(0.746, 16),
        problems: Default::default(),
    };
    for model in [
        QModel::MinusFreeEnergy,
        QModel::NegatedSampling,
        QModel::FreeEnergyOfNegated,
    ] {
        qbm.q_value(&visible, &sampler, 1, (0.746, 0.0), model, LogBase::Natural)
            .unwrap();
        let sampled = sampler.problems.lock().unwrap().pop().unwrap();
        assert_eq!(sampled, qbm.sampled_problem(&visible, model).unwrap());
        let sign = if model == QModel::MinusFreeEnergy {
            1.0
        } else {
            -1.0
        };
        // h_j = -sign sum w v and J = -sign w, exactly (negation is exact in floating point).
        for (a, b) in sampled.h().iter().zip(clamped.h()) {
            assert_eq!(a.to_bits(), (sign * b).to_bits());
        }
        for (a, b) in sampled.couplings().iter().zip(clamped.couplings()) {
            assert_eq!((a.i, a.j), (b.i, b.j));
            assert_eq!(a.value.to_bits(), (sign * b.value).to_bits());
        }
    }
}

#[test]
fn the_q_models_differ_by_what_they_evaluate_on_the_same_samples() {
    // Same problem and seed: the two negated models see the very same samples. With one
    // replica H = -E' on every sample, so the paper code's Q = -<H> + S / beta and the
    // self-consistent Q = <E'> - S / beta differ by exactly 2 S / beta.
    let layout = QbmLayout::chimera(1, 2, 1, 1, CouplingPattern::Shores).unwrap();
    let qbm = ClampedQbm::random(layout, 5.0, &mut rng(4)).unwrap();
    let sampler = equilibrium_sampler(0.746, 16);
    let visible = [-0.6, 1.0];
    let q = |model, log| {
        qbm.q_value(&visible, &sampler, 9, (0.746, 0.0), model, log)
            .unwrap()
    };
    let paper = q(QModel::NegatedSampling, LogBase::Natural);
    let own = q(QModel::FreeEnergyOfNegated, LogBase::Natural);
    assert_eq!(paper.estimate.mean_hidden, own.estimate.mean_hidden);
    assert!((paper.estimate.mean_energy + own.estimate.mean_energy).abs() < 1e-9);
    let s = own.estimate.entropy;
    assert!(s > 0.0);
    assert!((paper.q - own.q - 2.0 * s / 0.746).abs() < 1e-9);
    // Base-10 entropy: the same distribution, S divided by ln 10.
    let ten = q(QModel::NegatedSampling, LogBase::Ten);
    assert!((ten.estimate.entropy - s / std::f64::consts::LN_10).abs() < 1e-12);
    assert!((paper.q - ten.q - (s - ten.estimate.entropy) / 0.746).abs() < 1e-9);
    // The self-consistent Q is a free energy of an Ising energy without offset: never above 0.
    assert!(own.q <= 0.0);
}

#[test]
fn free_energy_of_negated_is_the_exact_free_energy_and_its_gradient() {
    // One Chimera cell at beta = 1, exact Boltzmann samples of E' = -H: the estimate is F(E')
    // plus the plug-in bias (as in the test above: at most 3 (K - 1) / (2 R beta)), and the
    // gradient it reports, dQ/dw = <dE'/dw>, matches central differences of the exact F(E')
    // within 5 standard errors of a +-1 mean (R = 200000: 0.011).
    let layout = QbmLayout::chimera(1, 1, 1, 1, CouplingPattern::Shores).unwrap();
    let qbm = ClampedQbm::random(layout, 0.6, &mut rng(5)).unwrap();
    let visible = [0.35, 1.0];
    let beta = 1.0;
    let reads = 200_000;
    let estimate = qbm
        .q_value(
            &visible,
            &equilibrium_sampler(beta, reads),
            11,
            (beta, 0.0),
            QModel::FreeEnergyOfNegated,
            LogBase::Natural,
        )
        .unwrap();
    let exact_of = |q: &ClampedQbm| {
        let negated = q
            .sampled_problem(&visible, QModel::FreeEnergyOfNegated)
            .unwrap();
        free_energy(&negated, beta).unwrap()
    };
    let excess = estimate.q - exact_of(&qbm);
    assert!(excess > -1e-9 && excess < 3.0 * 255.0 / (2.0 * reads as f64 * beta));
    let gradient = qbm.q_gradient(&visible, &estimate.estimate);
    let eps = 1e-5;
    for k in [0, 3, 5, 8, 12, 20] {
        let mut step = vec![0.0; qbm.weights().len()];
        step[k] = eps;
        let mut up = qbm.clone();
        up.apply_update(&step, 1.0);
        step[k] = -eps;
        let mut down = qbm.clone();
        down.apply_update(&step, 1.0);
        let numeric = (exact_of(&up) - exact_of(&down)) / (2.0 * eps);
        assert!(
            (gradient[k] - numeric).abs() < 5.0 / (reads as f64).sqrt(),
            "weight {k}: sampled {} vs exact {numeric}",
            gradient[k]
        );
    }
}

#[test]
fn with_replicas_the_estimate_is_the_quantum_free_energy() {
    // Two spins, N_r = 4 (stacks of 8 spins, K = 256), beta = Gamma = 1, equilibrium SQA. The
    // plug-in identity holds for the replica sum as for any Boltzmann distribution: the estimate
    // minus the exact replica free energy (with its Trotter normalisation) is KL / beta, in
    // [0, 3 (K - 1) / (2 R beta)] as above. The normalisation is what makes it the quantum free
    // energy: with it the estimate is within the Trotter error of the exact -ln Tr e^(-beta H),
    // without it off by the constant itself.
    let ising = ising_model::Ising::new(vec![0.3, -0.2], [(0, 1, 0.5)]).unwrap();
    let (beta, gamma, replicas, reads) = (1.0, 1.0, 4, 200_000);
    let sampler = Annealer::new(AnnealParameters {
        precision: Default::default(),
        num_reads: reads,
        replicas,
        steps: 100,
        sweeps_per_step: 1,
        sweep: SweepOrder::Sequential,
        threads: 0,
        annealing: Annealing::TransverseField {
            beta,
            gamma: Schedule::Linear {
                start: gamma,
                end: gamma,
            },
        },
    })
    .unwrap();
    let samples = ising_model::Sampler::sample(&sampler, &ising, 3).unwrap();
    let estimate = FreeEnergy::estimate(&ising, &samples, beta, gamma, &[(0, 1)]).unwrap();
    let trotter = ising_model::TrotterHamiltonian::new(&ising, replicas, beta, gamma).unwrap();
    let ln_prefactor = trotter.ln_prefactor().unwrap();
    assert!((estimate.trotter_constant + ln_prefactor / beta).abs() < 1e-12);
    let replica_f =
        -(ising_model::exact::replica_ln_partition(&trotter).unwrap() + ln_prefactor) / beta;
    let excess = estimate.value - replica_f;
    assert!(
        excess > -1e-9 && excess < 3.0 * 255.0 / (2.0 * reads as f64 * beta),
        "{excess}"
    );
    let quantum = ising_model::exact::quantum_free_energy(&ising, beta, gamma).unwrap();
    let with = (estimate.value - quantum).abs();
    let without = (estimate.value - estimate.trotter_constant - quantum).abs();
    eprintln!(
        "F estimate {:.5}, quantum {quantum:.5}; off by {with:.2e} with the normalisation, {without:.3} without",
        estimate.value
    );
    assert!(with < without / 10.0, "{with} vs {without}");
}

#[test]
fn the_action_gradient_is_the_envelope_gradient_of_the_free_energy() {
    // A hybrid-critic-shaped QBM: one Chimera cell, two state and two action inputs, on the
    // self-consistent model. Central differences of the exact F(E') in each visible unit against
    // `q_input_gradient`: (a) with the exact <h_j> (no sampling noise: central-difference error
    // O(eps^2) ~ 1e-10 plus rounding 1e-16 / eps, so 1e-6), (b) with R = 200000 exact Boltzmann
    // samples: each entry is sum_j w_ij <h_j> over 4 hidden units with |w| <= 0.6, so its
    // standard error is at most (sum_j |w_ij|) / sqrt(R) = 2.4 / sqrt(R); allow 5 of them (0.027).
    let layout = QbmLayout::chimera(1, 1, 2, 2, CouplingPattern::Shores).unwrap();
    let qbm = ClampedQbm::random(layout, 0.6, &mut rng(8)).unwrap();
    let visible = [0.35, -0.2, 0.5, -0.8];
    let beta = 1.0;
    let model = QModel::FreeEnergyOfNegated;
    let exact_at = |v: &[f64]| free_energy(&qbm.sampled_problem(v, model).unwrap(), beta).unwrap();
    let eps = 1e-5;
    let numeric: Vec<f64> = (0..4)
        .map(|i| {
            let (mut up, mut down) = (visible, visible);
            up[i] += eps;
            down[i] -= eps;
            (exact_at(&up) - exact_at(&down)) / (2.0 * eps)
        })
        .collect();
    // (a) exact means.
    let dist =
        BoltzmannDistribution::of_ising(&qbm.sampled_problem(&visible, model).unwrap(), beta)
            .unwrap();
    let mut spins = [0i8; 8];
    let mut mean_hidden = vec![0.0; 8];
    for (b, p) in dist.probabilities().iter().enumerate() {
        ising_model::exact::spins_of_index(b, &mut spins);
        for (m, s) in mean_hidden.iter_mut().zip(spins) {
            *m += p * f64::from(s);
        }
    }
    let exact_estimate = FreeEnergy {
        value: exact_at(&visible),
        mean_energy: 0.0,
        entropy: 0.0,
        trotter_constant: 0.0,
        mean_slice_energy: 0.0,
        mean_overlap: 0.0,
        replica_coupling: 0.0,
        mean_hidden,
        mean_hidden_pairs: vec![0.0; qbm.layout().hidden_pairs().len()],
    };
    let analytic = qbm.q_input_gradient(&exact_estimate);
    for i in 0..4 {
        assert!(
            (analytic[i] - numeric[i]).abs() < 1e-6,
            "visible {i}: {} vs {}",
            analytic[i],
            numeric[i]
        );
    }
    assert_eq!(
        qbm.q_action_gradient(&exact_estimate),
        analytic[2..].to_vec()
    );
    // (b) sampled means.
    let reads = 200_000;
    let sampled = qbm
        .q_value(
            &visible,
            &equilibrium_sampler(beta, reads),
            21,
            (beta, 0.0),
            model,
            LogBase::Natural,
        )
        .unwrap();
    let gradient = qbm.q_action_gradient(&sampled.estimate);
    for (k, g) in gradient.iter().enumerate() {
        assert!(
            (g - numeric[2 + k]).abs() < 5.0 * 2.4 / (reads as f64).sqrt(),
            "action {k}: sampled {g} vs exact {}",
            numeric[2 + k]
        );
    }
    // Not a vanishing gradient that any formula would match.
    assert!(numeric.iter().any(|g| g.abs() > 0.1), "{numeric:?}");
}

#[test]
fn the_critics_analytic_and_finite_difference_action_gradients_agree() {
    // The hybrid critic on one Chimera cell (8 hidden units, two state and two action inputs),
    // exact Boltzmann samples at beta = 1 from the equilibrium sampler, R = 200000 reads per
    // anneal. Analytic: sum_j w_ij <h_j>, standard error <= (sum_j |w_ij|) / sqrt(R) = 2.4 /
    // sqrt(R) = 0.0054. Finite differences with eps = 0.2: each Q = F estimate carries the
    // energy mean's error, sd(H_eff) / sqrt(R) <= (sum |h| + sum |J|) / sqrt(R) ~ 10 / 447 =
    // 0.022 at most, so (Q+ - Q-) / (2 eps) has an error of at most 0.022 sqrt(2) / 0.4 = 0.08;
    // the plug-in entropy bias (K - 1) / (2 R beta) is the same at both points. Central
    // differences add eps^2 F''' / 6 <= 0.04 * 1.0 / 6 < 0.01 (F''' is a third cumulant of
    // sum_j w_ij h_j, at most (sum |w|)^3 / 4 ~ 3.5 here, so at most 0.023). Allow 0.12, against
    // gradients of order 1.
    use qbm_rl::{ActionGradient, Context, Critic, PointSource, QbmCritic, QbmCriticConfig};
    let sampler = equilibrium_sampler(1.0, 200_000);
    let config = |action_gradient| QbmCriticConfig {
        cell_rows: 1,
        cell_cols: 1,
        weight_scale: 0.6,
        free_energy_point: PointSource::Override,
        free_energy_beta: Some(1.0),
        free_energy_gamma: Some(0.0),
        action_gradient,
        fd_epsilon: 0.2,
        ..QbmCriticConfig::default()
    };
    let states = vec![vec![0.3, -0.5], vec![-0.8, 0.1]];
    let actions = vec![vec![0.5, -0.2], vec![-0.4, 0.7]];
    let mut gradients = Vec::new();
    for gradient in [ActionGradient::Analytic, ActionGradient::FiniteDifference] {
        let mut critic = QbmCritic::new(config(gradient), 2, 2, &mut rng(13)).unwrap();
        let counting = qbm_rl::CountingSampler::new(&sampler);
        let mut stream = rng(14);
        let mut cx = Context::new(Some(&counting), &mut stream);
        gradients.push(critic.action_gradients(&states, &actions, &mut cx).unwrap());
        // One anneal per sample, or 2 dim(A) per sample.
        let per_sample = if gradient == ActionGradient::Analytic {
            1
        } else {
            4
        };
        assert_eq!(counting.calls(), per_sample * states.len());
    }
    let mut largest: f64 = 0.0;
    for (analytic, numeric) in gradients[0].iter().zip(&gradients[1]) {
        for (a, n) in analytic.iter().zip(numeric) {
            assert!(
                (a - n).abs() < 0.12,
                "analytic {a} vs finite difference {n}"
            );
            largest = largest.max(a.abs());
        }
    }
    assert!(largest > 0.3, "{gradients:?}");
}
