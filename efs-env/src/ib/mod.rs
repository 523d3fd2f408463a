//! The Industrial Benchmark (IB): a bit-exact port of the original Python simulator
//! (`siemens/industrialbenchmark`, class `IDS`), following
//! `tests/reference/golden/industrial_benchmark/SPEC.md`.
//!
//! * [`IbSim`] is the simulator itself, driven by any [`IbDraws`] source of random
//!   numbers; [`IbState`] is its full state.
//! * [`IndustrialBenchmark`] wraps it as an [`Env`] (id `industrial-benchmark`) with the
//!   live generator [`IbRng`], the 27 discrete actions, episodes of
//!   [`IbConfig::max_steps`] steps and an optional reward scale, plus
//!   [`IndustrialBenchmark::step_continuous`] for the continuous three-delta action.
//! * [`reference`](mod@reference) replays golden CSV trajectories (recorded draws, [`IbRecordedDraws`])
//!   and reports the deviations per column.
//!
//! # Observation
//!
//! `(p, v, g, h, f, c)`: setpoint, velocity, gain, shift, fatigue, consumption.
//!
//! # Discrete actions
//!
//! Index `i ∈ 0..27` maps to the deltas `(Δv, Δg, Δh) = (⌊i/9⌋ − 1, (⌊i/3⌋ mod 3) − 1,
//! (i mod 3) − 1)` (SPEC §8; the first component varies slowest). The action names spell
//! the deltas out as `v_<d>_g_<d>_h_<d>` with `<d>` one of `dec` (−1), `keep` (0) and
//! `inc` (+1): index 0 is `v_dec_g_dec_h_dec`, index 13 (no change) is
//! `v_keep_g_keep_h_keep`, index 26 is `v_inc_g_inc_h_inc`. See [`ACTION_NAMES`] and
//! [`discrete_deltas`].

mod draws;
mod dynamics;
pub mod reference;

pub use draws::{IbDraw, IbDrawError, IbDrawRecord, IbDraws, IbRecordedDraws, IbRng, IbSeqDraws};
pub use dynamics::{
    DEFAULT_SETPOINT, GAIN_STEP, IbSim, IbState, MAX_REQUIRED_STEP, SAFE_ZONE, SHIFT_STEP,
    STATE_DIM, STATE_NAMES, VELOCITY_STEP,
};

use std::convert::Infallible;

use super::{Env, EnvError, StepResult};

/// The registry id of the Industrial Benchmark.
pub const ID: &str = "industrial-benchmark";

/// Names of the observation components: `(p, v, g, h, f, c)`.
pub const OBS_NAMES: [&str; 6] = ["p", "v", "g", "h", "f", "c"];

/// The number of discrete actions.
pub const N_ACTIONS: usize = 27;

/// Index of the discrete action that changes nothing, `(0, 0, 0)`.
pub const NO_CHANGE_ACTION: usize = 13;

/// Names of the 27 discrete actions, `v_<d>_g_<d>_h_<d>` with `<d>` ∈ {`dec`, `keep`,
/// `inc`} for the deltas −1, 0, +1 (see the [module documentation](self)).
pub const ACTION_NAMES: [&str; N_ACTIONS] = [
    "v_dec_g_dec_h_dec",
    "v_dec_g_dec_h_keep",
    "v_dec_g_dec_h_inc",
    "v_dec_g_keep_h_dec",
    "v_dec_g_keep_h_keep",
    "v_dec_g_keep_h_inc",
    "v_dec_g_inc_h_dec",
    "v_dec_g_inc_h_keep",
    "v_dec_g_inc_h_inc",
    "v_keep_g_dec_h_dec",
    "v_keep_g_dec_h_keep",
    "v_keep_g_dec_h_inc",
    "v_keep_g_keep_h_dec",
    "v_keep_g_keep_h_keep",
    "v_keep_g_keep_h_inc",
    "v_keep_g_inc_h_dec",
    "v_keep_g_inc_h_keep",
    "v_keep_g_inc_h_inc",
    "v_inc_g_dec_h_dec",
    "v_inc_g_dec_h_keep",
    "v_inc_g_dec_h_inc",
    "v_inc_g_keep_h_dec",
    "v_inc_g_keep_h_keep",
    "v_inc_g_keep_h_inc",
    "v_inc_g_inc_h_dec",
    "v_inc_g_inc_h_keep",
    "v_inc_g_inc_h_inc",
];

/// The deltas `(Δv, Δg, Δh)` of discrete action `index` (SPEC §8), or `None` if
/// `index ≥ 27`.
pub fn discrete_deltas(index: usize) -> Option<[f64; 3]> {
    if index >= N_ACTIONS {
        return None;
    }
    let d = |k: usize| k as f64 - 1.0;
    Some([d(index / 9), d((index / 3) % 3), d(index % 3)])
}

/// Parameters of an [`IndustrialBenchmark`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IbConfig {
    /// The setpoint p₀ at reset, in [0, 100] (default 50).
    pub setpoint: f64,
    /// Keep the setpoint constant (default `true`); `false` moves it as the original's
    /// non-stationary mode does (SPEC §5.1).
    pub stationary: bool,
    /// Steps per episode before truncation (default 1000, as the Gym wrapper).
    pub max_steps: usize,
    /// Factor applied to the reward −cost in [`StepResult::reward`] (default 1.0, the
    /// original's unscaled reward). With 0.01 the return of an episode is Σ −cost/100,
    /// the scale of the EFS protocol and of `gym-industrial`. The state's `reward` and
    /// `cost` stay unscaled.
    pub reward_scale: f64,
    /// Seed of the live generator used by [`IndustrialBenchmark::new`] to build the
    /// initial state (default 0); [`Env::reset`] with `Some(seed)` reseeds it.
    pub seed: u64,
}

impl Default for IbConfig {
    fn default() -> Self {
        IbConfig {
            setpoint: DEFAULT_SETPOINT,
            stationary: true,
            max_steps: 1000,
            reward_scale: 1.0,
            seed: 0,
        }
    }
}

impl IbConfig {
    /// Checks the parameters: setpoint in [0, 100], `max_steps ≥ 1`, finite reward scale.
    pub fn validate(&self) -> Result<(), EnvError> {
        if !(0.0..=100.0).contains(&self.setpoint) {
            return Err(EnvError::BadOption(format!(
                "industrial-benchmark setpoint {} is outside [0, 100]",
                self.setpoint
            )));
        }
        if self.max_steps == 0 {
            return Err(EnvError::BadOption(
                "industrial-benchmark max_steps must be at least 1".into(),
            ));
        }
        if !self.reward_scale.is_finite() {
            return Err(EnvError::BadOption(format!(
                "industrial-benchmark reward_scale {} is not finite",
                self.reward_scale
            )));
        }
        Ok(())
    }
}

/// The result of a draw from a live generator, which cannot fail.
fn infallible<T>(r: Result<T, Infallible>) -> T {
    match r {
        Ok(x) => x,
        Err(e) => match e {},
    }
}

/// The Industrial Benchmark as an [`Env`]: the simulator [`IbSim`] with the live generator
/// [`IbRng`].
///
/// * `reset(Some(seed))` reseeds the generator and constructs a new simulator as the
///   original constructor does (setpoint sequence draws and one zero-action step);
///   `reset(None)` does the same with the generator's stream continued.
/// * `step(i)` applies discrete action `i` (see [`ACTION_NAMES`]); `step_continuous`
///   applies any three deltas. The reward is `reward_scale · (−cost)`. Episodes never
///   terminate; `truncated` is set once [`IbConfig::max_steps`] steps have been taken
///   since the last reset (and stays set if stepping goes on).
/// * The internal state ([`Env::state`], [`Env::set_state`]) is the 33 values of
///   [`STATE_NAMES`], the state columns of the golden CSV files.
#[derive(Debug, Clone)]
pub struct IndustrialBenchmark {
    config: IbConfig,
    rng: IbRng,
    sim: IbSim,
    steps: usize,
}

impl IndustrialBenchmark {
    /// A new environment, already reset with the generator seeded from `config.seed`.
    pub fn new(config: IbConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let mut rng = IbRng::seed_from_u64(config.seed);
        let sim = infallible(IbSim::new(config.setpoint, config.stationary, &mut rng));
        Ok(IndustrialBenchmark {
            config,
            rng,
            sim,
            steps: 0,
        })
    }

    /// The parameters.
    pub fn config(&self) -> &IbConfig {
        &self.config
    }

    /// The simulator.
    pub fn sim(&self) -> &IbSim {
        &self.sim
    }

    /// The simulator's full state.
    pub fn ib_state(&self) -> &IbState {
        self.sim.state()
    }

    /// Steps taken since the last reset.
    pub fn elapsed_steps(&self) -> usize {
        self.steps
    }

    /// Applies the continuous action `(a_v, a_g, a_h)` (each component clipped to
    /// [−1, 1] by the simulator; ±∞ clip to the bounds) and writes the observation into
    /// `obs` (length 6). A NaN component is rejected with [`EnvError::BadState`] and the
    /// state is left unchanged.
    pub fn step_continuous(
        &mut self,
        action: [f64; 3],
        obs: &mut [f64],
    ) -> Result<StepResult, EnvError> {
        if action.iter().any(|a| a.is_nan()) {
            return Err(EnvError::BadState(format!(
                "continuous action {action:?} has a NaN component"
            )));
        }
        infallible(self.sim.step(action, &mut self.rng));
        self.steps += 1;
        obs[..6].copy_from_slice(&self.sim.observation());
        Ok(StepResult {
            reward: self.config.reward_scale * self.sim.state().reward,
            terminated: false,
            truncated: self.steps >= self.config.max_steps,
        })
    }
}

impl Env for IndustrialBenchmark {
    fn id(&self) -> &'static str {
        ID
    }

    fn obs_names(&self) -> &'static [&'static str] {
        &OBS_NAMES
    }

    fn action_names(&self) -> &'static [&'static str] {
        &ACTION_NAMES
    }

    fn max_steps(&self) -> usize {
        self.config.max_steps
    }

    fn state_names(&self) -> &'static [&'static str] {
        &STATE_NAMES
    }

    fn reset(&mut self, seed: Option<u64>, obs: &mut [f64]) {
        if let Some(seed) = seed {
            self.rng = IbRng::seed_from_u64(seed);
        }
        self.sim = infallible(IbSim::new(
            self.config.setpoint,
            self.config.stationary,
            &mut self.rng,
        ));
        self.steps = 0;
        obs[..6].copy_from_slice(&self.sim.observation());
    }

    /// Sets the 33 state values of [`STATE_NAMES`] (checked as [`IbState::from_slice`]
    /// does) and zeroes the step counter. The cost history is taken as filled (as after
    /// any step); in stationary mode the state's p stays the setpoint.
    fn set_state(&mut self, state: &[f64], obs: &mut [f64]) -> Result<(), EnvError> {
        let state = IbState::from_slice(state).map_err(EnvError::BadState)?;
        self.sim = IbSim::from_state(state, self.config.stationary).map_err(EnvError::BadState)?;
        self.steps = 0;
        obs[..6].copy_from_slice(&self.sim.observation());
        Ok(())
    }

    fn state(&self) -> Vec<f64> {
        self.sim.state().to_array().to_vec()
    }

    fn step(&mut self, action: usize, obs: &mut [f64]) -> Result<StepResult, EnvError> {
        let deltas = discrete_deltas(action).ok_or(EnvError::BadAction {
            action,
            n_actions: N_ACTIONS,
        })?;
        self.step_continuous(deltas, obs)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn action_names_spell_the_deltas() {
        let word = |d: f64| match d as i32 {
            -1 => "dec",
            0 => "keep",
            _ => "inc",
        };
        for (i, name) in ACTION_NAMES.iter().enumerate() {
            let [v, g, h] = discrete_deltas(i).unwrap();
            assert_eq!(*name, format!("v_{}_g_{}_h_{}", word(v), word(g), word(h)));
            assert!(name.bytes().all(|b| b.is_ascii_lowercase() || b == b'_'));
        }
        assert_eq!(discrete_deltas(0), Some([-1.0, -1.0, -1.0]));
        assert_eq!(discrete_deltas(NO_CHANGE_ACTION), Some([0.0, 0.0, 0.0]));
        assert_eq!(discrete_deltas(7), Some([-1.0, 1.0, 0.0]));
        assert_eq!(discrete_deltas(26), Some([1.0, 1.0, 1.0]));
        assert_eq!(discrete_deltas(27), None);
    }

    #[test]
    fn env_protocol() {
        let mut env = IndustrialBenchmark::new(IbConfig {
            max_steps: 3,
            reward_scale: 0.01,
            ..IbConfig::default()
        })
        .unwrap();
        assert_eq!(env.id(), "industrial-benchmark");
        assert_eq!(env.obs_dim(), 6);
        assert_eq!(env.n_actions(), 27);
        assert_eq!(env.state_names().len(), 33);
        let mut obs = [0.0; 6];
        env.reset(Some(3), &mut obs);
        assert_eq!(&obs[..4], &[50.0, 50.0, 50.0, 50.0]);
        let first = env.state();
        env.reset(Some(3), &mut obs);
        assert_eq!(env.state(), first, "same seed, same initial state");
        env.reset(None, &mut obs);
        assert_ne!(env.state(), first, "the stream continues");

        let r1 = env.step(22, &mut obs).unwrap(); // v + 1
        assert_eq!(obs[1], 51.0);
        assert_eq!(r1.reward, 0.01 * env.ib_state().reward);
        assert_eq!(env.ib_state().reward, -env.ib_state().cost);
        assert!(!r1.truncated && !r1.terminated);
        assert!(!env.step(13, &mut obs).unwrap().truncated);
        assert!(env.step(13, &mut obs).unwrap().truncated);
        assert!(env.step(13, &mut obs).unwrap().truncated);
        assert_eq!(
            env.step(27, &mut obs),
            Err(EnvError::BadAction {
                action: 27,
                n_actions: 27
            })
        );
        assert!(env.step_continuous([f64::NAN, 0.0, 0.0], &mut obs).is_err());
        env.step_continuous([f64::INFINITY, -5.0, 0.0], &mut obs)
            .unwrap();
        assert_eq!(obs[1], 52.0);

        // set_state round trip: the same state and generator give the same step.
        let saved = env.state();
        let mut twin = env.clone();
        twin.set_state(&saved, &mut obs).unwrap();
        assert_eq!(twin.state(), saved);
        assert_eq!(twin.elapsed_steps(), 0);
        let mut o1 = [0.0; 6];
        let mut o2 = [0.0; 6];
        env.step(5, &mut o1).unwrap();
        twin.step(5, &mut o2).unwrap();
        assert_eq!(o1, o2);
        assert!(matches!(
            twin.set_state(&saved[..10], &mut obs),
            Err(EnvError::BadState(_))
        ));
    }

    #[test]
    fn config_is_validated() {
        let bad = |c: IbConfig| IndustrialBenchmark::new(c).is_err();
        assert!(bad(IbConfig {
            setpoint: 101.0,
            ..IbConfig::default()
        }));
        assert!(bad(IbConfig {
            setpoint: f64::NAN,
            ..IbConfig::default()
        }));
        assert!(bad(IbConfig {
            max_steps: 0,
            ..IbConfig::default()
        }));
        assert!(bad(IbConfig {
            reward_scale: f64::INFINITY,
            ..IbConfig::default()
        }));
    }

    #[test]
    fn nonstationary_setpoint_moves_within_bounds() {
        let mut env = IndustrialBenchmark::new(IbConfig {
            stationary: false,
            seed: 11,
            ..IbConfig::default()
        })
        .unwrap();
        let mut obs = [0.0; 6];
        let mut ps = Vec::new();
        for _ in 0..2000 {
            env.step(NO_CHANGE_ACTION, &mut obs).unwrap();
            ps.push(obs[0]);
        }
        assert!(ps.iter().all(|p| (0.0..=100.0).contains(p)));
        let distinct = ps.windows(2).filter(|w| w[0] != w[1]).count();
        assert!(distinct > 1000, "setpoint moved in {distinct} steps");
    }
}
