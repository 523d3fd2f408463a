//! `efs-codegen diff OLD.json NEW.json`: what changed between two policies, in structure and
//! in behaviour, as a pull-request comment (Markdown) or for machines (`--json`).
//!
//! **Structure**, per action: the features kept, removed and added, matched by the formula
//! text `show` prints ([`ValidPolicy::factor`]; a formula that occurs twice in a head is
//! matched occurrence by occurrence), the coefficient and intercept changes, the operator set,
//! and size and depth per head and in total (`show`'s numbers: a head's size is the sum of its
//! features' tree sizes, its depth their largest depth).
//!
//! **Behaviour**, when there is an environment (`--env`, else the policies' own when both name
//! the same one): both policies run the same episodes, episode i reset with seed `S + i`, in
//! the evaluation protocol's environment (`env rollout`'s: CartPole to 1001 steps, the
//! Industrial Benchmark's return Σ −cost/100). Along each policy's own trajectory, every step
//! also asks the other policy, so the **agreement** is the fraction of the steps a policy
//! takes where the other would choose the same action; both directions and the pooled rate
//! (agreeing steps over all steps of both) are reported. The returns are paired by episode
//! (NEW − OLD) and tested with the Wilcoxon signed-rank test
//! ([`efs_core::stats::signed_rank`]).
//!
//! **The largest disagreements**: a step of policy P's trajectory where P takes action `a`
//! and the other policy Q would take `b ≠ a` has the size `Q(b) − Q(a)` in Q's scores (its
//! `margin`: how much more the disagreeing policy scores its own choice than the action
//! taken, ≥ 0; a NaN margin ranks as infinite); `own_margin` is `P(a) − P(b)`. The `--top`
//! largest are listed per direction (on OLD's trajectories, ranked in NEW's scores; on NEW's,
//! in OLD's), so each list compares margins of one policy: two policies' scores need not
//! share a scale. Equal margins are listed by episode, then step.
//!
//! **Continuous policies** (both [`Form::Continuous`](efs_core::policy::Form) with the same
//! bounds, in an environment with continuous actions) are compared by their commands
//! instead: along each policy's own trajectories, Δ = OLD's command − NEW's command in the
//! state visited, its mean and largest |Δ| per command component, the share of the steps
//! whose |Δ| is within `--tolerance` in every component, the paired returns as above, and
//! the steps with the largest |Δ| ([`continuous`]).
//!
//! Episodes run in parallel and are collected in order, so the report does not depend on
//! the number of threads.

mod continuous;

use std::collections::{BTreeMap, VecDeque};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, anyhow, bail};
use clap::Args;
use efs_core::efs::evaluator::{EVALUATION_SEED, Episodes, Evaluator, SeedPlan};
use efs_core::ops::argmax;
use efs_core::policy::ValidPolicy;
use efs_core::stats::{ALPHA, SignedRank, signed_rank};
use rayon::prelude::*;
use serde::Serialize;

use crate::cli_teach::{bar, protocol_options};
use crate::round4;

/// Arguments of `diff`.
#[derive(Debug, Args)]
pub struct DiffArgs {
    /// The old policy (JSON).
    pub old: PathBuf,
    /// The new policy (JSON).
    pub new: PathBuf,
    /// The environment both policies run in (default: the policies' own, when both name
    /// the same one; with none, the diff is structural only and says so).
    #[arg(long)]
    pub env: Option<String>,
    /// Episodes each policy runs (the same episodes for both).
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Seed of episode 0: episode i is reset with seed S + i. The default, 0, gives the
    /// evaluation episodes `derive` reports its return on.
    #[arg(long, default_value_t = EVALUATION_SEED)]
    pub seed: u64,
    /// How many of the largest disagreements to show.
    #[arg(long, default_value_t = 5)]
    pub top: usize,
    /// Exit with status 1, after printing the report, when the policies disagree on more
    /// than this fraction of the steps (1 − the pooled agreement; for continuous policies,
    /// the steps outside --tolerance); a fraction in [0, 1], e.g. 0.05. Needs an
    /// environment.
    #[arg(long, value_name = "X", value_parser = parse_fraction)]
    pub max_disagreement: Option<f64>,
    /// Continuous policies only: a step's commands agree when |OLD's − NEW's| is at most T
    /// in every component (an absolute amount, in the command's units). Default: 1e-3 of
    /// each component's bound width, high − low (0.004 on pendulum, 0.002 on
    /// mountaincar-continuous).
    #[arg(long, value_name = "T", value_parser = parse_tolerance)]
    pub tolerance: Option<f64>,
    /// Print one JSON object instead of Markdown (the fields are documented in
    /// `efs-codegen/src/cli_diff.rs`).
    #[arg(long)]
    pub json: bool,
    /// The options of a `gym:ID` environment (default: the way the policies' own was made,
    /// from OLD's provenance; its imports must be named again).
    #[command(flatten)]
    pub gym: crate::cli_gym::GymArgs,
}

/// `--max-disagreement`: a finite fraction in [0, 1].
fn parse_fraction(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(x) if (0.0..=1.0).contains(&x) => Ok(x),
        _ => Err(format!(
            "expected a fraction of the steps between 0 and 1 (e.g. 0.05 for 5 %), got `{text}`"
        )),
    }
}

/// `--tolerance`: a finite amount, at least 0.
fn parse_tolerance(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!(
            "expected a finite command difference of at least 0 (e.g. 0.01), got `{text}`"
        )),
    }
}

/// The whole report: what `--json` prints (field names are stable).
#[derive(Debug, Clone, Serialize)]
pub struct Diff {
    /// Always `efs-codegen-diff`.
    pub format: &'static str,
    /// This layout's version, 1.
    pub format_version: u32,
    /// The old policy.
    pub old: Side,
    /// The new policy.
    pub new: Side,
    /// The structural diff.
    pub structure: Structure,
    /// The behavioural diff ([`Behaviour`], or for continuous policies
    /// [`continuous::Behaviour`], whose `actions` is `continuous`); `null` when no
    /// environment is known.
    pub behaviour: Option<Behaviours>,
    /// Why there is no behavioural diff (`null` when there is one).
    pub structural_only: Option<String>,
    /// `--max-disagreement`, or `null`.
    pub max_disagreement: Option<f64>,
    /// Whether the disagreement is at most `--max-disagreement` (`null` without it).
    pub passed: Option<bool>,
}

/// One of the two policies.
#[derive(Debug, Clone, Serialize)]
pub struct Side {
    /// The file, as given.
    pub path: String,
    /// The policy's SHA-256 digest (as `show` prints it).
    pub digest: String,
    /// The environment the policy names.
    pub env: String,
    /// Its size over all heads (the depth: the largest of a feature).
    pub total: Size,
    /// Its operator set, in file order.
    pub operators: Vec<String>,
}

/// How large a head, or a whole policy, is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Size {
    /// The number of features (terms).
    pub terms: usize,
    /// The sum of the features' tree sizes (`show`'s "total feature size").
    pub size: u64,
    /// The largest depth of a feature (0 with no features).
    pub depth: u32,
}

/// The structural diff.
#[derive(Debug, Clone, Serialize)]
pub struct Structure {
    /// Operators in NEW's set and not in OLD's, in NEW's order.
    pub operators_added: Vec<String>,
    /// Operators in OLD's set and not in NEW's, in OLD's order.
    pub operators_removed: Vec<String>,
    /// DAG nodes in use (OLD, NEW).
    pub live_nodes: [usize; 2],
    /// Features kept, removed and added over all actions.
    pub kept: usize,
    /// See [`Structure::kept`].
    pub removed: usize,
    /// See [`Structure::kept`].
    pub added: usize,
    /// Kept features whose coefficient changed (by any amount) over all actions.
    pub coefficients_changed: usize,
    /// Actions whose intercept changed.
    pub intercepts_changed: usize,
    /// One entry per action, in action order.
    pub actions: Vec<ActionDiff>,
}

/// One action's head, OLD against NEW.
#[derive(Debug, Clone, Serialize)]
pub struct ActionDiff {
    /// The action's name.
    pub action: String,
    /// OLD's intercept.
    pub old_intercept: f64,
    /// NEW's intercept.
    pub new_intercept: f64,
    /// OLD's head size.
    pub old: Size,
    /// NEW's head size.
    pub new: Size,
    /// Features in both heads (same formula), in OLD's order.
    pub kept: Vec<Kept>,
    /// Features of OLD's head only, in OLD's order.
    pub removed: Vec<Feature>,
    /// Features of NEW's head only, in NEW's order.
    pub added: Vec<Feature>,
}

/// A feature both heads have.
#[derive(Debug, Clone, Serialize)]
pub struct Kept {
    /// The formula, as `show` prints it.
    pub formula: String,
    /// Its tree size.
    pub size: u64,
    /// Its depth.
    pub depth: u32,
    /// OLD's coefficient.
    pub old_coefficient: f64,
    /// NEW's coefficient.
    pub new_coefficient: f64,
}

/// A feature one head has.
#[derive(Debug, Clone, Serialize)]
pub struct Feature {
    /// The formula, as `show` prints it.
    pub formula: String,
    /// Its tree size.
    pub size: u64,
    /// Its depth.
    pub depth: u32,
    /// Its coefficient.
    pub coefficient: f64,
}

/// The behavioural diff of discrete or of continuous policies (serialised as the one it is).
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum Behaviours {
    /// Discrete policies: agreement of the actions.
    Discrete(Box<Behaviour>),
    /// Continuous policies: differences of the commands.
    Continuous(Box<continuous::Behaviour>),
}

impl Behaviours {
    /// The share of the steps the gate counts as disagreeing.
    fn disagreement(&self) -> f64 {
        match self {
            Behaviours::Discrete(b) => b.disagreement,
            Behaviours::Continuous(b) => b.disagreement,
        }
    }

    /// The disagreeing steps and all steps, pooled.
    fn disagreeing(&self) -> (usize, usize) {
        match self {
            Behaviours::Discrete(b) => (b.pooled.steps - b.pooled.agreeing, b.pooled.steps),
            Behaviours::Continuous(b) => (b.pooled.steps - b.pooled.within, b.pooled.steps),
        }
    }
}

/// The behavioural diff of discrete policies.
#[derive(Debug, Clone, Serialize)]
pub struct Behaviour {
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
    /// Observation names (the order of [`Disagreement::observation`]).
    pub observations: Vec<String>,
    /// Along OLD's trajectories: how often NEW would act the same.
    pub on_old: Agreement,
    /// Along NEW's trajectories: how often OLD would act the same.
    pub on_new: Agreement,
    /// Pooled: agreeing steps of both over all steps of both.
    pub pooled: Agreement,
    /// 1 − the pooled agreement (what `--max-disagreement` bounds).
    pub disagreement: f64,
    /// The returns, paired by episode.
    pub returns: Returns,
    /// The signed-rank test of the deltas.
    pub signed_rank: SignedRankJson,
    /// The largest disagreements on OLD's trajectories (NEW's margins), largest first, at
    /// most `--top`.
    pub largest_on_old: Vec<Disagreement>,
    /// The largest disagreements on NEW's trajectories (OLD's margins), likewise.
    pub largest_on_new: Vec<Disagreement>,
}

/// Agreement along some trajectories.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Agreement {
    /// Steps taken.
    pub steps: usize,
    /// Steps where the other policy would choose the same action.
    pub agreeing: usize,
    /// `agreeing / steps`.
    pub rate: f64,
}

impl Agreement {
    fn new(steps: usize, agreeing: usize) -> Agreement {
        Agreement {
            steps,
            agreeing,
            rate: agreeing as f64 / steps as f64,
        }
    }
}

/// Per-episode returns.
#[derive(Debug, Clone, Serialize)]
pub struct Returns {
    /// OLD's return of each episode.
    pub old: Vec<f64>,
    /// NEW's return of each episode.
    pub new: Vec<f64>,
    /// NEW − OLD per episode.
    pub delta: Vec<f64>,
    /// OLD's mean return.
    pub old_mean: f64,
    /// NEW's mean return.
    pub new_mean: f64,
    /// The mean of the deltas.
    pub mean_delta: f64,
    /// Episodes where NEW's return is higher.
    pub better: usize,
    /// Episodes where NEW's return is lower.
    pub worse: usize,
    /// Episodes with equal returns.
    pub equal: usize,
}

/// [`SignedRank`] with stable field names.
#[derive(Debug, Clone, Serialize)]
pub struct SignedRankJson {
    /// Non-zero deltas (the ones ranked).
    pub n: usize,
    /// Zero deltas (dropped).
    pub zeros: usize,
    /// Sum of the ranks of the positive deltas (NEW better).
    pub w_plus: f64,
    /// Sum of the ranks of the negative deltas.
    pub w_minus: f64,
    /// Standardised `w_plus`: positive when NEW tends to score higher.
    pub z: f64,
    /// Two-sided p-value.
    pub p_value: f64,
    /// Whether the p-value is exact (else the normal approximation).
    pub exact: bool,
}

/// One step where the policies disagree.
#[derive(Debug, Clone, Serialize)]
pub struct Disagreement {
    /// Whose trajectory: `old` or `new`.
    pub trajectory: &'static str,
    /// The episode (0-based).
    pub episode: usize,
    /// Its reset seed.
    pub seed: u64,
    /// The step (0: the first action after the reset).
    pub step: usize,
    /// OLD's action there (name).
    pub old_action: String,
    /// NEW's action there (name).
    pub new_action: String,
    /// The disagreeing policy's score of its choice minus its score of the action taken.
    pub margin: f64,
    /// The trajectory's policy's score of its action minus its score of the other's choice.
    pub own_margin: f64,
    /// The observation (in [`Behaviour::observations`]' order).
    pub observation: Vec<f64>,
}

/// Runs `diff`: prints the report; an error after printing it when the disagreement is
/// above `--max-disagreement`.
pub fn run(a: &DiffArgs) -> Result<()> {
    let old = efs_core::dataset::load_policy(&a.old)?;
    let new = efs_core::dataset::load_policy(&a.new)?;
    let (po, pn) = (old.policy(), new.policy());
    let (old_name, new_name) = (a.old.display().to_string(), a.new.display().to_string());
    continuous::check_forms(a, &old, &new)?;
    if po.observations != pn.observations {
        bail!(
            "{new_name}: it observes ({}), {old_name} observes ({}) (diff compares two policies \
             of one task: the same observations in the same order)",
            comma_list(&pn.observations),
            comma_list(&po.observations)
        );
    }
    if po.actions != pn.actions {
        bail!(
            "{new_name}: its actions are ({}), {old_name}'s are ({}) (diff compares two policies \
             of one task: the same actions in the same order)",
            comma_list(&pn.actions),
            comma_list(&po.actions)
        );
    }
    if a.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let env = match &a.env {
        Some(e) => {
            if !crate::cli_gym::is_gym(e) && !efs_core::env::ENV_IDS.contains(&e.as_str()) {
                return Err(efs_core::env::EnvError::UnknownEnv(e.clone()).into());
            }
            Ok((e.clone(), "--env"))
        }
        None if po.env != pn.env => Err(format!(
            "the policies name different environments (`{}`, `{}`)",
            po.env, pn.env
        )),
        None if !efs_core::env::ENV_IDS.contains(&po.env.as_str())
            && !crate::cli_gym::is_gym(&po.env) =>
        {
            Err(format!(
                "the policies' environment `{}` is not one diff can run",
                po.env
            ))
        }
        None => Ok((po.env.clone(), "policies")),
    };
    let env = env.map_err(|why| {
        format!(
            "{why} (known: {}, gym:ID; give --env to compare behaviour)",
            efs_core::env::ENV_IDS.join(", ")
        )
    });
    if let (Err(why), Some(_)) = (&env, a.max_disagreement) {
        bail!("--max-disagreement needs the behavioural diff, and there is none: {why}");
    }
    let structure = structure(&old, &new);
    let behaviour = match &env {
        Ok((id, from)) => Some(behaviour(a, &old, &new, id, from)?),
        Err(_) => None,
    };
    let passed = match (&behaviour, a.max_disagreement) {
        (Some(b), Some(x)) => Some(b.disagreement() <= x),
        _ => None,
    };
    let diff = Diff {
        format: "efs-codegen-diff",
        format_version: 1,
        old: side(&a.old, &old),
        new: side(&a.new, &new),
        structure,
        behaviour,
        structural_only: env.err(),
        max_disagreement: a.max_disagreement,
        passed,
    };
    if a.json {
        let v = serde_json::to_value(&diff).context("serialising the report")?;
        out!("{}", efs_core::json::to_pretty_string(&v));
    } else {
        out!("{}", markdown(&diff));
    }
    if let (Some(false), Some(b), Some(x)) = (diff.passed, &diff.behaviour, a.max_disagreement) {
        bail!(
            "{new_name}: disagrees with {old_name} on {} of the steps, more than \
             --max-disagreement {x} allows (see the report above)",
            {
                let (k, n) = b.disagreeing();
                percent(k, n)
            },
        );
    }
    Ok(())
}

/// Names joined by `, `.
fn comma_list(names: &[String]) -> String {
    names.join(", ")
}

fn side(path: &Path, p: &ValidPolicy) -> Side {
    let heads: Vec<Size> = (0..p.n_actions()).map(|a| head_size(p, a)).collect();
    Side {
        path: path.display().to_string(),
        digest: p.digest(),
        env: p.policy().env.clone(),
        total: Size {
            terms: heads.iter().map(|h| h.terms).sum(),
            size: heads.iter().map(|h| h.size).sum(),
            depth: heads.iter().map(|h| h.depth).max().unwrap_or(0),
        },
        operators: p
            .policy()
            .operators
            .iter()
            .map(|o| o.name().to_owned())
            .collect(),
    }
}

fn head_size(p: &ValidPolicy, action: usize) -> Size {
    let head = &p.heads()[action];
    Size {
        terms: head.len(),
        size: head.iter().map(|&(id, _)| p.dag().size(id)).sum(),
        depth: head
            .iter()
            .map(|&(id, _)| p.dag().depth(id))
            .max()
            .unwrap_or(0),
    }
}

/// The structural diff of two policies with the same actions.
fn structure(old: &ValidPolicy, new: &ValidPolicy) -> Structure {
    let ops = |p: &ValidPolicy| -> Vec<String> {
        p.policy()
            .operators
            .iter()
            .map(|o| o.name().to_owned())
            .collect()
    };
    let (old_ops, new_ops) = (ops(old), ops(new));
    let mut actions = Vec::new();
    for (a, name) in old.policy().actions.iter().enumerate() {
        let feature = |p: &ValidPolicy, k: usize| {
            let (id, coefficient) = p.heads()[a][k];
            Feature {
                formula: p.factor(id),
                size: p.dag().size(id),
                depth: p.dag().depth(id),
                coefficient,
            }
        };
        let olds: Vec<Feature> = (0..old.heads()[a].len()).map(|k| feature(old, k)).collect();
        let news: Vec<Feature> = (0..new.heads()[a].len()).map(|k| feature(new, k)).collect();
        // Formula → NEW's unmatched occurrences, first first (a lookup table only: the
        // output's order is the heads').
        let mut unmatched: BTreeMap<&str, VecDeque<usize>> = BTreeMap::new();
        for (k, f) in news.iter().enumerate() {
            unmatched.entry(&f.formula).or_default().push_back(k);
        }
        let mut matched = vec![false; news.len()];
        let (mut kept, mut removed) = (Vec::new(), Vec::new());
        for f in &olds {
            match unmatched
                .get_mut(f.formula.as_str())
                .and_then(VecDeque::pop_front)
            {
                Some(k) => {
                    matched[k] = true;
                    kept.push(Kept {
                        formula: f.formula.clone(),
                        size: f.size,
                        depth: f.depth,
                        old_coefficient: f.coefficient,
                        new_coefficient: news[k].coefficient,
                    });
                }
                None => removed.push(f.clone()),
            }
        }
        let added = news
            .iter()
            .zip(&matched)
            .filter(|(_, m)| !**m)
            .map(|(f, _)| f.clone())
            .collect();
        actions.push(ActionDiff {
            action: name.clone(),
            old_intercept: old.intercept(a),
            new_intercept: new.intercept(a),
            old: head_size(old, a),
            new: head_size(new, a),
            kept,
            removed,
            added,
        });
    }
    Structure {
        operators_added: new_ops
            .iter()
            .filter(|o| !old_ops.contains(o))
            .cloned()
            .collect(),
        operators_removed: old_ops
            .iter()
            .filter(|o| !new_ops.contains(o))
            .cloned()
            .collect(),
        live_nodes: [old.live_nodes().len(), new.live_nodes().len()],
        kept: actions.iter().map(|a| a.kept.len()).sum(),
        removed: actions.iter().map(|a| a.removed.len()).sum(),
        added: actions.iter().map(|a| a.added.len()).sum(),
        coefficients_changed: actions
            .iter()
            .flat_map(|a| &a.kept)
            .filter(|k| k.old_coefficient.to_bits() != k.new_coefficient.to_bits())
            .count(),
        intercepts_changed: actions
            .iter()
            .filter(|a| a.old_intercept.to_bits() != a.new_intercept.to_bits())
            .count(),
        actions,
    }
}

/// A disagreement found inside one episode, before it knows its episode.
#[derive(Debug, Clone)]
struct Candidate {
    step: usize,
    observation: Vec<f64>,
    taken: usize,
    other: usize,
    margin: f64,
    own_margin: f64,
}

/// One episode of one policy, the other asked at every step.
#[derive(Debug)]
struct EpisodeRun {
    ret: f64,
    len: usize,
    agreeing: usize,
    /// The episode's largest disagreements, largest first, at most `--top`.
    top: Vec<Candidate>,
}

/// The ranking key of a margin: larger is a larger disagreement, NaN the largest.
fn rank_key(margin: f64) -> f64 {
    if margin.is_nan() {
        f64::INFINITY
    } else {
        margin
    }
}

/// The evaluator of the `gym:ID` environment `id`: made as OLD's provenance says where the
/// command line is silent (NEW's must agree, else `--env-kwargs` decides).
fn bridged(
    a: &DiffArgs,
    old: &ValidPolicy,
    new: &ValidPolicy,
    id: &str,
    seeds: SeedPlan,
) -> Result<Evaluator> {
    let mut gym = a.gym.clone();
    let made = |p: &ValidPolicy| {
        p.policy()
            .provenance
            .gym
            .clone()
            .filter(|_| p.policy().env == id)
    };
    let (mo, mn) = (made(old), made(new));
    fn recorded<'a>(
        p: &'a ValidPolicy,
        m: Option<&'a efs_core::policy::GymMake>,
    ) -> crate::cli_gym::Recorded<'a> {
        crate::cli_gym::Recorded {
            made: m,
            ..crate::cli_gym::Recorded::policy(p.policy())
        }
    }
    if gym.env_kwargs.is_none()
        && let (Some(o), Some(n)) = (&mo, &mn)
        && o.kwargs != n.kwargs
    {
        bail!(
            "{} and {}: their environments were made with different keyword arguments ({} and \
             {}); choose one with --env-kwargs",
            a.old.display(),
            a.new.display(),
            serde_json::Value::Object(o.kwargs.clone()),
            serde_json::Value::Object(n.kwargs.clone())
        );
    }
    crate::cli_gym::adopt(
        &mut gym,
        recorded(old, mo.as_ref()),
        &a.old.display().to_string(),
    )?;
    crate::cli_gym::adopt(
        &mut gym,
        recorded(new, mn.as_ref()),
        &a.new.display().to_string(),
    )?;
    gym.evaluator(id, &efs_core::env::EnvOptions::default(), seeds)
}

/// Runs `drive` for one episode from `seed`, asking `other` at every step.
fn episode(
    ev: &Evaluator,
    drive: &ValidPolicy,
    other: &ValidPolicy,
    seed: u64,
    top: usize,
) -> Result<EpisodeRun, efs_core::env::EnvError> {
    struct Scratch {
        step: usize,
        agreeing: usize,
        top: Vec<Candidate>,
        values: Vec<f64>,
        drive: Vec<f64>,
        other: Vec<f64>,
    }
    let n = drive.n_actions();
    let scratch = std::sync::Mutex::new(Scratch {
        step: 0,
        agreeing: 0,
        top: Vec::new(),
        values: Vec::new(),
        drive: vec![0.0; n],
        other: vec![0.0; n],
    });
    let act = |o: &[f64]| {
        let mut guard = scratch.lock().unwrap_or_else(|p| p.into_inner());
        let s = &mut *guard;
        drive.scores_into(o, &mut s.values, &mut s.drive);
        other.scores_into(o, &mut s.values, &mut s.other);
        let (a, b) = (argmax(&s.drive), argmax(&s.other));
        if a == b {
            s.agreeing += 1;
        } else {
            let margin = s.other[b] - s.other[a];
            // The first place with a smaller key: equal keys keep the earlier step first.
            let at = s
                .top
                .iter()
                .position(|c| rank_key(c.margin) < rank_key(margin))
                .unwrap_or(s.top.len());
            if at < top {
                let c = Candidate {
                    step: s.step,
                    observation: o.to_vec(),
                    taken: a,
                    other: b,
                    margin,
                    own_margin: s.drive[a] - s.drive[b],
                };
                s.top.insert(at, c);
                s.top.truncate(top);
            }
        }
        s.step += 1;
        a
    };
    // One episode: its steps in order, so the scratch sees them as run_episode would.
    let r = ev.rollout(&act, Episodes::new(seed, 1))?;
    let (ret, len) = (r.returns[0], r.lengths[0]);
    let s = scratch.into_inner().unwrap_or_else(|p| p.into_inner());
    Ok(EpisodeRun {
        ret,
        len,
        agreeing: s.agreeing,
        top: s.top,
    })
}

/// The environment `id` of the behavioural diff, checked against the policies: the same
/// kind of actions, observations and action names.
fn open_env(
    a: &DiffArgs,
    old: &ValidPolicy,
    new: &ValidPolicy,
    id: &str,
    episodes: Episodes,
) -> Result<Evaluator> {
    let seeds = SeedPlan::protocol(0).evaluated_on(episodes);
    let ev = if crate::cli_gym::is_gym(id) {
        bridged(a, old, new, id, seeds)?
    } else if efs_core::env::CONTINUOUS_ENV_IDS.contains(&id) {
        // The continuous environments' protocol is their defaults (as `env rollout`'s).
        Evaluator::new(id, &efs_core::env::EnvOptions::default(), seeds)
            .map_err(|e| anyhow!("{e}"))?
    } else {
        Evaluator::new(id, &protocol_options(id, None, "diff")?, seeds)
            .map_err(|e| anyhow!("{e}"))?
    };
    let probe = ev.spec().clone();
    let p = old.policy();
    match (old.is_continuous(), probe.is_continuous()) {
        (true, false) => bail!(
            "{}: the policies are continuous (commands within bounds), `{id}` has discrete \
             actions ({}) (choose the policies' environment with --env)",
            a.old.display(),
            probe.action_names.join(", ")
        ),
        (false, true) => bail!(
            "{}: the policies are discrete (the argmax of their scores), `{id}` has continuous \
             actions ({}) (choose the policies' environment with --env)",
            a.old.display(),
            probe.action_names.join(", ")
        ),
        _ => {}
    }
    if p.observations != probe.obs_names {
        bail!(
            "{}: the policies observe ({}), {id} observes ({}) (choose the policies' environment \
             with --env)",
            a.old.display(),
            comma_list(&p.observations),
            probe.obs_names.join(", ")
        );
    }
    if p.actions != probe.action_names {
        bail!(
            "{}: the policies' actions are ({}), {id}'s are ({}) (choose the policies' \
             environment with --env)",
            a.old.display(),
            comma_list(&p.actions),
            probe.action_names.join(", ")
        );
    }
    Ok(ev)
}

/// The behavioural diff in environment `id`.
fn behaviour(
    a: &DiffArgs,
    old: &ValidPolicy,
    new: &ValidPolicy,
    id: &str,
    env_from: &'static str,
) -> Result<Behaviours> {
    let episodes = Episodes::new(a.seed, a.episodes);
    let ev = open_env(a, old, new, id, episodes)?;
    if old.is_continuous() {
        return continuous::behaviour(a, (old, new), &ev, episodes, env_from)
            .map(|b| Behaviours::Continuous(Box::new(b)));
    }
    let p = old.policy();
    let n = episodes.count;
    let pb = bar(2 * n as u64, "episodes");
    if a.json {
        pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    // Jobs 0..n: OLD's trajectories; n..2n: NEW's; collected in job order.
    let runs: Vec<_> = (0..2 * n)
        .into_par_iter()
        .map(|j| {
            let (drive, other) = if j < n { (old, new) } else { (new, old) };
            let r = episode(
                &ev,
                drive,
                other,
                episodes.first.wrapping_add((j % n) as u64),
                a.top,
            );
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
                "{}: episode {} (seed {seed}) failed in {id}",
                path.display(),
                j % n
            )
        })?);
    }
    let (on_old, on_new) = done.split_at(n);
    let agreement = |runs: &[EpisodeRun]| {
        Agreement::new(
            runs.iter().map(|r| r.len).sum(),
            runs.iter().map(|r| r.agreeing).sum(),
        )
    };
    let (ao, an) = (agreement(on_old), agreement(on_new));
    let pooled = Agreement::new(ao.steps + an.steps, ao.agreeing + an.agreeing);
    let returns = returns(on_old, on_new);
    let test = signed_rank(&returns.delta).context("the paired test of the returns")?;
    let largest = |runs: &[EpisodeRun], on_old: bool| {
        let action = |k: usize| old.policy().actions[k].clone();
        let mut list: Vec<Disagreement> = Vec::new();
        for (i, r) in runs.iter().enumerate() {
            for c in &r.top {
                let (old_a, new_a) = if on_old {
                    (c.taken, c.other)
                } else {
                    (c.other, c.taken)
                };
                list.push(Disagreement {
                    trajectory: if on_old { "old" } else { "new" },
                    episode: i,
                    seed: episodes.first.wrapping_add(i as u64),
                    step: c.step,
                    old_action: action(old_a),
                    new_action: action(new_a),
                    margin: c.margin,
                    own_margin: c.own_margin,
                    observation: c.observation.clone(),
                });
            }
        }
        // Stable: equal margins stay in (episode, step) order. Each episode kept its own
        // `top` largest, so these are the largest of all.
        list.sort_by(|x, y| rank_key(y.margin).total_cmp(&rank_key(x.margin)));
        list.truncate(a.top);
        list
    };
    Ok(Behaviours::Discrete(Box::new(Behaviour {
        env: id.to_owned(),
        env_from,
        episodes: n,
        seed: episodes.first,
        max_steps: ev.max_steps(),
        observations: p.observations.clone(),
        on_old: ao,
        on_new: an,
        disagreement: 1.0 - pooled.rate,
        pooled,
        returns,
        signed_rank: signed_rank_json(&test),
        largest_on_old: largest(on_old, true),
        largest_on_new: largest(on_new, false),
    })))
}

fn returns(on_old: &[EpisodeRun], on_new: &[EpisodeRun]) -> Returns {
    paired_returns(
        on_old.iter().map(|r| r.ret).collect(),
        on_new.iter().map(|r| r.ret).collect(),
    )
}

/// OLD's and NEW's returns of the same episodes, paired.
fn paired_returns(old: Vec<f64>, new: Vec<f64>) -> Returns {
    let delta: Vec<f64> = new.iter().zip(&old).map(|(n, o)| n - o).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    Returns {
        old_mean: mean(&old),
        new_mean: mean(&new),
        mean_delta: mean(&delta),
        better: delta.iter().filter(|&&d| d > 0.0).count(),
        worse: delta.iter().filter(|&&d| d < 0.0).count(),
        equal: delta.iter().filter(|&&d| d == 0.0).count(),
        old,
        new,
        delta,
    }
}

fn signed_rank_json(r: &SignedRank) -> SignedRankJson {
    SignedRankJson {
        n: r.n,
        zeros: r.zeros,
        w_plus: r.w_plus,
        w_minus: r.w_minus,
        z: r.statistic,
        p_value: r.p_value,
        exact: r.exact,
    }
}

/// `k / n` as a percentage with two decimals, never rounded to 0 % or 100 % unless it is
/// exactly that.
fn percent(k: usize, n: usize) -> String {
    if k == n {
        return "100 %".to_owned();
    }
    if k == 0 {
        return "0 %".to_owned();
    }
    let p = (100.0 * k as f64 / n as f64).clamp(0.01, 99.99);
    format!("{p:.2} %")
}

/// A number with at most `digits` decimals, trailing zeros dropped (`-70`, `-70.5`).
fn fixed(x: f64, digits: usize) -> String {
    let s = format!("{x:.digits$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    };
    if s == "-0" { "0".to_owned() } else { s }
}

/// [`fixed`] with a sign (`+1.5`, `-2`, `0`).
fn signed(x: f64, digits: usize) -> String {
    let s = fixed(x, digits);
    if x > 0.0 && s != "0" {
        format!("+{s}")
    } else {
        s
    }
}

/// A coefficient change: `unchanged` when bit for bit equal, else the difference (4
/// significant digits, signed).
fn change(old: f64, new: f64) -> String {
    if old.to_bits() == new.to_bits() {
        "unchanged".to_owned()
    } else {
        let d = new - old;
        if d > 0.0 {
            format!("+{}", round4(d))
        } else {
            round4(d)
        }
    }
}

/// Text for a Markdown table cell.
fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

/// A formula for a table cell, in backticks, cut as generated code's comments cut it.
fn code(formula: &str) -> String {
    format!("`{}`", cell(&efs_codegen::text::formula_comment(formula)))
}

/// The Markdown report (a pull-request comment).
pub fn markdown(d: &Diff) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "## Policy diff: `{}` → `{}`\n",
        cell(&d.old.path),
        cell(&d.new.path)
    );
    let st = &d.structure;
    let _ = writeln!(
        s,
        "**Structure:** {} features kept ({} with a new coefficient), {} removed, {} added; \
         {} of {} intercepts changed; total feature size {} → {}.",
        st.kept,
        st.coefficients_changed,
        st.removed,
        st.added,
        st.intercepts_changed,
        st.actions.len(),
        d.old.total.size,
        d.new.total.size
    );
    match (&d.behaviour, &d.structural_only) {
        (Some(Behaviours::Continuous(b)), _) => continuous::headline(&mut s, b),
        (Some(Behaviours::Discrete(b)), _) => {
            let _ = writeln!(
                s,
                "\n**Behaviour** on {}, {} episodes ({}): the policies agree on **{}** of the \
                 steps (disagreement {}); mean return {} → {} (mean change {}, signed-rank p = \
                 {}).",
                b.env,
                b.episodes,
                Episodes::new(b.seed, b.episodes),
                percent(b.pooled.agreeing, b.pooled.steps),
                percent(b.pooled.steps - b.pooled.agreeing, b.pooled.steps),
                fixed(b.returns.old_mean, 2),
                fixed(b.returns.new_mean, 2),
                signed(b.returns.mean_delta, 2),
                p_text(b.signed_rank.p_value)
            );
        }
        (None, Some(why)) => {
            let _ = writeln!(
                s,
                "\n**Behaviour:** not compared (structural diff only): {why}."
            );
        }
        (None, None) => {}
    }
    if let (Some(x), Some(passed)) = (d.max_disagreement, d.passed) {
        let _ = writeln!(
            s,
            "\n**Gate** `--max-disagreement {x}`: {}",
            if passed { "passed" } else { "**failed**" }
        );
    }
    match &d.behaviour {
        Some(Behaviours::Discrete(b)) => behaviour_markdown(&mut s, b),
        Some(Behaviours::Continuous(b)) => continuous::markdown(&mut s, b),
        None => {}
    }
    structure_markdown(&mut s, d);
    s
}

fn p_text(p: f64) -> String {
    if p >= 1e-4 {
        fixed(p, 4)
    } else {
        format!("{p:.1e}")
    }
}

fn behaviour_markdown(s: &mut String, b: &Behaviour) {
    let _ = writeln!(
        s,
        "\n### Behaviour\n\n{}: {} steps at most, {} episodes, {} (episode i reset with seed {} + \
         i; the environment from {}).\n",
        b.env,
        b.max_steps,
        b.episodes,
        Episodes::new(b.seed, b.episodes),
        b.seed,
        if b.env_from == "--env" {
            "--env"
        } else {
            "the policies"
        }
    );
    let _ = writeln!(
        s,
        "| trajectories | steps | the other policy acts the same | agreement |\n|---|---:|---:|---:|"
    );
    for (label, ag) in [
        ("OLD's", b.on_old),
        ("NEW's", b.on_new),
        ("pooled", b.pooled),
    ] {
        let _ = writeln!(
            s,
            "| {label} | {} | {} | {} |",
            ag.steps,
            ag.agreeing,
            percent(ag.agreeing, ag.steps)
        );
    }
    returns_markdown(s, &b.returns, &b.signed_rank, b.episodes, b.seed);
    let _ = writeln!(
        s,
        "\n#### Largest disagreements\n\nRanked by the margin of the disagreeing policy: how \
         much more it scores its own choice than the action taken there (own margin: the \
         trajectory's policy's score difference the other way)."
    );
    for (title, list, other) in [
        ("On OLD's trajectories", &b.largest_on_old, "NEW"),
        ("On NEW's trajectories", &b.largest_on_new, "OLD"),
    ] {
        disagreements_markdown(s, b, title, list, other);
    }
}

/// The returns table, the signed-rank test's sentence and the returns per episode.
fn returns_markdown(s: &mut String, r: &Returns, t: &SignedRankJson, episodes: usize, seed: u64) {
    let min = |v: &[f64]| v.iter().copied().fold(f64::INFINITY, f64::min);
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let _ = writeln!(
        s,
        "\n| returns | OLD | NEW | NEW − OLD |\n|---|---:|---:|---:|\n| mean | {} | {} | {} \
         |\n| min | {} | {} | {} |\n| max | {} | {} | {} |",
        fixed(r.old_mean, 2),
        fixed(r.new_mean, 2),
        signed(r.mean_delta, 2),
        fixed(min(&r.old), 2),
        fixed(min(&r.new), 2),
        signed(min(&r.delta), 2),
        fixed(max(&r.old), 2),
        fixed(max(&r.new), 2),
        signed(max(&r.delta), 2),
    );
    let verdict = if t.n == 0 {
        "every episode has the same return".to_owned()
    } else if t.p_value < ALPHA {
        format!(
            "NEW scores significantly {} at the 5 % level",
            if t.z > 0.0 { "higher" } else { "lower" }
        )
    } else {
        "no significant difference at the 5 % level".to_owned()
    };
    let test = if t.n == 0 {
        "Wilcoxon signed-rank test: no non-zero differences, p = 1".to_owned()
    } else {
        format!(
            "Wilcoxon signed-rank test of the {} non-zero differences: W⁺ = {}, W⁻ = {}, z = {}, \
             p = {} ({})",
            t.n,
            fixed(t.w_plus, 1),
            fixed(t.w_minus, 1),
            fixed(t.z, 3),
            p_text(t.p_value),
            if t.exact {
                "exact"
            } else {
                "normal approximation, tie-corrected"
            }
        )
    };
    let _ = writeln!(
        s,
        "\nNEW scores higher on {} episodes, lower on {}, the same on {}. {test}: {verdict}.",
        r.better, r.worse, r.equal,
    );
    let _ = writeln!(
        s,
        "\n<details><summary>Returns per episode</summary>\n\n| episode | seed | OLD | NEW | NEW \
         − OLD |\n|---:|---:|---:|---:|---:|"
    );
    for i in 0..episodes {
        let _ = writeln!(
            s,
            "| {i} | {} | {} | {} | {} |",
            seed.wrapping_add(i as u64),
            fixed(r.old[i], 3),
            fixed(r.new[i], 3),
            signed(r.delta[i], 3)
        );
    }
    let _ = writeln!(s, "\n</details>");
}

/// One direction's largest disagreements as a table.
fn disagreements_markdown(
    s: &mut String,
    b: &Behaviour,
    title: &str,
    list: &[Disagreement],
    other: &str,
) {
    if list.is_empty() {
        let _ = writeln!(s, "\n{title}: {other} acts the same at every step.");
        return;
    }
    let _ = writeln!(s, "\n{title} ({other}'s margins):\n");
    let mut header =
        String::from("| # | episode (seed) | step | OLD acts | NEW acts | margin | own margin |");
    let mut rule = String::from("|---:|---|---:|---|---|---:|---:|");
    for name in &b.observations {
        let _ = write!(header, " {} |", cell(name));
        rule.push_str("---:|");
    }
    let _ = writeln!(s, "{header}\n{rule}");
    for (k, g) in list.iter().enumerate() {
        let _ = write!(
            s,
            "| {} | {} ({}) | {} | {} | {} | {} | {} |",
            k + 1,
            g.episode,
            g.seed,
            g.step,
            cell(&g.old_action),
            cell(&g.new_action),
            round4(g.margin),
            round4(g.own_margin)
        );
        for v in &g.observation {
            let _ = write!(s, " {} |", round4(*v));
        }
        s.push('\n');
    }
}

fn structure_markdown(s: &mut String, d: &Diff) {
    let st = &d.structure;
    let _ = writeln!(
        s,
        "\n### Structure\n\n| | OLD | NEW |\n|---|---:|---:|\n| terms | {} | {} |\n| total \
         feature size | {} | {} |\n| depth | {} | {} |\n| DAG nodes in use | {} | {} |\n| \
         operators | {} | {} |",
        d.old.total.terms,
        d.new.total.terms,
        d.old.total.size,
        d.new.total.size,
        d.old.total.depth,
        d.new.total.depth,
        st.live_nodes[0],
        st.live_nodes[1],
        d.old.operators.len(),
        d.new.operators.len()
    );
    let list = |ops: &[String]| {
        if ops.is_empty() {
            "none".to_owned()
        } else {
            ops.iter()
                .map(|o| format!("`{o}`"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    let _ = writeln!(
        s,
        "\nOperators added: {}; removed: {}.",
        list(&st.operators_added),
        list(&st.operators_removed)
    );
    for a in &st.actions {
        let _ = writeln!(
            s,
            "\n#### `{}`\n\nIntercept {} → {} ({}); {} terms → {}, size {} → {}, depth {} → {}: \
             {} kept, {} removed, {} added.",
            cell(&a.action),
            round4(a.old_intercept),
            round4(a.new_intercept),
            change(a.old_intercept, a.new_intercept),
            a.old.terms,
            a.new.terms,
            a.old.size,
            a.new.size,
            a.old.depth,
            a.new.depth,
            a.kept.len(),
            a.removed.len(),
            a.added.len()
        );
        let changed: Vec<&Kept> = a
            .kept
            .iter()
            .filter(|k| k.old_coefficient.to_bits() != k.new_coefficient.to_bits())
            .collect();
        if changed.len() < a.kept.len() {
            let same = a.kept.len() - changed.len();
            let _ = writeln!(
                s,
                "\n{same} kept feature{} with the same coefficient {} not listed.",
                if same == 1 { "" } else { "s" },
                if same == 1 { "is" } else { "are" }
            );
        }
        if changed.is_empty() && a.removed.is_empty() && a.added.is_empty() {
            continue;
        }
        let _ = writeln!(
            s,
            "\n| | feature | size | depth | OLD | NEW | change |\n|---|---|---:|---:|---:|---:|---:|"
        );
        for k in changed {
            let _ = writeln!(
                s,
                "| kept | {} | {} | {} | {} | {} | {} |",
                code(&k.formula),
                k.size,
                k.depth,
                round4(k.old_coefficient),
                round4(k.new_coefficient),
                change(k.old_coefficient, k.new_coefficient)
            );
        }
        for f in &a.removed {
            let _ = writeln!(
                s,
                "| removed | {} | {} | {} | {} | | |",
                code(&f.formula),
                f.size,
                f.depth,
                round4(f.coefficient)
            );
        }
        for f in &a.added {
            let _ = writeln!(
                s,
                "| added | {} | {} | {} | | {} | |",
                code(&f.formula),
                f.size,
                f.depth,
                round4(f.coefficient)
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fractions() {
        assert_eq!(parse_fraction("0.05"), Ok(0.05));
        assert_eq!(parse_fraction("1"), Ok(1.0));
        assert_eq!(parse_fraction("0"), Ok(0.0));
        for bad in ["1.5", "-0.1", "nan", "5%", ""] {
            assert!(parse_fraction(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn number_texts() {
        assert_eq!(percent(10, 10), "100 %");
        assert_eq!(percent(0, 10), "0 %");
        assert_eq!(percent(99_999, 100_000), "99.99 %");
        assert_eq!(percent(1, 100_000), "0.01 %");
        assert_eq!(percent(943, 1000), "94.30 %");
        assert_eq!(fixed(-70.0, 2), "-70");
        assert_eq!(fixed(-70.625, 2), "-70.62");
        assert_eq!(fixed(-0.001, 2), "0");
        assert_eq!(signed(1.5, 2), "+1.5");
        assert_eq!(signed(0.0, 2), "0");
        assert_eq!(signed(-2.0, 2), "-2");
        assert_eq!(change(1.0, 1.0), "unchanged");
        assert_eq!(change(1.0, 1.5), "+0.5000");
        assert_eq!(cell("a|b"), "a\\|b");
    }
}
