//! REINFORCE: Monte-Carlo policy gradient with returns-to-go normalised over each batch of
//! episodes as the baseline.

use candle_core::{D, Device, Tensor};
use rand::Rng as _;
use serde::{Deserialize, Serialize};

use crate::card::ScoreKind;
use crate::optim::{adam, clipped_step};
use crate::session::{Progress, Streams, TrainOutcome, recent_mean, stream, train_episode_seed};
use crate::{Mlp, MlpSpec, ObsNorm, TeacherError};
use efs_core::env::source::{EnvSource, Single};

/// Policy-gradient hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PgConfig {
    /// Hidden layer widths (ReLU).
    pub hidden: Vec<usize>,
    /// Adam learning rate.
    pub lr: f64,
    /// Discount factor of the returns-to-go.
    pub gamma: f64,
    /// Episodes per gradient update.
    pub episodes_per_update: usize,
    /// Weight of the entropy bonus.
    pub entropy_coef: f64,
    /// Gradients are rescaled to at most this global L2 norm.
    pub max_grad_norm: f64,
    /// Random-action steps whose observations fix the normalisation (not used for learning).
    pub norm_steps: u64,
    /// Environment steps (learning stops at the first update boundary past this).
    pub steps: u64,
    /// Validate the greedy policy every this many updates (0: never).
    pub validate_every_updates: u64,
    /// Validation episodes.
    pub validate_episodes: usize,
}

/// Samples an index from softmax(`logits`) with one uniform draw.
fn sample_softmax(logits: &[f32], rng: &mut rand_chacha::ChaCha8Rng) -> usize {
    let m = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let w: Vec<f64> = logits.iter().map(|&l| f64::from(l - m).exp()).collect();
    let total: f64 = w.iter().sum();
    let mut u = rng.random::<f64>() * total;
    for (i, wi) in w.iter().enumerate() {
        if u < *wi {
            return i;
        }
        u -= wi;
    }
    w.len() - 1
}

/// Trains a softmax policy with REINFORCE on the environments of `source` with `cfg` and
/// `seed`.
pub fn train(
    source: &dyn EnvSource,
    cfg: &PgConfig,
    seed: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<TrainOutcome, TeacherError> {
    if cfg.episodes_per_update == 0 || cfg.steps == 0 || cfg.lr.is_nan() || cfg.lr <= 0.0 {
        return Err(TeacherError::Config(
            "episodes_per_update, steps and lr must be > 0".into(),
        ));
    }
    let mut e = Single::new(source)?;
    let dim = source.spec().obs_dim();
    let n_actions = source.spec().n_actions();
    let spec = MlpSpec {
        input: dim,
        hidden: cfg.hidden.clone(),
        output: n_actions,
    };
    let mut init_rng = stream(seed, Streams::Init);
    let mut rng = stream(seed, Streams::Explore);
    let net = Mlp::init(&spec, &mut init_rng)?;
    let vars = net.vars();
    let mut opt = adam(vars.clone(), cfg.lr)?;
    let mut obs = vec![0.0; dim];
    let mut episode: u64 = 0;

    // Normalisation from random-action steps (episodes of their own seeds).
    let mut rows = Vec::with_capacity(cfg.norm_steps as usize);
    e.reset(train_episode_seed(seed, episode), &mut obs)?;
    episode += 1;
    while (rows.len() as u64) < cfg.norm_steps {
        rows.push(obs.clone());
        let r = e.step(rng.random_range(0..n_actions), &mut obs)?;
        if r.terminated || r.truncated {
            e.reset(train_episode_seed(seed, episode), &mut obs)?;
            episode += 1;
        }
    }
    let norm = if rows.is_empty() {
        ObsNorm::identity(dim)
    } else {
        ObsNorm::estimate(
            &rows,
            dim,
            &format!("mean and std of {} random-action observations", rows.len()),
        )
    };

    let mut step: u64 = 0;
    let mut updates: u64 = 0;
    let mut returns = Vec::new();
    let mut best = f64::NEG_INFINITY;
    let mut best_weights = None;
    let mut x = Vec::new();
    let mut last_report = 0;
    while step < cfg.steps {
        let mut batch_x: Vec<f32> = Vec::new();
        let mut batch_a: Vec<u32> = Vec::new();
        let mut batch_g: Vec<f64> = Vec::new();
        for _ in 0..cfg.episodes_per_update {
            e.reset(train_episode_seed(seed, episode), &mut obs)?;
            episode += 1;
            let mut rewards = Vec::new();
            loop {
                norm.apply(&obs, &mut x);
                let logits = net.forward_one(&x)?;
                let a = sample_softmax(&logits, &mut rng);
                batch_x.extend_from_slice(&x);
                batch_a.push(a as u32);
                let r = e.step(a, &mut obs)?;
                rewards.push(r.reward);
                step += 1;
                if r.terminated || r.truncated {
                    break;
                }
            }
            returns.push(rewards.iter().sum());
            let mut g = 0.0;
            let mut rtg = vec![0.0; rewards.len()];
            for t in (0..rewards.len()).rev() {
                g = rewards[t] + cfg.gamma * g;
                rtg[t] = g;
            }
            batch_g.extend(rtg);
        }
        let n = batch_a.len();
        let mean = batch_g.iter().sum::<f64>() / n as f64;
        let sd = (batch_g.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
        let adv: Vec<f32> = batch_g
            .iter()
            .map(|g| ((g - mean) / (sd + 1e-8)) as f32)
            .collect();
        let dev = &Device::Cpu;
        let xs = Tensor::from_vec(batch_x, (n, dim), dev)?;
        let acts = Tensor::from_vec(batch_a, (n, 1), dev)?;
        let adv = Tensor::from_vec(adv, n, dev)?;
        let logp = candle_nn::ops::log_softmax(&net.forward(&xs)?, D::Minus1)?;
        let chosen = logp.gather(&acts, 1)?.squeeze(1)?;
        let mut loss = (chosen * adv)?.mean_all()?.neg()?;
        if cfg.entropy_coef > 0.0 {
            let entropy = (logp.exp()? * &logp)?.sum(1)?.mean_all()?.neg()?;
            loss = (loss - (entropy * cfg.entropy_coef)?)?;
        }
        clipped_step(&loss, &vars, &mut opt, cfg.max_grad_norm)?;
        updates += 1;
        let done = step >= cfg.steps;
        if cfg.validate_every_updates > 0 && (updates % cfg.validate_every_updates == 0 || done) {
            let v = crate::session::validate(source, &net, &norm, cfg.validate_episodes)?;
            if v >= best {
                best = v;
                best_weights = Some(net.weights()?);
            }
        }
        if step - last_report >= 1000 || done {
            last_report = step;
            progress(&Progress {
                step: step.min(cfg.steps),
                total: cfg.steps,
                episodes: episode,
                recent_mean: recent_mean(&returns, 20),
                best_validation: if best.is_finite() { best } else { f64::NAN },
            });
        }
    }
    let mlp = match best_weights {
        Some(w) => Mlp::from_weights(&spec, w)?,
        None => net,
    };
    Ok(TrainOutcome {
        mlp,
        norm,
        steps: step,
        episodes: episode,
        updates,
        final_train_mean: recent_mean(&returns, 20),
        scores: ScoreKind::Logits,
    })
}
