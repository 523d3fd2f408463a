//! Replays Gymnasium's golden trajectories (tests/reference/golden/classic_control) bit for bit.

use efs_core::env::reference::{ReplayPass, ReplayReport, classic_reference_dir, replay_classic};

/// The golden folder; the tests fail (never skip) without it.
fn reference_dir() -> std::path::PathBuf {
    classic_reference_dir().unwrap_or_else(|e| {
        panic!("the golden files (tests/reference/golden) are required for this test: {e}")
    })
}

fn replay(name: &str) -> ReplayReport {
    let report = replay_classic(reference_dir().join(name)).unwrap();
    println!("{report}");
    report
}

/// Checks the row counts of each pass and that nothing differs.
fn check(report: &ReplayReport, episodes: usize, steps: usize, env_id: &str) {
    assert_eq!(report.env_id, env_id);
    assert_eq!(report.episodes, episodes);
    assert_eq!(report.step_rows, steps);
    let per = report.pass(ReplayPass::PerStep).unwrap();
    let free = report.pass(ReplayPass::FreeRunning).unwrap();
    let seeded = report.pass(ReplayPass::SeededReset).unwrap();
    assert_eq!(per.rows, steps);
    assert_eq!(free.rows, steps + episodes);
    assert_eq!(seeded.rows, episodes);
    let n_state_obs = seeded.columns.len();
    assert_eq!(per.columns.len(), n_state_obs + 3);
    for c in &per.columns {
        assert_eq!(c.compared, steps, "{}", c.column);
    }
    for c in &free.columns[..n_state_obs] {
        assert_eq!(c.compared, steps + episodes, "{}", c.column);
    }
    for c in &seeded.columns {
        assert_eq!(c.compared, episodes, "{}", c.column);
    }
    assert_eq!(free.failed_rows, 0);
    for p in &report.passes {
        for c in &p.columns {
            assert_eq!(c.mismatches, 0, "{} {}: {c:?}", p.pass, c.column);
            assert_eq!((c.max_abs_dev, c.max_rel_dev), (0.0, 0.0));
        }
    }
    assert!(report.is_exact(), "{report}");
}

#[test]
fn cartpole_replays_exactly() {
    let r = replay("cartpole.csv");
    check(&r, 30, 9133, "cartpole");
}

#[test]
fn acrobot_replays_exactly() {
    let r = replay("acrobot.csv");
    check(&r, 30, 6806, "acrobot");
}

#[test]
fn mountaincar_replays_exactly() {
    let r = replay("mountaincar.csv");
    check(&r, 32, 4863, "mountaincar");
}

/// A second, independent path: the registry and the plain `Env` trait (`reset(Some(seed))`
/// and `reset(None)` instead of the replay module's generator injection), free-running every
/// episode with the recorded actions and comparing observations, rewards and
/// both flags. Returns (episodes, continuing episodes, custom-bounds episodes, steps) checked.
fn trait_replay(name: &str, id: &str) -> (usize, usize, usize, usize) {
    use efs_core::env::{Env, EnvOptions, make};
    let text = std::fs::read_to_string(reference_dir().join(name)).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let obs_cols: Vec<usize> = (0..)
        .map_while(|k| header.iter().position(|h| *h == format!("obs{k}")))
        .collect();
    let (c_step, c_seed, c_lo, c_hi) = (
        col("step"),
        col("reset_seed"),
        col("reset_low"),
        col("reset_high"),
    );
    let (c_max, c_var, c_act) = (col("max_episode_steps"), col("variant"), col("action"));
    let (c_rew, c_term, c_trunc) = (col("reward"), col("terminated"), col("truncated"));
    let mut env: Option<Box<dyn Env>> = None;
    let mut obs = vec![0.0; obs_cols.len()];
    // The last explicit seed and the number of resets made since (steps never draw).
    let mut last_seed: Option<u64> = None;
    let mut resets_since_seed = 0;
    let (mut episodes, mut continuing, mut bounded, mut steps) = (0, 0, 0, 0);
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let want: Vec<f64> = obs_cols
            .iter()
            .map(|&c| f64::from(f[c].parse::<f32>().unwrap()))
            .collect();
        if f[c_step] == "0" {
            let seed: Option<u64> = (!f[c_seed].is_empty()).then(|| f[c_seed].parse().unwrap());
            let opts = EnvOptions {
                max_steps: Some(f[c_max].parse().unwrap()),
                variant: Some(f[c_var].to_string()),
                ..EnvOptions::default()
            };
            let mut fresh = make(id, &opts).unwrap();
            match seed {
                Some(s) => {
                    last_seed = Some(s);
                    resets_since_seed = 0;
                }
                None => {
                    // Rebuild the continuing generator on the fresh environment.
                    fresh.reset(last_seed, &mut obs);
                    for _ in 1..resets_since_seed {
                        fresh.reset(None, &mut obs);
                    }
                    continuing += 1;
                }
            }
            resets_since_seed += 1;
            let bound = |c: usize| (!f[c].is_empty()).then(|| f[c].parse::<f64>().unwrap());
            let (low, high) = (bound(c_lo), bound(c_hi));
            if low.is_some() || high.is_some() {
                bounded += 1;
            }
            fresh.reset_with_bounds(seed, low, high, &mut obs).unwrap();
            assert_eq!(obs, want, "{name} reset {line}");
            env = Some(fresh);
            episodes += 1;
        } else {
            let e = env.as_mut().unwrap();
            let r = e.step(f[c_act].parse().unwrap(), &mut obs).unwrap();
            assert_eq!(obs, want, "{name} {line}");
            assert_eq!(
                r.reward.to_bits(),
                f[c_rew].parse::<f64>().unwrap().to_bits()
            );
            assert_eq!(r.terminated, f[c_term] == "1", "{line}");
            assert_eq!(r.truncated, f[c_trunc] == "1", "{line}");
            steps += 1;
        }
    }
    (episodes, continuing, bounded, steps)
}

#[test]
fn registry_and_trait_reproduce_the_goldens() {
    // (episodes, continuing-RNG episodes, custom-bounds episodes, steps)
    assert_eq!(trait_replay("cartpole.csv", "cartpole"), (30, 2, 1, 9133));
    assert_eq!(trait_replay("acrobot.csv", "acrobot"), (30, 2, 2, 6806));
    assert_eq!(
        trait_replay("mountaincar.csv", "mountaincar"),
        (32, 2, 2, 4863)
    );
}
