//! Evaluation of a [`Dag`]: column-wise over a dataset, and one row at a time.
//!
//! Batch evaluation keeps one contiguous buffer per node and computes each node with a single
//! tight loop over the rows ([`Op::apply1_slice`] / [`Op::apply2_slice`]), which the compiler
//! can vectorise for the arithmetic operators. The arena is append-only, so a [`Batch`] can be
//! extended as new nodes are added (as EFS does every generation).
//!
//! [`Op::apply1_slice`]: crate::ops::Op::apply1_slice
//! [`Op::apply2_slice`]: crate::ops::Op::apply2_slice

use crate::dag::{Dag, Node, NodeId};

/// Computes a single node's value from already computed child values.
#[inline]
pub fn eval_node(node: &Node, obs: &[f64], values: &[f64]) -> f64 {
    match *node {
        Node::Input(k) => obs[k as usize],
        Node::Const(c) => c,
        Node::Unary(op, a) => op.apply1(values[a.index()]),
        Node::Binary(op, a, b) => op.apply2(values[a.index()], values[b.index()]),
    }
}

/// [`eval_node`] in binary32: a constant is rounded to the nearest `f32`, every operator is
/// [`Op::apply1_f32`](crate::ops::Op::apply1_f32) / `apply2_f32`.
#[inline]
pub fn eval_node_f32(node: &Node, obs: &[f32], values: &[f32]) -> f32 {
    match *node {
        Node::Input(k) => obs[k as usize],
        Node::Const(c) => c as f32,
        Node::Unary(op, a) => op.apply1_f32(values[a.index()]),
        Node::Binary(op, a, b) => op.apply2_f32(values[a.index()], values[b.index()]),
    }
}

/// Evaluates every node of `dag` on one observation; `values` receives one value per node.
///
/// # Panics
/// If `obs` is shorter than an input index used by the DAG.
pub fn eval_row(dag: &Dag, obs: &[f64], values: &mut Vec<f64>) {
    values.clear();
    for node in dag.nodes() {
        let v = eval_node(node, obs, values);
        values.push(v);
    }
}

/// Column buffers for the nodes of a DAG over a fixed set of rows.
#[derive(Debug, Clone)]
pub struct Batch {
    n_rows: usize,
    cols: Vec<Option<Vec<f64>>>,
}

/// Batch evaluation needs a column whose buffer was released.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("node {0} is needed but its column was released")]
pub struct Released(pub usize);

impl Batch {
    /// An empty batch for `n_rows` rows.
    pub fn new(n_rows: usize) -> Batch {
        Batch {
            n_rows,
            cols: Vec::new(),
        }
    }

    /// Number of rows.
    pub fn n_rows(&self) -> usize {
        self.n_rows
    }

    /// Evaluates, over all rows, the nodes of `dag` that this batch has not seen yet and
    /// that `want` selects (`None`: all of them). `inputs[k]` is the column of input `k`.
    ///
    /// # Panics
    /// If an input column is missing or has the wrong length.
    #[track_caller]
    pub fn extend(
        &mut self,
        dag: &Dag,
        inputs: &[&[f64]],
        want: Option<&[bool]>,
    ) -> Result<(), Released> {
        for col in inputs {
            assert_eq!(
                col.len(),
                self.n_rows,
                "input column length differs from the batch's rows"
            );
        }
        for i in self.cols.len()..dag.len() {
            if want.is_some_and(|w| !w[i]) {
                self.cols.push(None);
                continue;
            }
            let col = self.compute(dag.node(NodeId::from_index(i)), inputs)?;
            self.cols.push(Some(col));
        }
        Ok(())
    }

    fn compute(&self, node: &Node, inputs: &[&[f64]]) -> Result<Vec<f64>, Released> {
        let col = |id: NodeId| self.cols[id.index()].as_deref().ok_or(Released(id.index()));
        Ok(match *node {
            Node::Input(k) => inputs[k as usize].to_vec(),
            Node::Const(c) => vec![c; self.n_rows],
            Node::Unary(op, a) => op.apply1_vec(col(a)?),
            Node::Binary(op, a, b) => op.apply2_vec(col(a)?, col(b)?),
        })
    }

    /// Evaluates `node` over all rows without adding it to the DAG (for scoring a candidate
    /// before deciding to keep it).
    pub fn eval_detached(&self, node: &Node, inputs: &[&[f64]]) -> Result<Vec<f64>, Released> {
        self.compute(node, inputs)
    }

    /// The column of a node, if computed and not released.
    pub fn column(&self, id: NodeId) -> Option<&[f64]> {
        self.cols.get(id.index()).and_then(|c| c.as_deref())
    }

    /// Stores a column computed elsewhere (e.g. by [`Batch::eval_detached`]) for node `id`,
    /// which must be the next node this batch has not seen, or one it has seen.
    ///
    /// # Panics
    /// If `id` skips nodes or the column has the wrong length.
    #[track_caller]
    pub fn set(&mut self, id: NodeId, col: Vec<f64>) {
        assert_eq!(col.len(), self.n_rows, "column length");
        match id.index().cmp(&self.cols.len()) {
            std::cmp::Ordering::Less => self.cols[id.index()] = Some(col),
            std::cmp::Ordering::Equal => self.cols.push(Some(col)),
            std::cmp::Ordering::Greater => panic!("node {id} skips unseen nodes"),
        }
    }

    /// Frees a node's buffer (its column can no longer feed new nodes).
    pub fn release(&mut self, id: NodeId) {
        if let Some(c) = self.cols.get_mut(id.index()) {
            *c = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::infix::parse_into;

    #[test]
    fn batch_matches_rows() {
        let mut dag = Dag::new();
        let f = parse_into(&mut dag, "sqrt_abs(x0) * x1 % x2 + ln(x0 / x1)", &[]).unwrap();
        let g = parse_into(&mut dag, "max(cos(x0), -x2) - 3.5", &[]).unwrap();
        let rows = [
            [1.0, 2.0, 3.0],
            [-4.0, 0.0, 0.5],
            [1e-7, -2.0, -0.0],
            [f64::NAN, 1.0, 2.0],
        ];
        let cols: Vec<Vec<f64>> = (0..3)
            .map(|k| rows.iter().map(|r| r[k]).collect())
            .collect();
        let inputs: Vec<&[f64]> = cols.iter().map(Vec::as_slice).collect();
        let mut batch = Batch::new(rows.len());
        batch.extend(&dag, &inputs, None).unwrap();
        let mut values = Vec::new();
        for (i, row) in rows.iter().enumerate() {
            eval_row(&dag, row, &mut values);
            for id in [f, g] {
                assert_eq!(
                    batch.column(id).unwrap()[i].to_bits(),
                    values[id.index()].to_bits()
                );
            }
        }
        // Row 0 by hand: sqrt(1) * 2 % 3 = 2, ln(1/2).
        assert_eq!(batch.column(f).unwrap()[0], 2.0 + (0.5f64).ln());
    }

    #[test]
    fn extend_is_incremental_and_selective() {
        let mut dag = Dag::new();
        let a = parse_into(&mut dag, "x0 + 1.0", &[]).unwrap();
        let col = [1.0, 2.0];
        let mut batch = Batch::new(2);
        batch.extend(&dag, &[&col], None).unwrap();
        let b = parse_into(&mut dag, "square(x0 + 1.0)", &[]).unwrap();
        let c = parse_into(&mut dag, "sin(x0)", &[]).unwrap();
        let want: Vec<bool> = dag.ids().map(|id| id != c).collect();
        batch.extend(&dag, &[&col], Some(&want)).unwrap();
        assert_eq!(batch.column(a).unwrap(), [2.0, 3.0]);
        assert_eq!(batch.column(b).unwrap(), [4.0, 9.0]);
        assert_eq!(batch.column(c), None);
        batch.release(a);
        let d = parse_into(&mut dag, "cube(x0 + 1.0)", &[]).unwrap();
        assert_eq!(batch.extend(&dag, &[&col], None), Err(Released(a.index())));
        assert!(d.index() > a.index());
    }
}
