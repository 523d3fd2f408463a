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
        if let Some(t) = fact.datum_type.concretize()
            && t != f32::datum_type()
        {
            return Err(TeacherError::Shape(format!(
                "{origin}: the input is {}; a teacher takes the observation as tensor(float)",
                onnx_type(t)
            )));
        }
        // The output's declared type, before tract's analysis (which types int64 as TDim).
        let declared = model.output_fact(0).map_err(|e| fail("output", e))?;
        if let Some(t) = declared.datum_type.concretize() {
            check_output_type(t, origin)?;
        }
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
        check_output_type(out_fact.datum_type, origin)?;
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

/// Refuses an output that is not f32.
fn check_output_type(t: DatumType, origin: &str) -> Result<(), TeacherError> {
    if t == f32::datum_type() {
        return Ok(());
    }
    Err(TeacherError::Shape(format!(
        "{origin}: the output is {}; a teacher's scores are tensor(float)",
        onnx_type(t)
    )))
}

/// A tensor type as ONNX names it (`tensor(int64)`), not as tract does (`I64`, or `TDim`
/// for the int64 values of shape computations).
fn onnx_type(t: DatumType) -> String {
    let element = match t {
        DatumType::Bool => "bool",
        DatumType::U8 => "uint8",
        DatumType::U16 => "uint16",
        DatumType::U32 => "uint32",
        DatumType::U64 => "uint64",
        DatumType::I8 => "int8",
        DatumType::I16 => "int16",
        DatumType::I32 => "int32",
        DatumType::I64 | DatumType::TDim => "int64",
        DatumType::F16 => "float16",
        DatumType::F32 => "float",
        DatumType::F64 => "double",
        DatumType::String => "string",
        other => return format!("{other:?}").to_lowercase(),
    };
    format!("tensor({element})")
}

fn describe(dims: &[Option<i64>]) -> String {
    let d: Vec<String> = dims
        .iter()
        .map(|d| d.map_or_else(|| "?".to_string(), |v| v.to_string()))
        .collect();
    format!("({})", d.join(", "))
}
