//! The search's journal, as Optuna's journal storage keeps one: an append-only JSON-lines file
//! of trial events (asked, alive, finished, failed) that every worker replays to learn the
//! search's state, changed only under an advisory lock on `journal.lock`, so that workers on
//! one machine or on a cluster's shared file system run one search together.
//!
//! A trial whose worker went silent (no event for `timeout` seconds: killed, or its node lost)
//! is asked again with the same point; a trial is counted once, by its first `finished` or
//! `failed` event, so a late answer from a worker thought dead changes nothing.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

use super::space::Point;

/// One line of the journal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Event {
    /// A worker took a trial (new, or again after its worker went silent).
    Asked {
        /// Trial number, from 0.
        trial: usize,
        /// Its point.
        params: Point,
        /// Who took it (`host:pid`).
        worker: String,
        /// When, s since the Unix epoch.
        at: f64,
    },
    /// The worker of a running trial is alive.
    Alive {
        /// Trial number.
        trial: usize,
        /// Who.
        worker: String,
        /// When.
        at: f64,
    },
    /// A trial's result.
    Finished {
        /// Trial number.
        trial: usize,
        /// The score of every run done, in run order.
        scores: Vec<f64>,
        /// Their mean.
        score: f64,
        /// Its standard error.
        stderr: f64,
        /// Stopped after its first runs by the median rule.
        pruned: bool,
        /// Wall time, s.
        seconds: f64,
        /// Who.
        worker: String,
        /// When.
        at: f64,
    },
    /// A trial that could not run (its point made a config the study refuses, or a run
    /// failed).
    Failed {
        /// Trial number.
        trial: usize,
        /// The error.
        error: String,
        /// Who.
        worker: String,
        /// When.
        at: f64,
    },
}

/// A trial's state after replaying the journal.
#[derive(Debug, Clone, PartialEq)]
pub enum Status {
    /// Taken by a worker, last heard of at this time.
    Running {
        /// Last event's time.
        seen: f64,
    },
    /// Done: its scores.
    Finished {
        /// Every run's score.
        scores: Vec<f64>,
        /// Mean.
        score: f64,
        /// Standard error.
        stderr: f64,
        /// Pruned by the median rule.
        pruned: bool,
    },
    /// Could not run.
    Failed {
        /// Why.
        error: String,
    },
}

/// One trial: its point and state.
#[derive(Debug, Clone, PartialEq)]
pub struct Trial {
    /// Its point.
    pub params: Point,
    /// Its state.
    pub status: Status,
}

/// The search's trials by number, replayed from events in journal order.
pub fn replay(events: &[Event]) -> BTreeMap<usize, Trial> {
    let mut trials: BTreeMap<usize, Trial> = BTreeMap::new();
    for event in events {
        match event {
            Event::Asked {
                trial, params, at, ..
            } => {
                let entry = trials.entry(*trial).or_insert_with(|| Trial {
                    params: params.clone(),
                    status: Status::Running { seen: *at },
                });
                if let Status::Running { seen } = &mut entry.status {
                    *seen = seen.max(*at);
                }
            }
            Event::Alive { trial, at, .. } => {
                if let Some(Trial {
                    status: Status::Running { seen },
                    ..
                }) = trials.get_mut(trial)
                {
                    *seen = seen.max(*at);
                }
            }
            Event::Finished {
                trial,
                scores,
                score,
                stderr,
                pruned,
                ..
            } => {
                if let Some(t) = trials.get_mut(trial)
                    && matches!(t.status, Status::Running { .. })
                {
                    t.status = Status::Finished {
                        scores: scores.clone(),
                        score: *score,
                        stderr: *stderr,
                        pruned: *pruned,
                    };
                }
            }
            Event::Failed { trial, error, .. } => {
                if let Some(t) = trials.get_mut(trial)
                    && matches!(t.status, Status::Running { .. })
                {
                    t.status = Status::Failed {
                        error: error.clone(),
                    };
                }
            }
        }
    }
    trials
}

/// The journal of a search folder.
pub struct Journal {
    path: PathBuf,
    lock: PathBuf,
}

/// Seconds since the Unix epoch.
pub fn now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

impl Journal {
    /// The journal of the search folder `dir` (created on first use).
    pub fn new(dir: &Path) -> Journal {
        Journal {
            path: dir.join("journal.jsonl"),
            lock: dir.join("journal.lock"),
        }
    }

    /// Runs `f` holding the lock, with every event so far; the events `f` returns are
    /// appended, each line in one write, before the lock is released.
    pub fn transact<T>(
        &self,
        f: impl FnOnce(&[Event]) -> anyhow::Result<(Vec<Event>, T)>,
    ) -> anyhow::Result<T> {
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&self.lock)
            .with_context(|| format!("opening {}", self.lock.display()))?;
        lock.lock()
            .with_context(|| format!("locking {}", self.lock.display()))?;
        crate::runner::cut_torn_tail(&self.path)?;
        let events = self.read()?;
        let (fresh, value) = f(&events)?;
        if !fresh.is_empty() {
            let mut file = std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&self.path)
                .with_context(|| format!("opening {}", self.path.display()))?;
            for event in &fresh {
                let line = serde_json::to_string(event)? + "\n";
                file.write_all(line.as_bytes())
                    .and_then(|()| file.sync_data())
                    .with_context(|| format!("writing {}", self.path.display()))?;
            }
        }
        drop(lock);
        Ok(value)
    }

    /// Appends one event under the lock.
    pub fn append(&self, event: Event) -> anyhow::Result<()> {
        self.transact(|_| Ok((vec![event], ())))
    }

    /// Every event (a missing journal has none); a line that does not parse is an error that
    /// names it, never skipped: a search must not lose a finished trial silently.
    pub fn read(&self) -> anyhow::Result<Vec<Event>> {
        let text = match std::fs::read_to_string(&self.path) {
            Ok(text) => text,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(e).with_context(|| format!("reading {}", self.path.display())),
        };
        text.lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| {
                serde_json::from_str(l).with_context(|| {
                    format!(
                        "{} line {}: not a journal event",
                        self.path.display(),
                        i + 1
                    )
                })
            })
            .collect()
    }
}

/// Refuses a journal whose trial numbers are not 0, 1, 2, ... (an edited or foreign one).
pub fn check_numbers(trials: &BTreeMap<usize, Trial>) -> anyhow::Result<()> {
    if let Some((i, n)) = trials.keys().enumerate().find(|(i, n)| i != *n) {
        bail!("the journal has trial {n} but no trial {i}: not a journal this tool wrote");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn asked(trial: usize, at: f64) -> Event {
        Event::Asked {
            trial,
            params: Point::new(),
            worker: "w".into(),
            at,
        }
    }

    fn finished(trial: usize, score: f64) -> Event {
        Event::Finished {
            trial,
            scores: vec![score],
            score,
            stderr: 0.0,
            pruned: false,
            seconds: 1.0,
            worker: "w".into(),
            at: 5.0,
        }
    }

    #[test]
    fn a_trial_counts_once_by_its_first_answer() {
        let events = vec![
            asked(0, 1.0),
            asked(1, 1.0),
            Event::Alive {
                trial: 1,
                worker: "w".into(),
                at: 3.0,
            },
            finished(0, 0.5),
            // Trial 1's worker went silent; another took it again and answered; the first
            // answered late: counted once, the first answer.
            asked(1, 9.0),
            finished(1, 0.7),
            finished(1, 0.1),
            finished(0, 0.9),
        ];
        let trials = replay(&events);
        assert_eq!(trials.len(), 2);
        let score = |t: &Trial| match t.status {
            Status::Finished { score, .. } => score,
            _ => f64::NAN,
        };
        assert_eq!(score(&trials[&0]), 0.5);
        assert_eq!(score(&trials[&1]), 0.7);
        let running = replay(&events[..5]);
        assert_eq!(running[&1].status, Status::Running { seen: 9.0 });
        check_numbers(&trials).unwrap();
        let gap = replay(&[asked(0, 1.0), asked(2, 1.0)]);
        assert!(check_numbers(&gap).is_err());
    }

    #[test]
    fn events_round_trip_and_a_torn_tail_is_cut_under_the_lock() {
        let dir = std::env::temp_dir().join(format!("xtask-journal-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let journal = Journal::new(&dir);
        journal.append(asked(0, 1.0)).unwrap();
        journal.append(finished(0, 0.25)).unwrap();
        let path = dir.join("journal.jsonl");
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("{\"event\":\"asked\",\"tri");
        std::fs::write(&path, &text).unwrap();
        journal.append(asked(1, 2.0)).unwrap();
        assert_eq!(
            journal.read().unwrap(),
            vec![asked(0, 1.0), finished(0, 0.25), asked(1, 2.0)]
        );
        // A line in the middle that is no event is an error naming it, not skipped.
        let text = std::fs::read_to_string(&path)
            .unwrap()
            .replacen("asked", "askd", 1);
        std::fs::write(&path, text).unwrap();
        let err = format!("{:#}", journal.read().unwrap_err());
        assert!(err.contains("line 1: not a journal event"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
