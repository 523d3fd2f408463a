//! Exact rewrites: a policy made simpler without changing a single bit it computes.
//!
//! [`rewrite`] rebuilds a policy's DAG bottom-up and applies only rules whose result equals
//! the original node's value for **every** input — ±0, subnormals, ±∞ and NaN included (a
//! NaN's sign and payload aside: they are not portable, see [`crate::infix::hex_bits`]) — in
//! **both** precisions a policy runs in: binary64 ([`ValidPolicy::scores_into`]) and binary32
//! ([`ValidPolicy::scores_into_f32`], where constants are rounded to `f32` once and every
//! operation is binary32). Each rule's proof is a comment beside it, in terms of the
//! operator semantics of [`crate::ops`]; `efs-ir/tests/rewrite.rs` checks every rule on
//! boundary values in both precisions, and on random DAGs.
//!
//! The heads are untouched: the same intercepts, coefficients and summation order
//! (`s = intercept; s = s + c * value(f)` feature by feature), so every score, and every
//! action, is bit-identical. Two features of a head that rewrite to the same node are not
//! merged (adding their coefficients first would change the rounding); since a head lists
//! distinct nodes, such features are kept as they were ([`RewriteStats::kept`]).
//!
//! Rules that would introduce an operator (`x + -y → x - y` needs `sub`) apply only when
//! the policy's operator set has it, so the operator set stays the same.

use std::collections::BTreeMap;
use std::fmt;

use crate::dag::{Dag, Node, NodeId};
use crate::ops::{Op, PROTECT_EPS, PROTECT_EPS_F32};
use crate::policy::{Policy, ValidPolicy};

/// One exact rewrite rule. [`Rule`]'s `Display` is its name, as reports print it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[non_exhaustive]
pub enum Rule {
    /// `min(x, x) → x`.
    MinSame,
    /// `max(x, x) → x`.
    MaxSame,
    /// `-(-x) → x`.
    NegNeg,
    /// `f(-x) → f(x)` (`inner` is `neg`) and `f(abs(x)) → f(x)` (`inner` is `abs`), for
    /// `f` (`outer`) one of `abs`, `square`, `sqrt_abs`, `ln`, `log2`, `log10`.
    DropSign {
        /// The operator whose value does not depend on its argument's sign.
        outer: Op,
        /// `neg` or `abs`.
        inner: Op,
    },
    /// `abs(f(x)) → f(x)` for `f` `square` or `sqrt_abs`, whose values are never negative.
    AbsOfNonNegative(Op),
    /// `-x * -y → x * y`.
    MulNegNeg,
    /// `x * x → square(x)`.
    MulSame,
    /// `square(x) * x`, `x * square(x)` and `(x * x) * x`, `x * (x * x)` → `cube(x)`.
    MulCube,
    /// `x * 1 → x` and `1 * x → x`.
    MulOne,
    /// `x / 1 → x`.
    DivOne,
    /// `x / c → x` for a constant `c` below the protection threshold in both precisions.
    DivTiny,
    /// `x + -0 → x` and `-0 + x → x`.
    AddNegZero,
    /// `x - 0 → x`.
    SubZero,
    /// `x + -y → x - y`.
    AddNeg,
    /// `-x + y → y - x`.
    NegAdd,
    /// `x - -y → x + y`.
    SubNeg,
    /// An operator applied to constants replaced by its value, when that value is finite
    /// and rounds to `f32` exactly as the binary32 evaluation computes it.
    Fold,
}

impl fmt::Display for Rule {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Rule::MinSame => f.write_str("min(x, x) → x"),
            Rule::MaxSame => f.write_str("max(x, x) → x"),
            Rule::NegNeg => f.write_str("-(-x) → x"),
            Rule::DropSign { outer, inner } => {
                let arg = if inner == Op::Neg { "-x" } else { "abs(x)" };
                write!(f, "{outer}({arg}) → {outer}(x)")
            }
            Rule::AbsOfNonNegative(op) => write!(f, "abs({op}(x)) → {op}(x)"),
            Rule::MulNegNeg => f.write_str("-x * -y → x * y"),
            Rule::MulSame => f.write_str("x * x → square(x)"),
            Rule::MulCube => f.write_str("square(x) * x → cube(x)"),
            Rule::MulOne => f.write_str("x * 1 → x"),
            Rule::DivOne => f.write_str("x / 1 → x"),
            Rule::DivTiny => f.write_str("x / c → x (|c| < 1e-6)"),
            Rule::AddNegZero => f.write_str("x + -0 → x"),
            Rule::SubZero => f.write_str("x - 0 → x"),
            Rule::AddNeg => f.write_str("x + -y → x - y"),
            Rule::NegAdd => f.write_str("-x + y → y - x"),
            Rule::SubNeg => f.write_str("x - -y → x + y"),
            Rule::Fold => f.write_str("constant folding"),
        }
    }
}

/// What [`rewrite`] did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RewriteStats {
    /// DAG nodes the heads used before ([`ValidPolicy::live_nodes`]).
    pub nodes_before: usize,
    /// DAG nodes the heads use after.
    pub nodes_after: usize,
    /// How many nodes of the original policy each rule rewrote, in [`Rule`] order; rules
    /// that never applied are left out. A rule applied inside a feature that was kept as
    /// it was (see [`RewriteStats::kept`]) and nowhere else does not count.
    pub applied: Vec<(Rule, usize)>,
    /// Features kept as they were because their rewritten form is another feature of the
    /// same head (a head lists distinct nodes, and merging two features would change the
    /// summation order).
    pub kept: usize,
}

impl RewriteStats {
    /// Nodes in use removed (0 if the count did not fall).
    pub fn removed(&self) -> usize {
        self.nodes_before.saturating_sub(self.nodes_after)
    }

    /// How many rewrites applied in all.
    pub fn total(&self) -> usize {
        self.applied.iter().map(|&(_, n)| n).sum()
    }
}

impl fmt::Display for RewriteStats {
    /// `min(x, x) → x ×2, constant folding ×1; 3 nodes removed (38 → 35 in use)`, or
    /// `none applied (38 nodes in use)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.applied.is_empty() {
            write!(f, "none applied ({} nodes in use)", self.nodes_after)?;
        } else {
            for (i, (rule, n)) in self.applied.iter().enumerate() {
                let sep = if i == 0 { "" } else { ", " };
                write!(f, "{sep}{rule} ×{n}")?;
            }
            let removed = self.removed();
            let s = if removed == 1 { "" } else { "s" };
            write!(
                f,
                "; {removed} node{s} removed ({} → {} in use)",
                self.nodes_before, self.nodes_after
            )?;
        }
        if self.kept > 0 {
            write!(
                f,
                "; {} feature(s) kept as they were (their rewritten form is another feature \
                 of the same head)",
                self.kept
            )?;
        }
        Ok(())
    }
}

/// The result of [`rewrite`].
#[derive(Debug, Clone, PartialEq)]
pub struct Rewritten {
    /// The rewritten policy: the same metadata, operator set and heads (intercepts,
    /// coefficients, order) over a DAG with no more nodes in use.
    pub policy: ValidPolicy,
    /// What was done.
    pub stats: RewriteStats,
}

/// Rewrites `policy` with the exact rules of [`Rule`]: every feature's value, and so every
/// score and action, is bit-identical to the original's for every observation, in binary64
/// and in binary32 (NaN sign and payload aside).
///
/// The new DAG holds the nodes the heads use, rebuilt bottom-up in the original arena order,
/// and every input node of the original (unused ones too, so inputs keep their places). It
/// never uses more nodes than the original: when keeping features as they were (see
/// [`RewriteStats::kept`]) would make it larger, the original comes back unchanged.
pub fn rewrite(policy: &ValidPolicy) -> Rewritten {
    let dag = policy.dag();
    let data = policy.policy();
    let mut allowed = [false; Op::ALL.len()];
    for &op in &data.operators {
        allowed[op.index()] = true;
    }
    let mut b = Builder {
        dag: Dag::new(),
        allowed,
    };
    let mut live = vec![false; dag.len()];
    for id in policy.live_nodes() {
        live[id.index()] = true;
    }
    // `map[i]`: the rewritten form of original node i; `fired[i]`: the rules applied there.
    let mut map: Vec<Option<NodeId>> = vec![None; dag.len()];
    let mut fired: Vec<Vec<Rule>> = vec![Vec::new(); dag.len()];
    for id in dag.ids() {
        let node = *dag.node(id);
        if !live[id.index()] && !matches!(node, Node::Input(_)) {
            continue;
        }
        let m = |c: NodeId| map[c.index()].expect("children of a live node are live, and first");
        let new = match node {
            Node::Input(_) | Node::Const(_) => b.dag.add(node),
            Node::Unary(op, a) => b.add(Node::Unary(op, m(a)), &mut fired[id.index()]),
            Node::Binary(op, x, y) => b.add(Node::Binary(op, m(x), m(y)), &mut fired[id.index()]),
        };
        map[id.index()] = Some(new);
    }
    let mut copies: Vec<Option<NodeId>> = vec![None; dag.len()];
    let mut rewritten_roots = Vec::new();
    let mut kept = 0;
    let heads: Vec<Vec<NodeId>> = policy
        .heads()
        .iter()
        .map(|head| {
            let originals: Vec<NodeId> = head.iter().map(|&(f, _)| f).collect();
            let (features, keep) =
                distinct_features(&mut b.dag, dag, &originals, &map, &mut copies);
            for (&f, &k) in originals.iter().zip(&keep) {
                if k {
                    kept += 1;
                } else {
                    rewritten_roots.push(f);
                }
            }
            features
        })
        .collect();
    let mut counts: BTreeMap<Rule, usize> = BTreeMap::new();
    for (i, used) in dag.reachable(rewritten_roots).into_iter().enumerate() {
        for &rule in fired[i].iter().filter(|_| used) {
            *counts.entry(rule).or_default() += 1;
        }
    }
    let rewritten = compact(&b.dag, &heads, data);
    if rewritten.live_nodes().len() > policy.live_nodes().len() {
        // Only possible with kept features, whose original subtrees then stand beside
        // rewritten forms: the original is the smaller policy.
        return Rewritten {
            policy: policy.clone(),
            stats: RewriteStats {
                nodes_before: policy.live_nodes().len(),
                nodes_after: policy.live_nodes().len(),
                ..RewriteStats::default()
            },
        };
    }
    let stats = RewriteStats {
        nodes_before: policy.live_nodes().len(),
        nodes_after: rewritten.live_nodes().len(),
        applied: counts.into_iter().collect(),
        kept,
    };
    Rewritten {
        policy: rewritten,
        stats,
    }
}

/// A head's features in the new DAG, pairwise distinct: the rewritten forms, except that a
/// feature whose rewritten form is another feature's is copied as it was (`keep`). Among
/// clashing features, a rewritten form that differs from its feature's copy always exists
/// (copies of distinct original nodes are distinct), so every pass that finds a clash keeps
/// one more feature, and the loop ends.
pub(crate) fn distinct_features(
    new: &mut Dag,
    old: &Dag,
    originals: &[NodeId],
    map: &[Option<NodeId>],
    copies: &mut [Option<NodeId>],
) -> (Vec<NodeId>, Vec<bool>) {
    let mut keep = vec![false; originals.len()];
    loop {
        let features: Vec<NodeId> = originals
            .iter()
            .zip(&keep)
            .map(|(&f, &k)| {
                if k {
                    copy(new, old, f, copies)
                } else {
                    map[f.index()].expect("features are live")
                }
            })
            .collect();
        let mut clash = false;
        for (i, &f) in features.iter().enumerate() {
            let twin = features.iter().enumerate().any(|(j, &g)| j != i && g == f);
            if twin && !keep[i] && copy(new, old, originals[i], copies) != f {
                keep[i] = true;
                clash = true;
            }
        }
        if !clash {
            return (features, keep);
        }
    }
}

/// Copies original node `id` and its descendants into `new` unchanged.
pub(crate) fn copy(new: &mut Dag, old: &Dag, id: NodeId, copies: &mut [Option<NodeId>]) -> NodeId {
    if let Some(c) = copies[id.index()] {
        return c;
    }
    let node = match *old.node(id) {
        n @ (Node::Input(_) | Node::Const(_)) => n,
        Node::Unary(op, a) => Node::Unary(op, copy(new, old, a, copies)),
        Node::Binary(op, a, b) => {
            let a = copy(new, old, a, copies);
            Node::Binary(op, a, copy(new, old, b, copies))
        }
    };
    let c = new.add(node);
    copies[id.index()] = Some(c);
    c
}

/// The policy over the nodes of `dag` that `heads` use, and every input node, renumbered in
/// arena order.
pub(crate) fn compact(dag: &Dag, heads: &[Vec<NodeId>], data: &Policy) -> ValidPolicy {
    let live = dag.reachable(heads.iter().flatten().copied());
    let mut remap: Vec<Option<NodeId>> = vec![None; dag.len()];
    let mut nodes = Vec::new();
    for id in dag.ids() {
        let node = *dag.node(id);
        if !live[id.index()] && !matches!(node, Node::Input(_)) {
            continue;
        }
        let r = |c: NodeId| remap[c.index()].expect("children are kept, and first");
        nodes.push(match node {
            Node::Input(_) | Node::Const(_) => node,
            Node::Unary(op, a) => Node::Unary(op, r(a)),
            Node::Binary(op, a, b) => Node::Binary(op, r(a), r(b)),
        });
        remap[id.index()] = Some(NodeId::from_index(nodes.len() - 1));
    }
    let mut policy = data.clone();
    policy.nodes = nodes;
    for (head, features) in policy.heads.iter_mut().zip(heads) {
        head.features = features
            .iter()
            .map(|f| remap[f.index()].expect("features are kept").index() as u32)
            .collect();
    }
    // Callers (`rewrite`, `printed::round_policy`) change no name, operator or depth.
    policy.validate().expect(
        "a rebuilt policy is valid: the same names, heads and operator set, finite \
         constants, distinct features per head, no deeper or larger expressions",
    )
}

/// The new DAG under construction, and the operators rules may introduce.
struct Builder {
    dag: Dag,
    allowed: [bool; Op::ALL.len()],
}

impl Builder {
    /// Adds `node` (whose children are already rewritten), or the node a rule rewrites it
    /// to; the rules applied, here and in the nodes a rule builds, go to `fired`. Every rule
    /// makes the expression strictly smaller, so this ends.
    fn add(&mut self, node: Node, fired: &mut Vec<Rule>) -> NodeId {
        match self.simplify(node, fired) {
            Some((rule, id)) => {
                fired.push(rule);
                id
            }
            None => self.dag.add(node),
        }
    }

    fn allows(&self, op: Op) -> bool {
        self.allowed[op.index()]
    }

    fn constant(&self, id: NodeId) -> Option<f64> {
        match *self.dag.node(id) {
            Node::Const(c) => Some(c),
            _ => None,
        }
    }

    /// Whether node `id` is the constant with exactly the bits of `value`.
    fn is_const(&self, id: NodeId, value: f64) -> bool {
        self.constant(id)
            .is_some_and(|c| c.to_bits() == value.to_bits())
    }

    /// The operator and argument of a unary node.
    fn unary(&self, id: NodeId) -> Option<(Op, NodeId)> {
        match *self.dag.node(id) {
            Node::Unary(op, a) => Some((op, a)),
            _ => None,
        }
    }

    /// `x` if node `id` is `square(x)` or `x * x`.
    fn square_of(&self, id: NodeId) -> Option<NodeId> {
        match *self.dag.node(id) {
            Node::Unary(Op::Square, x) => Some(x),
            Node::Binary(Op::Mul, x, y) if x == y => Some(x),
            _ => None,
        }
    }

    /// The rule that applies to `node`, and the node it gives.
    fn simplify(&mut self, node: Node, fired: &mut Vec<Rule>) -> Option<(Rule, NodeId)> {
        if let Some(c) = self.fold(&node) {
            return Some((Rule::Fold, self.dag.constant(c)));
        }
        match node {
            Node::Input(_) | Node::Const(_) => None,
            Node::Unary(op, a) => self.simplify_unary(op, a, fired),
            Node::Binary(op, a, b) => self.simplify_binary(op, a, b, fired),
        }
    }

    /// Constant folding. The invariant of the whole pass is that every new node computes,
    /// in each precision, exactly what the original node it stands for computes. A constant
    /// `c` computes `c` in binary64 and `c as f32` in binary32. So `op(c1, ..)` folds to its
    /// binary64 value `v` (bits kept: nodes store the `f64`, files its shortest round-trip
    /// text) only if `v as f32` is bit for bit the binary32 evaluation `op(c1 as f32, ..)`,
    /// and `v` is finite (policy constants are).
    fn fold(&self, node: &Node) -> Option<f64> {
        let (wide, narrow) = match *node {
            Node::Unary(op, a) => {
                let x = self.constant(a)?;
                (op.apply1(x), op.apply1_f32(x as f32))
            }
            Node::Binary(op, a, b) => {
                let (x, y) = (self.constant(a)?, self.constant(b)?);
                (op.apply2(x, y), op.apply2_f32(x as f32, y as f32))
            }
            Node::Input(_) | Node::Const(_) => return None,
        };
        (wide.is_finite() && (wide as f32).to_bits() == narrow.to_bits()).then_some(wide)
    }

    fn simplify_unary(
        &mut self,
        op: Op,
        a: NodeId,
        fired: &mut Vec<Rule>,
    ) -> Option<(Rule, NodeId)> {
        use Op::{Abs, Ln, Log2, Log10, Neg, SqrtAbs, Square};
        match (op, self.unary(a)?) {
            // Negation flips the sign bit and nothing else (IEEE-754 §5.5.1, Rust's `-`),
            // in either precision: twice restores every bit, NaNs included.
            (Neg, (Neg, x)) => Some((Rule::NegNeg, x)),
            // abs: `a.abs()` clears the sign bit, so abs(-x) and abs(abs(x)) have the bits
            // of abs(x).
            // square: `a * a`; a product's sign is the XOR of the signs and its magnitude is
            // the correctly rounded product of the magnitudes, which round-to-nearest makes
            // sign-symmetric: (-x)(-x) and |x||x| are x*x bit for bit (-0·-0 = +0 = 0·0).
            // sqrt_abs, ln, log2, log10: the operator reads its argument only through
            // `a.abs()` (`a.abs().sqrt()`, `protected_*` and their `_f32` forms), and
            // |-x| = ||x|| = |x| bit for bit.
            (Abs | Square | SqrtAbs | Ln | Log2 | Log10, (inner @ (Neg | Abs), x)) => {
                let id = self.add(Node::Unary(op, x), fired);
                Some((Rule::DropSign { outer: op, inner }, id))
            }
            // x*x is never negative: +0 for ±0, a positive product, +inf, or NaN (whose sign
            // is aside); sqrt(|x|) is +0, positive, +inf or NaN (|x| is never -0). abs of a
            // non-negative number is that number.
            (Abs, (inner @ (Square | SqrtAbs), _)) => Some((Rule::AbsOfNonNegative(inner), a)),
            _ => None,
        }
    }

    fn simplify_binary(
        &mut self,
        op: Op,
        a: NodeId,
        b: NodeId,
        fired: &mut Vec<Rule>,
    ) -> Option<(Rule, NodeId)> {
        match op {
            // `min(a, b)` is `if b < a { b } else { a }`: with b = a the comparison is false
            // (x < x is false for every x, NaN included), so the result is `a` itself.
            Op::Min if a == b => Some((Rule::MinSame, a)),
            // `max(a, b)` is `if b > a { b } else { a }`: likewise `a`.
            Op::Max if a == b => Some((Rule::MaxSame, a)),
            Op::Mul => self.simplify_mul(a, b, fired),
            Op::Div => self.simplify_div(a, b),
            Op::Add => self.simplify_add(a, b, fired),
            Op::Sub => {
                // x - y is x + (-y) (IEEE-754 §5.4.1): x - (+0) = x + (-0), see
                // `simplify_add`. The constant's f32 rounding is +0 as well.
                if self.is_const(b, 0.0) {
                    return Some((Rule::SubZero, a));
                }
                // x - (-y) = x + (-(-y)) = x + y bit for bit (negation flips only the sign).
                match self.unary(b) {
                    Some((Op::Neg, y)) if self.allows(Op::Add) => {
                        Some((Rule::SubNeg, self.add(Node::Binary(Op::Add, a, y), fired)))
                    }
                    _ => None,
                }
            }
            _ => None,
        }
    }

    fn simplify_mul(
        &mut self,
        a: NodeId,
        b: NodeId,
        fired: &mut Vec<Rule>,
    ) -> Option<(Rule, NodeId)> {
        // x * 1 is exactly x for every x: the exact product is representable (subnormals
        // too), the sign is x's (-0 * 1 = -0), inf * 1 = inf, NaN stays NaN. The constant
        // rounds to 1 in f32 as well. Multiplication commutes exactly, so 1 * x too.
        if self.is_const(b, 1.0) {
            return Some((Rule::MulOne, a));
        }
        if self.is_const(a, 1.0) {
            return Some((Rule::MulOne, b));
        }
        // (-x)(-y): the sign is the XOR of the signs, unchanged by negating both, and the
        // magnitude is the same rounded product of the same magnitudes: x*y bit for bit.
        if let (Some((Op::Neg, x)), Some((Op::Neg, y))) = (self.unary(a), self.unary(b)) {
            return Some((
                Rule::MulNegNeg,
                self.add(Node::Binary(Op::Mul, x, y), fired),
            ));
        }
        // `square(x)` is `x * x`, the same operation in either precision.
        if a == b && self.allows(Op::Square) {
            return Some((Rule::MulSame, self.add(Node::Unary(Op::Square, a), fired)));
        }
        if self.allows(Op::Cube) {
            // `cube(x)` is `x * x * x`, i.e. (x*x)*x; x*(x*x) is the same by the exact
            // commutativity of IEEE multiplication. `square(x)` is x*x.
            if self.square_of(a) == Some(b) {
                return Some((Rule::MulCube, self.add(Node::Unary(Op::Cube, b), fired)));
            }
            if self.square_of(b) == Some(a) {
                return Some((Rule::MulCube, self.add(Node::Unary(Op::Cube, a), fired)));
            }
        }
        None
    }

    fn simplify_div(&mut self, a: NodeId, b: NodeId) -> Option<(Rule, NodeId)> {
        let c = self.constant(b)?;
        // `div(a, b)` is `a if |b| < 1e-6 else a / b`; |1| is not below the threshold in
        // either precision, and a / 1 is exactly a (as for a * 1).
        if c.to_bits() == 1f64.to_bits() {
            return Some((Rule::DivOne, a));
        }
        // Below the threshold the operator returns `a` itself. Checked in both precisions:
        // binary32 compares `c as f32` with `PROTECT_EPS_F32`, which is not 1e-6.
        if c.abs() < PROTECT_EPS && (c as f32).abs() < PROTECT_EPS_F32 {
            return Some((Rule::DivTiny, a));
        }
        None
    }

    fn simplify_add(
        &mut self,
        a: NodeId,
        b: NodeId,
        fired: &mut Vec<Rule>,
    ) -> Option<(Rule, NodeId)> {
        // x + (-0) is exactly x: a nonzero x is unchanged, +0 + -0 = +0 and -0 + -0 = -0 in
        // round-to-nearest (IEEE-754 §6.3), inf and NaN stay. -0 rounds to -0 in f32.
        // Addition commutes exactly, so -0 + x too.
        if self.is_const(b, -0.0) {
            return Some((Rule::AddNegZero, a));
        }
        if self.is_const(a, -0.0) {
            return Some((Rule::AddNegZero, b));
        }
        if !self.allows(Op::Sub) {
            return None;
        }
        // IEEE-754 defines x - y as x + (-y) (§5.4.1), so x + (-y) is x - y bit for bit,
        // signed zeros included; -x + y is y + (-x) (addition commutes exactly) = y - x.
        if let Some((Op::Neg, y)) = self.unary(b) {
            return Some((Rule::AddNeg, self.add(Node::Binary(Op::Sub, a, y), fired)));
        }
        if let Some((Op::Neg, x)) = self.unary(a) {
            return Some((Rule::NegAdd, self.add(Node::Binary(Op::Sub, b, x), fired)));
        }
        None
    }
}
