//! Environments: the control tasks a policy is judged on.
//!
//! Every environment implements [`Env`]: a discrete-action, episodic task with named
//! observations and actions. Observations are written into a caller-owned buffer so that
//! a rollout allocates nothing per step.

use std::fmt;

pub mod ib;

/// What one call to [`Env::step`] returns besides the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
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
        "unknown environment `{0}` (known: cartpole, acrobot, mountaincar, industrial-benchmark)"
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
}

/// A discrete-action episodic environment.
///
/// The protocol follows Gymnasium's `make` wrapper stack: `reset` starts an episode and
/// zeroes the step counter; `step` advances it and reports truncation when the counter reaches
/// [`Env::max_steps`].
pub trait Env: Send {
    /// The registry id (`cartpole`, `acrobot`, ...).
    fn id(&self) -> &'static str;
    /// Names of the observation components, in order (plain ASCII identifiers).
    fn obs_names(&self) -> &'static [&'static str];
    /// Names of the discrete actions, in order (plain ASCII identifiers).
    fn action_names(&self) -> &'static [&'static str];
    /// The observation dimension.
    fn obs_dim(&self) -> usize {
        self.obs_names().len()
    }
    /// The number of discrete actions.
    fn n_actions(&self) -> usize {
        self.action_names().len()
    }
    /// The step limit after which an episode is truncated.
    fn max_steps(&self) -> usize;
    /// Names of the internal state components accepted by [`Env::set_state`].
    fn state_names(&self) -> &'static [&'static str];
    /// Starts an episode. `Some(seed)` reseeds the environment's generator exactly as
    /// Gymnasium's `reset(seed=...)` does; `None` continues the current stream.
    /// Writes the first observation into `obs` (length [`Env::obs_dim`]).
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f64]);
    /// Starts an episode from a given internal state (layout [`Env::state_names`]).
    fn set_state(&mut self, state: &[f64], obs: &mut [f64]) -> Result<(), EnvError>;
    /// The current internal state (layout [`Env::state_names`]).
    fn state(&self) -> Vec<f64>;
    /// Applies `action` and writes the next observation into `obs`.
    fn step(&mut self, action: usize, obs: &mut [f64]) -> Result<StepResult, EnvError>;
}

impl fmt::Debug for dyn Env {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Env").field("id", &self.id()).finish()
    }
}
