//! Comparing methods: the Wilcoxon rank-sum test the paper uses to mark its Table 3 (each
//! method against EFS at 95 %), and the Wilcoxon signed-rank test for paired samples (two
//! policies' returns on the same episodes, `efs-codegen diff`).
//!
//! The statistics of EFS itself (moments, f-regression, least squares) are in
//! [`crate::efs::stats`].

/// Errors of the tests in this module.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StatsError {
    /// One of the samples is empty.
    #[error("rank-sum test: sample {0} is empty")]
    Empty(&'static str),
    /// A value is NaN (it has no rank).
    #[error("rank-sum test: sample {0} contains NaN")]
    NaN(&'static str),
    /// [`signed_rank`] was given no differences.
    #[error("signed-rank test: there are no paired differences")]
    NoPairs,
    /// A paired difference is NaN (it has no rank); the index of the first.
    #[error("signed-rank test: difference {0} is NaN")]
    NaNDifference(usize),
}

/// The outcome of [`ranksums`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RankSum {
    /// The standardised rank sum of `x`: positive when `x` tends to be larger than `y`.
    pub statistic: f64,
    /// The two-sided p-value under the normal approximation.
    pub p_value: f64,
}

/// The Wilcoxon rank-sum test of `x` against `y`, normal approximation with tie correction.
///
/// Both samples are pooled and ranked (tied values get the average of their ranks); with
/// `R₁` the rank sum of `x`, `n₁ = |x|`, `n₂ = |y|`, `n = n₁ + n₂` and `t` the size of each
/// group of tied values,
///
/// ```text
/// z = (R₁ − n₁ (n + 1) / 2) / σ,    σ² = n₁ n₂ / 12 · ((n + 1) − Σ (t³ − t) / (n (n − 1)))
/// p = 2 · (1 − Φ(|z|))
/// ```
///
/// Without ties this is `scipy.stats.ranksums(x, y)`; with ties it is the z and p-value of
/// `scipy.stats.mannwhitneyu(x, y, use_continuity=False, alternative='two-sided',
/// method='asymptotic')` (scipy's `ranksums` leaves the variance uncorrected). No continuity
/// correction.
///
/// **Every value tied** (e.g. every run of every method scores 1001 on CartPole): σ = 0 and
/// z is undefined; this returns `z = 0, p = 1` ("no evidence of a difference") rather than
/// NaN.
///
/// Infinite values are ranked like any other. Errors on an empty sample or a NaN.
pub fn ranksums(x: &[f64], y: &[f64]) -> Result<RankSum, StatsError> {
    for (name, s) in [("x", x), ("y", y)] {
        if s.is_empty() {
            return Err(StatsError::Empty(name));
        }
        if s.iter().any(|v| v.is_nan()) {
            return Err(StatsError::NaN(name));
        }
    }
    let (n1, n2) = (x.len(), y.len());
    let n = n1 + n2;
    // Pool (value, from x?) and sort by value; ties are found with `==` between neighbours
    // (so -0 and +0 are one group, as they compare equal).
    let mut pooled: Vec<(f64, bool)> = x
        .iter()
        .map(|&v| (v, true))
        .chain(y.iter().map(|&v| (v, false)))
        .collect();
    pooled.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut rank_sum_x = 0.0;
    let mut tie_term = 0.0;
    let mut i = 0;
    while i < n {
        let mut j = i + 1;
        while j < n && pooled[j].0 == pooled[i].0 {
            j += 1;
        }
        // Ranks i+1 ..= j share their average; all quantities are exact (halves of integers).
        let rank = (i + 1 + j) as f64 / 2.0;
        let in_x = pooled[i..j].iter().filter(|p| p.1).count();
        rank_sum_x += rank * in_x as f64;
        let t = (j - i) as f64;
        tie_term += t * t * t - t;
        i = j;
    }
    let (n1f, n2f, nf) = (n1 as f64, n2 as f64, n as f64);
    let numerator = rank_sum_x - n1f * (nf + 1.0) / 2.0;
    // n ≥ 2 here, so n (n − 1) > 0.
    let var = n1f * n2f / 12.0 * ((nf + 1.0) - tie_term / (nf * (nf - 1.0)));
    if var <= 0.0 {
        return Ok(RankSum {
            statistic: 0.0,
            p_value: 1.0,
        });
    }
    let z = numerator / var.sqrt();
    // 2 (1 − Φ(|z|)) = erfc(|z| / √2), accurate in the tail. libm's (musl's) erfc is within
    // an ulp; statrs 0.18's is off by about 1e-10 relative.
    let p = libm::erfc(z.abs() / std::f64::consts::SQRT_2).min(1.0);
    Ok(RankSum {
        statistic: z,
        p_value: p,
    })
}

/// How another method compares with EFS, as the paper marks its tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mark {
    /// Significantly better than EFS (`+`).
    Better,
    /// Significantly worse than EFS (`-`; the paper prints "–").
    Worse,
    /// No significant difference (`~`).
    Same,
}

impl Mark {
    /// The table symbol: `+`, `-` or `~`.
    pub fn symbol(self) -> char {
        match self {
            Mark::Better => '+',
            Mark::Worse => '-',
            Mark::Same => '~',
        }
    }
}

impl std::fmt::Display for Mark {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.symbol())
    }
}

/// Significance level of [`mark`] (95 % confidence).
pub const ALPHA: f64 = 0.05;

/// Marks `other` against `efs` (both: one score per independent run, higher is better, e.g.
/// the mean return of each run): [`Mark::Same`] unless the rank-sum test of `other` against
/// `efs` gives `p < 0.05`; then the **sign of the rank-sum statistic** decides (positive:
/// `other`'s scores rank higher, [`Mark::Better`]). The sign, not the difference of means,
/// so the direction is the one the test found significant (the two can disagree on skewed
/// samples).
pub fn mark(efs: &[f64], other: &[f64]) -> Result<Mark, StatsError> {
    let r = ranksums(other, efs)?;
    Ok(if r.p_value >= ALPHA {
        Mark::Same
    } else if r.statistic > 0.0 {
        Mark::Better
    } else {
        Mark::Worse
    })
}

/// The outcome of [`signed_rank`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignedRank {
    /// The pairs whose difference is not zero (the ones ranked).
    pub n: usize,
    /// The pairs whose difference is zero (dropped: Wilcoxon's treatment of zeros).
    pub zeros: usize,
    /// `W⁺`: the sum of the ranks of the positive differences.
    pub w_plus: f64,
    /// `W⁻`: the sum of the ranks of the negative differences (`W⁺ + W⁻ = n (n + 1) / 2`).
    pub w_minus: f64,
    /// The standardised `W⁺`, `(W⁺ − n (n + 1) / 4) / σ` with the tie-corrected σ: positive
    /// when the differences tend to be positive. Computed also when the p-value is exact; 0
    /// when `n = 0`.
    pub statistic: f64,
    /// The two-sided p-value (1 when `n = 0`).
    pub p_value: f64,
    /// Whether `p_value` comes from the exact null distribution of `W⁺` (else from the
    /// normal approximation).
    pub exact: bool,
}

/// Largest number of non-zero differences for which [`signed_rank`] computes the exact
/// p-value (when they have no ties); scipy's `wilcoxon` switches at the same size.
pub const SIGNED_RANK_EXACT_MAX: usize = 50;

/// The Wilcoxon signed-rank test of paired differences `d` (e.g. each episode's return
/// under a new policy minus its return under the old one), two-sided.
///
/// Zero differences are dropped (Wilcoxon's method; [`SignedRank::zeros`] counts them) and
/// the `n` others ranked by absolute value, tied values getting the average of their ranks
/// (ties are found with `==`, so `-0` and `+0` are both zeros). `W⁺` is the sum of the ranks
/// of the positive differences; under the null hypothesis (the differences are symmetric
/// about 0) its mean is `n (n + 1) / 4` and, with `t` the size of each group of tied absolute
/// values,
///
/// ```text
/// σ² = n (n + 1) (2n + 1) / 24 − Σ (t³ − t) / 48,    z = (W⁺ − n (n + 1) / 4) / σ
/// ```
///
/// The p-value is **exact** when `1 ≤ n ≤` [`SIGNED_RANK_EXACT_MAX`] and no absolute values
/// are tied: `2 · min(P(W⁺ ≤ w), P(W⁺ ≥ w))` (at most 1) under the distribution of the sum
/// of a random subset of `1..=n`, counted exactly. Otherwise it is the normal approximation
/// `2 · (1 − Φ(|z|))`, without continuity correction. This is
/// `scipy.stats.wilcoxon(d, zero_method='wilcox', correction=False, method=M)` with `M`
/// `'exact'` or `'asymptotic'` by the same rule (scipy's `'auto'` would instead permute
/// small samples with ties or zeros).
///
/// **Every difference zero** (a policy against itself): `n = 0`, no evidence of a
/// difference: `z = 0, p = 1`.
///
/// Infinite differences rank above every finite one. Errors on no differences or a NaN.
pub fn signed_rank(d: &[f64]) -> Result<SignedRank, StatsError> {
    if d.is_empty() {
        return Err(StatsError::NoPairs);
    }
    if let Some(i) = d.iter().position(|v| v.is_nan()) {
        return Err(StatsError::NaNDifference(i));
    }
    let mut nonzero: Vec<f64> = d.iter().copied().filter(|&v| v != 0.0).collect();
    let n = nonzero.len();
    let zeros = d.len() - n;
    if n == 0 {
        return Ok(SignedRank {
            n,
            zeros,
            w_plus: 0.0,
            w_minus: 0.0,
            statistic: 0.0,
            p_value: 1.0,
            exact: true,
        });
    }
    nonzero.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    let (mut w_plus, mut tie_term, mut ties) = (0.0, 0.0, false);
    let mut i = 0;
    while i < n {
        let mut j = i + 1;
        while j < n && nonzero[j].abs() == nonzero[i].abs() {
            j += 1;
        }
        // Ranks i+1 ..= j share their average (exact: halves of integers).
        let rank = (i + 1 + j) as f64 / 2.0;
        let positive = nonzero[i..j].iter().filter(|&&v| v > 0.0).count();
        w_plus += rank * positive as f64;
        let t = (j - i) as f64;
        tie_term += t * t * t - t;
        ties |= j - i > 1;
        i = j;
    }
    let nf = n as f64;
    let total = nf * (nf + 1.0) / 2.0;
    let var = nf * (nf + 1.0) * (2.0 * nf + 1.0) / 24.0 - tie_term / 48.0;
    // var > 0 for n ≥ 1: with every value tied it is n (n + 1)² / 16.
    let z = (w_plus - total / 2.0) / var.sqrt();
    let exact = !ties && n <= SIGNED_RANK_EXACT_MAX;
    let p_value = if exact {
        // Without ties W⁺ is an integer.
        let counts = subset_sum_counts(n);
        let w = w_plus as usize;
        let all = counts.iter().sum::<u64>() as f64;
        let below = counts[..=w].iter().sum::<u64>() as f64 / all;
        let above = counts[w..].iter().sum::<u64>() as f64 / all;
        (2.0 * below.min(above)).min(1.0)
    } else {
        // 2 (1 − Φ(|z|)) = erfc(|z| / √2), accurate in the tail (see `ranksums`).
        libm::erfc(z.abs() / std::f64::consts::SQRT_2).min(1.0)
    };
    Ok(SignedRank {
        n,
        zeros,
        w_plus,
        w_minus: total - w_plus,
        statistic: z,
        p_value,
        exact,
    })
}

/// `counts[s]`: how many subsets of `{1, ..., n}` sum to `s` (`s` in `0..=n (n + 1) / 2`);
/// they add up to `2ⁿ`, exact in `u64` for `n ≤ 63`.
fn subset_sum_counts(n: usize) -> Vec<u64> {
    let max = n * (n + 1) / 2;
    let mut counts = vec![0u64; max + 1];
    counts[0] = 1;
    for k in 1..=n {
        // Adding k to every subset of {1, ..., k − 1}; downwards so each is used once.
        for s in (k..=k * (k + 1) / 2).rev() {
            counts[s] += counts[s - k];
        }
    }
    counts
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recorded signed-rank case: (d, n, zeros, W⁺, z, p, exact).
    type Case = (&'static [f64], usize, usize, f64, f64, f64, bool);

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    #[allow(clippy::approx_constant)] // 3.14 is a patient's score, not π
    fn signed_rank_of_the_published_example_is_exact() {
        // R's `?wilcox.test` (Hollander & Wolfe 1973, p. 29: depression scale before and
        // after a tranquilliser, 9 patients): V = 40; R prints p = 0.01953 for
        // alternative = "greater", so the two-sided p is 2 · 10/512 = 0.0390625.
        let x = [1.83, 0.50, 1.62, 2.48, 1.68, 1.88, 1.55, 3.06, 1.30];
        let y = [0.878, 0.647, 0.598, 2.05, 1.06, 1.29, 1.06, 3.14, 1.29];
        let d: Vec<f64> = x.iter().zip(&y).map(|(a, b)| a - b).collect();
        let r = signed_rank(&d).unwrap();
        assert_eq!((r.n, r.zeros, r.w_plus, r.w_minus), (9, 0, 40.0, 5.0));
        assert!(r.exact);
        assert_eq!(r.p_value, 0.0390625);
        // The other direction: the same p, the sign of z flipped.
        let neg: Vec<f64> = d.iter().map(|v| -v).collect();
        let s = signed_rank(&neg).unwrap();
        assert_eq!(
            (s.w_plus, s.p_value, s.statistic),
            (5.0, r.p_value, -r.statistic)
        );
    }

    #[test]
    fn signed_rank_with_ties_and_a_zero_by_hand() {
        // Wikipedia's example ("Wilcoxon signed-rank test"): differences x₂ − x₁ of 10 pairs,
        // one zero (dropped) and |−5| = |−5| tied (ranks 1.5, 1.5): n = 9, W⁺ = 18, W⁻ = 27.
        // σ² = 9·10·19/24 − (2³ − 2)/48 = 71.125, z = (18 − 22.5)/σ; scipy: p = 0.5936305914425295.
        let d = [-15.0, 7.0, -5.0, -20.0, 0.0, 9.0, -17.0, 12.0, -5.0, 10.0];
        let r = signed_rank(&d).unwrap();
        assert_eq!((r.n, r.zeros, r.w_plus, r.w_minus), (9, 1, 18.0, 27.0));
        assert!(!r.exact);
        assert!(close(r.statistic, -4.5 / 71.125f64.sqrt(), 1e-15));
        assert!(close(r.p_value, 0.5936305914425295, 1e-12), "{}", r.p_value);
        // Two zeros (−0 is one), |±1| and |2| tied: ranks 1.5, 1.5, 3.5, 3.5, 5, 6, so
        // W⁺ = 1.5 + 3.5 + 3.5 + 6 = 14.5; σ² = 6·7·13/24 − (6 + 6)/48 = 22.5.
        let d = [0.0, -0.0, 1.0, -1.0, 2.0, 2.0, -3.0, 4.0];
        let r = signed_rank(&d).unwrap();
        assert_eq!((r.n, r.zeros, r.w_plus, r.w_minus), (6, 2, 14.5, 6.5));
        assert!(!r.exact);
        assert!(close(r.statistic, 4.0 / 22.5f64.sqrt(), 1e-15));
        assert!(close(r.p_value, 0.3990751965482372, 1e-12), "{}", r.p_value);
    }

    #[test]
    fn signed_rank_matches_scipy() {
        for (i, &(d, n, zeros, w_plus, z, p, exact)) in SCIPY.iter().enumerate() {
            let r = signed_rank(d).unwrap();
            assert_eq!(
                (r.n, r.zeros, r.w_plus, r.exact),
                (n, zeros, w_plus, exact),
                "case {i}"
            );
            assert!(
                close(r.statistic, z, 1e-12),
                "case {i}: z {} vs {z}",
                r.statistic
            );
            assert!(
                close(r.p_value, p, 1e-12),
                "case {i}: p {} vs {p}",
                r.p_value
            );
            assert_eq!(r.w_plus + r.w_minus, (n * (n + 1)) as f64 / 2.0);
        }
    }

    #[test]
    fn signed_rank_edge_cases() {
        // A policy against itself: every difference zero, no evidence of a difference.
        let r = signed_rank(&[0.0; 100]).unwrap();
        assert_eq!((r.n, r.zeros, r.statistic, r.p_value), (0, 100, 0.0, 1.0));
        // One pair: W⁺ = 1 of {0, 1}, each with probability 1/2: p = min(1, 2 · 1/2).
        let r = signed_rank(&[3.0]).unwrap();
        assert_eq!((r.n, r.w_plus, r.p_value, r.exact), (1, 1.0, 1.0, true));
        // Every value tied: σ² = n (n + 1)² / 16 > 0.
        let r = signed_rank(&[2.0; 8]).unwrap();
        assert_eq!((r.w_plus, r.exact), (36.0, false));
        assert!(close(
            r.statistic,
            18.0 / (8.0f64 * 81.0 / 16.0).sqrt(),
            1e-15
        ));
        // 20 positive differences: the smallest exact p, 2 / 2²⁰.
        let d: Vec<f64> = (1..=20).map(f64::from).collect();
        assert_eq!(signed_rank(&d).unwrap().p_value, 2.0 / f64::from(1 << 20));
        // Infinite differences rank highest.
        let r = signed_rank(&[f64::INFINITY, -1.0, 2.0]).unwrap();
        assert_eq!((r.w_plus, r.w_minus), (5.0, 1.0));
        assert_eq!(signed_rank(&[]), Err(StatsError::NoPairs));
        assert_eq!(
            signed_rank(&[1.0, f64::NAN]),
            Err(StatsError::NaNDifference(1))
        );
        assert_eq!(subset_sum_counts(3), vec![1, 1, 1, 2, 1, 1, 1]);
        assert_eq!(subset_sum_counts(50).iter().sum::<u64>(), 1 << 50);
    }

    // Generated by tests/reference/signed_rank_reference.py (scipy 1.17.1, numpy 2.4.6).
    // (d, n, zeros, W+, z, p, exact)
    const SCIPY: &[Case] = &[
        (
            &[
                0.528, -1.128, -0.194, 0.466, -0.835, -0.221, -0.489, 0.899, -0.387, 0.519, -0.357,
                0.893,
            ],
            12,
            0,
            41.0,
            0.15689290811054724,
            0.90966796875,
            true,
        ),
        (
            &[
                -0.839, -1.015, -0.343, 1.884, -0.271, -1.452, -1.08, 2.565, -0.22, -0.089, 0.276,
                1.612, 0.716, 0.659, 0.211, -0.564, 0.14, -0.338, -1.405, -2.487, 1.274, 1.08,
                0.648, 0.556, 0.234, -1.079, -1.182, -0.703, -0.639, -0.842,
            ],
            30,
            0,
            200.5,
            -0.6582042631896421,
            0.510406885768603,
            false,
        ),
        (
            &[
                -1.638, 0.28, 0.236, 1.243, 1.374, -0.939, 0.249, -0.383, 0.009, 1.71, 1.375,
                0.203, 0.727, 0.335, -0.472, -0.521, -1.029, 1.221, -1.241, -0.737, -0.501, -1.168,
                1.253, 0.235, -2.554, -1.306, 0.572, -0.834, -0.135, -0.046, -0.136, -0.966,
                -0.331, -0.198, -1.137, 0.042, -0.193, 0.026, 0.421, -0.405, -1.332, 0.614, 0.209,
                -1.348, -1.373, 0.102, 0.35, -1.909, -0.626, -0.849,
            ],
            50,
            0,
            476.0,
            -1.5590045059283666,
            0.12080975020940343,
            true,
        ),
        (
            &[
                -0.004, 0.748, 2.006, -0.621, 1.794, 1.302, 2.484, 0.32, 0.546, 1.269, 0.658,
                2.025, 0.716, 1.313, 0.806, -0.47, 1.142, -0.218, 0.327, 0.157, 0.82, -1.04, 1.509,
                1.111, 0.371, -0.686, -0.846, -0.045, -0.542, 0.23, 0.613, 0.828, 0.311, -0.802,
                1.924, 2.061, -0.603, -0.133, 2.455, 1.679, 0.421, 0.923, -1.161, 0.181, 1.46,
                -1.727, 0.777, -0.827, 2.011, -0.923, -1.012,
            ],
            51,
            0,
            978.5,
            2.957345036723144,
            0.003103006768218224,
            false,
        ),
        (
            &[
                -0.123, -0.175, 0.743, 1.751, -0.77, 0.073, 0.954, -0.512, 1.162, 0.942, 0.972,
                0.492, 1.205, 1.84, 0.421, 0.0, 0.0, 0.0,
            ],
            15,
            3,
            101.0,
            2.3286435204129656,
            0.01806640625,
            true,
        ),
        (
            &[
                0.0, 2.0, 0.0, -2.0, 3.0, -3.0, 3.0, 4.0, -2.0, -3.0, -1.0, 0.0, 0.0, 0.0, -3.0,
                0.0, 2.0, -2.0, -1.0, 4.0, 0.0, 1.0, 2.0, -2.0, 0.0, 2.0, 2.0, 4.0, 3.0, 4.0, -2.0,
                1.0, -1.0, 0.0, 1.0, -1.0, 4.0, 4.0, 1.0, 0.0, -2.0, 4.0, 2.0, -2.0, 4.0, 1.0,
                -3.0, 3.0, -1.0, -1.0, -1.0, -3.0, -3.0, 0.0, 0.0, -3.0, -2.0, -3.0, -2.0, 2.0,
                4.0, 1.0, 0.0, 1.0, 3.0, 4.0, 0.0, 2.0, 2.0, 0.0, -2.0, 4.0, -1.0, 0.0, 3.0, 1.0,
                -2.0, 3.0, 0.0, -3.0, 2.0, 0.0, 3.0, 0.0, -3.0, 2.0, 1.0, 2.0, 3.0, -1.0, 1.0, 2.0,
                4.0, 3.0, 3.0, -1.0, 1.0, 0.0, 3.0, 4.0,
            ],
            80,
            20,
            2196.5,
            2.7891238907169735,
            0.005285084324590606,
            false,
        ),
        (
            &[1.0, -2.0, 3.0, 3.0, 4.5, -6.0, 7.0],
            7,
            0,
            20.0,
            1.016001016001524,
            0.30962890273063304,
            false,
        ),
    ];
}
