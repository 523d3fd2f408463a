//! `efs-codegen reproduce`: the paper's comparison end to end. For every environment,
//! independent runs of EFS (with and without the operator search), tree GP, linear
//! regression, a decision tree, KNN and the teacher network itself, each final model
//! evaluated in the environment; then REPORT.md with the paper's tables beside ours, and the
//! figures.
//!
//! EFS runs three times: with the paper's protocol (one final evolution), with `derive`'s
//! restarts alone (`efs_restarts`: the same operator set, [`RESTARTS`](model::RESTARTS)
//! final evolutions chosen on validation episodes) and as `derive` ships it by default
//! (`efs_dagger`: the same, then up to [`DAGGER`](model::DAGGER) DAgger rounds labelled by
//! the run's teacher). A saved run without `efs_restarts` or `efs_dagger` is topped up with
//! the missing ones.
//!
//! Run `r` of an environment records the teacher on its own episodes (seeds 10 000 +
//! r·data_episodes onwards), derives with seed `seed + r`, and evaluates every method on the
//! same episodes (seeds r·episodes onwards): run 0's EFS is exactly
//! `efs-codegen derive --env E --restarts 1 --dagger 0`.
//! Every random choice flows from those seeds, so the results (not the timings) do not
//! depend on the thread count. Each finished run is saved under `runs/<env>/run-<r>.json`
//! and reused by a later invocation with the same settings, so a long run can be resumed.
//!
//! [`model`] holds the data both halves share (the settings, a run's results, the
//! [`Method`](model::Method) and [`Stage`](model::Stage) enums); [`run`](mod@run) runs and
//! saves the runs and hands them to [`report`], which writes REPORT.md and the figures.
//! `run` depends on `model` and `report`, `report` on `model` alone.

mod model;
mod report;
mod run;

pub use run::{ReproduceArgs, run};
