//! The reward refinement's cost: one candidate (the shipped policy's mean return on `derive`'s
//! 500 refinement episodes, in parallel like the search runs it) per environment, and a whole
//! small refinement (60 candidates) on MountainCar. A full refinement costs about its
//! candidates (at most 3000, and at most 5·10⁸ environment steps) times the first number;
//! `derive`'s REPORT.md has the measured wall time in its "Time per stage" table.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use efs_core::efs::derive::protocol_env_options;
use efs_core::efs::evaluator::{Evaluator, SeedPlan};
use efs_core::efs::refine::{self, RefineParams};
use efs_core::efs::{Recording, Samples};
use efs_core::policy::{ValidPolicy, load_policy};

/// The shipped policy of `env` (generated/<env>/policy.json).
fn shipped(env: &str) -> ValidPolicy {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../generated")
        .join(env)
        .join("policy.json");
    load_policy(&path).expect("the shipped policy loads")
}

fn evaluator(env: &str) -> Evaluator {
    Evaluator::new(env, &protocol_env_options(env), SeedPlan::protocol(100)).expect("known env")
}

fn one_candidate(c: &mut Criterion) {
    let mut group = c.benchmark_group("refine_candidate");
    group.sample_size(10);
    for env in ["cartpole", "acrobot", "mountaincar", "industrial-benchmark"] {
        let (ev, policy) = (evaluator(env), shipped(env));
        let episodes = ev.seeds().refine;
        group.bench_function(env, |b| {
            b.iter(|| black_box(ev.mean_return(&policy, episodes).expect("runs")))
        });
    }
    group.finish();
}

/// The states the shipped MountainCar policy visits, as the data the basis is fitted on.
fn visited(ev: &Evaluator, policy: &ValidPolicy) -> Recording {
    let act = |obs: &[f64], a: &mut [usize]| policy.act_rows(obs, a);
    Recording::record_source(ev.source(), &act, None, 20, 10_000).expect("valid actions")
}

fn small_refinement(c: &mut Criterion) {
    let mut group = c.benchmark_group("refine_search");
    group.sample_size(10);
    let (ev, policy) = (evaluator("mountaincar"), shipped("mountaincar"));
    let rec = visited(&ev, &policy);
    let samples: Samples<'_> = rec.samples();
    let basis = refine::Whitening::new(&policy, &samples);
    let params = RefineParams {
        evaluations: 60,
        ..RefineParams::default()
    };
    group.bench_function("mountaincar_60_candidates", |b| {
        b.iter(|| {
            black_box(
                refine::refine(&ev, &policy, &basis, &params, 1, &|_| {}, &|| {}).expect("runs"),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, one_candidate, small_refinement);
criterion_main!(benches);
