//! Each agent on a tiny MDP whose optimal policy is known by hand: a five-cell chain.
//!
//! Cells 0..=4, observed as `cell / 2 - 1` (-1, -0.5, 0, 0.5, 1). Action 0 moves one cell up,
//! action 1 one cell down. Rewards on TT24's scale: reaching the centre cell 2 ends the episode
//! with -10, stepping off either end ends it with -200, any other step costs -100. Episodes start
//! in a random non-centre cell. With gamma = 0.756 and terminals honoured, Q* by hand:
//!
//! * cell 0: up to cell 1, `Q = -100 + gamma * (-10) = -107.56`; down falls off, `Q = -200`;
//! * cell 1: up reaches the centre, `Q = -10`; down to cell 0, `Q = -100 + gamma * (-107.56)
//!   = -181.3`;
//!
//! (cells 3 and 4 mirror them), so the optimal action is always towards the centre: action 0 in
//! cells 0 and 1, action 1 in cells 3 and 4, each by a margin of at least 90.

#![allow(clippy::unwrap_used)]

use beamline_envs::{Action, Env, EnvError, Space, Step, StepInfo};
use qbm_rl::{DqnAgent, DqnConfig, FerlAgent, FerlConfig, Trainer, agent_rng};
use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;
use sqa::{AnnealParameters, Annealer};

#[derive(Default)]
struct Chain {
    cell: Option<i64>,
}

fn observe(cell: i64) -> Vec<f64> {
    vec![cell as f64 / 2.0 - 1.0]
}

impl Env for Chain {
    fn observation_space(&self) -> Space {
        Space::unit_box(1)
    }
    fn action_space(&self) -> Space {
        Space::Discrete(2)
    }
    fn reset(&mut self, rng: &mut Xoshiro256PlusPlus) -> beamline_envs::Result<Vec<f64>> {
        let cell = [0, 1, 3, 4][rng.random_range(0..4)];
        self.cell = Some(cell);
        Ok(observe(cell))
    }
    fn step(&mut self, action: &Action) -> beamline_envs::Result<Step> {
        let cell = self.cell.ok_or(EnvError::NeedsReset("chain"))?;
        let next = match action {
            Action::Discrete(0) => cell + 1,
            Action::Discrete(1) => cell - 1,
            _ => panic!("the chain has two actions"),
        };
        let (reward, info) = match next {
            2 => (-10.0, StepInfo::ObjectiveReached),
            n if !(0..=4).contains(&n) => (-200.0, StepInfo::BeamLost),
            _ => (-100.0, StepInfo::Running),
        };
        let terminated = info != StepInfo::Running;
        self.cell = (!terminated).then_some(next);
        Ok(Step {
            observation: observe(next.clamp(0, 4)),
            reward,
            terminated,
            truncated: false,
            info,
        })
    }
    fn current_reward(&self) -> beamline_envs::Result<f64> {
        Ok(-100.0)
    }
}

/// The optimal action of each non-centre cell's observation.
const OPTIMAL: [(f64, usize); 4] = [(-1.0, 0), (-0.5, 0), (0.5, 1), (1.0, 1)];

#[test]
fn ferl_learns_the_chains_optimal_policy() {
    // The default self-consistent QBM with terminals honoured, 60 steps with replay (batch 16),
    // on the paper code's SA; every one of 3 seeds must end with the optimal policy in every cell.
    let mut params = AnnealParameters::paper_ferl_simulated_annealing();
    params.steps = 60;
    let sampler = Annealer::new(params).unwrap();
    let config = FerlConfig {
        bootstrap_terminal: false,
        batch_size: 16,
        ..FerlConfig::default()
    }
    .with_paper_beta();
    for seed in 0..3 {
        let mut rng = agent_rng(11, seed);
        let mut agent = FerlAgent::new(config.clone(), 1, 2, &mut rng).unwrap();
        let mut env = Chain::default();
        let mut trainer = Trainer::new(&mut env, 60).with_sampler(&sampler);
        let log = trainer.train(&mut agent, &mut rng, &mut ()).unwrap();
        // Every anneal goes through the trainer's counting sampler: at least the replay
        // update's current Q-value per step.
        assert!(log.anneals >= 60, "{log:?}");
        let mut policy = trainer.policy(&mut agent, &mut rng);
        for (obs, best) in OPTIMAL {
            let chosen = policy.discrete(&[obs]).unwrap();
            assert_eq!(chosen, best, "seed {seed}, observation {obs}");
        }
        // Two actions per greedy choice, none counted as training.
        assert_eq!(trainer.evaluation_anneals(), 2 * OPTIMAL.len());
    }
}

#[test]
fn dqn_learns_the_chains_optimal_policy() {
    // The authors' tuned DQN (as for TT24) at the chain's discount, 1000 steps.
    let config = DqnConfig {
        discount: 0.756,
        ..DqnConfig::default()
    };
    for seed in 0..3 {
        let mut rng = agent_rng(12, seed);
        let mut agent = DqnAgent::new(config.clone(), 1, 2, &mut rng).unwrap();
        let mut env = Chain::default();
        let log = Trainer::new(&mut env, 1000)
            .train(&mut agent, &mut rng, &mut ())
            .unwrap();
        assert_eq!((log.steps, log.anneals), (1000, 0));
        for (obs, best) in OPTIMAL {
            assert_eq!(
                agent.greedy_action(&[obs]),
                best,
                "seed {seed}, observation {obs}"
            );
        }
    }
}
