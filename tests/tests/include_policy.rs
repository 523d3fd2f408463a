//! `include_policy!` (efs-codegen-macros): the shipped policies compiled in by the macro act
//! as the interpreter at every step of every environment, in binary64 and binary32; a bad
//! policy file is a compile error naming the file and the problem; editing the JSON rebuilds.
#![deny(warnings)]

use std::path::Path;
use std::process::Command;

use efs_core::env::{EnvOptions, make};
use efs_core::policy::{ValidPolicy, load_policy};
use efs_tests::episodes::{record, replay, run};
use efs_tests::root;

mod cartpole {
    efs_codegen_macros::include_policy!("../generated/cartpole/policy.json");
}
mod acrobot {
    efs_codegen_macros::include_policy!("../generated/acrobot/policy.json");
}
mod mountaincar {
    efs_codegen_macros::include_policy!("../generated/mountaincar/policy.json");
}
mod industrial_benchmark {
    efs_codegen_macros::include_policy!("../generated/industrial-benchmark/policy.json");
}
mod cartpole_f32 {
    efs_codegen_macros::include_policy!("../generated/cartpole/policy.json", precision = "f32");
}
mod industrial_benchmark_f32 {
    efs_codegen_macros::include_policy!(
        "../generated/industrial-benchmark/policy.json",
        name = "ib",
        precision = "f32",
    );
}

const EPISODES: usize = 20;
const SEED: u64 = 0;

fn shipped(env: &str) -> ValidPolicy {
    load_policy(&root().join("generated").join(env).join("policy.json")).unwrap()
}

macro_rules! controller {
    ($module:ident) => {
        |o: &[f64]| {
            let o: [f64; $module::N_OBS] = o.try_into().expect("observation length");
            ($module::act(&o), $module::scores(&o).to_vec())
        }
    };
}

#[test]
fn macro_controllers_act_as_the_interpreter_at_every_step() {
    let cases: [(&str, &efs_tests::episodes::Controller); 4] = [
        ("cartpole", &controller!(cartpole)),
        ("acrobot", &controller!(acrobot)),
        ("mountaincar", &controller!(mountaincar)),
        ("industrial-benchmark", &controller!(industrial_benchmark)),
    ];
    for (env_id, controller) in cases {
        let policy = shipped(env_id);
        let mut env = make(env_id, &EnvOptions::default()).unwrap();
        let want = record(env.as_mut(), &policy, EPISODES, SEED);
        let mut env = make(env_id, &EnvOptions::default()).unwrap();
        let (returns, lengths) = replay(env.as_mut(), &policy, controller, EPISODES, SEED)
            .unwrap_or_else(|e| panic!("{env_id}: {e}"));
        let bits = |r: &[f64]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&returns), bits(&want.returns), "{env_id} returns");
        assert_eq!(lengths, want.lengths, "{env_id} lengths");
        assert!(
            lengths.iter().sum::<usize>() >= EPISODES * 50,
            "{env_id}: {lengths:?}"
        );
    }
}

#[test]
fn binary32_macro_controllers_act_as_the_binary32_interpreter() {
    type F32Controller = fn(&[f64]) -> (usize, Vec<u32>);
    let cases: [(&str, F32Controller); 2] = [
        ("cartpole", |o| {
            let o: [f32; cartpole_f32::N_OBS] = std::array::from_fn(|i| o[i] as f32);
            let s = cartpole_f32::scores(&o).map(f32::to_bits).to_vec();
            (cartpole_f32::act(&o), s)
        }),
        ("industrial-benchmark", |o| {
            let o: [f32; industrial_benchmark_f32::N_OBS] = std::array::from_fn(|i| o[i] as f32);
            let s = industrial_benchmark_f32::scores(&o)
                .map(f32::to_bits)
                .to_vec();
            (industrial_benchmark_f32::act(&o), s)
        }),
    ];
    for (env_id, controller) in cases {
        let policy = shipped(env_id);
        let mut env = make(env_id, &EnvOptions::default()).unwrap();
        let mut steps = 0usize;
        run(
            env.as_mut(),
            &mut |obs| {
                let (a, s) = controller(obs);
                let o: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
                let want: Vec<u32> = policy.scores_f32(&o).iter().map(|x| x.to_bits()).collect();
                assert_eq!(s, want, "{env_id} step {steps}");
                assert_eq!(a, policy.act_f32(obs), "{env_id} step {steps}");
                steps += 1;
                a
            },
            EPISODES,
            SEED,
        );
        assert!(steps >= EPISODES * 50, "{env_id}: {steps} steps");
    }
}

/// A crate of its own that uses the macro: its first build succeeds, and after its policy
/// file is broken the next build (with no other change) fails with the file and the problem.
#[test]
fn a_bad_policy_file_is_a_compile_error_and_editing_the_json_rebuilds() {
    let scratch = Path::new(env!("CARGO_TARGET_TMPDIR")).join("include-policy-crate");
    let _ = std::fs::remove_dir_all(&scratch);
    std::fs::create_dir_all(scratch.join("src")).unwrap();
    let macros = root().join("efs-codegen-macros");
    std::fs::write(
        scratch.join("Cargo.toml"),
        format!(
            "[package]\nname = \"uses-include-policy\"\nversion = \"0.0.0\"\nedition = \"2024\"\n\
             publish = false\n\n[dependencies]\nefs-codegen-macros = {{ path = {:?} }}\n\n\
             [workspace]\n",
            macros.display().to_string()
        ),
    )
    .unwrap();
    // The workspace's lock file pins the same versions the workspace was tested with.
    std::fs::copy(root().join("Cargo.lock"), scratch.join("Cargo.lock")).unwrap();
    std::fs::write(
        scratch.join("src/main.rs"),
        "mod pole {\n    efs_codegen_macros::include_policy!(\"policy.json\");\n}\n\
         fn main() {\n    println!(\"{}\", pole::act(&[0.0, 0.0, 0.05, 0.0]));\n}\n",
    )
    .unwrap();
    let good =
        std::fs::read_to_string(root().join("examples/policies/cartpole_linear.json")).unwrap();
    std::fs::write(scratch.join("policy.json"), &good).unwrap();
    // Its own target directory, kept between runs (the workspace's is locked by this test's
    // cargo); under the workspace's target, so `cargo clean` removes it.
    let target = root().join("target/include-policy-scratch");
    let cargo = || {
        let mut c = Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()));
        c.current_dir(&scratch)
            .env("CARGO_TARGET_DIR", &target)
            .env_remove("RUSTFLAGS")
            .args(["run", "--quiet", "--offline"]);
        c
    };
    let out = cargo().output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "first build failed:\n{stderr}");
    let policy = load_policy(&scratch.join("policy.json")).unwrap();
    let want = policy.act(&[0.0, 0.0, 0.05, 0.0]);
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        want.to_string()
    );

    // Only the JSON changes: a coefficient that is not a number.
    let broken = good.replacen("\"coefficients\": [", "\"coefficients\": [\"x\", ", 1);
    assert_ne!(broken, good);
    std::fs::write(scratch.join("policy.json"), &broken).unwrap();
    let out = cargo().output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "the broken policy compiled:\n{stderr}"
    );
    let file = scratch.join("policy.json").display().to_string();
    assert!(
        stderr.contains(&file),
        "the error does not name {file}:\n{stderr}"
    );
    assert!(
        stderr.contains("invalid policy"),
        "no problem stated:\n{stderr}"
    );
    assert!(
        stderr.contains("src/main.rs:2"),
        "not at the macro call:\n{stderr}"
    );

    // Fixed again: builds, and the controller follows the new coefficients.
    let flipped = good.replacen("\"intercept\": 0.0", "\"intercept\": 1000.0", 1);
    std::fs::write(scratch.join("policy.json"), &flipped).unwrap();
    let out = cargo().output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let policy = load_policy(&scratch.join("policy.json")).unwrap();
    let now = policy.act(&[0.0, 0.0, 0.05, 0.0]);
    assert_ne!(now, want, "the edit changes the action");
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), now.to_string());
}
