//! The shipped AWAKE optics file, mutated line by line at random (lines deleted, duplicated,
//! swapped, cut short; a field replaced by NaN, an infinity, an overflowing, negative or zero
//! number, text or nothing): parsing it and building the line must give `Ok` with a finite
//! response matrix or an error naming the file, never a panic.

#![allow(clippy::unwrap_used)]

use beamline_envs::tfs::TfsTable;
use beamline_envs::{AwakeLine, Plane};
use proptest::prelude::*;

const FILE: &str = "awake_electron_tt43_twiss.tfs";

fn shipped() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/awake_electron_tt43_twiss.tfs"
    ))
    .unwrap()
}

/// One line mutation.
#[derive(Debug, Clone)]
enum Mutation {
    Delete,
    Duplicate,
    SwapWithNext,
    CutAt(usize),
    Field(usize, &'static str),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        Just(Mutation::Delete),
        Just(Mutation::Duplicate),
        Just(Mutation::SwapWithNext),
        any::<usize>().prop_map(Mutation::CutAt),
        (
            any::<usize>(),
            prop::sample::select(vec![
                "nan", "inf", "-inf", "1e400", "-1e400", "-1", "0", "1e-320", "x", "\"\"", "", "*",
                "$",
            ])
        )
            .prop_map(|(i, v)| Mutation::Field(i, v)),
    ]
}

fn apply(text: &str, line: usize, mutation: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let i = line % lines.len();
    match mutation {
        Mutation::Delete => {
            lines.remove(i);
        }
        Mutation::Duplicate => lines.insert(i, lines[i].clone()),
        Mutation::SwapWithNext => {
            let j = (i + 1) % lines.len();
            lines.swap(i, j);
        }
        Mutation::CutAt(at) => {
            let len = lines[i].len();
            let cut = lines[i].char_indices().map(|(k, _)| k).nth(at % (len + 1));
            lines[i].truncate(cut.unwrap_or(len));
        }
        Mutation::Field(k, value) => {
            let mut fields: Vec<String> = lines[i].split_whitespace().map(str::to_owned).collect();
            if !fields.is_empty() {
                let k = k % fields.len();
                fields[k] = (*value).to_owned();
                lines[i] = fields.join(" ");
            }
        }
    }
    lines.join("\n")
}

/// Parses and builds both planes; `Err` carries the message.
fn build(text: &str) -> Result<Vec<AwakeLine>, String> {
    let table = TfsTable::parse(text, FILE).map_err(|e| e.to_string())?;
    [Plane::Horizontal, Plane::Vertical]
        .into_iter()
        .map(|plane| AwakeLine::from_tfs(&table, plane).map_err(|e| e.to_string()))
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn mutated_optics_files_load_finite_or_fail_naming_the_file(
        mutations in prop::collection::vec((any::<usize>(), mutation()), 1..4),
    ) {
        let mut text = shipped();
        for (line, m) in &mutations {
            text = apply(&text, *line, m);
        }
        let outcome = std::panic::catch_unwind(|| build(&text));
        match outcome {
            Err(_) => prop_assert!(false, "{mutations:?} panicked"),
            Ok(Ok(lines)) => {
                for line in lines {
                    let r = line.response();
                    for i in 0..r.rows() {
                        for j in 0..r.cols() {
                            prop_assert!(r.get(i, j).is_finite(), "{mutations:?}: R[{i}][{j}]");
                        }
                    }
                }
            }
            Ok(Err(message)) => prop_assert!(message.contains(FILE), "{mutations:?}: {message}"),
        }
    }
}

#[test]
fn the_shipped_file_itself_loads() {
    assert_eq!(build(&shipped()).unwrap().len(), 2);
}

#[test]
fn the_mutations_reach_both_outcomes() {
    // The harness has power only if mutations both break the file and leave it loadable:
    // 400 single field mutations from a fixed generator, counted.
    let text = shipped();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 17) as usize
    };
    let (mut ok, mut refused) = (0, 0);
    for _ in 0..400 {
        let mutated = apply(&text, next(), &Mutation::Field(next(), "nan"));
        match build(&mutated) {
            Ok(_) => ok += 1,
            Err(_) => refused += 1,
        }
    }
    assert!(ok > 20 && refused > 20, "{ok} loaded, {refused} refused");
}
