//! The HTTP side: routes, authentication, decompression, media types, fault injection, and
//! the worker that anneals queued problems.

use std::collections::{BTreeMap, HashMap};
use std::io::Read;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use axum::body::{Body, Bytes};
use axum::extract::{Path, Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use serde_json::{Value, json};
use tokio::sync::{Mutex, mpsc};

use crate::codec::{ProblemType, QpData, decode_problem};
use crate::media::{self, MediaType};

use super::anneal::{Sampling, solve};
use super::batch::{self, MAX_BATCH, Refusal, echo};
use super::faults::{Fault, Route};
use super::state::{Lifecycle, Record, now_iso8601};
use super::{Served, Shared, next};

type App = State<Arc<Shared>>;

pub(crate) fn router(shared: Arc<Shared>) -> Router {
    Router::new()
        .route("/sapi/v2/solvers/remote/", get(list_solvers))
        .route("/sapi/v2/solvers/remote/{name}", get(one_solver))
        .route(
            "/sapi/v2/problems/",
            get(get_problems)
                .post(post_problems)
                .delete(delete_problems),
        )
        .route("/sapi/v2/problems/{id}/", get(get_problem))
        .route("/sapi/v2/problems/{id}", get(get_problem))
        .route("/sapi/v2/problems/{id}/answer", get(get_answer))
        .route("/sapi/v2/problems/{id}/answer/", get(get_answer))
        .route("/sapi/v2/problems/{id}/info", get(get_info))
        .route("/sapi/v2/problems/{id}/info/", get(get_info))
        .route("/sapi/v2/problems/{id}/messages", get(get_messages))
        .route("/sapi/v2/problems/{id}/messages/", get(get_messages))
        .route("/metadata/v1/regions/", get(regions))
        .route(
            "/control/faults",
            get(list_faults).post(arm_faults).delete(clear_faults),
        )
        .route("/control/requests", get(list_requests))
        .fallback(|| async { error(StatusCode::NOT_FOUND, "No such route") })
        .method_not_allowed_fallback(|| async {
            error(
                StatusCode::METHOD_NOT_ALLOWED,
                "Method not allowed on this route",
            )
        })
        // The logging layer has read (and bounded) every body already; the extractor's own
        // limit (2 MiB by default) must not cut it again.
        .layer(axum::extract::DefaultBodyLimit::max(MAX_BODY))
        .layer(axum::middleware::from_fn_with_state(
            Arc::clone(&shared),
            log_request,
        ))
        .with_state(shared)
}

/// The most bytes a request body may have as sent (compressed or not): 64 MiB. SAPI's own limit
/// is documented nowhere we found (its spec, dwave-cloud-client 0.14.8); this is several times
/// the official client's largest batch (20 full Advantage problems, about 0.5 MB each).
pub(crate) const MAX_BODY: usize = 64 << 20;

/// Keeps every answered request in the log: method, path with query, status, time (never a
/// header, so never the token).
async fn log_request(
    State(shared): App,
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let method = request.method().to_string();
    let path = request.uri().path_and_query().map_or_else(
        || request.uri().path().to_owned(),
        |p| p.as_str().to_owned(),
    );
    // The body is read here (at most MAX_BODY), so that its size is logged whatever its
    // framing (the official client's compressed batches come chunked, without a length).
    let (parts, body) = request.into_parts();
    let (response, bytes) = match axum::body::to_bytes(body, MAX_BODY).await {
        Ok(body) => {
            let size = body.len() as u64;
            let request = axum::extract::Request::from_parts(parts, Body::from(body));
            (next.run(request).await, Some(size))
        }
        Err(_) => (
            error(
                StatusCode::PAYLOAD_TOO_LARGE,
                &format!(
                    "request body larger than {} MiB (or cut short)",
                    MAX_BODY >> 20
                ),
            ),
            None,
        ),
    };
    let entry = super::state::LoggedRequest {
        method,
        path,
        bytes,
        status: response.status().as_u16(),
        at: now_iso8601(),
    };
    if let Ok(mut log) = shared.log.lock() {
        if log.len() == super::state::LOG_CAPACITY {
            log.pop_front();
        }
        log.push_back(entry);
    }
    response
}

/// A body's `Content-Type`, where it has one, must be JSON (`application/json`, parameters
/// allowed); 415 otherwise. A missing one is taken as JSON: D-Wave's own client (0.14.8) sends
/// its problem submissions without one, so SAPI must accept that.
fn json_content_type(headers: &HeaderMap) -> Result<(), Response> {
    let Some(value) = headers.get(header::CONTENT_TYPE) else {
        return Ok(());
    };
    let content_type = value.to_str().unwrap_or("(not text)");
    let essence = content_type.split(';').next().unwrap_or("").trim();
    if essence.eq_ignore_ascii_case("application/json") {
        Ok(())
    } else {
        Err(error(
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            &format!("Content-Type {content_type}: expected application/json"),
        ))
    }
}

/// A control answer: plain `application/json`.
fn plain_json(value: &Value) -> Response {
    (
        StatusCode::OK,
        [(header::CONTENT_TYPE, "application/json")],
        value.to_string(),
    )
        .into_response()
}

/// `GET /control/faults`: what is armed, with the requests each has left.
async fn list_faults(State(shared): App, headers: HeaderMap) -> Response {
    if let Err(r) = authorised(&shared, &headers) {
        return r;
    }
    plain_json(&json!(shared.faults.armed()))
}

/// `POST /control/faults`: arms one fault (`{"route", "fault": {"kind", ...}, "count"}`) or a
/// list of them; answers what is armed then.
async fn arm_faults(State(shared): App, headers: HeaderMap, body: Bytes) -> Response {
    if let Err(r) = authorised(&shared, &headers).and_then(|()| json_content_type(&headers)) {
        return r;
    }
    let value: Value = match serde_json::from_slice(&body) {
        Ok(v) => v,
        Err(e) => return error(StatusCode::BAD_REQUEST, &format!("body is not JSON: {e}")),
    };
    let list = match value {
        Value::Array(items) => items,
        one => vec![one],
    };
    let mut armed = Vec::with_capacity(list.len());
    for item in list {
        match super::ArmedFault::from_json(item) {
            Ok(fault) => armed.push(fault),
            Err(e) => return error(StatusCode::BAD_REQUEST, &format!("not a fault: {e}")),
        }
    }
    for fault in armed {
        shared.faults.arm(fault);
    }
    plain_json(&json!(shared.faults.armed()))
}

/// `DELETE /control/faults`: disarms everything.
async fn clear_faults(State(shared): App, headers: HeaderMap) -> Response {
    if let Err(r) = authorised(&shared, &headers) {
        return r;
    }
    shared.faults.clear();
    plain_json(&json!([]))
}

/// `GET /control/requests[?since=N]`: the request log from entry N (0: all).
async fn list_requests(
    State(shared): App,
    headers: HeaderMap,
    Query(query): Query<HashMap<String, String>>,
) -> Response {
    if let Err(r) = authorised(&shared, &headers) {
        return r;
    }
    let since = query
        .get("since")
        .and_then(|s| s.parse::<usize>().ok())
        .unwrap_or(0);
    let log: Vec<_> = shared.requests().into_iter().skip(since).collect();
    plain_json(&json!(log))
}

/// SAPI's error body.
fn error(status: StatusCode, message: &str) -> Response {
    let body = json!({"error_code": status.as_u16(), "error_msg": message});
    (
        status,
        [(header::CONTENT_TYPE, "application/json")],
        body.to_string(),
    )
        .into_response()
}

fn authorised(shared: &Shared, headers: &HeaderMap) -> Result<(), Response> {
    let Some(expected) = &shared.token else {
        return Ok(());
    };
    match headers.get("x-auth-token").and_then(|v| v.to_str().ok()) {
        Some(token) if token == expected => Ok(()),
        _ => Err(error(
            StatusCode::UNAUTHORIZED,
            "Invalid token or access denied",
        )),
    }
}

/// The faults that replace the answer before anything is done.
fn refuse(fault: &Option<Fault>) -> Option<Response> {
    match fault {
        Some(Fault::RateLimited { retry_after_s }) => {
            let mut response = error(StatusCode::TOO_MANY_REQUESTS, "Too many requests");
            if let Ok(value) = retry_after_s.to_string().parse() {
                response.headers_mut().insert(header::RETRY_AFTER, value);
            }
            Some(response)
        }
        Some(Fault::ServerError {
            status,
            retry_after_s,
        }) => {
            let mut response = error(
                StatusCode::from_u16(*status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR),
                "Internal server error (injected)",
            );
            if let Some(value) = retry_after_s.and_then(|s| s.to_string().parse().ok()) {
                response.headers_mut().insert(header::RETRY_AFTER, value);
            }
            Some(response)
        }
        Some(Fault::ClientError { status }) => Some(error(
            StatusCode::from_u16(*status).unwrap_or(StatusCode::BAD_REQUEST),
            "Bad request (injected)",
        )),
        _ => None,
    }
}

/// A 2xx answer in `media`, spoiled as the fault says.
fn reply(media: MediaType, value: &Value, fault: &Option<Fault>) -> Response {
    let text = value.to_string();
    let content_type = [(header::CONTENT_TYPE, media.content_type())];
    match fault {
        Some(Fault::MalformedBody) => {
            (StatusCode::OK, content_type, "{\"status\": [unterminated").into_response()
        }
        Some(Fault::TruncatedBody) | Some(Fault::DropAfterAccept) => {
            let keep = if matches!(fault, Some(Fault::TruncatedBody)) {
                text.len() / 2
            } else {
                0
            };
            let head = Bytes::from(text.into_bytes()).slice(..keep);
            let chunks: Vec<Result<Bytes, std::io::Error>> = vec![
                Ok(head),
                Err(std::io::Error::other("connection cut (injected)")),
            ];
            let body = Body::from_stream(futures_util::stream::iter(chunks));
            (StatusCode::OK, content_type, body).into_response()
        }
        _ => (StatusCode::OK, content_type, text).into_response(),
    }
}

/// Runs a handler body with authentication and the route's faults.
fn guarded(shared: &Shared, headers: &HeaderMap, route: Route) -> Result<Option<Fault>, Response> {
    authorised(shared, headers)?;
    let fault = shared.faults.fire(route);
    match refuse(&fault) {
        Some(response) => Err(response),
        None => Ok(fault),
    }
}

/// The Metadata API's region list: every known region, all served here.
async fn regions(State(shared): App) -> Response {
    let list: Vec<Value> = crate::config::KNOWN_REGIONS
        .iter()
        .map(|code| json!({"code": code, "name": format!("{code} (local)"), "endpoint": format!("http://{}/sapi/v2/", shared.addr)}))
        .collect();
    reply(media::REGIONS, &json!(list), &None)
}

async fn list_solvers(State(shared): App, headers: HeaderMap) -> Response {
    let fault = match guarded(&shared, &headers, Route::Solvers) {
        Ok(f) => f,
        Err(r) => return r,
    };
    let list: Vec<&crate::solver::SolverDescription> =
        shared.solvers.iter().map(|s| &s.description).collect();
    reply(media::SOLVER_LIST, &json!(list), &fault)
}

async fn one_solver(State(shared): App, headers: HeaderMap, Path(name): Path<String>) -> Response {
    let fault = match guarded(&shared, &headers, Route::Solvers) {
        Ok(f) => f,
        Err(r) => return r,
    };
    match shared.solvers.iter().find(|s| s.description.name() == name) {
        Some(served) => reply(media::SOLVER, &json!(served.description), &fault),
        None => error(StatusCode::NOT_FOUND, &format!("Solver {name:?} not found")),
    }
}

/// The most bytes a request body may inflate to (a `Content-Encoding: deflate` body is read up
/// to this and refused beyond it, so a small compressed body cannot make the server inflate
/// gigabytes): 64 MiB, several times the official client's largest batch (20 full Advantage
/// problems, about 0.5 MB of JSON each).
pub(crate) const MAX_INFLATED_BODY: u64 = 64 << 20;

/// The request body (not copied), inflated where it says `deflate`; an error answer (SAPI's
/// JSON form) where it cannot be, or inflates beyond [`MAX_INFLATED_BODY`] (413).
fn inflate(headers: &HeaderMap, body: &Bytes) -> Result<Bytes, Response> {
    let encoding = headers
        .get(header::CONTENT_ENCODING)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("identity");
    match encoding.trim().to_ascii_lowercase().as_str() {
        "identity" => Ok(body.clone()),
        "deflate" => {
            let mut out = Vec::new();
            flate2::read::ZlibDecoder::new(&body[..])
                .take(MAX_INFLATED_BODY + 1)
                .read_to_end(&mut out)
                .map_err(|e| {
                    error(
                        StatusCode::BAD_REQUEST,
                        &format!("body is not a zlib stream: {e}"),
                    )
                })?;
            if out.len() as u64 > MAX_INFLATED_BODY {
                return Err(error(
                    StatusCode::PAYLOAD_TOO_LARGE,
                    &format!(
                        "the body inflates to more than {} MiB",
                        MAX_INFLATED_BODY >> 20
                    ),
                ));
            }
            Ok(Bytes::from(out))
        }
        other => Err(error(
            StatusCode::BAD_REQUEST,
            &format!("unsupported Content-Encoding {other:?}"),
        )),
    }
}

async fn post_problems(State(shared): App, headers: HeaderMap, body: Bytes) -> Response {
    let fault = match guarded(&shared, &headers, Route::Submit) {
        Ok(f) => f,
        Err(r) => return r,
    };
    if let Err(r) = json_content_type(&headers) {
        return r;
    }
    // At most MAX_BATCH jobs, their trees built under the body's budget: a batch past either
    // bound is refused before any job is looked at.
    let jobs: Vec<Value> = match inflate(&headers, &body).and_then(|b| {
        batch::jobs(&b).map_err(|r| refused(r, "body is not a JSON array", "problems"))
    }) {
        Ok(jobs) => jobs,
        Err(answer) => return answer,
    };
    shared
        .submissions
        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let items: Vec<Value> = jobs
        .iter()
        .map(|job| match accept(&shared, job, &fault) {
            Ok(record) => {
                let status = record.status(false);
                let label = record.label.clone().unwrap_or_default();
                if let Ok(mut received) = shared.received.lock() {
                    *received.entry(label).or_insert(0) += 1;
                }
                let id = record.id.clone();
                shared.store.insert(record);
                let _ = shared.queue.send(id);
                status
            }
            Err(message) => json!({"error_code": 400, "error_msg": batch::message(&message)}),
        })
        .collect();
    reply(media::PROBLEMS, &json!(items), &fault)
}

/// The answer to a batch body that was not read: 400 with `malformed` and the parser's reason
/// where it is not JSON of the expected shape, 413 where it is past a bound (of so many
/// `items`, or of its parsed size).
fn refused(refusal: Refusal, malformed: &str, items: &str) -> Response {
    match refusal {
        Refusal::Malformed(_) => error(
            StatusCode::BAD_REQUEST,
            &format!("{malformed}: {}", refusal.describe(items)),
        ),
        Refusal::TooMany | Refusal::TooLarge => {
            error(StatusCode::PAYLOAD_TOO_LARGE, &refusal.describe(items))
        }
    }
}

/// Validates one job and makes its record. Every message repeats at most [`batch::ECHO_CHARS`]
/// characters of what the job held.
fn accept(shared: &Shared, job: &Value, fault: &Option<Fault>) -> Result<Record, String> {
    let name = match &job["solver"] {
        Value::String(s) => s.clone(),
        other => other["name"]
            .as_str()
            .ok_or("job has no solver")?
            .to_string(),
    };
    let served: &Served = shared
        .solvers
        .iter()
        .find(|s| s.description.name() == name)
        .ok_or_else(|| format!("Solver {} not found", echo(format_args!("{name:?}"))))?;
    let label = match &job["label"] {
        Value::Null => None,
        Value::String(l) => Some(l.clone()),
        other => return Err(format!("label {}: not a string", echo(other))),
    };
    let problem_type = match job["type"].as_str() {
        Some("ising") => ProblemType::Ising,
        Some("qubo") => ProblemType::Qubo,
        Some(other) => {
            return Err(format!(
                "unsupported problem type {}",
                echo(format_args!("{other:?}"))
            ));
        }
        None => {
            return Err(format!("problem type {}: not a string", echo(&job["type"])));
        }
    };
    let data = <QpData as serde::Deserialize>::deserialize(&job["data"])
        .map_err(|e| format!("data is not a qp problem: {e}"))?;
    let properties = &served.description.properties;
    let problem = decode_problem(
        &data,
        problem_type,
        &properties.qubits,
        &properties.couplers,
    )
    .map_err(|e| e.to_string())?;
    let params: BTreeMap<String, Value> = match &job["params"] {
        Value::Null => BTreeMap::new(),
        v => serde::Deserialize::deserialize(v).map_err(|e| format!("params: {e}"))?,
    };
    let sampling = sampling(shared, served, &params)?;
    let (fail_with, delay) = match fault {
        Some(Fault::FailProblem { message }) => (Some(message.clone()), Duration::ZERO),
        Some(Fault::SlowAnneal { delay }) => (None, *delay),
        _ => (None, Duration::ZERO),
    };
    let never_complete = matches!(fault, Some(Fault::NeverComplete));
    Ok(Record {
        id: format!(
            "{:08x}-sim-{:012x}",
            next(&shared.next_id),
            rand::random::<u64>() >> 16
        ),
        solver: served.description.identity.clone(),
        problem_type,
        label,
        submitted_on: now_iso8601(),
        solved_on: None,
        lifecycle: Lifecycle::Pending,
        answer: None,
        error_message: None,
        problem,
        sampling,
        fail_with,
        delay,
        never_complete,
        params,
    })
}

fn sampling(
    shared: &Shared,
    served: &Served,
    params: &BTreeMap<String, Value>,
) -> Result<Sampling, String> {
    let known = &served.description.properties.parameters;
    if let Some(name) = params.keys().find(|k| !known.contains_key(*k)) {
        return Err(format!(
            "Unknown parameter {}",
            echo(format_args!("{name:?}"))
        ));
    }
    let num_reads = match params.get("num_reads") {
        None => 1,
        Some(v) => v
            .as_u64()
            .filter(|n| (1..=10_000).contains(n))
            .ok_or_else(|| format!("num_reads = {} is outside [1, 10000]", echo(v)))?
            as usize,
    };
    let histogram = match params.get("answer_mode") {
        None => true,
        Some(Value::String(m)) if m == "histogram" => true,
        Some(Value::String(m)) if m == "raw" => false,
        Some(other) => {
            return Err(format!(
                "answer_mode {} is not raw or histogram",
                echo(other)
            ));
        }
    };
    let auto_scale = match params.get("auto_scale") {
        None => true,
        Some(v) => v
            .as_bool()
            .ok_or_else(|| format!("auto_scale = {} is not a boolean", echo(v)))?,
    };
    let seed = match params.get("x_seed") {
        None => next(&shared.next_seed),
        Some(v) => v
            .as_u64()
            .ok_or_else(|| format!("x_seed = {} is not an unsigned integer", echo(v)))?,
    };
    let annealing_time_us = match params.get("annealing_time") {
        None => served.solver.timing.default_annealing_time,
        Some(v) => v
            .as_f64()
            .filter(|t| (0.5..=2000.0).contains(t))
            .ok_or_else(|| format!("annealing_time = {} is outside [0.5, 2000]", echo(v)))?,
    };
    let microseconds = |name: &str| -> Result<Option<f64>, String> {
        match params.get(name) {
            None => Ok(None),
            Some(v) => v
                .as_f64()
                .filter(|t| (0.0..=10_000.0).contains(t))
                .map(Some)
                .ok_or_else(|| format!("{name} = {} is outside [0, 10000]", echo(v))),
        }
    };
    let reduce_intersample_correlation = match params.get("reduce_intersample_correlation") {
        None => false,
        Some(v) => v.as_bool().ok_or_else(|| {
            format!(
                "reduce_intersample_correlation = {} is not a boolean",
                echo(v)
            )
        })?,
    };
    Ok(Sampling {
        num_reads,
        histogram,
        auto_scale,
        seed,
        annealing_time_us,
        programming_thermalization_us: microseconds("programming_thermalization")?,
        readout_thermalization_us: microseconds("readout_thermalization")?,
        reduce_intersample_correlation,
    })
}

async fn get_problems(
    State(shared): App,
    headers: HeaderMap,
    Query(query): Query<HashMap<String, String>>,
) -> Response {
    let route = if query.contains_key("id") {
        Route::Poll
    } else {
        Route::List
    };
    let fault = match guarded(&shared, &headers, route) {
        Ok(f) => f,
        Err(r) => return r,
    };
    let Some(ids) = query.get("id") else {
        let max = query
            .get("max_results")
            .and_then(|m| m.parse().ok())
            .unwrap_or(1000usize);
        let listed: Vec<Value> = shared
            .store
            .list(|r| {
                query
                    .get("label")
                    .is_none_or(|l| r.label.as_ref() == Some(l))
                    && query
                        .get("status")
                        .is_none_or(|s| r.lifecycle.as_str() == s)
            })
            .iter()
            .take(max)
            .map(|r| r.status(false))
            .collect();
        return reply(media::PROBLEMS, &json!(listed), &fault);
    };
    let ids: Vec<&str> = ids.split(',').filter(|s| !s.is_empty()).collect();
    if ids.len() > MAX_BATCH {
        return error(
            StatusCode::BAD_REQUEST,
            &format!(
                "a status query names at most {MAX_BATCH} ids; this one names {}",
                ids.len()
            ),
        );
    }
    let wait = query
        .get("timeout")
        .and_then(|t| t.parse::<f64>().ok())
        .filter(|t| t.is_finite() && *t > 0.0)
        .map(|t| Duration::from_secs_f64(t.min(300.0)));
    if let Some(wait) = wait {
        let until = tokio::time::Instant::now() + wait;
        loop {
            let changed = shared.store.changed.notified();
            tokio::pin!(changed);
            changed.as_mut().enable();
            // An unknown id is answered at once (its error), as a finished one is.
            let any_done = ids.iter().any(|id| {
                shared
                    .store
                    .get(id)
                    .is_none_or(|r| r.lifecycle.is_terminal())
            });
            if any_done || tokio::time::timeout_at(until, changed).await.is_err() {
                break;
            }
        }
    }
    let statuses: Vec<Value> = ids
        .iter()
        .map(|id| match shared.store.get(id) {
            Some(record) => record.status(shared.inline_answers),
            None => {
                json!({"error_code": 404, "error_msg": format!("Problem {} not found", echo(id))})
            }
        })
        .collect();
    reply(media::PROBLEMS, &json!(statuses), &fault)
}

async fn delete_problems(State(shared): App, headers: HeaderMap, body: Bytes) -> Response {
    let fault = match guarded(&shared, &headers, Route::Cancel) {
        Ok(f) => f,
        Err(r) => return r,
    };
    let ids: Vec<String> = match inflate(&headers, &body).and_then(|b| {
        batch::ids(&b).map_err(|r| refused(r, "body is not a JSON array of ids", "ids"))
    }) {
        Ok(ids) => ids,
        Err(answer) => return answer,
    };
    let items: Vec<Value> = ids
        .iter()
        .map(|id| {
            let found = shared.store.update(id, |r| {
                if !r.lifecycle.is_terminal() {
                    r.lifecycle = Lifecycle::Cancelled;
                }
            });
            match shared.store.get(id) {
                Some(record) if found => record.status(false),
                _ => json!({
                    "error_code": 404,
                    "error_msg": format!("Problem {} not found", echo(id)),
                }),
            }
        })
        .collect();
    reply(media::PROBLEMS, &json!(items), &fault)
}

/// `GET problems/{id}/info`: the problem as submitted (its `qp` data, type, parameters) and its
/// metadata, with the answer once there is one.
async fn get_info(State(shared): App, headers: HeaderMap, Path(id): Path<String>) -> Response {
    let fault = match guarded(&shared, &headers, Route::Answer) {
        Ok(f) => f,
        Err(r) => return r,
    };
    let Some(record) = shared.store.get(&id) else {
        return error(StatusCode::NOT_FOUND, &format!("Problem {id} not found"));
    };
    let served = shared
        .solvers
        .iter()
        .find(|s| s.description.identity == record.solver);
    let data = served.and_then(|s| {
        let p = &s.description.properties;
        crate::codec::encode_problem(&record.problem, &p.qubits, &p.couplers).ok()
    });
    let mut metadata = record.status(false);
    if let Value::Object(m) = &mut metadata {
        m.remove("id");
        m.insert("submitted_by".into(), json!("local-user"));
        m.insert("messages".into(), json!([]));
    }
    let info = json!({
        "id": record.id,
        "data": data,
        "params": record.params,
        "metadata": metadata,
        "answer": record.answer,
    });
    reply(media::PROBLEM_INFO, &info, &fault)
}

/// `GET problems/{id}/messages`: the problem's messages (none are ever raised here).
async fn get_messages(State(shared): App, headers: HeaderMap, Path(id): Path<String>) -> Response {
    let fault = match guarded(&shared, &headers, Route::Answer) {
        Ok(f) => f,
        Err(r) => return r,
    };
    match shared.store.get(&id) {
        Some(_) => reply(media::PROBLEM_MESSAGES, &json!([]), &fault),
        None => error(StatusCode::NOT_FOUND, &format!("Problem {id} not found")),
    }
}

async fn get_problem(State(shared): App, headers: HeaderMap, Path(id): Path<String>) -> Response {
    let fault = match guarded(&shared, &headers, Route::Answer) {
        Ok(f) => f,
        Err(r) => return r,
    };
    match shared.store.get(&id) {
        Some(record) => reply(media::PROBLEM, &record.status(true), &fault),
        None => error(StatusCode::NOT_FOUND, &format!("Problem {id} not found")),
    }
}

async fn get_answer(State(shared): App, headers: HeaderMap, Path(id): Path<String>) -> Response {
    let fault = match guarded(&shared, &headers, Route::Answer) {
        Ok(f) => f,
        Err(r) => return r,
    };
    match shared.store.get(&id).map(|r| r.answer) {
        Some(Some(answer)) => reply(media::ANSWER, &json!({"answer": answer}), &fault),
        Some(None) => error(StatusCode::CONFLICT, &format!("Problem {id} has no answer")),
        None => error(StatusCode::NOT_FOUND, &format!("Problem {id} not found")),
    }
}

/// Waits `delay`, or less if the problem is cancelled (or gone) meanwhile; true if it was not.
async fn wait_unless_cancelled(shared: &Shared, id: &str, delay: Duration) -> bool {
    let until = tokio::time::Instant::now() + delay;
    loop {
        let changed = shared.store.changed.notified();
        tokio::pin!(changed);
        changed.as_mut().enable();
        if shared
            .store
            .get(id)
            .is_none_or(|r| r.lifecycle == Lifecycle::Cancelled)
        {
            return false;
        }
        if tokio::time::timeout_at(until, changed).await.is_err() {
            return true;
        }
    }
}

/// A worker of the job queue: problems are taken in submission order; with one worker (the
/// default, like a QPU) they are annealed one at a time.
pub(crate) async fn work(shared: Arc<Shared>, jobs: Arc<Mutex<mpsc::UnboundedReceiver<String>>>) {
    loop {
        // One worker at a time takes the next problem; several workers anneal side by side.
        let next = jobs.lock().await.recv().await;
        let Some(id) = next else {
            break;
        };
        let Some(record) = shared.store.get(&id) else {
            continue;
        };
        if !record.delay.is_zero() && !wait_unless_cancelled(&shared, &id, record.delay).await {
            continue; // cancelled meanwhile: the worker is free at once
        }
        if record.never_complete {
            shared.store.update(&id, |r| {
                if r.lifecycle == Lifecycle::Pending {
                    r.lifecycle = Lifecycle::InProgress;
                }
            });
            continue;
        }
        let started = shared.store.update(&id, |r| {
            if r.lifecycle == Lifecycle::Pending {
                r.lifecycle = Lifecycle::InProgress;
            }
        });
        if !started || shared.store.get(&id).map(|r| r.lifecycle) != Some(Lifecycle::InProgress) {
            continue;
        }
        let outcome = match &record.fail_with {
            Some(message) => Err(message.clone()),
            None => {
                let Some(served) = shared
                    .solvers
                    .iter()
                    .find(|s| s.description.identity == record.solver)
                else {
                    continue;
                };
                let solver = served.solver.clone();
                let num_variables = served.description.properties.num_qubits.unwrap_or(0);
                let (problem, sampling) = (record.problem.clone(), record.sampling.clone());
                tokio::task::spawn_blocking(move || {
                    solve(&problem, &solver, &sampling, num_variables)
                        .and_then(|a| a.encode(problem.problem_type).map_err(|e| e.to_string()))
                })
                .await
                .unwrap_or_else(|e| Err(format!("annealer task failed: {e}")))
            }
        };
        shared.store.update(&id, |r| {
            if r.lifecycle != Lifecycle::InProgress {
                return; // cancelled meanwhile
            }
            r.solved_on = Some(now_iso8601());
            match outcome {
                Ok(answer) => {
                    r.lifecycle = Lifecycle::Completed;
                    r.answer = serde_json::to_value(answer).ok();
                }
                Err(message) => {
                    r.lifecycle = Lifecycle::Failed;
                    r.error_message = Some(message);
                }
            }
        });
    }
}
