//! The data both halves of `reproduce` share: the settings, what a run records, the methods
//! and environments it compares, and the `derive` stages whose times it reads.

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

use efs_core::efs::derive;

use crate::cli_derive::{DEFAULT_DAGGER, DEFAULT_RESTARTS};
use efs_core::efs::evaluator::{DATA_SEED, Episodes, SeedPlan};

/// Final evolutions of the `efs_restarts` and `efs_dagger` methods: `derive`'s default.
pub const RESTARTS: usize = DEFAULT_RESTARTS;

/// DAgger rounds of the `efs_dagger` method: `derive`'s default.
pub const DAGGER: usize = DEFAULT_DAGGER;

// The names of [`Method::EfsRestarts`] and [`Method::EfsDagger`] spell the number of
// restarts out.
const _: () = assert!(
    RESTARTS == 10,
    "update the names of efs_restarts and efs_dagger in Method::name"
);

/// EFS as `derive` ships it, with its restarts: (method, DAgger rounds). `efs_restarts`
/// isolates the restarts; `efs_dagger` is `derive`'s default.
pub const RESTARTED_EFS: [(Method, usize); 2] =
    [(Method::EfsRestarts, 0), (Method::EfsDagger, DAGGER)];

/// The environments, in the paper's column order.
pub const ENVS: [&str; 4] = ["cartpole", "acrobot", "mountaincar", "industrial-benchmark"];

/// A method `reproduce` compares. Saved runs key their results by [`Method::key`], so the
/// keys are part of the file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// EFS with the paper's protocol: operator search, one final evolution.
    Efs,
    /// EFS with `derive`'s restarts alone (ours).
    EfsRestarts,
    /// EFS as `derive` ships it by default: restarts, then DAgger rounds (ours).
    EfsDagger,
    /// Koza-style tree GP.
    Gp,
    /// Linear regression.
    Linear,
    /// A CART regression tree.
    Tree,
    /// K nearest neighbours.
    Knn,
    /// The teacher network itself.
    Network,
    /// EFS without the operator search, on all 19 operators (Table 4 and Fig. 7 only).
    EfsAllOps,
}

impl Method {
    /// The methods of the tables, in table order ([`Method::EfsAllOps`] has a table of its
    /// own).
    pub const ALL: [Method; 8] = [
        Method::Efs,
        Method::EfsRestarts,
        Method::EfsDagger,
        Method::Gp,
        Method::Linear,
        Method::Tree,
        Method::Knn,
        Method::Network,
    ];

    /// The key of the method's results in a saved run (`runs/<env>/run-<r>.json`).
    pub fn key(self) -> &'static str {
        match self {
            Method::Efs => "efs",
            Method::EfsRestarts => "efs_restarts",
            Method::EfsDagger => "efs_dagger",
            Method::Gp => "gp",
            Method::Linear => "linear",
            Method::Tree => "tree",
            Method::Knn => "knn",
            Method::Network => "network",
            Method::EfsAllOps => "efs_all_ops",
        }
    }

    /// The method's name in the tables (the paper's, where the paper has the method).
    pub fn name(self) -> &'static str {
        match self {
            Method::Efs => "EFS",
            Method::EfsRestarts => "EFS with 10 restarts",
            Method::EfsDagger => "EFS with 10 restarts and DAgger",
            Method::Gp => "GP",
            Method::Linear => "Linear regression",
            Method::Tree => "Decision tree",
            Method::Knn => "KNN",
            Method::Network => "Neural network",
            Method::EfsAllOps => "EFS (all 19 operators)",
        }
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.key())
    }
}

impl FromStr for Method {
    type Err = anyhow::Error;

    /// Parses a [`Method::key`].
    fn from_str(key: &str) -> Result<Method> {
        match Method::ALL
            .into_iter()
            .chain([Method::EfsAllOps])
            .find(|m| m.key() == key)
        {
            Some(m) => Ok(m),
            None => bail!("unknown method `{key}`"),
        }
    }
}

/// A stage of `derive` whose wall time `reproduce` reads. efs-core names its stages by
/// strings ([`derive::Derived::timings`]); these are those exact strings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// The operator search.
    OperatorSearch,
    /// The teacher's episodes on the validation seeds (DAgger's stopping rule).
    TeacherValidation,
    /// The final evolution (all restarts and rounds).
    Evolution,
    /// The DAgger rounds' rollouts.
    DaggerRollouts,
    /// Scoring the restarts on the validation episodes.
    Validation,
    /// The simplification series with its evaluations.
    Simplification,
    /// The binary32 controller's check.
    Binary32Check,
}

impl Stage {
    /// The stage's name in [`derive::Derived::timings`].
    pub fn name(self) -> &'static str {
        match self {
            Stage::OperatorSearch => "operator search",
            Stage::TeacherValidation => "teacher validation",
            Stage::Evolution => "evolution",
            Stage::DaggerRollouts => "dagger rollouts",
            Stage::Validation => "validation",
            Stage::Simplification => "simplification and evaluation",
            Stage::Binary32Check => "binary32 check",
        }
    }

    /// Seconds `d` spent in this stage (its first entry), if the stage ran.
    pub fn seconds(self, d: &derive::Derived) -> Option<f64> {
        d.timings
            .iter()
            .find(|(n, _)| *n == self.name())
            .map(|(_, t)| t.as_secs_f64())
    }
}

impl FromStr for Stage {
    type Err = anyhow::Error;

    /// Parses a [`Stage::name`].
    fn from_str(name: &str) -> Result<Stage> {
        Ok(match name {
            "operator search" => Stage::OperatorSearch,
            "teacher validation" => Stage::TeacherValidation,
            "evolution" => Stage::Evolution,
            "dagger rollouts" => Stage::DaggerRollouts,
            "validation" => Stage::Validation,
            "simplification and evaluation" => Stage::Simplification,
            "binary32 check" => Stage::Binary32Check,
            _ => bail!("unknown stage `{name}`"),
        })
    }
}

/// Everything that determines a run's results; a saved run is reused only if it matches
/// (the number of runs aside).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// Runs per environment.
    pub runs: usize,
    /// Evaluation episodes.
    pub episodes: usize,
    /// Behaviour episodes per run.
    pub data_episodes: usize,
    /// Base seed.
    pub seed: u64,
    /// EFS generations (the operator search uses 2/5 of them).
    pub efs_generations: usize,
    /// Operator-search population (EFS and GP).
    pub ga_population: usize,
    /// Operator-search generations (EFS and GP).
    pub ga_generations: usize,
    /// GP generations.
    pub gp_generations: usize,
    /// GP population.
    pub gp_population: usize,
    /// Whether GP ran its own operator search (else it used EFS's chosen set).
    pub gp_opsearch: bool,
    /// Whether this is the `--quick` configuration.
    pub quick: bool,
}

impl Settings {
    /// Run `r`'s seed ranges: evaluation on seeds `r·episodes` onwards, behaviour on
    /// `10 000 + r·data_episodes` onwards, the rest as `derive`'s ([`SeedPlan::protocol`]).
    /// [`Settings::check`] keeps different runs' ranges apart too.
    pub fn seeds(&self, r: usize) -> SeedPlan {
        SeedPlan {
            data: Episodes::new(
                DATA_SEED + (r * self.data_episodes) as u64,
                self.data_episodes,
            ),
            ..SeedPlan::protocol(self.episodes)
        }
        .evaluated_on(Episodes::new((r * self.episodes) as u64, self.episodes))
    }

    /// Run `r`'s derive seed (EFS, GP and their operator searches).
    pub fn run_seed(&self, r: usize) -> u64 {
        self.seed + r as u64
    }

    /// Fails if the settings are empty or their seed ranges would overlap.
    pub fn check(&self) -> Result<()> {
        if self.runs == 0 || self.episodes == 0 || self.data_episodes == 0 {
            bail!("--runs, --episodes and --data-episodes must be at least 1");
        }
        // Evaluation seeds 0..runs·episodes stay below the behaviour seeds (10 000 onwards),
        // which stay below the operator search's (500 000 onwards).
        if self.runs * self.episodes > DATA_SEED as usize {
            bail!(
                "runs × episodes = {} would reach the behaviour seeds ({DATA_SEED}): at most {DATA_SEED}",
                self.runs * self.episodes
            );
        }
        if DATA_SEED as usize + self.runs * self.data_episodes > 500_000 {
            bail!("runs × data episodes would reach the operator search's seeds (500 000)");
        }
        Ok(())
    }
}

/// One method's outcome in one run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MethodRun {
    /// Mean return over the evaluation episodes.
    pub reward: f64,
    /// Imitation MSE on the run's behaviour data (the paper's Σ_b Σ_i (f_b − I_b)² / |S||A|).
    pub imitation_mse: Option<f64>,
    /// Training time in seconds (for EFS and GP: operator search + evolution).
    pub seconds: f64,
    /// Seconds of the final evolution alone (EFS and GP).
    pub evolution_seconds: Option<f64>,
    /// Depth summed over the per-action regressors (EFS and GP).
    pub depth: Option<u32>,
    /// Weighted number of leaf nodes summed over the regressors (EFS and GP).
    pub weighted_leaves: Option<u64>,
    /// The operator set used (EFS and GP).
    pub operators: Option<Vec<String>>,
}

impl MethodRun {
    /// The method's time outside its final evolution (for EFS: the operator search and the
    /// simplification series, which the restarted variants share).
    pub fn search_seconds(&self) -> f64 {
        self.seconds - self.evolution_seconds.unwrap_or(0.0)
    }
}

/// One level of the simplification series.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LevelRun {
    /// Evolved features kept per action.
    pub k: usize,
    /// Total feature size.
    pub total_size: u64,
    /// Imitation MSE.
    pub mse: f64,
    /// Mean return.
    pub reward: f64,
}

/// Everything one run produced.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunResult {
    /// Environment id.
    pub env: String,
    /// Run index.
    pub run: usize,
    /// The settings it ran with.
    pub settings: Settings,
    /// The teacher's label (file and digest).
    pub teacher: String,
    /// Digest of the behaviour data.
    pub data_digest: String,
    /// Rows of behaviour data.
    pub rows: usize,
    /// Per [`Method::key`]. Strings, not [`Method`]s, so the saved files keep their
    /// alphabetical key order and a run saved before a method existed still loads.
    pub methods: BTreeMap<String, MethodRun>,
    /// EFS's simplification series.
    pub levels: Vec<LevelRun>,
    /// EFS: (training, held-out) imitation MSE per generation, averaged over the actions.
    pub efs_curve: Vec<(f64, f64)>,
    /// GP: (training, held-out) MSE of the best-of-generation trees, averaged over actions.
    pub gp_curve: Vec<(f64, f64)>,
}

impl RunResult {
    /// Method `m`'s outcome, if the run has it.
    pub fn method(&self, m: Method) -> Option<&MethodRun> {
        self.methods.get(m.key())
    }

    /// Records method `m`'s outcome.
    pub fn insert(&mut self, m: Method, run: MethodRun) {
        self.methods.insert(m.key().to_owned(), run);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn method_keys_and_names_are_the_saved_files_and_tables() {
        let table: Vec<(&str, &str)> = Method::ALL.iter().map(|m| (m.key(), m.name())).collect();
        assert_eq!(
            table,
            [
                ("efs", "EFS"),
                ("efs_restarts", "EFS with 10 restarts"),
                ("efs_dagger", "EFS with 10 restarts and DAgger"),
                ("gp", "GP"),
                ("linear", "Linear regression"),
                ("tree", "Decision tree"),
                ("knn", "KNN"),
                ("network", "Neural network"),
            ]
        );
        for m in Method::ALL.into_iter().chain([Method::EfsAllOps]) {
            assert_eq!(m.key().parse::<Method>().unwrap(), m);
            assert_eq!(m.to_string(), m.key());
        }
        assert!("EFS".parse::<Method>().is_err());
    }

    #[test]
    fn stage_names_round_trip() {
        for s in [
            Stage::OperatorSearch,
            Stage::TeacherValidation,
            Stage::Evolution,
            Stage::DaggerRollouts,
            Stage::Validation,
            Stage::Simplification,
            Stage::Binary32Check,
        ] {
            assert_eq!(s.name().parse::<Stage>().unwrap(), s);
        }
        assert!("Evolution".parse::<Stage>().is_err());
    }
}
