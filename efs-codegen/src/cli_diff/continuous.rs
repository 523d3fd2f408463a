//! `diff` of two continuous policies: how far apart their commands are.
//!
//! Both policies run the same episodes as in the discrete diff (episode i reset with seed
//! `S + i`), each along its own trajectory; at every step the other policy is asked for its
//! command in the state visited, and Δ = OLD's command − NEW's command (per component, in
//! the command's units; both are within the same bounds, so |Δ| is at most the bound
//! width). A step is **within tolerance** when |Δ_k| ≤ T_k in every component k, T_k being
//! `--tolerance` or, by default, [`DEFAULT_TOLERANCE`] of the component's bound width.
//!
//! **The largest differences** are the steps with the largest `size`: the largest |Δ_k| over
//! the components, each in units of its bound width (|Δ| / (high − low) for one component; a
//! component whose bounds are equal adds nothing). Steps with Δ = 0 are never listed; equal
//! sizes are listed by episode, then step.

use std::fmt::Write as _;

use anyhow::{Context as _, Result, bail};
use efs_core::efs::evaluator::{Episodes, Evaluator};
use efs_core::env::rollout::rollout_commands;
use efs_core::env::source::EnvSource;
use efs_core::policy::{Bound, ValidPolicy};
use efs_core::stats::signed_rank;
use rayon::prelude::*;
use serde::Serialize;

use super::{
    DiffArgs, Returns, SignedRankJson, bar, cell, comma_list, fixed, paired_returns, percent,
    rank_key, returns_markdown, signed_rank_json,
};
use crate::round4;

/// The default tolerance, as a share of each component's bound width (high − low).
pub const DEFAULT_TOLERANCE: f64 = 1e-3;

/// The behavioural diff of two continuous policies (`--json`'s `behaviour`).
#[derive(Debug, Clone, Serialize)]
pub struct Behaviour {
    /// Always `continuous` (the discrete diff's `behaviour` has no `actions` field).
    pub actions: &'static str,
    /// The environment.
    pub env: String,
    /// `policies` (both name it) or `--env`.
    pub env_from: &'static str,
    /// Episodes per policy.
    pub episodes: usize,
    /// Seed of episode 0 (episode i: seed + i).
    pub seed: u64,
    /// The environment's step limit.
    pub max_steps: usize,
    /// Observation names (the order of [`Gap::observation`]).
    pub observations: Vec<String>,
    /// The command's components (the policies' action names, the order of every per
    /// component list).
    pub commands: Vec<String>,
    /// The policies' bounds, `[low, high]` per component.
    pub bounds: Vec<[f64; 2]>,
    /// The tolerance per component.
    pub tolerance: Vec<f64>,
    /// Where it comes from: `--tolerance`, or `bound width` ([`DEFAULT_TOLERANCE`] of it).
    pub tolerance_from: &'static str,
    /// Along OLD's trajectories: how far NEW's commands are from OLD's.
    pub on_old: Closeness,
    /// Along NEW's trajectories: how far OLD's commands are from NEW's.
    pub on_new: Closeness,
    /// Pooled over the steps of both.
    pub pooled: Closeness,
    /// 1 − the pooled share within tolerance (what `--max-disagreement` bounds).
    pub disagreement: f64,
    /// The returns, paired by episode.
    pub returns: Returns,
    /// The signed-rank test of the deltas.
    pub signed_rank: SignedRankJson,
    /// The largest differences on OLD's trajectories, largest first, at most `--top`.
    pub largest_on_old: Vec<Gap>,
    /// The largest differences on NEW's trajectories, likewise.
    pub largest_on_new: Vec<Gap>,
}

/// How far apart the commands are along some trajectories.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Closeness {
    /// Steps taken.
    pub steps: usize,
    /// Steps whose |Δ| is within the tolerance in every component.
    pub within: usize,
    /// `within / steps`.
    pub rate: f64,
    /// The mean |Δ| per component.
    pub mean_abs_delta: Vec<f64>,
    /// The largest |Δ| per component.
    pub max_abs_delta: Vec<f64>,
}

/// One step where the commands differ.
#[derive(Debug, Clone, Serialize)]
pub struct Gap {
    /// Whose trajectory: `old` or `new`.
    pub trajectory: &'static str,
    /// The episode (0-based).
    pub episode: usize,
    /// Its reset seed.
    pub seed: u64,
    /// The step (0: the first command after the reset).
    pub step: usize,
    /// OLD's command there.
    pub old_command: Vec<f64>,
    /// NEW's command there.
    pub new_command: Vec<f64>,
    /// OLD's − NEW's, per component.
    pub delta: Vec<f64>,
    /// The ranking key: the largest |Δ_k| / (high_k − low_k).
    pub size: f64,
    /// The observation (in [`Behaviour::observations`]' order).
    pub observation: Vec<f64>,
}

/// The bounds of a continuous policy.
fn bounds(p: &ValidPolicy) -> &[Bound] {
    p.form().bounds().unwrap_or_default()
}

/// `[low, high]`s as text: `[-2, 2], [-1, 1]`.
fn bounds_text(b: &[Bound]) -> String {
    b.iter()
        .map(|b| format!("[{}, {}]", b.low, b.high))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Refuses a continuous policy against a discrete one, different bounds, and `--tolerance`
/// for discrete policies.
pub(super) fn check_forms(a: &DiffArgs, old: &ValidPolicy, new: &ValidPolicy) -> Result<()> {
    let (on, nn) = (a.old.display(), a.new.display());
    let kind = |p: &ValidPolicy| {
        if p.is_continuous() {
            "a continuous policy (commands within bounds)"
        } else {
            "a discrete policy (the argmax of its scores)"
        }
    };
    if old.is_continuous() != new.is_continuous() {
        bail!(
            "{nn}: {}, {on} is {} (diff compares two policies of one kind)",
            kind(new),
            kind(old)
        );
    }
    if old.is_continuous() && bounds(old) != bounds(new) {
        bail!(
            "{nn}: its command bounds are ({}), {on}'s are ({}) (diff compares two policies of \
             one task: the same bounds for the same commands, {})",
            bounds_text(bounds(new)),
            bounds_text(bounds(old)),
            comma_list(&old.policy().actions)
        );
    }
    if !old.is_continuous() && a.tolerance.is_some() {
        bail!(
            "--tolerance is for continuous policies; {on} and {nn} are discrete (their steps \
             agree when they choose the same action)"
        );
    }
    Ok(())
}

/// A difference found inside one episode, before it knows its episode.
#[derive(Debug, Clone)]
struct Candidate {
    step: usize,
    observation: Vec<f64>,
    old: Vec<f64>,
    new: Vec<f64>,
    size: f64,
}

/// One episode of one policy, the other asked at every step.
#[derive(Debug)]
struct EpisodeRun {
    ret: f64,
    len: usize,
    within: usize,
    sum_abs: Vec<f64>,
    max_abs: Vec<f64>,
    /// The episode's largest differences, largest first, at most `--top`.
    top: Vec<Candidate>,
}

/// What every step of every episode needs to know.
struct Setting<'a> {
    source: &'a dyn EnvSource,
    tolerance: &'a [f64],
    widths: Vec<f64>,
    top: usize,
}

/// Runs `drive` for one episode from `seed`, asking `other` at every step; `drive_is_old`
/// says which is OLD (Δ is OLD's command − NEW's either way).
fn episode(
    set: &Setting<'_>,
    (drive, other): (&ValidPolicy, &ValidPolicy),
    drive_is_old: bool,
    seed: u64,
) -> Result<EpisodeRun, efs_core::env::EnvError> {
    struct Scratch {
        step: usize,
        within: usize,
        sum_abs: Vec<f64>,
        max_abs: Vec<f64>,
        top: Vec<Candidate>,
        values: Vec<f64>,
        drive: Vec<f64>,
        other: Vec<f64>,
    }
    let k = drive.n_actions();
    let scratch = std::sync::Mutex::new(Scratch {
        step: 0,
        within: 0,
        sum_abs: vec![0.0; k],
        max_abs: vec![0.0; k],
        top: Vec::new(),
        values: Vec::new(),
        drive: vec![0.0; k],
        other: vec![0.0; k],
    });
    let n_obs = drive.n_obs().max(1);
    // One episode in a batch of one: one observation row per call, in step order.
    let act = |obs: &[f64], commands: &mut [f64]| {
        let mut guard = scratch.lock().unwrap_or_else(|p| p.into_inner());
        let s = &mut *guard;
        for (o, c) in obs.chunks_exact(n_obs).zip(commands.chunks_exact_mut(k)) {
            drive.commands_into(o, &mut s.values, &mut s.drive);
            other.commands_into(o, &mut s.values, &mut s.other);
            c.copy_from_slice(&s.drive);
            let (old, new) = if drive_is_old {
                (&s.drive, &s.other)
            } else {
                (&s.other, &s.drive)
            };
            let (mut within, mut size) = (true, 0.0f64);
            for j in 0..k {
                let d = (old[j] - new[j]).abs();
                s.sum_abs[j] += d;
                s.max_abs[j] = s.max_abs[j].max(d);
                within &= d <= set.tolerance[j];
                if set.widths[j] > 0.0 {
                    size = size.max(d / set.widths[j]);
                }
            }
            s.within += usize::from(within);
            let differs = old.iter().zip(new.iter()).any(|(x, y)| x != y);
            // The first place with a smaller key: equal keys keep the earlier step first.
            let at = s
                .top
                .iter()
                .position(|c| rank_key(c.size) < rank_key(size))
                .unwrap_or(s.top.len());
            if differs && at < set.top {
                let c = Candidate {
                    step: s.step,
                    observation: o.to_vec(),
                    old: old.clone(),
                    new: new.clone(),
                    size,
                };
                s.top.insert(at, c);
                s.top.truncate(set.top);
            }
            s.step += 1;
        }
    };
    let r = rollout_commands(set.source, &act, 1, seed, 1)?;
    let (ret, len) = (r.returns[0], r.lengths[0]);
    let s = scratch.into_inner().unwrap_or_else(|p| p.into_inner());
    Ok(EpisodeRun {
        ret,
        len,
        within: s.within,
        sum_abs: s.sum_abs,
        max_abs: s.max_abs,
        top: s.top,
    })
}

/// The closeness of the commands over `runs`.
fn closeness(runs: &[&EpisodeRun], k: usize) -> Closeness {
    let steps: usize = runs.iter().map(|r| r.len).sum();
    let within: usize = runs.iter().map(|r| r.within).sum();
    let mut sum = vec![0.0; k];
    let mut max = vec![0.0f64; k];
    for r in runs {
        for j in 0..k {
            sum[j] += r.sum_abs[j];
            max[j] = max[j].max(r.max_abs[j]);
        }
    }
    Closeness {
        steps,
        within,
        rate: within as f64 / steps as f64,
        mean_abs_delta: sum.iter().map(|s| s / steps as f64).collect(),
        max_abs_delta: max,
    }
}

/// The largest differences of `runs` (one trajectory kind), largest first, at most `top`.
fn largest(runs: &[EpisodeRun], on_old: bool, first: u64, top: usize) -> Vec<Gap> {
    let mut list = Vec::new();
    for (i, r) in runs.iter().enumerate() {
        for c in &r.top {
            list.push(Gap {
                trajectory: if on_old { "old" } else { "new" },
                episode: i,
                seed: first.wrapping_add(i as u64),
                step: c.step,
                old_command: c.old.clone(),
                new_command: c.new.clone(),
                delta: c.old.iter().zip(&c.new).map(|(o, n)| o - n).collect(),
                size: c.size,
                observation: c.observation.clone(),
            });
        }
    }
    // Stable: equal sizes stay in (episode, step) order. Each episode kept its own `top`
    // largest, so these are the largest of all.
    list.sort_by(|x, y| rank_key(y.size).total_cmp(&rank_key(x.size)));
    list.truncate(top);
    list
}

/// The behavioural diff of the continuous policies `old` and `new` in `ev`'s environment
/// (checked by the caller: continuous actions, the policies' names).
pub(super) fn behaviour(
    a: &DiffArgs,
    (old, new): (&ValidPolicy, &ValidPolicy),
    ev: &Evaluator,
    episodes: Episodes,
    env_from: &'static str,
) -> Result<Behaviour> {
    let b = bounds(old);
    let k = b.len();
    let widths: Vec<f64> = b.iter().map(|b| b.high - b.low).collect();
    let (tolerance, tolerance_from) = match a.tolerance {
        Some(t) => (vec![t; k], "--tolerance"),
        None => (
            widths.iter().map(|w| DEFAULT_TOLERANCE * w).collect(),
            "bound width",
        ),
    };
    let set = Setting {
        source: ev.source(),
        tolerance: &tolerance,
        widths,
        top: a.top,
    };
    let n = episodes.count;
    let pb = bar(2 * n as u64, "episodes");
    if a.json {
        pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    // Jobs 0..n: OLD's trajectories; n..2n: NEW's; collected in job order.
    let runs: Vec<_> = (0..2 * n)
        .into_par_iter()
        .map(|j| {
            let pair = if j < n { (old, new) } else { (new, old) };
            let seed = episodes.first.wrapping_add((j % n) as u64);
            let r = episode(&set, pair, j < n, seed);
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    let mut done = Vec::with_capacity(2 * n);
    for (j, r) in runs.into_iter().enumerate() {
        let path = if j < n { &a.old } else { &a.new };
        let seed = episodes.first.wrapping_add((j % n) as u64);
        done.push(r.with_context(|| {
            format!(
                "{}: episode {} (seed {seed}) failed in {}",
                path.display(),
                j % n,
                ev.id()
            )
        })?);
    }
    let (on_old, on_new) = done.split_at(n);
    let (co, cn) = (
        closeness(&on_old.iter().collect::<Vec<_>>(), k),
        closeness(&on_new.iter().collect::<Vec<_>>(), k),
    );
    let pooled = closeness(&done.iter().collect::<Vec<_>>(), k);
    let returns = paired_returns(
        on_old.iter().map(|r| r.ret).collect(),
        on_new.iter().map(|r| r.ret).collect(),
    );
    let test = signed_rank(&returns.delta).context("the paired test of the returns")?;
    Ok(Behaviour {
        actions: "continuous",
        env: ev.id().to_owned(),
        env_from,
        episodes: n,
        seed: episodes.first,
        max_steps: ev.max_steps(),
        observations: old.policy().observations.clone(),
        commands: old.policy().actions.clone(),
        bounds: b.iter().map(|b| [b.low, b.high]).collect(),
        tolerance,
        tolerance_from,
        on_old: co,
        on_new: cn,
        disagreement: 1.0 - pooled.rate,
        pooled,
        returns,
        signed_rank: signed_rank_json(&test),
        largest_on_old: largest(on_old, true, episodes.first, a.top),
        largest_on_new: largest(on_new, false, episodes.first, a.top),
    })
}

/// The report's first behaviour paragraph.
pub(super) fn headline(s: &mut String, b: &Behaviour) {
    let p = &b.pooled;
    let largest = p.max_abs_delta.iter().copied().fold(0.0f64, f64::max);
    let _ = writeln!(
        s,
        "\n**Behaviour** on {}, {} episodes ({}): the commands are within tolerance on **{}** \
         of the steps (outside: {}; largest |Δ| {}); mean return {} → {} (mean change {}, \
         signed-rank p = {}).",
        b.env,
        b.episodes,
        Episodes::new(b.seed, b.episodes),
        percent(p.within, p.steps),
        percent(p.steps - p.within, p.steps),
        round4(largest),
        fixed(b.returns.old_mean, 2),
        fixed(b.returns.new_mean, 2),
        super::signed(b.returns.mean_delta, 2),
        super::p_text(b.signed_rank.p_value)
    );
}

/// The `### Behaviour` section of continuous policies.
pub(super) fn markdown(s: &mut String, b: &Behaviour) {
    let commands: Vec<String> = b
        .commands
        .iter()
        .zip(&b.bounds)
        .zip(&b.tolerance)
        .map(|((c, [lo, hi]), t)| format!("`{}` in [{lo}, {hi}], tolerance {t}", cell(c)))
        .collect();
    let _ = writeln!(
        s,
        "\n### Behaviour\n\n{}: {} steps at most, {} episodes, {} (episode i reset with seed {} + \
         i; the environment from {}). Continuous commands: {} ({}). Δ = OLD's command − NEW's \
         in the state visited.\n",
        b.env,
        b.max_steps,
        b.episodes,
        Episodes::new(b.seed, b.episodes),
        b.seed,
        if b.env_from == "--env" {
            "--env"
        } else {
            "the policies"
        },
        commands.join("; "),
        if b.tolerance_from == "--tolerance" {
            "--tolerance".to_owned()
        } else {
            format!("{DEFAULT_TOLERANCE} of the bound width")
        }
    );
    let mut header = String::from("| trajectories | steps | within tolerance | share |");
    let mut rule = String::from("|---|---:|---:|---:|");
    for c in &b.commands {
        let _ = write!(header, " mean \\|Δ {0}\\| | max \\|Δ {0}\\| |", cell(c));
        rule.push_str("---:|---:|");
    }
    let _ = writeln!(s, "{header}\n{rule}");
    for (label, c) in [
        ("OLD's", &b.on_old),
        ("NEW's", &b.on_new),
        ("pooled", &b.pooled),
    ] {
        let _ = write!(
            s,
            "| {label} | {} | {} | {} |",
            c.steps,
            c.within,
            percent(c.within, c.steps)
        );
        for (m, x) in c.mean_abs_delta.iter().zip(&c.max_abs_delta) {
            let _ = write!(s, " {} | {} |", round4(*m), round4(*x));
        }
        s.push('\n');
    }
    returns_markdown(s, &b.returns, &b.signed_rank, b.episodes, b.seed);
    let _ = writeln!(
        s,
        "\n#### Largest differences\n\nRanked by the largest |Δ| of a component, in units of \
         its bound width."
    );
    for (title, list, other) in [
        ("On OLD's trajectories", &b.largest_on_old, "NEW"),
        ("On NEW's trajectories", &b.largest_on_new, "OLD"),
    ] {
        gaps_markdown(s, b, title, list, other);
    }
}

/// One direction's largest differences as a table.
fn gaps_markdown(s: &mut String, b: &Behaviour, title: &str, list: &[Gap], other: &str) {
    if list.is_empty() {
        let _ = writeln!(s, "\n{title}: {other}'s command is the same at every step.");
        return;
    }
    let _ = writeln!(s, "\n{title}:\n");
    let mut header = String::from("| # | episode (seed) | step |");
    let mut rule = String::from("|---:|---|---:|");
    for c in &b.commands {
        let c = cell(c);
        let _ = write!(header, " OLD {c} | NEW {c} | Δ {c} |");
        rule.push_str("---:|---:|---:|");
    }
    for name in &b.observations {
        let _ = write!(header, " {} |", cell(name));
        rule.push_str("---:|");
    }
    let _ = writeln!(s, "{header}\n{rule}");
    for (k, g) in list.iter().enumerate() {
        let _ = write!(s, "| {} | {} ({}) | {} |", k + 1, g.episode, g.seed, g.step);
        for j in 0..g.delta.len() {
            let _ = write!(
                s,
                " {} | {} | {} |",
                round4(g.old_command[j]),
                round4(g.new_command[j]),
                round4(g.delta[j])
            );
        }
        for v in &g.observation {
            let _ = write!(s, " {} |", round4(*v));
        }
        s.push('\n');
    }
}
