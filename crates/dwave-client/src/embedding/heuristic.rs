//! A minor-embedding heuristic in the manner of Cai, Macready and Roy (arXiv:1406.2741).
//!
//! Chains are placed one variable at a time: every qubit `g` weighs `alpha^(chains on g)`;
//! from each placed neighbour's chain a vertex-weighted Dijkstra gives the cost of reaching
//! every qubit; the root is the qubit of least total cost, and the chain is the root with the
//! shortest paths from it to each neighbour's chain. Overlaps are allowed at first; refinement
//! rounds lift and re-place chains, and the rising price of shared qubits pushes the
//! chains apart until none is shared. Rounds that improve neither the largest overlap nor the
//! number of qubits used count against patience; restarts, then the timeout, end the search.
//!
//! The price of sharing rises in two ways: with the number of chains on a qubit (`alpha^n`),
//! and with every round a qubit ends shared (a history factor, as in negotiated-congestion
//! routing). Without the second, two neighbouring chains can settle on one qubit for ever when
//! every free root is boxed in by other chains: on dense 9-variable graphs in chimera(2, 2, 4),
//! 4.5 % of instances failed without it and none of 200 with it.
//!
//! Restarts alternate two starts. *Compact*: variables placed in breadth-first order (each next
//! to chains already placed), `alpha` 2 in the first round and 1.5 times dearer every round up
//! to the target's diameter (Cai, Macready and Roy's base), and each round re-places only the
//! chains on shared qubits and their neighbours: short chains, found fast. *Scattered*: random
//! order, `alpha` the number of qubits throughout, every chain re-placed each round: longer
//! chains, but it gets through crowded graphs where the compact start stalls. Dijkstra runs
//! stop at a radius that grows until the best root is inside it (exact: a root costs at least
//! each of its distances; the searches go on from where they stopped as it grows), so a chain
//! is searched for near its neighbours, not in the whole graph: in both starts (a scattered
//! start's overlaps cost the number of qubits, so its radius grows that far only where no free
//! qubits join the neighbours).
//!
//! Before a chain is lifted it first takes over what its neighbours' chains hold only to reach
//! it ([`Search::steal`]: a qubit next to the chain whose loss leaves the neighbour's chain
//! connected and next to its other neighbours). Without this a chain re-placed is pulled back
//! to where it was by the arms its neighbours grew towards it, and chains grow as overlaps are
//! resolved (3-regular 300 -> pegasus(16): 1253 qubits when first valid without, 929 with, and
//! valid in a quarter of the time).
//!
//! Once no qubit is shared, two phases shorten the chains (shorter chains break less often on
//! a QPU):
//!
//! - *Chain-length reduction* ([`Search::shorten`]): every chain in turn is re-placed (after the
//!   same stealing) through free qubits only (searched breadth-first, every free qubit weighs
//!   1), and the move is kept where the lengths of the chain and its neighbours, longest first,
//!   compare no greater than before; after the first round a chain is re-placed only if it or a
//!   neighbour's chain moved since its last turn.
//! - *Improvement rounds* ([`Search::improve`]), for the longest chains, which the first phase
//!   cannot shorten when other chains box them in: each longest chain is re-placed shorter
//!   through other chains (at [`SHARING_PRICE`] a qubit; where none is, its neighbours are
//!   instead, and after [`WIDEN_AFTER`] failed rounds they are first pulled together, then
//!   their neighbours re-placed too, then the chain again: [`Search::make_shorter`]), the
//!   overlaps this makes are resolved by compact rounds
//!   at prices rising afresh, and the chain-length phase runs on the chains that moved and
//!   their neighbours. The result is kept if its (longest chain, chains that long, qubits used)
//!   is lower, else the best embedding is restored; `chain_length_patience` rounds in a row
//!   without gain end it. After a failed round the next re-places half as many longest chains
//!   (a 12 x 12 lattice with diagonals in pegasus(16) reached 27 chains of 3 qubits, and ten
//!   rounds re-placing all 27 at once, each failing, took 6 of its 8.4 s). This is what takes
//!   the longest chain of a random 3-regular graph of 300 nodes in pegasus(16) from 14 to 7
//!   (median of 3 seeds).
//!
//! Dense problems (by default: at least half of all variable pairs coupled) go to the native
//! clique embedding first ([`super::CliqueEmbedder`]), which is faster and gives shorter chains
//! than any search on them. Below that density the clique embedding is the search's floor
//! (`CliqueFloor`): taken at the end where the search failed or found longer chains, and, for
//! problems with at least a quarter of their pairs coupled, instead of the search where its
//! first placement's longest chain is already longer than the clique's. The timeout is
//! checked before every chain placement in every phase: a search stopped in a phase after the
//! first valid embedding returns the best valid chains found so far.

use std::time::{Duration, Instant};

use ising_model::Ising;
use ising_model::topology::HardwareGraph;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::frontier::{Frontier, Key};
use super::{CliqueEmbedder, Embedding, EmbeddingError};

/// When [`find_embedding`] tries the native clique embedding before searching.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum CliqueUse {
    /// When at least half of all variable pairs are coupled (the default); a bipartite
    /// problem with at least half of its cross pairs coupled takes the native biclique.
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
    /// Overlap rounds (and chain-length reduction rounds) without improvement before a
    /// restart (before the next phase).
    pub max_no_improvement: u32,
    /// Improvement rounds in a row that do not shorten the longest chains before the search
    /// returns its best embedding.
    pub chain_length_patience: u32,
    /// Overall time limit, checked before every chain placement of every phase (a search that
    /// ends at it may still take a twentieth of it more to compare its chains with the clique
    /// embedding's, see [`find_embedding`]).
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
            chain_length_patience: 10,
            timeout: Duration::from_secs(60),
            clique: CliqueUse::default(),
        }
    }
}

/// The target graph as dense adjacency lists.
struct Target {
    qubits: Vec<usize>,
    adjacency: Vec<Vec<usize>>,
    /// [`Target::diameter_estimate`], the compact start's largest sharing price.
    diameter: usize,
}

impl Target {
    /// The largest eccentricity of a few qubits (a lower bound on the diameter, tight on the
    /// lattices): the base of the sharing price, as in Cai, Macready and Roy.
    fn diameter_estimate(&self) -> usize {
        let t = self.qubits.len();
        let mut best = 0;
        let mut start = 0;
        for _ in 0..3.min(t) {
            let mut dist = vec![usize::MAX; t];
            dist[start] = 0;
            let mut queue = std::collections::VecDeque::from([start]);
            let mut far = start;
            while let Some(a) = queue.pop_front() {
                far = a;
                for &b in &self.adjacency[a] {
                    if dist[b] == usize::MAX {
                        dist[b] = dist[a] + 1;
                        queue.push_back(b);
                    }
                }
            }
            best = best.max(dist[far]);
            start = far;
        }
        best
    }

    fn new(graph: &HardwareGraph) -> Self {
        let qubits = graph.nodes().to_vec();
        let index = |q: usize| qubits.binary_search(&q).unwrap_or(0);
        let mut adjacency = vec![Vec::new(); qubits.len()];
        for &(a, b) in graph.edges() {
            let (a, b) = (index(a), index(b));
            adjacency[a].push(b);
            adjacency[b].push(a);
        }
        let mut target = Target {
            qubits,
            adjacency,
            diameter: 0,
        };
        target.diameter = target.diameter_estimate();
        target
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
    let couplings = problem.couplings().len();
    let dense = n >= 2 && 2 * couplings >= pairs;
    let mut floor = CliqueFloor::new(problem, target, params, 4 * couplings >= pairs);
    // A bipartite problem with at least half of its cross pairs coupled (a QBM's or an RBM's
    // layers): the native biclique, whose chains are about half the clique path's.
    if params.clique == CliqueUse::Dense {
        let sides = super::bipartition(problem).filter(|(left, right)| {
            !left.is_empty() && !right.is_empty() && 2 * couplings >= left.len() * right.len()
        });
        if let Some((left, right)) = sides {
            let biclique = CliqueEmbedder::new(target)
                .and_then(|c| c.embed_bipartite_until(problem, &left, &right, &deadline));
            if let Ok(embedding) = biclique {
                return Ok(embedding);
            }
        }
    }
    if params.clique == CliqueUse::Always || (params.clique == CliqueUse::Dense && dense) {
        let clique = CliqueEmbedder::new(target).and_then(|c| c.embed_until(problem, &deadline));
        match clique {
            Ok(embedding) => return Ok(embedding),
            Err(e) if params.clique == CliqueUse::Always => return Err(e),
            // No window held the clique: the floor would only look again.
            Err(_) => floor.made = Some(None),
        }
    }
    let searched = search(problem, target, params, started, &deadline, &mut floor);
    // Where the search failed, or its longest chain is longer than a clique's of this size
    // would be, the clique embedding is taken if it is better.
    let worth_a_look = match &searched {
        Ok(embedding) => floor
            .bound
            .is_some_and(|c| embedding.max_chain_length() > c),
        Err(_) => floor.bound.is_some(),
    };
    if !worth_a_look {
        return searched;
    }
    let rank = |e: &Embedding| (e.max_chain_length(), e.num_qubits());
    match (searched, floor.embedding(&deadline)) {
        (Ok(found), Some(clique)) if rank(&found) > rank(clique) => Ok(clique.clone()),
        (Err(_), Some(clique)) => Ok(clique.clone()),
        (searched, _) => searched,
    }
}

/// The clique embedding as a floor under the search (any graph on `n` variables is a subgraph
/// of `K_n`), made only where it may be shorter than what the search finds. On the generated
/// families (`bench-embedding --families`) a `G(n, 0.4)` of 87 nodes in pegasus(16) ended its
/// 20 s with a longest chain of 41, where the clique's is 9; a first placement whose longest
/// chain was already longer than the clique's was never shortened below it.
struct CliqueFloor<'p> {
    problem: &'p Ising,
    target: &'p HardwareGraph,
    timeout: Duration,
    /// [`clique_chain_estimate`], where the clique path is allowed at all.
    bound: Option<usize>,
    /// Whether a first placement may be abandoned for the clique ([`CliqueFloor::shorter_than`]):
    /// for problems with at least a quarter of all pairs coupled. A sparse problem's first
    /// placement can be long and still shorten far below the clique's: Chimera(3, 3) in
    /// pegasus(16) (72 variables, degree at most 6) ends at longest chain 3 from a first
    /// placement longer than the clique's 8.
    early: bool,
    made: Option<Option<Embedding>>,
}

impl<'p> CliqueFloor<'p> {
    /// `early`: whether at least a quarter of the problem's pairs are coupled.
    fn new(
        problem: &'p Ising,
        target: &'p HardwareGraph,
        params: &EmbedParameters,
        early: bool,
    ) -> Self {
        let bound = (params.clique == CliqueUse::Dense)
            .then(|| clique_chain_estimate(target, problem.num_spins()))
            .flatten();
        CliqueFloor {
            problem,
            target,
            timeout: params.timeout,
            bound,
            early,
            made: None,
        }
    }

    /// The clique embedding, made on first use; after the deadline it still gets a twentieth
    /// of the timeout (scoring its windows takes at most about a second).
    fn embedding(&mut self, deadline: &Deadline) -> Option<&Embedding> {
        self.bound?;
        let (problem, target, timeout) = (self.problem, self.target, self.timeout);
        self.made
            .get_or_insert_with(|| {
                let now = Instant::now();
                let left = deadline
                    .0
                    .map_or(timeout, |d| d.saturating_duration_since(now));
                let deadline = Deadline::after(now, left.max(timeout / 20));
                CliqueEmbedder::new(target)
                    .and_then(|c| c.embed_until(problem, &deadline))
                    .ok()
            })
            .as_ref()
    }

    /// The clique embedding where a first placement's longest chain, `placed`, is already
    /// longer than it, for a problem with at least a quarter of its pairs coupled: on the
    /// generated families (`G(n, 0.4)`) the search never brought such placements below the
    /// clique.
    fn shorter_than(&mut self, placed: usize, deadline: &Deadline) -> Option<Embedding> {
        if !self.early || self.bound.is_none_or(|c| placed <= c) {
            return None;
        }
        self.embedding(deadline)
            .filter(|clique| clique.max_chain_length() < placed)
            .cloned()
    }
}

/// About the longest chain of a clique embedding of `K_n` in `target`'s lattice, intact
/// (`None` where `n` exceeds its lines): `ceil(n / t) + 1` qubits in Chimera of shore `t`,
/// `ceil(n / 12) + 2` in Pegasus, `ceil(n / 16) + 2` in Zephyr (the clique tests' and bench's
/// sizes: `K_64` in chimera(16) 17, `K_48` and `K_120` in pegasus(16) 6 and 12, `K_48` in
/// zephyr(12) 5).
fn clique_chain_estimate(target: &HardwareGraph, n: usize) -> Option<usize> {
    use ising_model::topology::Topology;
    let (per_qubit, extra, lines) = match target.topology() {
        Topology::Chimera(c) => {
            let t = c.shore_size();
            (t, 1, t * c.rows().min(c.columns()))
        }
        Topology::Pegasus(p) => (12, 2, 12 * (p.size() - 1)),
        Topology::Zephyr(z) => (16, 2, 16 * z.size()),
    };
    (n <= lines).then(|| n.div_ceil(per_qubit) + extra)
}

/// The search itself ([`find_embedding`] past its clique paths): tries from scratch until one
/// gives a valid embedding, which is then shortened and improved until the deadline.
fn search(
    problem: &Ising,
    target: &HardwareGraph,
    params: &EmbedParameters,
    started: Instant,
    deadline: &Deadline,
    floor: &mut CliqueFloor,
) -> Result<Embedding, EmbeddingError> {
    let n = problem.num_spins();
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
    let timed_out = |phase: &str| format!("timeout of {:?} {phase}", params.timeout);
    'tries: for attempt in 0..params.tries.max(1) {
        // Tries alternate two starts: compact (breadth-first placement, sharing cheap at first
        // and dearer every round: short chains, but crowded regions can stall) and scattered
        // (random order, sharing priced at the number of qubits from the start: long chains,
        // rarely stuck). Each covers the other's failures on the bench's graphs.
        let compact = attempt % 2 == 0;
        let mut search = Search::new(&graph, n, compact);
        let order = if compact {
            breadth_first_order(&neighbours, &mut rng)
        } else {
            let mut order: Vec<usize> = (0..n).collect();
            order.shuffle(&mut rng);
            order
        };
        for &v in &order {
            if deadline.passed() {
                reason = timed_out("in the first placement");
                break 'tries;
            }
            search.place(v, &neighbours[v], &mut rng);
        }
        if attempt == 0
            && let Some(clique) = floor.shorter_than(search.chain_lengths().0, deadline)
        {
            return Ok(clique);
        }
        let patience = params.max_no_improvement.max(2);
        let rounds = if compact {
            Rounds::CrowdedThenAll
        } else {
            Rounds::All
        };
        match search.resolve(rounds, &order, &neighbours, &mut rng, patience, deadline) {
            Resolution::Valid => {}
            Resolution::Stalled => continue,
            Resolution::TimedOut => {
                reason = timed_out("while resolving overlaps");
                break;
            }
        }
        let found = search.embedding(problem, target)?;
        search.shorten((0..n).collect(), &neighbours, &mut rng, patience, deadline);
        let patiences = (patience, params.chain_length_patience);
        search.improve(&neighbours, &mut rng, patiences, deadline);
        // The improved chains are valid by construction; the check is the backstop.
        return Ok(search.embedding(problem, target).unwrap_or(found));
    }
    Err(EmbeddingError::NotFound {
        tries: params.tries,
        elapsed_ms: started.elapsed().as_millis(),
        reason,
    })
}

/// The variables in breadth-first order from a random start (neighbours in random order, each
/// component from a random unvisited variable): every chain but a component's first is placed
/// next to chains already placed, so the first placement is compact.
fn breadth_first_order(neighbours: &[Vec<usize>], rng: &mut Xoshiro256PlusPlus) -> Vec<usize> {
    let n = neighbours.len();
    let mut starts: Vec<usize> = (0..n).collect();
    starts.shuffle(rng);
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    for start in starts {
        if seen[start] {
            continue;
        }
        seen[start] = true;
        let mut queue = std::collections::VecDeque::from([start]);
        while let Some(v) = queue.pop_front() {
            order.push(v);
            let mut next: Vec<usize> = neighbours[v]
                .iter()
                .copied()
                .filter(|&u| !seen[u])
                .collect();
            next.shuffle(rng);
            for u in next {
                seen[u] = true;
                queue.push_back(u);
            }
        }
    }
    order
}

/// The price base of sharing a qubit in the first round: cheap, so that chains go straight
/// to their neighbours and overlap at first.
const ALPHA_START: f64 = 2.0;
/// Its growth per round.
const ALPHA_GROWTH: f64 = 1.5;

/// The price of a qubit another chain holds when the improvement rounds re-place a longest
/// chain (1.2, 1.5 and 2.5 tried on the bench's sparse cases: 1.2 and 1.5 alike, 2.5 left
/// longer chains).
const SHARING_PRICE: f64 = 1.5;

/// The radius a chain search starts at. The search is exact at any start (the radius grows to
/// the best root's cost), so this only sets its speed and where [`Search::chain_from`] may
/// join a neighbour from. The searches are grown, not restarted, when the radius grows
/// ([`Search::grow_search`]). 4 against 8 (searches restarted then): the same chains,
/// Chimera(3, 3) -> pegasus(16) 1.61 -> 0.70 s, a 3-regular graph of 100 nodes 0.20 -> 0.09
/// s, of 300 into zephyr(12) 3.8 -> 2.6 s. A start at 2 growing by 1 once a root is found
/// settles a tenth fewer qubits, but the joins it allows differ, and a 14 x 14 grid in
/// chimera(9) then failed on one seed of 8 that 4 embeds.
const FIRST_RADIUS: f64 = 4.0;

/// How often a compact try's overlap rounds start their prices afresh before it gives up
/// ([`Rounds::CrowdedThenAll`]). A 14 x 14 grid in chimera(9), seeds 0-5 (`find_embedding`
/// defaults otherwise): none 4/6 embedded, 2: 6/6 in 1.1-5.6 s, 5 and 20: 6/6 in 1.1-3.0 s;
/// a 20 x 20 grid in chimera(16) with 5: seeds 0-2 in 7-14 s.
const REHEATS: u32 = 5;

/// Improvement rounds failed in a row after which a longest chain's move also re-places its
/// neighbours' neighbours ([`Search::make_shorter`]).
const WIDEN_AFTER: u32 = 3;

/// The fewest longest chains an improvement round re-places after failed rounds (all of them
/// where there are fewer). With 1, 3-regular 300 -> zephyr(12) ended at median longest chain 6
/// over seeds 0-2 where re-placing all of them, as before the halving, gave 5.
const FEWEST_REPLACED: usize = 4;

/// How far a neighbour's search may reach when it is pulled towards the other neighbours of a
/// longest chain ([`Search::pull_together`]), in units of the longest chain's limit at
/// [`SHARING_PRICE`]: its root's cost counts the distances to the chains it is pulled towards,
/// which lie far (that is why the chain is long). Over seeds 0-8 of 3-regular 100 ->
/// chimera(16), 1 lost most of the gain (median longest chain 8 against 6); 2 and 4 gave the
/// same chains there and the same medians on the bench's other sparse cases, 2 in less time
/// (Chimera(3,3) -> pegasus(16) 0.75 s against 1.0 s).
const PULL_REACH: f64 = 2.0;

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

/// How a run of overlap rounds ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Resolution {
    /// No qubit is shared.
    Valid,
    /// Rounds without improvement used up the patience.
    Stalled,
    /// The deadline passed.
    TimedOut,
}

/// Which chains a round of [`Search::resolve`] re-places.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rounds {
    /// Every chain, the searches' ties broken in a fresh random order each round.
    All,
    /// The chains that share a qubit and their neighbours'.
    Crowded,
    /// `Crowded` until the rounds stall, then `All`; at every later stall the prices start
    /// afresh ([`Search::restart_prices`]) from the chains as they are, up to [`REHEATS`]
    /// times (a compact try). Crowded rounds leave the rest of the embedding as it is, which
    /// keeps the compact start's chains short; where they stall (a 20 x 20 grid in
    /// chimera(16): 30-60 qubits left shared), re-placing every chain goes on from there, and
    /// where that stalls too (2-50 shared, with every qubit that was shared long priced out
    /// by its history), cheap sharing again lets the chains move where they could not.
    CrowdedThenAll,
}

/// The weight of a qubit in a chain search.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Pricing {
    /// `alpha^(chains on it)` times its history factor: the overlap rounds.
    Rising,
    /// 1 if free, else not to be entered: the chain-length phase.
    FreeOnly,
    /// 1 if free, else this: the improvement rounds' re-placement of the longest chains.
    Flat(f64),
}

/// One attempt's chains (dense qubit indices) and how many chains use each qubit.
struct Search<'g> {
    graph: &'g Target,
    chains: Vec<Vec<usize>>,
    usage: Vec<u32>,
    /// Rounds each qubit has ended shared: the rising penalty that breaks stalemates.
    history: Vec<f64>,
    alpha: f64,
    /// `alpha^k` for the usages `k` the weight tells apart (0 to 12), as `powi` gives them.
    powers: [f64; 13],
    /// The largest `alpha` the schedule reaches (the target's diameter).
    alpha_max: f64,
    /// How a qubit's weight is priced now.
    pricing: Pricing,
    /// Each qubit's weight under `pricing` ([`Search::price`]), kept in step with `usage`,
    /// `history` and `alpha`: the searches read one number a qubit reached, not three.
    weights: Vec<f64>,
    /// The chain searches' buffers, one per neighbour chain, kept between placements.
    trees: Vec<Tree>,
    /// Each qubit's place in the order that breaks ties between equal distances in the heap
    /// searches (the qubits' own order until [`Search::shuffle_ties`]).
    rank: Vec<u32>,
    /// The qubit at each place of that order.
    by_rank: Vec<u32>,
}

impl<'g> Search<'g> {
    /// A search whose sharing price starts at [`ALPHA_START`] and grows to the diameter
    /// (`compact`), or is the number of qubits throughout.
    fn new(graph: &'g Target, n: usize, compact: bool) -> Self {
        let (alpha, alpha_max) = if compact {
            let diameter = graph.diameter.max(2) as f64;
            (ALPHA_START, diameter.max(ALPHA_START))
        } else {
            let qubits = (graph.qubits.len() as f64).max(2.0);
            (qubits, qubits)
        };
        Search {
            graph,
            chains: vec![Vec::new(); n],
            usage: vec![0; graph.qubits.len()],
            history: vec![0.0; graph.qubits.len()],
            pricing: Pricing::Rising,
            // No chains and no history yet: every qubit costs `alpha^0 = 1`.
            weights: vec![1.0; graph.qubits.len()],
            trees: Vec::new(),
            rank: (0..graph.qubits.len() as u32).collect(),
            by_rank: (0..graph.qubits.len() as u32).collect(),
            alpha,
            powers: powers(alpha),
            alpha_max,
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

    /// Overlap rounds until no qubit is shared: each round lifts and re-places (after
    /// [`Search::steal`]) the chains `rounds` names, in random order, then makes sharing
    /// dearer. Rounds that improve neither the largest overlap, nor the qubits shared, nor the
    /// qubits used count against `patience`.
    fn resolve(
        &mut self,
        mut rounds: Rounds,
        order: &[usize],
        neighbours: &[Vec<usize>],
        rng: &mut Xoshiro256PlusPlus,
        patience: u32,
        deadline: &Deadline,
    ) -> Resolution {
        let mut best = self.score();
        let mut stale = 0;
        let mut reheats = if rounds == Rounds::CrowdedThenAll {
            REHEATS
        } else {
            0
        };
        while best.0 > 1 {
            if stale >= patience {
                match rounds {
                    Rounds::CrowdedThenAll => rounds = Rounds::All,
                    Rounds::All if reheats > 0 => {
                        reheats -= 1;
                        self.restart_prices();
                        best = self.score();
                    }
                    _ => return Resolution::Stalled,
                }
                stale = 0;
            }
            let mut round = match rounds {
                Rounds::Crowded | Rounds::CrowdedThenAll => self.crowded(neighbours),
                Rounds::All => order.to_vec(),
            };
            round.shuffle(rng);
            if rounds == Rounds::All {
                self.shuffle_ties(rng);
            }
            for &v in &round {
                if deadline.passed() {
                    return Resolution::TimedOut;
                }
                for &u in &neighbours[v] {
                    self.steal(v, u, neighbours);
                }
                self.set_chain(v, Vec::new());
                self.place(v, &neighbours[v], rng);
            }
            self.penalise_shared();
            let score = self.score();
            if score < best {
                best = score;
                stale = 0;
            } else {
                stale += 1;
            }
        }
        Resolution::Valid
    }

    /// Improvement rounds from a valid embedding: every longest chain is re-placed shorter
    /// through other chains ([`Search::make_shorter`]), the overlaps this makes are resolved
    /// by compact rounds at prices rising afresh (stopping after `rounds` without progress, as
    /// in a try), and the chain-length phase runs on the chains that moved and their
    /// neighbours. The result is kept if its (longest chain,
    /// chains that long, qubits used) is lower; else the best embedding is restored. Ends after
    /// `patience` rounds in a row without gain, or at the deadline, with the best embedding.
    fn improve(
        &mut self,
        neighbours: &[Vec<usize>],
        rng: &mut Xoshiro256PlusPlus,
        (rounds, patience): (u32, u32),
        deadline: &Deadline,
    ) {
        let mut best = (self.chains.clone(), self.chain_lengths());
        let mut failures = 0;
        // How many of the longest chains one round re-places: all at first, half as many
        // after each failed round, down to FEWEST_REPLACED. Re-placing every one of many
        // longest chains at once rarely leaves them all shorter, and such rounds cost the most;
        // fewer at a time still count as a gain when they lower the number of longest chains.
        let mut width = usize::MAX;
        while failures < patience && !deadline.passed() {
            let longest = best.1.0;
            if longest <= 1 {
                break;
            }
            self.restart_prices();
            let mut long: Vec<usize> = (0..self.chains.len())
                .filter(|&v| self.chains[v].len() == longest)
                .collect();
            long.shuffle(rng);
            long.truncate(width);
            for &v in &long {
                if deadline.passed() {
                    break;
                }
                self.make_shorter(v, neighbours, longest - 1, failures >= WIDEN_AFTER, rng);
            }
            let resolved = self.resolve(Rounds::Crowded, &[], neighbours, rng, rounds, deadline);
            if resolved == Resolution::Valid {
                let order = self.changed_since(&best.0, neighbours);
                self.shorten(order, neighbours, rng, 2, deadline);
            }
            let lengths = self.chain_lengths();
            if resolved == Resolution::Valid && lengths < best.1 {
                best = (self.chains.clone(), lengths);
                failures = 0;
            } else {
                self.restore(&best.0);
                failures += 1;
                width = (long.len() / 2).max(FEWEST_REPLACED);
            }
        }
        self.restore(&best.0);
    }

    /// The improvement rounds' move for a longest chain `v`: re-placed through other chains in
    /// at most `limit` qubits; where it cannot be and `wide`, its neighbours are pulled
    /// together ([`Search::pull_together`]); where that fails too (or not `wide`), its
    /// neighbours are re-placed (each first takes the arm `v` grew towards it), and when
    /// `wide`, its neighbours' neighbours too, then `v` once more. (3-regular graphs of 100
    /// nodes in chimera(16), 3 seeds: longest chain 9 with the neighbours alone, 7 with the
    /// second ring after [`WIDEN_AFTER`] failures; over seeds 0-8, median 8 without pulling
    /// the neighbours together and 6 with it.)
    fn make_shorter(
        &mut self,
        v: usize,
        neighbours: &[Vec<usize>],
        limit: usize,
        wide: bool,
        rng: &mut Xoshiro256PlusPlus,
    ) {
        if self.reroute_through(v, neighbours, limit, rng) {
            return;
        }
        let mut around = neighbours[v].clone();
        around.shuffle(rng);
        if wide && self.pull_together(v, &around, neighbours, limit, rng) {
            return;
        }
        for u in around {
            self.reroute_through(u, neighbours, limit, rng);
        }
        if wide {
            let mut ring: Vec<usize> = neighbours[v]
                .iter()
                .flat_map(|&u| neighbours[u].iter().copied())
                .filter(|&w| w != v)
                .collect();
            ring.sort_unstable();
            ring.dedup();
            ring.shuffle(rng);
            for w in ring {
                self.reroute_through(w, neighbours, limit, rng);
            }
            self.reroute_through(v, neighbours, limit, rng);
        }
    }

    /// Re-places `v`'s chain (after [`Search::steal`]) with sharing allowed, at a cost of at
    /// most `limit` (so at most `limit` qubits); where there is no such chain, `v` and its
    /// neighbours keep the chains they had.
    fn reroute_through(
        &mut self,
        v: usize,
        neighbours: &[Vec<usize>],
        limit: usize,
        rng: &mut Xoshiro256PlusPlus,
    ) -> bool {
        let placed = self.placed(&neighbours[v]);
        if placed.is_empty() {
            return false;
        }
        let saved = self.save(v, &placed);
        for &u in &placed {
            self.steal(v, u, neighbours);
        }
        self.set_chain(v, Vec::new());
        self.set_pricing(Pricing::Flat(SHARING_PRICE));
        let (chain, cost) = self.steiner_chain(&placed, rng, SHARING_PRICE * limit as f64);
        self.set_pricing(Pricing::Rising);
        if cost.is_finite() && chain.len() <= limit {
            self.set_chain(v, chain);
            true
        } else {
            self.put_back(saved);
            false
        }
    }

    /// For a longest chain `v` that cannot be shorter because its neighbours' chains lie far
    /// apart: `v`'s chain is lifted, each neighbour in `around` (in that order) re-placed with
    /// sharing at [`SHARING_PRICE`] near its own other neighbours *and* near `v`'s other
    /// neighbours (their searches count in the root's cost, the chain joins only its own
    /// neighbours; at most `limit` qubits, else it keeps its chain), then `v` re-placed in at
    /// most `limit` qubits. Where `v` cannot be, every chain is put back. Re-placing the
    /// neighbours near their own neighbours alone leaves them where they were, as far apart.
    fn pull_together(
        &mut self,
        v: usize,
        around: &[usize],
        neighbours: &[Vec<usize>],
        limit: usize,
        rng: &mut Xoshiro256PlusPlus,
    ) -> bool {
        let saved = self.save(v, around);
        self.set_chain(v, Vec::new());
        self.set_pricing(Pricing::Flat(SHARING_PRICE));
        let reach = SHARING_PRICE * PULL_REACH * limit as f64;
        for &u in around {
            // `v` has no chain now: its own neighbours are the others of `u`.
            let own = self.placed(&neighbours[u]);
            if own.is_empty() {
                continue;
            }
            let mut targets = own.clone();
            targets.extend(
                self.placed(around)
                    .into_iter()
                    .filter(|w| *w != u && !own.contains(w)),
            );
            let old = self.chains[u].clone();
            self.set_chain(u, Vec::new());
            let (chain, cost) = self.steiner_chain_joining(&targets, own.len(), rng, reach);
            let chain = if cost.is_finite() && chain.len() <= limit {
                chain
            } else {
                old
            };
            self.set_chain(u, chain);
        }
        self.set_pricing(Pricing::Rising);
        if self.reroute_through(v, neighbours, limit, rng) {
            return true;
        }
        self.put_back(saved);
        false
    }

    /// The variables whose chains differ from `before`, and their neighbours.
    fn changed_since(&self, before: &[Vec<usize>], neighbours: &[Vec<usize>]) -> Vec<usize> {
        with_neighbours(neighbours, |v| self.chains[v] != before[v])
    }

    /// Sharing priced as in a compact start's first round again, its history forgotten.
    fn restart_prices(&mut self) {
        self.alpha = ALPHA_START;
        self.alpha_max = (self.graph.diameter.max(2) as f64).max(ALPHA_START);
        self.powers = powers(self.alpha);
        self.history.iter_mut().for_each(|h| *h = 0.0);
        self.reprice();
    }

    /// Puts every chain back to `chains`.
    fn restore(&mut self, chains: &[Vec<usize>]) {
        self.chains = chains.to_vec();
        self.usage.iter_mut().for_each(|u| *u = 0);
        for chain in &self.chains {
            for &g in chain {
                self.usage[g] += 1;
            }
        }
        self.reprice();
    }

    /// Chain-length reduction once no qubit is shared. Every chain in turn first takes from
    /// its neighbours' chains the qubits they need only to reach it ([`Search::steal`]), is
    /// lifted and re-placed through free qubits only, and the chains of it and its neighbours
    /// are kept as they now are if their lengths, longest first, compare no greater than
    /// before (else they are put back). After the first round, a chain is re-placed only if its
    /// own chain or a neighbour's moved since its last turn (the others would search much the
    /// same surroundings again); rounds go on until none is due, or
    /// `patience` rounds pass without the embedding's (longest chain, chains that long, qubits
    /// used) going down, or the deadline passes (the chains are valid between placements).
    /// (Against re-placing every chain every round, with the neighbours pulled together, over
    /// seeds 0-8 or 0-4: 3-regular 300 -> pegasus(16) 2.9 s to 2.0 s, 300 -> zephyr(12) 2.6 s
    /// to 1.6 s, Chimera(3,3) -> pegasus(16) 0.75 s to 0.65 s, 100 -> chimera(16) 0.27 s to
    /// 0.25 s, the same median longest chains; a 20 x 20 grid in chimera(16), seeds 0-2: 7 to
    /// 8, in about the same time.)
    fn shorten(
        &mut self,
        mut order: Vec<usize>,
        neighbours: &[Vec<usize>],
        rng: &mut Xoshiro256PlusPlus,
        patience: u32,
        deadline: &Deadline,
    ) {
        self.set_pricing(Pricing::FreeOnly);
        let mut best = self.chain_lengths();
        let mut stale = 0;
        let mut due = vec![false; self.chains.len()];
        for &v in &order {
            due[v] = true;
        }
        'rounds: while stale < patience {
            order.shuffle(rng);
            let mut moved = false;
            for &v in &order {
                if deadline.passed() {
                    break 'rounds;
                }
                if !std::mem::take(&mut due[v]) {
                    continue;
                }
                for u in self.reroute(v, &neighbours[v], neighbours, rng) {
                    moved = true;
                    due[u] = true;
                    neighbours[u].iter().for_each(|&w| due[w] = true);
                }
            }
            if !moved {
                break;
            }
            let score = self.chain_lengths();
            if score < best {
                best = score;
                stale = 0;
            } else {
                stale += 1;
            }
        }
        self.set_pricing(Pricing::Rising);
    }

    /// (longest chain, chains that long, qubits used): what the chain-length phase lowers.
    fn chain_lengths(&self) -> (usize, usize, usize) {
        let longest = self.chains.iter().map(Vec::len).max().unwrap_or(0);
        let at_longest = self.chains.iter().filter(|c| c.len() == longest).count();
        (longest, at_longest, self.chains.iter().map(Vec::len).sum())
    }

    /// One move of the chain-length phase for `v` (see [`Search::shorten`]): the variables
    /// (`v` and its neighbours) whose chains it changed.
    fn reroute(
        &mut self,
        v: usize,
        adjacent: &[usize],
        neighbours: &[Vec<usize>],
        rng: &mut Xoshiro256PlusPlus,
    ) -> Vec<usize> {
        let placed = self.placed(adjacent);
        if placed.is_empty() {
            return Vec::new();
        }
        let saved = self.save(v, &placed);
        let lengths = |search: &Self| {
            let mut l: Vec<usize> = saved.iter().map(|(u, _)| search.chains[*u].len()).collect();
            l.sort_unstable_by(|a, b| b.cmp(a));
            l
        };
        let before = lengths(self);
        for &u in &placed {
            self.steal(v, u, neighbours);
        }
        let old = self.chains[v].clone();
        self.set_chain(v, Vec::new());
        // A root farther than the old chain's length from any neighbour chain gives a longer
        // chain (its path there alone is that long): search no farther.
        let (chain, cost) = self.steiner_chain(&placed, rng, old.len() as f64);
        let chain = if cost.is_finite() && chain.len() <= old.len() {
            chain
        } else {
            old
        };
        self.set_chain(v, chain);
        if lengths(self) > before {
            self.put_back(saved);
            return Vec::new();
        }
        saved
            .into_iter()
            .filter(|(u, chain)| self.chains[*u] != *chain)
            .map(|(u, _)| u)
            .collect()
    }

    /// Moves into `v`'s chain the qubits of neighbour `u`'s chain that `u` needs only to reach
    /// `v`: one at a time, a qubit next to (or shared with) `v`'s chain whose removal leaves
    /// `u`'s chain connected and next to every other neighbour's chain. Both chains stay
    /// connected and every coupling they had stays covered (the qubit taken was next to the
    /// rest of `u`'s chain).
    fn steal(&mut self, v: usize, u: usize, neighbours: &[Vec<usize>]) {
        while let Some(q) = self.chains[u]
            .iter()
            .copied()
            .find(|&q| self.can_give(u, q, v, &neighbours[u]))
        {
            self.chains[u].retain(|&g| g != q);
            if self.chains[v].contains(&q) {
                self.usage[q] -= 1;
                self.weights[q] = self.price(q);
            } else {
                self.chains[v].push(q);
            }
        }
    }

    /// Whether `u`'s chain can give qubit `q` to `v`'s (see [`Search::steal`]).
    fn can_give(&self, u: usize, q: usize, v: usize, adjacent: &[usize]) -> bool {
        (self.chains[v].contains(&q) || self.touches(q, v)) && self.removable(u, q, v, adjacent)
    }

    /// Whether qubit `a` is next to a qubit of `w`'s chain.
    fn touches(&self, a: usize, w: usize) -> bool {
        let other = &self.chains[w];
        self.graph.adjacency[a].iter().any(|b| other.contains(b))
    }

    /// Whether `u`'s chain without `q` is non-empty, connected and next to the chain of every
    /// neighbour in `adjacent` but `except`.
    fn removable(&self, u: usize, q: usize, except: usize, adjacent: &[usize]) -> bool {
        let chain = &self.chains[u];
        if chain.len() < 2 {
            return false;
        }
        // The rest stays connected: a search inside it from one of its qubits reaches all.
        let adjacency = &self.graph.adjacency;
        let start = if chain[0] == q { chain[1] } else { chain[0] };
        let mut seen = vec![start];
        let mut next = 0;
        while next < seen.len() {
            let a = seen[next];
            next += 1;
            for b in &adjacency[a] {
                if *b != q && chain.contains(b) && !seen.contains(b) {
                    seen.push(*b);
                }
            }
        }
        if seen.len() + 1 < chain.len() {
            return false;
        }
        adjacent.iter().all(|&w| {
            w == except || self.chains[w].is_empty() || seen.iter().any(|&a| self.touches(a, w))
        })
    }

    /// The variables of `adjacent` that have a chain.
    fn placed(&self, adjacent: &[usize]) -> Vec<usize> {
        adjacent
            .iter()
            .copied()
            .filter(|&u| !self.chains[u].is_empty())
            .collect()
    }

    /// The chains of `v` and of `placed`, for [`Search::put_back`].
    fn save(&self, v: usize, placed: &[usize]) -> Vec<(usize, Vec<usize>)> {
        std::iter::once(v)
            .chain(placed.iter().copied())
            .map(|u| (u, self.chains[u].clone()))
            .collect()
    }

    /// Puts back chains saved by [`Search::save`]: all lifted before any is put back, since
    /// the saved chains may overlap the current ones.
    fn put_back(&mut self, saved: Vec<(usize, Vec<usize>)>) {
        for (u, _) in &saved {
            self.set_chain(*u, Vec::new());
        }
        for (u, chain) in saved {
            self.set_chain(u, chain);
        }
    }

    /// Replaces `v`'s chain, keeping the usage counts in step.
    fn set_chain(&mut self, v: usize, chain: Vec<usize>) {
        for &g in &self.chains[v] {
            self.usage[g] -= 1;
        }
        for &g in &chain {
            self.usage[g] += 1;
        }
        for &g in self.chains[v].iter().chain(&chain) {
            self.weights[g] = self.price(g);
        }
        self.chains[v] = chain;
    }

    /// Draws a new tie-breaking order: with the qubits' own order, equal-cost paths always
    /// lean the same way (towards low indices), and chains crowd the same corners round after
    /// round.
    fn shuffle_ties(&mut self, rng: &mut Xoshiro256PlusPlus) {
        self.by_rank.shuffle(rng);
        for (r, &q) in self.by_rank.iter().enumerate() {
            self.rank[q as usize] = r as u32;
        }
    }

    /// The variables whose chains share a qubit, and their neighbours: what a compact search
    /// re-places in a round (the rest of the embedding stays as it is).
    fn crowded(&self, neighbours: &[Vec<usize>]) -> Vec<usize> {
        with_neighbours(neighbours, |v| {
            self.chains[v].iter().any(|&g| self.usage[g] > 1)
        })
    }

    /// (largest number of chains on one qubit, qubits shared by several chains, qubits used),
    /// compared lexicographically.
    fn score(&self) -> (u32, usize, usize) {
        let max = self.usage.iter().copied().max().unwrap_or(0);
        let shared = self.usage.iter().filter(|&&u| u > 1).count();
        (max, shared, self.chains.iter().map(Vec::len).sum())
    }

    /// The weight of qubit `g` in a search now.
    fn weight(&self, g: usize) -> f64 {
        self.weights[g]
    }

    /// The weight of qubit `g` from its usage and history under `pricing`.
    fn price(&self, g: usize) -> f64 {
        match self.pricing {
            Pricing::Rising => {
                self.powers[self.usage[g].min(12) as usize] * (1.0 + self.history[g])
            }
            _ if self.usage[g] == 0 => 1.0,
            Pricing::FreeOnly => f64::INFINITY,
            Pricing::Flat(price) => price,
        }
    }

    /// After a round: every qubit still shared costs more from now on, and sharing itself
    /// costs more (`alpha` grows towards the diameter).
    fn penalise_shared(&mut self) {
        self.alpha = (self.alpha * ALPHA_GROWTH).min(self.alpha_max);
        self.powers = powers(self.alpha);
        for (h, &u) in self.history.iter_mut().zip(&self.usage) {
            if u > 1 {
                *h += 1.0;
            }
        }
        self.reprice();
    }

    /// Prices qubits as `pricing` says from now on.
    fn set_pricing(&mut self, pricing: Pricing) {
        self.pricing = pricing;
        self.reprice();
    }

    /// Every qubit's weight afresh ([`Search::price`]).
    fn reprice(&mut self) {
        let mut weights = std::mem::take(&mut self.weights);
        for (g, w) in weights.iter_mut().enumerate() {
            *w = self.price(g);
        }
        self.weights = weights;
    }

    /// Places the chain of `v` near its placed neighbours.
    fn place(&mut self, v: usize, neighbours: &[usize], rng: &mut Xoshiro256PlusPlus) {
        let placed = self.placed(neighbours);
        let chain = if placed.is_empty() {
            vec![self.random_free_qubit(rng)]
        } else {
            self.steiner_chain(&placed, rng, f64::INFINITY).0
        };
        self.set_chain(v, chain);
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
    ///
    /// The searches from the neighbour chains stop at a radius: a root `g` costs at least each
    /// of its distances `d_k(g)` (the other terms are non-negative), so once the best root
    /// among the qubits every search reached costs no more than the radius, no qubit beyond it
    /// can do better. The radius starts small and grows to that best cost, so a chain is found
    /// from the qubits near its neighbours, not from the whole graph; each growth goes on with
    /// the searches where they stopped. It never grows past `limit`: with no root inside it,
    /// there is no chain (infinite cost).
    fn steiner_chain(
        &mut self,
        placed: &[usize],
        rng: &mut Xoshiro256PlusPlus,
        limit: f64,
    ) -> (Vec<usize>, f64) {
        self.steiner_chain_joining(placed, placed.len(), rng, limit)
    }

    /// [`Search::steiner_chain`] whose root is chosen by its cost to every chain of `placed`
    /// and whose chain joins only the first `joined` of them (the rest pull it towards them).
    fn steiner_chain_joining(
        &mut self,
        placed: &[usize],
        joined: usize,
        rng: &mut Xoshiro256PlusPlus,
        limit: f64,
    ) -> (Vec<usize>, f64) {
        debug_assert!((0..self.usage.len()).all(|g| self.weights[g] == self.price(g)));
        let mut trees = std::mem::take(&mut self.trees);
        let t = self.usage.len();
        if trees.len() < placed.len() {
            trees.resize_with(placed.len(), || Tree::new(t));
        }
        let found = self.steiner_chain_in(&mut trees[..placed.len()], (placed, joined), rng, limit);
        self.trees = trees;
        found
    }

    /// [`Search::steiner_chain`] with its searches in `trees` (one per neighbour chain).
    fn steiner_chain_in(
        &self,
        trees: &mut [Tree],
        (placed, joined): (&[usize], usize),
        rng: &mut Xoshiro256PlusPlus,
        limit: f64,
    ) -> (Vec<usize>, f64) {
        // Both starts search near the neighbours first: where free qubits join them (most
        // placements, also in a scattered start, whose overlaps cost the number of qubits)
        // the radius stays small; where only an overlap does, it grows to it.
        let mut radius = limit.min(FIRST_RADIUS);
        // No path of finite cost is longer than every qubit at the largest finite weight: past
        // that, all is reached. (In the chain-length phase used qubits weigh infinity; counting
        // them made this bound infinite, and a chain boxed in by others then grew its radius
        // fourfold some 500 times, a search each, before giving up.)
        let mut longest_path = None;
        for (tree, &u) in trees.iter_mut().zip(placed) {
            self.start_search(&self.chains[u], tree);
        }
        loop {
            for (tree, &u) in trees.iter_mut().zip(placed) {
                self.grow_search(&self.chains[u], radius, tree);
            }
            let (total, roots) = self.best_roots(trees);
            if total <= radius || radius.is_infinite() {
                if roots.is_empty() {
                    return (Vec::new(), f64::INFINITY);
                }
                let root = roots[rng.random_range(0..roots.len())];
                let chain = self.chain_from(root, &placed[..joined], &trees[..joined], radius);
                return (chain, total);
            }
            if radius >= limit {
                return (Vec::new(), f64::INFINITY);
            }
            radius = if total.is_finite() && total > radius {
                total
            } else if radius * 4.0
                > *longest_path.get_or_insert_with(|| {
                    let heaviest = (0..self.usage.len())
                        .map(|g| self.weight(g))
                        .filter(|w| w.is_finite())
                        .fold(0.0, f64::max);
                    heaviest * self.usage.len() as f64
                })
            {
                f64::INFINITY
            } else {
                radius * 4.0
            }
            .min(limit);
        }
    }

    /// The qubits of least total cost among those every tree reached, and that cost.
    fn best_roots(&self, trees: &[Tree]) -> (f64, Vec<usize>) {
        let mut best = (f64::INFINITY, Vec::new());
        let Some((first, rest)) = trees.split_first() else {
            return best;
        };
        for &g in &first.reached {
            let w = self.weight(g);
            let mut total = first.dist[g];
            for tree in rest {
                total += tree.dist[g] - w;
            }
            if total < best.0 {
                best = (total, vec![g]);
            } else if total == best.0 && total.is_finite() {
                best.1.push(g);
            }
        }
        best
    }

    /// A chain from `root` to every neighbour chain, sorted: a Steiner tree grown as
    /// Takahashi and Matsuyama grow one. Each step joins the neighbour chain nearest to the
    /// chain so far, along its search tree's shortest path from the chain qubit nearest to it
    /// (not from the root: neighbours in one direction share the way there). It costs no more
    /// than the root's separate paths to each neighbour, which it replaced: each step's cost
    /// is at most the root's own path to the neighbour it joins. `radius`: how far the
    /// searches in `trees` have settled.
    fn chain_from(&self, root: usize, placed: &[usize], trees: &[Tree], radius: f64) -> Vec<usize> {
        let mut chain = vec![root];
        let mut joined = vec![false; trees.len()];
        for _ in 0..trees.len() {
            // What joining neighbour k from chain qubit c adds: its distance less c's own
            // weight (already paid), 0 where c touches or shares k's chain. Only from qubits
            // the search settled: past the radius a distance is an upper bound (or infinite),
            // and joining from there would make the chain depend on how the radius grew.
            let extra = |(k, c): (usize, usize)| {
                let d = trees[k].dist[c];
                if d <= radius {
                    d - self.weight(c)
                } else {
                    f64::INFINITY
                }
            };
            let Some((k, start)) = (0..trees.len())
                .filter(|&k| !joined[k])
                .flat_map(|k| chain.iter().map(move |&c| (k, c)))
                .min_by(|&a, &b| extra(a).total_cmp(&extra(b)))
            else {
                break;
            };
            joined[k] = true;
            let target_chain = &self.chains[placed[k]];
            let parent = &trees[k].parent;
            let mut g = start;
            while !target_chain.contains(&g) && parent[g] != usize::MAX {
                g = parent[g];
                if target_chain.contains(&g) {
                    break;
                }
                if !chain.contains(&g) {
                    chain.push(g);
                }
            }
        }
        chain.sort_unstable();
        chain
    }

    /// Starts a vertex-weighted search from `sources` into `tree` (see
    /// [`Search::grow_search`]): reaching `g` costs `weight(g)`.
    fn start_search(&self, sources: &[usize], tree: &mut Tree) {
        tree.clear();
        for &s in sources {
            tree.dist[s] = 0.0;
            tree.touched.push(s);
            if self.pricing == Pricing::FreeOnly {
                tree.reached.push(s);
            } else {
                tree.heap.push(Key::new(0.0, self.rank[s]));
            }
        }
    }

    /// Goes on with the search in `tree` until every qubit within `radius` is settled: a
    /// search grown to a larger radius repeats none of its work, and settles the qubits in the
    /// same order as one started at that radius. `reached` lists the qubits settled, in that
    /// order; `parent` leads back towards a source. Between calls a source's distance is its
    /// weight (the cost of sharing it, for [`Search::best_roots`]); during one it is 0.
    fn grow_search(&self, sources: &[usize], radius: f64, tree: &mut Tree) {
        for &s in sources {
            tree.dist[s] = 0.0;
        }
        if self.pricing == Pricing::FreeOnly {
            self.breadth_first(radius, tree);
        } else {
            self.by_cost(radius, tree);
        }
        for &s in sources {
            tree.dist[s] = self.weight(s);
        }
    }

    /// [`Search::grow_search`] where every qubit that may be entered weighs 1 (the chain-length
    /// phase): breadth-first order is Dijkstra's, no heap needed. `reached` is the queue;
    /// `expanded` counts the qubits whose neighbours it holds.
    fn breadth_first(&self, radius: f64, tree: &mut Tree) {
        let Tree {
            dist,
            parent,
            reached,
            touched,
            expanded,
            ..
        } = tree;
        while *expanded < reached.len() {
            let a = reached[*expanded];
            let nd = dist[a] + 1.0;
            // The queue holds distances in increasing order: the rest is as far or farther.
            if nd > radius {
                break;
            }
            *expanded += 1;
            for &b in &self.graph.adjacency[a] {
                if self.usage[b] == 0 && dist[b].is_infinite() {
                    touched.push(b);
                    dist[b] = nd;
                    parent[b] = a;
                    reached.push(b);
                }
            }
        }
    }

    /// [`Search::grow_search`] with a heap, for weights that differ. Paths found beyond the
    /// radius wait in `beyond` (their qubits' distances set, as upper bounds) until a larger
    /// radius takes them into the heap.
    fn by_cost(&self, radius: f64, tree: &mut Tree) {
        let Tree {
            dist,
            parent,
            reached,
            touched,
            heap,
            beyond,
            ..
        } = tree;
        let weights = &self.weights[..];
        beyond.retain(|&key| {
            let near = key.distance() <= radius;
            if near {
                heap.push(key);
            }
            !near
        });
        while let Some(key) = heap.pop() {
            let (d, a) = (key.distance(), self.by_rank[key.rank() as usize] as usize);
            if d > dist[a] {
                continue;
            }
            reached.push(a);
            for &b in &self.graph.adjacency[a] {
                let nd = d + weights[b];
                if nd < dist[b] {
                    if dist[b].is_infinite() {
                        touched.push(b);
                    }
                    dist[b] = nd;
                    parent[b] = a;
                    let key = Key::new(nd, self.rank[b]);
                    if nd <= radius {
                        heap.push(key);
                    } else {
                        beyond.push(key);
                    }
                }
            }
        }
    }
}

/// The variables for which `pick` holds, and their neighbours, in increasing order.
fn with_neighbours(neighbours: &[Vec<usize>], pick: impl Fn(usize) -> bool) -> Vec<usize> {
    let mut chosen = vec![false; neighbours.len()];
    for v in (0..neighbours.len()).filter(|&v| pick(v)) {
        chosen[v] = true;
        for &u in &neighbours[v] {
            chosen[u] = true;
        }
    }
    (0..chosen.len()).filter(|&v| chosen[v]).collect()
}

/// `alpha^k` for `k` from 0 to 12.
fn powers(alpha: f64) -> [f64; 13] {
    std::array::from_fn(|k| alpha.powi(k as i32))
}

/// One neighbour chain's search: distances (infinite where no path was found yet), the way
/// back, and the qubits settled. Kept between searches: only the entries a search touched are
/// reset.
struct Tree {
    dist: Vec<f64>,
    parent: Vec<usize>,
    reached: Vec<usize>,
    /// The qubits whose `dist` and `parent` the last search set.
    touched: Vec<usize>,
    /// The qubits reached within the radius, by distance and tie-breaking rank (integer keys
    /// compare faster than `total_cmp`: 12-15 % less time on the bench's sparse cases; ranks
    /// fit `u32`, the largest graphs have tens of thousands of qubits).
    heap: Frontier,
    /// Keys found beyond the radius searched so far.
    beyond: Vec<Key>,
    /// How many of `reached` the breadth-first search has expanded.
    expanded: usize,
}

impl Tree {
    fn new(qubits: usize) -> Self {
        Tree {
            dist: vec![f64::INFINITY; qubits],
            parent: vec![usize::MAX; qubits],
            reached: Vec::new(),
            touched: Vec::new(),
            heap: Frontier::default(),
            beyond: Vec::new(),
            expanded: 0,
        }
    }

    /// Back to no qubit reached, in time proportional to what the last search touched.
    fn clear(&mut self) {
        for &g in &self.touched {
            self.dist[g] = f64::INFINITY;
            self.parent[g] = usize::MAX;
        }
        self.touched.clear();
        self.reached.clear();
        self.heap.clear();
        self.beyond.clear();
        self.expanded = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Qubits 0-1-2-3-4 in a line and 5 hanging off 2.
    fn line_with_branch() -> Target {
        let edges = [(0, 1), (1, 2), (2, 3), (3, 4), (2, 5)];
        let mut adjacency = vec![Vec::new(); 6];
        for (a, b) in edges {
            adjacency[a].push(b);
            adjacency[b].push(a);
        }
        Target {
            qubits: (0..6).collect(),
            adjacency,
            diameter: 4,
        }
    }

    #[test]
    fn a_chain_steals_only_what_its_neighbour_needs_just_to_reach_it() {
        // Variables v, u, w, x = 0, 1, 2, 3; u is coupled to all three others.
        let graph = line_with_branch();
        let neighbours = vec![vec![1], vec![0, 2, 3], vec![1], vec![1]];
        let mut search = Search::new(&graph, 4, true);
        for (var, chain) in [(0, vec![0]), (1, vec![1, 2, 3]), (2, vec![4]), (3, vec![5])] {
            search.set_chain(var, chain);
        }
        search.steal(0, 1, &neighbours);
        // Qubit 1 served only to reach v; 2 holds u next to x (qubit 5), 3 next to w (4) and
        // is not next to v's chain.
        assert_eq!(search.chains[0], vec![0, 1]);
        assert_eq!(search.chains[1], vec![2, 3]);
        assert_eq!(search.usage, vec![1; 6]);
        // Nothing is left to give: a second steal changes nothing.
        search.steal(0, 1, &neighbours);
        assert_eq!(search.chains[1], vec![2, 3]);
        // A chain of one qubit gives nothing, even when the taker sits on it.
        search.steal(1, 2, &neighbours);
        assert_eq!(search.chains[2], vec![4]);
    }

    #[test]
    fn a_chain_joins_each_neighbour_from_its_nearest_qubit_not_from_the_root() {
        // Root 0; neighbour A's chain is qubit 10 (next to 2), B's is qubit 11 (next to 3
        // and to 6). From the root alone, A is reached over 1-2 and B over 5-6 (two qubits
        // each way, B's shortest path from the root): five qubits. Joined from the chain,
        // B is one qubit (3) past A's path: four.
        let edges = [
            (0, 1),
            (1, 2),
            (2, 10),
            (2, 3),
            (3, 11),
            (0, 5),
            (5, 6),
            (6, 11),
        ];
        let mut adjacency = vec![Vec::new(); 12];
        for (a, b) in edges {
            adjacency[a].push(b);
            adjacency[b].push(a);
        }
        let graph = Target {
            qubits: (0..12).collect(),
            adjacency,
            diameter: 6,
        };
        let mut search = Search::new(&graph, 3, true);
        search.set_chain(0, vec![10]);
        search.set_chain(1, vec![11]);
        let placed = [0, 1];
        let mut trees: Vec<Tree> = (0..2).map(|_| Tree::new(12)).collect();
        for (tree, &u) in trees.iter_mut().zip(&placed) {
            search.start_search(&search.chains[u], tree);
            search.grow_search(&search.chains[u], f64::INFINITY, tree);
        }
        assert_eq!(trees[1].parent[0], 5, "B's own shortest path from the root");
        // A and B cost the same from the root; the tie goes to the first, A.
        assert_eq!(
            search.chain_from(0, &placed, &trees, f64::INFINITY),
            vec![0, 1, 2, 3]
        );
    }

    #[test]
    fn a_pulled_chain_is_rooted_towards_the_pull_and_joins_only_its_own_neighbours() {
        // A's chain is qubit 0, B's qubit 4, on the line 0-1-2-3-4 (5 hangs off 2); free
        // qubits weigh 1. Joining A alone, the best root is 1 (cost 1). Pulled towards B too,
        // roots 1, 2 and 3 all cost 3 (1 + 3, 2 + 2, 3 + 1, less the root's own weight once),
        // and the chain is the root's path to A only: never B's qubit or the branch.
        let graph = line_with_branch();
        let mut search = Search::new(&graph, 3, true);
        search.set_chain(0, vec![0]);
        search.set_chain(1, vec![4]);
        search.set_pricing(Pricing::FreeOnly);
        let mut roots = Vec::new();
        for seed in 0..20 {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            assert_eq!(
                search.steiner_chain(&[0], &mut rng, f64::INFINITY),
                (vec![1], 1.0)
            );
            let (chain, cost) = search.steiner_chain_joining(&[0, 1], 1, &mut rng, f64::INFINITY);
            assert_eq!(cost, 3.0, "seed {seed}");
            assert!(
                [vec![1], vec![1, 2], vec![1, 2, 3]].contains(&chain),
                "seed {seed}: {chain:?}"
            );
            roots.push(chain.len());
        }
        // The tie between the three roots goes every way over 20 seeds.
        for length in 1..=3 {
            assert!(roots.contains(&length), "{roots:?}");
        }
    }

    /// A 6 x 6 grid of qubits, 4-connected.
    fn grid() -> Target {
        let side = 6;
        let mut adjacency = vec![Vec::new(); side * side];
        for r in 0..side {
            for c in 0..side {
                let g = r * side + c;
                if c + 1 < side {
                    adjacency[g].push(g + 1);
                    adjacency[g + 1].push(g);
                }
                if r + 1 < side {
                    adjacency[g].push(g + side);
                    adjacency[g + side].push(g);
                }
            }
        }
        Target {
            qubits: (0..side * side).collect(),
            adjacency,
            diameter: 2 * (side - 1),
        }
    }

    #[test]
    fn a_search_grown_radius_by_radius_settles_what_one_search_to_the_last_radius_does() {
        let graph = grid();
        let mut search = Search::new(&graph, 4, true);
        search.set_chain(0, vec![0, 1]);
        search.set_chain(1, vec![14, 15]);
        search.set_chain(2, vec![15, 21]); // qubit 15 shared: it weighs alpha^2
        search.set_chain(3, vec![28]);
        search.shuffle_ties(&mut Xoshiro256PlusPlus::seed_from_u64(3));
        for pricing in [Pricing::Rising, Pricing::FreeOnly, Pricing::Flat(1.5)] {
            search.set_pricing(pricing);
            let sources = search.chains[0].clone();
            for last in [1.0, 2.5, 4.0, f64::INFINITY] {
                let mut grown = Tree::new(36);
                search.start_search(&sources, &mut grown);
                for radius in [0.5, 1.0, 2.5, 4.0, f64::INFINITY] {
                    if radius <= last {
                        search.grow_search(&sources, radius, &mut grown);
                    }
                }
                let mut once = Tree::new(36);
                search.start_search(&sources, &mut once);
                search.grow_search(&sources, last, &mut once);
                assert_eq!(grown.reached, once.reached, "{pricing:?} to {last}");
                for &g in &once.reached {
                    assert_eq!(grown.dist[g], once.dist[g], "{pricing:?} to {last}: {g}");
                    assert_eq!(
                        grown.parent[g], once.parent[g],
                        "{pricing:?} to {last}: {g}"
                    );
                }
                // Settled: the sources and every other qubit within the radius.
                let within = (0..36)
                    .filter(|&g| {
                        sources.contains(&g) || (once.dist[g] <= last && once.dist[g].is_finite())
                    })
                    .count();
                assert_eq!(once.reached.len(), within, "{pricing:?} to {last}");
            }
        }
    }
}
