//! Core of efs-codegen: the environments, behaviour datasets, Evolutionary Feature Synthesis,
//! the operator search, simplification, the baselines and the statistics.
//!
//! Data flow: a teacher's behaviour becomes a [`dataset::Dataset`], EFS ([`efs`]) evolves
//! features into a [`dag::Dag`], a [`policy::Policy`] puts one linear head per action on top,
//! and [`policy::Policy::validate`] turns it into the [`policy::ValidPolicy`] that the
//! interpreter and the code generators consume.
//!
//! The policy IR (operators, DAG, infix syntax, interpreter, policy file) is the crate
//! `efs-ir`, which the code generator depends on without this crate's numerics; it is
//! re-exported here under its module names, so `efs_core::ops` is `efs_ir::ops`. The
//! environments are the crate `efs-env`, re-exported as [`env`] (and its seed mixer as
//! [`seeds`]).
#![warn(missing_docs)]

pub use efs_env as env;
pub use efs_env::seeds;
pub use efs_ir::{dag, eval, infix, json, ops, policy, printed, rewrite};

pub mod baselines;
pub mod data;
pub mod dataset;
pub mod efs;
pub mod gp;
pub mod stats;
