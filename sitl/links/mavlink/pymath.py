"""Python's own float definitions, compiled: numba kernels that must give the bits Python's
math module and float operators give (telemetry packed in batches, batch.py, takes the same
values as the per-snapshot builders).

numba calls the C library for sin, cos, asin, atan2, sqrt and fmod, as CPython's math module
does; where CPython has an algorithm of its own (math.hypot's vector_norm, math.remainder,
float %), it is transcribed here operation for operation.  tests/test_payload_batch.py checks
them against Python on many inputs.  Also the range rules struct applies when it packs a
field (fits, f4).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sitl.sensors.geo import EARTH_RADIUS_M

DBL_MIN = 2.2250738585072014e-308
RAD_TO_DEG = 180.0 / math.pi   # math.degrees' factor
DEG_TO_RAD = math.pi / 180.0   # math.radians'
I32 = 2.0 ** 31                # an int32 field's half range


@njit(cache=True)
def fits(v: float, half_range: float) -> bool:
    """v (an integer's value) is within a signed field of +-half_range (struct's check)."""
    return -half_range <= v < half_range


@njit(cache=True)
def f4(v: float) -> bool:
    """Does v pack as a float field (struct refuses a finite value beyond float32's range)?"""
    return not (math.isinf(np.float32(v)) and math.isfinite(v))


@njit(cache=True)
def py_hypot(x: float, y: float) -> float:
    """math.hypot(x, y) as CPython computes it (its vector_norm)."""
    a, b = abs(x), abs(y)
    if math.isinf(a) or math.isinf(b):
        return math.inf
    if a != a or b != b:
        return math.nan
    top = a if a > b else b
    if top == 0.0:
        return top
    _, e = math.frexp(top)
    if e < -1023:   # subnormal: scaled up first, as CPython does
        return DBL_MIN * _norm(a / DBL_MIN, b / DBL_MIN, top / DBL_MIN)
    return _norm(a, b, top)


@njit(cache=True)
def _norm(a: float, b: float, top: float) -> float:
    """CPython's vector_norm of (a, b) >= 0 with max top > 0, normal."""
    _, e = math.frexp(top)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (a, b):
        v *= scale
        hi, lo = _dl_mul(v, v)
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _dl_mul(-h, h)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    x = csum - 1.0 + (frac1 + frac2)
    h += x / (2.0 * h)
    return h / scale


@njit(cache=True)
def _dl_mul(x: float, y: float) -> tuple[float, float]:
    """x*y and its exact rounding error (Dekker: Veltkamp's split)."""
    z = x * y
    tx = 134217729.0 * x
    xh = tx - (tx - x)
    xl = x - xh
    ty = 134217729.0 * y
    yh = ty - (ty - y)
    yl = y - yh
    return z, xh * yh - z + xh * yl + xl * yh + xl * yl


@njit(cache=True)
def py_remainder(x: float, y: float) -> float:
    """math.remainder(x, y) of finite x and y > 0 (CPython's m_remainder)."""
    ax = abs(x)
    m = np.fmod(ax, y)
    c = y - m
    if m < c:
        r = m
    elif m > c:
        r = -c
    else:
        r = m - 2.0 * np.fmod(0.5 * (ax - m), y)
    return math.copysign(1.0, x) * r


@njit(cache=True)
def py_mod(x: float, y: float) -> float:
    """x % y of floats, y > 0 (CPython's float_rem)."""
    m = np.fmod(x, y)
    if m != 0.0:
        if m < 0.0:
            m += y
    else:
        m = math.copysign(0.0, y)
    return m


@njit(cache=True)
def geodetic(n: float, e: float, d: float, lat0_deg: float, lon0_deg: float,
              alt0_m: float) -> tuple[float, float, float]:
    """sensors.geo.ned_to_geodetic, operation for operation."""
    lat0 = lat0_deg * DEG_TO_RAD
    lon0 = lon0_deg * DEG_TO_RAD
    x = n / EARTH_RADIUS_M
    y = e / EARTH_RADIUS_M
    c = py_hypot(x, y)
    if c > 0.0:
        sc, cc = math.sin(c), math.cos(c)
        lat = math.asin(cc * math.sin(lat0) + x * sc * math.cos(lat0) / c)
        lon = lon0 + math.atan2(y * sc, c * math.cos(lat0) * cc - x * math.sin(lat0) * sc)
    else:
        lat, lon = lat0, lon0
    return lat * RAD_TO_DEG, lon * RAD_TO_DEG, alt0_m - d
