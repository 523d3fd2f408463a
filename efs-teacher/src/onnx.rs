//! ONNX teachers run with tract: an MLP as exported by PyTorch (Stable-Baselines3,
//! CleanRL), one input `(batch, n_obs)` and one output `(batch, n_actions)`, f32.

use std::io::Cursor;

use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid as _;

use crate::TeacherError;

/// A loaded ONNX network, optimised for batch size 1.
#[derive(Debug)]
pub struct OnnxNet {
    plan: TypedSimplePlan<TypedModel>,
    input: usize,
    output: usize,
    origin: String,
}

impl OnnxNet {
    /// Parses an ONNX model; `origin` names it in messages. The input must be
    /// `(batch, n)` (batch may be symbolic) and the output `(batch, k)`.
    pub fn from_bytes(bytes: &[u8], origin: &str) -> Result<OnnxNet, TeacherError> {
        let fail =
            |what: &str, e: TractError| TeacherError::Onnx(format!("{origin}: {what}: {e:#}"));
        let model = tract_onnx::onnx()
            .model_for_read(&mut Cursor::new(bytes))
            .map_err(|e| fail("not a readable ONNX model", e))?;
        if model.inputs.len() != 1 || model.outputs.len() != 1 {
            return Err(TeacherError::Shape(format!(
                "{origin}: the graph has {} inputs and {} outputs; a teacher has one input (the observation) and one output (the scores)",
                model.inputs.len(),
                model.outputs.len()
            )));
        }
        let fact = model.input_fact(0).map_err(|e| fail("input", e))?;
        let dims: Vec<Option<i64>> = fact
            .shape
            .dims()
            .map(|d| d.concretize().and_then(|t| t.to_i64().ok()))
            .collect();
        let input = match (fact.shape.rank().concretize(), dims.as_slice()) {
            (Some(2), [_, Some(n)]) if *n > 0 => *n as usize,
            _ => {
                return Err(TeacherError::Shape(format!(
                    "{origin}: the input has shape {}; a teacher takes (batch, n_observations) with n_observations fixed",
                    describe(&dims)
                )));
            }
        };
        let typed = model
            .with_input_fact(0, f32::fact([1, input]).into())
            .and_then(|m| m.into_typed())
            .and_then(|m| m.into_decluttered())
            .map_err(|e| fail("cannot analyse the graph", e))?;
        let out_fact = typed.output_fact(0).map_err(|e| fail("output", e))?;
        if out_fact.datum_type != f32::datum_type() {
            return Err(TeacherError::Shape(format!(
                "{origin}: the output is {:?}; a teacher's scores are f32",
                out_fact.datum_type
            )));
        }
        let output = match out_fact.shape.as_concrete() {
            Some(&[1, k]) if k > 0 => k,
            other => {
                return Err(TeacherError::Shape(format!(
                    "{origin}: for one observation the output has shape {}; a teacher gives (1, n_actions)",
                    other.map_or_else(|| format!("{:?}", out_fact.shape), |s| format!("{s:?}"))
                )));
            }
        };
        let plan = typed
            .into_optimized()
            .and_then(|m| m.into_runnable())
            .map_err(|e| fail("cannot optimise the graph", e))?;
        Ok(OnnxNet {
            plan,
            input,
            output,
            origin: origin.into(),
        })
    }

    /// The observation dimension.
    pub fn input(&self) -> usize {
        self.input
    }

    /// The number of scores.
    pub fn output(&self) -> usize {
        self.output
    }

    /// The scores of one (already normalised) observation.
    pub fn forward_one(&self, x: &[f32]) -> Result<Vec<f32>, TeacherError> {
        let fail = |e: TractError| TeacherError::Onnx(format!("{}: {e:#}", self.origin));
        let t = Tensor::from_shape(&[1, self.input], x).map_err(fail)?;
        let out = self.plan.run(tvec!(t.into())).map_err(fail)?;
        let view = out[0].as_slice::<f32>().map_err(fail)?;
        Ok(view.to_vec())
    }
}

fn describe(dims: &[Option<i64>]) -> String {
    let d: Vec<String> = dims
        .iter()
        .map(|d| d.map_or_else(|| "?".to_string(), |v| v.to_string()))
        .collect();
    format!("({})", d.join(", "))
}
