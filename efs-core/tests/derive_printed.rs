//! The printed formula and the binary32 controller checked along the shipped policy's own
//! trajectories (`derive::agreements`, `Derived::printed`, `Derived::binary32_held_out`), and
//! the cancellation ratios of `Derived::cancellation` (issue 23, items 4 to 6).

mod common;

use common::{CP_TIE, evaluator, policy, pool};

use std::path::Path;

use efs_core::efs::derive::{
    Agreement, BINARY32_TARGET, DeriveConfig, PRINTED_TARGET, agreements, derive,
};
use efs_core::efs::evaluator::{Episodes, HELD_OUT_SEED, SeedPlan};
use efs_core::efs::report::{ReportContext, render};
use efs_core::efs::{Recording, cancel};
use efs_core::policy::load_policy;
use efs_core::printed::{Digits, print};

/// MountainCar: `score = (−v, −1 + 0.0003·p, v)`: push with the velocity.
const MC: &str = r#"{
  "format_version": 1,
  "env": "mountaincar",
  "observations": ["position", "velocity"],
  "actions": ["left", "none", "right"],
  "operators": ["add"],
  "nodes": [
    {"input": 0},
    {"input": 1}
  ],
  "heads": [
    {"intercept": 0.0, "features": [1], "coefficients": [-1.0]},
    {"intercept": -1.0, "features": [0], "coefficients": [0.0003]},
    {"intercept": 0.0, "features": [1], "coefficients": [1.0]}
  ]
}
"#;

#[test]
fn agreement_is_counted_at_every_step_of_the_reference_trajectories() {
    let p = policy(MC);
    let ev = evaluator("mountaincar");
    let episodes = Episodes::new(7, 6);
    let same = |o: &[f64]| p.act(o);
    let left = |_: &[f64]| 0;
    let f32_act = |o: &[f64]| p.act_f32(o);
    let found = agreements(&ev, &p, &[&same, &left, &f32_act], episodes).unwrap();
    // Independently: the states the policy visits, its actions there and its margins.
    let visited = Recording::record_source(
        ev.source(),
        &|o: &[f64], a: &mut [usize]| p.act_rows(o, a),
        None,
        episodes.count,
        7,
    )
    .unwrap();
    let steps = visited.actions.len();
    let not_left = visited.actions.iter().filter(|&&a| a != 0).count();
    let mut min_margin = f64::INFINITY;
    for i in 0..steps {
        let row = [visited.columns[0][i], visited.columns[1][i]];
        let mut s = p.scores(&row);
        s.sort_by(f64::total_cmp);
        min_margin = min_margin.min(s[2] - s[1]);
    }
    for a in &found {
        assert_eq!(a.episodes, episodes);
        assert_eq!(a.steps, steps);
        assert_eq!(a.min_margin, Some(min_margin));
    }
    assert_eq!(found[0].differing, 0);
    assert_eq!(found[0].rate(), 1.0);
    assert!(found[0].meets(BINARY32_TARGET));
    assert_eq!(found[1].differing, not_left);
    assert!(not_left > 0 && not_left < steps, "{not_left} of {steps}");
    assert_eq!(
        found[1].rate(),
        (steps - not_left) as f64 / steps as f64,
        "{:?}",
        found[1]
    );
    assert!(!found[1].meets(PRINTED_TARGET));
    // Every episode starts at rest: left and right tie at 0, a margin of 0.
    assert_eq!(min_margin, 0.0);
}

#[test]
fn a_tie_after_rounding_disagrees_everywhere_with_the_margin_of_the_tie() {
    let p = policy(CP_TIE);
    let ev = evaluator("cartpole");
    let episodes = Episodes::new(3, 4);
    let four = print(&p, Digits::DEFAULT);
    let exact = print(&p, Digits::new(17).unwrap());
    let rounded = |o: &[f64]| four.policy.act(o);
    let unrounded = |o: &[f64]| exact.policy.act(o);
    let f32_act = |o: &[f64]| p.act_f32(o);
    let found = agreements(&ev, &p, &[&rounded, &unrounded, &f32_act], episodes).unwrap();
    let right = ev.rollout(&|_: &[f64]| 1, episodes).unwrap();
    for a in &found {
        assert_eq!(a.steps, right.total_steps());
        assert_eq!(
            a.min_margin,
            Some(2f64.powi(-30)),
            "the margin of the near-tie"
        );
    }
    assert_eq!(four.heads[1].intercept, "1.000");
    assert_eq!(
        found[0].differing, found[0].steps,
        "4 digits: a tie, push_left"
    );
    assert_eq!(found[0].rate(), 0.0);
    assert_eq!(found[1].differing, 0, "17 digits change nothing");
    assert_eq!(found[2].differing, found[2].steps, "binary32: the same tie");
}

#[test]
fn no_steps_agree_vacuously_and_one_action_has_no_margin() {
    let a = Agreement {
        episodes: Episodes::new(0, 0),
        steps: 0,
        differing: 0,
        min_margin: None,
        max_deviation: None,
    };
    assert_eq!(a.rate(), 1.0);
    assert!(a.meets(BINARY32_TARGET));
    // 999 of 1000 meets 99.9 %, 998 does not; every step is what 100 % means.
    let b = Agreement {
        steps: 1000,
        differing: 1,
        ..a
    };
    assert!(b.meets(PRINTED_TARGET) && !b.meets(BINARY32_TARGET));
    assert!(!Agreement { differing: 2, ..b }.meets(PRINTED_TARGET));
}

#[test]
fn the_comparison_does_not_depend_on_the_thread_count() {
    for id in ["acrobot", "mountaincar"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../generated")
            .join(id)
            .join("policy.json");
        let p = load_policy(&path).unwrap();
        let ev = evaluator(id);
        let printed = print(&p, Digits::DEFAULT);
        let rounded = |o: &[f64]| printed.policy.act(o);
        let f32_act = |o: &[f64]| p.act_f32(o);
        let run = |threads: usize| {
            pool(threads).install(|| {
                agreements(&ev, &p, &[&rounded, &f32_act], Episodes::new(11, 9)).unwrap()
            })
        };
        let one = run(1);
        assert_eq!(one, run(3), "{id}");
        assert!(one[0].steps > 0);
    }
}

/// A small acrobot derive with the held-out episodes (5 of them) and the binary32 check.
fn config(digits: u32) -> DeriveConfig {
    let mut cfg = DeriveConfig::paper(Some("acrobot"), 4);
    cfg.efs.generations = 4;
    cfg.opsearch = None;
    cfg.seeds = SeedPlan::protocol(3);
    cfg.seeds.held_out = Episodes::new(HELD_OUT_SEED, 5);
    cfg.held_out = true;
    cfg.binary32 = true;
    cfg.digits = Digits::new(digits).unwrap();
    cfg
}

#[test]
fn derive_checks_the_printed_formula_and_binary32_on_the_held_out_episodes() {
    let (rec, meta) = common::acrobot_behaviour(6);
    let samples = rec.samples();
    for digits in [1, 17] {
        let cfg = config(digits);
        let d = derive(&cfg, &samples, &meta, &|_| {}).unwrap();
        let ev = cfg.evaluator().unwrap().unwrap();
        let shipped = d.policy();
        // The printed policy, as `show --digits` prints it, along the shipped trajectories.
        let printed = print(shipped, cfg.digits);
        let rounded = |o: &[f64]| printed.policy.act(o);
        let f32_act = |o: &[f64]| shipped.act_f32(o);
        let want = agreements(&ev, shipped, &[&rounded, &f32_act], cfg.seeds.held_out).unwrap();
        let check = d.printed.as_ref().expect("the held-out episodes ran");
        assert_eq!(check.digits, cfg.digits);
        assert_eq!(check.agreement, want[0]);
        assert_eq!(d.binary32_held_out, Some(want[1]));
        let held_out = ev
            .rollout(&|o: &[f64]| shipped.act(o), cfg.seeds.held_out)
            .unwrap();
        assert_eq!(want[0].steps, held_out.total_steps());
        if digits == 17 {
            assert_eq!(want[0].differing, 0, "17 digits are the policy itself");
        }
        assert!(
            d.timings
                .iter()
                .any(|(stage, _)| *stage == "held-out agreement")
        );
        // The cancellation ratios over the data the policy was fitted on (no DAgger here).
        let c = d.cancellation.as_ref().expect("computed");
        assert_eq!(c.rows, samples.n_rows());
        let columns: Vec<&[f64]> = samples.columns.iter().map(Vec::as_slice).collect();
        assert_eq!(c.ratios, cancel::ratios(shipped, &columns).unwrap());
        assert_eq!(c.ratios.len(), 3);
        for r in c.ratios.iter().flatten() {
            assert!(
                *r >= 1.0 - 1e-9,
                "at least 1 by the triangle inequality: {r}"
            );
        }
        // REPORT.md names the rule, the numbers and says plainly whether a target is missed.
        let report = render(&d, &ReportContext::default());
        assert!(report.contains("## Printed formula and binary32 on the held-out episodes"));
        assert!(report.contains(&format!("`efs-codegen show --digits {digits}`")));
        assert!(report.contains("no less than 99.9 % of the held-out steps"));
        assert!(report.contains(&format!(
            "| printed formula, {digits} digits | {} | {} |",
            want[0].steps, want[0].differing
        )));
        assert_eq!(
            report.contains("**The printed formula misses its target**"),
            !want[0].meets(PRINTED_TARGET),
            "{report}"
        );
        assert_eq!(
            report.contains("The printed formula meets its target"),
            want[0].meets(PRINTED_TARGET)
        );
        assert_eq!(
            report.contains("**The binary32 controller misses its target**"),
            want[1].differing > 0
        );
        assert!(report.contains("## Cancellation"));
        assert!(report.contains(&format!("over the {} rows of behaviour data", c.rows)));
    }
    // Without the held-out episodes nothing is checked; the ratios are still there.
    let mut cfg = config(4);
    cfg.held_out = false;
    let d = derive(&cfg, &samples, &meta, &|_| {}).unwrap();
    assert!(d.printed.is_none() && d.binary32_held_out.is_none());
    assert!(d.cancellation.is_some());
    // Without the binary32 check, only the printed formula.
    let mut cfg = config(4);
    cfg.binary32 = false;
    let d = derive(&cfg, &samples, &meta, &|_| {}).unwrap();
    assert!(d.printed.is_some() && d.binary32_held_out.is_none());
}
