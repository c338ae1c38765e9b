//! Experience replay and training schedules.

use beamline_envs::Action;
use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;

/// One environment transition.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Transition {
    /// Observation before the action.
    pub state: Vec<f64>,
    /// The action taken.
    pub action: Action,
    /// The reward received.
    pub reward: f64,
    /// Observation after the action.
    pub next_state: Vec<f64>,
    /// Whether the next state is terminal (truncation is not: it is bootstrapped).
    pub terminal: bool,
    /// Whether the episode was cut short after this step (a step limit): the episode ended,
    /// but the next state is not terminal.
    pub truncated: bool,
}

/// A bounded buffer; once full, the oldest transition is overwritten.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ReplayBuffer {
    capacity: usize,
    items: Vec<Transition>,
    next: usize,
}

impl ReplayBuffer {
    /// An empty buffer of `capacity` (at least 1) transitions.
    pub fn new(capacity: usize) -> Self {
        ReplayBuffer {
            capacity: capacity.max(1),
            items: Vec::new(),
            next: 0,
        }
    }

    /// Stores a transition.
    pub fn push(&mut self, t: Transition) {
        if self.items.len() < self.capacity {
            self.items.push(t);
        } else {
            self.items[self.next] = t;
        }
        self.next = (self.next + 1) % self.capacity;
    }

    /// Number stored.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Whether empty.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// `size` transitions drawn uniformly with replacement.
    pub fn sample(&self, size: usize, rng: &mut Xoshiro256PlusPlus) -> Vec<&Transition> {
        if self.items.is_empty() {
            return Vec::new();
        }
        (0..size)
            .map(|_| &self.items[rng.random_range(0..self.items.len())])
            .collect()
    }

    /// `min(size, len)` distinct transitions, uniformly without replacement (the paper code's
    /// `random.sample`).
    pub fn sample_distinct(&self, size: usize, rng: &mut Xoshiro256PlusPlus) -> Vec<&Transition> {
        let n = self.items.len();
        let mut indices: Vec<usize> = (0..n).collect();
        let take = size.min(n);
        for k in 0..take {
            let pick = rng.random_range(k..n);
            indices.swap(k, pick);
        }
        indices[..take].iter().map(|&i| &self.items[i]).collect()
    }

    /// The most recent transition.
    pub fn last(&self) -> Option<&Transition> {
        if self.items.is_empty() {
            None
        } else {
            let i = (self.next + self.capacity - 1) % self.capacity;
            self.items.get(i.min(self.items.len() - 1))
        }
    }
}

/// With probability `epsilon` a uniformly random action of `n`, else `greedy()`'s.
pub fn epsilon_greedy(
    epsilon: f64,
    n: usize,
    rng: &mut Xoshiro256PlusPlus,
    greedy: impl FnOnce(&mut Xoshiro256PlusPlus) -> crate::Result<usize>,
) -> crate::Result<usize> {
    if rng.random::<f64>() < epsilon {
        Ok(rng.random_range(0..n))
    } else {
        greedy(rng)
    }
}

/// A value moving linearly from `start` to `end` over the first `fraction` of `total` steps,
/// then staying at `end`.
pub fn linear_schedule(start: f64, end: f64, fraction: f64, step: usize, total: usize) -> f64 {
    let span = (fraction * total as f64).max(1.0);
    let progress = (step as f64 / span).min(1.0);
    start + (end - start) * progress
}

/// Element `index` of numpy's `linspace(start, end, points)`: `points` values evenly spaced
/// from `start` to exactly `end` (`[start]` for one point); past the last point, `end`.
pub fn linspace_at(start: f64, end: f64, points: usize, index: usize) -> f64 {
    if index + 1 >= points {
        return if points == 1 && index == 0 {
            start
        } else {
            end
        };
    }
    let step = (end - start) / (points - 1) as f64;
    start + index as f64 * step
}

/// The paper code's epsilon array at `step` of `total`: `linspace(start, end, int(fraction *
/// total))` followed by `end` for the remaining steps.
pub fn paper_code_epsilon(start: f64, end: f64, fraction: f64, step: usize, total: usize) -> f64 {
    let decay = (fraction * total as f64).floor() as usize;
    if step < decay {
        linspace_at(start, end, decay, step)
    } else {
        end
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn t(action: usize) -> Transition {
        Transition {
            state: vec![0.0],
            action: Action::Discrete(action),
            reward: 0.0,
            next_state: vec![0.0],
            terminal: false,
            truncated: false,
        }
    }

    #[test]
    fn buffer_overwrites_the_oldest_and_samples_what_it_holds() {
        let mut b = ReplayBuffer::new(3);
        for a in 0..5 {
            b.push(t(a));
        }
        assert_eq!(b.len(), 3);
        assert_eq!(b.last().unwrap().action, Action::Discrete(4));
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let index = |t: &&Transition| match t.action {
            Action::Discrete(a) => a,
            Action::Continuous(_) => unreachable!(),
        };
        let drawn: Vec<usize> = b.sample(100, &mut rng).iter().map(index).collect();
        assert!(drawn.iter().all(|a| (2..5).contains(a)));
        assert!((2..5).all(|a| drawn.contains(&a)));
        let mut distinct: Vec<usize> = b.sample_distinct(10, &mut rng).iter().map(index).collect();
        distinct.sort_unstable();
        assert_eq!(distinct, vec![2, 3, 4]);
        assert_eq!(b.sample_distinct(2, &mut rng).len(), 2);
    }

    #[test]
    fn schedule_reaches_its_end_at_the_fraction() {
        assert_eq!(linear_schedule(1.0, 0.0, 0.5, 0, 100), 1.0);
        assert_eq!(linear_schedule(1.0, 0.0, 0.5, 25, 100), 0.5);
        assert_eq!(linear_schedule(1.0, 0.0, 0.5, 80, 100), 0.0);
    }

    #[test]
    fn paper_code_schedules_are_numpy_linspace_arrays() {
        // numpy.linspace(0.04778, 0.000201, 10): first and last exact, step (end - start) / 9.
        let lr: Vec<f64> = (0..10)
            .map(|i| linspace_at(0.04778, 0.000201, 10, i))
            .collect();
        assert_eq!((lr[0], lr[9]), (0.04778, 0.000201));
        assert!((lr[1] - (0.04778 - (0.04778 - 0.000201) / 9.0)).abs() < 1e-15);
        assert_eq!(linspace_at(3.0, 7.0, 1, 0), 3.0);
        // T = 10, fraction 0.766: int(7.66) = 7 points from 1 to exactly 0, then 0.
        let eps: Vec<f64> = (0..10)
            .map(|t| paper_code_epsilon(1.0, 0.0, 0.766, t, 10))
            .collect();
        assert_eq!(eps[0], 1.0);
        assert!((eps[1] - 5.0 / 6.0).abs() < 1e-15);
        assert_eq!(&eps[6..], &[0.0, 0.0, 0.0, 0.0]);
        assert!(eps[5] > 0.0);
        // T = 3: int(2.298) = 2 points: [1, 0], then 0; the linear schedule is still at 1/3.
        assert_eq!(paper_code_epsilon(1.0, 0.0, 0.766, 1, 3), 0.0);
        assert!(linear_schedule(1.0, 0.0, 0.766, 1, 3) > 0.5);
    }
}
