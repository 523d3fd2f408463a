//! Example: a controller compiled from `policy.json` by this crate's build script.
//!
//! Copy this crate's `Cargo.toml` dependencies and `build.rs` into a firmware crate to get
//! a controller that follows the policy file: edit the JSON, rebuild, and the controller
//! changes with it (a reviewer reads the diff of `policy.json`, or of `efs-codegen emit`).

/// The CartPole controller (`cartpole::act`, `cartpole::scores`, `cartpole::N_OBS`, ...).
pub mod cartpole {
    include!(concat!(env!("OUT_DIR"), "/cartpole.rs"));
}
