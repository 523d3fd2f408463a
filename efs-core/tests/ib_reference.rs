//! Bit-exact replay of the golden Industrial Benchmark trajectories
//! (`tests/reference/golden/industrial_benchmark/`, vendored in the repository).

use std::path::{Path, PathBuf};

use efs_core::env::ib::reference::{
    self, IbParamSource, IbRefError, IbReplayOptions, parse_trajectory, replay_trajectory,
    resolve_params,
};
use efs_core::env::ib::{IbDraw, IbDrawError, STATE_DIM};

const REFERENCE_DIR: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../tests/reference/golden/industrial_benchmark"
);

const GOLDEN: [&str; 9] = [
    "ib_p000_discrete.csv",
    "ib_p010_discrete.csv",
    "ib_p050_discrete.csv",
    "ib_p100_discrete.csv",
    "ib_p050_continuous.csv",
    "ib_p020_continuous_wide.csv",
    "ib_p050_zero.csv",
    "ib_p080_push_fatigue.csv",
    "ib_p050_nonstationary_continuous.csv",
];

fn golden(name: &str) -> PathBuf {
    let path = Path::new(REFERENCE_DIR).join(name);
    assert!(
        path.is_file(),
        "golden IB file {} is missing: the tests need the vendored \
         tests/reference/golden/industrial_benchmark",
        path.display()
    );
    path
}

fn manifest() -> serde_json::Value {
    let path = golden("manifest.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn manifest_entry<'a>(m: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    m["files"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["file"] == name)
        .unwrap_or_else(|| panic!("{name} not in the manifest"))
}

#[test]
fn every_golden_file_replays_bit_for_bit() {
    let m = manifest();
    let mut total_values = 0;
    for name in GOLDEN {
        let report = reference::replay(&golden(name)).unwrap();
        let entry = manifest_entry(&m, name);
        println!("{report}");
        assert_eq!(report.draw_failure, None, "{name}");
        assert_eq!(report.rows, 1001, "{name}");
        assert_eq!(report.rows_compared, 1001, "{name}");
        assert_eq!(report.values_compared, 1001 * STATE_DIM, "{name}");
        for c in &report.columns {
            assert_eq!(c.differing, 0, "{name}: column {} differs: {c:?}", c.column);
            assert_eq!(c.max_abs, 0.0, "{name}: {}", c.column);
        }
        assert_eq!(report.action_index_mismatches, 0, "{name}");
        assert!(report.is_exact(), "{name}");
        assert_eq!(
            report.params.setpoint,
            entry["setpoint"].as_f64().unwrap(),
            "{name}"
        );
        assert_eq!(report.params.setpoint_source, IbParamSource::Manifest);
        assert_eq!(
            report.params.stationary,
            entry["stationary_setpoint"].as_bool().unwrap(),
            "{name}"
        );
        assert_eq!(
            report.alpha_draws as u64,
            entry["alpha_normal_draws"].as_u64().unwrap(),
            "{name}"
        );
        // Summing the (bit-identical) costs in step order gives the manifest's sum up to the
        // summation order of the generator.
        let sum = entry["sum_cost_steps_1_to_N"].as_f64().unwrap();
        assert_eq!(report.replayed_sum_cost, report.recorded_sum_cost, "{name}");
        assert!(
            (report.replayed_sum_cost - sum).abs() <= 1e-9 * sum,
            "{name}"
        );
        total_values += report.values_compared;
    }
    assert_eq!(total_values, 9 * 1001 * 33);
}

#[test]
fn parameters_are_derived_without_a_manifest() {
    for name in GOLDEN {
        let path = golden(name);
        let traj = reference::read_trajectory(&path).unwrap();
        let opts = IbReplayOptions {
            manifest: Some(PathBuf::from("/nonexistent/manifest.json")),
            ..IbReplayOptions::default()
        };
        // A manifest that was asked for but is missing is an error ...
        assert!(matches!(
            resolve_params(&path, &traj, &opts),
            Err(IbRefError::Manifest { .. })
        ));
        // ... while a file outside any manifest derives its parameters from its rows.
        let params = resolve_params(
            Path::new("/nonexistent/dir/x.csv"),
            &traj,
            &IbReplayOptions::default(),
        )
        .unwrap();
        assert_eq!(params.setpoint_source, IbParamSource::Derived, "{name}");
        assert_eq!(params.stationary_source, IbParamSource::Derived, "{name}");
        let with_manifest = resolve_params(&path, &traj, &IbReplayOptions::default()).unwrap();
        assert_eq!(params.setpoint, with_manifest.setpoint, "{name}");
        assert_eq!(params.stationary, with_manifest.stationary, "{name}");
        assert!(replay_trajectory(&traj, &params).is_exact(), "{name}");
    }
}

#[test]
fn overrides_take_precedence() {
    let path = golden("ib_p050_zero.csv");
    let opts = IbReplayOptions {
        setpoint: Some(49.0),
        ..IbReplayOptions::default()
    };
    let report = reference::replay_with(&path, &opts).unwrap();
    assert_eq!(report.params.setpoint, 49.0);
    assert_eq!(report.params.setpoint_source, IbParamSource::Override);
    assert_eq!(report.params.stationary_source, IbParamSource::Manifest);
    let p = &report.columns[0];
    assert_eq!(p.column, "p");
    assert_eq!(p.differing, 1001);
    assert_eq!(p.max_abs, 1.0);
    assert!(!report.is_exact());

    // Replaying a stationary file in non-stationary mode asks for draws that are not there.
    let opts = IbReplayOptions {
        stationary: Some(false),
        ..IbReplayOptions::default()
    };
    let report = reference::replay_with(&path, &opts).unwrap();
    assert!(report.draw_failure.is_some() || report.differing_values() > 0);
    assert!(!report.is_exact());
}

fn golden_text(name: &str) -> String {
    std::fs::read_to_string(golden(name)).unwrap()
}

/// Sets `column` of the data row with `step = step` in CSV `text`.
fn edit(text: &str, step: usize, column: &str, value: &str) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let col = lines[0].split(',').position(|c| c == column).unwrap();
    let mut fields: Vec<String> = lines[step + 1].split(',').map(String::from).collect();
    assert_eq!(fields[0], step.to_string());
    fields[col] = value.to_string();
    lines[step + 1] = fields.join(",");
    lines.join("\n") + "\n"
}

fn first_row_with(text: &str, column: &str, value: &str) -> usize {
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|c| *c == column).unwrap();
    text.lines()
        .skip(2)
        .position(|l| l.split(',').nth(col) == Some(value))
        .unwrap()
        + 1
}

fn replay_text(text: &str, name: &str) -> reference::IbReplayReport {
    let traj = parse_trajectory(text, name).unwrap();
    let params = resolve_params(&golden(name), &traj, &IbReplayOptions::default()).unwrap();
    replay_trajectory(&traj, &params)
}

#[test]
fn conditional_draw_flags_are_honoured() {
    // An alpha draw the recording claims did not happen.
    let name = "ib_p080_push_fatigue.csv";
    let text = golden_text(name);
    let t = first_row_with(&text, "d_alpha_drawn", "1");
    let report = replay_text(&edit(&text, t, "d_alpha_drawn", "0"), name);
    let failure = report.draw_failure.as_ref().unwrap();
    assert_eq!(failure.step, t as u64);
    assert_eq!(failure.line, t + 2);
    assert_eq!(
        failure.error,
        IbDrawError::NotRecorded {
            requested: IbDraw::AlphaNormal,
            next: Some(IbDraw::ConsNormal)
        }
    );
    assert_eq!(report.rows_compared, t);

    // An alpha draw recorded where the simulator does not draw it.
    let t = first_row_with(&text, "d_alpha_drawn", "0");
    let edited = edit(
        &edit(&text, t, "d_alpha_drawn", "1"),
        t,
        "d_alpha_normal",
        "2.4",
    );
    let report = replay_text(&edited, name);
    let failure = report.draw_failure.as_ref().unwrap();
    assert_eq!(failure.step, t as u64);
    assert_eq!(
        failure.error,
        IbDrawError::OutOfOrder {
            requested: IbDraw::ConsNormal,
            expected: IbDraw::AlphaNormal
        }
    );

    // Setpoint flip and new-sequence draws in the non-stationary file.
    let name = "ib_p050_nonstationary_continuous.csv";
    let text = golden_text(name);
    let t = first_row_with(&text, "d_sp_flip_drawn", "1");
    let report = replay_text(&edit(&text, t, "d_sp_flip_drawn", "0"), name);
    let failure = report.draw_failure.as_ref().unwrap();
    assert_eq!(failure.step, t as u64);
    assert!(matches!(
        failure.error,
        IbDrawError::NotRecorded {
            requested: IbDraw::SpFlip,
            ..
        }
    ));
    let t = first_row_with(&text, "d_sp_flip_drawn", "0");
    let edited = edit(
        &edit(&text, t, "d_sp_flip_drawn", "1"),
        t,
        "d_sp_flip_u",
        "0.25",
    );
    let failure = replay_text(&edited, name).draw_failure.unwrap();
    assert_eq!(failure.step, t as u64);
    assert!(matches!(
        failure.error,
        IbDrawError::OutOfOrder {
            requested: IbDraw::ExpG,
            expected: IbDraw::SpFlip
        }
    ));
    let t = first_row_with(&text, "d_sp_newseq", "1");
    let report = replay_text(&edit(&text, t, "d_sp_newseq", "0"), name);
    let failure = report.draw_failure.as_ref().unwrap();
    assert_eq!(failure.step, t as u64);
    assert!(matches!(
        failure.error,
        IbDrawError::NotRecorded {
            requested: IbDraw::SpLen,
            ..
        }
    ));
    // A stationary file never requests the setpoint draws of later rows.
    let name = "ib_p050_discrete.csv";
    let text = golden_text(name);
    let mut edited = edit(&text, 5, "d_sp_newseq", "1");
    for (c, v) in [
        ("d_sp_len", "10"),
        ("d_sp_u_rate", "0.5"),
        ("d_sp_u_zero", "0.5"),
    ] {
        edited = edit(&edited, 5, c, v);
    }
    let failure = replay_text(&edited, name).draw_failure.unwrap();
    assert_eq!(failure.step, 5);
    assert!(matches!(
        failure.error,
        IbDrawError::OutOfOrder {
            requested: IbDraw::ExpG,
            expected: IbDraw::SpLen
        }
    ));
}

#[test]
fn a_changed_draw_changes_the_replay() {
    let name = "ib_p050_continuous.csv";
    let text = golden_text(name);
    let report = replay_text(&edit(&text, 10, "d_cons_normal", "0.0"), name);
    assert_eq!(report.draw_failure, None);
    let differing: Vec<&str> = report
        .columns
        .iter()
        .filter(|c| c.differing > 0)
        .map(|c| c.column)
        .collect();
    // The consumption noise does not feed back: only step 10's c, cost and reward change.
    assert_eq!(differing, ["c", "cost", "reward"]);
    assert!(report.columns.iter().all(|c| c.differing <= 1));
    assert_eq!(report.columns[5].first_differing_step, Some(10));
}

#[test]
fn malformed_input_is_reported_with_file_line_and_column() {
    let name = "ib_p050_discrete.csv";
    let text = golden_text(name);
    let err = parse_trajectory(&edit(&text, 3, "d_exp_v", "abc"), "x.csv").unwrap_err();
    let msg = err.to_string();
    assert!(msg.starts_with("x.csv:5: column `d_exp_v`"), "{msg}");
    assert!(matches!(
        err,
        IbRefError::Value {
            line: 5,
            column: "d_exp_v",
            ..
        }
    ));

    let err = parse_trajectory(&edit(&text, 2, "d_bern_g", "2"), "x.csv").unwrap_err();
    assert!(matches!(
        err,
        IbRefError::Value {
            line: 4,
            column: "d_bern_g",
            ..
        }
    ));
    let err = parse_trajectory(&edit(&text, 2, "step", "7"), "x.csv").unwrap_err();
    assert!(matches!(
        err,
        IbRefError::Value {
            line: 4,
            column: "step",
            ..
        }
    ));
    let err = parse_trajectory(&edit(&text, 2, "d_alpha_drawn", "1"), "x.csv").unwrap_err();
    assert!(
        matches!(
            err,
            IbRefError::Value {
                line: 4,
                column: "d_alpha_normal",
                ..
            }
        ),
        "{err}"
    );

    let header_without_g = text.replacen(",g,", ",gain,", 1);
    let err = parse_trajectory(&header_without_g, "x.csv").unwrap_err();
    assert_eq!(err.to_string(), "x.csv:1: missing column `g`");

    let mut short = text.lines().take(3).collect::<Vec<_>>().join("\n");
    short.push_str("\n1,2,3\n");
    let err = parse_trajectory(&short, "x.csv").unwrap_err();
    assert!(matches!(
        err,
        IbRefError::FieldCount {
            line: 4,
            found: 3,
            ..
        }
    ));

    assert!(matches!(
        parse_trajectory("", "x.csv"),
        Err(IbRefError::Empty { .. })
    ));
    let header = text.lines().next().unwrap();
    assert!(matches!(
        parse_trajectory(header, "x.csv"),
        Err(IbRefError::NoRows { .. })
    ));
    assert!(matches!(
        reference::replay(Path::new("/nonexistent/file.csv")),
        Err(IbRefError::Io { .. })
    ));

    // Columns are matched by name: reordering them, CRLF line ends and extra columns are fine.
    let mut rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
    for r in &mut rows {
        r.reverse();
        r.push("extra");
    }
    let shuffled = rows
        .iter()
        .map(|r| r.join(","))
        .collect::<Vec<_>>()
        .join("\r\n");
    let traj = parse_trajectory(&shuffled, name).unwrap();
    let params = resolve_params(&golden(name), &traj, &IbReplayOptions::default()).unwrap();
    assert!(replay_trajectory(&traj, &params).is_exact());
}

/// The 33 state columns are a complete Markov state: resuming from any recorded row
/// (as `Env::set_state` does) and stepping with the next row's draws gives that row bit
/// for bit.
#[test]
fn every_recorded_state_resumes_exactly() {
    use efs_core::env::ib::{IbRecordedDraws, IbSim, IbState};
    let mut steps = 0;
    for name in GOLDEN {
        let path = golden(name);
        let traj = reference::read_trajectory(&path).unwrap();
        let params = resolve_params(&path, &traj, &IbReplayOptions::default()).unwrap();
        for pair in traj.rows.windows(2) {
            let state = IbState::from_slice(&pair[0].state).unwrap();
            let mut sim = IbSim::from_state(state, params.stationary).unwrap();
            let mut draws = IbRecordedDraws::new(&pair[1].draws);
            sim.step(pair[1].action, &mut draws).unwrap();
            draws.finish().unwrap();
            let got = sim.state().to_array();
            for (i, (x, y)) in got.iter().zip(&pair[1].state).enumerate() {
                assert!(
                    x == y,
                    "{name} step {}: column {i}: {x} vs {y}",
                    pair[1].step
                );
            }
            steps += 1;
        }
    }
    assert_eq!(steps, 9 * 1000);
}
