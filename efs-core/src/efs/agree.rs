//! How often another controller (the printed formula, the binary32 controller) takes a
//! policy's action, counted at every step of the policy's own trajectories: what `derive`
//! reports on the held-out episodes and what the front's pick checks on the pick episodes.

use std::sync::Mutex;

use super::EfsError;
use super::evaluator::{Episodes, Evaluator};
use crate::ops::argmax;
use crate::policy::ValidPolicy;

/// The agreement `Derived::printed` must reach on the held-out steps: 99.9 %.
pub const PRINTED_TARGET: f64 = 0.999;

/// The agreement `Derived::binary32_held_out` must reach: every step.
pub const BINARY32_TARGET: f64 = 1.0;

/// How often another controller takes a reference policy's action, counted at every step
/// of the reference's own trajectories ([`agreements`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Agreement {
    /// The episodes.
    pub episodes: Episodes,
    /// Steps compared: every step of the reference's trajectories on them.
    pub steps: usize,
    /// Of those, the steps at which the other controller chooses another action.
    pub differing: usize,
    /// The smallest score margin of the reference over those steps: its best score minus
    /// its second-best (binary64), how close it came to a tie. `None` without steps, with a
    /// single action, or when no step had a finite margin. `None` for continuous policies.
    pub min_margin: Option<f64>,
    /// For continuous policies: the largest |Δa| over those steps and the action
    /// dimensions, the other controller's command minus the reference's (`None` for
    /// discrete policies and without steps). A NaN command counts as infinitely far.
    pub max_deviation: Option<f64>,
}

impl Agreement {
    /// No step compared yet, on `episodes`.
    fn none(episodes: Episodes) -> Agreement {
        Agreement {
            episodes,
            steps: 0,
            differing: 0,
            min_margin: None,
            max_deviation: None,
        }
    }

    /// The fraction of the compared steps at which the actions agree (1 without steps).
    pub fn rate(&self) -> f64 {
        if self.steps == 0 {
            1.0
        } else {
            (self.steps - self.differing) as f64 / self.steps as f64
        }
    }

    /// Whether the agreement reaches `target` (a fraction: [`PRINTED_TARGET`],
    /// [`BINARY32_TARGET`]); counted exactly, so 1.0 means every step.
    pub fn meets(&self, target: f64) -> bool {
        // `steps − differing >= target·steps`, without the rounding of a division.
        (self.steps - self.differing) as f64 >= target * self.steps as f64
    }
}

/// The reference policy's score margin at one step: its best score minus its second-best
/// (NaN scores left out), when finite.
fn margin(scores: &[f64], best: usize) -> Option<f64> {
    let second = scores
        .iter()
        .enumerate()
        .filter(|&(i, s)| i != best && !s.is_nan())
        .map(|(_, &s)| s)
        .reduce(f64::max)?;
    let m = scores[best] - second;
    m.is_finite().then_some(m)
}

/// A controller: the action it takes in a state.
pub type Actor<'a> = &'a (dyn Fn(&[f64]) -> usize + Sync);

/// Runs `reference` (binary64) on `episodes` and, at every step of its own trajectories,
/// asks each of `others` for its action in the same state: one [`Agreement`] per other
/// controller, in order, from one pass. Episodes run in parallel and are collected in
/// order, so the result does not depend on the thread count.
pub fn agreements(
    ev: &Evaluator,
    reference: &ValidPolicy,
    others: &[Actor<'_>],
    episodes: Episodes,
) -> Result<Vec<Agreement>, EfsError> {
    // Per episode: the steps each other controller differs at, and the smallest margin.
    type EpisodeCount = (Vec<usize>, Option<f64>);
    let counts: Vec<Mutex<EpisodeCount>> = (0..episodes.count)
        .map(|_| Mutex::new((vec![0usize; others.len()], None)))
        .collect();
    let dim = ev.spec().obs_dim();
    // The reference's action drives every episode.
    let act = |index: &[usize], obs: &[f64], actions: &mut [usize]| {
        let mut values = Vec::new();
        let mut scores = vec![0.0; reference.n_actions()];
        for ((&e, o), action) in index
            .iter()
            .zip(obs.chunks_exact(dim.max(1)))
            .zip(actions.iter_mut())
        {
            reference.scores_into(o, &mut values, &mut scores);
            let a = argmax(&scores);
            let mut c = counts[e].lock().unwrap_or_else(|p| p.into_inner());
            if let Some(m) = margin(&scores, a) {
                c.1 = Some(c.1.map_or(m, |old: f64| old.min(m)));
            }
            for (count, other) in c.0.iter_mut().zip(others) {
                if other(o) != a {
                    *count += 1;
                }
            }
            *action = a;
        }
    };
    let rollout = ev
        .rollout_indexed(&act, episodes)
        .map_err(|e| EfsError::Data(format!("comparing controllers failed: {e}")))?;
    let per_episode = rollout.lengths.iter().zip(counts).map(|(&len, c)| {
        let (differing, m) = c.into_inner().unwrap_or_else(|p| p.into_inner());
        (len, differing, m)
    });
    let mut out = vec![Agreement::none(episodes); others.len()];
    for (len, differing, m) in per_episode {
        for (a, d) in out.iter_mut().zip(differing) {
            a.steps += len;
            a.differing += d;
            if let Some(m) = m {
                a.min_margin = Some(a.min_margin.map_or(m, |old| old.min(m)));
            }
        }
    }
    Ok(out)
}

/// A step of two continuous controllers agrees when every command is within this fraction
/// of its bounds' width (`high − low`) of the reference's: 10⁻³, a thousandth of the
/// actuator's range.
pub const COMMAND_TOLERANCE: f64 = 1e-3;

/// A continuous controller: its commands in a state (one per action dimension).
pub type CommandActor<'a> = &'a (dyn Fn(&[f64], &mut [f64]) + Sync);

/// [`agreements`] for a continuous reference policy: at every step of its own trajectories
/// on `episodes`, each of `others` gives its commands in the same state, and a step
/// differs when a command is farther than [`COMMAND_TOLERANCE`] of the bounds' width from
/// the reference's ([`Agreement::max_deviation`] is the largest distance). Episodes run in
/// parallel and are collected in order.
pub fn command_agreements(
    ev: &Evaluator,
    reference: &ValidPolicy,
    others: &[CommandActor<'_>],
    episodes: Episodes,
) -> Result<Vec<Agreement>, EfsError> {
    let bounds = reference
        .form()
        .bounds()
        .ok_or_else(|| EfsError::Param("command agreements need a continuous policy".into()))?
        .to_vec();
    let tolerance: Vec<f64> = bounds
        .iter()
        .map(|b| COMMAND_TOLERANCE * (b.high - b.low))
        .collect();
    // Per episode: the steps each other controller differs at, and its largest |Δa|.
    type EpisodeCount = (Vec<usize>, Vec<f64>);
    let counts: Vec<Mutex<EpisodeCount>> = (0..episodes.count)
        .map(|_| Mutex::new((vec![0usize; others.len()], vec![0.0; others.len()])))
        .collect();
    let (dim, width) = (ev.spec().obs_dim().max(1), reference.n_actions().max(1));
    let act = |index: &[usize], obs: &[f64], commands: &mut [f64]| {
        let mut values = Vec::new();
        let mut theirs = vec![0.0; width];
        for ((&e, o), mine) in index
            .iter()
            .zip(obs.chunks_exact(dim))
            .zip(commands.chunks_exact_mut(width))
        {
            reference.commands_into(o, &mut values, mine);
            let mut c = counts[e].lock().unwrap_or_else(|p| p.into_inner());
            let (differing, deviation) = &mut *c;
            for ((count, dev), other) in differing.iter_mut().zip(deviation.iter_mut()).zip(others)
            {
                other(o, &mut theirs);
                let mut far = false;
                for ((&a, &b), &tol) in mine.iter().zip(&theirs).zip(&tolerance) {
                    let d = (a - b).abs();
                    let d = if d.is_nan() { f64::INFINITY } else { d };
                    *dev = dev.max(d);
                    far |= d > tol;
                }
                *count += usize::from(far);
            }
        }
    };
    let rollout = ev
        .rollout_commands_indexed(&act, episodes)
        .map_err(|e| EfsError::Data(format!("comparing controllers failed: {e}")))?;
    let mut out = vec![Agreement::none(episodes); others.len()];
    for (&len, c) in rollout.lengths.iter().zip(counts) {
        let (differing, deviation) = c.into_inner().unwrap_or_else(|p| p.into_inner());
        for ((a, d), dev) in out.iter_mut().zip(differing).zip(deviation) {
            a.steps += len;
            a.differing += d;
            if len > 0 {
                a.max_deviation = Some(a.max_deviation.map_or(dev, |old| old.max(dev)));
            }
        }
    }
    Ok(out)
}
