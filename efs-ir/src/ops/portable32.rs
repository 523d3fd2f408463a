//! Portable binary32 elementary functions: `sinf`, `cosf`, `expf`, `lnf`, `log2f`, `log10f`,
//! `cbrtf` and `sqrtf`, written in plain IEEE-754 binary32 arithmetic (`+ - * /`, comparisons)
//! plus integer bit manipulation: no binary64, no fused multiply-add, no library calls. The same
//! algorithms are written in C (`templates/c/portable_f32.c`) and Python
//! (`templates/python/portable_f32.py`) and give identical bits on every platform; every
//! result is within 1 ulp of the correctly rounded value over all 2^32 inputs (checked
//! exhaustively during development, see `tests/accuracy_f32.rs`).
//!
//! Origins. The polynomial kernels and the exp/log/cbrt/sqrt algorithms are those of fdlibm's
//! float versions: `expf`, `lnf` from FreeBSD msun `e_expf.c`, `e_logf.c` (float conversion
//! by Ian Lance Taylor, Cygnus Support); `log2f`, `log10f` from FreeBSD msun `e_log2f.c`,
//! `e_log10f.c`, `k_logf.h` (Bruce D. Evans); `k_sinf`, `k_cosf`, `cbrtf`, `sqrtf` from
//! newlib `kf_sin.c`, `kf_cos.c`, `sf_cbrt.c`, `ef_sqrt.c` (Cygnus float conversion of
//! fdlibm). The sin/cos argument reduction (`rem_pio2f`) is our own integer Payne-Hanek
//! reduction (24-bit mantissa times a 96-bit window of the bits of 2/pi, in u32/u64
//! arithmetic) replacing fdlibm's `__ieee754_rem_pio2f`/`__kernel_rem_pio2f`.
//!
//! Licence of the fdlibm-derived parts:
//!
//! Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
//! Developed at SunPro, a Sun Microsystems, Inc. business.
//! Permission to use, copy, modify, and distribute this software is freely granted,
//! provided that this notice is preserved.
//!
//! Float conversion by Ian Lance Taylor, Cygnus Support, ian@cygnus.com.
//!
//! Every function is a self-contained top-level `fn` (constants inside the bodies) so that the
//! code generator can paste the ones a policy needs into a `#![no_std]` module.

/// Integer Payne-Hanek reduction of a finite `x` with |x| > pi/4: returns `(n, y0, y1)` with
/// x ~ n*pi/2 + y0 + y1 (n taken mod 4, |y0 + y1| <= pi/4, y1 below half an ulp of y0, about
/// 48 correct bits). Own algorithm; see the module doc for the fdlibm notice.
fn rem_pio2f(x: f32) -> (u32, f32, f32) {
    /// 32 zero bits followed by the first 288 bits of 2/pi.
    const TWO_OVER_PI: [u32; 10] = [
        0x0000_0000,
        0xA2F9_836E,
        0x4E44_1529,
        0xFC27_57D1,
        0xF534_DDC0,
        0xDB62_9599,
        0x3C43_9041,
        0xFE51_63AB,
        0xDEBB_C561,
        0xB724_6E3A,
    ];
    /// pi/4 * 2^64, rounded to nearest.
    const PIO4: u64 = 0xC90F_DAA2_2168_C235;
    /// Mask of the low 32 bits.
    const M32: u64 = 0xFFFF_FFFF;
    let ux = x.to_bits();
    let ix = ux & 0x7fff_ffff;
    let m = u64::from((ix & 0x007f_ffff) | 0x0080_0000);
    // x = m * 2^(e-23) with e = (ix >> 23) - 127 >= -1; the window of 2/pi starts at its bit
    // number e - 25 (bit 1 is the first after the point), i.e. at bit e + 6 of the table.
    let q = (ix >> 23) - 121;
    let k = (q >> 5) as usize;
    let sh = q & 31;
    let w0 =
        (((u64::from(TWO_OVER_PI[k]) << 32) | u64::from(TWO_OVER_PI[k + 1])) >> (32 - sh)) & M32;
    let w1 = (((u64::from(TWO_OVER_PI[k + 1]) << 32) | u64::from(TWO_OVER_PI[k + 2])) >> (32 - sh))
        & M32;
    let w2 = (((u64::from(TWO_OVER_PI[k + 2]) << 32) | u64::from(TWO_OVER_PI[k + 3])) >> (32 - sh))
        & M32;
    // m * (w0:w1:w2) = x*2/pi * 2^93 modulo 2^95.
    let p2 = m * w2;
    let p1 = m * w1 + (p2 >> 32);
    let p0 = m * w0 + (p1 >> 32);
    let mut n = ((p0 >> 29) & 3) as u32;
    // The first 64 bits of the fraction of x*2/pi.
    let frac = (p0 << 35) | ((p1 & M32) << 3) | ((p2 & M32) >> 29);
    // Round to the nearest quadrant: the fraction becomes signed, in [-1/2, 1/2).
    let neg = (frac >> 63) != 0;
    let mut a = frac;
    if neg {
        n += 1;
        a = frac.wrapping_neg();
    }
    if a == 0 {
        return (n & 3, 0.0, 0.0);
    }
    let lz = a.leading_zeros() as i32;
    a <<= lz;
    // hi = (a * pi/4*2^64) >> 64, a >= 2^63.
    let (a1, a0) = (a >> 32, a & M32);
    let (c1, c0) = (PIO4 >> 32, PIO4 & M32);
    let mid = ((a0 * c0) >> 32) + ((a1 * c0) & M32) + ((a0 * c1) & M32);
    let mut hi = a1 * c1 + ((a1 * c0) >> 32) + ((a0 * c1) >> 32) + (mid >> 32);
    // |reduced| = hi * 2^(e2 - 64).
    let mut e2 = 1 - lz;
    if (hi >> 63) == 0 {
        hi <<= 1;
        e2 -= 1;
    }
    let h = ((hi >> 40) as u32) as f32;
    let l = (((hi >> 16) & 0x00ff_ffff) as u32) as f32 * f32::from_bits(0x3380_0000);
    let t0 = h + l;
    let t1 = (h - t0) + l;
    let scale = f32::from_bits(((e2 - 24 + 127) as u32) << 23);
    let mut y0 = t0 * scale;
    let mut y1 = t1 * scale;
    // The sign of the reduced argument is that of the rounded fraction times that of x.
    if neg != ((ux >> 31) != 0) {
        y0 = -y0;
        y1 = -y1;
    }
    if (ux >> 31) != 0 {
        n = n.wrapping_neg();
    }
    (n & 3, y0, y1)
}

/// sin(x + y) for |x| <= pi/4, y a tail below half an ulp of x (`iy == 0`: y is zero). From
/// fdlibm `__kernel_sinf` (Sun Microsystems, Cygnus float version; see the module doc).
fn k_sinf(x: f32, y: f32, iy: i32) -> f32 {
    /// sin polynomial coefficient (fdlibm `S1`, -1/6).
    const S1: u32 = 0xbe2a_aaab;
    /// sin polynomial coefficient (fdlibm `S2`).
    const S2: u32 = 0x3c08_8889;
    /// sin polynomial coefficient (fdlibm `S3`).
    const S3: u32 = 0xb950_0d01;
    /// sin polynomial coefficient (fdlibm `S4`).
    const S4: u32 = 0x3638_ef1b;
    /// sin polynomial coefficient (fdlibm `S5`).
    const S5: u32 = 0xb2d7_2f34;
    /// sin polynomial coefficient (fdlibm `S6`).
    const S6: u32 = 0x2f2e_c9d3;
    let s1 = f32::from_bits(S1);
    let z = x * x;
    let v = z * x;
    let r = f32::from_bits(S2)
        + z * (f32::from_bits(S3)
            + z * (f32::from_bits(S4) + z * (f32::from_bits(S5) + z * f32::from_bits(S6))));
    if iy == 0 {
        x + v * (s1 + z * r)
    } else {
        x - ((z * (0.5 * y - v * r) - y) - v * s1)
    }
}

/// cos(x + y) for |x| <= pi/4, y a tail below half an ulp of x. Polynomial from fdlibm
/// `__kernel_cosf` (Sun Microsystems, Cygnus float version; see the module doc); evaluated as
/// w + (((1 - w) - z/2) + (z*r - x*y)) with w = 1 - z/2 and the rounding error of z = x*x
/// recovered exactly (Dekker product), instead of fdlibm's x/4 split which is not exact in
/// binary32.
fn k_cosf(x: f32, y: f32) -> f32 {
    /// cos polynomial coefficient (fdlibm `C1`, 1/24).
    const C1: u32 = 0x3d2a_aaab;
    /// cos polynomial coefficient (fdlibm `C2`).
    const C2: u32 = 0xbab6_0b61;
    /// cos polynomial coefficient (fdlibm `C3`).
    const C3: u32 = 0x37d0_0d01;
    /// cos polynomial coefficient (fdlibm `C4`).
    const C4: u32 = 0xb493_f27c;
    /// cos polynomial coefficient (fdlibm `C5`).
    const C5: u32 = 0x310f_74f6;
    /// cos polynomial coefficient (fdlibm `C6`).
    const C6: u32 = 0xad47_d74e;
    let ix = x.to_bits() & 0x7fff_ffff;
    if ix < 0x3200_0000 {
        return 1.0;
    }
    let z = x * x;
    let r = z
        * (f32::from_bits(C1)
            + z * (f32::from_bits(C2)
                + z * (f32::from_bits(C3)
                    + z * (f32::from_bits(C4)
                        + z * (f32::from_bits(C5) + z * f32::from_bits(C6))))));
    // x*x = z + zl exactly.
    let xh = f32::from_bits(x.to_bits() & 0xffff_f000);
    let xl = x - xh;
    let zl = ((xh * xh - z) + (xh * xl + xh * xl)) + xl * xl;
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + ((((1.0 - w) - hz) - 0.5 * zl) + (z * r - x * y))
}

/// The sine of `x` (radians), within 1 ulp for all binary32 inputs. Kernel from fdlibm
/// (Copyright (C) 1993 by Sun Microsystems, Inc.; permission to use, copy, modify, and
/// distribute this software is freely granted, provided that this notice is preserved),
/// integer Payne-Hanek argument reduction.
pub fn sinf(x: f32) -> f32 {
    let ix = x.to_bits() & 0x7fff_ffff;
    if ix <= 0x3f49_0fd8 {
        if ix < 0x3980_0000 {
            return x;
        }
        return k_sinf(x, 0.0, 0);
    }
    if ix >= 0x7f80_0000 {
        return f32::from_bits(0x7fc0_0000);
    }
    let (n, y0, y1) = rem_pio2f(x);
    match n {
        0 => k_sinf(y0, y1, 1),
        1 => k_cosf(y0, y1),
        2 => -k_sinf(y0, y1, 1),
        _ => -k_cosf(y0, y1),
    }
}

/// The cosine of `x` (radians), within 1 ulp for all binary32 inputs. Kernel from fdlibm
/// (Copyright (C) 1993 by Sun Microsystems, Inc.; permission to use, copy, modify, and
/// distribute this software is freely granted, provided that this notice is preserved),
/// integer Payne-Hanek argument reduction.
pub fn cosf(x: f32) -> f32 {
    let ix = x.to_bits() & 0x7fff_ffff;
    if ix <= 0x3f49_0fd8 {
        if ix < 0x3980_0000 {
            return 1.0;
        }
        return k_cosf(x, 0.0);
    }
    if ix >= 0x7f80_0000 {
        return f32::from_bits(0x7fc0_0000);
    }
    let (n, y0, y1) = rem_pio2f(x);
    match n {
        0 => k_cosf(y0, y1),
        1 => -k_sinf(y0, y1, 1),
        2 => -k_cosf(y0, y1),
        _ => k_sinf(y0, y1, 1),
    }
}

/// e^x, within 1 ulp for all binary32 inputs. From FreeBSD msun `e_expf.c` (fdlibm,
/// Copyright (C) 1993 by Sun Microsystems, Inc.; float conversion by Ian Lance Taylor, Cygnus
/// Support; permission to use, copy, modify, and distribute this software is freely granted,
/// provided that this notice is preserved).
pub fn expf(x: f32) -> f32 {
    /// ln 2, high part (exact multiples by the reduction quotient).
    const LN2HI: u32 = 0x3f31_7200;
    /// ln 2 - LN2HI.
    const LN2LO: u32 = 0x35bf_be8e;
    /// 1/ln 2.
    const INVLN2: u32 = 0x3fb8_aa3b;
    /// exp remez coefficient (FreeBSD `P1`).
    const P1: u32 = 0x3e2a_aa8f;
    /// exp remez coefficient (FreeBSD `P2`).
    const P2: u32 = 0xbb35_5215;
    let ux = x.to_bits();
    let neg = (ux >> 31) != 0;
    let hx = ux & 0x7fff_ffff;
    if hx >= 0x42b1_7218 {
        if hx > 0x7f80_0000 {
            return x + x;
        }
        if hx == 0x7f80_0000 {
            return if neg { 0.0 } else { x };
        }
        if x > f32::from_bits(0x42b1_7180) {
            return f32::from_bits(0x7f80_0000);
        }
        if x < f32::from_bits(0xc2cf_f1b5) {
            return 0.0;
        }
    }
    let ln2hi = f32::from_bits(LN2HI);
    let ln2lo = f32::from_bits(LN2LO);
    let mut hi = 0.0f32;
    let mut lo = 0.0f32;
    let mut k: i32 = 0;
    let mut xr = x;
    if hx > 0x3eb1_7218 {
        if hx < 0x3f85_1592 {
            if neg {
                hi = x + ln2hi;
                lo = -ln2lo;
                k = -1;
            } else {
                hi = x - ln2hi;
                lo = ln2lo;
                k = 1;
            }
        } else {
            let half = if neg { -0.5f32 } else { 0.5f32 };
            k = (f32::from_bits(INVLN2) * x + half) as i32;
            let t = k as f32;
            hi = x - t * ln2hi;
            lo = t * ln2lo;
        }
        xr = hi - lo;
    } else if hx < 0x3180_0000 {
        return 1.0 + x;
    }
    let t = xr * xr;
    let twopk = if k >= -125 {
        f32::from_bits((0x3f80_0000 + (k << 23)) as u32)
    } else {
        f32::from_bits((0x3f80_0000 + ((k + 100) << 23)) as u32)
    };
    let c = xr - t * (f32::from_bits(P1) + t * f32::from_bits(P2));
    if k == 0 {
        return 1.0 - ((xr * c) / (c - 2.0) - xr);
    }
    let y = 1.0 - ((lo - (xr * c) / (2.0 - c)) - hi);
    if k >= -125 {
        if k == 128 {
            return y * 2.0 * f32::from_bits(0x7f00_0000);
        }
        y * twopk
    } else {
        y * twopk * f32::from_bits(0x0d80_0000)
    }
}

/// The natural logarithm of `x`, within 1 ulp for all binary32 inputs. From FreeBSD msun
/// `e_logf.c` (fdlibm, Copyright (C) 1993 by Sun Microsystems, Inc.; float conversion by Ian
/// Lance Taylor, Cygnus Support; permission to use, copy, modify, and distribute this software
/// is freely granted, provided that this notice is preserved).
pub fn lnf(x: f32) -> f32 {
    /// ln 2, high part.
    const LN2_HI: u32 = 0x3f31_7180;
    /// ln 2 - LN2_HI.
    const LN2_LO: u32 = 0x3717_f7d1;
    /// log polynomial coefficient (`Lg1`).
    const LG1: u32 = 0x3f2a_aaaa;
    /// log polynomial coefficient (`Lg2`).
    const LG2: u32 = 0x3ecc_ce13;
    /// log polynomial coefficient (`Lg3`).
    const LG3: u32 = 0x3e91_e9ee;
    /// log polynomial coefficient (`Lg4`).
    const LG4: u32 = 0x3e78_9e26;
    let mut ix = x.to_bits() as i32;
    let mut xs = x;
    let mut k: i32 = 0;
    if ix < 0x0080_0000 {
        if (ix & 0x7fff_ffff) == 0 {
            return f32::from_bits(0xff80_0000);
        }
        if ix < 0 {
            return f32::from_bits(0x7fc0_0000);
        }
        k -= 25;
        xs *= f32::from_bits(0x4c00_0000);
        ix = xs.to_bits() as i32;
    }
    if ix >= 0x7f80_0000 {
        return xs + xs;
    }
    k += (ix >> 23) - 127;
    ix &= 0x007f_ffff;
    let i = (ix + 0x004a_fb20) & 0x0080_0000;
    xs = f32::from_bits((ix | (i ^ 0x3f80_0000)) as u32);
    k += i >> 23;
    let f = xs - 1.0;
    let ln2_hi = f32::from_bits(LN2_HI);
    let ln2_lo = f32::from_bits(LN2_LO);
    if (0x007f_ffff & (0x8000 + ix)) < 0xc000 {
        if f == 0.0 {
            if k == 0 {
                return 0.0;
            }
            let dk = k as f32;
            return dk * ln2_hi + dk * ln2_lo;
        }
        let r = f * f * (0.5 - f32::from_bits(0x3eaa_aaab) * f);
        if k == 0 {
            return f - r;
        }
        let dk = k as f32;
        return dk * ln2_hi - ((r - dk * ln2_lo) - f);
    }
    let s = f / (2.0 + f);
    let dk = k as f32;
    let z = s * s;
    let mut i = ix - (0x6147a << 3);
    let w = z * z;
    let j = (0x6b851 << 3) - ix;
    let t1 = w * (f32::from_bits(LG2) + w * f32::from_bits(LG4));
    let t2 = z * (f32::from_bits(LG1) + w * f32::from_bits(LG3));
    i |= j;
    let r = t2 + t1;
    if i > 0 {
        let hfsq = 0.5 * f * f;
        if k == 0 {
            f - (hfsq - s * (hfsq + r))
        } else {
            dk * ln2_hi - ((hfsq - (s * (hfsq + r) + dk * ln2_lo)) - f)
        }
    } else if k == 0 {
        f - s * (f - r)
    } else {
        dk * ln2_hi - ((s * (f - r) - dk * ln2_lo) - f)
    }
}

/// Splits a finite positive `x` (normal or subnormal, already checked) for the log2/log10
/// algorithms: returns `(k, hi, lo)` with x = 2^k * (1 + f), f in [sqrt2/2 - 1, sqrt2 - 1), and
/// ln(1 + f) ~ hi + lo, hi having 12 significant bits. From FreeBSD msun `e_log2f.c`, `k_logf.h` (fdlibm, Copyright (C)
/// 1993 by Sun Microsystems, Inc.; see the module doc).
fn log_splitf(x: f32) -> (f32, f32, f32) {
    /// log polynomial coefficient (`Lg1`).
    const LG1: u32 = 0x3f2a_aaaa;
    /// log polynomial coefficient (`Lg2`).
    const LG2: u32 = 0x3ecc_ce13;
    /// log polynomial coefficient (`Lg3`).
    const LG3: u32 = 0x3e91_e9ee;
    /// log polynomial coefficient (`Lg4`).
    const LG4: u32 = 0x3e78_9e26;
    let mut hx = x.to_bits() as i32;
    let mut xs = x;
    let mut k: i32 = 0;
    if hx < 0x0080_0000 {
        k -= 25;
        xs *= f32::from_bits(0x4c00_0000);
        hx = xs.to_bits() as i32;
    }
    k += (hx >> 23) - 127;
    hx &= 0x007f_ffff;
    let i = (hx + 0x004a_fb0d) & 0x0080_0000;
    xs = f32::from_bits((hx | (i ^ 0x3f80_0000)) as u32);
    k += i >> 23;
    let y = k as f32;
    let f = xs - 1.0;
    let hfsq = 0.5 * f * f;
    // k_log1pf: s*(hfsq + R) with log(1 + f) = f - hfsq + s*(hfsq + R).
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (f32::from_bits(LG2) + w * f32::from_bits(LG4));
    let t2 = z * (f32::from_bits(LG1) + w * f32::from_bits(LG3));
    let r = s * (hfsq + (t2 + t1));
    let hi = f32::from_bits((f - hfsq).to_bits() & 0xffff_f000);
    let lo = ((f - hi) - hfsq) + r;
    (y, hi, lo)
}

/// The base-2 logarithm of `x`, within 1 ulp for all binary32 inputs. From FreeBSD msun
/// `e_log2f.c` (fdlibm, Copyright (C) 1993 by Sun Microsystems, Inc.; permission to use, copy,
/// modify, and distribute this software is freely granted, provided that this notice is
/// preserved).
pub fn log2f(x: f32) -> f32 {
    /// 1/ln 2, high part.
    const IVLN2HI: u32 = 0x3fb8_b000;
    /// 1/ln 2 - IVLN2HI.
    const IVLN2LO: u32 = 0xb938_9ad4;
    let hx = x.to_bits() as i32;
    if (hx & 0x7fff_ffff) == 0 {
        return f32::from_bits(0xff80_0000);
    }
    if hx < 0 {
        return f32::from_bits(0x7fc0_0000);
    }
    if hx >= 0x7f80_0000 {
        return x + x;
    }
    if hx == 0x3f80_0000 {
        return 0.0;
    }
    let (y, hi, lo) = log_splitf(x);
    let ivln2hi = f32::from_bits(IVLN2HI);
    (lo + hi) * f32::from_bits(IVLN2LO) + lo * ivln2hi + hi * ivln2hi + y
}

/// The base-10 logarithm of `x`, within 1 ulp for all binary32 inputs. From FreeBSD msun
/// `e_log10f.c` (fdlibm, Copyright (C) 1993 by Sun Microsystems, Inc.; permission to use,
/// copy, modify, and distribute this software is freely granted, provided that this notice is
/// preserved).
pub fn log10f(x: f32) -> f32 {
    /// 1/ln 10, high part.
    const IVLN10HI: u32 = 0x3ede_6000;
    /// 1/ln 10 - IVLN10HI.
    const IVLN10LO: u32 = 0xb804_ead9;
    /// log10(2), high part.
    const LOG10_2HI: u32 = 0x3e9a_2080;
    /// log10(2) - LOG10_2HI.
    const LOG10_2LO: u32 = 0x3554_27db;
    let hx = x.to_bits() as i32;
    if (hx & 0x7fff_ffff) == 0 {
        return f32::from_bits(0xff80_0000);
    }
    if hx < 0 {
        return f32::from_bits(0x7fc0_0000);
    }
    if hx >= 0x7f80_0000 {
        return x + x;
    }
    if hx == 0x3f80_0000 {
        return 0.0;
    }
    let (y, hi, lo) = log_splitf(x);
    let ivln10hi = f32::from_bits(IVLN10HI);
    y * f32::from_bits(LOG10_2LO)
        + (lo + hi) * f32::from_bits(IVLN10LO)
        + lo * ivln10hi
        + hi * ivln10hi
        + y * f32::from_bits(LOG10_2HI)
}

/// The real cube root of `x`, within 1 ulp for all binary32 inputs. From newlib `sf_cbrt.c`
/// (fdlibm, Copyright (C) 1993 by Sun Microsystems, Inc.; float conversion by Ian Lance Taylor,
/// Cygnus Support; permission to use, copy, modify, and distribute this software is freely
/// granted, provided that this notice is preserved).
pub fn cbrtf(x: f32) -> f32 {
    /// Exponent-bits magic for the first cube-root estimate (normal x).
    const B1: u32 = 709_958_130;
    /// Exponent-bits magic for the first cube-root estimate (subnormal x, scaled by 2^24).
    const B2: u32 = 642_849_266;
    /// cbrt rational approximation coefficient 19/35.
    const C: u32 = 0x3f0a_f8b0;
    /// cbrt rational approximation coefficient -864/1225.
    const D: u32 = 0xbf34_8ef1;
    /// cbrt rational approximation coefficient 99/70.
    const E: u32 = 0x3fb5_0750;
    /// cbrt rational approximation coefficient 45/28.
    const F: u32 = 0x3fcd_b6db;
    /// cbrt rational approximation coefficient 5/14.
    const G: u32 = 0x3eb6_db6e;
    let ux = x.to_bits();
    let sign = ux & 0x8000_0000;
    let hx = ux ^ sign;
    if hx >= 0x7f80_0000 {
        return x + x;
    }
    if hx == 0 {
        return x;
    }
    let ax = f32::from_bits(hx);
    let mut t = if hx < 0x0080_0000 {
        let tt = f32::from_bits(0x4b80_0000) * ax;
        f32::from_bits(tt.to_bits() / 3 + B2)
    } else {
        f32::from_bits(hx / 3 + B1)
    };
    let r = t * t / ax;
    let s = f32::from_bits(C) + r * t;
    t *= f32::from_bits(G) + f32::from_bits(F) / (s + f32::from_bits(E) + f32::from_bits(D) / s);
    t = f32::from_bits((t.to_bits() & 0xffff_f000) + 0x0000_1000);
    let s = t * t;
    let r = ax / s;
    let w = t + t;
    let r = (r - t) / (w + r);
    t += t * r;
    f32::from_bits(t.to_bits() | sign)
}

/// The correctly rounded square root of `x` in integer arithmetic (bit-by-bit), equal to the
/// IEEE-754 square root for every binary32 input, for targets without `f32::sqrt`. From newlib
/// `ef_sqrt.c` (fdlibm, Copyright (C) 1993 by Sun Microsystems, Inc.; float conversion by Ian
/// Lance Taylor, Cygnus Support; permission to use, copy, modify, and distribute this software
/// is freely granted, provided that this notice is preserved).
pub fn sqrtf(x: f32) -> f32 {
    let ux = x.to_bits();
    let hx = ux & 0x7fff_ffff;
    if hx >= 0x7f80_0000 {
        return x * x + x;
    }
    if hx == 0 {
        return x;
    }
    if (ux >> 31) != 0 {
        return f32::from_bits(0x7fc0_0000);
    }
    let mut ix = ux;
    let mut m = (ix >> 23) as i32;
    if hx < 0x0080_0000 {
        let mut i = 0;
        while (ix & 0x0080_0000) == 0 {
            ix <<= 1;
            i += 1;
        }
        m -= i - 1;
    }
    m -= 127;
    ix = (ix & 0x007f_ffff) | 0x0080_0000;
    if (m & 1) != 0 {
        ix += ix;
    }
    m >>= 1;
    ix += ix;
    let mut q: u32 = 0;
    let mut s: u32 = 0;
    let mut r: u32 = 0x0100_0000;
    while r != 0 {
        let t = s + r;
        if t <= ix {
            s = t + r;
            ix -= t;
            q += r;
        }
        ix += ix;
        r >>= 1;
    }
    if ix != 0 {
        q += q & 1;
    }
    f32::from_bits((((q >> 1) as i32 + 0x3f00_0000) + (m << 23)) as u32)
}
