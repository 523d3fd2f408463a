//! The continuous-control ports against Gymnasium's own trajectories
//! (`tests/reference/golden/continuous_control/`, made by
//! `tests/reference/golden/scripts/continuous_control.py`): every episode from its seeded
//! reset with the recorded float64 commands, every state, observation, reward and flag bit
//! for bit, through the registry's trait objects (`make` + `step_command`) and through the
//! library's replay (`reference::replay_continuous`, what `env check` runs).

use std::collections::HashMap;

use efs_env::reference::{ReplayPass, continuous_reference_dir, replay_continuous};
use efs_env::{EnvOptions, make};

/// The rows of a golden file, as maps from column name to cell.
fn rows(name: &str) -> Vec<HashMap<String, String>> {
    let path = continuous_reference_dir().unwrap().join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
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

/// Replays every row on `make(id)` through the `Env` trait; returns the number of steps
/// and the mismatches.
fn replay(file: &str, id: &str) -> (usize, Vec<String>) {
    let mut env = make(id, &EnvOptions::default()).unwrap();
    let states = env.state_names();
    let mut obs = vec![0.0; env.obs_dim()];
    let mut bad = Vec::new();
    let mut steps = 0;
    for row in rows(file) {
        let where_ = format!("{file} episode {} step {}", row["episode"], row["step"]);
        if row["step"] == "0" {
            env.reset(Some(row["reset_seed"].parse().unwrap()), &mut obs);
        } else {
            let r = env
                .step_command(&[f64_of(&row, "action")], &mut obs)
                .unwrap();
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
    let (steps, bad) = replay("pendulum.csv", "pendulum");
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
    let (steps, bad) = replay("mountaincar_continuous.csv", "mountaincar-continuous");
    assert_eq!(steps, 6221);
    assert!(
        bad.is_empty(),
        "{} mismatches:\n{}",
        bad.len(),
        bad[..bad.len().min(20)].join("\n")
    );
}

/// The library's replay (`env check`): three passes, every value exact.
#[test]
fn the_library_replay_is_exact() {
    let dir = continuous_reference_dir().unwrap();
    for (file, id, episodes, steps, n_values) in [
        ("pendulum.csv", "pendulum", 15, 3000, 5),
        (
            "mountaincar_continuous.csv",
            "mountaincar-continuous",
            10,
            6221,
            4,
        ),
    ] {
        let report = replay_continuous(dir.join(file)).unwrap();
        assert_eq!(report.env_id, id);
        assert_eq!((report.episodes, report.step_rows), (episodes, steps));
        assert!(report.is_exact(), "{report}");
        let per = report.pass(ReplayPass::PerStep).unwrap();
        assert_eq!(per.rows, steps);
        assert_eq!(per.compared(), steps * (n_values + 3), "{file}");
        let free = report.pass(ReplayPass::FreeRunning).unwrap();
        assert_eq!(free.rows, steps + episodes);
        let seeded = report.pass(ReplayPass::SeededReset).unwrap();
        assert_eq!(seeded.compared(), episodes * n_values);
    }
}

/// A wrong value is found and named; a discrete file is not a continuous one.
#[test]
fn the_library_replay_measures_deviations() {
    let dir = continuous_reference_dir().unwrap();
    let text = std::fs::read_to_string(dir.join("pendulum.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    // Line 3 is episode 0's first step: change its reward's last digit.
    let mut cells: Vec<String> = lines[2].split(',').map(str::to_string).collect();
    let reward: f64 = cells[6].parse().unwrap();
    cells[6] = format!("{:?}", f64::from_bits(reward.to_bits() + 1));
    lines[2] = cells.join(",");
    let report = efs_env::reference::replay_continuous_text("p.csv", &lines.join("\n")).unwrap();
    assert!(!report.is_exact());
    let per = report.pass(ReplayPass::PerStep).unwrap();
    let col = per.columns.iter().find(|c| c.column == "reward").unwrap();
    assert_eq!((col.mismatches, col.first_mismatch_line), (1, Some(3)));
    assert_eq!(report.total_mismatches(), 2, "{report}");
    let classic = efs_env::reference::classic_reference_dir()
        .unwrap()
        .join("mountaincar.csv");
    if classic.is_file() {
        assert!(replay_continuous(&classic).is_err());
    }
    let e = efs_env::reference::replay_continuous_text("x.csv", "episode,step\n0,0").unwrap_err();
    assert!(e.to_string().starts_with("x.csv:1:"), "{e}");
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
