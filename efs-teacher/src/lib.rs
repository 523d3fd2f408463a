//! Teachers: the neural networks whose behaviour EFS imitates.
//!
//! A teacher maps an observation to one score per action (Q-values or logits) and acts with
//! [`efs_core::ops::argmax`] (ties to the lowest index), or, on a continuous-action
//! environment, to a command ([`Teacher::commands`]). Teachers come from two places:
//!
//! * trained here ([`train`]): double DQN or REINFORCE with candle on the CPU, saved as
//!   `teacher.safetensors` plus a JSON [`card::TeacherCard`] describing how it was made;
//!   for continuous actions, a TD3 actor ([`td3`]) whose outputs become commands
//!   ([`Teacher::commands_rows`], [`card::CardCommands`]);
//! * brought by the user as an ONNX model (feature `onnx`): [`Teacher::load`] on a `.onnx`
//!   file, a card naming one, or a directory holding `model.onnx`; PyTorch's and skl2onnx's
//!   exports, see [`onnx`] for the outputs and operators it reads; a Stable-Baselines3
//!   actor's `(batch, action_dim)` output as commands (`unit_scaled`).
//!
//! The shipped teachers (`generated/teachers/<env>/`) are also compiled in ([`shipped`]).
//!
//! # Determinism
//! Every random choice flows from the training seed through ChaCha8 streams (one per purpose,
//! see [`train::Streams`]); candle's own generator is never used. Training episodes are reset
//! with seeds ≥ [`train::TRAIN_SEED_BASE`] and evaluations use seeds `0..episodes`, so the two
//! never share an episode.
#![warn(missing_docs)]

pub mod card;
pub(crate) mod dense;
pub mod dqn;
pub mod mlp;
pub mod norm;
#[cfg(feature = "onnx")]
pub mod onnx;
pub(crate) mod optim;
pub mod pg;
pub(crate) mod session;
pub mod shipped;
pub mod td3;
pub mod teacher;
pub mod train;

pub use card::TeacherCard;
pub use mlp::{Mlp, MlpSpec};
pub use norm::ObsNorm;
pub use teacher::Teacher;

/// Everything that can go wrong with a teacher.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TeacherError {
    /// Reading or writing a file.
    #[error("{path}: {doing}: {source}")]
    Io {
        /// The file.
        path: String,
        /// What failed: `cannot read`, `cannot write`, `cannot create the directory`.
        doing: &'static str,
        /// The cause.
        source: std::io::Error,
    },
    /// A malformed card, weights file or network.
    #[error("{0}")]
    Format(String),
    /// A network whose input or output does not fit the environment.
    #[error("{0}")]
    Shape(String),
    /// An invalid training setting.
    #[error("invalid setting: {0}")]
    Config(String),
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] efs_core::env::EnvError),
    /// candle failed.
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
    /// ONNX loading or inference failed.
    #[error("{0}")]
    Onnx(String),
    /// The network gave a NaN or infinite score: a bad teacher, refused rather than acted on.
    #[error(
        "{teacher}: the scores {scores:?} for the observation {obs:?} are not all finite (a \
         teacher must give every action a finite score)"
    )]
    NonFinite {
        /// The teacher's file.
        teacher: String,
        /// The observation, as the environment gave it (before normalisation).
        obs: Vec<f64>,
        /// The scores the network gave.
        scores: Vec<f32>,
    },
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, then a rename.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> Result<(), TeacherError> {
    efs_core::dataset::write_atomic(path, bytes).map_err(|source| TeacherError::Io {
        path: path.display().to_string(),
        doing: "cannot write",
        source,
    })
}
