//! Sources of the simulator's random draws (SPEC §6).
//!
//! The simulator asks an [`IbDraws`] implementation for each random number at the point
//! where the original draws it, naming the draw with an [`IbDraw`] slot. Two sources are
//! provided:
//!
//! * [`IbRng`]: a live, seeded generator (xoshiro256++ seeded through SplitMix64, with
//!   explicit transforms for each distribution). It cannot reproduce the original's
//!   MT19937 stream, only its distributions.
//! * [`IbRecordedDraws`]: the draws recorded in one row of a golden CSV file, handed out in
//!   order and checked against the simulator's requests.

use std::convert::Infallible;
use std::fmt;

/// The random draws of one simulator step, named after their golden-CSV columns. The
/// order of the variants is the order of SPEC §6.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum IbDraw {
    /// S1: setpoint sequence length, integer in 1..=99 (`d_sp_len`).
    SpLen,
    /// S2: U[0,1) giving the setpoint rate (`d_sp_u_rate`).
    SpRate,
    /// S3: U[0,1) deciding a zero rate (`d_sp_u_zero`).
    SpZero,
    /// S4: U[0,1) deciding a rate flip at the setpoint bounds (`d_sp_flip_u`).
    SpFlip,
    /// 1: Exp(mean 0.1), gain fatigue noise (`d_exp_g`).
    ExpG,
    /// 2: Exp(mean 0.1), velocity fatigue noise (`d_exp_v`).
    ExpV,
    /// 3: U[0,1), gain fatigue noise (`d_unif_g`).
    UnifG,
    /// 4: U[0,1), velocity fatigue noise (`d_unif_v`).
    UnifV,
    /// 5: Bernoulli, gain fatigue noise (`d_bern_g`).
    BernG,
    /// 6: Bernoulli, velocity fatigue noise (`d_bern_v`).
    BernV,
    /// 7: N(2.4, 0.4²), only when a fatigue latent is saturated (`d_alpha_normal`).
    AlphaNormal,
    /// 8: N(0, 1), consumption noise (`d_cons_normal`).
    ConsNormal,
}

impl IbDraw {
    /// The golden-CSV column holding this draw.
    pub fn column(self) -> &'static str {
        match self {
            IbDraw::SpLen => "d_sp_len",
            IbDraw::SpRate => "d_sp_u_rate",
            IbDraw::SpZero => "d_sp_u_zero",
            IbDraw::SpFlip => "d_sp_flip_u",
            IbDraw::ExpG => "d_exp_g",
            IbDraw::ExpV => "d_exp_v",
            IbDraw::UnifG => "d_unif_g",
            IbDraw::UnifV => "d_unif_v",
            IbDraw::BernG => "d_bern_g",
            IbDraw::BernV => "d_bern_v",
            IbDraw::AlphaNormal => "d_alpha_normal",
            IbDraw::ConsNormal => "d_cons_normal",
        }
    }
}

impl fmt::Display for IbDraw {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.column())
    }
}

/// A source of the simulator's random numbers. Each method receives the slot of the draw
/// (which a live generator may ignore) and the distribution's parameters.
pub trait IbDraws {
    /// The error a draw can fail with ([`Infallible`] for live generators).
    type Error;
    /// An exponential draw with mean (scale) `scale`.
    fn exponential(&mut self, slot: IbDraw, scale: f64) -> Result<f64, Self::Error>;
    /// A uniform draw in [0, 1).
    fn uniform(&mut self, slot: IbDraw) -> Result<f64, Self::Error>;
    /// A Bernoulli draw that is `true` with probability `q`.
    fn bernoulli(&mut self, slot: IbDraw, q: f64) -> Result<bool, Self::Error>;
    /// A normal draw with mean `mean` and standard deviation `std`.
    fn normal(&mut self, slot: IbDraw, mean: f64, std: f64) -> Result<f64, Self::Error>;
    /// A standard normal draw.
    fn std_normal(&mut self, slot: IbDraw) -> Result<f64, Self::Error>;
    /// A uniform integer in `lo..=hi`.
    fn integer(&mut self, slot: IbDraw, lo: u32, hi: u32) -> Result<u32, Self::Error>;
}

/// The live generator: xoshiro256++ (Blackman and Vigna) seeded from a `u64` through
/// SplitMix64.
///
/// Transforms: uniform `u = (x >> 11)·2⁻⁵³` ∈ [0, 1); exponential `−scale·ln(1 − u)`
/// (computed as `−scale·ln_1p(−u)`); normal by Box–Muller `√(−2 ln(1 − u₁))·cos(2π u₂)`
/// with two fresh uniforms per draw (nothing is cached, so the state is just the four
/// words); Bernoulli `u < q`; integers by Lemire's unbiased multiply-and-reject.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IbRng {
    s: [u64; 4],
}

impl IbRng {
    /// A generator seeded from `seed` (the four state words are successive SplitMix64
    /// outputs, which are never all zero).
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut x = seed;
        let mut next = || {
            let z = crate::seeds::splitmix(x);
            x = x.wrapping_add(crate::seeds::SPLITMIX_GAMMA);
            z
        };
        IbRng {
            s: [next(), next(), next(), next()],
        }
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[0].wrapping_add(s[3]).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniform double in [0, 1) with 53 random bits.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform integer in `0..n` (`n > 0`), without modulo bias (Lemire 2019).
    #[inline]
    pub fn below(&mut self, n: u64) -> u64 {
        debug_assert!(n > 0);
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = u128::from(self.next_u64()) * u128::from(n);
            if (m as u64) >= threshold {
                return (m >> 64) as u64;
            }
        }
    }

    /// A standard normal by Box–Muller (two uniforms).
    #[inline]
    fn box_muller(&mut self) -> f64 {
        let u1 = self.next_f64();
        let u2 = self.next_f64();
        (-2.0 * (-u1).ln_1p()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

impl IbDraws for IbRng {
    type Error = Infallible;

    #[inline]
    fn exponential(&mut self, _slot: IbDraw, scale: f64) -> Result<f64, Infallible> {
        Ok(-scale * (-self.next_f64()).ln_1p())
    }

    #[inline]
    fn uniform(&mut self, _slot: IbDraw) -> Result<f64, Infallible> {
        Ok(self.next_f64())
    }

    #[inline]
    fn bernoulli(&mut self, _slot: IbDraw, q: f64) -> Result<bool, Infallible> {
        Ok(self.next_f64() < q)
    }

    #[inline]
    fn normal(&mut self, _slot: IbDraw, mean: f64, std: f64) -> Result<f64, Infallible> {
        Ok(mean + std * self.box_muller())
    }

    #[inline]
    fn std_normal(&mut self, _slot: IbDraw) -> Result<f64, Infallible> {
        Ok(self.box_muller())
    }

    #[inline]
    fn integer(&mut self, _slot: IbDraw, lo: u32, hi: u32) -> Result<u32, Infallible> {
        let n = u64::from(hi.saturating_sub(lo)) + 1;
        Ok(lo + self.below(n) as u32)
    }
}

/// The three draws of a new setpoint sequence (S1–S3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IbSeqDraws {
    /// S1: the sequence length, 1..=99.
    pub len: u32,
    /// S2: the rate uniform.
    pub u_rate: f64,
    /// S3: the zero-rate uniform.
    pub u_zero: f64,
}

/// Every draw recorded for one step (one golden-CSV row). Conditional draws are `None`
/// when the recording says they did not happen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IbDrawRecord {
    /// S1–S3, present iff `d_sp_newseq` = 1.
    pub sp_newseq: Option<IbSeqDraws>,
    /// S4, present iff `d_sp_flip_drawn` = 1.
    pub sp_flip_u: Option<f64>,
    /// Draw 1 (`d_exp_g`).
    pub exp_g: f64,
    /// Draw 2 (`d_exp_v`).
    pub exp_v: f64,
    /// Draw 3 (`d_unif_g`).
    pub unif_g: f64,
    /// Draw 4 (`d_unif_v`).
    pub unif_v: f64,
    /// Draw 5 (`d_bern_g`).
    pub bern_g: bool,
    /// Draw 6 (`d_bern_v`).
    pub bern_v: bool,
    /// Draw 7, present iff `d_alpha_drawn` = 1: the N(2.4, 0.4²) value itself.
    pub alpha_normal: Option<f64>,
    /// Draw 8 (`d_cons_normal`).
    pub cons_normal: f64,
}

/// A draw request that does not match the recording.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IbDrawError {
    /// The simulator asked for a draw that the recording does not have (any more).
    #[error(
        "the simulator asked for draw `{requested}`, which the recording does not have{}",
        next.map(|n| format!(" (next recorded draw: `{n}`)")).unwrap_or_default()
    )]
    NotRecorded {
        /// The requested draw.
        requested: IbDraw,
        /// The next unconsumed recorded draw, if any.
        next: Option<IbDraw>,
    },
    /// The simulator asked for a recorded draw before an earlier recorded one.
    #[error(
        "the simulator asked for draw `{requested}` while the next recorded draw is `{expected}`"
    )]
    OutOfOrder {
        /// The requested draw.
        requested: IbDraw,
        /// The next unconsumed recorded draw.
        expected: IbDraw,
    },
    /// The step ended without consuming a recorded draw.
    #[error("the recorded draw `{0}` was not consumed by the simulator")]
    NotConsumed(IbDraw),
    /// A recorded integer draw lies outside the requested range.
    #[error("the recorded draw `{slot}` = {value} is outside the requested range {lo}..={hi}")]
    OutOfRange {
        /// The draw.
        slot: IbDraw,
        /// The recorded value.
        value: f64,
        /// The lower bound requested.
        lo: u32,
        /// The upper bound requested.
        hi: u32,
    },
}

/// Replays the draws of one recorded step in order (SPEC §6.2).
///
/// Each request must name the next recorded draw; conditional draws (S1–S4, 7) must be
/// requested exactly when the record has them. After the step, [`IbRecordedDraws::finish`]
/// reports a recorded draw that was never requested. Bernoulli draws return the recorded
/// outcome whatever the probability.
#[derive(Debug, Clone, PartialEq)]
pub struct IbRecordedDraws {
    queue: [(IbDraw, f64); 12],
    len: usize,
    pos: usize,
}

impl IbRecordedDraws {
    /// The queue of `record`'s draws in the order of SPEC §6.1.
    pub fn new(record: &IbDrawRecord) -> Self {
        let mut queue = [(IbDraw::ConsNormal, 0.0); 12];
        let mut len = 0;
        let mut push = |slot: IbDraw, value: f64| {
            queue[len] = (slot, value);
            len += 1;
        };
        if let Some(seq) = record.sp_newseq {
            push(IbDraw::SpLen, f64::from(seq.len));
            push(IbDraw::SpRate, seq.u_rate);
            push(IbDraw::SpZero, seq.u_zero);
        }
        if let Some(u) = record.sp_flip_u {
            push(IbDraw::SpFlip, u);
        }
        push(IbDraw::ExpG, record.exp_g);
        push(IbDraw::ExpV, record.exp_v);
        push(IbDraw::UnifG, record.unif_g);
        push(IbDraw::UnifV, record.unif_v);
        push(IbDraw::BernG, if record.bern_g { 1.0 } else { 0.0 });
        push(IbDraw::BernV, if record.bern_v { 1.0 } else { 0.0 });
        if let Some(y) = record.alpha_normal {
            push(IbDraw::AlphaNormal, y);
        }
        push(IbDraw::ConsNormal, record.cons_normal);
        IbRecordedDraws { queue, len, pos: 0 }
    }

    /// The recorded draws not consumed yet, in order.
    pub fn remaining(&self) -> impl Iterator<Item = IbDraw> + '_ {
        self.queue[self.pos..self.len].iter().map(|&(slot, _)| slot)
    }

    /// Checks that every recorded draw was consumed.
    pub fn finish(&self) -> Result<(), IbDrawError> {
        match self.remaining().next() {
            Some(slot) => Err(IbDrawError::NotConsumed(slot)),
            None => Ok(()),
        }
    }

    fn take(&mut self, requested: IbDraw) -> Result<f64, IbDrawError> {
        let pending = &self.queue[self.pos..self.len];
        match pending.first() {
            Some(&(slot, value)) if slot == requested => {
                self.pos += 1;
                Ok(value)
            }
            next => {
                if pending.iter().any(|&(slot, _)| slot == requested) {
                    Err(IbDrawError::OutOfOrder {
                        requested,
                        expected: pending[0].0,
                    })
                } else {
                    Err(IbDrawError::NotRecorded {
                        requested,
                        next: next.map(|&(slot, _)| slot),
                    })
                }
            }
        }
    }
}

impl IbDraws for IbRecordedDraws {
    type Error = IbDrawError;

    fn exponential(&mut self, slot: IbDraw, _scale: f64) -> Result<f64, IbDrawError> {
        self.take(slot)
    }

    fn uniform(&mut self, slot: IbDraw) -> Result<f64, IbDrawError> {
        self.take(slot)
    }

    fn bernoulli(&mut self, slot: IbDraw, _q: f64) -> Result<bool, IbDrawError> {
        Ok(self.take(slot)? != 0.0)
    }

    fn normal(&mut self, slot: IbDraw, _mean: f64, _std: f64) -> Result<f64, IbDrawError> {
        self.take(slot)
    }

    fn std_normal(&mut self, slot: IbDraw) -> Result<f64, IbDrawError> {
        self.take(slot)
    }

    fn integer(&mut self, slot: IbDraw, lo: u32, hi: u32) -> Result<u32, IbDrawError> {
        let value = self.take(slot)?;
        if value.fract() == 0.0 && value >= f64::from(lo) && value <= f64::from(hi) {
            Ok(value as u32)
        } else {
            Err(IbDrawError::OutOfRange {
                slot,
                value,
                lo,
                hi,
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record() -> IbDrawRecord {
        IbDrawRecord {
            sp_newseq: None,
            sp_flip_u: None,
            exp_g: 0.1,
            exp_v: 0.2,
            unif_g: 0.3,
            unif_v: 0.4,
            bern_g: true,
            bern_v: false,
            alpha_normal: Some(2.5),
            cons_normal: -1.0,
        }
    }

    #[test]
    fn recorded_draws_come_in_order_and_are_checked() {
        let mut d = IbRecordedDraws::new(&record());
        assert_eq!(d.exponential(IbDraw::ExpG, 0.1), Ok(0.1));
        assert_eq!(
            d.uniform(IbDraw::UnifG),
            Err(IbDrawError::OutOfOrder {
                requested: IbDraw::UnifG,
                expected: IbDraw::ExpV
            })
        );
        assert_eq!(d.exponential(IbDraw::ExpV, 0.1), Ok(0.2));
        assert_eq!(
            d.uniform(IbDraw::SpFlip),
            Err(IbDrawError::NotRecorded {
                requested: IbDraw::SpFlip,
                next: Some(IbDraw::UnifG)
            })
        );
        assert_eq!(d.uniform(IbDraw::UnifG), Ok(0.3));
        assert_eq!(d.uniform(IbDraw::UnifV), Ok(0.4));
        assert_eq!(d.bernoulli(IbDraw::BernG, 0.001), Ok(true));
        assert_eq!(d.bernoulli(IbDraw::BernV, 0.999), Ok(false));
        assert_eq!(
            d.finish(),
            Err(IbDrawError::NotConsumed(IbDraw::AlphaNormal))
        );
        assert_eq!(d.normal(IbDraw::AlphaNormal, 2.4, 0.4), Ok(2.5));
        assert_eq!(d.std_normal(IbDraw::ConsNormal), Ok(-1.0));
        assert_eq!(d.finish(), Ok(()));
        assert!(matches!(
            d.std_normal(IbDraw::ConsNormal),
            Err(IbDrawError::NotRecorded { next: None, .. })
        ));
    }

    #[test]
    fn recorded_integer_is_range_checked() {
        let mut r = record();
        r.sp_newseq = Some(IbSeqDraws {
            len: 100,
            u_rate: 0.5,
            u_zero: 0.5,
        });
        let mut d = IbRecordedDraws::new(&r);
        assert!(matches!(
            d.integer(IbDraw::SpLen, 1, 99),
            Err(IbDrawError::OutOfRange { .. })
        ));
    }

    #[test]
    fn live_generator_is_reproducible() {
        let mut a = IbRng::seed_from_u64(7);
        let mut b = IbRng::seed_from_u64(7);
        let mut c = IbRng::seed_from_u64(8);
        let xa: Vec<u64> = (0..8).map(|_| a.next_u64()).collect();
        let xb: Vec<u64> = (0..8).map(|_| b.next_u64()).collect();
        let xc: Vec<u64> = (0..8).map(|_| c.next_u64()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    /// Sample moments of the live transforms against the exact ones, with tolerances of
    /// about five standard errors for n = 200 000.
    #[test]
    fn live_distributions_have_the_right_moments() {
        let n = 200_000;
        let mut r = IbRng::seed_from_u64(12345);
        let mean_var = |xs: &[f64]| {
            let m = xs.iter().sum::<f64>() / xs.len() as f64;
            let v = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (xs.len() - 1) as f64;
            (m, v)
        };
        let u: Vec<f64> = (0..n).map(|_| r.uniform(IbDraw::UnifG).unwrap()).collect();
        assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
        let (m, v) = mean_var(&u);
        assert!((m - 0.5).abs() < 0.0033, "uniform mean {m}");
        assert!((v - 1.0 / 12.0).abs() < 0.0015, "uniform var {v}");

        let e: Vec<f64> = (0..n)
            .map(|_| r.exponential(IbDraw::ExpG, 0.1).unwrap())
            .collect();
        assert!(e.iter().all(|&x| x >= 0.0 && x.is_finite()));
        let (m, v) = mean_var(&e);
        assert!((m - 0.1).abs() < 0.0012, "exp mean {m}");
        assert!((v - 0.01).abs() < 0.0005, "exp var {v}");

        let z: Vec<f64> = (0..n)
            .map(|_| r.normal(IbDraw::AlphaNormal, 2.4, 0.4).unwrap())
            .collect();
        let (m, v) = mean_var(&z);
        assert!((m - 2.4).abs() < 0.0045, "normal mean {m}");
        assert!((v - 0.16).abs() < 0.0025, "normal var {v}");
        let z: Vec<f64> = (0..n)
            .map(|_| r.std_normal(IbDraw::ConsNormal).unwrap())
            .collect();
        let (m, v) = mean_var(&z);
        assert!(m.abs() < 0.012, "std normal mean {m}");
        assert!((v - 1.0).abs() < 0.016, "std normal var {v}");
        let beyond2 = z.iter().filter(|x| x.abs() > 2.0).count() as f64 / n as f64;
        assert!((beyond2 - 0.0455).abs() < 0.0025, "P(|z|>2) {beyond2}");

        let hits = (0..n)
            .filter(|_| r.bernoulli(IbDraw::BernG, 0.3).unwrap())
            .count() as f64
            / n as f64;
        assert!((hits - 0.3).abs() < 0.0052, "bernoulli {hits}");

        let mut counts = [0usize; 100];
        for _ in 0..n {
            let k = r.integer(IbDraw::SpLen, 1, 99).unwrap();
            assert!((1..=99).contains(&k));
            counts[k as usize] += 1;
        }
        let expected = n as f64 / 99.0;
        for (k, &c) in counts.iter().enumerate().skip(1) {
            assert!(
                (c as f64 - expected).abs() < 5.0 * expected.sqrt(),
                "integer {k}: {c}"
            );
        }
    }
}
