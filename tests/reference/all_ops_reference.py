#!/usr/bin/env python3
"""A second, independent implementation of policy evaluation, for cross-checking.

Reads a policy JSON file and an observation CSV (with a header naming the observations) and
prints what `efs-codegen eval --exact` must print: `action,<names>` then, per row, the chosen
action and each score's IEEE-754 bit pattern in hex. The operator semantics are written from
the specification, with Python's own float `%` for the floored remainder and the `math`
module for the transcendental functions (glibc, the same libm the Rust build uses).

Usage: python3 all_ops_reference.py POLICY.json OBS.csv
"""
import csv
import json
import math
import struct
import sys

EPS = 1e-6


def bits(x):
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def from_bits(u):
    return struct.unpack("<d", struct.pack("<Q", u))[0]


def hexbits(x):
    # Every NaN prints canonically: its sign and payload are not portable.
    return "0x7ff8000000000000" if math.isnan(x) else "0x%016x" % bits(x)


def cbrt(x):
    """FreeBSD/musl cbrt (src/math/cbrt.c), transcribed from the C."""
    P0, P1, P2 = 1.87595182427177009643, -1.88497979543377169875, 1.621429720105354466140
    P3, P4 = -0.758397934778766047437, 0.145996192886612446982
    u = bits(x)
    hx = (u >> 32) & 0x7FFFFFFF
    if hx >= 0x7FF00000:
        return x + x
    if hx < 0x00100000:
        u = bits(x * 2.0**54)
        hx = (u >> 32) & 0x7FFFFFFF
        if hx == 0:
            return x
        hx = hx // 3 + 696219795
    else:
        hx = hx // 3 + 715094163
    t = from_bits((u & (1 << 63)) | (hx << 32))
    r = (t * t) * (t / x)
    t = t * ((P0 + r * (P1 + r * P2)) + ((r * r) * r) * (P3 + r * P4))
    t = from_bits(((bits(t) + 0x80000000) & 0xFFFFFFFFC0000000) & 0xFFFFFFFFFFFFFFFF)
    s = t * t
    r = x / s
    w = t + t
    r = (r - t) / (w + r)
    return t + t * r


def guard(f, x):
    # math raises on domain and range errors where C returns NaN or inf.
    try:
        return f(x)
    except ValueError:
        return math.nan
    except OverflowError:
        return math.inf


def logistic(x):
    e = guard(math.exp, -x)
    return 1.0 / (1.0 + e)


def plog(f, x):
    m = abs(x)
    if m < EPS:
        return 0.0
    if math.isinf(m) or math.isnan(m):
        return m
    return f(m)


def pdiv(a, b):
    return a if abs(b) < EPS else a / b


def pmod(a, b):
    d = 1.0 if abs(b) < EPS else b
    if math.isnan(a) or math.isnan(d) or math.isinf(a):
        return math.nan
    return a % d  # Python's float % is the floored remainder


UNARY = {
    "neg": lambda a: -a,
    "logistic": logistic,
    "log2": lambda a: plog(math.log2, a),
    "ln": lambda a: plog(math.log, a),
    "log10": lambda a: plog(math.log10, a),
    "sqrt_abs": lambda a: math.sqrt(abs(a)),
    "cube": lambda a: a * a * a,
    "square": lambda a: a * a,
    "cbrt": cbrt,
    "sin": lambda a: guard(math.sin, a),
    "cos": lambda a: guard(math.cos, a),
    "abs": abs,
}
BINARY = {
    "add": lambda a, b: a + b,
    "sub": lambda a, b: a - b,
    "mul": lambda a, b: a * b,
    "div": pdiv,
    "mod": pmod,
    "max": lambda a, b: b if b > a else a,
    "min": lambda a, b: b if b < a else a,
}


def evaluate(policy, obs):
    values = []
    for node in policy["nodes"]:
        if "input" in node:
            values.append(obs[node["input"]])
        elif "const" in node:
            values.append(float(node["const"]))
        else:
            args = [values[i] for i in node["args"]]
            op = node["op"]
            values.append(UNARY[op](*args) if op in UNARY else BINARY[op](*args))
    scores = []
    for head in policy["heads"]:
        s = float(head["intercept"])
        for f, c in zip(head["features"], head["coefficients"]):
            s = s + float(c) * values[f]
        scores.append(s)
    best = 0
    for i in range(1, len(scores)):
        if scores[i] > scores[best]:
            best = i
    return best, scores


def main():
    policy = json.load(open(sys.argv[1]))
    with open(sys.argv[2], newline="") as f:
        rows = list(csv.reader(f))
    header, rows = rows[0], rows[1:]
    cols = [header.index(name) for name in policy["observations"]]
    print("action," + ",".join(policy["actions"]))
    for row in rows:
        obs = [float(row[c]) for c in cols]
        best, scores = evaluate(policy, obs)
        print(",".join([str(best)] + [hexbits(s) for s in scores]))


if __name__ == "__main__":
    main()
