//! `DeriveConfig::structure`: the structure search on return of the front's small levels.
//! A searched level keeps its number of terms, its numbers are what they say (re-measured
//! here), it ships only when it beats the level on the refinement check episodes, only
//! levels smaller than the one the pick would ship are searched, and the result is the
//! same for any thread count.

mod common;

use efs_core::efs::derive::{DeriveConfig, Derived, LevelChoice, Simplification, derive};
use efs_core::efs::evaluator::{Episodes, SeedPlan};
use efs_core::efs::front::{self, FrontLevel};
use efs_core::efs::refine::RefineParams;
use efs_core::efs::structure::StructureParams;
use efs_core::policy::{ValidPolicy, load_policy};
use efs_core::printed::{self, Digits};

fn config() -> DeriveConfig {
    let mut cfg = DeriveConfig::paper(Some("acrobot"), 5);
    cfg.opsearch = None;
    cfg.efs.generations = 6;
    cfg.seeds = SeedPlan {
        validation: Episodes::new(1_000_000, 20),
        refine: Episodes::new(4_000_000, 20),
        refine_check: Episodes::new(5_000_000, 20),
        pick: Episodes::new(6_000_000, 30),
        ..SeedPlan::protocol(10)
    };
    cfg.refine = Some(RefineParams {
        evaluations: 200,
        digits: Some(Digits::DEFAULT),
        ..RefineParams::default()
    });
    cfg.held_out = true;
    cfg.seeds.held_out.count = 30;
    cfg.level_choice = LevelChoice::Validation;
    cfg.simplification = Simplification::Stepwise;
    cfg.structure = StructureParams {
        structures: 8,
        max_terms: 8,
        episodes: 10,
        evaluations: 16,
        digits: Some(Digits::DEFAULT),
        ..StructureParams::default()
    };
    cfg
}

fn run(cfg: &DeriveConfig, threads: usize) -> Derived {
    // A weak rule teacher leaves room for the search.
    let (rec, meta) = common::acrobot_behaviour(8);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| derive(cfg, &rec.samples(), &meta, &|_| {}))
        .expect("derives")
}

/// The level's policy before the structure search: refined where the refinement was kept.
fn start<'a>(d: &'a Derived, f: &'a FrontLevel) -> &'a ValidPolicy {
    match &f.refinement {
        Some(r) if r.kept => &r.policy,
        _ => &d.levels[f.k].fitted.policy,
    }
}

#[test]
fn searched_levels_keep_their_terms_and_their_numbers_are_what_they_say() {
    let cfg = config();
    let d = run(&cfg, 2);
    let ev = cfg.evaluator().unwrap().unwrap();
    let scoring = Episodes::new(cfg.seeds.refine.first, 10);
    let mut searched = 0;
    let mut kept = 0;
    for f in &d.front {
        let Some(s) = &f.structure else { continue };
        searched += 1;
        let before = start(&d, f);
        if let Some(r) = f.refinement.as_ref().filter(|r| r.kept) {
            let printed = printed::print(&r.policy, Digits::DEFAULT).policy;
            assert_eq!(printed.digest(), r.policy.digest(), "level {}", f.k);
        }
        assert_eq!(
            front::terms_and_nodes(&s.policy).0,
            front::terms_and_nodes(before).0,
            "level {}: the number of terms never changes",
            f.k
        );
        assert!(front::terms_and_nodes(before).0 <= 8);
        // Acrobot has no best possible return to stop at: every mutation is tried.
        assert_eq!(s.tried, 8);
        assert_eq!(s.train.0, ev.mean_return(before, scoring).unwrap());
        assert_eq!(
            s.check.0,
            ev.mean_return(before, cfg.seeds.refine_check).unwrap()
        );
        if s.accepted > 0 {
            // Its numbers are stored at 4 digits: the printed formula is the policy.
            let printed = printed::print(&s.policy, Digits::DEFAULT).policy;
            assert_eq!(printed.digest(), s.policy.digest(), "level {}", f.k);
            assert_eq!(s.train.1, ev.mean_return(&s.policy, scoring).unwrap());
            assert_eq!(
                s.check.1,
                ev.mean_return(&s.policy, cfg.seeds.refine_check).unwrap()
            );
        } else {
            assert_eq!(s.policy.digest(), before.digest());
        }
        assert_eq!(s.kept, s.accepted > 0 && s.check.1 > s.check.0);
        assert_eq!(f.is_restructured(), s.kept);
        if s.kept {
            kept += 1;
            // The front's policy is the searched one, and its returns are its own.
            let p = f.policy(&d.levels[f.k].fitted.policy);
            assert_eq!(p.digest(), s.policy.digest());
            let r = f.returns();
            assert_eq!(
                r.evaluation,
                Some(ev.mean_return(p, cfg.seeds.evaluation).unwrap())
            );
            assert_eq!(
                r.held_out,
                Some(ev.mean_return(p, cfg.seeds.held_out).unwrap())
            );
            let pick = ev.rollout(&|o: &[f64]| p.act(o), cfg.seeds.pick).unwrap();
            assert_eq!(r.pick, pick.returns);
        }
    }
    assert!(searched > 0, "no level was searched");
    assert!(kept > 0, "no searched structure was kept");
    // Only levels smaller than the one the pick ships without the search are searched.
    let mut off = cfg.clone();
    off.structure.structures = 0;
    let d0 = run(&off, 2);
    assert!(d0.front.iter().all(|f| f.structure.is_none()));
    let bound = front::size(d0.policy());
    for f in &d.front {
        let before = start(&d, f);
        assert_eq!(
            f.structure.is_some(),
            front::size(before) < bound && front::terms_and_nodes(before).0 > 0,
            "level {}",
            f.k
        );
    }
}

#[test]
fn the_structure_search_is_the_same_for_one_and_two_threads() {
    let cfg = config();
    let one = run(&cfg, 1);
    let two = run(&cfg, 2);
    assert_eq!(one.policy().digest(), two.policy().digest());
    for (a, b) in one.front.iter().zip(&two.front) {
        assert_eq!(a.structure.is_some(), b.structure.is_some());
        if let (Some(x), Some(y)) = (&a.structure, &b.structure) {
            assert_eq!(x.policy.digest(), y.policy.digest());
            assert_eq!(
                (x.accepted, x.evaluations, x.train, x.check),
                (y.accepted, y.evaluations, y.train, y.check)
            );
        }
        assert_eq!(a.returns(), b.returns());
    }
    assert_eq!(one.pick, two.pick);
}

/// The feature sets of an evolution that made no feature: mutations draw new nodes and
/// observations only.
fn no_evolved_features(observations: usize, actions: usize) -> efs_core::efs::FeatureSets {
    let mut dag = efs_core::dag::Dag::new();
    for k in 0..observations {
        dag.input(k);
    }
    efs_core::efs::FeatureSets {
        dag,
        features: vec![Vec::new(); actions],
        importance: vec![Vec::new(); actions],
    }
}

#[test]
fn a_policy_at_the_best_possible_return_tries_no_structure() {
    // The shipped CartPole policy balances every refinement episode (1001 steps): there is
    // nothing to search for, and the search says it tried nothing.
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../generated/cartpole/policy.json");
    let policy = load_policy(&path).expect("the shipped policy");
    let seeds = SeedPlan {
        refine: Episodes::new(4_000_000, 5),
        refine_check: Episodes::new(5_000_000, 5),
        ..SeedPlan::protocol(10)
    };
    let ev = efs_core::efs::evaluator::Evaluator::new(
        "cartpole",
        &efs_core::efs::derive::protocol_env_options("cartpole"),
        seeds,
    )
    .unwrap();
    let rec = efs_core::efs::Recording {
        columns: vec![vec![0.01, -0.02, 0.03]; 4],
        actions: vec![0, 1, 0],
        episodes: vec![0, 0, 0],
        n_actions: 2,
        commands: None,
    };
    let sets = no_evolved_features(4, 2);
    let params = StructureParams {
        structures: 20,
        episodes: 5,
        ..StructureParams::derive()
    };
    let ops = policy.policy().operators.clone();
    let s = efs_core::efs::structure::search(
        &ev,
        &policy,
        (&rec.samples(), &sets),
        (&ops, 8),
        &params,
        1,
        &|| {},
    )
    .unwrap();
    assert_eq!(s.train.0, 1001.0);
    assert_eq!((s.tried, s.accepted, s.kept), (0, 0, false));
    assert_eq!(s.policy.digest(), policy.digest());
}

#[test]
fn a_flat_generation_ends_a_mutation_without_changing_what_is_accepted() {
    // MountainCar from its shipped policy: many mutations leave the car in the valley on
    // every episode, every candidate scores −200, and the flat stop ends those after one
    // generation. On these seeds no such mutation would have climbed off the plateau, so the
    // search accepts the same mutations and ends at the same policy, for fewer evaluations.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../generated/mountaincar/policy.json");
    let policy = load_policy(&path).expect("the shipped policy");
    let opts = efs_core::efs::derive::protocol_env_options("mountaincar");
    let make = || efs_core::env::make("mountaincar", &opts).expect("registered");
    let rec = efs_core::efs::Recording::record(&make, &|o: &[f64]| policy.act(o), 3, 10_000)
        .expect("recording");
    let seeds = SeedPlan {
        refine: Episodes::new(4_000_000, 10),
        refine_check: Episodes::new(5_000_000, 10),
        ..SeedPlan::protocol(10)
    };
    let ev = efs_core::efs::evaluator::Evaluator::new("mountaincar", &opts, seeds).unwrap();
    let sets = no_evolved_features(2, 3);
    let ops = policy.policy().operators.clone();
    let search = |stop_flat: bool| {
        let params = StructureParams {
            structures: 40,
            episodes: 10,
            evaluations: 30,
            stop_flat,
            ..StructureParams::default()
        };
        efs_core::efs::structure::search(
            &ev,
            &policy,
            (&rec.samples(), &sets),
            (&ops, 8),
            &params,
            7,
            &|| {},
        )
        .unwrap()
    };
    let (flat, full) = (search(true), search(false));
    assert!(full.accepted > 0, "the search accepts something: {full:?}");
    assert_eq!(
        (flat.tried, flat.accepted, flat.train, flat.check, flat.kept),
        (full.tried, full.accepted, full.train, full.check, full.kept)
    );
    assert_eq!(flat.policy.digest(), full.policy.digest());
    assert!(
        flat.flat > 0 && full.flat == 0,
        "{} {}",
        flat.flat,
        full.flat
    );
    assert!(
        flat.evaluations < full.evaluations,
        "{} against {}",
        flat.evaluations,
        full.evaluations
    );
}
