//! TD3 on the continuous-action ports: determinism (same seed, any thread count), learning on
//! Pendulum, and the configuration checks.
//!
//! Training seed 1 resets its episodes with 1 000 000 + 2²⁰ + k, so the evaluation seeds
//! 1 000 000..1 000 019 are episodes training never saw.

use std::time::Instant;

use efs_core::env::{EnvOptions, make};
use efs_teacher::TeacherError;
use efs_teacher::td3::{
    ExplorationNoise, Td3Config, Td3Outcome, actor_commands, evaluate_actor, mean, train_td3,
};
use efs_teacher::train::train_episode_seed;

/// The first evaluation seed (20 episodes).
const EVAL_SEED: u64 = 1_000_000;
const EVAL_EPISODES: usize = 20;
/// The training seed of the learning tests.
const SEED: u64 = 1;

fn quiet() -> impl FnMut(&efs_teacher::train::Progress) {
    |_| {}
}

/// A short Pendulum run: 600 steps, 200 of them warm-up, so 400 critic updates.
fn short_config() -> Td3Config {
    Td3Config {
        steps: 600,
        learning_starts: 200,
        batch: 64,
        ..Td3Config::pendulum()
    }
}

/// Everything a run's bits are: the actor's weights and the training returns.
fn fingerprint(out: &Td3Outcome) -> Vec<u8> {
    let mut bytes = out.actor.to_safetensors().unwrap();
    for r in &out.returns {
        bytes.extend(r.to_bits().to_le_bytes());
    }
    bytes.extend(out.critic_updates.to_le_bytes());
    bytes.extend(out.actor_updates.to_le_bytes());
    bytes
}

/// Mean return of the zero command on the evaluation seeds.
fn zero_torque_mean(env_id: &str) -> f64 {
    let mut env = make(env_id, &EnvOptions::default()).unwrap();
    let mut obs = vec![0.0; env.obs_dim()];
    let zero = vec![0.0; env.n_actions()];
    let mut returns = Vec::new();
    for k in 0..EVAL_EPISODES as u64 {
        env.reset(Some(EVAL_SEED + k), &mut obs);
        let mut total = 0.0;
        loop {
            let r = env.step_command(&zero, &mut obs).unwrap();
            total += r.reward;
            if r.terminated || r.truncated {
                break;
            }
        }
        returns.push(total);
    }
    mean(&returns)
}

#[test]
fn training_never_uses_the_evaluation_seeds() {
    // Every training episode of the longest default run (MountainCarContinuous: 2·10^5 steps,
    // at least one step per episode) is reset outside the evaluation seeds.
    let eval = EVAL_SEED..EVAL_SEED + EVAL_EPISODES as u64;
    for k in 0..200_000 {
        let s = train_episode_seed(SEED, k);
        assert!(
            !eval.contains(&s),
            "training episode {k} has evaluation seed {s}"
        );
    }
}

#[test]
fn the_same_seed_gives_the_same_bits() {
    let cfg = short_config();
    let a = train_td3("pendulum", &cfg, 7, &mut quiet()).unwrap();
    let b = train_td3("pendulum", &cfg, 7, &mut quiet()).unwrap();
    assert_eq!(a.steps, 600);
    assert_eq!(a.returns.len(), 3);
    assert_eq!(a.critic_updates, 400);
    assert_eq!(a.actor_updates, 200);
    assert_eq!(fingerprint(&a), fingerprint(&b));
    let c = train_td3("pendulum", &cfg, 8, &mut quiet()).unwrap();
    assert_ne!(fingerprint(&a), fingerprint(&c));
}

/// Run by [`the_thread_count_does_not_change_the_bits`] in a child process: writes the short
/// run's fingerprint to `$EFS_TD3_FINGERPRINT` (and does nothing when it is unset).
#[test]
fn short_run_fingerprint_child() {
    let Ok(path) = std::env::var("EFS_TD3_FINGERPRINT") else {
        return;
    };
    let out = train_td3("pendulum", &short_config(), 7, &mut quiet()).unwrap();
    std::fs::write(path, fingerprint(&out)).unwrap();
}

#[test]
fn the_thread_count_does_not_change_the_bits() {
    // Candle and gemm read `RAYON_NUM_THREADS` (candle on every matmul), so each thread
    // count runs in its own process.
    let dir = std::env::temp_dir().join(format!("efs-td3-threads-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut prints = Vec::new();
    for threads in ["1", "2"] {
        let path = dir.join(format!("threads-{threads}.bin"));
        let child = std::process::Command::new(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "short_run_fingerprint_child",
                "--test-threads",
                "1",
            ])
            .env("RAYON_NUM_THREADS", threads)
            .env("EFS_TD3_FINGERPRINT", &path)
            .output()
            .unwrap();
        assert!(child.status.success(), "{child:?}");
        prints.push(std::fs::read(&path).unwrap());
    }
    std::fs::remove_dir_all(&dir).ok();
    assert!(!prints[0].is_empty());
    assert_eq!(prints[0], prints[1], "1 and 2 threads gave different bits");
    // And the parent's own thread count gives them too.
    let here = train_td3("pendulum", &short_config(), 7, &mut quiet()).unwrap();
    assert_eq!(fingerprint(&here), prints[0]);
}

#[test]
fn commands_stay_in_the_bounds() {
    let out = train_td3("pendulum", &short_config(), 3, &mut quiet()).unwrap();
    assert_eq!(out.bounds, vec![[-2.0, 2.0]]);
    for obs in [
        [1.0, 0.0, 0.0],
        [-1.0, 0.0, 8.0],
        [0.0, 1.0, -8.0],
        [1e6, -1e6, 1e6],
    ] {
        let c = actor_commands(&out.actor, &out.bounds, &obs).unwrap();
        assert_eq!(c.len(), 1);
        assert!((-2.0..=2.0).contains(&c[0]), "{c:?}");
    }
    // Shapes are checked, not assumed.
    assert!(matches!(
        actor_commands(&out.actor, &out.bounds, &[1.0, 0.0]),
        Err(TeacherError::Shape(_))
    ));
    assert!(matches!(
        actor_commands(&out.actor, &[[-1.0, 1.0], [-1.0, 1.0]], &[1.0, 0.0, 0.0]),
        Err(TeacherError::Shape(_))
    ));
}

#[test]
fn mountaincar_continuous_trains_a_little() {
    let cfg = Td3Config {
        steps: 1_200,
        batch: 64,
        ..Td3Config::mountaincar_continuous()
    };
    let out = train_td3("mountaincar-continuous", &cfg, 1, &mut quiet()).unwrap();
    assert_eq!(out.bounds, vec![[-1.0, 1.0]]);
    assert_eq!(out.critic_updates, 1_100);
    assert!(!out.returns.is_empty());
    let r = evaluate_actor("mountaincar-continuous", &out.actor, EVAL_SEED, 2).unwrap();
    assert!(r.iter().all(|v| v.is_finite()));
}

/// A few thousand steps already beat doing nothing by far on unseen episodes.
#[test]
fn a_short_pendulum_run_beats_zero_torque() {
    let cfg = Td3Config {
        steps: 5_000,
        ..Td3Config::pendulum()
    };
    let t = Instant::now();
    let out = train_td3("pendulum", &cfg, SEED, &mut quiet()).unwrap();
    let trained = mean(&evaluate_actor("pendulum", &out.actor, EVAL_SEED, EVAL_EPISODES).unwrap());
    let zero = zero_torque_mean("pendulum");
    eprintln!(
        "td3 pendulum {} steps: {:.1} s, mean return {trained:.1} (zero torque {zero:.1})",
        cfg.steps,
        t.elapsed().as_secs_f64()
    );
    assert!(trained > zero + 200.0, "{trained} vs {zero}");
}

/// The default Pendulum run solves the task on unseen episodes. Measured 2026-12-25 on 2
/// cores: mean return −160.0 on seeds 1 000 000..1 000 019 after 131 s of training
/// (`cargo test -p efs-teacher --test td3 -- --ignored the_default_pendulum_run_solves_it`).
/// Ignored in CI for its two minutes: the shipped teacher's replay test will guard it.
#[test]
#[ignore = "a full training run (about two minutes)"]
fn the_default_pendulum_run_solves_it() {
    let cfg = Td3Config::pendulum();
    let t = Instant::now();
    let mut last = None;
    let out = train_td3("pendulum", &cfg, SEED, &mut |p| last = Some(p.clone())).unwrap();
    let secs = t.elapsed().as_secs_f64();
    let returns = evaluate_actor("pendulum", &out.actor, EVAL_SEED, EVAL_EPISODES).unwrap();
    let m = mean(&returns);
    eprintln!(
        "td3 pendulum default ({} steps): {secs:.1} s, mean return {m:.1} on seeds \
         {EVAL_SEED}..{}, last 20 training episodes {:.1}",
        cfg.steps,
        EVAL_SEED + EVAL_EPISODES as u64 - 1,
        out.final_train_mean
    );
    let last = last.unwrap();
    assert_eq!((last.step, last.total), (cfg.steps, cfg.steps));
    assert_eq!(out.returns.len() as u64, cfg.steps / 200);
    assert!(m >= -200.0, "mean return {m}: {returns:?}");
}

fn config_error(cfg: &Td3Config) -> String {
    match train_td3("pendulum", cfg, 0, &mut quiet()) {
        Err(TeacherError::Config(m)) => m,
        other => panic!("expected a config error, got {other:?}"),
    }
}

#[test]
fn bad_settings_are_reported() {
    let base = Td3Config::pendulum();
    let cases: Vec<(Td3Config, &str)> = vec![
        (
            Td3Config {
                hidden: vec![64, 0],
                ..base.clone()
            },
            "hidden",
        ),
        (
            Td3Config {
                actor_lr: 0.0,
                ..base.clone()
            },
            "actor_lr",
        ),
        (
            Td3Config {
                critic_lr: f64::NAN,
                ..base.clone()
            },
            "critic_lr",
        ),
        (
            Td3Config {
                gamma: 1.5,
                ..base.clone()
            },
            "gamma",
        ),
        (
            Td3Config {
                tau: 0.0,
                ..base.clone()
            },
            "tau",
        ),
        (
            Td3Config {
                batch: 0,
                ..base.clone()
            },
            "batch",
        ),
        (
            Td3Config {
                buffer: 10,
                batch: 64,
                ..base.clone()
            },
            "buffer",
        ),
        (
            Td3Config {
                train_freq: 0,
                ..base.clone()
            },
            "train_freq",
        ),
        (
            Td3Config {
                gradient_steps: 0,
                ..base.clone()
            },
            "gradient_steps",
        ),
        (
            Td3Config {
                policy_delay: 0,
                ..base.clone()
            },
            "policy_delay",
        ),
        (
            Td3Config {
                steps: 0,
                ..base.clone()
            },
            "steps",
        ),
        (
            Td3Config {
                target_policy_noise: -0.1,
                ..base.clone()
            },
            "target_policy_noise",
        ),
        (
            Td3Config {
                target_noise_clip: f64::INFINITY,
                ..base.clone()
            },
            "target_noise_clip",
        ),
        (
            Td3Config {
                exploration: ExplorationNoise::Normal { std: -1.0 },
                ..base.clone()
            },
            "exploration std",
        ),
        (
            Td3Config {
                exploration: ExplorationNoise::OrnsteinUhlenbeck {
                    sigma: 0.5,
                    theta: 0.0,
                    dt: 0.01,
                },
                ..base.clone()
            },
            "theta",
        ),
    ];
    for (cfg, word) in cases {
        let m = config_error(&cfg);
        assert!(m.contains(word), "`{m}` should name {word}");
        assert!(cfg.check().is_err());
    }
    assert!(base.check().is_ok());
    assert!(Td3Config::mountaincar_continuous().check().is_ok());
}

#[test]
fn bad_environments_are_reported() {
    let cfg = Td3Config::pendulum();
    match train_td3("cartpole", &cfg, 0, &mut quiet()) {
        Err(TeacherError::Config(m)) => assert!(m.contains("discrete"), "{m}"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        train_td3("no-such-env", &cfg, 0, &mut quiet()),
        Err(TeacherError::Env(_))
    ));
    assert!(matches!(
        Td3Config::for_env("cartpole"),
        Err(TeacherError::Config(_))
    ));
    assert_eq!(
        Td3Config::for_env("pendulum").unwrap(),
        Td3Config::pendulum()
    );
}

#[test]
fn configs_round_trip_and_refuse_unknown_fields() {
    for cfg in [Td3Config::pendulum(), Td3Config::mountaincar_continuous()] {
        let text = serde_json::to_string(&cfg).unwrap();
        let back: Td3Config = serde_json::from_str(&text).unwrap();
        assert_eq!(back, cfg);
    }
    let mut v = serde_json::to_value(Td3Config::pendulum()).unwrap();
    v["learning_rate"] = serde_json::json!(0.1);
    assert!(serde_json::from_value::<Td3Config>(v).is_err());
    let mut v = serde_json::to_value(Td3Config::pendulum()).unwrap();
    v["exploration"]["sigma"] = serde_json::json!(0.1);
    assert!(serde_json::from_value::<Td3Config>(v).is_err());
}

/// The default Pendulum run over seeds 1..=4, in parallel (292 s on 2 cores, mean returns
/// −160.0, −157.3, −154.0, −156.7):
/// `RAYON_NUM_THREADS=1 cargo test -p efs-teacher --test td3 over_seeds -- --ignored
/// --nocapture`.
#[test]
#[ignore = "four full training runs"]
fn the_default_pendulum_run_over_seeds() {
    let cfg = Td3Config::pendulum();
    let means: Vec<(u64, f64)> = std::thread::scope(|s| {
        let runs: Vec<_> = (1..=4u64)
            .map(|seed| {
                let cfg = &cfg;
                s.spawn(move || {
                    let out = train_td3("pendulum", cfg, seed, &mut quiet()).unwrap();
                    let r = evaluate_actor("pendulum", &out.actor, EVAL_SEED, EVAL_EPISODES);
                    (seed, mean(&r.unwrap()))
                })
            })
            .collect();
        runs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    eprintln!("td3 pendulum default, mean return per seed: {means:?}");
    assert!(means.iter().all(|&(_, m)| m >= -250.0), "{means:?}");
}
