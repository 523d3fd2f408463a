//! The build script's controller picks the interpreter's action at every step of CartPole
//! episodes, and is byte for byte what `emit` writes.

use efs_core::env;
use efs_example_build_script::cartpole;

fn policy() -> efs_core::policy::ValidPolicy {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/policy.json");
    efs_core::policy::load_policy(std::path::Path::new(path)).unwrap()
}

#[test]
fn the_compiled_controller_acts_as_the_interpreter_step_for_step() {
    let policy = policy();
    let mut steps = 0;
    let mut total = 0.0;
    for seed in 0..10u64 {
        let mut e = env::make("cartpole", &env::EnvOptions::default()).unwrap();
        let mut obs = [0.0; cartpole::N_OBS];
        e.reset(Some(seed), &mut obs);
        loop {
            let want = policy.act(&obs);
            assert_eq!(cartpole::act(&obs), want, "seed {seed} step {steps}");
            let bits = |s: &[f64]| s.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&cartpole::scores(&obs)), bits(&policy.scores(&obs)));
            let step = e.step(want, &mut obs).unwrap();
            total += step.reward;
            steps += 1;
            if step.terminated || step.truncated {
                break;
            }
        }
    }
    // The shipped CartPole policy balances: the episodes are not trivially short.
    assert!(steps > 1000, "{steps} steps");
    assert!(total > 1000.0, "{total}");
}

#[test]
fn the_build_script_writes_what_emit_writes() {
    let written = std::fs::read_to_string(concat!(env!("OUT_DIR"), "/cartpole.rs")).unwrap();
    let emitted = efs_codegen_reference();
    assert_eq!(written, emitted);
}

/// The checked-in `emit --lang rust --name cartpole` output, when the example's policy is
/// the shipped one (it is a copy of `generated/cartpole/policy.json`).
fn efs_codegen_reference() -> String {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../generated/cartpole/");
    let shipped = std::fs::read_to_string(format!("{root}policy.json")).unwrap();
    let ours =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/policy.json")).unwrap();
    assert_eq!(
        ours, shipped,
        "the example's policy.json is a copy of the shipped one"
    );
    std::fs::read_to_string(format!("{root}policy.rs")).unwrap()
}
