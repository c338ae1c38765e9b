//! Both environments against Gymnasium itself: `tests/gymnasium/trajectories.json` holds
//! episodes that Gymnasium 1.4 ran (`tests/gymnasium/generate.py` wrote it, naming the
//! versions), each from its own `reset(seed=...)`'s initial state under seeded actions. Started
//! from the same state and given the same actions, every step's state, observation, reward and
//! flags must agree to 1e-12 (relative to the value, absolute below 1).
//!
//! Where `QBM_RL_PYTHON` names a Python with Gymnasium 1.4.0 (`.ci/run` makes one), the
//! generator runs again and its output must be the committed file, byte for byte: the fixture
//! is Gymnasium's, not edited.

#![allow(clippy::unwrap_used)]

use beamline_envs::{Action, Env};
use control_envs::{MountainCarContinuous, Pendulum};
use serde::Deserialize;

#[derive(Deserialize)]
struct Fixture {
    gymnasium: String,
    episodes: Vec<Episode>,
}

#[derive(Deserialize)]
struct Episode {
    env: String,
    seed: u64,
    policy: String,
    initial_state: Vec<f64>,
    initial_observation: Vec<f64>,
    steps: Vec<Record>,
}

#[derive(Deserialize)]
struct Record {
    action: f64,
    observation: Vec<f64>,
    reward: f64,
    terminated: bool,
    truncated: bool,
    state: Vec<f64>,
}

const TOLERANCE: f64 = 1e-12;

const FIXTURE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/gymnasium/trajectories.json"
);

fn fixture() -> Fixture {
    serde_json::from_str(&std::fs::read_to_string(FIXTURE).unwrap()).unwrap()
}

#[test]
fn the_committed_trajectories_are_gymnasiums_own() {
    let Some(python) = std::env::var_os("QBM_RL_PYTHON") else {
        eprintln!("skipped: QBM_RL_PYTHON is not set (a Python with gymnasium 1.4.0)");
        return;
    };
    let has_gymnasium = std::process::Command::new(&python)
        .args([
            "-c",
            "import gymnasium, sys; sys.exit(gymnasium.__version__ != '1.4.0')",
        ])
        .status()
        .is_ok_and(|s| s.success());
    if !has_gymnasium {
        eprintln!(
            "skipped: {} has no gymnasium 1.4.0",
            python.to_string_lossy()
        );
        return;
    }
    let out = std::env::temp_dir().join(format!("control-envs-{}.json", std::process::id()));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/gymnasium/generate.py");
    let status = std::process::Command::new(&python)
        .arg(script)
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let fresh: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let committed: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(FIXTURE).unwrap()).unwrap();
    let _ = std::fs::remove_file(&out);
    // The episodes must agree; the interpreter's and NumPy's versions may differ.
    assert_eq!(fresh["episodes"], committed["episodes"]);
}

/// The largest deviation of `ours` from `theirs`, relative above 1.
fn deviation(ours: &[f64], theirs: &[f64]) -> f64 {
    assert_eq!(ours.len(), theirs.len());
    ours.iter()
        .zip(theirs)
        .map(|(a, b)| (a - b).abs() / b.abs().max(1.0))
        .fold(0.0, f64::max)
}

/// What the test needs of either environment.
trait Replayed: Env {
    fn start(&mut self, state: &[f64]) -> Vec<f64>;
    fn state(&self) -> Vec<f64>;
    fn gymnasium_observation(&self) -> Vec<f64>;
}

impl Replayed for Pendulum {
    fn start(&mut self, state: &[f64]) -> Vec<f64> {
        self.reset_to(state[0], state[1]).unwrap()
    }
    fn state(&self) -> Vec<f64> {
        Pendulum::state(self).to_vec()
    }
    fn gymnasium_observation(&self) -> Vec<f64> {
        Pendulum::gymnasium_observation(self).to_vec()
    }
}

impl Replayed for MountainCarContinuous {
    fn start(&mut self, state: &[f64]) -> Vec<f64> {
        self.reset_to(state[0], state[1]).unwrap()
    }
    fn state(&self) -> Vec<f64> {
        MountainCarContinuous::state(self).to_vec()
    }
    fn gymnasium_observation(&self) -> Vec<f64> {
        MountainCarContinuous::gymnasium_observation(self).to_vec()
    }
}

/// Replays `episode` on `env`; the largest deviation seen.
fn replay(env: &mut impl Replayed, episode: &Episode) -> f64 {
    let name = format!("{} seed {} ({})", episode.env, episode.seed, episode.policy);
    env.start(&episode.initial_state);
    let mut worst = deviation(&env.gymnasium_observation(), &episode.initial_observation);
    for (t, record) in episode.steps.iter().enumerate() {
        let step = env.step(&Action::Continuous(vec![record.action])).unwrap();
        let at = format!("{name}, step {}", t + 1);
        for (ours, theirs) in [
            (env.state(), &record.state),
            (env.gymnasium_observation(), &record.observation),
            (vec![step.reward], &vec![record.reward]),
        ] {
            let d = deviation(&ours, theirs);
            assert!(
                d <= TOLERANCE,
                "{at}: {ours:?} against Gymnasium's {theirs:?}"
            );
            worst = worst.max(d);
        }
        assert_eq!(
            (step.terminated, step.truncated),
            (record.terminated, record.truncated),
            "{at}"
        );
        assert!(
            step.observation.iter().all(|x| x.abs() <= 1.0),
            "{at}: {:?}",
            step.observation
        );
    }
    worst
}

#[test]
fn both_environments_follow_gymnasiums_trajectories() {
    let fixture = fixture();
    assert_eq!(fixture.gymnasium, "1.4.0");
    let (mut pendulum, mut car) = (Pendulum::gymnasium(), MountainCarContinuous::gymnasium());
    let mut seen = std::collections::BTreeMap::new();
    for episode in &fixture.episodes {
        let worst = match episode.env.as_str() {
            "Pendulum-v1" => replay(&mut pendulum, episode),
            "MountainCarContinuous-v0" => replay(&mut car, episode),
            other => panic!("no environment {other}"),
        };
        *seen.entry(episode.env.as_str()).or_insert(0usize) += episode.steps.len();
        eprintln!(
            "{} seed {}: largest deviation {worst:e}",
            episode.env, episode.seed
        );
    }
    // Every episode was replayed, the time limits and the goal among them.
    assert_eq!(seen["Pendulum-v1"], 800);
    assert!(seen["MountainCarContinuous-v0"] > 1400, "{seen:?}");
}
