//! The derivation pipeline: operator search, evolution, simplification, evaluation and the
//! choice of the policy to ship.

use std::time::{Duration, Instant};

use super::evaluator::{Episodes, Evaluator, SeedPlan};
use super::front::{self, FrontLevel, LevelAgreement, Pick, PickRule, Returns};
use super::opsearch::{self, GaParams, OpSearch};
use super::refine::{self, RefineParams};
use super::simplify::{self, Level, Ranked};
use super::structure::{self, StructureParams};
use super::{
    EfsError, EfsParams, Evolution, FeatureSets, PolicyMeta, Recording, Samples, ValidEfsParams,
    evolve_all, fit_policy,
};
use crate::env::rollout::Rollout;
use crate::env::{EnvError, EnvOptions};
use crate::ops::Op;
use crate::policy::ValidPolicy;
use crate::printed::{self, Digits};
use crate::rewrite::RewriteStats;

/// Everything `derive` needs besides the data.
#[derive(Debug, Clone)]
pub struct DeriveConfig {
    /// The environment to evaluate in (`None`: imitation only).
    pub env: Option<String>,
    /// How to build it.
    pub env_options: EnvOptions,
    /// The environment already opened (the Gymnasium bridge's workers, say): when set, the
    /// run evaluates in it instead of building `env` natively, and `env` is its id.
    pub source: Option<std::sync::Arc<dyn crate::env::source::EnvSource>>,
    /// EFS settings; `operators` is the set used when the operator search is off (the
    /// search draws from [`GaParams::universe`] instead).
    pub efs: EfsParams,
    /// The operator search (`None`: use `efs.operators` as is).
    pub opsearch: Option<GaParams>,
    /// The operators the run may use at all (`None`: all 19). The operator search only
    /// switches on operators in it (its universe is restricted to it), and without the
    /// search `efs.operators` is restricted to it, so the shipped policy's operator set is
    /// within it. For firmware that bans some operators (transcendental functions, say).
    pub allowed_operators: Option<Vec<Op>>,
    /// Measure the shipped policy's binary32 controller on the evaluation episodes
    /// ([`Derived::binary32`]): one more rollout and one pass along the binary64 policy's
    /// trajectories. Off in [`DeriveConfig::paper`].
    pub binary32: bool,
    /// The episodes every stage runs on: evaluation (paper: 100 from seed 0), operator
    /// search, validation, DAgger (and the behaviour data and held-out episodes, so that
    /// [`DeriveConfig::check`] keeps them all disjoint).
    pub seeds: SeedPlan,
    /// The run's seed: every random choice derives from it.
    pub seed: u64,
    /// Independent final evolutions (restart i > 0 uses seed `seed + i·2⁴⁸`). With more than
    /// one, each restart's levels are scored on the validation episodes and the restart with
    /// the best level ships; its level is then chosen on the evaluation episodes as usual.
    /// 1 is the paper's protocol.
    pub restarts: usize,
    /// DAgger rounds after the first evolution (0: none, the paper's protocol). Round j
    /// runs round j − 1's best policy on `seeds.dagger`'s block j − 1, labels every state it
    /// visits with the teacher, adds those rows to the data and evolves again (with the
    /// same operator set and `restarts` restarts). The round and restart whose best level
    /// scores highest on the validation episodes ships (see `dagger_until_teacher` for the
    /// early stop). Needs a teacher and an environment.
    pub dagger_rounds: usize,
    /// Stop the DAgger rounds once the best policy so far scores at least the teacher's
    /// mean return on the validation episodes: relabelling then has nothing left to teach.
    pub dagger_until_teacher: bool,
    /// Reward refinement of the shipped level's heads after imitation and DAgger (`None`:
    /// off, the paper's protocol). Needs an environment.
    pub refine: Option<RefineParams>,
    /// Which episodes choose the simplification level that ships. The paper (and
    /// `reproduce`'s EFS row) choose on the evaluation episodes that also report it;
    /// `derive` chooses on the validation episodes, so its reported return is unbiased.
    pub level_choice: LevelChoice,
    /// Measure the shipped policy and the teacher on the held-out episodes
    /// ([`Derived::held_out`]), and along the policy's trajectories there how often its
    /// printed formula ([`Derived::printed`], rounded to [`DeriveConfig::digits`]) and, with
    /// [`DeriveConfig::binary32`], its binary32 controller ([`Derived::binary32_held_out`])
    /// take its action. Off in [`DeriveConfig::paper`].
    pub held_out: bool,
    /// The significant digits of the printed formula checked on the held-out episodes:
    /// those of `efs-codegen show --digits` (default 4).
    pub digits: Digits,
    /// The largest total feature size (summed over the heads) a shipped level may have:
    /// the level choice considers only levels within it, and only they are refined
    /// (`None`: any, the paper's).
    pub max_total_size: Option<u64>,
    /// How the simplification series is made: the paper's p-value ranking over the evolved
    /// features with every observation in every head, or `derive`'s sparse forward selection
    /// relative to a reference action ([`super::stepwise`]).
    pub simplification: Simplification,
    /// [`LevelChoice::Validation`]'s tolerance: how far below the best level's mean return
    /// on the pick episodes the picked (smallest good) level may be (`None`:
    /// [`front::default_tolerance`] for the environment).
    pub pick_tolerance: Option<f64>,
    /// Rewrite every simplification level's fitted policy with [`crate::rewrite`]'s exact
    /// rules (`min(x, x) → x`, constant folding, ...) before it is evaluated, chosen,
    /// refined or shipped: every score is bit-identical, so no return and no choice by
    /// return changes, but sizes are those of the simpler formulas (and so is what depends
    /// on them: [`DeriveConfig::max_total_size`]'s choice, the largest level the refinement
    /// refines). On in [`DeriveConfig::paper`] (the returns are the same either way).
    pub rewrite: bool,
    /// The structure search on return of the small levels after the refinement
    /// ([`super::structure`]; off with 0 structures, as in [`DeriveConfig::paper`]).
    pub structure: StructureParams,
}

impl DeriveConfig {
    /// The paper's protocol for an environment: 50 generations, 10 features of size at most
    /// 8, operator search with 2/5 of the generations on 1/5 of the episodes, 100 evaluation
    /// episodes on seeds 0..99.
    pub fn paper(env: Option<&str>, seed: u64) -> DeriveConfig {
        DeriveConfig {
            env: env.map(str::to_owned),
            env_options: protocol_env_options(env.unwrap_or("none")),
            source: None,
            efs: EfsParams::default(),
            opsearch: Some(GaParams::default()),
            allowed_operators: None,
            binary32: false,
            seeds: SeedPlan::protocol(100),
            seed,
            restarts: 1,
            dagger_rounds: 0,
            dagger_until_teacher: true,
            refine: None,
            level_choice: LevelChoice::Evaluation,
            held_out: false,
            digits: Digits::DEFAULT,
            max_total_size: None,
            pick_tolerance: None,
            simplification: Simplification::PValue,
            rewrite: true,
            structure: StructureParams::default(),
        }
    }
}

impl DeriveConfig {
    /// Refuses settings that would make the pipeline meaningless (checked by [`derive()`]
    /// before any work).
    pub fn check(&self) -> Result<(), EfsError> {
        if self.restarts == 0 {
            return Err(EfsError::Param("restarts must be at least 1".into()));
        }
        if let Some(allowed) = &self.allowed_operators {
            if allowed.is_empty() {
                return Err(EfsError::Param(
                    "allowed_operators must name at least one operator".into(),
                ));
            }
            for (i, op) in allowed.iter().enumerate() {
                if allowed[..i].contains(op) {
                    return Err(EfsError::Param(format!(
                        "allowed_operators names `{op}` twice"
                    )));
                }
            }
        }
        if self.env.is_some() && self.seeds.evaluation.count == 0 {
            return Err(EfsError::Param(
                "episodes must be at least 1 to evaluate in the environment".into(),
            ));
        }
        if self.env.is_some() && self.validates() && self.seeds.validation.count == 0 {
            return Err(EfsError::Param(
                "validation_episodes must be at least 1 to choose among restarts or DAgger \
                 rounds"
                    .into(),
            ));
        }
        if let Some(t) = self.pick_tolerance {
            if !(t >= 0.0 && t.is_finite()) {
                return Err(EfsError::Param(format!(
                    "the pick tolerance must be a finite number at least 0, not {t}"
                )));
            }
        }
        if self.dagger_rounds > 0 {
            if self.env.is_none() {
                return Err(EfsError::Param(
                    "DAgger rounds need an environment to run the learner in".into(),
                ));
            }
            if self.seeds.dagger.count == 0 {
                return Err(EfsError::Param(
                    "dagger_episodes must be at least 1 with DAgger rounds".into(),
                ));
            }
        }
        self.seeds.check(self.dagger_rounds)
    }

    /// The evaluator of the run's environment (`None`: imitation only), built once.
    pub fn evaluator(&self) -> Result<Option<Evaluator>, EfsError> {
        if let Some(source) = &self.source {
            return Ok(Some(Evaluator::with_source(
                std::sync::Arc::clone(source),
                &self.env_options,
                self.seeds,
            )));
        }
        self.env
            .as_deref()
            .map(|id| Evaluator::new(id, &self.env_options, self.seeds))
            .transpose()
    }

    /// Whether candidates are scored on validation episodes: with several restarts or
    /// DAgger rounds (a single plain evolution needs no choice).
    pub fn validates(&self) -> bool {
        self.restarts > 1 || self.dagger_rounds > 0
    }

    /// Whether `allowed_operators` lets the run use `op`.
    pub fn allows(&self, op: Op) -> bool {
        self.allowed_operators
            .as_ref()
            .is_none_or(|allowed| allowed.contains(&op))
    }
}

/// The environment options of the paper's protocol: CartPole runs to 1001 steps, the
/// Industrial Benchmark at setpoint 50 with returns as Σ −cost/100.
pub fn protocol_env_options(env: &str) -> EnvOptions {
    EnvOptions {
        max_steps: (env == "cartpole").then_some(1001),
        ib_reward_scale: 0.01,
        ..EnvOptions::default()
    }
}

/// Progress events of the pipeline, for progress bars.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// A stage starts with this many steps.
    Start(&'static str, u64),
    /// One step of the current stage is done.
    Tick,
    /// The current stage is over.
    Finish,
}

/// The outcome of [`derive()`].
#[derive(Debug, Clone)]
pub struct Derived {
    /// The operator search, when it ran.
    pub opsearch: Option<OpSearch>,
    /// The operator set used.
    pub operators: Vec<Op>,
    /// [`DeriveConfig::allowed_operators`] in canonical order (`None`: no restriction).
    pub allowed_operators: Option<Vec<Op>>,
    /// The shipped policy's binary32 controller, when [`DeriveConfig::binary32`] asked and
    /// there is an environment.
    pub binary32: Option<Binary32>,
    /// The evolution with that set.
    pub evolution: Evolution,
    /// Per action, the evolved features ranked by p-value.
    pub ranking: Vec<Vec<Ranked>>,
    /// The simplification series `k = 0..=K`.
    pub levels: Vec<Level>,
    /// Index into `levels` of the shipped policy.
    pub chosen: usize,
    /// The rounds of evolution on validation episodes: round 0 on the behaviour data, then
    /// one per DAgger round. Empty with a single restart and no DAgger (nothing to choose).
    pub rounds: Vec<Round>,
    /// The round that ships (0 without DAgger).
    pub chosen_round: usize,
    /// The teacher's mean return on the validation episodes, when DAgger measured it to
    /// know when to stop.
    pub teacher_validation: Option<f64>,
    /// The rule that chose the shipped level.
    pub level_choice: LevelChoice,
    /// The size limit of the level choice ([`DeriveConfig::max_total_size`]).
    pub max_total_size: Option<u64>,
    /// Every level of `levels` as a policy to ship (in the same order): imitated, refined on
    /// return when the refinement ran and its heads won, with their returns. Empty without
    /// an environment.
    pub front: Vec<FrontLevel>,
    /// [`LevelChoice::Validation`]'s choice: the smallest good level and the evidence.
    pub pick: Option<Pick>,
    /// Wall time of the refinement of every level (`None` when it did not run).
    pub refinement_time: Option<Duration>,
    /// What [`DeriveConfig::rewrite`] did to each level of `levels` (empty when it was off).
    /// The refinement refines the rewritten levels, so its policy has its level's DAG.
    pub rewrites: Vec<RewriteStats>,
    /// The shipped policy's (and the teacher's) mean return on the held-out episodes,
    /// which chose nothing.
    pub held_out: Option<HeldOut>,
    /// The shipped policy's printed formula (every number rounded to
    /// [`DeriveConfig::digits`], [`printed::print`]) along the policy's own trajectories on
    /// the held-out episodes, when they ran.
    pub printed: Option<PrintedCheck>,
    /// The shipped policy's binary32 controller along the policy's own trajectories on the
    /// held-out episodes, when they ran and [`DeriveConfig::binary32`] asked.
    pub binary32_held_out: Option<Agreement>,
    /// Each head's cancellation ratio ([`super::cancel::ratios`]) over the behaviour data
    /// the shipped policy was fitted on.
    pub cancellation: Option<Cancellation>,
    /// Wall time per stage.
    pub timings: Vec<(&'static str, Duration)>,
}

/// How the simplification series is made ([`DeriveConfig::simplification`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Simplification {
    /// The paper's: each action's features ranked by p-value, level k the observations plus
    /// the top k ([`simplify::series`]).
    PValue,
    /// Sparse heads by forward selection over observations and features, relative to a
    /// reference action, without nearly collinear terms ([`super::stepwise::series`]).
    Stepwise,
}

/// The episodes that choose the shipped simplification level ([`DeriveConfig::level_choice`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LevelChoice {
    /// The evaluation episodes, which also report the return: the paper's protocol.
    Evaluation,
    /// Episodes apart from the reported ones: the pick episodes choose the level (the
    /// validation episodes the restart and DAgger round), so the reported return chose nothing.
    Validation,
}

/// Mean returns on the held-out episodes ([`SeedPlan::held_out`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeldOut {
    /// The episodes.
    pub episodes: Episodes,
    /// The shipped policy's mean return.
    pub policy: f64,
    /// The teacher's, when there is one.
    pub teacher: Option<f64>,
    /// A decision tree's (the paper's CART baseline, `baselines::Method::Tree`) fitted on
    /// the same behaviour data (before any DAgger round): the yardstick for small data.
    /// Filled in by the caller (`efs` does not depend on the baselines; `derive`'s CLI
    /// measures it) before the report is rendered.
    pub tree: Option<f64>,
}

/// How the shipped policy behaves as a binary32 (`f32`) controller
/// ([`ValidPolicy::act_f32`]), on the evaluation episodes of its binary64 mean return.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Binary32 {
    /// The binary32 controller's mean return on the evaluation episodes.
    pub mean_return: f64,
    /// Steps compared: every step of the binary64 policy's own trajectories on those
    /// episodes.
    pub steps: usize,
    /// Of those, the steps at which the binary32 controller chooses another action.
    pub differing: usize,
    /// The smallest score margin of the binary64 policy over those steps
    /// ([`Agreement::min_margin`]).
    pub min_margin: Option<f64>,
    /// For a continuous policy, the largest |Δa| between the two controllers' commands
    /// over those steps ([`Agreement::max_deviation`]); a step differs when a command is
    /// farther than [`super::agree::COMMAND_TOLERANCE`] of its bounds' width.
    pub max_deviation: Option<f64>,
}

impl Binary32 {
    /// The fraction of the compared steps at which the actions differ (0 without steps).
    pub fn disagreement(&self) -> f64 {
        if self.steps == 0 {
            0.0
        } else {
            self.differing as f64 / self.steps as f64
        }
    }
}

/// Measures `policy`'s binary32 controller on `episodes`: its mean return (one rollout of
/// [`ValidPolicy::act_f32`]), and, along the binary64 policy's own trajectories on the same
/// episodes, the steps at which the two choose different actions ([`agreements`]).
pub fn binary32_check(
    ev: &Evaluator,
    policy: &ValidPolicy,
    episodes: Episodes,
) -> Result<Binary32, EfsError> {
    let (r, found) = if policy.is_continuous() {
        let f32_commands = |obs: &[f64], c: &mut [f64]| policy.command_rows_f32(obs, c);
        let r = ev.rollout_commands(&f32_commands, episodes);
        let found = super::agree::command_agreements(ev, policy, &[&f32_commands], episodes)?;
        (r, found)
    } else {
        let r = ev.rollout(&|o: &[f64]| policy.act_f32(o), episodes);
        let f32_act = |o: &[f64]| policy.act_f32(o);
        (r, agreements(ev, policy, &[&f32_act], episodes)?)
    };
    let r = r.map_err(|e| EfsError::Data(format!("binary32 rollout failed: {e}")))?;
    let a = found
        .into_iter()
        .next()
        .ok_or_else(|| EfsError::Data("no binary32 comparison".into()))?;
    Ok(Binary32 {
        mean_return: r.mean_return(),
        steps: a.steps,
        differing: a.differing,
        min_margin: a.min_margin,
        max_deviation: a.max_deviation,
    })
}

pub use super::agree::{Actor, Agreement, BINARY32_TARGET, PRINTED_TARGET, agreements};

/// The printed formula's check on the held-out episodes ([`Derived::printed`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PrintedCheck {
    /// The significant digits every number was rounded to.
    pub digits: Digits,
    /// Features whose constants stayed unrounded ([`printed::Printed::kept`]).
    pub kept: usize,
    /// How often the rounded policy took the shipped policy's action.
    pub agreement: Agreement,
}

/// Each head's cancellation ratio over a set of rows ([`Derived::cancellation`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Cancellation {
    /// The rows the ratios were computed over.
    pub rows: usize,
    /// Per head, in action order: `None` for a score that does not vary over the rows.
    pub ratios: Vec<Option<f64>>,
}

/// One round of final evolutions, scored on the validation episodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Round {
    /// Rows of data the round evolved on.
    pub rows: usize,
    /// Episodes behind those rows.
    pub episodes: usize,
    /// Each restart's score: the mean validation reward of its best level (or minus that
    /// level's imitation error without an environment).
    pub restart_scores: Vec<f64>,
    /// The round's best restart (the first of the highest score).
    pub chosen_restart: usize,
}

impl Round {
    /// The score of the round's best restart.
    pub fn score(&self) -> f64 {
        self.restart_scores[self.chosen_restart]
    }
}

impl Derived {
    /// The shipped policy: the chosen level's, refined when its refinement was kept.
    pub fn policy(&self) -> &ValidPolicy {
        self.level_policy(self.chosen)
    }

    /// Level `k`'s policy as the front has it: refined when its refinement was kept.
    pub fn level_policy(&self, k: usize) -> &ValidPolicy {
        let imitated = &self.levels[k].fitted.policy;
        self.front.get(k).map_or(imitated, |f| f.policy(imitated))
    }

    /// Whether the shipped policy's heads are the refined ones.
    pub fn refined(&self) -> bool {
        self.front
            .get(self.chosen)
            .is_some_and(FrontLevel::is_refined)
    }

    /// What the exact rewrites did to the shipped policy (`None` when they were off).
    pub fn shipped_rewrites(&self) -> Option<&RewriteStats> {
        self.rewrites.get(self.chosen)
    }

    /// The shipped policy's mean return on the evaluation episodes.
    pub fn reward(&self) -> Option<f64> {
        match self.front.get(self.chosen) {
            Some(f) => f.returns().evaluation,
            None => self.levels[self.chosen].reward,
        }
    }
}

/// The teacher, as DAgger, its validation and the held-out episodes ask it: the action it
/// takes in a state, and whether it has failed so far.
#[derive(Clone, Copy)]
pub struct Labeller<'a> {
    /// The action the teacher takes in a state. A teacher that can fail (say, a network
    /// with a non-finite score) returns a stand-in action and reports through `failure`.
    pub act: &'a (dyn Fn(&[f64]) -> usize + Sync),
    /// The same actions for a batch of observations at once (a network's batched forward
    /// pass), when the teacher has one: the teacher's own rollouts (its validation and
    /// held-out returns) then run in lockstep with one call per step. It must give each row
    /// the action `act` gives it.
    pub rows: Option<crate::env::rollout::RowsAct<'a>>,
    /// For continuous actions: the teacher's commands for a batch of observations
    /// ([`crate::env::rollout::CommandsAct`]), which DAgger, the validation and the
    /// held-out episodes use instead of `act` (a continuous teacher's `act` is not asked).
    pub commands: Option<crate::env::rollout::CommandsAct<'a>>,
    /// The teacher's first failure so far, if any: the pipeline stops after the stage
    /// that met it, with [`EfsError::Teacher`], instead of going on with stand-in labels.
    pub failure: &'a (dyn Fn() -> Option<String> + Sync),
}

impl<'a> Labeller<'a> {
    /// A teacher that cannot fail.
    pub fn infallible(act: &'a (dyn Fn(&[f64]) -> usize + Sync)) -> Labeller<'a> {
        Labeller {
            act,
            rows: None,
            commands: None,
            failure: &|| None,
        }
    }

    /// A continuous teacher that cannot fail: its commands on rows.
    pub fn infallible_commands(commands: crate::env::rollout::CommandsAct<'a>) -> Labeller<'a> {
        Labeller {
            act: &|_| 0,
            rows: None,
            commands: Some(commands),
            failure: &|| None,
        }
    }

    /// The teacher's own rollout on `episodes`: in lockstep batches when it acts on rows;
    /// its commands in a continuous environment.
    fn rollout(&self, ev: &Evaluator, episodes: Episodes) -> Result<Rollout, EnvError> {
        if ev.spec().is_continuous() {
            return match self.commands {
                Some(c) => ev.rollout_commands(c, episodes),
                None => Err(EnvError::NeedsCommand {
                    env: ev.id().to_owned(),
                }),
            };
        }
        match self.rows {
            Some(rows) => ev.rollout_rows(rows, episodes),
            None => ev.rollout(self.act, episodes),
        }
    }

    /// Fails with the teacher's first failure, naming the stage that met it.
    fn check(&self, stage: &str) -> Result<(), EfsError> {
        match (self.failure)() {
            Some(e) => Err(EfsError::Teacher(format!("{stage}: {e}"))),
            None => Ok(()),
        }
    }
}

/// Runs the whole pipeline on behaviour data (no teacher, so no DAgger rounds).
pub fn derive(
    cfg: &DeriveConfig,
    data: &Samples<'_>,
    meta: &PolicyMeta,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<Derived, EfsError> {
    derive_with_teacher(cfg, data, None, meta, progress)
}

/// Runs the whole pipeline on behaviour data, with the teacher at hand for DAgger rounds.
pub fn derive_with_teacher(
    cfg: &DeriveConfig,
    data: &Samples<'_>,
    teacher: Option<Labeller<'_>>,
    meta: &PolicyMeta,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<Derived, EfsError> {
    cfg.check()?;
    if cfg.dagger_rounds > 0 && teacher.is_none() {
        return Err(EfsError::Param(
            "DAgger rounds need a teacher to label the learner's states (not available with \
             recorded data)"
                .into(),
        ));
    }
    let mut timings = Vec::new();
    // The one environment every stage evaluates in.
    let ev = cfg.evaluator()?;
    let base_operators = allowed_efs_operators(cfg)?;
    // 1. Operator search.
    let (operators, opsearch_result) = match (&cfg.opsearch, &ev) {
        (Some(ga), Some(ev)) => {
            let result = search_operators(cfg, ga, ev, data, meta, progress, &mut timings)?;
            (result.best.chromosome.ops(), Some(result))
        }
        _ => (base_operators, None),
    };
    // 2. Evolution with the chosen set, then 3. simplification and evaluation. With
    // restarts or DAgger rounds, the candidate whose best level scores highest on the
    // validation episodes wins.
    let params = EfsParams {
        operators: operators.clone(),
        ..cfg.efs.clone()
    }
    .check()?;
    let meta = PolicyMeta {
        operators: params.operators.clone(),
        ..meta.clone()
    };
    // The environment and teacher DAgger runs with (checked above: both are there when
    // rounds are asked for).
    let dagger = match (&ev, teacher) {
        (Some(ev), Some(teacher)) if cfg.dagger_rounds > 0 => {
            let until = if cfg.dagger_until_teacher {
                Some(validate_teacher(ev, teacher, progress, &mut timings)?)
            } else {
                None
            };
            Some(Dagger { ev, teacher, until })
        }
        _ => None,
    };
    let Evolved {
        evolution,
        ranking,
        rounds,
        chosen_round,
        mut aggregate,
    } = if cfg.validates() {
        let run = Run {
            cfg,
            ev: ev.as_ref(),
            progress,
        };
        evolve_validated(run, data, &params, &meta, dagger, &mut timings)?
    } else {
        evolve_once(cfg, data, &params, progress, &mut timings)?
    };
    let shipped_data = match &mut aggregate {
        Some((rec, rows)) if chosen_round > 0 => {
            rec.truncate(*rows);
            rec.samples()
        }
        _ => *data,
    };
    let (levels, pick, rewrites) = simplify_and_evaluate(
        ev.as_ref(),
        (cfg.level_choice, cfg.rewrite, cfg.simplification),
        &evolution,
        &shipped_data,
        &meta,
        progress,
        &mut timings,
    )?;
    let mut front = imitated_front(&levels, pick, ev.is_some());
    let refinement_time = match (&ev, &cfg.refine) {
        (Some(ev), Some(params)) => Some(refine_front(
            cfg,
            ev,
            params,
            (&levels, &mut front),
            (&shipped_data, &evolution.sets),
            progress,
            &mut timings,
        )?),
        _ => None,
    };
    let (chosen, pick) = choose_level(cfg, ev.as_ref(), &levels, &mut front)?;
    // A copy: the front's held-out episodes are filled in below, while this is measured.
    let shipped_policy: Option<ValidPolicy> = match front.get(chosen) {
        Some(f) => Some(f.policy(&levels[chosen].fitted.policy).clone()),
        None => levels.get(chosen).map(|l| l.fitted.policy.clone()),
    };
    let shipped = shipped_policy.as_ref();
    let binary32 = match (&ev, cfg.binary32, shipped) {
        (Some(ev), true, Some(p)) => Some(shipped_binary32(ev, p, progress, &mut timings)?),
        _ => None,
    };
    let (held_out, printed, binary32_held_out) = match (&ev, shipped, cfg.held_out) {
        (Some(ev), Some(p), true) => {
            front_held_out(ev, &levels, &mut front, progress, &mut timings)?;
            let measured = front.get(chosen).and_then(|f| f.returns().held_out);
            let h = held_out(ev, (p, measured), teacher, progress, &mut timings)?;
            let (printed, b32) = held_out_agreement(ev, p, cfg, progress, &mut timings)?;
            (Some(h), printed, b32)
        }
        _ => (None, None, None),
    };
    let cancellation = shipped.map(|p| cancellation(p, &shipped_data));
    let allowed_operators = cfg.allowed_operators.as_ref().map(|allowed| {
        let mut ops = allowed.clone();
        ops.sort();
        ops
    });
    Ok(Derived {
        opsearch: opsearch_result,
        operators,
        allowed_operators,
        binary32,
        evolution,
        ranking,
        levels,
        chosen,
        rounds,
        chosen_round,
        teacher_validation: dagger.and_then(|d| d.until),
        level_choice: cfg.level_choice,
        max_total_size: cfg.max_total_size,
        front,
        pick,
        refinement_time,
        rewrites,
        held_out,
        printed,
        binary32_held_out,
        cancellation: cancellation.transpose()?,
        timings,
    })
}

/// The front before any refinement: every level's imitated fit with its returns (its
/// returns on the pick episodes, one per episode, when they were run). Empty without an
/// environment.
fn imitated_front(levels: &[Level], pick: Vec<Vec<f64>>, has_env: bool) -> Vec<FrontLevel> {
    if !has_env {
        return Vec::new();
    }
    levels
        .iter()
        .zip(pick.into_iter().chain(std::iter::repeat(Vec::new())))
        .map(|(l, pick)| FrontLevel {
            k: l.k,
            mse: l.fitted.mse,
            imitated: Returns {
                pick,
                evaluation: l.reward,
                held_out: None,
            },
            refinement: None,
            refined: None,
            structure: None,
            agreement: None,
        })
        .collect()
}

/// The shipped policy's cancellation ratios over the data it was fitted on.
fn cancellation(policy: &ValidPolicy, data: &Samples<'_>) -> Result<Cancellation, EfsError> {
    let columns: Vec<&[f64]> = data.columns.iter().map(Vec::as_slice).collect();
    super::cancel::ratios(policy, &columns).map(|ratios| Cancellation {
        rows: data.n_rows(),
        ratios,
    })
}

/// Wall time per stage, in the order the stages ran ([`Derived::timings`]).
type Timings = Vec<(&'static str, Duration)>;

/// The EFS operator set restricted to the allowed operators: the set used without the
/// operator search. Refused when the restriction leaves nothing of a non-empty set.
fn allowed_efs_operators(cfg: &DeriveConfig) -> Result<Vec<Op>, EfsError> {
    let base = cfg.efs.check()?;
    let operators: Vec<Op> = base
        .operators
        .iter()
        .copied()
        .filter(|&op| cfg.allows(op))
        .collect();
    if operators.is_empty() && !base.operators.is_empty() {
        return Err(EfsError::Param(
            "no operator of the EFS operator set is among the allowed operators".into(),
        ));
    }
    Ok(operators)
}

/// The operator search in environment `id`: a GA over operator sets within the allowed
/// operators, each set scored by a short EFS run (2/5 of the generations) evaluated on the
/// operator search's episodes. A set whose run fails scores −∞.
fn search_operators(
    cfg: &DeriveConfig,
    ga: &GaParams,
    ev: &Evaluator,
    data: &Samples<'_>,
    meta: &PolicyMeta,
    progress: &(dyn Fn(Event) + Sync),
    timings: &mut Timings,
) -> Result<OpSearch, EfsError> {
    let t = Instant::now();
    let short = EfsParams {
        generations: (cfg.efs.generations * 2).div_ceil(5),
        ..cfg.efs.clone()
    };
    let evaluations = (ga.population * (ga.generations + 1)) as u64;
    progress(Event::Start("operator search", evaluations));
    let fitness = |ops: &[Op], seed: u64| -> f64 {
        let score = (|| {
            let p = EfsParams {
                operators: ops.to_vec(),
                ..short.clone()
            }
            .check()?;
            let evo = evolve_all(data, &p, seed)?;
            let m = PolicyMeta {
                operators: p.operators.clone(),
                ..meta.clone()
            };
            let fitted = fit_policy(&evo.sets, data, &m, None)?;
            ev.mean_return(&fitted.policy, ev.seeds().search)
        })();
        progress(Event::Tick);
        score.unwrap_or(f64::NEG_INFINITY)
    };
    let ga = GaParams {
        universe: ga
            .universe
            .iter()
            .copied()
            .filter(|&op| cfg.allows(op))
            .collect(),
        ..ga.clone()
    };
    let result = opsearch::search(&ga, cfg.seed, &fitness, &mut |_, _| {})?;
    progress(Event::Finish);
    timings.push(("operator search", t.elapsed()));
    Ok(result)
}

/// The teacher's mean return on the validation episodes: the score at which DAgger stops.
fn validate_teacher(
    ev: &Evaluator,
    teacher: Labeller<'_>,
    progress: &(dyn Fn(Event) + Sync),
    timings: &mut Timings,
) -> Result<f64, EfsError> {
    let t = Instant::now();
    progress(Event::Start("teacher validation", 1));
    let r = teacher
        .rollout(ev, ev.seeds().validation)
        .map_err(|e| EfsError::Data(format!("teacher validation failed: {e}")))?;
    teacher.check("the teacher on the validation episodes")?;
    progress(Event::Finish);
    timings.push(("teacher validation", t.elapsed()));
    Ok(r.mean_return())
}

/// What every validated evolution of a run shares: the settings, the evaluator (`None`:
/// imitation only) and the progress sink.
#[derive(Clone, Copy)]
struct Run<'a> {
    cfg: &'a DeriveConfig,
    ev: Option<&'a Evaluator>,
    progress: &'a (dyn Fn(Event) + Sync),
}

/// What DAgger rounds run with.
#[derive(Clone, Copy)]
struct Dagger<'a> {
    /// The environment the learner runs in.
    ev: &'a Evaluator,
    /// Labels the states the learner visits.
    teacher: Labeller<'a>,
    /// The teacher's validation return, at which the rounds stop (with
    /// [`DeriveConfig::dagger_until_teacher`]).
    until: Option<f64>,
}

/// The final evolution that ships, and the rounds that chose it.
struct Evolved {
    evolution: Evolution,
    ranking: Vec<Vec<Ranked>>,
    /// Empty without validation.
    rounds: Vec<Round>,
    chosen_round: usize,
    /// The data DAgger aggregated, and how many of its rows the shipped round evolved on
    /// (`None` when no DAgger rollout ran).
    aggregate: Option<(Recording, usize)>,
}

/// The single final evolution of a run that does not validate (one restart, no DAgger).
fn evolve_once(
    cfg: &DeriveConfig,
    data: &Samples<'_>,
    params: &ValidEfsParams,
    progress: &(dyn Fn(Event) + Sync),
    timings: &mut Timings,
) -> Result<Evolved, EfsError> {
    let t = Instant::now();
    let (evolution, ranking) = evolve_ranked(data, params, cfg.seed, progress)?;
    timings.push(("evolution", t.elapsed()));
    Ok(Evolved {
        evolution,
        ranking,
        rounds: Vec::new(),
        chosen_round: 0,
        aggregate: None,
    })
}

/// The final evolutions of a run that validates ([`DeriveConfig::validates`]): round 0 on
/// `data`, then each DAgger round on the data aggregated so far, until the rounds run out
/// or the best level so far scores the teacher's validation return. The best round's best
/// restart ships.
fn evolve_validated(
    run: Run<'_>,
    data: &Samples<'_>,
    params: &ValidEfsParams,
    meta: &PolicyMeta,
    dagger: Option<Dagger<'_>>,
    timings: &mut Timings,
) -> Result<Evolved, EfsError> {
    let Run { cfg, progress, .. } = run;
    let t = Instant::now();
    let mut evolution_time = Duration::ZERO;
    let mut dagger_time = Duration::ZERO;
    let mut rounds = Vec::new();
    let mut chosen_round = 0;
    // The data of the round that ships: the aggregate only grows, so a row count names it.
    let mut aggregate: Option<(Recording, usize)> = None;
    let mut best: Option<Candidate> = None;
    for round in 0..=cfg.dagger_rounds {
        let round_data = aggregate.as_ref().map_or(*data, |(rec, _)| rec.samples());
        let (summary, candidate) =
            best_restart(run, &round_data, params, meta, round, &mut evolution_time)?;
        rounds.push(summary);
        let learner = candidate.level.fitted.policy.clone();
        if best
            .as_ref()
            .is_none_or(|b| simplify::better(&candidate.level, &b.level))
        {
            best = Some(candidate);
            chosen_round = round;
            if let Some((rec, rows)) = &mut aggregate {
                *rows = rec.n_rows();
            }
        }
        let learned_enough = dagger
            .and_then(|d| d.until)
            .zip(best.as_ref().and_then(|b| b.level.reward))
            .is_some_and(|(t, r)| r >= t);
        let Some(dagger) = dagger.filter(|_| round < cfg.dagger_rounds && !learned_enough) else {
            break;
        };
        let te = Instant::now();
        let visited = dagger_rollout(dagger, &learner, round, progress)?;
        let (rec, _) = aggregate.get_or_insert_with(|| (Recording::from_samples(data), 0));
        rec.append(&visited);
        dagger_time += te.elapsed();
    }
    timings.push(("evolution", evolution_time));
    if rounds.len() > 1 {
        timings.push(("dagger rollouts", dagger_time));
    }
    timings.push(("validation", t.elapsed() - evolution_time - dagger_time));
    let best = best.expect("at least one round");
    Ok(Evolved {
        evolution: best.evolution,
        ranking: best.ranking,
        rounds,
        chosen_round,
        aggregate,
    })
}

/// The rows for DAgger round `round + 1`: `learner` runs the DAgger episodes' block
/// `round` (seeds after the previous rounds') and the teacher labels every state it visits.
fn dagger_rollout(
    dagger: Dagger<'_>,
    learner: &ValidPolicy,
    round: usize,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<Recording, EfsError> {
    let episodes = dagger.ev.seeds().dagger.block(round);
    progress(Event::Start("dagger rollout", 1));
    let visited = if dagger.ev.spec().is_continuous() {
        let Some(teacher) = dagger.teacher.commands else {
            return Err(EfsError::Param(
                "DAgger in a continuous environment needs the teacher's commands".into(),
            ));
        };
        Recording::record_commands(
            dagger.ev.source(),
            &|obs: &[f64], c: &mut [f64]| learner.command_rows(obs, c),
            Some(teacher),
            episodes.count,
            episodes.first,
        )
    } else {
        let one_by_one = |obs: &[f64], out: &mut [usize]| {
            crate::env::rollout::row_by_row(dagger.teacher.act, obs, out)
        };
        Recording::record_source(
            dagger.ev.source(),
            &|obs: &[f64], a: &mut [usize]| learner.act_rows(obs, a),
            Some(dagger.teacher.rows.unwrap_or(&one_by_one)),
            episodes.count,
            episodes.first,
        )
    }
    .map_err(|e| EfsError::Data(format!("DAgger rollout failed: {e}")))?;
    dagger
        .teacher
        .check(&format!("the teacher labelling DAgger round {}", round + 1))?;
    progress(Event::Finish);
    Ok(visited)
}

/// The levels, each level's returns on the pick episodes (one per episode, when they
/// choose the level), and what the rewrites did to each level (empty without them).
type Series = (Vec<Level>, Vec<Vec<f64>>, Vec<RewriteStats>);

/// The simplification series of the shipped evolution on the data it evolved on (rewritten
/// when `rewrite` asks), each level evaluated on the evaluation episodes and, with
/// [`LevelChoice::Validation`], run on the pick episodes too.
fn simplify_and_evaluate(
    ev: Option<&Evaluator>,
    (rule, rewrite, how): (LevelChoice, bool, Simplification),
    evolution: &Evolution,
    data: &Samples<'_>,
    meta: &PolicyMeta,
    progress: &(dyn Fn(Event) + Sync),
    timings: &mut Timings,
) -> Result<Series, EfsError> {
    let t = Instant::now();
    let (levels, rewrites) = evaluated_series(
        ev.map(|ev| (ev, ev.seeds().evaluation)),
        (evolution, rewrite, how),
        data,
        meta,
        "simplification",
        progress,
    )?;
    let pick = match (ev, rule) {
        (Some(ev), LevelChoice::Validation) => {
            progress(Event::Start("level pick episodes", levels.len() as u64));
            let returns = levels
                .iter()
                .map(|l| {
                    let r = pick_returns(ev, &l.fitted.policy);
                    progress(Event::Tick);
                    r
                })
                .collect::<Result<Vec<_>, _>>()?;
            progress(Event::Finish);
            returns
        }
        _ => Vec::new(),
    };
    timings.push(("simplification and evaluation", t.elapsed()));
    Ok((levels, pick, rewrites))
}

/// `policy`'s return on each of the episodes that pick the front's level.
fn pick_returns(ev: &Evaluator, policy: &ValidPolicy) -> Result<Vec<f64>, EfsError> {
    Ok(ev
        .policy_rollout(policy, ev.seeds().pick)
        .map_err(|e| EfsError::Data(format!("level pick rollout failed: {e}")))?
        .returns)
}

/// The level that ships and, with [`LevelChoice::Validation`], the pick that chose it: the
/// smallest good level on the pick episodes ([`front::pick`]) among those within the
/// size limit. With [`LevelChoice::Evaluation`] (the paper's rule) or without an
/// environment, the best level within the limit on the evaluation episodes (or by imitation
/// error), ties to fewer features; the front's refined heads count where they were kept.
fn choose_level(
    cfg: &DeriveConfig,
    ev: Option<&Evaluator>,
    levels: &[Level],
    front: &mut [FrontLevel],
) -> Result<(usize, Option<Pick>), EfsError> {
    // Levels as the front has them (refined where kept), for the evaluation rule.
    let as_shipped: Vec<Level> = levels
        .iter()
        .map(|l| Level {
            reward: front.get(l.k).map_or(l.reward, |f| f.returns().evaluation),
            ..l.clone()
        })
        .collect();
    let chosen = choose_within(&as_shipped, cfg.max_total_size)?;
    let (Some(ev), LevelChoice::Validation) = (ev, cfg.level_choice) else {
        return Ok((chosen, None));
    };
    for f in front.iter_mut().filter(|f| f.agreement.is_none()) {
        let p = f.policy(&levels[f.k].fitted.policy);
        if cfg.max_total_size.is_none_or(|m| front::total_size(p) <= m) {
            f.agreement = Some(level_agreement(ev, p, cfg, ev.seeds().pick)?.0);
        }
    }
    let sizes: Vec<(u64, usize, usize)> = front
        .iter()
        .map(|f| front::size(f.policy(&levels[f.k].fitted.policy)))
        .collect();
    let candidates: Vec<front::Candidate<'_>> = front
        .iter()
        .zip(&sizes)
        .filter(|(_, size)| cfg.max_total_size.is_none_or(|m| size.0 <= m))
        .map(|(f, &size)| front::Candidate {
            level: f.k,
            size,
            returns: &f.returns().pick,
            stable: f.agreement.map(|a| a.stable()),
        })
        .collect();
    let best_mean = candidates
        .iter()
        .map(|c| c.returns.iter().sum::<f64>() / c.returns.len().max(1) as f64)
        .fold(f64::NEG_INFINITY, f64::max);
    let rule = PickRule {
        tolerance: cfg
            .pick_tolerance
            .unwrap_or_else(|| front::default_tolerance(ev.id(), best_mean)),
        alpha: front::PICK_ALPHA,
        episodes: ev.seeds().pick,
    };
    match front::pick(&candidates, rule).map_err(EfsError::Data)? {
        Some(p) => Ok((p.picked, Some(p))),
        // No level within the limit: `choose_within` said so above.
        None => Ok((chosen, None)),
    }
}

/// How `policy`'s printed formula (at [`DeriveConfig::digits`]) and, with
/// [`DeriveConfig::binary32`], its binary32 controller agree with it along its own
/// trajectories on `episodes`; with the number of features the printed formula kept
/// unrounded ([`printed::Printed::kept`]). The front's pick asks on the pick episodes, the
/// report on the held-out ones.
fn level_agreement(
    ev: &Evaluator,
    policy: &ValidPolicy,
    cfg: &DeriveConfig,
    episodes: Episodes,
) -> Result<(LevelAgreement, usize), EfsError> {
    let rounded = printed::print(policy, cfg.digits);
    if policy.is_continuous() {
        let printed_commands =
            |o: &[f64], c: &mut [f64]| rounded.policy.commands_into(o, &mut Vec::new(), c);
        let f32_commands = |o: &[f64], c: &mut [f64]| policy.command_rows_f32(o, c);
        let mut others: Vec<super::agree::CommandActor<'_>> = vec![&printed_commands];
        if cfg.binary32 {
            others.push(&f32_commands);
        }
        let found = super::agree::command_agreements(ev, policy, &others, episodes)?;
        let agreement = LevelAgreement {
            printed: found[0],
            binary32: found.get(1).copied(),
        };
        return Ok((agreement, rounded.kept));
    }
    let printed_act = |o: &[f64]| rounded.policy.act(o);
    let f32_act = |o: &[f64]| policy.act_f32(o);
    let mut others: Vec<Actor<'_>> = vec![&printed_act];
    if cfg.binary32 {
        others.push(&f32_act);
    }
    let found = agreements(ev, policy, &others, episodes)?;
    let agreement = LevelAgreement {
        printed: found[0],
        binary32: found.get(1).copied(),
    };
    Ok((agreement, rounded.kept))
}

/// The levels of total feature size at most `max_size` (all without a limit), in order.
fn within(levels: &[Level], max_size: Option<u64>) -> impl Iterator<Item = &Level> {
    levels
        .iter()
        .filter(move |l| max_size.is_none_or(|m| l.fitted.total_size <= m))
}

/// The index of the level [`simplify::choose`] ships among those of total feature size at
/// most `max_size` (all without a limit): `derive`'s level choice. An error when none is
/// that small.
pub fn choose_within(levels: &[Level], max_size: Option<u64>) -> Result<usize, EfsError> {
    match (simplify::choose(within(levels, max_size)), max_size) {
        (Some(l), _) => Ok(l.k),
        (None, Some(m)) if !levels.is_empty() => Err(EfsError::Param(format!(
            "no simplification level has a total feature size of at most {m} (the smallest \
             has {})",
            levels
                .iter()
                .map(|l| l.fitted.total_size)
                .min()
                .unwrap_or(0)
        ))),
        (None, _) => Ok(0),
    }
}

/// The shipped policy as an f32 controller, on the episodes of its reported return (when
/// [`DeriveConfig::binary32`] asks and there is an environment).
fn shipped_binary32(
    ev: &Evaluator,
    shipped: &ValidPolicy,
    progress: &(dyn Fn(Event) + Sync),
    timings: &mut Timings,
) -> Result<Binary32, EfsError> {
    let t = Instant::now();
    progress(Event::Start("binary32 check", 1));
    let b = binary32_check(ev, shipped, ev.seeds().evaluation)?;
    progress(Event::Finish);
    timings.push(("binary32 check", t.elapsed()));
    Ok(b)
}

/// The reward refinement of the front: the heads of every level [`RefineParams::levels`]
/// names within the size limit, each searched by CMA-ES on the refinement episodes with a
/// share of the budget in proportion to its number of parameters (small levels are cheap).
/// A level's refined heads replace its imitated ones if they beat them on the refinement
/// check episodes; they are then run on the pick episodes (with
/// [`LevelChoice::Validation`], which chooses among the levels next) and the evaluation
/// episodes (reported). Returns the wall time.
fn refine_front(
    cfg: &DeriveConfig,
    ev: &Evaluator,
    params: &RefineParams,
    (levels, front): (&[Level], &mut [FrontLevel]),
    (data, sets): (&Samples<'_>, &FeatureSets),
    progress: &(dyn Fn(Event) + Sync),
    timings: &mut Timings,
) -> Result<Duration, EfsError> {
    let t = Instant::now();
    let seed = crate::seeds::splitmix(cfg.seed ^ 0x7265_6669_6e65); // "refine"
    let ks: Vec<usize> = within(levels, cfg.max_total_size)
        .map(|l| l.k)
        .filter(|&k| params.levels.contains(k))
        .collect();
    let n_params = |k: usize| refine::parameters(levels[k].fitted.policy.policy()).len();
    let total: usize = ks.iter().map(|&k| n_params(k)).sum::<usize>().max(1);
    let start = |generations| progress(Event::Start("refinement", generations));
    let tick = || progress(Event::Tick);
    for &k in &ks {
        let share = n_params(k) as f64 / total as f64;
        let part = RefineParams {
            evaluations: ((params.evaluations as f64 * share) as usize).max(1),
            max_steps: (params.max_steps as f64 * share) as u64,
            time_limit: params.time_limit.map(|d| d.mul_f64(share)),
            ..params.clone()
        };
        let policy = &levels[k].fitted.policy;
        let basis = refine::Whitening::new(policy, data);
        let r = refine::refine(ev, policy, &basis, &part, seed, &start, &tick)?;
        progress(Event::Finish);
        let refined = if r.kept {
            let pick = match cfg.level_choice {
                LevelChoice::Validation => pick_returns(ev, &r.policy)?,
                LevelChoice::Evaluation => Vec::new(),
            };
            Some(Returns {
                pick,
                evaluation: Some(ev.mean_return(&r.policy, ev.seeds().evaluation)?),
                held_out: None,
            })
        } else {
            None
        };
        front[k].refinement = Some(r);
        front[k].refined = refined;
    }
    let elapsed = t.elapsed();
    timings.push(("refinement", elapsed));
    if cfg.structure.structures > 0 {
        let t = Instant::now();
        // Only levels smaller than the one the pick would ship now can change what ships.
        let (bound, _) = choose_level(cfg, Some(ev), levels, &mut *front)?;
        let size = |f: &FrontLevel| front::size(f.policy(&levels[f.k].fitted.policy));
        let limit = size(&front[bound]);
        for &k in &ks {
            if size(&front[k]) < limit {
                restructure(cfg, ev, (&levels[k], &mut front[k]), (data, sets), progress)?;
            }
        }
        timings.push(("structure search", t.elapsed()));
    }
    Ok(elapsed)
}

/// The structure search ([`super::structure`]) of `level` when it is small enough (at most
/// [`StructureParams::max_terms`] terms; [`refine_front`] asks only for levels smaller than
/// the one the pick ships without it): from the front's policy of the level, seeded by
/// the run's seed and the level; its policy replaces the level's when it beat it on the
/// refinement check episodes, and is then run on the pick and evaluation episodes.
fn restructure(
    cfg: &DeriveConfig,
    ev: &Evaluator,
    (level, f): (&Level, &mut FrontLevel),
    (data, sets): (&Samples<'_>, &FeatureSets),
    progress: &(dyn Fn(Event) + Sync),
) -> Result<(), EfsError> {
    let start = f.policy(&level.fitted.policy).clone();
    let terms = front::terms_and_nodes(&start).0;
    if cfg.structure.structures == 0 || terms == 0 || terms > cfg.structure.max_terms {
        return Ok(());
    }
    let seed = crate::seeds::splitmix(cfg.seed ^ 0x7374_7275_6374 ^ ((level.k as u64) << 48)); // "struct"
    let ops = start.policy().operators.clone();
    progress(Event::Start(
        "structure search",
        cfg.structure.structures as u64,
    ));
    let s = structure::search(
        ev,
        &start,
        (data, sets),
        (&ops, cfg.efs.feature_size),
        &cfg.structure,
        seed,
        &|| progress(Event::Tick),
    )?;
    progress(Event::Finish);
    if s.kept {
        f.refined = Some(Returns {
            pick: match cfg.level_choice {
                LevelChoice::Validation => pick_returns(ev, &s.policy)?,
                LevelChoice::Evaluation => Vec::new(),
            },
            evaluation: Some(ev.mean_return(&s.policy, ev.seeds().evaluation)?),
            held_out: None,
        });
    }
    if s.kept {
        // Measured again for the new policy when the pick asks.
        f.agreement = None;
    }
    f.structure = Some(s);
    Ok(())
}

/// Every level of the front on the held-out episodes, imitated and (where kept) refined:
/// reported, never used.
fn front_held_out(
    ev: &Evaluator,
    levels: &[Level],
    front: &mut [FrontLevel],
    progress: &(dyn Fn(Event) + Sync),
    timings: &mut Timings,
) -> Result<(), EfsError> {
    let t = Instant::now();
    let episodes = ev.seeds().held_out;
    let runs = front.len() + front.iter().filter(|f| f.is_refined()).count();
    progress(Event::Start("front held-out", runs as u64));
    for f in front.iter_mut() {
        let imitated = &levels[f.k].fitted.policy;
        f.imitated.held_out = Some(ev.mean_return(imitated, episodes)?);
        progress(Event::Tick);
        if f.is_refined() {
            let r = ev.mean_return(f.policy(imitated), episodes)?;
            if let Some(refined) = &mut f.refined {
                refined.held_out = Some(r);
            }
            progress(Event::Tick);
        }
    }
    progress(Event::Finish);
    timings.push(("front held-out", t.elapsed()));
    Ok(())
}

/// The shipped policy's (`measured`, when the front already ran it) and the teacher's mean
/// return on the held-out episodes.
fn held_out(
    ev: &Evaluator,
    (shipped, measured): (&ValidPolicy, Option<f64>),
    teacher: Option<Labeller<'_>>,
    progress: &(dyn Fn(Event) + Sync),
    timings: &mut Timings,
) -> Result<HeldOut, EfsError> {
    let t = Instant::now();
    let episodes = ev.seeds().held_out;
    progress(Event::Start("held-out episodes", 1));
    let policy = match measured {
        Some(r) => r,
        None => ev.mean_return(shipped, episodes)?,
    };
    let teacher_return = teacher
        .map(|t| t.rollout(ev, episodes).map(|r| r.mean_return()))
        .transpose()
        .map_err(|e| EfsError::Data(format!("teacher on the held-out episodes: {e}")))?;
    if let Some(t) = teacher {
        t.check("the teacher on the held-out episodes")?;
    }
    progress(Event::Finish);
    timings.push(("held-out episodes", t.elapsed()));
    Ok(HeldOut {
        episodes,
        policy,
        teacher: teacher_return,
        tree: None,
    })
}

/// The shipped policy's printed formula (rounded to [`DeriveConfig::digits`]) and, with
/// [`DeriveConfig::binary32`], its binary32 controller, along the policy's own trajectories
/// on the held-out episodes: one pass for both.
fn held_out_agreement(
    ev: &Evaluator,
    shipped: &ValidPolicy,
    cfg: &DeriveConfig,
    progress: &(dyn Fn(Event) + Sync),
    timings: &mut Timings,
) -> Result<(Option<PrintedCheck>, Option<Agreement>), EfsError> {
    let t = Instant::now();
    progress(Event::Start("held-out agreement", 1));
    let (found, kept) = level_agreement(ev, shipped, cfg, ev.seeds().held_out)?;
    progress(Event::Finish);
    timings.push(("held-out agreement", t.elapsed()));
    let check = PrintedCheck {
        digits: cfg.digits,
        kept,
        agreement: found.printed,
    };
    Ok((Some(check), found.binary32))
}

/// A final evolution scored on the validation episodes: its best level, the evolution and
/// its features ranked by p-value.
struct Candidate {
    level: Level,
    evolution: Evolution,
    ranking: Vec<Vec<Ranked>>,
}

/// Round `round`'s `cfg.restarts` final evolutions on `data` (restart i from seed
/// `seed + i·2⁴⁸ + round·2⁴⁰`), each restart's levels scored on the validation episodes:
/// the round's summary and its best restart (the first of the highest score).
fn best_restart(
    Run { cfg, ev, progress }: Run<'_>,
    data: &Samples<'_>,
    params: &ValidEfsParams,
    meta: &PolicyMeta,
    round: usize,
    evolution_time: &mut Duration,
) -> Result<(Round, Candidate), EfsError> {
    let mut best: Option<Candidate> = None;
    let mut restart_scores = Vec::with_capacity(cfg.restarts);
    let mut chosen_restart = 0;
    for restart in 0..cfg.restarts {
        let seed = cfg
            .seed
            .wrapping_add((restart as u64) << 48)
            .wrapping_add((round as u64) << 40);
        let t = Instant::now();
        let (evolution, ranking) = evolve_ranked(data, params, seed, progress)?;
        *evolution_time += t.elapsed();
        let (levels, _) = evaluated_series(
            ev.map(|ev| (ev, ev.seeds().validation)),
            (&evolution, cfg.rewrite, cfg.simplification),
            data,
            meta,
            "validation",
            progress,
        )?;
        let level = simplify::choose(&levels)
            .cloned()
            .ok_or_else(|| EfsError::Data("no simplification level".into()))?;
        restart_scores.push(level.reward.unwrap_or(-level.fitted.mse));
        if best
            .as_ref()
            .is_none_or(|b| simplify::better(&level, &b.level))
        {
            best = Some(Candidate {
                level,
                evolution,
                ranking,
            });
            chosen_restart = restart;
        }
    }
    let round = Round {
        rows: data.n_rows(),
        episodes: data.episode_ids().len(),
        restart_scores,
        chosen_restart,
    };
    Ok((round, best.expect("checked: at least one restart")))
}

/// One final evolution with `params` from `seed`, with its features ranked by p-value.
fn evolve_ranked(
    data: &Samples<'_>,
    params: &ValidEfsParams,
    seed: u64,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<(Evolution, Vec<Vec<Ranked>>), EfsError> {
    progress(Event::Start("evolution", 1));
    let mut evolution = evolve_all(data, params, seed)?;
    progress(Event::Finish);
    let ranking = simplify::rank(&mut evolution.sets, data);
    Ok((evolution, ranking))
}

/// The simplification series of `evolution`, each level's policy rewritten (when `rewrite`
/// asks: [`Fitted::rewritten`](super::Fitted::rewritten)) and then evaluated on the given
/// episodes (not evaluated without an environment), with what the rewrites did (empty
/// without them).
fn evaluated_series(
    on: Option<(&Evaluator, Episodes)>,
    (evolution, rewrite, how): (&Evolution, bool, Simplification),
    data: &Samples<'_>,
    meta: &PolicyMeta,
    stage: &'static str,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<(Vec<Level>, Vec<RewriteStats>), EfsError> {
    let k_max = evolution
        .sets
        .features
        .iter()
        .map(Vec::len)
        .max()
        .unwrap_or(0);
    let mut levels = match how {
        Simplification::PValue => simplify::series(&evolution.sets, data, meta, &mut |_, _| None)?,
        Simplification::Stepwise => super::stepwise::series(&evolution.sets, data, meta)?,
    };
    progress(Event::Start(stage, levels.len().max(k_max + 1) as u64));
    let mut rewrites = Vec::new();
    for level in &mut levels {
        if rewrite {
            let (fitted, stats) = level.fitted.rewritten();
            level.fitted = fitted;
            rewrites.push(stats);
        }
        if let Some((ev, episodes)) = on {
            level.reward = Some(ev.mean_return(&level.fitted.policy, episodes)?);
            progress(Event::Tick);
        }
    }
    progress(Event::Finish);
    Ok((levels, rewrites))
}
