//! `env rollout --precision f32`: a policy file run as its binary32 controller.

mod common;

use common::{fails, ok, run};

fn rollout(options: &[&str]) -> std::process::Output {
    let mut args = vec!["env", "rollout", "--env", "cartpole", "--episodes", "20"];
    args.extend(options);
    run(&args)
}

#[test]
fn a_shipped_policy_runs_in_binary32() {
    let path = "generated/cartpole/policy.json";
    let v: serde_json::Value = serde_json::from_str(&ok(&rollout(&[
        "--policy",
        path,
        "--precision",
        "f32",
        "--json",
    ])))
    .unwrap();
    assert_eq!(v["precision"], "f32");
    assert_eq!(v["episodes"], 20);
    // The binary32 controller is what an independent binary32 rollout measures.
    let policy = efs_core::policy::load_policy(&common::root().join(path)).unwrap();
    let opts = efs_core::efs::derive::protocol_env_options("cartpole");
    let make = || efs_core::env::make("cartpole", &opts).unwrap();
    let r = efs_core::env::rollout::rollout(&make, &|o: &[f64]| policy.act_f32(o), 20, 0).unwrap();
    assert_eq!(v["mean"].as_f64().unwrap(), r.mean_return());
    assert_eq!(v["min"].as_f64().unwrap(), r.min_return());
    // Plausible: the shipped policy balances the pole in binary32 too.
    assert!(r.mean_return() > 400.0, "{v}");
    // The default is binary64, and says so.
    let d: serde_json::Value =
        serde_json::from_str(&ok(&rollout(&["--policy", path, "--json"]))).unwrap();
    assert_eq!(d["precision"], "f64");
    let text = ok(&rollout(&["--policy", path, "--precision", "f32"]));
    assert!(
        text.starts_with("cartpole (1001 steps max), generated/cartpole/policy.json in f32, 20 episodes from seed 0:"),
        "{text}"
    );
    let text = ok(&rollout(&["--policy", path]));
    assert!(
        text.starts_with("cartpole (1001 steps max), generated/cartpole/policy.json, 20 episodes"),
        "{text}"
    );
}

#[test]
fn bad_or_meaningless_precisions_are_refused() {
    let o = rollout(&[
        "--policy",
        "generated/cartpole/policy.json",
        "--precision",
        "f16",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let e = fails(&o);
    assert!(
        e.contains("--precision: unknown precision `f16` (known: f64, f32)"),
        "{e}"
    );
    let e = fails(&rollout(&["--policy", "heuristic", "--precision", "f32"]));
    assert!(
        e.contains("the built-in policy `heuristic` runs in f64 only"),
        "{e}"
    );
    // f64 is every policy's precision.
    ok(&rollout(&["--policy", "heuristic", "--precision", "f64"]));
    let e = fails(&run(&[
        "env",
        "rollout",
        "--teacher",
        "generated/teachers/cartpole",
        "--episodes",
        "2",
        "--precision",
        "f32",
    ]));
    assert!(e.contains("a teacher runs in f64 only"), "{e}");
}
