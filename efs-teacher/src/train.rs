//! Training settings per environment and the entry point [`teach`], which runs
//! [`crate::dqn`] or [`crate::pg`] (discrete actions) or [`crate::td3`] (continuous ones). The seed convention and streams they share are
//! `session`'s (crate-private), re-exported here.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::card::{
    CARD_FORMAT, CARD_VERSION, CONTINUOUS_CARD_VERSION, CardCommands, CardEnv, CommandOutput,
    Evaluation, ScoreKind, TeacherCard, Training,
};
use crate::dqn::DqnConfig;
use crate::pg::PgConfig;
use crate::td3::Td3Config;
use crate::{Mlp, TeacherError};
use efs_core::env::source::EnvSource;

pub use crate::session::{
    Progress, SEED_CONVENTION, Streams, TRAIN_SEED_BASE, TrainOutcome, VALIDATION_SEED_BASE,
    stream, thread_count, train_episode_seed,
};

/// The learning algorithm and its settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "algorithm", rename_all = "snake_case")]
pub enum Algorithm {
    /// Double DQN.
    DoubleDqn(DqnConfig),
    /// REINFORCE (Monte-Carlo policy gradient).
    Reinforce(PgConfig),
    /// TD3 (continuous actions).
    Td3(Td3Config),
}

impl Algorithm {
    /// The name recorded in the card.
    pub fn name(&self) -> &'static str {
        match self {
            Algorithm::DoubleDqn(c) if !c.double => "dqn",
            Algorithm::DoubleDqn(_) => "double_dqn",
            Algorithm::Reinforce(_) => "reinforce",
            Algorithm::Td3(_) => "td3",
        }
    }

    /// The number of environment steps to train for.
    pub fn steps(&self) -> u64 {
        match self {
            Algorithm::DoubleDqn(c) => c.steps,
            Algorithm::Reinforce(c) => c.steps,
            Algorithm::Td3(c) => c.steps,
        }
    }

    /// Sets the number of environment steps.
    pub fn set_steps(&mut self, steps: u64) {
        match self {
            Algorithm::DoubleDqn(c) => c.steps = steps,
            Algorithm::Reinforce(c) => c.steps = steps,
            Algorithm::Td3(c) => c.steps = steps,
        }
    }

    /// The hidden layer widths.
    pub fn hidden(&self) -> &[usize] {
        match self {
            Algorithm::DoubleDqn(c) => &c.hidden,
            Algorithm::Reinforce(c) => &c.hidden,
            Algorithm::Td3(c) => &c.hidden,
        }
    }

    /// Sets the hidden layer widths (of the actor and each critic for TD3).
    pub fn set_hidden(&mut self, hidden: Vec<usize>) {
        match self {
            Algorithm::DoubleDqn(c) => c.hidden = hidden,
            Algorithm::Reinforce(c) => c.hidden = hidden,
            Algorithm::Td3(c) => c.hidden = hidden,
        }
    }
}

/// Everything a training run needs besides the seed.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSpec {
    /// The environment (as trained and evaluated).
    pub env: CardEnv,
    /// Algorithm and hyper-parameters.
    pub algorithm: Algorithm,
    /// Departures from the paper's Table 2, for the card.
    pub adaptations: Vec<String>,
}

/// The shipped settings for `env_id` (see the crate's README for the reasoning).
pub fn defaults(env_id: &str) -> Result<TrainSpec, TeacherError> {
    defaults_for(env_id, None)
}

/// The settings for `env_id` with a given algorithm (`dqn`, `reinforce` or `td3`; `None`:
/// the shipped one). Only Acrobot has settings for two; the continuous-action environments
/// train with `td3`.
pub fn defaults_for(env_id: &str, algorithm: Option<&str>) -> Result<TrainSpec, TeacherError> {
    let spec = defaults_table(env_id)?;
    let want = match algorithm {
        None => return Ok(spec),
        Some("dqn" | "double_dqn") => "double_dqn",
        Some("reinforce" | "pg") => "reinforce",
        Some("td3") => "td3",
        Some(other) => {
            return Err(TeacherError::Config(format!(
                "unknown algorithm `{other}` (known: dqn, reinforce, td3)"
            )));
        }
    };
    let family = match spec.algorithm {
        Algorithm::DoubleDqn(_) => "double_dqn",
        Algorithm::Reinforce(_) => "reinforce",
        Algorithm::Td3(_) => "td3",
    };
    if family == want {
        return Ok(spec);
    }
    if env_id == "acrobot" && want == "reinforce" {
        let mut pg = defaults_table("acrobot-reinforce")?;
        pg.env.id = "acrobot".into();
        return Ok(pg);
    }
    Err(TeacherError::Config(format!(
        "no {want} settings for `{env_id}` (it trains with {})",
        spec.algorithm.name()
    )))
}

/// The settings for a `gym:ID` environment (`spec`, made as `made` says). A native port's
/// twin (`gym:CartPole-v1`, ...) trains with the port's settings; any other environment
/// with [`generic_dqn`]'s. The step limit is the environment's own.
pub fn gym_defaults(
    spec: &efs_core::env::source::EnvSpec,
    made: efs_core::policy::GymMake,
    algorithm: Option<&str>,
) -> Result<TrainSpec, TeacherError> {
    let env = CardEnv {
        id: spec.id.clone(),
        max_steps: spec.max_steps,
        reward_scale: 1.0,
        setpoint: None,
        gym: Some(made),
    };
    if let Some(native) = efs_core::env::gym::native_twin(&spec.id) {
        let mut t = defaults_for(native, algorithm)?;
        t.adaptations.insert(
            0,
            format!(
                "the settings of the native port `{native}` (whose twin `{}` is), with \
                 gymnasium's step limit of {} steps",
                spec.id, spec.max_steps
            ),
        );
        t.env = env;
        return Ok(t);
    }
    match algorithm {
        None | Some("dqn" | "double_dqn") => Ok(TrainSpec {
            env,
            algorithm: Algorithm::DoubleDqn(generic_dqn()),
            adaptations: GENERIC_DQN.iter().map(|s| (*s).to_string()).collect(),
        }),
        Some(other) => Err(TeacherError::Config(format!(
            "no `{other}` settings for `{}` (a Gymnasium environment trains with double_dqn)",
            spec.id
        ))),
    }
}

/// Double DQN settings for a Gymnasium environment of our own: rl-baselines3-zoo's DQN for
/// LunarLander, trained longer and kept at its best validation checkpoint.
pub fn generic_dqn() -> DqnConfig {
    DqnConfig {
        hidden: vec![256, 256],
        lr: 6.3e-4,
        gamma: 0.99,
        batch: 128,
        buffer: 50_000,
        learning_starts: 10_000,
        train_freq: 4,
        gradient_steps: 4,
        target_update_interval: 250,
        exploration_fraction: 0.12,
        eps_start: 1.0,
        eps_final: 0.1,
        max_grad_norm: 10.0,
        steps: 300_000,
        validate_every: 10_000,
        validate_episodes: 20,
        double: true,
        obs_bounds: None,
        normalise: true,
        n_step: 1,
    }
}

/// The adaptations [`generic_dqn`]'s cards record.
const GENERIC_DQN: &[&str] = &[
    "settings of rl-baselines3-zoo's DQN for LunarLander (lr 6.3e-4, batch 128, buffer 5e4, γ 0.99, target update every 250 steps, train every 4 steps with 4 gradient steps, ε 1 → 0.1 over 12%, hidden (256, 256)), the defaults for a Gymnasium environment without settings of its own",
    "double DQN with Huber loss and gradient-norm clipping at 10; 3e5 steps instead of the zoo's 1e5",
    "observations normalised with statistics of 10000 random warm-up steps (the zoo learns from step 0, unnormalised)",
    "episodes run to the environment's own step limit; truncation bootstraps, only termination ends the return",
    "the checkpoint with the best greedy validation return (20 validation episodes every 10000 steps) is kept",
];

fn defaults_table(env_id: &str) -> Result<TrainSpec, TeacherError> {
    let s = |v: &[&str]| v.iter().map(|x| (*x).to_string()).collect::<Vec<_>>();
    Ok(match env_id {
        "cartpole" => TrainSpec {
            env: CardEnv {
                id: "cartpole".into(),
                max_steps: 1001,
                reward_scale: 1.0,
                setpoint: None,
                gym: None,
            },
            algorithm: Algorithm::DoubleDqn(DqnConfig {
                hidden: vec![256, 256],
                lr: 2.3e-3,
                gamma: 0.99,
                batch: 64,
                buffer: 100_000,
                learning_starts: 1000,
                train_freq: 256,
                gradient_steps: 128,
                target_update_interval: 10,
                exploration_fraction: 0.16,
                eps_start: 1.0,
                eps_final: 0.04,
                max_grad_norm: 10.0,
                steps: 50_000,
                validate_every: 2_000,
                validate_episodes: 10,
                double: true,
                obs_bounds: None,
                normalise: true,
                n_step: 1,
            }),
            adaptations: s(&[
                "settings of rl-baselines3-zoo's DQN for CartPole-v1 (lr 2.3e-3, 5e4 steps, train every 256 steps with 128 gradient steps, target update every 10 steps, ε 1 → 0.04 over 16%) instead of Table 2's lr 1e-4 and 2000 iterations",
                "double DQN with Huber loss, gradient-norm clipping at 10 and frozen observation normalisation from the random warm-up steps",
                "episodes run to the 1001-step limit of the evaluation protocol; truncation bootstraps, only termination ends the return",
                "the checkpoint with the best greedy validation return (10 validation episodes every 2000 steps) is kept",
            ]),
        },
        "mountaincar" => TrainSpec {
            env: CardEnv {
                id: "mountaincar".into(),
                max_steps: 200,
                reward_scale: 1.0,
                setpoint: None,
                gym: None,
            },
            algorithm: Algorithm::DoubleDqn(DqnConfig {
                hidden: vec![256, 256],
                lr: 4e-3,
                gamma: 0.98,
                batch: 128,
                buffer: 10_000,
                learning_starts: 1000,
                train_freq: 16,
                gradient_steps: 8,
                target_update_interval: 600,
                exploration_fraction: 0.12,
                eps_start: 1.0,
                eps_final: 0.07,
                max_grad_norm: 10.0,
                steps: 200_000,
                validate_every: 2_500,
                validate_episodes: 20,
                double: false,
                obs_bounds: None,
                normalise: false,
                n_step: 3,
            }),
            adaptations: s(&[
                "settings of rl-baselines3-zoo's DQN for MountainCar-v0 (lr 4e-3, γ 0.98, batch 128, buffer 1e4, train every 16 steps with 8 gradient steps, target update every 600 steps, ε 1 → 0.07 over the first 24000 steps, raw observations without normalisation) instead of Table 2's lr 1e-4, γ 0.99, batch 64",
                "3-step returns (bootstrapping with γ³ from the observation three steps on; shorter at an episode's end, none after reaching the goal, a bootstrap from the last observation at the 200-step truncation): the zoo's one-step DQN with the same seed reached −159.76 over the 100 evaluation episodes after its 1.2e5 steps",
                "2e5 steps instead of the zoo's 1.2e5 (ε reaches 0.07 after the same 24000 steps, i.e. over 12% of the run instead of 20%)",
                "Huber loss and gradient-norm clipping at 10 (Stable-Baselines3's DQN defaults)",
                "the checkpoint with the best greedy validation return (20 validation episodes every 2500 steps) is kept",
            ]),
        },
        "acrobot" => TrainSpec {
            env: CardEnv {
                id: "acrobot".into(),
                max_steps: 500,
                reward_scale: 1.0,
                setpoint: None,
                gym: None,
            },
            algorithm: Algorithm::DoubleDqn(DqnConfig {
                hidden: vec![64, 64],
                lr: 6.3e-4,
                gamma: 0.99,
                batch: 128,
                buffer: 50_000,
                learning_starts: 1000,
                train_freq: 4,
                gradient_steps: 4,
                target_update_interval: 250,
                exploration_fraction: 0.12,
                eps_start: 1.0,
                eps_final: 0.1,
                max_grad_norm: 10.0,
                steps: 100_000,
                validate_every: 5_000,
                validate_episodes: 50,
                double: true,
                // The shipped teacher was trained when `obs_bounds` was not yet applied
                // (its card records the warm-up statistics): keep that, so the command in
                // its card reproduces it.
                obs_bounds: None,
                normalise: true,
                n_step: 1,
            }),
            adaptations: s(&[
                "double DQN instead of Table 2's policy gradient: REINFORCE (hidden 32, lr 1e-3, γ 1, `--algorithm reinforce`) stayed at the −500 plateau for 400000 steps, because almost no exploratory episode reaches the goal and truncated episodes carry no signal without bootstrapping",
                "settings of rl-baselines3-zoo's DQN for Acrobot-v1 (lr 6.3e-4, batch 128, buffer 5e4, γ 0.99, target update every 250 steps, train every 4 steps with 4 gradient steps, ε 1 → 0.1 over 12%, 1e5 steps) with hidden (64, 64) instead of (256, 256) to fit the CPU budget",
                "observations normalised with statistics of the random warm-up steps; Huber loss, gradient-norm clipping at 10",
                "the checkpoint with the best greedy validation return (50 validation episodes every 5000 steps) is kept",
            ]),
        },
        "acrobot-reinforce" => TrainSpec {
            env: CardEnv {
                id: "acrobot".into(),
                max_steps: 500,
                reward_scale: 1.0,
                setpoint: None,
                gym: None,
            },
            algorithm: Algorithm::Reinforce(PgConfig {
                hidden: vec![32],
                lr: 1e-3,
                gamma: 1.0,
                episodes_per_update: 8,
                entropy_coef: 0.0,
                max_grad_norm: 10.0,
                norm_steps: 5_000,
                steps: 400_000,
                validate_every_updates: 10,
                validate_episodes: 10,
            }),
            adaptations: s(&[
                "REINFORCE with returns-to-go normalised over each batch of 8 episodes as the baseline; gradient-norm clipping at 10",
                "observation normalisation frozen from 5000 random warm-up steps",
                "the checkpoint with the best greedy validation return (10 validation episodes every 10 updates) is kept",
            ]),
        },
        "industrial-benchmark" => TrainSpec {
            env: CardEnv {
                id: "industrial-benchmark".into(),
                max_steps: 1000,
                reward_scale: 0.01,
                setpoint: Some(50.0),
                gym: None,
            },
            algorithm: Algorithm::DoubleDqn(DqnConfig {
                hidden: vec![64, 64, 64, 64, 64, 32],
                lr: 3e-4,
                gamma: 0.99,
                batch: 64,
                buffer: 200_000,
                learning_starts: 5_000,
                train_freq: 4,
                gradient_steps: 1,
                target_update_interval: 2_000,
                exploration_fraction: 0.3,
                eps_start: 1.0,
                eps_final: 0.05,
                max_grad_norm: 10.0,
                steps: 500_000,
                validate_every: 10_000,
                validate_episodes: 10,
                double: true,
                obs_bounds: None,
                normalise: true,
                n_step: 1,
            }),
            adaptations: s(&[
                "double DQN (Table 2: Q-learning) with replay, a target network updated every 2000 steps, Huber loss, gradient-norm clipping at 10, batch 64",
                "rewards are the environment's −cost/100 per step (the paper's scale); observations (p, v, g, h, f, c) normalised with statistics of the random warm-up steps",
                "the checkpoint with the best greedy validation return (10 validation episodes every 10000 steps) is kept; 5e5 steps (Table 2: 50000 iterations)",
            ]),
        },
        "pendulum" | "mountaincar-continuous" => td3_defaults(env_id)?,
        other => {
            return Err(TeacherError::Config(format!(
                "no training defaults for `{other}` (known: cartpole, acrobot, mountaincar, \
                 industrial-benchmark, pendulum, mountaincar-continuous)"
            )));
        }
    })
}

/// The TD3 settings of a continuous-action port ([`Td3Config::for_env`]), at the
/// environment's own step limit.
fn td3_defaults(env_id: &str) -> Result<TrainSpec, TeacherError> {
    let config = Td3Config::for_env(env_id)?;
    let env = efs_core::env::make(env_id, &efs_core::env::EnvOptions::default())?;
    let mut adaptations = vec![
        "TD3 as Stable-Baselines3 implements it (clipped double-Q target, target policy smoothing, delayed actor and target updates); actions, noise and replay in the unit box, commands low + (tanh(y) + 1)/2 · (high − low)".to_string(),
        format!(
            "hidden layers {:?} for the actor and each critic instead of rl-baselines3-zoo's [400, 300], to fit a CPU budget",
            config.hidden
        ),
        "raw observations (no normalisation); the last actor is kept (no checkpoint validation)".to_string(),
    ];
    adaptations.push(match env_id {
        "pendulum" => "rl-baselines3-zoo's td3.yml for Pendulum-v1 (2e4 steps, γ 0.98, buffer 2e5, lr 1e-3, Gaussian noise 0.1) with 1000 warm-up steps instead of 10000".to_string(),
        _ => format!(
            "rl-baselines3-zoo's td3.yml for MountainCarContinuous-v0 (Ornstein-Uhlenbeck noise σ 0.5, lr 1e-3, γ 0.99, batch 256, {} warm-up steps) with {} steps instead of 300000",
            config.learning_starts, config.steps
        ),
    });
    Ok(TrainSpec {
        env: CardEnv {
            id: env_id.into(),
            max_steps: env.max_steps(),
            reward_scale: 1.0,
            setpoint: None,
            gym: None,
        },
        algorithm: Algorithm::Td3(config),
        adaptations,
    })
}

/// Trains a teacher with `spec` and `seed`, evaluates it greedily over `eval_episodes`
/// episodes with seeds `0..eval_episodes`, and returns the network with its card (weights
/// name and digest are filled in by [`crate::teacher::save_teacher`]).
pub fn teach(
    spec: &TrainSpec,
    seed: u64,
    eval_episodes: usize,
    command: &str,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(Mlp, TeacherCard), TeacherError> {
    let source = efs_core::env::source::native(&spec.env.id, &spec.env.options())?;
    teach_on(spec, &source, seed, eval_episodes, command, progress)
}

/// [`teach`] on the environments of `source`: a native port, or a `gym:ID` environment
/// through the bridge (whose `spec.env` records how it was made).
pub fn teach_on(
    spec: &TrainSpec,
    source: &dyn EnvSource,
    seed: u64,
    eval_episodes: usize,
    command: &str,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(Mlp, TeacherCard), TeacherError> {
    let probe = source.spec();
    if probe.id != spec.env.id {
        return Err(TeacherError::Config(format!(
            "the settings are for `{}`, the environment is `{}`",
            spec.env.id, probe.id
        )));
    }
    let start = Instant::now();
    let (out, commands) = match &spec.algorithm {
        Algorithm::DoubleDqn(c) => (crate::dqn::train(source, c, seed, progress)?, None),
        Algorithm::Reinforce(c) => (crate::pg::train(source, c, seed, progress)?, None),
        Algorithm::Td3(c) => {
            let (out, commands) = train_td3_source(spec, source, c, seed, progress)?;
            (out, Some(commands))
        }
    };
    let wall = start.elapsed().as_secs_f64();
    let mut teacher = crate::Teacher::from_mlp(out.mlp.clone(), out.norm.clone(), "trained")?;
    if let Some(c) = &commands {
        teacher = teacher.with_commands(c.clone())?;
    }
    let eval = teacher.evaluate_source(source, eval_episodes, 0)?;
    let hyper =
        serde_json::to_value(&spec.algorithm).map_err(|e| TeacherError::Format(e.to_string()))?;
    let card = TeacherCard {
        format: CARD_FORMAT.into(),
        format_version: if commands.is_some() {
            CONTINUOUS_CARD_VERSION
        } else {
            CARD_VERSION
        },
        env: spec.env.clone(),
        observations: probe.obs_names.clone(),
        actions: probe.action_names.clone(),
        architecture: Some(out.mlp.spec().clone()),
        scores: out.scores,
        commands,
        weights: String::new(),
        weights_sha256: String::new(),
        onnx_output: None,
        obs_norm: out.norm.clone(),
        training: Some(Training {
            algorithm: spec.algorithm.name().into(),
            hyperparameters: hyper,
            adaptations: spec.adaptations.clone(),
            seed,
            steps: out.steps,
            episodes: out.episodes,
            updates: out.updates,
            wall_time_s: (wall * 10.0).round() / 10.0,
            threads: thread_count(),
            seed_convention: SEED_CONVENTION.into(),
            final_train_mean: out.final_train_mean,
        }),
        evaluation: Some(Evaluation::of(&eval)),
        command: Some(command.into()),
        tool_version: env!("CARGO_PKG_VERSION").into(),
    };
    Ok((out.mlp, card))
}

/// A TD3 run on a native continuous port (`source`'s environment, made with `spec`'s
/// options): the actor as a [`TrainOutcome`] (critic updates as its updates) and how its
/// outputs become commands.
fn train_td3_source(
    spec: &TrainSpec,
    source: &dyn EnvSource,
    config: &Td3Config,
    seed: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(TrainOutcome, CardCommands), TeacherError> {
    if spec.env.gym.is_some() {
        return Err(TeacherError::Config(format!(
            "`{}`: TD3 trains on the native continuous ports (pendulum, \
             mountaincar-continuous), not through the Gymnasium bridge",
            spec.env.id
        )));
    }
    let mut env = efs_core::env::make(&spec.env.id, &spec.env.options())?;
    let out = crate::td3::train_td3_on(env.as_mut(), config, seed, progress)?;
    let obs_dim = source.spec().obs_dim();
    let commands = CardCommands {
        output: CommandOutput::TanhScaled,
        bounds: out.bounds.iter().map(|&b| b.into()).collect(),
    };
    let outcome = TrainOutcome {
        mlp: out.actor,
        norm: crate::ObsNorm::identity(obs_dim),
        steps: out.steps,
        episodes: out.returns.len() as u64,
        updates: out.critic_updates,
        final_train_mean: out.final_train_mean,
        scores: ScoreKind::Commands,
    };
    Ok((outcome, commands))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_checks_the_new_fields() {
        let mut c = match defaults("mountaincar").unwrap().algorithm {
            Algorithm::DoubleDqn(c) => c,
            other => panic!("{other:?}"),
        };
        c.n_step = 0;
        assert!(c.check().is_err());
        c.n_step = 3;
        c.normalise = false;
        c.obs_bounds = Some((vec![-1.2, -0.07], vec![0.6, 0.07]));
        assert!(c.check().is_err());
        c.normalise = true;
        assert!(c.check().is_ok());
    }
}
