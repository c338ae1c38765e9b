use super::{Chimera, ChimeraCoord, HardwareGraph, Topology};
use crate::error::{IsingError, Result};

/// The Zephyr lattice `zephyr(m, t)`, the graph of D-Wave's Advantage2 systems (`zephyr(12, 4)`
/// for Advantage2_system1), numbered as dwave-networkx numbers it.
///
/// Zephyr coordinates `(u, w, k, j, z)`: orientation `u` (0 vertical), perpendicular offset
/// `w < 2m + 1`, tile index `k < t`, shift `j < 2`, parallel offset `z < m`; linear index
/// `(((u (2m + 1) + w) t + k) 2 + j) m + z`. Every index below `4 t m (2m + 1)` is a qubit.
/// Couplers are external (`z` to `z + 1`), odd (`j = 0` to `j = 1` at `z` and `z - 1`) and
/// internal (between orientations, each qubit crossing `4 t` of the other orientation).
///
/// A Zephyr lattice holds `chimera(2m, 2m, t)` as a subgraph, its odd couplers serving as
/// Chimera's inter-cell couplers; [`Zephyr::chimera_embedding`] gives the mappings that
/// dwave-networkx's `zephyr_sublattice_mappings` yields for such a Chimera.
///
/// ```
/// use ising_model::topology::{Zephyr, ZephyrCoord};
/// let z2 = Zephyr::new(2, 4)?;
/// assert_eq!(z2.linear(ZephyrCoord { u: 0, w: 1, k: 2, j: 1, z: 0 })?, 26);
/// assert_eq!(z2.coordinate(137)?, ZephyrCoord { u: 1, w: 3, k: 2, j: 0, z: 1 });
/// assert_eq!(z2.graph().edges().len(), 1224);
/// # Ok::<(), ising_model::IsingError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Zephyr {
    m: usize,
    t: usize,
}

/// A Zephyr qubit's coordinate `(u, w, k, j, z)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ZephyrCoord {
    /// Orientation: 0 vertical, 1 horizontal.
    pub u: usize,
    /// Perpendicular offset, `< 2m + 1`.
    pub w: usize,
    /// Tile index, `< t`.
    pub k: usize,
    /// Shift, 0 or 1.
    pub j: usize,
    /// Parallel offset, `< m`.
    pub z: usize,
}

/// Where a Chimera lattice sits in a Zephyr lattice: dwave-networkx's offset
/// `(t, y, x, k0, k1)` of the tile-preserving sublattice mappings, without the `t`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ChimeraOffset {
    /// Rows of Chimera cells skipped, `<= 2m - rows`.
    pub y: usize,
    /// Columns of Chimera cells skipped, `<= 2m - columns`.
    pub x: usize,
    /// Shift of vertical qubits' tile index, `<= t`.
    pub k0: usize,
    /// Shift of horizontal qubits' tile index, `<= t`.
    pub k1: usize,
}

impl Zephyr {
    /// `zephyr(m, t)`; `m` and `t` must be at least 1 and the lattice at most 2^30 qubits.
    pub fn new(m: usize, t: usize) -> Result<Self> {
        for (field, value) in [("zephyr m", m), ("zephyr t", t)] {
            if value == 0 {
                return Err(IsingError::InvalidParameter {
                    field: field.into(),
                    requirement: "must be at least 1".into(),
                    value: value.to_string(),
                });
            }
        }
        let qubits = m
            .checked_mul(2 * m.min(1 << 20) + 1)
            .and_then(|q| q.checked_mul(4 * t.min(1 << 30)));
        if qubits.is_none_or(|q| q > 1 << 30) {
            return Err(IsingError::InvalidParameter {
                field: "zephyr m, t".into(),
                requirement: "must give at most 2^30 qubits (4 t m (2m + 1))".into(),
                value: format!("m = {m}, t = {t}"),
            });
        }
        Ok(Zephyr { m, t })
    }

    /// The grid size `m`.
    pub fn size(&self) -> usize {
        self.m
    }

    /// The tile size `t`.
    pub fn tile(&self) -> usize {
        self.t
    }

    /// Number of qubits, `4 t m (2m + 1)` (the linear indices are `0..num_qubits()`).
    pub fn num_qubits(&self) -> usize {
        4 * self.t * self.m * (2 * self.m + 1)
    }

    /// The linear index of a Zephyr coordinate.
    pub fn linear(&self, c: ZephyrCoord) -> Result<usize> {
        if c.u > 1 || c.w > 2 * self.m || c.k >= self.t || c.j > 1 || c.z >= self.m {
            return Err(IsingError::InvalidCoordinate {
                coordinate: format!("{c:?}"),
                graph: self.to_string(),
            });
        }
        Ok(self.linear_unchecked(c))
    }

    fn linear_unchecked(&self, c: ZephyrCoord) -> usize {
        (((c.u * (2 * self.m + 1) + c.w) * self.t + c.k) * 2 + c.j) * self.m + c.z
    }

    /// The Zephyr coordinate of a linear index below [`Zephyr::num_qubits`].
    pub fn coordinate(&self, q: usize) -> Result<ZephyrCoord> {
        if q >= self.num_qubits() {
            return Err(IsingError::InvalidCoordinate {
                coordinate: format!("qubit {q}"),
                graph: self.to_string(),
            });
        }
        let (rest, z) = (q / self.m, q % self.m);
        let (rest, j) = (rest / 2, rest % 2);
        let (rest, k) = (rest / self.t, rest % self.t);
        let (u, w) = (rest / (2 * self.m + 1), rest % (2 * self.m + 1));
        Ok(ZephyrCoord { u, w, k, j, z })
    }

    /// All couplers, `(a, b)` with `a < b`, sorted.
    pub fn edges(&self) -> Vec<(usize, usize)> {
        let mut edges = Vec::with_capacity(self.num_qubits() * 10);
        self.same_orientation_edges(&mut edges);
        self.internal_edges(&mut edges);
        edges.sort_unstable();
        edges.dedup();
        edges
    }

    /// External couplers (`z` to `z + 1`, same `j`) and odd couplers (`j = 0` at `z` to
    /// `j = 1` at `z` and at `z - 1`).
    fn same_orientation_edges(&self, edges: &mut Vec<(usize, usize)>) {
        let (m, t) = (self.m, self.t);
        let at = |u, w, k, j, z| self.linear_unchecked(ZephyrCoord { u, w, k, j, z });
        for u in 0..2 {
            for w in 0..=2 * m {
                for k in 0..t {
                    for z in 0..m {
                        for j in 0..2 {
                            if z + 1 < m {
                                edges.push((at(u, w, k, j, z), at(u, w, k, j, z + 1)));
                            }
                        }
                        let even = at(u, w, k, 0, z);
                        edges.push(ordered(even, at(u, w, k, 1, z)));
                        if z > 0 {
                            edges.push(ordered(even, at(u, w, k, 1, z - 1)));
                        }
                    }
                }
            }
        }
    }

    /// Couplers between a vertical qubit `(0, 2w + 1 + a(2i - 1), k, j, z)` and a horizontal
    /// qubit `(1, 2z + 1 + b(2j - 1), h, i, w)` for every `w, z < m`, `k, h < t` and
    /// `i, j, a, b` in `{0, 1}`.
    fn internal_edges(&self, edges: &mut Vec<(usize, usize)>) {
        let (m, t) = (self.m, self.t);
        let shifted = |centre: usize, on: usize, sign: usize| {
            // 2c + 1 + on (2 sign - 1): the centre line, or one step below or above it.
            match (on, sign) {
                (0, _) => 2 * centre + 1,
                (_, 0) => 2 * centre,
                _ => 2 * centre + 2,
            }
        };
        for w in 0..m {
            for z in 0..m {
                for (i, j, a, b) in
                    (0..16).map(|bits| (bits & 1, bits >> 1 & 1, bits >> 2 & 1, bits >> 3))
                {
                    for k in 0..t {
                        let vertical = self.linear_unchecked(ZephyrCoord {
                            u: 0,
                            w: shifted(w, a, i),
                            k,
                            j,
                            z,
                        });
                        for h in 0..t {
                            let horizontal = self.linear_unchecked(ZephyrCoord {
                                u: 1,
                                w: shifted(z, b, j),
                                k: h,
                                j: i,
                                z: w,
                            });
                            edges.push(ordered(vertical, horizontal));
                        }
                    }
                }
            }
        }
    }

    /// The ideal graph: every index below [`Zephyr::num_qubits`] and every coupler.
    pub fn graph(&self) -> HardwareGraph {
        HardwareGraph::from_sorted(
            Topology::Zephyr(*self),
            (0..self.num_qubits()).collect(),
            self.edges(),
        )
    }

    /// The largest Chimera lattice of the same tile that this lattice holds as a subgraph,
    /// `chimera(2m, 2m, t)`.
    pub fn chimera(&self) -> Chimera {
        Chimera {
            m: 2 * self.m,
            n: 2 * self.m,
            t: self.t,
        }
    }

    /// Every offset at which `chimera` (tile `t`, at most `2m x 2m` cells) sits in this
    /// lattice, in dwave-networkx's order (rows, columns, then the two tile shifts).
    pub fn chimera_offsets(&self, chimera: &Chimera) -> Result<Vec<ChimeraOffset>> {
        self.check_fits(chimera)?;
        let (rows, cols) = (2 * self.m - chimera.m, 2 * self.m - chimera.n);
        let mut offsets = Vec::new();
        for y in 0..=rows {
            for x in 0..=cols {
                for k0 in 0..=self.t {
                    for k1 in 0..=self.t {
                        offsets.push(ChimeraOffset { y, x, k0, k1 });
                    }
                }
            }
        }
        Ok(offsets)
    }

    /// The Zephyr qubit of each qubit of `chimera` placed at `offset`: entry `i` is the image
    /// of Chimera qubit `i` (see [`Zephyr::chimera_qubit`]). Every Chimera coupler lands on a
    /// Zephyr coupler.
    pub fn chimera_embedding(
        &self,
        chimera: &Chimera,
        offset: ChimeraOffset,
    ) -> Result<Vec<usize>> {
        (0..chimera.num_qubits())
            .map(|q| self.chimera_qubit(chimera, chimera.coordinate(q)?, offset))
            .collect()
    }

    /// The Zephyr qubit of Chimera qubit `c` of `chimera` placed at `offset`. Vertical
    /// `(y, x, 0, k)` goes to `(0, x + dw, k', y mod 2, y / 2)` and horizontal `(y, x, 1, k)` to
    /// `(1, y + dw, k', x mod 2, x / 2)`, with the offset added to the cell and
    /// `(dw, k') = divmod(k + k_shift, t)`, `k_shift` being `k0` or `k1` by orientation.
    pub fn chimera_qubit(
        &self,
        chimera: &Chimera,
        c: ChimeraCoord,
        offset: ChimeraOffset,
    ) -> Result<usize> {
        self.check_fits(chimera)?;
        if offset.y + chimera.m > 2 * self.m
            || offset.x + chimera.n > 2 * self.m
            || offset.k0 > self.t
            || offset.k1 > self.t
        {
            return Err(IsingError::InvalidParameter {
                field: "chimera offset".into(),
                requirement: format!("must keep {chimera} inside {self}"),
                value: format!("{offset:?}"),
            });
        }
        chimera.linear(c)?;
        let (y, x) = (c.row + offset.y, c.col + offset.x);
        // A vertical qubit's line is its column, its run along the rows; a horizontal one's
        // the other way round.
        let (across, along, shift) = if c.u == 0 {
            (x, y, offset.k0)
        } else {
            (y, x, offset.k1)
        };
        let shifted = c.k + shift;
        self.linear(ZephyrCoord {
            u: c.u,
            w: across + shifted / self.t,
            k: shifted % self.t,
            j: along % 2,
            z: along / 2,
        })
    }

    fn check_fits(&self, chimera: &Chimera) -> Result<()> {
        if chimera.t != self.t || chimera.m > 2 * self.m || chimera.n > 2 * self.m {
            return Err(IsingError::InvalidParameter {
                field: "chimera lattice".into(),
                requirement: format!(
                    "must have tile {} and at most {} x {} cells to sit in {self}",
                    self.t,
                    2 * self.m,
                    2 * self.m
                ),
                value: chimera.to_string(),
            });
        }
        Ok(())
    }
}

fn ordered(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

impl std::fmt::Display for Zephyr {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "zephyr({}, {})", self.m, self.t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn counts_follow_the_lattice_formulas() {
        // External 2 (2m+1) t 2 (m-1), odd 2 (2m+1) t (2m-1), internal 16 m^2 t^2.
        for (m, t) in [(1, 1), (1, 4), (2, 4), (3, 2), (5, 3)] {
            let z = Zephyr::new(m, t).unwrap();
            let expected = 4 * (2 * m + 1) * t * (m - 1)
                + 2 * (2 * m + 1) * t * (2 * m - 1)
                + 16 * m * m * t * t;
            assert_eq!(z.edges().len(), expected, "{z}");
            assert_eq!(z.graph().nodes().len(), 4 * t * m * (2 * m + 1));
        }
    }

    #[test]
    fn bad_sizes_and_coordinates_are_refused() {
        assert!(Zephyr::new(0, 4).is_err());
        assert!(Zephyr::new(2, 0).is_err());
        assert!(Zephyr::new(usize::MAX, 4).is_err());
        let z = Zephyr::new(2, 4).unwrap();
        assert!(z.coordinate(160).is_err());
        let c = ZephyrCoord {
            u: 0,
            w: 5,
            k: 0,
            j: 0,
            z: 0,
        };
        assert!(z.linear(c).is_err());
        let too_wide = Chimera::new(2, 5, 4).unwrap();
        assert!(z.chimera_offsets(&too_wide).is_err());
        let other_tile = Chimera::new(2, 2, 2).unwrap();
        assert!(
            z.chimera_embedding(
                &other_tile,
                ChimeraOffset {
                    y: 0,
                    x: 0,
                    k0: 0,
                    k1: 0
                }
            )
            .is_err()
        );
        let c22 = Chimera::new(2, 2, 4).unwrap();
        let outside = ChimeraOffset {
            y: 3,
            x: 0,
            k0: 0,
            k1: 0,
        };
        assert!(z.chimera_embedding(&c22, outside).is_err());
    }

    #[test]
    fn every_offset_places_chimera_as_a_subgraph() {
        for (m, t, rows, cols) in [(1, 4, 2, 2), (2, 4, 2, 3), (3, 2, 6, 6), (2, 3, 1, 4)] {
            let z = Zephyr::new(m, t).unwrap();
            let graph = z.graph();
            let chimera = Chimera::new(rows, cols, t).unwrap();
            for offset in z.chimera_offsets(&chimera).unwrap() {
                let map = z.chimera_embedding(&chimera, offset).unwrap();
                let distinct: std::collections::BTreeSet<_> = map.iter().collect();
                assert_eq!(distinct.len(), map.len(), "{z} {offset:?}");
                for (a, b) in chimera.edges() {
                    assert!(
                        graph.contains_edge(map[a], map[b]),
                        "{z} {offset:?}: ({a}, {b})"
                    );
                }
            }
        }
    }

    proptest! {
        #[test]
        fn coordinates_round_trip(m in 1usize..20, t in 1usize..9, pick in any::<prop::sample::Index>()) {
            let z = Zephyr::new(m, t).unwrap();
            let q = pick.index(z.num_qubits());
            prop_assert_eq!(z.linear(z.coordinate(q).unwrap()).unwrap(), q);
        }
    }
}
