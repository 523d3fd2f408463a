//! Lowering: a validated policy becomes a straight-line [`Program`] that every backend prints.
//!
//! The program reads the observations it needs, computes each live operator node once, in
//! topological (arena) order, into a numbered temporary, and sums each action's score as
//! `intercept + c0 * v0 + c1 * v1 + ...`, left to right, exactly as the interpreter does.
//! Unreachable nodes are dropped *before* temporaries are numbered, so adding or removing a
//! node only renumbers the temporaries after it. Constants are not given temporaries: they
//! are printed in place as shortest round-trip literals.
//!
//! **Constant subexpressions are evaluated here**, with the interpreter's own operator
//! functions, and emitted as their value. Left in the code, `log10(6.5)` would be folded by
//! the C compiler, and GCC folds libm calls with MPFR, correctly rounded, which differs in the
//! last bit from the glibc `log10` the interpreter calls at run time (the differential test
//! found this). After folding, every transcendental call in generated code has an argument
//! that depends on the observation, so no compiler can evaluate it early. A folded value may
//! be infinite or NaN (`cube(1e300)`); backends spell those with their language's constants.
//!
//! Lowering knows nothing about any target language: it decides *what* is computed and in
//! which order; the backends decide only how it is spelled.

use efs_ir::dag::{Node, NodeId};
use efs_ir::ops::{Op, Precision};
use efs_ir::policy::ValidPolicy;

/// An operand: an observation component, a constant, or an earlier temporary.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    /// Observation component `k` (`obs[k]`), read once into a local.
    Input(usize),
    /// A constant, printed in place: a policy constant (finite) or a folded constant
    /// subexpression (possibly infinite or NaN).
    Const(f64),
    /// Temporary `i` of [`Program::temps`] (always an earlier one).
    Temp(usize),
}

/// One computation of the straight-line program.
#[derive(Debug, Clone, PartialEq)]
pub enum Inst {
    /// `op(arg)`.
    Unary(Op, Value),
    /// `op(lhs, rhs)`.
    Binary(Op, Value, Value),
    /// A feature whose expression has no input: its value, computed at generation time
    /// (kept as a temporary so that its formula still stands beside it).
    Folded(f64),
}

impl Inst {
    /// The operator, if the instruction applies one.
    pub fn op(&self) -> Option<Op> {
        match *self {
            Inst::Unary(op, _) | Inst::Binary(op, _, _) => Some(op),
            Inst::Folded(_) => None,
        }
    }
}

/// A temporary: one live operator node of the DAG.
#[derive(Debug, Clone, PartialEq)]
pub struct Temp {
    /// What it computes.
    pub inst: Inst,
    /// The DAG node it comes from.
    pub node: NodeId,
    /// The infix formula (with observation names) if some head uses this node as a feature:
    /// backends print it as a comment beside the line.
    pub feature: Option<String>,
}

/// One term `coef * value` of a score.
#[derive(Debug, Clone, PartialEq)]
pub struct Term {
    /// The coefficient (finite).
    pub coef: f64,
    /// The feature's value.
    pub value: Value,
}

/// One action's score: `intercept + Σ coef · value`, summed left to right.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    /// The action's name.
    pub action: String,
    /// The constant term (finite).
    pub intercept: f64,
    /// The terms in summation order.
    pub terms: Vec<Term>,
}

/// How a continuous policy turns score `j` into command `j`: `mid` for a NaN score, else the
/// score clipped to `[low, high]` ([`efs_ir::policy::Bound::command`]). In binary32 the three
/// are already rounded to `f32`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Clip {
    /// The lowest command.
    pub low: f64,
    /// The highest command.
    pub high: f64,
    /// The command a NaN score gives: the midpoint `0.5 * low + 0.5 * high`, computed in
    /// binary64 from the policy's bounds (then rounded, in binary32).
    pub mid: f64,
}

/// A policy lowered to a straight-line program.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    /// Number of observation components (the API's `N_OBS`).
    pub n_obs: usize,
    /// The observation components the program reads, ascending.
    pub inputs: Vec<usize>,
    /// The temporaries in evaluation order; each refers only to earlier ones.
    pub temps: Vec<Temp>,
    /// One score per action, in action order.
    pub scores: Vec<Score>,
    /// For a continuous policy, one clip per action: the controller outputs commands, not
    /// the argmax of the scores.
    pub clips: Option<Vec<Clip>>,
    /// Which operators occur, indexed by [`Op::index`]: backends emit only the helpers used.
    pub uses: [bool; Op::ALL.len()],
    /// The arithmetic of the program. In binary32 every constant, coefficient, intercept and
    /// folded value is already rounded to `f32` (held exactly in an `f64`).
    pub precision: Precision,
}

/// Rounds `x` to the precision (to the nearest `f32` for binary32), kept as an `f64`.
fn round_to(x: f64, precision: Precision) -> f64 {
    match precision {
        Precision::F64 => x,
        Precision::F32 => f64::from(x as f32),
    }
}

fn apply1(op: Op, x: f64, precision: Precision) -> f64 {
    match precision {
        Precision::F64 => op.apply1(x),
        Precision::F32 => f64::from(op.apply1_f32(x as f32)),
    }
}

fn apply2(op: Op, x: f64, y: f64, precision: Precision) -> f64 {
    match precision {
        Precision::F64 => op.apply2(x, y),
        Precision::F32 => f64::from(op.apply2_f32(x as f32, y as f32)),
    }
}

impl Program {
    /// Lowers a validated policy in binary64.
    pub fn lower(policy: &ValidPolicy) -> Program {
        Program::lower_with(policy, Precision::F64)
    }

    /// Lowers a validated policy in the given precision: in binary32, constants and
    /// coefficients are rounded to `f32` and constant subexpressions are folded in binary32,
    /// exactly as [`ValidPolicy::scores_into_f32`] computes them.
    pub fn lower_with(policy: &ValidPolicy, precision: Precision) -> Program {
        let dag = policy.dag();
        let n_nodes = dag.len();
        // Which nodes are features, to attach their formula.
        let mut is_feature = vec![false; n_nodes];
        for &(id, _) in policy.heads().iter().flatten() {
            is_feature[id.index()] = true;
        }
        let mut value_of: Vec<Option<Value>> = vec![None; n_nodes];
        // The value of each node that does not depend on the observation.
        let mut constant: Vec<Option<f64>> = vec![None; n_nodes];
        let mut inputs = Vec::new();
        let mut temps = Vec::new();
        let mut uses = [false; Op::ALL.len()];
        // `live_nodes` is in arena order, which is topological: children are seen first.
        for &id in policy.live_nodes() {
            let get = |c: NodeId| value_of[c.index()].expect("children are lowered before parents");
            let feature = || is_feature[id.index()].then(|| policy.formula(id));
            let node = *dag.node(id);
            let folded = match node {
                Node::Unary(op, a) => constant[a.index()].map(|x| apply1(op, x, precision)),
                Node::Binary(op, a, b) => match (constant[a.index()], constant[b.index()]) {
                    (Some(x), Some(y)) => Some(apply2(op, x, y, precision)),
                    _ => None,
                },
                Node::Input(_) | Node::Const(_) => None,
            };
            let value = match (node, folded) {
                (Node::Input(k), _) => {
                    inputs.push(k as usize);
                    Value::Input(k as usize)
                }
                (Node::Const(c), _) => {
                    let c = round_to(c, precision);
                    constant[id.index()] = Some(c);
                    Value::Const(c)
                }
                (_, Some(v)) => {
                    constant[id.index()] = Some(v);
                    match feature() {
                        Some(formula) => {
                            temps.push(Temp {
                                inst: Inst::Folded(v),
                                node: id,
                                feature: Some(formula),
                            });
                            Value::Temp(temps.len() - 1)
                        }
                        None => Value::Const(v),
                    }
                }
                (Node::Unary(op, a), None) => {
                    uses[op.index()] = true;
                    let inst = Inst::Unary(op, get(a));
                    temps.push(Temp {
                        inst,
                        node: id,
                        feature: feature(),
                    });
                    Value::Temp(temps.len() - 1)
                }
                (Node::Binary(op, a, b), None) => {
                    uses[op.index()] = true;
                    let inst = Inst::Binary(op, get(a), get(b));
                    temps.push(Temp {
                        inst,
                        node: id,
                        feature: feature(),
                    });
                    Value::Temp(temps.len() - 1)
                }
            };
            value_of[id.index()] = Some(value);
        }
        inputs.sort_unstable();
        inputs.dedup();
        let actions = &policy.policy().actions;
        let scores = policy
            .heads()
            .iter()
            .enumerate()
            .map(|(a, head)| Score {
                action: actions[a].clone(),
                intercept: round_to(policy.intercept(a), precision),
                terms: head
                    .iter()
                    .map(|&(id, coef)| Term {
                        coef: round_to(coef, precision),
                        value: value_of[id.index()].expect("features are live"),
                    })
                    .collect(),
            })
            .collect();
        let clips = policy.form().bounds().map(|bounds| {
            bounds
                .iter()
                .map(|b| Clip {
                    low: round_to(b.low, precision),
                    high: round_to(b.high, precision),
                    mid: round_to(b.midpoint(), precision),
                })
                .collect()
        });
        Program {
            n_obs: policy.n_obs(),
            inputs,
            temps,
            scores,
            clips,
            uses,
            precision,
        }
    }

    /// True if the program applies `op` somewhere.
    pub fn uses(&self, op: Op) -> bool {
        self.uses[op.index()]
    }

    /// Evaluates the program directly (a check of the lowering against the interpreter); in
    /// binary32 the observation is rounded to `f32` first and the scores are `f32` values.
    pub fn eval(&self, obs: &[f64]) -> Vec<f64> {
        if self.precision == Precision::F32 {
            return self.eval_f32(obs);
        }
        let mut temps = Vec::with_capacity(self.temps.len());
        let get = |v: Value, temps: &[f64]| match v {
            Value::Input(k) => obs[k],
            Value::Const(c) => c,
            Value::Temp(i) => temps[i],
        };
        for t in &self.temps {
            let x = match t.inst {
                Inst::Unary(op, a) => op.apply1(get(a, &temps)),
                Inst::Binary(op, a, b) => op.apply2(get(a, &temps), get(b, &temps)),
                Inst::Folded(v) => v,
            };
            temps.push(x);
        }
        self.scores
            .iter()
            .map(|s| {
                let mut acc = s.intercept;
                for t in &s.terms {
                    acc += t.coef * get(t.value, &temps);
                }
                acc
            })
            .collect()
    }

    fn eval_f32(&self, obs: &[f64]) -> Vec<f64> {
        let mut temps: Vec<f32> = Vec::with_capacity(self.temps.len());
        let get = |v: Value, temps: &[f32]| match v {
            Value::Input(k) => obs[k] as f32,
            Value::Const(c) => c as f32,
            Value::Temp(i) => temps[i],
        };
        for t in &self.temps {
            let x = match t.inst {
                Inst::Unary(op, a) => op.apply1_f32(get(a, &temps)),
                Inst::Binary(op, a, b) => op.apply2_f32(get(a, &temps), get(b, &temps)),
                Inst::Folded(v) => v as f32,
            };
            temps.push(x);
        }
        self.scores
            .iter()
            .map(|s| {
                let mut acc = s.intercept as f32;
                for t in &s.terms {
                    acc += t.coef as f32 * get(t.value, &temps);
                }
                f64::from(acc)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use efs_ir::policy::PolicyBuilder;

    fn policy() -> ValidPolicy {
        let mut b = PolicyBuilder::new("none", &["a", "b"], &["left", "right"]);
        b.head(0.5, &[(2.0, "sin(a) * b"), (-1.0, "b")])
            .and_then(|b| b.head(0.0, &[(1.5, "sin(a) * b + 3.0"), (0.25, "7.5")]))
            .unwrap();
        b.build().unwrap()
    }

    #[test]
    fn shared_nodes_are_computed_once_in_order() {
        let p = Program::lower(&policy());
        assert_eq!(p.inputs, [0, 1]);
        let insts: Vec<_> = p.temps.iter().map(|t| t.inst.clone()).collect();
        assert_eq!(
            insts,
            [
                Inst::Unary(Op::Sin, Value::Input(0)),
                Inst::Binary(Op::Mul, Value::Temp(0), Value::Input(1)),
                Inst::Binary(Op::Add, Value::Temp(1), Value::Const(3.0)),
            ]
        );
        assert_eq!(p.temps[0].feature, None);
        assert_eq!(p.temps[1].feature.as_deref(), Some("sin(a) * b"));
        assert_eq!(p.temps[2].feature.as_deref(), Some("sin(a) * b + 3.0"));
        assert_eq!(
            p.scores[1].terms,
            [
                Term {
                    coef: 1.5,
                    value: Value::Temp(2)
                },
                Term {
                    coef: 0.25,
                    value: Value::Const(7.5)
                }
            ]
        );
        assert!(p.uses(Op::Sin) && p.uses(Op::Mul) && p.uses(Op::Add));
        assert!(!p.uses(Op::Cos));
    }

    #[test]
    fn dead_nodes_are_dropped_and_temporaries_renumbered() {
        // The same policy with two dead nodes in front: every node index shifts by two.
        let mut raw = policy().into_policy();
        let shift = |id: NodeId| NodeId::from_index(id.index() + 2);
        let mut nodes = vec![
            Node::Const(42.0),
            Node::Unary(Op::Cos, NodeId::from_index(0)),
        ];
        nodes.extend(raw.nodes.iter().map(|n| match *n {
            Node::Unary(op, a) => Node::Unary(op, shift(a)),
            Node::Binary(op, a, b) => Node::Binary(op, shift(a), shift(b)),
            leaf => leaf,
        }));
        raw.nodes = nodes;
        for h in &mut raw.heads {
            h.features.iter_mut().for_each(|f| *f += 2);
        }
        raw.operators.push(Op::Cos);
        let p = Program::lower(&raw.validate().unwrap());
        let base = Program::lower(&policy());
        let insts = |p: &Program| p.temps.iter().map(|t| t.inst.clone()).collect::<Vec<_>>();
        assert_eq!(insts(&p), insts(&base), "the dead cosine leaves no trace");
        assert_eq!(p.scores, base.scores);
        assert!(!p.uses(Op::Cos));
    }

    #[test]
    fn constant_subexpressions_are_folded() {
        let mut b = PolicyBuilder::new("none", &["a"], &["only"]);
        b.head(
            0.0,
            &[
                (1.0, "log10(-6.5) * a"),
                (2.0, "sin(2.0 * 3.0)"),
                (3.0, "cube(1e300) - cube(1e300)"),
            ],
        )
        .unwrap();
        let policy = b.build().unwrap();
        let p = Program::lower(&policy);
        let folded = Op::Log10.apply1(-6.5);
        assert_eq!(
            p.temps[0].inst,
            Inst::Binary(Op::Mul, Value::Const(folded), Value::Input(0))
        );
        assert_eq!(p.temps[1].inst, Inst::Folded(6.0f64.sin()));
        assert_eq!(p.temps[1].feature.as_deref(), Some("sin(2.0 * 3.0)"));
        assert!(matches!(p.temps[2].inst, Inst::Folded(x) if x.is_nan()));
        assert_eq!(p.temps.len(), 3);
        assert!(p.uses(Op::Mul) && !p.uses(Op::Log10) && !p.uses(Op::Sin));
        assert!(!p.uses(Op::Cube) && !p.uses(Op::Sub));
    }

    #[test]
    fn program_evaluates_like_the_interpreter() {
        let policy = policy();
        let p = Program::lower(&policy);
        for obs in [
            [0.3, -2.0],
            [0.0, f64::NAN],
            [f64::INFINITY, 1.0],
            [-0.0, -0.0],
        ] {
            let want = policy.scores(&obs);
            let got = p.eval(&obs);
            for (g, w) in got.iter().zip(&want) {
                assert!(g.to_bits() == w.to_bits() || (g.is_nan() && w.is_nan()));
            }
        }
    }
}
