//! The SAPI path: `qp` encoding against a Pegasus(16) solver, answer decoding, the embedding
//! heuristic, and one `DWaveSampler` call through the local server beside the same anneal
//! called directly (the difference is the per-call cost of the hardware code path).

use std::collections::BTreeMap;
use std::hint::black_box;

use benches::random_chimera_problem;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use dwave_client::codec::{Answer, ProblemType, StructuredProblem, encode_problem};
use dwave_client::embedding::{EmbedParameters, Embedding, find_embedding};
use dwave_client::server::{BackgroundSapi, ServerConfig, SimulatedSolver};
use dwave_client::{ApiToken, Client, ClientConfig, DWaveSampler, DWaveSamplerConfig};
use ising_model::topology::Pegasus;
use ising_model::{Ising, Sampler};

/// A chimera(4, 4, 4) problem placed natively in Pegasus(16), as a structured problem.
fn native_problem(pegasus: &Pegasus) -> StructuredProblem {
    let ising = random_chimera_problem(4, 4, 7).expect("valid problem");
    let graph = pegasus.graph();
    let chimera = ising_model::topology::Chimera::new(4, 4, 4).expect("valid size");
    let chains = Embedding::chimera_in_pegasus(&ising, &chimera, pegasus, &graph).expect("native");
    let qubit = |v: usize| chains.chains()[v][0];
    StructuredProblem::new(
        ProblemType::Ising,
        (0..ising.num_spins()).map(|v| (qubit(v), ising.h()[v])),
        ising
            .couplings()
            .iter()
            .map(|c| (qubit(c.i), qubit(c.j), c.value)),
        0.0,
    )
    .expect("valid problem")
}

fn codec(c: &mut Criterion) {
    let pegasus = Pegasus::new(16).expect("valid size");
    let graph = pegasus.graph();
    let problem = native_problem(&pegasus);
    let mut group = c.benchmark_group("qp_codec");
    group.throughput(Throughput::Elements(graph.edges().len() as u64));
    group.bench_function("encode_128_qubits_on_pegasus_16", |b| {
        b.iter(|| encode_problem(black_box(&problem), graph.nodes(), graph.edges()).expect("fits"))
    });
    let active: Vec<usize> = problem.active().into_iter().collect();
    let reads = 1000;
    let answer = Answer {
        num_variables: pegasus.index_range(),
        values: (0..reads * active.len())
            .map(|i| if (i * 2_654_435_761) % 7 < 3 { 1 } else { -1 })
            .collect(),
        active_variables: active,
        energies: vec![-1.0; reads],
        num_occurrences: vec![1; reads],
        timing: BTreeMap::new(),
        offset: None,
    };
    let wire = answer.encode(ProblemType::Ising).expect("valid answer");
    group.throughput(Throughput::Elements((reads * 128) as u64));
    group.bench_function("decode_1000_reads_of_128_qubits", |b| {
        b.iter(|| Answer::decode(black_box(&wire), ProblemType::Ising).expect("valid"))
    });
    group.finish();
}

fn embedding(c: &mut Criterion) {
    let clique: Vec<(usize, usize, f64)> = (0..12)
        .flat_map(|a| (a + 1..12).map(move |b| (a, b, 1.0)))
        .collect();
    let k12 = Ising::new(vec![0.0; 12], clique).expect("valid problem");
    let target = Pegasus::new(6).expect("valid size").graph();
    let mut group = c.benchmark_group("embedding");
    group.sample_size(10);
    group.bench_function("heuristic_k12_in_pegasus_6", |b| {
        b.iter(|| {
            find_embedding(black_box(&k12), &target, &EmbedParameters::default()).expect("found")
        })
    });
    group.finish();
}

fn sampler_call(c: &mut Criterion) {
    let problem = random_chimera_problem(1, 2, 7).expect("valid problem");
    let anneal = sqa::AnnealParameters::paper_ferl_simulated_annealing();
    let direct = sqa::Annealer::new(anneal.clone()).expect("valid parameters");
    let solver = SimulatedSolver::chimera("sim", 16)
        .expect("valid size")
        .with_annealer(anneal);
    let mut config = ServerConfig::new(vec![solver]);
    config.inline_answers = true;
    let server = BackgroundSapi::start(config).expect("server starts");
    let client_config =
        ClientConfig::with_endpoint(server.endpoint(), ApiToken::new("bench")).expect("loopback");
    let sampler_config = DWaveSamplerConfig {
        solver: Some("sim".into()),
        num_reads: 16,
        replicas: 1,
        answer_mode: dwave_client::AnswerMode::Raw,
        annealing_time: None,
        auto_scale: false,
        chain_strength: None,
        embedding_seed: 0,
        deadline_s: None,
        problem_chimera: None,
        stack_by_energy: false,
    };
    let through_sapi =
        DWaveSampler::connect(Client::new(client_config).expect("client"), sampler_config)
            .expect("connects");
    let mut group = c.benchmark_group("ferl_anneal_16_qubits_16_reads");
    group.bench_function("sqa_direct", |b| {
        b.iter(|| direct.sample(black_box(&problem), 1).expect("anneals"))
    });
    group.bench_function("dwave_sampler_via_local_sapi", |b| {
        b.iter(|| {
            through_sapi
                .sample(black_box(&problem), 1)
                .expect("samples")
        })
    });
    group.finish();
}

criterion_group!(benches, codec, embedding, sampler_call);
criterion_main!(benches);
