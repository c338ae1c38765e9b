//! A SAPI-compatible server on loopback whose "QPUs" anneal with `sqa`.
//!
//! It serves the routes the official client uses (spec §3), in the same media types and the
//! same `qp` encoding, accepts zlib-compressed submissions, keeps each problem's life
//! (PENDING -> IN_PROGRESS -> COMPLETED / FAILED / CANCELLED) behind a job queue, long-polls,
//! cancels, lists problems by label, and injects faults on demand ([`ArmedFault`]). It also
//! answers the Metadata API's region list (`/metadata/v1/regions/`) with itself for every region.
//! A request costs it a small multiple of its size: a submission, cancellation or status query
//! holds at most 1000 items (413, or 400 for a query, beyond), a body whose parsed JSON would
//! take more than 8 times its size (plus 4 MiB) is refused with 413, and an error message
//! repeats at most 64 characters of what it names.
//!
//! ```
//! # #[tokio::main(flavor = "current_thread")] async fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use dwave_client::server::{LocalSapi, ServerConfig, SimulatedSolver};
//! let server = LocalSapi::start(ServerConfig::new(vec![SimulatedSolver::chimera("sim_chimera", 2)?])).await?;
//! assert!(server.endpoint().starts_with("http://127.0.0.1:"));
//! server.shutdown().await;
//! # Ok(()) }
//! ```

mod anneal;
mod batch;
mod faults;
mod routes;
mod state;

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

use ising_model::topology::{Chimera, HardwareGraph, Pegasus, Topology, Zephyr};
use serde_json::json;
use sqa::AnnealParameters;
use thiserror::Error;
use tokio::sync::{mpsc, oneshot};

use crate::solver::{SolverDescription, SolverIdentity, SolverVersion};

pub use faults::{ArmedFault, Fault, Route};
pub use state::{Lifecycle, LoggedRequest};

/// What can go wrong starting a server.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ServerError {
    /// Binding or serving failed.
    #[error("local SAPI server: {0}")]
    Io(#[from] std::io::Error),
    /// A solver's graph or annealer is invalid.
    #[error("local SAPI server: solver {solver}: {detail}")]
    Solver {
        /// The solver's name.
        solver: String,
        /// What is wrong.
        detail: String,
    },
}

/// One simulated QPU: a Chimera or Pegasus graph (optionally with broken qubits and couplers)
/// and the annealer that samples it.
#[derive(Debug, Clone)]
pub struct SimulatedSolver {
    /// Its name.
    pub name: String,
    /// The ideal graph.
    pub topology: Topology,
    /// Qubits reported missing.
    pub broken_qubits: Vec<usize>,
    /// Couplers reported missing.
    pub broken_couplers: Vec<(usize, usize)>,
    /// The annealer; `num_reads` is set per problem, `replicas` maps QPU reads to replica
    /// slices (see the module `anneal`).
    pub anneal: AnnealParameters,
    /// `h_range` (symmetric bound).
    pub h_max: f64,
    /// `j_range` (symmetric bound); `extended_j_range` is `[-2 j_max, j_max]`.
    pub j_max: f64,
    /// The published timing model (`problem_timing_data`), which also fills answers' `timing`.
    pub timing: crate::timing::ProblemTimingData,
}

impl SimulatedSolver {
    /// A defect-free chimera(m, m, 4) solver with the paper's simulated annealing.
    pub fn chimera(name: &str, m: usize) -> Result<Self, ServerError> {
        let chimera = Chimera::new(m, m, 4).map_err(|e| solver_error(name, e))?;
        Ok(Self::with_topology(name, Topology::Chimera(chimera)))
    }

    /// A defect-free pegasus(m) solver with the paper's simulated annealing.
    pub fn pegasus(name: &str, m: usize) -> Result<Self, ServerError> {
        let pegasus = Pegasus::new(m).map_err(|e| solver_error(name, e))?;
        Ok(Self::with_topology(name, Topology::Pegasus(pegasus)))
    }

    /// A defect-free zephyr(m, 4) solver (Advantage2's tile) with the paper's simulated
    /// annealing.
    pub fn zephyr(name: &str, m: usize) -> Result<Self, ServerError> {
        let zephyr = Zephyr::new(m, 4).map_err(|e| solver_error(name, e))?;
        Ok(Self::with_topology(name, Topology::Zephyr(zephyr)))
    }

    fn with_topology(name: &str, topology: Topology) -> Self {
        SimulatedSolver {
            name: name.into(),
            topology,
            broken_qubits: Vec::new(),
            broken_couplers: Vec::new(),
            anneal: AnnealParameters::paper_ferl_simulated_annealing(),
            h_max: 4.0,
            j_max: 1.0,
            timing: crate::timing::ProblemTimingData::advantage_4_1(),
        }
    }

    /// With these qubits and couplers missing.
    pub fn with_defects(mut self, qubits: Vec<usize>, couplers: Vec<(usize, usize)>) -> Self {
        self.broken_qubits = qubits;
        self.broken_couplers = couplers;
        self
    }

    /// With this annealer.
    pub fn with_annealer(mut self, anneal: AnnealParameters) -> Self {
        self.anneal = anneal;
        self
    }

    fn working_graph(&self) -> Result<HardwareGraph, ServerError> {
        self.topology
            .graph()
            .without(&self.broken_qubits, &self.broken_couplers)
            .map_err(|e| solver_error(&self.name, e))
    }

    fn num_qubits(&self) -> usize {
        match &self.topology {
            Topology::Chimera(c) => c.num_qubits(),
            Topology::Pegasus(p) => p.index_range(),
            Topology::Zephyr(z) => z.num_qubits(),
        }
    }

    /// The description SAPI would serve for this solver.
    pub fn description(&self) -> Result<SolverDescription, ServerError> {
        let graph = self.working_graph()?;
        let (kind, shape) = match &self.topology {
            Topology::Chimera(c) => ("chimera", vec![c.rows(), c.columns(), c.shore_size()]),
            Topology::Pegasus(p) => ("pegasus", vec![p.size()]),
            Topology::Zephyr(z) => ("zephyr", vec![z.size(), z.tile()]),
        };
        let graph_id = format!(
            "{:010x}",
            graph
                .edges()
                .iter()
                .fold(0xcbf2_9ce4_8422_2325u64, |h, &(a, b)| {
                    (h ^ (a as u64 * 100_003 + b as u64)).wrapping_mul(0x100_0000_01b3)
                })
                & 0xff_ffff_ffff
        );
        let parameter = |text: &str| json!(text);
        let value = json!({
            "identity": SolverIdentity {
                name: self.name.clone(),
                version: Some(SolverVersion { graph_id }),
            },
            "status": "ONLINE",
            "description": format!("simulated {kind} QPU annealed by sqa"),
            "avg_load": 0.0,
            "properties": {
                "category": "qpu",
                "chip_id": self.name,
                "topology": {"type": kind, "shape": shape},
                "num_qubits": self.num_qubits(),
                "qubits": graph.nodes(),
                "couplers": graph.edges(),
                "supported_problem_types": ["ising", "qubo"],
                "parameters": {
                    "num_reads": parameter("Number of states to read (answers to return)."),
                    "annealing_time": parameter("Annealing time in microseconds (reported only)."),
                    "answer_mode": parameter("raw or histogram."),
                    "auto_scale": parameter("Scale h and J into h_range and j_range."),
                    "label": parameter("Problem label."),
                    "programming_thermalization": parameter("Programming thermalization in microseconds (timing only)."),
                    "readout_thermalization": parameter("Readout thermalization in microseconds (timing only)."),
                    "reduce_intersample_correlation": parameter("Decorrelation delay between reads (timing only)."),
                    "x_seed": parameter("Seed of the simulated annealer (local server only)."),
                },
                "h_range": [-self.h_max, self.h_max],
                "j_range": [-self.j_max, self.j_max],
                "extended_j_range": [-2.0 * self.j_max, self.j_max],
                "num_reads_range": [1, 10_000],
                "annealing_time_range": [0.5, 2000.0],
                "default_annealing_time": 20.0,
                "default_programming_thermalization": 1000.0,
                "default_readout_thermalization": 0.0,
                "problem_run_duration_range": [0.0, 1_000_000.0],
                "problem_timing_data": self.timing,
                "tags": [],
            }
        });
        serde_json::from_value(value).map_err(|e| solver_error(&self.name, e))
    }
}

fn solver_error(name: &str, e: impl std::fmt::Display) -> ServerError {
    ServerError::Solver {
        solver: name.into(),
        detail: e.to_string(),
    }
}

/// A server's solvers, its accepted token and the seed of problems that bring none.
#[derive(Debug, Clone)]
pub struct ServerConfig {
    /// The solvers.
    pub solvers: Vec<SimulatedSolver>,
    /// The token required in `X-Auth-Token`; `None` accepts any.
    pub token: Option<String>,
    /// Seed of the annealer for problems without `x_seed` (the n-th such problem gets
    /// `seed + n`).
    pub seed: u64,
    /// Port on 127.0.0.1; 0 picks a free one.
    pub port: u16,
    /// Put the answer of a COMPLETED problem into poll answers too (SAPI may; it saves the
    /// client a `GET problems/{id}/`). Off by default, so that tests exercise that request.
    pub inline_answers: bool,
    /// Problems annealed side by side (1, the default, anneals one at a time like a QPU).
    pub workers: usize,
}

impl ServerConfig {
    /// These solvers, any token, seed 0, a free port.
    pub fn new(solvers: Vec<SimulatedSolver>) -> Self {
        ServerConfig {
            solvers,
            token: None,
            seed: 0,
            port: 0,
            inline_answers: false,
            workers: 1,
        }
    }
}

/// A served solver: what clients see, and what the server needs to anneal for it.
#[derive(Debug)]
pub(crate) struct Served {
    pub description: SolverDescription,
    pub solver: SimulatedSolver,
}

/// State shared by the handlers and the worker.
#[derive(Debug)]
pub(crate) struct Shared {
    pub addr: SocketAddr,
    pub inline_answers: bool,
    pub solvers: Vec<Served>,
    pub token: Option<String>,
    pub store: state::Store,
    pub faults: faults::FaultPlan,
    pub queue: mpsc::UnboundedSender<String>,
    pub next_id: AtomicU64,
    pub next_seed: AtomicU64,
    pub received: Mutex<HashMap<String, u32>>,
    /// Problem-submission POSTs whose body parsed (each may carry several problems).
    pub submissions: AtomicU64,
    /// Every request answered, oldest first (at most `state::LOG_CAPACITY`).
    pub log: Mutex<std::collections::VecDeque<state::LoggedRequest>>,
}

impl Shared {
    fn requests(&self) -> Vec<state::LoggedRequest> {
        self.log
            .lock()
            .map(|l| l.iter().cloned().collect())
            .unwrap_or_default()
    }

    fn received(&self) -> HashMap<String, u32> {
        self.received.lock().map(|r| r.clone()).unwrap_or_default()
    }

    fn problems_received(&self) -> u32 {
        self.received().values().sum()
    }
}

/// A running local SAPI server.
#[derive(Debug)]
pub struct LocalSapi {
    addr: SocketAddr,
    shared: Arc<Shared>,
    stop: Option<oneshot::Sender<()>>,
    served: tokio::task::JoinHandle<()>,
}

impl LocalSapi {
    /// Binds 127.0.0.1 and serves until [`Self::shutdown`] (or drop). Needs a tokio runtime.
    pub async fn start(config: ServerConfig) -> Result<Self, ServerError> {
        let mut solvers = Vec::with_capacity(config.solvers.len());
        for solver in config.solvers {
            sqa::Annealer::new(solver.anneal.clone()).map_err(|e| solver_error(&solver.name, e))?;
            solvers.push(Served {
                description: solver.description()?,
                solver,
            });
        }
        let listener = tokio::net::TcpListener::bind(("127.0.0.1", config.port)).await?;
        let addr = listener.local_addr()?;
        let workers = config.workers.max(1);
        let (queue, jobs) = mpsc::unbounded_channel();
        let shared = Arc::new(Shared {
            addr,
            inline_answers: config.inline_answers,
            solvers,
            token: config.token,
            store: state::Store::default(),
            faults: faults::FaultPlan::default(),
            queue,
            next_id: AtomicU64::new(1),
            next_seed: AtomicU64::new(config.seed),
            received: Mutex::new(HashMap::new()),
            submissions: AtomicU64::new(0),
            log: Mutex::new(std::collections::VecDeque::new()),
        });
        let jobs = Arc::new(tokio::sync::Mutex::new(jobs));
        for _ in 0..workers {
            tokio::spawn(routes::work(Arc::clone(&shared), Arc::clone(&jobs)));
        }
        let (stop, stopped) = oneshot::channel::<()>();
        let app = routes::router(Arc::clone(&shared));
        let served = tokio::spawn(async move {
            // Small request-response exchanges: no Nagle delay on the server's side either.
            let listener = axum::serve::ListenerExt::tap_io(listener, |tcp| {
                let _ = tcp.set_nodelay(true);
            });
            let serve = axum::serve(listener, app).with_graceful_shutdown(async {
                let _ = stopped.await;
            });
            if let Err(e) = serve.await {
                tracing::error!(error = %e, "local SAPI server stopped");
            }
        });
        tracing::info!(%addr, "local SAPI server listening");
        Ok(LocalSapi {
            addr,
            shared,
            stop: Some(stop),
            served,
        })
    }

    /// The SAPI endpoint, `http://127.0.0.1:PORT/sapi/v2/`.
    pub fn endpoint(&self) -> String {
        format!("http://{}/sapi/v2/", self.addr)
    }

    /// The bound address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Arms a fault.
    pub fn arm(&self, fault: ArmedFault) {
        self.shared.faults.arm(fault);
    }

    /// Every request answered so far, oldest first (what `GET /control/requests` serves).
    pub fn requests(&self) -> Vec<LoggedRequest> {
        self.shared.requests()
    }

    /// How many problems were accepted, by label (problems without a label under `""`).
    pub fn received(&self) -> HashMap<String, u32> {
        self.shared.received()
    }

    /// The total number of problems accepted.
    pub fn problems_received(&self) -> u32 {
        self.shared.problems_received()
    }

    /// The problem-submission POSTs received (a batch of problems is one).
    pub fn submissions(&self) -> u64 {
        self.shared.submissions.load(Ordering::Relaxed)
    }

    /// A problem's state.
    pub fn lifecycle(&self, id: &str) -> Option<Lifecycle> {
        self.shared.store.get(id).map(|r| r.lifecycle)
    }

    /// Stops serving and waits for the server task.
    pub async fn shutdown(mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        let _ = (&mut self.served).await;
    }
}

impl Drop for LocalSapi {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
    }
}

/// A [`LocalSapi`] on its own runtime thread, for callers without a runtime (blocking tests,
/// `cargo xtask sapi-serve`). Stops when dropped.
#[derive(Debug)]
pub struct BackgroundSapi {
    endpoint: String,
    shared: Arc<Shared>,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl BackgroundSapi {
    /// Starts the server on a new thread with a one-thread runtime.
    pub fn start(config: ServerConfig) -> Result<Self, ServerError> {
        let (ready, started) = std::sync::mpsc::channel();
        let (stop, stopped) = oneshot::channel::<()>();
        let thread = std::thread::spawn(move || {
            let runtime = match tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()
            {
                Ok(runtime) => runtime,
                Err(e) => {
                    let _ = ready.send(Err(ServerError::Io(e)));
                    return;
                }
            };
            runtime.block_on(async move {
                match LocalSapi::start(config).await {
                    Ok(server) => {
                        let _ = ready.send(Ok((server.endpoint(), Arc::clone(&server.shared))));
                        let _ = stopped.await;
                        server.shutdown().await;
                    }
                    Err(e) => {
                        let _ = ready.send(Err(e));
                    }
                }
            });
        });
        let (endpoint, shared) = started.recv().map_err(|_| {
            ServerError::Io(std::io::Error::other(
                "server thread ended before it started",
            ))
        })??;
        Ok(BackgroundSapi {
            endpoint,
            shared,
            stop: Some(stop),
            thread: Some(thread),
        })
    }

    /// The SAPI endpoint.
    pub fn endpoint(&self) -> &str {
        &self.endpoint
    }

    /// Arms a fault.
    pub fn arm(&self, fault: ArmedFault) {
        self.shared.faults.arm(fault);
    }

    /// The total number of problems accepted.
    pub fn problems_received(&self) -> u32 {
        self.shared.problems_received()
    }

    /// The problem-submission POSTs received (a batch of problems is one).
    pub fn submissions(&self) -> u64 {
        self.shared.submissions.load(Ordering::Relaxed)
    }

    /// Serves until the process is stopped.
    pub fn wait(mut self) {
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for BackgroundSapi {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

pub(crate) fn next(counter: &AtomicU64) -> u64 {
    counter.fetch_add(1, Ordering::Relaxed)
}
