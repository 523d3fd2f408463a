{{ header }}
#include "{{ include }}"

#include <float.h>
#include <math.h>
{%- if has_bits %}
#include <stdint.h>
#include <string.h>
{%- endif %}

#if defined(__FAST_MATH__)
#error "compile without -ffast-math: the controller relies on exact IEEE-754 arithmetic"
#endif
#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD != 0
#error "FLT_EVAL_METHOD must be 0 (no excess precision, e.g. SSE2 rather than x87)"
#endif
// No fused multiply-add: GCC contracts a * b + c in its GNU modes (-std=gnu99, its default)
// and Clang within expressions, which changes the last bit on FMA targets (aarch64, Cortex-M4F).
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif
{%- if has_portable %}
{%- if f32 %}
{%- include "c/portable_f32.c" %}
{%- else %}
{%- include "c/portable_f64.c" %}
{%- endif %}
{%- endif %}
{%- if has_div %}

// a if |b| < 1e-6 else a / b
static inline {{ real }} efs_protected_div({{ real }} a, {{ real }} b)
{
    return fabs{{ sfx }}(b) < {{ eps }} ? a : a / b;
}
{%- endif %}
{%- if has_mod %}

// The floored remainder of a by d (as Python's %), d = 1 if |b| < 1e-6 else b.
static inline {{ real }} efs_protected_mod({{ real }} a, {{ real }} b)
{
    const {{ real }} d = fabs{{ sfx }}(b) < {{ eps }} ? 1.0{{ sfx }} : b;
    {{ real }} r = fmod{{ sfx }}(a, d);
    if (r != 0.0{{ sfx }}) {
        if ((r < 0.0{{ sfx }}) != (d < 0.0{{ sfx }})) {
            r += d;
        }
    } else {
        // A zero with the divisor's sign (d is not NaN here: fmod would be NaN).
        r = d < 0.0{{ sfx }} ? -0.0{{ sfx }} : 0.0{{ sfx }};
    }
    return r;
}
{%- endif %}
{%- if has_max %}

// b if b > a else a (a NaN in b never wins)
static inline {{ real }} efs_max({{ real }} a, {{ real }} b)
{
    return b > a ? b : a;
}
{%- endif %}
{%- if has_min %}

// b if b < a else a (a NaN in b never wins)
static inline {{ real }} efs_min({{ real }} a, {{ real }} b)
{
    return b < a ? b : a;
}
{%- endif %}
{%- if has_logistic %}

// 1 / (1 + exp(-a))
static inline {{ real }} efs_logistic({{ real }} a)
{
    return 1.0{{ sfx }} / (1.0{{ sfx }} + efs_exp{{ sfx }}(-a));
}
{%- endif %}
{%- if has_ln %}

// 0 if |a| < 1e-6 else ln(|a|)
static inline {{ real }} efs_protected_ln({{ real }} a)
{
    const {{ real }} m = fabs{{ sfx }}(a);
    return m < {{ eps }} ? 0.0{{ sfx }} : efs_ln{{ sfx }}(m);
}
{%- endif %}
{%- if has_log2 %}

// 0 if |a| < 1e-6 else log2(|a|)
static inline {{ real }} efs_protected_log2({{ real }} a)
{
    const {{ real }} m = fabs{{ sfx }}(a);
    return m < {{ eps }} ? 0.0{{ sfx }} : efs_log2{{ sfx }}(m);
}
{%- endif %}
{%- if has_log10 %}

// 0 if |a| < 1e-6 else log10(|a|)
static inline {{ real }} efs_protected_log10({{ real }} a)
{
    const {{ real }} m = fabs{{ sfx }}(a);
    return m < {{ eps }} ? 0.0{{ sfx }} : efs_log10{{ sfx }}(m);
}
{%- endif %}
{%- if has_cbrt && !f32 %}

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

void {{ name }}_scores(const {{ real }} obs[{{ upper }}_N_OBS], {{ real }} scores[{{ upper }}_N_ACTIONS])
{
{%- if inputs.is_empty() %}
    (void)obs;
{%- endif %}
{%- for (local, k) in inputs %}
    const {{ real }} {{ local }} = obs[{{ k }}];
{%- endfor %}
{%- for line in temps %}
{%- if line.blank %}
{# an empty line #}
{%- endif %}
{%- if let Some(comment) = line.comment %}
    // {{ comment }}
{%- endif %}
    const {{ real }} {{ line.code }};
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

int {{ name }}_act(const {{ real }} obs[{{ upper }}_N_OBS])
{
    {{ real }} s[{{ upper }}_N_ACTIONS];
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
