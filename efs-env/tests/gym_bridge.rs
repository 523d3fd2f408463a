//! The Gymnasium bridge against the native ports: the same episodes, bit for bit.
//!
//! These tests need an interpreter with gymnasium 1.4.0 (`EFS_PYTHON`, else `python3`);
//! `.ci/run` makes one. They fail, never skip, when it is missing.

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

#[test]
fn bridged_classic_control_gives_the_native_episodes_bit_for_bit() {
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
