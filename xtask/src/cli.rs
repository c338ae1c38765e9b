//! The command line's arguments: clap's side of each command, and what it asks the `studies`
//! library for.

use std::path::PathBuf;

use studies::runner::Shard;

/// Arguments of `experiment`.
#[derive(clap::Args)]
pub struct ExperimentArgs {
    /// The study's name (see `cargo xtask experiments`).
    pub name: String,
    /// Its config file (default `configs/NAME.toml`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output folder (default `results/` and the config file's name); an existing one is
    /// resumed, if it holds the runs of the same resolved config.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write into `--out` even if it holds files and no result of this tool (files of the
    /// result's names are overwritten; others are left alone).
    #[arg(long)]
    pub force: bool,
    /// Run only shard I of N of the study's jobs (`--shard 0/4`), into a folder of its own
    /// (default: the study's with `-shard-I-of-N`); `cargo xtask merge` joins the N folders.
    #[arg(long)]
    pub shard: Option<Shard>,
    /// Print the QPU access time the study would use (run 0 of every setting through the
    /// local SAPI server and its timing model, times `runs`) and stop: nothing is written or
    /// submitted.
    #[arg(long)]
    pub estimate: bool,
}

/// Arguments of `merge`.
#[derive(clap::Args)]
pub struct MergeArgs {
    /// The result folder to write (claimed as a study run claims its folder).
    #[arg(long)]
    pub out: PathBuf,
    /// Write into `--out` even if it holds files and no result of this tool.
    #[arg(long)]
    pub force: bool,
    /// Every shard folder of the run (`results/study-a-shard-*`).
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
}

/// Arguments of `tune`.
#[derive(clap::Args)]
pub struct TuneArgs {
    /// The study (`study-a`, `study-b`).
    pub study: String,
    /// The search config: a study config with a `[tune]` table.
    #[arg(long)]
    pub config: PathBuf,
    /// Trials in the search (default: `[tune] trials`).
    #[arg(long)]
    pub trials: Option<usize>,
    /// The search folder (default `results/` and the config file's name); workers given the
    /// same folder run one search.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads of each trial's runs (default: the study config's `threads`).
    #[arg(long)]
    pub threads: Option<usize>,
    /// This worker is task I of N of one search (a Slurm array): trials are handed out by the
    /// journal, so the shard only names the worker.
    #[arg(long)]
    pub shard: Option<Shard>,
    /// Write the report from the journal and stop (the merge step of a sharded search).
    #[arg(long)]
    pub report: bool,
    /// Write into `--out` even if it holds files and no result of this tool.
    #[arg(long)]
    pub force: bool,
    /// After the search, score its top K trials and the defaults again on held-out seeds;
    /// `best.toml` is then the best there.
    #[arg(long, value_name = "K")]
    pub validate: Option<usize>,
    /// Runs per validated trial (default: `[tune] runs`).
    #[arg(long)]
    pub validation_runs: Option<usize>,
    /// The study seed of the validation (default: the base config's seed + 1).
    #[arg(long)]
    pub validation_seed: Option<u64>,
}

/// Arguments of `slurm`.
#[derive(clap::Args)]
pub struct SlurmArgs {
    #[command(subcommand)]
    pub what: What,
    #[command(flatten)]
    pub resources: Resources,
}

/// What the array runs.
#[derive(clap::Subcommand)]
pub enum What {
    /// A study, split into `--shards` shards.
    Experiment {
        /// The study's name.
        name: String,
        /// Its config file (default `configs/NAME.toml`).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Array tasks (shards).
        #[arg(long)]
        shards: usize,
        /// The merged result folder (default `results/` and the config file's name).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// A search, run by `--workers` workers on one journal.
    Tune {
        /// The study searched.
        study: String,
        /// The search config.
        #[arg(long)]
        config: PathBuf,
        /// Array tasks (workers).
        #[arg(long)]
        workers: usize,
        /// The search folder (default `results/` and the config file's name).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The merge job also validates the top K trials on held-out seeds (`tune --validate`).
        #[arg(long, value_name = "K")]
        validate: Option<usize>,
    },
}

/// What each task asks of the cluster.
#[derive(clap::Args)]
pub struct Resources {
    /// CPUs per task (a search's trials run on this many threads).
    #[arg(long, global = true, default_value_t = 1)]
    pub cpus: usize,
    /// Wall-time limit per task (Slurm's `--time`, e.g. `02:00:00`).
    #[arg(long, global = true, default_value = "01:00:00")]
    pub time: String,
    /// Memory per task (Slurm's `--mem`, e.g. `4G`).
    #[arg(long, global = true, default_value = "2G")]
    pub mem: String,
    /// Partition (Slurm's `--partition`; default: the cluster's).
    #[arg(long, global = true)]
    pub partition: Option<String>,
    /// Account to charge (Slurm's `--account`).
    #[arg(long, global = true)]
    pub account: Option<String>,
    /// The xtask binary the tasks run (default: this one; it must be on a file system the
    /// nodes share).
    #[arg(long, global = true)]
    pub binary: Option<PathBuf>,
    /// Submit the array and the merge job (`sbatch`), not only write the scripts.
    #[arg(long, global = true)]
    pub submit: bool,
}

/// Arguments of `critic-terms`.
#[derive(clap::Args)]
pub struct CriticTermsArgs {
    /// A Study B config whose `[hybrid]` critic and sampler are probed.
    #[arg(long)]
    pub config: PathBuf,
    /// Free-energy inverse temperatures to evaluate the same samples at (default: the
    /// config's point only).
    #[arg(long, value_delimiter = ',')]
    pub betas: Vec<f64>,
    /// Initial states of the line (each with a random action).
    #[arg(long, default_value_t = 16)]
    pub states: usize,
    /// Sampler calls per state.
    #[arg(long, default_value_t = 8)]
    pub calls: usize,
    /// Train the hybrid agent for this many interactions first (as the study does; 0: the
    /// critic's initial weights).
    #[arg(long, default_value_t = 0)]
    pub train: usize,
    /// Seed of the critic, the states, the actions and the sampler calls.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl From<ExperimentArgs> for studies::experiment::Request {
    fn from(a: ExperimentArgs) -> Self {
        studies::experiment::Request {
            name: a.name,
            config: a.config,
            out: a.out,
            force: a.force,
            shard: a.shard,
            estimate: a.estimate,
            progress: Some(crate::progress::bar),
        }
    }
}

impl From<TuneArgs> for studies::tune::Request {
    fn from(a: TuneArgs) -> Self {
        studies::tune::Request {
            study: a.study,
            config: a.config,
            trials: a.trials,
            out: a.out,
            threads: a.threads,
            shard: a.shard,
            report: a.report,
            force: a.force,
            validate: a.validate,
            validation_runs: a.validation_runs,
            validation_seed: a.validation_seed,
        }
    }
}

impl From<SlurmArgs> for studies::slurm::Request {
    fn from(a: SlurmArgs) -> Self {
        let what = match a.what {
            What::Experiment {
                name,
                config,
                shards,
                out,
            } => studies::slurm::What::Experiment {
                name,
                config,
                shards,
                out,
            },
            What::Tune {
                study,
                config,
                workers,
                out,
                validate,
            } => studies::slurm::What::Tune {
                study,
                config,
                workers,
                out,
                validate,
            },
        };
        let r = a.resources;
        studies::slurm::Request {
            what,
            resources: studies::slurm::Resources {
                cpus: r.cpus,
                time: r.time,
                mem: r.mem,
                partition: r.partition,
                account: r.account,
                binary: r.binary,
                submit: r.submit,
            },
        }
    }
}

impl From<CriticTermsArgs> for studies::study_b::critic_terms::Request {
    fn from(a: CriticTermsArgs) -> Self {
        studies::study_b::critic_terms::Request {
            config: a.config,
            betas: a.betas,
            states: a.states,
            calls: a.calls,
            train: a.train,
            seed: a.seed,
        }
    }
}
