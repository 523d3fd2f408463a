//! Continuous teachers: cards with `commands` (round trips, version and refusals), the
//! command mappings, `commands_rows` against `commands` row by row, non-finite outputs, and
//! the shipped TD3 teachers (`pendulum`, `mountaincar-continuous`): compiled in, replaying
//! their cards' evaluations exactly, and acting in lockstep as one observation at a time.

use std::path::Path;

use efs_core::env::rollout::run_episode_commands;
use efs_core::env::{EnvOptions, make};
use efs_teacher::card::{
    Bound, CONTINUOUS_CARD_VERSION, CardCommands, CommandOutput, Evaluation, ScoreKind,
};
use efs_teacher::teacher::Backend;
use efs_teacher::{Mlp, MlpSpec, ObsNorm, Teacher, TeacherCard, TeacherError};

const CONTINUOUS: [&str; 2] = ["pendulum", "mountaincar-continuous"];

fn root() -> &'static Path {
    // Integration tests run in the crate's directory: `../` is the project root.
    Path::new("..")
}

fn card_text(env: &str) -> String {
    std::fs::read_to_string(root().join(format!("generated/teachers/{env}/teacher.json"))).unwrap()
}

fn env(id: &str) -> Box<dyn efs_core::env::Env> {
    make(id, &EnvOptions::default()).unwrap()
}

/// Observations spread over a box around the environment's states.
fn probes(dim: usize, n: usize) -> Vec<f64> {
    (0..n * dim)
        .map(|k| ((k * 7 + (k / dim) * 3) % 23) as f64 / 11.0 - 1.0)
        .collect()
}

/// Every shipped card reads back and writes out byte for byte: the continuous ones with
/// `commands`, the discrete ones without (the field is left out, not written as null).
#[test]
fn cards_round_trip_byte_for_byte() {
    for env in efs_teacher::shipped::envs() {
        let text = card_text(env);
        let card = TeacherCard::from_json(&text, env).unwrap();
        assert_eq!(card.to_json(), text, "{env}");
        let continuous = CONTINUOUS.contains(&env);
        assert_eq!(card.commands.is_some(), continuous, "{env}");
        assert!(!continuous || !text.contains("\"commands\": null"));
        if continuous {
            assert_eq!(card.format_version, CONTINUOUS_CARD_VERSION);
            assert_eq!(card.scores, ScoreKind::Commands);
            let c = card.commands.as_ref().unwrap();
            assert_eq!(c.output, CommandOutput::TanhScaled);
            let want: Vec<Bound> = env_bounds(env);
            assert_eq!(c.bounds, want);
            assert_eq!(card.training.as_ref().unwrap().algorithm, "td3");
        } else {
            assert_eq!(card.format_version, 1);
            assert!(!text.contains("\"commands\""), "{env}");
        }
    }
}

fn env_bounds(id: &str) -> Vec<Bound> {
    env(id)
        .action_bounds()
        .unwrap()
        .iter()
        .map(|&b| Bound::from(b))
        .collect()
}

/// The card checks of continuous actions name the file and say what is wrong.
#[test]
fn commands_cards_are_checked_against_the_environment() {
    let pendulum = card_text("pendulum");
    let check = |text: &str, expected: &str| {
        let e = TeacherCard::from_json(text, "p.json")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("p.json: "), "{e}");
        assert!(e.contains(expected), "{e} should contain {expected}");
    };
    let bounds = "\"bounds\": [\n      [\n        -2.0,\n        2.0\n      ]\n    ]";
    assert!(pendulum.contains(bounds));
    check(
        &pendulum.replace(bounds, "\"bounds\": [[-2.0, 3.0]]"),
        "the command bounds [[-2, 3]] differ from `pendulum`'s [[-2, 2]]",
    );
    check(
        &pendulum.replace(bounds, "\"bounds\": [[-2.0, 2.0], [-2.0, 2.0]]"),
        "`commands` has 2 bounds, but `pendulum` has 1 command components (torque)",
    );
    check(
        &pendulum.replace("\"format_version\": 2", "\"format_version\": 1"),
        "a card with `commands` has format_version 2, not 1",
    );
    check(
        &pendulum.replace("\"scores\": \"commands\"", "\"scores\": \"q_values\""),
        "a card with `commands` has `scores` \"commands\"",
    );
    check(
        &pendulum.replace("\"output\": \"tanh_scaled\"", "\"output\": \"sigmoid\""),
        "unknown variant `sigmoid`",
    );
    // Without `commands`, a continuous environment's card is refused.
    let card = TeacherCard::from_json(&pendulum, "p.json").unwrap();
    let mut bare = card.clone();
    bare.commands = None;
    check(
        &bare.to_json(),
        "`pendulum` has continuous actions (torque): the card needs `commands`",
    );
    // A discrete environment's card refuses `commands`, `scores` "commands" and version 2.
    let cartpole = card_text("cartpole");
    let mut c = TeacherCard::from_json(&cartpole, "c.json").unwrap();
    c.commands = Some(CardCommands {
        output: CommandOutput::Clipped,
        bounds: vec![Bound::from([-1.0, 1.0]); 2],
    });
    check(
        &c.to_json(),
        "`commands` is for continuous actions, but `cartpole` has discrete actions (push_left, push_right)",
    );
    check(
        &cartpole.replace("\"scores\": \"q_values\"", "\"scores\": \"commands\""),
        "`scores` is \"commands\", but `cartpole` has discrete actions",
    );
    check(
        &cartpole.replace("\"format_version\": 1", "\"format_version\": 2"),
        "format_version 2 is for continuous actions",
    );
    check(
        &cartpole.replace("\"format_version\": 1", "\"format_version\": 3"),
        "unsupported format_version 3",
    );
}

/// The three mappings, the final clip, and their names.
#[test]
fn command_outputs_map_and_clip() {
    let b = Bound::from([-2.0, 2.0]);
    assert_eq!(CommandOutput::Clipped.command(0.5, &b), 0.5);
    assert_eq!(CommandOutput::Clipped.command(7.0, &b), 2.0);
    assert_eq!(CommandOutput::Clipped.command(-7.0, &b), -2.0);
    assert_eq!(CommandOutput::UnitScaled.command(0.25, &b), 0.5);
    assert_eq!(CommandOutput::UnitScaled.command(1.5, &b), 2.0);
    assert_eq!(CommandOutput::UnitScaled.command(-1.0, &b), -2.0);
    assert_eq!(CommandOutput::TanhScaled.command(0.0, &b), 0.0);
    assert_eq!(CommandOutput::TanhScaled.command(100.0, &b), 2.0);
    // Through black_box: the compiler could fold a constant `tanh` with another libm.
    let y = std::hint::black_box(0.3f32);
    assert_eq!(
        CommandOutput::TanhScaled.command(y, &b),
        f64::from(-2.0f32 + (y.tanh() + 1.0) * (0.5 * 4.0))
    );
    // An asymmetric box: MountainCarContinuous's is [-1, 1]; check the offset too.
    let a = Bound::from([0.0, 10.0]);
    assert_eq!(CommandOutput::UnitScaled.command(0.0, &a), 5.0);
    for o in [
        CommandOutput::TanhScaled,
        CommandOutput::UnitScaled,
        CommandOutput::Clipped,
    ] {
        assert_eq!(o.name().parse::<CommandOutput>(), Ok(o));
        assert_eq!(o.name().replace('_', "-").parse::<CommandOutput>(), Ok(o));
        assert_eq!(o.to_string(), o.name());
    }
    let e = "sigmoid".parse::<CommandOutput>().unwrap_err();
    assert!(e.contains("unit-scaled, tanh-scaled, clipped"), "{e}");
}

/// The compiled-in continuous teachers are the files on disk, TD3 actors whose commands
/// are `td3::actor_commands`' bit for bit; `commands_rows` gives each row the bits
/// `commands` gives it alone; `act` is an error.
#[test]
fn shipped_continuous_teachers_command_row_by_row() {
    for id in CONTINUOUS {
        let t = efs_teacher::shipped::load(id).unwrap().unwrap();
        let disk = Teacher::load(&root().join(efs_teacher::shipped::dir(id))).unwrap();
        assert_eq!(t.card(), disk.card());
        assert!(t.is_continuous() && disk.is_continuous());
        assert_eq!(t.bounds(), Some(env_bounds(id).as_slice()));
        assert_eq!(t.command_output(), Some(CommandOutput::TanhScaled));
        t.check_env(env(id).as_ref()).unwrap();
        let Backend::Candle(mlp) = t.backend() else {
            panic!("{id}: a candle MLP")
        };
        let raw: Vec<[f64; 2]> = env_bounds(id).into_iter().map(<[f64; 2]>::from).collect();
        let (dim, n) = (t.input(), 37);
        let obs = probes(dim, n);
        let rows = t.commands_rows(&obs, n).unwrap();
        assert_eq!(rows.len(), n * t.output());
        for (r, o) in obs.chunks_exact(dim).enumerate() {
            let one = t.commands(o).unwrap();
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&rows[r..r + 1]), bits(&one), "{id} row {r}");
            let actor = efs_teacher::td3::actor_commands(mlp, &raw, o).unwrap();
            assert_eq!(bits(&actor), bits(&one), "{id} row {r}");
            assert_eq!(disk.commands(o).unwrap(), one);
        }
        assert!(t.commands_rows(&obs, n + 1).is_err());
        let e = t.act(&obs[..dim]).unwrap_err().to_string();
        assert!(e.contains("gives commands (continuous actions)"), "{e}");
        // A continuous teacher does not fit a discrete environment.
        let e = t
            .check_env(env("cartpole").as_ref())
            .unwrap_err()
            .to_string();
        assert!(e.contains(&format!("trained on `{id}`")), "{e}");
    }
}

/// The card replay: each compiled-in continuous teacher, evaluated on its card's episodes
/// (seeds 0..99, the lockstep `rollout_commands`), gives exactly the card's figures; the
/// first 21 episodes are those of `run_episode_commands` one observation at a time, and of
/// `td3::evaluate_actor`, return for return.
#[test]
fn shipped_continuous_teachers_replay_their_cards() {
    for id in CONTINUOUS {
        let t = efs_teacher::shipped::load(id).unwrap().unwrap();
        let card = t.card().unwrap().clone();
        let eval = card.evaluation.clone().unwrap();
        assert_eq!((eval.episodes, eval.seed), (100, 0));
        let opts = card.env.options();
        let mk = move || make(id, &opts).unwrap();
        let r = t.evaluate(&mk, eval.episodes, eval.seed).unwrap();
        assert_eq!(Evaluation::of(&r), eval, "{id}");
        eprintln!(
            "{id}: mean {} over {} episodes (mean length {})",
            eval.mean, eval.episodes, eval.mean_length
        );
        let mut one = Vec::new();
        for seed in 0..21 {
            let policy = |o: &[f64], c: &mut [f64]| c.copy_from_slice(&t.commands(o).unwrap());
            one.push(run_episode_commands(mk().as_mut(), &policy, Some(seed)).unwrap());
        }
        let lock: Vec<(f64, usize)> = r.returns[..21]
            .iter()
            .copied()
            .zip(r.lengths[..21].iter().copied())
            .collect();
        assert_eq!(lock, one, "{id}");
        let Backend::Candle(mlp) = t.backend() else {
            panic!("{id}: a candle MLP")
        };
        let actor = efs_teacher::td3::evaluate_actor(id, mlp, 0, 21).unwrap();
        assert_eq!(actor, r.returns[..21], "{id}");
    }
    // The goal: MountainCarContinuous's teacher reaches the flag in every episode.
    let mc = efs_teacher::shipped::load("mountaincar-continuous")
        .unwrap()
        .unwrap();
    let e = mc.card().unwrap().evaluation.clone().unwrap();
    assert!(e.min > 90.0, "{e:?}");
}

/// A NaN or infinite network output is a `NonFinite` error naming the teacher and the
/// observation, from `commands`, `commands_rows` and `evaluate`.
#[test]
fn non_finite_outputs_are_refused() {
    let spec = MlpSpec {
        input: 3,
        hidden: vec![2],
        output: 1,
    };
    for bad in [f32::NAN, f32::INFINITY] {
        let layers = vec![(vec![0.25; 6], vec![0.0; 2]), (vec![0.5; 2], vec![bad])];
        let mlp = Mlp::from_weights(&spec, layers).unwrap();
        let t = Teacher::from_mlp(mlp, ObsNorm::identity(3), "bad")
            .unwrap()
            .with_commands(CardCommands {
                output: CommandOutput::TanhScaled,
                bounds: vec![Bound::from([-2.0, 2.0])],
            })
            .unwrap();
        let obs = [1.0, 0.0, 0.5];
        let e = t.commands(&obs).unwrap_err();
        assert!(
            matches!(&e, TeacherError::NonFinite { teacher, obs: o, .. }
                if teacher == "bad" && o == &obs),
            "{e:?}"
        );
        let two = [0.0, 1.0, 0.0, 1.0, 0.0, 0.5];
        assert!(matches!(
            t.commands_rows(&two, 2),
            Err(TeacherError::NonFinite { .. })
        ));
        let mk = || env("pendulum");
        assert!(matches!(
            t.evaluate(&mk, 2, 0),
            Err(TeacherError::NonFinite { .. })
        ));
    }
    // Bounds in number: one per output.
    let mlp = Mlp::from_weights(
        &spec,
        vec![(vec![0.0; 6], vec![0.0; 2]), (vec![0.0; 2], vec![0.0])],
    )
    .unwrap();
    let e = Teacher::from_mlp(mlp, ObsNorm::identity(3), "two")
        .unwrap()
        .with_commands(CardCommands {
            output: CommandOutput::Clipped,
            bounds: vec![Bound::from([-1.0, 1.0]); 2],
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("has 1 outputs, but 2 command bounds"), "{e}");
}
