//! Fault injection: each fault fires on the next `count` requests of its kind, then retires.

use std::sync::Mutex;
use std::time::Duration;

/// Which requests a fault applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Route {
    /// `POST problems/`.
    Submit,
    /// `GET problems/?id=...` (status polls).
    Poll,
    /// `GET problems/{id}/` and `GET problems/{id}/answer`.
    Answer,
    /// `GET problems/?label=...` (problem lists).
    List,
    /// `GET solvers/remote/...`.
    Solvers,
}

/// What goes wrong.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// 429 with `Retry-After: seconds`.
    RateLimited {
        /// The `Retry-After` value.
        retry_after_s: u32,
    },
    /// A 5xx status with SAPI's error body.
    ServerError {
        /// The status (500..=599).
        status: u16,
    },
    /// A 200 answer whose body stops half way (the connection is cut).
    TruncatedBody,
    /// A complete 200 answer with the right media type whose body is not JSON.
    MalformedBody,
    /// The request is served (a submission is accepted), then the connection drops before the
    /// answer's body.
    DropAfterAccept,
    /// Every problem submitted while the fault lasts ends FAILED with this message.
    FailProblem {
        /// The `error_message`.
        message: String,
    },
    /// Every problem submitted while the fault lasts takes this long before it is annealed
    /// (to outlast long polls, or to be cancelled).
    SlowAnneal {
        /// The delay.
        delay: Duration,
    },
}

/// A fault armed for a number of requests of one route.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmedFault {
    /// The route.
    pub route: Route,
    /// The fault.
    pub fault: Fault,
    /// How many requests it fires on.
    pub count: u32,
}

/// The faults of one server.
#[derive(Debug, Default)]
pub(crate) struct FaultPlan {
    armed: Mutex<Vec<ArmedFault>>,
}

impl FaultPlan {
    pub(crate) fn arm(&self, fault: ArmedFault) {
        if let Ok(mut armed) = self.armed.lock() {
            armed.push(fault);
        }
    }

    /// The fault that fires on this request, if any (using up one of its count).
    pub(crate) fn fire(&self, route: Route) -> Option<Fault> {
        let mut armed = self.armed.lock().ok()?;
        let at = armed.iter().position(|a| a.route == route && a.count > 0)?;
        armed[at].count -= 1;
        let fault = armed[at].fault.clone();
        armed.retain(|a| a.count > 0);
        Some(fault)
    }
}
