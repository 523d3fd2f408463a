//! Fit and predict times of the baselines on a 100-episode CartPole behaviour dataset (about
//! 100 000 rows × 4 observations), single-threaded, and how they play: before the timings it
//! prints each baseline's imitation MSE and mean return over 100 evaluation episodes (seeds
//! 0..99, CartPole to 1001 steps).
//!
//! `cargo bench -p efs-core --bench baselines`. The behaviour comes from a simple linear rule
//! (as in `efs_evolve`), not a trained network.

use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use efs_core::baselines::knn::Knn;
use efs_core::baselines::tree::TreeImitator;
use efs_core::baselines::{self, Imitator, Method, imitation_mse};
use efs_core::efs::derive::protocol_env_options;
use efs_core::efs::{PolicyMeta, Recording};
use efs_core::env;

fn cartpole(o: &[f64]) -> usize {
    usize::from(0.1 * o[0] + 0.5 * o[1] + 3.0 * o[2] + o[3] > 0.0)
}

fn bench(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let opts = protocol_env_options("cartpole");
    let make = || env::make("cartpole", &opts).expect("registered");
    let rec = pool
        .install(|| Recording::record(&make, &cartpole, 100, 10_000))
        .expect("recording");
    let data = rec.samples();
    let n = data.n_rows();
    let meta = PolicyMeta {
        env: "cartpole".into(),
        observations: ["x", "x_dot", "theta", "theta_dot"]
            .map(String::from)
            .to_vec(),
        actions: ["left", "right"].map(String::from).to_vec(),
        operators: Vec::new(),
        provenance: Default::default(),
    };
    let teacher =
        pool.install(|| env::rollout::rollout(&make, &cartpole, 100, 0).expect("rollout"));
    println!(
        "cartpole, {n} rows; the rule itself returns {:.3}",
        teacher.mean_return()
    );
    for method in Method::ALL {
        pool.install(|| {
            let t = Instant::now();
            let model = baselines::fit(method, &data, &meta).expect("fits");
            let fit = t.elapsed();
            let t = Instant::now();
            let mse = imitation_mse(model.as_ref(), &data).expect("mse");
            let score = t.elapsed();
            let t = Instant::now();
            let r = env::rollout::rollout(&make, &|o: &[f64]| model.act(o), 100, 0).expect("rollout");
            let play = t.elapsed();
            println!(
                "{method:>17}: fit {fit:>10.3?}, imitation MSE {mse:.6} (scoring {n} rows {score:.3?}), \
                 mean return {:.3} ± {:.3} over 100 episodes ({} steps, {play:.3?})",
                r.mean_return(),
                r.std_return(),
                r.total_steps()
            );
        });
    }
    let tree = pool.install(|| TreeImitator::fit(&data).expect("fits"));
    for (a, t) in tree.trees().iter().enumerate() {
        println!(
            "tree of action {a}: {} nodes, depth {}, {} leaves, Σ leaf depth {}",
            t.node_count(),
            t.depth(),
            t.n_leaves(),
            t.leaf_depth_sum()
        );
    }
    let knn = Knn::fit(&data, 5).expect("fits");
    // Queries: 1000 rows spread over the dataset.
    let queries: Vec<Vec<f64>> = (0..1000)
        .map(|i| rec.columns.iter().map(|c| c[i * n / 1000]).collect())
        .collect();

    let mut group = c.benchmark_group(format!("baselines_cartpole_{n}_rows"));
    group.sample_size(10);
    group.bench_function("tree_fit", |b| {
        b.iter(|| pool.install(|| TreeImitator::fit(&data).expect("fits")))
    });
    group.bench_function("knn_fit", |b| b.iter(|| Knn::fit(&data, 5).expect("fits")));
    group.bench_function("linear_fit", |b| {
        b.iter(|| baselines::linear::fit(&data, &meta).expect("fits"))
    });
    let mut scores = [0.0; 2];
    group.bench_function("tree_scores_1000_queries", |b| {
        b.iter(|| {
            for q in &queries {
                tree.scores_into(q, &mut scores);
            }
            scores
        })
    });
    group.bench_function("knn_scores_1000_queries", |b| {
        b.iter(|| {
            for q in &queries {
                knn.scores_into(q, &mut scores);
            }
            scores
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
