#!/usr/bin/env python3
"""Generates tests/data/accuracy_f32.csv: correctly rounded binary32 values of sin, cos, exp,
ln, log2, log10 and cbrt at selected binary32 inputs, for tests/accuracy_f32.rs.

Rerun from efs-ir/ (takes a minute or two; needs mpmath, tested with 1.3.0):

    python3 tests/reference/accuracy_f32.py > tests/data/accuracy_f32.csv

The values are computed with mpmath at 400 bits (enough for the argument reduction of sin/cos
at |x| up to 2^128) and rounded once, directly from that value, to binary32 (24 bits, or
fewer for subnormal results; round half to even; overflow to infinity). The output is
deterministic (fixed seed).

Columns: function, input bits (hex), correctly rounded output bits (hex).
The inputs: seeded random bit patterns (all of the range, including NaN, infinities, negative
arguments of the logs), subnormals, the floats nearest k*pi/2 (small and huge k) and the
hardest argument reductions for sin/cos, values near f32::MAX, for the logs 1 +- k ulp,
powers of two and ten and values near 1e-6, for exp the overflow/underflow thresholds, and
the inputs where the exhaustive comparison of efs_ir::ops::portable32 against a reference
found the largest errors (WORST below).
"""
import random
import struct
import sys

import mpmath
from mpmath import mp, mpf

mp.prec = 400

# Inputs with the largest errors (or the hardest sin/cos argument reductions) found by the
# exhaustive development run over all 2^32 inputs.
WORST = {
    'sin': [
        0x3F44F76C, 0xBF44F76C, 0x6379A869, 0xE379A869, 0x7306C783, 0xF306C783,
        0x508607CB, 0xD08607CB, 0x6F328D35, 0xEF328D35, 0x49E574BD, 0xC9E574BD,
        0x5F3EBB38, 0xDF3EBB38, 0x5DD7C732, 0xDDD7C732, 0x54EB9571, 0xD4EB9571,
        0x6FB2E89A, 0xEFB2E89A, 0x467C7E63, 0xC67C7E63, 0x679AF982, 0xE79AF982,
        0x7E09A35A,
    ],
    'cos': [
        0x7A0FF28A, 0xFA0FF28A, 0x7151AC59, 0xF151AC59, 0x4155C9E1, 0xC155C9E1,
        0x471F363B, 0xC71F363B, 0x4677CE3F, 0xC677CE3F, 0x535C2CF4, 0xD35C2CF4,
        0x578FD33E, 0xD78FD33E, 0x576E8621, 0xD76E8621, 0x45C3A2FD, 0xC5C3A2FD,
        0x419D4DDA, 0xC19D4DDA, 0x683266C5, 0xE83266C5, 0x43C32D2C, 0xC3C32D2C,
        0x77B0020E,
    ],
    'exp': [
        0xC2171ADB, 0xC0A65666, 0xC1824B4E, 0xC0A65949, 0x426FD57B, 0xC073EFFF,
        0xC2437730, 0xC243777A, 0x41E62013, 0x40A65D6C, 0x40A6637A, 0x40A68A45,
        0xC2171A2E, 0x4179B27D, 0xC1824822, 0x426FD67A, 0x4090A922, 0xC0A61DC7,
        0xC219E006, 0xC1E0475D, 0x40D2BE50, 0xC1E08F23, 0xC1824A72, 0xC1EB7966,
        0x4047CBBF,
    ],
    'ln': [
        0x3FA397EF, 0x3F2303CB, 0x3FA2EF4F, 0x3FA3F3CD, 0x3FA3B0E5, 0x3FA3C199,
        0x3FA401C1, 0x3F23DE57, 0x3FA303EB, 0x3F23D7E3, 0x3FA366C9, 0x3F244E93,
        0x3F237E6B, 0x3FA42093, 0x3F235DC7, 0x3FA3424B, 0x3FA3AD99, 0x3FA3D62F,
        0x3F22BDA7, 0x3FA38A31, 0x3F2457AF, 0x3F232827, 0x3F23D763, 0x3F23D6C3,
        0x3F23D743,
    ],
    'log2': [
        0x3F332B14, 0x3F349A67, 0x3F34F17F, 0x3F32F793, 0x3F328799, 0x3F33D60B,
        0x3F34B338, 0x3F3106C5, 0x3F33B7DF, 0x3F34366B, 0x3F31D8A3, 0x3F3335D1,
        0x3F348B99, 0x3F31FA4A, 0x3F34651D, 0x3F32E8AF, 0x3F347A1D, 0x3F313E75,
        0x3F3125CB, 0x3F34158B, 0x3F31903B, 0x3F2EA34D, 0x3F342937, 0x3F339BAB,
        0x3F30B7C3,
    ],
    'log10': [
        0x3F281EAB, 0x3F28AE8D, 0x3F28EF75, 0x40321F2F, 0x3F29EC05, 0x4032DAB7,
        0x3EB380A1, 0x3F2A18CD, 0x3F2A5A8D, 0x3F26B5E1, 0x3EB35D07, 0x3F25DB21,
        0x3F2A1039, 0x3F280735, 0x40306A9F, 0x4032037B, 0x3EB01725, 0x3F287EEB,
        0x3EB4B3D3, 0x3F273DB1, 0x3F27636D, 0x403285D1, 0x3F29377F, 0x3EB2A30F,
        0x3EB3FF3F,
    ],
    'cbrt': [
        0x00435370, 0x0186A6E0, 0x0306A6E0, 0x0486A6E0, 0x0606A6E0, 0x0786A6E0,
        0x0906A6E0, 0x0A86A6E0, 0x0C06A6E0, 0x0D86A6E0, 0x0F06A6E0, 0x1086A6E0,
        0x1206A6E0, 0x1386A6E0, 0x1506A6E0, 0x1686A6E0, 0x1806A6E0, 0x1986A6E0,
        0x1B06A6E0, 0x1C86A6E0, 0x1E06A6E0, 0x1F86A6E0, 0x2106A6E0, 0x2286A6E0,
        0x2406A6E0,
    ],
}
# Positive floats with the smallest |x mod pi/2| (hardest argument reductions), from an
# exhaustive scan of all binary32 x > pi/4.
HARD_REDUCTIONS = [
    0x6F79BE45, 0x50A3E87F, 0x6FF9BE45, 0x5123E87F, 0x437CE5F1, 0x7079BE45,
    0x6A1976F1, 0x53B146A6, 0x65898498, 0x51A3E87F, 0x43FCE5F1, 0x77584625,
    0x4C2332E9, 0x4096CBE4, 0x6C55DA58, 0x70F9BE45, 0x6A9976F1, 0x5C07BCD0,
    0x543146A6, 0x66098498, 0x5223E87F, 0x474D246F, 0x723FA09A, 0x447CE5F1,
    0x4A2562AE, 0x77D84625, 0x642E0733, 0x664E46E4, 0x4E13D4A5, 0x7EBDCDA0,
    0x4CA332E9, 0x4116CBE4, 0x6CD5DA58, 0x7179BE45, 0x6B1976F1, 0x5C87BCD0,
    0x54B146A6, 0x66898498, 0x5FE4112C, 0x52A3E87F,
]


def f32_from_bits(b):
    return struct.unpack('<f', struct.pack('<I', b & 0xFFFFFFFF))[0]


def f32_bits(x):
    return struct.unpack('<I', struct.pack('<f', x))[0]


def round_f32(v):
    """The bits of the binary32 value nearest the mpf v (ties to even, subnormals, overflow)."""
    if v == 0:
        return 0x80000000 if mpmath.sign(v) < 0 else 0
    neg = v < 0
    a = -v if neg else v
    _, e = mpmath.frexp(a)  # a = m * 2^e, 1/2 <= m < 1: the binade is [2^(e-1), 2^e)
    q = max(e - 1 - 23, -149)
    n = int(mpmath.nint(mpmath.ldexp(a, -q)))  # nint rounds half to even
    if n == 0:
        bits = 0
    else:
        # n * 2^q exactly, n <= 2^24
        val = mpmath.ldexp(mpf(n), q)
        if val > mpmath.ldexp(mpf(2**24 - 1), 127 - 23):
            bits = 0x7F800000
        else:
            bits = f32_bits(float(val))  # exact: val is a binary32 value
    return bits | (0x80000000 if neg else 0)


def reference(name, xb):
    """The bits of the correctly rounded binary32 result of function name at input bits xb."""
    x = f32_from_bits(xb)
    if x != x:
        return 0x7FC00000
    if x in (float('inf'), float('-inf')):
        if name in ('sin', 'cos'):
            return 0x7FC00000
        if name == 'exp':
            return 0x7F800000 if x > 0 else 0
        if name == 'cbrt':
            return xb
        return 0x7F800000 if x > 0 else 0x7FC00000
    X = mpf(x)
    if name == 'sin':
        return round_f32(mpmath.sin(X)) if x != 0 else xb
    if name == 'cos':
        return round_f32(mpmath.cos(X))
    if name == 'exp':
        return round_f32(mpmath.exp(X))
    if name == 'cbrt':
        if x == 0:
            return xb
        return round_f32(mpmath.cbrt(X) if x > 0 else -mpmath.cbrt(-X))
    # logs
    if x == 0:
        return 0xFF800000
    if x < 0:
        return 0x7FC00000
    if x == 1:
        return 0
    if name == 'ln':
        return round_f32(mpmath.log(X))
    if name == 'log2':
        m, e = mpmath.frexp(X)
        if m == 0.5:
            return round_f32(mpf(e - 1))
        return round_f32(mpmath.log(X, 2))
    if name == 'log10':
        r = mpmath.log10(X)
        k = int(mpmath.nint(r))
        if mpf(10) ** k == X:
            return round_f32(mpf(k))
        return round_f32(r)
    raise ValueError(name)


def nearest_f32(v):
    """The bits of the positive binary32 value nearest v (an mpf)."""
    return round_f32(v)


def inputs_for(name, rng):
    xs = []
    # random bit patterns over the whole range, and random finite values of each sign
    xs += [rng.getrandbits(32) for _ in range(1200)]
    # subnormals
    xs += [rng.randrange(1, 0x00800000) | (rng.getrandbits(1) << 31) for _ in range(100)]
    xs += [1, 2, 3, 0x007FFFFF, 0x00800000, 0x80000001, 0x807FFFFF]
    # specials and extremes
    xs += [0, 0x80000000, 0x7F800000, 0xFF800000, 0x7FC00000, 0xFFC00000, 0x7F800001]
    xs += [0x7F7FFFFF - d for d in range(150)] + [0xFF7FFFFF - d for d in range(50)]
    if name in ('sin', 'cos'):
        pio2 = mpmath.pi / 2
        for k in range(1, 400):
            xs.append(nearest_f32(k * pio2))
        for _ in range(400):
            e = rng.randrange(0, 127)
            k = rng.randrange(2**e, 2**(e + 1))
            b = nearest_f32(k * pio2)
            if b < 0x7F800000:
                xs += [b, b ^ 0x80000000]
        for b in HARD_REDUCTIONS:
            xs += [b, b ^ 0x80000000, b + 1, b - 1]
        # around pi/4 (kernel switch) and the tiny-argument threshold
        xs += [0x3F490FDB + d for d in range(-40, 40)]
        xs += [0x39800000 + d for d in range(-20, 20)]
        xs += [0x3F000000 + rng.randrange(0, 0x00800000) for _ in range(200)]
    elif name == 'exp':
        for c in (0x42B17218, 0x42B17180, 0xC2CFF1B5, 0xC2AEAC50, 0x3EB17218, 0x3F851592,
                  0x31800000, 0xB1800000):
            xs += [c + d for d in range(-60, 60)]
        xs += [f32_bits(rng.uniform(-104.0, 89.0)) for _ in range(800)]
        xs += [f32_bits(float(k)) for k in range(-104, 89)]
    else:
        # near 1: 1 +- k ulp
        xs += [0x3F800000 + d for d in range(-300, 300)]
        # powers of two, ten; near 1e-6
        xs += [(e + 127) << 23 for e in range(-126, 128)] + [1 << k for k in range(23)]
        for k in range(-45, 39):
            b = nearest_f32(mpf(10) ** k)
            if 0 < b < 0x7F800000:
                xs += [b - 1, b, b + 1]
        b = nearest_f32(mpf('1e-6'))
        xs += [b + d for d in range(-100, 100)]
        xs += [f32_bits(rng.uniform(0.0, 16.0)) for _ in range(500)]
        if name == 'cbrt':
            xs += [f32_bits(float(k ** 3)) for k in range(1, 300)]
            xs += [f32_bits(-float(k ** 3)) for k in range(1, 50)]
    xs += WORST[name]
    seen = set()
    out = []
    for b in xs:
        b &= 0xFFFFFFFF
        if b not in seen:
            seen.add(b)
            out.append(b)
    return out


def main():
    rng = random.Random(20240917)
    w = sys.stdout
    w.write('function,input,output\n')
    for name in ('sin', 'cos', 'exp', 'ln', 'log2', 'log10', 'cbrt'):
        for b in inputs_for(name, rng):
            w.write(f'{name},{b:08x},{reference(name, b):08x}\n')


if __name__ == '__main__':
    main()
