//! The policy IR of efs-codegen: what a policy *is*, independent of how it was derived.
//!
//! - [`ops`]: the 19 operators, their protected and portable semantics in binary64 and
//!   binary32 (the interpreter and every generated controller compute the same bits);
//! - [`dag`]: the hash-consed expression DAG the features live in;
//! - [`infix`]: the infix syntax features are shown and parsed in;
//! - [`eval`]: the batch interpreter;
//! - [`policy`]: the policy file (a DAG and one linear head per action), its validation into
//!   a [`policy::ValidPolicy`], and the argmax interpreter;
//! - [`printed`]: the policy with every number rounded to a few significant digits, and its
//!   text, as `show --digits` prints it;
//! - [`rewrite`]: exact simplifications of a policy (`min(x, x) → x`, constant folding,
//!   ...) that change no bit it computes, in binary64 or binary32;
//! - [`json`]: deterministic, diff-friendly JSON and atomic writes.
//!
//! This crate is the trust base the code generator (`efs-codegen` without its `cli` feature)
//! is built on, so it depends on serde, serde_json, thiserror and sha2 only: no numerics, no
//! evolution, no environments (those are `efs-core`).
#![warn(missing_docs)]

pub mod dag;
pub mod eval;
pub mod infix;
pub mod json;
pub mod ops;
pub mod policy;
pub mod printed;
pub mod rewrite;
