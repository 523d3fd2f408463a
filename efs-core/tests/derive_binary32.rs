//! `DeriveConfig::allowed_operators` (the run never uses an operator outside the set) and
//! `DeriveConfig::binary32` (the shipped policy measured as an `f32` controller).

mod common;

use common::{CP_TIE, evaluator, policy, pool};

use std::path::Path;

use efs_core::efs::derive::{Binary32, DeriveConfig, binary32_check, derive, protocol_env_options};
use efs_core::efs::evaluator::{Episodes, SeedPlan};
use efs_core::efs::opsearch::GaParams;
use efs_core::efs::{PolicyMeta, Recording};
use efs_core::env;
use efs_core::ops::Op;
use efs_core::policy::ValidPolicy;

/// MountainCar: push with the velocity, `score = (−v, −1, v)`. Rounding to binary32 keeps
/// the sign of every velocity the dynamics produce (they are 0 or far above 2⁻¹²⁶ in
/// magnitude), and negating, multiplying by ±1 and adding 0 are exact in both precisions, so
/// the two controllers compare the same numbers and can never disagree.
const MC_SIGN: &str = r#"{
  "format_version": 1,
  "env": "mountaincar",
  "observations": ["position", "velocity"],
  "actions": ["left", "none", "right"],
  "operators": ["add"],
  "nodes": [
    {"input": 1}
  ],
  "heads": [
    {"intercept": 0.0, "features": [0], "coefficients": [-1.0]},
    {"intercept": -1.0, "features": [], "coefficients": []},
    {"intercept": 0.0, "features": [0], "coefficients": [1.0]}
  ]
}
"#;

#[test]
fn an_exact_policy_never_disagrees() {
    let p = policy(MC_SIGN);
    let opts = protocol_env_options("mountaincar");
    let ev = evaluator("mountaincar");
    let b = binary32_check(&ev, &p, Episodes::new(0, 20)).unwrap();
    let make = || env::make("mountaincar", &opts).unwrap();
    let f64_run = env::rollout::rollout(&make, &|o: &[f64]| p.act(o), 20, 0).unwrap();
    assert_eq!(b.steps, f64_run.total_steps());
    assert_eq!(b.differing, 0);
    assert_eq!(b.disagreement(), 0.0);
    // Same actions at every state of the binary64 trajectories: the same trajectories.
    assert_eq!(b.mean_return, f64_run.mean_return());
    assert_eq!(
        b.mean_return,
        ev.mean_return(&p, Episodes::new(0, 20)).unwrap()
    );
}

#[test]
fn a_tie_in_binary32_disagrees_at_every_step() {
    let p = policy(CP_TIE);
    assert_eq!(p.act(&[0.0; 4]), 1);
    assert_eq!(p.act_f32(&[0.0; 4]), 0);
    let opts = protocol_env_options("cartpole");
    let b = binary32_check(&evaluator("cartpole"), &p, Episodes::new(5, 10)).unwrap();
    assert!(b.steps > 0);
    assert_eq!(b.differing, b.steps);
    assert_eq!(b.disagreement(), 1.0);
    let make = || env::make("cartpole", &opts).unwrap();
    let left = env::rollout::rollout(&make, &|_: &[f64]| 0, 10, 5).unwrap();
    let right = env::rollout::rollout(&make, &|_: &[f64]| 1, 10, 5).unwrap();
    assert_eq!(b.mean_return, left.mean_return());
    assert_eq!(b.steps, right.total_steps());
}

#[test]
fn shipped_policies_are_measured_consistently_on_any_thread_count() {
    for id in ["cartpole", "acrobot"] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../generated")
            .join(id)
            .join("policy.json");
        let p = efs_core::policy::load_policy(&path).unwrap();
        let ev = evaluator(id);
        let run = |threads: usize| -> Binary32 {
            pool(threads).install(|| binary32_check(&ev, &p, Episodes::new(3, 12)).unwrap())
        };
        let b = run(1);
        assert_eq!(b, run(3), "{id}: thread count changed the measurement");
        assert!((0.0..=1.0).contains(&b.disagreement()), "{id}: {b:?}");
        assert!(b.differing <= b.steps);
        // The return is that of an independent binary32 rollout, and the steps those of the
        // binary64 one.
        let make = || env::make(id, ev.options()).unwrap();
        let f32_run = env::rollout::rollout(&make, &|o: &[f64]| p.act_f32(o), 12, 3).unwrap();
        let f64_run = env::rollout::rollout(&make, &|o: &[f64]| p.act(o), 12, 3).unwrap();
        assert_eq!(b.mean_return, f32_run.mean_return(), "{id}");
        assert_eq!(b.steps, f64_run.total_steps(), "{id}");
    }
}

fn setup() -> (Recording, PolicyMeta) {
    common::acrobot_behaviour(6)
}

/// No transcendental functions, no division.
const FIRMWARE: [Op; 7] = [
    Op::Add,
    Op::Sub,
    Op::Mul,
    Op::Max,
    Op::Min,
    Op::Neg,
    Op::Abs,
];

fn config() -> DeriveConfig {
    let mut cfg = DeriveConfig::paper(Some("acrobot"), 4);
    cfg.efs.generations = 5;
    cfg.seeds = SeedPlan::protocol(4);
    cfg.opsearch = Some(GaParams {
        population: 4,
        generations: 2,
        ..GaParams::default()
    });
    cfg
}

/// Every operator a policy's nodes use.
fn node_ops(p: &ValidPolicy) -> Vec<String> {
    let v: serde_json::Value = serde_json::from_str(&p.to_json()).unwrap();
    v["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|n| n["op"].as_str().map(str::to_owned))
        .collect()
}

#[test]
fn allowed_operators_confine_the_search_and_the_policy() {
    let (rec, meta) = setup();
    let mut cfg = config();
    // Listed out of canonical order: the order does not matter.
    let mut listed = FIRMWARE.to_vec();
    listed.reverse();
    cfg.allowed_operators = Some(listed);
    cfg.binary32 = true;
    let d = derive(&cfg, &rec.samples(), &meta, &|_| {}).unwrap();
    assert_eq!(d.allowed_operators.as_deref(), Some(&FIRMWARE[..]));
    assert!(d.operators.iter().all(|op| FIRMWARE.contains(op)));
    let search = d.opsearch.as_ref().expect("the search ran");
    for s in &search.evaluated {
        assert!(
            s.chromosome.ops().iter().all(|op| FIRMWARE.contains(op)),
            "{}",
            s.chromosome.bits()
        );
    }
    for l in &d.levels {
        let p = &l.fitted.policy;
        assert!(p.policy().operators.iter().all(|op| FIRMWARE.contains(op)));
        for name in node_ops(p) {
            assert!(FIRMWARE.contains(&name.parse().unwrap()), "{name}");
        }
    }
    // The binary32 measurement is that of the shipped policy on the evaluation episodes.
    let b = d.binary32.expect("measured");
    assert_eq!(
        b,
        binary32_check(
            &cfg.evaluator().unwrap().unwrap(),
            d.policy(),
            cfg.seeds.evaluation
        )
        .unwrap()
    );
    assert!(
        d.timings
            .iter()
            .any(|(stage, _)| *stage == "binary32 check")
    );

    // Without the search: exactly the allowed set, and by default no binary32 measurement.
    cfg.opsearch = None;
    cfg.binary32 = false;
    let d = derive(&cfg, &rec.samples(), &meta, &|_| {}).unwrap();
    assert_eq!(d.operators, FIRMWARE);
    assert_eq!(d.policy().policy().operators, FIRMWARE);
    assert!(d.binary32.is_none());
    assert!(
        d.timings
            .iter()
            .all(|(stage, _)| *stage != "binary32 check")
    );
}

#[test]
fn no_restriction_is_the_unrestricted_pipeline() {
    let (rec, meta) = setup();
    let cfg = config();
    let plain = derive(&cfg, &rec.samples(), &meta, &|_| {}).unwrap();
    let mut all = cfg.clone();
    all.allowed_operators = Some(Op::ALL.to_vec());
    let restricted = derive(&all, &rec.samples(), &meta, &|_| {}).unwrap();
    assert_eq!(plain.operators, restricted.operators);
    assert_eq!(plain.policy().to_json(), restricted.policy().to_json());
    assert_eq!(
        plain.opsearch.as_ref().unwrap().evaluated,
        restricted.opsearch.as_ref().unwrap().evaluated
    );
    assert!(plain.allowed_operators.is_none());
}

#[test]
fn empty_or_repeated_allowed_operators_are_refused() {
    let (rec, meta) = setup();
    let mut cfg = config();
    cfg.allowed_operators = Some(vec![]);
    let e = derive(&cfg, &rec.samples(), &meta, &|_| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("allowed_operators must name at least one operator"),
        "{e}"
    );
    cfg.allowed_operators = Some(vec![Op::Add, Op::Mul, Op::Add]);
    let e = derive(&cfg, &rec.samples(), &meta, &|_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("allowed_operators names `add` twice"), "{e}");
}
