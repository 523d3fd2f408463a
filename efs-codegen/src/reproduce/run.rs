//! Running `reproduce`: the arguments, the runs (each saved and resumed), and the hand-over
//! to [`super::report`].

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use clap::Args;
use rayon::prelude::*;

use efs_core::baselines::{self, Imitator};
use efs_core::efs::derive::{self, DeriveConfig, protocol_env_options};
use efs_core::efs::evaluator::Evaluator;
use efs_core::efs::opsearch::{self, GaParams};
use efs_core::efs::{PolicyMeta, Recording, Samples};
use efs_core::env::{self, EnvOptions};
use efs_core::gp::{self, GpParams};
use efs_core::ops::Op;
use efs_core::policy::{Provenance, ValidPolicy};
use efs_teacher::Teacher;

use super::model::{
    ENVS, LevelRun, Method, MethodRun, RESTARTED_EFS, RESTARTS, RunResult, Settings, Stage,
};
use super::report;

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

/// The settings `a` asks for, `--quick`'s or the paper's where it leaves them open.
fn settings(a: &ReproduceArgs) -> Settings {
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

/// The interpretable baselines: the method and efs-core's fitter for it.
const BASELINES: [(Method, baselines::Method); 3] = [
    (Method::Linear, baselines::Method::Linear),
    (Method::Tree, baselines::Method::Tree),
    (Method::Knn, baselines::Method::Knn),
];

struct EnvJob {
    id: String,
    opts: EnvOptions,
    teacher: Arc<Teacher>,
    meta: PolicyMeta,
}

/// Runs `reproduce`.
pub fn run(a: &ReproduceArgs, command_line: &str) -> Result<()> {
    let started = Instant::now();
    let settings = settings(a);
    settings.check()?;
    let jobs = env_jobs(a)?;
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
            let res = resume_or_run(&a.out, &jobs[j], r, &settings)?;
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
    let ctx = report::Context {
        command: command_line.to_owned(),
        settings: settings.clone(),
        seconds: elapsed,
    };
    write_outputs(&a.out, &ctx, &by_env)?;
    println!(
        "reproduced {} environment(s) × {} runs in {elapsed:.1} s",
        by_env.len(),
        settings.runs
    );
    for (env, runs) in &by_env {
        let mean = |m: Method| {
            runs.iter()
                .filter_map(|r| r.method(m).map(|m| m.reward))
                .sum::<f64>()
                / runs.len() as f64
        };
        println!(
            "  {env:<21} EFS {:>10.3}  GP {:>10.3}  network {:>10.3}",
            mean(Method::Efs),
            mean(Method::Gp),
            mean(Method::Network)
        );
    }
    println!("  wrote {}", a.out.join("REPORT.md").display());
    Ok(())
}

/// The environments `--envs` asks for, each with its teacher and its policies' metadata.
fn env_jobs(a: &ReproduceArgs) -> Result<Vec<EnvJob>> {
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
    Ok(jobs)
}

/// Run `r` of `job`: the saved one under `out` if it matches (topped up with the restarted
/// EFS methods it lacks), else a fresh one, saved.
fn resume_or_run(out: &Path, job: &EnvJob, r: usize, settings: &Settings) -> Result<RunResult> {
    let path = out.join("runs").join(&job.id).join(format!("run-{r}.json"));
    if let Some(mut saved) = load_saved(&path, settings, job.teacher.label()) {
        let missing: Vec<(Method, usize)> = RESTARTED_EFS
            .into_iter()
            .filter(|(m, _)| saved.method(*m).is_none())
            .collect();
        if !missing.is_empty() {
            top_up(job, &mut saved, &missing).with_context(|| {
                let keys: Vec<&str> = missing.iter().map(|(m, _)| m.key()).collect();
                format!("{} run {r}: adding {}", job.id, keys.join(" and "))
            })?;
            save_run(&path, &saved)?;
        }
        return Ok(saved);
    }
    let res = one_run(job, r, settings).with_context(|| format!("{} run {r}", job.id))?;
    save_run(&path, &res)?;
    Ok(res)
}

/// REPORT.md, the figures and results.json (every run, by environment then run).
fn write_outputs(
    out: &Path,
    ctx: &report::Context,
    by_env: &BTreeMap<String, Vec<RunResult>>,
) -> Result<()> {
    let figures = report::figures(out, by_env)?;
    let text = report::render(ctx, by_env, &figures)?;
    efs_core::json::write_atomic(&out.join("REPORT.md"), text.as_bytes())
        .with_context(|| format!("writing {}", out.join("REPORT.md").display()))?;
    let all: Vec<&RunResult> = by_env.values().flatten().collect();
    let json = serde_json::to_string_pretty(&all).context("serialising the results")?;
    efs_core::json::write_atomic(&out.join("results.json"), json.as_bytes())
        .with_context(|| format!("writing {}", out.join("results.json").display()))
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
    let data = s.seeds(r).data;
    let hidden = indicatif::ProgressBar::hidden();
    let ds = crate::cli_teach::collect(
        &job.teacher,
        &job.id,
        &job.opts,
        data.count,
        data.first,
        &hidden,
    )?;
    let rec = Recording {
        columns: ds.columns(),
        actions: ds.actions.clone(),
        episodes: ds.episodes.clone(),
        n_actions: ds.n_actions(),
    };
    let mut meta = job.meta.clone();
    meta.provenance.seed = Some(s.run_seed(r));
    meta.provenance.dataset_digest = Some(ds.digest());
    Ok((rec, meta, ds.digest()))
}

/// What every method of run `r` works from: the environment, the settings and the run's
/// behaviour data.
struct RunCtx<'a> {
    job: &'a EnvJob,
    /// The run's environment and seed ranges ([`Settings::seeds`]).
    ev: Evaluator,
    r: usize,
    s: &'a Settings,
    data: Samples<'a>,
    meta: &'a PolicyMeta,
}

impl RunCtx<'_> {
    /// The run's derive seed.
    fn seed(&self) -> u64 {
        self.s.run_seed(self.r)
    }

    /// Mean return of `act` on the run's evaluation episodes, the same for every method.
    fn evaluate(&self, act: &(dyn Fn(&[f64]) -> usize + Sync)) -> Result<f64> {
        Ok(self
            .ev
            .rollout(act, self.ev.seeds().evaluation)?
            .mean_return())
    }
}

/// Run `r`'s EFS configuration: the paper's protocol with the run's seeds.
fn efs_config(job: &EnvJob, r: usize, s: &Settings) -> DeriveConfig {
    let mut cfg = DeriveConfig::paper(Some(&job.id), s.run_seed(r));
    cfg.seeds = s.seeds(r);
    cfg.efs.generations = s.efs_generations;
    if let Some(ga) = &mut cfg.opsearch {
        ga.population = s.ga_population;
        ga.generations = s.ga_generations;
        ga.tournament = ga.tournament.min(s.ga_population);
    }
    cfg
}

/// EFS with the operator search: exactly `derive --restarts 1 --dagger 0`. The derivation
/// comes back too: its levels, curves and operator set feed the other methods.
fn efs(cx: &RunCtx<'_>, cfg: &DeriveConfig) -> Result<(derive::Derived, MethodRun)> {
    let t = Instant::now();
    let d = derive::derive(cfg, &cx.data, cx.meta, &|_| {})?;
    let seconds = t.elapsed().as_secs_f64();
    let chosen = &d.levels[d.chosen];
    let (depth, weighted_leaves) = shape_of(&chosen.fitted.policy);
    let m = MethodRun {
        reward: chosen.reward.unwrap_or(f64::NAN),
        imitation_mse: Some(chosen.fitted.mse),
        seconds,
        evolution_seconds: Stage::Evolution.seconds(&d),
        depth,
        weighted_leaves,
        operators: op_names(&d.operators),
    };
    Ok((d, m))
}

/// EFS's simplification series.
fn levels(d: &derive::Derived) -> Vec<LevelRun> {
    d.levels
        .iter()
        .map(|l| LevelRun {
            k: l.k,
            total_size: l.fitted.total_size,
            mse: l.fitted.mse,
            reward: l.reward.unwrap_or(f64::NAN),
        })
        .collect()
}

/// EFS's imitation error per generation (Fig. 6).
fn efs_curve(d: &derive::Derived) -> Vec<(f64, f64)> {
    let regressors = &d.evolution.regressors;
    curve(
        &regressors
            .iter()
            .map(|x| x.train_mse.clone())
            .collect::<Vec<_>>(),
        &regressors
            .iter()
            .map(|x| x.holdout_mse.clone())
            .collect::<Vec<_>>(),
    )
}

/// EFS with `derive`'s restarts, from the run's plain EFS result `efs`: the operator set
/// its search chose, then [`RESTARTS`] final evolutions, the restart chosen on validation
/// episodes, and with `dagger_rounds` > 0 up to that many DAgger rounds labelled by the
/// run's teacher (the round and restart best on the validation episodes ship). Restart 0 of
/// round 0 is the plain EFS run's final evolution, and round 0 is the run without DAgger.
/// EFS's time outside its final evolution (the operator search and the plain run's
/// simplification) is charged to this method too.
fn efs_restarted(cx: &RunCtx<'_>, efs: &MethodRun, dagger_rounds: usize) -> Result<MethodRun> {
    let mut cfg = efs_config(cx.job, cx.r, cx.s);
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
    let label = |o: &[f64]| cx.job.teacher.act(o).unwrap_or(0);
    let t = Instant::now();
    let d = derive::derive_with_teacher(&cfg, &cx.data, Some(&label), cx.meta, &|_| {})?;
    let chosen = &d.levels[d.chosen];
    let (depth, weighted_leaves) = shape_of(&chosen.fitted.policy);
    // After a DAgger round the policy was fitted on the aggregated data: its imitation
    // error is measured on the run's behaviour data, like every other method's.
    let imitation_mse = if d.chosen_round == 0 {
        chosen.fitted.mse
    } else {
        baselines::imitation_mse(&chosen.fitted.policy, &cx.data)?
    };
    Ok(MethodRun {
        reward: chosen.reward.unwrap_or(f64::NAN),
        imitation_mse: Some(imitation_mse),
        seconds: efs.search_seconds() + t.elapsed().as_secs_f64(),
        evolution_seconds: Stage::Evolution.seconds(&d),
        depth,
        weighted_leaves,
        operators: op_names(&d.operators),
    })
}

/// EFS with all 19 operators, no search (Table 4).
fn efs_all_ops(cx: &RunCtx<'_>, cfg: &DeriveConfig) -> Result<MethodRun> {
    let mut all_ops = cfg.clone();
    all_ops.opsearch = None;
    let t = Instant::now();
    let d = derive::derive(&all_ops, &cx.data, cx.meta, &|_| {})?;
    let chosen = &d.levels[d.chosen];
    Ok(MethodRun {
        reward: chosen.reward.unwrap_or(f64::NAN),
        imitation_mse: Some(chosen.fitted.mse),
        seconds: t.elapsed().as_secs_f64(),
        evolution_seconds: None,
        depth: None,
        weighted_leaves: None,
        operators: op_names(&d.operators),
    })
}

/// GP's operator set: the one EFS's search chose (`efs_ops`), or with `--gp-opsearch` its
/// own search (the same GA as EFS's, `cfg.opsearch`, with GP fitness: the mean return of a
/// GP with `short`'s generations on 1/5 of the episodes).
fn gp_operators(
    cx: &RunCtx<'_>,
    cfg: &DeriveConfig,
    efs_ops: &[Op],
    short: &GpParams,
) -> Result<Vec<Op>> {
    if !cx.s.gp_opsearch {
        return Ok(efs_ops.to_vec());
    }
    let ga = cfg.opsearch.clone().unwrap_or_default();
    let fitness = |ops: &[Op], fseed: u64| -> f64 {
        (|| -> Result<f64> {
            let p = GpParams {
                operators: ops.to_vec(),
                ..short.clone()
            }
            .check()?;
            let evo = gp::evolve_all(&cx.data, &p, fseed)?;
            let fitted = gp::fit_policy(&evo, &cx.data, cx.meta)?;
            let act = |o: &[f64]| fitted.policy.act(o);
            Ok(cx.ev.rollout(&act, cfg.seeds.search)?.mean_return())
        })()
        .unwrap_or(f64::NEG_INFINITY)
    };
    Ok(opsearch::search(&ga, cx.seed(), &fitness, &mut |_, _| {})?
        .best
        .chromosome
        .ops())
}

/// Tree GP on the run's data, with its imitation error per generation (Fig. 6).
fn gp(cx: &RunCtx<'_>, cfg: &DeriveConfig, efs_ops: &[Op]) -> Result<(MethodRun, Vec<(f64, f64)>)> {
    let t = Instant::now();
    let gp_base = GpParams {
        generations: cx.s.gp_generations,
        population: cx.s.gp_population,
        ..GpParams::default()
    };
    let short = GpParams {
        generations: (cx.s.gp_generations * 2).div_ceil(5),
        ..gp_base.clone()
    };
    let gp_ops = gp_operators(cx, cfg, efs_ops, &short)?;
    let t_evo = Instant::now();
    let params = GpParams {
        operators: gp_ops.clone(),
        ..gp_base
    }
    .check()?;
    let evo = gp::evolve_all(&cx.data, &params, cx.seed())?;
    let gp_meta = PolicyMeta {
        operators: gp_ops.clone(),
        ..cx.meta.clone()
    };
    let fitted = gp::fit_policy(&evo, &cx.data, &gp_meta)?;
    let evolution_seconds = t_evo.elapsed().as_secs_f64();
    let seconds = t.elapsed().as_secs_f64();
    let (depth, weighted_leaves) = shape_of(&fitted.policy);
    let m = MethodRun {
        reward: cx.evaluate(&|o: &[f64]| fitted.policy.act(o))?,
        imitation_mse: Some(fitted.mse),
        seconds,
        evolution_seconds: Some(evolution_seconds),
        depth,
        weighted_leaves,
        operators: op_names(&gp_ops),
    };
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
    Ok((m, gp_curve))
}

/// One of the interpretable baselines ([`BASELINES`]).
fn baseline(cx: &RunCtx<'_>, method: baselines::Method) -> Result<MethodRun> {
    let t = Instant::now();
    let model: Box<dyn Imitator> = baselines::fit(method, &cx.data, cx.meta)?;
    let seconds = t.elapsed().as_secs_f64();
    let reward = cx.evaluate(&|o: &[f64]| model.act(o))?;
    Ok(MethodRun {
        reward,
        imitation_mse: Some(baselines::imitation_mse(model.as_ref(), &cx.data)?),
        seconds,
        evolution_seconds: None,
        depth: None,
        weighted_leaves: None,
        operators: None,
    })
}

/// The teacher network; its training time comes from its card.
fn network(cx: &RunCtx<'_>) -> Result<MethodRun> {
    let teacher = Arc::clone(&cx.job.teacher);
    let reward = cx.evaluate(&move |o: &[f64]| teacher.act(o).unwrap_or(0))?;
    let seconds = cx
        .job
        .teacher
        .card()
        .and_then(|c| c.training.as_ref())
        .map(|t| t.wall_time_s)
        .unwrap_or(f64::NAN);
    Ok(MethodRun {
        reward,
        imitation_mse: None,
        seconds,
        evolution_seconds: None,
        depth: None,
        weighted_leaves: None,
        operators: None,
    })
}

/// Adds the `missing` methods of [`RESTARTED_EFS`] to a run saved before they existed (its
/// data is recorded again, which the saved data digest checks).
fn top_up(job: &EnvJob, saved: &mut RunResult, missing: &[(Method, usize)]) -> Result<()> {
    let s = saved.settings.clone();
    let (rec, meta, digest) = run_data(job, saved.run, &s)?;
    if digest != saved.data_digest {
        bail!("the behaviour data no longer matches the saved run's digest");
    }
    let efs = saved
        .method(Method::Efs)
        .context("the saved run has no EFS result")?
        .clone();
    let cx = RunCtx {
        job,
        ev: Evaluator::new(&job.id, &job.opts, s.seeds(saved.run))?,
        r: saved.run,
        s: &s,
        data: rec.samples(),
        meta: &meta,
    };
    for &(m, dagger_rounds) in missing {
        saved.insert(m, efs_restarted(&cx, &efs, dagger_rounds)?);
    }
    Ok(())
}

/// Run `r` of `job`, every method in turn on the same behaviour data.
fn one_run(job: &EnvJob, r: usize, s: &Settings) -> Result<RunResult> {
    let (rec, meta, data_digest) = run_data(job, r, s)?;
    let cx = RunCtx {
        job,
        ev: Evaluator::new(&job.id, &job.opts, s.seeds(r))?,
        r,
        s,
        data: rec.samples(),
        meta: &meta,
    };
    let mut res = RunResult {
        env: job.id.clone(),
        run: r,
        settings: s.clone(),
        teacher: job.teacher.label().to_owned(),
        data_digest,
        rows: cx.data.n_rows(),
        methods: BTreeMap::new(),
        levels: Vec::new(),
        efs_curve: Vec::new(),
        gp_curve: Vec::new(),
    };
    let cfg = efs_config(job, r, s);
    let (d, efs) = efs(&cx, &cfg)?;
    for (m, dagger_rounds) in RESTARTED_EFS {
        res.insert(m, efs_restarted(&cx, &efs, dagger_rounds)?);
    }
    res.insert(Method::Efs, efs);
    res.levels = levels(&d);
    res.efs_curve = efs_curve(&d);
    res.insert(Method::EfsAllOps, efs_all_ops(&cx, &cfg)?);
    let (gp, gp_curve) = gp(&cx, &cfg, &d.operators)?;
    res.insert(Method::Gp, gp);
    res.gp_curve = gp_curve;
    for (m, method) in BASELINES {
        res.insert(m, baseline(&cx, method)?);
    }
    res.insert(Method::Network, network(&cx)?);
    Ok(res)
}
