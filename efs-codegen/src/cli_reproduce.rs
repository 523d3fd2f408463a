//! `efs-codegen reproduce`: the paper's comparison end to end. For every environment,
//! independent runs of EFS (with and without the operator search), tree GP, linear
//! regression, a decision tree, KNN and the teacher network itself, each final model
//! evaluated in the environment; then REPORT.md with the paper's tables beside ours, and the
//! figures.
//!
//! EFS runs three times: with the paper's protocol (one final evolution), with `derive`'s
//! restarts alone (`efs_restarts`: the same operator set, [`RESTARTS`] final evolutions
//! chosen on validation episodes) and as `derive` ships it by default (`efs_dagger`: the
//! same, then up to [`DAGGER`] DAgger rounds labelled by the run's teacher). A saved run
//! without `efs_restarts` or `efs_dagger` is topped up with the missing ones.
//!
//! Run `r` of an environment records the teacher on its own episodes (seeds 10 000 +
//! r·data_episodes onwards), derives with seed `seed + r`, and evaluates every method on the
//! same episodes (seeds r·episodes onwards): run 0's EFS is exactly
//! `efs-codegen derive --env E --restarts 1 --dagger 0`.
//! Every random choice flows from those seeds, so the results (not the timings) do not
//! depend on the thread count. Each finished run is saved under `runs/<env>/run-<r>.json`
//! and reused by a later invocation with the same settings, so a long run can be resumed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use clap::Args;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use efs_core::baselines::{self, Imitator, Method};
use efs_core::efs::derive::{self, DeriveConfig, protocol_env_options};
use efs_core::efs::opsearch::{self, GaParams};
use efs_core::efs::{PolicyMeta, Recording, Samples};
use efs_core::env::{self, EnvOptions};
use efs_core::gp::{self, GpParams};
use efs_core::ops::Op;
use efs_core::policy::{Provenance, ValidPolicy};
use efs_teacher::Teacher;

use crate::cli_derive::{DATA_SEED, DEFAULT_DAGGER, DEFAULT_RESTARTS};

/// Final evolutions of the `efs_restarts` and `efs_dagger` methods: `derive`'s default.
pub const RESTARTS: usize = DEFAULT_RESTARTS;

/// DAgger rounds of the `efs_dagger` method: `derive`'s default.
pub const DAGGER: usize = DEFAULT_DAGGER;

// The labels in [`METHODS`] spell the number of restarts out.
const _: () = assert!(
    RESTARTS == 10,
    "update the labels of efs_restarts and efs_dagger in METHODS"
);

/// EFS as `derive` ships it, with its restarts: (method key, DAgger rounds). `efs_restarts`
/// isolates the restarts; `efs_dagger` is `derive`'s default.
pub const RESTARTED_EFS: [(&str, usize); 2] = [("efs_restarts", 0), ("efs_dagger", DAGGER)];

/// Options of `reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Environments, comma-separated (default: cartpole,acrobot,mountaincar,industrial-benchmark).
    #[arg(long, value_delimiter = ',')]
    pub envs: Option<Vec<String>>,
    /// Independent runs per environment (default 30; 3 with --quick).
    #[arg(long)]
    pub runs: Option<usize>,
    /// Evaluation episodes per final model (default 100; 10 with --quick).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Episodes of teacher behaviour recorded per run (default 100; 10 with --quick).
    #[arg(long)]
    pub data_episodes: Option<usize>,
    /// A small configuration that finishes in minutes (3 runs, 10 episodes, 10 generations of
    /// EFS and GP, a tiny operator search): it checks the machinery, not the paper's numbers.
    #[arg(long)]
    pub quick: bool,
    /// Base seed: run r derives with seed + r.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory (REPORT.md, results.json, figures/, runs/).
    #[arg(long, default_value = "generated/report")]
    pub out: PathBuf,
    /// Give GP its own operator search (GA with GP fitness) instead of the operator set EFS's
    /// search chose. Costs dozens of GP runs per run (hours on the Industrial Benchmark).
    #[arg(long)]
    pub gp_opsearch: bool,
    /// Where the teachers are: `<dir>/<env>/teacher.json`.
    #[arg(long, default_value = "generated/teachers")]
    pub teachers: PathBuf,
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
    fn from_args(a: &ReproduceArgs) -> Settings {
        let q = a.quick;
        Settings {
            runs: a.runs.unwrap_or(if q { 3 } else { 30 }),
            episodes: a.episodes.unwrap_or(if q { 10 } else { 100 }),
            data_episodes: a.data_episodes.unwrap_or(if q { 10 } else { 100 }),
            seed: a.seed,
            efs_generations: if q { 10 } else { 50 },
            ga_population: if q { 4 } else { GaParams::default().population },
            ga_generations: if q {
                1
            } else {
                GaParams::default().generations
            },
            gp_generations: if q {
                10
            } else {
                GpParams::default().generations
            },
            gp_population: if q {
                60
            } else {
                GpParams::default().population
            },
            gp_opsearch: a.gp_opsearch,
            quick: q,
        }
    }

    fn check(&self) -> Result<()> {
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
    /// Per method key (see [`METHODS`] and `efs_all_ops`).
    pub methods: BTreeMap<String, MethodRun>,
    /// EFS's simplification series.
    pub levels: Vec<LevelRun>,
    /// EFS: (training, held-out) imitation MSE per generation, averaged over the actions.
    pub efs_curve: Vec<(f64, f64)>,
    /// GP: (training, held-out) MSE of the best-of-generation trees, averaged over actions.
    pub gp_curve: Vec<(f64, f64)>,
}

/// Method keys in table order, with the paper's names (`efs_restarts` and `efs_dagger` are
/// ours: EFS with `derive`'s restarts alone, and as `derive` ships it by default).
pub const METHODS: [(&str, &str); 8] = [
    ("efs", "EFS"),
    ("efs_restarts", "EFS with 10 restarts"),
    ("efs_dagger", "EFS with 10 restarts and DAgger"),
    ("gp", "GP"),
    ("linear", "Linear regression"),
    ("tree", "Decision tree"),
    ("knn", "KNN"),
    ("network", "Neural network"),
];

/// The name of method `key` in the tables (the key itself if it is not in [`METHODS`]).
pub fn method_name(key: &str) -> &str {
    METHODS
        .iter()
        .find(|(k, _)| *k == key)
        .map_or(key, |(_, name)| name)
}

/// The environments, in the paper's column order.
pub const ENVS: [&str; 4] = ["cartpole", "acrobot", "mountaincar", "industrial-benchmark"];

struct EnvJob {
    id: String,
    opts: EnvOptions,
    teacher: Arc<Teacher>,
    meta: PolicyMeta,
}

/// Runs `reproduce`.
pub fn run(a: &ReproduceArgs, command_line: &str) -> Result<()> {
    let started = Instant::now();
    let settings = Settings::from_args(a);
    settings.check()?;
    let envs: Vec<String> = a
        .envs
        .clone()
        .unwrap_or_else(|| ENVS.iter().map(|s| s.to_string()).collect());
    let mut jobs = Vec::new();
    for id in &envs {
        if !ENVS.contains(&id.as_str()) {
            bail!(
                "unknown environment `{id}` in --envs (expected some of {})",
                ENVS.join(", ")
            );
        }
        let opts = protocol_env_options(id);
        let probe = env::make(id, &opts)?;
        let dir = a.teachers.join(id);
        if !dir.join("teacher.json").exists() {
            bail!(
                "no teacher for {id}: {} is missing (train one with `efs-codegen teach --env {id} -o {}`)",
                dir.join("teacher.json").display(),
                dir.display()
            );
        }
        let teacher = Arc::new(crate::cli_teach::load_teacher(&dir, probe.as_ref())?);
        let meta = PolicyMeta {
            env: id.clone(),
            observations: probe.obs_names().iter().map(|s| s.to_string()).collect(),
            actions: probe.action_names().iter().map(|s| s.to_string()).collect(),
            operators: vec![],
            provenance: Provenance {
                teacher: Some(teacher.label().to_owned()),
                tool_version: env!("CARGO_PKG_VERSION").to_owned(),
                ..Provenance::default()
            },
        };
        jobs.push(EnvJob {
            id: id.clone(),
            opts,
            teacher,
            meta,
        });
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let multi = indicatif::MultiProgress::new();
    let bars: Vec<indicatif::ProgressBar> = jobs
        .iter()
        .map(|j| {
            let b = multi.add(crate::cli_teach::bar(settings.runs as u64, "runs"));
            b.set_message(j.id.clone());
            b
        })
        .collect();
    let tasks: Vec<(usize, usize)> = (0..jobs.len())
        .flat_map(|j| (0..settings.runs).map(move |r| (j, r)))
        .collect();
    let results: Vec<Result<RunResult>> = tasks
        .par_iter()
        .map(|&(j, r)| {
            let job = &jobs[j];
            let path = a
                .out
                .join("runs")
                .join(&job.id)
                .join(format!("run-{r}.json"));
            if let Some(mut saved) = load_saved(&path, &settings, job.teacher.label()) {
                let missing: Vec<(&str, usize)> = RESTARTED_EFS
                    .into_iter()
                    .filter(|(key, _)| !saved.methods.contains_key(*key))
                    .collect();
                if !missing.is_empty() {
                    top_up(job, &mut saved, &missing).with_context(|| {
                        let keys: Vec<&str> = missing.iter().map(|(k, _)| *k).collect();
                        format!("{} run {r}: adding {}", job.id, keys.join(" and "))
                    })?;
                    save_run(&path, &saved)?;
                }
                bars[j].inc(1);
                return Ok(saved);
            }
            let res = one_run(job, r, &settings).with_context(|| format!("{} run {r}", job.id))?;
            save_run(&path, &res)?;
            bars[j].inc(1);
            Ok(res)
        })
        .collect();
    for b in &bars {
        b.finish_and_clear();
    }
    let mut by_env: BTreeMap<String, Vec<RunResult>> = BTreeMap::new();
    for r in results {
        let r = r?;
        by_env.entry(r.env.clone()).or_default().push(r);
    }
    for runs in by_env.values_mut() {
        runs.sort_by_key(|r| r.run);
    }
    let elapsed = started.elapsed().as_secs_f64();
    let ctx = crate::reproduce_report::Context {
        command: command_line.to_owned(),
        settings: settings.clone(),
        seconds: elapsed,
    };
    let figures = crate::reproduce_report::figures(&a.out, &by_env)?;
    let report = crate::reproduce_report::render(&ctx, &by_env, &figures)?;
    efs_core::json::write_atomic(&a.out.join("REPORT.md"), report.as_bytes())
        .with_context(|| format!("writing {}", a.out.join("REPORT.md").display()))?;
    let all: Vec<&RunResult> = by_env.values().flatten().collect();
    let json = serde_json::to_string_pretty(&all).context("serialising the results")?;
    efs_core::json::write_atomic(&a.out.join("results.json"), json.as_bytes())
        .with_context(|| format!("writing {}", a.out.join("results.json").display()))?;
    println!(
        "reproduced {} environment(s) × {} runs in {elapsed:.1} s",
        by_env.len(),
        settings.runs
    );
    for (env, runs) in &by_env {
        let mean = |key: &str| {
            runs.iter()
                .filter_map(|r| r.methods.get(key).map(|m| m.reward))
                .sum::<f64>()
                / runs.len() as f64
        };
        println!(
            "  {env:<21} EFS {:>10.3}  GP {:>10.3}  network {:>10.3}",
            mean("efs"),
            mean("gp"),
            mean("network")
        );
    }
    println!("  wrote {}", a.out.join("REPORT.md").display());
    Ok(())
}

/// A saved run, if it was made with these settings and teacher. The number of runs does
/// not matter (run r's seeds depend on r alone), so `--runs 10` reuses the first ten runs
/// of a 30-run set and `--runs 30` extends a 10-run one.
fn load_saved(path: &Path, settings: &Settings, teacher: &str) -> Option<RunResult> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut r: RunResult = serde_json::from_str(&text).ok()?;
    let same = Settings {
        runs: r.settings.runs,
        ..settings.clone()
    };
    if r.settings != same || r.teacher != teacher {
        return None;
    }
    r.settings.runs = settings.runs;
    Some(r)
}

fn save_run(path: &Path, r: &RunResult) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let json = serde_json::to_string_pretty(r).context("serialising a run")?;
    efs_core::json::write_atomic(path, json.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

fn mean_returns(
    id: &str,
    opts: &EnvOptions,
    act: &(dyn Fn(&[f64]) -> usize + Sync),
    episodes: usize,
    seed: u64,
) -> Result<f64> {
    let make = || env::make(id, opts).expect("options were checked");
    Ok(env::rollout::rollout(&make, act, episodes, seed)?.mean_return())
}

fn shape_of(p: &ValidPolicy) -> (Option<u32>, Option<u64>) {
    let s = gp::policy_totals(p);
    (Some(s.depth), Some(s.weighted_leaves))
}

fn op_names(ops: &[Op]) -> Option<Vec<String>> {
    Some(ops.iter().map(|o| o.name().to_owned()).collect())
}

fn curve(train: &[Vec<f64>], hold: &[Vec<f64>]) -> Vec<(f64, f64)> {
    let g = train.iter().map(Vec::len).min().unwrap_or(0);
    let n = train.len().max(1) as f64;
    (0..g)
        .map(|i| {
            (
                train.iter().map(|t| t[i]).sum::<f64>() / n,
                hold.iter().map(|h| h[i]).sum::<f64>() / n,
            )
        })
        .collect()
}

/// Run `r`'s behaviour data (recorded from the teacher) and the metadata of its policies.
fn run_data(job: &EnvJob, r: usize, s: &Settings) -> Result<(Recording, PolicyMeta, String)> {
    let data_seed = DATA_SEED + (r * s.data_episodes) as u64;
    let hidden = indicatif::ProgressBar::hidden();
    let ds = crate::cli_teach::collect(
        &job.teacher,
        &job.id,
        &job.opts,
        s.data_episodes,
        data_seed,
        &hidden,
    )?;
    let rec = Recording {
        columns: ds.columns(),
        actions: ds.actions.clone(),
        episodes: ds.episodes.clone(),
        n_actions: ds.n_actions(),
    };
    let mut meta = job.meta.clone();
    meta.provenance.seed = Some(s.seed + r as u64);
    meta.provenance.dataset_digest = Some(ds.digest());
    Ok((rec, meta, ds.digest()))
}

/// Run `r`'s EFS configuration: the paper's protocol with the run's seeds.
fn efs_config(job: &EnvJob, r: usize, s: &Settings) -> DeriveConfig {
    let mut cfg = DeriveConfig::paper(Some(&job.id), s.seed + r as u64);
    cfg.episodes = s.episodes;
    cfg.eval_seed = (r * s.episodes) as u64;
    cfg.efs.generations = s.efs_generations;
    if let Some(ga) = &mut cfg.opsearch {
        ga.population = s.ga_population;
        ga.generations = s.ga_generations;
        ga.tournament = ga.tournament.min(s.ga_population);
    }
    cfg
}

/// EFS with `derive`'s restarts, from the run's plain EFS result `efs`: the operator set
/// its search chose, then [`RESTARTS`] final evolutions, the restart chosen on validation
/// episodes, and with `dagger_rounds` > 0 up to that many DAgger rounds labelled by the
/// run's teacher (the round and restart best on the validation episodes ship). Restart 0 of
/// round 0 is the plain EFS run's final evolution, and round 0 is the run without DAgger.
/// EFS's time outside its final evolution (the operator search and the plain run's
/// simplification) is charged to this method too.
fn efs_restarted(
    job: &EnvJob,
    r: usize,
    s: &Settings,
    data: &Samples<'_>,
    meta: &PolicyMeta,
    efs: &MethodRun,
    dagger_rounds: usize,
) -> Result<MethodRun> {
    let mut cfg = efs_config(job, r, s);
    cfg.opsearch = None;
    cfg.efs.operators = efs
        .operators
        .iter()
        .flatten()
        .map(|n| Op::from_name(n).with_context(|| format!("unknown operator `{n}`")))
        .collect::<Result<Vec<_>>>()?;
    cfg.restarts = RESTARTS;
    cfg.dagger_rounds = dagger_rounds;
    // Asked only with DAgger rounds.
    let label = |o: &[f64]| job.teacher.act(o).unwrap_or(0);
    let t = Instant::now();
    let d = derive::derive_with_teacher(&cfg, data, Some(&label), meta, &|_| {})?;
    let chosen = &d.levels[d.chosen];
    let (depth, weighted_leaves) = shape_of(&chosen.fitted.policy);
    // After a DAgger round the policy was fitted on the aggregated data: its imitation
    // error is measured on the run's behaviour data, like every other method's.
    let imitation_mse = if d.chosen_round == 0 {
        chosen.fitted.mse
    } else {
        baselines::imitation_mse(&chosen.fitted.policy, data)?
    };
    Ok(MethodRun {
        reward: chosen.reward.unwrap_or(f64::NAN),
        imitation_mse: Some(imitation_mse),
        seconds: search_seconds(efs) + t.elapsed().as_secs_f64(),
        evolution_seconds: stage_seconds(&d, "evolution"),
        depth,
        weighted_leaves,
        operators: op_names(&d.operators),
    })
}

fn stage_seconds(d: &derive::Derived, stage: &str) -> Option<f64> {
    d.timings
        .iter()
        .find(|(n, _)| *n == stage)
        .map(|(_, t)| t.as_secs_f64())
}

/// EFS's time outside its final evolution.
pub(crate) fn search_seconds(efs: &MethodRun) -> f64 {
    efs.seconds - efs.evolution_seconds.unwrap_or(0.0)
}

/// Adds the `missing` methods of [`RESTARTED_EFS`] to a run saved before they existed (its
/// data is recorded again, which the saved data digest checks).
fn top_up(job: &EnvJob, saved: &mut RunResult, missing: &[(&str, usize)]) -> Result<()> {
    let s = saved.settings.clone();
    let (rec, meta, digest) = run_data(job, saved.run, &s)?;
    if digest != saved.data_digest {
        bail!("the behaviour data no longer matches the saved run's digest");
    }
    let efs = saved
        .methods
        .get("efs")
        .context("the saved run has no EFS result")?
        .clone();
    for &(key, dagger_rounds) in missing {
        let m = efs_restarted(
            job,
            saved.run,
            &s,
            &rec.samples(),
            &meta,
            &efs,
            dagger_rounds,
        )?;
        saved.methods.insert(key.to_owned(), m);
    }
    Ok(())
}

fn one_run(job: &EnvJob, r: usize, s: &Settings) -> Result<RunResult> {
    let id = job.id.as_str();
    let eval_seed = (r * s.episodes) as u64;
    let seed = s.seed + r as u64;
    let (rec, meta, data_digest) = run_data(job, r, s)?;
    let data: Samples<'_> = rec.samples();
    let mut methods = BTreeMap::new();

    // EFS with the operator search: exactly `derive --restarts 1 --dagger 0`.
    let cfg = efs_config(job, r, s);
    let t = Instant::now();
    let d = derive::derive(&cfg, &data, &meta, &|_| {})?;
    let efs_secs = t.elapsed().as_secs_f64();
    let chosen = &d.levels[d.chosen];
    let evolution_secs = stage_seconds(&d, "evolution");
    let (depth, wl) = shape_of(&chosen.fitted.policy);
    methods.insert(
        "efs".to_owned(),
        MethodRun {
            reward: chosen.reward.unwrap_or(f64::NAN),
            imitation_mse: Some(chosen.fitted.mse),
            seconds: efs_secs,
            evolution_seconds: evolution_secs,
            depth,
            weighted_leaves: wl,
            operators: op_names(&d.operators),
        },
    );
    for (key, dagger_rounds) in RESTARTED_EFS {
        let m = efs_restarted(job, r, s, &data, &meta, &methods["efs"], dagger_rounds)?;
        methods.insert(key.to_owned(), m);
    }
    let levels = d
        .levels
        .iter()
        .map(|l| LevelRun {
            k: l.k,
            total_size: l.fitted.total_size,
            mse: l.fitted.mse,
            reward: l.reward.unwrap_or(f64::NAN),
        })
        .collect();
    let efs_curve = curve(
        &d.evolution
            .regressors
            .iter()
            .map(|x| x.train_mse.clone())
            .collect::<Vec<_>>(),
        &d.evolution
            .regressors
            .iter()
            .map(|x| x.holdout_mse.clone())
            .collect::<Vec<_>>(),
    );

    // EFS with all 19 operators (Table 4).
    let mut all_ops = cfg.clone();
    all_ops.opsearch = None;
    let t = Instant::now();
    let d0 = derive::derive(&all_ops, &data, &meta, &|_| {})?;
    let c0 = &d0.levels[d0.chosen];
    methods.insert(
        "efs_all_ops".to_owned(),
        MethodRun {
            reward: c0.reward.unwrap_or(f64::NAN),
            imitation_mse: Some(c0.fitted.mse),
            seconds: t.elapsed().as_secs_f64(),
            evolution_seconds: None,
            depth: None,
            weighted_leaves: None,
            operators: op_names(&d0.operators),
        },
    );

    // GP: with the operator set EFS's search chose (the same operator set as EFS), or with
    // its own search (same GA, GP fitness).
    let t = Instant::now();
    let gp_base = GpParams {
        generations: s.gp_generations,
        population: s.gp_population,
        ..GpParams::default()
    };
    let ga = cfg.opsearch.clone().unwrap_or_default();
    let search_episodes = s.episodes.div_ceil(5);
    let short = GpParams {
        generations: (s.gp_generations * 2).div_ceil(5),
        ..gp_base.clone()
    };
    let fitness = |ops: &[Op], fseed: u64| -> f64 {
        (|| -> Result<f64> {
            let p = GpParams {
                operators: ops.to_vec(),
                ..short.clone()
            }
            .check()?;
            let evo = gp::evolve_all(&data, &p, fseed)?;
            let fitted = gp::fit_policy(&evo, &data, &meta)?;
            mean_returns(
                id,
                &job.opts,
                &|o: &[f64]| fitted.policy.act(o),
                search_episodes,
                cfg.search_seed,
            )
        })()
        .unwrap_or(f64::NEG_INFINITY)
    };
    let gp_ops = if s.gp_opsearch {
        opsearch::search(&ga, seed, &fitness, &mut |_, _| {})?
            .best
            .chromosome
            .ops()
    } else {
        d.operators.clone()
    };
    let t_evo = Instant::now();
    let params = GpParams {
        operators: gp_ops.clone(),
        ..gp_base
    }
    .check()?;
    let evo = gp::evolve_all(&data, &params, seed)?;
    let gp_meta = PolicyMeta {
        operators: gp_ops.clone(),
        ..meta.clone()
    };
    let fitted = gp::fit_policy(&evo, &data, &gp_meta)?;
    let gp_evo_secs = t_evo.elapsed().as_secs_f64();
    let gp_secs = t.elapsed().as_secs_f64();
    let (depth, wl) = shape_of(&fitted.policy);
    methods.insert(
        "gp".to_owned(),
        MethodRun {
            reward: mean_returns(
                id,
                &job.opts,
                &|o: &[f64]| fitted.policy.act(o),
                s.episodes,
                eval_seed,
            )?,
            imitation_mse: Some(fitted.mse),
            seconds: gp_secs,
            evolution_seconds: Some(gp_evo_secs),
            depth,
            weighted_leaves: wl,
            operators: op_names(&gp_ops),
        },
    );
    let gp_curve = curve(
        &evo.runs
            .iter()
            .map(|x| x.train_mse.clone())
            .collect::<Vec<_>>(),
        &evo.runs
            .iter()
            .map(|x| x.holdout_mse.clone())
            .collect::<Vec<_>>(),
    );

    // The interpretable baselines.
    for (key, method) in [
        ("linear", Method::Linear),
        ("tree", Method::Tree),
        ("knn", Method::Knn),
    ] {
        let t = Instant::now();
        let model: Box<dyn Imitator> = baselines::fit(method, &data, &meta)?;
        let secs = t.elapsed().as_secs_f64();
        let reward = mean_returns(
            id,
            &job.opts,
            &|o: &[f64]| model.act(o),
            s.episodes,
            eval_seed,
        )?;
        methods.insert(
            key.to_owned(),
            MethodRun {
                reward,
                imitation_mse: Some(baselines::imitation_mse(model.as_ref(), &data)?),
                seconds: secs,
                evolution_seconds: None,
                depth: None,
                weighted_leaves: None,
                operators: None,
            },
        );
    }

    // The teacher network; its training time comes from its card.
    let teacher = Arc::clone(&job.teacher);
    let reward = mean_returns(
        id,
        &job.opts,
        &move |o: &[f64]| teacher.act(o).unwrap_or(0),
        s.episodes,
        eval_seed,
    )?;
    let train_secs = job
        .teacher
        .card()
        .and_then(|c| c.training.as_ref())
        .map(|t| t.wall_time_s)
        .unwrap_or(f64::NAN);
    methods.insert(
        "network".to_owned(),
        MethodRun {
            reward,
            imitation_mse: None,
            seconds: train_secs,
            evolution_seconds: None,
            depth: None,
            weighted_leaves: None,
            operators: None,
        },
    );
    Ok(RunResult {
        env: id.to_owned(),
        run: r,
        settings: s.clone(),
        teacher: job.teacher.label().to_owned(),
        data_digest,
        rows: data.n_rows(),
        methods,
        levels,
        efs_curve,
        gp_curve,
    })
}
