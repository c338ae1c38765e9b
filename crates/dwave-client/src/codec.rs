//! SAPI's `qp` encoding of structured problems and their answers, exactly as the official
//! client writes and reads it (spec §1.7, §1.8).
//!
//! * A problem's `lin` lists a float64 (little-endian, then base64) for **every** solver qubit,
//!   in the solver's qubit order: `h` for an active qubit, `NaN` for an unused one. `quad` lists
//!   one float64 for each solver coupler whose two ends are both active, in the solver's coupler
//!   order; its length therefore depends on the problem, and a decoder rebuilds the active set
//!   from the non-NaN `lin` entries first.
//! * An answer's `solutions` pack each solution's values over `active_variables` into bytes,
//!   most significant bit first, every solution starting on a new byte.

use std::collections::{BTreeMap, BTreeSet};

use base64::Engine;
use base64::engine::general_purpose::STANDARD;
use serde::{Deserialize, Serialize};

use crate::error::{ClientError, Result, codec};

/// Which variables a problem is written in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProblemType {
    /// Spins in {-1, +1}; `E = sum h s + sum J s s`.
    Ising,
    /// Bits in {0, 1}; `E = sum Q_ii x_i + sum Q_ij x_i x_j`.
    Qubo,
}

impl ProblemType {
    /// The wire name (`"ising"`, `"qubo"`).
    pub fn as_str(self) -> &'static str {
        match self {
            ProblemType::Ising => "ising",
            ProblemType::Qubo => "qubo",
        }
    }

    /// The value a set bit decodes to, and an unset one.
    fn values(self) -> (i8, i8) {
        match self {
            ProblemType::Ising => (1, -1),
            ProblemType::Qubo => (1, 0),
        }
    }
}

/// A problem on hardware qubits: linear biases on the qubits it uses, quadratic biases on
/// couplers (`a < b`), and an offset. Qubits with a linear or a quadratic term are *active*.
#[derive(Debug, Clone, PartialEq)]
pub struct StructuredProblem {
    /// Ising or QUBO.
    pub problem_type: ProblemType,
    linear: BTreeMap<usize, f64>,
    quadratic: BTreeMap<(usize, usize), f64>,
    /// Constant energy offset, sent as `data.offset`.
    pub offset: f64,
}

impl StructuredProblem {
    /// Builds a problem; quadratic terms given in both orientations are summed, as the official
    /// client does. Non-finite values and self-couplings are rejected.
    pub fn new(
        problem_type: ProblemType,
        linear: impl IntoIterator<Item = (usize, f64)>,
        quadratic: impl IntoIterator<Item = (usize, usize, f64)>,
        offset: f64,
    ) -> Result<Self> {
        let mut lin = BTreeMap::new();
        for (q, v) in linear {
            finite(&format!("h[{q}]"), v)?;
            *lin.entry(q).or_insert(0.0) += v;
        }
        let mut quad = BTreeMap::new();
        for (a, b, v) in quadratic {
            finite(&format!("J[{a}, {b}]"), v)?;
            if a == b {
                return Err(ClientError::Model(ising_model::IsingError::SelfCoupling {
                    index: a,
                }));
            }
            *quad.entry((a.min(b), a.max(b))).or_insert(0.0) += v;
        }
        finite("offset", offset)?;
        Ok(StructuredProblem {
            problem_type,
            linear: lin,
            quadratic: quad,
            offset,
        })
    }

    /// Linear biases by qubit (active qubits with a linear term).
    pub fn linear(&self) -> &BTreeMap<usize, f64> {
        &self.linear
    }

    /// Quadratic biases by coupler `(a, b)`, `a < b`.
    pub fn quadratic(&self) -> &BTreeMap<(usize, usize), f64> {
        &self.quadratic
    }

    /// The active qubits, ascending.
    pub fn active(&self) -> BTreeSet<usize> {
        let mut set: BTreeSet<usize> = self.linear.keys().copied().collect();
        for &(a, b) in self.quadratic.keys() {
            set.insert(a);
            set.insert(b);
        }
        set
    }

    /// The energy of `values` given over [`Self::active`] (in its order), offset included.
    pub fn energy(&self, active: &[usize], values: &[i8]) -> f64 {
        let value_of = |q: usize| -> f64 {
            active
                .binary_search(&q)
                .map(|i| f64::from(values[i]))
                .unwrap_or(0.0)
        };
        let lin: f64 = self.linear.iter().map(|(&q, &h)| h * value_of(q)).sum();
        let quad: f64 = self
            .quadratic
            .iter()
            .map(|(&(a, b), &j)| j * value_of(a) * value_of(b))
            .sum();
        self.offset + lin + quad
    }
}

fn finite(field: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ClientError::Model(ising_model::IsingError::NonFinite {
            field: field.into(),
            value,
        }))
    }
}

/// `data` of a `qp` job as it travels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QpData {
    /// Always `"qp"`.
    pub format: String,
    /// Base64 float64 LE, one per solver qubit.
    pub lin: String,
    /// Base64 float64 LE, one per coupler with both ends active.
    pub quad: String,
    /// Energy offset.
    #[serde(default)]
    pub offset: f64,
}

/// A qubit or coupler of a problem that the solver's graph lacks.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct StructureError(pub String);

/// Encodes `problem` for a solver with these qubits and couplers (in the solver's order).
/// Every linear term must be on a listed qubit and every quadratic term on a listed coupler;
/// the encoding's own pass over the lists checks it, so no separate check is needed.
pub fn encode_problem(
    problem: &StructuredProblem,
    qubits: &[usize],
    couplers: &[(usize, usize)],
) -> std::result::Result<QpData, StructureError> {
    let active_set = problem.active();
    let active = Membership::new(active_set.iter().copied());
    // NaN everywhere, then the active qubits at their positions in the solver's order.
    let mut position = Vec::new();
    for (i, &q) in qubits.iter().enumerate() {
        if active.contains(q) {
            if q >= position.len() {
                position.resize(q + 1, usize::MAX);
            }
            position[q] = i;
        }
    }
    let mut lin = vec![f64::NAN; qubits.len()];
    for &q in &active_set {
        match position.get(q).copied().filter(|&i| i != usize::MAX) {
            Some(i) => lin[i] = problem.linear.get(&q).copied().unwrap_or(0.0),
            None => return Err(StructureError(format!("qubit {q} is not a working qubit"))),
        }
    }
    let mut matched = 0;
    let quad: Vec<f64> = couplers
        .iter()
        .filter(|&&(a, b)| active.contains(a) && active.contains(b))
        .map(
            |&(a, b)| match problem.quadratic.get(&(a.min(b), a.max(b))) {
                Some(&j) => {
                    matched += 1;
                    j
                }
                None => 0.0,
            },
        )
        .collect();
    if matched != problem.quadratic.len() {
        // Some term found no listed coupler (or the list repeats one): name the culprit.
        check_structure(problem, qubits, couplers)?;
        return Err(StructureError("the solver lists a coupler twice".into()));
    }
    Ok(QpData {
        format: "qp".into(),
        lin: encode_f64(&lin),
        quad: encode_f64(&quad),
        offset: problem.offset,
    })
}

/// Decodes a `qp` problem against the solver's qubits and couplers: the active set from the
/// non-NaN `lin` entries, then `quad` zipped with the couplers whose two ends are active.
pub fn decode_problem(
    data: &QpData,
    problem_type: ProblemType,
    qubits: &[usize],
    couplers: &[(usize, usize)],
) -> Result<StructuredProblem> {
    if data.format != "qp" {
        return Err(codec(
            "format",
            format!("expected \"qp\", got {:?}", data.format),
        ));
    }
    let lin = decode_f64("lin", &data.lin)?;
    if lin.len() != qubits.len() {
        return Err(codec(
            "lin",
            format!("{} values for {} qubits", lin.len(), qubits.len()),
        ));
    }
    let linear: Vec<(usize, f64)> = qubits
        .iter()
        .zip(&lin)
        .filter(|(_, h)| !h.is_nan())
        .map(|(&q, &h)| (q, h))
        .collect();
    let active = Membership::new(linear.iter().map(|&(q, _)| q));
    let used: Vec<(usize, usize)> = couplers
        .iter()
        .copied()
        .filter(|&(a, b)| active.contains(a) && active.contains(b))
        .collect();
    let quad = decode_f64("quad", &data.quad)?;
    if quad.len() != used.len() {
        return Err(codec(
            "quad",
            format!(
                "{} values for {} couplers with both ends active",
                quad.len(),
                used.len()
            ),
        ));
    }
    StructuredProblem::new(
        problem_type,
        linear,
        used.into_iter().zip(quad).map(|((a, b), j)| (a, b, j)),
        data.offset,
    )
}

/// Which qubits are active, as a dense bitmap: the solver's coupler list (tens of thousands on
/// Pegasus) is walked once per problem, and a set lookup per coupler end would dominate.
struct Membership(Vec<bool>);

impl Membership {
    fn new(qubits: impl IntoIterator<Item = usize>) -> Self {
        let mut dense = Vec::new();
        for q in qubits {
            if q >= dense.len() {
                dense.resize(q + 1, false);
            }
            dense[q] = true;
        }
        Membership(dense)
    }

    fn contains(&self, q: usize) -> bool {
        self.0.get(q).copied().unwrap_or(false)
    }
}

/// Checks that every term of `problem` lies on the solver's graph.
pub fn check_structure(
    problem: &StructuredProblem,
    qubits: &[usize],
    couplers: &[(usize, usize)],
) -> std::result::Result<(), StructureError> {
    // One pass over the solver's lists with a bitmap of the problem's qubits; set lookups only
    // for couplers with both ends in the problem (a Pegasus solver lists 40 000 couplers).
    let active = problem.active();
    let wanted = Membership::new(active.iter().copied());
    let mut listed = BTreeSet::new();
    for &q in qubits {
        if wanted.contains(q) {
            listed.insert(q);
        }
    }
    if let Some(q) = active.iter().find(|q| !listed.contains(q)) {
        return Err(StructureError(format!("qubit {q} is not a working qubit")));
    }
    let mut listed = BTreeSet::new();
    for &(a, b) in couplers {
        let key = (a.min(b), a.max(b));
        if wanted.contains(a) && wanted.contains(b) && problem.quadratic.contains_key(&key) {
            listed.insert(key);
        }
    }
    if let Some((a, b)) = problem.quadratic.keys().find(|k| !listed.contains(k)) {
        return Err(StructureError(format!(
            "coupler ({a}, {b}) is not a working coupler"
        )));
    }
    Ok(())
}

/// An answer as it travels (`format: "qp"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QpAnswer {
    /// Always `"qp"`.
    pub format: String,
    /// Size of the solver's index space.
    pub num_variables: usize,
    /// Base64 int32 LE: the qubits the solutions are over, in order.
    pub active_variables: String,
    /// Base64 of the bit-packed solutions.
    pub solutions: String,
    /// Base64 float64 LE, one per solution.
    pub energies: String,
    /// Base64 int32 LE, one per solution.
    pub num_occurrences: String,
    /// Timings in microseconds, by SAPI's names.
    #[serde(default)]
    pub timing: BTreeMap<String, serde_json::Value>,
    /// The offset the energies include, when the server reports it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub offset: Option<f64>,
}

/// A decoded answer: solutions over `active_variables`, row-major, in the problem type's
/// values (+-1 for Ising, 0/1 for QUBO).
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// Size of the solver's index space.
    pub num_variables: usize,
    /// The qubits each solution is over, in order.
    pub active_variables: Vec<usize>,
    /// `num_solutions x active_variables.len()` values, row-major.
    pub values: Vec<i8>,
    /// One energy per solution, as sent.
    pub energies: Vec<f64>,
    /// One count per solution.
    pub num_occurrences: Vec<u64>,
    /// Timings in microseconds.
    pub timing: BTreeMap<String, f64>,
    /// The offset the server says its energies include.
    pub offset: Option<f64>,
}

impl Answer {
    /// Number of solutions.
    pub fn num_solutions(&self) -> usize {
        self.energies.len()
    }

    /// Solution `i` over the active variables.
    pub fn solution(&self, i: usize) -> &[i8] {
        let n = self.active_variables.len();
        &self.values[i * n..(i + 1) * n]
    }

    /// Encodes the answer for the wire.
    pub fn encode(&self, problem_type: ProblemType) -> Result<QpAnswer> {
        let n = self.active_variables.len();
        let rows = self.num_solutions();
        if self.values.len() != rows * n || self.num_occurrences.len() != rows {
            return Err(codec(
                "answer",
                "values, energies and occurrences disagree in length",
            ));
        }
        let (one, _) = problem_type.values();
        let mut bytes = Vec::with_capacity(rows * n.div_ceil(8));
        for r in 0..rows {
            for chunk in self.solution(r).chunks(8) {
                let byte = chunk
                    .iter()
                    .enumerate()
                    .filter(|&(_, &v)| v == one)
                    .fold(0u8, |acc, (bit, _)| acc | (0x80 >> bit));
                bytes.push(byte);
            }
        }
        let active = to_i32("active_variables", &self.active_variables)?;
        let counts = self
            .num_occurrences
            .iter()
            .map(|&c| i32::try_from(c).map_err(|_| codec("num_occurrences", "exceeds int32")))
            .collect::<Result<Vec<i32>>>()?;
        Ok(QpAnswer {
            format: "qp".into(),
            num_variables: self.num_variables,
            active_variables: encode_i32(&active),
            solutions: STANDARD.encode(bytes),
            energies: encode_f64(&self.energies),
            num_occurrences: encode_i32(&counts),
            timing: self
                .timing
                .iter()
                .map(|(k, &v)| (k.clone(), serde_json::Value::from(v)))
                .collect(),
            offset: self.offset,
        })
    }

    /// Decodes a wire answer.
    pub fn decode(answer: &QpAnswer, problem_type: ProblemType) -> Result<Answer> {
        if answer.format != "qp" {
            return Err(codec(
                "format",
                format!("expected \"qp\", got {:?}", answer.format),
            ));
        }
        let active = decode_i32("active_variables", &answer.active_variables)?
            .into_iter()
            .map(|q| usize::try_from(q).map_err(|_| codec("active_variables", "negative index")))
            .collect::<Result<Vec<usize>>>()?;
        if let Some(&q) = active.iter().find(|&&q| q >= answer.num_variables) {
            return Err(codec(
                "active_variables",
                format!("qubit {q} >= num_variables {}", answer.num_variables),
            ));
        }
        let energies = decode_f64("energies", &answer.energies)?;
        let counts = decode_i32("num_occurrences", &answer.num_occurrences)?
            .into_iter()
            .map(|c| {
                u64::try_from(c)
                    .ok()
                    .filter(|&c| c > 0)
                    .ok_or_else(|| codec("num_occurrences", format!("count {c} is not positive")))
            })
            .collect::<Result<Vec<u64>>>()?;
        if counts.len() != energies.len() {
            return Err(codec(
                "num_occurrences",
                format!("{} counts for {} energies", counts.len(), energies.len()),
            ));
        }
        let bytes = STANDARD
            .decode(&answer.solutions)
            .map_err(|e| codec("solutions", e.to_string()))?;
        let n = active.len();
        let per_row = n.div_ceil(8);
        if bytes.len() != per_row * energies.len() {
            return Err(codec(
                "solutions",
                format!(
                    "{} bytes for {} solutions of {n} variables",
                    bytes.len(),
                    energies.len()
                ),
            ));
        }
        let (one, zero) = problem_type.values();
        let mut values = Vec::with_capacity(n * energies.len());
        for row in bytes.chunks(per_row.max(1)).take(energies.len()) {
            values.extend((0..n).map(|i| {
                if row[i / 8] & (0x80 >> (i % 8)) != 0 {
                    one
                } else {
                    zero
                }
            }));
        }
        let timing = answer
            .timing
            .iter()
            .filter_map(|(k, v)| v.as_f64().map(|v| (k.clone(), v)))
            .collect();
        Ok(Answer {
            num_variables: answer.num_variables,
            active_variables: active,
            values,
            energies,
            num_occurrences: counts,
            timing,
            offset: answer.offset,
        })
    }
}

fn to_i32(field: &str, values: &[usize]) -> Result<Vec<i32>> {
    values
        .iter()
        .map(|&v| i32::try_from(v).map_err(|_| codec(field, format!("{v} exceeds int32"))))
        .collect()
}

/// Base64 of float64 little-endian values.
pub fn encode_f64(values: &[f64]) -> String {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    STANDARD.encode(bytes)
}

/// Float64 little-endian values from base64; `field` names the field in errors.
pub fn decode_f64(field: &str, text: &str) -> Result<Vec<f64>> {
    let words = decode_words::<8>(field, text, "float64")?;
    Ok(words.into_iter().map(f64::from_le_bytes).collect())
}

/// Base64 text as little-endian words of `N` bytes.
fn decode_words<const N: usize>(field: &str, text: &str, what: &str) -> Result<Vec<[u8; N]>> {
    let bytes = STANDARD
        .decode(text)
        .map_err(|e| codec(field, e.to_string()))?;
    if bytes.len() % N != 0 {
        return Err(codec(
            field,
            format!("{} bytes is not a whole number of {what}", bytes.len()),
        ));
    }
    Ok(bytes
        .chunks_exact(N)
        .map(|c| {
            let mut word = [0u8; N];
            word.copy_from_slice(c);
            word
        })
        .collect())
}

/// Base64 of int32 little-endian values.
pub fn encode_i32(values: &[i32]) -> String {
    let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
    STANDARD.encode(bytes)
}

/// Int32 little-endian values from base64; `field` names the field in errors.
pub fn decode_i32(field: &str, text: &str) -> Result<Vec<i32>> {
    let words = decode_words::<4>(field, text, "int32")?;
    Ok(words.into_iter().map(i32::from_le_bytes).collect())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use proptest::prelude::*;

    fn spec_solver() -> (Vec<usize>, Vec<(usize, usize)>) {
        (
            vec![0, 1, 2, 3, 5],
            vec![(0, 1), (0, 5), (1, 2), (2, 3), (3, 5)],
        )
    }

    #[test]
    fn the_specs_worked_problem() {
        let (qubits, couplers) = spec_solver();
        let problem = StructuredProblem::new(
            ProblemType::Ising,
            [(0, 1.0), (1, -0.5)],
            [(0, 1, -1.0), (5, 0, 0.25), (0, 5, 0.5)],
            0.0,
        )
        .unwrap();
        let data = encode_problem(&problem, &qubits, &couplers).unwrap();
        assert_eq!(
            data.lin,
            "AAAAAAAA8D8AAAAAAADgvwAAAAAAAPh/AAAAAAAA+H8AAAAAAAAAAA=="
        );
        assert_eq!(data.quad, "AAAAAAAA8L8AAAAAAADoPw==");
        let back = decode_problem(&data, ProblemType::Ising, &qubits, &couplers).unwrap();
        assert_eq!(back.active(), problem.active());
        assert_eq!(back.quadratic(), problem.quadratic());
        // Qubit 5 is active through J only: it comes back with an explicit h = 0.
        assert_eq!(back.linear().get(&5), Some(&0.0));
    }

    #[test]
    fn the_specs_worked_answer() {
        let wire = QpAnswer {
            format: "qp".into(),
            num_variables: 13,
            active_variables: "AAAAAAEAAAACAAAAAwAAAAUAAAAHAAAACAAAAAkAAAAKAAAADAAAAA==".into(),
            solutions: "gMB/QA==".into(),
            energies: "AAAAAAAACMAAAAAAAAD4Pw==".into(),
            num_occurrences: "BwAAAAEAAAA=".into(),
            timing: BTreeMap::new(),
            offset: None,
        };
        let answer = Answer::decode(&wire, ProblemType::Ising).unwrap();
        assert_eq!(
            answer.active_variables,
            vec![0, 1, 2, 3, 5, 7, 8, 9, 10, 12]
        );
        assert_eq!(answer.solution(0), &[1, -1, -1, -1, -1, -1, -1, -1, 1, 1]);
        assert_eq!(answer.solution(1), &[-1, 1, 1, 1, 1, 1, 1, 1, -1, 1]);
        assert_eq!(answer.energies, vec![-3.0, 1.5]);
        assert_eq!(answer.num_occurrences, vec![7, 1]);
        let qubo = Answer::decode(&wire, ProblemType::Qubo).unwrap();
        assert_eq!(qubo.solution(0), &[1, 0, 0, 0, 0, 0, 0, 0, 1, 1]);
        // And back: the same bytes.
        assert_eq!(answer.encode(ProblemType::Ising).unwrap(), wire);
        assert_eq!(qubo.encode(ProblemType::Qubo).unwrap(), wire);
    }

    #[test]
    fn structure_is_checked_before_encoding() {
        let (qubits, couplers) = spec_solver();
        let off_graph = StructuredProblem::new(ProblemType::Ising, [(4, 1.0)], [], 0.0).unwrap();
        let err = encode_problem(&off_graph, &qubits, &couplers).unwrap_err();
        assert!(err.to_string().contains("qubit 4"), "{err}");
        let no_coupler =
            StructuredProblem::new(ProblemType::Ising, [], [(1, 3, 1.0)], 0.0).unwrap();
        let err = encode_problem(&no_coupler, &qubits, &couplers).unwrap_err();
        assert!(err.to_string().contains("coupler (1, 3)"), "{err}");
    }

    #[test]
    fn malformed_wire_data_names_the_field() {
        let (qubits, couplers) = spec_solver();
        let mut data = QpData {
            format: "qp".into(),
            lin: encode_f64(&[1.0, 2.0]),
            quad: encode_f64(&[]),
            offset: 0.0,
        };
        let err = decode_problem(&data, ProblemType::Ising, &qubits, &couplers).unwrap_err();
        assert!(
            err.to_string().contains("lin: 2 values for 5 qubits"),
            "{err}"
        );
        data.lin = "not base64!".into();
        let err = decode_problem(&data, ProblemType::Ising, &qubits, &couplers).unwrap_err();
        assert!(err.to_string().contains("lin"), "{err}");
    }

    fn random_solver_problem()
    -> impl Strategy<Value = (Vec<usize>, Vec<(usize, usize)>, StructuredProblem)> {
        // A random graph on up to 12 qubits with gaps in the numbering, and a problem that uses
        // a random part of it (partial activity).
        (2usize..12, any::<u64>()).prop_flat_map(|(n, salt)| {
            let qubits: Vec<usize> = (0..n).map(|i| 2 * i + (salt as usize >> i & 1)).collect();
            let mut couplers = Vec::new();
            for i in 0..n {
                for j in i + 1..n {
                    if (salt >> ((i * 7 + j) % 60)) & 1 == 1 {
                        couplers.push((qubits[i], qubits[j]));
                    }
                }
            }
            let nq = qubits.len();
            let nc = couplers.len();
            (
                Just(qubits),
                Just(couplers),
                proptest::collection::vec(proptest::option::of(-2.0f64..2.0), nq),
                proptest::collection::vec(proptest::option::of(-2.0f64..2.0), nc),
                -5.0f64..5.0,
            )
                .prop_map(|(qubits, couplers, h, j, offset)| {
                    let linear: Vec<(usize, f64)> = qubits
                        .iter()
                        .zip(&h)
                        .filter_map(|(&q, v)| v.map(|v| (q, v)))
                        .collect();
                    let quadratic: Vec<(usize, usize, f64)> = couplers
                        .iter()
                        .zip(&j)
                        .filter_map(|(&(a, b), v)| v.map(|v| (a, b, v)))
                        .collect();
                    let problem =
                        StructuredProblem::new(ProblemType::Ising, linear, quadratic, offset)
                            .unwrap();
                    (qubits, couplers, problem)
                })
        })
    }

    proptest! {
        #[test]
        fn problems_round_trip((qubits, couplers, problem) in random_solver_problem()) {
            let data = encode_problem(&problem, &qubits, &couplers).unwrap();
            let back = decode_problem(&data, ProblemType::Ising, &qubits, &couplers).unwrap();
            prop_assert_eq!(back.active(), problem.active());
            prop_assert_eq!(back.offset.to_bits(), problem.offset.to_bits());
            for (q, h) in back.linear() {
                prop_assert_eq!(h.to_bits(), problem.linear().get(q).copied().unwrap_or(0.0).to_bits());
            }
            // Couplers with both ends active but no term come back as explicit zeros.
            for (key, j) in back.quadratic() {
                prop_assert_eq!(j.to_bits(), problem.quadratic().get(key).copied().unwrap_or(0.0).to_bits());
            }
            for key in problem.quadratic().keys() {
                prop_assert!(back.quadratic().contains_key(key));
            }
        }

        #[test]
        fn answers_round_trip(
            n in 0usize..20,
            rows in 1usize..6,
            bits in proptest::collection::vec(any::<bool>(), 120),
            energies in proptest::collection::vec(-100.0f64..100.0, 6),
            qubo in any::<bool>(),
        ) {
            let problem_type = if qubo { ProblemType::Qubo } else { ProblemType::Ising };
            let (one, zero) = problem_type.values();
            let answer = Answer {
                num_variables: 3 * n + 1,
                active_variables: (0..n).map(|i| 3 * i).collect(),
                values: bits[..n * rows].iter().map(|&b| if b { one } else { zero }).collect(),
                energies: energies[..rows].to_vec(),
                num_occurrences: (1..=rows as u64).collect(),
                timing: BTreeMap::from([("qpu_access_time".to_string(), 1234.5)]),
                offset: None,
            };
            let wire = answer.encode(problem_type).unwrap();
            let json = serde_json::to_string(&wire).unwrap();
            let back: QpAnswer = serde_json::from_str(&json).unwrap();
            prop_assert_eq!(Answer::decode(&back, problem_type).unwrap(), answer);
        }
    }
}
