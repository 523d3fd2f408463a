//! Teachers: deterministic tiny training runs, save/load round trips, card checks, and the
//! ONNX parity with a safetensors teacher of the same weights.

use std::path::{Path, PathBuf};

use efs_core::env::{EnvOptions, make};
use efs_teacher::card::ScoreKind;
use efs_teacher::train::{Algorithm, defaults, teach};
use efs_teacher::{Mlp, MlpSpec, ObsNorm, Teacher, TeacherError};

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("efs-teacher-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn onnx_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/in/onnx")
}

/// A tiny DQN run: a few hundred steps with a small network.
fn tiny_dqn(seed: u64) -> (Mlp, efs_teacher::TeacherCard) {
    let mut spec = defaults("cartpole").unwrap();
    let Algorithm::DoubleDqn(c) = &mut spec.algorithm else {
        panic!("cartpole trains with DQN")
    };
    c.hidden = vec![16, 16];
    c.steps = 400;
    c.learning_starts = 100;
    c.train_freq = 16;
    c.gradient_steps = 4;
    c.validate_every = 200;
    c.validate_episodes = 2;
    teach(&spec, seed, 3, "test", &mut |_| {}).unwrap()
}

/// A tiny MountainCar run with the given normalisation settings and n-step horizon.
fn tiny_mountaincar(
    normalise: bool,
    bounds: Option<(Vec<f64>, Vec<f64>)>,
    n_step: usize,
) -> (Mlp, efs_teacher::TeacherCard) {
    let mut spec = defaults("mountaincar").unwrap();
    let Algorithm::DoubleDqn(c) = &mut spec.algorithm else {
        panic!("mountaincar trains with DQN")
    };
    c.hidden = vec![16, 16];
    c.steps = 450;
    c.learning_starts = 100;
    c.validate_every = 0;
    c.normalise = normalise;
    c.obs_bounds = bounds;
    c.n_step = n_step;
    teach(&spec, 3, 2, "test", &mut |_| {}).unwrap()
}

#[test]
fn dqn_normalisation_options_and_n_step_targets() {
    // Raw observations: the identity, recorded as such.
    let (raw, card) = tiny_mountaincar(false, None, 3);
    assert_eq!(card.obs_norm.mean, [0.0, 0.0]);
    assert_eq!(card.obs_norm.std, [1.0, 1.0]);
    assert!(
        card.obs_norm.source.starts_with("none"),
        "{}",
        card.obs_norm.source
    );
    assert_eq!(card.training.as_ref().unwrap().algorithm, "dqn");
    // Fixed bounds: midpoint and half-width, whatever the warm-up saw.
    let (_, card) = tiny_mountaincar(true, Some((vec![-1.2, -0.07], vec![0.6, 0.07])), 3);
    assert_eq!(card.obs_norm.mean, [-0.3, 0.0]);
    assert_eq!(card.obs_norm.std, [0.5 * (0.6 + 1.2), 0.07]);
    // Warm-up statistics otherwise.
    let (_, card) = tiny_mountaincar(true, None, 3);
    assert!(card.obs_norm.source.contains("100 random warm-up"));
    assert!(card.obs_norm.std[1] < 0.02, "{:?}", card.obs_norm.std);
    // The horizon changes the targets, hence the weights; the same settings repeat exactly.
    let (one, _) = tiny_mountaincar(false, None, 1);
    let (again, _) = tiny_mountaincar(false, None, 3);
    let bytes = raw.to_safetensors().unwrap();
    assert_eq!(bytes, again.to_safetensors().unwrap());
    assert_ne!(bytes, one.to_safetensors().unwrap());
    // n_step and normalise appear in the card only when they differ from the defaults.
    let hyper = &card.training.as_ref().unwrap().hyperparameters;
    assert_eq!(hyper["n_step"], 3);
    let cart = serde_json::to_value(defaults("cartpole").unwrap().algorithm).unwrap();
    assert!(cart.get("n_step").is_none() && cart.get("normalise").is_none());
}

#[test]
fn tiny_dqn_is_deterministic_and_round_trips() {
    let (a, card) = tiny_dqn(7);
    let (b, _) = tiny_dqn(7);
    let (c, _) = tiny_dqn(8);
    let bytes = a.to_safetensors().unwrap();
    assert_eq!(
        bytes,
        b.to_safetensors().unwrap(),
        "same seed, same weights bytes"
    );
    assert_ne!(
        bytes,
        c.to_safetensors().unwrap(),
        "another seed, other weights"
    );
    let t = card.training.as_ref().unwrap();
    assert_eq!((t.steps, t.algorithm.as_str()), (400, "double_dqn"));
    // Training at the multiples of 16 in 101..=400 (112, 128, ..., 400), 4 gradient steps each.
    assert_eq!(t.updates, 19 * 4);
    assert!(t.episodes > 0);
    assert_eq!(card.scores, ScoreKind::QValues);
    assert_eq!(card.architecture.as_ref().unwrap().hidden, [16, 16]);
    let eval = card.evaluation.as_ref().unwrap();
    assert_eq!((eval.episodes, eval.seed), (3, 0));
    assert!(eval.min <= eval.mean && eval.mean <= eval.max);

    // Save, load, and get the same scores and evaluation.
    let dir = temp_dir("roundtrip");
    let mut card = card;
    efs_teacher::teacher::save_teacher(&dir, &a, &mut card).unwrap();
    assert_eq!(
        std::fs::read(dir.join("teacher.safetensors")).unwrap(),
        bytes
    );
    let loaded = Teacher::load(&dir).unwrap();
    let direct = Teacher::from_mlp(a, card.obs_norm.clone(), "direct").unwrap();
    let env = make("cartpole", &EnvOptions::default()).unwrap();
    loaded.check_env(env.as_ref()).unwrap();
    for obs in [
        [0.0, 0.0, 0.0, 0.0],
        [0.1, -0.5, 0.05, 1.0],
        [2.0, 1.0, -0.2, -3.0],
    ] {
        assert_eq!(loaded.scores(&obs).unwrap(), direct.scores(&obs).unwrap());
    }
    let opts = card.env.options();
    let mk = move || make("cartpole", &opts).unwrap();
    let r = loaded.evaluate(&mk, 3, 0).unwrap();
    assert_eq!(r.mean_return(), card.evaluation.as_ref().unwrap().mean);
    // Loading through the weights file and through the card works too.
    Teacher::load(&dir.join("teacher.safetensors")).unwrap();
    Teacher::load(&dir.join("teacher.json")).unwrap();

    // A changed weights file is caught by the digest.
    let mut tampered = bytes.clone();
    let n = tampered.len();
    tampered[n - 1] ^= 1;
    std::fs::write(dir.join("teacher.safetensors"), &tampered).unwrap();
    let e = Teacher::load(&dir).unwrap_err().to_string();
    assert!(e.contains("differs from the card's weights_sha256"), "{e}");
    // A teacher for another environment is refused.
    std::fs::write(dir.join("teacher.safetensors"), &bytes).unwrap();
    let mc = make("mountaincar", &EnvOptions::default()).unwrap();
    let e = Teacher::load(&dir)
        .unwrap()
        .check_env(mc.as_ref())
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("teacher.safetensors: trained on `cartpole`, not `mountaincar`"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn tiny_policy_gradient_is_deterministic() {
    let run = || {
        let mut spec = efs_teacher::train::defaults_for("acrobot", Some("reinforce")).unwrap();
        let Algorithm::Reinforce(c) = &mut spec.algorithm else {
            panic!("acrobot trains with REINFORCE")
        };
        c.steps = 600;
        c.episodes_per_update = 2;
        c.norm_steps = 200;
        c.validate_every_updates = 1;
        c.validate_episodes = 1;
        spec.env.max_steps = 100;
        teach(&spec, 3, 2, "test", &mut |_| {}).unwrap()
    };
    let (a, card) = run();
    let (b, _) = run();
    assert_eq!(a.to_safetensors().unwrap(), b.to_safetensors().unwrap());
    assert_eq!(card.scores, ScoreKind::Logits);
    let t = card.training.unwrap();
    assert_eq!(
        t.steps, 600,
        "2 episodes of 100 steps per update, 3 updates"
    );
    assert_eq!(t.updates, 3);
    assert_eq!(card.obs_norm.mean.len(), 6);
}

#[test]
fn card_rejections() {
    let (mlp, mut card) = tiny_dqn(1);
    let dir = temp_dir("cards");
    efs_teacher::teacher::save_teacher(&dir, &mlp, &mut card).unwrap();
    let text = std::fs::read_to_string(dir.join("teacher.json")).unwrap();
    let check = |edit: &dyn Fn(&str) -> String, expected: &str| {
        let e = efs_teacher::TeacherCard::from_json(&edit(&text), "card.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains(expected), "{e} should contain {expected}");
    };
    check(
        &|t| t.replace("\"efs-teacher\"", "\"other\""),
        "`format` is \"other\"",
    );
    check(
        &|t| t.replace("\"format_version\": 1", "\"format_version\": 9"),
        "unsupported format_version 9",
    );
    check(
        &|t| t.replace("\"input\": 4", "\"input\": 5"),
        "maps 5 inputs to 2 scores, but `cartpole` has 4 observations",
    );
    check(
        &|t| t.replacen("\"x_dot\"", "\"xdot\"", 1),
        "observation or action names do not match",
    );
    check(
        &|t| t.replacen("\"id\": \"cartpole\"", "\"id\": \"hopper\"", 1),
        "unknown environment `hopper`",
    );
    check(
        &|t| t.replacen("\"format\"", "\"colour\": 1, \"format\"", 1),
        "colour",
    );
    check(&|_| " \n".into(), "card.json: the file is empty");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn non_finite_scores_are_refused() {
    let spec = MlpSpec {
        input: 4,
        hidden: vec![3],
        output: 2,
    };
    for bad in [f32::NAN, f32::INFINITY] {
        let layers = vec![
            (vec![0.25; 12], vec![0.0; 3]),
            (vec![0.5; 6], vec![0.0, bad]),
        ];
        let mlp = Mlp::from_weights(&spec, layers).unwrap();
        let t = Teacher::from_mlp(mlp, efs_teacher::ObsNorm::identity(4), "bad").unwrap();
        let obs = [0.5, -0.25, 0.0, 1.0];
        let e = t.act(&obs).unwrap_err();
        assert!(
            matches!(&e, TeacherError::NonFinite { teacher, obs: o, scores }
                if teacher == "bad" && o == &obs && scores[1].to_bits() == bad.to_bits()),
            "{e:?}"
        );
        assert!(e.to_string().starts_with("bad: the scores ["), "{e}");
        let mk = || make("cartpole", &EnvOptions::default()).unwrap();
        assert!(matches!(
            t.evaluate(&mk, 2, 0),
            Err(TeacherError::NonFinite { .. })
        ));
    }
}

#[test]
fn mlp_weights_are_checked() {
    let spec = MlpSpec {
        input: 2,
        hidden: vec![3],
        output: 2,
    };
    let e = Mlp::from_weights(&spec, vec![(vec![0.0; 6], vec![0.0; 3])]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "1 layers of weights for an architecture with 2 layers"
    );
    let e = Mlp::from_weights(
        &spec,
        vec![(vec![0.0; 5], vec![0.0; 3]), (vec![0.0; 6], vec![0.0; 2])],
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "layer 0: expected a 3x2 weight and 3 biases, got 5 and 3 values"
    );
    let other = MlpSpec {
        input: 2,
        hidden: vec![4],
        output: 2,
    };
    let mut rng = efs_teacher::train::stream(0, efs_teacher::train::Streams::Init);
    let bytes = Mlp::init(&spec, &mut rng)
        .unwrap()
        .to_safetensors()
        .unwrap();
    let e = Mlp::from_safetensors(&other, &bytes, "w.safetensors")
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "w.safetensors: `l0.weight` has shape [3, 2], the card's architecture needs [4, 2]"
    );
    let e = Mlp::from_safetensors(&spec, b"garbage", "w.safetensors")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("w.safetensors: not a safetensors file"),
        "{e}"
    );
    // The initialisation is PyTorch's bound: |w| ≤ 1/√fan_in.
    let m = Mlp::init(
        &spec,
        &mut efs_teacher::train::stream(0, efs_teacher::train::Streams::Init),
    )
    .unwrap();
    let w = m.weights().unwrap();
    assert!(w[0].0.iter().all(|x| x.abs() <= 1.0 / 2f32.sqrt()));
    assert!(w[1].0.iter().all(|x| x.abs() <= 1.0 / 3f32.sqrt()));
    assert_eq!(spec.n_params(), 3 * 2 + 3 + 2 * 3 + 2);
}

fn expected_rows() -> Vec<(Vec<f64>, Vec<f64>)> {
    let text = std::fs::read_to_string(onnx_dir().join("tiny_cartpole_expected.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            (v[..4].to_vec(), v[4..].to_vec())
        })
        .collect()
}

fn safetensors_teacher() -> Teacher {
    let spec = MlpSpec {
        input: 4,
        hidden: vec![16, 16],
        output: 2,
    };
    let bytes = std::fs::read(onnx_dir().join("tiny_cartpole.safetensors")).unwrap();
    let mlp = Mlp::from_safetensors(&spec, &bytes, "tiny_cartpole.safetensors").unwrap();
    Teacher::from_mlp(mlp, ObsNorm::identity(4), "tiny").unwrap()
}

#[cfg(feature = "onnx")]
#[test]
fn onnx_matches_safetensors_within_1e_5() {
    let st = safetensors_teacher();
    let rows = expected_rows();
    assert_eq!(rows.len(), 32);
    let env = make("cartpole", &EnvOptions::default()).unwrap();
    for file in ["tiny_cartpole.onnx", "tiny_cartpole_matmul.onnx"] {
        let onnx = Teacher::load(&onnx_dir().join(file)).unwrap();
        onnx.check_env(env.as_ref()).unwrap();
        assert_eq!((onnx.input(), onnx.output()), (4, 2));
        let mut worst = 0f64;
        for (obs, numpy) in &rows {
            let a = onnx.scores(obs).unwrap();
            let b = st.scores(obs).unwrap();
            for k in 0..2 {
                worst = worst.max((f64::from(a[k]) - f64::from(b[k])).abs());
                worst = worst.max((f64::from(a[k]) - numpy[k]).abs());
            }
            assert_eq!(onnx.act(obs).unwrap(), st.act(obs).unwrap());
        }
        assert!(worst < 1e-5, "{file}: largest difference {worst}");
        // The two disagree on nothing over a whole rollout either.
        let mk = || make("cartpole", &EnvOptions::default()).unwrap();
        let (r1, r2) = (
            onnx.evaluate(&mk, 5, 0).unwrap(),
            st.evaluate(&mk, 5, 0).unwrap(),
        );
        assert_eq!(r1, r2);
    }
}

#[cfg(feature = "onnx")]
#[test]
fn onnx_shape_mismatches_are_clear() {
    let cp = make("cartpole", &EnvOptions::default()).unwrap();
    let load = |f: &str| Teacher::load(&onnx_dir().join(f));
    let e = load("bad_input.onnx")
        .unwrap()
        .check_env(cp.as_ref())
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("bad_input.onnx: maps 3 inputs to 2 scores, but `cartpole` has 4 observations (x, x_dot, theta, theta_dot) and 2 actions"),
        "{e}"
    );
    let e = load("bad_output.onnx")
        .unwrap()
        .check_env(cp.as_ref())
        .unwrap_err()
        .to_string();
    assert!(e.ends_with("maps 4 inputs to 3 scores, but `cartpole` has 4 observations (x, x_dot, theta, theta_dot) and 2 actions"), "{e}");
    let mc = make("mountaincar", &EnvOptions::default()).unwrap();
    assert!(
        load("bad_output.onnx")
            .unwrap()
            .check_env(mc.as_ref())
            .is_err()
    );
    let e = load("two_inputs.onnx").unwrap_err();
    assert!(matches!(e, TeacherError::Shape(_)), "{e:?}");
    assert!(
        e.to_string().ends_with(
            "two_inputs.onnx: the graph has 2 inputs (a tensor(float) (batch, 4) and b \
             tensor(float) (batch, 4)); a teacher has one input, the observation"
        ),
        "{e}"
    );
    // Types are named as ONNX names them (tract types int64 results as `TDim`).
    let e = load("int64_output.onnx").unwrap_err().to_string();
    assert!(
        e.ends_with(
            "int64_output.onnx: the output is tensor(int64); a teacher's scores are tensor(float)"
        ),
        "{e}"
    );
    let e = load("int64_input.onnx").unwrap_err().to_string();
    assert!(
        e.ends_with("int64_input.onnx: the input is tensor(int64); a teacher takes the observation as tensor(float)"),
        "{e}"
    );
    let dir = temp_dir("onnx");
    std::fs::write(dir.join("empty.onnx"), b"").unwrap();
    let e = Teacher::load(&dir.join("empty.onnx"))
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("empty.onnx: the file is empty (expected an ONNX model)"),
        "{e}"
    );
    std::fs::write(dir.join("junk.onnx"), b"not a model").unwrap();
    let e = Teacher::load(&dir.join("junk.onnx"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("junk.onnx: not a readable ONNX model"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn safetensors_teacher_matches_numpy() {
    let st = safetensors_teacher();
    for (obs, numpy) in expected_rows() {
        let s = st.scores(&obs).unwrap();
        for k in 0..2 {
            assert!((f64::from(s[k]) - numpy[k]).abs() < 1e-5);
        }
    }
    let e = st.scores(&[1.0, 2.0]).unwrap_err().to_string();
    assert_eq!(e, "tiny takes 4 observations, got 2");
}

/// Every shipped teacher loads, fits its environment and scores exactly what its card says
/// over the card's evaluation episodes (the numbers `env rollout --teacher` prints).
#[test]
fn shipped_teachers_reproduce_their_cards() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../generated/teachers");
    let mut seen = 0;
    for id in efs_core::env::ENV_IDS {
        let dir = root.join(id);
        if !dir.join("teacher.json").exists() {
            continue;
        }
        seen += 1;
        let t = Teacher::load(&dir).unwrap();
        let card = t.card().unwrap().clone();
        assert_eq!(card.env.id, *id);
        let eval = card.evaluation.clone().unwrap();
        let opts = card.env.options();
        let mk = move || make(id, &opts).unwrap();
        let r = t.evaluate(&mk, eval.episodes, eval.seed).unwrap();
        assert_eq!(r.mean_return(), eval.mean, "{id}");
        assert_eq!(
            (r.min_return(), r.max_return()),
            (eval.min, eval.max),
            "{id}"
        );
        assert!(
            card.command
                .as_deref()
                .unwrap()
                .contains(&format!("--env {id}"))
        );
    }
    assert!(seen >= 2, "the shipped teachers are missing");
}

/// The teachers compiled in are the files of `generated/teachers/`: the same labels (so a
/// policy's provenance and reproduce's saved runs name them alike), the same cards and the
/// same scores; and the shipped policies' provenance names them.
#[test]
fn built_in_teachers_are_the_files_on_disk() {
    // Integration tests run in the crate's directory: `../` is the project root.
    let root = Path::new("..");
    let envs: Vec<&str> = efs_teacher::shipped::envs().collect();
    assert_eq!(
        envs,
        [
            "cartpole",
            "acrobot",
            "mountaincar",
            "industrial-benchmark",
            "pendulum",
            "mountaincar-continuous"
        ]
    );
    for env in envs {
        let disk = Teacher::load(&root.join(efs_teacher::shipped::dir(env))).unwrap();
        let built_in = efs_teacher::shipped::load(env).unwrap().unwrap();
        let label = format!("generated/teachers/{env}/teacher.safetensors (sha256:");
        assert!(built_in.label().starts_with(&label), "{}", built_in.label());
        assert_eq!(disk.label().strip_prefix("../"), Some(built_in.label()));
        assert_eq!(disk.card(), built_in.card());
        let probe = make(env, &disk.card().unwrap().env.options()).unwrap();
        built_in.check_env(probe.as_ref()).unwrap();
        for k in 0..20 {
            let obs: Vec<f64> = (0..probe.obs_dim())
                .map(|i| ((k * 7 + i * 3) % 11) as f64 / 5.0 - 1.0)
                .collect();
            assert_eq!(disk.scores(&obs).unwrap(), built_in.scores(&obs).unwrap());
        }
        assert_eq!(built_in.is_continuous(), probe.is_continuous(), "{env}");
        if built_in.is_continuous() {
            // No policy has been derived from a continuous teacher yet.
            continue;
        }
        let policy =
            std::fs::read_to_string(root.join(format!("generated/{env}/policy.json"))).unwrap();
        assert!(
            policy.contains(&format!("\"teacher\": \"{}\"", built_in.label())),
            "generated/{env}/policy.json does not name {}",
            built_in.label()
        );
    }
    assert!(efs_teacher::shipped::load("nope").is_none());
}

/// The plain forward pass (`efs_teacher`'s `dense` module, what `Mlp::forward_one` runs) gives
/// candle's f32 scores bit for bit: on every state the shipped teachers visit over their
/// cards' first evaluation episodes, and on random networks whose shapes reach every path of
/// the kernel (tails of 1..7 inputs, depth blocks past 1024, layers wider than 256).
#[test]
fn the_plain_forward_pass_gives_candles_scores_bit_for_bit() {
    use efs_teacher::teacher::Backend;
    use std::sync::atomic::{AtomicUsize, Ordering};

    let bits = |s: &[f32]| s.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    // The built-in teachers (the files of generated/teachers/, as
    // built_in_teachers_are_the_files_on_disk checks).
    let mut seen = 0;
    for id in efs_teacher::shipped::envs() {
        let t = efs_teacher::shipped::load(id).unwrap().unwrap();
        if t.is_continuous() {
            // continuous_teachers_command_as_they_do_one_observation_at_a_time
            continue;
        }
        seen += 1;
        let Backend::Candle(mlp) = t.backend() else {
            panic!("{id}: the shipped teacher is a candle MLP")
        };
        assert!(mlp.runs_plain(), "{id}");
        let eval = t.card().unwrap().evaluation.clone().unwrap();
        let opts = t.card().unwrap().env.options();
        let (steps, differ) = (AtomicUsize::new(0), AtomicUsize::new(0));
        let policy = |obs: &[f64]| {
            let mut x = Vec::new();
            t.norm().apply(obs, &mut x);
            let plain = mlp.forward_one(&x).unwrap();
            let candle = mlp.forward_one_candle(&x).unwrap();
            steps.fetch_add(1, Ordering::Relaxed);
            if bits(&plain) != bits(&candle) {
                differ.fetch_add(1, Ordering::Relaxed);
            }
            efs_core::ops::argmax_f32(&candle)
        };
        let mk = move || make(id, &opts).unwrap();
        let episodes = eval.episodes.min(10);
        let r = efs_core::env::rollout::rollout(&mk, &policy, episodes, eval.seed).unwrap();
        let steps = steps.into_inner();
        assert_eq!(steps, r.lengths.iter().sum::<usize>());
        assert!(steps >= 500, "{id}: {steps} steps");
        assert_eq!(differ.into_inner(), 0, "{id}: of {steps} states");
    }
    assert_eq!(seen, 4, "the shipped teachers are missing");

    use rand::{Rng as _, SeedableRng as _};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let shapes: &[(usize, &[usize], usize)] = &[
        (1, &[3], 1),
        (2, &[257], 3),
        (3, &[300, 9], 2),
        (5, &[256, 256], 2),
        (7, &[13, 64], 4),
        (9, &[1030], 2),
        (1100, &[17], 3),
        (70, &[513, 129], 2),
    ];
    for &(input, hidden, output) in shapes {
        let spec = MlpSpec {
            input,
            hidden: hidden.to_vec(),
            output,
        };
        let mlp = Mlp::init(&spec, &mut rng).unwrap();
        // gemm's gevv (a layer wider than 256 on at most two inputs) is left to candle.
        assert_eq!(mlp.runs_plain(), input > 2 || hidden[0] <= 256, "{spec:?}");
        for trial in 0..40 {
            // Ordinary values, then large and tiny ones (cancellation, subnormals), then zeros.
            let scale = [1.0f32, 1e6, 1e-30, 0.0][trial % 4];
            let x: Vec<f32> = (0..input)
                .map(|_| (2.0 * rng.random::<f32>() - 1.0) * scale)
                .collect();
            let plain = mlp.forward_one(&x).unwrap();
            let candle = mlp.forward_one_candle(&x).unwrap();
            assert_eq!(bits(&plain), bits(&candle), "{spec:?}, trial {trial}");
        }
    }
}

/// The lockstep rollout of every shipped teacher (one batched forward pass per step,
/// `Teacher::evaluate`) plays the episodes of the one-observation-at-a-time rollout step for
/// step: the same returns and lengths, and on every state the batch's scores are candle's
/// bits. Also on random networks: every row of a batch of 1 to 21 has candle's bits.
#[test]
fn lockstep_teachers_act_as_they_do_one_observation_at_a_time() {
    use efs_teacher::teacher::Backend;
    use std::sync::Mutex;

    let bits = |s: &[f32]| s.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    for id in efs_teacher::shipped::envs() {
        let t = efs_teacher::shipped::load(id).unwrap().unwrap();
        if t.is_continuous() {
            continue;
        }
        let Backend::Candle(mlp) = t.backend() else {
            panic!("{id}: the shipped teacher is a candle MLP")
        };
        let opts = t.card().unwrap().env.options();
        let mk = move || make(id, &opts).unwrap();
        let (episodes, seed) = (21, 3_000_000);
        // One at a time, through candle's tensors.
        let candle = |obs: &[f64]| {
            let mut x = Vec::new();
            t.norm().apply(obs, &mut x);
            efs_core::ops::argmax_f32(&mlp.forward_one_candle(&x).unwrap())
        };
        let one = efs_core::env::rollout::rollout(&mk, &candle, episodes, seed).unwrap();
        let batched = t.evaluate(&mk, episodes, seed).unwrap();
        let r_bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(batched.lengths, one.lengths, "{id}");
        assert_eq!(r_bits(&batched.returns), r_bits(&one.returns), "{id}");
        // Scores, row by row, inside batches of the rollout's own making.
        let rows_seen = Mutex::new(0usize);
        let check = |obs: &[f64], actions: &mut [usize]| {
            let scores = t.scores_rows(obs, actions.len()).unwrap();
            let k = scores.len() / actions.len();
            for (r, o) in obs.chunks_exact(obs.len() / actions.len()).enumerate() {
                let mut x = Vec::new();
                t.norm().apply(o, &mut x);
                let alone = mlp.forward_one_candle(&x).unwrap();
                assert_eq!(bits(&scores[r * k..(r + 1) * k]), bits(&alone), "{id}");
            }
            t.act_rows(obs, actions).unwrap();
            *rows_seen.lock().unwrap() += actions.len();
        };
        let r = efs_core::env::rollout::rollout_rows(&mk, &check, 9, seed, 9).unwrap();
        assert_eq!(*rows_seen.lock().unwrap(), r.total_steps(), "{id}");
        assert_eq!(r.lengths, one.lengths[..9], "{id}");
    }

    use rand::{Rng as _, SeedableRng as _};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
    for (input, hidden, output) in [
        (4, vec![256, 256], 2),
        (3, vec![13, 40], 5),
        (9, vec![1030], 2),
    ] {
        let spec = MlpSpec {
            input,
            hidden,
            output,
        };
        let mlp = Mlp::init(&spec, &mut rng).unwrap();
        for n in [1usize, 7, 8, 21] {
            let x: Vec<f32> = (0..n * input)
                .map(|_| 4.0 * rng.random::<f32>() - 2.0)
                .collect();
            let batch = mlp.forward_rows(&x).unwrap();
            for (r, row) in x.chunks_exact(input).enumerate() {
                let alone = mlp.forward_one_candle(row).unwrap();
                assert_eq!(
                    bits(&batch[r * output..(r + 1) * output]),
                    bits(&alone),
                    "{spec:?} n {n}"
                );
            }
        }
    }
}
