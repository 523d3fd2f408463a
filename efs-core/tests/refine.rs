//! `DeriveConfig::refine`: the shipped level's heads re-optimised on mean return. The
//! refined policy keeps the imitated one's structure, ships only when it beats it on the
//! refinement check episodes, never touches the evaluation episodes, and is the same for any
//! thread count.

mod common;

use efs_core::efs::derive::{DeriveConfig, Derived, derive};
use efs_core::efs::evaluator::{Episodes, SeedPlan};
use efs_core::efs::refine::{self, RefineParams};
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
        ..SeedPlan::protocol(10)
    };
    cfg.refine = Some(RefineParams {
        evaluations: 300,
        ..RefineParams::default()
    });
    cfg.held_out = true;
    cfg.seeds.held_out.count = 50;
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
fn refinement_keeps_the_structure_and_ships_only_what_the_check_prefers() {
    let cfg = config();
    let d = run(&cfg, 2);
    let r = d.refinement.as_ref().expect("refined");
    // The chosen level is refined first, then the largest level (if larger); the refined
    // one best on the check episodes is the result.
    let first = r.tried[0];
    let largest = d.levels.iter().map(|l| l.fitted.total_size).max().unwrap();
    let sizes: Vec<u64> = r.tried.iter().map(|t| t.total_size).collect();
    if first.total_size < largest {
        assert_eq!(sizes, [first.total_size, largest], "{:?}", r.tried);
    } else {
        assert_eq!(sizes, [largest]);
    }
    let winner = r.tried.iter().find(|t| t.k == r.level).expect("tried");
    assert_eq!(winner.check, r.search.check);
    assert!(r.tried.iter().all(|t| t.check.1 <= r.search.check.1));
    let imitated = &d.levels[r.level].fitted.policy;
    // Same DAG, same features per head; only intercepts and coefficients moved.
    let (a, b) = (imitated.policy(), r.search.policy.policy());
    assert_eq!(a.nodes, b.nodes);
    for (ha, hb) in a.heads.iter().zip(&b.heads) {
        assert_eq!(ha.features, hb.features);
    }
    assert!(
        r.search.evaluations <= 300 && r.search.generations > 0,
        "{r:?}"
    );
    // Kept iff it beats the chosen level's imitated heads; then its level ships.
    assert_eq!(r.kept, r.search.check.1 > first.check.0);
    assert_eq!(d.chosen, if r.kept { r.level } else { first.k });
    // The numbers are what they say: re-measured here.
    let ev = cfg.evaluator().unwrap().unwrap();
    assert_eq!(
        r.search.check.0,
        ev.mean_return(imitated, cfg.seeds.refine_check).unwrap()
    );
    assert_eq!(
        r.search.check.1,
        ev.mean_return(&r.search.policy, cfg.seeds.refine_check)
            .unwrap()
    );
    assert_eq!(
        r.search.train.0,
        ev.mean_return(imitated, cfg.seeds.refine).unwrap()
    );
    assert_eq!(
        r.reward,
        ev.mean_return(&r.search.policy, cfg.seeds.evaluation)
            .unwrap()
    );
    // The weak teacher leaves room: the search finds better heads on its own episodes
    // (its best candidate; what ships may be its mean, if the check prefers that).
    let best = r
        .search
        .history
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(best > r.search.train.0, "{best} vs {:?}", r.search.train);
    // What ships, and what the held-out episodes measured.
    let shipped = if r.kept {
        &r.search.policy
    } else {
        &d.levels[first.k].fitted.policy
    };
    assert_eq!(d.policy().digest(), shipped.digest());
    let h = d.held_out.expect("measured");
    assert_eq!(
        h.policy,
        ev.mean_return(shipped, cfg.seeds.held_out).unwrap()
    );
    assert_eq!(h.teacher, None, "derive without a teacher");
}

#[test]
fn more_refined_levels_are_the_larger_ones_largest_first_within_the_size_limit() {
    let mut cfg = config();
    let d = run(&cfg, 2);
    let chosen = d.refinement.as_ref().expect("refined").tried[0];
    let mut larger: Vec<(u64, usize)> = d
        .levels
        .iter()
        .filter(|l| l.fitted.total_size > chosen.total_size)
        .map(|l| (l.fitted.total_size, l.k))
        .collect();
    larger.sort_by_key(|&(size, k)| (std::cmp::Reverse(size), k));
    assert!(
        larger.len() >= 2,
        "the test needs two larger levels: {larger:?}"
    );
    let tried = |cfg: &DeriveConfig| -> Vec<usize> {
        run(cfg, 2)
            .refinement
            .expect("refined")
            .tried
            .iter()
            .map(|t| t.k)
            .collect()
    };
    let params = cfg.refine.clone().expect("on");
    cfg.refine = Some(RefineParams {
        levels: 1,
        ..params.clone()
    });
    assert_eq!(tried(&cfg), [chosen.k]);
    cfg.refine = Some(RefineParams {
        levels: 3,
        ..params.clone()
    });
    assert_eq!(tried(&cfg), [chosen.k, larger[0].1, larger[1].1]);
    // The size limit bounds the larger levels too (the chosen level fits it, as derive
    // chose it within the same limit).
    cfg.max_total_size = Some(larger[1].0);
    let d = run(&cfg, 2);
    let r = d.refinement.expect("refined");
    assert!(
        r.tried.iter().all(|t| t.total_size <= larger[1].0),
        "{:?}",
        r.tried
    );
    assert_eq!(
        r.tried.len(),
        r.tried
            .iter()
            .map(|t| t.k)
            .collect::<std::collections::BTreeSet<_>>()
            .len()
    );
}

#[test]
fn refinement_is_the_same_for_one_and_two_threads() {
    let cfg = config();
    let one = run(&cfg, 1);
    let two = run(&cfg, 2);
    let (r1, r2) = (one.refinement.unwrap(), two.refinement.unwrap());
    assert_eq!(r1.search.policy.digest(), r2.search.policy.digest());
    assert_eq!(
        (r1.search.train, r1.search.check, r1.search.history),
        (r2.search.train, r2.search.check, r2.search.history)
    );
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
