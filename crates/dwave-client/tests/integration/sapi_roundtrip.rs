#![allow(clippy::unwrap_used)]
//! The Rust client against the local server, without faults.

use crate::common;

use dwave_client::codec::{ProblemType, StructuredProblem};
use dwave_client::{ClientError, Job, SolverFilter};
use ising_model::exact;

/// A frustrated 8-spin problem on one Chimera cell (qubits 0..8), small enough for brute force.
fn cell_problem() -> StructuredProblem {
    let couplers: Vec<(usize, usize, f64)> = (0..4)
        .flat_map(|a| (4..8).map(move |b| (a, b, if (a + b) % 3 == 0 { 0.8 } else { -0.6 })))
        .collect();
    StructuredProblem::new(
        ProblemType::Ising,
        (0..8).map(|q| (q, 0.1 * q as f64 - 0.3)),
        couplers,
        1.5,
    )
    .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn solvers_are_listed_and_selected() {
    let server = common::server().await;
    let client = common::client(&server);
    let solvers = client.solvers().await.unwrap();
    assert_eq!(solvers.len(), 2);
    let pegasus = client
        .select_solver(&SolverFilter {
            topology: Some("pegasus".into()),
            ..SolverFilter::default()
        })
        .await
        .unwrap();
    assert_eq!(pegasus.name(), "sim_pegasus_2");
    assert_eq!(pegasus.working_graph().unwrap().nodes().len(), 40);
    let err = client.solver("no_such_solver").await.unwrap_err();
    assert!(matches!(err, ClientError::SolverNotFound { .. }), "{err}");
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn raw_and_histogram_answers_decode_to_the_ground_state() {
    let server = common::server().await;
    let client = common::client(&server);
    let solver = client.solver("sim_chimera_2").await.unwrap();
    let problem = cell_problem();
    // The exact ground state energy by enumeration (active qubits 0..8 map to spins 0..8).
    let ising = ising_model::Ising::new(
        (0..8).map(|q| problem.linear()[&q]).collect(),
        problem.quadratic().iter().map(|(&(a, b), &j)| (a, b, j)),
    )
    .unwrap()
    .with_offset(problem.offset)
    .unwrap();
    let ground = exact::ground_states(&ising).unwrap().energy;
    let jobs = [
        Job::new(problem.clone())
            .param("num_reads", 50)
            .param("answer_mode", "raw")
            .param("x_seed", 1),
        Job::new(problem.clone())
            .param("num_reads", 50)
            .param("answer_mode", "histogram")
            .label("hist"),
    ];
    let answers = client.sample(&solver, &jobs, None).await.unwrap();
    let raw = answers[0].as_ref().unwrap();
    assert_eq!(raw.num_solutions(), 50);
    assert_eq!(raw.active_variables, (0..8).collect::<Vec<_>>());
    assert_eq!(raw.num_variables, 32);
    // The server sends energies without the offset and no `offset`; the client adds the
    // submitted one, as the official client does. Each energy matches its solution.
    assert_eq!(raw.offset, Some(problem.offset));
    for r in 0..raw.num_solutions() {
        let e = problem.energy(&raw.active_variables, raw.solution(r));
        assert!((e - raw.energies[r]).abs() < 1e-12);
    }
    let hist = answers[1].as_ref().unwrap();
    assert_eq!(hist.num_occurrences.iter().sum::<u64>(), 50);
    assert!(hist.energies.windows(2).all(|w| w[0] <= w[1]));
    // The paper's SA schedule (180 steps, kT -> 0) finds the 8-spin ground state.
    assert!(
        (hist.energies[0] - ground).abs() < 1e-9,
        "{} vs {ground}",
        hist.energies[0]
    );
    assert_eq!(server.received()["hist"], 1);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn answers_carry_the_published_timing_model_and_the_extended_j_range_is_honoured() {
    use dwave_client::timing::{ProblemTimingData, TimingRequest};
    let server = common::server().await;
    let client = common::client(&server);
    let solver = client.solver("sim_chimera_2").await.unwrap();
    let model = solver.problem_timing_data().unwrap().unwrap();
    assert_eq!(model, ProblemTimingData::advantage_4_1());
    let job = Job::new(cell_problem())
        .param("num_reads", 10)
        .param("annealing_time", 50.0)
        .param("readout_thermalization", 5.0)
        .param("answer_mode", "raw");
    let answers = client.sample(&solver, &[job], None).await.unwrap();
    let request = TimingRequest {
        annealing_time: Some(50.0),
        readout_thermalization: Some(5.0),
        ..TimingRequest::new(8, 10)
    };
    assert_eq!(
        answers[0].as_ref().unwrap().timing,
        model.estimate(&request).unwrap().to_map()
    );
    // Without auto_scale, J down to -2 (extended_j_range [-2, 1]) is taken; -2.5 and 1.5 not.
    let with_j = |j: f64| {
        let problem = StructuredProblem::new(ProblemType::Ising, [(0, 0.1)], [(0, 4, j)], 0.0);
        Job::new(problem.unwrap())
            .param("auto_scale", false)
            .param("num_reads", 5)
    };
    let jobs = [with_j(-1.5), with_j(-2.5), with_j(1.5)];
    let answers = client.sample(&solver, &jobs, None).await.unwrap();
    assert!(answers[0].is_ok(), "{:?}", answers[0]);
    for (k, answer) in answers[1..].iter().enumerate() {
        let err = format!("{}", answer.as_ref().unwrap_err());
        assert!(
            err.contains("extended_j_range [-2, 1]"),
            "job {}: {err}",
            k + 1
        );
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn local_checks_and_server_errors_are_typed() {
    let server = common::server().await;
    let client = common::client(&server);
    let solver = client.solver("sim_chimera_2").await.unwrap();
    let bad_param = Job::new(cell_problem()).param("anneal_schedule", "[]");
    let err = client
        .sample(&solver, &[bad_param], None)
        .await
        .unwrap_err();
    assert!(matches!(err, ClientError::UnknownParameter { .. }), "{err}");
    let too_many = Job::new(cell_problem()).param("num_reads", 20_000);
    assert!(matches!(
        client.sample(&solver, &[too_many], None).await.unwrap_err(),
        ClientError::ParameterOutOfRange { .. }
    ));
    // x_ parameters pass the local check; the server rejects this one's value.
    let bad_seed = Job::new(cell_problem()).param("x_seed", "seven");
    let answers = client.sample(&solver, &[bad_seed], None).await.unwrap();
    assert!(
        matches!(&answers[0], Err(ClientError::Rejected { code: 400, .. })),
        "{:?}",
        answers[0]
    );
    // A wrong token is an authentication error.
    let mut config = client.config().clone();
    config.token = dwave_client::ApiToken::new("wrong");
    let stranger = dwave_client::Client::new(config).unwrap();
    assert!(matches!(
        stranger.solvers().await.unwrap_err(),
        ClientError::Authentication { .. }
    ));
    assert_eq!(server.problems_received(), 0);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regions_resolve_through_the_metadata_api() {
    use dwave_client::{ClientConfig, ConfigOptions, resolve_region};
    let server = common::server().await;
    let metadata = format!("http://{}/metadata/v1/", server.addr());
    let env = |metadata: String| {
        move |key: &str| match key {
            "DWAVE_API_TOKEN" => Some(common::TOKEN.to_string()),
            "DWAVE_METADATA_API_ENDPOINT" => Some(metadata.clone()),
            _ => None,
        }
    };
    let region = |r: &str| ConfigOptions {
        region: Some(r.into()),
        ..ConfigOptions::default()
    };
    let mut config =
        ClientConfig::resolve(region("eu-central-1"), &env(metadata.clone()), &[]).unwrap();
    assert!(config.needs_region_lookup());
    resolve_region(&mut config).await.unwrap();
    assert_eq!(config.endpoint, server.endpoint());
    // The resolved endpoint works.
    assert_eq!(
        dwave_client::Client::new(config)
            .unwrap()
            .solvers()
            .await
            .unwrap()
            .len(),
        2
    );
    // A region the Metadata API does not list is an error naming it.
    let mut config = ClientConfig::resolve(region("mars-1"), &env(metadata.clone()), &[]).unwrap();
    let err = resolve_region(&mut config).await.unwrap_err();
    assert!(err.to_string().contains("mars-1"), "{err}");
    // An unreachable Metadata API falls back to the regional pattern of a known region.
    let mut config = ClientConfig::resolve(
        region("na-east-1"),
        &env("http://127.0.0.1:9/metadata/v1/".into()),
        &[],
    )
    .unwrap();
    config.request_timeout = std::time::Duration::from_secs(1);
    resolve_region(&mut config).await.unwrap();
    assert_eq!(
        config.endpoint,
        "https://na-east-1.cloud.dwavesys.com/sapi/v2/"
    );
    // The default region with the default Metadata API needs no call at all.
    let only_token = |key: &str| (key == "DWAVE_API_TOKEN").then(|| "t".to_string());
    let config = ClientConfig::resolve(ConfigOptions::default(), &only_token, &[]).unwrap();
    assert!(!config.needs_region_lookup());
    assert_eq!(config.endpoint, dwave_client::DEFAULT_ENDPOINT);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn backoff_polling_also_gets_the_answer() {
    let server = common::server().await;
    let mut config = common::client(&server).config().clone();
    config.poll_strategy = dwave_client::PollStrategy::Backoff;
    let client = dwave_client::Client::new(config).unwrap();
    let solver = client.solver("sim_chimera_2").await.unwrap();
    let job = Job::new(cell_problem())
        .param("num_reads", 5)
        .param("answer_mode", "raw");
    let answers = client.sample(&solver, &[job], None).await.unwrap();
    assert_eq!(answers[0].as_ref().unwrap().num_solutions(), 5);
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn qubo_problems_and_defective_solvers() {
    use dwave_client::server::{LocalSapi, ServerConfig, SimulatedSolver};
    // Qubit 3 and coupler (0, 5) broken: the solver does not list them.
    let solver = SimulatedSolver::chimera("defective", 1)
        .unwrap()
        .with_defects(vec![3], vec![(0, 5)]);
    let server = LocalSapi::start(ServerConfig::new(vec![solver]))
        .await
        .unwrap();
    let client = common::client(&server);
    let solver = client.solver("defective").await.unwrap();
    assert!(!solver.properties.qubits.contains(&3));
    assert!(!solver.properties.couplers.contains(&(0, 5)));
    assert_eq!(solver.working_graph().unwrap().nodes().len(), 7);
    for (a, b) in [(3, 4), (0, 5)] {
        let off = StructuredProblem::new(ProblemType::Ising, [], [(a, b, 1.0)], 0.0).unwrap();
        let err = client
            .sample(&solver, &[Job::new(off)], None)
            .await
            .unwrap_err();
        assert!(matches!(err, ClientError::ProblemStructure { .. }), "{err}");
    }
    // A QUBO, -x0 - x4 + 0.5 x1 + 2 x0 x4 - x1 x4 + 3: its minimum is x = (0, 1, 1) over
    // (x0, x1, x4), E = -1 + 0.5 - 1 + 3 = 1.5 (by hand over the 8 states).
    let qubo = StructuredProblem::new(
        ProblemType::Qubo,
        [(0, -1.0), (4, -1.0), (1, 0.5)],
        [(0, 4, 2.0), (1, 4, -1.0)],
        3.0,
    )
    .unwrap();
    let job = Job::new(qubo.clone())
        .param("num_reads", 20)
        .param("answer_mode", "histogram");
    let answers = client.sample(&solver, &[job], None).await.unwrap();
    let answer = answers[0].as_ref().unwrap();
    assert_eq!(answer.active_variables, vec![0, 1, 4]);
    assert!(answer.values.iter().all(|&v| v == 0 || v == 1));
    assert_eq!(answer.solution(0), &[0, 1, 1]);
    assert!(
        (answer.energies[0] - 1.5).abs() < 1e-12,
        "{}",
        answer.energies[0]
    );
    for r in 0..answer.num_solutions() {
        let e = qubo.energy(&answer.active_variables, answer.solution(r));
        assert!((e - answer.energies[r]).abs() < 1e-12);
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unknown_id_fails_alone() {
    let server = common::server().await;
    let client = common::client(&server);
    let solver = client.solver("sim_chimera_2").await.unwrap();
    let job = Job::new(cell_problem()).param("num_reads", 3);
    let real = client
        .submit(&solver, &[job])
        .await
        .unwrap()
        .remove(0)
        .unwrap();
    let mut ghost = real.clone();
    ghost.id = "no-such-problem".into();
    let results = client.wait(vec![ghost, real], None).await;
    assert!(
        matches!(&results[0], Err(ClientError::Api { status: 404, .. })),
        "{:?}",
        results[0]
    );
    assert!(results[1].is_ok(), "{:?}", results[1]);
    server.shutdown().await;
}
