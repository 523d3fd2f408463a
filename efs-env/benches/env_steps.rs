//! Single-thread environment throughput: steps per second with uniformly random actions,
//! resetting whenever an episode ends (the same protocol as the README's Python figures).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use efs_env::{DISCRETE_ENV_IDS, Env, EnvOptions, make};

/// Steps per measured iteration.
const STEPS: u64 = 10_000;

/// xorshift64: cheap, deterministic action choice.
struct XorShift(u64);

impl XorShift {
    fn below(&mut self, n: usize) -> usize {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 % n as u64) as usize
    }
}

fn run(env: &mut dyn Env, rng: &mut XorShift, obs: &mut [f64], seed: &mut u64) {
    let n = env.n_actions();
    for _ in 0..STEPS {
        let r = env.step(rng.below(n), obs).expect("valid action");
        if r.terminated || r.truncated {
            *seed += 1;
            env.reset(Some(*seed), obs);
        }
    }
    black_box(&*obs);
}

fn env_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("env_steps");
    group.throughput(Throughput::Elements(STEPS));
    for &id in DISCRETE_ENV_IDS {
        let mut env = make(id, &EnvOptions::default()).expect("registered id");
        let mut obs = vec![0.0; env.obs_dim()];
        let mut seed = 0;
        env.reset(Some(seed), &mut obs);
        let mut rng = XorShift(0x9e37_79b9_7f4a_7c15);
        group.bench_function(id, |b| {
            b.iter(|| run(env.as_mut(), &mut rng, &mut obs, &mut seed))
        });
    }
    group.finish();
}

criterion_group!(benches, env_steps);
criterion_main!(benches);
