//! The shipped study configs, mutated at random (a key deleted, a value replaced by NaN, an
//! infinity, a huge, negative or zero number, an empty list, a wrong type, an unknown key
//! beside it): loading and checking each must give `Ok` or an error naming the mutated key,
//! never a panic, and an accepted config holds no non-finite number.

use std::path::PathBuf;

use proptest::prelude::*;
use toml::Value;

/// One step of a path into a TOML document.
#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

/// Every leaf's path (tables and arrays are walked; their elements are leaves or more tables).
fn leaves(value: &Value, path: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    match value {
        Value::Table(table) => {
            for (key, v) in table {
                path.push(Step::Key(key.clone()));
                leaves(v, path, out);
                path.pop();
            }
        }
        Value::Array(items) => {
            out.push(path.clone());
            for (i, v) in items.iter().enumerate() {
                path.push(Step::Index(i));
                leaves(v, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

/// The last table key on `path` (an array element is named by its array's key).
fn key_of(path: &[Step]) -> String {
    path.iter()
        .rev()
        .find_map(|s| match s {
            Step::Key(k) => Some(k.clone()),
            Step::Index(_) => None,
        })
        .unwrap_or_default()
}

/// What a mutation does at its path.
#[derive(Debug, Clone)]
enum Mutation {
    Delete,
    Replace(Value),
    UnknownSibling,
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        Just(Mutation::Delete),
        Just(Mutation::UnknownSibling),
        prop::sample::select(vec![
            Value::Float(f64::NAN),
            Value::Float(f64::INFINITY),
            Value::Float(f64::NEG_INFINITY),
            Value::Float(1e308),
            Value::Float(-1e308),
            Value::Float(-1.0),
            Value::Float(0.0),
            Value::Float(1e-310),
            Value::Integer(-1),
            Value::Integer(0),
            Value::Integer(i64::MAX),
            Value::Array(Vec::new()),
            Value::String("x".into()),
            Value::Boolean(true),
        ])
        .prop_map(Mutation::Replace),
    ]
}

/// Applies `mutation` at `path` of `doc` (the path's parent must exist).
fn apply(doc: &mut Value, path: &[Step], mutation: &Mutation) {
    let Some((last, parent_path)) = path.split_last() else {
        return;
    };
    let mut parent = doc;
    for step in parent_path {
        parent = match (step, parent) {
            (Step::Key(k), Value::Table(t)) => match t.get_mut(k) {
                Some(v) => v,
                None => return,
            },
            (Step::Index(i), Value::Array(a)) => match a.get_mut(*i) {
                Some(v) => v,
                None => return,
            },
            _ => return,
        };
    }
    match (last, parent, mutation) {
        (Step::Key(k), Value::Table(t), Mutation::Delete) => {
            t.remove(k);
        }
        (Step::Index(i), Value::Array(a), Mutation::Delete) if *i < a.len() => {
            a.remove(*i);
        }
        (Step::Key(k), Value::Table(t), Mutation::UnknownSibling) => {
            t.insert(format!("{k}_unknown"), Value::Integer(1));
        }
        (Step::Key(k), Value::Table(t), Mutation::Replace(v)) => {
            t.insert(k.clone(), v.clone());
        }
        (Step::Index(i), Value::Array(a), Mutation::Replace(v)) if *i < a.len() => {
            a[*i] = v.clone();
        }
        _ => {}
    }
}

/// The paths (as `a.b[2].c`) of every non-finite float of `value`, with the value.
fn non_finite(value: &Value, path: &str, out: &mut Vec<(String, f64)>) {
    match value {
        Value::Float(x) if !x.is_finite() => out.push((path.to_owned(), *x)),
        Value::Table(t) => {
            for (k, v) in t {
                non_finite(v, &format!("{path}.{k}"), out);
            }
        }
        Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                non_finite(v, &format!("{path}[{i}]"), out);
            }
        }
        _ => {}
    }
}

fn shipped(name: &str) -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../configs/{name}.toml"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    toml::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Loads and checks one mutated document as `cargo xtask experiment` would (before anything is
/// written): `Ok(resolved config)` or the error's text.
type Checker = fn(&str) -> Result<Value, String>;

fn study_a(text: &str) -> Result<Value, String> {
    let config: crate::study_a::StudyConfig = toml::from_str(text).map_err(|e| format!("{e:#}"))?;
    crate::study_a::validate(&config).map_err(|e| format!("{e:#}"))?;
    Value::try_from(&config).map_err(|e| format!("{e:#}"))
}

fn study_b(text: &str) -> Result<Value, String> {
    let config: crate::study_b::StudyConfig = toml::from_str(text).map_err(|e| format!("{e:#}"))?;
    crate::study_b::validate(&config).map_err(|e| format!("{e:#}"))?;
    Value::try_from(&config).map_err(|e| format!("{e:#}"))
}

fn study_c(text: &str) -> Result<Value, String> {
    let config: crate::study_c::StudyConfig = toml::from_str(text).map_err(|e| format!("{e:#}"))?;
    crate::study_c::validate(&config).map_err(|e| format!("{e:#}"))?;
    Value::try_from(&config).map_err(|e| format!("{e:#}"))
}

/// A search config (`configs/tune/`) over Study A, as `cargo xtask tune` reads it.
fn tune_study_a(text: &str) -> Result<Value, String> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../configs/tune");
    let search =
        crate::tune::Search::parse("study-a", text, &dir, None).map_err(|e| format!("{e:#}"))?;
    search.resolved_value().map_err(|e| format!("{e:#}"))
}

/// Asserts the contract on one mutation of one shipped config.
fn assert_contract(
    name: &str,
    check: Checker,
    (pick, mutation): (prop::sample::Index, Mutation),
) -> Result<(), TestCaseError> {
    let mut doc = shipped(name);
    let mut paths = Vec::new();
    leaves(&doc, &mut Vec::new(), &mut paths);
    let path = pick.get(&paths).clone();
    apply(&mut doc, &path, &mutation);
    let text = toml::to_string(&doc).map_err(|e| TestCaseError::fail(e.to_string()))?;
    let outcome = std::panic::catch_unwind(|| check(&text));
    let key = key_of(&path);
    match outcome {
        Err(_) => Err(TestCaseError::fail(format!(
            "{name}: {mutation:?} at {path:?} panicked"
        ))),
        Ok(Ok(resolved)) => {
            // The one infinity a shipped config resolves to is a documented "no limit"
            // (`actor_grad_clip = inf`: no clipping, the default); an accepted mutation may hold
            // +inf only under such a key.
            let unmutated = check(&toml::to_string(&shipped(name)).unwrap_or_default())
                .map_err(|e| TestCaseError::fail(format!("{name} itself: {e}")))?;
            let (mut allowed, mut found) = (Vec::new(), Vec::new());
            non_finite(&unmutated, "", &mut allowed);
            non_finite(&resolved, "", &mut found);
            let last = |path: &str| path.rsplit('.').next().unwrap_or_default().to_owned();
            let sentinels: Vec<String> = allowed
                .iter()
                .filter(|(_, x)| *x == f64::INFINITY)
                .map(|(p, _)| last(p))
                .collect();
            prop_assert!(
                found
                    .iter()
                    .all(|(p, x)| *x == f64::INFINITY && sentinels.contains(&last(p))),
                "{name}: {mutation:?} at {path:?} accepted with non-finite numbers {found:?}"
            );
            Ok(())
        }
        Ok(Err(message)) => {
            // A value inside an internally tagged enum (an annealing `type`, a schedule
            // `shape`) loses its key in serde; TOML's error then shows the enclosing table's
            // header, line and column: that names the place.
            let located = message.contains("TOML parse error at line")
                && path
                    .iter()
                    .any(|s| matches!(s, Step::Key(k) if message.contains(k.as_str())));
            prop_assert!(
                message.contains(&key) || located,
                "{name}: {mutation:?} at {path:?}: the error does not name `{key}`: {message}"
            );
            Ok(())
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn mutated_study_a_configs_are_refused_by_name_or_accepted_finite(
        which in 0usize..3,
        pick in any::<prop::sample::Index>(),
        mutation in mutation(),
    ) {
        let name = ["study-a", "study-a-paper-code", "study-a-sqa"][which];
        assert_contract(name, study_a, (pick, mutation))?;
    }

    #[test]
    fn mutated_study_b_configs_are_refused_by_name_or_accepted_finite(
        which in 0usize..3,
        pick in any::<prop::sample::Index>(),
        mutation in mutation(),
    ) {
        let name = ["study-b", "study-b-paper-code", "study-b-qpu"][which];
        assert_contract(name, study_b, (pick, mutation))?;
    }

    #[test]
    fn mutated_study_c_configs_are_refused_by_name_or_accepted_finite(
        pick in any::<prop::sample::Index>(),
        mutation in mutation(),
    ) {
        assert_contract("study-c", study_c, (pick, mutation))?;
    }

    #[test]
    fn mutated_search_configs_are_refused_by_name_or_accepted_finite(
        pick in any::<prop::sample::Index>(),
        mutation in mutation(),
    ) {
        assert_contract("tune/study-a-ferl", tune_study_a, (pick, mutation))?;
    }
}
