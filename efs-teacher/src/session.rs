//! What every training algorithm shares: the seed convention and the per-purpose random
//! streams, progress reports, the outcome of a training loop, and checkpoint validation.
//! [`crate::dqn`] and [`crate::pg`] build on it; [`crate::train`] picks between them.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::card::ScoreKind;
use crate::{Mlp, TeacherError};

/// Training episode `k` of a run with seed `s` is reset with
/// `TRAIN_SEED_BASE + (s << 20) + k` (wrapping). Evaluation uses seeds `0..episodes`, and the
/// best-checkpoint validation [`VALIDATION_SEED_BASE`]`..`, so none of them meet (for seeds
/// below 2^43 and fewer than 2^20 training episodes).
pub const TRAIN_SEED_BASE: u64 = 1_000_000;
/// Validation episode `j` (used to keep the best checkpoint) is reset with
/// `VALIDATION_SEED_BASE + j`.
pub const VALIDATION_SEED_BASE: u64 = 500_000;
/// The seed convention, as recorded in every card.
pub const SEED_CONVENTION: &str = "training episode k of a run with seed s is reset with 1000000 + (s << 20) + k; \
checkpoint validation episode j with 500000 + j; the card's evaluation (and `env rollout`) with 0..episodes";

/// The reset seed of training episode `k` for run seed `seed`.
pub fn train_episode_seed(seed: u64, k: u64) -> u64 {
    TRAIN_SEED_BASE
        .wrapping_add(seed.wrapping_shl(20))
        .wrapping_add(k)
}

/// The purposes that get their own ChaCha8 stream of the run seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Streams {
    /// Weight initialisation.
    Init = 1,
    /// ε-greedy exploration (DQN) or action sampling (policy gradient).
    Explore = 2,
    /// Replay minibatch sampling.
    Replay = 3,
}

/// The generator of stream `stream` of seed `seed`.
pub fn stream(seed: u64, stream: Streams) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream as u64);
    r
}

/// A progress report, sent every few hundred steps and at the end.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Environment steps taken.
    pub step: u64,
    /// Environment steps planned.
    pub total: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Mean return of the last (up to) 20 finished episodes (NaN before the first).
    pub recent_mean: f64,
    /// The best greedy validation return so far (NaN before the first validation).
    pub best_validation: f64,
}

/// What a training loop hands back.
#[derive(Debug)]
pub struct TrainOutcome {
    /// The kept network.
    pub mlp: Mlp,
    /// The normalisation it was trained with.
    pub norm: crate::ObsNorm,
    /// Steps, episodes, updates.
    pub steps: u64,
    /// Finished training episodes.
    pub episodes: u64,
    /// Gradient updates.
    pub updates: u64,
    /// Mean of the last 20 training episodes.
    pub final_train_mean: f64,
    /// What the outputs are.
    pub scores: ScoreKind,
}

/// Mean of the last `n` values (NaN when empty).
pub(crate) fn recent_mean(returns: &[f64], n: usize) -> f64 {
    let tail = &returns[returns.len().saturating_sub(n)..];
    tail.iter().sum::<f64>() / tail.len() as f64
}

/// The number of worker threads in use (`RAYON_NUM_THREADS`, else the core count), as candle
/// counts them.
pub fn thread_count() -> usize {
    candle_core::utils::get_num_threads()
}

/// Greedy mean return of `mlp` over `episodes` validation episodes
/// (seeds [`VALIDATION_SEED_BASE`]`..`), for keeping the best checkpoint.
pub(crate) fn validate(
    source: &dyn efs_core::env::source::EnvSource,
    mlp: &Mlp,
    norm: &crate::ObsNorm,
    episodes: usize,
) -> Result<f64, TeacherError> {
    let teacher = crate::Teacher::from_mlp(mlp.clone(), norm.clone(), "checkpoint")?;
    Ok(teacher
        .evaluate_source_with(source, episodes, VALIDATION_SEED_BASE, false)?
        .mean_return())
}
