//! Reading a batch request (`POST problems/`, `DELETE problems/`, `GET problems/?id=`) with its
//! work and memory bounded by its size: at most [`MAX_BATCH`] items, counted while the body is
//! parsed (an item past the bound is skipped over, never built), JSON trees built under a
//! budget of a small multiple of the body's size, and every echo of the request in an error
//! message cut short.
//!
//! Without these bounds a body of empty objects (`[{},{},...]`, 3 bytes an item) made one
//! error item per object, each a `serde_json` map of several hundred bytes: a 1 MiB body cost
//! the server 561 MB and 3.4 s, an 8 MiB one 4.88 GB.

use std::cell::Cell;
use std::fmt::{self, Write as _};

use serde::de::{self, DeserializeSeed, IgnoredAny, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Value};

/// The most items one batch request may hold: problems in a submission, ids in a cancellation
/// or a status query. SAPI's limit on a submission is documented nowhere we found (the spec
/// records none; the official client sends at most 20 problems a POST and 100 ids a poll); the
/// spec records that SAPI's API layer allows 1000 ids in a status query, and that bound is
/// taken here for every batch.
pub(crate) const MAX_BATCH: usize = 1000;

/// The JSON trees of one request may take at most this many bytes per byte of the body (plus
/// [`TREE_SLACK`]). A job's tree is mostly its maps' B-tree nodes (about 640 bytes each) and
/// its strings: the smallest solver's full job (chimera(1)) costs 7.4 times its text, a larger
/// solver's less (its `lin` and `quad` strings cost once); a body built to inflate (`{"":0}`
/// objects, about 95 times) is refused at the bound.
pub(crate) const TREE_BYTES_PER_BODY_BYTE: usize = 8;

/// The budget every request gets whatever its size, so that small bodies of small jobs never
/// meet the bound (1000 of the smallest full jobs take about 3.7 MB of tree).
pub(crate) const TREE_SLACK: usize = 4 << 20;

/// The most characters of the request an error message repeats (a name, a label, a value).
pub(crate) const ECHO_CHARS: usize = 64;

/// The most characters of one error item's message.
pub(crate) const MESSAGE_CHARS: usize = 256;

/// Why a batch body was not read.
#[derive(Debug)]
pub(crate) enum Refusal {
    /// Not JSON of the expected shape (a 400).
    Malformed(String),
    /// More than [`MAX_BATCH`] items (a 413).
    TooMany,
    /// Its trees would take more than the budget (a 413).
    TooLarge,
}

impl Refusal {
    /// The reason, naming the batch's items (`problems`, `ids`).
    pub(crate) fn describe(&self, items: &str) -> String {
        match self {
            Refusal::Malformed(e) => e.clone(),
            Refusal::TooMany => {
                format!("a request holds at most {MAX_BATCH} {items}; this one holds more")
            }
            Refusal::TooLarge => format!(
                "the body's JSON is too large for its size (at most {TREE_BYTES_PER_BODY_BYTE} \
                 bytes of parsed tree per byte of body, plus {} MiB)",
                TREE_SLACK >> 20
            ),
        }
    }
}

/// What parsing found past a bound (so that the refusal is told apart from malformed JSON).
#[derive(Default)]
struct Outcome {
    too_many: Cell<bool>,
    too_large: Cell<bool>,
}

impl Outcome {
    fn refusal(&self, e: serde_json::Error) -> Refusal {
        if self.too_many.get() {
            Refusal::TooMany
        } else if self.too_large.get() {
            Refusal::TooLarge
        } else {
            Refusal::Malformed(e.to_string())
        }
    }
}

/// The jobs of a submission: a JSON array of at most [`MAX_BATCH`] values, each built under
/// the body's tree budget.
pub(crate) fn jobs(body: &[u8]) -> Result<Vec<Value>, Refusal> {
    let outcome = Outcome::default();
    let budget = Budget {
        left: Cell::new(
            body.len()
                .saturating_mul(TREE_BYTES_PER_BODY_BYTE)
                .saturating_add(TREE_SLACK),
        ),
        outcome: &outcome,
    };
    parse(body, Jobs(&budget), &outcome)
}

/// The ids of a cancellation: a JSON array of at most [`MAX_BATCH`] strings.
pub(crate) fn ids(body: &[u8]) -> Result<Vec<String>, Refusal> {
    let outcome = Outcome::default();
    parse(body, Strings(&outcome), &outcome)
}

fn parse<'de, S: DeserializeSeed<'de>>(
    body: &'de [u8],
    seed: S,
    outcome: &Outcome,
) -> Result<S::Value, Refusal> {
    let mut deserializer = serde_json::Deserializer::from_slice(body);
    let value = seed
        .deserialize(&mut deserializer)
        .and_then(|v| deserializer.end().map(|()| v))
        .map_err(|e| outcome.refusal(e))?;
    Ok(value)
}

/// A JSON array of at most [`MAX_BATCH`] values, each built under the budget.
struct Jobs<'a>(&'a Budget<'a>);

impl<'de> DeserializeSeed<'de> for Jobs<'_> {
    type Value = Vec<Value>;

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Vec<Value>, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for Jobs<'_> {
    type Value = Vec<Value>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a JSON array of at most {MAX_BATCH} jobs")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<Value>, A::Error> {
        bounded(&mut seq, &self.0.outcome.too_many, |seq| {
            seq.next_element_seed(Tree(self.0))
        })
    }
}

/// At most [`MAX_BATCH`] items of `seq`, each read by `next`; one more item is skipped over,
/// not built, to tell whether there is one (then `too_many` is set and the read fails).
fn bounded<'de, A: SeqAccess<'de>, T>(
    seq: &mut A,
    too_many: &Cell<bool>,
    mut next: impl FnMut(&mut A) -> Result<Option<T>, A::Error>,
) -> Result<Vec<T>, A::Error> {
    let mut items = Vec::new();
    loop {
        if items.len() == MAX_BATCH {
            return match seq.next_element::<IgnoredAny>()? {
                None => Ok(items),
                Some(IgnoredAny) => {
                    too_many.set(true);
                    Err(de::Error::custom("too many items"))
                }
            };
        }
        match next(seq)? {
            Some(item) => items.push(item),
            None => return Ok(items),
        }
    }
}

/// A JSON array of at most [`MAX_BATCH`] strings.
struct Strings<'a>(&'a Outcome);

impl<'de> DeserializeSeed<'de> for Strings<'_> {
    type Value = Vec<String>;

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Vec<String>, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for Strings<'_> {
    type Value = Vec<String>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a JSON array of at most {MAX_BATCH} ids")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<String>, A::Error> {
        bounded(&mut seq, &self.0.too_many, |seq| {
            seq.next_element::<String>()
        })
    }
}

/// The bytes of tree a request may still build.
struct Budget<'a> {
    left: Cell<usize>,
    outcome: &'a Outcome,
}

/// What one `serde_json::Value` costs besides what it owns (64-bit: 32 bytes).
const VALUE_BYTES: usize = std::mem::size_of::<Value>();

/// One node of a map's B-tree (`serde_json::Map` is a `BTreeMap<String, Value>`): 11 keys and
/// 11 values and a header, about 632 bytes. A node holds 5 to 11 entries.
const MAP_NODE_BYTES: usize = 11 * (std::mem::size_of::<String>() + VALUE_BYTES) + 16;

impl Budget<'_> {
    fn spend<E: de::Error>(&self, bytes: usize) -> Result<(), E> {
        match self.left.get().checked_sub(bytes) {
            Some(left) => {
                self.left.set(left);
                Ok(())
            }
            None => {
                self.outcome.too_large.set(true);
                Err(E::custom("the body's JSON is too large for its size"))
            }
        }
    }
}

/// Reads one JSON value as `serde_json::Value` does, charging the budget for every allocation
/// before making it (its own slot in the parent is charged by the parent).
#[derive(Clone, Copy)]
struct Tree<'a>(&'a Budget<'a>);

impl<'de> DeserializeSeed<'de> for Tree<'_> {
    type Value = Value;

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Tree<'_> {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }

    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(Value::from(v))
    }

    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(Value::from(v))
    }

    fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
        Ok(Value::from(v))
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<Value, E> {
        self.0.spend(v.len())?;
        Ok(Value::String(v.to_owned()))
    }

    fn visit_string<E: de::Error>(self, v: String) -> Result<Value, E> {
        self.0.spend(v.len())?;
        Ok(Value::String(v))
    }

    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }

    fn visit_none<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }

    fn visit_some<D: de::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        self.deserialize(d)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items: Vec<Value> = Vec::new();
        while let Some(item) = seq.next_element_seed(self)? {
            if items.len() == items.capacity() {
                // This push reallocates: charge the new buffer (the old one is freed).
                let grown = (items.capacity() * 2).max(4);
                self.0.spend(grown * VALUE_BYTES)?;
                items.reserve_exact(grown - items.len());
            }
            items.push(item);
        }
        Ok(Value::Array(items))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut entries = Map::new();
        while let Some(key) = map.next_key::<String>()? {
            // A node per 5 entries at worst (a node is at least half full once split).
            if entries.len().is_multiple_of(5) {
                self.0.spend(MAP_NODE_BYTES)?;
            }
            self.0.spend(key.len())?;
            let value = map.next_value_seed(self)?;
            entries.insert(key, value);
        }
        Ok(Value::Object(entries))
    }
}

/// `value` as it prints (`Display`), cut to [`ECHO_CHARS`] characters with `...` where cut; the
/// cut text is all that is ever formatted, whatever the value's size.
pub(crate) fn echo(value: impl fmt::Display) -> String {
    cut(value, ECHO_CHARS)
}

/// An error item's message cut to [`MESSAGE_CHARS`] characters.
pub(crate) fn message(text: &str) -> String {
    cut(text, MESSAGE_CHARS)
}

fn cut(value: impl fmt::Display, max: usize) -> String {
    struct Capped {
        text: String,
        chars: usize,
        max: usize,
        cut: bool,
    }
    impl fmt::Write for Capped {
        fn write_str(&mut self, s: &str) -> fmt::Result {
            for c in s.chars() {
                if self.chars == self.max {
                    self.cut = true;
                    return Err(fmt::Error);
                }
                self.text.push(c);
                self.chars += 1;
            }
            Ok(())
        }
    }
    let mut capped = Capped {
        text: String::new(),
        chars: 0,
        max,
        cut: false,
    };
    // An error here is the cap stopping the formatting.
    let _ = write!(capped, "{value}");
    if capped.cut {
        capped.text.push_str("...");
    }
    capped.text
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn items(n: usize) -> Vec<u8> {
        let mut body = b"[".to_vec();
        for i in 0..n {
            if i > 0 {
                body.push(b',');
            }
            body.extend_from_slice(b"{}");
        }
        body.push(b']');
        body
    }

    #[test]
    fn a_batch_holds_at_most_the_bound() {
        assert_eq!(jobs(&items(MAX_BATCH)).unwrap().len(), MAX_BATCH);
        assert!(matches!(jobs(&items(MAX_BATCH + 1)), Err(Refusal::TooMany)));
        assert!(jobs(b"[]").unwrap().is_empty());
        let ids_body = |n: usize| {
            serde_json::to_vec(&(0..n).map(|i| i.to_string()).collect::<Vec<_>>()).unwrap()
        };
        assert_eq!(ids(&ids_body(MAX_BATCH)).unwrap().len(), MAX_BATCH);
        assert!(matches!(
            ids(&ids_body(MAX_BATCH + 1)),
            Err(Refusal::TooMany)
        ));
    }

    #[test]
    fn the_trees_are_what_serde_json_builds() {
        let text = r#"[{"solver":{"name":"s","version":{"graph_id":"ab"}},"type":"ising",
            "data":{"format":"qp","lin":"AAAA","quad":"","offset":-1.5},"params":{"num_reads":
            10,"x_seed":18446744073709551615,"t":-3,"n":null,"b":true,"l":[1,[2],{}]},"label":"é\n"}]"#;
        let expected: Vec<Value> = serde_json::from_str(text).unwrap();
        assert_eq!(jobs(text.as_bytes()).unwrap(), expected);
    }

    #[test]
    fn malformed_bodies_are_told_apart_from_refusals() {
        for body in [&b"{}"[..], b"[", b"[{}", b"[{}] x", b"", b"[1,]"] {
            assert!(matches!(jobs(body), Err(Refusal::Malformed(_))), "{body:?}");
        }
        assert!(matches!(ids(b"[1]"), Err(Refusal::Malformed(_))));
    }

    #[test]
    fn a_tree_built_to_inflate_is_refused() {
        // 1 MiB of `{"":0}` in one job: about 95 bytes of tree per byte.
        let mut body = br#"[{"x":["#.to_vec();
        while body.len() < 1 << 20 {
            body.extend_from_slice(br#"{"":0},"#);
        }
        body.extend_from_slice(br#"{"":0}]}]"#);
        assert!(matches!(jobs(&body), Err(Refusal::TooLarge)));
        // The same bytes as one string are cheap.
        let mut body = br#"[{"x":""#.to_vec();
        body.resize(1 << 20, b'a');
        body.extend_from_slice(br#""}]"#);
        assert_eq!(jobs(&body).unwrap().len(), 1);
    }

    /// The bytes of tree `body`'s jobs are charged.
    fn charged(body: &[u8]) -> usize {
        let outcome = Outcome::default();
        let full = usize::MAX / 2;
        let budget = Budget {
            left: Cell::new(full),
            outcome: &outcome,
        };
        parse(body, Jobs(&budget), &outcome).unwrap();
        full - budget.left.get()
    }

    #[test]
    fn real_jobs_are_charged_a_few_times_their_text() {
        // The smallest solver's job, every qubit and coupler set (chimera(1): 8 and 16).
        let solver = crate::server::SimulatedSolver::chimera("sim_chimera_1", 1).unwrap();
        let description = solver.description().unwrap();
        let properties = &description.properties;
        let problem = crate::codec::StructuredProblem::new(
            crate::codec::ProblemType::Ising,
            properties.qubits.iter().map(|&q| (q, 0.5)),
            properties.couplers.iter().map(|&(a, b)| (a, b, -1.0)),
            0.0,
        )
        .unwrap();
        let data = crate::codec::encode_problem(&problem, &properties.qubits, &properties.couplers)
            .unwrap();
        let job = serde_json::json!({
            "solver": description.identity, "type": "ising", "data": data,
            "params": {"num_reads": 100, "answer_mode": "raw"}, "label": "qbm-rl-0123456789",
        });
        let body = serde_json::to_vec(&vec![job; MAX_BATCH]).unwrap();
        let per_byte = charged(&body) as f64 / body.len() as f64;
        assert!(per_byte < 8.0, "{per_byte} bytes of tree per byte");
        assert!(jobs(&body).is_ok());
    }

    #[test]
    fn echoes_are_cut() {
        assert_eq!(echo("short"), "short");
        let long = "é".repeat(1000);
        let cut = echo(&long);
        assert_eq!(cut.chars().count(), ECHO_CHARS + 3);
        assert!(cut.ends_with("..."));
        assert_eq!(
            message(&"x".repeat(MESSAGE_CHARS)),
            "x".repeat(MESSAGE_CHARS)
        );
    }
}
