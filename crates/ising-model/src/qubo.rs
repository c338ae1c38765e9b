//! Quadratic unconstrained binary optimisation (QUBO) problems and their exact relation to Ising.

use serde::{Deserialize, Serialize};

use crate::error::{IsingError, Result, finite};
use crate::ising::Ising;

/// A QUBO problem `E(x) = offset + sum_i Q_ii x_i + sum_{i<j} Q_ij x_i x_j`, `x_i` in {0, 1}.
///
/// Related to [`Ising`] by `x = (s + 1) / 2`; both directions carry the constant offset, so a
/// configuration has the same energy in either form.
///
/// ```
/// use ising_model::{Ising, Qubo};
/// let qubo = Qubo::new(vec![1.0, -2.0], [(0, 1, 4.0)])?;
/// let ising = qubo.to_ising()?;
/// // x = (1, 0) is s = (+1, -1)
/// assert_eq!(qubo.energy(&[1, 0])?, ising.energy(&[1, -1])?);
/// # Ok::<(), ising_model::IsingError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Qubo {
    linear: Vec<f64>,
    quadratic: Vec<(usize, usize, f64)>,
    offset: f64,
}

impl Qubo {
    /// Builds a QUBO from its diagonal `Q_ii` and off-diagonal terms `(i, j, Q_ij)`, validated as
    /// [`Ising::new`] validates couplings (duplicates and self-pairs rejected).
    pub fn new(
        linear: Vec<f64>,
        quadratic: impl IntoIterator<Item = (usize, usize, f64)>,
    ) -> Result<Self> {
        // The Ising constructor performs exactly the checks a QUBO needs.
        let checked = Ising::new(linear, quadratic).map_err(rename_for_qubo)?;
        Ok(Qubo {
            quadratic: checked
                .couplings()
                .iter()
                .map(|c| (c.i, c.j, c.value))
                .collect(),
            linear: checked.h().to_vec(),
            offset: 0.0,
        })
    }

    /// Sets the constant offset.
    pub fn with_offset(mut self, offset: f64) -> Result<Self> {
        self.offset = finite(|| "offset".to_owned(), offset)?;
        Ok(self)
    }

    /// Number of binary variables.
    pub fn num_variables(&self) -> usize {
        self.linear.len()
    }

    /// The diagonal `Q_ii`.
    pub fn linear(&self) -> &[f64] {
        &self.linear
    }

    /// Off-diagonal terms `(i, j, Q_ij)` with `i < j`, sorted.
    pub fn quadratic(&self) -> &[(usize, usize, f64)] {
        &self.quadratic
    }

    /// The constant offset.
    pub fn offset(&self) -> f64 {
        self.offset
    }

    /// The energy of a binary configuration (each entry 0 or 1).
    pub fn energy(&self, x: &[u8]) -> Result<f64> {
        if x.len() != self.linear.len() {
            return Err(IsingError::LengthMismatch {
                what: "x".into(),
                got: x.len(),
                expected: self.linear.len(),
            });
        }
        if let Some(index) = x.iter().position(|&b| b > 1) {
            return Err(IsingError::InvalidParameter {
                field: format!("x[{index}]"),
                requirement: "must be 0 or 1".into(),
                value: x[index].to_string(),
            });
        }
        let linear: f64 = self
            .linear
            .iter()
            .zip(x)
            .map(|(&q, &b)| q * f64::from(b))
            .sum();
        let quadratic: f64 = self
            .quadratic
            .iter()
            .map(|&(i, j, q)| q * f64::from(x[i] * x[j]))
            .sum();
        Ok(self.offset + linear + quadratic)
    }

    /// The equivalent Ising problem under `x = (s + 1) / 2`:
    /// `J_ij = Q_ij / 4`, `h_i = Q_ii / 2 + sum_j Q_ij / 4`,
    /// `offset' = offset + sum_i Q_ii / 2 + sum_{i<j} Q_ij / 4`.
    pub fn to_ising(&self) -> Result<Ising> {
        let mut h: Vec<f64> = self.linear.iter().map(|q| q / 2.0).collect();
        let mut offset = self.offset + self.linear.iter().sum::<f64>() / 2.0;
        for &(i, j, q) in &self.quadratic {
            h[i] += q / 4.0;
            h[j] += q / 4.0;
            offset += q / 4.0;
        }
        let couplings = self.quadratic.iter().map(|&(i, j, q)| (i, j, q / 4.0));
        Ising::new(h, couplings)?.with_offset(offset)
    }
}

impl Ising {
    /// The equivalent QUBO under `s = 2x - 1`:
    /// `Q_ij = 4 J_ij`, `Q_ii = 2 h_i - 2 sum_j J_ij`, `offset' = offset - sum_i h_i + sum J_ij`.
    pub fn to_qubo(&self) -> Result<Qubo> {
        let mut linear: Vec<f64> = self.h().iter().map(|h| 2.0 * h).collect();
        let mut offset = self.offset() - self.h().iter().sum::<f64>();
        for c in self.couplings() {
            linear[c.i] -= 2.0 * c.value;
            linear[c.j] -= 2.0 * c.value;
            offset += c.value;
        }
        let quadratic = self.couplings().iter().map(|c| (c.i, c.j, 4.0 * c.value));
        Qubo::new(linear, quadratic)?.with_offset(offset)
    }
}

fn rename_for_qubo(err: IsingError) -> IsingError {
    match err {
        IsingError::NonFinite { field, value } => IsingError::NonFinite {
            field: field.replacen("h[", "Q[", 1).replacen("J[", "Q[", 1),
            value,
        },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ising::tests::random_problem;
    use proptest::prelude::*;

    fn binary(spins: &[i8]) -> Vec<u8> {
        spins.iter().map(|&s| u8::from(s > 0)).collect()
    }

    #[test]
    fn bad_qubo_entries_are_named_as_qubo_entries() {
        let err = Qubo::new(vec![0.0, f64::NAN], []).unwrap_err();
        assert!(err.to_string().contains("Q[1]"), "{err}");
        let err = Qubo::new(vec![1.0], []).unwrap().energy(&[2]).unwrap_err();
        assert!(err.to_string().contains("x[0]"), "{err}");
    }

    #[test]
    fn dyadic_round_trip_is_bit_exact() {
        // Multiples of 1/8 of moderate size: every product and sum above is exact in f64,
        // so the round trip must reproduce every coefficient bit for bit.
        let ising = Ising::new(
            vec![0.125, -1.5, 3.0],
            [(0, 1, 0.25), (1, 2, -2.0), (0, 2, 1.0)],
        )
        .unwrap()
        .with_offset(-0.5)
        .unwrap();
        let back = ising.to_qubo().unwrap().to_ising().unwrap();
        assert_eq!(back, ising);
        let qubo = Qubo::new(vec![1.0, -2.0, 0.5], [(0, 2, 4.0), (1, 2, -8.0)]).unwrap();
        assert_eq!(qubo.to_ising().unwrap().to_qubo().unwrap(), qubo);
    }

    proptest! {
        #[test]
        fn energies_agree_in_both_forms((ising, spins) in random_problem(), offset in -5.0f64..5.0) {
            let ising = ising.with_offset(offset).unwrap();
            let qubo = ising.to_qubo().unwrap();
            let e_ising = ising.energy(&spins).unwrap();
            let e_qubo = qubo.energy(&binary(&spins)).unwrap();
            // The two sums differ only by rounding: a few ulps of the largest partial sum,
            // which is below 2 * (|offset| + sum|h| + sum|J|) * 4 <= 1e3 here.
            prop_assert!((e_ising - e_qubo).abs() < 1e-10, "{e_ising} vs {e_qubo}");
            let back = qubo.to_ising().unwrap();
            prop_assert_eq!(back.couplings().len(), ising.couplings().len());
            for (a, b) in back.h().iter().zip(ising.h()) {
                prop_assert!((a - b).abs() < 1e-12);
            }
            for (a, b) in back.couplings().iter().zip(ising.couplings()) {
                prop_assert_eq!((a.i, a.j, a.value), (b.i, b.j, b.value));
            }
            prop_assert!((back.offset() - ising.offset()).abs() < 1e-10);
        }
    }
}
