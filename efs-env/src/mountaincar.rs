//! MountainCar-v0, a bit-exact port of Gymnasium 1.4.0 (SPEC §3).

use super::episode::{Episode, check_state, write_f32_obs};
use super::npmath::clip;
use super::seeding::{Pcg64, reset_bounds};
use super::{Env, EnvError, StepResult};

const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;
const MAX_SPEED: f64 = 0.07;
const FORCE: f64 = 0.001;
const GRAVITY: f64 = 0.0025;

/// MountainCar-v0: drive an under-powered car up the right hill by rocking it.
///
/// State `(position, velocity)` in binary64; the observation is the state rounded to float32.
/// Reward −1 on every step, including the terminating one.
///
/// Stepping before the first reset or after a terminating step returns
/// [`EnvError::NeedsReset`]; stepping after truncation is allowed, as in Gymnasium.
#[derive(Debug, Clone)]
pub struct MountainCar {
    state: [f64; 2],
    goal_velocity: f64,
    episode: Episode,
}

impl Default for MountainCar {
    fn default() -> Self {
        Self::new()
    }
}

impl MountainCar {
    /// The default step limit of MountainCar-v0.
    pub const DEFAULT_MAX_STEPS: usize = 200;
    /// The goal position (the episode terminates at `position ≥ 0.5` with
    /// `velocity ≥ goal_velocity`).
    pub const GOAL_POSITION: f64 = 0.5;
    /// The default reset bounds of the position (the velocity starts at 0).
    pub const DEFAULT_RESET_BOUNDS: (f64, f64) = (-0.6, -0.4);
    const STATE_NAMES: &'static [&'static str] = &["position", "velocity"];
    const ACTION_NAMES: &'static [&'static str] = &["accel_left", "no_accel", "accel_right"];

    /// A MountainCar-v0 with the default limit (200) and `goal_velocity = 0`. Call
    /// [`Env::reset`] before stepping.
    pub fn new() -> Self {
        Self {
            state: [0.0; 2],
            goal_velocity: 0.0,
            episode: Episode::new(Self::DEFAULT_MAX_STEPS),
        }
    }

    /// Sets the step limit (a limit of 0 truncates on the first step, like 1).
    pub fn with_max_steps(mut self, max_steps: usize) -> Self {
        self.episode.max_steps = max_steps;
        self
    }

    /// Sets the constructor argument `goal_velocity` (default 0).
    pub fn with_goal_velocity(mut self, goal_velocity: f64) -> Self {
        self.goal_velocity = goal_velocity;
        self
    }

    /// Changes the step limit (takes effect on the next step).
    pub fn set_max_steps(&mut self, max_steps: usize) {
        self.episode.max_steps = max_steps;
    }

    /// Steps taken in the current episode (TimeLimit's elapsed counter).
    pub fn elapsed_steps(&self) -> usize {
        self.episode.elapsed
    }

    /// Overrides the elapsed counter, e.g. to resume an episode from a recorded state.
    pub fn set_elapsed_steps(&mut self, elapsed: usize) {
        self.episode.elapsed = elapsed;
    }

    /// The reset generator, if the environment has been seeded.
    pub fn rng(&self) -> Option<&Pcg64> {
        self.episode.rng()
    }

    /// Replaces the reset generator (the next `reset(None)` draws from it).
    pub fn set_rng(&mut self, rng: Pcg64) {
        self.episode.set_rng(rng);
    }

    /// `reset(seed=seed, options={"low": low, "high": high})`: the position is drawn from
    /// `uniform(low, high)` (defaults −0.6 and −0.4) and the velocity is 0. `low > high` or a
    /// non-finite range is [`EnvError::BadOption`] and leaves the environment untouched.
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
        self.state = [rng.uniform(lo, hi), 0.0];
        self.episode.start();
        write_f32_obs(&self.state, obs);
        Ok(())
    }

    /// One step of the dynamics; returns `terminated`.
    #[inline]
    fn advance(&mut self, action: usize) -> bool {
        let [mut position, mut velocity] = self.state;
        let push = (action as f64 - 1.0) * FORCE;
        velocity += push + (3.0 * position).cos() * -GRAVITY;
        velocity = clip(velocity, -MAX_SPEED, MAX_SPEED);
        position += velocity;
        position = clip(position, MIN_POSITION, MAX_POSITION);
        if position == MIN_POSITION && velocity < 0.0 {
            velocity = 0.0;
        }
        self.state = [position, velocity];
        position >= Self::GOAL_POSITION && velocity >= self.goal_velocity
    }
}

impl Env for MountainCar {
    fn id(&self) -> &'static str {
        "mountaincar"
    }

    fn obs_names(&self) -> &'static [&'static str] {
        Self::STATE_NAMES
    }

    fn action_names(&self) -> &'static [&'static str] {
        Self::ACTION_NAMES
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
        // The default bounds are always valid.
        let _ = self.reset_with_bounds(seed, None, None, obs);
    }

    fn reset_with_bounds(
        &mut self,
        seed: Option<u64>,
        low: Option<f64>,
        high: Option<f64>,
        obs: &mut [f64],
    ) -> Result<(), EnvError> {
        MountainCar::reset_with_bounds(self, seed, low, high, obs)
    }

    fn set_state(&mut self, state: &[f64], obs: &mut [f64]) -> Result<(), EnvError> {
        check_state(state, Self::STATE_NAMES)?;
        self.state.copy_from_slice(state);
        self.episode.start();
        write_f32_obs(&self.state, obs);
        Ok(())
    }

    fn state(&self) -> Vec<f64> {
        self.state.to_vec()
    }

    fn step(&mut self, action: usize, obs: &mut [f64]) -> Result<StepResult, EnvError> {
        self.episode.check_step(action, 3)?;
        let terminated = self.advance(action);
        let truncated = self.episode.finish_step(terminated);
        write_f32_obs(&self.state, obs);
        Ok(StepResult {
            reward: -1.0,
            terminated,
            truncated,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reset_range_is_computed_at_run_time() {
        let (lo, hi) = MountainCar::DEFAULT_RESET_BOUNDS;
        assert_eq!(hi - lo, 0.19999999999999996);
        let mut env = MountainCar::new();
        let mut obs = [0.0; 2];
        env.reset(Some(0), &mut obs);
        assert_eq!(env.state(), vec![-0.472_607_662_535_709_2, 0.0]);
        assert_eq!(
            env.state()[0],
            "-0.47260766253570918".parse::<f64>().unwrap()
        );
        assert_eq!(obs, [f64::from(-0.47260767_f32), 0.0]);
    }

    #[test]
    fn left_wall_and_protocol() {
        let mut env = MountainCar::new().with_max_steps(5);
        let mut obs = [0.0; 2];
        assert!(matches!(
            env.step(1, &mut obs),
            Err(EnvError::NeedsReset(_))
        ));
        env.set_state(&[-1.19, -0.05], &mut obs).unwrap();
        let r = env.step(0, &mut obs).unwrap();
        assert_eq!(env.state(), vec![-1.2, 0.0]);
        assert_eq!(env.state()[1].to_bits(), 0, "+0.0 after the wall");
        assert_eq!((r.reward, r.terminated, r.truncated), (-1.0, false, false));
        assert!(env.step(3, &mut obs).is_err());
        env.set_state(&[0.49, 0.06], &mut obs).unwrap();
        let r = env.step(2, &mut obs).unwrap();
        assert!(r.terminated && !r.truncated);
        assert!(matches!(
            env.step(1, &mut obs),
            Err(EnvError::NeedsReset(_))
        ));
    }
}
