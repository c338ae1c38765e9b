#![allow(clippy::unwrap_used)]
// The child-process helpers serve the memory tests, which read /proc and run on Linux only.
#![cfg_attr(not(target_os = "linux"), allow(dead_code))]
//! A batch request costs the local server a small multiple of its size, in memory and in the
//! size of its answer: a submission holds at most 1000 problems (refused with 413 beyond,
//! before any per-problem work), a body whose JSON would inflate is refused at its budget, and
//! an error item repeats at most a few dozen characters of the request.
//!
//! The memory is measured where it is spent: the server runs in a child process (this test
//! binary again, running [`serve_in_child`]), and its peak resident set (`VmHWM` in
//! `/proc/PID/status`) is compared with its resident set before the request.

use crate::common;

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

const CHILD: &str = "DWAVE_CLIENT_BATCH_BOUNDS_CHILD";

/// The server of the memory tests, run when the parent test starts this binary with `CHILD`
/// set; it serves until its standard input is closed.
#[test]
#[ignore = "started by the memory tests in a child process"]
fn serve_in_child() {
    if std::env::var_os(CHILD).is_none() {
        return;
    }
    let mut config = dwave_client::server::ServerConfig::new(vec![
        dwave_client::server::SimulatedSolver::chimera("sim_chimera_2", 2).unwrap(),
    ]);
    config.token = Some(common::TOKEN.into());
    let server = dwave_client::server::BackgroundSapi::start(config).unwrap();
    println!("ENDPOINT {}", server.endpoint());
    let _ = std::io::stdin().read_to_end(&mut Vec::new());
}

/// A server in a child process; stopped when dropped.
struct Child {
    process: std::process::Child,
    endpoint: String,
}

impl Child {
    fn start() -> Child {
        let mut process = Command::new(std::env::current_exe().unwrap())
            .arg(common::libtest_name(module_path!(), "serve_in_child"))
            .args(["--exact", "--ignored", "--nocapture"])
            .args(["--test-threads", "1"])
            .env(CHILD, "1")
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let stdout = BufReader::new(process.stdout.take().unwrap());
        let endpoint = stdout
            .lines()
            .map(Result::unwrap)
            // libtest has written `test batch_bounds::serve_in_child ... ` on the same line
            // before it.
            .find_map(|line| {
                line.split_once("ENDPOINT ")
                    .map(|(_, e)| e.trim().to_owned())
            })
            .expect("the child server printed no endpoint");
        Child { process, endpoint }
    }

    /// A field of `/proc/PID/status` in bytes (`VmRSS`, `VmHWM`).
    fn memory(&self, field: &str) -> u64 {
        let status =
            std::fs::read_to_string(format!("/proc/{}/status", self.process.id())).unwrap();
        let line = status
            .lines()
            .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))
            .unwrap_or_else(|| panic!("no {field} in {status}"));
        let kib: u64 = line.trim().trim_end_matches("kB").trim().parse().unwrap();
        kib * 1024
    }
}

impl Drop for Child {
    fn drop(&mut self) {
        drop(self.process.stdin.take());
        let _ = self.process.wait();
    }
}

async fn send(
    http: &reqwest::Client,
    method: reqwest::Method,
    url: &str,
    body: Vec<u8>,
) -> (u16, String, Duration) {
    let started = Instant::now();
    let response = http
        .request(method, url)
        .header("X-Auth-Token", common::TOKEN)
        .header("Content-Type", "application/json")
        .body(body)
        .send()
        .await
        .unwrap();
    let status = response.status().as_u16();
    let text = response.text().await.unwrap();
    (status, text, started.elapsed())
}

/// `[` then `item` repeated (comma-separated) to at least `size` bytes, then `]`.
fn array_of(item: &str, size: usize) -> Vec<u8> {
    let mut body = Vec::with_capacity(size + item.len() + 2);
    body.push(b'[');
    while body.len() < size {
        if body.len() > 1 {
            body.push(b',');
        }
        body.extend_from_slice(item.as_bytes());
    }
    body.push(b']');
    body
}

/// The most the server's resident set may grow over a request of `size` bytes: the body is
/// held at most three times (hyper's read buffers, the one contiguous copy the request logger
/// makes of it, and the parser's input), the JSON trees at most 8 times it plus 4 MiB (the
/// parse budget; a refused body of empty objects builds none), the answer is a few KiB; 8 MiB
/// more covers the runtime and the allocator's own slack. So 12 times the body plus 8 MiB:
/// 20 MiB for a 1 MiB body, where the server took 561 MB before it bounded the work.
fn ceiling(size: usize) -> u64 {
    12 * size as u64 + (8 << 20)
}

/// Posts `body` to a fresh child server; answers the status, the answer, the time taken and
/// how far the resident set rose over what it was before.
async fn posted_to_child(body: Vec<u8>) -> (u16, String, Duration, u64) {
    let child = Child::start();
    let http = reqwest::Client::new();
    // A first, small request: the runtime's threads and buffers are in the baseline.
    let (status, _, _) = send(
        &http,
        reqwest::Method::POST,
        &format!("{}problems/", child.endpoint),
        b"[{}]".to_vec(),
    )
    .await;
    assert_eq!(status, 200);
    let before = child.memory("VmRSS");
    let (status, text, took) = send(
        &http,
        reqwest::Method::POST,
        &format!("{}problems/", child.endpoint),
        body,
    )
    .await;
    let peak = child.memory("VmHWM");
    (status, text, took, peak.saturating_sub(before))
}

/// A submission of empty objects far under the 64 MiB limit (1 MiB and 4 MiB: about 350 000
/// and 1.4 million "problems") is refused at once with 413, in a small answer, at a small
/// multiple of its size in memory. Before the bound: 3.4 s and 561 MB for 1 MiB, 10.8 s and
/// 2.19 GB for 4 MiB, and an answer of 17 bytes per byte of request.
#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_of_empty_objects_is_refused_at_a_small_multiple_of_its_size() {
    for size in [1 << 20, 4 << 20] {
        let (status, text, took, rise) = posted_to_child(array_of("{}", size)).await;
        let mib = size >> 20;
        assert!(
            rise < ceiling(size),
            "{mib} MiB of empty objects: the server grew by {rise} bytes (ceiling {})",
            ceiling(size)
        );
        assert_eq!(status, 413, "{mib} MiB: {}", &text[..text.len().min(300)]);
        assert!(text.len() < 512, "{mib} MiB: a {} byte answer", text.len());
        let body: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(body["error_code"], 413, "{body}");
        assert!(
            body["error_msg"].as_str().unwrap().contains("at most 1000"),
            "{body}"
        );
        assert!(took < Duration::from_secs(5), "{mib} MiB: {took:?}");
    }
}

/// One job whose JSON is built to inflate (a 1 MiB list of `{"":0}`, about 95 bytes of
/// parsed tree a byte) is refused when its tree reaches the budget, not after it is built.
#[cfg(target_os = "linux")]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_built_to_inflate_is_refused_at_a_small_multiple_of_its_size() {
    let size = 1 << 20;
    let mut body = br#"[{"solver":"sim_chimera_2","x":"#.to_vec();
    body.extend(array_of(r#"{"":0}"#, size));
    body.extend_from_slice(b"}]");
    let (status, text, _, rise) = posted_to_child(body).await;
    assert!(
        rise < ceiling(size),
        "the server grew by {rise} bytes (ceiling {})",
        ceiling(size)
    );
    assert_eq!(status, 413, "{}", &text[..text.len().min(300)]);
    assert!(text.len() < 512, "a {} byte answer", text.len());
}

/// The bound itself: 1000 problems are answered (one small error item each), 1001 refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_submission_holds_at_most_1000_problems() {
    let server = common::server().await;
    let url = format!("{}problems/", server.endpoint());
    let http = reqwest::Client::new();
    let items = |n: usize| format!("[{}]", vec!["{}"; n].join(",")).into_bytes();
    let (status, text, _) = send(&http, reqwest::Method::POST, &url, items(1000)).await;
    assert_eq!(status, 200);
    let answer: Vec<Value> = serde_json::from_str(&text).unwrap();
    assert_eq!(answer.len(), 1000);
    assert!(answer.iter().all(|item| item["error_code"] == 400));
    assert!(text.len() < 1000 * 64, "a {} byte answer", text.len());
    let (status, text, _) = send(&http, reqwest::Method::POST, &url, items(1001)).await;
    assert_eq!(status, 413, "{}", &text[..text.len().min(300)]);
    assert_eq!(
        server.submissions(),
        1,
        "the refused batch is no submission"
    );
    // Cancellations and status queries are bounded alike.
    let ids = |n: usize| serde_json::to_vec(&vec!["nope"; n]).unwrap();
    let (status, _, _) = send(&http, reqwest::Method::DELETE, &url, ids(1000)).await;
    assert_eq!(status, 200);
    let (status, text, _) = send(&http, reqwest::Method::DELETE, &url, ids(1001)).await;
    assert_eq!(status, 413, "{text}");
    let query = |n: usize| format!("{url}?id={}", vec!["nope"; n].join(","));
    let (status, _, _) = send(&http, reqwest::Method::GET, &query(1000), Vec::new()).await;
    assert_eq!(status, 200);
    let (status, text, _) = send(&http, reqwest::Method::GET, &query(1001), Vec::new()).await;
    assert_eq!(status, 400, "{text}");
    assert!(text.contains("at most 1000"), "{text}");
    // A valid submission is still accepted.
    let client = common::client(&server);
    let solver = client.solver("sim_chimera_2").await.unwrap();
    let problem = common::small_problem();
    let job = dwave_client::Job::new(problem);
    let statuses = client.submit(&solver, &[job]).await.unwrap();
    assert!(statuses[0].is_ok(), "{statuses:?}");
}

/// The client sends a submission over the server's bound as several POSTs of
/// `SUBMIT_BATCH` jobs: 1001 jobs, one status each, in order.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_client_splits_a_large_submission() {
    let server = common::server().await;
    let client = common::client(&server);
    let solver = client.solver("sim_chimera_2").await.unwrap();
    let jobs: Vec<dwave_client::Job> = (0..1001)
        .map(|k| {
            let problem = common::small_problem();
            dwave_client::Job::new(problem)
                .param("num_reads", 1)
                .label(format!("job-{k}"))
        })
        .collect();
    let statuses = client.submit(&solver, &jobs).await.unwrap();
    assert_eq!(statuses.len(), 1001);
    const { assert!(dwave_client::SUBMIT_BATCH < 1000) };
    let ids: std::collections::BTreeSet<String> =
        statuses.into_iter().map(|s| s.unwrap().id).collect();
    assert_eq!(ids.len(), 1001);
}

/// An error item repeats at most a few dozen characters of what the job held, however much
/// that was (a 1 MiB solver name, label, type or parameter).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn error_items_repeat_little_of_the_request() {
    let server = common::server().await;
    let url = format!("{}problems/", server.endpoint());
    let http = reqwest::Client::new();
    let long = "x".repeat(1 << 20);
    let list: Vec<Value> = (0..1000).map(Value::from).collect();
    let ok_data = serde_json::json!({"format": "qp", "lin": "", "quad": ""});
    let jobs = serde_json::json!([
        {"solver": long},
        {"solver": {"name": long}},
        {"solver": "sim_chimera_2", "label": list},
        {"solver": "sim_chimera_2", "type": long},
        {"solver": "sim_chimera_2", "type": list},
        {"solver": "sim_chimera_2", "type": "ising", "data": long},
        {"solver": "sim_chimera_2", "type": "ising", "data": ok_data, "params": {long.clone(): 1}},
    ]);
    let (status, text, _) = send(
        &http,
        reqwest::Method::POST,
        &url,
        jobs.to_string().into_bytes(),
    )
    .await;
    assert_eq!(status, 200);
    let items: Vec<Value> = serde_json::from_str(&text).unwrap();
    assert_eq!(items.len(), 7);
    for item in &items {
        assert_eq!(item["error_code"], 400, "{item}");
        let message = item["error_msg"].as_str().unwrap();
        let start: String = message.chars().take(100).collect();
        assert!(message.len() < 300, "{} bytes: {start}", message.len());
    }
    // What is repeated still names the problem.
    assert!(
        items[0]["error_msg"]
            .as_str()
            .unwrap()
            .starts_with("Solver \"xxx")
    );
    assert!(
        items[2]["error_msg"]
            .as_str()
            .unwrap()
            .starts_with("label [0,1,2")
    );
    // DELETE's unknown ids are cut alike.
    let ids = serde_json::to_vec(&[&long]).unwrap();
    let (status, text, _) = send(&http, reqwest::Method::DELETE, &url, ids).await;
    assert_eq!(status, 200);
    assert!(text.len() < 512, "a {} byte answer", text.len());
}
