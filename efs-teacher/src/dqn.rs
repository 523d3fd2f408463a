//! (Double) DQN: experience replay, a hard-updated target network, an ε-greedy schedule,
//! Huber loss, gradient-norm clipping, optional n-step returns, and frozen observation
//! normalisation (from the warm-up steps, from fixed bounds, or none).

use candle_core::{Device, Tensor};
use rand::Rng as _;
use serde::{Deserialize, Serialize};

use crate::card::ScoreKind;
use crate::optim::{adam, clipped_step, huber};
use crate::session::{Progress, Streams, TrainOutcome, recent_mean, stream, train_episode_seed};
use crate::{Mlp, MlpSpec, ObsNorm, TeacherError};
use efs_core::env::source::{EnvSource, Single};

/// DQN hyper-parameters (double or plain, one-step or n-step).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DqnConfig {
    /// Hidden layer widths (ReLU).
    pub hidden: Vec<usize>,
    /// Adam learning rate.
    pub lr: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Minibatch size.
    pub batch: usize,
    /// Replay capacity (transitions).
    pub buffer: usize,
    /// Random-action steps before learning; their observations fix the normalisation.
    pub learning_starts: u64,
    /// Train every this many environment steps...
    pub train_freq: u64,
    /// ... with this many gradient steps.
    pub gradient_steps: u64,
    /// Copy the online network into the target network every this many environment steps.
    pub target_update_interval: u64,
    /// Fraction of the run over which ε decays linearly.
    pub exploration_fraction: f64,
    /// Initial ε.
    pub eps_start: f64,
    /// Final ε.
    pub eps_final: f64,
    /// Gradients are rescaled to at most this global L2 norm.
    pub max_grad_norm: f64,
    /// Environment steps.
    pub steps: u64,
    /// Validate the greedy policy every this many steps (0: never; keep the last network).
    pub validate_every: u64,
    /// Validation episodes.
    pub validate_episodes: usize,
    /// Double DQN (the online network picks the next action, the target network values it);
    /// `false`: the target network's maximum, as in the original DQN.
    #[serde(default = "yes")]
    pub double: bool,
    /// Fixed observation bounds `(low, high)` for the normalisation (mean = midpoint, std =
    /// half-width); `None` estimates it from the warm-up steps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obs_bounds: Option<(Vec<f64>, Vec<f64>)>,
    /// `false`: the network sees raw observations (identity normalisation; `obs_bounds` must
    /// then be `None`).
    #[serde(default = "yes", skip_serializing_if = "is_true")]
    pub normalise: bool,
    /// Multi-step returns: a transition's target is
    /// `r_t + γ r_{t+1} + … + γ^{n−1} r_{t+n−1} + γ^n V(s_{t+n})` with the bootstrap value
    /// `V` as above, shorter at an episode's end (no bootstrap after termination, a bootstrap
    /// from the last observation after truncation). 1: the one-step target.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub n_step: usize,
}

fn yes() -> bool {
    true
}

fn is_true(b: &bool) -> bool {
    *b
}

fn one() -> usize {
    1
}

fn is_one(n: &usize) -> bool {
    *n == 1
}

impl DqnConfig {
    /// Checks the settings are usable (sizes, schedules, normalisation).
    pub(crate) fn check(&self) -> Result<(), TeacherError> {
        let bad = |m: &str| Err(TeacherError::Config(m.into()));
        if self.batch == 0 || self.buffer < self.batch {
            return bad("batch must be ≥ 1 and buffer ≥ batch");
        }
        if self.train_freq == 0 || self.target_update_interval == 0 {
            return bad("train_freq and target_update_interval must be ≥ 1");
        }
        if !(self.lr > 0.0 && (0.0..=1.0).contains(&self.gamma)) {
            return bad("lr must be > 0 and gamma in [0, 1]");
        }
        if self.steps == 0 {
            return bad("steps must be ≥ 1");
        }
        if self.n_step == 0 {
            return bad("n_step must be ≥ 1");
        }
        if !self.normalise && self.obs_bounds.is_some() {
            return bad("obs_bounds needs normalise = true");
        }
        Ok(())
    }

    /// ε after `step` environment steps.
    pub fn epsilon(&self, step: u64) -> f64 {
        let span = self.exploration_fraction * self.steps as f64;
        if span <= 0.0 {
            return self.eps_final;
        }
        let t = (step as f64 / span).min(1.0);
        self.eps_start + t * (self.eps_final - self.eps_start)
    }
}

/// A transition in raw observations: obs, action, (discounted) return, next, the factor of
/// the bootstrap value (`γ^k`, 0 after termination).
type RawStep = (Vec<f64>, usize, f64, Vec<f64>, f64);

/// Builds `n`-step transitions from the steps of one episode at a time.
struct NStep {
    n: usize,
    gamma: f64,
    /// The episode's last (up to) `n` steps not yet emitted: obs, action, reward.
    pending: std::collections::VecDeque<(Vec<f64>, usize, f64)>,
}

impl NStep {
    fn new(n: usize, gamma: f64) -> NStep {
        NStep {
            n,
            gamma,
            pending: std::collections::VecDeque::with_capacity(n),
        }
    }

    /// The transition starting at the oldest pending step and ending with `next`.
    fn emit(&self, next: &[f64], terminated: bool) -> RawStep {
        let (obs, action, _) = &self.pending[0];
        let mut ret = 0.0;
        let mut g = 1.0;
        for (_, _, r) in &self.pending {
            ret += g * r;
            g *= self.gamma;
        }
        let discount = if terminated { 0.0 } else { g };
        (obs.clone(), *action, ret, next.to_vec(), discount)
    }

    /// Records the step `obs --action--> (reward, next)` and appends the transitions it
    /// completes to `out`: one once `n` steps are pending, and all pending ones when the
    /// episode ends (`terminated` or `truncated`).
    fn push(
        &mut self,
        step: (&[f64], usize, f64, &[f64]),
        terminated: bool,
        truncated: bool,
        out: &mut Vec<RawStep>,
    ) {
        let (obs, action, reward, next) = step;
        self.pending.push_back((obs.to_vec(), action, reward));
        if terminated || truncated {
            while !self.pending.is_empty() {
                out.push(self.emit(next, terminated));
                self.pending.pop_front();
            }
        } else if self.pending.len() == self.n {
            out.push(self.emit(next, false));
            self.pending.pop_front();
        }
    }
}

/// A ring buffer of transitions, f32.
struct Replay {
    dim: usize,
    cap: usize,
    len: usize,
    next: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<u32>,
    rewards: Vec<f32>,
    /// `γ^k` of the bootstrap (0 after termination) for n-step transitions; `1 − done` for
    /// one-step ones.
    not_done: Vec<f32>,
}

impl Replay {
    fn new(dim: usize, cap: usize) -> Replay {
        Replay {
            dim,
            cap,
            len: 0,
            next: 0,
            obs: vec![0.0; dim * cap],
            next_obs: vec![0.0; dim * cap],
            actions: vec![0; cap],
            rewards: vec![0.0; cap],
            not_done: vec![0.0; cap],
        }
    }

    /// Stores a transition; `not_done` is the factor of the bootstrap value as in
    /// [`Replay::not_done`].
    fn push(&mut self, obs: &[f32], action: usize, reward: f64, next: &[f32], not_done: f64) {
        let i = self.next;
        let d = self.dim;
        self.obs[i * d..(i + 1) * d].copy_from_slice(obs);
        self.next_obs[i * d..(i + 1) * d].copy_from_slice(next);
        self.actions[i] = action as u32;
        self.rewards[i] = reward as f32;
        self.not_done[i] = not_done as f32;
        self.next = (i + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }
}

struct Batch {
    obs: Tensor,
    next_obs: Tensor,
    actions: Tensor,
    rewards: Tensor,
    not_done: Tensor,
}

fn sample(
    replay: &Replay,
    n: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> candle_core::Result<Batch> {
    let d = replay.dim;
    let mut obs = Vec::with_capacity(n * d);
    let mut next_obs = Vec::with_capacity(n * d);
    let mut actions = Vec::with_capacity(n);
    let mut rewards = Vec::with_capacity(n);
    let mut not_done = Vec::with_capacity(n);
    for _ in 0..n {
        let i = rng.random_range(0..replay.len);
        obs.extend_from_slice(&replay.obs[i * d..(i + 1) * d]);
        next_obs.extend_from_slice(&replay.next_obs[i * d..(i + 1) * d]);
        actions.push(replay.actions[i]);
        rewards.push(replay.rewards[i]);
        not_done.push(replay.not_done[i]);
    }
    let dev = &Device::Cpu;
    Ok(Batch {
        obs: Tensor::from_vec(obs, (n, d), dev)?,
        next_obs: Tensor::from_vec(next_obs, (n, d), dev)?,
        actions: Tensor::from_vec(actions, (n, 1), dev)?,
        rewards: Tensor::from_vec(rewards, n, dev)?,
        not_done: Tensor::from_vec(not_done, n, dev)?,
    })
}

/// Trains a DQN (double if `cfg.double`) on the environments of `source` with `cfg` and
/// `seed`.
pub fn train(
    source: &dyn EnvSource,
    cfg: &DqnConfig,
    seed: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<TrainOutcome, TeacherError> {
    cfg.check()?;
    let mut e = Single::new(source)?;
    let dim = source.spec().obs_dim();
    let n_actions = source.spec().n_actions();
    let spec = MlpSpec {
        input: dim,
        hidden: cfg.hidden.clone(),
        output: n_actions,
    };
    let mut init_rng = stream(seed, Streams::Init);
    let mut explore = stream(seed, Streams::Explore);
    let mut replay_rng = stream(seed, Streams::Replay);
    let online = Mlp::init(&spec, &mut init_rng)?;
    let target = Mlp::from_weights(&spec, online.weights()?)?;
    let vars = online.vars();
    let mut opt = adam(vars.clone(), cfg.lr)?;

    // Warm-up: random actions; their raw observations fix the normalisation (unless it is
    // fixed by the bounds or switched off).
    let warm = cfg.learning_starts.min(cfg.steps);
    let fixed_norm = match (&cfg.obs_bounds, cfg.normalise) {
        (Some((low, high)), _) => {
            let n = ObsNorm::from_bounds(low, high)?;
            if n.dim() != dim {
                return Err(TeacherError::Config(format!(
                    "obs_bounds have {} components for {dim} observations",
                    n.dim()
                )));
            }
            Some(n)
        }
        (None, false) => Some(ObsNorm {
            source: "none: the network sees the raw observations".into(),
            ..ObsNorm::identity(dim)
        }),
        (None, true) => None,
    };
    let mut raw_rows: Vec<Vec<f64>> = Vec::with_capacity(warm as usize);
    let mut raw: Vec<RawStep> = Vec::with_capacity(warm as usize);
    let mut obs = vec![0.0; dim];
    let mut next = vec![0.0; dim];
    let mut episode: u64 = 0;
    let mut ep_return = 0.0;
    let mut returns: Vec<f64> = Vec::new();
    e.reset(train_episode_seed(seed, episode), &mut obs)?;
    let mut step: u64 = 0;
    let mut norm = fixed_norm.clone().unwrap_or_else(|| ObsNorm::identity(dim));
    let mut replay = Replay::new(dim, cfg.buffer);
    let (mut x, mut x2) = (Vec::new(), Vec::new());
    let mut nstep = NStep::new(cfg.n_step, cfg.gamma);
    let mut done_steps: Vec<RawStep> = Vec::new();
    let mut updates: u64 = 0;
    let mut best = f64::NEG_INFINITY;
    let mut best_weights = None;
    let report_every = 250;
    while step < cfg.steps {
        let action = if step < warm || explore.random::<f64>() < cfg.epsilon(step) {
            explore.random_range(0..n_actions)
        } else {
            norm.apply(&obs, &mut x);
            let s = online.forward_one(&x)?;
            let s: Vec<f64> = s.iter().map(|&v| f64::from(v)).collect();
            efs_core::ops::argmax(&s)
        };
        let r = e.step(action, &mut next)?;
        step += 1;
        ep_return += r.reward;
        if step <= warm {
            raw_rows.push(obs.clone());
        }
        // The transitions this step completes, in raw observations; the one-step case keeps
        // the bootstrap factor 1 − terminated (γ is applied in the target).
        if cfg.n_step == 1 {
            let not_done = if r.terminated { 0.0 } else { 1.0 };
            done_steps.push((obs.clone(), action, r.reward, next.clone(), not_done));
        } else {
            nstep.push(
                (&obs, action, r.reward, &next),
                r.terminated,
                r.truncated,
                &mut done_steps,
            );
        }
        if step <= warm && fixed_norm.is_none() {
            raw.append(&mut done_steps);
        } else {
            for (o, a, rew, n, d) in done_steps.drain(..) {
                norm.apply(&o, &mut x);
                norm.apply(&n, &mut x2);
                replay.push(&x, a, rew, &x2, d);
            }
        }
        if step == warm && fixed_norm.is_none() {
            norm = ObsNorm::estimate(
                &raw_rows,
                dim,
                &format!("mean and std of the {warm} random warm-up observations"),
            );
            for (o, a, rew, n, d) in raw.drain(..) {
                norm.apply(&o, &mut x);
                norm.apply(&n, &mut x2);
                replay.push(&x, a, rew, &x2, d);
            }
        }
        if r.terminated || r.truncated {
            returns.push(ep_return);
            ep_return = 0.0;
            episode += 1;
            e.reset(train_episode_seed(seed, episode), &mut obs)?;
        } else {
            obs.copy_from_slice(&next);
        }
        if step > warm && step % cfg.train_freq == 0 && replay.len >= cfg.batch {
            for _ in 0..cfg.gradient_steps {
                let b = sample(&replay, cfg.batch, &mut replay_rng)?;
                let q = online.forward(&b.obs)?.gather(&b.actions, 1)?.squeeze(1)?;
                let next_target = target.forward(&b.next_obs)?.detach();
                let next_q = if cfg.double {
                    let a_star = online.forward(&b.next_obs)?.detach().argmax_keepdim(1)?;
                    next_target.gather(&a_star, 1)?.squeeze(1)?
                } else {
                    next_target.max(1)?
                };
                let bootstrap = if cfg.n_step == 1 {
                    (next_q * b.not_done)?.affine(cfg.gamma, 0.0)?
                } else {
                    (next_q * b.not_done)?
                };
                let y = (b.rewards + bootstrap)?.detach();
                let loss = huber(&(q - y)?)?;
                clipped_step(&loss, &vars, &mut opt, cfg.max_grad_norm)?;
                updates += 1;
            }
        }
        if step % cfg.target_update_interval == 0 {
            target.copy_from(&online)?;
        }
        if cfg.validate_every > 0
            && step > warm
            && (step % cfg.validate_every == 0 || step == cfg.steps)
        {
            let v = crate::session::validate(source, &online, &norm, cfg.validate_episodes)?;
            if v >= best {
                best = v;
                best_weights = Some(online.weights()?);
            }
        }
        if step % report_every == 0 || step == cfg.steps {
            progress(&Progress {
                step,
                total: cfg.steps,
                episodes: episode,
                recent_mean: recent_mean(&returns, 20),
                best_validation: if best.is_finite() { best } else { f64::NAN },
            });
        }
    }
    let mlp = match best_weights {
        Some(w) => Mlp::from_weights(&spec, w)?,
        None => online,
    };
    if step <= warm && fixed_norm.is_none() {
        norm = ObsNorm::estimate(
            &raw_rows,
            dim,
            &format!("mean and std of the {step} random warm-up observations"),
        );
    }
    Ok(TrainOutcome {
        mlp,
        norm,
        steps: step,
        episodes: episode,
        updates,
        final_train_mean: recent_mean(&returns, 20),
        scores: ScoreKind::QValues,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(n: usize, steps: &[(f64, bool, bool)]) -> Vec<RawStep> {
        let mut acc = NStep::new(n, 0.5);
        let mut out = Vec::new();
        for (t, &(r, term, trunc)) in steps.iter().enumerate() {
            let obs = [t as f64];
            let next = [t as f64 + 1.0];
            acc.push((&obs, t, r, &next), term, trunc, &mut out);
        }
        out
    }

    #[test]
    fn n_step_returns_and_episode_ends() {
        // Mid-episode: each transition sums n rewards and bootstraps with γ^n from s_{t+n}.
        let out = run(
            3,
            &[
                (1.0, false, false),
                (2.0, false, false),
                (4.0, false, false),
            ],
        );
        assert_eq!(
            out,
            vec![(vec![0.0], 0, 1.0 + 0.5 * 2.0 + 0.25 * 4.0, vec![3.0], 0.125)]
        );
        // Termination flushes every pending step without a bootstrap.
        let out = run(
            3,
            &[(1.0, false, false), (2.0, false, false), (4.0, true, false)],
        );
        assert_eq!(
            out,
            vec![
                (vec![0.0], 0, 3.0, vec![3.0], 0.0),
                (vec![1.0], 1, 4.0, vec![3.0], 0.0),
                (vec![2.0], 2, 4.0, vec![3.0], 0.0),
            ]
        );
        // Truncation flushes them with shorter horizons, bootstrapping from the last
        // observation.
        let out = run(
            3,
            &[(1.0, false, false), (2.0, false, false), (4.0, false, true)],
        );
        assert_eq!(
            out,
            vec![
                (vec![0.0], 0, 3.0, vec![3.0], 0.125),
                (vec![1.0], 1, 4.0, vec![3.0], 0.25),
                (vec![2.0], 2, 4.0, vec![3.0], 0.5),
            ]
        );
        // A long episode emits one transition per step once n are pending.
        let steps = vec![(1.0, false, false); 6];
        let out = run(2, &steps);
        assert_eq!(out.len(), 5);
        assert!(out.iter().all(|t| t.2 == 1.5 && t.4 == 0.25));
        assert_eq!(out[4].0, vec![4.0]);
        assert_eq!(out[4].3, vec![6.0]);
    }
}
