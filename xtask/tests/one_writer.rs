#![allow(clippy::unwrap_used)]
//! One writer per result folder, across processes: two runs of one study started together into
//! one folder (exactly one runs, the other is refused naming the holder), a run refused while
//! another process holds the folder, and a holder killed with SIGKILL mid-run (a rerun takes the
//! folder and completes with every job recorded once).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The Slurm check's small Study A (FERL and DQN at 3 and 6 steps, one thread) with 60 runs
/// instead of 3: 480 jobs, a few seconds, so that a second run starts while the first works.
fn config(test: &str) -> PathBuf {
    let tiny = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.ci/slurm/study-a-tiny.toml");
    let text = std::fs::read_to_string(tiny).unwrap();
    assert!(text.contains("\nruns = 3\n"));
    let path = std::env::temp_dir().join(format!(
        "xtask-one-writer-{test}-{}.toml",
        std::process::id()
    ));
    // Renamed into place: a run started a moment ago may be reading the file.
    static WRITES: AtomicUsize = AtomicUsize::new(0);
    let partial = path.with_extension(format!(
        "partial-{}",
        WRITES.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&partial, text.replace("\nruns = 3\n", "\nruns = 60\n")).unwrap();
    std::fs::rename(&partial, &path).unwrap();
    path
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("xtask-one-writer-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// The study run into `out` (its config written under `out`'s name, one file per test).
fn study(out: &Path) -> Command {
    let name = out.file_name().unwrap().to_string_lossy().into_owned();
    let mut command = Command::new(env!("CARGO_BIN_EXE_xtask"));
    command
        .args(["experiment", "study-a", "--config"])
        .arg(config(&name))
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    command
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// Every record's job key (its fields but the results), checked to appear once.
fn keys_once(out: &Path) -> usize {
    let text = std::fs::read_to_string(out.join("runs.jsonl")).unwrap();
    let mut keys = BTreeSet::new();
    for line in text.lines() {
        let record: serde_json::Value = serde_json::from_str(line).unwrap();
        let key: Vec<String> = ["algorithm", "replay", "steps", "run"]
            .iter()
            .map(|field| record[*field].to_string())
            .collect();
        assert!(keys.insert(key.clone()), "job {key:?} recorded twice");
    }
    keys.len()
}

#[test]
fn two_runs_started_together_into_one_folder_run_once() {
    let out = scratch("race");
    let first = study(&out).spawn().unwrap();
    let second = study(&out).spawn().unwrap();
    let outputs = [
        first.wait_with_output().unwrap(),
        second.wait_with_output().unwrap(),
    ];
    let refused: Vec<&Output> = outputs.iter().filter(|o| !o.status.success()).collect();
    assert_eq!(
        refused.len(),
        1,
        "{:?}",
        outputs.iter().map(stderr).collect::<Vec<_>>()
    );
    let message = stderr(refused[0]);
    assert!(
        message.contains("is being written by another run") && message.contains("process "),
        "{message}"
    );
    assert!(keys_once(&out) > 0);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_killed_holder_leaves_no_stale_lock_and_a_rerun_records_every_job_once() {
    let out = scratch("kill");
    std::fs::create_dir_all(&out).unwrap();
    // Another process holding the folder (this test, as the lock's owner) refuses a run at once.
    let lock_path = out.join("run.lock");
    let held = std::fs::File::create(&lock_path).unwrap();
    held.try_lock().unwrap();
    std::fs::write(&lock_path, "process 4242 on a test host\n").unwrap();
    let refused = study(&out).output().unwrap();
    assert!(!refused.status.success());
    assert!(
        stderr(&refused).contains("process 4242 on a test host"),
        "{}",
        stderr(&refused)
    );
    assert!(!out.join("runs.jsonl").exists());
    drop(held);

    // A holder killed mid-run: its lock ends with it; the rerun completes.
    let mut holder = study(&out).spawn().unwrap();
    let runs = out.join("runs.jsonl");
    let started = Instant::now();
    while std::fs::metadata(&runs).map_or(true, |m| m.len() == 0)
        && started.elapsed() < Duration::from_secs(120)
    {
        std::thread::sleep(Duration::from_millis(10));
    }
    holder.kill().unwrap();
    holder.wait().unwrap();
    let rerun = study(&out).output().unwrap();
    assert!(rerun.status.success(), "{}", stderr(&rerun));
    let complete = scratch("complete");
    let single = study(&complete).output().unwrap();
    assert!(single.status.success(), "{}", stderr(&single));
    assert_eq!(keys_once(&out), keys_once(&complete));
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&complete);
}
