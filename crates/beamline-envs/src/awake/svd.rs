//! The classical baseline: SVD (pseudo-inverse) trajectory correction.

use faer::Mat;

use super::env::Awake;
use super::optics::ResponseMatrix;
use crate::env::Action;
use crate::error::{EnvError, Result};

/// The correction `k = -R^+ x` from the pseudo-inverse of a response matrix, with singular
/// values below `rcond * s_max` dropped.
#[derive(Debug, Clone)]
pub struct SvdCorrector {
    inverse: Vec<Vec<f64>>,
    singular_values: Vec<f64>,
}

impl SvdCorrector {
    /// Builds the pseudo-inverse; `rcond = 0` keeps every non-zero singular value.
    pub fn new(response: &ResponseMatrix, rcond: f64) -> Result<Self> {
        let r = Mat::<f64>::from_fn(response.rows(), response.cols(), |i, j| response.get(i, j));
        let svd = r
            .thin_svd()
            .map_err(|_| EnvError::NoConvergence("SVD of the response matrix"))?;
        let (u, v) = (svd.U(), svd.V());
        let s: Vec<f64> = (0..u.ncols()).map(|k| svd.S()[k]).collect();
        let largest = s.iter().copied().fold(0.0, f64::max);
        let mut inverse = vec![vec![0.0; response.rows()]; response.cols()];
        for (k, &sk) in s.iter().enumerate() {
            if sk <= rcond * largest || sk == 0.0 {
                continue;
            }
            for (j, row) in inverse.iter_mut().enumerate() {
                for (i, value) in row.iter_mut().enumerate() {
                    *value += v[(j, k)] * u[(i, k)] / sk;
                }
            }
        }
        Ok(SvdCorrector {
            inverse,
            singular_values: s,
        })
    }

    /// The singular values, largest first.
    pub fn singular_values(&self) -> &[f64] {
        &self.singular_values
    }

    /// The kicks (rad) that cancel a trajectory (m).
    pub fn correct(&self, trajectory: &[f64]) -> Vec<f64> {
        self.inverse
            .iter()
            .map(|row| -row.iter().zip(trajectory).map(|(a, x)| a * x).sum::<f64>())
            .collect()
    }

    /// The correction of an environment's observation as a normalised action, clipped to
    /// [-1, 1].
    pub fn action(&self, env: &Awake, observation: &[f64]) -> Action {
        let readings: Vec<f64> = observation
            .iter()
            .map(|o| o * env.observation_scale_m())
            .collect();
        Action::Continuous(
            self.correct(&readings)
                .iter()
                .map(|k| (k / env.max_kick_rad()).clamp(-1.0, 1.0))
                .collect(),
        )
    }
}
