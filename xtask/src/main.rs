//! Project automation: `cargo xtask <command>`.
//!
//! One module per command as the workspace grows (`experiment`, `bench_peers`, `sapi_serve`);
//! for now it lists the studies that `cargo xtask experiment NAME` will run.

use std::process::ExitCode;

/// The studies of the paper, by the name `cargo xtask experiment NAME` takes.
const EXPERIMENTS: &[(&str, &str)] = &[
    (
        "study-a",
        "FERL Q-learning vs DQN on TT24-T4 target steering (paper Figs. 6-7)",
    ),
    (
        "study-b",
        "hybrid actor-critic vs DDPG on the AWAKE electron line",
    ),
];

fn usage() -> String {
    let mut text = String::from(
        "usage: cargo xtask <command>\n\ncommands:\n  experiments          list the studies\n  experiment NAME      run a study (not implemented yet)\n\nstudies:\n",
    );
    for (name, what) in EXPERIMENTS {
        text.push_str(&format!("  {name:<20} {what}\n"));
    }
    text
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        None | Some("experiments" | "help" | "--help" | "-h") => {
            print!("{}", usage());
            ExitCode::SUCCESS
        }
        Some("experiment") => {
            let name = args.get(1).map_or("", String::as_str);
            if EXPERIMENTS.iter().any(|(n, _)| *n == name) {
                eprintln!("experiment {name}: not implemented yet (see the open issues)");
            } else {
                eprintln!("unknown experiment {name:?}\n\n{}", usage());
            }
            ExitCode::FAILURE
        }
        Some(other) => {
            eprintln!("unknown command {other:?}\n\n{}", usage());
            ExitCode::FAILURE
        }
    }
}
