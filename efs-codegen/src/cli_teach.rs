//! `teach`, `collect` and `dataset check`: training teachers and recording their behaviour.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context as _, Result, bail};
use clap::{Args, Subcommand};
use efs_core::dataset::{ActionMap, Dataset, read_dataset};
use efs_core::env::rollout::STOP;
use efs_core::env::source::{EnvSource, EnvSpec};
use efs_core::env::{EnvOptions, make};
use efs_teacher::Teacher;
use efs_teacher::train::{Algorithm, Progress, defaults, defaults_for, teach, teach_on};
use indicatif::{ProgressBar, ProgressStyle};
use std::sync::Mutex;

/// Arguments of `teach`.
#[derive(Debug, Args)]
pub struct TeachArgs {
    /// The environment: cartpole, acrobot, mountaincar, industrial-benchmark, pendulum or
    /// mountaincar-continuous (TD3), or `gym:ID` (trained through the bridge: a native port's
    /// twin with the port's settings, any other with generic double-DQN settings, see the
    /// card).
    #[arg(long)]
    pub env: String,
    /// The seed every random choice flows from.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Environment steps to train for (default: the environment's setting, see the card).
    #[arg(long)]
    pub steps: Option<u64>,
    /// The algorithm: `dqn`, `reinforce` or `td3` (default: the environment's; Acrobot has
    /// both of the first two, the continuous-action environments train with `td3`).
    #[arg(long)]
    pub algorithm: Option<String>,
    /// Hidden layer widths, e.g. `64,64` (default: the environment's setting).
    #[arg(long, value_delimiter = ',')]
    pub hidden: Option<Vec<usize>>,
    /// Greedy evaluation episodes for the card (seeds 0..N, disjoint from training).
    #[arg(long, default_value_t = 100)]
    pub eval_episodes: usize,
    /// Output directory (default: `generated/teachers/<env>`, `gym:A/B-v0` as `gym-A-B-v0`).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// The options of a `gym:ID` environment.
    #[command(flatten)]
    pub gym: crate::cli_gym::GymArgs,
}

/// The training settings and, for `gym:ID`, the started workers and the command-line words
/// that made them.
fn teach_setup(
    a: &TeachArgs,
) -> Result<(
    efs_teacher::train::TrainSpec,
    Option<efs_core::env::gym::GymEnvs>,
    String,
)> {
    if !crate::cli_gym::is_gym(&a.env) {
        // Continuous actions train with TD3: only an unknown id is refused here.
        if !efs_core::env::ENV_IDS.contains(&a.env.as_str()) {
            return Err(efs_core::env::EnvError::UnknownEnv(a.env.clone()).into());
        }
        return Ok((
            defaults_for(&a.env, a.algorithm.as_deref())?,
            None,
            String::new(),
        ));
    }
    let envs = a.gym.start(&a.env)?;
    let made = efs_core::policy::GymMake {
        kwargs: envs.options().kwargs.clone(),
        imports: envs.options().imports.clone(),
        gymnasium: envs.handshake().gymnasium.clone(),
    };
    let spec = efs_teacher::train::gym_defaults(envs.spec(), made, a.algorithm.as_deref())?;
    let mut words = String::new();
    if let Some(k) = &a.gym.env_kwargs {
        words.push_str(&format!(" --env-kwargs '{k}'"));
    }
    for i in &a.gym.imports {
        words.push_str(&format!(" --import {i}"));
    }
    for (flag, v) in [
        ("--obs-names", &a.gym.obs_names),
        ("--action-names", &a.gym.action_names),
    ] {
        if let Some(v) = v {
            words.push_str(&format!(" {flag} {v}"));
        }
    }
    Ok((spec, Some(envs), words))
}

/// Builds a progress bar with the style every long command uses.
pub fn bar(len: u64, unit: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    let style = ProgressStyle::with_template(&format!(
        "{{elapsed_precise}} [{{bar:30}}] {{pos}}/{{len}} {unit} {{msg}}"
    ))
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ");
    pb.set_style(style);
    pb.enable_steady_tick(Duration::from_millis(500));
    pb
}

/// `efs-codegen teach`.
pub fn run_teach(a: TeachArgs) -> Result<()> {
    let (mut spec, envs, gym_words) = teach_setup(&a)?;
    let mut command = format!(
        "efs-codegen teach --env {}{gym_words} --seed {}",
        a.env, a.seed
    );
    if let Some(alg) = &a.algorithm {
        command.push_str(&format!(" --algorithm {alg}"));
    }
    if let Some(steps) = a.steps {
        spec.algorithm.set_steps(steps);
        command.push_str(&format!(" --steps {steps}"));
    }
    if let Some(h) = &a.hidden {
        spec.algorithm.set_hidden(h.clone());
        let h: Vec<String> = h.iter().map(|x| x.to_string()).collect();
        command.push_str(&format!(" --hidden {}", h.join(",")));
    }
    if a.eval_episodes != 100 {
        command.push_str(&format!(" --eval-episodes {}", a.eval_episodes));
    }
    let out = a.output.clone().unwrap_or_else(|| {
        PathBuf::from("generated/teachers").join(crate::cli_gym::dir_name(&a.env))
    });
    command.push_str(&format!(" -o {}", out.display()));
    let threads = efs_teacher::train::thread_count();
    if threads != 1 {
        errln!(
            "note: training with {threads} threads; the shipped teachers were trained with RAYON_NUM_THREADS=1"
        );
    }
    let command = format!("RAYON_NUM_THREADS={threads} {command}");
    let pb = bar(spec.algorithm.steps(), "steps");
    // Without a terminal (nohup, CI) the bar is hidden: log a line every 5% instead.
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let mut logged = 0;
    let mut report = |p: &Progress| {
        let mut msg = format!(
            "episodes {}  recent return {:.1}",
            p.episodes, p.recent_mean
        );
        // TD3 keeps its last actor: it has no validation to report.
        if !matches!(spec.algorithm, Algorithm::Td3(_)) {
            msg.push_str(&format!("  best validation {:.1}", p.best_validation));
        }
        if !tty && (p.step * 20 / p.total.max(1) > logged || p.step == p.total) {
            logged = p.step * 20 / p.total.max(1);
            errln!("step {}/{}  {msg}", p.step, p.total);
        }
        pb.set_length(p.total);
        pb.set_position(p.step);
        pb.set_message(msg);
    };
    let (mlp, mut card) = match &envs {
        Some(envs) => teach_on(&spec, envs, a.seed, a.eval_episodes, &command, &mut report)?,
        None => teach(&spec, a.seed, a.eval_episodes, &command, &mut report)?,
    };
    pb.finish_and_clear();
    efs_teacher::teacher::save_teacher(&out, &mlp, &mut card)
        .with_context(|| format!("saving the teacher into {}", out.display()))?;
    if let (Some(e), Some(t)) = (&card.evaluation, &card.training) {
        outln!(
            "{}: {} over {} steps in {:.1} s; greedy return over {} episodes: mean {:.3}, std {:.3}, min {}, max {}",
            card.env.id,
            t.algorithm,
            t.steps,
            t.wall_time_s,
            e.episodes,
            e.mean,
            e.std,
            e.min,
            e.max
        );
    }
    outln!("wrote {}", out.display());
    Ok(())
}

/// The environment options of the evaluation protocol (the shipped teachers' settings:
/// CartPole to 1001 steps, the Industrial Benchmark at p = 50 with reward −cost/100),
/// with an optional step limit; `command` names the command for [`check_env_id`].
pub fn protocol_options(env: &str, max_steps: Option<usize>, command: &str) -> Result<EnvOptions> {
    check_env_id(env, command)?;
    let mut o = defaults(env)?.env.options();
    if max_steps.is_some() {
        o.max_steps = max_steps;
    }
    Ok(o)
}

/// Refuses an environment id no environment has, naming the known ones (the same message
/// from every command), and an environment with continuous actions, which `command` (the
/// subcommand's name, `derive`, `dataset check`, ...) does not run yet (issue 26).
pub fn check_env_id(id: &str, command: &str) -> Result<()> {
    if efs_core::env::ENV_IDS.contains(&id) {
        refuse_continuous(id, command)
    } else {
        Err(efs_core::env::EnvError::UnknownEnv(id.to_owned()).into())
    }
}

/// Refuses the native environment `id` if its actions are continuous: `command` takes
/// discrete actions only, for now (`env rollout` and `env check` run continuous ones).
pub fn refuse_continuous(id: &str, command: &str) -> Result<()> {
    let Ok(env) = make(id, &EnvOptions::default()) else {
        return Ok(());
    };
    if env.is_continuous() {
        bail!(
            "`{id}` has continuous actions ({}): continuous actions are not supported by \
             `{command}` yet (`env rollout` and `env check` run it)",
            env.action_names().join(", ")
        );
    }
    Ok(())
}

/// Parses `--action-map` for an environment with `n_actions` actions.
pub fn parse_action_map(text: Option<&str>, n_actions: usize) -> Result<Option<ActionMap>> {
    text.map(|t| ActionMap::parse(t, n_actions).map_err(anyhow::Error::msg))
        .transpose()
        .context("--action-map")
}

/// `--teacher-output`: how a teacher without a card (a bare ONNX model) turns its outputs
/// into commands on a continuous-action environment. Commands flatten it beside
/// `--teacher` and pass it to [`load_teacher_with`] or [`load_any_teacher_with`].
#[derive(Debug, Clone, Default, Args)]
pub struct TeacherOutputArgs {
    /// How a teacher without a card (a bare .onnx model) makes commands on a
    /// continuous-action environment: `unit-scaled` (its output is in [-1, 1], mapped onto
    /// the bounds as Stable-Baselines3 exports a TD3/SAC actor; the default), `tanh-scaled`
    /// (tanh of the output, mapped onto the bounds) or `clipped` (the output is the
    /// command). Every command is clipped to the bounds. A card says it in `commands`.
    #[arg(long, value_name = "MAP")]
    pub teacher_output: Option<efs_teacher::card::CommandOutput>,
}

/// Loads a teacher and checks it against the environment (the errors name the file);
/// `onnx_output` is `--onnx-output`, the ONNX output holding the scores. On a
/// continuous-action environment a teacher without a card makes commands as Stable-Baselines3
/// exports them (`unit_scaled`; see [`load_teacher_with`]).
pub fn load_teacher(
    path: &std::path::Path,
    env: &EnvSpec,
    onnx_output: Option<&str>,
) -> Result<Teacher> {
    load_teacher_with(path, env, onnx_output, None)
}

/// [`load_teacher`] with `--teacher-output` (`teacher_output`): how a teacher without a
/// card makes commands on a continuous-action environment (default `unit_scaled`). A card's
/// `commands` decide for a teacher with one, and a different `teacher_output` is an error;
/// so is `teacher_output` on a discrete environment.
pub fn load_teacher_with(
    path: &std::path::Path,
    env: &EnvSpec,
    onnx_output: Option<&str>,
    teacher_output: Option<efs_teacher::card::CommandOutput>,
) -> Result<Teacher> {
    let options = efs_teacher::teacher::LoadOptions {
        onnx_output: onnx_output.map(str::to_owned),
    };
    let t = fit_commands(Teacher::load_with(path, &options)?, env, teacher_output)?;
    t.check_spec(env)?;
    Ok(t)
}

/// A teacher without a card made continuous for the continuous environment `env`: its
/// outputs become commands as `teacher_output` says (default `unit_scaled`), with `env`'s
/// bounds. Other teachers are returned as they are, after checking that `teacher_output`
/// (if given) agrees with them.
pub fn fit_commands(
    t: Teacher,
    env: &EnvSpec,
    teacher_output: Option<efs_teacher::card::CommandOutput>,
) -> Result<Teacher> {
    let Some(bounds) = &env.action_bounds else {
        if let Some(o) = teacher_output {
            bail!(
                "--teacher-output {o}: `{}` has discrete actions; the option is for \
                 continuous ones",
                env.id
            );
        }
        return Ok(t);
    };
    if t.card().is_some() || t.is_continuous() {
        if let Some(o) = teacher_output
            && t.command_output() != Some(o)
        {
            bail!(
                "--teacher-output {o}: {} has a card, whose `commands` say how its outputs \
                 become commands ({})",
                t.label(),
                t.command_output()
                    .map_or("none: it gives scores".to_owned(), |c| c.to_string())
            );
        }
        return Ok(t);
    }
    let commands = efs_teacher::card::CardCommands {
        output: teacher_output.unwrap_or(efs_teacher::card::CommandOutput::UnitScaled),
        bounds: bounds.iter().map(|&b| b.into()).collect(),
    };
    Ok(t.with_commands(commands)?)
}

/// The teacher `--teacher` names for `env`: `python:MODULE:CALLABLE` (run by bridge workers
/// that import what `gym` imports), else a file or directory as [`load_teacher`] reads it;
/// `teacher_output` is `--teacher-output` (see [`load_teacher_with`]).
pub fn load_any_teacher_with(
    teacher: &str,
    env: &EnvSpec,
    gym: &crate::cli_gym::GymArgs,
    onnx_output: Option<&str>,
    teacher_output: Option<efs_teacher::card::CommandOutput>,
) -> Result<Teacher> {
    if !teacher.starts_with(crate::cli_gym::PYTHON_TEACHER) {
        return load_teacher_with(Path::new(teacher), env, onnx_output, teacher_output);
    }
    let t = crate::cli_gym::python_teacher(teacher, &env.id, gym)?;
    let t = fit_commands(t, env, teacher_output)?;
    t.check_spec(env)?;
    Ok(t)
}

/// The teacher of `env` when none is given: `generated/teachers/<env>/` in the current
/// directory if it exists (where `teach` writes by default), else the shipped teacher
/// compiled into the binary ([`efs_teacher::shipped`]), labelled as its files on disk;
/// `onnx_output` as for [`load_teacher`]. A native port's twin (`gym:CartPole-v1`) without
/// a teacher of its own takes the port's.
pub fn default_teacher(env: &EnvSpec, onnx_output: Option<&str>) -> Result<Teacher> {
    let dir = efs_teacher::shipped::dir(&env.id);
    if dir.is_dir() {
        return load_teacher(&dir, env, onnx_output);
    }
    if let Some(native) = efs_core::env::gym::native_twin(&env.id)
        && efs_teacher::shipped::load(&env.id).is_none()
    {
        let port = EnvSpec {
            id: native.to_string(),
            ..env.clone()
        };
        return default_teacher(&port, onnx_output).and_then(|t| {
            t.check_spec(env)?;
            Ok(t)
        });
    }
    if let Some(name) = onnx_output {
        bail!(
            "--onnx-output {name}: the built-in teacher of `{}` is not an ONNX model (pass \
             --teacher with your model)",
            env.id
        );
    }
    let Some(t) = efs_teacher::shipped::load(&env.id) else {
        bail!(
            "{}: no such directory, and no teacher for `{}` is built in (pass --teacher)",
            dir.display(),
            env.id
        );
    };
    let t = t?;
    t.check_spec(env)?;
    Ok(t)
}

/// The teacher of `env` in the directory of teachers `dir`, `<dir>/<env>/` (`reproduce
/// --teachers`); when `dir` is the default [`efs_teacher::shipped::DIR`], as
/// [`default_teacher`] finds it (the built-in teacher if there is no such directory).
pub fn teacher_in(dir: &std::path::Path, env: &EnvSpec) -> Result<Teacher> {
    if dir == std::path::Path::new(efs_teacher::shipped::DIR) {
        return default_teacher(env, None);
    }
    let (id, dir) = (env.id.as_str(), dir.join(&env.id));
    if !dir.join("teacher.json").exists() {
        bail!(
            "no teacher for {id}: {} is missing (train one with `efs-codegen teach --env {id} -o {}`)",
            dir.join("teacher.json").display(),
            dir.display()
        );
    }
    load_teacher(&dir, env, None)
}

#[cfg(test)]
mod teacher_loading_tests {
    use super::*;
    use efs_teacher::card::CommandOutput;

    fn spec(id: &str) -> EnvSpec {
        EnvSpec::of(make(id, &EnvOptions::default()).unwrap().as_ref())
    }

    /// The onnx fixture of a Stable-Baselines3 actor (tests/in/onnx/sb3).
    fn sb3_onnx() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/in/onnx/sb3/td3_pendulum.onnx")
    }

    #[test]
    fn the_continuous_teachers_are_found_and_loaded() {
        for id in ["pendulum", "mountaincar-continuous"] {
            let t = default_teacher(&spec(id), None).unwrap();
            assert!(t.is_continuous(), "{id}");
            assert_eq!(t.command_output(), Some(CommandOutput::TanhScaled));
            let t = teacher_in(Path::new(efs_teacher::shipped::DIR), &spec(id)).unwrap();
            assert!(t.is_continuous(), "{id}");
        }
        // A bare ONNX model on a continuous environment: unit_scaled unless told otherwise.
        let env = spec("pendulum");
        let t = load_teacher(&sb3_onnx(), &env, None).unwrap();
        assert_eq!(t.command_output(), Some(CommandOutput::UnitScaled));
        let clipped = Some(CommandOutput::Clipped);
        let t = load_teacher_with(&sb3_onnx(), &env, None, clipped).unwrap();
        assert_eq!(t.command_output(), clipped);
        // A card decides; the option on a discrete environment is refused.
        let e = load_any_teacher_with(
            "../generated/teachers/pendulum",
            &env,
            &crate::cli_gym::GymArgs::default(),
            None,
            clipped,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("has a card, whose `commands`"), "{e}");
        let e = load_teacher_with(&sb3_onnx(), &spec("cartpole"), None, clipped)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`cartpole` has discrete actions"), "{e}");
    }
}

/// Arguments of `collect`.
#[derive(Debug, Args)]
pub struct CollectArgs {
    /// The environment.
    #[arg(long)]
    pub env: String,
    /// The teacher: a directory with teacher.json (or only model.onnx), a card, a
    /// .safetensors file, an .onnx model, or (with `--env gym:ID`) `python:MODULE:CALLABLE`,
    /// a function from an (m, obs) array of observations to (m, actions) scores.
    #[arg(long)]
    pub teacher: PathBuf,
    /// The ONNX output holding the scores, for a model with several float outputs (default:
    /// the only float output; a ZipMap output is read through its float input).
    #[arg(long, value_name = "NAME")]
    pub onnx_output: Option<String>,
    /// How a card-less teacher's outputs become commands, for continuous actions.
    #[command(flatten)]
    pub teacher_output: TeacherOutputArgs,
    /// Episodes to record.
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Episode i is reset with seed S + i. The default keeps clear of the evaluation seeds
    /// 0..99.
    #[arg(long, default_value_t = 10_000)]
    pub seed: u64,
    /// Step limit (default: the evaluation protocol's, e.g. 1001 for CartPole).
    #[arg(long)]
    pub max_steps: Option<usize>,
    /// The dataset to write (CSV, written atomically).
    #[arg(long, short)]
    pub output: PathBuf,
    /// The options of a `gym:ID` environment.
    #[command(flatten)]
    pub gym: crate::cli_gym::GymArgs,
}

/// One greedy episode of a teacher: its return, its length and, when recorded, its steps.
pub struct TeacherEpisode {
    /// The undiscounted return.
    pub ret: f64,
    /// The number of steps.
    pub len: usize,
    /// Every step, when asked for.
    pub steps: Option<Dataset>,
}

/// Runs the teacher greedily for `episodes` episodes of `source` (episode i reset with seed
/// S + i), recording every step when `record` is set. The episodes run in lockstep
/// ([`efs_core::env::rollout::rollout_indexed`]), one batched forward pass per step; each
/// episode is what it is run alone.
///
/// A NaN or infinite score stops its episode at once; the error is that of the first
/// failing episode in episode order (so it does not depend on the thread count) and names
/// the teacher, the episode, its seed, the step, the observation and the scores.
///
/// An environment with continuous actions takes the commands of a continuous teacher
/// instead ([`command_episodes`]).
pub fn teacher_episodes(
    teacher: &Teacher,
    source: &dyn EnvSource,
    (episodes, seed): (usize, u64),
    record: bool,
    pb: &ProgressBar,
) -> Result<Vec<TeacherEpisode>> {
    let spec = source.spec();
    check_teacher_kind(teacher, spec)?;
    if spec.is_continuous() {
        return command_episodes(teacher, source, (episodes, seed), record, pb);
    }
    let dim = spec.obs_dim();
    let runs: Vec<Mutex<Run>> = (0..episodes)
        .map(|_| {
            Mutex::new(Run {
                steps: record.then(|| Dataset::new(&spec.obs_refs(), &spec.action_refs(), true)),
                len: 0,
                failure: None,
            })
        })
        .collect();
    let lock = |e: usize| runs[e].lock().unwrap_or_else(|p| p.into_inner());
    // Chunks of episodes, so that the bar moves; episode i is seed + i whatever the chunk.
    let chunk = (rayon::current_num_threads() * efs_core::env::rollout::MAX_BATCH).max(1);
    let mut out = Vec::with_capacity(episodes);
    let mut first = 0;
    while first < episodes {
        let n = chunk.min(episodes - first);
        let act = |index: &[usize], obs: &[f64], actions: &mut [usize]| {
            let m = actions.len();
            let scores = match teacher.scores_rows(obs, m) {
                Ok(s) => s,
                Err(err) => {
                    let e = first + index[0];
                    let mut r = lock(e);
                    let len = r.len;
                    r.failure = Some(at_step(err, e, seed.wrapping_add(e as u64), len));
                    actions.fill(STOP);
                    return;
                }
            };
            let k = scores.len() / m.max(1);
            for (r, (&i, o)) in index.iter().zip(obs.chunks_exact(dim.max(1))).enumerate() {
                let e = first + i;
                let s = &scores[r * k..(r + 1) * k];
                let mut run = lock(e);
                if let Err(err) = teacher.check_scores(o, s) {
                    let len = run.len;
                    run.failure = Some(at_step(err, e, seed.wrapping_add(e as u64), len));
                    actions[r] = STOP;
                    continue;
                }
                let wide: Vec<f64> = s.iter().map(|&v| f64::from(v)).collect();
                actions[r] = efs_core::ops::argmax(&wide);
                let len = run.len as u32;
                if let Some(ds) = &mut run.steps {
                    ds.push(e as u32, len, o, actions[r] as u32, Some(s));
                }
                run.len += 1;
            }
        };
        let batch = source.batch_size(n);
        let rolled = efs_core::env::rollout::rollout_indexed(
            source,
            &act,
            n,
            seed.wrapping_add(first as u64),
            batch,
        );
        match rolled {
            Ok(r) => {
                for (i, (ret, len)) in r.returns.into_iter().zip(r.lengths).enumerate() {
                    let steps = lock(first + i).steps.take();
                    out.push(TeacherEpisode { ret, len, steps });
                }
            }
            Err(e) => {
                // The first failing episode in order: a teacher's failure, else the
                // environment's error.
                for i in first..first + n {
                    if let Some(f) = lock(i).failure.take() {
                        return Err(f);
                    }
                }
                return Err(e.into());
            }
        }
        first += n;
        pb.set_position(first as u64);
    }
    Ok(out)
}

/// Refuses a discrete teacher for an environment with continuous actions and the converse.
fn check_teacher_kind(teacher: &Teacher, spec: &EnvSpec) -> Result<()> {
    match (spec.is_continuous(), teacher.is_continuous()) {
        (true, false) => bail!(
            "{}: gives one score per action (discrete actions), but `{}` has continuous \
             actions ({}): it needs a teacher that gives commands",
            teacher.label(),
            spec.id,
            spec.action_names.join(", ")
        ),
        (false, true) => bail!(
            "{}: gives commands (continuous actions), but `{}` has discrete actions ({})",
            teacher.label(),
            spec.id,
            spec.action_names.join(", ")
        ),
        _ => Ok(()),
    }
}

/// [`teacher_episodes`] for continuous actions: the teacher's commands, one
/// [`Teacher::commands_rows`] call per step for the episodes still running, in lockstep
/// ([`efs_core::env::rollout::rollout_commands_indexed`]); each episode is what it is run
/// alone, and a recorded step holds the command as the teacher gives it.
///
/// A teacher's failure (a NaN or infinite output, ...) ends its episode's recording and
/// gives it the bounds' midpoint from then on (a rollout of commands cannot stop an
/// episode early); the error is that of the first failing episode in episode order, with
/// its seed and step.
pub fn command_episodes(
    teacher: &Teacher,
    source: &dyn EnvSource,
    (episodes, seed): (usize, u64),
    record: bool,
    pb: &ProgressBar,
) -> Result<Vec<TeacherEpisode>> {
    let spec = source.spec();
    let (dim, width) = (spec.obs_dim(), spec.action_dim());
    let idle: Vec<f64> = efs_core::dataset::env_bounds(spec)
        .unwrap_or_default()
        .iter()
        .map(|b| b.midpoint())
        .collect();
    let runs: Vec<Mutex<Run>> = (0..episodes)
        .map(|_| {
            Mutex::new(Run {
                steps: record
                    .then(|| Dataset::new_continuous(&spec.obs_refs(), &spec.action_refs())),
                len: 0,
                failure: None,
            })
        })
        .collect();
    let lock = |e: usize| runs[e].lock().unwrap_or_else(|p| p.into_inner());
    let chunk = (rayon::current_num_threads() * efs_core::env::rollout::MAX_BATCH).max(1);
    let mut out = Vec::with_capacity(episodes);
    let mut first = 0;
    while first < episodes {
        let n = chunk.min(episodes - first);
        let act = |index: &[usize], obs: &[f64], commands: &mut [f64]| {
            let rows = row_commands(teacher, obs, index.len(), width);
            for (r, ((&i, o), got)) in index
                .iter()
                .zip(obs.chunks_exact(dim.max(1)))
                .zip(rows)
                .enumerate()
            {
                let e = first + i;
                let slot = &mut commands[r * width..(r + 1) * width];
                let mut run = lock(e);
                match got {
                    Ok(c) if run.failure.is_none() => {
                        slot.copy_from_slice(&c);
                        let len = run.len as u32;
                        if let Some(ds) = &mut run.steps {
                            ds.push_command(e as u32, len, o, &c);
                        }
                        run.len += 1;
                    }
                    Ok(_) => slot.copy_from_slice(&idle),
                    Err(err) => {
                        if run.failure.is_none() {
                            let len = run.len;
                            let failure = command_at_step(err, e, seed.wrapping_add(e as u64), len);
                            run.failure = Some(failure);
                        }
                        slot.copy_from_slice(&idle);
                    }
                }
            }
        };
        let rolled = efs_core::env::rollout::rollout_commands_indexed(
            source,
            &act,
            n,
            seed.wrapping_add(first as u64),
            source.batch_size(n),
        );
        // The first failing episode in order: a teacher's failure, else the environment's
        // error.
        for i in first..first + n {
            if let Some(f) = lock(i).failure.take() {
                return Err(f);
            }
        }
        let r = rolled?;
        for (i, (ret, len)) in r.returns.into_iter().zip(r.lengths).enumerate() {
            let steps = lock(first + i).steps.take();
            out.push(TeacherEpisode { ret, len, steps });
        }
        first += n;
        pb.set_position(first as u64);
    }
    Ok(out)
}

/// The state of one episode of [`command_episodes`].
struct Run {
    steps: Option<Dataset>,
    len: usize,
    failure: Option<anyhow::Error>,
}

/// The teacher's command for each of the `m` rows of `obs`, `width` values each: one
/// batched [`Teacher::commands_rows`] call, and only when it fails, one call per row to
/// tell the rows that fail from the others (a row's command is the same either way).
fn row_commands(
    teacher: &Teacher,
    obs: &[f64],
    m: usize,
    width: usize,
) -> Vec<Result<Vec<f64>, efs_teacher::TeacherError>> {
    match teacher.commands_rows(obs, m) {
        Ok(all) if all.len() == m * width => all
            .chunks_exact(width.max(1))
            .map(|c| Ok(c.to_vec()))
            .collect(),
        Ok(all) => {
            let message = format!(
                "{}: gave {} command values for {m} observations of a {width}-value command",
                teacher.label(),
                all.len()
            );
            (0..m)
                .map(|_| Err(efs_teacher::TeacherError::Shape(message.clone())))
                .collect()
        }
        Err(_) => obs
            .chunks_exact((obs.len() / m.max(1)).max(1))
            .map(|o| teacher.commands(o))
            .collect(),
    }
}

/// A teacher's error at a step, with the episode and step in the message (a non-finite
/// score reads `TEACHER: episode E (seed S), step K: the scores ... for the observation ...`).
fn at_step(e: efs_teacher::TeacherError, episode: usize, seed: u64, step: usize) -> anyhow::Error {
    match e {
        efs_teacher::TeacherError::NonFinite {
            teacher,
            obs,
            scores,
        } => anyhow::anyhow!(
            "{teacher}: episode {episode} (seed {seed}), step {step}: the scores {scores:?} \
             for the observation {obs:?} are not all finite (a teacher must give every action \
             a finite score)"
        ),
        e => anyhow::Error::new(e).context(format!("episode {episode} (seed {seed}), step {step}")),
    }
}

/// [`at_step`] for a continuous teacher: a non-finite output reads `TEACHER: episode E (seed
/// S), step K: the outputs ... for the observation ... are not all finite`.
fn command_at_step(
    e: efs_teacher::TeacherError,
    episode: usize,
    seed: u64,
    step: usize,
) -> anyhow::Error {
    match e {
        efs_teacher::TeacherError::NonFinite {
            teacher,
            obs,
            scores,
        } => anyhow::anyhow!(
            "{teacher}: episode {episode} (seed {seed}), step {step}: the outputs {scores:?} \
             for the observation {obs:?} are not all finite (a teacher must give a finite \
             command)"
        ),
        e => at_step(e, episode, seed, step),
    }
}

/// Runs the teacher greedily for `episodes` episodes and records every step (see
/// [`teacher_episodes`]): for discrete actions, the actions and the teacher's scores; for
/// continuous actions (a continuous teacher), the commands ([`Dataset::new_continuous`]).
pub fn collect(
    teacher: &Teacher,
    source: &dyn EnvSource,
    episodes: usize,
    seed: u64,
    pb: &ProgressBar,
) -> Result<Dataset> {
    let parts = teacher_episodes(teacher, source, (episodes, seed), true, pb)?;
    let spec = source.spec();
    let mut all = if spec.is_continuous() {
        Dataset::new_continuous(&spec.obs_refs(), &spec.action_refs())
    } else {
        Dataset::new(&spec.obs_refs(), &spec.action_refs(), true)
    };
    for part in parts.into_iter().filter_map(|e| e.steps) {
        all.episodes.extend(part.episodes);
        all.steps.extend(part.steps);
        all.obs.extend(part.obs);
        all.actions.extend(part.actions);
        if let (Some(a), Some(p)) = (&mut all.scores, part.scores) {
            a.extend(p);
        }
        if let (Some(a), Some(p)) = (&mut all.commands, part.commands) {
            a.extend(p);
        }
    }
    Ok(all)
}

/// `efs-codegen collect`.
pub fn run_collect(a: CollectArgs) -> Result<()> {
    if a.episodes == 0 {
        bail!(
            "--episodes must be at least 1 (a dataset without rows is refused by `dataset check`)"
        );
    }
    let source: Box<dyn EnvSource> = if crate::cli_gym::is_gym(&a.env) {
        crate::cli_gym::refuse_max_steps(a.max_steps)?;
        Box::new(a.gym.start(&a.env)?)
    } else if make(&a.env, &EnvOptions::default()).is_ok_and(|e| e.is_continuous()) {
        // No evaluation protocol for continuous actions yet: the environment's own limit.
        let opts = EnvOptions {
            max_steps: a.max_steps,
            ..EnvOptions::default()
        };
        Box::new(efs_core::env::source::native(&a.env, &opts)?)
    } else {
        let opts = protocol_options(&a.env, a.max_steps, "collect")?;
        Box::new(efs_core::env::source::native(&a.env, &opts)?)
    };
    let spec = source.spec().clone();
    let teacher = load_any_teacher_with(
        &a.teacher.to_string_lossy(),
        &spec,
        &a.gym,
        a.onnx_output.as_deref(),
        a.teacher_output.teacher_output,
    )?;
    let pb = bar(a.episodes as u64, "episodes");
    let ds = collect(&teacher, source.as_ref(), a.episodes, a.seed, &pb);
    pb.finish_and_clear();
    let ds = ds?;
    // What `dataset check` reads must be what is written: the file's text is read back as
    // `dataset check` reads it before it is written.
    let csv = ds.to_csv();
    let origin = a.output.display().to_string();
    let (obs, actions) = (spec.obs_refs(), spec.action_refs());
    match efs_core::dataset::env_bounds(&spec) {
        Some(b) => {
            efs_core::dataset::parse_continuous_dataset(csv.as_bytes(), &origin, &obs, &actions, &b)
        }
        None => efs_core::dataset::parse_dataset(csv.as_bytes(), &origin, &obs, &actions, None),
    }
    .map_err(|e| {
        anyhow::anyhow!(
            "{e} (the recorded data would not pass `dataset check`; nothing was written)"
        )
    })?;
    efs_core::dataset::write_atomic(&a.output, csv.as_bytes())
        .with_context(|| format!("{}: cannot write", a.output.display()))?;
    outln!(
        "wrote {}: {} rows from {} episodes of {} (seeds {}..{}), sha256 {}",
        a.output.display(),
        ds.len(),
        ds.n_episodes(),
        a.env,
        a.seed,
        a.seed.wrapping_add(a.episodes as u64),
        ds.digest()
    );
    Ok(())
}

/// `efs-codegen dataset ...`.
#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Read and check a behaviour dataset or a log of your own, and summarise it.
    ///
    /// The observation columns (named as the environment names them) and an `action` column
    /// are required; `episode`, `step` and `score_<action>` columns are optional. For
    /// continuous actions, a command column per action name (each value within the
    /// environment's or policy's bounds) replaces `action` and the scores. Problems are
    /// reported with the file line and column.
    Check {
        /// The environment the data is from (`gym:ID` starts its workers once to learn its
        /// names). Default: the environment of `--policy`.
        #[arg(long, required_unless_present = "policy")]
        env: Option<String>,
        /// A policy file whose observations and actions the data must have: a `gym:ID`
        /// policy's data is checked without starting Python.
        #[arg(long, value_name = "FILE")]
        policy: Option<PathBuf>,
        /// The CSV file.
        #[arg(long)]
        data: PathBuf,
        /// Translate the log's action labels: `2,0,1` (label i → action `map[i]`) or
        /// `-1:0,0:1,1:2` (label:action pairs). Discrete actions only.
        #[arg(long, allow_hyphen_values = true)]
        action_map: Option<String>,
        /// The options of a `gym:ID` environment.
        #[command(flatten)]
        gym: Box<crate::cli_gym::GymArgs>,
    },
}

/// What `dataset check` checks against: observation names, action names and, for
/// continuous actions, the command bounds.
struct CheckNames {
    /// The environment (the policy's, when checking against a policy).
    env: String,
    obs: Vec<String>,
    actions: Vec<String>,
    bounds: Option<Vec<efs_core::policy::Bound>>,
}

/// The names (and bounds) `dataset check` checks against: a policy's, else the
/// environment's (a `gym:ID` one from its workers' handshake).
fn check_names(
    env: Option<&str>,
    policy: Option<&Path>,
    gym: &crate::cli_gym::GymArgs,
) -> Result<CheckNames> {
    if let Some(path) = policy {
        let p = efs_core::dataset::load_policy(path)?;
        let p = p.policy();
        if let Some(e) = env.filter(|e| *e != p.env) {
            bail!(
                "{}: a policy for `{}`, not `{e}` (leave --env out to check against the policy)",
                path.display(),
                p.env
            );
        }
        return Ok(CheckNames {
            env: p.env.clone(),
            obs: p.observations.clone(),
            actions: p.actions.clone(),
            bounds: p.form.bounds().map(<[_]>::to_vec),
        });
    }
    let env = env.unwrap_or_default();
    let spec = if crate::cli_gym::is_gym(env) {
        gym.start(env)?.spec().clone()
    } else {
        EnvSpec::of(make(env, &EnvOptions::default())?.as_ref())
    };
    Ok(CheckNames {
        bounds: efs_core::dataset::env_bounds(&spec),
        env: spec.id,
        obs: spec.obs_names,
        actions: spec.action_names,
    })
}

/// Runs a `dataset` subcommand.
pub fn run_dataset(c: DatasetCommand) -> Result<()> {
    match c {
        DatasetCommand::Check {
            env,
            data,
            action_map,
            policy,
            gym,
        } => {
            let names = check_names(env.as_deref(), policy.as_deref(), &gym)?;
            fn refs(v: &[String]) -> Vec<&str> {
                v.iter().map(String::as_str).collect()
            }
            let (obs, actions) = (refs(&names.obs), refs(&names.actions));
            if let Some(bounds) = &names.bounds {
                if let Some(m) = &action_map {
                    bail!(
                        "--action-map {m}: `{}` has continuous actions ({}), so its data has a \
                         command column per action and no action labels to translate (leave \
                         --action-map out)",
                        names.env,
                        actions.join(", ")
                    );
                }
                let ds = efs_core::dataset::read_continuous_dataset(&data, &obs, &actions, bounds)?;
                print_command_summary(&data, &ds, bounds)?;
                return Ok(());
            }
            let map = parse_action_map(action_map.as_deref(), actions.len())?;
            let ds = read_dataset(&data, &obs, &actions, map.as_ref())?;
            let mut counts = vec![0usize; ds.n_actions()];
            for &a in &ds.actions {
                counts[a as usize] += 1;
            }
            outln!(
                "{}: {} rows, {} episodes",
                data.display(),
                ds.len(),
                ds.n_episodes()
            );
            for (name, n) in ds.action_names.iter().zip(&counts) {
                outln!("  action {name}: {n}");
            }
            outln!("scores: {}", if ds.scores.is_some() { "yes" } else { "no" });
            if let Some(m) = &map {
                outln!("action map: {}", m.to_spec());
            }
            outln!("sha256: {}", ds.digest());
            Ok(())
        }
    }
}

/// `dataset check`'s summary of a continuous dataset: rows and episodes, each command
/// column's bounds, range and mean, and the digest.
fn print_command_summary(
    data: &Path,
    ds: &Dataset,
    bounds: &[efs_core::policy::Bound],
) -> anyhow::Result<()> {
    outln!(
        "{}: {} rows, {} episodes",
        data.display(),
        ds.len(),
        ds.n_episodes()
    );
    let columns = ds.command_columns().unwrap_or_default();
    for ((name, col), b) in ds.action_names.iter().zip(&columns).zip(bounds) {
        let min = col.iter().copied().fold(f64::INFINITY, f64::min);
        let max = col.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mean = col.iter().sum::<f64>() / col.len().max(1) as f64;
        outln!(
            "  command {name} in [{}, {}]: min {min}, max {max}, mean {mean:.6}",
            b.low,
            b.high
        );
    }
    outln!("sha256: {}", ds.digest());
    Ok(())
}
