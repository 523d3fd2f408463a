//! The generated Rust compiles in a `#![no_std]` crate under `#![deny(warnings)]`, in both
//! precisions: every snapshot input (all 19 operators among them) and the four shipped
//! policies, as one library crate built by `rustc` for the host. The controllers need only
//! `core`: the transcendental functions and `sqrt` are pasted from `efs_ir::ops::portable64`
//! / `portable32`.

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use efs_core::ops::Precision;
use efs_core::policy::load_policy;
use efs_tests::toolchain::{fresh_dir, run};
use efs_tests::{codegen_inputs, root};

#[test]
fn generated_rust_builds_in_a_no_std_crate() {
    let mut policies = codegen_inputs();
    for env in ["acrobot", "cartpole", "industrial-benchmark", "mountaincar"] {
        let path = root().join("generated").join(env).join("policy.json");
        let p = load_policy(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        policies.push((format!("shipped_{env}"), p));
    }
    let dir = fresh_dir(Path::new(env!("CARGO_TARGET_TMPDIR")), "no_std");
    let mut lib = String::from(
        "#![no_std]\n#![deny(warnings)]\n//! Every generated controller, in a no_std crate.\n",
    );
    let mut n = 0;
    for precision in [Precision::F64, Precision::F32] {
        for (stem, p) in &policies {
            let module = format!("m{n}");
            n += 1;
            let files = efs_codegen::generate_with(p, efs_codegen::Lang::Rust, "c", "c", precision)
                .unwrap_or_else(|e| panic!("{stem} ({precision}): {e}"));
            std::fs::write(dir.join(format!("{module}.rs")), &files[0].contents).expect("write");
            // `pub` so that nothing is dead code; a doc comment for `missing_docs`.
            let _ = writeln!(lib, "/// {stem} ({precision})\npub mod {module};");
        }
    }
    std::fs::write(dir.join("lib.rs"), lib).expect("write lib.rs");
    let mut rustc = Command::new(std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into()));
    rustc.current_dir(&dir).args([
        "--edition",
        "2024",
        "--crate-type",
        "rlib",
        "--crate-name",
        "controllers",
        "-W",
        "missing_docs",
        "-C",
        "opt-level=1",
        "lib.rs",
    ]);
    run(&mut rustc, "");
    assert!(
        dir.join("libcontrollers.rlib").is_file(),
        "rustc wrote no library"
    );
    // The crate really is core-only: no code line names std (provenance comments may).
    for i in 0..n {
        let text = std::fs::read_to_string(dir.join(format!("m{i}.rs"))).expect("read");
        let std_lines: Vec<&str> = text
            .lines()
            .filter(|l| !l.trim_start().starts_with("//") && l.contains("std::"))
            .collect();
        assert!(
            std_lines.is_empty(),
            "m{i}.rs refers to std:\n{}",
            std_lines.join("\n")
        );
    }
}
