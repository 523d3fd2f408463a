//! The continuous-action environments on the command line: `env rollout` with the built-in
//! `zero` and `random` commands and `env check` on their goldens (`diff` runs them:
//! `tests/diff_continuous.rs`; policy files in `env rollout`:
//! `tests/env_rollout_continuous.rs`; `collect` and `dataset check`:
//! `tests/collect_continuous.rs`).

mod common;

use common::{fails, ok, run, run_with};

fn rollout_json(args: &[&str], threads: &str) -> serde_json::Value {
    let mut all = vec!["env", "rollout", "--json"];
    all.extend(args);
    serde_json::from_str(&ok(&run_with(&all, threads))).unwrap()
}

/// The returns of `episodes` episodes of the zero command from seeds `seed..`, by hand.
fn zero_returns(id: &str, episodes: u64, seed: u64, max_steps: Option<usize>) -> Vec<(f64, usize)> {
    let opts = efs_core::env::EnvOptions {
        max_steps,
        ..Default::default()
    };
    (seed..seed + episodes)
        .map(|s| {
            let mut env = efs_core::env::make(id, &opts).unwrap();
            let mut obs = vec![0.0; env.obs_dim()];
            env.reset(Some(s), &mut obs);
            let (mut ret, mut len) = (0.0, 0);
            loop {
                let r = env.step_command(&[0.0], &mut obs).unwrap();
                ret += r.reward;
                len += 1;
                if r.terminated || r.truncated {
                    return (ret, len);
                }
            }
        })
        .collect()
}

#[test]
fn zero_on_pendulum_is_the_hand_written_loop() {
    let v = rollout_json(
        &[
            "--env",
            "pendulum",
            "--policy",
            "zero",
            "--episodes",
            "25",
            "--seed",
            "3",
        ],
        "1",
    );
    let hand = zero_returns("pendulum", 25, 3, None);
    let returns: Vec<f64> = hand.iter().map(|r| r.0).collect();
    let mean = returns.iter().sum::<f64>() / 25.0;
    assert_eq!(v["mean"].as_f64().unwrap().to_bits(), mean.to_bits(), "{v}");
    let min = returns.iter().copied().reduce(f64::min).unwrap();
    let max = returns.iter().copied().reduce(f64::max).unwrap();
    assert_eq!(v["min"].as_f64().unwrap(), min);
    assert_eq!(v["max"].as_f64().unwrap(), max);
    assert_eq!(v["env"], "pendulum");
    assert_eq!(v["policy"], "zero");
    assert_eq!(v["episodes"], 25);
    assert_eq!(v["seed"], 3);
    assert_eq!(v["max_steps"], 200);
    assert_eq!(v["mean_length"].as_f64().unwrap(), 200.0);
    // Hanging down and swinging freely costs: every return is negative.
    assert!(max < 0.0, "{v}");
    // The text form says the same.
    let text = ok(&run(&[
        "env",
        "rollout",
        "--env",
        "pendulum",
        "--policy",
        "zero",
        "--episodes",
        "25",
        "--seed",
        "3",
    ]));
    assert!(
        text.starts_with("pendulum (200 steps max), zero, 25 episodes from seed 3:\n"),
        "{text}"
    );
    assert!(text.contains(&format!("return mean {mean:.3} ")), "{text}");
}

#[test]
fn mountaincar_continuous_takes_a_step_limit() {
    let v = rollout_json(
        &[
            "--env",
            "mountaincar-continuous",
            "--policy",
            "zero",
            "--episodes",
            "4",
            "--max-steps",
            "37",
        ],
        "1",
    );
    let hand = zero_returns("mountaincar-continuous", 4, 0, Some(37));
    assert!(hand.iter().all(|&(r, l)| r == 0.0 && l == 37));
    assert_eq!(v["mean"].as_f64().unwrap(), 0.0);
    assert_eq!(v["max_steps"], 37);
    assert_eq!(v["mean_length"].as_f64().unwrap(), 37.0);
}

#[test]
fn random_is_seeded_and_independent_of_the_thread_count() {
    let args = |seed: &'static str| {
        [
            "--env",
            "mountaincar-continuous",
            "--policy",
            "random",
            "--episodes",
            "30",
            "--max-steps",
            "120",
            "--seed",
            seed,
        ]
    };
    let one = rollout_json(&args("5"), "1");
    let two = rollout_json(&args("5"), "2");
    assert_eq!(one, two);
    // Every step pays 0.1·u² for a command within [−1, 1]: a return in [−12, 0), and
    // not the zero command's 0.
    let mean = one["mean"].as_f64().unwrap();
    assert!((-12.0..0.0).contains(&mean), "{one}");
    assert!(one["min"].as_f64().unwrap() >= -12.0, "{one}");
    let other = rollout_json(&args("6"), "1");
    assert_ne!(one["mean"], other["mean"]);
    // On Pendulum, random differs from zero.
    let zero = rollout_json(
        &["--env", "pendulum", "--policy", "zero", "--episodes", "8"],
        "1",
    );
    let random = rollout_json(
        &["--env", "pendulum", "--policy", "random", "--episodes", "8"],
        "2",
    );
    assert_ne!(zero["mean"], random["mean"]);
}

#[test]
fn rollout_refuses_what_continuous_actions_cannot_run_yet() {
    let e = fails(&run(&[
        "env", "rollout", "--env", "pendulum", "--policy", "const:1",
    ]));
    assert!(e.contains("const:K is for discrete ones"), "{e}");
    let e = fails(&run(&[
        "env",
        "rollout",
        "--env",
        "pendulum",
        "--policy",
        "heuristic",
    ]));
    assert!(e.contains("no heuristic policy for `pendulum`"), "{e}");
    let e = fails(&run(&[
        "env",
        "rollout",
        "--env",
        "pendulum",
        "--policy",
        "zero",
        "--precision",
        "f32",
    ]));
    assert!(e.contains("runs in f64 only"), "{e}");
    let e = fails(&run(&[
        "env",
        "rollout",
        "--env",
        "pendulum",
        "--teacher",
        "generated/teachers/cartpole",
    ]));
    assert!(e.contains("trained on `cartpole`, not `pendulum`"), "{e}");
    let e = fails(&run(&[
        "env",
        "rollout",
        "--env",
        "pendulum",
        "--policy",
        "zero",
        "--max-steps",
        "0",
    ]));
    assert!(e.contains("max_steps must be at least 1"), "{e}");
}

#[test]
fn env_check_replays_the_continuous_goldens() {
    for (id, file, steps) in [
        ("pendulum", "pendulum.csv", 3000),
        ("mountaincar-continuous", "mountaincar_continuous.csv", 6221),
    ] {
        let path = format!("tests/reference/golden/continuous_control/{file}");
        let out = ok(&run(&["env", "check", "--env", id, "--reference", &path]));
        assert!(
            out.contains(&format!("({id}): "))
                && out.contains(&format!(" {steps} steps, 0 mismatches")),
            "{out}"
        );
        assert!(out.contains(&format!("per-step: {steps} rows")), "{out}");
        assert!(
            out.ends_with("OK: every value matches bit for bit\n"),
            "{out}"
        );
    }
    let e = fails(&run(&[
        "env",
        "check",
        "--env",
        "pendulum",
        "--reference",
        "tests/reference/golden/continuous_control/mountaincar_continuous.csv",
    ]));
    assert!(
        e.contains("this is a mountaincar-continuous trajectory, not pendulum"),
        "{e}"
    );
}

#[test]
fn env_rollout_replays_the_shipped_pendulum_teachers_card() {
    let card: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(common::root().join("generated/teachers/pendulum/teacher.json"))
            .expect("the shipped pendulum card"),
    )
    .expect("JSON");
    let eval = &card["evaluation"];
    let (episodes, seed) = (
        eval["episodes"].as_u64().unwrap(),
        eval["seed"].as_u64().unwrap(),
    );
    let out = ok(&run(&[
        "env",
        "rollout",
        "--env",
        "pendulum",
        "--teacher",
        "generated/teachers/pendulum",
        "--episodes",
        &episodes.to_string(),
        "--seed",
        &seed.to_string(),
        "--json",
    ]));
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    // The card's evaluation is the greedy actor on seeds 0..99: the CLI's lockstep rollout
    // of the same commands gives the same mean, bit for bit.
    assert_eq!(v["mean"].as_f64(), eval["mean"].as_f64(), "{out}");
    assert_eq!(v["min"].as_f64(), eval["min"].as_f64(), "{out}");
}
