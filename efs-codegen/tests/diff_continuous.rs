//! `efs-codegen diff` of continuous policies: two Pendulum controllers whose intercepts differ
//! by 0.25, checked against a replay of both policies' trajectories with the interpreter
//! (|Δ| per step, the share within the tolerance, the returns and their signed-rank test, the
//! largest differences), a policy against itself, `--tolerance` and the gate, Markdown, the
//! thread count, and the refusals (a continuous against a discrete policy, other bounds,
//! `--tolerance` for discrete policies, an environment of the other kind).

mod common;

use std::path::{Path, PathBuf};

use common::{fails, ok, run, run_with};
use efs_core::env::{EnvOptions, make};
use efs_core::policy::{Bound, Form, PolicyBuilder, ValidPolicy};
use serde_json::Value;

const OBS: [&str; 3] = ["cos_theta", "sin_theta", "theta_dot"];

fn temp(tag: &str) -> PathBuf {
    common::temp("efs-diff-continuous", tag)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A Pendulum controller `intercept − 10·sin θ − 2·θ̇ + 1.5·θ̇·cos θ`, torque in [−2, 2].
fn controller(intercept: f64) -> ValidPolicy {
    let mut b = PolicyBuilder::new("pendulum", &OBS, &["torque"]);
    b.head(
        intercept,
        &[
            (-10.0, "sin_theta"),
            (-2.0, "theta_dot"),
            (1.5, "theta_dot * cos_theta"),
        ],
    )
    .unwrap();
    b.form(Form::Continuous {
        bounds: vec![Bound {
            low: -2.0,
            high: 2.0,
        }],
    });
    b.build().unwrap()
}

fn save(p: &ValidPolicy, dir: &Path, name: &str) -> PathBuf {
    let path = dir.join(name);
    p.save(&path).unwrap();
    path
}

/// One step of a replayed trajectory: the observation and both policies' commands there.
struct Step {
    obs: Vec<f64>,
    old: f64,
    new: f64,
}

/// Episode `seed` of `drive` on Pendulum, by hand with the interpreter, asking `other`
/// too: the steps (OLD's and NEW's commands in each state) and the return.
fn replay(
    drive: &ValidPolicy,
    other: &ValidPolicy,
    drive_is_old: bool,
    seed: u64,
) -> (Vec<Step>, f64) {
    let mut env = make("pendulum", &EnvOptions::default()).unwrap();
    let mut obs = vec![0.0; 3];
    env.reset(Some(seed), &mut obs);
    let (mut steps, mut ret) = (Vec::new(), 0.0);
    loop {
        let (d, o) = (drive.commands(&obs)[0], other.commands(&obs)[0]);
        let (old, new) = if drive_is_old { (d, o) } else { (o, d) };
        steps.push(Step {
            obs: obs.clone(),
            old,
            new,
        });
        let r = env.step_command(&[d], &mut obs).unwrap();
        ret += r.reward;
        if r.terminated || r.truncated {
            return (steps, ret);
        }
    }
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn u(v: &Value) -> usize {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}")) as usize
}

fn diff_json(old: &Path, new: &Path, args: &[&str], threads: &str) -> Value {
    let mut all = vec!["diff", s(old), s(new), "--json"];
    all.extend(args);
    serde_json::from_str(&ok(&run_with(&all, threads))).unwrap()
}

/// The steps of some replayed episodes.
fn steps(r: &[(Vec<Step>, f64)]) -> Vec<&Step> {
    r.iter().flat_map(|e| &e.0).collect()
}

/// The closeness the diff should report for `steps` with tolerance `tol`: (steps, within,
/// mean |Δ|, max |Δ|).
fn expected(steps: &[&Step], tol: f64) -> (usize, usize, f64, f64) {
    let d: Vec<f64> = steps.iter().map(|s| (s.old - s.new).abs()).collect();
    let within = d.iter().filter(|&&x| x <= tol).count();
    // (The diff sums per episode, then over episodes: the mean agrees to rounding.)
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    (d.len(), within, mean, d.iter().copied().fold(0.0, f64::max))
}

fn closeness(v: &Value) -> (usize, usize, f64, f64) {
    (
        u(&v["steps"]),
        u(&v["within"]),
        f(&v["mean_abs_delta"][0]),
        f(&v["max_abs_delta"][0]),
    )
}

#[test]
fn an_intercept_shifted_by_a_quarter_differs_by_a_quarter_where_neither_clips() {
    let dir = temp("shift");
    let (old, new) = (controller(0.0), controller(0.25));
    let (po, pn) = (save(&old, &dir, "old.json"), save(&new, &dir, "new.json"));
    let episodes = 6u64;
    let d = diff_json(
        &po,
        &pn,
        &["--episodes", "6", "--seed", "11", "--top", "4"],
        "1",
    );
    let b = &d["behaviour"];
    assert_eq!(b["actions"], "continuous");
    assert_eq!(b["env"], "pendulum");
    assert_eq!(b["env_from"], "policies");
    assert_eq!(b["commands"], serde_json::json!(["torque"]));
    assert_eq!(b["bounds"], serde_json::json!([[-2.0, 2.0]]));
    // The default tolerance: 1e-3 of the bound width, 4.
    assert_eq!(b["tolerance"], serde_json::json!([0.004]));
    assert_eq!(b["tolerance_from"], "bound width");
    let runs = |drive: &ValidPolicy, other: &ValidPolicy, is_old: bool| {
        (11..11 + episodes)
            .map(|seed| replay(drive, other, is_old, seed))
            .collect::<Vec<_>>()
    };
    let (on_old, on_new) = (runs(&old, &new, true), runs(&new, &old, false));
    let (so, sn) = (steps(&on_old), steps(&on_new));
    // Where neither command is clipped, Δ is the intercepts' difference, −0.25 (the
    // scores differ by the intercept only, up to rounding).
    let mut unclipped = 0;
    for st in so.iter().chain(&sn) {
        if st.old.abs() < 2.0 && st.new.abs() < 2.0 {
            assert!(
                (st.old - st.new + 0.25).abs() < 1e-12,
                "{} {}",
                st.old,
                st.new
            );
            unclipped += 1;
        }
        assert!((st.old - st.new).abs() <= 0.25 + 1e-12);
    }
    assert!(unclipped > 100, "{unclipped}");
    let tol = 0.004;
    let (eo, en) = (expected(&so, tol), expected(&sn, tol));
    let (go, gn) = (closeness(&b["on_old"]), closeness(&b["on_new"]));
    assert_eq!((go.0, go.1, go.3), (eo.0, eo.1, eo.3));
    assert_eq!((gn.0, gn.1, gn.3), (en.0, en.1, en.3));
    assert!((go.2 - eo.2).abs() < 1e-12 && (gn.2 - en.2).abs() < 1e-12);
    assert!((eo.3 - 0.25).abs() < 1e-12, "{}", eo.3);
    // Some steps are clipped by both (within), the unclipped ones are not.
    assert!(eo.1 > 0 && eo.1 < eo.0, "{eo:?}");
    let pooled = &b["pooled"];
    assert_eq!(u(&pooled["steps"]), eo.0 + en.0);
    assert_eq!(u(&pooled["within"]), eo.1 + en.1);
    let share = (eo.1 + en.1) as f64 / (eo.0 + en.0) as f64;
    assert_eq!(f(&pooled["rate"]), share);
    assert_eq!(f(&b["disagreement"]), 1.0 - share);
    // The returns, paired, and their test.
    let ro: Vec<f64> = on_old.iter().map(|e| e.1).collect();
    let rn: Vec<f64> = on_new.iter().map(|e| e.1).collect();
    let r = &b["returns"];
    let bits = |v: &Value| -> Vec<u64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| f(x).to_bits())
            .collect()
    };
    assert_eq!(
        bits(&r["old"]),
        ro.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    assert_eq!(
        bits(&r["new"]),
        rn.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    let delta: Vec<f64> = rn.iter().zip(&ro).map(|(n, o)| n - o).collect();
    let t = efs_core::stats::signed_rank(&delta).unwrap();
    assert_eq!(f(&b["signed_rank"]["p_value"]), t.p_value);
    assert_eq!(f(&b["signed_rank"]["w_plus"]), t.w_plus);
    // The largest differences: steps of the replayed trajectories with both commands as
    // the interpreter gives them there, largest first.
    for (key, replayed, trajectory) in [
        ("largest_on_old", &on_old, "old"),
        ("largest_on_new", &on_new, "new"),
    ] {
        let list = b[key].as_array().unwrap();
        assert_eq!(list.len(), 4, "{key}");
        let mut last = f64::INFINITY;
        for g in list {
            assert_eq!(g["trajectory"], trajectory);
            let (e, step) = (u(&g["episode"]), u(&g["step"]));
            assert_eq!(u(&g["seed"]), 11 + e);
            let st = &replayed[e].0[step];
            let obs: Vec<f64> = g["observation"].as_array().unwrap().iter().map(f).collect();
            assert_eq!(obs, st.obs);
            assert_eq!(
                f(&g["old_command"][0]).to_bits(),
                old.commands(&st.obs)[0].to_bits()
            );
            assert_eq!(
                f(&g["new_command"][0]).to_bits(),
                new.commands(&st.obs)[0].to_bits()
            );
            assert_eq!(f(&g["delta"][0]), st.old - st.new);
            let size = f(&g["size"]);
            assert_eq!(size, (st.old - st.new).abs() / 4.0);
            assert!(size <= last);
            last = size;
        }
        // The first is the largest |Δ| of all those steps.
        let all = if trajectory == "old" { &eo } else { &en };
        assert_eq!(f(&list[0]["size"]), all.3 / 4.0);
    }
    // The structure: one intercept changed, every feature kept.
    assert_eq!(u(&d["structure"]["intercepts_changed"]), 1);
    assert_eq!(u(&d["structure"]["kept"]), 3);
    // Markdown says the same numbers.
    let md = ok(&run(&[
        "diff",
        s(&po),
        s(&pn),
        "--episodes",
        "6",
        "--seed",
        "11",
        "--top",
        "4",
    ]));
    let pct = format!("{:.2} %", 100.0 * share);
    assert!(
        md.contains(&format!(
            "the commands are within tolerance on **{pct}** of the steps"
        )),
        "{md}"
    );
    assert!(
        md.contains("`torque` in [-2, 2], tolerance 0.004 (0.001 of the bound width)"),
        "{md}"
    );
    assert!(
        md.contains("| mean \\|Δ torque\\| | max \\|Δ torque\\| |"),
        "{md}"
    );
    assert!(
        md.contains(&format!("| OLD's | {} | {} |", eo.0, eo.1)),
        "{md}"
    );
    assert!(md.contains("#### Largest differences"), "{md}");
    assert!(
        md.contains("| # | episode (seed) | step | OLD torque | NEW torque | Δ torque |"),
        "{md}"
    );
    // Two threads give the same report.
    let two = diff_json(
        &po,
        &pn,
        &["--episodes", "6", "--seed", "11", "--top", "4"],
        "2",
    );
    assert_eq!(d, two);
}

#[test]
fn a_policy_against_itself_is_within_tolerance_everywhere() {
    let dir = temp("self");
    let p = save(&controller(0.1), &dir, "p.json");
    let d = diff_json(&p, &p, &["--episodes", "3", "--max-disagreement", "0"], "1");
    let b = &d["behaviour"];
    for key in ["on_old", "on_new", "pooled"] {
        let c = &b[key];
        assert_eq!(c["within"], c["steps"], "{key}");
        assert_eq!(f(&c["rate"]), 1.0);
        assert_eq!(c["max_abs_delta"], serde_json::json!([0.0]));
        assert_eq!(c["mean_abs_delta"], serde_json::json!([0.0]));
    }
    assert_eq!(u(&b["pooled"]["steps"]), 2 * 3 * 200);
    assert_eq!(f(&b["disagreement"]), 0.0);
    assert_eq!(b["largest_on_old"], serde_json::json!([]));
    assert_eq!(b["largest_on_new"], serde_json::json!([]));
    assert_eq!(b["returns"]["old"], b["returns"]["new"]);
    assert_eq!(u(&b["signed_rank"]["zeros"]), 3);
    assert_eq!(d["passed"], true);
    let md = ok(&run(&["diff", s(&p), s(&p), "--episodes", "3"]));
    assert!(
        md.contains("within tolerance on **100 %** of the steps (outside: 0 %; largest |Δ| 0)"),
        "{md}"
    );
    assert!(
        md.contains("On OLD's trajectories: NEW's command is the same at every step."),
        "{md}"
    );
}

#[test]
fn tolerance_decides_the_share_and_the_gate() {
    let dir = temp("tolerance");
    let (po, pn) = (
        save(&controller(0.0), &dir, "old.json"),
        save(&controller(0.25), &dir, "new.json"),
    );
    // Every |Δ| is at most 0.25 (and a hair): all within 0.3.
    let d = diff_json(
        &po,
        &pn,
        &[
            "--episodes",
            "3",
            "--tolerance",
            "0.3",
            "--max-disagreement",
            "0",
        ],
        "1",
    );
    let b = &d["behaviour"];
    assert_eq!(b["tolerance"], serde_json::json!([0.3]));
    assert_eq!(b["tolerance_from"], "--tolerance");
    assert_eq!(b["pooled"]["within"], b["pooled"]["steps"]);
    assert_eq!(d["passed"], true);
    // Within 0.1: only the steps both policies clip to the same bound.
    let o = run(&[
        "diff",
        s(&po),
        s(&pn),
        "--json",
        "--episodes",
        "3",
        "--tolerance",
        "0.1",
        "--max-disagreement",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    let d: Value = serde_json::from_str(&common::stdout(&o)).unwrap();
    let (old, new) = (controller(0.0), controller(0.25));
    let mut clipped_alike = 0;
    for seed in 0..3 {
        for st in replay(&old, &new, true, seed)
            .0
            .iter()
            .chain(&replay(&new, &old, false, seed).0)
        {
            clipped_alike += usize::from((st.old - st.new).abs() <= 0.1);
        }
    }
    assert_eq!(u(&d["behaviour"]["pooled"]["within"]), clipped_alike);
    assert_eq!(d["passed"], false);
    let e = common::stderr(&o);
    assert!(
        e.contains("new.json: disagrees with") && e.contains("--max-disagreement 0"),
        "{e}"
    );
    // A negative or infinite tolerance is refused by the parser.
    for bad in ["-0.5", "inf", "x"] {
        let e = fails(&run(&[
            "diff",
            s(&po),
            s(&pn),
            &format!("--tolerance={bad}"),
        ]));
        assert!(e.contains("expected a finite command difference"), "{e}");
    }
}

#[test]
fn policies_of_another_kind_or_other_bounds_are_refused() {
    let dir = temp("refused");
    let po = save(&controller(0.0), &dir, "old.json");
    // The same names, but discrete (argmax) actions.
    let mut b = PolicyBuilder::new("pendulum", &OBS, &["torque", "other"]);
    b.head(0.0, &[(1.0, "sin_theta")]).unwrap();
    b.head(0.0, &[(1.0, "theta_dot")]).unwrap();
    let discrete = save(&b.build().unwrap(), &dir, "discrete.json");
    let e = fails(&run(&["diff", s(&po), s(&discrete)]));
    assert!(
        e.contains("discrete.json: a discrete policy (the argmax of its scores), ")
            && e.contains("old.json is a continuous policy (commands within bounds)")
            && e.contains("diff compares two policies of one kind"),
        "{e}"
    );
    // Other bounds.
    let mut b = PolicyBuilder::new("pendulum", &OBS, &["torque"]);
    b.head(0.0, &[(-10.0, "sin_theta")]).unwrap();
    b.form(Form::Continuous {
        bounds: vec![Bound {
            low: -1.0,
            high: 1.0,
        }],
    });
    let narrow = save(&b.build().unwrap(), &dir, "narrow.json");
    let e = fails(&run(&["diff", s(&po), s(&narrow)]));
    assert!(
        e.contains("narrow.json: its command bounds are ([-1, 1]), ")
            && e.contains("old.json's are ([-2, 2])"),
        "{e}"
    );
    // --tolerance for discrete policies.
    let cp = "examples/policies/cartpole_linear.json";
    let e = fails(&run(&["diff", cp, cp, "--tolerance", "0.1"]));
    assert!(e.contains("--tolerance is for continuous policies"), "{e}");
    // Environments of the other kind.
    let e = fails(&run(&["diff", cp, cp, "--env", "pendulum"]));
    assert!(
        e.contains("the policies are discrete (the argmax of their scores), `pendulum` has continuous actions (torque)"),
        "{e}"
    );
    let e = fails(&run(&["diff", s(&po), s(&po), "--env", "cartpole"]));
    assert!(
        e.contains(
            "the policies are continuous (commands within bounds), `cartpole` has discrete actions"
        ),
        "{e}"
    );
}

/// [`controller`] for the bridged twin, whose names are the bridge's.
fn gym_controller(intercept: f64) -> ValidPolicy {
    let mut b = PolicyBuilder::new("gym:Pendulum-v1", &["obs0", "obs1", "obs2"], &["a0"]);
    b.head(
        intercept,
        &[(-10.0, "obs1"), (-2.0, "obs2"), (1.5, "obs2 * obs0")],
    )
    .unwrap();
    b.form(Form::Continuous {
        bounds: vec![Bound {
            low: -2.0,
            high: 2.0,
        }],
    });
    b.build().unwrap()
}

/// Needs an interpreter with gymnasium 1.4.0 (`EFS_PYTHON`); fails, never skips, without.
#[test]
fn the_bridged_twin_gives_the_native_diff() {
    let dir = temp("gym");
    let native = diff_json(
        &save(&controller(0.0), &dir, "old.json"),
        &save(&controller(0.25), &dir, "new.json"),
        &["--episodes", "4"],
        "2",
    );
    let gym = diff_json(
        &save(&gym_controller(0.0), &dir, "gym_old.json"),
        &save(&gym_controller(0.25), &dir, "gym_new.json"),
        &["--episodes", "4"],
        "2",
    );
    let (n, g) = (&native["behaviour"], &gym["behaviour"]);
    assert_eq!(g["env"], "gym:Pendulum-v1");
    for key in [
        "on_old",
        "on_new",
        "pooled",
        "returns",
        "signed_rank",
        "bounds",
    ] {
        assert_eq!(n[key], g[key], "{key}");
    }
    let steps = |b: &Value| -> Vec<(Value, Value, Value)> {
        b["largest_on_old"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| (x["episode"].clone(), x["step"].clone(), x["delta"].clone()))
            .collect()
    };
    assert_eq!(steps(n), steps(g));
}
