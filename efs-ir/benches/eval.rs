//! Batch evaluation throughput: node evaluations per second on 100 000 rows.
//!
//! `cargo bench -p efs-ir --bench eval` — each benchmark evaluates a DAG of 64 operator
//! nodes over 100 000 rows; criterion reports the time per DAG evaluation, and the throughput
//! line gives node evaluations per second (64 × 100 000 per iteration).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use efs_ir::dag::{Dag, NodeId};
use efs_ir::eval::Batch;
use efs_ir::ops::Op;

const ROWS: usize = 100_000;
const NODES: usize = 64;

/// A DAG of `NODES` operator nodes cycling through `ops`, each combining the two previous
/// nodes (so every node reads fresh columns).
fn dag(ops: &[Op]) -> Dag {
    let mut dag = Dag::new();
    let mut prev: Vec<NodeId> = vec![dag.input(0), dag.input(1)];
    for i in 0..NODES {
        let op = ops[i % ops.len()];
        let (a, b) = (prev[prev.len() - 1], prev[prev.len() - 2]);
        let id = if op.arity() == 2 {
            dag.binary(op, a, b)
        } else {
            dag.unary(op, a)
        };
        prev.push(id);
    }
    dag
}

fn inputs() -> Vec<Vec<f64>> {
    // Deterministic values in a range that keeps every operator finite.
    let mut x = 0x9e3779b97f4a7c15u64;
    (0..2)
        .map(|_| {
            (0..ROWS)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    (x >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
                })
                .collect()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let cols = inputs();
    let refs: Vec<&[f64]> = cols.iter().map(Vec::as_slice).collect();
    let mut group = c.benchmark_group("batch_eval_100k_rows");
    group.throughput(Throughput::Elements((NODES * ROWS) as u64));
    group.sample_size(20);
    for (name, ops) in [
        ("add_mul", &[Op::Add, Op::Mul][..]),
        ("sin_ln_mod", &[Op::Sin, Op::Ln, Op::Mod][..]),
    ] {
        let d = dag(ops);
        group.bench_function(name, |b| {
            b.iter(|| {
                let mut batch = Batch::new(ROWS);
                batch.extend(&d, &refs, None).expect("nothing released");
                batch
            })
        });
    }
    // Single-row interpretation of the same DAG, for comparison with the control-loop path.
    let d = dag(&[Op::Add, Op::Mul]);
    group.throughput(Throughput::Elements(NODES as u64));
    group.bench_function("row_add_mul", |b| {
        let mut values = Vec::new();
        let mut i = 0;
        b.iter(|| {
            i = (i + 1) % ROWS;
            efs_ir::eval::eval_row(&d, &[cols[0][i], cols[1][i]], &mut values);
            values[NODES + 1]
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
