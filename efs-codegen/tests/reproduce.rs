//! `efs-codegen reproduce --quick` on CartPole: the report's structure, the statistics, the
//! figures, and that a second invocation resumes from the saved runs.

mod common;

use std::path::Path;

use common::{ok, run_with};

/// The rewards of every method in every run, from results.json (timings left out: they
/// are the only thing allowed to differ between invocations).
fn rewards(results: &serde_json::Value) -> Vec<(String, u64, String, f64)> {
    let mut out = Vec::new();
    for r in results.as_array().expect("an array of runs") {
        let env = r["env"].as_str().unwrap().to_owned();
        let run = r["run"].as_u64().unwrap();
        for (k, m) in r["methods"].as_object().unwrap() {
            out.push((env.clone(), run, k.clone(), m["reward"].as_f64().unwrap()));
        }
    }
    out
}

fn read(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Two results of a method agree in everything but their timings.
fn assert_same_result(a: &serde_json::Value, b: &serde_json::Value, key: &str) {
    for field in [
        "reward",
        "imitation_mse",
        "depth",
        "weighted_leaves",
        "operators",
    ] {
        assert!(!a[field].is_null(), "{key} {field}: {a}");
        assert_eq!(a[field], b[field], "{key} {field}");
    }
}

#[test]
fn quick_reproduce_writes_every_table_and_figure_and_resumes() {
    let base = Path::new(env!("CARGO_TARGET_TMPDIR")).join("reproduce-quick");
    let _ = std::fs::remove_dir_all(&base);
    let out = base.join("a");
    let out_s = out.to_str().unwrap();
    let o = run_with(
        &["reproduce", "--quick", "--envs", "cartpole", "--out", out_s],
        "2",
    );
    ok(&o);
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    for heading in [
        "## Table 3: mean return per method",
        "## Table 4: EFS with and without operator optimisation",
        "## Table 5: the simplification series",
        "## Tables 6 and 7: depth and weighted number of leaf nodes",
        "## Table 8: training time (seconds)",
        "## Figures",
    ] {
        assert!(report.contains(heading), "missing `{heading}` in\n{report}");
    }
    assert!(report.contains("quick configuration"));
    // Table 3: every method has a row; every non-EFS row carries a mark and a p-value in
    // [0, 1] (the rank-sum test ran), and the paper's CartPole figure sits beside ours.
    let table3: Vec<&str> = report
        .split("## Table 3")
        .nth(1)
        .unwrap()
        .split("## Table 4")
        .next()
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("| "))
        .collect();
    for name in [
        "EFS",
        "EFS with 10 restarts",
        "EFS with 10 restarts and DAgger",
        "GP",
        "Linear regression",
        "Decision tree",
        "KNN",
        "Neural network",
    ] {
        let row = table3
            .iter()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap_or_else(|| panic!("no row for {name}"));
        if name != "EFS" {
            let p: f64 = row
                .split("(p ")
                .nth(1)
                .and_then(|t| t.split(')').next())
                .unwrap_or_else(|| panic!("no p-value in {row}"))
                .parse()
                .unwrap();
            assert!((0.0..=1.0).contains(&p), "{row}");
            assert!(
                row.contains(" - (p") || row.contains(" + (p") || row.contains(" ~ (p"),
                "{row}"
            );
        }
    }
    assert!(table3.iter().any(|l| l.contains("| 982.642 |")));
    // The summary of the tests names every other method once, in one of three groups.
    let standing = report
        .lines()
        .find(|l| l.starts_with("- CartPole. Ahead of: "))
        .unwrap_or_else(|| panic!("no standing line in\n{report}"));
    assert!(standing.contains(". Level with: ") && standing.contains(". Behind: "));
    for name in [
        "GP",
        "Linear regression",
        "Decision tree",
        "KNN",
        "Neural network",
        "EFS with 10 restarts and DAgger",
    ] {
        assert_eq!(standing.matches(name).count(), 1, "{name} in {standing}");
    }
    // EFS with restarts, with and without DAgger, has a row in Tables 6–8 and the
    // comparison with the teacher names it.
    for name in ["EFS with 10 restarts", "EFS with 10 restarts and DAgger"] {
        for table in ["6 (depth)", "7 (weighted leaves)", "8"] {
            let row = format!("| {table} | {name} |");
            assert!(report.contains(&row), "no `{row}` in\n{report}");
        }
    }
    assert!(report.contains(
        "EFS against its own teacher, run by run (EFS / EFS with 10 restarts / EFS with 10 \
         restarts and DAgger):"
    ));
    assert!(
        report
            .lines()
            .any(|l| l.starts_with("- EFS with 10 restarts and DAgger: ")
                && l.contains("up to 3 DAgger rounds")),
        "no protocol line for efs_dagger in\n{report}"
    );
    // Table 5 has the rows k = 0..=10 with the paper's numbers.
    assert!(report.contains("| 10 |") && report.contains("| 981.665 |"));
    // The figures exist and are SVG.
    for f in [
        "figures/fig7-rewards-cartpole.svg",
        "figures/fig10-simplification-cartpole.svg",
        "figures/fig6-imitation-cartpole.svg",
    ] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(svg.trim_start().starts_with("<svg"), "{f}");
        assert!(report.contains(f), "the report links {f}");
    }
    // results.json: 3 runs × 8 method entries, finite rewards.
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    // Without --gp-opsearch, GP evolves with the operator set EFS's search chose.
    for r in results.as_array().unwrap() {
        let ops = &r["methods"]["efs"]["operators"];
        assert!(ops.as_array().is_some_and(|a| !a.is_empty()), "{r}");
        assert_eq!(ops, &r["methods"]["gp"]["operators"]);
        // EFS with restarts (and DAgger) starts from the same run's operator search.
        assert_eq!(ops, &r["methods"]["efs_restarts"]["operators"]);
        assert_eq!(ops, &r["methods"]["efs_dagger"]["operators"]);
    }
    let first = rewards(&results);
    assert_eq!(first.len(), 3 * 9, "{first:?}");
    assert!(first.iter().all(|r| r.3.is_finite()));
    // CartPole rewards are episode lengths: between 1 and 1001.
    assert!(
        first.iter().all(|r| (1.0..=1001.0).contains(&r.3)),
        "{first:?}"
    );

    // A second invocation reuses the saved runs: same results, byte for byte.
    let before = std::fs::read(out.join("results.json")).unwrap();
    let o = run_with(
        &["reproduce", "--quick", "--envs", "cartpole", "--out", out_s],
        "2",
    );
    ok(&o);
    assert_eq!(before, std::fs::read(out.join("results.json")).unwrap());

    // A run saved before `efs_restarts` and `efs_dagger` existed is topped up with the same
    // results as a fresh run's (see also `a_run_saved_without_efs_dagger_is_topped_up`).
    let saved = out.join("runs/cartpole/run-1.json");
    let mut r1 = read(&saved);
    let original = r1["methods"].clone();
    for key in ["efs_restarts", "efs_dagger"] {
        r1["methods"].as_object_mut().unwrap().remove(key);
    }
    std::fs::write(&saved, serde_json::to_string_pretty(&r1).unwrap()).unwrap();
    let o = run_with(
        &["reproduce", "--quick", "--envs", "cartpole", "--out", out_s],
        "1",
    );
    ok(&o);
    let topped = read(&saved);
    for key in ["efs_restarts", "efs_dagger"] {
        assert_same_result(&topped["methods"][key], &original[key], key);
    }

    // Fewer runs reuse the first saved ones (the number of runs is not part of a run's
    // settings): a marker written into run 0 shows up, run 2 is left out.
    let saved0 = out.join("runs/cartpole/run-0.json");
    let mut r0: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&saved0).unwrap()).unwrap();
    r0["methods"]["linear"]["reward"] = serde_json::json!(123.25);
    std::fs::write(&saved0, serde_json::to_string_pretty(&r0).unwrap()).unwrap();
    let quick_runs = |runs: &str, out: &str| {
        let args = [
            "reproduce",
            "--quick",
            "--envs",
            "cartpole",
            "--runs",
            runs,
            "--out",
            out,
        ];
        ok(&run_with(&args, "1"));
    };
    quick_runs("2", out_s);
    let two: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("results.json")).unwrap()).unwrap();
    let two = two.as_array().unwrap();
    assert_eq!(two.len(), 2);
    assert_eq!(two[0]["methods"]["linear"]["reward"], 123.25);
    assert_eq!(
        two[1]["methods"]["efs"]["reward"],
        r1["methods"]["efs"]["reward"]
    );
    assert_eq!(two[0]["settings"]["runs"], 2);

    // A fresh run on one thread gives the same rewards as on two.
    let out1 = base.join("b");
    quick_runs("1", out1.to_str().unwrap());
    let one: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out1.join("results.json")).unwrap()).unwrap();
    let one = rewards(&one);
    let run0: Vec<_> = first.iter().filter(|r| r.1 == 0).cloned().collect();
    assert_eq!(one, run0);
}

/// On MountainCar the quick run's EFS stays below the teacher, so `efs_dagger` runs DAgger
/// rounds (on CartPole it stops before the first). A run saved with `efs_restarts` but
/// without `efs_dagger` gets only `efs_dagger` added, equal to a fresh run's (on another
/// thread count).
#[test]
fn a_run_saved_without_efs_dagger_is_topped_up() {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("reproduce-dagger");
    let _ = std::fs::remove_dir_all(&out);
    let args = [
        "reproduce",
        "--quick",
        "--envs",
        "mountaincar",
        "--runs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    ok(&run_with(&args, "2"));
    let saved = out.join("runs/mountaincar/run-0.json");
    let mut r0 = read(&saved);
    let original = r0["methods"].clone();
    let (restarts, dagger) = (&original["efs_restarts"], &original["efs_dagger"]);
    // DAgger ran and shipped a round of its own: not the restarts' policy.
    assert!(
        ["reward", "imitation_mse", "depth", "weighted_leaves"]
            .iter()
            .any(|f| restarts[f] != dagger[f]),
        "efs_dagger shipped efs_restarts' policy: no DAgger round won on MountainCar\n\
         {restarts}\n{dagger}"
    );
    assert_eq!(dagger["operators"], original["efs"]["operators"]);
    r0["methods"].as_object_mut().unwrap().remove("efs_dagger");
    std::fs::write(&saved, serde_json::to_string_pretty(&r0).unwrap()).unwrap();
    ok(&run_with(&args, "1"));
    let topped = read(&saved);
    assert_same_result(&topped["methods"]["efs_dagger"], dagger, "efs_dagger");
    // The method already there is not recomputed (its timings are the saved ones).
    assert_eq!(&topped["methods"]["efs_restarts"], restarts);
}

#[test]
fn reproduce_rejects_bad_arguments() {
    let o = run_with(&["reproduce", "--envs", "pong", "--quick"], "1");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("unknown environment `pong`"), "{err}");
    let o = run_with(&["reproduce", "--runs", "0", "--quick"], "1");
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("at least 1"));
    let o = run_with(
        &[
            "reproduce",
            "--envs",
            "cartpole",
            "--quick",
            "--teachers",
            "/nonexistent",
        ],
        "1",
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no teacher for cartpole"));
}
