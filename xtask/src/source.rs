//! Where the FERL agents' samples come from: the built-in annealer, the same annealer behind
//! a local SAPI server (the hardware code path, offline), or a D-Wave QPU.

use dwave_client::server::{BackgroundSapi, ServerConfig, SimulatedSolver};
use dwave_client::{
    AnswerMode, ApiToken, Client, ClientConfig, ConfigOptions, DWaveSampler, DWaveSamplerConfig,
};
use ising_model::Sampler;
use serde::{Deserialize, Serialize};
use sqa::{AnnealParameters, Annealer};

/// The `sampler` line of a study config.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SamplerChoice {
    /// The `[annealer]`, called directly.
    #[default]
    Sqa,
    /// The `[annealer]` behind a local SAPI server on 127.0.0.1, through `DWaveSampler`: the
    /// hardware code path without an account; the same seeds give the same numbers as `sqa`.
    LocalSapi,
    /// A D-Wave solver through SAPI; token, endpoint and solver from `DWAVE_API_*` or
    /// `dwave.conf` (the `[dwave]` section may name the solver).
    Dwave,
}

/// The name of the local server's solver.
const LOCAL_SOLVER: &str = "sim_chimera_16";

/// A running sample source for one study.
pub enum SampleSource {
    /// Direct annealer.
    Sqa(AnnealParameters),
    /// A SAPI endpoint (local or remote) and the sampler settings.
    Sapi {
        /// The client configuration.
        client: Box<ClientConfig>,
        /// `DWaveSampler` settings.
        sampler: DWaveSamplerConfig,
        /// The local server, kept alive for the study.
        _server: Option<BackgroundSapi>,
    },
}

impl SampleSource {
    /// Starts what the choice needs (the local server, or the client configuration).
    pub fn start(
        choice: SamplerChoice,
        annealer: &AnnealParameters,
        dwave: Option<&DWaveSamplerConfig>,
    ) -> anyhow::Result<Self> {
        let defaults = |solver: Option<String>, auto_scale: bool| DWaveSamplerConfig {
            solver,
            num_reads: annealer.num_reads,
            replicas: annealer.replicas,
            answer_mode: AnswerMode::Raw,
            annealing_time: None,
            auto_scale,
            chain_strength: None,
            embedding_seed: 0,
            deadline_s: None,
        };
        Ok(match choice {
            SamplerChoice::Sqa => SampleSource::Sqa(AnnealParameters {
                threads: 1,
                ..annealer.clone()
            }),
            SamplerChoice::LocalSapi => {
                // Ranges wide enough that nothing is rescaled: the server anneals exactly the
                // problem the agent asked for, as the direct annealer would.
                let mut solver =
                    SimulatedSolver::chimera(LOCAL_SOLVER, 16)?.with_annealer(AnnealParameters {
                        threads: 1,
                        ..annealer.clone()
                    });
                solver.h_max = 1e9;
                solver.j_max = 1e9;
                let mut config = ServerConfig::new(vec![solver]);
                config.inline_answers = true;
                // One worker per study thread: the local "QPU" must not serialise the study.
                config.workers = std::thread::available_parallelism().map_or(1, usize::from);
                let server = BackgroundSapi::start(config)?;
                let client =
                    ClientConfig::with_endpoint(server.endpoint(), ApiToken::new("local"))?;
                SampleSource::Sapi {
                    client: Box::new(client),
                    sampler: dwave
                        .cloned()
                        .unwrap_or_else(|| defaults(Some(LOCAL_SOLVER.into()), false)),
                    _server: Some(server),
                }
            }
            SamplerChoice::Dwave => SampleSource::Sapi {
                client: Box::new(ClientConfig::load(ConfigOptions::default())?),
                sampler: dwave.cloned().unwrap_or_else(|| defaults(None, true)),
                _server: None,
            },
        })
    }

    /// A sampler for one run.
    pub fn sampler(&self) -> anyhow::Result<Box<dyn Sampler>> {
        Ok(match self {
            SampleSource::Sqa(params) => Box::new(Annealer::new(params.clone())?),
            SampleSource::Sapi {
                client, sampler, ..
            } => Box::new(DWaveSampler::connect(
                Client::new(client.as_ref().clone())?,
                sampler.clone(),
            )?),
        })
    }
}
