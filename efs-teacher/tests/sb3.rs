//! A Stable-Baselines3 TD3 actor for Pendulum-v1, exported to ONNX as SB3's docs export an
//! actor (`OnnxablePolicy(model.policy.actor)`, `torch.onnx.export`: output (batch, 1), the
//! action in [−1, 1] before it is mapped to the torque bounds), loaded as a continuous
//! teacher through a card with `"output": "unit_scaled"` and as a bare `.onnx` file made
//! continuous with [`Teacher::with_commands`]: tract's outputs against onnxruntime's, the
//! commands against SB3's `unscale_action` of them, and the episodes onnxruntime played
//! replayed on the native Pendulum.
//!
//! The model and onnxruntime's outputs are made by `tests/in/onnx/sb3/make_sb3.py` (its
//! versions in `requirements.txt` beside it); these tests need only the committed files.
#![cfg(feature = "onnx")]

use std::path::{Path, PathBuf};

use efs_core::env::rollout::run_episode_commands;
use efs_core::env::{EnvOptions, make};
use efs_teacher::Teacher;
use efs_teacher::card::{Bound, CardCommands, CommandOutput};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/in/onnx/sb3")
}

fn pendulum() -> Box<dyn efs_core::env::Env> {
    make("pendulum", &EnvOptions::default()).unwrap()
}

fn f32_hex(h: &str) -> f32 {
    f32::from_bits(u32::from_str_radix(h, 16).unwrap())
}

/// One row of `td3_pendulum.expected.csv`.
struct Row {
    obs: Vec<f64>,
    /// onnxruntime's output.
    y: f32,
    /// SB3's `unscale_action` of `y` (float32), clipped to the bounds.
    command: f32,
    /// SB3's own `predict` (the torch actor, unscaled).
    sb3: f32,
}

fn expected() -> Vec<Row> {
    let text = std::fs::read_to_string(dir().join("td3_pendulum.expected.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            Row {
                obs: c[..3].iter().map(|v| v.parse().unwrap()).collect(),
                y: f32_hex(c[3]),
                command: f32_hex(c[4]),
                sb3: f32_hex(c[5]),
            }
        })
        .collect()
}

/// The card beside the model (unit_scaled, bounds [−2, 2]).
fn from_card() -> Teacher {
    Teacher::load(&dir().join("td3_pendulum.json")).unwrap()
}

/// The bare model, made continuous as the CLI makes a bare ONNX model on a continuous
/// environment (`--teacher-output unit-scaled`, the default).
fn bare() -> Teacher {
    let t = Teacher::load(&dir().join("td3_pendulum.onnx")).unwrap();
    assert!(!t.is_continuous());
    let bounds = pendulum().action_bounds().unwrap().to_vec();
    t.with_commands(CardCommands {
        output: CommandOutput::UnitScaled,
        bounds: bounds.into_iter().map(Bound::from).collect(),
    })
    .unwrap()
}

/// How far tract's output may be from onnxruntime's (both float32; they round the matrix
/// products and `tanh` differently, by a few ulps: near ±1, onnxruntime's `tanh` gives ±1
/// where tract's gives the float below).
const Y_TOLERANCE: f32 = 1e-6;
/// How far a command may be from SB3's `unscale_action` of onnxruntime's output: the output's
/// tolerance times the half-range 2, plus an ulp of the command.
const COMMAND_TOLERANCE: f64 = 2.5e-6;

/// On 300 observations (250 states the episodes visited, 50 drawn in the observation box):
/// tract's output is within [`Y_TOLERANCE`] of onnxruntime's, and the command is exactly
/// SB3's `unscale_action` of tract's output (float32), within [`COMMAND_TOLERANCE`] of
/// SB3's `unscale_action` of onnxruntime's. SB3's own `predict` (the torch actor) is within
/// 4e-6 of the latter.
#[test]
fn tract_gives_onnxruntimes_outputs_and_sb3s_commands() {
    let rows = expected();
    assert_eq!(rows.len(), 300);
    for t in [from_card(), bare()] {
        t.check_env(pendulum().as_ref()).unwrap();
        assert!(t.is_continuous());
        assert_eq!(t.command_output(), Some(CommandOutput::UnitScaled));
        assert_eq!(t.bounds(), Some(&[Bound::from([-2.0, 2.0])][..]));
        let (mut worst_y, mut worst_c, mut worst_sb3, mut equal) = (0.0f32, 0.0f64, 0.0f32, 0);
        for r in &rows {
            let y = t.scores(&r.obs).unwrap();
            assert_eq!(y.len(), 1);
            worst_y = worst_y.max((y[0] - r.y).abs());
            equal += usize::from(y[0].to_bits() == r.y.to_bits());
            let c = t.commands(&r.obs).unwrap();
            // SB3's unscale_action, in float32, then its clip.
            let mine = (-2.0f32 + 0.5 * (y[0] + 1.0) * (2.0 - -2.0)).clamp(-2.0, 2.0);
            assert_eq!(c, vec![f64::from(mine)], "{}: at {:?}", t.label(), r.obs);
            worst_c = worst_c.max((c[0] - f64::from(r.command)).abs());
            worst_sb3 = worst_sb3.max((r.command - r.sb3).abs());
        }
        eprintln!(
            "{}: tract = onnxruntime bit for bit on {equal} of 300 rows; largest differences: \
             output {worst_y:e}, command {worst_c:e}; SB3 predict vs onnxruntime {worst_sb3:e}",
            t.label()
        );
        assert!(worst_y <= Y_TOLERANCE, "{worst_y}");
        assert!(worst_c <= COMMAND_TOLERANCE, "{worst_c}");
        assert!(worst_sb3 <= 4e-6, "{worst_sb3}");
        // In one batch, row by row: the same bits.
        let obs: Vec<f64> = rows.iter().flat_map(|r| r.obs.clone()).collect();
        let batch = t.commands_rows(&obs, rows.len()).unwrap();
        let one: Vec<f64> = rows
            .iter()
            .flat_map(|r| t.commands(&r.obs).unwrap())
            .collect();
        assert_eq!(batch, one);
    }
}

/// How far a replayed command may drift from onnxruntime's over an episode: the per-step
/// difference ([`COMMAND_TOLERANCE`]) moves the pendulum a little, and the next observation
/// with it.
const REPLAY_COMMAND_TOLERANCE: f64 = 5e-5;
/// How far a replayed return may be from onnxruntime's.
const REPLAY_RETURN_TOLERANCE: f64 = 1e-4;

/// The episodes onnxruntime's actor played in Gymnasium (seeds 0..4, 200 steps), replayed
/// on the native Pendulum (bit-exact to Gymnasium's): every command and return close to
/// onnxruntime's.
/// And `evaluate` (lockstep, batched) gives the same returns.
#[test]
fn the_onnx_actor_replays_the_episodes_onnxruntime_played() {
    let text = std::fs::read_to_string(dir().join("td3_pendulum.episodes.csv")).unwrap();
    let t = from_card();
    let mut returns = Vec::new();
    for line in text.lines().skip(1) {
        let c: Vec<&str> = line.split(',').collect();
        let (seed, ort_return, length): (u64, f64, usize) = (
            c[0].parse().unwrap(),
            c[1].parse().unwrap(),
            c[2].parse().unwrap(),
        );
        let ort: Vec<f32> = c[3].split(' ').map(f32_hex).collect();
        assert_eq!(ort.len(), length);
        let played = std::cell::RefCell::new(Vec::new());
        let policy = |obs: &[f64], command: &mut [f64]| {
            let v = t.commands(obs).unwrap();
            command.copy_from_slice(&v);
            played.borrow_mut().push(v[0]);
        };
        let (ret, len) = run_episode_commands(pendulum().as_mut(), &policy, Some(seed)).unwrap();
        let played = played.into_inner();
        assert_eq!((played.len(), len), (length, length), "seed {seed}");
        let worst = played
            .iter()
            .zip(&ort)
            .map(|(a, &b)| (a - f64::from(b)).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "seed {seed}: return {ret} (onnxruntime {ort_return}, off by {:e}), largest \
             command difference {worst:e}",
            (ret - ort_return).abs()
        );
        assert!(worst <= REPLAY_COMMAND_TOLERANCE, "seed {seed}: {worst}");
        assert!(
            (ret - ort_return).abs() <= REPLAY_RETURN_TOLERANCE,
            "seed {seed}"
        );
        returns.push(ret);
    }
    assert_eq!(returns.len(), 5);
    let r = t.evaluate(&|| pendulum(), 5, 0).unwrap();
    assert_eq!(r.returns, returns);
    assert_eq!(r.lengths, vec![200; 5]);
}

/// Acting by argmax on a continuous teacher is an error, not a panic; a continuous teacher
/// does not fit a discrete environment, nor a discrete one a continuous environment.
#[test]
fn continuous_and_discrete_teachers_do_not_mix() {
    let t = from_card();
    let err = t.act(&[1.0, 0.0, 0.0]).unwrap_err().to_string();
    assert!(err.contains("gives commands (continuous actions)"), "{err}");
    let mut actions = [0usize; 1];
    assert!(t.act_rows(&[1.0, 0.0, 0.0], &mut actions).is_err());
    let bare = Teacher::load(&dir().join("td3_pendulum.onnx")).unwrap();
    let err = bare.check_env(pendulum().as_ref()).unwrap_err().to_string();
    assert!(err.contains("has continuous actions"), "{err}");
    assert!(err.contains("--teacher-output"), "{err}");
    let err = bare.commands(&[1.0, 0.0, 0.0]).unwrap_err().to_string();
    assert!(err.contains("not commands"), "{err}");
    // Wrong bounds for the environment.
    let wide = Teacher::load(&dir().join("td3_pendulum.onnx"))
        .unwrap()
        .with_commands(CardCommands {
            output: CommandOutput::UnitScaled,
            bounds: vec![Bound::from([-3.0, 3.0])],
        })
        .unwrap();
    let err = wide.check_env(pendulum().as_ref()).unwrap_err().to_string();
    assert!(err.contains("differ from `pendulum`'s"), "{err}");
    // A card's commands cannot be changed.
    let err = from_card()
        .with_commands(CardCommands {
            output: CommandOutput::Clipped,
            bounds: vec![Bound::from([-2.0, 2.0])],
        })
        .unwrap_err()
        .to_string();
    assert!(err.contains("its card says"), "{err}");
}
