//! Study C end to end, through the library's public entry points: a tiny study of both tasks
//! and agents run, resumed and rerun on another thread count, a search trial's config, and the
//! shipped config loaded and checked, bad ones refused by name.

use std::path::{Path, PathBuf};

use studies::kind;
use studies::runner::Launch;
use studies::study_c::*;

fn run(config: &StudyConfig, out: &Path) -> anyhow::Result<Vec<RunResult>> {
    kind::run_with::<Kind>(config, out, &Launch::default())
}

fn shipped() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/study-c.toml")
}

fn temp(name: &str) -> PathBuf {
    let out = std::env::temp_dir().join(format!("qbm-rl-study-c-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    out
}

/// The shipped study shrunk: small networks and batches, a one-cell critic with short anneals,
/// one budget per task shorter than an episode, two instances, two evaluation episodes.
fn tiny() -> StudyConfig {
    let mut config = kind::load::<Kind>(&shipped()).unwrap();
    config.settings.runs = 2;
    config.settings.threads = 2;
    config.evaluation_episodes = 2;
    config.interactions = Budgets {
        pendulum: vec![40],
        mountain_car: vec![30],
    };
    let pendulum = config.pendulum.as_mut().unwrap();
    let car = config.mountain_car.as_mut().unwrap();
    for (annealer, hybrid, ddpg) in [
        (
            &mut pendulum.annealer,
            &mut pendulum.hybrid,
            &mut pendulum.ddpg,
        ),
        (&mut car.annealer, &mut car.hybrid, &mut car.ddpg),
    ] {
        annealer.steps = 10;
        hybrid.critic.cell_rows = 1;
        hybrid.critic.cell_cols = 1;
        for agent in [&mut hybrid.agent, &mut ddpg.agent] {
            agent.actor_layers = vec![8];
            agent.batch_size = 4;
        }
        ddpg.critic.layers = vec![8];
    }
    config
}

#[test]
fn a_tiny_study_of_both_tasks_writes_its_report_resumes_and_does_not_depend_on_threads() {
    let out = temp("files");
    let config = tiny();
    let first = run(&config, &out).unwrap();
    assert_eq!(first.len(), 2 * 2 * 2);
    for file in [
        "config.toml",
        "runs.jsonl",
        "summary.md",
        "summary.json",
        "convergence.svg",
    ] {
        assert!(out.join(file).exists(), "{file}");
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    for text in [
        "## pendulum (`Pendulum-v1`)",
        "Threshold: mean return >= -200.",
        "## mountain-car (`MountainCarContinuous-v0`)",
        "Threshold: goal reached in >= 90 % of episodes.",
        "## The answer: DDPG's first budget over the hybrid agent's",
    ] {
        assert!(summary.contains(text), "{text}: {summary}");
    }
    for r in &first {
        // Pendulum's returns lie in [-16.27, 0] a step; every episode runs to its limit.
        if r.key.task == Task::Pendulum {
            assert!(
                (-16.28 * 200.0..=0.0).contains(&r.evaluation.mean_return),
                "{r:?}"
            );
            assert_eq!(
                (r.evaluation.mean_steps, r.evaluation.goal_rate),
                (200.0, 0.0)
            );
        }
        // Only the hybrid agent anneals, 3 Q-values a sample of every update's batch.
        let anneals = match r.key.algorithm {
            Algorithm::Hybrid => r.updates * 4 * 3,
            Algorithm::Ddpg => 0,
        };
        assert_eq!(r.sampler_calls, anneals, "{r:?}");
    }
    // Resumed: nothing runs again (no record is added to runs.jsonl).
    let again = run(&config, &out).unwrap();
    assert_eq!(numbers(&again), numbers(&first));
    let records = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    assert_eq!(records.lines().count(), 2 * 2 * 2, "{records}");
    // One thread: the same numbers.
    let mut single = config.clone();
    single.settings.threads = 1;
    let other = temp("one-thread");
    assert_eq!(numbers(&run(&single, &other).unwrap()), numbers(&first));
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&other);
}

/// Every record's numbers, wall times aside.
fn numbers(results: &[RunResult]) -> Vec<String> {
    let mut lines: Vec<String> = results
        .iter()
        .map(|r| {
            let mut r = r.clone();
            r.seconds = 0.0;
            r.sampler_seconds = 0.0;
            serde_json::to_string(&r).unwrap()
        })
        .collect();
    lines.sort();
    lines
}

#[test]
fn the_shipped_config_loads_and_bad_ones_are_refused_by_name() {
    let config = kind::load::<Kind>(&shipped()).unwrap();
    validate(&config).unwrap();
    assert_eq!(config.tasks, vec![Task::Pendulum, Task::MountainCar]);
    let text = std::fs::read_to_string(shipped()).unwrap();
    let refused = |from: &str, to: &str| {
        assert!(text.contains(from), "{from}");
        let dir = temp("bad");
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("study-c.toml");
        std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
        let err = kind::load::<Kind>(&path)
            .and_then(|c| validate(&c).map(|()| c))
            .map(|_| String::new())
            .unwrap_or_else(|e| format!("{e:#}"));
        let _ = std::fs::remove_dir_all(&dir);
        err
    };
    let err = refused(
        "tasks = [\"pendulum\", \"mountain-car\"]",
        "tasks = [\"pendulum\", \"cartpole\"]",
    );
    assert!(err.contains("unknown variant `cartpole`"), "{err}");
    let err = refused("pendulum = [1000", "pendulum = [0");
    assert!(err.contains("[interactions] pendulum = [0"), "{err}");
    let err = refused("[pendulum]\n", "[pendulum]\nrandom_fractions = 0.1\n");
    assert!(err.contains("unknown field `random_fractions`"), "{err}");
    let err = refused(
        "reward_scale = { hybrid = 0.1",
        "reward_scale = { hybrid = 0.0",
    );
    assert!(
        err.contains("[pendulum] reward_scale.hybrid")
            && err.contains("must be finite and positive"),
        "{err}"
    );
    let err = refused(
        "random_fraction = { hybrid = 0.5, ddpg = 0.5 }",
        "random_fraction = { hybrid = 0.5, ddpg = 1.5 }",
    );
    assert!(
        err.contains("[pendulum] random_fraction.ddpg = 1.5: must be in [0, 1]"),
        "{err}"
    );
    let err = refused("runs = 15", "runs = \"many\"");
    assert!(err.contains("`runs`") && err.contains("line"), "{err}");
    let err = refused(
        "[pendulum.hybrid.critic]\ncell_rows = 2",
        "[pendulum.hybrid.critic]\ncell_rows = 0",
    );
    assert!(err.contains("[pendulum.hybrid] settings"), "{err}");

    // A task listed without its table.
    let mut config = kind::load::<Kind>(&shipped()).unwrap();
    config.mountain_car = None;
    let err = format!("{:#}", validate(&config).unwrap_err());
    assert!(
        err.contains("tasks names mountain-car, but the config has no [mountain-car] table"),
        "{err}"
    );
}

#[test]
fn a_search_trial_sets_the_budgets_of_every_task_it_runs() {
    let base: toml::Table = toml::from_str(&std::fs::read_to_string(shipped()).unwrap()).unwrap();
    let tune: studies::tune::settings::TuneConfig =
        toml::from_str("algorithm = \"ddpg\"\nbudgets = [300, 600]\n[params]\n").unwrap();
    let plan = kind::TrialPlan {
        algorithm: "ddpg".into(),
        budgets: tune.budgets.clone(),
        runs: 3,
        tune,
        threads: Some(1),
    };
    // Every task of the config at the trial's budgets...
    let config = kind::trial_config::<Kind>(&base, &plan, 3).unwrap();
    assert_eq!(config.algorithms, vec![Algorithm::Ddpg]);
    assert_eq!(config.tasks, vec![Task::Pendulum, Task::MountainCar]);
    assert_eq!(config.interactions.pendulum, vec![300, 600]);
    assert_eq!(config.interactions.mountain_car, vec![300, 600]);
    assert_eq!(config.settings.runs, 3);
    // ... or the task `[tune] task` names, alone.
    let mut plan = plan;
    plan.tune.task = Some("mountain-car".into());
    let config = kind::trial_config::<Kind>(&base, &plan, 3).unwrap();
    assert_eq!(config.tasks, vec![Task::MountainCar]);
    assert_eq!(config.interactions.mountain_car, vec![300, 600]);
    plan.tune.task = Some("cartpole".into());
    let err = format!(
        "{:#}",
        kind::trial_config::<Kind>(&base, &plan, 3).unwrap_err()
    );
    assert!(err.contains("[tune] task = \"cartpole\""), "{err}");
    let reserved = kind::reserved::<Kind>(&plan);
    assert!(
        reserved.contains(&"interactions".to_owned()),
        "{reserved:?}"
    );
}
