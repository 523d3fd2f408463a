//! Bookkeeping shared by the classic-control ports: Gymnasium's `TimeLimit` and
//! `OrderEnforcing` wrappers and the per-environment reset generator.

use super::EnvError;
use super::seeding::{Pcg64, entropy_rng};

/// Where an episode is in its life cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Never reset: stepping is an error (Gymnasium's `OrderEnforcing`).
    NeedsReset,
    /// Running (possibly past the step limit: Gymnasium keeps stepping after truncation).
    Running,
    /// The last step terminated; stepping again is rejected (undefined in Gymnasium).
    Terminated,
}

/// The step counter, the step limit, the life-cycle phase and the reset generator.
#[derive(Debug, Clone)]
pub(crate) struct Episode {
    pub(crate) max_steps: usize,
    pub(crate) elapsed: usize,
    phase: Phase,
    rng: Option<Pcg64>,
}

impl Episode {
    pub(crate) fn new(max_steps: usize) -> Self {
        Self {
            max_steps,
            elapsed: 0,
            phase: Phase::NeedsReset,
            rng: None,
        }
    }

    /// Starts an episode: zeroes the counter.
    pub(crate) fn start(&mut self) {
        self.elapsed = 0;
        self.phase = Phase::Running;
    }

    /// The reset generator for `reset(seed)`: a fresh one for `Some`, the current one for
    /// `None` (seeded from OS entropy if there is none yet, as Gymnasium does).
    pub(crate) fn reset_rng(&mut self, seed: Option<u64>) -> &mut Pcg64 {
        if let Some(s) = seed {
            self.rng = Some(Pcg64::from_seed(u128::from(s)));
        }
        self.rng.get_or_insert_with(entropy_rng)
    }

    pub(crate) fn set_rng(&mut self, rng: Pcg64) {
        self.rng = Some(rng);
    }

    pub(crate) fn rng(&self) -> Option<&Pcg64> {
        self.rng.as_ref()
    }

    /// Checks that a step may be taken with `action`.
    pub(crate) fn check_step(&self, action: usize, n_actions: usize) -> Result<(), EnvError> {
        self.check_running()?;
        if action >= n_actions {
            return Err(EnvError::BadAction { action, n_actions });
        }
        Ok(())
    }

    /// Checks that a step may be taken: the episode was reset and has not terminated.
    pub(crate) fn check_running(&self) -> Result<(), EnvError> {
        match self.phase {
            Phase::NeedsReset => {
                return Err(EnvError::NeedsReset(
                    "step called before the first reset".to_string(),
                ));
            }
            Phase::Terminated => {
                return Err(EnvError::NeedsReset(
                    "step called after the episode terminated".to_string(),
                ));
            }
            Phase::Running => {}
        }
        Ok(())
    }

    /// Records a step; returns `truncated` (`elapsed ≥ max_steps`, TimeLimit semantics).
    pub(crate) fn finish_step(&mut self, terminated: bool) -> bool {
        self.elapsed = self.elapsed.saturating_add(1);
        if terminated {
            self.phase = Phase::Terminated;
        }
        self.elapsed >= self.max_steps
    }
}

/// Writes `f32(v)` widened back to `f64` for each state component.
#[inline]
pub(crate) fn write_f32_obs(values: &[f64], obs: &mut [f64]) {
    assert!(
        obs.len() >= values.len(),
        "observation buffer has length {}, the environment needs {}",
        obs.len(),
        values.len()
    );
    for (o, &v) in obs.iter_mut().zip(values) {
        *o = f64::from(v as f32);
    }
}

/// Checks a state vector given to `set_state`.
pub(crate) fn check_state(state: &[f64], names: &[&str]) -> Result<(), EnvError> {
    if state.len() != names.len() {
        return Err(EnvError::BadState(format!(
            "expected {} components ({}), got {}",
            names.len(),
            names.join(", "),
            state.len()
        )));
    }
    if let Some((i, v)) = state.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(EnvError::BadState(format!(
            "component {} ({}) is not finite: {v}",
            i, names[i]
        )));
    }
    Ok(())
}
