//! Teacher steps per second: the shipped CartPole teacher (4 → 256 → 256 → 2) playing 20
//! episodes of 1001 steps through `efs_core`'s parallel rollout, in the process's default rayon
//! pool (what a user gets with nothing set; run it without `RAYON_NUM_THREADS`), in a pool of
//! one thread and in a pool of two. `plain` is what `Teacher::act` runs (`Mlp::forward_one`);
//! `candle` is the tensor path it replaced (`Mlp::forward_one_candle`), which reads
//! `/proc/cpuinfo` on every matmul when `RAYON_NUM_THREADS` is unset. `lockstep` steps the
//! episodes together and asks the teacher once per step for all of them
//! (`Teacher::act_rows`, one batched forward pass): `lockstep` in the rollout's own batches
//! (`batch_size`: 3 episodes for 20), `lockstep 20` with all 20 in one batch.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use efs_core::env::rollout::{batch_size, rollout, rollout_rows};
use efs_core::env::{EnvOptions, make};
use efs_core::ops::argmax_f32;
use efs_teacher::teacher::Backend;

const EPISODES: usize = 20;
const MAX_STEPS: usize = 1001;

fn teacher_steps(c: &mut Criterion) {
    let teacher = efs_teacher::shipped::load("cartpole")
        .expect("cartpole is shipped")
        .expect("the built-in teacher loads");
    let Backend::Candle(mlp) = teacher.backend() else {
        panic!("the shipped teacher is a candle MLP")
    };
    let opts = EnvOptions {
        max_steps: Some(MAX_STEPS),
        ..EnvOptions::default()
    };
    let mk = move || make("cartpole", &opts).expect("cartpole");
    let norm = teacher.norm();
    let plain = |obs: &[f64]| {
        let mut x = Vec::new();
        norm.apply(obs, &mut x);
        argmax_f32(&mlp.forward_one(&x).expect("scores"))
    };
    let candle = |obs: &[f64]| {
        let mut x = Vec::new();
        norm.apply(obs, &mut x);
        argmax_f32(&mlp.forward_one_candle(&x).expect("scores"))
    };
    // Every episode lasts 1001 steps with this teacher; checked once, not assumed.
    let steps: usize = rollout(&mk, &plain, EPISODES, 0)
        .expect("rollout")
        .lengths
        .iter()
        .sum();
    let mut group = c.benchmark_group("teacher_steps");
    group.throughput(Throughput::Elements(steps as u64));
    group.sample_size(10);
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .expect("a rayon pool")
    };
    let (one, two) = (pool(1), pool(2));
    for (name, policy) in [
        ("plain", &plain as &(dyn Fn(&[f64]) -> usize + Sync)),
        ("candle", &candle),
    ] {
        let run = || rollout(&mk, policy, EPISODES, 0).expect("rollout");
        group.bench_function(format!("{name}/default"), |b| b.iter(run));
        group.bench_function(format!("{name}/1 thread"), |b| b.iter(|| one.install(run)));
        group.bench_function(format!("{name}/2 threads"), |b| b.iter(|| two.install(run)));
    }
    let rows = |obs: &[f64], actions: &mut [usize]| {
        teacher.act_rows(obs, actions).expect("scores");
    };
    for (name, batch) in [
        ("lockstep".to_string(), batch_size(EPISODES)),
        (format!("lockstep {EPISODES}"), EPISODES),
    ] {
        let run = || rollout_rows(&mk, &rows, EPISODES, 0, batch).expect("rollout");
        assert_eq!(
            run().lengths.iter().sum::<usize>(),
            steps,
            "the same episodes"
        );
        group.bench_function(format!("{name}/1 thread"), |b| b.iter(|| one.install(run)));
        group.bench_function(format!("{name}/2 threads"), |b| b.iter(|| two.install(run)));
    }
    group.finish();
}

criterion_group!(benches, teacher_steps);
criterion_main!(benches);
