//! REPORT.md and the figures of `efs-codegen reproduce`: the paper's Tables 3–8 with its
//! numbers beside ours, and Figs. 6, 7 and 10 as SVG.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context as _, Result};
use efs_core::stats::{Mark, mark, ranksums};

use super::model::{DAGGER, ENVS, Method, MethodRun, RESTARTED_EFS, RESTARTS, RunResult, Settings};

/// What the report says about the invocation.
#[derive(Debug, Clone)]
pub struct Context {
    /// The command line.
    pub command: String,
    /// The settings.
    pub settings: Settings,
    /// Runs per environment (`--runs N`).
    pub runs: usize,
    /// Wall time of the whole invocation (including reused runs' loading; with `--render`,
    /// only the loading).
    pub seconds: f64,
}

/// The runs per environment id.
type ByEnv = BTreeMap<String, Vec<RunResult>>;

/// The paper's Table 3, per method, in the column order of [`ENVS`].
fn paper_table3(m: Method) -> Option<[f64; 4]> {
    Some(match m {
        Method::Efs => [982.642, -81.572, -105.054, -1994.72],
        Method::Gp => [376.405, -525.27, -143.467, -2175.653],
        Method::Linear => [844.786, -784.058, -188.665, -2097.91],
        Method::Tree => [238.14, -87.955, -106.909, -2107.087],
        Method::Knn => [286.465, -89.584, -107.191, -2107.951],
        Method::Network => [303.455, -88.81, -106.606, -2103.837],
        _ => return None,
    })
}

/// Table 4: EFS without operator optimisation.
const PAPER_NO_OPSEARCH: [f64; 4] = [268.772, -861.282, -117.352, -2030.8];

/// Table 5, rows k = 0..=10.
const PAPER_TABLE5: [[f64; 4]; 11] = [
    [838.6883, -770.961, -195.407, -2094.63],
    [832.0437, -775.208, -119.027, -2115.07],
    [610.118, -1000.14, -119.007, -2231.56],
    [609.8793, -992.318, -118.175, -2208.93],
    [614.0813, -84.2313, -107.378, -2141.03],
    [507.805, -87.3803, -106.857, -2106.96],
    [500.565, -80.7847, -108.048, -2213.42],
    [508.3603, -81.0543, -116.686, -2227.26],
    [939.5413, -81.0843, -108.468, -2178.19],
    [931.3643, -80.3657, -108.012, -2032.13],
    [981.6653, -81.0917, -104.921, -1992.19],
];

/// Tables 6, 7 and 8 (EFS, GP).
const PAPER_DEPTH: [[f64; 4]; 2] = [[8.0, 14.5, 23.0, 25.0], [18.767, 16.167, 34.9, 48.533]];
const PAPER_LEAVES: [[f64; 4]; 2] = [
    [120.0, 214.0, 295.0, 421.0],
    [415.1, 248.233, 597.267, 703.767],
];
const PAPER_TIME: [[f64; 4]; 2] = [
    [179.529, 50.481, 20.877, 1014.458],
    [49.947, 3.181, 7.795, 285.678],
];

fn env_col(env: &str) -> usize {
    ENVS.iter().position(|e| *e == env).unwrap_or(0)
}

fn title(env: &str) -> &'static str {
    match env {
        "cartpole" => "CartPole",
        "acrobot" => "Acrobot",
        "mountaincar" => "MountainCar",
        _ => "Industrial Benchmark",
    }
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.iter().sum::<f64>() / v.len() as f64
}

fn std(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

fn rewards(runs: &[RunResult], m: Method) -> Vec<f64> {
    runs.iter()
        .filter_map(|r| r.method(m).map(|m| m.reward))
        .collect()
}

fn field(runs: &[RunResult], m: Method, f: impl Fn(&MethodRun) -> Option<f64>) -> Vec<f64> {
    runs.iter()
        .filter_map(|r| r.method(m).and_then(&f))
        .collect()
}

/// A seed with its digits grouped by three (1 000 000).
fn grouped(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(' ');
        }
        out.push(c);
    }
    out
}

/// Three significant decimals, as the paper prints.
fn num(x: f64) -> String {
    if x.is_nan() {
        "–".to_owned()
    } else {
        format!("{x:.3}")
    }
}

/// A table's header and rule: the leading columns `first`, then one column per
/// environment, followed by the paper's if `paper`.
fn table_head(first: &[&str], envs: &[&str], paper: bool) -> String {
    let mut header = format!("| {} |", first.join(" | "));
    let mut rule = "|".to_owned() + &"---|".repeat(first.len());
    for e in envs {
        if paper {
            let _ = write!(header, " {} | paper |", title(e));
            rule.push_str("---|---|");
        } else {
            let _ = write!(header, " {} |", title(e));
            rule.push_str("---|");
        }
    }
    format!("{header}\n{rule}")
}

/// The files the figures were written to, relative to the output directory, per env.
#[derive(Debug, Default)]
pub struct Figures {
    /// (env, Fig. 7 reward box plot, Fig. 10 simplification curve, Fig. 6 imitation error).
    pub per_env: Vec<(String, String, String, String)>,
}

/// Draws the figures into `<out>/figures/`.
pub fn figures(out: &Path, by_env: &ByEnv) -> Result<Figures> {
    let dir = out.join("figures");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut figs = Figures::default();
    for env in ENVS {
        let Some(runs) = by_env.get(env) else {
            continue;
        };
        let f7 = fig7_rewards(out, env, runs)?;
        let f10 = fig10_simplification(out, env, runs)?;
        let f6 = fig6_imitation(out, env, runs)?;
        figs.per_env.push((env.to_owned(), f7, f10, f6));
    }
    Ok(figs)
}

/// Fig. 7: the mean return per run, a box per method.
fn fig7_rewards(out: &Path, env: &str, runs: &[RunResult]) -> Result<String> {
    let groups: Vec<(String, Vec<f64>)> = Method::ALL
        .iter()
        .map(|m| (m.name().to_string(), rewards(runs, *m)))
        // Shorter than Table 4's name, for the axis.
        .chain(std::iter::once((
            "EFS (all operators)".to_owned(),
            rewards(runs, Method::EfsAllOps),
        )))
        .collect();
    let f7 = format!("figures/fig7-rewards-{env}.svg");
    efs_codegen::figures::box_plot(
        &out.join(&f7),
        &format!("{}: mean return per run ({} runs)", title(env), runs.len()),
        "mean return over the evaluation episodes",
        &groups,
    )?;
    Ok(f7)
}

/// Fig. 10: mean reward per k over runs, with the paper's Table 5.
fn fig10_simplification(out: &Path, env: &str, runs: &[RunResult]) -> Result<String> {
    use efs_codegen::figures::{LineChartOptions, Series, line_chart};
    let k_max = runs.iter().map(|r| r.levels.len()).max().unwrap_or(0);
    let mut pts = Vec::new();
    let mut band = Vec::new();
    for k in 0..k_max {
        let v: Vec<f64> = runs
            .iter()
            .filter_map(|r| r.levels.get(k).map(|l| l.reward))
            .filter(|x| x.is_finite())
            .collect();
        if v.is_empty() {
            continue;
        }
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        pts.push((k as f64, mean(&v)));
        band.push((k as f64, lo, hi));
    }
    let paper: Vec<(f64, f64)> = PAPER_TABLE5
        .iter()
        .enumerate()
        .map(|(k, row)| (k as f64, row[env_col(env)]))
        .collect();
    let f10 = format!("figures/fig10-simplification-{env}.svg");
    line_chart(
        &out.join(&f10),
        &format!(
            "{}: simplification (mean over runs, band: min to max)",
            title(env)
        ),
        "k (evolved features kept per action)",
        "mean return",
        &[
            Series {
                name: "ours".into(),
                points: pts,
                band: Some(band),
            },
            Series {
                name: "paper (Table 5)".into(),
                points: paper,
                band: None,
            },
        ],
        &LineChartOptions::default(),
    )?;
    Ok(f10)
}

/// Fig. 6: imitation error per generation, mean over runs and actions.
fn fig6_imitation(out: &Path, env: &str, runs: &[RunResult]) -> Result<String> {
    use efs_codegen::figures::{LineChartOptions, Series, line_chart};
    let avg_curve = |get: &dyn Fn(&RunResult) -> &Vec<(f64, f64)>, hold: bool| {
        let g = runs.iter().map(|r| get(r).len()).min().unwrap_or(0);
        (0..g)
            .map(|i| {
                let v: Vec<f64> = runs
                    .iter()
                    .map(|r| {
                        let p = get(r)[i];
                        if hold { p.1 } else { p.0 }
                    })
                    .collect();
                (i as f64, mean(&v))
            })
            .collect::<Vec<_>>()
    };
    type Curve = fn(&RunResult) -> &Vec<(f64, f64)>;
    let (efs, gp): (Curve, Curve) = (|r| &r.efs_curve, |r| &r.gp_curve);
    let f6 = format!("figures/fig6-imitation-{env}.svg");
    line_chart(
        &out.join(&f6),
        &format!(
            "{}: imitation error per generation (mean over actions and runs)",
            title(env)
        ),
        "generation",
        "MSE to the indicator",
        &[("EFS", efs), ("GP", gp)]
            .into_iter()
            .flat_map(|(method, c)| {
                [("held-out", true), ("training", false)].map(|(set, held_out)| Series {
                    name: format!("{method} {set}"),
                    points: avg_curve(&c, held_out),
                    band: None,
                })
            })
            .collect::<Vec<_>>(),
        &LineChartOptions {
            y_log: true,
            ..LineChartOptions::default()
        },
    )?;
    Ok(f6)
}

/// Renders REPORT.md.
pub fn render(ctx: &Context, by_env: &ByEnv, figs: &Figures) -> Result<String> {
    let envs: Vec<&str> = ENVS
        .iter()
        .copied()
        .filter(|e| by_env.contains_key(*e))
        .collect();
    let mut o = String::new();
    header(&mut o, ctx, by_env);
    protocol(&mut o, ctx);
    table3(&mut o, &envs, by_env);
    against_teacher(&mut o, &envs, by_env);
    findings(&mut o, &envs, by_env);
    held_out(&mut o, &ctx.settings, &envs, by_env);
    table4(&mut o, &envs, by_env);
    table5(&mut o, &envs, by_env);
    tables6_7(&mut o, &envs, by_env);
    table8(&mut o, &envs, by_env);
    imitation(&mut o, &envs, by_env);
    figures_section(&mut o, figs);
    Ok(o)
}

/// The title, the command line and the time it took.
fn header(o: &mut String, ctx: &Context, by_env: &ByEnv) {
    let _ = writeln!(
        o,
        "# Reproducing the paper: EFS against GP and the baselines\n"
    );
    // The restarted rows charge themselves EFS's operator search, which ran once.
    let compute: f64 = by_env
        .values()
        .flatten()
        .map(|r| {
            let own: f64 = r
                .methods
                .iter()
                .filter(|(k, _)| k.as_str() != Method::Network.key())
                .map(|(_, m)| m.seconds)
                .sum();
            let shared = r.method(Method::Efs).map_or(0.0, MethodRun::search_seconds);
            let restarted = RESTARTED_EFS
                .iter()
                .filter(|v| r.method(v.method).is_some())
                .count();
            own - shared * restarted as f64
        })
        .sum();
    let _ = writeln!(
        o,
        "Generated by `{}`. This invocation took {:.0} s ({:.1} min) of wall time; the runs \
         themselves (summed over runs and methods, each method as Table 8 charges it, the \
         operator search once per run, possibly in earlier resumed invocations) \
         {:.0} s{}.\n",
        ctx.command,
        ctx.seconds,
        ctx.seconds / 60.0,
        compute,
        if ctx.settings.quick {
            " — **quick configuration: checks the machinery, the numbers are not the paper's protocol**"
        } else {
            ""
        }
    );
}

/// The protocol, one bullet per method family.
fn protocol(o: &mut String, ctx: &Context) {
    let s = &ctx.settings;
    let _ = writeln!(o, "## Protocol\n");
    let _ = writeln!(
        o,
        "- {} independent runs per environment. Run r records the shipped teacher \
         (`generated/teachers/<env>/`) for {} episodes (seeds 10000 + r·{} onwards), derives \
         with seed {} + r, and evaluates every method's final model on the same {} episodes \
         (seeds r·{} onwards); run 0's EFS is `efs-codegen derive --env <env> --restarts 1 \
         --dagger 0 --refine none --level-choice evaluation --simplification pvalue` (the \
         paper's protocol: one final evolution, the paper's simplification series, the level \
         chosen on the evaluation episodes, where `derive` by default makes sparse levels and \
         picks the smallest good one on the validation episodes).",
        ctx.runs, s.data_episodes, s.data_episodes, s.seed, s.episodes, s.episodes
    );
    let _ = writeln!(
        o,
        "- EFS: {} generations, 10 features of size ≤ 8 per action, operator search (GA: \
         population {}, {} generations, fitness = mean return of an EFS with 2/5 of the \
         generations on 1/5 of the episodes), then the simplification series; the shipped \
         level is the one with the highest mean return on the evaluation episodes (the \
         paper's rule).",
        s.efs_generations, s.ga_population, s.ga_generations
    );
    protocol_restarted(o, s);
    protocol_shipped(o, s);
    let _ = writeln!(
        o,
        "- GP: Koza-style tree GP (`efs_core::gp`), population {}, {} generations, maximum \
         height 25, {}.",
        s.gp_population,
        s.gp_generations,
        if s.gp_opsearch {
            "with its own operator search (the same GA with GP fitness)"
        } else {
            "with the operator set EFS's search chose in the same run (the same operator set \
             as EFS; `--gp-opsearch` gives GP a search of its own)"
        }
    );
    let _ = writeln!(
        o,
        "- Linear regression, CART regression tree (unbounded) and KNN (k = 5) as \
         scikit-learn's defaults; one regressor per action on the indicator target, argmax \
         over the scores, as EFS. The neural network is the teacher itself."
    );
    let _ = writeln!(
        o,
        "- CartPole runs to 1001 steps; the Industrial Benchmark at setpoint 50 for 1000 \
         steps with returns Σ −cost/100.\n"
    );
}

/// The protocol of the restarted EFS methods without `derive`'s shipping rules
/// ([`RESTARTED_EFS`]).
fn protocol_restarted(o: &mut String, s: &Settings) {
    // The validation and DAgger episodes are `derive`'s, the same for every run.
    let p = s.seeds(0);
    let _ = writeln!(
        o,
        "- {}: `derive`'s restarts alone (`efs-codegen derive --dagger 0 --refine none`, \
         its level chosen as in the paper). The same run's data and the operator set its \
         search chose, then {RESTARTS} final evolutions (restart 0 is the plain EFS run's); \
         each restart's simplification series is scored on {} validation episodes (seeds {} \
         onwards), the best restart kept, and its level chosen on the evaluation episodes. \
         Its time includes EFS's operator search.",
        Method::EfsRestarts.name(),
        p.validation.count,
        grouped(p.validation.first),
    );
    let _ = writeln!(
        o,
        "- {}: `derive`'s restarts and DAgger rounds (`efs-codegen derive --refine none`, \
         its level chosen as in the paper). Its round 0 is the run of \
         {} ({RESTARTS} restarts chosen on the validation episodes), then up to {DAGGER} DAgger \
         rounds: the previous round's best policy runs {} episodes (seeds {} onwards, \
         fresh ones each round), the teacher labels every state it visits, those rows join \
         the data and EFS evolves again with {RESTARTS} restarts. The round and restart with \
         the best validation score ship, and their level is chosen on the evaluation \
         episodes. The rounds stop early once the best policy so far scores at least the \
         teacher's mean return on the validation episodes. Its time includes EFS's operator \
         search, the teacher's validation episodes and the DAgger rollouts; its imitation \
         error is measured on the run's behaviour data (not on the aggregate a DAgger round \
         fitted on).",
        Method::EfsDagger.name(),
        Method::EfsRestarts.name(),
        p.dagger.count,
        grouped(p.dagger.first),
    );
}

/// The protocol of [`Method::EfsRefined`]: `derive`'s defaults.
fn protocol_shipped(o: &mut String, s: &Settings) {
    let p = s.seeds(0);
    let refine = s.refine_params();
    let structure = s.structure_params();
    let _ = writeln!(
        o,
        "- {}: EFS as `efs-codegen derive` ships it with its defaults. The run of {} \
         ({RESTARTS} restarts, up to {DAGGER} DAgger rounds) with `derive`'s sparse \
         simplification series (`--simplification stepwise`); then the reward refinement of \
         every level: intercepts and coefficients searched by CMA-ES on mean return over {} \
         refinement episodes (seeds {} onwards; at most {} candidates and {} environment \
         steps in all, shared in proportion to the levels' parameters, no time limit), the \
         features unchanged, kept only if they beat the imitated heads on {} check episodes \
         (seeds {} onwards); then the structure search of the levels of at most {} terms \
         smaller than the pick ({} mutations each, scored on the first {} refinement \
         episodes); the numbers stored at 4 significant digits; and the smallest good level \
         of that front picked on {} pick episodes (seeds {} onwards). Its return is the \
         shipped policy's on the evaluation episodes, which chose nothing for this row; its \
         imitation error is the shipped policy's on the run's behaviour data; its time \
         includes EFS's operator search, the DAgger rounds, the refinement and the structure \
         search.{}",
        Method::EfsRefined.name(),
        Method::EfsDagger.name(),
        p.refine.count,
        grouped(p.refine.first),
        refine.evaluations,
        grouped(refine.max_steps),
        p.refine_check.count,
        grouped(p.refine_check.first),
        structure.max_terms,
        structure.structures,
        structure.episodes,
        p.pick.count,
        grouped(p.pick.first),
        if s.quick {
            " (`--quick` shrinks the episodes and budgets; `derive`'s are 500 refinement, 300 \
             check and 1000 pick episodes, 3000 candidates and 300 mutations per level.)"
        } else {
            ""
        }
    );
}

/// Table 3: mean return per method, each tested against EFS.
fn table3(o: &mut String, envs: &[&str], by_env: &ByEnv) {
    let _ = writeln!(o, "## Table 3: mean return per method\n");
    let _ = writeln!(
        o,
        "Mean over runs of each run's mean return (± standard deviation over runs). The mark \
         compares the method's per-run returns with EFS's by a two-sided Wilcoxon rank-sum \
         test (normal approximation with tie correction) at 95%: `-` significantly worse \
         than EFS, `+` significantly better, `~` no significant difference (p in brackets). \
         The paper's number follows each of ours.\n"
    );
    let _ = writeln!(o, "{}", table_head(&["method"], envs, true));
    for m in Method::ALL {
        let mut row = format!("| {} |", m.name());
        for e in envs {
            let runs = &by_env[*e];
            let v = rewards(runs, m);
            let mk = if m == Method::Efs {
                String::new()
            } else {
                let efs = rewards(runs, Method::Efs);
                match (mark(&efs, &v), ranksums(&v, &efs)) {
                    (Ok(mk), Ok(rs)) => format!(" {} (p {:.3})", mk.symbol(), rs.p_value),
                    _ => " (no test)".to_owned(),
                }
            };
            let paper = paper_table3(m).map(|p| p[env_col(e)]).unwrap_or(f64::NAN);
            let _ = write!(
                row,
                " {} ± {}{mk} | {} |",
                num(mean(&v)),
                num(std(&v)),
                num(paper)
            );
        }
        let _ = writeln!(o, "{row}");
    }
    let _ = writeln!(o);
}

/// How often each EFS variant beats its teacher, run by run.
fn against_teacher(o: &mut String, envs: &[&str], by_env: &ByEnv) {
    let efs_methods: Vec<Method> = std::iter::once(Method::Efs)
        .chain(RESTARTED_EFS.iter().map(|v| v.method))
        .collect();
    let _ = writeln!(
        o,
        "EFS against its own teacher, run by run ({}):\n",
        efs_methods
            .iter()
            .map(|m| m.name())
            .collect::<Vec<_>>()
            .join(" / ")
    );
    for e in envs {
        let runs = &by_env[*e];
        let counts = |cmp: fn(f64, f64) -> bool| {
            efs_methods
                .iter()
                .map(|m| {
                    runs.iter()
                        .filter(|r| match (r.method(*m), r.method(Method::Network)) {
                            (Some(m), Some(n)) => cmp(m.reward, n.reward),
                            _ => false,
                        })
                        .count()
                        .to_string()
                })
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let _ = writeln!(
            o,
            "- {}: better in {} of {} runs, equal in {}.",
            title(e),
            counts(|a, b| a > b),
            runs.len(),
            counts(|a, b| a == b),
        );
    }
    let _ = writeln!(o);
}

/// Where EFS stands per environment, read off Table 3's tests: the methods it is
/// significantly ahead of, level with and behind; a memory-based baseline ahead of it is
/// said to be one (it keeps the behaviour data, where EFS keeps ten features per action).
fn findings(o: &mut String, envs: &[&str], by_env: &ByEnv) {
    let _ = writeln!(o, "### Where EFS stands\n");
    let _ = writeln!(
        o,
        "Read off Table 3's tests (EFS with the paper's protocol against each other method):\n"
    );
    for e in envs {
        let runs = &by_env[*e];
        let efs = rewards(runs, Method::Efs);
        let mut groups: [(Mark, Vec<String>); 3] = [
            (Mark::Worse, Vec::new()),
            (Mark::Same, Vec::new()),
            (Mark::Better, Vec::new()),
        ];
        for method in Method::ALL.into_iter().filter(|m| *m != Method::Efs) {
            let Ok(m) = mark(&efs, &rewards(runs, method)) else {
                continue;
            };
            let name = method.name();
            let rows = runs.iter().map(|r| r.rows as f64).sum::<f64>() / runs.len() as f64;
            let label = match (m, method) {
                (Mark::Better, Method::Tree) => format!(
                    "{name} (unbounded: its leaves hold the ~{rows:.0} behaviour rows; \
                     imitation error {:.5})",
                    mean(&field(runs, method, |m| m.imitation_mse))
                ),
                (Mark::Better, Method::Knn) => {
                    format!("{name} (keeps all ~{rows:.0} behaviour rows)")
                }
                (Mark::Better, Method::Network) => format!("{name} (the teacher itself)"),
                _ => name.to_string(),
            };
            if let Some(g) = groups.iter_mut().find(|(k, _)| *k == m) {
                g.1.push(label);
            }
        }
        let list = |v: &[String]| {
            if v.is_empty() {
                "none".to_owned()
            } else {
                v.join(", ")
            }
        };
        let _ = writeln!(
            o,
            "- {}. Ahead of: {}. Level with: {}. Behind: {}.",
            title(e),
            list(&groups[0].1),
            list(&groups[1].1),
            list(&groups[2].1)
        );
    }
    let _ = writeln!(o);
}

/// The methods measured on the held-out episodes, in table order.
const HELD_OUT_METHODS: [Method; 2] = [Method::EfsRefined, Method::Network];

/// The held-out episodes: EFS as `derive` ships it and the teacher on episodes that chose
/// nothing, beside their return on the protocol's evaluation episodes.
fn held_out(o: &mut String, s: &Settings, envs: &[&str], by_env: &ByEnv) {
    let h = s.seeds(0).held_out;
    let _ = writeln!(o, "## Held-out episodes\n");
    let _ = writeln!(
        o,
        "The tables above report each method on the protocol's evaluation episodes (run r: \
         {} episodes from seed r·{}), which for the EFS rows with the paper's rule also chose \
         the simplification level. Here {} and the teacher also run {} held-out episodes \
         (seeds {} to {}, the same for every run), which chose nothing in any row: the \
         return to expect on new episodes. Mean over runs of each run's mean return (± \
         standard deviation over runs; the teacher's held-out return is the same in every \
         run). The EFS row with the paper's protocol keeps it and is not measured here.\n",
        s.episodes,
        s.episodes,
        Method::EfsRefined.name(),
        h.count,
        grouped(h.first),
        grouped(h.first + h.count.saturating_sub(1) as u64),
    );
    for e in envs {
        let runs = &by_env[*e];
        let _ = writeln!(o, "### {}\n", title(e));
        let _ = writeln!(
            o,
            "| method | evaluation episodes | held-out episodes | terms / DAG nodes | runs |\n\
             |---|---|---|---|---|"
        );
        let mut unsized_runs = 0;
        for m in HELD_OUT_METHODS {
            let measured: Vec<&MethodRun> = runs
                .iter()
                .filter_map(|r| r.method(m))
                .filter(|x| x.held_out.is_some())
                .collect();
            let eval: Vec<f64> = measured.iter().map(|x| x.reward).collect();
            let held: Vec<f64> = measured.iter().filter_map(|x| x.held_out).collect();
            let sizes: Vec<(usize, usize)> = measured.iter().filter_map(|x| x.size).collect();
            let size = if m != Method::EfsRefined {
                "–".to_owned()
            } else if sizes.is_empty() {
                "not recorded".to_owned()
            } else {
                let terms: Vec<f64> = sizes.iter().map(|s| s.0 as f64).collect();
                let nodes: Vec<f64> = sizes.iter().map(|s| s.1 as f64).collect();
                format!("{} / {}", num(mean(&terms)), num(mean(&nodes)))
            };
            if m == Method::EfsRefined {
                unsized_runs = measured.len() - sizes.len();
            }
            let _ = writeln!(
                o,
                "| {} | {} ± {} | {} ± {} | {size} | {} |",
                m.name(),
                num(mean(&eval)),
                num(std(&eval)),
                num(mean(&held)),
                num(std(&held)),
                measured.len()
            );
        }
        if unsized_runs > 0 {
            let _ = writeln!(
                o,
                "\n{unsized_runs} of these runs predate `derive`'s front (their files record no \
                 size): they ran its earlier defaults, the paper's p-value series with the \
                 level chosen on 100 validation episodes and no structure search, and the size \
                 is the mean over the runs that record one. Run `reproduce` without \
                 `--render` to measure them with today's."
            );
        }
        let refined = field(runs, Method::EfsRefined, |m| {
            m.refined.map(|k| f64::from(u8::from(k)))
        });
        let _ = writeln!(
            o,
            "\nThe refined heads shipped in {} of {} runs (otherwise the imitated ones did).\n",
            refined.iter().filter(|k| **k > 0.0).count(),
            refined.len()
        );
    }
}

/// Table 4: EFS with and without the operator search, and the sets the search chose.
fn table4(o: &mut String, envs: &[&str], by_env: &ByEnv) {
    let _ = writeln!(
        o,
        "## Table 4: EFS with and without operator optimisation\n"
    );
    let _ = writeln!(
        o,
        "Without the search, EFS evolves with all 19 operators. Mark: the all-operator \
         variant against EFS with the search.\n"
    );
    let _ = writeln!(o, "{}", table_head(&["method"], envs, true));
    for m in [Method::Efs, Method::EfsAllOps] {
        let name = match m {
            Method::Efs => "EFS (operator search)",
            _ => m.name(),
        };
        let mut row = format!("| {name} |");
        for e in envs {
            let runs = &by_env[*e];
            let v = rewards(runs, m);
            let (mk, paper) = if m == Method::Efs {
                let paper = paper_table3(Method::Efs)
                    .map(|p| p[env_col(e)])
                    .unwrap_or(f64::NAN);
                (String::new(), paper)
            } else {
                let mk = match mark(&rewards(runs, Method::Efs), &v) {
                    Ok(mk) => format!(" {}", mk.symbol()),
                    Err(_) => String::new(),
                };
                (mk, PAPER_NO_OPSEARCH[env_col(e)])
            };
            let _ = write!(row, " {}{mk} | {} |", num(mean(&v)), num(paper));
        }
        let _ = writeln!(o, "{row}");
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "Operator sets the search chose (run 0):\n");
    for e in envs {
        if let Some(ops) = by_env[*e]
            .first()
            .and_then(|r| r.methods[Method::Efs.key()].operators.clone())
        {
            let _ = writeln!(o, "- {}: {}", title(e), ops.join(", "));
        }
    }
    let _ = writeln!(o);
}

/// Table 5: the simplification series.
fn table5(o: &mut String, envs: &[&str], by_env: &ByEnv) {
    let _ = writeln!(o, "## Table 5: the simplification series\n");
    let _ = writeln!(
        o,
        "Mean return over runs of the policy refitted on the observations plus the top k \
         evolved features of each action (by p-value). k = 0 is the linear model on the raw \
         variables.\n"
    );
    let _ = writeln!(o, "{}", table_head(&["k"], envs, true));
    let k_max = envs
        .iter()
        .flat_map(|e| by_env[*e].iter().map(|r| r.levels.len()))
        .max()
        .unwrap_or(0)
        .max(11);
    for k in 0..k_max {
        let mut row = format!("| {k} |");
        for e in envs {
            let v: Vec<f64> = by_env[*e]
                .iter()
                .filter_map(|r| r.levels.get(k).map(|l| l.reward))
                .collect();
            let paper = PAPER_TABLE5
                .get(k)
                .map(|p| p[env_col(e)])
                .unwrap_or(f64::NAN);
            let ours = if v.is_empty() {
                "–".to_owned()
            } else {
                format!("{} ({} runs)", num(mean(&v)), v.len())
            };
            let _ = write!(row, " {ours} | {} |", num(paper));
        }
        let _ = writeln!(o, "{row}");
    }
    let _ = writeln!(o);
}

/// Tables 6 and 7: depth and weighted leaves of EFS's variants and GP.
fn tables6_7(o: &mut String, envs: &[&str], by_env: &ByEnv) {
    let _ = writeln!(
        o,
        "## Tables 6 and 7: depth and weighted number of leaf nodes\n"
    );
    let _ = writeln!(
        o,
        "Measured on the shipped policy of each run, summed over the per-action regressors, \
         mean over runs. A regressor is the forest of its terms (for GP one tree; for EFS \
         the evolved features and raw variables with a non-zero coefficient — the linear \
         combination adds no level). **Depth** of a regressor: the longest root-to-leaf \
         path of its deepest term, in nodes (a variable alone has depth 1). **Weighted \
         number of leaf nodes**: the sum over every leaf occurrence (the expression expanded \
         as a tree) of its depth, the root at depth 1.\n"
    );
    let _ = writeln!(o, "{}", table_head(&["table", "method"], envs, true));
    type Get = fn(&MethodRun) -> Option<f64>;
    let tables: [(&str, [[f64; 4]; 2], Get); 2] = [
        ("6 (depth)", PAPER_DEPTH, |m| m.depth.map(f64::from)),
        ("7 (weighted leaves)", PAPER_LEAVES, |m| {
            m.weighted_leaves.map(|v| v as f64)
        }),
    ];
    for (table, paper, get) in tables {
        let rows = std::iter::once((Method::Efs, Some(paper[0])))
            .chain(RESTARTED_EFS.iter().map(|v| (v.method, None)))
            .chain(std::iter::once((Method::Gp, Some(paper[1]))));
        for (m, paper) in rows {
            let mut row = format!("| {table} | {} |", m.name());
            for e in envs {
                let v = field(&by_env[*e], m, get);
                let p = paper.map(|p| p[env_col(e)]).unwrap_or(f64::NAN);
                let _ = write!(row, " {} | {} |", num(mean(&v)), num(p));
            }
            let _ = writeln!(o, "{row}");
        }
    }
    let _ = writeln!(o);
}

/// Table 8: training time.
fn table8(o: &mut String, envs: &[&str], by_env: &ByEnv) {
    let _ = writeln!(o, "## Table 8: training time (seconds)\n");
    let _ = writeln!(
        o,
        "Wall time per run, mean over runs; runs were spread over the machine's cores, so \
         these are not single-threaded figures (see `cargo bench -p efs-core --bench \
         efs_evolve` for those). EFS and GP: the final evolution (for the rows with restarts, \
         all their final evolutions summed, over every DAgger round), and in brackets the \
         whole method with its operator search if it ran one (and, for EFS, the \
         simplification series with its evaluations). EFS with DAgger: what its own derive \
         spends up to its level choice (a run computes it from the derive of EFS as derive \
         ships it, which runs the same evolution and DAgger rounds). The network: its \
         training time from its card.\n"
    );
    let _ = writeln!(o, "{}", table_head(&["table", "method"], envs, true));
    for m in Method::ALL {
        let mut row = format!("| 8 | {} |", m.name());
        for e in envs {
            let runs = &by_env[*e];
            let total = field(runs, m, |m| Some(m.seconds));
            let evo = field(runs, m, |m| m.evolution_seconds);
            let ours = if evo.is_empty() {
                num(mean(&total))
            } else {
                format!("{} ({})", num(mean(&evo)), num(mean(&total)))
            };
            let paper = match m {
                Method::Efs => num(PAPER_TIME[0][env_col(e)]),
                Method::Gp => num(PAPER_TIME[1][env_col(e)]),
                _ => "–".to_owned(),
            };
            let _ = write!(row, " {ours} | {paper} |");
        }
        let _ = writeln!(o, "{row}");
    }
    let _ = writeln!(o);
}

/// The imitation error of every method but the teacher.
fn imitation(o: &mut String, envs: &[&str], by_env: &ByEnv) {
    let _ = writeln!(o, "## Imitation error\n");
    let _ = writeln!(
        o,
        "MSE of each method's per-action scores to the indicator target on its run's \
         behaviour data, mean over runs.\n"
    );
    let _ = writeln!(o, "{}", table_head(&["method"], envs, false));
    for m in Method::ALL.into_iter().filter(|m| *m != Method::Network) {
        let mut row = format!("| {} |", m.name());
        for e in envs {
            let v = field(&by_env[*e], m, |m| m.imitation_mse);
            let _ = write!(row, " {:.5} |", mean(&v));
        }
        let _ = writeln!(o, "{row}");
    }
    let _ = writeln!(o);
}

/// The figures, per environment.
fn figures_section(o: &mut String, figs: &Figures) {
    let _ = writeln!(o, "## Figures\n");
    for (env, f7, f10, f6) in &figs.per_env {
        let _ = writeln!(o, "### {}\n", title(env));
        let _ = writeln!(o, "Fig. 7, mean return per run and method:\n\n![]({f7})\n");
        let _ = writeln!(o, "Fig. 10, the simplification curve:\n\n![]({f10})\n");
        let _ = writeln!(o, "Fig. 6, imitation error per generation:\n\n![]({f6})\n");
    }
}
