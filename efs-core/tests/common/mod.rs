//! What several pipeline tests share: Acrobot behaviour from a simple rule teacher.

use efs_core::efs::derive::protocol_env_options;
use efs_core::efs::{PolicyMeta, Recording};
use efs_core::env;
use efs_core::policy::Provenance;

/// A rule teacher: torque in the direction of the second joint's velocity.
pub fn acrobot_teacher(o: &[f64]) -> usize {
    if o[5] > 0.0 { 2 } else { 0 }
}

/// `episodes` episodes of the rule teacher's Acrobot behaviour (seeds 10 000..) and the
/// metadata of the policies derived from them.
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
