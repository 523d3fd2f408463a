//! Simplification (the paper's Algorithm 4): rank each action's evolved features by the
//! p-value of their F statistic, then refit with the variables plus the top `k` features for
//! `k = 0..K`, giving a series of policies that trade size for reward.

use crate::dag::NodeId;
use crate::eval::Batch;

use super::stats::{f_p_value, f_statistic, moments};
use super::{EfsError, FeatureSets, Fitted, PolicyMeta, Samples, fit_policy};

/// A feature's rank statistics on all rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranked {
    /// The feature.
    pub id: NodeId,
    /// Its F statistic against its action's indicator.
    pub f: f64,
    /// The p-value of `f` with 1 and n − 2 degrees of freedom.
    pub p: f64,
}

/// Reorders every action's features by ascending p-value on all rows of `data` (ties, such as
/// p-values that underflow to 0, go to the larger F, then to the earlier feature) and returns
/// the ranking.
pub fn rank(sets: &mut FeatureSets, data: &Samples<'_>) -> Vec<Vec<Ranked>> {
    let inputs: Vec<&[f64]> = data.columns.iter().map(Vec::as_slice).collect();
    let mut batch = Batch::new(data.n_rows());
    batch
        .extend(&sets.dag, &inputs, None)
        .expect("nothing released");
    let n = data.n_rows();
    let mut all = Vec::new();
    for (a, feats) in sets.features.iter_mut().enumerate() {
        let y = data.target(a);
        let ym = y.iter().sum::<f64>() / n as f64;
        let syy: f64 = y.iter().map(|t| (t - ym) * (t - ym)).sum();
        let mut ranked: Vec<Ranked> = feats
            .iter()
            .map(|&id| {
                let col = batch.column(id).expect("computed");
                // A feature can be constant on all rows although it varied on the training
                // rows; it then ranks last.
                let f = moments(col, &y, ym)
                    .and_then(|m| f_statistic(&m, syy, n))
                    .unwrap_or(0.0);
                Ranked {
                    id,
                    f,
                    p: f_p_value(f, n),
                }
            })
            .collect();
        ranked.sort_by(|x, y| x.p.total_cmp(&y.p).then(y.f.total_cmp(&x.f)));
        *feats = ranked.iter().map(|r| r.id).collect();
        all.push(ranked);
    }
    all
}

/// One level of the simplification series.
#[derive(Debug, Clone)]
pub struct Level {
    /// Evolved features kept per action.
    pub k: usize,
    /// The refitted policy and its imitation error.
    pub fitted: Fitted,
    /// Mean reward in the environment, when evaluated.
    pub reward: Option<f64>,
}

/// Whether level `a` beats `b`: a higher mean reward, or without rewards a lower
/// imitation error (strictly, so that earlier levels, with fewer features, win ties).
pub fn better(a: &Level, b: &Level) -> bool {
    match (a.reward, b.reward) {
        (Some(x), Some(y)) => x > y,
        _ => a.fitted.mse < b.fitted.mse,
    }
}

/// Refits the policy for `k = 0..=K` (K = the most evolved features of any action) and
/// evaluates each with `evaluate` (which may return `None`, e.g. without an environment).
pub fn series(
    sets: &FeatureSets,
    data: &Samples<'_>,
    meta: &PolicyMeta,
    evaluate: &mut dyn FnMut(usize, &Fitted) -> Option<f64>,
) -> Result<Vec<Level>, EfsError> {
    let k_max = sets.features.iter().map(Vec::len).max().unwrap_or(0);
    let mut levels = Vec::with_capacity(k_max + 1);
    for k in 0..=k_max {
        let fitted = fit_policy(sets, data, meta, Some(k))?;
        let reward = evaluate(k, &fitted);
        levels.push(Level { k, fitted, reward });
    }
    Ok(levels)
}

/// The level to ship: the highest mean reward, ties to fewer features; without rewards, the
/// lowest imitation error, ties to fewer features (the levels in ascending `k`).
pub fn choose<'a>(levels: impl IntoIterator<Item = &'a Level>) -> Option<&'a Level> {
    let mut best: Option<&Level> = None;
    for l in levels {
        if best.is_none_or(|b| better(l, b)) {
            best = Some(l);
        }
    }
    best
}
