//! The pipeline on continuous actions: Pendulum with a rule teacher whose command is a
//! clipped linear function of the observations. Evolution, simplification (both series),
//! DAgger relabelling, the binary32 and printed checks and the held-out episodes all run on
//! commands, the shipped policy is continuous with the environment's bounds, and the result
//! does not depend on the thread count.

mod common;

use efs_core::efs::derive::{
    DeriveConfig, Derived, Labeller, Simplification, derive_with_teacher, protocol_env_options,
};
use efs_core::efs::evaluator::{Episodes, SeedPlan};
use efs_core::efs::{PolicyMeta, Recording};
use efs_core::env;
use efs_core::policy::{Bound, Form, Provenance};

/// The rule teacher's command: a PD law on the angle, `−(8·sin θ + 2·θ̇)`, clipped to ±2.
fn teacher(o: &[f64]) -> f64 {
    (-(8.0 * o[1] + 2.0 * o[2])).clamp(-2.0, 2.0)
}

fn teacher_rows(obs: &[f64], commands: &mut [f64]) {
    for (o, c) in obs.chunks_exact(3).zip(commands.iter_mut()) {
        *c = teacher(o);
    }
}

fn behaviour(episodes: usize) -> (Recording, PolicyMeta) {
    let opts = protocol_env_options("pendulum");
    let source = env::source::native("pendulum", &opts).expect("registered");
    let rec = Recording::record_commands(&source, &teacher_rows, None, episodes, 10_000)
        .expect("recording");
    let probe = env::make("pendulum", &opts).expect("registered");
    let meta = PolicyMeta {
        env: "pendulum".into(),
        observations: probe.obs_names().iter().map(|s| s.to_string()).collect(),
        actions: probe.action_names().iter().map(|s| s.to_string()).collect(),
        operators: vec![],
        provenance: Provenance::default(),
    };
    (rec, meta)
}

fn config(simplification: Simplification, dagger_rounds: usize) -> DeriveConfig {
    let mut cfg = DeriveConfig::paper(Some("pendulum"), 5);
    cfg.opsearch = None;
    cfg.efs.generations = 5;
    cfg.seeds = SeedPlan {
        validation: Episodes::new(1_000_000, 6),
        ..SeedPlan::protocol(8)
    };
    cfg.seeds.dagger.count = 6;
    cfg.seeds.held_out.count = 12;
    cfg.dagger_rounds = dagger_rounds;
    cfg.dagger_until_teacher = false;
    cfg.simplification = simplification;
    cfg.held_out = true;
    cfg.binary32 = true;
    cfg
}

fn run(cfg: &DeriveConfig, threads: usize) -> Derived {
    let (rec, meta) = behaviour(6);
    common::pool(threads).install(|| {
        derive_with_teacher(
            cfg,
            &rec.samples(),
            Some(Labeller::infallible_commands(&teacher_rows)),
            &meta,
            &|_| {},
        )
        .expect("derives")
    })
}

#[test]
fn the_recording_holds_the_teachers_commands_and_the_bounds() {
    let (rec, _) = behaviour(3);
    let c = rec.commands.as_ref().expect("commands");
    assert_eq!(
        c.bounds,
        vec![Bound {
            low: -2.0,
            high: 2.0
        }]
    );
    assert!(rec.actions.is_empty());
    assert_eq!(rec.n_rows(), 3 * 200, "three full Pendulum episodes");
    for i in 0..rec.n_rows() {
        let o = [rec.columns[0][i], rec.columns[1][i], rec.columns[2][i]];
        assert_eq!(c.columns[0][i].to_bits(), teacher(&o).to_bits(), "row {i}");
    }
}

#[test]
fn a_continuous_derive_ships_a_clipped_regression_that_imitates_the_teacher() {
    for simplification in [Simplification::PValue, Simplification::Stepwise] {
        let d = run(&config(simplification, 1), 2);
        let p = d.policy();
        assert_eq!(
            p.form(),
            &Form::Continuous {
                bounds: vec![Bound {
                    low: -2.0,
                    high: 2.0
                }]
            },
            "{simplification:?}"
        );
        assert_eq!(d.rounds.len(), 2, "round 0 and one DAgger round");
        let h = d.held_out.as_ref().expect("held-out episodes");
        let teacher_return = h.teacher.expect("the teacher's held-out return");
        // The teacher is linear in the observations before its clip: imitated closely.
        assert!(
            h.policy >= teacher_return - 0.05 * teacher_return.abs(),
            "{simplification:?}: policy {} vs teacher {teacher_return}",
            h.policy
        );
        // The held-out return is the policy's own rollout of its commands.
        let ev = config(simplification, 1).evaluator().unwrap().unwrap();
        assert_eq!(
            ev.mean_return(p, ev.seeds().held_out).unwrap(),
            h.policy,
            "{simplification:?}"
        );
        // The binary32 controller and the printed formula follow the commands closely.
        let b = d.binary32.expect("binary32 check");
        assert!(b.max_deviation.expect("continuous") < 1e-3, "{b:?}");
        let printed = d.printed.as_ref().expect("printed check");
        assert!(printed.agreement.max_deviation.is_some());
        assert!(printed.agreement.steps > 0);
    }
}

#[test]
fn a_continuous_derive_does_not_depend_on_the_thread_count() {
    let cfg = config(Simplification::Stepwise, 1);
    let (one, two) = (run(&cfg, 1), run(&cfg, 2));
    assert_eq!(
        one.policy().to_json(),
        two.policy().to_json(),
        "the shipped policy"
    );
    assert_eq!(one.held_out, two.held_out);
    assert_eq!(one.binary32, two.binary32);
}
