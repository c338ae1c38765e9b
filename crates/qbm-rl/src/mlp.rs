//! A small multilayer perceptron on faer: forward, backward and Adam, buffers allocated once.
//!
//! Parameters live in one flat vector (layer by layer: the `out x in` weight matrix in column-major
//! order, then the `out` biases), so that Polyak updates and optimisers see a plain slice.
//! Activations are laid out `features x batch`, column-major: one column per example.

use faer::{Accum, MatMut, MatRef, Par};
use rand::RngExt;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::error::{Result, invalid};

/// A layer's nonlinearity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// `max(0, x)`.
    Relu,
    /// `tanh x`.
    Tanh,
    /// `x`.
    Identity,
}

impl Activation {
    fn apply(self, x: f64) -> f64 {
        match self {
            Activation::Relu => x.max(0.0),
            Activation::Tanh => x.tanh(),
            Activation::Identity => x,
        }
    }

    /// Derivative from the activation's output `y`.
    fn derivative(self, y: f64) -> f64 {
        match self {
            Activation::Relu => f64::from(u8::from(y > 0.0)),
            Activation::Tanh => 1.0 - y * y,
            Activation::Identity => 1.0,
        }
    }
}

/// A fully connected network `sizes[0] -> ... -> sizes[L]` with one activation per layer.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mlp {
    sizes: Vec<usize>,
    activations: Vec<Activation>,
    params: Vec<f64>,
    /// Per layer: the outputs of the last forward pass (`sizes[l+1] x batch`), and the input.
    outputs: Vec<Vec<f64>>,
    input: Vec<f64>,
    batch: usize,
}

impl Mlp {
    /// A network with weights uniform in `+-1/sqrt(fan_in)` (PyTorch's default) and zero biases.
    pub fn new(
        sizes: &[usize],
        activations: &[Activation],
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        if sizes.len() < 2 || activations.len() != sizes.len() - 1 || sizes.contains(&0) {
            return Err(invalid(
                "mlp sizes",
                "need at least two positive sizes and one activation per layer",
                format!("{sizes:?} / {} activations", activations.len()),
            ));
        }
        let mut params = Vec::new();
        for w in sizes.windows(2) {
            let bound = 1.0 / (w[0] as f64).sqrt();
            params.extend((0..w[0] * w[1]).map(|_| rng.random_range(-bound..=bound)));
            params.extend((0..w[1]).map(|_| rng.random_range(-bound..=bound)));
        }
        Ok(Mlp {
            sizes: sizes.to_vec(),
            activations: activations.to_vec(),
            params,
            outputs: Vec::new(),
            input: Vec::new(),
            batch: 0,
        })
    }

    /// `input -> hidden (ReLU each) -> output` with `last` on the output layer: the shape of
    /// every network of the agents (DQN, the actors, DDPG's critic).
    pub fn relu(
        input: usize,
        hidden: &[usize],
        output: usize,
        last: Activation,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Self> {
        let mut sizes = vec![input];
        sizes.extend(hidden);
        sizes.push(output);
        let mut activations = vec![Activation::Relu; hidden.len()];
        activations.push(last);
        Mlp::new(&sizes, &activations, rng)
    }

    /// Number of parameters.
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// The flat parameter vector.
    pub fn params(&self) -> &[f64] {
        &self.params
    }

    /// The flat parameter vector, mutably (for optimisers and Polyak updates).
    pub fn params_mut(&mut self) -> &mut [f64] {
        &mut self.params
    }

    /// Input size.
    pub fn input_size(&self) -> usize {
        self.sizes[0]
    }

    /// Output size.
    pub fn output_size(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Offsets of layer `l`'s weights and biases in the parameter vector.
    fn offsets(&self, l: usize) -> (usize, usize) {
        let mut offset = 0;
        for w in self.sizes.windows(2).take(l) {
            offset += w[0] * w[1] + w[1];
        }
        (offset, offset + self.sizes[l] * self.sizes[l + 1])
    }

    fn ensure_batch(&mut self, batch: usize) {
        if self.batch != batch {
            self.outputs = self.sizes[1..]
                .iter()
                .map(|&s| vec![0.0; s * batch])
                .collect();
            self.input = vec![0.0; self.sizes[0] * batch];
            self.batch = batch;
        }
    }

    /// Forward pass over a batch (`input` is `sizes[0] x batch`, column-major: example after
    /// example); returns the outputs (`sizes[L] x batch`) and keeps what backward needs.
    pub fn forward(&mut self, input: &[f64], batch: usize) -> &[f64] {
        self.ensure_batch(batch);
        self.input.copy_from_slice(&input[..self.sizes[0] * batch]);
        for l in 0..self.sizes.len() - 1 {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w_at, b_at) = self.offsets(l);
            let (before, rest) = self.outputs.split_at_mut(l);
            let previous: &[f64] = if l == 0 { &self.input } else { &before[l - 1] };
            let out = &mut rest[0];
            let w = MatRef::from_column_major_slice(&self.params[w_at..b_at], n_out, n_in);
            let x = MatRef::from_column_major_slice(previous, n_in, batch);
            faer::linalg::matmul::matmul(
                MatMut::from_column_major_slice_mut(out, n_out, batch),
                Accum::Replace,
                w,
                x,
                1.0,
                Par::Seq,
            );
            let bias = &self.params[b_at..b_at + n_out];
            let act = self.activations[l];
            for column in out.chunks_exact_mut(n_out) {
                for (y, b) in column.iter_mut().zip(bias) {
                    *y = act.apply(*y + b);
                }
            }
        }
        &self.outputs[self.outputs.len() - 1]
    }

    /// Backward pass of the last forward: given `dL/dy` (`sizes[L] x batch`), writes `dL/dparams`
    /// into `gradient` (overwritten, one entry per parameter).
    pub fn backward(&mut self, output_gradient: &[f64], gradient: &mut [f64]) {
        self.backpropagate(output_gradient, Some(gradient), None);
    }

    /// The input gradient of the last forward: given `dL/dy` (`sizes[L] x batch`), writes
    /// `dL/dx` (`sizes[0] x batch`, the layout of the input) into `input_gradient`. DDPG's actor
    /// update takes `dQ/da` through the critic this way.
    pub fn input_gradient(&mut self, output_gradient: &[f64], input_gradient: &mut [f64]) {
        self.backpropagate(output_gradient, None, Some(input_gradient));
    }

    /// Both gradients of the last forward in one pass.
    pub fn backward_with_input(
        &mut self,
        output_gradient: &[f64],
        gradient: &mut [f64],
        input_gradient: &mut [f64],
    ) {
        self.backpropagate(output_gradient, Some(gradient), Some(input_gradient));
    }

    fn backpropagate(
        &mut self,
        output_gradient: &[f64],
        mut gradient: Option<&mut [f64]>,
        input_gradient: Option<&mut [f64]>,
    ) {
        let batch = self.batch;
        let mut delta = output_gradient.to_vec();
        let mut input_gradient = input_gradient;
        for l in (0..self.sizes.len() - 1).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w_at, b_at) = self.offsets(l);
            let act = self.activations[l];
            for (d, y) in delta.iter_mut().zip(&self.outputs[l]) {
                *d *= act.derivative(*y);
            }
            let dz = MatRef::from_column_major_slice(&delta, n_out, batch);
            if let Some(gradient) = gradient.as_deref_mut() {
                let previous: &[f64] = if l == 0 {
                    &self.input
                } else {
                    &self.outputs[l - 1]
                };
                let x = MatRef::from_column_major_slice(previous, n_in, batch);
                let (weights_grad, rest) = gradient[w_at..].split_at_mut(b_at - w_at);
                faer::linalg::matmul::matmul(
                    MatMut::from_column_major_slice_mut(weights_grad, n_out, n_in),
                    Accum::Replace,
                    dz,
                    x.transpose(),
                    1.0,
                    Par::Seq,
                );
                let bias_grad = &mut rest[..n_out];
                bias_grad.fill(0.0);
                for column in delta.chunks_exact(n_out) {
                    for (g, d) in bias_grad.iter_mut().zip(column) {
                        *g += d;
                    }
                }
            }
            let wanted = l > 0 || input_gradient.is_some();
            if wanted {
                let w = MatRef::from_column_major_slice(&self.params[w_at..b_at], n_out, n_in);
                let mut next = vec![0.0; n_in * batch];
                faer::linalg::matmul::matmul(
                    MatMut::from_column_major_slice_mut(&mut next, n_in, batch),
                    Accum::Replace,
                    w.transpose(),
                    dz,
                    1.0,
                    Par::Seq,
                );
                if l == 0 {
                    if let Some(out) = input_gradient.take() {
                        out.copy_from_slice(&next);
                    }
                } else {
                    delta = next;
                }
            }
        }
    }

    /// `params = (1 - tau) params + tau other` (the networks must have the same shape).
    pub fn polyak_towards(&mut self, other: &Mlp, tau: f64) {
        for (p, o) in self.params.iter_mut().zip(&other.params) {
            *p = (1.0 - tau) * *p + tau * o;
        }
    }
}

/// Adam (Kingma and Ba) with PyTorch's defaults, its moment buffers allocated once.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Adam {
    lr: f64,
    beta1: f64,
    beta2: f64,
    epsilon: f64,
    m: Vec<f64>,
    v: Vec<f64>,
    t: i32,
}

impl Adam {
    /// For `n` parameters.
    pub fn new(n: usize, lr: f64) -> Self {
        Adam {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// Sets the learning rate (for schedules).
    pub fn set_lr(&mut self, lr: f64) {
        self.lr = lr;
    }

    /// One descent step on `params` along `gradient`.
    pub fn step(&mut self, params: &mut [f64], gradient: &[f64]) {
        self.t += 1;
        let c1 = 1.0 - self.beta1.powi(self.t);
        let c2 = 1.0 - self.beta2.powi(self.t);
        for ((p, g), (m, v)) in params
            .iter_mut()
            .zip(gradient)
            .zip(self.m.iter_mut().zip(self.v.iter_mut()))
        {
            *m = self.beta1 * *m + (1.0 - self.beta1) * g;
            *v = self.beta2 * *v + (1.0 - self.beta2) * g * g;
            *p -= self.lr * (*m / c1) / ((*v / c2).sqrt() + self.epsilon);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn backward_matches_finite_differences(seed in any::<u64>(), batch in 1usize..5, hidden in 1usize..6, tanh in any::<bool>()) {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            let act = if tanh { Activation::Tanh } else { Activation::Relu };
            let mut net = Mlp::new(&[3, hidden, hidden, 2], &[act, act, Activation::Identity], &mut rng).unwrap();
            let input: Vec<f64> = (0..3 * batch).map(|_| rng.random_range(-1.0..1.0)).collect();
            let weights: Vec<f64> = (0..2 * batch).map(|_| rng.random_range(-1.0..1.0)).collect();
            // Loss L = sum_k weights_k y_k, so dL/dy = weights.
            let loss = |net: &mut Mlp| net.forward(&input, batch).iter().zip(&weights).map(|(y, w)| y * w).sum::<f64>();
            loss(&mut net);
            let mut gradient = vec![0.0; net.num_params()];
            net.backward(&weights, &mut gradient);
            let h = 1e-6;
            for (k, &analytic) in gradient.iter().enumerate() {
                let original = net.params()[k];
                net.params_mut()[k] = original + h;
                let up = loss(&mut net);
                net.params_mut()[k] = original - h;
                let down = loss(&mut net);
                net.params_mut()[k] = original;
                let numeric = (up - down) / (2.0 * h);
                // Central differences: error O(h^2) ~ 1e-12 plus rounding ~ 1e-10 / h; ReLU kinks
                // within h of a unit are vanishingly rare with random inputs.
                prop_assert!((numeric - analytic).abs() < 1e-6 * (1.0 + numeric.abs()), "param {k}: {numeric} vs {analytic}");
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn input_gradient_matches_finite_differences(seed in any::<u64>(), batch in 1usize..4, hidden in 1usize..6) {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            // The shape of DDPG's critic on a state-action input: tanh hidden layers, one output.
            let mut net = Mlp::new(&[4, hidden, hidden, 1], &[Activation::Tanh, Activation::Relu, Activation::Identity], &mut rng).unwrap();
            let mut input: Vec<f64> = (0..4 * batch).map(|_| rng.random_range(-1.0..1.0)).collect();
            let weights: Vec<f64> = (0..batch).map(|_| rng.random_range(-1.0..1.0)).collect();
            let loss = |net: &mut Mlp, input: &[f64]| net.forward(input, batch).iter().zip(&weights).map(|(y, w)| y * w).sum::<f64>();
            loss(&mut net, &input);
            let mut dx = vec![0.0; input.len()];
            let mut dp = vec![0.0; net.num_params()];
            let mut dx_both = vec![0.0; input.len()];
            net.input_gradient(&weights, &mut dx);
            net.backward_with_input(&weights, &mut dp, &mut dx_both);
            prop_assert_eq!(&dx, &dx_both);
            let mut dp_alone = vec![0.0; net.num_params()];
            net.backward(&weights, &mut dp_alone);
            prop_assert_eq!(&dp, &dp_alone);
            let h = 1e-6;
            for k in 0..input.len() {
                let original = input[k];
                input[k] = original + h;
                let up = loss(&mut net, &input);
                input[k] = original - h;
                let down = loss(&mut net, &input);
                input[k] = original;
                let numeric = (up - down) / (2.0 * h);
                // As for the parameter gradient: O(h^2) truncation plus ~1e-10 rounding.
                prop_assert!((numeric - dx[k]).abs() < 1e-6 * (1.0 + numeric.abs()), "input {k}: {numeric} vs {}", dx[k]);
            }
        }
    }

    #[test]
    fn adam_minimises_a_quadratic() {
        let mut x = vec![3.0, -2.0];
        let mut adam = Adam::new(2, 0.1);
        for _ in 0..500 {
            let g = vec![2.0 * x[0], 2.0 * x[1]];
            adam.step(&mut x, &g);
        }
        assert!(x.iter().all(|v| v.abs() < 1e-2), "{x:?}");
    }

    #[test]
    fn bad_shapes_are_rejected() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        assert!(Mlp::new(&[3], &[], &mut rng).is_err());
        assert!(
            Mlp::new(
                &[3, 0, 1],
                &[Activation::Relu, Activation::Identity],
                &mut rng
            )
            .is_err()
        );
        assert!(Mlp::new(&[3, 2], &[], &mut rng).is_err());
        let net = Mlp::new(
            &[1, 8, 8, 2],
            &[Activation::Relu, Activation::Relu, Activation::Identity],
            &mut rng,
        )
        .unwrap();
        assert_eq!(net.num_params(), 8 + 8 + 64 + 8 + 16 + 2);
    }
}
