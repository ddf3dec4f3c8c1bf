//! A multilayer perceptron on one flat parameter buffer.
//!
//! Layer `l` maps `sizes[l]` inputs to `sizes[l + 1]` outputs: its weight (`out × in`,
//! row-major, PyTorch's `Linear.weight` layout) then its bias (`out`) sit contiguously in the
//! buffer, layer after layer. Hidden layers apply the activation; the output layer is linear.
//! Batches are row-major `batch × width` matrices. Because the parameters are one slice, Adam,
//! conjugate gradient, checkpoints and reductions across threads all work on `&[T]`.

use std::ops::Range;

use rand::Rng;

use super::activation::Activation;
use super::error::NnError;
use super::scalar::{Real, Strides, gemm};

/// The architecture of an MLP (it holds no parameters).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mlp {
    sizes: Vec<usize>,
    activation: Activation,
    /// Offset of each layer's weight in the parameter buffer (its bias follows the weight).
    offsets: Vec<usize>,
    params: usize,
}

/// Per-batch buffers of [`Mlp::forward`], [`Mlp::backward`] and [`Mlp::jvp`]. They grow to
/// the largest batch seen and are reused, so steady-state training does not allocate.
#[derive(Debug, Clone, Default)]
pub struct Workspace<T> {
    batch: usize,
    /// Output of each layer (batch × sizes[l + 1]).
    outputs: Vec<Vec<T>>,
    delta: Vec<T>,
    delta_prev: Vec<T>,
    tangent: Vec<T>,
    tangent_prev: Vec<T>,
}

impl<T: Real> Workspace<T> {
    /// The outputs of layer `layer` from the last forward pass (batch × width).
    pub fn layer_output(&self, layer: usize) -> &[T] {
        &self.outputs[layer]
    }

    fn prepare(&mut self, mlp: &Mlp, batch: usize) {
        let widest = mlp.sizes.iter().copied().max().unwrap_or(0);
        if self.outputs.len() != mlp.layers() {
            self.outputs = vec![Vec::new(); mlp.layers()];
        }
        for (l, out) in self.outputs.iter_mut().enumerate() {
            let len = batch * mlp.sizes[l + 1];
            if out.len() != len {
                out.resize(len, T::zero());
            }
        }
        for buf in [
            &mut self.delta,
            &mut self.delta_prev,
            &mut self.tangent,
            &mut self.tangent_prev,
        ] {
            if buf.len() < batch * widest {
                buf.resize(batch * widest, T::zero());
            }
        }
        self.batch = batch;
    }
}

/// Batches up to this size take the row-by-row path (dot products) instead of `gemm`.
const SMALL_BATCH: usize = 4;

impl Mlp {
    /// An MLP with layer widths `sizes` (input, hidden…, output) and hidden activation
    /// `activation`.
    ///
    /// Errors: [`NnError::Architecture`] for fewer than two sizes or a zero width.
    pub fn new(sizes: &[usize], activation: Activation) -> Result<Mlp, NnError> {
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(NnError::Architecture(format!(
                "an MLP needs at least an input and an output width, all positive; got {sizes:?}"
            )));
        }
        let mut offsets = Vec::with_capacity(sizes.len() - 1);
        let mut params = 0;
        for w in sizes.windows(2) {
            offsets.push(params);
            params += w[1] * w[0] + w[1];
        }
        Ok(Mlp {
            sizes: sizes.to_vec(),
            activation,
            offsets,
            params,
        })
    }

    /// Layer widths: input, hidden…, output.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }
    /// The hidden widths (the sizes without the input and the output).
    pub fn hidden(&self) -> &[usize] {
        &self.sizes[1..self.sizes.len() - 1]
    }
    /// The hidden-layer activation.
    pub fn activation(&self) -> Activation {
        self.activation
    }
    /// Input width.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }
    /// Output width.
    pub fn output_dim(&self) -> usize {
        *self.sizes.last().expect("at least two sizes")
    }
    /// Number of affine layers.
    pub fn layers(&self) -> usize {
        self.sizes.len() - 1
    }
    /// Length of the parameter buffer.
    pub fn num_params(&self) -> usize {
        self.params
    }
    /// Where layer `layer`'s weight (`out × in`, row-major) and bias sit in the buffer.
    pub fn layer_ranges(&self, layer: usize) -> (Range<usize>, Range<usize>) {
        let (inputs, outputs) = (self.sizes[layer], self.sizes[layer + 1]);
        let w = self.offsets[layer];
        let b = w + inputs * outputs;
        (w..b, b..b + outputs)
    }

    /// Parameters initialized like PyTorch's `Linear` (weights and biases uniform in
    /// ±1/√fan_in), with the last layer's weight and bias multiplied by `last_layer_scale`
    /// (mjrl uses 0.01 so that a new policy starts near zero).
    pub fn init<T: Real>(&self, rng: &mut impl Rng, last_layer_scale: f64) -> Vec<T> {
        let mut params = vec![T::zero(); self.params];
        for layer in 0..self.layers() {
            let bound = 1.0 / (self.sizes[layer] as f64).sqrt();
            let scale = if layer + 1 == self.layers() {
                last_layer_scale
            } else {
                1.0
            };
            let (w, b) = self.layer_ranges(layer);
            for p in &mut params[w.start..b.end] {
                *p = T::lit(scale * rng.random_range(-bound..bound));
            }
        }
        params
    }

    fn check(&self, params: &[impl Sized], input: &[impl Sized], batch: usize) {
        assert_eq!(params.len(), self.params, "parameter buffer length");
        assert_eq!(input.len(), batch * self.input_dim(), "input batch shape");
    }

    /// The outputs (batch × output_dim) for `input` (batch × input_dim), keeping every layer's
    /// outputs in `ws` for [`Mlp::backward`].
    ///
    /// Panics if the buffer lengths do not match the architecture (use the checked wrappers of
    /// the policy types for user input).
    pub fn forward<'w, T: Real>(
        &self,
        params: &[T],
        input: &[T],
        batch: usize,
        ws: &'w mut Workspace<T>,
    ) -> &'w [T] {
        self.check(params, input, batch);
        ws.prepare(self, batch);
        for layer in 0..self.layers() {
            let (inputs, outputs) = (self.sizes[layer], self.sizes[layer + 1]);
            let (w, b) = self.layer_ranges(layer);
            let (before, rest) = ws.outputs.split_at_mut(layer);
            let prev: &[T] = if layer == 0 {
                input
            } else {
                &before[layer - 1]
            };
            let out = &mut rest[0];
            affine(
                &params[w],
                &params[b],
                prev,
                Strides::row_major(batch, inputs),
                out,
                outputs,
                batch,
            );
            if layer + 1 < self.layers() {
                self.activation.apply(out);
            }
        }
        &ws.outputs[self.layers() - 1]
    }

    /// Adds to `grad` the gradient of `Σ d_output · output` with respect to the parameters,
    /// for the batch of the last [`Mlp::forward`] on `input` (`ws` must hold that pass).
    /// If `d_input` is given it receives the gradient with respect to the input.
    ///
    /// Panics on buffer lengths that do not match the architecture or the last forward pass.
    pub fn backward<T: Real>(
        &self,
        params: &[T],
        input: &[T],
        ws: &mut Workspace<T>,
        d_output: &[T],
        grad: &mut [T],
        d_input: Option<&mut [T]>,
    ) {
        let batch = ws.batch;
        self.check(params, input, batch);
        assert_eq!(grad.len(), self.params, "gradient buffer length");
        assert_eq!(
            d_output.len(),
            batch * self.output_dim(),
            "output gradient shape"
        );
        ws.delta[..d_output.len()].copy_from_slice(d_output);
        let mut d_input = d_input;
        for layer in (0..self.layers()).rev() {
            let (inputs, outputs) = (self.sizes[layer], self.sizes[layer + 1]);
            let (w, b) = self.layer_ranges(layer);
            let prev: &[T] = if layer == 0 {
                input
            } else {
                &ws.outputs[layer - 1]
            };
            let delta = &ws.delta[..batch * outputs];
            // dW += deltaᵀ · prev ; db += Σ_rows delta
            let (gw, gb) = grad[w.start..b.end].split_at_mut(w.len());
            gemm(
                T::one(),
                delta,
                Strides::row_major(batch, outputs).t(),
                prev,
                Strides::row_major(batch, inputs),
                T::one(),
                gw,
                Strides::row_major(outputs, inputs),
            );
            for row in delta.chunks_exact(outputs) {
                for (g, d) in gb.iter_mut().zip(row) {
                    *g += *d;
                }
            }
            if layer == 0 {
                if let Some(dx) = d_input.take() {
                    assert_eq!(dx.len(), batch * inputs, "input gradient shape");
                    gemm(
                        T::one(),
                        delta,
                        Strides::row_major(batch, outputs),
                        &params[w],
                        Strides::row_major(outputs, inputs),
                        T::zero(),
                        dx,
                        Strides::row_major(batch, inputs),
                    );
                }
                break;
            }
            let delta_prev = &mut ws.delta_prev[..batch * inputs];
            gemm(
                T::one(),
                delta,
                Strides::row_major(batch, outputs),
                &params[w],
                Strides::row_major(outputs, inputs),
                T::zero(),
                delta_prev,
                Strides::row_major(batch, inputs),
            );
            for (d, y) in delta_prev.iter_mut().zip(&ws.outputs[layer - 1]) {
                *d *= self.activation.derivative_from_output(*y);
            }
            std::mem::swap(&mut ws.delta, &mut ws.delta_prev);
        }
    }

    /// Forward-mode derivative (R-operator): the directional derivative of the outputs
    /// (batch × output_dim) along the parameter direction `tangent`, at `params` and `input`.
    /// Runs the forward pass too (its outputs stay in `ws`).
    ///
    /// Panics on buffer lengths that do not match the architecture.
    pub fn jvp<'w, T: Real>(
        &self,
        params: &[T],
        input: &[T],
        batch: usize,
        tangent: &[T],
        ws: &'w mut Workspace<T>,
    ) -> &'w [T] {
        assert_eq!(tangent.len(), self.params, "tangent length");
        self.forward(params, input, batch, ws);
        for layer in 0..self.layers() {
            let (inputs, outputs) = (self.sizes[layer], self.sizes[layer + 1]);
            let (w, b) = self.layer_ranges(layer);
            let prev: &[T] = if layer == 0 {
                input
            } else {
                &ws.outputs[layer - 1]
            };
            let cur = &mut ws.tangent[..batch * outputs];
            // ż = h_prev · V_Wᵀ + V_b (+ ḣ_prev · Wᵀ below)
            affine(
                &tangent[w.clone()],
                &tangent[b],
                prev,
                Strides::row_major(batch, inputs),
                cur,
                outputs,
                batch,
            );
            if layer > 0 {
                gemm(
                    T::one(),
                    &ws.tangent_prev[..batch * inputs],
                    Strides::row_major(batch, inputs),
                    &params[w],
                    Strides::row_major(outputs, inputs).t(),
                    T::one(),
                    cur,
                    Strides::row_major(batch, outputs),
                );
            }
            if layer + 1 < self.layers() {
                for (t, y) in cur.iter_mut().zip(&ws.outputs[layer]) {
                    *t *= self.activation.derivative_from_output(*y);
                }
            }
            std::mem::swap(&mut ws.tangent, &mut ws.tangent_prev);
        }
        // After the last swap the final tangent sits in `tangent_prev`.
        &ws.tangent_prev[..batch * self.output_dim()]
    }
}

/// `out (batch × outputs) = prev · weightᵀ + bias`, row-major; small batches by dot products.
fn affine<T: Real>(
    weight: &[T],
    bias: &[T],
    prev: &[T],
    prev_shape: Strides,
    out: &mut [T],
    outputs: usize,
    batch: usize,
) {
    let inputs = prev_shape.cols;
    if batch <= SMALL_BATCH {
        for (row, x) in out.chunks_exact_mut(outputs).zip(prev.chunks_exact(inputs)) {
            for ((o, w), b) in row.iter_mut().zip(weight.chunks_exact(inputs)).zip(bias) {
                *o = *b + T::dot(w, x);
            }
        }
        return;
    }
    for row in out.chunks_exact_mut(outputs) {
        row.copy_from_slice(bias);
    }
    gemm(
        T::one(),
        prev,
        prev_shape,
        weight,
        Strides::row_major(outputs, inputs).t(),
        T::one(),
        out,
        Strides::row_major(batch, outputs),
    );
}
