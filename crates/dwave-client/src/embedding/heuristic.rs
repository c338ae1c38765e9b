//! A minor-embedding heuristic in the manner of Cai, Macready and Roy (arXiv:1406.2741).
//!
//! Chains are placed one variable at a time: every qubit `g` weighs `alpha^(chains on g)`;
//! from each placed neighbour's chain a vertex-weighted Dijkstra gives the cost of reaching
//! every qubit; the root is the qubit of least total cost, and the chain is the root with the
//! shortest paths from it to each neighbour's chain. Overlaps are allowed at first; refinement
//! rounds lift and re-place every chain, and the rising price of shared qubits pushes the
//! chains apart until none is shared. Rounds that improve neither the largest overlap nor the
//! number of qubits used count against patience; restarts, then the timeout, end the search.
//!
//! The price of sharing rises in two ways: with the number of chains on a qubit (`alpha^n`,
//! `alpha` the number of qubits, as the paper's diameter-sized base), and with every round a
//! qubit ends shared (a history factor, as in negotiated-congestion routing). Without the second,
//! two neighbouring chains can settle on one qubit for ever when every free root is boxed in by
//! other chains: on dense 9-variable graphs in chimera(2, 2, 4), 4.5 % of instances failed
//! without it and none of 200 with it.
//!
//! Once no qubit is shared, a chain-length reduction phase re-places every chain through free
//! qubits only and keeps it where it is no longer (shorter chains break less often on a QPU).
//!
//! Dense problems (by default: at least half of all variable pairs coupled) go to the native
//! clique embedding first ([`super::CliqueEmbedder`]), which is faster and gives shorter chains
//! than any search on them. The timeout is checked before every chain placement in every phase:
//! a search stopped in the chain-length phase returns its (valid) chains as they are.

use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::time::{Duration, Instant};

use ising_model::Ising;
use ising_model::topology::HardwareGraph;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::{CliqueEmbedder, Embedding, EmbeddingError};

/// When [`find_embedding`] tries the native clique embedding before searching.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum CliqueUse {
    /// When at least half of all variable pairs are coupled (the default).
    #[default]
    Dense,
    /// Never: always search.
    Never,
    /// Only the clique embedding, never a search.
    Always,
}

/// Parameters of [`find_embedding`].
#[derive(Debug, Clone, PartialEq)]
pub struct EmbedParameters {
    /// Seed of the variable orders and random roots.
    pub seed: u64,
    /// Restarts from scratch.
    pub tries: u32,
    /// Refinement rounds without improvement before a restart.
    pub max_no_improvement: u32,
    /// Overall time limit, checked before every chain placement of every phase.
    pub timeout: Duration,
    /// When to try the native clique embedding first.
    pub clique: CliqueUse,
}

impl Default for EmbedParameters {
    fn default() -> Self {
        EmbedParameters {
            seed: 0,
            tries: 10,
            max_no_improvement: 10,
            timeout: Duration::from_secs(60),
            clique: CliqueUse::default(),
        }
    }
}

/// The target graph as dense adjacency lists.
struct Target {
    qubits: Vec<usize>,
    adjacency: Vec<Vec<usize>>,
}

impl Target {
    fn new(graph: &HardwareGraph) -> Self {
        let qubits = graph.nodes().to_vec();
        let index = |q: usize| qubits.binary_search(&q).unwrap_or(0);
        let mut adjacency = vec![Vec::new(); qubits.len()];
        for &(a, b) in graph.edges() {
            let (a, b) = (index(a), index(b));
            adjacency[a].push(b);
            adjacency[b].push(a);
        }
        Target { qubits, adjacency }
    }
}

/// Searches chains for every variable of `problem` (isolated variables included) in `target`.
/// Deterministic in `params.seed` (up to where the timeout stops it).
pub fn find_embedding(
    problem: &Ising,
    target: &HardwareGraph,
    params: &EmbedParameters,
) -> Result<Embedding, EmbeddingError> {
    let started = Instant::now();
    let deadline = Deadline::after(started, params.timeout);
    let n = problem.num_spins();
    let pairs = n * n.saturating_sub(1) / 2;
    let dense = n >= 2 && 2 * problem.couplings().len() >= pairs;
    if params.clique == CliqueUse::Always || (params.clique == CliqueUse::Dense && dense) {
        let clique = CliqueEmbedder::new(target).and_then(|c| c.embed_until(problem, &deadline));
        match clique {
            Ok(embedding) => return Ok(embedding),
            Err(e) if params.clique == CliqueUse::Always => return Err(e),
            Err(_) => {}
        }
    }
    let graph = Target::new(target);
    if n > graph.qubits.len() {
        return Err(EmbeddingError::NotFound {
            tries: 0,
            elapsed_ms: 0,
            reason: format!("{n} variables, {} qubits", graph.qubits.len()),
        });
    }
    let neighbours: Vec<Vec<usize>> = (0..n)
        .map(|v| problem.neighbours(v).map(|(u, _)| u).collect())
        .collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(params.seed);
    let mut reason = String::from("tries used up");
    let timed_out = || format!("timeout of {:?}", params.timeout);
    'tries: for _try in 0..params.tries.max(1) {
        let mut search = Search::new(&graph, n);
        let mut order: Vec<usize> = (0..n).collect();
        order.shuffle(&mut rng);
        for &v in &order {
            if deadline.passed() {
                reason = timed_out();
                break 'tries;
            }
            search.place(v, &neighbours[v], &mut rng);
        }
        let mut best = search.score();
        let mut stale = 0;
        while stale < params.max_no_improvement.max(2) {
            if best.0 <= 1 {
                let found = search.embedding(problem, target)?;
                search.shorten(
                    &neighbours,
                    &mut rng,
                    params.max_no_improvement.max(2),
                    &deadline,
                );
                // The shortened chains are valid by construction; the check is the backstop.
                return Ok(search.embedding(problem, target).unwrap_or(found));
            }
            order.shuffle(&mut rng);
            for &v in &order {
                if deadline.passed() {
                    reason = timed_out();
                    break 'tries;
                }
                search.lift(v);
                search.place(v, &neighbours[v], &mut rng);
            }
            search.penalise_shared();
            let score = search.score();
            if score < best {
                best = score;
                stale = 0;
            } else {
                stale += 1;
            }
        }
    }
    Err(EmbeddingError::NotFound {
        tries: params.tries,
        elapsed_ms: started.elapsed().as_millis(),
        reason,
    })
}

/// The moment a search must stop (none for a timeout too large to add to now).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Deadline(Option<Instant>);

impl Deadline {
    pub(crate) fn after(start: Instant, timeout: Duration) -> Self {
        Deadline(start.checked_add(timeout))
    }

    pub(crate) fn passed(&self) -> bool {
        self.0.is_some_and(|d| Instant::now() >= d)
    }
}

/// One attempt's chains (dense qubit indices) and how many chains use each qubit.
struct Search<'g> {
    graph: &'g Target,
    chains: Vec<Vec<usize>>,
    usage: Vec<u32>,
    /// Rounds each qubit has ended shared: the rising penalty that breaks stalemates.
    history: Vec<f64>,
    alpha: f64,
    /// During chain-length reduction: used qubits cannot be entered at all.
    free_only: bool,
}

impl<'g> Search<'g> {
    fn new(graph: &'g Target, n: usize) -> Self {
        Search {
            graph,
            chains: vec![Vec::new(); n],
            usage: vec![0; graph.qubits.len()],
            history: vec![0.0; graph.qubits.len()],
            free_only: false,
            alpha: (graph.qubits.len() as f64).max(2.0),
        }
    }

    /// The chains in the target's qubit numbering, checked.
    fn embedding(
        &self,
        problem: &Ising,
        target: &HardwareGraph,
    ) -> Result<Embedding, EmbeddingError> {
        let chains = self
            .chains
            .iter()
            .map(|c| c.iter().map(|&g| self.graph.qubits[g]).collect())
            .collect();
        Embedding::new(chains, problem, target)
    }

    /// Chain-length reduction once no qubit is shared: every chain is lifted and re-placed
    /// through free qubits only, and kept if it is no longer than before, until `patience`
    /// rounds pass without the number of qubits used going down, or the deadline passes (the
    /// chains are valid between placements).
    fn shorten(
        &mut self,
        neighbours: &[Vec<usize>],
        rng: &mut Xoshiro256PlusPlus,
        patience: u32,
        deadline: &Deadline,
    ) {
        self.free_only = true;
        let mut order: Vec<usize> = (0..self.chains.len()).collect();
        let mut stale = 0;
        'rounds: while stale < patience {
            let before = self.score().2;
            order.shuffle(rng);
            for &v in &order {
                if deadline.passed() {
                    break 'rounds;
                }
                let placed: Vec<usize> = neighbours[v]
                    .iter()
                    .copied()
                    .filter(|&u| !self.chains[u].is_empty())
                    .collect();
                if placed.is_empty() {
                    continue;
                }
                let old = self.chains[v].clone();
                self.lift(v);
                let (chain, cost) = self.steiner_chain(&placed, rng);
                let chain = if cost.is_finite() && chain.len() <= old.len() {
                    chain
                } else {
                    old
                };
                for &g in &chain {
                    self.usage[g] += 1;
                }
                self.chains[v] = chain;
            }
            if self.score().2 < before {
                stale = 0;
            } else {
                stale += 1;
            }
        }
        self.free_only = false;
    }

    /// (largest number of chains on one qubit, qubits shared by several chains, qubits used),
    /// compared lexicographically.
    fn score(&self) -> (u32, usize, usize) {
        let max = self.usage.iter().copied().max().unwrap_or(0);
        let shared = self.usage.iter().filter(|&&u| u > 1).count();
        (max, shared, self.chains.iter().map(Vec::len).sum())
    }

    fn weight(&self, g: usize) -> f64 {
        if self.free_only {
            return if self.usage[g] == 0 {
                1.0
            } else {
                f64::INFINITY
            };
        }
        self.alpha.powi(self.usage[g].min(12) as i32) * (1.0 + self.history[g])
    }

    /// After a round: every qubit still shared costs more from now on.
    fn penalise_shared(&mut self) {
        for (h, &u) in self.history.iter_mut().zip(&self.usage) {
            if u > 1 {
                *h += 1.0;
            }
        }
    }

    fn lift(&mut self, v: usize) {
        for &g in &self.chains[v] {
            self.usage[g] -= 1;
        }
        self.chains[v].clear();
    }

    /// Places the chain of `v` near its placed neighbours.
    fn place(&mut self, v: usize, neighbours: &[usize], rng: &mut Xoshiro256PlusPlus) {
        let placed: Vec<usize> = neighbours
            .iter()
            .copied()
            .filter(|&u| !self.chains[u].is_empty())
            .collect();
        let chain = if placed.is_empty() {
            vec![self.random_free_qubit(rng)]
        } else {
            self.steiner_chain(&placed, rng).0
        };
        for &g in &chain {
            self.usage[g] += 1;
        }
        self.chains[v] = chain;
    }

    fn random_free_qubit(&self, rng: &mut Xoshiro256PlusPlus) -> usize {
        let least = self.usage.iter().copied().min().unwrap_or(0);
        let candidates: Vec<usize> = (0..self.usage.len())
            .filter(|&g| self.usage[g] == least)
            .collect();
        candidates[rng.random_range(0..candidates.len())]
    }

    /// The root of least total cost and the shortest paths from it to each neighbour chain,
    /// with that cost (infinite when some neighbour chain cannot be reached).
    fn steiner_chain(&self, placed: &[usize], rng: &mut Xoshiro256PlusPlus) -> (Vec<usize>, f64) {
        let t = self.graph.qubits.len();
        let trees: Vec<(Vec<f64>, Vec<usize>)> = placed
            .iter()
            .map(|&u| self.dijkstra(&self.chains[u]))
            .collect();
        let mut best = (f64::INFINITY, Vec::new());
        for g in 0..t {
            let w = self.weight(g);
            let total = w + trees.iter().map(|(d, _)| d[g] - w).sum::<f64>();
            if total < best.0 {
                best = (total, vec![g]);
            } else if total == best.0 {
                best.1.push(g);
            }
        }
        let root = best.1[rng.random_range(0..best.1.len())];
        let mut chain = vec![root];
        for (k, (_, parent)) in trees.iter().enumerate() {
            let target_chain = &self.chains[placed[k]];
            let mut g = root;
            while !target_chain.contains(&g) && parent[g] != usize::MAX {
                g = parent[g];
                if target_chain.contains(&g) {
                    break;
                }
                chain.push(g);
            }
        }
        chain.sort_unstable();
        chain.dedup();
        (chain, best.0)
    }

    /// Vertex-weighted distances from `sources`: reaching `g` costs `weight(g)`; a source's own
    /// distance is its weight (the cost of sharing it). `parent` leads back towards a source.
    fn dijkstra(&self, sources: &[usize]) -> (Vec<f64>, Vec<usize>) {
        let t = self.graph.qubits.len();
        let mut dist = vec![f64::INFINITY; t];
        let mut parent = vec![usize::MAX; t];
        let mut heap = BinaryHeap::new();
        for &s in sources {
            dist[s] = 0.0;
            heap.push(Reverse((Ordered(0.0), s)));
        }
        while let Some(Reverse((Ordered(d), a))) = heap.pop() {
            if d > dist[a] {
                continue;
            }
            for &b in &self.graph.adjacency[a] {
                let nd = d + self.weight(b);
                if nd < dist[b] {
                    dist[b] = nd;
                    parent[b] = a;
                    heap.push(Reverse((Ordered(nd), b)));
                }
            }
        }
        for &s in sources {
            dist[s] = self.weight(s);
        }
        (dist, parent)
    }
}

/// A total order on the (finite, non-negative) distances.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ordered(f64);

impl Eq for Ordered {}

impl PartialOrd for Ordered {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Ordered {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}
