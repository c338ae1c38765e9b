//! The server's problem store and job queue.

use std::collections::HashMap;
use std::sync::Mutex;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde_json::{Value, json};
use tokio::sync::Notify;

use crate::codec::{ProblemType, StructuredProblem};
use crate::solver::SolverIdentity;

use super::anneal::Sampling;

/// Where a problem is in its life.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lifecycle {
    /// Queued.
    Pending,
    /// Being annealed.
    InProgress,
    /// Answered.
    Completed,
    /// Failed; see its message.
    Failed,
    /// Cancelled before it finished.
    Cancelled,
}

impl Lifecycle {
    /// SAPI's name of the state (`"PENDING"`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Lifecycle::Pending => "PENDING",
            Lifecycle::InProgress => "IN_PROGRESS",
            Lifecycle::Completed => "COMPLETED",
            Lifecycle::Failed => "FAILED",
            Lifecycle::Cancelled => "CANCELLED",
        }
    }

    /// COMPLETED, FAILED or CANCELLED.
    pub fn is_terminal(self) -> bool {
        matches!(
            self,
            Lifecycle::Completed | Lifecycle::Failed | Lifecycle::Cancelled
        )
    }
}

/// One submitted problem.
#[derive(Debug, Clone)]
pub(crate) struct Record {
    pub id: String,
    pub solver: SolverIdentity,
    pub problem_type: ProblemType,
    pub label: Option<String>,
    pub submitted_on: String,
    pub solved_on: Option<String>,
    pub lifecycle: Lifecycle,
    pub answer: Option<Value>,
    pub error_message: Option<String>,
    pub problem: StructuredProblem,
    pub sampling: Sampling,
    pub fail_with: Option<String>,
    pub delay: Duration,
    /// Goes IN_PROGRESS and stays there until cancelled (the `NeverComplete` fault).
    pub never_complete: bool,
    /// The sampling parameters as submitted.
    pub params: std::collections::BTreeMap<String, Value>,
}

/// One request as the server's log keeps it (`GET /control/requests`): no header, so no token.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LoggedRequest {
    /// `GET`, `POST`, ...
    pub method: String,
    /// The path and query.
    pub path: String,
    /// The request body's size as received (compressed if it was), bytes; `None` for one
    /// refused as too large.
    pub bytes: Option<u64>,
    /// The answer's status.
    pub status: u16,
    /// When it was answered (ISO 8601).
    pub at: String,
}

/// The most requests the log keeps (the oldest go first).
pub(crate) const LOG_CAPACITY: usize = 100_000;

impl Record {
    /// The status object; with the answer when asked and COMPLETED.
    pub fn status(&self, with_answer: bool) -> Value {
        let mut status = json!({
            "id": self.id,
            "type": self.problem_type.as_str(),
            "solver": self.solver,
            "label": self.label,
            "status": self.lifecycle.as_str(),
            "submitted_on": self.submitted_on,
        });
        if let Some(solved) = &self.solved_on {
            status["solved_on"] = json!(solved);
        }
        if let Some(message) = &self.error_message {
            status["error_message"] = json!(message);
        }
        if with_answer && let Some(answer) = &self.answer {
            status["answer"] = answer.clone();
        }
        status
    }
}

/// All problems, in submission order, and a notification for every change of state.
#[derive(Debug, Default)]
pub(crate) struct Store {
    records: Mutex<Vec<Record>>,
    by_id: Mutex<HashMap<String, usize>>,
    pub changed: Notify,
}

impl Store {
    pub fn insert(&self, record: Record) {
        if let (Ok(mut records), Ok(mut by_id)) = (self.records.lock(), self.by_id.lock()) {
            by_id.insert(record.id.clone(), records.len());
            records.push(record);
        }
        self.changed.notify_waiters();
    }

    pub fn get(&self, id: &str) -> Option<Record> {
        let at = *self.by_id.lock().ok()?.get(id)?;
        self.records.lock().ok()?.get(at).cloned()
    }

    /// Applies `change` to the record; returns false if it does not exist.
    pub fn update(&self, id: &str, change: impl FnOnce(&mut Record)) -> bool {
        let Some(at) = self.by_id.lock().ok().and_then(|m| m.get(id).copied()) else {
            return false;
        };
        let done = match self.records.lock() {
            Ok(mut records) => {
                change(&mut records[at]);
                true
            }
            Err(_) => false,
        };
        self.changed.notify_waiters();
        done
    }

    /// Every record that passes `keep`, newest first.
    pub fn list(&self, keep: impl Fn(&Record) -> bool) -> Vec<Record> {
        self.records
            .lock()
            .map(|r| r.iter().rev().filter(|r| keep(r)).cloned().collect())
            .unwrap_or_default()
    }
}

/// Now in ISO 8601 (UTC, milliseconds), without a calendar crate.
pub(crate) fn now_iso8601() -> String {
    let since = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default();
    let secs = since.as_secs();
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60,
        since.subsec_millis()
    )
}
