//! `cargo xtask slurm`: a study or a search as a Slurm job array and a merge job after it.
//!
//! `slurm experiment STUDY --shards N` writes `array.sbatch` (task I runs `experiment
//! --shard I/N` into its own shard folder) and `merge.sbatch` (`merge` of the N folders into
//! `--out`); `slurm tune STUDY --workers N` writes an array of N search workers on one journal
//! and a merge job that writes the report. Both go into `OUT.slurm/` beside the result folder,
//! with the tasks' logs; `--submit` submits the array and the merge job with
//! `--dependency=afterok:ARRAY`. The lines a cluster's users edit (partition, account, time) are
//! flags here and marked in the scripts.

use std::path::{Path, PathBuf};
use std::process::Command;

use anyhow::{Context, bail};

/// What `slurm` writes (and with `submit`, submits).
#[derive(Debug, Clone)]
pub struct Request {
    /// What the array's tasks run.
    pub what: What,
    /// What each task asks of the cluster.
    pub resources: Resources,
}

/// What the array runs.
#[derive(Debug, Clone)]
pub enum What {
    /// A study, split into `--shards` shards.
    Experiment {
        /// The study's name.
        name: String,
        /// Its config file (default `configs/NAME.toml`).
        config: Option<PathBuf>,
        /// Array tasks (shards).
        shards: usize,
        /// The merged result folder (default `results/` and the config file's name).
        out: Option<PathBuf>,
    },
    /// A search, run by `--workers` workers on one journal.
    Tune {
        /// The study searched.
        study: String,
        /// The search config.
        config: PathBuf,
        /// Array tasks (workers).
        workers: usize,
        /// The search folder (default `results/` and the config file's name).
        out: Option<PathBuf>,
        /// The merge job also validates the top K trials on held-out seeds (`tune --validate`).
        validate: Option<usize>,
    },
}

/// What each task asks of the cluster.
#[derive(Debug, Clone)]
pub struct Resources {
    /// CPUs per task (a search's trials run on this many threads).
    pub cpus: usize,
    /// Wall-time limit per task (Slurm's `--time`, e.g. `02:00:00`).
    pub time: String,
    /// Memory per task (Slurm's `--mem`, e.g. `4G`).
    pub mem: String,
    /// Partition (Slurm's `--partition`; default: the cluster's).
    pub partition: Option<String>,
    /// Account to charge (Slurm's `--account`).
    pub account: Option<String>,
    /// The xtask binary the tasks run (default: this one; it must be on a file system the
    /// nodes share).
    pub binary: Option<PathBuf>,
    /// Submit the array and the merge job (`sbatch`), not only write the scripts.
    pub submit: bool,
}

/// The most array tasks (Slurm's default `MaxArraySize` is 1001).
const MAX_TASKS: usize = 1000;

/// An absolute path, for scripts that run from anywhere.
fn absolute(path: &Path) -> anyhow::Result<PathBuf> {
    std::path::absolute(path).with_context(|| format!("resolving {}", path.display()))
}

/// A word for a shell script, single-quoted.
fn quote(word: &str) -> String {
    format!("'{}'", word.replace('\'', "'\\''"))
}

fn quote_path(path: &Path) -> String {
    quote(&path.display().to_string())
}

/// The two scripts of a job: the array's and the merge's command lines.
struct Job {
    name: String,
    tasks: usize,
    /// The array task's command; `$SLURM_ARRAY_TASK_ID` is its index.
    task: String,
    /// The merge job's command.
    merge: String,
    /// Where the scripts and logs go.
    dir: PathBuf,
}

/// Writes the scripts (and submits them if asked).
pub fn run(args: &Request) -> anyhow::Result<()> {
    let r = &args.resources;
    let binary = match &r.binary {
        Some(b) => absolute(b)?,
        None => std::env::current_exe().context("finding this binary")?,
    };
    let bin = quote_path(&binary);
    let job = match &args.what {
        What::Experiment {
            name,
            config,
            shards,
            out,
        } => {
            let config = config
                .clone()
                .unwrap_or_else(|| format!("configs/{name}.toml").into());
            std::fs::metadata(&config).with_context(|| format!("--config {}", config.display()))?;
            let out = absolute(
                &out.clone()
                    .unwrap_or_else(|| crate::runner::default_out(&config)),
            )?;
            let dir = slurm_dir(&out);
            let shard_dir = |i: &str| dir.join(format!("shard-{i}-of-{shards}"));
            let folders: Vec<String> = (0..*shards)
                .map(|i| quote_path(&shard_dir(&i.to_string())))
                .collect();
            Job {
                name: format!("{name}-shards"),
                tasks: *shards,
                task: format!(
                    "{bin} experiment {} --config {} --shard \"$SLURM_ARRAY_TASK_ID/{shards}\" \
                     --out {}\"$SLURM_ARRAY_TASK_ID\"{}",
                    quote(name),
                    quote_path(&absolute(&config)?),
                    quote_path(&dir.join("shard-")),
                    quote(&format!("-of-{shards}"))
                ),
                merge: format!(
                    "{bin} merge --out {} {}",
                    quote_path(&out),
                    folders.join(" ")
                ),
                dir,
            }
        }
        What::Tune {
            study,
            config,
            workers,
            out,
            validate,
        } => {
            std::fs::metadata(config).with_context(|| format!("--config {}", config.display()))?;
            let out = absolute(
                &out.clone()
                    .unwrap_or_else(|| crate::runner::default_out(config)),
            )?;
            let common = format!(
                "{bin} tune {} --config {} --out {}",
                quote(study),
                quote_path(&absolute(config)?),
                quote_path(&out)
            );
            Job {
                name: format!("{study}-tune"),
                tasks: *workers,
                task: format!(
                    "{common} --threads {} --shard \"$SLURM_ARRAY_TASK_ID/{workers}\"",
                    r.cpus
                ),
                merge: match validate {
                    Some(k) => format!("{common} --threads {} --report --validate {k}", r.cpus),
                    None => format!("{common} --report"),
                },
                dir: slurm_dir(&out),
            }
        }
    };
    if !(1..=MAX_TASKS).contains(&job.tasks) {
        bail!("{} array tasks: must be in 1..={MAX_TASKS}", job.tasks);
    }
    if r.cpus == 0 {
        bail!("--cpus 0: a task needs at least one CPU");
    }
    std::fs::create_dir_all(job.dir.join("logs"))
        .with_context(|| format!("creating {}", job.dir.display()))?;
    let array = job.dir.join("array.sbatch");
    let merge = job.dir.join("merge.sbatch");
    let cwd = std::env::current_dir().context("the current folder")?;
    let logs = job.dir.join("logs");
    let head = |name: &str, extra: &str| -> String {
        let mut s = format!(
            "#!/bin/bash\n# Written by `cargo xtask slurm`. For your cluster, edit --time, and set\n\
             # --partition and --account (drop one '#' to turn a line on).\n\
             #SBATCH --job-name={name}\n#SBATCH --chdir={}\n#SBATCH --cpus-per-task={}\n\
             #SBATCH --mem={}\n#SBATCH --time={}\n{extra}",
            cwd.display(),
            r.cpus,
            r.mem,
            r.time
        );
        s.push_str(&match &r.partition {
            Some(p) => format!("#SBATCH --partition={p}\n"),
            None => "##SBATCH --partition=PARTITION\n".to_owned(),
        });
        s.push_str(&match &r.account {
            Some(a) => format!("#SBATCH --account={a}\n"),
            None => "##SBATCH --account=ACCOUNT\n".to_owned(),
        });
        s.push_str("set -euo pipefail\n");
        s
    };
    let array_text = head(
        &job.name,
        &format!(
            "#SBATCH --array=0-{}\n#SBATCH --output={}/task-%a.log\n",
            job.tasks - 1,
            logs.display()
        ),
    ) + &format!("exec {}\n", job.task);
    let merge_text = head(
        &format!("{}-merge", job.name),
        &format!("#SBATCH --output={}/merge.log\n", logs.display()),
    ) + &format!("exec {}\n", job.merge);
    crate::runner::write_report(&array, &array_text)?;
    crate::runner::write_report(&merge, &merge_text)?;
    println!(
        "wrote {} ({} tasks) and {}",
        array.display(),
        job.tasks,
        merge.display()
    );
    if r.submit {
        let id = sbatch(&[array.as_os_str()])?;
        let dependency = format!("--dependency=afterok:{id}");
        let merge_id = sbatch(&[dependency.as_ref(), merge.as_os_str()])?;
        println!("submitted the array as job {id} and the merge as job {merge_id} (after it)");
    } else {
        println!(
            "submit with: id=$(sbatch --parsable {}) && sbatch --dependency=afterok:$id {}",
            array.display(),
            merge.display()
        );
    }
    Ok(())
}

/// `OUT.slurm`: the scripts, logs and (for a study) the shard folders, beside the result.
fn slurm_dir(out: &Path) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".slurm");
    out.with_file_name(name)
}

/// Runs `sbatch --parsable ARGS` and returns the job id.
fn sbatch(args: &[&std::ffi::OsStr]) -> anyhow::Result<String> {
    let output = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .output()
        .context("running sbatch (is Slurm installed and on PATH?)")?;
    if !output.status.success() {
        bail!(
            "sbatch {:?} failed ({}): {}",
            args,
            output.status,
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&output.stdout);
    // `--parsable` prints `ID` or `ID;CLUSTER`.
    let id = text.trim().split(';').next().unwrap_or_default().to_owned();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!("sbatch printed {text:?}, not a job id");
    }
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_array_runs_every_shard_and_the_merge_joins_them_all() {
        let dir = std::env::temp_dir().join(format!("xtask-slurm-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let config =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.ci/slurm/study-a-tiny.toml");
        let args = Request {
            what: What::Experiment {
                name: "study-a".into(),
                config: Some(config),
                shards: 3,
                out: Some(dir.join("my result")),
            },
            resources: Resources {
                cpus: 2,
                time: "00:10:00".into(),
                mem: "1G".into(),
                partition: Some("short".into()),
                account: None,
                binary: Some("/opt/x task".into()),
                submit: false,
            },
        };
        run(&args).unwrap();
        let array = std::fs::read_to_string(dir.join("my result.slurm/array.sbatch")).unwrap();
        let merge = std::fs::read_to_string(dir.join("my result.slurm/merge.sbatch")).unwrap();
        for line in [
            "#SBATCH --array=0-2",
            "#SBATCH --cpus-per-task=2",
            "#SBATCH --time=00:10:00",
            "#SBATCH --partition=short",
            "##SBATCH --account=ACCOUNT",
            "exec '/opt/x task' experiment 'study-a'",
            "--shard \"$SLURM_ARRAY_TASK_ID/3\"",
        ] {
            assert!(array.contains(line), "{line}\n{array}");
        }
        for i in 0..3 {
            assert!(merge.contains(&format!("shard-{i}-of-3'")), "{merge}");
        }
        assert!(!merge.contains("shard-3-of-3"));
        // Both scripts are valid shell.
        for script in ["array", "merge"] {
            let path = dir.join(format!("my result.slurm/{script}.sbatch"));
            let status = Command::new("bash").arg("-n").arg(&path).status().unwrap();
            assert!(status.success(), "{script}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn words_are_quoted_for_the_shell_and_the_folder_sits_beside_the_result() {
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), "'it'\\''s'");
        assert_eq!(
            slurm_dir(Path::new("/r/study-a")),
            PathBuf::from("/r/study-a.slurm")
        );
    }
}
