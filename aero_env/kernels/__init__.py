"""The whole control step of N cars in one call: a numba kernel and a pure-numpy fallback.

Both backends implement one contract on preallocated arrays (built by
:class:`aero_env.core.QuarterCarBatch`):

``mtab`` (n_models, K) float64
    One packed row per distinct discrete model (:func:`~aero_env.kernels.layout.pack_model`):
    the transition matrix (dense, stride ``NS``), held-input response, outputs, observation
    scales and scalar constants at fixed offsets (``O_*``), then the residual-lift and slope
    responses, the midpoint map of alpha_eff, the noise factor and the packed lift curve
    (offsets in ``meta``).
``meta`` (k,) int64
    Sizes and switches (``M_*``).
``F`` (NF, Npad) float64, structure of arrays (one column per car; rows padded so that their
    stride is not a power of two, :func:`padded_columns`)
    rows ``[0, S)`` the state (S = 21, or 29 with the streaming-metric filters), ``[S, S + P)``
    the outputs of the last step (``dynamics.STREAM_OUTPUT_NAMES`` order; only when
    ``meta[M_STORE_Y]``), then the per-car rows ``A_*`` (action in, command, road sigma, reward
    normalisers, reward and its terms) and the streaming-metric sums ``ST_*``.
``I`` (4, Npad) int64
    step counter, road-noise key, sensor-noise key (uint64 bit patterns), model row.
``obs`` (N, D) float32 (fresh for each step), ``rec`` (8, T, N) float64 (Welch records,
time-major so that a step writes one contiguous row per signal), ``slopes`` (N, T, M)
(profile roads).

One step: clip the action, draw the road noise (counter-based normals: the same functions of
key and counter as :func:`aero_env.rng.counter_normals`), advance the state over the
structural non-zeros of the transition matrix (the block pattern of
:func:`aero_env.dynamics.build_discrete_model`, fixed at compile time and checked against
every packed model), add the lift residual evaluated at the sub-step midpoints and the noise,
form the outputs, the observation, the reward, the records and the streaming sums, and count
the step.

The numba kernel works on chunks of ``CHUNK`` cars with a scratch array of fixed layout;
every inner loop runs over the chunk's cars with a body of fixed structure, which LLVM turns
into SIMD code (hence the branch-free, vectorisable ``log``, ``sin`` and ``cos`` of
:mod:`~aero_env.kernels.fmath`: fdlibm's polynomials, within an ulp or two of libm / numpy, and
reciprocals instead of divisions by constants).  All array arguments are declared ``noalias`` (they never overlap;
helpers get disjoint row views of the scratch), without which LLVM would not vectorise, and the
kernels ask for 512-bit vectors (:data:`VECTOR_BITS`; AVX-512 where the CPU has it).  The
arrays are cache-line aligned (``core.aligned_zeros``: no vector load straddles two lines).
For the default configuration (5 sub-steps, noise rank 4) the transition, the held command,
the residual lift and the noise are one vector loop per state row (:func:`_fused_update`: a
row's coefficients stay in registers).  Multiply-adds are fused (numba's
``fastmath={"contract"}`` only: no reassociation), and every car goes through the same
sequence of operations whatever N and its place in the batch, vector lane or scalar
remainder: a batch of N cars reproduces N single environments bit for bit.
``step_parallel`` spreads blocks of chunks over numba's threads (:func:`select_threads`; same
results).  Cars whose models differ (speed / area randomisation, per-car conditions) are
processed in runs of equal model.

The numpy backend does the same with dense matrix products; the two agree to round-off
(``tests/test_speed.py``).  Both evaluate the documented elementwise functions (lift
residual, actuator power, reward terms, observation, noise): numpy on arrays, the kernel the
same code compiled (:func:`aero_env.kernels.jit.compiled`).

Modules: :mod:`~aero_env.kernels.layout` (data layout and packing),
:mod:`~aero_env.kernels.backend` (backend and thread choice), :mod:`~aero_env.kernels.jit`
(compiler plumbing), :mod:`~aero_env.kernels.fmath` (scalar math),
:mod:`~aero_env.kernels.numba_step` (the kernel), :mod:`~aero_env.kernels.sparsity` and
:mod:`~aero_env.kernels.sparse_step` (the block-sparse kernel generated from a model's sparsity: models the
fixed structure does not fit, e.g. the full car), :mod:`~aero_env.kernels.numpy_step` (the
numpy backend), :mod:`~aero_env.kernels.epilogue` (the vector env's step prologue and
epilogue), :mod:`~aero_env.kernels.cache` (the cache stamp), :mod:`~aero_env.kernels.warmup`.

Backend selection (explicit): :func:`select_backend` takes ``"numba"``, ``"numpy"`` or
``"auto"`` (default: the environment variable ``AERO_ENV_BACKEND``, else ``"auto"``, which is
numba when it imports and numpy otherwise; ``AERO_ENV_NO_NUMBA=1`` hides numba).
``QuarterCarBatch(..., backend=...)`` and the environments' ``backend=`` keyword override it
per instance.

Compilation: the first step on a machine compiles the kernels (about 60 s; ``cache=True``
stores them in ``aero_env/kernels/__pycache__``, or numba's cache directory, stamped with the
sources they are built from: :mod:`~aero_env.kernels.cache`), later processes load them in
about 1 s.  ``python -m aero_env.kernels`` compiles them ahead of time.
"""

from __future__ import annotations

from aero_env.kernels import layout
from aero_env.kernels.backend import (
    BACKENDS,
    HAVE_NUMBA,
    PARALLEL_MIN_CARS,
    AdaptiveStep,
    numba,
    select_backend,
    select_threads,
    threaded,
)

if HAVE_NUMBA:
    from aero_env.kernels import cache

    cache.install()  # before any cached kernel function is defined

from aero_env.kernels.epilogue import finish_step, load_actions, load_corner_actions  # noqa: E402
from aero_env.kernels.numpy_step import (  # noqa: E402
    step_numpy,
    substep_outputs,
    collapsed_advance,
    collapsed_outputs,
    step_power_rms,
    observe_numpy,
    unpack_model,
    unpack_substeps,
)
from aero_env.kernels.warmup import ensure_compiled, warm_up  # noqa: E402

if HAVE_NUMBA:
    from aero_env.kernels.numba_step import normals_kernel, step_parallel, step_serial  # noqa: F401

__all__ = [
    "BACKENDS", "HAVE_NUMBA", "PARALLEL_MIN_CARS", "AdaptiveStep", "ensure_compiled", "finish_step", "layout",
    "load_actions", "load_corner_actions",
    "numba", "select_backend", "select_threads", "step_numpy", "substep_outputs", "threaded",
    "unpack_model", "collapsed_advance", "collapsed_outputs", "step_power_rms",
    "observe_numpy",
    "unpack_substeps", "warm_up",
]
