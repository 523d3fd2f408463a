//! The expression DAG: a hash-consed arena of nodes with typed handles.
//!
//! Invariants (checked by [`Dag::from_nodes`], kept by [`Dag::add`]):
//! - children come before parents, so the arena order is a topological order and one
//!   forward loop evaluates everything;
//! - every node is stored once: adding an equal node returns the existing handle, so a
//!   subexpression shared by several features or actions is computed once;
//! - operator nodes have exactly as many children as their operator's arity.

use std::collections::HashMap;
use std::fmt;
use std::hash::{Hash, Hasher};

use crate::ops::Op;

/// A typed handle to a node of a [`Dag`]: its index in the arena.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u32);

impl NodeId {
    /// The arena index.
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// A handle from an arena index. Only meaningful for the DAG the index came from.
    pub fn from_index(index: usize) -> NodeId {
        NodeId(u32::try_from(index).expect("DAG larger than u32::MAX nodes"))
    }
}

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "n{}", self.0)
    }
}

/// One node of the DAG.
#[derive(Debug, Clone, Copy)]
pub enum Node {
    /// Observation component `k`.
    Input(u32),
    /// A constant. Two constants are the same node iff their bit patterns are equal
    /// (so `0.0` and `-0.0` are distinct).
    Const(f64),
    /// A unary operator applied to an earlier node.
    Unary(Op, NodeId),
    /// A binary operator applied to two earlier nodes.
    Binary(Op, NodeId, NodeId),
}

impl Node {
    /// The node's children, in argument order.
    pub fn children(&self) -> impl Iterator<Item = NodeId> + '_ {
        let (a, b) = match *self {
            Node::Input(_) | Node::Const(_) => (None, None),
            Node::Unary(_, a) => (Some(a), None),
            Node::Binary(_, a, b) => (Some(a), Some(b)),
        };
        a.into_iter().chain(b)
    }

    /// The operator of an operator node.
    pub fn op(&self) -> Option<Op> {
        match *self {
            Node::Unary(op, _) | Node::Binary(op, _, _) => Some(op),
            _ => None,
        }
    }
}

impl PartialEq for Node {
    fn eq(&self, other: &Node) -> bool {
        match (*self, *other) {
            (Node::Input(a), Node::Input(b)) => a == b,
            (Node::Const(a), Node::Const(b)) => a.to_bits() == b.to_bits(),
            (Node::Unary(o, a), Node::Unary(p, b)) => o == p && a == b,
            (Node::Binary(o, a, b), Node::Binary(p, c, d)) => o == p && a == c && b == d,
            _ => false,
        }
    }
}

impl Eq for Node {}

impl Hash for Node {
    fn hash<H: Hasher>(&self, state: &mut H) {
        std::mem::discriminant(self).hash(state);
        match *self {
            Node::Input(k) => k.hash(state),
            Node::Const(c) => c.to_bits().hash(state),
            Node::Unary(op, a) => (op, a).hash(state),
            Node::Binary(op, a, b) => (op, a, b).hash(state),
        }
    }
}

/// Why a node list is not a valid DAG.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DagError {
    /// A child handle that does not point to an earlier node.
    #[error(
        "node {node}: argument {child} does not refer to an earlier node \
         (children must come before parents; this is a forward reference or a cycle)"
    )]
    ForwardReference {
        /// The offending node.
        node: usize,
        /// The child index it names.
        child: usize,
    },
    /// An operator node with the wrong number of children.
    #[error("node {node}: operator `{op}` takes {expected} argument(s), got {got}")]
    Arity {
        /// The offending node.
        node: usize,
        /// Its operator.
        op: Op,
        /// The operator's arity.
        expected: usize,
        /// The number of children given.
        got: usize,
    },
    /// The same node stored twice (the DAG must be hash-consed).
    #[error("node {node} is identical to node {first}: each subexpression must be stored once")]
    Duplicate {
        /// The later copy.
        node: usize,
        /// The first occurrence.
        first: usize,
    },
    /// More nodes than handles can address.
    #[error("too many nodes ({0})")]
    TooLarge(usize),
}

/// A hash-consed arena of expression nodes.
#[derive(Debug, Clone, Default)]
pub struct Dag {
    nodes: Vec<Node>,
    memo: HashMap<Node, NodeId>,
    /// Tree size of each node's expression (saturating).
    sizes: Vec<u64>,
    /// Depth of each node's expression (a leaf has depth 1).
    depths: Vec<u32>,
}

impl PartialEq for Dag {
    fn eq(&self, other: &Dag) -> bool {
        self.nodes == other.nodes
    }
}

impl Dag {
    /// An empty DAG.
    pub fn new() -> Dag {
        Dag::default()
    }

    /// Builds a DAG from nodes in arena order, checking every invariant.
    pub fn from_nodes(nodes: impl IntoIterator<Item = Node>) -> Result<Dag, DagError> {
        let mut dag = Dag::new();
        for node in nodes {
            let index = dag.nodes.len();
            if index >= u32::MAX as usize {
                return Err(DagError::TooLarge(index));
            }
            if let Some(&first) = dag.memo.get(&node) {
                return Err(DagError::Duplicate {
                    node: index,
                    first: first.index(),
                });
            }
            for child in node.children() {
                if child.index() >= index {
                    return Err(DagError::ForwardReference {
                        node: index,
                        child: child.index(),
                    });
                }
            }
            if let Some(op) = node.op() {
                let got = node.children().count();
                if got != op.arity() {
                    return Err(DagError::Arity {
                        node: index,
                        op,
                        expected: op.arity(),
                        got,
                    });
                }
            }
            dag.push(node);
        }
        Ok(dag)
    }

    fn push(&mut self, node: Node) -> NodeId {
        let id = NodeId::from_index(self.nodes.len());
        let (size, depth) = node.children().fold((1u64, 0u32), |(s, d), c| {
            (
                s.saturating_add(self.sizes[c.index()]),
                d.max(self.depths[c.index()]),
            )
        });
        self.nodes.push(node);
        self.sizes.push(size);
        self.depths.push(depth + 1);
        self.memo.insert(node, id);
        id
    }

    /// Adds a node, or returns the handle of the equal node already stored.
    ///
    /// # Panics
    /// If a child handle does not belong to this DAG or the arity is wrong: both are
    /// programming errors (untrusted node lists go through [`Dag::from_nodes`]).
    #[track_caller]
    pub fn add(&mut self, node: Node) -> NodeId {
        if let Some(&id) = self.memo.get(&node) {
            return id;
        }
        for child in node.children() {
            assert!(
                child.index() < self.nodes.len(),
                "child {child} is not in this DAG"
            );
        }
        if let Some(op) = node.op() {
            assert_eq!(
                node.children().count(),
                op.arity(),
                "wrong arity for `{op}`"
            );
        }
        self.push(node)
    }

    /// Adds the input variable `k`.
    pub fn input(&mut self, k: usize) -> NodeId {
        self.add(Node::Input(
            u32::try_from(k).expect("input index fits in u32"),
        ))
    }

    /// Adds a constant.
    pub fn constant(&mut self, value: f64) -> NodeId {
        self.add(Node::Const(value))
    }

    /// Adds a unary operator node.
    #[track_caller]
    pub fn unary(&mut self, op: Op, a: NodeId) -> NodeId {
        self.add(Node::Unary(op, a))
    }

    /// Adds a binary operator node.
    #[track_caller]
    pub fn binary(&mut self, op: Op, a: NodeId, b: NodeId) -> NodeId {
        self.add(Node::Binary(op, a, b))
    }

    /// Adds `op` applied to `args` (1 or 2 of them, matching the arity).
    #[track_caller]
    pub fn apply(&mut self, op: Op, args: &[NodeId]) -> NodeId {
        match *args {
            [a] => self.unary(op, a),
            [a, b] => self.binary(op, a, b),
            _ => panic!("`{op}` applied to {} arguments", args.len()),
        }
    }

    /// The handle of a node equal to `node`, if stored.
    pub fn find(&self, node: &Node) -> Option<NodeId> {
        self.memo.get(node).copied()
    }

    /// The node behind a handle.
    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id.index()]
    }

    /// All nodes in arena (topological) order.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// Handles of all nodes in arena order.
    pub fn ids(&self) -> impl ExactSizeIterator<Item = NodeId> + use<> {
        (0..self.nodes.len()).map(NodeId::from_index)
    }

    /// Number of nodes stored.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True if no node is stored.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The expression's size: its node count as a tree, counting a shared subexpression once
    /// per occurrence (saturating at `u64::MAX`).
    pub fn size(&self, id: NodeId) -> u64 {
        self.sizes[id.index()]
    }

    /// The expression's depth: 1 for a variable or a constant, 1 + the deepest child otherwise.
    pub fn depth(&self, id: NodeId) -> u32 {
        self.depths[id.index()]
    }

    /// The largest input index used plus one (0 if no input is used).
    pub fn n_inputs_used(&self) -> usize {
        self.nodes
            .iter()
            .filter_map(|n| match n {
                Node::Input(k) => Some(*k as usize + 1),
                _ => None,
            })
            .max()
            .unwrap_or(0)
    }

    /// Marks the nodes reachable from `roots` (roots included), in arena order.
    pub fn reachable(&self, roots: impl IntoIterator<Item = NodeId>) -> Vec<bool> {
        let mut live = vec![false; self.nodes.len()];
        for r in roots {
            live[r.index()] = true;
        }
        // Parents come after children, so one backward sweep propagates liveness.
        for i in (0..self.nodes.len()).rev() {
            if live[i] {
                for c in self.nodes[i].children() {
                    live[c.index()] = true;
                }
            }
        }
        live
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_consing_shares_nodes() {
        let mut dag = Dag::new();
        let x0 = dag.input(0);
        let x1 = dag.input(1);
        let s = dag.binary(Op::Add, x0, x1);
        assert_eq!(dag.input(0), x0);
        assert_eq!(dag.binary(Op::Add, x0, x1), s);
        assert_ne!(dag.binary(Op::Add, x1, x0), s, "operand order matters");
        assert_eq!(dag.len(), 4);
        let z = dag.constant(0.0);
        let nz = dag.constant(-0.0);
        assert_ne!(z, nz, "signed zeros are different constants");
        assert_eq!(dag.constant(0.0), z);
        let nan = dag.constant(f64::NAN);
        assert_eq!(dag.constant(f64::NAN), nan, "NaN constants hash by bits");
    }

    #[test]
    fn size_and_depth() {
        let mut dag = Dag::new();
        let x0 = dag.input(0);
        let sq = dag.unary(Op::Square, x0);
        let m = dag.binary(Op::Mul, sq, sq);
        let s = dag.unary(Op::Sin, m);
        assert_eq!((dag.size(x0), dag.depth(x0)), (1, 1));
        assert_eq!((dag.size(sq), dag.depth(sq)), (2, 2));
        assert_eq!(
            (dag.size(m), dag.depth(m)),
            (5, 3),
            "shared child counts twice in size"
        );
        assert_eq!((dag.size(s), dag.depth(s)), (6, 4));
    }

    #[test]
    fn size_saturates_instead_of_overflowing() {
        let mut dag = Dag::new();
        let mut e = dag.input(0);
        for _ in 0..100 {
            e = dag.binary(Op::Add, e, e);
        }
        assert_eq!(dag.size(e), u64::MAX);
        assert_eq!(dag.depth(e), 101);
    }

    #[test]
    fn from_nodes_checks_invariants() {
        let n = NodeId::from_index;
        assert_eq!(
            Dag::from_nodes([Node::Input(0), Node::Unary(Op::Sin, n(1))]),
            Err(DagError::ForwardReference { node: 1, child: 1 })
        );
        assert_eq!(
            Dag::from_nodes([Node::Input(0), Node::Unary(Op::Add, n(0))]),
            Err(DagError::Arity {
                node: 1,
                op: Op::Add,
                expected: 2,
                got: 1
            })
        );
        assert_eq!(
            Dag::from_nodes([Node::Input(0), Node::Binary(Op::Sin, n(0), n(0))]),
            Err(DagError::Arity {
                node: 1,
                op: Op::Sin,
                expected: 1,
                got: 2
            })
        );
        assert_eq!(
            Dag::from_nodes([Node::Input(0), Node::Const(1.0), Node::Input(0)]),
            Err(DagError::Duplicate { node: 2, first: 0 })
        );
        let ok = Dag::from_nodes([Node::Input(0), Node::Unary(Op::Sin, n(0))]).unwrap();
        assert_eq!(ok.len(), 2);
    }

    #[test]
    fn reachability() {
        let mut dag = Dag::new();
        let x0 = dag.input(0);
        let x1 = dag.input(1);
        let a = dag.unary(Op::Sin, x0);
        let _dead = dag.unary(Op::Cos, x1);
        let b = dag.binary(Op::Mul, a, x0);
        assert_eq!(dag.reachable([b]), [true, false, true, false, true]);
    }
}
