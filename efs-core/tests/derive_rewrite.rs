//! `DeriveConfig::rewrite`: the exact rewrites change the formulas `derive` ships and
//! reports, never a number it measures. The same run with and without them gives the same
//! returns bit for bit at every stage (restarts and DAgger rounds on validation episodes,
//! the level choice, the refinement, the binary32 check, the held-out episodes), the same
//! choices, and policies with the same scores in both precisions.

mod common;

use efs_core::efs::derive::{DeriveConfig, Derived, Labeller, derive_with_teacher};
use efs_core::efs::evaluator::{Episodes, SeedPlan};
use efs_core::efs::refine::RefineParams;
use efs_core::efs::report::{ReportContext, render};
use efs_core::efs::{PolicyMeta, Recording};
use efs_core::policy::ValidPolicy;

fn setup() -> (Recording, PolicyMeta) {
    common::acrobot_behaviour(8)
}

/// Every stage that evaluates a policy, at small sizes: 2 restarts and a DAgger round on
/// validation episodes, the level chosen on the pick episodes, a short refinement, the binary32 check and
/// held-out episodes.
fn config(rewrite: bool) -> DeriveConfig {
    let mut cfg = DeriveConfig::paper(Some("acrobot"), 7);
    cfg.opsearch = None;
    cfg.efs.generations = 6;
    cfg.seeds = SeedPlan {
        validation: Episodes::new(1_000_000, 8),
        refine: Episodes::new(4_000_000, 8),
        refine_check: Episodes::new(5_000_000, 8),
        pick: Episodes::new(6_000_000, 8),
        ..SeedPlan::protocol(8)
    };
    cfg.seeds.dagger.count = 6;
    cfg.seeds.held_out.count = 20;
    cfg.restarts = 2;
    cfg.dagger_rounds = 1;
    cfg.dagger_until_teacher = false;
    cfg.level_choice = efs_core::efs::derive::LevelChoice::Validation;
    cfg.refine = Some(RefineParams {
        evaluations: 60,
        ..RefineParams::default()
    });
    cfg.binary32 = true;
    cfg.held_out = true;
    cfg.rewrite = rewrite;
    cfg
}

fn run(cfg: &DeriveConfig) -> Derived {
    let (rec, meta) = setup();
    derive_with_teacher(
        cfg,
        &rec.samples(),
        Some(Labeller::infallible(&common::acrobot_teacher)),
        &meta,
        &|_| {},
    )
    .expect("derives")
}

fn bits(x: Option<f64>) -> Option<u64> {
    x.map(f64::to_bits)
}

/// Both policies score every observation of `states` with the same bits, in binary64 and
/// binary32, and their heads have the same intercepts and coefficients.
fn assert_same_scores(a: &ValidPolicy, b: &ValidPolicy, states: &[Vec<f64>], what: &str) {
    for (h, g) in a.policy().heads.iter().zip(&b.policy().heads) {
        assert_eq!(h.intercept.to_bits(), g.intercept.to_bits(), "{what}");
        let (c, d): (Vec<u64>, Vec<u64>) = (
            h.coefficients.iter().map(|c| c.to_bits()).collect(),
            g.coefficients.iter().map(|c| c.to_bits()).collect(),
        );
        assert_eq!(c, d, "{what}");
    }
    for obs in states {
        let (x, y) = (a.scores(obs), b.scores(obs));
        let same = x.iter().zip(&y).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same, "{what} at {obs:?}: {x:?} and {y:?}");
        let o32: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
        let (x, y) = (a.scores_f32(&o32), b.scores_f32(&o32));
        let same = x.iter().zip(&y).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same, "{what} at {obs:?} (f32): {x:?} and {y:?}");
    }
}

#[test]
fn rewriting_changes_the_formulas_and_no_number() {
    let (with, without) = (run(&config(true)), run(&config(false)));
    // The same choices ...
    assert_eq!(with.chosen, without.chosen);
    assert_eq!(with.chosen_round, without.chosen_round);
    assert_eq!(
        with.rounds, without.rounds,
        "restart scores on validation episodes"
    );
    assert_eq!(with.levels.len(), without.levels.len());
    // ... and the same returns, bit for bit.
    for (l, m) in with.levels.iter().zip(&without.levels) {
        assert_eq!(bits(l.reward), bits(m.reward), "level {}", l.k);
        assert_eq!(l.fitted.mse.to_bits(), m.fitted.mse.to_bits());
        assert!(l.fitted.total_size <= m.fitted.total_size, "level {}", l.k);
    }
    let lv = |d: &Derived| {
        d.front
            .iter()
            .map(|f| {
                let v = |r: &efs_core::efs::front::Returns| {
                    r.pick.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
                };
                (v(&f.imitated), f.refined.as_ref().map(v))
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(lv(&with), lv(&without));
    for (r, s) in with.front.iter().zip(&without.front) {
        let (r, s) = (
            r.refinement.as_ref().expect("refined"),
            s.refinement.as_ref().expect("refined"),
        );
        assert_eq!((r.kept, r.evaluations), (s.kept, s.evaluations));
        assert_eq!(
            (r.train.0.to_bits(), r.train.1.to_bits()),
            (s.train.0.to_bits(), s.train.1.to_bits())
        );
        assert_eq!(
            (r.check.0.to_bits(), r.check.1.to_bits()),
            (s.check.0.to_bits(), s.check.1.to_bits())
        );
        let history = |h: &[f64]| h.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(history(&r.history), history(&s.history));
    }
    assert_eq!(bits(with.reward()), bits(without.reward()));
    let (b, c) = (
        with.binary32.expect("checked"),
        without.binary32.expect("checked"),
    );
    assert_eq!(b.mean_return.to_bits(), c.mean_return.to_bits());
    assert_eq!((b.steps, b.differing), (c.steps, c.differing));
    let (h, i) = (
        with.held_out.expect("held out"),
        without.held_out.expect("held out"),
    );
    assert_eq!(h.policy.to_bits(), i.policy.to_bits());
    assert_eq!(bits(h.teacher), bits(i.teacher));
    // Every level, and the shipped policy, scores the same bits on the behaviour data.
    let (rec, _) = setup();
    let states: Vec<Vec<f64>> = (0..rec.actions.len())
        .map(|i| rec.columns.iter().map(|c| c[i]).collect())
        .collect();
    for (l, m) in with.levels.iter().zip(&without.levels) {
        let what = format!("level {}", l.k);
        assert_same_scores(&l.fitted.policy, &m.fitted.policy, &states, &what);
    }
    assert_same_scores(with.policy(), without.policy(), &states, "shipped");
    // The rewrites did something here, and the report says what.
    assert_eq!(with.rewrites.len(), with.levels.len());
    assert!(without.rewrites.is_empty());
    let applied: usize = with.rewrites.iter().map(|r| r.total()).sum();
    assert!(
        applied > 0,
        "no rewrite applied to any level: {:?}",
        with.rewrites
    );
    for (l, r) in with.levels.iter().zip(&with.rewrites) {
        assert_eq!(l.fitted.policy.live_nodes().len(), r.nodes_after);
    }
    let report = render(&with, &ReportContext::default());
    let line = format!(
        "Exact rewrites (the same bits for every observation, in binary64 and binary32): {}.",
        with.shipped_rewrites().expect("on")
    );
    assert!(report.contains(&line), "{report}");
    assert!(!render(&without, &ReportContext::default()).contains("Exact rewrites"));
    println!(
        "rewrites per level: {:?}",
        with.rewrites
            .iter()
            .map(|r| r.to_string())
            .collect::<Vec<_>>()
    );
}
