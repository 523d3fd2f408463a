//! A loaded teacher: a network plus its observation normalisation, acting by argmax on
//! discrete actions, or giving commands on continuous ones ([`Teacher::commands_rows`]).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use efs_core::env::Env;
use efs_core::env::rollout::{Rollout, rollout_commands, rollout_source};
use efs_core::env::source::{EnvSource, EnvSpec};
use efs_core::ops::argmax_f32;
use sha2::{Digest as _, Sha256};

use crate::card::{Bound, CardCommands, CommandOutput, TeacherCard};
use crate::{Mlp, ObsNorm, TeacherError};

/// The file names a teacher directory holds.
pub const CARD_FILE: &str = "teacher.json";
/// The weights file of a teacher directory.
pub const WEIGHTS_FILE: &str = "teacher.safetensors";

/// The ONNX model a teacher directory may hold instead of a card and its weights.
pub const ONNX_FILE: &str = "model.onnx";

/// How to load a teacher, beyond its path.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// The ONNX graph output holding the scores (`--onnx-output`); it overrides a card's
    /// `onnx_output`. Refused for a teacher that is not an ONNX model.
    pub onnx_output: Option<String>,
}

/// A teacher's label: `PATH (sha256:<first 16 hex digits>)`, with `, output NAME` when an
/// ONNX output was named.
fn label(path: &Path, digest: &str, output: Option<&str>) -> String {
    let digest = &digest[..16.min(digest.len())];
    match output {
        Some(name) => format!("{} (sha256:{digest}, output {name})", path.display()),
        None => format!("{} (sha256:{digest})", path.display()),
    }
}

/// The network behind a teacher.
#[derive(Debug)]
#[non_exhaustive]
pub enum Backend {
    /// A candle MLP (trained here, safetensors weights).
    Candle(Mlp),
    /// An ONNX graph run with tract.
    #[cfg(feature = "onnx")]
    Onnx(Box<crate::onnx::OnnxNet>),
    /// A Python function run by Gymnasium-bridge workers (`python:MODULE:CALLABLE`).
    Python(Box<efs_core::env::gym::PyScorer>),
}

/// A network mapping an observation to one score per action (acting by argmax), or, for a
/// continuous-action environment, to one output per command component that becomes the
/// command ([`Teacher::commands_rows`]).
#[derive(Debug)]
pub struct Teacher {
    backend: Backend,
    norm: ObsNorm,
    input: usize,
    output: usize,
    card: Option<TeacherCard>,
    /// For continuous actions: how the outputs become commands, and the bounds.
    commands: Option<CardCommands>,
    label: String,
    /// The file (or the label of a network made in memory), first in messages.
    origin: String,
}

/// Lowercase hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

fn read(path: &Path) -> Result<Vec<u8>, TeacherError> {
    std::fs::read(path).map_err(|source| TeacherError::Io {
        path: path.display().to_string(),
        doing: "cannot read",
        source,
    })
}

/// The scores of a Python teacher as the other teachers give theirs: `f32`, checked in
/// number.
fn python_scores(
    py: &efs_core::env::gym::PyScorer,
    obs: &[f64],
    n: usize,
    output: usize,
) -> Result<Vec<f32>, TeacherError> {
    let s = py.scores(obs, n).map_err(TeacherError::Env)?;
    if s.len() != n * output {
        return Err(TeacherError::Shape(format!(
            "python:{} returned {} scores per observation; the environment has {output} actions",
            py.callable(),
            s.len() / n.max(1)
        )));
    }
    // Rounded to binary32 like every teacher's scores (an f64 tie stays a tie; two scores
    // closer than binary32 resolves become one, and the lower action wins).
    Ok(s.iter().map(|&v| v as f32).collect())
}

impl Teacher {
    /// A teacher written in Python, `python:MODULE:CALLABLE`, for the bridged environment of
    /// `opts`: its workers import `opts`' modules and the teacher's (see
    /// [`efs_core::env::gym::PyScorer`]). The observations reach it raw (no normalisation).
    pub fn python(
        callable: &str,
        opts: &efs_core::env::gym::GymOptions,
    ) -> Result<Teacher, TeacherError> {
        let py = efs_core::env::gym::PyScorer::start(opts, callable)?;
        let spec = py.spec().clone();
        let label = format!("python:{callable}");
        Ok(Teacher {
            backend: Backend::Python(Box::new(py)),
            norm: ObsNorm::identity(spec.obs_dim()),
            input: spec.obs_dim(),
            output: spec.n_actions(),
            card: None,
            commands: None,
            origin: label.clone(),
            label,
        })
    }

    /// A teacher from a candle network and its normalisation.
    pub fn from_mlp(mlp: Mlp, norm: ObsNorm, label: &str) -> Result<Teacher, TeacherError> {
        let (input, output) = (mlp.spec().input, mlp.spec().output);
        norm.check(input).map_err(TeacherError::Format)?;
        Ok(Teacher {
            backend: Backend::Candle(mlp),
            norm,
            input,
            output,
            card: None,
            commands: None,
            label: label.into(),
            origin: label.into(),
        })
    }

    /// Loads a teacher from
    /// * a directory holding [`CARD_FILE`] and the weights it names, or only an ONNX model,
    ///   [`ONNX_FILE`],
    /// * a card (`.json`), whose weights are safetensors or an ONNX model (`.onnx`),
    /// * a weights file (`.safetensors`) with its card beside it (same stem with `.json`, or
    ///   [`CARD_FILE`] in the same directory),
    /// * an ONNX model (`.onnx`, feature `onnx`): observation in, one score per action out,
    ///   no normalisation (see [`crate::onnx`] for the outputs it reads).
    pub fn load(path: &Path) -> Result<Teacher, TeacherError> {
        Self::load_with(path, &LoadOptions::default())
    }

    /// [`Teacher::load`] with options: the ONNX output holding the scores.
    pub fn load_with(path: &Path, options: &LoadOptions) -> Result<Teacher, TeacherError> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext.eq_ignore_ascii_case("onnx") {
            return Self::load_onnx(path, options.onnx_output.as_deref());
        }
        let card_path: PathBuf = if path.is_dir() {
            let model = path.join(ONNX_FILE);
            if !path.join(CARD_FILE).exists() && model.is_file() {
                return Self::load_onnx(&model, options.onnx_output.as_deref());
            }
            path.join(CARD_FILE)
        } else if ext.eq_ignore_ascii_case("json") {
            path.to_path_buf()
        } else if ext.eq_ignore_ascii_case("safetensors") {
            let sibling = path.with_extension("json");
            if sibling.exists() {
                sibling
            } else {
                path.with_file_name(CARD_FILE)
            }
        } else {
            let what = if path.exists() {
                "not a teacher"
            } else {
                "no such file or directory"
            };
            return Err(TeacherError::Format(format!(
                "{}: {what} (a teacher is a directory, a card (.json), a .safetensors file with its card, or an .onnx model)",
                path.display()
            )));
        };
        let text = std::fs::read_to_string(&card_path).map_err(|source| TeacherError::Io {
            path: card_path.display().to_string(),
            doing: "cannot read",
            source,
        })?;
        Self::from_card(&text, &card_path, read, options)
    }

    /// A teacher from a card's text and the bytes of the weights it names, as
    /// [`Teacher::load`] makes it from the card file `card_path` and the weights beside it:
    /// `card_path` and the card's `weights` name the files in messages and in the
    /// [`label`](Teacher::label), and the weights are checked against the card's digest.
    /// This is how the teachers compiled into the binary ([`crate::shipped`]) load, with the
    /// label of their files on disk.
    pub fn from_card_bytes(
        card_text: &str,
        card_path: &Path,
        weights: &[u8],
    ) -> Result<Teacher, TeacherError> {
        Self::from_card(
            card_text,
            card_path,
            |_| Ok(weights.to_vec()),
            &LoadOptions::default(),
        )
    }

    /// A teacher from a card's text, read from `card_path`, whose weights `read_weights`
    /// gives for their path.
    fn from_card(
        text: &str,
        card_path: &Path,
        read_weights: impl FnOnce(&Path) -> Result<Vec<u8>, TeacherError>,
        options: &LoadOptions,
    ) -> Result<Teacher, TeacherError> {
        let origin = card_path.display().to_string();
        let card = TeacherCard::from_json(text, &origin)?;
        let weights_path = card_path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&card.weights);
        let onnx = card.weights_are_onnx();
        if !onnx && let Some(name) = &options.onnx_output {
            return Err(TeacherError::Format(format!(
                "{origin}: the ONNX output `{name}` was asked for, but this teacher's weights \
                 are safetensors, not an ONNX model"
            )));
        }
        let bytes = read_weights(&weights_path)?;
        let weights = if onnx {
            "an ONNX model"
        } else {
            "safetensors weights"
        };
        if bytes.is_empty() {
            return Err(TeacherError::Format(format!(
                "{}: the file is empty (expected {weights})",
                weights_path.display()
            )));
        }
        let digest = sha256_hex(&bytes);
        if digest != card.weights_sha256 {
            return Err(TeacherError::Format(format!(
                "{}: SHA-256 {digest} differs from the card's weights_sha256 {}",
                weights_path.display(),
                card.weights_sha256
            )));
        }
        if onnx {
            let output = options
                .onnx_output
                .as_deref()
                .or(card.onnx_output.as_deref());
            let mut t = Self::onnx_teacher(&bytes, &weights_path, output)?;
            let (n_obs, n_actions) = (card.observations.len(), card.actions.len());
            if (t.input, t.output) != (n_obs, n_actions) {
                return Err(TeacherError::Shape(format!(
                    "{}: maps {} inputs to {} scores, but its card {origin} lists {n_obs} \
                     observations and {n_actions} actions",
                    weights_path.display(),
                    t.input,
                    t.output
                )));
            }
            t.norm = card.obs_norm.clone();
            t.commands = card.commands.clone();
            t.card = Some(card);
            return Ok(t);
        }
        let Some(spec) = &card.architecture else {
            return Err(TeacherError::Format(format!(
                "{origin}: `architecture` is missing (a teacher with safetensors weights needs it)"
            )));
        };
        let mlp = Mlp::from_safetensors(spec, &bytes, &weights_path.display().to_string())?;
        let label = label(&weights_path, &digest, None);
        let mut t = Teacher::from_mlp(mlp, card.obs_norm.clone(), &label)?;
        t.origin = weights_path.display().to_string();
        t.commands = card.commands.clone();
        t.card = Some(card);
        Ok(t)
    }

    /// An ONNX model file as a teacher.
    fn load_onnx(path: &Path, output: Option<&str>) -> Result<Teacher, TeacherError> {
        let bytes = read(path)?;
        if bytes.is_empty() {
            return Err(TeacherError::Format(format!(
                "{}: the file is empty (expected an ONNX model)",
                path.display()
            )));
        }
        Self::onnx_teacher(&bytes, path, output)
    }

    /// An ONNX model's bytes as a teacher (identity normalisation, no card), `path` naming it;
    /// `output` is the graph output holding the scores, if named.
    #[cfg(feature = "onnx")]
    fn onnx_teacher(
        bytes: &[u8],
        path: &Path,
        output: Option<&str>,
    ) -> Result<Teacher, TeacherError> {
        let digest = sha256_hex(bytes);
        let net = crate::onnx::OnnxNet::from_bytes(bytes, &path.display().to_string(), output)?;
        let (input, n_scores) = (net.input(), net.output());
        Ok(Teacher {
            backend: Backend::Onnx(Box::new(net)),
            norm: ObsNorm::identity(input),
            input,
            output: n_scores,
            card: None,
            commands: None,
            label: label(path, &digest, output),
            origin: path.display().to_string(),
        })
    }

    #[cfg(not(feature = "onnx"))]
    fn onnx_teacher(_: &[u8], path: &Path, _: Option<&str>) -> Result<Teacher, TeacherError> {
        Err(TeacherError::Onnx(format!(
            "{}: this build has no ONNX support (build efs-teacher with the `onnx` feature)",
            path.display()
        )))
    }

    /// The teacher with `origin` naming it first in its messages (the label stays).
    pub(crate) fn with_origin(mut self, origin: String) -> Teacher {
        self.origin = origin;
        self
    }

    /// Checks that the teacher fits `env`: as many inputs as observations, as many scores as
    /// actions, and (for a teacher with a card) the same environment.
    pub fn check_env(&self, env: &dyn Env) -> Result<(), TeacherError> {
        self.check_spec(&EnvSpec::of(env))
    }

    /// [`Teacher::check_env`] against an environment's spec (native or bridged).
    pub fn check_spec(&self, env: &EnvSpec) -> Result<(), TeacherError> {
        // A teacher of a native port fits the Gymnasium environment it reproduces.
        if let Some(card) = &self.card
            && card.env.id != env.id
            && efs_core::env::gym::twin(&card.env.id) != Some(env.id.as_str())
        {
            return Err(TeacherError::Shape(format!(
                "{}: trained on `{}`, not `{}`",
                self.origin, card.env.id, env.id
            )));
        }
        if self.input != env.obs_dim() || self.output != env.n_actions() {
            return Err(TeacherError::Shape(format!(
                "{}: maps {} inputs to {} scores, but `{}` has {} observations ({}) and {} actions",
                self.origin,
                self.input,
                self.output,
                env.id,
                env.obs_dim(),
                env.obs_names.join(", "),
                env.n_actions()
            )));
        }
        self.check_commands_spec(env)
    }

    /// The continuous half of [`Teacher::check_spec`]: a teacher of commands for a
    /// continuous environment with its bounds, one of scores for a discrete one.
    fn check_commands_spec(&self, env: &EnvSpec) -> Result<(), TeacherError> {
        let err = |m: String| Err(TeacherError::Shape(format!("{}: {m}", self.origin)));
        match (&self.commands, &env.action_bounds) {
            (None, None) => Ok(()),
            (Some(_), None) => err(format!(
                "gives commands (continuous actions), but `{}` has discrete actions ({})",
                env.id,
                env.action_names.join(", ")
            )),
            (None, Some(_)) => err(format!(
                "gives one score per action to act by argmax, but `{}` has continuous actions \
                 ({}): a continuous teacher's card has `commands` (a teacher without a card \
                 is made continuous with `--teacher-output`, or `Teacher::with_commands`)",
                env.id,
                env.action_names.join(", ")
            )),
            (Some(c), Some(bounds)) => {
                let want: Vec<Bound> = bounds.iter().map(|&b| b.into()).collect();
                if c.bounds == want {
                    return Ok(());
                }
                err(format!(
                    "its command bounds {:?} differ from `{}`'s {bounds:?}",
                    c.bounds
                        .iter()
                        .map(|&b| <[f64; 2]>::from(b))
                        .collect::<Vec<_>>(),
                    env.id
                ))
            }
        }
    }

    /// Whether the teacher gives commands (continuous actions) rather than scores to act on
    /// by argmax.
    pub fn is_continuous(&self) -> bool {
        self.commands.is_some()
    }

    /// The command bounds of a continuous teacher (`None` for discrete actions).
    pub fn bounds(&self) -> Option<&[Bound]> {
        self.commands.as_ref().map(|c| c.bounds.as_slice())
    }

    /// How a continuous teacher's outputs become commands (`None` for discrete actions).
    pub fn command_output(&self) -> Option<CommandOutput> {
        self.commands.as_ref().map(|c| c.output)
    }

    /// The teacher made continuous: its outputs become commands as `commands` says (one
    /// bound per output). For a teacher without a card (a bare ONNX model, a network made
    /// in memory); a teacher whose card says how its outputs become commands keeps that,
    /// and giving it other `commands` is an error.
    pub fn with_commands(mut self, commands: CardCommands) -> Result<Teacher, TeacherError> {
        if commands.bounds.len() != self.output {
            return Err(TeacherError::Shape(format!(
                "{}: has {} outputs, but {} command bounds were given",
                self.origin,
                self.output,
                commands.bounds.len()
            )));
        }
        if let Some(card) = &self.card
            && card.commands.as_ref() != Some(&commands)
        {
            return Err(TeacherError::Format(format!(
                "{}: its card says how its outputs become commands ({}); they cannot be \
                 changed to {} with bounds {:?}",
                self.origin,
                card.commands
                    .as_ref()
                    .map_or("none: discrete actions".to_owned(), |c| c
                        .output
                        .to_string()),
                commands.output,
                commands.bounds
            )));
        }
        self.commands = Some(commands);
        Ok(self)
    }

    /// The commands of `n` raw observations stored row after row in `obs`, in one batched
    /// forward pass: `n · output` commands row after row, each the network's output mapped
    /// and clipped as the teacher's [`CommandOutput`] says; each row's bits are those the
    /// teacher gives that observation alone. A NaN or infinite network output is a
    /// [`TeacherError::NonFinite`] (the first such row); a discrete teacher is an error.
    pub fn commands_rows(&self, obs: &[f64], n: usize) -> Result<Vec<f64>, TeacherError> {
        self.commands_rows_with(obs, n, true)
    }

    fn commands_rows_with(
        &self,
        obs: &[f64],
        n: usize,
        refuse_non_finite: bool,
    ) -> Result<Vec<f64>, TeacherError> {
        let Some(c) = &self.commands else {
            return Err(TeacherError::Shape(format!(
                "{}: gives one score per action (discrete actions), not commands",
                self.origin
            )));
        };
        let y = self.scores_rows(obs, n)?;
        let mut out = Vec::with_capacity(y.len());
        for (r, row) in y.chunks_exact(self.output.max(1)).enumerate() {
            if refuse_non_finite {
                self.check_scores(&obs[r * self.input..(r + 1) * self.input], row)?;
            }
            c.commands_into(row, &mut out);
        }
        Ok(out)
    }

    /// The command of one raw observation ([`Teacher::commands_rows`] of one row).
    pub fn commands(&self, obs: &[f64]) -> Result<Vec<f64>, TeacherError> {
        if obs.len() != self.input {
            return Err(TeacherError::Shape(format!(
                "{} takes {} observations, got {}",
                self.label,
                self.input,
                obs.len()
            )));
        }
        self.commands_rows(obs, 1)
    }

    /// The error of acting by argmax on a continuous teacher.
    fn refuse_argmax(&self) -> Result<(), TeacherError> {
        if self.commands.is_none() {
            return Ok(());
        }
        Err(TeacherError::Shape(format!(
            "{}: gives commands (continuous actions), not one score per action to act on by \
             argmax (use `commands`)",
            self.origin
        )))
    }

    /// The observation dimension.
    pub fn input(&self) -> usize {
        self.input
    }

    /// The number of scores (actions).
    pub fn output(&self) -> usize {
        self.output
    }

    /// The card, for a teacher loaded from one.
    pub fn card(&self) -> Option<&TeacherCard> {
        self.card.as_ref()
    }

    /// The network.
    pub fn backend(&self) -> &Backend {
        &self.backend
    }

    /// The normalisation.
    pub fn norm(&self) -> &ObsNorm {
        &self.norm
    }

    /// The file and a digest prefix, for messages and provenance.
    pub fn label(&self) -> &str {
        &self.label
    }

    /// The scores of one raw (unnormalised) observation; a NaN or infinite score is a
    /// [`TeacherError::NonFinite`].
    pub fn scores(&self, obs: &[f64]) -> Result<Vec<f32>, TeacherError> {
        let scores = self.raw_scores(obs)?;
        if scores.iter().all(|s| s.is_finite()) {
            Ok(scores)
        } else {
            Err(TeacherError::NonFinite {
                teacher: self.origin.clone(),
                obs: obs.to_vec(),
                scores,
            })
        }
    }

    /// The network's scores, finite or not.
    fn raw_scores(&self, obs: &[f64]) -> Result<Vec<f32>, TeacherError> {
        if obs.len() != self.input {
            return Err(TeacherError::Shape(format!(
                "{} takes {} observations, got {}",
                self.label,
                self.input,
                obs.len()
            )));
        }
        let mut x = Vec::with_capacity(obs.len());
        self.norm.apply(obs, &mut x);
        match &self.backend {
            Backend::Candle(m) => m.forward_one(&x),
            #[cfg(feature = "onnx")]
            Backend::Onnx(n) => n.forward_one(&x),
            Backend::Python(py) => python_scores(py, obs, 1, self.output),
        }
    }

    /// [`Teacher::act`] on `actions.len()` raw observations stored row after row in `obs`,
    /// in one batched forward pass: each action is the one [`Teacher::act`] gives that row
    /// (the same score bits). The first row with a NaN or infinite score is a
    /// [`TeacherError::NonFinite`].
    pub fn act_rows(&self, obs: &[f64], actions: &mut [usize]) -> Result<(), TeacherError> {
        self.act_rows_with(obs, actions, true)
    }

    fn act_rows_with(
        &self,
        obs: &[f64],
        actions: &mut [usize],
        refuse_non_finite: bool,
    ) -> Result<(), TeacherError> {
        self.refuse_argmax()?;
        let scores = self.scores_rows(obs, actions.len())?;
        for (r, (s, a)) in scores
            .chunks_exact(self.output.max(1))
            .zip(actions.iter_mut())
            .enumerate()
        {
            if refuse_non_finite {
                self.check_scores(&obs[r * self.input..(r + 1) * self.input], s)?;
            }
            *a = argmax_f32(s);
        }
        Ok(())
    }

    /// A [`TeacherError::NonFinite`] naming the teacher, the raw observation and its scores
    /// when a score is NaN or infinite.
    pub fn check_scores(&self, obs: &[f64], scores: &[f32]) -> Result<(), TeacherError> {
        if scores.iter().all(|s| s.is_finite()) {
            return Ok(());
        }
        Err(TeacherError::NonFinite {
            teacher: self.origin.clone(),
            obs: obs.to_vec(),
            scores: scores.to_vec(),
        })
    }

    /// The network's scores, finite or not, of `n` raw observations stored row after row in
    /// `obs`, in one batched forward pass: `n · output` scores row after row, each row's
    /// bits those the teacher gives that observation alone.
    pub fn scores_rows(&self, obs: &[f64], n: usize) -> Result<Vec<f32>, TeacherError> {
        if obs.len() != n * self.input {
            return Err(TeacherError::Shape(format!(
                "{} takes {} observations per row, got {} values for {n} rows",
                self.label,
                self.input,
                obs.len()
            )));
        }
        if n == 0 {
            return Ok(Vec::new());
        }
        let mut x = Vec::with_capacity(obs.len());
        let mut row = Vec::with_capacity(self.input);
        for o in obs.chunks_exact(self.input.max(1)) {
            self.norm.apply(o, &mut row);
            x.extend_from_slice(&row);
        }
        match &self.backend {
            Backend::Candle(m) => m.forward_rows(&x),
            #[cfg(feature = "onnx")]
            Backend::Onnx(net) => {
                let mut out = Vec::with_capacity(n * self.output);
                for r in x.chunks_exact(self.input.max(1)) {
                    out.extend(net.forward_one(r)?);
                }
                Ok(out)
            }
            Backend::Python(py) => python_scores(py, obs, n, self.output),
        }
    }

    /// The action: the first index with the highest score ([`argmax_f32`], the rule of
    /// [`efs_core::ops::argmax`]; scores are not widened, which would not change the order);
    /// a NaN or infinite score is a [`TeacherError::NonFinite`].
    /// A continuous teacher is an error (its [`Teacher::commands`] are its actions).
    pub fn act(&self, obs: &[f64]) -> Result<usize, TeacherError> {
        self.refuse_argmax()?;
        Ok(argmax_f32(&self.scores(obs)?))
    }

    /// Runs the greedy teacher for `episodes` episodes (episode `i` reset with `seed + i`);
    /// a NaN or infinite score is an error. A continuous teacher plays its commands
    /// ([`Teacher::commands_rows`], through [`rollout_commands`]).
    pub fn evaluate(
        &self,
        make_env: &(dyn Fn() -> Box<dyn Env> + Sync),
        episodes: usize,
        seed: u64,
    ) -> Result<Rollout, TeacherError> {
        self.evaluate_with(make_env, episodes, seed, true)
    }

    /// [`Teacher::evaluate`], acting on non-finite scores too when `refuse_non_finite` is
    /// false: training's checkpoint validation keeps doing so, so that a run chooses the
    /// checkpoint it always chose.
    pub(crate) fn evaluate_with(
        &self,
        make_env: &(dyn Fn() -> Box<dyn Env> + Sync),
        episodes: usize,
        seed: u64,
        refuse_non_finite: bool,
    ) -> Result<Rollout, TeacherError> {
        let source = efs_core::env::source::Native::new(make_env);
        self.evaluate_source_with(&source, episodes, seed, refuse_non_finite)
    }

    /// [`Teacher::evaluate`] on the environments of `source` (native, or through the bridge).
    pub fn evaluate_source(
        &self,
        source: &dyn EnvSource,
        episodes: usize,
        seed: u64,
    ) -> Result<Rollout, TeacherError> {
        self.evaluate_source_with(source, episodes, seed, true)
    }

    /// [`Teacher::evaluate_source`], acting on non-finite scores too when
    /// `refuse_non_finite` is false (see [`Teacher::evaluate_with`]).
    pub(crate) fn evaluate_source_with(
        &self,
        source: &dyn EnvSource,
        episodes: usize,
        seed: u64,
        refuse_non_finite: bool,
    ) -> Result<Rollout, TeacherError> {
        self.check_spec(source.spec())?;
        let failure: Mutex<Option<TeacherError>> = Mutex::new(None);
        let fail = |e: TeacherError| {
            if let Ok(mut f) = failure.lock() {
                f.get_or_insert(e);
            }
        };
        if let Some(c) = &self.commands {
            // One forward pass per lockstep step; a failing batch gets the midpoints.
            let policy = |obs: &[f64], commands: &mut [f64]| {
                let n = commands.len() / c.bounds.len().max(1);
                match self.commands_rows_with(obs, n, refuse_non_finite) {
                    Ok(v) => commands.copy_from_slice(&v),
                    Err(e) => {
                        for (x, b) in commands.iter_mut().zip(c.bounds.iter().cycle()) {
                            *x = b.midpoint();
                        }
                        fail(e);
                    }
                }
            };
            let r = rollout_commands(source, &policy, episodes, seed, source.batch_size(episodes))?;
            return match failure.into_inner().ok().flatten() {
                Some(e) => Err(e),
                None => Ok(r),
            };
        }
        // One forward pass per lockstep step: the episodes' observations as one batch.
        let policy = |obs: &[f64], actions: &mut [usize]| {
            if let Err(e) = self.act_rows_with(obs, actions, refuse_non_finite) {
                actions.fill(0);
                fail(e);
            }
        };
        let r = rollout_source(source, &policy, episodes, seed, source.batch_size(episodes))?;
        if let Some(e) = failure.into_inner().ok().flatten() {
            return Err(e);
        }
        Ok(r)
    }
}

/// Saves a trained network into `dir` as [`WEIGHTS_FILE`] and [`CARD_FILE`] (each written
/// atomically), filling in the card's weights name and digest.
pub fn save_teacher(dir: &Path, mlp: &Mlp, card: &mut TeacherCard) -> Result<(), TeacherError> {
    std::fs::create_dir_all(dir).map_err(|source| TeacherError::Io {
        path: dir.display().to_string(),
        doing: "cannot create the directory",
        source,
    })?;
    let bytes = mlp.to_safetensors()?;
    card.weights = WEIGHTS_FILE.into();
    card.weights_sha256 = sha256_hex(&bytes);
    crate::write_atomic(&dir.join(WEIGHTS_FILE), &bytes)?;
    crate::write_atomic(&dir.join(CARD_FILE), card.to_json().as_bytes())
}
