//! Study B end to end, through the library's public entry points: tiny studies run and
//! resumed, the local SAPI code path against the built-in annealer, the QPU config against a
//! local Advantage, and every shipped config loaded and checked.

use std::path::Path;

use beamline_envs::MachineErrors;
use studies::kind;
use studies::runner::Launch;
use studies::source::{LocalSolver, SamplerChoice};
use studies::study_b::*;

/// Runs (or resumes) `config` into `out`, refusing a folder of foreign files.
fn run(config: &StudyConfig, out: &Path) -> anyhow::Result<Vec<RunResult>> {
    kind::run_with::<Kind>(config, out, &Launch::default())
}

fn load(path: &Path) -> anyhow::Result<StudyConfig> {
    kind::load::<Kind>(path)
}
use std::path::PathBuf;

fn config_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../configs/{name}.toml"))
}

/// The paper-code study shrunk: small networks, a 1 x 1-cell critic, short anneals, two
/// budgets, two instances, 20 evaluation episodes.
fn tiny() -> StudyConfig {
    let mut config = load(&config_path("study-b-paper-code")).unwrap();
    config.settings.runs = 2;
    config.interactions = vec![6, 12];
    config.evaluation_episodes = 20;
    config.settings.threads = 2;
    config.annealer.steps = 20;
    for agent in [&mut config.hybrid.agent, &mut config.ddpg.agent] {
        agent.actor_layers = vec![16];
        agent.batch_size = 4;
    }
    config.ddpg.critic.layers = vec![16];
    config.hybrid.critic.cell_rows = 1;
    config.hybrid.critic.cell_cols = 1;
    config
}

fn temp(name: &str) -> PathBuf {
    let out = std::env::temp_dir().join(format!("qbm-rl-study-b-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    out
}

#[test]
fn a_tiny_study_writes_its_files_resumes_and_does_not_depend_on_threads() {
    let out = temp("files");
    let mut config = tiny();
    config.real = vec![MachineErrors {
        quad_gradient_rel: 0.05,
        bpm_noise_mm: 0.1,
        bpm_calibration_rel: 0.05,
        corrector_calibration_rel: 0.05,
        seed: 3,
    }];
    let first = run(&config, &out).unwrap();
    assert_eq!(first.len(), 2 * 2 * 2);
    for file in [
        "config.toml",
        "config.hash",
        "runs.jsonl",
        "summary.md",
        "summary.json",
        "convergence.svg",
        "histograms.svg",
    ] {
        assert!(out.join(file).exists(), "{file}");
    }
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("| hybrid A-C (QBM critic) |"), "{summary}");
    assert!(summary.contains("| SVD correction (nominal response) | 1.00 +- 0.00 |"));
    assert!(summary.contains("near-perfect after 50 interactions"));
    // Sim-to-real: every actor also on the error line, beside the SVD correction there.
    assert!(
        summary.contains("## Sim-to-real, line 0: quadrupole gradients 5.0 %"),
        "{summary}"
    );
    assert!(first.iter().all(|r| r.real.len() == 1));
    // The sim-to-real figure: a row per algorithm, nominal and error line side by side.
    let figure = std::fs::read_to_string(out.join("sim-to-real.svg")).unwrap();
    assert_eq!(figure.matches("<g transform=").count(), 2, "{figure}");
    assert!(figure.contains("hybrid A-C (QBM critic), errors 5 % / 0.1 mm"));
    assert!(figure.contains("DDPG, nominal line"));
    assert!(
        first
            .iter()
            .all(|r| r.real[0].initial_rms_mm != r.evaluation.initial_rms_mm)
    );
    // The training of instance 0 at the largest budget, per algorithm, and its figure.
    let largest = *config.interactions.iter().max().unwrap();
    for r in &first {
        let shown = r.key.run == 0 && r.key.interactions == largest;
        assert_eq!(!r.training.is_empty(), shown, "{}", r.key);
        if shown {
            // Every recorded episode finished within the budget and the episode limit.
            let steps: usize = r.training.iter().map(|e| e.steps).sum();
            assert!(steps <= largest && r.training.len() <= r.episodes);
            for e in &r.training {
                assert!((1..=config.awake.max_steps).contains(&e.steps));
                assert_eq!(e.reached, e.final_rms_mm < config.awake.objective_mm);
                assert!(e.initial_rms_mm >= config.awake.objective_mm);
            }
        }
    }
    let figure = std::fs::read_to_string(out.join("training.svg")).unwrap();
    assert!(figure.contains(&format!(
        "hybrid, {largest} interactions: steps per episode"
    )));
    assert!(figure.contains(&format!("ddpg, {largest} interactions: rms (mm)")));
    assert!(summary.contains("## Training evolution"), "{summary}");
    // The Fig. 12 shares: each row's five shares sum to 1, the failed one is the failure rate.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for row in json["rows"].as_array().unwrap() {
        let shares: Vec<f64> = row["step_shares"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert!((shares.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let failure = row["failure_rate"].as_f64().unwrap();
        assert!((shares[4] - failure).abs() < 1e-12, "{row}");
    }
    assert!(summary.contains("## Episodes by steps to the objective"));
    assert!(summary.contains("## First near-perfect budget"));
    assert_eq!(json["near_perfect"].as_array().unwrap().len(), 2);
    for r in &first {
        let e = &r.evaluation;
        assert_eq!(e.steps_counts.iter().sum::<usize>(), 20);
        assert_eq!(e.final_rms_counts.iter().sum::<usize>(), 20);
        assert!((1.0..=10.0).contains(&e.mean_steps));
        // Random exploration is ceil(0.3 x budget) steps; the hybrid critic anneals, DDPG
        // does not.
        assert_eq!(r.sampler_calls > 0, r.key.algorithm == Algorithm::Hybrid);
        assert!(r.updates > 0 || r.key.interactions == 6);
    }
    let line = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    for field in [
        "\"algorithm\":",
        "\"interactions\":",
        "\"run\":",
        "\"mean_steps\":",
        "\"failure_rate\":",
        "\"final_rms_mm\":",
        "\"sampler_calls\":",
        "\"seconds\":",
    ] {
        assert!(line.contains(field), "{field}");
    }
    // Resume after losing half the lines: the same numbers.
    let lines: Vec<&str> = line.lines().collect();
    std::fs::write(out.join("runs.jsonl"), lines[..4].join("\n") + "\n").unwrap();
    let second = run(&config, &out).unwrap();
    type Numbers = (
        RunKey,
        Evaluation,
        Vec<Evaluation>,
        usize,
        Vec<TrainingEpisode>,
    );
    let numbers = |rs: &[RunResult]| -> Vec<Numbers> {
        rs.iter()
            .map(|r| {
                (
                    r.key.clone(),
                    r.evaluation.clone(),
                    r.real.clone(),
                    r.sampler_calls,
                    r.training.clone(),
                )
            })
            .collect()
    };
    assert_eq!(numbers(&first), numbers(&second));
    // One thread: the same numbers.
    let single = run(
        &{
            let mut c = config;
            c.settings.threads = 1;
            c
        },
        &out.join("one-thread"),
    )
    .unwrap();
    assert_eq!(numbers(&first), numbers(&single));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_local_sapi_code_path_gives_the_sqa_numbers() {
    let mut config = tiny();
    config.algorithms = vec![Algorithm::Hybrid];
    config.interactions = vec![8];
    config.settings.runs = 1;
    let key = RunKey {
        algorithm: Algorithm::Hybrid,
        interactions: 8,
        run: 0,
    };
    let run_with = |sampler| {
        let config = {
            let mut c = config.clone();
            c.settings.sampler = sampler;
            c
        };
        let study = StudyB::new(&config).unwrap();
        studies::runner::Study::run(&study, &key, 5).unwrap()
    };
    let a = run_with(SamplerChoice::Sqa);
    let b = run_with(SamplerChoice::LocalSapi);
    assert_eq!(
        (&a.evaluation, a.sampler_calls, a.updates),
        (&b.evaluation, b.sampler_calls, b.updates)
    );
    assert!(a.sampler_calls > 0);
    // QPU time: none from the annealer; through SAPI at least the timing model's
    // programming time (15.07 ms) per anneal.
    assert_eq!(a.qpu_access_seconds, 0.0);
    let model = dwave_client::timing::ProblemTimingData::advantage_4_1();
    let programming =
        (model.typical_programming_time + model.default_programming_thermalization) * 1e-6;
    assert!(b.qpu_access_seconds >= b.sampler_calls as f64 * programming);
}

/// configs/study-b-qpu.toml end to end, shrunk (the paper's QPU critic kept: 2 x 3 cells,
/// 10 stacks of 5 energy-sorted reads): the local SAPI server with Advantage's graph, QPU
/// time accounted.
#[test]
fn the_qpu_config_runs_end_to_end_against_a_local_advantage() {
    let mut config = load(&config_path("study-b-qpu")).unwrap();
    assert_eq!(config.settings.local_solver, LocalSolver::Pegasus(16));
    let dwave = config.settings.dwave.clone().unwrap();
    assert_eq!(
        (dwave.num_reads, dwave.replicas, dwave.stack_by_energy),
        (10, 5, true)
    );
    assert_eq!(
        (
            config.hybrid.critic.cell_rows,
            config.hybrid.critic.cell_cols
        ),
        (2, 3)
    );
    config.algorithms = vec![Algorithm::Hybrid];
    config.settings.runs = 1;
    config.interactions = vec![6];
    config.evaluation_episodes = 5;
    config.settings.threads = 1;
    config.real.clear();
    config.annealer.steps = 20;
    config.hybrid.agent.actor_layers = vec![16];
    config.hybrid.agent.batch_size = 2;
    let out = temp("qpu");
    let results = run(&config, &out).unwrap();
    assert_eq!(results.len(), 1);
    let result = &results[0];
    assert!(result.sampler_calls > 0);
    let model = dwave_client::timing::ProblemTimingData::advantage_4_1();
    let programming =
        (model.typical_programming_time + model.default_programming_thermalization) * 1e-6;
    assert!(result.qpu_access_seconds >= result.sampler_calls as f64 * programming);
    assert!(out.join("summary.md").exists());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn every_study_b_config_loads_and_passes_its_checks() {
    for name in [
        "study-b",
        "study-b-paper-code",
        "study-b-fd",
        "study-b-nr1",
        "study-b-qpu",
    ] {
        let config = load(&config_path(name)).unwrap();
        validate(&config).unwrap_or_else(|e| panic!("{name}: {e:#}"));
    }
}

#[test]
fn bad_configs_are_refused_by_name_before_anything_is_written() {
    let out = temp("bad");
    let bad = |edit: &dyn Fn(&mut StudyConfig)| {
        let mut config = tiny();
        edit(&mut config);
        let err = format!("{:#}", run(&config, &out).unwrap_err());
        assert!(!out.exists(), "{err}");
        err
    };
    assert!(bad(&|c| c.interactions.clear()).contains("interactions is empty"));
    assert!(bad(&|c| c.interactions.push(0)).contains("interactions = [6, 12, 0]"));
    assert!(bad(&|c| c.settings.runs = 0).contains("runs = 0"));
    assert!(bad(&|c| c.random_fraction = 1.5).contains("random_fraction = 1.5"));
    assert!(bad(&|c| c.hybrid.agent.tau_actor = 2.0).contains("tau_actor"));
    assert!(bad(&|c| c.ddpg.agent.batch_size = 0).contains("[ddpg]"));
    let err = bad(&|c| c.awake.optics = Some("no/such/line.tfs".into()));
    assert!(
        err.contains("[awake] optics = \"no/such/line.tfs\": cannot read no/such/line.tfs"),
        "{err}"
    );
    let err = bad(&|c| c.hybrid.critic.free_energy_point = qbm_rl::PointSource::Sampler);
    assert!(err.contains("free_energy_beta"), "{err}");
    let text = std::fs::read_to_string(config_path("study-b")).unwrap();
    let err = toml::from_str::<StudyConfig>(
        &text.replace("[hybrid.critic]", "[hybrid.critic]\nclips = 1.0"),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("clips"), "{err}");
}

/// `[awake] optics = ...` with a selection: the line is read and checked with the config,
/// its bytes go into the resolved config, and a file missing or without BPMs is refused by
/// the field's name and the file's.

#[test]
fn a_study_b_trial_scores_the_mean_steps_of_the_study_run_itself() {
    use studies::tune::journal::{Journal, Status, replay};
    let dir = temp("search");
    std::fs::create_dir_all(&dir).unwrap();
    let base = tiny();
    std::fs::write(dir.join("base.toml"), toml::to_string(&base).unwrap()).unwrap();
    let text = "[tune]\nbase = \"base.toml\"\nalgorithm = \"hybrid\"\nbudgets = [6]\nruns = 2\n\
                trials = 3\nstartup_trials = 2\n[tune.params]\n\
                \"hybrid.agent.noise_start\" = { type = \"uniform\", low = 0.05, high = 0.5 }\n";
    std::fs::write(dir.join("search.toml"), text).unwrap();
    let out = dir.join("out");
    let request = studies::tune::Request {
        study: "study-b".into(),
        config: dir.join("search.toml"),
        trials: None,
        out: Some(out.clone()),
        threads: Some(1),
        shard: None,
        report: false,
        force: false,
        validate: None,
        validation_runs: None,
        validation_seed: None,
    };
    studies::tune::run(&request).unwrap();
    let trials = replay(&Journal::new(&out).read().unwrap());
    assert_eq!(trials.len(), 3);
    // Trial 0 (the base values) against the study run the same way.
    let mut config = base.clone();
    config.algorithms = vec![Algorithm::Hybrid];
    config.interactions = vec![6];
    config.real.clear();
    let runs = run(&config, &dir.join("study")).unwrap();
    let steps: Vec<f64> = runs.iter().map(|r| r.evaluation.mean_steps).collect();
    let Status::Finished { score, .. } = trials[&0].status else {
        panic!("trial 0 is {:?}", trials[&0].status);
    };
    assert_eq!(score.to_bits(), ((steps[0] + steps[1]) / 2.0).to_bits());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--estimate` of a config whose critic takes the free energy at the sampler's final point
/// (the shipped study-b.toml): the QPU code path reports no point, so the estimate pins it to
/// the annealer's own and runs, where the plain local-sapi sampler is refused as before.
#[test]
fn an_estimate_runs_for_a_critic_at_the_samplers_final_point() {
    let mut config = load(&config_path("study-b")).unwrap();
    config.settings.runs = 3;
    config.interactions = vec![6];
    config.evaluation_episodes = 5;
    config.algorithms = vec![Algorithm::Hybrid];
    config.real.clear();
    config.annealer.steps = 10;
    config.hybrid.agent.actor_layers = vec![8];
    config.hybrid.agent.batch_size = 4;
    config.hybrid.critic.cell_rows = 1;
    config.hybrid.critic.cell_cols = 1;
    assert_eq!(
        config.hybrid.critic.free_energy_point,
        qbm_rl::PointSource::Sampler
    );
    let text = kind::estimate::<Kind>(&config).unwrap();
    assert!(
        text.contains("times 3 runs") && text.contains("| hybrid | 1 | "),
        "{text}"
    );
    let mut on_local_sapi = config.clone();
    on_local_sapi.settings.sampler = SamplerChoice::LocalSapi;
    let err = format!("{:#}", validate(&on_local_sapi).unwrap_err());
    assert!(
        err.contains("free_energy_beta cannot come from sampler"),
        "{err}"
    );
}
