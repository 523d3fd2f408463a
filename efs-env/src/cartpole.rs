//! CartPole-v1, a bit-exact port of Gymnasium 1.4.0 (SPEC §1).

use super::episode::{Episode, check_state, write_f32_obs};
use super::seeding::{Pcg64, reset_bounds};
use super::{Env, EnvError, StepResult};

const GRAVITY: f64 = 9.8;
const MASS_CART: f64 = 1.0;
const MASS_POLE: f64 = 0.1;
const TOTAL_MASS: f64 = MASS_POLE + MASS_CART;
const LENGTH: f64 = 0.5;
const POLEMASS_LENGTH: f64 = MASS_POLE * LENGTH;
const FORCE_MAG: f64 = 10.0;
const TAU: f64 = 0.02;
const X_THRESHOLD: f64 = 2.4;

/// How CartPole integrates its state (Gymnasium's `kinematics_integrator` attribute).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Integrator {
    /// Explicit Euler from the old state (`"euler"`, Gymnasium's default).
    #[default]
    Euler,
    /// Velocities first, then positions from the new velocities (any other value).
    SemiImplicit,
}

/// CartPole-v1: keep a pole upright on a cart by pushing it left or right.
///
/// State `(x, x_dot, theta, theta_dot)` in binary64; the observation is the state rounded to
/// float32. Reward +1 on every step, including the terminating one.
///
/// Stepping before the first reset or after a terminating step returns
/// [`EnvError::NeedsReset`] (Gymnasium leaves the latter undefined and warns). Stepping after
/// truncation is allowed, as in Gymnasium: the counter keeps going and `truncated` stays true.
#[derive(Debug, Clone)]
pub struct CartPole {
    state: [f64; 4],
    integrator: Integrator,
    episode: Episode,
}

impl Default for CartPole {
    fn default() -> Self {
        Self::new()
    }
}

impl CartPole {
    /// The default step limit of CartPole-v1.
    pub const DEFAULT_MAX_STEPS: usize = 500;
    /// The pole angle limit, computed as Gymnasium does: `12·2·π/360` (not `to_radians`).
    pub const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;
    /// The cart position limit.
    pub const X_THRESHOLD: f64 = X_THRESHOLD;
    /// The default reset bounds: every state component is drawn from `uniform(-0.05, 0.05)`.
    pub const DEFAULT_RESET_BOUNDS: (f64, f64) = (-0.05, 0.05);
    const STATE_NAMES: &'static [&'static str] = &["x", "x_dot", "theta", "theta_dot"];
    const ACTION_NAMES: &'static [&'static str] = &["push_left", "push_right"];

    /// A CartPole-v1 with the default limit (500) and the Euler integrator. Call
    /// [`Env::reset`] before stepping.
    pub fn new() -> Self {
        Self {
            state: [0.0; 4],
            integrator: Integrator::Euler,
            episode: Episode::new(Self::DEFAULT_MAX_STEPS),
        }
    }

    /// Sets the step limit (a limit of 0 truncates on the first step, like 1).
    pub fn with_max_steps(mut self, max_steps: usize) -> Self {
        self.episode.max_steps = max_steps;
        self
    }

    /// Sets the integrator.
    pub fn with_integrator(mut self, integrator: Integrator) -> Self {
        self.integrator = integrator;
        self
    }

    /// The integrator in use.
    pub fn integrator(&self) -> Integrator {
        self.integrator
    }

    /// Changes the integrator (takes effect on the next step).
    pub fn set_integrator(&mut self, integrator: Integrator) {
        self.integrator = integrator;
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

    /// `reset(seed=seed, options={"low": low, "high": high})`: each state component is drawn
    /// from `uniform(low, high)` (defaults −0.05 and 0.05). `low > high` or a non-finite range
    /// is [`EnvError::BadOption`] and leaves the environment untouched.
    ///
    /// # Panics
    /// If `obs` is shorter than 4.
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
        for v in self.state.iter_mut() {
            *v = rng.uniform(lo, hi);
        }
        self.episode.start();
        write_f32_obs(&self.state, obs);
        Ok(())
    }

    /// One step of the dynamics from `self.state`; returns `terminated`.
    #[inline]
    fn advance(&mut self, action: usize) -> bool {
        let [x, x_dot, theta, theta_dot] = self.state;
        let force = if action == 1 { FORCE_MAG } else { -FORCE_MAG };
        let costheta = theta.cos();
        let sintheta = theta.sin();
        let temp = (force + POLEMASS_LENGTH * (theta_dot * theta_dot) * sintheta) / TOTAL_MASS;
        let thetaacc = (GRAVITY * sintheta - costheta * temp)
            / (LENGTH * (4.0 / 3.0 - MASS_POLE * (costheta * costheta) / TOTAL_MASS));
        let xacc = temp - POLEMASS_LENGTH * thetaacc * costheta / TOTAL_MASS;
        self.state = match self.integrator {
            Integrator::Euler => [
                x + TAU * x_dot,
                x_dot + TAU * xacc,
                theta + TAU * theta_dot,
                theta_dot + TAU * thetaacc,
            ],
            Integrator::SemiImplicit => {
                let x_dot = x_dot + TAU * xacc;
                let theta_dot = theta_dot + TAU * thetaacc;
                [x + TAU * x_dot, x_dot, theta + TAU * theta_dot, theta_dot]
            }
        };
        let [x, _, theta, _] = self.state;
        // Four strict comparisons, as in Gymnasium: a NaN state does not terminate.
        #[allow(clippy::manual_range_contains)]
        let out = x < -X_THRESHOLD
            || x > X_THRESHOLD
            || theta < -Self::THETA_THRESHOLD
            || theta > Self::THETA_THRESHOLD;
        out
    }
}

impl Env for CartPole {
    fn id(&self) -> &'static str {
        "cartpole"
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

    /// A reward of 1 for every step, the terminating one included.
    fn max_return(&self) -> Option<f64> {
        Some(self.episode.max_steps as f64)
    }

    fn state_names(&self) -> &'static [&'static str] {
        Self::STATE_NAMES
    }

    /// # Panics
    /// If `obs` is shorter than 4.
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
        CartPole::reset_with_bounds(self, seed, low, high, obs)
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
        self.episode.check_step(action, 2)?;
        let terminated = self.advance(action);
        let truncated = self.episode.finish_step(terminated);
        write_f32_obs(&self.state, obs);
        Ok(StepResult {
            reward: 1.0,
            terminated,
            truncated,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants_are_gymnasiums() {
        assert_eq!(CartPole::THETA_THRESHOLD.to_bits(), 0x3fca_cee9_f37b_ebd5);
        assert_ne!(
            CartPole::THETA_THRESHOLD.to_bits(),
            12.0f64.to_radians().to_bits()
        );
        assert_eq!(TOTAL_MASS.to_bits(), 0x3ff1_9999_9999_999a);
        assert_eq!(POLEMASS_LENGTH.to_bits(), 0x3fa9_9999_9999_999a);
    }

    #[test]
    fn protocol() {
        let mut env = CartPole::new().with_max_steps(3);
        let mut obs = [0.0; 4];
        assert!(matches!(
            env.step(0, &mut obs),
            Err(EnvError::NeedsReset(_))
        ));
        env.reset(Some(0), &mut obs);
        assert_eq!(obs[0], f64::from(0.013_696_169_f32));
        assert_eq!(env.state()[0], 0.013696168732145436);
        assert_eq!(
            env.step(2, &mut obs),
            Err(EnvError::BadAction {
                action: 2,
                n_actions: 2
            })
        );
        let r1 = env.step(1, &mut obs).unwrap();
        assert_eq!(
            (r1.reward, r1.terminated, r1.truncated),
            (1.0, false, false)
        );
        env.step(1, &mut obs).unwrap();
        let r3 = env.step(1, &mut obs).unwrap();
        assert!(r3.truncated && !r3.terminated);
        // Gymnasium lets you keep stepping after truncation.
        assert!(env.step(1, &mut obs).unwrap().truncated);
        assert_eq!(env.elapsed_steps(), 4);
        // Terminate: a state past the angle limit.
        env.set_state(&[0.0, 0.0, 0.5, 0.0], &mut obs).unwrap();
        assert_eq!(env.elapsed_steps(), 0);
        assert!(env.step(0, &mut obs).unwrap().terminated);
        assert!(matches!(
            env.step(0, &mut obs),
            Err(EnvError::NeedsReset(_))
        ));
        assert!(env.set_state(&[0.0; 3], &mut obs).is_err());
        assert!(env.set_state(&[0.0, f64::NAN, 0.0, 0.0], &mut obs).is_err());
        assert!(
            env.reset_with_bounds(Some(1), Some(0.1), Some(0.0), &mut obs)
                .is_err()
        );
    }

    #[test]
    fn reset_none_continues_the_stream() {
        let mut a = CartPole::new();
        let mut b = CartPole::new();
        let (mut oa, mut ob) = ([0.0; 4], [0.0; 4]);
        a.reset(Some(7), &mut oa);
        a.reset(None, &mut oa);
        let mut rng = Pcg64::from_seed(7);
        for _ in 0..4 {
            rng.next_u64();
        }
        b.set_rng(rng);
        b.reset(None, &mut ob);
        assert_eq!(a.state(), b.state());
        assert_eq!(oa, ob);
    }
}
