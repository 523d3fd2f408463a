//! CMA-ES, the covariance matrix adaptation evolution strategy (Hansen & Ostermeier 2001;
//! the parameter settings and update order of Hansen's tutorial, arXiv:1604.00772, and of
//! his reference `purecma.py`), for minimising a function of a few dozen to a few hundred
//! real parameters without derivatives.
//!
//! Deterministic: the candidates of a generation are drawn one after the other from one
//! ChaCha8 stream of the seed, then evaluated in parallel and collected in order, and ties
//! between equal values go to the earlier candidate, so the result does not depend on the
//! thread count. The covariance matrix is decomposed by cyclic Jacobi rotations (in a fixed
//! order, with no parallelism), not by a library whose blocking could depend on the
//! machine.

use rand::{Rng as _, SeedableRng as _};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Settings of one minimisation.
#[derive(Debug, Clone, PartialEq)]
pub struct CmaesParams {
    /// The overall initial step size σ₀; coordinate i starts with standard deviation
    /// `sigma0 · scales[i]`.
    pub sigma0: f64,
    /// Candidates per generation (λ); `None`: the default 4 + ⌊3 ln n⌋.
    pub population: Option<usize>,
    /// Stop after this many function evaluations (whole generations; at least one).
    pub max_evaluations: usize,
    /// Stop when the best value of a generation is at most this.
    pub target: f64,
    /// Stop when σ times the largest standard deviation falls below this.
    pub tol_x: f64,
    /// The seed of the sampling stream.
    pub seed: u64,
    /// Stop after a generation whose candidates all have the same value ([`Stop::Flat`]).
    pub stop_flat: bool,
}

impl Default for CmaesParams {
    fn default() -> Self {
        CmaesParams {
            sigma0: 1.0,
            population: None,
            max_evaluations: 10_000,
            target: f64::NEG_INFINITY,
            tol_x: 1e-12,
            seed: 0,
            stop_flat: false,
        }
    }
}

/// Why a minimisation stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// The evaluation budget is spent.
    Evaluations,
    /// A value at or below [`CmaesParams::target`] was found.
    Target,
    /// The search distribution collapsed below [`CmaesParams::tol_x`].
    TolX,
    /// The caller's `go_on` callback said stop.
    Caller,
    /// A generation's candidates all had the same value ([`CmaesParams::stop_flat`]): the
    /// objective is flat where the search stands, so the ranking that drives CMA-ES carries
    /// no information. pycma's `tolflatfitness` stops on flat generations in the same way.
    Flat,
}

/// The outcome of [`minimize`].
#[derive(Debug, Clone, PartialEq)]
pub struct CmaesResult {
    /// The best point evaluated (the first of the lowest value).
    pub best: Vec<f64>,
    /// Its value.
    pub best_value: f64,
    /// The distribution mean at the end.
    pub mean: Vec<f64>,
    /// Function evaluations made (candidates, raced or not).
    pub evaluations: usize,
    /// Case evaluations made: one per candidate for [`minimize`]; for [`minimize_raced`]
    /// the cases (episodes) actually run, at most `evaluations · race.cases`.
    pub cases: u64,
    /// Generations run.
    pub generations: usize,
    /// The best value of each generation.
    pub history: Vec<f64>,
    /// Why it stopped.
    pub stop: Stop,
}

/// A standard normal draw (Box–Muller on two uniforms in (0, 1]), so the stream needs
/// nothing beyond `rand`'s uniform floats.
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Eigen-decomposition of the symmetric `n × n` matrix `a` (row-major) by cyclic Jacobi
/// rotations: returns the eigenvalues and the eigenvectors as the columns of a row-major
/// matrix, so that `a = V diag(λ) Vᵀ`.
pub fn symmetric_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    assert_eq!(a.len(), n * n, "symmetric_eigen: matrix size");
    let mut a = a.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|p| (p + 1..n).map(move |q| (p, q)))
            .map(|(p, q)| a[p * n + q] * a[p * n + q])
            .sum();
        let scale: f64 = (0..n).map(|i| a[i * n + i] * a[i * n + i]).sum();
        if off <= 1e-30 * scale || off == 0.0 {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                // The rotation that zeroes a[p][q] (Golub & Van Loan, Algorithm 8.4.1).
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let akp = a[k * n + p];
                    let akq = a[k * n + q];
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let apk = a[p * n + k];
                    let aqk = a[q * n + k];
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let vkp = v[k * n + p];
                    let vkq = v[k * n + q];
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| a[i * n + i]).collect(), v)
}

/// The default population (λ) in `n` dimensions: 4 + ⌊3 ln n⌋.
pub fn default_population(n: usize) -> usize {
    4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
}

/// The strategy parameters that depend only on the dimension and the population.
struct Strategy {
    lambda: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
}

impl Strategy {
    fn new(n: usize, population: Option<usize>) -> Strategy {
        let nf = n as f64;
        let lambda = population
            .unwrap_or(4 + (3.0 * nf.ln()).floor() as usize)
            .max(2);
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| (mu as f64 + 0.5).ln() - ((i + 1) as f64).ln())
            .collect();
        let total: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / total).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Strategy {
            lambda,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
        }
    }
}

/// Minimises `f` from `x0`, coordinate i with initial standard deviation
/// `params.sigma0 · scales[i]`. After each generation `go_on(generation, best so far)` may
/// stop the run (e.g. on a time budget). Values that are NaN count as +∞.
pub fn minimize(
    f: &(dyn Fn(&[f64]) -> f64 + Sync),
    x0: &[f64],
    scales: &[f64],
    params: &CmaesParams,
    go_on: &mut dyn FnMut(usize, f64) -> bool,
) -> CmaesResult {
    let mut evaluate = |xs: &[Vec<f64>], _mu: usize| -> (Vec<f64>, u64) {
        let values = xs
            .par_iter()
            .map(|x| {
                let v = f(x);
                if v.is_nan() { f64::INFINITY } else { v }
            })
            .collect();
        (values, xs.len() as u64)
    };
    run(&mut evaluate, x0, scales, params, go_on)
}

/// How [`minimize_raced`] races a generation: the objective is a mean over `cases` cases
/// (episodes, all candidates on the same ones), measured on a prefix that starts at
/// `first` cases and doubles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Race {
    /// The cases a candidate that is never dropped is measured on.
    pub cases: usize,
    /// The first prefix.
    pub first: usize,
    /// The paired t statistic beyond which a candidate is dropped ([`minimize_raced`]).
    pub z: f64,
}

impl Race {
    /// The race the pipeline runs on `cases` episodes: a first prefix of a tenth of them
    /// (at least 10) and a one-sided bound of 3 standard errors (a candidate as good as the
    /// cut is dropped at one prefix with probability about 0.13 % if its differences are
    /// normal).
    pub fn on(cases: usize) -> Race {
        Race {
            cases,
            first: cases.div_ceil(10).max(10).min(cases),
            z: 3.0,
        }
    }

    /// The prefix after `done` cases.
    fn next(&self, done: usize) -> usize {
        if done == 0 {
            self.first.clamp(1, self.cases)
        } else {
            (done * 2).min(self.cases)
        }
    }
}

/// A raced objective ([`minimize_raced`]): a candidate's value is the mean of its per-case
/// values. Each candidate is prepared once per generation (say, a policy built and
/// validated from its parameters) and then measured on the ranges of cases its race asks for.
pub trait CaseObjective: Sync {
    /// A candidate made ready to be measured.
    type Candidate: Send + Sync;
    /// Makes the candidate `x` ready.
    fn prepare(&self, x: &[f64]) -> Self::Candidate;
    /// One value per case of `cases`, in order.
    fn values(&self, candidate: &Self::Candidate, cases: std::ops::Range<usize>) -> Vec<f64>;
}

/// A [`CaseObjective`] that needs no preparation: `f(x, cases)`.
pub struct PerCase<F>(pub F);

impl<F> CaseObjective for PerCase<F>
where
    F: Fn(&[f64], std::ops::Range<usize>) -> Vec<f64> + Sync,
{
    type Candidate = Vec<f64>;
    fn prepare(&self, x: &[f64]) -> Vec<f64> {
        x.to_vec()
    }
    fn values(&self, x: &Vec<f64>, cases: std::ops::Range<usize>) -> Vec<f64> {
        (self.0)(x, cases)
    }
}

/// [`minimize`] of the mean of `f`'s per-case values over `race.cases` cases, with each
/// generation raced: every candidate is measured on the first prefix of the cases, then
/// the prefix doubles and only the candidates still in the race are measured further.
///
/// **The rule.** After each prefix of n cases, the candidates are ranked by their mean so
/// far and the μ-th (the last one recombination uses, the *cut*) is taken as the
/// yardstick. A candidate ranked below it leaves the race when its per-case differences
/// from the cut, dᵢ = vᵢ − v_cut over the n cases (paired: the same episodes), have a mean
/// above `race.z` standard errors: d̄ > z · s_d / √n (s_d the sample standard deviation;
/// any d̄ > 0 when s_d = 0). The μ best are never dropped, so at least μ candidates run
/// all the cases and get the same value as [`minimize`] would give them (the per-case
/// values summed in case order); dropped candidates rank after them, and CMA-ES uses only
/// the μ best, so a generation's update is [`minimize`]'s whenever no dropped candidate
/// would have reached the μ best on all the cases. Deterministic and independent of the
/// thread count: candidates are measured in parallel but collected in order.
///
/// [`CmaesResult::cases`] counts the case evaluations made.
pub fn minimize_raced<O: CaseObjective>(
    f: &O,
    race: &Race,
    x0: &[f64],
    scales: &[f64],
    params: &CmaesParams,
    go_on: &mut dyn FnMut(usize, f64) -> bool,
) -> CmaesResult {
    assert!(race.cases > 0, "a race needs at least one case");
    let mut evaluate = |xs: &[Vec<f64>], mu: usize| race_generation(f, race, xs, mu);
    run(&mut evaluate, x0, scales, params, go_on)
}

/// Whether a candidate with per-case values `v` is behind the cut's `cut` beyond `z`
/// standard errors of the paired mean difference.
fn behind(v: &[f64], cut: &[f64], z: f64) -> bool {
    let n = v.len() as f64;
    let d: Vec<f64> = v.iter().zip(cut).map(|(a, b)| a - b).collect();
    let mean = d.iter().sum::<f64>() / n;
    if mean.is_nan() || mean <= 0.0 {
        return false;
    }
    if mean == f64::INFINITY {
        return true;
    }
    let var = if d.len() > 1 {
        d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0)
    } else {
        0.0
    };
    // s_d = 0: every difference is the same positive number.
    var == 0.0 || mean > z * (var / n).sqrt()
}

/// One raced generation: the candidates' values (+∞ for those dropped) and the cases run.
fn race_generation<O: CaseObjective>(
    f: &O,
    race: &Race,
    xs: &[Vec<f64>],
    mu: usize,
) -> (Vec<f64>, u64) {
    let candidates: Vec<O::Candidate> = xs.par_iter().map(|x| f.prepare(x)).collect();
    let clean = |v: f64| if v.is_nan() { f64::INFINITY } else { v };
    let mut per: Vec<Vec<f64>> = vec![Vec::with_capacity(race.cases); xs.len()];
    let mut alive = vec![true; xs.len()];
    let (mut done, mut cases) = (0usize, 0u64);
    while done < race.cases {
        let next = race.next(done);
        let running: Vec<usize> = (0..xs.len()).filter(|&i| alive[i]).collect();
        let parts: Vec<Vec<f64>> = running
            .par_iter()
            .map(|&i| f.values(&candidates[i], done..next))
            .collect();
        for (&i, part) in running.iter().zip(parts) {
            assert_eq!(part.len(), next - done, "one value per case");
            per[i].extend(part.into_iter().map(clean));
        }
        cases += (running.len() * (next - done)) as u64;
        done = next;
        if done >= race.cases || running.len() <= mu {
            continue;
        }
        let mean = |i: usize| per[i].iter().sum::<f64>() / done as f64;
        let mut order = running;
        order.sort_by(|&i, &j| mean(i).total_cmp(&mean(j)).then(i.cmp(&j)));
        let cut = order[mu.max(1) - 1];
        for &i in &order[mu.max(1)..] {
            if behind(&per[i], &per[cut], race.z) {
                alive[i] = false;
            }
        }
    }
    let values = per
        .iter()
        .zip(&alive)
        .map(|(v, &a)| {
            if a {
                clean(v.iter().sum::<f64>() / v.len() as f64)
            } else {
                f64::INFINITY
            }
        })
        .collect();
    (values, cases)
}

/// How [`run`] measures a generation: `evaluate(candidates, μ)` returns their values and
/// the case evaluations it made.
type Generation<'a> = &'a mut dyn FnMut(&[Vec<f64>], usize) -> (Vec<f64>, u64);

/// The CMA-ES loop, a generation's candidates measured by `evaluate`.
fn run(
    evaluate: Generation<'_>,
    x0: &[f64],
    scales: &[f64],
    params: &CmaesParams,
    go_on: &mut dyn FnMut(usize, f64) -> bool,
) -> CmaesResult {
    let n = x0.len();
    assert_eq!(scales.len(), n, "one scale per coordinate");
    assert!(n > 0, "at least one coordinate");
    let st = Strategy::new(n, params.population);
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let mut mean = x0.to_vec();
    let mut sigma = params.sigma0;
    // C = B diag(D²) Bᵀ, starting diagonal.
    let mut c: Vec<f64> = vec![0.0; n * n];
    for i in 0..n {
        c[i * n + i] = scales[i] * scales[i];
    }
    let mut b: Vec<f64> = vec![0.0; n * n];
    for i in 0..n {
        b[i * n + i] = 1.0;
    }
    let mut d: Vec<f64> = scales.to_vec();
    let mut p_sigma = vec![0.0; n];
    let mut p_c = vec![0.0; n];
    let mut best = x0.to_vec();
    let mut best_value = f64::INFINITY;
    let mut evaluations = 0;
    let mut cases = 0u64;
    let mut history = Vec::new();
    let mut eigen_at = 0usize;
    let mut generation = 0usize;
    let stop = loop {
        // Sample: z ~ N(0, I), y = B (D ∘ z), x = m + σ y.
        let ys: Vec<Vec<f64>> = (0..st.lambda)
            .map(|_| {
                let z: Vec<f64> = (0..n).map(|_| normal(&mut rng)).collect();
                (0..n)
                    .map(|i| (0..n).map(|j| b[i * n + j] * d[j] * z[j]).sum())
                    .collect()
            })
            .collect();
        let xs: Vec<Vec<f64>> = ys
            .iter()
            .map(|y| mean.iter().zip(y).map(|(m, y)| m + sigma * y).collect())
            .collect();
        let (values, ran) = evaluate(&xs, st.weights.len());
        cases += ran;
        evaluations += st.lambda;
        let mut order: Vec<usize> = (0..st.lambda).collect();
        order.sort_by(|&i, &j| values[i].total_cmp(&values[j]).then(i.cmp(&j)));
        let gen_best = values[order[0]];
        // Bit equality: raced-out candidates are +∞, so a flat generation ran every case.
        let flat = values.iter().all(|v| v.to_bits() == gen_best.to_bits());
        history.push(gen_best);
        if gen_best < best_value {
            best_value = gen_best;
            best = xs[order[0]].clone();
        }
        // Recombination: the weighted mean of the best μ steps.
        let y_w: Vec<f64> = (0..n)
            .map(|i| {
                st.weights
                    .iter()
                    .zip(&order)
                    .map(|(w, &k)| w * ys[k][i])
                    .sum()
            })
            .collect();
        for i in 0..n {
            mean[i] += sigma * y_w[i];
        }
        // Step-size path: p_σ ← (1 − c_σ) p_σ + √(c_σ(2 − c_σ)μ_eff) C^(−1/2) y_w, with
        // C^(−1/2) = B D⁻¹ Bᵀ.
        let bt_y: Vec<f64> = (0..n)
            .map(|j| (0..n).map(|i| b[i * n + j] * y_w[i]).sum::<f64>() / d[j])
            .collect();
        let k_sigma = (st.c_sigma * (2.0 - st.c_sigma) * st.mu_eff).sqrt();
        for i in 0..n {
            let inv: f64 = (0..n).map(|j| b[i * n + j] * bt_y[j]).sum();
            p_sigma[i] = (1.0 - st.c_sigma) * p_sigma[i] + k_sigma * inv;
        }
        let ps_norm = p_sigma.iter().map(|v| v * v).sum::<f64>().sqrt();
        generation += 1;
        let decay = 1.0 - (1.0 - st.c_sigma).powi(2 * generation as i32);
        let h_sigma = ps_norm / decay.sqrt() / st.chi_n < 1.4 + 2.0 / (n as f64 + 1.0);
        let h = if h_sigma { 1.0 } else { 0.0 };
        let k_c = (st.c_c * (2.0 - st.c_c) * st.mu_eff).sqrt();
        for i in 0..n {
            p_c[i] = (1.0 - st.c_c) * p_c[i] + h * k_c * y_w[i];
        }
        // Covariance: rank-one (p_c) and rank-μ (the selected steps) updates.
        let keep = 1.0 - st.c_1 - st.c_mu + (1.0 - h) * st.c_1 * st.c_c * (2.0 - st.c_c);
        for i in 0..n {
            for j in 0..=i {
                let rank_mu: f64 = st
                    .weights
                    .iter()
                    .zip(&order)
                    .map(|(w, &k)| w * ys[k][i] * ys[k][j])
                    .sum();
                let v = keep * c[i * n + j] + st.c_1 * p_c[i] * p_c[j] + st.c_mu * rank_mu;
                c[i * n + j] = v;
                c[j * n + i] = v;
            }
        }
        sigma *= ((st.c_sigma / st.d_sigma) * (ps_norm / st.chi_n - 1.0)).exp();
        // Decompose C again every so often (the tutorial's lazy update keeps the cost at
        // O(n²) per evaluation).
        let gap = (st.lambda as f64 / ((st.c_1 + st.c_mu) * n as f64 * 10.0)).max(1.0) as usize;
        if generation - eigen_at >= gap {
            eigen_at = generation;
            let (values, vectors) = symmetric_eigen(&c, n);
            d = values.iter().map(|&l| l.max(1e-300).sqrt()).collect();
            b = vectors;
        }
        if best_value <= params.target {
            break Stop::Target;
        }
        if params.stop_flat && flat {
            break Stop::Flat;
        }
        if evaluations + st.lambda > params.max_evaluations.max(st.lambda) {
            break Stop::Evaluations;
        }
        let spread = d.iter().copied().fold(0.0, f64::max) * sigma;
        if spread < params.tol_x {
            break Stop::TolX;
        }
        if !go_on(generation, best_value) {
            break Stop::Caller;
        }
    };
    CmaesResult {
        best,
        best_value,
        mean,
        evaluations,
        cases,
        generations: generation,
        history,
        stop,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum()
    }

    /// Hansen's ellipsoid: condition number 10⁶.
    fn ellipsoid(x: &[f64]) -> f64 {
        let n = x.len() as f64;
        x.iter()
            .enumerate()
            .map(|(i, v)| 1e6f64.powf(i as f64 / (n - 1.0)) * v * v)
            .sum()
    }

    fn rosenbrock(x: &[f64]) -> f64 {
        x.windows(2)
            .map(|w| 100.0 * (w[0] * w[0] - w[1]).powi(2) + (w[0] - 1.0).powi(2))
            .sum()
    }

    fn run(f: fn(&[f64]) -> f64, n: usize, x0: f64, sigma0: f64, seed: u64) -> CmaesResult {
        let params = CmaesParams {
            sigma0,
            max_evaluations: 100_000,
            target: 1e-10,
            seed,
            ..CmaesParams::default()
        };
        minimize(&f, &vec![x0; n], &vec![1.0; n], &params, &mut |_, _| true)
    }

    #[test]
    fn eigen_decomposition_reconstructs_the_matrix() {
        let n = 5;
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = 1.0 / (1.0 + i as f64 + j as f64) + if i == j { 2.0 } else { 0.0 };
            }
        }
        let (l, v) = symmetric_eigen(&a, n);
        for i in 0..n {
            for j in 0..n {
                let r: f64 = (0..n).map(|k| v[i * n + k] * l[k] * v[j * n + k]).sum();
                assert!((r - a[i * n + j]).abs() < 1e-13, "{i} {j}: {r}");
                let o: f64 = (0..n).map(|k| v[k * n + i] * v[k * n + j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((o - want).abs() < 1e-13, "orthogonality {i} {j}: {o}");
            }
        }
        // A diagonal matrix is its own decomposition.
        let (l, _) = symmetric_eigen(&[3.0, 0.0, 0.0, 7.0], 2);
        assert_eq!(l, [3.0, 7.0]);
    }

    // Convergence on the standard test functions in 10 dimensions, default population
    // (λ = 10), σ₀ = 0.5, to 1e-10. Measured over 20 seeds: the sphere in 1 460–1 870
    // evaluations, the ellipsoid (condition 10⁶) in 5 530–6 310, Rosenbrock in 5 620–7 920
    // with one run (seed 0) caught in its known local minimum near (−1, 1, …, 1), value
    // ≈ 3.99. That is in line with the counts reported for the default CMA-ES (Hansen's
    // tutorial, arXiv:1604.00772; Hansen & Ostermeier 2001). The bounds allow about 30 %
    // more; a slower or less reliable implementation fails them.
    #[test]
    fn converges_on_the_sphere_ellipsoid_and_rosenbrock_at_the_published_speed() {
        let mut rosenbrock_solved = 0;
        for seed in 0..10 {
            let s = run(sphere, 10, 1.0, 0.5, seed);
            assert_eq!(s.stop, Stop::Target, "sphere seed {seed}: {s:?}");
            assert!(
                s.evaluations <= 2_400,
                "sphere seed {seed}: {}",
                s.evaluations
            );
            let e = run(ellipsoid, 10, 1.0, 0.5, seed);
            assert_eq!(e.stop, Stop::Target, "ellipsoid seed {seed}");
            assert!(
                e.evaluations <= 8_200,
                "ellipsoid seed {seed}: {}",
                e.evaluations
            );
            let r = run(rosenbrock, 10, 0.0, 0.5, seed);
            if r.stop == Stop::Target {
                rosenbrock_solved += 1;
                assert!(
                    r.evaluations <= 10_300,
                    "rosenbrock seed {seed}: {}",
                    r.evaluations
                );
                assert!(
                    r.best.iter().all(|&x| (x - 1.0).abs() < 1e-4),
                    "{:?}",
                    r.best
                );
            } else {
                // The local minimum, not a stall elsewhere.
                assert!(
                    (r.best_value - 3.986_6).abs() < 1e-3,
                    "seed {seed}: {}",
                    r.best_value
                );
                assert!((r.best[0] + 1.0).abs() < 0.05, "seed {seed}: {:?}", r.best);
            }
        }
        assert!(rosenbrock_solved >= 8, "{rosenbrock_solved} of 10");
    }

    #[test]
    fn the_same_seed_gives_the_same_run_on_any_thread_count() {
        let go = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| run(rosenbrock, 6, 0.0, 0.5, 3))
        };
        let one = go(1);
        assert_eq!(one, go(2));
        assert_eq!(one, go(4));
        assert_ne!(one.history, run(rosenbrock, 6, 0.0, 0.5, 4).history);
    }

    /// Per-case values of the sphere with noise that depends on the case only (common
    /// random numbers): every difference between two candidates is the same on every case.
    fn shifted_sphere(x: &[f64], cases: std::ops::Range<usize>) -> Vec<f64> {
        cases
            .map(|k| sphere(x) + ((k * 7919) % 13) as f64)
            .collect()
    }

    fn raced<F>(f: F, race: &Race, seed: u64, evaluations: usize) -> CmaesResult
    where
        F: Fn(&[f64], std::ops::Range<usize>) -> Vec<f64> + Sync,
    {
        let params = CmaesParams {
            sigma0: 0.5,
            max_evaluations: evaluations,
            seed,
            ..CmaesParams::default()
        };
        minimize_raced(
            &PerCase(f),
            race,
            &[1.0; 6],
            &[1.0; 6],
            &params,
            &mut |_, _| true,
        )
    }

    #[test]
    fn a_race_with_separable_candidates_is_the_unraced_run_on_fewer_cases() {
        let race = Race::on(100);
        assert_eq!((race.first, race.z), (10, 3.0));
        let r = raced(shifted_sphere, &race, 5, 600);
        // The same run unraced: each candidate's mean over all 100 cases.
        let mean = |x: &[f64]| {
            let v = shifted_sphere(x, 0..100);
            v.iter().sum::<f64>() / 100.0
        };
        let params = CmaesParams {
            sigma0: 0.5,
            max_evaluations: 600,
            seed: 5,
            ..CmaesParams::default()
        };
        let plain = minimize(&mean, &[1.0; 6], &[1.0; 6], &params, &mut |_, _| true);
        assert_eq!(r.best, plain.best);
        assert_eq!(r.mean, plain.mean);
        assert_eq!(r.history, plain.history);
        assert_eq!(
            (r.evaluations, r.generations),
            (plain.evaluations, plain.generations)
        );
        // λ = 9, μ = 4: every generation the 5 candidates behind the cut leave after the
        // first 10 cases (their differences are constant and positive, or they tie).
        assert_eq!(plain.cases, plain.evaluations as u64);
        let generations = r.generations as u64;
        assert_eq!(r.cases, generations * (4 * 100 + 5 * 10));
    }

    #[test]
    fn noisy_races_converge_and_do_not_depend_on_the_thread_count() {
        // Noise of spread 0.3 per case, different for every candidate and case.
        let noisy = |x: &[f64], cases: std::ops::Range<usize>| -> Vec<f64> {
            let h = x
                .iter()
                .fold(0u64, |h, v| crate::seeds::splitmix(h ^ v.to_bits()));
            cases
                .map(|k| {
                    let u = crate::seeds::splitmix(h ^ k as u64) >> 11;
                    sphere(x) + 0.3 * (u as f64 / (1u64 << 53) as f64 - 0.5)
                })
                .collect()
        };
        let race = Race::on(200);
        let go = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| raced(noisy, &race, 2, 900))
        };
        let one = go(1);
        assert_eq!(one, go(3));
        // From sphere(1, ..., 1) = 6 down to the noise's scale.
        assert!(one.best_value < 0.5, "{}", one.best_value);
        assert!(one.cases < one.evaluations as u64 * 200, "{}", one.cases);
    }

    #[test]
    fn the_drop_rule() {
        // Mean difference 1, sample sd 1 over 4 cases: t = 2, not beyond 3.
        let cut = [0.0; 4];
        assert!(!behind(&[0.0, 2.0, 0.0, 2.0], &cut, 3.0));
        // The same over 16 cases: t = 4.
        let v: Vec<f64> = (0..16)
            .map(|i| if i % 2 == 0 { 0.0 } else { 2.0 })
            .collect();
        assert!(behind(&v, &[0.0; 16], 3.0));
        // Ahead of the cut, level with it, NaN: stays.
        assert!(!behind(&[-1.0; 4], &cut, 3.0));
        assert!(!behind(&cut, &cut, 3.0));
        assert!(!behind(&[f64::NAN; 4], &cut, 3.0));
        // Constant positive differences, or an infinite one: behind.
        assert!(behind(&[0.5; 4], &cut, 3.0));
        assert!(behind(&[f64::INFINITY, 0.0, 0.0, 0.0], &cut, 3.0));
        // The prefixes: a tenth (at least 10), then doubling, never past the cases.
        let r = Race::on(500);
        let mut at = vec![];
        let mut done = 0;
        while done < r.cases {
            done = r.next(done);
            at.push(done);
        }
        assert_eq!(at, [50, 100, 200, 400, 500]);
        assert_eq!(Race::on(4).first, 4);
    }

    #[test]
    fn budgets_and_callbacks_stop_the_run() {
        let params = CmaesParams {
            max_evaluations: 50,
            ..CmaesParams::default()
        };
        let r = minimize(&sphere, &[3.0; 4], &[1.0; 4], &params, &mut |_, _| true);
        assert_eq!(r.stop, Stop::Evaluations);
        assert!(
            r.evaluations <= 50 && r.evaluations >= 40,
            "{}",
            r.evaluations
        );
        let r = minimize(
            &sphere,
            &[3.0; 4],
            &[1.0; 4],
            &CmaesParams::default(),
            &mut |g, _| g < 3,
        );
        assert_eq!((r.stop, r.generations), (Stop::Caller, 3));
        // A plateau: every candidate of the first generation has the same value.
        let plateau = |x: &[f64]| if sphere(x) > 1.0 { 7.0 } else { sphere(x) };
        let flat = CmaesParams {
            sigma0: 0.1,
            stop_flat: true,
            ..CmaesParams::default()
        };
        let r = minimize(&plateau, &[3.0; 4], &[1.0; 4], &flat, &mut |_, _| true);
        assert_eq!((r.stop, r.generations, r.best_value), (Stop::Flat, 1, 7.0));
        // Off, the same run goes on to its budget.
        let on = CmaesParams {
            stop_flat: false,
            max_evaluations: 50,
            ..flat
        };
        let r = minimize(&plateau, &[3.0; 4], &[1.0; 4], &on, &mut |_, _| true);
        assert_eq!(r.stop, Stop::Evaluations);
        // Off the plateau, values differ and the run does not stop on flatness.
        let r = minimize(&sphere, &[3.0; 4], &[1.0; 4], &flat, &mut |_, _| true);
        assert_ne!(r.stop, Stop::Flat);
        // NaN is never chosen: the best stays finite.
        let nan_left = |x: &[f64]| if x[0] < 0.0 { f64::NAN } else { sphere(x) };
        let r = minimize(&nan_left, &[1.0; 3], &[1.0; 3], &params, &mut |_, _| true);
        assert!(r.best_value.is_finite() && r.best[0] >= 0.0);
    }
}
