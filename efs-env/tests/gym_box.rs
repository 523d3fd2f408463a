//! The Gymnasium bridge with a 1-D `Box` of actions: `gym:Pendulum-v1` and
//! `gym:MountainCarContinuous-v0` step bit for bit like the native ports for the same
//! float64 commands (every observation, reward and return, over whole episodes, commands
//! beyond the bounds included), the spec carries the bounds, a discrete step of a
//! continuous environment (and the other way round) is refused, and so are action spaces a
//! controller cannot drive (infinite bounds, a 2-D or an integer `Box`).
//!
//! These tests need an interpreter with gymnasium 1.4.0 (`EFS_PYTHON`, else `python3`);
//! they fail, never skip, when it is missing.

use std::sync::Mutex;

use efs_env::gym::{GymEnvs, GymOptions, native_twin, twin};
use efs_env::rollout::{Rollout, rollout_commands, rollout_source};
use efs_env::seeds::splitmix;
use efs_env::source::{EnvSource, native};
use efs_env::{EnvError, EnvOptions};

fn start(id: &str) -> GymEnvs {
    GymEnvs::start(&GymOptions::new(id)).unwrap_or_else(|e| {
        panic!("{e}\n(the bridge tests need gymnasium 1.4.0: set EFS_PYTHON to an interpreter that has it)")
    })
}

/// A uniform number in [0, 1) from the bits of an observation row and `salt`.
fn unit(row: &[f64], salt: u64) -> f64 {
    let h = row
        .iter()
        .fold(splitmix(salt), |h, v| splitmix(h ^ v.to_bits()));
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Pendulum: a torque uniform in [−3, 3], beyond the bounds ±2 a third of the time (the
/// environment clips it).
fn wide_torque(obs: &[f64], c: &mut [f64]) {
    for (row, out) in obs.chunks_exact(3).zip(c.iter_mut()) {
        *out = -3.0 + 6.0 * unit(row, 17);
    }
}

/// MountainCarContinuous: push along the velocity with a random magnitude in [0.3, 1.5)
/// (beyond the bound 1 at times: the penalty is of the command as given): it reaches the
/// goal.
fn pump(obs: &[f64], c: &mut [f64]) {
    for (row, out) in obs.chunks_exact(2).zip(c.iter_mut()) {
        let m = 0.3 + 1.2 * unit(row, 5);
        *out = if row[1] >= 0.0 { m } else { -m };
    }
}

/// One episode from `seed` in a batch of one: every observation the policy saw, every
/// command, and the return and length.
fn trace(source: &dyn EnvSource, act: fn(&[f64], &mut [f64]), seed: u64) -> (Vec<u64>, Rollout) {
    let seen = Mutex::new(Vec::new());
    let record = |obs: &[f64], c: &mut [f64]| {
        act(obs, c);
        let mut s = seen.lock().unwrap();
        s.extend(obs.iter().map(|v| v.to_bits()));
        s.extend(c.iter().map(|v| v.to_bits()));
    };
    let r = rollout_commands(source, &record, 1, seed, 1).unwrap();
    (seen.into_inner().unwrap(), r)
}

fn bits(r: &[f64]) -> Vec<u64> {
    r.iter().map(|v| v.to_bits()).collect()
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

#[test]
fn bridged_continuous_control_steps_like_the_native_ports_bit_for_bit() {
    // (native id, Gymnasium id, the commands, the bounds, the step limit, episodes traced)
    type Case = (
        &'static str,
        &'static str,
        fn(&[f64], &mut [f64]),
        [f64; 2],
        usize,
        u64,
    );
    let cases: [Case; 2] = [
        ("pendulum", "Pendulum-v1", wide_torque, [-2.0, 2.0], 200, 4),
        (
            "mountaincar-continuous",
            "MountainCarContinuous-v0",
            pump,
            [-1.0, 1.0],
            999,
            3,
        ),
    ];
    for (id, gym, act, bounds, max_steps, traced) in cases {
        assert_eq!(twin(id), Some(format!("gym:{gym}").as_str()));
        assert_eq!(native_twin(&format!("gym:{gym}")), Some(id));
        let envs = start(gym);
        let ported = native(id, &EnvOptions::default()).unwrap();
        let spec = envs.spec().clone();
        assert_eq!(spec.id, format!("gym:{gym}"));
        assert_eq!(spec.action_bounds, Some(vec![bounds]));
        assert!(spec.is_continuous());
        assert_eq!(spec.action_dim(), 1);
        assert_eq!(spec.obs_dim(), ported.spec().obs_dim());
        assert_eq!(spec.max_steps, max_steps);
        // Whole episodes, one by one: every observation and command, the return.
        for seed in 100..100 + traced {
            let (want, wr) = trace(&ported, act, seed);
            let (got, gr) = trace(&envs, act, seed);
            assert_eq!(gr.lengths, wr.lengths, "{gym} seed {seed}");
            assert!(got == want, "{gym} seed {seed}: the trajectories differ");
            assert_eq!(bits(&gr.returns), bits(&wr.returns), "{gym} seed {seed}");
        }
        // Many episodes in lockstep batches, on one and two threads.
        let want = rollout_commands(&ported, &act, 16, 7, 5).unwrap();
        for threads in [1, 2] {
            let got = pool(threads)
                .install(|| rollout_commands(&envs, &act, 16, 7, envs.batch_size(16)))
                .unwrap();
            assert_eq!(bits(&got.returns), bits(&want.returns), "{gym}, {threads}");
            assert_eq!(got.lengths, want.lengths, "{gym}, {threads}");
        }
        if id == "mountaincar-continuous" {
            // The pump reaches the goal: episodes terminate before the limit.
            assert!(want.lengths.iter().all(|&l| l < max_steps), "{want:?}");
            assert!(want.min_return() > 0.0, "{want:?}");
        }
        // A discrete rollout of a continuous environment is refused.
        let e = rollout_source(&envs, &|_: &[f64], a: &mut [usize]| a.fill(0), 1, 0, 1)
            .expect_err("a discrete step");
        assert!(matches!(e, EnvError::NeedsCommand { .. }), "{gym}: {e}");
    }
}

#[test]
fn a_discrete_environment_takes_no_commands() {
    let envs = start("CartPole-v1");
    assert_eq!(envs.spec().action_bounds, None);
    let e = rollout_commands(&envs, &|_: &[f64], c: &mut [f64]| c.fill(0.0), 1, 0, 1)
        .expect_err("commands for discrete actions");
    assert!(matches!(e, EnvError::NeedsAction { .. }), "{e}");
}

#[test]
fn action_spaces_a_controller_cannot_drive_are_refused_at_the_handshake() {
    let envs = format!(
        "{}/tests/python/efs_box_envs.py",
        env!("CARGO_MANIFEST_DIR")
    );
    for (id, want) in [
        (
            "EfsBox/Unbounded-v0",
            &[
                "gym:EfsBox/Unbounded-v0: the action space Box(-inf, inf, (1,), float32) has \
                 bounds that are not finite",
                "a controller clips its commands to finite bounds",
            ][..],
        ),
        (
            "EfsBox/Matrix-v0",
            &[
                "the action space Box(-1.0, 1.0, (2, 2), float32) is not supported",
                "Discrete(n) actions or a 1-D float Box of commands",
            ][..],
        ),
        (
            "EfsBox/Integer-v0",
            &["the action space Box(-3, 3, (1,), int64) is not supported"][..],
        ),
    ] {
        let mut o = GymOptions::new(id);
        o.imports = vec![envs.clone()];
        let e = GymEnvs::start(&o).expect_err(id).to_string();
        for w in want {
            assert!(e.contains(w), "{id}: `{e}` lacks `{w}`");
        }
    }
}
