//! The updated least-squares fits of EFS (`efs_core::efs::updating`) against the exact ones,
//! on the behaviour data of the four shipped teachers (what `derive` evolves on: 100
//! episodes from seed 10 000, recorded here by `collect`).
//!
//! - Every head's evolution with updated fits chooses what the exact fits choose: the same
//!   generation, the same features with the same importance, and train and held-out errors
//!   within [`ERRORS`] (on the scale of the target's variance), generation by generation.
//! - The factorisation, taken through the evolved features of the data (joins and removals
//!   as a population's), gives `lstsq`'s coefficients within [`COEFFICIENTS`] relative whenever it
//!   answers (and it answers most fits).

mod common;

use efs_core::efs::stats::lstsq;
use efs_core::efs::updating::UpdatingFit;
use efs_core::efs::{EfsParams, Recording, Refits, Split, evolve_with, job_rng};
use efs_core::env::EnvOptions;
use efs_core::env::source::EnvSource as _;

const ENVS: [&str; 4] = ["cartpole", "acrobot", "mountaincar", "industrial-benchmark"];

/// The shipped teacher's behaviour data of `env`, as `derive` records it.
fn behaviour(env: &str, tag: &str) -> Recording {
    let dir = common::temp(tag, env);
    let path = dir.join("data.csv");
    let teacher = common::root().join("generated/teachers").join(env);
    common::ok(&common::run(&[
        "collect",
        "--env",
        env,
        "--teacher",
        teacher.to_str().expect("utf-8 path"),
        "-o",
        path.to_str().expect("utf-8 path"),
    ]));
    let source =
        efs_core::env::source::native(env, &EnvOptions::default()).expect("a native environment");
    let ds = efs_core::dataset::read_env_dataset(&path, source.spec(), None)
        .expect("collect's dataset reads back");
    std::fs::remove_dir_all(&dir).ok();
    ds.recording(source.spec())
}

/// How far apart an updated and an exact fit's coefficients may be, relative. Both are
/// backward stable: they differ by about `cond · ε`, which on these designs (features of
/// features) reaches 4.1e-12 (Acrobot). What ships is refitted exactly either way.
const COEFFICIENTS: f64 = 1e-11;

/// How far apart the generations' train and held-out errors may be, on the scale of the
/// target's variance: 4.2e-11 measured (the Industrial Benchmark's 100 000 rows).
const ERRORS: f64 = 1e-9;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= COEFFICIENTS * b.abs().max(f64::MIN_POSITIVE)
}

fn relative(a: &[f64], b: &[f64]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    let den: f64 = b.iter().map(|y| y * y).sum();
    if den == 0.0 {
        num.sqrt()
    } else {
        (num / den).sqrt()
    }
}

#[test]
fn updated_fits_choose_what_exact_fits_choose_on_the_shipped_data() {
    let params = EfsParams::default().check().expect("defaults");
    for env in ENVS {
        let rec = behaviour(env, "updating-choice");
        let data = rec.samples();
        let split = Split::new(&data, params.holdout_fraction, 1);
        let (mut updated_fits, mut all_fits, mut worst) = (0, 0, 0.0f64);
        for a in 0..data.n_actions {
            let run =
                |refits| evolve_with(&split, a, &params, &mut job_rng(1, a as u64 + 1), refits);
            let (fast, counts) = run(Refits::Updated);
            let (exact, _) = run(Refits::Exact);
            updated_fits += counts.updated;
            all_fits += counts.updated + counts.exact;
            let head = format!("{env} head {a}");
            assert_eq!(fast.best_generation, exact.best_generation, "{head}");
            assert_eq!(fast.features, exact.features, "{head}");
            assert_eq!(fast.importance, exact.importance, "{head}");
            assert_eq!(fast.dag, exact.dag, "{head}");
            // Errors are compared on the scale of the target's variance: a head fitted almost
            // exactly has errors near 0, where a relative comparison would measure rounding.
            let scale = exact.holdout_mse[0].max(exact.train_mse[0]);
            let near = |x: f64, y: f64| (x - y).abs() <= ERRORS * y.abs().max(scale);
            for (g, (x, y)) in fast.holdout_mse.iter().zip(&exact.holdout_mse).enumerate() {
                assert!(
                    near(*x, *y),
                    "{head} generation {g}: held-out {x:e} against {y:e}"
                );
                worst = worst.max((x - y).abs() / y.abs().max(scale));
            }
            for (g, (x, y)) in fast.train_mse.iter().zip(&exact.train_mse).enumerate() {
                assert!(
                    near(*x, *y),
                    "{head} generation {g}: train {x:e} against {y:e}"
                );
            }
            assert!(counts.updated > 0, "{head}: {counts:?}");
        }
        eprintln!(
            "{env}: {updated_fits} of {all_fits} generation fits updated, held-out errors at \
             most {worst:e} apart"
        );
        // Every head had at least one fit updated (above); MountainCar's nearly collinear
        // features send most of its fits to the exact path.
        assert!(updated_fits > 0 && updated_fits <= all_fits, "{env}");
    }
}

#[test]
fn updated_coefficients_are_lstsqs_on_the_shipped_data() {
    let params = EfsParams::default().check().expect("defaults");
    for env in ENVS {
        let rec = behaviour(env, "updating-coefficients");
        let data = rec.samples();
        let split = Split::new(&data, params.holdout_fraction, 1);
        // The head whose target varies most (a teacher may never choose some action).
        let spread = |t: &Vec<f64>| {
            let m = t.iter().sum::<f64>() / t.len() as f64;
            t.iter().map(|v| (v - m) * (v - m)).sum::<f64>()
        };
        let y = split
            .train_targets
            .iter()
            .max_by(|a, b| spread(a).total_cmp(&spread(b)))
            .expect("at least one head");
        // Real feature columns: the evolved features of every head, on the training rows.
        let mut pool: Vec<Vec<f64>> = split.train.clone();
        for a in 0..data.n_actions {
            let (r, _) = evolve_with(&split, a, &params, &mut job_rng(1, 7), Refits::Exact);
            let inputs: Vec<&[f64]> = split.train.iter().map(Vec::as_slice).collect();
            let mut batch = efs_core::eval::Batch::new(y.len());
            batch.extend(&r.dag, &inputs, None).expect("a fresh batch");
            for &id in &r.features {
                pool.push(batch.column(id).expect("every node evaluated").to_vec());
            }
        }
        let n_obs = split.train.len();
        let mut fit = UpdatingFit::<usize>::new(y);
        let mut members: Vec<usize> = Vec::new();
        let mut state = 3u64;
        let mut below = |m: usize| {
            state = efs_core::seeds::splitmix(state);
            (state % m as u64) as usize
        };
        let (mut answered, mut worst) = (0, 0.0f64);
        for step in 0..60 {
            // A population's change: a member or two leave, a candidate or two join.
            for _ in 0..below(3) {
                if !members.is_empty() {
                    members.remove(below(members.len()));
                }
            }
            for _ in 0..1 + below(2) {
                let k = n_obs + below(pool.len() - n_obs);
                if members.len() < 10 && !members.contains(&k) {
                    members.insert(below(members.len() + 1), k);
                }
            }
            let ids: Vec<usize> = (0..n_obs).chain(members.iter().copied()).collect();
            let keyed: Vec<(usize, &[f64])> =
                ids.iter().map(|&k| (k, pool[k].as_slice())).collect();
            fit.set_columns(&keyed);
            let before = fit.counts.updated;
            let got = fit.fit(&keyed);
            let cols: Vec<&[f64]> = keyed.iter().map(|c| c.1).collect();
            let want = lstsq(&cols, y);
            if fit.counts.updated > before && got.rank < cols.len() + 1 {
                // A dependent column (the heads share features): lstsq may drop another copy
                // of it, so the fitted values are compared.
                answered += 1;
                let fitted = |f: &efs_core::efs::stats::Fit| -> Vec<f64> {
                    (0..y.len())
                        .map(|i| {
                            f.intercept
                                + cols
                                    .iter()
                                    .zip(&f.coefficients)
                                    .map(|(c, b)| b * c[i])
                                    .sum::<f64>()
                        })
                        .collect()
                };
                let e = relative(&fitted(&got), &fitted(&want));
                worst = worst.max(e);
                assert_eq!(got.rank, want.rank, "{env} step {step}");
                assert!(
                    e <= COEFFICIENTS,
                    "{env} step {step}: fitted values {e:e} apart"
                );
            } else if fit.counts.updated > before {
                answered += 1;
                let flat = |f: &efs_core::efs::stats::Fit| -> Vec<f64> {
                    std::iter::once(f.intercept)
                        .chain(f.coefficients.iter().copied())
                        .collect()
                };
                let e = relative(&flat(&got), &flat(&want));
                worst = worst.max(e);
                assert!(
                    e <= COEFFICIENTS,
                    "{env} step {step}: coefficients {e:e} apart"
                );
                assert!(close(got.rss, want.rss), "{env} step {step}: rss");
            } else {
                assert_eq!(got, want, "{env} step {step}: the exact fit");
            }
        }
        eprintln!("{env}: {answered} of 60 fits updated, worst relative difference {worst:e}");
        assert!(
            answered >= 30,
            "{env}: only {answered} of 60 fits were updated"
        );
    }
}
