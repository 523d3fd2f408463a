//! `efs_ir::rewrite`: every rule, differentially, on boundary values in binary64 and
//! binary32 (original and rewritten node compared bit for bit, NaN as NaN), and random DAGs.

use efs_ir::dag::{Dag, Node, NodeId};
use efs_ir::eval::{eval_node_f32, eval_row};
use efs_ir::infix::{VarNames, parse_into, to_infix};
use efs_ir::ops::{Op, PROTECT_EPS};
use efs_ir::policy::{FORMAT_VERSION, Head, Policy, Provenance, ValidPolicy};
use efs_ir::rewrite::{Rule, rewrite};
use proptest::prelude::*;

const INF: f64 = f64::INFINITY;

/// Binary64 boundary values: ±0, ±min subnormal, ±1, ±max, ±inf, NaN, the protection
/// threshold, and a few ordinary and awkward values.
const B64: &[f64] = &[
    0.0,
    -0.0,
    5e-324,
    -5e-324,
    1.0,
    -1.0,
    f64::MAX,
    -f64::MAX,
    INF,
    -INF,
    f64::NAN,
    0.5,
    -2.75,
    3.0,
    1e-7,
    -PROTECT_EPS,
    123.456,
    -1e300,
    1e-310,
    2.2250738585072014e-308,
    1e154,
    16777217.0,
    0.1,
    -7.0,
];

/// Binary32 boundary values (observations of an `f32` controller).
const B32: &[f32] = &[
    0.0,
    -0.0,
    1e-45,
    -1e-45,
    1.0,
    -1.0,
    f32::MAX,
    -f32::MAX,
    f32::INFINITY,
    f32::NEG_INFINITY,
    f32::NAN,
    0.5,
    -2.75,
    3.0,
    1e-7,
    -1e-6,
    123.456,
    -3e38,
    1e-40,
    1.1754944e-38,
    1e19,
    16777216.0,
    0.1,
    -7.0,
];

/// The same bits, or both NaN.
fn same64(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn same32(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

/// One head per entry of `heads` (coefficient 1, intercept 0) over `n_obs` inputs; the
/// operator set is the operators used plus `extra`.
fn policy_of(dag: &Dag, n_obs: usize, heads: &[Vec<NodeId>], extra: &[Op]) -> ValidPolicy {
    let mut operators: Vec<Op> = dag.nodes().iter().filter_map(Node::op).collect();
    operators.extend_from_slice(extra);
    operators.sort();
    operators.dedup();
    Policy {
        format_version: FORMAT_VERSION,
        env: "none".into(),
        observations: (0..n_obs).map(|k| format!("x{k}")).collect(),
        actions: (0..heads.len()).map(|a| format!("a{a}")).collect(),
        operators,
        nodes: dag.nodes().to_vec(),
        heads: heads
            .iter()
            .map(|h| Head {
                intercept: 0.0,
                features: h.iter().map(|id| id.index() as u32).collect(),
                coefficients: vec![1.0; h.len()],
            })
            .collect(),
        form: Default::default(),
        provenance: Provenance::default(),
    }
    .validate()
    .expect("a valid test policy")
}

/// Every node's value in binary32, as `scores_into_f32` computes it.
fn eval_row_f32(dag: &Dag, obs: &[f32]) -> Vec<f32> {
    let mut values = Vec::with_capacity(dag.len());
    for node in dag.nodes() {
        let v = eval_node_f32(node, obs, &values);
        values.push(v);
    }
    values
}

/// Each head's feature values at `obs` in binary64 (and binary32 at `obs32`).
fn feature_values(p: &ValidPolicy, obs: &[f64], obs32: &[f32]) -> (Vec<f64>, Vec<f32>) {
    let mut v64 = Vec::new();
    eval_row(p.dag(), obs, &mut v64);
    let v32 = eval_row_f32(p.dag(), obs32);
    let ids: Vec<NodeId> = p.heads().iter().flatten().map(|&(id, _)| id).collect();
    (
        ids.iter().map(|id| v64[id.index()]).collect(),
        ids.iter().map(|id| v32[id.index()]).collect(),
    )
}

/// The rewritten policy computes every feature, score and action of `original` bit for bit
/// at `obs` (binary64) and `obs32` (binary32).
fn assert_same_at(original: &ValidPolicy, rewritten: &ValidPolicy, obs: &[f64], obs32: &[f32]) {
    let (a64, a32) = feature_values(original, obs, obs32);
    let (b64, b32) = feature_values(rewritten, obs, obs32);
    for (i, (&x, &y)) in a64.iter().zip(&b64).enumerate() {
        assert!(
            same64(x, y),
            "feature {i} at {obs:?}: {x:?} became {y:?} (f64)"
        );
    }
    for (i, (&x, &y)) in a32.iter().zip(&b32).enumerate() {
        assert!(
            same32(x, y),
            "feature {i} at {obs32:?}: {x:?} became {y:?} (f32)"
        );
    }
    let (s, t) = (original.scores(obs), rewritten.scores(obs));
    assert!(s.iter().zip(&t).all(|(&x, &y)| same64(x, y)), "{s:?} {t:?}");
    let (s, t) = (original.scores_f32(obs32), rewritten.scores_f32(obs32));
    assert!(s.iter().zip(&t).all(|(&x, &y)| same32(x, y)), "{s:?} {t:?}");
    assert_eq!(original.act(obs), rewritten.act(obs));
}

/// Every pair of boundary values as `(x0, x1)`, in both precisions (the binary64 values also
/// rounded to binary32).
fn assert_same_on_boundaries(original: &ValidPolicy, rewritten: &ValidPolicy) {
    let n = original.n_obs();
    let rows64: Vec<Vec<f64>> = B64
        .iter()
        .flat_map(|&a| B64.iter().map(move |&b| [a, b]))
        .map(|pair| (0..n).map(|k| pair[k % 2]).collect())
        .collect();
    let rows32: Vec<Vec<f32>> = B32
        .iter()
        .flat_map(|&a| B32.iter().map(move |&b| [a, b]))
        .map(|pair| (0..n).map(|k| pair[k % 2]).collect())
        .collect();
    for (r64, r32) in rows64.iter().zip(&rows32) {
        assert_same_at(original, rewritten, r64, r32);
        let rounded: Vec<f32> = r64.iter().map(|&x| x as f32).collect();
        assert_same_at(original, rewritten, r64, &rounded);
    }
}

/// Rewrites `formula` (over `x0`, `x1`; operator set: its operators plus `extra`), checks
/// that it prints as `expected` afterwards and that `rule` applied (`None`: nothing applied),
/// and compares the two on every pair of boundary values in both precisions.
#[track_caller]
fn check(formula: &str, extra: &[Op], expected: &str, rule: Option<Rule>) {
    let mut dag = Dag::new();
    dag.input(0);
    dag.input(1);
    let f = parse_into(&mut dag, formula, &[]).expect("parses");
    check_dag(&dag, f, extra, expected, rule);
}

#[track_caller]
fn check_dag(dag: &Dag, f: NodeId, extra: &[Op], expected: &str, rule: Option<Rule>) {
    let original = policy_of(dag, 2, &[vec![f]], extra);
    let r = rewrite(&original);
    let p = &r.policy;
    let got = to_infix(p.dag(), p.heads()[0][0].0, VarNames::Indexed);
    let formula = to_infix(dag, f, VarNames::Indexed);
    assert_eq!(got, expected, "{formula}: {}", r.stats);
    match rule {
        Some(rule) => assert!(
            r.stats.applied.iter().any(|&(q, _)| q == rule),
            "{formula}: {rule} did not apply: {}",
            r.stats
        ),
        None => assert!(r.stats.applied.is_empty(), "{formula}: {}", r.stats),
    }
    assert_same_on_boundaries(&original, p);
    // Idempotent, and the file keeps every bit (folded constants included).
    assert_eq!(rewrite(p).policy, *p, "{formula}");
    let again = efs_ir::policy::parse_policy(&p.to_json(), std::path::Path::new("r.json"))
        .expect("reloads");
    assert_eq!(again.to_json(), p.to_json());
    for (a, b) in again.dag().nodes().iter().zip(p.dag().nodes()) {
        assert_eq!(a, b, "constants keep their bits through the file");
    }
}

#[test]
fn min_and_max_of_a_node_and_itself() {
    check("min(x0, x0)", &[], "x0", Some(Rule::MinSame));
    check("max(x0, x0)", &[], "x0", Some(Rule::MaxSame));
    check(
        "max(sin(x1), sin(x1)) * x0",
        &[],
        "sin(x1) * x0",
        Some(Rule::MaxSame),
    );
    // Not the same node: min(x0, x1) and max are not symmetric in NaN and ±0.
    check("min(x0, x1)", &[], "min(x0, x1)", None);
    check("max(x1, x0)", &[], "max(x1, x0)", None);
}

#[test]
fn negation_twice() {
    check("-(-x0)", &[], "x0", Some(Rule::NegNeg));
    check("-(-(-x0))", &[], "-x0", Some(Rule::NegNeg));
    check("-(-(-(-x0)))", &[], "x0", Some(Rule::NegNeg));
}

#[test]
fn operators_that_ignore_the_sign() {
    use Op::{Abs, Neg};
    for outer in [Abs, Op::Square, Op::SqrtAbs, Op::Ln, Op::Log2, Op::Log10] {
        for (inner, arg) in [(Neg, "-x0"), (Abs, "abs(x0)")] {
            let rule = Rule::DropSign { outer, inner };
            check(
                &format!("{outer}({arg})"),
                &[],
                &format!("{outer}(x0)"),
                Some(rule),
            );
        }
    }
    check(
        "abs(abs(abs(x0)))",
        &[],
        "abs(x0)",
        Some(Rule::DropSign {
            outer: Abs,
            inner: Abs,
        }),
    );
    check(
        "square(-abs(-x0))",
        &[],
        "square(x0)",
        Some(Rule::DropSign {
            outer: Op::Square,
            inner: Neg,
        }),
    );
    // Odd or sign-reading operators keep the sign.
    check("cbrt(-x0)", &[], "cbrt(-x0)", None);
    check("cube(abs(x0))", &[], "cube(abs(x0))", None);
    check("sin(-x0)", &[], "sin(-x0)", None);
    check("cos(-x0)", &[], "cos(-x0)", None);
    check("logistic(abs(x0))", &[], "logistic(abs(x0))", None);
    check("-abs(x0)", &[], "-abs(x0)", None);
}

#[test]
fn abs_of_non_negative_operators() {
    check(
        "abs(square(x0))",
        &[],
        "square(x0)",
        Some(Rule::AbsOfNonNegative(Op::Square)),
    );
    check(
        "abs(sqrt_abs(x0))",
        &[],
        "sqrt_abs(x0)",
        Some(Rule::AbsOfNonNegative(Op::SqrtAbs)),
    );
    check("abs(cube(x0))", &[], "abs(cube(x0))", None);
    check("abs(x0 * x0)", &[], "abs(x0 * x0)", None);
}

#[test]
fn products() {
    check("-x0 * -x1", &[], "x0 * x1", Some(Rule::MulNegNeg));
    check("x0 * x0", &[Op::Square], "square(x0)", Some(Rule::MulSame));
    check(
        "-x0 * -x0",
        &[Op::Square],
        "square(x0)",
        Some(Rule::MulNegNeg),
    );
    // Without `square` in the operator set, x0 * x0 stays.
    check("x0 * x0", &[], "x0 * x0", None);
    check(
        "square(x0) * x0",
        &[Op::Cube],
        "cube(x0)",
        Some(Rule::MulCube),
    );
    check(
        "x0 * square(x0)",
        &[Op::Cube],
        "cube(x0)",
        Some(Rule::MulCube),
    );
    check("x0 * x0 * x0", &[Op::Cube], "cube(x0)", Some(Rule::MulCube));
    check(
        "x0 * (x0 * x0)",
        &[Op::Cube],
        "cube(x0)",
        Some(Rule::MulCube),
    );
    check(
        "x0 * x0 * x0",
        &[Op::Cube, Op::Square],
        "cube(x0)",
        Some(Rule::MulCube),
    );
    check("square(x0) * x1", &[Op::Cube], "square(x0) * x1", None);
    check("x0 * 1.0", &[], "x0", Some(Rule::MulOne));
    check("1.0 * sin(x0)", &[], "sin(x0)", Some(Rule::MulOne));
    check("x0 * 2.0", &[], "x0 * 2.0", None);
}

#[test]
fn division_by_one_and_by_tiny_constants() {
    check("x0 / 1.0", &[], "x0", Some(Rule::DivOne));
    check("x0 / 0.0", &[], "x0", Some(Rule::DivTiny));
    check("x0 / 1e-7", &[], "x0", Some(Rule::DivTiny));
    check("x0 / -9.9e-7", &[], "x0", Some(Rule::DivTiny));
    // Below 1e-6 in binary64 but not in binary32 (it rounds to the f32 threshold itself):
    // binary32 divides, so the rewrite would be wrong there.
    const { assert!(9.99999999e-7 < PROTECT_EPS) };
    assert_eq!(9.99999999e-7f64 as f32, efs_ir::ops::PROTECT_EPS_F32);
    check("x0 / 9.99999999e-7", &[], "x0 / 9.99999999e-7", None);
    check("x0 / 1e-6", &[], "x0 / 1e-6", None);
    check("x0 / 2.0", &[], "x0 / 2.0", None);
}

#[test]
fn signed_zeros_in_sums() {
    let mut dag = Dag::new();
    let x0 = dag.input(0);
    dag.input(1);
    let nz = dag.constant(-0.0);
    let z = dag.constant(0.0);
    for (node, expected, rule) in [
        (Node::Binary(Op::Add, x0, nz), "x0", Some(Rule::AddNegZero)),
        (Node::Binary(Op::Add, nz, x0), "x0", Some(Rule::AddNegZero)),
        (Node::Binary(Op::Sub, x0, z), "x0", Some(Rule::SubZero)),
        // -0 + 0 is +0: x + 0 and x - -0 are not x.
        (Node::Binary(Op::Add, x0, z), "x0 + 0.0", None),
        (Node::Binary(Op::Add, z, x0), "0.0 + x0", None),
        (Node::Binary(Op::Sub, nz, x0), "-0.0 - x0", None),
    ] {
        let mut d = dag.clone();
        let f = d.add(node);
        check_dag(&d, f, &[], expected, rule);
    }
    // x - -0 is x + 0, not x: it stays (the constant is no negation node).
    let mut d = dag.clone();
    let f = d.binary(Op::Sub, x0, nz);
    check_dag(&d, f, &[], "x0 - -0.0", None);
}

#[test]
fn sums_with_negations() {
    check("x0 + -x1", &[Op::Sub], "x0 - x1", Some(Rule::AddNeg));
    check("-x0 + x1", &[Op::Sub], "x1 - x0", Some(Rule::NegAdd));
    check("x0 - -x1", &[Op::Add], "x0 + x1", Some(Rule::SubNeg));
    check("-x0 + -x1", &[Op::Sub], "-x0 - x1", Some(Rule::AddNeg));
    check("x0 - -x0", &[Op::Add], "x0 + x0", Some(Rule::SubNeg));
    // Only with the operator in the set.
    let mut dag = Dag::new();
    let x0 = dag.input(0);
    let x1 = dag.input(1);
    let n = dag.unary(Op::Neg, x1);
    let f = dag.binary(Op::Add, x0, n);
    let p = policy_of(&dag, 2, &[vec![f]], &[]);
    assert_eq!(p.policy().operators, [Op::Add, Op::Neg]);
    let r = rewrite(&p);
    assert_eq!(r.policy, p, "no sub in the set: x0 + -x1 stays");
    // -(a - b) is not b - a (a = b gives -0 and +0).
    check("-(x0 - x1)", &[], "-(x0 - x1)", None);
}

#[test]
fn constant_folding_only_when_exact_in_both_precisions() {
    check("x0 * (2.0 + 3.0)", &[], "x0 * 5.0", Some(Rule::Fold));
    check("x0 + 0.5 * 0.25", &[], "x0 + 0.125", Some(Rule::Fold));
    check("-(1.5) * x0", &[], "-1.5 * x0", Some(Rule::Fold));
    check("sqrt_abs(4.0) + x0", &[], "2.0 + x0", Some(Rule::Fold));
    check("max(3.0, 3.0) - x0", &[], "3.0 - x0", Some(Rule::Fold));
    // 2^24 + 1 is a tie in binary32 and rounds to 2^24; 2^24 + 1 + 1 is 2^24 + 2 in
    // binary64 but 2^24 in binary32: folding would change the f32 controller.
    check("16777217.0 + 1.0 + x0", &[], "16777217.0 + 1.0 + x0", None);
    // 0.1 + 0.2 in binary32 is the f32 rounding of its binary64 value: folds.
    assert_eq!((0.1f64 + 0.2) as f32, 0.1f32 + 0.2f32);
    check(
        "0.1 + 0.2 + x0",
        &[],
        "0.30000000000000004 + x0",
        Some(Rule::Fold),
    );
    // 1/3 in binary64 rounded to f32 is 1/3 in binary32 (both correctly rounded).
    check(
        "1.0 / 3.0 * x0",
        &[],
        "0.3333333333333333 * x0",
        Some(Rule::Fold),
    );
    // Overflow and NaN are never folded (policy constants are finite) ...
    check("cube(1e300) + x0", &[], "cube(1e300) + x0", None);
    check(
        "(1e300 * 1e300 - 1e300 * 1e300) * x0",
        &[],
        "(1e300 * 1e300 - 1e300 * 1e300) * x0",
        None,
    );
    // ... but 1e30 * 1e30 is finite in binary64 and +inf in binary32, which is what the
    // constant 1e60 rounds to in binary32: exact in both. Likewise 1e-60 underflows to +0.
    let big = format!("{:?} * x0", 1e30f64 * 1e30);
    check("1e30 * 1e30 * x0", &[], &big, Some(Rule::Fold));
    let tiny = format!("{:?} * x0", 1e-30f64 * 1e-30);
    check("1e-30 * 1e-30 * x0", &[], &tiny, Some(Rule::Fold));
    // -1e-30 * 1e-30 is -1e-60, whose f32 rounding (-0) is the f32 product (-0).
    let tiny = format!("{:?} + x0", -1e-30f64 * 1e-30);
    check("-1e-30 * 1e-30 + x0", &[], &tiny, Some(Rule::Fold));
    // A transcendental folds only where the f32 algorithm agrees with the f64 one rounded.
    for formula in [
        "sin(1.0) * x0",
        "ln(7.0) * x0",
        "cbrt(2.0) * x0",
        "logistic(0.3) * x0",
    ] {
        let mut dag = Dag::new();
        dag.input(0);
        dag.input(1);
        let f = parse_into(&mut dag, formula, &[]).unwrap();
        let p = policy_of(&dag, 2, &[vec![f]], &[]);
        let r = rewrite(&p);
        assert_same_on_boundaries(&p, &r.policy);
    }
    // A folded constant keeps its sign: -1 * 0 folds to -0.
    let mut dag = Dag::new();
    let x0 = dag.input(0);
    dag.input(1);
    let m1 = dag.constant(-1.0);
    let z = dag.constant(0.0);
    let nz = dag.binary(Op::Mul, m1, z);
    let f = dag.binary(Op::Sub, x0, nz);
    check_dag(&dag, f, &[], "x0 - -0.0", Some(Rule::Fold));
}

#[test]
fn rewritten_features_of_a_head_stay_distinct() {
    // x0 and min(x0, x0) are both features of one head: rewriting the second gives the
    // first. Merging their coefficients would change the summation, and a head lists
    // distinct nodes, so min(x0, x0) is kept.
    let mut dag = Dag::new();
    let x0 = dag.input(0);
    let x1 = dag.input(1);
    let m = dag.binary(Op::Min, x0, x0);
    let s = dag.unary(Op::Sin, x1);
    let ms = dag.binary(Op::Max, s, s);
    let a = dag.unary(Op::Abs, x1);
    let aa = dag.unary(Op::Abs, a);
    // Head 0 clashes twice; head 1 has the same features apart, so they do rewrite there.
    let p = policy_of(&dag, 2, &[vec![x0, m, ms, s, aa, a], vec![m, ms, aa]], &[]);
    let r = rewrite(&p);
    let q = &r.policy;
    let f = |h: usize| -> Vec<String> {
        q.heads()[h]
            .iter()
            .map(|&(id, _)| to_infix(q.dag(), id, VarNames::Indexed))
            .collect()
    };
    assert_eq!(
        f(0),
        [
            "x0",
            "min(x0, x0)",
            "max(sin(x1), sin(x1))",
            "sin(x1)",
            "abs(abs(x1))",
            "abs(x1)"
        ]
    );
    assert_eq!(f(1), ["x0", "sin(x1)", "abs(x1)"]);
    assert_eq!(r.stats.kept, 3);
    // The rules count where they shaped a feature that shipped: head 1's.
    let applied: Vec<String> = r
        .stats
        .applied
        .iter()
        .map(|(q, n)| format!("{q} ×{n}"))
        .collect();
    assert_eq!(
        applied,
        [
            "min(x, x) → x ×1",
            "max(x, x) → x ×1",
            "abs(abs(x)) → abs(x) ×1"
        ]
    );
    assert_same_on_boundaries(&p, q);
    assert_eq!(rewrite(q).policy, *q);
}

#[test]
fn inputs_keep_their_places_and_heads_their_order() {
    let mut dag = Dag::new();
    for k in 0..3 {
        dag.input(k);
    }
    let f = parse_into(&mut dag, "max(x2, x2) + -x1", &[]).unwrap();
    let g = parse_into(&mut dag, "abs(-x2)", &[]).unwrap();
    let p = policy_of(&dag, 3, &[vec![g, f], vec![], vec![f]], &[Op::Sub]);
    let r = rewrite(&p);
    let q = r.policy.policy();
    assert_eq!(
        &q.nodes[..3],
        &[Node::Input(0), Node::Input(1), Node::Input(2)]
    );
    let text: Vec<String> = r
        .policy
        .heads()
        .iter()
        .flatten()
        .map(|&(id, _)| r.policy.formula(id))
        .collect();
    assert_eq!(text, ["abs(x2)", "x2 - x1", "x2 - x1"]);
    assert_eq!(
        q.operators,
        p.policy().operators,
        "the operator set is kept"
    );
    assert_eq!((r.stats.nodes_before, r.stats.nodes_after), (7, 4));
    assert_eq!(r.stats.removed(), 3);
    assert_eq!(r.stats.total(), 3);
    assert_eq!(
        r.stats.to_string(),
        "max(x, x) → x ×1, abs(-x) → abs(x) ×1, x + -y → x - y ×1; 3 nodes removed (7 → 4 \
         in use)"
    );
    let none = rewrite(&r.policy);
    assert_eq!(none.stats.to_string(), "none applied (4 nodes in use)");
}

// --- random DAGs -------------------------------------------------------------------------

/// Constants the random DAGs draw from (finite, as policy constants are).
const CONSTS: &[f64] = &[
    0.0,
    -0.0,
    1.0,
    -1.0,
    2.0,
    0.5,
    3.0,
    1e-7,
    -9.9e-7,
    9.99999999e-7,
    1e300,
    -1e300,
    1e30,
    1e-30,
    16777217.0,
    0.1,
    5e-324,
    7.0,
];

/// Operators weighted towards the rules' patterns.
const OPS: &[Op] = &[
    Op::Neg,
    Op::Neg,
    Op::Abs,
    Op::Abs,
    Op::Square,
    Op::Square,
    Op::Min,
    Op::Max,
    Op::Mul,
    Op::Mul,
    Op::Add,
    Op::Sub,
    Op::Div,
    Op::Mod,
    Op::SqrtAbs,
    Op::Ln,
    Op::Log2,
    Op::Log10,
    Op::Cube,
    Op::Cbrt,
    Op::Sin,
    Op::Cos,
    Op::Logistic,
];

/// One random node: a constant (`kind` 0) or an operator over earlier nodes (recent ones
/// more likely; both arguments the same node a third of the time).
type NodeSpec = (u8, u8, u16, u16, u8);

fn random_policy(specs: &[NodeSpec], heads: &[Vec<u16>], extra: &[bool; 4]) -> Option<ValidPolicy> {
    let mut dag = Dag::new();
    let mut ids: Vec<NodeId> = (0..3).map(|k| dag.input(k)).collect();
    for &(kind, op, a, b, c) in specs {
        let pick = |r: u16| {
            let n = ids.len();
            if r % 2 == 0 {
                ids[n - 1 - (r as usize / 2) % n.min(4)]
            } else {
                ids[r as usize % n]
            }
        };
        let id = if kind % 6 == 0 {
            dag.constant(CONSTS[c as usize % CONSTS.len()])
        } else {
            let op = OPS[op as usize % OPS.len()];
            let x = pick(a);
            let y = if kind % 3 == 1 { x } else { pick(b) };
            if op.arity() == 1 {
                dag.unary(op, x)
            } else {
                dag.binary(op, x, y)
            }
        };
        ids.push(id);
    }
    let heads: Vec<Vec<NodeId>> = heads
        .iter()
        .map(|h| {
            let mut f: Vec<NodeId> = h.iter().map(|&i| ids[i as usize % ids.len()]).collect();
            let mut seen = std::collections::HashSet::new();
            f.retain(|id| seen.insert(*id));
            f
        })
        .collect();
    let more: Vec<Op> = [Op::Add, Op::Sub, Op::Square, Op::Cube]
        .into_iter()
        .zip(extra)
        .filter_map(|(op, &on)| on.then_some(op))
        .collect();
    let mut operators: Vec<Op> = dag.nodes().iter().filter_map(Node::op).collect();
    operators.extend(more);
    operators.sort();
    operators.dedup();
    Policy {
        format_version: FORMAT_VERSION,
        env: "none".into(),
        observations: (0..3).map(|k| format!("x{k}")).collect(),
        actions: (0..heads.len()).map(|a| format!("a{a}")).collect(),
        operators,
        nodes: dag.nodes().to_vec(),
        heads: heads
            .iter()
            .enumerate()
            .map(|(a, h)| Head {
                intercept: a as f64 * 0.25 - 0.5,
                features: h.iter().map(|id| id.index() as u32).collect(),
                coefficients: (0..h.len()).map(|i| 1.0 - i as f64 * 0.375).collect(),
            })
            .collect(),
        form: Default::default(),
        provenance: Provenance::default(),
    }
    .validate()
    .ok()
}

fn value64() -> impl Strategy<Value = f64> {
    prop_oneof![
        prop::sample::select(B64.to_vec()),
        any::<f64>(),
        -10.0..10.0f64,
    ]
}

fn value32() -> impl Strategy<Value = f32> {
    prop_oneof![
        prop::sample::select(B32.to_vec()),
        any::<f32>(),
        -10.0..10.0f32,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, .. ProptestConfig::default() })]

    #[test]
    fn random_dags_compute_the_same_bits(
        specs in prop::collection::vec(any::<NodeSpec>(), 1..40),
        heads in prop::collection::vec(prop::collection::vec(any::<u16>(), 0..8), 1..4),
        extra in any::<[bool; 4]>(),
        rows64 in prop::collection::vec(prop::collection::vec(value64(), 3), 12),
        rows32 in prop::collection::vec(prop::collection::vec(value32(), 3), 12),
    ) {
        let Some(p) = random_policy(&specs, &heads, &extra) else {
            return Err(TestCaseError::reject("too large"));
        };
        let r = rewrite(&p);
        let q = &r.policy;
        prop_assert_eq!(q.policy().operators.clone(), p.policy().operators.clone());
        prop_assert!(r.stats.nodes_after <= r.stats.nodes_before, "{}", r.stats);
        for (r64, r32) in rows64.iter().zip(&rows32) {
            assert_same_at(&p, q, r64, r32);
            let rounded: Vec<f32> = r64.iter().map(|&x| x as f32).collect();
            assert_same_at(&p, q, r64, &rounded);
            let widened: Vec<f64> = r32.iter().map(|&x| f64::from(x)).collect();
            assert_same_at(&p, q, &widened, r32);
        }
        // Rewriting again changes nothing.
        let again = rewrite(q);
        prop_assert_eq!(&again.policy, q);
        prop_assert!(again.stats.applied.is_empty(), "{}", again.stats);
    }
}

/// The random DAGs do exercise the rules (a guard for the generator above).
#[test]
fn random_dags_reach_every_rule() {
    let mut seen = std::collections::BTreeSet::new();
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = move || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    for _ in 0..3000 {
        let specs: Vec<NodeSpec> = (0..1 + next() % 30)
            .map(|_| {
                let r = next();
                (
                    r as u8,
                    (r >> 8) as u8,
                    (r >> 16) as u16,
                    (r >> 32) as u16,
                    (r >> 48) as u8,
                )
            })
            .collect();
        let heads = vec![(0..next() % 8).map(|_| next() as u16).collect::<Vec<_>>(); 2];
        let e = next();
        let extra = [e & 1 != 0, e & 2 != 0, e & 4 != 0, e & 8 != 0];
        if let Some(p) = random_policy(&specs, &heads, &extra) {
            for (rule, _) in rewrite(&p).stats.applied {
                seen.insert(rule.to_string());
            }
        }
    }
    for rule in [
        "min(x, x) → x",
        "max(x, x) → x",
        "-(-x) → x",
        "abs(-x) → abs(x)",
        "square(abs(x)) → square(x)",
        "abs(square(x)) → square(x)",
        "-x * -y → x * y",
        "x * x → square(x)",
        "square(x) * x → cube(x)",
        "x * 1 → x",
        "x / 1 → x",
        "x / c → x (|c| < 1e-6)",
        "x + -0 → x",
        "x - 0 → x",
        "x + -y → x - y",
        "-x + y → y - x",
        "x - -y → x + y",
        "constant folding",
    ] {
        assert!(seen.contains(rule), "{rule} never applied; seen: {seen:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, .. ProptestConfig::default() })]

    /// The lockstep evaluation (`scores_rows`, node by node over a batch of rows) gives every
    /// row the bits of the one-row interpreter, whatever the batch, infinities included and
    /// NaN as NaN; `act_rows` picks `act`'s action.
    #[test]
    fn batched_rows_get_the_bits_of_one_row(
        specs in prop::collection::vec(any::<NodeSpec>(), 1..40),
        heads in prop::collection::vec(prop::collection::vec(any::<u16>(), 0..8), 1..4),
        rows in prop::collection::vec(prop::collection::vec(value64(), 3), 1..13),
        split in 0usize..13,
    ) {
        let Some(p) = random_policy(&specs, &heads, &[false; 4]) else {
            return Err(TestCaseError::reject("too large"));
        };
        let k = p.n_actions();
        // Two batches of different sizes, so the per-thread scratch is reused and resized.
        let cut = split.min(rows.len());
        for batch in [&rows[..cut], &rows[cut..], &rows[..]] {
            let flat: Vec<f64> = batch.iter().flatten().copied().collect();
            let mut scores = vec![0.0; batch.len() * k];
            p.scores_rows(&flat, &mut scores);
            let mut actions = vec![usize::MAX; batch.len()];
            p.act_rows(&flat, &mut actions);
            for (r, row) in batch.iter().enumerate() {
                // A NaN's sign and payload are not specified by Rust (a vectorised product
                // may take either operand's): any NaN is the same score to argmax and to
                // a command's clip.
                let bits = |x: &f64| if x.is_nan() { f64::NAN.to_bits() } else { x.to_bits() };
                let want: Vec<u64> = p.scores(row).iter().map(bits).collect();
                let got: Vec<u64> = scores[r * k..][..k].iter().map(bits).collect();
                prop_assert_eq!(got, want, "row {:?}", row);
                prop_assert_eq!(actions[r], p.act(row));
            }
        }
    }
}
