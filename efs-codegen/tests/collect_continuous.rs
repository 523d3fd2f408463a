//! `collect` and `dataset check` with continuous actions, run as a user runs them: the
//! commands a continuous teacher gives, recorded bit for bit, read back, checked by
//! environment and by policy, and every refusal with its line and column.

mod common;

use std::path::{Path, PathBuf};

use common::{fails, ok, run, run_with};
use efs_core::dataset::{Dataset, read_continuous_dataset};
use efs_core::env::{EnvOptions, make};
use efs_core::policy::Bound;
use efs_teacher::card::{
    CARD_FORMAT, CARD_VERSION, CONTINUOUS_CARD_VERSION, CardCommands, CardEnv, CommandOutput,
    ScoreKind,
};

const PD_OBS: &[&str] = &["cos_theta", "sin_theta", "theta_dot"];
const PD_HEADER: &str = "episode,step,cos_theta,sin_theta,theta_dot,torque";

fn temp(tag: &str) -> PathBuf {
    common::temp("efs-collect-continuous", tag)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Writes a small continuous teacher (card and safetensors) for `env` into `dir`: a 4-unit
/// tanh-scaled actor with fixed weights; `nan` makes its output bias NaN.
fn continuous_teacher(dir: &Path, env: &str, nan: bool) {
    let e = make(env, &EnvOptions::default()).unwrap();
    let (n_in, n_out) = (e.obs_dim(), e.n_actions());
    let spec = efs_teacher::MlpSpec {
        input: n_in,
        hidden: vec![4],
        output: n_out,
    };
    let w1: Vec<f32> = (0..4 * n_in)
        .map(|i| 0.3 * (i as f32 - 5.0) / 7.0)
        .collect();
    let w2: Vec<f32> = (0..4 * n_out).map(|i| 1.5 - 0.7 * i as f32).collect();
    let b2 = vec![if nan { f32::NAN } else { 0.125 }; n_out];
    let layers = vec![(w1, vec![0.1, -0.2, 0.05, 0.0]), (w2, b2)];
    let mlp = efs_teacher::Mlp::from_weights(&spec, layers).unwrap();
    let bounds: Vec<Bound> = e
        .action_bounds()
        .unwrap()
        .iter()
        .map(|&b| b.into())
        .collect();
    let mut card = efs_teacher::TeacherCard {
        format: CARD_FORMAT.into(),
        format_version: CONTINUOUS_CARD_VERSION,
        env: CardEnv {
            id: env.into(),
            max_steps: e.max_steps(),
            reward_scale: 1.0,
            setpoint: None,
            gym: None,
        },
        observations: e.obs_names().iter().map(|s| s.to_string()).collect(),
        actions: e.action_names().iter().map(|s| s.to_string()).collect(),
        architecture: Some(spec),
        scores: ScoreKind::Commands,
        commands: Some(CardCommands {
            output: CommandOutput::TanhScaled,
            bounds,
        }),
        weights: String::new(),
        weights_sha256: String::new(),
        onnx_output: None,
        obs_norm: efs_teacher::ObsNorm::identity(n_in),
        training: None,
        evaluation: None,
        command: None,
        tool_version: "test".into(),
    };
    efs_teacher::teacher::save_teacher(dir, &mlp, &mut card).unwrap();
}

/// A pendulum teacher whose card says it gives one score per action (discrete): one
/// "action", `torque`.
fn discrete_pendulum_teacher(dir: &Path) {
    let spec = efs_teacher::MlpSpec {
        input: 3,
        hidden: vec![2],
        output: 1,
    };
    let layers = vec![(vec![0.5; 6], vec![0.0; 2]), (vec![1.0; 2], vec![0.0])];
    let mlp = efs_teacher::Mlp::from_weights(&spec, layers).unwrap();
    let mut card = efs_teacher::TeacherCard {
        format: CARD_FORMAT.into(),
        format_version: CARD_VERSION,
        env: CardEnv {
            id: "pendulum".into(),
            max_steps: 200,
            reward_scale: 1.0,
            setpoint: None,
            gym: None,
        },
        observations: PD_OBS.iter().map(|s| s.to_string()).collect(),
        actions: vec!["torque".into()],
        architecture: Some(spec),
        scores: ScoreKind::QValues,
        commands: None,
        weights: String::new(),
        weights_sha256: String::new(),
        onnx_output: None,
        obs_norm: efs_teacher::ObsNorm::identity(3),
        training: None,
        evaluation: None,
        command: None,
        tool_version: "test".into(),
    };
    efs_teacher::teacher::save_teacher(dir, &mlp, &mut card).unwrap();
}

/// `collect --env env --teacher teacher --episodes n --seed seed -o out <extra>`.
fn collect(
    env: &str,
    teacher: &Path,
    n: usize,
    seed: u64,
    out: &Path,
    extra: &[&str],
) -> Vec<String> {
    let mut args: Vec<String> = [
        "collect",
        "--env",
        env,
        "--teacher",
        s(teacher),
        "--episodes",
        &n.to_string(),
        "--seed",
        &seed.to_string(),
        "-o",
        s(out),
    ]
    .iter()
    .map(|a| a.to_string())
    .collect();
    args.extend(extra.iter().map(|a| a.to_string()));
    args
}

fn check(args: &[&str]) -> std::process::Output {
    let mut all = vec!["dataset", "check"];
    all.extend(args);
    run(&all)
}

/// The `sha256 ...` at the end of `collect`'s line.
fn printed_digest(out: &str) -> &str {
    out.trim_end().rsplit(' ').next().unwrap()
}

#[test]
fn collect_records_the_commands_bit_for_bit() {
    let dir = temp("round-trip");
    let teacher = dir.join("teacher");
    continuous_teacher(&teacher, "pendulum", false);
    let (a, b) = (dir.join("a.csv"), dir.join("b.csv"));
    let out = ok(&run_with(
        &collect("pendulum", &teacher, 5, 7, &a, &[]),
        "1",
    ));
    ok(&run_with(
        &collect("pendulum", &teacher, 5, 7, &b, &[]),
        "2",
    ));
    let text = std::fs::read_to_string(&a).unwrap();
    assert_eq!(
        text,
        std::fs::read_to_string(&b).unwrap(),
        "1 and 2 threads"
    );
    assert_eq!(text.lines().next(), Some(PD_HEADER));
    assert!(
        out.starts_with(&format!(
            "wrote {}: 1000 rows from 5 episodes of pendulum (seeds 7..12), sha256 ",
            a.display()
        )),
        "{out}"
    );
    let bounds = [Bound {
        low: -2.0,
        high: 2.0,
    }];
    let ds = read_continuous_dataset(&a, PD_OBS, &["torque"], &bounds).unwrap();
    assert_eq!(ds.len(), 1000);
    assert_eq!(ds.n_episodes(), 5);
    assert_eq!(ds.digest(), printed_digest(&out));
    assert_eq!(ds.to_csv(), text, "the file is the canonical text");
    // The teacher alone, step by step: the same observations and commands, bit for bit.
    let t = efs_teacher::Teacher::load(&teacher).unwrap();
    assert!(t.is_continuous());
    let mut replay = Dataset::new_continuous(PD_OBS, &["torque"]);
    for e in 0..5u32 {
        let mut env = make("pendulum", &EnvOptions::default()).unwrap();
        let mut obs = vec![0.0; 3];
        env.reset(Some(7 + u64::from(e)), &mut obs);
        for step in 0.. {
            let c = t.commands(&obs).unwrap();
            replay.push_command(e, step, &obs, &c);
            let r = env.step_command(&c, &mut obs).unwrap();
            if r.terminated || r.truncated {
                break;
            }
        }
    }
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&ds.obs), bits(&replay.obs));
    let (got, want) = (
        ds.commands.as_ref().unwrap(),
        replay.commands.as_ref().unwrap(),
    );
    assert_eq!(bits(got), bits(want));
    assert_eq!(ds, replay);
    assert_eq!(ds.digest(), replay.digest());
    // The teacher does act: not one constant command.
    assert!(got.iter().any(|&c| c != got[0]), "{:?}", &got[..5]);
    // dataset check reads it back with the same digest.
    let summary = ok(&check(&["--env", "pendulum", "--data", s(&a)]));
    let lines: Vec<&str> = summary.lines().collect();
    assert_eq!(lines[0], format!("{}: 1000 rows, 5 episodes", a.display()));
    assert!(
        lines[1].starts_with("  command torque in [-2, 2]: min "),
        "{summary}"
    );
    assert_eq!(lines[2], format!("sha256: {}", ds.digest()));
    assert_eq!(lines.len(), 3, "{summary}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn mountaincar_continuous_with_a_step_limit() {
    let dir = temp("mcc");
    let teacher = dir.join("teacher");
    continuous_teacher(&teacher, "mountaincar-continuous", false);
    let data = dir.join("data.csv");
    let out = ok(&run(&collect(
        "mountaincar-continuous",
        &teacher,
        2,
        0,
        &data,
        &["--max-steps", "30"],
    )));
    assert!(out.contains(": 60 rows from 2 episodes"), "{out}");
    let text = std::fs::read_to_string(&data).unwrap();
    assert_eq!(
        text.lines().next(),
        Some("episode,step,position,velocity,force")
    );
    let summary = ok(&check(&[
        "--env",
        "mountaincar-continuous",
        "--data",
        s(&data),
    ]));
    assert!(summary.contains("60 rows, 2 episodes"), "{summary}");
    assert!(
        summary.contains("  command force in [-1, 1]: min "),
        "{summary}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A continuous policy for pendulum with bounds narrower than the environment's.
const POLICY: &str = r#"{
  "format_version": 2,
  "env": "pendulum",
  "observations": ["cos_theta", "sin_theta", "theta_dot"],
  "actions": ["torque"],
  "operators": [],
  "nodes": [
    {"input": 2}
  ],
  "heads": [
    {"intercept": 0.0, "features": [0], "coefficients": [-1.0]}
  ],
  "form": {
    "kind": "continuous",
    "bounds": [[-1.5, 1.5]]
  },
  "provenance": {"seed": 0, "tool_version": "0.1.0"}
}
"#;

#[test]
fn dataset_check_by_policy_uses_its_bounds() {
    let dir = temp("policy");
    let policy = dir.join("policy.json");
    std::fs::write(&policy, POLICY).unwrap();
    let data = dir.join("data.csv");
    std::fs::write(
        &data,
        "theta_dot,torque,sin_theta,cos_theta\n0.5,-1.5,0,1\n0.25,1,0.5,0.5\n",
    )
    .unwrap();
    let out = ok(&check(&["--policy", s(&policy), "--data", s(&data)]));
    assert!(
        out.starts_with(&format!("{}: 2 rows, 1 episodes\n", data.display())),
        "{out}"
    );
    assert!(
        out.contains("  command torque in [-1.5, 1.5]: min -1.5, max 1, mean -0.250000\n"),
        "{out}"
    );
    // The same file checked against pendulum's bounds and the policy's: one digest.
    let by_env = ok(&check(&["--env", "pendulum", "--data", s(&data)]));
    assert_eq!(by_env.lines().last(), out.lines().last());
    // A command within the environment's bounds but not the policy's.
    std::fs::write(
        &data,
        "cos_theta,sin_theta,theta_dot,torque\n1,0,0,1\n1,0,0,1.75\n",
    )
    .unwrap();
    ok(&check(&["--env", "pendulum", "--data", s(&data)]));
    let e = fails(&check(&["--policy", s(&policy), "--data", s(&data)]));
    assert_eq!(
        e.trim_end(),
        format!(
            "error: {}:3: column torque: the command 1.75 is outside the bounds [-1.5, 1.5]",
            data.display()
        )
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dataset_check_refuses_bad_continuous_logs_with_line_and_column() {
    let dir = temp("refusals");
    let data = dir.join("log.csv");
    let d = data.display().to_string();
    let cases: Vec<(String, String)> = vec![
        (
            format!("{PD_HEADER}\n0,0,1,0,0,0.5\n0,1,1,0,0,2.5\n"),
            format!("{d}:3: column torque: the command 2.5 is outside the bounds [-2, 2]"),
        ),
        (
            format!("{PD_HEADER}\n0,0,1,0,0,push\n"),
            format!("{d}:2: column torque: not a number: \"push\""),
        ),
        (
            format!("{PD_HEADER}\n0,0,1,0,0,inf\n"),
            format!("{d}:2: column torque: not a finite number: \"inf\""),
        ),
        (
            "cos_theta,sin_theta,theta_dot\n1,0,0\n".to_string(),
            format!(
                "{d}:1: missing column(s) torque; the environment's observations are \
                 cos_theta, sin_theta, theta_dot and its command columns are torque"
            ),
        ),
        (
            "cos_theta,sin_theta,theta_dot,action\n1,0,0,1\n".to_string(),
            format!(
                "{d}:1: column action: a log of continuous actions has no `action` column: \
                 the command goes in the column(s) torque (one number per action name, within \
                 its bounds)"
            ),
        ),
    ];
    for (text, expected) in &cases {
        std::fs::write(&data, text).unwrap();
        let e = fails(&check(&["--env", "pendulum", "--data", &d]));
        assert_eq!(e.trim_end(), format!("error: {expected}"), "{text}");
    }
    std::fs::write(&data, format!("{PD_HEADER}\n0,0,1,0,0,1\n")).unwrap();
    let e = fails(&check(&[
        "--env",
        "pendulum",
        "--data",
        &d,
        "--action-map",
        "0,1",
    ]));
    assert_eq!(
        e.trim_end(),
        "error: --action-map 0,1: `pendulum` has continuous actions (torque), so its data has a \
         command column per action and no action labels to translate (leave --action-map out)"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn collect_refuses_a_failing_teacher_and_a_mismatched_one() {
    let dir = temp("teacher-errors");
    let teacher = dir.join("teacher");
    continuous_teacher(&teacher, "pendulum", true);
    let data = dir.join("data.csv");
    let e = fails(&run(&collect("pendulum", &teacher, 3, 10_000, &data, &[])));
    assert!(
        e.starts_with("error: ")
            && e.contains("teacher/teacher.safetensors: episode 0 (seed 10000), step 0: the outputs [NaN] for the observation [")
            && e.contains("are not all finite (a teacher must give a finite command)"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
    // A discrete teacher for pendulum, a continuous one for cartpole.
    let discrete = dir.join("discrete");
    discrete_pendulum_teacher(&discrete);
    let e = fails(&run(&collect("pendulum", &discrete, 1, 0, &data, &[])));
    assert!(
        e.contains(
            "discrete/teacher.json: `pendulum` has continuous actions (torque): the card needs \
             `commands`"
        ),
        "{e}"
    );
    let e = fails(&run(&collect(
        "pendulum",
        Path::new("generated/teachers/cartpole"),
        1,
        0,
        &data,
        &[],
    )));
    assert!(
        e.contains(
            "generated/teachers/cartpole/teacher.safetensors: trained on `cartpole`, not `pendulum`"
        ),
        "{e}"
    );
    let good = dir.join("good");
    continuous_teacher(&good, "pendulum", false);
    let e = fails(&run(&collect("cartpole", &good, 1, 0, &data, &[])));
    assert!(
        e.contains("good/teacher.safetensors: trained on `pendulum`, not `cartpole`"),
        "{e}"
    );
    // Nothing was written.
    assert_eq!(common::entries(&dir), ["discrete", "good", "teacher"]);
    std::fs::remove_dir_all(&dir).unwrap();
}
