//! AWAKE: the response matrix against the reference and against tracking, episodes, bad
//! input, and the SVD baseline on the nominal line and on the machine stand-in.

#![allow(clippy::unwrap_used)]

use beamline_envs::tfs::TfsTable;
use beamline_envs::{
    Action, Awake, AwakeConfig, AwakeLine, Env, EnvError, MachineErrors, Plane, ResponseMatrix,
    StepInfo, SvdCorrector, TimeLimit,
};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn reference(plane: Plane) -> (ResponseMatrix, Vec<String>, Vec<String>) {
    let text = match plane {
        Plane::Horizontal => include_str!("../../data/awake_response_matrix_H_10x10.csv"),
        Plane::Vertical => include_str!("../../data/awake_response_matrix_V_10x10.csv"),
    };
    ResponseMatrix::from_csv(text).unwrap()
}

#[test]
fn response_matches_the_reference_and_tracking() {
    for plane in [Plane::Horizontal, Plane::Vertical] {
        let line = AwakeLine::tt43(plane).unwrap();
        assert_eq!((line.bpms().len(), line.correctors().len()), (10, 10));
        assert_eq!(line.elements()[line.bpms()[0]].name, "BPM.430039");
        assert_eq!(
            line.elements()[*line.correctors().last().unwrap()].name,
            "MCAWA.412349"
        );
        let formula = line.response();
        let (expected, bpms, correctors) = reference(plane);
        let names = |idx: &[usize]| {
            idx.iter()
                .map(|&e| line.elements()[e].name.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(names(line.bpms()), bpms);
        assert_eq!(names(line.correctors()), correctors);
        let tracked = line.tracked_response(&[]).unwrap();
        for i in 0..10 {
            for j in 0..10 {
                assert!(
                    (formula.get(i, j) - expected.get(i, j)).abs() < 1e-9,
                    "{plane:?} R[{i}][{j}]"
                );
                assert!(
                    (tracked.get(i, j) - formula.get(i, j)).abs() < 1e-9,
                    "{plane:?} tracked R[{i}][{j}]"
                );
            }
        }
    }
}

#[test]
fn singular_values_match_the_data_readme() {
    let svd =
        SvdCorrector::new(&AwakeLine::tt43(Plane::Horizontal).unwrap().response(), 0.0).unwrap();
    let expected = [50.5, 5.25, 1.75, 0.84, 0.78, 0.53, 0.32, 0.31, 0.26, 0.18];
    for (s, e) in svd.singular_values().iter().zip(expected) {
        assert!((s - e).abs() < 0.006, "{:?}", svd.singular_values());
    }
}

#[test]
fn bad_actions_are_errors() {
    let mut env = Awake::new(AwakeConfig::default()).unwrap();
    assert!(matches!(
        env.step(&Action::Continuous(vec![0.0; 10])),
        Err(EnvError::NeedsReset(_))
    ));
    env.reset(&mut Xoshiro256PlusPlus::seed_from_u64(1))
        .unwrap();
    let mut nan = vec![0.0; 10];
    nan[3] = f64::NAN;
    assert!(matches!(
        env.step(&Action::Continuous(nan)),
        Err(EnvError::NonFiniteAction { index: 3, .. })
    ));
    assert!(matches!(
        env.step(&Action::Continuous(vec![0.0; 9])),
        Err(EnvError::WrongAction { .. })
    ));
    assert!(matches!(
        env.step(&Action::Continuous(vec![1.5; 10])),
        Err(EnvError::WrongAction { .. })
    ));
    assert!(matches!(
        env.step(&Action::Discrete(0)),
        Err(EnvError::WrongAction { .. })
    ));
    let bad = AwakeConfig {
        errors: MachineErrors {
            bpm_noise_mm: -1.0,
            ..MachineErrors::default()
        },
        ..AwakeConfig::default()
    };
    assert!(
        Awake::new(bad)
            .unwrap_err()
            .to_string()
            .starts_with("errors.bpm_noise_mm")
    );
}

#[test]
fn episodes_end_on_objective_loss_or_step_limit() {
    let mut env = TimeLimit::new(Awake::new(AwakeConfig::default()).unwrap(), 10).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    env.reset(&mut rng).unwrap();
    // Doing nothing: truncated after 10 steps unless the initial state is already good.
    let mut last = None;
    for _ in 0..10 {
        let step = env.step(&Action::Continuous(vec![0.0; 10])).unwrap();
        let ended = step.terminated || step.truncated;
        last = Some(step);
        if ended {
            break;
        }
    }
    let last = last.unwrap();
    assert!(
        last.truncated || last.info == StepInfo::ObjectiveReached,
        "{last:?}"
    );
    // Kicking everything one way repeatedly loses the beam (rms above 15 x objective).
    let mut env = Awake::new(AwakeConfig::default()).unwrap();
    env.reset(&mut rng).unwrap();
    let mut lost = false;
    for _ in 0..20 {
        let step = env.step(&Action::Continuous(vec![1.0; 10])).unwrap();
        if step.terminated {
            lost = step.info == StepInfo::BeamLost;
            break;
        }
    }
    assert!(lost);
}

/// Runs the SVD baseline for `episodes` episodes of at most 10 steps and returns the success
/// rate and the mean number of steps of the successful ones.
fn svd_episodes(config: AwakeConfig, episodes: usize, seed: u64) -> (f64, f64) {
    let env = Awake::new(config).unwrap();
    let svd = SvdCorrector::new(env.nominal_response(), 0.0).unwrap();
    let mut env = TimeLimit::new(env, 10).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let (mut successes, mut steps) = (0, 0);
    for _ in 0..episodes {
        let mut obs = env.reset(&mut rng).unwrap();
        loop {
            let step = env.step(&svd.action(env.inner(), &obs)).unwrap();
            obs = step.observation;
            if step.terminated || step.truncated {
                if step.info == StepInfo::ObjectiveReached {
                    successes += 1;
                    steps += env.steps();
                }
                break;
            }
        }
    }
    (
        successes as f64 / episodes as f64,
        steps as f64 / successes.max(1) as f64,
    )
}

#[test]
fn svd_reaches_the_objective_in_one_step_on_the_nominal_line() {
    let config = AwakeConfig {
        initial_worse_than_objective: true,
        ..AwakeConfig::default()
    };
    let (rate, steps) = svd_episodes(config, 500, 7);
    assert_eq!((rate, steps), (1.0, 1.0));
}

#[test]
fn svd_degrades_gracefully_on_the_machine_stand_in() {
    // Prints the table quoted in the issue note:
    // `cargo test -p beamline-envs --test integration awake -- --nocapture`.
    let mut last_rate = 1.0;
    for (quad, noise, cal) in [
        (0.0, 0.0, 0.0),
        (0.02, 0.05, 0.02),
        (0.05, 0.1, 0.05),
        (0.1, 0.2, 0.1),
        (0.2, 0.5, 0.2),
    ] {
        let errors = MachineErrors {
            quad_gradient_rel: quad,
            bpm_noise_mm: noise,
            bpm_calibration_rel: cal,
            corrector_calibration_rel: cal,
            seed: 42,
        };
        let config = AwakeConfig {
            initial_worse_than_objective: true,
            errors,
            ..AwakeConfig::default()
        };
        let (rate, steps) = svd_episodes(config, 500, 8);
        eprintln!(
            "quad {quad:.2} noise {noise:.2} mm calibration {cal:.2}: success {:.1} %, mean steps {steps:.2}",
            rate * 100.0
        );
        // Small errors keep nearly every correction successful; larger ones cost steps first.
        if quad <= 0.05 {
            assert!(rate > 0.98, "{rate}");
        }
        assert!(rate <= last_rate + 0.02);
        last_rate = rate;
    }
}

#[test]
fn default_step_limit_and_seeding() {
    let run = |seed: u64| {
        let mut env = Awake::new(AwakeConfig::default()).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let mut trace = env.reset(&mut rng).unwrap();
        let mut steps = 0;
        loop {
            let step = env.step(&Action::Continuous(vec![0.0; 10])).unwrap();
            steps += 1;
            trace.extend(step.observation);
            if step.terminated || step.truncated {
                assert!(step.terminated || (steps == 10 && step.info == StepInfo::StepLimit));
                break;
            }
        }
        assert!(matches!(
            env.step(&Action::Continuous(vec![0.0; 10])),
            Err(EnvError::NeedsReset(_))
        ));
        trace
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5), run(6));
    // With noise, the same seed still gives the same episode.
    let noisy = |seed: u64| {
        let errors = MachineErrors {
            bpm_noise_mm: 0.3,
            seed: 1,
            ..MachineErrors::default()
        };
        let mut env = Awake::new(AwakeConfig {
            errors,
            ..AwakeConfig::default()
        })
        .unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        env.reset(&mut rng).unwrap();
        env.step(&Action::Continuous(vec![0.1; 10]))
            .unwrap()
            .observation
    };
    assert_eq!(noisy(3), noisy(3));
}

#[test]
fn unphysical_or_broken_optics_are_refused_by_file_line_and_column() {
    // The shipped table with one BPM's BETX (line 61, the 7th field) replaced, and with a second
    // table appended: each an error naming the place, never a response matrix of NaN or a panic.
    let text = include_str!("../../data/awake_electron_tt43_twiss.tfs");
    let line = 61;
    let with_betx = |value: &str| -> String {
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        let fields: Vec<&str> = lines[line - 1].split_whitespace().collect();
        assert_eq!(fields[0], "\"BPM.430039\"");
        lines[line - 1] = lines[line - 1].replacen(fields[6], value, 1);
        lines.join("\n")
    };
    for (value, what) in [
        ("nan", "NaN is not a finite number"),
        ("1e400", "inf is not a finite number"),
        ("-5.58", "-5.58 must be positive"),
    ] {
        let table = TfsTable::parse(&with_betx(value), "tt43.tfs").unwrap();
        let err = AwakeLine::from_tfs(&table, Plane::Horizontal)
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            format!("tt43.tfs:{line}: column BETX: {what}"),
            "{value}"
        );
    }
    let twice = format!("{text}\n* NAME KEYWORD\n$ %s %s\n \"X\" \"MARKER\"\n");
    let err = TfsTable::parse(&twice, "tt43.tfs").unwrap_err().to_string();
    assert!(
        err.contains("a second * line (the first is line 46)"),
        "{err}"
    );
}

#[test]
fn a_duplicated_column_is_refused_by_file_line_and_column() {
    // The shipped table with its SIGMA_X column renamed BETX: two columns of one name, of which
    // the first (the beam size, not the beta function) used to be read silently (R[0][0] 0.000174
    // instead of 0.910).
    let text = include_str!("../../data/awake_electron_tt43_twiss.tfs");
    let header = text.lines().nth(45).unwrap();
    assert!(header.starts_with("* NAME") && header.contains(" SIGMA_X "));
    let twice = text.replacen(" SIGMA_X ", " BETX    ", 1);
    let err = TfsTable::parse(&twice, "tt43.tfs")
        .and_then(|t| AwakeLine::from_tfs(&t, Plane::Horizontal))
        .map(|line| line.response().get(0, 0))
        .unwrap_err()
        .to_string();
    assert_eq!(
        err,
        "tt43.tfs:46: column BETX appears twice (columns 5 and 7)"
    );
}
