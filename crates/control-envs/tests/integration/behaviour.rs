//! What a trainer relies on beyond Gymnasium's equations: bad input refused by name, the
//! initial-state distributions, the time limits, the spaces and the reward ranges.

#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;

use beamline_envs::{Action, Env, EnvError, StepInfo};
use control_envs::{MountainCarConfig, MountainCarContinuous, Pendulum, PendulumConfig};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

fn both() -> Vec<(&'static str, Box<dyn Env>)> {
    vec![
        ("Pendulum-v1", Box::new(Pendulum::gymnasium())),
        (
            "MountainCarContinuous-v0",
            Box::new(MountainCarContinuous::gymnasium()),
        ),
    ]
}

#[test]
fn bad_actions_are_refused_by_name_and_the_episode_goes_on() {
    for (name, mut env) in both() {
        assert!(matches!(
            env.step(&Action::Continuous(vec![0.0])),
            Err(EnvError::NeedsReset(_))
        ));
        env.reset(&mut rng(1)).unwrap();
        let bad = [
            (
                Action::Continuous(vec![f64::NAN]),
                "action[0] must be finite, got NaN",
            ),
            (
                Action::Continuous(vec![1.5]),
                "action[0] = 1.5 outside [-1, 1]",
            ),
            (
                Action::Continuous(vec![f64::NEG_INFINITY]),
                "must be finite",
            ),
            (
                Action::Continuous(vec![0.1, 0.2]),
                "2 components, expected 1",
            ),
            (Action::Discrete(0), "a discrete action for a box space"),
        ];
        for (action, message) in bad {
            let err = env.step(&action).unwrap_err().to_string();
            assert!(err.contains(message), "{name}: {err}");
        }
        // A refused action changed nothing: the episode runs on.
        assert!(env.step(&Action::Continuous(vec![0.5])).is_ok(), "{name}");
    }
}

#[test]
fn an_ended_episode_needs_a_reset() {
    let mut env = Pendulum::gymnasium();
    env.reset(&mut rng(2)).unwrap();
    for t in 1..=200 {
        let step = env.step(&Action::Continuous(vec![0.0])).unwrap();
        assert_eq!(step.truncated, t == 200, "step {t}");
        assert!(!step.terminated);
        let info = if t == 200 {
            StepInfo::StepLimit
        } else {
            StepInfo::Running
        };
        assert_eq!(step.info, info);
    }
    assert!(matches!(
        env.step(&Action::Continuous(vec![0.0])),
        Err(EnvError::NeedsReset(_))
    ));
    env.reset(&mut rng(2)).unwrap();
    assert!(env.step(&Action::Continuous(vec![0.0])).is_ok());

    // A shorter limit from the config; the goal ends MountainCar's episode.
    let config = MountainCarConfig {
        max_episode_steps: 3,
        ..MountainCarConfig::default()
    };
    let mut car = MountainCarContinuous::new(config).unwrap();
    car.reset(&mut rng(3)).unwrap();
    let flags: Vec<bool> = (0..3)
        .map(|_| car.step(&Action::Continuous(vec![1.0])).unwrap().truncated)
        .collect();
    assert_eq!(flags, [false, false, true]);
    car.reset_to(0.449, 0.07).unwrap();
    let step = car.step(&Action::Continuous(vec![1.0])).unwrap();
    assert!(step.terminated && car.at_goal());
    assert_eq!(step.info, StepInfo::ObjectiveReached);
    // 100 for the goal, less 0.1 a^2 for the push.
    assert!((step.reward - 99.9).abs() < 1e-12, "{}", step.reward);
}

/// Initial states follow Gymnasium's distributions: Pendulum's angle uniform on [-pi, pi] and
/// velocity on [-1, 1], MountainCar's position on [-0.6, -0.4] at rest. 20000 resets, 10 bins:
/// a bin's share has standard deviation sqrt(0.1 * 0.9 / 20000) = 0.0021, so 0.0106 is 5 sigma
/// (over 40 bins, a false alarm about once in 10^5 runs; the seeds are fixed anyway).
#[test]
fn initial_states_follow_gymnasiums_distributions() {
    const RESETS: usize = 20_000;
    let shares_ok = |values: &[f64], low: f64, high: f64| {
        let mut bins = [0usize; 10];
        for &v in values {
            assert!((low..=high).contains(&v), "{v} outside [{low}, {high}]");
            let bin = (((v - low) / (high - low)) * 10.0).floor() as usize;
            bins[bin.min(9)] += 1;
        }
        bins.iter()
            .all(|&n| (n as f64 / RESETS as f64 - 0.1).abs() < 0.0106)
    };
    let mut pendulum = Pendulum::gymnasium();
    let mut car = MountainCarContinuous::gymnasium();
    let mut r = rng(4);
    let (mut angles, mut speeds, mut positions) = (vec![], vec![], vec![]);
    for _ in 0..RESETS {
        pendulum.reset(&mut r).unwrap();
        let [theta, theta_dot] = pendulum.state();
        angles.push(theta);
        speeds.push(theta_dot);
        car.reset(&mut r).unwrap();
        let [x, v] = car.state();
        positions.push(x);
        assert_eq!(v, 0.0);
    }
    assert!(shares_ok(&angles, -PI, PI));
    assert!(shares_ok(&speeds, -1.0, 1.0));
    assert!(shares_ok(&positions, -0.6, -0.4));
    // Seeded: the same seed, the same episode start.
    let first = pendulum.reset(&mut rng(9)).unwrap();
    assert_eq!(pendulum.reset(&mut rng(9)).unwrap(), first);
}

#[test]
fn bad_configs_are_refused_by_name() {
    let config = PendulumConfig {
        initial_velocity: 9.0,
        ..PendulumConfig::default()
    };
    let err = Pendulum::new(config).unwrap_err().to_string();
    assert!(
        err.starts_with("initial_velocity must be in [0, 8], got 9"),
        "{err}"
    );
    let err = parse_json("{\"g\": 9.81, \"gravity\": 1}").unwrap_err();
    assert!(err.contains("unknown field `gravity`"), "{err}");
    let ok: PendulumConfig = serde_json::from_str("{\"g\": 9.81}").unwrap();
    assert_eq!((ok.g, ok.max_episode_steps), (9.81, 200));
}

fn parse_json(text: &str) -> Result<PendulumConfig, String> {
    serde_json::from_str(text).map_err(|e| e.to_string())
}

proptest! {
    /// Any actions in the space: observations in the unit box, rewards in Gymnasium's ranges
    /// (Pendulum: [-(pi^2 + 0.1 * 8^2 + 0.001 * 2^2), 0]; MountainCar: [-0.1, 100]), no error.
    #[test]
    fn any_actions_in_the_space_keep_observations_and_rewards_in_range(
        seed in 0u64..1000,
        actions in prop::collection::vec(-1.0f64..=1.0, 1..300),
    ) {
        let min_pendulum = -(PI * PI + 0.1 * 64.0 + 0.001 * 4.0);
        for (name, mut env) in both() {
            let obs = env.reset(&mut rng(seed)).unwrap();
            prop_assert!(obs.iter().all(|x| x.abs() <= 1.0), "{name}: {obs:?}");
            for &a in &actions {
                let step = env.step(&Action::Continuous(vec![a])).unwrap();
                prop_assert!(step.observation.iter().all(|x| x.abs() <= 1.0), "{name}: {step:?}");
                let range = if name == "Pendulum-v1" { min_pendulum..=0.0 } else { -0.1..=100.0 };
                prop_assert!(range.contains(&step.reward), "{name}: {}", step.reward);
                if step.terminated || step.truncated {
                    break;
                }
            }
        }
    }
}
