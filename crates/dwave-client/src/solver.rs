//! Solver descriptions as SAPI serves them (`GET solvers/remote/`), the properties that matter
//! for structured (QPU) solvers, and solver selection by simple feature filters.

use std::collections::BTreeMap;

use ising_model::topology::{Chimera, HardwareGraph, Pegasus, Zephyr};
use serde::{Deserialize, Serialize};

use crate::codec::{
    ProblemType, QpData, StructureError, StructuredProblem, check_structure, encode_problem,
};
use crate::error::{ClientError, Result};

/// `identity`: the solver's name and, for QPUs, its graph version.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SolverIdentity {
    /// The solver's name (`"Advantage_system4.1"`).
    pub name: String,
    /// `{"graph_id": ...}` for QPU solvers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub version: Option<SolverVersion>,
}

/// The graph version of a QPU solver.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SolverVersion {
    /// Identifies the working graph.
    pub graph_id: String,
}

impl std::fmt::Display for SolverIdentity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.version {
            Some(v) => write!(f, "{};graph_id={}", self.name, v.graph_id),
            None => f.write_str(&self.name),
        }
    }
}

/// `properties.topology`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TopologyDescription {
    /// `"chimera"`, `"pegasus"` or `"zephyr"`.
    #[serde(rename = "type")]
    pub kind: String,
    /// `[m, n, t]` for Chimera, `[m]` for Pegasus, `[m, t]` for Zephyr.
    pub shape: Vec<usize>,
}

/// The properties of a structured solver that the client reads. Everything else the server
/// sends is kept in `other`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverProperties {
    /// Working qubits, in the order that defines `lin`.
    #[serde(default)]
    pub qubits: Vec<usize>,
    /// Working couplers, in the order that defines `quad`.
    #[serde(default)]
    pub couplers: Vec<(usize, usize)>,
    /// Nominal number of qubits (the index space), inactive ones included.
    #[serde(default)]
    pub num_qubits: Option<usize>,
    /// `"qpu"` for annealers.
    #[serde(default)]
    pub category: Option<String>,
    /// The graph family and shape.
    #[serde(default)]
    pub topology: Option<TopologyDescription>,
    /// `["ising", "qubo"]` for structured solvers.
    #[serde(default)]
    pub supported_problem_types: Vec<String>,
    /// Every accepted sampling parameter, with its description.
    #[serde(default)]
    pub parameters: BTreeMap<String, serde_json::Value>,
    /// Range of linear biases.
    #[serde(default)]
    pub h_range: Option<[f64; 2]>,
    /// Range of quadratic biases.
    #[serde(default)]
    pub j_range: Option<[f64; 2]>,
    /// Extended range of quadratic biases.
    #[serde(default)]
    pub extended_j_range: Option<[f64; 2]>,
    /// Allowed `num_reads`.
    #[serde(default)]
    pub num_reads_range: Option<[u64; 2]>,
    /// Allowed `annealing_time` in microseconds.
    #[serde(default)]
    pub annealing_time_range: Option<[f64; 2]>,
    /// Default `annealing_time` in microseconds.
    #[serde(default)]
    pub default_annealing_time: Option<f64>,
    /// All other properties, as sent.
    #[serde(flatten)]
    pub other: BTreeMap<String, serde_json::Value>,
}

/// One solver as SAPI describes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolverDescription {
    /// Name and graph version.
    pub identity: SolverIdentity,
    /// `"ONLINE"` or `"OFFLINE"`; missing counts as offline.
    #[serde(default)]
    pub status: Option<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// The solver's properties.
    pub properties: SolverProperties,
    /// Current load.
    #[serde(default)]
    pub avg_load: Option<f64>,
}

impl SolverDescription {
    /// The solver's name.
    pub fn name(&self) -> &str {
        &self.identity.name
    }

    /// Online iff the lower-cased status is `online`, as the official client decides.
    pub fn online(&self) -> bool {
        self.status
            .as_deref()
            .is_some_and(|s| s.eq_ignore_ascii_case("online"))
    }

    /// A QPU (`category == "qpu"`).
    pub fn is_qpu(&self) -> bool {
        self.properties.category.as_deref() == Some("qpu")
    }

    /// Whether the solver takes structured problems of this type.
    pub fn supports(&self, problem_type: ProblemType) -> bool {
        self.properties
            .supported_problem_types
            .iter()
            .any(|t| t == problem_type.as_str())
    }

    /// The published timing model (`problem_timing_data`), if the solver has one (hardware
    /// solvers and the local server's do); a malformed one is a `Config` error naming it.
    pub fn problem_timing_data(&self) -> Result<Option<crate::timing::ProblemTimingData>> {
        match self.properties.other.get("problem_timing_data") {
            None => Ok(None),
            Some(value) => serde_json::from_value(value.clone())
                .map(Some)
                .map_err(|e| ClientError::Config {
                    field: format!("solver {} problem_timing_data", self.name()),
                    detail: e.to_string(),
                }),
        }
    }

    /// Number of working qubits.
    pub fn num_active_qubits(&self) -> usize {
        self.properties.qubits.len()
    }

    /// The working graph, as a [`HardwareGraph`] of the solver's topology when it is Chimera,
    /// Pegasus or Zephyr (with its missing qubits and couplers removed).
    pub fn working_graph(&self) -> Result<HardwareGraph> {
        let topology = self
            .properties
            .topology
            .as_ref()
            .ok_or_else(|| self.property_error("topology", "missing"))?;
        let full = match (topology.kind.as_str(), topology.shape.as_slice()) {
            ("chimera", [m, n, t]) => Chimera::new(*m, *n, *t)?.graph(),
            ("chimera", [m]) => Chimera::new(*m, *m, 4)?.graph(),
            ("pegasus", [m]) => Pegasus::new(*m)?.graph(),
            ("zephyr", [m, t]) => Zephyr::new(*m, *t)?.graph(),
            ("zephyr", [m]) => Zephyr::new(*m, 4)?.graph(),
            (kind, shape) => {
                return Err(self.property_error(
                    "topology",
                    &format!("unsupported topology {kind} with shape {shape:?}"),
                ));
            }
        };
        full.restrict(
            self.properties.qubits.iter().copied(),
            self.properties.couplers.iter().copied(),
        )
        .map_err(|e| self.property_error("qubits/couplers", &e.to_string()))
    }

    fn property_error(&self, property: &str, detail: &str) -> ClientError {
        ClientError::InvalidResponse {
            what: format!("solver {} properties.{property}", self.name()),
            detail: detail.into(),
        }
    }

    /// Checks a problem against the graph and the parameters against `properties.parameters`
    /// (names starting with `x_` are exempt) and the documented ranges, before anything is sent.
    pub fn check_problem(
        &self,
        problem: &StructuredProblem,
        params: &BTreeMap<String, serde_json::Value>,
    ) -> Result<()> {
        self.check_parameters(problem.problem_type, params)?;
        check_structure(problem, &self.properties.qubits, &self.properties.couplers)
            .map_err(|e| self.structure_error(e))
    }

    /// Encodes `problem` in `qp` for this solver; a term off its graph is
    /// [`ClientError::ProblemStructure`].
    pub fn encode(&self, problem: &StructuredProblem) -> Result<QpData> {
        encode_problem(problem, &self.properties.qubits, &self.properties.couplers)
            .map_err(|e| self.structure_error(e))
    }

    fn structure_error(&self, e: StructureError) -> ClientError {
        ClientError::ProblemStructure {
            solver: self.name().into(),
            detail: e.0,
        }
    }

    /// Checks the problem type and the parameters (everything [`Self::check_problem`] checks
    /// but the graph, which [`Self::encode`] checks as it encodes).
    pub fn check_parameters(
        &self,
        problem_type: ProblemType,
        params: &BTreeMap<String, serde_json::Value>,
    ) -> Result<()> {
        if !self.supports(problem_type) {
            return Err(ClientError::ProblemStructure {
                solver: self.name().into(),
                detail: format!("problem type {} not supported", problem_type.as_str()),
            });
        }
        for (name, value) in params {
            if !name.starts_with("x_") && !self.properties.parameters.contains_key(name) {
                return Err(ClientError::UnknownParameter {
                    solver: self.name().into(),
                    name: name.clone(),
                });
            }
            self.check_range(name, value)?;
        }
        Ok(())
    }

    fn check_range(&self, name: &str, value: &serde_json::Value) -> Result<()> {
        let range = match name {
            "num_reads" => self
                .properties
                .num_reads_range
                .map(|[a, b]| [a as f64, b as f64]),
            "annealing_time" => self.properties.annealing_time_range,
            _ => None,
        };
        let (Some([lo, hi]), Some(v)) = (range, value.as_f64()) else {
            return Ok(());
        };
        if (lo..=hi).contains(&v) {
            Ok(())
        } else {
            Err(ClientError::ParameterOutOfRange {
                name: name.into(),
                value: value.to_string(),
                range: format!("[{lo}, {hi}]"),
            })
        }
    }
}

/// Simple feature filters for choosing a solver; every set field must hold.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverFilter {
    /// Exact name.
    #[serde(default)]
    pub name: Option<String>,
    /// Topology type (`"chimera"`, `"pegasus"`).
    #[serde(default)]
    pub topology: Option<String>,
    /// At least this many working qubits.
    #[serde(default)]
    pub min_qubits: Option<usize>,
    /// Online only (the default in the official client); `None` means true.
    #[serde(default)]
    pub online: Option<bool>,
    /// QPU only.
    #[serde(default)]
    pub qpu: Option<bool>,
    /// Supports this problem type.
    #[serde(default)]
    pub problem_type: Option<ProblemType>,
}

impl SolverFilter {
    /// A filter on the name alone.
    pub fn named(name: impl Into<String>) -> Self {
        SolverFilter {
            name: Some(name.into()),
            ..Self::default()
        }
    }

    /// Whether `solver` passes.
    pub fn accepts(&self, solver: &SolverDescription) -> bool {
        self.name.as_ref().is_none_or(|n| n == solver.name())
            && self.topology.as_ref().is_none_or(|t| {
                solver
                    .properties
                    .topology
                    .as_ref()
                    .is_some_and(|top| &top.kind == t)
            })
            && self
                .min_qubits
                .is_none_or(|m| solver.num_active_qubits() >= m)
            && (solver.online() || !self.online.unwrap_or(true))
            && self.qpu.is_none_or(|q| solver.is_qpu() == q)
            && self.problem_type.is_none_or(|t| solver.supports(t))
    }

    /// Chooses among `solvers` as the official client does: the passing solver with the lowest
    /// `avg_load` (ties keep the server's order).
    pub fn select(&self, solvers: &[SolverDescription]) -> Result<SolverDescription> {
        solvers
            .iter()
            .filter(|s| self.accepts(s))
            .min_by(|a, b| {
                let load = |s: &SolverDescription| s.avg_load.unwrap_or(0.0);
                load(a).total_cmp(&load(b))
            })
            .cloned()
            .ok_or_else(|| ClientError::NoSolver {
                filter: format!("{self:?}"),
            })
    }

    /// Parses the `solver` option as the official client does: a JSON object of filters, else
    /// a name (`name;graph_id=...` keeps the name).
    pub fn parse(text: &str) -> Result<Self> {
        let text = text.trim();
        if text.starts_with('{') {
            serde_json::from_str(text).map_err(|e| ClientError::Config {
                field: "solver".into(),
                detail: format!("not a filter object: {e}"),
            })
        } else {
            let name = text.split(';').next().unwrap_or(text);
            Ok(Self::named(name))
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn solver(name: &str, load: f64, online: bool) -> SolverDescription {
        serde_json::from_value(serde_json::json!({
            "identity": {"name": name, "version": {"graph_id": "g1"}},
            "status": if online { "ONLINE" } else { "OFFLINE" },
            "avg_load": load,
            "properties": {
                "category": "qpu",
                "qubits": [0, 1, 4, 5],
                "couplers": [[0, 4], [0, 5], [1, 4], [1, 5]],
                "num_qubits": 8,
                "topology": {"type": "chimera", "shape": [1, 1, 4]},
                "supported_problem_types": ["ising", "qubo"],
                "parameters": {"num_reads": "", "answer_mode": "", "auto_scale": ""},
                "num_reads_range": [1, 100],
                "chip_id": "mock"
            }
        }))
        .unwrap()
    }

    #[test]
    fn selection_follows_the_official_rules() {
        let solvers = [
            solver("a", 0.5, true),
            solver("b", 0.1, true),
            solver("c", 0.0, false),
        ];
        assert_eq!(
            SolverFilter::default().select(&solvers).unwrap().name(),
            "b"
        );
        let any = SolverFilter {
            online: Some(false),
            ..SolverFilter::default()
        };
        assert_eq!(any.select(&solvers).unwrap().name(), "c");
        let big = SolverFilter {
            min_qubits: Some(5),
            ..SolverFilter::default()
        };
        assert!(matches!(
            big.select(&solvers),
            Err(ClientError::NoSolver { .. })
        ));
        assert_eq!(
            SolverFilter::parse("a;graph_id=g1").unwrap(),
            SolverFilter::named("a")
        );
        let json = SolverFilter::parse(r#"{"topology": "pegasus", "min_qubits": 5000}"#).unwrap();
        assert_eq!(json.topology.as_deref(), Some("pegasus"));
        assert!(SolverFilter::parse(r#"{"num_qubits__gt": 5}"#).is_err());
        assert_eq!(solvers[0].identity.to_string(), "a;graph_id=g1");
        assert_eq!(solvers[0].properties.other["chip_id"], "mock");
    }

    #[test]
    fn problems_and_parameters_are_checked_locally() {
        let s = solver("a", 0.0, true);
        let ok =
            StructuredProblem::new(ProblemType::Ising, [(0, 1.0)], [(4, 0, -1.0)], 0.0).unwrap();
        let mut params = BTreeMap::from([("num_reads".to_string(), serde_json::json!(10))]);
        s.check_problem(&ok, &params).unwrap();
        params.insert("x_seed".into(), serde_json::json!(3));
        s.check_problem(&ok, &params).unwrap();
        params.insert("anneal_offsets".into(), serde_json::json!([]));
        let err = s.check_problem(&ok, &params).unwrap_err();
        assert!(err.to_string().contains("\"anneal_offsets\""), "{err}");
        let too_many = BTreeMap::from([("num_reads".to_string(), serde_json::json!(1000))]);
        let err = s.check_problem(&ok, &too_many).unwrap_err();
        assert!(err.to_string().contains("num_reads = 1000"), "{err}");
        let off = StructuredProblem::new(ProblemType::Ising, [], [(0, 1, -1.0)], 0.0).unwrap();
        assert!(matches!(
            s.check_problem(&off, &BTreeMap::new()),
            Err(ClientError::ProblemStructure { .. })
        ));
        let graph = s.working_graph().unwrap();
        assert_eq!(graph.nodes(), &[0, 1, 4, 5]);
        assert_eq!(graph.edges().len(), 4);
    }
}
