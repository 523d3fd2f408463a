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
//!   (`EFS_FIRMWARE_POLICIES`, default 300), each on boundary and random rows;
//! - continuous controllers (format version 2, `void NAME_act(obs, act)`): the shipped ones
//!   (each `generated/<env>/policy.json` whose policy is continuous, once checked in) and
//!   the fixtures of `tests/in/continuous/` on interpreter episodes, Gaussian and boundary
//!   rows, and a seeded corpus of random continuous policies (a sixth as many as the argmax corpus,
//!   all 19 operators again) whose bounds the scores cross below, above and inside, with
//!   NaN and ±inf scores; their lines carry the scores and the commands' bits, which must be
//!   [`ValidPolicy::commands`] / [`ValidPolicy::commands_f32`].
//!
//! Every controller object may call only `sqrt`, `fabs`, `fmod`, `memcpy` (and their `f`
//! variants; on the M4 also the EABI helpers), never a transcendental libm routine; binary32
//! objects for the M4 reference no double-precision helper (`__aeabi_d*`, `__aeabi_f2d`) and
//! compile with `-Wdouble-promotion -Werror`. The closed-loop proof replays the Cortex-M4's
//! actions (and the continuous controllers' commands, through `pendulum` and
//! `mountaincar-continuous`) through the environments and demands the interpreter's
//! observations and returns.

use std::path::{Path, PathBuf};

use efs_core::efs::derive::protocol_env_options;
use efs_core::env::make;
use efs_core::ops::Op;
use efs_core::policy::{ValidPolicy, load_policy};
use efs_tests::firmware::{
    ClipBranches, Firmware, Precision, Rng, Target, assert_lines, available_precisions,
    boundary_rows, clip_branches, continuous_corpus, forbidden_symbols, gaussian_rows,
    line_commands, operators_used, random_corpus, record, run_commands, tools_present,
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

/// The continuous controllers as `(environment, policy)`: every shipped continuous
/// `generated/<env>/policy.json` (none before they are checked in), then the fixtures of
/// `tests/in/continuous/` (always: they are small and deterministic), see
/// [`efs_tests::continuous_controllers`].
fn continuous_cases() -> Vec<(String, ValidPolicy)> {
    efs_tests::continuous_controllers()
        .into_iter()
        .map(|c| (c.env, c.policy))
        .collect()
}

/// The shipped argmax controllers and the continuous ones ([`continuous_cases`]), as
/// `(environment, policy)`.
fn closed_loop_cases() -> Vec<(String, ValidPolicy)> {
    shipped()
        .into_iter()
        .map(|(env, p)| (env.to_owned(), p))
        .chain(continuous_cases())
        .collect()
}

/// Clip branches every continuous batch must reach, in each precision.
const MIN_BRANCHES: ClipBranches = ClipBranches {
    below: 100,
    above: 100,
    inside: 100,
    nan: 100,
    pos_inf: 20,
    neg_inf: 20,
};

/// The continuous part of the corpus: every operator, and every branch of the clip (below,
/// above, inside, NaN) and ±inf scores, in `precision`.
fn check_continuous_coverage(
    policies: &[ValidPolicy],
    rows: &[(usize, Vec<f64>)],
    precision: Precision,
) {
    let continuous: Vec<ValidPolicy> = policies
        .iter()
        .filter(|p| p.is_continuous())
        .cloned()
        .collect();
    let seen = operators_used(&continuous);
    let missing: Vec<&str> = Op::ALL
        .into_iter()
        .filter(|op| !seen[op.index()])
        .map(Op::name)
        .collect();
    assert!(
        missing.is_empty(),
        "operators never exercised by a continuous controller: {missing:?}"
    );
    let n = clip_branches(policies, rows, precision);
    eprintln!("{precision}: continuous scores against their bounds: {n:?}");
    let m = MIN_BRANCHES;
    assert!(
        n.below >= m.below
            && n.above >= m.above
            && n.inside >= m.inside
            && n.nan >= m.nan
            && n.pos_inf >= m.pos_inf
            && n.neg_inf >= m.neg_inf,
        "{precision}: clip branches {n:?}, want at least {m:?}"
    );
}

/// Interpreter episodes, Gaussian and boundary rows of `p` on `env_id`, as rows of policy
/// `i`.
fn episode_rows(
    env_id: &str,
    p: &ValidPolicy,
    i: usize,
    precision: Precision,
    rng: &mut Rng,
) -> Vec<(usize, Vec<f64>)> {
    let mut env = make(env_id, &protocol_env_options(env_id)).expect("environment");
    let mut traj = record(env.as_mut(), p, precision, 3, 1_000).rows;
    traj.truncate(1_500);
    let gauss = gaussian_rows(&traj, 200, rng);
    let bounds = boundary_rows(p.n_obs(), 200, rng);
    traj.into_iter()
        .chain(gauss)
        .chain(bounds)
        .map(|r| (i, r))
        .collect()
}

/// The shipped controllers, the continuous ones ([`continuous_cases`]), the random corpus
/// and the random continuous corpus in one batch: `(policies, rows)`, rows sorted by policy.
fn corpus(precision: Precision) -> (Vec<ValidPolicy>, Vec<(usize, Vec<f64>)>) {
    let mut rng = Rng::new(7);
    let mut policies = Vec::new();
    let mut rows = Vec::new();
    for (env_id, p) in closed_loop_cases() {
        rows.extend(episode_rows(
            &env_id,
            &p,
            policies.len(),
            precision,
            &mut rng,
        ));
        policies.push(p);
    }
    let n: usize = std::env::var("EFS_FIRMWARE_POLICIES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300);
    let random = random_corpus(0x5eed, n)
        .into_iter()
        .chain(continuous_corpus(0xc0_26, n.div_ceil(6)));
    for (p, own) in random {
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
    check_continuous_coverage(&policies, &rows, precision);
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

/// Drives `env_id` with the controller's printed lines (`lines`, one per step) alone: every
/// observation must be the recorded one, and the episodes' lengths and returns the
/// recorded ones. A continuous controller's line gives the command, an argmax one's the
/// action. Returns the steps taken.
fn drive<'a>(
    what: &str,
    env_id: &str,
    policy: &ValidPolicy,
    precision: Precision,
    traj: &efs_tests::episodes::Trajectories,
    lines: &mut impl Iterator<Item = &'a str>,
) -> usize {
    let mut env = make(env_id, &protocol_env_options(env_id)).expect("environment");
    let mut step = 0usize;
    let mut on_track = |obs: &[f64], step: &mut usize| {
        assert!(
            traj.rows[*step]
                .iter()
                .zip(obs)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{what}: {env_id} step {step} left the interpreter's trajectory"
        );
        *step += 1;
        lines.next().expect("an M4 line per step")
    };
    let (returns, lengths) = if policy.is_continuous() {
        let n = policy.n_actions();
        run_commands(
            env.as_mut(),
            &mut |obs| line_commands(on_track(obs, &mut step), n, precision),
            EPISODES,
            0,
        )
    } else {
        efs_tests::episodes::run(
            env.as_mut(),
            &mut |obs| {
                on_track(obs, &mut step)
                    .split(',')
                    .nth(1)
                    .and_then(|a| a.parse().ok())
                    .expect("action")
            },
            EPISODES,
            0,
        )
    };
    assert_eq!(lengths, traj.lengths, "{what}: {env_id} episode lengths");
    assert!(
        returns
            .iter()
            .zip(&traj.returns)
            .all(|(a, b)| a.to_bits() == b.to_bits()),
        "{what}: {env_id} returns {returns:?} != {:?}",
        traj.returns
    );
    eprintln!("{what}: {env_id}: {step} steps of {EPISODES} episodes, returns {returns:?}");
    step
}

/// The M4 controllers (the shipped ones, argmax and continuous, and the continuous
/// fixtures of `tests/in/continuous/`) on every step of [`EPISODES`] interpreter episodes of each
/// environment; then the environment is driven by the M4's printed actions or commands alone
/// and must pass through exactly the recorded observations and earn exactly the recorded
/// returns.
#[test]
fn cortex_m4_closed_loop_episodes() {
    if !tools_present(Target::CortexM4, "the closed-loop proof") {
        return;
    }
    for precision in available_precisions() {
        let cases = closed_loop_cases();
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
        let mut lines = out.lines.lines();
        for ((env_id, p), traj) in cases.iter().zip(&trajectories) {
            let steps = drive(&what, env_id, p, precision, traj, &mut lines);
            assert_eq!(steps, traj.rows.len(), "{what}: {env_id} steps");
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
