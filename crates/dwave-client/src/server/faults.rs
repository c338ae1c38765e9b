//! Fault injection: each fault fires on the next `count` requests of its route, then retires.
//!
//! Faults are armed from Rust ([`LocalSapi::arm`](super::LocalSapi::arm)), from the command
//! line (`cargo xtask sapi-serve --fault route=submit,kind=server-error,status=503,count=2`,
//! parsed by [`ArmedFault::parse`]) or at run time over HTTP (`POST /control/faults` with the
//! JSON form, `GET` lists what is armed and how many requests each has left, `DELETE` clears),
//! so that any client, D-Wave's own included, can be tested against them.

use std::sync::Mutex;
use std::time::Duration;

use serde::{Deserialize, Serialize};

/// Which requests a fault applies to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Route {
    /// `POST problems/`.
    Submit,
    /// `GET problems/?id=...` (status polls).
    Poll,
    /// `GET problems/{id}/`, `problems/{id}/answer`, `problems/{id}/info`, `.../messages`.
    Answer,
    /// `GET problems/?label=...` (problem lists).
    List,
    /// `GET solvers/remote/...`.
    Solvers,
    /// `DELETE problems/` (cancellation).
    Cancel,
}

/// What goes wrong.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Fault {
    /// 429 with `Retry-After: seconds`.
    RateLimited {
        /// The `Retry-After` value.
        retry_after_s: u32,
    },
    /// A 5xx status with SAPI's error body, with `Retry-After` if given.
    ServerError {
        /// The status (500..=599).
        status: u16,
        /// The `Retry-After` value, if any.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        retry_after_s: Option<u32>,
    },
    /// A 4xx status with SAPI's error body (on any route, submissions included).
    ClientError {
        /// The status (400..=499).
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
    /// Every problem submitted while the fault lasts waits this long before it is annealed (to
    /// outlast long polls, or to be cancelled: a cancellation frees the worker at once).
    SlowAnneal {
        /// The delay (`delay_s` in the JSON form).
        #[serde(rename = "delay_s", with = "seconds")]
        delay: Duration,
    },
    /// Every problem submitted while the fault lasts goes IN_PROGRESS and never completes
    /// (until it is cancelled); the worker goes on with the next problem.
    NeverComplete,
}

/// A `Duration` as seconds (a float) in JSON.
mod seconds {
    use std::time::Duration;

    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(d: &Duration, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(d.as_secs_f64())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Duration, D::Error> {
        let s = f64::deserialize(d)?;
        Duration::try_from_secs_f64(s).map_err(|_| {
            serde::de::Error::custom(format!("delay_s = {s}: not a non-negative duration"))
        })
    }
}

/// A fault armed for a number of requests of one route.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmedFault {
    /// The route.
    pub route: Route,
    /// The fault.
    pub fault: Fault,
    /// How many requests it fires on (what is left, when listed).
    pub count: u32,
}

impl ArmedFault {
    /// Parses the command-line form: `route=ROUTE,kind=KIND,count=N` and the fault's own
    /// fields (`status=503`, `retry_after_s=2`, `message=...`, `delay_s=1.5`), e.g.
    /// `route=submit,kind=server-error,status=503,count=2`. Errors name the bad field.
    pub fn parse(text: &str) -> Result<ArmedFault, String> {
        let mut route = None;
        let mut count = None;
        let mut fault = serde_json::Map::new();
        for part in text.split(',').filter(|p| !p.trim().is_empty()) {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| format!("fault {text:?}: {part:?} is not KEY=VALUE"))?;
            let (key, value) = (key.trim(), value.trim());
            match key {
                "route" => route = Some(serde_json::Value::String(value.into())),
                "count" => count = Some(value.to_owned()),
                // A message stays text even when it looks like a number.
                "message" => {
                    fault.insert(key.to_owned(), serde_json::Value::String(value.into()));
                }
                _ => {
                    let json = value
                        .parse::<u64>()
                        .map(serde_json::Value::from)
                        .or_else(|_| value.parse::<f64>().map(serde_json::Value::from))
                        .unwrap_or_else(|_| serde_json::Value::String(value.into()));
                    fault.insert(key.to_owned(), json);
                }
            }
        }
        let count: u32 = count
            .ok_or_else(|| format!("fault {text:?}: no count=N"))?
            .parse()
            .map_err(|e| format!("fault {text:?}: count: {e}"))?;
        let value = serde_json::json!({
            "route": route.ok_or_else(|| format!("fault {text:?}: no route=ROUTE"))?,
            "fault": fault,
            "count": count,
        });
        ArmedFault::from_json(value).map_err(|e| format!("fault {text:?}: {e}"))
    }

    /// The JSON form (`{"route", "fault": {"kind", ...}, "count"}`), checked: an unknown
    /// field of the fault is refused by name (serde lets unit variants of a tagged enum take
    /// any), and so is a status outside its class.
    pub fn from_json(value: serde_json::Value) -> Result<ArmedFault, String> {
        // The fault's fields given with a value (a null one counts as not given).
        let given: Vec<String> = value["fault"]
            .as_object()
            .map(|m| {
                m.iter()
                    .filter(|(_, v)| !v.is_null())
                    .map(|(k, _)| k.clone())
                    .collect()
            })
            .unwrap_or_default();
        let armed: ArmedFault = serde_json::from_value(value).map_err(|e| e.to_string())?;
        let known = serde_json::to_value(&armed.fault).map_err(|e| e.to_string())?;
        if let Some(unknown) = given.iter().find(|k| known.get(k.as_str()).is_none()) {
            return Err(format!(
                "unknown field `{unknown}` of fault kind {}",
                known["kind"]
            ));
        }
        armed.check()?;
        Ok(armed)
    }

    /// Checks the status ranges.
    pub fn check(&self) -> Result<(), String> {
        match self.fault {
            Fault::ServerError { status, .. } if !(500..=599).contains(&status) => Err(format!(
                "server-error status {status}: must be in 500..=599"
            )),
            Fault::ClientError { status } if !(400..=499).contains(&status) => Err(format!(
                "client-error status {status}: must be in 400..=499"
            )),
            _ => Ok(()),
        }
    }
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

    /// What is armed, with the requests each has left.
    pub(crate) fn armed(&self) -> Vec<ArmedFault> {
        self.armed.lock().map(|a| a.clone()).unwrap_or_default()
    }

    /// Disarms everything.
    pub(crate) fn clear(&self) {
        if let Ok(mut armed) = self.armed.lock() {
            armed.clear();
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_command_line_form_parses_and_names_bad_fields() {
        let armed = ArmedFault::parse("route=submit,kind=server-error,status=503,count=2").unwrap();
        assert_eq!(
            armed,
            ArmedFault {
                route: Route::Submit,
                fault: Fault::ServerError {
                    status: 503,
                    retry_after_s: None
                },
                count: 2
            }
        );
        let slow = ArmedFault::parse("route=submit,kind=slow-anneal,delay_s=1.5,count=1").unwrap();
        assert_eq!(
            slow.fault,
            Fault::SlowAnneal {
                delay: Duration::from_millis(1500)
            }
        );
        let message = ArmedFault::parse("route=submit,kind=fail-problem,message=42,count=1");
        assert_eq!(
            message.unwrap().fault,
            Fault::FailProblem {
                message: "42".into()
            }
        );
        for (bad, named) in [
            (
                "route=submit,kind=server-error,status=404,count=1",
                "500..=599",
            ),
            (
                "route=submit,kind=client-error,status=503,count=1",
                "400..=499",
            ),
            ("route=nowhere,kind=truncated-body,count=1", "nowhere"),
            ("route=submit,kind=meteor,count=1", "meteor"),
            ("route=submit,kind=truncated-body", "no count"),
            ("kind=truncated-body,count=1", "no route"),
            ("route=submit,kind=truncated-body,count=-1", "count"),
            ("route=submit,kind=rate-limited,count=1", "retry_after_s"),
            (
                "route=submit,kind=truncated-body,colour=red,count=1",
                "colour",
            ),
            (
                "route=submit,kind=slow-anneal,delay_s=-1,count=1",
                "delay_s",
            ),
        ] {
            let err = ArmedFault::parse(bad).unwrap_err();
            assert!(err.contains(named), "{bad}: {err}");
        }
    }

    #[test]
    fn the_json_form_round_trips() {
        let armed = ArmedFault {
            route: Route::Poll,
            fault: Fault::RateLimited { retry_after_s: 3 },
            count: 4,
        };
        let text = serde_json::to_string(&armed).unwrap();
        assert_eq!(
            text,
            r#"{"route":"poll","fault":{"kind":"rate-limited","retry_after_s":3},"count":4}"#
        );
        assert_eq!(serde_json::from_str::<ArmedFault>(&text).unwrap(), armed);
    }
}
