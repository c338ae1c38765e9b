//! `cargo xtask sapi-serve`: the local SAPI-compatible server on 127.0.0.1, annealing with
//! `sqa`, for the official Python client, `DWaveSampler` studies and manual checks.

use std::io::Write;

use anyhow::Context as _;
use dwave_client::server::{BackgroundSapi, ServerConfig, SimulatedSolver};

/// Arguments of `sapi-serve`.
#[derive(clap::Args)]
pub struct Args {
    /// Port on 127.0.0.1 (0: any free port).
    #[arg(long, default_value_t = 0)]
    port: u16,
    /// Token the server requires in `X-Auth-Token` (default: any).
    #[arg(long)]
    token: Option<String>,
    /// A Chimera solver `chimera(M, M, 4)` named `sim_chimera_M` (repeatable).
    #[arg(long = "chimera", value_name = "M")]
    chimera: Vec<usize>,
    /// A Pegasus solver `pegasus(M)` named `sim_pegasus_M` (repeatable).
    #[arg(long = "pegasus", value_name = "M")]
    pegasus: Vec<usize>,
    /// A Zephyr solver `zephyr(M, 4)` named `sim_zephyr_M` (repeatable; Advantage2 is M = 12).
    #[arg(long = "zephyr", value_name = "M")]
    zephyr: Vec<usize>,
    /// Qubits reported broken on every solver (comma-separated).
    #[arg(long, value_delimiter = ',')]
    broken_qubits: Vec<usize>,
    /// Write the endpoint to this file once the server listens.
    #[arg(long)]
    endpoint_file: Option<std::path::PathBuf>,
    /// Arm a fault (repeatable): `route=ROUTE,kind=KIND,count=N` and the kind's fields, e.g.
    /// `route=submit,kind=server-error,status=503,retry_after_s=2,count=3`. Routes: submit,
    /// poll, answer, list, solvers, cancel; kinds: rate-limited (retry_after_s),
    /// server-error (status, retry_after_s), client-error (status), truncated-body,
    /// malformed-body, drop-after-accept, fail-problem (message), slow-anneal (delay_s),
    /// never-complete. At run time: `POST /control/faults` with the JSON form, `GET` lists
    /// them with their counts left, `DELETE` clears; `GET /control/requests` is the request log.
    #[arg(long = "fault", value_name = "FAULT", value_parser = parse_fault)]
    faults: Vec<dwave_client::server::ArmedFault>,
}

fn parse_fault(text: &str) -> Result<dwave_client::server::ArmedFault, String> {
    dwave_client::server::ArmedFault::parse(text)
}

/// Serves until the process is stopped.
pub fn run(args: &Args) -> anyhow::Result<()> {
    let none_asked = args.chimera.is_empty() && args.pegasus.is_empty() && args.zephyr.is_empty();
    let (chimera, pegasus) = if none_asked {
        (vec![16], vec![16])
    } else {
        (args.chimera.clone(), args.pegasus.clone())
    };
    let mut solvers = Vec::new();
    for m in chimera {
        solvers.push(SimulatedSolver::chimera(&format!("sim_chimera_{m}"), m)?);
    }
    for m in pegasus {
        solvers.push(SimulatedSolver::pegasus(&format!("sim_pegasus_{m}"), m)?);
    }
    for &m in &args.zephyr {
        solvers.push(SimulatedSolver::zephyr(&format!("sim_zephyr_{m}"), m)?);
    }
    let solvers = solvers
        .into_iter()
        .map(|s| {
            let working = s.topology.graph();
            let broken: Vec<usize> = args
                .broken_qubits
                .iter()
                .copied()
                .filter(|&q| working.contains_node(q))
                .collect();
            s.with_defects(broken, Vec::new())
        })
        .collect();
    let mut config = ServerConfig::new(solvers);
    config.port = args.port;
    config.token = args.token.clone();
    let server = BackgroundSapi::start(config)?;
    for fault in &args.faults {
        server.arm(fault.clone());
    }
    println!("SAPI endpoint: {}", server.endpoint());
    std::io::stdout().flush()?;
    if let Some(path) = &args.endpoint_file {
        std::fs::write(path, server.endpoint())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    server.wait();
    Ok(())
}
