//! The `REPORT.md` of a derivation.

use std::fmt::Write as _;

use super::agree::COMMAND_TOLERANCE;
use super::derive::{
    Agreement, BINARY32_TARGET, Binary32, Cancellation, Derived, HeldOut, LevelChoice,
    PRINTED_TARGET, PrintedCheck, Round,
};
use super::front::{self, FrontLevel};
use super::refine::Refinement;
use crate::infix::literal;
use crate::printed::{Digits, decimal};

/// What the report says besides the derivation itself.
#[derive(Debug, Clone, Default)]
pub struct ReportContext {
    /// The command that reproduces the run.
    pub command: String,
    /// The environment id, or `None` for imitation only.
    pub env: Option<String>,
    /// How returns are measured (step limit, reward scale), one line.
    pub protocol: String,
    /// Where the behaviour came from (teacher file and digest, or data file).
    pub source: String,
    /// Rows and episodes of the behaviour data, and its digest.
    pub data: String,
    /// The teacher's mean return on the evaluation episodes, when known.
    pub teacher_reward: Option<f64>,
    /// Evaluation episodes and their seeds, one line.
    pub evaluation: String,
    /// The file name of the front's plot beside the report (`None`: no plot).
    pub front_plot: Option<String>,
}

fn fmt_reward(r: Option<f64>) -> String {
    r.map_or("–".to_owned(), |r| format!("{r:.3}"))
}

/// The "Held-out episodes" section: the shipped policy and the teacher on episodes that
/// chose nothing, beside the protocol's numbers.
fn render_held_out(s: &mut String, h: &HeldOut, reward: Option<f64>, teacher: Option<f64>) {
    let _ = writeln!(
        s,
        "## Held-out episodes
"
    );
    let _ = writeln!(
        s,
        "Mean return on {} episodes ({}) that no stage of the run saw: nothing the run \
         chose (operator set, restart, round, simplification level, refinement) was chosen on \
         them. The \
         evaluation episodes' numbers above are the protocol's; these are the ones to expect.\n",
        h.episodes.count, h.episodes
    );
    let _ = writeln!(s, "| | held-out | evaluation episodes |\n|---|---|---|");
    let _ = writeln!(s, "| policy | {:.3} | {} |", h.policy, fmt_reward(reward));
    if let Some(t) = h.teacher {
        let _ = writeln!(s, "| teacher | {t:.3} | {} |", fmt_reward(teacher));
        let _ = writeln!(s, "| policy − teacher | {:+.3} | |", h.policy - t);
    }
    if let Some(t) = h.tree {
        let _ = writeln!(s, "| decision tree on the same data | {t:.3} | |");
        let _ = writeln!(s, "| policy − decision tree | {:+.3} | |", h.policy - t);
    }
    let _ = writeln!(s);
}

/// The "Refinement" section: the shipped level's heads before and after, and the returns
/// that decided.
fn render_refinement(s: &mut String, d: &Derived, f: &FrontLevel, r: &Refinement) {
    let imitated = &d.levels[f.k];
    let _ = writeln!(
        s,
        "## Refinement
"
    );
    let refined_levels = d.front.iter().filter(|f| f.refinement.is_some()).count();
    let kept = d.front.iter().filter(|f| f.is_refined()).count();
    let verdict = match (r.kept, f.is_restructured()) {
        (_, true) => "the structure search's policy (see Structure search) ships instead of either",
        (true, false) => {
            "they beat its imitated heads on the refinement check episodes, so the refined \
             heads ship"
        }
        (false, false) => {
            "they did not beat its imitated heads on the refinement check episodes, so those ship"
        }
    };
    let _ = writeln!(
        s,
        "The intercepts and coefficients of {refined_levels} levels within the size limit \
         (see Front) were searched by CMA-ES on mean return over the refinement episodes, the \
         features unchanged, the budget shared in proportion to each level's number of \
         parameters ({:.1} s in all); {kept} of them ship other heads than their imitated \
         ones. The shipped level {} ran {} candidate policies in {} generations (stopped by \
         {:?}): {verdict}.\n",
        d.refinement_time.unwrap_or_default().as_secs_f64(),
        f.k,
        r.evaluations,
        r.generations,
        r.stop,
    );
    let _ = writeln!(s, "| mean return | imitated | refined |\n|---|---|---|");
    let _ = writeln!(
        s,
        "| refinement episodes | {:.3} | {:.3} |",
        r.train.0, r.train.1
    );
    let _ = writeln!(
        s,
        "| refinement check episodes | {:.3} | {:.3} |",
        r.check.0, r.check.1
    );
    let refined_eval = f
        .refined
        .as_ref()
        .filter(|_| !f.is_restructured())
        .and_then(|x| x.evaluation);
    let _ = writeln!(
        s,
        "| evaluation episodes | {} | {} |\n",
        fmt_reward(imitated.reward),
        match refined_eval {
            Some(_) => fmt_reward(refined_eval),
            None => "not run".to_owned(),
        }
    );
    let before = imitated.fitted.policy.policy();
    let after = r.policy.policy();
    let _ = writeln!(
        s,
        "| action | term | imitated | refined |\n|---|---|---|---|"
    );
    for (a, (hb, ha)) in before.heads.iter().zip(&after.heads).enumerate() {
        let name = &before.actions[a];
        let _ = writeln!(
            s,
            "| {name} | intercept | {} | {} |",
            hb.intercept, ha.intercept
        );
        for (i, (cb, ca)) in hb.coefficients.iter().zip(&ha.coefficients).enumerate() {
            let _ = writeln!(
                s,
                "| {name} | feature {} (node {}) | {cb} | {ca} |",
                i + 1,
                hb.features[i]
            );
        }
    }
    let _ = writeln!(s);
}

/// The "Structure search" section: what it did over the front and to the shipped level.
fn render_structure(s: &mut String, d: &Derived, f: &FrontLevel) {
    let searched: Vec<&FrontLevel> = d.front.iter().filter(|l| l.structure.is_some()).collect();
    if searched.is_empty() {
        return;
    }
    let kept = searched.iter().filter(|l| l.is_restructured()).count();
    let _ = writeln!(s, "## Structure search\n");
    let _ = writeln!(
        s,
        "After the refinement, {} small levels had their structure searched on return \
         (`--structure-search`): each mutation replaces one term's feature by a new one from \
         the EFS generator (or an observation), refits that head to the current scores and \
         runs a short CMA-ES on the first refinement episodes; it replaces the current \
         policy if it scores higher there, and the result ships only if it beats the level's \
         policy on the refinement check episodes. A CMA-ES run ends at its first flat \
         generation, one whose candidates all score the same (\"flat\": in MountainCar and \
         Acrobot, none reaching the goal on any episode). {kept} of them ship their searched \
         structure.\n",
        searched.len()
    );
    let _ = writeln!(
        s,
        "| k | tried | accepted | flat | scoring episodes | check episodes | |\n|---|---|---|---|---|---|---|"
    );
    for l in &searched {
        let Some(st) = &l.structure else { continue };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.3} → {:.3} | {:.3} → {:.3} | {}{} |",
            l.k,
            st.tried,
            st.accepted,
            st.flat,
            st.train.0,
            st.train.1,
            st.check.0,
            st.check.1,
            if st.kept { "kept" } else { "not kept" },
            if l.k == f.k {
                ", **shipped level**"
            } else {
                ""
            }
        );
    }
    let _ = writeln!(s);
}

/// "a → b" for a level's imitated and refined return (the imitated one alone when the
/// refined heads were not kept).
fn before_after(f: &FrontLevel, get: impl Fn(&front::Returns) -> Option<f64>) -> String {
    let before = fmt_reward(get(&f.imitated));
    match f.refined.as_ref().filter(|_| f.is_refined()) {
        Some(r) => format!("{before} → {}", fmt_reward(get(r))),
        None => before,
    }
}

/// The "Front" section: every level as a policy to ship, its size and its returns before
/// and after refinement, the pick rule and its verdicts.
fn render_front(s: &mut String, d: &Derived, ctx: &ReportContext) {
    if d.front.is_empty() {
        return;
    }
    let _ = writeln!(s, "## Front: size against return\n");
    let rule = match (&d.pick, d.level_choice) {
        (Some(p), _) => format!(
            "The level that ships is the smallest (by total feature size, then terms, then \
             nodes) whose mean return on the pick episodes ({}, `--pick-episodes`) is within \
             {tol} of the best level's (`--pick-tolerance`) and which the paired Wilcoxon \
             signed-rank test does not find worse than the best by more than {tol} (the test \
             of each episode's difference to the best plus {tol}, two-sided at {}; the table \
             gives its one-sided p-value, failing below {}), preferring the smallest such \
             level whose printed formula (`--digits`) takes its action at 99.9 % of the steps \
             of its own trajectories on the pick episodes and whose binary32 controller takes \
             it at every step (\"unstable\" otherwise): level {}, best level {}, runner-up \
             {}.{}",
            p.rule.episodes,
            p.rule.alpha,
            p.rule.alpha / 2.0,
            p.picked,
            p.best,
            p.runner_up
                .map_or("none (no other level passes)".to_owned(), |r| format!(
                    "level {r}"
                )),
            if p.unstable.is_empty() {
                String::new()
            } else {
                format!(
                    " Smaller levels passed but were unstable: {}.",
                    p.unstable
                        .iter()
                        .map(|l| format!("level {l}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            },
            tol = p.rule.tolerance,
        ),
        (None, LevelChoice::Evaluation) => "The level that ships is the best on the evaluation \
             episodes (the paper's rule; optimistic there)."
            .to_owned(),
        (None, LevelChoice::Validation) => "The level that ships is the best on the pick \
             episodes."
            .to_owned(),
    };
    let _ = writeln!(
        s,
        "Each simplification level as a policy of its own: its imitated heads, then (`→`) \
         its heads refined on return where they beat the imitated ones on the refinement \
         check episodes. Terms count every coefficient of every head (raw observations \
         included); nodes are the DAG nodes the policy computes. The pick episodes choose; \
         the held-out episodes ({}) chose nothing. {rule}\n",
        d.held_out
            .map_or("not run".to_owned(), |h| h.episodes.to_string())
    );
    if let Some(plot) = &ctx.front_plot {
        let _ = writeln!(s, "![held-out return against size]({plot})\n");
    }
    let _ = writeln!(
        s,
        "| k | total size | terms | nodes | imitation MSE | pick | held-out | p (worse) | |\n\
         |---|---|---|---|---|---|---|---|---|"
    );
    for f in &d.front {
        let p = d.level_policy(f.k);
        let (terms, nodes) = front::terms_and_nodes(p);
        let test = d.pick.as_ref().and_then(|pk| pk.test(f.k));
        let mut marks = Vec::new();
        if f.k == d.chosen {
            marks.push("**shipped**");
        }
        if d.pick.as_ref().is_some_and(|pk| pk.best == f.k) {
            marks.push("best");
        }
        if d.pick.as_ref().is_some_and(|pk| pk.runner_up == Some(f.k)) {
            marks.push("runner-up");
        }
        match test {
            Some(t) if !t.passes => marks.push("fails the rule"),
            Some(_) if marks.is_empty() => marks.push("passes"),
            _ => {}
        }
        if test.is_none() && d.pick.is_some() {
            marks.push("over the size limit");
        }
        if f.is_restructured() {
            marks.push("structure searched");
        }
        if f.agreement.is_some_and(|a| !a.stable()) {
            marks.push("unstable");
        }
        let _ = writeln!(
            s,
            "| {} | {} | {terms} | {nodes} | {:.6} | {} | {} | {} | {} |",
            f.k,
            front::total_size(p),
            f.mse,
            before_after(f, |r| r.pick_mean()),
            before_after(f, |r| r.held_out),
            test.map_or("–".to_owned(), |t| format!("{:.3}", t.p_value)),
            marks.join(", ")
        );
    }
    let _ = writeln!(s);
}

/// `agree` of `steps` as a percentage with 4 decimals, rounded down, so that only
/// agreement at every step reads 100 %.
fn percent(agree: usize, steps: usize) -> String {
    if steps == 0 {
        return "–".to_owned();
    }
    let ppm = (agree as u128 * 1_000_000) / steps as u128;
    format!("{}.{:04} %", ppm / 10_000, ppm % 10_000)
}

/// A score margin, to 4 significant digits.
fn fmt_margin(m: Option<f64>) -> String {
    m.map_or("–".to_owned(), |m| decimal(m, Digits::DEFAULT))
}

/// The "Printed formula and binary32 on the held-out episodes" section: the rule, each
/// comparison's counts, and a plain verdict per target.
fn render_agreement(s: &mut String, p: &PrintedCheck, b32: Option<&Agreement>) {
    if p.agreement.max_deviation.is_some() {
        return render_command_agreement(s, p, b32);
    }
    let e = p.agreement.episodes;
    let _ = writeln!(
        s,
        "## Printed formula and binary32 on the held-out episodes\n"
    );
    let d = p.digits;
    let _ = writeln!(
        s,
        "The rule: the formula `efs-codegen show --digits {d}` prints (every intercept, \
         coefficient and constant rounded to {d} significant digits, as a reader would type it \
         in) must take the shipped policy's action at no less than {:.1} % of the held-out \
         steps, and the binary32 controller (`emit --precision f32`) at every one. Both are \
         counted at every step of the shipped binary64 policy's own trajectories on the {} \
         held-out episodes ({e}). The margin is the shipped policy's best score minus its \
         second-best at a step: the smallest over the steps says how close it came to a tie.\n",
        100.0 * PRINTED_TARGET,
        e.count
    );
    let _ = writeln!(
        s,
        "| controller | steps compared | steps with another action | agreement | target | \
         smallest margin |\n|---|---|---|---|---|---|"
    );
    let row = |s: &mut String, name: &str, a: &Agreement, target: f64, want: &str| {
        let verdict = if a.meets(target) { "met" } else { "**missed**" };
        let _ = writeln!(
            s,
            "| {name} | {} | {} | {} | {want}: {verdict} | {} |",
            a.steps,
            a.differing,
            percent(a.steps - a.differing, a.steps),
            fmt_margin(a.min_margin)
        );
    };
    row(
        s,
        &format!("printed formula, {d} digits"),
        &p.agreement,
        PRINTED_TARGET,
        &format!("≥ {:.1} %", 100.0 * PRINTED_TARGET),
    );
    if let Some(b) = b32 {
        row(s, "binary32", b, BINARY32_TARGET, "100 %");
    }
    let _ = writeln!(s);
    let mut verdicts = Vec::new();
    if p.agreement.meets(PRINTED_TARGET) {
        verdicts.push(format!(
            "The printed formula meets its target: it takes another action at {} of {} steps.",
            p.agreement.differing, p.agreement.steps
        ));
    } else {
        verdicts.push(format!(
            "**The printed formula misses its target**: at {} of {} held-out steps \
             ({}) the {d}-digit formula takes another action than the shipped policy, so the \
             formula `show` prints is not this controller; print more digits (`show --digits`) \
             or read the exact numbers in `policy.json`. The cancellation ratios below say \
             which heads lose their decisions to rounding.",
            p.agreement.differing,
            p.agreement.steps,
            percent(p.agreement.differing, p.agreement.steps)
        ));
    }
    if let Some(b) = b32 {
        if b.meets(BINARY32_TARGET) {
            verdicts.push(
                "The binary32 controller meets its target: the same action at every step."
                    .to_owned(),
            );
        } else {
            verdicts.push(format!(
                "**The binary32 controller misses its target**: another action at {} of {} \
                 held-out steps, where two actions' scores were closer than binary32 rounding \
                 can tell apart.",
                b.differing, b.steps
            ));
        }
    }
    if p.kept > 0 {
        verdicts.push(format!(
            "{} feature(s) keep their constants unrounded: rounded, they would be another \
             feature of the same head.",
            p.kept
        ));
    }
    let _ = writeln!(s, "{}\n", verdicts.join(" "));
}

/// [`render_agreement`] for a continuous policy: steps whose commands stay within
/// [`COMMAND_TOLERANCE`] of the bounds' width, and the largest |Δa|.
fn render_command_agreement(s: &mut String, p: &PrintedCheck, b32: Option<&Agreement>) {
    let e = p.agreement.episodes;
    let d = p.digits;
    let _ = writeln!(
        s,
        "## Printed formula and binary32 on the held-out episodes\n"
    );
    let _ = writeln!(
        s,
        "The rule: the commands of the formula `efs-codegen show --digits {d}` prints (every \
         intercept, coefficient and constant rounded to {d} significant digits) must stay \
         within {} of each bound's width of the shipped policy's at no less than {:.1} % of \
         the held-out steps, and the binary32 controller's (`emit --precision f32`) at every \
         one. Both are compared at every step of the shipped binary64 policy's own \
         trajectories on the {} held-out episodes ({e}); |Δa| is the largest distance \
         between the two commands.\n",
        COMMAND_TOLERANCE,
        100.0 * PRINTED_TARGET,
        e.count
    );
    let _ = writeln!(
        s,
        "| controller | steps compared | steps beyond the tolerance | within | target | \
         largest \\|Δa\\| |\n|---|---|---|---|---|---|"
    );
    let row = |s: &mut String, name: &str, a: &Agreement, target: f64, want: &str| {
        let verdict = if a.meets(target) { "met" } else { "**missed**" };
        let _ = writeln!(
            s,
            "| {name} | {} | {} | {} | {want}: {verdict} | {} |",
            a.steps,
            a.differing,
            percent(a.steps - a.differing, a.steps),
            fmt_margin(a.max_deviation)
        );
    };
    row(
        s,
        &format!("printed formula, {d} digits"),
        &p.agreement,
        PRINTED_TARGET,
        &format!("≥ {:.1} %", 100.0 * PRINTED_TARGET),
    );
    if let Some(b) = b32 {
        row(s, "binary32", b, BINARY32_TARGET, "100 %");
    }
    let _ = writeln!(s);
    if !p.agreement.meets(PRINTED_TARGET) {
        let _ = writeln!(
            s,
            "**The printed formula misses its target**: its commands leave the tolerance at \
             {} of {} held-out steps, so the formula `show` prints is not this controller; \
             print more digits (`show --digits`) or read the exact numbers in `policy.json`.\n",
            p.agreement.differing, p.agreement.steps
        );
    }
    if b32.is_some_and(|b| !b.meets(BINARY32_TARGET)) {
        let _ = writeln!(
            s,
            "**The binary32 controller misses its target**: its commands leave the tolerance \
             at some held-out steps.\n"
        );
    }
}

/// The "Cancellation" section: each head's cancellation ratio over the behaviour data.
fn render_cancellation(s: &mut String, c: &Cancellation, actions: &[String]) {
    let _ = writeln!(s, "## Cancellation\n");
    let _ = writeln!(
        s,
        "Per head, Σ|cᵢ|·sd(fᵢ) / sd(score) over the {} rows of behaviour data the shipped \
         policy was fitted on (population standard deviations): 1 when the terms vary \
         together, large when large terms cancel to a small score. Rounding the coefficients \
         to a relative precision ε moves a score by up to about ratio·ε of its spread (4 \
         significant digits: ε ≤ 5·10⁻⁴). A score that does not vary has no ratio (–).\n",
        c.rows
    );
    let _ = writeln!(s, "| action | cancellation ratio |\n|---|---|");
    for (a, r) in c.ratios.iter().enumerate() {
        let ratio = r.map_or("–".to_owned(), |r| {
            decimal(r, Digits::new(3).unwrap_or_default())
        });
        let _ = writeln!(s, "| {} | {ratio} |", actions[a]);
    }
    let _ = writeln!(s);
}

/// The "Binary32 controller" section: the policy computed in `f32` on the evaluation
/// episodes, beside its binary64 return `reward`.
fn render_binary32(s: &mut String, b: &Binary32, reward: Option<f64>) {
    let _ = writeln!(s, "## Binary32 controller\n");
    let _ = writeln!(
        s,
        "The same policy as an `f32` controller computes it: the observation rounded to \
         binary32, every constant, coefficient and intercept rounded once, every operation in \
         binary32. Measured on the evaluation episodes above.\n"
    );
    let _ = writeln!(s, "| | |\n|---|---|");
    let _ = writeln!(
        s,
        "| binary32 mean return | {:.3} (binary64: {}) |",
        b.mean_return,
        fmt_reward(reward)
    );
    let _ = writeln!(
        s,
        "| steps compared | {} (every step of the binary64 policy's own trajectories) |",
        b.steps
    );
    if let Some(dev) = b.max_deviation {
        let _ = writeln!(
            s,
            "| steps with a command farther than {COMMAND_TOLERANCE} of the bounds' width | {} \
             ({:.4} %) |",
            b.differing,
            100.0 * b.disagreement()
        );
        let _ = writeln!(
            s,
            "| largest \\|Δa\\| | {} (binary32 command minus binary64 command) |\n",
            fmt_margin(Some(dev))
        );
        return;
    }
    let _ = writeln!(
        s,
        "| steps with another action | {} ({:.4} %) |",
        b.differing,
        100.0 * b.disagreement()
    );
    let _ = writeln!(
        s,
        "| smallest score margin | {} (the binary64 policy's best score minus its second-best) |\n",
        fmt_margin(b.min_margin)
    );
    let meaning = if b.differing == 0 {
        "The binary32 controller chose the binary64 policy's action at every compared step, so \
         on these episodes it follows the same trajectories; elsewhere, close to a decision \
         boundary, rounding can still tip a choice."
    } else {
        "At those steps two actions' scores were closer than binary32 rounding can tell apart, \
         so the controller chose differently; the binary32 mean return shows what that costs \
         in closed loop (trajectories diverge from the first differing step)."
    };
    let _ = writeln!(s, "{meaning}\n");
}

/// Renders the report. Timings are the only part that changes between identical runs.
pub fn render(d: &Derived, ctx: &ReportContext) -> String {
    let mut s = String::new();
    let meta = d.policy().policy();
    let _ = writeln!(s, "# EFS policy for `{}`\n", meta.env);
    let _ = writeln!(s, "Reproduce with:\n\n```sh\n{}\n```\n", ctx.command);
    render_summary(&mut s, d, ctx);
    if let Some(h) = &d.held_out {
        render_held_out(&mut s, h, d.reward(), ctx.teacher_reward);
    }
    if let Some(p) = &d.printed {
        render_agreement(&mut s, p, d.binary32_held_out.as_ref());
    }
    render_policy(&mut s, d);
    if let Some(c) = &d.cancellation {
        render_cancellation(&mut s, c, &meta.actions);
    }
    render_front(&mut s, d, ctx);
    if let Some(f) = d.front.get(d.chosen) {
        if let Some(r) = &f.refinement {
            render_refinement(&mut s, d, f, r);
        }
        render_structure(&mut s, d, f);
    }
    if let Some(b) = &d.binary32 {
        render_binary32(&mut s, b, d.reward());
    }
    render_simplification(&mut s, d);
    render_opsearch(&mut s, d);
    // A single round without DAgger is a plain choice among restarts.
    if let ([round], None) = (d.rounds.as_slice(), d.teacher_validation) {
        render_restarts(&mut s, round);
    } else if !d.rounds.is_empty() {
        render_dagger(&mut s, d);
    }
    render_evolution(&mut s, d);
    render_timings(&mut s, d);
    s
}

/// The "Summary" section: where the behaviour came from, the shipped level's return
/// beside the teacher's, its size and operators.
fn render_summary(s: &mut String, d: &Derived, ctx: &ReportContext) {
    let chosen = &d.levels[d.chosen];
    let _ = writeln!(s, "## Summary\n");
    let _ = writeln!(s, "| | |\n|---|---|");
    let _ = writeln!(s, "| behaviour | {} |", ctx.source);
    let _ = writeln!(s, "| data | {} |", ctx.data);
    if ctx.env.is_some() {
        let _ = writeln!(s, "| evaluation | {} |", ctx.evaluation);
        let _ = writeln!(s, "| protocol | {} |", ctx.protocol);
        let _ = writeln!(s, "| policy mean return | {} |", fmt_reward(d.reward()));
        let _ = writeln!(
            s,
            "| teacher mean return | {} |",
            fmt_reward(ctx.teacher_reward)
        );
        if let (Some(p), Some(t)) = (d.reward(), ctx.teacher_reward) {
            let verdict = if p > t {
                "yes"
            } else if p == t {
                "tie"
            } else {
                "no"
            };
            let _ = writeln!(s, "| beats the teacher | {verdict} ({:+.3}) |", p - t);
        }
    } else {
        let _ = writeln!(s, "| evaluation | none: imitation only (no environment) |");
    }
    let _ = writeln!(s, "| imitation MSE | {:.6} |", chosen.fitted.mse);
    let _ = writeln!(
        s,
        "| size | k = {}: at most {} evolved features per action, total feature size {} |",
        chosen.k, chosen.k, chosen.fitted.total_size
    );
    let ops: Vec<&str> = d.operators.iter().map(|o| o.name()).collect();
    let _ = writeln!(s, "| operator set | {} |", ops.join(", "));
    if let Some(allowed) = &d.allowed_operators {
        let names: Vec<&str> = allowed.iter().map(|o| o.name()).collect();
        let _ = writeln!(
            s,
            "| allowed operators | {} (the run could use no other) |",
            names.join(", ")
        );
    }
    let _ = writeln!(s, "| policy digest | `{}` |\n", d.policy().digest());
}

/// The "Policy" section: every action's score as intercept plus weighted features.
fn render_policy(s: &mut String, d: &Derived) {
    let policy = d.policy();
    let meta = policy.policy();
    let _ = writeln!(s, "## Policy\n");
    match policy.form().bounds() {
        Some(bounds) => {
            let clips: Vec<String> = bounds
                .iter()
                .zip(&meta.actions)
                .map(|(b, name)| {
                    format!(
                        "`{name}` to [{}, {}] (NaN gives {})",
                        literal(b.low),
                        literal(b.high),
                        literal(b.midpoint())
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "Each command is its score clipped to its bounds: {}.\n",
                clips.join(", ")
            );
        }
        None => {
            let _ = writeln!(s, "The action is the first index with the highest score.\n");
        }
    }
    let _ = writeln!(s, "```text");
    for (a, head) in policy.heads().iter().enumerate() {
        let _ = writeln!(
            s,
            "score[{a}] {} = {}",
            meta.actions[a],
            literal(policy.intercept(a))
        );
        for &(id, c) in head {
            let _ = writeln!(s, "    + ({}) * {}", literal(c), policy.factor(id));
        }
    }
    let _ = writeln!(s, "```\n");
    if let Some(r) = d.shipped_rewrites() {
        let _ = writeln!(
            s,
            "Exact rewrites (the same bits for every observation, in binary64 and binary32): \
             {r}.\n"
        );
    }
}

/// The "Simplification" section: the series of levels, the shipped one marked.
fn render_simplification(s: &mut String, d: &Derived) {
    let _ = writeln!(s, "## Simplification\n");
    let rule = match d.level_choice {
        LevelChoice::Validation => {
            "The shipped level is marked: the smallest good level on the pick episodes \
             (see Front), so the evaluation episodes' return did not choose it."
        }
        LevelChoice::Evaluation => {
            "The shipped level is marked: the best on the evaluation episodes (ties to fewer \
             features), the paper's rule, so its return there is optimistic (see the held-out \
             episodes)."
        }
    };
    let limit = d
        .max_total_size
        .map(|m| {
            format!(" Only levels of total feature size at most {m} could ship (`--max-size`).")
        })
        .unwrap_or_default();
    let _ = writeln!(
        s,
        "Each action's evolved features ranked by the p-value of their F statistic; level k refits \
         least squares on the observation variables plus the top k. {rule}{limit} The returns \
         here are the imitated fits'; the front has the refined ones.\n"
    );
    let validated = d.front.iter().any(|f| !f.imitated.pick.is_empty());
    if validated {
        let _ = writeln!(
            s,
            "| k | total feature size | imitation MSE | pick return | mean return | |\n\
             |---|---|---|---|---|---|"
        );
    } else {
        let _ = writeln!(
            s,
            "| k | total feature size | imitation MSE | mean return | |\n|---|---|---|---|---|"
        );
    }
    for l in &d.levels {
        let mark = if l.k == d.chosen { "**shipped**" } else { "" };
        let validation = if validated {
            let v = d.front.get(l.k).and_then(|f| f.imitated.pick_mean());
            format!(" {} |", fmt_reward(v))
        } else {
            String::new()
        };
        let _ = writeln!(
            s,
            "| {} | {} | {:.6} |{validation} {} | {mark} |",
            l.k,
            l.fitted.total_size,
            l.fitted.mse,
            fmt_reward(l.reward)
        );
    }
    let _ = writeln!(s);
}

/// The "Operator search" section, when the search ran: its progress and the ten best
/// operator sets.
fn render_opsearch(s: &mut String, d: &Derived) {
    let Some(search) = &d.opsearch else {
        return;
    };
    let _ = writeln!(s, "## Operator search\n");
    let _ = writeln!(
        s,
        "{} operator sets scored (each by a short EFS run: 2/5 of the generations, 1/5 of the \
         episodes, on seeds apart from the evaluation's){}. Best per GA generation: {}.\n",
        search.evaluated.len(),
        if d.allowed_operators.is_some() {
            ", every set within the allowed operators"
        } else {
            ""
        },
        search
            .best_per_generation
            .iter()
            .map(|f| format!("{f:.3}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut top = search.evaluated.clone();
    top.sort_by(|a, b| {
        b.fitness
            .total_cmp(&a.fitness)
            .then(a.chromosome.len().cmp(&b.chromosome.len()))
    });
    let _ = writeln!(s, "| fitness | operators |\n|---|---|");
    for sc in top.iter().take(10) {
        let names: Vec<&str> = sc.chromosome.ops().iter().map(|o| o.name()).collect();
        let _ = writeln!(s, "| {:.3} | {} |", sc.fitness, names.join(", "));
    }
    let _ = writeln!(s);
}

/// The "Restarts" section of a run with restarts and no DAgger: each restart's
/// validation score.
fn render_restarts(s: &mut String, round: &Round) {
    let _ = writeln!(s, "## Restarts\n");
    let _ = writeln!(
        s,
        "{} independent final evolutions. Each restart's simplification series was scored on \
         validation episodes (seeds apart from the evaluation's and the operator search's); \
         the restart with the best level ships, and its level is then chosen on the \
         evaluation episodes above. Score: the best level's mean return (without an \
         environment, minus its held-out imitation MSE).\n",
        round.restart_scores.len()
    );
    let _ = writeln!(s, "| restart | validation score | |\n|---|---|---|");
    for (i, v) in round.restart_scores.iter().enumerate() {
        let mark = if i == round.chosen_restart {
            "**shipped**"
        } else {
            ""
        };
        let _ = writeln!(s, "| {i} | {v:.3} | {mark} |");
    }
    let _ = writeln!(s);
}

/// The "DAgger rounds" section: why the rounds stopped, and each round's data and scores.
fn render_dagger(s: &mut String, d: &Derived) {
    let _ = writeln!(s, "## DAgger rounds\n");
    let _ = writeln!(
        s,
        "Round 0 evolves on the behaviour data; each later round runs the previous round's \
         best policy, labels every state it visits with the teacher, adds those rows to \
         the data and evolves again. Every round has {} independent evolutions, each \
         restart's simplification series scored on validation episodes (seeds apart from \
         the evaluation's, the operator search's and the rollouts'). The round and restart \
         with the best level ship, and the level is then chosen on the evaluation episodes \
         above. Score: the best level's mean return.\n",
        d.rounds[0].restart_scores.len()
    );
    if let Some(t) = d.teacher_validation {
        let last = d.rounds.len() - 1;
        let stop = match d.rounds.iter().position(|r| r.score() >= t) {
            Some(0) => "round 0 already matched it, so no DAgger round ran".to_owned(),
            Some(i) => format!("round {i} matched it, so the rounds stopped there"),
            None => format!("no round matched it, so all {last} DAgger rounds ran"),
        };
        let _ = writeln!(
            s,
            "The teacher scores {t:.3} on the validation episodes; DAgger stops once the \
             best policy so far matches it (relabelling then has nothing left to teach): \
             {stop}.\n"
        );
    }
    let _ = writeln!(
        s,
        "| round | rows | episodes | best restart | validation score | every restart | |\n\
         |---|---|---|---|---|---|---|"
    );
    for (i, r) in d.rounds.iter().enumerate() {
        let mark = if i == d.chosen_round {
            "**shipped**"
        } else {
            ""
        };
        let all: Vec<String> = r.restart_scores.iter().map(|v| format!("{v:.2}")).collect();
        let _ = writeln!(
            s,
            "| {i} | {} | {} | {} | {:.3} | {} | {mark} |",
            r.rows,
            r.episodes,
            r.chosen_restart,
            r.score(),
            all.join(", ")
        );
    }
    let _ = writeln!(s);
    if d.chosen_round > 0 {
        let r = &d.rounds[d.chosen_round];
        let _ = writeln!(
            s,
            "The shipped round evolved on {} rows from {} episodes: the simplification \
             levels above are refitted, and their imitation MSE measured, on those rows.\n",
            r.rows, r.episodes
        );
    }
}

/// The "Evolution" section: per action, the generation chosen by held-out error.
fn render_evolution(s: &mut String, d: &Derived) {
    let meta = d.policy().policy();
    let _ = writeln!(s, "## Evolution\n");
    let _ = writeln!(
        s,
        "| action | chosen generation | held-out MSE at 0 | held-out MSE chosen |\n|---|---|---|---|"
    );
    for (a, r) in d.evolution.regressors.iter().enumerate() {
        let _ = writeln!(
            s,
            "| {} | {} | {:.6} | {:.6} |",
            meta.actions[a], r.best_generation, r.holdout_mse[0], r.holdout_mse[r.best_generation]
        );
    }
    let _ = writeln!(s);
}

/// The "Time per stage" section (the only part of the report that varies between runs).
fn render_timings(s: &mut String, d: &Derived) {
    let _ = writeln!(s, "## Time per stage\n");
    let _ = writeln!(s, "| stage | seconds |\n|---|---|");
    for (stage, t) in &d.timings {
        let _ = writeln!(s, "| {stage} | {:.2} |", t.as_secs_f64());
    }
}
