//! The continuous-control ports against Gymnasium's own trajectories
//! (`tests/reference/golden/continuous_control/`, made by
//! `tests/reference/golden/scripts/continuous_control.py`): every episode from its seeded
//! reset with the recorded float64 commands, every state, observation, reward and flag bit
//! for bit.

use std::collections::HashMap;

use efs_env::StepResult;
use efs_env::mountaincar_continuous::MountainCarContinuous;
use efs_env::pendulum::Pendulum;

/// The rows of a golden file, as maps from column name to cell.
fn rows(name: &str) -> Vec<HashMap<String, String>> {
    let path = format!(
        "{}/../tests/reference/golden/continuous_control/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .map(|(h, c)| (h.to_string(), c.to_string()))
                .collect()
        })
        .collect()
}

fn f64_of(row: &HashMap<String, String>, col: &str) -> f64 {
    row[col]
        .parse()
        .unwrap_or_else(|_| panic!("{col}: `{}`", row[col]))
}

/// An environment as the replay drives it.
trait Continuous {
    fn reset(&mut self, seed: u64, obs: &mut [f64]);
    fn step(&mut self, a: f64, obs: &mut [f64]) -> StepResult;
    fn state(&self) -> [f64; 2];
}

impl Continuous for Pendulum {
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        Pendulum::reset(self, Some(seed), obs)
    }
    fn step(&mut self, a: f64, obs: &mut [f64]) -> StepResult {
        Pendulum::step(self, a, obs).unwrap()
    }
    fn state(&self) -> [f64; 2] {
        Pendulum::state(self)
    }
}

impl Continuous for MountainCarContinuous {
    fn reset(&mut self, seed: u64, obs: &mut [f64]) {
        MountainCarContinuous::reset(self, Some(seed), obs)
    }
    fn step(&mut self, a: f64, obs: &mut [f64]) -> StepResult {
        MountainCarContinuous::step(self, a, obs).unwrap()
    }
    fn state(&self) -> [f64; 2] {
        MountainCarContinuous::state(self)
    }
}

/// Replays every row; returns the number of steps and the mismatches.
fn replay(
    file: &str,
    env: &mut dyn Continuous,
    states: [&str; 2],
    n_obs: usize,
) -> (usize, Vec<String>) {
    let mut obs = vec![0.0; n_obs];
    let mut bad = Vec::new();
    let mut steps = 0;
    for row in rows(file) {
        let where_ = format!("{file} episode {} step {}", row["episode"], row["step"]);
        if row["step"] == "0" {
            env.reset(row["reset_seed"].parse().unwrap(), &mut obs);
        } else {
            let r = env.step(f64_of(&row, "action"), &mut obs);
            steps += 1;
            let reward = f64_of(&row, "reward");
            if r.reward.to_bits() != reward.to_bits() {
                bad.push(format!("{where_}: reward {} != {reward}", r.reward));
            }
            let flags = (r.terminated as u8, r.truncated as u8);
            let want = (
                row["terminated"].parse().unwrap(),
                row["truncated"].parse().unwrap(),
            );
            if flags != want {
                bad.push(format!("{where_}: flags {flags:?} != {want:?}"));
            }
        }
        for (k, s) in states.iter().enumerate() {
            let want = f64_of(&row, &format!("after_{s}"));
            let got = env.state()[k];
            if got.to_bits() != want.to_bits() {
                bad.push(format!("{where_}: {s} {got:e} != {want:e}"));
            }
        }
        for (k, o) in obs.iter().enumerate() {
            let want: f32 = row[&format!("obs{k}")].parse().unwrap();
            if (*o as f32).to_bits() != want.to_bits() {
                bad.push(format!("{where_}: obs{k} {o:e} != {want:e}"));
            }
        }
    }
    (steps, bad)
}

#[test]
fn pendulum_replays_gymnasium_bit_for_bit() {
    let (steps, bad) = replay(
        "pendulum.csv",
        &mut Pendulum::new(),
        ["theta", "theta_dot"],
        3,
    );
    assert_eq!(steps, 15 * 200);
    assert!(
        bad.is_empty(),
        "{} mismatches:\n{}",
        bad.len(),
        bad[..bad.len().min(20)].join("\n")
    );
}

#[test]
fn mountaincar_continuous_replays_gymnasium_bit_for_bit() {
    let (steps, bad) = replay(
        "mountaincar_continuous.csv",
        &mut MountainCarContinuous::new(),
        ["position", "velocity"],
        2,
    );
    assert!(steps > 5000, "{steps}");
    assert!(
        bad.is_empty(),
        "{} mismatches:\n{}",
        bad.len(),
        bad[..bad.len().min(20)].join("\n")
    );
}

/// The vendored files are what Gymnasium makes now: the generator, run with the bridge's
/// interpreter (`EFS_PYTHON`, gymnasium 1.4.0), writes them byte for byte.
#[test]
fn the_goldens_are_gymnasiums_output() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = std::env::temp_dir().join(format!("efs-ccc-{}", std::process::id()));
    let status = std::process::Command::new(efs_env::gym::default_python())
        .arg(root.join("tests/reference/golden/scripts/continuous_control.py"))
        .arg(&out)
        .status()
        .expect("python (set EFS_PYTHON to an interpreter with gymnasium 1.4.0)");
    assert!(status.success());
    for f in ["pendulum.csv", "mountaincar_continuous.csv"] {
        let made = std::fs::read(out.join(f)).unwrap();
        let vendored = std::fs::read(
            root.join("tests/reference/golden/continuous_control")
                .join(f),
        )
        .unwrap();
        assert!(made == vendored, "{f}: the generator writes another file");
    }
    let _ = std::fs::remove_dir_all(&out);
}
