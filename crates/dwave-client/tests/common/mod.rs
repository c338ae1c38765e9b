#![allow(clippy::unwrap_used, dead_code)]
//! Shared set-up of the integration tests: a local server with one small Chimera solver.

use dwave_client::server::{LocalSapi, ServerConfig, SimulatedSolver};
use dwave_client::{ApiToken, Client, ClientConfig};

/// The token the test server accepts.
pub const TOKEN: &str = "TEST-TOKEN-do-not-log-7f3a";

/// A server with a chimera(2) and a pegasus(2) solver, requiring [`TOKEN`].
pub async fn server() -> LocalSapi {
    let mut config = ServerConfig::new(vec![
        SimulatedSolver::chimera("sim_chimera_2", 2).unwrap(),
        SimulatedSolver::pegasus("sim_pegasus_2", 2).unwrap(),
    ]);
    config.token = Some(TOKEN.into());
    LocalSapi::start(config).await.unwrap()
}

/// A client of `server` with short timeouts.
pub fn client(server: &LocalSapi) -> Client {
    let mut config = ClientConfig::with_endpoint(&server.endpoint(), ApiToken::new(TOKEN)).unwrap();
    config.request_timeout = std::time::Duration::from_secs(5);
    config.poll_wait = std::time::Duration::from_secs(1);
    Client::new(config).unwrap()
}

/// A client of the server at `base` (`http://127.0.0.1:PORT`) with short timeouts.
pub fn client_of(base: &str) -> Client {
    let mut config =
        ClientConfig::with_endpoint(&format!("{base}/sapi/v2/"), ApiToken::new(TOKEN)).unwrap();
    config.request_timeout = std::time::Duration::from_secs(5);
    config.poll_wait = std::time::Duration::from_secs(1);
    Client::new(config).unwrap()
}

/// One small Ising problem on sim_chimera_2's qubits 0 and 4 (one field, one coupler).
pub fn small_problem() -> dwave_client::codec::StructuredProblem {
    dwave_client::codec::StructuredProblem::new(
        dwave_client::codec::ProblemType::Ising,
        [(0, 0.5)],
        [(0, 4, -1.0)],
        0.0,
    )
    .unwrap()
}

/// The name libtest gives `function` of the module at `module` (pass `module_path!()`): its
/// path below the test crate, for a test that runs its own binary again with `--exact`.
pub fn libtest_name(module: &str, function: &str) -> String {
    match module.split_once("::") {
        Some((_crate, path)) => format!("{path}::{function}"),
        None => function.to_owned(),
    }
}
