#![allow(clippy::unwrap_used)]
//! The Rust client against the local server through every fault mode. For each: the call
//! either succeeds with the right answer or fails with the typed error, and the server saw the
//! problem exactly once (or, where the fault refuses the submission, never).
//!
//! `cargo test -p dwave-client --test integration fault_matrix -- --nocapture` prints the matrix.

use crate::common;

use std::time::Duration;

use dwave_client::codec::{Answer, ProblemType, StructuredProblem};
use dwave_client::server::{ArmedFault, Fault, LocalSapi, Route};
use dwave_client::{Client, ClientError, Job};

/// A ferromagnetic ring on one Chimera cell with a field: its ground state is all spins -1,
/// energy -8 * 0.5 (couplers) - 8 * 0.25 (fields) = -6, which the paper's SA finds.
fn ring() -> StructuredProblem {
    let couplers: Vec<(usize, usize, f64)> = (0..4)
        .flat_map(|a| (4..8).map(move |b| (a, b, -0.25)))
        .collect();
    StructuredProblem::new(ProblemType::Ising, (0..8).map(|q| (q, 0.25)), couplers, 0.0).unwrap()
}

fn is_right(answer: &Answer) -> bool {
    answer.num_occurrences.iter().sum::<u64>() == 10
        && (answer.energies[0] - -6.0).abs() < 1e-9
        && answer.solution(0).iter().all(|&s| s == -1)
}

/// Arms `faults`, samples one labelled problem, and returns the outcome with how many times
/// the server saw it.
async fn run(
    server: &LocalSapi,
    client: &Client,
    label: &str,
    faults: &[ArmedFault],
    deadline: Option<Duration>,
) -> (Result<Answer, ClientError>, u32) {
    for fault in faults {
        server.arm(fault.clone());
    }
    let solver = client.solver("sim_chimera_2").await.unwrap();
    let job = Job::new(ring()).param("num_reads", 10).label(label);
    let outcome = match client.sample(&solver, &[job], deadline).await {
        Ok(mut answers) => answers.remove(0),
        Err(e) => Err(e),
    };
    let seen = server.received().get(label).copied().unwrap_or(0);
    let shown = match &outcome {
        Ok(a) => format!("ok (E0 = {}, right = {})", a.energies[0], is_right(a)),
        Err(e) => format!("error: {e}"),
    };
    // A leading newline: the test harness's own "test ... " may still be on the line.
    println!("\n| {label:<29} | seen {seen} | {shown}");
    (outcome, seen)
}

fn armed(route: Route, fault: Fault, count: u32) -> ArmedFault {
    ArmedFault {
        route,
        fault,
        count,
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn faults_that_the_client_rides_out() {
    let server = common::server().await;
    let client = common::client(&server);
    let cases = [
        ("none", vec![]),
        (
            "poll 429 Retry-After x2",
            vec![armed(
                Route::Poll,
                Fault::RateLimited { retry_after_s: 1 },
                2,
            )],
        ),
        (
            "answer 429 Retry-After",
            vec![armed(
                Route::Answer,
                Fault::RateLimited { retry_after_s: 1 },
                1,
            )],
        ),
        (
            "poll 503 x2 (no Retry-After)",
            vec![armed(
                Route::Poll,
                Fault::ServerError {
                    status: 503,
                    retry_after_s: None,
                },
                2,
            )],
        ),
        (
            "poll 500",
            vec![armed(
                Route::Poll,
                Fault::ServerError {
                    status: 500,
                    retry_after_s: None,
                },
                1,
            )],
        ),
        (
            "slow anneal past poll timeout",
            vec![armed(
                Route::Submit,
                Fault::SlowAnneal {
                    delay: Duration::from_millis(2500),
                },
                1,
            )],
        ),
        (
            "poll truncated body",
            vec![armed(Route::Poll, Fault::TruncatedBody, 1)],
        ),
        (
            "answer truncated body",
            vec![armed(Route::Answer, Fault::TruncatedBody, 1)],
        ),
        (
            "solvers truncated body",
            vec![armed(Route::Solvers, Fault::TruncatedBody, 1)],
        ),
        (
            "submit dropped after accept",
            vec![armed(Route::Submit, Fault::DropAfterAccept, 1)],
        ),
        (
            "drop + list 429",
            vec![
                armed(Route::Submit, Fault::DropAfterAccept, 1),
                armed(Route::List, Fault::RateLimited { retry_after_s: 1 }, 1),
            ],
        ),
    ];
    for (label, faults) in cases {
        let (outcome, seen) = run(
            &server,
            &client,
            label,
            &faults,
            Some(Duration::from_secs(30)),
        )
        .await;
        let answer = outcome.unwrap_or_else(|e| panic!("{label}: {e}"));
        assert!(is_right(&answer), "{label}: wrong answer {answer:?}");
        assert_eq!(seen, 1, "{label}: the server saw the problem {seen} times");
    }
    server.shutdown().await;
}

/// What a failing case must end with.
type Expect = fn(&ClientError) -> bool;

/// One failing case: label, faults, deadline, the error expected, times the server saw it.
type FailingCase = (&'static str, Vec<ArmedFault>, Option<Duration>, Expect, u32);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn faults_that_fail_with_a_typed_error() {
    let server = common::server().await;
    let client = common::client(&server);
    let failing = |message: &str| Fault::FailProblem {
        message: message.into(),
    };
    let slow = Fault::SlowAnneal {
        delay: Duration::from_secs(4),
    };
    let cases: Vec<FailingCase> = vec![
        (
            "submit 429",
            vec![armed(
                Route::Submit,
                Fault::RateLimited { retry_after_s: 1 },
                1,
            )],
            None,
            |e| matches!(e, ClientError::Api { status: 429, .. }),
            0, // a refused POST is not retried
        ),
        (
            "submit 500",
            vec![armed(
                Route::Submit,
                Fault::ServerError {
                    status: 500,
                    retry_after_s: None,
                },
                1,
            )],
            None,
            |e| matches!(e, ClientError::Api { status: 500, .. }),
            0,
        ),
        (
            "answer 500",
            vec![armed(
                Route::Answer,
                Fault::ServerError {
                    status: 500,
                    retry_after_s: None,
                },
                1,
            )],
            None,
            |e| matches!(e, ClientError::Api { status: 500, .. }),
            1,
        ),
        (
            "answer malformed body",
            vec![armed(Route::Answer, Fault::MalformedBody, 1)],
            None,
            |e| matches!(e, ClientError::InvalidResponse { .. }),
            1,
        ),
        (
            "poll malformed body",
            vec![armed(Route::Poll, Fault::MalformedBody, 1)],
            None,
            |e| matches!(e, ClientError::InvalidResponse { .. }),
            1,
        ),
        (
            "problem fails",
            vec![armed(
                Route::Submit,
                failing("Problem could not be programmed (injected)"),
                1,
            )],
            None,
            |e| matches!(e, ClientError::ProblemFailed { message, .. } if message.contains("programmed")),
            1,
        ),
        (
            "solver offline",
            vec![armed(Route::Submit, failing("Solver is offline"), 1)],
            None,
            |e| matches!(e, ClientError::SolverOffline { .. }),
            1,
        ),
        (
            "deadline before the answer",
            vec![armed(Route::Submit, slow, 1)],
            Some(Duration::from_millis(1500)),
            |e| matches!(e, ClientError::Deadline { .. }),
            1,
        ),
        (
            "poll 429 x11 (retries spent)",
            vec![armed(
                Route::Poll,
                Fault::RateLimited { retry_after_s: 0 },
                11,
            )],
            None,
            |e| matches!(e, ClientError::Api { status: 429, .. }),
            1,
        ),
    ];
    for (label, faults, deadline, expected, times) in cases {
        let (outcome, seen) = run(&server, &client, label, &faults, deadline).await;
        match outcome {
            Err(e) => assert!(expected(&e), "{label}: unexpected error {e:?}"),
            Ok(answer) => panic!("{label}: succeeded with {answer:?}"),
        }
        assert_eq!(
            seen, times,
            "{label}: the server saw the problem {seen} times"
        );
    }
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cancelled_problem_fails_as_cancelled() {
    let server = common::server().await;
    let client = common::client(&server);
    server.arm(armed(
        Route::Submit,
        Fault::SlowAnneal {
            delay: Duration::from_secs(3),
        },
        1,
    ));
    let solver = client.solver("sim_chimera_2").await.unwrap();
    let submitted = client
        .submit(&solver, &[Job::new(ring()).label("cancel me")])
        .await
        .unwrap();
    let status = submitted.into_iter().next().unwrap().unwrap();
    assert_eq!(status.status, "PENDING");
    let cancelled = client
        .cancel(std::slice::from_ref(&status.id))
        .await
        .unwrap();
    assert_eq!(cancelled[0]["status"], "CANCELLED");
    let outcome = client.wait(vec![status.clone()], None).await.remove(0);
    assert!(
        matches!(outcome, Err(ClientError::Cancelled { .. })),
        "{outcome:?}"
    );
    tokio::time::sleep(Duration::from_millis(3500)).await;
    assert_eq!(
        server.lifecycle(&status.id),
        Some(dwave_client::server::Lifecycle::Cancelled)
    );
    println!(
        "\n| {:<29} | seen 1 | error: {}",
        "cancelled while pending",
        outcome.unwrap_err()
    );
    server.shutdown().await;
}
