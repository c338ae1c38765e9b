use super::{HardwareGraph, Topology};
use crate::error::{IsingError, Result};

/// The Chimera lattice `chimera(m, n, t)`: an `m x n` grid of unit cells, each a complete
/// bipartite graph `K_{t,t}` between shore `u = 0` and shore `u = 1`.
///
/// Linear index `((row * n + col) * 2 + u) * t + k`, as dwave-networkx numbers it. Couplers:
/// inside each cell every `u = 0` qubit with every `u = 1` qubit; `u = 0` qubits to the same
/// `k` one row down (vertical); `u = 1` qubits to the same `k` one column right (horizontal).
///
/// ```
/// use ising_model::topology::{Chimera, ChimeraCoord};
/// let c16 = Chimera::new(16, 16, 4)?;
/// assert_eq!(c16.coordinate(2047)?, ChimeraCoord { row: 15, col: 15, u: 1, k: 3 });
/// assert_eq!(c16.graph().edges().len(), 6016);
/// # Ok::<(), ising_model::IsingError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Chimera {
    pub(super) m: usize,
    pub(super) n: usize,
    pub(super) t: usize,
}

/// A Chimera qubit's coordinate `(row, col, u, k)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ChimeraCoord {
    /// Cell row, `< m`.
    pub row: usize,
    /// Cell column, `< n`.
    pub col: usize,
    /// Shore: 0 (vertically coupled) or 1 (horizontally coupled).
    pub u: usize,
    /// Index within the shore, `< t`.
    pub k: usize,
}

impl Chimera {
    /// `chimera(m, n, t)`; every dimension must be at least 1.
    pub fn new(m: usize, n: usize, t: usize) -> Result<Self> {
        for (field, value) in [("m", m), ("n", n), ("t", t)] {
            if value == 0 {
                return Err(IsingError::InvalidParameter {
                    field: format!("chimera {field}"),
                    requirement: "must be at least 1".into(),
                    value: value.to_string(),
                });
            }
        }
        // Node indices must fit a usize with room for the graph's arithmetic; a billion qubits
        // is far beyond any machine.
        let nodes = m
            .checked_mul(n)
            .and_then(|c| c.checked_mul(2 * t.min(usize::MAX / 2)));
        if nodes.is_none_or(|nodes| nodes > 1 << 30) {
            return Err(IsingError::InvalidParameter {
                field: "chimera m x n x t".into(),
                requirement: "must give at most 2^30 qubits (2 m n t)".into(),
                value: format!("{m} x {n} x {t}"),
            });
        }
        Ok(Chimera { m, n, t })
    }

    /// Rows of unit cells.
    pub fn rows(&self) -> usize {
        self.m
    }

    /// Columns of unit cells.
    pub fn columns(&self) -> usize {
        self.n
    }

    /// Qubits per shore of a cell.
    pub fn shore_size(&self) -> usize {
        self.t
    }

    /// Number of qubits, `2 m n t`.
    pub fn num_qubits(&self) -> usize {
        2 * self.m * self.n * self.t
    }

    /// The linear index of a coordinate.
    pub fn linear(&self, c: ChimeraCoord) -> Result<usize> {
        if c.row >= self.m || c.col >= self.n || c.u > 1 || c.k >= self.t {
            return Err(IsingError::InvalidCoordinate {
                coordinate: format!("{c:?}"),
                graph: self.to_string(),
            });
        }
        Ok(self.linear_unchecked(c))
    }

    fn linear_unchecked(&self, c: ChimeraCoord) -> usize {
        ((c.row * self.n + c.col) * 2 + c.u) * self.t + c.k
    }

    /// The coordinate of a linear index.
    pub fn coordinate(&self, q: usize) -> Result<ChimeraCoord> {
        if q >= self.num_qubits() {
            return Err(IsingError::InvalidCoordinate {
                coordinate: format!("qubit {q}"),
                graph: self.to_string(),
            });
        }
        let k = q % self.t;
        let u = (q / self.t) % 2;
        let cell = q / (2 * self.t);
        Ok(ChimeraCoord {
            row: cell / self.n,
            col: cell % self.n,
            u,
            k,
        })
    }

    /// All couplers, `(a, b)` with `a < b`, sorted.
    pub fn edges(&self) -> Vec<(usize, usize)> {
        let (m, n, t) = (self.m, self.n, self.t);
        let at = |row, col, u, k| self.linear_unchecked(ChimeraCoord { row, col, u, k });
        let mut edges = Vec::with_capacity(m * n * t * t + (m - 1) * n * t + m * (n - 1) * t);
        for row in 0..m {
            for col in 0..n {
                for k in 0..t {
                    for k2 in 0..t {
                        edges.push((at(row, col, 0, k), at(row, col, 1, k2)));
                    }
                    if row + 1 < m {
                        edges.push((at(row, col, 0, k), at(row + 1, col, 0, k)));
                    }
                    if col + 1 < n {
                        edges.push((at(row, col, 1, k), at(row, col + 1, 1, k)));
                    }
                }
            }
        }
        edges.sort_unstable();
        edges
    }

    /// The ideal graph: all `2 m n t` qubits and every coupler.
    pub fn graph(&self) -> HardwareGraph {
        HardwareGraph::from_sorted(
            Topology::Chimera(*self),
            (0..self.num_qubits()).collect(),
            self.edges(),
        )
    }
}

impl std::fmt::Display for Chimera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "chimera({}, {}, {})", self.m, self.n, self.t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn spec_examples() {
        let c = Chimera::new(16, 16, 4).unwrap();
        let coord = |row, col, u, k| ChimeraCoord { row, col, u, k };
        assert_eq!(c.coordinate(4).unwrap(), coord(0, 0, 1, 0));
        assert_eq!(c.coordinate(8).unwrap(), coord(0, 1, 0, 0));
        assert_eq!(c.coordinate(128).unwrap(), coord(1, 0, 0, 0));
        assert_eq!(c.coordinate(2047).unwrap(), coord(15, 15, 1, 3));
        assert!(c.coordinate(2048).is_err());
        assert!(c.linear(coord(16, 0, 0, 0)).is_err());
        assert!(c.linear(coord(0, 0, 2, 0)).is_err());
        assert!(
            Chimera::new(0, 1, 4)
                .unwrap_err()
                .to_string()
                .contains("chimera m")
        );
    }

    proptest! {
        #[test]
        fn coordinates_round_trip(m in 1usize..20, n in 1usize..20, t in 1usize..9, pick in any::<prop::sample::Index>()) {
            let c = Chimera::new(m, n, t).unwrap();
            let q = pick.index(c.num_qubits());
            let coord = c.coordinate(q).unwrap();
            prop_assert_eq!(c.linear(coord).unwrap(), q);
        }
    }
}
