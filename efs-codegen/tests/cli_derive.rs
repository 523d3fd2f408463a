//! `derive --data` with `--action-map`, and the built-in teacher outside the project, run
//! as a user runs them.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::{fails, ok, run};

/// A fresh directory for one test.
fn temp(tag: &str) -> PathBuf {
    common::temp("efs-cli-derive", tag)
}

/// `derive --env mountaincar --data log <options> --out out`: learning from the log of
/// [`write_log`].
fn derive_from(log: &Path, options: &[&str], out: &Path) -> Output {
    let mut args = vec![
        "derive",
        "--env",
        "mountaincar",
        "--data",
        log.to_str().unwrap(),
        // A short structure search: these tests are about other stages.
        "--structure-search",
        "4",
    ];
    args.extend(options);
    args.extend(["--out", out.to_str().unwrap()]);
    run(&args)
}

/// The environment action of the rule the data follows: push in the direction of motion.
fn rule(velocity: f64) -> usize {
    if velocity >= 0.0 { 2 } else { 0 }
}

/// A log of the rule over a grid of MountainCar states in 8 episodes, whose labels number
/// the actions differently: environment action `a` is written as label `LABEL[a]`.
const LABEL: [u32; 3] = [1, 2, 0];

fn write_log(path: &Path) {
    let mut csv = String::from("episode,position,velocity,action\n");
    for i in 0..400u32 {
        let position = -1.2 + 1.8 * f64::from(i % 20) / 19.0;
        // Velocities ±(0.0025 .. 0.07), never 0, so the rule is unambiguous.
        let k = f64::from(i / 20);
        let speed = 0.0025 + 0.0675 * (k / 2.0).floor() / 9.0;
        let velocity = if (i / 20) % 2 == 0 { speed } else { -speed };
        let label = LABEL[rule(velocity)];
        csv.push_str(&format!("{},{position},{velocity},{label}\n", i % 8));
    }
    std::fs::write(path, csv).unwrap();
}

#[test]
fn derive_from_permuted_labels_with_an_action_map() {
    let dir = temp("map");
    let log = dir.join("log.csv");
    write_log(&log);
    let out = dir.join("policy");
    // label 0 → action 2, label 1 → action 0, label 2 → action 1 (the inverse of LABEL).
    let map = "2,0,1";
    ok(&derive_from(
        &log,
        &[
            "--action-map",
            map,
            // The map is about imitation: the refinement would optimise the return instead.
            "--refine",
            "none",
            "--no-opsearch",
            "--generations",
            "4",
            "--eval-episodes",
            "5",
            "--seed",
            "2",
        ],
        &out,
    ));
    let text = std::fs::read_to_string(out.join("policy.json")).unwrap();
    assert!(
        text.contains(r#""action_map": "0:2,1:0,2:1""#),
        "the provenance lacks the map:\n{text}"
    );
    let policy = efs_core::dataset::load_policy(&out.join("policy.json")).unwrap();
    assert_eq!(
        policy.policy().provenance.action_map.as_deref(),
        Some("0:2,1:0,2:1")
    );
    // The policy acts in the environment's numbering: it pushes with the motion.
    for position in [-1.1, -0.8, -0.5, -0.2, 0.1, 0.4] {
        for velocity in [-0.05, -0.01, 0.01, 0.05] {
            assert_eq!(
                policy.act(&[position, velocity]),
                rule(velocity),
                "at position {position}, velocity {velocity}"
            );
        }
    }
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(
        report.contains("(action labels mapped label:action 0:2,1:0,2:1)"),
        "{report}"
    );
    assert!(
        report.contains("400 rows from 8 episodes, sha256"),
        "{report}"
    );
    // The generated code's review header names the map.
    let c = ok(&run(&[
        "emit",
        "--lang",
        "python",
        "--policy",
        out.join("policy.json").to_str().unwrap(),
        "-o",
        "-",
    ]));
    assert!(
        c.contains("# action map:       \"0:2,1:0,2:1\" (data label:action)"),
        "{c}"
    );
    // A map that does not fit the environment is refused before any work.
    let e = fails(&derive_from(&log, &["--action-map", "0,1,3"], &out));
    assert!(
        e.contains("--action-map: action map item 3: action 3 is out of range"),
        "{e}"
    );
    // `--action-map` is about data: it needs `--data` (checked before anything is written).
    for teacher in [&["--teacher", "heuristic"][..], &[]] {
        let mut args = vec!["derive", "--env", "mountaincar", "--action-map", map];
        args.extend(teacher);
        args.extend(["--out", out.to_str().unwrap()]);
        let e = fails(&run(&args));
        assert!(
            e.contains("--action-map translates the action labels of --data: it needs --data"),
            "{e}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_policy_with_a_bad_action_map_is_refused() {
    let dir = temp("bad");
    let log = dir.join("log.csv");
    write_log(&log);
    let out = dir.join("policy");
    // Derive without a map: the labels are taken as actions (so this policy acts wrongly,
    // which is what the map is for).
    ok(&derive_from(
        &log,
        &[
            "--refine",
            "none",
            "--no-opsearch",
            "--generations",
            "2",
            "--eval-episodes",
            "2",
        ],
        &out,
    ));
    let path = out.join("policy.json");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(!text.contains("action_map"), "{text}");
    let policy = efs_core::dataset::load_policy(&path).unwrap();
    assert_eq!(policy.act(&[-0.5, 0.05]), LABEL[2] as usize);
    let edited = text.replace(
        r#""provenance": {"#,
        r#""provenance": {
    "action_map": "0:7","#,
    );
    std::fs::write(&path, edited).unwrap();
    let e = efs_core::dataset::load_policy(&path)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("provenance action_map \"0:7\": action map item 1: action 7 is out of range"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn derive_outside_the_project_uses_the_built_in_teacher() {
    let dir = temp("noteacher");
    let policy = |out: &Path| std::fs::read_to_string(out.join("policy.json")).unwrap();
    let args = |out: &Path| {
        [
            "derive",
            "--env",
            "mountaincar",
            "--no-opsearch",
            "--structure-search",
            "4",
            "--generations",
            "2",
            "--eval-episodes",
            "2",
            "--data-episodes",
            "2",
            "--restarts",
            "1",
            "--refine-evaluations",
            "60",
            "--refine-episodes",
            "10",
            "--out",
        ]
        .into_iter()
        .map(String::from)
        .chain([out.display().to_string()])
        .collect::<Vec<_>>()
    };
    // No `generated/teachers/` below the working directory: the teacher built into the
    // binary, with the label of the files on disk, and no warning.
    let outside = dir.join("outside");
    let o = common::command(&args(&outside))
        .env("RAYON_NUM_THREADS", "1")
        .current_dir(&dir)
        .output()
        .unwrap();
    ok(&o);
    assert!(common::stderr(&o).is_empty(), "{}", common::stderr(&o));
    let report = std::fs::read_to_string(outside.join("REPORT.md")).unwrap();
    let label = "generated/teachers/mountaincar/teacher.safetensors (sha256:1de7faccc48a258c)";
    assert!(
        report.contains(&format!("| behaviour | teacher {label} |")),
        "{report}"
    );
    assert!(
        policy(&outside).contains(&format!("\"teacher\": \"{label}\"")),
        "{}",
        policy(&outside)
    );
    // From the project root, `generated/teachers/mountaincar/` on disk: the same policy,
    // byte for byte.
    let inside = dir.join("inside");
    ok(&run(&args(&inside)));
    assert_eq!(policy(&outside), policy(&inside));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn zero_episodes_or_restarts_are_refused_before_anything_is_written() {
    let dir = temp("zero");
    let out = dir.join("policy");
    for flag in [
        "--eval-episodes",
        "--data-episodes",
        "--restarts",
        "--validation-episodes",
        "--dagger-episodes",
    ] {
        let e = fails(&run(&[
            "derive",
            "--env",
            "mountaincar",
            flag,
            "0",
            "--out",
            out.to_str().unwrap(),
        ]));
        assert!(e.contains(&format!("{flag} must be at least 1")), "{e}");
        assert!(!out.exists(), "{flag} 0 wrote {}", out.display());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dagger_with_recorded_data_is_refused_and_off_by_default() {
    let dir = temp("dagger");
    let log = dir.join("log.csv");
    write_log(&log);
    let out = dir.join("policy");
    let e = fails(&derive_from(&log, &["--dagger", "2"], &out));
    assert!(
        e.contains(
            "--dagger needs a teacher to label the states the learner visits; --data has none"
        ),
        "{e}"
    );
    assert!(!out.exists());
    // Without the flag, data means no DAgger: the run goes through and says so.
    let o = derive_from(
        &log,
        &[
            "--no-opsearch",
            "--generations",
            "2",
            "--eval-episodes",
            "2",
            "--restarts",
            "2",
            "--json",
        ],
        &out,
    );
    ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["dagger_rounds"], 0);
    assert_eq!(v["chosen_round"], 0);
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(report.contains("## Restarts"), "{report}");
    assert!(!report.contains("DAgger"), "{report}");
    // With a teacher (here the built-in rule) the rounds run; the report and the summary
    // say how many and which shipped. (The paper's series: from these 2 episodes no round
    // of it matches the teacher, so both rounds run; derive's sparse series matches it
    // at once, and the rounds would stop before starting.)
    let o = run(&[
        "derive",
        "--env",
        "mountaincar",
        "--teacher",
        "heuristic",
        "--simplification",
        "pvalue",
        "--structure-search",
        "4",
        "--no-opsearch",
        "--generations",
        "2",
        "--eval-episodes",
        "2",
        "--data-episodes",
        "2",
        "--validation-episodes",
        "16",
        "--restarts",
        "2",
        "--dagger",
        "2",
        "--dagger-episodes",
        "2",
        "--refine-evaluations",
        "60",
        "--refine-episodes",
        "10",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // Learnt from 2 episodes, no round matches the rule on the 16 validation episodes
    // here: both rounds run, and the last one ships.
    assert_eq!(v["dagger_rounds"], 2);
    assert_eq!(v["chosen_round"], 2);
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(report.contains("## DAgger rounds"), "{report}");
    assert!(report.contains("The teacher scores "), "{report}");
    assert!(
        report.contains("no round matched it, so all 2 DAgger rounds ran"),
        "{report}"
    );
    // One table row per round: round 0 from the 2 recorded episodes, then 2 more episodes
    // per DAgger round.
    for round in 0..=2 {
        let episodes = 2 + 2 * round;
        assert!(
            report
                .lines()
                .any(|l| l.starts_with(&format!("| {round} | "))
                    && l.contains(&format!(" | {episodes} | "))),
            "round {round}: {report}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `derive --env mountaincar --teacher heuristic` with the quickest settings and `options`.
fn quick_derive(options: &[&str], out: &Path) -> Output {
    let mut args = vec![
        "derive",
        "--env",
        "mountaincar",
        "--teacher",
        "heuristic",
        "--generations",
        "3",
        "--eval-episodes",
        "4",
        "--data-episodes",
        "4",
        "--restarts",
        "1",
        "--dagger",
        "0",
        "--ga-population",
        "3",
        "--ga-generations",
        "1",
        // A small refinement: these tests are about other stages.
        "--refine-evaluations",
        "60",
        "--refine-episodes",
        "10",
        "--structure-search",
        "4",
        "--pick-episodes",
        "50",
        "--json",
    ];
    args.extend(options);
    args.extend(["--out", out.to_str().unwrap()]);
    run(&args)
}

const FIRMWARE: &str = "add,sub,mul,max,min,neg,abs";

/// The declared operator set of a policy file and every operator its nodes use.
fn operators_of(path: &Path) -> (Vec<String>, Vec<String>) {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let names = |a: &serde_json::Value| -> Vec<String> {
        a.as_array()
            .unwrap()
            .iter()
            .filter_map(|x| x.as_str().map(str::to_owned))
            .collect()
    };
    let nodes = v["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|n| n["op"].as_str().map(str::to_owned))
        .collect();
    (names(&v["operators"]), nodes)
}

#[test]
fn derive_within_an_operator_set_and_the_binary32_controller() {
    let dir = temp("operators");
    let allowed: Vec<&str> = FIRMWARE.split(',').collect();
    // With the search: it chooses among the listed operators only.
    let out = dir.join("search");
    let o = quick_derive(&["--operators", FIRMWARE], &out);
    let v: serde_json::Value = serde_json::from_str(&ok(&o)).unwrap();
    let (declared, used) = operators_of(&out.join("policy.json"));
    for name in declared.iter().chain(&used) {
        assert!(allowed.contains(&name.as_str()), "{name} is not allowed");
    }
    assert_eq!(v["allowed_operators"], serde_json::json!(allowed));
    let policy = efs_core::dataset::load_policy(&out.join("policy.json")).unwrap();
    assert_eq!(
        policy.policy().provenance.note.as_deref(),
        Some("operators restricted to add,sub,mul,max,min,neg,abs (derive --operators)")
    );
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    for needle in [
        "| allowed operators | add, sub, mul, max, min, neg, abs (the run could use no other) |",
        "## Operator search",
        "every set within the allowed operators",
        "## Binary32 controller",
        "| binary32 mean return | ",
        "| steps compared | ",
        "| steps with another action | ",
        "| binary32 check | ",
    ] {
        assert!(
            report.contains(needle),
            "REPORT.md lacks {needle:?}:\n{report}"
        );
    }
    // The binary32 numbers: a fraction, over the steps of the evaluation episodes, and the
    // return of an independent binary32 rollout on the same episodes.
    let b = &v["binary32"];
    let d = b["disagreement"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&d), "{b}");
    let steps = b["steps_compared"].as_u64().unwrap();
    assert!(steps >= 4, "{b}");
    assert!(b["differing_steps"].as_u64().unwrap() <= steps);
    let opts = efs_core::efs::derive::protocol_env_options("mountaincar");
    let make = || efs_core::env::make("mountaincar", &opts).unwrap();
    let f32_run =
        efs_core::env::rollout::rollout(&make, &|o: &[f64]| policy.act_f32(o), 4, 0).unwrap();
    assert_eq!(b["reward"].as_f64().unwrap(), f32_run.mean_return());
    let f64_run = efs_core::env::rollout::rollout(&make, &|o: &[f64]| policy.act(o), 4, 0).unwrap();
    assert_eq!(steps, f64_run.total_steps() as u64);
    assert!(b["min_margin"].as_f64().is_some(), "{b}");
    check_held_out_agreement(&v, &policy, &report, 4);

    // Without the search: exactly the listed set; the printed formula checked at 6 digits.
    let out = dir.join("exact");
    let o = quick_derive(
        &["--operators", FIRMWARE, "--no-opsearch", "--digits", "6"],
        &out,
    );
    let v: serde_json::Value = serde_json::from_str(&ok(&o)).unwrap();
    let policy = efs_core::dataset::load_policy(&out.join("policy.json")).unwrap();
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    check_held_out_agreement(&v, &policy, &report, 6);
    let (declared, used) = operators_of(&out.join("policy.json"));
    assert_eq!(declared, allowed);
    assert!(
        used.iter().all(|n| allowed.contains(&n.as_str())),
        "{used:?}"
    );
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(!report.contains("## Operator search"), "{report}");
    assert!(report.contains("## Binary32 controller"), "{report}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `derive --json`'s `printed` and `binary32_held_out` are the shipped policy's printed
/// formula at `digits` digits and its binary32 controller compared with it along its own
/// trajectories on the 1000 held-out episodes (seeds 3 000 000..), as efs-core computes them
/// independently here; REPORT.md carries the same numbers and the verdicts; `cancellation`
/// holds one ratio (or null) per action.
fn check_held_out_agreement(
    v: &serde_json::Value,
    policy: &efs_core::policy::ValidPolicy,
    report: &str,
    digits: u32,
) {
    use efs_core::efs::derive::{PRINTED_TARGET, agreements, protocol_env_options};
    use efs_core::efs::evaluator::{Episodes, Evaluator, HELD_OUT_SEED, SeedPlan};
    let opts = protocol_env_options("mountaincar");
    let ev = Evaluator::new("mountaincar", &opts, SeedPlan::protocol(4)).unwrap();
    let rounded = efs_core::printed::print(policy, efs_core::printed::Digits::new(digits).unwrap());
    let printed_act = |o: &[f64]| rounded.policy.act(o);
    let f32_act = |o: &[f64]| policy.act_f32(o);
    let held_out = Episodes::new(HELD_OUT_SEED, 1000);
    let want = agreements(&ev, policy, &[&printed_act, &f32_act], held_out).unwrap();
    let p = &v["printed"];
    assert_eq!(p["digits"], digits, "{p}");
    assert_eq!(p["steps_compared"], want[0].steps as u64, "{p}");
    assert_eq!(p["differing_steps"], want[0].differing as u64, "{p}");
    assert_eq!(p["agreement"].as_f64().unwrap(), want[0].rate(), "{p}");
    assert_eq!(p["min_margin"].as_f64(), want[0].min_margin, "{p}");
    assert_eq!(p["target"].as_f64(), Some(PRINTED_TARGET));
    assert_eq!(p["met"], want[0].meets(PRINTED_TARGET), "{p}");
    let b = &v["binary32_held_out"];
    assert_eq!(b["steps_compared"], want[1].steps as u64, "{b}");
    assert_eq!(b["differing_steps"], want[1].differing as u64, "{b}");
    assert_eq!(b["target"].as_f64(), Some(1.0));
    assert_eq!(b["met"], want[1].differing == 0, "{b}");
    let c = &v["cancellation"];
    assert_eq!(c["ratios"].as_array().unwrap().len(), 3, "{c}");
    assert!(c["rows"].as_u64().unwrap() > 0, "{c}");
    for needle in [
        "## Printed formula and binary32 on the held-out episodes".to_owned(),
        format!("`efs-codegen show --digits {digits}`"),
        format!(
            "| printed formula, {digits} digits | {} | {} |",
            want[0].steps, want[0].differing
        ),
        format!("| binary32 | {} | {} |", want[1].steps, want[1].differing),
        "## Cancellation".to_owned(),
    ] {
        assert!(
            report.contains(&needle),
            "REPORT.md lacks {needle:?}:\n{report}"
        );
    }
    assert_eq!(
        report.contains("**The printed formula misses its target**"),
        !want[0].meets(PRINTED_TARGET)
    );
}

#[test]
fn bad_operator_lists_are_refused_before_anything_is_written() {
    let dir = temp("badops");
    let out = dir.join("policy");
    for (list, message) in [
        (
            "add,sinh,mul",
            "--operators: unknown operator `sinh` (known: add, sub, mul, div, mod, max, min, \
             neg, logistic, log2, ln, log10, sqrt_abs, cube, square, cbrt, sin, cos, abs)",
        ),
        ("add,mul,add", "--operators: `add` is listed twice"),
        (
            "",
            "--operators needs at least one operator (known: add, sub, ",
        ),
        (
            "add,,mul",
            "--operators `add,,mul`: an empty name between commas",
        ),
    ] {
        let o = quick_derive(&["--operators", list], &out);
        assert_eq!(o.status.code(), Some(1), "{list:?}");
        let e = fails(&o);
        assert!(e.contains(message), "{list:?}: {e}");
        assert!(!out.exists(), "{list:?} wrote {}", out.display());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Small logged data, one action almost never taken: 50 episodes of the shipped Acrobot
/// teacher (about 4000 rows, "no torque" in under 2 % of them). Derived from that log with
/// the environment given, the refined policy does at least as well on the 1000 held-out
/// episodes as the paper's decision tree fitted on the same rows, and REPORT.md says so.
#[test]
fn from_fifty_logged_episodes_the_refined_policy_beats_the_decision_tree() {
    let dir = temp("small-data");
    let log = dir.join("acrobot-50.csv");
    let teacher = common::root().join("generated/teachers/acrobot");
    ok(&run(&[
        "collect",
        "--env",
        "acrobot",
        "--teacher",
        teacher.to_str().unwrap(),
        "--episodes",
        "50",
        "-o",
        log.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string(&log).unwrap();
    let actions: Vec<&str> = text
        .lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap())
        .collect();
    let rare = actions.iter().filter(|a| **a == "1").count();
    assert!(
        (2000..6000).contains(&actions.len()) && rare * 50 < actions.len(),
        "{} rows, {rare} of action 1",
        actions.len()
    );
    // Small settings for the test; the defaults do better (see the issue-15 note).
    let out = dir.join("out");
    let o = run(&[
        "derive",
        "--env",
        "acrobot",
        "--data",
        log.to_str().unwrap(),
        "--no-opsearch",
        "--restarts",
        "2",
        "--generations",
        "10",
        "--refine-evaluations",
        "1000",
        "--refine-episodes",
        "100",
        "--structure-search",
        "8",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    let v: serde_json::Value = serde_json::from_str(&ok(&o)).unwrap();
    let h = &v["held_out"];
    let (policy, tree) = (
        h["policy"].as_f64().unwrap(),
        h["decision_tree"].as_f64().unwrap(),
    );
    assert_eq!(h["episodes"], 1000);
    assert_eq!(v["refined"], true, "{v}");
    // The exact rewrites' account of the shipped level matches the policy written.
    let rw = &v["rewrites"];
    let (before, after) = (
        rw["nodes_before"].as_u64().unwrap(),
        rw["nodes_after"].as_u64().unwrap(),
    );
    assert_eq!(
        rw["removed"].as_u64(),
        Some(before.saturating_sub(after)),
        "{rw}"
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("policy.json")).unwrap()).unwrap();
    assert_eq!(
        written["nodes"].as_array().unwrap().len() as u64,
        after,
        "{rw}"
    );
    assert!(
        rw["applied"]
            .as_array()
            .unwrap()
            .iter()
            .all(|a| a["nodes"].as_u64() > Some(0))
    );
    assert!(policy >= tree, "policy {policy} vs decision tree {tree}");
    // Far better than a policy that never swings up (-500), so the comparison means something.
    assert!(tree > -150.0 && policy > -100.0, "{policy} {tree}");
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(
        report.contains(&format!("| decision tree on the same data | {tree:.3} | |")),
        "{report}"
    );
    assert!(report.contains(&format!(
        "| policy − decision tree | {:+.3} | |",
        policy - tree
    )));
}

/// `derive` writes the front (`front.json`, `front.svg`) with every level refined, and
/// `pick` ships any level of it as the very file `derive` would have written: the shipped
/// level's entry is byte for byte `policy.json`, `--max-size` applies derive's rule within
/// the limit, and bad requests are refused naming the file.
#[test]
fn the_front_and_pick() {
    let dir = temp("front");
    let out = dir.join("out");
    let o = quick_derive(&["--max-size", "40"], &out);
    let v: serde_json::Value = serde_json::from_str(&ok(&o)).unwrap();
    let front: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("front.json")).unwrap()).unwrap();
    assert_eq!(front["format"], "efs-front");
    let levels = front["levels"].as_array().unwrap();
    assert!(levels.len() >= 2, "{front}");
    let shipped = front["shipped"].as_u64().unwrap() as usize;
    assert_eq!(v["k"].as_u64().unwrap() as usize, shipped);
    assert_eq!(v["pick"]["level"], front["shipped"]);
    assert_eq!(front["rule"]["tolerance"], 0.5, "MountainCar's default");
    assert_eq!(
        front["episodes"]["pick"],
        serde_json::json!({"first": 6_000_000, "count": 50})
    );
    let mut passing = Vec::new();
    for (i, l) in levels.iter().enumerate() {
        assert_eq!(l["k"].as_u64().unwrap() as usize, i);
        let within = l["total_size"].as_u64().unwrap() <= 40;
        assert_eq!(l["within_size_limit"], within);
        // Every level within the limit was refined, none outside it.
        assert_eq!(l["refinement"].is_object(), within, "level {i}");
        assert!(l["imitated"]["held_out"].is_f64(), "level {i}");
        assert_eq!(l["pick_returns"].as_array().unwrap().len(), 50);
        if within {
            // Measured for the pick: the printed formula's and binary32's agreement.
            let a = &l["pick_agreement"];
            assert!(a["stable"].is_boolean(), "level {i}: {a}");
            assert!(
                a["printed"]["steps"].as_u64().unwrap() > 0,
                "level {i}: {a}"
            );
        }
        if l["passes"] == true {
            passing.push(i);
        }
        // Terms and nodes of the level's embedded policy.
        let p = &l["policy"];
        let terms: usize = p["heads"]
            .as_array()
            .unwrap()
            .iter()
            .map(|h| h["coefficients"].as_array().unwrap().len())
            .sum();
        assert_eq!(l["terms"].as_u64().unwrap() as usize, terms);
    }
    // The smallest passing level ships (sizes grow with k here), and the runner-up is the
    // next one.
    assert_eq!(passing.first(), Some(&shipped), "{passing:?}");
    assert_eq!(
        front["runner_up"].as_u64().map(|r| r as usize),
        passing.get(1).copied()
    );
    let svg = std::fs::read_to_string(out.join("front.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("teacher") && svg.contains("refined"));
    let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
    assert!(report.contains("## Front: size against return"), "{report}");
    assert!(report.contains("![held-out return against size](front.svg)"));
    // pick --level <shipped> is policy.json, byte for byte.
    let f = out.join("front.json");
    let picked = dir.join("picked.json");
    let level = shipped.to_string();
    let args = [
        "pick",
        "--front",
        f.to_str().unwrap(),
        "--level",
        &level,
        "-o",
    ];
    ok(&run(&[&args[..], &[picked.to_str().unwrap()]].concat()));
    assert_eq!(
        std::fs::read(&picked).unwrap(),
        std::fs::read(out.join("policy.json")).unwrap()
    );
    // --max-size 40 applies the same rule to the same levels: the same policy.
    let again = dir.join("again.json");
    let args = [
        "pick",
        "--front",
        f.to_str().unwrap(),
        "--max-size",
        "40",
        "-o",
    ];
    ok(&run(&[&args[..], &[again.to_str().unwrap()]].concat()));
    assert_eq!(
        std::fs::read(&again).unwrap(),
        std::fs::read(&picked).unwrap()
    );
    // Level 0 is its own policy, of level 0's size.
    let zero = dir.join("zero.json");
    let args = ["pick", "--front", f.to_str().unwrap(), "--level", "0", "-o"];
    ok(&run(&[&args[..], &[zero.to_str().unwrap()]].concat()));
    let p = efs_core::dataset::load_policy(&zero).unwrap();
    assert_eq!(
        efs_core::efs::front::total_size(&p),
        levels[0]["total_size"].as_u64().unwrap()
    );
    // Refusals name the file and write nothing.
    let nope = dir.join("nope.json");
    let e = fails(&run(&[
        "pick",
        "--front",
        f.to_str().unwrap(),
        "--level",
        "99",
        "-o",
        nope.to_str().unwrap(),
    ]));
    assert!(
        e.contains("front.json: no level 99 (the front has 0, 1"),
        "{e}"
    );
    // Level 0 is the constant policy (every head an intercept): size 0, the only level
    // within --max-size 0.
    assert_eq!(levels[0]["total_size"], 0);
    let constant = dir.join("constant.json");
    let args = [
        "pick",
        "--front",
        f.to_str().unwrap(),
        "--max-size",
        "0",
        "-o",
    ];
    ok(&run(&[&args[..], &[constant.to_str().unwrap()]].concat()));
    assert_eq!(
        std::fs::read(&constant).unwrap(),
        std::fs::read(&zero).unwrap()
    );
    let e = fails(&run(&[
        "pick",
        "--front",
        out.join("policy.json").to_str().unwrap(),
        "--level",
        "0",
        "-o",
        nope.to_str().unwrap(),
    ]));
    assert!(e.contains("policy.json: not a front file"), "{e}");
    assert!(!nope.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
