#![allow(clippy::unwrap_used)]
//! `DWaveSampler` against the local server: a clamped QBM sampled through SAPI gives the same
//! samples as the same seeded `sqa` annealer called directly.

use dwave_client::embedding::Embedding;
use dwave_client::server::{BackgroundSapi, ServerConfig, SimulatedSolver};
use dwave_client::{AnswerMode, ApiToken, Client, ClientConfig, DWaveSampler, DWaveSamplerConfig};
use ising_model::topology::Chimera;
use ising_model::{Ising, Sampler};
use qbm_rl::{ClampedQbm, CouplingPattern, QbmLayout};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use sqa::{AnnealParameters, Annealer, Annealing, Schedule};

/// The paper's QBM shape on two Chimera cells (16 hidden units on qubits 0..16 of any
/// chimera(m, 2, 4), numbered alike), clamped to one state-action input.
fn clamped_qbm() -> Ising {
    clamped_qbm_on(1, 2)
}

/// The same kind of QBM on `rows x cols` cells, numbered on chimera(rows, cols, 4).
fn clamped_qbm_on(rows: usize, cols: usize) -> Ising {
    let layout = QbmLayout::chimera(rows, cols, 2, 1, CouplingPattern::Shores).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let qbm = ClampedQbm::random(layout, 0.2, &mut rng).unwrap();
    qbm.clamp(&[0.3, -0.7, 1.0]).unwrap()
}

fn sampler(server: &BackgroundSapi, replicas: usize, mode: AnswerMode) -> DWaveSampler {
    let config = ClientConfig::with_endpoint(server.endpoint(), ApiToken::new("t")).unwrap();
    let client = Client::new(config).unwrap();
    let config = DWaveSamplerConfig {
        solver: Some("sim".into()),
        num_reads: 12,
        replicas,
        answer_mode: mode,
        annealing_time: None,
        auto_scale: false,
        chain_strength: None,
        embedding_seed: 0,
        deadline_s: Some(60.0),
        problem_chimera: None,
        stack_by_energy: false,
    };
    DWaveSampler::connect(client, config).unwrap()
}

fn serve(anneal: AnnealParameters) -> BackgroundSapi {
    let solver = SimulatedSolver::chimera("sim", 2)
        .unwrap()
        .with_annealer(anneal);
    BackgroundSapi::start(ServerConfig::new(vec![solver])).unwrap()
}

#[test]
fn simulated_annealing_through_sapi_equals_sqa_called_directly() {
    let anneal = AnnealParameters::paper_ferl_simulated_annealing();
    let server = serve(anneal.clone());
    let problem = clamped_qbm();
    let through_sapi = sampler(&server, 1, AnswerMode::Raw)
        .sample(&problem, 42)
        .unwrap();
    let direct = Annealer::new(AnnealParameters {
        num_reads: 12,
        ..anneal
    })
    .unwrap()
    .sample(&problem, 42)
    .unwrap();
    assert_eq!(through_sapi.spins(), direct.spins());
    assert_eq!(through_sapi.energies(), direct.energies());
    assert_eq!(through_sapi.replica_energies(), direct.replica_energies());
    assert_eq!(through_sapi.num_occurrences(), direct.num_occurrences());
    assert_eq!(through_sapi.info().sampler, "sim");
    assert!(through_sapi.info().problem_id.is_some());
    assert_eq!(through_sapi.info().chain_break_fraction, vec![0.0; 12]);
    // Another seed gives other samples: the seed really travels.
    let other = sampler(&server, 1, AnswerMode::Raw)
        .sample(&problem, 43)
        .unwrap();
    assert_ne!(other.spins(), direct.spins());
    assert_eq!(server.problems_received(), 2);
}

#[test]
fn replicas_are_consecutive_reads_and_match_sqa_stacks() {
    let anneal = AnnealParameters {
        precision: Default::default(),
        num_reads: 1,
        replicas: 4,
        steps: 50,
        sweeps_per_step: 1,
        sweep: sqa::SweepOrder::Sequential,
        threads: 1,
        annealing: Annealing::TransverseField {
            beta: 2.0,
            gamma: Schedule::Linear {
                start: 3.0,
                end: 0.2,
            },
        },
    };
    let server = serve(anneal.clone());
    let problem = clamped_qbm();
    let through_sapi = sampler(&server, 4, AnswerMode::Raw)
        .sample(&problem, 7)
        .unwrap();
    let direct = Annealer::new(AnnealParameters {
        num_reads: 12,
        ..anneal
    })
    .unwrap()
    .sample(&problem, 7)
    .unwrap();
    assert_eq!(through_sapi.num_replicas(), 4);
    assert_eq!(through_sapi.spins(), direct.spins());
    assert_eq!(through_sapi.replica_energies(), direct.replica_energies());
    // A stacked read's energy is the mean of its replica energies (H_eff is unknown).
    let replica = through_sapi.replica_energies().unwrap();
    for (r, e) in through_sapi.energies().iter().enumerate() {
        let mean = replica[4 * r..4 * r + 4].iter().sum::<f64>() / 4.0;
        assert!((e - mean).abs() < 1e-12);
    }
}

#[test]
fn histogram_mode_and_heuristic_embedding() {
    let server = serve(AnnealParameters::paper_ferl_simulated_annealing());
    // A triangle needs a chain; the paper's SA finds its ground state (all aligned, E = -3 + 0.3).
    let triangle = Ising::new(
        vec![0.1, 0.1, 0.1],
        [(0, 1, -1.0), (1, 2, -1.0), (0, 2, -1.0)],
    )
    .unwrap();
    let set = sampler(&server, 1, AnswerMode::Histogram)
        .sample(&triangle, 1)
        .unwrap();
    assert_eq!(set.total_occurrences(), 12);
    let (best, energy) = set.lowest().unwrap();
    assert!((energy - -3.3).abs() < 1e-9, "{energy}");
    assert_eq!(set.read(best), &[-1, -1, -1]);
    // Histogram answers cannot be stacked: a clear configuration error.
    let config = ClientConfig::with_endpoint(server.endpoint(), ApiToken::new("t")).unwrap();
    let bad = DWaveSamplerConfig {
        replicas: 2,
        ..toml::from_str::<DWaveSamplerConfig>("num_reads = 3\nanswer_mode = \"histogram\"")
            .unwrap()
    };
    let err = DWaveSampler::connect(Client::new(config.clone()).unwrap(), bad).unwrap_err();
    assert!(err.to_string().contains("dwave.answer_mode"), "{err}");
    // Sorting reads before stacking would misalign a histogram's occurrence counts.
    let sorted_histogram = toml::from_str::<DWaveSamplerConfig>(
        "num_reads = 3\nanswer_mode = \"histogram\"\nstack_by_energy = true",
    )
    .unwrap();
    let err =
        DWaveSampler::connect(Client::new(config.clone()).unwrap(), sorted_histogram).unwrap_err();
    assert!(err.to_string().contains("dwave.stack_by_energy"), "{err}");
    let no_lattice =
        toml::from_str::<DWaveSamplerConfig>("num_reads = 3\nproblem_chimera = [2, 0, 4]").unwrap();
    let err = DWaveSampler::connect(Client::new(config).unwrap(), no_lattice).unwrap_err();
    assert!(err.to_string().contains("dwave.problem_chimera"), "{err}");
    assert!(toml::from_str::<DWaveSamplerConfig>("num_reads = 3\nreads = 4").is_err());
}

#[test]
fn the_blocking_adapter_refuses_to_run_inside_a_runtime() {
    let server = serve(AnnealParameters::paper_ferl_simulated_annealing());
    let sampler = sampler(&server, 1, AnswerMode::Raw);
    let runtime = tokio::runtime::Builder::new_current_thread()
        .build()
        .unwrap();
    let err = runtime
        .block_on(async { sampler.sample(&clamped_qbm(), 0) })
        .unwrap_err();
    assert!(err.to_string().contains("sample_async"), "{err}");
}

#[test]
fn a_batch_is_one_submission_with_the_numbers_of_single_calls() {
    // Three problems with their own seeds: one POST for all, each answer what a call of its
    // own gives (the server's annealer is seeded by the problem's x_seed).
    let server = serve(AnnealParameters::paper_ferl_simulated_annealing());
    let dwave = sampler(&server, 1, AnswerMode::Raw);
    let problem = clamped_qbm();
    let flipped = Ising::new(
        problem.h().iter().map(|h| -h).collect(),
        problem.couplings().iter().map(|c| (c.i, c.j, c.value)),
    )
    .unwrap();
    let batch = [(&problem, 5), (&flipped, 6), (&problem, 7)];
    let before = server.submissions();
    let sets = dwave.sample_batch(&batch).unwrap();
    assert_eq!(server.submissions(), before + 1);
    assert_eq!(sets.len(), 3);
    for (set, (p, seed)) in sets.iter().zip(batch) {
        let single = dwave.sample(p, seed).unwrap();
        assert_eq!(set.spins(), single.spins());
        assert_eq!(set.energies(), single.energies());
    }
    assert_eq!(server.submissions(), before + 4);
    assert!(dwave.sample_batch(&[]).unwrap().is_empty());
}

#[test]
fn a_chimera_qbm_sits_natively_in_zephyr_around_a_dead_qubit() {
    use ising_model::topology::{Chimera, ChimeraOffset, Zephyr};
    let zephyr = Zephyr::new(2, 4).unwrap();
    let block = Chimera::new(1, 2, 4).unwrap();
    let first = ChimeraOffset {
        y: 0,
        x: 0,
        k0: 0,
        k1: 0,
    };
    let dead = zephyr.chimera_embedding(&block, first).unwrap()[3];
    let solver = SimulatedSolver::zephyr("sim", 2)
        .unwrap()
        .with_defects(vec![dead], Vec::new());
    let server = BackgroundSapi::start(ServerConfig::new(vec![solver])).unwrap();
    let sampler = sampler(&server, 1, AnswerMode::Raw);
    let problem = clamped_qbm();
    let embedding = sampler.embedding(&problem).unwrap();
    // Chains of one qubit, none on the dead one (the image of vertical qubit 3, tile index 3
    // at w = 0): every shift k0 < 4 keeps some vertical qubit on it, so the first offset in
    // dwave-networkx's order (k1 innermost) that works is k0 = 4, the column moved to w = 1.
    assert_eq!(embedding.max_chain_length(), 1);
    let next = ChimeraOffset { k0: 4, ..first };
    let expected = zephyr.chimera_embedding(&block, next).unwrap();
    let placed: Vec<usize> = embedding.chains().iter().map(|c| c[0]).collect();
    assert_eq!(placed, expected);
    assert!(!placed.contains(&dead));
    let set = sampler.sample(&problem, 5).unwrap();
    assert_eq!(set.info().chain_break_fraction, vec![0.0; 12]);
    for (read, &energy) in set.energies().iter().enumerate() {
        let spins = &set.spins()[read * 16..(read + 1) * 16];
        assert!(
            (problem.energy(spins).unwrap() - energy).abs() < 1e-9,
            "read {read}"
        );
    }
    assert_eq!(sampler.solver().name(), "sim");
}

/// The paper's QPU critic, 2 x 3 cells (48 hidden units numbered on chimera(2, 3, 4)), which
/// is no one-row block: with `problem_chimera` it is placed with chains of one qubit on a
/// Chimera solver (order kept, so the local server gives exactly the direct annealer's
/// samples) and on a Pegasus one (a nice layer), and stacked reads can be energy-sorted.
#[test]
fn a_two_row_qbm_is_placed_natively_when_its_lattice_is_known() {
    let problem = clamped_qbm_on(2, 3);
    assert_eq!(problem.num_spins(), 48);
    let anneal = AnnealParameters::paper_ferl_simulated_annealing();
    let pegasus = BackgroundSapi::start(ServerConfig::new(vec![
        SimulatedSolver::pegasus("sim", 4)
            .unwrap()
            .with_annealer(anneal.clone()),
    ]))
    .unwrap();
    let wide = BackgroundSapi::start(ServerConfig::new(vec![
        SimulatedSolver::chimera("sim", 4)
            .unwrap()
            .with_annealer(anneal.clone()),
    ]))
    .unwrap();
    let known = |server: &BackgroundSapi, replicas: usize, stack_by_energy: bool| {
        let config = ClientConfig::with_endpoint(server.endpoint(), ApiToken::new("t")).unwrap();
        let mut settings = toml::from_str::<DWaveSamplerConfig>(
            "solver = \"sim\"\nnum_reads = 4\nauto_scale = false\nproblem_chimera = [2, 3, 4]",
        )
        .unwrap();
        settings.replicas = replicas;
        settings.stack_by_energy = stack_by_energy;
        DWaveSampler::connect(Client::new(config).unwrap(), settings).unwrap()
    };
    // chimera(2, 2, 4) cannot hold three columns: no native placement, the heuristic's chains.
    let err = Embedding::chimera_in_chimera(
        &problem,
        &Chimera::new(2, 3, 4).unwrap(),
        &Chimera::new(2, 2, 4).unwrap(),
        &Chimera::new(2, 2, 4).unwrap().graph(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("does not fit"), "{err}");
    // chimera(4, 4, 4): the block at the origin, qubit order kept.
    let on_chimera = known(&wide, 1, false);
    let embedding = on_chimera.embedding(&problem).unwrap();
    assert_eq!(embedding.max_chain_length(), 1);
    let placed: Vec<usize> = embedding.chains().iter().map(|c| c[0]).collect();
    assert!(placed.windows(2).all(|w| w[0] < w[1]), "{placed:?}");
    assert_eq!(
        placed[24], 32,
        "row 1 of chimera(2, 3, 4) is row 1 of chimera(4, 4, 4)"
    );
    let through_sapi = on_chimera.sample(&problem, 9).unwrap();
    let direct = Annealer::new(AnnealParameters {
        num_reads: 4,
        ..anneal
    })
    .unwrap()
    .sample(&problem, 9)
    .unwrap();
    assert_eq!(through_sapi.spins(), direct.spins());
    assert_eq!(through_sapi.energies(), direct.energies());
    // Pegasus(4): a nice layer holds chimera(3, 3, 4); chains of one qubit, a valid minor.
    let on_pegasus = known(&pegasus, 3, true);
    let embedding = on_pegasus.embedding(&problem).unwrap();
    assert_eq!(embedding.max_chain_length(), 1);
    embedding
        .check(&problem, &on_pegasus.solver().working_graph().unwrap())
        .unwrap();
    let sorted = on_pegasus.sample(&problem, 9).unwrap();
    let energies = sorted.replica_energies().unwrap();
    assert_eq!(energies.len(), 12);
    assert!(energies.windows(2).all(|w| w[0] <= w[1]), "{energies:?}");
}
