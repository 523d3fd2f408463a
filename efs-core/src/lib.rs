//! Core of efs-codegen: operators, the expression DAG, policies and their interpreter,
//! the environments, and (in later modules) Evolutionary Feature Synthesis.
#![warn(missing_docs)]

pub mod env;
