//! Single-thread throughput of the Industrial Benchmark: steps per second with uniformly
//! random discrete actions and the live generator (episodes of 1000 steps, each reset
//! included in the time).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use efs_env::Env;
use efs_env::ib::{IbConfig, IndustrialBenchmark, N_ACTIONS};

/// Steps per benchmark iteration.
const STEPS: u64 = 10_000;

fn ib_steps(c: &mut Criterion) {
    let mut env = IndustrialBenchmark::new(IbConfig::default()).expect("default config is valid");
    let mut obs = [0.0; 6];
    env.reset(Some(1), &mut obs);
    // A xorshift64 stream for the actions, separate from the environment's generator.
    let mut x = 0x9e37_79b9_7f4a_7c15_u64;
    let mut group = c.benchmark_group("ib");
    group.throughput(Throughput::Elements(STEPS));
    group.bench_function("random_discrete_steps", |b| {
        b.iter(|| {
            let mut total = 0.0;
            for _ in 0..STEPS {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                let action = (((x >> 32) * N_ACTIONS as u64) >> 32) as usize;
                let r = env.step(action, &mut obs).expect("valid action");
                total += r.reward;
                if r.truncated {
                    env.reset(None, &mut obs);
                }
            }
            black_box(total)
        })
    });
    group.finish();
}

criterion_group!(benches, ib_steps);
criterion_main!(benches);
