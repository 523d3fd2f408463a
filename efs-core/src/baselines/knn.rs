//! The k-nearest-neighbours baseline: `sklearn.neighbors.KNeighborsRegressor(n_neighbors=5)`
//! per action on the indicator target: Euclidean distance, uniform weights, the prediction is
//! the mean of the k nearest training targets.
//!
//! **One query for all actions.** The per-action regressors are fitted on the same
//! observations and differ only in their targets, and the neighbour search looks at the
//! observations only: every action's regressor finds the same k neighbours. Action a's
//! prediction is the mean of `I_a` over them, i.e. the fraction of the neighbours where the
//! teacher chose a. So one search gives every action's score: `count_a / k`, the same
//! number (bit for bit: an integer count divided by k) as scikit-learn's `np.mean` of k
//! zeros and ones.
//!
//! **Ties.** Neighbours are ordered by squared distance, then by training-row index: of
//! several training rows at the same distance the lower index wins (scikit-learn's order among
//! equal distances is implementation-defined). The search is exact; its result does not depend
//! on the shape of the k-d tree.
//!
//! **The k-d tree** is written here rather than taken from a crate: the tie rule above must be
//! part of the search (a crate such as `kiddo` does not promise which of several equidistant
//! points it returns, so the scores would depend on its tree layout), and the tree needed is
//! small: median splits on the widest dimension of each node's bounding box, buckets of
//! [`LEAF_SIZE`] rows, depth-first search nearest child first, a node skipped only when the
//! distance to its bounding box is strictly greater than the current k-th distance. The box
//! distance is summed over the dimensions in the same order as a point's distance, and
//! rounding is monotone, so it never exceeds the computed distance of a point inside: pruning
//! cannot lose a neighbour.

use crate::efs::{EfsError, Samples};

use super::{Imitator, check_samples};

/// scikit-learn's default `n_neighbors`.
pub const DEFAULT_K: usize = 5;

/// Most rows in a leaf bucket of the k-d tree.
pub const LEAF_SIZE: usize = 16;

const NONE: u32 = u32::MAX;

#[derive(Debug, Clone, Copy, PartialEq)]
struct KdNode {
    /// Points `start..end` (tree order).
    start: u32,
    end: u32,
    /// Children (`NONE` for a bucket).
    left: u32,
    right: u32,
}

/// An exact k-d tree over points with Euclidean distance.
#[derive(Debug, Clone, PartialEq)]
pub struct KdTree {
    dim: usize,
    /// Row-major coordinates, in tree order.
    points: Vec<f64>,
    /// The original row of every point in tree order.
    index: Vec<u32>,
    nodes: Vec<KdNode>,
    /// Per node, the bounding box: `dim` lower then `dim` upper bounds.
    bounds: Vec<f64>,
}

impl KdTree {
    /// Builds the tree over the rows of `columns` (one column per dimension). Errors when
    /// there are no columns or rows, the columns differ in length, there are 2³² rows or
    /// more, or a value is not finite.
    pub fn build(columns: &[&[f64]]) -> Result<KdTree, EfsError> {
        let bad = |m: String| Err(EfsError::Data(m));
        let Some(first) = columns.first() else {
            return bad("no columns".into());
        };
        let n = first.len();
        if n == 0 {
            return bad("no rows".into());
        }
        if u32::try_from(n).is_err() {
            return bad(format!("{n} rows; a k-d tree takes fewer than 2^32"));
        }
        for (k, c) in columns.iter().enumerate() {
            if c.len() != n {
                return bad(format!("column {k} has {} rows, column 0 has {n}", c.len()));
            }
            if let Some(i) = c.iter().position(|v| !v.is_finite()) {
                return bad(format!("column {k} is not finite at row {i}"));
            }
        }
        let dim = columns.len();
        let mut perm: Vec<u32> = (0..n as u32).collect();
        let mut tree = KdTree {
            dim,
            points: Vec::new(),
            index: Vec::new(),
            nodes: Vec::new(),
            bounds: Vec::new(),
        };
        tree.split(columns, &mut perm, 0);
        tree.points = perm
            .iter()
            .flat_map(|&r| columns.iter().map(move |c| c[r as usize]))
            .collect();
        tree.index = perm;
        Ok(tree)
    }

    /// Adds the node over `perm[offset..offset + perm.len()]` and its subtree; returns its id.
    fn split(&mut self, columns: &[&[f64]], perm: &mut [u32], offset: usize) -> u32 {
        let id = self.nodes.len() as u32;
        let mut lo = vec![f64::INFINITY; self.dim];
        let mut hi = vec![f64::NEG_INFINITY; self.dim];
        for &r in perm.iter() {
            for (d, c) in columns.iter().enumerate() {
                let v = c[r as usize];
                lo[d] = lo[d].min(v);
                hi[d] = hi[d].max(v);
            }
        }
        self.bounds.extend_from_slice(&lo);
        self.bounds.extend_from_slice(&hi);
        self.nodes.push(KdNode {
            start: offset as u32,
            end: (offset + perm.len()) as u32,
            left: NONE,
            right: NONE,
        });
        // The widest dimension (the first of equally wide ones).
        let mut widest = 0;
        for d in 1..self.dim {
            if hi[d] - lo[d] > hi[widest] - lo[widest] {
                widest = d;
            }
        }
        if perm.len() <= LEAF_SIZE || hi[widest] - lo[widest] <= 0.0 {
            return id;
        }
        let mid = perm.len() / 2;
        let c = columns[widest];
        perm.select_nth_unstable_by(mid, |&a, &b| {
            c[a as usize].total_cmp(&c[b as usize]).then(a.cmp(&b))
        });
        let (left, right) = perm.split_at_mut(mid);
        let l = self.split(columns, left, offset);
        let r = self.split(columns, right, offset + mid);
        self.nodes[id as usize].left = l;
        self.nodes[id as usize].right = r;
        id
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether there are no points (never true for a built tree).
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// Number of dimensions.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The `k` nearest points of `query` as `(squared distance, row)`, nearest first, ties
    /// to the lower row; fewer when there are fewer points. Writes into `out` (cleared first).
    /// A query with a NaN component has no neighbours.
    ///
    /// # Panics
    /// If `query` does not have [`KdTree::dim`] components.
    #[track_caller]
    pub fn nearest_into(&self, query: &[f64], k: usize, out: &mut Vec<(f64, u32)>) {
        assert_eq!(query.len(), self.dim, "query length");
        out.clear();
        if k == 0 || query.iter().any(|v| v.is_nan()) {
            return;
        }
        self.search(0, query, k, out);
    }

    /// [`KdTree::nearest_into`] into a new vector.
    pub fn nearest(&self, query: &[f64], k: usize) -> Vec<(f64, u32)> {
        let mut out = Vec::with_capacity(k);
        self.nearest_into(query, k, &mut out);
        out
    }

    fn box_dist(&self, node: u32, q: &[f64]) -> f64 {
        let b = &self.bounds[2 * self.dim * node as usize..2 * self.dim * (node as usize + 1)];
        let (lo, hi) = b.split_at(self.dim);
        let mut s = 0.0;
        for d in 0..self.dim {
            let diff = q[d] - q[d].clamp(lo[d], hi[d]);
            s += diff * diff;
        }
        s
    }

    fn search(&self, node: u32, q: &[f64], k: usize, best: &mut Vec<(f64, u32)>) {
        let n = self.nodes[node as usize];
        if n.left == NONE {
            for i in n.start as usize..n.end as usize {
                let p = &self.points[i * self.dim..(i + 1) * self.dim];
                let mut s = 0.0;
                for d in 0..self.dim {
                    let diff = q[d] - p[d];
                    s += diff * diff;
                }
                offer(best, k, (s, self.index[i]));
            }
            return;
        }
        let (dl, dr) = (self.box_dist(n.left, q), self.box_dist(n.right, q));
        let order = if dr < dl {
            [(n.right, dr), (n.left, dl)]
        } else {
            [(n.left, dl), (n.right, dr)]
        };
        for (child, bound) in order {
            if best.len() == k && bound > best[k - 1].0 {
                continue;
            }
            self.search(child, q, k, best);
        }
    }
}

/// Keeps `best` the (at most) `k` smallest candidates by (distance, row), sorted.
#[inline]
fn offer(best: &mut Vec<(f64, u32)>, k: usize, cand: (f64, u32)) {
    let less = |a: &(f64, u32), b: &(f64, u32)| a.0 < b.0 || (a.0 == b.0 && a.1 < b.1);
    if best.len() == k {
        if !less(&cand, &best[k - 1]) {
            return;
        }
        best.pop();
    }
    let at = best
        .iter()
        .position(|b| less(&cand, b))
        .unwrap_or(best.len());
    best.insert(at, cand);
}

/// The KNN baseline: the k nearest training rows vote, every action's score being the
/// fraction of them where the teacher chose it (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Knn {
    tree: KdTree,
    actions: Vec<u32>,
    n_actions: usize,
    k: usize,
}

impl Knn {
    /// Indexes the behaviour data for `k` neighbours. Errors on unusable data (see
    /// [`super::fit`]), `k = 0`, or fewer than `k` rows (as scikit-learn refuses
    /// `n_neighbors > n_samples`).
    pub fn fit(data: &Samples<'_>, k: usize) -> Result<Knn, EfsError> {
        if k == 0 {
            return Err(EfsError::Param("k must be at least 1".into()));
        }
        if data.commands.is_some() {
            return Err(EfsError::Param(
                "KNN votes over discrete actions: continuous commands take the tree or the \
                 linear baseline"
                    .into(),
            ));
        }
        check_samples(data, k)?;
        let columns: Vec<&[f64]> = data.columns.iter().map(Vec::as_slice).collect();
        Ok(Knn {
            tree: KdTree::build(&columns)?,
            actions: data.actions.to_vec(),
            n_actions: data.n_actions,
            k,
        })
    }

    /// The number of neighbours.
    pub fn k(&self) -> usize {
        self.k
    }

    /// The index over the training observations.
    pub fn tree(&self) -> &KdTree {
        &self.tree
    }
}

impl Imitator for Knn {
    fn n_obs(&self) -> usize {
        self.tree.dim()
    }

    fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// `count_a / k` for every action; all NaN when the observation has a NaN component (so
    /// [`Imitator::act`] picks action 0).
    #[track_caller]
    fn scores_into(&self, obs: &[f64], out: &mut [f64]) {
        assert_eq!(out.len(), self.n_actions, "scores length");
        let mut near = Vec::with_capacity(self.k);
        self.tree.nearest_into(obs, self.k, &mut near);
        if near.is_empty() {
            out.fill(f64::NAN);
            return;
        }
        let mut counts = vec![0u32; self.n_actions];
        for &(_, row) in &near {
            counts[self.actions[row as usize] as usize] += 1;
        }
        for (o, &c) in out.iter_mut().zip(&counts) {
            *o = f64::from(c) / self.k as f64;
        }
    }
}
