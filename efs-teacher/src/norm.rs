//! Observation normalisation: `(obs − mean) / std`, frozen after estimation and stored in
//! the teacher's card.

use serde::{Deserialize, Serialize};

/// A per-component affine normalisation of observations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObsNorm {
    /// Subtracted from each component.
    pub mean: Vec<f64>,
    /// Each centred component is divided by this (always > 0).
    pub std: Vec<f64>,
    /// How the numbers were obtained.
    #[serde(default)]
    pub source: String,
}

impl ObsNorm {
    /// The smallest standard deviation used: a component that barely varies (the IB's fixed
    /// setpoint) is only centred.
    pub const MIN_STD: f64 = 1e-6;

    /// The identity (mean 0, std 1).
    pub fn identity(dim: usize) -> ObsNorm {
        ObsNorm {
            mean: vec![0.0; dim],
            std: vec![1.0; dim],
            source: "none".into(),
        }
    }

    /// Mean and population standard deviation of `rows` (each of length `dim`); a standard
    /// deviation below [`ObsNorm::MIN_STD`] becomes 1.
    pub fn estimate(rows: &[Vec<f64>], dim: usize, source: &str) -> ObsNorm {
        let n = rows.len().max(1) as f64;
        let mut mean = vec![0.0; dim];
        for r in rows {
            for (m, x) in mean.iter_mut().zip(r) {
                *m += x;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n);
        let mut var = vec![0.0; dim];
        for r in rows {
            for ((v, x), m) in var.iter_mut().zip(r).zip(&mean) {
                *v += (x - m) * (x - m);
            }
        }
        let std = var
            .iter()
            .map(|v| {
                let s = (v / n).sqrt();
                if s < Self::MIN_STD { 1.0 } else { s }
            })
            .collect();
        ObsNorm {
            mean,
            std,
            source: source.into(),
        }
    }

    /// Maps the box `[low, high]` onto `[−1, 1]`: mean the midpoint, std the half-width.
    pub fn from_bounds(low: &[f64], high: &[f64]) -> Result<ObsNorm, crate::TeacherError> {
        if low.len() != high.len()
            || low
                .iter()
                .zip(high)
                .any(|(l, h)| !(l < h && l.is_finite() && h.is_finite()))
        {
            return Err(crate::TeacherError::Config(
                "observation bounds need finite low < high for every component".into(),
            ));
        }
        Ok(ObsNorm {
            mean: low.iter().zip(high).map(|(l, h)| 0.5 * (l + h)).collect(),
            std: low.iter().zip(high).map(|(l, h)| 0.5 * (h - l)).collect(),
            source: "the observation space's bounds mapped onto [-1, 1]".into(),
        })
    }

    /// The dimension.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Checks lengths and values.
    pub fn check(&self, dim: usize) -> Result<(), String> {
        if self.mean.len() != dim || self.std.len() != dim {
            return Err(format!(
                "obs_norm has {} means and {} stds for {dim} observations",
                self.mean.len(),
                self.std.len()
            ));
        }
        if self.mean.iter().any(|m| !m.is_finite())
            || self.std.iter().any(|s| !(s.is_finite() && *s > 0.0))
        {
            return Err("obs_norm: means must be finite and stds finite and > 0".into());
        }
        Ok(())
    }

    /// Normalises `obs` into `out` as f32 (the network's input type).
    pub fn apply(&self, obs: &[f64], out: &mut Vec<f32>) {
        out.clear();
        out.extend(
            obs.iter()
                .zip(&self.mean)
                .zip(&self.std)
                .map(|((x, m), s)| ((x - m) / s) as f32),
        );
    }
}
