//! Reward refinement: the imitated policy's heads re-optimised directly on mean return.
//!
//! EFS imitates, so it is capped by its teacher and by the imitation error. Refinement keeps
//! the policy's structure (its DAG and each head's features) and searches the heads'
//! intercepts and coefficients with [`cmaes`], maximising the mean return on
//! the seed plan's refinement episodes (common random numbers: every candidate runs the
//! same episodes). The refined heads ship only if they beat the imitated ones on the
//! refinement check episodes, fresh ones (the validation episodes may have chosen the
//! level); the evaluation episodes are never seen.

use std::time::{Duration, Instant};

use super::cmaes::{self, CmaesParams, Stop};
use super::evaluator::Evaluator;
use super::{EfsError, Samples};
use crate::eval::eval_row;
use crate::policy::{Policy, ValidPolicy};

/// Settings of a refinement.
#[derive(Debug, Clone, PartialEq)]
pub struct RefineParams {
    /// The most candidate policies evaluated (each run on the refinement episodes).
    pub evaluations: usize,
    /// The most environment steps the search may take in all: the evaluations are capped
    /// at this divided by the imitated policy's steps on the refinement episodes, so that
    /// long episodes (CartPole's 1001 steps, the Industrial Benchmark's 1000) get fewer
    /// candidates. Deterministic, unlike a time limit.
    pub max_steps: u64,
    /// Initial step size, in units of [`score_scales`].
    pub sigma0: f64,
    /// Stop after this much wall time (`None`: no limit). A time limit makes the result
    /// depend on the machine's speed; the evaluation budget does not.
    pub time_limit: Option<Duration>,
}

impl Default for RefineParams {
    fn default() -> Self {
        RefineParams {
            evaluations: 3000,
            max_steps: 100_000_000,
            sigma0: 0.1,
            time_limit: None,
        }
    }
}

/// What a refinement did.
#[derive(Debug, Clone)]
pub struct Refinement {
    /// The refined policy (the imitated one's structure, new intercepts and coefficients).
    pub policy: ValidPolicy,
    /// Whether it ships: it beat the imitated policy on the refinement check episodes.
    pub kept: bool,
    /// Mean return on the refinement episodes, before and after.
    pub train: (f64, f64),
    /// Mean return on the refinement check episodes, before and after.
    pub check: (f64, f64),
    /// Candidate policies evaluated.
    pub evaluations: usize,
    /// CMA-ES generations.
    pub generations: usize,
    /// Why the search stopped.
    pub stop: Stop,
    /// The best training return after each generation.
    pub history: Vec<f64>,
    /// Wall time.
    pub elapsed: Duration,
    /// The refined policy's mean return on the evaluation episodes, filled in by the
    /// pipeline once the choice is made (`derive` reports it; it chose nothing).
    pub reward: Option<f64>,
}

/// The heads' parameters in order: per head, its intercept then its coefficients.
pub fn parameters(policy: &Policy) -> Vec<f64> {
    policy
        .heads
        .iter()
        .flat_map(|h| std::iter::once(h.intercept).chain(h.coefficients.iter().copied()))
        .collect()
}

/// `policy` with its heads' parameters replaced by `theta` (as [`parameters`] orders them).
pub fn with_parameters(policy: &Policy, theta: &[f64]) -> Result<ValidPolicy, EfsError> {
    let mut p = policy.clone();
    let mut it = theta.iter().copied();
    for h in &mut p.heads {
        h.intercept = it
            .next()
            .ok_or_else(|| EfsError::Param("too few parameters".into()))?;
        for c in &mut h.coefficients {
            *c = it
                .next()
                .ok_or_else(|| EfsError::Param("too few parameters".into()))?;
        }
    }
    if it.next().is_some() {
        return Err(EfsError::Param("too many parameters".into()));
    }
    p.validate()
        .map_err(|e| EfsError::Data(format!("refined policy: {e}")))
}

/// The scale each parameter is searched at, in the order of [`parameters`]: 1 for an
/// intercept, and 1 / (the feature's standard deviation over `samples`' rows) for a
/// coefficient, so that a unit step moves any term of a score by about one unit of the
/// imitation targets (which are 0/1 indicators). Scaling by the coefficients' own size
/// would not do: least squares on nearly collinear features gives huge coefficients that
/// cancel (MountainCar's reach 10⁶), and a relative step there destroys the policy.
pub fn score_scales(policy: &ValidPolicy, samples: &Samples<'_>) -> Vec<f64> {
    let n = samples.n_rows();
    // At most 4096 rows, evenly spaced: the spread is all that is needed.
    let stride = n.div_ceil(4096).max(1);
    let dag = policy.dag();
    let n_nodes = dag.nodes().len();
    let (mut sum, mut sq, mut count) = (vec![0.0; n_nodes], vec![0.0; n_nodes], 0.0);
    let mut values = Vec::new();
    let mut obs = vec![0.0; samples.columns.len()];
    for row in (0..n).step_by(stride) {
        for (o, c) in obs.iter_mut().zip(samples.columns) {
            *o = c[row];
        }
        eval_row(dag, &obs, &mut values);
        for (i, &v) in values.iter().enumerate() {
            if v.is_finite() {
                sum[i] += v;
                sq[i] += v * v;
            }
        }
        count += 1.0;
    }
    let std = |node: u32| -> f64 {
        let i = node as usize;
        let mean = sum[i] / count;
        let var = (sq[i] / count - mean * mean).max(0.0);
        var.sqrt()
    };
    policy
        .policy()
        .heads
        .iter()
        .flat_map(|h| {
            std::iter::once(1.0).chain(h.features.iter().map(|&f| {
                let s = std(f);
                if s > 1e-12 && s.is_finite() {
                    1.0 / s
                } else {
                    1.0
                }
            }))
        })
        .collect()
}

/// Refines `policy` in `ev`'s environment: CMA-ES from seed `seed` on the refinement
/// episodes, in steps of `scales` ([`score_scales`]), then the choice on the refinement
/// check episodes among the imitated heads, the best candidate and the final mean. `start`
/// is told the number of generations the budget allows, and `tick` is called once per
/// generation (for a progress bar).
pub fn refine(
    ev: &Evaluator,
    policy: &ValidPolicy,
    scales: &[f64],
    params: &RefineParams,
    seed: u64,
    start: &dyn Fn(u64),
    tick: &(dyn Fn() + Sync),
) -> Result<Refinement, EfsError> {
    let started = Instant::now();
    let base = policy.policy().clone();
    let theta0 = parameters(&base);
    let train = ev.seeds().refine;
    // Fresh episodes decide: the validation episodes may already have chosen the level.
    let check = ev.seeds().refine_check;
    if train.count == 0 || check.count == 0 {
        return Err(EfsError::Param(
            "refinement needs at least one training and one check episode".into(),
        ));
    }
    if scales.len() != theta0.len() {
        return Err(EfsError::Param(format!(
            "{} scales for {} parameters",
            scales.len(),
            theta0.len()
        )));
    }
    let before = ev
        .rollout(&|o: &[f64]| policy.act(o), train)
        .map_err(|e| EfsError::Data(format!("refinement failed: {e}")))?;
    let train_before = before.mean_return();
    let per_candidate = (before.total_steps() as u64).max(1);
    let evaluations = params
        .evaluations
        .min(usize::try_from(params.max_steps / per_candidate).unwrap_or(usize::MAX));
    start((evaluations / cmaes::default_population(theta0.len())).max(1) as u64);
    // Minimise minus the mean return; a candidate that fails (it cannot, the structure is
    // the imitated policy's, but say so) is worst.
    let objective = |theta: &[f64]| -> f64 {
        with_parameters(&base, theta)
            .and_then(|p| ev.mean_return(&p, train))
            .map_or(f64::INFINITY, |r| -r)
    };
    let cma = CmaesParams {
        sigma0: params.sigma0,
        max_evaluations: evaluations,
        seed,
        ..CmaesParams::default()
    };
    let deadline = params.time_limit.map(|t| started + t);
    let result = cmaes::minimize(&objective, &theta0, scales, &cma, &mut |_, _| {
        tick();
        deadline.is_none_or(|d| Instant::now() < d)
    });
    // Two candidates: the best point seen (selected on the same episodes it is scored on,
    // so optimistic) and the distribution's final mean (less overfitted, as for noisy
    // objectives); the check episodes choose between them and the imitated heads.
    let best = with_parameters(&base, &result.best)?;
    let mean = with_parameters(&base, &result.mean)?;
    let check_before = ev.mean_return(policy, check)?;
    let best_check = ev.mean_return(&best, check)?;
    let mean_check = ev.mean_return(&mean, check)?;
    let (refined, train_after, check_after) = if mean_check >= best_check {
        let train_mean = ev.mean_return(&mean, train)?;
        (mean, train_mean, mean_check)
    } else {
        (best, -result.best_value, best_check)
    };
    Ok(Refinement {
        kept: check_after > check_before,
        policy: refined,
        train: (train_before, train_after),
        check: (check_before, check_after),
        evaluations: result.evaluations,
        generations: result.generations,
        stop: result.stop,
        history: result.history.iter().map(|v| -v).collect(),
        elapsed: started.elapsed(),
        reward: None,
    })
}
