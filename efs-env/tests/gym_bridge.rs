//! The Gymnasium bridge against the native ports: the same episodes, bit for bit.
//!
//! These tests need an interpreter with gymnasium 1.4.0 (`EFS_PYTHON`, else `python3`);
//! `.ci/run` makes one. They fail, never skip, when it is missing.

#[path = "support/census.rs"]
mod census;

use efs_env::gym::{GymEnvs, GymOptions};
use efs_env::rollout::{RowsAct, rollout_rows, rollout_source};
use efs_env::source::EnvSource;
use efs_env::{EnvOptions, make, seeds::splitmix};

fn start(id: &str) -> GymEnvs {
    GymEnvs::start(&GymOptions::new(id)).unwrap_or_else(|e| {
        panic!("{e}\n(the bridge tests need gymnasium 1.4.0: set EFS_PYTHON to an interpreter that has it, as .ci/run does)")
    })
}

/// A policy that looks at every bit of the observation: any difference shows.
fn hashed(n: usize) -> impl Fn(&[f64], &mut [usize]) + Sync {
    move |obs: &[f64], actions: &mut [usize]| {
        let d = obs.len() / actions.len().max(1);
        for (o, a) in obs.chunks_exact(d.max(1)).zip(actions.iter_mut()) {
            let h = o.iter().fold(7u64, |h, v| splitmix(h ^ v.to_bits()));
            *a = (h % n as u64) as usize;
        }
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// Held by every test that starts workers: the worker census must see only its own.
static WORKERS: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn bridged_classic_control_gives_the_native_episodes_bit_for_bit() {
    let _census = WORKERS.lock().unwrap_or_else(|p| p.into_inner());
    for (native, gym) in [
        ("cartpole", "CartPole-v1"),
        ("acrobot", "Acrobot-v1"),
        ("mountaincar", "MountainCar-v0"),
    ] {
        let envs = start(gym);
        let spec = envs.spec().clone();
        let probe = make(native, &EnvOptions::default()).unwrap();
        assert_eq!(spec.id, format!("gym:{gym}"));
        assert_eq!(
            (spec.obs_dim(), spec.n_actions(), spec.max_steps),
            (probe.obs_dim(), probe.n_actions(), probe.max_steps())
        );
        let act = hashed(spec.n_actions());
        let act: RowsAct<'_> = &act;
        let want = rollout_rows(
            &|| make(native, &EnvOptions::default()).unwrap(),
            act,
            40,
            1000,
            7,
        )
        .unwrap();
        for threads in [1, 2] {
            let got = pool(threads)
                .install(|| rollout_source(&envs, act, 40, 1000, 7))
                .unwrap();
            let bits = |r: &[f64]| r.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&got.returns),
                bits(&want.returns),
                "{gym}, {threads} threads"
            );
            assert_eq!(got.lengths, want.lengths, "{gym}, {threads} threads");
        }
        assert!(
            envs.workers() >= 1 && envs.workers() <= 2,
            "{}",
            envs.workers()
        );
    }
}

fn test_envs() -> String {
    format!(
        "{}/../tests/python/efs_test_envs.py",
        env!("CARGO_MANIFEST_DIR")
    )
}

fn point(mode: &str) -> GymOptions {
    let mut o = GymOptions::new("gym:EfsTest/Point-v0");
    o.imports = vec![test_envs()];
    o.kwargs.insert("mode".into(), mode.into());
    o.timeout = std::time::Duration::from_secs(3);
    o
}

/// The bridge workers that are children of this process (their command line is the driver).
fn workers() -> Vec<u32> {
    let me = std::process::id();
    census::workers()
        .into_iter()
        .filter(|w| w.ppid == me)
        .map(|w| w.pid)
        .collect()
}

/// Runs `f` and asserts its error contains every one of `want`, and that no worker is
/// left once the environment is dropped.
fn fails(what: &str, want: &[&str], f: impl FnOnce() -> Result<(), efs_env::EnvError>) {
    let e = f().expect_err(what);
    let text = e.to_string();
    for w in want {
        assert!(text.contains(w), "{what}: `{text}` lacks `{w}`");
    }
    assert_eq!(
        workers(),
        Vec::<u32>::new(),
        "{what}: a worker outlived the error"
    );
}

fn run(o: &GymOptions, episodes: usize) -> Result<(), efs_env::EnvError> {
    let envs = GymEnvs::start(o)?;
    let act = |_: &[f64], a: &mut [usize]| a.fill(2);
    rollout_source(&envs, &act, episodes, 0, 4).map(|_| ())
}

#[test]
fn a_users_environment_runs_and_every_failure_is_clear_and_leaves_no_worker() {
    let _census = WORKERS.lock().unwrap_or_else(|p| p.into_inner());
    // The user's own environment, its names from its attributes.
    let envs = GymEnvs::start(&point("ok")).unwrap();
    let spec = envs.spec().clone();
    assert_eq!(spec.obs_names, ["x", "v"]);
    assert_eq!(spec.action_names, ["left", "stay", "right"]);
    assert_eq!(spec.max_steps, 200);
    let h = envs.handshake();
    assert_eq!(h.gymnasium, "1.4.0");
    let act = hashed(3);
    let a = rollout_source(&envs, &act, 12, 40, 5).unwrap();
    let b = pool(1)
        .install(|| rollout_source(&envs, &act, 12, 40, 12))
        .unwrap();
    assert_eq!(a, b, "the batch size changed the episodes");
    assert!(a.lengths.iter().all(|l| (1..=200).contains(l)));
    assert!(!workers().is_empty());
    drop(envs);
    assert_eq!(
        workers(),
        Vec::<u32>::new(),
        "dropping the source stops its workers"
    );

    let mut missing = GymOptions::new("gym:CartPole-v1");
    missing.python = "/nonexistent/python3".into();
    fails(
        "no interpreter",
        &[
            "cannot start the Python interpreter",
            "/nonexistent/python3",
            "EFS_PYTHON",
        ],
        || run(&missing, 1),
    );
    // The same interpreter without its site-packages: no gymnasium.
    let dir = std::env::temp_dir().join(format!("efs-bridge-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bare_python = dir.join("python-without-site");
    let python = efs_env::gym::default_python();
    let script = format!("#!/bin/sh\nexec '{}' -S \"$@\"\n", python.display());
    std::fs::write(&bare_python, script).unwrap();
    let mut perm = std::fs::metadata(&bare_python).unwrap().permissions();
    std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o755);
    std::fs::set_permissions(&bare_python, perm).unwrap();
    let mut bare = GymOptions::new("gym:CartPole-v1");
    bare.python = bare_python;
    fails(
        "no gymnasium",
        &[
            "cannot import gymnasium",
            "No module named 'gymnasium'",
            "pip install gymnasium==1.4.0",
        ],
        || run(&bare, 1),
    );
    std::fs::remove_dir_all(&dir).unwrap();
    fails(
        "unknown id",
        &["gym:NoSuchEnv-v9", "gymnasium.make failed", "NoSuchEnv"],
        || run(&GymOptions::new("gym:NoSuchEnv-v9"), 1),
    );
    let mut raising = GymOptions::new("gym:CartPole-v1");
    raising.imports = vec![format!(
        "{}/../tests/python/efs_raising_import.py",
        env!("CARGO_MANIFEST_DIR")
    )];
    fails(
        "import raises",
        &[
            "efs_raising_import.py raised",
            "ValueError: this module refuses to load",
        ],
        || run(&raising, 1),
    );
    // A 1-D float Box of actions with finite bounds is continuous (tests/gym_box.rs has the
    // action spaces still refused).
    let mut boxed = point("ok");
    boxed.id = "EfsTest/Continuous-v0".into();
    boxed.kwargs.clear();
    let envs = GymEnvs::start(&boxed).unwrap();
    assert_eq!(envs.spec().action_bounds, Some(vec![[-1.0, 1.0]]));
    drop(envs);
    fails(
        "NaN observation",
        &["non-finite observation", "v = NaN"],
        || run(&point("nan"), 6),
    );
    fails(
        "wrong shape",
        &["observation of shape [3]", "the space says [2]"],
        || run(&point("shape"), 6),
    );
    fails("step raises", &["the plant broke on purpose"], || {
        run(&point("raise"), 6)
    });
    fails(
        "worker dies",
        &[
            "the worker process died",
            "exit status: 3",
            "dying on purpose",
        ],
        || run(&point("die"), 6),
    );
    let started = std::time::Instant::now();
    fails(
        "hang",
        &["did not answer within 3.0 s", "--env-timeout"],
        || run(&point("hang"), 2),
    );
    assert!(started.elapsed().as_secs() < 30, "{:?}", started.elapsed());
    let mut names = point("ok");
    names.obs_names = Some(vec!["position (m)".into(), "1speed".into()]);
    let envs = GymEnvs::start(&names).unwrap();
    assert_eq!(envs.spec().obs_names, ["position__m_", "_1speed"]);
    drop(envs);
    names.obs_names = Some(vec!["x".into()]);
    fails(
        "too few names",
        &["1 observation names for 2 observations"],
        || run(&names, 1),
    );
}
