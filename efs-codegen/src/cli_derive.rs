//! `efs-codegen derive`: from a teacher's behaviour (or a user's data) to a shipped policy.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use clap::Args;
use efs_core::efs::derive::{
    self, Agreement, BINARY32_TARGET, DeriveConfig, Derived, Event, LevelChoice, PRINTED_TARGET,
    Simplification,
};
use efs_core::efs::evaluator::{
    DAGGER_SEED, DATA_SEED, Episodes, Evaluator, HELD_OUT_SEED, PICK_SEED, REFINE_SEED, SeedPlan,
    VALIDATION_SEED,
};
use efs_core::efs::refine::{RefineLevels, RefineParams};
use efs_core::efs::report::{ReportContext, render};
use efs_core::efs::structure::StructureParams;
use efs_core::efs::{PolicyMeta, Recording, Samples};
use efs_core::env::source::EnvSpec;
use efs_core::ops::{Op, all_names};
use efs_core::policy::{Provenance, ValidPolicy};
use efs_core::printed::Digits;

use crate::cli_env::{Policy as PolicyFn, builtin};

/// Options of `derive`.
#[derive(Debug, Clone, Args)]
pub struct DeriveArgs {
    /// The environment (`cartpole`, `acrobot`, `mountaincar`, `industrial-benchmark`; with
    /// continuous actions `pendulum`, `mountaincar-continuous`), a Gymnasium environment
    /// `gym:ID` (run through the bridge; a 1-D `Box` of actions derives a continuous policy),
    /// or `none` with `--data` for imitation only.
    #[arg(long)]
    pub env: String,
    /// The teacher to imitate: a teacher directory, card, safetensors or ONNX file,
    /// `python:MODULE:CALLABLE` (with `--env gym:ID`: a Python function from a batch of
    /// observations to a batch of scores, run in the bridge's workers), or
    /// `heuristic` (a built-in rule, for smoke tests). Default: `generated/teachers/<env>/`
    /// if the current directory has one (where `teach` writes), else the shipped teacher,
    /// which is built into the binary.
    #[arg(long, conflicts_with = "data")]
    pub teacher: Option<String>,
    /// The ONNX output holding the teacher's scores, for a model with several float outputs
    /// (default: the only float output; a ZipMap output is read through its float input).
    #[arg(long, value_name = "NAME", conflicts_with = "data")]
    pub onnx_output: Option<String>,
    /// How a card-less teacher's outputs become commands, for continuous actions.
    #[command(flatten)]
    pub teacher_output: crate::cli_teach::TeacherOutputArgs,
    /// Behaviour data to learn from instead of running a teacher (CSV as written by
    /// `collect`: observation columns named as the environment names them, and an
    /// `action` column; for continuous actions, one command column per action name).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// With `--data`: translate the data's action labels: `2,0,1` (label i → action `map[i]`)
    /// or `-1:0,0:1,1:2` (label:action pairs). Recorded in the policy's provenance.
    #[arg(long, allow_hyphen_values = true)]
    pub action_map: Option<String>,
    /// Seed of the run (evolution, operator search, data split).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Skip the operator search and evolve with all 19 operators (with `--operators`,
    /// exactly those).
    #[arg(long)]
    pub no_opsearch: bool,
    /// The only operators the policy may use, comma-separated (`add,sub,mul,max,min,neg,abs`
    /// for firmware without transcendental functions): the operator search chooses among
    /// them, and `--no-opsearch` uses exactly them. Default: all 19.
    #[arg(long, value_name = "LIST")]
    pub operators: Option<String>,
    /// Evaluation episodes, the ones the reported return is measured on (seeds 0..N,
    /// disjoint from the data's; `--episodes` is an older spelling).
    #[arg(long, alias = "episodes", default_value_t = 100)]
    pub eval_episodes: usize,
    /// Held-out episodes: fresh seeds that chose nothing, where the report measures every
    /// level, the teacher and the baselines (seeds from 3 000 000). Fewer for a slow
    /// environment.
    /// With `--env gym:ID` the default is 300 (a bridged step costs far more).
    #[arg(long, default_value_t = 1000)]
    pub held_out_episodes: usize,
    /// Episodes of teacher behaviour to record (seeds 10 000 onwards).
    #[arg(long, default_value_t = 100)]
    pub data_episodes: usize,
    /// EFS generations.
    #[arg(long, default_value_t = 50)]
    pub generations: usize,
    /// Evolved features kept per action (the paper's feature number).
    #[arg(long, default_value_t = 10)]
    pub feature_number: usize,
    /// Largest evolved feature, in nodes (the paper's feature size).
    #[arg(long, default_value_t = 8)]
    pub feature_size: u64,
    /// Candidate features composed per generation (the paper: as many as the feature number).
    #[arg(long, default_value_t = 10)]
    pub candidates: usize,
    /// Chromosomes per generation of the operator search.
    #[arg(long, default_value_t = 8)]
    pub ga_population: usize,
    /// Generations of the operator search.
    #[arg(long, default_value_t = 4)]
    pub ga_generations: usize,
    /// Independent final evolutions; the restart whose best level scores highest on
    /// validation episodes (seeds from 1 000 000) ships. 1 (with `--dagger 0 --refine none
    /// --level-choice evaluation --simplification pvalue`) is the paper's protocol, `reproduce`'s EFS row; the
    /// default closes most of the gap to the teacher for a few seconds more (see
    /// ARCHITECTURE.md).
    #[arg(long, default_value_t = DEFAULT_RESTARTS)]
    pub restarts: usize,
    /// Episodes each restart and DAgger round is scored on (seeds from 1 000 000).
    #[arg(long, default_value_t = 100)]
    pub validation_episodes: usize,
    /// DAgger rounds after the first evolution: run the previous round's best policy, label
    /// the states it visits with the teacher, add them to the data and evolve again; the round
    /// scoring best on the validation episodes ships; the rounds stop early once the best
    /// policy so far scores the teacher's validation return. Needs a teacher: the default is 3 with one and 0 with
    /// `--data`. `--dagger 0 --restarts 1` is the paper's protocol.
    #[arg(long)]
    pub dagger: Option<usize>,
    /// Episodes the learner runs per DAgger round (seeds 2 000 000 onwards).
    #[arg(long, default_value_t = 100)]
    pub dagger_episodes: usize,
    /// Reward refinement after imitation: `cmaes` searches the intercepts and coefficients
    /// of the chosen level and of larger levels within `--max-size` (`--refine-levels`)
    /// with CMA-ES on mean return over the refinement episodes (seeds 4 000 000 onwards), keeping the features;
    /// the refined level best on 300 fresh check episodes (seeds 5 000 000 onwards) ships
    /// only if it beats the chosen level's imitated heads there; `none` ships the imitated
    /// heads.
    #[arg(long, default_value = "cmaes", value_parser = ["cmaes", "none"])]
    pub refine: String,
    /// The most candidate policies the refinement evaluates.
    /// With `--env gym:ID` the default is 600 (a bridged step costs far more).
    #[arg(long, default_value_t = 3000)]
    pub refine_evaluations: usize,
    /// The most environment steps the refinement takes in all (its budget: the candidates
    /// are capped at this over the imitated policy's steps on the refinement episodes).
    #[arg(long, default_value_t = 500_000_000)]
    pub refine_steps: u64,
    /// The refinement's initial step size, in score units: the search runs in coordinates
    /// where a unit step moves a head's score by one standard deviation over the data (the
    /// imitation targets are 0/1).
    #[arg(long, default_value_t = 0.1)]
    pub refine_sigma: f64,
    /// Episodes each candidate is scored on (seeds 4 000 000 onwards).
    /// With `--env gym:ID` the default is 100 (a bridged step costs far more).
    #[arg(long, default_value_t = 500)]
    pub refine_episodes: usize,
    /// Simplification levels the refinement refines, sharing its budget in proportion to
    /// their numbers of parameters: `all` (every level within `--max-size`: the whole front
    /// of size against return) or a comma-separated list of levels (their k), e.g. `0,2,5`.
    #[arg(long, default_value = "all", value_parser = parse_refine_levels)]
    pub refine_levels: RefineLevels,
    /// How the simplification series is made: `stepwise` (sparse heads: terms, observations
    /// included, chosen one at a time over all heads by forward selection, each action's
    /// score relative to the most frequent action's, nearly collinear terms skipped) or
    /// `pvalue` (the paper's: every observation in every head plus each action's top-k
    /// features by p-value).
    #[arg(long, default_value = "stepwise", value_parser = ["stepwise", "pvalue"])]
    pub simplification: String,
    /// How far below the best level's mean validation return the shipped level may be: the
    /// level that ships is the smallest whose mean is within this of the best's and which the
    /// paired signed-rank test (p < 0.05) does not find worse than the best by more than
    /// this. Default by environment: CartPole 0, Acrobot 1, MountainCar 0.5, Industrial
    /// Benchmark 2 (on the protocol's return scale).
    #[arg(long)]
    pub pick_tolerance: Option<f64>,
    /// Episodes every level of the front is run on to pick the one that ships (seeds
    /// 6 000 000 onwards): levels a point apart differ by less than a tenth of a return's
    /// spread over episodes, so the pick needs many more than the validation's 100.
    /// With `--env gym:ID` the default is 300 (a bridged step costs far more).
    #[arg(long, default_value_t = 1000)]
    pub pick_episodes: usize,
    /// Structure search on return after the refinement: per level of at most
    /// `--structure-max-terms` terms, this many mutated structures (one feature replaced by
    /// a new one from the EFS generator, coefficients refitted to the current scores, then a
    /// short CMA-ES run, which ends at a generation whose candidates all score the same),
    /// each kept if it beats the current one on the first
    /// `--structure-episodes` refinement episodes; the result ships only if it beats the
    /// level on the refinement check episodes. 0: off (the refinement alone). Only levels
    /// smaller than the one the pick would ship without it are searched.
    /// With `--env gym:ID` the default is 30 (a bridged step costs far more).
    #[arg(long, default_value_t = efs_core::efs::structure::DERIVE_STRUCTURES)]
    pub structure_search: usize,
    /// Levels with at most this many terms are structure-searched.
    #[arg(long, default_value_t = 8)]
    pub structure_max_terms: usize,
    /// Refinement episodes (the first this many) that score the mutated structures.
    /// With `--env gym:ID` the default is 30 (a bridged step costs far more).
    #[arg(long, default_value_t = 100)]
    pub structure_episodes: usize,
    /// CMA-ES candidates per mutated structure.
    /// With `--env gym:ID` the default is 20 (a bridged step costs far more).
    #[arg(long, default_value_t = 60)]
    pub structure_evaluations: usize,
    /// Play every CMA-ES candidate of the refinement and the structure search on all its
    /// episodes. By default each generation is raced: candidates play a tenth of the
    /// episodes, then twice as many, and so on, and one whose per-episode returns are
    /// behind the generation's cut (the last candidate recombination uses) by more than 3
    /// paired standard errors stops early.
    #[arg(long)]
    pub no_race: bool,
    /// Stop the refinement after this many seconds of wall time as well. The evaluation
    /// budget is deterministic; a time limit makes the result depend on the machine.
    #[arg(long)]
    pub refine_seconds: Option<f64>,
    /// Which episodes choose the simplification level: `validation` (seeds from 1 000 000,
    /// so the reported return chose nothing) or `evaluation`, the paper's rule (the level
    /// best on the very episodes that report it, an optimistic number).
    #[arg(long, default_value = "validation", value_parser = ["validation", "evaluation"])]
    pub level_choice: String,
    /// The largest total feature size (summed over the actions) the shipped level may have:
    /// the level choice considers only the simplification levels within it. Default: no limit.
    #[arg(long)]
    pub max_size: Option<u64>,
    /// Significant digits of the printed formula checked on the held-out episodes, as
    /// `show --digits D` prints it (1 to 17): REPORT.md says how often that formula, every
    /// intercept, coefficient and constant rounded to D digits, takes the shipped policy's
    /// action (target: 99.9 % of the steps).
    #[arg(long, value_name = "D", default_value_t = Digits::DEFAULT)]
    pub digits: Digits,
    /// Output directory (default `generated/<env>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
    /// The options of a `gym:ID` environment.
    #[command(flatten)]
    pub gym: crate::cli_gym::GymArgs,
    /// The flags given on the command line (their clap ids), for defaults that depend on the
    /// environment ([`BRIDGED_DEFAULTS`]).
    #[arg(skip)]
    pub given: Vec<String>,
}

/// `derive`'s default number of final evolutions (`--restarts`).
pub const DEFAULT_RESTARTS: usize = 10;

/// `derive`'s default number of DAgger rounds (`--dagger`).
pub const DEFAULT_DAGGER: usize = 3;

struct Behaviour {
    rec: Recording,
    source: String,
    teacher_label: Option<String>,
    dataset_digest: String,
    /// The `--action-map` applied to the data, canonically spelled.
    action_map: Option<String>,
    /// Episodes in `--data` (`None`: recorded here, on the seed plan's data episodes).
    data_file_episodes: Option<usize>,
    teacher: Option<PolicyFn>,
    /// The teacher on a batch of rows (a network's batched forward pass), when it has one.
    teacher_rows: Option<RowsFn>,
    /// A continuous teacher's commands on a batch of rows (then `teacher` and
    /// `teacher_rows` are `None`).
    teacher_commands: Option<CommandsFn>,
    /// The first error of the teacher while the pipeline ran it (`teacher` answers 0 then,
    /// and the pipeline stops after that stage).
    teacher_failure: TeacherFailure,
}

/// A teacher acting on observations stored row after row ([`derive::Labeller::rows`]).
type RowsFn = Box<dyn Fn(&[f64], &mut [usize]) + Sync>;

/// A continuous teacher's commands for observations stored row after row
/// ([`derive::Labeller::commands`]).
type CommandsFn = Box<dyn Fn(&[f64], &mut [f64]) + Sync>;

/// Where [`Behaviour::teacher`] keeps its first error.
type TeacherFailure = std::sync::Arc<std::sync::OnceLock<String>>;

impl Behaviour {
    /// Fails with the teacher's first error, if it had one.
    fn check_teacher(&self) -> Result<()> {
        match self.teacher_failure.get() {
            Some(e) => bail!(
                "{e} (met while the pipeline ran the teacher: DAgger labelling, the \
                 validation, evaluation or held-out episodes; nothing was written)"
            ),
            None => Ok(()),
        }
    }
}

fn digest_recording(rec: &Recording) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for c in &rec.columns {
        for v in c {
            h.update(v.to_le_bytes());
        }
    }
    for (a, e) in rec.actions.iter().zip(&rec.episodes) {
        h.update(a.to_le_bytes());
        h.update(e.to_le_bytes());
    }
    if let Some(c) = &rec.commands {
        for (i, e) in rec.episodes.iter().enumerate() {
            for col in &c.columns {
                h.update(col[i].to_le_bytes());
            }
            h.update(e.to_le_bytes());
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn behaviour(a: &DeriveArgs, ev: &Evaluator) -> Result<Behaviour> {
    let probe = ev.spec();
    let data = ev.seeds().data;
    if let Some(path) = &a.data {
        let map = crate::cli_teach::parse_action_map(a.action_map.as_deref(), probe.n_actions())?;
        let ds = efs_core::dataset::read_env_dataset(path, probe, map.as_ref())?;
        let action_map = map.map(|m| m.to_spec());
        let source = match &action_map {
            Some(m) => format!(
                "data file {} (action labels mapped label:action {m})",
                path.display()
            ),
            None => format!("data file {}", path.display()),
        };
        return Ok(Behaviour {
            source,
            teacher_label: None,
            dataset_digest: ds.digest(),
            action_map,
            data_file_episodes: Some(ds.n_episodes()),
            rec: ds.recording(probe),
            teacher: None,
            teacher_rows: None,
            teacher_commands: None,
            teacher_failure: TeacherFailure::default(),
        });
    }
    if a.teacher.as_deref() == Some("heuristic") {
        if let Some(name) = &a.onnx_output {
            bail!("--onnx-output {name}: the built-in heuristic is not an ONNX model");
        }
        let teacher = builtin("heuristic", &a.env, probe.n_actions(), a.seed)?
            .ok_or_else(|| anyhow::anyhow!("no built-in heuristic for `{}`", a.env))?;
        let one_by_one = |obs: &[f64], out: &mut [usize]| {
            efs_core::env::rollout::row_by_row(&*teacher, obs, out)
        };
        let rec = Recording::record_source(ev.source(), &one_by_one, None, data.count, data.first)?;
        let digest = digest_recording(&rec);
        return Ok(Behaviour {
            source: format!("built-in heuristic for {}", a.env),
            teacher_label: Some("heuristic".into()),
            dataset_digest: digest,
            action_map: None,
            data_file_episodes: None,
            rec,
            teacher: Some(teacher),
            teacher_rows: None,
            teacher_commands: None,
            teacher_failure: TeacherFailure::default(),
        });
    }
    let teacher = std::sync::Arc::new(match &a.teacher {
        Some(spec) => crate::cli_teach::load_any_teacher_with(
            spec,
            probe,
            &a.gym,
            a.onnx_output.as_deref(),
            a.teacher_output.teacher_output,
        )?,
        None => crate::cli_teach::default_teacher(probe, a.onnx_output.as_deref())?,
    });
    let pb = crate::cli_teach::bar(data.count as u64, "episodes of behaviour");
    let ds = crate::cli_teach::collect(&teacher, ev.source(), data.count, data.first, &pb);
    pb.finish_and_clear();
    let b_failure = TeacherFailure::default();
    let ds = ds?;
    if teacher.is_continuous() {
        return Ok(continuous_behaviour(teacher, &ds, probe));
    }
    let label = teacher.label().to_owned();
    let t = std::sync::Arc::clone(&teacher);
    let failure = std::sync::Arc::clone(&b_failure);
    let (t_rows, rows_failure) = (
        std::sync::Arc::clone(&teacher),
        std::sync::Arc::clone(&b_failure),
    );
    let teacher_rows: RowsFn = Box::new(move |obs: &[f64], actions: &mut [usize]| {
        if rows_failure.get().is_some() {
            actions.fill(0);
            return;
        }
        if let Err(e) = t_rows.act_rows(obs, actions) {
            let _ = rows_failure.set(e.to_string());
            actions.fill(0);
        }
    });
    Ok(Behaviour {
        teacher_rows: Some(teacher_rows),
        source: format!("teacher {label}"),
        teacher_label: Some(label),
        dataset_digest: ds.digest(),
        action_map: None,
        data_file_episodes: None,
        rec: ds.recording(probe),
        teacher_commands: None,
        // The pipeline asks for actions only: the first error is kept, the pipeline stops
        // after the stage that met it (`derive::Labeller::failure`) and it is reported before
        // anything is written; once there is one the teacher is no longer asked.
        teacher: Some(Box::new(move |o: &[f64]| {
            if failure.get().is_some() {
                return 0;
            }
            t.act(o).unwrap_or_else(|e| {
                let _ = failure.set(e.to_string());
                0
            })
        })),
        teacher_failure: b_failure,
    })
}

/// Parses `--operators`: comma-separated operator names, each known and listed once.
/// The behaviour of a continuous teacher, `ds` its recorded commands: the pipeline asks it
/// for commands on rows (one batched forward pass per step). Its first error is kept, and
/// then it is no longer asked (see [`Behaviour::teacher_failure`]).
fn continuous_behaviour(
    teacher: std::sync::Arc<efs_teacher::Teacher>,
    ds: &efs_core::dataset::Dataset,
    probe: &EnvSpec,
) -> Behaviour {
    let label = teacher.label().to_owned();
    let failure = TeacherFailure::default();
    let seen = std::sync::Arc::clone(&failure);
    let commands: CommandsFn = Box::new(move |obs: &[f64], out: &mut [f64]| {
        if seen.get().is_some() {
            out.fill(0.0);
            return;
        }
        let n = obs.len() / teacher.input().max(1);
        match teacher.commands_rows(obs, n) {
            Ok(c) if c.len() == out.len() => out.copy_from_slice(&c),
            Ok(c) => {
                let _ = seen.set(format!(
                    "{}: {} commands for {n} rows, expected {}",
                    teacher.label(),
                    c.len(),
                    out.len()
                ));
                out.fill(0.0);
            }
            Err(e) => {
                let _ = seen.set(e.to_string());
                out.fill(0.0);
            }
        }
    });
    Behaviour {
        source: format!("teacher {label}"),
        teacher_label: Some(label),
        dataset_digest: ds.digest(),
        action_map: None,
        data_file_episodes: None,
        rec: ds.recording(probe),
        teacher: None,
        teacher_rows: None,
        teacher_commands: Some(commands),
        teacher_failure: failure,
    }
}

pub fn parse_operators(list: &str) -> Result<Vec<Op>> {
    if list.trim().is_empty() {
        bail!(
            "--operators needs at least one operator (known: {})",
            all_names()
        );
    }
    let mut ops: Vec<Op> = Vec::new();
    for name in list.split(',').map(str::trim) {
        if name.is_empty() {
            bail!("--operators `{list}`: an empty name between commas");
        }
        let op: Op = name
            .parse()
            .map_err(|e| anyhow::anyhow!("--operators: {e}"))?;
        if ops.contains(&op) {
            bail!("--operators: `{name}` is listed twice");
        }
        ops.push(op);
    }
    Ok(ops)
}

/// The defaults that differ for a `gym:ID` environment, by flag (clap id): a step through
/// the bridge costs about a hundred native ones, so the stages that play many episodes play
/// fewer. A flag given on the command line keeps its value.
pub const BRIDGED_DEFAULTS: &[(&str, usize, Field)] = &[
    ("refine_episodes", 100, |a| &mut a.refine_episodes),
    ("refine_evaluations", 600, |a| &mut a.refine_evaluations),
    ("structure_search", 30, |a| &mut a.structure_search),
    ("structure_episodes", 30, |a| &mut a.structure_episodes),
    ("structure_evaluations", 20, |a| {
        &mut a.structure_evaluations
    }),
    ("pick_episodes", 300, |a| &mut a.pick_episodes),
    ("held_out_episodes", 300, |a| &mut a.held_out_episodes),
];

/// The field of [`DeriveArgs`] a flag sets.
pub type Field = fn(&mut DeriveArgs) -> &mut usize;

/// `a` with [`BRIDGED_DEFAULTS`] where its flags were not given.
fn with_bridged_defaults(a: &DeriveArgs) -> DeriveArgs {
    let mut b = a.clone();
    for &(id, v, field) in BRIDGED_DEFAULTS {
        if !a.given.iter().any(|g| g == id) {
            *field(&mut b) = v;
        }
    }
    b
}

/// Runs `derive`.
pub fn run(a: &DeriveArgs, command_line: &str) -> Result<()> {
    let started = Instant::now();
    let gym = crate::cli_gym::is_gym(&a.env);
    let bridged;
    let a = if gym {
        bridged = with_bridged_defaults(a);
        &bridged
    } else {
        a
    };
    let env_id = (a.env != "none").then(|| a.env.clone());
    // Every native environment derives, discrete or continuous.
    if let Some(id) = env_id.as_ref().filter(|_| !gym)
        && !efs_core::env::ENV_IDS.contains(&id.as_str())
    {
        return Err(efs_core::env::EnvError::UnknownEnv(id.clone()).into());
    }
    let mut cfg = config(a, env_id.as_deref())?;
    check_args(a, env_id.is_some())?;
    let mut made = None;
    if gym {
        // The workers start once; every stage shares them.
        let mut gym = a.gym.clone();
        crate::cli_gym::names_from_card(&mut gym, &a.env, a.teacher.as_deref());
        let envs = gym.start(&a.env)?;
        made = Some(efs_core::policy::GymMake {
            kwargs: envs.options().kwargs.clone(),
            imports: envs.options().imports.clone(),
            gymnasium: envs.handshake().gymnasium.clone(),
        });
        cfg.source = Some(std::sync::Arc::new(envs));
    }
    // The one environment and seed plan of the run: behaviour, every pipeline stage, the
    // teacher's return and the report use it.
    let Some(ev) = cfg.evaluator()? else {
        bail!(
            "--env none (imitation only) is not available from the command line yet: the \
             observation and action names come from the environment"
        );
    };
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| Path::new("generated").join(crate::cli_gym::dir_name(&a.env)));
    let b = behaviour(a, &ev)?;
    let samples: Samples<'_> = b.rec.samples();
    let mut meta = policy_meta(a, &cfg, &b, ev.spec());
    meta.provenance.gym = made;
    let bars = Bars::new();
    let failure = || b.teacher_failure.get().cloned();
    let commands = b
        .teacher_commands
        .as_deref()
        .map(|c| c as efs_core::env::rollout::CommandsAct<'_>);
    let no_action = |_: &[f64]| 0;
    let labeller = match (b.teacher.as_deref(), commands) {
        (Some(act), _) => Some(derive::Labeller {
            act,
            rows: b
                .teacher_rows
                .as_deref()
                .map(|r| r as efs_core::env::rollout::RowsAct<'_>),
            commands: None,
            failure: &failure,
        }),
        // A continuous teacher is asked for commands only.
        (None, Some(c)) => Some(derive::Labeller {
            act: &no_action,
            rows: None,
            commands: Some(c),
            failure: &failure,
        }),
        (None, None) => None,
    };
    let derived = derive::derive_with_teacher(&cfg, &samples, labeller, &meta, &|e| bars.event(e));
    bars.finish();
    // A teacher error explains whatever else went wrong.
    b.check_teacher()?;
    let mut derived = derived?;
    let policy = shipped_policy(a, &derived, env_id.is_some())?;
    let evaluation = ev.seeds().evaluation;
    let teacher_reward = match (&b.teacher_commands, &b.teacher_rows, &b.teacher) {
        (Some(c), _, _) => Some(ev.rollout_commands(&**c, evaluation)?.mean_return()),
        (None, Some(rows), _) => Some(ev.rollout_rows(&**rows, evaluation)?.mean_return()),
        (None, None, Some(t)) => Some(ev.rollout(&**t, evaluation)?.mean_return()),
        (None, None, None) => None,
    };
    b.check_teacher()?;
    if let Some(h) = &mut derived.held_out {
        h.tree = Some(tree_held_out(&ev, &samples, &meta)?);
    }
    let ctx = report_context(command_line, &ev, &b, samples.n_rows(), teacher_reward);
    // Every level of the front as `derive` would ship it (provenance and all), for
    // front.json, so that `pick` writes the same bytes a derive shipping that level would.
    let as_shipped: Vec<ValidPolicy> = (0..derived.front.len())
        .map(|k| level_as_shipped(a, &derived, k, env_id.is_some()))
        .collect::<Result<_>>()?;
    let front_plot = (!derived.front.is_empty()).then(|| crate::cli_front::PLOT_FILE.to_owned());
    let ctx = ReportContext { front_plot, ..ctx };
    // The report shows the policy as shipped, its reward in the provenance.
    let chosen = derived.chosen;
    match derived.front.get_mut(chosen).and_then(|f| f.policy_mut()) {
        Some(p) => *p = policy.clone(),
        None => derived.levels[chosen].fitted.policy = policy.clone(),
    }
    let report = render(&derived, &ctx);
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    if !derived.front.is_empty() {
        crate::cli_front::write_front(&out, &derived, &as_shipped, &ctx, ev.seeds())?;
    }
    policy.save(&out.join("policy.json"))?;
    efs_core::json::write_atomic(&out.join("REPORT.md"), report.as_bytes())
        .with_context(|| format!("writing {}", out.join("REPORT.md").display()))?;
    let elapsed = started.elapsed().as_secs_f64();
    if a.json {
        let v = summary_json(a, &derived, &out, teacher_reward, elapsed);
        out!("{}", efs_core::json::to_pretty_string(&v));
    } else {
        print_summary(a, &cfg, &derived, &out, teacher_reward, elapsed)?;
    }
    Ok(())
}

/// The decision tree baseline fitted on the run's behaviour data (before any DAgger round),
/// on the held-out episodes: what the report compares the policy with on small data.
fn tree_held_out(ev: &Evaluator, data: &Samples<'_>, meta: &PolicyMeta) -> Result<f64> {
    let tree = efs_core::baselines::fit(efs_core::baselines::Method::Tree, data, meta)?;
    if let Some(c) = &data.commands {
        // The tree regresses each command; its estimate is clipped as a policy's score is.
        let bounds = c.bounds;
        let width = bounds.len().max(1);
        let commands = |obs: &[f64], out: &mut [f64]| {
            for (o, row) in obs
                .chunks_exact(tree.n_obs().max(1))
                .zip(out.chunks_exact_mut(width))
            {
                tree.scores_into(o, row);
                for (x, b) in row.iter_mut().zip(bounds) {
                    *x = b.command(*x);
                }
            }
        };
        return Ok(ev
            .rollout_commands(&commands, ev.seeds().held_out)
            .context("the decision tree on the held-out episodes")?
            .mean_return());
    }
    Ok(ev
        .rollout(&|o: &[f64]| tree.act(o), ev.seeds().held_out)
        .context("the decision tree on the held-out episodes")?
        .mean_return())
}

/// The pipeline's settings from the flags: the paper's protocol with the flags' sizes,
/// restarts, DAgger rounds and operators.
fn config(a: &DeriveArgs, env_id: Option<&str>) -> Result<DeriveConfig> {
    let mut cfg = DeriveConfig::paper(env_id, a.seed);
    cfg.seeds = SeedPlan {
        data: Episodes::new(
            DATA_SEED,
            if a.data.is_some() { 0 } else { a.data_episodes },
        ),
        validation: Episodes::new(VALIDATION_SEED, a.validation_episodes),
        dagger: Episodes::new(DAGGER_SEED, a.dagger_episodes),
        refine: Episodes::new(REFINE_SEED, a.refine_episodes),
        pick: Episodes::new(PICK_SEED, a.pick_episodes),
        held_out: Episodes::new(HELD_OUT_SEED, a.held_out_episodes),
        ..SeedPlan::protocol(a.eval_episodes)
    };
    cfg.held_out = true;
    cfg.digits = a.digits;
    cfg.level_choice = if a.level_choice == "evaluation" {
        LevelChoice::Evaluation
    } else {
        LevelChoice::Validation
    };
    cfg.max_total_size = a.max_size;
    cfg.pick_tolerance = a.pick_tolerance;
    cfg.structure = StructureParams {
        structures: a.structure_search,
        max_terms: a.structure_max_terms,
        episodes: a.structure_episodes,
        evaluations: a.structure_evaluations,
        digits: Some(a.digits),
        race: !a.no_race,
        ..StructureParams::default()
    };
    cfg.simplification = if a.simplification == "pvalue" {
        Simplification::PValue
    } else {
        Simplification::Stepwise
    };
    cfg.refine = (a.refine == "cmaes").then(|| RefineParams {
        evaluations: a.refine_evaluations,
        max_steps: a.refine_steps,
        sigma0: a.refine_sigma,
        time_limit: a.refine_seconds.map(std::time::Duration::from_secs_f64),
        levels: a.refine_levels.clone(),
        digits: Some(a.digits),
        race: !a.no_race,
    });
    cfg.efs.generations = a.generations;
    cfg.efs.feature_number = a.feature_number;
    cfg.efs.feature_size = a.feature_size;
    cfg.efs.candidates = a.candidates;
    cfg.restarts = a.restarts;
    cfg.dagger_rounds = match (a.dagger, &a.data) {
        (Some(n), Some(_)) if n > 0 => bail!(
            "--dagger needs a teacher to label the states the learner visits; --data has none"
        ),
        (Some(n), _) => n,
        (None, Some(_)) => 0,
        (None, None) => DEFAULT_DAGGER,
    };
    // Checked before any work, like the other flags.
    cfg.allowed_operators = a.operators.as_deref().map(parse_operators).transpose()?;
    cfg.binary32 = true;
    if let Some(ga) = &mut cfg.opsearch {
        ga.population = a.ga_population;
        ga.generations = a.ga_generations;
        ga.tournament = ga.tournament.min(a.ga_population.max(1));
    }
    if a.no_opsearch {
        cfg.opsearch = None;
    }
    Ok(cfg)
}

/// `--refine-levels`: `all`, or levels (their k) separated by commas.
fn parse_refine_levels(text: &str) -> Result<RefineLevels, String> {
    if text == "all" {
        return Ok(RefineLevels::All);
    }
    let mut ks = Vec::new();
    for part in text.split(',') {
        let k: usize = part.trim().parse().map_err(|_| {
            format!("`{part}` is not a level: give `all` or levels (k) like `0,2,5`")
        })?;
        if !ks.contains(&k) {
            ks.push(k);
        }
    }
    Ok(RefineLevels::Only(ks))
}

/// Refuses flag combinations `derive` cannot run with, before any work.
fn check_args(a: &DeriveArgs, has_env: bool) -> Result<()> {
    if !has_env && a.data.is_none() {
        bail!("--env none needs --data");
    }
    for (flag, v) in [
        ("--eval-episodes", a.eval_episodes),
        ("--data-episodes", a.data_episodes),
        ("--restarts", a.restarts),
        ("--validation-episodes", a.validation_episodes),
        ("--dagger-episodes", a.dagger_episodes),
        ("--refine-evaluations", a.refine_evaluations),
        ("--refine-episodes", a.refine_episodes),
        ("--pick-episodes", a.pick_episodes),
    ] {
        if v == 0 {
            bail!("{flag} must be at least 1");
        }
    }
    // Checked here rather than with clap's `requires`, which `--teacher` (in conflict with
    // `--data`) would waive.
    if a.action_map.is_some() && a.data.is_none() {
        bail!("--action-map translates the action labels of --data: it needs --data");
    }
    Ok(())
}

/// The shipped policy's names and provenance (its operators are filled in by the pipeline).
fn policy_meta(a: &DeriveArgs, cfg: &DeriveConfig, b: &Behaviour, probe: &EnvSpec) -> PolicyMeta {
    PolicyMeta {
        env: a.env.clone(),
        observations: probe.obs_names.clone(),
        actions: probe.action_names.clone(),
        operators: vec![],
        provenance: Provenance {
            seed: Some(a.seed),
            teacher: b.teacher_label.clone(),
            dataset_digest: Some(b.dataset_digest.clone()),
            action_map: b.action_map.clone(),
            note: cfg.allowed_operators.as_ref().map(|allowed| {
                let mut ops = allowed.clone();
                ops.sort();
                let names: Vec<&str> = ops.iter().map(|o| o.name()).collect();
                format!(
                    "operators restricted to {} (derive --operators)",
                    names.join(",")
                )
            }),
            tool_version: env!("CARGO_PKG_VERSION").to_owned(),
            ..Provenance::default()
        },
    }
}

/// The chosen level's policy, with its reward (and the episodes it was measured on)
/// recorded in the provenance.
fn shipped_policy(a: &DeriveArgs, derived: &Derived, has_env: bool) -> Result<ValidPolicy> {
    level_as_shipped(a, derived, derived.chosen, has_env)
}

/// Level `k`'s policy as `derive` ships it when that level is chosen: the front's policy
/// (refined where kept), its evaluation return and the refinement in the provenance.
fn level_as_shipped(
    a: &DeriveArgs,
    derived: &Derived,
    k: usize,
    has_env: bool,
) -> Result<ValidPolicy> {
    let mut policy = derived.level_policy(k).clone().into_policy();
    let front = derived.front.get(k);
    policy.provenance.reward = match front {
        Some(f) => f.returns().evaluation,
        None => derived.levels[k].reward,
    };
    if let Some(s) = front
        .filter(|f| f.is_restructured())
        .and_then(|f| f.structure.as_ref())
    {
        policy.provenance.refinement = Some(format!(
            "features and heads searched on mean return ({} structures tried, {} accepted, \
             on the first {} refinement episodes from seed {}); check return {:.3} -> {:.3} on \
             fresh episodes",
            s.tried, s.accepted, a.structure_episodes, REFINE_SEED, s.check.0, s.check.1
        ));
    } else if let Some(r) = front
        .filter(|f| f.is_refined())
        .and_then(|f| f.refinement.as_ref())
    {
        policy.provenance.refinement = Some(format!(
            "heads refined on mean return by CMA-ES ({} candidates on {} refinement episodes \
             from seed {}); check return {:.3} -> {:.3} on fresh episodes",
            r.evaluations, a.refine_episodes, REFINE_SEED, r.check.0, r.check.1
        ));
    }
    policy.provenance.episodes = has_env.then_some(a.eval_episodes as u64);
    policy.validate().context("the derived policy")
}

/// What REPORT.md says besides the derivation: the command, protocol, behaviour source,
/// data and evaluation episodes.
fn report_context(
    command_line: &str,
    ev: &Evaluator,
    b: &Behaviour,
    rows: usize,
    teacher_reward: Option<f64>,
) -> ReportContext {
    let protocol = match ev.id() {
        "industrial-benchmark" => {
            "1000 steps at setpoint 50; return = Σ −cost/100 per step".to_owned()
        }
        _ => format!("step limit {}", ev.max_steps()),
    };
    let (data, evaluation) = (ev.seeds().data, ev.seeds().evaluation);
    ReportContext {
        command: command_line.to_owned(),
        env: Some(ev.id().to_owned()),
        protocol,
        source: b.source.clone(),
        data: match b.data_file_episodes {
            Some(n) => format!(
                "{rows} rows from {n} episodes, sha256 `{}`",
                b.dataset_digest
            ),
            None => format!(
                "{rows} rows from {} episodes (seeds {} to {}), sha256 `{}`",
                data.count,
                data.first,
                data.first + data.count as u64 - 1,
                b.dataset_digest
            ),
        },
        teacher_reward,
        evaluation: format!(
            "{} episodes, seeds {} to {}",
            evaluation.count,
            evaluation.first,
            evaluation.first + evaluation.count as u64 - 1
        ),
        front_plot: None,
    }
}

/// The `--json` summary of the run.
fn summary_json(
    a: &DeriveArgs,
    derived: &Derived,
    out: &Path,
    teacher_reward: Option<f64>,
    elapsed: f64,
) -> serde_json::Value {
    let chosen = &derived.levels[derived.chosen];
    let (terms, nodes) = efs_core::efs::front::terms_and_nodes(derived.policy());
    let binary32 = derived.binary32.map(|b| {
        serde_json::json!({
            "reward": b.mean_return,
            "steps_compared": b.steps,
            "differing_steps": b.differing,
            "disagreement": b.disagreement(),
            "min_margin": b.min_margin,
            "max_deviation": b.max_deviation,
        })
    });
    // Along the shipped policy's own trajectories on the held-out episodes: the steps
    // compared, the steps where the other controller takes another action, the fraction
    // that agree, the smallest score margin of the shipped policy over those steps (its best
    // binary64 score minus its second-best; null without one), the target fraction and
    // whether it was met.
    let agreement = |a: &Agreement, target: f64| {
        serde_json::json!({
            "steps_compared": a.steps,
            "differing_steps": a.differing,
            "agreement": a.rate(),
            "min_margin": a.min_margin,
            "max_deviation": a.max_deviation,
            "target": target,
            "met": a.meets(target),
        })
    };
    // The printed formula (`show --digits D`), with its digits and the features whose
    // constants stayed unrounded.
    let printed = derived.printed.as_ref().map(|p| {
        let mut v = agreement(&p.agreement, PRINTED_TARGET);
        v["digits"] = p.digits.get().into();
        v["kept_features"] = p.kept.into();
        v
    });
    let binary32_held_out = derived
        .binary32_held_out
        .as_ref()
        .map(|a| agreement(a, BINARY32_TARGET));
    // Per action, Σ|c|·sd(feature) / sd(score) over the behaviour data the policy was fitted
    // on (null for a score that does not vary).
    let cancellation = derived.cancellation.as_ref().map(|c| {
        serde_json::json!({
            "rows": c.rows,
            "ratios": c.ratios,
        })
    });
    let mut v = serde_json::json!({
        "env": a.env,
        "policy": out.join("policy.json").display().to_string(),
        "report": out.join("REPORT.md").display().to_string(),
        "operators": derived.operators.iter().map(|o| o.name()).collect::<Vec<_>>(),
        "k": chosen.k,
        "total_feature_size": chosen.fitted.total_size,
        "imitation_mse": chosen.fitted.mse,
        "reward": derived.reward(),
        "refined": derived.refinement_time.map(|_| derived.refined()),
        "terms": terms,
        "nodes": nodes,
        "front": (!derived.front.is_empty())
            .then(|| out.join(crate::cli_front::FRONT_FILE).display().to_string()),
        "pick": derived.pick.as_ref().map(|p| serde_json::json!({
            "level": p.picked,
            "best": p.best,
            "runner_up": p.runner_up,
            "tolerance": p.rule.tolerance,
            "alpha": p.rule.alpha,
        })),
        "held_out": derived.held_out.map(|h| serde_json::json!({
            "episodes": h.episodes.count,
            "first_seed": h.episodes.first,
            "policy": h.policy,
            "teacher": h.teacher,
            "decision_tree": h.tree,
        })),
        "teacher_reward": teacher_reward,
        "dagger_rounds": derived.rounds.len().saturating_sub(1),
        "chosen_round": derived.chosen_round,
        "binary32": binary32,
        "printed": printed,
        "binary32_held_out": binary32_held_out,
        "cancellation": cancellation,
        "seconds": elapsed,
    });
    if let Some(allowed) = &derived.allowed_operators {
        v["allowed_operators"] = allowed.iter().map(|o| o.name()).collect();
    }
    // What the exact rewrites did to the shipped level (absent with the pass off).
    if let Some(r) = derived.shipped_rewrites() {
        v["rewrites"] = serde_json::json!({
            "nodes_before": r.nodes_before,
            "nodes_after": r.nodes_after,
            "removed": r.removed(),
            "applied": r
                .applied
                .iter()
                .map(|(rule, n)| serde_json::json!({"rule": rule.to_string(), "nodes": n}))
                .collect::<Vec<_>>(),
            "kept": r.kept,
        });
    }
    v
}

/// The human-readable summary of the run.
fn print_summary(
    a: &DeriveArgs,
    cfg: &DeriveConfig,
    derived: &Derived,
    out: &Path,
    teacher_reward: Option<f64>,
    elapsed: f64,
) -> anyhow::Result<()> {
    let chosen = &derived.levels[derived.chosen];
    outln!("derived a policy for {} in {elapsed:.1} s", a.env);
    outln!(
        "  operators   {}",
        derived
            .operators
            .iter()
            .map(|o| o.name())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let (terms, nodes) = efs_core::efs::front::terms_and_nodes(derived.policy());
    outln!(
        "  features    k = {} per action: {terms} terms, {nodes} DAG nodes, total feature \
         size {}",
        chosen.k,
        chosen.fitted.total_size
    );
    outln!("  imitation   MSE {:.6}", chosen.fitted.mse);
    if let Some(t) = derived.teacher_validation {
        let ran = derived.rounds.len().saturating_sub(1);
        outln!(
            "  dagger      {ran} of {} rounds ran, round {} shipped (teacher {t:.3} on \
             the validation episodes)",
            cfg.dagger_rounds,
            derived.chosen_round
        );
    }
    if let Some(r) = derived.reward() {
        let t = teacher_reward
            .map(|t| format!(" (teacher {t:.3})"))
            .unwrap_or_default();
        outln!("  return      {r:.3} over {} episodes{t}", a.eval_episodes);
    }
    if let (Some(f), Some(t)) = (derived.front.get(derived.chosen), derived.refinement_time) {
        let refined = derived
            .front
            .iter()
            .filter(|f| f.refinement.is_some())
            .count();
        let kept = derived.front.iter().filter(|f| f.is_refined()).count();
        let verdict = match &f.refinement {
            Some(r) if f.is_refined() => format!(
                "shipped: check episodes {:.3} -> {:.3} ({} candidates)",
                r.check.0, r.check.1, r.evaluations
            ),
            Some(r) => format!(
                "not kept: check episodes {:.3} -> {:.3} ({} candidates)",
                r.check.0, r.check.1, r.evaluations
            ),
            None => "the shipped level was not refined".to_owned(),
        };
        outln!(
            "  refinement  {verdict}; {kept} of {refined} levels refined kept their heads \
             ({:.1} s)",
            t.as_secs_f64()
        );
    }
    if let Some(p) = &derived.pick {
        let runner = p
            .runner_up
            .map_or("none".to_owned(), |r| format!("level {r}"));
        outln!(
            "  pick        level {} (the smallest within {} of the best, level {}, and not \
             significantly worse); runner-up {runner}",
            p.picked,
            p.rule.tolerance,
            p.best
        );
    }
    if let Some(h) = &derived.held_out {
        let t = h
            .teacher
            .map(|t| format!(", teacher {t:.3}"))
            .unwrap_or_default();
        let tree = h
            .tree
            .map(|t| format!(", decision tree {t:.3}"))
            .unwrap_or_default();
        outln!(
            "  held-out    {:.3}{t}{tree} over {} fresh episodes ({})",
            h.policy,
            h.episodes.count,
            h.episodes
        );
    }
    // For continuous actions a step differs when a command leaves the tolerance.
    let other = if derived.policy().is_continuous() {
        "a command beyond the tolerance"
    } else {
        "another action"
    };
    if let Some(b) = &derived.binary32 {
        outln!(
            "  binary32    return {:.3}; {other} at {} of {} steps ({:.4} %)",
            b.mean_return,
            b.differing,
            b.steps,
            100.0 * b.disagreement()
        );
    }
    let verdict = |a: &Agreement, target: f64| if a.meets(target) { "met" } else { "MISSED" };
    if let Some(p) = &derived.printed {
        let a = &p.agreement;
        outln!(
            "  printed     {} digits: {other} at {} of {} held-out steps ({:.4} %); \
             target {:.1} % {}",
            p.digits,
            a.differing,
            a.steps,
            100.0 * (1.0 - a.rate()),
            100.0 * PRINTED_TARGET,
            verdict(a, PRINTED_TARGET)
        );
    }
    if let Some(a) = &derived.binary32_held_out {
        outln!(
            "  binary32    {other} at {} of {} held-out steps; target every step {}",
            a.differing,
            a.steps,
            verdict(a, BINARY32_TARGET)
        );
    }
    outln!(
        "  wrote       {} and {}",
        out.join("policy.json").display(),
        out.join("REPORT.md").display()
    );
    Ok(())
}

/// Progress bars for the pipeline's stages.
struct Bars {
    bar: std::sync::Mutex<Option<indicatif::ProgressBar>>,
}

impl Bars {
    fn new() -> Bars {
        Bars {
            bar: std::sync::Mutex::new(None),
        }
    }

    fn event(&self, e: Event) {
        let mut guard = self.bar.lock().unwrap_or_else(|p| p.into_inner());
        match e {
            Event::Start(name, total) => {
                let bar = indicatif::ProgressBar::new(total);
                bar.set_style(
                    indicatif::ProgressStyle::with_template(
                        "{msg:>16} [{bar:40}] {pos}/{len} ({elapsed})",
                    )
                    .expect("valid template")
                    .progress_chars("=> "),
                );
                bar.set_message(name);
                *guard = Some(bar);
            }
            Event::Tick => {
                if let Some(b) = guard.as_ref() {
                    b.inc(1);
                }
            }
            Event::Finish => {
                if let Some(b) = guard.take() {
                    b.finish_and_clear();
                }
            }
        }
    }

    fn finish(&self) {
        self.event(Event::Finish);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Wrap {
        #[command(flatten)]
        a: DeriveArgs,
    }

    fn parse(args: &[&str]) -> DeriveArgs {
        let mut a = Wrap::parse_from(std::iter::once("derive").chain(args.iter().copied())).a;
        // As main does: the flags given.
        a.given = args
            .iter()
            .filter_map(|s| s.strip_prefix("--"))
            .map(|s| s.replace('-', "_"))
            .collect();
        a
    }

    #[test]
    fn bridged_defaults_apply_to_every_listed_flag_unless_it_is_given() {
        let mut native = parse(&["--env", "gym:CartPole-v1"]);
        let mut b = with_bridged_defaults(&native);
        for &(id, v, field) in BRIDGED_DEFAULTS {
            assert_eq!(*field(&mut b), v, "{id}");
            assert_ne!(
                *field(&mut native),
                v,
                "{id}: the same as the native default"
            );
            // The id is the flag's: giving the flag keeps its value.
            let flag = format!("--{}", id.replace('_', "-"));
            let mut given = with_bridged_defaults(&parse(&["--env", "gym:X-v0", &flag, "7"]));
            assert_eq!(*field(&mut given), 7, "{id}");
        }
        let given = parse(&["--env", "gym:CartPole-v1", "--refine-episodes", "7"]);
        let b = with_bridged_defaults(&given);
        assert_eq!(b.refine_episodes, 7);
        assert_eq!(b.pick_episodes, 300);
    }
}
