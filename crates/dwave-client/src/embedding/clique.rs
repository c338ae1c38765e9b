//! Native clique embeddings: `K_n` in Chimera, Pegasus and Zephyr from the lattice's lines.
//!
//! In all three lattices a qubit is a segment of a straight line: vertical qubits lie on
//! vertical lines, horizontal ones on horizontal lines, consecutive segments of a line are
//! coupled, and a vertical and a horizontal segment that cross are coupled (Chimera: a unit
//! cell's `K_{t,t}`; Pegasus: the internal couplers, each qubit crossing 12 lines; Zephyr: the
//! internal couplers, each qubit crossing `4t`). A clique follows the "triangle" construction
//! of Boothby, King and Roy (2016) for Chimera, on lines instead of cells: take `n` vertical
//! lines `V_0 < ... < V_{n-1}` and `n` horizontal lines `H_0 < ... < H_{n-1}`; the chain of
//! variable `i` runs along `V_i` from `H_0` to `H_i` and along `H_i` from `V_i` to `V_{n-1}`.
//! Both parts meet at `(V_i, H_i)`, and for `i < j` the vertical part of `j` crosses the
//! horizontal part of `i` at `(V_j, H_i)`: every pair of chains touches. The first chain needs
//! only its horizontal part and the last only its vertical one.
//!
//! A Zephyr line holds two tracks of qubits, offset by half a qubit, each coupled to both
//! tracks of every line it crosses; each track is then a line of its own, so that one line
//! carries two chains side by side (half the lines, chains about half as long). Where dead
//! qubits leave no such window, the lines with both tracks are tried, each chain taking
//! whichever track covers its span.
//!
//! The lines are a window of `n` consecutive lines of each orientation, in either direction
//! (the four corners of the triangle); every window is scored by its longest chain and then
//! its qubit count, and the best windows are checked against the working graph (missing qubits
//! and couplers) until one holds. Chains come out about `n / t + 2` qubits long in Chimera
//! (`t` the shore; `m + 1` for `K_{4m}` in `chimera(m, m, 4)`, the paper's figure), about
//! `n / 12 + 2` in Pegasus and `n / (4t) + 2` in Zephyr (`K_48` in Zephyr-12: 5).
//!
//! A complete bipartite `K_{a,b}` (a clamped QBM's visible-hidden layer, an RBM) takes a
//! rectangle instead of a triangle: `a` vertical lines and `b` horizontal ones, the chain of
//! each vertical variable running along its line across all `b` horizontal lines, and of each
//! horizontal variable across all `a` vertical ones, so that every vertical chain crosses every
//! horizontal one. Chains come out `ceil(b / t)` and `ceil(a / t)` qubits long in Chimera where
//! the window is aligned with the cells (`K_{20,20}` in Chimera: 5, where the clique path's
//! `K_40` takes 11), about `b / 12 + 1` in Pegasus.

use std::collections::HashMap;
use std::sync::Mutex;

use ising_model::Ising;
use ising_model::topology::{
    Chimera, ChimeraCoord, HardwareGraph, Pegasus, PegasusCoord, Topology, Zephyr, ZephyrCoord,
};

use super::heuristic::Deadline;
use super::{Embedding, EmbeddingError};
use std::time::{Duration, Instant};

/// Vertical offsets of Pegasus lines by minor index `k` (dwave-networkx's default `S0`).
const PEGASUS_S0: [usize; 12] = [2, 2, 2, 2, 10, 10, 10, 10, 6, 6, 6, 6];
/// Horizontal offsets (`S1`).
const PEGASUS_S1: [usize; 12] = [6, 6, 6, 6, 2, 2, 2, 2, 10, 10, 10, 10];

/// How many of the best-scored windows are checked against the working graph before giving up.
const WINDOWS_CHECKED: usize = 256;

/// The most spare lines of each orientation a biclique's window may take beyond its `a` and `b`
/// (a window of `a + s` and `b + s` lines uses the first `a` and `b` of them whose qubits all
/// work over the window): broken lines are skipped instead of ruling out every window that
/// holds one. With 2 % of the qubits dead, a run of 27 intact consecutive lines of 7 qubits
/// each is rare; 27 of 31 are not.
const BICLIQUE_SPARE_LINES: usize = 8;

/// One qubit as a piece of its line: it crosses the perpendicular lines at positions
/// `lo..=hi`.
#[derive(Debug, Clone, Copy)]
struct Segment {
    qubit: usize,
    lo: usize,
    hi: usize,
}

/// A line of the lattice: its position among the lines of its orientation, and its tracks
/// (runs of consecutive, coupled segments; Zephyr has two per line, the others one). Only
/// working qubits are in a track.
#[derive(Debug, Clone)]
struct Line {
    position: usize,
    tracks: Vec<Vec<Segment>>,
}

impl Line {
    /// The fewest qubits of one track that cover positions `a..=b` with consecutive segments.
    fn cover(&self, a: usize, b: usize) -> Option<Vec<usize>> {
        let (a, b) = (a.min(b), a.max(b));
        self.tracks
            .iter()
            .filter_map(|track| {
                let start = track.iter().position(|s| s.lo <= a && a <= s.hi)?;
                let mut qubits = vec![track[start].qubit];
                let mut reach = track[start].hi;
                let mut next = start + 1;
                while reach < b {
                    let s = track.get(next).filter(|s| s.lo == reach + 1)?;
                    qubits.push(s.qubit);
                    reach = s.hi;
                    next += 1;
                }
                Some(qubits)
            })
            .min_by_key(Vec::len)
    }
}

/// Clique embeddings into one working graph, cached by clique size.
///
/// ```
/// use dwave_client::embedding::CliqueEmbedder;
/// use ising_model::topology::Chimera;
/// let graph = Chimera::new(4, 4, 4)?.graph();
/// let cliques = CliqueEmbedder::new(&graph)?;
/// let k16 = cliques.chains(16)?;
/// assert_eq!(k16.len(), 16);
/// assert_eq!(k16.iter().map(Vec::len).max(), Some(5)); // m + 1 for K_{4m}
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct CliqueEmbedder {
    graph: HardwareGraph,
    /// The ways to see the lattice as lines, tried in order (Zephyr: each track a line, then
    /// each line with its two tracks, which survives dead qubits where single tracks do not).
    lattices: Vec<Lattice>,
    cache: Mutex<HashMap<usize, Vec<Vec<usize>>>>,
}

/// The lattice as lines of each orientation, each sorted by position.
#[derive(Debug)]
struct Lattice {
    vertical: Vec<Line>,
    horizontal: Vec<Line>,
}

impl From<Lines> for Lattice {
    fn from((vertical, horizontal): Lines) -> Self {
        Lattice {
            vertical,
            horizontal,
        }
    }
}

impl CliqueEmbedder {
    /// The lines of `graph`'s lattice, with its working qubits only.
    pub fn new(graph: &HardwareGraph) -> Result<Self, EmbeddingError> {
        let lattices = match graph.topology() {
            Topology::Chimera(c) => vec![chimera_lines(&c, graph)?.into()],
            Topology::Pegasus(p) => vec![pegasus_lines(&p, graph)?.into()],
            Topology::Zephyr(z) => vec![
                zephyr_lines(&z, graph, ZephyrLines::Tracks)?.into(),
                zephyr_lines(&z, graph, ZephyrLines::Lines)?.into(),
            ],
        };
        Ok(CliqueEmbedder {
            graph: graph.clone(),
            lattices,
            cache: Mutex::new(HashMap::new()),
        })
    }

    /// Chains of a `K_n` minor (checked against the working graph), shortest longest chain
    /// first, then fewest qubits; an error when no window of the lattice holds one.
    pub fn chains(&self, n: usize) -> Result<Vec<Vec<usize>>, EmbeddingError> {
        if let Some(found) = self.cache.lock().ok().and_then(|c| c.get(&n).cloned()) {
            return Ok(found);
        }
        let complete = complete_graph(n)?;
        let embedding =
            self.embed_graph(&complete, &Deadline::after(Instant::now(), Duration::MAX))?;
        let chains = embedding.chains().to_vec();
        if let Ok(mut cache) = self.cache.lock() {
            cache.insert(n, chains.clone());
        }
        Ok(chains)
    }

    /// A clique embedding of `problem`'s variables (any graph on `n` variables is a subgraph
    /// of `K_n`), checked against the working graph for the couplers `problem` needs.
    pub fn embed(&self, problem: &Ising) -> Result<Embedding, EmbeddingError> {
        self.embed_until(problem, &Deadline::after(Instant::now(), Duration::MAX))
    }

    /// [`CliqueEmbedder::embed`], scoring windows only until `deadline` (then the best found
    /// so far are checked).
    pub(crate) fn embed_until(
        &self,
        problem: &Ising,
        deadline: &Deadline,
    ) -> Result<Embedding, EmbeddingError> {
        let n = problem.num_spins();
        if let Some(found) = self.cache.lock().ok().and_then(|c| c.get(&n).cloned()) {
            return Embedding::new(found, problem, &self.graph);
        }
        self.embed_graph(problem, deadline)
    }

    /// An upper bound on the clique sizes [`CliqueEmbedder::chains`] can find: a `K_n` needs
    /// `n` lines of each orientation (the lattice's boundary lines, short of qubits, often keep
    /// the largest clique below it).
    pub fn max_clique_lines(&self) -> usize {
        self.lattices
            .iter()
            .map(|l| l.vertical.len().min(l.horizontal.len()))
            .max()
            .unwrap_or(0)
    }

    fn embed_graph(
        &self,
        problem: &Ising,
        deadline: &Deadline,
    ) -> Result<Embedding, EmbeddingError> {
        let n = problem.num_spins();
        if n == 0 {
            return Embedding::new(Vec::new(), problem, &self.graph);
        }
        self.embed_shape(Shape::Clique(n), deadline, |chains| {
            Embedding::new(chains, problem, &self.graph)
        })
    }

    /// A biclique embedding of a bipartite `problem` whose variables split into `left` and
    /// `right` (every coupling between the two; any bipartite graph is a subgraph of
    /// `K_{|left|,|right|}`), checked against the working graph: the sides on the vertical and
    /// on the horizontal lines both tried, the shorter longest chain (then fewer qubits) kept.
    pub fn embed_bipartite(
        &self,
        problem: &Ising,
        left: &[usize],
        right: &[usize],
    ) -> Result<Embedding, EmbeddingError> {
        self.embed_bipartite_until(
            problem,
            left,
            right,
            &Deadline::after(Instant::now(), Duration::MAX),
        )
    }

    /// [`CliqueEmbedder::embed_bipartite`] until `deadline`.
    pub(crate) fn embed_bipartite_until(
        &self,
        problem: &Ising,
        left: &[usize],
        right: &[usize],
        deadline: &Deadline,
    ) -> Result<Embedding, EmbeddingError> {
        let n = problem.num_spins();
        let mut seen = vec![false; n];
        for &v in left.iter().chain(right) {
            if v >= n || std::mem::replace(&mut seen[v], true) {
                return Err(EmbeddingError::NotFound {
                    tries: 0,
                    elapsed_ms: 0,
                    reason: format!(
                        "the two sides must list each of the {n} variables once (variable {v})"
                    ),
                });
            }
        }
        if seen.iter().any(|s| !s) || left.is_empty() || right.is_empty() {
            return self.embed_graph(problem, deadline);
        }
        let place = |vertical: &[usize], horizontal: &[usize], chains: Vec<Vec<usize>>| {
            let mut by_variable = vec![Vec::new(); n];
            for (&v, chain) in vertical.iter().chain(horizontal).zip(chains) {
                by_variable[v] = chain;
            }
            Embedding::new(by_variable, problem, &self.graph)
        };
        let score = |e: &Embedding| {
            let chains = e.chains();
            (
                chains.iter().map(Vec::len).max().unwrap_or(0),
                chains.iter().map(Vec::len).sum::<usize>(),
            )
        };
        // Both orientations; the first's error is the answer when neither holds.
        let (mut best, mut first_error): (Option<Embedding>, Option<EmbeddingError>) = (None, None);
        for (vertical, horizontal) in [(left, right), (right, left)] {
            let shape = Shape::Biclique(vertical.len(), horizontal.len());
            match self.embed_shape(shape, deadline, |chains| {
                place(vertical, horizontal, chains)
            }) {
                Ok(e) if best.as_ref().is_none_or(|b| score(&e) < score(b)) => best = Some(e),
                Ok(_) => {}
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        match (best, first_error) {
            (Some(embedding), _) => Ok(embedding),
            (None, Some(error)) => Err(error),
            (None, None) => unreachable!("two orientations were tried"),
        }
    }

    /// The first of the best-scored windows for `shape` whose chains `accept` takes.
    fn embed_shape(
        &self,
        shape: Shape,
        deadline: &Deadline,
        accept: impl Fn(Vec<Vec<usize>>) -> Result<Embedding, EmbeddingError>,
    ) -> Result<Embedding, EmbeddingError> {
        let started = Instant::now();
        let not_found = |reason: String| EmbeddingError::NotFound {
            tries: 1,
            elapsed_ms: started.elapsed().as_millis(),
            reason,
        };
        let (nv, nh) = shape.lines();
        let fits = |l: &Lattice| nv <= l.vertical.len() && nh <= l.horizontal.len();
        if !self.lattices.iter().any(fits) {
            let needs = match shape {
                Shape::Clique(n) => format!("{n} lines of each orientation"),
                Shape::Biclique(..) => format!("{nv} vertical and {nh} horizontal lines"),
            };
            let most = self
                .lattices
                .iter()
                .max_by_key(|l| l.vertical.len().min(l.horizontal.len()));
            return Err(not_found(format!(
                "{shape} needs {needs}; {} has {} x {}",
                self.graph.topology(),
                most.map_or(0, |l| l.vertical.len()),
                most.map_or(0, |l| l.horizontal.len())
            )));
        }
        let mut first_failure = None;
        for lattice in self.lattices.iter().filter(|l| fits(l)) {
            // A biclique whose windows of exactly `a` and `b` lines all hold a broken line
            // takes windows with spare lines, fewest spares first (their chains are longer).
            let spares = match shape {
                Shape::Clique(_) => 0,
                Shape::Biclique(..) => BICLIQUE_SPARE_LINES
                    .min(lattice.vertical.len() - nv)
                    .min(lattice.horizontal.len() - nh),
            };
            for spare in 0..=spares {
                let mut windows = lattice.scored_windows(shape, spare, deadline);
                windows.sort_by_key(|w| (w.0, w.1));
                for (_, _, window) in windows.into_iter().take(WINDOWS_CHECKED) {
                    if deadline.passed() {
                        break;
                    }
                    let Some(chains) = lattice.window_chains(shape, window, usize::MAX) else {
                        continue;
                    };
                    match accept(chains) {
                        Ok(embedding) => return Ok(embedding),
                        Err(e) => {
                            first_failure.get_or_insert(e.to_string());
                        }
                    }
                }
            }
        }
        let timed_out = if deadline.passed() {
            ", stopped by the timeout"
        } else {
            ""
        };
        Err(not_found(format!(
            "no window of {} holds {shape} on the working graph{timed_out}{}",
            self.graph.topology(),
            first_failure.map_or(String::new(), |e| format!(" (the best window: {e})"))
        )))
    }
}

impl Lattice {
    /// Every window (with `spare` spare lines each way, bicliques only) whose chains all exist,
    /// with (longest chain, qubits), until `deadline`. Windows worse than the
    /// [`WINDOWS_CHECKED`]-th best found so far are abandoned early.
    fn scored_windows(
        &self,
        shape: Shape,
        spare: usize,
        deadline: &Deadline,
    ) -> Vec<(usize, usize, Window)> {
        let mut scored: Vec<(usize, usize, Window)> = Vec::new();
        let mut bound = usize::MAX;
        let (nv, nh) = shape.lines();
        let (nv, nh) = (nv + spare, nh + spare);
        if nv > self.vertical.len() || nh > self.horizontal.len() {
            return scored;
        }
        // A rectangle is the same from every corner: one direction suffices.
        let corners = match shape {
            Shape::Clique(_) => 4,
            Shape::Biclique(..) => 1,
        };
        for sx in 0..=self.vertical.len() - nv {
            for sy in 0..=self.horizontal.len() - nh {
                if deadline.passed() {
                    return scored;
                }
                for corner in 0..corners {
                    let window = Window {
                        sx,
                        sy,
                        flip_x: corner & 1 == 1,
                        flip_y: corner & 2 == 2,
                        spare,
                    };
                    let Some(chains) = self.window_chains(shape, window, bound) else {
                        continue;
                    };
                    let longest = chains.iter().map(Vec::len).max().unwrap_or(0);
                    let qubits = chains.iter().map(Vec::len).sum();
                    scored.push((longest, qubits, window));
                    if scored.len() >= 4 * WINDOWS_CHECKED {
                        scored.sort_by_key(|w| (w.0, w.1));
                        scored.truncate(WINDOWS_CHECKED);
                        bound = scored.last().map_or(usize::MAX, |w| w.0);
                    }
                }
            }
        }
        scored
    }

    /// The shape's chains in one window (a triangle's, or a rectangle's: the vertical lines'
    /// chains first, then the horizontal ones'); `None` when a part cannot be covered by
    /// working qubits or a chain grows longer than `bound`.
    fn window_chains(&self, shape: Shape, window: Window, bound: usize) -> Option<Vec<Vec<usize>>> {
        let (nv, nh) = shape.lines();
        let index = |start: usize, flip: bool, count: usize, i: usize| {
            start + if flip { count - 1 - i } else { i }
        };
        let v = |i| &self.vertical[index(window.sx, window.flip_x, nv, i)];
        let h = |i| &self.horizontal[index(window.sy, window.flip_y, nh, i)];
        let Shape::Clique(n) = shape else {
            // The window's lines, and of them the first `nv` vertical ones that work across all
            // of its horizontal ones and the first `nh` horizontal ones that work across all of
            // its vertical ones (every line, without spares).
            let (wv, wh) = (nv + window.spare, nh + window.spare);
            let window_v = &self.vertical[window.sx..window.sx + wv];
            let window_h = &self.horizontal[window.sy..window.sy + wh];
            let (across_v, across_h) = (ends(window_v), ends(window_h));
            let vertical = working_lines(window_v, across_h, nv)?;
            let horizontal = working_lines(window_h, across_v, nh)?;
            // Each chain then spans only the lines taken of the other orientation; where those
            // are the window's own (always without spares) the chains found are the answer.
            let taken = |lines: &[(&Line, Vec<usize>)]| {
                (lines[0].0.position, lines[lines.len() - 1].0.position)
            };
            let (span_v, span_h) = (taken(&vertical), taken(&horizontal));
            return spanning(vertical, across_h, span_h)
                .chain(spanning(horizontal, across_v, span_v))
                .map(|chain| chain.filter(|c| c.len() <= bound))
                .collect();
        };
        let (h0, v_last) = (h(0).position, v(n - 1).position);
        (0..n)
            .map(|i| {
                let (vi, hi) = (v(i), h(i));
                // The first chain meets every other on its horizontal part and the last on its
                // vertical part: neither needs the other part.
                let mut chain = Vec::new();
                if i > 0 {
                    chain.extend(vi.cover(h0, hi.position)?);
                }
                if i + 1 < n || n == 1 {
                    chain.extend(hi.cover(vi.position, v_last)?);
                }
                (chain.len() <= bound).then_some(chain)
            })
            .collect()
    }
}

/// The positions of the first and the last of `lines`.
fn ends(lines: &[Line]) -> (usize, usize) {
    (lines[0].position, lines[lines.len() - 1].position)
}

/// The first `take` of `lines` whose working qubits cover positions `lo..=hi`, each with its
/// chain there; `None` when fewer do.
fn working_lines(
    lines: &[Line],
    (lo, hi): (usize, usize),
    take: usize,
) -> Option<Vec<(&Line, Vec<usize>)>> {
    let found: Vec<_> = lines
        .iter()
        .filter_map(|line| Some((line, line.cover(lo, hi)?)))
        .take(take)
        .collect();
    (found.len() == take).then_some(found)
}

/// The chains of `lines`, found across `across`, cut to span `span` only (the same chains
/// where the two agree).
fn spanning<'a>(
    lines: Vec<(&'a Line, Vec<usize>)>,
    across: (usize, usize),
    span: (usize, usize),
) -> impl Iterator<Item = Option<Vec<usize>>> + 'a {
    lines.into_iter().map(move |(line, chain)| {
        if span == across {
            Some(chain)
        } else {
            line.cover(span.0, span.1)
        }
    })
}

/// What a window's chains form: `K_n` (a triangle of `n` lines each way) or `K_{a,b}` (a
/// rectangle of `a` vertical and `b` horizontal lines).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Shape {
    Clique(usize),
    Biclique(usize, usize),
}

impl Shape {
    /// (vertical, horizontal) lines the shape takes.
    fn lines(self) -> (usize, usize) {
        match self {
            Shape::Clique(n) => (n, n),
            Shape::Biclique(a, b) => (a, b),
        }
    }
}

impl std::fmt::Display for Shape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Shape::Clique(n) => write!(f, "K{n}"),
            Shape::Biclique(a, b) => write!(f, "K{a},{b}"),
        }
    }
}

/// The two sides of `problem`'s coupling graph, if it has two (a two-colouring; isolated
/// variables and each further component's classes go to the smaller side so far), `None` when
/// an odd cycle makes it non-bipartite.
pub fn bipartition(problem: &Ising) -> Option<(Vec<usize>, Vec<usize>)> {
    let n = problem.num_spins();
    let mut colour: Vec<Option<bool>> = vec![None; n];
    let (mut left, mut right) = (Vec::new(), Vec::new());
    for start in 0..n {
        if colour[start].is_some() {
            continue;
        }
        colour[start] = Some(false);
        let mut component = [vec![start], Vec::new()];
        let mut queue = std::collections::VecDeque::from([start]);
        while let Some(u) = queue.pop_front() {
            let cu = colour[u]?;
            for (w, _) in problem.neighbours(u) {
                match colour[w] {
                    Some(cw) if cw == cu => return None,
                    Some(_) => {}
                    None => {
                        colour[w] = Some(!cu);
                        component[usize::from(!cu)].push(w);
                        queue.push_back(w);
                    }
                }
            }
        }
        let [mut a, mut b] = component;
        if a.len() < b.len() {
            std::mem::swap(&mut a, &mut b);
        }
        // The larger class to the smaller side keeps the sides balanced.
        if left.len() <= right.len() {
            left.extend(a);
            right.extend(b);
        } else {
            right.extend(a);
            left.extend(b);
        }
    }
    left.sort_unstable();
    right.sort_unstable();
    Some((left, right))
}

/// Which lines a shape uses: a clique's `n` consecutive vertical lines from `sx` and horizontal
/// ones from `sy`, each run in either direction; a biclique's `a + spare` vertical lines from
/// `sx` and `b + spare` horizontal ones from `sy`, of which it takes the first `a` and `b` that
/// work over the whole window (never flipped: a rectangle is the same from every corner).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
struct Window {
    sx: usize,
    sy: usize,
    flip_x: bool,
    flip_y: bool,
    spare: usize,
}

fn complete_graph(n: usize) -> Result<Ising, EmbeddingError> {
    let couplings: Vec<(usize, usize, f64)> = (0..n)
        .flat_map(|a| (a + 1..n).map(move |b| (a, b, 1.0)))
        .collect();
    Ok(Ising::new(vec![0.0; n], couplings)?)
}

/// Lines sorted by position, tracks of working qubits only.
fn finish(mut lines: Vec<Line>, graph: &HardwareGraph) -> Vec<Line> {
    for line in &mut lines {
        for track in &mut line.tracks {
            track.retain(|s| graph.contains_node(s.qubit));
            track.sort_by_key(|s| s.lo);
        }
    }
    lines.sort_by_key(|l| l.position);
    lines
}

type Lines = (Vec<Line>, Vec<Line>);

/// Chimera: a vertical line runs down column `col` at `col t + k`, its qubits `(row, col, 0, k)`
/// crossing the cell row's lines `row t ..= row t + t - 1`; horizontal lines along the rows
/// likewise.
fn chimera_lines(c: &Chimera, graph: &HardwareGraph) -> Result<Lines, EmbeddingError> {
    let t = c.shore_size();
    let mut lines = [Vec::new(), Vec::new()];
    for (u, lines) in lines.iter_mut().enumerate() {
        let (across, along) = if u == 0 {
            (c.columns(), c.rows())
        } else {
            (c.rows(), c.columns())
        };
        for cells in 0..across {
            for k in 0..t {
                let track = (0..along)
                    .map(|step| {
                        let (row, col) = if u == 0 { (step, cells) } else { (cells, step) };
                        let qubit = c.linear(ChimeraCoord { row, col, u, k })?;
                        Ok(Segment {
                            qubit,
                            lo: step * t,
                            hi: step * t + t - 1,
                        })
                    })
                    .collect::<Result<Vec<_>, ising_model::IsingError>>()?;
                lines.push(Line {
                    position: cells * t + k,
                    tracks: vec![track],
                });
            }
        }
    }
    let [vertical, horizontal] = lines;
    Ok((finish(vertical, graph), finish(horizontal, graph)))
}

/// Pegasus: line `(w, k)` of orientation `u` at `12 w + k`; its qubit `z` crosses the
/// perpendicular lines `12 z + S_u[k] ..= 12 z + S_u[k] + 11`.
fn pegasus_lines(p: &Pegasus, graph: &HardwareGraph) -> Result<Lines, EmbeddingError> {
    let m = p.size();
    let mut lines = [Vec::new(), Vec::new()];
    for (u, offsets) in [PEGASUS_S0, PEGASUS_S1].iter().enumerate() {
        for w in 0..m {
            for (k, &offset) in offsets.iter().enumerate() {
                let track = (0..m - 1)
                    .map(|z| {
                        let qubit = p.linear(PegasusCoord { u, w, k, z })?;
                        let lo = 12 * z + offset;
                        Ok(Segment {
                            qubit,
                            lo,
                            hi: lo + 11,
                        })
                    })
                    .collect::<Result<Vec<_>, ising_model::IsingError>>()?;
                lines[u].push(Line {
                    position: 12 * w + k,
                    tracks: vec![track],
                });
            }
        }
    }
    let [vertical, horizontal] = lines;
    Ok((finish(vertical, graph), finish(horizontal, graph)))
}

/// How [`zephyr_lines`] cuts the lattice into lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ZephyrLines {
    /// Each track a line of its own: two chains side by side on one line (shorter chains).
    Tracks,
    /// Each line with both its tracks, a chain taking whichever covers its span (more windows
    /// survive dead qubits).
    Lines,
}

/// Zephyr: line `(w, k)` of orientation `u` at `w t + k` holds two tracks `j`; qubit `(j, z)`
/// crosses the perpendicular lines of blocks `2z + j` and `2z + j + 1`, positions
/// `(2z + j) t ..= (2z + j + 2) t - 1`, and is coupled to both tracks of each. As
/// [`ZephyrLines::Tracks`] the two tracks of one line carry two variables' chains side by side:
/// a `K_n` takes `n / 2` lines of each orientation and chains of about `n / (4t) + 2` qubits,
/// where one chain per line ([`ZephyrLines::Lines`]) takes `n / (2t) + 2`.
fn zephyr_lines(
    zephyr: &Zephyr,
    graph: &HardwareGraph,
    cut: ZephyrLines,
) -> Result<Lines, EmbeddingError> {
    let (m, t) = (zephyr.size(), zephyr.tile());
    let mut lines = [Vec::new(), Vec::new()];
    for (u, lines) in lines.iter_mut().enumerate() {
        for w in 0..=2 * m {
            for k in 0..t {
                let tracks = (0..2)
                    .map(|j| {
                        (0..m)
                            .map(|z| {
                                let qubit = zephyr.linear(ZephyrCoord { u, w, k, j, z })?;
                                let lo = (2 * z + j) * t;
                                Ok(Segment {
                                    qubit,
                                    lo,
                                    hi: lo + 2 * t - 1,
                                })
                            })
                            .collect::<Result<Vec<_>, ising_model::IsingError>>()
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                let position = w * t + k;
                match cut {
                    ZephyrLines::Lines => lines.push(Line { position, tracks }),
                    ZephyrLines::Tracks => lines.extend(tracks.into_iter().map(|track| Line {
                        position,
                        tracks: vec![track],
                    })),
                }
            }
        }
    }
    let [vertical, horizontal] = lines;
    Ok((finish(vertical, graph), finish(horizontal, graph)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn longest(chains: &[Vec<usize>]) -> usize {
        chains.iter().map(Vec::len).max().unwrap_or(0)
    }

    #[test]
    fn chimera_cliques_have_the_triangle_chain_length() {
        // K_{4m} in chimera(m, m, 4): chains of m + 1 (Boothby, King, Roy 2016).
        for m in [1, 2, 4, 8] {
            let graph = Chimera::new(m, m, 4).unwrap().graph();
            let cliques = CliqueEmbedder::new(&graph).unwrap();
            let chains = cliques.chains(4 * m).unwrap();
            assert_eq!(longest(&chains), m + 1, "m = {m}");
        }
        let graph = Chimera::new(2, 2, 4).unwrap().graph();
        let err = CliqueEmbedder::new(&graph).unwrap().chains(9).unwrap_err();
        assert!(err.to_string().contains("K9 needs 9 lines"), "{err}");
    }

    #[test]
    fn pegasus_and_zephyr_cliques_are_valid_and_short() {
        for (graph, n, max_len) in [
            (Pegasus::new(6).unwrap().graph(), 40, 7),
            (Pegasus::new(4).unwrap().graph(), 20, 5),
            (Zephyr::new(3, 4).unwrap().graph(), 24, 6),
        ] {
            let cliques = CliqueEmbedder::new(&graph).unwrap();
            let chains = cliques.chains(n).unwrap();
            assert_eq!(chains.len(), n);
            assert!(
                longest(&chains) <= max_len,
                "{}: {}",
                graph.topology(),
                longest(&chains)
            );
        }
    }

    #[test]
    fn zephyr_cliques_put_two_chains_on_each_line() {
        // Each track of a Zephyr line carries a chain: K_48 in Zephyr-12 (the bench's case,
        // where one chain per line took a longest chain of 7 and 334 qubits; minorminer's
        // busclique 243 qubits) takes chains of at most n / (4t) + 2 = 5, 214 qubits in all.
        let graph = Zephyr::new(12, 4).unwrap().graph();
        let chains = CliqueEmbedder::new(&graph).unwrap().chains(48).unwrap();
        assert_eq!(longest(&chains), 5);
        assert_eq!(chains.iter().map(Vec::len).sum::<usize>(), 214);
        let small = Zephyr::new(6, 4).unwrap().graph();
        let chains = CliqueEmbedder::new(&small).unwrap().chains(24).unwrap();
        assert_eq!(longest(&chains), 3);
    }

    #[test]
    fn zephyr_cliques_fall_back_to_whole_lines_where_dead_qubits_break_every_track_window() {
        // 2 % of Zephyr-12's qubits dead (every 50th), K_72: a valid clique still, from the
        // lines with both tracks (chains longer than the intact lattice's single tracks give).
        let full = Zephyr::new(12, 4).unwrap().graph();
        let dead: Vec<usize> = full.nodes().iter().copied().step_by(50).collect();
        let graph = full.without(&dead, &[]).unwrap();
        let cliques = CliqueEmbedder::new(&graph).unwrap();
        let chains = cliques.chains(72).unwrap();
        assert!(chains.iter().flatten().all(|q| graph.contains_node(*q)));
        let intact = CliqueEmbedder::new(&full).unwrap().chains(72).unwrap();
        assert!(
            longest(&intact) < longest(&chains),
            "{} {}",
            longest(&intact),
            longest(&chains)
        );
    }

    fn complete_bipartite(a: usize, b: usize) -> Ising {
        let couplings: Vec<(usize, usize, f64)> = (0..a)
            .flat_map(|i| (a..a + b).map(move |j| (i, j, 1.0)))
            .collect();
        Ising::new(vec![0.0; a + b], couplings).unwrap()
    }

    #[test]
    fn complete_bipartite_graphs_split_into_their_sides_and_odd_cycles_do_not() {
        let (left, right) = bipartition(&complete_bipartite(3, 5)).unwrap();
        assert_eq!((left, right), ((3..8).collect(), (0..3).collect()));
        let triangle = Ising::new(vec![0.0; 3], [(0, 1, 1.0), (1, 2, 1.0), (0, 2, 1.0)]).unwrap();
        assert!(bipartition(&triangle).is_none());
        // Two components and an isolated variable: classes balanced across the sides.
        let forest = Ising::new(vec![0.0; 6], [(0, 1, 1.0), (0, 2, 1.0), (3, 4, 1.0)]).unwrap();
        let (left, right) = bipartition(&forest).unwrap();
        assert_eq!(left.len() + right.len(), 6);
        assert!(left.len().abs_diff(right.len()) <= 1, "{left:?} {right:?}");
        for c in forest.couplings() {
            assert_ne!(left.contains(&c.i), left.contains(&c.j));
        }
    }

    #[test]
    fn chimera_bicliques_take_one_cell_per_four_variables_of_the_other_side() {
        // K_{a,b} in chimera(16, 16, 4): chains of ceil(b / 4) on one side and ceil(a / 4)
        // on the other, the longest max of both (minorminer's busclique finds the same).
        let graph = Chimera::new(16, 16, 4).unwrap().graph();
        let embedder = CliqueEmbedder::new(&graph).unwrap();
        for (a, b) in [(20, 20), (10, 30), (16, 8), (1, 12), (64, 64)] {
            let problem = complete_bipartite(a, b);
            let (left, right) = bipartition(&problem).unwrap();
            let embedding = embedder.embed_bipartite(&problem, &left, &right).unwrap();
            let chains = embedding.chains();
            assert_eq!(
                longest(chains),
                a.div_ceil(4).max(b.div_ceil(4)),
                "K{a},{b}"
            );
            let qubits: usize = chains.iter().map(Vec::len).sum();
            assert_eq!(qubits, a * b.div_ceil(4) + b * a.div_ceil(4), "K{a},{b}");
        }
        // Through the default search entry: K_{20,20} is bipartite, not a dense clique.
        let problem = complete_bipartite(20, 20);
        let found = super::super::find_embedding(&problem, &graph, &Default::default()).unwrap();
        assert_eq!(longest(found.chains()), 5);
    }

    #[test]
    fn pegasus_and_zephyr_bicliques_are_valid_and_shorter_than_the_clique_path() {
        for graph in [
            Pegasus::new(6).unwrap().graph(),
            Zephyr::new(4, 4).unwrap().graph(),
        ] {
            let embedder = CliqueEmbedder::new(&graph).unwrap();
            let problem = complete_bipartite(16, 16);
            let (left, right) = bipartition(&problem).unwrap();
            let biclique = embedder.embed_bipartite(&problem, &left, &right).unwrap();
            let clique = embedder.embed(&problem).unwrap();
            assert!(
                longest(biclique.chains()) < longest(clique.chains()),
                "{}: {} against {}",
                graph.topology(),
                longest(biclique.chains()),
                longest(clique.chains())
            );
        }
    }

    #[test]
    fn sides_that_do_not_cover_the_variables_are_refused() {
        let graph = Chimera::new(4, 4, 4).unwrap().graph();
        let embedder = CliqueEmbedder::new(&graph).unwrap();
        let problem = complete_bipartite(2, 2);
        let err = embedder
            .embed_bipartite(&problem, &[0, 1], &[1, 2, 3])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("each of the 4 variables once (variable 1)"),
            "{err}"
        );
    }

    #[test]
    fn a_biclique_skips_broken_lines_where_every_window_holds_one() {
        // Every tenth vertical line of chimera(16, 16, 4) dead from end to end: every run of 20
        // consecutive vertical lines holds one or two of them, so no window of exactly 20
        // lines holds K_{20,20} either way round; 22 lines hold 20 working ones.
        let c = Chimera::new(16, 16, 4).unwrap();
        let full = c.graph();
        let dead: Vec<usize> = (0..64)
            .step_by(10)
            .flat_map(|line: usize| {
                (0..16).map(move |row| ChimeraCoord {
                    row,
                    col: line / 4,
                    u: 0,
                    k: line % 4,
                })
            })
            .map(|q| c.linear(q).unwrap())
            .collect();
        let working = full.without(&dead, &[]).unwrap();
        let embedder = CliqueEmbedder::new(&working).unwrap();
        let problem = complete_bipartite(20, 20);
        let (left, right) = bipartition(&problem).unwrap();
        let embedding = embedder.embed_bipartite(&problem, &left, &right).unwrap();
        assert!(
            embedding
                .chains()
                .iter()
                .flatten()
                .all(|q| !dead.contains(q))
        );
        // The intact graph's chains are 5 cells long; 22 lines span at most 6 cells.
        assert!(
            longest(embedding.chains()) <= 6,
            "{}",
            longest(embedding.chains())
        );
    }

    #[test]
    fn a_dead_qubit_moves_the_clique() {
        let full = Chimera::new(4, 4, 4).unwrap().graph();
        let best = CliqueEmbedder::new(&full).unwrap().chains(8).unwrap();
        let dead = best[0][0];
        let working = full.without(&[dead], &[]).unwrap();
        let moved = CliqueEmbedder::new(&working).unwrap().chains(8).unwrap();
        assert!(moved.iter().flatten().all(|&q| q != dead));
        assert_eq!(longest(&moved), longest(&best));
    }
}
