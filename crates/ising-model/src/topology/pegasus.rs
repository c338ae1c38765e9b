use std::collections::BTreeSet;

use super::{Chimera, ChimeraCoord, HardwareGraph, Topology};
use crate::error::{IsingError, Result};

/// Vertical offsets `S0` of dwave-networkx's default Pegasus (`offsets_index = 0`).
const S0: [usize; 12] = [2, 2, 2, 2, 10, 10, 10, 10, 6, 6, 6, 6];
/// Horizontal offsets `S1`.
const S1: [usize; 12] = [6, 6, 6, 6, 2, 2, 2, 2, 10, 10, 10, 10];

/// The Pegasus lattice `pegasus(m)` with fabric qubits only (`fabric_only=True`), the graph of
/// D-Wave's Advantage systems (m = 16).
///
/// Pegasus coordinates `(u, w, k, z)`: orientation `u` (0 vertical), orthogonal major offset
/// `w < m`, orthogonal minor offset `k < 12`, parallel offset `z < m - 1`; linear index
/// `((u m + w) 12 + k)(m - 1) + z`. Couplers are internal (between orientations), external
/// (`z` to `z + 1`) and odd (`k = 2j` to `2j + 1`), generated as dwave-networkx does.
///
/// Nice coordinates `(t, y, x, u, k)` split the lattice into three layers `t`, each a
/// `chimera(m - 1, m - 1, 4)`; [`Pegasus::chimera_embedding`] maps Chimera into one of them.
///
/// ```
/// use ising_model::topology::{Pegasus, PegasusCoord};
/// let p2 = Pegasus::new(2)?;
/// assert_eq!(p2.coordinate(28)?, PegasusCoord { u: 1, w: 0, k: 4, z: 0 });
/// assert!(p2.graph().contains_edge(2, 28));
/// assert_eq!(p2.chimera_embedding(0)?, vec![4, 5, 6, 7, 40, 41, 42, 43]);
/// # Ok::<(), ising_model::IsingError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pegasus {
    m: usize,
}

/// A Pegasus qubit's coordinate `(u, w, k, z)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct PegasusCoord {
    /// Orientation: 0 vertical, 1 horizontal.
    pub u: usize,
    /// Orthogonal major offset, `< m`.
    pub w: usize,
    /// Orthogonal minor offset, `< 12`.
    pub k: usize,
    /// Parallel offset, `< m - 1`.
    pub z: usize,
}

/// A Pegasus qubit's nice coordinate `(t, y, x, u, k)`: layer `t < 3`, Chimera cell `(y, x)`
/// with `y, x < m - 1`, shore `u`, index `k < 4`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct NiceCoord {
    /// Layer, `< 3`.
    pub t: usize,
    /// Cell row, `< m - 1`.
    pub y: usize,
    /// Cell column, `< m - 1`.
    pub x: usize,
    /// Shore, 0 or 1.
    pub u: usize,
    /// Index within the shore, `< 4`.
    pub k: usize,
}

impl Pegasus {
    /// `pegasus(m)`; `m` must be at least 2.
    pub fn new(m: usize) -> Result<Self> {
        if m < 2 {
            return Err(IsingError::InvalidParameter {
                field: "pegasus m".into(),
                requirement: "must be at least 2".into(),
                value: m.to_string(),
            });
        }
        Ok(Pegasus { m })
    }

    /// The lattice size `m`.
    pub fn size(&self) -> usize {
        self.m
    }

    /// Length of the linear index range, `24 m (m - 1)` (fabric qubits are a subset of it).
    pub fn index_range(&self) -> usize {
        24 * self.m * (self.m - 1)
    }

    /// The linear index of a Pegasus coordinate (fabric or not).
    pub fn linear(&self, c: PegasusCoord) -> Result<usize> {
        if c.u > 1 || c.w >= self.m || c.k >= 12 || c.z + 1 >= self.m {
            return Err(self.invalid(format!("{c:?}")));
        }
        Ok(self.linear_unchecked(c))
    }

    fn linear_unchecked(&self, c: PegasusCoord) -> usize {
        ((c.u * self.m + c.w) * 12 + c.k) * (self.m - 1) + c.z
    }

    /// The Pegasus coordinate of a linear index below [`Pegasus::index_range`].
    pub fn coordinate(&self, q: usize) -> Result<PegasusCoord> {
        if q >= self.index_range() {
            return Err(self.invalid(format!("qubit {q}")));
        }
        let z = q % (self.m - 1);
        let rest = q / (self.m - 1);
        let k = rest % 12;
        let rest = rest / 12;
        Ok(PegasusCoord {
            u: rest / self.m,
            w: rest % self.m,
            k,
            z,
        })
    }

    /// The Pegasus coordinate of a nice coordinate.
    pub fn nice_to_pegasus(&self, n: NiceCoord) -> Result<PegasusCoord> {
        if n.t > 2 || n.y + 1 >= self.m || n.x + 1 >= self.m || n.u > 1 || n.k >= 4 {
            return Err(self.invalid(format!("{n:?}")));
        }
        let vertical = n.u == 0;
        let (w, k) = match n.t {
            0 => (if vertical { n.x } else { n.y + 1 }, 4 + n.k),
            1 => (
                if vertical { n.x } else { n.y + 1 },
                if vertical { 8 + n.k } else { n.k },
            ),
            _ => (
                if vertical { n.x + 1 } else { n.y },
                if vertical { n.k } else { 8 + n.k },
            ),
        };
        let z = if vertical { n.y } else { n.x };
        Ok(PegasusCoord { u: n.u, w, k, z })
    }

    /// The nice coordinate of a Pegasus coordinate; an error for qubits outside the three
    /// Chimera layers (the boundary qubits of the fabric).
    pub fn pegasus_to_nice(&self, c: PegasusCoord) -> Result<NiceCoord> {
        self.linear(c)?;
        let (u, w, k, z) = (c.u as isize, c.w as isize, c.k as isize, c.z as isize);
        let t = (2 - u - (2 * u - 1) * (k / 4)).rem_euclid(3);
        let vertical = u == 0;
        let (y, x, kk) = match t {
            0 => (
                if vertical { z } else { w - 1 },
                if vertical { w } else { z },
                k - 4,
            ),
            1 => (
                if vertical { z } else { w - 1 },
                if vertical { w } else { z },
                if vertical { k - 8 } else { k },
            ),
            _ => (
                if vertical { z } else { w },
                if vertical { w - 1 } else { z },
                if vertical { k } else { k - 8 },
            ),
        };
        let side = self.m as isize - 1;
        if y < 0 || y >= side || x < 0 || x >= side {
            return Err(IsingError::InvalidCoordinate {
                coordinate: format!("{c:?}"),
                graph: format!("the nice coordinates of {self}"),
            });
        }
        Ok(NiceCoord {
            t: t as usize,
            y: y as usize,
            x: x as usize,
            u: c.u,
            k: kk as usize,
        })
    }

    /// Linear index to nice coordinate.
    pub fn linear_to_nice(&self, q: usize) -> Result<NiceCoord> {
        self.pegasus_to_nice(self.coordinate(q)?)
    }

    /// Nice coordinate to linear index.
    pub fn nice_to_linear(&self, n: NiceCoord) -> Result<usize> {
        Ok(self.linear_unchecked(self.nice_to_pegasus(n)?))
    }

    /// The native embedding of `chimera(m - 1, m - 1, 4)` in nice layer `t`: entry `i` is the
    /// Pegasus qubit of Chimera qubit `i`. Every Chimera coupler maps onto a Pegasus coupler.
    pub fn chimera_embedding(&self, t: usize) -> Result<Vec<usize>> {
        if t > 2 {
            return Err(IsingError::InvalidParameter {
                field: "nice layer t".into(),
                requirement: "must be 0, 1 or 2".into(),
                value: t.to_string(),
            });
        }
        let chimera = self.nice_chimera();
        (0..chimera.num_qubits())
            .map(|q| {
                let ChimeraCoord { row, col, u, k } = chimera.coordinate(q)?;
                self.nice_to_linear(NiceCoord {
                    t,
                    y: row,
                    x: col,
                    u,
                    k,
                })
            })
            .collect()
    }

    /// The Chimera lattice of one nice layer, `chimera(m - 1, m - 1, 4)`.
    pub fn nice_chimera(&self) -> Chimera {
        Chimera {
            m: self.m - 1,
            n: self.m - 1,
            t: 4,
        }
    }

    /// All fabric couplers, `(a, b)` with `a < b`, sorted.
    pub fn edges(&self) -> Vec<(usize, usize)> {
        let mut edges = Vec::new();
        self.internal_edges(&mut edges);
        self.external_and_odd_edges(&mut edges);
        edges.sort_unstable();
        edges
    }

    /// Couplers between a vertical and a horizontal qubit, kept when both ends are fabric.
    fn internal_edges(&self, edges: &mut Vec<(usize, usize)>) {
        let m = self.m;
        let off_fabric = |c: PegasusCoord| (c.w == 0 && c.k < 2) || (c.w == m - 1 && c.k >= 10);
        for w in 0..m {
            for (kk, &s1) in S1.iter().enumerate() {
                let k_lo = if w == 0 { s1 } else { 0 };
                let k_hi = if w < m - 1 { 12 } else { s1 };
                for (k, &s0) in S0.iter().enumerate().take(k_hi).skip(k_lo) {
                    for z in 0..m - 1 {
                        let a = PegasusCoord { u: 0, w, k, z };
                        let b = PegasusCoord {
                            u: 1,
                            w: z + usize::from(kk < s0),
                            k: kk,
                            z: w - usize::from(k < s1),
                        };
                        if !off_fabric(a) && !off_fabric(b) {
                            edges.push(ordered(self.linear_unchecked(a), self.linear_unchecked(b)));
                        }
                    }
                }
            }
        }
    }

    /// Couplers between qubits of one orientation: external (`z` to `z + 1`) and odd
    /// (`k = 2j` to `2j + 1`).
    fn external_and_odd_edges(&self, edges: &mut Vec<(usize, usize)>) {
        let m = self.m;
        // fs = (min S1, min S0) and fe = (12 - max S1, 12 - max S0): both (2, 2).
        let start = [S1.iter().min(), S0.iter().min()].map(|v| v.copied().unwrap_or(0));
        let end = [S1.iter().max(), S0.iter().max()].map(|v| 12 - v.copied().unwrap_or(12));
        for u in 0..2 {
            for w in 0..m {
                let k_lo = if w == 0 { start[u] } else { 0 };
                let k_hi = 12 - if w == m - 1 { end[u] } else { 0 };
                for k in k_lo..k_hi {
                    for z in 0..m.saturating_sub(2) {
                        let a = self.linear_unchecked(PegasusCoord { u, w, k, z });
                        edges.push((a, a + 1));
                    }
                }
                for k in (k_lo..k_hi).step_by(2) {
                    for z in 0..m - 1 {
                        let a = self.linear_unchecked(PegasusCoord { u, w, k, z });
                        let b = self.linear_unchecked(PegasusCoord { u, w, k: k + 1, z });
                        edges.push((a, b));
                    }
                }
            }
        }
    }

    /// The ideal fabric graph; its qubits are the ends of its couplers.
    pub fn graph(&self) -> HardwareGraph {
        let edges = self.edges();
        let nodes: BTreeSet<usize> = edges.iter().flat_map(|&(a, b)| [a, b]).collect();
        HardwareGraph::from_sorted(Topology::Pegasus(*self), nodes.into_iter().collect(), edges)
    }

    fn invalid(&self, coordinate: String) -> IsingError {
        IsingError::InvalidCoordinate {
            coordinate,
            graph: self.to_string(),
        }
    }
}

fn ordered(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

impl std::fmt::Display for Pegasus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pegasus({})", self.m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn spec_examples() {
        let p2 = Pegasus::new(2).unwrap();
        assert_eq!(
            p2.coordinate(2).unwrap(),
            PegasusCoord {
                u: 0,
                w: 0,
                k: 2,
                z: 0
            }
        );
        assert_eq!(
            p2.linear_to_nice(4).unwrap(),
            NiceCoord {
                t: 0,
                y: 0,
                x: 0,
                u: 0,
                k: 0
            }
        );
        assert_eq!(
            p2.chimera_embedding(1).unwrap(),
            vec![8, 9, 10, 11, 36, 37, 38, 39]
        );
        assert_eq!(
            p2.chimera_embedding(2).unwrap(),
            vec![12, 13, 14, 15, 32, 33, 34, 35]
        );
        assert!(p2.chimera_embedding(3).is_err());
        assert!(Pegasus::new(1).is_err());
        assert!(p2.coordinate(48).is_err());
    }

    #[test]
    fn nice_graph_counts_match_dwave_networkx() {
        // dnx.pegasus_graph(m, nice_coordinates=True) has 24 (m-1)^2 nodes and, for
        // m = 2, 3, 4, 92 / 528 / 1324 edges (counts from ../shared/data/topology/README.md).
        for (m, expected_edges) in [(2, 92), (3, 528), (4, 1324)] {
            let p = Pegasus::new(m).unwrap();
            let graph = p.graph();
            let nice: BTreeSet<usize> = graph
                .nodes()
                .iter()
                .copied()
                .filter(|&q| p.linear_to_nice(q).is_ok())
                .collect();
            assert_eq!(nice.len(), 24 * (m - 1) * (m - 1), "m = {m}");
            let edges = graph
                .edges()
                .iter()
                .filter(|(a, b)| nice.contains(a) && nice.contains(b))
                .count();
            assert_eq!(edges, expected_edges, "m = {m}");
        }
    }

    #[test]
    fn each_nice_layer_holds_chimera_as_a_subgraph() {
        for m in [2, 3, 6, 16] {
            let p = Pegasus::new(m).unwrap();
            let graph = p.graph();
            let chimera = p.nice_chimera();
            let mut used = BTreeSet::new();
            for t in 0..3 {
                let map = p.chimera_embedding(t).unwrap();
                for &q in &map {
                    assert!(graph.contains_node(q), "m = {m}, t = {t}, qubit {q}");
                    assert!(used.insert(q), "layers overlap at {q}");
                }
                for (a, b) in chimera.edges() {
                    assert!(
                        graph.contains_edge(map[a], map[b]),
                        "m = {m}, t = {t}: ({a}, {b})"
                    );
                }
            }
        }
    }

    proptest! {
        #[test]
        fn coordinates_round_trip(m in 2usize..20, pick in any::<prop::sample::Index>()) {
            let p = Pegasus::new(m).unwrap();
            let q = pick.index(p.index_range());
            let c = p.coordinate(q).unwrap();
            prop_assert_eq!(p.linear(c).unwrap(), q);
            if let Ok(nice) = p.pegasus_to_nice(c) {
                prop_assert_eq!(p.nice_to_pegasus(nice).unwrap(), c);
            }
        }

        #[test]
        fn nice_coordinates_round_trip(m in 2usize..20, t in 0usize..3, y in 0usize..19, x in 0usize..19, u in 0usize..2, k in 0usize..4) {
            let p = Pegasus::new(m).unwrap();
            let nice = NiceCoord { t, y: y % (m - 1), x: x % (m - 1), u, k };
            let q = p.nice_to_linear(nice).unwrap();
            prop_assert_eq!(p.linear_to_nice(q).unwrap(), nice);
        }
    }
}
