//! The async SAPI client: solvers, submission in batches, long polling, answers, cancellation,
//! and the retry rules of the official client.
//!
//! Retries: GET and DELETE are repeated after `Retry-After` on 413, 429 and 503 and after a
//! short backoff on transport errors, at most [`crate::RetryPolicy::total`] times; a 5xx while
//! polling is re-polled. A POST is never repeated blindly: when a submission fails in transit
//! the client lists problems by the submission's label and adopts what the server holds, and
//! submits again only when the server holds nothing, so a problem is neither lost nor run twice.

use std::collections::BTreeMap;
use std::io::Write;
use std::time::{Duration, Instant};

use reqwest::{Method, StatusCode};
use serde::{Deserialize, Serialize};
use tracing::{debug, warn};

use crate::codec::{Answer, QpAnswer, QpData, StructuredProblem};
use crate::config::{ClientConfig, PollStrategy};
use crate::error::{ClientError, Result};
use crate::media::{self, MediaType};
use crate::solver::{SolverDescription, SolverFilter, SolverIdentity};

/// Jobs per `POST problems/`: a larger submission goes as several, as D-Wave's own client
/// batches its submissions (20 a request); SAPI's API layer and the local server refuse more
/// than 1000 problems in one request.
pub const SUBMIT_BATCH: usize = 20;

const USER_AGENT: &str = concat!("qbm-rl-dwave-client/", env!("CARGO_PKG_VERSION"));

/// One problem of a submission: the problem, its sampling parameters and an optional label.
#[derive(Debug, Clone)]
pub struct Job {
    /// The problem on the solver's qubits.
    pub problem: StructuredProblem,
    /// Sampling parameters (`num_reads`, `answer_mode`, ...), passed through as given.
    pub params: BTreeMap<String, serde_json::Value>,
    /// The label. Without one the client makes up a unique label, which it needs to reconcile
    /// a submission lost in transit; a label of your own should be unique for the same reason.
    pub label: Option<String>,
}

impl Job {
    /// A job without parameters or label.
    pub fn new(problem: StructuredProblem) -> Self {
        Job {
            problem,
            params: BTreeMap::new(),
            label: None,
        }
    }

    /// Adds a parameter.
    pub fn param(mut self, name: &str, value: impl Into<serde_json::Value>) -> Self {
        self.params.insert(name.into(), value.into());
        self
    }

    /// Sets the label.
    pub fn label(mut self, label: impl Into<String>) -> Self {
        self.label = Some(label.into());
        self
    }
}

#[derive(Serialize)]
struct WireJob<'a> {
    solver: &'a SolverIdentity,
    data: QpData,
    #[serde(rename = "type")]
    problem_type: &'static str,
    params: &'a BTreeMap<String, serde_json::Value>,
    label: &'a str,
}

/// A problem's status as SAPI reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProblemStatus {
    /// Problem id.
    pub id: String,
    /// `"PENDING"`, `"IN_PROGRESS"`, `"COMPLETED"`, `"FAILED"`, `"CANCELLED"` (or newer).
    pub status: String,
    /// `ising` or `qubo`.
    #[serde(rename = "type", default)]
    pub problem_type: Option<String>,
    /// The solver identity (an object in SAPI v3, a string in v2).
    #[serde(default)]
    pub solver: serde_json::Value,
    /// The label.
    #[serde(default)]
    pub label: Option<String>,
    /// When it was submitted (ISO 8601).
    #[serde(default)]
    pub submitted_on: Option<String>,
    /// When it was solved.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solved_on: Option<String>,
    /// The answer, once COMPLETED (not always inline).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub answer: Option<serde_json::Value>,
    /// Why a FAILED problem failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_message: Option<String>,
}

impl ProblemStatus {
    /// COMPLETED, FAILED or CANCELLED.
    pub fn is_terminal(&self) -> bool {
        matches!(self.status.as_str(), "COMPLETED" | "FAILED" | "CANCELLED")
    }

    /// PENDING or IN_PROGRESS.
    pub fn is_open(&self) -> bool {
        matches!(self.status.as_str(), "PENDING" | "IN_PROGRESS")
    }
}

/// A POST answer item: a status, or an error for that job alone.
#[derive(Deserialize)]
#[serde(untagged)]
enum SubmitItem {
    Status(Box<ProblemStatus>),
    Error { error_code: i64, error_msg: String },
}

impl SubmitItem {
    /// The status, or the error item turned into an error by `error(code, message)`.
    fn into_result(self, error: impl FnOnce(i64, String) -> ClientError) -> Result<ProblemStatus> {
        match self {
            SubmitItem::Status(s) => Ok(*s),
            SubmitItem::Error {
                error_code,
                error_msg,
            } => Err(error(error_code, error_msg)),
        }
    }
}

#[derive(Deserialize)]
struct AnswerEnvelope {
    answer: serde_json::Value,
}

/// The HTTP client every request of this crate is built on. It reads no proxy from the
/// environment on its own: the configuration's proxy, if any, carries `https` requests only, so
/// a plain-`http` (loopback) request never goes through one. Redirects are followed only within
/// the same origin (scheme, host and port), so the token, which travels in a custom header that
/// the HTTP client does not strip on redirects, is never sent to another host or over plain
/// `http` after starting on `https`.
fn http_client(config: &ClientConfig) -> Result<reqwest::ClientBuilder> {
    let mut builder = reqwest::Client::builder()
        .no_proxy()
        .user_agent(USER_AGENT)
        .redirect(reqwest::redirect::Policy::custom(|attempt| {
            let same_origin = attempt
                .previous()
                .first()
                .is_some_and(|first| first.origin() == attempt.url().origin());
            if same_origin && attempt.previous().len() <= 10 {
                attempt.follow()
            } else {
                attempt.stop()
            }
        }));
    if let Some(proxy) = &config.proxy {
        // The HTTP client's error text may quote the URL with its password: not shown.
        let proxy = proxy.for_https().map_err(|_| ClientError::Config {
            field: "proxy".into(),
            detail: format!("{} is not usable as an https proxy", proxy.shown()),
        })?;
        builder = builder.proxy(proxy);
    }
    Ok(builder)
}

/// An async SAPI client. Cheap to clone; clones share the connection pool.
#[derive(Clone)]
pub struct Client {
    http: reqwest::Client,
    config: std::sync::Arc<ClientConfig>,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("endpoint", &self.config.endpoint)
            .finish_non_exhaustive()
    }
}

/// What one request came back with.
struct Reply {
    status: StatusCode,
    content_type: Option<String>,
    retry_after: Option<Duration>,
    body: Vec<u8>,
}

impl Client {
    /// A client for a validated configuration.
    pub fn new(config: ClientConfig) -> Result<Self> {
        let http = http_client(&config)?
            .connect_timeout(config.request_timeout)
            .build()
            .map_err(|e| ClientError::Config {
                field: "http client".into(),
                detail: e.to_string(),
            })?;
        Ok(Client {
            http,
            config: std::sync::Arc::new(config),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ClientConfig {
        &self.config
    }

    /// Every solver (`GET solvers/remote/`).
    pub async fn solvers(&self) -> Result<Vec<SolverDescription>> {
        let reply = self
            .get(
                "solvers/remote/",
                &[("filter", "all")],
                media::SOLVER_LIST,
                None,
            )
            .await?;
        parse_json("GET solvers/remote/", &reply.body)
    }

    /// One solver by name (`GET solvers/remote/{name}`); 404 is [`ClientError::SolverNotFound`].
    pub async fn solver(&self, name: &str) -> Result<SolverDescription> {
        let path = format!("solvers/remote/{name}");
        match self
            .get(&path, &[("filter", "all")], media::SOLVER, None)
            .await
        {
            Ok(reply) => parse_json(&format!("GET {path}"), &reply.body),
            Err(ClientError::Api { status: 404, .. }) => {
                Err(ClientError::SolverNotFound { name: name.into() })
            }
            Err(e) => Err(e),
        }
    }

    /// The solver `filter` selects: by name with one request, otherwise the least loaded of
    /// those that pass.
    pub async fn select_solver(&self, filter: &SolverFilter) -> Result<SolverDescription> {
        match &filter.name {
            Some(name) => {
                let solver = self.solver(name).await?;
                filter.select(std::slice::from_ref(&solver))
            }
            None => filter.select(&self.solvers().await?),
        }
    }

    /// Submits `jobs` to `solver`, after checking and encoding every problem and its
    /// parameters locally (a bad job fails the call before anything is sent), in POSTs of at
    /// most [`SUBMIT_BATCH`] jobs. One result per job, in order: its status, or the error item
    /// SAPI returned. When a POST after the first fails, the jobs already submitted keep their
    /// statuses (their problems run, and may be billed) and every later job gets the error.
    pub async fn submit(
        &self,
        solver: &SolverDescription,
        jobs: &[Job],
    ) -> Result<Vec<Result<ProblemStatus>>> {
        let labels: Vec<String> = jobs
            .iter()
            .map(|j| j.label.clone().unwrap_or_else(fresh_label))
            .collect();
        let mut wire = Vec::with_capacity(jobs.len());
        for (job, label) in jobs.iter().zip(&labels) {
            solver.check_parameters(job.problem.problem_type, &job.params)?;
            wire.push(WireJob {
                solver: &solver.identity,
                data: solver.encode(&job.problem)?,
                problem_type: job.problem.problem_type.as_str(),
                params: &job.params,
                label,
            });
        }
        let mut items: Vec<Result<ProblemStatus>> = Vec::with_capacity(jobs.len());
        for (batch, labels) in wire.chunks(SUBMIT_BATCH).zip(labels.chunks(SUBMIT_BATCH)) {
            match self.submit_batch(batch, labels).await {
                Ok(statuses) => items.extend(statuses),
                Err(e) if items.is_empty() => return Err(e),
                Err(e) => {
                    items.extend((items.len()..jobs.len()).map(|_| Err(e.clone())));
                    break;
                }
            }
        }
        Ok(items)
    }

    /// One `POST problems/` of encoded jobs, reconciled by label when it fails in transit.
    async fn submit_batch(
        &self,
        wire: &[WireJob<'_>],
        labels: &[String],
    ) -> Result<Vec<Result<ProblemStatus>>> {
        let body = serde_json::to_vec(wire).map_err(|e| ClientError::Codec {
            field: "problems".into(),
            detail: e.to_string(),
        })?;
        let body = if self.config.compress {
            zlib(&body)?
        } else {
            body
        };
        match self.post_problems(body.clone()).await {
            Ok(items) => Ok(items),
            Err(err @ ClientError::Transport { .. }) => {
                warn!(error = %err, "submission failed in transit; reconciling by label");
                self.reconcile(labels, body).await
            }
            Err(e) => Err(e),
        }
    }

    async fn post_problems(&self, body: Vec<u8>) -> Result<Vec<Result<ProblemStatus>>> {
        let reply = self
            .send(
                Method::POST,
                "problems/",
                &[],
                Some(body),
                media::PROBLEMS,
                None,
            )
            .await?;
        let items: Vec<SubmitItem> = parse_json("POST problems/", &reply.body)?;
        Ok(items
            .into_iter()
            .map(|item| item.into_result(|code, message| ClientError::Rejected { code, message }))
            .collect())
    }

    /// After a POST lost in transit: adopts the problems the server holds under the jobs'
    /// labels; submits again only if it holds none of them.
    async fn reconcile(
        &self,
        labels: &[String],
        body: Vec<u8>,
    ) -> Result<Vec<Result<ProblemStatus>>> {
        let mut found = Vec::with_capacity(labels.len());
        for label in labels {
            let listed =
                self.list_problems(Some(label))
                    .await
                    .map_err(|e| ClientError::Unreconciled {
                        label: label.clone(),
                        detail: e.to_string(),
                    })?;
            match listed.as_slice() {
                [] => found.push(None),
                [one] => found.push(Some(one.clone())),
                _ => {
                    return Err(ClientError::Unreconciled {
                        label: label.clone(),
                        detail: format!("{} problems carry this label", listed.len()),
                    });
                }
            }
        }
        if found.iter().all(Option::is_none) {
            debug!("the server holds none of the batch; submitting again");
            return self.post_problems(body).await;
        }
        found
            .into_iter()
            .zip(labels)
            .map(|(status, label)| {
                status.map(Ok).ok_or_else(|| ClientError::Unreconciled {
                    label: label.clone(),
                    detail: "part of the batch arrived, this job did not".into(),
                })
            })
            .collect()
    }

    /// Problems by label (`GET problems/?label=`), newest first as the server lists them.
    pub async fn list_problems(&self, label: Option<&str>) -> Result<Vec<ProblemStatus>> {
        let mut query = vec![("max_results", "1000")];
        if let Some(label) = label {
            query.push(("label", label));
        }
        let reply = self.get("problems/", &query, media::PROBLEMS, None).await?;
        parse_json("GET problems/", &reply.body)
    }

    /// Statuses of up to 100 problems; with `wait`, long-polled for up to that long.
    pub async fn statuses(
        &self,
        ids: &[String],
        wait: Option<Duration>,
    ) -> Result<Vec<Result<ProblemStatus>>> {
        let joined = ids.join(",");
        let seconds = wait.map(|w| w.as_secs().max(1).to_string());
        let mut query = vec![("id", joined.as_str())];
        if let Some(s) = &seconds {
            query.push(("timeout", s.as_str()));
        }
        let reply = self.get("problems/", &query, media::PROBLEMS, wait).await?;
        // One item per id, in order: a status, or an error item for that id alone.
        let items: Vec<SubmitItem> = parse_json("GET problems/", &reply.body)?;
        Ok(items
            .into_iter()
            .map(|item| {
                item.into_result(|code, message| ClientError::Api {
                    method: "GET".into(),
                    path: "problems/".into(),
                    status: u16::try_from(code).unwrap_or(0),
                    code: Some(code),
                    message,
                })
            })
            .collect())
    }

    /// One problem with its answer (`GET problems/{id}/`).
    pub async fn problem(&self, id: &str) -> Result<ProblemStatus> {
        let path = format!("problems/{id}/");
        let reply = self.get(&path, &[], media::PROBLEM, None).await?;
        parse_json(&format!("GET {path}"), &reply.body)
    }

    /// The answer alone (`GET problems/{id}/answer`).
    pub async fn answer(&self, id: &str) -> Result<serde_json::Value> {
        let path = format!("problems/{id}/answer");
        let reply = self.get(&path, &[], media::ANSWER, None).await?;
        let envelope: AnswerEnvelope = parse_json(&format!("GET {path}"), &reply.body)?;
        Ok(envelope.answer)
    }

    /// Cancels problems (`DELETE problems/` with the ids); the server's statuses in order.
    pub async fn cancel(&self, ids: &[String]) -> Result<Vec<serde_json::Value>> {
        let body = serde_json::to_vec(ids).map_err(|e| ClientError::Codec {
            field: "ids".into(),
            detail: e.to_string(),
        })?;
        let reply = self
            .send(
                Method::DELETE,
                "problems/",
                &[],
                Some(body),
                media::PROBLEMS,
                None,
            )
            .await?;
        parse_json("DELETE problems/", &reply.body)
    }

    /// Waits for the problems to end and returns each one's answer or typed error, in order.
    /// `deadline` bounds the whole wait (default: the configured `polling_timeout`).
    pub async fn wait(
        &self,
        submitted: Vec<ProblemStatus>,
        deadline: Option<Duration>,
    ) -> Vec<Result<serde_json::Value>> {
        let started = Instant::now();
        let deadline = deadline.or(self.config.polling_timeout);
        let mut results: Vec<Option<Result<serde_json::Value>>> =
            (0..submitted.len()).map(|_| None).collect();
        let mut open: Vec<(usize, String)> = Vec::new();
        for (slot, status) in submitted.into_iter().enumerate() {
            let id = status.id.clone();
            match self.settle(status).await {
                Some(result) => results[slot] = Some(result),
                None => open.push((slot, id)),
            }
        }
        let mut pause = POLL_BACKOFF_MIN;
        while !open.is_empty() {
            let elapsed = started.elapsed();
            let remaining = deadline.map(|d| d.saturating_sub(elapsed));
            if remaining == Some(Duration::ZERO) {
                for (slot, id) in open.drain(..) {
                    results[slot] = Some(Err(ClientError::Deadline { id, elapsed }));
                }
                break;
            }
            let ids: Vec<String> = open.iter().take(100).map(|(_, id)| id.clone()).collect();
            let bound = |d: Duration| remaining.map_or(d, |r| d.min(r));
            let this_pause = pause;
            let poll = async {
                match self.config.poll_strategy {
                    PollStrategy::LongPolling => {
                        let wait = bound(self.config.poll_wait).max(Duration::from_secs(1));
                        self.statuses(&ids, Some(wait)).await
                    }
                    PollStrategy::Backoff => {
                        tokio::time::sleep(bound(this_pause)).await;
                        self.statuses(&ids, None).await
                    }
                }
            };
            if self.config.poll_strategy == PollStrategy::Backoff {
                pause = next_pause(pause);
            }
            // The deadline cuts a long poll short rather than waiting for it to return.
            let poll = match remaining {
                Some(r) => match tokio::time::timeout(r, poll).await {
                    Ok(poll) => poll,
                    Err(_) => continue,
                },
                None => poll.await,
            };
            match poll {
                Ok(list) => {
                    for (asked, item) in ids.iter().zip(list) {
                        let id = match &item {
                            Ok(status) => status.id.clone(),
                            Err(_) => asked.clone(),
                        };
                        let Some(at) = open.iter().position(|(_, open_id)| *open_id == id) else {
                            continue;
                        };
                        let settled = match item {
                            Ok(status) => self.settle(status).await,
                            Err(e) => Some(Err(e)),
                        };
                        if let Some(result) = settled {
                            let (slot, _) = open.swap_remove(at);
                            results[slot] = Some(result);
                        }
                    }
                }
                Err(ClientError::Api { status, .. }) if status >= 500 => {
                    warn!(status, "poll answered with a server error; polling again");
                    tokio::time::sleep(bound(pause)).await;
                    pause = next_pause(pause);
                }
                Err(e) => {
                    for (slot, _) in open.drain(..) {
                        results[slot] = Some(Err(e.clone()));
                    }
                }
            }
        }
        results
            .into_iter()
            .map(|r| {
                r.unwrap_or_else(|| {
                    Err(ClientError::InvalidResponse {
                        what: "wait".into(),
                        detail: "problem left without a result".into(),
                    })
                })
            })
            .collect()
    }

    /// Submits `jobs` in one POST and waits for all of them: one answer or typed error per
    /// job, in order, with energies that include each problem's offset. `deadline` bounds the
    /// wait after the submission.
    pub async fn sample(
        &self,
        solver: &SolverDescription,
        jobs: &[Job],
        deadline: Option<Duration>,
    ) -> Result<Vec<Result<Answer>>> {
        let submitted = self.submit(solver, jobs).await?;
        let mut accepted = Vec::new();
        let mut results: Vec<Option<Result<Answer>>> = (0..jobs.len()).map(|_| None).collect();
        let mut slots = Vec::new();
        for (slot, item) in submitted.into_iter().enumerate() {
            match item {
                Ok(status) => {
                    accepted.push(status);
                    slots.push(slot);
                }
                Err(e) => results[slot] = Some(Err(e)),
            }
        }
        let answers = self.wait(accepted, deadline).await;
        for (slot, answer) in slots.into_iter().zip(answers) {
            let problem = &jobs[slot].problem;
            results[slot] = Some(
                answer
                    .and_then(|value| decode_answer(&value, problem.problem_type))
                    .map(|answer| with_offset(answer, problem.offset)),
            );
        }
        Ok(results
            .into_iter()
            .map(|r| {
                r.unwrap_or_else(|| {
                    Err(ClientError::InvalidResponse {
                        what: "POST problems/".into(),
                        detail: "fewer statuses than jobs".into(),
                    })
                })
            })
            .collect())
    }

    /// What to do with one status: `Some` once it is final, `None` while open.
    async fn settle(&self, status: ProblemStatus) -> Option<Result<serde_json::Value>> {
        match status.status.as_str() {
            "COMPLETED" => Some(match status.answer {
                Some(answer) => Ok(answer),
                None => self.problem(&status.id).await.and_then(|full| {
                    full.answer.ok_or_else(|| ClientError::InvalidResponse {
                        what: format!("GET problems/{}/", status.id),
                        detail: "COMPLETED without an answer".into(),
                    })
                }),
            }),
            "CANCELLED" => Some(Err(ClientError::Cancelled { id: status.id })),
            "FAILED" => {
                let message = status.error_message.unwrap_or_default();
                Some(Err(
                    if message.to_lowercase().contains("solver is offline") {
                        ClientError::SolverOffline {
                            id: status.id,
                            message,
                        }
                    } else {
                        ClientError::ProblemFailed {
                            id: status.id,
                            message,
                        }
                    },
                ))
            }
            "PENDING" | "IN_PROGRESS" => None,
            other => Some(Err(ClientError::InvalidResponse {
                what: format!("problem {}", status.id),
                detail: format!("unknown status {other:?}"),
            })),
        }
    }

    async fn get(
        &self,
        path: &str,
        query: &[(&str, &str)],
        accept: MediaType,
        long_poll: Option<Duration>,
    ) -> Result<Reply> {
        self.send(Method::GET, path, query, None, accept, long_poll)
            .await
    }

    /// One request with the retry rules; a non-2xx answer becomes a typed error and a 2xx
    /// answer must carry the expected media type.
    async fn send(
        &self,
        method: Method,
        path: &str,
        query: &[(&str, &str)],
        body: Option<Vec<u8>>,
        accept: MediaType,
        long_poll: Option<Duration>,
    ) -> Result<Reply> {
        let idempotent = method != Method::POST;
        let policy = self.config.retry;
        let mut attempt = 0u32;
        loop {
            attempt += 1;
            let outcome = self
                .send_once(&method, path, query, body.clone(), accept, long_poll)
                .await;
            let retry_in = match &outcome {
                Err(ClientError::Transport { .. }) if idempotent && attempt <= policy.total => {
                    Some(policy.backoff(attempt))
                }
                Ok(reply)
                    if idempotent
                        && attempt <= policy.total
                        && matches!(reply.status.as_u16(), 413 | 429 | 503) =>
                {
                    reply.retry_after.map(|d| d.min(policy.backoff_max))
                }
                _ => None,
            };
            match retry_in {
                Some(wait) => {
                    debug!(%method, path, attempt, ?wait, "retrying");
                    tokio::time::sleep(wait).await;
                }
                None => return self.check(&method, path, outcome?, accept),
            }
        }
    }

    async fn send_once(
        &self,
        method: &Method,
        path: &str,
        query: &[(&str, &str)],
        body: Option<Vec<u8>>,
        accept: MediaType,
        long_poll: Option<Duration>,
    ) -> Result<Reply> {
        let url = format!("{}{path}", self.config.endpoint);
        let mut request = self
            .http
            .request(method.clone(), &url)
            .timeout(self.config.request_timeout + long_poll.unwrap_or_default())
            .header("X-Auth-Token", self.config.token.expose())
            .header("Accept", accept.accept());
        for (name, value) in &self.config.headers {
            request = request.header(name.as_str(), value.as_str());
        }
        if !query.is_empty() {
            request = request.query(query);
        }
        if let Some(body) = body {
            // Every body is JSON (problems, ids to cancel), as SAPI requires it to say.
            request = request.header("Content-Type", "application/json");
            if *method == Method::POST && self.config.compress {
                request = request.header("Content-Encoding", "deflate");
            }
            request = request.body(body);
        }
        let transport = |e: reqwest::Error| ClientError::Transport {
            method: method.to_string(),
            path: path.into(),
            detail: transport_detail(&e),
        };
        let response = request.send().await.map_err(transport)?;
        let status = response.status();
        let content_type = response
            .headers()
            .get("content-type")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        let retry_after = response
            .headers()
            .get("retry-after")
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.trim().parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0)
            .map(Duration::from_secs_f64);
        let body = response.bytes().await.map_err(transport)?.to_vec();
        debug!(%method, path, status = status.as_u16(), bytes = body.len(), "SAPI reply");
        Ok(Reply {
            status,
            content_type,
            retry_after,
            body,
        })
    }

    fn check(&self, method: &Method, path: &str, reply: Reply, accept: MediaType) -> Result<Reply> {
        if reply.status.is_success() {
            accept
                .check(reply.content_type.as_deref())
                .map_err(|detail| ClientError::InvalidResponse {
                    what: format!("{method} {path}"),
                    detail,
                })?;
            return Ok(reply);
        }
        let (code, message) = match serde_json::from_slice::<serde_json::Value>(&reply.body) {
            Ok(v) if v.get("error_msg").is_some() => (
                v.get("error_code").and_then(serde_json::Value::as_i64),
                v["error_msg"].as_str().unwrap_or_default().to_string(),
            ),
            _ => (None, String::from_utf8_lossy(&reply.body).into_owned()),
        };
        if reply.status == StatusCode::UNAUTHORIZED {
            return Err(ClientError::Authentication {
                method: method.to_string(),
                path: path.into(),
                message,
            });
        }
        Err(ClientError::Api {
            method: method.to_string(),
            path: path.into(),
            status: reply.status.as_u16(),
            code,
            message,
        })
    }
}

fn transport_detail(e: &reqwest::Error) -> String {
    let kind = if e.is_timeout() {
        "timed out"
    } else if e.is_connect() {
        "could not connect"
    } else if e.is_body() || e.is_decode() {
        "body interrupted"
    } else {
        "request failed"
    };
    // reqwest's own message may include the URL, which carries no secret (the token travels
    // in a header only).
    format!("{kind}: {e}")
}

fn parse_json<T: serde::de::DeserializeOwned>(what: &str, body: &[u8]) -> Result<T> {
    serde_json::from_slice(body).map_err(|e| ClientError::InvalidResponse {
        what: what.into(),
        detail: format!("malformed JSON: {e}"),
    })
}

fn zlib(body: &[u8]) -> Result<Vec<u8>> {
    // The fastest level: a submission is mostly base64 of NaN runs, which compress well anyway.
    let mut encoder = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    encoder
        .write_all(body)
        .and_then(|()| encoder.finish())
        .map_err(|e| ClientError::Codec {
            field: "problems".into(),
            detail: format!("compression failed: {e}"),
        })
}

fn fresh_label() -> String {
    format!(
        "dwave-client-{:016x}{:016x}",
        rand::random::<u64>(),
        rand::random::<u64>()
    )
}

/// The submitted offset, handled as the official client does: added to the energies unless
/// the answer says which offset they already include, and recorded in `offset` either way.
fn with_offset(mut answer: Answer, submitted: f64) -> Answer {
    if answer.offset.is_none() {
        for e in &mut answer.energies {
            *e += submitted;
        }
        answer.offset = Some(submitted);
    }
    answer
}

/// One entry of the Metadata API's region list.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Region {
    /// Region code (`"eu-central-1"`).
    pub code: String,
    /// Human-readable name.
    #[serde(default)]
    pub name: String,
    /// Its SAPI endpoint.
    pub endpoint: String,
}

/// Resolves a configured region to its SAPI endpoint through the Metadata API
/// (`GET {metadata}/regions/`), as the official client does: when the call fails, a warning and
/// the regional endpoint pattern of a known region; an unknown region is an error.
pub async fn resolve_region(config: &mut ClientConfig) -> Result<()> {
    if !config.needs_region_lookup() {
        return Ok(());
    }
    let region = config.region.clone().unwrap_or_default();
    let url = format!("{}regions/", config.metadata_endpoint);
    let fetched = async {
        let http = http_client(config)
            .map_err(|e| e.to_string())?
            .timeout(config.request_timeout)
            .build()
            .map_err(|e| e.to_string())?;
        let response = http
            .get(&url)
            .header("Accept", media::REGIONS.accept())
            .send()
            .await
            .map_err(|e| transport_detail(&e))?;
        if !response.status().is_success() {
            return Err(format!("HTTP {}", response.status().as_u16()));
        }
        let content_type = response
            .headers()
            .get("content-type")
            .and_then(|v| v.to_str().ok())
            .map(str::to_string);
        media::REGIONS.check(content_type.as_deref())?;
        let body = response.bytes().await.map_err(|e| transport_detail(&e))?;
        serde_json::from_slice::<Vec<Region>>(&body).map_err(|e| format!("malformed JSON: {e}"))
    }
    .await;
    match fetched {
        Ok(regions) => {
            let found = regions.iter().find(|r| r.code == region).ok_or_else(|| {
                let known: Vec<&str> = regions.iter().map(|r| r.code.as_str()).collect();
                ClientError::Config {
                    field: "region".into(),
                    detail: format!(
                        "unknown region {region:?}; the Metadata API knows {}",
                        known.join(", ")
                    ),
                }
            })?;
            config.endpoint = crate::config::check_endpoint(&found.endpoint)?;
        }
        Err(detail) => {
            warn!(%detail, region, "Metadata API unavailable; using the default regional endpoint");
            config.endpoint =
                crate::config::check_endpoint(&crate::config::region_endpoint(&region)?)?;
        }
    }
    Ok(())
}

/// Decodes a `qp` answer value (as [`Client::wait`] returns it).
pub fn decode_answer(
    value: &serde_json::Value,
    problem_type: crate::codec::ProblemType,
) -> Result<Answer> {
    let wire: QpAnswer =
        serde_json::from_value(value.clone()).map_err(|e| ClientError::InvalidResponse {
            what: "answer".into(),
            detail: format!("not a qp answer: {e}"),
        })?;
    Answer::decode(&wire, problem_type)
}

const POLL_BACKOFF_MIN: Duration = Duration::from_millis(50);

/// The official client's backoff: 1.3 times longer each time, within 0.05 s to 60 s.
fn next_pause(pause: Duration) -> Duration {
    pause
        .mul_f64(1.3)
        .clamp(POLL_BACKOFF_MIN, Duration::from_secs(60))
}
