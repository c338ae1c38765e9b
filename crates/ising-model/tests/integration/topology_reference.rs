//! Every hardware graph against the graph dwave-networkx 0.8.19 generated for it
//! (`tests/data/topology`, provenance in its README): node and edge sets must be identical.

#![allow(clippy::unwrap_used)] // test helpers: a panic is the failure report

use std::path::PathBuf;

use ising_model::topology::{Chimera, ChimeraOffset, HardwareGraph, Pegasus, Zephyr};

fn data(name: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/topology")
        .join(name);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn reference_nodes(stem: &str) -> Vec<usize> {
    data(&format!("{stem}.nodes"))
        .lines()
        .map(|l| l.parse().unwrap())
        .collect()
}

fn reference_edges(stem: &str) -> Vec<(usize, usize)> {
    data(&format!("{stem}.edges"))
        .lines()
        .map(|l| {
            let (u, v) = l.split_once(' ').unwrap();
            (u.parse().unwrap(), v.parse().unwrap())
        })
        .collect()
}

fn assert_same_graph(stem: &str, graph: &HardwareGraph) {
    let nodes = reference_nodes(stem);
    let edges = reference_edges(stem);
    assert_eq!(graph.nodes(), nodes.as_slice(), "{stem}: node sets differ");
    if graph.edges() != edges.as_slice() {
        let ours: std::collections::BTreeSet<_> = graph.edges().iter().collect();
        let theirs: std::collections::BTreeSet<_> = edges.iter().collect();
        let missing: Vec<_> = theirs.difference(&ours).take(5).collect();
        let extra: Vec<_> = ours.difference(&theirs).take(5).collect();
        panic!("{stem}: edge sets differ; missing {missing:?}, extra {extra:?}");
    }
}

/// Every reference graph in the data folder, so that a file added there cannot go untested.
#[test]
fn every_reference_graph_matches_exactly() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/topology");
    let mut stems: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            name.strip_suffix(".edges").map(str::to_owned)
        })
        .collect();
    stems.sort();
    assert_eq!(stems.len(), 13, "{stems:?}");
    for stem in &stems {
        let parts: Vec<usize> = stem
            .split(['_', 'x'])
            .skip(1)
            .map(|p| p.parse().unwrap())
            .collect();
        let graph = if stem.starts_with("chimera") {
            Chimera::new(parts[0], parts[1], parts[2]).unwrap().graph()
        } else if stem.starts_with("zephyr") {
            Zephyr::new(parts[0], parts[1]).unwrap().graph()
        } else {
            assert!(stem.starts_with("pegasus"), "{stem}");
            Pegasus::new(parts[0]).unwrap().graph()
        };
        assert_same_graph(stem, &graph);
    }
}

#[test]
fn degrees_match_the_readme() {
    for (graph, min, max) in [
        (Chimera::new(16, 16, 4).unwrap().graph(), 5, 6),
        (Pegasus::new(16).unwrap().graph(), 6, 15),
        (Pegasus::new(2).unwrap().graph(), 5, 13),
        (Zephyr::new(12, 4).unwrap().graph(), 10, 20),
        (Zephyr::new(1, 4).unwrap().graph(), 9, 17),
        (Zephyr::new(3, 2).unwrap().graph(), 6, 12),
    ] {
        let mut degree = std::collections::BTreeMap::new();
        for &(a, b) in graph.edges() {
            *degree.entry(a).or_insert(0) += 1;
            *degree.entry(b).or_insert(0) += 1;
        }
        assert_eq!(*degree.values().min().unwrap(), min, "{}", graph.topology());
        assert_eq!(*degree.values().max().unwrap(), max, "{}", graph.topology());
    }
}

/// Every sublattice mapping dwave-networkx yields for chimera(2, 3, 4) in zephyr(2, 4), offset
/// by offset and qubit by qubit (`chimera_2x3x4_in_zephyr_2x4.mappings`).
#[test]
fn chimera_in_zephyr_mappings_match_dwave_networkx() {
    let zephyr = Zephyr::new(2, 4).unwrap();
    let chimera = Chimera::new(2, 3, 4).unwrap();
    let offsets = zephyr.chimera_offsets(&chimera).unwrap();
    let text = data("chimera_2x3x4_in_zephyr_2x4.mappings");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), offsets.len());
    for (line, offset) in lines.iter().zip(&offsets) {
        let (head, image) = line.split_once(": ").unwrap();
        let head: Vec<usize> = head.split(' ').map(|v| v.parse().unwrap()).collect();
        let theirs = ChimeraOffset {
            y: head[0],
            x: head[1],
            k0: head[2],
            k1: head[3],
        };
        assert_eq!(&theirs, offset, "offsets in another order");
        let image: Vec<usize> = image.split(' ').map(|v| v.parse().unwrap()).collect();
        assert_eq!(
            zephyr.chimera_embedding(&chimera, *offset).unwrap(),
            image,
            "{offset:?}"
        );
    }
}
