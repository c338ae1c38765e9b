//! The studies end to end, through the library's public entry points (one test binary, so
//! that the workspace links it once): whole tiny studies run, sharded and merged, budgeted and
//! resumed, on the built-in annealer and through the local SAPI server; a search's trial
//! against the study run itself; every shipped config loaded and checked.

#![allow(clippy::unwrap_used)]

mod study_a;
mod study_b;
mod study_c;
