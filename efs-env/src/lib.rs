//! Environments: the control tasks a policy is judged on, and the lockstep rollouts that
//! run them ([`rollout`]).
//!
//! Every environment implements [`Env`]: an episodic task with named observations and
//! actions. Most take a discrete action ([`Env::step`]); the continuous-control ports
//! ([`pendulum`], [`mountaincar_continuous`]) take a command, one bounded `f64` per action
//! name ([`Env::action_bounds`], [`Env::step_command`]). Observations are written into a
//! caller-owned buffer so that a rollout allocates nothing per step.

use std::fmt;

pub mod acrobot;
pub mod cartpole;
mod episode;
pub mod gym;
pub mod ib;
pub mod mountaincar;
pub mod mountaincar_continuous;
pub(crate) mod npmath;
pub mod pendulum;
pub mod reference;
pub mod rollout;
pub(crate) mod seeding;
pub mod seeds;
pub mod source;

pub use acrobot::{Acrobot, Dynamics};
pub use cartpole::{CartPole, Integrator};
pub use ib::{IbConfig, IndustrialBenchmark};
pub use mountaincar::MountainCar;
pub use mountaincar_continuous::MountainCarContinuous;
pub use pendulum::Pendulum;

/// What one call to [`Env::step`] returns besides the observation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepResult {
    /// The reward of this step, in the environment's own scale.
    pub reward: f64,
    /// The episode ended inside the task (pole fell, goal reached, ...).
    pub terminated: bool,
    /// The episode was cut by the step limit (can be true together with `terminated`).
    pub truncated: bool,
}

/// Errors raised by environments and the registry.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// No environment has this id.
    #[error(
        "unknown environment `{0}` (known: cartpole, acrobot, mountaincar, industrial-benchmark, \
         pendulum, mountaincar-continuous)"
    )]
    UnknownEnv(String),
    /// An action index outside `0..n_actions`.
    #[error("action {action} is out of range: this environment has {n_actions} actions")]
    BadAction {
        /// The rejected action.
        action: usize,
        /// The number of actions.
        n_actions: usize,
    },
    /// A state vector of the wrong length or with invalid values.
    #[error("invalid state: {0}")]
    BadState(String),
    /// An option that does not make sense for this environment.
    #[error("invalid option: {0}")]
    BadOption(String),
    /// `step` was called before the first reset, or after a step that terminated the episode.
    #[error("reset needed: {0}")]
    NeedsReset(String),
    /// The Gymnasium bridge failed: a worker could not start, refused the environment, died,
    /// hung or reported an error ([`gym`]).
    #[error("{0}")]
    Bridge(String),
    /// The policy ended the episode ([`rollout::STOP`]).
    #[error("the policy stopped the episode")]
    Stopped,
    /// A discrete action (or a discrete rollout) for an environment with continuous
    /// actions, which is stepped with a command ([`Env::step_command`]).
    #[error(
        "`{env}` has continuous actions: it is stepped with a command (`step_command`), not a \
         discrete action"
    )]
    NeedsCommand {
        /// The environment's id.
        env: String,
    },
    /// A command (or a continuous rollout) for an environment with discrete actions, which
    /// is stepped with an action index ([`Env::step`]).
    #[error(
        "`{env}` has discrete actions: it is stepped with an action index (`step`), not a \
         command"
    )]
    NeedsAction {
        /// The environment's id.
        env: String,
    },
    /// A command with the wrong number of values.
    #[error("`{env}` takes a command of {expected} value(s), got {got}")]
    BadCommand {
        /// The environment's id.
        env: String,
        /// The command's length the environment takes (one value per action name).
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// Something this environment or batch cannot do (yet).
    #[error("not supported: {0}")]
    Unsupported(String),
}

/// An episodic environment, with discrete actions ([`Env::step`]) or continuous ones
/// ([`Env::action_bounds`] is `Some`, [`Env::step_command`]).
///
/// The protocol follows Gymnasium's `make` wrapper stack: `reset` starts an episode and
/// zeroes the step counter; `step` (or `step_command`) advances it and reports truncation
/// when the counter reaches [`Env::max_steps`].
pub trait Env: Send {
    /// The registry id (`cartpole`, `acrobot`, ...).
    fn id(&self) -> &'static str;
    /// Names of the observation components, in order (plain ASCII identifiers).
    fn obs_names(&self) -> &'static [&'static str];
    /// Names of the discrete actions, in order (plain ASCII identifiers); for a
    /// continuous-action environment, the names of the command's components.
    fn action_names(&self) -> &'static [&'static str];
    /// `None` for discrete actions (the default); `Some` for a continuous (`Box`) action
    /// space: one `[low, high]` per action name. The environment clips a command to these
    /// bounds itself, as Gymnasium's does.
    fn action_bounds(&self) -> Option<&'static [[f64; 2]]> {
        None
    }
    /// Whether the actions are continuous ([`Env::action_bounds`] is `Some`).
    fn is_continuous(&self) -> bool {
        self.action_bounds().is_some()
    }
    /// The observation dimension.
    fn obs_dim(&self) -> usize {
        self.obs_names().len()
    }
    /// The number of discrete actions (of a continuous-action environment: the command's
    /// length).
    fn n_actions(&self) -> usize {
        self.action_names().len()
    }
    /// The step limit after which an episode is truncated.
    fn max_steps(&self) -> usize;
    /// The highest return an episode can have, when it is known and reachable (CartPole:
    /// one per step up to the step limit). A policy that scores it on every episode cannot
    /// be improved, so the reward refinement skips its search.
    fn max_return(&self) -> Option<f64> {
        None
    }
    /// Names of the internal state components accepted by [`Env::set_state`].
    fn state_names(&self) -> &'static [&'static str];
    /// Starts an episode. `Some(seed)` reseeds the environment's generator exactly as
    /// Gymnasium's `reset(seed=...)` does; `None` continues the current stream.
    /// Writes the first observation into `obs` (length [`Env::obs_dim`]).
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f64]);
    /// `reset(seed, options={"low": low, "high": high})`: starts an episode with custom
    /// bounds for the initial-state draws (`None` keeps a default bound). The default
    /// implementation supports only `(None, None)`, which is [`Env::reset`]; environments with
    /// Gymnasium-style reset bounds override it. Invalid bounds are [`EnvError::BadOption`].
    fn reset_with_bounds(
        &mut self,
        seed: Option<u64>,
        low: Option<f64>,
        high: Option<f64>,
        obs: &mut [f64],
    ) -> Result<(), EnvError> {
        if low.is_some() || high.is_some() {
            return Err(EnvError::BadOption(format!(
                "`{}` does not take reset bounds",
                self.id()
            )));
        }
        self.reset(seed, obs);
        Ok(())
    }
    /// Starts an episode from a given internal state (layout [`Env::state_names`]).
    fn set_state(&mut self, state: &[f64], obs: &mut [f64]) -> Result<(), EnvError>;
    /// The current internal state (layout [`Env::state_names`]).
    fn state(&self) -> Vec<f64>;
    /// Applies `action` and writes the next observation into `obs`. A continuous-action
    /// environment refuses it with [`EnvError::NeedsCommand`].
    fn step(&mut self, action: usize, obs: &mut [f64]) -> Result<StepResult, EnvError>;
    /// Applies the continuous `command` (one value per action name, clipped by the
    /// environment to [`Env::action_bounds`] as Gymnasium does) and writes the next
    /// observation into `obs`. A command of the wrong length is [`EnvError::BadCommand`];
    /// the default, for discrete-action environments, is [`EnvError::NeedsAction`].
    fn step_command(&mut self, command: &[f64], obs: &mut [f64]) -> Result<StepResult, EnvError> {
        let _ = (command, obs);
        Err(EnvError::NeedsAction {
            env: self.id().to_string(),
        })
    }
}

impl fmt::Debug for dyn Env {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Env").field("id", &self.id()).finish()
    }
}

/// The ids [`make`] accepts.
pub const ENV_IDS: &[&str] = &[
    "cartpole",
    "acrobot",
    "mountaincar",
    "industrial-benchmark",
    "pendulum",
    "mountaincar-continuous",
];

/// The ids of [`ENV_IDS`] whose actions are discrete.
pub const DISCRETE_ENV_IDS: &[&str] =
    &["cartpole", "acrobot", "mountaincar", "industrial-benchmark"];

/// The ids of [`ENV_IDS`] whose actions are continuous ([`Env::action_bounds`]).
pub const CONTINUOUS_ENV_IDS: &[&str] = &[pendulum::ID, mountaincar_continuous::ID];

/// Construction options for [`make`]. Fields an environment does not use are ignored.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvOptions {
    /// The step limit; `None` keeps the environment's default (CartPole 500, Acrobot 500,
    /// MountainCar 200, Pendulum 200, MountainCarContinuous 999). Must be at least 1, as in
    /// Gymnasium's `TimeLimit`.
    pub max_steps: Option<usize>,
    /// A dynamics variant: CartPole `default`/`euler` or `semi_implicit`; Acrobot
    /// `default`/`book` or `nips`; MountainCar, Pendulum and MountainCarContinuous only
    /// `default`. `None` means `default`.
    pub variant: Option<String>,
    /// Industrial Benchmark: the setpoint `p` (default 50.0).
    pub ib_setpoint: f64,
    /// Industrial Benchmark: keep the setpoint fixed (default true).
    pub ib_stationary: bool,
    /// Factor applied to the Industrial Benchmark's reward −cost (default 1.0). The EFS
    /// protocol uses 0.01, so that an episode's return is Σ −cost/100, the scale of the
    /// paper's tables. The classic-control tasks ignore it.
    pub ib_reward_scale: f64,
}

impl Default for EnvOptions {
    fn default() -> Self {
        Self {
            max_steps: None,
            variant: None,
            ib_setpoint: 50.0,
            ib_stationary: true,
            ib_reward_scale: 1.0,
        }
    }
}

/// Builds an environment from its registry id (see [`ENV_IDS`]).
pub fn make(id: &str, opts: &EnvOptions) -> Result<Box<dyn Env>, EnvError> {
    if opts.max_steps == Some(0) {
        return Err(EnvError::BadOption(
            "max_steps must be at least 1".to_string(),
        ));
    }
    let variant = opts.variant.as_deref().unwrap_or("default");
    let bad_variant =
        || EnvError::BadOption(format!("environment `{id}` has no variant `{variant}`"));
    match id {
        "cartpole" => {
            let integrator = match variant {
                "default" | "euler" => Integrator::Euler,
                "semi_implicit" => Integrator::SemiImplicit,
                _ => return Err(bad_variant()),
            };
            let env = CartPole::new()
                .with_integrator(integrator)
                .with_max_steps(opts.max_steps.unwrap_or(CartPole::DEFAULT_MAX_STEPS));
            Ok(Box::new(env))
        }
        "acrobot" => {
            let dynamics = match variant {
                "default" | "book" => Dynamics::Book,
                "nips" => Dynamics::Nips,
                _ => return Err(bad_variant()),
            };
            let env = Acrobot::new()
                .with_dynamics(dynamics)
                .with_max_steps(opts.max_steps.unwrap_or(Acrobot::DEFAULT_MAX_STEPS));
            Ok(Box::new(env))
        }
        "mountaincar" => {
            if variant != "default" {
                return Err(bad_variant());
            }
            let env = MountainCar::new()
                .with_max_steps(opts.max_steps.unwrap_or(MountainCar::DEFAULT_MAX_STEPS));
            Ok(Box::new(env))
        }
        pendulum::ID => {
            if variant != "default" {
                return Err(bad_variant());
            }
            let env = Pendulum::new()
                .with_max_steps(opts.max_steps.unwrap_or(Pendulum::DEFAULT_MAX_STEPS));
            Ok(Box::new(env))
        }
        mountaincar_continuous::ID => {
            if variant != "default" {
                return Err(bad_variant());
            }
            let env = MountainCarContinuous::new().with_max_steps(
                opts.max_steps
                    .unwrap_or(MountainCarContinuous::DEFAULT_MAX_STEPS),
            );
            Ok(Box::new(env))
        }
        ib::ID => {
            if variant != "default" {
                return Err(bad_variant());
            }
            let config = IbConfig {
                setpoint: opts.ib_setpoint,
                stationary: opts.ib_stationary,
                max_steps: opts.max_steps.unwrap_or(1000),
                reward_scale: opts.ib_reward_scale,
                ..IbConfig::default()
            };
            Ok(Box::new(IndustrialBenchmark::new(config)?))
        }
        _ => Err(EnvError::UnknownEnv(id.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn is_ident(s: &str) -> bool {
        let mut chars = s.chars();
        chars
            .next()
            .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
    }

    /// An environment that relies on the trait's default `reset_with_bounds`.
    struct Fixed(usize);

    impl Env for Fixed {
        fn id(&self) -> &'static str {
            "fixed"
        }
        fn obs_names(&self) -> &'static [&'static str] {
            &["k"]
        }
        fn action_names(&self) -> &'static [&'static str] {
            &["go"]
        }
        fn max_steps(&self) -> usize {
            1
        }
        fn state_names(&self) -> &'static [&'static str] {
            &["k"]
        }
        fn reset(&mut self, _seed: Option<u64>, obs: &mut [f64]) {
            self.0 += 1;
            obs[0] = self.0 as f64;
        }
        fn set_state(&mut self, _state: &[f64], _obs: &mut [f64]) -> Result<(), EnvError> {
            Ok(())
        }
        fn state(&self) -> Vec<f64> {
            vec![self.0 as f64]
        }
        fn step(&mut self, _action: usize, _obs: &mut [f64]) -> Result<StepResult, EnvError> {
            Ok(StepResult {
                reward: 0.0,
                terminated: true,
                truncated: true,
            })
        }
    }

    #[test]
    fn default_reset_with_bounds() {
        let mut env = Fixed(0);
        let mut obs = [0.0];
        env.reset_with_bounds(Some(1), None, None, &mut obs)
            .unwrap();
        assert_eq!(obs, [1.0]);
        assert!(matches!(
            env.reset_with_bounds(None, Some(0.0), None, &mut obs),
            Err(EnvError::BadOption(_))
        ));
        assert_eq!(obs, [1.0], "a rejected reset does not reset");
        let mut cp = make("cartpole", &EnvOptions::default()).unwrap();
        let mut obs = [0.0; 4];
        cp.reset_with_bounds(Some(3), Some(1.0), Some(1.0), &mut obs)
            .unwrap();
        assert_eq!(cp.state(), vec![1.0; 4]);
        assert!(
            cp.reset_with_bounds(None, Some(2.0), Some(1.0), &mut obs)
                .is_err()
        );
        assert_eq!(cp.state(), vec![1.0; 4]);
    }

    #[test]
    fn registry() {
        let dims = [
            ("cartpole", 4, 2, 500),
            ("acrobot", 6, 3, 500),
            ("mountaincar", 2, 3, 200),
            ("industrial-benchmark", 6, 27, 1000),
            ("pendulum", 3, 1, 200),
            ("mountaincar-continuous", 2, 1, 999),
        ];
        assert_eq!(ENV_IDS.len(), dims.len());
        for (id, obs_dim, n_actions, max_steps) in dims {
            assert!(ENV_IDS.contains(&id));
            let env = make(id, &EnvOptions::default()).unwrap();
            assert_eq!(env.id(), id);
            assert_eq!(env.obs_dim(), obs_dim);
            assert_eq!(env.n_actions(), n_actions);
            assert_eq!(env.max_steps(), max_steps);
            for name in env
                .obs_names()
                .iter()
                .chain(env.action_names())
                .chain(env.state_names())
            {
                assert!(is_ident(name), "{id}: {name}");
            }
            let opts = EnvOptions {
                max_steps: Some(17),
                ..EnvOptions::default()
            };
            assert_eq!(make(id, &opts).unwrap().max_steps(), 17);
            let zero = EnvOptions {
                max_steps: Some(0),
                ..EnvOptions::default()
            };
            assert!(matches!(make(id, &zero), Err(EnvError::BadOption(_))));
            let odd = EnvOptions {
                variant: Some("odd".into()),
                ..EnvOptions::default()
            };
            assert!(matches!(make(id, &odd), Err(EnvError::BadOption(_))));
        }
        let v = |s: &str| EnvOptions {
            variant: Some(s.into()),
            ..EnvOptions::default()
        };
        assert!(make("cartpole", &v("semi_implicit")).is_ok());
        assert!(make("acrobot", &v("nips")).is_ok());
        assert!(make("mountaincar", &v("nips")).is_err());
        assert_eq!(
            make("pong", &EnvOptions::default()).unwrap_err(),
            EnvError::UnknownEnv("pong".into())
        );
        assert!(
            EnvError::UnknownEnv("pong".into())
                .to_string()
                .ends_with("pendulum, mountaincar-continuous)")
        );
        for id in ENV_IDS {
            let env = make(id, &EnvOptions::default()).unwrap();
            let continuous = CONTINUOUS_ENV_IDS.contains(id);
            assert_eq!(env.is_continuous(), continuous, "{id}");
            assert_eq!(DISCRETE_ENV_IDS.contains(id), !continuous, "{id}");
        }
        assert_eq!(
            ENV_IDS.len(),
            DISCRETE_ENV_IDS.len() + CONTINUOUS_ENV_IDS.len()
        );
        let p = make("pendulum", &EnvOptions::default()).unwrap();
        assert_eq!(p.obs_names(), ["cos_theta", "sin_theta", "theta_dot"]);
        assert_eq!(p.action_names(), ["torque"]);
        assert_eq!(p.action_bounds(), Some(&[[-2.0, 2.0]][..]));
        assert_eq!(p.state_names(), ["theta", "theta_dot"]);
        assert_eq!(p.max_return(), None);
        let m = make("mountaincar-continuous", &EnvOptions::default()).unwrap();
        assert_eq!(m.obs_names(), ["position", "velocity"]);
        assert_eq!(m.action_names(), ["force"]);
        assert_eq!(m.action_bounds(), Some(&[[-1.0, 1.0]][..]));
        assert_eq!(m.max_return(), None);
        // A discrete environment refuses commands.
        let mut cp = make("cartpole", &EnvOptions::default()).unwrap();
        let mut obs = [0.0; 4];
        cp.reset(Some(0), &mut obs);
        assert_eq!(cp.action_bounds(), None);
        assert_eq!(
            cp.step_command(&[0.0], &mut obs).unwrap_err(),
            EnvError::NeedsAction {
                env: "cartpole".into()
            }
        );
        let scaled = EnvOptions {
            ib_reward_scale: 0.01,
            max_steps: Some(3),
            ..EnvOptions::default()
        };
        let mut ib = make("industrial-benchmark", &scaled).unwrap();
        assert_eq!((ib.obs_dim(), ib.n_actions(), ib.max_steps()), (6, 27, 3));
        let mut obs = [0.0; 6];
        ib.reset(Some(0), &mut obs);
        let r = ib.step(13, &mut obs).unwrap();
        assert_eq!(
            r.reward.to_bits(),
            (-(3.0 * obs[4] + obs[5]) * 0.01).to_bits(),
            "reward = -cost/100"
        );
        assert_eq!(EnvOptions::default().ib_setpoint, 50.0);
        assert!(EnvOptions::default().ib_stationary);
    }
}
