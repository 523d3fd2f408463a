//! Acrobot-v1, a bit-exact port of Gymnasium 1.4.0 (SPEC §2).

use std::f64::consts::PI;

use super::episode::{Episode, check_state, write_f32_obs};
use super::npmath::{clip, np_cos_f32, np_sin_f32, pow2};
use super::seeding::{Pcg64, reset_bounds};
use super::{Env, EnvError, StepResult};

const DT: f64 = 0.2;
const AVAIL_TORQUE: [f64; 3] = [-1.0, 0.0, 1.0];
const HALF_PI: f64 = PI / 2.0;
/// `(m1·lc1 + m2·l1)·g` as Gymnasium evaluates it.
const PHI1_GRAVITY: f64 = (1.0 * 0.5 + 1.0 * 1.0) * 9.8;
/// `m2·lc2·g`.
const PHI2_GRAVITY: f64 = 1.0 * 0.5 * 9.8;

/// Which equation of motion Acrobot uses for the second joint (`book_or_nips`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Dynamics {
    /// Sutton & Barto's book and the Java implementation (Gymnasium's default, `"book"`).
    #[default]
    Book,
    /// The NIPS paper's version, without the centripetal term (`"nips"`).
    Nips,
}

/// Acrobot-v1: swing the tip of a two-link pendulum above the bar by torquing the middle joint.
///
/// State `(theta1, theta2, dtheta1, dtheta2)`; the observation is
/// `(cos θ1, sin θ1, cos θ2, sin θ2, θ̇1, θ̇2)` rounded to float32. Reward −1 per step and 0 on
/// the terminating step.
///
/// After a reset the state holds float32 values and the observation uses numpy's float32
/// trigonometry (`np_cos_f32`); [`Env::set_state`] takes a binary64 state and uses binary64
/// trigonometry (use [`Acrobot::set_reset_state`] for the float32 reset behaviour).
///
/// Stepping before the first reset or after a terminating step returns
/// [`EnvError::NeedsReset`]; stepping after truncation is allowed, as in Gymnasium.
#[derive(Debug, Clone)]
pub struct Acrobot {
    state: [f64; 4],
    dynamics: Dynamics,
    episode: Episode,
}

impl Default for Acrobot {
    fn default() -> Self {
        Self::new()
    }
}

/// The derivative of the augmented state `(θ1, θ2, ω1, ω2, τ)` (SPEC §2.1); the torque's
/// derivative is 0 and is left out.
#[inline]
fn dsdt(y: &[f64; 5], dynamics: Dynamics) -> [f64; 4] {
    let [theta1, theta2, dtheta1, dtheta2, a] = *y;
    let cos2 = theta2.cos();
    let sin2 = theta2.sin();
    let d1 = ((0.25 + (1.25 + 1.0 * cos2)) + 1.0) + 1.0;
    let d2 = (0.25 + 0.5 * cos2) + 1.0;
    let phi2 = PHI2_GRAVITY * ((theta1 + theta2) - HALF_PI).cos();
    let phi1 = ((-0.5 * pow2(dtheta2)) * sin2 - ((1.0 * dtheta2) * dtheta1) * sin2)
        + PHI1_GRAVITY * (theta1 - HALF_PI).cos()
        + phi2;
    let den = 1.25 - pow2(d2) / d1;
    let ddtheta2 = match dynamics {
        Dynamics::Book => ((a + (d2 / d1) * phi1 - (0.5 * pow2(dtheta1)) * sin2) - phi2) / den,
        Dynamics::Nips => ((a + (d2 / d1) * phi1) - phi2) / den,
    };
    let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
    [dtheta1, dtheta2, ddtheta1, ddtheta2]
}

/// `y ⊕ c ⊗ k` on the four state components; the torque passes through.
#[inline]
fn offset(y: &[f64; 5], c: f64, k: &[f64; 4]) -> [f64; 5] {
    [
        y[0] + c * k[0],
        y[1] + c * k[1],
        y[2] + c * k[2],
        y[3] + c * k[3],
        y[4] + c * 0.0,
    ]
}

/// Gymnasium's `wrap(x, -π, π)`.
#[inline]
fn wrap(mut x: f64) -> f64 {
    let diff = PI - -PI;
    while x > PI {
        x -= diff;
    }
    while x < -PI {
        x += diff;
    }
    x
}

impl Acrobot {
    /// The default step limit of Acrobot-v1.
    pub const DEFAULT_MAX_STEPS: usize = 500;
    /// The bound on `dtheta1`: `4·π`.
    pub const MAX_VEL_1: f64 = 4.0 * PI;
    /// The bound on `dtheta2`: `9·π`.
    pub const MAX_VEL_2: f64 = 9.0 * PI;
    /// The default reset bounds: every state component is drawn from `uniform(-0.1, 0.1)`.
    pub const DEFAULT_RESET_BOUNDS: (f64, f64) = (-0.1, 0.1);
    const STATE_NAMES: &'static [&'static str] = &["theta1", "theta2", "dtheta1", "dtheta2"];
    const OBS_NAMES: &'static [&'static str] = &[
        "cos_theta1",
        "sin_theta1",
        "cos_theta2",
        "sin_theta2",
        "theta1_dot",
        "theta2_dot",
    ];
    const ACTION_NAMES: &'static [&'static str] = &["torque_neg", "torque_zero", "torque_pos"];

    /// An Acrobot-v1 with the default limit (500) and the book dynamics. Call
    /// [`Env::reset`] before stepping.
    pub fn new() -> Self {
        Self {
            state: [0.0; 4],
            dynamics: Dynamics::Book,
            episode: Episode::new(Self::DEFAULT_MAX_STEPS),
        }
    }

    /// Sets the step limit (a limit of 0 truncates on the first step, like 1).
    pub fn with_max_steps(mut self, max_steps: usize) -> Self {
        self.episode.max_steps = max_steps;
        self
    }

    /// Sets the dynamics variant.
    pub fn with_dynamics(mut self, dynamics: Dynamics) -> Self {
        self.dynamics = dynamics;
        self
    }

    /// The dynamics variant in use.
    pub fn dynamics(&self) -> Dynamics {
        self.dynamics
    }

    /// Changes the dynamics variant (takes effect on the next step).
    pub fn set_dynamics(&mut self, dynamics: Dynamics) {
        self.dynamics = dynamics;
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
    /// from `uniform(low, high)` (defaults −0.1 and 0.1) and rounded to float32. `low > high`
    /// or a non-finite range is [`EnvError::BadOption`] and leaves the environment untouched.
    ///
    /// # Panics
    /// If `obs` is shorter than 6.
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
        let mut s = [0f32; 4];
        for v in s.iter_mut() {
            *v = rng.uniform(lo, hi) as f32;
        }
        self.start_f32(s, obs);
        Ok(())
    }

    /// Starts an episode from a float32 state exactly as a reset that drew it would: the
    /// observation uses numpy's float32 `cos`/`sin` (SPEC §2.5).
    ///
    /// # Panics
    /// If `obs` is shorter than 6.
    pub fn set_reset_state(&mut self, state: [f32; 4], obs: &mut [f64]) -> Result<(), EnvError> {
        let wide = state.map(f64::from);
        check_state(&wide, Self::STATE_NAMES)?;
        self.start_f32(state, obs);
        Ok(())
    }

    fn start_f32(&mut self, s: [f32; 4], obs: &mut [f64]) {
        self.state = s.map(f64::from);
        self.episode.start();
        let values = [
            np_cos_f32(s[0]),
            np_sin_f32(s[0]),
            np_cos_f32(s[1]),
            np_sin_f32(s[1]),
            s[2],
            s[3],
        ];
        assert!(
            obs.len() >= 6,
            "observation buffer too short: {}",
            obs.len()
        );
        for (o, v) in obs.iter_mut().zip(values) {
            *o = f64::from(v);
        }
    }

    fn write_obs(&self, obs: &mut [f64]) {
        let [t1, t2, d1, d2] = self.state;
        write_f32_obs(&[t1.cos(), t1.sin(), t2.cos(), t2.sin(), d1, d2], obs);
    }

    /// One RK4 step and the post-processing (SPEC §2.2–2.3); returns `terminated`.
    #[inline]
    fn advance(&mut self, action: usize) -> bool {
        let y0 = [
            self.state[0],
            self.state[1],
            self.state[2],
            self.state[3],
            AVAIL_TORQUE[action],
        ];
        let h = DT - 0.0;
        let h2 = h / 2.0;
        let k1 = dsdt(&y0, self.dynamics);
        let k2 = dsdt(&offset(&y0, h2, &k1), self.dynamics);
        let k3 = dsdt(&offset(&y0, h2, &k2), self.dynamics);
        let k4 = dsdt(&offset(&y0, h, &k3), self.dynamics);
        let c = h / 6.0;
        let mut y1 = [0.0; 4];
        for i in 0..4 {
            y1[i] = y0[i] + c * (((k1[i] + 2.0 * k2[i]) + 2.0 * k3[i]) + k4[i]);
        }
        self.state = [
            wrap(y1[0]),
            wrap(y1[1]),
            clip(y1[2], -Self::MAX_VEL_1, Self::MAX_VEL_1),
            clip(y1[3], -Self::MAX_VEL_2, Self::MAX_VEL_2),
        ];
        let [t1, t2, _, _] = self.state;
        -t1.cos() - (t2 + t1).cos() > 1.0
    }
}

impl Env for Acrobot {
    fn id(&self) -> &'static str {
        "acrobot"
    }

    fn obs_names(&self) -> &'static [&'static str] {
        Self::OBS_NAMES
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
    /// If `obs` is shorter than 6.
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
        Acrobot::reset_with_bounds(self, seed, low, high, obs)
    }

    fn set_state(&mut self, state: &[f64], obs: &mut [f64]) -> Result<(), EnvError> {
        check_state(state, Self::STATE_NAMES)?;
        self.state.copy_from_slice(state);
        self.episode.start();
        self.write_obs(obs);
        Ok(())
    }

    fn state(&self) -> Vec<f64> {
        self.state.to_vec()
    }

    fn step(&mut self, action: usize, obs: &mut [f64]) -> Result<StepResult, EnvError> {
        self.episode.check_step(action, 3)?;
        let terminated = self.advance(action);
        let truncated = self.episode.finish_step(terminated);
        self.write_obs(obs);
        Ok(StepResult {
            reward: if terminated { 0.0 } else { -1.0 },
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
        assert_eq!(Acrobot::MAX_VEL_1.to_bits(), 0x4029_21fb_5444_2d18);
        assert_eq!(Acrobot::MAX_VEL_2.to_bits(), 0x403c_463a_becc_b2bb);
        assert_eq!(PHI1_GRAVITY, 14.700000000000001);
        assert_eq!(PHI2_GRAVITY, 4.9);
        assert_eq!(HALF_PI.to_bits(), 0x3ff9_21fb_5444_2d18);
        assert_eq!((PI - -PI).to_bits(), 0x4019_21fb_5444_2d18);
        assert_eq!((DT / 6.0).to_bits(), 0x3fa1_1111_1111_1111);
    }

    #[test]
    fn wrap_loops() {
        assert_eq!(wrap(0.5), 0.5);
        let w = wrap(12.0);
        assert!((-PI..=PI).contains(&w));
        assert_eq!(w, 12.0 - 2.0 * PI - 2.0 * PI);
        assert_eq!(wrap(-12.0), -12.0 + 2.0 * PI + 2.0 * PI);
    }

    #[test]
    fn protocol() {
        let mut env = Acrobot::new().with_max_steps(2);
        let mut obs = [0.0; 6];
        assert!(matches!(
            env.step(1, &mut obs),
            Err(EnvError::NeedsReset(_))
        ));
        env.reset(Some(0), &mut obs);
        assert_eq!(env.state()[0], f64::from(0.027392337_f32));
        assert_eq!(
            env.step(3, &mut obs),
            Err(EnvError::BadAction {
                action: 3,
                n_actions: 3
            })
        );
        let r = env.step(0, &mut obs).unwrap();
        assert_eq!((r.reward, r.terminated, r.truncated), (-1.0, false, false));
        assert!(env.step(0, &mut obs).unwrap().truncated);
        // Tip far above the bar: terminal on the next step, reward 0.
        env.set_state(&[PI, 0.0, 0.0, 0.0], &mut obs).unwrap();
        let r = env.step(1, &mut obs).unwrap();
        assert_eq!((r.reward, r.terminated), (0.0, true));
        assert!(matches!(
            env.step(1, &mut obs),
            Err(EnvError::NeedsReset(_))
        ));
    }
}
