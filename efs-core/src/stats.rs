//! Comparing methods: the Wilcoxon rank-sum test the paper uses to mark its Table 3 (each
//! method against EFS at 95 %).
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
