//! The weighted chain searches' priority queue: a four-ary min-heap of packed keys.
//!
//! A key is a qubit's distance (its bit pattern: distances are finite and non-negative, whose
//! bit patterns order as the numbers do) above its tie-breaking rank, in one `u128`, so that
//! keys compare in two instructions and a node's least child is chosen without branches. Four
//! children a node halve the levels a pop walks down (about 9 to 5 on the frontiers of
//! pegasus(16) searches, a few hundred qubits), and the branch on which child is least, which
//! the processor cannot predict, went with them: `std`'s binary heap spent a third of the
//! embedding bench's time in `pop`. Keys are unique (a qubit is queued again only nearer, and
//! ranks are unique), so any min-heap pops them in the same order.

/// A queued qubit: its distance and its rank.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) struct Key(u128);

impl Key {
    pub(crate) fn new(distance: f64, rank: u32) -> Self {
        debug_assert!(distance >= 0.0 && distance.is_finite());
        Key((u128::from(distance.to_bits()) << 32) | u128::from(rank))
    }

    pub(crate) fn distance(self) -> f64 {
        f64::from_bits((self.0 >> 32) as u64)
    }

    pub(crate) fn rank(self) -> u32 {
        self.0 as u32
    }
}

/// Min-heap of [`Key`]s (four children a node).
#[derive(Debug, Default)]
pub(crate) struct Frontier {
    keys: Vec<Key>,
}

impl Frontier {
    pub(crate) fn push(&mut self, key: Key) {
        self.keys.push(key);
        self.rise(self.keys.len() - 1, key);
    }

    /// Puts `key` in the hole at `i` or above it, moving the greater keys on its way down.
    #[inline]
    fn rise(&mut self, mut i: usize, key: Key) {
        while i > 0 {
            let parent = (i - 1) / 4;
            if self.keys[parent] <= key {
                break;
            }
            self.keys[i] = self.keys[parent];
            i = parent;
        }
        self.keys[i] = key;
    }

    /// The least key, removed.
    pub(crate) fn pop(&mut self) -> Option<Key> {
        let last = self.keys.pop()?;
        if self.keys.is_empty() {
            return Some(last);
        }
        let top = self.keys[0];
        // The hole left at the root moves down along the least children to a leaf, then the
        // last key moves up from there (it mostly belongs near the bottom): one comparison a
        // level on the way down fewer than sifting the last key down.
        let n = self.keys.len();
        let mut hole = 0;
        loop {
            let first = 4 * hole + 1;
            if first + 4 <= n {
                let c = &self.keys[first..first + 4];
                let (a, ia) = if c[1] < c[0] { (c[1], 1) } else { (c[0], 0) };
                let (b, ib) = if c[3] < c[2] { (c[3], 3) } else { (c[2], 2) };
                let (least, at) = if b < a { (b, ib) } else { (a, ia) };
                self.keys[hole] = least;
                hole = first + at;
            } else {
                if first < n {
                    let mut at = first;
                    for c in first + 1..n {
                        if self.keys[c] < self.keys[at] {
                            at = c;
                        }
                    }
                    self.keys[hole] = self.keys[at];
                    hole = at;
                }
                break;
            }
        }
        self.rise(hole, last);
        Some(top)
    }

    pub(crate) fn clear(&mut self) {
        self.keys.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Against a sorted list: every pop is the least key queued, whatever mix of pushes
        /// and pops came before, and keys order by distance, then rank.
        #[test]
        fn pops_the_least_key_queued(
            ops in proptest::collection::vec((0u32..1000, 0u32..64, any::<bool>()), 1..400)
        ) {
            let mut frontier = Frontier::default();
            let mut queued: Vec<(f64, u32)> = Vec::new();
            for (rank, steps, pop) in ops {
                if pop {
                    let least = queued
                        .iter()
                        .enumerate()
                        .min_by(|a, b| a.1.0.total_cmp(&b.1.0).then(a.1.1.cmp(&b.1.1)))
                        .map(|(i, _)| i);
                    let expected = least.map(|i| queued.swap_remove(i));
                    let got = frontier.pop().map(|k| (k.distance(), k.rank()));
                    prop_assert_eq!(got, expected);
                } else {
                    // Distances of the searches' kind: sums of weights such as 1, 1.5, 2.25.
                    let distance = f64::from(steps) * 0.75;
                    frontier.push(Key::new(distance, rank));
                    queued.push((distance, rank));
                }
            }
            frontier.clear();
            prop_assert_eq!(frontier.pop(), None);
        }
    }
}
