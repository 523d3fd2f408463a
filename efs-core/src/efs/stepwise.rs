//! `derive`'s simplification series: sparse heads by forward selection, relative to a
//! reference action, without nearly collinear terms.
//!
//! The paper's series ([`super::simplify`]) keeps every observation in every head and adds
//! the top-k features by p-value, so its smallest level already has one term per
//! observation and action (18 on Acrobot), and nearly collinear features get huge
//! coefficients that cancel. A reviewer reads terms, so this series counts them:
//!
//! - **Only differences between heads matter to an argmax.** The reference action `r` (the
//!   one the teacher takes most often) gets the constant score 0; every other action `a`
//!   gets a head fitted by least squares to `[action = a] − [action = r]`. An action the
//!   data never shows gets the constant −1, below the reference everywhere.
//! - **Terms are chosen one at a time, over all heads at once.** The candidates of head `a`
//!   are the observations and the features evolved for `a` and for `r`; each step adds the
//!   (head, candidate) pair that lowers the residual sum of squares most (forward selection
//!   with Gram–Schmidt on centred columns). Level `k` holds the first `t_k` terms, `t` =
//!   0, 1, 2, …, 8, then every 2 to 16, every 4 to 32, every 8 beyond, and all of them.
//! - **No nearly collinear term.** A candidate whose centred column the chosen terms of its
//!   head explain to R² > 0.99 is skipped (variance inflation factor above
//!   [`MAX_VIF`] = 100): its coefficient would be amplified by about √VIF = 10 by
//!   cancellation with the others, the bound the cancellation ratio is held to.
//! - **Fitted on centred and scaled columns** (unit spread), then mapped back to the raw
//!   features: the least squares problem is well conditioned whatever the features' units.

use std::collections::HashSet;

use crate::dag::NodeId;
use crate::eval::Batch;

use super::simplify::Level;
use super::stats::lstsq;
use super::{EfsError, FeatureSets, Fitted, HeadSource, PolicyMeta, Samples, build_policy};

/// The largest variance inflation factor a chosen term may have against the terms chosen
/// before it in its head (R² ≤ 1 − 1/100 = 0.99).
pub const MAX_VIF: f64 = 100.0;

/// The term counts of the levels (before the last, which holds every chosen term).
fn schedule(total: usize) -> Vec<usize> {
    let mut t = Vec::new();
    let mut n = 0;
    while n < total {
        t.push(n);
        n += match n {
            0..=7 => 1,
            8..=15 => 2,
            16..=31 => 4,
            _ => 8,
        };
    }
    t.push(total);
    t
}

/// A column centred, and its squared norm.
fn centred(col: &[f64]) -> (Vec<f64>, f64) {
    let m = col.iter().sum::<f64>() / col.len().max(1) as f64;
    let c: Vec<f64> = col.iter().map(|v| v - m).collect();
    let nn = dot(&c, &c);
    (c, nn)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// One head's forward selection state.
struct HeadState {
    /// The action this head scores.
    action: usize,
    /// The head's target, `[action = a] − [action = r]`.
    target: Vec<f64>,
    /// The centred target's residual after the chosen terms.
    residual: Vec<f64>,
    /// Candidates: node, centred column orthogonalised against the chosen terms, and the
    /// centred column's squared norm (for the collinearity test).
    candidates: Vec<(NodeId, Vec<f64>, f64)>,
}

impl HeadState {
    /// The best candidate to add: its index and the drop in residual sum of squares, or
    /// `None` when no candidate passes the collinearity test or lowers the residual.
    fn best(&self) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (i, (_, q, nn)) in self.candidates.iter().enumerate() {
            let qq = dot(q, q);
            // Constant columns (nn = 0) and columns the chosen terms explain to R² > 0.99.
            if *nn <= 0.0 || qq * MAX_VIF < *nn {
                continue;
            }
            let gain = dot(q, &self.residual).powi(2) / qq;
            if gain > 0.0 && best.is_none_or(|(_, g)| gain > g) {
                best = Some((i, gain));
            }
        }
        best
    }

    /// Adds candidate `i` as a term: removes its direction from the residual and from the
    /// other candidates.
    fn take(&mut self, i: usize) -> NodeId {
        let (id, q, _) = self.candidates.remove(i);
        let norm = dot(&q, &q).sqrt();
        let u: Vec<f64> = q.iter().map(|v| v / norm).collect();
        let r = dot(&u, &self.residual);
        for (res, ui) in self.residual.iter_mut().zip(&u) {
            *res -= r * ui;
        }
        for (_, c, _) in &mut self.candidates {
            let p = dot(&u, c);
            for (ci, ui) in c.iter_mut().zip(&u) {
                *ci -= p * ui;
            }
        }
        id
    }
}

/// The reference action: the one the data shows most often (the lowest on ties).
pub fn reference_action(actions: &[u32], n_actions: usize) -> usize {
    let mut counts = vec![0usize; n_actions];
    for &a in actions {
        if let Some(c) = counts.get_mut(a as usize) {
            *c += 1;
        }
    }
    let mut best = 0;
    for (a, &c) in counts.iter().enumerate() {
        if c > counts[best] {
            best = a;
        }
    }
    best
}

/// The series: level `k` holds the first `t_k` terms of the forward selection (see the
/// module's documentation), each head refitted by least squares on centred, scaled columns.
/// [`Fitted::mse`] is the mean squared error of the heads on their difference targets
/// (`[action = a] − [action = r]`, the reference's head scoring 0), over rows and actions;
/// [`Fitted::n_evolved`] counts the evolved features among the terms.
pub fn series(
    sets: &FeatureSets,
    data: &Samples<'_>,
    meta: &PolicyMeta,
) -> Result<Vec<Level>, EfsError> {
    let n_obs = data.columns.len();
    let n_actions = data.n_actions;
    let n = data.n_rows();
    // Continuous heads regress their commands themselves: no reference head, every head
    // shown. (For an argmax only differences to the reference matter.)
    let continuous = data.commands.is_some();
    let reference = if continuous {
        usize::MAX
    } else {
        reference_action(data.actions, n_actions)
    };
    let shown: HashSet<usize> = if continuous {
        (0..n_actions).collect()
    } else {
        data.actions.iter().map(|&a| a as usize).collect()
    };
    // Every candidate's column, once.
    let inputs: Vec<&[f64]> = data.columns.iter().map(Vec::as_slice).collect();
    let roots = sets
        .features
        .iter()
        .flatten()
        .copied()
        .chain((0..n_obs).map(NodeId::from_index));
    let want = sets.dag.reachable(roots);
    let mut batch = Batch::new(n);
    batch
        .extend(&sets.dag, &inputs, Some(&want))
        .expect("nothing released");
    let column = |id: NodeId| batch.column(id).expect("wanted");
    let target = |a: usize| -> Vec<f64> {
        if continuous {
            return data.target(a);
        }
        data.actions
            .iter()
            .map(|&x| {
                f64::from(u8::from(x as usize == a)) - f64::from(u8::from(x as usize == reference))
            })
            .collect()
    };
    let mut heads: Vec<HeadState> = (0..n_actions)
        .filter(|&a| a != reference && shown.contains(&a))
        .map(|a| {
            let mut ids: Vec<NodeId> = (0..n_obs).map(NodeId::from_index).collect();
            let reference_features = sets.features.get(reference).map_or(&[][..], Vec::as_slice);
            for &id in sets.features[a].iter().chain(reference_features) {
                if !ids.contains(&id) {
                    ids.push(id);
                }
            }
            let candidates = ids
                .into_iter()
                .map(|id| {
                    let (c, nn) = centred(column(id));
                    (id, c, nn)
                })
                .collect();
            let target = target(a);
            HeadState {
                action: a,
                residual: centred(&target).0,
                target,
                candidates,
            }
        })
        .collect();
    // The forward selection over all heads: (head index, node) in the order chosen.
    let mut order: Vec<(usize, NodeId)> = Vec::new();
    let mut bests: Vec<Option<(usize, f64)>> = heads.iter().map(HeadState::best).collect();
    loop {
        let mut pick: Option<(usize, usize, f64)> = None;
        for (h, b) in bests.iter().enumerate() {
            if let Some((i, g)) = *b {
                if pick.is_none_or(|(_, _, best)| g > best) {
                    pick = Some((h, i, g));
                }
            }
        }
        let Some((h, i, _)) = pick else { break };
        let id = heads[h].take(i);
        order.push((h, id));
        bests[h] = heads[h].best();
    }
    let evolved: HashSet<NodeId> = sets.features.iter().flatten().copied().collect();
    let mut levels = Vec::new();
    for (k, t) in schedule(order.len()).into_iter().enumerate() {
        let mut heads_src: Vec<HeadSource> = vec![(0.0, Vec::new()); n_actions];
        let mut sq_err = 0.0;
        for (a, head) in heads_src.iter_mut().enumerate() {
            if a != reference && !shown.contains(&a) {
                // Never shown: below the reference's 0 everywhere.
                *head = (-1.0, Vec::new());
            }
        }
        let mut n_evolved = 0;
        for (h, head) in heads.iter().enumerate() {
            let ids: Vec<NodeId> = order[..t]
                .iter()
                .filter(|(hh, _)| *hh == h)
                .map(|&(_, id)| id)
                .collect();
            n_evolved += ids.iter().filter(|id| evolved.contains(id)).count();
            let (src, rss) = fit_scaled(&ids, &head.target, &column);
            sq_err += rss;
            heads_src[head.action] = src;
        }
        let policy = build_policy(&sets.dag, (n_obs, false), &heads_src, meta, data.form())?;
        let fitted = Fitted {
            total_size: super::total_size(&policy),
            policy,
            mse: sq_err / (n.max(1) * n_actions.max(1)) as f64,
            n_evolved,
        };
        levels.push(Level {
            k,
            fitted,
            reward: None,
        });
    }
    Ok(levels)
}

/// Least squares of `y` on the columns of `ids`, centred and scaled to unit spread, mapped
/// back to the raw columns; with its residual sum of squares. Terms whose coefficient comes
/// out exactly 0 are left out.
fn fit_scaled<'a>(
    ids: &[NodeId],
    y: &[f64],
    column: &impl Fn(NodeId) -> &'a [f64],
) -> (HeadSource, f64) {
    let n = y.len().max(1) as f64;
    let mut scaled = Vec::with_capacity(ids.len());
    let mut stats = Vec::with_capacity(ids.len());
    for &id in ids {
        let col = column(id);
        let m = col.iter().sum::<f64>() / n;
        let sd = (col.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n).sqrt();
        // The selection skipped constant columns, so sd > 0.
        let s = if sd > 0.0 { sd } else { 1.0 };
        scaled.push(col.iter().map(|v| (v - m) / s).collect::<Vec<f64>>());
        stats.push((m, s));
    }
    let cols: Vec<&[f64]> = scaled.iter().map(Vec::as_slice).collect();
    let fit = lstsq(&cols, y);
    let mut intercept = fit.intercept;
    let mut terms = Vec::new();
    for ((&id, &beta), &(m, s)) in ids.iter().zip(&fit.coefficients).zip(&stats) {
        if beta != 0.0 {
            let c = beta / s;
            intercept -= c * m;
            terms.push((id, c));
        }
    }
    // `+ 0.0` turns an intercept of -0 into +0 (same scores, tidier files).
    ((intercept + 0.0, terms), fit.rss)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schedule_is_fine_at_small_sizes_and_ends_with_everything() {
        assert_eq!(schedule(0), [0]);
        assert_eq!(schedule(3), [0, 1, 2, 3]);
        assert_eq!(
            schedule(21),
            [0, 1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 14, 16, 20, 21]
        );
        assert_eq!(
            schedule(40),
            [
                0, 1, 2, 3, 4, 5, 6, 7, 8, 10, 12, 14, 16, 20, 24, 28, 32, 40
            ]
        );
    }

    #[test]
    fn the_reference_is_the_most_frequent_action() {
        assert_eq!(reference_action(&[2, 1, 2, 0, 1, 2], 3), 2);
        assert_eq!(reference_action(&[1, 0], 3), 0);
        assert_eq!(reference_action(&[], 2), 0);
    }

    #[test]
    fn a_nearly_collinear_candidate_is_skipped_and_the_best_one_taken_first() {
        // y = x1 + 0.1·x2; x3 = x1 + tiny noise (R² ≈ 1 with x1).
        let n = 200;
        let x1: Vec<f64> = (0..n)
            .map(|i| ((i * 37) % 101) as f64 / 50.0 - 1.0)
            .collect();
        let x2: Vec<f64> = (0..n)
            .map(|i| ((i * 53) % 97) as f64 / 48.0 - 1.0)
            .collect();
        let x3: Vec<f64> = x1
            .iter()
            .enumerate()
            .map(|(i, v)| v + 1e-4 * (i % 3) as f64)
            .collect();
        let y: Vec<f64> = x1.iter().zip(&x2).map(|(a, b)| a + 0.1 * b).collect();
        let mut head = HeadState {
            action: 1,
            residual: centred(&y).0,
            target: y.clone(),
            candidates: [(0, &x1), (1, &x2), (2, &x3)]
                .into_iter()
                .map(|(i, c)| {
                    let (c, nn) = centred(c);
                    (NodeId::from_index(i), c, nn)
                })
                .collect(),
        };
        let (i, _) = head.best().unwrap();
        // x1 or x3 first (nearly the same column); then x3/x1 is collinear and skipped.
        let first = head.take(i);
        assert!(first.index() == 0 || first.index() == 2);
        let (i, _) = head.best().unwrap();
        assert_eq!(head.take(i).index(), 1);
        assert_eq!(head.best(), None, "the remaining candidate is collinear");
        assert!(dot(&head.residual, &head.residual) < 1e-6);
    }
}
