//! What the evolution benches `efs_evolve` and `gp` share, so that they time EFS and GP on
//! the same data in the same way.

pub mod teachers;

use criterion::BenchmarkGroup;
use criterion::measurement::WallTime;
use efs_core::efs::Recording;
use efs_core::efs::derive::protocol_env_options;
use efs_core::env;

/// Times `evolve` in `group`, single-threaded, on 100 episodes (seeds from 10 000, the
/// protocol's options) of each of the four teachers.
pub fn on_each_teacher<R: Send>(
    group: &mut BenchmarkGroup<'_, WallTime>,
    evolve: impl Fn(&Recording) -> R + Sync,
) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    for (id, teacher) in teachers::TEACHERS {
        let opts = protocol_env_options(id);
        let make = || env::make(id, &opts).expect("registered");
        let rec = Recording::record(&make, &teacher, 100, 10_000).expect("recording");
        group.bench_function(format!("{id}_{}_rows", rec.actions.len()), |b| {
            b.iter(|| pool.install(|| evolve(&rec)))
        });
    }
}
