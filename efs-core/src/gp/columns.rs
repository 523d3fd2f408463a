//! The column cache behind GP fitness evaluation.
//!
//! Every node of the GP's hash-consed [`Dag`] has at most one cached value over the rows: a
//! column, or a single number for an input-free subtree (a constant column would cost a whole
//! buffer for one value). An offspring shares every unchanged subtree with its parents, so
//! evaluating it computes only the nodes that are not cached: usually the spine from the
//! crossover or mutation point to the root.
//!
//! Columns are computed with the operators' own slice kernels ([`Op::apply1_slice`],
//! [`Op::apply2_slice`]) and scalars with [`Op::apply1`] / [`Op::apply2`], which apply the same
//! functions element by element, so every value is bit-identical to
//! [`crate::eval::Batch`] and to the policy interpreter. This cache differs from `Batch` in
//! three ways the GP needs: scalars for input-free subtrees, recycled buffers (a 100k-row
//! column is 800 KB; reusing freed buffers avoids page faults), and eviction under a budget.
//!
//! **Memory.** At most `budget` columns stay cached between two garbage collections
//! ([`Columns::gc`]). A collection drops the columns of nodes no longer reachable from the
//! trees it is given and, if more than the target remain, keeps those with the largest
//! expected saving (see [`Columns::gc`]). An evicted column is recomputed when needed, so the
//! budget changes the running time, never a result.

use std::collections::HashMap;

use crate::dag::{Dag, Node, NodeId};

/// Rows per chunk when a column meets a scalar (the scalar is spread over a small buffer so
/// that the binary slice kernels apply unchanged).
const CHUNK: usize = 256;

/// Freed buffers kept for reuse beyond the budget's free room.
const SPARE: usize = 8;

#[derive(Debug, Default)]
enum Slot {
    #[default]
    Empty,
    Scalar(f64),
    Column(Vec<f64>),
}

/// A node's value over all rows.
#[derive(Debug, Clone, Copy)]
pub enum Value<'a> {
    /// The same number on every row (an input-free subtree).
    Scalar(f64),
    /// One value per row.
    Column(&'a [f64]),
}

/// Cached node values over a fixed set of rows (see the module documentation).
#[derive(Debug)]
pub struct Columns<'a> {
    inputs: Vec<&'a [f64]>,
    n_rows: usize,
    slots: Vec<Slot>,
    /// The nodes whose slot holds a column, in insertion order.
    cached: Vec<NodeId>,
    spare: Vec<Vec<f64>>,
    budget: usize,
    computed: u64,
    // Scratch space of `gc`, kept to avoid reallocating it at every collection.
    benefit: Vec<f64>,
    live: Vec<u32>,
    seen: Vec<u32>,
    live_epoch: u32,
    seen_epoch: u32,
}

impl<'a> Columns<'a> {
    /// A cache over the rows of `inputs` (`inputs[k]` is the column of input `k`), keeping at
    /// most about `budget` columns between collections.
    ///
    /// # Panics
    /// If the input columns differ in length.
    #[track_caller]
    pub fn new(inputs: Vec<&'a [f64]>, budget: usize) -> Columns<'a> {
        let n_rows = inputs.first().map_or(0, |c| c.len());
        assert!(
            inputs.iter().all(|c| c.len() == n_rows),
            "input columns differ in length"
        );
        Columns {
            inputs,
            n_rows,
            slots: Vec::new(),
            cached: Vec::new(),
            spare: Vec::new(),
            budget,
            computed: 0,
            benefit: Vec::new(),
            live: Vec::new(),
            seen: Vec::new(),
            live_epoch: 0,
            seen_epoch: 0,
        }
    }

    /// Number of rows.
    pub fn n_rows(&self) -> usize {
        self.n_rows
    }

    /// The budget: columns kept between collections.
    pub fn budget(&self) -> usize {
        self.budget
    }

    /// Number of cached columns (inputs, which are borrowed, are not counted).
    pub fn n_cached(&self) -> usize {
        self.cached.len()
    }

    /// Number of columns computed so far (the work done; scalars are not counted).
    pub fn computed(&self) -> u64 {
        self.computed
    }

    /// The value of `id`, if it is an input, a constant or cached.
    pub fn value(&self, dag: &Dag, id: NodeId) -> Option<Value<'_>> {
        match *dag.node(id) {
            Node::Input(k) => Some(Value::Column(self.inputs[k as usize])),
            Node::Const(c) => Some(Value::Scalar(c)),
            _ => match self.slots.get(id.index()) {
                Some(Slot::Scalar(c)) => Some(Value::Scalar(*c)),
                Some(Slot::Column(c)) => Some(Value::Column(c)),
                _ => None,
            },
        }
    }

    /// Computes `id` and every missing node below it, and returns its value.
    ///
    /// # Panics
    /// If the expression reads an input this cache has no column for.
    pub fn eval(&mut self, dag: &Dag, id: NodeId) -> Value<'_> {
        if self.slots.len() < dag.len() {
            self.slots.resize_with(dag.len(), Slot::default);
        }
        self.ensure(dag, id);
        self.value(dag, id).expect("just computed")
    }

    fn ensure(&mut self, dag: &Dag, id: NodeId) {
        if self.value(dag, id).is_some() {
            return;
        }
        for c in dag.node(id).children() {
            self.ensure(dag, c);
        }
        self.compute(dag, id);
    }

    /// Computes `id` and the missing nodes below it like [`Columns::eval`], but releases each
    /// new column as soon as the nodes above it that needed it are computed, so that one
    /// large tree never holds more than a few columns at a time. The root's column stays
    /// (until [`Columns::clear`] or a collection); columns cached before are kept.
    pub fn eval_transient(&mut self, dag: &Dag, id: NodeId) -> Value<'_> {
        if self.slots.len() < dag.len() {
            self.slots.resize_with(dag.len(), Slot::default);
        }
        // Uses of each missing node by the missing nodes above it (the root: 1).
        let mut uses: HashMap<NodeId, u32> = HashMap::new();
        let mut stack = vec![id];
        while let Some(v) = stack.pop() {
            if self.value(dag, v).is_some() {
                continue;
            }
            let u = uses.entry(v).or_insert(0);
            *u += 1;
            if *u == 1 {
                stack.extend(dag.node(v).children());
            }
        }
        self.run_transient(dag, id, &mut uses);
        let slots = &self.slots;
        self.cached
            .retain(|c| matches!(slots[c.index()], Slot::Column(_)));
        self.value(dag, id).expect("just computed")
    }

    fn run_transient(&mut self, dag: &Dag, id: NodeId, uses: &mut HashMap<NodeId, u32>) {
        if self.value(dag, id).is_some() {
            return;
        }
        let node = *dag.node(id);
        for c in node.children() {
            self.run_transient(dag, c, uses);
        }
        self.compute(dag, id);
        for c in node.children() {
            if let Some(u) = uses.get_mut(&c) {
                *u -= 1;
                if *u == 0 {
                    self.release(c);
                }
            }
        }
    }

    /// Computes one node whose children have values.
    fn compute(&mut self, dag: &Dag, id: NodeId) {
        let node = *dag.node(id);
        let scalar = match node {
            Node::Unary(op, a) => match self.value(dag, a).expect("child computed") {
                Value::Scalar(x) => Some(op.apply1(x)),
                Value::Column(_) => None,
            },
            Node::Binary(op, a, b) => match (self.value(dag, a), self.value(dag, b)) {
                (Some(Value::Scalar(x)), Some(Value::Scalar(y))) => Some(op.apply2(x, y)),
                _ => None,
            },
            Node::Input(_) | Node::Const(_) => unreachable!("leaves always have a value"),
        };
        if let Some(v) = scalar {
            self.slots[id.index()] = Slot::Scalar(v);
            return;
        }
        let mut buf = self.spare.pop().unwrap_or_default();
        buf.resize(self.n_rows, 0.0);
        match node {
            Node::Unary(op, a) => {
                if let Some(Value::Column(x)) = self.value(dag, a) {
                    op.apply1_slice(x, &mut buf);
                }
            }
            Node::Binary(op, a, b) => {
                let va = self.value(dag, a).expect("child computed");
                let vb = self.value(dag, b).expect("child computed");
                match (va, vb) {
                    (Value::Column(x), Value::Column(y)) => op.apply2_slice(x, y, &mut buf),
                    (Value::Column(x), Value::Scalar(y)) => {
                        let ys = [y; CHUNK];
                        for (xc, oc) in x.chunks(CHUNK).zip(buf.chunks_mut(CHUNK)) {
                            op.apply2_slice(xc, &ys[..xc.len()], oc);
                        }
                    }
                    (Value::Scalar(x), Value::Column(y)) => {
                        let xs = [x; CHUNK];
                        for (yc, oc) in y.chunks(CHUNK).zip(buf.chunks_mut(CHUNK)) {
                            op.apply2_slice(&xs[..yc.len()], yc, oc);
                        }
                    }
                    (Value::Scalar(_), Value::Scalar(_)) => unreachable!("handled above"),
                }
            }
            Node::Input(_) | Node::Const(_) => unreachable!("leaves always have a value"),
        }
        self.computed += 1;
        self.cached.push(id);
        self.slots[id.index()] = Slot::Column(buf);
    }

    fn recycle(&mut self, buf: Vec<f64>) {
        // Spare buffers fill the budget's free room (plus a few): memory stays within it.
        let room = self.budget.saturating_sub(self.cached.len()).min(1 << 16) + SPARE;
        if self.spare.len() < room && buf.capacity() > 0 {
            self.spare.push(buf);
        }
    }

    fn release(&mut self, id: NodeId) {
        if let Slot::Column(buf) = std::mem::take(&mut self.slots[id.index()]) {
            self.recycle(buf);
        }
    }

    /// Drops every cached column (scalars stay: they cost nothing).
    pub fn clear(&mut self) {
        for id in std::mem::take(&mut self.cached) {
            self.release(id);
        }
    }

    /// True if more columns are cached than the budget allows.
    pub fn over_budget(&self) -> bool {
        self.cached.len() > self.budget
    }

    /// Garbage collection: drops the columns of nodes not reachable from `trees`, then keeps
    /// at most `target` of the others, those with the largest expected saving.
    ///
    /// `trees` are `(root, weight)` pairs, the weight being how often the tree is expected to
    /// be picked as a parent. The expected saving of keeping node `n` sums, over the trees
    /// containing it, the weight times the probability that an offspring of the tree needs
    /// `n`'s column, times the cost of recomputing it (its tree size):
    /// - as the sibling of a spine node: a child `a` of a binary node with children `a`, `b`
    ///   is needed when the variation point falls in `b`, about `size(b) / size(tree)` of the
    ///   positions, so both children earn `w · size(a) · size(b) / size(tree)`;
    /// - as a donated subtree: `n` itself is the point with probability about
    ///   `1 / size(tree)`, earning `w · size(n) / size(tree)`.
    ///
    /// Ties go to the older node. Only the running time depends on this choice.
    pub fn gc(&mut self, dag: &Dag, trees: &[(NodeId, f64)], target: usize) {
        let n = dag.len();
        self.benefit.resize(n, 0.0);
        self.live.resize(n, 0);
        self.seen.resize(n, 0);
        self.live_epoch = self.live_epoch.wrapping_add(1);
        if self.live_epoch == 0 {
            self.live.fill(0);
            self.live_epoch = 1;
        }
        let live_epoch = self.live_epoch;
        let mut stack = Vec::new();
        for &(root, w) in trees {
            self.seen_epoch = self.seen_epoch.wrapping_add(1);
            if self.seen_epoch == 0 {
                self.seen.fill(0);
                self.seen_epoch = 1;
            }
            let total = dag.size(root) as f64;
            let (live, benefit, seen) = (&mut self.live, &mut self.benefit, &mut self.seen);
            let mut credit = |id: NodeId, amount: f64| {
                let i = id.index();
                if live[i] != live_epoch {
                    live[i] = live_epoch;
                    benefit[i] = 0.0;
                }
                benefit[i] += amount;
            };
            seen[root.index()] = self.seen_epoch;
            stack.push(root);
            while let Some(v) = stack.pop() {
                credit(v, w * dag.size(v) as f64 / total);
                let node = dag.node(v);
                if let Node::Binary(_, a, b) = *node {
                    let s = w * dag.size(a) as f64 * dag.size(b) as f64 / total;
                    credit(a, s);
                    credit(b, s);
                }
                for c in node.children() {
                    if seen[c.index()] != self.seen_epoch {
                        seen[c.index()] = self.seen_epoch;
                        stack.push(c);
                    }
                }
            }
        }
        let mut keep: Vec<(f64, NodeId)> = Vec::with_capacity(self.cached.len());
        let mut dead = Vec::new();
        for &id in &self.cached {
            if self.live[id.index()] == live_epoch {
                keep.push((self.benefit[id.index()], id));
            } else {
                dead.push(id);
            }
        }
        if keep.len() > target {
            keep.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
            dead.extend(keep[target..].iter().map(|k| k.1));
            keep.truncate(target);
        }
        // The kept list first, so that released buffers only fill the room left.
        self.cached = keep.into_iter().map(|(_, id)| id).collect();
        for id in dead {
            self.release(id);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::Batch;
    use crate::infix::parse_into;

    #[test]
    fn values_match_batch_bit_for_bit_and_survive_eviction() {
        let mut dag = Dag::new();
        let f = parse_into(
            &mut dag,
            "sin(x0 * 2.5) % (x1 - cube(0.5 + 1.0)) + max(x0, ln(3.0))",
            &[],
        )
        .unwrap();
        let x0: Vec<f64> = (0..1000).map(|i| (i as f64 - 500.0) / 37.0).collect();
        let x1: Vec<f64> = (0..1000).map(|i| ((i * 7) % 13) as f64 - 6.0).collect();
        let inputs = vec![x0.as_slice(), x1.as_slice()];
        let mut batch = Batch::new(1000);
        batch.extend(&dag, &inputs, None).unwrap();
        let expect: Vec<u64> = batch
            .column(f)
            .unwrap()
            .iter()
            .map(|v| v.to_bits())
            .collect();
        let mut cols = Columns::new(inputs, 2);
        let got: Vec<u64> = match cols.eval(&dag, f) {
            Value::Column(c) => c.iter().map(|v| v.to_bits()).collect(),
            Value::Scalar(_) => panic!("depends on the inputs"),
        };
        assert_eq!(got, expect);
        // `cube(0.5 + 1.0)` and `ln(3.0)` are scalars: 6 columns for the other operators.
        assert_eq!(cols.computed(), 6);
        assert!(matches!(
            cols.value(&dag, dag.find(&Node::Const(1.0)).unwrap()),
            Some(Value::Scalar(1.0))
        ));
        cols.gc(&dag, &[(f, 1.0)], 2);
        assert_eq!(cols.n_cached(), 2);
        let again: Vec<u64> = match cols.eval(&dag, f) {
            Value::Column(c) => c.iter().map(|v| v.to_bits()).collect(),
            Value::Scalar(_) => unreachable!(),
        };
        assert_eq!(again, expect);
        cols.gc(&dag, &[], 10);
        assert_eq!(cols.n_cached(), 0, "nothing is reachable");
        // Transient evaluation keeps only the root's column.
        let computed = cols.computed();
        let transient: Vec<u64> = match cols.eval_transient(&dag, f) {
            Value::Column(c) => c.iter().map(|v| v.to_bits()).collect(),
            Value::Scalar(_) => unreachable!(),
        };
        assert_eq!(transient, expect);
        assert_eq!((cols.n_cached(), cols.computed() - computed), (1, 6));
        cols.clear();
        assert_eq!(cols.n_cached(), 0);
    }
}
