//! TT24-T4: the optics numbers, the intensity, episodes, bad input, seeding, optimality.

#![allow(clippy::unwrap_used)]

use beamline_envs::{
    Action, Env, EnvError, EpisodeRecorder, Space, StepInfo, Terminals, TimeLimit, Tt24,
    Tt24Binary, Tt24Config, Tt24Optics,
};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

#[test]
fn optics_match_the_paper_code() {
    let optics = Tt24Optics::paper().unwrap();
    assert!((optics.r12_bpm - 42.92).abs() < 0.01, "{}", optics.r12_bpm);
    assert!(
        (optics.r12_target - 9.128).abs() < 0.001,
        "{}",
        optics.r12_target
    );
    let env = Tt24::paper().unwrap();
    assert!(
        (env.sigma_m() - 0.306e-3).abs() < 0.001e-3,
        "{}",
        env.sigma_m()
    );
    assert!((env.max_intensity() - 0.9973).abs() < 1e-4);
    // Observation box: 1.05 x the BPM reading at 140 urad.
    assert!((env.observation_scale_m() - 1.05 * optics.r12_bpm * 140e-6).abs() < 1e-15);
}

/// Simpson's rule over `[a, b]` with `n` (even) intervals.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
    let h = (b - a) / n as f64;
    let inner: f64 = (1..n)
        .map(|k| f(a + k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 })
        .sum();
    (f(a) + inner + f(b)) * h / 3.0
}

#[test]
fn intensity_agrees_with_numerical_integration() {
    let env = Tt24::paper().unwrap();
    let sigma = env.sigma_m();
    for x in [0.0, 0.2e-3, 0.5e-3, 1.0e-3, -0.7e-3] {
        let gauss = |t: f64| {
            (-(t - x).powi(2) / (2.0 * sigma * sigma)).exp()
                / (sigma * (2.0 * std::f64::consts::PI).sqrt())
        };
        let integral = simpson(gauss, -3.0 * sigma, 3.0 * sigma, 2000);
        assert!((env.intensity_at(x) - integral).abs() < 1e-10, "x = {x}");
    }
}

#[test]
fn episodes_terminate_truncate_and_refuse_bad_input() {
    let mut env = Tt24::paper().unwrap();
    assert_eq!(env.action_space(), Space::Discrete(2));
    assert!(matches!(
        env.step(&Action::Discrete(0)),
        Err(EnvError::NeedsReset(_))
    ));
    env.reset(&mut rng(1)).unwrap();
    assert!(matches!(
        env.step(&Action::Discrete(2)),
        Err(EnvError::WrongAction { .. })
    ));
    assert!(matches!(
        env.step(&Action::Continuous(vec![0.0])),
        Err(EnvError::WrongAction { .. })
    ));
    // Steering away from the centre loses the beam (leaves the observation box).
    let mut obs = env.reset(&mut rng(2)).unwrap();
    let away = usize::from(obs[0] <= 0.0);
    let mut last = None;
    for _ in 0..40 {
        let step = env.step(&Action::Discrete(away)).unwrap();
        obs = step.observation.clone();
        if step.terminated {
            last = Some(step);
            break;
        }
    }
    let last = last.unwrap();
    assert_eq!(last.info, StepInfo::BeamLost);
    assert!(obs[0].abs() > 1.0);
    assert!(matches!(
        env.step(&Action::Discrete(0)),
        Err(EnvError::NeedsReset(_))
    ));
    // Steering towards it reaches the objective, and the reward passes the threshold there.
    let mut env = Tt24::paper().unwrap();
    let mut obs = env.reset(&mut rng(3)).unwrap();
    loop {
        let step = env
            .step(&Action::Discrete(usize::from(obs[0] > 0.0)))
            .unwrap();
        obs = step.observation.clone();
        if step.terminated {
            assert_eq!(step.info, StepInfo::ObjectiveReached);
            assert!(step.reward >= -100.0 * (1.0 - 0.85 * env.max_intensity()));
            break;
        }
    }
    // A step limit truncates (and is not a termination).
    // Start near the centre but outside the objective and alternate kicks: two steps stay
    // inside the box and outside the objective region.
    let config = Tt24Config {
        initial_outside_objective: true,
        ..Tt24Config::default()
    };
    let mut limited =
        TimeLimit::new(Tt24::new(Tt24Optics::paper().unwrap(), config).unwrap(), 2).unwrap();
    let obs = limited.reset(&mut rng(4)).unwrap();
    let away = usize::from(obs[0] <= 0.0);
    let first = limited.step(&Action::Discrete(away)).unwrap();
    assert!(!first.terminated && !first.truncated, "{first:?}");
    let second = limited.step(&Action::Discrete(1 - away)).unwrap();
    assert!(!second.terminated && second.truncated && second.info == StepInfo::StepLimit);
    assert!(matches!(
        limited.step(&Action::Discrete(0)),
        Err(EnvError::NeedsReset(_))
    ));
    assert!(TimeLimit::new(Tt24::paper().unwrap(), 0).is_err());
}

#[test]
fn same_seed_same_episode_and_initial_states_outside_the_objective() {
    let run = |seed| {
        let mut env = Tt24::paper().unwrap();
        let mut out = vec![env.reset(&mut rng(seed)).unwrap()[0]];
        for a in [0, 1, 1, 0, 1] {
            let step = env.step(&Action::Discrete(a)).unwrap();
            out.push(step.observation[0]);
            if step.terminated {
                break;
            }
        }
        out
    };
    assert_eq!(run(9), run(9));
    assert_ne!(run(9), run(10));
    let config = Tt24Config {
        initial_outside_objective: true,
        ..Tt24Config::default()
    };
    let mut env = Tt24::new(Tt24Optics::paper().unwrap(), config).unwrap();
    let mut r = rng(5);
    for _ in 0..200 {
        env.reset(&mut r).unwrap();
        assert!(env.current_reward().unwrap() < -100.0 * (1.0 - 0.85 * env.max_intensity()));
    }
    let bad = Tt24Config {
        kick_urad: f64::NAN,
        ..Tt24Config::default()
    };
    let err = Tt24::new(Tt24Optics::paper().unwrap(), bad).unwrap_err();
    assert!(err.to_string().starts_with("kick_urad"), "{err}");
}

#[test]
fn optimality_of_known_policies() {
    let env = Tt24::paper().unwrap();
    let towards = |o: &[f64]| usize::from(o[0] > 0.0);
    assert_eq!(env.optimality(1000, towards), 1.0);
    assert_eq!(
        env.optimality(1000, |o: &[f64]| usize::from(o[0] <= 0.0)),
        0.0
    );
    let always_left = env.optimality(1000, |_: &[f64]| 1);
    assert!((always_left - 0.5).abs() < 0.01, "{always_left}");
}

#[test]
fn binary_variant_encodes_eight_bits() {
    let mut env = Tt24Binary::new(Tt24::paper().unwrap(), 8).unwrap();
    assert_eq!(env.observation_space(), Space::MultiBinary(8));
    assert_eq!(env.encode(-1.0), vec![0.0; 8]);
    assert_eq!(env.encode(0.999_999), vec![1.0; 8]);
    assert_eq!(
        env.encode(0.0),
        vec![1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    );
    let obs = env.reset(&mut rng(1)).unwrap();
    assert_eq!(obs.len(), 8);
    assert!(Tt24Binary::new(Tt24::paper().unwrap(), 0).is_err());
}

#[test]
fn the_recorder_keeps_initial_and_final_rewards() {
    let mut env = EpisodeRecorder::new(TimeLimit::new(Tt24::paper().unwrap(), 15).unwrap());
    let mut r = rng(11);
    for _ in 0..5 {
        let mut obs = env.reset(&mut r).unwrap();
        let initial = env.current_reward().unwrap();
        loop {
            let step = env
                .step(&Action::Discrete(usize::from(obs[0] > 0.0)))
                .unwrap();
            obs = step.observation;
            if step.terminated || step.truncated {
                break;
            }
        }
        let last = env.episodes().last().unwrap();
        assert_eq!(last.initial_reward, initial);
        assert!(last.objective_reached && !last.beam_lost);
        assert!(last.steps >= 1);
    }
    assert_eq!(env.episodes().len(), 5);
}

#[test]
fn default_episodes_are_truncated_after_fifteen_steps() {
    let config = Tt24Config {
        initial_outside_objective: true,
        ..Tt24Config::default()
    };
    let mut env = Tt24::new(Tt24Optics::paper().unwrap(), config).unwrap();
    env.reset(&mut rng(21)).unwrap();
    // Alternating kicks from outside the objective (seeded: it stays outside and in the box).
    let mut steps = 0;
    loop {
        let step = env.step(&Action::Discrete(steps % 2)).unwrap();
        steps += 1;
        if step.terminated || step.truncated {
            assert!(
                step.truncated && steps == 15 && step.info == StepInfo::StepLimit,
                "{step:?} after {steps}"
            );
            break;
        }
    }
    assert!(matches!(
        env.step(&Action::Discrete(0)),
        Err(EnvError::NeedsReset(_))
    ));
}

/// The discounted return of taking `first` and then the best action sequence of at most `depth`
/// more steps in `env`'s current episode, by exhaustive search through the environment itself.
fn best_return(env: &Tt24, first: usize, discount: f64, depth: usize) -> f64 {
    let mut env = env.clone();
    let step = env.step(&Action::Discrete(first)).unwrap();
    if step.terminated || depth == 0 {
        return step.reward;
    }
    let next = (0..2)
        .map(|a| best_return(&env, a, discount, depth - 1))
        .fold(f64::NEG_INFINITY, f64::max);
    step.reward + discount * next
}

#[test]
fn the_exact_mdp_solution_dumps_the_beam_near_the_edges_only_with_honest_terminals() {
    let env = Tt24::new(
        beamline_envs::Tt24Optics::paper().unwrap(),
        beamline_envs::Tt24Config {
            max_steps: 1000,
            ..Default::default()
        },
    )
    .unwrap();
    let gamma = 0.756;
    let states = 200;
    let towards_centre = |s: &[f64]| usize::from(s[0] > 0.0);
    // Bootstrapped terminals: the reward rises towards the centre, so heading there is optimal
    // everywhere, and the paper's metric and the MDP's agree.
    let boot = env.return_optimality(states, gamma, Terminals::Bootstrapped, towards_centre);
    assert_eq!(boot, 1.0);
    // Honoured terminals: losing the beam costs one reward of about -100, while the way back
    // from the edge costs several; the MDP dumps the beam in the outermost states.
    let honest = env.optimal_actions(states, gamma, Terminals::Honoured);
    let dumping: Vec<f64> = honest
        .iter()
        .enumerate()
        .filter(|(k, a)| {
            let obs = -1.0 + 2.0 * (*k as f64 + 0.5) / states as f64;
            a.is_some_and(|a| a != towards_centre(&[obs]))
        })
        .map(|(k, _)| (-1.0 + 2.0 * (k as f64 + 0.5) / states as f64).abs())
        .collect();
    assert!(!dumping.is_empty());
    let edge = dumping.iter().copied().fold(f64::INFINITY, f64::min);
    eprintln!("the MDP dumps the beam for |obs| >= {edge:.3}");
    assert!(edge > 0.8 && edge < 1.0, "{edge}");
    let score = env.return_optimality(states, gamma, Terminals::Honoured, towards_centre);
    assert!(score < 1.0 && score > 0.8, "{score}");
    // Against exhaustive search through the environment (depth 16; the unsearched tail is worth
    // at most 100 gamma^17 / (1 - gamma) = 3.4 either way, so only gaps above 7 are judged).
    let mut judged = 0;
    for k in (0..states).step_by(9) {
        let obs = -1.0 + 2.0 * (k as f64 + 0.5) / states as f64;
        let mut placed = env.clone();
        placed.reset_to_observation(obs).unwrap();
        let q: Vec<f64> = (0..2).map(|a| best_return(&placed, a, gamma, 16)).collect();
        if (q[0] - q[1]).abs() > 7.0 {
            let brute = usize::from(q[1] > q[0]);
            assert_eq!(honest[k], Some(brute), "state {obs}: {q:?}");
            judged += 1;
        }
    }
    assert!(judged >= 10, "{judged}");
}
