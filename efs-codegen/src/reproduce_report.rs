//! REPORT.md and the figures of `efs-codegen reproduce`: the paper's Tables 3–8 with its
//! numbers beside ours, and Figs. 6, 7 and 10 as SVG.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context as _, Result};
use efs_core::efs::derive::DeriveConfig;
use efs_core::stats::{Mark, mark, ranksums};

use crate::cli_reproduce::{
    DAGGER, ENVS, METHODS, RESTARTED_EFS, RESTARTS, RunResult, Settings, method_name,
    search_seconds,
};

/// What the report says about the invocation.
#[derive(Debug, Clone)]
pub struct Context {
    /// The command line.
    pub command: String,
    /// The settings.
    pub settings: Settings,
    /// Wall time of the whole invocation (including reused runs' loading).
    pub seconds: f64,
}

/// The paper's Table 3, per method key, in the column order of [`ENVS`].
fn paper_table3(key: &str) -> Option<[f64; 4]> {
    Some(match key {
        "efs" => [982.642, -81.572, -105.054, -1994.72],
        "gp" => [376.405, -525.27, -143.467, -2175.653],
        "linear" => [844.786, -784.058, -188.665, -2097.91],
        "tree" => [238.14, -87.955, -106.909, -2107.087],
        "knn" => [286.465, -89.584, -107.191, -2107.951],
        "network" => [303.455, -88.81, -106.606, -2103.837],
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

fn rewards(runs: &[RunResult], key: &str) -> Vec<f64> {
    runs.iter()
        .filter_map(|r| r.methods.get(key).map(|m| m.reward))
        .collect()
}

fn field(
    runs: &[RunResult],
    key: &str,
    f: impl Fn(&crate::cli_reproduce::MethodRun) -> Option<f64>,
) -> Vec<f64> {
    runs.iter()
        .filter_map(|r| r.methods.get(key).and_then(&f))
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

/// The files the figures were written to, relative to the output directory, per env.
#[derive(Debug, Default)]
pub struct Figures {
    /// (env, Fig. 7 reward box plot, Fig. 10 simplification curve, Fig. 6 imitation error).
    pub per_env: Vec<(String, String, String, String)>,
}

/// Draws the figures into `<out>/figures/`.
pub fn figures(out: &Path, by_env: &BTreeMap<String, Vec<RunResult>>) -> Result<Figures> {
    use efs_codegen::figures::{LineChartOptions, Series, box_plot, line_chart};
    let dir = out.join("figures");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut figs = Figures::default();
    for env in ENVS {
        let Some(runs) = by_env.get(env) else {
            continue;
        };
        let t = title(env);
        let groups: Vec<(String, Vec<f64>)> = METHODS
            .iter()
            .map(|(k, name)| (name.to_string(), rewards(runs, k)))
            .chain(std::iter::once((
                "EFS (all operators)".to_owned(),
                rewards(runs, "efs_all_ops"),
            )))
            .collect();
        let f7 = format!("figures/fig7-rewards-{env}.svg");
        box_plot(
            &out.join(&f7),
            &format!("{t}: mean return per run ({} runs)", runs.len()),
            "mean return over the evaluation episodes",
            &groups,
        )?;
        // Fig. 10: mean reward per k over runs.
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
            &format!("{t}: simplification (mean over runs, band: min to max)"),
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
        // Fig. 6: imitation error per generation, mean over runs and actions.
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
            &format!("{t}: imitation error per generation (mean over actions and runs)"),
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
        figs.per_env.push((env.to_owned(), f7, f10, f6));
    }
    Ok(figs)
}

/// Renders REPORT.md.
pub fn render(
    ctx: &Context,
    by_env: &BTreeMap<String, Vec<RunResult>>,
    figs: &Figures,
) -> Result<String> {
    let s = &ctx.settings;
    let envs: Vec<&str> = ENVS
        .iter()
        .copied()
        .filter(|e| by_env.contains_key(*e))
        .collect();
    let mut o = String::new();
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
                .filter(|(k, _)| k.as_str() != "network")
                .map(|(_, m)| m.seconds)
                .sum();
            let shared = r.methods.get("efs").map_or(0.0, search_seconds);
            let restarted = RESTARTED_EFS
                .iter()
                .filter(|(k, _)| r.methods.contains_key(*k))
                .count();
            own - shared * restarted as f64
        })
        .sum();
    let _ = writeln!(
        o,
        "Generated by `{}`. This invocation took {:.0} s ({:.1} min) of wall time; the runs \
         themselves (summed over runs and methods, the operator search once per run, possibly \
         in earlier resumed invocations) \
         {:.0} s{}.\n",
        ctx.command,
        ctx.seconds,
        ctx.seconds / 60.0,
        compute,
        if s.quick {
            " — **quick configuration: checks the machinery, the numbers are not the paper's protocol**"
        } else {
            ""
        }
    );
    let _ = writeln!(o, "## Protocol\n");
    let _ = writeln!(
        o,
        "- {} independent runs per environment. Run r records the shipped teacher \
         (`generated/teachers/<env>/`) for {} episodes (seeds 10000 + r·{} onwards), derives \
         with seed {} + r, and evaluates every method's final model on the same {} episodes \
         (seeds r·{} onwards); run 0's EFS is exactly `efs-codegen derive --env <env> \
         --restarts 1 --dagger 0` (the paper's protocol: one final evolution).",
        s.runs, s.data_episodes, s.data_episodes, s.seed, s.episodes, s.episodes
    );
    let _ = writeln!(
        o,
        "- EFS: {} generations, 10 features of size ≤ 8 per action, operator search (GA: \
         population {}, {} generations, fitness = mean return of an EFS with 2/5 of the \
         generations on 1/5 of the episodes), then the simplification series; the shipped \
         level is the one with the highest mean return (as `derive` does).",
        s.efs_generations, s.ga_population, s.ga_generations
    );
    // The validation and DAgger episodes are `derive`'s (DeriveConfig::paper's).
    let p = DeriveConfig::paper(None, 0);
    let _ = writeln!(
        o,
        "- {}: `derive`'s restarts alone (as `efs-codegen derive --dagger 0` ships it). The \
         same run's data and the operator set its search chose, then {RESTARTS} final \
         evolutions (restart 0 is the plain EFS run's); each restart's simplification series \
         is scored on {} validation episodes (seeds {} onwards), the best restart kept, and \
         its level chosen on the evaluation episodes. Its time includes EFS's operator search.",
        method_name("efs_restarts"),
        p.validation_episodes,
        grouped(p.validation_seed),
    );
    let _ = writeln!(
        o,
        "- {}: EFS as `efs-codegen derive` ships it by default. Its round 0 is the run of \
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
        method_name("efs_dagger"),
        method_name("efs_restarts"),
        p.dagger_episodes,
        grouped(p.dagger_seed),
    );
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

    // Table 3.
    let _ = writeln!(o, "## Table 3: mean return per method\n");
    let _ = writeln!(
        o,
        "Mean over runs of each run's mean return (± standard deviation over runs). The mark \
         compares the method's per-run returns with EFS's by a two-sided Wilcoxon rank-sum \
         test (normal approximation with tie correction) at 95%: `-` significantly worse \
         than EFS, `+` significantly better, `~` no significant difference (p in brackets). \
         The paper's number follows each of ours.\n"
    );
    let mut header = "| method |".to_owned();
    let mut rule = "|---|".to_owned();
    for e in &envs {
        let _ = write!(header, " {} | paper |", title(e));
        rule.push_str("---|---|");
    }
    let _ = writeln!(o, "{header}\n{rule}");
    for (key, name) in METHODS {
        let mut row = format!("| {name} |");
        for e in &envs {
            let runs = &by_env[*e];
            let v = rewards(runs, key);
            let m = if key == "efs" {
                String::new()
            } else {
                let efs = rewards(runs, "efs");
                match (mark(&efs, &v), ranksums(&v, &efs)) {
                    (Ok(mk), Ok(rs)) => format!(" {} (p {:.3})", mk.symbol(), rs.p_value),
                    _ => " (no test)".to_owned(),
                }
            };
            let paper = paper_table3(key).map(|p| p[env_col(e)]).unwrap_or(f64::NAN);
            let _ = write!(
                row,
                " {} ± {}{m} | {} |",
                num(mean(&v)),
                num(std(&v)),
                num(paper)
            );
        }
        let _ = writeln!(o, "{row}");
    }
    let _ = writeln!(o);
    // How often EFS beats its teacher.
    let efs_keys: Vec<&str> = std::iter::once("efs")
        .chain(RESTARTED_EFS.iter().map(|(k, _)| *k))
        .collect();
    let _ = writeln!(
        o,
        "EFS against its own teacher, run by run ({}):\n",
        efs_keys
            .iter()
            .map(|k| method_name(k))
            .collect::<Vec<_>>()
            .join(" / ")
    );
    for e in &envs {
        let runs = &by_env[*e];
        let counts = |cmp: fn(f64, f64) -> bool| {
            efs_keys
                .iter()
                .map(|key| {
                    runs.iter()
                        .filter(|r| match (r.methods.get(*key), r.methods.get("network")) {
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

    findings(&mut o, &envs, by_env);

    // Table 4.
    let _ = writeln!(
        o,
        "## Table 4: EFS with and without operator optimisation\n"
    );
    let _ = writeln!(
        o,
        "Without the search, EFS evolves with all 19 operators. Mark: the all-operator \
         variant against EFS with the search.\n"
    );
    let _ = writeln!(o, "{header}\n{rule}");
    for (key, name) in [
        ("efs", "EFS (operator search)"),
        ("efs_all_ops", "EFS (all 19 operators)"),
    ] {
        let mut row = format!("| {name} |");
        for e in &envs {
            let runs = &by_env[*e];
            let v = rewards(runs, key);
            let m = if key == "efs" {
                String::new()
            } else {
                match mark(&rewards(runs, "efs"), &v) {
                    Ok(mk) => format!(" {}", mk.symbol()),
                    Err(_) => String::new(),
                }
            };
            let paper = if key == "efs" {
                paper_table3("efs")
                    .map(|p| p[env_col(e)])
                    .unwrap_or(f64::NAN)
            } else {
                PAPER_NO_OPSEARCH[env_col(e)]
            };
            let _ = write!(row, " {}{m} | {} |", num(mean(&v)), num(paper));
        }
        let _ = writeln!(o, "{row}");
    }
    let _ = writeln!(o);
    let _ = writeln!(o, "Operator sets the search chose (run 0):\n");
    for e in &envs {
        if let Some(ops) = by_env[*e]
            .first()
            .and_then(|r| r.methods["efs"].operators.clone())
        {
            let _ = writeln!(o, "- {}: {}", title(e), ops.join(", "));
        }
    }
    let _ = writeln!(o);

    // Table 5.
    let _ = writeln!(o, "## Table 5: the simplification series\n");
    let _ = writeln!(
        o,
        "Mean return over runs of the policy refitted on the observations plus the top k \
         evolved features of each action (by p-value). k = 0 is the linear model on the raw \
         variables.\n"
    );
    let mut h5 = "| k |".to_owned();
    let mut r5 = "|---|".to_owned();
    for e in &envs {
        let _ = write!(h5, " {} | paper |", title(e));
        r5.push_str("---|---|");
    }
    let _ = writeln!(o, "{h5}\n{r5}");
    let k_max = envs
        .iter()
        .flat_map(|e| by_env[*e].iter().map(|r| r.levels.len()))
        .max()
        .unwrap_or(0)
        .max(11);
    for k in 0..k_max {
        let mut row = format!("| {k} |");
        for e in &envs {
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

    // Tables 6 and 7.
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
    let mut h6 = "| table | method |".to_owned();
    let mut r6 = "|---|---|".to_owned();
    for e in &envs {
        let _ = write!(h6, " {} | paper |", title(e));
        r6.push_str("---|---|");
    }
    let _ = writeln!(o, "{h6}\n{r6}");
    for (table, paper, get) in [
        (
            "6 (depth)",
            PAPER_DEPTH,
            (|m: &crate::cli_reproduce::MethodRun| m.depth.map(f64::from))
                as fn(&crate::cli_reproduce::MethodRun) -> Option<f64>,
        ),
        (
            "7 (weighted leaves)",
            PAPER_LEAVES,
            |m: &crate::cli_reproduce::MethodRun| m.weighted_leaves.map(|v| v as f64),
        ),
    ] {
        let rows = std::iter::once(("efs", Some(paper[0])))
            .chain(RESTARTED_EFS.iter().map(|(k, _)| (*k, None)))
            .chain(std::iter::once(("gp", Some(paper[1]))));
        for (key, paper) in rows {
            let mut row = format!("| {table} | {} |", method_name(key));
            for e in &envs {
                let v = field(&by_env[*e], key, get);
                let p = paper.map(|p| p[env_col(e)]).unwrap_or(f64::NAN);
                let _ = write!(row, " {} | {} |", num(mean(&v)), num(p));
            }
            let _ = writeln!(o, "{row}");
        }
    }
    let _ = writeln!(o);

    // Table 8.
    let _ = writeln!(o, "## Table 8: training time (seconds)\n");
    let _ = writeln!(
        o,
        "Wall time per run, mean over runs; runs were spread over the machine's cores, so \
         these are not single-threaded figures (see `cargo bench -p efs-core --bench \
         efs_evolve` for those). EFS and GP: the final evolution (for the rows with restarts, \
         all their final evolutions summed, over every DAgger round), and in brackets the \
         whole method with its operator search if it ran one (and, for EFS, the \
         simplification series with its evaluations). The network: its training time from \
         its card.\n"
    );
    let _ = writeln!(o, "{h6}\n{r6}");
    for (key, name) in METHODS {
        let mut row = format!("| 8 | {name} |");
        for e in &envs {
            let runs = &by_env[*e];
            let total = field(runs, key, |m| Some(m.seconds));
            let evo = field(runs, key, |m| m.evolution_seconds);
            let ours = if evo.is_empty() {
                num(mean(&total))
            } else {
                format!("{} ({})", num(mean(&evo)), num(mean(&total)))
            };
            let paper = match key {
                "efs" => num(PAPER_TIME[0][env_col(e)]),
                "gp" => num(PAPER_TIME[1][env_col(e)]),
                _ => "–".to_owned(),
            };
            let _ = write!(row, " {ours} | {paper} |");
        }
        let _ = writeln!(o, "{row}");
    }
    let _ = writeln!(o);

    // Imitation error.
    let _ = writeln!(o, "## Imitation error\n");
    let _ = writeln!(
        o,
        "MSE of each method's per-action scores to the indicator target on its run's \
         behaviour data, mean over runs.\n"
    );
    let mut hi = "| method |".to_owned();
    let mut ri = "|---|".to_owned();
    for e in &envs {
        let _ = write!(hi, " {} |", title(e));
        ri.push_str("---|");
    }
    let _ = writeln!(o, "{hi}\n{ri}");
    for (key, name) in METHODS.iter().filter(|(k, _)| *k != "network") {
        let mut row = format!("| {name} |");
        for e in &envs {
            let v = field(&by_env[*e], key, |m| m.imitation_mse);
            let _ = write!(row, " {:.5} |", mean(&v));
        }
        let _ = writeln!(o, "{row}");
    }
    let _ = writeln!(o);

    // Figures.
    let _ = writeln!(o, "## Figures\n");
    for (env, f7, f10, f6) in &figs.per_env {
        let _ = writeln!(o, "### {}\n", title(env));
        let _ = writeln!(o, "Fig. 7, mean return per run and method:\n\n![]({f7})\n");
        let _ = writeln!(o, "Fig. 10, the simplification curve:\n\n![]({f10})\n");
        let _ = writeln!(o, "Fig. 6, imitation error per generation:\n\n![]({f6})\n");
    }
    Ok(o)
}

/// Where EFS stands per environment, read off Table 3's tests: the methods it is
/// significantly ahead of, level with and behind; a memory-based baseline ahead of it is
/// said to be one (it keeps the behaviour data, where EFS keeps ten features per action).
fn findings(o: &mut String, envs: &[&str], by_env: &BTreeMap<String, Vec<RunResult>>) {
    let _ = writeln!(o, "### Where EFS stands\n");
    let _ = writeln!(
        o,
        "Read off Table 3's tests (EFS with the paper's protocol against each other method):\n"
    );
    for e in envs {
        let runs = &by_env[*e];
        let efs = rewards(runs, "efs");
        let mut groups: [(Mark, Vec<String>); 3] = [
            (Mark::Worse, Vec::new()),
            (Mark::Same, Vec::new()),
            (Mark::Better, Vec::new()),
        ];
        for (key, name) in METHODS.iter().filter(|(k, _)| *k != "efs") {
            let Ok(m) = mark(&efs, &rewards(runs, key)) else {
                continue;
            };
            let rows = runs.iter().map(|r| r.rows as f64).sum::<f64>() / runs.len() as f64;
            let label = match (m, *key) {
                (Mark::Better, "tree") => format!(
                    "{name} (unbounded: its leaves hold the ~{rows:.0} behaviour rows; \
                     imitation error {:.5})",
                    mean(&field(runs, key, |m| m.imitation_mse))
                ),
                (Mark::Better, "knn") => {
                    format!("{name} (keeps all ~{rows:.0} behaviour rows)")
                }
                (Mark::Better, "network") => format!("{name} (the teacher itself)"),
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
