//! The decision-tree baseline: CART regression trees exactly as
//! `sklearn.tree.DecisionTreeRegressor()` grows them with its defaults (scikit-learn 1.9,
//! `_splitter.pyx`, `_partitioner.pyx`, `_criterion.pyx`, `_tree.pyx`), one tree per action on
//! the indicator target.
//!
//! The defaults: squared error, the best splitter, no depth limit, `min_samples_split = 2`,
//! `min_samples_leaf = 1`, all features considered at every node, no pruning. In detail:
//!
//! - **float32 features.** scikit-learn's trees convert X to `float32` (its `DTYPE`) for
//!   fitting and for prediction. So does this module: every observation is rounded to the
//!   nearest `f32` (values beyond `f32`'s range are an error at fit time, as in
//!   scikit-learn), and prediction compares the `f32` observation, widened, with the `f64`
//!   threshold.
//! - **Leaves.** A node is a leaf when it has fewer than 2 rows, when its impurity
//!   `Σy²/n − (Σy/n)²` is at most `f64::EPSILON`, when no split exists (every feature is
//!   constant in it), or when the best split's weighted impurity decrease is below
//!   `−f64::EPSILON`. Note: scikit-learn does **not** require the best split to reduce the
//!   impurity: a split that leaves it unchanged (e.g. y = (0, 1, 0, 1) on x = (0, 0, 1, 1)) is
//!   still made; only a numerically negative decrease stops it. The leaf (and every node)
//!   predicts the mean of its rows.
//! - **Candidate splits.** Per feature, the node's rows are sorted by value. A feature whose
//!   largest value is at most its smallest plus [`FEATURE_THRESHOLD`] (1e-7, `float32`
//!   arithmetic) is constant and skipped. Between consecutive sorted rows p−1 and p, a split is
//!   a candidate only when `v[p] > v[p−1] + 1e-7` in `float32` arithmetic (so values closer
//!   than that, and adjacent `float32` values near 1, count as equal). Its threshold is
//!   `v[p−1]/2 + v[p]/2` in `f64` (scikit-learn's "sum of halves"). Older versions fell back
//!   to `v[p−1]` when that midpoint equalled `v[p]`; for two `float32` values halved and
//!   added in `f64` it never does, so the rule is the same. Rows with `x ≤ threshold` go left.
//! - **Best split.** The candidate with the largest proxy `S_L²/n_L + S_R²/n_R` (S = sum of
//!   the targets on each side), compared with `>`, so the first of equal candidates wins.
//!   scikit-learn visits the features in a random order (`random_state=None`), which only
//!   matters for exact ties between features; **here the features are visited in column order
//!   and, within a feature, thresholds in increasing order: ties go to the first feature in
//!   column order, then the lowest threshold.**
//! - **Node order**: depth first, left child first (scikit-learn's node numbering).
//! - **Missing values** cannot occur in training (observations are finite); at prediction a
//!   NaN goes to the child that had more training rows (the right one on equal counts), as
//!   scikit-learn does for a tree trained without missing values.
//!
//! For 0/1 targets every sum is an exact integer, so the tree (splits, thresholds and leaf
//! values) is bit-for-bit scikit-learn's whenever scikit-learn's own tie-breaking does not
//! matter. For other targets the sums are accumulated in a different order than
//! scikit-learn's (it partitions its sample array in place), which can change the last bits.
//!
//! **Speed.** Each feature is sorted once for the whole fit (shared by all actions); a split
//! partitions every feature's sorted rows stably in O(n), so each level of the tree costs
//! O(n · features) and the fit O(n · features · depth) with sequential memory access.

use rayon::prelude::*;

use crate::efs::{EfsError, Samples};

use super::{Imitator, check_samples};

/// Values of one feature closer than this (in `float32` arithmetic) are treated as equal,
/// as scikit-learn's `FEATURE_THRESHOLD`.
pub const FEATURE_THRESHOLD: f32 = 1e-7;

/// Marks "no child" in [`TreeNode::left`] and [`TreeNode::right`].
pub const LEAF: u32 = u32::MAX;

/// One node of a [`RegressionTree`], with scikit-learn's `tree_` attributes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TreeNode {
    /// Index of the left child (`x ≤ threshold`), or [`LEAF`].
    pub left: u32,
    /// Index of the right child, or [`LEAF`].
    pub right: u32,
    /// The feature tested (0 for a leaf).
    pub feature: u32,
    /// The threshold (0 for a leaf).
    pub threshold: f64,
    /// The mean target of the node's training rows (the prediction at a leaf).
    pub value: f64,
    /// The node's impurity `Σy²/n − (Σy/n)²` as scikit-learn computes it.
    pub impurity: f64,
    /// Number of training rows in the node.
    pub n_samples: u32,
    /// Where a NaN goes: left when the left child had more training rows.
    pub nan_left: bool,
}

impl TreeNode {
    /// Whether the node is a leaf.
    pub fn is_leaf(&self) -> bool {
        self.left == LEAF
    }
}

/// A fitted CART regression tree.
#[derive(Debug, Clone, PartialEq)]
pub struct RegressionTree {
    nodes: Vec<TreeNode>,
    n_features: usize,
    depths: Vec<u32>,
}

impl RegressionTree {
    /// Fits a tree on `columns` (one per feature, equal lengths) against `y`. Sorts the
    /// features first; to fit several targets on the same features, use [`Presorted`].
    pub fn fit(columns: &[&[f64]], y: &[f64]) -> Result<RegressionTree, EfsError> {
        Presorted::new(columns)?.fit(y)
    }

    /// The prediction for one row (`x[k]` = feature `k`), by traversal.
    ///
    /// # Panics
    /// If `x` has fewer components than the tree has features.
    #[track_caller]
    pub fn predict(&self, x: &[f64]) -> f64 {
        assert!(x.len() >= self.n_features, "observation length");
        let mut i = 0;
        loop {
            let node = &self.nodes[i];
            if node.is_leaf() {
                return node.value;
            }
            let v = x[node.feature as usize] as f32;
            let left = if v.is_nan() {
                node.nan_left
            } else {
                f64::from(v) <= node.threshold
            };
            i = if left { node.left } else { node.right } as usize;
        }
    }

    /// The nodes in scikit-learn's order (depth first, left first; node 0 is the root).
    pub fn nodes(&self) -> &[TreeNode] {
        &self.nodes
    }

    /// Number of features it was fitted on.
    pub fn n_features(&self) -> usize {
        self.n_features
    }

    /// Number of nodes (`tree_.node_count`).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Depth of the deepest leaf, the root having depth 0 (`get_depth()`).
    pub fn depth(&self) -> usize {
        self.depths.iter().copied().max().unwrap_or(0) as usize
    }

    /// Number of leaves (`get_n_leaves()`).
    pub fn n_leaves(&self) -> usize {
        self.nodes.iter().filter(|n| n.is_leaf()).count()
    }

    /// Σ over the leaves of their depth: the "weighted number of leaf nodes" of the paper's
    /// Table 7.
    pub fn leaf_depth_sum(&self) -> u64 {
        self.nodes
            .iter()
            .zip(&self.depths)
            .filter(|(n, _)| n.is_leaf())
            .map(|(_, &d)| u64::from(d))
            .sum()
    }

    /// The depth of every node (root 0), in node order.
    pub fn node_depths(&self) -> &[u32] {
        &self.depths
    }
}

/// Features rounded to `f32` and sorted once, to fit several trees on the same rows.
#[derive(Debug, Clone)]
pub struct Presorted {
    n_rows: usize,
    /// Per feature, the `f32` values in row order.
    values: Vec<Vec<f32>>,
    /// Per feature, the rows sorted by value (ties by row).
    order: Vec<Vec<u32>>,
}

impl Presorted {
    /// Rounds every value to `f32` and sorts every feature. Errors when there are no
    /// features or rows, when the columns differ in length, when there are 2³² rows or more,
    /// or when a value is not finite (also after rounding to `f32`).
    pub fn new(columns: &[&[f64]]) -> Result<Presorted, EfsError> {
        let bad = |m: String| Err(EfsError::Data(m));
        let Some(first) = columns.first() else {
            return bad("no feature columns".into());
        };
        let n = first.len();
        if n == 0 {
            return bad("no rows".into());
        }
        if u32::try_from(n).is_err() {
            return bad(format!("{n} rows; a tree takes fewer than 2^32"));
        }
        let mut values = Vec::with_capacity(columns.len());
        for (k, c) in columns.iter().enumerate() {
            if c.len() != n {
                return bad(format!(
                    "feature {k} has {} rows, feature 0 has {n}",
                    c.len()
                ));
            }
            let v: Vec<f32> = c.iter().map(|&x| x as f32).collect();
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return bad(format!(
                    "feature {k} at row {i} ({}) is not finite as a float32 (trees use float32, as scikit-learn's)",
                    c[i]
                ));
            }
            values.push(v);
        }
        let order = values
            .iter()
            .map(|v| {
                let mut o: Vec<u32> = (0..n as u32).collect();
                // Stable: equal values keep row order.
                o.sort_by(|&a, &b| v[a as usize].total_cmp(&v[b as usize]));
                o
            })
            .collect();
        Ok(Presorted {
            n_rows: n,
            values,
            order,
        })
    }

    /// Number of rows.
    pub fn n_rows(&self) -> usize {
        self.n_rows
    }

    /// Grows the tree for target `y` (one value per row). Errors when `y` has the wrong length
    /// or a non-finite value.
    pub fn fit(&self, y: &[f64]) -> Result<RegressionTree, EfsError> {
        if y.len() != self.n_rows {
            return Err(EfsError::Data(format!(
                "{} targets for {} rows",
                y.len(),
                self.n_rows
            )));
        }
        if let Some(i) = y.iter().position(|v| !v.is_finite()) {
            return Err(EfsError::Data(format!("target {i} is not finite")));
        }
        Ok(Builder::new(self, y).grow())
    }
}

/// The best split of a node: feature, position in the node's sorted rows, threshold.
#[derive(Debug, Clone, Copy)]
struct Split {
    feature: usize,
    pos: usize,
    threshold: f64,
}

/// A node waiting to be grown: rows `start..end` of every feature's working arrays.
#[derive(Debug, Clone, Copy)]
struct Pending {
    start: usize,
    end: usize,
    depth: u32,
    parent: u32,
    is_left: bool,
    /// The node's impurity as its parent's split computed it (`None` for the root).
    impurity: Option<f64>,
}

/// Per feature, the node ranges of (row, value, target), each range sorted by value.
struct Builder {
    rows: Vec<Vec<u32>>,
    values: Vec<Vec<f32>>,
    targets: Vec<Vec<f64>>,
    goes_left: Vec<bool>,
    scratch: Vec<(u32, f32, f64)>,
    n_rows: usize,
}

impl Builder {
    fn new(pre: &Presorted, y: &[f64]) -> Builder {
        let rows = pre.order.clone();
        let values = rows
            .iter()
            .zip(&pre.values)
            .map(|(o, v)| o.iter().map(|&r| v[r as usize]).collect())
            .collect();
        let targets = rows
            .iter()
            .map(|o| o.iter().map(|&r| y[r as usize]).collect())
            .collect();
        Builder {
            rows,
            values,
            targets,
            goes_left: vec![false; pre.n_rows],
            scratch: Vec::with_capacity(pre.n_rows),
            n_rows: pre.n_rows,
        }
    }

    fn grow(mut self) -> RegressionTree {
        let n_features = self.rows.len();
        let mut nodes: Vec<TreeNode> = Vec::new();
        let mut depths = Vec::new();
        let mut stack = vec![Pending {
            start: 0,
            end: self.n_rows,
            depth: 0,
            parent: LEAF,
            is_left: false,
            impurity: None,
        }];
        let n_total = self.n_rows as f64;
        while let Some(rec) = stack.pop() {
            let (s, e) = (rec.start, rec.end);
            let m = e - s;
            let mf = m as f64;
            let (mut sum, mut sq) = (0.0, 0.0);
            for &y in &self.targets[0][s..e] {
                sum += y;
                sq += y * y;
            }
            let impurity = rec.impurity.unwrap_or_else(|| {
                let mean = sum / mf;
                sq / mf - mean * mean
            });
            let mut split = None;
            if m >= 2 && impurity > f64::EPSILON {
                split = self.best_split(s, e, sum);
            }
            // The children's impurities and the decrease, as scikit-learn computes them.
            let mut children = (0.0, 0.0);
            if let Some(sp) = split {
                let (nl, nr) = (sp.pos as f64, (m - sp.pos) as f64);
                let (mut sl, mut sql) = (0.0, 0.0);
                for &y in &self.targets[sp.feature][s..s + sp.pos] {
                    sl += y;
                    sql += y * y;
                }
                let sr = sum - sl;
                let sqr = sq - sql;
                let (ml, mr) = (sl / nl, sr / nr);
                let imp_left = sql / nl - ml * ml;
                let imp_right = sqr / nr - mr * mr;
                let improvement =
                    (mf / n_total) * (impurity - (nr / mf * imp_right) - (nl / mf * imp_left));
                if improvement + f64::EPSILON < 0.0 {
                    split = None;
                } else {
                    children = (imp_left, imp_right);
                }
            }
            let id = nodes.len() as u32;
            if rec.parent != LEAF {
                let p = &mut nodes[rec.parent as usize];
                if rec.is_left {
                    p.left = id;
                } else {
                    p.right = id;
                }
            }
            nodes.push(TreeNode {
                left: LEAF,
                right: LEAF,
                feature: split.map_or(0, |sp| sp.feature as u32),
                threshold: split.map_or(0.0, |sp| sp.threshold),
                value: sum / mf,
                impurity,
                n_samples: m as u32,
                nan_left: split.is_some_and(|sp| sp.pos > m - sp.pos),
            });
            depths.push(rec.depth);
            if let Some(sp) = split {
                self.partition(s, e, sp);
                let mid = s + sp.pos;
                // Right pushed first so that the left child is grown (and numbered) first.
                stack.push(Pending {
                    start: mid,
                    end: e,
                    depth: rec.depth + 1,
                    parent: id,
                    is_left: false,
                    impurity: Some(children.1),
                });
                stack.push(Pending {
                    start: s,
                    end: mid,
                    depth: rec.depth + 1,
                    parent: id,
                    is_left: true,
                    impurity: Some(children.0),
                });
            }
        }
        RegressionTree {
            nodes,
            n_features,
            depths,
        }
    }

    /// The best split of rows `s..e` (target sum `sum`), or `None` when every feature is
    /// constant there.
    fn best_split(&self, s: usize, e: usize, sum: f64) -> Option<Split> {
        let m = e - s;
        let mut best: Option<Split> = None;
        let mut best_proxy = f64::NEG_INFINITY;
        for f in 0..self.rows.len() {
            let v = &self.values[f][s..e];
            let y = &self.targets[f][s..e];
            if v[m - 1] <= v[0] + FEATURE_THRESHOLD {
                continue;
            }
            let mut sl = 0.0;
            for p in 1..m {
                sl += y[p - 1];
                if v[p] <= v[p - 1] + FEATURE_THRESHOLD {
                    continue;
                }
                let (nl, nr) = (p as f64, (m - p) as f64);
                let sr = sum - sl;
                let proxy = sl * sl / nl + sr * sr / nr;
                if proxy > best_proxy {
                    best_proxy = proxy;
                    best = Some(Split {
                        feature: f,
                        pos: p,
                        threshold: f64::from(v[p - 1]) / 2.0 + f64::from(v[p]) / 2.0,
                    });
                }
            }
        }
        best
    }

    /// Splits rows `s..e` of every feature stably into the left part (the first `pos` rows of
    /// the split feature) and the right part.
    fn partition(&mut self, s: usize, e: usize, sp: Split) {
        let mid = s + sp.pos;
        for (p, &r) in self.rows[sp.feature][s..e].iter().enumerate() {
            self.goes_left[r as usize] = s + p < mid;
        }
        for f in 0..self.rows.len() {
            if f == sp.feature {
                continue;
            }
            let (rows, values, targets) =
                (&mut self.rows[f], &mut self.values[f], &mut self.targets[f]);
            self.scratch.clear();
            let mut w = s;
            for p in s..e {
                let r = rows[p];
                if self.goes_left[r as usize] {
                    rows[w] = r;
                    values[w] = values[p];
                    targets[w] = targets[p];
                    w += 1;
                } else {
                    self.scratch.push((r, values[p], targets[p]));
                }
            }
            debug_assert_eq!(w, mid);
            for (k, &(r, v, y)) in self.scratch.iter().enumerate() {
                rows[w + k] = r;
                values[w + k] = v;
                targets[w + k] = y;
            }
        }
    }
}

/// The decision-tree baseline: one [`RegressionTree`] per action on the indicator target.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeImitator {
    trees: Vec<RegressionTree>,
    n_obs: usize,
}

impl TreeImitator {
    /// Fits one tree per action (in parallel over the actions; each tree is deterministic, so
    /// the thread count changes nothing). Errors on unusable data (see [`super::fit`]).
    pub fn fit(data: &Samples<'_>) -> Result<TreeImitator, EfsError> {
        check_samples(data, 1)?;
        let columns: Vec<&[f64]> = data.columns.iter().map(Vec::as_slice).collect();
        let pre = Presorted::new(&columns)?;
        let trees = (0..data.n_actions)
            .into_par_iter()
            .map(|a| pre.fit(&data.target(a)))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(TreeImitator {
            trees,
            n_obs: data.columns.len(),
        })
    }

    /// The trees, one per action.
    pub fn trees(&self) -> &[RegressionTree] {
        &self.trees
    }
}

impl Imitator for TreeImitator {
    fn n_obs(&self) -> usize {
        self.n_obs
    }

    fn n_actions(&self) -> usize {
        self.trees.len()
    }

    #[track_caller]
    fn scores_into(&self, obs: &[f64], out: &mut [f64]) {
        assert_eq!(obs.len(), self.n_obs, "observation length");
        assert_eq!(out.len(), self.trees.len(), "scores length");
        for (o, t) in out.iter_mut().zip(&self.trees) {
            *o = t.predict(obs);
        }
    }
}
