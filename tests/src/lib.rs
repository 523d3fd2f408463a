//! Workspace-level integration tests live in `tests/tests/`; this crate holds their shared
//! helpers: paths into the repository and the reference material, and snapshot comparison.

use std::path::{Path, PathBuf};

use efs_core::policy::{PolicyBuilder, Provenance, ValidPolicy};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}

/// Compares `actual` with the checked-in file `rel` (relative to the workspace root). With
/// `EFS_BLESS=1` in the environment the file is rewritten instead.
///
/// # Panics
/// When the file differs (naming the command that regenerates it) or cannot be read.
pub fn check_snapshot(rel: &str, actual: &str) {
    let path = root().join(rel);
    if std::env::var_os("EFS_BLESS").is_some_and(|v| v == "1") {
        std::fs::create_dir_all(path.parent().expect("a file has a parent")).expect("create dir");
        std::fs::write(&path, actual).expect("write snapshot");
        return;
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; run `EFS_BLESS=1 cargo test -p efs-tests` to create it",
            path.display()
        )
    });
    if expected != actual {
        let line = expected
            .lines()
            .zip(actual.lines())
            .position(|(a, b)| a != b)
            .map_or_else(
                || expected.lines().count().min(actual.lines().count()) + 1,
                |i| i + 1,
            );
        panic!(
            "{} is stale (first difference at line {line}); regenerate it with `EFS_BLESS=1 cargo test -p efs-tests`",
            path.display()
        );
    }
}

fn example_provenance(note: &str) -> Provenance {
    Provenance {
        note: Some(note.to_owned()),
        tool_version: env!("CARGO_PKG_VERSION").to_owned(),
        ..Provenance::default()
    }
}

/// `examples/policies/all_ops.json`: three actions over three inputs, using all 19 operators,
/// with subexpressions shared between actions.
pub fn all_ops_policy() -> ValidPolicy {
    let mut b = PolicyBuilder::new("none", &["a", "b", "c"], &["act_a", "act_b", "act_c"]);
    b.head(
        0.25,
        &[
            (1.5, "sqrt_abs(a) * b % c"),
            (-0.75, "logistic(a - b)"),
            (2.0, "max(sin(a), cos(b))"),
        ],
    )
    .and_then(|b| {
        b.head(
            -0.5,
            &[
                (1.0, "a / c"),
                (0.3, "ln(b)"),
                (0.2, "log2(a * c)"),
                (0.1, "log10(abs(b) + c)"),
                (0.125, "sqrt_abs(a) * b % c"),
            ],
        )
    })
    .and_then(|b| {
        b.head(
            0.0,
            &[
                (0.1, "cube(min(a, -c))"),
                (0.05, "square(cbrt(b))"),
                (1.0, "-a + b"),
                (0.01, "sin(a)"),
            ],
        )
    })
    .expect("formulas parse");
    b.provenance(example_provenance(
        "hand-written example using all 19 operators",
    ));
    b.build().expect("example is valid")
}

/// `examples/policies/cartpole_linear.json`: Gymnasium's `cp_linear` heuristic (push right iff
/// 0.1 x + 0.5 x_dot + 3 theta + theta_dot > 0) as a policy.
pub fn cartpole_linear_policy() -> ValidPolicy {
    let mut b = PolicyBuilder::new(
        "cartpole",
        &["x", "x_dot", "theta", "theta_dot"],
        &["push_left", "push_right"],
    );
    b.head(0.0, &[])
        .and_then(|b| {
            b.head(
                0.0,
                &[
                    (0.1, "x"),
                    (0.5, "x_dot"),
                    (3.0, "theta"),
                    (1.0, "theta_dot"),
                ],
            )
        })
        .expect("formulas parse");
    b.provenance(example_provenance(
        "hand-written: the cp_linear reference heuristic",
    ));
    b.build().expect("example is valid")
}
