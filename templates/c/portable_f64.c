{%- if has_portable %}

// The IEEE-754 bit pattern of x, and the double of a bit pattern: the controller's only
// memcpy between a double and an integer (MISRA C:2012 deviation D1, rule 21.15).
static inline uint64_t efs_bits(double x)
{
    uint64_t b;
    (void)memcpy(&b, &x, sizeof b);
    return b;
}

static inline double efs_from_bits(uint64_t b)
{
    double x;
    (void)memcpy(&x, &b, sizeof x);
    return x;
}
{%- endif %}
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
    int e = n;
    int biased;
    if (e > 1023) {
        y *= x1p1023;
        e -= 1023;
        if (e > 1023) {
            y *= x1p1023;
            e -= 1023;
            if (e > 1023) {
                e = 1023;
            }
        }
    } else if (e < -1022) {
        y *= x1p_969;
        e += 969;
        if (e < -1022) {
            y *= x1p_969;
            e += 969;
            if (e < -1022) {
                e = -1022;
            }
        }
    } else {
        // 2^e is a normal number: one multiplication below
    }
    biased = 0x3ff + e;
    return y * efs_from_bits(((uint64_t)biased) << 52u);
}

// Whether x is +0 or -0, by its bits.
static int efs_is_zero(double x)
{
    return ((efs_bits(x) << 1u) == 0u) ? 1 : 0;
}

// (double)(int32_t)v: v truncated toward zero to a 32-bit integer (|v| < 2^31).
static double efs_trunc_i32(double v)
{
    const int32_t i = (int32_t)v;
    return (double)i;
}

// Payne-Hanek reduction of a huge argument (fdlibm k_rem_pio2.c, prec = 1): x is
// sum(x[i] * 2^(e0 - 24*i)) over i < nx with 24-bit integers x[i]; returns n mod 8 and
// y[0] + y[1] = x - n*pi/2. The 24-bit chunks iq[] are held unsigned (they are in
// [0, 2^24)), so every shift and mask is on an unsigned value.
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
        0x73a8c9, 0x60e27b, 0xc08c6b
    };
    // pi/2 in 24-bit pieces
    static const double pio2[5] = {
        0x1.921fb4p+0, 0x1.4442dp-24, 0x1.846988p-48, 0x1.8cc516p-72, 0x1.01b838p-96
    };
    const double two24 = 0x1p24;
    const double twon24 = 0x1p-24;
    const int jk = 4;
    const int jp = 4;
    const int jx = nx - 1;
    int jv;
    int q0;
    int jz;
    int n;
    int ih;
    int i;
    int j;
    int k;
    int again;
    uint32_t low;
    double z;
    double fw;
    double f[20];
    double q[20];
    double fq[20];
    uint32_t iq[20];
    for (i = 0; i < 20; i++) {
        f[i] = 0.0;
        q[i] = 0.0;
        fq[i] = 0.0;
        iq[i] = 0u;
    }
    jv = (e0 - 3) / 24;
    if (jv < 0) {
        jv = 0;
    }
    q0 = e0 - (24 * (jv + 1));
    for (i = 0; i <= (jx + jk); i++) {
        f[i] = ((jv + i) < jx) ? 0.0 : (double)ipio2[(jv + i) - jx];
    }
    for (i = 0; i <= jk; i++) {
        fw = 0.0;
        for (j = 0; j <= jx; j++) {
            fw += x[j] * f[(jx + i) - j];
        }
        q[i] = fw;
    }
    jz = jk;
    again = 1;
    while (again != 0) {
        again = 0;
        // distill q[] into iq[] reversingly
        z = q[jz];
        i = 0;
        for (j = jz; j > 0; j--) {
            double chunk;
            fw = efs_trunc_i32(twon24 * z);
            chunk = z - (two24 * fw);
            iq[i] = (uint32_t)(int32_t)chunk;
            z = q[j - 1] + fw;
            i++;
        }
        // compute n
        z = efs_scalbn(z, q0);
        {
            const double eighth = z * 0.125;
            const int64_t whole = (int64_t)eighth;
            z -= 8.0 * (double)whole; // trim off the integer part >= 8
        }
        n = (int)z;
        z -= (double)n;
        ih = 0;
        if (q0 > 0) {
            // need iq[jz-1] to determine n
            const int up = 24 - q0;
            const int down = 23 - q0;
            const uint32_t t = iq[jz - 1] >> (uint32_t)up;
            const uint32_t rest = iq[jz - 1] - (t << (uint32_t)up);
            n += (int)t;
            iq[jz - 1] = rest;
            ih = (int)(uint32_t)(rest >> (uint32_t)down);
        } else if (q0 == 0) {
            const uint32_t top = iq[jz - 1] >> 23u;
            ih = (int)top;
        } else if (z >= 0.5) {
            ih = 2;
        } else {
            // ih stays 0
        }
        if (ih > 0) {
            // q > 0.5: use 1 - q
            int carry = 0;
            n += 1;
            for (i = 0; i < jz; i++) {
                const uint32_t w = iq[i];
                if (carry == 0) {
                    if (w != 0u) {
                        carry = 1;
                        iq[i] = 0x01000000u - w;
                    }
                } else {
                    iq[i] = 0x00ffffffu - w;
                }
            }
            if (q0 == 1) {
                iq[jz - 1] &= 0x007fffffu;
            } else if (q0 == 2) {
                iq[jz - 1] &= 0x003fffffu;
            } else {
                // no masking
            }
            if (ih == 2) {
                z = 1.0 - z;
                if (carry != 0) {
                    z -= efs_scalbn(1.0, q0);
                }
            }
        }
        // check if recomputation is needed
        if (efs_is_zero(z) != 0) {
            uint32_t acc = 0u;
            for (i = jz - 1; i >= jk; i--) {
                acc |= iq[i];
            }
            if (acc == 0u) {
                // k = the number of terms needed
                k = 1;
                while (iq[jk - k] == 0u) {
                    k++;
                }
                // add q[jz+1] to q[jz+k]
                for (i = jz + 1; i <= (jz + k); i++) {
                    f[jx + i] = (double)ipio2[jv + i];
                    fw = 0.0;
                    for (j = 0; j <= jx; j++) {
                        fw += x[j] * f[(jx + i) - j];
                    }
                    q[i] = fw;
                }
                jz += k;
                again = 1;
            }
        }
    }
    // chop off zero terms
    if (efs_is_zero(z) != 0) {
        jz -= 1;
        q0 -= 24;
        while (iq[jz] == 0u) {
            jz -= 1;
            q0 -= 24;
        }
    } else {
        // break z into 24-bit pieces if necessary
        z = efs_scalbn(z, -q0);
        if (z >= two24) {
            double chunk;
            fw = efs_trunc_i32(twon24 * z);
            chunk = z - (two24 * fw);
            iq[jz] = (uint32_t)(int32_t)chunk;
            jz += 1;
            q0 += 24;
            iq[jz] = (uint32_t)(int32_t)fw;
        } else {
            iq[jz] = (uint32_t)(int32_t)z;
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
        for (k = 0; (k <= jp) && (k <= (jz - i)); k++) {
            fw += pio2[k] * q[i + k];
        }
        fq[jz - i] = fw;
    }
    // compress fq[] into y[0] + y[1]
    fw = 0.0;
    for (i = jz; i >= 0; i--) {
        fw += fq[i];
    }
    y[0] = (ih == 0) ? fw : -fw;
    fw = fq[0] - fw;
    for (i = 1; i <= jz; i++) {
        fw += fq[i];
    }
    y[1] = (ih == 0) ? fw : -fw;
    low = (uint32_t)n & 7u;
    return (int)low;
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
    const uint64_t bits = efs_bits(x);
    const uint32_t hi_word = (uint32_t)(bits >> 32u);
    const uint32_t ix = hi_word & 0x7fffffffu;
    const uint32_t ex_bits = ix >> 20u;
    int n;
    if (ix < 0x413921fbu) {
        // |x| < 2^20 * pi/2: n = rint(x * 2/pi) (round to nearest by adding 1.5 * 2^52)
        const double f_n = ((x * inv_pio2) + to_int) - to_int;
        const int ex = (int)ex_bits;
        double r;
        double w;
        double y0;
        double t;
        uint32_t ey_bits;
        int ey;
        n = (int)f_n;
        r = x - (f_n * pio2_1);
        w = f_n * pio2_1t; // first round, good to 85 bits
        y0 = r - w;
        ey_bits = (uint32_t)(efs_bits(y0) >> 52u) & 0x7ffu;
        ey = (int)ey_bits;
        if ((ex - ey) > 16) {
            // second round, good to 118 bits
            t = r;
            w = f_n * pio2_2;
            r = t - w;
            w = (f_n * pio2_2t) - ((t - r) - w);
            y0 = r - w;
            ey_bits = (uint32_t)(efs_bits(y0) >> 52u) & 0x7ffu;
            ey = (int)ey_bits;
            if ((ex - ey) > 49) {
                // third round, good to 151 bits, covers all cases
                t = r;
                w = f_n * pio2_3;
                r = t - w;
                w = (f_n * pio2_3t) - ((t - r) - w);
                y0 = r - w;
            }
        }
        y[0] = y0;
        y[1] = (r - y0) - w;
    } else {
        // huge |x|: z = |x| scaled to [2^23, 2^24), split into three 24-bit pieces
        const int e0 = (int)ex_bits - (0x3ff + 23);
        const uint64_t zbits = (bits & 0x000fffffffffffffu) | (((uint64_t)0x3ff + 23u) << 52u);
        double z = efs_from_bits(zbits);
        double tx[3];
        double ty[2];
        int nx;
        tx[0] = efs_trunc_i32(z);
        z = (z - tx[0]) * two24;
        tx[1] = efs_trunc_i32(z);
        z = (z - tx[1]) * two24;
        tx[2] = z;
        // skip zero terms; the first is not zero
        nx = 3;
        while ((nx > 1) && (efs_is_zero(tx[nx - 1]) != 0)) {
            nx -= 1;
        }
        n = efs_rem_pio2_large(tx, nx, ty, e0);
        if ((bits >> 63u) != 0u) {
            y[0] = -ty[0];
            y[1] = -ty[1];
            n = -n;
        } else {
            y[0] = ty[0];
            y[1] = ty[1];
        }
    }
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
    const double r = (s2 + (z * (s3 + (z * s4)))) + ((z * w) * (s5 + (z * s6)));
    const double v = z * x;
    double result;
    if (iy == 0) {
        result = x + (v * (s1 + (z * r)));
    } else {
        result = x - (((z * ((0.5 * y) - (v * r))) - y) - (v * s1));
    }
    return result;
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
    const double r = (z * (c1 + (z * (c2 + (z * c3))))) + ((w * w) * (c4 + (z * (c5 + (z * c6)))));
    const double hz = 0.5 * z;
    const double v = 1.0 - hz;
    return v + (((1.0 - v) - hz) + ((z * r) - (x * y)));
}
{%- endif %}
{%- if has_sin %}

// The sine (fdlibm s_sin.c), within 1 ulp; NaN for infinities and NaN.
static double efs_sin(double x)
{
    const uint32_t ix = (uint32_t)(efs_bits(x) >> 32u) & 0x7fffffffu;
    double result;
    if (ix <= 0x3fe921fbu) {
        // |x| <~ pi/4
        if (ix < 0x3e500000u) {
            result = x; // |x| < 2^-26
        } else {
            result = efs_k_sin(x, 0.0, 0);
        }
    } else if (ix >= 0x7ff00000u) {
        result = x - x; // inf or NaN
    } else {
        double y[2];
        const uint32_t quadrant = (uint32_t)efs_rem_pio2(x, y) & 3u;
        switch (quadrant) {
        case 0u:
            result = efs_k_sin(y[0], y[1], 1);
            break;
        case 1u:
            result = efs_k_cos(y[0], y[1]);
            break;
        case 2u:
            result = -efs_k_sin(y[0], y[1], 1);
            break;
        default:
            result = -efs_k_cos(y[0], y[1]);
            break;
        }
    }
    return result;
}
{%- endif %}
{%- if has_cos %}

// The cosine (fdlibm s_cos.c), within 1 ulp; NaN for infinities and NaN.
static double efs_cos(double x)
{
    const uint32_t ix = (uint32_t)(efs_bits(x) >> 32u) & 0x7fffffffu;
    double result;
    if (ix <= 0x3fe921fbu) {
        // |x| <~ pi/4
        if (ix < 0x3e46a09eu) {
            result = 1.0; // |x| < 2^-27 * sqrt(2)
        } else {
            result = efs_k_cos(x, 0.0);
        }
    } else if (ix >= 0x7ff00000u) {
        result = x - x; // inf or NaN
    } else {
        double y[2];
        const uint32_t quadrant = (uint32_t)efs_rem_pio2(x, y) & 3u;
        switch (quadrant) {
        case 0u:
            result = efs_k_cos(y[0], y[1]);
            break;
        case 1u:
            result = -efs_k_sin(y[0], y[1], 1);
            break;
        case 2u:
            result = -efs_k_cos(y[0], y[1]);
            break;
        default:
            result = efs_k_sin(y[0], y[1], 1);
            break;
        }
    }
    return result;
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
    const uint64_t bits = efs_bits(x);
    const uint32_t hx = (uint32_t)(bits >> 32u) & 0x7fffffffu;
    int neg = 0;
    int done = 0;
    int k = 0;
    double result = 0.0;
    double hi = 0.0;
    double lo = 0.0;
    if ((bits >> 63u) != 0u) {
        neg = 1;
    }
    if (hx >= 0x40862e42u) {
        // |x| >= 709.78...
        if (hx >= 0x7ff00000u) {
            if ((bits & 0x7fffffffffffffffu) > 0x7ff0000000000000u) {
                result = x + x; // NaN
            } else {
                result = (neg != 0) ? 0.0 : x; // exp(-inf) = 0, exp(+inf) = inf
            }
            done = 1;
        } else if (x > o_threshold) {
            result = x1p1023 * x1p1023; // overflow: +inf
            done = 1;
        } else if (x < u_threshold) {
            result = twom1000 * twom1000; // underflow: +0
            done = 1;
        } else {
            // in range: reduced below
        }
    }
    if (done == 0) {
        // argument reduction: x = k*ln2 + (hi - lo)
        if (hx > 0x3fd62e42u) {
            // |x| > 0.5 ln2
            if (hx < 0x3ff0a2b2u) {
                // |x| < 1.5 ln2
                if (neg != 0) {
                    k = -1;
                    hi = x + ln2_hi;
                    lo = -ln2_lo;
                } else {
                    k = 1;
                    hi = x - ln2_hi;
                    lo = ln2_lo;
                }
            } else {
                const double kf = (inv_ln2 * x) + ((neg != 0) ? -0.5 : 0.5);
                double tk;
                k = (int)kf;
                tk = (double)k;
                hi = x - (tk * ln2_hi); // tk*ln2_hi is exact here
                lo = tk * ln2_lo;
            }
        } else if (hx < 0x3e300000u) {
            result = 1.0 + x; // |x| < 2^-28
            done = 1;
        } else {
            k = 0;
            hi = x;
            lo = 0.0;
        }
    }
    if (done == 0) {
        const double r = hi - lo;
        // r is now in the primary range
        const double t = r * r;
        const double c = r - (t * (p1 + (t * (p2 + (t * (p3 + (t * (p4 + (t * p5)))))))));
        if (k == 0) {
            result = 1.0 - (((r * c) / (c - 2.0)) - r);
        } else {
            const double y = 1.0 - ((lo - ((r * c) / (2.0 - c))) - hi);
            if (k >= -1021) {
                if (k == 1024) {
                    result = (y * 2.0) * x1p1023;
                } else {
                    const int biased = 0x3ff + k;
                    result = y * efs_from_bits(((uint64_t)biased) << 52u);
                }
            } else {
                // the result is subnormal or tiny: scale by 2^(k+1000) exactly, then round once
                const int biased = 0x3ff + 1000 + k;
                result = (y * efs_from_bits(((uint64_t)biased) << 52u)) * twom1000;
            }
        }
    }
    return result;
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
    const double t1 = w * (lg2 + (w * (lg4 + (w * lg6))));
    const double t2 = z * (lg1 + (w * (lg3 + (w * (lg5 + (w * lg7))))));
    const double r = t2 + t1;
    const double hfsq = (0.5 * f) * f;
    return s * (hfsq + r);
}

// Splits x (positive, finite, not zero) as 2^k * (1 + f), 1 + f in [sqrt(2)/2, sqrt(2)),
// exactly; returns f and stores k.
static double efs_log_reduce(double x, int *kp)
{
    const double two54 = 0x1p54;
    uint64_t bits = efs_bits(x);
    uint32_t hx;
    uint32_t i;
    uint32_t e;
    uint32_t top;
    int k = 0;
    if (bits < 0x0010000000000000u) {
        // subnormal: scale up
        k = -54;
        bits = efs_bits(x * two54);
    }
    hx = (uint32_t)(bits >> 32u);
    e = hx >> 20u;
    k += (int)e - 1023;
    hx &= 0x000fffffu;
    i = (hx + 0x00095f64u) & 0x00100000u;
    // normalize x or x/2
    top = hx | (i ^ 0x3ff00000u);
    bits = (((uint64_t)top) << 32u) | (bits & 0xffffffffu);
    e = i >> 20u;
    k += (int)e;
    *kp = k;
    return efs_from_bits(bits) - 1.0;
}
{%- endif %}
{%- if has_ln %}

// The natural logarithm (fdlibm e_log.c reduction, k_log1p kernel), within 1 ulp.
static double efs_ln(double x)
{
    const double ln2_hi = 0x1.62e42feep-1;
    const double ln2_lo = 0x1.a39ef35793c76p-33;
    const uint64_t bits = efs_bits(x);
    double result;
    if ((bits << 1u) == 0u) {
        result = -HUGE_VAL; // ln(+-0)
    } else if (((bits >> 63u) != 0u) || (bits >= 0x7ff0000000000000u)) {
        // +inf, or negative or NaN
        result = (bits == 0x7ff0000000000000u) ? x : efs_from_bits(0x7ff8000000000000u);
    } else if (bits == 0x3ff0000000000000u) {
        result = 0.0;
    } else {
        int k;
        const double f = efs_log_reduce(x, &k);
        const double hfsq = (0.5 * f) * f;
        const double r = efs_k_log1p(f);
        const double dk = (double)k;
        result = (((r + (dk * ln2_lo)) - hfsq) + f) + (dk * ln2_hi);
    }
    return result;
}
{%- endif %}
{%- if has_log2 %}

// The base-2 logarithm (FreeBSD e_log2.c), within 1 ulp.
static double efs_log2(double x)
{
    const double ivln2hi = 0x1.71547652p+0;
    const double ivln2lo = 0x1.705fc2eefa2p-33;
    const uint64_t bits = efs_bits(x);
    double result;
    if ((bits << 1u) == 0u) {
        result = -HUGE_VAL; // log2(+-0)
    } else if (((bits >> 63u) != 0u) || (bits >= 0x7ff0000000000000u)) {
        // +inf, or negative or NaN
        result = (bits == 0x7ff0000000000000u) ? x : efs_from_bits(0x7ff8000000000000u);
    } else if (bits == 0x3ff0000000000000u) {
        result = 0.0;
    } else {
        int k;
        const double f = efs_log_reduce(x, &k);
        const double hfsq = (0.5 * f) * f;
        const double r = efs_k_log1p(f);
        const double hi = efs_from_bits(efs_bits(f - hfsq) & 0xffffffff00000000u);
        const double lo = ((f - hi) - hfsq) + r;
        const double val_hi = hi * ivln2hi;
        const double y = (double)k;
        const double w = y + val_hi;
        double val_lo = ((lo + hi) * ivln2lo) + (lo * ivln2hi);
        val_lo += (y - w) + val_hi;
        result = val_lo + w;
    }
    return result;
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
    const uint64_t bits = efs_bits(x);
    double result;
    if ((bits << 1u) == 0u) {
        result = -HUGE_VAL; // log10(+-0)
    } else if (((bits >> 63u) != 0u) || (bits >= 0x7ff0000000000000u)) {
        // +inf, or negative or NaN
        result = (bits == 0x7ff0000000000000u) ? x : efs_from_bits(0x7ff8000000000000u);
    } else if (bits == 0x3ff0000000000000u) {
        result = 0.0;
    } else {
        int k;
        const double f = efs_log_reduce(x, &k);
        const double hfsq = (0.5 * f) * f;
        const double r = efs_k_log1p(f);
        const double hi = efs_from_bits(efs_bits(f - hfsq) & 0xffffffff00000000u);
        const double lo = ((f - hi) - hfsq) + r;
        const double val_hi = hi * ivln10hi;
        const double y = (double)k;
        const double y2 = y * log10_2hi;
        const double w = y2 + val_hi;
        double val_lo = ((y * log10_2lo) + ((lo + hi) * ivln10lo)) + (lo * ivln10hi);
        val_lo += (y2 - w) + val_hi;
        result = val_lo + w;
    }
    return result;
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
    uint64_t bits = efs_bits(x);
    uint32_t hx = (uint32_t)(bits >> 32u) & 0x7fffffffu;
    double result;
    if (hx >= 0x7ff00000u) {
        result = x + x;
    } else {
        int zero = 0;
        double t;
        double r;
        double s;
        double w;
        if (hx < 0x00100000u) {
            bits = efs_bits(x * 0x1p54);
            hx = (uint32_t)(bits >> 32u) & 0x7fffffffu;
            if (hx == 0u) {
                zero = 1;
            } else {
                hx = (hx / 3u) + b2;
            }
        } else {
            hx = (hx / 3u) + b1;
        }
        if (zero != 0) {
            result = x;
        } else {
            t = efs_from_bits((bits & (((uint64_t)1u) << 63u)) | (((uint64_t)hx) << 32u));
            r = (t * t) * (t / x);
            t = t * ((p0 + (r * (p1 + (r * p2)))) + (((r * r) * r) * (p3 + (r * p4))));
            t = efs_from_bits((efs_bits(t) + 0x80000000u) & 0xffffffffc0000000u);
            s = t * t;
            r = x / s;
            w = t + t;
            r = (r - t) / (w + r);
            result = t + (t * r);
        }
    }
    return result;
}
{%- endif %}
