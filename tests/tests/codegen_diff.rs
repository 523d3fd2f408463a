//! Differential testing of the three backends, with the interpreter as the oracle (as
//! cranelift's filetests run the same assertions through its interpreter and native code).
//!
//! A property test draws random DAGs over all 19 operators, with constants spanning tiny,
//! huge and ±0 values and observations at the protected boundaries (0, ±1e-6 and their
//! floating-point neighbours, huge values, ±inf, NaN), generates Rust, C and Python for each,
//! and demands bit-identical scores and identical actions on every row.
//!
//! Each proptest case is a batch of [`BATCH`] policies, compiled with one gcc call, one rustc
//! call and run in one Python process. CI runs 3 batches (300 policies); a longer run:
//!
//! ```text
//! PROPTEST_CASES=50 cargo test -p efs-tests --test codegen_diff   # 5000 policies
//! ```
//!
//! A failure names the policy (as JSON) and the observation. Shrinking is off by default
//! (every step recompiles a batch); `PROPTEST_MAX_SHRINK_ITERS=N` turns it on.

use std::path::Path;

use efs_core::dag::{Dag, NodeId};
use efs_core::ops::Op;
use efs_core::policy::{FORMAT_VERSION, Head, Policy, ValidPolicy};
use efs_tests::boundary_values;
use efs_tests::toolchain::{Batch, fresh_dir};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};

/// Policies per proptest case.
const BATCH: usize = 100;

/// Observation rows drawn per policy (every boundary value broadcast is added to them).
const ROWS: usize = 8;

/// One node of a random DAG; argument indices are taken modulo the nodes built so far.
#[derive(Debug, Clone)]
enum NodeSpec {
    Input(usize),
    Const(f64),
    Op(Op, usize, usize),
}

#[derive(Debug, Clone)]
struct Spec {
    n_obs: usize,
    n_actions: usize,
    nodes: Vec<NodeSpec>,
    /// Intercept and (feature index, coefficient) terms, for up to 4 actions.
    heads: Vec<(f64, Vec<(usize, f64)>)>,
    rows: Vec<Vec<f64>>,
}

fn finite_boundaries() -> Vec<f64> {
    let mut v: Vec<f64> = boundary_values()
        .into_iter()
        .filter(|x| x.is_finite())
        .collect();
    v.push(-0.0);
    v
}

fn constant() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => prop::sample::select(finite_boundaries()),
        3 => -10.0..10.0f64,
        1 => any::<f64>().prop_filter("finite", |x| x.is_finite()),
    ]
}

fn observation() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => prop::sample::select(boundary_values()),
        3 => -10.0..10.0f64,
        1 => any::<f64>(),
    ]
}

fn node() -> impl Strategy<Value = NodeSpec> {
    prop_oneof![
        1 => (0..4usize).prop_map(NodeSpec::Input),
        1 => constant().prop_map(NodeSpec::Const),
        6 => (prop::sample::select(Op::ALL.to_vec()), any::<usize>(), any::<usize>())
            .prop_map(|(op, a, b)| NodeSpec::Op(op, a, b)),
    ]
}

fn spec() -> impl Strategy<Value = Spec> {
    // Signed zeros only show in a score when the sum starts at -0.0: make that common.
    let intercept = prop_oneof![1 => Just(-0.0), 1 => Just(0.0), 4 => constant()];
    let head = (
        intercept,
        prop::collection::vec((any::<usize>(), constant()), 0..5),
    );
    (
        1..=4usize,
        1..=4usize,
        prop::collection::vec(node(), 1..24),
        prop::collection::vec(head, 4),
        prop::collection::vec(prop::collection::vec(observation(), 4), ROWS),
    )
        .prop_map(|(n_obs, n_actions, nodes, heads, rows)| Spec {
            n_obs,
            n_actions,
            nodes,
            heads,
            rows,
        })
}

/// The policy a spec describes (every operator allowed), or `None` if it is invalid (a
/// feature too large to print, say).
fn build(spec: &Spec) -> Option<ValidPolicy> {
    let mut dag = Dag::new();
    for k in 0..spec.n_obs {
        dag.input(k);
    }
    for n in &spec.nodes {
        let len = dag.len();
        let id = |i: usize| NodeId::from_index(i % len);
        match *n {
            NodeSpec::Input(k) => {
                dag.input(k % spec.n_obs);
            }
            NodeSpec::Const(c) => {
                dag.constant(c);
            }
            NodeSpec::Op(op, a, b) => {
                let (a, b) = (id(a), id(b));
                // Keep tree sizes printable (sharing can double them at every level).
                if dag.size(a).saturating_add(dag.size(b)) > 4096 {
                    continue;
                }
                if op.arity() == 1 {
                    dag.unary(op, a);
                } else {
                    dag.binary(op, a, b);
                }
            }
        }
    }
    let len = dag.len();
    let heads = spec.heads[..spec.n_actions]
        .iter()
        .map(|(intercept, terms)| {
            let mut features = Vec::new();
            let mut coefficients = Vec::new();
            for &(f, c) in terms {
                // Prefer the later, larger nodes as features.
                let f = (len - 1 - f % len) as u32;
                if !features.contains(&f) {
                    features.push(f);
                    coefficients.push(c);
                }
            }
            Head {
                intercept: *intercept,
                features,
                coefficients,
            }
        })
        .collect();
    Policy {
        format_version: FORMAT_VERSION,
        env: "none".into(),
        observations: (0..spec.n_obs).map(|k| format!("x{k}")).collect(),
        actions: (0..spec.n_actions).map(|a| format!("a{a}")).collect(),
        operators: Op::ALL.to_vec(),
        nodes: dag.nodes().to_vec(),
        heads,
        form: Default::default(),
        provenance: Default::default(),
    }
    .validate()
    .ok()
}

/// The first line where a backend's output differs, with the policy and the observation.
fn compare(what: &str, got: &str, want: &str, batch: &Batch<'_>) -> Result<(), TestCaseError> {
    if got == want {
        return Ok(());
    }
    let n = got
        .lines()
        .zip(want.lines())
        .position(|(g, w)| g != w)
        .unwrap_or_else(|| got.lines().count().min(want.lines().count()));
    let (i, obs) = batch.rows.get(n).cloned().unwrap_or_default();
    Err(TestCaseError::fail(format!(
        "{what} differs from the interpreter for policy p{i} at observation {obs:?}:\n  got  {}\n  want {}\n{}",
        got.lines().nth(n).unwrap_or("(nothing)"),
        want.lines().nth(n).unwrap_or("(nothing)"),
        batch.policies[i].to_json()
    )))
}

#[test]
fn generated_code_agrees_with_the_interpreter() {
    let mut config = Config::default();
    if std::env::var_os("PROPTEST_CASES").is_none() {
        config.cases = 3;
    }
    if std::env::var_os("PROPTEST_MAX_SHRINK_ITERS").is_none() {
        config.max_shrink_iters = 0;
    }
    let base = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let mut runner = TestRunner::new(config);
    let batch_no = std::cell::Cell::new(0);
    let ops_seen = std::cell::RefCell::new([false; Op::ALL.len()]);
    let result = runner.run(&prop::collection::vec(spec(), BATCH), |specs| {
        batch_no.set(batch_no.get() + 1);
        let mut policies = Vec::new();
        let mut rows = Vec::new();
        for s in &specs {
            let Some(p) = build(s) else { continue };
            let i = policies.len();
            for &id in p.live_nodes() {
                if let Some(op) = p.dag().node(id).op() {
                    ops_seen.borrow_mut()[op.index()] = true;
                }
            }
            for r in &s.rows {
                rows.push((i, r[..s.n_obs].to_vec()));
            }
            for v in boundary_values() {
                rows.push((i, vec![v; s.n_obs]));
            }
            policies.push(p);
        }
        let batch = Batch {
            policies: &policies,
            rows: &rows,
        };
        let want = batch.expected();
        let dir = |lang: &str| fresh_dir(base, &format!("diff-{}-{lang}", batch_no.get()));
        compare("C", &batch.run_c(&dir("c")), &want, &batch)?;
        compare("Python", &batch.run_python(&dir("py")), &want, &batch)?;
        compare("Rust", &batch.run_rust(&dir("rs")), &want, &batch)?;
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let missing: Vec<&str> = Op::ALL
        .into_iter()
        .filter(|op| !ops_seen.borrow()[op.index()])
        .map(Op::name)
        .collect();
    assert!(missing.is_empty(), "operators never exercised: {missing:?}");
}
