//! The data both halves of `reproduce` share: the settings, what a run records, the methods
//! and environments it compares, and the `derive` stages whose times it reads.

use std::collections::BTreeMap;
use std::fmt;
use std::str::FromStr;

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

use efs_core::efs::derive;

use crate::cli_derive::{DEFAULT_DAGGER, DEFAULT_RESTARTS};
use efs_core::efs::evaluator::{
    DATA_SEED, Episodes, HELD_OUT_SEED, PICK_SEED, REFINE_CHECK_SEED, REFINE_SEED, SEARCH_SEED,
    SeedPlan,
};
use efs_core::efs::refine::RefineParams;
use efs_core::efs::structure::StructureParams;
use efs_core::printed::Digits;

/// Final evolutions of the restarted EFS methods ([`RESTARTED_EFS`]): `derive`'s default.
pub const RESTARTS: usize = DEFAULT_RESTARTS;

/// DAgger rounds of the `efs_dagger` and `efs_refined` methods: `derive`'s default.
pub const DAGGER: usize = DEFAULT_DAGGER;

// The names of [`Method::EfsRestarts`] and [`Method::EfsDagger`] spell the number of
// restarts out.
const _: () = assert!(
    RESTARTS == 10,
    "update the names of efs_restarts and efs_dagger in Method::name"
);

/// An EFS method that starts from the run's operator search and evolves [`RESTARTS`]
/// times: how it calls `derive`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Restarted {
    /// The method.
    pub method: Method,
    /// DAgger rounds after the restarts.
    pub dagger_rounds: usize,
    /// `derive`'s shipping rules on top: the simplification level chosen on the validation
    /// episodes and the reward refinement ([`Settings::refine_params`]), as `derive`'s
    /// defaults are. Off, the level is chosen on the evaluation episodes (the paper's rule).
    pub as_shipped: bool,
}

impl Restarted {
    /// Whether this method's results can be read off `other`'s derive instead of a derive of
    /// its own: `other` ships with `derive`'s rules ([`Restarted::as_shipped`]) and this
    /// method is the same without them (the same DAgger rounds). `derive`'s evolution,
    /// restarts, DAgger rounds and simplification levels (with their returns on the
    /// evaluation episodes) do not depend on the episodes that choose the level or on the
    /// refinement, which only come after them; so the level this method ships is the
    /// evaluation episodes' choice among `other`'s levels. `efs_dagger` is read off
    /// `efs_refined`'s derive this way. The two must make the same simplification series
    /// ([`Restarted::series`]): the DAgger rounds are chosen on it. Since `derive` ships its
    /// own sparse series, `efs_dagger` (the paper's) is no longer served by `efs_refined`.
    pub fn served_by(self, other: Restarted) -> bool {
        !self.as_shipped
            && other.as_shipped
            && self.dagger_rounds == other.dagger_rounds
            && self.series() == other.series()
    }

    /// The simplification series the method's derive makes: `derive`'s sparse one when it
    /// ships as `derive` does, else the paper's.
    pub fn series(self) -> derive::Simplification {
        if self.as_shipped {
            derive::Simplification::Stepwise
        } else {
            derive::Simplification::PValue
        }
    }

    /// The derives that compute the methods `wanted`: each method of `wanted` that no other
    /// serves ([`Restarted::served_by`]), in order, with the methods of `wanted` read off
    /// its derive.
    pub fn derives(wanted: &[Restarted]) -> Vec<(Restarted, Vec<Restarted>)> {
        wanted
            .iter()
            .filter(|&&v| !wanted.iter().any(|&w| v.served_by(w)))
            .map(|&v| {
                let served = wanted.iter().copied().filter(|&w| w.served_by(v)).collect();
                (v, served)
            })
            .collect()
    }
}

/// The restarted EFS methods. `efs_restarts` isolates the restarts, `efs_dagger` adds the
/// DAgger rounds, `efs_refined` is EFS as `derive` ships it now (restarts, DAgger rounds,
/// the level chosen on validation episodes, reward refinement). `efs_dagger` is computed
/// from `efs_refined`'s derive when both are ([`Restarted::served_by`]).
pub const RESTARTED_EFS: [Restarted; 3] = [
    Restarted {
        method: Method::EfsRestarts,
        dagger_rounds: 0,
        as_shipped: false,
    },
    Restarted {
        method: Method::EfsDagger,
        dagger_rounds: DAGGER,
        as_shipped: false,
    },
    Restarted {
        method: Method::EfsRefined,
        dagger_rounds: DAGGER,
        as_shipped: true,
    },
];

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
    /// EFS with `derive`'s restarts and DAgger rounds, the level chosen on the evaluation
    /// episodes (ours).
    EfsDagger,
    /// EFS as `derive` ships it: restarts, DAgger rounds, the level chosen on the
    /// validation episodes and the reward refinement (ours).
    EfsRefined,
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
    pub const ALL: [Method; 9] = [
        Method::Efs,
        Method::EfsRestarts,
        Method::EfsDagger,
        Method::EfsRefined,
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
            Method::EfsRefined => "efs_refined",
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
            Method::EfsRefined => "EFS as derive ships it (restarts, DAgger, refinement)",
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

    /// Seconds `d` spent in the stages that ran up to and including this one (its first
    /// entry), in the order they ran; every stage's if this one did not run.
    pub fn seconds_through(self, d: &derive::Derived) -> f64 {
        let end = d
            .timings
            .iter()
            .position(|(n, _)| *n == self.name())
            .map_or(d.timings.len(), |i| i + 1);
        d.timings[..end].iter().map(|(_, t)| t.as_secs_f64()).sum()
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

/// Everything that determines a run's results; a saved run is reused only if it matches.
///
/// The number of runs is not part of it: run r's seeds depend on r alone, so `--runs 30`,
/// `--runs 10` and the shard `--runs 15..30` compute and save the same run 20, and a run
/// file's bytes (timings aside) do not depend on how it was invoked. Files saved before
/// shards existed carry a `runs` field here, which loading ignores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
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
    /// Whether this is the `--quick` configuration (which also shrinks the held-out and
    /// refinement episodes and the refinement's budget: [`Settings::seeds`],
    /// [`Settings::refine_params`]).
    pub quick: bool,
}

/// Held-out (and level pick), refinement and refinement-check episodes of the `--quick`
/// configuration (`derive`'s are 1000 (1000), 500 and 300).
const QUICK_HELD_OUT: usize = 100;
const QUICK_REFINE_EPISODES: usize = 30;
/// The refinement's candidate budget with `--quick` (`derive`'s is 3000).
const QUICK_REFINE_EVALUATIONS: usize = 100;
/// The structure search's mutations per level with `--quick` (`derive`'s is 300).
const QUICK_STRUCTURES: usize = 10;

impl Settings {
    /// Run `r`'s seed ranges: evaluation on seeds `r·episodes` onwards, behaviour on
    /// `10 000 + r·data_episodes` onwards, the rest as `derive`'s ([`SeedPlan::protocol`]:
    /// the same validation, DAgger, held-out and refinement episodes for every run; with
    /// `--quick` fewer held-out and refinement episodes). [`Settings::check`] keeps
    /// different runs' evaluation and behaviour ranges apart too.
    pub fn seeds(&self, r: usize) -> SeedPlan {
        let mut plan = SeedPlan {
            data: Episodes::new(
                DATA_SEED + (r * self.data_episodes) as u64,
                self.data_episodes,
            ),
            ..SeedPlan::protocol(self.episodes)
        }
        .evaluated_on(Episodes::new((r * self.episodes) as u64, self.episodes));
        if self.quick {
            plan.held_out = Episodes::new(HELD_OUT_SEED, QUICK_HELD_OUT);
            plan.refine = Episodes::new(REFINE_SEED, QUICK_REFINE_EPISODES);
            plan.refine_check = Episodes::new(REFINE_CHECK_SEED, QUICK_REFINE_EPISODES);
            plan.pick = Episodes::new(PICK_SEED, QUICK_HELD_OUT);
        }
        plan
    }

    /// The reward refinement of `efs_refined`: `derive`'s default ([`RefineParams`]'s, as
    /// `derive --refine cmaes` runs it, its numbers stored at 4 digits), with `--quick` a
    /// smaller candidate budget.
    pub fn refine_params(&self) -> RefineParams {
        let default = RefineParams {
            digits: Some(Digits::DEFAULT),
            ..RefineParams::default()
        };
        if self.quick {
            RefineParams {
                evaluations: QUICK_REFINE_EVALUATIONS,
                ..default
            }
        } else {
            default
        }
    }

    /// The structure search of `efs_refined`: `derive`'s default
    /// ([`StructureParams::derive`]), with `--quick` fewer mutations on fewer episodes.
    pub fn structure_params(&self) -> StructureParams {
        let default = StructureParams::derive();
        if self.quick {
            StructureParams {
                structures: QUICK_STRUCTURES,
                episodes: QUICK_REFINE_EPISODES,
                ..default
            }
        } else {
            default
        }
    }

    /// Run `r`'s derive seed (EFS, GP and their operator searches).
    pub fn run_seed(&self, r: usize) -> u64 {
        self.seed + r as u64
    }

    /// Fails if the settings are empty or the seed ranges of runs `0..end` would overlap
    /// (the check depends only on the last run, so a shard `A..B` checks `B`).
    pub fn check(&self, end: usize) -> Result<()> {
        if end == 0 || self.episodes == 0 || self.data_episodes == 0 {
            bail!("--runs, --episodes and --data-episodes must be at least 1");
        }
        // Evaluation seeds 0..end·episodes stay below the behaviour seeds (10 000 onwards),
        // which stay below the operator search's (500 000 onwards).
        let evaluation = end.saturating_mul(self.episodes);
        if evaluation > DATA_SEED as usize {
            bail!(
                "runs × episodes = {evaluation} would reach the behaviour seeds ({DATA_SEED}): at most {DATA_SEED}"
            );
        }
        let data = end.saturating_mul(self.data_episodes);
        if data > (SEARCH_SEED - DATA_SEED) as usize {
            bail!(
                "runs × data episodes = {data} would reach the operator search's seeds \
                 ({SEARCH_SEED}): at most {}",
                SEARCH_SEED - DATA_SEED
            );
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
    /// Mean return over the run's held-out episodes ([`SeedPlan::held_out`], which chose
    /// nothing): measured for `efs_refined` and the teacher. Absent in older files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_out: Option<f64>,
    /// Whether the reward refinement's heads shipped (`efs_refined` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined: Option<bool>,
    /// The shipped policy's terms (every coefficient of every head) and DAG nodes in use
    /// (`efs_refined` only). Absent in files of runs before `derive` shipped the front's
    /// smallest good level.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub size: Option<(usize, usize)>,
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
                (
                    "efs_refined",
                    "EFS as derive ships it (restarts, DAgger, refinement)"
                ),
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
    fn efs_dagger_alone_is_read_off_another_derive() {
        let served: Vec<(Method, Method)> = RESTARTED_EFS
            .iter()
            .flat_map(|v| {
                RESTARTED_EFS
                    .iter()
                    .filter(|w| v.served_by(**w))
                    .map(|w| (v.method, w.method))
            })
            .collect();
        // efs_refined makes derive's sparse series, efs_dagger the paper's: neither serves
        // the other.
        assert_eq!(served, []);
        assert!(
            !(Restarted {
                as_shipped: false,
                ..RESTARTED_EFS[2]
            })
            .served_by(RESTARTED_EFS[2])
        );
        // A saved run topped up derives only for what it lacks.
        let [restarts, dagger, refined] = RESTARTED_EFS;
        let plan = |wanted: &[Restarted]| -> Vec<(Method, Vec<Method>)> {
            Restarted::derives(wanted)
                .into_iter()
                .map(|(v, served)| (v.method, served.iter().map(|w| w.method).collect()))
                .collect()
        };
        use Method::{EfsDagger, EfsRefined, EfsRestarts};
        assert_eq!(
            plan(&RESTARTED_EFS),
            [
                (EfsRestarts, vec![]),
                (EfsDagger, vec![]),
                (EfsRefined, vec![])
            ]
        );
        assert_eq!(plan(&[refined]), [(EfsRefined, vec![])]);
        assert_eq!(plan(&[dagger]), [(EfsDagger, vec![])]);
        assert_eq!(
            plan(&[dagger, refined]),
            [(EfsDagger, vec![]), (EfsRefined, vec![])]
        );
        assert_eq!(
            plan(&[restarts, refined]),
            [(EfsRestarts, vec![]), (EfsRefined, vec![])]
        );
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

    #[test]
    fn the_number_of_runs_is_not_saved_and_old_files_load() {
        let s = Settings {
            episodes: 10,
            data_episodes: 10,
            seed: 1,
            efs_generations: 10,
            ga_population: 4,
            ga_generations: 1,
            gp_generations: 10,
            gp_population: 60,
            gp_opsearch: false,
            quick: true,
        };
        let json = serde_json::to_string(&s).unwrap();
        assert!(!json.contains("runs"), "{json}");
        // A file saved before shards existed has `runs` in its settings.
        let old = json.replacen('{', r#"{"runs":30,"#, 1);
        assert_eq!(serde_json::from_str::<Settings>(&old).unwrap(), s);
        // The seed check depends on the last run alone.
        assert!(s.check(1000).is_ok());
        assert!(
            s.check(1001)
                .unwrap_err()
                .to_string()
                .contains("behaviour seeds")
        );
        assert!(s.check(0).unwrap_err().to_string().contains("at least 1"));
    }

    #[test]
    fn a_method_run_without_held_out_keeps_its_bytes() {
        let old = r#"{"reward":1.5,"imitation_mse":null,"seconds":2.0,"evolution_seconds":null,"depth":null,"weighted_leaves":null,"operators":null}"#;
        let m: MethodRun = serde_json::from_str(old).unwrap();
        assert_eq!((m.held_out, m.refined), (None, None));
        assert_eq!(serde_json::to_string(&m).unwrap(), old);
        let m = MethodRun {
            held_out: Some(3.0),
            refined: Some(true),
            size: Some((4, 11)),
            ..m
        };
        let new = serde_json::to_string(&m).unwrap();
        assert!(
            new.ends_with(r#""held_out":3.0,"refined":true,"size":[4,11]}"#),
            "{new}"
        );
    }

    #[test]
    fn quick_shrinks_the_held_out_and_refinement_episodes_only() {
        let s = Settings {
            episodes: 100,
            data_episodes: 100,
            seed: 1,
            efs_generations: 50,
            ga_population: 8,
            ga_generations: 4,
            gp_generations: 50,
            gp_population: 300,
            gp_opsearch: false,
            quick: false,
        };
        let full = s.seeds(3);
        assert_eq!(full.held_out, SeedPlan::protocol(100).held_out);
        assert_eq!(
            (full.held_out.first, full.held_out.count),
            (HELD_OUT_SEED, 1000)
        );
        assert_eq!(full.evaluation, Episodes::new(300, 100));
        assert_eq!(
            s.refine_params(),
            RefineParams {
                digits: Some(Digits::DEFAULT),
                ..RefineParams::default()
            }
        );
        assert_eq!(s.structure_params(), StructureParams::derive());
        let q = Settings { quick: true, ..s };
        let quick = q.seeds(3);
        assert_eq!(quick.held_out, Episodes::new(HELD_OUT_SEED, QUICK_HELD_OUT));
        assert_eq!(quick.validation, full.validation);
        assert_eq!(quick.dagger, full.dagger);
        assert_eq!(q.refine_params().evaluations, QUICK_REFINE_EVALUATIONS);
        assert_eq!(q.structure_params().structures, QUICK_STRUCTURES);
        assert_eq!(quick.pick, Episodes::new(PICK_SEED, QUICK_HELD_OUT));
        quick.check(DAGGER).unwrap();
    }
}
