//! `--env gym:ID`: the command-line side of the Gymnasium bridge ([`efs_core::env::gym`]).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context as _, Result, anyhow, bail};
use clap::Args;
use efs_core::efs::evaluator::{Evaluator, SeedPlan};
use efs_core::env::EnvOptions;
use efs_core::env::gym::{self, GymEnvs, GymOptions};
use efs_core::env::source::EnvSource as _;

/// The options of a `gym:ID` environment (ignored by the native ones).
#[derive(Args, Debug, Clone, Default)]
pub struct GymArgs {
    /// With `--env gym:ID`: keyword arguments of `gymnasium.make`, a JSON object, e.g.
    /// `'{"max_episode_steps": 1000}'`.
    #[arg(long, value_name = "JSON")]
    pub env_kwargs: Option<String>,
    /// With `--env gym:ID`: a module or a `.py` file the workers import first, where your
    /// environment registers itself (repeatable).
    #[arg(long = "import", value_name = "MODULE_OR_FILE")]
    pub imports: Vec<String>,
    /// With `--env gym:ID`: the Python interpreter of the workers (default: `$EFS_PYTHON`,
    /// else `python3`).
    #[arg(long, value_name = "PATH")]
    pub python: Option<PathBuf>,
    /// With `--env gym:ID`: seconds a worker may take to answer one request before it is
    /// stopped and the run fails.
    #[arg(long, value_name = "SECONDS", default_value_t = gym::DEFAULT_TIMEOUT.as_secs_f64())]
    pub env_timeout: f64,
    /// With `--env gym:ID`: observation names, comma-separated (default: the environment's
    /// `obs_names` attribute, else `obs0`, `obs1`, ...).
    #[arg(long, value_name = "NAMES")]
    pub obs_names: Option<String>,
    /// With `--env gym:ID`: action names, comma-separated (default: the environment's
    /// `action_names` attribute, else `a0`, `a1`, ...).
    #[arg(long, value_name = "NAMES")]
    pub action_names: Option<String>,
}

/// A directory name for the environment `id`: `gym:LunarLander-v3` is `gym-LunarLander-v3`,
/// `gym:EfsTest/Point-v0` is `gym-EfsTest-Point-v0`.
pub fn dir_name(id: &str) -> String {
    efs_teacher::shipped::dir(id)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// What a policy or a teacher card records of its `gym:ID` environment.
#[derive(Debug, Clone, Copy)]
pub struct Recorded<'a> {
    /// The observation names.
    pub observations: &'a [String],
    /// The action names.
    pub actions: &'a [String],
    /// How it was made, when recorded.
    pub made: Option<&'a efs_core::policy::GymMake>,
}

impl<'a> Recorded<'a> {
    /// What a policy records.
    pub fn policy(p: &'a efs_core::policy::Policy) -> Recorded<'a> {
        Recorded {
            observations: &p.observations,
            actions: &p.actions,
            made: p.provenance.gym.as_ref(),
        }
    }

    /// What a teacher card records.
    pub fn card(c: &'a efs_teacher::TeacherCard) -> Recorded<'a> {
        Recorded {
            observations: &c.observations,
            actions: &c.actions,
            made: c.env.gym.as_ref(),
        }
    }
}

/// Takes the way a policy's or card's environment was made where the command line is
/// silent: its observation and action names, and its `make` keyword arguments. Its imports are code, so they are only shown:
/// the user must name them with `--import` (an error says which).
pub fn adopt(gym: &mut GymArgs, from: Recorded<'_>, origin: &str) -> Result<()> {
    if gym.obs_names.is_none() {
        gym.obs_names = Some(from.observations.join(","));
    }
    if gym.action_names.is_none() {
        gym.action_names = Some(from.actions.join(","));
    }
    let Some(made) = from.made else {
        return Ok(());
    };
    if gym.env_kwargs.is_none() && !made.kwargs.is_empty() {
        gym.env_kwargs = Some(serde_json::Value::Object(made.kwargs.clone()).to_string());
    }
    let missing: Vec<&String> = made
        .imports
        .iter()
        .filter(|i| !gym.imports.contains(i))
        .collect();
    if !missing.is_empty() {
        let flags: Vec<String> = missing.iter().map(|i| format!("--import {i}")).collect();
        bail!(
            "{origin}: its environment was made after importing {}; a policy file does not \
             run code, so pass {} to import it",
            missing
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", "),
            flags.join(" ")
        );
    }
    Ok(())
}

/// Where the command line names no observations or actions, the names of the teacher's
/// card for `env` (the teacher `--teacher` names, else `generated/teachers/<env>/`), so
/// that `derive --env gym:ID` with a teacher trained by `teach` needs no `--obs-names`. A
/// teacher without a card, or with a card of another environment, lends nothing.
pub fn names_from_card(gym: &mut GymArgs, env: &str, teacher: Option<&str>) {
    if gym.obs_names.is_some() && gym.action_names.is_some() {
        return;
    }
    let path = match teacher {
        Some(t) if t.starts_with(PYTHON_TEACHER) => return,
        Some(t) => PathBuf::from(t),
        None => efs_teacher::shipped::dir(env),
    };
    let card = if path.is_dir() {
        path.join(efs_teacher::teacher::CARD_FILE)
    } else {
        path
    };
    if card.extension().is_none_or(|e| e != "json") {
        return;
    }
    let Ok(text) = std::fs::read_to_string(&card) else {
        return;
    };
    let Ok(c) = efs_teacher::TeacherCard::from_json(&text, &card.display().to_string()) else {
        return;
    };
    if c.env.id == env {
        gym.obs_names
            .get_or_insert_with(|| c.observations.join(","));
        gym.action_names.get_or_insert_with(|| c.actions.join(","));
    }
}

/// Refuses `--max-steps` for a `gym:ID` environment, whose step limit is `make`'s.
pub fn refuse_max_steps(max_steps: Option<usize>) -> Result<()> {
    if max_steps.is_some() {
        bail!(
            "--max-steps: a gym:ID environment takes its step limit from gymnasium.make \
             (--env-kwargs '{{\"max_episode_steps\": N}}')"
        );
    }
    Ok(())
}

/// The prefix of a teacher written in Python.
pub const PYTHON_TEACHER: &str = "python:";

/// The teacher `python:MODULE:CALLABLE` for the bridged environment `env` (`gym:ID`), run by
/// workers of its own that import what `gym` imports.
pub fn python_teacher(spec: &str, env: &str, gym: &GymArgs) -> Result<efs_teacher::Teacher> {
    let callable = spec.strip_prefix(PYTHON_TEACHER).unwrap_or(spec);
    if !is_gym(env) {
        bail!(
            "--teacher {spec}: a Python teacher runs in the Gymnasium bridge's workers, so it \
             needs --env gym:ID (for a built-in environment, use gym:CartPole-v1, \
             gym:Acrobot-v1 or gym:MountainCar-v0)"
        );
    }
    if !callable.contains(':') {
        bail!("--teacher {spec}: expected python:MODULE:CALLABLE");
    }
    let o = gym.options(env)?;
    efs_teacher::Teacher::python(callable, &o).map_err(|e| anyhow!("{e}"))
}

/// Whether `id` names a bridged environment.
pub fn is_gym(id: &str) -> bool {
    id.starts_with(gym::PREFIX)
}

impl GymArgs {
    /// The bridge options for `id` (`gym:ID`).
    pub fn options(&self, id: &str) -> Result<GymOptions> {
        let mut o = GymOptions::new(id);
        if o.id.is_empty() {
            bail!("--env gym:ID: the Gymnasium id is missing (say, gym:CartPole-v1)");
        }
        if let Some(text) = &self.env_kwargs {
            let v: serde_json::Value = serde_json::from_str(text)
                .with_context(|| format!("--env-kwargs `{text}`: not JSON"))?;
            o.kwargs = match v {
                serde_json::Value::Object(m) => m,
                _ => bail!("--env-kwargs `{text}`: expected a JSON object"),
            };
        }
        o.imports = self.imports.clone();
        if let Some(p) = &self.python {
            o.python = p.clone();
        }
        if !(self.env_timeout.is_finite() && self.env_timeout > 0.0) {
            bail!(
                "--env-timeout {}: expected a positive number of seconds",
                self.env_timeout
            );
        }
        o.timeout = Duration::from_secs_f64(self.env_timeout);
        let list = |s: &str| {
            s.split(',')
                .map(|x| x.trim().to_string())
                .collect::<Vec<_>>()
        };
        o.obs_names = self.obs_names.as_deref().map(list);
        o.action_names = self.action_names.as_deref().map(list);
        Ok(o)
    }

    /// Starts the workers of `id` (`gym:ID`) and checks the environment.
    pub fn start(&self, id: &str) -> Result<GymEnvs> {
        let o = self.options(id)?;
        let envs = GymEnvs::start(&o).map_err(|e| anyhow!("{e}"))?;
        // The names become the derived policy's: refuse now, not after a derive, one that
        // a policy cannot have (`sin`, or `x3` as observation 0).
        let spec = envs.spec();
        let source = |given: bool, flag: &str| {
            if given {
                format!("--{flag}")
            } else {
                format!("{id}'s names")
            }
        };
        efs_core::policy::check_names("observation", &spec.obs_names)
            .map_err(|e| anyhow!("{}: {e}", source(o.obs_names.is_some(), "obs-names")))?;
        efs_core::policy::check_names("action", &spec.action_names)
            .map_err(|e| anyhow!("{}: {e}", source(o.action_names.is_some(), "action-names")))?;
        Ok(envs)
    }

    /// An evaluator over the environment `id`: the bridge for `gym:ID`, else the native
    /// environment with `opts`.
    pub fn evaluator(&self, id: &str, opts: &EnvOptions, seeds: SeedPlan) -> Result<Evaluator> {
        if is_gym(id) {
            let envs = self.start(id)?;
            Ok(Evaluator::with_source(Arc::new(envs), opts, seeds))
        } else {
            Evaluator::new(id, opts, seeds).map_err(|e| anyhow!("{e}"))
        }
    }
}
