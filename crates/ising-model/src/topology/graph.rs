use std::collections::BTreeSet;

use super::Topology;
use crate::error::{IsingError, Result};

/// The qubits and couplers of one annealer: an ideal lattice, or the working subset of one.
///
/// Nodes are sorted linear indices; edges are `(u, v)` with `u < v`, sorted, each once.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HardwareGraph {
    topology: Topology,
    nodes: Vec<usize>,
    edges: Vec<(usize, usize)>,
}

impl HardwareGraph {
    /// Builds the graph from already sorted, unique nodes and edges (the generators' output).
    pub(crate) fn from_sorted(
        topology: Topology,
        nodes: Vec<usize>,
        edges: Vec<(usize, usize)>,
    ) -> Self {
        debug_assert!(nodes.windows(2).all(|w| w[0] < w[1]));
        debug_assert!(edges.windows(2).all(|w| w[0] < w[1]));
        HardwareGraph {
            topology,
            nodes,
            edges,
        }
    }

    /// The lattice this graph is (a subgraph of).
    pub fn topology(&self) -> Topology {
        self.topology
    }

    /// Qubits, sorted.
    pub fn nodes(&self) -> &[usize] {
        &self.nodes
    }

    /// Couplers `(u, v)`, `u < v`, sorted.
    pub fn edges(&self) -> &[(usize, usize)] {
        &self.edges
    }

    /// Whether qubit `q` is in the graph.
    pub fn contains_node(&self, q: usize) -> bool {
        self.nodes.binary_search(&q).is_ok()
    }

    /// Whether the coupler between `a` and `b` (either order) is in the graph.
    pub fn contains_edge(&self, a: usize, b: usize) -> bool {
        self.edges.binary_search(&(a.min(b), a.max(b))).is_ok()
    }

    /// The working part of this graph, as a solver reports it: only the listed qubits and the
    /// listed couplers. Every listed qubit and coupler must exist in this graph, and a working
    /// coupler needs both of its qubits working; otherwise the error names the first culprit.
    pub fn restrict(
        &self,
        working_qubits: impl IntoIterator<Item = usize>,
        working_couplers: impl IntoIterator<Item = (usize, usize)>,
    ) -> Result<HardwareGraph> {
        let nodes: BTreeSet<usize> = working_qubits.into_iter().collect();
        if let Some(&q) = nodes.iter().find(|&&q| !self.contains_node(q)) {
            return Err(self.not_in_graph(format!("qubit {q}")));
        }
        let mut edges = BTreeSet::new();
        for (a, b) in working_couplers {
            if !self.contains_edge(a, b) {
                return Err(self.not_in_graph(format!("coupler ({a}, {b})")));
            }
            for q in [a, b] {
                if !nodes.contains(&q) {
                    return Err(IsingError::InvalidParameter {
                        field: format!("coupler ({a}, {b})"),
                        requirement: "needs both of its qubits in the working set".into(),
                        value: format!("qubit {q} missing"),
                    });
                }
            }
            edges.insert((a.min(b), a.max(b)));
        }
        Ok(HardwareGraph::from_sorted(
            self.topology,
            nodes.into_iter().collect(),
            edges.into_iter().collect(),
        ))
    }

    /// This graph with some qubits and couplers broken: the broken qubits go, with every coupler
    /// that touches them, and so do the broken couplers. Unknown qubits or couplers are errors.
    pub fn without(
        &self,
        broken_qubits: &[usize],
        broken_couplers: &[(usize, usize)],
    ) -> Result<HardwareGraph> {
        if let Some(&q) = broken_qubits.iter().find(|&&q| !self.contains_node(q)) {
            return Err(self.not_in_graph(format!("qubit {q}")));
        }
        if let Some(&(a, b)) = broken_couplers
            .iter()
            .find(|&&(a, b)| !self.contains_edge(a, b))
        {
            return Err(self.not_in_graph(format!("coupler ({a}, {b})")));
        }
        let dead: BTreeSet<usize> = broken_qubits.iter().copied().collect();
        let cut: BTreeSet<(usize, usize)> = broken_couplers
            .iter()
            .map(|&(a, b)| (a.min(b), a.max(b)))
            .collect();
        let nodes = self
            .nodes
            .iter()
            .copied()
            .filter(|q| !dead.contains(q))
            .collect();
        let edges = self
            .edges
            .iter()
            .copied()
            .filter(|&(a, b)| !dead.contains(&a) && !dead.contains(&b) && !cut.contains(&(a, b)))
            .collect();
        Ok(HardwareGraph::from_sorted(self.topology, nodes, edges))
    }

    fn not_in_graph(&self, coordinate: String) -> IsingError {
        IsingError::InvalidCoordinate {
            coordinate,
            graph: self.topology.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::topology::Chimera;

    #[test]
    fn restrict_and_without_agree_on_defects() {
        let ideal = Chimera::new(1, 2, 4).unwrap().graph();
        let broken = ideal.without(&[5], &[(0, 4)]).unwrap();
        assert!(!broken.contains_node(5));
        assert!(!broken.contains_edge(0, 4));
        assert!(!broken.contains_edge(0, 5) && !broken.contains_edge(5, 13));
        assert_eq!(broken.nodes().len(), 15);
        // 36 couplers; qubit 5 has 4 intra-cell + 1 horizontal; plus (0, 4).
        assert_eq!(broken.edges().len(), 36 - 5 - 1);
        let same = ideal
            .restrict(
                broken.nodes().iter().copied(),
                broken.edges().iter().map(|&(a, b)| (b, a)),
            )
            .unwrap();
        assert_eq!(same, broken);
    }

    #[test]
    fn restrict_rejects_what_the_lattice_lacks() {
        let ideal = Chimera::new(1, 2, 4).unwrap().graph();
        let err = ideal.restrict([0, 16], []).unwrap_err();
        assert!(err.to_string().contains("qubit 16"), "{err}");
        let err = ideal.restrict([0, 1], [(0, 1)]).unwrap_err();
        assert!(err.to_string().contains("coupler (0, 1)"), "{err}");
        let err = ideal.restrict([0], [(0, 4)]).unwrap_err();
        assert!(err.to_string().contains("qubit 4 missing"), "{err}");
        assert!(ideal.without(&[99], &[]).is_err());
        assert!(ideal.without(&[], &[(0, 1)]).is_err());
    }
}
