//! The baselines against scikit-learn: CART trees node for node, KNN predictions and
//! neighbours, linear coefficients; the k-d tree against brute force; degenerate data and
//! errors; a CartPole end-to-end run.
//!
//! The `const` tables at the bottom were recorded by `tests/reference/sklearn_baselines.py`
//! (scikit-learn 1.9.1); CI does not need Python.

use efs_core::baselines::knn::{KdTree, Knn};
use efs_core::baselines::tree::{LEAF, RegressionTree, TreeImitator};
use efs_core::baselines::{self, Imitator, Method, imitation_mse, indicator};
use efs_core::efs::{EfsError, PolicyMeta, Recording, job_rng};
use efs_core::env;
use rand::Rng;

/// Behaviour data from row-major observations (one episode per 10 rows).
fn data<const D: usize>(x: &[[f64; D]], actions: &[u32], n_actions: usize) -> Recording {
    Recording {
        columns: (0..D).map(|k| x.iter().map(|r| r[k]).collect()).collect(),
        actions: actions.to_vec(),
        episodes: (0..actions.len() as u32).map(|i| i / 10).collect(),
        n_actions,
        commands: None,
    }
}

fn meta(n_obs: usize, n_actions: usize) -> PolicyMeta {
    PolicyMeta {
        env: "none".into(),
        observations: (0..n_obs).map(|k| format!("x{k}")).collect(),
        actions: (0..n_actions).map(|a| format!("a{a}")).collect(),
        operators: Vec::new(),
        provenance: Default::default(),
    }
}

fn columns<const D: usize>(x: &[[f64; D]]) -> Vec<Vec<f64>> {
    (0..D).map(|k| x.iter().map(|r| r[k]).collect()).collect()
}

fn slices(cols: &[Vec<f64>]) -> Vec<&[f64]> {
    cols.iter().map(Vec::as_slice).collect()
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300) || a == b
}

struct SkTree<'a> {
    shape: [usize; 3],
    left: &'a [i64],
    right: &'a [i64],
    feature: &'a [i64],
    threshold: &'a [f64],
    value: &'a [f64],
    impurity: &'a [f64],
    pred: &'a [f64],
    pred_nan0: &'a [f64],
}

fn check_tree(name: &str, t: &RegressionTree, sk: &SkTree<'_>) {
    assert_eq!(
        [t.node_count(), t.depth(), t.n_leaves()],
        sk.shape,
        "{name}: node count, depth, leaves"
    );
    for (i, n) in t.nodes().iter().enumerate() {
        let child = |c: u32| if c == LEAF { -1 } else { i64::from(c) };
        assert_eq!(child(n.left), sk.left[i], "{name} node {i}: left");
        assert_eq!(child(n.right), sk.right[i], "{name} node {i}: right");
        if !n.is_leaf() {
            assert_eq!(
                i64::from(n.feature),
                sk.feature[i],
                "{name} node {i}: feature"
            );
            assert_eq!(
                n.threshold.to_bits(),
                sk.threshold[i].to_bits(),
                "{name} node {i}: threshold {} vs {}",
                n.threshold,
                sk.threshold[i]
            );
        }
        // Integer targets: every sum is exact, so the means are scikit-learn's bits.
        assert_eq!(n.value, sk.value[i], "{name} node {i}: value");
        assert!(
            close(n.impurity, sk.impurity[i], 1e-12),
            "{name} node {i}: impurity {} vs {}",
            n.impurity,
            sk.impurity[i]
        );
    }
    for (q, &want) in TREE_QUERIES.iter().zip(sk.pred) {
        assert_eq!(t.predict(q), want, "{name}: prediction at {q:?}");
    }
    for (q, &want) in TREE_QUERIES.iter().zip(sk.pred_nan0) {
        let mut q = *q;
        q[0] = f64::NAN;
        assert_eq!(t.predict(&q), want, "{name}: prediction at {q:?}");
    }
}

/// The recorded scikit-learn tree of one target.
macro_rules! sk_tree {
    (A0) => {
        SkTree {
            shape: TREE_A0_SHAPE,
            left: &TREE_A0_LEFT,
            right: &TREE_A0_RIGHT,
            feature: &TREE_A0_FEATURE,
            threshold: &TREE_A0_THRESHOLD,
            value: &TREE_A0_VALUE,
            impurity: &TREE_A0_IMPURITY,
            pred: &TREE_A0_PRED,
            pred_nan0: &TREE_A0_PRED_NAN0,
        }
    };
    (A1) => {
        SkTree {
            shape: TREE_A1_SHAPE,
            left: &TREE_A1_LEFT,
            right: &TREE_A1_RIGHT,
            feature: &TREE_A1_FEATURE,
            threshold: &TREE_A1_THRESHOLD,
            value: &TREE_A1_VALUE,
            impurity: &TREE_A1_IMPURITY,
            pred: &TREE_A1_PRED,
            pred_nan0: &TREE_A1_PRED_NAN0,
        }
    };
    (A2) => {
        SkTree {
            shape: TREE_A2_SHAPE,
            left: &TREE_A2_LEFT,
            right: &TREE_A2_RIGHT,
            feature: &TREE_A2_FEATURE,
            threshold: &TREE_A2_THRESHOLD,
            value: &TREE_A2_VALUE,
            impurity: &TREE_A2_IMPURITY,
            pred: &TREE_A2_PRED,
            pred_nan0: &TREE_A2_PRED_NAN0,
        }
    };
    (Y) => {
        SkTree {
            shape: TREE_Y_SHAPE,
            left: &TREE_Y_LEFT,
            right: &TREE_Y_RIGHT,
            feature: &TREE_Y_FEATURE,
            threshold: &TREE_Y_THRESHOLD,
            value: &TREE_Y_VALUE,
            impurity: &TREE_Y_IMPURITY,
            pred: &TREE_Y_PRED,
            pred_nan0: &TREE_Y_PRED_NAN0,
        }
    };
}

#[test]
fn tree_matches_sklearn_node_for_node() {
    let cols = columns(&TREE_X);
    let x = slices(&cols);
    let refs = [sk_tree!(A0), sk_tree!(A1), sk_tree!(A2)];
    for (a, sk) in refs.iter().enumerate() {
        let t = RegressionTree::fit(&x, &indicator(&TREE_ACTIONS, a)).unwrap();
        check_tree(&format!("action {a}"), &t, sk);
    }
    let t = RegressionTree::fit(&x, &TREE_Y).unwrap();
    check_tree("integer target", &t, &sk_tree!(Y));
    // The imitator holds the same three trees.
    let rec = data(&TREE_X, &TREE_ACTIONS, 3);
    let imitator = TreeImitator::fit(&rec.samples()).unwrap();
    let mut scores = [0.0; 3];
    for (i, q) in TREE_QUERIES.iter().enumerate() {
        imitator.scores_into(q, &mut scores);
        assert_eq!(scores, [refs[0].pred[i], refs[1].pred[i], refs[2].pred[i]]);
    }
}

#[test]
fn tree_uses_float32_features_and_the_feature_threshold() {
    // 0.1 and 0.1 + 1e-12 are one float32; 1.0 and 1.0000001 are adjacent float32 values,
    // which FEATURE_THRESHOLD (in float32 arithmetic) merges; 3.0 and 3.0000005 are not merged.
    let y = [0.0, 1.0, 0.0, 1.0, 0.0, 1.0];
    for (x, nodes) in [
        ([0.1, 0.1 + 1e-12, 0.1, 0.1 + 1e-12, 0.1, 0.1 + 1e-12], 1),
        ([1.0, 1.0000001, 1.0, 1.0000001, 1.0, 1.0000001], 1),
        ([3.0, 3.0000005, 3.0, 3.0000005, 3.0, 3.0000005], 3),
    ] {
        let t = RegressionTree::fit(&[&x], &y).unwrap();
        assert_eq!(t.node_count(), nodes, "{x:?}");
    }
    let t =
        RegressionTree::fit(&[&[3.0, 3.0000005, 3.0, 3.0000005]], &[0.0, 1.0, 0.0, 1.0]).unwrap();
    let want = f64::from(3.0f32) / 2.0 + f64::from(3.0000005f32) / 2.0;
    assert_eq!(t.nodes()[0].threshold, want);
    // Prediction rounds the observation to float32 too: 3.0000001 is 3.0 as a float32.
    assert_eq!(t.predict(&[3.0000001]), 0.0);
    assert_eq!(t.predict(&[3.0000004]), 1.0);
}

#[test]
fn tree_makes_splits_that_do_not_reduce_the_impurity() {
    let t = RegressionTree::fit(&[&[0.0, 0.0, 1.0, 1.0]], &[0.0, 1.0, 0.0, 1.0]).unwrap();
    assert_eq!([t.node_count(), t.depth(), t.n_leaves()], ZERO_GAIN_SHAPE);
    assert_eq!(t.predict(&[0.0]), 0.5);
}

#[test]
fn tree_training_predictions_match_sklearn_with_ties_between_features() {
    let rec = data(&WIDE_X, &WIDE_ACTIONS, 3);
    let t = TreeImitator::fit(&rec.samples()).unwrap();
    let mut scores = [0.0; 3];
    for (row, want) in WIDE_X.iter().zip(&WIDE_TRAIN_PRED) {
        t.scores_into(row, &mut scores);
        assert_eq!(&scores, want, "row {row:?}");
    }
    // The constant column (3) is never split on.
    for tree in t.trees() {
        assert!(tree.nodes().iter().all(|n| n.is_leaf() || n.feature != 3));
    }
}

#[test]
fn tree_tie_rule_first_feature_then_lowest_threshold() {
    // Columns 0 and 1 are the same: column 0 wins every tie.
    let x = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0];
    let y = [0.0, 1.0, 0.0, 0.0, 1.0, 1.0];
    let t = RegressionTree::fit(&[&x, &x], &y).unwrap();
    assert!(t.nodes().iter().all(|n| n.is_leaf() || n.feature == 0));
    let t = RegressionTree::fit(&[&[0.0; 6], &x, &x], &y).unwrap();
    assert!(t.nodes().iter().all(|n| n.is_leaf() || n.feature == 1));
    // y = (0, 1, 1, 0): the splits after row 0 and after row 2 are equally good; the lower
    // threshold wins.
    let t = RegressionTree::fit(&[&[0.0, 1.0, 2.0, 3.0]], &[0.0, 1.0, 1.0, 0.0]).unwrap();
    assert_eq!(t.nodes()[0].threshold, 0.5);
    assert_eq!(t.nodes()[1].n_samples, 1);
}

#[test]
fn tree_reports_its_shape() {
    // x = 0..8, y = bit 2 of x: one split at 3.5; then pure leaves.
    let x: Vec<f64> = (0..8).map(f64::from).collect();
    let y: Vec<f64> = (0..8).map(|i| f64::from(u8::from(i >= 4))).collect();
    let t = RegressionTree::fit(&[&x], &y).unwrap();
    assert_eq!((t.node_count(), t.depth(), t.n_leaves()), (3, 1, 2));
    assert_eq!(t.leaf_depth_sum(), 2);
    assert_eq!(t.nodes()[0].threshold, 3.5);
    // y = x mod 2: every split peels off one row (the lowest of equally good thresholds).
    let y: Vec<f64> = (0..8).map(|i| f64::from(i % 2)).collect();
    let t = RegressionTree::fit(&[&x], &y).unwrap();
    assert_eq!([t.node_count(), t.depth(), t.n_leaves()], PEEL_SHAPE);
    for (n, &want) in t.nodes().iter().zip(&PEEL_THRESHOLD) {
        assert_eq!(if n.is_leaf() { -2.0 } else { n.threshold }, want);
    }
    assert_eq!(t.leaf_depth_sum(), 1 + 2 + 3 + 4 + 5 + 6 + 7 + 7);
    assert_eq!(t.node_depths()[0], 0);
}

#[test]
fn knn_matches_sklearn() {
    let rec = data(&KNN_X, &KNN_ACTIONS, 3);
    let knn = Knn::fit(&rec.samples(), 5).unwrap();
    let mut scores = [0.0; 3];
    for (i, q) in KNN_QUERIES.iter().enumerate() {
        knn.scores_into(q, &mut scores);
        assert_eq!(scores, KNN_PRED[i], "query {i}");
        let near = knn.tree().nearest(q, 5);
        let rows: Vec<u32> = near.iter().map(|n| n.1).collect();
        assert_eq!(rows, KNN_NEIGHBOURS[i], "query {i}");
        for (n, &d) in near.iter().zip(&KNN_DIST[i]) {
            assert!(
                close(n.0.sqrt(), d, 1e-12),
                "query {i}: {} vs {d}",
                n.0.sqrt()
            );
        }
        assert_eq!(knn.act(q), efs_core::ops::argmax(&KNN_PRED[i]));
    }
}

fn brute(cols: &[Vec<f64>], q: &[f64], k: usize) -> Vec<(f64, u32)> {
    let n = cols[0].len();
    let mut all: Vec<(f64, u32)> = (0..n)
        .map(|i| {
            let mut s = 0.0;
            for (d, c) in cols.iter().enumerate() {
                let diff = q[d] - c[i];
                s += diff * diff;
            }
            (s, i as u32)
        })
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    all.truncate(k);
    all
}

#[test]
fn kd_tree_is_exact_with_ties_to_the_lower_row() {
    // Points on a coarse grid (many duplicates and equal distances) and continuous points.
    let mut rng = job_rng(7, 1);
    for (n, dim, grid) in [
        (3000, 2, true),
        (2000, 4, true),
        (1500, 3, false),
        (40, 1, true),
    ] {
        let cols: Vec<Vec<f64>> = (0..dim)
            .map(|_| {
                (0..n)
                    .map(|_| {
                        if grid {
                            f64::from(rng.random_range(0..6u8))
                        } else {
                            rng.random_range(-1.0..1.0)
                        }
                    })
                    .collect()
            })
            .collect();
        let tree = KdTree::build(&slices(&cols)).unwrap();
        for _ in 0..200 {
            let q: Vec<f64> = (0..dim)
                .map(|_| {
                    if grid {
                        f64::from(rng.random_range(0..12u8)) / 2.0 - 0.5
                    } else {
                        rng.random_range(-1.2..1.2)
                    }
                })
                .collect();
            for k in [1, 5, 17] {
                assert_eq!(
                    tree.nearest(&q, k),
                    brute(&cols, &q, k),
                    "n={n} q={q:?} k={k}"
                );
            }
        }
    }
    // All rows at one point: the first k rows are the neighbours.
    let same = vec![vec![1.5; 50], vec![-2.0; 50]];
    let tree = KdTree::build(&slices(&same)).unwrap();
    let rows: Vec<u32> = tree.nearest(&[0.0, 0.0], 5).iter().map(|n| n.1).collect();
    assert_eq!(rows, [0, 1, 2, 3, 4]);
    assert!(tree.nearest(&[f64::NAN, 0.0], 5).is_empty());
    assert_eq!(tree.nearest(&[0.0, 0.0], 100).len(), 50);
}

#[test]
fn linear_matches_sklearn() {
    let rec = data(&LIN_X, &LIN_ACTIONS, 3);
    let fitted = baselines::linear::fit(&rec.samples(), &meta(4, 3)).unwrap();
    let p = &fitted.policy;
    for (a, want) in LIN_COEF.iter().enumerate() {
        let mut got = [p.intercept(a), 0.0, 0.0, 0.0, 0.0];
        for &(id, c) in &p.heads()[a] {
            got[1 + id.index()] = c;
        }
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g - w).abs() <= 1e-12 * w.abs().max(1.0),
                "action {a}: {got:?} vs {want:?}"
            );
        }
        // The constant column is dropped (coefficient 0 in both).
        assert_eq!(got[4], 0.0);
    }
    assert!(
        close(fitted.mse, LIN_MSE, 1e-12),
        "{} vs {LIN_MSE}",
        fitted.mse
    );
    let mse = imitation_mse(p, &rec.samples()).unwrap();
    assert!(close(mse, LIN_MSE, 1e-12), "{mse} vs {LIN_MSE}");
    // Through the common constructor: the same policy.
    let boxed = baselines::fit(Method::Linear, &rec.samples(), &meta(4, 3)).unwrap();
    assert_eq!(boxed.policy(), Some(p));
}

#[test]
fn single_action_and_constant_data() {
    // Only action 1 of 2 occurs.
    let x = [
        [0.0, 1.0],
        [1.0, 3.0],
        [2.0, 2.0],
        [3.0, 0.0],
        [4.0, 7.0],
        [5.0, 1.0],
    ];
    let rec = data(&x, &[1; 6], 2);
    let m = meta(2, 2);
    for method in Method::ALL {
        let model = baselines::fit(method, &rec.samples(), &m).unwrap();
        let mut s = [9.0; 2];
        model.scores_into(&[2.5, 2.5], &mut s);
        // Exact for the tree and KNN; least squares (QR) is exact up to rounding.
        assert!(
            s[0].abs() < 1e-14 && (s[1] - 1.0).abs() < 1e-14,
            "{method}: {s:?}"
        );
        assert_eq!(model.act(&[2.5, 2.5]), 1, "{method}");
        assert!(imitation_mse(model.as_ref(), &rec.samples()).unwrap() < 1e-28);
    }
    let trees = TreeImitator::fit(&rec.samples()).unwrap();
    assert!(trees.trees().iter().all(|t| t.node_count() == 1));
    // One action in all.
    let rec1 = data(&x, &[0; 6], 1);
    for method in Method::ALL {
        let model = baselines::fit(method, &rec1.samples(), &meta(2, 1)).unwrap();
        assert_eq!(model.act(&[0.0, 0.0]), 0);
    }
    // Every observation the same: the tree is one leaf, the linear model its intercept, the
    // neighbours the first five rows.
    let flat = [[2.0, -1.0]; 8];
    let acts = [1, 0, 1, 1, 0, 0, 0, 0];
    let rec = data(&flat, &acts, 2);
    let tree = TreeImitator::fit(&rec.samples()).unwrap();
    assert_eq!(tree.trees()[1].node_count(), 1);
    assert_eq!(tree.trees()[1].nodes()[0].value, 3.0 / 8.0);
    let lin = baselines::linear::fit(&rec.samples(), &m).unwrap();
    assert!(close(lin.policy.intercept(1), 3.0 / 8.0, 1e-14));
    assert!(lin.policy.heads().iter().all(Vec::is_empty));
    let knn = Knn::fit(&rec.samples(), 5).unwrap();
    let mut s = [0.0; 2];
    knn.scores_into(&[0.0, 0.0], &mut s);
    assert_eq!(s, [2.0 / 5.0, 3.0 / 5.0]);
    // Ties between actions go to the lower index: 3 actions, neighbours vote 2-2-1.
    let line = [[0.0], [1.0], [2.0], [3.0], [4.0], [50.0]];
    let rec = data(&line, &[2, 1, 1, 2, 0, 0], 3);
    let knn = Knn::fit(&rec.samples(), 5).unwrap();
    knn.scores_into(&[2.0], &mut [0.0; 3]);
    assert_eq!(knn.act(&[2.0]), 1);
    let mut s = [0.0; 3];
    knn.scores_into(&[f64::NAN], &mut s);
    assert!(s.iter().all(|v| v.is_nan()));
    assert_eq!(knn.act(&[f64::NAN]), 0);
}

#[test]
fn unusable_data_is_an_error() {
    let x = [
        [0.0, 1.0],
        [1.0, 3.0],
        [2.0, 2.0],
        [3.0, 0.0],
        [4.0, 7.0],
        [5.0, 1.0],
    ];
    let good = data(&x, &[0, 1, 0, 1, 0, 1], 2);
    let m = meta(2, 2);
    let is_data_err = |r: Result<Box<dyn Imitator>, EfsError>| matches!(r, Err(EfsError::Data(_)));
    for method in Method::ALL {
        let empty = data::<2>(&[], &[], 2);
        assert!(
            is_data_err(baselines::fit(method, &empty.samples(), &m)),
            "{method}: empty"
        );
        let mut no_cols = good.clone();
        no_cols.columns.clear();
        assert!(is_data_err(baselines::fit(
            method,
            &no_cols.samples(),
            &meta(0, 2)
        )));
        let mut short = good.clone();
        short.columns[1].pop();
        assert!(
            is_data_err(baselines::fit(method, &short.samples(), &m)),
            "{method}: width"
        );
        let mut eps = good.clone();
        eps.episodes.pop();
        assert!(
            is_data_err(baselines::fit(method, &eps.samples(), &m)),
            "{method}: episodes"
        );
        let mut bad_action = good.clone();
        bad_action.actions[3] = 2;
        assert!(is_data_err(baselines::fit(
            method,
            &bad_action.samples(),
            &m
        )));
        let mut nan = good.clone();
        nan.columns[0][2] = f64::NAN;
        assert!(
            is_data_err(baselines::fit(method, &nan.samples(), &m)),
            "{method}: NaN"
        );
        assert!(is_data_err(baselines::fit(
            method,
            &good.samples(),
            &meta(3, 2)
        )));
        assert!(is_data_err(baselines::fit(
            method,
            &good.samples(),
            &meta(2, 3)
        )));
        let model = baselines::fit(method, &good.samples(), &m).unwrap();
        let other = data(&[[0.0, 1.0, 2.0]], &[0], 2);
        assert!(imitation_mse(model.as_ref(), &other.samples()).is_err());
        let more_actions = data(&x, &[0, 1, 0, 1, 0, 2], 3);
        assert!(imitation_mse(model.as_ref(), &more_actions.samples()).is_err());
    }
    // KNN needs k rows; trees need values that are finite as float32.
    let four = data(&x[..4], &[0, 1, 0, 1], 2);
    assert!(Knn::fit(&four.samples(), 5).is_err());
    assert!(Knn::fit(&four.samples(), 4).is_ok());
    assert!(matches!(
        Knn::fit(&good.samples(), 0),
        Err(EfsError::Param(_))
    ));
    let mut huge = good.clone();
    huge.columns[0][0] = 1e39;
    assert!(TreeImitator::fit(&huge.samples()).is_err());
    assert!(Knn::fit(&huge.samples(), 5).is_ok());
    assert!(RegressionTree::fit(&[&[1.0, 2.0]], &[1.0]).is_err());
    assert!(RegressionTree::fit(&[&[1.0, 2.0]], &[1.0, f64::INFINITY]).is_err());
    assert!(RegressionTree::fit(&[], &[]).is_err());
    assert!(KdTree::build(&[]).is_err());
}

/// A simple CartPole rule that balances well.
fn cartpole_rule(o: &[f64]) -> usize {
    usize::from(0.1 * o[0] + 0.5 * o[1] + 3.0 * o[2] + o[3] > 0.0)
}

#[test]
fn cartpole_end_to_end() {
    let opts = efs_core::efs::derive::protocol_env_options("cartpole");
    let make = || env::make("cartpole", &opts).unwrap();
    let rec = Recording::record(&make, &cartpole_rule, 5, 10_000).unwrap();
    let m = meta(4, 2);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    for method in Method::ALL {
        let model = baselines::fit(method, &rec.samples(), &m).unwrap();
        let mse1 = one.install(|| imitation_mse(model.as_ref(), &rec.samples()).unwrap());
        let mse2 = two.install(|| imitation_mse(model.as_ref(), &rec.samples()).unwrap());
        assert_eq!(mse1.to_bits(), mse2.to_bits(), "{method}: thread count");
        let again = two.install(|| baselines::fit(method, &rec.samples(), &m).unwrap());
        let r1 = env::rollout::rollout(&make, &|o: &[f64]| model.act(o), 3, 0).unwrap();
        let r2 = env::rollout::rollout(&make, &|o: &[f64]| again.act(o), 3, 0).unwrap();
        assert_eq!(r1, r2, "{method}: refit");
        match method {
            // Distinct continuous states: the unbounded tree reproduces its training data.
            Method::Tree => assert_eq!(mse1, 0.0),
            // A row is its own nearest neighbour, so at most 4 of 5 votes are wrong.
            Method::Knn => assert!(mse1 > 0.0 && mse1 < 0.25, "{mse1}"),
            Method::Linear => assert!(mse1 > 0.0 && mse1 < 0.25, "{mse1}"),
        }
    }
}

#[test]
fn cartpole_trees_and_knn_match_sklearn() {
    let opts = efs_core::efs::derive::protocol_env_options("cartpole");
    let make = || env::make("cartpole", &opts).unwrap();
    let rec = Recording::record(&make, &cartpole_rule, 30, 10_000).unwrap();
    if let Some(path) = std::env::var_os("EFS_BASELINES_DUMP") {
        // For tests/reference/sklearn_baselines.py.
        let mut text = String::new();
        for i in 0..rec.actions.len() {
            for c in &rec.columns {
                text.push_str(&format!("{:?},", c[i]));
            }
            text.push_str(&format!("{}\n", rec.actions[i]));
        }
        std::fs::write(path, text).unwrap();
    }
    let y = indicator(&rec.actions, 1);
    for (j, want) in CARTPOLE_SINGLE_FEATURE_TREES.iter().enumerate() {
        let t = RegressionTree::fit(&[&rec.columns[j]], &y).unwrap();
        assert_eq!(
            &[t.node_count(), t.depth(), t.n_leaves()],
            want,
            "feature {j}"
        );
    }
    let knn = Knn::fit(&rec.samples(), 5).unwrap();
    let (mut sum, mut above) = (0.0, 0);
    let mut s = [0.0; 2];
    for i in 0..rec.actions.len() {
        let q: Vec<f64> = rec.columns.iter().map(|c| c[i]).collect();
        knn.scores_into(&q, &mut s);
        sum += s[1];
        above += usize::from(s[1] > 0.5);
    }
    assert!(
        close(sum, CARTPOLE_KNN_SUM, 1e-12),
        "{sum} vs {CARTPOLE_KNN_SUM}"
    );
    assert_eq!(above, CARTPOLE_KNN_ABOVE_HALF);
}

// Generated by tests/reference/sklearn_baselines.py (scikit-learn 1.9.1, scipy 1.17.1, numpy 2.4.6).
// exact tree data: seed 3
const TREE_X: [[f64; 3]; 48] = [
    [2.0, 0.10000000000100001, 5.0],
    [0.0, 1.0000001, 5.0],
    [1.0, 2.0, 5.0],
    [3.0, 0.1, 5.0],
    [0.0, 3.0000005, 5.0],
    [0.0, 3.0, 5.0],
    [0.0, -0.5, 5.0],
    [1.0, 0.10000000000100001, 5.0],
    [1.0, 3.0000005, 5.0],
    [3.0, 2.0, 5.0],
    [2.0, -0.5, 5.0],
    [3.0, 3.0, 5.0],
    [1.0, 3.0, 5.0],
    [1.0, 2.0, 5.0],
    [2.0, -0.5, 5.0],
    [1.0, 0.1, 5.0],
    [3.0, 0.1, 5.0],
    [2.0, 0.10000000000100001, 5.0],
    [0.0, 1.0, 5.0],
    [0.0, 3.0, 5.0],
    [0.0, 2.0, 5.0],
    [1.0, 3.0000005, 5.0],
    [3.0, 0.1, 5.0],
    [2.0, 0.1, 5.0],
    [0.0, 2.0, 5.0],
    [2.0, 3.0000005, 5.0],
    [1.0, 3.0000005, 5.0],
    [2.0, -0.5, 5.0],
    [2.0, 0.10000000000100001, 5.0],
    [2.0, 0.10000000000100001, 5.0],
    [2.0, 0.10000000000100001, 5.0],
    [3.0, 3.0000005, 5.0],
    [0.0, 3.0000005, 5.0],
    [1.0, 2.0, 5.0],
    [3.0, 1.0, 5.0],
    [2.0, 1.0000001, 5.0],
    [1.0, 3.0, 5.0],
    [0.0, 3.0, 5.0],
    [2.0, 1.0000001, 5.0],
    [1.0, 1.0000001, 5.0],
    [2.0, 0.10000000000100001, 5.0],
    [0.0, 1.0000001, 5.0],
    [1.0, 2.0, 5.0],
    [3.0, 0.1, 5.0],
    [0.0, 3.0000005, 5.0],
    [0.0, 3.0, 5.0],
    [0.0, -0.5, 5.0],
    [1.0, 0.10000000000100001, 5.0],
];
const TREE_ACTIONS: [u32; 48] = [
    0, 1, 1, 2, 0, 1, 1, 0, 1, 0, 2, 2, 0, 0, 2, 0, 0, 0, 2, 2, 0, 0, 1, 1, 1, 0, 0, 1, 0, 0, 1, 1,
    0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 2, 2, 1, 1,
];
const TREE_Y: [f64; 48] = [
    0.0, 2.0, -1.0, 0.0, 5.0, 0.0, 5.0, 1.0, 2.0, 4.0, -1.0, 4.0, 2.0, 1.0, 5.0, -1.0, -1.0, 1.0,
    -2.0, 2.0, 2.0, 2.0, -2.0, 1.0, 3.0, 1.0, -2.0, 2.0, -2.0, -2.0, 4.0, 2.0, 1.0, 2.0, -1.0, 0.0,
    0.0, 2.0, 3.0, 2.0, 5.0, 5.0, -1.0, 0.0, -1.0, -1.0, -2.0, 3.0,
];
const TREE_QUERIES: [[f64; 3]; 24] = [
    [2.0, 0.10000000000100001, 5.0],
    [0.0, 1.0000001, 5.0],
    [1.0, 2.0, 5.0],
    [3.0, 0.1, 5.0],
    [0.0, 3.0000005, 5.0],
    [0.0, 3.0, 5.0],
    [0.0, -0.5, 5.0],
    [1.0, 0.10000000000100001, 5.0],
    [1.0, 3.0000005, 5.0],
    [3.0, 2.0, 5.0],
    [1.7170247089548272, 0.3918469254689807, 4.863408367326244],
    [1.1225879537456653, 3.2238806615995186, 5.880059639244749],
    [-0.9764057190451372, -0.3921543960844289, 5.635298757553455],
    [2.3537454236338933, 3.1292637755252386, 4.672223900241797],
    [-0.31646705157523514, 1.8754666471362498, 4.350820907484673],
    [3.45660977156132, 0.04601061058594791, 4.745664092579847],
    [-0.07335890224962471, -0.4581155476787243, 4.011377014705147],
    [0.09848746312496082, 3.893118923536848, 4.504852706889681],
    [3.0584157454466165, -0.14029493633702894, 5.591325016946575],
    [3.0811237436292, 0.3703687352084959, 4.030509942492678],
    [1.5, 1.00000005, 5.0],
    [2.0, 3.0000002, 5.0],
    [0.0, 0.1, 0.0],
    [3.5, 0.55, 5.0],
];
// target A0
const TREE_A0_SHAPE: [usize; 3] = [31, 7, 16];
const TREE_A0_LEFT: [i64; 31] = [
    1, -1, 3, 4, 5, 6, -1, -1, -1, -1, 11, 12, 13, 14, -1, 16, -1, -1, 19, -1, -1, 22, -1, 24, -1,
    -1, 27, 28, -1, -1, -1,
];
const TREE_A0_RIGHT: [i64; 31] = [
    2, -1, 10, 9, 8, 7, -1, -1, -1, -1, 26, 21, 18, 15, -1, 17, -1, -1, 20, -1, -1, 23, -1, 25, -1,
    -1, 30, 29, -1, -1, -1,
];
const TREE_A0_FEATURE: [i64; 31] = [
    1, -2, 0, 1, 1, 1, -2, -2, -2, -2, 0, 1, 0, 1, -2, 1, -2, -2, 1, -2, -2, 1, -2, 0, -2, -2, 1,
    1, -2, -2, -2,
];
const TREE_A0_THRESHOLD: [f64; 31] = [
    -0.19999999925494194,
    -2.0,
    0.5,
    3.000000238418579,
    2.5,
    1.5000000596046448,
    -2.0,
    -2.0,
    -2.0,
    -2.0,
    2.5,
    2.5,
    1.5,
    0.5500000603497028,
    -2.0,
    1.5000000596046448,
    -2.0,
    -2.0,
    0.5500000603497028,
    -2.0,
    -2.0,
    3.000000238418579,
    -2.0,
    1.5,
    -2.0,
    -2.0,
    2.5,
    0.5500000007450581,
    -2.0,
    -2.0,
    -2.0,
];
const TREE_A0_VALUE: [f64; 31] = [
    0.5416666666666666,
    0.0,
    0.6046511627906976,
    0.4166666666666667,
    0.3333333333333333,
    0.4,
    0.3333333333333333,
    0.5,
    0.25,
    0.6666666666666666,
    0.6774193548387096,
    0.7391304347826086,
    0.7058823529411765,
    0.75,
    0.6666666666666666,
    0.8,
    1.0,
    0.75,
    0.6666666666666666,
    0.7142857142857143,
    0.5,
    0.8333333333333334,
    1.0,
    0.75,
    0.6666666666666666,
    1.0,
    0.5,
    0.6666666666666666,
    0.5,
    1.0,
    0.0,
];
const TREE_A0_IMPURITY: [f64; 31] = [
    0.2482638888888889,
    0.0,
    0.2390481341265549,
    0.24305555555555555,
    0.2222222222222222,
    0.24,
    0.2222222222222222,
    0.25,
    0.1875,
    0.2222222222222222,
    0.21852237252861606,
    0.1928166351606806,
    0.2076124567474048,
    0.1875,
    0.2222222222222222,
    0.15999999999999992,
    0.0,
    0.1875,
    0.2222222222222222,
    0.20408163265306123,
    0.25,
    0.13888888888888884,
    0.0,
    0.1875,
    0.2222222222222222,
    0.0,
    0.25,
    0.2222222222222222,
    0.25,
    0.0,
    0.0,
];
const TREE_A0_PRED: [f64; 24] = [
    0.7142857142857143,
    0.3333333333333333,
    0.75,
    0.5,
    0.6666666666666666,
    0.25,
    0.0,
    0.6666666666666666,
    0.6666666666666666,
    1.0,
    0.7142857142857143,
    0.6666666666666666,
    0.0,
    1.0,
    0.5,
    0.5,
    0.0,
    0.6666666666666666,
    0.5,
    0.5,
    1.0,
    1.0,
    0.3333333333333333,
    1.0,
];
const TREE_A0_PRED_NAN0: [f64; 4] = [0.7142857142857143, 0.5, 0.5, 0.7142857142857143];
// target A1
const TREE_A1_SHAPE: [usize; 3] = [31, 7, 16];
const TREE_A1_LEFT: [i64; 31] = [
    1, 2, -1, -1, 5, 6, -1, 8, -1, -1, 11, 12, 13, 14, -1, -1, -1, -1, 19, 20, 21, 22, -1, -1, -1,
    -1, 27, 28, -1, -1, -1,
];
const TREE_A1_RIGHT: [i64; 31] = [
    4, 3, -1, -1, 10, 7, -1, 9, -1, -1, 18, 17, 16, 15, -1, -1, -1, -1, 26, 25, 24, 23, -1, -1, -1,
    -1, 30, 29, -1, -1, -1,
];
const TREE_A1_FEATURE: [i64; 31] = [
    1, 0, -2, -2, 1, 0, -2, 0, -2, -2, 0, 1, 1, 1, -2, -2, -2, -2, 1, 0, 1, 1, -2, -2, -2, -2, 0,
    0, -2, -2, -2,
];
const TREE_A1_THRESHOLD: [f64; 31] = [
    -0.19999999925494194,
    1.0,
    -2.0,
    -2.0,
    0.5500000007450581,
    1.5,
    -2.0,
    2.5,
    -2.0,
    -2.0,
    0.5,
    3.000000238418579,
    2.5,
    1.5000000596046448,
    -2.0,
    -2.0,
    -2.0,
    -2.0,
    3.000000238418579,
    1.5,
    2.5,
    1.5000000596046448,
    -2.0,
    -2.0,
    -2.0,
    -2.0,
    2.5,
    1.5,
    -2.0,
    -2.0,
    -2.0,
];
const TREE_A1_VALUE: [f64; 31] = [
    0.2708333333333333,
    0.6,
    1.0,
    0.3333333333333333,
    0.23255813953488372,
    0.2857142857142857,
    0.3333333333333333,
    0.2727272727272727,
    0.2857142857142857,
    0.25,
    0.20689655172413793,
    0.25,
    0.3333333333333333,
    0.4,
    0.3333333333333333,
    0.5,
    0.25,
    0.0,
    0.17647058823529413,
    0.08333333333333333,
    0.14285714285714285,
    0.2,
    0.0,
    0.25,
    0.0,
    0.0,
    0.4,
    0.25,
    0.3333333333333333,
    0.0,
    1.0,
];
const TREE_A1_IMPURITY: [f64; 31] = [
    0.1974826388888889,
    0.24,
    0.0,
    0.2222222222222222,
    0.17847485127095727,
    0.20408163265306123,
    0.2222222222222222,
    0.19834710743801653,
    0.20408163265306123,
    0.1875,
    0.16409036860879905,
    0.1875,
    0.2222222222222222,
    0.24,
    0.2222222222222222,
    0.25,
    0.1875,
    0.0,
    0.1453287197231834,
    0.07638888888888888,
    0.12244897959183673,
    0.16,
    0.0,
    0.1875,
    0.0,
    0.0,
    0.24,
    0.1875,
    0.2222222222222222,
    0.0,
    0.0,
];
const TREE_A1_PRED: [f64; 24] = [
    0.2857142857142857,
    0.3333333333333333,
    0.25,
    0.25,
    0.0,
    0.25,
    1.0,
    0.3333333333333333,
    0.3333333333333333,
    0.0,
    0.2857142857142857,
    0.3333333333333333,
    1.0,
    0.0,
    0.5,
    0.25,
    1.0,
    0.0,
    0.25,
    0.25,
    0.0,
    0.0,
    0.3333333333333333,
    0.0,
];
const TREE_A1_PRED_NAN0: [f64; 4] = [0.2857142857142857, 0.0, 0.25, 0.2857142857142857];
// target A2
const TREE_A2_SHAPE: [usize; 3] = [27, 6, 14];
const TREE_A2_LEFT: [i64; 27] = [
    1, 2, -1, -1, 5, 6, 7, -1, -1, 10, -1, -1, 13, 14, -1, 16, -1, 18, -1, -1, 21, 22, -1, -1, 25,
    -1, -1,
];
const TREE_A2_RIGHT: [i64; 27] = [
    4, 3, -1, -1, 12, 9, 8, -1, -1, 11, -1, -1, 20, 15, -1, 17, -1, 19, -1, -1, 24, 23, -1, -1, 26,
    -1, -1,
];
const TREE_A2_FEATURE: [i64; 27] = [
    1, 0, -2, -2, 0, 1, 1, -2, -2, 1, -2, -2, 0, 0, -2, 1, -2, 1, -2, -2, 1, 1, -2, -2, 1, -2, -2,
];
const TREE_A2_THRESHOLD: [f64; 27] = [
    -0.19999999925494194,
    1.0,
    -2.0,
    -2.0,
    0.5,
    2.5,
    1.5000000596046448,
    -2.0,
    -2.0,
    3.000000238418579,
    -2.0,
    -2.0,
    2.5,
    1.5,
    -2.0,
    0.5500000603497028,
    -2.0,
    2.000000298023224,
    -2.0,
    -2.0,
    2.5,
    0.5500000007450581,
    -2.0,
    -2.0,
    3.000000238418579,
    -2.0,
    -2.0,
];
const TREE_A2_VALUE: [f64; 27] = [
    0.1875,
    0.4,
    0.0,
    0.6666666666666666,
    0.16279069767441862,
    0.3333333333333333,
    0.2,
    0.3333333333333333,
    0.0,
    0.42857142857142855,
    0.5,
    0.3333333333333333,
    0.0967741935483871,
    0.043478260869565216,
    0.0,
    0.1,
    0.0,
    0.3333333333333333,
    0.5,
    0.0,
    0.25,
    0.16666666666666666,
    0.25,
    0.0,
    0.5,
    1.0,
    0.0,
];
const TREE_A2_IMPURITY: [f64; 27] = [
    0.15234375,
    0.24,
    0.0,
    0.2222222222222222,
    0.13628988642509465,
    0.2222222222222222,
    0.16,
    0.2222222222222222,
    0.0,
    0.24489795918367346,
    0.25,
    0.2222222222222222,
    0.08740894901144641,
    0.04158790170132325,
    0.0,
    0.09,
    0.0,
    0.2222222222222222,
    0.25,
    0.0,
    0.1875,
    0.1388888888888889,
    0.1875,
    0.0,
    0.25,
    0.0,
    0.0,
];
const TREE_A2_PRED: [f64; 24] = [
    0.0,
    0.3333333333333333,
    0.0,
    0.25,
    0.3333333333333333,
    0.5,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    0.25,
    0.0,
    0.3333333333333333,
    0.25,
    0.25,
    0.0,
    0.0,
    0.3333333333333333,
    0.0,
];
const TREE_A2_PRED_NAN0: [f64; 4] = [0.0, 0.0, 0.0, 0.0];
// target Y
const TREE_Y_SHAPE: [usize; 3] = [35, 8, 18];
const TREE_Y_LEFT: [i64; 35] = [
    1, 2, 3, 4, -1, -1, -1, 8, -1, -1, 11, -1, 13, 14, 15, -1, -1, -1, 19, 20, 21, -1, -1, 24, -1,
    26, -1, 28, -1, -1, 31, -1, 33, -1, -1,
];
const TREE_Y_RIGHT: [i64; 35] = [
    10, 7, 6, 5, -1, -1, -1, 9, -1, -1, 12, -1, 18, 17, 16, -1, -1, -1, 30, 23, 22, -1, -1, 25, -1,
    27, -1, 29, -1, -1, 32, -1, 34, -1, -1,
];
const TREE_Y_FEATURE: [i64; 35] = [
    0, 1, 1, 1, -2, -2, -2, 1, -2, -2, 1, -2, 1, 0, 0, -2, -2, -2, 0, 1, 0, -2, -2, 1, -2, 1, -2,
    0, -2, -2, 1, -2, 1, -2, -2,
];
const TREE_Y_THRESHOLD: [f64; 35] = [
    0.5,
    2.5,
    1.5000000596046448,
    0.25,
    -2.0,
    -2.0,
    -2.0,
    3.000000238418579,
    -2.0,
    -2.0,
    -0.19999999925494194,
    -2.0,
    0.5500000007450581,
    2.5,
    1.5,
    -2.0,
    -2.0,
    -2.0,
    2.5,
    1.5000000596046448,
    1.5,
    -2.0,
    -2.0,
    2.5,
    -2.0,
    3.000000238418579,
    -2.0,
    1.5,
    -2.0,
    -2.0,
    1.5,
    -2.0,
    3.000000238418579,
    -2.0,
    -2.0,
];
const TREE_Y_VALUE: [f64; 35] = [
    1.125,
    1.5,
    1.8571428571428572,
    1.6,
    1.5,
    1.6666666666666667,
    2.5,
    1.1428571428571428,
    0.75,
    1.6666666666666667,
    0.9705882352941176,
    2.0,
    0.8709677419354839,
    0.5,
    1.0,
    1.0,
    1.0,
    -0.75,
    1.1764705882352942,
    0.8461538461538461,
    1.6666666666666667,
    2.0,
    1.5,
    0.6,
    0.25,
    0.8333333333333334,
    1.0,
    0.75,
    0.6666666666666666,
    1.0,
    2.25,
    -1.0,
    3.3333333333333335,
    4.0,
    2.0,
];
const TREE_Y_IMPURITY: [f64; 35] = [
    4.609375,
    5.678571428571429,
    7.265306122448979,
    9.84,
    12.25,
    8.222222222222221,
    0.25,
    3.8367346938775517,
    1.6875,
    6.222222222222221,
    4.087370242214533,
    6.0,
    3.7898022892819982,
    4.535714285714286,
    5.2,
    2.6666666666666665,
    6.285714285714286,
    0.6875,
    2.968858131487889,
    2.1301775147928996,
    1.555555555555555,
    0.0,
    2.25,
    2.04,
    1.6875,
    2.138888888888889,
    1.0,
    2.6875,
    3.5555555555555554,
    0.0,
    4.1875,
    0.0,
    0.8888888888888875,
    0.0,
    0.0,
];
const TREE_Y_PRED: [f64; 24] = [
    1.0,
    1.6666666666666667,
    0.25,
    -0.75,
    1.6666666666666667,
    0.75,
    1.5,
    1.0,
    0.6666666666666666,
    4.0,
    1.0,
    0.6666666666666666,
    1.5,
    1.0,
    2.5,
    -0.75,
    1.5,
    1.6666666666666667,
    -0.75,
    -0.75,
    2.0,
    1.0,
    1.5,
    -1.0,
];
const TREE_Y_PRED_NAN0: [f64; 4] = [1.0, 1.5, 0.25, 1.0];
const ZERO_GAIN_SHAPE: [usize; 3] = [3, 1, 2];
const PEEL_SHAPE: [usize; 3] = [15, 7, 8];
const PEEL_THRESHOLD: [f64; 15] = [
    0.5, -2.0, 1.5, -2.0, 2.5, -2.0, 3.5, -2.0, 4.5, -2.0, 5.5, -2.0, 6.5, -2.0, -2.0,
];
const WIDE_X: [[f64; 5]; 60] = [
    [2.0, 0.10000000000100001, -1.3, -1.0, 1.0],
    [1.0, 3.0000005, -0.7, -1.0, 1.0],
    [2.0, 2.0, -0.6, -1.0, 1.0],
    [2.0, 0.1, 1.2, -1.0, 0.0],
    [0.0, -0.5, -0.1, -1.0, 1.0],
    [1.0, -0.5, 2.3, -1.0, 1.0],
    [0.0, 1.0, 0.7, -1.0, 1.0],
    [0.0, 2.0, 0.1, -1.0, 0.0],
    [2.0, 0.10000000000100001, -0.4, -1.0, 1.0],
    [0.0, -0.5, 1.0, -1.0, 1.0],
    [2.0, 2.0, -0.2, -1.0, 1.0],
    [0.0, 0.1, -0.8, -1.0, 0.0],
    [0.0, 3.0000005, 0.6, -1.0, 1.0],
    [1.0, 1.0, 0.0, -1.0, 1.0],
    [1.0, 3.0000005, 1.2, -1.0, 1.0],
    [0.0, 1.0000001, -0.1, -1.0, 1.0],
    [0.0, 0.1, -2.9, -1.0, 0.0],
    [1.0, 3.0000005, 0.8, -1.0, 1.0],
    [1.0, -0.5, -1.9, -1.0, 0.0],
    [2.0, 1.0000001, 1.5, -1.0, 1.0],
    [0.0, 0.1, 1.8, -1.0, 0.0],
    [2.0, 2.0, -0.4, -1.0, 0.0],
    [1.0, 0.1, -1.2, -1.0, 0.0],
    [2.0, 3.0, -1.4, -1.0, 0.0],
    [2.0, 3.0, 0.9, -1.0, 1.0],
    [1.0, 3.0000005, -0.2, -1.0, 0.0],
    [1.0, -0.5, -0.6, -1.0, 0.0],
    [2.0, 2.0, -0.2, -1.0, 0.0],
    [1.0, -0.5, 2.1, -1.0, 0.0],
    [1.0, 1.0, 0.3, -1.0, 1.0],
    [2.0, 0.1, 0.7, -1.0, 0.0],
    [1.0, 2.0, 0.8, -1.0, 1.0],
    [2.0, 2.0, 1.0, -1.0, 1.0],
    [0.0, -0.5, 1.1, -1.0, 1.0],
    [2.0, 1.0000001, -0.7, -1.0, 1.0],
    [1.0, 0.1, -0.2, -1.0, 1.0],
    [2.0, 0.1, -0.8, -1.0, 0.0],
    [0.0, 0.1, -0.7, -1.0, 1.0],
    [0.0, 1.0, 1.1, -1.0, 0.0],
    [0.0, 3.0, -0.5, -1.0, 0.0],
    [2.0, -0.5, -0.1, -1.0, 1.0],
    [0.0, 3.0000005, -0.7, -1.0, 0.0],
    [1.0, -0.5, -0.6, -1.0, 1.0],
    [2.0, 1.0000001, 0.8, -1.0, 1.0],
    [0.0, 3.0000005, -0.4, -1.0, 0.0],
    [2.0, 0.10000000000100001, -0.5, -1.0, 0.0],
    [1.0, -0.5, 0.5, -1.0, 0.0],
    [2.0, 3.0, 0.5, -1.0, 0.0],
    [1.0, 3.0000005, 0.8, -1.0, 1.0],
    [1.0, 1.0, 0.2, -1.0, 1.0],
    [2.0, 0.10000000000100001, -1.3, -1.0, 1.0],
    [1.0, 3.0000005, -0.7, -1.0, 1.0],
    [2.0, 2.0, -0.6, -1.0, 1.0],
    [2.0, 0.1, 1.2, -1.0, 0.0],
    [0.0, -0.5, -0.1, -1.0, 1.0],
    [1.0, -0.5, 2.3, -1.0, 1.0],
    [0.0, 1.0, 0.7, -1.0, 1.0],
    [0.0, 2.0, 0.1, -1.0, 0.0],
    [2.0, 0.10000000000100001, -0.4, -1.0, 1.0],
    [0.0, -0.5, 1.0, -1.0, 1.0],
];
const WIDE_ACTIONS: [u32; 60] = [
    0, 1, 1, 1, 2, 1, 0, 1, 1, 0, 0, 2, 2, 2, 1, 2, 2, 2, 2, 0, 1, 1, 0, 2, 2, 2, 2, 1, 2, 1, 1, 0,
    2, 2, 0, 2, 0, 1, 1, 0, 1, 1, 1, 0, 2, 0, 1, 1, 1, 0, 0, 1, 0, 2, 2, 1, 0, 0, 2, 0,
];
const WIDE_TRAIN_PRED: [[f64; 3]; 60] = [
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.5, 0.5, 0.0],
    [0.0, 0.5, 0.5],
    [0.0, 0.0, 1.0],
    [0.0, 1.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.5, 0.5, 0.0],
    [0.0, 0.5, 0.5],
    [1.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, 1.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.5, 0.5],
    [0.0, 0.0, 1.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, 1.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, 1.0],
    [1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.5, 0.5],
    [1.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.5, 0.5, 0.0],
    [0.0, 0.5, 0.5],
    [0.0, 0.0, 1.0],
    [0.0, 1.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.5, 0.5, 0.0],
    [0.0, 0.5, 0.5],
    [1.0, 0.0, 0.0],
];
const KNN_X: [[f64; 3]; 40] = [
    [1.690525703800356, -0.4659373705408328, 0.0328201636785844],
    [
        0.40751628299650783,
        -0.7889230286257386,
        0.00206557290594813,
    ],
    [
        -0.0008903858579313628,
        -1.7547243063454208,
        1.0176580056634932,
    ],
    [
        0.6004985159195494,
        -0.6254289739667597,
        -0.17154826119572117,
    ],
    [0.5052993741967516, -0.261356415191647, -0.2427490786725466],
    [-1.4532414124907906, 0.5545803118918878, 0.12388090528703843],
    [0.2744599237599636, -1.5265245318698402, 1.6506996911864755],
    [0.15433553545635803, -0.3871399432863881, 2.029072220761112],
    [
        -0.04538602986064609,
        -1.4506786991465748,
        -0.4052278554276867,
    ],
    [
        -2.2883151019717225,
        1.0493965493432547,
        -0.41647431852001854,
    ],
    [-0.7425535252045677, 1.0724701315754954, -1.6510755894058389],
    [0.535429356326091, -2.0644148031211755, -0.6621593396668087],
    [-1.2042198455997326, 1.461975627213524, 1.7661608779293339],
    [
        -0.3294137519130651,
        0.8407332421435357,
        -0.17998640125235033,
    ],
    [0.5680618873279819, -0.7528371964214647, -1.708339203167056],
    [-1.803098658479741, 0.38312185175751196, 2.2475950528076996],
    [0.269411630507887, -0.5246046194008523, 1.9120188623319405],
    [
        0.23730184663719345,
        0.10143398521161544,
        0.25257773555531754,
    ],
    [
        -0.13237719756684715,
        -0.3094763405888804,
        -1.4349634660355541,
    ],
    [0.5016241231810408, -0.09477545043989416, 1.1930859223440107],
    [
        -0.3688184684478463,
        -1.9063698785304681,
        -0.0996106318948645,
    ],
    [
        1.6995372967466809,
        -0.38342312293151254,
        -0.8898568610207493,
    ],
    [
        -1.193591922258183,
        -1.0500168110753734,
        -0.30019373680016304,
    ],
    [
        -1.1799820934582053,
        1.4976391155975834,
        -0.28263523607538044,
    ],
    [0.10864837149473018, 1.4382395207337566, 1.5033185204169108],
    [-0.21273296701756084, 0.3319742154884982, 0.7350265843773598],
    [-0.1928554603497804, -1.7780128529585086, 0.6547057037031101],
    [0.8943523048205326, 0.4155026142980106, -0.9235446567132176],
    [
        -0.19602731230796547,
        -0.5907698188631366,
        -0.29971123732782745,
    ],
    [1.296885192726673, 1.5295796333931557, 0.6694181934096611],
    [
        0.5487451197783295,
        0.6766289895558858,
        -0.012242186606443108,
    ],
    [
        -0.07566346148706628,
        -0.6736451873760739,
        -0.05586745005007389,
    ],
    [2.2599469866262614, 0.8690393292538257, -0.34211702342686306],
    [-0.4719266521335214, -0.8644899915857458, 0.3743703497375756],
    [0.3915456935025806, -1.4431216570009382, 0.48633519724170227],
    [-0.569472270518497, 1.4267211566488358, 0.15684398370418373],
    [1.7177300496602352, -0.4581267928860093, -0.2879838665207813],
    [0.2998083522698998, 1.0559482991645386, 0.5658824886274059],
    [
        -1.233523943727563,
        0.18290070161476676,
        0.022244738540560485,
    ],
    [
        -0.42906859355599203,
        -0.6481052928923601,
        1.7475772393486444,
    ],
];
const KNN_ACTIONS: [u32; 40] = [
    1, 1, 0, 1, 2, 0, 0, 0, 1, 0, 1, 1, 1, 2, 2, 0, 0, 0, 2, 2, 0, 2, 2, 2, 1, 1, 1, 0, 1, 2, 0, 1,
    0, 2, 1, 1, 1, 2, 2, 0,
];
const KNN_QUERIES: [[f64; 3]; 15] = [
    [
        1.1336169123048179,
        -0.8747895192968232,
        -0.39614971206529276,
    ],
    [
        -0.4377701307604136,
        -1.2630609049594157,
        -1.5108995495166435,
    ],
    [
        -1.2950610289294913,
        -0.6322687206392091,
        -1.7266885439917627,
    ],
    [
        -0.3776419583177059,
        0.8201519800050945,
        0.0035066594218128347,
    ],
    [1.546607936465471, -1.2103592082670556, 1.470055569975369],
    [0.5579137249165759, 0.13368983909024984, 0.5761183388372495],
    [0.9786690901908609, -1.2060676881765442, 0.9502831305276634],
    [1.2879898745183689, -0.09234832585960905, 0.5579329574006759],
    [
        -0.48920719825243647,
        0.09950238648979592,
        1.2890169948173185,
    ],
    [0.6739338207934993, -0.5849866736971204, -0.9488052481191211],
    [0.554068183868314, -1.462951589197103, -2.342124334438057],
    [-1.600982427609615, 0.3125729237749495, -0.668219826574854],
    [1.690525703800356, -0.4659373705408328, 0.0328201636785844],
    [
        0.40751628299650783,
        -0.7889230286257386,
        0.00206557290594813,
    ],
    [
        -0.0008903858579313628,
        -1.7547243063454208,
        1.0176580056634932,
    ],
];
const KNN_PRED: [[f64; 3]; 15] = [
    [0.0, 0.8, 0.2],
    [0.0, 0.4, 0.6],
    [0.0, 0.4, 0.6],
    [0.2, 0.4, 0.4],
    [0.4, 0.4, 0.2],
    [0.4, 0.2, 0.4],
    [0.4, 0.4, 0.2],
    [0.2, 0.4, 0.4],
    [0.6, 0.2, 0.2],
    [0.0, 0.4, 0.6],
    [0.0, 0.4, 0.6],
    [0.4, 0.0, 0.6],
    [0.0, 0.6, 0.4],
    [0.0, 0.8, 0.2],
    [0.6, 0.4, 0.0],
];
const KNN_NEIGHBOURS: [[u32; 5]; 15] = [
    [3, 36, 0, 1, 4],
    [18, 14, 8, 28, 22],
    [18, 22, 10, 28, 14],
    [13, 35, 25, 37, 30],
    [6, 16, 34, 19, 0],
    [17, 19, 30, 25, 4],
    [34, 6, 2, 1, 19],
    [0, 19, 36, 17, 4],
    [25, 39, 19, 7, 16],
    [3, 14, 4, 18, 1],
    [14, 18, 11, 8, 21],
    [38, 5, 9, 23, 13],
    [0, 36, 21, 3, 4],
    [1, 3, 31, 4, 28],
    [2, 26, 6, 34, 20],
];
const KNN_DIST: [[f64; 5]; 15] = [
    [
        0.6299537426386349,
        0.7256003272833058,
        0.8132174591602968,
        0.8325686706133122,
        0.891411720941333,
    ],
    [
        1.0041686381404076,
        1.144992881287735,
        1.1881395601713285,
        1.4061977180683523,
        1.4430741253959354,
    ],
    [
        1.2414234303569551,
        1.489864719233372,
        1.7936321849319798,
        1.8016274595080426,
        1.8671101886993466,
    ],
    [
        0.1908382864097034,
        0.6543984793315126,
        0.8947814849375358,
        0.9114852718058939,
        0.937571273771768,
    ],
    [
        1.3232359489552716,
        1.5155267440376674,
        1.5349439450319744,
        1.5534575875971892,
        1.6249682487210106,
    ],
    [
        0.4566299799348591,
        0.6603134913674035,
        0.8006466713406768,
        0.8114584698019403,
        0.910699544516735,
    ],
    [
        0.7849561464658361,
        1.0436409809892904,
        1.1247667427413834,
        1.1829377552263003,
        1.2334891705714097,
    ],
    [
        0.7598337412172391,
        1.0108393911430034,
        1.0168804148298416,
        1.1111879802828892,
        1.1323691431877374,
    ],
    [
        0.6613520444319736,
        0.8790969183830855,
        1.0142452149857888,
        1.0948286371328162,
        1.1632469252390834,
    ],
    [
        0.7817651484776434,
        0.7850315236634264,
        0.7947889249435229,
        0.981016419244038,
        1.0083271590036003,
    ],
    [
        0.9519148424012679,
        1.6200781623138583,
        1.7844853003745318,
        2.0275758798600774,
        2.141626020663267,
    ],
    [
        0.7928315951429249,
        0.8413195307774975,
        1.0386101584652327,
        1.3154081635702453,
        1.4608942797184294,
    ],
    [
        0.0,
        0.3220501627838767,
        0.9264030989660912,
        1.1204299598673346,
        1.233917836408565,
    ],
    [
        0.0,
        0.3067803962515829,
        0.5001078696753509,
        0.5897645955485046,
        0.7032771922699782,
    ],
    [
        0.0,
        0.41125092063891144,
        0.7270726962877612,
        0.7303466397619488,
        1.1860255739203647,
    ],
];
const LIN_X: [[f64; 4]; 30] = [
    [
        1.7886284734303186,
        0.43650985051198943,
        0.09649746807200862,
        2.5,
    ],
    [
        -1.8634927033644908,
        -0.27738820251439905,
        -0.35475897926898675,
        2.5,
    ],
    [
        -0.08274148148245977,
        -0.6270006768238473,
        -0.04381816897592824,
        2.5,
    ],
    [
        -0.47721803035950267,
        -1.3138647533626822,
        0.8846223804995846,
        2.5,
    ],
    [
        0.8813180422075299,
        1.7095730636529485,
        0.05003364217686021,
        2.5,
    ],
    [
        -0.40467741460089085,
        -0.5453599476195304,
        -1.5464773155829683,
        2.5,
    ],
    [
        0.9823674342581601,
        -1.1010676301114757,
        -1.1850465270201729,
        2.5,
    ],
    [
        -0.20564989942254108,
        1.4861483550745902,
        0.23671626722691233,
        2.5,
    ],
    [
        -1.0237851399264681,
        -0.7129932001120494,
        0.6252449661628293,
        2.5,
    ],
    [
        -0.1605133631869239,
        -0.76883635031923,
        -0.23003072227793905,
        2.5,
    ],
    [
        0.7450562664053708,
        1.9761107831263025,
        -1.244123328955937,
        2.5,
    ],
    [
        -0.6264169111883692,
        -0.8037660945765764,
        -2.4190831731786697,
        2.5,
    ],
    [
        -0.9237920216957886,
        -1.0238757608428377,
        1.1239779589574683,
        2.5,
    ],
    [
        -0.1319142328009009,
        -1.6232854458352473,
        0.6466754522701722,
        2.5,
    ],
    [
        -0.35627075944674486,
        -1.7431410369534588,
        -0.5966496416841992,
        2.5,
    ],
    [
        -0.5885943796882429,
        -0.8738822977622994,
        0.02971381536101662,
        2.5,
    ],
    [
        -2.248257767576606,
        -0.2677618648460562,
        1.0131834418864945,
        2.5,
    ],
    [
        0.8527978409541495,
        1.1081874999349925,
        1.1193906553188915,
        2.5,
    ],
    [
        1.4875431319925396,
        -1.118300684400365,
        0.845833407057182,
        2.5,
    ],
    [
        -1.8608895289421137,
        -0.6028851040072183,
        -1.9144720434058142,
        2.5,
    ],
    [
        1.0481475122462551,
        1.3337378194424867,
        -0.1974146791582499,
        2.5,
    ],
    [
        1.7746450314059348,
        -0.6747275103117134,
        0.15061686536502228,
        2.5,
    ],
    [
        0.15294570276248168,
        -1.0641952739365244,
        0.43794661128008205,
        2.5,
    ],
    [
        1.9389784604004943,
        -1.0249308746080865,
        0.8993384458408142,
        2.5,
    ],
    [
        -0.15450685189928748,
        1.7696273032937428,
        0.48378834760053036,
        2.5,
    ],
    [
        0.6762163998630621,
        0.6431632805957185,
        0.2490867067258341,
        2.5,
    ],
    [
        -1.395763502640675,
        1.3916629077448075,
        -1.3706690125520165,
        2.5,
    ],
    [
        0.2385631924059012,
        0.6140770877540938,
        -0.8379122727022941,
        2.5,
    ],
    [
        0.14506321410352788,
        1.1678822863016418,
        -0.024104470071230052,
        2.5,
    ],
    [
        -0.8886574178529492,
        -2.915737751792712,
        -0.9718405025726093,
        2.5,
    ],
];
const LIN_ACTIONS: [u32; 30] = [
    2, 0, 0, 0, 1, 0, 1, 2, 0, 2, 1, 0, 1, 1, 0, 2, 1, 1, 1, 0, 0, 0, 0, 2, 0, 1, 2, 0, 0, 0,
];
const LIN_COEF: [[f64; 5]; 3] = [
    [
        0.46515620896103316,
        -0.07060565864265203,
        -0.07203429927913119,
        -0.1495940348886807,
        0.0,
    ],
    [
        0.3266967880379064,
        0.03641565158195712,
        0.038521979762733485,
        0.14004536317040586,
        0.0,
    ],
    [
        0.20814700300106043,
        0.03419000706069496,
        0.033512319516397666,
        0.00954867171827481,
        0.0,
    ],
];
const LIN_MSE: f64 = 0.1843223476228838;
// CartPole: 30030 rows
const CARTPOLE_SINGLE_FEATURE_TREES: [[usize; 3]; 4] = [
    [30049, 2714, 15025],
    [13935, 99, 6968],
    [28947, 106, 14474],
    [14061, 78, 7031],
];
const CARTPOLE_KNN_SUM: f64 = 14988.0;
const CARTPOLE_KNN_ABOVE_HALF: usize = 14979;
