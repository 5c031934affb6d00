"""Branch-free scalar math for the kernel's SIMD loops, and the kernel's elementwise primitives.

fdlibm's polynomials for ``log``, ``sin`` and ``cos`` (within an ulp or two of libm / numpy)
written without branches so that LLVM vectorises the car loops that call them.
:data:`PRIMITIVES` maps the primitive names of :mod:`aero_env.elementwise` to these scalar
versions; :func:`aero_env.kernels.jit.compiled` rebinds the documented functions to them.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir as _llir
from numba import types as _nbtypes
from numba.extending import intrinsic

from aero_env.kernels.jit import ijit

_TWO_PI = 2.0 * math.pi
# fdlibm e_log.c, k_sin.c, k_cos.c, e_rem_pio2.c
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
_INV_PIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00
_PIO2_1T = 6.07710050650619224932e-11


U = np.uint64
_U11 = np.uint64(11)
_U27 = np.uint64(27)
_U30 = np.uint64(30)
_U31 = np.uint64(31)
_ONE = np.uint64(1)
@intrinsic
def _f2i(typingctx, x):
    sig = _nbtypes.int64(_nbtypes.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], _llir.IntType(64))

    return sig, codegen

@intrinsic
def _i2f(typingctx, x):
    sig = _nbtypes.float64(_nbtypes.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], _llir.DoubleType())

    return sig, codegen

@ijit
def _log(x):
    """Natural log of a positive normal double (fdlibm e_log.c, main path; < 1 ulp)."""
    hx = _f2i(x)
    k = (hx >> 52) - 1023
    mant = hx & 0x000FFFFFFFFFFFFF
    i = (mant + 0x00095F6400000000) & 0x0010000000000000
    f = _i2f(mant | (i ^ 0x3FF0000000000000)) - 1.0
    dk = np.float64(k + (i >> 52))
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    r = t2 + t1
    hfsq = 0.5 * f * f
    return dk * _LN2_HI - ((hfsq - (s * (hfsq + r) + dk * _LN2_LO)) - f)

@ijit
def _kernel_sincos(x):
    """sin and cos for |x| <= pi/4 (fdlibm k_sin.c, k_cos.c)."""
    z = x * x
    v = z * x
    sn = x + v * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    rc = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    ax = abs(x)
    qx = _i2f((_f2i(ax) - 0x0020000000000000) & -4294967296)
    qx = 0.0 if ax < 0.3 else (0.28125 if ax > 0.78125 else qx)
    cs = (1.0 - qx) - ((0.5 * z - qx) - z * rc)
    return sn, cs

@ijit
def _quadrant(n, sn, cs):
    """(cos, sin) of x + n pi/2 from sin x, cos x."""
    odd = (n & 1) == 1
    a = sn if odd else cs
    b = cs if odd else sn
    c = a * (1.0 - 2.0 * np.float64(((n + 1) >> 1) & 1))
    s = b * (1.0 - 2.0 * np.float64((n >> 1) & 1))
    return c, s

@ijit
def _cossin_2pi(u):
    """(cos 2 pi u, sin 2 pi u) for u in (0, 1]; the reduction u - n/4 is exact."""
    q = math.floor(4.0 * u + 0.5)
    sn, cs = _kernel_sincos((u - 0.25 * q) * _TWO_PI)
    return _quadrant(np.int64(q), sn, cs)

@ijit
def _cossin(x):
    """(cos x, sin x) with a two-part Cody-Waite reduction (accurate for |x| < 1e5)."""
    q = math.floor(x * _INV_PIO2 + 0.5)
    fq = np.float64(q)
    sn, cs = _kernel_sincos((x - fq * _PIO2_1) - fq * _PIO2_1T)
    return _quadrant(np.int64(q), sn, cs)


@ijit
def _cossin_octant(x):
    """``_cossin`` where its quotient q is 0 (|x| < pi/4): the reduction is then the identity
    and the quadrant step a copy, so this is the same result bit for bit, minus their cost."""
    sn, cs = _kernel_sincos(x)
    return cs, sn


@ijit
def outside_octant(x):
    """1 where ``_cossin``'s quotient q = floor(x 2/pi + 1/2) is not 0 (or x is NaN), else 0:
    where :func:`_cossin_octant` would differ from ``_cossin``."""
    u = x * _INV_PIO2 + 0.5
    return 0 if (u >= 0.0 and u < 1.0) else 1


@ijit
def _clip(x, lo, hi):
    c = x if x > lo else lo
    return c if c < hi else hi


@ijit
def _sqrt(x):
    return math.sqrt(x)


@ijit
def _to_float(z):
    return np.float64(z)


@ijit
def _to_index(x):
    return np.int64(x)


@ijit
def _cell_index(u, n_cells):
    i = np.int64(u)
    m = np.int64(n_cells) - 1
    return i if i < m else m


#: The kernel's versions of :data:`aero_env.elementwise.PRIMITIVES`.
PRIMITIVES = {
    "log": _log, "sqrt": _sqrt, "to_float": _to_float, "to_index": _to_index, "clip": _clip, "cossin": _cossin,
    "cossin_2pi": _cossin_2pi, "cell_index": _cell_index,
}

#: :data:`PRIMITIVES` with ``cossin`` for the first octant only (:func:`_cossin_octant`): for loops
#: that check :func:`outside_octant` on every argument and redo a chunk with :data:`PRIMITIVES`
#: where it is set.
PRIMITIVES_OCTANT = {**PRIMITIVES, "cossin": _cossin_octant}
