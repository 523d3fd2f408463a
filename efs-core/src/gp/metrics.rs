//! Structure metrics of expressions and policies (the paper's Tables 6 and 7), for EFS and GP
//! policies alike.
//!
//! Every metric is defined on the expression **expanded as a tree**: a subexpression that
//! occurs twice counts twice. They are computed on the DAG in one pass over the nodes below
//! the root (memoised per node), never by expanding the tree, and saturate at `u64::MAX`.
//!
//! **Depth convention: the root is at depth 1.** A lone variable or constant has depth 1
//! (this is [`Dag::depth`]), `x0 + x1` has depth 2 and its two leaves are at depth 2.
//! - [`tree_depth`]: the number of nodes on the longest root-to-leaf path.
//! - [`leaves`]: the number of leaf occurrences.
//! - [`weighted_leaves`]: Σ over the leaf occurrences of their depth. For `x0 + x1` it is
//!   2 + 2 = 4; for `sin(x0) * 3` it is 3 + 2 = 5; for a lone leaf it is 1.
//!
//! With the root at depth 0 instead, every leaf is one shallower:
//! weighted leaves (root depth 0) = [`weighted_leaves`] − [`leaves`], depth = [`tree_depth`] − 1.

use crate::dag::{Dag, Node, NodeId};
use crate::policy::ValidPolicy;

/// The shape of one expression (or of one policy head, see [`head_shapes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Shape {
    /// Longest root-to-leaf path in nodes (root depth 1).
    pub depth: u32,
    /// Leaf occurrences.
    pub leaves: u64,
    /// Σ over the leaf occurrences of their depth (root depth 1).
    pub weighted_leaves: u64,
    /// Node occurrences (the tree size, as [`Dag::size`]).
    pub size: u64,
}

impl Shape {
    /// Adds another shape as a sibling term: depths take the maximum, counts add up.
    pub fn combine(self, other: Shape) -> Shape {
        Shape {
            depth: self.depth.max(other.depth),
            leaves: self.leaves.saturating_add(other.leaves),
            weighted_leaves: self.weighted_leaves.saturating_add(other.weighted_leaves),
            size: self.size.saturating_add(other.size),
        }
    }
}

/// Depth of the expression `id` (root depth 1: a leaf has depth 1).
pub fn tree_depth(dag: &Dag, id: NodeId) -> u32 {
    dag.depth(id)
}

/// Number of leaf occurrences of the expression `id`.
pub fn leaves(dag: &Dag, id: NodeId) -> u64 {
    shape(dag, id).leaves
}

/// The weighted number of leaf nodes of `id`: Σ over the leaf occurrences of the expanded
/// tree of their depth, the root being at depth 1.
///
/// Memoised per node: with `l(n)` the leaf count and `w(n)` the weighted count of `n`'s own
/// tree, a leaf has `l = w = 1`, and an operator node has `l = Σ l(c)` and
/// `w = Σ (w(c) + l(c))` over its children `c` (each leaf is one level deeper below `n`).
pub fn weighted_leaves(dag: &Dag, id: NodeId) -> u64 {
    shape(dag, id).weighted_leaves
}

/// Depth, leaf count, weighted leaf count and size of `id` in one pass.
pub fn shape(dag: &Dag, id: NodeId) -> Shape {
    let live = dag.reachable([id]);
    let mut memo: Vec<(u64, u64)> = vec![(0, 0); id.index() + 1];
    for i in 0..=id.index() {
        if !live[i] {
            continue;
        }
        let node = dag.node(NodeId::from_index(i));
        memo[i] = match node {
            Node::Input(_) | Node::Const(_) => (1, 1),
            _ => node.children().fold((0u64, 0u64), |(l, w), c| {
                let (cl, cw) = memo[c.index()];
                (
                    l.saturating_add(cl),
                    w.saturating_add(cw).saturating_add(cl),
                )
            }),
        };
    }
    let (leaves, weighted_leaves) = memo[id.index()];
    Shape {
        depth: dag.depth(id),
        leaves,
        weighted_leaves,
        size: dag.size(id),
    }
}

/// The shape of every head of a policy, in action order.
///
/// A head `intercept + Σ c_i · f_i` is measured as the forest of its terms: the depth is the
/// deepest term's, the leaf counts and sizes are summed over the terms, and the linear
/// combination itself adds no level (the intercept and coefficients are not leaves). For a
/// GP head, a single tree with coefficient 1, this is exactly the tree's shape; for an EFS
/// head the raw variables it uses count as terms of depth 1. A head with no term has the
/// default (all-zero) shape.
pub fn head_shapes(policy: &ValidPolicy) -> Vec<Shape> {
    policy
        .heads()
        .iter()
        .map(|head| {
            head.iter()
                .map(|&(id, _)| shape(policy.dag(), id))
                .fold(Shape::default(), Shape::combine)
        })
        .collect()
}

/// The policy's shapes summed over the heads (depths added up too), the paper's
/// "sum over regressors".
pub fn policy_totals(policy: &ValidPolicy) -> Shape {
    head_shapes(policy)
        .into_iter()
        .fold(Shape::default(), |t, s| Shape {
            depth: t.depth.saturating_add(s.depth),
            ..t.combine(s)
        })
}
