"""numba plumbing of the kernel: its compiler pipeline, jit flavours and the generator that
compiles the documented elementwise functions.

Imported only when numba is present (``aero_env.kernels.backend.HAVE_NUMBA``).
"""

from __future__ import annotations

import types

from numba import njit
from numba.core import config as _numba_config
from numba.core.compiler import Compiler as _Compiler
from numba.core.compiler_machinery import LoweringPass, register_pass
from numba.core.typed_passes import NativeLowering as _NativeLowering

#: Vector width the kernels ask LLVM for (``"prefer-vector-width"``): 512 lets the loops
#: use AVX-512 where the CPU has it (LLVM's default there is 256; about 4 % faster on the
#: development machine); a CPU without AVX-512 keeps 256.  Every lane does the same
#: operations whatever the width, so results do not depend on it.
VECTOR_BITS = 512

def _with_slp(optimize):
    """``optimize`` (a code library's final-module optimisation) with LLVM's SLP vectoriser on.

    numba leaves the SLP (straight-line) vectoriser off by default (``NUMBA_SLP_VECTORIZE``); the
    one-car product of :mod:`~aero_env.kernels.sparse_step` holds a block's 8 row sums in a tuple, which
    only the SLP vectoriser turns into one vector multiply-add.  Only that library's module is optimised
    so (:func:`vjit`; the setting is restored; numba compiles under its global lock).  Its sums are the
    scalar code's fused multiply-adds, the same bits; the rest of a kernel keeps numba's default (SLP
    regroups some of its scalar arithmetic, and the stored reference episodes' rewards moved by an ulp).
    """

    def run():
        saved = _numba_config.SLP_VECTORIZE
        _numba_config.SLP_VECTORIZE = 1
        try:
            return optimize()
        finally:
            _numba_config.SLP_VECTORIZE = saved

    return run


@register_pass(mutates_CFG=False, analysis_only=True)
class _VectorWidthLibrary(LoweringPass):
    """Create the function's code library so that every function it lowers carries
    ``"prefer-vector-width"`` (LLVM's own default on AVX-512 CPUs is 256)."""

    _name = "aero_env_vector_width_library"
    _slp = False

    def __init__(self):
        LoweringPass.__init__(self)

    def run_pass(self, state):
        if state.library is None:
            lib = state.targetctx.codegen().create_library(state.func_id.func_qualname)
            lib.enable_object_caching()
            add = lib.add_ir_module
            attr = f'"prefer-vector-width"="{VECTOR_BITS}"'

            def add_ir_module(ir_module):
                for fn in ir_module.functions:
                    if not fn.is_declaration:
                        set.add(fn.attributes, attr)  # (llvmlite's add() knows no string attributes)
                return add(ir_module)

            lib.add_ir_module = add_ir_module
            if self._slp:
                lib._optimize_final_module = _with_slp(lib._optimize_final_module)
            state.library = lib
        return False


@register_pass(mutates_CFG=False, analysis_only=True)
class _VectorWidthSLPLibrary(_VectorWidthLibrary):
    """:class:`_VectorWidthLibrary` whose module is optimised with the SLP vectoriser (:func:`_with_slp`)."""

    _name = "aero_env_vector_width_slp_library"
    _slp = True

class _NoAliasCompiler(_Compiler):
    """numba's pipeline with ``noalias`` on every array argument (C ``restrict``) and the
    kernels' vector width (:data:`VECTOR_BITS`).

    The kernel's arrays never overlap (``QuarterCarBatch`` allocates each separately), and
    without the promise LLVM cannot vectorise the car loops (too many runtime alias checks).
    """

    _library_pass = _VectorWidthLibrary

    def define_pipelines(self):
        self.state.flags.noalias = True
        pms = super().define_pipelines()
        for pm in pms:
            names = [p for p, _ in pm.passes]
            if _NativeLowering in names:
                pm.passes.insert(names.index(_NativeLowering), (self._library_pass, "kernel vector width"))
                pm.finalize()
        return pms


class _SLPCompiler(_NoAliasCompiler):
    """:class:`_NoAliasCompiler` with the SLP vectoriser on (:func:`_with_slp`)."""

    _library_pass = _VectorWidthSLPLibrary


def kjit(fn):
    """A cached kernel function (noalias arrays, fused multiply-adds, the kernel's vector width)."""
    return njit(cache=True, error_model="numpy", fastmath={"contract"}, pipeline_class=_NoAliasCompiler)(fn)


def vjit(fn):
    """A cached kernel function, not inlined, whose module is optimised with the SLP vectoriser
    (:func:`_with_slp`): for straight-line vector code written as tuples."""
    return njit(cache=True, error_model="numpy", fastmath={"contract"}, pipeline_class=_SLPCompiler)(fn)


def ijit(fn):
    """An always-inlined helper."""
    return njit(forceinline=True, error_model="numpy", fastmath={"contract"})(fn)


def rjit(fn):
    """An inlined helper that stores into its array arguments: noalias as for ``kjit``."""
    return njit(forceinline=True, error_model="numpy", fastmath={"contract"}, pipeline_class=_NoAliasCompiler)(fn)


_COMPILED: dict = {}


def compiled(fn, primitives: dict):
    """The kernel's version of the elementwise function ``fn`` (:mod:`aero_env.elementwise`).

    The same code object, its globals overlaid with the kernel's scalar ``primitives`` and the
    compiled versions of the elementwise functions it calls, jitted as an inlined helper.
    Editing the documented function therefore edits the kernel (the cache stamp,
    :mod:`aero_env.kernels.cache`, notices the change).
    """
    key = (fn, id(primitives))
    got = _COMPILED.get(key)
    if got is not None:
        return got
    glb = dict(fn.__globals__)
    for name in fn.__code__.co_names:
        val = glb.get(name)
        if name in primitives:
            glb[name] = primitives[name]
        elif getattr(val, "__aero_elementwise__", False):
            glb[name] = compiled(val, primitives)
    clone = types.FunctionType(fn.__code__, glb, fn.__name__, fn.__defaults__, fn.__closure__)
    clone.__doc__ = fn.__doc__
    out = ijit(clone)
    _COMPILED[key] = out
    return out
