//! Structure search on return: a small level's features replaced, one at a time, by new
//! ones from the EFS feature generator, kept when the episodes say so.
//!
//! The refinement ([`super::refine`]) moves a level's intercepts and coefficients on
//! return, but its features are those imitation chose, and a feature that helps imitate the
//! teacher's every step is not always one that helps the return. GPRL (Hein et al. 2018)
//! evolves small equations on return directly; this is that search, seeded by the front:
//!
//! - **A mutation** replaces one term's feature (chosen uniformly among every head's terms)
//!   with, in equal parts: a new node the EFS generator could make (a random operator of
//!   the run's set over the observations and the policy's own nodes, so `op(old)` and
//!   `op(old, x)` are among the candidates, within the feature size limit); one of the
//!   features the evolution made for any action (imitation found them, the level may not
//!   have had room for them); or an observation. One mutation in four moves the term to
//!   another head with its new feature. The number of terms never changes.
//! - **No nearly collinear term:** a new feature that the head's other features explain to
//!   R² > 0.99 is refused, as in the simplification ([`super::stepwise::MAX_VIF`]).
//! - **Its coefficients start where the current policy is:** the mutated head is refitted
//!   by least squares to the current head's scores over the data, so the candidate starts
//!   as close to the current behaviour as its features allow. A short CMA-ES run
//!   ([`super::refine::Whitening`]'s coordinates) then searches its heads on the first
//!   [`StructureParams::episodes`] refinement episodes. The run ends at its first flat
//!   generation ([`StructureParams::stop_flat`]): a mutation whose every candidate fails
//!   the same way on every episode costs one generation instead of the whole budget.
//! - **(1+1) selection:** the candidate replaces the current policy when its best return on
//!   those episodes is higher. The search ends after [`StructureParams::structures`]
//!   mutations, and its result ships only if it beats the level's starting policy on the
//!   refinement check episodes, the fresh ones the refinement answers to.
//!
//! Every random choice comes from the seed; the episodes run in parallel but are collected
//! in order, so the result does not depend on the thread count.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::cmaes::Stop;
use super::evaluator::{Episodes, Evaluator};
use super::refine::{Whitening, parameters, sample_rows, search_heads, with_parameters};
use super::stats::lstsq;
use super::stepwise::MAX_VIF;
use super::{EfsError, FeatureSets, HeadSource, PolicyMeta, Samples, build_policy, copy_expr};
use crate::dag::{Dag, Node, NodeId};
use crate::eval::eval_row;
use crate::ops::Op;
use crate::policy::ValidPolicy;
use crate::printed::{self, Digits};

/// Settings of the structure search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StructureParams {
    /// Mutated structures tried per level (0: no search).
    pub structures: usize,
    /// Only levels with at most this many terms are searched (the small ones, where one
    /// feature is a large part of the controller).
    pub max_terms: usize,
    /// The first this many refinement episodes score the candidates.
    pub episodes: usize,
    /// CMA-ES candidates per mutated structure.
    pub evaluations: usize,
    /// Store the result's numbers at this many significant digits, as the refinement does
    /// ([`super::refine::RefineParams::digits`]); `None`: as found.
    pub digits: Option<Digits>,
    /// Race the CMA-ES generations on a growing prefix of the episodes
    /// ([`super::refine::RefineParams::race`]).
    pub race: bool,
    /// End a mutation's CMA-ES run at its first flat generation, one whose candidates all
    /// score the same mean return ([`super::cmaes::Stop::Flat`]). In MountainCar and
    /// Acrobot such a generation is at the floor: no candidate ever reaches the goal, every
    /// episode runs to the time limit (the dearest candidates there are), and the ranking
    /// CMA-ES follows is all ties. Such a mutation cannot beat the current policy unless a
    /// later generation leaves the plateau.
    pub stop_flat: bool,
}

/// `derive`'s number of mutated structures per level (`--structure-search`).
pub const DERIVE_STRUCTURES: usize = 300;

impl StructureParams {
    /// `derive`'s defaults: [`DERIVE_STRUCTURES`] mutations per level of at most 8 terms,
    /// each scored by 60 CMA-ES candidates on 100 episodes, numbers stored at 4 digits.
    pub fn derive() -> StructureParams {
        StructureParams {
            structures: DERIVE_STRUCTURES,
            digits: Some(Digits::DEFAULT),
            ..StructureParams::default()
        }
    }
}

impl Default for StructureParams {
    fn default() -> Self {
        StructureParams {
            structures: 0,
            max_terms: 8,
            episodes: 100,
            evaluations: 60,
            digits: None,
            race: true,
            stop_flat: true,
        }
    }
}

/// What the structure search did to one level.
#[derive(Debug, Clone)]
pub struct StructureSearch {
    /// The searched policy (the start's number of terms, other features).
    pub policy: ValidPolicy,
    /// Mutated structures tried (fewer than asked when the policy reached the environment's
    /// best possible return).
    pub tried: usize,
    /// Mutations accepted (each beat the policy before it on the scoring episodes).
    pub accepted: usize,
    /// Mutations whose CMA-ES run ended at a flat generation ([`StructureParams::stop_flat`]).
    pub flat: usize,
    /// Policies run on the scoring episodes in all.
    pub evaluations: usize,
    /// Mean return on the scoring episodes, before and after.
    pub train: (f64, f64),
    /// Mean return on the refinement check episodes, before and after.
    pub check: (f64, f64),
    /// Whether the searched policy beat the start on the check episodes (and so ships).
    pub kept: bool,
}

/// The policy's heads as (intercept, terms) over its own DAG.
fn head_sources(policy: &ValidPolicy) -> Vec<HeadSource> {
    policy
        .policy()
        .heads
        .iter()
        .zip(policy.heads())
        .map(|(h, terms)| (h.intercept, terms.clone()))
        .collect()
}

fn meta_of(policy: &ValidPolicy) -> PolicyMeta {
    let p = policy.policy();
    PolicyMeta {
        env: p.env.clone(),
        observations: p.observations.clone(),
        actions: p.actions.clone(),
        operators: p.operators.clone(),
        provenance: p.provenance.clone(),
    }
}

/// A random node the EFS generator could make from `pool`, within `max_size`; `None` when
/// ten draws found none.
fn random_node(
    dag: &Dag,
    ops: &[Op],
    pool: &[NodeId],
    max_size: u64,
    rng: &mut ChaCha8Rng,
) -> Option<Node> {
    if ops.is_empty() || pool.is_empty() {
        return None;
    }
    for _ in 0..10 {
        let op = ops[rng.random_range(0..ops.len())];
        let a = pool[rng.random_range(0..pool.len())];
        let node = if op.arity() == 1 {
            Node::Unary(op, a)
        } else {
            Node::Binary(op, a, pool[rng.random_range(0..pool.len())])
        };
        let size = 1 + node.children().map(|c| dag.size(c)).sum::<u64>();
        if size <= max_size {
            return Some(node);
        }
    }
    None
}

/// `policy` with one term's feature replaced (see the module's documentation), its head
/// refitted to `policy`'s scores of that head over `rows`; `None` when the draw gave a
/// feature the head already has, or nothing.
fn mutate(
    policy: &ValidPolicy,
    (ops, max_size, sets): (&[Op], u64, &FeatureSets),
    rows: &[Vec<f64>],
    rng: &mut ChaCha8Rng,
) -> Result<Option<ValidPolicy>, EfsError> {
    let mut heads = head_sources(policy);
    let slots: Vec<(usize, usize)> = heads
        .iter()
        .enumerate()
        .flat_map(|(h, (_, terms))| (0..terms.len()).map(move |j| (h, j)))
        .collect();
    if slots.is_empty() {
        return Ok(None);
    }
    let (h, j) = slots[rng.random_range(0..slots.len())];
    // One mutation in four moves the term to another head.
    let to = if heads.len() > 1 && rng.random_range(0..4) == 0 {
        let other = rng.random_range(0..heads.len() - 1);
        if other >= h { other + 1 } else { other }
    } else {
        h
    };
    let mut dag = policy.dag().clone();
    let n_obs = policy.policy().observations.len();
    let inputs: Vec<NodeId> = (0..n_obs).map(|k| dag.input(k)).collect();
    let evolved: Vec<NodeId> = sets.features.iter().flatten().copied().collect();
    let new = match rng.random_range(0..3) {
        0 => inputs[rng.random_range(0..inputs.len())],
        1 if !evolved.is_empty() => {
            let id = evolved[rng.random_range(0..evolved.len())];
            copy_expr(
                &sets.dag,
                id,
                &mut dag,
                &mut std::collections::HashMap::new(),
            )
        }
        _ => {
            let live = policy.live_nodes();
            let pool: Vec<NodeId> = inputs.iter().copied().chain(live.iter().copied()).collect();
            match random_node(&dag, ops, &pool, max_size, rng) {
                Some(node) => dag.add(node),
                None => return Ok(None),
            }
        }
    };
    if heads[to].1.iter().any(|&(id, _)| id == new) {
        return Ok(None);
    }
    let slot = if to == h {
        heads[h].1[j].0 = new;
        j
    } else {
        heads[h].1.remove(j);
        heads[to].1.push((new, 0.0));
        heads[to].1.len() - 1
    };
    let candidate = build_policy(
        &dag,
        (n_obs, false),
        &heads,
        &meta_of(policy),
        policy.form().clone(),
    )?;
    let mut p = candidate.policy().clone();
    let mut refits = vec![(to, Some(slot))];
    if to != h {
        refits.push((h, None));
    }
    for (head, new_term) in refits {
        let Some((intercept, coefficients)) = refit(policy, &candidate, (head, new_term), rows)
        else {
            return Ok(None);
        };
        p.heads[head].intercept = intercept + 0.0;
        p.heads[head].coefficients = coefficients;
    }
    Ok(Some(p.validate()?))
}

/// Head `head` of `candidate` fitted by least squares to `policy`'s scores of that head
/// over `rows`: its intercept and coefficients; `None` when its term `new_term` is nearly
/// collinear with the others ([`collinear`]) or the fit is not finite.
fn refit(
    policy: &ValidPolicy,
    candidate: &ValidPolicy,
    (head, new_term): (usize, Option<usize>),
    rows: &[Vec<f64>],
) -> Option<(f64, Vec<f64>)> {
    let features = &candidate.policy().heads[head].features;
    let mut values = Vec::new();
    let mut scores = Vec::with_capacity(rows.len());
    let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(rows.len()); features.len()];
    for row in rows {
        let s = policy.scores(row)[head];
        eval_row(candidate.dag(), row, &mut values);
        let f: Vec<f64> = features.iter().map(|&i| values[i as usize]).collect();
        if !s.is_finite() || f.iter().any(|v| !v.is_finite()) {
            continue;
        }
        scores.push(s);
        for (c, v) in columns.iter_mut().zip(f) {
            c.push(v);
        }
    }
    let cols: Vec<&[f64]> = columns.iter().map(Vec::as_slice).collect();
    if new_term.is_some_and(|j| collinear(&cols, j)) {
        return None;
    }
    let fit = lstsq(&cols, &scores);
    (fit.intercept.is_finite() && fit.coefficients.iter().all(|c| c.is_finite()))
        .then_some((fit.intercept, fit.coefficients))
}

/// Whether column `j` is constant or nearly a linear combination of the others (R² above
/// `1 − 1/`[`MAX_VIF`], the bound the simplification holds its terms to): its coefficient
/// would cancel against theirs.
fn collinear(cols: &[&[f64]], j: usize) -> bool {
    let y = cols[j];
    let n = y.len().max(1) as f64;
    let m = y.iter().sum::<f64>() / n;
    let ss: f64 = y.iter().map(|v| (v - m) * (v - m)).sum();
    if ss.is_nan() || ss <= 0.0 {
        return true;
    }
    let others: Vec<&[f64]> = cols
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != j)
        .map(|(_, c)| *c)
        .collect();
    let rss = lstsq(&others, y).rss;
    rss * MAX_VIF < ss
}

/// A short CMA-ES run of `policy`'s heads on `episodes`: the best policy seen, its mean
/// return there, the candidates run and whether the run ended at a flat generation.
fn short_refine(
    ev: &Evaluator,
    policy: &ValidPolicy,
    data: &Samples<'_>,
    (episodes, evaluations, race, stop_flat): (Episodes, usize, bool, bool),
    seed: u64,
) -> Result<(ValidPolicy, f64, usize, bool), EfsError> {
    let basis = Whitening::new(policy, data);
    let base = policy.policy();
    let r = search_heads(
        ev,
        (base, &basis),
        episodes,
        (0.1, evaluations, seed, race, stop_flat),
        &mut || true,
    );
    let best = basis
        .parameters(&r.best)
        .and_then(|t| with_parameters(base, &t))?;
    Ok((best, -r.best_value, r.evaluations, r.stop == Stop::Flat))
}

/// Searches the structure of `start` (see the module's documentation) with the operators
/// `ops`, features of at most `max_size` nodes and the evolution's features `sets`, over
/// `data`'s rows, from seed `seed`; `tick` is called once per structure tried.
pub fn search(
    ev: &Evaluator,
    start: &ValidPolicy,
    (data, sets): (&Samples<'_>, &FeatureSets),
    (ops, max_size): (&[Op], u64),
    params: &StructureParams,
    seed: u64,
    tick: &(dyn Fn() + Sync),
) -> Result<StructureSearch, EfsError> {
    let refine = ev.seeds().refine;
    let episodes = Episodes::new(refine.first, params.episodes.min(refine.count));
    let check = ev.seeds().refine_check;
    if episodes.count == 0 || check.count == 0 {
        return Err(EfsError::Param(
            "the structure search needs refinement and check episodes".into(),
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let rows = sample_rows(data);
    let before = ev.mean_return(start, episodes)?;
    let (mut current, mut score) = (start.clone(), before);
    let (mut accepted, mut evaluations) = (0, 1);
    let (mut tried, mut flat) = (0, 0);
    for i in 0..params.structures {
        tick();
        if ev.max_return().is_some_and(|m| score >= m) {
            break;
        }
        tried += 1;
        let Some(candidate) = mutate(&current, (ops, max_size, sets), &rows, &mut rng)? else {
            continue;
        };
        if parameters(candidate.policy()).is_empty() {
            continue;
        }
        let cma_seed = crate::seeds::splitmix(seed ^ (i as u64 + 1));
        let (refined, s, n, ended_flat) = short_refine(
            ev,
            &candidate,
            data,
            (episodes, params.evaluations, params.race, params.stop_flat),
            cma_seed,
        )?;
        evaluations += n;
        flat += usize::from(ended_flat);
        if s > score {
            current = refined;
            score = s;
            accepted += 1;
        }
    }
    if let (true, Some(d)) = (accepted > 0, params.digits) {
        current = printed::print(&current, d).policy;
        score = ev.mean_return(&current, episodes)?;
    }
    let check_before = ev.mean_return(start, check)?;
    let check_after = if accepted > 0 {
        ev.mean_return(&current, check)?
    } else {
        check_before
    };
    Ok(StructureSearch {
        kept: accepted > 0 && check_after > check_before,
        policy: current,
        tried,
        accepted,
        flat,
        evaluations,
        train: (before, score),
        check: (check_before, check_after),
    })
}
