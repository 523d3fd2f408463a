//! `efs-codegen reproduce`: the paper's comparison end to end. For every environment,
//! independent runs of EFS (with and without the operator search), tree GP, linear
//! regression, a decision tree, KNN and the teacher network itself, each final model
//! evaluated in the environment; then REPORT.md with the paper's tables beside ours, and the
//! figures.
//!
//! EFS runs four times: with the paper's protocol (one final evolution, the level chosen on
//! the evaluation episodes), with `derive`'s restarts alone (`efs_restarts`: the same
//! operator set, [`RESTARTS`](model::RESTARTS) final evolutions chosen on validation
//! episodes), with its DAgger rounds too (`efs_dagger`: then up to
//! [`DAGGER`](model::DAGGER) DAgger rounds labelled by the run's teacher), and as `derive`
//! ships it now (`efs_refined`: the same restarts and rounds, the level chosen on the
//! validation episodes, then the reward refinement). A saved run without some of them is
//! topped up with the missing ones. `efs_refined` and the teacher are also measured on the
//! held-out episodes (seeds 3 000 000 onwards, the same for every run), which chose nothing
//! (REPORT.md's "Held-out episodes"; `--quick` runs 100 of them instead of 1000).
//!
//! Run `r` of an environment records the teacher on its own episodes (seeds 10 000 +
//! r·data_episodes onwards), derives with seed `seed + r`, and evaluates every method on the
//! same episodes (seeds r·episodes onwards): run 0's EFS is
//! `efs-codegen derive --env E --restarts 1 --dagger 0 --refine none --level-choice
//! evaluation`. Every random choice flows from those seeds, so the results (not the timings) do
//! not depend on the thread count. Each finished run is saved under `runs/<env>/run-<r>.json`
//! and reused by a later invocation with the same settings, so a long run can be resumed.
//!
//! # Reproduce at scale
//!
//! Runs are independent, and a run's file does not depend on how many runs the invocation
//! had (the number of runs is not saved in it), so the runs can be spread over machines:
//!
//! - `--runs N` runs 0..N (reusing saved runs), then writes REPORT.md, results.json and the
//!   figures;
//! - `--runs A..B` is a shard: it runs only the run indices A to B − 1 of every selected
//!   environment, saves them, and writes no report;
//! - `--render --runs N` computes nothing: it loads runs 0..N of every selected environment
//!   and writes the report, or fails (exit 1, nothing written) naming every run that is
//!   missing, unreadable, made with other settings or another teacher, or saved before a
//!   method existed.
//!
//! Every shard and the render must see the same teacher files (`--teachers`) and the same
//! settings (`--envs`, `--quick`, `--episodes`, `--data-episodes`, `--seed`,
//! `--gp-opsearch`) and write to one shared `--out`; the files are per run, so shards never
//! write the same file (give them disjoint ranges). A Slurm array job of 6 tasks × 5 runs,
//! then one job that renders once all of them succeeded:
//!
//! ```text
//! #!/bin/bash
//! # shards.sh: task i runs 5i..5i+5
//! #SBATCH --array=0-5
//! efs-codegen reproduce --runs $((SLURM_ARRAY_TASK_ID*5))..$((SLURM_ARRAY_TASK_ID*5+5)) --out shared/dir
//! ```
//!
//! ```text
//! jobid=$(sbatch --parsable shards.sh)
//! sbatch --dependency=afterok:$jobid --wrap "efs-codegen reproduce --render --runs 30 --out shared/dir"
//! ```
//!
//! On one machine with GNU parallel:
//!
//! ```text
//! parallel efs-codegen reproduce --runs {} ::: 0..15 15..30
//! efs-codegen reproduce --render --runs 30
//! ```
//!
//! (each shard uses every core through rayon: on one machine `RAYON_NUM_THREADS` can split
//! them). A shard prints what it saved and the `--render` command for its settings.
//!
//! [`model`] holds the data both halves share (the settings, a run's results, the
//! [`Method`](model::Method) and [`Stage`](model::Stage) enums); [`run`](mod@run) runs and
//! saves the runs (whole or a shard), loads them for `--render`, and hands them to
//! [`report`], which writes REPORT.md and the figures. `run` depends on `model` and
//! `report`, `report` on `model` alone.

mod model;
mod report;
mod run;

pub use run::{ReproduceArgs, run};
