//! `DeriveConfig::restarts` and `dagger_rounds`: one restart is the plain pipeline, more
//! restarts and DAgger rounds are chosen on the validation episodes (not the evaluation's),
//! DAgger adds the learner's states labelled by the teacher, and the result does not depend
//! on the thread count.

mod common;

use efs_core::efs::derive::{
    DeriveConfig, Derived, Event, Labeller, derive, derive_with_teacher, protocol_env_options,
};
use efs_core::efs::evaluator::{Episodes, SeedPlan};
use efs_core::efs::simplify::{self, Level};
use efs_core::efs::{EfsError, PolicyMeta, Recording};
use efs_core::env;

fn setup() -> (Recording, PolicyMeta) {
    common::acrobot_behaviour(8)
}

fn config(restarts: usize) -> DeriveConfig {
    let mut cfg = DeriveConfig::paper(Some("acrobot"), 3);
    cfg.opsearch = None;
    cfg.efs.generations = 6;
    cfg.seeds = SeedPlan {
        validation: Episodes::new(1_000_000, 8),
        ..SeedPlan::protocol(6)
    };
    cfg.restarts = restarts;
    cfg
}

fn dagger_config(restarts: usize, rounds: usize) -> DeriveConfig {
    let mut cfg = config(restarts);
    cfg.dagger_rounds = rounds;
    cfg.seeds.dagger.count = 10;
    // The rule teacher is easily matched: these tests want every round to run.
    cfg.dagger_until_teacher = false;
    cfg
}

fn run(restarts: usize, threads: usize) -> Derived {
    run_dagger(restarts, 0, threads)
}

fn run_dagger(restarts: usize, rounds: usize, threads: usize) -> Derived {
    let (rec, meta) = setup();
    let cfg = dagger_config(restarts, rounds);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| {
        derive_with_teacher(
            &cfg,
            &rec.samples(),
            Some(Labeller::infallible(&common::acrobot_teacher)),
            &meta,
            &|_| {},
        )
    })
    .expect("derives")
}

/// `d`'s levels re-evaluated on the validation episodes; the best of them (ties to fewer
/// features, as the pipeline chooses).
fn best_level_on_validation(d: &Derived) -> Level {
    let cfg = config(1);
    let levels: Vec<Level> = d
        .levels
        .iter()
        .map(|l| Level {
            reward: Some(
                cfg.evaluator()
                    .expect("checked")
                    .expect("an environment")
                    .mean_return(&l.fitted.policy, cfg.seeds.validation)
                    .expect("evaluates"),
            ),
            ..l.clone()
        })
        .collect();
    simplify::choose(&levels).expect("levels").clone()
}

fn best_on_validation(d: &Derived) -> f64 {
    best_level_on_validation(d).reward.expect("evaluated")
}

#[test]
fn restarts_are_chosen_on_validation_episodes_and_are_deterministic() {
    let one = run(1, 2);
    assert!(one.rounds.is_empty());
    assert_eq!(one.chosen_round, 0);
    let r1 = one.levels[one.chosen].reward.expect("evaluated");
    assert!(r1.is_finite() && (-500.0..=0.0).contains(&r1));
    // Restart 0 is the plain pipeline: one restart gives the same policy each time.
    let p1 = one.policy().to_json();
    assert_eq!(p1, run(1, 1).policy().to_json());

    let three = run(3, 2);
    assert_eq!(three.rounds.len(), 1);
    let round = &three.rounds[0];
    assert_eq!((round.rows, round.episodes), (setup().0.actions.len(), 8));
    assert_eq!(round.restart_scores.len(), 3);
    // The first restart with the highest validation score ships.
    let best = round
        .restart_scores
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(
        round.restart_scores.iter().position(|&v| v == best),
        Some(round.chosen_restart)
    );
    assert_eq!(round.score(), best);
    // The scores are validation rewards: restart 0's is the plain run's best level on the
    // validation seeds, and the shipped restart's is its own.
    assert_eq!(round.restart_scores[0], best_on_validation(&one));
    assert_eq!(best, best_on_validation(&three));
    // Its levels carry evaluation rewards, chosen as usual.
    let eval_best = three
        .levels
        .iter()
        .map(|l| l.reward.expect("evaluated"))
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(three.levels[three.chosen].reward, Some(eval_best));
    if round.chosen_restart == 0 {
        assert_eq!(three.policy().to_json(), p1);
    }
    // The thread count does not change which restart wins.
    let three_1 = run(3, 1);
    assert_eq!(three.rounds, three_1.rounds);
    assert_eq!(three.policy().to_json(), three_1.policy().to_json());
}

#[test]
fn meaningless_settings_are_refused_before_any_work() {
    let (rec, meta) = setup();
    for (edit, message) in [
        (
            (|c: &mut DeriveConfig| c.restarts = 0) as fn(&mut DeriveConfig),
            "restarts must be at least 1",
        ),
        (
            |c| c.seeds.evaluation.count = 0,
            "episodes must be at least 1 to evaluate in the environment",
        ),
        (
            |c| {
                c.restarts = 2;
                c.seeds.validation.count = 0;
            },
            "validation_episodes must be at least 1 to choose among restarts",
        ),
        (
            |c| {
                c.dagger_rounds = 1;
                c.seeds.validation.count = 0;
            },
            "validation_episodes must be at least 1 to choose among restarts or DAgger",
        ),
        (
            |c| {
                c.dagger_rounds = 1;
                c.seeds.dagger.count = 0;
            },
            "dagger_episodes must be at least 1",
        ),
        (
            |c| {
                c.dagger_rounds = 1;
                c.env = None;
            },
            "DAgger rounds need an environment",
        ),
        (|c| c.dagger_rounds = 1, "DAgger rounds need a teacher"),
    ] {
        let mut cfg = config(1);
        edit(&mut cfg);
        let e = derive(&cfg, &rec.samples(), &meta, &|_| {}).expect_err("refused");
        assert!(e.to_string().contains(message), "{e}");
    }
    // One restart needs no validation episodes.
    let mut cfg = config(1);
    cfg.seeds.validation.count = 0;
    assert!(cfg.check().is_ok());
    // Seed ranges that overlap are refused before any work.
    let mut cfg = config(1);
    cfg.seeds.validation.first = 3;
    let e = derive(&cfg, &rec.samples(), &meta, &|_| {}).expect_err("refused");
    assert!(
        e.to_string()
            .contains("validation episodes (seeds 3..=10) overlap the evaluation episodes"),
        "{e}"
    );
}

#[test]
fn dagger_rounds_add_the_learners_states_labelled_by_the_teacher() {
    let opts = protocol_env_options("acrobot");
    let make = || env::make("acrobot", &opts).expect("registered");
    let cfg = dagger_config(2, 3);
    let plain = run(2, 2);
    let dagger = run_dagger(2, 3, 2);
    assert_eq!(dagger.rounds.len(), 4);
    // Round 0 is the restarts-only pipeline.
    assert_eq!(dagger.rounds[0], plain.rounds[0]);
    // Round 1's new rows are the states round 0's best policy visits in the first
    // `dagger_episodes` DAgger episodes, one episode each.
    let learner = best_level_on_validation(&plain);
    let visited = env::rollout::rollout(
        &make,
        &|o: &[f64]| learner.fitted.policy.act(o),
        cfg.seeds.dagger.count,
        cfg.seeds.dagger.first,
    )
    .expect("rolls out");
    assert_eq!(
        dagger.rounds[1].rows,
        dagger.rounds[0].rows + visited.total_steps()
    );
    assert_eq!(
        dagger.rounds[1].episodes,
        dagger.rounds[0].episodes + cfg.seeds.dagger.count
    );
    assert!(dagger.rounds[2].rows > dagger.rounds[1].rows);
    assert_eq!(
        dagger.rounds[2].episodes,
        dagger.rounds[0].episodes + 2 * cfg.seeds.dagger.count
    );
    // The first round with the best validation score ships.
    let scores: Vec<f64> = dagger.rounds.iter().map(|r| r.score()).collect();
    let best = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(
        scores.iter().position(|&v| v == best),
        Some(dagger.chosen_round)
    );
    // A middle round wins here, so its levels must be refitted on the data of that round,
    // not on the whole aggregate: re-evaluated, they give the round's score again.
    assert!(dagger.chosen_round > 0 && dagger.chosen_round < 3);
    assert_eq!(best_on_validation(&dagger), best);
    // Deterministic, whatever the thread count.
    let dagger_1 = run_dagger(2, 3, 1);
    assert_eq!(dagger.rounds, dagger_1.rounds);
    assert_eq!(dagger.policy().to_json(), dagger_1.policy().to_json());
}

#[test]
fn dagger_stops_once_the_learner_matches_the_teacher_on_validation() {
    let (rec, meta) = setup();
    let run_with = |data: &Recording, labeller: &(dyn Fn(&[f64]) -> usize + Sync)| {
        let mut cfg = dagger_config(2, 2);
        cfg.dagger_until_teacher = true;
        derive_with_teacher(
            &cfg,
            &data.samples(),
            Some(Labeller::infallible(labeller)),
            &meta,
            &|_| {},
        )
        .expect("derives")
    };
    // A teacher that never swings up (−500 on every validation episode): the policy learnt
    // from the rule's data already beats it, so no DAgger round runs.
    let idle = run_with(&rec, &|_: &[f64]| 1);
    assert_eq!(idle.teacher_validation, Some(-500.0));
    assert_eq!(idle.rounds.len(), 1);
    assert!(idle.rounds[0].score() > -500.0);
    // Data from a rule that never reaches the goal (torque along the first joint's
    // velocity), relabelled by the rule teacher: round 0 plays below the teacher, so the
    // rounds go on until one matches it or they run out.
    let opts = protocol_env_options("acrobot");
    let make = || env::make("acrobot", &opts).expect("registered");
    let stuck = |o: &[f64]| if o[4] > 0.0 { 2 } else { 0 };
    let bad = Recording::record(&make, &stuck, 8, 10_000).expect("recording");
    let relabelled = run_with(&bad, &common::acrobot_teacher);
    let t = relabelled.teacher_validation.expect("measured");
    assert!(
        relabelled.rounds[0].score() < t,
        "{} vs {t}",
        relabelled.rounds[0].score()
    );
    let reached = relabelled.rounds.iter().position(|r| r.score() >= t);
    assert_eq!(relabelled.rounds.len(), reached.map_or(3, |i| i + 1));
    assert!(relabelled.rounds.len() > 1);
    // Relabelling taught it: a later round scores above round 0.
    assert!(relabelled.chosen_round > 0);
}

#[test]
fn a_teacher_that_fails_while_labelling_dagger_states_stops_the_derive_after_that_round() {
    use std::sync::Mutex;
    let (rec, meta) = setup();
    let cfg = dagger_config(1, 3);
    // Answers like the rule teacher, but reports a failure from the first state it is
    // asked about: with `dagger_until_teacher` off, that is DAgger round 1's labelling.
    let asked = std::sync::atomic::AtomicUsize::new(0);
    let act = |o: &[f64]| {
        asked.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        common::acrobot_teacher(o)
    };
    let failure = || {
        (asked.load(std::sync::atomic::Ordering::Relaxed) > 0)
            .then(|| "the scores [NaN, 0, 0] are not all finite".to_owned())
    };
    let stages = Mutex::new(Vec::new());
    let r = derive_with_teacher(
        &cfg,
        &rec.samples(),
        Some(Labeller {
            act: &act,
            rows: None,
            commands: None,
            failure: &failure,
        }),
        &meta,
        &|e| {
            if let Event::Start(stage, _) = e {
                stages.lock().unwrap().push(stage);
            }
        },
    );
    match r {
        Err(EfsError::Teacher(m)) => assert_eq!(
            m,
            "the teacher labelling DAgger round 1: the scores [NaN, 0, 0] are not all finite"
        ),
        other => panic!("expected the teacher's failure, got {other:?}"),
    }
    // Round 0's evolution and the one DAgger rollout ran; rounds 2 and 3, the
    // simplification and the held-out episodes did not.
    let stages = stages.into_inner().unwrap();
    assert_eq!(stages.iter().filter(|s| **s == "dagger rollout").count(), 1);
    assert_eq!(stages.last(), Some(&"dagger rollout"), "{stages:?}");
    assert!(asked.into_inner() > 0);
    // The same teacher without the failure report goes on through every round.
    let fine = derive_with_teacher(
        &cfg,
        &rec.samples(),
        Some(Labeller::infallible(&common::acrobot_teacher)),
        &meta,
        &|_| {},
    )
    .expect("derives");
    assert_eq!(fine.rounds.len(), 4);
}
