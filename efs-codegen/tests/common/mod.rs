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
