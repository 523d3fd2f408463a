//! Genetic programming: the variation operators, determinism, learning a known rule, the
//! structure metrics on hand-built trees, and degenerate data.

use efs_core::dag::{Dag, Node, NodeId};
use efs_core::efs::{EfsError, PolicyMeta, Samples, job_rng};
use efs_core::gp::{self, Forest, GpParams, ValidGpParams};
use efs_core::infix::parse_into;
use efs_core::ops::Op;
use efs_core::policy::{PolicyBuilder, ValidPolicy};

fn params(f: impl FnOnce(&mut GpParams)) -> ValidGpParams {
    let mut p = GpParams::default();
    f(&mut p);
    p.check().unwrap()
}

/// A node's label in preorder listings: the operator, or the leaf itself.
fn label(dag: &Dag, id: NodeId) -> String {
    match *dag.node(id) {
        Node::Input(k) => format!("x{k}"),
        Node::Const(c) => format!("#{c}"),
        Node::Unary(op, _) | Node::Binary(op, _, _) => format!("{op}/{}", op.arity()),
    }
}

fn preorder(forest: &Forest, root: NodeId) -> Vec<String> {
    (0..forest.dag().size(root))
        .map(|i| label(forest.dag(), forest.nth_position(root, i).node))
        .collect()
}

#[test]
fn ramped_half_and_half_covers_every_height() {
    let p = params(|_| {});
    let mut forest = Forest::new(4, &p);
    let mut rng = job_rng(1, 0);
    let trees = forest.ramped(&mut rng, 200);
    let mut per_height = [0usize; 7];
    for (i, &t) in trees.iter().enumerate() {
        let h = forest.height(t);
        // Tree i gets height 2 + (i / 2) % 5; even indices are full, odd ones grown.
        let target = 2 + ((i / 2) % 5) as u32;
        let shape = gp::shape(forest.dag(), t);
        if i % 2 == 0 {
            assert_eq!(h, target, "full tree {i}");
            assert_eq!(
                shape.weighted_leaves,
                shape.leaves * u64::from(target + 1),
                "every leaf of a full tree is at the bottom"
            );
        } else {
            assert!((2..=target).contains(&h), "grown tree {i}: height {h}");
        }
        per_height[h as usize] += 1;
    }
    assert_eq!(per_height[..2], [0, 0]);
    assert!(per_height[2..].iter().all(|&c| c >= 20), "{per_height:?}");
    let mut distinct = trees.clone();
    distinct.sort();
    distinct.dedup();
    assert_eq!(distinct.len(), trees.len(), "initial trees are distinct");
}

#[test]
fn crossover_keeps_the_height_limit_by_kozas_rule() {
    let p = params(|p| {
        p.max_height = 4;
        p.init_min_height = 2;
        p.init_max_height = 4;
    });
    let mut forest = Forest::new(3, &p);
    let mut rng = job_rng(2, 0);
    let trees = forest.ramped(&mut rng, 60);
    let (mut kept_parent, mut swapped) = (0, 0);
    for i in 0..400 {
        let (a, b) = (trees[i % 60], trees[(i * 7 + 3) % 60]);
        let (c1, c2) = forest.crossover(&mut rng, a, b);
        for (c, parent) in [(c1, a), (c2, b)] {
            assert!(forest.height(c) <= 4, "height {}", forest.height(c));
            assert!(forest.within_limits(c));
            if c == parent {
                kept_parent += 1;
            } else {
                swapped += 1;
            }
        }
        if c1 != a && c2 != b {
            // A swap moves nodes between the parents: the total size is unchanged.
            let size = |t| forest.dag().size(t);
            assert_eq!(size(c1) + size(c2), size(a) + size(b));
        }
    }
    assert!(kept_parent > 50, "deep swaps are refused ({kept_parent})");
    assert!(swapped > 300, "most swaps happen ({swapped})");
}

#[test]
fn crossover_at_the_limit_returns_the_parents() {
    // Two chains of height 3 under a limit of 3: only swaps that keep the height succeed.
    let p = params(|p| {
        p.max_height = 3;
        p.mutation_max_height = 2;
        p.init_min_height = 1;
        p.init_max_height = 3;
        p.operators = vec![Op::Sin, Op::Cos];
    });
    let mut forest = Forest::new(2, &p);
    let chain = |op: Op, k: u32, forest: &mut Forest| {
        let mut t = forest.add(Node::Input(k));
        for _ in 0..3 {
            t = forest.add(Node::Unary(op, t));
        }
        t
    };
    let a = chain(Op::Sin, 0, &mut forest);
    let b = chain(Op::Cos, 1, &mut forest);
    let mut rng = job_rng(3, 0);
    let (mut refused, mut shorter) = (0, 0);
    for _ in 0..200 {
        let (c1, c2) = forest.crossover(&mut rng, a, b);
        // A point at depth d holds a chain of height 3 - d: a swap from a shallower point
        // into a deeper one would exceed the limit and gives the parent back.
        for (c, parent) in [(c1, a), (c2, b)] {
            assert!(forest.height(c) <= 3);
            refused += usize::from(c == parent);
            shorter += usize::from(forest.height(c) < 3);
        }
        // At most one of the two offspring is refused: the one whose point is deeper
        // receives the longer chain; the other receives a shorter one (or, at equal
        // depths, both swaps succeed).
        assert!(c1 != a || c2 != b);
    }
    assert!(
        refused > 20 && shorter > 20,
        "{refused} refused, {shorter} shorter"
    );
}

#[test]
fn subtree_mutation_stays_within_limits() {
    let p = params(|p| {
        p.max_height = 6;
        p.mutation_max_height = 4;
    });
    let mut forest = Forest::new(4, &p);
    let mut rng = job_rng(4, 0);
    let trees = forest.ramped(&mut rng, 50);
    let mut changed = 0;
    for i in 0..300 {
        let parent = trees[i % 50];
        let child = forest.subtree_mutation(&mut rng, parent);
        assert!(forest.height(child) <= 6);
        changed += usize::from(child != parent);
    }
    assert!(changed > 200, "{changed} of 300 mutations changed the tree");
}

#[test]
fn point_mutation_changes_one_node_and_keeps_the_shape() {
    let p = params(|p| p.constant_jitter = 0.1);
    let mut forest = Forest::new(4, &p);
    let mut rng = job_rng(5, 0);
    let trees = forest.ramped(&mut rng, 50);
    let mut changed = 0;
    for i in 0..300 {
        let parent = trees[i % 50];
        let child = forest.point_mutation(&mut rng, parent);
        let (dag, size) = (forest.dag(), forest.dag().size(parent));
        assert_eq!(dag.size(child), size);
        assert_eq!(forest.height(child), forest.height(parent));
        let (before, after) = (preorder(&forest, parent), preorder(&forest, child));
        let diffs: Vec<usize> = (0..before.len())
            .filter(|&j| before[j] != after[j])
            .collect();
        assert!(diffs.len() <= 1, "{before:?} -> {after:?}");
        for &j in &diffs {
            let (x, y) = (&before[j], &after[j]);
            let arity = |s: &str| s.split('/').nth(1).map(str::to_owned);
            assert_eq!(arity(x), arity(y), "same arity: {x} -> {y}");
            if let (Some(cx), Some(cy)) = (x.strip_prefix('#'), y.strip_prefix('#')) {
                let (cx, cy): (f64, f64) = (cx.parse().unwrap(), cy.parse().unwrap());
                assert!((cx - cy).abs() <= 0.1 * 3f64.sqrt() + 1e-12, "{cx} -> {cy}");
            }
        }
        changed += diffs.len();
    }
    assert!(
        changed > 240,
        "{changed} of 300 point mutations changed a node"
    );
}

#[test]
fn params_are_checked() {
    let bad = |f: fn(&mut GpParams)| {
        let mut p = GpParams::default();
        f(&mut p);
        match p.check() {
            Err(EfsError::Param(m)) => m,
            other => panic!("accepted: {other:?}"),
        }
    };
    assert!(bad(|p| p.p_crossover = 0.5).contains("must be 1"));
    assert!(bad(|p| p.p_internal = 1.5).contains("p_internal"));
    assert!(bad(|p| p.population = 0).contains("population"));
    assert!(bad(|p| p.tournament = 0).contains("tournament"));
    assert!(bad(|p| p.init_max_height = 30).contains("init_max_height"));
    assert!(bad(|p| p.max_height = 256).contains("max_height"));
    assert!(bad(|p| p.max_size = 0).contains("max_size"));
    assert!(bad(|p| p.constants = Some((1.0, -1.0))).contains("constants"));
    assert!(bad(|p| p.constant_jitter = f64::NAN).contains("constant_jitter"));
    assert!(bad(|p| p.holdout_fraction = 1.0).contains("holdout_fraction"));
    assert!(bad(|p| p.elitism = 301).contains("elitism"));
    let ok = GpParams {
        operators: vec![Op::Mul, Op::Add, Op::Mul],
        ..GpParams::default()
    }
    .check()
    .unwrap();
    assert_eq!(ok.operators, [Op::Add, Op::Mul]);
}

/// Rows with x0 in [-1, 1], a distractor x1 and a constant x2; 20 rows per episode.
fn synthetic(n: usize, rule: fn(f64) -> u32) -> (Vec<Vec<f64>>, Vec<u32>, Vec<u32>) {
    let x0: Vec<f64> = (0..n)
        .map(|i| ((i * 37) % 101) as f64 / 50.0 - 1.0)
        .collect();
    let x1: Vec<f64> = (0..n).map(|i| ((i * 13) % 17) as f64 / 8.0 - 1.0).collect();
    let actions = x0.iter().map(|&v| rule(v)).collect();
    let episodes = (0..n).map(|i| (i / 20) as u32).collect();
    (vec![x0, x1, vec![5.0; n]], actions, episodes)
}

fn meta(n_actions: usize, ops: &[Op]) -> PolicyMeta {
    PolicyMeta {
        env: "none".into(),
        observations: vec!["a".into(), "b".into(), "c".into()],
        actions: (0..n_actions).map(|a| format!("act{a}")).collect(),
        operators: ops.to_vec(),
        provenance: Default::default(),
    }
}

fn accuracy(p: &ValidPolicy, data: &Samples<'_>) -> f64 {
    let hits = (0..data.n_rows())
        .filter(|&i| {
            let obs: Vec<f64> = data.columns.iter().map(|c| c[i]).collect();
            p.act(&obs) as u32 == data.actions[i]
        })
        .count();
    hits as f64 / data.n_rows() as f64
}

/// The paper's imitation error, computed by the policy interpreter.
fn interpreter_mse(p: &ValidPolicy, data: &Samples<'_>) -> f64 {
    let inputs: Vec<&[f64]> = data.columns.iter().map(Vec::as_slice).collect();
    let scores = p.scores_batch(&inputs);
    let mut sq = 0.0;
    for (a, s) in scores.iter().enumerate() {
        for (i, &v) in s.iter().enumerate() {
            let t = f64::from(u8::from(data.actions[i] as usize == a));
            sq += (v - t) * (v - t);
        }
    }
    sq / (data.n_rows() * data.n_actions) as f64
}

#[test]
fn learns_the_indicator_of_a_threshold() {
    let (cols, actions, episodes) = synthetic(2000, |v| u32::from(v > 0.0));
    let data = Samples {
        columns: &cols,
        actions: &actions,
        episodes: &episodes,
        n_actions: 2,
        commands: None,
    };
    let ops = [Op::Add, Op::Sub, Op::Mul, Op::Max, Op::Min, Op::Logistic];
    let p = params(|p| {
        p.population = 200;
        p.generations = 20;
        p.operators = ops.to_vec();
    });
    let evo = gp::evolve_all(&data, &p, 11).unwrap();
    let fitted = gp::fit_policy(&evo, &data, &meta(2, &ops)).unwrap();
    assert!(fitted.mse < 0.05, "imitation MSE {}", fitted.mse);
    let acc = accuracy(&fitted.policy, &data);
    assert!(acc > 0.95, "accuracy {acc}");
    // The constant predictor's error is 0.25: GP is far below it.
    for r in &evo.runs {
        assert_eq!(r.train_mse.len(), 21);
        assert_eq!(r.holdout_mse.len(), 21);
        assert!(r.train_mse[0] <= 0.25 + 1e-9, "{}", r.train_mse[0]);
        let best = r.holdout_mse[r.best_generation];
        assert!(r.holdout_mse.iter().all(|&h| h >= best));
        assert!(r.holdout_mse[..r.best_generation].iter().all(|&h| h > best));
        assert_eq!(r.fitness.mse, r.train_mse[r.best_generation]);
        assert!(r.dag.depth(r.best) <= 26, "max height 25");
    }
    // The GP's own column evaluation agrees with the interpreter.
    assert_eq!(fitted.mse, interpreter_mse(&fitted.policy, &data));
    assert_eq!(fitted.n_evolved, 2);
    // Heads are `0 + 1 · tree`.
    for (a, head) in fitted.policy.heads().iter().enumerate() {
        assert_eq!(fitted.policy.intercept(a), 0.0);
        assert_eq!(head.len(), 1);
        assert_eq!(head[0].1, 1.0);
    }
}

#[test]
fn linear_scaling_fits_the_heads() {
    let (cols, actions, episodes) = synthetic(600, |v| u32::from(v > 0.2));
    let data = Samples {
        columns: &cols,
        actions: &actions,
        episodes: &episodes,
        n_actions: 2,
        commands: None,
    };
    let p = params(|p| {
        p.population = 80;
        p.generations = 6;
        p.linear_scaling = true;
    });
    let evo = gp::evolve_all(&data, &p, 3).unwrap();
    let fitted = gp::fit_policy(&evo, &data, &meta(2, &p.operators)).unwrap();
    assert!(fitted.mse < 0.1, "imitation MSE {}", fitted.mse);
    let computed = interpreter_mse(&fitted.policy, &data);
    assert!(
        (fitted.mse - computed).abs() < 1e-12,
        "{} vs {computed}",
        fitted.mse
    );
    assert!(
        (0..2).any(|a| fitted.policy.intercept(a) != 0.0),
        "scaled heads have intercepts"
    );
}

#[test]
fn same_seed_same_bytes_for_any_thread_count_and_cache_size() {
    let (cols, actions, episodes) =
        synthetic(1500, |v| u32::from(v * v > 0.3) + u32::from(v > 0.5));
    let data = Samples {
        columns: &cols,
        actions: &actions,
        episodes: &episodes,
        n_actions: 3,
        commands: None,
    };
    let p = params(|p| {
        p.population = 60;
        p.generations = 8;
        p.elitism = 1;
    });
    let m = meta(3, &p.operators);
    let run = |threads: usize, p: &ValidGpParams, seed: u64| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let evo = gp::evolve_all(&data, p, seed).unwrap();
            let curves: Vec<Vec<f64>> = evo.runs.iter().map(|r| r.holdout_mse.clone()).collect();
            (
                gp::fit_policy(&evo, &data, &m).unwrap().policy.to_json(),
                curves,
            )
        })
    };
    let one = run(1, &p, 7);
    assert_eq!(one, run(2, &p, 7));
    // A cache of a few columns recomputes much more but finds the same trees.
    let tiny = params(|q| {
        q.population = 60;
        q.generations = 8;
        q.elitism = 1;
        q.cache_bytes = 3 * 8 * 1500;
    });
    assert_eq!(one, run(2, &tiny, 7));
    assert_ne!(one.0, run(1, &p, 8).0, "the seed matters");
}

#[test]
fn constant_column_and_single_action() {
    let (cols, actions, episodes) = synthetic(400, |v| u32::from(v * v > 0.25));
    let ops = [Op::Add, Op::Sub, Op::Mul, Op::Square, Op::Max, Op::Min];
    let p = params(|p| {
        p.population = 200;
        p.generations = 15;
        p.operators = ops.to_vec();
    });
    let data = Samples {
        columns: &cols,
        actions: &actions,
        episodes: &episodes,
        n_actions: 2,
        commands: None,
    };
    let fitted = gp::fit_policy(
        &gp::evolve_all(&data, &p, 1).unwrap(),
        &data,
        &meta(2, &ops),
    )
    .unwrap();
    assert!(
        fitted.mse < 0.1,
        "x² > 0.25 with square: mse {}",
        fitted.mse
    );
    // A single action: the policy always takes it, and the trees approach the constant 1.
    let zeros = vec![0u32; actions.len()];
    let data = Samples {
        actions: &zeros,
        n_actions: 1,
        ..data
    };
    let evo = gp::evolve_all(&data, &p, 1).unwrap();
    let fitted = gp::fit_policy(&evo, &data, &meta(1, &ops)).unwrap();
    assert_eq!(fitted.policy.n_actions(), 1);
    assert_eq!(fitted.policy.act(&[0.3, 0.0, 5.0]), 0);
    assert!(fitted.mse < 0.01, "mse {}", fitted.mse);
    // A single episode: no held-out rows, the training error decides.
    let one_episode = vec![0u32; actions.len()];
    let data = Samples {
        episodes: &one_episode,
        ..data
    };
    let evo = gp::evolve_all(&data, &p, 1).unwrap();
    assert_eq!(evo.runs[0].holdout_mse, evo.runs[0].train_mse);
}

#[test]
fn unusable_data_is_refused() {
    let (mut cols, actions, episodes) = synthetic(100, |v| u32::from(v > 0.0));
    let p = params(|p| p.population = 10);
    cols[1][17] = f64::INFINITY;
    let data = Samples {
        columns: &cols,
        actions: &actions,
        episodes: &episodes,
        n_actions: 2,
        commands: None,
    };
    assert_eq!(
        gp::evolve_all(&data, &p, 1).unwrap_err(),
        EfsError::Data("observation 1 is not finite at row 17".into())
    );
    cols[1][17] = 0.0;
    let data = Samples {
        columns: &cols,
        actions: &actions,
        episodes: &episodes,
        n_actions: 1,
        commands: None,
    };
    assert!(
        gp::evolve_all(&data, &p, 1)
            .unwrap_err()
            .to_string()
            .contains("action 1 out of range")
    );
}

#[test]
fn structure_metrics_on_hand_built_trees() {
    let mut dag = Dag::new();
    let names: Vec<String> = vec![];
    let mut check = |src: &str, depth: u32, leaves: u64, weighted: u64| {
        let id = parse_into(&mut dag, src, &names).unwrap();
        assert_eq!(gp::tree_depth(&dag, id), depth, "depth of {src}");
        assert_eq!(gp::leaves(&dag, id), leaves, "leaves of {src}");
        assert_eq!(
            gp::weighted_leaves(&dag, id),
            weighted,
            "weighted leaves of {src}"
        );
    };
    check("x0", 1, 1, 1);
    check("2.5", 1, 1, 1);
    check("x0 + x1", 2, 2, 4);
    // sin at depth 2, its x0 at 3; the constant at 2.
    check("sin(x0) * 3.0", 3, 2, 5);
    // (x0 + x1) occurs twice: under square (leaves at depth 4) and directly (depth 3).
    check("square(x0 + x1) * (x0 + x1)", 4, 4, 14);
    // Leaves at depths 3 (x0 under max), 5 and 5 (x1, x2 under min under cos), 2 (1.0).
    check("max(x0, cos(min(x1, x2))) - 1.0", 5, 4, 15);

    // Sharing is counted per occurrence without expanding: 2^40 leaves at depth 41.
    let mut e = dag.input(0);
    for _ in 0..40 {
        e = dag.binary(Op::Add, e, e);
    }
    assert_eq!(gp::leaves(&dag, e), 1 << 40);
    assert_eq!(gp::weighted_leaves(&dag, e), 41 << 40);
    for _ in 0..100 {
        e = dag.binary(Op::Add, e, e);
    }
    assert_eq!(gp::weighted_leaves(&dag, e), u64::MAX, "saturates");

    // Heads: the forest of their terms.
    let mut b = PolicyBuilder::new("none", &["x0", "x1"], &["a", "b"]);
    b.head(0.5, &[(2.0, "x0"), (-1.0, "sin(x0) * 3.0")])
        .unwrap();
    b.head(0.0, &[]).unwrap();
    let policy = b.build().unwrap();
    let shapes = gp::head_shapes(&policy);
    assert_eq!(
        shapes[0],
        gp::Shape {
            depth: 3,
            leaves: 3,
            weighted_leaves: 6,
            size: 5
        }
    );
    assert_eq!(shapes[1], gp::Shape::default());
    let totals = gp::policy_totals(&policy);
    assert_eq!((totals.depth, totals.weighted_leaves), (3, 6));
}
