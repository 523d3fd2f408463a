//! Tree-based genetic programming (Koza 1992), the paper's GP baseline.
//!
//! The protocol is EFS's: the behaviour data ([`Samples`]) is split by episode with the same
//! [`Split`] (same seed, same held-out episodes), one regressor per action is evolved on the
//! indicator target `I_a(s)` ("the teacher chose `a`"), and the policy acts by
//! [`crate::ops::argmax`] over the regressors. The trees use the EFS operator set and live in
//! the same hash-consed [`Dag`], so the result is an ordinary [`ValidPolicy`]: each head is
//! `0 + 1 · tree` (or `a + b · tree` with [`GpParams::linear_scaling`]).
//!
//! One regressor (see [`evolve`]):
//! - generation 0 is Koza's ramped half-and-half ([`Forest::ramped`]);
//! - fitness is the mean squared error of the tree's output to the indicator on the training
//!   rows; a tree with a non-finite output on any row gets the worst fitness (+∞); equal
//!   errors go to the smaller tree (lexicographic parsimony pressure, Luke & Panait 2002:
//!   it never overrides the error, only breaks its ties);
//! - each generation is bred by tournament selection with subtree crossover (two offspring),
//!   subtree mutation, point mutation or reproduction, drawn with their probabilities; an
//!   offspring over the height or size limit is replaced by its parent (Koza's rule);
//!   optionally the best `elitism` trees are copied unchanged.
//!
//! **Which tree is returned.** After every generation the best-of-generation tree (lowest
//! training error) is also scored on the held-out rows. The returned tree is the
//! best-of-generation tree with the lowest held-out error, the earliest on ties — the same rule
//! EFS uses to pick its generation, so both methods are chosen the same way and GP's bloated
//! late generations, which tend to overfit the training rows, cannot win on training error
//! alone. Without held-out rows (a single episode, or `holdout_fraction` 0) the training error
//! decides.
//!
//! **Speed.** The trees share nodes in one DAG, and values are cached per node in
//! [`Columns`]: an offspring computes only its new spine (and whatever was evicted). Cached
//! columns are garbage-collected as trees die, and kept under [`GpParams::cache_bytes`] by
//! expected saving. Actions run in parallel with rayon, each from its own stream
//! [`job_rng`]`(seed, label)`, so results do not depend on the thread count. A GP run is a
//! plain function of its inputs and may run inside another rayon job (the operator search).

pub(crate) mod columns;
pub mod metrics;
pub mod tree;

use std::collections::HashMap;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::dag::{Dag, NodeId};
use crate::efs::{EfsError, Fitted, PolicyMeta, Samples, Split, copy_expr, job_rng};
use crate::ops::Op;
use crate::policy::{FORMAT_VERSION, Head, MAX_DEPTH, MAX_FEATURE_SIZE, Policy, ValidPolicy};
pub use columns::{Columns, Value};
pub use metrics::{Shape, head_shapes, leaves, policy_totals, shape, tree_depth, weighted_leaves};
pub use tree::{Forest, Point};

/// Every GP setting. The paper fixes only 50 generations and a maximum height of 25; the
/// other defaults follow Koza (1992), DEAP and gplearn, as documented per field.
#[derive(Debug, Clone, PartialEq)]
pub struct GpParams {
    /// Trees per generation. Default 300, DEAP's symbolic-regression example: the paper's
    /// "maximum height" is DEAP's `staticLimit` on `height` (gplearn has no height limit), so
    /// its GP was most likely DEAP's. Koza's standard is 500 and gplearn's 1000; the running
    /// time is about proportional to the population (a 100k-row column of a transcendental
    /// operator costs about a millisecond).
    pub population: usize,
    /// Generations after the initial one (paper: 50; Koza's G = 51 counts generation 0).
    pub generations: usize,
    /// Tournament size (with replacement). Default 7, the usual Koza-style choice (ECJ's
    /// default; gplearn uses 20, DEAP's example 3).
    pub tournament: usize,
    /// Smallest height of an initial tree (a leaf has height 0). Default 2 (Koza, gplearn).
    pub init_min_height: u32,
    /// Largest height of an initial tree. Default 6 (Koza, gplearn).
    pub init_max_height: u32,
    /// Probability that a breeding step is a subtree crossover. Default 0.9 (Koza, gplearn).
    pub p_crossover: f64,
    /// Probability of a subtree mutation. Default 0.01 (gplearn).
    pub p_subtree_mutation: f64,
    /// Probability of a point mutation. Default 0.01 (gplearn).
    pub p_point_mutation: f64,
    /// Probability of reproduction (an unchanged copy). Default 0.08: the remainder, as in
    /// gplearn (Koza: 0.1 with no mutation). The four probabilities must sum to 1.
    pub p_reproduction: f64,
    /// Probability that a crossover or subtree-mutation point is an operator node rather
    /// than a leaf. Default 0.9 (Koza's 90/10 rule).
    pub p_internal: f64,
    /// Largest height of any tree (a leaf has height 0). Paper: 25. Offspring over it are
    /// replaced by their parent.
    pub max_height: u32,
    /// Largest tree size in nodes; offspring over it are replaced by their parent. Default
    /// [`MAX_FEATURE_SIZE`], the largest expression a policy may hold (not a GP choice: it
    /// only guarantees the result is a valid policy).
    pub max_size: u64,
    /// Largest height of the subtree grown by subtree mutation. Default 4: small new
    /// subtrees, in the spirit of DEAP's example (`genFull(0, 2)`); a grown subtree can also
    /// be a single terminal.
    pub mutation_max_height: u32,
    /// Range `[lo, hi)` of the ephemeral random constants (`None`: no constants). Default
    /// `(-1, 1)`, gplearn's.
    pub constants: Option<(f64, f64)>,
    /// Standard deviation of the noise that point mutation adds to a constant (evolved
    /// constants; 0: constants are only replaced). Default 0.1, a twentieth of the default
    /// constant range's width.
    pub constant_jitter: f64,
    /// Best trees copied unchanged into the next generation. Default 0 (Koza, gplearn and
    /// DEAP's `eaSimple` have none; the best-of-generation trees are tracked anyway).
    pub elitism: usize,
    /// Fit `a + b · tree` by least squares inside the fitness (Keijzer 2003) and use it as the
    /// head. Default off: the paper's baseline is plain GP.
    pub linear_scaling: bool,
    /// Fraction of the episodes held out to choose the returned tree (as EFS: 0.2).
    pub holdout_fraction: f64,
    /// The operators trees may use (the EFS set).
    pub operators: Vec<Op>,
    /// Memory for cached training columns, per action being evolved (so up to the number of
    /// rayon threads times this). Only the running time depends on it. Default 512 MiB
    /// (about 670 columns of 100k rows).
    pub cache_bytes: usize,
}

impl Default for GpParams {
    fn default() -> Self {
        GpParams {
            population: 300,
            generations: 50,
            tournament: 7,
            init_min_height: 2,
            init_max_height: 6,
            p_crossover: 0.9,
            p_subtree_mutation: 0.01,
            p_point_mutation: 0.01,
            p_reproduction: 0.08,
            p_internal: 0.9,
            max_height: 25,
            max_size: MAX_FEATURE_SIZE,
            mutation_max_height: 4,
            constants: Some((-1.0, 1.0)),
            constant_jitter: 0.1,
            elitism: 0,
            linear_scaling: false,
            holdout_fraction: 0.2,
            operators: Op::ALL.to_vec(),
            cache_bytes: 512 << 20,
        }
    }
}

/// Parameters that passed [`GpParams::check`]: the algorithm never re-validates.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidGpParams(GpParams);

impl std::ops::Deref for ValidGpParams {
    type Target = GpParams;
    fn deref(&self) -> &GpParams {
        &self.0
    }
}

impl GpParams {
    /// Checks the parameters once; the operator list comes back sorted and deduplicated.
    pub fn check(&self) -> Result<ValidGpParams, EfsError> {
        let bad = |m: String| Err(EfsError::Param(m));
        if self.population == 0 {
            return bad("population must be at least 1".into());
        }
        if self.tournament == 0 {
            return bad("tournament must be at least 1".into());
        }
        if self.elitism > self.population {
            return bad(format!(
                "elitism ({}) exceeds the population ({})",
                self.elitism, self.population
            ));
        }
        if self.init_min_height > self.init_max_height || self.init_max_height > self.max_height {
            return bad(format!(
                "need init_min_height <= init_max_height <= max_height (got {}, {}, {})",
                self.init_min_height, self.init_max_height, self.max_height
            ));
        }
        if self.max_height >= MAX_DEPTH {
            return bad(format!(
                "max_height must be below {MAX_DEPTH} (got {})",
                self.max_height
            ));
        }
        if self.mutation_max_height > self.max_height {
            return bad(format!(
                "mutation_max_height ({}) exceeds max_height ({})",
                self.mutation_max_height, self.max_height
            ));
        }
        if !(1..=MAX_FEATURE_SIZE).contains(&self.max_size) {
            return bad(format!(
                "max_size must be in 1..={MAX_FEATURE_SIZE} (got {})",
                self.max_size
            ));
        }
        let probs = [
            ("p_crossover", self.p_crossover),
            ("p_subtree_mutation", self.p_subtree_mutation),
            ("p_point_mutation", self.p_point_mutation),
            ("p_reproduction", self.p_reproduction),
            ("p_internal", self.p_internal),
        ];
        for (name, p) in probs {
            if !(0.0..=1.0).contains(&p) {
                return bad(format!("{name} must be in [0, 1] (got {p})"));
            }
        }
        let sum: f64 = probs[..4].iter().map(|p| p.1).sum();
        if (sum - 1.0).abs() > 1e-9 {
            return bad(format!(
                "p_crossover + p_subtree_mutation + p_point_mutation + p_reproduction must be 1 (got {sum})"
            ));
        }
        if let Some((lo, hi)) = self.constants
            && !(lo.is_finite() && hi.is_finite() && lo <= hi)
        {
            return bad(format!(
                "constants must be a finite range lo <= hi (got {lo}, {hi})"
            ));
        }
        if !(self.constant_jitter.is_finite() && self.constant_jitter >= 0.0) {
            return bad(format!(
                "constant_jitter must be finite and >= 0 (got {})",
                self.constant_jitter
            ));
        }
        if !(0.0..1.0).contains(&self.holdout_fraction) {
            return bad(format!(
                "holdout_fraction must be in [0, 1) (got {})",
                self.holdout_fraction
            ));
        }
        let mut ops = self.operators.clone();
        ops.sort();
        ops.dedup();
        Ok(ValidGpParams(GpParams {
            operators: ops,
            ..self.clone()
        }))
    }
}

/// A tree's fitness on the training rows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fitness {
    /// Mean squared error of the head's output to the indicator (+∞ if not finite).
    pub mse: f64,
    /// The head's intercept (0 without linear scaling).
    pub intercept: f64,
    /// The head's coefficient on the tree (1 without linear scaling).
    pub coefficient: f64,
}

/// Fitness of a tree's values against the target `y`: the mean squared error of
/// `intercept + coefficient · value`, with `(0, 1)` or, under linear scaling, the least
/// squares `(a, b)` (`b = 0` for a constant output). Any non-finite value gives +∞.
pub fn fitness(value: Value<'_>, y: &[f64], linear_scaling: bool) -> Fitness {
    let n = y.len() as f64;
    let worst = Fitness {
        mse: f64::INFINITY,
        intercept: 0.0,
        coefficient: 1.0,
    };
    if y.is_empty() {
        return Fitness { mse: 0.0, ..worst };
    }
    if !linear_scaling {
        // One pass: the sum of squares is finite iff every output is finite and no square
        // overflows (an overflowing tree is as bad as a non-finite one).
        let sq = match value {
            Value::Scalar(c) => y.iter().map(|&t| (c - t) * (c - t)).sum::<f64>(),
            Value::Column(v) => v
                .iter()
                .zip(y)
                .map(|(&x, &t)| (x - t) * (x - t))
                .sum::<f64>(),
        };
        let mse = sq / n;
        return Fitness {
            mse: if mse.is_finite() { mse } else { f64::INFINITY },
            ..worst
        };
    }
    let (a, b) = match value {
        Value::Scalar(c) if !c.is_finite() => return worst,
        Value::Column(v) if v.iter().any(|x| !x.is_finite()) => return worst,
        Value::Scalar(_) => (y.iter().sum::<f64>() / n, 0.0),
        Value::Column(v) => {
            let mv = v.iter().sum::<f64>() / n;
            let my = y.iter().sum::<f64>() / n;
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for (&x, &t) in v.iter().zip(y) {
                sxy += (x - mv) * (t - my);
                sxx += (x - mv) * (x - mv);
            }
            let b = if sxx > 0.0 { sxy / sxx } else { 0.0 };
            let a = my - b * mv;
            if !(a.is_finite() && b.is_finite()) {
                return worst;
            }
            (a, b)
        }
    };
    // The head computes `s = a; s = s + b * v`: the error is measured on exactly that.
    let sq = match value {
        Value::Scalar(c) => y.iter().map(|&t| (a + b * c - t).powi(2)).sum::<f64>(),
        Value::Column(v) => v
            .iter()
            .zip(y)
            .map(|(&x, &t)| (a + b * x - t).powi(2))
            .sum::<f64>(),
    };
    let mse = sq / n;
    Fitness {
        mse: if mse.is_finite() { mse } else { f64::INFINITY },
        intercept: a,
        coefficient: b,
    }
}

/// One evolved regressor for one action.
#[derive(Debug, Clone)]
pub struct GpRun {
    /// A compact DAG holding the best-of-generation trees only (inputs are nodes `0..n_obs`).
    pub dag: Dag,
    /// The returned tree (see the module documentation).
    pub best: NodeId,
    /// Its fitness on the training rows (intercept and coefficient of its head).
    pub fitness: Fitness,
    /// The generation it is the best of (0: the initial population).
    pub best_generation: usize,
    /// The best-of-generation tree of each generation, in `dag` (index 0: generation 0).
    pub generation_best: Vec<NodeId>,
    /// Training MSE of the best-of-generation tree, per generation.
    pub train_mse: Vec<f64>,
    /// Held-out MSE of the best-of-generation tree (with its training intercept and
    /// coefficient), per generation; equal to `train_mse` without held-out rows.
    pub holdout_mse: Vec<f64>,
    /// Mean tree size of the population, per generation.
    pub mean_size: Vec<f64>,
    /// Trees whose fitness was computed (identical trees are scored once).
    pub evaluations: u64,
    /// Training columns computed (the work done, including recomputation after eviction).
    pub columns_computed: u64,
}

/// Training columns the cache may keep for `n_rows` rows.
fn budget(params: &GpParams, n_rows: usize) -> usize {
    params.cache_bytes / (8 * n_rows.max(1))
}

/// Selection weight of rank `r` (0 = best) in a population of `n` under tournaments of size
/// `k` with replacement: the probability that rank `r` wins one tournament.
fn tournament_weight(r: usize, n: usize, k: usize) -> f64 {
    let p = |m: usize| (m as f64 / n as f64).powi(k as i32);
    p(n - r) - p(n - r - 1)
}

#[derive(Clone, Copy)]
struct Scored {
    id: NodeId,
    fit: Fitness,
    size: u64,
}

/// `a` is fitter than `b`: lower error, then smaller tree.
fn fitter(a: &Scored, b: &Scored) -> bool {
    a.fit
        .mse
        .total_cmp(&b.fit.mse)
        .then(a.size.cmp(&b.size))
        .is_lt()
}

fn tournament(pop: &[Scored], k: usize, rng: &mut ChaCha8Rng) -> NodeId {
    let mut best = &pop[rng.random_range(0..pop.len())];
    for _ in 1..k {
        let c = &pop[rng.random_range(0..pop.len())];
        if fitter(c, best) {
            best = c;
        }
    }
    best.id
}

/// Population indices from fittest to least fit (ties to the earlier index).
fn ranking(pop: &[Scored]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..pop.len()).collect();
    order.sort_by(|&i, &j| {
        pop[i]
            .fit
            .mse
            .total_cmp(&pop[j].fit.mse)
            .then(pop[i].size.cmp(&pop[j].size))
            .then(i.cmp(&j))
    });
    order
}

struct Evaluator<'a> {
    cols: Columns<'a>,
    y: Vec<f64>,
    linear_scaling: bool,
    memo: HashMap<NodeId, Fitness>,
}

impl Evaluator<'_> {
    fn score(&mut self, dag: &Dag, id: NodeId) -> Scored {
        let fit = match self.memo.get(&id) {
            Some(&f) => f,
            None => {
                let v = self.cols.eval(dag, id);
                let f = fitness(v, &self.y, self.linear_scaling);
                self.memo.insert(id, f);
                f
            }
        };
        Scored {
            id,
            fit,
            size: dag.size(id),
        }
    }
}

/// Collection weights for `pop` (ranked) plus `extra` trees placed by their error among it.
fn gc_trees(pop: &[Scored], order: &[usize], extra: &[Scored], k: usize) -> Vec<(NodeId, f64)> {
    let n = pop.len();
    let mut trees: Vec<(NodeId, f64)> = order
        .iter()
        .enumerate()
        .map(|(r, &i)| (pop[i].id, tournament_weight(r, n, k)))
        .collect();
    let sorted: Vec<f64> = order.iter().map(|&i| pop[i].fit.mse).collect();
    for s in extra {
        let r = sorted.partition_point(|&m| m.total_cmp(&s.fit.mse).is_lt());
        trees.push((s.id, tournament_weight(r.min(n - 1), n, k)));
    }
    trees
}

fn indicator(actions: &[u32], a: usize) -> Vec<f64> {
    actions
        .iter()
        .map(|&x| f64::from(u8::from(x as usize == a)))
        .collect()
}

/// Evolves the tree of action `action` on the split data.
pub fn evolve(split: &Split, action: usize, params: &ValidGpParams, rng: &mut ChaCha8Rng) -> GpRun {
    let n_obs = split.train.len();
    let train_in: Vec<&[f64]> = split.train.iter().map(Vec::as_slice).collect();
    let hold_in: Vec<&[f64]> = split.hold.iter().map(Vec::as_slice).collect();
    let y_hold = indicator(&split.hold_actions, action);
    let has_hold = !y_hold.is_empty();
    let n_train = split.train_actions.len();
    let budget = budget(params, n_train);
    let mut ev = Evaluator {
        cols: Columns::new(train_in, budget),
        y: indicator(&split.train_actions, action),
        linear_scaling: params.linear_scaling,
        memo: HashMap::new(),
    };
    let mut hold_cols = Columns::new(hold_in, 64);
    let mut hold_memo: HashMap<NodeId, f64> = HashMap::new();
    let mut forest = Forest::new(n_obs, params);
    let n = params.population;
    let k = params.tournament;

    let mut pop: Vec<Scored> = Vec::with_capacity(n);
    for t in forest.ramped(rng, n) {
        pop.push(ev.score(forest.dag(), t));
        if ev.cols.over_budget() {
            let trees: Vec<(NodeId, f64)> = pop.iter().map(|s| (s.id, 1.0)).collect();
            ev.cols.gc(forest.dag(), &trees, budget * 3 / 4);
        }
    }
    let mut train_mse = Vec::new();
    let mut holdout_mse = Vec::new();
    let mut mean_size = Vec::new();
    let mut generation_best = Vec::new();
    let mut best_fit = Vec::new();
    let mut order = ranking(&pop);
    let mut record = |pop: &[Scored], order: &[usize], dag: &Dag| {
        let best = &pop[order[0]];
        let hold = if has_hold {
            *hold_memo.entry(best.id).or_insert_with(|| {
                let v = hold_cols.eval_transient(dag, best.id);
                let f = &best.fit;
                let sq: f64 = match v {
                    Value::Scalar(c) => y_hold
                        .iter()
                        .map(|&t| (f.intercept + f.coefficient * c - t).powi(2))
                        .sum(),
                    Value::Column(v) => v
                        .iter()
                        .zip(&y_hold)
                        .map(|(&x, &t)| (f.intercept + f.coefficient * x - t).powi(2))
                        .sum(),
                };
                hold_cols.clear();
                let m = sq / y_hold.len() as f64;
                if m.is_finite() { m } else { f64::INFINITY }
            })
        } else {
            best.fit.mse
        };
        train_mse.push(best.fit.mse);
        holdout_mse.push(hold);
        mean_size.push(pop.iter().map(|s| s.size as f64).sum::<f64>() / pop.len() as f64);
        generation_best.push(best.id);
        best_fit.push(best.fit);
    };
    record(&pop, &order, forest.dag());
    ev.cols
        .gc(forest.dag(), &gc_trees(&pop, &order, &[], k), budget);

    let (pc, ps, pp) = (
        params.p_crossover,
        params.p_crossover + params.p_subtree_mutation,
        params.p_crossover + params.p_subtree_mutation + params.p_point_mutation,
    );
    for _ in 1..=params.generations {
        let mut next: Vec<Scored> = Vec::with_capacity(n);
        for &i in &order[..params.elitism] {
            next.push(pop[i]);
        }
        while next.len() < n {
            let r: f64 = rng.random();
            let mut kids = [None, None];
            if r < pc {
                let a = tournament(&pop, k, rng);
                let b = tournament(&pop, k, rng);
                let (c1, c2) = forest.crossover(rng, a, b);
                kids = [Some(c1), Some(c2)];
            } else if r < ps {
                let p = tournament(&pop, k, rng);
                kids[0] = Some(forest.subtree_mutation(rng, p));
            } else if r < pp {
                let p = tournament(&pop, k, rng);
                kids[0] = Some(forest.point_mutation(rng, p));
            } else {
                kids[0] = Some(tournament(&pop, k, rng));
            }
            for kid in kids.into_iter().flatten() {
                if next.len() < n {
                    next.push(ev.score(forest.dag(), kid));
                }
            }
            if ev.cols.over_budget() {
                let trees = gc_trees(&pop, &order, &next, k);
                ev.cols.gc(forest.dag(), &trees, budget * 3 / 4);
            }
        }
        pop = next;
        order = ranking(&pop);
        record(&pop, &order, forest.dag());
        ev.cols
            .gc(forest.dag(), &gc_trees(&pop, &order, &[], k), budget);
    }

    // The best-of-generation tree with the lowest held-out error, the earliest on ties.
    let chosen = (0..holdout_mse.len())
        .min_by(|&i, &j| holdout_mse[i].total_cmp(&holdout_mse[j]).then(i.cmp(&j)))
        .expect("generation 0 is recorded");
    let mut dag = Dag::new();
    for k in 0..n_obs {
        dag.input(k);
    }
    let mut map = HashMap::new();
    let generation_best: Vec<NodeId> = generation_best
        .iter()
        .map(|&t| copy_expr(forest.dag(), t, &mut dag, &mut map))
        .collect();
    GpRun {
        best: generation_best[chosen],
        fitness: best_fit[chosen],
        best_generation: chosen,
        generation_best,
        dag,
        train_mse,
        holdout_mse,
        mean_size,
        evaluations: ev.memo.len() as u64,
        columns_computed: ev.cols.computed(),
    }
}

/// The outcome of evolving every action's tree.
#[derive(Debug, Clone)]
pub struct GpEvolution {
    /// Per action.
    pub runs: Vec<GpRun>,
    /// Number of observation variables.
    pub n_obs: usize,
    /// Whether the trees were evolved with linear scaling (their heads are then refitted).
    pub linear_scaling: bool,
}

/// Label space of the per-action streams ("gp" in ASCII), apart from EFS's.
const STREAM: u64 = 0x6770 << 32;

/// Evolves one tree per action, in parallel over actions. The data is split as EFS splits it
/// for the same seed; action `a` draws from `job_rng(seed, 0x6770 << 32 | a)`, so the result
/// does not depend on the thread count.
pub fn evolve_all(
    data: &Samples<'_>,
    params: &ValidGpParams,
    seed: u64,
) -> Result<GpEvolution, EfsError> {
    data.check()?;
    let split = Split::new(data, params.holdout_fraction, seed);
    if split.train_actions.len() < 3 {
        return Err(EfsError::Data(
            "fewer than 3 training rows after the split".into(),
        ));
    }
    let runs: Vec<GpRun> = (0..data.n_actions)
        .into_par_iter()
        .map(|a| evolve(&split, a, params, &mut job_rng(seed, STREAM | a as u64)))
        .collect();
    Ok(GpEvolution {
        runs,
        n_obs: data.columns.len(),
        linear_scaling: params.linear_scaling,
    })
}

/// Builds the policy of an evolution: one head per action on its returned tree. Without
/// linear scaling a head is `0 + 1 · tree`, so the scores are the trees' outputs; with linear
/// scaling, `a + b · tree` refitted by least squares on all rows of `data` (as EFS refits its
/// chosen features). `mse` is the paper's imitation error on `data`,
/// Σ_a Σ_i (f_a(s_i) − I_a(s_i))² / (|S| |A|) (+∞ if a tree, finite on the training rows,
/// is not finite on some other row; the policy is still valid: `argmax` never picks a NaN);
/// `total_size` sums the trees' sizes and `n_evolved` counts the trees (one per action).
pub fn fit_policy(
    evo: &GpEvolution,
    data: &Samples<'_>,
    meta: &PolicyMeta,
) -> Result<Fitted, EfsError> {
    data.check()?;
    if evo.runs.len() != data.n_actions || evo.n_obs != data.columns.len() {
        return Err(EfsError::Data(format!(
            "the evolution has {} actions and {} observations, the data {} and {}",
            evo.runs.len(),
            evo.n_obs,
            data.n_actions,
            data.columns.len()
        )));
    }
    let mut dag = Dag::new();
    for k in 0..evo.n_obs {
        dag.input(k);
    }
    let roots: Vec<NodeId> = evo
        .runs
        .iter()
        .map(|r| copy_expr(&r.dag, r.best, &mut dag, &mut HashMap::new()))
        .collect();
    let inputs: Vec<&[f64]> = data.columns.iter().map(Vec::as_slice).collect();
    let mut cols = Columns::new(inputs, 64);
    let mut heads = Vec::new();
    let mut sq_err = 0.0;
    for (a, &root) in roots.iter().enumerate() {
        let y = indicator(data.actions, a);
        let f = fitness(cols.eval_transient(&dag, root), &y, evo.linear_scaling);
        cols.clear();
        sq_err += f.mse * y.len() as f64;
        heads.push(Head {
            // `+ 0.0` turns an intercept of -0 into +0 (same scores, tidier files).
            intercept: f.intercept + 0.0,
            features: vec![root.index() as u32],
            coefficients: vec![f.coefficient],
        });
    }
    let policy: ValidPolicy = Policy {
        format_version: FORMAT_VERSION,
        env: meta.env.clone(),
        observations: meta.observations.clone(),
        actions: meta.actions.clone(),
        operators: meta.operators.clone(),
        nodes: dag.nodes().to_vec(),
        heads,
        form: Default::default(),
        provenance: meta.provenance.clone(),
    }
    .validate()?;
    let total_size = roots.iter().map(|&r| dag.size(r)).sum();
    Ok(Fitted {
        policy,
        mse: sq_err / (data.n_rows() * data.n_actions) as f64,
        total_size,
        n_evolved: roots.len(),
    })
}
