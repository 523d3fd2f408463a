//! `efs-codegen reproduce --quick` on CartPole: the report's structure, the statistics, the
//! figures, that a second invocation resumes from the saved runs, and that shards run by GNU
//! parallel then `--render` give the same runs and results as one invocation.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use common::{fails, ok, root, run_with};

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

fn report_of(out: &Path) -> String {
    std::fs::read_to_string(out.join("REPORT.md")).unwrap()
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
    for field in ["held_out", "refined"] {
        assert_eq!(a[field], b[field], "{key} {field}");
    }
}

/// The timing fields of a method's result: wall times, the only thing two computations of
/// the same run may differ in.
const TIMINGS: [&str; 2] = ["seconds", "evolution_seconds"];

/// A saved run's text with the values of its timing fields blanked out, every other byte
/// kept.
fn masked_timings(text: &str) -> String {
    text.lines()
        .map(|line| {
            let trimmed = line.trim_start();
            match TIMINGS
                .iter()
                .find(|t| trimmed.starts_with(&format!("\"{t}\": ")))
            {
                Some(t) => {
                    let indent = &line[..line.len() - trimmed.len()];
                    let comma = if line.ends_with(',') { "," } else { "" };
                    format!("{indent}\"{t}\": <time>{comma}")
                }
                None => line.to_owned(),
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// results.json without the timing fields.
fn without_timings(mut results: serde_json::Value) -> serde_json::Value {
    for r in results.as_array_mut().expect("an array of runs") {
        for m in r["methods"].as_object_mut().unwrap().values_mut() {
            for t in TIMINGS {
                m.as_object_mut().unwrap().remove(t);
            }
        }
    }
    results
}

/// One plain `reproduce --quick --envs cartpole` (3 runs), shared by the tests that need
/// it: its directory, and its results.json and run files as first written (the resume test
/// edits the directory afterwards).
struct Plain {
    out: PathBuf,
    results: serde_json::Value,
    runs: Vec<String>,
}

fn plain() -> &'static Plain {
    static PLAIN: OnceLock<Plain> = OnceLock::new();
    PLAIN.get_or_init(|| {
        let base = Path::new(env!("CARGO_TARGET_TMPDIR")).join("reproduce-quick");
        let _ = std::fs::remove_dir_all(&base);
        let out = base.join("a");
        let o = run_with(
            &[
                "reproduce",
                "--quick",
                "--envs",
                "cartpole",
                "--out",
                out.to_str().unwrap(),
            ],
            "2",
        );
        ok(&o);
        let runs = (0..3)
            .map(|r| {
                let p = out.join(format!("runs/cartpole/run-{r}.json"));
                std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
            })
            .collect();
        Plain {
            results: read(&out.join("results.json")),
            out,
            runs,
        }
    })
}

#[test]
fn quick_reproduce_writes_every_table_and_figure_and_resumes() {
    let out = plain().out.clone();
    let base = out.parent().unwrap().to_path_buf();
    let out_s = out.to_str().unwrap();
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    for heading in [
        "## Table 3: mean return per method",
        "## Table 4: EFS with and without operator optimisation",
        "## Table 5: the simplification series",
        "## Tables 6 and 7: depth and weighted number of leaf nodes",
        "## Table 8: training time (seconds)",
        "## Held-out episodes",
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
        "EFS as derive ships it (restarts, DAgger, refinement)",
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
        "EFS as derive ships it (restarts, DAgger, refinement)",
    ] {
        assert_eq!(standing.matches(name).count(), 1, "{name} in {standing}");
    }
    // EFS with restarts, with and without DAgger, and as derive ships it, has a row in
    // Tables 6–8 and the comparison with the teacher names it.
    for name in [
        "EFS with 10 restarts",
        "EFS with 10 restarts and DAgger",
        "EFS as derive ships it (restarts, DAgger, refinement)",
    ] {
        for table in ["6 (depth)", "7 (weighted leaves)", "8"] {
            let row = format!("| {table} | {name} |");
            assert!(report.contains(&row), "no `{row}` in\n{report}");
        }
    }
    assert!(report.contains(
        "EFS against its own teacher, run by run (EFS / EFS with 10 restarts / EFS with 10 \
         restarts and DAgger / EFS as derive ships it (restarts, DAgger, refinement)):"
    ));
    assert!(
        report.lines().any(|l| l
            .starts_with("- EFS as derive ships it (restarts, DAgger, refinement): ")
            && l.contains("pick episodes")
            && l.contains("structure search")
            && l.contains("CMA-ES")),
        "no protocol line for efs_refined in\n{report}"
    );
    // The held-out section: a table for CartPole with the shipped EFS and the teacher, on
    // the quick configuration's 100 held-out episodes.
    let held_out = report
        .split("## Held-out episodes")
        .nth(1)
        .unwrap()
        .split("\n## ")
        .next()
        .unwrap();
    assert!(
        held_out.contains("100 held-out episodes (seeds 3 000 000 to 3 000 099"),
        "{held_out}"
    );
    assert!(held_out.contains("### CartPole"), "{held_out}");
    for name in [
        "EFS as derive ships it (restarts, DAgger, refinement)",
        "Neural network",
    ] {
        let row = held_out
            .lines()
            .find(|l| l.starts_with(&format!("| {name} |")))
            .unwrap_or_else(|| panic!("no held-out row for {name} in {held_out}"));
        assert_eq!(row.matches(" ± ").count(), 2, "{row}");
        assert!(row.ends_with("| 3 |"), "{row}");
        // Size beside return: the shipped EFS's mean terms / DAG nodes, "–" for the network.
        let size = row.split(" | ").nth(3).unwrap();
        if name == "Neural network" {
            assert_eq!(size, "–", "{row}");
        } else {
            let (terms, nodes) = size.split_once(" / ").unwrap_or_else(|| panic!("{row}"));
            assert!(
                terms.parse::<f64>().is_ok() && nodes.parse::<f64>().is_ok(),
                "{row}"
            );
        }
    }
    assert!(held_out.contains("| terms / DAG nodes |"), "{held_out}");
    assert!(
        !held_out.contains("predate"),
        "every run records its size: {held_out}"
    );
    assert!(!held_out.contains("| EFS |"), "{held_out}");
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
    // results.json: 3 runs × 10 method entries, finite rewards.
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
        assert_eq!(ops, &r["methods"]["efs_refined"]["operators"]);
        // Held-out returns for the shipped EFS and the teacher alone.
        for (key, m) in r["methods"].as_object().unwrap() {
            let measured = key == "efs_refined" || key == "network";
            assert_eq!(m["held_out"].is_f64(), measured, "{key}: {m}");
            assert_eq!(
                m["refined"].is_boolean(),
                key == "efs_refined",
                "{key}: {m}"
            );
        }
        // The number of runs is not part of a run's settings.
        assert!(r["settings"].get("runs").is_none(), "{}", r["settings"]);
    }
    let first = rewards(&results);
    assert_eq!(first.len(), 3 * 10, "{first:?}");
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

    // A run saved before `efs_restarts`, `efs_dagger`, `efs_refined` and the held-out
    // episodes existed (with the number of runs in its settings, as files were then) is
    // topped up with the same results as a fresh run's (see also
    // `a_run_saved_without_efs_dagger_is_topped_up`).
    let saved = out.join("runs/cartpole/run-1.json");
    let mut r1 = read(&saved);
    let original = r1["methods"].clone();
    for key in ["efs_restarts", "efs_dagger", "efs_refined"] {
        r1["methods"].as_object_mut().unwrap().remove(key);
    }
    r1["methods"]["network"]
        .as_object_mut()
        .unwrap()
        .remove("held_out");
    r1["settings"]["runs"] = serde_json::json!(3);
    std::fs::write(&saved, serde_json::to_string_pretty(&r1).unwrap()).unwrap();
    let o = run_with(
        &["reproduce", "--quick", "--envs", "cartpole", "--out", out_s],
        "1",
    );
    ok(&o);
    let topped = read(&saved);
    for key in ["efs_restarts", "efs_dagger", "efs_refined"] {
        assert_same_result(&topped["methods"][key], &original[key], key);
    }
    assert_eq!(topped["methods"]["network"], original["network"]);
    assert!(topped["settings"].get("runs").is_none());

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
    assert!(report_of(&out).contains("- 2 independent runs per environment."));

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
/// thread count): the fresh run read it off `efs_refined`'s derive, the top-up derives it
/// alone. A run saved without `efs_refined` alone gets only `efs_refined`, `efs_dagger`
/// left as saved.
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
    assert_eq!(topped["methods"]["efs_refined"], original["efs_refined"]);

    // Without efs_refined alone: efs_refined's derive serves only efs_refined.
    let mut r0 = topped;
    let dagger = r0["methods"]["efs_dagger"].clone();
    r0["methods"].as_object_mut().unwrap().remove("efs_refined");
    std::fs::write(&saved, serde_json::to_string_pretty(&r0).unwrap()).unwrap();
    ok(&run_with(&args, "2"));
    let topped = read(&saved);
    let refined = &topped["methods"]["efs_refined"];
    assert_same_result(refined, &original["efs_refined"], "efs_refined");
    assert_eq!(topped["methods"]["efs_dagger"], dagger);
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
    // --runs is N or a non-empty half-open range A..B; clap names the flag and the value.
    for (runs, says) in [
        (
            "5..2",
            "the range 5..2 is empty: A..B runs the indices A to B - 1, so A must be below B",
        ),
        ("3..3", "the range 3..3 is empty"),
        (
            "x",
            "expected a number of runs N or a range of run indices A..B (such as 0..15), got `x`",
        ),
        (
            "1..x",
            "expected a range of run indices A..B with whole numbers A and B",
        ),
    ] {
        let err = fails(&run_with(&["reproduce", "--quick", "--runs", runs], "1"));
        assert!(
            err.contains(&format!("invalid value '{runs}' for '--runs")),
            "{err}"
        );
        assert!(err.contains(says), "{err}");
    }
    // A shard's last run must stay below the behaviour seeds like a whole invocation's.
    let err = fails(&run_with(
        &["reproduce", "--runs", "999..1001", "--episodes", "10"],
        "1",
    ));
    assert!(err.contains("would reach the behaviour seeds"), "{err}");
    // --render takes the total, not a shard.
    let err = fails(&run_with(
        &["reproduce", "--quick", "--render", "--runs", "0..3"],
        "1",
    ));
    assert!(
        err.contains("give it the total number of runs, --runs N"),
        "{err}"
    );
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

/// Whether `tool` is an executable file on `PATH`.
fn on_path(tool: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| {
        std::env::split_paths(&paths).any(|d| {
            let p = d.join(tool);
            p.is_file()
                && std::fs::metadata(&p).is_ok_and(|m| {
                    use std::os::unix::fs::PermissionsExt as _;
                    m.permissions().mode() & 0o111 != 0
                })
        })
    })
}

/// The README's recipe on one machine: two shards run by GNU parallel, then `--render`,
/// give the same run files (timings aside, byte for byte) and results as one plain
/// invocation, and a render with a run missing refuses without touching the report.
/// `.ci/run` installs parallel and sets `EFS_FIRMWARE=require`, which makes its absence a
/// failure; elsewhere the test is skipped with a note.
#[test]
fn parallel_shards_then_render_equal_one_invocation() {
    if !on_path("parallel") {
        assert!(
            std::env::var_os("EFS_FIRMWARE").is_none_or(|v| v != "require"),
            "EFS_FIRMWARE=require and GNU parallel not found: install it (apt-get install \
             parallel)"
        );
        eprintln!(
            "\n*** parallel_shards_then_render_equal_one_invocation: skipped: GNU parallel not \
             found (apt-get install parallel)\n"
        );
        return;
    }
    let plain = plain();
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("reproduce-shards");
    let _ = std::fs::remove_dir_all(&out);
    let out_s = out.to_str().unwrap();
    // One rayon thread per shard: the two shards share the machine's cores.
    let o = Command::new("parallel")
        .args(["--will-cite", "--halt", "now,fail=1", "-q"])
        .arg(env!("CARGO_BIN_EXE_efs-codegen"))
        .args(["reproduce", "--quick", "--envs", "cartpole", "--out", out_s])
        .args(["--runs", "{}", ":::", "0..2", "2..3"])
        .current_dir(root())
        .env("RAYON_NUM_THREADS", "1")
        .stdin(Stdio::null())
        .output()
        .expect("running GNU parallel");
    let printed = ok(&o);
    // Each shard says what it saved and how to render; neither wrote a report.
    assert!(printed.contains("saved runs 0..2 of cartpole"), "{printed}");
    assert!(printed.contains("saved runs 2..3 of cartpole"), "{printed}");
    assert!(
        printed.contains(&format!(
            "efs-codegen reproduce --render --runs N --envs cartpole --quick --out {out_s}"
        )),
        "{printed}"
    );
    for f in ["REPORT.md", "results.json", "figures"] {
        assert!(!out.join(f).exists(), "a shard wrote {f}");
    }
    // The run files are the plain invocation's, byte for byte but for the wall times.
    for (r, expected) in plain.runs.iter().enumerate() {
        let p = out.join(format!("runs/cartpole/run-{r}.json"));
        let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert_eq!(masked_timings(&text), masked_timings(expected), "run {r}");
    }
    // A shard over saved runs reuses them.
    let again = ok(&run_with(
        &[
            "reproduce",
            "--quick",
            "--envs",
            "cartpole",
            "--out",
            out_s,
            "--runs",
            "1..3",
        ],
        "1",
    ));
    assert!(
        again.contains("(0 computed, 0 completed, 2 already saved)"),
        "{again}"
    );
    // Rendering computes nothing and gives the plain invocation's results.
    let render = |runs: &str, extra: &[&str]| {
        let mut args = vec![
            "reproduce",
            "--render",
            "--quick",
            "--envs",
            "cartpole",
            "--out",
            out_s,
            "--runs",
            runs,
        ];
        args.extend_from_slice(extra);
        run_with(&args, "1")
    };
    let rendered = ok(&render("3", &[]));
    assert!(
        rendered.contains("rendered 1 environment(s) × 3 saved runs"),
        "{rendered}"
    );
    let results = read(&out.join("results.json"));
    assert_eq!(
        without_timings(results),
        without_timings(plain.results.clone())
    );
    let report = report_of(&out);
    for f in [
        "figures/fig7-rewards-cartpole.svg",
        "figures/fig10-simplification-cartpole.svg",
        "figures/fig6-imitation-cartpole.svg",
    ] {
        assert!(out.join(f).exists() && report.contains(f), "{f}");
    }
    assert!(report.contains("- 3 independent runs per environment."));
    // A run missing, or made with other settings: refused, naming them, nothing written.
    let before: Vec<Vec<u8>> = ["REPORT.md", "results.json"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    let err = fails(&render("4", &[]));
    assert!(
        err.contains(
            "error: cannot render: 1 run missing: cartpole run 3 (run them with --runs A..B)"
        ),
        "{err}"
    );
    let err = fails(&render("3", &["--seed", "2"]));
    assert!(
        err.contains(
            "cannot render: 3 runs made with other settings or another teacher: cartpole runs 0..3"
        ),
        "{err}"
    );
    std::fs::remove_file(out.join("runs/cartpole/run-1.json")).unwrap();
    let err = fails(&render("3", &[]));
    assert!(err.contains("1 run missing: cartpole run 1 ("), "{err}");
    for (f, bytes) in ["REPORT.md", "results.json"].iter().zip(before) {
        assert_eq!(std::fs::read(out.join(f)).unwrap(), bytes, "{f} changed");
    }
}

/// Run 0's EFS is what the report says it is: `derive` with the paper's protocol flags
/// (and `--quick`'s sizes) ships the same policy, so its return and imitation error match.
#[test]
fn run_zero_efs_is_derive_with_the_papers_protocol() {
    let p = plain();
    let efs = p.results[0]["methods"]["efs"].clone();
    assert_eq!(p.results[0]["run"], 0);
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("reproduce-run0-derive");
    let _ = std::fs::remove_dir_all(&out);
    let o = run_with(
        &[
            "derive",
            "--env",
            "cartpole",
            "--restarts",
            "1",
            "--dagger",
            "0",
            "--refine",
            "none",
            "--level-choice",
            "evaluation",
            "--simplification",
            "pvalue",
            "--generations",
            "10",
            "--ga-population",
            "4",
            "--ga-generations",
            "1",
            "--eval-episodes",
            "10",
            "--data-episodes",
            "10",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ],
        "2",
    );
    let v: serde_json::Value = serde_json::from_str(&ok(&o)).unwrap();
    assert_eq!(v["reward"], efs["reward"], "{v}\n{efs}");
    assert_eq!(v["imitation_mse"], efs["imitation_mse"]);
    assert_eq!(v["operators"], efs["operators"]);
}
