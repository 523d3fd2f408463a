//! The command line through the Gymnasium bridge.
//!
//! - `derive --env gym:MountainCar-v0` ships the bytes the native port ships: the same policy
//!   (but its environment id) and the same REPORT numbers, for the same seed, teacher and
//!   settings. The native port is bit-exact to Gymnasium 1.4, so any difference is a bridge
//!   bug; `teach --env gym:MountainCar-v0` trains the native port's weights bit for bit.
//! - A user's own environment: `tests/python/efs_test_envs.py` registers `EfsTest/Point-v0`
//!   (`--import`), `derive` learns from a Python teacher (`--teacher python:...`), and the
//!   generated C controller, compiled by gcc and driven in closed loop through the bridge,
//!   takes the interpreter's action, with its score bits, at every step. `collect`,
//!   `dataset check`, `diff`, `env rollout` and `teach` run on it too; Ctrl-C leaves no worker.
//! - `generated/gym-LunarLander-v3` reproduces its numbers.
//!
//! Needs an interpreter with gymnasium 1.4.0 (`EFS_PYTHON`, as `.ci/run` sets it); fails,
//! never skips, without one.

#[path = "../../efs-env/tests/support/census.rs"]
mod census;
mod common;

use std::io::{BufRead as _, BufReader, Write as _};
use std::process::{Command, Stdio};
use std::sync::Mutex;

use efs_core::env::gym::{GymEnvs, GymOptions};
use efs_core::env::rollout::{rollout_source, row_by_row};
use efs_core::env::source::EnvSource as _;
use efs_core::ops::argmax;
use efs_core::policy::load_policy;

use common::{fails, ok, root, run, run_with};

/// Small settings that still run every stage: operator search, evolution, DAgger,
/// simplification, refinement, structure search, the binary32 check and held-out episodes.
const SMALL: &[&str] = &[
    "--seed",
    "3",
    "--restarts",
    "2",
    "--dagger",
    "1",
    "--dagger-episodes",
    "10",
    "--generations",
    "8",
    "--ga-population",
    "4",
    "--ga-generations",
    "2",
    "--data-episodes",
    "20",
    "--eval-episodes",
    "20",
    "--validation-episodes",
    "20",
    "--held-out-episodes",
    "60",
    "--pick-episodes",
    "60",
    "--refine-evaluations",
    "30",
    "--refine-episodes",
    "20",
    "--structure-search",
    "2",
    "--structure-episodes",
    "20",
    "--structure-evaluations",
    "20",
];

/// Smaller still, for the twins whose episodes run long (every stage still runs).
const TINY: &[&str] = &[
    "--seed",
    "3",
    "--restarts",
    "1",
    "--dagger",
    "1",
    "--dagger-episodes",
    "5",
    "--generations",
    "4",
    "--ga-population",
    "2",
    "--ga-generations",
    "1",
    "--data-episodes",
    "10",
    "--eval-episodes",
    "10",
    "--validation-episodes",
    "10",
    "--held-out-episodes",
    "20",
    "--pick-episodes",
    "20",
    "--refine-evaluations",
    "12",
    "--refine-episodes",
    "6",
    "--structure-search",
    "1",
    "--structure-episodes",
    "6",
    "--structure-evaluations",
    "6",
];

/// REPORT.md without what names the run rather than measures it: the title, the command,
/// the policy digest (the file names its environment) and the times; the environment id
/// `id` reads `native`.
fn measured(report: &str, id: &str, native: &str) -> String {
    let mut out = Vec::new();
    let mut times = false;
    for line in report.lines() {
        if line.starts_with("## ") {
            times = line == "## Time per stage";
        }
        if times
            || line.starts_with("# ")
            || line.starts_with("efs-codegen derive")
            || line.starts_with("| policy digest |")
        {
            continue;
        }
        // The refinement's wall time, "(0.2 s in all)".
        let line = match (line.find(" parameters ("), line.find(" s in all)")) {
            (Some(a), Some(b)) if a < b => format!("{}{}", &line[..a], &line[b..]),
            _ => line.to_string(),
        };
        out.push(line.replace(id, native));
    }
    out.join("\n")
}

#[test]
fn derive_through_the_bridge_ships_the_native_policy_and_report() {
    same_as_native("mountaincar", "gym:MountainCar-v0", None, SMALL);
}

#[test]
fn derive_on_gym_acrobot_ships_the_native_policy_and_report() {
    same_as_native("acrobot", "gym:Acrobot-v1", None, TINY);
}

#[test]
fn derive_on_gym_cartpole_ships_the_native_policy_and_report() {
    // The native port runs the evaluation protocol's 1001 steps; so does the twin made so.
    same_as_native(
        "cartpole",
        "gym:CartPole-v1",
        Some(r#"{"max_episode_steps":1001}"#),
        TINY,
    );
}

/// Derives in the native port `native` and in its twin `gym` (made with `kwargs`) with the
/// same seed, teacher and small settings, and asserts the same policy and REPORT numbers.
fn same_as_native(native: &str, gym: &str, kwargs: Option<&str>, settings: &[&str]) {
    let dir = common::temp("efs-gym-derive", native);
    let teacher = root().join("generated/teachers").join(native);
    let derive = |env: &str, extra: &[&str], out: &str| {
        let out = dir.join(out);
        let mut args: Vec<String> = vec!["derive".into(), "--env".into(), env.into()];
        args.extend(["--teacher".into(), teacher.display().to_string()]);
        args.extend(settings.iter().map(|s| s.to_string()));
        args.extend(extra.iter().map(|s| s.to_string()));
        args.extend(["--out".into(), out.display().to_string()]);
        ok(&run_with(&args, "2"));
        let policy = std::fs::read_to_string(out.join("policy.json")).unwrap();
        let report = std::fs::read_to_string(out.join("REPORT.md")).unwrap();
        (policy, report)
    };
    let (native_policy, native_report) = derive(native, &[], "native");
    let v: serde_json::Value = serde_json::from_str(&native_policy).unwrap();
    let names = |k: &str| {
        v[k].as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().to_string())
            .collect::<Vec<_>>()
            .join(",")
    };
    let (obs, acts) = (names("observations"), names("actions"));
    let mut extra = vec!["--obs-names", &obs, "--action-names", &acts];
    if let Some(k) = kwargs {
        extra.extend(["--env-kwargs", k]);
    }
    let (bridged, bridged_report) = derive(gym, &extra, "gym");
    // The same policy, numbers bit for bit, but its environment and how it was made.
    let mut b: serde_json::Value = serde_json::from_str(&bridged).unwrap();
    assert_eq!(b["env"], gym);
    let mut made = serde_json::json!({"gymnasium": "1.4.0"});
    if let Some(k) = kwargs {
        made["kwargs"] = serde_json::from_str(k).unwrap();
    }
    assert_eq!(b["provenance"]["gym"], made);
    b["env"] = native.into();
    b["provenance"].as_object_mut().unwrap().remove("gym");
    assert_eq!(b, v, "{gym}: the bridged policy differs");
    let (a, b) = (
        measured(&native_report, native, native),
        measured(&bridged_report, gym, native),
    );
    assert!(a.contains("held-out"), "{a}");
    assert_eq!(a, b, "{gym}: the REPORT numbers differ");
}

const ID: &str = "gym:EfsTest/Point-v0";

/// A C program that answers one observation line (`x,v`) with `action,score bits...`, one
/// line at a time, so that it can sit in the loop.
const DRIVER: &str = r#"#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "point.h"
int main(void) {
    static char line[4096];
    double obs[POINT_N_OBS], s[POINT_N_ACTIONS];
    while (fgets(line, sizeof line, stdin)) {
        char *end = line;
        int k;
        for (k = 0; k < POINT_N_OBS; k++) {
            obs[k] = strtod(k == 0 ? end : end + 1, &end);
        }
        point_scores(obs, s);
        printf("%d", point_act(obs));
        for (k = 0; k < POINT_N_ACTIONS; k++) {
            uint64_t b;
            memcpy(&b, &s[k], sizeof b);
            printf(",%016llx", (unsigned long long)b);
        }
        printf("\n");
        fflush(stdout);
    }
    return 0;
}
"#;

fn path(p: &std::path::Path) -> String {
    p.display().to_string()
}

#[test]
fn a_users_environment_is_derived_and_its_c_controller_runs_it_in_closed_loop() {
    let dir = common::temp("efs-gym-user", "point");
    let import = path(&root().join("tests/python/efs_test_envs.py"));
    let teacher = format!(
        "python:{}:point_teacher",
        path(&root().join("tests/python/efs_test_teachers.py"))
    );
    let out = dir.join("derived");
    let mut args: Vec<String> = ["derive", "--env", ID, "--import", &import, "--teacher"]
        .map(String::from)
        .to_vec();
    args.push(teacher.clone());
    args.extend(SMALL.iter().map(|s| s.to_string()));
    args.extend(["--out".into(), path(&out)]);
    ok(&run_with(&args, "2"));
    let policy_file = out.join("policy.json");
    let p = load_policy(&policy_file).unwrap();
    assert_eq!(p.policy().env, ID);
    assert_eq!(p.policy().observations, ["x", "v"]);
    assert_eq!(p.policy().actions, ["left", "stay", "right"]);
    let made = p.policy().provenance.gym.clone().expect("provenance.gym");
    assert_eq!(made.imports, std::slice::from_ref(&import));
    assert_eq!(made.gymnasium, "1.4.0");

    // The C controller, compiled as firmware would compile it.
    let c = dir.join("c");
    std::fs::create_dir_all(&c).unwrap();
    ok(&run(&[
        "emit",
        "--lang",
        "c",
        "--policy",
        &path(&policy_file),
        "--name",
        "point",
        "-o",
        &path(&c),
    ]));
    std::fs::write(c.join("driver.c"), DRIVER).unwrap();
    let gcc = Command::new("gcc")
        .current_dir(&c)
        .args(efs_codegen::back::c::GCC_FLAGS)
        .args(["-o", "driver", "driver.c", "point.c", "-lm"])
        .output()
        .expect("gcc");
    assert!(
        gcc.status.success(),
        "{}",
        String::from_utf8_lossy(&gcc.stderr)
    );
    let mut child = Command::new(c.join("driver"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdin = child.stdin.take().unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    struct Loop {
        stdin: std::process::ChildStdin,
        stdout: BufReader<std::process::ChildStdout>,
        steps: usize,
        mismatches: Vec<String>,
    }
    let controller = Mutex::new(Loop {
        stdin,
        stdout,
        steps: 0,
        mismatches: Vec::new(),
    });

    // Closed loop through the bridge: the C controller's actions drive the environment.
    let mut o = GymOptions::new(ID);
    o.imports = vec![import.clone()];
    let envs = GymEnvs::start(&o).unwrap_or_else(|e| panic!("{e} (set EFS_PYTHON)"));
    let act = |obs: &[f64], actions: &mut [usize]| {
        let mut l = controller.lock().unwrap();
        for (row, a) in obs.chunks_exact(2).zip(actions.iter_mut()) {
            // `{:e}` is the shortest round trip, which strtod reads back exactly.
            writeln!(l.stdin, "{:e},{:e}", row[0], row[1]).unwrap();
            let mut line = String::new();
            l.stdout.read_line(&mut line).unwrap();
            let mut cells = line.trim().split(',');
            let got: usize = cells.next().unwrap().parse().unwrap();
            let bits: Vec<u64> = cells.map(|h| u64::from_str_radix(h, 16).unwrap()).collect();
            let want = p.scores(row);
            let want_bits: Vec<u64> = want.iter().map(|s| s.to_bits()).collect();
            if got != argmax(&want) || bits != want_bits {
                let step = l.steps;
                l.mismatches.push(format!(
                    "step {step}, observation {row:?}: C {got} {bits:x?}, interpreter {} {want_bits:x?}",
                    argmax(&want)
                ));
            }
            l.steps += 1;
            *a = got;
        }
    };
    let episodes = 20;
    let seed = 3_000_000;
    let closed = rollout_source(&envs, &act, episodes, seed, envs.batch_size(episodes)).unwrap();
    let l = controller.into_inner().unwrap();
    assert!(l.mismatches.is_empty(), "{}", l.mismatches.join("\n"));
    assert_eq!(l.steps, closed.lengths.iter().sum::<usize>());
    assert!(l.steps > 10 * episodes, "{} steps", l.steps);
    drop(l);
    let _ = child.wait();
    let interp = |obs: &[f64], a: &mut [usize]| row_by_row(&|o: &[f64]| p.act(o), obs, a);
    let want = rollout_source(&envs, &interp, episodes, seed, envs.batch_size(episodes)).unwrap();
    assert_eq!(closed.lengths, want.lengths);
    let bits = |r: &[f64]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&closed.returns), bits(&want.returns));

    // `env rollout` rebuilds the environment from the policy, but runs no code it names.
    let p_arg = path(&policy_file);
    let rollout = |extra: &[&str]| {
        let mut a = vec!["env", "rollout", "--policy", &p_arg, "--episodes", "20"];
        a.extend(["--seed", "3000000", "--json"]);
        a.extend(extra);
        run(&a)
    };
    let e = fails(&rollout(&[]));
    assert!(e.contains(&format!("pass --import {import}")), "{e}");
    let j: serde_json::Value = serde_json::from_str(&ok(&rollout(&["--import", &import]))).unwrap();
    assert_eq!(j["env"], ID);
    assert_eq!(j["mean"].as_f64().unwrap(), want.mean_return());

    // collect, then dataset check against the environment and against the policy.
    let csv = path(&dir.join("point.csv"));
    let c_out = ok(&run(&[
        "collect",
        "--env",
        ID,
        "--import",
        &import,
        "--teacher",
        &teacher,
        "--episodes",
        "3",
        "-o",
        &csv,
    ]));
    assert!(
        c_out.contains("from 3 episodes of gym:EfsTest/Point-v0"),
        "{c_out}"
    );
    let by_env = ok(&run(&[
        "dataset", "check", "--env", ID, "--import", &import, "--data", &csv,
    ]));
    let by_policy = ok(&run(&[
        "dataset", "check", "--policy", &p_arg, "--data", &csv,
    ]));
    assert_eq!(by_env, by_policy);
    assert!(by_env.contains(", 3 episodes"), "{by_env}");
    assert!(by_env.contains("scores: yes"), "{by_env}");

    // diff of a policy with itself in its environment: every step agrees.
    let d = ok(&run(&[
        "diff",
        &p_arg,
        &p_arg,
        "--import",
        &import,
        "--episodes",
        "5",
        "--json",
    ]));
    let d: serde_json::Value = serde_json::from_str(&d).unwrap();
    let b = &d["behaviour"];
    assert_eq!(b["env"], ID);
    assert!(b["pooled"]["steps"].as_u64().unwrap() > 0);
    assert_eq!(b["pooled"]["steps"], b["pooled"]["agreeing"]);
}

/// Names a policy cannot have are refused when the workers start, naming where they came
/// from, not at the end of a derive.
#[test]
fn names_a_policy_cannot_take_are_refused_at_the_handshake() {
    let import = path(&root().join("tests/python/efs_test_envs.py"));
    let rollout = |flag: &str, names: &str| {
        fails(&run(&[
            "env",
            "rollout",
            "--env",
            ID,
            "--import",
            &import,
            "--policy",
            "random",
            "--episodes",
            "1",
            flag,
            names,
        ]))
    };
    let e = rollout("--obs-names", "sin,v");
    assert!(
        e.contains("--obs-names") && e.contains("\"sin\" is reserved"),
        "{e}"
    );
    let e = rollout("--obs-names", "v,x0");
    assert!(
        e.contains("--obs-names") && e.contains("`x0` denotes observation 0"),
        "{e}"
    );
    let e = rollout("--action-names", "left,left,right");
    assert!(e.contains("the action name `left` appears twice"), "{e}");
}

#[test]
fn teach_trains_through_the_bridge() {
    let dir = common::temp("efs-gym-user", "teach");
    let import = path(&root().join("tests/python/efs_test_envs.py"));
    // A user's environment: the card records how it was made, and its evaluation is what
    // `env rollout` measures with the saved teacher.
    let t = dir.join("point");
    ok(&run(&[
        "teach",
        "--env",
        ID,
        "--import",
        &import,
        "--steps",
        "1500",
        "--hidden",
        "16",
        "--eval-episodes",
        "4",
        "-o",
        &path(&t),
    ]));
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(t.join("teacher.json")).unwrap()).unwrap();
    assert_eq!(card["env"]["id"], ID);
    assert_eq!(card["env"]["max_steps"], 200);
    assert_eq!(card["env"]["gym"]["imports"][0], import.as_str());
    assert_eq!(card["observations"], serde_json::json!(["x", "v"]));
    let r = ok(&run(&[
        "env",
        "rollout",
        "--teacher",
        &path(&t),
        "--env",
        ID,
        "--import",
        &import,
        "--episodes",
        "4",
        "--json",
    ]));
    let r: serde_json::Value = serde_json::from_str(&r).unwrap();
    assert_eq!(r["mean"], card["evaluation"]["mean"]);

    // A native port's twin trains the port's network, weights bit for bit.
    let native = dir.join("native");
    let bridged = dir.join("bridged");
    let steps = ["--steps", "3000", "--eval-episodes", "5"];
    let mut a = vec!["teach", "--env", "mountaincar", "-o"];
    let native_s = path(&native);
    a.push(&native_s);
    a.extend(steps);
    ok(&run(&a));
    let bridged_s = path(&bridged);
    let mut a = vec!["teach", "--env", "gym:MountainCar-v0", "-o", &bridged_s];
    a.extend(["--obs-names", "position,velocity"]);
    a.extend(["--action-names", "accel_left,no_accel,accel_right"]);
    a.extend(steps);
    ok(&run(&a));
    let card = |d: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("teacher.json")).unwrap()).unwrap()
    };
    let (n, b) = (card(&native), card(&bridged));
    assert_eq!(n["weights_sha256"], b["weights_sha256"]);
    assert_eq!(n["evaluation"], b["evaluation"]);
    assert_eq!(b["env"]["id"], "gym:MountainCar-v0");
}

/// The bridge's workers in process group `pgid` (a worker keeps its group when its parent
/// dies, so orphans are found too).
fn workers_in_group(pgid: u32) -> Vec<u32> {
    census::workers()
        .into_iter()
        .filter(|w| w.pgrp == pgid)
        .map(|w| w.pid)
        .collect()
}

#[test]
fn ctrl_c_during_derive_leaves_no_worker_and_writes_nothing() {
    use std::os::unix::process::CommandExt as _;
    let dir = common::temp("efs-gym-user", "ctrl-c");
    let import = path(&root().join("tests/python/efs_test_envs.py"));
    let teacher = format!(
        "python:{}:point_teacher",
        path(&root().join("tests/python/efs_test_teachers.py"))
    );
    // Ctrl-C at a terminal interrupts the whole foreground group; `kill -INT PID` the binary
    // alone, whose workers must then stop by themselves.
    for whole_group in [true, false] {
        let out = dir.join(format!("out-{whole_group}"));
        // A terminal's foreground job has SIGINT's default action, but a job started in the
        // background by a non-interactive shell (`nohup .ci/run &`) inherits SIGINT ignored,
        // and no shell can undo that: a one-line Python exec restores the default first.
        let mut cmd = Command::new(efs_core::env::gym::default_python());
        cmd.args([
            "-c",
            "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_DFL); \
             os.execv(sys.argv[1], sys.argv[1:])",
            env!("CARGO_BIN_EXE_efs-codegen"),
            "derive",
            "--env",
            ID,
            "--import",
            &import,
            "--teacher",
            &teacher,
            "--out",
            &path(&out),
        ])
        .current_dir(root());
        cmd.process_group(0)
            .env("RAYON_NUM_THREADS", "2")
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        let mut child = cmd.spawn().unwrap();
        let pid = child.id();
        let start = std::time::Instant::now();
        while workers_in_group(pid).len() < 2 {
            assert!(
                start.elapsed().as_secs() < 60,
                "no workers after 60 s (set EFS_PYTHON)"
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        std::thread::sleep(std::time::Duration::from_millis(300));
        let target = if whole_group {
            format!("-{pid}")
        } else {
            pid.to_string()
        };
        let kill = Command::new("kill")
            .args(["-INT", "--", &target])
            .status()
            .unwrap();
        assert!(kill.success());
        let status = child.wait().unwrap();
        assert!(!status.success(), "derive ended normally after SIGINT");
        let start = std::time::Instant::now();
        while !workers_in_group(pid).is_empty() {
            assert!(
                start.elapsed().as_secs() < 10,
                "workers {:?} left 10 s after SIGINT (whole group: {whole_group})",
                workers_in_group(pid)
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        assert!(!out.join("policy.json").exists());
        assert!(!out.join("REPORT.md").exists());
    }
}

/// `generated/gym-LunarLander-v3` is real: through the bridge its teacher scores what its
/// card says over the card's evaluation episodes, and its policy (in the interpreter and as
/// its binary32 controller) what its provenance records over the evaluation episodes.
#[test]
fn the_shipped_lunar_lander_teacher_and_policy_reproduce_their_numbers() {
    let teacher = root().join("generated/teachers/gym-LunarLander-v3");
    let card: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(teacher.join("teacher.json")).unwrap())
            .unwrap();
    let eval = &card["evaluation"];
    let episodes = eval["episodes"].to_string();
    let r = ok(&run_with(
        &[
            "env",
            "rollout",
            "--teacher",
            &path(&teacher),
            "--episodes",
            &episodes,
            "--seed",
            &eval["seed"].to_string(),
            "--json",
        ],
        "2",
    ));
    let r: serde_json::Value = serde_json::from_str(&r).unwrap();
    assert_eq!(r["env"], "gym:LunarLander-v3");
    assert_eq!(r["mean"], eval["mean"]);
    assert!(r["mean"].as_f64().unwrap() >= 200.0, "{r}");

    let policy = root().join("generated/gym-LunarLander-v3/policy.json");
    let p: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&policy).unwrap()).unwrap();
    let prov = &p["provenance"];
    assert_eq!(p["env"], "gym:LunarLander-v3");
    for precision in ["f64", "f32"] {
        let r = ok(&run_with(
            &[
                "env",
                "rollout",
                "--policy",
                &path(&policy),
                "--episodes",
                &prov["episodes"].to_string(),
                "--precision",
                precision,
                "--json",
            ],
            "2",
        ));
        let r: serde_json::Value = serde_json::from_str(&r).unwrap();
        assert_eq!(r["mean"], prov["reward"], "{precision}");
    }
}
