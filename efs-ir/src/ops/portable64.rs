//! Portable binary64 elementary functions: `sin`, `cos`, `exp`, `ln`, `log2`, `log10`, `cbrt`
//! and `sqrt`, defined by algorithms in plain IEEE-754 binary64 arithmetic (`+ - * /`,
//! comparisons and integer bit manipulation; no fused multiply-add, no library calls), so that
//! the Rust interpreter and the generated Rust, C and Python controllers compute the same bits
//! on every platform (platform libms differ in the last bit). The C and Python transcriptions
//! are `templates/c/portable_f64.c` and `templates/python/portable_f64.py`; this file is the
//! source of truth, and the code generator pastes its functions into generated Rust.
//!
//! Origin: the algorithms and their constants are those of FreeBSD msun / Sun fdlibm:
//! `s_sin.c`, `s_cos.c`, `e_rem_pio2.c`, `k_rem_pio2.c`, `k_sin.c`, `k_cos.c` (sine and cosine
//! with Payne-Hanek reduction), `e_exp.c`, `e_log.c`, `e_log2.c`, `e_log10.c` with `k_log.h`
//! (the natural logarithm is combined as in musl's `log.c`, itself derived from `e_log.c`),
//! and `s_cbrt.c` as in musl. Their notice:
//!
//! > Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
//! >
//! > Developed at SunSoft, a Sun Microsystems, Inc. business.
//! > Permission to use, copy, modify, and distribute this
//! > software is freely granted, provided that this notice
//! > is preserved.
//!
//! (`e_log2.c`, `e_log10.c` and `k_log.h` are Copyright (C) 1993 by Sun Microsystems with the
//! same notice; FreeBSD's changes to them are by Bruce D. Evans under the same terms.)
//! The square root is our own: an exact integer square root of the significand, rounded to
//! nearest, hence equal to the correctly rounded IEEE-754 `sqrt`.
//!
//! Rules (the code generator relies on them): only top-level `fn` items, each self-contained
//! (constants inside the function bodies), `core` only, no macros, no `unsafe`. Measured error
//! against correctly rounded results: below 1 ulp for every function (see
//! `tests/accuracy_f64.rs`).

/// The sine of `x` (radians), within 1 ulp; NaN for infinities and NaN.
///
/// fdlibm's `s_sin.c`: reduction to `[-pi/4, pi/4]` by `rem_pio2` (exact for every finite
/// double), then the `k_sin` / `k_cos` polynomials. From Sun fdlibm / FreeBSD msun,
/// Copyright (C) 1993 by Sun Microsystems, Inc.; permission to use, copy, modify, and
/// distribute this software is freely granted, provided that this notice is preserved.
pub fn sin(x: f64) -> f64 {
    let ix = (x.to_bits() >> 32) as u32 & 0x7fff_ffff;
    if ix <= 0x3fe9_21fb {
        // |x| <~ pi/4
        if ix < 0x3e50_0000 {
            // |x| < 2^-26: sin(x) rounds to x
            return x;
        }
        return k_sin(x, 0.0, 0);
    }
    if ix >= 0x7ff0_0000 {
        // sin(inf or NaN) is NaN
        return f64::NAN;
    }
    let (n, y0, y1) = rem_pio2(x);
    match n & 3 {
        0 => k_sin(y0, y1, 1),
        1 => k_cos(y0, y1),
        2 => -k_sin(y0, y1, 1),
        _ => -k_cos(y0, y1),
    }
}

/// The cosine of `x` (radians), within 1 ulp; NaN for infinities and NaN.
///
/// fdlibm's `s_cos.c`: reduction to `[-pi/4, pi/4]` by `rem_pio2` (exact for every finite
/// double), then the `k_sin` / `k_cos` polynomials. From Sun fdlibm / FreeBSD msun,
/// Copyright (C) 1993 by Sun Microsystems, Inc.; permission to use, copy, modify, and
/// distribute this software is freely granted, provided that this notice is preserved.
pub fn cos(x: f64) -> f64 {
    let ix = (x.to_bits() >> 32) as u32 & 0x7fff_ffff;
    if ix <= 0x3fe9_21fb {
        // |x| <~ pi/4
        if ix < 0x3e46_a09e {
            // |x| < 2^-27 * sqrt(2): cos(x) rounds to 1
            return 1.0;
        }
        return k_cos(x, 0.0);
    }
    if ix >= 0x7ff0_0000 {
        // cos(inf or NaN) is NaN
        return f64::NAN;
    }
    let (n, y0, y1) = rem_pio2(x);
    match n & 3 {
        0 => k_cos(y0, y1),
        1 => -k_sin(y0, y1, 1),
        2 => -k_cos(y0, y1),
        _ => k_sin(y0, y1, 1),
    }
}

/// The sine kernel on `[-pi/4, pi/4]` (fdlibm `k_sin.c`): `sin(x + y)` where `y` is the tail
/// of `x` (used only when `iy != 0`), by a degree-13 odd polynomial. Sun fdlibm, Copyright
/// (C) 1993 by Sun Microsystems, Inc.; freely distributable provided this notice is preserved.
fn k_sin(x: f64, y: f64, iy: i32) -> f64 {
    const S1: f64 = f64::from_bits(0xbfc5_5555_5555_5549); // -1.66666666666666324348e-01
    const S2: f64 = f64::from_bits(0x3f81_1111_1110_f8a6); // 8.33333333332248946124e-03
    const S3: f64 = f64::from_bits(0xbf2a_01a0_19c1_61d5); // -1.98412698298579493134e-04
    const S4: f64 = f64::from_bits(0x3ec7_1de3_57b1_fe7d); // 2.75573137070700676789e-06
    const S5: f64 = f64::from_bits(0xbe5a_e5e6_8a2b_9ceb); // -2.50507602534068634195e-08
    const S6: f64 = f64::from_bits(0x3de5_d93a_5acf_d57c); // 1.58969099521155010221e-10
    let z = x * x;
    let w = z * z;
    let r = (S2 + z * (S3 + z * S4)) + (z * w) * (S5 + z * S6);
    let v = z * x;
    if iy == 0 {
        x + v * (S1 + z * r)
    } else {
        x - (((z * (0.5 * y - v * r)) - y) - v * S1)
    }
}

/// The cosine kernel on `[-pi/4, pi/4]` (FreeBSD `k_cos.c`): `cos(x + y)` where `y` is the
/// tail of `x`, by a degree-14 even polynomial with an exactly rounded `1 - x*x/2`. Sun
/// fdlibm, Copyright (C) 1993 by Sun Microsystems, Inc.; freely distributable provided this
/// notice is preserved.
fn k_cos(x: f64, y: f64) -> f64 {
    const C1: f64 = f64::from_bits(0x3fa5_5555_5555_554c); // 4.16666666666666019037e-02
    const C2: f64 = f64::from_bits(0xbf56_c16c_16c1_5177); // -1.38888888888741095749e-03
    const C3: f64 = f64::from_bits(0x3efa_01a0_19cb_1590); // 2.48015872894767294178e-05
    const C4: f64 = f64::from_bits(0xbe92_7e4f_809c_52ad); // -2.75573143513906633035e-07
    const C5: f64 = f64::from_bits(0x3e21_ee9e_bdb4_b1c4); // 2.08757232129817482790e-09
    const C6: f64 = f64::from_bits(0xbda8_fae9_be88_38d4); // -1.13596475577881948265e-11
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + (w * w) * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// Reduces `x` (finite, `|x| > pi/4`) modulo `pi/2` (fdlibm `e_rem_pio2.c`): returns
/// `(n, y0, y1)` with `x = n*pi/2 + y0 + y1`, `|y0 + y1| <= pi/4` and `y0 + y1` accurate to
/// far more than 53 bits; only `n mod 4` matters. Medium arguments use Cody-Waite with three
/// 33-bit parts of pi/2, huge ones `rem_pio2_large`. Sun fdlibm, Copyright (C) 1993 by Sun
/// Microsystems, Inc.; freely distributable provided this notice is preserved.
fn rem_pio2(x: f64) -> (i32, f64, f64) {
    const TO_INT: f64 = f64::from_bits(0x4338_0000_0000_0000); // 1.5 * 2^52
    const INV_PIO2: f64 = f64::from_bits(0x3fe4_5f30_6dc9_c883); // 2/pi
    const PIO2_1: f64 = f64::from_bits(0x3ff9_21fb_5440_0000); // first 33 bits of pi/2
    const PIO2_1T: f64 = f64::from_bits(0x3dd0_b461_1a62_6331); // pi/2 - PIO2_1
    const PIO2_2: f64 = f64::from_bits(0x3dd0_b461_1a60_0000); // second 33 bits of pi/2
    const PIO2_2T: f64 = f64::from_bits(0x3ba3_198a_2e03_7073); // pi/2 - (PIO2_1 + PIO2_2)
    const PIO2_3: f64 = f64::from_bits(0x3ba3_198a_2e00_0000); // third 33 bits of pi/2
    const PIO2_3T: f64 = f64::from_bits(0x397b_839a_2520_49c1); // pi/2 - (PIO2_1..PIO2_3)
    const TWO24: f64 = f64::from_bits(0x4170_0000_0000_0000); // 2^24
    let bits = x.to_bits();
    let ix = (bits >> 32) as u32 & 0x7fff_ffff;
    if ix < 0x4139_21fb {
        // |x| < 2^20 * pi/2: n = rint(x * 2/pi) (round to nearest by adding 1.5 * 2^52)
        let f_n = (x * INV_PIO2 + TO_INT) - TO_INT;
        let n = f_n as i32;
        let mut r = x - f_n * PIO2_1;
        let mut w = f_n * PIO2_1T; // first round, good to 85 bits
        let mut y0 = r - w;
        let ex = (ix >> 20) as i32;
        let ey = ((y0.to_bits() >> 52) & 0x7ff) as i32;
        if ex - ey > 16 {
            // second round, good to 118 bits
            let t = r;
            w = f_n * PIO2_2;
            r = t - w;
            w = f_n * PIO2_2T - ((t - r) - w);
            y0 = r - w;
            let ey = ((y0.to_bits() >> 52) & 0x7ff) as i32;
            if ex - ey > 49 {
                // third round, good to 151 bits, covers all cases
                let t = r;
                w = f_n * PIO2_3;
                r = t - w;
                w = f_n * PIO2_3T - ((t - r) - w);
                y0 = r - w;
            }
        }
        let y1 = (r - y0) - w;
        return (n, y0, y1);
    }
    // Huge |x|: z = |x| scaled to [2^23, 2^24), split into three 24-bit pieces.
    let e0 = (ix >> 20) as i32 - (0x3ff + 23);
    let mut z = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | ((0x3ff_u64 + 23) << 52));
    let mut tx = [0.0; 3];
    tx[0] = f64::from(z as i32);
    z = (z - tx[0]) * TWO24;
    tx[1] = f64::from(z as i32);
    z = (z - tx[1]) * TWO24;
    tx[2] = z;
    // skip zero terms; the first is not zero
    let mut nx = 3;
    while nx > 1 && tx[nx - 1] == 0.0 {
        nx -= 1;
    }
    let (n, y0, y1) = rem_pio2_large(&tx, nx, e0);
    if bits >> 63 != 0 {
        return (-n, -y0, -y1);
    }
    (n, y0, y1)
}

/// Payne-Hanek reduction of a huge argument (fdlibm `k_rem_pio2.c` for double precision,
/// `prec = 1`): `x` is `sum(x[i] * 2^(e0 - 24*i))` over `i < nx` with 24-bit integers
/// `x[i]`; returns `(n mod 8, y0, y1)` with `x - n*pi/2 = y0 + y1`, using 2/pi to 1584 bits.
/// Sun fdlibm, Copyright (C) 1993 by Sun Microsystems, Inc.; freely distributable provided
/// this notice is preserved.
fn rem_pio2_large(x: &[f64; 3], nx: usize, e0: i32) -> (i32, f64, f64) {
    // 2/pi in 24-bit chunks
    const IPIO2: [i32; 66] = [
        0xa2f983, 0x6e4e44, 0x1529fc, 0x2757d1, 0xf534dd, 0xc0db62, 0x95993c, 0x439041, 0xfe5163,
        0xabdebb, 0xc561b7, 0x246e3a, 0x424dd2, 0xe00649, 0x2eea09, 0xd1921c, 0xfe1deb, 0x1cb129,
        0xa73ee8, 0x8235f5, 0x2ebb44, 0x84e99c, 0x7026b4, 0x5f7e41, 0x3991d6, 0x398353, 0x39f49c,
        0x845f8b, 0xbdf928, 0x3b1ff8, 0x97ffde, 0x05980f, 0xef2f11, 0x8b5a0a, 0x6d1f6d, 0x367ecf,
        0x27cb09, 0xb74f46, 0x3f669e, 0x5fea2d, 0x7527ba, 0xc7ebe5, 0xf17b3d, 0x0739f7, 0x8a5292,
        0xea6bfb, 0x5fb11f, 0x8d5d08, 0x560330, 0x46fc7b, 0x6babf0, 0xcfbc20, 0x9af436, 0x1da9e3,
        0x91615e, 0xe61b08, 0x659985, 0x5f14a0, 0x68408d, 0xffd880, 0x4d7327, 0x310606, 0x1556ca,
        0x73a8c9, 0x60e27b, 0xc08c6b,
    ];
    // pi/2 in 24-bit pieces
    const PIO2: [f64; 5] = [
        f64::from_bits(0x3ff9_21fb_4000_0000), // 1.57079625129699707031e+00
        f64::from_bits(0x3e74_442d_0000_0000), // 7.54978941586159635335e-08
        f64::from_bits(0x3cf8_4698_8000_0000), // 5.39030252995776476554e-15
        f64::from_bits(0x3b78_cc51_6000_0000), // 3.28200341580791294123e-22
        f64::from_bits(0x39f0_1b83_8000_0000), // 1.27065575308067607349e-29
    ];
    const TWO24: f64 = f64::from_bits(0x4170_0000_0000_0000); // 2^24
    const TWON24: f64 = f64::from_bits(0x3e70_0000_0000_0000); // 2^-24
    const JK: usize = 4; // terms of q computed first (init_jk[1])
    const JP: usize = 4; // terms of PIO2 used
    let jx = nx - 1;
    let mut jv = (e0 - 3) / 24;
    if jv < 0 {
        jv = 0;
    }
    let mut q0 = e0 - 24 * (jv + 1);
    let jv = jv as usize;
    let mut f = [0.0; 20];
    let mut q = [0.0; 20];
    let mut fq = [0.0; 20];
    let mut iq = [0_i32; 20];
    // f[0..=jx+JK] = IPIO2[jv-jx..=jv+JK] (0 for negative indices)
    let mut i = 0;
    while i <= jx + JK {
        f[i] = if jv + i < jx {
            0.0
        } else {
            f64::from(IPIO2[jv + i - jx])
        };
        i += 1;
    }
    // q[i] = sum x[j] * f[jx+i-j]
    i = 0;
    while i <= JK {
        let mut fw = 0.0;
        let mut j = 0;
        while j <= jx {
            fw += x[j] * f[jx + i - j];
            j += 1;
        }
        q[i] = fw;
        i += 1;
    }
    let mut jz = JK;
    let mut z;
    let mut n;
    let mut ih;
    loop {
        // distill q[] into iq[] reversingly
        let mut i = 0;
        let mut j = jz;
        z = q[jz];
        while j > 0 {
            let fw = f64::from((TWON24 * z) as i32);
            iq[i] = (z - TWO24 * fw) as i32;
            z = q[j - 1] + fw;
            i += 1;
            j -= 1;
        }
        // compute n
        z = scalbn(z, q0);
        z -= 8.0 * ((z * 0.125) as i64) as f64; // trim off the integer part >= 8
        n = z as i32;
        z -= f64::from(n);
        ih = 0;
        if q0 > 0 {
            // need iq[jz-1] to determine n
            let t = iq[jz - 1] >> (24 - q0);
            n += t;
            iq[jz - 1] -= t << (24 - q0);
            ih = iq[jz - 1] >> (23 - q0);
        } else if q0 == 0 {
            ih = iq[jz - 1] >> 23;
        } else if z >= 0.5 {
            ih = 2;
        }
        if ih > 0 {
            // q > 0.5: use 1 - q
            n += 1;
            let mut carry = 0;
            let mut i = 0;
            while i < jz {
                let j = iq[i];
                if carry == 0 {
                    if j != 0 {
                        carry = 1;
                        iq[i] = 0x0100_0000 - j;
                    }
                } else {
                    iq[i] = 0x00ff_ffff - j;
                }
                i += 1;
            }
            if q0 == 1 {
                iq[jz - 1] &= 0x007f_ffff;
            } else if q0 == 2 {
                iq[jz - 1] &= 0x003f_ffff;
            }
            if ih == 2 {
                z = 1.0 - z;
                if carry != 0 {
                    z -= scalbn(1.0, q0);
                }
            }
        }
        // check if recomputation is needed
        if z == 0.0 {
            let mut j = 0;
            let mut i = jz;
            while i > JK {
                i -= 1;
                j |= iq[i];
            }
            if j == 0 {
                // k = the number of terms needed
                let mut k = 1;
                while iq[JK - k] == 0 {
                    k += 1;
                }
                // add q[jz+1] to q[jz+k]
                let mut i = jz + 1;
                while i <= jz + k {
                    f[jx + i] = f64::from(IPIO2[jv + i]);
                    let mut fw = 0.0;
                    let mut j = 0;
                    while j <= jx {
                        fw += x[j] * f[jx + i - j];
                        j += 1;
                    }
                    q[i] = fw;
                    i += 1;
                }
                jz += k;
                continue;
            }
        }
        break;
    }
    // chop off zero terms
    if z == 0.0 {
        jz -= 1;
        q0 -= 24;
        while iq[jz] == 0 {
            jz -= 1;
            q0 -= 24;
        }
    } else {
        // break z into 24-bit pieces if necessary
        z = scalbn(z, -q0);
        if z >= TWO24 {
            let fw = f64::from((TWON24 * z) as i32);
            iq[jz] = (z - TWO24 * fw) as i32;
            jz += 1;
            q0 += 24;
            iq[jz] = fw as i32;
        } else {
            iq[jz] = z as i32;
        }
    }
    // convert the integer chunks to floating point
    let mut fw = scalbn(1.0, q0);
    let mut i = jz + 1;
    while i > 0 {
        i -= 1;
        q[i] = fw * f64::from(iq[i]);
        fw *= TWON24;
    }
    // fq[jz-i] = sum PIO2[k] * q[i+k]
    let mut i = jz + 1;
    while i > 0 {
        i -= 1;
        let mut fw = 0.0;
        let mut k = 0;
        while k <= JP && k <= jz - i {
            fw += PIO2[k] * q[i + k];
            k += 1;
        }
        fq[jz - i] = fw;
    }
    // compress fq[] into y0 + y1
    let mut fw = 0.0;
    let mut i = jz + 1;
    while i > 0 {
        i -= 1;
        fw += fq[i];
    }
    let y0 = if ih == 0 { fw } else { -fw };
    fw = fq[0] - fw;
    let mut i = 1;
    while i <= jz {
        fw += fq[i];
        i += 1;
    }
    let y1 = if ih == 0 { fw } else { -fw };
    (n & 7, y0, y1)
}

/// `x * 2^n`, exactly (one rounding when the result is subnormal), by multiplications with
/// powers of two built from bits (musl `scalbn.c`, after FreeBSD `s_scalbn.c`).
fn scalbn(x: f64, n: i32) -> f64 {
    const X1P1023: f64 = f64::from_bits(0x7fe0_0000_0000_0000); // 2^1023
    const X1P_969: f64 = f64::from_bits(0x0360_0000_0000_0000); // 2^-1022 * 2^53
    let mut y = x;
    let mut n = n;
    if n > 1023 {
        y *= X1P1023;
        n -= 1023;
        if n > 1023 {
            y *= X1P1023;
            n -= 1023;
            if n > 1023 {
                n = 1023;
            }
        }
    } else if n < -1022 {
        // scale by 2^-969 steps so that the final multiplication rounds once
        y *= X1P_969;
        n += 969;
        if n < -1022 {
            y *= X1P_969;
            n += 969;
            if n < -1022 {
                n = -1022;
            }
        }
    }
    y * f64::from_bits(((0x3ff + n) as u64) << 52)
}

/// `e` raised to the power `x`, within 1 ulp; `+inf` above 709.78..., `0` below -745.13...,
/// subnormal results correctly scaled.
///
/// fdlibm's `e_exp.c` (FreeBSD version): `x = k*ln2 + r` with `|r| <= ln2/2`, a degree-5
/// Remez rational form for `exp(r)`, then an exact scaling by `2^k` built from bits. From Sun
/// fdlibm / FreeBSD msun, Copyright (C) 1993 by Sun Microsystems, Inc.; permission to use,
/// copy, modify, and distribute this software is freely granted, provided that this notice is
/// preserved.
pub fn exp(x: f64) -> f64 {
    const O_THRESHOLD: f64 = f64::from_bits(0x4086_2e42_fefa_39ef); // 7.09782712893383973096e+02
    const U_THRESHOLD: f64 = f64::from_bits(0xc087_4910_d52d_3051); // -7.45133219101941108420e+02
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // 6.93147180369123816490e-01
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // 1.90821492927058770002e-10
    const INV_LN2: f64 = f64::from_bits(0x3ff7_1547_652b_82fe); // 1.44269504088896338700e+00
    const P1: f64 = f64::from_bits(0x3fc5_5555_5555_553e); // 1.66666666666666019037e-01
    const P2: f64 = f64::from_bits(0xbf66_c16c_16be_bd93); // -2.77777777770155933842e-03
    const P3: f64 = f64::from_bits(0x3f11_566a_af25_de2c); // 6.61375632143793436117e-05
    const P4: f64 = f64::from_bits(0xbebb_bd41_c5d2_6bf1); // -1.65339022054652515390e-06
    const P5: f64 = f64::from_bits(0x3e66_3769_72be_a4d0); // 4.13813679705723846039e-08
    const X1P1023: f64 = f64::from_bits(0x7fe0_0000_0000_0000); // 2^1023
    const TWOM1000: f64 = f64::from_bits(0x0170_0000_0000_0000); // 2^-1000
    let bits = x.to_bits();
    let neg = bits >> 63 != 0;
    let hx = (bits >> 32) as u32 & 0x7fff_ffff;
    if hx >= 0x4086_2e42 {
        // |x| >= 709.78...
        if hx >= 0x7ff0_0000 {
            if x.is_nan() {
                return x + x; // NaN
            }
            return if neg { 0.0 } else { x }; // exp(-inf) = 0, exp(+inf) = inf
        }
        if x > O_THRESHOLD {
            return X1P1023 * X1P1023; // overflow: +inf
        }
        if x < U_THRESHOLD {
            return TWOM1000 * TWOM1000; // underflow: +0
        }
    }
    // argument reduction: x = k*ln2 + (hi - lo)
    let (k, hi, lo) = if hx > 0x3fd6_2e42 {
        // |x| > 0.5 ln2
        if hx < 0x3ff0_a2b2 {
            // |x| < 1.5 ln2
            if neg {
                (-1, x + LN2_HI, -LN2_LO)
            } else {
                (1, x - LN2_HI, LN2_LO)
            }
        } else {
            let k = (INV_LN2 * x + if neg { -0.5 } else { 0.5 }) as i32;
            let t = f64::from(k);
            (k, x - t * LN2_HI, t * LN2_LO) // t*LN2_HI is exact here
        }
    } else if hx < 0x3e30_0000 {
        // |x| < 2^-28
        return 1.0 + x;
    } else {
        (0, x, 0.0)
    };
    let r = hi - lo;
    // r is now in the primary range
    let t = r * r;
    let c = r - t * (P1 + t * (P2 + t * (P3 + t * (P4 + t * P5))));
    if k == 0 {
        return 1.0 - ((r * c) / (c - 2.0) - r);
    }
    let y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
    if k >= -1021 {
        if k == 1024 {
            return (y * 2.0) * X1P1023;
        }
        y * f64::from_bits(((0x3ff + k) as u64) << 52)
    } else {
        // the result is subnormal or tiny: scale by 2^(k+1000) exactly, then round once
        (y * f64::from_bits(((0x3ff + 1000 + k) as u64) << 52)) * TWOM1000
    }
}

/// `log(1 + f) - f + f*f/2` for `f` in `[sqrt(2)/2 - 1, sqrt(2) - 1]` (FreeBSD `k_log.h`
/// `k_log1p`), by fdlibm's degree-14 polynomial in `s = f/(2+f)`. Sun fdlibm, Copyright (C)
/// 1993 by Sun Microsystems, Inc.; freely distributable provided this notice is preserved.
fn k_log1p(f: f64) -> f64 {
    const LG1: f64 = f64::from_bits(0x3fe5_5555_5555_5593); // 6.666666666666735130e-01
    const LG2: f64 = f64::from_bits(0x3fd9_9999_9997_fa04); // 3.999999999940941908e-01
    const LG3: f64 = f64::from_bits(0x3fd2_4924_9422_9359); // 2.857142874366239149e-01
    const LG4: f64 = f64::from_bits(0x3fcc_71c5_1d8e_78af); // 2.222219843214978396e-01
    const LG5: f64 = f64::from_bits(0x3fc7_4664_96cb_03de); // 1.818357216161805012e-01
    const LG6: f64 = f64::from_bits(0x3fc3_9a09_d078_c69f); // 1.531383769920937332e-01
    const LG7: f64 = f64::from_bits(0x3fc2_f112_df3e_5244); // 1.479819860511658591e-01
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let hfsq = 0.5 * f * f;
    s * (hfsq + r)
}

/// Splits `x` (positive, finite, not zero) as `2^k * (1 + f)` with `1 + f` in
/// `[sqrt(2)/2, sqrt(2))` and returns `(k, f)` exactly (the reduction of fdlibm's `e_log.c`,
/// `e_log2.c` and `e_log10.c`; subnormals are scaled by 2^54 first). Sun fdlibm, Copyright
/// (C) 1993 by Sun Microsystems, Inc.; freely distributable provided this notice is preserved.
fn log_reduce(x: f64) -> (i32, f64) {
    const TWO54: f64 = f64::from_bits(0x4350_0000_0000_0000); // 2^54
    let mut bits = x.to_bits();
    let mut k = 0;
    if bits < 0x0010_0000_0000_0000 {
        // subnormal: scale up
        k = -54;
        bits = (x * TWO54).to_bits();
    }
    let mut hx = (bits >> 32) as u32;
    k += (hx >> 20) as i32 - 1023;
    hx &= 0x000f_ffff;
    let i = (hx + 0x0009_5f64) & 0x0010_0000;
    // normalize x or x/2
    let m = f64::from_bits((u64::from(hx | (i ^ 0x3ff0_0000)) << 32) | (bits & 0xffff_ffff));
    k += (i >> 20) as i32;
    (k, m - 1.0)
}

/// The natural logarithm of `x`, within 1 ulp: `-inf` at `+-0`, NaN below 0 and for NaN,
/// `+inf` at `+inf`.
///
/// fdlibm's `e_log.c` reduction `x = 2^k (1+f)` and `k_log1p` kernel, combined as
/// `k*ln2_hi + (f - (f*f/2 - (s*(f*f/2 + R) + k*ln2_lo)))`. From Sun fdlibm / FreeBSD msun,
/// Copyright (C) 1993 by Sun Microsystems, Inc.; permission to use, copy, modify, and
/// distribute this software is freely granted, provided that this notice is preserved.
pub fn ln(x: f64) -> f64 {
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000); // 6.93147180369123816490e-01
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76); // 1.90821492927058770002e-10
    let bits = x.to_bits();
    if bits << 1 == 0 {
        return f64::NEG_INFINITY; // ln(+-0)
    }
    if bits >> 63 != 0 || bits >= 0x7ff0_0000_0000_0000 {
        // negative, NaN or +inf
        return if x == f64::INFINITY { x } else { f64::NAN };
    }
    if bits == 0x3ff0_0000_0000_0000 {
        return 0.0;
    }
    let (k, f) = log_reduce(x);
    let hfsq = 0.5 * f * f;
    let r = k_log1p(f);
    let dk = f64::from(k);
    (((r + dk * LN2_LO) - hfsq) + f) + dk * LN2_HI
}

/// The base-2 logarithm of `x`, within 1 ulp (exact at powers of two): `-inf` at `+-0`, NaN
/// below 0 and for NaN, `+inf` at `+inf`.
///
/// FreeBSD `e_log2.c`: the `e_log.c` reduction and `k_log1p` kernel, with `log(1+f)` split
/// into `hi + lo` (`hi` with 33 significant bits) and multiplied by a two-part `1/ln2` in
/// extra precision. From Sun fdlibm / FreeBSD msun, Copyright (C) 1993 by Sun Microsystems,
/// Inc.; permission to use, copy, modify, and distribute this software is freely granted,
/// provided that this notice is preserved.
pub fn log2(x: f64) -> f64 {
    const IVLN2HI: f64 = f64::from_bits(0x3ff7_1547_6520_0000); // 1.44269504072144627571e+00
    const IVLN2LO: f64 = f64::from_bits(0x3de7_05fc_2eef_a200); // 1.67517131648865118353e-10
    let bits = x.to_bits();
    if bits << 1 == 0 {
        return f64::NEG_INFINITY; // log2(+-0)
    }
    if bits >> 63 != 0 || bits >= 0x7ff0_0000_0000_0000 {
        // negative, NaN or +inf
        return if x == f64::INFINITY { x } else { f64::NAN };
    }
    if bits == 0x3ff0_0000_0000_0000 {
        return 0.0;
    }
    let (k, f) = log_reduce(x);
    let hfsq = 0.5 * f * f;
    let r = k_log1p(f);
    let hi = f64::from_bits((f - hfsq).to_bits() & 0xffff_ffff_0000_0000);
    let lo = ((f - hi) - hfsq) + r;
    let val_hi = hi * IVLN2HI;
    let mut val_lo = (lo + hi) * IVLN2LO + lo * IVLN2HI;
    let y = f64::from(k);
    let w = y + val_hi;
    val_lo += (y - w) + val_hi;
    val_lo + w
}

/// The base-10 logarithm of `x`, within 1 ulp: `-inf` at `+-0`, NaN below 0 and for NaN,
/// `+inf` at `+inf`.
///
/// FreeBSD `e_log10.c`: the `e_log.c` reduction and `k_log1p` kernel, with `log(1+f)` split
/// into `hi + lo` and multiplied by two-part `1/ln10` and `log10(2)` in extra precision. From
/// Sun fdlibm / FreeBSD msun, Copyright (C) 1993 by Sun Microsystems, Inc.; permission to
/// use, copy, modify, and distribute this software is freely granted, provided that this
/// notice is preserved.
pub fn log10(x: f64) -> f64 {
    const IVLN10HI: f64 = f64::from_bits(0x3fdb_cb7b_1520_0000); // 4.34294481878168880939e-01
    const IVLN10LO: f64 = f64::from_bits(0x3dbb_9438_ca9a_add5); // 2.50829467116452752298e-11
    const LOG10_2HI: f64 = f64::from_bits(0x3fd3_4413_509f_6000); // 3.01029995663611771306e-01
    const LOG10_2LO: f64 = f64::from_bits(0x3d59_fef3_11f1_2b36); // 3.69423907715893078616e-13
    let bits = x.to_bits();
    if bits << 1 == 0 {
        return f64::NEG_INFINITY; // log10(+-0)
    }
    if bits >> 63 != 0 || bits >= 0x7ff0_0000_0000_0000 {
        // negative, NaN or +inf
        return if x == f64::INFINITY { x } else { f64::NAN };
    }
    if bits == 0x3ff0_0000_0000_0000 {
        return 0.0;
    }
    let (k, f) = log_reduce(x);
    let hfsq = 0.5 * f * f;
    let r = k_log1p(f);
    let hi = f64::from_bits((f - hfsq).to_bits() & 0xffff_ffff_0000_0000);
    let lo = ((f - hi) - hfsq) + r;
    let val_hi = hi * IVLN10HI;
    let y = f64::from(k);
    let y2 = y * LOG10_2HI;
    let mut val_lo = (y * LOG10_2LO + (lo + hi) * IVLN10LO) + lo * IVLN10HI;
    let w = y2 + val_hi;
    val_lo += (y2 - w) + val_hi;
    val_lo + w
}

/// The real cube root, by the FreeBSD/musl algorithm (error below 0.667 ulp).
///
/// Not `f64::cbrt`: Rust links its own correctly rounded `cbrt` from compiler-builtins, while
/// C and Python call glibc's, and the two differ in the last bit for about half of all
/// inputs. This version uses only bit manipulation and correctly rounded IEEE-754 operations
/// (no fused multiply-add), so every backend computes the same bits. From FreeBSD msun
/// `s_cbrt.c`, Copyright (C) 1993 by Sun Microsystems, Inc.; permission to use, copy, modify,
/// and distribute this software is freely granted, provided that this notice is preserved.
pub fn cbrt(x: f64) -> f64 {
    const B1: u32 = 715_094_163; // (1023 - 1023/3 - 0.03306235651) * 2^20
    const B2: u32 = 696_219_795; // (1023 - 1023/3 - 54/3 - 0.03306235651) * 2^20
    const P0: f64 = f64::from_bits(0x3ffe03e60f61e692);
    const P1: f64 = f64::from_bits(0xbffe28e092f02420);
    const P2: f64 = f64::from_bits(0x3ff9f1604a49d6c2);
    const P3: f64 = f64::from_bits(0xbfe844cbbee751d9);
    const P4: f64 = f64::from_bits(0x3fc2b000d4e4edd7);
    let mut bits = x.to_bits();
    let mut hx = (bits >> 32) as u32 & 0x7fff_ffff;
    if hx >= 0x7ff0_0000 {
        return x + x; // NaN or infinity
    }
    if hx < 0x0010_0000 {
        // Zero or subnormal: scale into the normal range first.
        bits = (x * f64::from_bits(0x4350000000000000)).to_bits(); // x * 2^54
        hx = (bits >> 32) as u32 & 0x7fff_ffff;
        if hx == 0 {
            return x;
        }
        hx = hx / 3 + B2;
    } else {
        hx = hx / 3 + B1;
    }
    // A 5-bit estimate with the sign of x, refined to 23 bits by a polynomial in r = t^3/x.
    let mut t = f64::from_bits((bits & (1 << 63)) | (u64::from(hx) << 32));
    let r = (t * t) * (t / x);
    t *= (P0 + r * (P1 + r * P2)) + ((r * r) * r) * (P3 + r * P4);
    // Round t to 21 bits so that t*t is exact, then one Newton step to full precision.
    t = f64::from_bits((t.to_bits().wrapping_add(0x8000_0000)) & 0xffff_ffff_c000_0000);
    let s = t * t;
    let mut r = x / s;
    let w = t + t;
    r = (r - t) / (w + r);
    t + t * r
}

/// The correctly rounded square root of `x` (equal to IEEE-754 `sqrt` bit for bit, for
/// generated `no_std` Rust where `f64::sqrt` is unavailable): `+-0` for `+-0`, `+inf` for
/// `+inf`, NaN below 0 and for NaN.
///
/// The significand (times 2^52, with the exponent made even) is square-rooted in integers:
/// a reciprocal-square-root estimate refined by Newton steps in binary64 gives a root within
/// a few units, which exact `u128` squaring then corrects to the integer root; the remainder
/// decides round-to-nearest (a tie cannot occur). The estimate only saves steps: the result
/// is exact whatever its rounding. Our own code, under the project's licence.
pub fn sqrt(x: f64) -> f64 {
    let bits = x.to_bits();
    if bits << 1 == 0 || x == f64::INFINITY {
        return x; // +-0, +inf
    }
    if bits >> 63 != 0 || x.is_nan() {
        return f64::NAN; // negative or NaN
    }
    let mut e = (bits >> 52) as i32;
    let mut m = bits & 0x000f_ffff_ffff_ffff;
    if e == 0 {
        // subnormal: normalize the significand to [2^52, 2^53)
        let sh = m.leading_zeros() - 11;
        m <<= sh;
        e = 1 - sh as i32;
    } else {
        m |= 0x0010_0000_0000_0000;
    }
    // x = m * 2^ex with m in [2^52, 2^54) and ex even
    let mut ex = e - 1075;
    if ex & 1 != 0 {
        m <<= 1;
        ex -= 1;
    }
    // sqrt(x) = sqrt(m * 2^52) * 2^((ex - 52)/2), sqrt(m * 2^52) in [2^52, 2^53)
    let big = u128::from(m) << 52;
    // An estimate of sqrt(big) from 1/sqrt by the classic bit trick and four Newton steps
    // (relative error about 1e-16, so a few units off at most).
    let v = m as f64 * f64::from_bits(0x4330_0000_0000_0000); // m * 2^52, rounded
    let mut y = f64::from_bits(0x5fe6_eb50_c7b5_37a9 - (v.to_bits() >> 1));
    let half = 0.5 * v;
    y *= 1.5 - half * y * y;
    y *= 1.5 - half * y * y;
    y *= 1.5 - half * y * y;
    y *= 1.5 - half * y * y;
    let mut res = u128::from((v * y) as u64);
    // The exact integer root: res^2 <= big < (res + 1)^2 (res < 2^54, so no overflow).
    while res * res > big {
        res -= 1;
    }
    while (res + 1) * (res + 1) <= big {
        res += 1;
    }
    let rem = big - res * res;
    // round to nearest: up when big > res^2 + res, that is rem > res
    if rem > res {
        res += 1;
    }
    let biased = (ex - 52) / 2 + 52 + 1023;
    f64::from_bits(((biased as u64) << 52) + (res as u64 - 0x0010_0000_0000_0000))
}
