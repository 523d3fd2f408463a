//! Where the evaluator's environments come from: the one interface for the native ports and
//! the Gymnasium bridge ([`crate::gym`]).
//!
//! An [`EnvSource`] describes its environment ([`EnvSpec`], names known at run time) and
//! hands out [`EnvBatch`]es: `count` fresh environment instances stepped together, the shape
//! of a lockstep rollout (the `rollout` module) and of one bridge message per step. No stage
//! of the pipeline needs to know which kind of source it runs.

use std::fmt;

use crate::{Env, EnvError, EnvOptions, StepResult, make};

/// The most episodes a native lockstep batch holds.
pub const MAX_BATCH: usize = 64;

/// The batch size a native rollout uses for `episodes` episodes: up to [`MAX_BATCH`], and
/// small enough that there are at least eight batches to share out among threads. It
/// depends on the number of episodes only, and the results on neither.
pub fn batch_size(episodes: usize) -> usize {
    episodes.div_ceil(8).clamp(1, MAX_BATCH)
}

/// What a rollout needs to know of an environment, known at run time.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvSpec {
    /// The id the environment was opened with (`cartpole`, `gym:LunarLander-v3`, ...).
    pub id: String,
    /// The observation names, in order (safe identifiers).
    pub obs_names: Vec<String>,
    /// The discrete actions' names, in order (safe identifiers); for continuous actions,
    /// the command's components.
    pub action_names: Vec<String>,
    /// `None` for discrete actions; for continuous ones, `[low, high]` per action name
    /// ([`Env::action_bounds`]).
    pub action_bounds: Option<Vec<[f64; 2]>>,
    /// The step limit after which an episode is truncated.
    pub max_steps: usize,
    /// The highest return an episode can have, when known and reachable ([`Env::max_return`]).
    pub max_return: Option<f64>,
}

impl EnvSpec {
    /// The spec of a native environment.
    pub fn of(env: &dyn Env) -> EnvSpec {
        EnvSpec {
            id: env.id().to_string(),
            obs_names: env.obs_names().iter().map(|s| s.to_string()).collect(),
            action_names: env.action_names().iter().map(|s| s.to_string()).collect(),
            action_bounds: env.action_bounds().map(<[[f64; 2]]>::to_vec),
            max_steps: env.max_steps(),
            max_return: env.max_return(),
        }
    }

    /// The observation dimension.
    pub fn obs_dim(&self) -> usize {
        self.obs_names.len()
    }

    /// The number of discrete actions (for continuous actions: the command's length).
    pub fn n_actions(&self) -> usize {
        self.action_names.len()
    }

    /// Whether the actions are continuous (a command, [`EnvSpec::action_bounds`]).
    pub fn is_continuous(&self) -> bool {
        self.action_bounds.is_some()
    }

    /// The length of a command (the number of action names).
    pub fn action_dim(&self) -> usize {
        self.action_names.len()
    }

    /// The observation names as `&str`s.
    pub fn obs_refs(&self) -> Vec<&str> {
        self.obs_names.iter().map(String::as_str).collect()
    }

    /// The action names as `&str`s.
    pub fn action_refs(&self) -> Vec<&str> {
        self.action_names.iter().map(String::as_str).collect()
    }
}

/// `count` environment instances stepped together. Slot `i` is its own instance: its
/// episode depends only on its reset seed and the actions it is given.
pub trait EnvBatch {
    /// The number of slots.
    fn len(&self) -> usize;
    /// Whether the batch has no slots.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Starts an episode in every slot, slot `i` from `reset(seed = seeds[i])`, and writes
    /// the first observations row after row into `obs` (`seeds.len()` rows).
    fn reset(&mut self, seeds: &[u64], obs: &mut [f64]) -> Result<(), EnvError>;
    /// Steps the slots `slots` (each at most once, in any order) with `actions`, writing
    /// their next observations row after row into `obs` and their step results into `out`,
    /// in the order of `slots`. On an error, the first slot (in `slots`' order) that failed
    /// is named by the error's index.
    fn step(
        &mut self,
        slots: &[usize],
        actions: &[usize],
        obs: &mut [f64],
        out: &mut [StepResult],
    ) -> Result<(), (usize, EnvError)>;
    /// [`EnvBatch::step`] with continuous commands: `commands` holds one command of
    /// `action_dim` values per slot of `slots`, row after row ([`Env::step_command`]). The
    /// default refuses with [`EnvError::Unsupported`].
    fn step_commands(
        &mut self,
        slots: &[usize],
        commands: &[f64],
        obs: &mut [f64],
        out: &mut [StepResult],
    ) -> Result<(), (usize, EnvError)> {
        let _ = (slots, commands, obs, out);
        Err((
            0,
            EnvError::Unsupported("this environment batch does not take commands".into()),
        ))
    }
}

/// A source of environments: a spec and fresh batches of instances. Shared by the threads
/// of a rollout, each of which takes batches of its own.
pub trait EnvSource: Send + Sync {
    /// The environment's spec.
    fn spec(&self) -> &EnvSpec;
    /// `count` fresh instances (not yet reset).
    fn batch(&self, count: usize) -> Result<Box<dyn EnvBatch + '_>, EnvError>;
    /// The lockstep batch size for `episodes` episodes. The results do not depend on it
    /// (episode i is seed S + i in its own instance); a source whose steps cost a message
    /// wants few, large batches.
    fn batch_size(&self, episodes: usize) -> usize {
        batch_size(episodes)
    }
}

/// One instance of a source, stepped alone: what a learner that acts step by step (a DQN)
/// needs from a native port or the bridge. Every [`Single::reset`] starts an episode in a
/// fresh instance state, as `reset(seed=...)` does.
pub struct Single<'a> {
    batch: Box<dyn EnvBatch + 'a>,
    result: [StepResult; 1],
}

impl<'a> Single<'a> {
    /// One instance of `source`.
    pub fn new(source: &'a dyn EnvSource) -> Result<Single<'a>, EnvError> {
        Ok(Single {
            batch: source.batch(1)?,
            result: [StepResult::default()],
        })
    }

    /// Starts an episode with `reset(seed)`, writing its first observation into `obs`.
    pub fn reset(&mut self, seed: u64, obs: &mut [f64]) -> Result<(), EnvError> {
        self.batch.reset(&[seed], obs)
    }

    /// Takes `action`, writing the next observation into `obs`.
    pub fn step(&mut self, action: usize, obs: &mut [f64]) -> Result<StepResult, EnvError> {
        self.batch
            .step(&[0], &[action], obs, &mut self.result)
            .map_err(|(_, e)| e)?;
        Ok(self.result[0])
    }
}

impl fmt::Debug for dyn EnvSource + '_ {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("EnvSource")
            .field("id", &self.spec().id)
            .finish()
    }
}

/// Native environments, built by a closure.
pub struct Native<F> {
    make: F,
    spec: EnvSpec,
}

impl<F> Native<F>
where
    F: Fn() -> Box<dyn Env> + Sync + Send,
{
    /// The source whose instances `make` builds (it is called once here for the spec).
    pub fn new(make: F) -> Native<F> {
        let spec = EnvSpec::of(make().as_ref());
        Native { make, spec }
    }
}

/// The native environment `id` with `opts` ([`make`]), as a source.
pub fn native(
    id: &str,
    opts: &EnvOptions,
) -> Result<Native<impl Fn() -> Box<dyn Env> + Sync + Send + use<>>, EnvError> {
    make(id, opts)?;
    let (id, opts) = (id.to_string(), opts.clone());
    Ok(Native::new(move || {
        make(&id, &opts).expect("the options were checked when the source was made")
    }))
}

impl<F> EnvSource for Native<F>
where
    F: Fn() -> Box<dyn Env> + Sync + Send,
{
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn batch(&self, count: usize) -> Result<Box<dyn EnvBatch + '_>, EnvError> {
        Ok(Box::new(NativeBatch {
            envs: (0..count).map(|_| (self.make)()).collect(),
            dim: self.spec.obs_dim(),
            action_dim: self.spec.action_dim(),
        }))
    }
}

struct NativeBatch {
    envs: Vec<Box<dyn Env>>,
    dim: usize,
    action_dim: usize,
}

impl EnvBatch for NativeBatch {
    fn len(&self) -> usize {
        self.envs.len()
    }

    fn reset(&mut self, seeds: &[u64], obs: &mut [f64]) -> Result<(), EnvError> {
        let d = self.dim;
        for (i, (env, &s)) in self.envs.iter_mut().zip(seeds).enumerate() {
            env.reset(Some(s), &mut obs[i * d..(i + 1) * d]);
        }
        Ok(())
    }

    fn step(
        &mut self,
        slots: &[usize],
        actions: &[usize],
        obs: &mut [f64],
        out: &mut [StepResult],
    ) -> Result<(), (usize, EnvError)> {
        let d = self.dim;
        for (k, (&e, &a)) in slots.iter().zip(actions).enumerate() {
            out[k] = self.envs[e]
                .step(a, &mut obs[k * d..(k + 1) * d])
                .map_err(|err| (k, err))?;
        }
        Ok(())
    }
    fn step_commands(
        &mut self,
        slots: &[usize],
        commands: &[f64],
        obs: &mut [f64],
        out: &mut [StepResult],
    ) -> Result<(), (usize, EnvError)> {
        let (d, a) = (self.dim, self.action_dim);
        if commands.len() != slots.len() * a {
            let env = self.envs.first().map_or("", |e| e.id()).to_string();
            return Err((
                0,
                EnvError::BadCommand {
                    env,
                    expected: a,
                    got: commands.len() / slots.len().max(1),
                },
            ));
        }
        for (k, (&e, c)) in slots
            .iter()
            .zip(commands.chunks_exact(a.max(1)))
            .enumerate()
        {
            out[k] = self.envs[e]
                .step_command(c, &mut obs[k * d..(k + 1) * d])
                .map_err(|err| (k, err))?;
        }
        Ok(())
    }
}
