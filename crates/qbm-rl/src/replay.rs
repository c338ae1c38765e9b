//! Experience replay and training schedules.

use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;

/// One environment transition.
#[derive(Debug, Clone, PartialEq)]
pub struct Transition {
    /// Observation before the action.
    pub state: Vec<f64>,
    /// The discrete action taken.
    pub action: usize,
    /// The reward received.
    pub reward: f64,
    /// Observation after the action.
    pub next_state: Vec<f64>,
    /// Whether the next state is terminal (truncation is not: it is bootstrapped).
    pub terminal: bool,
}

/// A bounded buffer; once full, the oldest transition is overwritten.
#[derive(Debug, Clone)]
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

/// The interaction loop FERL and DQN share: one environment step at a time, a reset whenever
/// an episode has ended, every transition stored.
#[derive(Debug, Clone, Default)]
pub struct Interaction {
    state: Option<Vec<f64>>,
    /// Episodes finished so far.
    pub episodes: usize,
}

impl Interaction {
    /// Takes one step with the action `choose` picks for the current observation.
    pub fn step(
        &mut self,
        env: &mut dyn beamline_envs::Env,
        buffer: &mut ReplayBuffer,
        rng: &mut Xoshiro256PlusPlus,
        choose: impl FnOnce(&[f64], &mut Xoshiro256PlusPlus) -> crate::Result<usize>,
    ) -> crate::Result<()> {
        let state = match self.state.take() {
            Some(s) => s,
            None => env.reset(rng)?,
        };
        let action = choose(&state, rng)?;
        let step = env.step(&beamline_envs::Action::Discrete(action))?;
        if step.terminated || step.truncated {
            self.episodes += 1;
        } else {
            self.state = Some(step.observation.clone());
        }
        buffer.push(Transition {
            state,
            action,
            reward: step.reward,
            next_state: step.observation,
            terminal: step.terminated,
        });
        Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn t(action: usize) -> Transition {
        Transition {
            state: vec![0.0],
            action,
            reward: 0.0,
            next_state: vec![0.0],
            terminal: false,
        }
    }

    #[test]
    fn buffer_overwrites_the_oldest_and_samples_what_it_holds() {
        let mut b = ReplayBuffer::new(3);
        for a in 0..5 {
            b.push(t(a));
        }
        assert_eq!(b.len(), 3);
        assert_eq!(b.last().unwrap().action, 4);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let drawn: Vec<usize> = b.sample(100, &mut rng).iter().map(|t| t.action).collect();
        assert!(drawn.iter().all(|a| (2..5).contains(a)));
        assert!((2..5).all(|a| drawn.contains(&a)));
        let mut distinct: Vec<usize> = b
            .sample_distinct(10, &mut rng)
            .iter()
            .map(|t| t.action)
            .collect();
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
}
