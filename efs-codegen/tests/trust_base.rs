//! The code generator's dependency graph stays small: `efs-codegen` without its `cli`
//! feature is the trust base of every shipped controller (ARCHITECTURE.md, "Invariants").
//!
//! Each test asks cargo itself (`cargo tree`, offline and locked) for the graph, so a new
//! dependency anywhere in the lean library, direct or transitive, is caught here.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

/// Crates the code generator must never pull in: numerics, evolution, networks, the CLI.
const HEAVY: &[&str] = &[
    "efs-core",
    "efs-teacher",
    "faer",
    "statrs",
    "rayon",
    "candle-core",
    "candle-nn",
    "tract-onnx",
    "tract-core",
    "plotters",
    "clap",
    "indicatif",
    "anyhow",
    "rand",
    "csv",
];

/// The most crates (names with versions, the root included) the lean library may have.
const MAX_CRATES: usize = 40;

/// `cargo tree -p PACKAGE -e normal` with `args`, as the set of `name version`.
fn tree_with(package: &str, args: &[&str]) -> BTreeSet<String> {
    let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(&workspace)
        .args([
            "tree",
            "--offline",
            "--locked",
            "--prefix",
            "none",
            "-e",
            "normal",
        ])
        .args(["-p", package])
        .args(args)
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("UTF-8");
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let mut words = l.split_whitespace();
            let name = words.next().unwrap_or_default();
            let version = words.next().unwrap_or_default();
            format!("{name} {version}")
        })
        .collect()
}

/// The lean tree: `cargo tree -p PACKAGE --no-default-features -e normal` with `extra`.
fn tree(package: &str, extra: &[&str]) -> BTreeSet<String> {
    let mut args = vec!["--no-default-features"];
    args.extend_from_slice(extra);
    tree_with(package, &args)
}

fn names(crates: &BTreeSet<String>) -> BTreeSet<&str> {
    crates.iter().filter_map(|c| c.split(' ').next()).collect()
}

#[test]
fn the_lean_code_generator_has_at_most_40_crates_and_no_heavy_one() {
    let crates = tree("efs-codegen", &[]);
    assert!(
        crates.len() <= MAX_CRATES,
        "{} crates (limit {MAX_CRATES}):\n{crates:#?}",
        crates.len()
    );
    let present = names(&crates);
    for heavy in HEAVY {
        assert!(
            !present.contains(heavy),
            "{heavy} is in the lean tree:\n{crates:#?}"
        );
    }
    // What the generator is built from, so the test notices if the graph is not the one
    // it believes it checks.
    for needed in [
        "efs-codegen",
        "efs-ir",
        "askama",
        "syn",
        "quote",
        "prettyplease",
    ] {
        assert!(
            present.contains(needed),
            "{needed} missing from\n{crates:#?}"
        );
    }
}

#[test]
fn no_target_adds_a_heavy_crate_to_the_lean_code_generator() {
    let crates = tree("efs-codegen", &["--target", "all"]);
    let present = names(&crates);
    for heavy in HEAVY {
        assert!(
            !present.contains(heavy),
            "{heavy} is in the lean tree:\n{crates:#?}"
        );
    }
}

#[test]
fn the_policy_ir_depends_on_no_evolution_code_and_no_numerics() {
    let crates = tree("efs-ir", &["--target", "all"]);
    let present = names(&crates);
    for heavy in HEAVY {
        assert!(
            !present.contains(heavy),
            "{heavy} is in efs-ir's tree:\n{crates:#?}"
        );
    }
    // Only serialisation, errors and the digest (and what those need).
    for direct in ["serde", "serde_json", "thiserror", "sha2"] {
        assert!(
            present.contains(direct),
            "{direct} missing from\n{crates:#?}"
        );
    }
    assert!(crates.len() <= 30, "{} crates:\n{crates:#?}", crates.len());
}

#[test]
fn the_full_command_line_does_pull_in_the_heavy_crates() {
    // The check above is only meaningful if `cargo tree` sees them when they are there.
    let present = tree_with("efs-codegen", &[]);
    let present = names(&present);
    for heavy in ["efs-core", "faer", "rayon", "clap", "plotters"] {
        assert!(
            present.contains(heavy),
            "{heavy} not found in the full tree"
        );
    }
}
