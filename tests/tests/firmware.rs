//! The generated C controllers on other targets, in binary64 and binary32, against the
//! interpreter (see `efs_tests::firmware` for the drivers and how to run this locally).
//!
//! On x86-64 musl, aarch64 glibc (qemu-aarch64) and the Cortex-M4F (picolibc, QEMU
//! MPS2-AN386), every output line must equal the interpreter's, on
//!
//! - the four shipped controllers (`generated/<env>/policy.json`) at every step of a few
//!   interpreter episodes (recorded in the controller's precision), boundary rows and Gaussian
//!   rows beyond the visited region;
//! - a seeded corpus of random DAGs over all 19 operators with boundary constants
//!   (`EFS_FIRMWARE_POLICIES`, default 300), each on boundary and random rows.
//!
//! Every controller object may call only `sqrt`, `fabs`, `fmod`, `memcpy` (and their `f`
//! variants; on the M4 also the EABI helpers), never a transcendental libm routine; binary32
//! objects for the M4 reference no double-precision helper (`__aeabi_d*`, `__aeabi_f2d`) and
//! compile with `-Wdouble-promotion -Werror`. The closed-loop proof replays the Cortex-M4's
//! actions through the environments and demands the interpreter's observations and returns.

use std::path::{Path, PathBuf};

use efs_core::efs::derive::protocol_env_options;
use efs_core::env::make;
use efs_core::ops::Op;
use efs_core::policy::{ValidPolicy, load_policy};
use efs_tests::firmware::{
    Firmware, Precision, Rng, Target, assert_lines, available_precisions, boundary_rows,
    forbidden_symbols, gaussian_rows, operators_used, random_corpus, record, tools_present,
};
use efs_tests::root;
use efs_tests::toolchain::fresh_dir;

const ENVS: [&str; 4] = ["cartpole", "acrobot", "mountaincar", "industrial-benchmark"];

fn scratch(name: &str) -> PathBuf {
    fresh_dir(Path::new(env!("CARGO_TARGET_TMPDIR")), name)
}

fn shipped() -> Vec<(&'static str, ValidPolicy)> {
    ENVS.iter()
        .map(|env| {
            let path = root().join(format!("generated/{env}/policy.json"));
            let p = load_policy(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            (*env, p)
        })
        .collect()
}

/// The shipped controllers and the random corpus in one batch: `(policies, rows)`, rows
/// sorted by policy.
fn corpus(precision: Precision) -> (Vec<ValidPolicy>, Vec<(usize, Vec<f64>)>) {
    let mut rng = Rng::new(7);
    let mut policies = Vec::new();
    let mut rows = Vec::new();
    for (env_id, p) in shipped() {
        let i = policies.len();
        let mut env = make(env_id, &protocol_env_options(env_id)).expect("environment");
        let mut traj = record(env.as_mut(), &p, precision, 3, 1_000).rows;
        traj.truncate(1_500);
        let gauss = gaussian_rows(&traj, 200, &mut rng);
        let bounds = boundary_rows(p.n_obs(), 200, &mut rng);
        rows.extend(traj.into_iter().chain(gauss).chain(bounds).map(|r| (i, r)));
        policies.push(p);
    }
    let n: usize = std::env::var("EFS_FIRMWARE_POLICIES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300);
    for (p, own) in random_corpus(0x5eed, n) {
        let i = policies.len();
        rows.extend(own.into_iter().map(|r| (i, r)));
        rows.extend(
            boundary_rows(p.n_obs(), 0, &mut rng)
                .into_iter()
                .map(|r| (i, r)),
        );
        policies.push(p);
    }
    let seen = operators_used(&policies);
    let missing: Vec<&str> = Op::ALL
        .into_iter()
        .filter(|op| !seen[op.index()])
        .map(Op::name)
        .collect();
    assert!(missing.is_empty(), "operators never exercised: {missing:?}");
    (policies, rows)
}

fn prove(target: Target) {
    if !tools_present(target, "the firmware proof") {
        return;
    }
    for precision in available_precisions() {
        let started = std::time::Instant::now();
        let (policies, rows) = corpus(precision);
        let batch = Firmware {
            policies: &policies,
            rows: &rows,
            precision,
        };
        let want = batch.expected();
        let dir = scratch(&format!("firmware-{}-{precision}", target.name()));
        let out = batch.run(target, &dir);
        let what = format!("{} {precision}", target.name());
        assert_lines(&what, &out.lines, &want, &batch);
        assert_eq!(
            out.undefined.len(),
            policies.len(),
            "{what}: one object each"
        );
        let bad = forbidden_symbols(target, precision, &out.undefined);
        assert!(
            bad.is_empty(),
            "{what}: objects call library routines beyond sqrt/fabs/fmod/memcpy{}: {bad:?}",
            if precision == Precision::F32 && target == Target::CortexM4 {
                " (or double-precision helpers)"
            } else {
                ""
            }
        );
        eprintln!(
            "{what}: {} controllers, {} rows, {} program(s), identical, in {:.1} s",
            policies.len(),
            rows.len(),
            out.programs,
            started.elapsed().as_secs_f64()
        );
    }
}

#[test]
fn x86_64_musl_matches_the_interpreter() {
    prove(Target::MuslX86_64);
}

#[test]
fn aarch64_qemu_matches_the_interpreter() {
    prove(Target::Aarch64);
}

#[test]
fn cortex_m4_matches_the_interpreter() {
    prove(Target::CortexM4);
}

/// Episodes per environment in the closed-loop proof.
const EPISODES: usize = 4;

/// The M4 controllers on every step of [`EPISODES`] interpreter episodes of each environment;
/// then the environment is driven by the M4's printed actions alone and must pass through
/// exactly the recorded observations and earn exactly the recorded returns.
#[test]
fn cortex_m4_closed_loop_episodes() {
    if !tools_present(Target::CortexM4, "the closed-loop proof") {
        return;
    }
    for precision in available_precisions() {
        let cases = shipped();
        let mut policies = Vec::new();
        let mut rows = Vec::new();
        let mut trajectories = Vec::new();
        for (i, (env_id, p)) in cases.iter().enumerate() {
            let mut env = make(env_id, &protocol_env_options(env_id)).expect("environment");
            let traj = record(env.as_mut(), p, precision, EPISODES, 0);
            rows.extend(traj.rows.iter().map(|r| (i, r.clone())));
            policies.push(p.clone());
            trajectories.push(traj);
        }
        let batch = Firmware {
            policies: &policies,
            rows: &rows,
            precision,
        };
        let out = batch.run(
            Target::CortexM4,
            &scratch(&format!("firmware-closed-loop-{precision}")),
        );
        let what = format!("Cortex-M4 {precision} closed loop");
        assert_lines(&what, &out.lines, &batch.expected(), &batch);
        // Drive each environment with the M4's actions.
        let mut lines = out.lines.lines();
        for ((env_id, _), traj) in cases.iter().zip(&trajectories) {
            let mut env = make(env_id, &protocol_env_options(env_id)).expect("environment");
            let mut step = 0usize;
            let (returns, lengths) = efs_tests::episodes::run(
                env.as_mut(),
                &mut |obs| {
                    assert!(
                        traj.rows[step]
                            .iter()
                            .zip(obs)
                            .all(|(a, b)| a.to_bits() == b.to_bits()),
                        "{what}: {env_id} step {step} left the interpreter's trajectory"
                    );
                    step += 1;
                    let line = lines.next().expect("an M4 line per step");
                    line.split(',')
                        .nth(1)
                        .and_then(|a| a.parse().ok())
                        .expect("action")
                },
                EPISODES,
                0,
            );
            assert_eq!(lengths, traj.lengths, "{what}: {env_id} episode lengths");
            assert!(
                returns
                    .iter()
                    .zip(&traj.returns)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{what}: {env_id} returns {returns:?} != {:?}",
                traj.returns
            );
            eprintln!(
                "{what}: {env_id}: {} steps of {EPISODES} episodes, returns {returns:?}",
                step
            );
        }
    }
}

/// The C switches fused multiply-add contraction off itself: compiled in GCC's GNU mode
/// (`-std=gnu11`, where GCC contracts `a * b + c` by default) for the two FMA targets, the
/// shipped controllers and the all-operators example, in both precisions, contain no fused
/// multiply-add instruction. (Contraction would change the last bit, and the proofs above
/// compile with `-std=c99`, which implies `-ffp-contract=off`.)
#[test]
fn gnu_mode_builds_never_fuse_multiply_adds() {
    let mut policies = shipped();
    policies.push(("all_ops", efs_tests::all_ops_policy()));
    for (target, objdump, fused) in [
        (
            Target::Aarch64,
            "aarch64-linux-gnu-objdump",
            &["fmadd", "fmsub", "fnmadd", "fnmsub"][..],
        ),
        (
            Target::CortexM4,
            "arm-none-eabi-objdump",
            &["vfma", "vfms", "vfnma", "vfnms"][..],
        ),
    ] {
        if !tools_present(target, "the contraction check") {
            continue;
        }
        let dir = scratch(&format!("contraction-{}", target.name()));
        for precision in available_precisions() {
            for (name, p) in &policies {
                let stem = format!("{name}_{precision}").replace('-', "_");
                for f in
                    efs_codegen::generate_with(p, efs_codegen::Lang::C, "ctl", &stem, precision)
                        .expect("generate")
                {
                    std::fs::write(dir.join(f.file_name(&stem)), f.contents).expect("write");
                }
                let mut cc = std::process::Command::new(target.cc());
                cc.current_dir(&dir)
                    .args(["-std=gnu11", "-O2", "-Wall", "-Wextra", "-Werror", "-c"])
                    .arg(format!("{stem}.c"));
                if target == Target::CortexM4 {
                    cc.args(efs_tests::firmware::M4_CPU);
                }
                efs_tests::toolchain::run(&mut cc, "");
                let asm = efs_tests::toolchain::run(
                    std::process::Command::new(objdump)
                        .current_dir(&dir)
                        .args(["-d", &format!("{stem}.o")]),
                    "",
                );
                // The program is not vacuous: it multiplies (fused or not).
                assert!(
                    ["fmul", "vmul", "__aeabi_dmul"]
                        .iter()
                        .chain(fused)
                        .any(|m| asm.contains(m)),
                    "{stem} on {}: no multiply at all?",
                    target.name()
                );
                for line in asm.lines() {
                    let mnemonic = line.split('\t').nth(2).unwrap_or("").trim();
                    assert!(
                        !fused.iter().any(|f| mnemonic.starts_with(f)),
                        "{stem} on {} ({precision}, -std=gnu11): fused multiply-add `{}`",
                        target.name(),
                        line.trim()
                    );
                }
            }
        }
    }
}
