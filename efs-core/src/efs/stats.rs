//! Statistics for EFS: the f-regression importance, its p-value, and rank-revealing least
//! squares.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::householder::{
    apply_block_householder_sequence_transpose_on_the_left_in_place_scratch,
    apply_block_householder_sequence_transpose_on_the_left_in_place_with_conj,
};
use faer::linalg::qr::col_pivoting::factor::{qr_in_place, qr_in_place_scratch};
use faer::linalg::qr::no_pivoting::factor::recommended_block_size;
use faer::{Conj, Mat, Par};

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

/// Two-pass centred moments of `x` against `y` (with `y_mean` precomputed). `None` if any
/// value of `x` is not finite.
pub fn moments(x: &[f64], y: &[f64], y_mean: f64) -> Option<Moments> {
    let n = x.len() as f64;
    let mut sum = 0.0;
    for &v in x {
        sum += v;
    }
    if !sum.is_finite() {
        // Catches NaN and infinities (and overflow, which makes the statistic meaningless).
        return None;
    }
    let mean = sum / n;
    let (mut sxx, mut sxy) = (0.0, 0.0);
    for (&v, &t) in x.iter().zip(y) {
        let d = v - mean;
        sxx += d * d;
        sxy += d * (t - y_mean);
    }
    sxx.is_finite().then_some(Moments { mean, sxx, sxy })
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
}

/// Relative size below which a diagonal entry of R marks a dependent column (columns are
/// scaled to unit norm first, so the threshold is scale-free).
const RANK_TOL: f64 = 1e-10;

/// Least squares with an intercept, by Householder QR with column pivoting (faer), robust to
/// collinear and constant columns: the numerical rank is read off R's diagonal and dependent
/// columns get coefficient 0. Sequential, so the result does not depend on the thread count.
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
        };
    }
    // Column 0 is the intercept; every column is scaled to unit norm, the intercept to norm
    // 2 so that pivoting takes it first and a constant column is the one found dependent.
    let mut scale = vec![0.0; p];
    scale[0] = (n as f64).sqrt() / 2.0;
    for (j, c) in columns.iter().enumerate() {
        scale[j + 1] = c.iter().map(|v| v * v).sum::<f64>().sqrt();
    }
    let mut a = Mat::<f64>::zeros(n, p);
    for j in 0..p {
        let s = if scale[j] > 0.0 && scale[j].is_finite() {
            scale[j]
        } else {
            1.0
        };
        scale[j] = s;
        let col = a
            .col_mut(j)
            .try_as_col_major_mut()
            .expect("a fresh Mat is column-major")
            .as_slice_mut();
        if j == 0 {
            col.fill(1.0 / s);
        } else {
            for (dst, &v) in col.iter_mut().zip(columns[j - 1]) {
                *dst = v / s;
            }
        }
    }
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
    let mut b = Mat::<f64>::zeros(n, 1);
    for (i, &v) in y.iter().enumerate() {
        b[(i, 0)] = v;
    }
    {
        let scratch = apply_block_householder_sequence_transpose_on_the_left_in_place_scratch::<f64>(
            n, block, 1,
        );
        let mut mem = MemBuffer::new(scratch);
        apply_block_householder_sequence_transpose_on_the_left_in_place_with_conj(
            a.as_ref(),
            q_coeff.as_ref(),
            Conj::No,
            b.as_mut(),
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
        let mut s = b[(i, 0)];
        for k in i + 1..rank {
            s -= a[(i, k)] * z[k];
        }
        z[i] = s / a[(i, i)];
    }
    // Undo the pivoting and the scaling.
    let mut beta = vec![0.0; p];
    for (i, &zi) in z.iter().enumerate() {
        beta[perm[i]] = zi / scale[perm[i]];
    }
    Fit {
        intercept: beta[0],
        coefficients: beta[1..].to_vec(),
        rank,
    }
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
}
