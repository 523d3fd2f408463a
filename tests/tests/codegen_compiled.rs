//! The generated controllers, compiled by the real toolchains, against the interpreter.
//!
//! - The checked-in Rust snapshots are compiled into this test under `#![deny(warnings)]`
//!   (and linted by the workspace's `cargo clippy --all-targets -- -D warnings`).
//! - C is compiled with `gcc -std=c99 -O2 -Wall -Wextra -Wpedantic -Wshadow -Wconversion
//!   -Werror -ffp-contract=off`, Python checked with `py_compile` and run with `python3`.
//! - Every controller must give the interpreter's scores bit for bit and its actions, on
//!   boundary observations and, for the four environments, at every step of 100 episodes.
#![deny(warnings)]

use std::path::{Path, PathBuf};
use std::process::Command;

use efs_core::env::{EnvOptions, make};
use efs_core::ops::argmax;
use efs_core::policy::{ValidPolicy, load_policy};
use efs_tests::episodes::{record, replay};
use efs_tests::toolchain::{Batch, GCC_FLAGS, assert_same, fresh_dir, run};
use efs_tests::{boundary_values, codegen_inputs, root};

/// Declares the generated modules through a macro: `cargo fmt` does not follow `#[path]` inside
/// macros, so it leaves the generated files as prettyplease wrote them.
macro_rules! compiled_in {
    ($($module:ident => $file:literal,)*) => {
        $(
            #[path = $file]
            mod $module;
        )*
        /// The compiled-in controllers by snapshot stem: `obs -> (act, scores)`.
        fn compiled(stem: &str) -> Option<fn(&[f64]) -> (usize, Vec<f64>)> {
            $(
                if efs_tests::controller_name(stem) == stringify!($module) {
                    return Some(|o: &[f64]| {
                        let o: [f64; $module::N_OBS] = o.try_into().expect("observation length");
                        ($module::act(&o), $module::scores(&o).to_vec())
                    });
                }
            )*
            None
        }
    };
}

compiled_in! {
    acrobot => "../out/codegen/rust/acrobot.rs",
    all_ops => "../out/codegen/rust/all_ops.rs",
    cartpole_linear => "../out/codegen/rust/cartpole_linear.rs",
    constant => "../out/codegen/rust/constant.rs",
    edge_cases => "../out/codegen/rust/edge_cases.rs",
    hostile => "../out/codegen/rust/hostile.rs",
    industrial_benchmark => "../out/codegen/rust/industrial-benchmark.rs",
    keywords => "../out/codegen/rust/keywords.rs",
    mountaincar => "../out/codegen/rust/mountaincar.rs",
}

fn scratch(name: &str) -> PathBuf {
    fresh_dir(Path::new(env!("CARGO_TARGET_TMPDIR")), name)
}

/// Deterministic observation rows for a policy: each boundary value in every component, every
/// pair of boundary values in each two adjacent components (the others 1.5), then
/// pseudo-random mixtures of boundary and ordinary values.
fn boundary_rows(n_obs: usize) -> Vec<Vec<f64>> {
    let values = boundary_values();
    let mut rows: Vec<Vec<f64>> = values.iter().map(|&v| vec![v; n_obs]).collect();
    for k in 0..n_obs.saturating_sub(1) {
        for &x in &values {
            for &y in &values {
                let mut row = vec![1.5; n_obs];
                row[k] = x;
                row[k + 1] = y;
                rows.push(row);
            }
        }
    }
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for _ in 0..200 {
        let row = (0..n_obs)
            .map(|_| {
                let r = next();
                if r % 3 == 0 {
                    (r >> 11) as f64 / (1u64 << 53) as f64 * 20.0 - 10.0
                } else {
                    values[(r >> 8) as usize % values.len()]
                }
            })
            .collect();
        rows.push(row);
    }
    rows
}

#[track_caller]
fn assert_bits(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (g, w) in got.iter().zip(want) {
        assert!(
            g.to_bits() == w.to_bits() || (g.is_nan() && w.is_nan()),
            "{what}: {got:?} != {want:?}"
        );
    }
}

#[test]
fn compiled_in_rust_matches_the_interpreter() {
    for (stem, policy) in codegen_inputs() {
        let f = compiled(&stem).unwrap_or_else(|| panic!("add {stem} to compiled_in!"));
        for obs in boundary_rows(policy.n_obs()) {
            let (a, s) = f(&obs);
            let want = policy.scores(&obs);
            assert_bits(&format!("{stem} at {obs:?}"), &s, &want);
            assert_eq!(a, argmax(&want), "{stem} at {obs:?}");
        }
    }
}

#[test]
fn c_and_python_match_the_interpreter_on_boundary_rows() {
    let inputs = codegen_inputs();
    let policies: Vec<ValidPolicy> = inputs.iter().map(|(_, p)| p.clone()).collect();
    let rows: Vec<(usize, Vec<f64>)> = policies
        .iter()
        .enumerate()
        .flat_map(|(i, p)| boundary_rows(p.n_obs()).into_iter().map(move |r| (i, r)))
        .collect();
    let batch = Batch {
        policies: &policies,
        rows: &rows,
    };
    let want = batch.expected();
    assert_same("C", &batch.run_c(&scratch("boundary-c")), &want, &policies);
    assert_same(
        "Python",
        &batch.run_python(&scratch("boundary-py")),
        &want,
        &policies,
    );
}

#[test]
fn checked_in_c_and_python_compile_cleanly() {
    let out = root().join("tests/out/codegen");
    let dir = scratch("snapshot-objects");
    let mut gcc = Command::new("gcc");
    gcc.current_dir(&dir).args(GCC_FLAGS).arg("-c");
    let mut py = Command::new("python3");
    py.args(["-m", "py_compile"]);
    for (stem, _) in codegen_inputs() {
        gcc.arg(out.join(format!("c/{stem}.c")));
        py.arg(out.join(format!("python/{stem}.py")));
    }
    run(&mut gcc, "");
    // py_compile writes __pycache__ beside the sources (ignored by git): send it elsewhere.
    py.env("PYTHONPYCACHEPREFIX", dir.join("pycache"));
    run(&mut py, "");
}

#[test]
fn python_main_prints_what_eval_exact_prints() {
    let policy = load_policy(&root().join("examples/policies/all_ops.json")).unwrap();
    let csv = root().join("examples/policies/all_ops_obs.csv");
    let rows = efs_core::data::read_observations(&csv, &policy.policy().observations).unwrap();
    let mut want = format!("action,{}\n", policy.policy().actions.join(","));
    for r in &rows {
        want.push_str(&efs_tests::toolchain::exact_line(&policy, r));
        want.push('\n');
    }
    let mut py = Command::new("python3");
    py.arg(root().join("tests/out/codegen/python/all_ops.py"))
        .env("PYTHONDONTWRITEBYTECODE", "1");
    let got = run(&mut py, &std::fs::read_to_string(&csv).unwrap());
    assert_eq!(got, want);
}

#[test]
fn hostile_controller_is_inert_when_run() {
    let marker = Path::new("/tmp/efs-pwned");
    let _ = std::fs::remove_file(marker);
    let mut py = Command::new("python3");
    py.arg(root().join("tests/out/codegen/python/hostile.py"))
        .env("PYTHONDONTWRITEBYTECODE", "1");
    let got = run(&mut py, "x\n1.5\n-2\n");
    assert_eq!(
        got,
        "action,go,stop\n0,0x3ff8000000000000,0x3fe0000000000000\n1,0xc000000000000000,0x3fe0000000000000\n"
    );
    assert_eq!(hostile::act(&[1.5]), 0);
    assert!(!marker.exists(), "the hostile note ran");
}

/// The environments and their controllers: the hand-written ones now, and the derived
/// `generated/<env>/policy.json` as soon as they are checked in.
fn env_policies() -> Vec<(&'static str, String, ValidPolicy)> {
    let mut out = Vec::new();
    for (env, stem) in [
        ("cartpole", "cartpole_linear"),
        ("acrobot", "acrobot"),
        ("mountaincar", "mountaincar"),
        ("industrial-benchmark", "industrial-benchmark"),
    ] {
        let inputs = codegen_inputs();
        let (_, p) = inputs
            .into_iter()
            .find(|(s, _)| s == stem)
            .unwrap_or_else(|| panic!("missing input {stem}"));
        assert_eq!(p.policy().env, env);
        out.push((env, stem.to_owned(), p));
        let derived = root().join(format!("generated/{env}/policy.json"));
        if derived.exists() {
            let p = load_policy(&derived).unwrap();
            out.push((env, format!("generated/{env}"), p));
        }
    }
    out
}

const EPISODES: usize = 100;
const SEED: u64 = 0;

#[test]
fn every_environment_step_for_step() {
    let cases = env_policies();
    let mut policies = Vec::new();
    let mut rows = Vec::new();
    for (env_id, stem, policy) in &cases {
        let mut env = make(env_id, &EnvOptions::default()).unwrap();
        let traj = record(env.as_mut(), policy, EPISODES, SEED);
        // Rust, closed-loop: same actions at every step, same returns.
        if let Some(f) = compiled(stem) {
            let mut env = make(env_id, &EnvOptions::default()).unwrap();
            let (returns, lengths) = replay(env.as_mut(), policy, &f, EPISODES, SEED)
                .unwrap_or_else(|e| panic!("{env_id} ({stem}), Rust: {e}"));
            assert_bits(&format!("{env_id} returns"), &returns, &traj.returns);
            assert_eq!(lengths, traj.lengths, "{env_id} episode lengths");
        }
        let i = policies.len();
        policies.push(policy.clone());
        rows.extend(traj.rows.into_iter().map(|r| (i, r)));
    }
    // C and Python on every observation the interpreter acted on (see `efs_tests::episodes`).
    let batch = Batch {
        policies: &policies,
        rows: &rows,
    };
    let want = batch.expected();
    assert_same("C", &batch.run_c(&scratch("envs-c")), &want, &policies);
    assert_same(
        "Python",
        &batch.run_python(&scratch("envs-py")),
        &want,
        &policies,
    );
}
