//! The protected logarithms over a slice, four lanes at a time: the same correctly rounded
//! IEEE-754 operations as [`super::portable64`]'s `ln`, `log2` and `log10`, in the same
//! order, so every element gets the bits the scalar function gives it.
//!
//! A column of feature values is evaluated over every data row (the evolution) and every
//! lockstep row (the rollouts), and fdlibm's logarithm is a division and some thirty
//! dependent operations without a branch once its argument is a positive normal number.
//! Four such arguments go through the kernel together, which the compiler turns into vector
//! instructions (x86-64's baseline SSE2: two lanes per instruction).
//! A group with any other argument (below the protection threshold, 1, infinite or NaN)
//! goes through the scalar function element by element. No fused multiply-add is ever used:
//! Rust does not contract `a * b + c`.

use super::PROTECT_EPS;

/// Which logarithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Log {
    /// Natural.
    Ln,
    /// Base 2.
    Log2,
    /// Base 10.
    Log10,
}

impl Log {
    /// The scalar protected logarithm ([`super::protected_ln`] and its kin).
    #[inline(always)]
    fn scalar(self, a: f64) -> f64 {
        match self {
            Log::Ln => super::protected_ln(a),
            Log::Log2 => super::protected_log2(a),
            Log::Log10 => super::protected_log10(a),
        }
    }
}

const LANES: usize = 4;

/// The fdlibm logarithm of four positive normal numbers other than 1 (`portable64::ln`,
/// `log2` and `log10` after their special cases), lane by lane.
#[inline(always)]
fn kernel(log: Log, x: [f64; LANES]) -> [f64; LANES] {
    const LG1: f64 = f64::from_bits(0x3fe5_5555_5555_5593);
    const LG2: f64 = f64::from_bits(0x3fd9_9999_9997_fa04);
    const LG3: f64 = f64::from_bits(0x3fd2_4924_9422_9359);
    const LG4: f64 = f64::from_bits(0x3fcc_71c5_1d8e_78af);
    const LG5: f64 = f64::from_bits(0x3fc7_4664_96cb_03de);
    const LG6: f64 = f64::from_bits(0x3fc3_9a09_d078_c69f);
    const LG7: f64 = f64::from_bits(0x3fc2_f112_df3e_5244);
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    const IVLN2HI: f64 = f64::from_bits(0x3ff7_1547_6520_0000);
    const IVLN2LO: f64 = f64::from_bits(0x3de7_05fc_2eef_a200);
    const IVLN10HI: f64 = f64::from_bits(0x3fdb_cb7b_1520_0000);
    const IVLN10LO: f64 = f64::from_bits(0x3dbb_9438_ca9a_add5);
    const LOG10_2HI: f64 = f64::from_bits(0x3fd3_4413_509f_6000);
    const LOG10_2LO: f64 = f64::from_bits(0x3d59_fef3_11f1_2b36);
    let mut out = [0.0; LANES];
    for l in 0..LANES {
        // portable64::log_reduce without its subnormal branch.
        let bits = x[l].to_bits();
        let mut hx = (bits >> 32) as u32;
        let mut k = (hx >> 20) as i32 - 1023;
        hx &= 0x000f_ffff;
        let i = (hx + 0x0009_5f64) & 0x0010_0000;
        let m = f64::from_bits((u64::from(hx | (i ^ 0x3ff0_0000)) << 32) | (bits & 0xffff_ffff));
        k += (i >> 20) as i32;
        let f = m - 1.0;
        // portable64::k_log1p.
        let s = f / (2.0 + f);
        let z = s * s;
        let w = z * z;
        let t1 = w * (LG2 + w * (LG4 + w * LG6));
        let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
        let hfsq = 0.5 * f * f;
        let r = s * (hfsq + (t2 + t1));
        let y = f64::from(k);
        out[l] = match log {
            Log::Ln => (((r + y * LN2_LO) - hfsq) + f) + y * LN2_HI,
            Log::Log2 => {
                let hi = f64::from_bits((f - hfsq).to_bits() & 0xffff_ffff_0000_0000);
                let lo = ((f - hi) - hfsq) + r;
                let val_hi = hi * IVLN2HI;
                let mut val_lo = (lo + hi) * IVLN2LO + lo * IVLN2HI;
                let w = y + val_hi;
                val_lo += (y - w) + val_hi;
                val_lo + w
            }
            Log::Log10 => {
                let hi = f64::from_bits((f - hfsq).to_bits() & 0xffff_ffff_0000_0000);
                let lo = ((f - hi) - hfsq) + r;
                let val_hi = hi * IVLN10HI;
                let y2 = y * LOG10_2HI;
                let mut val_lo = (y * LOG10_2LO + (lo + hi) * IVLN10LO) + lo * IVLN10HI;
                let w = y2 + val_hi;
                val_lo += (y2 - w) + val_hi;
                val_lo + w
            }
        };
    }
    out
}

/// Whether the kernel takes `m` (an absolute value): at least the protection threshold
/// (so normal and positive), finite, and not 1 (where the scalar functions return 0 first).
#[inline(always)]
fn in_kernel(m: f64) -> bool {
    (PROTECT_EPS..f64::INFINITY).contains(&m) && m != 1.0
}

#[inline(always)]
fn map(log: Log, a: &[f64], out: &mut [f64]) {
    let mut groups = a.chunks_exact(LANES);
    let mut outs = out.chunks_exact_mut(LANES);
    for (x, o) in (&mut groups).zip(&mut outs) {
        let m = [x[0].abs(), x[1].abs(), x[2].abs(), x[3].abs()];
        if m.iter().all(|&m| in_kernel(m)) {
            o.copy_from_slice(&kernel(log, m));
        } else {
            for (o, &x) in o.iter_mut().zip(x) {
                *o = log.scalar(x);
            }
        }
    }
    for (o, &x) in outs.into_remainder().iter_mut().zip(groups.remainder()) {
        *o = log.scalar(x);
    }
}

/// `out[i] = ` the protected logarithm of `a[i]`, with the bits of the scalar function.
pub(crate) fn protected_log_slice(log: Log, a: &[f64], out: &mut [f64]) {
    debug_assert_eq!(a.len(), out.len());
    map(log, a, out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(values: &[f64]) {
        for log in [Log::Ln, Log::Log2, Log::Log10] {
            let mut out = vec![0.0; values.len()];
            protected_log_slice(log, values, &mut out);
            for (&x, o) in values.iter().zip(&out) {
                let want = log.scalar(x);
                assert_eq!(
                    o.to_bits(),
                    want.to_bits(),
                    "{log:?}({x:e}): {o:e} vs {want:e}"
                );
            }
        }
    }

    #[test]
    fn every_lane_gets_the_bits_of_the_scalar_logarithm() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        // Random bit patterns (every exponent, sign, NaN and infinity), then values a few
        // ulps from 1, the threshold, powers of two and the reduction's split at sqrt(2).
        let mut values: Vec<f64> = (0..40_000).map(|_| f64::from_bits(next())).collect();
        for _ in 0..40_000 {
            let near = match next() % 4 {
                0 => 1.0,
                1 => PROTECT_EPS,
                2 => 2f64.powi((next() % 60) as i32 - 30),
                _ => std::f64::consts::SQRT_2,
            };
            let ulps = (next() % 17) as i64 - 8;
            values.push(f64::from_bits((near.to_bits() as i64 + ulps) as u64));
            values.push((next() % 2_000_000) as f64 / 1000.0 - 1000.0);
        }
        values.extend([
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ]);
        values.extend([
            f64::MIN_POSITIVE,
            f64::MAX,
            -f64::MAX,
            1e-6,
            f64::from_bits(PROTECT_EPS.to_bits() - 1),
        ]);
        // Every offset, so each value is tried in every lane and in the remainder.
        for start in 0..LANES {
            check(&values[start..]);
        }
    }
}
