//! Operator-set optimisation (the paper's Algorithm 3): a binary genetic algorithm over the 19
//! operators. A chromosome has one bit per operator of [`Op::ALL`]; its fitness is supplied by
//! the caller (the mean reward of a short EFS run). Uniform random two-point crossover,
//! one-point mutation, tournament selection, and (μ + λ) survival; chromosomes already scored
//! are not scored again, and a chromosome with no operator is repaired by switching one on.
//! [`GaParams::universe`] confines the search to a subset of the operators (firmware that
//! bans transcendental functions): no chromosome ever switches on an operator outside it.
//!
//! Every fitness evaluation gets a seed derived from the search seed and the chromosome
//! itself, and evaluations run in parallel, so the search does not depend on the thread
//! count or on the order of evaluation.

use std::collections::BTreeMap;

use rand::Rng;
use rayon::prelude::*;

use super::{EfsError, job_rng};
use crate::ops::Op;
use crate::seeds::splitmix;

/// A set of operators as a bit mask over [`Op::ALL`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Chromosome(pub u32);

const N_OPS: usize = Op::ALL.len();
const FULL: u32 = (1 << N_OPS) - 1;

impl Chromosome {
    /// The chromosome of an operator list.
    pub fn from_ops(ops: &[Op]) -> Chromosome {
        Chromosome(ops.iter().fold(0, |m, op| m | (1 << op.index())))
    }

    /// The operators switched on, in canonical order.
    pub fn ops(self) -> Vec<Op> {
        Op::ALL
            .into_iter()
            .filter(|op| self.0 & (1 << op.index()) != 0)
            .collect()
    }

    /// Number of operators switched on.
    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    /// True if no operator is switched on.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The chromosome as a string of 19 bits, `add` first.
    pub fn bits(self) -> String {
        (0..N_OPS)
            .map(|i| if self.0 & (1 << i) != 0 { '1' } else { '0' })
            .collect()
    }
}

/// Settings of the genetic algorithm.
#[derive(Debug, Clone, PartialEq)]
pub struct GaParams {
    /// Chromosomes per generation.
    pub population: usize,
    /// Generations after the initial one.
    pub generations: usize,
    /// Tournament size.
    pub tournament: usize,
    /// Probability that two parents are crossed over (otherwise copied).
    pub crossover_rate: f64,
    /// Probability that a child gets its one-point mutation.
    pub mutation_rate: f64,
    /// Operators every chromosome keeps (the paper's authors always kept + − × ÷); those
    /// outside `universe` stay off.
    pub always: Vec<Op>,
    /// The operators a chromosome may switch on (default: all 19). The initial draw and the
    /// repair mask the others off, and mutation flips only bits inside it. With all 19 the
    /// random draws are those of the unrestricted search.
    pub universe: Vec<Op>,
}

impl Default for GaParams {
    fn default() -> Self {
        GaParams {
            population: 8,
            generations: 4,
            tournament: 2,
            crossover_rate: 0.9,
            mutation_rate: 1.0,
            always: vec![Op::Add, Op::Sub, Op::Mul, Op::Div],
            universe: Op::ALL.to_vec(),
        }
    }
}

impl GaParams {
    /// Checks the settings.
    pub fn check(&self) -> Result<(), EfsError> {
        if self.population < 2 || self.tournament == 0 || self.tournament > self.population {
            return Err(EfsError::Param(format!(
                "the GA needs a population of at least 2 and a tournament size in 1..=population (got {} and {})",
                self.population, self.tournament
            )));
        }
        if self.universe.is_empty() {
            return Err(EfsError::Param(
                "the operator search needs at least one operator to choose from".into(),
            ));
        }
        for r in [self.crossover_rate, self.mutation_rate] {
            if !(0.0..=1.0).contains(&r) {
                return Err(EfsError::Param(format!(
                    "GA rates must be in [0, 1] (got {r})"
                )));
            }
        }
        Ok(())
    }
}

/// One scored chromosome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scored {
    /// The operator set.
    pub chromosome: Chromosome,
    /// Its fitness.
    pub fitness: f64,
}

/// The outcome of the search.
#[derive(Debug, Clone)]
pub struct OpSearch {
    /// The best chromosome (highest fitness; ties to fewer operators, then the smaller mask).
    pub best: Scored,
    /// Every distinct chromosome scored, in the order first scored.
    pub evaluated: Vec<Scored>,
    /// The best fitness after each generation (index 0: the initial population).
    pub best_per_generation: Vec<f64>,
}

/// Two-point crossover: the bits between two random cut points are swapped.
pub fn crossover(a: Chromosome, b: Chromosome, rng: &mut impl Rng) -> (Chromosome, Chromosome) {
    let mut i = rng.random_range(0..=N_OPS);
    let mut j = rng.random_range(0..=N_OPS);
    if i > j {
        std::mem::swap(&mut i, &mut j);
    }
    let mask = ((1u32 << j) - 1) & !((1u32 << i) - 1);
    (
        Chromosome((a.0 & !mask) | (b.0 & mask)),
        Chromosome((b.0 & !mask) | (a.0 & mask)),
    )
}

/// One-point mutation: one random bit flips.
pub fn mutate(c: Chromosome, rng: &mut impl Rng) -> Chromosome {
    mutate_within(c, Chromosome(FULL), rng)
}

/// One-point mutation inside `universe`: one random bit of it flips.
pub fn mutate_within(c: Chromosome, universe: Chromosome, rng: &mut impl Rng) -> Chromosome {
    Chromosome(c.0 ^ random_bit(universe, rng))
}

/// The mask of a random operator of `universe` (not empty). Draws `0..len` and takes that
/// set bit, so that with all 19 operators the draw and its outcome are those of a plain
/// `1 << random_range(0..19)`.
fn random_bit(universe: Chromosome, rng: &mut impl Rng) -> u32 {
    let n = rng.random_range(0..universe.len());
    let mut rest = universe.0;
    for _ in 0..n {
        rest &= rest - 1;
    }
    rest & rest.wrapping_neg()
}

/// Forces the always-on operators on, and switches a random operator on in an empty
/// chromosome.
pub fn repair(c: Chromosome, always: Chromosome, rng: &mut impl Rng) -> Chromosome {
    repair_within(c, always, Chromosome(FULL), rng)
}

/// [`repair`] inside `universe` (not empty): operators outside it are switched off, the
/// always-on ones inside it on, and an empty chromosome gets a random operator of it.
pub fn repair_within(
    c: Chromosome,
    always: Chromosome,
    universe: Chromosome,
    rng: &mut impl Rng,
) -> Chromosome {
    let c = Chromosome((c.0 | always.0) & universe.0 & FULL);
    if c.is_empty() {
        Chromosome(random_bit(universe, rng))
    } else {
        c
    }
}

fn tournament(pop: &[Scored], size: usize, rng: &mut impl Rng) -> Chromosome {
    let mut best = pop[rng.random_range(0..pop.len())];
    for _ in 1..size {
        let c = pop[rng.random_range(0..pop.len())];
        if better(&c, &best) {
            best = c;
        }
    }
    best.chromosome
}

fn better(a: &Scored, b: &Scored) -> bool {
    a.fitness
        .total_cmp(&b.fitness)
        .then(b.chromosome.len().cmp(&a.chromosome.len()))
        .then(b.chromosome.0.cmp(&a.chromosome.0))
        .is_gt()
}

/// Runs the genetic algorithm. `fitness(ops, seed)` scores one operator set; `progress` is
/// called after each generation with (generation, best so far).
pub fn search(
    params: &GaParams,
    seed: u64,
    fitness: &(dyn Fn(&[Op], u64) -> f64 + Sync),
    progress: &mut dyn FnMut(usize, &Scored),
) -> Result<OpSearch, EfsError> {
    params.check()?;
    let always = Chromosome::from_ops(&params.always);
    let universe = Chromosome::from_ops(&params.universe);
    let mut rng = job_rng(seed, 0x6a09_e667);
    let mut memo: BTreeMap<Chromosome, f64> = BTreeMap::new();
    let mut evaluated = Vec::new();
    let mut score_all = |cs: &[Chromosome], memo: &mut BTreeMap<Chromosome, f64>| -> Vec<Scored> {
        let mut fresh: Vec<Chromosome> = cs
            .iter()
            .copied()
            .filter(|c| !memo.contains_key(c))
            .collect();
        fresh.sort();
        fresh.dedup();
        let scores: Vec<f64> = fresh
            .par_iter()
            .map(|c| {
                let f = fitness(
                    &c.ops(),
                    splitmix(seed ^ u64::from(c.0).wrapping_mul(0x2545_f491_4f6c_dd1d)),
                );
                if f.is_nan() { f64::NEG_INFINITY } else { f }
            })
            .collect();
        for (c, f) in fresh.into_iter().zip(scores) {
            memo.insert(c, f);
            evaluated.push(Scored {
                chromosome: c,
                fitness: f,
            });
        }
        cs.iter()
            .map(|&c| Scored {
                chromosome: c,
                fitness: memo[&c],
            })
            .collect()
    };
    let initial: Vec<Chromosome> = (0..params.population)
        .map(|_| {
            let drawn = Chromosome(rng.random::<u32>() & FULL);
            repair_within(drawn, always, universe, &mut rng)
        })
        .collect();
    let mut pop = score_all(&initial, &mut memo);
    let best_of = |pop: &[Scored]| {
        pop.iter()
            .copied()
            .reduce(|a, b| if better(&b, &a) { b } else { a })
            .expect("non-empty population")
    };
    let mut best_per_generation = vec![best_of(&pop).fitness];
    progress(0, &best_of(&pop));
    for g in 1..=params.generations {
        let mut children = Vec::with_capacity(params.population);
        while children.len() < params.population {
            let p1 = tournament(&pop, params.tournament, &mut rng);
            let p2 = tournament(&pop, params.tournament, &mut rng);
            let (mut c1, mut c2) = if rng.random_bool(params.crossover_rate) {
                crossover(p1, p2, &mut rng)
            } else {
                (p1, p2)
            };
            for c in [&mut c1, &mut c2] {
                if rng.random_bool(params.mutation_rate) {
                    *c = mutate_within(*c, universe, &mut rng);
                }
                *c = repair_within(*c, always, universe, &mut rng);
            }
            children.push(c1);
            if children.len() < params.population {
                children.push(c2);
            }
        }
        let scored = score_all(&children, &mut memo);
        // (μ + λ): the best distinct chromosomes of parents and children survive.
        let mut all: Vec<Scored> = pop.into_iter().chain(scored).collect();
        all.sort_by(|a, b| {
            if better(a, b) {
                std::cmp::Ordering::Less
            } else if better(b, a) {
                std::cmp::Ordering::Greater
            } else {
                std::cmp::Ordering::Equal
            }
        });
        all.dedup_by_key(|s| s.chromosome);
        all.truncate(params.population);
        pop = all;
        best_per_generation.push(best_of(&pop).fitness);
        progress(g, &best_of(&pop));
    }
    let best = evaluated
        .iter()
        .copied()
        .reduce(|a, b| if better(&b, &a) { b } else { a })
        .expect("scored");
    Ok(OpSearch {
        best,
        evaluated,
        best_per_generation,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn crossover_swaps_a_segment() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200 {
            let (a, b) = (Chromosome(0), Chromosome(FULL));
            let (c, d) = crossover(a, b, &mut rng);
            // The children are complements, and the ones form one contiguous run.
            assert_eq!(c.0 ^ d.0, FULL);
            let ones = c.0;
            if ones != 0 {
                let shifted = ones >> ones.trailing_zeros();
                assert_eq!(shifted & (shifted + 1), 0, "{:019b} is not one run", ones);
            }
            assert_eq!(c.0 & !FULL, 0);
        }
    }

    #[test]
    fn mutation_flips_exactly_one_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for m in [0, FULL, 0b1010_1010] {
            let c = mutate(Chromosome(m), &mut rng);
            assert_eq!((c.0 ^ m).count_ones(), 1);
            assert_eq!(c.0 & !FULL, 0);
        }
    }

    #[test]
    fn repair_never_leaves_an_empty_set() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..50 {
            let c = repair(Chromosome(0), Chromosome(0), &mut rng);
            assert_eq!(c.len(), 1);
        }
        let always = Chromosome::from_ops(&[Op::Add, Op::Sub]);
        assert_eq!(repair(Chromosome(0), always, &mut rng), always);
        assert_eq!(
            Chromosome::from_ops(&[Op::Sin, Op::Add]).ops(),
            [Op::Add, Op::Sin]
        );
        assert_eq!(
            Chromosome::from_ops(&[Op::Add, Op::Abs]).bits(),
            "1000000000000000001"
        );
    }

    #[test]
    fn finds_the_best_set_and_is_deterministic() {
        // Fitness rewards sin and cos, penalises every other operator.
        let target = Chromosome::from_ops(&[Op::Add, Op::Sub, Op::Mul, Op::Div, Op::Sin, Op::Cos]);
        let fitness = |ops: &[Op], _seed: u64| {
            let c = Chromosome::from_ops(ops);
            -f64::from((c.0 ^ target.0).count_ones())
        };
        let params = GaParams {
            population: 12,
            generations: 30,
            ..GaParams::default()
        };
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| search(&params, 42, &fitness, &mut |_, _| {}).unwrap())
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(
            a.best.chromosome,
            target,
            "found {}",
            a.best.chromosome.bits()
        );
        assert_eq!(a.evaluated, b.evaluated, "independent of the thread count");
        // Memoised: no chromosome scored twice.
        let mut seen: Vec<_> = a.evaluated.iter().map(|s| s.chromosome).collect();
        seen.sort();
        seen.dedup();
        assert_eq!(seen.len(), a.evaluated.len());
        assert!(
            a.best_per_generation.windows(2).all(|w| w[1] >= w[0]),
            "elitist"
        );
    }

    #[test]
    fn a_universe_confines_every_chromosome() {
        let universe = [
            Op::Add,
            Op::Sub,
            Op::Mul,
            Op::Max,
            Op::Min,
            Op::Neg,
            Op::Abs,
        ];
        let inside = Chromosome::from_ops(&universe);
        let params = GaParams {
            population: 6,
            generations: 8,
            universe: universe.to_vec(),
            ..GaParams::default()
        };
        // Fitness rewards the banned operators: the search must still never switch one on.
        let r = search(
            &params,
            9,
            &|ops: &[Op], _| {
                assert!(!ops.is_empty());
                assert!(ops.iter().all(|op| universe.contains(op)), "{ops:?}");
                ops.iter().filter(|op| !universe.contains(op)).count() as f64 - ops.len() as f64
            },
            &mut |_, _| {},
        )
        .unwrap();
        for s in &r.evaluated {
            assert_eq!(s.chromosome.0 & !inside.0, 0, "{}", s.chromosome.bits());
            // `div` is always on by default, but outside the universe it stays off; add, sub
            // and mul are always on.
            assert_eq!(
                s.chromosome.0 & Chromosome::from_ops(&[Op::Add, Op::Sub, Op::Mul]).0,
                Chromosome::from_ops(&[Op::Add, Op::Sub, Op::Mul]).0
            );
        }
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let one = Chromosome::from_ops(&[Op::Cos]);
        for _ in 0..50 {
            assert_eq!(
                repair_within(Chromosome(0), Chromosome(0), one, &mut rng),
                one
            );
            let m = mutate_within(Chromosome(0), inside, &mut rng);
            assert_eq!(m.len(), 1);
            assert_eq!(m.0 & !inside.0, 0);
        }
        let empty = GaParams {
            universe: vec![],
            ..GaParams::default()
        };
        assert!(empty.check().is_err());
    }

    #[test]
    fn the_full_universe_draws_as_the_unrestricted_search() {
        // With all 19 operators, mutation and repair consume the same draws and give the
        // same bits as a plain `1 << random_range(0..19)`: outputs stay as they were.
        for seed in 0..200 {
            let mut a = ChaCha8Rng::seed_from_u64(seed);
            let mut b = a.clone();
            let c = Chromosome((seed as u32).wrapping_mul(2_654_435_761) & FULL);
            assert_eq!(
                mutate_within(c, Chromosome(FULL), &mut a),
                Chromosome(c.0 ^ (1 << b.random_range(0..N_OPS)))
            );
            assert_eq!(
                repair_within(Chromosome(0), Chromosome(0), Chromosome(FULL), &mut a),
                Chromosome(1 << b.random_range(0..N_OPS))
            );
            assert_eq!(a.random::<u64>(), b.random::<u64>());
        }
    }

    #[test]
    fn empty_always_set_is_repaired() {
        let params = GaParams {
            always: vec![],
            population: 4,
            generations: 3,
            ..GaParams::default()
        };
        let r = search(
            &params,
            1,
            &|ops: &[Op], _| {
                assert!(!ops.is_empty());
                -(ops.len() as f64)
            },
            &mut |_, _| {},
        )
        .unwrap();
        let top = r
            .evaluated
            .iter()
            .map(|s| s.fitness)
            .fold(f64::MIN, f64::max);
        assert_eq!(r.best.fitness, top);
        assert!(r.evaluated.iter().all(|s| !s.chromosome.is_empty()));
    }
}
