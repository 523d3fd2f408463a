//! One EFS evolution (50 generations, 10 features of size ≤ 8, all 19 operators, every action)
//! on a 100-episode behaviour dataset, single-threaded — the figure to compare with the
//! paper's Table 8 (Python: CartPole 179.5 s, Acrobot 50.5 s, MountainCar 20.9 s,
//! Industrial Benchmark 1014.5 s).
//!
//! `cargo bench -p efs-core --bench efs_evolve`. The behaviour comes from the simple rule
//! teachers of `common/teachers.rs` (the running time depends on the number of rows and
//! actions, not on who acted).

mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use efs_core::efs::{EfsParams, evolve_all};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("efs_evolve_50_generations");
    group.sample_size(10);
    let params = EfsParams::default().check().expect("defaults are valid");
    common::on_each_teacher(&mut group, |rec| {
        evolve_all(&rec.samples(), &params, 1).expect("evolves")
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
