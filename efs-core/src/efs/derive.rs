//! The derivation pipeline: operator search, evolution, simplification, evaluation and the
//! choice of the policy to ship.

use std::time::{Duration, Instant};

use super::opsearch::{self, GaParams, OpSearch};
use super::simplify::{self, Level, Ranked};
use super::{
    EfsError, EfsParams, Evolution, Fitted, PolicyMeta, Samples, ValidEfsParams, evolve_all,
    fit_policy,
};
use crate::env::{self, EnvOptions};
use crate::ops::Op;
use crate::policy::ValidPolicy;

/// Everything `derive` needs besides the data.
#[derive(Debug, Clone)]
pub struct DeriveConfig {
    /// The environment to evaluate in (`None`: imitation only).
    pub env: Option<String>,
    /// How to build it.
    pub env_options: EnvOptions,
    /// EFS settings; `operators` is the set used when the operator search is off, and the
    /// universe the search draws from otherwise.
    pub efs: EfsParams,
    /// The operator search (`None`: use `efs.operators` as is).
    pub opsearch: Option<GaParams>,
    /// Evaluation episodes (paper: 100).
    pub episodes: usize,
    /// Seed of the first evaluation episode.
    pub eval_seed: u64,
    /// Seed of the first episode used to score operator sets (kept apart from the final
    /// evaluation's seeds, so that the search cannot overfit them).
    pub search_seed: u64,
    /// The run's seed: every random choice derives from it.
    pub seed: u64,
    /// Independent final evolutions (restart i > 0 uses seed `seed + i·2⁴⁸`). With more than
    /// one, each restart's levels are scored on the validation episodes and the restart with
    /// the best level ships; its level is then chosen on the evaluation episodes as usual.
    /// 1 is the paper's protocol.
    pub restarts: usize,
    /// Seed of the first episode used to choose among restarts (kept apart from the
    /// evaluation's and the operator search's seeds, so that the choice cannot overfit the
    /// episodes the shipped reward is measured on).
    pub validation_seed: u64,
    /// Episodes each restart's levels are scored on (only with more than one restart).
    pub validation_episodes: usize,
}

impl DeriveConfig {
    /// The paper's protocol for an environment: 50 generations, 10 features of size at most
    /// 8, operator search with 2/5 of the generations on 1/5 of the episodes, 100 evaluation
    /// episodes on seeds 0..99.
    pub fn paper(env: Option<&str>, seed: u64) -> DeriveConfig {
        DeriveConfig {
            env: env.map(str::to_owned),
            env_options: protocol_env_options(env.unwrap_or("none")),
            efs: EfsParams::default(),
            opsearch: Some(GaParams::default()),
            episodes: 100,
            eval_seed: 0,
            search_seed: 500_000,
            seed,
            restarts: 1,
            validation_seed: 1_000_000,
            validation_episodes: 100,
        }
    }
}

impl DeriveConfig {
    /// Refuses settings that would make the pipeline meaningless (checked by [`derive`]
    /// before any work).
    pub fn check(&self) -> Result<(), EfsError> {
        if self.restarts == 0 {
            return Err(EfsError::Param("restarts must be at least 1".into()));
        }
        if self.env.is_some() && self.episodes == 0 {
            return Err(EfsError::Param(
                "episodes must be at least 1 to evaluate in the environment".into(),
            ));
        }
        if self.env.is_some() && self.restarts > 1 && self.validation_episodes == 0 {
            return Err(EfsError::Param(
                "validation_episodes must be at least 1 to choose among restarts".into(),
            ));
        }
        Ok(())
    }
}

/// The environment options of the paper's protocol: CartPole runs to 1001 steps, the
/// Industrial Benchmark at setpoint 50 with returns as Σ −cost/100.
pub fn protocol_env_options(env: &str) -> EnvOptions {
    EnvOptions {
        max_steps: (env == "cartpole").then_some(1001),
        ib_reward_scale: 0.01,
        ..EnvOptions::default()
    }
}

/// Progress events of the pipeline, for progress bars.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// A stage starts with this many steps.
    Start(&'static str, u64),
    /// One step of the current stage is done.
    Tick,
    /// The current stage is over.
    Finish,
}

/// The outcome of [`derive`].
#[derive(Debug, Clone)]
pub struct Derived {
    /// The operator search, when it ran.
    pub opsearch: Option<OpSearch>,
    /// The operator set used.
    pub operators: Vec<Op>,
    /// The evolution with that set.
    pub evolution: Evolution,
    /// Per action, the evolved features ranked by p-value.
    pub ranking: Vec<Vec<Ranked>>,
    /// The simplification series `k = 0..=K`.
    pub levels: Vec<Level>,
    /// Index into `levels` of the shipped policy.
    pub chosen: usize,
    /// With restarts, each restart's score on the validation episodes: the mean reward of
    /// its best level (or that level's held-out imitation error without an environment).
    /// Empty with a single restart.
    pub restart_scores: Vec<f64>,
    /// The restart that ships.
    pub chosen_restart: usize,
    /// Wall time per stage.
    pub timings: Vec<(&'static str, Duration)>,
}

impl Derived {
    /// The shipped policy.
    pub fn policy(&self) -> &ValidPolicy {
        &self.levels[self.chosen].fitted.policy
    }
}

/// Mean return of `policy` over `episodes` episodes from `seed`.
pub fn evaluate(
    id: &str,
    opts: &EnvOptions,
    policy: &ValidPolicy,
    episodes: usize,
    seed: u64,
) -> Result<f64, EfsError> {
    let make = || env::make(id, opts).expect("environment options were checked");
    env::make(id, opts).map_err(|e| EfsError::Param(e.to_string()))?;
    let r = env::rollout::rollout(&make, &|o: &[f64]| policy.act(o), episodes, seed)
        .map_err(|e| EfsError::Data(format!("evaluation failed: {e}")))?;
    Ok(r.mean_return())
}

/// Runs the whole pipeline on behaviour data.
pub fn derive(
    cfg: &DeriveConfig,
    data: &Samples<'_>,
    meta: &PolicyMeta,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<Derived, EfsError> {
    cfg.check()?;
    let mut timings = Vec::new();
    if let Some(id) = &cfg.env {
        env::make(id, &cfg.env_options).map_err(|e| EfsError::Param(e.to_string()))?;
    }
    let base = cfg.efs.check()?;
    // 1. Operator search.
    let mut opsearch_result = None;
    let operators = match (&cfg.opsearch, &cfg.env) {
        (Some(ga), Some(id)) => {
            let t = Instant::now();
            let short = EfsParams {
                generations: (cfg.efs.generations * 2).div_ceil(5),
                ..cfg.efs.clone()
            };
            let episodes = cfg.episodes.div_ceil(5);
            let evaluations = (ga.population * (ga.generations + 1)) as u64;
            progress(Event::Start("operator search", evaluations));
            let fitness = |ops: &[Op], seed: u64| -> f64 {
                let score = (|| {
                    let p = EfsParams {
                        operators: ops.to_vec(),
                        ..short.clone()
                    }
                    .check()?;
                    let evo = evolve_all(data, &p, seed)?;
                    let m = PolicyMeta {
                        operators: p.operators.clone(),
                        ..meta.clone()
                    };
                    let fitted = fit_policy(&evo.sets, data, &m, None)?;
                    evaluate(
                        id,
                        &cfg.env_options,
                        &fitted.policy,
                        episodes,
                        cfg.search_seed,
                    )
                })();
                progress(Event::Tick);
                score.unwrap_or(f64::NEG_INFINITY)
            };
            let result = opsearch::search(ga, cfg.seed, &fitness, &mut |_, _| {})?;
            progress(Event::Finish);
            let ops = result.best.chromosome.ops();
            opsearch_result = Some(result);
            timings.push(("operator search", t.elapsed()));
            ops
        }
        _ => base.operators.clone(),
    };
    // 2. Evolution with the chosen set, then 3. simplification and evaluation. With
    // restarts, the restart whose best level scores highest on the validation episodes wins.
    let restarts = cfg.restarts;
    let params = EfsParams {
        operators: operators.clone(),
        ..cfg.efs.clone()
    }
    .check()?;
    let meta = PolicyMeta {
        operators: params.operators.clone(),
        ..meta.clone()
    };
    let mut evolution_time = Duration::ZERO;
    let mut best: Option<(Evolution, Vec<Vec<Ranked>>)> = None;
    let mut restart_scores = Vec::new();
    let mut chosen_restart = 0;
    if restarts > 1 {
        let t = Instant::now();
        let mut best_level: Option<Level> = None;
        for restart in 0..restarts {
            let seed = cfg.seed.wrapping_add((restart as u64) << 48);
            let te = Instant::now();
            let (evolution, ranking) = evolve_ranked(data, &params, seed, progress)?;
            evolution_time += te.elapsed();
            let levels = evaluated_series(
                cfg,
                &evolution,
                data,
                &meta,
                (cfg.validation_seed, cfg.validation_episodes),
                "restart validation",
                progress,
            )?;
            let level = simplify::choose(&levels)
                .cloned()
                .ok_or_else(|| EfsError::Data("no simplification level".into()))?;
            restart_scores.push(level.reward.unwrap_or(-level.fitted.mse));
            if best_level
                .as_ref()
                .is_none_or(|b| simplify::better(&level, b))
            {
                best_level = Some(level);
                best = Some((evolution, ranking));
                chosen_restart = restart;
            }
        }
        timings.push(("evolution", evolution_time));
        timings.push(("restart validation", t.elapsed() - evolution_time));
    } else {
        let t = Instant::now();
        best = Some(evolve_ranked(data, &params, cfg.seed, progress)?);
        timings.push(("evolution", t.elapsed()));
    }
    let (evolution, ranking) = best.expect("at least one restart");
    let t = Instant::now();
    let levels = evaluated_series(
        cfg,
        &evolution,
        data,
        &meta,
        (cfg.eval_seed, cfg.episodes),
        "simplification",
        progress,
    )?;
    timings.push(("simplification and evaluation", t.elapsed()));
    let chosen = simplify::choose(&levels).map(|l| l.k).unwrap_or(0);
    Ok(Derived {
        opsearch: opsearch_result,
        operators: operators.clone(),
        evolution,
        ranking,
        levels,
        chosen,
        restart_scores,
        chosen_restart,
        timings,
    })
}

/// One final evolution with `params` from `seed`, with its features ranked by p-value.
fn evolve_ranked(
    data: &Samples<'_>,
    params: &ValidEfsParams,
    seed: u64,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<(Evolution, Vec<Vec<Ranked>>), EfsError> {
    progress(Event::Start("evolution", 1));
    let mut evolution = evolve_all(data, params, seed)?;
    progress(Event::Finish);
    let ranking = simplify::rank(&mut evolution.sets, data);
    Ok((evolution, ranking))
}

/// The simplification series of `evolution`, each level evaluated on `episodes` episodes
/// from `seed` (not evaluated without an environment).
fn evaluated_series(
    cfg: &DeriveConfig,
    evolution: &Evolution,
    data: &Samples<'_>,
    meta: &PolicyMeta,
    (seed, episodes): (u64, usize),
    stage: &'static str,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<Vec<Level>, EfsError> {
    let k_max = evolution
        .sets
        .features
        .iter()
        .map(Vec::len)
        .max()
        .unwrap_or(0);
    progress(Event::Start(stage, k_max as u64 + 1));
    let mut eval_err = None;
    let mut evaluate_level = |_k: usize, f: &Fitted| -> Option<f64> {
        let id = cfg.env.as_ref()?;
        let r = evaluate(id, &cfg.env_options, &f.policy, episodes, seed);
        progress(Event::Tick);
        r.map_err(|e| eval_err = Some(e)).ok()
    };
    let levels = simplify::series(&evolution.sets, data, meta, &mut evaluate_level)?;
    if let Some(e) = eval_err {
        return Err(e);
    }
    progress(Event::Finish);
    Ok(levels)
}
