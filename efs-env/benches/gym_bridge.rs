//! Steps per second through the Gymnasium bridge against a plain Python loop of `env.step`
//! on the same environment, with the same one-line policy and the same episodes (episode i
//! from `reset(seed=i)`, run to its end).
//!
//! `EFS_PYTHON=.venv/bin/python cargo bench -p efs-env --bench gym_bridge` prints one table
//! row per case (the best of three alternating rounds of each run); the README quotes it.
//! The issue's targets: at least 0.8× the plain loop with one worker and 1.6× with two. The
//! plain loop is also timed with a fresh instance per episode, which the bridge makes (the
//! work of a `make`, which dominates short episodes).

use std::process::Command;
use std::time::Instant;

use efs_env::gym::{GymEnvs, GymOptions, default_python};
use efs_env::rollout::rollout_source;
use efs_env::source::EnvSource as _;

/// An environment, its kwargs, the policy (a Python expression in `o`, and the same rule in
/// Rust) and the number of episodes.
struct Case {
    id: &'static str,
    kwargs: &'static str,
    python_policy: &'static str,
    policy: fn(&[f64]) -> usize,
    episodes: usize,
}

const CASES: &[Case] = &[
    Case {
        id: "CartPole-v1",
        kwargs: r#"{"max_episode_steps": 1001}"#,
        python_policy: "int(o[2] + 0.5 * o[3] > 0)",
        policy: |o| usize::from(o[2] + 0.5 * o[3] > 0.0),
        episodes: 200,
    },
    Case {
        // Short episodes: a reset (a fresh `make`) every ten steps or so.
        id: "CartPole-v1",
        kwargs: "{}",
        python_policy: "0",
        policy: |_| 0,
        episodes: 2000,
    },
    Case {
        id: "MountainCar-v0",
        kwargs: "{}",
        python_policy: "2 if o[1] >= 0 else 0",
        policy: |o| if o[1] >= 0.0 { 2 } else { 0 },
        episodes: 200,
    },
];

/// The plain loop, `reset(seed=i)` per episode; steps and seconds. With `fresh`, each
/// episode has an instance of its own, made as the bridge makes them (the bridge's rule:
/// episode i never sees what an earlier episode left in an instance); without, one
/// instance serves every episode (the issue's baseline).
fn plain_python(case: &Case, fresh: bool) -> (u64, f64) {
    let make = |extra: &str| {
        format!(
            "gym.make({:?}{extra}, **json.loads({:?}))",
            case.id, case.kwargs
        )
    };
    let (once, per_episode) = if fresh {
        ("None".to_string(), make(", disable_env_checker=True"))
    } else {
        (make(""), "env".to_string())
    };
    let script = format!(
        "import json, time, gymnasium as gym\n\
         env = {once}\n\
         steps = 0\n\
         t = time.perf_counter()\n\
         for i in range({n}):\n\
         \x20   env = {per_episode}\n\
         \x20   o, _ = env.reset(seed=i)\n\
         \x20   done = False\n\
         \x20   while not done:\n\
         \x20       o, r, term, trunc, _ = env.step({policy})\n\
         \x20       steps += 1\n\
         \x20       done = term or trunc\n\
         print(steps, time.perf_counter() - t)\n",
        n = case.episodes,
        policy = case.python_policy
    );
    let out = Command::new(default_python())
        .args(["-c", &script])
        .output()
        .expect("python (set EFS_PYTHON)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut cells = text.split_whitespace();
    let steps = cells.next().and_then(|s| s.parse().ok()).expect("steps");
    let secs = cells.next().and_then(|s| s.parse().ok()).expect("seconds");
    (steps, secs)
}

/// The bridge with `threads` workers (one per thread); steps and seconds, the workers'
/// start-up excluded, as the plain loop's interpreter start-up is.
fn bridged(case: &Case, threads: usize) -> (u64, f64) {
    let mut o = GymOptions::new(case.id);
    o.kwargs = serde_json::from_str(case.kwargs).expect("kwargs");
    let envs = GymEnvs::start(&o).unwrap_or_else(|e| panic!("{e} (set EFS_PYTHON)"));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool");
    let act = |obs: &[f64], a: &mut [usize]| {
        let d = obs.len() / a.len().max(1);
        for (row, x) in obs.chunks_exact(d).zip(a.iter_mut()) {
            *x = (case.policy)(row);
        }
    };
    let batch = pool.install(|| envs.batch_size(case.episodes));
    // Warm up the workers (each thread's first batch starts one).
    pool.install(|| rollout_source(&envs, &act, threads, 0, 1))
        .expect("warm-up");
    let t = Instant::now();
    let r = pool
        .install(|| rollout_source(&envs, &act, case.episodes, 0, batch))
        .expect("rollout");
    let secs = t.elapsed().as_secs_f64();
    (r.lengths.iter().sum::<usize>() as u64, secs)
}

fn main() {
    println!(
        "| environment | policy | episodes | steps | plain Python loop | same, fresh instances \
         | 1 worker | 2 workers |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|");
    // The machine's speed drifts: the three runs alternate, ROUNDS times, and each keeps its
    // fastest round.
    const ROUNDS: usize = 3;
    for case in CASES {
        let [mut py, mut fresh, mut t1, mut t2] = [f64::INFINITY; 4];
        let mut steps = 0;
        for _ in 0..ROUNDS {
            let (s0, t) = plain_python(case, false);
            py = py.min(t);
            let (sf, t) = plain_python(case, true);
            fresh = fresh.min(t);
            assert_eq!(s0, sf, "{}: fresh instances ran other episodes", case.id);
            let (s1, t) = bridged(case, 1);
            t1 = t1.min(t);
            let (s2, t) = bridged(case, 2);
            t2 = t2.min(t);
            assert_eq!(
                (s0, s0),
                (s1, s2),
                "{}: the bridge ran other episodes",
                case.id
            );
            steps = s0;
        }
        let rate = |t: f64| steps as f64 / t / 1000.0;
        println!(
            "| {} {} | `{}` | {} | {steps} | {:.0} k/s | {:.0} k/s ({:.2}×) | {:.0} k/s ({:.2}×) \
             | {:.0} k/s ({:.2}×) |",
            case.id,
            case.kwargs,
            case.python_policy,
            case.episodes,
            rate(py),
            rate(fresh),
            py / fresh,
            rate(t1),
            py / t1,
            rate(t2),
            py / t2
        );
    }
}
