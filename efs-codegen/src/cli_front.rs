//! The front `derive` writes beside the policy (`front.json`, `front.svg`) and
//! `efs-codegen pick`, which ships another level of it without deriving again.
//!
//! `front.json` (`"format": "efs-front"`, `"version": 1`) holds, per simplification level:
//! `k`; `total_size` (the measure `--max-size` limits), `terms` (every coefficient of every
//! head, raw observations included) and `nodes` (DAG nodes in use) of the level's policy;
//! `imitation_mse`; `imitated` and `refined` (`null` when the refined heads were not kept),
//! each with `pick` (the mean over the pick episodes), `evaluation` and `held_out` mean
//! returns; `refinement` (`null` when the level was not refined: `train` and `check`
//! returns before and after, `candidates`, `kept`); `structure` (`null` when the structure
//! search did not run: `tried`, `accepted`, `evaluations`, `train` and `check` returns
//! before and after, `kept`); `pick_returns`, the level's policy's
//! return on each pick episode (what the pick rule tests); `pick_agreement` (`null` when
//! not measured: `printed` and `binary32`, each `steps`, `differing`, `min_margin`, along
//! the level's own trajectories on the pick episodes, and `stable`, which the pick
//! prefers); `p_value` and `passes` under the
//! rule; and `policy`, the level's policy exactly as `derive` would write it as
//! `policy.json`. At the top: `env`, `command`, the episodes (`pick`, `evaluation`,
//! `held_out`:
//! `first` seed and `count`), `teacher_held_out`, `rule` (`tolerance`, `alpha`,
//! `max_size`; `null` when the evaluation episodes chose, the paper's rule), `shipped`,
//! `best`, `runner_up`.

use std::path::{Path, PathBuf};

use anyhow::{Context as _, Result, bail};
use clap::Args;
use efs_core::efs::derive::{Agreement, Derived};
use efs_core::efs::evaluator::{Episodes, SeedPlan};
use efs_core::efs::front::{self, Candidate, PickRule, Returns};
use efs_core::efs::report::ReportContext;
use efs_core::policy::ValidPolicy;
use serde_json::{Value, json};

use efs_codegen::figures::{self, LineChartOptions, Series};

/// The front's file name, beside `policy.json`.
pub const FRONT_FILE: &str = "front.json";
/// The front's plot, beside `policy.json`.
pub const PLOT_FILE: &str = "front.svg";

fn episodes_json(e: Episodes) -> Value {
    json!({"first": e.first, "count": e.count})
}

fn agreement_json(a: &Agreement) -> Value {
    json!({"steps": a.steps, "differing": a.differing, "min_margin": a.min_margin})
}

fn returns_json(r: &Returns) -> Value {
    json!({
        "pick": r.pick_mean(),
        "evaluation": r.evaluation,
        "held_out": r.held_out,
    })
}

/// Writes `front.json` and `front.svg` into `out` (each atomically). `as_shipped[k]` is
/// level k's policy as `derive` would ship it.
pub fn write_front(
    out: &Path,
    d: &Derived,
    as_shipped: &[ValidPolicy],
    ctx: &ReportContext,
    seeds: &SeedPlan,
) -> Result<()> {
    let teacher = d.held_out.and_then(|h| h.teacher);
    let mut levels = Vec::new();
    for (f, policy) in d.front.iter().zip(as_shipped) {
        let (terms, nodes) = front::terms_and_nodes(policy);
        let total_size = front::total_size(policy);
        let test = d.pick.as_ref().and_then(|p| p.test(f.k));
        let policy_value: Value = serde_json::from_str(&policy.to_json())
            .context("the level's policy as JSON (a bug)")?;
        levels.push(json!({
            "k": f.k,
            "total_size": total_size,
            "terms": terms,
            "nodes": nodes,
            "within_size_limit": d.max_total_size.is_none_or(|m| total_size <= m),
            "imitation_mse": f.mse,
            "imitated": returns_json(&f.imitated),
            "refined": f.refined.as_ref().filter(|_| f.is_refined()).map(returns_json),
            "refinement": f.refinement.as_ref().map(|r| json!({
                "train": [r.train.0, r.train.1],
                "check": [r.check.0, r.check.1],
                "candidates": r.evaluations,
                "kept": r.kept,
            })),
            "structure": f.structure.as_ref().map(|s| json!({
                "tried": s.tried,
                "accepted": s.accepted,
                "evaluations": s.evaluations,
                "train": [s.train.0, s.train.1],
                "check": [s.check.0, s.check.1],
                "kept": s.kept,
            })),
            "pick_returns": f.returns().pick,
            "pick_agreement": f.agreement.map(|a| json!({
                "printed": agreement_json(&a.printed),
                "binary32": a.binary32.as_ref().map(agreement_json),
                "stable": a.stable(),
            })),
            "p_value": test.map(|t| t.p_value),
            "passes": test.map(|t| t.passes),
            "policy": policy_value,
        }));
    }
    let v = json!({
        "format": "efs-front",
        "version": 1,
        "env": d.policy().policy().env,
        "command": ctx.command,
        "episodes": {
            "pick": episodes_json(seeds.pick),
            "evaluation": episodes_json(seeds.evaluation),
            "held_out": episodes_json(seeds.held_out),
        },
        "teacher_held_out": teacher,
        "rule": d.pick.as_ref().map(|p| json!({
            "tolerance": p.rule.tolerance,
            "alpha": p.rule.alpha,
            "max_size": d.max_total_size,
        })),
        "shipped": d.chosen,
        "best": d.pick.as_ref().map(|p| p.best),
        "runner_up": d.pick.as_ref().and_then(|p| p.runner_up),
        "levels": levels,
    });
    let path = out.join(FRONT_FILE);
    efs_core::json::write_atomic(&path, efs_core::json::to_pretty_string(&v).as_bytes())
        .with_context(|| format!("{}: cannot write", path.display()))?;
    plot(&out.join(PLOT_FILE), d, teacher)
}

/// `front.svg`: held-out return against total feature size, the imitated and the refined
/// heads of every level, and the teacher's line.
fn plot(path: &Path, d: &Derived, teacher: Option<f64>) -> Result<()> {
    let size = |k: usize| front::total_size(&d.levels[k].fitted.policy) as f64;
    let point = |k: usize, r: &Returns| r.held_out.map(|h| (size(k), h));
    let imitated: Vec<(f64, f64)> = d
        .front
        .iter()
        .filter_map(|f| point(f.k, &f.imitated))
        .collect();
    let refined: Vec<(f64, f64)> = d
        .front
        .iter()
        .filter(|f| f.is_refined())
        .filter_map(|f| f.refined.as_ref().and_then(|r| point(f.k, r)))
        .collect();
    if imitated.is_empty() {
        // No held-out episodes ran: nothing to plot.
        return Ok(());
    }
    let mut series = vec![Series::new("imitated heads", imitated.clone())];
    if !refined.is_empty() {
        series.push(Series::new("refined heads", refined));
    }
    let shipped = d.front.get(d.chosen).and_then(|f| point(f.k, f.returns()));
    if let Some(p) = shipped {
        series.push(Series::new("shipped", vec![p]));
    }
    if let Some(t) = teacher {
        let (lo, hi) = imitated
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.0), hi.max(p.0))
            });
        series.push(Series::new("teacher", vec![(lo, t), (hi, t)]));
    }
    figures::line_chart(
        path,
        &format!("{}: held-out return against size", d.policy().policy().env),
        "total feature size",
        "mean return on the held-out episodes",
        &series,
        &LineChartOptions::default(),
    )?;
    Ok(())
}

/// Options of `pick`.
#[derive(Debug, Args)]
pub struct PickArgs {
    /// The front `derive` wrote (`DIR/front.json`).
    #[arg(long)]
    pub front: PathBuf,
    /// Ship this level (its k).
    #[arg(
        long,
        conflicts_with = "max_size",
        required_unless_present = "max_size"
    )]
    pub level: Option<usize>,
    /// Ship the level the front's rule picks among those of total feature size at most
    /// this (the same tolerance and test as `derive`'s).
    #[arg(long)]
    pub max_size: Option<u64>,
    /// Where to write the policy.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// One level of a front file, as `pick` needs it.
struct FrontEntry {
    k: usize,
    total_size: u64,
    terms: usize,
    nodes: usize,
    evaluation: Option<f64>,
    pick: Vec<f64>,
    stable: Option<bool>,
    policy: Value,
}

fn read_front(path: &Path) -> Result<(Vec<FrontEntry>, Option<PickRule>)> {
    let name = path.display();
    let text = std::fs::read_to_string(path).with_context(|| format!("{name}: cannot read"))?;
    if text.trim().is_empty() {
        bail!("{name}: the file is empty");
    }
    let v: Value =
        serde_json::from_str(&text).map_err(|e| anyhow::anyhow!("{name}: not JSON: {e}"))?;
    if v["format"] != "efs-front" || v["version"] != 1 {
        bail!("{name}: not a front file (expected \"format\": \"efs-front\", \"version\": 1)");
    }
    let Some(levels) = v["levels"].as_array() else {
        bail!("{name}: no `levels` list");
    };
    let mut out = Vec::new();
    for (i, l) in levels.iter().enumerate() {
        let field = |key: &str| {
            l[key]
                .as_u64()
                .with_context(|| format!("{name}: level {i}: `{key}` is not a whole number"))
        };
        let pick = match &l["pick_returns"] {
            Value::Array(a) => a
                .iter()
                .map(Value::as_f64)
                .collect::<Option<Vec<f64>>>()
                .with_context(|| {
                    format!("{name}: level {i}: a `pick_returns` entry is not a number")
                })?,
            _ => bail!("{name}: level {i}: `pick_returns` is not a list"),
        };
        // The chosen level's own version (refined when kept) is what `evaluation` reports.
        let version = if l["refined"].is_object() {
            &l["refined"]
        } else {
            &l["imitated"]
        };
        out.push(FrontEntry {
            k: field("k")? as usize,
            total_size: field("total_size")?,
            terms: field("terms")? as usize,
            nodes: field("nodes")? as usize,
            evaluation: version["evaluation"].as_f64(),
            pick,
            stable: match &l["pick_agreement"] {
                Value::Null => None,
                a => Some(a["stable"].as_bool().with_context(|| {
                    format!("{name}: level {i}: `pick_agreement.stable` is not true or false")
                })?),
            },
            policy: l["policy"].clone(),
        });
    }
    let rule = match &v["rule"] {
        Value::Null => None,
        r => Some(PickRule {
            tolerance: r["tolerance"]
                .as_f64()
                .with_context(|| format!("{name}: the rule's `tolerance` is not a number"))?,
            alpha: r["alpha"]
                .as_f64()
                .with_context(|| format!("{name}: the rule's `alpha` is not a number"))?,
            episodes: {
                let e = &v["episodes"]["pick"];
                match (e["first"].as_u64(), e["count"].as_u64()) {
                    (Some(first), Some(count)) => Episodes::new(first, count as usize),
                    _ => bail!("{name}: `episodes.pick` is not {{\"first\": F, \"count\": N}}"),
                }
            },
        }),
    };
    Ok((out, rule))
}

/// `efs-codegen pick`: writes one level of a front as a policy file.
pub fn run_pick(a: &PickArgs) -> Result<()> {
    let (levels, rule) = read_front(&a.front)?;
    let name = a.front.display();
    let entry = match (a.level, a.max_size) {
        (Some(k), _) => levels.iter().find(|l| l.k == k).with_context(|| {
            let ks: Vec<String> = levels.iter().map(|l| l.k.to_string()).collect();
            format!("{name}: no level {k} (the front has {})", ks.join(", "))
        })?,
        (None, Some(m)) => {
            let within: Vec<&FrontEntry> = levels.iter().filter(|l| l.total_size <= m).collect();
            if within.is_empty() {
                let smallest = levels.iter().map(|l| l.total_size).min().unwrap_or(0);
                bail!(
                    "{name}: no level has a total feature size of at most {m} (the smallest has \
                     {smallest})"
                );
            }
            let k = match rule {
                Some(rule) => {
                    let candidates: Vec<Candidate<'_>> = within
                        .iter()
                        .map(|l| Candidate {
                            level: l.k,
                            size: (l.total_size, l.terms, l.nodes),
                            returns: &l.pick,
                            stable: l.stable,
                        })
                        .collect();
                    front::pick(&candidates, rule)
                        .map_err(|e| anyhow::anyhow!("{name}: {e}"))?
                        .map(|p| p.picked)
                }
                // The evaluation episodes chose (the paper's rule): the best there, ties to
                // the smaller level.
                None => within
                    .iter()
                    .filter(|l| l.evaluation.is_some())
                    .fold(None::<&&FrontEntry>, |best, l| match best {
                        Some(b) if b.evaluation >= l.evaluation => Some(b),
                        _ => Some(l),
                    })
                    .map(|l| l.k),
            };
            let k = k.with_context(|| format!("{name}: no level has returns to pick by"))?;
            levels.iter().find(|l| l.k == k).context("a picked level")?
        }
        (None, None) => bail!("give --level K or --max-size N"),
    };
    let text = serde_json::to_string(&entry.policy)
        .with_context(|| format!("{name}: level {}'s policy", entry.k))?;
    let policy = efs_core::policy::parse_policy(&text, &a.front)
        .with_context(|| format!("level {}'s policy", entry.k))?;
    policy.save(&a.output)?;
    let (terms, nodes) = front::terms_and_nodes(&policy);
    outln!(
        "wrote {}: level {} ({terms} terms, {nodes} DAG nodes, total feature size {})",
        a.output.display(),
        entry.k,
        entry.total_size
    );
    Ok(())
}
