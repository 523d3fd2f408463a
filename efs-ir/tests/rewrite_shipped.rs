//! The four shipped policies (`generated/<env>/policy.json`) rewritten by `efs_ir::rewrite`:
//! their binary64 and binary32 scores are bit-identical to the originals' on every state of
//! the vendored golden trajectories (`tests/reference/golden`) and on a few thousand
//! synthetic states (boundary values and wide random ones); since `derive` rewrites before it
//! writes, a second pass on them removes nothing (the test prints what it finds).

use std::path::{Path, PathBuf};

use efs_ir::policy::{ValidPolicy, load_policy};
use efs_ir::rewrite::rewrite;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// The observation rows of a golden CSV file: the columns named `columns`, in that order.
fn golden_states(file: &Path, columns: &[String]) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| {
        panic!(
            "{}: the vendored golden files are required: {e}",
            file.display()
        )
    });
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let index: Vec<usize> = columns
        .iter()
        .map(|c| {
            header
                .iter()
                .position(|h| h == c)
                .unwrap_or_else(|| panic!("{}: no column {c}", file.display()))
        })
        .collect();
    lines
        .map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            index
                .iter()
                .map(|&i| cells[i].parse::<f64>().expect("a number"))
                .collect()
        })
        .collect()
}

/// Every state of the environment's golden trajectories.
fn states_of(env: &str, policy: &ValidPolicy) -> Vec<Vec<f64>> {
    let golden = root().join("tests/reference/golden");
    if env == "industrial-benchmark" {
        let dir = golden.join("industrial_benchmark");
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .expect("the golden folder")
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "csv"))
            .collect();
        files.sort();
        let names = &policy.policy().observations;
        files.iter().flat_map(|f| golden_states(f, names)).collect()
    } else {
        let names: Vec<String> = (0..policy.n_obs()).map(|k| format!("obs{k}")).collect();
        golden_states(&golden.join(format!("classic_control/{env}.csv")), &names)
    }
}

/// Synthetic states: every component a boundary value, or spread over many magnitudes
/// around the golden states' scale (SplitMix64 from a fixed seed).
fn synthetic_states(n_obs: usize, count: usize) -> Vec<Vec<f64>> {
    const SPECIAL: &[f64] = &[
        0.0,
        -0.0,
        5e-324,
        -5e-324,
        1.0,
        -1.0,
        f64::MAX,
        -f64::MAX,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        1e-7,
        -1e-6,
        1e20,
        -1e-40,
    ];
    let mut state = 0x5eed_u64;
    let mut next = move || {
        state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    };
    (0..count)
        .map(|_| {
            (0..n_obs)
                .map(|_| {
                    let r = next();
                    if r % 4 == 0 {
                        SPECIAL[(r >> 8) as usize % SPECIAL.len()]
                    } else {
                        // A uniform in [-1, 1) times 10^e, e in -8..=3.
                        let u = (r >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0;
                        u * 10f64.powi((r % 12) as i32 - 8)
                    }
                })
                .collect()
        })
        .collect()
}

fn same64(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn same32(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

#[test]
fn shipped_policies_score_the_same_bits_after_rewriting() {
    let mut removed = Vec::new();
    for env in ["cartpole", "acrobot", "mountaincar", "industrial-benchmark"] {
        let file = root().join(format!("generated/{env}/policy.json"));
        let original = load_policy(&file).expect("the shipped policy loads");
        let r = rewrite(&original);
        let rewritten = &r.policy;
        let golden = states_of(env, &original);
        assert!(golden.len() > 1000, "{env}: {} golden states", golden.len());
        let states: Vec<Vec<f64>> = golden
            .iter()
            .cloned()
            .chain(synthetic_states(original.n_obs(), 5000))
            .collect();
        for obs in &states {
            let (a, b) = (original.scores(obs), rewritten.scores(obs));
            assert!(
                a.iter().zip(&b).all(|(&x, &y)| same64(x, y)),
                "{env} at {obs:?}: {a:?} became {b:?}"
            );
            let obs32: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
            let (a, b) = (original.scores_f32(&obs32), rewritten.scores_f32(&obs32));
            assert!(
                a.iter().zip(&b).all(|(&x, &y)| same32(x, y)),
                "{env} at {obs32:?} (f32): {a:?} became {b:?}"
            );
            assert_eq!(original.act(obs), rewritten.act(obs));
            assert_eq!(original.act_f32(obs), rewritten.act_f32(obs));
        }
        // The intercepts, coefficients and summation order are the file's.
        for (h, g) in original
            .policy()
            .heads
            .iter()
            .zip(&rewritten.policy().heads)
        {
            assert_eq!(h.intercept.to_bits(), g.intercept.to_bits());
            assert_eq!(h.coefficients, g.coefficients);
        }
        println!(
            "{env}: {} ({} golden and 5000 synthetic states)",
            r.stats,
            golden.len()
        );
        for (a, head) in rewritten.heads().iter().enumerate() {
            for (&(id, _), &(old, _)) in head.iter().zip(&original.heads()[a]) {
                let (before, after) = (original.formula(old), rewritten.formula(id));
                if before != after {
                    println!("    head {a}: {before}  →  {after}");
                }
            }
        }
        removed.push((env, r.stats.removed()));
        let text: Vec<String> = rewritten
            .live_nodes()
            .iter()
            .map(|&id| rewritten.formula(id))
            .collect();
        for pattern in ["min(theta1_dot, theta1_dot)", "max(position, position)"] {
            assert!(
                !text.iter().any(|t| t.contains(pattern)),
                "{env}: {pattern} is left"
            );
        }
    }
    // generated/ is derived with the pass on, so the shipped policies are already in
    // rewritten form: a second pass finds nothing (the pass is idempotent).
    for (env, n) in removed {
        assert_eq!(
            n, 0,
            "{env}: the shipped policy was not rewritten by derive"
        );
    }
}
