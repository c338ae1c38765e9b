//! Where the FERL agents' samples come from: the built-in annealer, the same annealer behind
//! a local SAPI server (the hardware code path, offline), or a D-Wave QPU.

use dwave_client::server::{BackgroundSapi, ServerConfig, SimulatedSolver};
use dwave_client::{
    AnswerMode, ApiToken, Client, ClientConfig, ConfigOptions, DWaveSampler, DWaveSamplerConfig,
};
use ising_model::Sampler;
use serde::{Deserialize, Serialize};
use sqa::{AnnealParameters, Annealer};

/// Builds both actor-critic agents of a study's settings for `dims` (state, action) and checks
/// the hybrid critic's free-energy point against `sampler` (the built-in annealer reports its
/// final point, a QPU does not), naming each section under `prefix` (`""`, `"pendulum."`) in
/// errors: a config never holds a value its agents would refuse, whichever of them runs.
pub fn check_actor_critics(
    prefix: &str,
    dims: (usize, usize),
    ddpg: &qbm_rl::DdpgConfig,
    hybrid: &qbm_rl::HybridConfig,
    annealer: &AnnealParameters,
    sampler: SamplerChoice,
) -> anyhow::Result<()> {
    use anyhow::Context as _;
    let (dim_s, dim_a) = dims;
    let mut rng = qbm_rl::agent_rng(0, 0);
    qbm_rl::Ddpg::ddpg(ddpg.clone(), dim_s, dim_a, &mut rng)
        .with_context(|| format!("the [{prefix}ddpg] settings"))?;
    let annealer = Annealer::new(annealer.clone())
        .with_context(|| format!("the [{prefix}annealer] settings"))?;
    let agent = qbm_rl::HybridActorCritic::hybrid(hybrid.clone(), dim_s, dim_a, &mut rng)
        .with_context(|| format!("the [{prefix}hybrid] settings"))?;
    let (beta, gamma) = annealer.final_point();
    let reported =
        (sampler == SamplerChoice::Sqa).then_some(ising_model::FinalPoint { beta, gamma });
    agent
        .critic()
        .free_energy_point()
        .resolve(&format!("{sampler:?}"), reported)
        .with_context(|| format!("the [{prefix}hybrid.critic] settings"))?;
    Ok(())
}

/// `critic` with its free energy at the sampler's final point pinned to `annealer`'s final
/// point: on the QPU code path (`--estimate`'s stand-in, which anneals with `annealer`) the
/// sampler reports no point, and the numbers stay those of the built-in annealer. An annealer
/// that does not validate leaves `critic` as it is (the study's check names the error).
pub fn pinned_to_annealer(critic: &mut qbm_rl::QbmCriticConfig, annealer: &AnnealParameters) {
    if critic.free_energy_point != qbm_rl::PointSource::Sampler {
        return;
    }
    if let Ok(annealer) = Annealer::new(annealer.clone()) {
        let (beta, gamma) = annealer.final_point();
        critic.free_energy_point = qbm_rl::PointSource::Override;
        critic.free_energy_beta = Some(beta);
        critic.free_energy_gamma = Some(gamma);
    }
}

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

/// The graph of the local SAPI server's solver (`local_solver` in a study config):
/// `"chimera-M"` (chimera(M, M, 4), the default M = 16: D-Wave 2000Q), `"pegasus-M"`
/// (Advantage: M = 16) or `"zephyr-M"` (zephyr(M, 4); Advantage2: M = 12).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub enum LocalSolver {
    /// chimera(m, m, 4).
    Chimera(usize),
    /// pegasus(m).
    Pegasus(usize),
    /// zephyr(m, 4).
    Zephyr(usize),
}

impl Default for LocalSolver {
    fn default() -> Self {
        LocalSolver::Chimera(16)
    }
}

impl LocalSolver {
    /// Whether this is the default (then it is left out of resolved configs).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// The solver's name on the local server, e.g. `sim_pegasus_16`.
    pub fn name(&self) -> String {
        let (family, m) = self.parts();
        format!("sim_{family}_{m}")
    }

    fn parts(&self) -> (&'static str, usize) {
        match *self {
            LocalSolver::Chimera(m) => ("chimera", m),
            LocalSolver::Pegasus(m) => ("pegasus", m),
            LocalSolver::Zephyr(m) => ("zephyr", m),
        }
    }

    /// The simulated solver on this graph (its annealer set by the caller).
    fn solver(&self) -> Result<SimulatedSolver, dwave_client::server::ServerError> {
        let name = self.name();
        match *self {
            LocalSolver::Chimera(m) => SimulatedSolver::chimera(&name, m),
            LocalSolver::Pegasus(m) => SimulatedSolver::pegasus(&name, m),
            LocalSolver::Zephyr(m) => SimulatedSolver::zephyr(&name, m),
        }
    }
}

impl TryFrom<String> for LocalSolver {
    type Error = String;

    fn try_from(text: String) -> Result<Self, String> {
        let refuse = || {
            format!(
                "local_solver = {text:?}: must be \"chimera-M\", \"pegasus-M\" or \"zephyr-M\" \
                 with a lattice size M (e.g. \"pegasus-16\", Advantage's)"
            )
        };
        let (family, size) = text.split_once('-').ok_or_else(refuse)?;
        let m: usize = size.parse().map_err(|_| refuse())?;
        let solver = match family {
            "chimera" => LocalSolver::Chimera(m),
            "pegasus" => LocalSolver::Pegasus(m),
            "zephyr" => LocalSolver::Zephyr(m),
            _ => return Err(refuse()),
        };
        // At most 64 cells a side (chimera(64) is 32768 qubits): the server builds the graph.
        if !(1..=64).contains(&m) {
            return Err(format!("{}: the size must be in 1..=64", refuse()));
        }
        solver
            .solver()
            .map_err(|e| format!("local_solver = {text:?}: {e}"))?;
        Ok(solver)
    }
}

impl From<LocalSolver> for String {
    fn from(solver: LocalSolver) -> String {
        let (family, m) = solver.parts();
        format!("{family}-{m}")
    }
}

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
    ///
    /// `problem_chimera` is the lattice the agent's QBM is numbered on; it fills the sampler
    /// settings' `problem_chimera` where they leave it out, so that the QBM is placed natively.
    pub fn start(
        choice: SamplerChoice,
        annealer: &AnnealParameters,
        dwave: Option<&DWaveSamplerConfig>,
        local: LocalSolver,
        problem_chimera: [usize; 3],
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
            problem_chimera: None,
            stack_by_energy: false,
        };
        let settings = |fallback: DWaveSamplerConfig| {
            let mut settings = dwave.cloned().unwrap_or(fallback);
            settings.problem_chimera.get_or_insert(problem_chimera);
            settings
        };
        Ok(match choice {
            SamplerChoice::Sqa => SampleSource::Sqa(AnnealParameters {
                threads: 1,
                ..annealer.clone()
            }),
            SamplerChoice::LocalSapi => {
                // Ranges wide enough that nothing is rescaled: the server anneals exactly the
                // problem the agent asked for, as the direct annealer would.
                let mut solver = local.solver()?.with_annealer(AnnealParameters {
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
                    sampler: settings(defaults(Some(local.name()), false)),
                    _server: Some(server),
                }
            }
            SamplerChoice::Dwave => SampleSource::Sapi {
                client: Box::new(ClientConfig::load(ConfigOptions::default())?),
                sampler: settings(defaults(None, true)),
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

#[cfg(test)]
mod local_solver_tests {
    use super::*;
    use ising_model::Ising;
    use ising_model::topology::{Chimera, Pegasus};

    #[test]
    fn local_solvers_parse_print_and_refuse_by_name() {
        for (text, solver) in [
            ("chimera-16", LocalSolver::Chimera(16)),
            ("pegasus-16", LocalSolver::Pegasus(16)),
            ("zephyr-12", LocalSolver::Zephyr(12)),
        ] {
            assert_eq!(LocalSolver::try_from(text.to_owned()).unwrap(), solver);
            assert_eq!(String::from(solver), text);
        }
        assert!(LocalSolver::default().is_default());
        for bad in [
            "pegasus",
            "pegasus-x",
            "hexagon-4",
            "pegasus-1",
            "chimera-0",
            "zephyr-65",
        ] {
            let err = LocalSolver::try_from(bad.to_owned()).unwrap_err();
            assert!(err.contains(&format!("{bad:?}")), "{bad}: {err}");
        }
    }

    /// The study's QBM lattice reaches the sampler: a 2 x 3-cell QBM on the local Advantage
    /// graph gets chains of one qubit in a nice layer of Pegasus, not the heuristic's chains.
    #[test]
    fn the_local_advantage_places_the_qbm_in_a_nice_layer() {
        let annealer = AnnealParameters::paper_ferl_simulated_annealing();
        let source = SampleSource::start(
            SamplerChoice::LocalSapi,
            &annealer,
            None,
            LocalSolver::Pegasus(16),
            [2, 3, 4],
        )
        .unwrap();
        let SampleSource::Sapi {
            client, sampler, ..
        } = &source
        else {
            panic!("local-sapi starts a SAPI source");
        };
        assert_eq!(sampler.problem_chimera, Some([2, 3, 4]));
        let sampler = DWaveSampler::connect(
            Client::new(client.as_ref().clone()).unwrap(),
            sampler.clone(),
        )
        .unwrap();
        let couplings: Vec<(usize, usize, f64)> = Chimera::new(2, 3, 4)
            .unwrap()
            .edges()
            .into_iter()
            .map(|(a, b)| (a, b, -0.5))
            .collect();
        let problem = Ising::new(vec![0.1; 48], couplings).unwrap();
        let embedding = sampler.embedding(&problem).unwrap();
        assert_eq!(embedding.max_chain_length(), 1);
        let pegasus = Pegasus::new(16).unwrap();
        for chain in embedding.chains() {
            let nice = pegasus.linear_to_nice(chain[0]).unwrap();
            assert_eq!(nice.t, 0, "an intact lattice: layer 0 at the origin");
        }
    }
}
