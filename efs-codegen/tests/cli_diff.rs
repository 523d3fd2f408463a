//! `efs-codegen diff`: the structure counts of a hand-edited policy, the behaviour of two
//! derives (checked against `env rollout`, the interpreter and the signed-rank test), a
//! policy against itself, the `--max-disagreement` gate both ways, Markdown against JSON,
//! thread-count independence and the structural-only diff.

mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use common::{fails, ok, root, run, run_with, stdout};
use efs_core::dataset::load_policy;
use efs_core::policy::ValidPolicy;
use serde_json::Value;

const SHIPPED: &str = "generated/acrobot/policy.json";

fn temp(tag: &str) -> PathBuf {
    common::temp("efs-cli-diff", tag)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `diff OLD NEW --json ARGS` on one thread, parsed; asserts exit 0.
fn diff_json(old: &str, new: &str, args: &[&str]) -> Value {
    let mut all = vec!["diff", old, new, "--json"];
    all.extend(args);
    serde_json::from_str(&ok(&run(&all))).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn u(v: &Value) -> usize {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}")) as usize
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(f).collect()
}

/// A small hand-written Acrobot policy (`OLD`, about the one-line heuristic: torque with
/// `theta2_dot`) and a copy edited by hand (`NEW`), in `dir`:
/// - `torque_neg` loses its last feature, `cbrt(theta1_dot) + theta2_dot` (size 4, depth 3),
///   and its first coefficient is 1.5 times;
/// - `torque_zero`'s intercept grows by 0.25;
/// - `torque_pos` gains `square(theta1_dot)` (a new node) with coefficient 0.05;
/// - the operator set loses `log2` (which no node uses) and gains `square`.
fn pair(dir: &Path) -> (PathBuf, PathBuf) {
    let old = serde_json::json!({
        "format_version": 1,
        "env": "acrobot",
        "observations": ["cos_theta1", "sin_theta1", "cos_theta2", "sin_theta2", "theta1_dot",
                         "theta2_dot"],
        "actions": ["torque_neg", "torque_zero", "torque_pos"],
        "operators": ["add", "mul", "log2", "cbrt"],
        "nodes": [
            {"input": 0}, {"input": 1}, {"input": 2}, {"input": 3}, {"input": 4}, {"input": 5},
            {"op": "cbrt", "args": [4]},
            {"op": "mul", "args": [4, 5]},
            {"op": "add", "args": [6, 5]}
        ],
        "heads": [
            {"intercept": 0.0, "features": [5, 8], "coefficients": [-1.0, -0.25]},
            {"intercept": -0.5, "features": [7], "coefficients": [0.1]},
            {"intercept": 0.0, "features": [5, 6], "coefficients": [1.0, 0.25]}
        ],
        "provenance": {"note": "hand-written for the diff tests", "tool_version": "test"}
    });
    let mut p = old.clone();
    let nodes = p["nodes"].as_array_mut().unwrap();
    nodes.push(serde_json::json!({"op": "square", "args": [4]}));
    let heads = p["heads"].as_array_mut().unwrap();
    heads[0]["features"].as_array_mut().unwrap().pop();
    let c = heads[0]["coefficients"].as_array_mut().unwrap();
    c.pop();
    c[0] = Value::from(f(&c[0]) * 1.5);
    heads[1]["intercept"] = Value::from(f(&heads[1]["intercept"]) + 0.25);
    heads[2]["features"]
        .as_array_mut()
        .unwrap()
        .push(Value::from(9));
    heads[2]["coefficients"]
        .as_array_mut()
        .unwrap()
        .push(Value::from(0.05));
    let ops = p["operators"].as_array_mut().unwrap();
    ops.retain(|o| o != "log2");
    ops.push(Value::from("square"));
    let paths = (dir.join("old.json"), dir.join("new.json"));
    for (path, v) in [(&paths.0, &old), (&paths.1, &p)] {
        std::fs::write(path, serde_json::to_string(v).unwrap()).unwrap();
        // Valid policies (the loader would say what is wrong).
        load_policy(path).unwrap();
    }
    paths
}

#[test]
fn a_hand_edited_policy_has_exactly_its_edits() {
    let dir = temp("edited");
    let (old, new) = pair(&dir);
    let d = diff_json(s(&old), s(&new), &["--episodes", "4"]);
    let st = &d["structure"];
    assert_eq!(
        (
            u(&st["kept"]),
            u(&st["removed"]),
            u(&st["added"]),
            u(&st["coefficients_changed"]),
            u(&st["intercepts_changed"])
        ),
        (4, 1, 1, 1, 1)
    );
    assert_eq!(st["operators_added"], serde_json::json!(["square"]));
    assert_eq!(st["operators_removed"], serde_json::json!(["log2"]));
    // Node 8 is dead in NEW, node 9 new; the inputs 0..=3 no head reads.
    assert_eq!(st["live_nodes"], serde_json::json!([5, 5]));
    let a = st["actions"].as_array().unwrap();
    let names: Vec<&str> = a.iter().map(|x| x["action"].as_str().unwrap()).collect();
    assert_eq!(names, ["torque_neg", "torque_zero", "torque_pos"]);
    assert_eq!(
        a[0]["kept"],
        serde_json::json!([{
            "formula": "theta2_dot", "size": 1, "depth": 1,
            "old_coefficient": -1.0, "new_coefficient": -1.5
        }])
    );
    assert_eq!(
        a[0]["removed"],
        serde_json::json!([{
            "formula": "(cbrt(theta1_dot) + theta2_dot)", "size": 4, "depth": 3,
            "coefficient": -0.25
        }])
    );
    assert_eq!(a[0]["added"], serde_json::json!([]));
    assert_eq!(
        a[0]["old"],
        serde_json::json!({"terms": 2, "size": 5, "depth": 3})
    );
    assert_eq!(
        a[0]["new"],
        serde_json::json!({"terms": 1, "size": 1, "depth": 1})
    );
    assert_eq!(
        (f(&a[1]["old_intercept"]), f(&a[1]["new_intercept"])),
        (-0.5, -0.25)
    );
    assert_eq!(
        a[1]["kept"],
        serde_json::json!([{
            "formula": "(theta1_dot * theta2_dot)", "size": 3, "depth": 2,
            "old_coefficient": 0.1, "new_coefficient": 0.1
        }])
    );
    assert_eq!(
        a[2]["added"],
        serde_json::json!([{
            "formula": "square(theta1_dot)", "size": 2, "depth": 2, "coefficient": 0.05
        }])
    );
    assert_eq!(a[2]["kept"].as_array().unwrap().len(), 2);
    assert_eq!(
        a[2]["new"],
        serde_json::json!({"terms": 3, "size": 5, "depth": 2})
    );
    assert_eq!(
        d["old"]["total"],
        serde_json::json!({"terms": 5, "size": 11, "depth": 3})
    );
    assert_eq!(
        d["new"]["total"],
        serde_json::json!({"terms": 5, "size": 9, "depth": 2})
    );
    // The edits change some decisions, not all.
    let rate = f(&d["behaviour"]["pooled"]["rate"]);
    assert!(0.0 < rate && rate < 1.0, "{rate}");

    // The Markdown says the same.
    let md = ok(&run(&["diff", s(&old), s(&new), "--episodes", "4"]));
    for line in [
        "**Structure:** 4 features kept (1 with a new coefficient), 1 removed, 1 added; 1 of 3 \
         intercepts changed; total feature size 11 → 9.",
        "Operators added: `square`; removed: `log2`.",
        "Intercept 0 → 0 (unchanged); 2 terms → 1, size 5 → 1, depth 3 → 1: 1 kept, 1 removed, \
         0 added.",
        "| kept | `theta2_dot` | 1 | 1 | -1.000 | -1.500 | -0.5000 |",
        "| removed | `(cbrt(theta1_dot) + theta2_dot)` | 4 | 3 | -0.2500 | | |",
        "Intercept -0.5000 → -0.2500 (+0.2500); 1 terms → 1, size 3 → 3, depth 2 → 2: 1 kept, 0 \
         removed, 0 added.",
        "1 kept feature with the same coefficient is not listed.",
        "| added | `square(theta1_dot)` | 2 | 2 | | 0.05000 | |",
        "| total feature size | 11 | 9 |",
        "| DAG nodes in use | 5 | 5 |",
    ] {
        assert!(md.lines().any(|l| l == line), "no line {line:?} in\n{md}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_policy_against_itself_agrees_everywhere() {
    let d = diff_json(
        SHIPPED,
        SHIPPED,
        &["--episodes", "5", "--max-disagreement", "0"],
    );
    let b = &d["behaviour"];
    for side in ["on_old", "on_new", "pooled"] {
        assert_eq!(f(&b[side]["rate"]), 1.0, "{side}");
        assert_eq!(b[side]["steps"], b[side]["agreeing"], "{side}");
    }
    assert_eq!(f(&b["disagreement"]), 0.0);
    assert_eq!(d["passed"], true);
    assert_eq!(floats(&b["returns"]["delta"]), vec![0.0; 5]);
    assert_eq!(b["returns"]["equal"], 5);
    assert_eq!(b["signed_rank"]["n"], 0);
    assert_eq!(f(&b["signed_rank"]["p_value"]), 1.0);
    assert_eq!(b["largest_on_old"], serde_json::json!([]));
    assert_eq!(b["largest_on_new"], serde_json::json!([]));
    let st = &d["structure"];
    // Every term of every head is kept.
    let shipped = efs_core::policy::load_policy(&root().join(SHIPPED)).unwrap();
    let terms: usize = shipped.heads().iter().map(Vec::len).sum();
    assert!(terms > 0);
    assert_eq!(
        (u(&st["kept"]), u(&st["removed"]), u(&st["added"])),
        (terms, 0, 0)
    );
    assert_eq!(u(&st["coefficients_changed"]), 0);
    // The returns are `env rollout`'s: the same episodes, the same environment.
    let r: Value = serde_json::from_str(&ok(&run(&[
        "env",
        "rollout",
        "--policy",
        SHIPPED,
        "--env",
        "acrobot",
        "--episodes",
        "5",
        "--json",
    ])))
    .unwrap();
    assert_eq!(f(&b["returns"]["old_mean"]), f(&r["mean"]));
    assert_eq!(u(&b["on_old"]["steps"]) as f64, f(&r["mean_length"]) * 5.0);
    let md = ok(&run(&["diff", SHIPPED, SHIPPED, "--episodes", "5"]));
    assert!(md.contains("the policies agree on **100 %** of the steps (disagreement 0 %)"));
    assert!(md.contains("On OLD's trajectories: NEW acts the same at every step."));
}

/// A quick Acrobot derive with another seed (about a second).
fn derive(dir: &Path, seed: &str) -> PathBuf {
    let out = dir.join(format!("seed-{seed}"));
    ok(&run(&[
        "derive",
        "--env",
        "acrobot",
        "--seed",
        seed,
        "--no-opsearch",
        "--generations",
        "2",
        "--eval-episodes",
        "2",
        "--data-episodes",
        "5",
        "--validation-episodes",
        "5",
        "--restarts",
        "1",
        "--dagger",
        "0",
        "--refine",
        "none",
        "--out",
        s(&out),
    ]));
    out.join("policy.json")
}

/// Each head's features as formula → count, as `show` prints them.
fn formulas(p: &ValidPolicy, action: usize) -> HashMap<String, usize> {
    let mut m = HashMap::new();
    for &(id, _) in &p.heads()[action] {
        *m.entry(p.factor(id)).or_default() += 1;
    }
    m
}

#[test]
fn two_derives_agree_partly_and_the_numbers_check_out() {
    let dir = temp("derives");
    let new = derive(&dir, "7");
    let args = [
        "diff",
        SHIPPED,
        s(&new),
        "--episodes",
        "20",
        "--top",
        "3",
        "--json",
    ];
    let one = ok(&run_with(&args, "1"));
    // Thread-count independent, byte for byte.
    assert_eq!(one, ok(&run_with(&args, "2")));
    let d: Value = serde_json::from_str(&one).unwrap();
    let b = &d["behaviour"];
    assert_eq!(b["env"], "acrobot");
    assert_eq!(b["env_from"], "policies");
    let (ao, an, pooled) = (&b["on_old"], &b["on_new"], &b["pooled"]);
    let rate = f(&pooled["rate"]);
    assert!(0.0 < rate && rate < 1.0, "{rate}");
    assert_eq!(
        u(&pooled["agreeing"]),
        u(&ao["agreeing"]) + u(&an["agreeing"])
    );
    assert_eq!(u(&pooled["steps"]), u(&ao["steps"]) + u(&an["steps"]));
    assert_eq!(f(&b["disagreement"]), 1.0 - rate);

    // Structure: the counts of an independent matching of the formulas.
    let (po, pn) = (
        load_policy(&root().join(SHIPPED)).unwrap(),
        load_policy(&new).unwrap(),
    );
    let (mut kept, mut removed, mut added) = (0, 0, 0);
    for (a, action) in d["structure"]["actions"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
    {
        let (fo, fnew) = (formulas(&po, a), formulas(&pn, a));
        let k: usize = fo
            .iter()
            .map(|(x, n)| (*n).min(fnew.get(x).copied().unwrap_or(0)))
            .sum();
        assert_eq!(action["kept"].as_array().unwrap().len(), k);
        assert_eq!(
            action["removed"].as_array().unwrap().len(),
            po.heads()[a].len() - k
        );
        assert_eq!(
            action["added"].as_array().unwrap().len(),
            pn.heads()[a].len() - k
        );
        kept += k;
        removed += po.heads()[a].len() - k;
        added += pn.heads()[a].len() - k;
    }
    let st = &d["structure"];
    assert_eq!(
        (u(&st["kept"]), u(&st["removed"]), u(&st["added"])),
        (kept, removed, added)
    );
    assert!(
        removed > 0,
        "the shipped policy is larger than a 2-generation derive"
    );

    // Returns: each policy's are `env rollout`'s; the test is signed_rank's of the deltas.
    let r = &b["returns"];
    for (policy, side, steps) in [(SHIPPED, "old_mean", ao), (s(&new), "new_mean", an)] {
        let roll: Value = serde_json::from_str(&ok(&run(&[
            "env",
            "rollout",
            "--policy",
            policy,
            "--env",
            "acrobot",
            "--episodes",
            "20",
            "--json",
        ])))
        .unwrap();
        assert_eq!(f(&r[side]), f(&roll["mean"]), "{policy}");
        assert_eq!(u(&steps["steps"]) as f64, f(&roll["mean_length"]) * 20.0);
    }
    let (old, newr, delta) = (floats(&r["old"]), floats(&r["new"]), floats(&r["delta"]));
    for i in 0..20 {
        assert_eq!(delta[i], newr[i] - old[i]);
    }
    let t = efs_core::stats::signed_rank(&delta).unwrap();
    let j = &b["signed_rank"];
    assert_eq!(u(&j["n"]), t.n);
    assert_eq!(u(&j["zeros"]), t.zeros);
    assert_eq!(f(&j["w_plus"]), t.w_plus);
    assert_eq!(f(&j["p_value"]), t.p_value);
    assert_eq!(j["exact"], t.exact);
    let better = delta.iter().filter(|&&x| x > 0.0).count();
    assert_eq!(u(&r["better"]), better);

    // The largest disagreements: what each policy's interpreter says at that observation.
    for (list, on_old) in [(&b["largest_on_old"], true), (&b["largest_on_new"], false)] {
        let list = list.as_array().unwrap();
        assert_eq!(list.len(), 3, "20 episodes have more than 3 disagreements");
        let mut last = f64::INFINITY;
        for g in list {
            let obs = floats(&g["observation"]);
            let (so, sn) = (po.scores(&obs), pn.scores(&obs));
            let (a_old, a_new) = (po.act(&obs), pn.act(&obs));
            assert_ne!(a_old, a_new);
            assert_eq!(g["old_action"], po.policy().actions[a_old]);
            assert_eq!(g["new_action"], po.policy().actions[a_new]);
            let (margin, own) = if on_old {
                (sn[a_new] - sn[a_old], so[a_old] - so[a_new])
            } else {
                (so[a_old] - so[a_new], sn[a_new] - sn[a_old])
            };
            assert_eq!(f(&g["margin"]), margin);
            assert_eq!(f(&g["own_margin"]), own);
            assert!(margin >= 0.0 && margin <= last, "ranked largest first");
            last = margin;
            assert_eq!(u(&g["seed"]), u(&g["episode"]));
            assert_eq!(g["trajectory"], if on_old { "old" } else { "new" });
        }
    }

    // The Markdown carries the same numbers.
    let md = ok(&run(&args[..args.len() - 1]));
    let percent = |rate: f64| format!("{:.2} %", 100.0 * rate);
    assert!(
        md.contains(&format!(
            "the policies agree on **{}** of the steps",
            percent(rate)
        )),
        "{md}"
    );
    let rows: Vec<Vec<&str>> = md
        .lines()
        .filter(|l| l.starts_with("| "))
        .map(|l| l.trim_matches('|').split('|').map(str::trim).collect())
        .collect();
    let row = |first: &str| rows.iter().find(|r| r[0] == first).unwrap().clone();
    for (label, ag) in [("OLD's", ao), ("NEW's", an), ("pooled", pooled)] {
        let r = row(label);
        assert_eq!(r[1].parse::<usize>().unwrap(), u(&ag["steps"]));
        assert_eq!(r[2].parse::<usize>().unwrap(), u(&ag["agreeing"]));
        assert_eq!(r[3], percent(f(&ag["rate"])));
    }
    let mean = row("mean");
    let num = |t: &str| t.parse::<f64>().unwrap();
    assert!((num(mean[1]) - f(&r["old_mean"])).abs() <= 0.005);
    assert!((num(mean[2]) - f(&r["new_mean"])).abs() <= 0.005);
    assert!((num(mean[3]) - f(&r["mean_delta"])).abs() <= 0.005);
    // Acrobot's returns are integers: the per-episode table is exact.
    for i in 0..20 {
        let r = rows
            .iter()
            .find(|r| r.len() == 5 && r[0] == i.to_string() && r[1] == i.to_string())
            .unwrap();
        assert_eq!(
            (num(r[2]), num(r[3]), num(r[4])),
            (old[i], newr[i], delta[i])
        );
    }
    assert!(md.contains(&format!(
        "NEW scores higher on {better} episodes, lower on {}, the same on {}.",
        u(&r["worse"]),
        u(&r["equal"])
    )));
    assert!(md.contains(&format!("W⁺ = {}, W⁻ = {}", t.w_plus, t.w_minus)));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn max_disagreement_gates_the_exit_status_both_ways() {
    let dir = temp("gate");
    let (old, new) = pair(&dir);
    let d = diff_json(s(&old), s(&new), &["--episodes", "4"]);
    let x = f(&d["behaviour"]["disagreement"]);
    assert!(x > 0.0);
    let gate = |limit: &str| {
        run(&[
            "diff",
            s(&old),
            s(&new),
            "--episodes",
            "4",
            "--max-disagreement",
            limit,
        ])
    };
    // At the limit (the disagreement itself, printed exactly) and above it: exit 0.
    let at = x.to_string();
    for limit in [at.as_str(), "1"] {
        let md = ok(&gate(limit));
        assert!(md.contains(&format!("**Gate** `--max-disagreement {limit}`: passed")));
    }
    // Below it: the report, then exit 1.
    let below = (x * 0.999).to_string();
    for limit in [below.as_str(), "0"] {
        let o = gate(limit);
        let e = fails(&o);
        assert_eq!(o.status.code(), Some(1));
        let md = stdout(&o);
        assert!(md.contains(&format!(
            "**Gate** `--max-disagreement {limit}`: **failed**"
        )));
        assert!(md.contains("### Structure"), "the whole report is printed");
        assert_eq!(
            e,
            format!(
                "error: {}: disagrees with {} on {:.2} % of the steps, more than \
                 --max-disagreement {limit} allows (see the report above)\n",
                new.display(),
                old.display(),
                100.0 * x
            )
        );
    }
    // The JSON says the same.
    let j = diff_json(
        SHIPPED,
        s(&new),
        &["--episodes", "4", "--max-disagreement", "1"],
    );
    assert_eq!(
        (f(&j["max_disagreement"]), &j["passed"]),
        (1.0, &Value::Bool(true))
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn without_an_environment_the_diff_is_structural_and_says_so() {
    let dir = temp("noenv");
    let text = std::fs::read_to_string(root().join("examples/policies/cartpole_linear.json"))
        .unwrap()
        .replacen("\"cartpole\"", "\"none\"", 1);
    let p = dir.join("p.json");
    std::fs::write(&p, text).unwrap();
    let d = diff_json(s(&p), s(&p), &[]);
    assert_eq!(d["behaviour"], Value::Null);
    let why = d["structural_only"].as_str().unwrap();
    assert!(
        why.starts_with("the policies' environment `none` is not one diff can run"),
        "{why}"
    );
    let md = ok(&run(&["diff", s(&p), s(&p)]));
    assert!(md.contains("**Behaviour:** not compared (structural diff only): the policies"));
    assert!(!md.contains("### Behaviour"));
    // --env supplies one.
    let d = diff_json(s(&p), s(&p), &["--env", "cartpole", "--episodes", "2"]);
    assert_eq!(d["behaviour"]["env_from"], "--env");
    assert_eq!(f(&d["behaviour"]["pooled"]["rate"]), 1.0);
    // CartPole's evaluation protocol: 1001 steps.
    assert_eq!(d["behaviour"]["max_steps"], 1001);
    std::fs::remove_dir_all(&dir).unwrap();
}
