//! Running `reproduce`: the arguments, the runs (each saved and resumed, whole or a shard
//! of them), and the hand-over to [`super::report`], from this invocation's runs or, with
//! `--render`, from saved ones alone.

use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

use anyhow::{Context as _, Result, bail};
use clap::Args;
use rayon::prelude::*;

use efs_core::baselines::{self, Imitator};
use efs_core::efs::derive::{self, DeriveConfig, LevelChoice, protocol_env_options};
use efs_core::efs::evaluator::{Episodes, Evaluator};
use efs_core::efs::opsearch::{self, GaParams};
use efs_core::efs::{PolicyMeta, Recording, Samples};
use efs_core::env::{self, EnvOptions};
use efs_core::gp::{self, GpParams};
use efs_core::ops::Op;
use efs_core::policy::{Provenance, ValidPolicy};
use efs_teacher::Teacher;

use super::model::{
    ENVS, LevelRun, Method, MethodRun, RESTARTED_EFS, RESTARTS, Restarted, RunResult, Settings,
    Stage,
};
use super::report;

/// Options of `reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Environments, comma-separated (default: cartpole,acrobot,mountaincar,industrial-benchmark).
    #[arg(long, value_delimiter = ',')]
    pub envs: Option<Vec<String>>,
    /// Runs per environment: N runs 0..N (resuming saved ones) and writes the report
    /// (default 30; 3 with --quick); A..B is a shard, the run indices A to B − 1 saved under
    /// runs/ and no report (render it with --render --runs N once every shard is done).
    #[arg(long, value_parser = parse_runs, value_name = "N|A..B")]
    pub runs: Option<Runs>,
    /// Compute nothing: load runs 0..N (--runs N) of every environment from runs/ and write
    /// REPORT.md, results.json and the figures; fails, writing nothing, if a run is missing
    /// or was made with other settings.
    #[arg(long)]
    pub render: bool,
    /// Evaluation episodes per final model (default 100; 10 with --quick).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Episodes of teacher behaviour recorded per run (default 100; 10 with --quick).
    #[arg(long)]
    pub data_episodes: Option<usize>,
    /// A small configuration that finishes in minutes (3 runs, 10 episodes, 10 generations of
    /// EFS and GP, a tiny operator search, 100 held-out episodes, a small refinement): it
    /// checks the machinery, not the paper's numbers.
    #[arg(long)]
    pub quick: bool,
    /// Base seed: run r derives with seed + r.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory (REPORT.md, results.json, figures/, runs/).
    #[arg(long, default_value = DEFAULT_OUT)]
    pub out: PathBuf,
    /// Give GP its own operator search (GA with GP fitness) instead of the operator set EFS's
    /// search chose. Costs dozens of GP runs per run (hours on the Industrial Benchmark).
    #[arg(long)]
    pub gp_opsearch: bool,
    /// Where the teachers are: `<dir>/<env>/teacher.json` (by default, the built-in teacher
    /// where the current directory has no `generated/teachers/<env>/`).
    #[arg(long, default_value = DEFAULT_TEACHERS)]
    pub teachers: PathBuf,
}

const DEFAULT_OUT: &str = "generated/report";
const DEFAULT_TEACHERS: &str = "generated/teachers";

/// The runs an invocation covers (`--runs`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Runs {
    /// `N`: runs `0..N`, then the report.
    Count(usize),
    /// `A..B`: a shard, runs `A..B` (half-open, `A < B`), saved without a report.
    Shard(usize, usize),
}

impl Runs {
    /// The run indices covered.
    pub fn range(self) -> Range<usize> {
        match self {
            Runs::Count(n) => 0..n,
            Runs::Shard(a, b) => a..b,
        }
    }
}

impl fmt::Display for Runs {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Runs::Count(n) => write!(f, "{n}"),
            Runs::Shard(a, b) => write!(f, "{a}..{b}"),
        }
    }
}

/// Parses `--runs`: a number of runs `N`, or a half-open range of run indices `A..B` with
/// `A < B`.
pub fn parse_runs(s: &str) -> Result<Runs, String> {
    let Some((a, b)) = s.split_once("..") else {
        return s.parse().map(Runs::Count).map_err(|_| {
            format!(
                "expected a number of runs N or a range of run indices A..B (such as 0..15), \
                 got `{s}`"
            )
        });
    };
    let (Ok(lo), Ok(hi)) = (a.parse::<usize>(), b.parse::<usize>()) else {
        return Err(format!(
            "expected a range of run indices A..B with whole numbers A and B (such as 0..15), \
             got `{s}`"
        ));
    };
    if lo >= hi {
        return Err(format!(
            "the range {lo}..{hi} is empty: A..B runs the indices A to B - 1, so A must be \
             below B"
        ));
    }
    Ok(Runs::Shard(lo, hi))
}

/// The settings `a` asks for, `--quick`'s or the paper's where it leaves them open.
fn settings(a: &ReproduceArgs) -> Settings {
    let q = a.quick;
    Settings {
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
    /// The teacher's mean return on the held-out episodes, measured at most once per
    /// invocation (every run has the same held-out episodes): [`teacher_held_out`].
    teacher_held_out: OnceLock<(Episodes, f64)>,
}

/// The runs per environment id, each list in run order.
type ByEnv = BTreeMap<String, Vec<RunResult>>;

/// What became of a run in this invocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Outcome {
    /// Saved before with these settings and complete: loaded.
    Reused,
    /// Saved before without some methods or the teacher's held-out return: completed.
    ToppedUp,
    /// Run now.
    Computed,
}

/// Runs `reproduce`: the runs `--runs` asks for (resuming the saved ones), then the report
/// unless they are a shard; with `--render`, the report from saved runs alone.
pub fn run(a: &ReproduceArgs, command_line: &str) -> Result<()> {
    let started = Instant::now();
    let settings = settings(a);
    let runs = a.runs.unwrap_or(Runs::Count(if a.quick { 3 } else { 30 }));
    settings.check(runs.range().end)?;
    if a.render {
        let Runs::Count(n) = runs else {
            bail!(
                "--render renders runs 0..N of every environment: give it the total number \
                 of runs, --runs N (not the range {runs})"
            );
        };
        return render(a, n, &settings, command_line, started);
    }
    let jobs = env_jobs(a)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let done = compute(&a.out, &jobs, runs.range(), &settings)?;
    let n = match runs {
        Runs::Shard(..) => {
            print_shard(a, runs, &jobs, &done, started.elapsed().as_secs_f64())?;
            return Ok(());
        }
        Runs::Count(n) => n,
    };
    let mut by_env = ByEnv::new();
    for (r, _) in done {
        by_env.entry(r.env.clone()).or_default().push(r);
    }
    let ctx = report::Context {
        command: command_line.to_owned(),
        settings,
        runs: n,
        seconds: started.elapsed().as_secs_f64(),
    };
    write_outputs(&a.out, &ctx, &by_env)?;
    outln!(
        "reproduced {} environment(s) × {n} runs in {:.1} s",
        by_env.len(),
        ctx.seconds
    );
    print_means(&a.out, &by_env)?;
    Ok(())
}

/// Runs `range` of every job, each resumed from its saved file when it matches, in
/// parallel; the results in job then run order.
fn compute(
    out: &Path,
    jobs: &[EnvJob],
    range: Range<usize>,
    s: &Settings,
) -> Result<Vec<(RunResult, Outcome)>> {
    for job in jobs {
        let needed = range.clone().any(|r| match load_saved(out, job, r, s) {
            Saved::Match(run) => lacking(&run).held_out,
            _ => true,
        });
        if needed {
            teacher_held_out(job, s, range.start)?;
        }
    }
    let multi = indicatif::MultiProgress::new();
    let bars: Vec<indicatif::ProgressBar> = jobs
        .iter()
        .map(|j| {
            let b = multi.add(crate::cli_teach::bar(range.len() as u64, "runs"));
            b.set_message(j.id.clone());
            b
        })
        .collect();
    let tasks: Vec<(usize, usize)> = (0..jobs.len())
        .flat_map(|j| range.clone().map(move |r| (j, r)))
        .collect();
    let results: Vec<Result<(RunResult, Outcome)>> = tasks
        .par_iter()
        .map(|&(j, r)| {
            let res = resume_or_run(out, &jobs[j], r, s)?;
            bars[j].inc(1);
            Ok(res)
        })
        .collect();
    for b in &bars {
        b.finish_and_clear();
    }
    results.into_iter().collect()
}

/// `--render`: REPORT.md, results.json and the figures from the saved runs `0..n` of every
/// environment, computing nothing. Refuses, before writing anything, if a run is missing,
/// unreadable, made with other settings or another teacher, or lacks what a run computes.
fn render(
    a: &ReproduceArgs,
    n: usize,
    s: &Settings,
    command_line: &str,
    started: Instant,
) -> Result<()> {
    let jobs = env_jobs(a)?;
    let mut problems = Problems::default();
    let mut by_env = ByEnv::new();
    for job in &jobs {
        for r in 0..n {
            let list = match load_saved(&a.out, job, r, s) {
                Saved::Missing => &mut problems.missing,
                Saved::Unreadable => &mut problems.unreadable,
                Saved::Other => &mut problems.other,
                Saved::Match(run) if lacking(&run).any() => &mut problems.incomplete,
                Saved::Match(run) => {
                    by_env.entry(job.id.clone()).or_default().push(*run);
                    continue;
                }
            };
            list.push(&job.id, r);
        }
    }
    problems.refuse()?;
    let ctx = report::Context {
        command: command_line.to_owned(),
        settings: s.clone(),
        runs: n,
        seconds: started.elapsed().as_secs_f64(),
    };
    write_outputs(&a.out, &ctx, &by_env)?;
    outln!(
        "rendered {} environment(s) × {n} saved runs from {} in {:.1} s",
        by_env.len(),
        a.out.join("runs").display(),
        ctx.seconds
    );
    print_means(&a.out, &by_env)?;
    Ok(())
}

/// Runs, by environment, in the order found: `cartpole run 4, run 7; acrobot runs 0..3`
/// (three or more consecutive runs as the half-open range `--runs` takes).
#[derive(Debug, Default)]
struct RunList(Vec<(String, usize)>);

impl RunList {
    fn push(&mut self, env: &str, r: usize) {
        self.0.push((env.to_owned(), r));
    }
}

impl fmt::Display for RunList {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut envs: Vec<(&str, Vec<usize>)> = Vec::new();
        for (env, r) in &self.0 {
            match envs.last_mut() {
                Some((e, runs)) if e == env => runs.push(*r),
                _ => envs.push((env, vec![*r])),
            }
        }
        for (i, (env, runs)) in envs.iter().enumerate() {
            write!(f, "{}{env} ", if i > 0 { "; " } else { "" })?;
            let mut k = 0;
            while k < runs.len() {
                let mut end = k + 1;
                while end < runs.len() && runs[end] == runs[end - 1] + 1 {
                    end += 1;
                }
                let sep = if k > 0 { ", " } else { "" };
                if end - k >= 3 {
                    write!(f, "{sep}runs {}..{}", runs[k], runs[end - 1] + 1)?;
                } else {
                    for (j, r) in runs[k..end].iter().enumerate() {
                        write!(f, "{}run {r}", if k + j > 0 { ", " } else { "" })?;
                    }
                }
                k = end;
            }
        }
        Ok(())
    }
}

/// Why `--render` cannot render: the runs in each state.
#[derive(Debug, Default)]
struct Problems {
    missing: RunList,
    unreadable: RunList,
    other: RunList,
    incomplete: RunList,
}

impl Problems {
    /// `Err` naming every run that is not ready, `Ok` if none.
    fn refuse(&self) -> Result<()> {
        let parts: Vec<String> = [
            (&self.missing, "missing", "run them with --runs A..B"),
            (
                &self.unreadable,
                "unreadable",
                "run them again with --runs A..B, which replaces them",
            ),
            (
                &self.other,
                "made with other settings or another teacher",
                "run them again with --runs A..B, which replaces them, or render with the \
                 settings they were made with",
            ),
            (
                &self.incomplete,
                "saved before efs_refined or the held-out episodes",
                "--runs A..B adds what they lack",
            ),
        ]
        .into_iter()
        .filter(|(list, _, _)| !list.0.is_empty())
        .map(|(list, what, hint)| {
            let n = list.0.len();
            let runs = if n == 1 { "run" } else { "runs" };
            format!("{n} {runs} {what}: {list} ({hint})")
        })
        .collect();
        if parts.is_empty() {
            return Ok(());
        }
        bail!("cannot render: {}", parts.join(". "))
    }
}

/// A shard's summary: what it saved and the command that renders the report.
fn print_shard(
    a: &ReproduceArgs,
    runs: Runs,
    jobs: &[EnvJob],
    done: &[(RunResult, Outcome)],
    seconds: f64,
) -> anyhow::Result<()> {
    let count = |o: Outcome| done.iter().filter(|(_, x)| *x == o).count();
    let envs: Vec<&str> = jobs.iter().map(|j| j.id.as_str()).collect();
    outln!(
        "saved runs {runs} of {} in {seconds:.1} s ({} computed, {} completed, {} already \
         saved):",
        envs.join(", "),
        count(Outcome::Computed),
        count(Outcome::ToppedUp),
        count(Outcome::Reused),
    );
    let range = runs.range();
    for env in &envs {
        let first = run_path(&a.out, env, range.start);
        if range.len() == 1 {
            outln!("  {}", first.display());
        } else {
            outln!("  {} .. run-{}.json", first.display(), range.end - 1);
        }
    }
    outln!(
        "a shard writes no report; once every shard is done, render it with N the total \
         number of runs:\n  {}",
        render_command(a)
    );
    Ok(())
}

/// The `--render` command for `a`'s settings, environments and directories, `--runs N`.
fn render_command(a: &ReproduceArgs) -> String {
    let mut words: Vec<String> = ["efs-codegen", "reproduce", "--render", "--runs", "N"]
        .map(str::to_owned)
        .to_vec();
    let mut flag = |name: &str, value: Option<String>| {
        words.push(name.to_owned());
        words.extend(value.map(|v| shell_word(&v)));
    };
    if let Some(envs) = &a.envs {
        flag("--envs", Some(envs.join(",")));
    }
    if a.quick {
        flag("--quick", None);
    }
    if let Some(e) = a.episodes {
        flag("--episodes", Some(e.to_string()));
    }
    if let Some(e) = a.data_episodes {
        flag("--data-episodes", Some(e.to_string()));
    }
    if a.seed != 1 {
        flag("--seed", Some(a.seed.to_string()));
    }
    if a.gp_opsearch {
        flag("--gp-opsearch", None);
    }
    if a.teachers != Path::new(DEFAULT_TEACHERS) {
        flag("--teachers", Some(a.teachers.display().to_string()));
    }
    if a.out != Path::new(DEFAULT_OUT) {
        flag("--out", Some(a.out.display().to_string()));
    }
    words.join(" ")
}

/// `s` as one word of a POSIX shell command line (single-quoted unless plain).
fn shell_word(s: &str) -> String {
    let plain = |c: char| c.is_ascii_alphanumeric() || "_-./,:=+@%".contains(c);
    if !s.is_empty() && s.chars().all(plain) {
        s.to_owned()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// The mean return of the headline methods per environment, and where the report is.
fn print_means(out: &Path, by_env: &ByEnv) -> anyhow::Result<()> {
    for (env, runs) in by_env {
        let mean = |m: Method| {
            runs.iter()
                .filter_map(|r| r.method(m).map(|m| m.reward))
                .sum::<f64>()
                / runs.len() as f64
        };
        outln!(
            "  {env:<21} EFS {:>10.3}  EFS as shipped {:>10.3}  GP {:>10.3}  network {:>10.3}",
            mean(Method::Efs),
            mean(Method::EfsRefined),
            mean(Method::Gp),
            mean(Method::Network)
        );
    }
    outln!("  wrote {}", out.join("REPORT.md").display());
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
        let spec = env::source::EnvSpec::of(probe.as_ref());
        let teacher = Arc::new(crate::cli_teach::teacher_in(&a.teachers, &spec)?);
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
            teacher_held_out: OnceLock::new(),
        });
    }
    Ok(jobs)
}

/// Where run `r` of environment `env` is saved.
fn run_path(out: &Path, env: &str, r: usize) -> PathBuf {
    out.join("runs").join(env).join(format!("run-{r}.json"))
}

/// What a saved run lacks that this version computes for every run.
#[derive(Debug, Default)]
struct Lacking {
    /// Restarted EFS methods saved before they existed.
    methods: Vec<Restarted>,
    /// The teacher's held-out return.
    held_out: bool,
}

impl Lacking {
    fn any(&self) -> bool {
        !self.methods.is_empty() || self.held_out
    }
}

/// What `saved` lacks (a run saved before `efs_restarts`, `efs_dagger`, `efs_refined` or
/// the held-out episodes existed).
fn lacking(saved: &RunResult) -> Lacking {
    Lacking {
        methods: RESTARTED_EFS
            .into_iter()
            .filter(|v| saved.method(v.method).is_none())
            .collect(),
        held_out: saved
            .method(Method::Network)
            .is_some_and(|m| m.held_out.is_none()),
    }
}

/// Run `r` of `job`: the saved one under `out` if it matches (completed with what it lacks),
/// else a fresh one, saved.
fn resume_or_run(
    out: &Path,
    job: &EnvJob,
    r: usize,
    settings: &Settings,
) -> Result<(RunResult, Outcome)> {
    let path = run_path(out, &job.id, r);
    if let Saved::Match(saved) = load_saved(out, job, r, settings) {
        let mut saved = *saved;
        let lack = lacking(&saved);
        if !lack.any() {
            return Ok((saved, Outcome::Reused));
        }
        if !lack.methods.is_empty() {
            top_up(job, &mut saved, &lack.methods).with_context(|| {
                let keys: Vec<&str> = lack.methods.iter().map(|v| v.method.key()).collect();
                format!("{} run {r}: adding {}", job.id, keys.join(", "))
            })?;
        }
        if lack.held_out {
            let held_out = teacher_held_out(job, settings, r)?;
            if let Some(m) = saved.methods.get_mut(Method::Network.key()) {
                m.held_out = Some(held_out);
            }
        }
        save_run(&path, &saved)?;
        return Ok((saved, Outcome::ToppedUp));
    }
    let res = one_run(job, r, settings).with_context(|| format!("{} run {r}", job.id))?;
    save_run(&path, &res)?;
    Ok((res, Outcome::Computed))
}

/// REPORT.md, the figures and results.json (every run, by environment then run).
fn write_outputs(out: &Path, ctx: &report::Context, by_env: &ByEnv) -> Result<()> {
    let figures = report::figures(out, by_env)?;
    let text = report::render(ctx, by_env, &figures)?;
    efs_core::json::write_atomic(&out.join("REPORT.md"), text.as_bytes())
        .with_context(|| format!("writing {}", out.join("REPORT.md").display()))?;
    let all: Vec<&RunResult> = by_env.values().flatten().collect();
    let json = serde_json::to_string_pretty(&all).context("serialising the results")?;
    efs_core::json::write_atomic(&out.join("results.json"), json.as_bytes())
        .with_context(|| format!("writing {}", out.join("results.json").display()))
}

/// What is saved for a run.
enum Saved {
    /// No file.
    Missing,
    /// A file that is not a run.
    Unreadable,
    /// A run of other settings, another teacher, or another environment or index.
    Other,
    /// A run made with these settings and teacher.
    Match(Box<RunResult>),
}

/// Run `r` of `job` as saved under `out`, and whether it was made with these settings and
/// teacher. The number of runs is not a setting (run r's seeds depend on r alone), so
/// `--runs 10` reuses the first ten runs of a 30-run set, `--runs 30` extends a 10-run one,
/// and shards share their runs with a whole invocation.
fn load_saved(out: &Path, job: &EnvJob, r: usize, settings: &Settings) -> Saved {
    let text = match std::fs::read_to_string(run_path(out, &job.id, r)) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Saved::Missing,
        Err(_) => return Saved::Unreadable,
    };
    let Ok(run) = serde_json::from_str::<RunResult>(&text) else {
        return Saved::Unreadable;
    };
    if run.settings != *settings
        || run.teacher != job.teacher.label()
        || run.env != job.id
        || run.run != r
    {
        return Saved::Other;
    }
    Saved::Match(Box::new(run))
}

fn save_run(path: &Path, r: &RunResult) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let json = serde_json::to_string_pretty(r).context("serialising a run")?;
    efs_core::json::write_atomic(path, json.as_bytes())
        .with_context(|| format!("writing {}", path.display()))
}

/// The teacher's mean return on run `r`'s held-out episodes. They are the same for every
/// run, so the rollout runs once per invocation and environment.
fn teacher_held_out(job: &EnvJob, s: &Settings, r: usize) -> Result<f64> {
    let episodes = s.seeds(r).held_out;
    if let Some((e, v)) = job.teacher_held_out.get() {
        if *e == episodes {
            return Ok(*v);
        }
    }
    errln!(
        "{}: the teacher on {} held-out episodes ({episodes})",
        job.id,
        episodes.count
    );
    let ev = Evaluator::new(&job.id, &job.opts, s.seeds(r))?;
    let teacher = Arc::clone(&job.teacher);
    let act = move |o: &[f64]| teacher.act(o).unwrap_or(0);
    let v = ev.rollout(&act, episodes)?.mean_return();
    // Another thread may have measured the same range meanwhile: the same value.
    let _ = job.teacher_held_out.set((episodes, v));
    Ok(v)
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
    let source = env::source::native(&job.id, &job.opts)?;
    let ds = crate::cli_teach::collect(&job.teacher, &source, data.count, data.first, &hidden)?;
    let rec = ds.recording(efs_core::env::source::EnvSource::spec(&source));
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

/// EFS with the operator search: `derive --restarts 1 --dagger 0 --refine none
/// --level-choice evaluation --simplification pvalue` (the paper's level choice; `derive` chooses on the validation
/// episodes by default). The derivation comes back too: its levels, curves and operator set feed the
/// other methods.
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
        held_out: None,
        refined: None,
        size: None,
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

/// The restarted EFS methods `wanted` (of [`RESTARTED_EFS`]), from the run's plain EFS
/// result `efs`, in the order of [`Restarted::derives`]: each with its derive
/// ([`restarted_derive`]) but those served by another wanted method's
/// ([`Restarted::served_by`]): `efs_dagger`, with `efs_refined`, is read off `efs_refined`'s
/// derive ([`read_off`]), so one evolution with its DAgger rounds serves both. EFS's time
/// outside its final evolution (the operator search and the plain run's simplification) is
/// charged to every restarted method too.
fn efs_restarted(
    cx: &RunCtx<'_>,
    efs: &MethodRun,
    wanted: &[Restarted],
) -> Result<Vec<(Method, MethodRun)>> {
    let mut out = Vec::new();
    for (v, served) in Restarted::derives(wanted) {
        let t = Instant::now();
        let d = restarted_derive(cx, efs, v)?;
        let seconds = efs.search_seconds() + t.elapsed().as_secs_f64();
        out.push((v.method, restarted_result(cx, v, &d, d.chosen, seconds)?));
        for w in served {
            out.push((w.method, read_off(cx, efs, w, &d)?));
        }
    }
    Ok(out)
}

/// The derive of a restarted EFS method `v`, from the run's plain EFS result `efs`: the
/// operator set its search chose, then [`RESTARTS`] final evolutions, the restart chosen on
/// validation episodes, and with `v.dagger_rounds` > 0 up to that many DAgger rounds
/// labelled by the run's teacher (the round and restart best on the validation episodes
/// ship). Restart 0 of round 0 is the plain EFS run's final evolution, and round 0 is the
/// run without DAgger. With `v.as_shipped`, `derive`'s defaults on top: the level chosen on
/// the validation episodes and the reward refinement.
fn restarted_derive(cx: &RunCtx<'_>, efs: &MethodRun, v: Restarted) -> Result<derive::Derived> {
    let mut cfg = efs_config(cx.job, cx.r, cx.s);
    cfg.opsearch = None;
    cfg.efs.operators = efs
        .operators
        .iter()
        .flatten()
        .map(|n| Op::from_name(n).with_context(|| format!("unknown operator `{n}`")))
        .collect::<Result<Vec<_>>>()?;
    cfg.restarts = RESTARTS;
    cfg.dagger_rounds = v.dagger_rounds;
    cfg.simplification = v.series();
    if v.as_shipped {
        // As `derive`'s command line sets them (cli_derive's `config`); its held-out and
        // binary32 measurements (and the printed formula's check on the held-out episodes)
        // are reports, not choices, and are left out.
        cfg.level_choice = LevelChoice::Validation;
        cfg.refine = Some(cx.s.refine_params());
        cfg.structure = cx.s.structure_params();
    }
    // Asked only with DAgger rounds. The first failure is kept, and the derive stops after
    // the stage that met it with that error, instead of going on with stand-in labels.
    let failure = std::sync::OnceLock::new();
    let act = |o: &[f64]| {
        if failure.get().is_some() {
            return 0;
        }
        cx.job.teacher.act(o).unwrap_or_else(|e| {
            let _ = failure.set(e.to_string());
            0
        })
    };
    let failed = || failure.get().cloned();
    let labeller = derive::Labeller {
        act: &act,
        rows: None,
        commands: None,
        failure: &failed,
    };
    Ok(derive::derive_with_teacher(
        &cfg,
        &cx.data,
        Some(labeller),
        cx.meta,
        &|_| {},
    )?)
}

/// Method `w`, served by the derive `d` of another method ([`Restarted::served_by`]): the
/// level the evaluation episodes choose among `d`'s levels, as `w`'s own derive would have
/// chosen it. Its seconds are those its own derive would have spent, EFS's share outside
/// its final evolution (`efs`'s operator search and simplification) included: `d`'s stages
/// up to and including the simplification series with its evaluations, not the refinement
/// that follows. That stage of `d` also evaluated the levels on the validation episodes to
/// choose `d`'s own level, which `w`'s derive would not have: an overestimate by that much.
fn read_off(
    cx: &RunCtx<'_>,
    efs: &MethodRun,
    w: Restarted,
    d: &derive::Derived,
) -> Result<MethodRun> {
    // `derive`'s own choice with `LevelChoice::Evaluation` and no size limit.
    let chosen = derive::choose_within(&d.levels, None)?;
    let seconds = efs.search_seconds() + Stage::Simplification.seconds_through(d);
    restarted_result(cx, w, d, chosen, seconds)
}

/// Method `v`'s result from the derive `d`: level `chosen` of it, refined if `v` is
/// [`Restarted::as_shipped`] and that level's refinement was kept. With `v.as_shipped` the policy is also measured on the held-out episodes.
/// `seconds` is the method's time.
fn restarted_result(
    cx: &RunCtx<'_>,
    v: Restarted,
    d: &derive::Derived,
    chosen: usize,
    seconds: f64,
) -> Result<MethodRun> {
    let level = &d.levels[chosen];
    // As shipped: the level's policy on the front (refined where its refinement was kept).
    let front = d.front.get(chosen).filter(|_| v.as_shipped);
    let refined = front.is_some_and(|f| f.is_refined());
    let (policy, reward) = match front {
        Some(f) => (f.policy(&level.fitted.policy), f.returns().evaluation),
        None => (&level.fitted.policy, level.reward),
    };
    let (depth, weighted_leaves) = shape_of(policy);
    // After a DAgger round the policy was fitted on the aggregated data, and a refined one
    // was not fitted at all: their imitation error is measured on the run's behaviour data,
    // like every other method's.
    let imitation_mse = if d.chosen_round == 0 && !refined {
        level.fitted.mse
    } else {
        baselines::imitation_mse(policy, &cx.data)?
    };
    let held_out = if v.as_shipped {
        let act = |o: &[f64]| policy.act(o);
        Some(cx.ev.rollout(&act, cx.ev.seeds().held_out)?.mean_return())
    } else {
        None
    };
    Ok(MethodRun {
        reward: reward.unwrap_or(f64::NAN),
        imitation_mse: Some(imitation_mse),
        seconds,
        evolution_seconds: Stage::Evolution.seconds(d),
        depth,
        weighted_leaves,
        operators: op_names(&d.operators),
        held_out,
        refined: v.as_shipped.then_some(refined),
        size: v
            .as_shipped
            .then(|| efs_core::efs::front::terms_and_nodes(policy)),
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
        held_out: None,
        refined: None,
        size: None,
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
        held_out: None,
        refined: None,
        size: None,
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
        held_out: None,
        refined: None,
        size: None,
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
        held_out: Some(teacher_held_out(cx.job, cx.s, cx.r)?),
        refined: None,
        size: None,
    })
}

/// Adds the `missing` methods of [`RESTARTED_EFS`] to a run saved before they existed (its
/// data is recorded again, which the saved data digest checks); those saved are not
/// computed again, and `efs_dagger` and `efs_refined`, both missing, share one derive.
fn top_up(job: &EnvJob, saved: &mut RunResult, missing: &[Restarted]) -> Result<()> {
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
    for (m, run) in efs_restarted(&cx, &efs, missing)? {
        saved.insert(m, run);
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
    for (m, run) in efs_restarted(&cx, &efs, &RESTARTED_EFS)? {
        res.insert(m, run);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_are_a_count_or_a_half_open_range() {
        assert_eq!(parse_runs("30"), Ok(Runs::Count(30)));
        assert_eq!(parse_runs("15..30"), Ok(Runs::Shard(15, 30)));
        assert_eq!(Runs::Shard(15, 30).range(), 15..30);
        assert_eq!(Runs::Count(3).range(), 0..3);
        assert_eq!(Runs::Shard(2, 3).to_string(), "2..3");
        for empty in ["5..2", "3..3"] {
            let e = parse_runs(empty).unwrap_err();
            assert!(
                e.contains("is empty") && e.contains("A must be below B"),
                "{e}"
            );
        }
        for bad in ["x", "", "-1", "1.5"] {
            let e = parse_runs(bad).unwrap_err();
            assert!(e.contains("expected a number of runs N or a range"), "{e}");
        }
        for bad in ["1..x", "..3", "0..=3", "a..b"] {
            let e = parse_runs(bad).unwrap_err();
            assert!(e.contains("whole numbers A and B"), "{e}");
        }
    }

    #[test]
    fn run_lists_group_by_environment_and_shorten_ranges() {
        let mut l = RunList::default();
        for (e, r) in [
            ("cartpole", 4),
            ("cartpole", 7),
            ("acrobot", 12),
            ("mountaincar", 0),
            ("mountaincar", 1),
            ("mountaincar", 2),
            ("mountaincar", 5),
            ("mountaincar", 6),
        ] {
            l.push(e, r);
        }
        assert_eq!(
            l.to_string(),
            "cartpole run 4, run 7; acrobot run 12; mountaincar runs 0..3, run 5, run 6"
        );
        let p = Problems {
            missing: RunList(vec![
                ("cartpole".into(), 4),
                ("cartpole".into(), 7),
                ("acrobot".into(), 12),
            ]),
            ..Problems::default()
        };
        assert_eq!(
            p.refuse().unwrap_err().to_string(),
            "cannot render: 3 runs missing: cartpole run 4, run 7; acrobot run 12 (run them \
             with --runs A..B)"
        );
        assert!(Problems::default().refuse().is_ok());
    }

    /// `efs_dagger` computed beside `efs_refined` (which makes `derive`'s own series, so no
    /// longer serves it) is `efs_dagger` derived alone, timings aside, bit for bit: Acrobot's
    /// run 0 at `--quick`'s size (where, today, the DAgger
    /// rounds ship round 0, so the level's imitation error is its fit's). MountainCar's
    /// (where a later round ships and the error is measured on the behaviour data) is
    /// compared through the CLI by `tests/reproduce.rs`'s
    /// `a_run_saved_without_efs_dagger_is_topped_up`, which computes it both ways anyway:
    /// each environment costs two derives with DAgger rounds, about 10 s of CPU each.
    #[test]
    fn efs_dagger_beside_efs_refined_is_efs_dagger_derived_alone() {
        let args = ReproduceArgs {
            envs: Some(vec!["acrobot".into()]),
            runs: None,
            render: false,
            episodes: None,
            data_episodes: None,
            quick: true,
            seed: 1,
            out: PathBuf::new(),
            gp_opsearch: false,
            teachers: DEFAULT_TEACHERS.into(),
        };
        let s = settings(&args);
        let [_, dagger, refined] = RESTARTED_EFS;
        assert_eq!(
            (dagger.method, refined.method),
            (Method::EfsDagger, Method::EfsRefined)
        );
        for job in env_jobs(&args).unwrap() {
            let (rec, meta, _) = run_data(&job, 0, &s).unwrap();
            let cx = RunCtx {
                job: &job,
                ev: Evaluator::new(&job.id, &job.opts, s.seeds(0)).unwrap(),
                r: 0,
                s: &s,
                data: rec.samples(),
                meta: &meta,
            };
            let (_, efs) = efs(&cx, &efs_config(&job, 0, &s)).unwrap();
            let alone = efs_restarted(&cx, &efs, &[dagger]).unwrap();
            let shared = efs_restarted(&cx, &efs, &[dagger, refined]).unwrap();
            let methods = |runs: &[(Method, MethodRun)]| -> Vec<Method> {
                runs.iter().map(|(m, _)| *m).collect()
            };
            assert_eq!(methods(&alone), [Method::EfsDagger]);
            // efs_refined makes derive's series, efs_dagger the paper's: each derives alone
            // (Restarted::served_by), and efs_dagger's numbers are the same either way.
            assert_eq!(methods(&shared), [Method::EfsDagger, Method::EfsRefined]);
            let (a, b) = (&alone[0].1, &shared[0].1);
            let id = &job.id;
            assert_eq!(a.reward.to_bits(), b.reward.to_bits(), "{id}: {a:?}\n{b:?}");
            assert_eq!(
                a.imitation_mse.map(f64::to_bits),
                b.imitation_mse.map(f64::to_bits),
                "{id}: {a:?}\n{b:?}"
            );
            assert_eq!(
                (a.depth, a.weighted_leaves, &a.operators),
                (b.depth, b.weighted_leaves, &b.operators),
                "{id}"
            );
            assert_eq!((a.held_out, a.refined), (None, None), "{id}");
            assert_eq!((b.held_out, b.refined), (None, None), "{id}");
            assert!(a.depth.is_some() && a.operators.is_some(), "{id}: {a:?}");
            // Charged what its own derive spent up to its level choice, and the search.
            assert!(b.seconds >= efs.search_seconds(), "{id}: {b:?}");
            assert!(b.seconds <= shared[0].1.seconds, "{id}: {b:?}");
        }
    }

    #[test]
    fn shell_words_are_quoted_only_when_needed() {
        assert_eq!(shell_word("shared/dir-1"), "shared/dir-1");
        assert_eq!(shell_word("my dir"), "'my dir'");
        assert_eq!(shell_word("it's"), r"'it'\''s'");
        assert_eq!(shell_word(""), "''");
    }
}
