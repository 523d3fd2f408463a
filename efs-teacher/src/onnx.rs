//! ONNX teachers run with tract: the networks PyTorch exports (Stable-Baselines3, CleanRL)
//! and scikit-learn's, exported by skl2onnx. One input `(batch, n_obs)`, f32; the scores are
//! one float output `(batch, n_actions)`, or for continuous actions the actor's outputs
//! `(batch, action_dim)` (a Stable-Baselines3 TD3 or SAC actor: the action in `[−1, 1]`,
//! which [`crate::card::CommandOutput::UnitScaled`] maps onto the bounds).
//!
//! The graph is analysed for one observation, `(1, n_obs)`: symbolic dimensions in the
//! graph's shape annotations (PyTorch's dynamo exporter names the batch `batch` on every
//! intermediate tensor) are forgotten first (`forget_symbols`).
//!
//! Before tract analyses it, the graph is prepared as protobuf:
//! * the scores output is chosen (`choose_output`): the one named (`--onnx-output`, or the
//!   card's `onnx_output`), or else the only float output (skl2onnx's classifiers add an
//!   int64 `label` output beside their `probabilities`). A ZipMap output (skl2onnx's default
//!   classifier export: a sequence of maps) is read through the float tensor that feeds it;
//! * the graph is cut at that tensor: only the nodes it depends on are kept, so a `label`
//!   branch and the ZipMap are gone;
//! * the ONNX-ML `LinearClassifier` and `LinearRegressor` (skl2onnx's linear models) are
//!   expanded into MatMul and Add, then Sigmoid or Softmax as their `post_transform` says,
//!   which is what onnxruntime computes (`expand_linear`);
//! * an operator tract lacks is named, with the exporter option that avoids it if there is
//!   one (`unsupported`).
//!
//! After the analysis for one observation, an output of shape `(n, 1)` made by a trailing
//! Reshape (skl2onnx's MLPRegressor ends in `Reshape(-1, 1)`) is read through the Reshape's
//! input when that is `(1, n)`; otherwise which values are the scores is ambiguous, and the
//! error says so.

use std::collections::HashSet;
use std::io::Cursor;

use tract_onnx::pb::{
    AttributeProto, GraphProto, ModelProto, NodeProto, TensorProto, TypeProto, ValueInfoProto,
    tensor_shape_proto, type_proto,
};
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid as _;

use crate::TeacherError;

/// The ONNX element type of float tensors (`TensorProto.DataType.FLOAT`).
const FLOAT: i32 = 1;

/// A loaded ONNX network, optimised for batch size 1.
#[derive(Debug)]
pub struct OnnxNet {
    plan: TypedSimplePlan<TypedModel>,
    input: usize,
    output: usize,
    output_name: String,
    origin: String,
}

impl OnnxNet {
    /// Parses an ONNX model; `origin` names it in messages. The graph has one input,
    /// `(batch, n)` f32 (batch may be symbolic), and its scores are the float output named
    /// `output`, or the only float output if `output` is `None`, of shape `(batch, k)` (see
    /// the module documentation for ZipMap outputs, trailing reshapes and the ONNX-ML
    /// linear models).
    pub fn from_bytes(
        bytes: &[u8],
        origin: &str,
        output: Option<&str>,
    ) -> Result<OnnxNet, TeacherError> {
        let framework = tract_onnx::onnx();
        let proto = framework
            .proto_model_for_read(&mut Cursor::new(bytes))
            .map_err(|e| {
                TeacherError::Onnx(format!("{origin}: not a readable ONNX model: {e:#}"))
            })?;
        let graph = proto.graph.as_ref().ok_or_else(|| {
            TeacherError::Onnx(format!(
                "{origin}: not a readable ONNX model: it has no graph"
            ))
        })?;
        let inputs = graph_inputs(graph);
        if inputs.len() != 1 {
            return Err(TeacherError::Shape(format!(
                "{origin}: the graph has {} inputs ({}); a teacher has one input, the observation",
                inputs.len(),
                list(inputs.iter().map(|v| describe_value(v, graph)))
            )));
        }
        let chosen = choose_output(graph, output, origin)?;
        let cut = |tensor: &str| analyse(&framework, &proto, tensor, origin);
        let (typed, input) = cut(&chosen.tensor)?;
        let (typed, output) = match concrete_output_shape(&typed).as_deref() {
            Some(&[1, k]) if k > 0 => (typed, k),
            Some(&[k, 1]) if k > 1 => {
                // A column of scores: readable only as a trailing Reshape of one row.
                let Some(reshape) =
                    producer(graph, &chosen.tensor).filter(|n| n.op_type == "Reshape")
                else {
                    return Err(TeacherError::Shape(format!(
                        "{origin}: for one observation the output `{}` has shape ({k}, 1); a \
                         teacher gives (1, n_actions) (a trailing Reshape to (batch·n, 1) is \
                         read through, and this output is not one)",
                        chosen.name
                    )));
                };
                let data = reshape.input.first().cloned().unwrap_or_default();
                let (before, _) = cut(&data)?;
                match concrete_output_shape(&before).as_deref() {
                    Some(&[1, n]) if n == k => (before, k),
                    other => {
                        return Err(TeacherError::Shape(format!(
                            "{origin}: for one observation the output `{}` has shape ({k}, 1), \
                             a Reshape of a tensor of shape {}: which of its values are the \
                             action scores is ambiguous (a teacher gives (1, n_actions); a \
                             trailing Reshape to (batch·n, 1) is read through only when it \
                             reshapes (1, n): export the scores before the Reshape)",
                            chosen.name,
                            other.map_or_else(|| "unknown".to_owned(), shape_text)
                        )));
                    }
                }
            }
            other => {
                let shape = match other {
                    Some(dims) => shape_text(dims),
                    None => typed
                        .output_fact(0)
                        .map_or_else(|_| "unknown".to_owned(), |f| format!("{:?}", f.shape)),
                };
                return Err(TeacherError::Shape(format!(
                    "{origin}: for one observation the output has shape {shape}; a teacher gives (1, n_actions)"
                )));
            }
        };
        let fail =
            |what: &str, e: TractError| TeacherError::Onnx(format!("{origin}: {what}: {e:#}"));
        let plan = typed
            .into_optimized()
            .and_then(|m| m.into_runnable())
            .map_err(|e| fail("cannot optimise the graph", e))?;
        Ok(OnnxNet {
            plan,
            input,
            output,
            output_name: chosen.name,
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

    /// The name of the graph output the scores are read from (a ZipMap output is read
    /// through the tensor that feeds it, a trailing Reshape through its input).
    pub fn output_name(&self) -> &str {
        &self.output_name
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

/// The graph output the scores come from, and the tensor they are read from.
#[derive(Debug)]
struct Chosen {
    /// The graph output's name.
    name: String,
    /// The tensor: the output itself, or the float tensor a ZipMap output is made from.
    tensor: String,
}

/// The graph's inputs that no initializer gives a value (older exporters list the
/// initializers among the inputs).
fn graph_inputs(graph: &GraphProto) -> Vec<&ValueInfoProto> {
    let initialised: HashSet<&str> = graph.initializer.iter().map(|t| t.name.as_str()).collect();
    graph
        .input
        .iter()
        .filter(|i| !initialised.contains(i.name.as_str()))
        .collect()
}

/// The node that computes `tensor`, if one does.
fn producer<'a>(graph: &'a GraphProto, tensor: &str) -> Option<&'a NodeProto> {
    graph
        .node
        .iter()
        .find(|n| n.output.iter().any(|o| o == tensor))
}

/// The node's attribute `name`.
fn attr<'a>(node: &'a NodeProto, name: &str) -> Option<&'a AttributeProto> {
    node.attribute.iter().find(|a| a.name == name)
}

/// The scores output: `wanted` if given (it must exist and be float), else the only float
/// output of a graph with several, or the only output of a graph with one (refused if it
/// is not float). A ZipMap output counts as float and is read through its input.
fn choose_output(
    graph: &GraphProto,
    wanted: Option<&str>,
    origin: &str,
) -> Result<Chosen, TeacherError> {
    let outputs: Vec<&ValueInfoProto> = graph.output.iter().collect();
    let all = || list(outputs.iter().map(|v| describe_value(v, graph)));
    let zipmap_input = |v: &ValueInfoProto| {
        producer(graph, &v.name)
            .filter(|n| n.op_type == "ZipMap")
            .and_then(|n| n.input.first().cloned())
    };
    let is_float = |v: &ValueInfoProto| {
        zipmap_input(v).is_some() || tensor_elem(v).is_some_and(|t| t == FLOAT)
    };
    let chosen = match wanted {
        Some(name) => *outputs.iter().find(|v| v.name == name).ok_or_else(|| {
            TeacherError::Shape(format!(
                "{origin}: no output is named `{name}` (the outputs: {})",
                all()
            ))
        })?,
        None if outputs.len() == 1 => outputs[0],
        None => {
            let floats: Vec<&ValueInfoProto> =
                outputs.iter().copied().filter(|v| is_float(v)).collect();
            match floats.as_slice() {
                [only] => *only,
                [] => {
                    return Err(TeacherError::Shape(format!(
                        "{origin}: no output is a float tensor (the outputs: {}); a teacher's \
                         scores are tensor(float)",
                        all()
                    )));
                }
                several => {
                    return Err(TeacherError::Shape(format!(
                        "{origin}: the graph has {} float outputs, {} (choose the scores with \
                         --onnx-output NAME, or `onnx_output` in the teacher's card)",
                        several.len(),
                        list(several.iter().map(|v| describe_value(v, graph)))
                    )));
                }
            }
        }
    };
    if let Some(feeds) = zipmap_input(chosen) {
        return Ok(Chosen {
            name: chosen.name.clone(),
            tensor: feeds,
        });
    }
    let which = if outputs.len() == 1 {
        "the output".to_owned()
    } else {
        format!("the output `{}`", chosen.name)
    };
    match tensor_elem(chosen) {
        Some(FLOAT) | Some(0) => {}
        Some(t) => {
            return Err(TeacherError::Shape(format!(
                "{origin}: {which} is tensor({}); a teacher's scores are tensor(float)",
                elem_name(t)
            )));
        }
        None if chosen.r#type.as_ref().is_some_and(|t| t.value.is_none()) => {
            return Err(TeacherError::Shape(format!(
                "{origin}: {which} is not a tensor; a teacher's scores are tensor(float)"
            )));
        }
        None => {}
    }
    Ok(Chosen {
        name: chosen.name.clone(),
        tensor: chosen.name.clone(),
    })
}

/// The element type of a value declared as a tensor.
fn tensor_elem(v: &ValueInfoProto) -> Option<i32> {
    match v.r#type.as_ref()?.value.as_ref()? {
        type_proto::Value::TensorType(t) => Some(t.elem_type),
    }
}

/// `name tensor(float) (?, 2)`, as ONNX names types; a ZipMap's output is
/// `seq(map(int64, tensor(float)))`.
fn describe_value(v: &ValueInfoProto, graph: &GraphProto) -> String {
    let ty = match v.r#type.as_ref().and_then(|t| t.value.as_ref()) {
        Some(type_proto::Value::TensorType(t)) => {
            let shape = t.shape.as_ref().map_or_else(String::new, |s| {
                let dims: Vec<String> = s
                    .dim
                    .iter()
                    .map(|d| match &d.value {
                        Some(tensor_shape_proto::dimension::Value::DimValue(n)) => n.to_string(),
                        Some(tensor_shape_proto::dimension::Value::DimParam(p)) => p.clone(),
                        None => "?".to_owned(),
                    })
                    .collect();
                format!(" ({})", dims.join(", "))
            });
            format!("tensor({}){shape}", elem_name(t.elem_type))
        }
        None => match producer(graph, &v.name) {
            Some(n) if n.op_type == "ZipMap" => {
                let key = if attr(n, "classlabels_strings").is_some() {
                    "string"
                } else {
                    "int64"
                };
                format!("seq(map({key}, tensor(float))) (a ZipMap of its input)")
            }
            _ => "not a tensor".to_owned(),
        },
    };
    format!("{} {ty}", v.name)
}

/// An ONNX element type's name (`TensorProto.DataType`), as in `tensor(int64)`.
fn elem_name(t: i32) -> String {
    match t {
        1 => "float",
        2 => "uint8",
        3 => "int8",
        4 => "uint16",
        5 => "int16",
        6 => "int32",
        7 => "int64",
        8 => "string",
        9 => "bool",
        10 => "float16",
        11 => "double",
        12 => "uint32",
        13 => "uint64",
        14 => "complex64",
        15 => "complex128",
        16 => "bfloat16",
        other => return format!("type {other}"),
    }
    .to_owned()
}

/// `a, b and c`.
fn list(items: impl Iterator<Item = String>) -> String {
    let items: Vec<String> = items.collect();
    match items.as_slice() {
        [] => "none".to_owned(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// `(1, 2, 3)`.
fn shape_text(dims: &[usize]) -> String {
    let d: Vec<String> = dims.iter().map(|d| d.to_string()).collect();
    format!("({})", d.join(", "))
}

/// The typed model's output shape, if concrete.
fn concrete_output_shape(model: &TypedModel) -> Option<Vec<usize>> {
    let fact = model.output_fact(0).ok()?;
    fact.shape.as_concrete().map(<[usize]>::to_vec)
}

/// The graph cut at `tensor` (its only output; the nodes it does not depend on removed),
/// with the ONNX-ML linear models expanded, analysed by tract for one observation: the
/// typed, decluttered model and the observation dimension.
fn analyse(
    framework: &tract_onnx::Onnx,
    proto: &ModelProto,
    tensor: &str,
    origin: &str,
) -> Result<(TypedModel, usize), TeacherError> {
    let fail = |what: &str, e: TractError| TeacherError::Onnx(format!("{origin}: {what}: {e:#}"));
    let mut proto = proto.clone();
    let Some(graph) = proto.graph.as_mut() else {
        return Err(TeacherError::Onnx(format!(
            "{origin}: not a readable ONNX model: it has no graph"
        )));
    };
    cut_at(graph, tensor);
    forget_symbols(graph);
    expand_linear(graph, origin)?;
    unsupported(graph, framework, origin)?;
    let model = framework
        .model_for_proto_model(&proto)
        .map_err(|e| fail("cannot read the graph", e))?;
    let fact = model.input_fact(0).map_err(|e| fail("input", e))?;
    if let Some(t) = fact.datum_type.concretize()
        && t != f32::datum_type()
    {
        return Err(TeacherError::Shape(format!(
            "{origin}: the input is {}; a teacher takes the observation as tensor(float)",
            onnx_type(t)
        )));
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
    Ok((typed, input))
}

/// Makes the symbolic dimensions (`dim_param`, such as PyTorch's dynamo exporter's `batch`)
/// of the graph's intermediate and output shape annotations unknown: the graph is analysed
/// for one observation, `(1, n)`, which a symbol named in the annotations would contradict.
/// The input keeps its annotation (its `n` is read from it); concrete dimensions stay.
fn forget_symbols(graph: &mut GraphProto) {
    for v in graph.value_info.iter_mut().chain(graph.output.iter_mut()) {
        let Some(type_proto::Value::TensorType(t)) =
            v.r#type.as_mut().and_then(|t| t.value.as_mut())
        else {
            continue;
        };
        for d in t.shape.iter_mut().flat_map(|s| s.dim.iter_mut()) {
            if matches!(
                d.value,
                Some(tensor_shape_proto::dimension::Value::DimParam(_))
            ) {
                d.value = None;
            }
        }
    }
}

/// Makes `tensor` the graph's only output and removes every node it does not depend on
/// (the nodes are in topological order, as ONNX requires).
fn cut_at(graph: &mut GraphProto, tensor: &str) {
    let declared = graph.output.iter().find(|o| o.name == tensor).cloned();
    graph.output = vec![declared.unwrap_or_else(|| ValueInfoProto {
        name: tensor.to_owned(),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: FLOAT,
                shape: None,
            })),
            ..TypeProto::default()
        }),
        ..ValueInfoProto::default()
    })];
    let mut needed: HashSet<String> = HashSet::from([tensor.to_owned()]);
    let mut keep = vec![false; graph.node.len()];
    for (i, node) in graph.node.iter().enumerate().rev() {
        if node.output.iter().any(|o| needed.contains(o)) {
            keep[i] = true;
            needed.extend(node.input.iter().filter(|s| !s.is_empty()).cloned());
        }
    }
    let mut k = keep.into_iter();
    graph.node.retain(|_| k.next().unwrap_or(false));
}

/// Replaces every ONNX-ML `LinearClassifier` and `LinearRegressor` by standard operators:
/// `scores = X · Wᵀ + b` (MatMul, Add), then `Sigmoid` for `post_transform` LOGISTIC and
/// `Softmax` over the classes for SOFTMAX, as onnxruntime computes them. The labels output
/// of a LinearClassifier is not computed (the cut graph does not use it).
fn expand_linear(graph: &mut GraphProto, origin: &str) -> Result<(), TeacherError> {
    let consumed: HashSet<String> = graph
        .node
        .iter()
        .flat_map(|n| n.input.iter().cloned())
        .collect();
    let mut nodes = Vec::with_capacity(graph.node.len());
    for node in std::mem::take(&mut graph.node) {
        let classifier = node.op_type == "LinearClassifier";
        if !(classifier || node.op_type == "LinearRegressor") || node.domain != "ai.onnx.ml" {
            nodes.push(node);
            continue;
        }
        let bad = |what: String| {
            TeacherError::Onnx(format!(
                "{origin}: the {} node `{}`: {what}",
                node.op_type, node.name
            ))
        };
        let floats = |name: &str| attr(&node, name).map(|a| a.floats.clone());
        let coefficients = floats("coefficients")
            .filter(|c| !c.is_empty())
            .ok_or_else(|| bad("it has no coefficients".into()))?;
        let (scores, rows) = if classifier {
            if node.output.first().is_some_and(|y| consumed.contains(y)) {
                return Err(bad(
                    "the scores depend on its labels, which are not supported".into(),
                ));
            }
            let rows = floats("intercepts").map_or(0, |i| i.len());
            if rows < 2 {
                return Err(bad(format!(
                    "{rows} score column(s) (a teacher needs one score per class; skl2onnx \
                     writes two columns for a binary classifier)"
                )));
            }
            (node.output.get(1).cloned().unwrap_or_default(), rows)
        } else {
            let targets = attr(&node, "targets").map_or(1, |a| a.i);
            (
                node.output.first().cloned().unwrap_or_default(),
                usize::try_from(targets).unwrap_or(0).max(1),
            )
        };
        if scores.is_empty() {
            nodes.push(node);
            continue;
        }
        let intercepts = floats("intercepts").unwrap_or_else(|| vec![0.0; rows]);
        if coefficients.len() % rows != 0 || intercepts.len() != rows {
            return Err(bad(format!(
                "{} coefficients and {} intercepts do not make {rows} rows",
                coefficients.len(),
                intercepts.len()
            )));
        }
        let features = coefficients.len() / rows;
        let transform = attr(&node, "post_transform")
            .map(|a| String::from_utf8_lossy(&a.s).into_owned())
            .unwrap_or_else(|| "NONE".to_owned());
        let activation = match transform.as_str() {
            "NONE" => None,
            "LOGISTIC" if classifier => Some("Sigmoid"),
            "SOFTMAX" if classifier => Some("Softmax"),
            other => {
                return Err(bad(format!(
                    "post_transform {other} is not supported (NONE{} are)",
                    if classifier {
                        ", LOGISTIC and SOFTMAX"
                    } else {
                        ""
                    }
                )));
            }
        };
        // Wᵀ, (features, rows): coefficients are row-major per class.
        let mut transposed = vec![0.0f32; coefficients.len()];
        for r in 0..rows {
            for f in 0..features {
                transposed[f * rows + r] = coefficients[r * features + f];
            }
        }
        let weights = format!("{scores}/efs_weights");
        let bias = format!("{scores}/efs_bias");
        graph
            .initializer
            .push(float_tensor(&weights, &[features, rows], transposed));
        graph
            .initializer
            .push(float_tensor(&bias, &[rows], intercepts));
        let x = node.input.first().cloned().unwrap_or_default();
        let product = format!("{scores}/efs_product");
        let raw = if activation.is_some() {
            format!("{scores}/efs_raw")
        } else {
            scores.clone()
        };
        nodes.push(simple_node("MatMul", &[&x, &weights], &product, &node.name));
        nodes.push(simple_node("Add", &[&product, &bias], &raw, &node.name));
        if let Some(op) = activation {
            let mut n = simple_node(op, &[&raw], &scores, &node.name);
            if op == "Softmax" {
                n.attribute.push(AttributeProto {
                    name: "axis".into(),
                    r#type: 2, // INT
                    i: 1,
                    ..AttributeProto::default()
                });
            }
            nodes.push(n);
        }
    }
    graph.node = nodes;
    Ok(())
}

/// A float initializer.
fn float_tensor(name: &str, dims: &[usize], data: Vec<f32>) -> TensorProto {
    TensorProto {
        name: name.to_owned(),
        dims: dims.iter().map(|&d| d as i64).collect(),
        data_type: FLOAT,
        float_data: data,
        ..TensorProto::default()
    }
}

/// A node of the default domain with no attributes.
fn simple_node(op: &str, inputs: &[&str], output: &str, from: &str) -> NodeProto {
    NodeProto {
        input: inputs.iter().map(|s| (*s).to_owned()).collect(),
        output: vec![output.to_owned()],
        name: format!("{from}/efs_{}", op.to_lowercase()),
        op_type: op.to_owned(),
        ..NodeProto::default()
    }
}

/// Refuses a graph with operators tract lacks, naming each once with the exporter option
/// that avoids it, if there is one.
fn unsupported(
    graph: &GraphProto,
    framework: &tract_onnx::Onnx,
    origin: &str,
) -> Result<(), TeacherError> {
    let mut missing: Vec<(String, String)> = Vec::new();
    for n in &graph.node {
        let key = (n.op_type.clone(), n.domain.clone());
        if !framework.op_register.0.contains_key(&n.op_type) && !missing.contains(&key) {
            missing.push(key);
        }
    }
    if missing.is_empty() {
        return Ok(());
    }
    let names = list(missing.iter().map(|(op, domain)| {
        if domain.is_empty() || domain == "ai.onnx" {
            op.clone()
        } else {
            format!("{op} ({domain})")
        }
    }));
    let hints: Vec<String> = missing.iter().filter_map(|(op, _)| avoid(op)).collect();
    let (s, verb) = if missing.len() == 1 {
        ("", "is")
    } else {
        ("s", "are")
    };
    Err(TeacherError::Onnx(format!(
        "{origin}: the operator{s} {names} {verb} not supported by the ONNX engine, tract ({})",
        if hints.is_empty() {
            "export the model with standard ONNX operators".to_owned()
        } else {
            hints.join("; ")
        }
    )))
}

/// The exporter option that writes `op` with standard operators, if there is one.
fn avoid(op: &str) -> Option<String> {
    match op {
        "Scaler" | "Normalizer" | "LinearClassifier" | "LinearRegressor" => Some(format!(
            "skl2onnx exports {op} with standard operators given to_onnx(..., \
             black_op={{'{op}'}})"
        )),
        "ZipMap" => Some("skl2onnx leaves ZipMap out given options={'zipmap': False}".to_owned()),
        _ => None,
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
