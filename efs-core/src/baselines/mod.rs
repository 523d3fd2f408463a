//! The interpretable baselines of the paper's Table 3: linear regression, a decision tree and
//! k nearest neighbours, each with scikit-learn's defaults (which the paper used).
//!
//! The protocol is EFS's: the baselines learn from the same behaviour data
//! ([`Samples`]), one regressor per action on the indicator target
//! `I_a(s) = 1 if the teacher chose a in s, else 0`, and act by
//! [`argmax`] over the per-action scores (first index with the greatest
//! score: the same tie rule as EFS policies).
//!
//! - [`linear`]: least squares with an intercept on the raw observations, built as a
//!   [`ValidPolicy`] (EFS's k = 0 level), so it can be shown, evaluated and compiled like an
//!   EFS policy.
//! - [`tree`]: CART regression trees, `sklearn.tree.DecisionTreeRegressor()`.
//! - [`knn`]: `sklearn.neighbors.KNeighborsRegressor(n_neighbors=5)` on an exact k-d tree.
//!
//! [`Imitator`] is the common interface, [`fit`] the common constructor and
//! [`imitation_mse`] the paper's imitation error.

pub mod knn;
pub mod linear;
pub mod tree;

use rayon::prelude::*;

use crate::efs::{EfsError, PolicyMeta, Samples};
use crate::ops::argmax;
use crate::policy::ValidPolicy;

/// A learned imitation of a teacher: one score per action, acting by argmax.
pub trait Imitator: Send + Sync {
    /// Number of observation components it reads.
    fn n_obs(&self) -> usize;

    /// Number of actions (scores).
    fn n_actions(&self) -> usize;

    /// Writes every action's score (its regressor's estimate of `I_a(obs)`) into `out`.
    ///
    /// # Panics
    /// If `obs` or `out` has the wrong length (like [`ValidPolicy::scores_into`]).
    fn scores_into(&self, obs: &[f64], out: &mut [f64]);

    /// The chosen action: [`argmax`] of the scores (ties to the lowest index, NaN never wins).
    fn act(&self, obs: &[f64]) -> usize {
        let mut scores = vec![0.0; self.n_actions()];
        self.scores_into(obs, &mut scores);
        argmax(&scores)
    }

    /// The policy behind it, when it is one (the linear baseline, an EFS policy).
    fn policy(&self) -> Option<&ValidPolicy> {
        None
    }
}

impl Imitator for ValidPolicy {
    fn n_obs(&self) -> usize {
        ValidPolicy::n_obs(self)
    }

    fn n_actions(&self) -> usize {
        ValidPolicy::n_actions(self)
    }

    #[track_caller]
    fn scores_into(&self, obs: &[f64], out: &mut [f64]) {
        ValidPolicy::scores_into(self, obs, &mut Vec::new(), out);
    }

    fn act(&self, obs: &[f64]) -> usize {
        ValidPolicy::act(self, obs)
    }

    fn policy(&self) -> Option<&ValidPolicy> {
        Some(self)
    }
}

/// The baseline methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// [`linear`]: `sklearn.linear_model.LinearRegression()`.
    Linear,
    /// [`tree`]: `sklearn.tree.DecisionTreeRegressor()`.
    Tree,
    /// [`knn`]: `sklearn.neighbors.KNeighborsRegressor()` (k = 5).
    Knn,
}

impl Method {
    /// Every method, in the paper's table order.
    pub const ALL: [Method; 3] = [Method::Linear, Method::Tree, Method::Knn];

    /// The name in the paper's tables.
    pub fn name(self) -> &'static str {
        match self {
            Method::Linear => "Linear regression",
            Method::Tree => "Decision tree",
            Method::Knn => "KNN",
        }
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// Fits `method` with scikit-learn's defaults on the behaviour data. `meta` names the
/// observations and actions (the linear baseline is a policy file; the others only check that
/// the widths agree).
///
/// Errors on unusable data: no rows (or fewer than k = 5 for KNN), no observation columns,
/// columns, actions and episodes of different lengths, an action out of range, a
/// non-finite observation, or names in `meta` that do not match the data's widths.
pub fn fit(
    method: Method,
    data: &Samples<'_>,
    meta: &PolicyMeta,
) -> Result<Box<dyn Imitator>, EfsError> {
    check_meta(data, meta)?;
    Ok(match method {
        Method::Linear => Box::new(linear::fit(data, meta)?.policy),
        Method::Tree => Box::new(tree::TreeImitator::fit(data)?),
        Method::Knn => Box::new(knn::Knn::fit(data, knn::DEFAULT_K)?),
    })
}

/// The paper's imitation error of `model` on `data`:
/// `Σ_b Σ_i (f_b(s_i) − I_b(s_i))² / (|S| |A|)`, the teacher's command in dimension `b`
/// taking the place of `I_b` for continuous data.
///
/// Rows are scored in parallel in fixed chunks whose sums are added in order, so the result
/// does not depend on the thread count. Errors on data that does not fit the model (widths,
/// actions out of range, non-finite observations) or has no rows.
pub fn imitation_mse(model: &dyn Imitator, data: &Samples<'_>) -> Result<f64, EfsError> {
    check_samples(data, 1)?;
    if data.columns.len() != model.n_obs() || data.n_actions != model.n_actions() {
        return Err(EfsError::Data(format!(
            "the data has {} observations and {} actions, the model {} and {}",
            data.columns.len(),
            data.n_actions,
            model.n_obs(),
            model.n_actions()
        )));
    }
    const CHUNK: usize = 1024;
    let n = data.n_rows();
    let n_actions = data.n_actions;
    let sums: Vec<f64> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut obs = vec![0.0; data.columns.len()];
            let mut scores = vec![0.0; n_actions];
            let mut sum = 0.0;
            for i in c * CHUNK..((c + 1) * CHUNK).min(n) {
                for (o, col) in obs.iter_mut().zip(data.columns) {
                    *o = col[i];
                }
                model.scores_into(&obs, &mut scores);
                for (b, &s) in scores.iter().enumerate() {
                    let target = match &data.commands {
                        Some(c) => c.columns[b][i],
                        None => f64::from(u8::from(b == data.actions[i] as usize)),
                    };
                    let e = s - target;
                    sum += e * e;
                }
            }
            sum
        })
        .collect();
    Ok(sums.iter().sum::<f64>() / (n * n_actions) as f64)
}

/// The indicator target of `action`: 1 where the teacher chose it, else 0.
pub fn indicator(actions: &[u32], action: usize) -> Vec<f64> {
    actions
        .iter()
        .map(|&a| f64::from(u8::from(a as usize == action)))
        .collect()
}

/// Checks what every baseline needs: at least `min_rows` rows (and 1), at least one
/// observation column, one action, consistent lengths, actions in range, finite observations.
pub(crate) fn check_samples(data: &Samples<'_>, min_rows: usize) -> Result<(), EfsError> {
    let n = data.n_rows();
    let bad = |m: String| Err(EfsError::Data(m));
    if data.columns.is_empty() {
        return bad("no observation columns".into());
    }
    if data.n_actions == 0 {
        return bad("no actions (n_actions = 0)".into());
    }
    if n < min_rows.max(1) {
        return bad(format!("{n} rows; at least {} are needed", min_rows.max(1)));
    }
    if let Some(k) = data.columns.iter().position(|c| c.len() != n) {
        return bad(format!(
            "observation {k} has {} rows, the actions {n}",
            data.columns[k].len()
        ));
    }
    if data.episodes.len() != n {
        return bad(format!("{} episode ids for {n} rows", data.episodes.len()));
    }
    if let Some(&a) = data.actions.iter().find(|&&a| a as usize >= data.n_actions) {
        return bad(format!(
            "action {a} out of range (n_actions = {})",
            data.n_actions
        ));
    }
    if let Some(c) = &data.commands {
        if !data.actions.is_empty() || c.columns.len() != data.n_actions {
            return bad(format!(
                "continuous data needs {} command columns and no actions",
                data.n_actions
            ));
        }
        if let Some(j) = c.columns.iter().position(|col| col.len() != n) {
            return bad(format!(
                "command {j} has {} rows, not {n}",
                c.columns[j].len()
            ));
        }
        for (j, col) in c.columns.iter().enumerate() {
            if let Some(i) = col.iter().position(|v| !v.is_finite()) {
                return bad(format!("command {j} is not finite at row {i}"));
            }
        }
    }
    for (k, c) in data.columns.iter().enumerate() {
        if let Some(i) = c.iter().position(|v| !v.is_finite()) {
            return bad(format!("observation {k} is not finite at row {i}"));
        }
    }
    Ok(())
}

fn check_meta(data: &Samples<'_>, meta: &PolicyMeta) -> Result<(), EfsError> {
    if meta.observations.len() != data.columns.len() || meta.actions.len() != data.n_actions {
        return Err(EfsError::Data(format!(
            "{} observation names and {} action names for data with {} observations and {} actions",
            meta.observations.len(),
            meta.actions.len(),
            data.columns.len(),
            data.n_actions
        )));
    }
    Ok(())
}
