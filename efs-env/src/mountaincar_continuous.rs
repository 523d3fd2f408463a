//! MountainCarContinuous-v0, a bit-exact port of Gymnasium 1.4.0 for float64 commands
//! (`tests/reference/golden/continuous_control/README.md`).
//!
//! Gymnasium's `step` mixes numpy float32 and float64 scalars with Python floats, and under
//! numpy 2's promotion rules (NEP 50) the type of each intermediate decides the precision of
//! the next operation: the state is float32 after every step (float64 after a reset), a
//! command within the bounds is a float64, a clipped one a Python float. [`Num`] carries
//! each value with its type, so the port does what numpy does.

use super::episode::{Episode, check_state};
use super::npmath::pow2;
use super::pendulum::single_command;
use super::seeding::{Pcg64, reset_bounds};
use super::{Env, EnvError, StepResult};

/// The registry id.
pub const ID: &str = "mountaincar-continuous";

const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;
const MAX_SPEED: f64 = 0.07;
const POWER: f64 = 0.0015;

/// A number in Gymnasium's arithmetic and its type.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Num {
    /// A `numpy.float64`.
    F64(f64),
    /// A `numpy.float32`.
    F32(f32),
    /// A Python float or int: "weak", it takes the type of a numpy operand.
    Py(f64),
}

use Num::{F32, F64, Py};

impl Num {
    fn value(self) -> f64 {
        match self {
            F64(x) | Py(x) => x,
            F32(x) => f64::from(x),
        }
    }

    /// Both operands in the type numpy computes `self op other` in: `Some` for float32.
    fn f32_pair(self, other: Num) -> Option<(f32, f32)> {
        match (self, other) {
            (F32(a), F32(b)) => Some((a, b)),
            (F32(a), Py(b)) => Some((a, b as f32)),
            (Py(a), F32(b)) => Some((a as f32, b)),
            _ => None,
        }
    }

    /// The type of `self op other`, for a result computed in binary64 when neither is float32.
    fn wide(self, other: Num, x: f64) -> Num {
        match (self, other) {
            (Py(_), Py(_)) => Py(x),
            _ => F64(x),
        }
    }

    fn add(self, other: Num) -> Num {
        match self.f32_pair(other) {
            Some((a, b)) => F32(a + b),
            None => self.wide(other, self.value() + other.value()),
        }
    }

    fn sub(self, other: Num) -> Num {
        match self.f32_pair(other) {
            Some((a, b)) => F32(a - b),
            None => self.wide(other, self.value() - other.value()),
        }
    }

    fn mul(self, other: Num) -> Num {
        match self.f32_pair(other) {
            Some((a, b)) => F32(a * b),
            None => self.wide(other, self.value() * other.value()),
        }
    }

    fn gt(self, other: Num) -> bool {
        match self.f32_pair(other) {
            Some((a, b)) => a > b,
            None => self.value() > other.value(),
        }
    }

    fn lt(self, other: Num) -> bool {
        other.gt(self)
    }

    fn ge(self, other: Num) -> bool {
        match self.f32_pair(other) {
            Some((a, b)) => a >= b,
            None => self.value() >= other.value(),
        }
    }

    fn eq(self, other: Num) -> bool {
        match self.f32_pair(other) {
            Some((a, b)) => a == b,
            None => self.value() == other.value(),
        }
    }
}

/// MountainCarContinuous-v0: drive an under-powered car up the right hill with a continuous
/// force in `[−1, 1]`.
///
/// The reward is 100 on reaching the goal (position ≥ 0.45 with velocity ≥ 0), minus
/// `0.1 a²` of the command as given (not clipped) on every step; episodes are truncated at
/// 999 steps.
#[derive(Debug, Clone)]
pub struct MountainCarContinuous {
    position: Num,
    velocity: Num,
    goal_velocity: f64,
    episode: Episode,
}

impl Default for MountainCarContinuous {
    fn default() -> Self {
        Self::new()
    }
}

impl MountainCarContinuous {
    /// The default step limit of MountainCarContinuous-v0.
    pub const DEFAULT_MAX_STEPS: usize = 999;
    /// The goal position.
    pub const GOAL_POSITION: f64 = 0.45;
    /// The command bounds: a force in `[−1, 1]`.
    pub const MAX_ACTION: f64 = 1.0;
    /// The default reset bounds of the position (the velocity starts at 0).
    pub const DEFAULT_RESET_BOUNDS: (f64, f64) = (-0.6, -0.4);
    /// The state and observation names.
    pub const STATE_NAMES: &'static [&'static str] = &["position", "velocity"];
    /// The command's name.
    pub const ACTION_NAMES: &'static [&'static str] = &["force"];
    /// The command's bounds (Gymnasium's action space, `Box(−1, 1, (1,))`).
    pub const ACTION_BOUNDS: &'static [[f64; 2]] = &[[-Self::MAX_ACTION, Self::MAX_ACTION]];

    /// A MountainCarContinuous-v0 with the default limit (999) and `goal_velocity = 0`.
    pub fn new() -> Self {
        Self {
            position: F64(0.0),
            velocity: F64(0.0),
            goal_velocity: 0.0,
            episode: Episode::new(Self::DEFAULT_MAX_STEPS),
        }
    }

    /// Sets the step limit.
    pub fn with_max_steps(mut self, max_steps: usize) -> Self {
        self.episode.max_steps = max_steps;
        self
    }

    /// Sets the constructor argument `goal_velocity` (default 0).
    pub fn with_goal_velocity(mut self, goal_velocity: f64) -> Self {
        self.goal_velocity = goal_velocity;
        self
    }

    /// The step limit.
    pub fn max_steps(&self) -> usize {
        self.episode.max_steps
    }

    /// The state `(position, velocity)`.
    pub fn state(&self) -> [f64; 2] {
        [self.position.value(), self.velocity.value()]
    }

    /// The reset generator, if the environment has been seeded.
    pub fn rng(&self) -> Option<&Pcg64> {
        self.episode.rng()
    }

    /// Replaces the reset generator (the next `reset(None)` draws from it).
    pub fn set_rng(&mut self, rng: Pcg64) {
        self.episode.set_rng(rng);
    }

    /// Overrides the elapsed-step counter, e.g. to resume an episode from a recorded state.
    pub fn set_elapsed_steps(&mut self, elapsed: usize) {
        self.episode.elapsed = elapsed;
    }

    /// Starts an episode from a state as a step leaves it: float32 position and velocity
    /// (what Gymnasium's state is after every step, which decides the next step's
    /// arithmetic). Values that are not float32 are [`EnvError::BadState`].
    pub fn set_stepped_state(&mut self, state: &[f64], obs: &mut [f64]) -> Result<(), EnvError> {
        check_state(state, Self::STATE_NAMES)?;
        let narrow = [state[0] as f32, state[1] as f32];
        for (k, (&v, &n)) in state.iter().zip(&narrow).enumerate() {
            if f64::from(n).to_bits() != v.to_bits() {
                return Err(EnvError::BadState(format!(
                    "component {k} ({}) is not a float32 value: {v:e}",
                    Self::STATE_NAMES[k]
                )));
            }
        }
        self.position = F32(narrow[0]);
        self.velocity = F32(narrow[1]);
        self.episode.start();
        self.write_obs(obs);
        Ok(())
    }

    /// `reset(seed=seed, options={"low": low, "high": high})`: the position from
    /// `uniform(low, high)` (defaults −0.6 and −0.4), the velocity 0, both float64 until the
    /// first step. Invalid bounds are [`EnvError::BadOption`].
    ///
    /// # Panics
    /// If `obs` is shorter than 2.
    pub fn reset_with_bounds(
        &mut self,
        seed: Option<u64>,
        low: Option<f64>,
        high: Option<f64>,
        obs: &mut [f64],
    ) -> Result<(), EnvError> {
        let (lo, hi) = reset_bounds(
            low,
            high,
            Self::DEFAULT_RESET_BOUNDS.0,
            Self::DEFAULT_RESET_BOUNDS.1,
        )?;
        let rng = self.episode.reset_rng(seed);
        self.position = F64(rng.uniform(lo, hi));
        self.velocity = F64(0.0);
        self.episode.start();
        self.write_obs(obs);
        Ok(())
    }

    /// `reset(seed=seed)` with the default bounds.
    ///
    /// # Panics
    /// If `obs` is shorter than 2.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f64]) {
        // The default bounds are always valid.
        let _ = self.reset_with_bounds(seed, None, None, obs);
    }

    fn write_obs(&self, obs: &mut [f64]) {
        for (o, v) in obs[..2].iter_mut().zip(self.state()) {
            *o = f64::from(v as f32);
        }
    }

    /// One step with the force `a` (clipped to ±1 in the dynamics; the reward's penalty is
    /// of `a` itself); writes the next observation into `obs`. Stepping before a reset or
    /// after the goal is [`EnvError::NeedsReset`].
    ///
    /// # Panics
    /// If `obs` is shorter than 2.
    pub fn step(&mut self, a: f64, obs: &mut [f64]) -> Result<StepResult, EnvError> {
        self.episode.check_running()?;
        let (mut position, mut velocity) = (self.position, self.velocity);
        // `min(max(action[0], -1.0), 1.0)`: Python's max and min return an argument.
        let mut force = F64(a);
        if Py(-Self::MAX_ACTION).gt(force) {
            force = Py(-Self::MAX_ACTION);
        }
        if Py(Self::MAX_ACTION).lt(force) {
            force = Py(Self::MAX_ACTION);
        }
        // `force * power - 0.0025 * math.cos(3 * position)`; math.cos returns a Python float.
        let cos = Py(Py(3.0).mul(position).value().cos());
        velocity = velocity.add(force.mul(Py(POWER)).sub(Py(0.0025).mul(cos)));
        if velocity.gt(Py(MAX_SPEED)) {
            velocity = Py(MAX_SPEED);
        }
        if velocity.lt(Py(-MAX_SPEED)) {
            velocity = Py(-MAX_SPEED);
        }
        position = position.add(velocity);
        if position.gt(Py(MAX_POSITION)) {
            position = Py(MAX_POSITION);
        }
        if position.lt(Py(MIN_POSITION)) {
            position = Py(MIN_POSITION);
        }
        if position.eq(Py(MIN_POSITION)) && velocity.lt(Py(0.0)) {
            velocity = Py(0.0);
        }
        let terminated =
            position.ge(Py(Self::GOAL_POSITION)) && velocity.ge(Py(self.goal_velocity));
        let base = if terminated { 100.0 } else { 0.0 };
        let reward = base - pow2(a) * 0.1;
        // `np.array([position, velocity], dtype=np.float32)`.
        self.position = F32(position.value() as f32);
        self.velocity = F32(velocity.value() as f32);
        let truncated = self.episode.finish_step(terminated);
        self.write_obs(obs);
        Ok(StepResult {
            reward,
            terminated,
            truncated,
        })
    }
}

impl Env for MountainCarContinuous {
    fn id(&self) -> &'static str {
        ID
    }

    fn obs_names(&self) -> &'static [&'static str] {
        Self::STATE_NAMES
    }

    fn action_names(&self) -> &'static [&'static str] {
        Self::ACTION_NAMES
    }

    fn action_bounds(&self) -> Option<&'static [[f64; 2]]> {
        Some(Self::ACTION_BOUNDS)
    }

    fn max_steps(&self) -> usize {
        self.episode.max_steps
    }

    fn state_names(&self) -> &'static [&'static str] {
        Self::STATE_NAMES
    }

    /// # Panics
    /// If `obs` is shorter than 2.
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f64]) {
        MountainCarContinuous::reset(self, seed, obs);
    }

    fn reset_with_bounds(
        &mut self,
        seed: Option<u64>,
        low: Option<f64>,
        high: Option<f64>,
        obs: &mut [f64],
    ) -> Result<(), EnvError> {
        MountainCarContinuous::reset_with_bounds(self, seed, low, high, obs)
    }

    /// Starts an episode from `(position, velocity)` as float64 values, as a reset leaves
    /// them (finite values; not clipped). [`MountainCarContinuous::set_stepped_state`]
    /// starts from a state as a step leaves it.
    fn set_state(&mut self, state: &[f64], obs: &mut [f64]) -> Result<(), EnvError> {
        check_state(state, Self::STATE_NAMES)?;
        self.position = F64(state[0]);
        self.velocity = F64(state[1]);
        self.episode.start();
        self.write_obs(obs);
        Ok(())
    }

    fn state(&self) -> Vec<f64> {
        MountainCarContinuous::state(self).to_vec()
    }

    /// Refused: MountainCarContinuous is stepped with a command ([`Env::step_command`]).
    fn step(&mut self, _action: usize, _obs: &mut [f64]) -> Result<StepResult, EnvError> {
        Err(EnvError::NeedsCommand { env: ID.into() })
    }

    /// [`MountainCarContinuous::step`] with `command[0]`, the force (a NaN goes through,
    /// as in Gymnasium).
    fn step_command(&mut self, command: &[f64], obs: &mut [f64]) -> Result<StepResult, EnvError> {
        let a = single_command(ID, command)?;
        MountainCarContinuous::step(self, a, obs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_promote_as_numpy_2_does() {
        // float32 with a Python float: float32 arithmetic.
        assert_eq!(F32(0.1).add(Py(0.2)), F32(0.1f32 + 0.2f32));
        // float32 with float64: float64.
        assert_eq!(F32(0.1).add(F64(0.2)), F64(f64::from(0.1f32) + 0.2));
        assert_eq!(Py(0.1).add(Py(0.2)), Py(0.1 + 0.2));
        // A comparison with a Python float rounds it to float32 too.
        assert!(F32(0.45).ge(Py(0.45)));
        assert!(!F64(f64::from(0.45f32)).ge(Py(0.45)));
    }

    #[test]
    fn the_goal_terminates_and_steps_after_it_are_refused() {
        let mut env = MountainCarContinuous::new();
        let mut obs = [0.0; 2];
        env.reset(Some(0), &mut obs);
        let mut ret = 0.0;
        let mut done = false;
        for _ in 0..999 {
            let a = if obs[1] >= 0.0 { 1.0 } else { -1.0 };
            let r = env.step(a, &mut obs).unwrap();
            ret += r.reward;
            if r.terminated {
                done = true;
                break;
            }
        }
        assert!(done && ret > 80.0, "{ret}");
        assert!(matches!(
            env.step(0.0, &mut obs),
            Err(EnvError::NeedsReset(_))
        ));
    }

    #[test]
    fn behind_the_trait() {
        let mut env = MountainCarContinuous::new();
        let mut obs = [0.0; 2];
        let dyn_env: &mut dyn Env = &mut env;
        assert_eq!(dyn_env.action_bounds(), Some(&[[-1.0, 1.0]][..]));
        dyn_env.reset(Some(0), &mut obs);
        assert_eq!(
            dyn_env.step(2, &mut obs).unwrap_err(),
            EnvError::NeedsCommand { env: ID.into() }
        );
        assert!(matches!(
            dyn_env.step_command(&[], &mut obs),
            Err(EnvError::BadCommand { got: 0, .. })
        ));
        // The penalty is of the command as given, the dynamics of the clipped one.
        let r = dyn_env.step_command(&[3.0], &mut obs).unwrap();
        assert_eq!(r.reward, -(3.0f64.powi(2)) * 0.1);
        assert!(
            dyn_env
                .reset_with_bounds(None, Some(1.0), Some(0.0), &mut obs)
                .is_err()
        );
        dyn_env.set_state(&[-0.5, 0.0], &mut obs).unwrap();
        assert_eq!(dyn_env.state(), vec![-0.5, 0.0]);
        assert!(dyn_env.set_state(&[0.0, f64::INFINITY], &mut obs).is_err());
        assert!(matches!(
            env.set_stepped_state(&[0.1, 0.0], &mut obs),
            Err(EnvError::BadState(_))
        ));
        env.set_stepped_state(&[f64::from(0.1f32), 0.0], &mut obs)
            .unwrap();
        assert_eq!(env.position, F32(0.1));
    }
}
