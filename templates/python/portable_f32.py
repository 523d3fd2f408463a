{%- if has_sin || has_cos || has_exp || has_ln || has_log2 || has_log10 || has_cbrt %}

# Portable binary32 elementary functions: the same algorithms, and the same bits, as the Rust
# efs_ir::ops::portable32 (and the C portable_f32.c), within 1 ulp of the correctly rounded
# value for every binary32 input.
#
# Origins: exp/log from FreeBSD msun e_expf.c, e_logf.c, e_log2f.c, e_log10f.c, k_logf.h;
# sin/cos kernels and cbrt from newlib kf_sin.c, kf_cos.c, sf_cbrt.c (fdlibm float versions);
# the sin/cos argument reduction is an integer Payne-Hanek reduction written for this project.
#
# Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
# Developed at SunPro, a Sun Microsystems, Inc. business.
# Permission to use, copy, modify, and distribute this software is freely granted,
# provided that this notice is preserved.
#
# Float conversion by Ian Lance Taylor, Cygnus Support, ian@cygnus.com.
#
# Binary32 emulation. Values are Python floats (binary64) that always hold exact binary32
# values, and the result of every arithmetic operation is rounded with _f32 (defined by the
# including template; struct.pack('<f') rounds to nearest-even and raises OverflowError where
# the value rounds to infinity, which _f32 maps to +-inf). This gives exactly the binary32
# result: the binary64 sum, difference, product, quotient or square root of two binary32
# values is their exact result rounded to 53 bits, and rounding that again to 24 bits equals
# rounding the exact result directly to 24 bits because 53 >= 2*24 + 2 (Figueroa, "When is
# double rounding innocuous?", 1995); the binary64 range is wide enough that the first rounding
# never overflows or underflows, so the argument also holds for binary32 overflow and
# subnormal results. Integer arithmetic is masked to emulate u32/u64 wrap-around.


def _f32_to_bits(x: float) -> int:
    """The bits of a binary32 value."""
    return struct.unpack('<I', struct.pack('<f', x))[0]


def _f32_from_bits(u: int) -> float:
    """The binary32 value with the given bits."""
    return struct.unpack('<f', struct.pack('<I', u & 0xFFFFFFFF))[0]
{%- endif %}
{%- if has_sin || has_cos %}

_TWO_OVER_PI_BITS = (
    0x00000000, 0xA2F9836E, 0x4E441529, 0xFC2757D1, 0xF534DDC0,
    0xDB629599, 0x3C439041, 0xFE5163AB, 0xDEBBC561, 0xB7246E3A,
)


def _rem_pio2f(x: float):
    """Integer Payne-Hanek reduction of a finite x with |x| > pi/4: (n mod 4, y0, y1)."""
    m32 = 0xFFFFFFFF
    m64 = 0xFFFFFFFFFFFFFFFF
    pio4 = 0xC90FDAA22168C235
    t = _TWO_OVER_PI_BITS
    ux = _f32_to_bits(x)
    ix = ux & 0x7FFFFFFF
    m = (ix & 0x007FFFFF) | 0x00800000
    q = (ix >> 23) - 121
    k = q >> 5
    sh = q & 31
    w0 = (((t[k] << 32) | t[k + 1]) >> (32 - sh)) & m32
    w1 = (((t[k + 1] << 32) | t[k + 2]) >> (32 - sh)) & m32
    w2 = (((t[k + 2] << 32) | t[k + 3]) >> (32 - sh)) & m32
    p2 = m * w2
    p1 = m * w1 + (p2 >> 32)
    p0 = m * w0 + (p1 >> 32)
    n = (p0 >> 29) & 3
    frac = ((p0 << 35) & m64) | ((p1 & m32) << 3) | ((p2 & m32) >> 29)
    neg = (frac >> 63) != 0
    a = frac
    if neg:
        n += 1
        a = (-frac) & m64
    if a == 0:
        return n & 3, 0.0, 0.0
    lz = 64 - a.bit_length()
    a = (a << lz) & m64
    a1, a0 = a >> 32, a & m32
    c1, c0 = pio4 >> 32, pio4 & m32
    mid = ((a0 * c0) >> 32) + ((a1 * c0) & m32) + ((a0 * c1) & m32)
    hi = a1 * c1 + ((a1 * c0) >> 32) + ((a0 * c1) >> 32) + (mid >> 32)
    e2 = 1 - lz
    if (hi >> 63) == 0:
        hi = (hi << 1) & m64
        e2 -= 1
    h = float(hi >> 40)
    l = _f32(float((hi >> 16) & 0x00FFFFFF) * 5.960464477539063e-08)
    t0 = _f32(h + l)
    t1 = _f32(_f32(h - t0) + l)
    scale = _f32_from_bits((e2 - 24 + 127) << 23)
    y0 = _f32(t0 * scale)
    y1 = _f32(t1 * scale)
    if neg != ((ux >> 31) != 0):
        y0 = -y0
        y1 = -y1
    if (ux >> 31) != 0:
        n = -n
    return n & 3, y0, y1


def _k_sinf(x: float, y: float, iy: int) -> float:
    """sin(x + y) for |x| <= pi/4 (fdlibm __kernel_sinf)."""
    f = _f32
    s1 = -0.1666666716337204
    s2 = 0.008333333767950535
    s3 = -0.00019841270113829523
    s4 = 2.7557314297155244e-06
    s5 = -2.5050759688838298e-08
    s6 = 1.5896910177115586e-10
    z = f(x * x)
    v = f(z * x)
    r = f(s2 + f(z * f(s3 + f(z * f(s4 + f(z * f(s5 + f(z * s6))))))))
    if iy == 0:
        return f(x + f(v * f(s1 + f(z * r))))
    return f(x - f(f(f(z * f(f(0.5 * y) - f(v * r))) - y) - f(v * s1)))


def _k_cosf(x: float, y: float) -> float:
    """cos(x + y) for |x| <= pi/4 (fdlibm __kernel_cosf polynomial, exact x*x error)."""
    f = _f32
    c1 = 0.0416666679084301
    c2 = -0.0013888889225199819
    c3 = 2.4801587642286904e-05
    c4 = -2.7557314297155244e-07
    c5 = 2.087572337217125e-09
    c6 = -1.135964759757524e-11
    ix = _f32_to_bits(x) & 0x7FFFFFFF
    if ix < 0x32000000:
        return 1.0
    z = f(x * x)
    r = f(z * f(c1 + f(z * f(c2 + f(z * f(c3 + f(z * f(c4 + f(z * f(c5 + f(z * c6)))))))))))
    xh = _f32_from_bits(_f32_to_bits(x) & 0xFFFFF000)
    xl = f(x - xh)
    xhxl = f(xh * xl)
    zl = f(f(f(f(xh * xh) - z) + f(xhxl + xhxl)) + f(xl * xl))
    hz = f(0.5 * z)
    w = f(1.0 - hz)
    return f(w + f(f(f(f(1.0 - w) - hz) - f(0.5 * zl)) + f(f(z * r) - f(x * y))))
{%- endif %}
{%- if has_sin %}


def _sinf(x: float) -> float:
    """sin(x), within 1 ulp (fdlibm kernel, Sun Microsystems notice above)."""
    ix = _f32_to_bits(x) & 0x7FFFFFFF
    if ix <= 0x3F490FD8:
        if ix < 0x39800000:
            return x
        return _k_sinf(x, 0.0, 0)
    if ix >= 0x7F800000:
        return math.nan
    n, y0, y1 = _rem_pio2f(x)
    if n == 0:
        return _k_sinf(y0, y1, 1)
    if n == 1:
        return _k_cosf(y0, y1)
    if n == 2:
        return -_k_sinf(y0, y1, 1)
    return -_k_cosf(y0, y1)
{%- endif %}
{%- if has_cos %}


def _cosf(x: float) -> float:
    """cos(x), within 1 ulp (fdlibm kernel, Sun Microsystems notice above)."""
    ix = _f32_to_bits(x) & 0x7FFFFFFF
    if ix <= 0x3F490FD8:
        if ix < 0x39800000:
            return 1.0
        return _k_cosf(x, 0.0)
    if ix >= 0x7F800000:
        return math.nan
    n, y0, y1 = _rem_pio2f(x)
    if n == 0:
        return _k_cosf(y0, y1)
    if n == 1:
        return -_k_sinf(y0, y1, 1)
    if n == 2:
        return -_k_cosf(y0, y1)
    return _k_sinf(y0, y1, 1)
{%- endif %}
{%- if has_exp %}


def _expf(x: float) -> float:
    """e^x, within 1 ulp (FreeBSD msun e_expf.c; Sun Microsystems / Cygnus notice above)."""
    f = _f32
    ln2hi = 0.693145751953125
    ln2lo = 1.428606765330187e-06
    invln2 = 1.4426950216293335
    p1 = 0.16666625440120697
    p2 = -0.0027667332906275988
    ux = _f32_to_bits(x)
    neg = (ux >> 31) != 0
    hx = ux & 0x7FFFFFFF
    if hx >= 0x42B17218:
        if hx > 0x7F800000:
            return x
        if hx == 0x7F800000:
            return 0.0 if neg else x
        if x > 88.7216796875:
            return math.inf
        if x < -103.97208404541016:
            return 0.0
    hi = 0.0
    lo = 0.0
    k = 0
    xr = x
    if hx > 0x3EB17218:
        if hx < 0x3F851592:
            if neg:
                hi = f(x + ln2hi)
                lo = -ln2lo
                k = -1
            else:
                hi = f(x - ln2hi)
                lo = ln2lo
                k = 1
        else:
            half = -0.5 if neg else 0.5
            k = int(f(f(invln2 * x) + half))
            tk = float(k)
            hi = f(x - f(tk * ln2hi))
            lo = f(tk * ln2lo)
        xr = f(hi - lo)
    elif hx < 0x31800000:
        return f(1.0 + x)
    t = f(xr * xr)
    if k >= -125:
        twopk = _f32_from_bits(0x3F800000 + (k << 23))
    else:
        twopk = _f32_from_bits(0x3F800000 + ((k + 100) << 23))
    c = f(xr - f(t * f(p1 + f(t * p2))))
    if k == 0:
        return f(1.0 - f(f(f(xr * c) / f(c - 2.0)) - xr))
    y = f(1.0 - f(f(lo - f(f(xr * c) / f(2.0 - c))) - hi))
    if k >= -125:
        if k == 128:
            return f(f(y * 2.0) * 1.7014118346046923e+38)
        return f(y * twopk)
    return f(f(y * twopk) * 7.888609052210118e-31)
{%- endif %}
{%- if has_ln %}


def _lnf(x: float) -> float:
    """ln(x), within 1 ulp (FreeBSD msun e_logf.c; Sun Microsystems / Cygnus notice above)."""
    f = _f32
    ln2_hi = 0.6931381225585938
    ln2_lo = 9.05800061445916e-06
    lg1 = 0.6666666269302368
    lg2 = 0.40000972151756287
    lg3 = 0.2849878668785095
    lg4 = 0.24279078841209412
    ix = _f32_to_bits(x)
    if ix >= 0x80000000:
        ix -= 0x100000000
    k = 0
    xs = x
    if ix < 0x00800000:
        if (ix & 0x7FFFFFFF) == 0:
            return -math.inf
        if ix < 0:
            return math.nan
        k -= 25
        xs = f(xs * 33554432.0)
        ix = _f32_to_bits(xs)
    if ix >= 0x7F800000:
        return xs
    k += (ix >> 23) - 127
    ix &= 0x007FFFFF
    i = (ix + 0x004AFB20) & 0x00800000
    xs = _f32_from_bits(ix | (i ^ 0x3F800000))
    k += i >> 23
    fm = f(xs - 1.0)
    if (0x007FFFFF & (0x8000 + ix)) < 0xC000:
        if fm == 0.0:
            if k == 0:
                return 0.0
            dk = float(k)
            return f(f(dk * ln2_hi) + f(dk * ln2_lo))
        r = f(f(fm * fm) * f(0.5 - f(0.3333333432674408 * fm)))
        if k == 0:
            return f(fm - r)
        dk = float(k)
        return f(f(dk * ln2_hi) - f(f(r - f(dk * ln2_lo)) - fm))
    s = f(fm / f(2.0 + fm))
    dk = float(k)
    z = f(s * s)
    i = ix - (0x6147A << 3)
    w = f(z * z)
    j = (0x6B851 << 3) - ix
    t1 = f(w * f(lg2 + f(w * lg4)))
    t2 = f(z * f(lg1 + f(w * lg3)))
    i |= j
    r = f(t2 + t1)
    if i > 0:
        hfsq = f(f(0.5 * fm) * fm)
        if k == 0:
            return f(fm - f(hfsq - f(s * f(hfsq + r))))
        return f(f(dk * ln2_hi) - f(f(hfsq - f(f(s * f(hfsq + r)) + f(dk * ln2_lo))) - fm))
    if k == 0:
        return f(fm - f(s * f(fm - r)))
    return f(f(dk * ln2_hi) - f(f(f(s * f(fm - r)) - f(dk * ln2_lo)) - fm))
{%- endif %}
{%- if has_log2 || has_log10 %}


def _log_splitf(x: float):
    """(k, hi, lo) with x = 2^k (1 + f), ln(1 + f) ~ hi + lo (FreeBSD e_log2f.c, k_logf.h)."""
    f = _f32
    lg1 = 0.6666666269302368
    lg2 = 0.40000972151756287
    lg3 = 0.2849878668785095
    lg4 = 0.24279078841209412
    hx = _f32_to_bits(x)
    k = 0
    xs = x
    if hx < 0x00800000:
        k -= 25
        xs = f(xs * 33554432.0)
        hx = _f32_to_bits(xs)
    k += (hx >> 23) - 127
    hx &= 0x007FFFFF
    i = (hx + 0x004AFB0D) & 0x00800000
    xs = _f32_from_bits(hx | (i ^ 0x3F800000))
    k += i >> 23
    y = float(k)
    fm = f(xs - 1.0)
    hfsq = f(f(0.5 * fm) * fm)
    s = f(fm / f(2.0 + fm))
    z = f(s * s)
    w = f(z * z)
    t1 = f(w * f(lg2 + f(w * lg4)))
    t2 = f(z * f(lg1 + f(w * lg3)))
    r = f(s * f(hfsq + f(t2 + t1)))
    hi = _f32_from_bits(_f32_to_bits(f(fm - hfsq)) & 0xFFFFF000)
    lo = f(f(f(fm - hi) - hfsq) + r)
    return y, hi, lo
{%- endif %}
{%- if has_log2 %}


def _log2f(x: float) -> float:
    """log2(x), within 1 ulp (FreeBSD msun e_log2f.c; Sun Microsystems notice above)."""
    f = _f32
    ivln2hi = 1.44287109375
    ivln2lo = -0.00017605285393074155
    hx = _f32_to_bits(x)
    if (hx & 0x7FFFFFFF) == 0:
        return -math.inf
    if hx >= 0x80000000:
        return math.nan
    if hx >= 0x7F800000:
        return x
    if hx == 0x3F800000:
        return 0.0
    y, hi, lo = _log_splitf(x)
    return f(f(f(f(f(lo + hi) * ivln2lo) + f(lo * ivln2hi)) + f(hi * ivln2hi)) + y)
{%- endif %}
{%- if has_log10 %}


def _log10f(x: float) -> float:
    """log10(x), within 1 ulp (FreeBSD msun e_log10f.c; Sun Microsystems notice above)."""
    f = _f32
    ivln10hi = 0.434326171875
    ivln10lo = -3.168997136526741e-05
    log10_2hi = 0.3010292053222656
    log10_2lo = 7.903415166765626e-07
    hx = _f32_to_bits(x)
    if (hx & 0x7FFFFFFF) == 0:
        return -math.inf
    if hx >= 0x80000000:
        return math.nan
    if hx >= 0x7F800000:
        return x
    if hx == 0x3F800000:
        return 0.0
    y, hi, lo = _log_splitf(x)
    acc = f(f(y * log10_2lo) + f(f(lo + hi) * ivln10lo))
    acc = f(f(acc + f(lo * ivln10hi)) + f(hi * ivln10hi))
    return f(acc + f(y * log10_2hi))
{%- endif %}
{%- if has_cbrt %}


def _cbrtf(x: float) -> float:
    """The real cube root, within 1 ulp (newlib sf_cbrt.c; Sun Microsystems / Cygnus notice)."""
    f = _f32
    b1 = 709958130
    b2 = 642849266
    c = 0.5428571701049805
    d = -0.7053061127662659
    e = 1.414285659790039
    fc = 1.6071428060531616
    g = 0.3571428656578064
    ux = _f32_to_bits(x)
    sign = ux & 0x80000000
    hx = ux ^ sign
    if hx >= 0x7F800000:
        return f(x + x)
    if hx == 0:
        return x
    ax = _f32_from_bits(hx)
    if hx < 0x00800000:
        tt = f(16777216.0 * ax)
        t = _f32_from_bits(_f32_to_bits(tt) // 3 + b2)
    else:
        t = _f32_from_bits(hx // 3 + b1)
    r = f(f(t * t) / ax)
    s = f(c + f(r * t))
    t = f(t * f(g + f(fc / f(f(s + e) + f(d / s)))))
    t = _f32_from_bits((_f32_to_bits(t) & 0xFFFFF000) + 0x00001000)
    s = f(t * t)
    r = f(ax / s)
    w = f(t + t)
    r = f(f(r - t) / f(w + r))
    t = f(t + f(t * r))
    return _f32_from_bits(_f32_to_bits(t) | sign)
{%- endif %}
