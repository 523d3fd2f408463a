//! A loaded teacher: a network plus its observation normalisation, acting by argmax.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use efs_core::env::Env;
use efs_core::env::rollout::{Rollout, rollout};
use sha2::{Digest as _, Sha256};

use crate::card::TeacherCard;
use crate::{Mlp, ObsNorm, TeacherError};

/// The file names a teacher directory holds.
pub const CARD_FILE: &str = "teacher.json";
/// The weights file of a teacher directory.
pub const WEIGHTS_FILE: &str = "teacher.safetensors";

/// The network behind a teacher.
#[derive(Debug)]
#[non_exhaustive]
pub enum Backend {
    /// A candle MLP (trained here, safetensors weights).
    Candle(Mlp),
    /// An ONNX graph run with tract.
    #[cfg(feature = "onnx")]
    Onnx(Box<crate::onnx::OnnxNet>),
}

/// A network mapping an observation to one score per action.
#[derive(Debug)]
pub struct Teacher {
    backend: Backend,
    norm: ObsNorm,
    input: usize,
    output: usize,
    card: Option<TeacherCard>,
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

impl Teacher {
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
            label: label.into(),
            origin: label.into(),
        })
    }

    /// Loads a teacher from
    /// * a directory holding [`CARD_FILE`] and the weights it names,
    /// * a card (`.json`),
    /// * a weights file (`.safetensors`) with its card beside it (same stem with `.json`, or
    ///   [`CARD_FILE`] in the same directory),
    /// * an ONNX model (`.onnx`, feature `onnx`): observation in, one score per action out,
    ///   no normalisation.
    pub fn load(path: &Path) -> Result<Teacher, TeacherError> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext.eq_ignore_ascii_case("onnx") {
            return Self::load_onnx(path);
        }
        let card_path: PathBuf = if path.is_dir() {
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
        Self::from_card(&text, &card_path, read)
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
        Self::from_card(card_text, card_path, |_| Ok(weights.to_vec()))
    }

    /// A teacher from a card's text, read from `card_path`, whose weights `read_weights`
    /// gives for their path.
    fn from_card(
        text: &str,
        card_path: &Path,
        read_weights: impl FnOnce(&Path) -> Result<Vec<u8>, TeacherError>,
    ) -> Result<Teacher, TeacherError> {
        let origin = card_path.display().to_string();
        let card = TeacherCard::from_json(text, &origin)?;
        let weights_path = card_path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&card.weights);
        let bytes = read_weights(&weights_path)?;
        if bytes.is_empty() {
            return Err(TeacherError::Format(format!(
                "{}: the file is empty (expected safetensors weights)",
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
        let mlp = Mlp::from_safetensors(
            &card.architecture,
            &bytes,
            &weights_path.display().to_string(),
        )?;
        let label = format!(
            "{} (sha256:{})",
            weights_path.display(),
            &digest[..16.min(digest.len())]
        );
        let mut t = Teacher::from_mlp(mlp, card.obs_norm.clone(), &label)?;
        t.origin = weights_path.display().to_string();
        t.card = Some(card);
        Ok(t)
    }

    #[cfg(feature = "onnx")]
    fn load_onnx(path: &Path) -> Result<Teacher, TeacherError> {
        let bytes = read(path)?;
        if bytes.is_empty() {
            return Err(TeacherError::Format(format!(
                "{}: the file is empty (expected an ONNX model)",
                path.display()
            )));
        }
        let digest = sha256_hex(&bytes);
        let net = crate::onnx::OnnxNet::from_bytes(&bytes, &path.display().to_string())?;
        let (input, output) = (net.input(), net.output());
        Ok(Teacher {
            backend: Backend::Onnx(Box::new(net)),
            norm: ObsNorm::identity(input),
            input,
            output,
            card: None,
            label: format!("{} (sha256:{})", path.display(), &digest[..16]),
            origin: path.display().to_string(),
        })
    }

    #[cfg(not(feature = "onnx"))]
    fn load_onnx(path: &Path) -> Result<Teacher, TeacherError> {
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
        if let Some(card) = &self.card
            && card.env.id != env.id()
        {
            return Err(TeacherError::Shape(format!(
                "{}: trained on `{}`, not `{}`",
                self.origin,
                card.env.id,
                env.id()
            )));
        }
        if self.input != env.obs_dim() || self.output != env.n_actions() {
            return Err(TeacherError::Shape(format!(
                "{}: maps {} inputs to {} scores, but `{}` has {} observations ({}) and {} actions",
                self.origin,
                self.input,
                self.output,
                env.id(),
                env.obs_dim(),
                env.obs_names().join(", "),
                env.n_actions()
            )));
        }
        Ok(())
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
        }
    }

    /// The action: the first index with the highest score ([`efs_core::ops::argmax`]);
    /// a NaN or infinite score is a [`TeacherError::NonFinite`].
    pub fn act(&self, obs: &[f64]) -> Result<usize, TeacherError> {
        Ok(argmax(&self.scores(obs)?))
    }

    /// Runs the greedy teacher for `episodes` episodes (episode `i` reset with `seed + i`);
    /// a NaN or infinite score is an error.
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
        self.check_env(make_env().as_ref())?;
        let failure: Mutex<Option<TeacherError>> = Mutex::new(None);
        let act = |obs: &[f64]| {
            if refuse_non_finite {
                self.act(obs)
            } else {
                self.raw_scores(obs).map(|s| argmax(&s))
            }
        };
        let policy = |obs: &[f64]| match act(obs) {
            Ok(a) => a,
            Err(e) => {
                if let Ok(mut f) = failure.lock() {
                    f.get_or_insert(e);
                }
                0
            }
        };
        let r = rollout(make_env, &policy, episodes, seed)?;
        if let Some(e) = failure.into_inner().ok().flatten() {
            return Err(e);
        }
        Ok(r)
    }
}

/// The first index with the highest score, as [`efs_core::ops::argmax`] on the scores
/// widened to f64.
fn argmax(scores: &[f32]) -> usize {
    let wide: Vec<f64> = scores.iter().map(|&v| f64::from(v)).collect();
    efs_core::ops::argmax(&wide)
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
