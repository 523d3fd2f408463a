//! Policies: a shared expression DAG, one linear head per action, and metadata; the policy
//! file format; validation; and the interpreter.
//!
//! A [`Policy`] is plain data, as read from or written to a file. [`Policy::validate`] checks
//! every invariant and returns a [`ValidPolicy`], the proof object that evaluation, rollouts and
//! every code generator require. After validation nothing is re-checked.
//!
//! The score of action `a` is computed in exactly this order, which generated code repeats:
//! `s = intercept; for (f, c) in features.zip(coefficients) { s = s + c * value(f) }`. What
//! the scores mean is the policy's [`Form`]: for discrete actions ([`Form::Argmax`], the only
//! form of format version 1) the action is [`argmax`] over the scores; for continuous actions
//! ([`Form::Continuous`], format version 2) command `j` is score `j` clipped to its bounds,
//! a NaN score giving the bounds' midpoint ([`Bound::command`]).

use std::collections::HashSet;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::dag::{Dag, DagError, Node, NodeId};
use crate::eval::{Batch, eval_node, eval_node_f32};
use crate::infix::{self, VarNames};
use crate::json;
use crate::ops::{Op, argmax, argmax_f32};

thread_local! {
    /// [`ValidPolicy::scores_rows`]' node values, kept per thread: a lockstep rollout asks
    /// once per step, and allocating there showed in its profile.
    static ROW_VALUES: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
    /// [`ValidPolicy::act_rows`]' scores, kept per thread likewise.
    static ROW_SCORES: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The format version of a discrete-action ([`Form::Argmax`]) policy: such policies are
/// written as version 1, which every reader of version 1 reads as before.
pub const FORMAT_VERSION: u32 = 1;

/// The format version of a continuous-action ([`Form::Continuous`]) policy, the newest this
/// build reads and writes. A version 2 file may also hold an argmax policy.
pub const CONTINUOUS_FORMAT_VERSION: u32 = 2;

/// Deepest expression a policy may hold (keeps printers and generated code sane).
pub const MAX_DEPTH: u32 = 256;

/// Largest tree size of a head's feature (a DAG with heavy sharing can describe
/// exponentially large trees, which could not be printed).
pub const MAX_FEATURE_SIZE: u64 = 1 << 16;

/// A policy as stored in a file. Construct it freely; use it through [`ValidPolicy`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Policy {
    /// [`FORMAT_VERSION`] or [`CONTINUOUS_FORMAT_VERSION`] ([`Form::format_version`] is the
    /// lowest that holds the policy's form).
    pub format_version: u32,
    /// The environment id (`cartpole`, ..., or `none` for imitation-only policies).
    pub env: String,
    /// Observation names, one per input variable.
    pub observations: Vec<String>,
    /// Action names, one per head.
    pub actions: Vec<String>,
    /// The operator set the policy was built from; every operator node must use one of them.
    pub operators: Vec<Op>,
    /// The expression DAG in arena order (children before parents).
    pub nodes: Vec<Node>,
    /// One linear head per action, in action order.
    pub heads: Vec<Head>,
    /// What the heads' scores mean; absent (argmax) in version 1 files.
    #[serde(default, skip_serializing_if = "Form::is_argmax")]
    pub form: Form,
    /// Where the policy came from.
    #[serde(default)]
    pub provenance: Provenance,
}

/// What a policy's scores mean.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Form {
    /// Discrete actions: the action is the argmax of the scores (ties to the lowest index, a
    /// NaN score never wins; [`argmax`]).
    #[default]
    Argmax,
    /// Continuous actions, one command per head: [`Bound::command`] of its score.
    Continuous {
        /// One `[low, high]` per action, in action order.
        bounds: Vec<Bound>,
    },
}

impl Form {
    /// Whether this is [`Form::Argmax`] (which version 1 files leave unsaid).
    pub fn is_argmax(&self) -> bool {
        matches!(self, Form::Argmax)
    }

    /// The bounds of a continuous policy.
    pub fn bounds(&self) -> Option<&[Bound]> {
        match self {
            Form::Argmax => None,
            Form::Continuous { bounds } => Some(bounds),
        }
    }

    /// The lowest format version that holds this form.
    pub fn format_version(&self) -> u32 {
        match self {
            Form::Argmax => FORMAT_VERSION,
            Form::Continuous { .. } => CONTINUOUS_FORMAT_VERSION,
        }
    }
}

/// An actuator's range, `[low, high]` in the file, both finite and `low <= high`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "[f64; 2]", into = "[f64; 2]")]
pub struct Bound {
    /// The lowest command.
    pub low: f64,
    /// The highest command.
    pub high: f64,
}

impl From<[f64; 2]> for Bound {
    fn from([low, high]: [f64; 2]) -> Bound {
        Bound { low, high }
    }
}

impl From<Bound> for [f64; 2] {
    fn from(b: Bound) -> [f64; 2] {
        [b.low, b.high]
    }
}

impl Bound {
    /// The command a NaN score gives: `0.5 * low + 0.5 * high` (which cannot overflow).
    pub fn midpoint(&self) -> f64 {
        0.5 * self.low + 0.5 * self.high
    }

    /// The command for score `s`: `s` clipped to `[low, high]`, and the midpoint for a NaN.
    /// Generated code computes exactly this: `isnan(s) ? mid : (s < low ? low : (s > high ?
    /// high : s))`, so a `-0.0` score inside the bounds stays `-0.0`.
    pub fn command(&self, s: f64) -> f64 {
        if s.is_nan() {
            self.midpoint()
        } else if s < self.low {
            self.low
        } else if s > self.high {
            self.high
        } else {
            s
        }
    }

    /// [`Bound::command`] as an `f32` controller computes it: the bounds and the midpoint
    /// (computed in binary64) each rounded to the nearest `f32` once.
    pub fn command_f32(&self, s: f32) -> f32 {
        let (low, high) = (self.low as f32, self.high as f32);
        if s.is_nan() {
            self.midpoint() as f32
        } else if s < low {
            low
        } else if s > high {
            high
        } else {
            s
        }
    }
}

/// A linear model over DAG nodes: `intercept + Σ coefficients[i] · node(features[i])`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Head {
    /// The constant term.
    pub intercept: f64,
    /// Node indices of the features, in summation order.
    pub features: Vec<u32>,
    /// One coefficient per feature.
    pub coefficients: Vec<f64>,
}

/// How a policy was made. Filled in by the tools that derive policies.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The seed of the run that produced the policy.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The teacher (file name and digest) whose behaviour was imitated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub teacher: Option<String>,
    /// SHA-256 of the behaviour dataset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dataset_digest: Option<String>,
    /// The translation of the dataset's action labels into the policy's actions
    /// (`label:action,...`, as efs-core's `dataset::ActionMap::to_spec` spells it), when the
    /// data numbered its actions differently. The IR does not read it (it is data handling):
    /// `efs_core::dataset::load_policy` checks it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub action_map: Option<String>,
    /// Mean return over the evaluation episodes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reward: Option<f64>,
    /// Number of evaluation episodes behind `reward`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub episodes: Option<u64>,
    /// How the heads were refined on reward after imitation, when they were.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refinement: Option<String>,
    /// Free-form note (how the policy was written, if by hand).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    /// How a `gym:ID` environment was made, so that the tools can make it again.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gym: Option<GymMake>,
    /// Version of the tool that wrote the file.
    #[serde(default)]
    pub tool_version: String,
}

/// How a `gym:ID` environment was made ([`Provenance::gym`]). It is data: the imports are
/// shown, and imported only when the user names them again on the command line.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GymMake {
    /// The keyword arguments of `gymnasium.make`.
    #[serde(default, skip_serializing_if = "serde_json::Map::is_empty")]
    pub kwargs: serde_json::Map<String, serde_json::Value>,
    /// The modules or files imported before `make` (`--import`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub imports: Vec<String>,
    /// The gymnasium version the workers ran.
    pub gymnasium: String,
}

/// Every way a policy can be invalid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// `format_version` is not one this build reads.
    #[error(
        "unsupported format_version {found} (this build reads versions {FORMAT_VERSION} and \
         {CONTINUOUS_FORMAT_VERSION})"
    )]
    UnsupportedVersion {
        /// The version in the file.
        found: u32,
    },
    /// A form the file's format version does not have.
    #[error(
        "a continuous policy (`form`) needs format_version {CONTINUOUS_FORMAT_VERSION}, the \
         file says {found}"
    )]
    FormNeedsVersion {
        /// The version in the file.
        found: u32,
    },
    /// A continuous policy with another number of bounds than actions.
    #[error("the policy has {actions} actions but {bounds} bounds")]
    BoundCount {
        /// Number of actions.
        actions: usize,
        /// Number of bounds.
        bounds: usize,
    },
    /// Bounds that are not finite, or with `low > high`.
    #[error("action {action}: bounds [{low}, {high}] are not finite numbers with low <= high")]
    BadBound {
        /// The action name.
        action: String,
        /// The low bound.
        low: f64,
        /// The high bound.
        high: f64,
    },
    /// The environment id is not a lower-case slug.
    #[error(
        "environment id {0:?} is not a lower-case name of letters, digits, `-` and `_`, nor \
         `gym:` and a Gymnasium id (letters, digits, `_`, `-`, `.` and `/`)"
    )]
    BadEnvId(String),
    /// A name that is not a plain ASCII identifier.
    #[error(
        "{what} name {name:?} is not a plain ASCII identifier ([A-Za-z_][A-Za-z0-9_]*, at most 64 characters)"
    )]
    BadName {
        /// `observation` or `action`.
        what: &'static str,
        /// The name.
        name: String,
    },
    /// An observation name the expression syntax reserves.
    #[error("observation name {name:?} is reserved ({why})")]
    ReservedName {
        /// The name.
        name: String,
        /// Why it is reserved.
        why: String,
    },
    /// The same name twice.
    #[error("duplicate {what} name {name:?}")]
    DuplicateName {
        /// `observation` or `action`.
        what: &'static str,
        /// The name.
        name: String,
    },
    /// No observations or no actions.
    #[error("a policy needs at least one {0}")]
    Empty(&'static str),
    /// The same operator listed twice in the operator set.
    #[error("operator `{0}` is listed twice in the operator set")]
    DuplicateOperator(Op),
    /// A DAG invariant is broken.
    #[error(transparent)]
    Dag(#[from] DagError),
    /// An input node reading a variable the policy does not have.
    #[error(
        "node {node}: input index {index} is out of range (the policy has {n_obs} observations)"
    )]
    InputOutOfRange {
        /// The node.
        node: usize,
        /// The input index.
        index: u32,
        /// The number of observations.
        n_obs: usize,
    },
    /// A constant, intercept, coefficient or reward that is NaN or infinite.
    #[error("{0} is not a finite number")]
    NonFinite(String),
    /// An operator node using an operator outside the declared set.
    #[error("node {node}: operator `{op}` is not in the policy's operator set")]
    OperatorNotInSet {
        /// The node.
        node: usize,
        /// The operator.
        op: Op,
    },
    /// The number of heads differs from the number of actions.
    #[error("the policy has {actions} actions but {heads} heads")]
    HeadCount {
        /// Number of actions.
        actions: usize,
        /// Number of heads.
        heads: usize,
    },
    /// A head whose feature and coefficient lists differ in length.
    #[error("head {head} ({action}): {features} features but {coefficients} coefficients")]
    CoefficientCount {
        /// The head index.
        head: usize,
        /// Its action name.
        action: String,
        /// Number of features.
        features: usize,
        /// Number of coefficients.
        coefficients: usize,
    },
    /// A head naming a node that does not exist.
    #[error(
        "head {head} ({action}): feature node {feature} does not exist (the DAG has {n_nodes} nodes)"
    )]
    FeatureOutOfRange {
        /// The head index.
        head: usize,
        /// Its action name.
        action: String,
        /// The node index.
        feature: u32,
        /// The DAG size.
        n_nodes: usize,
    },
    /// A head listing the same feature twice.
    #[error("head {head} ({action}): feature node {feature} is listed twice")]
    DuplicateFeature {
        /// The head index.
        head: usize,
        /// Its action name.
        action: String,
        /// The node index.
        feature: u32,
    },
    /// An expression too deep or too large to handle.
    #[error("node {node}: expression {what} {value} exceeds the limit of {limit}")]
    TooLarge {
        /// The node.
        node: usize,
        /// `depth` or `size`.
        what: &'static str,
        /// The measured value.
        value: u64,
        /// The limit.
        limit: u64,
    },
}

/// An error reading or writing a policy file: always names the file.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct PolicyFileError {
    /// The file.
    pub path: String,
    /// What is wrong (with line and column for JSON errors).
    pub message: String,
}

impl PolicyFileError {
    /// An error about the file at `path`.
    pub fn new(path: &Path, message: impl Into<String>) -> PolicyFileError {
        PolicyFileError {
            path: path.display().to_string(),
            message: message.into(),
        }
    }
}

/// Describes a JSON error with its position, e.g.
/// `line 3, column 7: malformed JSON: expected value`.
pub fn describe_json_error(err: &serde_json::Error) -> String {
    use serde_json::error::Category;
    let kind = match err.classify() {
        Category::Syntax => "malformed JSON",
        Category::Eof => "unexpected end of file",
        Category::Data => "invalid policy",
        Category::Io => "read error",
    };
    let full = err.to_string();
    // serde_json appends " at line L column C"; we put the position first instead.
    let message = match full.rfind(" at line ") {
        Some(cut) => &full[..cut],
        None => &full[..],
    };
    format!(
        "line {}, column {}: {kind}: {message}",
        err.line(),
        err.column()
    )
}

fn is_identifier(name: &str) -> bool {
    let mut bytes = name.bytes();
    matches!(bytes.next(), Some(b) if b.is_ascii_alphabetic() || b == b'_')
        && bytes.all(|b| b.is_ascii_alphanumeric() || b == b'_')
        && name.len() <= 64
}

/// True for a valid environment id: lower-case letters, digits, `-` and `_`, starting with a
/// letter (at most 64 bytes); or `gym:` and a Gymnasium id of letters, digits, `_`, `-`, `.`
/// and `/` starting with a letter or digit (at most 96 bytes after `gym:`).
pub fn is_env_id(id: &str) -> bool {
    if let Some(gym) = id.strip_prefix("gym:") {
        // A Gymnasium id, without gymnasium's `module:` prefix, which would make `make`
        // import code named by the file.
        return gym.len() <= 96
            && gym
                .bytes()
                .next()
                .is_some_and(|b| b.is_ascii_alphanumeric())
            && gym
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b"_-./".contains(&b));
    }
    id.len() <= 64
        && id.bytes().next().is_some_and(|b| b.is_ascii_lowercase())
        && id
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_')
}

/// Checks a policy's `observation` or `action` names (`what`): not empty, identifiers,
/// distinct, and observation names neither syntax words nor another index's `xK`. A teacher
/// card's names, which a derived policy takes, are checked with it too.
pub fn check_names(what: &'static str, names: &[String]) -> Result<(), PolicyError> {
    if names.is_empty() {
        return Err(PolicyError::Empty(what));
    }
    let mut seen = HashSet::new();
    for (i, name) in names.iter().enumerate() {
        if !is_identifier(name) {
            return Err(PolicyError::BadName {
                what,
                name: name.clone(),
            });
        }
        if what == "observation" {
            if infix::is_reserved_word(name) {
                let why = "it is an operator or literal name in the expression syntax".to_owned();
                return Err(PolicyError::ReservedName {
                    name: name.clone(),
                    why,
                });
            }
            if let Some(k) = infix::indexed_var(name).filter(|&k| k != i) {
                let why = format!("`x{k}` denotes observation {k}, but this is observation {i}");
                return Err(PolicyError::ReservedName {
                    name: name.clone(),
                    why,
                });
            }
        }
        if !seen.insert(name.as_str()) {
            return Err(PolicyError::DuplicateName {
                what,
                name: name.clone(),
            });
        }
    }
    Ok(())
}

fn finite(value: f64, what: impl FnOnce() -> String) -> Result<(), PolicyError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(PolicyError::NonFinite(what()))
    }
}

impl Policy {
    fn check_bounds(&self) -> Result<(), PolicyError> {
        let Some(bounds) = self.form.bounds() else {
            return Ok(());
        };
        if bounds.len() != self.actions.len() {
            return Err(PolicyError::BoundCount {
                actions: self.actions.len(),
                bounds: bounds.len(),
            });
        }
        for (b, action) in bounds.iter().zip(&self.actions) {
            if !(b.low.is_finite() && b.high.is_finite() && b.low <= b.high) {
                return Err(PolicyError::BadBound {
                    action: action.clone(),
                    low: b.low,
                    high: b.high,
                });
            }
        }
        Ok(())
    }

    /// Parses a policy from JSON text (no validation yet).
    pub fn from_json(text: &str) -> Result<Policy, serde_json::Error> {
        serde_json::from_str(text)
    }

    /// Checks every invariant and returns the validated policy.
    pub fn validate(self) -> Result<ValidPolicy, PolicyError> {
        if ![FORMAT_VERSION, CONTINUOUS_FORMAT_VERSION].contains(&self.format_version) {
            return Err(PolicyError::UnsupportedVersion {
                found: self.format_version,
            });
        }
        if self.form.format_version() > self.format_version {
            return Err(PolicyError::FormNeedsVersion {
                found: self.format_version,
            });
        }
        if !is_env_id(&self.env) {
            return Err(PolicyError::BadEnvId(self.env.clone()));
        }
        check_names("observation", &self.observations)?;
        check_names("action", &self.actions)?;
        let mut op_set = [false; Op::ALL.len()];
        for &op in &self.operators {
            if std::mem::replace(&mut op_set[op.index()], true) {
                return Err(PolicyError::DuplicateOperator(op));
            }
        }
        let n_obs = self.observations.len();
        for (i, node) in self.nodes.iter().enumerate() {
            match *node {
                Node::Input(index) if index as usize >= n_obs => {
                    return Err(PolicyError::InputOutOfRange {
                        node: i,
                        index,
                        n_obs,
                    });
                }
                Node::Const(c) => finite(c, || format!("node {i}: constant {c}"))?,
                _ => {}
            }
            if let Some(op) = node.op().filter(|op| !op_set[op.index()]) {
                return Err(PolicyError::OperatorNotInSet { node: i, op });
            }
        }
        let dag = Dag::from_nodes(self.nodes.iter().copied())?;
        for id in dag.ids() {
            let depth = dag.depth(id);
            if depth > MAX_DEPTH {
                let (value, limit) = (u64::from(depth), u64::from(MAX_DEPTH));
                return Err(PolicyError::TooLarge {
                    node: id.index(),
                    what: "depth",
                    value,
                    limit,
                });
            }
        }
        if self.heads.len() != self.actions.len() {
            return Err(PolicyError::HeadCount {
                actions: self.actions.len(),
                heads: self.heads.len(),
            });
        }
        self.check_bounds()?;
        for (h, head) in self.heads.iter().enumerate() {
            let action = || self.actions[h].clone();
            finite(head.intercept, || {
                format!("head {h} ({}): intercept {}", action(), head.intercept)
            })?;
            if head.features.len() != head.coefficients.len() {
                return Err(PolicyError::CoefficientCount {
                    head: h,
                    action: action(),
                    features: head.features.len(),
                    coefficients: head.coefficients.len(),
                });
            }
            let mut seen = HashSet::new();
            for (&feature, &coef) in head.features.iter().zip(&head.coefficients) {
                if feature as usize >= dag.len() {
                    let n_nodes = dag.len();
                    return Err(PolicyError::FeatureOutOfRange {
                        head: h,
                        action: action(),
                        feature,
                        n_nodes,
                    });
                }
                if !seen.insert(feature) {
                    return Err(PolicyError::DuplicateFeature {
                        head: h,
                        action: action(),
                        feature,
                    });
                }
                finite(coef, || {
                    format!(
                        "head {h} ({}): coefficient of node {feature}: {coef}",
                        action()
                    )
                })?;
                let size = dag.size(NodeId::from_index(feature as usize));
                if size > MAX_FEATURE_SIZE {
                    let node = feature as usize;
                    return Err(PolicyError::TooLarge {
                        node,
                        what: "size",
                        value: size,
                        limit: MAX_FEATURE_SIZE,
                    });
                }
            }
        }
        if let Some(r) = self.provenance.reward {
            finite(r, || format!("provenance reward {r}"))?;
        }
        let heads: Vec<Vec<(NodeId, f64)>> = self
            .heads
            .iter()
            .map(|h| {
                let ids = h.features.iter().map(|&f| NodeId::from_index(f as usize));
                ids.zip(h.coefficients.iter().copied()).collect()
            })
            .collect();
        let roots = heads.iter().flatten().map(|&(id, _)| id);
        let live = dag.reachable(roots);
        let program = dag.ids().filter(|id| live[id.index()]).collect();
        Ok(ValidPolicy {
            policy: self,
            dag,
            heads,
            program,
        })
    }
}

/// A policy that passed [`Policy::validate`]: evaluation and code generation take this type.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidPolicy {
    policy: Policy,
    dag: Dag,
    heads: Vec<Vec<(NodeId, f64)>>,
    /// The nodes some head needs, in arena order.
    program: Vec<NodeId>,
}

impl ValidPolicy {
    /// The underlying data.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Gives the data back (to modify it and validate again).
    pub fn into_policy(self) -> Policy {
        self.policy
    }

    /// The expression DAG.
    pub fn dag(&self) -> &Dag {
        &self.dag
    }

    /// Number of observation components.
    pub fn n_obs(&self) -> usize {
        self.policy.observations.len()
    }

    /// Number of actions.
    pub fn n_actions(&self) -> usize {
        self.policy.actions.len()
    }

    /// Each action's head as (feature node, coefficient) pairs in summation order.
    pub fn heads(&self) -> &[Vec<(NodeId, f64)>] {
        &self.heads
    }

    /// Each head's intercept.
    pub fn intercept(&self, action: usize) -> f64 {
        self.policy.heads[action].intercept
    }

    /// The nodes that some head needs, in topological (arena) order; unreachable nodes are
    /// left out.
    pub fn live_nodes(&self) -> &[NodeId] {
        &self.program
    }

    /// The infix formula of a node, with the policy's observation names.
    pub fn formula(&self, id: NodeId) -> String {
        infix::to_infix(&self.dag, id, VarNames::Named(&self.policy.observations))
    }

    /// [`ValidPolicy::formula`] as the factor of a product (`coefficient * feature`),
    /// parenthesised where needed.
    pub fn factor(&self, id: NodeId) -> String {
        infix::to_infix_factor(&self.dag, id, VarNames::Named(&self.policy.observations))
    }

    /// Computes every action's score into `scores`, using `values` as scratch space (one slot
    /// per DAG node; reuse it across calls to avoid allocating).
    ///
    /// # Panics
    /// If `obs` or `scores` has the wrong length.
    #[track_caller]
    pub fn scores_into(&self, obs: &[f64], values: &mut Vec<f64>, scores: &mut [f64]) {
        assert_eq!(obs.len(), self.n_obs(), "observation length");
        assert_eq!(scores.len(), self.n_actions(), "scores length");
        // No need to clear: the program computes every slot it reads before reading it.
        values.resize(self.dag.len(), 0.0);
        for &id in &self.program {
            values[id.index()] = eval_node(self.dag.node(id), obs, values);
        }
        for (a, head) in self.heads.iter().enumerate() {
            let mut s = self.policy.heads[a].intercept;
            for &(id, coef) in head {
                s += coef * values[id.index()];
            }
            scores[a] = s;
        }
    }

    /// [`ValidPolicy::scores_into`] in binary32, as an `f32` controller computes it: every
    /// constant, coefficient and intercept rounded to the nearest `f32` once, every operation
    /// in binary32 (the same score order).
    ///
    /// # Panics
    /// If `obs` or `scores` has the wrong length.
    #[track_caller]
    pub fn scores_into_f32(&self, obs: &[f32], values: &mut Vec<f32>, scores: &mut [f32]) {
        assert_eq!(obs.len(), self.n_obs(), "observation length");
        assert_eq!(scores.len(), self.n_actions(), "scores length");
        values.clear();
        values.resize(self.dag.len(), 0.0);
        for &id in &self.program {
            values[id.index()] = eval_node_f32(self.dag.node(id), obs, values);
        }
        for (a, head) in self.heads.iter().enumerate() {
            let mut s = self.policy.heads[a].intercept as f32;
            for &(id, coef) in head {
                s += coef as f32 * values[id.index()];
            }
            scores[a] = s;
        }
    }

    /// Every action's score in binary32 (see [`ValidPolicy::scores_into_f32`]).
    pub fn scores_f32(&self, obs: &[f32]) -> Vec<f32> {
        let mut scores = vec![0.0; self.n_actions()];
        self.scores_into_f32(obs, &mut Vec::new(), &mut scores);
        scores
    }

    /// The action an `f32` controller chooses for an observation given in binary64: each
    /// component is rounded to the nearest `f32`, then [`ValidPolicy::scores_into_f32`] and
    /// the same argmax rule.
    pub fn act_f32(&self, obs: &[f64]) -> usize {
        let obs: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
        argmax_f32(&self.scores_f32(&obs))
    }

    /// What the scores mean.
    pub fn form(&self) -> &Form {
        &self.policy.form
    }

    /// Whether the policy outputs continuous commands ([`Form::Continuous`]).
    pub fn is_continuous(&self) -> bool {
        !self.policy.form.is_argmax()
    }

    /// A continuous policy's commands for one observation into `commands` (one per action),
    /// `values` being scratch space as for [`ValidPolicy::scores_into`].
    ///
    /// # Panics
    /// If the policy is not continuous, or a length is wrong.
    #[track_caller]
    pub fn commands_into(&self, obs: &[f64], values: &mut Vec<f64>, commands: &mut [f64]) {
        let bounds = self.policy.form.bounds().expect("a continuous policy");
        self.scores_into(obs, values, commands);
        for (c, b) in commands.iter_mut().zip(bounds) {
            *c = b.command(*c);
        }
    }

    /// A continuous policy's commands for one observation ([`Bound::command`] of each score).
    ///
    /// # Panics
    /// If the policy is not continuous, or `obs` has the wrong length.
    #[track_caller]
    pub fn commands(&self, obs: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.n_actions()];
        self.commands_into(obs, &mut Vec::new(), &mut out);
        out
    }

    /// The commands an `f32` controller outputs for an observation given in binary64: the
    /// observation rounded to `f32`, [`ValidPolicy::scores_into_f32`], then
    /// [`Bound::command_f32`].
    ///
    /// # Panics
    /// If the policy is not continuous, or `obs` has the wrong length.
    #[track_caller]
    pub fn commands_f32(&self, obs: &[f64]) -> Vec<f32> {
        let bounds = self.policy.form.bounds().expect("a continuous policy");
        let obs: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
        let mut out = self.scores_f32(&obs);
        for (c, b) in out.iter_mut().zip(bounds) {
            *c = b.command_f32(*c);
        }
        out
    }

    /// [`ValidPolicy::commands_into`] for observations stored row after row in `obs`, the
    /// commands row after row in `commands` (a lockstep rollout's step).
    ///
    /// # Panics
    /// If the policy is not continuous, or the rows do not match.
    #[track_caller]
    pub fn command_rows(&self, obs: &[f64], commands: &mut [f64]) {
        let (d, k) = (self.n_obs().max(1), self.n_actions().max(1));
        assert_eq!(obs.len() / d, commands.len() / k, "observation rows");
        let bounds = self.policy.form.bounds().expect("a continuous policy");
        self.scores_rows(obs, commands);
        for row in commands.chunks_exact_mut(k) {
            for (c, b) in row.iter_mut().zip(bounds) {
                *c = b.command(*c);
            }
        }
    }

    /// The binary32 controller's commands ([`ValidPolicy::commands_f32`], widened exactly to
    /// f64) for observations stored row after row in `obs`: what an `f32` controller drives
    /// a lockstep rollout with.
    ///
    /// # Panics
    /// If the policy is not continuous, or the rows do not match.
    #[track_caller]
    pub fn command_rows_f32(&self, obs: &[f64], commands: &mut [f64]) {
        let (d, k) = (self.n_obs().max(1), self.n_actions().max(1));
        assert_eq!(obs.len() / d, commands.len() / k, "observation rows");
        for (o, c) in obs.chunks_exact(d).zip(commands.chunks_exact_mut(k)) {
            for (c, x) in c.iter_mut().zip(self.commands_f32(o)) {
                *c = f64::from(x);
            }
        }
    }

    /// Every action's score for one observation.
    pub fn scores(&self, obs: &[f64]) -> Vec<f64> {
        let mut scores = vec![0.0; self.n_actions()];
        self.scores_into(obs, &mut Vec::new(), &mut scores);
        scores
    }

    /// The chosen action for one observation (argmax of the scores, ties to the lowest index).
    pub fn act(&self, obs: &[f64]) -> usize {
        argmax(&self.scores(obs))
    }

    /// [`ValidPolicy::act`] for `actions.len()` observations stored row after row in `obs`,
    /// with one scratch buffer for them all (a lockstep rollout's step).
    ///
    /// # Panics
    /// If `obs` does not hold `actions.len()` observations.
    #[track_caller]
    pub fn act_rows(&self, obs: &[f64], actions: &mut [usize]) {
        assert_eq!(obs.len(), actions.len() * self.n_obs(), "observation rows");
        let k = self.n_actions();
        ROW_SCORES.with(|cell| {
            let mut scores = cell.borrow_mut();
            scores.resize(actions.len() * k, 0.0);
            self.scores_rows(obs, &mut scores);
            for (a, s) in actions.iter_mut().zip(scores.chunks_exact(k.max(1))) {
                *a = argmax(s);
            }
        });
    }

    /// Every action's score for observations stored row after row in `obs`, into `scores`
    /// (row after row, one score per action): node by node over the rows, so an operator is
    /// dispatched once per node instead of once per node and row. Every row gets the bits
    /// [`ValidPolicy::scores_into`] gives it (the same operations in the same order), but for
    /// a NaN's sign and payload, which Rust leaves unspecified and which neither
    /// [`argmax`] nor [`Bound::command`] reads.
    ///
    /// # Panics
    /// If `scores` does not hold one score per action for each row of `obs`.
    #[track_caller]
    pub fn scores_rows(&self, obs: &[f64], scores: &mut [f64]) {
        let (d, k) = (self.n_obs(), self.n_actions().max(1));
        let m = scores.len() / k;
        assert!(
            scores.len() == m * k && obs.len() == m * d,
            "observation rows and scores differ"
        );
        ROW_VALUES.with(|cell| {
            let mut values = cell.borrow_mut();
            // Node-major: node i's values over the rows are values[i*m..(i+1)*m].
            if values.len() < self.dag.len() * m {
                values.resize(self.dag.len() * m, 0.0);
            }
            for &id in &self.program {
                // Children come before their parents in the arena.
                let (done, rest) = values.split_at_mut(id.index() * m);
                let out = &mut rest[..m];
                let col = |c: NodeId| &done[c.index() * m..][..m];
                match *self.dag.node(id) {
                    Node::Input(j) => {
                        for (r, o) in out.iter_mut().enumerate() {
                            *o = obs[r * d + j as usize];
                        }
                    }
                    Node::Const(c) => out.fill(c),
                    Node::Unary(op, a) => op.apply1_slice(col(a), out),
                    Node::Binary(op, a, b) => op.apply2_slice(col(a), col(b), out),
                }
            }
            for (r, row) in scores.chunks_exact_mut(k).enumerate() {
                for ((s, head), h) in row.iter_mut().zip(&self.heads).zip(&self.policy.heads) {
                    let mut acc = h.intercept;
                    for &(id, coef) in head {
                        acc += coef * values[id.index() * m + r];
                    }
                    *s = acc;
                }
            }
        });
    }

    /// Scores over a dataset given column-wise (`inputs[k]` = observation `k` of every row):
    /// one vector of row scores per action, computed with batch evaluation.
    ///
    /// # Panics
    /// If the number or lengths of the input columns are wrong.
    #[track_caller]
    pub fn scores_batch(&self, inputs: &[&[f64]]) -> Vec<Vec<f64>> {
        assert_eq!(inputs.len(), self.n_obs(), "number of input columns");
        let n_rows = inputs.first().map_or(0, |c| c.len());
        let mut want = vec![false; self.dag.len()];
        for id in &self.program {
            want[id.index()] = true;
        }
        let mut batch = Batch::new(n_rows);
        batch
            .extend(&self.dag, inputs, Some(&want))
            .expect("nothing is released");
        self.heads
            .iter()
            .enumerate()
            .map(|(a, head)| {
                let mut s = vec![self.policy.heads[a].intercept; n_rows];
                for &(id, coef) in head {
                    let col = batch.column(id).expect("live node was computed");
                    for (s, &x) in s.iter_mut().zip(col) {
                        *s += coef * x;
                    }
                }
                s
            })
            .collect()
    }

    /// The canonical file contents: pretty, deterministic JSON.
    pub fn to_json(&self) -> String {
        let value = serde_json::to_value(&self.policy).expect("a policy always serialises");
        json::to_pretty_string(&value)
    }

    /// SHA-256 of [`ValidPolicy::to_json`], as lower-case hex.
    pub fn digest(&self) -> String {
        use sha2::{Digest, Sha256};
        let hash = Sha256::digest(self.to_json().as_bytes());
        hash.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Writes the policy file atomically.
    pub fn save(&self, path: &Path) -> Result<(), PolicyFileError> {
        json::write_atomic(path, self.to_json().as_bytes())
            .map_err(|e| PolicyFileError::new(path, format!("cannot write: {e}")))
    }
}

/// Parses and validates policy JSON; errors name `origin` (a file name, or `<stdin>`).
pub fn parse_policy(text: &str, origin: &Path) -> Result<ValidPolicy, PolicyFileError> {
    let policy = Policy::from_json(text)
        .map_err(|e| PolicyFileError::new(origin, describe_json_error(&e)))?;
    policy
        .validate()
        .map_err(|e| PolicyFileError::new(origin, format!("invalid policy: {e}")))
}

/// Reads, parses and validates a policy file.
pub fn load_policy(path: &Path) -> Result<ValidPolicy, PolicyFileError> {
    let bytes =
        std::fs::read(path).map_err(|e| PolicyFileError::new(path, format!("cannot read: {e}")))?;
    let text = std::str::from_utf8(&bytes).map_err(|e| {
        PolicyFileError::new(path, format!("not UTF-8 text (byte {})", e.valid_up_to()))
    })?;
    parse_policy(text, path)
}

// --- serde for operators and nodes -------------------------------------------------------

impl Serialize for Op {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for Op {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Op, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// The file form of a node: exactly one of `input`, `const`, or `op` with `args`.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNode {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    input: Option<u32>,
    #[serde(rename = "const", default, skip_serializing_if = "Option::is_none")]
    constant: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    op: Option<Op>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    args: Option<Vec<u32>>,
}

impl Serialize for Node {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut raw = RawNode {
            input: None,
            constant: None,
            op: None,
            args: None,
        };
        match *self {
            Node::Input(k) => raw.input = Some(k),
            Node::Const(c) => raw.constant = Some(c),
            Node::Unary(op, a) => (raw.op, raw.args) = (Some(op), Some(vec![a.index() as u32])),
            Node::Binary(op, a, b) => {
                (raw.op, raw.args) = (Some(op), Some(vec![a.index() as u32, b.index() as u32]));
            }
        }
        raw.serialize(s)
    }
}

impl<'de> Deserialize<'de> for Node {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Node, D::Error> {
        use serde::de::Error;
        let raw = RawNode::deserialize(d)?;
        let id = |k: u32| NodeId::from_index(k as usize);
        match raw {
            RawNode {
                input: Some(k),
                constant: None,
                op: None,
                args: None,
            } => Ok(Node::Input(k)),
            RawNode {
                input: None,
                constant: Some(c),
                op: None,
                args: None,
            } => Ok(Node::Const(c)),
            RawNode {
                input: None,
                constant: None,
                op: Some(op),
                args: Some(args),
            } => match (op.arity(), &args[..]) {
                (1, &[a]) => Ok(Node::Unary(op, id(a))),
                (2, &[a, b]) => Ok(Node::Binary(op, id(a), id(b))),
                (arity, _) => Err(D::Error::custom(format!(
                    "operator `{op}` takes {arity} argument(s), got {}",
                    args.len()
                ))),
            },
            RawNode {
                op: Some(op),
                args: None,
                ..
            } => Err(D::Error::custom(format!(
                "operator node `{op}` has no `args`"
            ))),
            _ => Err(D::Error::custom(
                "a node must be exactly one of {\"input\": k}, {\"const\": x} or {\"op\": name, \"args\": [...]}",
            )),
        }
    }
}

/// Builds a policy from infix formulas: handy for tests, examples and hand-written
/// controllers.
///
/// ```
/// use efs_ir::policy::PolicyBuilder;
/// let mut b = PolicyBuilder::new("cartpole", &["x", "x_dot", "theta", "theta_dot"], &["push_left", "push_right"]);
/// b.head(0.0, &[]).unwrap();
/// b.head(0.0, &[(3.0, "theta"), (1.0, "theta_dot")]).unwrap();
/// let policy = b.build().unwrap();
/// assert_eq!(policy.act(&[0.0, 0.0, 0.01, 0.0]), 1);
/// ```
#[derive(Debug, Clone)]
pub struct PolicyBuilder {
    env: String,
    observations: Vec<String>,
    actions: Vec<String>,
    dag: Dag,
    heads: Vec<Head>,
    form: Form,
    provenance: Provenance,
}

impl PolicyBuilder {
    /// Starts a policy for `env` with the given observation and action names.
    pub fn new(env: &str, observations: &[&str], actions: &[&str]) -> PolicyBuilder {
        PolicyBuilder {
            env: env.to_owned(),
            observations: observations.iter().map(|s| (*s).to_owned()).collect(),
            actions: actions.iter().map(|s| (*s).to_owned()).collect(),
            dag: Dag::new(),
            heads: Vec::new(),
            form: Form::Argmax,
            provenance: Provenance {
                tool_version: env!("CARGO_PKG_VERSION").to_owned(),
                ..Provenance::default()
            },
        }
    }

    /// Adds the next action's head: `intercept + Σ coef · formula`.
    pub fn head(
        &mut self,
        intercept: f64,
        terms: &[(f64, &str)],
    ) -> Result<&mut Self, infix::ParseError> {
        let mut head = Head {
            intercept,
            features: Vec::new(),
            coefficients: Vec::new(),
        };
        for &(coef, formula) in terms {
            let id = infix::parse_into(&mut self.dag, formula, &self.observations)?;
            head.features.push(id.index() as u32);
            head.coefficients.push(coef);
        }
        self.heads.push(head);
        Ok(self)
    }

    /// Sets the form (argmax unless set).
    pub fn form(&mut self, form: Form) -> &mut Self {
        self.form = form;
        self
    }

    /// Sets the provenance block.
    pub fn provenance(&mut self, provenance: Provenance) -> &mut Self {
        self.provenance = provenance;
        self
    }

    /// Validates the policy; its operator set is the operators it uses, in canonical order.
    pub fn build(self) -> Result<ValidPolicy, PolicyError> {
        let used: HashSet<Op> = self.dag.nodes().iter().filter_map(Node::op).collect();
        let operators = Op::ALL.into_iter().filter(|op| used.contains(op)).collect();
        Policy {
            format_version: self.form.format_version(),
            env: self.env,
            observations: self.observations,
            actions: self.actions,
            operators,
            nodes: self.dag.nodes().to_vec(),
            heads: self.heads,
            form: self.form,
            provenance: self.provenance,
        }
        .validate()
    }
}

#[cfg(test)]
mod tests {
    use super::is_env_id;

    #[test]
    fn environment_ids_are_slugs_or_gymnasium_ids_without_a_module() {
        for ok in [
            "cartpole",
            "industrial-benchmark",
            "gym:CartPole-v1",
            "gym:EfsTest/Point-v0",
            "gym:ALE/Pong-v5",
            "gym:my_env.v2-v0",
        ] {
            assert!(is_env_id(ok), "{ok}");
        }
        for bad in [
            "",
            "CartPole",
            "gym:",
            "gym:mymodule:Env-v0",
            "gym:-x",
            "gym:a b",
            "gym:a*/b",
            "1cartpole",
        ] {
            assert!(!is_env_id(bad), "{bad}");
        }
        assert!(is_env_id(&format!("gym:{}", "a".repeat(96))));
        assert!(!is_env_id(&format!("gym:{}", "a".repeat(97))));
    }
}
