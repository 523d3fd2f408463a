{%- if has_sin || has_cos || has_exp || has_ln || has_log2 || has_log10 || has_cbrt %}

/*
 * Portable binary32 elementary functions, the same algorithms (and bits) as the Rust
 * efs_ir::ops::portable32: plain IEEE-754 binary32 arithmetic and integer bit manipulation,
 * no binary64 arithmetic, no fused multiply-add, no library calls. Every result is within 1 ulp of the
 * correctly rounded value (checked exhaustively over all 2^32 inputs).
 *
 * Origins: exp/log from FreeBSD msun e_expf.c, e_logf.c, e_log2f.c, e_log10f.c, k_logf.h;
 * sin/cos kernels and cbrt from newlib kf_sin.c, kf_cos.c, sf_cbrt.c (fdlibm float versions);
 * the sin/cos argument reduction is an integer Payne-Hanek reduction (24-bit mantissa times a
 * 96-bit window of the bits of 2/pi) written for this project.
 *
 * Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
 * Developed at SunPro, a Sun Microsystems, Inc. business.
 * Permission to use, copy, modify, and distribute this software is freely granted,
 * provided that this notice is preserved.
 *
 * Float conversion by Ian Lance Taylor, Cygnus Support, ian@cygnus.com.
 */

// The bits of a binary32 value.
static inline uint32_t efs_f32_to_bits(float x)
{
    uint32_t u;
    (void)memcpy(&u, &x, sizeof u);
    return u;
}

// The binary32 value with the given bits.
static inline float efs_f32_from_bits(uint32_t u)
{
    float x;
    (void)memcpy(&x, &u, sizeof x);
    return x;
}
{%- endif %}
{%- if has_sin || has_cos %}

// Integer Payne-Hanek reduction of a finite x with |x| > pi/4: x = n*pi/2 + *y0 + *y1
// (n mod 4 returned, |*y0 + *y1| <= pi/4, *y1 a tail of about 24 more bits).
static uint32_t efs_rem_pio2f(float x, float *y0, float *y1)
{
    // 32 zero bits followed by the first 288 bits of 2/pi.
    static const uint32_t two_over_pi[10] = {
        0x00000000u, 0xA2F9836Eu, 0x4E441529u, 0xFC2757D1u, 0xF534DDC0u,
        0xDB629599u, 0x3C439041u, 0xFE5163ABu, 0xDEBBC561u, 0xB7246E3Au
    };
    const uint64_t pio4 = 0xC90FDAA22168C235u; // pi/4 * 2^64
    const uint64_t m32 = 0xFFFFFFFFu;
    const uint32_t ux = efs_f32_to_bits(x);
    const uint32_t ix = ux & 0x7fffffffu;
    const uint32_t mantissa = (ix & 0x007fffffu) | 0x00800000u;
    const uint64_t m = (uint64_t)mantissa;
    const uint32_t q = (ix >> 23u) - 121u;
    const uint32_t k = q >> 5u;
    const uint32_t sh = q & 31u;
    const uint64_t w0 = (((((uint64_t)two_over_pi[k]) << 32u) | two_over_pi[k + 1u]) >> (32u - sh)) & m32;
    const uint64_t w1 = (((((uint64_t)two_over_pi[k + 1u]) << 32u) | two_over_pi[k + 2u]) >> (32u - sh)) & m32;
    const uint64_t w2 = (((((uint64_t)two_over_pi[k + 2u]) << 32u) | two_over_pi[k + 3u]) >> (32u - sh)) & m32;
    const uint64_t p2 = m * w2;
    const uint64_t p1 = (m * w1) + (p2 >> 32u);
    const uint64_t p0 = (m * w0) + (p1 >> 32u);
    uint32_t n = (uint32_t)((p0 >> 29u) & 3u);
    const uint64_t frac = (p0 << 35u) | ((p1 & m32) << 3u) | ((p2 & m32) >> 29u);
    int neg = 0;
    int xneg = 0;
    uint64_t a = frac;
    if ((frac >> 63u) != 0u) {
        neg = 1;
    }
    if ((ux >> 31u) != 0u) {
        xneg = 1;
    }
    if (neg != 0) {
        n += 1u;
        a = 0u - frac;
    }
    if (a == 0u) {
        *y0 = 0.0f;
        *y1 = 0.0f;
    } else {
        uint64_t a1;
        uint64_t a0;
        uint64_t c1;
        uint64_t c0;
        uint64_t mid;
        uint64_t hi;
        uint32_t top;
        uint32_t next;
        int lz = 0;
        int e2;
        int biased;
        float h;
        float l;
        float t0;
        float t1;
        float scale;
        while ((a >> 63u) == 0u) {
            a <<= 1u;
            lz += 1;
        }
        a1 = a >> 32u;
        a0 = a & m32;
        c1 = pio4 >> 32u;
        c0 = pio4 & m32;
        mid = (((a0 * c0) >> 32u) + ((a1 * c0) & m32)) + ((a0 * c1) & m32);
        hi = (((a1 * c1) + ((a1 * c0) >> 32u)) + ((a0 * c1) >> 32u)) + (mid >> 32u);
        e2 = 1 - lz;
        if ((hi >> 63u) == 0u) {
            hi <<= 1u;
            e2 -= 1;
        }
        top = (uint32_t)(hi >> 40u);
        next = (uint32_t)((hi >> 16u) & 0x00ffffffu);
        h = (float)top;
        l = ((float)next) * 0x1p-24f;
        t0 = h + l;
        t1 = (h - t0) + l;
        biased = (e2 - 24) + 127;
        scale = efs_f32_from_bits(((uint32_t)biased) << 23u);
        *y0 = t0 * scale;
        *y1 = t1 * scale;
        if (neg != xneg) {
            *y0 = -*y0;
            *y1 = -*y1;
        }
        if (xneg != 0) {
            n = 0u - n;
        }
    }
    return n & 3u;
}

// sin(x + y) for |x| <= pi/4, y a tail of x (iy == 0: y is zero); fdlibm __kernel_sinf.
static float efs_k_sinf(float x, float y, int iy)
{
    const float s1 = -0x1.555556p-3f;
    const float s2 = 0x1.111112p-7f;
    const float s3 = -0x1.a01a02p-13f;
    const float s4 = 0x1.71de36p-19f;
    const float s5 = -0x1.ae5e68p-26f;
    const float s6 = 0x1.5d93a6p-33f;
    const float z = x * x;
    const float v = z * x;
    const float r = s2 + (z * (s3 + (z * (s4 + (z * (s5 + (z * s6)))))));
    float result;
    if (iy == 0) {
        result = x + (v * (s1 + (z * r)));
    } else {
        result = x - (((z * ((0.5f * y) - (v * r))) - y) - (v * s1));
    }
    return result;
}

// cos(x + y) for |x| <= pi/4, y a tail of x; fdlibm __kernel_cosf polynomial, evaluated with
// the rounding error of x*x recovered exactly.
static float efs_k_cosf(float x, float y)
{
    const float c1 = 0x1.555556p-5f;
    const float c2 = -0x1.6c16c2p-10f;
    const float c3 = 0x1.a01a02p-16f;
    const float c4 = -0x1.27e4f8p-22f;
    const float c5 = 0x1.1ee9ecp-29f;
    const float c6 = -0x1.8fae9cp-37f;
    const uint32_t ix = efs_f32_to_bits(x) & 0x7fffffffu;
    float result;
    if (ix < 0x32000000u) {
        result = 1.0f;
    } else {
        const float z = x * x;
        const float r = z * (c1 + (z * (c2 + (z * (c3 + (z * (c4 + (z * (c5 + (z * c6))))))))));
        const float xh = efs_f32_from_bits(efs_f32_to_bits(x) & 0xfffff000u);
        const float xl = x - xh;
        const float zl = (((xh * xh) - z) + ((xh * xl) + (xh * xl))) + (xl * xl);
        const float hz = 0.5f * z;
        const float w = 1.0f - hz;
        result = w + ((((1.0f - w) - hz) - (0.5f * zl)) + ((z * r) - (x * y)));
    }
    return result;
}
{%- endif %}
{%- if has_sin %}

// sin(x), within 1 ulp (fdlibm kernel, Sun Microsystems notice above; integer reduction).
static float efs_sinf(float x)
{
    const uint32_t ix = efs_f32_to_bits(x) & 0x7fffffffu;
    float result;
    if (ix <= 0x3f490fd8u) {
        if (ix < 0x39800000u) {
            result = x;
        } else {
            result = efs_k_sinf(x, 0.0f, 0);
        }
    } else if (ix >= 0x7f800000u) {
        result = efs_f32_from_bits(0x7fc00000u);
    } else {
        float y0;
        float y1;
        const uint32_t n = efs_rem_pio2f(x, &y0, &y1);
        switch (n) {
        case 0u:
            result = efs_k_sinf(y0, y1, 1);
            break;
        case 1u:
            result = efs_k_cosf(y0, y1);
            break;
        case 2u:
            result = -efs_k_sinf(y0, y1, 1);
            break;
        default:
            result = -efs_k_cosf(y0, y1);
            break;
        }
    }
    return result;
}
{%- endif %}
{%- if has_cos %}

// cos(x), within 1 ulp (fdlibm kernel, Sun Microsystems notice above; integer reduction).
static float efs_cosf(float x)
{
    const uint32_t ix = efs_f32_to_bits(x) & 0x7fffffffu;
    float result;
    if (ix <= 0x3f490fd8u) {
        if (ix < 0x39800000u) {
            result = 1.0f;
        } else {
            result = efs_k_cosf(x, 0.0f);
        }
    } else if (ix >= 0x7f800000u) {
        result = efs_f32_from_bits(0x7fc00000u);
    } else {
        float y0;
        float y1;
        const uint32_t n = efs_rem_pio2f(x, &y0, &y1);
        switch (n) {
        case 0u:
            result = efs_k_cosf(y0, y1);
            break;
        case 1u:
            result = -efs_k_sinf(y0, y1, 1);
            break;
        case 2u:
            result = -efs_k_cosf(y0, y1);
            break;
        default:
            result = efs_k_sinf(y0, y1, 1);
            break;
        }
    }
    return result;
}
{%- endif %}
{%- if has_exp %}

// e^x, within 1 ulp; FreeBSD msun e_expf.c (Sun Microsystems / Cygnus notice above).
static float efs_expf(float x)
{
    const float ln2hi = 0x1.62e4p-1f;
    const float ln2lo = 0x1.7f7d1cp-20f;
    const float invln2 = 0x1.715476p+0f;
    const float p1 = 0x1.55551ep-3f;
    const float p2 = -0x1.6aa42ap-9f;
    const uint32_t ux = efs_f32_to_bits(x);
    const uint32_t hx = ux & 0x7fffffffu;
    int neg = 0;
    int done = 0;
    float result = 0.0f;
    float hi = 0.0f;
    float lo = 0.0f;
    float xr = x;
    int32_t k = 0;
    if ((ux >> 31u) != 0u) {
        neg = 1;
    }
    if (hx >= 0x42b17218u) {
        if (hx > 0x7f800000u) {
            result = x + x;
            done = 1;
        } else if (hx == 0x7f800000u) {
            result = (neg != 0) ? 0.0f : x;
            done = 1;
        } else if (x > 0x1.62e3p+6f) {
            result = efs_f32_from_bits(0x7f800000u);
            done = 1;
        } else if (x < -0x1.9fe36ap+6f) {
            result = 0.0f;
            done = 1;
        } else {
            // in range: reduced below
        }
    }
    if (done == 0) {
        if (hx > 0x3eb17218u) {
            if (hx < 0x3f851592u) {
                if (neg != 0) {
                    hi = x + ln2hi;
                    lo = -ln2lo;
                    k = -1;
                } else {
                    hi = x - ln2hi;
                    lo = ln2lo;
                    k = 1;
                }
            } else {
                const float half = (neg != 0) ? -0.5f : 0.5f;
                const float kf = (invln2 * x) + half;
                float tk;
                k = (int32_t)kf;
                tk = (float)k;
                hi = x - (tk * ln2hi);
                lo = tk * ln2lo;
            }
            xr = hi - lo;
        } else if (hx < 0x31800000u) {
            result = 1.0f + x;
            done = 1;
        } else {
            // |x| small: no reduction (k = 0)
        }
    }
    if (done == 0) {
        const float t = xr * xr;
        const float c = xr - (t * (p1 + (t * p2)));
        float twopk;
        if (k >= -125) {
            twopk = efs_f32_from_bits(0x3f800000u + (((uint32_t)k) << 23u));
        } else {
            const int32_t kk = k + 100;
            twopk = efs_f32_from_bits(0x3f800000u + (((uint32_t)kk) << 23u));
        }
        if (k == 0) {
            result = 1.0f - (((xr * c) / (c - 2.0f)) - xr);
        } else {
            const float y = 1.0f - ((lo - ((xr * c) / (2.0f - c))) - hi);
            if (k >= -125) {
                if (k == 128) {
                    result = (y * 2.0f) * 0x1p+127f;
                } else {
                    result = y * twopk;
                }
            } else {
                result = (y * twopk) * 0x1p-100f;
            }
        }
    }
    return result;
}
{%- endif %}
{%- if has_ln %}

// ln(x), within 1 ulp; FreeBSD msun e_logf.c (Sun Microsystems / Cygnus notice above).
static float efs_lnf(float x)
{
    const float ln2_hi = 0x1.62e3p-1f;
    const float ln2_lo = 0x1.2fefa2p-17f;
    const float lg1 = 0x1.555554p-1f;
    const float lg2 = 0x1.999c26p-2f;
    const float lg3 = 0x1.23d3dcp-2f;
    const float lg4 = 0x1.f13c4cp-3f;
    uint32_t ix = efs_f32_to_bits(x);
    int32_t k = 0;
    int done = 0;
    float xs = x;
    float result = 0.0f;
    // ix < 0x00800000 as a signed integer: negative, zero or subnormal
    if (((ix >> 31u) != 0u) || (ix < 0x00800000u)) {
        if ((ix & 0x7fffffffu) == 0u) {
            result = efs_f32_from_bits(0xff800000u);
            done = 1;
        } else if ((ix >> 31u) != 0u) {
            result = efs_f32_from_bits(0x7fc00000u);
            done = 1;
        } else {
            k -= 25;
            xs *= 0x1p+25f;
            ix = efs_f32_to_bits(xs);
        }
    }
    if ((done == 0) && (ix >= 0x7f800000u)) {
        result = xs + xs;
        done = 1;
    }
    if (done == 0) {
        const uint32_t e = ix >> 23u;
        uint32_t i;
        uint32_t j;
        uint32_t ih;
        float f;
        float dk;
        k += (int32_t)e - 127;
        ix &= 0x007fffffu;
        i = (ix + 0x004afb20u) & 0x00800000u;
        xs = efs_f32_from_bits(ix | (i ^ 0x3f800000u));
        ih = i >> 23u;
        k += (int32_t)ih;
        f = xs - 1.0f;
        dk = (float)k;
        if ((0x007fffffu & (0x8000u + ix)) < 0xc000u) {
            if ((efs_f32_to_bits(f) << 1u) == 0u) {
                // f is zero
                if (k == 0) {
                    result = 0.0f;
                } else {
                    result = (dk * ln2_hi) + (dk * ln2_lo);
                }
            } else {
                const float r = (f * f) * (0.5f - (0x1.555556p-2f * f));
                if (k == 0) {
                    result = f - r;
                } else {
                    result = (dk * ln2_hi) - ((r - (dk * ln2_lo)) - f);
                }
            }
        } else {
            const float s = f / (2.0f + f);
            const float z = s * s;
            const float w = z * z;
            const float t1 = w * (lg2 + (w * lg4));
            const float t2 = z * (lg1 + (w * lg3));
            const float r = t2 + t1;
            uint32_t both;
            // (ix - 0x6147a * 8) | (0x6b851 * 8 - ix) > 0 as signed integers
            i = ix - (0x6147au << 3u);
            j = (0x6b851u << 3u) - ix;
            both = i | j;
            if (((both >> 31u) == 0u) && (both != 0u)) {
                const float hfsq = (0.5f * f) * f;
                if (k == 0) {
                    result = f - (hfsq - (s * (hfsq + r)));
                } else {
                    result = (dk * ln2_hi) - ((hfsq - ((s * (hfsq + r)) + (dk * ln2_lo))) - f);
                }
            } else if (k == 0) {
                result = f - (s * (f - r));
            } else {
                result = (dk * ln2_hi) - (((s * (f - r)) - (dk * ln2_lo)) - f);
            }
        }
    }
    return result;
}
{%- endif %}
{%- if has_log2 || has_log10 %}

// Splits a finite positive x for log2/log10: returns k with x = 2^k (1 + f) and sets
// ln(1 + f) ~ *hi + *lo; FreeBSD msun e_log2f.c, k_logf.h (Sun Microsystems notice above).
static float efs_log_splitf(float x, float *hi, float *lo)
{
    const float lg1 = 0x1.555554p-1f;
    const float lg2 = 0x1.999c26p-2f;
    const float lg3 = 0x1.23d3dcp-2f;
    const float lg4 = 0x1.f13c4cp-3f;
    uint32_t hx = efs_f32_to_bits(x);
    uint32_t e;
    uint32_t i;
    uint32_t ih;
    int32_t k = 0;
    float xs = x;
    float y;
    float f;
    float hfsq;
    float s;
    float z;
    float w;
    float t1;
    float t2;
    float r;
    float h;
    if (hx < 0x00800000u) {
        k -= 25;
        xs *= 0x1p+25f;
        hx = efs_f32_to_bits(xs);
    }
    e = hx >> 23u;
    k += (int32_t)e - 127;
    hx &= 0x007fffffu;
    i = (hx + 0x004afb0du) & 0x00800000u;
    xs = efs_f32_from_bits(hx | (i ^ 0x3f800000u));
    ih = i >> 23u;
    k += (int32_t)ih;
    y = (float)k;
    f = xs - 1.0f;
    hfsq = (0.5f * f) * f;
    s = f / (2.0f + f);
    z = s * s;
    w = z * z;
    t1 = w * (lg2 + (w * lg4));
    t2 = z * (lg1 + (w * lg3));
    r = s * (hfsq + (t2 + t1));
    h = efs_f32_from_bits(efs_f32_to_bits(f - hfsq) & 0xfffff000u);
    *hi = h;
    *lo = ((f - h) - hfsq) + r;
    return y;
}
{%- endif %}
{%- if has_log2 %}

// log2(x), within 1 ulp; FreeBSD msun e_log2f.c (Sun Microsystems notice above).
static float efs_log2f(float x)
{
    const float ivln2hi = 0x1.716p+0f;
    const float ivln2lo = -0x1.7135a8p-13f;
    const uint32_t hx = efs_f32_to_bits(x);
    float result;
    if ((hx & 0x7fffffffu) == 0u) {
        result = efs_f32_from_bits(0xff800000u);
    } else if ((hx >> 31u) != 0u) {
        result = efs_f32_from_bits(0x7fc00000u);
    } else if (hx >= 0x7f800000u) {
        result = x + x;
    } else if (hx == 0x3f800000u) {
        result = 0.0f;
    } else {
        float hi;
        float lo;
        const float y = efs_log_splitf(x, &hi, &lo);
        result = ((((lo + hi) * ivln2lo) + (lo * ivln2hi)) + (hi * ivln2hi)) + y;
    }
    return result;
}
{%- endif %}
{%- if has_log10 %}

// log10(x), within 1 ulp; FreeBSD msun e_log10f.c (Sun Microsystems notice above).
static float efs_log10f(float x)
{
    const float ivln10hi = 0x1.bccp-2f;
    const float ivln10lo = -0x1.09d5b2p-15f;
    const float log10_2hi = 0x1.3441p-2f;
    const float log10_2lo = 0x1.a84fb6p-21f;
    const uint32_t hx = efs_f32_to_bits(x);
    float result;
    if ((hx & 0x7fffffffu) == 0u) {
        result = efs_f32_from_bits(0xff800000u);
    } else if ((hx >> 31u) != 0u) {
        result = efs_f32_from_bits(0x7fc00000u);
    } else if (hx >= 0x7f800000u) {
        result = x + x;
    } else if (hx == 0x3f800000u) {
        result = 0.0f;
    } else {
        float hi;
        float lo;
        const float y = efs_log_splitf(x, &hi, &lo);
        result = ((((y * log10_2lo) + ((lo + hi) * ivln10lo)) + (lo * ivln10hi)) + (hi * ivln10hi))
            + (y * log10_2hi);
    }
    return result;
}
{%- endif %}
{%- if has_cbrt %}

// The real cube root, within 1 ulp; newlib sf_cbrt.c (Sun Microsystems / Cygnus notice above).
static float efs_cbrtf(float x)
{
    const uint32_t b1 = 709958130u;
    const uint32_t b2 = 642849266u;
    const float c = 0x1.15f16p-1f;
    const float d = -0x1.691de2p-1f;
    const float e = 0x1.6a0eap+0f;
    const float f = 0x1.9b6db6p+0f;
    const float g = 0x1.6db6dcp-2f;
    const uint32_t ux = efs_f32_to_bits(x);
    const uint32_t sign = ux & 0x80000000u;
    const uint32_t hx = ux ^ sign;
    float result;
    if (hx >= 0x7f800000u) {
        result = x + x;
    } else if (hx == 0u) {
        result = x;
    } else {
        const float ax = efs_f32_from_bits(hx);
        float t;
        float r;
        float s;
        float w;
        if (hx < 0x00800000u) {
            const float tt = 0x1p+24f * ax;
            t = efs_f32_from_bits((efs_f32_to_bits(tt) / 3u) + b2);
        } else {
            t = efs_f32_from_bits((hx / 3u) + b1);
        }
        r = (t * t) / ax;
        s = c + (r * t);
        t *= g + (f / ((s + e) + (d / s)));
        t = efs_f32_from_bits((efs_f32_to_bits(t) & 0xfffff000u) + 0x00001000u);
        s = t * t;
        r = ax / s;
        w = t + t;
        r = (r - t) / (w + r);
        t += t * r;
        result = efs_f32_from_bits(efs_f32_to_bits(t) | sign);
    }
    return result;
}
{%- endif %}
