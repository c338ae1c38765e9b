//! The classical Ising problem: linear biases, pair couplings, a constant offset.

use serde::{Deserialize, Serialize};

use crate::error::{IsingError, Result, finite};

/// One coupling `J_ij` between spins `i < j`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Coupling {
    /// The smaller spin index.
    pub i: usize,
    /// The larger spin index.
    pub j: usize,
    /// The coupling strength `J_ij`.
    pub value: f64,
}

/// An Ising problem in D-Wave's sign convention,
/// `E(s) = offset + sum_i h_i s_i + sum_{i<j} J_ij s_i s_j` with `s_i` in {-1, +1}.
///
/// Each coupling is stored once, for its pair `i < j`, in [`Ising::couplings`] (sorted by
/// `(i, j)`); a compressed-sparse-row adjacency built at construction gives every spin its
/// neighbours, so local fields cost the spin's degree, not the number of couplings.
///
/// Construction validates everything: non-finite values, indices out of range, self-couplings and
/// duplicate pairs are errors. Duplicates are **rejected**, not merged, because a pair given
/// twice is almost always a bug in the caller's bookkeeping (sum them first if you mean it).
///
/// ```
/// use ising_model::Ising;
/// let ising = Ising::new(vec![0.5, -1.0], [(0, 1, -2.0)])?;
/// assert_eq!(ising.energy(&[1, 1])?, 0.5 - 1.0 - 2.0);
/// assert_eq!(ising.flip_delta(&[1, 1], 0)?, ising.energy(&[-1, 1])? - ising.energy(&[1, 1])?);
/// # Ok::<(), ising_model::IsingError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "IsingData", into = "IsingData")]
pub struct Ising {
    h: Vec<f64>,
    couplings: Vec<Coupling>,
    offset: f64,
    /// CSR: the neighbours of spin `i` are `neighbour[row_start[i]..row_start[i + 1]]`.
    row_start: Vec<usize>,
    neighbour: Vec<usize>,
    /// For each CSR entry, the index of its coupling in `couplings`.
    coupling_of: Vec<usize>,
}

/// The serialised form of an [`Ising`]: what a config or result file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IsingData {
    /// Linear biases, one per spin.
    pub h: Vec<f64>,
    /// Couplings as `(i, j, J_ij)`.
    #[serde(default)]
    pub couplings: Vec<(usize, usize, f64)>,
    /// Constant energy offset.
    #[serde(default)]
    pub offset: f64,
}

impl TryFrom<IsingData> for Ising {
    type Error = IsingError;
    fn try_from(data: IsingData) -> Result<Self> {
        Ising::new(data.h, data.couplings)?.with_offset(data.offset)
    }
}

impl From<Ising> for IsingData {
    fn from(ising: Ising) -> Self {
        IsingData {
            couplings: ising
                .couplings
                .iter()
                .map(|c| (c.i, c.j, c.value))
                .collect(),
            h: ising.h,
            offset: ising.offset,
        }
    }
}

/// `sum |h_i| + sum |J_ij|`: a bound on `|E(s)|` for every spin state.
fn magnitude(h: &[f64], couplings: &[Coupling]) -> f64 {
    h.iter().map(|v| v.abs()).sum::<f64>() + couplings.iter().map(|c| c.value.abs()).sum::<f64>()
}

impl Ising {
    /// Builds a problem from its linear biases (one per spin, which fixes the number of spins)
    /// and couplings `(i, j, J_ij)` in either index order.
    pub fn new(
        h: Vec<f64>,
        couplings: impl IntoIterator<Item = (usize, usize, f64)>,
    ) -> Result<Self> {
        for (i, &value) in h.iter().enumerate() {
            finite(|| format!("h[{i}]"), value)?;
        }
        let n = h.len();
        let mut list = Vec::new();
        for (a, b, value) in couplings {
            for index in [a, b] {
                if index >= n {
                    return Err(IsingError::IndexOutOfRange {
                        field: format!("J[{a}, {b}]"),
                        index,
                        len: n,
                    });
                }
            }
            if a == b {
                return Err(IsingError::SelfCoupling { index: a });
            }
            finite(|| format!("J[{a}, {b}]"), value)?;
            let (i, j) = if a < b { (a, b) } else { (b, a) };
            list.push(Coupling { i, j, value });
        }
        list.sort_by_key(|c| (c.i, c.j));
        if let Some(w) = list
            .windows(2)
            .find(|w| (w[0].i, w[0].j) == (w[1].i, w[1].j))
        {
            return Err(IsingError::DuplicateCoupling {
                i: w[0].i,
                j: w[0].j,
            });
        }
        // Every energy is bounded by the sum of magnitudes, every energy change (a flip's is
        // twice the spin's field) by twice it: both stay finite.
        let bound = magnitude(&h, &list);
        if !(2.0 * bound).is_finite() {
            return Err(IsingError::InvalidParameter {
                field: "h and J".into(),
                requirement: "must have a sum of magnitudes below f64::MAX / 2 (it bounds every \
                              energy, twice it every energy change; beyond, they would be \
                              infinite)"
                    .into(),
                value: format!("{bound:e}"),
            });
        }
        Ok(Self::from_sorted(h, list))
    }

    /// Builds the CSR adjacency of validated, sorted, duplicate-free couplings.
    fn from_sorted(h: Vec<f64>, couplings: Vec<Coupling>) -> Self {
        let n = h.len();
        let mut row_start = vec![0usize; n + 1];
        for c in &couplings {
            row_start[c.i + 1] += 1;
            row_start[c.j + 1] += 1;
        }
        for i in 0..n {
            row_start[i + 1] += row_start[i];
        }
        let mut fill = row_start.clone();
        let mut neighbour = vec![0usize; 2 * couplings.len()];
        let mut coupling_of = vec![0usize; 2 * couplings.len()];
        for (e, c) in couplings.iter().enumerate() {
            for (from, to) in [(c.i, c.j), (c.j, c.i)] {
                neighbour[fill[from]] = to;
                coupling_of[fill[from]] = e;
                fill[from] += 1;
            }
        }
        Ising {
            h,
            couplings,
            offset: 0.0,
            row_start,
            neighbour,
            coupling_of,
        }
    }

    /// Sets the constant energy offset (it shifts every energy, changes no distribution).
    pub fn with_offset(mut self, offset: f64) -> Result<Self> {
        finite(|| "offset".to_owned(), offset)?;
        let bound = magnitude(&self.h, &self.couplings) + offset.abs();
        if !bound.is_finite() {
            return Err(IsingError::InvalidParameter {
                field: "offset".into(),
                requirement: "must keep the sum of magnitudes of h, J and the offset finite".into(),
                value: offset.to_string(),
            });
        }
        self.offset = offset;
        Ok(self)
    }

    /// The problem with every bias, coupling and the offset negated: `-E(s)` for every state,
    /// on the same graph (nothing to validate or sort again: negation keeps every value finite
    /// and every bound as it was).
    pub fn negated(&self) -> Ising {
        Ising {
            h: self.h.iter().map(|h| -h).collect(),
            couplings: self
                .couplings
                .iter()
                .map(|c| Coupling {
                    value: -c.value,
                    ..*c
                })
                .collect(),
            offset: -self.offset,
            row_start: self.row_start.clone(),
            neighbour: self.neighbour.clone(),
            coupling_of: self.coupling_of.clone(),
        }
    }

    /// Number of spins.
    pub fn num_spins(&self) -> usize {
        self.h.len()
    }

    /// Linear biases `h`, one per spin.
    pub fn h(&self) -> &[f64] {
        &self.h
    }

    /// Couplings, once per pair `i < j`, sorted by `(i, j)`.
    pub fn couplings(&self) -> &[Coupling] {
        &self.couplings
    }

    /// Constant energy offset.
    pub fn offset(&self) -> f64 {
        self.offset
    }

    /// `J_ij` if the pair is coupled (either index order), else `None`.
    pub fn coupling(&self, i: usize, j: usize) -> Option<f64> {
        let (i, j) = if i < j { (i, j) } else { (j, i) };
        self.couplings
            .binary_search_by_key(&(i, j), |c| (c.i, c.j))
            .ok()
            .map(|e| self.couplings[e].value)
    }

    /// The neighbours of spin `i` with their couplings, as `(j, J_ij)`.
    ///
    /// # Panics
    /// If `i >= self.num_spins()`.
    pub fn neighbours(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let range = self.row_start[i]..self.row_start[i + 1];
        self.neighbour[range.clone()]
            .iter()
            .zip(&self.coupling_of[range])
            .map(|(&j, &e)| (j, self.couplings[e].value))
    }

    /// Number of couplings of spin `i`.
    ///
    /// # Panics
    /// If `i >= self.num_spins()`.
    pub fn degree(&self, i: usize) -> usize {
        self.row_start[i + 1] - self.row_start[i]
    }

    /// Checks that `spins` has one entry per spin, each -1 or +1.
    pub fn check_spins(&self, spins: &[i8]) -> Result<()> {
        check_spin_vector("spins", spins, self.num_spins())
    }

    /// The energy `E(s)` of a spin configuration.
    pub fn energy(&self, spins: &[i8]) -> Result<f64> {
        self.check_spins(spins)?;
        Ok(self.energy_unchecked(spins))
    }

    /// The local field `h_i + sum_j J_ij s_j` on spin `i`.
    pub fn local_field(&self, spins: &[i8], i: usize) -> Result<f64> {
        self.check_spins(spins)?;
        self.check_index("spin", i)?;
        Ok(self.local_field_unchecked(spins, i))
    }

    /// The energy change `E(s with s_i flipped) - E(s) = -2 s_i (h_i + sum_j J_ij s_j)`.
    pub fn flip_delta(&self, spins: &[i8], i: usize) -> Result<f64> {
        let field = self.local_field(spins, i)?;
        Ok(-2.0 * f64::from(spins[i]) * field)
    }

    pub(crate) fn check_index(&self, field: &str, index: usize) -> Result<()> {
        if index < self.num_spins() {
            Ok(())
        } else {
            Err(IsingError::IndexOutOfRange {
                field: field.to_owned(),
                index,
                len: self.num_spins(),
            })
        }
    }

    /// `E(s)` of a configuration already checked by [`Ising::check_spins`].
    pub(crate) fn energy_unchecked(&self, spins: &[i8]) -> f64 {
        let linear: f64 = self
            .h
            .iter()
            .zip(spins)
            .map(|(&h, &s)| h * f64::from(s))
            .sum();
        let quadratic: f64 = self
            .couplings
            .iter()
            .map(|c| c.value * f64::from(spins[c.i] * spins[c.j]))
            .sum();
        self.offset + linear + quadratic
    }

    pub(crate) fn local_field_unchecked(&self, spins: &[i8], i: usize) -> f64 {
        self.h[i]
            + self
                .neighbours(i)
                .map(|(j, value)| value * f64::from(spins[j]))
                .sum::<f64>()
    }
}

/// Checks a vector of `expected` spins, each -1 or +1, naming it `what` in the error.
pub(crate) fn check_spin_vector(what: &str, spins: &[i8], expected: usize) -> Result<()> {
    if spins.len() != expected {
        return Err(IsingError::LengthMismatch {
            what: what.to_owned(),
            got: spins.len(),
            expected,
        });
    }
    match spins.iter().position(|&s| s != 1 && s != -1) {
        Some(index) => Err(IsingError::InvalidSpin {
            index,
            value: spins[index],
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn rejects_bad_construction_naming_the_culprit() {
        let err = Ising::new(vec![0.0, f64::NAN], []).unwrap_err();
        assert!(err.to_string().contains("h[1]"), "{err}");
        let err = Ising::new(vec![0.0; 2], [(0, 2, 1.0)]).unwrap_err();
        assert_eq!(
            err,
            IsingError::IndexOutOfRange {
                field: "J[0, 2]".into(),
                index: 2,
                len: 2
            }
        );
        assert_eq!(
            Ising::new(vec![0.0; 2], [(1, 1, 1.0)]).unwrap_err(),
            IsingError::SelfCoupling { index: 1 }
        );
        assert_eq!(
            Ising::new(vec![0.0; 3], [(0, 1, 1.0), (2, 0, 1.0), (1, 0, 0.5)]).unwrap_err(),
            IsingError::DuplicateCoupling { i: 0, j: 1 }
        );
        let err = Ising::new(vec![0.0; 2], [(0, 1, f64::INFINITY)]).unwrap_err();
        assert!(err.to_string().contains("J[0, 1]"), "{err}");
        let err = Ising::new(vec![0.0; 2], [])
            .unwrap()
            .with_offset(f64::NAN)
            .unwrap_err();
        assert!(err.to_string().contains("offset"), "{err}");
        // Each value finite, their sum not: energies of +-inf are refused, not computed.
        let err = Ising::new(vec![1.7e308, 0.0], [(0, 1, 1.7e308)]).unwrap_err();
        assert!(err.to_string().contains("h and J"), "{err}");
        let err = Ising::new(vec![8e307, 0.0], [])
            .unwrap()
            .with_offset(1.7e308)
            .unwrap_err();
        assert!(err.to_string().contains("offset"), "{err}");
        // A finite sum whose double is not: a flip's energy change (twice the spin's field)
        // would overflow.
        let err = Ising::new(vec![8e307, 0.0], [(0, 1, 8e307)]).unwrap_err();
        assert!(err.to_string().contains("f64::MAX / 2"), "{err}");
        let big = Ising::new(vec![4e307, 0.0], [(0, 1, 4e307)]).unwrap();
        assert!(big.energy(&[1, 1]).unwrap().is_finite());
        assert!(big.flip_delta(&[1, 1], 0).unwrap().is_finite());
    }

    #[test]
    fn rejects_bad_spin_vectors() {
        let ising = Ising::new(vec![1.0, 2.0], [(0, 1, 1.0)]).unwrap();
        assert!(matches!(
            ising.energy(&[1]),
            Err(IsingError::LengthMismatch {
                got: 1,
                expected: 2,
                ..
            })
        ));
        assert_eq!(
            ising.energy(&[1, 0]),
            Err(IsingError::InvalidSpin { index: 1, value: 0 })
        );
        assert!(matches!(
            ising.flip_delta(&[1, 1], 2),
            Err(IsingError::IndexOutOfRange { .. })
        ));
    }

    #[test]
    fn energy_by_hand() {
        let ising = Ising::new(vec![1.0, -0.5, 0.25], [(2, 0, 2.0), (0, 1, -1.0)])
            .unwrap()
            .with_offset(3.0)
            .unwrap();
        // s = (+1, -1, -1): 3 + (1 + 0.5 - 0.25) + (2 * -1 + -1 * -1) = 3.25
        assert_eq!(ising.energy(&[1, -1, -1]).unwrap(), 3.25);
        assert_eq!(ising.coupling(0, 2), Some(2.0));
        assert_eq!(ising.coupling(2, 0), Some(2.0));
        assert_eq!(ising.coupling(1, 2), None);
        assert_eq!(ising.degree(0), 2);
        let mut n0: Vec<_> = ising.neighbours(0).collect();
        n0.sort_by_key(|&(j, _)| j);
        assert_eq!(n0, vec![(1, -1.0), (2, 2.0)]);
    }

    #[test]
    fn serde_round_trip_validates() {
        let ising = Ising::new(vec![1.0, -0.5], [(0, 1, 0.75)])
            .unwrap()
            .with_offset(2.0)
            .unwrap();
        let json = serde_json::to_string(&ising).unwrap();
        assert_eq!(
            json,
            r#"{"h":[1.0,-0.5],"couplings":[[0,1,0.75]],"offset":2.0}"#
        );
        let back: Ising = serde_json::from_str(&json).unwrap();
        assert_eq!(back, ising);
        let err =
            serde_json::from_str::<Ising>(r#"{"h":[0.0],"couplings":[[0,0,1.0]]}"#).unwrap_err();
        assert!(err.to_string().contains("J[0, 0]"), "{err}");
        let err = serde_json::from_str::<Ising>(r#"{"h":[0.0],"bias":1}"#).unwrap_err();
        assert!(err.to_string().contains("bias"), "{err}");
    }

    pub(crate) fn random_problem() -> impl Strategy<Value = (Ising, Vec<i8>)> {
        (1usize..12).prop_flat_map(|n| {
            let h = proptest::collection::vec(-2.0f64..2.0, n);
            let pairs = proptest::collection::btree_map(
                (0..n, 0..n)
                    .prop_filter("distinct", |(a, b)| a != b)
                    .prop_map(|(a, b)| (a.min(b), a.max(b))),
                -2.0f64..2.0,
                0..(n * (n - 1) / 2 + 1),
            );
            let spins = proptest::collection::vec(prop_oneof![Just(-1i8), Just(1i8)], n);
            (h, pairs, spins).prop_map(|(h, pairs, spins)| {
                let couplings = pairs.into_iter().map(|((i, j), v)| (i, j, v));
                (Ising::new(h, couplings).unwrap(), spins)
            })
        })
    }

    proptest! {
        #[test]
        fn flip_delta_matches_recomputation((ising, spins) in random_problem(), pick in any::<prop::sample::Index>()) {
            let i = pick.index(ising.num_spins());
            let mut flipped = spins.clone();
            flipped[i] = -flipped[i];
            let expected = ising.energy(&flipped).unwrap() - ising.energy(&spins).unwrap();
            let delta = ising.flip_delta(&spins, i).unwrap();
            prop_assert!((delta - expected).abs() <= 1e-12 * (1.0 + expected.abs()), "{delta} vs {expected}");
        }

        #[test]
        fn csr_lists_every_coupling_twice((ising, _spins) in random_problem()) {
            let mut seen = Vec::new();
            for i in 0..ising.num_spins() {
                for (j, v) in ising.neighbours(i) {
                    prop_assert_eq!(ising.coupling(i, j), Some(v));
                    if i < j { seen.push((i, j, v)); }
                }
            }
            let listed: Vec<_> = ising.couplings().iter().map(|c| (c.i, c.j, c.value)).collect();
            prop_assert_eq!(seen, listed);
        }

        #[test]
        fn the_negated_problem_is_the_problem_built_from_negated_values(
            (ising, spins) in random_problem(),
            offset in -5.0f64..5.0,
        ) {
            let ising = ising.with_offset(offset).unwrap();
            let h = ising.h().iter().map(|h| -h).collect();
            let couplings = ising.couplings().iter().map(|c| (c.i, c.j, -c.value));
            let built = Ising::new(h, couplings).unwrap().with_offset(-offset).unwrap();
            let negated = ising.negated();
            prop_assert_eq!(&negated, &built);
            prop_assert_eq!(negated.energy(&spins).unwrap(), -ising.energy(&spins).unwrap());
        }
    }
}
