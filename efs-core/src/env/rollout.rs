//! Running a policy for many episodes, in parallel and reproducibly.

use rayon::prelude::*;

use super::{Env, EnvError};

/// Per-episode returns and lengths of a [`rollout`], in episode order.
#[derive(Debug, Clone, PartialEq)]
pub struct Rollout {
    /// The seed of episode 0 (episode `i` was reset with `seed + i`, wrapping).
    pub seed: u64,
    /// The undiscounted return of each episode (rewards summed in step order).
    pub returns: Vec<f64>,
    /// The number of steps of each episode.
    pub lengths: Vec<usize>,
}

impl Rollout {
    /// The number of episodes.
    pub fn episodes(&self) -> usize {
        self.returns.len()
    }

    /// The mean return (NaN for no episodes).
    pub fn mean_return(&self) -> f64 {
        mean(&self.returns)
    }

    /// The population standard deviation of the returns (NaN for no episodes).
    pub fn std_return(&self) -> f64 {
        let m = self.mean_return();
        let var =
            self.returns.iter().map(|r| (r - m) * (r - m)).sum::<f64>() / self.returns.len() as f64;
        var.sqrt()
    }

    /// The smallest return (NaN for no episodes).
    pub fn min_return(&self) -> f64 {
        self.returns
            .iter()
            .copied()
            .reduce(f64::min)
            .unwrap_or(f64::NAN)
    }

    /// The largest return (NaN for no episodes).
    pub fn max_return(&self) -> f64 {
        self.returns
            .iter()
            .copied()
            .reduce(f64::max)
            .unwrap_or(f64::NAN)
    }

    /// The mean episode length (NaN for no episodes).
    pub fn mean_length(&self) -> f64 {
        let lengths: Vec<f64> = self.lengths.iter().map(|&l| l as f64).collect();
        mean(&lengths)
    }

    /// The total number of steps taken.
    pub fn total_steps(&self) -> usize {
        self.lengths.iter().sum()
    }
}

fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// Runs one episode of `policy` on `env` from `reset(seed)` until it terminates or is
/// truncated; returns `(return, length)`.
pub fn run_episode<F>(
    env: &mut dyn Env,
    policy: &F,
    seed: Option<u64>,
) -> Result<(f64, usize), EnvError>
where
    F: Fn(&[f64]) -> usize + ?Sized,
{
    let mut obs = vec![0.0; env.obs_dim()];
    env.reset(seed, &mut obs);
    let mut ret = 0.0;
    let mut len = 0;
    loop {
        let action = policy(&obs);
        let r = env.step(action, &mut obs)?;
        ret += r.reward;
        len += 1;
        if r.terminated || r.truncated {
            return Ok((ret, len));
        }
    }
}

/// Runs `episodes` episodes of `policy`, episode `i` on a fresh environment from `make_env`
/// reset with `Some(seed + i)` (wrapping). Episodes run in parallel on the current rayon pool
/// and are collected in order, so the result does not depend on the number of threads.
///
/// The first failing episode (in episode order) decides the error, e.g.
/// [`EnvError::BadAction`] when the policy returns an action out of range.
pub fn rollout<F>(
    make_env: &(dyn Fn() -> Box<dyn Env> + Sync),
    policy: &F,
    episodes: usize,
    seed: u64,
) -> Result<Rollout, EnvError>
where
    F: Fn(&[f64]) -> usize + Sync + ?Sized,
{
    let results: Vec<Result<(f64, usize), EnvError>> = (0..episodes)
        .into_par_iter()
        .map(|i| {
            let mut env = make_env();
            run_episode(env.as_mut(), policy, Some(seed.wrapping_add(i as u64)))
        })
        .collect();
    let mut returns = Vec::with_capacity(episodes);
    let mut lengths = Vec::with_capacity(episodes);
    for r in results {
        let (ret, len) = r?;
        returns.push(ret);
        lengths.push(len);
    }
    Ok(Rollout {
        seed,
        returns,
        lengths,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::{EnvOptions, make};

    fn maker(id: &'static str) -> impl Fn() -> Box<dyn Env> + Sync {
        move || make(id, &EnvOptions::default()).unwrap()
    }

    fn cp_lean(o: &[f64]) -> usize {
        usize::from(o[2] + 0.5 * o[3] > 0.0)
    }

    fn mc_velocity(o: &[f64]) -> usize {
        if o[1] >= 0.0 { 2 } else { 0 }
    }

    fn ac_dtheta2(o: &[f64]) -> usize {
        if o[5] > 0.0 { 2 } else { 0 }
    }

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    #[test]
    fn heuristics_score_what_gymnasium_measured() {
        let cp = rollout(&maker("cartpole"), &cp_lean, 100, 0).unwrap();
        assert_eq!(cp.episodes(), 100);
        assert_eq!(cp.mean_return(), 500.0);
        assert_eq!(cp.std_return(), 0.0);
        assert_eq!((cp.min_return(), cp.max_return()), (500.0, 500.0));
        assert_eq!(cp.total_steps(), 50_000);

        // README: −120.0 (seeds 0–99). Exactly: −12002 / 100.
        let mc = rollout(&maker("mountaincar"), &mc_velocity, 100, 0).unwrap();
        assert_eq!(mc.returns.iter().sum::<f64>(), -12002.0);
        assert!(
            (mc.mean_return() - -120.0).abs() < 0.05,
            "{}",
            mc.mean_return()
        );
        assert_eq!(mc.mean_length(), -mc.mean_return());

        // README: −84.4 (seeds 0–99). Exactly: −8435 / 100 = −84.35.
        let ac = rollout(&maker("acrobot"), &ac_dtheta2, 100, 0).unwrap();
        assert_eq!(ac.returns.iter().sum::<f64>(), -8435.0);
        assert!(
            (ac.mean_return() - -84.4).abs() <= 0.05 + 1e-9,
            "{}",
            ac.mean_return()
        );
        // Reward −1 per step and 0 on the terminating step.
        let terminated = ac.lengths.iter().filter(|&&l| l < 500).count() as f64;
        assert_eq!(
            ac.mean_return(),
            -(ac.mean_length() * 100.0 - terminated) / 100.0
        );
    }

    #[test]
    fn matches_the_golden_episodes() {
        // acrobot.csv episodes 10..19 are ac_dtheta2 from seeds 10..19.
        let ac = rollout(&maker("acrobot"), &ac_dtheta2, 10, 10).unwrap();
        assert_eq!(ac.lengths, vec![74, 74, 80, 73, 75, 74, 75, 74, 75, 74]);
        assert_eq!(ac.returns[2], -79.0);
        // mountaincar.csv episodes 10..19 are mc_velocity from seeds 10..19.
        let mc = rollout(&maker("mountaincar"), &mc_velocity, 10, 10).unwrap();
        assert_eq!(
            mc.lengths,
            vec![122, 114, 115, 121, 121, 122, 123, 121, 120, 121]
        );
    }

    #[test]
    fn independent_of_thread_count() {
        let run = |threads: usize| {
            pool(threads).install(|| {
                let random = |o: &[f64]| usize::from(o[0].to_bits() & 1 == 1);
                (
                    rollout(&maker("cartpole"), &random, 64, 1000).unwrap(),
                    rollout(&maker("acrobot"), &ac_dtheta2, 16, 5).unwrap(),
                )
            })
        };
        let one = run(1);
        let two = run(2);
        assert_eq!(one, two);
        assert_eq!(one.0.seed, 1000);
        assert!(one.0.returns.iter().any(|&r| r != one.0.returns[0]));
    }

    #[test]
    fn errors_and_edge_cases() {
        let bad = |_: &[f64]| 5usize;
        assert_eq!(
            rollout(&maker("cartpole"), &bad, 4, 0).unwrap_err(),
            EnvError::BadAction {
                action: 5,
                n_actions: 2
            }
        );
        let empty = rollout(&maker("cartpole"), &cp_lean, 0, 0).unwrap();
        assert_eq!(empty.episodes(), 0);
        assert!(empty.mean_return().is_nan());
        // Seeds wrap instead of overflowing.
        let wrapped = rollout(&maker("mountaincar"), &mc_velocity, 2, u64::MAX).unwrap();
        assert_eq!(wrapped.episodes(), 2);
        let r = Rollout {
            seed: 0,
            returns: vec![1.0, 2.0, 3.0, 6.0],
            lengths: vec![1, 2, 3, 6],
        };
        assert_eq!(r.mean_return(), 3.0);
        assert_eq!(r.std_return(), 3.5f64.sqrt());
        assert_eq!((r.min_return(), r.max_return()), (1.0, 6.0));
    }
}
