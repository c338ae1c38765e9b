//! Study A end to end, through the library's public entry points: whole (tiny) studies run,
//! sharded and merged, budgeted and resumed, on the built-in annealer and on the local SAPI
//! server, and every shipped config loaded and checked.

use std::path::Path;

use std::path::PathBuf;
use studies::kind;
use studies::runner::Launch;
use studies::study_a::*;

fn run(config: &StudyConfig, out: &Path) -> anyhow::Result<Vec<RunResult>> {
    kind::run_with::<Kind>(config, out, &Launch::default())
}

fn load(path: &Path) -> anyhow::Result<StudyConfig> {
    kind::load::<Kind>(path)
}
use sqa::Annealer;

fn tiny() -> StudyConfig {
    let mut config =
        load(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/study-a.toml"))
            .unwrap();
    config.settings.runs = 2;
    config.training_steps = vec![3, 6];
    config.optimality_states = 20;
    config.settings.threads = 2;
    config.ferl.batch_size = 4;
    config.annealer.steps = 30;
    // ferl and dqn as the study's lists say; each variant with replay at 3 steps.
    config.plans.clear();
    for name in config.variants.keys() {
        let plan = PlanOverride {
            replay: Some(vec![true]),
            training_steps: Some(vec![3]),
            replay_training_steps: None,
        };
        config.plans.insert(format!("ferl-{name}"), plan);
    }
    config
}

#[test]
fn three_shards_merged_are_the_whole_study_number_for_number() {
    let dir = std::env::temp_dir().join(format!("qbm-rl-study-a-shards-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let config = tiny();
    let whole = run(&config, &dir.join("whole")).unwrap();
    let shards: Vec<PathBuf> = (0..3).map(|i| dir.join(format!("shard-{i}"))).collect();
    let mut sizes = Vec::new();
    for (index, out) in shards.iter().enumerate() {
        let shard = Some(studies::runner::Shard { index, count: 3 });
        let launch = studies::runner::Launch {
            shard,
            ..Default::default()
        };
        sizes.push(kind::run_with::<Kind>(&config, out, &launch).unwrap().len());
        assert!(!out.join("summary.md").exists(), "a shard writes no report");
    }
    assert_eq!(sizes.iter().sum::<usize>(), whole.len(), "{sizes:?}");
    assert!(sizes.iter().all(|&n| n > 0), "{sizes:?}");
    let merged_out = dir.join("merged");
    let foreign = studies::runner::ForeignFiles::Refuse;
    let merged = kind::merge::<Kind>(&config, &shards, &merged_out, foreign).unwrap();
    // Every number but the wall times, bit for bit.
    let numbers = |r: &RunResult| {
        let RunResult {
            key,
            optimality,
            return_optimality,
            episodes,
            anneals,
            ..
        } = r;
        (
            key.clone(),
            optimality.to_bits(),
            return_optimality.to_bits(),
            *episodes,
            *anneals,
        )
    };
    assert_eq!(
        whole.iter().map(numbers).collect::<Vec<_>>(),
        merged.iter().map(numbers).collect::<Vec<_>>()
    );
    assert_eq!(
        std::fs::read_to_string(dir.join("whole/summary.md")).unwrap(),
        std::fs::read_to_string(merged_out.join("summary.md")).unwrap()
    );
    // A shard that lost a record is refused, naming it; so is a shard left out.
    let runs = shards[1].join("runs.jsonl");
    let text = std::fs::read_to_string(&runs).unwrap();
    let rest: Vec<&str> = text.lines().skip(1).collect();
    std::fs::write(&runs, rest.join("\n") + "\n").unwrap();
    let err = format!(
        "{:#}",
        kind::merge::<Kind>(&config, &shards, &dir.join("m2"), foreign).unwrap_err()
    );
    assert!(
        err.contains("1 of the study's") && err.contains("shard 1/3's"),
        "{err}"
    );
    let err = format!(
        "{:#}",
        kind::merge::<Kind>(&config, &shards[..2], &dir.join("m3"), foreign).unwrap_err()
    );
    assert!(
        err.contains("shard 2/3 is not among the 2 folders"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_study_built_for_its_report_starts_no_sampler_and_runs_no_ferl_job() {
    // A QPU config is merged without a token: nothing connects.
    let mut config = tiny();
    config.settings.sampler = SamplerChoice::Dwave;
    let study = StudyA::unstarted(&config).unwrap();
    let ferl = studies::runner::Study::jobs(&study)
        .into_iter()
        .find(|k| k.algorithm.is_ferl())
        .unwrap();
    let err = format!(
        "{:#}",
        studies::runner::Study::run(&study, &ferl, 1).unwrap_err()
    );
    assert!(err.contains("its sampler was not started"), "{err}");
}

#[test]
fn a_qpu_time_budget_stops_the_study_and_a_resume_completes_it_as_an_unbudgeted_run() {
    let dir = std::env::temp_dir().join(format!("qbm-rl-study-a-budget-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut config = tiny();
    config.algorithms = vec![Algorithm::Ferl];
    config.plans.clear();
    config.replay = vec![true];
    config.training_steps = vec![2, 4];
    config.settings.runs = 2;
    config.settings.sampler = SamplerChoice::LocalSapi;
    let whole = run(&config, &dir.join("whole")).unwrap();
    assert_eq!(whole.len(), 4);
    let cheapest = whole
        .iter()
        .map(|r| r.qpu_training_seconds + r.qpu_evaluation_seconds)
        .fold(f64::INFINITY, f64::min);
    assert!(cheapest > 0.0);
    // --estimate: run 0 of each setting on the QPU code path, times the runs; from a config
    // on the built-in annealer too.
    let run0: Vec<&RunResult> = whole.iter().filter(|r| r.key.run == 0).collect();
    let seconds: f64 = run0
        .iter()
        .map(|r| r.qpu_training_seconds + r.qpu_evaluation_seconds)
        .sum();
    let anneals: usize = run0.iter().map(|r| r.anneals).sum();
    let on_sqa = {
        let mut c = config.clone();
        c.settings.sampler = SamplerChoice::Sqa;
        c
    };
    let text = kind::estimate::<Kind>(&on_sqa).unwrap();
    let row = format!(
        "| ferl | 2 | {anneals} | {seconds:.1} | {:.1} |",
        2.0 * seconds
    );
    assert!(text.contains(&row), "{row}\n{text}");
    // A budget below one run's cost: the runs started before it is spent (at most one per
    // thread) finish, no other starts, and no report is written.
    let budgeted = {
        let mut c = config.clone();
        c.settings.qpu_time_budget_s = Some(cheapest / 2.0);
        c
    };
    let out = dir.join("budgeted");
    let first = run(&budgeted, &out).unwrap();
    assert!(
        (1..=config.settings.threads).contains(&first.len()),
        "{}",
        first.len()
    );
    assert!(!out.join("summary.md").exists());
    // The same budget again: spent already, nothing runs.
    assert_eq!(run(&budgeted, &out).unwrap().len(), first.len());
    // Without the budget (the same resolved config) the rest runs, nothing repeated, and
    // every number is the unbudgeted run's.
    let all = run(&config, &out).unwrap();
    let numbers = |r: &RunResult| {
        (
            r.key.clone(),
            r.optimality.to_bits(),
            r.anneals,
            r.qpu_training_seconds.to_bits(),
        )
    };
    assert_eq!(
        all.iter().map(numbers).collect::<Vec<_>>(),
        whole.iter().map(numbers).collect::<Vec<_>>()
    );
    let lines = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 4);
    assert!(out.join("summary.md").exists());
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("## QPU access time"), "{summary}");
    let bad = {
        let mut c = config.clone();
        c.settings.qpu_time_budget_s = Some(-1.0);
        c
    };
    let err = format!("{:#}", run(&bad, &dir.join("bad")).unwrap_err());
    assert!(err.contains("qpu_time_budget_s = -1"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_tiny_study_writes_its_files_and_resumes() {
    let out = std::env::temp_dir().join(format!("qbm-rl-study-a-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let config = tiny();
    let mut config = config;
    config.capacity = Some(CapacityScan {
        layers: vec![1],
        widths: vec![4],
    });
    let first = run(&config, &out).unwrap();
    // ferl and dqn with and without replay, and dqn-1x4 with replay; 2 lengths, 2 runs; the
    // two FERL variants with replay at 3 steps, 2 runs.
    assert_eq!(config.variants.len(), 2);
    assert_eq!(first.len(), (2 * 2 + 1) * 2 * 2 + 2 * 2);
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("| ours: FERL, paper-code mode (the authors' code), with replay |"));
    assert!(summary.contains("| the authors' code, re-run: FERL, with replay"));
    // The paper's number beside each of its agents and replay settings.
    for (agent, steps) in [
        ("FERL, with replay", "10"),
        ("FERL, without replay", "~100 (10x replay gain)"),
        ("DQN, with replay", "380"),
        ("DQN, without replay", "~150000 (400x replay gain)"),
    ] {
        let row = format!("| paper: {agent} | - | {steps} |");
        assert!(summary.contains(&row), "{row}\n{summary}");
    }
    assert!(summary.contains("## Return optimality"));
    assert!(out.join("capacity.svg").exists());
    assert!(
        std::fs::read_to_string(out.join("summary.md"))
            .unwrap()
            .contains("| DQN 1 x 4 | 18 |")
    );
    for file in [
        "config.toml",
        "runs.jsonl",
        "summary.md",
        "summary.json",
        "optimality.svg",
    ] {
        assert!(out.join(file).exists(), "{file}");
    }
    let resolved: StudyConfig =
        toml::from_str(&std::fs::read_to_string(out.join("config.toml")).unwrap()).unwrap();
    // Everything but the thread count, which the numbers do not depend on.
    assert_eq!(resolved, {
        let mut c = config.clone();
        c.settings.threads = 0;
        c
    });
    assert!(
        std::fs::read_to_string(out.join("summary.md"))
            .unwrap()
            .contains("| ferl | true |")
    );
    assert!(
        std::fs::read_to_string(out.join("optimality.svg"))
            .unwrap()
            .starts_with("<svg")
    );
    // Resume: drop half the lines and a torn one; the rerun redoes exactly those, with the
    // same numbers.
    let lines: Vec<String> = std::fs::read_to_string(out.join("runs.jsonl"))
        .unwrap()
        .lines()
        .map(str::to_owned)
        .collect();
    let kept = lines[..8].join("\n") + "\n{\"algorithm\": \"fe";
    std::fs::write(out.join("runs.jsonl"), kept).unwrap();
    let second = run(&config, &out).unwrap();
    assert_eq!(second.len(), first.len());
    for (a, b) in first.iter().zip(&second) {
        assert_eq!(
            (&a.key, a.optimality, a.episodes),
            (&b.key, b.optimality, b.episodes)
        );
    }
    // One thread gives the same numbers.
    let out1 = out.join("one-thread");
    let single = run(
        &{
            let mut c = config;
            c.settings.threads = 1;
            c
        },
        &out1,
    )
    .unwrap();
    for (a, b) in first.iter().zip(&single) {
        assert_eq!((&a.key, a.optimality), (&b.key, b.optimality));
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_resume_with_another_config_is_refused_and_write_errors_fail_the_run() {
    let out = std::env::temp_dir().join(format!("qbm-rl-study-a-claim-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut config = tiny();
    config.algorithms = vec![Algorithm::Dqn];
    config.plans.clear();
    config.replay = vec![true];
    config.training_steps = vec![3];
    config.settings.runs = 1;
    run(&config, &out).unwrap();
    let lines = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    let other = {
        let mut c = config.clone();
        c.settings.runs = 2;
        c
    };
    let err = format!("{:#}", run(&other, &out).unwrap_err());
    assert!(!err.contains("  "), "{err}");
    assert!(
        err.contains("another config") && err.contains("`runs = 1` there, `runs = 2` here"),
        "{err}"
    );
    // Nothing of the earlier runs was touched; the same config still resumes.
    assert_eq!(
        std::fs::read_to_string(out.join("runs.jsonl")).unwrap(),
        lines
    );
    assert_eq!(run(&config, &out).unwrap().len(), 1);
    // A full disk: appending a run is an error naming the file (the workers stop the study
    // on it, keeping what was written).
    let result = run(&config, &out).unwrap().remove(0);
    let disk = std::fs::OpenOptions::new()
        .append(true)
        .open("/dev/full")
        .unwrap();
    let mut writer = studies::runner::JsonLines {
        file: disk,
        path: out.join("runs.jsonl"),
    };
    let json = serde_json::to_string(&result).unwrap();
    let err = studies::runner::RunObserver::finished(&mut writer, &result, &json, "").unwrap_err();
    let err = format!("{err:#}");
    assert!(err.contains("runs.jsonl") && err.contains("space"), "{err}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_tiny_studys_resolved_config_and_summary_are_as_reviewed() {
    // FERL only (the annealer's reads are bit-identical on every CPU path, see sqa's
    // invariants), one length, two runs: the whole of config.toml and summary.md as
    // reviewed. A change to either shows as a snapshot diff (cargo insta review).
    let out = std::env::temp_dir().join(format!("qbm-rl-snapshot-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut config = tiny();
    config.algorithms = vec![Algorithm::Ferl];
    config.plans.clear();
    config.replay = vec![true];
    config.training_steps = vec![3];
    run(&config, &out).unwrap();
    let read = |name: &str| std::fs::read_to_string(out.join(name)).unwrap();
    insta::assert_snapshot!("tiny_config_toml", read("config.toml"));
    insta::assert_snapshot!("tiny_summary_md", read("summary.md"));
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn the_default_folder_is_named_after_the_config_file() {
    assert_eq!(
        studies::runner::default_out(Path::new("configs/study-a-sqa.toml")),
        PathBuf::from("results/study-a-sqa")
    );
}

#[test]
fn the_local_sapi_code_path_gives_the_sqa_numbers() {
    // The same FERL runs with samples from the annealer directly and through SAPI (the
    // local server, DWaveSampler, qp encoding, polling, unembedding): identical results.
    let mut config = tiny();
    config.algorithms = vec![Algorithm::Ferl];
    config.plans.clear();
    config.replay = vec![true];
    config.training_steps = vec![4];
    config.settings.runs = 1;
    let key = RunKey {
        algorithm: Algorithm::Ferl,
        replay: true,
        steps: 4,
        run: 0,
    };
    let run_with = |sampler| {
        let config = {
            let mut c = config.clone();
            c.settings.sampler = sampler;
            c
        };
        let study = StudyA::new(&config).unwrap();
        studies::runner::Study::run(&study, &key, 17).unwrap()
    };
    let a = run_with(SamplerChoice::Sqa);
    let b = run_with(SamplerChoice::LocalSapi);
    assert_eq!(
        (a.optimality, a.episodes, a.anneals),
        (b.optimality, b.episodes, b.anneals)
    );
    assert!(a.anneals > 0);
    // QPU time: none from the annealer; through SAPI, what the server's timing model bills
    // every anneal: its programming time (15.07 ms) plus num_reads reads, each at most
    // 20 us annealing + the longest readout (10^2.3716 us) + 20.54 us delay.
    assert_eq!(
        (a.qpu_training_seconds, a.qpu_evaluation_seconds),
        (0.0, 0.0)
    );
    let model = dwave_client::timing::ProblemTimingData::advantage_4_1();
    let programming =
        (model.typical_programming_time + model.default_programming_thermalization) * 1e-6;
    let reads = (config.annealer.num_reads * config.annealer.replicas) as f64;
    let per_read_max = (20.0 + 10f64.powf(2.371_622) + 20.54) * 1e-6;
    let n = b.anneals as f64;
    assert!(
        b.qpu_training_seconds >= n * programming
            && b.qpu_training_seconds <= n * (programming + reads * per_read_max),
        "{} s for {n} anneals",
        b.qpu_training_seconds
    );
    assert!(b.qpu_evaluation_seconds >= programming);
    // One line of config switches a study over.
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/study-a.toml"),
    )
    .unwrap();
    assert_eq!(text.matches("sampler = \"sqa\"").count(), 1);
    let switched = text.replace("sampler = \"sqa\"", "sampler = \"local-sapi\"");
    let with_line: StudyConfig = toml::from_str(&switched).unwrap();
    assert_eq!(with_line.settings.sampler, SamplerChoice::LocalSapi);
}

/// configs/study-a-qpu.toml end to end, shrunk: the local SAPI server with Advantage's
/// graph, the QBM placed through Chimera-in-Pegasus, QPU time accounted and reported.
#[test]
fn the_qpu_config_runs_end_to_end_against_a_local_advantage() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/study-a-qpu.toml");
    let mut config = load(&path).unwrap();
    assert_eq!(config.settings.sampler, SamplerChoice::LocalSapi);
    assert_eq!(config.settings.local_solver, LocalSolver::Pegasus(16));
    assert_eq!(
        config.settings.dwave.as_ref().map(|d| d.num_reads),
        Some(16)
    );
    config.settings.runs = 1;
    config.training_steps = vec![2];
    config.optimality_states = 10;
    config.settings.threads = 1;
    config.ferl.batch_size = 4;
    config.annealer.steps = 30;
    let dir = std::env::temp_dir().join(format!("qbm-rl-study-a-qpu-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let results = run(&config, &dir).unwrap();
    assert_eq!(results.len(), 1);
    let result = &results[0];
    assert!(result.anneals > 0);
    // At least the timing model's programming time (15.07 ms) per anneal.
    let model = dwave_client::timing::ProblemTimingData::advantage_4_1();
    let programming =
        (model.typical_programming_time + model.default_programming_thermalization) * 1e-6;
    assert!(result.qpu_training_seconds >= result.anneals as f64 * programming);
    let summary = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(summary.contains("## QPU access time"), "{summary}");
    // The resolved config names the local solver (it is not the default).
    let resolved = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(
        resolved.contains("local_solver = \"pegasus-16\""),
        "{resolved}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_study_a_config_loads() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let mut loaded = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("study-a") && name.ends_with(".toml") {
            let config = load(&path).unwrap();
            Annealer::new(config.annealer.clone()).unwrap();
            loaded += 1;
        }
    }
    assert!(loaded >= 3, "{loaded}");
}

#[test]
fn bad_configs_are_rejected_by_name() {
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/study-a.toml"),
    )
    .unwrap();
    let err = toml::from_str::<StudyConfig>(&format!("{text}\nrunz = 3\n")).unwrap_err();
    assert!(err.to_string().contains("runz"), "{err}");
    // A variant's unknown key, a bad value in it, and an algorithm naming no variant: each
    // refused by name before anything is written.
    let out = std::env::temp_dir().join(format!("qbm-rl-bad-variant-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let bad = |edit: &dyn Fn(&mut StudyConfig)| {
        let mut config: StudyConfig = toml::from_str(&text).unwrap();
        edit(&mut config);
        let err = format!("{:#}", run(&config, &out).unwrap_err());
        assert!(!out.exists(), "{err}");
        err
    };
    let err = bad(&|c| {
        let v = c.variants.get_mut("honest").unwrap();
        v.ferl
            .insert("bootstrap_terminals".into(), toml::Value::Boolean(false));
    });
    assert!(
        err.contains("[variants.honest] ferl") && err.contains("bootstrap_terminals"),
        "{err}"
    );
    let err = bad(&|c| {
        let v = c.variants.get_mut("honest").unwrap();
        v.ferl.insert("tau".into(), toml::Value::Float(1.5));
    });
    assert!(err.contains("ferl-honest") && err.contains("tau"), "{err}");
    let err = bad(&|c| c.algorithms.push(Algorithm::FerlVariant("missing".into())));
    assert!(err.contains("\"missing\""), "{err}");
    // An empty study, or one that would score nothing, is an error, not a summary.
    assert!(bad(&|c| c.settings.runs = 0).contains("runs = 0"));
    assert!(bad(&|c| c.optimality_states = 0).contains("optimality_states = 0"));
    assert!(bad(&|c| c.training_steps.clear()).contains("training_steps is empty"));
    assert!(bad(&|c| c.algorithms.clear()).contains("algorithms is empty"));
    assert!(bad(&|c| c.dqn_max_steps = 0).contains("dqn_max_steps = 0"));
    let err = bad(&|c| c.ferl.clip = f64::NAN);
    assert!(err.contains("clip"), "{err}");
    let err = bad(&|c| {
        let plan = c.plans.get_mut("ferl").unwrap();
        plan.replay_training_steps = Some(vec![3, 0]);
    });
    assert!(
        err.contains("[plans.ferl] replay_training_steps = [3, 0]"),
        "{err}"
    );
    let err = bad(&|c| c.plans.get_mut("ferl-honest").unwrap().training_steps = Some(vec![]));
    assert!(
        err.contains("[plans.ferl-honest] training_steps = []"),
        "{err}"
    );
    // A plan whose name no algorithm could have is a typo; one for an algorithm the study
    // could run but does not is ignored (narrowing `algorithms` is a user's first edit).
    let err = bad(&|c| {
        let plan = c.plans["ferl"].clone();
        c.plans.insert("fern".into(), plan);
    });
    assert!(err.contains("[plans.fern] names no algorithm"), "{err}");
    let err = bad(&|c| {
        let plan = c.plans["ferl"].clone();
        c.plans.insert("ferl-absent".into(), plan);
    });
    assert!(err.contains("[plans.ferl-absent]"), "{err}");
    let mut narrowed: StudyConfig = toml::from_str(&text).unwrap();
    narrowed.algorithms = vec![Algorithm::Ferl];
    assert!(narrowed.plans.contains_key("ferl-honest"));
    validate(&narrowed).unwrap();
    // The thread count is not part of the resolved config: a resume may change it.
    let mut threads = narrowed.clone();
    threads.settings.threads = narrowed.settings.threads + 3;
    assert_eq!(
        toml::to_string(&narrowed).unwrap(),
        toml::to_string(&threads).unwrap()
    );
    // The free energy's point: a stated beta that the annealer's final point contradicts
    // is refused unless named an override.
    let err = bad(&|c| c.ferl.free_energy_point = qbm_rl::PointSource::Sampler);
    assert!(
        err.contains("free_energy_beta") && err.contains("disagrees"),
        "{err}"
    );
    // An unknown algorithm name is a TOML error with its position.
    let err = toml::from_str::<StudyConfig>(
        &text.replace("algorithms = [\"ferl\"", "algorithms = [\"ddpg\""),
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("unknown algorithm \"ddpg\"") && err.contains("line"),
        "{err}"
    );
    let err = bad(&|c| c.dqn.lr = f64::NAN);
    assert!(err.contains("[dqn]") && err.contains("lr"), "{err}");
}
