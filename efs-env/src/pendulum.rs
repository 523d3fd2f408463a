//! Pendulum-v1, a bit-exact port of Gymnasium 1.4.0 for float64 commands
//! (`tests/reference/golden/continuous_control/README.md`).
//!
//! A continuous-action environment: [`Pendulum::step`] takes the torque as an `f64`, as a
//! controller (or the bridge) passes it, `np.array([u], dtype=np.float64)` in Gymnasium.
//! Behind [`Env`] it is `pendulum`, stepped with a one-value command
//! ([`Env::step_command`]).

use super::episode::{Episode, check_state};
use super::npmath::{clip, pow2};
use super::seeding::Pcg64;
use super::{Env, EnvError, StepResult};

/// The registry id.
pub const ID: &str = "pendulum";

const MAX_SPEED: f64 = 8.0;
const DT: f64 = 0.05;
const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

/// Pendulum-v1: swing a pendulum up and hold it upright with a bounded torque.
///
/// State `(theta, theta_dot)` in binary64 (θ = 0 upright); the observation is
/// `f32([cos θ, sin θ, θ̇])`. The reward is `−(normalise(θ)² + 0.1 θ̇² + 0.001 u²)` with the
/// torque `u` clipped to ±2; episodes never terminate and are truncated at 200 steps.
#[derive(Debug, Clone)]
pub struct Pendulum {
    state: [f64; 2],
    g: f64,
    episode: Episode,
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

/// numpy's float64 `a % b` (`npy_remainder`): `fmod`, moved into the sign of `b`, and a zero
/// remainder with `b`'s sign.
fn np_remainder(a: f64, b: f64) -> f64 {
    let m = a % b;
    if b == 0.0 {
        return m;
    }
    if m != 0.0 {
        if (b < 0.0) != (m < 0.0) { m + b } else { m }
    } else {
        0.0f64.copysign(b)
    }
}

/// Gymnasium's `angle_normalize`: `((x + π) % 2π) − π`.
fn angle_normalize(x: f64) -> f64 {
    np_remainder(x + std::f64::consts::PI, TWO_PI) - std::f64::consts::PI
}

impl Pendulum {
    /// The default step limit of Pendulum-v1.
    pub const DEFAULT_MAX_STEPS: usize = 200;
    /// The torque bound: commands are clipped to `[−2, 2]`.
    pub const MAX_TORQUE: f64 = 2.0;
    /// The reset bounds, `uniform(−high, high)` for `(θ, θ̇)`.
    pub const RESET_HIGH: [f64; 2] = [std::f64::consts::PI, 1.0];
    /// The state names.
    pub const STATE_NAMES: &'static [&'static str] = &["theta", "theta_dot"];
    /// The observation names.
    pub const OBS_NAMES: &'static [&'static str] = &["cos_theta", "sin_theta", "theta_dot"];
    /// The command's name.
    pub const ACTION_NAMES: &'static [&'static str] = &["torque"];
    /// The command's bounds (Gymnasium's action space, `Box(−2, 2, (1,))`).
    pub const ACTION_BOUNDS: &'static [[f64; 2]] = &[[-Self::MAX_TORQUE, Self::MAX_TORQUE]];

    /// A Pendulum-v1 with the default limit (200) and `g = 10`. Reset before stepping.
    pub fn new() -> Self {
        Self {
            state: [0.0; 2],
            g: 10.0,
            episode: Episode::new(Self::DEFAULT_MAX_STEPS),
        }
    }

    /// Sets the step limit.
    pub fn with_max_steps(mut self, max_steps: usize) -> Self {
        self.episode.max_steps = max_steps;
        self
    }

    /// Sets the constructor argument `g` (default 10).
    pub fn with_g(mut self, g: f64) -> Self {
        self.g = g;
        self
    }

    /// The step limit.
    pub fn max_steps(&self) -> usize {
        self.episode.max_steps
    }

    /// The state `(θ, θ̇)`.
    pub fn state(&self) -> [f64; 2] {
        self.state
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

    /// `reset(seed=seed)`: θ and θ̇ from `uniform(−π, π)` and `uniform(−1, 1)`, in that order;
    /// writes the three observation components into `obs`.
    ///
    /// # Panics
    /// If `obs` is shorter than 3.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f64]) {
        let rng = self.episode.reset_rng(seed);
        let [hx, hy] = Self::RESET_HIGH;
        let th = rng.uniform(-hx, hx);
        let thdot = rng.uniform(-hy, hy);
        self.state = [th, thdot];
        self.episode.start();
        self.write_obs(obs);
    }

    fn write_obs(&self, obs: &mut [f64]) {
        let [th, thdot] = self.state;
        for (o, v) in obs[..3].iter_mut().zip([th.cos(), th.sin(), thdot]) {
            *o = f64::from(v as f32);
        }
    }

    /// One step with the torque `u` (clipped to ±[`Pendulum::MAX_TORQUE`]); writes the next
    /// observation into `obs`. Stepping before a reset is [`EnvError::NeedsReset`].
    ///
    /// # Panics
    /// If `obs` is shorter than 3.
    pub fn step(&mut self, u: f64, obs: &mut [f64]) -> Result<StepResult, EnvError> {
        self.episode.check_running()?;
        let [th, thdot] = self.state;
        let u = clip(u, -Self::MAX_TORQUE, Self::MAX_TORQUE);
        let costs = pow2(angle_normalize(th)) + 0.1 * pow2(thdot) + 0.001 * pow2(u);
        // `3 * g / (2 * l)` and `3.0 / (m * l**2)` with m = l = 1, as Python folds them.
        let (a, b) = (3.0 * self.g / 2.0, 3.0);
        let newthdot = thdot + (a * th.sin() + b * u) * DT;
        let newthdot = clip(newthdot, -MAX_SPEED, MAX_SPEED);
        let newth = th + newthdot * DT;
        self.state = [newth, newthdot];
        let truncated = self.episode.finish_step(false);
        self.write_obs(obs);
        Ok(StepResult {
            reward: -costs,
            terminated: false,
            truncated,
        })
    }
}

impl Env for Pendulum {
    fn id(&self) -> &'static str {
        ID
    }

    fn obs_names(&self) -> &'static [&'static str] {
        Self::OBS_NAMES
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
    /// If `obs` is shorter than 3.
    fn reset(&mut self, seed: Option<u64>, obs: &mut [f64]) {
        Pendulum::reset(self, seed, obs);
    }

    /// Starts an episode from `(θ, θ̇)` (finite values; θ̇ is not clipped).
    fn set_state(&mut self, state: &[f64], obs: &mut [f64]) -> Result<(), EnvError> {
        check_state(state, Self::STATE_NAMES)?;
        self.state = [state[0], state[1]];
        self.episode.start();
        self.write_obs(obs);
        Ok(())
    }

    fn state(&self) -> Vec<f64> {
        self.state.to_vec()
    }

    /// Refused: Pendulum is stepped with a command ([`Env::step_command`]).
    fn step(&mut self, _action: usize, _obs: &mut [f64]) -> Result<StepResult, EnvError> {
        Err(EnvError::NeedsCommand { env: ID.into() })
    }

    /// [`Pendulum::step`] with `command[0]`, the torque (a NaN goes through, as in
    /// Gymnasium).
    fn step_command(&mut self, command: &[f64], obs: &mut [f64]) -> Result<StepResult, EnvError> {
        let u = single_command(ID, command)?;
        Pendulum::step(self, u, obs)
    }
}

/// The one value of a one-component command, or [`EnvError::BadCommand`].
pub(crate) fn single_command(env: &str, command: &[f64]) -> Result<f64, EnvError> {
    match command {
        [u] => Ok(*u),
        _ => Err(EnvError::BadCommand {
            env: env.to_string(),
            expected: 1,
            got: command.len(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn remainder_follows_numpy() {
        assert_eq!(np_remainder(-1.0, TWO_PI), TWO_PI - 1.0);
        assert_eq!(np_remainder(7.0, TWO_PI), 7.0 - TWO_PI);
        assert!(np_remainder(0.0, TWO_PI).is_sign_positive());
        assert!(np_remainder(-0.0, TWO_PI).is_sign_positive());
        assert!(np_remainder(-TWO_PI, TWO_PI).is_sign_positive());
        assert!(np_remainder(f64::NAN, TWO_PI).is_nan());
    }

    #[test]
    fn steps_need_a_reset() {
        let mut p = Pendulum::new();
        let mut obs = [0.0; 3];
        assert!(matches!(
            p.step(0.0, &mut obs),
            Err(EnvError::NeedsReset(_))
        ));
        p.reset(Some(0), &mut obs);
        for t in 1..=200 {
            let r = p.step(0.0, &mut obs).unwrap();
            assert!(!r.terminated);
            assert_eq!(r.truncated, t == 200);
        }
    }

    #[test]
    fn behind_the_trait() {
        let mut p = Pendulum::new();
        let mut obs = [0.0; 3];
        let env: &mut dyn Env = &mut p;
        assert_eq!(env.action_bounds(), Some(&[[-2.0, 2.0]][..]));
        assert!(env.is_continuous());
        env.reset(Some(0), &mut obs);
        assert_eq!(
            env.step(0, &mut obs).unwrap_err(),
            EnvError::NeedsCommand { env: ID.into() }
        );
        assert_eq!(
            env.step_command(&[0.0, 1.0], &mut obs).unwrap_err(),
            EnvError::BadCommand {
                env: ID.into(),
                expected: 1,
                got: 2
            }
        );
        assert!(env.step_command(&[], &mut obs).is_err());
        // A clipped command is the bound's step; a NaN goes through to the dynamics.
        let mut q = Pendulum::new();
        let mut obs_q = [0.0; 3];
        q.reset(Some(0), &mut obs_q);
        let a = env.step_command(&[7.0], &mut obs).unwrap();
        let b = Pendulum::step(&mut q, 2.0, &mut obs_q).unwrap();
        assert_eq!((a.reward.to_bits(), obs), (b.reward.to_bits(), obs_q));
        assert!(env.step_command(&[f64::NAN], &mut obs).is_ok());
        assert!(env.set_state(&[0.5], &mut obs).is_err());
        assert!(matches!(
            env.set_state(&[f64::NAN, 0.0], &mut obs),
            Err(EnvError::BadState(_))
        ));
        env.set_state(&[0.0, 0.0], &mut obs).unwrap();
        assert_eq!(obs, [1.0, 0.0, 0.0]);
        assert_eq!(env.state(), vec![0.0, 0.0]);
        let r = env.step_command(&[0.0], &mut obs).unwrap();
        assert_eq!((r.reward, r.terminated), (-0.0, false));
    }
}
