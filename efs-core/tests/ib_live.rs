//! Statistical checks of the live Industrial Benchmark (its own generator, which cannot
//! reproduce the original's random stream) against the original simulator's numbers:
//! SPEC §9 (20 episodes per cell), the README table and the golden files.
//!
//! Tolerances are derived from the spread observed in the test itself: with `s` the
//! sample standard deviation of the 20 episode means (cost per step), a 20-episode mean
//! has standard error `s/√20`, and the difference of two independent 20-episode means
//! `s·√(2/20)`. We allow four such standard errors plus the rounding of the published
//! number (±0.05). Observed with this generator (seeds 0..20): zero action 139.562 /
//! 170.625 / 303.870 (s ≈ 0.30) against 139.5 / 170.6 / 303.9.

use std::path::Path;

use efs_core::env::Env;
use efs_core::env::ib::{
    ACTION_NAMES, IbConfig, IndustrialBenchmark, N_ACTIONS, NO_CHANGE_ACTION, reference,
};

const EPISODES: u64 = 20;
const STEPS: usize = 1000;
const REFERENCE_DIR: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../tests/reference/golden/industrial_benchmark"
);

/// An action choice: a discrete index or three continuous deltas.
enum Act {
    Discrete(usize),
    Continuous([f64; 3]),
}

/// Per-episode mean cost per step (steps 1..=1000, episode seeds `seed0 + 0..20`), and the
/// per-episode return with `reward_scale` 0.01 (Σ −cost/100).
fn run(
    setpoint: f64,
    stationary: bool,
    seed0: u64,
    mut policy: impl FnMut(usize, &mut u64) -> Act,
) -> (Vec<f64>, Vec<f64>) {
    let mut env = IndustrialBenchmark::new(IbConfig {
        setpoint,
        stationary,
        reward_scale: 0.01,
        ..IbConfig::default()
    })
    .unwrap();
    let mut obs = [0.0; 6];
    let mut rng = 0x00c0_ffee_u64;
    let mut means = Vec::new();
    let mut returns = Vec::new();
    for e in 0..EPISODES {
        env.reset(Some(seed0 + e), &mut obs);
        let (mut cost, mut ret) = (0.0, 0.0);
        for t in 0..STEPS {
            let r = match policy(t, &mut rng) {
                Act::Discrete(a) => env.step(a, &mut obs),
                Act::Continuous(a) => env.step_continuous(a, &mut obs),
            }
            .unwrap();
            let c = env.ib_state().cost;
            assert_eq!(r.reward, 0.01 * -c);
            assert_eq!(r.truncated, t + 1 == STEPS);
            assert!(!r.terminated);
            cost += c;
            ret += r.reward;
        }
        means.push(cost / STEPS as f64);
        returns.push(ret);
    }
    (means, returns)
}

fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

fn splitmix(s: &mut u64) -> u64 {
    let z = efs_core::seeds::splitmix(*s);
    *s = s.wrapping_add(efs_core::seeds::SPLITMIX_GAMMA);
    z
}

fn unit(s: &mut u64) -> f64 {
    (splitmix(s) >> 11) as f64 / (1u64 << 53) as f64
}

/// Four standard errors of the difference of two 20-episode means, plus the rounding of
/// the published value.
fn tolerance(s: f64) -> f64 {
    4.0 * s * (2.0 / EPISODES as f64).sqrt() + 0.05
}

#[test]
fn zero_action_matches_the_original() {
    for (p, expected) in [(10.0, 139.5), (50.0, 170.6), (100.0, 303.9)] {
        let (means, _) = run(p, true, 0, |_, _| Act::Discrete(NO_CHANGE_ACTION));
        let (m, s) = mean_std(&means);
        println!("p = {p}: zero action mean cost {m:.3} (episode std {s:.3}), original {expected}");
        assert!(s > 0.1 && s < 0.6, "episode std {s} (original ≈ 0.3)");
        assert!(
            (m - expected).abs() <= tolerance(s),
            "p = {p}: mean cost {m} vs {expected} ± {}",
            tolerance(s)
        );
    }
}

#[test]
fn random_policies_are_plausible() {
    // The original's random-policy numbers spread widely (episode std 26 to 144 per step),
    // so this only catches gross errors.
    let cases = [
        (10.0, 188.7, 187.0),
        (50.0, 296.6, 260.9),
        (100.0, 480.4, 455.9),
    ];
    for (p, discrete, continuous) in cases {
        let (means, _) = run(p, true, 100, |_, r| {
            Act::Discrete((splitmix(r) % 27) as usize)
        });
        let (m, s) = mean_std(&means);
        println!("p = {p}: random discrete {m:.1} (std {s:.1}), original {discrete}");
        assert!(
            (m - discrete).abs() <= tolerance(s),
            "p = {p}: {m} vs {discrete}"
        );
        let (means, _) = run(p, true, 200, |_, r| {
            Act::Continuous([0; 3].map(|_| 2.0 * unit(r) - 1.0))
        });
        let (m, s) = mean_std(&means);
        println!("p = {p}: random continuous {m:.1} (std {s:.1}), original {continuous}");
        assert!(
            (m - continuous).abs() <= tolerance(s),
            "p = {p}: {m} vs {continuous}"
        );
    }
}

#[test]
fn no_constant_action_beats_the_zero_action() {
    let mut results = Vec::new();
    assert_eq!(ACTION_NAMES.len(), N_ACTIONS);
    for (a, name) in ACTION_NAMES.iter().enumerate() {
        let (means, returns) = run(50.0, true, 0, |_, _| Act::Discrete(a));
        let (m, s) = mean_std(&means);
        let (ret, _) = mean_std(&returns);
        println!("{a:2} {name:22} mean cost {m:8.3} (std {s:7.3}) return Σ−cost/100 {ret:10.2}");
        // The return is the scaled sum of the same costs.
        assert!((ret + 10.0 * m).abs() < 1e-9 * m * 10.0);
        results.push((a, m, s, ret));
    }
    let zero = results[NO_CHANGE_ACTION];
    // The zero action is comparable to the original's 170.6 ...
    assert!((zero.1 - 170.6).abs() <= tolerance(zero.2));
    // ... and every other constant action is clearly worse (it drives a steering to a
    // bound): by more than 20 cost units per step, after four standard errors.
    for &(a, m, s, _) in &results {
        if a != NO_CHANGE_ACTION {
            let se = s / (EPISODES as f64).sqrt();
            assert!(m - 4.0 * se > zero.1 + 20.0, "{}: {m}", ACTION_NAMES[a]);
        }
    }
    let best = results.iter().max_by(|x, y| x.3.total_cmp(&y.3)).unwrap();
    assert_eq!(best.0, NO_CHANGE_ACTION);
    assert!(
        (best.3 + 1706.0).abs() < 10.0 * tolerance(zero.2),
        "best return {}",
        best.3
    );
}

/// The golden files' action sequences, run with the live generator: the golden episode's
/// mean cost must look like one more sample of the live episodes' distribution
/// (|golden − live mean| ≤ 4·s·√(1 + 1/20), a prediction interval for one new episode).
#[test]
fn golden_action_sequences_give_plausible_costs() {
    let dir = Path::new(REFERENCE_DIR);
    assert!(
        dir.join("manifest.json").is_file(),
        "the IB reference files are missing: expected {}",
        dir.display()
    );
    let mut files = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("csv") {
            continue;
        }
        files += 1;
        let traj = reference::read_trajectory(&path).unwrap();
        let params = reference::resolve_params(&path, &traj, &Default::default()).unwrap();
        let golden = traj.rows[1..].iter().map(|r| r.state[6]).sum::<f64>() / STEPS as f64;
        let actions: Vec<[f64; 3]> = traj.rows[1..].iter().map(|r| r.action).collect();
        let (means, _) = run(params.setpoint, params.stationary, 1000, |t, _| {
            Act::Continuous(actions[t])
        });
        let (m, s) = mean_std(&means);
        let bound = 4.0 * s * (1.0 + 1.0 / EPISODES as f64).sqrt();
        println!(
            "{}: golden {golden:.3}, live {m:.3} (std {s:.3}), bound {bound:.3}",
            path.display()
        );
        assert!((golden - m).abs() <= bound, "{}", path.display());
    }
    assert_eq!(files, 9);
}
