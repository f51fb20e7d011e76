//! A small multilayer perceptron in f64 with exact backpropagation and Adam.
//!
//! ```text
//!     z_0 = (x − μ_x) ⊘ σ_x
//!     z_l = tanh(W_l z_{l−1} + b_l)        l = 1..L−1
//!     y   = W_L z_{L−1} + b_L,             u = μ_u + σ_u ⊙ y
//! ```
//!
//! The loss of a minibatch B is `(1/|B|) Σ_i Σ_k ((u_ik − target_ik) / σ_u,k)²`, the squared
//! error in normalized output units. Its gradient is backpropagation (the chain rule layer by
//! layer, `tanh' = 1 − tanh²`); `tests/policy.rs` checks it against central differences.
//! Adam: Kingma & Ba, "Adam: a method for stochastic optimization", ICLR 2015, Algorithm 1.

// Index loops over layer rows and sample coordinates read like the formulas.
#![allow(clippy::needless_range_loop)]

use super::PolicyError;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// An MLP with tanh hidden layers and a linear output, plus input and output normalization.
/// Parameters are one flat vector: for each layer its weights (out × in, row-major), then its
/// biases.
#[derive(Clone, Debug, PartialEq)]
pub struct Mlp {
    /// Layer widths: input, hidden..., output.
    pub sizes: Vec<usize>,
    /// Every layer's weights then biases, back to back (layout above).
    pub params: Vec<f64>,
    /// Subtracted from the input before the first layer, one per input.
    pub input_mean: Vec<f64>,
    /// Divides the centred input, one per input.
    pub input_std: Vec<f64>,
    /// Added to the scaled last layer: u = output_mean + output_std · z_L.
    pub output_mean: Vec<f64>,
    /// Scales the last layer, one per output.
    pub output_std: Vec<f64>,
}

/// Per-sample scratch of the forward and backward passes (no allocation per sample).
#[derive(Clone, Debug)]
pub struct Workspace {
    /// Activations z_0..z_L (z_L = y), back to back.
    z: Vec<f64>,
    /// Backpropagated errors, same layout.
    delta: Vec<f64>,
}

impl Mlp {
    /// Glorot-uniform weights, zero biases, identity normalization; seeded.
    ///
    /// # Example
    ///
    /// ```
    /// use dircol::policy::mlp::Mlp;
    ///
    /// let net = Mlp::new(&[4, 16, 16, 1], 7).unwrap();
    /// let mut u = [0.0];
    /// net.forward(&[0.1, 0.2, 0.3, 0.4], &mut net.workspace(), &mut u);
    /// assert!(u[0].is_finite());
    /// assert_eq!(net, Mlp::new(&[4, 16, 16, 1], 7).unwrap()); // same seed, same weights
    /// ```
    pub fn new(sizes: &[usize], seed: u64) -> Result<Self, PolicyError> {
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(PolicyError::invalid(
                "policy.hidden",
                format!("layer widths must be positive, got {sizes:?}"),
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut params = Vec::with_capacity(param_count(sizes));
        for w in sizes.windows(2) {
            let (fan_in, fan_out) = (w[0], w[1]);
            let limit = (6.0 / (fan_in + fan_out) as f64).sqrt();
            params.extend((0..fan_in * fan_out).map(|_| rng.random_range(-limit..limit)));
            params.extend(std::iter::repeat_n(0.0, fan_out));
        }
        let (n_in, n_out) = (sizes[0], sizes[sizes.len() - 1]);
        Ok(Mlp {
            sizes: sizes.to_vec(),
            params,
            input_mean: vec![0.0; n_in],
            input_std: vec![1.0; n_in],
            output_mean: vec![0.0; n_out],
            output_std: vec![1.0; n_out],
        })
    }

    /// Input width, `sizes[0]`.
    pub fn inputs(&self) -> usize {
        self.sizes[0]
    }

    /// Output width, the last of `sizes`.
    pub fn outputs(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Scratch sized for this network's layers.
    pub fn workspace(&self) -> Workspace {
        let total: usize = self.sizes.iter().sum();
        Workspace {
            z: vec![0.0; total],
            delta: vec![0.0; total],
        }
    }

    /// Offsets of layer l's weights and biases in `params`.
    fn layer_offsets(&self, l: usize) -> (usize, usize) {
        let start = param_count(&self.sizes[..=l]);
        (start, start + self.sizes[l] * self.sizes[l + 1])
    }

    /// u = π(x).
    pub fn forward(&self, x: &[f64], ws: &mut Workspace, u: &mut [f64]) {
        self.forward_pass(x, ws);
        let out = self.output_start();
        for k in 0..self.outputs() {
            u[k] = self.output_mean[k] + self.output_std[k] * ws.z[out + k];
        }
    }

    fn output_start(&self) -> usize {
        self.sizes[..self.sizes.len() - 1].iter().sum()
    }

    fn forward_pass(&self, x: &[f64], ws: &mut Workspace) {
        for i in 0..self.inputs() {
            ws.z[i] = (x[i] - self.input_mean[i]) / self.input_std[i];
        }
        let layers = self.sizes.len() - 1;
        let mut at = 0;
        for l in 0..layers {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layer_offsets(l);
            let (done, rest) = ws.z.split_at_mut(at + n_in);
            let input = &done[at..];
            for o in 0..n_out {
                let row = &self.params[w + o * n_in..w + (o + 1) * n_in];
                let a = self.params[b + o] + dot(row, input);
                rest[o] = if l + 1 < layers { a.tanh() } else { a };
            }
            at += n_in;
        }
    }

    /// Adds the gradient of `Σ_k ((π(x)_k − target_k) / σ_u,k)² · weight` to `grad` and returns
    /// that loss term.
    pub fn accumulate_gradient(
        &self,
        x: &[f64],
        target: &[f64],
        weight: f64,
        ws: &mut Workspace,
        grad: &mut [f64],
    ) -> f64 {
        self.forward_pass(x, ws);
        let layers = self.sizes.len() - 1;
        let out = self.output_start();
        let mut loss = 0.0;
        for k in 0..self.outputs() {
            let y_target = (target[k] - self.output_mean[k]) / self.output_std[k];
            let e = ws.z[out + k] - y_target;
            loss += weight * e * e;
            ws.delta[out + k] = 2.0 * weight * e;
        }
        // Backward: delta of layer l+1's pre-activation → weight gradient and delta of z_l.
        let mut at_out = out;
        for l in (0..layers).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let at_in = at_out - n_in;
            let (w, b) = self.layer_offsets(l);
            for o in 0..n_out {
                let d = ws.delta[at_out + o];
                grad[b + o] += d;
                let g_row = &mut grad[w + o * n_in..w + (o + 1) * n_in];
                for (g, &z) in g_row.iter_mut().zip(&ws.z[at_in..at_out]) {
                    *g += d * z;
                }
            }
            if l > 0 {
                for i in 0..n_in {
                    let mut s = 0.0;
                    for o in 0..n_out {
                        s += self.params[w + o * n_in + i] * ws.delta[at_out + o];
                    }
                    // z_l = tanh(a_l): da = (1 − z²) dz.
                    let z = ws.z[at_in + i];
                    ws.delta[at_in + i] = s * (1.0 - z * z);
                }
            }
            at_out = at_in;
        }
        loss
    }

    /// Checks sizes and finiteness (for loaded files).
    pub fn validate(&self) -> Result<(), PolicyError> {
        if self.sizes.len() < 2 || self.sizes.contains(&0) {
            return Err(PolicyError::invalid(
                "layers",
                "need at least two positive widths",
            ));
        }
        if self.params.len() != param_count(&self.sizes) {
            return Err(PolicyError::invalid(
                "params",
                format!(
                    "has {} values, the layer widths need {}",
                    self.params.len(),
                    param_count(&self.sizes)
                ),
            ));
        }
        for (name, v, n, positive) in [
            ("input_mean", &self.input_mean, self.inputs(), false),
            ("input_std", &self.input_std, self.inputs(), true),
            ("output_mean", &self.output_mean, self.outputs(), false),
            ("output_std", &self.output_std, self.outputs(), true),
            ("params", &self.params, self.params.len(), false),
        ] {
            if v.len() != n {
                return Err(PolicyError::invalid(
                    name,
                    format!("has {} values, expected {n}", v.len()),
                ));
            }
            if let Some(i) = v
                .iter()
                .position(|x| !x.is_finite() || (positive && *x <= 0.0))
            {
                return Err(PolicyError::invalid(
                    format!("{name}[{i}]"),
                    if positive {
                        "must be a positive finite number"
                    } else {
                        "must be finite"
                    },
                ));
            }
        }
        Ok(())
    }
}

/// Number of parameters of an MLP with these widths.
pub fn param_count(sizes: &[usize]) -> usize {
    sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum()
}

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Adam state (Kingma & Ba 2015) with the usual β₁ = 0.9, β₂ = 0.999, ε = 1e-8.
#[derive(Clone, Debug)]
pub struct Adam {
    /// Step size α.
    pub learning_rate: f64,
    m: Vec<f64>,
    v: Vec<f64>,
    steps: i32,
}

impl Adam {
    /// Zero moments for `parameters` parameters.
    pub fn new(parameters: usize, learning_rate: f64) -> Self {
        Adam {
            learning_rate,
            m: vec![0.0; parameters],
            v: vec![0.0; parameters],
            steps: 0,
        }
    }

    /// One step on `params` with gradient `grad`.
    pub fn step(&mut self, params: &mut [f64], grad: &[f64]) {
        const B1: f64 = 0.9;
        const B2: f64 = 0.999;
        self.steps = self.steps.saturating_add(1);
        let c1 = 1.0 - B1.powi(self.steps);
        let c2 = 1.0 - B2.powi(self.steps);
        for ((p, g), (m, v)) in params
            .iter_mut()
            .zip(grad)
            .zip(self.m.iter_mut().zip(self.v.iter_mut()))
        {
            *m = B1 * *m + (1.0 - B1) * g;
            *v = B2 * *v + (1.0 - B2) * g * g;
            *p -= self.learning_rate * (*m / c1) / ((*v / c2).sqrt() + 1e-8);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adam_minimizes_a_quadratic() {
        let mut adam = Adam::new(2, 0.1);
        let mut p = vec![3.0, -2.0];
        for _ in 0..500 {
            let g = vec![2.0 * p[0], 8.0 * p[1]];
            adam.step(&mut p, &g);
        }
        assert!(p[0].abs() < 1e-2 && p[1].abs() < 1e-2, "{p:?}");
    }
}
