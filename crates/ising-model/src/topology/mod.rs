//! D-Wave hardware graphs with D-Wave's own qubit numbering.
//!
//! SAPI answers, solver descriptions and embeddings all name qubits by these linear indices, so
//! they must match dwave-networkx exactly; the tests compare node and edge sets with graphs
//! that dwave-networkx generated.

mod chimera;
mod graph;
mod pegasus;
mod zephyr;

pub use chimera::{Chimera, ChimeraCoord};
pub use graph::HardwareGraph;
pub use pegasus::{NiceCoord, Pegasus, PegasusCoord};
pub use zephyr::{ChimeraOffset, Zephyr, ZephyrCoord};

/// The family and shape of a hardware graph, as a SAPI solver's `topology` property names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topology {
    /// A Chimera lattice, `shape = [m, n, t]`.
    Chimera(Chimera),
    /// A Pegasus lattice (fabric qubits only), `shape = [m]`.
    Pegasus(Pegasus),
    /// A Zephyr lattice, `shape = [m, t]`.
    Zephyr(Zephyr),
}

impl Topology {
    /// The ideal (defect-free) graph of this topology.
    pub fn graph(&self) -> HardwareGraph {
        match self {
            Topology::Chimera(c) => c.graph(),
            Topology::Pegasus(p) => p.graph(),
            Topology::Zephyr(z) => z.graph(),
        }
    }
}

impl std::fmt::Display for Topology {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Topology::Chimera(c) => c.fmt(f),
            Topology::Pegasus(p) => p.fmt(f),
            Topology::Zephyr(z) => z.fmt(f),
        }
    }
}
