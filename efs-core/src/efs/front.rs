//! The front: every simplification level as a policy you could ship, imitated and refined
//! on return, with its size and its returns; and the rule that picks the smallest good one.
//!
//! A reviewer reads the controller, so size is a result beside return: `derive` refines
//! every level within `--max-size` (not only the largest), measures each on the pick
//! and held-out episodes, and ships the smallest level the pick episodes cannot tell
//! from the best ([`pick`]). The held-out numbers are reported, never used.

use super::agree::{Agreement, BINARY32_TARGET, PRINTED_TARGET};
use super::evaluator::Episodes;
use super::refine::Refinement;
use super::structure::StructureSearch;
use crate::policy::ValidPolicy;
use crate::stats::signed_rank;

/// The significance level of [`pick`]'s paired test: a level is significantly worse than
/// the best when the signed-rank test of their per-episode differences gives p < 0.05 and
/// its mean is lower.
pub const PICK_ALPHA: f64 = 0.05;

/// The default of [`PickRule::tolerance`] for an environment: how far below the best
/// level's mean return on the pick episodes a smaller level may be and still be picked, on the
/// environment's return scale.
///
/// | environment | tolerance | why |
/// |---|---|---|
/// | `cartpole` | 0.0 | the return is capped at 1001 and good levels reach it on every episode: any loss is a pole that fell, which no size is worth |
/// | `acrobot` | 1.0 | one step per episode (returns about −70 to −80) |
/// | `mountaincar` | 0.5 | half a step per episode (returns about −98; one step is 1 %) |
/// | `industrial-benchmark` | 2.0 | about 0.1 % of the returns (about −1660); the spread between good policies is about 10 |
/// | any other | 0.1 % of the best mean's magnitude | |
pub fn default_tolerance(env: &str, best_mean: f64) -> f64 {
    match crate::env::gym::native_twin(env).unwrap_or(env) {
        "cartpole" => 0.0,
        "acrobot" => 1.0,
        "mountaincar" => 0.5,
        "industrial-benchmark" => 2.0,
        _ => 1e-3 * best_mean.abs(),
    }
}

/// The rule that picks the level to ship: the smallest level whose mean return on the
/// pick episodes is within `tolerance` of the best level's and which is not significantly worse than the
/// best by more than `tolerance`: the paired Wilcoxon signed-rank test of its per-episode
/// differences to the best level, shifted by the tolerance (`level − best + tolerance`),
/// does not find them negative (two-sided at level [`PICK_ALPHA`]). With a tolerance of 0 this is the
/// plain test against the best; with a tolerance, a level a hair below the best on every
/// episode (the Industrial Benchmark's nearly deterministic returns make a difference of
/// 0.1 in 1660 "significant") is not ruled out for a difference nobody would pay terms for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PickRule {
    /// How far below the best mean a picked level's mean may be.
    pub tolerance: f64,
    /// The test's significance level ([`PICK_ALPHA`]).
    pub alpha: f64,
    /// The episodes the levels' returns are compared on ([`super::evaluator::SeedPlan::pick`]).
    pub episodes: Episodes,
}

/// One level as [`pick`] sees it: its size (smaller first: total feature size, then terms,
/// then nodes) and its per-episode returns on the pick episodes (the same episodes for every level).
#[derive(Debug, Clone, Copy)]
pub struct Candidate<'a> {
    /// The level (its k), which [`Pick`] names.
    pub level: usize,
    /// `(total feature size, terms, nodes)`: compared in that order.
    pub size: (u64, usize, usize),
    /// The return of each pick episode, in episode order.
    pub returns: &'a [f64],
    /// Whether its printed formula and binary32 controller take its action along its own
    /// trajectories on the pick episodes ([`LevelAgreement::stable`]); `None` when not
    /// measured, which counts as stable.
    pub stable: Option<bool>,
}

/// How a level's printed formula and binary32 controller agree with it along its own
/// trajectories on the pick episodes (measured before it ships, so that the pick can
/// prefer a level whose printed formula and binary32 controller are the controller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelAgreement {
    /// The printed formula (coefficients rounded to `--digits`).
    pub printed: Agreement,
    /// The binary32 controller, when the run checks it.
    pub binary32: Option<Agreement>,
}

impl LevelAgreement {
    /// Whether the printed formula reaches [`PRINTED_TARGET`] and the binary32 controller
    /// (when checked) [`BINARY32_TARGET`].
    pub fn stable(&self) -> bool {
        self.printed.meets(PRINTED_TARGET) && self.binary32.is_none_or(|b| b.meets(BINARY32_TARGET))
    }
}

/// How one level fared under [`pick`]'s rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelTest {
    /// The level.
    pub level: usize,
    /// Its mean return on the pick episodes.
    pub mean: f64,
    /// The one-sided p-value that it is worse than the best by more than the tolerance: from
    /// the signed-rank test of its per-episode differences to the best level shifted by the
    /// tolerance (`level − best + tolerance`). It fails the test below half of
    /// [`PickRule::alpha`] (the two-sided test at `alpha`, in the direction of worse).
    pub p_value: f64,
    /// Whether it passes the rule.
    pub passes: bool,
}

/// What [`pick`] decided, with the evidence.
#[derive(Debug, Clone, PartialEq)]
pub struct Pick {
    /// The picked level.
    pub picked: usize,
    /// The level with the highest mean (the smallest, on ties).
    pub best: usize,
    /// The next smallest level that passes the rule, if any: what would ship if the picked
    /// one were ruled out.
    pub runner_up: Option<usize>,
    /// Levels smaller than the picked one that pass the rule but are not stable (their
    /// printed formula or binary32 controller takes another action on a pick episode): the
    /// pick prefers the smallest stable passing level, and takes the smallest passing one
    /// when none is stable.
    pub unstable: Vec<usize>,
    /// Every candidate, in size order (smallest first).
    pub tests: Vec<LevelTest>,
    /// The rule applied.
    pub rule: PickRule,
}

impl Pick {
    /// The test of `level`, if it was a candidate.
    pub fn test(&self, level: usize) -> Option<&LevelTest> {
        self.tests.iter().find(|t| t.level == level)
    }
}

/// The mean of `v` (0 for none).
fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Picks the smallest good level among `candidates` by `rule` (see [`PickRule`]). `None`
/// when there are no candidates; an error when their returns are not paired (different
/// numbers of episodes, or none) or a return is NaN.
pub fn pick(candidates: &[Candidate<'_>], rule: PickRule) -> Result<Option<Pick>, String> {
    let Some(first) = candidates.first() else {
        return Ok(None);
    };
    let n = first.returns.len();
    if n == 0 || candidates.iter().any(|c| c.returns.len() != n) {
        return Err(
            "the levels' returns on the pick episodes are not paired episode by episode".into(),
        );
    }
    let mut order: Vec<&Candidate<'_>> = candidates.iter().collect();
    order.sort_by_key(|c| (c.size, c.level));
    let mut best = order[0];
    for c in &order {
        if mean(c.returns) > mean(best.returns) {
            best = c;
        }
    }
    let best_mean = mean(best.returns);
    let mut tests = Vec::with_capacity(order.len());
    for c in &order {
        // Worse than the best by more than the tolerance, episode by episode?
        let d: Vec<f64> = c
            .returns
            .iter()
            .zip(best.returns)
            .map(|(a, b)| a - b + rule.tolerance)
            .collect();
        let test = signed_rank(&d).map_err(|e| e.to_string())?;
        // One-sided: the chance of shifted differences this negative if the level were no
        // worse than best − tolerance.
        let p_value = if test.statistic < 0.0 {
            test.p_value / 2.0
        } else {
            1.0 - test.p_value / 2.0
        };
        let m = mean(c.returns);
        let worse = p_value < rule.alpha / 2.0;
        tests.push(LevelTest {
            level: c.level,
            mean: m,
            p_value,
            passes: !worse && m >= best_mean - rule.tolerance,
        });
    }
    let stable = |level: usize| {
        candidates
            .iter()
            .find(|c| c.level == level)
            .is_none_or(|c| c.stable != Some(false))
    };
    let passing: Vec<usize> = tests.iter().filter(|t| t.passes).map(|t| t.level).collect();
    // The best level always passes (p = 1 against itself, within any tolerance ≥ 0).
    let picked = passing
        .iter()
        .copied()
        .find(|&l| stable(l))
        .or(passing.first().copied())
        .unwrap_or(best.level);
    let at = passing.iter().position(|&l| l == picked);
    let unstable = match at {
        Some(i) => passing[..i].to_vec(),
        None => Vec::new(),
    };
    let runner_up = at.and_then(|i| passing.get(i + 1).copied());
    Ok(Some(Pick {
        picked,
        best: best.level,
        runner_up,
        unstable,
        tests,
        rule,
    }))
}

/// Mean returns of one version of a level (imitated or refined).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Returns {
    /// Per pick episode (empty when the pick episodes were not run).
    pub pick: Vec<f64>,
    /// The mean over the evaluation episodes (the protocol's number).
    pub evaluation: Option<f64>,
    /// The mean over the held-out episodes (chose nothing).
    pub held_out: Option<f64>,
}

impl Returns {
    /// The mean return on the pick episodes (`None` when not run).
    pub fn pick_mean(&self) -> Option<f64> {
        (!self.pick.is_empty()).then(|| mean(&self.pick))
    }
}

/// One simplification level on the front.
#[derive(Debug, Clone)]
pub struct FrontLevel {
    /// Its k (evolved features kept per action).
    pub k: usize,
    /// The imitation error of the imitated fit.
    pub mse: f64,
    /// The imitated fit's returns.
    pub imitated: Returns,
    /// The refinement of its heads, when this level was refined.
    pub refinement: Option<Refinement>,
    /// The refined heads' returns, when they replaced the imitated ones (they beat them on
    /// the refinement check episodes); when the structure search's policy is kept, its
    /// returns.
    pub refined: Option<Returns>,
    /// The structure search of this level ([`super::structure`]), when it ran.
    pub structure: Option<StructureSearch>,
    /// How the level's printed formula and binary32 controller agree with its policy on the
    /// pick episodes, when measured (for the pick's preference for stable levels).
    pub agreement: Option<LevelAgreement>,
}

impl FrontLevel {
    /// Whether the refined heads (or the structure search's policy) are the level's policy.
    pub fn is_refined(&self) -> bool {
        self.refined.is_some()
            && (self.refinement.as_ref().is_some_and(|r| r.kept) || self.is_restructured())
    }

    /// Whether the structure search's policy is the level's policy.
    pub fn is_restructured(&self) -> bool {
        self.structure.as_ref().is_some_and(|s| s.kept)
    }

    /// The returns of the level's policy (refined when kept).
    pub fn returns(&self) -> &Returns {
        match &self.refined {
            Some(r) if self.is_refined() => r,
            _ => &self.imitated,
        }
    }

    /// The level's policy: the refined heads when they were kept, else `imitated` (the
    /// level's fitted policy, which the front does not copy).
    pub fn policy<'a>(&'a self, imitated: &'a ValidPolicy) -> &'a ValidPolicy {
        match (&self.structure, &self.refinement) {
            (Some(s), _) if s.kept => &s.policy,
            (_, Some(r)) if self.is_refined() => &r.policy,
            _ => imitated,
        }
    }

    /// The level's policy when it is not the imitated one, to change it in place (the CLI
    /// puts the shipped provenance in).
    pub fn policy_mut(&mut self) -> Option<&mut ValidPolicy> {
        let refined = self.is_refined();
        match (&mut self.structure, &mut self.refinement) {
            (Some(s), _) if s.kept => Some(&mut s.policy),
            (_, Some(r)) if refined => Some(&mut r.policy),
            _ => None,
        }
    }
}

/// `(total feature size, terms, nodes)`: the order [`pick`] compares sizes in
/// ([`Candidate::size`]).
pub fn size(policy: &ValidPolicy) -> (u64, usize, usize) {
    let (terms, nodes) = terms_and_nodes(policy);
    (total_size(policy), terms, nodes)
}

/// Sum of the tree sizes of every term of every head (raw observations count 1): the
/// measure `--max-size` limits.
pub fn total_size(policy: &ValidPolicy) -> u64 {
    super::total_size(policy)
}

/// Counts of a policy's size: terms (every coefficient of every head, raw observations
/// included: what `show` lists) and DAG nodes in use (what the generated code computes).
pub fn terms_and_nodes(policy: &ValidPolicy) -> (usize, usize) {
    let terms = policy.heads().iter().map(Vec::len).sum();
    (terms, policy.live_nodes().len())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(tolerance: f64) -> PickRule {
        PickRule {
            tolerance,
            alpha: PICK_ALPHA,
            episodes: Episodes::new(0, 0),
        }
    }

    fn c(level: usize, size: u64, returns: &[f64]) -> Candidate<'_> {
        Candidate {
            level,
            size: (size, 0, 0),
            returns,
            stable: None,
        }
    }

    #[test]
    fn the_pick_prefers_the_smallest_stable_passing_level() {
        let r = vec![-80.0; 20];
        let unstable = |l, s| Candidate {
            stable: Some(false),
            ..c(l, s, &r)
        };
        // Levels 0 and 1 pass but are unstable: level 2 ships, level 3 is the runner-up.
        let cs = [unstable(0, 2), unstable(1, 4), c(2, 6, &r), c(3, 8, &r)];
        let p = pick(&cs, rule(1.0)).unwrap().unwrap();
        assert_eq!((p.picked, p.runner_up), (2, Some(3)), "{p:?}");
        assert_eq!(p.unstable, [0, 1]);
        // A level measured stable counts as such; none stable: the smallest passing ships.
        let cs = [unstable(0, 2), unstable(1, 4)];
        let p = pick(&cs, rule(1.0)).unwrap().unwrap();
        assert_eq!((p.picked, p.runner_up, p.unstable.len()), (0, Some(1), 0));
        let stable = Candidate {
            stable: Some(true),
            ..c(1, 4, &r)
        };
        let p = pick(&[unstable(0, 2), stable], rule(1.0)).unwrap().unwrap();
        assert_eq!((p.picked, p.unstable.as_slice()), (1, &[0][..]));
    }

    #[test]
    fn the_smallest_level_the_test_cannot_tell_from_the_best_is_picked() {
        // 60 episodes: a small level one step worse on a few episodes, a mid level
        // clearly worse everywhere, the largest the best.
        let best: Vec<f64> = (0..60).map(|i| -80.0 - (i % 7) as f64).collect();
        let small: Vec<f64> = best
            .iter()
            .enumerate()
            .map(|(i, r)| if i % 20 == 0 { r - 1.0 } else { *r })
            .collect();
        let worse: Vec<f64> = best.iter().map(|r| r - 3.0).collect();
        let cs = [c(1, 20, &worse), c(0, 8, &small), c(2, 90, &best)];
        let p = pick(&cs, rule(1.0)).unwrap().unwrap();
        assert_eq!((p.best, p.picked, p.runner_up), (2, 0, Some(2)), "{p:?}");
        // Size order; the worse level fails both the test and the tolerance.
        let passes: Vec<(usize, bool)> = p.tests.iter().map(|t| (t.level, t.passes)).collect();
        assert_eq!(passes, [(0, true), (1, false), (2, true)]);
        let pv = |l| p.test(l).unwrap().p_value;
        // Shifted by the tolerance, the small level's differences are 0 or +1: no evidence
        // it is worse; the worse level's are all −2.
        assert!(pv(1) < 1e-6 && pv(0) > 0.5 && pv(2) > 0.5, "{p:?}");
        assert!((p.test(0).unwrap().mean - (mean(&best) - 3.0 / 60.0)).abs() < 1e-12);
        // With no tolerance the small level (0.05 below) is out, although the test cannot
        // tell it apart.
        let p = pick(&cs, rule(0.0)).unwrap().unwrap();
        assert_eq!((p.picked, p.runner_up), (2, None));
    }

    #[test]
    fn the_test_rules_out_a_level_worse_by_more_than_the_tolerance() {
        let best = vec![-98.0; 100];
        // A hair below the best on every episode (nearly deterministic returns): the plain
        // test (tolerance 0) finds it worse, a tolerance of 2 does not.
        let hair: Vec<f64> = best.iter().map(|r| r - 0.6).collect();
        let cs = [c(0, 2, &hair), c(1, 22, &best)];
        let p = pick(&cs, rule(2.0)).unwrap().unwrap();
        assert_eq!(p.picked, 0);
        assert!(p.test(0).unwrap().p_value > 0.99, "{p:?}");
        let p = pick(&cs, rule(0.0)).unwrap().unwrap();
        assert_eq!(p.picked, 1);
        assert!(p.test(0).unwrap().p_value < 1e-9, "{p:?}");
        // Within the tolerance on average (0.45 below: 9 above on 10 episodes, 1.5 below on
        // 90), yet worse than best − 0.5 on 90 episodes of 100: the test rules it out.
        let skewed: Vec<f64> = (0..100)
            .map(|i| if i % 10 == 0 { -89.0 } else { -99.5 })
            .collect();
        let p = pick(&[c(0, 2, &skewed), c(1, 22, &best)], rule(0.5))
            .unwrap()
            .unwrap();
        let t = p.test(0).unwrap();
        assert!((t.mean - -98.45).abs() < 1e-9, "{t:?}");
        assert!(t.p_value < 0.025 && !t.passes, "{t:?}");
        assert_eq!(p.picked, 1);
    }

    #[test]
    fn ties_go_to_the_smaller_level_and_unpaired_returns_are_refused() {
        let r = vec![1001.0; 10];
        let p = pick(&[c(1, 8, &r), c(0, 4, &r)], rule(0.0))
            .unwrap()
            .unwrap();
        assert_eq!((p.best, p.picked, p.runner_up), (0, 0, Some(1)));
        let short = vec![1001.0; 9];
        assert!(pick(&[c(1, 8, &r), c(0, 1, &short)], rule(0.0)).is_err());
        assert!(pick(&[c(0, 1, &[])], rule(0.0)).is_err());
        assert_eq!(pick(&[], rule(0.0)), Ok(None));
    }
}
