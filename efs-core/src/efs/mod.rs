//! Evolutionary Feature Synthesis (Arnaldo, O'Reilly and Veeramachaneni, GECCO 2015), as the
//! policy-derivation paper uses it: one regressor per action on the indicator target
//! "the teacher chose this action", ensembled by argmax. For continuous actions
//! ([`Samples::commands`]) each action dimension's regressor predicts the teacher's command
//! itself, and the policy clips it to the actuator's bounds ([`Form::Continuous`]).
//!
//! One regressor evolves a population of features over the observations:
//! - the population starts as the observation variables, which are always kept;
//! - every generation composes candidates: a random operator from the allowed set applied
//!   to random members of the population (two for a binary operator); candidates larger
//!   than the size limit, already present, constant, non-finite anywhere on the training
//!   rows or without variance are discarded;
//! - candidates and evolved members compete by the f-regression statistic
//!   `F = r² (n − 2) / (1 − r²)`; the best `feature_number` stay beside the variables;
//! - least squares (faer, QR with column pivoting) fits the linear model on the population.
//!
//! **Model choice**: the data is split by episode into training rows and held-out rows
//! (`holdout_fraction` of the episodes, drawn with the seed). Features are scored and models
//! fitted on the training rows only; after every generation the model's mean squared error on
//! the held-out rows is measured, and the generation with the lowest held-out error wins
//! (earliest on ties). Its feature set is then refitted on all rows: that is the final
//! regressor, and the `k = K` level of [`simplify`].

pub mod agree;
pub mod cancel;
pub mod cmaes;
pub mod derive;
pub mod evaluator;
pub mod front;
pub mod opsearch;
pub mod refine;
pub mod report;
pub mod simplify;
pub mod stats;
pub mod stepwise;
pub mod structure;
pub mod updating;

use std::collections::HashMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::dag::{Dag, Node, NodeId};
use crate::eval::Batch;
use crate::ops::Op;
use crate::policy::{Bound, Form, Head, Policy, PolicyError, Provenance, ValidPolicy};
use crate::rewrite::{RewriteStats, Rewritten};
use stats::{Fit, f_statistic, lstsq, moments};

/// Every EFS setting, with the paper's defaults (Table 1).
#[derive(Debug, Clone, PartialEq)]
pub struct EfsParams {
    /// Generations of one evolution (paper: 50).
    pub generations: usize,
    /// Evolved features kept beside the observation variables (paper: 10).
    pub feature_number: usize,
    /// Largest feature, in tree nodes (paper: 8).
    pub feature_size: u64,
    /// Candidates composed per generation. The paper composes `|P| − |X|` per generation, i.e.
    /// as many as there are evolved features: the default is `feature_number`.
    pub candidates: usize,
    /// Fraction of the episodes held out to choose the best generation.
    pub holdout_fraction: f64,
    /// The operators features may use.
    pub operators: Vec<Op>,
}

impl Default for EfsParams {
    fn default() -> Self {
        EfsParams {
            generations: 50,
            feature_number: 10,
            feature_size: 8,
            candidates: 10,
            holdout_fraction: 0.2,
            operators: Op::ALL.to_vec(),
        }
    }
}

/// Errors of EFS: bad parameters or unusable data.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EfsError {
    /// A parameter out of range.
    #[error("invalid EFS parameter: {0}")]
    Param(String),
    /// The data cannot be learned from.
    #[error("unusable behaviour data: {0}")]
    Data(String),
    /// The teacher failed while the pipeline asked it (say, a non-finite score); the
    /// message names the stage.
    #[error("{0}")]
    Teacher(String),
    /// The derived policy did not validate (a bug, reported rather than hidden).
    #[error("the derived policy is invalid: {0}")]
    Policy(#[from] PolicyError),
}

/// Parameters that passed [`EfsParams::check`]: the algorithm never re-validates.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidEfsParams(EfsParams);

impl std::ops::Deref for ValidEfsParams {
    type Target = EfsParams;
    fn deref(&self) -> &EfsParams {
        &self.0
    }
}

impl EfsParams {
    /// Checks the parameters once.
    pub fn check(&self) -> Result<ValidEfsParams, EfsError> {
        let bad = |m: String| Err(EfsError::Param(m));
        if self.feature_size < 2 {
            return bad(format!(
                "feature_size must be at least 2 (got {})",
                self.feature_size
            ));
        }
        if self.candidates == 0 && self.generations > 0 && self.feature_number > 0 {
            return bad("candidates must be at least 1".into());
        }
        if !(0.0..1.0).contains(&self.holdout_fraction) {
            return bad(format!(
                "holdout_fraction must be in [0, 1) (got {})",
                self.holdout_fraction
            ));
        }
        if self.operators.is_empty() && self.feature_number > 0 && self.generations > 0 {
            return bad("the operator set is empty".into());
        }
        let mut ops = self.operators.clone();
        ops.sort();
        ops.dedup();
        Ok(ValidEfsParams(EfsParams {
            operators: ops,
            ..self.clone()
        }))
    }
}

/// Behaviour data for EFS: observation columns, the teacher's action and the episode of
/// every row.
#[derive(Debug, Clone, Copy)]
pub struct Samples<'a> {
    /// One column per observation variable.
    pub columns: &'a [Vec<f64>],
    /// The teacher's action per row, in `0..n_actions` (empty for continuous actions).
    pub actions: &'a [u32],
    /// The episode each row comes from (rows of one episode stay on one side of the split).
    pub episodes: &'a [u32],
    /// Number of actions (of action dimensions, for continuous actions).
    pub n_actions: usize,
    /// For continuous actions: the teacher's commands, which each head regresses.
    pub commands: Option<Commands<'a>>,
}

/// The teacher's continuous commands: the regression targets of a continuous policy.
#[derive(Debug, Clone, Copy)]
pub struct Commands<'a> {
    /// One column per action dimension: the teacher's command at every row.
    pub columns: &'a [Vec<f64>],
    /// The actuators' bounds, one per action dimension: the derived policy's clip.
    pub bounds: &'a [Bound],
}

impl Samples<'_> {
    /// Number of rows: of actions, or of episode ids for continuous data (which has no
    /// actions).
    pub fn n_rows(&self) -> usize {
        match self.commands {
            Some(_) => self.episodes.len(),
            None => self.actions.len(),
        }
    }

    /// Head `a`'s regression target at every row: the indicator "the teacher chose action
    /// `a`", or the teacher's command in dimension `a`.
    pub fn target(&self, a: usize) -> Vec<f64> {
        match &self.commands {
            Some(c) => c.columns[a].clone(),
            None => indicator(self.actions, a),
        }
    }

    /// The form of the policy derived from this data.
    pub fn form(&self) -> Form {
        match &self.commands {
            Some(c) => Form::Continuous {
                bounds: c.bounds.to_vec(),
            },
            None => Form::Argmax,
        }
    }

    /// The distinct episode ids, ascending.
    pub fn episode_ids(&self) -> Vec<u32> {
        let mut ids = self.episodes.to_vec();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// Checks the shape and values of the data (shared by EFS and GP).
    pub(crate) fn check(&self) -> Result<(), EfsError> {
        let n = self.n_rows();
        if self.columns.is_empty() {
            return Err(EfsError::Data("no observation columns".into()));
        }
        if self.n_actions == 0 {
            return Err(EfsError::Data("no actions".into()));
        }
        if n < 3 {
            return Err(EfsError::Data(format!("{n} rows; at least 3 are needed")));
        }
        if let Some(c) = &self.commands {
            return self.check_commands(c);
        }
        if self.columns.iter().any(|c| c.len() != n) || self.episodes.len() != n {
            return Err(EfsError::Data(
                "columns, actions and episodes differ in length".into(),
            ));
        }
        if let Some(&a) = self.actions.iter().find(|&&a| a as usize >= self.n_actions) {
            return Err(EfsError::Data(format!(
                "action {a} out of range (n_actions = {})",
                self.n_actions
            )));
        }
        self.check_columns()
    }

    fn check_columns(&self) -> Result<(), EfsError> {
        for (k, c) in self.columns.iter().enumerate() {
            if let Some(i) = c.iter().position(|v| !v.is_finite()) {
                return Err(EfsError::Data(format!(
                    "observation {k} is not finite at row {i}"
                )));
            }
        }
        Ok(())
    }

    fn check_commands(&self, c: &Commands<'_>) -> Result<(), EfsError> {
        let n = self.n_rows();
        if !self.actions.is_empty() {
            return Err(EfsError::Data(
                "continuous data has commands, not discrete actions".into(),
            ));
        }
        if c.columns.len() != self.n_actions || c.bounds.len() != self.n_actions {
            return Err(EfsError::Data(format!(
                "{} command columns and {} bounds for {} action dimensions",
                c.columns.len(),
                c.bounds.len(),
                self.n_actions
            )));
        }
        if self.columns.iter().chain(c.columns).any(|c| c.len() != n) {
            return Err(EfsError::Data(
                "columns, commands and episodes differ in length".into(),
            ));
        }
        for (j, col) in c.columns.iter().enumerate() {
            if let Some(i) = col.iter().position(|v| !v.is_finite()) {
                return Err(EfsError::Data(format!(
                    "command {j} is not finite at row {i}"
                )));
            }
        }
        self.check_columns()
    }
}

/// The stream of random numbers for one independent job, derived from a seed and a label,
/// so that parallel jobs draw the same numbers whatever the thread count.
pub fn job_rng(seed: u64, label: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(crate::seeds::splitmix(
        seed ^ crate::seeds::splitmix(label.wrapping_add(0x51_7cc1_b727_220a)),
    ))
}

/// Rows split by episode into training and held-out parts.
#[derive(Debug, Clone)]
pub struct Split {
    /// Training columns.
    pub train: Vec<Vec<f64>>,
    /// Training actions.
    pub train_actions: Vec<u32>,
    /// Held-out columns (empty when there is a single episode).
    pub hold: Vec<Vec<f64>>,
    /// Held-out actions.
    pub hold_actions: Vec<u32>,
    /// Each head's regression target ([`Samples::target`]) on the training rows.
    pub train_targets: Vec<Vec<f64>>,
    /// Each head's target on the held-out rows.
    pub hold_targets: Vec<Vec<f64>>,
}

impl Split {
    /// Splits `data` by episode: a seeded draw of `fraction` of the episodes (at least one,
    /// and never all) is held out.
    pub fn new(data: &Samples<'_>, fraction: f64, seed: u64) -> Split {
        let mut eps = data.episode_ids();
        let n_hold = if eps.len() < 2 || fraction <= 0.0 {
            0
        } else {
            ((eps.len() as f64 * fraction).round() as usize).clamp(1, eps.len() - 1)
        };
        let mut rng = job_rng(seed, 0x5bd1_e995);
        for i in (1..eps.len()).rev() {
            eps.swap(i, rng.random_range(0..=i));
        }
        let held: std::collections::HashSet<u32> = eps[..n_hold].iter().copied().collect();
        let n_obs = data.columns.len();
        let mut s = Split {
            train: vec![Vec::new(); n_obs],
            train_actions: Vec::new(),
            hold: vec![Vec::new(); n_obs],
            hold_actions: Vec::new(),
            train_targets: vec![Vec::new(); data.n_actions],
            hold_targets: vec![Vec::new(); data.n_actions],
        };
        let targets: Vec<Vec<f64>> = (0..data.n_actions).map(|a| data.target(a)).collect();
        for i in 0..data.n_rows() {
            let (cols, acts, ys) = if held.contains(&data.episodes[i]) {
                (&mut s.hold, &mut s.hold_actions, &mut s.hold_targets)
            } else {
                (&mut s.train, &mut s.train_actions, &mut s.train_targets)
            };
            for (c, col) in cols.iter_mut().zip(data.columns) {
                c.push(col[i]);
            }
            if let Some(&a) = data.actions.get(i) {
                acts.push(a);
            }
            for (y, t) in ys.iter_mut().zip(&targets) {
                y.push(t[i]);
            }
        }
        s
    }

    /// The number of training rows.
    pub fn n_train(&self) -> usize {
        self.train.first().map_or(0, Vec::len)
    }
}

fn indicator(actions: &[u32], a: usize) -> Vec<f64> {
    actions
        .iter()
        .map(|&x| f64::from(u8::from(x as usize == a)))
        .collect()
}

fn mse(fit: &Fit, cols: &[&[f64]], y: &[f64]) -> f64 {
    if y.is_empty() {
        return 0.0;
    }
    // Row blocks small enough to stay in L1, so each column is streamed once.
    const BLOCK: usize = 512;
    let mut pred = [0.0f64; BLOCK];
    let mut total = 0.0;
    for start in (0..y.len()).step_by(BLOCK) {
        let end = (start + BLOCK).min(y.len());
        let pred = &mut pred[..end - start];
        pred.fill(fit.intercept);
        for (c, &coef) in cols.iter().zip(&fit.coefficients) {
            for (p, &x) in pred.iter_mut().zip(&c[start..end]) {
                *p += coef * x;
            }
        }
        total += pred
            .iter()
            .zip(&y[start..end])
            .map(|(p, t)| (p - t) * (p - t))
            .sum::<f64>();
    }
    total / y.len() as f64
}

/// One evolved regressor for one action.
#[derive(Debug, Clone)]
pub struct Regressor {
    /// The regressor's own DAG (inputs are nodes `0..n_obs`).
    pub dag: Dag,
    /// The evolved features of the chosen generation, most important first.
    pub features: Vec<NodeId>,
    /// Their f-regression statistics on the training rows.
    pub importance: Vec<f64>,
    /// The chosen generation (0 = the linear model on the variables).
    pub best_generation: usize,
    /// Held-out mean squared error after each generation (index 0: before any evolution).
    pub holdout_mse: Vec<f64>,
    /// Training mean squared error after each generation.
    pub train_mse: Vec<f64>,
}

/// How an evolution fits its generations' models (the fits that choose the generation).
///
/// [`evolve`] refits exactly: on the shipped teachers' data the updates choose the same
/// generations and features (`efs-codegen/tests/updating_fits.rs`) but take longer. About
/// three members change per refitted generation, so the updates do about a third of a fresh
/// QR's arithmetic in memory-bound passes while faer's blocked QR runs at matrix-product
/// speed, and nearly collinear designs (most of MountainCar's) fall back to the exact fit
/// after the update was paid for. Evolving every head on the 100 behaviour episodes, one
/// thread: CartPole 1.70 s exact against 2.47 s updated, Acrobot 0.21 against 0.24 s,
/// MountainCar 0.16 against 0.33 s, the Industrial Benchmark 8.9–11.3 against 10.7 s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Refits {
    /// One QR factorisation updated as members join and leave ([`updating::UpdatingFit`]),
    /// the exact [`lstsq`] where the design is nearly dependent.
    Updated,
    /// A fresh [`lstsq`] every generation.
    #[default]
    Exact,
}

/// Evolves the regressor of action `action`.
pub fn evolve(
    split: &Split,
    action: usize,
    params: &ValidEfsParams,
    rng: &mut ChaCha8Rng,
) -> Regressor {
    evolve_with(split, action, params, rng, Refits::Exact).0
}

/// [`evolve`] with the generations' fits done as `refits` says; also returns how the fits
/// were answered.
pub fn evolve_with(
    split: &Split,
    action: usize,
    params: &ValidEfsParams,
    rng: &mut ChaCha8Rng,
    refits: Refits,
) -> (Regressor, updating::FitCounts) {
    let n_obs = split.train.len();
    let y = split.train_targets[action].clone();
    let y_hold = split.hold_targets[action].clone();
    let n = y.len();
    let y_mean = y.iter().sum::<f64>() / n as f64;
    let syy: f64 = y.iter().map(|t| (t - y_mean) * (t - y_mean)).sum();
    let train_in: Vec<&[f64]> = split.train.iter().map(Vec::as_slice).collect();
    let hold_in: Vec<&[f64]> = split.hold.iter().map(Vec::as_slice).collect();
    let has_hold = !y_hold.is_empty();

    let mut dag = Dag::new();
    let originals: Vec<NodeId> = (0..n_obs).map(|k| dag.input(k)).collect();
    let mut train = Batch::new(n);
    train.extend(&dag, &train_in, None).expect("fresh batch");
    let mut hold = Batch::new(y_hold.len());
    hold.extend(&dag, &hold_in, None).expect("fresh batch");

    // (node, F) of the evolved members, most important first.
    let mut population: Vec<(NodeId, f64)> = Vec::new();
    // Only the updated refits keep a factorisation (a copy of y and its residual).
    let mut updating =
        (refits == Refits::Updated).then(|| updating::UpdatingFit::<NodeId>::new(&y));
    let mut fit_of = |pop: &[(NodeId, f64)], train: &Batch, hold: &Batch| {
        let ids: Vec<NodeId> = originals
            .iter()
            .copied()
            .chain(pop.iter().map(|p| p.0))
            .collect();
        let keyed: Vec<(NodeId, &[f64])> = ids
            .iter()
            .map(|&id| (id, train.column(id).expect("member column")))
            .collect();
        let fit = match updating.as_mut() {
            Some(u) => {
                u.set_columns(&keyed);
                u.fit(&keyed)
            }
            None => {
                let cols: Vec<&[f64]> = keyed.iter().map(|c| c.1).collect();
                lstsq(&cols, &y)
            }
        };
        let train_err = fit.rss / y.len() as f64;
        let hold_err = if has_hold {
            let hcols: Vec<&[f64]> = ids
                .iter()
                .map(|&id| hold.column(id).expect("member column"))
                .collect();
            mse(&fit, &hcols, &y_hold)
        } else {
            train_err
        };
        (train_err, hold_err)
    };
    let (t0, h0) = fit_of(&population, &train, &hold);
    let mut train_mse = vec![t0];
    let mut holdout_mse = vec![h0];
    let mut best = (h0, 0usize, population.clone());

    let can_grow = params.feature_number > 0 && !params.operators.is_empty();
    for generation in 1..=params.generations {
        if !can_grow {
            break;
        }
        let parents: Vec<NodeId> = originals
            .iter()
            .copied()
            .chain(population.iter().map(|p| p.0))
            .collect();
        let mut cands = candidates(
            &dag,
            &parents,
            (&train, &train_in),
            (&y, y_mean, syy),
            params,
            rng,
        );
        // Members first, so that on equal importance an incumbent is kept (stable sort).
        let mut pool: Vec<(Result<NodeId, usize>, f64)> =
            population.iter().map(|&(id, f)| (Ok(id), f)).collect();
        pool.extend(cands.iter().enumerate().map(|(i, c)| (Err(i), c.2)));
        pool.sort_by(|a, b| b.1.total_cmp(&a.1));
        pool.truncate(params.feature_number);
        let mut next = Vec::with_capacity(pool.len());
        let mut changed = pool.len() != population.len();
        for (member, f) in pool {
            let id = match member {
                Ok(id) => id,
                Err(i) => {
                    changed = true;
                    let node = cands[i].0;
                    let id = dag.add(node);
                    train.set(id, std::mem::take(&mut cands[i].1));
                    let hcol = hold
                        .eval_detached(&node, &hold_in)
                        .expect("children are members");
                    hold.set(id, hcol);
                    id
                }
            };
            next.push((id, f));
        }
        for &(id, _) in &population {
            if !next.iter().any(|n| n.0 == id) {
                train.release(id);
                hold.release(id);
            }
        }
        population = next;
        let (t, h) = if changed {
            fit_of(&population, &train, &hold)
        } else {
            (train_mse[generation - 1], holdout_mse[generation - 1])
        };
        train_mse.push(t);
        holdout_mse.push(h);
        if h < best.0 {
            best = (h, generation, population.clone());
        }
    }
    let counts = updating.map(|u| u.counts).unwrap_or_default();
    let (_, best_generation, members) = best;
    let regressor = Regressor {
        features: members.iter().map(|m| m.0).collect(),
        importance: members.iter().map(|m| m.1).collect(),
        dag,
        best_generation,
        holdout_mse,
        train_mse,
    };
    (regressor, counts)
}

/// One generation's candidates: `params.candidates` draws of a random operator over
/// `parents`, each with its column on the training rows and its F statistic against `y`
/// (mean `y_mean`, centred sum of squares `syy`). Draws over the size limit, already in the
/// population, drawn twice, non-finite somewhere or without variance are dropped.
fn candidates(
    dag: &Dag,
    parents: &[NodeId],
    (train, train_in): (&Batch, &[&[f64]]),
    (y, y_mean, syy): (&[f64], f64, f64),
    params: &ValidEfsParams,
    rng: &mut ChaCha8Rng,
) -> Vec<(Node, Vec<f64>, f64)> {
    let mut cands: Vec<(Node, Vec<f64>, f64)> = Vec::new();
    let n = y.len();
    for _ in 0..params.candidates {
        let op = params.operators[rng.random_range(0..params.operators.len())];
        let a = parents[rng.random_range(0..parents.len())];
        let node = if op.arity() == 1 {
            Node::Unary(op, a)
        } else {
            Node::Binary(op, a, parents[rng.random_range(0..parents.len())])
        };
        let size = 1 + node.children().map(|c| dag.size(c)).sum::<u64>();
        if size > params.feature_size {
            continue;
        }
        if let Some(id) = dag.find(&node)
            && parents.contains(&id)
        {
            continue;
        }
        if cands.iter().any(|c| c.0 == node) {
            continue;
        }
        let Ok(col) = train.eval_detached(&node, train_in) else {
            continue;
        };
        let Some(m) = moments(&col, y, y_mean) else {
            continue;
        };
        let Some(f) = f_statistic(&m, syy, n) else {
            continue;
        };
        cands.push((node, col, f));
    }
    cands
}

/// Copies the expression of `id` from `src` into `dst` (sharing equal subexpressions),
/// memoising already copied nodes in `map`.
pub fn copy_expr(
    src: &Dag,
    id: NodeId,
    dst: &mut Dag,
    map: &mut HashMap<NodeId, NodeId>,
) -> NodeId {
    if let Some(&d) = map.get(&id) {
        return d;
    }
    let live = src.reachable([id]);
    for (i, &is_live) in live.iter().enumerate().take(id.index() + 1) {
        let sid = NodeId::from_index(i);
        if !is_live || map.contains_key(&sid) {
            continue;
        }
        let node = match *src.node(sid) {
            n @ (Node::Input(_) | Node::Const(_)) => n,
            Node::Unary(op, a) => Node::Unary(op, map[&a]),
            Node::Binary(op, a, b) => Node::Binary(op, map[&a], map[&b]),
        };
        map.insert(sid, dst.add(node));
    }
    map[&id]
}

/// The per-action feature sets of an ensemble, before fitting: for each action, the evolved
/// features (as expressions in `dag`) in order of importance.
#[derive(Debug, Clone)]
pub struct FeatureSets {
    /// The shared DAG; nodes `0..n_obs` are the inputs.
    pub dag: Dag,
    /// Per action, the evolved features, most important first.
    pub features: Vec<Vec<NodeId>>,
    /// Per action, their importance (F on the training rows).
    pub importance: Vec<Vec<f64>>,
}

/// Merges per-action regressors into one DAG, so that a feature shared by several actions is
/// one node.
pub fn merge(regressors: &[Regressor], n_obs: usize) -> FeatureSets {
    let mut dag = Dag::new();
    for k in 0..n_obs {
        dag.input(k);
    }
    let mut features = Vec::new();
    for r in regressors {
        let mut map = HashMap::new();
        features.push(
            r.features
                .iter()
                .map(|&f| copy_expr(&r.dag, f, &mut dag, &mut map))
                .collect(),
        );
    }
    FeatureSets {
        dag,
        features,
        importance: regressors.iter().map(|r| r.importance.clone()).collect(),
    }
}

/// Metadata of the policy being derived.
#[derive(Debug, Clone)]
pub struct PolicyMeta {
    /// Environment id (or `none`).
    pub env: String,
    /// Observation names.
    pub observations: Vec<String>,
    /// Action names.
    pub actions: Vec<String>,
    /// The operator set.
    pub operators: Vec<Op>,
    /// Provenance to record.
    pub provenance: Provenance,
}

/// A fitted ensemble: the policy and its imitation error on the data it was fitted on.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// The validated policy.
    pub policy: ValidPolicy,
    /// Σ_a Σ_i (f_a(s_i) − I_a(s_i))² / (|S| |A|), the paper's imitation MSE.
    pub mse: f64,
    /// Sum of the tree sizes of every term of every head (variables count 1).
    pub total_size: u64,
    /// Number of evolved features used, over all actions.
    pub n_evolved: usize,
}

impl Fitted {
    /// The same fit with its policy rewritten by [`crate::rewrite::rewrite`] (the same bits
    /// for every observation, in binary64 and binary32, from a smaller DAG), its total size
    /// recomputed, and what the rewrite did. The imitation error is unchanged: the policy
    /// computes the same scores.
    pub fn rewritten(&self) -> (Fitted, RewriteStats) {
        let Rewritten { policy, stats } = crate::rewrite::rewrite(&self.policy);
        let fitted = Fitted {
            total_size: total_size(&policy),
            policy,
            ..*self
        };
        (fitted, stats)
    }
}

/// Sum of the tree sizes of every term of every head ([`Fitted::total_size`]).
pub(crate) fn total_size(policy: &ValidPolicy) -> u64 {
    policy
        .heads()
        .iter()
        .flatten()
        .map(|&(id, _)| policy.dag().size(id))
        .sum()
}

/// Fits each action's head by least squares on all rows: the variables plus the first `k[a]`
/// features of action `a` (all of them when `k` is `None`). Coefficients that come out exactly
/// zero (dependent columns) are left out of the head.
pub fn fit_policy(
    sets: &FeatureSets,
    data: &Samples<'_>,
    meta: &PolicyMeta,
    k: Option<usize>,
) -> Result<Fitted, EfsError> {
    let n_obs = data.columns.len();
    let inputs: Vec<&[f64]> = data.columns.iter().map(Vec::as_slice).collect();
    let mut want = vec![false; sets.dag.len()];
    let chosen: Vec<&[NodeId]> = sets
        .features
        .iter()
        .map(|f| &f[..k.map_or(f.len(), |k| k.min(f.len()))])
        .collect();
    let roots = chosen
        .iter()
        .flat_map(|f| f.iter().copied())
        .chain((0..n_obs).map(NodeId::from_index));
    for (i, l) in sets.dag.reachable(roots).into_iter().enumerate() {
        want[i] = l;
    }
    let mut batch = Batch::new(data.n_rows());
    batch
        .extend(&sets.dag, &inputs, Some(&want))
        .expect("nothing released");
    // Keep only the nodes the heads use, renumbered in arena order.
    let mut heads_src = Vec::new();
    let mut sq_err = 0.0;
    for (a, feats) in chosen.iter().enumerate() {
        let y = data.target(a);
        let ids: Vec<NodeId> = (0..n_obs)
            .map(NodeId::from_index)
            .chain(feats.iter().copied())
            .collect();
        let cols: Vec<&[f64]> = ids
            .iter()
            .map(|&id| batch.column(id).expect("wanted"))
            .collect();
        let fit = lstsq(&cols, &y);
        sq_err += mse(&fit, &cols, &y) * y.len() as f64;
        let terms: Vec<(NodeId, f64)> = ids
            .iter()
            .zip(&fit.coefficients)
            .filter(|(_, c)| **c != 0.0)
            .map(|(&id, &c)| (id, c))
            .collect();
        // `+ 0.0` turns an intercept of -0 into +0 (same scores, tidier files).
        heads_src.push((fit.intercept + 0.0, terms));
    }
    let policy = build_policy(&sets.dag, (n_obs, true), &heads_src, meta, data.form())?;
    let total_size = total_size(&policy);
    let mse = sq_err / (data.n_rows() * data.n_actions) as f64;
    let n_evolved = chosen.iter().map(|f| f.len()).sum();
    Ok(Fitted {
        policy,
        mse,
        total_size,
        n_evolved,
    })
}

/// One head as fitted: its intercept and its terms (a node of the evolution's DAG and its
/// coefficient).
pub(crate) type HeadSource = (f64, Vec<(NodeId, f64)>);

/// The policy whose heads are `heads` over the nodes of `source`, copied into a fresh DAG
/// holding only what the heads use: with `all_inputs` every one of the `n_obs` inputs
/// first (the paper's series, where every head has every observation), else only the inputs
/// used, in the order the heads first use them.
pub(crate) fn build_policy(
    source: &Dag,
    (n_obs, all_inputs): (usize, bool),
    heads_src: &[HeadSource],
    meta: &PolicyMeta,
    form: Form,
) -> Result<ValidPolicy, EfsError> {
    let sets_dag = source;
    let mut dag = Dag::new();
    let mut map = HashMap::new();
    if all_inputs {
        for k in 0..n_obs {
            map.insert(NodeId::from_index(k), dag.input(k));
        }
    }
    let heads: Vec<Head> = heads_src
        .iter()
        .map(|(intercept, terms)| {
            let mut features = Vec::new();
            let mut coefficients = Vec::new();
            for &(id, c) in terms {
                features.push(copy_expr(sets_dag, id, &mut dag, &mut map).index() as u32);
                coefficients.push(c);
            }
            Head {
                intercept: *intercept,
                features,
                coefficients,
            }
        })
        .collect();
    Ok(Policy {
        format_version: form.format_version(),
        env: meta.env.clone(),
        observations: meta.observations.clone(),
        actions: meta.actions.clone(),
        operators: meta.operators.clone(),
        nodes: dag.nodes().to_vec(),
        heads,
        form,
        provenance: meta.provenance.clone(),
    }
    .validate()?)
}

/// The outcome of evolving every action's regressor.
#[derive(Debug, Clone)]
pub struct Evolution {
    /// Per action.
    pub regressors: Vec<Regressor>,
    /// The merged feature sets.
    pub sets: FeatureSets,
}

/// Evolves one regressor per action (in parallel; each action draws from its own stream, so
/// the result does not depend on the thread count).
pub fn evolve_all(
    data: &Samples<'_>,
    params: &ValidEfsParams,
    seed: u64,
) -> Result<Evolution, EfsError> {
    data.check()?;
    let split = Split::new(data, params.holdout_fraction, seed);
    if split.n_train() < 3 {
        return Err(EfsError::Data(
            "fewer than 3 training rows after the split".into(),
        ));
    }
    let regressors: Vec<Regressor> = (0..data.n_actions)
        .into_par_iter()
        .map(|a| evolve(&split, a, params, &mut job_rng(seed, a as u64 + 1)))
        .collect();
    let sets = merge(&regressors, data.columns.len());
    Ok(Evolution { regressors, sets })
}

/// Behaviour recorded from a policy: what [`Samples`] borrows.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// One column per observation variable.
    pub columns: Vec<Vec<f64>>,
    /// The action chosen at every row.
    pub actions: Vec<u32>,
    /// The episode index (0-based) of every row.
    pub episodes: Vec<u32>,
    /// Number of actions of the environment (of action dimensions, for continuous actions).
    pub n_actions: usize,
    /// For continuous actions: the command recorded at every row, with the bounds (then
    /// `actions` is empty).
    pub commands: Option<RecordedCommands>,
}

/// The commands of a continuous [`Recording`]: what [`Commands`] borrows.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedCommands {
    /// One column per action dimension.
    pub columns: Vec<Vec<f64>>,
    /// The actuators' bounds, one per action dimension.
    pub bounds: Vec<Bound>,
}

impl Recording {
    /// Number of rows.
    pub fn n_rows(&self) -> usize {
        self.episodes.len()
    }

    /// Runs the continuous `actor` for `episodes` episodes of `source` (episode i reset
    /// with seed `seed + i`) in lockstep, and records every visited state with the command
    /// `labeller` (the actor itself when `None`) gives there: for a network labeller, one
    /// batched call per step. DAgger's relabelling for continuous actions. The rows are
    /// those of running the episodes one by one.
    pub fn record_commands(
        source: &dyn crate::env::source::EnvSource,
        actor: crate::env::rollout::CommandsAct<'_>,
        labeller: Option<crate::env::rollout::CommandsAct<'_>>,
        episodes: usize,
        seed: u64,
    ) -> Result<Recording, crate::env::EnvError> {
        use std::sync::Mutex;
        let spec = source.spec();
        let (dim, width) = (spec.obs_dim(), spec.action_dim());
        let bounds: Vec<Bound> = spec
            .action_bounds
            .as_ref()
            .map(|b| b.iter().map(|&[low, high]| Bound { low, high }).collect())
            .unwrap_or_default();
        // Per episode: its rows and their labels, flat, in step order.
        let visited: Vec<Mutex<(Vec<f64>, Vec<f64>)>> = (0..episodes)
            .map(|_| Mutex::new((Vec::new(), Vec::new())))
            .collect();
        let act = |index: &[usize], obs: &[f64], commands: &mut [f64]| {
            actor(obs, commands);
            let mut labels = commands.to_vec();
            if let Some(l) = labeller {
                l(obs, &mut labels);
            }
            let rows = obs.chunks_exact(dim.max(1));
            for ((&e, row), label) in index
                .iter()
                .zip(rows)
                .zip(labels.chunks_exact(width.max(1)))
            {
                let mut v = visited[e].lock().unwrap_or_else(|p| p.into_inner());
                v.0.extend_from_slice(row);
                v.1.extend_from_slice(label);
            }
        };
        crate::env::rollout::rollout_commands_indexed(
            source,
            &act,
            episodes,
            seed,
            source.batch_size(episodes),
        )?;
        let mut rec = Recording {
            columns: vec![Vec::new(); dim],
            n_actions: width,
            commands: Some(RecordedCommands {
                columns: vec![Vec::new(); width],
                bounds,
            }),
            ..Recording::default()
        };
        for (e, v) in visited.into_iter().enumerate() {
            let (rows, labels) = v.into_inner().unwrap_or_else(|p| p.into_inner());
            for row in rows.chunks_exact(dim.max(1)) {
                for (c, &x) in rec.columns.iter_mut().zip(row) {
                    c.push(x);
                }
            }
            if let Some(rc) = &mut rec.commands {
                for label in labels.chunks_exact(width.max(1)) {
                    for (c, &x) in rc.columns.iter_mut().zip(label) {
                        c.push(x);
                    }
                }
            }
            rec.episodes
                .extend(std::iter::repeat_n(e as u32, labels.len() / width.max(1)));
        }
        Ok(rec)
    }

    /// Runs `policy` for `episodes` episodes (episode i reset with seed `seed + i`) and
    /// records every visited state with the action taken there.
    pub fn record(
        make_env: &(dyn Fn() -> Box<dyn crate::env::Env> + Sync),
        policy: &(dyn Fn(&[f64]) -> usize + Sync),
        episodes: usize,
        seed: u64,
    ) -> Result<Recording, crate::env::EnvError> {
        Recording::record_labelled(make_env, policy, policy, episodes, seed)
    }

    /// Runs `actor` for `episodes` episodes (episode i reset with seed `seed + i`) and
    /// records every visited state with the action `labeller` would take there: DAgger's
    /// relabelling, where the learner drives and the teacher labels.
    pub fn record_labelled(
        make_env: &(dyn Fn() -> Box<dyn crate::env::Env> + Sync),
        actor: &(dyn Fn(&[f64]) -> usize + Sync),
        labeller: &(dyn Fn(&[f64]) -> usize + Sync),
        episodes: usize,
        seed: u64,
    ) -> Result<Recording, crate::env::EnvError> {
        let source = crate::env::source::Native::new(make_env);
        use crate::env::rollout::row_by_row;
        let act = |obs: &[f64], out: &mut [usize]| row_by_row(actor, obs, out);
        let label = |obs: &[f64], out: &mut [usize]| row_by_row(labeller, obs, out);
        Recording::record_source(&source, &act, Some(&label), episodes, seed)
    }

    /// [`Recording::record_labelled`] on any environment source, in lockstep
    /// ([`crate::env::rollout::rollout_indexed`]): `actor` drives, asked once per step for
    /// all the running episodes of a batch, and `labeller` (the actor itself when `None`)
    /// labels the same rows at once, so a network labeller runs one batched forward pass
    /// per step. The rows are those of running the episodes one by one.
    pub fn record_source(
        source: &dyn crate::env::source::EnvSource,
        actor: crate::env::rollout::RowsAct<'_>,
        labeller: Option<crate::env::rollout::RowsAct<'_>>,
        episodes: usize,
        seed: u64,
    ) -> Result<Recording, crate::env::EnvError> {
        use std::sync::Mutex;
        let dim = source.spec().obs_dim();
        // Per episode: its rows, flat, and their labels, in step order.
        let visited: Vec<Mutex<(Vec<f64>, Vec<u32>)>> = (0..episodes)
            .map(|_| Mutex::new((Vec::new(), Vec::new())))
            .collect();
        let act = |index: &[usize], obs: &[f64], actions: &mut [usize]| {
            actor(obs, actions);
            let mut labels = actions.to_vec();
            if let Some(l) = labeller {
                l(obs, &mut labels);
            }
            for ((&e, row), &label) in index.iter().zip(obs.chunks_exact(dim.max(1))).zip(&labels) {
                let mut v = visited[e].lock().unwrap_or_else(|p| p.into_inner());
                v.0.extend_from_slice(row);
                v.1.push(label as u32);
            }
        };
        crate::env::rollout::rollout_indexed(
            source,
            &act,
            episodes,
            seed,
            source.batch_size(episodes),
        )?;
        let mut rec = Recording {
            columns: vec![Vec::new(); dim],
            n_actions: source.spec().n_actions(),
            ..Recording::default()
        };
        for (e, v) in visited.into_iter().enumerate() {
            let (rows, acts) = v.into_inner().unwrap_or_else(|p| p.into_inner());
            for row in rows.chunks_exact(dim.max(1)) {
                for (c, &x) in rec.columns.iter_mut().zip(row) {
                    c.push(x);
                }
            }
            rec.episodes
                .extend(std::iter::repeat_n(e as u32, acts.len()));
            rec.actions.extend(acts);
        }
        Ok(rec)
    }

    /// Appends `other`'s rows as new episodes (numbered after this recording's last), so
    /// that the episode split keeps them apart from the rows already here.
    pub fn append(&mut self, other: &Recording) {
        let offset = self.episodes.iter().max().map_or(0, |&e| e + 1);
        for (c, o) in self.columns.iter_mut().zip(&other.columns) {
            c.extend_from_slice(o);
        }
        self.actions.extend_from_slice(&other.actions);
        if let (Some(mine), Some(theirs)) = (&mut self.commands, &other.commands) {
            for (c, o) in mine.columns.iter_mut().zip(&theirs.columns) {
                c.extend_from_slice(o);
            }
        }
        self.episodes
            .extend(other.episodes.iter().map(|&e| e + offset));
    }

    /// Keeps the first `rows` rows.
    pub fn truncate(&mut self, rows: usize) {
        for c in &mut self.columns {
            c.truncate(rows);
        }
        self.actions.truncate(rows);
        if let Some(rc) = &mut self.commands {
            for c in &mut rc.columns {
                c.truncate(rows);
            }
        }
        self.episodes.truncate(rows);
    }

    /// A copy of borrowed data.
    pub fn from_samples(data: &Samples<'_>) -> Recording {
        Recording {
            columns: data.columns.to_vec(),
            actions: data.actions.to_vec(),
            episodes: data.episodes.to_vec(),
            n_actions: data.n_actions,
            commands: data.commands.map(|c| RecordedCommands {
                columns: c.columns.to_vec(),
                bounds: c.bounds.to_vec(),
            }),
        }
    }

    /// The recording as EFS input.
    pub fn samples(&self) -> Samples<'_> {
        Samples {
            columns: &self.columns,
            actions: &self.actions,
            episodes: &self.episodes,
            n_actions: self.n_actions,
            commands: self.commands.as_ref().map(|c| Commands {
                columns: &c.columns,
                bounds: &c.bounds,
            }),
        }
    }
}
