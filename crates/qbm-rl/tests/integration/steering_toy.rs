//! Each actor-critic agent on a 1-D linear steering toy with a known optimal action.
//!
//! The beam sits at `x` in {-0.4, -0.2, 0.2, 0.4} (drawn at reset); one corrector kick `a` in
//! [-1, 1] moves it to `x' = x + R a` with `R = 0.5`; the reward is `-10 |x'|` and the episode
//! ends after the kick. So `Q*(x, a) = -10 |x + 0.5 a|` and the optimal action is
//! `a* = -R^-1 x = -2 x` (inside [-1, 1] for every start). Tolerance: the greedy kick must leave
//! the beam within 0.1 of the centre, `|x + 0.5 mu(x)| <= 0.1`, i.e. `|mu(x) - a*| <= 0.2`, where
//! any fixed action (the best constant, 0) misses by 0.2 to 0.4 and the reward gap to the
//! optimum is at most 1 (of 2-4 for doing nothing).

#![allow(clippy::unwrap_used)]

use beamline_envs::{Action, Env, EnvError, Space, Step, StepInfo};
use qbm_rl::{
    ActionGradient, ActorCriticConfig, Ddpg, DdpgConfig, HybridActorCritic, HybridConfig,
    QbmCriticConfig, Trainer, UpdateSchedule, agent_rng,
};
use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;
use sqa::{AnnealParameters, Annealer, Annealing, Schedule};

const STARTS: [f64; 4] = [-0.4, -0.2, 0.2, 0.4];
const R: f64 = 0.5;

#[derive(Default)]
struct Kick {
    x: Option<f64>,
}

impl Env for Kick {
    fn observation_space(&self) -> Space {
        Space::unit_box(1)
    }
    fn action_space(&self) -> Space {
        Space::unit_box(1)
    }
    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> beamline_envs::Result<Vec<f64>> {
        let x = STARTS[rng.random_range(0..STARTS.len())];
        self.x = Some(x);
        Ok(vec![x])
    }
    fn step(&mut self, action: &Action) -> beamline_envs::Result<Step> {
        let x = self.x.take().ok_or(EnvError::NeedsReset("kick"))?;
        let Action::Continuous(a) = action else {
            panic!("the toy takes continuous actions")
        };
        let next = x + R * a[0];
        Ok(Step {
            observation: vec![next],
            reward: -10.0 * next.abs(),
            terminated: true,
            truncated: false,
            info: StepInfo::ObjectiveReached,
        })
    }
    fn current_reward(&self) -> beamline_envs::Result<f64> {
        Ok(self.x.map_or(0.0, |x| -10.0 * x.abs()))
    }
}

fn check_policy(mut mu: impl FnMut(f64) -> f64, what: &str) {
    for x in STARTS {
        let a = mu(x);
        assert!(
            (x + R * a).abs() <= 0.1,
            "{what}: at x = {x} the kick {a:.3} leaves {:.3} (optimal {:.3})",
            x + R * a,
            -x / R
        );
    }
}

#[test]
fn ddpg_learns_the_inverse_response() {
    let config = DdpgConfig {
        agent: ActorCriticConfig {
            actor_layers: vec![64, 64],
            random_steps: 50,
            noise_start: 0.3,
            updates: UpdateSchedule::EveryStep,
            ..DdpgConfig::default().agent
        },
        ..DdpgConfig::default()
    };
    for seed in 0..3 {
        let mut rng = agent_rng(31, seed);
        let mut agent = Ddpg::ddpg(config.clone(), 1, 1, &mut rng).unwrap();
        let mut env = Kick::default();
        let log = Trainer::new(&mut env, 400)
            .train(&mut agent, &mut rng, &mut ())
            .unwrap();
        assert_eq!((log.steps, log.episodes, log.anneals), (400, 400, 0));
        assert_eq!(agent.num_updates(), 350);
        check_policy(|x| agent.policy(&[x])[0], &format!("DDPG seed {seed}"));
    }
}

/// `actor_layers = []` is allowed on purpose: a linear actor `tanh(W s + b)`, the shape of a
/// linear correction. Its `atanh(mu(s))` is affine in `s` (to rounding: 1e-9 on values of order
/// 1), which any hidden ReLU layer would break across `s = 0` for almost every initialisation.
#[test]
fn an_actor_without_hidden_layers_is_linear_before_its_tanh() {
    let config = DdpgConfig {
        agent: ActorCriticConfig {
            actor_layers: vec![],
            ..DdpgConfig::default().agent
        },
        ..DdpgConfig::default()
    };
    for seed in 0..3 {
        let mut rng = agent_rng(37, seed);
        let mut agent = Ddpg::ddpg(config.clone(), 1, 1, &mut rng).unwrap();
        let mut z = |x: f64| agent.policy(&[x])[0].atanh();
        let (left, mid, right) = (z(-0.4), z(0.0), z(0.4));
        assert!(
            (right - mid - (mid - left)).abs() < 1e-9,
            "seed {seed}: {left} {mid} {right}"
        );
        assert!((right - mid).abs() > 1e-6, "seed {seed}: a constant actor");
    }
    // The same check tells a hidden layer apart.
    let hidden = DdpgConfig {
        agent: ActorCriticConfig {
            actor_layers: vec![8],
            ..DdpgConfig::default().agent
        },
        ..DdpgConfig::default()
    };
    let bent = (0..3).any(|seed| {
        let mut rng = agent_rng(37, seed);
        let mut agent = Ddpg::ddpg(hidden.clone(), 1, 1, &mut rng).unwrap();
        let mut z = |x: f64| agent.policy(&[x])[0].atanh();
        let (left, mid, right) = (z(-0.4), z(0.0), z(0.4));
        (right - mid - (mid - left)).abs() > 1e-6
    });
    assert!(bent, "the check cannot tell a hidden layer from none");
}

/// The paper code's critic sampler, shortened: one replica run as SA, one read, kT from 20 down
/// a log schedule, here 30 steps of sequential sweeps (16 hidden units).
fn critic_sampler() -> Annealer {
    let mut params = AnnealParameters::paper_ferl_simulated_annealing();
    params.num_reads = 1;
    params.steps = 30;
    params.sweep = sqa::SweepOrder::Sequential;
    params.annealing = Annealing::Temperature {
        temperature: Schedule::Logarithmic {
            start: 20.0,
            end: 0.0,
        },
    };
    Annealer::new(params).unwrap()
}

#[test]
fn the_hybrid_agent_learns_the_inverse_response_with_either_gradient() {
    let sampler = critic_sampler();
    for gradient in [ActionGradient::Analytic, ActionGradient::FiniteDifference] {
        let config = HybridConfig {
            agent: ActorCriticConfig {
                actor_layers: vec![64, 64],
                random_steps: 50,
                noise_start: 0.3,
                updates: UpdateSchedule::EveryStep,
                batch_size: 16,
                // Sequential per-sample SGD on the QBM: larger steps pull the critic's peak
                // towards the data around the current policy (measured: 0.02 leaves the
                // policy at about -1.4 x after 500 steps, 0.005 at about -1.6 x to -1.8 x).
                critic_lr_start: 0.005,
                critic_lr_end: 0.0005,
                actor_lr_start: 1e-3,
                actor_lr_end: 1e-4,
                ..ActorCriticConfig::default()
            },
            critic: QbmCriticConfig {
                cell_rows: 1,
                cell_cols: 2,
                action_gradient: gradient,
                free_energy_point: qbm_rl::PointSource::Override,
                free_energy_beta: Some(1.0),
                free_energy_gamma: Some(0.0),
                ..QbmCriticConfig::default()
            },
        };
        for seed in 0..2 {
            let mut rng = agent_rng(32, seed);
            let mut agent = HybridActorCritic::hybrid(config.clone(), 1, 1, &mut rng).unwrap();
            let mut env = Kick::default();
            let mut trainer = Trainer::new(&mut env, 500).with_sampler(&sampler);
            let log = trainer.train(&mut agent, &mut rng, &mut ()).unwrap();
            // Anneals per update: B for dQ/da (analytic) or 2 B dim(A) (finite differences),
            // B for the current Q-values; none for the TD targets (every step is terminal).
            let per_update = match gradient {
                ActionGradient::Analytic => 16 + 16,
                ActionGradient::FiniteDifference => 2 * 16 + 16,
            };
            assert_eq!(log.anneals, 450 * per_update, "{gradient:?}");
            check_policy(
                |x| agent.policy(&[x])[0],
                &format!("hybrid {gradient:?} seed {seed}"),
            );
        }
    }
}
