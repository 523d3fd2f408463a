//! `teach`, `collect`, `dataset check` and `env rollout`, run as a user runs them.

mod common;

use std::path::PathBuf;
use std::process::Output;

use common::{fails, ok, run, run_with};

/// A fresh directory for one test.
fn temp(tag: &str) -> PathBuf {
    common::temp("efs-cli-teach", tag)
}

/// `env rollout --env env --policy policy <options>`.
fn rollout(env: &str, policy: &str, options: &[&str]) -> Output {
    let mut args = vec!["env", "rollout", "--env", env, "--policy", policy];
    args.extend(options);
    run(&args)
}

fn json(s: &str) -> serde_json::Value {
    serde_json::from_str(s).unwrap()
}

#[test]
fn tiny_teacher_end_to_end() {
    let dir = temp("e2e");
    let a = dir.join("a");
    let b = dir.join("b");
    let (a_s, b_s) = (a.to_str().unwrap(), b.to_str().unwrap());
    // One REINFORCE update (8 episodes) of a 32-unit network: seconds, not a real teacher.
    let args = |out: &str| -> Vec<String> {
        [
            "teach",
            "--env",
            "acrobot",
            "--algorithm",
            "reinforce",
            "--seed",
            "5",
            "--steps",
            "1000",
            "--eval-episodes",
            "3",
            "-o",
            out,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let out = ok(&run(&args(a_s)));
    assert!(out.contains("acrobot: reinforce over 3967 steps"), "{out}");
    ok(&run_with(&args(b_s), "2"));
    let wa = std::fs::read(a.join("teacher.safetensors")).unwrap();
    assert_eq!(
        wa,
        std::fs::read(b.join("teacher.safetensors")).unwrap(),
        "1 and 2 threads give the same weights"
    );
    let card = json(&std::fs::read_to_string(a.join("teacher.json")).unwrap());
    assert_eq!(card["env"]["id"], "acrobot");
    assert_eq!(card["architecture"]["hidden"], serde_json::json!([32]));
    assert_eq!(card["training"]["algorithm"], "reinforce");
    assert_eq!(card["training"]["hyperparameters"]["gamma"], 1.0);
    assert_eq!(card["scores"], "logits");
    assert_eq!(
        card["command"].as_str().unwrap(),
        format!(
            "RAYON_NUM_THREADS=1 efs-codegen teach --env acrobot --seed 5 --algorithm reinforce --steps 1000 --eval-episodes 3 -o {a_s}"
        )
    );
    let eval_mean = card["evaluation"]["mean"].as_f64().unwrap();

    // env rollout re-measures the card's evaluation exactly.
    let r = json(&ok(&run(&[
        "env",
        "rollout",
        "--teacher",
        a_s,
        "--episodes",
        "3",
        "--json",
    ])));
    assert_eq!(r["env"], "acrobot");
    assert_eq!(r["mean"].as_f64().unwrap(), eval_mean);
    assert_eq!(r["episodes"], 3);
    let text = ok(&run(&[
        "env",
        "rollout",
        "--teacher",
        a_s,
        "--episodes",
        "3",
    ]));
    assert!(text.starts_with("acrobot (500 steps max), "), "{text}");

    // collect: the teacher's actions and scores, read back and checked.
    let data = dir.join("data.csv");
    let out = ok(&run(&[
        "collect",
        "--env",
        "acrobot",
        "--teacher",
        a_s,
        "--episodes",
        "3",
        "--seed",
        "0",
        "-o",
        data.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string(&data).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "episode,step,cos_theta1,sin_theta1,cos_theta2,sin_theta2,theta1_dot,theta2_dot,action,score_torque_neg,score_torque_zero,score_torque_pos"
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let total_length: f64 = -eval_mean * 3.0; // reward −1 per step, 0 on the last if it terminated
    assert!(
        (rows.len() as f64 - total_length).abs() <= 3.0,
        "{} rows vs return {eval_mean}",
        rows.len()
    );
    for r in &rows {
        let scores: Vec<f32> = r[9..].iter().map(|s| s.parse().unwrap()).collect();
        let best = (0..3).fold(0, |b, k| if scores[k] > scores[b] { k } else { b });
        assert_eq!(
            r[8],
            best.to_string(),
            "the action is the argmax of the scores"
        );
    }
    assert_eq!(rows[0][..2], ["0", "0"]);
    let digest = out.trim().rsplit(' ').next().unwrap().to_string();
    let check = ok(&run(&[
        "dataset",
        "check",
        "--env",
        "acrobot",
        "--data",
        data.to_str().unwrap(),
    ]));
    assert!(
        check.contains(&format!("{} rows, 3 episodes", rows.len())),
        "{check}"
    );
    assert!(check.ends_with(&format!("sha256: {digest}\n")), "{check}");
    // The teacher does not fit another environment.
    let e = fails(&run(&[
        "env",
        "rollout",
        "--env",
        "cartpole",
        "--teacher",
        a_s,
    ]));
    assert!(
        e.contains("teacher.safetensors: trained on `acrobot`, not `cartpole`"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn builtin_policies_score_what_gymnasium_measured() {
    let r = json(&ok(&rollout("mountaincar", "heuristic", &["--json"])));
    assert_eq!(r["mean"].as_f64().unwrap(), -120.02);
    let r = json(&ok(&rollout("acrobot", "heuristic", &["--json"])));
    assert_eq!(r["mean"].as_f64().unwrap(), -84.35);
    let r = json(&ok(&rollout(
        "cartpole",
        "const:0",
        &["--episodes", "5", "--max-steps", "20", "--json"],
    )));
    assert_eq!(r["max_steps"], 20);
    assert!(r["mean"].as_f64().unwrap() < 20.0);
    let e = fails(&rollout("cartpole", "zero", &[]));
    assert!(e.contains("`cartpole` has no do-nothing action"), "{e}");
    let e = fails(&rollout("cartpole", "const:2", &[]));
    assert!(
        e.contains("`const:2`: K must be an action index below 2"),
        "{e}"
    );
    let e = fails(&rollout("cartpole", "examples/policies/missing.json", &[]));
    assert!(e.contains("missing.json"), "{e}");
    // A policy file acts through ValidPolicy::act.
    let r = json(&ok(&rollout(
        "cartpole",
        "examples/policies/cartpole_linear.json",
        &["--episodes", "5", "--json"],
    )));
    assert!(r["mean"].as_f64().unwrap() > 0.0);
}

#[cfg(feature = "onnx")]
#[test]
fn onnx_teachers_on_the_command_line() {
    let r = json(&ok(&run(&[
        "env",
        "rollout",
        "--env",
        "cartpole",
        "--teacher",
        "tests/in/onnx/tiny_cartpole.onnx",
        "--episodes",
        "4",
        "--json",
    ])));
    assert_eq!(r["episodes"], 4);
    let e = fails(&run(&[
        "env",
        "rollout",
        "--env",
        "cartpole",
        "--teacher",
        "tests/in/onnx/bad_input.onnx",
    ]));
    assert!(
        e.contains("maps 3 inputs to 2 scores, but `cartpole` has 4 observations (x, x_dot, theta, theta_dot) and 2 actions"),
        "{e}"
    );
    let e = fails(&run(&[
        "env",
        "rollout",
        "--teacher",
        "tests/in/onnx/tiny_cartpole.onnx",
    ]));
    assert!(e.contains("--env is required"), "{e}");
    let dir = temp("onnx");
    let data = dir.join("d.csv");
    ok(&run(&[
        "collect",
        "--env",
        "cartpole",
        "--teacher",
        "tests/in/onnx/tiny_cartpole.onnx",
        "--episodes",
        "2",
        "-o",
        data.to_str().unwrap(),
    ]));
    assert!(
        std::fs::read_to_string(&data)
            .unwrap()
            .starts_with("episode,step,x,x_dot,theta,theta_dot,action,")
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The episodes onnxruntime played with a model of `tests/in/onnx/sklearn/` (seeds 0..9):
/// per seed, the return and the actions.
#[cfg(feature = "onnx")]
fn onnxruntime_episodes(model: &str) -> Vec<(u64, f64, String)> {
    let path = common::root().join("tests/in/onnx/sklearn/episodes.csv");
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|c| c[0] == model)
        .map(|c| {
            (
                c[1].parse().unwrap(),
                c[2].parse().unwrap(),
                c[4].to_owned(),
            )
        })
        .collect()
}

/// skl2onnx's exports of an MLPClassifier, with and without ZipMap, play CartPole as
/// onnxruntime predicts: the same returns, and every action `collect` records is the one
/// onnxruntime chose in that state.
#[cfg(feature = "onnx")]
#[test]
fn sklearn_exports_play_cartpole_as_onnxruntime_predicts() {
    let dir = temp("sklearn");
    for (model, output) in [
        ("mlp_zipmap.onnx", "output_probability"),
        ("mlp.onnx", "probabilities"),
    ] {
        let teacher = format!("tests/in/onnx/sklearn/{model}");
        let ort = onnxruntime_episodes(model);
        assert_eq!(ort.len(), 10);
        let r = json(&ok(&run(&[
            "env",
            "rollout",
            "--env",
            "cartpole",
            "--teacher",
            &teacher,
            "--episodes",
            "10",
            "--json",
        ])));
        let mean = ort.iter().map(|e| e.1).sum::<f64>() / 10.0;
        assert_eq!(r["mean"].as_f64(), Some(mean), "{model}: {r}");
        assert_eq!(mean, 1001.0, "{model}");
        // The same with the output named, and through collect, step by step.
        let data = dir.join(format!("{model}.csv"));
        ok(&run(&[
            "collect",
            "--env",
            "cartpole",
            "--teacher",
            &teacher,
            "--onnx-output",
            output,
            "--episodes",
            "3",
            "--seed",
            "0",
            "-o",
            data.to_str().unwrap(),
        ]));
        let text = std::fs::read_to_string(&data).unwrap();
        for (seed, _, actions) in &ort[..3] {
            // Episode i of `--seed 0` is reset with seed i; column 6 is the action.
            let recorded: String = text
                .lines()
                .skip(1)
                .map(|l| l.split(',').collect::<Vec<_>>())
                .filter(|c| c[0] == seed.to_string())
                .map(|c| c[6])
                .collect();
            assert_eq!(&recorded, actions, "{model}, seed {seed}");
        }
    }
    // A name that is not an output is refused, listing the outputs.
    let e = fails(&run(&[
        "env",
        "rollout",
        "--env",
        "cartpole",
        "--teacher",
        "tests/in/onnx/sklearn/mlp.onnx",
        "--onnx-output",
        "output_probability",
    ]));
    assert!(
        e.contains("no output is named `output_probability` (the outputs: label tensor(int64) (?) and probabilities tensor(float) (?, 2))"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn dataset_check_with_an_action_map() {
    let dir = temp("map");
    let log = dir.join("log.csv");
    std::fs::write(
        &log,
        "position,velocity,action,reward\n-0.5,0.0,-1,-1\n-0.5,0.001,1,-1\n-0.49,0.002,1,-1\n",
    )
    .unwrap();
    let check = |options: &[&str]| {
        let mut args = vec!["dataset", "check", "--env", "mountaincar", "--data"];
        args.push(log.to_str().unwrap());
        args.extend(options);
        run(&args)
    };
    let out = ok(&check(&["--action-map", "-1:0,0:1,1:2"]));
    assert!(out.contains("3 rows, 1 episodes"), "{out}");
    assert!(
        out.contains("action accel_left: 1\n  action no_accel: 0\n  action accel_right: 2\n"),
        "{out}"
    );
    assert!(out.contains("action map: -1:0,0:1,1:2"), "{out}");
    let e = fails(&check(&[]));
    assert!(
        e.contains("log.csv:2: column action: action -1 is out of range"),
        "{e}"
    );
    let e = fails(&check(&["--action-map", "0,5"]));
    assert!(
        e.contains("--action-map: action map item 2: action 5 is out of range"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_teacher_with_nan_scores_is_refused_by_rollout_collect_and_derive() {
    let dir = temp("nan");
    let teacher = dir.join("teacher");
    common::nan_teacher(&teacher);
    let t = teacher.to_str().unwrap();
    let refused = |o: &Output, seed: u64| {
        assert_eq!(o.status.code(), Some(1), "{}", common::stderr(o));
        let e = common::stderr(o);
        assert!(e.starts_with("error: "), "{e}");
        assert!(
            e.contains(&format!(
                "teacher/teacher.safetensors: episode 0 (seed {seed}), step 0: the scores [NaN, "
            )),
            "{e}"
        );
        assert!(e.contains("for the observation ["), "{e}");
        assert!(e.contains("are not all finite"), "{e}");
        assert_eq!(e.lines().count(), 1, "{e}");
        e
    };
    let o = run(&["env", "rollout", "--teacher", t, "--episodes", "3"]);
    refused(&o, 0);
    assert!(o.stdout.is_empty(), "no statistics for a refused teacher");
    let data = dir.join("data.csv");
    let o = run(&[
        "collect",
        "--env",
        "cartpole",
        "--teacher",
        t,
        "--episodes",
        "3",
    ]
    .into_iter()
    .chain(["-o", data.to_str().unwrap()])
    .collect::<Vec<_>>());
    refused(&o, 10_000);
    let out = dir.join("derived");
    let o = run(&[
        "derive",
        "--env",
        "cartpole",
        "--teacher",
        t,
        "--data-episodes",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    refused(&o, 10_000);
    // Nothing half-written: the directory holds the teacher alone.
    assert_eq!(common::entries(&dir), ["teacher"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[cfg(feature = "onnx")]
#[test]
fn collect_writes_only_what_dataset_check_accepts() {
    let dir = temp("collect-zero");
    let data = dir.join("data.csv");
    let e = fails(&run(&[
        "collect",
        "--env",
        "cartpole",
        "--teacher",
        "tests/in/onnx/tiny_cartpole.onnx",
        "--episodes",
        "0",
        "-o",
        data.to_str().unwrap(),
    ]));
    assert!(e.contains("--episodes must be at least 1"), "{e}");
    assert!(common::entries(&dir).is_empty());
    // What collect writes, dataset check reads.
    ok(&run(&[
        "collect",
        "--env",
        "cartpole",
        "--teacher",
        "tests/in/onnx/tiny_cartpole.onnx",
        "--episodes",
        "2",
        "-o",
        data.to_str().unwrap(),
    ]));
    let out = ok(&run(&[
        "dataset",
        "check",
        "--env",
        "cartpole",
        "--data",
        data.to_str().unwrap(),
    ]));
    assert!(out.contains("scores: yes"), "{out}");
    std::fs::remove_dir_all(&dir).unwrap();
}
