//! Statistics for EFS: the f-regression importance, its p-value, and rank-revealing least
//! squares.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::householder::{
    apply_block_householder_sequence_transpose_on_the_left_in_place_scratch,
    apply_block_householder_sequence_transpose_on_the_left_in_place_with_conj,
};
use faer::linalg::qr::col_pivoting::factor::{qr_in_place, qr_in_place_scratch};
use faer::linalg::qr::no_pivoting::{self, factor::recommended_block_size};
use faer::{Conj, Mat, Par};

/// [`sum4`] of two sums at once, in one pass over the data (same grouping per sum).
#[inline]
fn sum4x2(n: usize, f: impl Fn(usize) -> (f64, f64)) -> (f64, f64) {
    let mut a = [0.0f64; 4];
    let mut b = [0.0f64; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        let i = 4 * c;
        for k in 0..4 {
            let (u, v) = f(i + k);
            a[k] += u;
            b[k] += v;
        }
    }
    for i in 4 * chunks..n {
        let (u, v) = f(i);
        a[i - 4 * chunks] += u;
        b[i - 4 * chunks] += v;
    }
    ((a[0] + a[1]) + (a[2] + a[3]), (b[0] + b[1]) + (b[2] + b[3]))
}

/// Mean and centred second moments of a feature against a target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// Mean of the feature.
    pub mean: f64,
    /// Σ (x − x̄)².
    pub sxx: f64,
    /// Σ (x − x̄)(y − ȳ).
    pub sxy: f64,
}

/// Sums `f(i)` over `0..n` with four interleaved accumulators (added pairwise at the end), so
/// that the loop is not bound by the latency of one floating-point addition chain. The
/// grouping is fixed, so the result is deterministic.
#[inline]
pub(crate) fn sum4(n: usize, f: impl Fn(usize) -> f64) -> f64 {
    let mut acc = [0.0f64; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        let i = 4 * c;
        acc[0] += f(i);
        acc[1] += f(i + 1);
        acc[2] += f(i + 2);
        acc[3] += f(i + 3);
    }
    for i in 4 * chunks..n {
        acc[i - 4 * chunks] += f(i);
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Two-pass centred moments of `x` against `y` (with `y_mean` precomputed). `None` if any
/// value of `x` is not finite.
pub fn moments(x: &[f64], y: &[f64], y_mean: f64) -> Option<Moments> {
    let n = x.len();
    assert_eq!(y.len(), n, "moments: length mismatch");
    let sum = sum4(n, |i| x[i]);
    if !sum.is_finite() {
        // Catches NaN and infinities (and overflow, which makes the statistic meaningless).
        return None;
    }
    let mean = sum / n as f64;
    let (sxx, sxy) = sum4x2(n, |i| {
        let d = x[i] - mean;
        (d * d, d * (y[i] - y_mean))
    });
    sxx.is_finite().then_some(Moments { mean, sxx, sxy })
}

/// Mean squared error of `pred` against `y`.
pub fn mean_sq_err(pred: &[f64], y: &[f64]) -> f64 {
    assert_eq!(pred.len(), y.len(), "mean_sq_err: length mismatch");
    if y.is_empty() {
        return 0.0;
    }
    sum4(y.len(), |i| (pred[i] - y[i]) * (pred[i] - y[i])) / y.len() as f64
}

/// The f-regression statistic of a feature for a target with centred sum of squares `syy`
/// over `n` rows: `r = corr(x, y)`, `F = r² (n − 2) / (1 − r²)`.
///
/// Returns `None` for a feature without variance (constant, up to rounding: its spread is
/// below 1e-12 of its magnitude) or a target without variance.
pub fn f_statistic(m: &Moments, syy: f64, n: usize) -> Option<f64> {
    let scale = m.mean * m.mean * n as f64;
    if m.sxx <= 1e-24 * scale || m.sxx <= f64::MIN_POSITIVE || syy <= 0.0 || n < 3 {
        return None;
    }
    let r2 = (m.sxy * m.sxy / (m.sxx * syy)).min(1.0);
    let dof = (n - 2) as f64;
    Some(if r2 >= 1.0 {
        f64::MAX
    } else {
        r2 * dof / (1.0 - r2)
    })
}

/// The p-value of an F statistic with 1 and `n − 2` degrees of freedom: P(F(1, n−2) ≥ f).
pub fn f_p_value(f: f64, n: usize) -> f64 {
    use statrs::distribution::{ContinuousCDF, FisherSnedecor};
    if n < 3 || f.is_nan() {
        return 1.0;
    }
    if f <= 0.0 {
        return 1.0;
    }
    if f == f64::MAX || f.is_infinite() {
        return 0.0;
    }
    match FisherSnedecor::new(1.0, (n - 2) as f64) {
        Ok(d) => d.sf(f),
        Err(_) => 1.0,
    }
}

/// A least-squares fit `y ≈ intercept + Σ coef_j x_j`.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// The intercept.
    pub intercept: f64,
    /// One coefficient per column; exactly 0 for a column dropped as linearly dependent.
    pub coefficients: Vec<f64>,
    /// Numerical rank of `[1, x_1, ..., x_p]`.
    pub rank: usize,
    /// Residual sum of squares `‖y − ŷ‖²`, read off the factorisation (equal to the sum over
    /// the rows up to rounding).
    pub rss: f64,
}

/// Relative size below which a diagonal entry of R marks a dependent column (columns are
/// scaled to unit norm first, so the threshold is scale-free).
const RANK_TOL: f64 = 1e-10;

/// Least squares with an intercept, robust to collinear and constant columns: a Householder
/// QR with column pivoting (faer) reveals the numerical rank on R's diagonal, and dependent
/// columns get coefficient 0. Sequential, so the result does not depend on the thread count.
///
/// A tall problem (many more rows than columns) is first reduced by a blocked QR without
/// pivoting of `[A | y]`: `A = Q R` and `Qᵀy = c`, so `min ‖A z − y‖` has the same solutions as
/// `min ‖R z − c‖`. The pivoted QR then runs on the small `R`, whose column norms (and so the
/// pivot order) equal `A`'s, as an orthogonal transform preserves them. This is the usual
/// QR preprocessing of rank-revealing QR: the first stage is backward stable, so the rank
/// decision at `RANK_TOL` (far above rounding) is unchanged, and the cost on an 80 000 × 17
/// problem drops several-fold because the first stage runs at matrix-multiply speed.
///
/// # Panics
/// If the columns differ in length from `y`.
#[track_caller]
pub fn lstsq(columns: &[&[f64]], y: &[f64]) -> Fit {
    let n = y.len();
    let p = columns.len() + 1;
    for c in columns {
        assert_eq!(c.len(), n, "lstsq: column length");
    }
    if n == 0 {
        return Fit {
            intercept: 0.0,
            coefficients: vec![0.0; columns.len()],
            rank: 0,
            rss: 0.0,
        };
    }
    // Column 0 is the intercept; every column is scaled to unit norm, the intercept to norm
    // 2 so that pivoting takes it first and a constant column is the one found dependent.
    // Column p holds y.
    let mut scale = vec![0.0; p];
    scale[0] = (n as f64).sqrt() / 2.0;
    for (j, c) in columns.iter().enumerate() {
        scale[j + 1] = sum4(n, |i| c[i] * c[i]).sqrt();
    }
    for s in &mut scale {
        if !(*s > 0.0 && s.is_finite()) {
            *s = 1.0;
        }
    }
    let mut a = Mat::<f64>::zeros(n, p + 1);
    for j in 0..=p {
        let col = a
            .col_mut(j)
            .try_as_col_major_mut()
            .expect("a fresh Mat is column-major")
            .as_slice_mut();
        if j == 0 {
            col.fill(1.0 / scale[0]);
        } else if j < p {
            let s = scale[j];
            for (dst, &v) in col.iter_mut().zip(columns[j - 1]) {
                *dst = v / s;
            }
        } else {
            col.copy_from_slice(y);
        }
    }
    let (r, c, rho2) = if n > 2 * (p + 1) {
        // Stage 1: A_aug = Q R_aug; the top (p+1) x (p+1) triangle holds [R | c].
        let block = recommended_block_size::<f64>(n, p + 1);
        let mut q_coeff = Mat::<f64>::zeros(block, p + 1);
        let scratch = no_pivoting::factor::qr_in_place_scratch::<f64>(
            n,
            p + 1,
            block,
            Par::Seq,
            Default::default(),
        );
        let mut mem = MemBuffer::new(scratch);
        no_pivoting::factor::qr_in_place(
            a.as_mut(),
            q_coeff.as_mut(),
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        );
        let r = Mat::<f64>::from_fn(p, p, |i, j| if i <= j { a[(i, j)] } else { 0.0 });
        let c: Vec<f64> = (0..p).map(|i| a[(i, p)]).collect();
        (r, c, a[(p, p)] * a[(p, p)])
    } else {
        let c: Vec<f64> = (0..n).map(|i| a[(i, p)]).collect();
        let r = Mat::<f64>::from_fn(n, p, |i, j| a[(i, j)]);
        (r, c, 0.0)
    };
    let (z, perm, rank, tail, _) = pivoted_solve(r, &c);
    // Undo the pivoting and the scaling.
    let mut beta = vec![0.0; p];
    for (i, &zi) in z.iter().enumerate().take(rank) {
        beta[perm[i]] = zi / scale[perm[i]];
    }
    Fit {
        intercept: beta[0],
        coefficients: beta[1..].to_vec(),
        rank,
        rss: rho2 + tail,
    }
}

/// Solves `min ‖a z − b‖` by Householder QR with column pivoting, dropping the columns past
/// the numerical rank. Returns the solution in pivoted order, the pivot permutation, the rank,
/// the residual sum of squares and the smallest kept diagonal of R in magnitude (0 at rank 0).
pub(crate) fn pivoted_solve(mut a: Mat<f64>, b: &[f64]) -> (Vec<f64>, Vec<usize>, usize, f64, f64) {
    let (n, p) = (a.nrows(), a.ncols());
    let size = n.min(p);
    let block = recommended_block_size::<f64>(n, p);
    let mut q_coeff = Mat::<f64>::zeros(block, size);
    let mut perm = vec![0usize; p];
    let mut perm_inv = vec![0usize; p];
    {
        let scratch = qr_in_place_scratch::<usize, f64>(n, p, block, Par::Seq, Default::default());
        let mut mem = MemBuffer::new(scratch);
        qr_in_place(
            a.as_mut(),
            q_coeff.as_mut(),
            &mut perm,
            &mut perm_inv,
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        );
    }
    let mut rhs = Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
    {
        let scratch = apply_block_householder_sequence_transpose_on_the_left_in_place_scratch::<f64>(
            n, block, 1,
        );
        let mut mem = MemBuffer::new(scratch);
        apply_block_householder_sequence_transpose_on_the_left_in_place_with_conj(
            a.as_ref(),
            q_coeff.as_ref(),
            Conj::No,
            rhs.as_mut(),
            Par::Seq,
            MemStack::new(&mut mem),
        );
    }
    // R is the upper triangle of `a`; its diagonal decreases in magnitude.
    let r00 = a[(0, 0)].abs();
    let rank = (0..size)
        .take_while(|&i| a[(i, i)].abs() > RANK_TOL * r00 && r00 > 0.0)
        .count();
    let mut z = vec![0.0; p];
    for i in (0..rank).rev() {
        let mut s = rhs[(i, 0)];
        for k in i + 1..rank {
            s -= a[(i, k)] * z[k];
        }
        z[i] = s / a[(i, i)];
    }
    let tail = (rank..n).map(|i| rhs[(i, 0)] * rhs[(i, 0)]).sum();
    let r_min = if rank > 0 {
        a[(rank - 1, rank - 1)].abs()
    } else {
        0.0
    };
    (z, perm, rank, tail, r_min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * b.abs().max(1.0)
    }

    #[test]
    fn f_statistic_matches_sklearn() {
        // sklearn.feature_selection.f_regression(x[:, None], y), see
        // tests/reference/efs_stats_reference.py.
        let x = [1.0, 2.0, 3.0, 4.0, 5.0, 7.5];
        let y = [0.0, 1.0, 0.0, 1.0, 1.0, 1.0];
        let ym = y.iter().sum::<f64>() / 6.0;
        let m = moments(&x, &y, ym).unwrap();
        let syy: f64 = y.iter().map(|v| (v - ym) * (v - ym)).sum();
        let f = f_statistic(&m, syy, 6).unwrap();
        let r = m.sxy / (m.sxx * syy).sqrt();
        assert!(close(f, r * r * 4.0 / (1.0 - r * r), 1e-15));
        assert!(close(f, REF_F, 1e-12), "{f}");
        assert!(close(f_p_value(f, 6), REF_P, 1e-9), "{}", f_p_value(f, 6));
    }

    // Recorded with scikit-learn 1.x / scipy 1.x by tests/reference/efs_stats_reference.py,
    // kept here so the test needs no Python.
    const REF_F: f64 = 2.0777385159010606;
    const REF_P: f64 = 0.2229083923551115;

    #[test]
    fn p_values_against_scipy() {
        // scipy.stats.f.sf(f, 1, n - 2), recorded by tests/reference/efs_stats_reference.py.
        for (f, n, p) in [
            (1.0, 10, 0.34659350708733416),
            (4.0, 30, 0.05528523764195693),
            (10.0, 100, 0.0020840635126413744),
            (0.01, 50, 0.9207608296789531),
        ] {
            let got = f_p_value(f, n);
            assert!(close(got, p, 1e-9), "F={f} n={n}: {got} vs {p}");
        }
        assert_eq!(f_p_value(f64::MAX, 100), 0.0);
        assert_eq!(f_p_value(0.0, 100), 1.0);
        assert_eq!(f_p_value(3.0, 2), 1.0);
    }

    #[test]
    fn degenerate_features() {
        let y = [0.0, 1.0, 0.0, 1.0];
        assert!(moments(&[1.0, f64::NAN, 0.0, 2.0], &y, 0.5).is_none());
        assert!(moments(&[1.0, f64::INFINITY, 0.0, 2.0], &y, 0.5).is_none());
        let m = moments(&[3.0; 4], &y, 0.5).unwrap();
        assert_eq!(f_statistic(&m, 1.0, 4), None, "constant feature");
        let m = moments(&[1e6, 1e6 + 1e-7, 1e6, 1e6], &y, 0.5).unwrap();
        assert_eq!(f_statistic(&m, 1.0, 4), None, "variance lost in rounding");
        let m = moments(&[0.0, 1.0, 0.0, 1.0], &y, 0.5).unwrap();
        assert_eq!(f_statistic(&m, 1.0, 4), Some(f64::MAX), "perfect predictor");
        let m = moments(&[0.0, 1.0, 2.0, 1.0], &y, 0.5).unwrap();
        assert_eq!(f_statistic(&m, 0.0, 4), None, "constant target");
    }

    #[test]
    fn lstsq_recovers_exact_models() {
        let x1: Vec<f64> = (0..50).map(|i| (i as f64 * 0.37).sin()).collect();
        let x2: Vec<f64> = (0..50).map(|i| (i as f64 * 0.11).cos() * 3.0).collect();
        let y: Vec<f64> = x1
            .iter()
            .zip(&x2)
            .map(|(a, b)| 0.5 + 2.0 * a - 0.25 * b)
            .collect();
        let fit = lstsq(&[&x1, &x2], &y);
        assert_eq!(fit.rank, 3);
        assert!(close(fit.intercept, 0.5, 1e-12));
        assert!(close(fit.coefficients[0], 2.0, 1e-12));
        assert!(close(fit.coefficients[1], -0.25, 1e-12));
    }

    #[test]
    fn lstsq_against_numpy() {
        // numpy.linalg.lstsq(np.c_[np.ones(5), x], y), recorded by
        // tests/reference/efs_stats_reference.py.
        let x = [1.0, 2.0, 3.0, 4.0, 5.0];
        let y = [1.1, 1.9, 3.2, 3.9, 5.3];
        let fit = lstsq(&[&x], &y);
        assert!(
            close(fit.intercept, -0.03999999999999896, 1e-12),
            "{}",
            fit.intercept
        );
        assert!(
            close(fit.coefficients[0], 1.0399999999999998, 1e-12),
            "{}",
            fit.coefficients[0]
        );
    }

    #[test]
    fn lstsq_is_robust_to_collinear_and_constant_columns() {
        let x1: Vec<f64> = (0..40).map(|i| i as f64 / 7.0).collect();
        let dup: Vec<f64> = x1.iter().map(|v| 2.0 * v).collect();
        let constant = vec![4.0; 40];
        let zero = vec![0.0; 40];
        let y: Vec<f64> = x1.iter().map(|v| 1.0 + 3.0 * v).collect();
        let fit = lstsq(&[&x1, &dup, &constant, &zero], &y);
        assert_eq!(fit.rank, 2, "intercept and one direction");
        // The dependent columns are dropped (coefficient 0), and the fit is still exact.
        assert_eq!(fit.coefficients.iter().filter(|c| **c == 0.0).count(), 3);
        for (i, &v) in x1.iter().enumerate() {
            let pred = fit.intercept
                + fit.coefficients[0] * v
                + fit.coefficients[1] * dup[i]
                + fit.coefficients[2] * 4.0;
            assert!(close(pred, y[i], 1e-10), "{pred} vs {}", y[i]);
        }
        let empty = lstsq(&[], &[1.0, 2.0, 3.0]);
        assert!(close(empty.intercept, 2.0, 1e-14));
    }

    #[test]
    fn rss_is_the_residual_sum_on_tall_and_short_problems() {
        // Tall (two-stage path) with a dependent column, and short (direct path).
        for n in [5usize, 3000] {
            let x1: Vec<f64> = (0..n).map(|i| ((i * 37) % 101) as f64 / 13.0).collect();
            let x2: Vec<f64> = (0..n).map(|i| ((i as f64) * 0.37).sin()).collect();
            let dup: Vec<f64> = x1.iter().zip(&x2).map(|(a, b)| a - 2.0 * b).collect();
            let y: Vec<f64> = (0..n).map(|i| f64::from(u8::from(i % 3 == 0))).collect();
            let fit = lstsq(&[&x1, &x2, &dup], &y);
            assert_eq!(fit.rank, 3, "n = {n}: the dependent column is dropped");
            let rss: f64 = (0..n)
                .map(|i| {
                    let pred = fit.intercept
                        + fit.coefficients[0] * x1[i]
                        + fit.coefficients[1] * x2[i]
                        + fit.coefficients[2] * dup[i];
                    (y[i] - pred) * (y[i] - pred)
                })
                .sum();
            assert!(close(fit.rss, rss, 1e-9), "n = {n}: {} vs {rss}", fit.rss);
            assert!(rss > 0.1, "not an exact fit");
        }
    }
}
