//! The derivation pipeline: operator search, evolution, simplification, evaluation and the
//! choice of the policy to ship.

use std::time::{Duration, Instant};

use super::opsearch::{self, GaParams, OpSearch};
use super::simplify::{self, Level, Ranked};
use super::{EfsError, EfsParams, Evolution, Fitted, PolicyMeta, Samples, evolve_all, fit_policy};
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
    /// Independent final evolutions (restart i > 0 uses seed `seed + i·2⁴⁸`); the shipped
    /// level is the best by mean reward over all of them. 1 is the paper's protocol.
    pub restarts: usize,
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
        }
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
    // 2. Evolution with the chosen set, then 3. simplification and evaluation; with
    // restarts, the restart whose best level has the highest reward wins.
    let mut best: Option<(Evolution, Vec<Vec<Ranked>>, Vec<Level>)> = None;
    for restart in 0..cfg.restarts.max(1) {
        let seed = cfg.seed.wrapping_add((restart as u64) << 48);
        let (evolution, ranking, levels) =
            evolve_and_simplify(cfg, data, meta, &operators, seed, progress, &mut timings)?;
        let score = |l: &[Level]| simplify::choose(l).and_then(|c| c.reward);
        let better = match &best {
            None => true,
            Some((_, _, b)) => match (score(&levels), score(b)) {
                (Some(x), Some(y)) => x > y,
                _ => false,
            },
        };
        if better {
            best = Some((evolution, ranking, levels));
        }
    }
    let (evolution, ranking, levels) = best.expect("at least one restart");
    let chosen = simplify::choose(&levels).map(|l| l.k).unwrap_or(0);
    Ok(Derived {
        opsearch: opsearch_result,
        operators: operators.clone(),
        evolution,
        ranking,
        levels,
        chosen,
        timings,
    })
}

/// One final evolution with `operators` from `seed`, its p-value ranking and its evaluated
/// simplification series.
#[allow(clippy::type_complexity)]
fn evolve_and_simplify(
    cfg: &DeriveConfig,
    data: &Samples<'_>,
    meta: &PolicyMeta,
    operators: &[Op],
    seed: u64,
    progress: &(dyn Fn(Event) + Sync),
    timings: &mut Vec<(&'static str, Duration)>,
) -> Result<(Evolution, Vec<Vec<Ranked>>, Vec<Level>), EfsError> {
    // 2. Evolution with the chosen set.
    let t = Instant::now();
    progress(Event::Start("evolution", 1));
    let params = EfsParams {
        operators: operators.to_vec(),
        ..cfg.efs.clone()
    }
    .check()?;
    let mut evolution = evolve_all(data, &params, seed)?;
    progress(Event::Finish);
    timings.push(("evolution", t.elapsed()));
    // 3. Simplification and evaluation.
    let t = Instant::now();
    let meta = PolicyMeta {
        operators: params.operators.clone(),
        ..meta.clone()
    };
    let ranking = simplify::rank(&mut evolution.sets, data);
    let k_max = evolution
        .sets
        .features
        .iter()
        .map(Vec::len)
        .max()
        .unwrap_or(0);
    progress(Event::Start("simplification", k_max as u64 + 1));
    let mut eval_err = None;
    let mut evaluate_level = |_k: usize, f: &Fitted| -> Option<f64> {
        let id = cfg.env.as_ref()?;
        let r = evaluate(id, &cfg.env_options, &f.policy, cfg.episodes, cfg.eval_seed);
        progress(Event::Tick);
        r.map_err(|e| eval_err = Some(e)).ok()
    };
    let levels = simplify::series(&evolution.sets, data, &meta, &mut evaluate_level)?;
    if let Some(e) = eval_err {
        return Err(e);
    }
    progress(Event::Finish);
    timings.push(("simplification and evaluation", t.elapsed()));
    Ok((evolution, ranking, levels))
}
