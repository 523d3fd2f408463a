//! The command line, run as a user runs it.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{root, stderr, stdout};

/// The thread count is left to rayon here, as a user leaves it.
fn run(args: &[&str]) -> Output {
    common::command(args).output().unwrap()
}

/// `eval --exact` of `examples/policies/all_ops.json` on `all_ops_obs.csv`, as computed by the
/// independent Python implementation `tests/reference/all_ops_reference.py`.
const ALL_OPS_EXPECTED: &str = "\
action,act_a,act_b,act_c\n\
0,0x4012ecc91ace4a7d,0x3fe5b38b4160db50,0xbff9cba234767bb5\n\
0,0x3ffff3678aa41cc6,0xc012f3c2a210c7bc,0xbffdc662ad21c366\n\
1,0x3fc1280a7f87022a,0x41124f7f423bd17a,0xc005a3b9af73bf6b\n\
0,0x3fc127fdea4d49a0,0xc1124f80bdc4393f,0xc005a3b9af73bf6b\n\
0,0x3ff147fba0847690,0x3fc8c53220b2731b,0xc005a3b9af73bf6b\n\
0,0x3ff147fba0847690,0x3fc8c531d615f9f0,0xc005a3b9af73bf6b\n\
1,0x3fc1280a7f87023a,0x41124f7f423bd179,0xc005a3b9af73bf6b\n\
0,0x3ffe000000000000,0xbfe0000000000000,0x0000000000000000\n\
0,0x3ffe000000000000,0xbfe0000000000000,0x0000000000000000\n\
0,0x40137fffe6bbc317,0xc0204d3df65b9239,0xbfe99993499e599c\n\
2,0xbff1ffffff98fd50,0xc0214d3e195c6a15,0x3ed50372505481ac\n\
0,0x7ff8000000000000,0x7ff8000000000000,0xfe47e43c8800759c\n\
0,0x7ff8000000000000,0x7ff8000000000000,0xfff0000000000000\n\
0,0x7ff8000000000000,0x7ff8000000000000,0x7ff8000000000000\n\
0,0x7ff8000000000000,0x7ff8000000000000,0x7ff8000000000000\n\
0,0x7ff8000000000000,0x7ff8000000000000,0x7ff0000000000000\n\
0,0x7ff8000000000000,0x7ff8000000000000,0x7ff8000000000000\n\
0,0x7ff8000000000000,0x7ff8000000000000,0x7ff8000000000000\n\
0,0x7ff8000000000000,0x7ff8000000000000,0x3ffe9c0bc5f8d885\n\
1,0xc0063c8ddd30e3ed,0x4008280dbd02d69a,0xc03bc314fee0869d\n\
1,0x40043c8ddd30e3ed,0x400a9f9ccacd9757,0xc029acef88b9f581\n\
1,0x4004dddd5ecea74a,0x40646d8259286668,0xc05ee06e368d9f03\n\
0,0x3ffe000000000000,0xbfe0000000000000,0x12e999999999999a\n\
0,0xbf95419aa417cec0,0xc098f1b18babb2da,0xc18869cddd99be78\n\
";

#[test]
fn eval_exact_matches_the_independent_implementation() {
    let o = run(&[
        "eval",
        "--policy",
        "examples/policies/all_ops.json",
        "--obs",
        "examples/policies/all_ops_obs.csv",
        "--exact",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout(&o), ALL_OPS_EXPECTED);
}

#[test]
fn the_reference_script_still_agrees() {
    // Re-derives the expected values, so the constant above cannot drift from the script.
    let script = Command::new("python3")
        .args([
            "tests/reference/all_ops_reference.py",
            "examples/policies/all_ops.json",
            "examples/policies/all_ops_obs.csv",
        ])
        .current_dir(root())
        .output()
        .expect("python3 is required for this test");
    assert!(script.status.success(), "{}", stderr(&script));
    assert_eq!(stdout(&script), ALL_OPS_EXPECTED);
}

#[test]
fn eval_decimal_output() {
    let o = run(&[
        "eval",
        "-p",
        "examples/policies/cartpole_linear.json",
        "--obs",
        "tests/in/cartpole_obs.csv",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // 0.1*x + 0.5*x_dot + 3*theta + theta_dot, summed left to right after the intercept.
    assert_eq!(
        stdout(&o),
        "action,push_left,push_right\n1,0.0,0.5\n0,0.0,-0.30000000000000004\n0,0.0,0.0\n"
    );
}

#[test]
fn show_prints_formulas_and_metrics() {
    let o = run(&["show", "--policy", "examples/policies/all_ops.json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = stdout(&o);
    for needle in [
        "observations: a, b, c",
        "score[0] act_a = 0.2500",
        "    + 1.500 * (sqrt_abs(a) * b % c)    [size 6, depth 4]",
        "    - 0.7500 * logistic(a - b)    [size 4, depth 3]",
        "    + 1.000 * (-a + b)    [size 4, depth 3]",
        "12 terms, total feature size 49, 25 DAG nodes in use of 25",
    ] {
        assert!(s.contains(needle), "missing {needle:?} in\n{s}");
    }
}

#[test]
fn bad_inputs_fail_cleanly() {
    let dir = std::env::temp_dir().join(format!("efs-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\"format_version\": 1,\n \"env\": }").unwrap();
    let o = run(&["show", "--policy", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        stderr(&o),
        format!(
            "error: {}: line 2, column 9: malformed JSON: expected value\n",
            bad.display()
        )
    );
    let csv = dir.join("obs.csv");
    std::fs::write(&csv, "x,x_dot,theta,theta_dot\n1,2,3\n").unwrap();
    let o = run(&[
        "eval",
        "-p",
        "examples/policies/cartpole_linear.json",
        "--obs",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert_eq!(
        stderr(&o),
        format!(
            "error: {}:2: 3 cells, but the first line has 4\n",
            csv.display()
        )
    );
    assert!(stdout(&o).is_empty(), "nothing printed before the error");
    let o = run(&["show", "--policy", "no/such/file.json"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).starts_with("error: no/such/file.json: cannot read:"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

fn reference(rel: &str) -> String {
    root()
        .join("tests/reference/golden")
        .join(rel)
        .to_string_lossy()
        .into_owned()
}

#[test]
fn env_check_replays_references_and_fails_on_deviation() {
    let check =
        |env: &str, reference: &str| run(&["env", "check", "--env", env, "--reference", reference]);
    for (env, file) in [
        ("mountaincar", "classic_control/mountaincar.csv"),
        (
            "industrial-benchmark",
            "industrial_benchmark/ib_p080_push_fatigue.csv",
        ),
    ] {
        let o = check(env, &reference(file));
        assert!(o.status.success(), "{env}: {}", stderr(&o));
        assert!(
            stdout(&o).ends_with("OK: every value matches bit for bit\n"),
            "{}",
            stdout(&o)
        );
    }
    // Tamper with one value: the check must fail and name the column.
    let text = std::fs::read_to_string(reference("classic_control/mountaincar.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let header: Vec<&str> = lines[0].split(',').collect();
    let col = header.iter().position(|h| *h == "after_velocity").unwrap();
    let mut cells: Vec<String> = lines[5].split(',').map(str::to_owned).collect();
    let v: f64 = cells[col].parse().unwrap();
    cells[col] = format!("{:?}", v + 1e-9);
    lines[5] = cells.join(",");
    let dir = std::env::temp_dir().join(format!("efs-envcheck-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("mc.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let o = check("mountaincar", bad.to_str().unwrap());
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("the replay deviates from the reference"),
        "{}",
        stderr(&o)
    );
    assert!(stdout(&o).contains("after_velocity"), "{}", stdout(&o));
    let o = check("acrobot", bad.to_str().unwrap());
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("this is a mountaincar trajectory, not acrobot"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn env_rollout_policy_files() {
    let o = run(&[
        "env",
        "rollout",
        "--env",
        "cartpole",
        "--policy",
        "examples/policies/cartpole_linear.json",
        "--episodes",
        "20",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    // cp_linear holds the pole for the protocol's full 1001 steps.
    assert_eq!(v["mean"].as_f64().unwrap(), 1001.0);
    assert_eq!(v["max_steps"].as_u64().unwrap(), 1001);
    let o = run(&[
        "env",
        "rollout",
        "--env",
        "acrobot",
        "--policy",
        "examples/policies/cartpole_linear.json",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("cartpole_linear.json: a policy for `cartpole`, not `acrobot`"),
        "{}",
        stderr(&o)
    );
    let o = run(&[
        "env",
        "rollout",
        "--env",
        "pendulum",
        "--policy",
        "examples/policies/cartpole_linear.json",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains(
            "cartpole_linear.json: a discrete policy (the argmax of its scores), `pendulum` has \
             continuous actions (torque)"
        ),
        "{}",
        stderr(&o)
    );
}

#[test]
fn derive_writes_a_deterministic_policy_and_report() {
    let dir = std::env::temp_dir().join(format!("efs-derive-{}", std::process::id()));
    let args = |out: &Path| -> Vec<String> {
        [
            "derive",
            "--env",
            "mountaincar",
            "--teacher",
            "heuristic",
            "--generations",
            "6",
            // The older spelling of --eval-episodes, kept as an alias: the provenance
            // below records 10 evaluation episodes.
            "--episodes",
            "10",
            "--data-episodes",
            "10",
            "--seed",
            "3",
            // The refinement is part of what must not depend on the thread count.
            "--refine-evaluations",
            "200",
            "--refine-episodes",
            "30",
            // So is the structure search.
            "--structure-search",
            "6",
            "--structure-episodes",
            "10",
            "--json",
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([out.display().to_string()])
        .collect()
    };
    let run_with = |threads: &str, out: &Path| {
        let o = common::run_with(&args(out), threads);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str::<serde_json::Value>(&stdout(&o)).unwrap()
    };
    let (a, b) = (dir.join("one"), dir.join("two"));
    let summary = run_with("1", &a);
    let summary2 = run_with("2", &b);
    assert!(
        summary["refined"].is_boolean(),
        "the refinement ran: {summary}"
    );
    assert_eq!(summary["held_out"], summary2["held_out"]);
    let pa = std::fs::read_to_string(a.join("policy.json")).unwrap();
    assert_eq!(
        pa,
        std::fs::read_to_string(b.join("policy.json")).unwrap(),
        "thread count changed the policy"
    );
    let policy = efs_core::policy::load_policy(&a.join("policy.json")).unwrap();
    assert_eq!(policy.policy().provenance.seed, Some(3));
    assert_eq!(policy.policy().provenance.episodes, Some(10));
    let reward = summary["reward"].as_f64().unwrap();
    assert_eq!(policy.policy().provenance.reward, Some(reward));
    // The recorded reward is what the policy really earns on seeds 0..9.
    let o = run(&[
        "env",
        "rollout",
        "--env",
        "mountaincar",
        "--episodes",
        "10",
        "--json",
        "--policy",
        a.join("policy.json").to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
    assert_eq!(v["mean"].as_f64().unwrap(), reward);
    let report = std::fs::read_to_string(a.join("REPORT.md")).unwrap();
    for needle in [
        "# EFS policy for `mountaincar`",
        "## Simplification",
        "| 0 |",
        "**shipped**",
        "## Operator search",
        "## DAgger rounds",
        "Every round has 10 independent evolutions",
        "The teacher scores ",
        "## Binary32 controller",
        "## Time per stage",
    ] {
        assert!(report.contains(needle), "REPORT.md lacks {needle:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A fresh directory for one `emit` test.
fn scratch(name: &str) -> PathBuf {
    common::temp("efs-cli-emit", name)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn emit_all_writes_the_four_files_of_the_library() {
    let dir = scratch("all");
    let stem = dir.join("policy");
    let o = run(&[
        "emit",
        "--lang",
        "all",
        "--policy",
        "examples/policies/cartpole_linear.json",
        "-o",
        stem.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let policy =
        efs_core::policy::load_policy(&root().join("examples/policies/cartpole_linear.json"))
            .unwrap();
    for lang in efs_codegen::Lang::ALL {
        for f in efs_codegen::generate_with_stem(&policy, lang, "cartpole", "policy").unwrap() {
            assert_eq!(read(&dir.join(f.file_name("policy"))), f.contents, "{lang}");
        }
    }
    let c = read(&dir.join("policy.c"));
    assert!(c.contains("#include \"policy.h\""));
    assert!(c.contains("int cartpole_act(const double obs[CARTPOLE_N_OBS])"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The environments with a shipped policy: `generated/<env>/policy.json`, whatever is there.
fn shipped_envs() -> Vec<String> {
    let mut envs: Vec<String> = std::fs::read_dir(root().join("generated"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("policy.json").is_file())
        .map(|p| p.file_name().unwrap().to_str().unwrap().to_owned())
        .collect();
    envs.sort();
    envs
}

/// `emit --check` with the arguments ARCHITECTURE.md and README give for regenerating a
/// shipped controller: `--lang all [--precision f32] --policy DIR/policy.json -o DIR/STEM`.
fn emit_check(dir: &Path, stem: &str, f32: bool) -> Output {
    let policy = dir.join("policy.json");
    let out = dir.join(stem);
    let mut args = vec!["emit", "--lang", "all"];
    if f32 {
        args.extend(["--precision", "f32"]);
    }
    args.extend(["--policy", policy.to_str().unwrap()]);
    args.extend(["-o", out.to_str().unwrap(), "--check"]);
    run(&args)
}

#[test]
fn emit_check_passes_on_the_shipped_controllers_and_names_edited_files() {
    let envs = shipped_envs();
    assert!(!envs.is_empty(), "no generated/<env>/policy.json");
    for env in &envs {
        let dir = Path::new("generated").join(env);
        for (stem, f32) in [("policy", false), ("policy_f32", true)] {
            let o = emit_check(&dir, stem, f32);
            assert!(
                o.status.success(),
                "generated/{env}/{stem}.* are not what emit writes now (regenerate them with \
                 the commands in ARCHITECTURE.md):\n{}",
                stderr(&o)
            );
            assert_eq!(stderr(&o), "up to date: 4 files\n");
            assert!(stdout(&o).is_empty());
        }
    }
    // A copy of one environment's controllers, edited by hand.
    let copy = scratch("check");
    let shipped = root().join("generated").join(&envs[0]);
    for file in [
        "policy.json",
        "policy.rs",
        "policy.h",
        "policy.c",
        "policy.py",
    ] {
        std::fs::copy(shipped.join(file), copy.join(file)).unwrap();
    }
    assert!(emit_check(&copy, "policy", false).status.success());
    let c = copy.join("policy.c");
    let edited = format!("{}/* a hand edit */\n", read(&c));
    std::fs::write(&c, &edited).unwrap();
    let o = emit_check(&copy, "policy", false);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(
        stderr(&o),
        format!(
            "error: {}: differs from what emit would write now (run the command without \
             --check to rewrite it)\n",
            c.display()
        )
    );
    assert_eq!(read(&c), edited, "--check rewrote the file");
    let py = copy.join("policy.py");
    std::fs::remove_file(&py).unwrap();
    let e = stderr(&emit_check(&copy, "policy", false));
    assert!(
        e.contains(&format!(
            "2 of 4 files are not what emit would write now: {} differs, {} is missing",
            c.display(),
            py.display()
        )),
        "{e}"
    );
    assert!(!py.exists(), "--check wrote a file");
    // The f32 controllers were never copied: all four are missing.
    let e = stderr(&emit_check(&copy, "policy_f32", true));
    assert!(
        e.contains("4 of 4 files are not what emit would write now"),
        "{e}"
    );
    assert!(!copy.join("policy_f32.c").exists());
    std::fs::remove_dir_all(&copy).unwrap();
}

#[test]
fn emit_c_to_a_file_and_a_directory() {
    let dir = scratch("c");
    let o = run(&[
        "emit",
        "--lang",
        "c",
        "-p",
        "examples/policies/all_ops.json",
        "--name",
        "Ctl",
        "-o",
        dir.join("ctl.c").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(read(&dir.join("ctl.c")).contains("#include \"ctl.h\""));
    assert!(read(&dir.join("ctl.h")).contains("#define CTL_N_OBS 3"));
    assert!(read(&dir.join("ctl.h")).contains("int Ctl_act(const double obs[CTL_N_OBS]);"));
    let sub = dir.join("out/");
    let o = run(&[
        "emit",
        "--lang",
        "python",
        "-p",
        "examples/policies/all_ops.json",
        "-o",
        sub.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    // The default name is the environment id (here `none`).
    assert!(read(&dir.join("out/none.py")).contains("N_ACTIONS = 3"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn emit_to_stdout() {
    let o = run(&[
        "emit",
        "--lang",
        "rust",
        "-p",
        "examples/policies/cartpole_linear.json",
        "-o",
        "-",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).starts_with("// generated by efs-codegen \u{2014} do not edit\n"));
    assert!(stdout(&o).contains("pub fn act(obs: &[f64; N_OBS]) -> usize {"));
    let o = run(&[
        "emit",
        "--lang",
        "c",
        "-p",
        "examples/policies/cartpole_linear.json",
        "-o",
        "-",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("use --lang rust or python"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn emit_refuses_bad_names_and_policies() {
    let o = run(&[
        "emit",
        "--lang",
        "c",
        "-p",
        "examples/policies/cartpole_linear.json",
        "--name",
        "x; system(\"rm\")",
        "-o",
        "-",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).starts_with(
            "error: --name: controller name \"x; system(\\\"rm\\\")\" is not a plain identifier"
        ),
        "{}",
        stderr(&o)
    );
    let o = run(&["emit", "--lang", "rust", "-p", "no/such.json"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).starts_with("error: no/such.json: cannot read:"));
}

#[test]
fn binary32_eval_show_and_emit() {
    let all_ops = ["--policy", "examples/policies/all_ops.json"];
    let obs = ["--obs", "examples/policies/all_ops_obs.csv"];
    let o = run(&[
        &["eval"][..],
        &all_ops,
        &obs,
        &["--exact", "--precision", "f32"],
    ]
    .concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("action,act_a,act_b,act_c"));
    let mut nans = 0;
    let mut rows = 0;
    for line in lines {
        rows += 1;
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), 4, "{line}");
        for hex in &cells[1..] {
            assert_eq!(hex.len(), 10, "8 hex digits: {line}");
            let bits = u32::from_str_radix(&hex[2..], 16).expect("hex");
            if f32::from_bits(bits).is_nan() {
                assert_eq!(*hex, "0x7fc00000", "NaN is canonical");
                nans += 1;
            }
        }
    }
    assert_eq!(rows, ALL_OPS_EXPECTED.lines().count() - 1);
    assert!(nans > 0, "the rows include NaN scores");
    // The emitted f32 Python prints exactly the same, run as a program.
    let dir = scratch("f32-python");
    let py = dir.join("all_ops.py");
    let e = run(&[
        &["emit", "--lang", "python", "--precision", "f32", "-o"][..],
        &[py.to_str().unwrap()],
        &all_ops,
    ]
    .concat());
    assert!(e.status.success(), "{}", stderr(&e));
    let csv = std::fs::read_to_string(root().join("examples/policies/all_ops_obs.csv")).unwrap();
    let mut child = Command::new("python3")
        .arg(&py)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("python3");
    use std::io::Write as _;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(csv.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(String::from_utf8(out.stdout).unwrap(), text);
    // The f64 and f32 answers differ (the f32 one is not the f64 one rounded).
    let f64_text = stdout(&run(&[&["eval"][..], &all_ops, &obs, &["--exact"]].concat()));
    assert_ne!(f64_text, text);
    // show: the coefficients a binary32 controller uses, and what rounding changed.
    let s = stdout(&run(
        &[&["show"][..], &all_ops, &["--precision", "f32"]].concat()
    ));
    assert!(
        s.contains("precision:    f32 (binary32 throughout): "),
        "{s}"
    );
    assert!(s.contains("constants and coefficients rounded, largest relative change"));
    // emit: the float API.
    let c = dir.join("ctl.c");
    let e = run(&[
        &[
            "emit",
            "--lang",
            "c",
            "--precision",
            "f32",
            "--name",
            "ctl",
            "-o",
        ][..],
        &[c.to_str().unwrap()],
        &all_ops,
    ]
    .concat());
    assert!(e.status.success(), "{}", stderr(&e));
    let h = read(&dir.join("ctl.h"));
    assert!(
        h.contains("void ctl_scores(const float obs[CTL_N_OBS], float scores[CTL_N_ACTIONS]);")
    );
    assert!(h.contains("int ctl_act(const float obs[CTL_N_OBS]);"));
    assert!(h.contains("binary32"));
    let bad = run(&[&["eval"][..], &all_ops, &obs, &["--precision", "f16"]].concat());
    assert_eq!(
        bad.status.code(),
        Some(2),
        "clap refuses an unknown precision"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Each head of `show`'s output read back as one line of the infix syntax: the intercept,
/// then every term `± magnitude * factor` without its `[size, depth]` note.
fn shown_formulas(text: &str) -> Vec<String> {
    let mut heads: Vec<String> = Vec::new();
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("score[") {
            let (_, intercept) = rest.split_once(" = ").unwrap();
            heads.push(intercept.to_owned());
        } else if let Some(term) = line.strip_prefix("    ").filter(|t| t.contains("[size ")) {
            let (term, _) = term.rsplit_once("    [size ").unwrap();
            let head = heads.last_mut().unwrap();
            head.push(' ');
            head.push_str(term);
        }
    }
    heads
}

/// A MountainCar policy with constants inside its features and numbers of every size.
fn constants_policy(dir: &Path) -> PathBuf {
    let mut b = efs_core::policy::PolicyBuilder::new(
        "mountaincar",
        &["position", "velocity"],
        &["accel_left", "no_accel", "accel_right"],
    );
    b.head(0.123456, &[(-4123456.7, "velocity * 0.0123456")])
        .unwrap();
    b.head(-0.5, &[(0.0003, "position - -0.52345")]).unwrap();
    b.head(
        1.0e-9,
        &[(987.654, "velocity"), (2.5e-7, "max(position, 0.3141592)")],
    )
    .unwrap();
    let p = b.build().unwrap();
    let path = dir.join("constants.json");
    p.save(&path).unwrap();
    path
}

#[test]
fn show_prints_the_rounded_formula_and_it_is_the_rounded_controller() {
    use efs_core::printed::{Digits, print};
    let dir = std::env::temp_dir().join(format!("efs-cli-show-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = constants_policy(&dir);
    let policy = efs_core::dataset::load_policy(&path).unwrap();
    let p = path.to_str().unwrap();
    // The default is 4 digits, constants inside the features included.
    let s = stdout(&run(&["show", "--policy", p]));
    for needle in [
        "score[0] accel_left = 0.1235",
        "    - 4.123e6 * (velocity * 0.01235)    [size 3, depth 2]",
        "score[1] no_accel = -0.5000",
        "    + 0.0003000 * (position - -0.5234)    [size 3, depth 2]",
        "score[2] accel_right = 1.000e-9",
        "    + 987.7 * velocity    [size 1, depth 1]",
        "    + 2.500e-7 * max(position, 0.3142)    [size 3, depth 2]",
        "numbers:      intercepts, coefficients and constants to 4 significant digits",
    ] {
        assert!(s.contains(needle), "missing {needle:?} in\n{s}");
    }
    for d in [1, 3, 4, 9, 17] {
        let o = run(&["show", "--policy", p, "--digits", &d.to_string()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = stdout(&o);
        let rounded = print(&policy, Digits::new(d).unwrap());
        let shown = shown_formulas(&text);
        assert_eq!(shown.len(), 3);
        for (a, line) in shown.iter().enumerate() {
            // show prints exactly the library's text of the rounded policy ...
            assert_eq!(*line, rounded.heads[a].formula(), "{d} digits");
            // ... and typed back in, that text computes the rounded controller's score.
            let mut dag = efs_core::dag::Dag::new();
            let root = efs_core::infix::parse_into(&mut dag, line, &policy.policy().observations)
                .unwrap_or_else(|e| panic!("`{line}`: {e}"));
            let mut values = Vec::new();
            for row in [[-0.5, 0.0], [-1.1, 0.03], [0.4, -0.065], [0.3141592, 1e-7]] {
                efs_core::eval::eval_row(&dag, &row, &mut values);
                assert_eq!(
                    values[root.index()].to_bits(),
                    rounded.policy.scores(&row)[a].to_bits(),
                    "{d} digits, `{line}` at {row:?}"
                );
            }
        }
        // 17 digits are the file's numbers.
        if d == 17 {
            assert!(text.contains("max(position, 0.3141592)"), "{text}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn show_names_the_rows_of_the_cancellation_ratio() {
    // --data: the ratios over the file's rows; a constant score has none.
    let o = run(&[
        "show",
        "--policy",
        "examples/policies/cartpole_linear.json",
        "--data",
        "tests/in/cartpole_obs.csv",
    ]);
    let s = stdout(&o);
    assert!(o.status.success(), "{}", stderr(&o));
    let policy =
        efs_core::dataset::load_policy(&root().join("examples/policies/cartpole_linear.json"))
            .unwrap();
    let rows = efs_core::data::read_observations(
        &root().join("tests/in/cartpole_obs.csv"),
        &policy.policy().observations,
    )
    .unwrap();
    let columns: Vec<Vec<f64>> = (0..4)
        .map(|k| rows.iter().map(|r| r[k]).collect())
        .collect();
    let cols: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
    let ratios = efs_core::efs::cancel::ratios(&policy, &cols).unwrap();
    assert_eq!(ratios[0], None);
    let want = efs_core::printed::decimal(
        ratios[1].unwrap(),
        efs_core::printed::Digits::new(3).unwrap(),
    );
    for needle in [
        "cancellation: Σ|c|·sd(feature) / sd(score) per head, over the 3 rows of \
         tests/in/cartpole_obs.csv\n",
        "    score[0] push_left: —\n",
        &format!("    score[1] push_right: {want}\n"),
    ] {
        assert!(s.contains(needle), "missing {needle:?} in\n{s}");
    }
    assert!(!s.contains("printed:"), "no episodes ran: {s}");

    // No --data, a built-in environment: the states the policy visits on the evaluation
    // episodes, and how often the printed formula takes its action there.
    let o = run(&["show", "--policy", "generated/mountaincar/policy.json"]);
    let s = stdout(&o);
    assert!(o.status.success(), "{}", stderr(&o));
    let p =
        efs_core::dataset::load_policy(&root().join("generated/mountaincar/policy.json")).unwrap();
    let opts = efs_core::efs::derive::protocol_env_options("mountaincar");
    let ev = efs_core::efs::evaluator::Evaluator::new(
        "mountaincar",
        &opts,
        efs_core::efs::evaluator::SeedPlan::protocol(100),
    )
    .unwrap();
    let episodes = efs_core::efs::evaluator::Episodes::new(0, 100);
    let steps = ev
        .rollout(&|o: &[f64]| p.act(o), episodes)
        .unwrap()
        .total_steps();
    assert!(
        s.contains(&format!(
            "per head, over the {steps} states the policy visits in mountaincar on the \
             evaluation episodes (seeds 0..=99)\n"
        )),
        "{s}"
    );
    let rounded = efs_core::printed::print(&p, efs_core::printed::Digits::DEFAULT);
    let act = |o: &[f64]| rounded.policy.act(o);
    let a = efs_core::efs::derive::agreements(&ev, &p, &[&act], episodes).unwrap()[0];
    assert_eq!(a.steps, steps);
    assert!(
        s.contains(&format!(
            "printed:      the formula above takes the policy's action at {} of {steps} steps",
            steps - a.differing
        )),
        "{s}"
    );
    // The shipped MountainCar policy's coefficients do not cancel (issue 23, item 4: at
    // most 10 on every head; the one shipped before it reached 4·10⁶).
    let line = s
        .lines()
        .find(|l| l.contains("score[0] accel_left: "))
        .unwrap();
    let ratio: f64 = line.rsplit(' ').next().unwrap().parse().unwrap();
    assert!((1.0..=10.0).contains(&ratio), "{line}");

    // Neither: no rows, and why.
    let s = stdout(&run(&[
        "show",
        "--policy",
        "examples/policies/all_ops.json",
    ]));
    assert!(
        s.contains(
            "cancellation: no rows: `none` is not a built-in environment (give --data CSV)\n"
        ),
        "{s}"
    );
}

/// Output into a closed pipe (`efs-codegen … | head` once `head` has its lines) is an error
/// naming the output, exit status 1, never a panic: `show`, `env rollout` and `eval`.
#[test]
fn a_closed_standard_output_is_an_error_not_a_panic() {
    let cases: [&[&str]; 3] = [
        &["show", "--policy", "generated/cartpole/policy.json"],
        &[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--policy",
            "generated/cartpole/policy.json",
            "--episodes",
            "2",
        ],
        &[
            "eval",
            "--policy",
            "generated/cartpole/policy.json",
            "--obs",
            "tests/in/cartpole_obs.csv",
        ],
    ];
    for args in cases {
        // The read end is closed before the command starts, so its first write fails.
        let (reader, writer) = std::io::pipe().expect("a pipe");
        drop(reader);
        let out = common::command(args)
            .stdout(writer)
            .stderr(std::process::Stdio::piped())
            .output()
            .expect("the command runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains("writing the output"), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// A closed standard error (`efs-codegen … 2>&1 | head` once `head` is done) loses the
/// diagnostics, never the work: `emit` still writes its files and exits 0, and a failing
/// command still exits 1, neither with a panic (exit 101).
#[test]
fn a_closed_standard_error_loses_only_the_diagnostics() {
    let closed = || {
        let (reader, writer) = std::io::pipe().expect("a pipe");
        drop(reader);
        writer
    };
    let dir = scratch("closed-stderr");
    let stem = dir.join("policy");
    let out = common::command(&[
        "emit",
        "--lang",
        "c",
        "--policy",
        "examples/policies/cartpole_linear.json",
        "-o",
        stem.to_str().unwrap(),
    ])
    .stderr(closed())
    .output()
    .expect("the command runs");
    assert_eq!(out.status.code(), Some(0));
    let policy =
        efs_core::policy::load_policy(&root().join("examples/policies/cartpole_linear.json"))
            .unwrap();
    let files =
        efs_codegen::generate_with_stem(&policy, efs_codegen::Lang::C, "cartpole", "policy")
            .unwrap();
    for f in files {
        assert_eq!(read(&dir.join(f.file_name("policy"))), f.contents);
    }
    std::fs::remove_dir_all(&dir).unwrap();
    let out = common::command(&["show", "--policy", "no/such/policy.json"])
        .stderr(closed())
        .output()
        .expect("the command runs");
    assert_eq!(out.status.code(), Some(1));
}
