#!/usr/bin/env python3
{{ header }}
from __future__ import annotations

import math
import struct
import sys

# The number of observation components.
N_OBS = {{ n_obs }}
{%- if continuous %}
# The number of actuator commands.
N_ACT = {{ n_actions }}
{%- else %}
# The number of actions.
N_ACTIONS = {{ n_actions }}
{%- endif %}

_OBSERVATIONS = ({{ obs_names }})
_ACTIONS = ({{ action_names }})
{%- if f32 %}


def _f32(x: float) -> float:
    # Rounds a binary64 value to the nearest binary32 (ties to even), kept as a float. The
    # binary64 result of + - * / or sqrt of binary32 operands rounded this way equals the
    # binary32 operation: 53 >= 2 * 24 + 2, so double rounding is innocuous.
    try:
        return struct.unpack("<f", struct.pack("<f", x))[0]
    except OverflowError:
        # struct refuses what rounds to infinity.
        return math.copysign(math.inf, x)
{%- endif %}
{%- if has_div %}


def _protected_div(a: float, b: float) -> float:
    # a if |b| < 1e-6 else a / b
{%- if f32 %}
    return a if abs(b) < {{ eps }} else _f32(a / b)
{%- else %}
    return a if abs(b) < {{ eps }} else a / b
{%- endif %}
{%- endif %}
{%- if has_mod %}


def _protected_mod(a: float, b: float) -> float:
    # The floored remainder of a by (1 if |b| < 1e-6 else b): exactly Python's float %.
    d = 1.0 if abs(b) < {{ eps }} else b
{%- if f32 %}
    return _f32(a % d)
{%- else %}
    return a % d
{%- endif %}
{%- endif %}
{%- if has_max %}


def _max(a: float, b: float) -> float:
    # b if b > a else a (a NaN in b never wins)
    return b if b > a else a
{%- endif %}
{%- if has_min %}


def _min(a: float, b: float) -> float:
    # b if b < a else a (a NaN in b never wins)
    return b if b < a else a
{%- endif %}
{%- if has_logistic %}


def _logistic(a: float) -> float:
    # 1 / (1 + exp(-a))
{%- if f32 %}
    return _f32(1.0 / _f32(1.0 + _expf(-a)))
{%- else %}
    return 1.0 / (1.0 + _exp(-a))
{%- endif %}
{%- endif %}
{%- if has_ln %}


def _protected_ln(a: float) -> float:
    # 0 if |a| < 1e-6 else ln(|a|)
    m = abs(a)
    return 0.0 if m < {{ eps }} else _ln{{ sfx }}(m)
{%- endif %}
{%- if has_log2 %}


def _protected_log2(a: float) -> float:
    # 0 if |a| < 1e-6 else log2(|a|)
    m = abs(a)
    return 0.0 if m < {{ eps }} else _log2{{ sfx }}(m)
{%- endif %}
{%- if has_log10 %}


def _protected_log10(a: float) -> float:
    # 0 if |a| < 1e-6 else log10(|a|)
    m = abs(a)
    return 0.0 if m < {{ eps }} else _log10{{ sfx }}(m)
{%- endif %}

{%- if has_portable %}
{%- if f32 %}
{%- include "python/portable_f32.py" %}
{%- else %}
{%- include "python/portable_f64.py" %}
{%- endif %}
{%- endif %}


def scores(obs) -> list[float]:
{%- if continuous %}
    """Every command's score (before its clip) for one observation (N_OBS numbers)."""
{%- else %}
    """Every action's score for one observation (a sequence of N_OBS numbers)."""
{%- endif %}
    if len(obs) != N_OBS:
        raise ValueError("expected %d observation components, got %d" % (N_OBS, len(obs)))
{%- for (local, k) in inputs %}
{%- if f32 %}
    {{ local }} = _f32(float(obs[{{ k }}]))
{%- else %}
    {{ local }} = float(obs[{{ k }}])
{%- endif %}
{%- endfor %}
{%- for line in temps %}
{%- if line.blank %}
{# an empty line #}
{%- endif %}
{%- if let Some(comment) = line.comment %}
    # {{ comment }}
{%- endif %}
    {{ line.code }}
{%- endfor %}
{%- for line in scores %}
{%- if line.blank %}
{# an empty line #}
{%- endif %}
{%- if let Some(comment) = line.comment %}
    # {{ comment }}
{%- endif %}
    {{ line.code }}
{%- endfor %}
    return [{{ score_list }}]


{%- if continuous %}


def _clip(x: float, low: float, high: float, mid: float) -> float:
    # x clipped to [low, high], and mid for a NaN x (every comparison with a NaN is false)
    if x < low:
        return low
    if x > high:
        return high
    if x >= low:
        return x
    return mid


def act(obs) -> list[float]:
    """The commands for one observation: each score clipped to its bounds, and a NaN score
    gives the midpoint of its bounds."""
    s = scores(obs)
    return [
{%- for line in clips %}
        # {{ line.comment.as_deref().unwrap_or("") }}
        {{ line.code }},
{%- endfor %}
    ]
{%- else %}


def _argmax(s: list[float]) -> int:
    best = 0
    for i in range(1, len(s)):
        if s[i] > s[best]:
            best = i
    return best


def act(obs) -> int:
    """The chosen action for one observation: the first index with the greatest score."""
    return _argmax(scores(obs))
{%- endif %}


def _hex(x: float) -> str:
    # Every NaN prints as one pattern: NaN signs and payloads are not portable.
{%- if f32 %}
    if math.isnan(x):
        return "0x7fc00000"
    return "0x%08x" % struct.unpack("<I", struct.pack("<f", x))[0]
{%- else %}
    if math.isnan(x):
        return "0x7ff8000000000000"
    return "0x%016x" % struct.unpack("<Q", struct.pack("<d", x))[0]
{%- endif %}


def _cell(text: str):
    t = text.strip()
    low = t.lower()
    if low in ("nan", "+nan", "-nan"):
        return math.nan
    if low in ("inf", "+inf", "infinity", "+infinity"):
        return math.inf
    if low in ("-inf", "-infinity"):
        return -math.inf
    if t and all(c in "0123456789+-.eE" for c in t):
        try:
            return float(t)
        except ValueError:
            return None
    return None


def _main() -> int:
    # Reads CSV observation rows from stdin (with a header naming the observations, or
    # without one and exactly N_OBS columns) and prints what `efs-codegen eval --exact`
{%- if continuous %}
    # prints: `<action names>`, then per row each command's bits.
{%- else %}
    # prints: `action,<action names>`, then per row the action and each score's bits.
{%- endif %}
    import csv

    rows = [row for row in csv.reader(sys.stdin) if row]
    if not rows:
        sys.stderr.write("error: <stdin>: the input is empty\n")
        return 1
    first = rows[0]
    width = len(first)
    if all(_cell(c) is not None for c in first):
        if width != N_OBS:
            sys.stderr.write(
                "error: <stdin>:1: no header and %d columns, but the policy has %d observations\n"
                % (width, N_OBS)
            )
            return 1
        columns = list(range(N_OBS))
        start = 1
    else:
        header = [c.strip() for c in first]
        columns = []
        for k, name in enumerate(_OBSERVATIONS):
            if name in header:
                columns.append(header.index(name))
            elif "x%d" % k in header:
                columns.append(header.index("x%d" % k))
            else:
                sys.stderr.write("error: <stdin>:1: the header lacks the column %s\n" % name)
                return 1
        rows = rows[1:]
        start = 2
{%- if continuous %}
    out = [",".join(_ACTIONS)]
{%- else %}
    out = ["action," + ",".join(_ACTIONS)]
{%- endif %}
    for line, row in enumerate(rows, start):
        if len(row) != width:
            sys.stderr.write(
                "error: <stdin>:%d: %d cells, but the first line has %d\n" % (line, len(row), width)
            )
            return 1
        obs = []
        for c in columns:
            v = _cell(row[c])
            if v is None:
                sys.stderr.write("error: <stdin>:%d: not a number: %r\n" % (line, row[c]))
                return 1
            obs.append(v)
{%- if continuous %}
        out.append(",".join([_hex(x) for x in act(obs)]))
{%- else %}
        s = scores(obs)
        out.append(",".join([str(_argmax(s))] + [_hex(x) for x in s]))
{%- endif %}
    sys.stdout.write("\n".join(out) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(_main())
