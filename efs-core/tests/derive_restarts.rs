//! `DeriveConfig::restarts`: one restart is the plain pipeline, more restarts never ship a
//! worse level, and the result does not depend on the thread count.

use efs_core::efs::derive::{DeriveConfig, derive, protocol_env_options};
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

fn run(restarts: usize, threads: usize) -> (f64, String) {
    let (rec, meta) = setup();
    let mut cfg = DeriveConfig::paper(Some("acrobot"), 3);
    cfg.opsearch = None;
    cfg.efs.generations = 6;
    cfg.episodes = 6;
    cfg.restarts = restarts;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    let d = pool
        .install(|| derive(&cfg, &rec.samples(), &meta, &|_| {}))
        .expect("derives");
    let chosen = &d.levels[d.chosen];
    (
        chosen.reward.expect("evaluated"),
        chosen.fitted.policy.to_json(),
    )
}

#[test]
fn restarts_keep_the_best_level_and_are_deterministic() {
    let (r1, p1) = run(1, 2);
    let (r3, p3) = run(3, 2);
    assert!(r3 >= r1, "3 restarts {r3} < 1 restart {r1}");
    // Restart 0 is the plain pipeline: with one restart the policy is the same each time.
    assert_eq!(p1, run(1, 1).1);
    // Thread count does not change which restart wins.
    let (r3_1, p3_1) = run(3, 1);
    assert_eq!((r3, &p3), (r3_1, &p3_1));
    assert!(r1.is_finite() && (-500.0..=0.0).contains(&r1));
}
