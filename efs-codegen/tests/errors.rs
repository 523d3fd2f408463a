//! Every error the command line prints, against snapshots in `tests/snapshots/errors/`:
//! `error: PATH: what went wrong (hint)` on one line, each cause once, empty files called
//! empty, ONNX types named as ONNX names them. `EFS_BLESS=1` rewrites the snapshots.
//!
//! The commands run in a scratch directory of fixtures with relative paths, so the
//! snapshots hold no machine's paths.

mod common;

use std::path::PathBuf;

/// `(snapshot name, arguments)`, run in the fixtures directory.
const CASES: &[(&str, &[&str])] = &[
    // Usage errors (clap's own format, exit status 2).
    ("usage-unknown-command", &["frobnicate"]),
    ("usage-missing-flag", &["show"]),
    (
        "usage-bad-value",
        &["emit", "--lang", "cobol", "--policy", "policy.json"],
    ),
    (
        "usage-show-digits",
        &["show", "--policy", "policy.json", "--digits", "18"],
    ),
    (
        "usage-derive-digits",
        &["derive", "--env", "cartpole", "--digits", "0"],
    ),
    // Policy files.
    ("policy-missing", &["show", "--policy", "missing.json"]),
    ("policy-empty", &["show", "--policy", "empty.json"]),
    ("policy-malformed", &["show", "--policy", "malformed.json"]),
    (
        "policy-invalid",
        &["eval", "--policy", "invalid.json", "--obs", "obs.csv"],
    ),
    (
        "emit-empty-policy",
        &["emit", "--lang", "c", "--policy", "empty.json"],
    ),
    (
        "emit-bad-name",
        &[
            "emit",
            "--lang",
            "c",
            "--policy",
            "policy.json",
            "--name",
            "9x",
        ],
    ),
    (
        "emit-check-stdout",
        &[
            "emit",
            "--lang",
            "rust",
            "--policy",
            "policy.json",
            "-o",
            "-",
            "--check",
        ],
    ),
    // Observation CSVs.
    (
        "show-data-missing",
        &["show", "--policy", "policy.json", "--data", "missing.csv"],
    ),
    (
        "show-data-bad-cell",
        &["show", "--policy", "policy.json", "--data", "bad_obs.csv"],
    ),
    (
        "obs-missing",
        &["eval", "--policy", "policy.json", "--obs", "missing.csv"],
    ),
    (
        "obs-empty",
        &["eval", "--policy", "policy.json", "--obs", "empty.csv"],
    ),
    (
        "obs-bad-cell",
        &["eval", "--policy", "policy.json", "--obs", "bad_obs.csv"],
    ),
    // Behaviour datasets.
    (
        "dataset-missing",
        &[
            "dataset",
            "check",
            "--env",
            "cartpole",
            "--data",
            "missing.csv",
        ],
    ),
    (
        "dataset-empty",
        &[
            "dataset",
            "check",
            "--env",
            "cartpole",
            "--data",
            "empty.csv",
        ],
    ),
    (
        "dataset-bad-action",
        &[
            "dataset",
            "check",
            "--env",
            "cartpole",
            "--data",
            "bad_log.csv",
        ],
    ),
    (
        "derive-empty-data",
        &["derive", "--env", "cartpole", "--data", "empty.csv"],
    ),
    // Teachers.
    (
        "teacher-missing",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "missing.onnx",
        ],
    ),
    (
        "teacher-no-card",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "no-card",
        ],
    ),
    (
        "teacher-empty-card",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "empty-card",
        ],
    ),
    (
        "teacher-empty-weights",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "empty-weights",
        ],
    ),
    (
        "teacher-empty-onnx",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "empty.onnx",
        ],
    ),
    (
        "teacher-garbage-onnx",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "garbage.onnx",
        ],
    ),
    (
        "teacher-wrong-shape",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "bad_output.onnx",
        ],
    ),
    (
        "teacher-two-inputs",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "two_inputs.onnx",
        ],
    ),
    (
        "teacher-int64-output",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "int64_output.onnx",
        ],
    ),
    (
        "teacher-int64-input",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "int64_input.onnx",
        ],
    ),
    (
        "teacher-two-float-outputs",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "two_float_outputs.onnx",
        ],
    ),
    (
        "teacher-unknown-onnx-output",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "mlp_zipmap.onnx",
            "--onnx-output",
            "probs",
        ],
    ),
    (
        "teacher-unsupported-operator",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "scaler_logreg.onnx",
        ],
    ),
    (
        "teacher-ambiguous-reshape",
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            "ambiguous_reshape.onnx",
        ],
    ),
    (
        "teacher-onnx-output-of-safetensors",
        &[
            "collect",
            "--env",
            "cartpole",
            "--teacher",
            "nan-teacher",
            "--onnx-output",
            "probabilities",
            "-o",
            "out.csv",
        ],
    ),
    (
        "derive-onnx-output-of-the-built-in-teacher",
        &[
            "derive",
            "--env",
            "cartpole",
            "--onnx-output",
            "probabilities",
        ],
    ),
    (
        "teacher-wrong-env",
        &[
            "env",
            "rollout",
            "--env",
            "acrobot",
            "--teacher",
            "nan-teacher",
        ],
    ),
    (
        "teacher-nan-rollout",
        &[
            "env",
            "rollout",
            "--teacher",
            "nan-teacher",
            "--episodes",
            "2",
        ],
    ),
    (
        "teacher-nan-collect",
        &[
            "collect",
            "--env",
            "cartpole",
            "--teacher",
            "nan-teacher",
            "-o",
            "out.csv",
        ],
    ),
    (
        "teacher-nan-derive",
        &[
            "derive",
            "--env",
            "cartpole",
            "--teacher",
            "nan-teacher",
            "--out",
            "out",
        ],
    ),
    (
        "collect-missing-teacher",
        &[
            "collect",
            "--env",
            "cartpole",
            "--teacher",
            "missing",
            "-o",
            "out.csv",
        ],
    ),
    // Environments.
    (
        "env-unknown-rollout",
        &["env", "rollout", "--env", "nope", "--policy", "random"],
    ),
    (
        "env-unknown-collect",
        &[
            "collect",
            "--env",
            "nope",
            "--teacher",
            "missing",
            "-o",
            "out.csv",
        ],
    ),
    (
        "env-unknown-dataset",
        &["dataset", "check", "--env", "nope", "--data", "empty.csv"],
    ),
    ("env-unknown-derive", &["derive", "--env", "nope"]),
    ("env-unknown-teach", &["teach", "--env", "nope"]),
    (
        "env-unknown-check",
        &[
            "env",
            "check",
            "--env",
            "nope",
            "--reference",
            "missing.csv",
        ],
    ),
    (
        "env-check-missing",
        &[
            "env",
            "check",
            "--env",
            "cartpole",
            "--reference",
            "missing.csv",
        ],
    ),
    (
        "env-check-empty",
        &[
            "env",
            "check",
            "--env",
            "cartpole",
            "--reference",
            "empty.csv",
        ],
    ),
    (
        "env-check-empty-ib",
        &[
            "env",
            "check",
            "--env",
            "industrial-benchmark",
            "--reference",
            "empty.csv",
        ],
    ),
    (
        "rollout-no-such-policy",
        &["env", "rollout", "--env", "cartpole", "--policy", "randon"],
    ),
    (
        "rollout-policy-of-another-env",
        &[
            "env",
            "rollout",
            "--env",
            "acrobot",
            "--policy",
            "policy.json",
        ],
    ),
    // Diffs.
    ("diff-missing", &["diff", "missing.json", "policy.json"]),
    ("diff-empty", &["diff", "policy.json", "empty.json"]),
    ("diff-malformed", &["diff", "policy.json", "malformed.json"]),
    (
        "diff-other-observations",
        &["diff", "policy.json", "other_observations.json"],
    ),
    (
        "diff-other-actions",
        &["diff", "policy.json", "other_actions.json"],
    ),
    (
        "diff-unknown-env",
        &["diff", "policy.json", "policy.json", "--env", "nope"],
    ),
    (
        "diff-env-of-other-observations",
        &["diff", "policy.json", "policy.json", "--env", "acrobot"],
    ),
    (
        "diff-zero-episodes",
        &["diff", "policy.json", "policy.json", "--episodes", "0"],
    ),
    (
        "diff-gate-without-env",
        &[
            "diff",
            "no_env.json",
            "no_env.json",
            "--max-disagreement",
            "0.1",
        ],
    ),
    (
        "usage-diff-bad-fraction",
        &[
            "diff",
            "policy.json",
            "policy.json",
            "--max-disagreement",
            "1.5",
        ],
    ),
    // Flags that only the command can judge.
    (
        "derive-zero-episodes",
        &["derive", "--env", "cartpole", "--eval-episodes", "0"],
    ),
    (
        "derive-bad-operators",
        &["derive", "--env", "cartpole", "--operators", "add,foo"],
    ),
    (
        "derive-action-map-without-data",
        &["derive", "--env", "cartpole", "--action-map", "1,0"],
    ),
    (
        "collect-zero-episodes",
        &[
            "collect",
            "--env",
            "cartpole",
            "--teacher",
            "nan-teacher",
            "--episodes",
            "0",
            "-o",
            "out.csv",
        ],
    ),
];

/// The scratch directory of fixtures the cases refer to.
fn fixtures() -> PathBuf {
    let dir = common::temp("efs-errors", "fixtures");
    let w = |name: &str, bytes: &[u8]| std::fs::write(dir.join(name), bytes).unwrap();
    for name in ["empty.json", "empty.csv", "empty.onnx"] {
        w(name, b"");
    }
    w("malformed.json", b"{\"format_version\": 1,\n  \"env\": \n");
    let policy =
        std::fs::read_to_string(common::root().join("examples/policies/cartpole_linear.json"))
            .unwrap();
    w("policy.json", policy.as_bytes());
    w(
        "invalid.json",
        policy
            .replacen("\"cartpole\"", "\"cart pole\"", 1)
            .as_bytes(),
    );
    for (name, from, to) in [
        ("other_observations.json", "\"x_dot\"", "\"v\""),
        ("other_actions.json", "\"push_right\"", "\"push\""),
        ("no_env.json", "\"cartpole\"", "\"none\""),
    ] {
        w(name, policy.replacen(from, to, 1).as_bytes());
    }
    w("obs.csv", b"x,x_dot,theta,theta_dot\n0,0,0,0\n");
    w(
        "bad_obs.csv",
        b"x,x_dot,theta,theta_dot\n0.1,0,0,0\n0.2,abc,0,0\n",
    );
    w(
        "bad_log.csv",
        b"x,x_dot,theta,theta_dot,action\n0,0,0,0,1\n0,0,0,0,2\n",
    );
    w("garbage.onnx", b"this is not a protobuf message\n");
    for name in [
        "bad_output.onnx",
        "two_inputs.onnx",
        "int64_output.onnx",
        "int64_input.onnx",
    ] {
        std::fs::copy(
            common::root().join("tests/in/onnx").join(name),
            dir.join(name),
        )
        .unwrap();
    }
    for name in [
        "two_float_outputs.onnx",
        "mlp_zipmap.onnx",
        "scaler_logreg.onnx",
        "ambiguous_reshape.onnx",
    ] {
        std::fs::copy(
            common::root().join("tests/in/onnx/sklearn").join(name),
            dir.join(name),
        )
        .unwrap();
    }
    std::fs::create_dir(dir.join("no-card")).unwrap();
    std::fs::create_dir(dir.join("empty-card")).unwrap();
    w("empty-card/teacher.json", b"");
    common::nan_teacher(&dir.join("nan-teacher"));
    std::fs::create_dir(dir.join("empty-weights")).unwrap();
    std::fs::copy(
        dir.join("nan-teacher/teacher.json"),
        dir.join("empty-weights/teacher.json"),
    )
    .unwrap();
    w("empty-weights/teacher.safetensors", b"");
    dir
}

/// What a snapshot holds: the command, its standard error and its exit status.
fn transcript(args: &[&str], stderr: &str, status: Option<i32>) -> String {
    let status = status.map_or_else(|| "killed".to_owned(), |c| c.to_string());
    format!(
        "$ efs-codegen {}\n{stderr}[exit status {status}]\n",
        args.join(" ")
    )
}

#[test]
fn every_error_reads_as_its_snapshot() {
    let dir = fixtures();
    let before = common::entries(&dir);
    let snapshots = common::root().join("efs-codegen/tests/snapshots/errors");
    let bless = std::env::var_os("EFS_BLESS").is_some_and(|v| v == "1");
    let mut stale = Vec::new();
    for (name, args) in CASES {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_efs-codegen"))
            .args(*args)
            .current_dir(&dir)
            .env("RAYON_NUM_THREADS", "1")
            .output()
            .unwrap();
        let stderr = common::stderr(&o);
        assert!(o.stdout.is_empty(), "{name}: stdout {}", common::stdout(&o));
        stale.extend(style_problems(name, &stderr, o.status.code()));
        let actual = transcript(args, &stderr, o.status.code());
        let path = snapshots.join(format!("{name}.txt"));
        if bless {
            std::fs::create_dir_all(&snapshots).unwrap();
            std::fs::write(&path, &actual).unwrap();
        } else if std::fs::read_to_string(&path).ok().as_deref() != Some(&actual) {
            stale.push(format!("{}:\n{actual}", path.display()));
        }
    }
    // A failing command leaves nothing behind.
    assert_eq!(common::entries(&dir), before);
    let names: Vec<String> = CASES.iter().map(|(n, _)| format!("{n}.txt")).collect();
    for file in common::entries(&snapshots) {
        if !names.contains(&file) {
            if bless {
                std::fs::remove_file(snapshots.join(&file)).unwrap();
            } else {
                stale.push(format!("{file}: no case writes it"));
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(
        stale.is_empty(),
        "stale error snapshots (rewrite them with `EFS_BLESS=1 cargo test -p efs-codegen --test \
         errors` and review the diff):\n\n{}",
        stale.join("\n")
    );
}

/// The rules every message keeps, whatever its snapshot says: what breaks them.
fn style_problems(name: &str, stderr: &str, status: Option<i32>) -> Vec<String> {
    let mut problems = Vec::new();
    let mut fail = |what: &str| problems.push(format!("{name}: {what}: {stderr}"));
    if name.starts_with("usage-") {
        if status != Some(2) || !stderr.starts_with("error: ") {
            fail("a usage error is clap's `error: ...` with exit status 2");
        }
        return problems;
    }
    if status != Some(1) {
        fail("exit status 1 expected");
    }
    let lines: Vec<&str> = stderr.lines().collect();
    if lines.len() != 1 || !lines[0].starts_with("error: ") {
        fail("one line `error: ...` expected");
    }
    let line = lines.first().copied().unwrap_or_default();
    if line.contains("TDim") {
        fail("tract's type name");
    }
    // Each cause once: no OS error, path or clause twice.
    if line.matches("(os error").count() > 1 {
        fail("the OS error twice");
    }
    let body = line.strip_prefix("error: ").unwrap_or(line);
    let clauses: Vec<&str> = body.split(": ").collect();
    for (i, c) in clauses.iter().enumerate() {
        if clauses[..i].contains(c) {
            fail(&format!("`{c}` twice"));
        }
    }
    if name.contains("empty") && !line.contains("the file is empty") {
        fail("an empty file not called empty");
    }
    problems
}
