#!/usr/bin/env python3
"""Generates tests/data/accuracy_f64.csv: inputs for the portable binary64 functions of
efs_ir::ops::portable64 (sin, cos, exp, ln, log2, log10) with their correctly rounded
results, computed with mpmath at 256 bits and rounded to the nearest double (ties to even,
subnormals included) by exact integer arithmetic.

Rerun (from efs-ir/, with mpmath 1.3.0; the inputs are seeded, so the output is the same):

    python3 tests/reference/accuracy_f64.py > tests/data/accuracy_f64.csv

Columns: function name, input bits (16 hex digits), correctly rounded output bits (16 hex
digits; every NaN is written 7ff8000000000000). tests/accuracy_f64.rs reads the file.
"""

import math
import random
import struct
import sys

import mpmath
from mpmath import mp, mpf

PREC = 256
SEED = 20250601
FUNCS = ("sin", "cos", "exp", "ln", "log2", "log10")
NAN_BITS = 0x7FF8000000000000


def bits(x: float) -> int:
    return struct.unpack("<Q", struct.pack("<d", x))[0]


def from_bits(u: int) -> float:
    return struct.unpack("<d", struct.pack("<Q", u))[0]


def round_to_double(v: mpf) -> float:
    """The double nearest to v (ties to even), without double rounding for subnormals."""
    if v == 0:
        return 0.0
    sign = -1.0 if v < 0 else 1.0
    a = abs(v)
    man, exp = mpmath.frexp(a)  # a = man * 2^exp, man in [0.5, 1)
    q = max(int(exp) - 53, -1074)  # the quantum of the result's binade
    if q > 1023 - 52:
        return sign * math.inf
    scaled = mpmath.ldexp(a, -q)  # exact: a power-of-two scaling
    n = int(mpmath.nint(scaled))  # nint rounds half to even; n <= 2^53
    if q + n.bit_length() - 1 > 1023:  # rounding carried past the largest double
        return sign * math.inf
    r = math.ldexp(n, q)  # exact: n has at most 53 significant bits
    return sign * r


def reference(name: str, x: float) -> float:
    """The correctly rounded f(x), with the IEEE-754 special values."""
    if math.isnan(x):
        return math.nan
    if name in ("sin", "cos"):
        if math.isinf(x):
            return math.nan
        if name == "sin" and x == 0.0:
            return x
        # mpmath reduces huge arguments with enough extra precision
        v = mpmath.sin(mpf(x)) if name == "sin" else mpmath.cos(mpf(x))
        return round_to_double(v)
    if name == "exp":
        if x == math.inf:
            return math.inf
        if x == -math.inf:
            return 0.0
        if x > 710:
            return math.inf
        if x < -746:
            return 0.0
        return round_to_double(mpmath.exp(mpf(x)))
    # logarithms
    if x == 0.0:
        return -math.inf
    if x < 0:
        return math.nan
    if x == math.inf:
        return math.inf
    if x == 1.0:
        return 0.0
    lx = mpmath.log(mpf(x))
    if name == "ln":
        return round_to_double(lx)
    if name == "log2":
        m, e = math.frexp(x)
        if m == 0.5:
            return float(e - 1)  # exact
        return round_to_double(lx / mpmath.log(2))
    # log10: exact at exact powers of ten
    for k in range(0, 23):
        if x == 10.0**k:
            return float(k)
    return round_to_double(lx / mpmath.log(10))


def inputs(rng: random.Random) -> list[tuple[str, float]]:
    out: list[tuple[str, float]] = []
    specials = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, -5e-324,
                2.2250738585072014e-308, 2.225073858507201e-308, 1.7976931348623157e308,
                -1.7976931348623157e308, 1.0, -1.0, 0.5, 2.0, 1e-6, -1e-6]
    for name in FUNCS:
        out += [(name, x) for x in specials]

    def log_uniform(lo: float, hi: float) -> float:
        return 2.0 ** rng.uniform(lo, hi)

    # Log-uniform magnitudes over the whole range, both signs; random bit patterns; subnormals.
    for name in FUNCS:
        for _ in range(2000):
            out.append((name, rng.choice((1.0, -1.0)) * min(log_uniform(-1074, 1024), 1.7976931348623157e308)))
        for _ in range(300):
            x = from_bits(rng.getrandbits(64))
            if not math.isnan(x):
                out.append((name, x))
        for _ in range(100):
            out.append((name, rng.choice((1.0, -1.0)) * from_bits(rng.getrandbits(52) | 1)))

    mp.prec = 2200
    pio2 = mpmath.pi / 2
    trig: list[float] = []
    # The doubles nearest to k*pi/2 and their neighbours: small k, then k up to huge.
    ks = list(range(1, 400)) + [rng.getrandbits(rng.randint(10, 1000)) for _ in range(350)]
    for k in ks:
        x = round_to_double(k * pio2)
        if math.isfinite(x):
            trig += [x, math.nextafter(x, 0.0), math.nextafter(x, math.inf)]
    # The worst case for argument reduction, powers of two, around 2^1023 and the maximum.
    worst = 6381956970095103.0 * 2.0**797
    trig += [worst, math.nextafter(worst, 0.0), math.nextafter(worst, math.inf)]
    for e in range(-30, 1024, 3):
        trig += [2.0**e, math.nextafter(2.0**e, 0.0)]
    m = 1.7976931348623157e308
    for _ in range(40):
        trig.append(m)
        m = math.nextafter(m, 0.0)
    for _ in range(200):
        trig.append(rng.uniform(1.0, 2.0) * 2.0**1023)
        trig.append(rng.uniform(-10.0, 10.0))
    # Just inside and outside the kernel thresholds (pi/4, 2^-26, 2^-27 * sqrt(2)).
    for x in (0.7853981633974483, 1.4901161193847656e-08, 1.0536712127723509e-08):
        trig += [x, math.nextafter(x, 0.0), math.nextafter(x, math.inf)]
    for x in trig:
        out += [("sin", x), ("cos", x), ("sin", -x), ("cos", -x)]
    mp.prec = PREC

    # Logarithms: near 1, powers of two and ten, near 1e-6.
    logs: list[float] = []
    ulp1 = 2.0**-52
    for k in range(1, 120):
        logs += [1.0 + k * ulp1, 1.0 - k * ulp1 / 2]
    for k in range(1, 64):
        logs += [1.0 + 2.0**-k, 1.0 - 2.0**-k]
    for e in range(-1074, 1024, 5):
        logs += [2.0**e, math.nextafter(2.0**e, math.inf)]
    for k in range(-323, 309):
        logs.append(float("1e%d" % k))
    x = 1e-6
    for _ in range(20):
        logs += [x]
        x = math.nextafter(x, 0.0)
    x = 1e-6
    for _ in range(20):
        x = math.nextafter(x, 1.0)
        logs += [x]
    for _ in range(300):
        logs.append(rng.uniform(0.5, 2.0))
    for x in logs:
        out += [("ln", x), ("log2", x), ("log10", x)]

    # exp: the overflow and underflow thresholds, the subnormal range, tiny arguments.
    exps: list[float] = []
    for t in (709.782712893383973096, -745.13321910194110842, -708.39641853226410622,
              -744.4400719213812, 709.0895657128241):
        x = t
        exps.append(x)
        for _ in range(10):
            x = math.nextafter(x, math.inf)
            exps.append(x)
        x = t
        for _ in range(10):
            x = math.nextafter(x, -math.inf)
            exps.append(x)
    for k in range(1, 70):
        exps += [2.0**-k, -(2.0**-k), 3.0 * 2.0**-k, -3.0 * 2.0**-k]
    for k in range(-745, 710):
        exps.append(float(k))
    for _ in range(1500):
        exps.append(rng.uniform(-746.0, 710.0))
    for _ in range(300):
        exps.append(rng.uniform(-1.0, 1.0))
    out += [("exp", x) for x in exps]
    return out


def main() -> None:
    assert mpmath.__version__ == "1.3.0", mpmath.__version__
    mp.prec = PREC
    rng = random.Random(SEED)
    rows = inputs(rng)
    seen = set()
    w = sys.stdout.write
    w("function,input,expected\n")
    for name, x in rows:
        key = (name, bits(x) if not math.isnan(x) else NAN_BITS)
        if key in seen:
            continue
        seen.add(key)
        y = reference(name, x)
        yb = NAN_BITS if math.isnan(y) else bits(y)
        w("%s,%016x,%016x\n" % (name, key[1], yb))


if __name__ == "__main__":
    main()
