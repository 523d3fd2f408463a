{{ header }}
#include "{{ include }}"

#include <float.h>
#include <math.h>
{%- if has_cbrt %}
#include <stdint.h>
#include <string.h>
{%- endif %}

#if defined(__FAST_MATH__)
#error "compile without -ffast-math: the controller relies on exact IEEE-754 arithmetic"
#endif
#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD != 0
#error "FLT_EVAL_METHOD must be 0 (no excess precision, e.g. SSE2 rather than x87)"
#endif
{%- if has_div %}

// a if |b| < 1e-6 else a / b
static inline double efs_protected_div(double a, double b)
{
    return fabs(b) < {{ eps }} ? a : a / b;
}
{%- endif %}
{%- if has_mod %}

// The floored remainder of a by d (as Python's %), d = 1 if |b| < 1e-6 else b.
static inline double efs_protected_mod(double a, double b)
{
    const double d = fabs(b) < {{ eps }} ? 1.0 : b;
    double r = fmod(a, d);
    if (r != 0.0) {
        if ((r < 0.0) != (d < 0.0)) {
            r += d;
        }
    } else {
        r = copysign(0.0, d);
    }
    return r;
}
{%- endif %}
{%- if has_max %}

// b if b > a else a (a NaN in b never wins)
static inline double efs_max(double a, double b)
{
    return b > a ? b : a;
}
{%- endif %}
{%- if has_min %}

// b if b < a else a (a NaN in b never wins)
static inline double efs_min(double a, double b)
{
    return b < a ? b : a;
}
{%- endif %}
{%- if has_logistic %}

// 1 / (1 + exp(-a))
static inline double efs_logistic(double a)
{
    return 1.0 / (1.0 + exp(-a));
}
{%- endif %}
{%- if has_ln %}

// 0 if |a| < 1e-6 else ln(|a|)
static inline double efs_protected_ln(double a)
{
    const double m = fabs(a);
    return m < {{ eps }} ? 0.0 : log(m);
}
{%- endif %}
{%- if has_log2 %}

// 0 if |a| < 1e-6 else log2(|a|)
static inline double efs_protected_log2(double a)
{
    const double m = fabs(a);
    return m < {{ eps }} ? 0.0 : log2(m);
}
{%- endif %}
{%- if has_log10 %}

// 0 if |a| < 1e-6 else log10(|a|)
static inline double efs_protected_log10(double a)
{
    const double m = fabs(a);
    return m < {{ eps }} ? 0.0 : log10(m);
}
{%- endif %}
{%- if has_cbrt %}

// The real cube root by the FreeBSD/musl algorithm, in plain IEEE-754 arithmetic so that it
// gives the same bits everywhere (libm cbrt implementations differ in the last bit).
static inline double efs_cbrt(double x)
{
    const uint32_t b1 = 715094163u;
    const uint32_t b2 = 696219795u;
    const double p0 = {{ cbrt_p[0] }};
    const double p1 = {{ cbrt_p[1] }};
    const double p2 = {{ cbrt_p[2] }};
    const double p3 = {{ cbrt_p[3] }};
    const double p4 = {{ cbrt_p[4] }};
    uint64_t bits;
    uint32_t hx;
    double t, r, s, w;
    memcpy(&bits, &x, sizeof bits);
    hx = (uint32_t)(bits >> 32) & 0x7fffffffu;
    if (hx >= 0x7ff00000u) {
        return x + x;
    }
    if (hx < 0x00100000u) {
        const double scaled = x * {{ two54 }};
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

void {{ name }}_scores(const double obs[{{ upper }}_N_OBS], double scores[{{ upper }}_N_ACTIONS])
{
{%- if inputs.is_empty() %}
    (void)obs;
{%- endif %}
{%- for (local, k) in inputs %}
    const double {{ local }} = obs[{{ k }}];
{%- endfor %}
{%- for line in temps %}
{%- if line.blank %}
{# an empty line #}
{%- endif %}
{%- if let Some(comment) = line.comment %}
    // {{ comment }}
{%- endif %}
    const double {{ line.code }};
{%- endfor %}
{%- for line in scores %}
{%- if line.blank %}
{# an empty line #}
{%- endif %}
{%- if let Some(comment) = line.comment %}
    // {{ comment }}
{%- endif %}
    {{ line.code }};
{%- endfor %}
}

int {{ name }}_act(const double obs[{{ upper }}_N_OBS])
{
    double s[{{ upper }}_N_ACTIONS];
    int best = 0;
    int i;
    {{ name }}_scores(obs, s);
    for (i = 1; i < {{ upper }}_N_ACTIONS; ++i) {
        if (s[i] > s[best]) {
            best = i;
        }
    }
    return best;
}
