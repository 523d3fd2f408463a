//! `env ...`: running policies and teachers in the environments.

use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow, bail};
use clap::{Args, Subcommand};
use efs_core::env::rollout::{Rollout, rollout};
use efs_core::env::{self, make};
use efs_core::ops::Precision;

use crate::cli_teach::{bar, protocol_options, teacher_episodes};

/// `efs-codegen env ...` (a group: more environment tools can join `rollout`).
#[derive(Debug, Subcommand)]
pub enum EnvCommand {
    /// Run a policy or a teacher for some episodes and print the mean, std, min and max
    /// return.
    ///
    /// Episode i is reset with seed S + i. The environment follows the evaluation protocol:
    /// CartPole runs to 1001 steps and the Industrial Benchmark (p = 50) returns
    /// Σ −cost/100; a teacher's card decides for the teacher; --max-steps overrides.
    /// `--env gym:ID` runs a Gymnasium environment through the bridge. The continuous-action
    /// environments (`pendulum`, `mountaincar-continuous`, a `gym:ID` with a 1-D Box of
    /// actions) run a continuous policy file or the built-in `zero` and `random` commands
    /// (teachers for continuous actions are not supported yet).
    Rollout(Box<RolloutArgs>),
    /// Replay a reference trajectory file and report, per column, the largest deviation.
    ///
    /// Accepts the golden CSV formats of `tests/reference/golden/*/README.md` (Gymnasium
    /// classic control, Pendulum and MountainCarContinuous, and the Industrial Benchmark with
    /// every random draw recorded).
    /// Every column is expected to match bit for bit on x86-64 Linux with glibc, as both
    /// specifications state; the command exits with status 1 if any value differs.
    Check {
        /// `cartpole`, `acrobot`, `mountaincar`, `industrial-benchmark`, `pendulum` or
        /// `mountaincar-continuous`.
        #[arg(long)]
        env: String,
        /// The reference CSV file.
        #[arg(long)]
        reference: PathBuf,
    },
}

/// Arguments of `env rollout`.
#[derive(Debug, Args)]
pub struct RolloutArgs {
    /// The environment (default: the teacher's, when it has a card).
    #[arg(long)]
    pub env: Option<String>,
    /// A policy file, or a built-in policy: `random` (a uniform action drawn from a hash of
    /// the seed and the observation; for continuous actions, a command uniform within the
    /// bounds), `zero` (the do-nothing action; the zero command), `heuristic` (a one-line
    /// hand-written controller) or `const:K` (always action K). A continuous policy file
    /// runs in an environment with continuous actions, a discrete one in the others.
    #[arg(long, conflicts_with = "teacher", required_unless_present = "teacher")]
    pub policy: Option<String>,
    /// A teacher: a directory with teacher.json (or only model.onnx), a card, a .safetensors
    /// file or an .onnx model.
    #[arg(long)]
    pub teacher: Option<PathBuf>,
    /// The ONNX output holding the teacher's scores, for a model with several float outputs
    /// (default: the only float output; a ZipMap output is read through its float input).
    #[arg(long, value_name = "NAME", requires = "teacher")]
    pub onnx_output: Option<String>,
    /// How a card-less teacher's outputs become commands, for continuous actions.
    #[command(flatten)]
    pub teacher_output: crate::cli_teach::TeacherOutputArgs,
    /// Episodes.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Seed of episode 0.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Step limit.
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// The arithmetic of a policy file: `f64` (the interpreter), or `f32` (the binary32
    /// controller firmware runs: the observation rounded to f32, every operation in
    /// binary32). Teachers and built-in policies have only `f64`.
    #[arg(long, default_value = "f64")]
    pub precision: String,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// The options of a `gym:ID` environment.
    #[command(flatten)]
    pub gym: crate::cli_gym::GymArgs,
}

/// Runs an `env` subcommand.
pub fn run_env(c: EnvCommand) -> Result<()> {
    match c {
        EnvCommand::Rollout(a) => run_rollout(*a),
        EnvCommand::Check { env, reference } => check(&env, &reference),
    }
}

/// A built-in policy for `env`, or `None` when `name` is not one.
pub fn builtin(name: &str, env: &str, n_actions: usize, seed: u64) -> Result<Option<Policy>> {
    let p: Policy = match name {
        "random" => Box::new(move |o: &[f64]| {
            let h = o.iter().fold(efs_core::seeds::splitmix(seed), |h, x| {
                efs_core::seeds::splitmix(h ^ x.to_bits())
            });
            (h % n_actions as u64) as usize
        }),
        "zero" => {
            let a = match env {
                "acrobot" | "mountaincar" => 1,
                "industrial-benchmark" => efs_core::env::ib::NO_CHANGE_ACTION,
                _ => bail!("`{env}` has no do-nothing action"),
            };
            Box::new(move |_: &[f64]| a)
        }
        "heuristic" => match env {
            "cartpole" => Box::new(|o: &[f64]| usize::from(o[2] + 0.5 * o[3] > 0.0)),
            "mountaincar" => Box::new(|o: &[f64]| if o[1] >= 0.0 { 2 } else { 0 }),
            "acrobot" => Box::new(|o: &[f64]| if o[5] > 0.0 { 2 } else { 0 }),
            _ => bail!("no heuristic policy for `{env}`"),
        },
        _ => match name.strip_prefix("const:") {
            Some(k) => {
                let k: usize = k.parse().ok().filter(|&k| k < n_actions).ok_or_else(|| {
                    anyhow!("`{name}`: K must be an action index below {n_actions}")
                })?;
                Box::new(move |_: &[f64]| k)
            }
            None => return Ok(None),
        },
    };
    Ok(Some(p))
}

/// A policy as a function from observation to action.
pub type Policy = Box<dyn Fn(&[f64]) -> usize + Sync>;

/// Runs `episodes` episodes in chunks so that a progress bar can move; the result equals
/// one [`rollout`] call (episode i always uses seed + i).
fn chunked(
    make_env: &(dyn Fn() -> Box<dyn efs_core::env::Env> + Sync),
    policy: &(dyn Fn(&[f64]) -> usize + Sync),
    episodes: usize,
    seed: u64,
    quiet: bool,
) -> Result<Rollout> {
    in_chunks(episodes, seed, quiet, &|n, s| {
        rollout(make_env, policy, n, s)
    })
}

/// Runs `run(n, seed)` on chunks of ten episodes, moving a progress bar (hidden when
/// `quiet`), and joins the chunks: the rollout of `episodes` episodes from `seed`.
fn in_chunks(
    episodes: usize,
    seed: u64,
    quiet: bool,
    run: &dyn Fn(usize, u64) -> Result<Rollout, env::EnvError>,
) -> Result<Rollout> {
    let pb = bar(episodes as u64, "episodes");
    if quiet {
        pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let chunk = 10usize;
    let mut all = Rollout {
        seed,
        returns: Vec::with_capacity(episodes),
        lengths: Vec::with_capacity(episodes),
    };
    let mut done = 0;
    while done < episodes {
        let n = chunk.min(episodes - done);
        let r = run(n, seed.wrapping_add(done as u64))?;
        all.returns.extend(r.returns);
        all.lengths.extend(r.lengths);
        done += n;
        pb.set_position(done as u64);
    }
    pb.finish_and_clear();
    Ok(all)
}

/// A continuous policy: observation rows to command rows
/// ([`efs_core::env::rollout::CommandsAct`]).
pub type CommandPolicy = Box<dyn Fn(&[f64], &mut [f64]) + Sync>;

/// A built-in policy for a continuous-action environment with the command bounds `bounds`:
/// `zero` (the zero command) or `random` (each component uniform within its bounds, from a
/// hash of the seed, the observation and the component, as the discrete `random`);
/// `None` when `name` is not one.
pub fn builtin_command(
    name: &str,
    env: &str,
    bounds: &[[f64; 2]],
    seed: u64,
) -> Result<Option<CommandPolicy>> {
    let dim = bounds.len().max(1);
    let bounds = bounds.to_vec();
    let p: CommandPolicy = match name {
        "zero" => Box::new(|_: &[f64], c: &mut [f64]| c.fill(0.0)),
        "random" => Box::new(move |obs: &[f64], c: &mut [f64]| {
            let n_obs = obs.len() / (c.len() / dim).max(1);
            for (o, row) in obs.chunks(n_obs.max(1)).zip(c.chunks_exact_mut(dim)) {
                let h = o.iter().fold(efs_core::seeds::splitmix(seed), |h, x| {
                    efs_core::seeds::splitmix(h ^ x.to_bits())
                });
                for (k, (v, [lo, hi])) in row.iter_mut().zip(&bounds).enumerate() {
                    let u = (efs_core::seeds::splitmix(h ^ k as u64) >> 11) as f64
                        * (1.0 / (1u64 << 53) as f64);
                    *v = lo + (hi - lo) * u;
                }
            }
        }),
        "heuristic" => bail!("no heuristic policy for `{env}`"),
        _ if name.starts_with("const:") => bail!(
            "`{name}`: `{env}` has continuous actions, const:K is for discrete ones (use zero \
             or random)"
        ),
        _ => return Ok(None),
    };
    Ok(Some(p))
}

/// `env rollout` in an environment with continuous actions (native, or `gym:ID` through
/// the bridge: `source`): a continuous policy file or the built-in `zero` and `random`
/// commands (teachers for continuous actions are not supported yet). The label, the
/// rollout and the step limit.
fn continuous_rollout(
    a: &RolloutArgs,
    source: &dyn env::source::EnvSource,
    (teacher, file): (
        Option<&efs_teacher::Teacher>,
        Option<&efs_core::policy::ValidPolicy>,
    ),
    precision: Precision,
) -> Result<(String, Rollout, usize)> {
    let spec = source.spec().clone();
    let env_id = spec.id.as_str();
    if let Some(t) = teacher {
        if precision != Precision::F64 {
            bail!("--precision {precision} is for policy files (their binary32 controller)");
        }
        t.check_spec(&spec)?;
        // Its greedy commands, one batched forward pass per step, stopped at the first
        // non-finite output.
        let r = teacher_rollout(t, source, a)?;
        return Ok((t.label().to_string(), r, spec.max_steps));
    }
    let name = a.policy.as_deref().unwrap_or_default();
    let p: CommandPolicy = match file {
        Some(p) => {
            check_policy(name, p, &spec)?;
            let p = p.clone();
            match precision {
                Precision::F64 => Box::new(move |o: &[f64], c: &mut [f64]| p.command_rows(o, c)),
                // The binary32 controller: the observation rounded to f32, its commands
                // widened exactly.
                Precision::F32 => {
                    Box::new(move |o: &[f64], c: &mut [f64]| p.command_rows_f32(o, c))
                }
            }
        }
        None => {
            let bounds = spec.action_bounds.clone().unwrap_or_default();
            let Some(p) = builtin_command(name, env_id, &bounds, a.seed)? else {
                bail!(
                    "{name}: no such policy file, nor a built-in policy for continuous actions \
                     (zero, random)"
                );
            };
            if precision != Precision::F64 {
                bail!(
                    "--precision {precision} is for policy files (their binary32 controller); \
                     the built-in policy `{name}` runs in f64 only"
                );
            }
            p
        }
    };
    let r = in_chunks(a.episodes, a.seed, a.json, &|n, s| {
        env::rollout::rollout_commands(source, &*p, n, s, source.batch_size(n))
    })?;
    Ok((name.to_string(), r, spec.max_steps))
}

/// Refuses the policy file `name` (loaded as `p`) for the environment `spec`: a discrete
/// policy for continuous actions or the other way round, another environment's policy, or
/// other observation or action names.
fn check_policy(
    name: &str,
    p: &efs_core::policy::ValidPolicy,
    spec: &env::source::EnvSpec,
) -> Result<()> {
    let env_id = &spec.id;
    match (p.is_continuous(), spec.is_continuous()) {
        (false, true) => bail!(
            "{name}: a discrete policy (the argmax of its scores), `{env_id}` has continuous \
             actions ({}): it needs a continuous policy (commands within bounds)",
            spec.action_names.join(", ")
        ),
        (true, false) => bail!(
            "{name}: a continuous policy (commands within bounds), `{env_id}` has discrete \
             actions ({}): it needs a discrete policy",
            spec.action_names.join(", ")
        ),
        _ => {}
    }
    if &p.policy().env != env_id {
        bail!("{name}: a policy for `{}`, not `{env_id}`", p.policy().env);
    }
    if p.policy().observations != spec.obs_names || p.policy().actions != spec.action_names {
        bail!(
            "{name}: the policy observes ({}) and acts ({}), {env_id} observes ({}) and acts ({})",
            p.policy().observations.join(", "),
            p.policy().actions.join(", "),
            spec.obs_names.join(", "),
            spec.action_names.join(", ")
        );
    }
    Ok(())
}

fn run_rollout(a: RolloutArgs) -> Result<()> {
    let precision: Precision = a
        .precision
        .parse()
        .map_err(|e| anyhow!("--precision: {e}"))?;
    if precision != Precision::F64 && a.teacher.is_some() {
        bail!(
            "--precision {precision} is for policy files (their binary32 controller); a teacher \
             runs in f64 only"
        );
    }
    let teacher = match &a.teacher {
        Some(t)
            if t.to_str()
                .is_some_and(|s| s.starts_with(crate::cli_gym::PYTHON_TEACHER)) =>
        {
            let env = a.env.as_deref().unwrap_or("none");
            let spec = t.to_str().unwrap_or_default();
            Some(crate::cli_gym::python_teacher(spec, env, &a.gym)?)
        }
        Some(t) => Some(efs_teacher::Teacher::load_with(
            t,
            &efs_teacher::teacher::LoadOptions {
                onnx_output: a.onnx_output.clone(),
            },
        )?),
        None => None,
    };
    // A policy file, loaded once; it names its environment.
    let file = a
        .policy
        .as_deref()
        .filter(|p| Path::new(p).is_file())
        .map(|p| efs_core::dataset::load_policy(Path::new(p)))
        .transpose()?;
    let policy_env = file.as_ref().map(|p| p.policy().env.clone());
    let env_id = match (&a.env, teacher.as_ref().and_then(|t| t.card()), policy_env) {
        (Some(e), _, _) => e.clone(),
        (None, Some(card), _) => card.env.id.clone(),
        (None, None, Some(e)) => e,
        (None, None, None) => {
            bail!("--env is required (the teacher or policy does not name one)")
        }
    };
    if crate::cli_gym::is_gym(&env_id) {
        let (label, r, max_steps) =
            gym_rollout(&a, &env_id, (teacher.as_ref(), file.as_ref()), precision)?;
        print_rollout(&a, &env_id, &label, &r, max_steps, precision)?;
        return Ok(());
    }
    if env::CONTINUOUS_ENV_IDS.contains(&env_id.as_str()) {
        let opts = env::EnvOptions {
            max_steps: a.max_steps,
            ..env::EnvOptions::default()
        };
        let source = env::source::native(&env_id, &opts)?;
        let teacher = teacher
            .map(|t| {
                crate::cli_teach::fit_commands(
                    t,
                    env::source::EnvSource::spec(&source),
                    a.teacher_output.teacher_output,
                )
            })
            .transpose()?;
        let (label, r, max_steps) =
            continuous_rollout(&a, &source, (teacher.as_ref(), file.as_ref()), precision)?;
        print_rollout(&a, &env_id, &label, &r, max_steps, precision)?;
        return Ok(());
    }
    let mut opts = protocol_options(&env_id, a.max_steps, "env rollout")?;
    if let Some(card) = teacher.as_ref().and_then(|t| t.card())
        && card.env.id == env_id
    {
        opts = card.env.options();
        if a.max_steps.is_some() {
            opts.max_steps = a.max_steps;
        }
    }
    let probe = make(&env_id, &opts)?;
    let id = env_id.clone();
    let o2 = opts.clone();
    let make_env = move || make(&id, &o2).expect("options checked above");
    let (label, result) = if let Some(t) = &teacher {
        t.check_env(probe.as_ref())?;
        let source = env::source::native(&env_id, &opts)?;
        (t.label().to_string(), teacher_rollout(t, &source, &a)?)
    } else {
        let name = a.policy.as_deref().unwrap_or_default();
        let builtin = match &file {
            Some(_) => None,
            None => builtin(name, &env_id, probe.n_actions(), a.seed)?,
        };
        match builtin {
            Some(_) if precision != Precision::F64 => bail!(
                "--precision {precision} is for policy files (their binary32 controller); the \
                 built-in policy `{name}` runs in f64 only"
            ),
            Some(p) => (
                name.to_string(),
                chunked(&make_env, &p, a.episodes, a.seed, a.json)?,
            ),
            None => {
                let Some(p) = &file else {
                    bail!(
                        "{name}: no such policy file, nor a built-in policy (random, zero, \
                         heuristic, const:K)"
                    );
                };
                if p.is_continuous() {
                    check_policy(name, p, &env::source::EnvSpec::of(probe.as_ref()))?;
                }
                if p.policy().env != env_id {
                    bail!("{name}: a policy for `{}`, not `{env_id}`", p.policy().env);
                }
                let policy = |o: &[f64]| match precision {
                    Precision::F64 => p.act(o),
                    Precision::F32 => p.act_f32(o),
                };
                (
                    name.to_string(),
                    chunked(&make_env, &policy, a.episodes, a.seed, a.json)?,
                )
            }
        }
    };
    print_rollout(&a, &env_id, &label, &result, probe.max_steps(), precision)?;
    Ok(())
}

/// `env rollout` in a `gym:ID` environment: the policy or teacher in lockstep through the
/// bridge. The label, the rollout and the step limit.
fn gym_rollout(
    a: &RolloutArgs,
    env_id: &str,
    (teacher, file): (
        Option<&efs_teacher::Teacher>,
        Option<&efs_core::policy::ValidPolicy>,
    ),
    precision: Precision,
) -> Result<(String, Rollout, usize)> {
    crate::cli_gym::refuse_max_steps(a.max_steps)?;
    let seeds = efs_core::efs::evaluator::SeedPlan::protocol(0);
    // A policy file or a teacher's card says how its environment was made.
    let mut gym = a.gym.clone();
    let name = a.policy.as_deref().unwrap_or_default();
    if let Some(p) = file.filter(|p| teacher.is_none() && p.policy().env == env_id) {
        crate::cli_gym::adopt(&mut gym, crate::cli_gym::Recorded::policy(p.policy()), name)?;
    }
    if let (Some(card), Some(path)) = (teacher.and_then(|t| t.card()), &a.teacher)
        && card.env.id == env_id
    {
        let origin = path.display().to_string();
        crate::cli_gym::adopt(&mut gym, crate::cli_gym::Recorded::card(card), &origin)?;
    }
    let ev = gym.evaluator(env_id, &env::EnvOptions::default(), seeds)?;
    let spec = ev.spec().clone();
    if spec.is_continuous() {
        return continuous_rollout(a, ev.source(), (teacher, file), precision);
    }
    let episodes = efs_core::efs::evaluator::Episodes::new(a.seed, a.episodes);
    let result = if let Some(t) = teacher {
        t.check_spec(&spec)?;
        // The native path's teacher episodes: stopped at the first non-finite score.
        (t.label().to_string(), teacher_rollout(t, ev.source(), a)?)
    } else {
        if let Some(p) = file {
            if p.is_continuous() {
                check_policy(name, p, &spec)?;
            }
            if p.policy().env != env_id {
                bail!("{name}: a policy for `{}`, not `{env_id}`", p.policy().env);
            }
            if p.policy().observations != spec.obs_names || p.policy().actions != spec.action_names
            {
                bail!(
                    "{name}: the policy observes ({}) and acts ({}), {env_id} observes ({}) and \
                     acts ({})",
                    p.policy().observations.join(", "),
                    p.policy().actions.join(", "),
                    spec.obs_names.join(", "),
                    spec.action_names.join(", ")
                );
            }
            let act = |o: &[f64]| match precision {
                Precision::F64 => p.act(o),
                Precision::F32 => p.act_f32(o),
            };
            (name.to_string(), ev.rollout(&act, episodes)?)
        } else {
            let Some(p) = builtin(name, env_id, spec.n_actions(), a.seed)? else {
                bail!("{name}: no such policy file, nor a built-in policy (random, zero, const:K)");
            };
            if precision != Precision::F64 {
                bail!("--precision {precision} is for policy files (their binary32 controller)");
            }
            (name.to_string(), ev.rollout(&*p, episodes)?)
        }
    };
    Ok((result.0, result.1, spec.max_steps))
}

/// Prints `env rollout`'s result.
fn print_rollout(
    a: &RolloutArgs,
    env_id: &str,
    label: &str,
    r: &Rollout,
    max_steps: usize,
    precision: Precision,
) -> anyhow::Result<()> {
    if a.json {
        let v = serde_json::json!({
            "env": env_id,
            "policy": label,
            "episodes": r.episodes(),
            "seed": a.seed,
            "precision": precision.name(),
            "max_steps": max_steps,
            "mean": r.mean_return(),
            "std": r.std_return(),
            "min": r.min_return(),
            "max": r.max_return(),
            "mean_length": r.mean_length(),
        });
        outln!("{v}");
    } else {
        // The default precision leaves the line as it always was.
        let label = match precision {
            Precision::F64 => label.to_string(),
            p => format!("{label} in {p}"),
        };
        outln!(
            "{env_id} ({} steps max), {label}, {} episodes from seed {}:",
            max_steps,
            r.episodes(),
            a.seed
        );
        outln!(
            "  return mean {:.3}  std {:.3}  min {}  max {}  (mean length {:.1})",
            r.mean_return(),
            r.std_return(),
            r.min_return(),
            r.max_return(),
            r.mean_length()
        );
    }
    Ok(())
}

/// The teacher's episodes of `env rollout`, stopped at the first non-finite score (see
/// [`teacher_episodes`]).
fn teacher_rollout(
    t: &efs_teacher::Teacher,
    source: &dyn env::source::EnvSource,
    a: &RolloutArgs,
) -> Result<Rollout> {
    let pb = bar(a.episodes as u64, "episodes");
    if a.json {
        pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let episodes = teacher_episodes(t, source, (a.episodes, a.seed), false, &pb);
    pb.finish_and_clear();
    let episodes = episodes?;
    Ok(Rollout {
        seed: a.seed,
        returns: episodes.iter().map(|e| e.ret).collect(),
        lengths: episodes.iter().map(|e| e.len).collect(),
    })
}

fn check(id: &str, path: &Path) -> Result<()> {
    if !env::ENV_IDS.contains(&id) {
        bail!(
            "unknown environment `{id}` (known: {})",
            env::ENV_IDS.join(", ")
        );
    }
    let exact = if id == env::ib::ID {
        let report = env::ib::reference::replay(path)?;
        print_header()?;
        for c in &report.columns {
            outln!(
                "{:<30} {:>9} {:>9} {:>12.3e} {:>12.3e}  exact",
                c.column,
                report.rows_compared,
                c.differing,
                c.max_abs,
                c.max_rel
            );
        }
        outln!("\n{report}");
        report.is_exact()
    } else {
        let report = if env::CONTINUOUS_ENV_IDS.contains(&id) {
            env::reference::replay_continuous(path)?
        } else {
            env::reference::replay_classic(path)?
        };
        if report.env_id != id {
            bail!(
                "{}: this is a {} trajectory, not {id}",
                path.display(),
                report.env_id
            );
        }
        print_header()?;
        for pass in &report.passes {
            for c in &pass.columns {
                let name = format!("{}:{}", pass.pass, c.column);
                outln!(
                    "{:<30} {:>9} {:>9} {:>12.3e} {:>12.3e}  exact",
                    name,
                    c.compared,
                    c.mismatches,
                    c.max_abs_dev,
                    c.max_rel_dev
                );
            }
        }
        outln!("\n{report}");
        report.is_exact()
    };
    if !exact {
        bail!(
            "{}: the replay deviates from the reference (see above)",
            path.display()
        );
    }
    outln!("OK: every value matches bit for bit");
    Ok(())
}

fn print_header() -> anyhow::Result<()> {
    outln!(
        "{:<30} {:>9} {:>9} {:>12} {:>12}  tolerance",
        "column",
        "values",
        "differing",
        "max abs",
        "max rel"
    );
    Ok(())
}
