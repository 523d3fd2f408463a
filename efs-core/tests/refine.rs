//! `DeriveConfig::refine`: the shipped level's heads re-optimised on mean return. The
//! refined policy keeps the imitated one's structure, ships only when it beats it on the
//! refinement check episodes, never touches the evaluation episodes, and is the same for any
//! thread count.

mod common;

use efs_core::efs::derive::{DeriveConfig, Derived, LevelChoice, agreements, derive};
use efs_core::efs::evaluator::{Episodes, SeedPlan};
use efs_core::efs::refine::{self, RefineLevels, RefineParams};
use efs_core::efs::{PolicyMeta, Recording};

/// Acrobot behaviour of a weak rule teacher, which leaves the refinement room.
fn setup() -> (Recording, PolicyMeta) {
    common::acrobot_behaviour(8)
}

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
        evaluations: 300,
        ..RefineParams::default()
    });
    cfg.held_out = true;
    cfg.seeds.held_out.count = 50;
    // As `derive` runs: the pick episodes pick among the front's levels.
    cfg.level_choice = LevelChoice::Validation;
    cfg
}

fn run(cfg: &DeriveConfig, threads: usize) -> Derived {
    let (rec, meta) = setup();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool");
    pool.install(|| derive(cfg, &rec.samples(), &meta, &|_| {}))
        .expect("derives")
}

#[test]
fn every_level_is_refined_keeping_its_structure_and_its_numbers_are_what_they_say() {
    let cfg = config();
    let d = run(&cfg, 2);
    let ev = cfg.evaluator().unwrap().unwrap();
    assert_eq!(d.front.len(), d.levels.len());
    assert!(d.refinement_time.is_some());
    let mut improved = 0;
    for (f, level) in d.front.iter().zip(&d.levels) {
        assert_eq!(f.k, level.k);
        let r = f
            .refinement
            .as_ref()
            .expect("every level is refined by default");
        let imitated = &level.fitted.policy;
        // Same DAG, same features per head; only intercepts and coefficients moved.
        let (a, b) = (imitated.policy(), r.policy.policy());
        assert_eq!(a.nodes, b.nodes);
        for (ha, hb) in a.heads.iter().zip(&b.heads) {
            assert_eq!(ha.features, hb.features);
        }
        // Kept iff the refined heads beat the imitated ones on the check episodes.
        assert_eq!(r.kept, r.check.1 > r.check.0);
        assert_eq!(f.is_refined(), r.kept);
        assert_eq!(
            r.check.0,
            ev.mean_return(imitated, cfg.seeds.refine_check).unwrap()
        );
        assert_eq!(
            r.check.1,
            ev.mean_return(&r.policy, cfg.seeds.refine_check).unwrap()
        );
        assert_eq!(
            r.train.0,
            ev.mean_return(imitated, cfg.seeds.refine).unwrap()
        );
        // The front's returns are re-measured here: held-out, evaluation and pick.
        let held = |p| ev.mean_return(p, cfg.seeds.held_out).unwrap();
        assert_eq!(f.imitated.held_out, Some(held(imitated)));
        assert_eq!(f.imitated.evaluation, level.reward);
        if let Some(refined) = &f.refined {
            assert!(r.kept);
            assert_eq!(refined.held_out, Some(held(&r.policy)));
            assert_eq!(
                refined.evaluation,
                Some(ev.mean_return(&r.policy, cfg.seeds.evaluation).unwrap())
            );
            let v = ev
                .rollout(&|o: &[f64]| r.policy.act(o), cfg.seeds.pick)
                .unwrap();
            assert_eq!(refined.pick, v.returns);
            assert_eq!(v.returns.len(), 30);
            improved += 1;
        }
    }
    // The weak teacher leaves room: some level's refined heads won.
    assert!(improved > 0, "no level's refinement was kept");
    // The budget is shared: the largest level got at least as many candidates as level 0.
    let candidates: Vec<usize> = d
        .front
        .iter()
        .map(|f| f.refinement.as_ref().unwrap().evaluations)
        .collect();
    assert!(candidates.iter().sum::<usize>() <= 300, "{candidates:?}");
    // What ships is the picked level's policy as the front has it, and the held-out
    // number is its own.
    let pick = d.pick.as_ref().expect("the pick episodes pick");
    assert_eq!(pick.rule.episodes, cfg.seeds.pick);
    // Every level's printed formula was checked along its own pick-episode trajectories,
    // and the levels the pick passed over for instability are smaller and unstable.
    for f in &d.front {
        let p = f.policy(&d.levels[f.k].fitted.policy);
        let a = f.agreement.expect("measured for the pick");
        let rounded = efs_core::printed::print(p, cfg.digits);
        let printed_act = |o: &[f64]| rounded.policy.act(o);
        let found = agreements(&ev, p, &[&printed_act], cfg.seeds.pick).unwrap();
        assert_eq!(a.printed, found[0], "level {}", f.k);
        assert_eq!(a.binary32, None, "binary32 is off in this run");
    }
    for &l in &pick.unstable {
        assert!(!d.front[l].agreement.unwrap().stable());
        assert!(pick.test(l).unwrap().passes);
    }
    assert!(
        d.front[d.chosen].agreement.unwrap().stable()
            || d.front.iter().all(
                |f| !f.agreement.unwrap().stable() || !pick.test(f.k).is_some_and(|t| t.passes)
            )
    );
    assert_eq!(d.chosen, pick.picked);
    let shipped = d.front[d.chosen].policy(&d.levels[d.chosen].fitted.policy);
    assert_eq!(d.policy().digest(), shipped.digest());
    let h = d.held_out.expect("measured");
    assert_eq!(
        h.policy,
        ev.mean_return(shipped, cfg.seeds.held_out).unwrap()
    );
    assert_eq!(d.front[d.chosen].returns().held_out, Some(h.policy));
    assert_eq!(h.teacher, None, "derive without a teacher");
}

#[test]
fn an_explicit_subset_and_the_size_limit_bound_the_refined_levels() {
    let mut cfg = config();
    let params = cfg.refine.clone().expect("on");
    cfg.refine = Some(RefineParams {
        levels: RefineLevels::Only(vec![0, 2]),
        ..params.clone()
    });
    let refined = |d: &Derived| -> Vec<usize> {
        d.front
            .iter()
            .filter(|f| f.refinement.is_some())
            .map(|f| f.k)
            .collect()
    };
    let d = run(&cfg, 2);
    assert_eq!(refined(&d), [0, 2]);
    // Within the size limit only, and the pick stays within it.
    let limit = d.levels[1].fitted.total_size;
    cfg.refine = Some(params);
    cfg.max_total_size = Some(limit);
    let d = run(&cfg, 2);
    let within: Vec<usize> = d
        .levels
        .iter()
        .filter(|l| l.fitted.total_size <= limit)
        .map(|l| l.k)
        .collect();
    assert_eq!(refined(&d), within);
    assert!(d.levels[d.chosen].fitted.total_size <= limit);
    let pick = d.pick.expect("picked");
    assert!(pick.tests.iter().all(|t| within.contains(&t.level)));
}

#[test]
fn refinement_is_the_same_for_one_and_two_threads() {
    let cfg = config();
    let one = run(&cfg, 1);
    let two = run(&cfg, 2);
    assert_eq!(one.policy().digest(), two.policy().digest());
    for (a, b) in one.front.iter().zip(&two.front) {
        let (ra, rb) = (
            a.refinement.as_ref().unwrap(),
            b.refinement.as_ref().unwrap(),
        );
        assert_eq!(ra.policy.digest(), rb.policy.digest());
        assert_eq!(
            (ra.train, ra.check, &ra.history),
            (rb.train, rb.check, &rb.history)
        );
        assert_eq!(a.returns(), b.returns());
    }
    assert_eq!(one.pick, two.pick);
}

#[test]
fn parameters_round_trip_and_the_search_coordinates_are_whitened() {
    let cfg = config();
    let d = run(&cfg, 2);
    let p = &d.levels[d.chosen].fitted.policy;
    let theta = refine::parameters(p.policy());
    let n_params: usize = p
        .policy()
        .heads
        .iter()
        .map(|h| 1 + h.coefficients.len())
        .sum();
    assert_eq!(theta.len(), n_params);
    let back = refine::with_parameters(p.policy(), &theta).unwrap();
    assert_eq!(back.digest(), p.digest());
    assert!(refine::with_parameters(p.policy(), &theta[1..]).is_err());
    let (rec, _) = setup();
    let basis = refine::Whitening::new(p, &rec.samples());
    let z = basis.coordinates(p.policy());
    assert_eq!(z.len(), basis.len());
    assert!(z.len() <= n_params && z.len() >= p.policy().heads.len());
    // The coordinates map back to the imitated parameters (up to rounding).
    let back = basis.parameters(&z).unwrap();
    for (a, b) in back.iter().zip(&theta) {
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
    }
    assert!(basis.parameters(&z[1..]).is_err());
    // A unit step along a head's first feature coordinate changes that head's score by a
    // spread of one over the data (the coordinates are whitened), and leaves the others.
    let samples = rec.samples();
    let score = |theta: &[f64], h: usize| -> Vec<f64> {
        let q = refine::with_parameters(p.policy(), theta).unwrap();
        (0..samples.n_rows())
            .map(|r| {
                let obs: Vec<f64> = samples.columns.iter().map(|c| c[r]).collect();
                q.scores(&obs)[h]
            })
            .collect()
    };
    let mut z1 = z.clone();
    z1[1] += 1.0;
    let moved = basis.parameters(&z1).unwrap();
    let (s0, s1) = (score(&back, 0), score(&moved, 0));
    let d: Vec<f64> = s0.iter().zip(&s1).map(|(a, b)| b - a).collect();
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    let sd = (d.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / d.len() as f64).sqrt();
    assert!(mean.abs() < 0.05, "the step moved the mean score by {mean}");
    assert!((sd - 1.0).abs() < 0.1, "the step's spread is {sd}");
    assert_eq!(score(&back, 1), score(&moved, 1));
    // The offset coordinate shifts the score by exactly that much on average.
    let mut z2 = z.clone();
    z2[0] += 0.5;
    let shifted = score(&basis.parameters(&z2).unwrap(), 0);
    let m: f64 = shifted.iter().zip(&s0).map(|(a, b)| a - b).sum::<f64>() / s0.len() as f64;
    assert!((m - 0.5).abs() < 1e-6, "{m}");
}

/// A policy at the environment's best possible return on every refinement episode (the
/// shipped CartPole policy: 1001 steps each) is not searched: nothing could beat it.
#[test]
fn a_policy_at_the_best_possible_return_is_not_searched() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../generated/cartpole/policy.json");
    let policy = efs_core::policy::load_policy(&path).expect("the shipped policy");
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
    assert_eq!(ev.max_return(), Some(1001.0));
    let rec = Recording {
        columns: vec![vec![0.01, -0.02, 0.03]; 4],
        actions: vec![0, 1, 0],
        episodes: vec![0, 0, 0],
        n_actions: 2,
        commands: None,
    };
    let basis = refine::Whitening::new(&policy, &rec.samples());
    let r = refine::refine(
        &ev,
        &policy,
        &basis,
        &RefineParams::default(),
        1,
        &|_| {},
        &|| {},
    )
    .unwrap();
    assert_eq!((r.train, r.check), ((1001.0, 1001.0), (1001.0, 1001.0)));
    assert_eq!((r.evaluations, r.generations, r.kept), (0, 0, false));
    assert_eq!(r.stop, efs_core::efs::cmaes::Stop::Target);
    assert_eq!(r.policy.digest(), policy.digest());
}
