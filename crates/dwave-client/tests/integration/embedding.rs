#![allow(clippy::unwrap_used)]
//! Embeddings are valid minors, and embedded ground states unembed to logical ground states.

use std::collections::{BTreeMap, BTreeSet};

use dwave_client::codec::{Answer, StructuredProblem};
use dwave_client::embedding::{
    ChainStrength, CliqueEmbedder, CliqueUse, EmbedParameters, EmbeddedProblem, Embedding,
    EmbeddingError, bipartition, find_embedding,
};
use ising_model::topology::{Chimera, HardwareGraph, Pegasus, Zephyr};
use ising_model::{Ising, exact};
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A random logical problem: up to `max_n` variables, each pair coupled with probability 1/2.
fn logical(max_n: usize) -> impl Strategy<Value = Ising> {
    (2..=max_n).prop_flat_map(|n| {
        let pairs = n * (n - 1) / 2;
        (
            proptest::collection::vec(-1.0f64..1.0, n),
            proptest::collection::vec(proptest::option::weighted(0.5, -1.0f64..1.0), pairs),
        )
            .prop_map(move |(h, j)| {
                let mut couplings = Vec::new();
                let mut k = 0;
                for a in 0..n {
                    for b in a + 1..n {
                        if let Some(v) = j[k] {
                            couplings.push((a, b, v));
                        }
                        k += 1;
                    }
                }
                Ising::new(h, couplings).unwrap()
            })
    })
}

/// The minor conditions, checked here without the crate's own `check`.
fn assert_minor(embedding: &Embedding, problem: &Ising, target: &HardwareGraph) {
    let chains = embedding.chains();
    assert_eq!(chains.len(), problem.num_spins());
    let mut used = BTreeSet::new();
    for chain in chains {
        assert!(!chain.is_empty());
        for &q in chain {
            assert!(target.contains_node(q));
            assert!(used.insert(q), "qubit {q} in two chains");
        }
        // Connected: grow from the first qubit along target edges inside the chain.
        let mut reached = BTreeSet::from([chain[0]]);
        loop {
            let before = reached.len();
            for &a in chain {
                if reached.iter().any(|&b| target.contains_edge(a, b)) {
                    reached.insert(a);
                }
            }
            if reached.len() == before {
                break;
            }
        }
        assert_eq!(reached.len(), chain.len(), "chain {chain:?} not connected");
    }
    for c in problem.couplings() {
        let covered = chains[c.i]
            .iter()
            .any(|&a| chains[c.j].iter().any(|&b| target.contains_edge(a, b)));
        assert!(covered, "edge ({}, {}) not covered", c.i, c.j);
    }
}

/// The physical problem on its active qubits, as a dense Ising problem for brute force.
fn dense(physical: &StructuredProblem) -> (Vec<usize>, Ising) {
    let active: Vec<usize> = physical.active().into_iter().collect();
    let at = |q: usize| active.binary_search(&q).unwrap();
    let ising = Ising::new(
        active
            .iter()
            .map(|q| physical.linear().get(q).copied().unwrap_or(0.0))
            .collect(),
        physical
            .quadratic()
            .iter()
            .map(|(&(a, b), &j)| (at(a), at(b), j)),
    )
    .unwrap()
    .with_offset(physical.offset)
    .unwrap();
    (active, ising)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn heuristic_embeddings_are_valid_minors(problem in logical(9), seed in any::<u64>()) {
        let target = Chimera::new(2, 2, 4).unwrap().graph();
        let params = EmbedParameters { seed, ..EmbedParameters::default() };
        let embedding = find_embedding(&problem, &target, &params).unwrap();
        assert_minor(&embedding, &problem, &target);
        // Deterministic in the seed.
        prop_assert_eq!(find_embedding(&problem, &target, &params).unwrap(), embedding);
    }

    #[test]
    fn embedded_ground_states_unembed_to_logical_ground_states(problem in logical(6), seed in any::<u64>()) {
        // chimera(1, 2, 4) has 16 qubits, so the physical problem is small enough to enumerate.
        let target = Chimera::new(1, 2, 4).unwrap().graph();
        let params = EmbedParameters { seed, ..EmbedParameters::default() };
        let embedding = find_embedding(&problem, &target, &params);
        prop_assume!(embedding.is_ok());
        // A chain strength above sum |h| + sum |J| makes every broken chain cost more than any
        // logical energy difference, so physical ground states have intact chains.
        let bound: f64 = problem.h().iter().map(|h| h.abs()).sum::<f64>()
            + problem.couplings().iter().map(|c| c.value.abs()).sum::<f64>();
        let embedded = EmbeddedProblem::new(&problem, embedding.unwrap(), &target, ChainStrength::Fixed(bound + 1.0)).unwrap();
        let (active, physical) = dense(embedded.physical());
        let physical_ground = exact::ground_states(&physical).unwrap();
        let logical_ground = exact::ground_states(&problem).unwrap();
        // Intact chains reproduce the logical energy, offset included.
        prop_assert!((physical_ground.energy - logical_ground.energy).abs() < 1e-9,
            "physical {} vs logical {}", physical_ground.energy, logical_ground.energy);
        let answer = Answer {
            num_variables: 16,
            active_variables: active,
            values: physical_ground.states.concat(),
            energies: vec![physical_ground.energy; physical_ground.states.len()],
            num_occurrences: vec![1; physical_ground.states.len()],
            timing: BTreeMap::new(),
            offset: None,
        };
        let logical_samples = embedded.unembed(&answer).unwrap();
        let n = problem.num_spins();
        for (r, spins) in logical_samples.spins.chunks(n).enumerate() {
            prop_assert_eq!(logical_samples.chain_break_fraction[r], 0.0);
            let e = problem.energy(spins).unwrap();
            prop_assert!((e - logical_ground.energy).abs() < 1e-9);
        }
    }
}

#[test]
fn majority_vote_ties_go_to_plus_one_and_breaks_are_counted() {
    // Variable 0 on a chain of two qubits (0, 4), variable 1 on qubit 5.
    let target = Chimera::new(1, 1, 4).unwrap().graph();
    let problem = Ising::new(vec![0.5, 0.0], [(0, 1, -1.0)]).unwrap();
    let embedding = Embedding::new(vec![vec![0, 4], vec![1]], &problem, &target).unwrap();
    let embedded =
        EmbeddedProblem::new(&problem, embedding, &target, ChainStrength::Fixed(2.0)).unwrap();
    assert_eq!(embedded.physical().linear()[&0], 0.25);
    assert_eq!(embedded.physical().quadratic()[&(0, 4)], -2.0);
    // J(0,1) is split over the couplers (1, 4) only: qubit 0 and 1 are on the same shore.
    assert_eq!(embedded.physical().quadratic()[&(1, 4)], -1.0);
    let answer = Answer {
        num_variables: 8,
        active_variables: vec![0, 1, 4],
        values: vec![
            1, -1, -1, /* broken tie */ -1, -1, -1, /* intact */
        ],
        energies: vec![0.0, 0.0],
        num_occurrences: vec![1, 1],
        timing: BTreeMap::new(),
        offset: None,
    };
    let out = embedded.unembed(&answer).unwrap();
    assert_eq!(out.spins, vec![1, -1, -1, -1]);
    assert_eq!(out.chain_break_fraction, vec![0.5, 0.0]);
    let (scaled, factor) = embedded.scaled_into([-0.1, 0.1], [-1.0, 1.0]);
    assert!((factor - 2.5).abs() < 1e-12, "{factor}"); // h = 0.25 against 0.1
    assert!((scaled.quadratic()[&(0, 4)] + 0.8).abs() < 1e-12);
}

#[test]
fn native_embeddings_respect_the_working_graph() {
    let chimera = Chimera::new(2, 2, 4).unwrap();
    let couplings: Vec<(usize, usize, f64)> = chimera
        .edges()
        .into_iter()
        .map(|(a, b)| (a, b, -1.0))
        .collect();
    let problem = Ising::new(vec![0.0; 32], couplings).unwrap();
    // Identity on intact Chimera; a missing coupler the problem needs is named.
    let full = chimera.graph();
    let identity = Embedding::identity(&problem, &full).unwrap();
    assert_eq!(identity.max_chain_length(), 1);
    let broken = full.without(&[], &[(0, 4)]).unwrap();
    let err = Embedding::identity(&problem, &broken).unwrap_err();
    assert!(err.to_string().contains("coupler (0, 4)"), "{err}");
    // Chimera(2) in Pegasus(3): a dead qubit of layer 0 moves the embedding to layer 1.
    let pegasus = Pegasus::new(3).unwrap();
    let layer0 = pegasus.chimera_embedding(0).unwrap();
    let layer1 = pegasus.chimera_embedding(1).unwrap();
    let working = pegasus.graph().without(&[layer0[5]], &[]).unwrap();
    let native = Embedding::chimera_in_pegasus(&problem, &chimera, &pegasus, &working).unwrap();
    assert_eq!(native.chains()[5], vec![layer1[5]]);
    assert_minor(&native, &problem, &working);
    let dead: Vec<usize> = (0..3)
        .map(|t| pegasus.chimera_embedding(t).unwrap()[0])
        .collect();
    let hopeless = pegasus.graph().without(&dead, &[]).unwrap();
    assert!(matches!(
        Embedding::chimera_in_pegasus(&problem, &chimera, &pegasus, &hopeless),
        Err(EmbeddingError::NotNative(_))
    ));
    // The same chimera(2, 2, 4) problem in zephyr(2, 4), which holds chimera(4, 4, 4): a dead
    // qubit under the first offset moves it; with every vertical qubit of shift j = 0 dead
    // (two Chimera rows y, y + 1 always use both shifts) no offset works and the error says
    // how many were tried.
    let zephyr = Zephyr::new(2, 4).unwrap();
    let offsets = zephyr.chimera_offsets(&chimera).unwrap();
    let first = zephyr.chimera_embedding(&chimera, offsets[0]).unwrap();
    let working = zephyr.graph().without(&[first[5]], &[]).unwrap();
    let native = Embedding::chimera_in_zephyr(&problem, &chimera, &zephyr, &working).unwrap();
    assert_eq!(native.max_chain_length(), 1);
    assert!(native.chains().iter().all(|c| c[0] != first[5]));
    assert_minor(&native, &problem, &working);
    let verticals: Vec<usize> = (0..zephyr.num_qubits())
        .filter(|&q| {
            let c = zephyr.coordinate(q).unwrap();
            c.u == 0 && c.j == 0
        })
        .collect();
    let hopeless = zephyr.graph().without(&verticals, &[]).unwrap();
    let err = Embedding::chimera_in_zephyr(&problem, &chimera, &zephyr, &hopeless).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains(&format!("none of the {} placements", offsets.len())),
        "{text}"
    );
}

#[test]
fn impossible_embeddings_fail_clearly() {
    let target = Chimera::new(1, 1, 4).unwrap().graph();
    let k6: Vec<(usize, usize, f64)> = (0..6)
        .flat_map(|a| (a + 1..6).map(move |b| (a, b, 1.0)))
        .collect();
    let problem = Ising::new(vec![0.0; 6], k6).unwrap();
    let params = EmbedParameters {
        tries: 2,
        max_no_improvement: 3,
        ..EmbedParameters::default()
    };
    let err = find_embedding(&problem, &target, &params).unwrap_err();
    assert!(
        matches!(err, EmbeddingError::NotFound { tries: 2, .. }),
        "{err}"
    );
    let params = EmbedParameters {
        timeout: std::time::Duration::ZERO,
        ..EmbedParameters::default()
    };
    let err = find_embedding(&problem, &target, &params).unwrap_err();
    assert!(err.to_string().contains("timeout"), "{err}");
}

#[test]
fn dense_graphs_embed_in_a_tight_target() {
    // 100 random 9-variable graphs (each edge with probability 1/2) into chimera(2, 2, 4), whose
    // 32 qubits hold at most K9: every one is embeddable, and the heuristic finds every one.
    use rand::{RngExt, SeedableRng};
    let target = Chimera::new(2, 2, 4).unwrap().graph();
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
    let mut longest = 0;
    for trial in 0..100 {
        let mut couplings = Vec::new();
        for a in 0..9 {
            for b in a + 1..9 {
                if rng.random_bool(0.5) {
                    couplings.push((a, b, 1.0));
                }
            }
        }
        let problem = Ising::new(vec![0.0; 9], couplings).unwrap();
        let params = EmbedParameters {
            seed: trial,
            ..EmbedParameters::default()
        };
        let embedding = find_embedding(&problem, &target, &params)
            .unwrap_or_else(|e| panic!("instance {trial}: {e}"));
        assert_minor(&embedding, &problem, &target);
        longest = longest.max(embedding.max_chain_length());
    }
    println!(
        "100 dense 9-variable graphs in chimera(2, 2, 4): all embedded, longest chain {longest}"
    );
}

#[test]
fn larger_graphs_embed_in_pegasus() {
    // K12 in Pegasus(4) (264 qubits): chains needed, found deterministically.
    let k12: Vec<(usize, usize, f64)> = (0..12)
        .flat_map(|a| (a + 1..12).map(move |b| (a, b, 1.0)))
        .collect();
    let problem = Ising::new(vec![0.0; 12], k12).unwrap();
    let target = Pegasus::new(4).unwrap().graph();
    let embedding = find_embedding(&problem, &target, &EmbedParameters::default()).unwrap();
    assert_minor(&embedding, &problem, &target);
    println!(
        "K12 in pegasus(4): {} qubits, longest chain {}",
        embedding.num_qubits(),
        embedding.max_chain_length()
    );
}

#[test]
fn a_moderately_dense_graph_gets_chains_no_longer_than_the_clique_embeddings() {
    // G(n, 0.4) is below the clique path's density, so it is searched; on the generated
    // families a G(87, 0.4) in pegasus(16) ended its search with a longest chain of 41 where
    // the clique embedding's is 9. The clique embedding is the floor under the search.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let n = 60;
    let couplings: Vec<(usize, usize, f64)> = (0..n)
        .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
        .filter(|_| rng.random::<f64>() < 0.4)
        .map(|(a, b)| (a, b, 1.0))
        .collect();
    let problem = Ising::new(vec![0.0; n], couplings).unwrap();
    let target = Pegasus::new(8).unwrap().graph();
    let clique = CliqueEmbedder::new(&target)
        .unwrap()
        .embed(&problem)
        .unwrap();
    let params = EmbedParameters {
        timeout: std::time::Duration::from_secs(20),
        ..EmbedParameters::default()
    };
    let embedding = find_embedding(&problem, &target, &params).unwrap();
    assert_minor(&embedding, &problem, &target);
    assert!(
        embedding.max_chain_length() <= clique.max_chain_length(),
        "longest chain {} where the clique embedding's is {}",
        embedding.max_chain_length(),
        clique.max_chain_length()
    );
}

#[test]
fn a_grid_that_crowds_its_lattice_embeds() {
    // A 14 x 14 grid in chimera(9, 9, 4) (196 variables, 648 qubits; an embedding uses about
    // 410-520): the crowded rounds of a compact try stall with qubits still shared. Whole
    // rounds with ties broken at random resolve seed 1 (without them seeds 0 to 3 used up
    // their tries), prices started afresh from the stalled chains seeds 2 and 4 (without
    // them 4 of seeds 0 to 5 embedded, with them all six; minorminer 0.2.22 embeds 1 of
    // seeds 0 to 3).
    let side = 14;
    let couplings: Vec<(usize, usize, f64)> = (0..side * side)
        .flat_map(|v| {
            let right = (v % side + 1 < side).then_some((v, v + 1, 1.0));
            let down = (v + side < side * side).then_some((v, v + side, 1.0));
            right.into_iter().chain(down)
        })
        .collect();
    let problem = Ising::new(vec![0.0; side * side], couplings).unwrap();
    let target = Chimera::new(9, 9, 4).unwrap().graph();
    for seed in [1, 2, 4] {
        let params = EmbedParameters {
            seed,
            ..EmbedParameters::default()
        };
        let embedding = find_embedding(&problem, &target, &params)
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert_minor(&embedding, &problem, &target);
        println!(
            "14 x 14 grid in chimera(9), seed {seed}: {} qubits, longest chain {}",
            embedding.num_qubits(),
            embedding.max_chain_length()
        );
    }
}

/// A lattice with up to a tenth of its qubits and a twentieth of its couplers dead.
fn defective(
    family: u8,
    dead_qubits: &[prop::sample::Index],
    dead_couplers: &[prop::sample::Index],
) -> HardwareGraph {
    let full = match family % 3 {
        0 => Chimera::new(3, 3, 4).unwrap().graph(),
        1 => Pegasus::new(3).unwrap().graph(),
        _ => Zephyr::new(2, 4).unwrap().graph(),
    };
    let nodes = full.nodes();
    let qubits: Vec<usize> = dead_qubits
        .iter()
        .take(nodes.len() / 10)
        .map(|i| nodes[i.index(nodes.len())])
        .collect();
    let edges = full.edges();
    let couplers: Vec<(usize, usize)> = dead_couplers
        .iter()
        .take(edges.len() / 20)
        .map(|i| edges[i.index(edges.len())])
        .filter(|(a, b)| !qubits.contains(a) && !qubits.contains(b))
        .collect();
    let mut qubits = qubits;
    qubits.sort_unstable();
    qubits.dedup();
    let mut couplers = couplers;
    couplers.sort_unstable();
    couplers.dedup();
    full.without(&qubits, &couplers).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(40))]

    /// Whatever the embedder returns (search or clique path) is a valid minor of the *working*
    /// graph: connected disjoint chains on working qubits, every logical edge on a working
    /// coupler (`assert_minor` asks the working graph for every qubit and coupler).
    #[test]
    fn every_embedding_respects_the_working_graph(
        family in 0u8..3,
        dead_qubits in proptest::collection::vec(any::<prop::sample::Index>(), 0..20),
        dead_couplers in proptest::collection::vec(any::<prop::sample::Index>(), 0..30),
        problem in logical(12),
        clique in 0u8..3,
        seed in any::<u64>(),
    ) {
        let working = defective(family, &dead_qubits, &dead_couplers);
        let params = EmbedParameters {
            seed,
            clique: [CliqueUse::Dense, CliqueUse::Never, CliqueUse::Always][clique as usize],
            timeout: std::time::Duration::from_secs(20),
            ..EmbedParameters::default()
        };
        if let Ok(embedding) = find_embedding(&problem, &working, &params) {
            assert_minor(&embedding, &problem, &working);
        }
        // The clique path on its own: a K_n minor of the working graph whenever it answers.
        let n = problem.num_spins();
        if let Ok(chains) = CliqueEmbedder::new(&working).unwrap().chains(n) {
            let complete = Ising::new(
                vec![0.0; n],
                (0..n).flat_map(|a| (a + 1..n).map(move |b| (a, b, 1.0))),
            )
            .unwrap();
            let embedding = Embedding::new(chains, &complete, &working).unwrap();
            assert_minor(&embedding, &complete, &working);
        }
    }

    /// Complete bipartite problems, the biclique path's (with spare lines where dead qubits
    /// break every window of exact size): whatever it or the search entry returns is a valid
    /// minor of the working graph.
    #[test]
    fn every_biclique_embedding_respects_the_working_graph(
        family in 0u8..3,
        dead_qubits in proptest::collection::vec(any::<prop::sample::Index>(), 0..20),
        dead_couplers in proptest::collection::vec(any::<prop::sample::Index>(), 0..30),
        a in 1usize..9,
        b in 1usize..9,
        seed in any::<u64>(),
    ) {
        let working = defective(family, &dead_qubits, &dead_couplers);
        let problem = Ising::new(
            vec![0.0; a + b],
            (0..a).flat_map(|i| (a..a + b).map(move |j| (i, j, 1.0))),
        )
        .unwrap();
        let (left, right) = bipartition(&problem).unwrap();
        if let Ok(embedding) =
            CliqueEmbedder::new(&working).unwrap().embed_bipartite(&problem, &left, &right)
        {
            assert_minor(&embedding, &problem, &working);
        }
        let params = EmbedParameters {
            seed,
            timeout: std::time::Duration::from_secs(20),
            ..EmbedParameters::default()
        };
        if let Ok(embedding) = find_embedding(&problem, &working, &params) {
            assert_minor(&embedding, &problem, &working);
        }
    }
}

/// The timeout holds in every phase: the first placement (a graph too large to place in time),
/// overlap resolution (a 20 x 20 grid in chimera(16, 16, 4), which does not resolve in a
/// second), the chain-length phase and the improvement rounds (both return valid chains), and
/// the clique path's window scoring (K150 in pegasus(16), 50 ms). Each run may overrun its
/// timeout by at most 10 %: the checks sit before every chain placement and every window, each
/// far below 100 ms (the clique's windows well below 1 ms) here.
#[test]
fn the_timeout_holds_in_every_phase_within_ten_percent() {
    let pegasus = Pegasus::new(16).unwrap().graph();
    let chimera = Chimera::new(16, 16, 4).unwrap().graph();
    let regular = |n: usize| {
        // A 3-regular-ish graph: a ring with chords.
        let couplings: Vec<(usize, usize, f64)> = (0..n)
            .flat_map(|v| [(v, (v + 1) % n, 1.0), (v, (v + n / 2) % n, 1.0)])
            .filter(|(a, b, _)| a < b)
            .collect();
        Ising::new(vec![0.0; n], couplings).unwrap()
    };
    let grid: Vec<(usize, usize, f64)> = (0..400)
        .flat_map(|v| {
            let right = (v % 20 < 19).then_some((v, v + 1, 1.0));
            let down = (v < 380).then_some((v, v + 20, 1.0));
            right.into_iter().chain(down)
        })
        .collect();
    let k150 = Ising::new(
        vec![0.0; 150],
        (0..150).flat_map(|a| (a + 1..150).map(move |b| (a, b, 1.0))),
    )
    .unwrap();
    let second = std::time::Duration::from_secs(1);
    let grid = Ising::new(vec![0.0; 400], grid).unwrap();
    let cases: Vec<(&str, Ising, &HardwareGraph, CliqueUse, std::time::Duration)> = vec![
        (
            "first placement",
            regular(3000),
            &pegasus,
            CliqueUse::Never,
            second,
        ),
        ("overlaps", grid, &chimera, CliqueUse::Never, second),
        // Embedded well within the second; the chain-length phase, with a patience of 1000 rounds
        // without gain, would go on far past it.
        (
            "chain lengths",
            regular(300),
            &pegasus,
            CliqueUse::Never,
            second,
        ),
        // Embedded and shortened well within the second; the improvement rounds, with no limit
        // on rounds without gain, go on until the deadline.
        (
            "improvement rounds",
            regular(100),
            &pegasus,
            CliqueUse::Never,
            second,
        ),
        // Scoring every window of K150 takes longer than this even in a release build.
        (
            "clique windows",
            k150,
            &pegasus,
            CliqueUse::Always,
            second / 20,
        ),
    ];
    for (phase, problem, target, clique, timeout) in cases {
        let params = EmbedParameters {
            timeout,
            clique,
            max_no_improvement: if phase == "chain lengths" { 1000 } else { 10 },
            chain_length_patience: if phase == "improvement rounds" {
                u32::MAX
            } else {
                10
            },
            ..EmbedParameters::default()
        };
        let started = std::time::Instant::now();
        let result = find_embedding(&problem, target, &params);
        let elapsed = started.elapsed();
        eprintln!(
            "{phase}: {elapsed:?}, {:?}",
            result.as_ref().map(|e| e.max_chain_length())
        );
        // Every phase ran into its deadline (none finished early, which would test nothing)
        // and stopped within 10 % after it.
        assert!(
            elapsed >= timeout.mul_f64(0.9) && elapsed <= timeout.mul_f64(1.1),
            "{phase}: {elapsed:?} for a timeout of {timeout:?}"
        );
        match result {
            Ok(embedding) => assert_minor(&embedding, &problem, target),
            Err(EmbeddingError::NotFound { reason, .. }) => {
                assert!(
                    reason.contains("timeout") || phase == "clique windows",
                    "{phase}: {reason}"
                );
            }
            Err(e) => panic!("{phase}: {e}"),
        }
    }
}
