//! The pipeline's one evaluator: the environment (its id and options, checked once) and the
//! named seed ranges every stage draws its episodes from.
//!
//! A stage never builds an environment or picks a seed itself: it asks the [`Evaluator`]
//! to run episodes from one of the [`SeedPlan`]'s ranges. The plan is the single place
//! where the ranges are defined, and [`SeedPlan::check`] keeps them disjoint, so no episode
//! that chooses something (an operator set, a restart, a DAgger round, a simplification
//! level) is ever one a reported number is measured on unless the protocol says so.
//!
//! | range | first seed | what it is for |
//! |---|---|---|
//! | `evaluation` | 0 | the reported return (and, in the paper's protocol, the level choice) |
//! | `data` | 10 000 | the teacher's behaviour the policy is evolved on |
//! | `search` | 500 000 | scoring operator sets (a fifth of the evaluation episodes) |
//! | `validation` | 1 000 000 | choosing among restarts and DAgger rounds; the teacher's validation return |
//! | `dagger` | 2 000 000 | the learner's rollouts, round j from `first + j·count` |
//! | `held_out` | 3 000 000 | episodes that choose nothing, for unbiased reports |
//! | `refine` | 4 000 000 | the reward refinement's training episodes |
//! | `refine_check` | 5 000 000 | whether the refined heads ship (fresh: the validation episodes chose the level) |
//! | `pick` | 6 000 000 | choosing the shipped level of the front (`derive`'s smallest good level) |

use std::fmt;
use std::sync::Arc;

use super::EfsError;
use crate::env::rollout::{self, Rollout};
use crate::env::source::{EnvSource, EnvSpec};
use crate::env::{self, EnvError, EnvOptions};
use crate::policy::ValidPolicy;

/// First seed of the evaluation episodes (Gymnasium's `reset(seed=0..)`).
pub const EVALUATION_SEED: u64 = 0;
/// First seed of the teacher's behaviour episodes.
pub const DATA_SEED: u64 = 10_000;
/// First seed of the operator search's episodes.
pub const SEARCH_SEED: u64 = 500_000;
/// First seed of the validation episodes.
pub const VALIDATION_SEED: u64 = 1_000_000;
/// First seed of the DAgger rollouts.
pub const DAGGER_SEED: u64 = 2_000_000;
/// First seed of the held-out episodes.
pub const HELD_OUT_SEED: u64 = 3_000_000;
/// First seed of the reward refinement's training episodes.
pub const REFINE_SEED: u64 = 4_000_000;
/// First seed of the episodes that decide whether the refined heads ship.
pub const REFINE_CHECK_SEED: u64 = 5_000_000;
/// First seed of the episodes the front's levels are compared on to pick the one that ships.
pub const PICK_SEED: u64 = 6_000_000;

/// Episodes `first, first + 1, ..., first + count − 1` (episode i is reset with seed
/// `first + i`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Episodes {
    /// The seed of the first episode.
    pub first: u64,
    /// How many episodes.
    pub count: usize,
}

impl Episodes {
    /// `count` episodes from `first`.
    pub const fn new(first: u64, count: usize) -> Episodes {
        Episodes { first, count }
    }

    /// One past the last seed, widened so that it cannot overflow.
    fn end(&self) -> u128 {
        u128::from(self.first) + self.count as u128
    }

    /// Whether the two ranges share a seed (empty ranges share none).
    pub fn overlaps(&self, other: &Episodes) -> bool {
        self.count > 0
            && other.count > 0
            && u128::from(self.first) < other.end()
            && u128::from(other.first) < self.end()
    }

    /// Block `k` of `count` episodes after this one: `first + k·count` onwards.
    pub fn block(&self, k: usize) -> Episodes {
        Episodes {
            first: self.first.wrapping_add((k * self.count) as u64),
            count: self.count,
        }
    }
}

impl fmt::Display for Episodes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.count {
            0 => write!(f, "none"),
            1 => write!(f, "seed {}", self.first),
            n => write!(f, "seeds {}..={}", self.first, self.first + n as u64 - 1),
        }
    }
}

/// The named seed ranges of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeedPlan {
    /// The reported return's episodes.
    pub evaluation: Episodes,
    /// The teacher's behaviour (empty when the data comes from a file).
    pub data: Episodes,
    /// Scoring operator sets.
    pub search: Episodes,
    /// Choosing among restarts and DAgger rounds, and the teacher's validation return.
    pub validation: Episodes,
    /// One DAgger round's rollouts (round j: [`Episodes::block`] j).
    pub dagger: Episodes,
    /// Episodes that choose nothing.
    pub held_out: Episodes,
    /// The reward refinement's training episodes.
    pub refine: Episodes,
    /// The episodes that decide whether the refined heads ship.
    pub refine_check: Episodes,
    /// The episodes every level of the front is run on to pick the level that ships.
    pub pick: Episodes,
}

impl SeedPlan {
    /// The protocol's ranges for `episodes` evaluation episodes: the operator search on a
    /// fifth as many, 100 validation episodes, 100 per DAgger round, 1000 held-out, 100
    /// behaviour episodes, 500 for the refinement, 300 to check it and 1000 to pick the
    /// front's level (the pick compares levels whose returns differ by about a point, and
    /// a return's spread over episodes is tens of points: 100 episodes cannot tell them
    /// apart, and the best of many noisy means is an optimistic yardstick).
    pub fn protocol(episodes: usize) -> SeedPlan {
        SeedPlan {
            evaluation: Episodes::new(EVALUATION_SEED, episodes),
            data: Episodes::new(DATA_SEED, 100),
            search: Episodes::new(SEARCH_SEED, episodes.div_ceil(5)),
            validation: Episodes::new(VALIDATION_SEED, 100),
            dagger: Episodes::new(DAGGER_SEED, 100),
            held_out: Episodes::new(HELD_OUT_SEED, 1000),
            refine: Episodes::new(REFINE_SEED, 500),
            refine_check: Episodes::new(REFINE_CHECK_SEED, 300),
            pick: Episodes::new(PICK_SEED, 1000),
        }
    }

    /// The same plan evaluated on `evaluation` instead, the operator search on a fifth as
    /// many episodes as before.
    pub fn evaluated_on(self, evaluation: Episodes) -> SeedPlan {
        SeedPlan {
            evaluation,
            search: Episodes::new(self.search.first, evaluation.count.div_ceil(5)),
            ..self
        }
    }

    /// Every range with its name, DAgger's as the block of its `dagger_rounds` rounds.
    pub fn named(&self, dagger_rounds: usize) -> [(&'static str, Episodes); 9] {
        [
            ("evaluation", self.evaluation),
            ("data", self.data),
            ("operator search", self.search),
            ("validation", self.validation),
            (
                "DAgger",
                Episodes::new(
                    self.dagger.first,
                    self.dagger.count.saturating_mul(dagger_rounds),
                ),
            ),
            ("held-out", self.held_out),
            ("refinement", self.refine),
            ("refinement check", self.refine_check),
            ("level pick", self.pick),
        ]
    }

    /// Refuses a plan whose ranges (with `dagger_rounds` DAgger rounds) share a seed or run
    /// past the last seed.
    pub fn check(&self, dagger_rounds: usize) -> Result<(), EfsError> {
        let named = self.named(dagger_rounds);
        for (i, (name, range)) in named.iter().enumerate() {
            if range.count > 0 && range.end() > u128::from(u64::MAX) + 1 {
                return Err(EfsError::Param(format!(
                    "the {name} episodes ({} from seed {}) run past the last seed",
                    range.count, range.first
                )));
            }
            for (other, o) in &named[..i] {
                if range.overlaps(o) {
                    return Err(EfsError::Param(format!(
                        "the {name} episodes ({range}) overlap the {other} episodes ({o})"
                    )));
                }
            }
        }
        Ok(())
    }
}

/// The environment a run evaluates in, built and checked once, with its seed plan. The
/// environment is an [`EnvSource`]: a native port or the Gymnasium bridge, which no stage
/// of the pipeline tells apart.
#[derive(Debug, Clone)]
pub struct Evaluator {
    source: Arc<dyn EnvSource>,
    options: EnvOptions,
    seeds: SeedPlan,
}

impl Evaluator {
    /// An evaluator for the native environment `id` with `options` and `seeds` (checked by
    /// the caller, [`SeedPlan::check`]); refuses an unknown environment and options it
    /// rejects.
    pub fn new(id: &str, options: &EnvOptions, seeds: SeedPlan) -> Result<Evaluator, EfsError> {
        let source =
            env::source::native(id, options).map_err(|e| EfsError::Param(e.to_string()))?;
        Ok(Evaluator {
            source: Arc::new(source),
            options: options.clone(),
            seeds,
        })
    }

    /// An evaluator for the environments of `source` (say, [`env::gym::GymEnvs`]);
    /// `options` are recorded, not used.
    pub fn with_source(
        source: Arc<dyn EnvSource>,
        options: &EnvOptions,
        seeds: SeedPlan,
    ) -> Evaluator {
        Evaluator {
            source,
            options: options.clone(),
            seeds,
        }
    }

    /// The same environment with other seed ranges (the workers, if any, are shared).
    pub fn with_seeds(&self, seeds: SeedPlan) -> Evaluator {
        Evaluator {
            seeds,
            ..self.clone()
        }
    }

    /// The environment id.
    pub fn id(&self) -> &str {
        &self.source.spec().id
    }

    /// The environment's spec: names, step limit.
    pub fn spec(&self) -> &EnvSpec {
        self.source.spec()
    }

    /// Where the environments come from.
    pub fn source(&self) -> &dyn EnvSource {
        &*self.source
    }

    /// The shared source.
    pub fn source_arc(&self) -> Arc<dyn EnvSource> {
        Arc::clone(&self.source)
    }

    /// The options the native environment is built with (the defaults for a bridged one).
    pub fn options(&self) -> &EnvOptions {
        &self.options
    }

    /// The seed ranges.
    pub fn seeds(&self) -> &SeedPlan {
        &self.seeds
    }

    /// The episode step limit.
    pub fn max_steps(&self) -> usize {
        self.spec().max_steps
    }

    /// The environment's best possible episode return, when known
    /// ([`env::Env::max_return`]).
    pub fn max_return(&self) -> Option<f64> {
        self.spec().max_return
    }

    /// Runs `act` on `episodes` (in parallel, collected in episode order).
    pub fn rollout(
        &self,
        act: &(dyn Fn(&[f64]) -> usize + Sync),
        episodes: Episodes,
    ) -> Result<Rollout, EnvError> {
        let rows = |obs: &[f64], actions: &mut [usize]| rollout::row_by_row(act, obs, actions);
        self.rollout_rows(&rows, episodes)
    }

    /// Runs `act`, a policy asked once per lockstep step for all the running episodes of a
    /// batch ([`rollout::rollout_rows`]), on `episodes`.
    pub fn rollout_rows(
        &self,
        act: rollout::RowsAct<'_>,
        episodes: Episodes,
    ) -> Result<Rollout, EnvError> {
        rollout::rollout_source(
            self.source(),
            act,
            episodes.count,
            episodes.first,
            self.source.batch_size(episodes.count),
        )
    }

    /// [`Evaluator::rollout_rows`] with a policy that is told each row's episode (counted
    /// from `episodes.first`), [`rollout::rollout_indexed`].
    pub fn rollout_indexed(
        &self,
        act: rollout::IndexedAct<'_>,
        episodes: Episodes,
    ) -> Result<Rollout, EnvError> {
        rollout::rollout_indexed(
            self.source(),
            act,
            episodes.count,
            episodes.first,
            self.source.batch_size(episodes.count),
        )
    }

    /// Runs the continuous `act` ([`rollout::CommandsAct`]) on `episodes`, in lockstep
    /// ([`rollout::rollout_commands`]).
    pub fn rollout_commands(
        &self,
        act: rollout::CommandsAct<'_>,
        episodes: Episodes,
    ) -> Result<Rollout, EnvError> {
        rollout::rollout_commands(
            self.source(),
            act,
            episodes.count,
            episodes.first,
            self.source.batch_size(episodes.count),
        )
    }

    /// [`Evaluator::rollout_commands`] with a policy that is told each row's episode
    /// (counted from `episodes.first`), [`rollout::rollout_commands_indexed`].
    pub fn rollout_commands_indexed(
        &self,
        act: rollout::IndexedCommandsAct<'_>,
        episodes: Episodes,
    ) -> Result<Rollout, EnvError> {
        rollout::rollout_commands_indexed(
            self.source(),
            act,
            episodes.count,
            episodes.first,
            self.source.batch_size(episodes.count),
        )
    }

    /// Runs `policy` on `episodes` (in lockstep): its actions ([`ValidPolicy::act_rows`]),
    /// or for a continuous policy its commands ([`ValidPolicy::command_rows`]).
    pub fn policy_rollout(
        &self,
        policy: &ValidPolicy,
        episodes: Episodes,
    ) -> Result<Rollout, EnvError> {
        if policy.is_continuous() {
            return self.rollout_commands(
                &|obs: &[f64], c: &mut [f64]| policy.command_rows(obs, c),
                episodes,
            );
        }
        self.rollout_rows(
            &|obs: &[f64], a: &mut [usize]| policy.act_rows(obs, a),
            episodes,
        )
    }

    /// The return of each of `episodes` under `policy`, in episode order.
    pub fn returns(&self, policy: &ValidPolicy, episodes: Episodes) -> Result<Vec<f64>, EfsError> {
        let r = self
            .policy_rollout(policy, episodes)
            .map_err(|e| EfsError::Data(format!("evaluation failed: {e}")))?;
        Ok(r.returns)
    }

    /// Mean return of `policy` on `episodes`.
    pub fn mean_return(&self, policy: &ValidPolicy, episodes: Episodes) -> Result<f64, EfsError> {
        let r = self
            .policy_rollout(policy, episodes)
            .map_err(|e| EfsError::Data(format!("evaluation failed: {e}")))?;
        Ok(r.mean_return())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_protocol_ranges_are_disjoint_for_any_sizes_that_fit() {
        for episodes in [1, 5, 100, 10_000] {
            let plan = SeedPlan::protocol(episodes);
            plan.check(3).unwrap();
            let named = plan.named(3);
            for (i, (a, x)) in named.iter().enumerate() {
                for (b, y) in &named[..i] {
                    assert!(!x.overlaps(y), "{a} {x} and {b} {y}");
                }
            }
        }
        // As large as the gaps allow: 10 000 evaluation episodes, behaviour up to the
        // search's seeds, 10 000 DAgger rounds of 100.
        let mut plan = SeedPlan::protocol(10_000);
        plan.data = Episodes::new(DATA_SEED, (SEARCH_SEED - DATA_SEED) as usize);
        plan.check(10_000).unwrap();
    }

    #[test]
    fn overlapping_ranges_are_refused_with_both_names() {
        let plan = SeedPlan::protocol(10_001);
        let e = plan.check(0).unwrap_err().to_string();
        assert!(
            e.contains("data episodes (seeds 10000..=10099) overlap the evaluation episodes (seeds 0..=10000)"),
            "{e}"
        );
        let plan = SeedPlan::protocol(100);
        let e = plan.check(10_001).unwrap_err().to_string();
        assert!(
            e.contains("held-out episodes") && e.contains("DAgger episodes"),
            "{e}"
        );
        let mut plan = SeedPlan::protocol(100);
        plan.held_out = Episodes::new(u64::MAX, 2);
        assert!(
            plan.check(0)
                .unwrap_err()
                .to_string()
                .contains("run past the last seed")
        );
        // Absurd round counts are refused, not wrapped around.
        let e = SeedPlan::protocol(100)
            .check(usize::MAX)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("DAgger episodes") && e.contains("run past the last seed"),
            "{e}"
        );
        // Empty ranges overlap nothing.
        let mut plan = SeedPlan::protocol(100);
        plan.data = Episodes::new(0, 0);
        plan.check(0).unwrap();
    }

    #[test]
    fn blocks_and_reevaluation() {
        let d = Episodes::new(DAGGER_SEED, 100);
        assert_eq!(d.block(2), Episodes::new(2_000_200, 100));
        let plan = SeedPlan::protocol(100).evaluated_on(Episodes::new(300, 12));
        assert_eq!(plan.evaluation, Episodes::new(300, 12));
        assert_eq!(plan.search, Episodes::new(SEARCH_SEED, 3));
        assert_eq!(Episodes::new(5, 3).to_string(), "seeds 5..=7");
    }

    #[test]
    fn the_evaluator_checks_the_environment_and_the_plan_once() {
        let opts = EnvOptions::default();
        let ev = Evaluator::new("cartpole", &opts, SeedPlan::protocol(10)).unwrap();
        assert_eq!((ev.id(), ev.max_steps()), ("cartpole", 500));
        let r = ev.rollout(&|_: &[f64]| 0, Episodes::new(0, 3)).unwrap();
        assert_eq!(r.episodes(), 3);
        let e = Evaluator::new("pong", &opts, SeedPlan::protocol(10)).unwrap_err();
        assert!(e.to_string().contains("pong"), "{e}");
    }
}
