//! Helpers shared by the integration tests that run the `efs-codegen` binary as a user does.
//!
//! Each test file is its own crate and uses only some of these, hence the `allow`.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The project root, where `examples/`, `generated/` and `tests/in/` are.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// `efs-codegen args` from the project root, `RAYON_NUM_THREADS` as the caller leaves it.
pub fn command(args: &[impl AsRef<OsStr>]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_efs-codegen"));
    c.args(args).current_dir(root());
    c
}

/// Runs `efs-codegen args` on `threads` rayon threads.
pub fn run_with(args: &[impl AsRef<OsStr>], threads: &str) -> Output {
    command(args)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap()
}

/// Runs `efs-codegen args` on one thread.
pub fn run(args: &[impl AsRef<OsStr>]) -> Output {
    run_with(args, "1")
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

/// Asserts that the command succeeded; its stdout.
pub fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    stdout(o)
}

/// Asserts that the command failed; its stderr.
pub fn fails(o: &Output) -> String {
    assert!(
        !o.status.success(),
        "should fail: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    stderr(o)
}

/// A fresh, empty directory `<prefix>-<tag>-<pid>` in the system's temporary directory.
/// Each test file passes its own prefix: the test binaries run at the same time.
pub fn temp(prefix: &str, tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("{prefix}-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes a CartPole teacher (card and safetensors) into `dir` whose first score is always
/// NaN: a NaN bias in its output layer. Loading it succeeds; acting on it must not.
pub fn nan_teacher(dir: &Path) {
    use efs_teacher::card::{CARD_FORMAT, CARD_VERSION, CardEnv, ScoreKind};
    let spec = efs_teacher::MlpSpec {
        input: 4,
        hidden: vec![3],
        output: 2,
    };
    let layers = vec![
        (vec![0.25; 12], vec![0.0; 3]),
        (vec![0.5; 6], vec![f32::NAN, 0.0]),
    ];
    let mlp = efs_teacher::Mlp::from_weights(&spec, layers).unwrap();
    let mut card = efs_teacher::TeacherCard {
        format: CARD_FORMAT.into(),
        format_version: CARD_VERSION,
        env: CardEnv {
            id: "cartpole".into(),
            max_steps: 1001,
            reward_scale: 1.0,
            setpoint: None,
            gym: None,
        },
        observations: ["x", "x_dot", "theta", "theta_dot"]
            .map(String::from)
            .to_vec(),
        actions: ["push_left", "push_right"].map(String::from).to_vec(),
        architecture: Some(spec),
        scores: ScoreKind::QValues,
        commands: None,
        weights: String::new(),
        weights_sha256: String::new(),
        onnx_output: None,
        obs_norm: efs_teacher::ObsNorm::identity(4),
        training: None,
        evaluation: None,
        command: None,
        tool_version: "test".into(),
    };
    efs_teacher::teacher::save_teacher(dir, &mlp, &mut card).unwrap();
}

/// The names of the entries of `dir`, sorted.
pub fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}
