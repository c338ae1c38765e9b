//! SAPI `qp` problems from hostile input: valid encodings with characters changed, dropped or
//! added, random bytes, and graphs that do not match. Decoding gives a problem of finite
//! values or an error, never a panic; the local server answers every mutated submission with a
//! client error (or accepts it) and keeps serving.

#![allow(clippy::unwrap_used)]

use crate::common;

use dwave_client::codec::{ProblemType, QpData, StructuredProblem, decode_problem, encode_problem};
use proptest::prelude::*;

/// A problem on the first `n` qubits of a 0..12 chain and its valid encoding.
fn valid(n: usize) -> (Vec<usize>, Vec<(usize, usize)>, QpData) {
    let qubits: Vec<usize> = (0..12).collect();
    let couplers: Vec<(usize, usize)> = (0..11).map(|i| (i, i + 1)).collect();
    let problem = StructuredProblem::new(
        ProblemType::Ising,
        (0..n).map(|q| (q, 0.25 * q as f64 - 1.0)),
        (1..n).map(|q| (q - 1, q, -0.5)),
        0.5,
    )
    .unwrap();
    let data = encode_problem(&problem, &qubits, &couplers).unwrap();
    (qubits, couplers, data)
}

/// `text` with characters changed (kind 0), dropped (1) or added (2).
fn mutate(text: &str, edits: &[(usize, char, u8)]) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for &(at, c, kind) in edits {
        let at = at % (chars.len() + 1);
        match kind {
            0 if at < chars.len() => chars[at] = c,
            1 if at < chars.len() => {
                chars.remove(at);
            }
            _ => chars.insert(at, c),
        }
    }
    chars.into_iter().collect()
}

fn finite(problem: &StructuredProblem) -> bool {
    problem.linear().values().all(|v| v.is_finite())
        && problem.quadratic().values().all(|v| v.is_finite())
        && problem.offset.is_finite()
}

fn edit() -> impl Strategy<Value = (usize, char, u8)> {
    (
        any::<usize>(),
        prop::sample::select(vec!['A', '/', '+', '=', '_', '-', ' ', '\u{e9}', '\0', 'z']),
        0u8..3,
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn mutated_encodings_decode_finite_or_fail(
        n in 1usize..12,
        lin_edits in prop::collection::vec(edit(), 0..4),
        quad_edits in prop::collection::vec(edit(), 0..4),
        drop_qubits in 0usize..3,
        format_ok in prop::bool::weighted(0.9),
    ) {
        let (qubits, couplers, mut data) = valid(n);
        data.lin = mutate(&data.lin, &lin_edits);
        data.quad = mutate(&data.quad, &quad_edits);
        if !format_ok {
            data.format = "bq".into();
        }
        let qubits = &qubits[..qubits.len() - drop_qubits];
        let decoded = std::panic::catch_unwind(|| {
            decode_problem(&data, ProblemType::Ising, qubits, &couplers)
        });
        match decoded {
            Err(_) => prop_assert!(false, "panicked on {data:?}"),
            Ok(Ok(problem)) => prop_assert!(finite(&problem), "{problem:?}"),
            Ok(Err(e)) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    #[test]
    fn random_bytes_decode_finite_or_fail(
        lin in prop::collection::vec(any::<u8>(), 0..200),
        quad in prop::collection::vec(any::<u8>(), 0..200),
        offset in prop::num::f64::ANY,
    ) {
        let (qubits, couplers, _) = valid(1);
        let data = QpData {
            format: "qp".into(),
            lin: String::from_utf8_lossy(&lin).into_owned(),
            quad: String::from_utf8_lossy(&quad).into_owned(),
            offset,
        };
        let decoded = std::panic::catch_unwind(|| {
            decode_problem(&data, ProblemType::Ising, &qubits, &couplers)
        });
        match decoded {
            Err(_) => prop_assert!(false, "panicked on {data:?}"),
            Ok(Ok(problem)) => prop_assert!(finite(&problem), "{problem:?}"),
            Ok(Err(_)) => {}
        }
    }
}

/// Mutated submission bodies against the running server: none gets a 5xx or kills it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_server_answers_mutated_submissions_and_keeps_serving() {
    let server = common::server().await;
    let description = dwave_client::server::SimulatedSolver::chimera("sim_chimera_2", 2)
        .unwrap()
        .description()
        .unwrap();
    let (qubits, couplers) = (
        description.properties.qubits.clone(),
        description.properties.couplers.clone(),
    );
    let problem = StructuredProblem::new(
        ProblemType::Ising,
        qubits.iter().take(4).map(|&q| (q, 0.5)),
        [],
        0.0,
    )
    .unwrap();
    let data = encode_problem(&problem, &qubits, &couplers).unwrap();
    let body = serde_json::json!([{
        "solver": "sim_chimera_2",
        "type": "ising",
        "data": data,
        "params": {"num_reads": 2},
    }])
    .to_string();
    let url = format!("{}problems/", server.endpoint());
    let http = reqwest::Client::new();
    let post = |text: String| {
        http.post(&url)
            .header("X-Auth-Token", common::TOKEN)
            .header("Content-Type", "application/json")
            .body(text)
            .send()
    };
    assert!(post(body.clone()).await.unwrap().status().is_success());
    // A fixed generator of edits: the same 300 bodies every run.
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let alphabet = [
        '{', '}', '[', ']', '"', ':', ',', '1', '-', 'e', 'n', 'A', '\\', ' ',
    ];
    for round in 0..300 {
        let edits: Vec<(usize, char, u8)> = (0..1 + next() % 4)
            .map(|_| {
                let r = next();
                (
                    (r >> 8) as usize,
                    alphabet[(r % alphabet.len() as u64) as usize],
                    (r >> 4) as u8 % 3,
                )
            })
            .collect();
        let mutated = mutate(&body, &edits);
        let response = post(mutated.clone()).await.unwrap();
        let status = response.status();
        assert!(
            !status.is_server_error(),
            "round {round}: {status} for {mutated}"
        );
    }
    // Still serving valid submissions.
    assert!(post(body).await.unwrap().status().is_success());
}

/// A small deflate body that inflates far beyond the limit (a "zip bomb") is refused with 413
/// in SAPI's JSON error form after inflating at most the limit, and the server keeps serving.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_deflate_bomb_is_refused_without_inflating_it_whole() {
    use std::io::Write as _;
    let server = common::server().await;
    // 96 MiB of spaces, over the 64 MiB limit, compressed to about 100 KB.
    let mut encoder = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    let chunk = vec![b' '; 1 << 20];
    for _ in 0..96 {
        encoder.write_all(&chunk).unwrap();
    }
    let bomb = encoder.finish().unwrap();
    assert!(bomb.len() < 2 << 20, "{} bytes", bomb.len());
    let url = format!("{}problems/", server.endpoint());
    let http = reqwest::Client::new();
    let response = http
        .post(&url)
        .header("X-Auth-Token", common::TOKEN)
        .header("Content-Type", "application/json")
        .header("Content-Encoding", "deflate")
        .body(bomb)
        .send()
        .await
        .unwrap();
    assert_eq!(response.status(), reqwest::StatusCode::PAYLOAD_TOO_LARGE);
    let body: serde_json::Value = response.json().await.unwrap();
    assert_eq!(body["error_code"], 413, "{body}");
    assert!(
        body["error_msg"].as_str().unwrap().contains("64 MiB"),
        "{body}"
    );
    // Still serving.
    let solvers = http
        .get(format!("{}solvers/remote/", server.endpoint()))
        .header("X-Auth-Token", common::TOKEN)
        .send()
        .await
        .unwrap();
    assert!(solvers.status().is_success());
}
