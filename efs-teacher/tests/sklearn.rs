//! scikit-learn models exported by skl2onnx, loaded as teachers: tract's scores against
//! onnxruntime's, the episodes onnxruntime played replayed step by step, ZipMap and plain
//! exports, the ONNX-ML linear models, trailing reshapes, cards and directories naming ONNX
//! models, and the errors of outputs and operators the loader cannot take.
//!
//! The models and onnxruntime's outputs are made by `tests/in/onnx/sklearn/make_sklearn.py`
//! (its versions in `requirements.txt` beside it); these tests need only the committed files.
#![cfg(feature = "onnx")]

use std::path::{Path, PathBuf};

use efs_core::env::{EnvOptions, make};
use efs_teacher::teacher::{LoadOptions, sha256_hex};
use efs_teacher::{Teacher, TeacherError};

/// How far tract's scores may be from onnxruntime's (both compute in float32).
const TOLERANCE: f32 = 1e-5;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/in/onnx/sklearn")
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("efs-sklearn-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn load(name: &str) -> Teacher {
    Teacher::load(&dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn load_err(name: &str, output: Option<&str>) -> String {
    let options = LoadOptions {
        onnx_output: output.map(str::to_owned),
    };
    Teacher::load_with(&dir().join(name), &options)
        .map(|_| ())
        .unwrap_err()
        .to_string()
}

/// CartPole with the project's step limit, as the episodes were played.
fn cartpole() -> Box<dyn efs_core::env::Env> {
    make(
        "cartpole",
        &EnvOptions {
            max_steps: Some(1001),
            ..EnvOptions::default()
        },
    )
    .unwrap()
}

/// `<model>.expected.csv`: the observations and onnxruntime's scores and action.
fn expected(model: &str) -> Vec<(Vec<f64>, Vec<f32>, usize)> {
    let path = dir().join(model.replace(".onnx", ".expected.csv"));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let n_scores = header.iter().filter(|h| h.starts_with("score_")).count();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let obs = cells[..4].iter().map(|c| c.parse().unwrap()).collect();
            let scores = cells[4..4 + n_scores]
                .iter()
                .map(|c| c.parse().unwrap())
                .collect();
            (obs, scores, cells[4 + n_scores].parse().unwrap())
        })
        .collect()
}

/// The episodes onnxruntime played: (model, seed, return, length, actions).
fn episodes() -> Vec<(String, u64, f64, usize, Vec<usize>)> {
    let text = std::fs::read_to_string(dir().join("episodes.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let actions = c[4].bytes().map(|b| usize::from(b - b'0')).collect();
            (
                c[0].to_owned(),
                c[1].parse().unwrap(),
                c[2].parse().unwrap(),
                c[3].parse().unwrap(),
                actions,
            )
        })
        .collect()
}

#[test]
fn tract_gives_onnxruntimes_scores_and_actions() {
    let env = cartpole();
    for model in [
        "mlp_zipmap.onnx",
        "mlp.onnx",
        "mlp_regressor.onnx",
        "logreg.onnx",
        "linreg.onnx",
        "scaler_logreg_std.onnx",
    ] {
        let t = load(model);
        t.check_env(env.as_ref()).unwrap();
        let rows = expected(model);
        assert!(rows.len() == 100, "{model}: {} rows", rows.len());
        let (mut worst, mut near_ties) = (0.0f32, 0);
        for (obs, ort, ort_action) in &rows {
            let s = t.scores(obs).unwrap();
            assert_eq!(s.len(), ort.len(), "{model}");
            for (a, b) in s.iter().zip(ort) {
                worst = worst.max((a - b).abs());
            }
            // Two scores closer than the tolerance could be ordered either way by rounding.
            if (ort[0] - ort[1]).abs() > 2.0 * TOLERANCE {
                assert_eq!(t.act(obs).unwrap(), *ort_action, "{model} at {obs:?}");
            } else {
                near_ties += 1;
            }
        }
        eprintln!(
            "{model}: largest difference from onnxruntime {worst:e} over {} observations ({near_ties} near ties)",
            rows.len()
        );
        assert!(worst <= TOLERANCE, "{model}: {worst}");
    }
}

#[test]
fn classifiers_play_the_episodes_onnxruntime_played() {
    let eps = episodes();
    assert_eq!(eps.len(), 30);
    for model in ["mlp_zipmap.onnx", "mlp.onnx", "logreg.onnx"] {
        let t = load(model);
        let mut returns = Vec::new();
        for (_, seed, ort_return, ort_length, ort_actions) in eps.iter().filter(|e| e.0 == model) {
            let mut env = cartpole();
            let mut obs = vec![0.0; 4];
            env.reset(Some(*seed), &mut obs);
            let (mut ret, mut step) = (0.0, 0usize);
            loop {
                let a = t.act(&obs).unwrap();
                assert_eq!(
                    a, ort_actions[step],
                    "{model}, seed {seed}, step {step}: tract acts {a} at {obs:?}, onnxruntime {}",
                    ort_actions[step]
                );
                let r = env.step(a, &mut obs).unwrap();
                ret += r.reward;
                step += 1;
                if r.terminated || r.truncated {
                    break;
                }
            }
            assert_eq!(
                (ret, step),
                (*ort_return, *ort_length),
                "{model}, seed {seed}"
            );
            returns.push(ret);
        }
        assert_eq!(returns.len(), 10, "{model}");
        let mean = returns.iter().sum::<f64>() / returns.len() as f64;
        eprintln!("{model}: CartPole return {mean} over seeds 0..9, as onnxruntime played");
        // The MLP imitates the shipped teacher well enough to balance to the step limit.
        if model.starts_with("mlp") {
            assert_eq!(mean, 1001.0, "{model}");
        }
    }
}

#[test]
fn zipmap_and_plain_exports_give_the_same_scores() {
    let (zipmap, plain) = (load("mlp_zipmap.onnx"), load("mlp.onnx"));
    for (obs, _, _) in expected("mlp.onnx") {
        assert_eq!(zipmap.scores(&obs).unwrap(), plain.scores(&obs).unwrap());
    }
    // Naming the outputs explicitly reads the same tensors.
    for (model, output) in [
        ("mlp_zipmap.onnx", "output_probability"),
        ("mlp.onnx", "probabilities"),
    ] {
        let t = Teacher::load_with(
            &dir().join(model),
            &LoadOptions {
                onnx_output: Some(output.into()),
            },
        )
        .unwrap();
        assert!(
            t.label().ends_with(&format!(", output {output})")),
            "{}",
            t.label()
        );
        let obs = [0.01, 0.2, -0.03, -0.3];
        assert_eq!(t.scores(&obs).unwrap(), plain.scores(&obs).unwrap());
    }
    // Without a name the label is the file and its digest alone.
    assert!(plain.label().ends_with(&format!(
        "mlp.onnx (sha256:{})",
        &sha256_hex(&std::fs::read(dir().join("mlp.onnx")).unwrap())[..16]
    )));
}

#[test]
fn a_directory_with_only_model_onnx_and_a_card_naming_an_onnx_model_load() {
    let tmp = temp_dir("card");
    let bytes = std::fs::read(dir().join("mlp_zipmap.onnx")).unwrap();
    let only = tmp.join("only");
    std::fs::create_dir(&only).unwrap();
    std::fs::write(only.join("model.onnx"), &bytes).unwrap();
    let reference = load("mlp_zipmap.onnx");
    let t = Teacher::load(&only).unwrap();
    assert!(
        t.label()
            .starts_with(&only.join("model.onnx").display().to_string())
    );
    let obs = [0.01, 0.2, -0.03, -0.3];
    assert_eq!(t.scores(&obs).unwrap(), reference.scores(&obs).unwrap());

    // A card: the environment, the names, an ONNX model, its digest and the normalisation
    // applied before it (here the identity), no architecture.
    let card = |weights: &str, digest: &str, extra: &str| {
        format!(
            r#"{{
  "format": "efs-teacher",
  "format_version": 1,
  "env": {{"id": "cartpole", "max_steps": 1001}},
  "observations": ["x", "x_dot", "theta", "theta_dot"],
  "actions": ["push_left", "push_right"],
  "scores": "probabilities",
  "weights": "{weights}",
  "weights_sha256": "{digest}",
  "obs_norm": {{"mean": [0, 0, 0, 0], "std": [1, 1, 1, 1]}},{extra}
  "tool_version": "test"
}}"#
        )
    };
    let carded = tmp.join("carded");
    std::fs::create_dir(&carded).unwrap();
    std::fs::write(carded.join("mlp.onnx"), &bytes).unwrap();
    let digest = sha256_hex(&bytes);
    std::fs::write(carded.join("teacher.json"), card("mlp.onnx", &digest, "")).unwrap();
    for path in [carded.clone(), carded.join("teacher.json")] {
        let t = Teacher::load(&path).unwrap();
        assert_eq!(
            t.label(),
            format!(
                "{} (sha256:{})",
                carded.join("mlp.onnx").display(),
                &digest[..16]
            )
        );
        assert_eq!(t.card().unwrap().env.id, "cartpole");
        t.check_env(cartpole().as_ref()).unwrap();
        assert_eq!(t.scores(&obs).unwrap(), reference.scores(&obs).unwrap());
    }
    // The card may name the output; the label says so.
    std::fs::write(
        carded.join("named.json"),
        card(
            "mlp.onnx",
            &digest,
            "\n  \"onnx_output\": \"output_probability\",",
        ),
    )
    .unwrap();
    let t = Teacher::load(&carded.join("named.json")).unwrap();
    assert!(
        t.label().ends_with(", output output_probability)"),
        "{}",
        t.label()
    );
    // A normalisation in the card applies before the model.
    let scaled =
        card("mlp.onnx", &digest, "").replace(r#""std": [1, 1, 1, 1]"#, r#""std": [2, 2, 2, 2]"#);
    std::fs::write(carded.join("scaled.json"), scaled).unwrap();
    let t = Teacher::load(&carded.join("scaled.json")).unwrap();
    let half: Vec<f64> = obs.iter().map(|x| x / 2.0).collect();
    assert_eq!(t.scores(&obs).unwrap(), reference.scores(&half).unwrap());
    // Refused: a wrong digest, an ONNX output for safetensors weights, a card whose names do
    // not fit the model.
    std::fs::write(
        carded.join("bad.json"),
        card("mlp.onnx", &"0".repeat(64), ""),
    )
    .unwrap();
    let e = Teacher::load(&carded.join("bad.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("differs from the card's weights_sha256"), "{e}");
    std::fs::write(
        carded.join("st.json"),
        card(
            "teacher.safetensors",
            &digest,
            "\n  \"architecture\": {\"input\": 4, \"hidden\": [8], \"output\": 2},\n  \"onnx_output\": \"x\",",
        ),
    )
    .unwrap();
    let e = Teacher::load(&carded.join("st.json"))
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with(
            "st.json: `onnx_output` is for ONNX weights, and `weights` is \"teacher.safetensors\""
        ),
        "{e}"
    );
    let acrobot = card("mlp.onnx", &digest, "")
        .replace("\"cartpole\"", "\"acrobot\"")
        .replace(
            r#"["x", "x_dot", "theta", "theta_dot"]"#,
            r#"["cos_theta1", "sin_theta1", "cos_theta2", "sin_theta2", "theta1_dot", "theta2_dot"]"#,
        )
        .replace(
            r#"["push_left", "push_right"]"#,
            r#"["torque_neg", "torque_zero", "torque_pos"]"#,
        )
        .replace("[0, 0, 0, 0]", "[0, 0, 0, 0, 0, 0]")
        .replace("[1, 1, 1, 1]", "[1, 1, 1, 1, 1, 1]");
    std::fs::write(carded.join("acrobot.json"), acrobot).unwrap();
    let e = Teacher::load(&carded.join("acrobot.json"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("mlp.onnx: maps 4 inputs to 2 scores, but its card")
            && e.ends_with("acrobot.json lists 6 observations and 3 actions"),
        "{e}"
    );
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn outputs_are_chosen_by_name_and_the_errors_list_them() {
    // Two float heads: a name is needed, and either head can be read.
    let e = load_err("two_float_outputs.onnx", None);
    assert!(
        e.ends_with(
            "two_float_outputs.onnx: the graph has 2 float outputs, logits tensor(float) \
             (batch, 2) and value tensor(float) (batch, 1) (choose the scores with \
             --onnx-output NAME, or `onnx_output` in the teacher's card)"
        ),
        "{e}"
    );
    for (output, n) in [("logits", 2), ("value", 1)] {
        let t = Teacher::load_with(
            &dir().join("two_float_outputs.onnx"),
            &LoadOptions {
                onnx_output: Some(output.into()),
            },
        )
        .unwrap();
        assert_eq!(t.output(), n, "{output}");
    }
    let e = load_err("mlp_zipmap.onnx", Some("probs"));
    assert!(
        e.ends_with(
            "mlp_zipmap.onnx: no output is named `probs` (the outputs: output_label \
             tensor(int64) (?) and output_probability seq(map(int64, tensor(float))) (a ZipMap \
             of its input))"
        ),
        "{e}"
    );
    let e = load_err("mlp.onnx", Some("label"));
    assert!(
        e.ends_with(
            "mlp.onnx: the output `label` is tensor(int64); a teacher's scores are tensor(float)"
        ),
        "{e}"
    );
}

#[test]
fn reshapes_and_operators_the_loader_cannot_take_are_explained() {
    // skl2onnx's MLPRegressor ends in Reshape(-1, 1): read through, two scores.
    assert_eq!(load("mlp_regressor.onnx").output(), 2);
    let e = load_err("ambiguous_reshape.onnx", None);
    assert!(
        e.ends_with(
            "ambiguous_reshape.onnx: for one observation the output `variable` has shape (6, \
             1), a Reshape of a tensor of shape (1, 2, 3): which of its values are the action \
             scores is ambiguous (a teacher gives (1, n_actions); a trailing Reshape to \
             (batch·n, 1) is read through only when it reshapes (1, n): export the scores \
             before the Reshape)"
        ),
        "{e}"
    );
    let e = Teacher::load(&dir().join("scaler_logreg.onnx")).unwrap_err();
    assert!(matches!(e, TeacherError::Onnx(_)), "{e:?}");
    assert!(
        e.to_string().ends_with(
            "scaler_logreg.onnx: the operator Scaler (ai.onnx.ml) is not supported by the ONNX \
             engine, tract (skl2onnx exports Scaler with standard operators given \
             to_onnx(..., black_op={'Scaler'}))"
        ),
        "{e}"
    );
}
