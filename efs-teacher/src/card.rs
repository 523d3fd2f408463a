//! The teacher card: a JSON file beside the weights that says what the network is, how it
//! was trained and how well it does.

use serde::{Deserialize, Serialize};

pub use efs_core::policy::Bound;

use crate::{MlpSpec, ObsNorm, TeacherError};

/// The `format` value of every card.
pub const CARD_FORMAT: &str = "efs-teacher";
/// The card version of a teacher with discrete actions (scores, acting by argmax). This
/// build reads it and [`CONTINUOUS_CARD_VERSION`].
pub const CARD_VERSION: u32 = 1;
/// The card version of a teacher with continuous actions: a card with
/// [`TeacherCard::commands`] (an older build refuses it rather than act by argmax on it).
pub const CONTINUOUS_CARD_VERSION: u32 = 2;

/// What the scores mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScoreKind {
    /// Action values (DQN).
    QValues,
    /// Unnormalised log-probabilities (policy gradient).
    Logits,
    /// Class probabilities (a classifier's `predict_proba`, e.g. a scikit-learn model).
    Probabilities,
    /// Commands of a continuous-action environment (an actor), one output per command
    /// component, made into commands as [`TeacherCard::commands`] says.
    Commands,
}

/// How a continuous teacher's network output `y` becomes command component `j` with bounds
/// `[lo, hi]`. Every command is finally clipped to the bounds ([`Bound::command`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandOutput {
    /// `y` is before `tanh` (this crate's TD3 actor, [`crate::td3::actor_commands`]):
    /// `lo + (tanh(y) + 1) · ((hi − lo)/2)`, in binary32 as the actor computes it.
    TanhScaled,
    /// `y` is already in `[−1, 1]` (a Stable-Baselines3 TD3 or SAC actor as its docs export
    /// it, `tanh` inside the graph): `lo + 0.5 · (y + 1) · (hi − lo)`, in binary32 as SB3's
    /// `unscale_action` computes it on float32 bounds.
    UnitScaled,
    /// `y` is the command.
    Clipped,
}

impl CommandOutput {
    /// The name in a card (`tanh_scaled`, `unit_scaled`, `clipped`).
    pub fn name(self) -> &'static str {
        match self {
            CommandOutput::TanhScaled => "tanh_scaled",
            CommandOutput::UnitScaled => "unit_scaled",
            CommandOutput::Clipped => "clipped",
        }
    }

    /// The command of output `y` for the bounds `b`: mapped as the variant says, then
    /// clipped ([`Bound::command`]; a NaN gives the midpoint).
    pub fn command(self, y: f32, b: &Bound) -> f64 {
        let (lo, hi) = (b.low as f32, b.high as f32);
        let v = match self {
            CommandOutput::TanhScaled => f64::from(lo + (y.tanh() + 1.0) * (0.5 * (hi - lo))),
            CommandOutput::UnitScaled => f64::from(lo + 0.5 * (y + 1.0) * (hi - lo)),
            CommandOutput::Clipped => f64::from(y),
        };
        b.command(v)
    }
}

impl std::fmt::Display for CommandOutput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for CommandOutput {
    type Err = String;

    /// `tanh_scaled`, `unit_scaled` or `clipped` (or with `-` for `_`).
    fn from_str(s: &str) -> Result<CommandOutput, String> {
        match s.replace('-', "_").as_str() {
            "tanh_scaled" => Ok(CommandOutput::TanhScaled),
            "unit_scaled" => Ok(CommandOutput::UnitScaled),
            "clipped" => Ok(CommandOutput::Clipped),
            _ => Err(format!(
                "unknown teacher output `{s}` (known: unit-scaled, tanh-scaled, clipped)"
            )),
        }
    }
}

/// What a continuous teacher's outputs are: how each becomes a command, and the command
/// bounds (`[lo, hi]` per component, the environment's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CardCommands {
    /// How the network output becomes a command.
    pub output: CommandOutput,
    /// `[lo, hi]` per command component, as the environment bounds it.
    pub bounds: Vec<Bound>,
}

impl CardCommands {
    /// The commands of one row of network outputs `y` (one per bound), each mapped and
    /// clipped ([`CommandOutput::command`]).
    pub fn commands_into(&self, y: &[f32], out: &mut Vec<f64>) {
        out.extend(
            y.iter()
                .zip(&self.bounds)
                .map(|(&v, b)| self.output.command(v, b)),
        );
    }
}

/// The environment a teacher was trained and evaluated on (the options of
/// [`efs_core::env::make`] that matter).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CardEnv {
    /// The registry id.
    pub id: String,
    /// The step limit.
    pub max_steps: usize,
    /// The reward scale of the Industrial Benchmark (1 elsewhere).
    #[serde(default = "one")]
    pub reward_scale: f64,
    /// The Industrial Benchmark's setpoint (absent elsewhere).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub setpoint: Option<f64>,
    /// How a `gym:ID` environment was made (absent for the native ones): `make`'s keyword
    /// arguments, the imports (shown, never run from the card) and the gymnasium version.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gym: Option<efs_core::policy::GymMake>,
}

fn one() -> f64 {
    1.0
}

/// The spec of a card's environment: a native one's from the registry; a `gym:ID` one's as
/// the card records it (a card runs no Python).
fn card_spec(card: &TeacherCard) -> Result<efs_core::env::source::EnvSpec, String> {
    let id = &card.env.id;
    if !id.starts_with(efs_core::env::gym::PREFIX) {
        if card.env.gym.is_some() {
            return Err(format!("env: `gym` is for gym:ID environments, not `{id}`"));
        }
        let env = efs_core::env::make(id, &card.env.options()).map_err(|e| format!("env: {e}"))?;
        return Ok(efs_core::env::source::EnvSpec::of(env.as_ref()));
    }
    if !efs_core::policy::is_env_id(id) {
        return Err(format!("env: `{id}` is not a gym:ID environment id"));
    }
    if card.env.gym.is_none() {
        return Err(format!(
            "env: `gym` (how `{id}` was made: its kwargs and gymnasium version) is missing"
        ));
    }
    if card.env.max_steps == 0 {
        return Err("env: max_steps must be at least 1".into());
    }
    // The names a policy derived from this teacher takes, checked as a policy's are.
    efs_core::policy::check_names("observation", &card.observations)
        .and_then(|()| efs_core::policy::check_names("action", &card.actions))
        .map_err(|e| e.to_string())?;
    Ok(efs_core::env::source::EnvSpec {
        id: id.clone(),
        obs_names: card.observations.clone(),
        action_names: card.actions.clone(),
        action_bounds: card
            .commands
            .as_ref()
            .map(|c| c.bounds.iter().map(|&b| b.into()).collect()),
        max_steps: card.env.max_steps,
        max_return: None,
    })
}

impl CardEnv {
    /// The registry options for this environment.
    pub fn options(&self) -> efs_core::env::EnvOptions {
        let mut o = efs_core::env::EnvOptions {
            max_steps: Some(self.max_steps),
            ib_reward_scale: self.reward_scale,
            ..Default::default()
        };
        if let Some(p) = self.setpoint {
            o.ib_setpoint = p;
        }
        o
    }
}

/// Evaluation figures over a number of episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Evaluation {
    /// Number of episodes.
    pub episodes: usize,
    /// Episode `i` was reset with seed `seed + i`.
    pub seed: u64,
    /// Mean return.
    pub mean: f64,
    /// Population standard deviation of the returns.
    pub std: f64,
    /// Smallest return.
    pub min: f64,
    /// Largest return.
    pub max: f64,
    /// Mean episode length.
    pub mean_length: f64,
}

impl Evaluation {
    /// The figures of a rollout.
    pub fn of(r: &efs_core::env::rollout::Rollout) -> Evaluation {
        Evaluation {
            episodes: r.episodes(),
            seed: r.seed,
            mean: r.mean_return(),
            std: r.std_return(),
            min: r.min_return(),
            max: r.max_return(),
            mean_length: r.mean_length(),
        }
    }
}

/// How a teacher was trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Training {
    /// `double_dqn`, `reinforce` or `td3`.
    pub algorithm: String,
    /// Every hyper-parameter, as the training configuration serialises it.
    pub hyperparameters: serde_json::Value,
    /// Where and why the settings depart from the paper's Table 2.
    pub adaptations: Vec<String>,
    /// The seed every random choice flowed from.
    pub seed: u64,
    /// Environment steps taken.
    pub steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Gradient updates made.
    pub updates: u64,
    /// Wall-clock time of the training run in seconds (not reproducible, unlike the rest).
    pub wall_time_s: f64,
    /// The number of threads candle and rayon used (`RAYON_NUM_THREADS`).
    pub threads: usize,
    /// Which environment seeds training used and which evaluation uses.
    pub seed_convention: String,
    /// Mean return of the last training episodes (exploration on).
    pub final_train_mean: f64,
}

/// A teacher's card (`teacher.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeacherCard {
    /// Always [`CARD_FORMAT`].
    pub format: String,
    /// [`CARD_VERSION`], or [`CONTINUOUS_CARD_VERSION`] for a card with `commands`.
    pub format_version: u32,
    /// The environment.
    pub env: CardEnv,
    /// Observation names, as the environment names them.
    pub observations: Vec<String>,
    /// Action names, as the environment names them.
    pub actions: Vec<String>,
    /// The network: `input → hidden (ReLU) → output`, f32. Required for safetensors
    /// weights; optional for an ONNX model, whose graph says it (if given, its input and
    /// output must fit the environment).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub architecture: Option<MlpSpec>,
    /// What the outputs are.
    pub scores: ScoreKind,
    /// For a continuous-action environment (with `scores` `commands`): how the outputs
    /// become commands, and the bounds. Absent for discrete actions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub commands: Option<CardCommands>,
    /// The weights file, relative to the card: safetensors, or an ONNX model (`.onnx`).
    pub weights: String,
    /// SHA-256 of the weights file (lowercase hex).
    pub weights_sha256: String,
    /// For an ONNX model: the graph output holding the scores, when the graph has several
    /// float outputs (`--onnx-output` overrides it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub onnx_output: Option<String>,
    /// The normalisation applied to observations before the network.
    pub obs_norm: ObsNorm,
    /// How it was trained (absent for imported networks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training: Option<Training>,
    /// Greedy evaluation with seeds disjoint from training.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluation: Option<Evaluation>,
    /// The command that reproduces this teacher.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<String>,
    /// The version of the tool that wrote the card.
    pub tool_version: String,
}

impl TeacherCard {
    /// Parses and checks a card; `origin` names the file in messages.
    pub fn from_json(text: &str, origin: &str) -> Result<TeacherCard, TeacherError> {
        if text.trim().is_empty() {
            return Err(TeacherError::Format(format!(
                "{origin}: the file is empty (expected a teacher card, JSON)"
            )));
        }
        let card: TeacherCard = serde_json::from_str(text).map_err(|e| {
            TeacherError::Format(format!(
                "{origin}: {}",
                efs_core::policy::describe_json_error(&e)
            ))
        })?;
        let bad = |m: String| Err(TeacherError::Format(format!("{origin}: {m}")));
        if card.format != CARD_FORMAT {
            return bad(format!(
                "`format` is {:?}, expected {CARD_FORMAT:?}",
                card.format
            ));
        }
        if card.format_version != CARD_VERSION && card.format_version != CONTINUOUS_CARD_VERSION {
            return bad(format!(
                "unsupported format_version {} (this build reads {CARD_VERSION}, and \
                 {CONTINUOUS_CARD_VERSION} for continuous actions)",
                card.format_version
            ));
        }
        let env = card_spec(&card).map_err(|e| TeacherError::Format(format!("{origin}: {e}")))?;
        card.check_commands(&env)
            .map_err(|m| TeacherError::Format(format!("{origin}: {m}")))?;
        let onnx = card.weights_are_onnx();
        if !onnx && card.architecture.is_none() {
            return bad(
                "`architecture` is missing (a teacher with safetensors weights needs it)".into(),
            );
        }
        if !onnx && card.onnx_output.is_some() {
            return bad(format!(
                "`onnx_output` is for ONNX weights, and `weights` is {:?}",
                card.weights
            ));
        }
        if let Some(a) = &card.architecture
            && (a.input != env.obs_dim() || a.output != env.n_actions())
        {
            return bad(format!(
                "the architecture maps {} inputs to {} scores, but `{}` has {} observations and {} actions",
                a.input,
                a.output,
                card.env.id,
                env.obs_dim(),
                env.n_actions()
            ));
        }
        if card.observations != env.obs_names || card.actions != env.action_names {
            return bad(format!(
                "observation or action names do not match `{}` ({} / {})",
                card.env.id,
                env.obs_names.join(", "),
                env.action_names.join(", ")
            ));
        }
        if let Some(a) = &card.architecture {
            a.check()
                .map_err(|e| TeacherError::Format(format!("{origin}: {e}")))?;
        }
        if let Err(m) = card.obs_norm.check(env.obs_dim()) {
            return bad(m);
        }
        Ok(card)
    }

    /// Checks `commands`, `scores` and `format_version` against each other and against the
    /// environment: a continuous environment needs `commands` with its bounds, one per
    /// command component; a discrete one refuses them.
    fn check_commands(&self, env: &efs_core::env::source::EnvSpec) -> Result<(), String> {
        let id = &self.env.id;
        let Some(c) = &self.commands else {
            if env.is_continuous() {
                return Err(format!(
                    "`{id}` has continuous actions ({}): the card needs `commands` (how the \
                     outputs become commands: {{\"output\": \"tanh_scaled\" | \"unit_scaled\" | \
                     \"clipped\", \"bounds\": [[lo, hi], ...]}}), `scores` \"commands\" and \
                     format_version {CONTINUOUS_CARD_VERSION}",
                    env.action_names.join(", ")
                ));
            }
            if self.scores == ScoreKind::Commands {
                return Err(format!(
                    "`scores` is \"commands\", but `{id}` has discrete actions ({})",
                    env.action_names.join(", ")
                ));
            }
            if self.format_version != CARD_VERSION {
                return Err(format!(
                    "format_version {} is for continuous actions (a card with `commands`); a \
                     teacher of discrete actions has format_version {CARD_VERSION}",
                    self.format_version
                ));
            }
            return Ok(());
        };
        let Some(bounds) = &env.action_bounds else {
            return Err(format!(
                "`commands` is for continuous actions, but `{id}` has discrete actions ({})",
                env.action_names.join(", ")
            ));
        };
        if self.scores != ScoreKind::Commands {
            return Err(format!(
                "a card with `commands` has `scores` \"commands\", not {:?}",
                self.scores
            ));
        }
        if self.format_version != CONTINUOUS_CARD_VERSION {
            return Err(format!(
                "a card with `commands` has format_version {CONTINUOUS_CARD_VERSION}, not {}",
                self.format_version
            ));
        }
        if c.bounds.len() != env.action_dim() {
            return Err(format!(
                "`commands` has {} bounds, but `{id}` has {} command components ({})",
                c.bounds.len(),
                env.action_dim(),
                env.action_names.join(", ")
            ));
        }
        let want: Vec<Bound> = bounds.iter().map(|&b| b.into()).collect();
        if c.bounds != want {
            let show = |b: &[Bound]| {
                let v: Vec<String> = b
                    .iter()
                    .map(|b| format!("[{}, {}]", b.low, b.high))
                    .collect();
                format!("[{}]", v.join(", "))
            };
            return Err(format!(
                "the command bounds {} differ from `{id}`'s {}",
                show(&c.bounds),
                show(&want)
            ));
        }
        Ok(())
    }

    /// Whether the weights are an ONNX model (`weights` ends in `.onnx`), not safetensors.
    pub fn weights_are_onnx(&self) -> bool {
        std::path::Path::new(&self.weights)
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("onnx"))
    }

    /// The card as pretty JSON with a trailing newline.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }
}
