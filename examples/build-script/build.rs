//! Compiles `policy.json` into `$OUT_DIR/cartpole.rs` with the lean code generator
//! (`efs-codegen` without its `cli` feature), exactly as `efs-codegen emit --lang rust
//! --policy policy.json --name cartpole` would write it.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn main() -> ExitCode {
    let policy_file = Path::new("policy.json");
    // Regenerate when the policy changes, and only then.
    println!("cargo::rerun-if-changed={}", policy_file.display());
    match generate(policy_file) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            // cargo shows a failing build script's stderr: name the file and the problem.
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn generate(policy_file: &Path) -> Result<(), String> {
    let policy = efs_ir::policy::load_policy(policy_file).map_err(|e| e.to_string())?;
    let files = efs_codegen::generate(&policy, efs_codegen::Lang::Rust, "cartpole")
        .map_err(|e| format!("{}: {e}", policy_file.display()))?;
    let out = PathBuf::from(std::env::var_os("OUT_DIR").ok_or("OUT_DIR is not set")?);
    let target = out.join("cartpole.rs");
    std::fs::write(&target, &files[0].contents)
        .map_err(|e| format!("cannot write {}: {e}", target.display()))
}
