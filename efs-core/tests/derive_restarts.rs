//! `DeriveConfig::restarts`: one restart is the plain pipeline, more restarts are chosen on
//! the validation episodes (not the evaluation's), and the result does not depend on the
//! thread count.

use efs_core::efs::derive::{DeriveConfig, Derived, derive, evaluate, protocol_env_options};
use efs_core::efs::{PolicyMeta, Recording};
use efs_core::env;
use efs_core::policy::Provenance;

fn setup() -> (Recording, PolicyMeta) {
    let opts = protocol_env_options("acrobot");
    let make = || env::make("acrobot", &opts).expect("registered");
    // A rule teacher: torque in the direction of the second joint's velocity.
    let teacher = |o: &[f64]| if o[5] > 0.0 { 2 } else { 0 };
    let rec = Recording::record(&make, &teacher, 8, 10_000).expect("recording");
    let probe = make();
    let meta = PolicyMeta {
        env: "acrobot".into(),
        observations: probe.obs_names().iter().map(|s| s.to_string()).collect(),
        actions: probe.action_names().iter().map(|s| s.to_string()).collect(),
        operators: vec![],
        provenance: Provenance::default(),
    };
    (rec, meta)
}

fn config(restarts: usize) -> DeriveConfig {
    let mut cfg = DeriveConfig::paper(Some("acrobot"), 3);
    cfg.opsearch = None;
    cfg.efs.generations = 6;
    cfg.episodes = 6;
    cfg.validation_episodes = 8;
    cfg.restarts = restarts;
    cfg
}

fn run(restarts: usize, threads: usize) -> Derived {
    let (rec, meta) = setup();
    let cfg = config(restarts);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| derive(&cfg, &rec.samples(), &meta, &|_| {}))
        .expect("derives")
}

/// The best mean return of `d`'s levels re-evaluated on the validation episodes.
fn best_on_validation(d: &Derived) -> f64 {
    let cfg = config(1);
    d.levels
        .iter()
        .map(|l| {
            evaluate(
                "acrobot",
                &cfg.env_options,
                &l.fitted.policy,
                cfg.validation_episodes,
                cfg.validation_seed,
            )
            .expect("evaluates")
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn restarts_are_chosen_on_validation_episodes_and_are_deterministic() {
    let one = run(1, 2);
    assert!(one.restart_scores.is_empty());
    assert_eq!(one.chosen_restart, 0);
    let r1 = one.levels[one.chosen].reward.expect("evaluated");
    assert!(r1.is_finite() && (-500.0..=0.0).contains(&r1));
    // Restart 0 is the plain pipeline: one restart gives the same policy each time.
    let p1 = one.policy().to_json();
    assert_eq!(p1, run(1, 1).policy().to_json());

    let three = run(3, 2);
    assert_eq!(three.restart_scores.len(), 3);
    // The first restart with the highest validation score ships.
    let best = three
        .restart_scores
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(
        three.restart_scores.iter().position(|&v| v == best),
        Some(three.chosen_restart)
    );
    // The scores are validation rewards: restart 0's is the plain run's best level on the
    // validation seeds, and the shipped restart's is its own.
    assert_eq!(three.restart_scores[0], best_on_validation(&one));
    assert_eq!(best, best_on_validation(&three));
    // Its levels carry evaluation rewards, chosen as usual.
    let eval_best = three
        .levels
        .iter()
        .map(|l| l.reward.expect("evaluated"))
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(three.levels[three.chosen].reward, Some(eval_best));
    if three.chosen_restart == 0 {
        assert_eq!(three.policy().to_json(), p1);
    }
    // The thread count does not change which restart wins.
    let three_1 = run(3, 1);
    assert_eq!(three.restart_scores, three_1.restart_scores);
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
            |c| c.episodes = 0,
            "episodes must be at least 1 to evaluate in the environment",
        ),
        (
            |c| {
                c.restarts = 2;
                c.validation_episodes = 0;
            },
            "validation_episodes must be at least 1 to choose among restarts",
        ),
    ] {
        let mut cfg = config(1);
        edit(&mut cfg);
        let e = derive(&cfg, &rec.samples(), &meta, &|_| {}).expect_err("refused");
        assert!(e.to_string().contains(message), "{e}");
    }
    // One restart needs no validation episodes.
    let mut cfg = config(1);
    cfg.validation_episodes = 0;
    assert!(cfg.check().is_ok());
}
