//! The client's error type. No variant carries the API token: requests are described by method
//! and path, and server messages are passed on as the server wrote them.

use std::time::Duration;

use thiserror::Error;

/// Everything a SAPI call, a codec or a configuration can fail with.
#[derive(Debug, Clone, Error)]
#[non_exhaustive]
pub enum ClientError {
    /// A configuration value is missing or malformed; `field` names it.
    #[error("configuration: {field}: {detail}")]
    Config {
        /// The option (`"endpoint"`, `"region"`, `"dwave.conf [prod] request_timeout"`).
        field: String,
        /// What is wrong with it.
        detail: String,
    },
    /// No API token in the explicit options, `DWAVE_API_TOKEN` or `dwave.conf`.
    #[error("configuration: no API token (set DWAVE_API_TOKEN or `token` in dwave.conf)")]
    MissingToken,
    /// An endpoint with plain `http` that is not on the loopback interface.
    #[error("endpoint {endpoint} uses plain http; only https is allowed, except to loopback")]
    InsecureEndpoint {
        /// The endpoint as configured.
        endpoint: String,
    },
    /// The transport failed (connection refused or dropped, TLS, timeout of one request).
    #[error("{method} {path}: transport error: {detail}")]
    Transport {
        /// HTTP method.
        method: String,
        /// Path relative to the SAPI endpoint.
        path: String,
        /// The transport's message.
        detail: String,
    },
    /// 401: the token was refused.
    #[error("{method} {path}: authentication failed (401): {message}")]
    Authentication {
        /// HTTP method.
        method: String,
        /// Path relative to the SAPI endpoint.
        path: String,
        /// The server's message.
        message: String,
    },
    /// Any other non-2xx answer, with SAPI's `error_code`/`error_msg` when the body has them.
    #[error("{method} {path}: HTTP {status}: {message}")]
    Api {
        /// HTTP method.
        method: String,
        /// Path relative to the SAPI endpoint.
        path: String,
        /// HTTP status.
        status: u16,
        /// SAPI's `error_code`, if the body was SAPI's error object.
        code: Option<i64>,
        /// SAPI's `error_msg`, or the raw body.
        message: String,
    },
    /// A 2xx answer that is not what the protocol promises (media type, JSON, encoding).
    #[error("{what}: invalid response: {detail}")]
    InvalidResponse {
        /// Which request or field.
        what: String,
        /// What is wrong.
        detail: String,
    },
    /// No solver of that name.
    #[error("solver {name:?} not found")]
    SolverNotFound {
        /// The name asked for.
        name: String,
    },
    /// No solver passes the filters.
    #[error("no solver matches {filter}")]
    NoSolver {
        /// The filters, as given.
        filter: String,
    },
    /// The problem does not fit the solver's graph (a qubit or coupler it lacks).
    #[error("problem does not fit solver {solver}: {detail}")]
    ProblemStructure {
        /// The solver's name.
        solver: String,
        /// The first qubit or coupler missing.
        detail: String,
    },
    /// A sampling parameter the solver does not list (names starting with `x_` are exempt).
    #[error("solver {solver} has no parameter {name:?}")]
    UnknownParameter {
        /// The solver's name.
        solver: String,
        /// The parameter.
        name: String,
    },
    /// A parameter value the client can check locally is out of range.
    #[error("parameter {name} = {value} is outside the solver's range {range}")]
    ParameterOutOfRange {
        /// The parameter.
        name: String,
        /// The value given.
        value: String,
        /// The solver's range.
        range: String,
    },
    /// The solver answered the submission of this job with an error item.
    #[error("submission rejected (error {code}): {message}")]
    Rejected {
        /// SAPI's `error_code`.
        code: i64,
        /// SAPI's `error_msg`.
        message: String,
    },
    /// The problem ended FAILED.
    #[error("problem {id} failed: {message}")]
    ProblemFailed {
        /// Problem id.
        id: String,
        /// The server's `error_message`.
        message: String,
    },
    /// The problem failed because the solver is offline.
    #[error("problem {id}: solver offline: {message}")]
    SolverOffline {
        /// Problem id.
        id: String,
        /// The server's `error_message`.
        message: String,
    },
    /// The problem ended CANCELLED.
    #[error("problem {id} was cancelled")]
    Cancelled {
        /// Problem id.
        id: String,
    },
    /// The call's overall deadline passed before the problem finished.
    #[error("problem {id} not finished after {elapsed:?} (deadline)")]
    Deadline {
        /// Problem id, or `"(submission)"` when the problem was never accepted.
        id: String,
        /// How long the call had run.
        elapsed: Duration,
    },
    /// A submission timed out and listing problems by label could not tell whether it arrived.
    #[error("submission with label {label:?} timed out and could not be reconciled: {detail}")]
    Unreconciled {
        /// The label the submission carried.
        label: String,
        /// Why reconciliation failed.
        detail: String,
    },
    /// The `qp` codec met malformed data.
    #[error("qp codec: {field}: {detail}")]
    Codec {
        /// The field (`"lin"`, `"solutions"`, ...).
        field: String,
        /// What is wrong.
        detail: String,
    },
    /// A model error (building the `SampleSet` or the problem).
    #[error(transparent)]
    Model(#[from] ising_model::IsingError),
}

/// Results of this crate.
pub type Result<T> = std::result::Result<T, ClientError>;

pub(crate) fn codec(field: &str, detail: impl Into<String>) -> ClientError {
    ClientError::Codec {
        field: field.into(),
        detail: detail.into(),
    }
}
