//! The shipped teachers, `generated/teachers/<env>/teacher.json` and `teacher.safetensors`,
//! compiled into the crate (about 700 KB in all) so that the default teacher is the real one
//! wherever the tool runs, from any directory and after `cargo install`.
//!
//! A teacher loaded from here has the label of its files on disk,
//! `generated/teachers/<env>/teacher.safetensors (sha256:…)`, so a policy's provenance and
//! `reproduce`'s saved runs do not depend on where the bytes came from.
//!
//! `pendulum` and `mountaincar-continuous` are continuous teachers (TD3 actors, cards of
//! version 2 with `commands`, see [`crate::card::CardCommands`]).

use std::path::{Path, PathBuf};

use crate::TeacherError;
use crate::teacher::{CARD_FILE, Teacher, WEIGHTS_FILE};

/// The directory the shipped teachers are in, relative to the project root, and where
/// `teach` writes by default: one sub-directory per environment.
pub const DIR: &str = "generated/teachers";

/// One environment's shipped files.
struct Files {
    env: &'static str,
    card: &'static str,
    weights: &'static [u8],
}

/// The files of `generated/teachers/$env/`, read at compile time.
macro_rules! files {
    ($env:literal) => {
        Files {
            env: $env,
            card: include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../generated/teachers/",
                $env,
                "/teacher.json"
            )),
            weights: include_bytes!(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../generated/teachers/",
                $env,
                "/teacher.safetensors"
            )),
        }
    };
}

const SHIPPED: [Files; 6] = [
    files!("cartpole"),
    files!("acrobot"),
    files!("mountaincar"),
    files!("industrial-benchmark"),
    files!("pendulum"),
    files!("mountaincar-continuous"),
];

/// The environments with a shipped teacher.
pub fn envs() -> impl Iterator<Item = &'static str> {
    SHIPPED.iter().map(|f| f.env)
}

/// `generated/teachers/<env>`: where the shipped teacher of `env` is on disk, relative to the
/// project root (`gym:A/B-v0` as `gym-A-B-v0`).
pub fn dir(env: &str) -> PathBuf {
    Path::new(DIR).join(env.replace([':', '/', '\\'], "-"))
}

/// The compiled-in card (JSON text) and weights (safetensors bytes) of `env`'s shipped
/// teacher, if it has one.
pub fn files(env: &str) -> Option<(&'static str, &'static [u8])> {
    SHIPPED
        .iter()
        .find(|f| f.env == env)
        .map(|f| (f.card, f.weights))
}

/// `env`'s shipped teacher from the compiled-in bytes, labelled as the files on disk
/// (`generated/teachers/<env>/teacher.safetensors (sha256:…)`); `None` if `env` has none.
/// Its messages name it `generated/teachers/<env>/teacher.safetensors (built in)`.
pub fn load(env: &str) -> Option<Result<Teacher, TeacherError>> {
    let (card, weights) = files(env)?;
    let card_path = dir(env).join(CARD_FILE);
    let origin = format!("{} (built in)", dir(env).join(WEIGHTS_FILE).display());
    Some(Teacher::from_card_bytes(card, &card_path, weights).map(|t| t.with_origin(origin)))
}
