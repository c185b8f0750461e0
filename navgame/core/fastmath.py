"""Branch-free exp and log for numba kernels (fdlibm's algorithms, errors below 1 ulp).

libm's exp and log are opaque calls that LLVM cannot vectorize (numba has no SVML here), and the navigation
function's kernel needs seven of them per point. These are fdlibm's algorithms (e_exp.c, e_log.c), written
without branches so that a block kernel's loops vectorize: :func:`fexp` and :func:`flog` inline into the
caller, :func:`exp_scalar` and :func:`log_scalar` are the same code compiled once for scalar paths. Every
path of :mod:`navgame.core.navfn` uses them, so all its paths agree bit for bit.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["fexp", "flog", "exp_scalar", "log_scalar", "JIT"]

JIT = {"cache": True, "fastmath": False, "error_model": "numpy", "nogil": True}
"""numba options of every navgame kernel that must give the same bits on every path."""
_JIT = JIT


@intrinsic
def _f2i(typingctx, x):
    """The bits of a float64 as an int64."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _i2f(typingctx, x):
    """The float64 with the bits of an int64."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_E1 = 1.66666666666666019037e-01
_E2 = -2.77777777770155933842e-03
_E3 = 6.61375632143793436117e-05
_E4 = -1.65339022054652515390e-06
_E5 = 4.13813679705723846039e-08
_L1 = 6.666666666666735130e-01
_L2 = 3.999999999940941908e-01
_L3 = 2.857142874366239149e-01
_L4 = 2.222219843214978396e-01
_L5 = 1.818357216161805012e-01
_L6 = 1.531383769920937332e-01
_L7 = 1.479819860511658591e-01


@numba.njit(inline="always", **_JIT)
def fexp(x):
    """exp(x) to within 1 ulp (fdlibm): x = k ln2 + r, |r| <= ln2 / 2, exp(r) rational; no branches."""
    xc = min(max(x, -1100.0), 710.0)
    kf = math.floor(xc * _INV_LN2 + 0.5)
    hi = xc - kf * _LN2_HI
    lo = kf * _LN2_LO
    r = hi - lo
    t = r * r
    c = r - t * (_E1 + t * (_E2 + t * (_E3 + t * (_E4 + t * _E5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    k = np.int64(kf)
    k1 = k >> 1  # 2^k in two factors: exact for normal results, one rounding for subnormal ones
    y = y * _i2f((k1 + 1023) << 52) * _i2f((k - k1 + 1023) << 52)
    y = math.inf if x > 709.782712893384 else y
    y = 0.0 if x < -745.2 else y
    return x if x != x else y


@numba.njit(inline="always", **_JIT)
def flog(x):
    """log(x) to within 1 ulp (fdlibm): x = 2^k (1 + f), sqrt(2)/2 <= 1 + f < sqrt(2); no branches."""
    sub = x < 2.2250738585072014e-308
    u = _f2i(x * 18014398509481984.0 if sub else x)  # subnormals: scale by 2^54 first
    hx = (u >> 32) + (0x3FF00000 - 0x3FE6A09E)
    k = (hx >> 20) - (0x3FF + 54 if sub else 0x3FF)
    hx = (hx & 0x000FFFFF) + 0x3FE6A09E
    f = _i2f((hx << 32) | (u & 0xFFFFFFFF)) - 1.0
    hfsq = 0.5 * f * f
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    R = z * (_L1 + w * (_L3 + w * (_L5 + w * _L7))) + w * (_L2 + w * (_L4 + w * _L6))
    dk = float(k)
    y = s * (hfsq + R) + dk * _LN2_LO - hfsq + f + dk * _LN2_HI
    y = -math.inf if x == 0.0 else y
    y = math.inf if x == math.inf else y
    return y if x >= 0.0 else math.nan


@numba.njit(**_JIT)
def log_scalar(x):
    """:func:`flog`, compiled once (for scalar paths)."""
    return flog(x)


@numba.njit(**_JIT)
def exp_scalar(x):
    """:func:`fexp`, compiled once (for scalar paths)."""
    return fexp(x)
