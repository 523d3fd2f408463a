//! The GP baseline on the four environments with simple rule teachers: time (single thread),
//! imitation error, structure and the mean return over 100 evaluation episodes. Slow, so
//! ignored by default; it asserts only that the run works and prints the figures:
//!
//! `RAYON_NUM_THREADS=1 cargo test --release -p efs-core --test gp_report -- --ignored --nocapture`
//!
//! `EFS_GP_ENVS=cartpole,acrobot` restricts the environments, `EFS_GP_GENERATIONS=n` and
//! `EFS_GP_POPULATION=n` change the run, `EFS_GP_CACHE_MB=n` the column cache.

#[path = "../benches/common/teachers.rs"]
mod teachers;

use std::time::Instant;

use efs_core::efs::derive::protocol_env_options;
use efs_core::efs::evaluator::{Episodes, Evaluator, SeedPlan};
use efs_core::efs::{PolicyMeta, Recording};
use efs_core::env;
use efs_core::gp::{self, GpParams};

fn var(name: &str) -> Option<usize> {
    std::env::var(name)
        .ok()
        .map(|v| v.parse().expect("a number"))
}

#[test]
#[ignore = "minutes of work; run with --ignored --nocapture"]
fn gp_on_the_four_environments() {
    let only = std::env::var("EFS_GP_ENVS").ok();
    let defaults = GpParams::default();
    let params = GpParams {
        generations: var("EFS_GP_GENERATIONS").unwrap_or(defaults.generations),
        population: var("EFS_GP_POPULATION").unwrap_or(defaults.population),
        cache_bytes: var("EFS_GP_CACHE_MB").map_or(defaults.cache_bytes, |m| m << 20),
        ..defaults
    }
    .check()
    .unwrap();
    // The teachers of the benches `efs_evolve` and `gp`.
    for (id, teacher) in teachers::TEACHERS {
        if only
            .as_ref()
            .is_some_and(|o| !o.split(',').any(|e| e == id))
        {
            continue;
        }
        let opts = protocol_env_options(id);
        let make = || env::make(id, &opts).unwrap();
        let rec = Recording::record(&make, &teacher, 100, 10_000).unwrap();
        let probe = make();
        let meta = PolicyMeta {
            env: id.into(),
            observations: probe.obs_names().iter().map(|s| s.to_string()).collect(),
            actions: probe.action_names().iter().map(|s| s.to_string()).collect(),
            operators: params.operators.clone(),
            provenance: Default::default(),
        };
        let t = Instant::now();
        let evo = gp::evolve_all(&rec.samples(), &params, 1).unwrap();
        let secs = t.elapsed().as_secs_f64();
        let fitted = gp::fit_policy(&evo, &rec.samples(), &meta).unwrap();
        let teacher_return = {
            let r = env::rollout::rollout(&make, &teacher, 100, 0).unwrap();
            r.mean_return()
        };
        let ev = Evaluator::new(id, &opts, SeedPlan::protocol(100)).unwrap();
        let ret = ev
            .mean_return(&fitted.policy, Episodes::new(0, 100))
            .unwrap();
        let totals = gp::policy_totals(&fitted.policy);
        let columns: u64 = evo.runs.iter().map(|r| r.columns_computed).sum();
        let evaluations: u64 = evo.runs.iter().map(|r| r.evaluations).sum();
        println!(
            "{id}: {} rows, {} actions: GP {secs:.1} s, {evaluations} trees scored, \
             {columns} columns computed; imitation MSE {:.5}; mean return {ret:.2} \
             (teacher {teacher_return:.2}); depth sum {}, weighted leaves sum {}, size {}",
            rec.actions.len(),
            rec.n_actions,
            fitted.mse,
            totals.depth,
            totals.weighted_leaves,
            totals.size,
        );
        for (a, r) in evo.runs.iter().enumerate() {
            println!(
                "  action {a}: generation {} chosen, train {:.5} held-out {:.5}, mean size {:.1} at the end",
                r.best_generation,
                r.train_mse[r.best_generation],
                r.holdout_mse[r.best_generation],
                r.mean_size.last().unwrap(),
            );
        }
        assert!(ret.is_finite());
    }
}
