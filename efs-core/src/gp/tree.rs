//! GP trees in a hash-consed [`Dag`] and the Koza-style variation operators on them.
//!
//! A tree is the expression below a root [`NodeId`]. Positions are counted in the expanded
//! tree (a subexpression that occurs twice has two positions), in preorder. Because the DAG is
//! hash-consed, replacing the subtree at a position rebuilds only the spine from that position
//! to the root; every other subtree of the offspring is the parent's node.
//!
//! **Heights** follow Koza, DEAP and gplearn: a lone leaf has height 0, so the height of a
//! tree is [`Dag::depth`] − 1 (the number of edges on its longest root-to-leaf path).

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::ValidGpParams;
use crate::dag::{Dag, Node, NodeId};
use crate::ops::Op;

/// A position in a tree: the path from the root (each step: an ancestor and which of its
/// children the path takes) and the node found there.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Point {
    /// `(ancestor, child index)` from the root down.
    pub path: Vec<(NodeId, usize)>,
    /// The node at the position.
    pub node: NodeId,
}

impl Point {
    /// Depth of the position: 0 for the root.
    pub fn depth(&self) -> usize {
        self.path.len()
    }
}

/// The population's DAG with the primitive set and the limits of a GP run.
#[derive(Debug, Clone)]
pub struct Forest {
    dag: Dag,
    /// Number of leaf positions of each node's tree (saturating), aligned with the arena.
    leaves: Vec<u64>,
    inputs: Vec<NodeId>,
    ops: Vec<Op>,
    unary: Vec<Op>,
    binary: Vec<Op>,
    constants: Option<(f64, f64)>,
    constant_jitter: f64,
    terminal_ratio: f64,
    p_internal: f64,
    max_height: u32,
    max_size: u64,
    init_heights: (u32, u32),
    mutation_max_height: u32,
}

impl Forest {
    /// A forest over `n_inputs` observation variables (nodes `0..n_inputs` are the inputs).
    pub fn new(n_inputs: usize, params: &ValidGpParams) -> Forest {
        let mut f = Forest {
            dag: Dag::new(),
            leaves: Vec::new(),
            inputs: Vec::new(),
            ops: params.operators.clone(),
            unary: params
                .operators
                .iter()
                .copied()
                .filter(|o| o.arity() == 1)
                .collect(),
            binary: params
                .operators
                .iter()
                .copied()
                .filter(|o| o.arity() == 2)
                .collect(),
            constants: params.constants,
            constant_jitter: params.constant_jitter,
            terminal_ratio: 0.0,
            p_internal: params.p_internal,
            max_height: params.max_height,
            max_size: params.max_size,
            init_heights: (params.init_min_height, params.init_max_height),
            mutation_max_height: params.mutation_max_height,
        };
        for k in 0..n_inputs {
            let id = f.add(Node::Input(k as u32));
            f.inputs.push(id);
        }
        let n_terminals = (n_inputs + usize::from(f.constants.is_some())) as f64;
        // DEAP's terminal ratio: terminals / (terminals + functions).
        f.terminal_ratio = n_terminals / (n_terminals + f.ops.len() as f64);
        f
    }

    /// The DAG holding every tree.
    pub fn dag(&self) -> &Dag {
        &self.dag
    }

    /// Adds a node (or finds the equal one).
    pub fn add(&mut self, node: Node) -> NodeId {
        let id = self.dag.add(node);
        if id.index() == self.leaves.len() {
            let l = match node {
                Node::Input(_) | Node::Const(_) => 1,
                _ => node
                    .children()
                    .fold(0u64, |s, c| s.saturating_add(self.leaves[c.index()])),
            };
            self.leaves.push(l);
        }
        id
    }

    /// The height of a tree: 0 for a leaf.
    pub fn height(&self, id: NodeId) -> u32 {
        self.dag.depth(id) - 1
    }

    /// The number of leaf positions of a tree.
    pub fn leaves(&self, id: NodeId) -> u64 {
        self.leaves[id.index()]
    }

    fn internal(&self, id: NodeId) -> u64 {
        self.dag.size(id) - self.leaves(id)
    }

    /// True if a tree is within the height and size limits.
    pub fn within_limits(&self, id: NodeId) -> bool {
        self.height(id) <= self.max_height && self.dag.size(id) <= self.max_size
    }

    /// A random terminal: one of the inputs or an ephemeral random constant, uniformly (the
    /// constant counts as one more terminal, as in gplearn).
    pub fn random_terminal(&mut self, rng: &mut ChaCha8Rng) -> NodeId {
        let n = self.inputs.len() + usize::from(self.constants.is_some());
        let k = rng.random_range(0..n);
        match self.constants {
            Some((lo, hi)) if k == self.inputs.len() => {
                let u: f64 = rng.random();
                self.add(Node::Const(lo + (hi - lo) * u))
            }
            _ => self.inputs[k],
        }
    }

    /// A random tree of height at most `max_h`: with `full`, every leaf is at height `max_h`
    /// (Koza's full method); otherwise a position at depth `min_h` or deeper becomes a
    /// terminal with probability terminals / (terminals + operators) (the grow method as
    /// DEAP's `genGrow`). Operators are drawn uniformly from the operator set.
    pub fn random_tree(
        &mut self,
        rng: &mut ChaCha8Rng,
        min_h: u32,
        max_h: u32,
        full: bool,
    ) -> NodeId {
        self.build(rng, 0, min_h, max_h, full)
    }

    fn build(
        &mut self,
        rng: &mut ChaCha8Rng,
        depth: u32,
        min_h: u32,
        max_h: u32,
        full: bool,
    ) -> NodeId {
        let terminal = self.ops.is_empty()
            || depth >= max_h
            || (!full && depth >= min_h && rng.random::<f64>() < self.terminal_ratio);
        if terminal {
            return self.random_terminal(rng);
        }
        let op = self.ops[rng.random_range(0..self.ops.len())];
        let a = self.build(rng, depth + 1, min_h, max_h, full);
        let node = if op.arity() == 1 {
            Node::Unary(op, a)
        } else {
            let b = self.build(rng, depth + 1, min_h, max_h, full);
            Node::Binary(op, a, b)
        };
        self.add(node)
    }

    /// Koza's ramped half-and-half: the heights `init_min_height..=init_max_height` get equal
    /// shares of the population, and within each height half the trees are full and half
    /// grown (grow with the minimum height as in DEAP's `genHalfAndHalf`). A tree equal to
    /// one already drawn is drawn again, up to 20 times (Koza's initial variety).
    pub fn ramped(&mut self, rng: &mut ChaCha8Rng, count: usize) -> Vec<NodeId> {
        let (lo, hi) = self.init_heights;
        let n_heights = (hi - lo + 1) as usize;
        let mut seen = std::collections::HashSet::new();
        let mut trees = Vec::with_capacity(count);
        for i in 0..count {
            let h = lo + ((i / 2) % n_heights) as u32;
            let full = i % 2 == 0;
            let mut t = self.random_tree(rng, lo, h, full);
            for _ in 0..20 {
                if !seen.contains(&t) {
                    break;
                }
                t = self.random_tree(rng, lo, h, full);
            }
            seen.insert(t);
            trees.push(t);
        }
        trees
    }

    /// A position drawn by Koza's rule: an operator node with probability `p_internal` (if the
    /// tree has one), else a leaf, uniformly among the positions of that kind.
    pub fn koza_point(&self, rng: &mut ChaCha8Rng, root: NodeId) -> Point {
        let internal = self.internal(root);
        if internal > 0 && rng.random::<f64>() < self.p_internal {
            self.nth_internal(root, rng.random_range(0..internal))
        } else {
            self.nth_leaf(root, rng.random_range(0..self.leaves(root)))
        }
    }

    /// A position drawn uniformly among all positions.
    pub fn uniform_point(&self, rng: &mut ChaCha8Rng, root: NodeId) -> Point {
        self.nth_position(root, rng.random_range(0..self.dag.size(root)))
    }

    /// The `i`-th position in preorder.
    pub fn nth_position(&self, root: NodeId, i: u64) -> Point {
        self.nth_preorder(root, i, |t, c| t.dag.size(c))
    }

    /// The `i`-th operator position in preorder.
    fn nth_internal(&self, root: NodeId, i: u64) -> Point {
        self.nth_preorder(root, i, |t, c| t.internal(c))
    }

    /// The `i`-th position in preorder among those `count` counts (`count(c)`: how many
    /// such positions the subtree at `c` holds, its root among them).
    fn nth_preorder(
        &self,
        root: NodeId,
        mut i: u64,
        count: impl Fn(&Self, NodeId) -> u64,
    ) -> Point {
        let (mut path, mut v) = (Vec::new(), root);
        while i > 0 {
            i -= 1;
            let node = *self.dag.node(v);
            for (ci, c) in node.children().enumerate() {
                let k = count(self, c);
                if i < k {
                    path.push((v, ci));
                    v = c;
                    break;
                }
                i -= k;
            }
        }
        Point { path, node: v }
    }

    /// The `i`-th leaf position, left to right.
    fn nth_leaf(&self, root: NodeId, mut i: u64) -> Point {
        let (mut path, mut v) = (Vec::new(), root);
        loop {
            let node = *self.dag.node(v);
            if node.op().is_none() {
                return Point { path, node: v };
            }
            for (ci, c) in node.children().enumerate() {
                let k = self.leaves(c);
                if i < k {
                    path.push((v, ci));
                    v = c;
                    break;
                }
                i -= k;
            }
        }
    }

    /// The tree with the subtree at `point` replaced by `by`.
    pub fn replace(&mut self, point: &Point, by: NodeId) -> NodeId {
        let mut new = by;
        for &(v, ci) in point.path.iter().rev() {
            let node = match *self.dag.node(v) {
                Node::Unary(op, _) => Node::Unary(op, new),
                Node::Binary(op, _, b) if ci == 0 => Node::Binary(op, new, b),
                Node::Binary(op, a, _) => Node::Binary(op, a, new),
                Node::Input(_) | Node::Const(_) => unreachable!("a leaf has no children"),
            };
            new = self.add(node);
        }
        new
    }

    /// Replaces the subtree at `point` of `parent` by `by`, unless the offspring would exceed
    /// the height or size limit: then the offspring is the parent (Koza's rule). The limits
    /// are checked before any node is built.
    fn offspring(&mut self, parent: NodeId, point: &Point, by: NodeId) -> NodeId {
        let height = point.depth() as u64 + u64::from(self.height(by));
        let size = self.dag.size(parent) - self.dag.size(point.node) + self.dag.size(by);
        if height > u64::from(self.max_height) || size > self.max_size {
            parent
        } else {
            self.replace(point, by)
        }
    }

    /// Subtree crossover: a point is drawn in each parent by Koza's rule and the subtrees
    /// there are swapped. Each offspring over a limit is replaced by its own parent (the one
    /// that received the subtree).
    pub fn crossover(&mut self, rng: &mut ChaCha8Rng, a: NodeId, b: NodeId) -> (NodeId, NodeId) {
        let pa = self.koza_point(rng, a);
        let pb = self.koza_point(rng, b);
        let c1 = self.offspring(a, &pa, pb.node);
        let c2 = self.offspring(b, &pb, pa.node);
        (c1, c2)
    }

    /// Subtree mutation: the subtree at a point drawn by Koza's rule is replaced by a grown
    /// random tree of height at most `mutation_max_height` (a terminal is possible); over a
    /// limit, the offspring is the parent.
    pub fn subtree_mutation(&mut self, rng: &mut ChaCha8Rng, parent: NodeId) -> NodeId {
        let point = self.koza_point(rng, parent);
        let by = self.random_tree(rng, 0, self.mutation_max_height, false);
        self.offspring(parent, &point, by)
    }

    /// Point mutation (one node, uniformly among all positions; the shape is kept): an
    /// operator becomes another operator of the same arity; a constant moves by uniform noise
    /// of standard deviation `constant_jitter` (evolved constants); an input becomes a random
    /// terminal. With no other operator of the same arity (or a jitter of 0 and no
    /// terminal to change to), the offspring may equal the parent.
    pub fn point_mutation(&mut self, rng: &mut ChaCha8Rng, parent: NodeId) -> NodeId {
        let point = self.uniform_point(rng, parent);
        let node = *self.dag.node(point.node);
        let other = |ops: &[Op], op: Op, rng: &mut ChaCha8Rng| -> Option<Op> {
            match ops.iter().position(|&o| o == op) {
                Some(_) if ops.len() < 2 => None,
                // Draw among the others: skip `op`'s own index.
                Some(i) => {
                    let j = rng.random_range(0..ops.len() - 1);
                    Some(ops[j + usize::from(j >= i)])
                }
                None if ops.is_empty() => None,
                None => Some(ops[rng.random_range(0..ops.len())]),
            }
        };
        let by = match node {
            Node::Unary(op, a) => match other(&self.unary, op, rng) {
                Some(o) => self.add(Node::Unary(o, a)),
                None => return parent,
            },
            Node::Binary(op, a, b) => match other(&self.binary, op, rng) {
                Some(o) => self.add(Node::Binary(o, a, b)),
                None => return parent,
            },
            Node::Const(c) if self.constant_jitter > 0.0 => {
                let u: f64 = rng.random();
                // Uniform on [-√3 σ, √3 σ): standard deviation σ.
                let noise = (2.0 * u - 1.0) * 3f64.sqrt() * self.constant_jitter;
                self.add(Node::Const(c + noise))
            }
            Node::Const(_) | Node::Input(_) => self.random_terminal(rng),
        };
        self.replace(&point, by)
    }
}
