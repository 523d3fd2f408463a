//! What several pipeline tests share: Acrobot behaviour from a simple rule teacher.

use efs_core::efs::derive::protocol_env_options;
use std::path::Path;

use efs_core::efs::evaluator::{Evaluator, SeedPlan};
use efs_core::efs::{PolicyMeta, Recording};
use efs_core::env;
use efs_core::policy::Provenance;
use efs_core::policy::{ValidPolicy, parse_policy};

/// A rule teacher: torque in the direction of the second joint's velocity.
#[allow(dead_code)]
pub fn acrobot_teacher(o: &[f64]) -> usize {
    if o[5] > 0.0 { 2 } else { 0 }
}

/// `episodes` episodes of the rule teacher's Acrobot behaviour (seeds 10 000..) and the
/// metadata of the policies derived from them.
#[allow(dead_code)]
pub fn acrobot_behaviour(episodes: usize) -> (Recording, PolicyMeta) {
    let opts = protocol_env_options("acrobot");
    let make = || env::make("acrobot", &opts).expect("registered");
    let rec = Recording::record(&make, &acrobot_teacher, episodes, 10_000).expect("recording");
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

/// A policy from its JSON text. (Not every test binary uses every helper here.)
#[allow(dead_code)]
pub fn policy(text: &str) -> ValidPolicy {
    parse_policy(text, Path::new("test.json")).expect("valid policy")
}

/// The protocol's evaluator for `id`, on 100 evaluation episodes.
#[allow(dead_code)]
pub fn evaluator(id: &str) -> Evaluator {
    Evaluator::new(id, &protocol_env_options(id), SeedPlan::protocol(100)).unwrap()
}

/// A rayon pool of `threads` threads.
#[allow(dead_code)]
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool")
}

#[allow(dead_code)]
/// CartPole: constant scores 1 and 1 + 2⁻³⁰. Binary64 always pushes right; in binary32 both
/// scores round to 1 (and at 4 significant digits both are 1), the tie goes to the lower index,
/// and the controller always pushes left.
pub const CP_TIE: &str = r#"{
  "format_version": 1,
  "env": "cartpole",
  "observations": ["x", "x_dot", "theta", "theta_dot"],
  "actions": ["push_left", "push_right"],
  "operators": ["add"],
  "nodes": [
    {"input": 0}
  ],
  "heads": [
    {"intercept": 1.0, "features": [], "coefficients": []},
    {"intercept": 1.000000000931322574615478515625, "features": [], "coefficients": []}
  ]
}
"#;
