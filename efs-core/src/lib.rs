//! Core of efs-codegen: operators, the expression DAG, policies and their interpreter,
//! the environments, and (in later modules) Evolutionary Feature Synthesis.
//!
//! Data flow: a teacher's behaviour becomes a dataset, EFS evolves features into a
//! [`dag::Dag`], a [`policy::Policy`] puts one linear head per action on top, and
//! [`policy::Policy::validate`] turns it into the [`policy::ValidPolicy`] that the interpreter
//! and the code generators consume.
#![warn(missing_docs)]

pub mod baselines;
pub mod dag;
pub mod data;
pub mod dataset;
pub mod efs;
pub mod env;
pub mod eval;
pub mod gp;
pub mod infix;
pub mod json;
pub mod ops;
pub mod policy;
pub mod stats;
