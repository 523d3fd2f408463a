{%- if has_sin || has_cos %}


# Portable binary64 sine and cosine: a transcription of efs-ir/src/ops/portable64.rs (the
# source of truth), which follows Sun fdlibm / FreeBSD msun (s_sin.c, s_cos.c, e_rem_pio2.c,
# k_rem_pio2.c, k_sin.c, k_cos.c). Copyright (C) 1993 by Sun Microsystems, Inc. All rights
# reserved. Developed at SunSoft, a Sun Microsystems, Inc. business. Permission to use, copy,
# modify, and distribute this software is freely granted, provided that this notice is
# preserved.
def _scalbn(x: float, n: int) -> float:
    # x * 2^n exactly (one rounding when the result is subnormal), by powers of two from bits.
    y = x
    if n > 1023:
        y *= 8.98846567431158e+307
        n -= 1023
        if n > 1023:
            y *= 8.98846567431158e+307
            n -= 1023
            if n > 1023:
                n = 1023
    elif n < -1022:
        y *= 2.004168360008973e-292
        n += 969
        if n < -1022:
            y *= 2.004168360008973e-292
            n += 969
            if n < -1022:
                n = -1022
    return y * struct.unpack("<d", struct.pack("<Q", (0x3FF + n) << 52))[0]


# 2/pi in 24-bit chunks, and pi/2 in 24-bit pieces (fdlibm k_rem_pio2.c).
_IPIO2 = (
    0xA2F983, 0x6E4E44, 0x1529FC, 0x2757D1, 0xF534DD, 0xC0DB62, 0x95993C, 0x439041, 0xFE5163,
    0xABDEBB, 0xC561B7, 0x246E3A, 0x424DD2, 0xE00649, 0x2EEA09, 0xD1921C, 0xFE1DEB, 0x1CB129,
    0xA73EE8, 0x8235F5, 0x2EBB44, 0x84E99C, 0x7026B4, 0x5F7E41, 0x3991D6, 0x398353, 0x39F49C,
    0x845F8B, 0xBDF928, 0x3B1FF8, 0x97FFDE, 0x05980F, 0xEF2F11, 0x8B5A0A, 0x6D1F6D, 0x367ECF,
    0x27CB09, 0xB74F46, 0x3F669E, 0x5FEA2D, 0x7527BA, 0xC7EBE5, 0xF17B3D, 0x0739F7, 0x8A5292,
    0xEA6BFB, 0x5FB11F, 0x8D5D08, 0x560330, 0x46FC7B, 0x6BABF0, 0xCFBC20, 0x9AF436, 0x1DA9E3,
    0x91615E, 0xE61B08, 0x659985, 0x5F14A0, 0x68408D, 0xFFD880, 0x4D7327, 0x310606, 0x1556CA,
    0x73A8C9, 0x60E27B, 0xC08C6B,
)
_PIO2 = (
    1.570796251296997,
    7.549789415861596e-08,
    5.390302529957765e-15,
    3.282003415807913e-22,
    1.270655753080676e-29,
)


def _rem_pio2_large(x: list[float], nx: int, e0: int) -> tuple[int, float, float]:
    # Payne-Hanek reduction of a huge argument (fdlibm k_rem_pio2.c, prec = 1): x is
    # sum(x[i] * 2^(e0 - 24*i)) over i < nx with 24-bit integers x[i]; returns n mod 8 and
    # y0 + y1 = x - n*pi/2.
    two24 = 16777216.0
    twon24 = 5.960464477539063e-08
    jk = 4
    jp = 4
    jx = nx - 1
    jv = (e0 - 3) // 24
    if jv < 0:
        jv = 0
    q0 = e0 - 24 * (jv + 1)
    f = [0.0] * 20
    q = [0.0] * 20
    fq = [0.0] * 20
    iq = [0] * 20
    for i in range(jx + jk + 1):
        f[i] = 0.0 if jv + i < jx else float(_IPIO2[jv + i - jx])
    for i in range(jk + 1):
        fw = 0.0
        for j in range(jx + 1):
            fw += x[j] * f[jx + i - j]
        q[i] = fw
    jz = jk
    while True:
        # distill q[] into iq[] reversingly
        z = q[jz]
        i = 0
        j = jz
        while j > 0:
            fw = float(int(twon24 * z))
            iq[i] = int(z - two24 * fw)
            z = q[j - 1] + fw
            i += 1
            j -= 1
        # compute n
        z = _scalbn(z, q0)
        z -= 8.0 * float(int(z * 0.125))  # trim off the integer part >= 8
        n = int(z)
        z -= float(n)
        ih = 0
        if q0 > 0:
            # need iq[jz-1] to determine n
            t = iq[jz - 1] >> (24 - q0)
            n += t
            iq[jz - 1] -= t << (24 - q0)
            ih = iq[jz - 1] >> (23 - q0)
        elif q0 == 0:
            ih = iq[jz - 1] >> 23
        elif z >= 0.5:
            ih = 2
        if ih > 0:
            # q > 0.5: use 1 - q
            n += 1
            carry = 0
            for i in range(jz):
                w = iq[i]
                if carry == 0:
                    if w != 0:
                        carry = 1
                        iq[i] = 0x1000000 - w
                else:
                    iq[i] = 0xFFFFFF - w
            if q0 == 1:
                iq[jz - 1] &= 0x7FFFFF
            elif q0 == 2:
                iq[jz - 1] &= 0x3FFFFF
            if ih == 2:
                z = 1.0 - z
                if carry != 0:
                    z -= _scalbn(1.0, q0)
        # check if recomputation is needed
        if z == 0.0:
            acc = 0
            for i in range(jz - 1, jk - 1, -1):
                acc |= iq[i]
            if acc == 0:
                # k = the number of terms needed
                k = 1
                while iq[jk - k] == 0:
                    k += 1
                # add q[jz+1] to q[jz+k]
                for i in range(jz + 1, jz + k + 1):
                    f[jx + i] = float(_IPIO2[jv + i])
                    fw = 0.0
                    for j in range(jx + 1):
                        fw += x[j] * f[jx + i - j]
                    q[i] = fw
                jz += k
                continue
        break
    # chop off zero terms
    if z == 0.0:
        jz -= 1
        q0 -= 24
        while iq[jz] == 0:
            jz -= 1
            q0 -= 24
    else:
        # break z into 24-bit pieces if necessary
        z = _scalbn(z, -q0)
        if z >= two24:
            fw = float(int(twon24 * z))
            iq[jz] = int(z - two24 * fw)
            jz += 1
            q0 += 24
            iq[jz] = int(fw)
        else:
            iq[jz] = int(z)
    # convert the integer chunks to floating point
    fw = _scalbn(1.0, q0)
    for i in range(jz, -1, -1):
        q[i] = fw * float(iq[i])
        fw *= twon24
    # fq[jz-i] = sum PIO2[k] * q[i+k]
    for i in range(jz, -1, -1):
        fw = 0.0
        k = 0
        while k <= jp and k <= jz - i:
            fw += _PIO2[k] * q[i + k]
            k += 1
        fq[jz - i] = fw
    # compress fq[] into y0 + y1
    fw = 0.0
    for i in range(jz, -1, -1):
        fw += fq[i]
    y0 = fw if ih == 0 else -fw
    fw = fq[0] - fw
    for i in range(1, jz + 1):
        fw += fq[i]
    y1 = fw if ih == 0 else -fw
    return n & 7, y0, y1


def _rem_pio2(x: float) -> tuple[int, float, float]:
    # Reduces x (finite, |x| > pi/4) modulo pi/2 (fdlibm e_rem_pio2.c): returns n (only n mod 4
    # matters) and y0 + y1 = x - n*pi/2, |y0 + y1| <= pi/4.
    to_int = 6755399441055744.0
    bits = struct.unpack("<Q", struct.pack("<d", x))[0]
    ix = (bits >> 32) & 0x7FFFFFFF
    if ix < 0x413921FB:
        # |x| < 2^20 * pi/2: n = rint(x * 2/pi) (round to nearest by adding 1.5 * 2^52)
        f_n = (x * 0.6366197723675814 + to_int) - to_int
        n = int(f_n)
        r = x - f_n * 1.5707963267341256
        w = f_n * 6.077100506506192e-11  # first round, good to 85 bits
        y0 = r - w
        ex = ix >> 20
        ey = (struct.unpack("<Q", struct.pack("<d", y0))[0] >> 52) & 0x7FF
        if ex - ey > 16:
            # second round, good to 118 bits
            t = r
            w = f_n * 6.077100506303966e-11
            r = t - w
            w = f_n * 2.0222662487959506e-21 - ((t - r) - w)
            y0 = r - w
            ey = (struct.unpack("<Q", struct.pack("<d", y0))[0] >> 52) & 0x7FF
            if ex - ey > 49:
                # third round, good to 151 bits, covers all cases
                t = r
                w = f_n * 2.0222662487111665e-21
                r = t - w
                w = f_n * 8.4784276603689e-32 - ((t - r) - w)
                y0 = r - w
        return n, y0, (r - y0) - w
    # huge |x|: z = |x| scaled to [2^23, 2^24), split into three 24-bit pieces
    e0 = (ix >> 20) - (0x3FF + 23)
    zbits = (bits & 0x000FFFFFFFFFFFFF) | ((0x3FF + 23) << 52)
    z = struct.unpack("<d", struct.pack("<Q", zbits))[0]
    tx = [0.0, 0.0, 0.0]
    tx[0] = float(int(z))
    z = (z - tx[0]) * 16777216.0
    tx[1] = float(int(z))
    z = (z - tx[1]) * 16777216.0
    tx[2] = z
    # skip zero terms; the first is not zero
    nx = 3
    while nx > 1 and tx[nx - 1] == 0.0:
        nx -= 1
    n, y0, y1 = _rem_pio2_large(tx, nx, e0)
    if bits >> 63:
        return -n, -y0, -y1
    return n, y0, y1


def _k_sin(x: float, y: float, iy: int) -> float:
    # The sine kernel on [-pi/4, pi/4] (fdlibm k_sin.c): sin(x + y), y the tail of x (used when
    # iy != 0).
    s1 = -0.16666666666666632
    z = x * x
    w = z * z
    r = (0.00833333333332249 + z * (-0.0001984126982985795 + z * 2.7557313707070068e-06)) + (
        z * w
    ) * (-2.5050760253406863e-08 + z * 1.58969099521155e-10)
    v = z * x
    if iy == 0:
        return x + v * (s1 + z * r)
    return x - (((z * (0.5 * y - v * r)) - y) - v * s1)


def _k_cos(x: float, y: float) -> float:
    # The cosine kernel on [-pi/4, pi/4] (FreeBSD k_cos.c): cos(x + y), y the tail of x.
    z = x * x
    w = z * z
    r = z * (0.0416666666666666 + z * (-0.001388888888887411 + z * 2.480158728947673e-05)) + (
        w * w
    ) * (-2.7557314351390663e-07 + z * (2.087572321298175e-09 + z * -1.1359647557788195e-11))
    hz = 0.5 * z
    v = 1.0 - hz
    return v + (((1.0 - v) - hz) + (z * r - x * y))
{%- endif %}
{%- if has_sin %}


def _sin(x: float) -> float:
    # The sine (fdlibm s_sin.c), within 1 ulp; NaN for infinities and NaN.
    ix = (struct.unpack("<Q", struct.pack("<d", x))[0] >> 32) & 0x7FFFFFFF
    if ix <= 0x3FE921FB:
        # |x| <~ pi/4
        if ix < 0x3E500000:
            return x  # |x| < 2^-26
        return _k_sin(x, 0.0, 0)
    if ix >= 0x7FF00000:
        return math.nan  # inf or NaN
    n, y0, y1 = _rem_pio2(x)
    n &= 3
    if n == 0:
        return _k_sin(y0, y1, 1)
    if n == 1:
        return _k_cos(y0, y1)
    if n == 2:
        return -_k_sin(y0, y1, 1)
    return -_k_cos(y0, y1)
{%- endif %}
{%- if has_cos %}


def _cos(x: float) -> float:
    # The cosine (fdlibm s_cos.c), within 1 ulp; NaN for infinities and NaN.
    ix = (struct.unpack("<Q", struct.pack("<d", x))[0] >> 32) & 0x7FFFFFFF
    if ix <= 0x3FE921FB:
        # |x| <~ pi/4
        if ix < 0x3E46A09E:
            return 1.0  # |x| < 2^-27 * sqrt(2)
        return _k_cos(x, 0.0)
    if ix >= 0x7FF00000:
        return math.nan  # inf or NaN
    n, y0, y1 = _rem_pio2(x)
    n &= 3
    if n == 0:
        return _k_cos(y0, y1)
    if n == 1:
        return -_k_sin(y0, y1, 1)
    if n == 2:
        return -_k_cos(y0, y1)
    return _k_sin(y0, y1, 1)
{%- endif %}
{%- if has_exp %}


def _exp(x: float) -> float:
    # Portable binary64 exponential, within 1 ulp: a transcription of portable64.rs, after
    # FreeBSD msun e_exp.c. Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved.
    # Developed at SunSoft, a Sun Microsystems, Inc. business. Permission to use, copy, modify,
    # and distribute this software is freely granted, provided that this notice is preserved.
    ln2_hi = 0.6931471803691238
    ln2_lo = 1.9082149292705877e-10
    bits = struct.unpack("<Q", struct.pack("<d", x))[0]
    neg = bits >> 63
    hx = (bits >> 32) & 0x7FFFFFFF
    if hx >= 0x40862E42:
        # |x| >= 709.78...
        if hx >= 0x7FF00000:
            if x != x:
                return x  # NaN
            return 0.0 if neg else x  # exp(-inf) = 0, exp(+inf) = inf
        if x > 709.782712893384:
            return math.inf  # overflow
        if x < -745.1332191019411:
            return 0.0  # underflow
    # argument reduction: x = k*ln2 + (hi - lo)
    if hx > 0x3FD62E42:
        # |x| > 0.5 ln2
        if hx < 0x3FF0A2B2:
            # |x| < 1.5 ln2
            if neg:
                k, hi, lo = -1, x + ln2_hi, -ln2_lo
            else:
                k, hi, lo = 1, x - ln2_hi, ln2_lo
        else:
            k = int(1.4426950408889634 * x + (-0.5 if neg else 0.5))
            tk = float(k)
            hi = x - tk * ln2_hi  # tk*ln2_hi is exact here
            lo = tk * ln2_lo
    elif hx < 0x3E300000:
        return 1.0 + x  # |x| < 2^-28
    else:
        k, hi, lo = 0, x, 0.0
    r = hi - lo
    # r is now in the primary range
    t = r * r
    p1 = 0.16666666666666602
    p2 = -0.0027777777777015593
    p3 = 6.613756321437934e-05
    p4 = -1.6533902205465252e-06
    p5 = 4.1381367970572385e-08
    c = r - t * (p1 + t * (p2 + t * (p3 + t * (p4 + t * p5))))
    if k == 0:
        return 1.0 - ((r * c) / (c - 2.0) - r)
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    if k >= -1021:
        if k == 1024:
            return (y * 2.0) * 8.98846567431158e+307
        return y * struct.unpack("<d", struct.pack("<Q", (0x3FF + k) << 52))[0]
    # the result is subnormal or tiny: scale by 2^(k+1000) exactly, then round once
    twopk = struct.unpack("<d", struct.pack("<Q", (0x3FF + 1000 + k) << 52))[0]
    return (y * twopk) * 9.332636185032189e-302
{%- endif %}
{%- if has_ln || has_log2 || has_log10 %}


# Portable binary64 logarithms: a transcription of portable64.rs, after FreeBSD msun e_log.c,
# e_log2.c, e_log10.c and k_log.h. Copyright (C) 1993 by Sun Microsystems, Inc. All rights
# reserved. Developed at SunSoft, a Sun Microsystems, Inc. business. Permission to use, copy,
# modify, and distribute this software is freely granted, provided that this notice is
# preserved.
def _k_log1p(f: float) -> float:
    # log(1 + f) - f + f*f/2 for f in [sqrt(2)/2 - 1, sqrt(2) - 1] (FreeBSD k_log.h k_log1p).
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    lg1 = 0.6666666666666735
    lg2 = 0.3999999999940942
    lg3 = 0.2857142874366239
    lg4 = 0.22222198432149784
    lg5 = 0.1818357216161805
    lg6 = 0.15313837699209373
    lg7 = 0.14798198605116586
    t1 = w * (lg2 + w * (lg4 + w * lg6))
    t2 = z * (lg1 + w * (lg3 + w * (lg5 + w * lg7)))
    r = t2 + t1
    hfsq = 0.5 * f * f
    return s * (hfsq + r)


def _log_reduce(x: float) -> tuple[int, float]:
    # Splits x (positive, finite, not zero) as 2^k * (1 + f), 1 + f in [sqrt(2)/2, sqrt(2)),
    # exactly; returns (k, f).
    bits = struct.unpack("<Q", struct.pack("<d", x))[0]
    k = 0
    if bits < 0x0010000000000000:
        # subnormal: scale up
        k = -54
        bits = struct.unpack("<Q", struct.pack("<d", x * 1.8014398509481984e+16))[0]
    hx = bits >> 32
    k += (hx >> 20) - 1023
    hx &= 0x000FFFFF
    i = (hx + 0x00095F64) & 0x00100000
    # normalize x or x/2
    mbits = ((hx | (i ^ 0x3FF00000)) << 32) | (bits & 0xFFFFFFFF)
    m = struct.unpack("<d", struct.pack("<Q", mbits))[0]
    k += i >> 20
    return k, m - 1.0
{%- endif %}
{%- if has_ln %}


def _ln(x: float) -> float:
    # The natural logarithm (fdlibm e_log.c reduction, k_log1p kernel), within 1 ulp.
    bits = struct.unpack("<Q", struct.pack("<d", x))[0]
    if bits & 0x7FFFFFFFFFFFFFFF == 0:
        return -math.inf  # ln(+-0)
    if bits >> 63 or bits >= 0x7FF0000000000000:
        return x if x == math.inf else math.nan  # +inf, or negative or NaN
    if bits == 0x3FF0000000000000:
        return 0.0
    k, f = _log_reduce(x)
    hfsq = 0.5 * f * f
    r = _k_log1p(f)
    dk = float(k)
    return (((r + dk * 1.9082149292705877e-10) - hfsq) + f) + dk * 0.6931471803691238
{%- endif %}
{%- if has_log2 %}


def _log2(x: float) -> float:
    # The base-2 logarithm (FreeBSD e_log2.c), within 1 ulp.
    bits = struct.unpack("<Q", struct.pack("<d", x))[0]
    if bits & 0x7FFFFFFFFFFFFFFF == 0:
        return -math.inf  # log2(+-0)
    if bits >> 63 or bits >= 0x7FF0000000000000:
        return x if x == math.inf else math.nan  # +inf, or negative or NaN
    if bits == 0x3FF0000000000000:
        return 0.0
    k, f = _log_reduce(x)
    hfsq = 0.5 * f * f
    r = _k_log1p(f)
    hbits = struct.unpack("<Q", struct.pack("<d", f - hfsq))[0] & 0xFFFFFFFF00000000
    hi = struct.unpack("<d", struct.pack("<Q", hbits))[0]
    lo = ((f - hi) - hfsq) + r
    val_hi = hi * 1.4426950407214463
    val_lo = (lo + hi) * 1.6751713164886512e-10 + lo * 1.4426950407214463
    y = float(k)
    w = y + val_hi
    val_lo += (y - w) + val_hi
    return val_lo + w
{%- endif %}
{%- if has_log10 %}


def _log10(x: float) -> float:
    # The base-10 logarithm (FreeBSD e_log10.c), within 1 ulp.
    bits = struct.unpack("<Q", struct.pack("<d", x))[0]
    if bits & 0x7FFFFFFFFFFFFFFF == 0:
        return -math.inf  # log10(+-0)
    if bits >> 63 or bits >= 0x7FF0000000000000:
        return x if x == math.inf else math.nan  # +inf, or negative or NaN
    if bits == 0x3FF0000000000000:
        return 0.0
    k, f = _log_reduce(x)
    hfsq = 0.5 * f * f
    r = _k_log1p(f)
    hbits = struct.unpack("<Q", struct.pack("<d", f - hfsq))[0] & 0xFFFFFFFF00000000
    hi = struct.unpack("<d", struct.pack("<Q", hbits))[0]
    lo = ((f - hi) - hfsq) + r
    ivln10hi = 0.4342944818781689
    val_hi = hi * ivln10hi
    y = float(k)
    y2 = y * 0.30102999566361177
    val_lo = (y * 3.694239077158931e-13 + (lo + hi) * 2.5082946711645275e-11) + lo * ivln10hi
    w = y2 + val_hi
    val_lo += (y2 - w) + val_hi
    return val_lo + w
{%- endif %}
{%- if has_cbrt %}


def _cbrt(x: float) -> float:
    # Portable binary64 real cube root: a transcription of efs-ir/src/ops/portable64.rs,
    # the FreeBSD/musl algorithm (s_cbrt.c, Copyright (C) 1993 by Sun Microsystems, Inc.;
    # freely distributable provided this notice is preserved), in plain IEEE-754 arithmetic.
    p0, p1, p2 = 1.87595182427177, -1.8849797954337717, 1.6214297201053545
    p3, p4 = -0.758397934778766, 0.14599619288661245
    bits = struct.unpack("<Q", struct.pack("<d", x))[0]
    hx = (bits >> 32) & 0x7FFFFFFF
    if hx >= 0x7FF00000:
        return x + x
    if hx < 0x00100000:
        bits = struct.unpack("<Q", struct.pack("<d", x * 1.8014398509481984e+16))[0]
        hx = (bits >> 32) & 0x7FFFFFFF
        if hx == 0:
            return x
        hx = hx // 3 + 696219795
    else:
        hx = hx // 3 + 715094163
    bits = (bits & (1 << 63)) | (hx << 32)
    t = struct.unpack("<d", struct.pack("<Q", bits))[0]
    r = (t * t) * (t / x)
    t = t * ((p0 + r * (p1 + r * p2)) + ((r * r) * r) * (p3 + r * p4))
    bits = struct.unpack("<Q", struct.pack("<d", t))[0]
    bits = (bits + 0x80000000) & 0xFFFFFFFFC0000000
    t = struct.unpack("<d", struct.pack("<Q", bits))[0]
    s = t * t
    r = x / s
    w = t + t
    r = (r - t) / (w + r)
    return t + t * r
{%- endif %}
