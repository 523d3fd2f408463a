//! The least-squares fit of one EFS regressor, kept up to date as its population changes
//! ([`super::Refits::Updated`]; [`super::evolve`] refits exactly, which measured faster: see
//! [`super::Refits`]).
//!
//! Between two generations most of the population stays: a few members leave and a few
//! candidates join. [`stats::lstsq`] factors the whole design afresh every time, at
//! `O(n p²)`. [`UpdatingFit`] keeps a thin QR factorisation of the scaled design instead
//! (`A = Q R`, `Q` explicit with orthonormal columns) and updates it:
//!
//! - **a column joins** by classical Gram–Schmidt with one reorthogonalisation (CGS2, which
//!   keeps `Q` orthonormal to working precision): one rank-one extension, `O(n p)`;
//! - **a column leaves** by deleting it from `R` and restoring the triangle with Givens
//!   rotations applied to `R`, `Qᵀy` and `Q`'s columns: `O(n p)`.
//!
//! The residual `y − Q Qᵀy` is kept explicitly, so the residual sum of squares is summed, not
//! subtracted from `‖y‖²` (which would cancel when the fit is good).
//!
//! **The solve is [`stats::lstsq`]'s second stage.** `lstsq` first reduces `[A | y]` to
//! `[R | c]` by a QR without pivoting and then runs its rank-revealing, column-pivoted QR on
//! the small `R`. Here the small problem is the updated `R` (its columns permuted to the
//! order the caller asks for, the order `lstsq` would see) with `c = Qᵀy`: an orthogonal
//! transform of the same scaled design, so the pivoting, the rank decision and the solution
//! are `lstsq`'s up to rounding.
//!
//! **When it is not trusted, the exact fit runs.** The update is accurate to about
//! `cond(A) · ε`; when the pivoted `R`'s smallest kept diagonal is below
//! [`TRUSTED_DIAGONAL`] of its first (a nearly dependent design, where the rank decision or
//! the coefficients could depend on rounding), or a joining column is nearly dependent on the
//! others ([`JOIN_TOLERANCE`]), [`UpdatingFit::fit`] answers with `lstsq` on the columns
//! themselves, and the factorisation is rebuilt at the next change.

use std::collections::HashMap;
use std::hash::Hash;

use super::stats::{Fit, lstsq, pivoted_solve, sum4};
use faer::Mat;

/// A pivoted diagonal below this fraction of the first marks a design whose fit the update
/// does not answer (the exact fit does): with every kept diagonal above it, `cond(R)` is at
/// most about `p / TRUSTED_DIAGONAL`, so the updated coefficients agree with `lstsq`'s to
/// about `1e-10` relative at worst and far closer on the usual designs; far above
/// [`stats::lstsq`]'s rank tolerance (`1e-10`), so no rank decision is near.
pub const TRUSTED_DIAGONAL: f64 = 1e-6;

/// A joining column whose part orthogonal to the others has a norm below this (the column
/// has norm 1) is not joined: its direction would be mostly rounding.
pub const JOIN_TOLERANCE: f64 = 1e-7;

/// A joining column whose orthogonal part is below this is dependent (a constant, a copy of
/// another column): it gets coefficient 0, as `lstsq` gives the column its pivoting finds
/// dependent, and it joins again when a column leaves. Twenty times below `lstsq`'s rank
/// tolerance (`1e-10` of the intercept's norm 2), so `lstsq` finds the same rank; between
/// this and [`JOIN_TOLERANCE`] the fits are exact.
pub const DEPENDENT_TOLERANCE: f64 = 1e-11;

/// How [`UpdatingFit::fit`] answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FitCounts {
    /// Fits answered from the updated factorisation.
    pub updated: usize,
    /// Fits answered by the exact `lstsq` (an untrusted design, or a short one).
    pub exact: usize,
    /// Columns joined by an update.
    pub joined: usize,
    /// Columns removed by an update.
    pub removed: usize,
    /// Factorisations rebuilt from nothing.
    pub rebuilt: usize,
}

/// A thin QR factorisation of `[1, x_1, …, x_p]` (each column scaled as [`stats::lstsq`]
/// scales it) against a fixed target, updated as columns join and leave; keyed by `K`.
#[derive(Debug, Clone)]
pub struct UpdatingFit<K> {
    y: Vec<f64>,
    /// Column keys in factor order; position 0 is the intercept (`None`).
    keys: Vec<Option<K>>,
    /// Each column's scale (its Euclidean norm, or `lstsq`'s intercept scale).
    scale: Vec<f64>,
    /// `Q`'s columns.
    q: Vec<Vec<f64>>,
    /// `R` by rows: `r[i][j]`, zero below the diagonal.
    r: Vec<Vec<f64>>,
    /// `Qᵀ y`.
    c: Vec<f64>,
    /// `y − Q c`.
    resid: Vec<f64>,
    /// Columns found dependent on the others (key, values): coefficient 0.
    dependent: Vec<(K, Vec<f64>)>,
    /// Set when a column could not join: the factorisation no longer matches the design.
    broken: bool,
    /// What the fits did.
    pub counts: FitCounts,
}

impl<K: Copy + Eq + Hash> UpdatingFit<K> {
    /// The intercept-only model of `y`.
    pub fn new(y: &[f64]) -> UpdatingFit<K> {
        let mut f = UpdatingFit {
            y: y.to_vec(),
            keys: Vec::new(),
            scale: Vec::new(),
            q: Vec::new(),
            r: Vec::new(),
            c: Vec::new(),
            resid: y.to_vec(),
            dependent: Vec::new(),
            broken: false,
            counts: FitCounts::default(),
        };
        f.reset();
        f
    }

    fn n(&self) -> usize {
        self.y.len()
    }

    /// Back to the intercept alone.
    fn reset(&mut self) {
        let n = self.n();
        self.keys.clear();
        self.scale.clear();
        self.q.clear();
        self.r.clear();
        self.c.clear();
        self.resid.clone_from(&self.y);
        self.dependent.clear();
        self.broken = false;
        if n == 0 {
            return;
        }
        // lstsq's intercept column: 1 / (sqrt(n) / 2) in every row, norm 2.
        let s = (n as f64).sqrt() / 2.0;
        let v = vec![1.0 / s; n];
        let norm = sum4(n, |i| v[i] * v[i]).sqrt();
        let q: Vec<f64> = v.iter().map(|x| x / norm).collect();
        let c0 = sum4(n, |i| q[i] * self.resid[i]);
        for (e, &qi) in self.resid.iter_mut().zip(&q) {
            *e -= c0 * qi;
        }
        self.keys.push(None);
        self.scale.push(s);
        self.q.push(q);
        self.r.push(vec![norm]);
        self.c.push(c0);
    }

    /// The keys of the data columns, in factor order.
    pub fn keys(&self) -> impl Iterator<Item = K> + '_ {
        self.keys
            .iter()
            .flatten()
            .copied()
            .chain(self.dependent.iter().map(|d| d.0))
    }

    /// Whether `key`'s column is in the factorisation (or among its dependent columns).
    pub fn contains(&self, key: K) -> bool {
        self.keys.contains(&Some(key)) || self.dependent.iter().any(|d| d.0 == key)
    }

    /// Appends `column` under `key` (a key already in is an error of the caller: ignored).
    /// When the column is nearly dependent on the others ([`JOIN_TOLERANCE`]) it does not
    /// join, and the fits are exact until the next rebuild.
    pub fn join(&mut self, key: K, column: &[f64]) {
        let n = self.n();
        assert_eq!(column.len(), n, "UpdatingFit::join: column length");
        if self.contains(key) || n == 0 {
            return;
        }
        let mut s = sum4(n, |i| column[i] * column[i]).sqrt();
        if !(s > 0.0 && s.is_finite()) {
            s = 1.0;
        }
        let mut w: Vec<f64> = column.iter().map(|v| v / s).collect();
        let norm_v = sum4(n, |i| w[i] * w[i]).sqrt();
        let p = self.q.len();
        let mut h = vec![0.0; p];
        for _pass in 0..2 {
            for (k, q) in self.q.iter().enumerate() {
                let d = sum4(n, |i| q[i] * w[i]);
                h[k] += d;
                for (wi, &qi) in w.iter_mut().zip(q) {
                    *wi -= d * qi;
                }
            }
        }
        let rho = sum4(n, |i| w[i] * w[i]).sqrt();
        if rho <= DEPENDENT_TOLERANCE * norm_v {
            self.dependent.push((key, column.to_vec()));
            return;
        }
        if !(rho > JOIN_TOLERANCE * norm_v && rho.is_finite()) {
            self.broken = true;
            return;
        }
        for wi in &mut w {
            *wi /= rho;
        }
        let c_new = sum4(n, |i| w[i] * self.resid[i]);
        for (e, &qi) in self.resid.iter_mut().zip(&w) {
            *e -= c_new * qi;
        }
        for (row, &hk) in self.r.iter_mut().zip(&h) {
            row.push(hk);
        }
        let mut last = vec![0.0; p + 1];
        last[p] = rho;
        self.r.push(last);
        self.q.push(w);
        self.c.push(c_new);
        self.keys.push(Some(key));
        self.scale.push(s);
        self.counts.joined += 1;
    }

    /// Removes `key`'s column (absent: nothing), restoring the triangle by Givens rotations.
    pub fn remove(&mut self, key: K) {
        if let Some(d) = self.dependent.iter().position(|d| d.0 == key) {
            self.dependent.remove(d);
            return;
        }
        let Some(j) = self.keys.iter().position(|k| *k == Some(key)) else {
            return;
        };
        let p = self.q.len();
        for row in &mut self.r {
            row.remove(j);
        }
        // Columns j..p-1 of R now have one entry below the diagonal.
        for k in j..p - 1 {
            let (a, b) = (self.r[k][k], self.r[k + 1][k]);
            let rho = a.hypot(b);
            if rho == 0.0 {
                continue;
            }
            let (cs, sn) = (a / rho, b / rho);
            let (top, bottom) = self.r.split_at_mut(k + 1);
            let (rk, rk1) = (&mut top[k], &mut bottom[0]);
            for col in k..p - 1 {
                let (u, v) = (rk[col], rk1[col]);
                rk[col] = cs * u + sn * v;
                rk1[col] = -sn * u + cs * v;
            }
            rk1[k] = 0.0;
            let (u, v) = (self.c[k], self.c[k + 1]);
            self.c[k] = cs * u + sn * v;
            self.c[k + 1] = -sn * u + cs * v;
            let (qa, qb) = self.q.split_at_mut(k + 1);
            for (x, y) in qa[k].iter_mut().zip(qb[0].iter_mut()) {
                let (u, v) = (*x, *y);
                *x = cs * u + sn * v;
                *y = -sn * u + cs * v;
            }
        }
        // The last direction leaves the span: its part of y goes back to the residual.
        let q_last = self.q.pop().expect("at least the intercept and the column");
        let c_last = self.c.pop().expect("as many as q");
        for (e, &qi) in self.resid.iter_mut().zip(&q_last) {
            *e += c_last * qi;
        }
        self.r.pop();
        self.keys.remove(j);
        self.scale.remove(j);
        self.counts.removed += 1;
        // A column that depended on the one that left may not any more.
        for (k, col) in std::mem::take(&mut self.dependent) {
            self.join(k, &col);
        }
    }

    /// Makes the data columns exactly `columns` (key, values): those that left are removed,
    /// those that are new join (appended). A broken factorisation is rebuilt from nothing.
    pub fn set_columns(&mut self, columns: &[(K, &[f64])]) {
        if self.broken {
            self.reset();
            self.counts.rebuilt += 1;
        }
        let gone: Vec<K> = self
            .keys()
            .filter(|k| !columns.iter().any(|(c, _)| c == k))
            .collect();
        for k in gone {
            self.remove(k);
        }
        for &(k, col) in columns {
            self.join(k, col);
        }
    }

    /// The least-squares fit with the columns in `columns`' order (the order
    /// [`stats::lstsq`] would be given them, and the order of [`Fit::coefficients`]): from
    /// the factorisation when it holds exactly these columns and the design is trusted,
    /// otherwise `lstsq(columns, y)` itself.
    pub fn fit(&mut self, columns: &[(K, &[f64])]) -> Fit {
        if let Some(fit) = self.updated_fit(columns) {
            self.counts.updated += 1;
            return fit;
        }
        self.counts.exact += 1;
        let cols: Vec<&[f64]> = columns.iter().map(|c| c.1).collect();
        lstsq(&cols, &self.y)
    }

    fn updated_fit(&self, columns: &[(K, &[f64])]) -> Option<Fit> {
        let n = self.n();
        let p = columns.len() + 1;
        // lstsq's first stage needs a tall problem; a short one is solved whole there.
        if self.broken || self.keys.len() + self.dependent.len() != p || n <= 2 * (p + 1) {
            return None;
        }
        let index: HashMap<K, usize> = self
            .keys
            .iter()
            .enumerate()
            .filter_map(|(i, k)| k.map(|k| (k, i)))
            .collect();
        // `order[t]`: the factor position of the t-th independent column in the caller's
        // order; `at[t]`: its place among the coefficients.
        let (mut order, mut at) = (vec![0], vec![0]);
        for (t, (k, _)) in columns.iter().enumerate() {
            match index.get(k) {
                Some(&i) => {
                    order.push(i);
                    at.push(t + 1);
                }
                None if self.dependent.iter().any(|d| d.0 == *k) => {}
                None => return None,
            }
        }
        let m = order.len();
        let r = Mat::<f64>::from_fn(m, m, |i, t| self.r[i][order[t]]);
        let (z, perm, rank, tail, r_min) = pivoted_solve(r, &self.c);
        if rank < order.len() || r_min.is_nan() || r_min <= TRUSTED_DIAGONAL * 2.0 {
            // r00 is the intercept's norm, 2: the first pivot.
            return None;
        }
        let mut beta = vec![0.0; p];
        for (i, &zi) in z.iter().enumerate().take(rank) {
            let s = self.scale[order[perm[i]]];
            beta[at[perm[i]]] = zi / s;
        }
        let rss = sum4(n, |i| self.resid[i] * self.resid[i]) + tail;
        Some(Fit {
            intercept: beta[0],
            coefficients: beta[1..].to_vec(),
            rank,
            rss,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn rel(a: &[f64], b: &[f64]) -> f64 {
        let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
        let den: f64 = b.iter().map(|y| y * y).sum();
        (num / den.max(1e-300)).sqrt()
    }

    fn coefs(f: &Fit) -> Vec<f64> {
        std::iter::once(f.intercept)
            .chain(f.coefficients.iter().copied())
            .collect()
    }

    /// Random joins and removals, every fit against lstsq's on the same columns.
    #[test]
    fn updates_agree_with_the_exact_fit() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 2000;
        let pool: Vec<Vec<f64>> = (0..30)
            .map(|k| {
                (0..n)
                    .map(|i| {
                        let t = i as f64 / n as f64;
                        (t * (k + 1) as f64).sin() * (1.0 + k as f64) + rng.random::<f64>() * 0.3
                    })
                    .collect()
            })
            .collect();
        let y: Vec<f64> = (0..n)
            .map(|i| pool[3][i] - 0.5 * pool[7][i] + rng.random::<f64>())
            .collect();
        let mut fit = UpdatingFit::<usize>::new(&y);
        let mut members: Vec<usize> = vec![0, 1, 2];
        for step in 0..200 {
            if rng.random_range(0..2) == 0 && members.len() > 1 {
                members.remove(rng.random_range(0..members.len()));
            }
            if members.len() < 14 {
                let k = rng.random_range(0..pool.len());
                if !members.contains(&k) {
                    members.insert(rng.random_range(0..=members.len()), k);
                }
            }
            let cols: Vec<(usize, &[f64])> =
                members.iter().map(|&k| (k, pool[k].as_slice())).collect();
            fit.set_columns(&cols);
            let got = fit.fit(&cols);
            let plain: Vec<&[f64]> = cols.iter().map(|c| c.1).collect();
            let want = lstsq(&plain, &y);
            assert_eq!(got.rank, want.rank, "step {step}");
            let e = rel(&coefs(&got), &coefs(&want));
            assert!(e < 1e-11, "step {step}: coefficients {e:e} apart");
            assert!(
                (got.rss - want.rss).abs() <= 1e-11 * want.rss,
                "step {step}: rss {} against {}",
                got.rss,
                want.rss
            );
        }
        assert!(fit.counts.updated > 150, "{:?}", fit.counts);
        assert!(fit.counts.removed > 50, "{:?}", fit.counts);
    }

    /// A copy of a column and a constant are dependent: coefficient 0, the rank and the
    /// fitted values lstsq's; when the column they copy leaves, the copy joins in its place.
    #[test]
    fn dependent_columns_get_coefficient_zero() {
        let n = 500;
        let x1: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let x2: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
        let dup: Vec<f64> = x1.iter().map(|v| 3.0 * v).collect();
        let constant = vec![4.0; n];
        let y: Vec<f64> = (0..n).map(|i| 1.0 + 2.0 * x1[i] - x2[i]).collect();
        let mut fit = UpdatingFit::<u8>::new(&y);
        let cols: Vec<(u8, &[f64])> = vec![(1, &x1), (2, &x2), (3, &dup), (4, &constant)];
        fit.set_columns(&cols);
        let got = fit.fit(&cols);
        let plain: Vec<&[f64]> = cols.iter().map(|c| c.1).collect();
        let want = lstsq(&plain, &y);
        assert_eq!(fit.counts.updated, 1);
        assert_eq!((got.rank, want.rank), (3, 3));
        assert_eq!(&got.coefficients[2..], &[0.0, 0.0]);
        let predict = |f: &Fit, i: usize| {
            f.intercept + (0..4).map(|j| f.coefficients[j] * plain[j][i]).sum::<f64>()
        };
        for i in 0..n {
            assert!((predict(&got, i) - predict(&want, i)).abs() < 1e-12);
        }
        // x1 leaves: its copy takes its place, with coefficient 2/3.
        let cols: Vec<(u8, &[f64])> = vec![(2, &x2), (3, &dup), (4, &constant)];
        fit.set_columns(&cols);
        let got = fit.fit(&cols);
        assert_eq!(fit.counts.updated, 2);
        assert!((got.intercept - 1.0).abs() < 1e-12);
        assert!((got.coefficients[0] + 1.0).abs() < 1e-12);
        assert!((got.coefficients[1] - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(got.coefficients[2], 0.0);
        assert!(got.rss < 1e-20);
    }

    /// A column nearly, but not clearly, dependent on the others: the exact fit answers, and
    /// the next change rebuilds the factorisation.
    #[test]
    fn a_nearly_dependent_column_falls_back_to_the_exact_fit() {
        let n = 400;
        let x1: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
        let x2: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
        let near: Vec<f64> = (0..n)
            .map(|i| x1[i] + 1e-9 * ((i * 7919) % 13) as f64)
            .collect();
        let y: Vec<f64> = (0..n).map(|i| x1[i] - x2[i]).collect();
        let mut fit = UpdatingFit::<u8>::new(&y);
        let cols: Vec<(u8, &[f64])> = vec![(1, &x1), (2, &x2), (3, &near)];
        fit.set_columns(&cols);
        let plain: Vec<&[f64]> = cols.iter().map(|c| c.1).collect();
        assert_eq!(fit.fit(&cols), lstsq(&plain, &y));
        assert_eq!(fit.counts.exact, 1);
        let cols = &cols[..2];
        fit.set_columns(cols);
        fit.fit(cols);
        assert_eq!((fit.counts.rebuilt, fit.counts.updated), (1, 1));
    }

    /// A short problem (not tall enough for lstsq's first stage) is solved exactly.
    #[test]
    fn a_short_problem_is_solved_exactly() {
        let y = [1.0, 2.0, 0.5, 4.0, 3.0];
        let x = [0.5, 1.5, 0.25, 3.0, 2.0];
        let mut fit = UpdatingFit::<u8>::new(&y);
        let cols: Vec<(u8, &[f64])> = vec![(0, &x)];
        fit.set_columns(&cols);
        assert_eq!(fit.fit(&cols), lstsq(&[&x], &y));
        assert_eq!(fit.counts.exact, 1);
    }
}
