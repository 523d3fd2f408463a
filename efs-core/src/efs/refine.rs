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

use super::cmaes::{self, CaseObjective, CmaesParams, CmaesResult, Race, Stop};
use super::evaluator::{Episodes, Evaluator};
use super::{EfsError, Samples};
use crate::eval::eval_row;
use crate::policy::{Policy, ValidPolicy};
use crate::printed::{self, Digits};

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
    /// Initial step size, in the units of [`Whitening`]'s coordinates (score units).
    pub sigma0: f64,
    /// Stop after this much wall time (`None`: no limit). A time limit makes the result
    /// depend on the machine's speed; the evaluation budget does not.
    pub time_limit: Option<Duration>,
    /// Which simplification levels the pipeline refines (those within the size limit), the
    /// budget shared between them in proportion to their numbers of parameters.
    pub levels: RefineLevels,
    /// Store the refined policy's numbers at this many significant digits (`None`: as the
    /// search found them). The candidates are rounded before the check episodes judge them,
    /// so the refined policy is exactly the formula `show --digits D` prints: a controller
    /// near a tie flips at a fraction of a percent of its steps when its numbers are
    /// rounded after the fact (MountainCar's), never when they are rounded before.
    pub digits: Option<Digits>,
    /// Race each CMA-ES generation on a growing prefix of the refinement episodes
    /// ([`cmaes::minimize_raced`], [`Race::on`]): candidates clearly behind the cut stop
    /// early. Off, every candidate plays every episode.
    pub race: bool,
}

/// Which simplification levels the pipeline refines ([`RefineParams::levels`]); either way
/// only levels within the size limit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RefineLevels {
    /// Every level: the whole front of size against return.
    All,
    /// The levels with these k.
    Only(Vec<usize>),
}

impl RefineLevels {
    /// Whether level `k` is among them.
    pub fn contains(&self, k: usize) -> bool {
        match self {
            RefineLevels::All => true,
            RefineLevels::Only(ks) => ks.contains(&k),
        }
    }
}

impl Default for RefineParams {
    fn default() -> Self {
        RefineParams {
            evaluations: 3000,
            max_steps: 500_000_000,
            sigma0: 0.1,
            time_limit: None,
            levels: RefineLevels::All,
            digits: None,
            race: true,
        }
    }
}

/// What refining one policy did.
#[derive(Debug, Clone)]
pub struct Refinement {
    /// The refined policy (the imitated one's structure, new intercepts and coefficients).
    pub policy: ValidPolicy,
    /// Whether it beat the imitated policy on the refinement check episodes.
    pub kept: bool,
    /// Mean return on the refinement episodes, before and after.
    pub train: (f64, f64),
    /// Mean return on the refinement check episodes, before and after.
    pub check: (f64, f64),
    /// Candidate policies evaluated.
    pub evaluations: usize,
    /// Episodes the candidates played in all (less than `evaluations` times the refinement
    /// episodes when the generations were raced).
    pub episodes_run: u64,
    /// CMA-ES generations.
    pub generations: usize,
    /// Why the search stopped.
    pub stop: Stop,
    /// The best training return after each generation.
    pub history: Vec<f64>,
    /// Wall time.
    pub elapsed: Duration,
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

/// Relative eigenvalue below which a direction of a head's feature covariance is not
/// searched: the data cannot tell such a direction's coefficients apart, and large steps
/// along it would move the scores only off the data.
const EIGEN_FLOOR: f64 = 1e-9;

/// The coordinates the search runs in: per head, the score's offset at the features' mean,
/// then the features' principal components scaled to unit spread over the data. A unit
/// step along any coordinate moves that head's score by about one unit of the imitation
/// targets (0/1 indicators) on a typical row, whatever the features' means, scales and
/// correlations. Searching the raw coefficients does not work: least squares on nearly
/// collinear features gives huge coefficients that cancel (MountainCar's reach 10⁶), a
/// feature with a large mean and a small spread turns any step of its coefficient into a
/// shift of the whole score, and CMA-ES would spend its budget learning that covariance.
#[derive(Debug, Clone)]
pub struct Whitening {
    heads: Vec<HeadBasis>,
}

/// One head's search basis.
#[derive(Debug, Clone)]
struct HeadBasis {
    /// The features' means over the data.
    mean: Vec<f64>,
    /// Per searched direction j: vⱼ / √λⱼ (coefficient change per unit step).
    step: Vec<Vec<f64>>,
    /// Per searched direction j: √λⱼ vⱼ (the coordinate of coefficients c is this · c).
    project: Vec<Vec<f64>>,
    /// The imitated coefficients' part outside the searched directions (kept fixed).
    fixed: Vec<f64>,
}

impl Whitening {
    /// The basis of `policy`'s heads over `samples`' rows (at most 4096 of them, evenly
    /// spaced: the features' spread is all that is needed). Rows where a head's feature is
    /// not finite are left out of that head's statistics.
    pub fn new(policy: &ValidPolicy, samples: &Samples<'_>) -> Whitening {
        let dag = policy.dag();
        let mut values = Vec::new();
        let heads = &policy.policy().heads;
        let mut rows: Vec<Vec<Vec<f64>>> = vec![Vec::new(); heads.len()];
        for obs in sample_rows(samples) {
            eval_row(dag, &obs, &mut values);
            for (h, head) in heads.iter().enumerate() {
                let f: Vec<f64> = head.features.iter().map(|&i| values[i as usize]).collect();
                if f.iter().all(|v| v.is_finite()) {
                    rows[h].push(f);
                }
            }
        }
        let heads = heads
            .iter()
            .zip(&rows)
            .map(|(head, rows)| HeadBasis::new(&head.coefficients, rows))
            .collect();
        Whitening { heads }
    }

    /// The search coordinates of `policy` (whose heads this basis was made for).
    pub fn coordinates(&self, policy: &Policy) -> Vec<f64> {
        let mut z = Vec::new();
        for (b, h) in self.heads.iter().zip(&policy.heads) {
            z.push(h.intercept + dot(&h.coefficients, &b.mean));
            z.extend(b.project.iter().map(|p| dot(p, &h.coefficients)));
        }
        z
    }

    /// The heads' parameters ([`parameters`]' order) at search coordinates `z`.
    pub fn parameters(&self, z: &[f64]) -> Result<Vec<f64>, EfsError> {
        if z.len() != self.len() {
            return Err(EfsError::Param(format!(
                "{} coordinates for a basis of {}",
                z.len(),
                self.len()
            )));
        }
        let mut theta = Vec::new();
        let mut at = 0;
        for b in &self.heads {
            let offset = z[at];
            let mut c = b.fixed.clone();
            for (step, &u) in b.step.iter().zip(&z[at + 1..]) {
                for (ci, si) in c.iter_mut().zip(step) {
                    *ci += u * si;
                }
            }
            at += 1 + b.step.len();
            theta.push(offset - dot(&c, &b.mean));
            theta.extend(c);
        }
        Ok(theta)
    }

    /// Number of search coordinates.
    pub fn len(&self) -> usize {
        self.heads.iter().map(|b| 1 + b.step.len()).sum()
    }

    /// Whether there is nothing to search (no heads).
    pub fn is_empty(&self) -> bool {
        self.heads.is_empty()
    }
}

impl HeadBasis {
    fn new(coefficients: &[f64], rows: &[Vec<f64>]) -> HeadBasis {
        let k = coefficients.len();
        let count = rows.len().max(1) as f64;
        let mut mean = vec![0.0; k];
        for r in rows {
            for (m, v) in mean.iter_mut().zip(r) {
                *m += v / count;
            }
        }
        let mut cov = vec![0.0; k * k];
        for r in rows {
            for i in 0..k {
                for j in 0..k {
                    cov[i * k + j] += (r[i] - mean[i]) * (r[j] - mean[j]) / count;
                }
            }
        }
        let (lambda, v) = cmaes::symmetric_eigen(&cov, k);
        let top = lambda.iter().copied().fold(0.0, f64::max);
        let mut fixed = coefficients.to_vec();
        let (mut step, mut project) = (Vec::new(), Vec::new());
        // Largest first, so the coordinates' order does not depend on the solver's.
        let mut order: Vec<usize> = (0..k).collect();
        order.sort_by(|&a, &b| lambda[b].total_cmp(&lambda[a]));
        for j in order {
            let l = lambda[j];
            if !(l > EIGEN_FLOOR * top && l.is_finite()) {
                continue;
            }
            let vj: Vec<f64> = (0..k).map(|i| v[i * k + j]).collect();
            let along = dot(&vj, coefficients);
            for (f, x) in fixed.iter_mut().zip(&vj) {
                *f -= along * x;
            }
            let s = l.sqrt();
            step.push(vj.iter().map(|x| x / s).collect());
            project.push(vj.iter().map(|x| x * s).collect());
        }
        HeadBasis {
            mean,
            step,
            project,
            fixed,
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// At most 4096 of the data's rows, evenly spaced, as observation vectors: enough for the
/// features' spread ([`Whitening::new`]) and for refitting a head to scores
/// ([`super::structure`]).
pub(crate) fn sample_rows(data: &Samples<'_>) -> Vec<Vec<f64>> {
    let n = data.n_rows();
    let stride = n.div_ceil(4096).max(1);
    (0..n)
        .step_by(stride)
        .map(|r| data.columns.iter().map(|c| c[r]).collect())
        .collect()
}

/// Minus each episode's return of `base` with its heads at `basis`'s coordinates z: the
/// objective [`search_heads`] races. The policy is built and validated once per candidate.
struct HeadReturns<'a> {
    ev: &'a Evaluator,
    base: &'a Policy,
    basis: &'a Whitening,
    episodes: Episodes,
}

impl CaseObjective for HeadReturns<'_> {
    /// `None` when the parameters make no valid policy (they cannot, the structure is
    /// `base`'s, but such a candidate is worst).
    type Candidate = Option<ValidPolicy>;

    fn prepare(&self, z: &[f64]) -> Option<ValidPolicy> {
        self.basis
            .parameters(z)
            .and_then(|t| with_parameters(self.base, &t))
            .ok()
    }

    fn values(&self, p: &Option<ValidPolicy>, cases: std::ops::Range<usize>) -> Vec<f64> {
        let these = Episodes::new(
            self.episodes.first.wrapping_add(cases.start as u64),
            cases.len(),
        );
        p.as_ref()
            .and_then(|p| self.ev.returns(p, these).ok())
            .map_or_else(
                || vec![f64::INFINITY; cases.len()],
                |r| r.iter().map(|r| -r).collect(),
            )
    }
}

/// CMA-ES over the heads of `base` in `basis`'s coordinates, from `base`'s own, maximising
/// the mean return on `episodes`: `sigma0`, at most `evaluations` candidates, seeded by
/// `seed`, each generation raced on a growing prefix of the episodes when `race`
/// ([`cmaes::minimize_raced`]), stopping early at the environment's best possible return or
/// when `go_on` says (it is called once per generation). The result is in `basis`'s
/// coordinates (minus the return as the value). Shared by the refinement and the structure
/// search.
pub(crate) fn search_heads(
    ev: &Evaluator,
    (base, basis): (&Policy, &Whitening),
    episodes: Episodes,
    (sigma0, evaluations, seed, race, stop_flat): (f64, usize, u64, bool, bool),
    go_on: &mut dyn FnMut() -> bool,
) -> CmaesResult {
    let z0 = basis.coordinates(base);
    let heads = HeadReturns {
        ev,
        base,
        basis,
        episodes,
    };
    let objective = |z: &[f64]| -> f64 {
        let v = heads.values(&heads.prepare(z), 0..episodes.count);
        // Rollout::mean_return's sum, negated: the raced survivors' value, bit for bit.
        v.iter().sum::<f64>() / v.len() as f64
    };
    let cma = CmaesParams {
        sigma0,
        max_evaluations: evaluations,
        // A candidate at the best possible return ends the search.
        target: ev.max_return().map_or(f64::NEG_INFINITY, |m| -m),
        seed,
        stop_flat,
        ..CmaesParams::default()
    };
    let scales = vec![1.0; z0.len()];
    if race {
        let race = Race::on(episodes.count);
        cmaes::minimize_raced(&heads, &race, &z0, &scales, &cma, &mut |_, _| go_on())
    } else {
        cmaes::minimize(&objective, &z0, &scales, &cma, &mut |_, _| go_on())
    }
}

/// Refines `policy` in `ev`'s environment: CMA-ES from seed `seed` on the refinement
/// episodes, in the coordinates of `basis` ([`Whitening::new`] of the policy), then the choice on the refinement
/// check episodes among the imitated heads, the best candidate and the final mean. `start`
/// is told the number of generations the budget allows, and `tick` is called once per
/// generation (for a progress bar).
pub fn refine(
    ev: &Evaluator,
    policy: &ValidPolicy,
    basis: &Whitening,
    params: &RefineParams,
    seed: u64,
    start: &dyn Fn(u64),
    tick: &(dyn Fn() + Sync),
) -> Result<Refinement, EfsError> {
    let started = Instant::now();
    let base = policy.policy().clone();
    let z0 = basis.coordinates(&base);
    let train = ev.seeds().refine;
    // Fresh episodes decide: the validation episodes may already have chosen the level.
    let check = ev.seeds().refine_check;
    if train.count == 0 || check.count == 0 {
        return Err(EfsError::Param(
            "refinement needs at least one training and one check episode".into(),
        ));
    }
    if basis.heads.len() != base.heads.len()
        || basis
            .heads
            .iter()
            .zip(&base.heads)
            .any(|(b, h)| b.mean.len() != h.coefficients.len())
    {
        return Err(EfsError::Param(
            "the search basis was made for another policy".into(),
        ));
    }
    let before = ev
        .policy_rollout(policy, train)
        .map_err(|e| EfsError::Data(format!("refinement failed: {e}")))?;
    let train_before = before.mean_return();
    let best_possible = ev.max_return();
    if best_possible.is_some_and(|m| train_before >= m) {
        // Every refinement episode already scores the environment's best return: nothing
        // to search for (CartPole would spend its whole step budget for nothing).
        let check_before = ev.mean_return(policy, check)?;
        return Ok(Refinement {
            kept: false,
            policy: policy.clone(),
            train: (train_before, train_before),
            check: (check_before, check_before),
            evaluations: 0,
            episodes_run: 0,
            generations: 0,
            stop: Stop::Target,
            history: Vec::new(),
            elapsed: started.elapsed(),
        });
    }
    let per_candidate = (before.total_steps() as u64).max(1);
    let evaluations = params
        .evaluations
        .min(usize::try_from(params.max_steps / per_candidate).unwrap_or(usize::MAX));
    start((evaluations / cmaes::default_population(z0.len())).max(1) as u64);
    let at = |z: &[f64]| basis.parameters(z).and_then(|t| with_parameters(&base, &t));
    let deadline = params.time_limit.map(|t| started + t);
    let result = search_heads(
        ev,
        (&base, basis),
        train,
        (params.sigma0, evaluations, seed, params.race, false),
        &mut || {
            tick();
            deadline.is_none_or(|d| Instant::now() < d)
        },
    );
    // Two candidates: the best point seen (selected on the same episodes it is scored on,
    // so optimistic) and the distribution's final mean (less overfitted, as for noisy
    // objectives); the check episodes choose between them and the imitated heads.
    let round = |p: ValidPolicy| match params.digits {
        Some(d) => printed::print(&p, d).policy,
        None => p,
    };
    let best = round(at(&result.best)?);
    let mean = round(at(&result.mean)?);
    let check_before = ev.mean_return(policy, check)?;
    let best_check = ev.mean_return(&best, check)?;
    let mean_check = ev.mean_return(&mean, check)?;
    let (refined, train_after, check_after) = if mean_check >= best_check {
        let train_mean = ev.mean_return(&mean, train)?;
        (mean, train_mean, mean_check)
    } else {
        let train_best = match params.digits {
            Some(_) => ev.mean_return(&best, train)?,
            None => -result.best_value,
        };
        (best, train_best, best_check)
    };
    Ok(Refinement {
        kept: check_after > check_before,
        policy: refined,
        train: (train_before, train_after),
        check: (check_before, check_after),
        evaluations: result.evaluations,
        episodes_run: result.cases * if params.race { 1 } else { train.count as u64 },
        generations: result.generations,
        stop: result.stop,
        history: result.history.iter().map(|v| -v).collect(),
        elapsed: started.elapsed(),
    })
}
