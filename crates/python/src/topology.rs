//! D-Wave's hardware graphs with D-Wave's linear numbering, for the structured sampler.

use ising_model::topology::{Chimera, Pegasus, Zephyr};
use pyo3::prelude::*;

use crate::errors::value_error;

/// A graph's qubits and couplers, in D-Wave's linear numbering.
type NodesAndEdges = (Vec<usize>, Vec<(usize, usize)>);

/// The nodes and edges of a hardware graph: `"chimera"` (an `m x m` grid of `K_{t,t}` cells,
/// `t = 4` unless given), `"pegasus"` (`P_m`; Advantage is `P_16`) or `"zephyr"` (`Z_{m,t}`,
/// `t = 4` unless given), numbered as `dwave_networkx` numbers them.
#[pyfunction]
#[pyo3(signature = (topology, size, tile = None))]
pub(crate) fn hardware_graph(
    topology: &str,
    size: usize,
    tile: Option<usize>,
) -> PyResult<NodesAndEdges> {
    let graph = match topology {
        "chimera" => Chimera::new(size, size, tile.unwrap_or(4)).map(|g| g.graph()),
        "pegasus" => {
            if tile.is_some() {
                return Err(value_error(
                    "tile: Pegasus has no tile parameter (its cells are fixed)",
                ));
            }
            Pegasus::new(size).map(|g| g.graph())
        }
        "zephyr" => Zephyr::new(size, tile.unwrap_or(4)).map(|g| g.graph()),
        other => {
            return Err(value_error(format!(
                "topology: unknown topology {other:?}; expected \"chimera\", \"pegasus\" or \"zephyr\""
            )));
        }
    }
    .map_err(value_error)?;
    Ok((graph.nodes().to_vec(), graph.edges().to_vec()))
}
