//! One GP evolution (the defaults: 50 generations, population 300, maximum height 25, all 19
//! operators, every action) on a 100-episode behaviour dataset, single-threaded — the figure
//! to compare with the paper's Table 8 (Python GP: CartPole 49.9 s, Acrobot 3.2 s,
//! MountainCar 7.8 s, Industrial Benchmark 285.7 s).
//!
//! `cargo bench -p efs-core --bench gp` runs all four; one run takes up to minutes, and
//! criterion repeats it 11 times, so pick environments with a filter, e.g.
//! `cargo bench -p efs-core --bench gp -- acrobot`. The behaviour comes from the simple rule
//! teachers of `common/teachers.rs`, as in `efs_evolve.rs` (the running time depends on the
//! rows, the actions and the trees that evolve, not on who acted).

mod common;

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use efs_core::gp::{GpParams, evolve_all};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("gp_evolve_50_generations");
    group.sample_size(10);
    group.sampling_mode(SamplingMode::Flat);
    let params = GpParams::default().check().expect("defaults are valid");
    common::on_each_teacher(&mut group, |rec| {
        evolve_all(&rec.samples(), &params, 1).expect("evolves")
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
