//! EFS end to end on small behaviour datasets: determinism, learning a non-linear rule, and
//! degenerate data.

use efs_core::efs::{EfsError, EfsParams, PolicyMeta, Recording, Samples, evolve_all, fit_policy};
use efs_core::env::{self, EnvOptions};
use efs_core::ops::Op;

fn meta(env: &str, obs: &[&str], actions: &[&str], ops: &[Op]) -> PolicyMeta {
    PolicyMeta {
        env: env.into(),
        observations: obs.iter().map(|s| s.to_string()).collect(),
        actions: actions.iter().map(|s| s.to_string()).collect(),
        operators: ops.to_vec(),
        provenance: Default::default(),
    }
}

fn cartpole_recording(teacher: &(dyn Fn(&[f64]) -> usize + Sync), episodes: usize) -> Recording {
    let make = || env::make("cartpole", &EnvOptions::default()).unwrap();
    Recording::record(&make, teacher, episodes, 1000).unwrap()
}

/// A teacher with a curved decision boundary.
fn curved(o: &[f64]) -> usize {
    usize::from(o[3] + 0.5 * o[2] > 0.3 * o[1] * o[1] - 0.05)
}

fn accuracy(p: &efs_core::policy::ValidPolicy, rec: &Recording) -> f64 {
    let mut hits = 0;
    for i in 0..rec.actions.len() {
        let obs: Vec<f64> = rec.columns.iter().map(|c| c[i]).collect();
        hits += usize::from(p.act(&obs) as u32 == rec.actions[i]);
    }
    hits as f64 / rec.actions.len() as f64
}

#[test]
fn same_seed_same_bytes_for_any_thread_count() {
    let rec = cartpole_recording(&curved, 12);
    let params = EfsParams {
        generations: 12,
        ..EfsParams::default()
    }
    .check()
    .unwrap();
    let m = meta(
        "cartpole",
        &["x", "x_dot", "theta", "theta_dot"],
        &["push_left", "push_right"],
        &params.operators,
    );
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let evo = evolve_all(&rec.samples(), &params, 7).unwrap();
            fit_policy(&evo.sets, &rec.samples(), &m, None)
                .unwrap()
                .policy
                .to_json()
        })
    };
    let one = run(1);
    assert_eq!(one, run(2));
    let other_seed = {
        let evo = evolve_all(&rec.samples(), &params, 8).unwrap();
        fit_policy(&evo.sets, &rec.samples(), &m, None)
            .unwrap()
            .policy
            .to_json()
    };
    assert_ne!(one, other_seed, "the seed matters");
}

#[test]
fn evolved_features_beat_the_linear_model_on_a_curved_rule() {
    let rec = cartpole_recording(&curved, 40);
    let ops = [Op::Add, Op::Sub, Op::Mul, Op::Square, Op::Abs];
    let params = EfsParams {
        generations: 30,
        operators: ops.to_vec(),
        ..EfsParams::default()
    }
    .check()
    .unwrap();
    let m = meta(
        "cartpole",
        &["x", "x_dot", "theta", "theta_dot"],
        &["push_left", "push_right"],
        &ops,
    );
    let evo = evolve_all(&rec.samples(), &params, 3).unwrap();
    let linear = fit_policy(&evo.sets, &rec.samples(), &m, Some(0)).unwrap();
    let full = fit_policy(&evo.sets, &rec.samples(), &m, None).unwrap();
    assert!(
        full.mse < linear.mse,
        "imitation error {} vs linear {}",
        full.mse,
        linear.mse
    );
    let (acc_lin, acc_full) = (accuracy(&linear.policy, &rec), accuracy(&full.policy, &rec));
    assert!(
        acc_full > acc_lin + 0.01,
        "accuracy {acc_full} vs linear {acc_lin}"
    );
    // The held-out error of the chosen generation is the lowest seen.
    for r in &evo.regressors {
        let best = r.holdout_mse[r.best_generation];
        assert!(r.holdout_mse.iter().all(|&h| h >= best));
        assert!(r.features.len() <= 10);
        for &f in &r.features {
            assert!(r.dag.size(f) <= 8);
        }
    }
}

fn synthetic(n: usize) -> (Vec<Vec<f64>>, Vec<u32>, Vec<u32>) {
    let x: Vec<f64> = (0..n)
        .map(|i| ((i * 37) % 101) as f64 / 50.0 - 1.0)
        .collect();
    let actions = x.iter().map(|&v| u32::from(v * v > 0.25)).collect();
    let episodes = (0..n).map(|i| (i / 20) as u32).collect();
    (vec![x, vec![5.0; n]], actions, episodes)
}

#[test]
fn constant_column_and_single_action() {
    let (cols, actions, episodes) = synthetic(400);
    let params = EfsParams {
        generations: 10,
        ..EfsParams::default()
    }
    .check()
    .unwrap();
    let m = meta("none", &["a", "b"], &["no", "yes"], &params.operators);
    let data = Samples {
        columns: &cols,
        actions: &actions,
        episodes: &episodes,
        n_actions: 2,
        commands: None,
    };
    let evo = evolve_all(&data, &params, 1).unwrap();
    let fitted = fit_policy(&evo.sets, &data, &m, None).unwrap();
    // The constant column is collinear with the intercept: it never gets a coefficient.
    for head in fitted.policy.heads() {
        assert!(
            head.iter().all(|&(id, _)| id.index() != 1),
            "constant input in a head"
        );
    }
    assert!(
        fitted.mse < 0.05,
        "x² > 0.25 is easy with square: mse {}",
        fitted.mse
    );
    // All rows show action 0: the model predicts it everywhere.
    let zeros = vec![0u32; actions.len()];
    let data = Samples {
        actions: &zeros,
        ..data
    };
    let evo = evolve_all(&data, &params, 1).unwrap();
    let fitted = fit_policy(&evo.sets, &data, &m, None).unwrap();
    assert_eq!(fitted.policy.act(&[0.3, 5.0]), 0);
    let s = fitted.policy.scores(&[0.3, 5.0]);
    assert!((s[0] - 1.0).abs() < 1e-12 && s[1].abs() < 1e-12, "{s:?}");
}

#[test]
fn unusable_data_is_refused() {
    let (mut cols, actions, episodes) = synthetic(100);
    let params = EfsParams::default().check().unwrap();
    cols[0][17] = f64::NAN;
    let data = Samples {
        columns: &cols,
        actions: &actions,
        episodes: &episodes,
        n_actions: 2,
        commands: None,
    };
    assert_eq!(
        evolve_all(&data, &params, 1).unwrap_err(),
        EfsError::Data("observation 0 is not finite at row 17".into())
    );
    cols[0][17] = 0.0;
    let data = Samples {
        columns: &cols,
        actions: &actions,
        episodes: &episodes,
        n_actions: 1,
        commands: None,
    };
    assert!(
        evolve_all(&data, &params, 1)
            .unwrap_err()
            .to_string()
            .contains("action 1 out of range")
    );
    let bad = EfsParams {
        holdout_fraction: 1.0,
        ..EfsParams::default()
    };
    assert!(
        bad.check()
            .unwrap_err()
            .to_string()
            .contains("holdout_fraction")
    );
    let bad = EfsParams {
        operators: vec![],
        ..EfsParams::default()
    };
    assert!(
        bad.check()
            .unwrap_err()
            .to_string()
            .contains("operator set is empty")
    );
}

#[test]
fn relabelled_recordings_follow_the_actor_and_carry_the_labellers_actions() {
    let make = || env::make("cartpole", &EnvOptions::default()).unwrap();
    let actor = |o: &[f64]| usize::from(o[2] > 0.0);
    let labeller = |o: &[f64]| usize::from(o[3] > 0.0);
    let driven = Recording::record(&make, &actor, 3, 77).unwrap();
    let relabelled = Recording::record_labelled(&make, &actor, &labeller, 3, 77).unwrap();
    // The same states, in the same episodes: the actor drove.
    assert_eq!(relabelled.columns, driven.columns);
    assert_eq!(relabelled.episodes, driven.episodes);
    // Every action is the labeller's in that state.
    for (i, &a) in relabelled.actions.iter().enumerate() {
        let obs: Vec<f64> = relabelled.columns.iter().map(|c| c[i]).collect();
        assert_eq!(a as usize, labeller(&obs));
        assert_eq!(driven.actions[i] as usize, actor(&obs));
    }
    assert_ne!(relabelled.actions, driven.actions);
    // Appended rows become new episodes after the last one; truncating undoes it.
    let mut all = driven.clone();
    all.append(&relabelled);
    let n = driven.actions.len();
    assert_eq!(all.actions.len(), 2 * n);
    assert_eq!(&all.actions[n..], &relabelled.actions[..]);
    let shifted: Vec<u32> = relabelled.episodes.iter().map(|e| e + 3).collect();
    assert_eq!(&all.episodes[n..], &shifted[..]);
    all.truncate(n);
    assert_eq!(all, driven);
    assert_eq!(Recording::from_samples(&driven.samples()), driven);
}

/// A pendulum-like teacher: `torque = clip(2 x0 x1 - 0.5 sin(x1), -2, 2)` on uniform
/// observations, 40 episodes of 25 rows.
fn continuous_data() -> (Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<u32>) {
    let mut state = 7u64;
    let mut unit = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let (mut x0, mut x1, mut torque, mut episodes) = (vec![], vec![], vec![], vec![]);
    for i in 0..1000u32 {
        let (a, b) = (unit() * 1.5, unit() * 1.5);
        x0.push(a);
        x1.push(b);
        torque.push((2.0 * a * b - 0.5 * b.sin()).clamp(-2.0, 2.0));
        episodes.push(i / 25);
    }
    (vec![x0, x1], vec![torque], episodes)
}

#[test]
fn continuous_commands_are_regressed_and_clipped_to_their_bounds() {
    use efs_core::efs::Commands;
    use efs_core::policy::{Bound, Form};
    let (cols, commands, episodes) = continuous_data();
    let bounds = [Bound {
        low: -2.0,
        high: 2.0,
    }];
    let params = EfsParams {
        generations: 15,
        operators: vec![Op::Mul, Op::Sin, Op::Add],
        ..EfsParams::default()
    }
    .check()
    .unwrap();
    let m = meta("pendulum", &["a", "b"], &["torque"], &params.operators);
    let data = Samples {
        columns: &cols,
        actions: &[],
        episodes: &episodes,
        n_actions: 1,
        commands: Some(Commands {
            columns: &commands,
            bounds: &bounds,
        }),
    };
    let fit = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let evo = evolve_all(&data, &params, 5).unwrap();
            fit_policy(&evo.sets, &data, &m, None).unwrap()
        })
    };
    let fitted = fit(1);
    assert_eq!(fitted.policy.to_json(), fit(2).policy.to_json());
    let p = &fitted.policy;
    assert_eq!(p.policy().format_version, 2);
    assert_eq!(
        p.form(),
        &Form::Continuous {
            bounds: bounds.to_vec()
        }
    );
    // The variance of the target is about 1; the evolved product brings the error far below.
    assert!(fitted.mse < 0.05, "imitation mse {}", fitted.mse);
    let mut worst = 0.0f64;
    for i in 0..cols[0].len() {
        let c = p.commands(&[cols[0][i], cols[1][i]])[0];
        assert!((-2.0..=2.0).contains(&c));
        worst = worst.max((c - commands[0][i]).abs());
    }
    assert!(worst < 0.6, "largest command error {worst}");
    // A linear model alone (k = 0) is much worse: the product was evolved.
    let evo = evolve_all(&data, &params, 5).unwrap();
    let linear = fit_policy(&evo.sets, &data, &m, Some(0)).unwrap();
    assert!(
        linear.mse > 5.0 * fitted.mse,
        "{} vs {}",
        linear.mse,
        fitted.mse
    );
}

#[test]
fn continuous_data_that_does_not_fit_is_refused() {
    use efs_core::efs::Commands;
    use efs_core::policy::Bound;
    let (cols, mut commands, episodes) = continuous_data();
    let params = EfsParams::default().check().unwrap();
    let bounds = [Bound {
        low: -2.0,
        high: 2.0,
    }];
    commands[0][9] = f64::INFINITY;
    let data = Samples {
        columns: &cols,
        actions: &[],
        episodes: &episodes,
        n_actions: 1,
        commands: Some(Commands {
            columns: &commands,
            bounds: &bounds,
        }),
    };
    assert_eq!(
        evolve_all(&data, &params, 1).unwrap_err(),
        EfsError::Data("command 0 is not finite at row 9".into())
    );
    let data = Samples {
        n_actions: 2,
        ..data
    };
    assert_eq!(
        evolve_all(&data, &params, 1).unwrap_err(),
        EfsError::Data("1 command columns and 1 bounds for 2 action dimensions".into())
    );
}

#[test]
fn the_tree_and_linear_baselines_regress_continuous_commands() {
    use efs_core::baselines::{self, Method};
    use efs_core::efs::Commands;
    use efs_core::policy::Bound;
    let (cols, commands, episodes) = continuous_data();
    let bounds = [Bound {
        low: -2.0,
        high: 2.0,
    }];
    let data = Samples {
        columns: &cols,
        actions: &[],
        episodes: &episodes,
        n_actions: 1,
        commands: Some(Commands {
            columns: &commands,
            bounds: &bounds,
        }),
    };
    let m = meta("pendulum", &["a", "b"], &["torque"], &[]);
    // A fully grown tree reproduces its training targets.
    let tree = baselines::fit(Method::Tree, &data, &m).unwrap();
    assert_eq!(baselines::imitation_mse(tree.as_ref(), &data).unwrap(), 0.0);
    let mut s = [0.0];
    tree.scores_into(&[cols[0][3], cols[1][3]], &mut s);
    assert_eq!(s[0], commands[0][3]);
    // The linear baseline is a continuous policy with the bounds.
    let linear = baselines::fit(Method::Linear, &data, &m).unwrap();
    let p = linear.policy().unwrap();
    assert!(p.is_continuous());
    let mse = baselines::imitation_mse(linear.as_ref(), &data).unwrap();
    assert!(mse > 0.1, "a product is not linear: mse {mse}");
    // KNN votes over actions: refused.
    let e = baselines::fit(Method::Knn, &data, &m)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("continuous commands take the tree or the linear baseline"),
        "{e}"
    );
}
