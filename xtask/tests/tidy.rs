//! Tidy checks over the whole workspace, in rust-analyzer's manner: cheap tests of what the
//! docs and the module structure promise.
//!
//! - every path the docs name (`crates/...`, `xtask/...`, `docs/...`, `configs/...`, ...) exists;
//! - every study in the table of studies has a search objective;
//! - no import cycle between modules: none at all in `sqa`, and elsewhere none but between a
//!   module and its own submodules (a parent holding the types its children share).

#![allow(clippy::unwrap_used)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The Markdown files whose paths are checked: the README, `docs/` and every crate's README.
fn markdown_files() -> Vec<PathBuf> {
    let root = root();
    let mut files = vec![root.join("README.md"), root.join("configs/README.md")];
    for dir in ["docs", "crates"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "md") {
                files.push(path);
            } else if path.join("README.md").exists() {
                files.push(path.join("README.md"));
            }
        }
    }
    files
}

/// The workspace paths a Markdown text names in backticks or as link targets.
fn named_paths(text: &str) -> Vec<String> {
    const ROOTS: [&str; 7] = [
        "crates/", "xtask/", "benches/", "docs/", "configs/", ".ci/", "results/",
    ];
    let mut paths = Vec::new();
    let mut take = |candidate: &str| {
        let candidate = candidate.trim_end_matches([',', '.', ':']);
        let plain = candidate
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-".contains(c));
        // `configs/NAME.toml`: a placeholder, not a path.
        let placeholder = candidate
            .split(['/', '.', '-'])
            .any(|w| w.len() > 1 && w.chars().all(|c| c.is_ascii_uppercase()));
        if plain && !placeholder && ROOTS.iter().any(|r| candidate.starts_with(r)) {
            paths.push(candidate.to_owned());
        }
    };
    for (i, piece) in text.split('`').enumerate() {
        if i % 2 == 1 {
            take(piece);
        }
    }
    for link in text.split("](").skip(1) {
        if let Some(end) = link.find(')') {
            take(&link[..end]);
        }
    }
    paths
}

#[test]
fn every_path_the_docs_name_exists() {
    let root = root();
    let mut missing = Vec::new();
    let mut checked = 0;
    for file in markdown_files() {
        let text = std::fs::read_to_string(&file).unwrap();
        for path in named_paths(&text) {
            // Results are written by runs, not committed.
            if path.starts_with("results/") {
                continue;
            }
            checked += 1;
            let relative = file.parent().unwrap().join(&path);
            if !root.join(&path).exists() && !relative.exists() {
                missing.push(format!("{}: {path}", file.display()));
            }
        }
    }
    assert!(
        checked > 50,
        "only {checked} paths found: the scan is broken"
    );
    assert!(
        missing.is_empty(),
        "paths the docs name that do not exist:\n{}",
        missing.join("\n")
    );
}

#[test]
fn every_study_in_the_table_has_a_search_objective() {
    let names = studies::experiment::names();
    assert!(names.len() >= 2, "{names:?}");
    for name in names {
        let tune: studies::tune::TuneConfig =
            toml::from_str("algorithm = \"x\"\nbudgets = [1]\n[params]\n").unwrap();
        let plan = studies::tune::TrialPlan {
            algorithm: "x".into(),
            budgets: vec![1],
            runs: 1,
            tune,
            threads: None,
        };
        if let Err(e) = studies::experiment::objective(name, plan) {
            panic!("{name}: no search objective: {e:#}");
        }
    }
}

/// A crate's modules by path (`""` the crate root, `a::b`), each with its file.
fn modules(src: &Path) -> BTreeMap<String, PathBuf> {
    let mut modules = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let relative = path.strip_prefix(src).unwrap().with_extension("");
            let mut parts: Vec<String> = relative
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            if matches!(
                parts.last().map(String::as_str),
                Some("lib" | "main" | "mod")
            ) {
                parts.pop();
            }
            modules.insert(parts.join("::"), path);
        }
    }
    modules
}

/// The code of a module's file without comments and without the items under `#[cfg(test)]`
/// (test modules, test-only helpers).
fn code(text: &str) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let mut code = String::new();
    let mut i = 0;
    while i < lines.len() {
        let trimmed = lines[i].trim_start();
        if trimmed.starts_with("#[cfg(test)]") {
            // The item it guards: further attributes, then up to its `;` or closing brace.
            i += 1;
            while i < lines.len() && lines[i].trim_start().starts_with("#[") {
                i += 1;
            }
            let mut depth = 0i64;
            while i < lines.len() {
                let line = lines[i].split("//").next().unwrap_or_default();
                depth += line.matches('{').count() as i64 - line.matches('}').count() as i64;
                i += 1;
                if depth <= 0 && (line.contains('}') || line.trim_end().ends_with(';')) {
                    break;
                }
            }
            continue;
        }
        if !trimmed.starts_with("//") {
            code.push_str(lines[i].split("//").next().unwrap_or_default());
            code.push('\n');
        }
        i += 1;
    }
    code
}

/// The paths `a::b::c` in `code` (identifiers joined by `::`; `{` and `*` end one).
fn paths(code: &str) -> Vec<Vec<String>> {
    let bytes: Vec<char> = code.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    while i < bytes.len() {
        if !ident(bytes[i]) || (i > 0 && (ident(bytes[i - 1]) || bytes[i - 1] == ':')) {
            i += 1;
            continue;
        }
        let mut segments = Vec::new();
        loop {
            let start = i;
            while i < bytes.len() && ident(bytes[i]) {
                i += 1;
            }
            segments.push(bytes[start..i].iter().collect::<String>());
            if i + 2 < bytes.len() && bytes[i] == ':' && bytes[i + 1] == ':' && ident(bytes[i + 2])
            {
                i += 2;
            } else {
                break;
            }
        }
        let more = i + 1 < bytes.len() && bytes[i] == ':' && bytes[i + 1] == ':';
        if segments.len() > 1 || more {
            out.push(segments);
        }
    }
    out
}

/// The modules `module` refers to: `crate::...`, `super::...` and its own submodules by name,
/// each resolved to the deepest module the path names.
fn references(module: &str, code: &str, modules: &BTreeMap<String, PathBuf>) -> BTreeSet<String> {
    let parent: Vec<&str> = module.split("::").filter(|s| !s.is_empty()).collect();
    let deepest = |base: Vec<String>, rest: &[String]| {
        let mut best = None;
        for k in 0..=rest.len() {
            let mut path = base.clone();
            path.extend(rest[..k].iter().cloned());
            let name = path.join("::");
            if modules.contains_key(&name) && !(k == 0 && base.is_empty()) {
                best = Some(name);
            }
        }
        best
    };
    let mut out = BTreeSet::new();
    for path in paths(code) {
        let found = match path[0].as_str() {
            "crate" => deepest(Vec::new(), &path[1..]),
            "super" => {
                let base: Vec<String> = parent[..parent.len().saturating_sub(1)]
                    .iter()
                    .map(|s| (*s).to_owned())
                    .collect();
                deepest(base.clone(), &path[1..]).or(Some(base.join("::")))
            }
            first => {
                let own: Vec<String> = parent.iter().map(|s| (*s).to_owned()).collect();
                let child = [own.clone(), vec![first.to_owned()]].concat().join("::");
                modules
                    .contains_key(&child)
                    .then(|| deepest(own, &path).unwrap_or(child))
            }
        };
        if let Some(found) = found.filter(|f| f != module) {
            out.insert(found);
        }
    }
    out
}

/// The strongly connected components of more than one module (Tarjan's algorithm).
fn cycles(graph: &BTreeMap<String, BTreeSet<String>>) -> Vec<Vec<String>> {
    struct State<'g> {
        graph: &'g BTreeMap<String, BTreeSet<String>>,
        index: BTreeMap<&'g str, usize>,
        low: BTreeMap<&'g str, usize>,
        stack: Vec<&'g str>,
        on_stack: BTreeSet<&'g str>,
        found: Vec<Vec<String>>,
    }
    fn visit<'g>(s: &mut State<'g>, v: &'g str) {
        let i = s.index.len();
        s.index.insert(v, i);
        s.low.insert(v, i);
        s.stack.push(v);
        s.on_stack.insert(v);
        for w in s.graph.get(v).into_iter().flatten() {
            let w = w.as_str();
            if !s.index.contains_key(w) {
                visit(s, w);
                let low = s.low[v].min(s.low[w]);
                s.low.insert(v, low);
            } else if s.on_stack.contains(w) {
                let low = s.low[v].min(s.index[w]);
                s.low.insert(v, low);
            }
        }
        if s.low[v] == s.index[v] {
            let mut component = Vec::new();
            while let Some(w) = s.stack.pop() {
                s.on_stack.remove(w);
                component.push(w.to_owned());
                if w == v {
                    break;
                }
            }
            if component.len() > 1 {
                component.sort();
                s.found.push(component);
            }
        }
    }
    let mut state = State {
        graph,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        found: Vec::new(),
    };
    for v in graph.keys() {
        if !state.index.contains_key(v.as_str()) {
            visit(&mut state, v);
        }
    }
    state.found
}

fn import_cycles(src: &Path) -> Vec<Vec<String>> {
    let modules = modules(src);
    let graph = modules
        .iter()
        .map(|(m, file)| {
            let text = std::fs::read_to_string(file).unwrap();
            (m.clone(), references(m, &code(&text), &modules))
        })
        .collect();
    cycles(&graph)
}

#[test]
fn no_import_cycles_but_a_module_with_its_own_submodules() {
    let root = root();
    let mut sources = vec![root.join("xtask/src"), root.join("benches/src")];
    for entry in std::fs::read_dir(root.join("crates")).unwrap() {
        sources.push(entry.unwrap().path().join("src"));
    }
    let mut bad = Vec::new();
    for src in sources.iter().filter(|s| s.exists()) {
        for cycle in import_cycles(src) {
            // The shallowest member, and every other one inside it.
            let top = cycle.iter().min_by_key(|m| m.split("::").count()).unwrap();
            let nested = cycle
                .iter()
                .all(|m| m == top || m.starts_with(&format!("{top}::")));
            let strict = src.ends_with("sqa/src");
            if strict || !nested {
                bad.push(format!("{}: {}", src.display(), cycle.join(" <-> ")));
            }
        }
    }
    assert!(bad.is_empty(), "import cycles:\n{}", bad.join("\n"));
}

/// The checker finds the cycles it should: a parent and a child that use each other, and two
/// siblings through their parent's re-export.
#[test]
fn the_cycle_check_sees_a_cycle() {
    let dir = std::env::temp_dir().join(format!("xtask-tidy-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::write(dir.join("lib.rs"), "mod a;\nmod b;\nuse crate::b::X;\n").unwrap();
    std::fs::write(dir.join("a.rs"), "mod c;\npub fn f() { c::g(); }\n").unwrap();
    std::fs::write(
        dir.join("a/c.rs"),
        "use super::f;\n// crate::b is only a comment\n",
    )
    .unwrap();
    std::fs::write(dir.join("b.rs"), "pub(super) struct X;\n").unwrap();
    assert_eq!(
        import_cycles(&dir),
        vec![vec!["a".to_owned(), "a::c".to_owned()]]
    );
    std::fs::write(dir.join("b.rs"), "use crate::a::f;\n").unwrap();
    std::fs::write(dir.join("a/c.rs"), "use crate::b;\n").unwrap();
    assert_eq!(
        import_cycles(&dir),
        vec![vec!["a".to_owned(), "a::c".to_owned(), "b".to_owned()]]
    );
    let _ = std::fs::remove_dir_all(&dir);
}
