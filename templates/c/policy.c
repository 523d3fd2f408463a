{{ header }}
#include "{{ include }}"

#include <float.h>
#include <math.h>
{%- if has_portable %}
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
    return (fabs{{ sfx }}(b) < {{ eps }}) ? a : (a / b);
}
{%- endif %}
{%- if has_mod %}

// The floored remainder of a by d (as Python's %), d = 1 if |b| < 1e-6 else b.
static inline {{ real }} efs_protected_mod({{ real }} a, {{ real }} b)
{
    const {{ real }} d = (fabs{{ sfx }}(b) < {{ eps }}) ? 1.0{{ sfx }} : b;
    {{ real }} r = fmod{{ sfx }}(a, d);
    // r != 0 (true for NaN), without comparing floats for equality
    if (!((r >= 0.0{{ sfx }}) && (r <= 0.0{{ sfx }}))) {
        if ((r < 0.0{{ sfx }}) != (d < 0.0{{ sfx }})) {
            r += d;
        }
    } else {
        // A zero with the divisor's sign (d is not NaN here: fmod would be NaN).
        r = (d < 0.0{{ sfx }}) ? -0.0{{ sfx }} : 0.0{{ sfx }};
    }
    return r;
}
{%- endif %}
{%- if has_max %}

// b if b > a else a (a NaN in b never wins)
static inline {{ real }} efs_max({{ real }} a, {{ real }} b)
{
    return (b > a) ? b : a;
}
{%- endif %}
{%- if has_min %}

// b if b < a else a (a NaN in b never wins)
static inline {{ real }} efs_min({{ real }} a, {{ real }} b)
{
    return (b < a) ? b : a;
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
    return (m < {{ eps }}) ? 0.0{{ sfx }} : efs_ln{{ sfx }}(m);
}
{%- endif %}
{%- if has_log2 %}

// 0 if |a| < 1e-6 else log2(|a|)
static inline {{ real }} efs_protected_log2({{ real }} a)
{
    const {{ real }} m = fabs{{ sfx }}(a);
    return (m < {{ eps }}) ? 0.0{{ sfx }} : efs_log2{{ sfx }}(m);
}
{%- endif %}
{%- if has_log10 %}

// 0 if |a| < 1e-6 else log10(|a|)
static inline {{ real }} efs_protected_log10({{ real }} a)
{
    const {{ real }} m = fabs{{ sfx }}(a);
    return (m < {{ eps }}) ? 0.0{{ sfx }} : efs_log10{{ sfx }}(m);
}
{%- endif %}

// The scores, behind both API functions: neither is referenced inside this file (MISRA
// C:2012 rule 8.7: an external function is for other translation units).
static void efs_scores(const {{ real }} obs[{{ upper }}_N_OBS], {{ real }} scores[{{ upper }}_{{ n_out }}])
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

void {{ name }}_scores(const {{ real }} obs[{{ upper }}_N_OBS], {{ real }} scores[{{ upper }}_{{ n_out }}])
{
    efs_scores(obs, scores);
}
{%- if continuous %}

// x clipped to [low, high], and mid for a NaN x (every comparison with a NaN is false).
static {{ real }} efs_clip({{ real }} x, {{ real }} low, {{ real }} high, {{ real }} mid)
{
    {{ real }} c = mid;
    if (x < low) {
        c = low;
    } else if (x > high) {
        c = high;
    } else if (x >= low) {
        c = x;
    } else {
        // x is NaN: c stays mid.
    }
    return c;
}

void {{ name }}_act(const {{ real }} obs[{{ upper }}_N_OBS], {{ real }} act[{{ upper }}_N_ACT])
{
    {{ real }} s[{{ upper }}_N_ACT];
    efs_scores(obs, s);
{%- for line in clips %}
    // {{ line.comment.as_deref().unwrap_or("") }}
    {{ line.code }};
{%- endfor %}
}
{%- else %}

int {{ name }}_act(const {{ real }} obs[{{ upper }}_N_OBS])
{
    {{ real }} s[{{ upper }}_N_ACTIONS];
    int best = 0;
    int i;
    efs_scores(obs, s);
    for (i = 1; i < {{ upper }}_N_ACTIONS; ++i) {
        if (s[i] > s[best]) {
            best = i;
        }
    }
    return best;
}
{%- endif %}
