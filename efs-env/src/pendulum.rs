//! Pendulum-v1, a bit-exact port of Gymnasium 1.4.0 for float64 commands
//! (`tests/reference/golden/continuous_control/README.md`).
//!
//! A continuous-action environment: [`Pendulum::step`] takes the torque as an `f64`, as a
//! controller (or the bridge) passes it, `np.array([u], dtype=np.float64)` in Gymnasium.

use super::episode::Episode;
use super::npmath::{clip, pow2};
use super::seeding::Pcg64;
use super::{EnvError, StepResult};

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
}
