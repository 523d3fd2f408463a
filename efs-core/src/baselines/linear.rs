//! The linear baseline: `sklearn.linear_model.LinearRegression()` per action, i.e. least
//! squares with an intercept on the raw observations against the indicator target.
//!
//! This is exactly EFS's k = 0 level (no evolved features), so it is built by
//! [`fit_policy`] with empty feature sets: the same solver
//! ([`lstsq`](crate::efs::stats::lstsq), Householder QR with column pivoting) and the same
//! [`ValidPolicy`](crate::policy::ValidPolicy) output, which can be shown, evaluated and
//! compiled like any EFS policy.
//!
//! Agreement with scikit-learn: for full-rank data the coefficients agree up to rounding
//! (scikit-learn centres the data and calls LAPACK's `gelsd`). For rank-deficient data both
//! give the least-squares predictions, but not the same coefficients: a constant column gets
//! 0 in both, while for collinear columns scikit-learn returns the minimum-norm split and
//! [`lstsq`](crate::efs::stats::lstsq) puts the weight on one column (the other gets 0 and is
//! left out of the head).

use crate::dag::Dag;
use crate::efs::{EfsError, FeatureSets, Fitted, PolicyMeta, Samples, fit_policy};

use super::{check_meta, check_samples};

/// Fits one least-squares head per action on all rows of `data`. The policy's names, env and
/// provenance come from `meta`; `Fitted::mse` is the paper's imitation error on `data`.
///
/// Errors on unusable data (see [`super::fit`]) or when `meta` does not match its widths.
pub fn fit(data: &Samples<'_>, meta: &PolicyMeta) -> Result<Fitted, EfsError> {
    check_samples(data, 1)?;
    check_meta(data, meta)?;
    let mut dag = Dag::new();
    for k in 0..data.columns.len() {
        dag.input(k);
    }
    let sets = FeatureSets {
        dag,
        features: vec![Vec::new(); data.n_actions],
        importance: vec![Vec::new(); data.n_actions],
    };
    fit_policy(&sets, data, meta, Some(0))
}
