//! Running a policy for many episodes, in parallel and reproducibly.
//!
//! Episodes run in *lockstep*: a batch of them is stepped together and the policy is asked
//! once per step for every episode still running ([`rollout_rows`]), which is what a
//! network wants (one matrix product per step, not one per observation) and what a bridge to
//! another process wants (one message per step). Episodes that end leave the batch. Each
//! episode's trajectory depends only on its seed and on the action the policy gives its own
//! row, so the returns are those of running the episodes one by one ([`run_episode`]),
//! whatever the batch size and the number of threads.
//!
//! Environments with continuous actions run the same way with commands instead of action
//! indices ([`rollout_commands`], [`run_episode_commands`]).

use rayon::prelude::*;

use super::{Env, EnvError, StepResult};
use crate::source::{EnvBatch, EnvSource, Native};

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
/// reset with `Some(seed + i)` (wrapping). Episodes run in lockstep batches
/// ([`rollout_rows`], the policy asked row by row), the batches in parallel on the current
/// rayon pool, collected in order, so the result does not depend on the number of threads.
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
    let rows = |obs: &[f64], actions: &mut [usize]| row_by_row(policy, obs, actions);
    rollout_rows(make_env, &rows, episodes, seed, batch_size(episodes))
}

/// A one-row policy asked for a batch ([`RowsAct`]): `actions[r] = policy(row r of obs)`.
pub fn row_by_row<F>(policy: &F, obs: &[f64], actions: &mut [usize])
where
    F: Fn(&[f64]) -> usize + ?Sized,
{
    let dim = obs.len() / actions.len().max(1);
    for (o, a) in obs.chunks_exact(dim.max(1)).zip(actions.iter_mut()) {
        *a = policy(o);
    }
}

pub use crate::source::{MAX_BATCH, batch_size};

/// A policy asked for a batch of observations at once: `act(obs, actions)` gets
/// `actions.len()` observations stored row after row in `obs` and writes one action per row.
pub type RowsAct<'a> = &'a (dyn Fn(&[f64], &mut [usize]) + Sync);

/// [`rollout`] with a policy that acts on a batch of rows ([`RowsAct`]): episodes are
/// stepped in lockstep batches of `batch` (the last may be smaller), and `act` is called
/// once per step of a batch with the observations of its episodes still running, in episode
/// order. The batches run in parallel and are collected in order. The returns and lengths
/// are those of [`run_episode`] on each seed with the action `act` gives that row, for every
/// batch size and thread count.
pub fn rollout_rows(
    make_env: &(dyn Fn() -> Box<dyn Env> + Sync),
    act: RowsAct<'_>,
    episodes: usize,
    seed: u64,
    batch: usize,
) -> Result<Rollout, EnvError> {
    let source = Native::new(make_env);
    rollout_source(&source, act, episodes, seed, batch)
}

/// [`rollout_rows`] on the environments of `source` (native or through the bridge):
/// batches of `batch` instances from [`EnvSource::batch`], episode `i` reset with
/// `seed + i`.
pub fn rollout_source(
    source: &dyn EnvSource,
    act: RowsAct<'_>,
    episodes: usize,
    seed: u64,
    batch: usize,
) -> Result<Rollout, EnvError> {
    rollout_indexed(
        source,
        &|_: &[usize], obs: &[f64], a: &mut [usize]| act(obs, a),
        episodes,
        seed,
        batch,
    )
}

/// A [`RowsAct`] that is also told which episode each row is (`episodes[r]`, counted from
/// the rollout's first): what an observer of the episodes needs, such as a recorder of the
/// states visited. It is called in step order for every episode.
pub type IndexedAct<'a> = &'a (dyn Fn(&[usize], &[f64], &mut [usize]) + Sync);

/// The action an [`IndexedAct`] gives a row to end its episode at once, with
/// [`EnvError::Stopped`] as the episode's result (say, a teacher that cannot score the
/// state).
pub const STOP: usize = usize::MAX;

/// [`rollout_source`] with an [`IndexedAct`]. A source with continuous actions is
/// [`EnvError::NeedsCommand`] ([`rollout_commands`] runs it).
pub fn rollout_indexed(
    source: &dyn EnvSource,
    act: IndexedAct<'_>,
    episodes: usize,
    seed: u64,
    batch: usize,
) -> Result<Rollout, EnvError> {
    let spec = source.spec();
    if spec.is_continuous() {
        return Err(EnvError::NeedsCommand {
            env: spec.id.clone(),
        });
    }
    let kind = Kind {
        width: 1,
        act,
        stop: Some(STOP),
        step: &|b: &mut dyn EnvBatch,
                slots: &[usize],
                a: &[usize],
                o: &mut [f64],
                r: &mut [StepResult]| { b.step(slots, a, o, r) },
    };
    in_batches(episodes, seed, batch, &|first, count| {
        lockstep(source, &kind, first, count)
    })
}

/// A continuous policy asked for a batch of observations at once: `act(obs, commands)`
/// gets `m` observations stored row after row in `obs` and writes `m` commands of
/// [`EnvSpec::action_dim`](crate::source::EnvSpec::action_dim) values, row after row, into
/// `commands`.
pub type CommandsAct<'a> = &'a (dyn Fn(&[f64], &mut [f64]) + Sync);

/// The continuous twin of [`rollout_source`]: `episodes` episodes of the commands `act`
/// gives ([`CommandsAct`]) on the continuous-action environments of `source`, episode `i`
/// reset with `seed + i` (wrapping), in lockstep batches of `batch` run in parallel and
/// collected in order. The returns and lengths are those of [`run_episode_commands`] on
/// each seed, for every batch size and thread count; the first failing episode (in episode
/// order) decides the error. A source with discrete actions is [`EnvError::NeedsAction`].
pub fn rollout_commands(
    source: &dyn EnvSource,
    act: CommandsAct<'_>,
    episodes: usize,
    seed: u64,
    batch: usize,
) -> Result<Rollout, EnvError> {
    rollout_commands_indexed(
        source,
        &|_: &[usize], obs: &[f64], c: &mut [f64]| act(obs, c),
        episodes,
        seed,
        batch,
    )
}

/// A [`CommandsAct`] that is also told which episode each row is (`episodes[r]`, counted
/// from the rollout's first), as [`IndexedAct`] is: what a recorder of the visited states
/// needs.
pub type IndexedCommandsAct<'a> = &'a (dyn Fn(&[usize], &[f64], &mut [f64]) + Sync);

/// [`rollout_commands`] with an [`IndexedCommandsAct`]: the act is called in step order for
/// every episode, and the returns and lengths are those of [`rollout_commands`].
pub fn rollout_commands_indexed(
    source: &dyn EnvSource,
    act: IndexedCommandsAct<'_>,
    episodes: usize,
    seed: u64,
    batch: usize,
) -> Result<Rollout, EnvError> {
    let spec = source.spec();
    if !spec.is_continuous() {
        return Err(EnvError::NeedsAction {
            env: spec.id.clone(),
        });
    }
    let kind = Kind {
        width: spec.action_dim(),
        act,
        stop: None,
        step: &|b: &mut dyn EnvBatch,
                slots: &[usize],
                c: &[f64],
                o: &mut [f64],
                r: &mut [StepResult]| { b.step_commands(slots, c, o, r) },
    };
    in_batches(episodes, seed, batch, &|first, count| {
        lockstep(source, &kind, first, count)
    })
}

/// Runs one episode of the continuous `policy` (observation to command) on `env` from
/// `reset(seed)` until it terminates or is truncated; returns `(return, length)`.
pub fn run_episode_commands<F>(
    env: &mut dyn Env,
    policy: &F,
    seed: Option<u64>,
) -> Result<(f64, usize), EnvError>
where
    F: Fn(&[f64], &mut [f64]) + ?Sized,
{
    let mut obs = vec![0.0; env.obs_dim()];
    let mut command = vec![0.0; env.n_actions()];
    env.reset(seed, &mut obs);
    let mut ret = 0.0;
    let mut len = 0;
    loop {
        policy(&obs, &mut command);
        let r = env.step_command(&command, &mut obs)?;
        ret += r.reward;
        len += 1;
        if r.terminated || r.truncated {
            return Ok((ret, len));
        }
    }
}

/// One episode's `(return, length)`, or its error.
type EpisodeResult = Result<(f64, usize), EnvError>;

/// Runs episodes `0..episodes` in batches of `batch` in parallel, `run(first, count)`
/// giving the results of episodes `first..first + count` (seeds from `seed + first`), and
/// collects them in order; the first error in episode order is the result's.
fn in_batches(
    episodes: usize,
    seed: u64,
    batch: usize,
    run: &(dyn Fn((usize, u64), usize) -> Vec<EpisodeResult> + Sync),
) -> Result<Rollout, EnvError> {
    let batch = batch.max(1);
    let results: Vec<Result<(f64, usize), EnvError>> = (0..episodes.div_ceil(batch))
        .into_par_iter()
        .flat_map_iter(|b| {
            let first = b * batch;
            let count = batch.min(episodes - first);
            run((first, seed.wrapping_add(first as u64)), count)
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

/// A batch step with actions of type `A`, row after row ([`EnvBatch::step`] or
/// [`EnvBatch::step_commands`]).
type BatchStep<'a, A> = &'a (
        dyn Fn(
    &mut dyn EnvBatch,
    &[usize],
    &[A],
    &mut [f64],
    &mut [StepResult],
) -> Result<(), (usize, EnvError)>
            + Sync
    );

/// An act that writes actions of type `A` for the rows of a batch, told each row's episode.
type RowsOf<'a, A> = &'a (dyn Fn(&[usize], &[f64], &mut [A]) + Sync);

/// The kind of actions a lockstep batch asks for: `width` values of type `A` per row (one
/// discrete action, or a command), the act that writes them, the value that stops an
/// episode (discrete: [`STOP`]) and the batch step that applies them.
struct Kind<'a, A> {
    width: usize,
    act: RowsOf<'a, A>,
    stop: Option<A>,
    step: BatchStep<'a, A>,
}

/// Runs `count` episodes, the rollout's `first..first + count` (seeds `seed`, `seed + 1`,
/// ...), in lockstep: one call of the act per step for all the episodes still running.
/// Each episode's result, in order.
fn lockstep<A: Copy + Default + PartialEq>(
    source: &dyn EnvSource,
    kind: &Kind<'_, A>,
    (first, seed): (usize, u64),
    count: usize,
) -> Vec<Result<(f64, usize), EnvError>> {
    let dim = source.spec().obs_dim();
    let w = kind.width;
    let mut obs = vec![0.0; count * dim];
    let seeds: Vec<u64> = (0..count).map(|i| seed.wrapping_add(i as u64)).collect();
    let mut envs = match source.batch(count).and_then(|mut b| {
        b.reset(&seeds, &mut obs)?;
        Ok(b)
    }) {
        Ok(b) => b,
        Err(err) => return vec![Err(err); count],
    };
    let mut returns = vec![0.0; count];
    let mut lengths = vec![0usize; count];
    let mut results: Vec<Option<Result<(f64, usize), EnvError>>> = vec![None; count];
    // Row r of `obs` is episode `running[r]`'s observation.
    let mut running: Vec<usize> = (0..count).collect();
    let mut actions = vec![A::default(); count * w];
    let mut stepped = vec![StepResult::default(); count];
    let mut next = vec![0.0; count * dim];
    let mut index = vec![0usize; count];
    while !running.is_empty() {
        let m = running.len();
        for (i, &e) in index.iter_mut().zip(&running) {
            *i = first + e;
        }
        (kind.act)(&index[..m], &obs[..m * dim], &mut actions[..m * w]);
        // Episodes the act stopped leave before the step.
        let m = match kind.stop {
            Some(stop) if actions[..m * w].contains(&stop) => {
                let mut kept = 0;
                for r in 0..m {
                    if actions[r * w..(r + 1) * w].contains(&stop) {
                        results[running[r]] = Some(Err(EnvError::Stopped));
                    } else {
                        obs.copy_within(r * dim..(r + 1) * dim, kept * dim);
                        actions.copy_within(r * w..(r + 1) * w, kept * w);
                        running[kept] = running[r];
                        kept += 1;
                    }
                }
                running.truncate(kept);
                kept
            }
            _ => m,
        };
        // An episode whose step fails leaves; the others after it in the row order still
        // step, as they would alone.
        let mut from = 0;
        while from < m {
            let rows = from..m;
            match (kind.step)(
                envs.as_mut(),
                &running[rows.clone()],
                &actions[from * w..m * w],
                &mut next[from * dim..m * dim],
                &mut stepped[rows],
            ) {
                Ok(()) => from = m,
                Err((k, err)) => {
                    results[running[from + k]] = Some(Err(err));
                    from += k + 1;
                }
            }
        }
        let mut kept = 0;
        for r in 0..m {
            let e = running[r];
            if results[e].is_some() {
                continue;
            }
            let step = stepped[r];
            returns[e] += step.reward;
            lengths[e] += 1;
            if step.terminated || step.truncated {
                results[e] = Some(Ok((returns[e], lengths[e])));
            } else {
                obs[kept * dim..(kept + 1) * dim].copy_from_slice(&next[r * dim..(r + 1) * dim]);
                running[kept] = e;
                kept += 1;
            }
        }
        running.truncate(kept);
    }
    results
        .into_iter()
        .map(|r| r.expect("every episode ends"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{EnvOptions, make};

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
    fn lockstep_batches_give_the_sequential_episodes_on_every_environment() {
        // A heuristic with a random action at a third of the steps, the choice a hash of
        // every bit of the observation: any difference in the states an episode visits shows
        // in its actions and its return, and the episodes end at different steps.
        fn hashed(o: &[f64], n: usize) -> usize {
            let h = o
                .iter()
                .fold(0u64, |h, v| crate::seeds::splitmix(h ^ v.to_bits()));
            if h % 3 == 0 {
                return ((h / 3) % n as u64) as usize;
            }
            match o.len() {
                4 => cp_lean(o),
                2 => mc_velocity(o),
                6 if n == 3 => ac_dtheta2(o),
                _ => 13,
            }
        }
        for id in crate::DISCRETE_ENV_IDS {
            let opts = EnvOptions {
                max_steps: Some(if *id == "industrial-benchmark" {
                    60
                } else {
                    300
                }),
                ..EnvOptions::default()
            };
            let mk = || make(id, &opts).unwrap();
            let n = mk().n_actions();
            let policy = |o: &[f64]| hashed(o, n);
            let (episodes, seed) = (37, 4_000_000);
            let mut returns = Vec::new();
            let mut lengths = Vec::new();
            for i in 0..episodes {
                let mut env = mk();
                let (r, l) = run_episode(env.as_mut(), &policy, Some(seed + i as u64)).unwrap();
                returns.push(r);
                lengths.push(l);
            }
            let varied = lengths.iter().any(|&l| l != lengths[0]);
            assert!(varied || *id == "industrial-benchmark", "{id}: {lengths:?}");
            let rows = |obs: &[f64], acts: &mut [usize]| {
                let dim = obs.len() / acts.len();
                for (o, a) in obs.chunks_exact(dim).zip(acts.iter_mut()) {
                    *a = policy(o);
                }
            };
            for threads in [1, 2] {
                for batch in [1, 5, 64] {
                    let r = pool(threads)
                        .install(|| rollout_rows(&mk, &rows, episodes, seed, batch))
                        .unwrap();
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&r.returns), bits(&returns), "{id} batch {batch}");
                    assert_eq!(r.lengths, lengths, "{id} batch {batch}");
                }
            }
            let plain = rollout(&mk, &policy, episodes, seed).unwrap();
            assert_eq!(plain.lengths, lengths, "{id}");
        }
        assert_eq!(
            (batch_size(1), batch_size(100), batch_size(1000)),
            (1, 13, 64)
        );
    }

    #[test]
    fn a_batch_asks_only_for_the_running_episodes() {
        // MountainCar episodes end at different steps: every call gets fewer rows, never
        // an ended one, and the calls stop when the last episode ends.
        let mk = maker("mountaincar");
        let calls = std::sync::Mutex::new(Vec::new());
        let rows = |obs: &[f64], acts: &mut [usize]| {
            calls.lock().unwrap().push(acts.len());
            for (o, a) in obs.chunks_exact(2).zip(acts.iter_mut()) {
                *a = mc_velocity(o);
            }
        };
        let r = rollout_rows(&mk, &rows, 10, 10, 10).unwrap();
        let calls = calls.into_inner().unwrap();
        assert_eq!(calls.len(), *r.lengths.iter().max().unwrap());
        assert_eq!(calls.iter().sum::<usize>(), r.total_steps());
        assert!(calls.windows(2).all(|w| w[1] <= w[0]));
        assert_eq!(calls[0], 10);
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

    /// A continuous policy that depends on every bit of the observation: a hashed command,
    /// sometimes beyond the bounds (clipped by the environment), sometimes a bang-bang push.
    fn hashed_command(o: &[f64], c: &mut [f64]) {
        let h = o
            .iter()
            .fold(0u64, |h, v| crate::seeds::splitmix(h ^ v.to_bits()));
        let u = (h >> 11) as f64 / (1u64 << 53) as f64;
        c[0] = if h % 4 == 0 {
            if o[o.len() - 1] >= 0.0 { 1.0 } else { -1.0 }
        } else {
            6.0 * u - 3.0
        };
    }

    #[test]
    fn continuous_rollouts_give_the_sequential_episodes() {
        for (id, max_steps) in [("pendulum", None), ("mountaincar-continuous", Some(300))] {
            let opts = EnvOptions {
                max_steps,
                ..EnvOptions::default()
            };
            let mk = || make(id, &opts).unwrap();
            let (episodes, seed) = (23, 77);
            let mut returns = Vec::new();
            let mut lengths = Vec::new();
            for i in 0..episodes {
                // A hand-written loop over the trait object.
                let mut env = mk();
                let mut obs = vec![0.0; env.obs_dim()];
                let mut c = [0.0];
                env.reset(Some(seed + i as u64), &mut obs);
                let (mut ret, mut len) = (0.0, 0);
                loop {
                    hashed_command(&obs, &mut c);
                    let r = env.step_command(&c, &mut obs).unwrap();
                    ret += r.reward;
                    len += 1;
                    if r.terminated || r.truncated {
                        break;
                    }
                }
                let mut env = mk();
                let alone =
                    run_episode_commands(env.as_mut(), &hashed_command, Some(seed + i as u64))
                        .unwrap();
                assert_eq!((alone.0.to_bits(), alone.1), (ret.to_bits(), len));
                returns.push(ret);
                lengths.push(len);
            }
            let source = Native::new(mk);
            let rows = |obs: &[f64], cs: &mut [f64]| {
                let dim = obs.len() / cs.len();
                for (o, c) in obs.chunks_exact(dim).zip(cs.chunks_exact_mut(1)) {
                    hashed_command(o, c);
                }
            };
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for threads in [1, 2] {
                for batch in [1, 4, 64] {
                    let r = pool(threads)
                        .install(|| rollout_commands(&source, &rows, episodes, seed, batch))
                        .unwrap();
                    assert_eq!(r.seed, seed);
                    assert_eq!(bits(&r.returns), bits(&returns), "{id} batch {batch}");
                    assert_eq!(r.lengths, lengths, "{id} batch {batch}");
                }
            }
            if id == "pendulum" {
                assert!(lengths.iter().all(|&l| l == 200));
                assert!(returns.iter().all(|&r| r < 0.0));
            }
        }
        // MountainCarContinuous episodes end at different steps under a pump.
        let source =
            Native::new(|| make("mountaincar-continuous", &EnvOptions::default()).unwrap());
        let pump = |obs: &[f64], cs: &mut [f64]| {
            for (o, c) in obs.chunks_exact(2).zip(cs.iter_mut()) {
                *c = if o[1] >= 0.0 { 1.0 } else { -1.0 };
            }
        };
        let r = rollout_commands(&source, &pump, 10, 0, 3).unwrap();
        assert!(
            r.lengths.iter().any(|&l| l != r.lengths[0]),
            "{:?}",
            r.lengths
        );
        assert!(r.lengths.iter().all(|&l| l < 999));
        assert!(r.returns.iter().all(|&x| x > 80.0), "{:?}", r.returns);
    }

    #[test]
    fn the_kinds_of_action_do_not_mix() {
        let pendulum = Native::new(|| make("pendulum", &EnvOptions::default()).unwrap());
        let zero = |_: &[f64], a: &mut [usize]| a.fill(0);
        assert_eq!(
            rollout_source(&pendulum, &zero, 3, 0, 1).unwrap_err(),
            EnvError::NeedsCommand {
                env: "pendulum".into()
            }
        );
        let e = rollout(&maker("pendulum"), &|_: &[f64]| 0usize, 3, 0).unwrap_err();
        assert!(e.to_string().contains("`step_command`"), "{e}");
        let cartpole = Native::new(maker("cartpole"));
        let none = |_: &[f64], c: &mut [f64]| c.fill(0.0);
        assert_eq!(
            rollout_commands(&cartpole, &none, 3, 0, 1).unwrap_err(),
            EnvError::NeedsAction {
                env: "cartpole".into()
            }
        );
        // A command the act leaves NaN goes to the environment, as in Gymnasium.
        let nan = |_: &[f64], c: &mut [f64]| c.fill(f64::NAN);
        let r = rollout_commands(&pendulum, &nan, 2, 0, 2).unwrap();
        assert_eq!(r.lengths, vec![200, 200]);
        assert!(r.returns.iter().all(|x| x.is_nan()));
        // A bad command fails every episode of a batch step alone.
        let mut batch = pendulum.batch(2).unwrap();
        let mut obs = [0.0; 6];
        batch.reset(&[0, 1], &mut obs).unwrap();
        let mut out = [StepResult::default(); 2];
        let e = batch
            .step_commands(&[0, 1], &[0.0], &mut obs, &mut out)
            .unwrap_err();
        assert_eq!(
            e,
            (
                0,
                EnvError::BadCommand {
                    env: "pendulum".into(),
                    expected: 1,
                    got: 0
                }
            )
        );
    }
}
