//! TD3 (twin delayed deep deterministic policy gradient, Fujimoto et al. 2018) for
//! continuous-action environments, as Stable-Baselines3 implements it: a deterministic actor,
//! two critics `Q(s, a)` with Polyak-averaged target networks, the clipped double-Q target,
//! target policy smoothing, and actor and target updates every `policy_delay` critic updates.
//!
//! **Actions in the unit box.** As in SB3, the actor's network ends in a linear layer whose
//! `tanh` is the action scaled to `[−1, 1]` per dimension; the critics, the replay buffer, the
//! exploration noise and the target smoothing noise all live in that scaled space, and the
//! environment receives `low + (u + 1)/2 · (high − low)`. So noise settings are fractions of
//! the half-range. The trained actor is returned as a plain [`Mlp`] (its outputs are the
//! pre-`tanh` values); [`actor_commands`] turns them into commands.
//!
//! **Determinism.** Every random draw comes from a ChaCha8 stream of the run seed: the
//! initial weights (actor, critic 1, critic 2, in that order) from [`Streams::Init`], the
//! warm-up actions and exploration noise from [`Streams::Explore`], the minibatch indices from
//! [`Streams::Replay`], the target smoothing noise from stream [`SMOOTHING_STREAM`]; training
//! episode `k` is reset with [`train_episode_seed`]`(seed, k)`. Candle's CPU matmul splits
//! its output tiles over threads (gemm 0.19) but sums every tile in the same order, whatever
//! the thread count, so a seed gives the same weights with any `RAYON_NUM_THREADS`
//! (`tests/td3.rs` checks 1 and 2). The Gaussian draws use Box–Muller with the platform's
//! `ln` and `cos`, so bits are promised on one machine, not across libms.
//! No observation normalisation: Pendulum's observations are already of unit scale.

use candle_core::{Device, Tensor};
use candle_nn::{AdamW, Optimizer as _};
use rand::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::optim::adam;
use crate::session::{Progress, Streams, recent_mean, stream, train_episode_seed};
use crate::{Mlp, MlpSpec, TeacherError};
use efs_core::env::{Env, EnvOptions};

/// The ChaCha8 stream number of the target policy smoothing noise (after
/// [`Streams::Init`], [`Streams::Explore`] and [`Streams::Replay`]).
pub const SMOOTHING_STREAM: u64 = 4;

/// The exploration noise added to the actor's scaled action (in `[−1, 1]` units, i.e. as a
/// fraction of each command's half-range) before it is clipped back into the box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ExplorationNoise {
    /// Independent Gaussian noise with this standard deviation every step (SB3's
    /// `NormalActionNoise`).
    Normal {
        /// Standard deviation.
        std: f64,
    },
    /// Ornstein–Uhlenbeck noise, reset to 0 at every episode's start (SB3's
    /// `OrnsteinUhlenbeckActionNoise`): `x ← x − θ·x·dt + σ·√dt·N(0, 1)`.
    OrnsteinUhlenbeck {
        /// σ.
        sigma: f64,
        /// θ (SB3: 0.15).
        theta: f64,
        /// dt (SB3: 0.01).
        dt: f64,
    },
}

/// TD3 hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Td3Config {
    /// Hidden layer widths (ReLU) of the actor and of each critic.
    pub hidden: Vec<usize>,
    /// Adam learning rate of the actor.
    pub actor_lr: f64,
    /// Adam learning rate of the critics (one optimiser over both).
    pub critic_lr: f64,
    /// Discount factor.
    pub gamma: f64,
    /// Polyak factor of the target updates: `target ← (1 − τ)·target + τ·online`.
    pub tau: f64,
    /// Minibatch size.
    pub batch: usize,
    /// Replay capacity (transitions).
    pub buffer: usize,
    /// Steps with uniformly random actions in the bounds before the actor acts and learns.
    pub learning_starts: u64,
    /// Train every this many environment steps...
    pub train_freq: u64,
    /// ... with this many gradient steps (critic updates).
    pub gradient_steps: u64,
    /// The actor and the targets are updated every this many critic updates.
    pub policy_delay: u64,
    /// Standard deviation of the target policy smoothing noise (scaled units).
    pub target_policy_noise: f64,
    /// The smoothing noise is clipped to `±target_noise_clip` (scaled units).
    pub target_noise_clip: f64,
    /// Exploration noise after the warm-up (scaled units).
    pub exploration: ExplorationNoise,
    /// Environment steps.
    pub steps: u64,
}

impl Td3Config {
    /// Pendulum-v1: rl-baselines3-zoo's `td3.yml` (20 000 steps, γ = 0.98, buffer 200 000,
    /// lr 1e-3, Gaussian noise 0.1, one gradient step per step, batch 256 as SB3's default)
    /// with two changes for time on a CPU: hidden layers `[64, 64]` instead of `[400, 300]`
    /// and 1 000 warm-up steps instead of 10 000 (so 19 000 updates). Measured on 2 cores
    /// (test profile): 131 s in `tests/td3.rs` beside the other tests, four seeds at once with
    /// `RAYON_NUM_THREADS=1` in 292 s (these small matmuls lose more to threading than they
    /// gain: 5 000 steps took 11 s with one thread, 16 s with two, 19 s unset); mean returns
    /// −154 to −160 over seeds 1..=4 on the 20 unseen episodes 1 000 000..1 000 019. With
    /// 15 000 steps one seed of three stayed at −650.
    pub fn pendulum() -> Td3Config {
        Td3Config {
            hidden: vec![64, 64],
            actor_lr: 1e-3,
            critic_lr: 1e-3,
            gamma: 0.98,
            tau: 0.005,
            batch: 256,
            buffer: 200_000,
            learning_starts: 1_000,
            train_freq: 1,
            gradient_steps: 1,
            policy_delay: 2,
            target_policy_noise: 0.2,
            target_noise_clip: 0.5,
            exploration: ExplorationNoise::Normal { std: 0.1 },
            steps: 20_000,
        }
    }

    /// MountainCarContinuous-v0: rl-baselines3-zoo's `td3.yml` (Ornstein–Uhlenbeck noise
    /// σ = 0.5, batch 256, lr 1e-3, γ = 0.99, SB3's buffer of 10⁶ and 100 warm-up steps) with
    /// hidden layers `[64, 64]` instead of `[400, 300]` and 200 000 steps instead of 300 000,
    /// to keep a CPU run in minutes. Measured with seed 0 and `RAYON_NUM_THREADS=1` (release
    /// build, beside another run): 100 000 steps took 668 s and reached the flag in every one
    /// of the 100 evaluation episodes, mean return 91.27 (min 90.69); 200 000 steps took
    /// 856 s, mean 93.95 (min 93.57, std 0.12): the same start, a more frugal push.
    pub fn mountaincar_continuous() -> Td3Config {
        Td3Config {
            hidden: vec![64, 64],
            gamma: 0.99,
            buffer: 1_000_000,
            learning_starts: 100,
            exploration: ExplorationNoise::OrnsteinUhlenbeck {
                sigma: 0.5,
                theta: 0.15,
                dt: 1e-2,
            },
            steps: 200_000,
            ..Td3Config::pendulum()
        }
    }

    /// The defaults of a continuous-action environment id (`pendulum`,
    /// `mountaincar-continuous`).
    pub fn for_env(env_id: &str) -> Result<Td3Config, TeacherError> {
        match env_id {
            efs_core::env::pendulum::ID => Ok(Td3Config::pendulum()),
            efs_core::env::mountaincar_continuous::ID => Ok(Td3Config::mountaincar_continuous()),
            _ => Err(TeacherError::Config(format!(
                "no TD3 defaults for `{env_id}` (known: pendulum, mountaincar-continuous)"
            ))),
        }
    }

    /// Checks that the settings are usable: positive sizes and rates, a discount in
    /// `[0, 1]`, `τ` in `(0, 1]`, finite non-negative noise.
    pub fn check(&self) -> Result<(), TeacherError> {
        let bad = |m: String| Err(TeacherError::Config(format!("td3: {m}")));
        if self.hidden.contains(&0) {
            return bad(format!("hidden widths must be ≥ 1, got {:?}", self.hidden));
        }
        for (name, lr) in [("actor_lr", self.actor_lr), ("critic_lr", self.critic_lr)] {
            if !(lr.is_finite() && lr > 0.0) {
                return bad(format!("{name} must be finite and > 0, got {lr}"));
            }
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad(format!("gamma must be in [0, 1], got {}", self.gamma));
        }
        if !(self.tau > 0.0 && self.tau <= 1.0) {
            return bad(format!("tau must be in (0, 1], got {}", self.tau));
        }
        if self.batch == 0 || self.buffer < self.batch {
            return bad(format!(
                "batch must be ≥ 1 and buffer ≥ batch, got batch {} and buffer {}",
                self.batch, self.buffer
            ));
        }
        for (name, v) in [
            ("train_freq", self.train_freq),
            ("gradient_steps", self.gradient_steps),
            ("policy_delay", self.policy_delay),
            ("steps", self.steps),
        ] {
            if v == 0 {
                return bad(format!("{name} must be ≥ 1"));
            }
        }
        let noise = match self.exploration {
            ExplorationNoise::Normal { std } => vec![("exploration std", std)],
            ExplorationNoise::OrnsteinUhlenbeck { sigma, theta, dt } => {
                if !(theta > 0.0 && dt > 0.0 && theta.is_finite() && dt.is_finite()) {
                    return bad(format!(
                        "Ornstein-Uhlenbeck theta and dt must be finite and > 0, got {theta} and {dt}"
                    ));
                }
                vec![("exploration sigma", sigma)]
            }
        };
        for (name, v) in noise.into_iter().chain([
            ("target_policy_noise", self.target_policy_noise),
            ("target_noise_clip", self.target_noise_clip),
        ]) {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be finite and ≥ 0, got {v}"));
            }
        }
        Ok(())
    }
}

/// What [`train_td3`] hands back.
#[derive(Debug)]
pub struct Td3Outcome {
    /// The trained actor (the last one): outputs before `tanh`, see [`actor_commands`].
    pub actor: Mlp,
    /// The command bounds it was trained for, `[low, high]` per output.
    pub bounds: Vec<[f64; 2]>,
    /// Environment steps taken.
    pub steps: u64,
    /// The return of every finished training episode, in order.
    pub returns: Vec<f64>,
    /// Critic updates (gradient steps).
    pub critic_updates: u64,
    /// Actor (and target) updates.
    pub actor_updates: u64,
    /// Mean of the last (up to) 20 training episodes (NaN if none finished).
    pub final_train_mean: f64,
}

/// The command of `actor` for the raw observation `obs`: per output `j`,
/// `u = tanh(score_j)` and `low_j + (u + 1)·(high_j − low_j)/2`, all in f32 (the network's
/// type, as a deployed binary32 controller computes it), then widened to f64. The scores are
/// [`Mlp::forward_one`]'s. A wrong observation length or a bounds list that does not match the
/// outputs is a [`TeacherError::Shape`].
pub fn actor_commands(
    actor: &Mlp,
    bounds: &[[f64; 2]],
    obs: &[f64],
) -> Result<Vec<f64>, TeacherError> {
    if bounds.len() != actor.spec().output {
        return Err(TeacherError::Shape(format!(
            "the actor has {} outputs but {} command bounds were given",
            actor.spec().output,
            bounds.len()
        )));
    }
    let x: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
    let scores = actor.forward_one(&x)?;
    Ok(scores
        .iter()
        .zip(bounds)
        .map(|(&s, &[low, high])| {
            let (low, high) = (low as f32, high as f32);
            f64::from(low + (s.tanh() + 1.0) * (0.5 * (high - low)))
        })
        .collect())
}

/// Per-episode returns of `actor` (deterministic, no noise, through [`actor_commands`]) on
/// `episodes` episodes of `env_id` (default options) reset with seeds
/// `first_seed..first_seed + episodes`, in order.
pub fn evaluate_actor(
    env_id: &str,
    actor: &Mlp,
    first_seed: u64,
    episodes: usize,
) -> Result<Vec<f64>, TeacherError> {
    let mut env = efs_core::env::make(env_id, &EnvOptions::default())?;
    let bounds = continuous_bounds(env.as_ref())?;
    let mut obs = vec![0.0; env.obs_dim()];
    let mut returns = Vec::with_capacity(episodes);
    for k in 0..episodes as u64 {
        env.reset(Some(first_seed.wrapping_add(k)), &mut obs);
        let mut total = 0.0;
        loop {
            let command = actor_commands(actor, bounds, &obs)?;
            let r = env.step_command(&command, &mut obs)?;
            total += r.reward;
            if r.terminated || r.truncated {
                break;
            }
        }
        returns.push(total);
    }
    Ok(returns)
}

/// The mean of `returns` (NaN when empty).
pub fn mean(returns: &[f64]) -> f64 {
    returns.iter().sum::<f64>() / returns.len() as f64
}

/// The command bounds of a continuous-action environment, checked finite with low < high.
fn continuous_bounds(env: &dyn Env) -> Result<&'static [[f64; 2]], TeacherError> {
    let bounds = env.action_bounds().ok_or_else(|| {
        TeacherError::Config(format!(
            "`{}` has discrete actions; TD3 needs a continuous-action environment \
             (pendulum, mountaincar-continuous)",
            env.id()
        ))
    })?;
    if bounds
        .iter()
        .any(|&[l, h]| !(l.is_finite() && h.is_finite() && l < h))
    {
        return Err(TeacherError::Config(format!(
            "`{}`: TD3 needs finite command bounds with low < high, got {bounds:?}",
            env.id()
        )));
    }
    Ok(bounds)
}

/// A standard normal draw (Box–Muller, one value per pair of uniforms).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1 = 1.0 - rng.random::<f64>(); // in (0, 1]: ln is finite
    let u2 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The exploration noise process of one run.
struct Noise {
    kind: ExplorationNoise,
    /// The Ornstein–Uhlenbeck state, one per command component.
    state: Vec<f64>,
}

impl Noise {
    fn new(kind: &ExplorationNoise, dim: usize) -> Noise {
        Noise {
            kind: kind.clone(),
            state: vec![0.0; dim],
        }
    }

    /// Back to the process's start (at each episode's start).
    fn reset(&mut self) {
        self.state.iter_mut().for_each(|x| *x = 0.0);
    }

    /// The next noise value of component `j`.
    fn draw(&mut self, j: usize, rng: &mut ChaCha8Rng) -> f64 {
        match self.kind {
            ExplorationNoise::Normal { std } => std * normal(rng),
            ExplorationNoise::OrnsteinUhlenbeck { sigma, theta, dt } => {
                let x = self.state[j];
                let next = x + theta * (0.0 - x) * dt + sigma * dt.sqrt() * normal(rng);
                self.state[j] = next;
                next
            }
        }
    }
}

/// A ring buffer of transitions, f32; actions in scaled units.
struct Replay {
    obs_dim: usize,
    act_dim: usize,
    cap: usize,
    len: usize,
    next: usize,
    obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    next_obs: Vec<f32>,
    /// 0 after termination, else 1 (truncation bootstraps, as SB3's timeout handling).
    not_done: Vec<f32>,
}

impl Replay {
    fn new(obs_dim: usize, act_dim: usize, cap: usize) -> Replay {
        Replay {
            obs_dim,
            act_dim,
            cap,
            len: 0,
            next: 0,
            obs: vec![0.0; obs_dim * cap],
            actions: vec![0.0; act_dim * cap],
            rewards: vec![0.0; cap],
            next_obs: vec![0.0; obs_dim * cap],
            not_done: vec![0.0; cap],
        }
    }

    fn push(&mut self, obs: &[f64], action: &[f64], reward: f64, next: &[f64], terminated: bool) {
        let (i, d, a) = (self.next, self.obs_dim, self.act_dim);
        let narrow = |dst: &mut [f32], src: &[f64]| {
            dst.iter_mut().zip(src).for_each(|(o, &v)| *o = v as f32);
        };
        narrow(&mut self.obs[i * d..(i + 1) * d], obs);
        narrow(&mut self.next_obs[i * d..(i + 1) * d], next);
        narrow(&mut self.actions[i * a..(i + 1) * a], action);
        self.rewards[i] = reward as f32;
        self.not_done[i] = if terminated { 0.0 } else { 1.0 };
        self.next = (i + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }

    /// `n` transitions drawn uniformly with replacement.
    fn sample(&self, n: usize, rng: &mut ChaCha8Rng) -> candle_core::Result<Batch> {
        let (d, a) = (self.obs_dim, self.act_dim);
        let mut obs = Vec::with_capacity(n * d);
        let mut next_obs = Vec::with_capacity(n * d);
        let mut actions = Vec::with_capacity(n * a);
        let mut rewards = Vec::with_capacity(n);
        let mut not_done = Vec::with_capacity(n);
        for _ in 0..n {
            let i = rng.random_range(0..self.len);
            obs.extend_from_slice(&self.obs[i * d..(i + 1) * d]);
            next_obs.extend_from_slice(&self.next_obs[i * d..(i + 1) * d]);
            actions.extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            rewards.push(self.rewards[i]);
            not_done.push(self.not_done[i]);
        }
        let dev = &Device::Cpu;
        Ok(Batch {
            obs: Tensor::from_vec(obs, (n, d), dev)?,
            actions: Tensor::from_vec(actions, (n, a), dev)?,
            rewards: Tensor::from_vec(rewards, n, dev)?,
            next_obs: Tensor::from_vec(next_obs, (n, d), dev)?,
            not_done: Tensor::from_vec(not_done, n, dev)?,
        })
    }
}

struct Batch {
    obs: Tensor,
    actions: Tensor,
    rewards: Tensor,
    next_obs: Tensor,
    not_done: Tensor,
}

/// The six networks and two optimisers of a TD3 run.
struct Nets {
    actor: Mlp,
    actor_target: Mlp,
    critics: [Mlp; 2],
    critic_targets: [Mlp; 2],
    actor_opt: AdamW,
    critic_opt: AdamW,
}

impl Nets {
    /// Fresh networks: actor, critic 1, critic 2 drawn in that order from `rng`; each target
    /// a copy of its network.
    fn init(
        obs_dim: usize,
        act_dim: usize,
        cfg: &Td3Config,
        rng: &mut ChaCha8Rng,
    ) -> Result<Nets, TeacherError> {
        let actor_spec = MlpSpec {
            input: obs_dim,
            hidden: cfg.hidden.clone(),
            output: act_dim,
        };
        let critic_spec = MlpSpec {
            input: obs_dim + act_dim,
            hidden: cfg.hidden.clone(),
            output: 1,
        };
        let actor = Mlp::init(&actor_spec, rng)?;
        let critics = [Mlp::init(&critic_spec, rng)?, Mlp::init(&critic_spec, rng)?];
        let copy = |m: &Mlp| Mlp::from_weights(m.spec(), m.weights()?);
        let actor_target = copy(&actor)?;
        let critic_targets = [copy(&critics[0])?, copy(&critics[1])?];
        let actor_opt = adam(actor.vars(), cfg.actor_lr)?;
        let critic_vars = critics.iter().flat_map(Mlp::vars).collect();
        let critic_opt = adam(critic_vars, cfg.critic_lr)?;
        Ok(Nets {
            actor,
            actor_target,
            critics,
            critic_targets,
            actor_opt,
            critic_opt,
        })
    }

    /// One critic update on `b`; with `update_actor`, then one actor update and the Polyak
    /// step of every target. The smoothing noise is drawn on every call (as SB3 does).
    fn gradient_step(
        &mut self,
        b: &Batch,
        cfg: &Td3Config,
        smoothing: &mut ChaCha8Rng,
        update_actor: bool,
    ) -> Result<(), TeacherError> {
        let (n, act_dim) = b.actions.dims2()?;
        let clip = cfg.target_noise_clip;
        let noise: Vec<f32> = (0..n * act_dim)
            .map(|_| (cfg.target_policy_noise * normal(smoothing)).clamp(-clip, clip) as f32)
            .collect();
        let noise = Tensor::from_vec(noise, (n, act_dim), &Device::Cpu)?;
        // The clipped double-Q target with target policy smoothing (no gradient).
        let next_a =
            (self.actor_target.forward(&b.next_obs)?.tanh()? + noise)?.clamp(-1f32, 1f32)?;
        let next_x = Tensor::cat(&[&b.next_obs, &next_a], 1)?;
        let q1 = self.critic_targets[0].forward(&next_x)?.squeeze(1)?;
        let q2 = self.critic_targets[1].forward(&next_x)?.squeeze(1)?;
        let bootstrap = (q1.minimum(&q2)? * &b.not_done)?.affine(cfg.gamma, 0.0)?;
        let y = (&b.rewards + bootstrap)?.detach();
        // Both critics regress on it: the sum of their mean squared errors.
        let x = Tensor::cat(&[&b.obs, &b.actions], 1)?;
        let mse = |critic: &Mlp| (critic.forward(&x)?.squeeze(1)? - &y)?.sqr()?.mean_all();
        let loss = (mse(&self.critics[0])? + mse(&self.critics[1])?)?;
        self.critic_opt.step(&loss.backward()?)?;
        if update_actor {
            let a = self.actor.forward(&b.obs)?.tanh()?;
            let q = self.critics[0].forward(&Tensor::cat(&[&b.obs, &a], 1)?)?;
            let actor_loss = q.mean_all()?.neg()?;
            // Only the actor's variables step; the critic's gradients are dropped.
            self.actor_opt.step(&actor_loss.backward()?)?;
            for (target, online) in self.critic_targets.iter().zip(&self.critics) {
                polyak(target, online, cfg.tau)?;
            }
            polyak(&self.actor_target, &self.actor, cfg.tau)?;
        }
        Ok(())
    }
}

/// `target ← (1 − τ)·target + τ·online`, variable by variable (SB3's `polyak_update`).
fn polyak(target: &Mlp, online: &Mlp, tau: f64) -> candle_core::Result<()> {
    for (t, o) in target.vars().iter().zip(online.vars()) {
        let mixed = (t.as_tensor().affine(1.0 - tau, 0.0)? + o.as_tensor().affine(tau, 0.0)?)?;
        t.set(&mixed)?;
    }
    Ok(())
}

/// Trains a TD3 actor on `env_id` (default options; `pendulum` or
/// `mountaincar-continuous`) with `config` and `seed`. `progress` is called every 250 steps
/// and at the end.
pub fn train_td3(
    env_id: &str,
    config: &Td3Config,
    seed: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Td3Outcome, TeacherError> {
    config.check()?;
    let mut env = efs_core::env::make(env_id, &EnvOptions::default())?;
    train_td3_on(env.as_mut(), config, seed, progress)
}

/// [`train_td3`] on a given environment instance (any continuous-action [`Env`]).
pub fn train_td3_on(
    env: &mut dyn Env,
    config: &Td3Config,
    seed: u64,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Td3Outcome, TeacherError> {
    config.check()?;
    let bounds = continuous_bounds(env)?;
    let (obs_dim, act_dim) = (env.obs_dim(), bounds.len());
    let mut nets = Nets::init(obs_dim, act_dim, config, &mut stream(seed, Streams::Init))?;
    let mut explore = stream(seed, Streams::Explore);
    let mut replay_rng = stream(seed, Streams::Replay);
    let mut smoothing = ChaCha8Rng::seed_from_u64(seed);
    smoothing.set_stream(SMOOTHING_STREAM);
    let mut noise = Noise::new(&config.exploration, act_dim);
    let mut replay = Replay::new(obs_dim, act_dim, config.buffer);
    let (mut obs, mut next) = (vec![0.0; obs_dim], vec![0.0; obs_dim]);
    let (mut unit, mut command) = (vec![0.0; act_dim], vec![0.0; act_dim]);
    let mut returns = Vec::new();
    let (mut episode, mut ep_return) = (0u64, 0.0);
    let (mut critic_updates, mut actor_updates) = (0u64, 0u64);
    env.reset(Some(train_episode_seed(seed, episode)), &mut obs);
    for step in 1..=config.steps {
        // The scaled action: uniform during the warm-up, else the actor's; noise added and
        // the sum clipped into the box, as SB3's `_sample_action`.
        if step <= config.learning_starts {
            unit.iter_mut()
                .for_each(|u| *u = 2.0 * explore.random::<f64>() - 1.0);
        } else {
            let x: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
            let scores = nets.actor.forward_one(&x)?;
            unit.iter_mut()
                .zip(&scores)
                .for_each(|(u, s)| *u = f64::from(s.tanh()));
        }
        for (j, (u, c)) in unit.iter_mut().zip(&mut command).enumerate() {
            *u = (*u + noise.draw(j, &mut explore)).clamp(-1.0, 1.0);
            let [low, high] = bounds[j];
            *c = low + 0.5 * (*u + 1.0) * (high - low);
        }
        let r = env.step_command(&command, &mut next)?;
        ep_return += r.reward;
        replay.push(&obs, &unit, r.reward, &next, r.terminated);
        if r.terminated || r.truncated {
            returns.push(ep_return);
            ep_return = 0.0;
            episode += 1;
            noise.reset();
            env.reset(Some(train_episode_seed(seed, episode)), &mut obs);
        } else {
            obs.copy_from_slice(&next);
        }
        if step > config.learning_starts
            && step % config.train_freq == 0
            && replay.len >= config.batch
        {
            for _ in 0..config.gradient_steps {
                let b = replay.sample(config.batch, &mut replay_rng)?;
                critic_updates += 1;
                let update_actor = critic_updates % config.policy_delay == 0;
                nets.gradient_step(&b, config, &mut smoothing, update_actor)?;
                actor_updates += u64::from(update_actor);
            }
        }
        if step % 250 == 0 || step == config.steps {
            progress(&Progress {
                step,
                total: config.steps,
                episodes: episode,
                recent_mean: recent_mean(&returns, 20),
                best_validation: f64::NAN,
            });
        }
    }
    Ok(Td3Outcome {
        actor: nets.actor,
        bounds: bounds.to_vec(),
        steps: config.steps,
        final_train_mean: recent_mean(&returns, 20),
        returns,
        critic_updates,
        actor_updates,
    })
}
