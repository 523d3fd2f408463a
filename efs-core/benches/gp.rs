//! One GP evolution (the defaults: 50 generations, population 300, maximum height 25, all 19
//! operators, every action) on a 100-episode behaviour dataset, single-threaded — the figure
//! to compare with the paper's Table 8 (Python GP: CartPole 49.9 s, Acrobot 3.2 s,
//! MountainCar 7.8 s, Industrial Benchmark 285.7 s).
//!
//! `cargo bench -p efs-core --bench gp` runs all four; one run takes up to minutes, and
//! criterion repeats it 11 times, so pick environments with a filter, e.g.
//! `cargo bench -p efs-core --bench gp -- acrobot`. The behaviour comes from the simple rule
//! teachers of `efs_evolve.rs` (the running time depends on the rows, the actions and the
//! trees that evolve, not on who acted).

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use efs_core::efs::Recording;
use efs_core::efs::derive::protocol_env_options;
use efs_core::env;
use efs_core::gp::{GpParams, evolve_all};

type Teacher = fn(&[f64]) -> usize;

fn cartpole(o: &[f64]) -> usize {
    usize::from(0.1 * o[0] + 0.5 * o[1] + 3.0 * o[2] + o[3] > 0.0)
}
fn acrobot(o: &[f64]) -> usize {
    if o[5] > 0.0 { 2 } else { 0 }
}
fn mountaincar(o: &[f64]) -> usize {
    if o[1] >= 0.0 { 2 } else { 0 }
}
/// A varied Industrial Benchmark behaviour: the action depends on the observation.
fn ib(o: &[f64]) -> usize {
    ((o[1] * 7.0 + o[2] * 3.0 + o[3]) as i64).rem_euclid(27) as usize
}

fn bench(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let mut group = c.benchmark_group("gp_evolve_50_generations");
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    let params = GpParams::default().check().expect("defaults are valid");
    for (id, teacher) in [
        ("cartpole", cartpole as Teacher),
        ("acrobot", acrobot as Teacher),
        ("mountaincar", mountaincar as Teacher),
        ("industrial-benchmark", ib as Teacher),
    ] {
        let opts = protocol_env_options(id);
        let make = || env::make(id, &opts).expect("registered");
        let rec = Recording::record(&make, &teacher, 100, 10_000).expect("recording");
        group.bench_function(format!("{id}_{}_rows", rec.actions.len()), |b| {
            b.iter(|| pool.install(|| evolve_all(&rec.samples(), &params, 1).expect("evolves")))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
