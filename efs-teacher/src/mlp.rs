//! The teacher's network: a multilayer perceptron with ReLU hidden layers and a linear
//! output layer, held as candle variables.
//!
//! Weights are initialised from a seeded ChaCha stream (never from candle's generator) with
//! PyTorch's default for `nn.Linear`: weight and bias uniform in ±1/√fan_in. Layer `i`
//! stores `l{i}.weight` with shape `(out, in)` and `l{i}.bias` with shape `(out,)`, as f32.

use candle_core::{DType, Device, Layout, Storage, Tensor, Var};
use rand::Rng as _;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::TeacherError;

/// The shape of an MLP: input width, hidden widths, output width (one score per action).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpSpec {
    /// The observation dimension.
    pub input: usize,
    /// Widths of the hidden layers (each followed by ReLU).
    pub hidden: Vec<usize>,
    /// The number of actions.
    pub output: usize,
}

impl MlpSpec {
    /// `(in, out)` of every linear layer, input to output.
    pub fn layer_dims(&self) -> Vec<(usize, usize)> {
        let mut widths = vec![self.input];
        widths.extend(&self.hidden);
        widths.push(self.output);
        widths.windows(2).map(|w| (w[0], w[1])).collect()
    }

    /// The number of parameters.
    pub fn n_params(&self) -> usize {
        self.layer_dims().iter().map(|(i, o)| i * o + o).sum()
    }

    /// Checks that no width is zero.
    pub fn check(&self) -> Result<(), TeacherError> {
        if self.input == 0 || self.output == 0 || self.hidden.contains(&0) {
            return Err(TeacherError::Format(format!(
                "an MLP layer has width 0: input {}, hidden {:?}, output {}",
                self.input, self.hidden, self.output
            )));
        }
        Ok(())
    }
}

/// An MLP whose parameters are candle [`Var`]s (so it can be trained).
#[derive(Debug, Clone)]
pub struct Mlp {
    spec: MlpSpec,
    /// `(weight (out, in), bias (out,))` per layer.
    layers: Vec<(Var, Var)>,
    /// `(in, out)` per layer.
    dims: Vec<(usize, usize)>,
    /// Whether [`crate::dense`] computes every layer (see [`crate::dense::layer_is_plain`]).
    plain: bool,
}

/// Parameter values of an MLP in plain vectors: `(weight row-major (out, in), bias)` per layer.
pub type MlpWeights = Vec<(Vec<f32>, Vec<f32>)>;

impl Mlp {
    /// A freshly initialised network: every weight and bias uniform in ±1/√fan_in, drawn
    /// layer by layer (weights row-major, then biases) from `rng`.
    pub fn init(spec: &MlpSpec, rng: &mut ChaCha8Rng) -> Result<Mlp, TeacherError> {
        spec.check()?;
        let mut weights = Vec::new();
        for (fan_in, out) in spec.layer_dims() {
            let bound = 1.0 / (fan_in as f32).sqrt();
            let mut draw = |n: usize| -> Vec<f32> {
                (0..n)
                    .map(|_| (2.0 * rng.random::<f32>() - 1.0) * bound)
                    .collect()
            };
            let w = draw(fan_in * out);
            let b = draw(out);
            weights.push((w, b));
        }
        Mlp::from_weights(spec, weights)
    }

    /// A network with the given parameter values (checked against `spec`).
    pub fn from_weights(spec: &MlpSpec, weights: MlpWeights) -> Result<Mlp, TeacherError> {
        spec.check()?;
        let dims = spec.layer_dims();
        if weights.len() != dims.len() {
            return Err(TeacherError::Format(format!(
                "{} layers of weights for an architecture with {} layers",
                weights.len(),
                dims.len()
            )));
        }
        let mut layers = Vec::with_capacity(dims.len());
        let plain = dims
            .iter()
            .all(|&(fan_in, out)| crate::dense::layer_is_plain(fan_in, out));
        for (k, ((w, b), &(fan_in, out))) in weights.into_iter().zip(&dims).enumerate() {
            if w.len() != fan_in * out || b.len() != out {
                return Err(TeacherError::Format(format!(
                    "layer {k}: expected a {out}x{fan_in} weight and {out} biases, got {} and {} values",
                    w.len(),
                    b.len()
                )));
            }
            let w = Var::from_vec(w, (out, fan_in), &Device::Cpu)?;
            let b = Var::from_vec(b, out, &Device::Cpu)?;
            layers.push((w, b));
        }
        Ok(Mlp {
            spec: spec.clone(),
            layers,
            dims,
            plain,
        })
    }

    /// Whether [`Mlp::forward_one`] runs the plain forward pass (true unless a layer is wider
    /// than 256 on at most two inputs), rather than candle's tensors.
    pub fn runs_plain(&self) -> bool {
        self.plain
    }

    /// The architecture.
    pub fn spec(&self) -> &MlpSpec {
        &self.spec
    }

    /// All parameters, layer by layer (weight, bias).
    pub fn vars(&self) -> Vec<Var> {
        self.layers
            .iter()
            .flat_map(|(w, b)| [w.clone(), b.clone()])
            .collect()
    }

    /// The network applied to a batch `x` of shape `(batch, input)`, f32; returns
    /// `(batch, output)`.
    pub fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = x.clone();
        let last = self.layers.len() - 1;
        for (k, (w, b)) in self.layers.iter().enumerate() {
            h = h
                .matmul(&w.as_tensor().t()?)?
                .broadcast_add(b.as_tensor())?;
            if k < last {
                h = h.relu()?;
            }
        }
        Ok(h)
    }

    /// Scores of one observation (already normalised), as f32: candle's bits (see
    /// [`Mlp::forward_one_candle`]), computed by a plain loop over the weights, with no tensor
    /// and no thread pool, so it is cheap inside parallel rollouts.
    pub fn forward_one(&self, x: &[f32]) -> Result<Vec<f32>, TeacherError> {
        if x.len() != self.spec.input {
            return Err(TeacherError::Shape(format!(
                "the network takes {} inputs, got {}",
                self.spec.input,
                x.len()
            )));
        }
        if self.plain {
            if let Some(scores) = self.forward_plain(x) {
                return Ok(scores);
            }
        }
        self.forward_one_candle(x)
    }

    /// [`Mlp::forward_one`] of `n` inputs stored row after row in `x` (`n · input` values):
    /// the `n · output` scores row after row, each row's bits those [`Mlp::forward_one`]
    /// gives it. The plain path runs the rows together (each weight loaded once for
    /// several of them); the shapes it does not cover run row by row through candle.
    pub fn forward_rows(&self, x: &[f32]) -> Result<Vec<f32>, TeacherError> {
        let input = self.spec.input;
        if input == 0 || x.len() % input != 0 {
            return Err(TeacherError::Shape(format!(
                "the network takes rows of {input} inputs, got {} values",
                x.len()
            )));
        }
        if self.plain
            && let Some(scores) =
                self.with_plain_layers(|layers| crate::dense::forward_rows(layers, x))
        {
            return Ok(scores);
        }
        let mut out = Vec::with_capacity(x.len() / input * self.spec.output);
        for row in x.chunks_exact(input) {
            out.extend(self.forward_one_candle(row)?);
        }
        Ok(out)
    }

    /// [`Mlp::forward_one`] through candle's tensors (what the plain path reproduces bit for
    /// bit; kept for the layer shapes it does not cover and as the reference of its tests).
    pub fn forward_one_candle(&self, x: &[f32]) -> Result<Vec<f32>, TeacherError> {
        let t = Tensor::from_slice(x, (1, x.len()), &Device::Cpu)?;
        let out = self.forward(&t)?.squeeze(0)?.to_dtype(DType::F32)?;
        Ok(out.to_vec1::<f32>()?)
    }

    /// The plain forward pass ([`crate::dense`]) on the variables' own storage, without
    /// copying it; `None` when a variable is not a contiguous f32 CPU tensor (never the case
    /// for the tensors [`Mlp::from_weights`] makes, but candle does not promise it).
    fn forward_plain(&self, x: &[f32]) -> Option<Vec<f32>> {
        self.with_plain_layers(|layers| crate::dense::forward(layers, x))
    }

    /// `run` on the layers' weights and biases as plain slices (see [`Mlp::forward_plain`]).
    fn with_plain_layers(
        &self,
        run: impl FnOnce(&[(&[f32], &[f32])]) -> Vec<f32>,
    ) -> Option<Vec<f32>> {
        let guards: Vec<_> = self
            .layers
            .iter()
            .map(|(w, b)| {
                (
                    w.as_tensor().storage_and_layout(),
                    b.as_tensor().storage_and_layout(),
                )
            })
            .collect();
        let mut layers = Vec::with_capacity(guards.len());
        for (((ws, wl), (bs, bl)), &(fan_in, out)) in guards.iter().zip(&self.dims) {
            let w = cpu_f32(ws, wl, fan_in * out)?;
            let b = cpu_f32(bs, bl, out)?;
            layers.push((w, b));
        }
        Some(run(&layers))
    }

    /// Copies every parameter value of `other` (same architecture) into this network.
    pub fn copy_from(&self, other: &Mlp) -> Result<(), TeacherError> {
        for ((w, b), (ow, ob)) in self.layers.iter().zip(&other.layers) {
            w.set(&ow.as_tensor().copy()?)?;
            b.set(&ob.as_tensor().copy()?)?;
        }
        Ok(())
    }

    /// The current parameter values.
    pub fn weights(&self) -> Result<MlpWeights, TeacherError> {
        let mut out = Vec::with_capacity(self.layers.len());
        for (w, b) in &self.layers {
            let w = w.as_tensor().flatten_all()?.to_vec1::<f32>()?;
            let b = b.as_tensor().to_vec1::<f32>()?;
            out.push((w, b));
        }
        Ok(out)
    }

    /// The parameters as a safetensors file (`l{i}.weight`, `l{i}.bias`, f32 little-endian).
    /// The bytes depend only on the values, so equal weights give equal files.
    pub fn to_safetensors(&self) -> Result<Vec<u8>, TeacherError> {
        let weights = self.weights()?;
        let dims = self.spec.layer_dims();
        let mut views = Vec::new();
        let bytes: Vec<(String, Vec<usize>, Vec<u8>)> = weights
            .iter()
            .zip(&dims)
            .enumerate()
            .flat_map(|(k, ((w, b), &(fan_in, out)))| {
                [
                    (format!("l{k}.weight"), vec![out, fan_in], le_bytes(w)),
                    (format!("l{k}.bias"), vec![out], le_bytes(b)),
                ]
            })
            .collect();
        for (name, shape, data) in &bytes {
            let view =
                safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), data)
                    .map_err(|e| TeacherError::Format(e.to_string()))?;
            views.push((name.clone(), view));
        }
        safetensors::tensor::serialize(views, None).map_err(|e| TeacherError::Format(e.to_string()))
    }

    /// Reads parameters written by [`Mlp::to_safetensors`] for the architecture `spec`.
    /// Names, dtypes and shapes are checked; `origin` names the file in messages.
    pub fn from_safetensors(
        spec: &MlpSpec,
        bytes: &[u8],
        origin: &str,
    ) -> Result<Mlp, TeacherError> {
        spec.check()?;
        let bad = |m: String| TeacherError::Format(format!("{origin}: {m}"));
        if bytes.is_empty() {
            return Err(bad(
                "the file is empty (expected safetensors weights)".into()
            ));
        }
        let st = safetensors::SafeTensors::deserialize(bytes)
            .map_err(|e| bad(format!("not a safetensors file: {e}")))?;
        let dims = spec.layer_dims();
        let expected: usize = 2 * dims.len();
        if st.len() != expected {
            let mut names = st.names();
            names.sort_unstable();
            return Err(bad(format!(
                "{} tensors ({}), but the card's architecture has {} layers ({expected} tensors)",
                st.len(),
                names.join(", "),
                dims.len()
            )));
        }
        let mut weights = Vec::with_capacity(dims.len());
        for (k, &(fan_in, out)) in dims.iter().enumerate() {
            let get = |name: String, shape: Vec<usize>| -> Result<Vec<f32>, TeacherError> {
                let t = st
                    .tensor(&name)
                    .map_err(|_| bad(format!("no tensor `{name}`")))?;
                if t.dtype() != safetensors::Dtype::F32 {
                    return Err(bad(format!("`{name}` is {:?}, expected F32", t.dtype())));
                }
                if t.shape() != shape.as_slice() {
                    return Err(bad(format!(
                        "`{name}` has shape {:?}, the card's architecture needs {shape:?}",
                        t.shape()
                    )));
                }
                Ok(t.data()
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                    .collect())
            };
            let w = get(format!("l{k}.weight"), vec![out, fan_in])?;
            let b = get(format!("l{k}.bias"), vec![out])?;
            weights.push((w, b));
        }
        Mlp::from_weights(spec, weights)
    }
}

/// The `len` f32 values of a contiguous CPU tensor, borrowed from its storage.
fn cpu_f32<'a>(storage: &'a Storage, layout: &Layout, len: usize) -> Option<&'a [f32]> {
    let Storage::Cpu(cpu) = storage else {
        return None;
    };
    let (start, end) = layout.contiguous_offsets()?;
    let values = cpu.as_slice::<f32>().ok()?.get(start..end)?;
    (values.len() == len).then_some(values)
}

fn le_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}
