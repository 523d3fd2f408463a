{%- if has_sin || has_cos %}

// Portable binary64 sine and cosine: a transcription of efs-ir/src/ops/portable64.rs (the
// source of truth), which follows Sun fdlibm / FreeBSD msun (s_sin.c, s_cos.c, e_rem_pio2.c,
// k_rem_pio2.c, k_sin.c, k_cos.c). Copyright (C) 1993 by Sun Microsystems, Inc. All rights
// reserved. Developed at SunSoft, a Sun Microsystems, Inc. business. Permission to use, copy,
// modify, and distribute this software is freely granted, provided that this notice is
// preserved.

// x * 2^n exactly (one rounding when the result is subnormal), by powers of two built from bits.
static double efs_scalbn(double x, int n)
{
    const double x1p1023 = 0x1p1023;
    const double x1p_969 = 0x1p-969;
    double y = x;
    double s;
    uint64_t bits;
    if (n > 1023) {
        y *= x1p1023;
        n -= 1023;
        if (n > 1023) {
            y *= x1p1023;
            n -= 1023;
            if (n > 1023) {
                n = 1023;
            }
        }
    } else if (n < -1022) {
        y *= x1p_969;
        n += 969;
        if (n < -1022) {
            y *= x1p_969;
            n += 969;
            if (n < -1022) {
                n = -1022;
            }
        }
    }
    bits = (uint64_t)(0x3ff + n) << 52;
    memcpy(&s, &bits, sizeof s);
    return y * s;
}

// Payne-Hanek reduction of a huge argument (fdlibm k_rem_pio2.c, prec = 1): x is
// sum(x[i] * 2^(e0 - 24*i)) over i < nx with 24-bit integers x[i]; returns n mod 8 and
// y[0] + y[1] = x - n*pi/2.
static int efs_rem_pio2_large(const double *x, int nx, double *y, int e0)
{
    // 2/pi in 24-bit chunks
    static const int32_t ipio2[66] = {
        0xa2f983, 0x6e4e44, 0x1529fc, 0x2757d1, 0xf534dd, 0xc0db62, 0x95993c, 0x439041, 0xfe5163,
        0xabdebb, 0xc561b7, 0x246e3a, 0x424dd2, 0xe00649, 0x2eea09, 0xd1921c, 0xfe1deb, 0x1cb129,
        0xa73ee8, 0x8235f5, 0x2ebb44, 0x84e99c, 0x7026b4, 0x5f7e41, 0x3991d6, 0x398353, 0x39f49c,
        0x845f8b, 0xbdf928, 0x3b1ff8, 0x97ffde, 0x05980f, 0xef2f11, 0x8b5a0a, 0x6d1f6d, 0x367ecf,
        0x27cb09, 0xb74f46, 0x3f669e, 0x5fea2d, 0x7527ba, 0xc7ebe5, 0xf17b3d, 0x0739f7, 0x8a5292,
        0xea6bfb, 0x5fb11f, 0x8d5d08, 0x560330, 0x46fc7b, 0x6babf0, 0xcfbc20, 0x9af436, 0x1da9e3,
        0x91615e, 0xe61b08, 0x659985, 0x5f14a0, 0x68408d, 0xffd880, 0x4d7327, 0x310606, 0x1556ca,
        0x73a8c9, 0x60e27b, 0xc08c6b,
    };
    // pi/2 in 24-bit pieces
    static const double pio2[5] = {
        0x1.921fb4p+0, 0x1.4442dp-24, 0x1.846988p-48, 0x1.8cc516p-72, 0x1.01b838p-96,
    };
    const double two24 = 0x1p24;
    const double twon24 = 0x1p-24;
    const int jk = 4;
    const int jp = 4;
    const int jx = nx - 1;
    int jv, q0, jz, n, ih, i, j, k;
    double z, fw;
    double f[20] = {0.0};
    double q[20] = {0.0};
    double fq[20] = {0.0};
    int32_t iq[20] = {0};
    jv = (e0 - 3) / 24;
    if (jv < 0) {
        jv = 0;
    }
    q0 = e0 - 24 * (jv + 1);
    for (i = 0; i <= jx + jk; i++) {
        f[i] = jv + i < jx ? 0.0 : (double)ipio2[jv + i - jx];
    }
    for (i = 0; i <= jk; i++) {
        fw = 0.0;
        for (j = 0; j <= jx; j++) {
            fw += x[j] * f[jx + i - j];
        }
        q[i] = fw;
    }
    jz = jk;
    for (;;) {
        // distill q[] into iq[] reversingly
        z = q[jz];
        for (i = 0, j = jz; j > 0; i++, j--) {
            fw = (double)(int32_t)(twon24 * z);
            iq[i] = (int32_t)(z - two24 * fw);
            z = q[j - 1] + fw;
        }
        // compute n
        z = efs_scalbn(z, q0);
        z -= 8.0 * (double)(int64_t)(z * 0.125); // trim off the integer part >= 8
        n = (int)z;
        z -= (double)n;
        ih = 0;
        if (q0 > 0) {
            // need iq[jz-1] to determine n
            const int32_t t = iq[jz - 1] >> (24 - q0);
            n += t;
            iq[jz - 1] -= t << (24 - q0);
            ih = iq[jz - 1] >> (23 - q0);
        } else if (q0 == 0) {
            ih = iq[jz - 1] >> 23;
        } else if (z >= 0.5) {
            ih = 2;
        }
        if (ih > 0) {
            // q > 0.5: use 1 - q
            int carry = 0;
            n += 1;
            for (i = 0; i < jz; i++) {
                const int32_t w = iq[i];
                if (carry == 0) {
                    if (w != 0) {
                        carry = 1;
                        iq[i] = 0x01000000 - w;
                    }
                } else {
                    iq[i] = 0x00ffffff - w;
                }
            }
            if (q0 == 1) {
                iq[jz - 1] &= 0x007fffff;
            } else if (q0 == 2) {
                iq[jz - 1] &= 0x003fffff;
            }
            if (ih == 2) {
                z = 1.0 - z;
                if (carry != 0) {
                    z -= efs_scalbn(1.0, q0);
                }
            }
        }
        // check if recomputation is needed
        if (z == 0.0) {
            int32_t acc = 0;
            for (i = jz - 1; i >= jk; i--) {
                acc |= iq[i];
            }
            if (acc == 0) {
                // k = the number of terms needed
                for (k = 1; iq[jk - k] == 0; k++) {
                }
                // add q[jz+1] to q[jz+k]
                for (i = jz + 1; i <= jz + k; i++) {
                    f[jx + i] = (double)ipio2[jv + i];
                    fw = 0.0;
                    for (j = 0; j <= jx; j++) {
                        fw += x[j] * f[jx + i - j];
                    }
                    q[i] = fw;
                }
                jz += k;
                continue;
            }
        }
        break;
    }
    // chop off zero terms
    if (z == 0.0) {
        jz -= 1;
        q0 -= 24;
        while (iq[jz] == 0) {
            jz -= 1;
            q0 -= 24;
        }
    } else {
        // break z into 24-bit pieces if necessary
        z = efs_scalbn(z, -q0);
        if (z >= two24) {
            fw = (double)(int32_t)(twon24 * z);
            iq[jz] = (int32_t)(z - two24 * fw);
            jz += 1;
            q0 += 24;
            iq[jz] = (int32_t)fw;
        } else {
            iq[jz] = (int32_t)z;
        }
    }
    // convert the integer chunks to floating point
    fw = efs_scalbn(1.0, q0);
    for (i = jz; i >= 0; i--) {
        q[i] = fw * (double)iq[i];
        fw *= twon24;
    }
    // fq[jz-i] = sum pio2[k] * q[i+k]
    for (i = jz; i >= 0; i--) {
        fw = 0.0;
        for (k = 0; k <= jp && k <= jz - i; k++) {
            fw += pio2[k] * q[i + k];
        }
        fq[jz - i] = fw;
    }
    // compress fq[] into y[0] + y[1]
    fw = 0.0;
    for (i = jz; i >= 0; i--) {
        fw += fq[i];
    }
    y[0] = ih == 0 ? fw : -fw;
    fw = fq[0] - fw;
    for (i = 1; i <= jz; i++) {
        fw += fq[i];
    }
    y[1] = ih == 0 ? fw : -fw;
    return n & 7;
}

// Reduces x (finite, |x| > pi/4) modulo pi/2 (fdlibm e_rem_pio2.c): returns n (only n mod 4
// matters) and y[0] + y[1] = x - n*pi/2, |y[0] + y[1]| <= pi/4.
static int efs_rem_pio2(double x, double *y)
{
    const double to_int = 0x1.8p52;
    const double inv_pio2 = 0x1.45f306dc9c883p-1;
    const double pio2_1 = 0x1.921fb544p+0;
    const double pio2_1t = 0x1.0b4611a626331p-34;
    const double pio2_2 = 0x1.0b4611a6p-34;
    const double pio2_2t = 0x1.3198a2e037073p-69;
    const double pio2_3 = 0x1.3198a2ep-69;
    const double pio2_3t = 0x1.b839a252049c1p-104;
    const double two24 = 0x1p24;
    uint64_t bits;
    uint32_t ix;
    double z, tx[3], ty[2];
    int e0, nx, n;
    memcpy(&bits, &x, sizeof bits);
    ix = (uint32_t)(bits >> 32) & 0x7fffffffu;
    if (ix < 0x413921fbu) {
        // |x| < 2^20 * pi/2: n = rint(x * 2/pi) (round to nearest by adding 1.5 * 2^52)
        const double f_n = (x * inv_pio2 + to_int) - to_int;
        const int ex = (int)(ix >> 20);
        double r, w, y0, t;
        uint64_t ybits;
        int ey;
        n = (int)f_n;
        r = x - f_n * pio2_1;
        w = f_n * pio2_1t; // first round, good to 85 bits
        y0 = r - w;
        memcpy(&ybits, &y0, sizeof ybits);
        ey = (int)((ybits >> 52) & 0x7ffu);
        if (ex - ey > 16) {
            // second round, good to 118 bits
            t = r;
            w = f_n * pio2_2;
            r = t - w;
            w = f_n * pio2_2t - ((t - r) - w);
            y0 = r - w;
            memcpy(&ybits, &y0, sizeof ybits);
            ey = (int)((ybits >> 52) & 0x7ffu);
            if (ex - ey > 49) {
                // third round, good to 151 bits, covers all cases
                t = r;
                w = f_n * pio2_3;
                r = t - w;
                w = f_n * pio2_3t - ((t - r) - w);
                y0 = r - w;
            }
        }
        y[0] = y0;
        y[1] = (r - y0) - w;
        return n;
    }
    // huge |x|: z = |x| scaled to [2^23, 2^24), split into three 24-bit pieces
    e0 = (int)(ix >> 20) - (0x3ff + 23);
    {
        const uint64_t zbits = (bits & 0x000fffffffffffffu) | ((uint64_t)(0x3ff + 23) << 52);
        memcpy(&z, &zbits, sizeof z);
    }
    tx[0] = (double)(int32_t)z;
    z = (z - tx[0]) * two24;
    tx[1] = (double)(int32_t)z;
    z = (z - tx[1]) * two24;
    tx[2] = z;
    // skip zero terms; the first is not zero
    nx = 3;
    while (nx > 1 && tx[nx - 1] == 0.0) {
        nx -= 1;
    }
    n = efs_rem_pio2_large(tx, nx, ty, e0);
    if (bits >> 63 != 0) {
        y[0] = -ty[0];
        y[1] = -ty[1];
        return -n;
    }
    y[0] = ty[0];
    y[1] = ty[1];
    return n;
}

// The sine kernel on [-pi/4, pi/4] (fdlibm k_sin.c): sin(x + y), y the tail of x (used when
// iy != 0).
static double efs_k_sin(double x, double y, int iy)
{
    const double s1 = -0x1.5555555555549p-3;
    const double s2 = 0x1.111111110f8a6p-7;
    const double s3 = -0x1.a01a019c161d5p-13;
    const double s4 = 0x1.71de357b1fe7dp-19;
    const double s5 = -0x1.ae5e68a2b9cebp-26;
    const double s6 = 0x1.5d93a5acfd57cp-33;
    const double z = x * x;
    const double w = z * z;
    const double r = (s2 + z * (s3 + z * s4)) + (z * w) * (s5 + z * s6);
    const double v = z * x;
    if (iy == 0) {
        return x + v * (s1 + z * r);
    }
    return x - (((z * (0.5 * y - v * r)) - y) - v * s1);
}

// The cosine kernel on [-pi/4, pi/4] (FreeBSD k_cos.c): cos(x + y), y the tail of x.
static double efs_k_cos(double x, double y)
{
    const double c1 = 0x1.555555555554cp-5;
    const double c2 = -0x1.6c16c16c15177p-10;
    const double c3 = 0x1.a01a019cb159p-16;
    const double c4 = -0x1.27e4f809c52adp-22;
    const double c5 = 0x1.1ee9ebdb4b1c4p-29;
    const double c6 = -0x1.8fae9be8838d4p-37;
    const double z = x * x;
    const double w = z * z;
    const double r = z * (c1 + z * (c2 + z * c3)) + (w * w) * (c4 + z * (c5 + z * c6));
    const double hz = 0.5 * z;
    const double v = 1.0 - hz;
    return v + (((1.0 - v) - hz) + (z * r - x * y));
}
{%- endif %}
{%- if has_sin %}

// The sine (fdlibm s_sin.c), within 1 ulp; NaN for infinities and NaN.
static double efs_sin(double x)
{
    uint64_t bits;
    uint32_t ix;
    double y[2];
    int n;
    memcpy(&bits, &x, sizeof bits);
    ix = (uint32_t)(bits >> 32) & 0x7fffffffu;
    if (ix <= 0x3fe921fbu) {
        // |x| <~ pi/4
        if (ix < 0x3e500000u) {
            return x; // |x| < 2^-26
        }
        return efs_k_sin(x, 0.0, 0);
    }
    if (ix >= 0x7ff00000u) {
        return x - x; // inf or NaN
    }
    n = efs_rem_pio2(x, y);
    switch (n & 3) {
    case 0:
        return efs_k_sin(y[0], y[1], 1);
    case 1:
        return efs_k_cos(y[0], y[1]);
    case 2:
        return -efs_k_sin(y[0], y[1], 1);
    default:
        return -efs_k_cos(y[0], y[1]);
    }
}
{%- endif %}
{%- if has_cos %}

// The cosine (fdlibm s_cos.c), within 1 ulp; NaN for infinities and NaN.
static double efs_cos(double x)
{
    uint64_t bits;
    uint32_t ix;
    double y[2];
    int n;
    memcpy(&bits, &x, sizeof bits);
    ix = (uint32_t)(bits >> 32) & 0x7fffffffu;
    if (ix <= 0x3fe921fbu) {
        // |x| <~ pi/4
        if (ix < 0x3e46a09eu) {
            return 1.0; // |x| < 2^-27 * sqrt(2)
        }
        return efs_k_cos(x, 0.0);
    }
    if (ix >= 0x7ff00000u) {
        return x - x; // inf or NaN
    }
    n = efs_rem_pio2(x, y);
    switch (n & 3) {
    case 0:
        return efs_k_cos(y[0], y[1]);
    case 1:
        return -efs_k_sin(y[0], y[1], 1);
    case 2:
        return -efs_k_cos(y[0], y[1]);
    default:
        return efs_k_sin(y[0], y[1], 1);
    }
}
{%- endif %}
{%- if has_exp %}

// Portable binary64 exponential, within 1 ulp: a transcription of portable64.rs, after
// FreeBSD msun e_exp.c. Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
// Developed at SunSoft, a Sun Microsystems, Inc. business. Permission to use, copy, modify,
// and distribute this software is freely granted, provided that this notice is preserved.
static double efs_exp(double x)
{
    const double o_threshold = 0x1.62e42fefa39efp+9;
    const double u_threshold = -0x1.74910d52d3051p+9;
    const double ln2_hi = 0x1.62e42feep-1;
    const double ln2_lo = 0x1.a39ef35793c76p-33;
    const double inv_ln2 = 0x1.71547652b82fep+0;
    const double p1 = 0x1.555555555553ep-3;
    const double p2 = -0x1.6c16c16bebd93p-9;
    const double p3 = 0x1.1566aaf25de2cp-14;
    const double p4 = -0x1.bbd41c5d26bf1p-20;
    const double p5 = 0x1.6376972bea4d0p-25;
    const double x1p1023 = 0x1p1023;
    const double twom1000 = 0x1p-1000;
    uint64_t bits;
    uint32_t hx;
    int neg, k;
    double hi, lo, r, t, c, y, twopk;
    memcpy(&bits, &x, sizeof bits);
    neg = (int)(bits >> 63);
    hx = (uint32_t)(bits >> 32) & 0x7fffffffu;
    if (hx >= 0x40862e42u) {
        // |x| >= 709.78...
        if (hx >= 0x7ff00000u) {
            if (x != x) {
                return x + x; // NaN
            }
            return neg ? 0.0 : x; // exp(-inf) = 0, exp(+inf) = inf
        }
        if (x > o_threshold) {
            return x1p1023 * x1p1023; // overflow: +inf
        }
        if (x < u_threshold) {
            return twom1000 * twom1000; // underflow: +0
        }
    }
    // argument reduction: x = k*ln2 + (hi - lo)
    if (hx > 0x3fd62e42u) {
        // |x| > 0.5 ln2
        if (hx < 0x3ff0a2b2u) {
            // |x| < 1.5 ln2
            if (neg) {
                k = -1;
                hi = x + ln2_hi;
                lo = -ln2_lo;
            } else {
                k = 1;
                hi = x - ln2_hi;
                lo = ln2_lo;
            }
        } else {
            double tk;
            k = (int)(inv_ln2 * x + (neg ? -0.5 : 0.5));
            tk = (double)k;
            hi = x - tk * ln2_hi; // tk*ln2_hi is exact here
            lo = tk * ln2_lo;
        }
    } else if (hx < 0x3e300000u) {
        return 1.0 + x; // |x| < 2^-28
    } else {
        k = 0;
        hi = x;
        lo = 0.0;
    }
    r = hi - lo;
    // r is now in the primary range
    t = r * r;
    c = r - t * (p1 + t * (p2 + t * (p3 + t * (p4 + t * p5))));
    if (k == 0) {
        return 1.0 - ((r * c) / (c - 2.0) - r);
    }
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi);
    if (k >= -1021) {
        if (k == 1024) {
            return (y * 2.0) * x1p1023;
        }
        bits = (uint64_t)(0x3ff + k) << 52;
        memcpy(&twopk, &bits, sizeof twopk);
        return y * twopk;
    }
    // the result is subnormal or tiny: scale by 2^(k+1000) exactly, then round once
    bits = (uint64_t)(0x3ff + 1000 + k) << 52;
    memcpy(&twopk, &bits, sizeof twopk);
    return (y * twopk) * twom1000;
}
{%- endif %}
{%- if has_ln || has_log2 || has_log10 %}

// Portable binary64 logarithms: a transcription of portable64.rs, after FreeBSD msun e_log.c,
// e_log2.c, e_log10.c and k_log.h. Copyright (C) 1993 by Sun Microsystems, Inc. All rights
// reserved. Developed at SunSoft, a Sun Microsystems, Inc. business. Permission to use, copy,
// modify, and distribute this software is freely granted, provided that this notice is
// preserved.

// log(1 + f) - f + f*f/2 for f in [sqrt(2)/2 - 1, sqrt(2) - 1] (FreeBSD k_log.h k_log1p).
static double efs_k_log1p(double f)
{
    const double lg1 = 0x1.5555555555593p-1;
    const double lg2 = 0x1.999999997fa04p-2;
    const double lg3 = 0x1.2492494229359p-2;
    const double lg4 = 0x1.c71c51d8e78afp-3;
    const double lg5 = 0x1.7466496cb03dep-3;
    const double lg6 = 0x1.39a09d078c69fp-3;
    const double lg7 = 0x1.2f112df3e5244p-3;
    const double s = f / (2.0 + f);
    const double z = s * s;
    const double w = z * z;
    const double t1 = w * (lg2 + w * (lg4 + w * lg6));
    const double t2 = z * (lg1 + w * (lg3 + w * (lg5 + w * lg7)));
    const double r = t2 + t1;
    const double hfsq = 0.5 * f * f;
    return s * (hfsq + r);
}

// Splits x (positive, finite, not zero) as 2^k * (1 + f), 1 + f in [sqrt(2)/2, sqrt(2)),
// exactly; returns f and stores k.
static double efs_log_reduce(double x, int *kp)
{
    const double two54 = 0x1p54;
    uint64_t bits;
    uint32_t hx, i;
    int k = 0;
    double m;
    memcpy(&bits, &x, sizeof bits);
    if (bits < 0x0010000000000000u) {
        // subnormal: scale up
        const double scaled = x * two54;
        k = -54;
        memcpy(&bits, &scaled, sizeof bits);
    }
    hx = (uint32_t)(bits >> 32);
    k += (int)(hx >> 20) - 1023;
    hx &= 0x000fffffu;
    i = (hx + 0x00095f64u) & 0x00100000u;
    // normalize x or x/2
    bits = ((uint64_t)(hx | (i ^ 0x3ff00000u)) << 32) | (bits & 0xffffffffu);
    memcpy(&m, &bits, sizeof m);
    k += (int)(i >> 20);
    *kp = k;
    return m - 1.0;
}
{%- endif %}
{%- if has_ln %}

// The natural logarithm (fdlibm e_log.c reduction, k_log1p kernel), within 1 ulp.
static double efs_ln(double x)
{
    const double ln2_hi = 0x1.62e42feep-1;
    const double ln2_lo = 0x1.a39ef35793c76p-33;
    uint64_t bits;
    int k;
    double f, hfsq, r, dk;
    memcpy(&bits, &x, sizeof bits);
    if (bits << 1 == 0) {
        return -HUGE_VAL; // ln(+-0)
    }
    if (bits >> 63 != 0 || bits >= 0x7ff0000000000000u) {
        return x == HUGE_VAL ? x : NAN; // +inf, or negative or NaN
    }
    if (bits == 0x3ff0000000000000u) {
        return 0.0;
    }
    f = efs_log_reduce(x, &k);
    hfsq = 0.5 * f * f;
    r = efs_k_log1p(f);
    dk = (double)k;
    return (((r + dk * ln2_lo) - hfsq) + f) + dk * ln2_hi;
}
{%- endif %}
{%- if has_log2 %}

// The base-2 logarithm (FreeBSD e_log2.c), within 1 ulp.
static double efs_log2(double x)
{
    const double ivln2hi = 0x1.71547652p+0;
    const double ivln2lo = 0x1.705fc2eefa2p-33;
    uint64_t bits;
    int k;
    double f, hfsq, r, hi, lo, val_hi, val_lo, y, w;
    memcpy(&bits, &x, sizeof bits);
    if (bits << 1 == 0) {
        return -HUGE_VAL; // log2(+-0)
    }
    if (bits >> 63 != 0 || bits >= 0x7ff0000000000000u) {
        return x == HUGE_VAL ? x : NAN; // +inf, or negative or NaN
    }
    if (bits == 0x3ff0000000000000u) {
        return 0.0;
    }
    f = efs_log_reduce(x, &k);
    hfsq = 0.5 * f * f;
    r = efs_k_log1p(f);
    hi = f - hfsq;
    memcpy(&bits, &hi, sizeof bits);
    bits &= 0xffffffff00000000u;
    memcpy(&hi, &bits, sizeof hi);
    lo = ((f - hi) - hfsq) + r;
    val_hi = hi * ivln2hi;
    val_lo = (lo + hi) * ivln2lo + lo * ivln2hi;
    y = (double)k;
    w = y + val_hi;
    val_lo += (y - w) + val_hi;
    return val_lo + w;
}
{%- endif %}
{%- if has_log10 %}

// The base-10 logarithm (FreeBSD e_log10.c), within 1 ulp.
static double efs_log10(double x)
{
    const double ivln10hi = 0x1.bcb7b152p-2;
    const double ivln10lo = 0x1.b9438ca9aadd5p-36;
    const double log10_2hi = 0x1.34413509f6p-2;
    const double log10_2lo = 0x1.9fef311f12b36p-42;
    uint64_t bits;
    int k;
    double f, hfsq, r, hi, lo, val_hi, val_lo, y, y2, w;
    memcpy(&bits, &x, sizeof bits);
    if (bits << 1 == 0) {
        return -HUGE_VAL; // log10(+-0)
    }
    if (bits >> 63 != 0 || bits >= 0x7ff0000000000000u) {
        return x == HUGE_VAL ? x : NAN; // +inf, or negative or NaN
    }
    if (bits == 0x3ff0000000000000u) {
        return 0.0;
    }
    f = efs_log_reduce(x, &k);
    hfsq = 0.5 * f * f;
    r = efs_k_log1p(f);
    hi = f - hfsq;
    memcpy(&bits, &hi, sizeof bits);
    bits &= 0xffffffff00000000u;
    memcpy(&hi, &bits, sizeof hi);
    lo = ((f - hi) - hfsq) + r;
    val_hi = hi * ivln10hi;
    y = (double)k;
    y2 = y * log10_2hi;
    val_lo = (y * log10_2lo + (lo + hi) * ivln10lo) + lo * ivln10hi;
    w = y2 + val_hi;
    val_lo += (y2 - w) + val_hi;
    return val_lo + w;
}
{%- endif %}
{%- if has_cbrt %}

// Portable binary64 real cube root: a transcription of efs-ir/src/ops/portable64.rs (the
// source of truth), the FreeBSD/musl algorithm (s_cbrt.c, Copyright (C) 1993 by Sun
// Microsystems, Inc.; permission to use, copy, modify, and distribute this software is freely
// granted, provided that this notice is preserved), in plain IEEE-754 arithmetic.
static double efs_cbrt(double x)
{
    const uint32_t b1 = 715094163u;
    const uint32_t b2 = 696219795u;
    const double p0 = 0x1.e03e60f61e692p+0;
    const double p1 = -0x1.e28e092f02420p+0;
    const double p2 = 0x1.9f1604a49d6c2p+0;
    const double p3 = -0x1.844cbbee751d9p-1;
    const double p4 = 0x1.2b000d4e4edd7p-3;
    uint64_t bits;
    uint32_t hx;
    double t, r, s, w;
    memcpy(&bits, &x, sizeof bits);
    hx = (uint32_t)(bits >> 32) & 0x7fffffffu;
    if (hx >= 0x7ff00000u) {
        return x + x;
    }
    if (hx < 0x00100000u) {
        const double scaled = x * 0x1p54;
        memcpy(&bits, &scaled, sizeof bits);
        hx = (uint32_t)(bits >> 32) & 0x7fffffffu;
        if (hx == 0u) {
            return x;
        }
        hx = hx / 3u + b2;
    } else {
        hx = hx / 3u + b1;
    }
    bits = (bits & ((uint64_t)1 << 63)) | ((uint64_t)hx << 32);
    memcpy(&t, &bits, sizeof t);
    r = (t * t) * (t / x);
    t = t * ((p0 + r * (p1 + r * p2)) + ((r * r) * r) * (p3 + r * p4));
    memcpy(&bits, &t, sizeof bits);
    bits = (bits + (uint64_t)0x80000000u) & (uint64_t)0xffffffffc0000000u;
    memcpy(&t, &bits, sizeof t);
    s = t * t;
    r = x / s;
    w = t + t;
    r = (r - t) / (w + r);
    return t + t * r;
}
{%- endif %}
