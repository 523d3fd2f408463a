//! Our EFS against the paper authors' Python EFS (github.com/hengzhe-zhang/EFS-RL) on their
//! own CartPole data, per head (one action's regressor), single-threaded, with the settings
//! of their `imitation_learning.py`: 50 generations, 10 features, 10 candidates per
//! generation, operators add, sub, mul, div, and no held-out split (they fit and choose the
//! generation on all rows, so `holdout_fraction` is 0 here).
//!
//! Their `feature_size_limit=8` counts operators (a variable has size 0, `a op b` has
//! size(a) + size(b) + 1), ours counts tree nodes, so their limit is a tree of up to 17
//! nodes. Both readings are timed: `size8_nodes` (our `--feature-size 8`) and
//! `size17_nodes` (what their code allows).
//!
//! ```text
//! git clone https://github.com/hengzhe-zhang/EFS-RL /tmp/efs-rl
//! python3 bench/authors/convert.py /tmp/efs-rl/data/cartpole.pickle /tmp/cartpole_authors.csv
//! EFS_AUTHORS_CSV=/tmp/cartpole_authors.csv cargo bench -p efs-core --bench efs_authors
//! ```
//!
//! `bench/authors/README.md` has the whole protocol, the Python side
//! (`bench/authors/time_authors.py`) and the measured numbers. Without `EFS_AUTHORS_CSV` the
//! bench says so and times nothing (the authors' data is not vendored).

use std::path::Path;

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use efs_core::dataset::read_env_dataset;
use efs_core::efs::{EfsParams, Recording, Split, ValidEfsParams, evolve, evolve_all, job_rng};
use efs_core::env::EnvOptions;
use efs_core::env::source::{EnvSource as _, native};
use efs_core::ops::Op;

/// The environment variable naming the behaviour CSV.
const CSV_VAR: &str = "EFS_AUTHORS_CSV";
/// The authors' data is CartPole: its observation and action names are the CSV's columns.
const ENV_ID: &str = "cartpole";
/// The run seed (ours; theirs is drawn from `np.random.seed(0)` as in their script).
const SEED: u64 = 1;

/// The behaviour read from the CSV, and CartPole's action names (which name the heads).
struct Data {
    rec: Recording,
    action_names: Vec<String>,
}

/// Reads the CSV as CartPole behaviour; every error names the file.
fn load(path: &Path) -> Result<Data, String> {
    let source = native(ENV_ID, &EnvOptions::default()).map_err(|e| e.to_string())?;
    let d = read_env_dataset(path, source.spec(), None).map_err(|e| e.to_string())?;
    if d.is_continuous() {
        return Err(format!("{}: not discrete-action data", path.display()));
    }
    if d.len() < 3 {
        return Err(format!(
            "{}: {} rows; at least 3 are needed",
            path.display(),
            d.len()
        ));
    }
    Ok(Data {
        rec: d.recording(source.spec()),
        action_names: d.action_names,
    })
}

/// The authors' settings with the largest feature at `feature_size` nodes.
fn authors_params(feature_size: u64) -> ValidEfsParams {
    let operators = ["add", "sub", "mul", "div"]
        .map(|n| Op::from_name(n).expect("a built-in operator"))
        .to_vec();
    EfsParams {
        generations: 50,
        feature_number: 10,
        feature_size,
        candidates: 10,
        holdout_fraction: 0.0,
        operators,
    }
    .check()
    .expect("the authors' settings are valid")
}

/// Times [`evolve`] for every head of `data`, for both readings of the size limit.
fn bench_heads(c: &mut Criterion, path: &Path, data: &Data) {
    // `evolve` itself is sequential; the pool keeps the check run below (`evolve_all`,
    // which runs heads in parallel) on one thread too.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a one-thread pool");
    let samples = data.rec.samples();
    let split = Split::new(&samples, 0.0, SEED);
    let mut group = c.benchmark_group("efs_authors_cartpole");
    group.sample_size(10);
    // One evolution takes tens of milliseconds: flat sampling keeps 10 samples within the
    // default measurement time instead of criterion's linear ramp of up to 55 runs.
    group.sampling_mode(SamplingMode::Flat);
    for feature_size in [8, 17] {
        let params = authors_params(feature_size);
        // Validates the data once (a message, not a panic, on bad data) and shows the fit
        // next to the authors' (their script prints R²; training MSE is what both minimise).
        match pool.install(|| evolve_all(&samples, &params, SEED)) {
            Ok(ev) => {
                for (a, r) in ev.regressors.iter().enumerate() {
                    eprintln!(
                        "efs_authors: size {feature_size}, head {a}: best generation {}, \
                         training MSE {:.5}",
                        r.best_generation, r.train_mse[r.best_generation]
                    );
                }
            }
            Err(e) => {
                eprintln!("efs_authors: {}: {e}", path.display());
                std::process::exit(1);
            }
        }
        for (a, name) in data.action_names.iter().enumerate() {
            group.bench_function(format!("size{feature_size}_nodes/head{a}_{name}"), |b| {
                b.iter(|| {
                    pool.install(|| evolve(&split, a, &params, &mut job_rng(SEED, a as u64 + 1)))
                })
            });
        }
    }
    group.finish();
}

/// The bench: the CSV named by [`CSV_VAR`], or a note that there is none.
fn bench(c: &mut Criterion) {
    let Some(path) = std::env::var_os(CSV_VAR) else {
        eprintln!(
            "efs_authors: {CSV_VAR} is not set, so nothing is timed. Set it to a behaviour CSV \
             made by bench/authors/convert.py from the authors' data/cartpole.pickle \
             (see bench/authors/README.md)."
        );
        return;
    };
    let path = Path::new(&path);
    match load(path) {
        Ok(data) => {
            eprintln!(
                "efs_authors: {}: {} rows, {} episodes",
                path.display(),
                data.rec.actions.len(),
                data.rec.samples().episode_ids().len()
            );
            bench_heads(c, path, &data);
        }
        Err(e) => {
            eprintln!("efs_authors: cannot use {CSV_VAR}={}: {e}", path.display());
            std::process::exit(1);
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
