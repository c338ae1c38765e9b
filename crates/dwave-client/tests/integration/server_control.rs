#![allow(clippy::unwrap_used)]
//! The local server as any HTTP client meets it: faults armed at run time over HTTP, the request
//! log, the problem info and messages routes, SAPI's JSON error form on every error, and a
//! cancellation that frees the worker at once.

use crate::common;

use std::time::{Duration, Instant};

use serde_json::{Value, json};

/// A raw HTTP client of the server (the token set).
struct Raw {
    http: reqwest::Client,
    base: String,
}

impl Raw {
    fn new(server: &dwave_client::server::LocalSapi) -> Raw {
        Raw {
            http: reqwest::Client::new(),
            base: format!("http://{}", server.addr()),
        }
    }

    fn request(&self, method: reqwest::Method, path: &str) -> reqwest::RequestBuilder {
        self.http
            .request(method, format!("{}{path}", self.base))
            .header("X-Auth-Token", common::TOKEN)
    }

    async fn json(
        &self,
        method: reqwest::Method,
        path: &str,
        body: Option<Value>,
    ) -> (u16, reqwest::header::HeaderMap, Value) {
        let mut request = self.request(method, path);
        if let Some(body) = body {
            request = request
                .header("Content-Type", "application/json")
                .body(body.to_string());
        }
        let response = request.send().await.unwrap();
        let status = response.status().as_u16();
        let headers = response.headers().clone();
        let text = response.text().await.unwrap();
        let value = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{status} {text}: {e}"));
        (status, headers, value)
    }

    /// Submits one small Ising problem to sim_chimera_2; returns its id.
    async fn submit(&self, label: &str) -> String {
        let client = common::client_of(&self.base);
        let solver = client.solver("sim_chimera_2").await.unwrap();
        let problem = common::small_problem();
        let job = dwave_client::Job::new(problem)
            .label(label)
            .param("num_reads", 3);
        let statuses = client.submit(&solver, &[job]).await.unwrap();
        statuses[0].as_ref().unwrap().id.clone()
    }

    async fn status(&self, id: &str) -> String {
        let (_, _, list) = self
            .json(
                reqwest::Method::GET,
                &format!("/sapi/v2/problems/?id={id}"),
                None,
            )
            .await;
        list[0]["status"].as_str().unwrap_or_default().to_owned()
    }

    /// Waits (at most 10 s) for the problem to reach `status`.
    async fn wait_for(&self, id: &str, status: &str) {
        let start = Instant::now();
        while self.status(id).await != status {
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "{id} never {status}"
            );
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn faults_armed_over_http_fire_and_are_counted_and_the_log_records_every_request() {
    let server = common::server().await;
    let raw = Raw::new(&server);
    let fault = json!([
        {"route": "solvers", "fault": {"kind": "server-error", "status": 503, "retry_after_s": 7}, "count": 1},
        {"route": "solvers", "fault": {"kind": "client-error", "status": 418}, "count": 1},
        {"route": "submit", "fault": {"kind": "client-error", "status": 409}, "count": 1},
    ]);
    let (status, _, armed) = raw
        .json(reqwest::Method::POST, "/control/faults", Some(fault))
        .await;
    assert_eq!(
        (status, armed.as_array().unwrap().len()),
        (200, 3),
        "{armed}"
    );
    let (status, headers, body) = raw
        .json(reqwest::Method::GET, "/sapi/v2/solvers/remote/", None)
        .await;
    assert_eq!(status, 503);
    assert_eq!(headers["retry-after"], "7");
    assert_eq!(body["error_code"], 503);
    let (status, headers, _) = raw
        .json(reqwest::Method::GET, "/sapi/v2/solvers/remote/", None)
        .await;
    assert_eq!(status, 418);
    assert!(headers.get("retry-after").is_none());
    let (status, _, _) = raw
        .json(reqwest::Method::GET, "/sapi/v2/solvers/remote/", None)
        .await;
    assert_eq!(status, 200);
    // One fault left, with its count.
    let (_, _, armed) = raw
        .json(reqwest::Method::GET, "/control/faults", None)
        .await;
    assert_eq!(
        armed,
        json!([{"route": "submit", "fault": {"kind": "client-error", "status": 409}, "count": 1}])
    );
    let (status, _, body) = raw
        .json(reqwest::Method::POST, "/sapi/v2/problems/", Some(json!([])))
        .await;
    assert_eq!((status, body["error_code"].clone()), (409, json!(409)));
    // Bad faults are refused by name; DELETE clears.
    let bad = json!({"route": "submit", "fault": {"kind": "truncated-body", "colour": "red"}, "count": 1});
    let (status, _, body) = raw
        .json(reqwest::Method::POST, "/control/faults", Some(bad))
        .await;
    assert_eq!(status, 400);
    assert!(
        body["error_msg"].as_str().unwrap().contains("colour"),
        "{body}"
    );
    raw.json(
        reqwest::Method::POST,
        "/control/faults",
        Some(json!({"route": "poll", "fault": {"kind": "malformed-body"}, "count": 5})),
    )
    .await;
    raw.json(reqwest::Method::DELETE, "/control/faults", None)
        .await;
    let (_, _, armed) = raw
        .json(reqwest::Method::GET, "/control/faults", None)
        .await;
    assert_eq!(armed, json!([]));
    // The log: every request above, in order, with its status; never a header (the token).
    let log = server.requests();
    let seen: Vec<(String, u16)> = log.iter().map(|r| (r.path.clone(), r.status)).collect();
    let solvers: Vec<u16> = seen
        .iter()
        .filter(|(p, _)| p == "/sapi/v2/solvers/remote/")
        .map(|(_, s)| *s)
        .collect();
    assert_eq!(solvers, vec![503, 418, 200]);
    let (_, _, served) = raw
        .json(reqwest::Method::GET, "/control/requests?since=2", None)
        .await;
    // The log as it was before this request, from entry 2 (a request is logged once answered).
    assert_eq!(served.as_array().unwrap().len(), log.len() - 2);
    let text = serde_json::to_string(&served).unwrap();
    assert!(!text.contains(common::TOKEN));
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cancelled_slow_problem_frees_the_worker_at_once_and_a_stuck_one_blocks_nothing() {
    use dwave_client::server::{ArmedFault, Fault, Route};
    let server = common::server().await;
    let raw = Raw::new(&server);
    server.arm(ArmedFault {
        route: Route::Submit,
        fault: Fault::SlowAnneal {
            delay: Duration::from_secs(60),
        },
        count: 1,
    });
    let slow = raw.submit("slow").await;
    let (status, _, _) = raw
        .json(
            reqwest::Method::DELETE,
            "/sapi/v2/problems/",
            Some(json!([slow])),
        )
        .await;
    assert_eq!(status, 200);
    raw.wait_for(&slow, "CANCELLED").await;
    // The single worker is free: the next problem is answered long before the 60 s delay.
    let start = Instant::now();
    let next = raw.submit("next").await;
    raw.wait_for(&next, "COMPLETED").await;
    assert!(start.elapsed() < Duration::from_secs(10));
    // A problem that never completes stays IN_PROGRESS; the others go on; a cancel ends it.
    server.arm(ArmedFault {
        route: Route::Submit,
        fault: Fault::NeverComplete,
        count: 1,
    });
    let stuck = raw.submit("stuck").await;
    let after = raw.submit("after").await;
    raw.wait_for(&after, "COMPLETED").await;
    assert_eq!(raw.status(&stuck).await, "IN_PROGRESS");
    raw.json(
        reqwest::Method::DELETE,
        "/sapi/v2/problems/",
        Some(json!([stuck])),
    )
    .await;
    raw.wait_for(&stuck, "CANCELLED").await;
    server.shutdown().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn info_and_messages_are_served_and_every_error_is_sapis_json_form() {
    let server = common::server().await;
    let raw = Raw::new(&server);
    let id = raw.submit("info").await;
    raw.wait_for(&id, "COMPLETED").await;
    let (status, headers, info) = raw
        .json(
            reqwest::Method::GET,
            &format!("/sapi/v2/problems/{id}/info"),
            None,
        )
        .await;
    assert_eq!(status, 200);
    assert!(
        headers["content-type"]
            .to_str()
            .unwrap()
            .starts_with("application/vnd.dwave.sapi.problem-data+json")
    );
    assert_eq!(info["id"], json!(id));
    assert_eq!(info["data"]["format"], "qp");
    assert_eq!(info["params"]["num_reads"], 3);
    assert_eq!(info["metadata"]["label"], "info");
    assert_eq!(info["metadata"]["status"], "COMPLETED");
    assert!(info["answer"].is_object());
    let (status, _, messages) = raw
        .json(
            reqwest::Method::GET,
            &format!("/sapi/v2/problems/{id}/messages"),
            None,
        )
        .await;
    assert_eq!((status, messages), (200, json!([])));
    // Unknown route, wrong method, unknown problem: all SAPI's JSON error form.
    for (method, path, code) in [
        (reqwest::Method::GET, "/sapi/v2/nowhere".to_owned(), 404),
        (reqwest::Method::PUT, "/sapi/v2/problems/".to_owned(), 405),
        (
            reqwest::Method::GET,
            "/sapi/v2/problems/nope/info".to_owned(),
            404,
        ),
    ] {
        let (status, headers, body) = raw.json(method.clone(), &path, None).await;
        assert_eq!(
            (status, body["error_code"].clone()),
            (code, json!(code)),
            "{method} {path}"
        );
        assert_eq!(headers["content-type"], "application/json");
    }
    // A body over the limit: 413 in the same form (the limit is 64 MiB; this is just over).
    let big = vec![b' '; (64 << 20) + 1];
    let response = raw
        .request(reqwest::Method::POST, "/sapi/v2/problems/")
        .header("Content-Type", "application/json")
        .body(big)
        .send()
        .await
        .unwrap();
    assert_eq!(response.status().as_u16(), 413);
    let body: Value = response.json().await.unwrap();
    assert_eq!(body["error_code"], 413);
    // A wrong content type is refused; a label that is not text too, by name.
    let response = raw
        .request(reqwest::Method::POST, "/sapi/v2/problems/")
        .header("Content-Type", "text/plain")
        .body("[]")
        .send()
        .await
        .unwrap();
    assert_eq!(response.status().as_u16(), 415);
    let job = json!([{"solver": "sim_chimera_2", "type": "ising", "label": 123, "data": {}}]);
    let (status, _, items) = raw
        .json(reqwest::Method::POST, "/sapi/v2/problems/", Some(job))
        .await;
    assert_eq!(status, 200);
    assert!(
        items[0]["error_msg"]
            .as_str()
            .unwrap()
            .contains("label 123: not a string"),
        "{items}"
    );
    let job = json!([{"solver": "sim_chimera_2", "type": "bqm", "data": {}}]);
    let (_, _, items) = raw
        .json(reqwest::Method::POST, "/sapi/v2/problems/", Some(job))
        .await;
    let message = items[0]["error_msg"].as_str().unwrap();
    assert!(
        message.contains("\"bqm\"") && !message.contains("Some("),
        "{message}"
    );
    // A long poll for an unknown id is answered at once.
    let start = Instant::now();
    let (_, _, list) = raw
        .json(
            reqwest::Method::GET,
            "/sapi/v2/problems/?id=nope&timeout=20",
            None,
        )
        .await;
    assert!(start.elapsed() < Duration::from_secs(5));
    assert_eq!(list[0]["error_code"], 404);
    server.shutdown().await;
}
