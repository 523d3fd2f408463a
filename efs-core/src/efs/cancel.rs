//! The cancellation ratio of a policy's heads: how much of each score's spread its terms
//! cancel.
//!
//! For head `a` with features `f_i` and coefficients `c_i`, over a set of observation rows,
//! `ratio = Σ_i |c_i|·sd(f_i) / sd(score_a)` (population standard deviations). By the triangle
//! inequality it is at least 1; it is 1 when the terms vary together and large when large
//! terms cancel to a small score. Rounding every coefficient to a relative precision ε moves
//! a score by up to about `ratio·ε` of its spread, so a head with a ratio of 10⁴ cannot be
//! printed to 4 significant digits without changing its decisions.

use super::EfsError;
use crate::eval::Batch;
use crate::policy::ValidPolicy;

/// Each head's cancellation ratio over the rows given column-wise (`columns[k]` is
/// observation `k` of every row), in action order. `None` for a head whose score does not
/// vary over the rows (standard deviation 0, no rows), or whose features or score are not
/// finite on some row: there is no ratio to give. An error when the columns do not match the
/// policy's observations.
pub fn ratios(policy: &ValidPolicy, columns: &[&[f64]]) -> Result<Vec<Option<f64>>, EfsError> {
    if columns.len() != policy.n_obs() {
        return Err(EfsError::Data(format!(
            "{} observation columns for a policy with {} observations",
            columns.len(),
            policy.n_obs()
        )));
    }
    let n = columns.first().map_or(0, |c| c.len());
    if columns.iter().any(|c| c.len() != n) {
        return Err(EfsError::Data(
            "observation columns differ in length".into(),
        ));
    }
    let mut want = vec![false; policy.dag().len()];
    for id in policy.live_nodes() {
        want[id.index()] = true;
    }
    let mut batch = Batch::new(n);
    batch
        .extend(policy.dag(), columns, Some(&want))
        .map_err(|e| EfsError::Data(format!("node {} was released", e.0)))?;
    let ratios = policy
        .heads()
        .iter()
        .enumerate()
        .map(|(a, head)| {
            // The score as the interpreter sums it: intercept, then each term in order.
            let mut score = vec![policy.intercept(a); n];
            let mut spread = 0.0;
            for &(id, c) in head {
                let col = batch.column(id)?;
                for (s, &x) in score.iter_mut().zip(col) {
                    *s += c * x;
                }
                spread += c.abs() * sd(col)?;
            }
            let total = sd(&score)?;
            (total > 0.0 && spread.is_finite()).then(|| spread / total)
        })
        .collect();
    Ok(ratios)
}

/// The population standard deviation of `x`; `None` without values or with a non-finite one.
fn sd(x: &[f64]) -> Option<f64> {
    if x.is_empty() || x.iter().any(|v| !v.is_finite()) {
        return None;
    }
    // A constant column's mean need not be its value in floating point (the sum rounds):
    // its spread is exactly 0, not that rounding error.
    if x.iter().all(|&v| v == x[0]) {
        return Some(0.0);
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
    var.is_finite().then(|| var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::policy::PolicyBuilder;

    #[test]
    fn ratios_of_coherent_cancelling_and_constant_heads() {
        let mut b = PolicyBuilder::new("none", &["x", "y"], &["a", "b", "c", "d"]);
        // Terms that vary together: no cancellation.
        b.head(1.0, &[(2.0, "x"), (3.0, "x * 2.0")]).unwrap();
        // 1000·x − 999·(x + y/1000) = x − 0.999·y: a spread of about 2000 cancels to about 1.6.
        b.head(0.0, &[(1000.0, "x"), (-999.0, "x + y / 1000.0")])
            .unwrap();
        // No features: a constant score.
        b.head(5.0, &[]).unwrap();
        // x − x: constant zero.
        b.head(0.0, &[(1.0, "x"), (-1.0, "x * 1.0")]).unwrap();
        let p = b.build().unwrap();
        let x = [0.0, 1.0, 2.0, 3.0];
        let y = [1.0, -1.0, 1.0, -1.0];
        let r = ratios(&p, &[&x, &y]).unwrap();
        assert!((r[0].unwrap() - 1.0).abs() < 1e-12, "{r:?}");
        let sd = |v: &[f64]| super::sd(v).unwrap();
        let shifted: Vec<f64> = x.iter().zip(&y).map(|(x, y)| x + y / 1000.0).collect();
        let score: Vec<f64> = x
            .iter()
            .zip(&shifted)
            .map(|(x, s)| 1000.0 * x + -999.0 * s)
            .collect();
        let want = (1000.0 * sd(&x) + 999.0 * sd(&shifted)) / sd(&score);
        assert_eq!(r[1], Some(want));
        assert!(want > 1000.0, "{want}");
        assert_eq!(r[2], None, "a constant score has no ratio");
        assert_eq!(r[3], None, "nor does one whose terms cancel exactly");
        assert_eq!(super::sd(&[1.0, 3.0]), Some(1.0), "population sd");
        // The mean of ten 0.1s is not 0.1 in binary64; the spread is still 0.
        assert_ne!([0.1; 10].iter().sum::<f64>() / 10.0, 0.1);
        assert_eq!(super::sd(&[0.1; 10]), Some(0.0));
        let mut constant = PolicyBuilder::new("none", &["x"], &["a"]);
        constant.head(0.1, &[]).unwrap();
        let p = constant.build().unwrap();
        assert_eq!(ratios(&p, &[&[1.0; 10]]).unwrap(), vec![None]);
    }

    #[test]
    fn bad_columns_and_no_rows() {
        let mut b = PolicyBuilder::new("none", &["x"], &["a"]);
        b.head(0.0, &[(1.0, "x")]).unwrap();
        let p = b.build().unwrap();
        assert!(ratios(&p, &[]).is_err());
        assert_eq!(ratios(&p, &[&[]]).unwrap(), vec![None]);
        let nan = [0.0, f64::NAN];
        assert_eq!(ratios(&p, &[&nan]).unwrap(), vec![None]);
    }
}
