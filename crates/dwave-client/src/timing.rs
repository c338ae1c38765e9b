//! QPU access time: the timing model hardware solvers publish in their `problem_timing_data`
//! property (version 1.0.x), and the `timing` fields of an answer.
//!
//! The model, as D-Wave's documentation gives it for forward anneals: programming time =
//! `typical_programming_time` + programming thermalization; per read = annealing time + readout
//! time + `qpu_delay_time_per_sample` + max(readout thermalization, decorrelation time), where
//! the readout time is a piecewise-linear function of the number of qubits the problem uses (in
//! log-log or linear coordinates) and the decorrelation time (when intersample correlation is
//! reduced) grows linearly with the annealing time; QPU access time = programming time + reads
//! x per-read time. All times in microseconds. The local server fills answers' `timing` with
//! this model, so QPU-time accounting is testable offline with the numbers a QPU would report.
//!
//! ```
//! use dwave_client::timing::{ProblemTimingData, TimingRequest};
//! let model = ProblemTimingData::advantage_4_1();
//! let timing = model.estimate(&TimingRequest::new(100, 10))?;
//! // About 15 ms of programming, and 10 reads of about 193 us (a 153 us readout).
//! assert!((timing.qpu_access_time - 17_003.8).abs() < 0.1);
//! # Ok::<(), dwave_client::timing::TimingError>(())
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// What a timing estimate can fail with.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum TimingError {
    /// A model version this code does not implement.
    #[error("problem_timing_data version {0:?}: only 1.0.x is supported")]
    Version(String),
    /// A readout model other than `pwl_log_log` and `pwl_linear`.
    #[error("problem_timing_data readout_time_model {0:?}: not pwl_log_log or pwl_linear")]
    ReadoutModel(String),
    /// Readout parameters that are not an even number of finite values, x increasing.
    #[error("problem_timing_data readout_time_model_parameters: {0}")]
    ReadoutParameters(String),
    /// A request value out of range.
    #[error("timing request: {field} = {value}: {why}")]
    Request {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What is wrong.
        why: &'static str,
    },
}

/// A solver's `problem_timing_data` property (unknown fields are kept aside, not refused: SAPI
/// may add some).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProblemTimingData {
    /// Model version (`1.0.0`).
    pub version: String,
    /// Programming time, us.
    pub typical_programming_time: f64,
    /// Extra programming time of a reverse anneal that reinitialises its state, us.
    pub reverse_annealing_with_reinit_prog_time_delta: f64,
    /// Extra programming time of a reverse anneal that keeps its state, us.
    pub reverse_annealing_without_reinit_prog_time_delta: f64,
    /// Default programming thermalization, us.
    pub default_programming_thermalization: f64,
    /// Default annealing time, us.
    pub default_annealing_time: f64,
    /// `pwl_log_log` or `pwl_linear`.
    pub readout_time_model: String,
    /// The readout function's breakpoints: the qubit counts then the times (in log10 for
    /// `pwl_log_log`).
    pub readout_time_model_parameters: Vec<f64>,
    /// Delay between reads, us.
    pub qpu_delay_time_per_sample: f64,
    /// Extra delay per read of a reverse anneal that reinitialises its state, us.
    pub reverse_annealing_with_reinit_delay_time_delta: f64,
    /// Extra delay per read of a reverse anneal that keeps its state, us.
    pub reverse_annealing_without_reinit_delay_time_delta: f64,
    /// The annealing time at which the decorrelation time reaches its maximum, us.
    pub decorrelation_max_nominal_anneal_time: f64,
    /// Decorrelation time at zero and at the maximum nominal annealing time, us.
    pub decorrelation_time_range: [f64; 2],
    /// Default readout thermalization, us.
    pub default_readout_thermalization: f64,
    /// Fields this code does not read, as sent.
    #[serde(flatten)]
    pub other: BTreeMap<String, serde_json::Value>,
}

/// What is to be timed: a forward anneal of `num_qubits` qubits, `num_reads` reads.
#[derive(Debug, Clone, PartialEq)]
pub struct TimingRequest {
    /// Qubits the (embedded) problem uses.
    pub num_qubits: usize,
    /// Reads.
    pub num_reads: usize,
    /// Annealing time, us (default: the model's).
    pub annealing_time: Option<f64>,
    /// Programming thermalization, us (default: the model's).
    pub programming_thermalization: Option<f64>,
    /// Readout thermalization, us (default: the model's).
    pub readout_thermalization: Option<f64>,
    /// `reduce_intersample_correlation`.
    pub reduce_intersample_correlation: bool,
}

impl TimingRequest {
    /// A forward anneal with the model's defaults.
    pub fn new(num_qubits: usize, num_reads: usize) -> Self {
        TimingRequest {
            num_qubits,
            num_reads,
            annealing_time: None,
            programming_thermalization: None,
            readout_thermalization: None,
            reduce_intersample_correlation: false,
        }
    }
}

/// An answer's `timing`, us.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QpuTiming {
    /// Programming and sampling: what a QPU bills.
    pub qpu_access_time: f64,
    /// Programming, thermalization included.
    pub qpu_programming_time: f64,
    /// Every read.
    pub qpu_sampling_time: f64,
    /// One anneal.
    pub qpu_anneal_time_per_sample: f64,
    /// One readout.
    pub qpu_readout_time_per_sample: f64,
    /// Delay between reads, readout thermalization (or decorrelation) included.
    pub qpu_delay_time_per_sample: f64,
    /// Access overhead (not modelled: 0).
    pub qpu_access_overhead_time: f64,
    /// Post-processing (none: 0).
    pub total_post_processing_time: f64,
    /// Post-processing overhead (none: 0).
    pub post_processing_overhead_time: f64,
}

impl QpuTiming {
    /// As an answer's `timing` map.
    pub fn to_map(&self) -> BTreeMap<String, f64> {
        BTreeMap::from([
            ("qpu_access_time".into(), self.qpu_access_time),
            ("qpu_programming_time".into(), self.qpu_programming_time),
            ("qpu_sampling_time".into(), self.qpu_sampling_time),
            (
                "qpu_anneal_time_per_sample".into(),
                self.qpu_anneal_time_per_sample,
            ),
            (
                "qpu_readout_time_per_sample".into(),
                self.qpu_readout_time_per_sample,
            ),
            (
                "qpu_delay_time_per_sample".into(),
                self.qpu_delay_time_per_sample,
            ),
            (
                "qpu_access_overhead_time".into(),
                self.qpu_access_overhead_time,
            ),
            (
                "total_post_processing_time".into(),
                self.total_post_processing_time,
            ),
            (
                "post_processing_overhead_time".into(),
                self.post_processing_overhead_time,
            ),
        ])
    }
}

/// `numpy.interp`: piecewise-linear through `(xs, ys)`, constant beyond the ends.
fn interpolate(x: f64, xs: &[f64], ys: &[f64]) -> f64 {
    if x <= xs[0] {
        return ys[0];
    }
    for k in 1..xs.len() {
        if x <= xs[k] {
            let t = (x - xs[k - 1]) / (xs[k] - xs[k - 1]);
            return ys[k - 1] + t * (ys[k] - ys[k - 1]);
        }
    }
    ys[ys.len() - 1]
}

impl ProblemTimingData {
    /// Advantage_system4.1's published model as of August 2022 (the values D-Wave's cloud
    /// client tests against): what the local server's solvers publish.
    pub fn advantage_4_1() -> Self {
        ProblemTimingData {
            version: "1.0.0".into(),
            typical_programming_time: 14_072.88,
            reverse_annealing_with_reinit_prog_time_delta: 0.0,
            reverse_annealing_without_reinit_prog_time_delta: 5.55,
            default_programming_thermalization: 1000.0,
            default_annealing_time: 20.0,
            readout_time_model: "pwl_log_log".into(),
            readout_time_model_parameters: vec![
                0.0,
                0.769_966_587_694_793_8,
                1.724_275_869_601_009_6,
                2.711_975_459_489_206,
                3.163_905_767_276_402_6,
                3.750_276_915_153_992,
                1.539_131_714_800_995,
                1.872_662_316_422_929_2,
                2.125_631_787_097_315,
                2.332_672_340_068_556,
                2.371_606_651_233_025,
                2.371_621_927_176_021_5,
            ],
            qpu_delay_time_per_sample: 20.54,
            reverse_annealing_with_reinit_delay_time_delta: -4.5,
            reverse_annealing_without_reinit_delay_time_delta: -1.5,
            decorrelation_max_nominal_anneal_time: 2000.0,
            decorrelation_time_range: [500.0, 10_000.0],
            default_readout_thermalization: 0.0,
            other: BTreeMap::new(),
        }
    }

    /// The readout time of one read of `num_qubits` qubits, us.
    pub fn readout_time(&self, num_qubits: usize) -> Result<f64, TimingError> {
        let p = &self.readout_time_model_parameters;
        if p.is_empty() || !p.len().is_multiple_of(2) || p.iter().any(|v| !v.is_finite()) {
            return Err(TimingError::ReadoutParameters(format!(
                "{} values; needs an even number of finite values",
                p.len()
            )));
        }
        let (xs, ys) = p.split_at(p.len() / 2);
        if xs.windows(2).any(|w| w[0] >= w[1]) {
            return Err(TimingError::ReadoutParameters(
                "the qubit breakpoints do not increase".into(),
            ));
        }
        let n = num_qubits.max(1) as f64;
        match self.readout_time_model.as_str() {
            "pwl_log_log" => Ok(10f64.powf(interpolate(n.log10(), xs, ys))),
            "pwl_linear" => Ok(interpolate(n, xs, ys)),
            other => Err(TimingError::ReadoutModel(other.into())),
        }
    }

    /// The timing of a forward anneal.
    pub fn estimate(&self, request: &TimingRequest) -> Result<QpuTiming, TimingError> {
        if !self.version.starts_with("1.0.") {
            return Err(TimingError::Version(self.version.clone()));
        }
        let check = |field: &'static str, value: Option<f64>| match value {
            Some(v) if !(v.is_finite() && v >= 0.0) => Err(TimingError::Request {
                field,
                value: v,
                why: "must be finite and non-negative",
            }),
            _ => Ok(()),
        };
        check("annealing_time", request.annealing_time)?;
        check(
            "programming_thermalization",
            request.programming_thermalization,
        )?;
        check("readout_thermalization", request.readout_thermalization)?;
        let anneal = request
            .annealing_time
            .unwrap_or(self.default_annealing_time);
        let programming = self.typical_programming_time
            + request
                .programming_thermalization
                .unwrap_or(self.default_programming_thermalization);
        let readout = self.readout_time(request.num_qubits)?;
        let thermalization = request
            .readout_thermalization
            .unwrap_or(self.default_readout_thermalization);
        let decorrelation = if request.reduce_intersample_correlation {
            let [low, high] = self.decorrelation_time_range;
            anneal / self.decorrelation_max_nominal_anneal_time * (high - low) + low
        } else {
            0.0
        };
        let delay = self.qpu_delay_time_per_sample + thermalization.max(decorrelation);
        let sampling = request.num_reads as f64 * (anneal + readout + delay);
        Ok(QpuTiming {
            qpu_access_time: programming + sampling,
            qpu_programming_time: programming,
            qpu_sampling_time: sampling,
            qpu_anneal_time_per_sample: anneal,
            qpu_readout_time_per_sample: readout,
            qpu_delay_time_per_sample: delay,
            qpu_access_overhead_time: 0.0,
            total_post_processing_time: 0.0,
            post_processing_overhead_time: 0.0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_gives_the_published_formula_by_hand() {
        let m = ProblemTimingData::advantage_4_1();
        // 100 qubits: log10 = 2 lies between the breakpoints 1.7243 and 2.7120 (times 10^2.1256
        // and 10^2.3327): 10^(2.1256 + (2 - 1.7243) / (2.7120 - 1.7243) * (2.3327 - 2.1256)).
        let p = &m.readout_time_model_parameters;
        let t = (2.0 - p[2]) / (p[3] - p[2]);
        let readout = 10f64.powf(p[8] + t * (p[9] - p[8]));
        assert!((m.readout_time(100).unwrap() - readout).abs() < 1e-9);
        let timing = m.estimate(&TimingRequest::new(100, 10)).unwrap();
        let programming = 14_072.88 + 1000.0;
        let per_read = 20.0 + readout + 20.54;
        assert!((timing.qpu_programming_time - programming).abs() < 1e-9);
        assert!((timing.qpu_sampling_time - 10.0 * per_read).abs() < 1e-9);
        assert!((timing.qpu_access_time - programming - 10.0 * per_read).abs() < 1e-9);
        // Beyond the last breakpoint the readout time is constant; below the first too.
        assert_eq!(
            m.readout_time(100_000).unwrap(),
            m.readout_time(6_000).unwrap()
        );
        assert_eq!(m.readout_time(1).unwrap(), 10f64.powf(p[6]));
        // Decorrelation replaces a shorter readout thermalization.
        let mut r = TimingRequest::new(100, 1);
        r.reduce_intersample_correlation = true;
        r.annealing_time = Some(1000.0);
        let d = m.estimate(&r).unwrap();
        assert!(
            (d.qpu_delay_time_per_sample - (20.54 + 1000.0 / 2000.0 * 9500.0 + 500.0)).abs() < 1e-9
        );
    }

    #[test]
    fn bad_models_and_requests_are_named() {
        let mut m = ProblemTimingData::advantage_4_1();
        let mut r = TimingRequest::new(10, 1);
        r.annealing_time = Some(f64::NAN);
        assert!(
            m.estimate(&r)
                .unwrap_err()
                .to_string()
                .contains("annealing_time")
        );
        m.readout_time_model_parameters.pop();
        assert!(matches!(
            m.readout_time(10),
            Err(TimingError::ReadoutParameters(_))
        ));
        m.version = "2.0.0".into();
        assert!(matches!(
            m.estimate(&TimingRequest::new(1, 1)),
            Err(TimingError::Version(_))
        ));
        let mut m = ProblemTimingData::advantage_4_1();
        m.readout_time_model = "cubic".into();
        assert!(
            m.readout_time(10)
                .unwrap_err()
                .to_string()
                .contains("cubic")
        );
    }
}
