//! `efs-codegen env rollout --policy FILE.json` with continuous policies: a hand-written
//! Pendulum controller and a MountainCarContinuous one give the returns of
//! `efs_env::rollout::rollout_commands` with the interpreter (f64 and the binary32
//! controller), independently of the thread count; policies of the other kind or of another
//! environment are refused.

mod common;

use std::path::{Path, PathBuf};

use common::{fails, ok, run, run_with};
use efs_core::env::EnvOptions;
use efs_core::env::rollout::{Rollout, rollout_commands};
use efs_core::env::source::native;
use efs_core::policy::{Bound, Form, PolicyBuilder, ValidPolicy};

fn temp(tag: &str) -> PathBuf {
    common::temp("efs-env-rollout-continuous", tag)
}

/// A continuous policy for `env` with one head (`intercept`, `terms`) and bounds
/// `[low, high]`, saved as `dir/name`.
fn policy(
    dir: &Path,
    name: &str,
    (env, obs, action): (&str, &[&str], &str),
    terms: &[(f64, &str)],
    [low, high]: [f64; 2],
) -> (ValidPolicy, PathBuf) {
    let mut b = PolicyBuilder::new(env, obs, &[action]);
    b.head(0.0, terms).unwrap();
    b.form(Form::Continuous {
        bounds: vec![Bound { low, high }],
    });
    let p = b.build().unwrap();
    let path = dir.join(name);
    p.save(&path).unwrap();
    (p, path)
}

const PENDULUM: (&str, &[&str], &str) = (
    "pendulum",
    &["cos_theta", "sin_theta", "theta_dot"],
    "torque",
);

/// An energy-pumping swing-up with a PD term near the top: torque `−2·θ̇ − 10·sin θ +
/// 3·θ̇·(1 − cos θ)`, clipped to ±2.
fn swing_up(dir: &Path) -> (ValidPolicy, PathBuf) {
    policy(
        dir,
        "swing.json",
        PENDULUM,
        &[
            (-2.0, "theta_dot"),
            (-10.0, "sin_theta"),
            (3.0, "theta_dot * (1 - cos_theta)"),
        ],
        [-2.0, 2.0],
    )
}

/// The rollout `env rollout` should print, by the library: the interpreter's commands (or
/// the binary32 controller's, widened) in lockstep.
fn by_hand(
    id: &str,
    p: &ValidPolicy,
    f32: bool,
    episodes: usize,
    seed: u64,
    max_steps: Option<usize>,
) -> Rollout {
    let opts = EnvOptions {
        max_steps,
        ..EnvOptions::default()
    };
    let source = native(id, &opts).unwrap();
    let act = |o: &[f64], c: &mut [f64]| {
        if f32 {
            for (row, out) in o.chunks_exact(p.n_obs()).zip(c.chunks_exact_mut(1)) {
                out[0] = f64::from(p.commands_f32(row)[0]);
            }
        } else {
            p.command_rows(o, c);
        }
    };
    rollout_commands(&source, &act, episodes, seed, 3).unwrap()
}

fn rollout_json(args: &[&str], threads: &str) -> serde_json::Value {
    let mut all = vec!["env", "rollout", "--json"];
    all.extend(args);
    serde_json::from_str(&ok(&run_with(&all, threads))).unwrap()
}

fn check(v: &serde_json::Value, want: &Rollout) {
    let f = |k: &str| v[k].as_f64().unwrap();
    assert_eq!(f("mean").to_bits(), want.mean_return().to_bits(), "{v}");
    assert_eq!(f("std").to_bits(), want.std_return().to_bits(), "{v}");
    assert_eq!(f("min"), want.min_return(), "{v}");
    assert_eq!(f("max"), want.max_return(), "{v}");
    assert_eq!(f("mean_length"), want.mean_length(), "{v}");
}

#[test]
fn a_pendulum_controller_file_gives_the_interpreters_returns() {
    let dir = temp("pendulum");
    let (p, path) = swing_up(&dir);
    let path = path.to_str().unwrap();
    let args = ["--policy", path, "--episodes", "24", "--seed", "5"];
    let v = rollout_json(&args, "1");
    let want = by_hand("pendulum", &p, false, 24, 5, None);
    check(&v, &want);
    assert_eq!(v["env"], "pendulum");
    assert_eq!(v["policy"], path);
    assert_eq!(v["precision"], "f64");
    assert_eq!(v["max_steps"], 200);
    // Better than doing nothing: it swings up and holds the pendulum on some episodes.
    let zero = rollout_json(
        &["--env", "pendulum", "--policy", "zero", "--episodes", "24"],
        "1",
    );
    assert!(
        want.mean_return() > zero["mean"].as_f64().unwrap(),
        "{v} {zero}"
    );
    assert!(want.max_return() > -5.0, "{v}");
    // The thread count changes nothing; the text says the same.
    assert_eq!(rollout_json(&args, "2"), v);
    let text = ok(&run(&[
        "env",
        "rollout",
        "--policy",
        path,
        "--episodes",
        "24",
        "--seed",
        "5",
    ]));
    assert!(
        text.starts_with(&format!(
            "pendulum (200 steps max), {path}, 24 episodes from seed 5:\n"
        )),
        "{text}"
    );
    assert!(
        text.contains(&format!("return mean {:.3} ", want.mean_return())),
        "{text}"
    );
    // The binary32 controller, and a step limit.
    let v = rollout_json(
        &[
            "--policy",
            path,
            "--episodes",
            "10",
            "--precision",
            "f32",
            "--max-steps",
            "60",
        ],
        "2",
    );
    check(&v, &by_hand("pendulum", &p, true, 10, 0, Some(60)));
    assert_eq!(v["precision"], "f32");
    assert_eq!(v["max_steps"], 60);
}

#[test]
fn a_mountaincar_continuous_controller_reaches_the_goal() {
    let dir = temp("mountaincar");
    // Push along the velocity, hard: force = 100·velocity, clipped to ±1.
    let (p, path) = policy(
        &dir,
        "pump.json",
        ("mountaincar-continuous", &["position", "velocity"], "force"),
        &[(100.0, "velocity")],
        [-1.0, 1.0],
    );
    let v = rollout_json(
        &["--policy", path.to_str().unwrap(), "--episodes", "8"],
        "1",
    );
    let want = by_hand("mountaincar-continuous", &p, false, 8, 0, None);
    check(&v, &want);
    // It reaches the goal (+100) on every episode, long before the limit.
    assert!(want.min_return() > 50.0, "{v}");
    assert!(want.mean_length() < 999.0, "{v}");
}

#[test]
fn policies_of_the_other_kind_or_environment_are_refused() {
    let dir = temp("refused");
    let (_, path) = swing_up(&dir);
    let path = path.to_str().unwrap();
    let e = fails(&run(&[
        "env", "rollout", "--env", "cartpole", "--policy", path,
    ]));
    assert!(
        e.contains(&format!(
            "{path}: a continuous policy (commands within bounds), `cartpole` has discrete \
             actions (push_left, push_right): it needs a discrete policy"
        )),
        "{e}"
    );
    let e = fails(&run(&[
        "env",
        "rollout",
        "--env",
        "mountaincar-continuous",
        "--policy",
        path,
    ]));
    assert!(
        e.contains(&format!(
            "{path}: a policy for `pendulum`, not `mountaincar-continuous`"
        )),
        "{e}"
    );
    let e = fails(&run(&[
        "env",
        "rollout",
        "--env",
        "pendulum",
        "--policy",
        "examples/policies/cartpole_linear.json",
    ]));
    assert!(
        e.contains(
            "cartpole_linear.json: a discrete policy (the argmax of its scores), `pendulum` has \
             continuous actions (torque): it needs a continuous policy"
        ),
        "{e}"
    );
    // A pendulum policy with other names.
    let (_, other) = policy(
        &dir,
        "names.json",
        ("pendulum", &["c", "s", "w"], "torque"),
        &[(-1.0, "w")],
        [-2.0, 2.0],
    );
    let e = fails(&run(&[
        "env",
        "rollout",
        "--policy",
        other.to_str().unwrap(),
    ]));
    assert!(
        e.contains(
            "the policy observes (c, s, w) and acts (torque), pendulum observes \
                    (cos_theta, sin_theta, theta_dot)"
        ),
        "{e}"
    );
}

/// `swing_up` for the bridged twin, whose names are the bridge's (`obs0`.., `a0`).
fn swing_up_gym(dir: &Path) -> (ValidPolicy, PathBuf) {
    policy(
        dir,
        "swing_gym.json",
        ("gym:Pendulum-v1", &["obs0", "obs1", "obs2"], "a0"),
        &[(-2.0, "obs2"), (-10.0, "obs1"), (3.0, "obs2 * (1 - obs0)")],
        [-2.0, 2.0],
    )
}

/// Needs an interpreter with gymnasium 1.4.0 (`EFS_PYTHON`); fails, never skips, without.
#[test]
fn bridged_pendulum_runs_zero_random_and_a_policy_file_as_its_native_twin() {
    let dir = temp("gym");
    let (_, native_file) = swing_up(&dir);
    let (_, gym_file) = swing_up_gym(&dir);
    let run_on = |env: &str, policy: &str| {
        let v = rollout_json(
            &[
                "--env",
                env,
                "--policy",
                policy,
                "--episodes",
                "6",
                "--seed",
                "3",
            ],
            "2",
        );
        assert_eq!(v["env"], env, "{v}");
        assert_eq!(v["max_steps"], 200, "{v}");
        v
    };
    for (native_policy, gym_policy) in [
        ("zero", "zero"),
        ("random", "random"),
        (native_file.to_str().unwrap(), gym_file.to_str().unwrap()),
    ] {
        let (n, g) = (
            run_on("pendulum", native_policy),
            run_on("gym:Pendulum-v1", gym_policy),
        );
        for k in ["mean", "std", "min", "max", "mean_length"] {
            assert_eq!(
                n[k].as_f64().unwrap().to_bits(),
                g[k].as_f64().unwrap().to_bits(),
                "{native_policy}: {k}: {n} {g}"
            );
        }
    }
    // The native policy does not run on the twin: its names are the port's.
    let e = fails(&run(&[
        "env",
        "rollout",
        "--env",
        "gym:Pendulum-v1",
        "--policy",
        native_file.to_str().unwrap(),
    ]));
    assert!(
        e.contains("a policy for `pendulum`, not `gym:Pendulum-v1`"),
        "{e}"
    );
}
