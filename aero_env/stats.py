"""Interval estimates for the leaderboard: percentile bootstrap, IQM, stratified bootstrap.

Follows rliable (Agarwal et al., "Deep RL at the edge of the statistical precipice", 2021),
implemented with numpy only:

* :func:`iqm` — the interquartile mean: the mean of the middle 50 % of the pooled scores
  (``scipy.stats.trim_mean(x, 0.25, axis=None)``; rliable's ``metrics.aggregate_iqm``).
* :func:`stratified_bootstrap` — resample the runs (here: road seeds) *with replacement within
  each task* (here: suite condition), independently per task, and recompute the statistic on
  every resample; 95 % percentile interval (rliable's ``StratifiedBootstrap`` default).
  Several arrays passed together are resampled with the *same* indices (paired): every policy
  drives the same roads, so a ratio such as the normalised score is resampled road by road.
* :func:`bootstrap_ci` — the plain (one-stratum) percentile bootstrap of a sample.
* :func:`t_halfwidth` — the half-width of Student's t interval of a mean (``aero-bench evaluate``:
  with 2-5 seeds z = 1.96 is far too narrow, t has n - 1 degrees of freedom).

Arrays of scores are shaped ``(n_tasks, n_runs)`` = ``(n_conditions, n_seeds)``.
The resampling generator is seeded (``seed``), so every interval is reproducible.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

DEFAULT_N_BOOT = 2000
DEFAULT_CI = 0.95


def iqm(x: np.ndarray, axis: int | tuple[int, ...] | None = None) -> np.ndarray | float:
    """Interquartile mean: the 25 %-trimmed mean (``scipy.stats.trim_mean(x, 0.25)``).

    With ``axis=None`` the scores are pooled.  ``int(0.25 n)`` values are cut from each end of
    the sorted sample, as scipy (and therefore rliable) does.
    """
    a = np.asarray(x, dtype=float)
    if axis is None:
        a = a.reshape(-1)
        axis = 0
    elif isinstance(axis, tuple):
        keep = [d for d in range(a.ndim) if d not in [ax % a.ndim for ax in axis]]
        a = np.transpose(a, keep + [ax % a.ndim for ax in axis])
        a = a.reshape(a.shape[: len(keep)] + (-1,))
        axis = a.ndim - 1
    n = a.shape[axis]
    if n == 0:
        raise ValueError("iqm of an empty sample")
    cut = int(0.25 * n)
    s = np.sort(a, axis=axis)
    sl = [slice(None)] * s.ndim
    sl[axis] = slice(cut, n - cut)
    out = s[tuple(sl)].mean(axis=axis)
    return float(out) if np.ndim(out) == 0 else out


def _percentile_interval(samples: np.ndarray, ci: float) -> tuple[float, float]:
    alpha = (1.0 - ci) / 2.0
    lo, hi = np.percentile(samples, [100 * alpha, 100 * (1 - alpha)])
    return float(lo), float(hi)


def bootstrap_ci(
    x: Sequence[float] | np.ndarray,
    statistic: Callable[[np.ndarray], np.ndarray] | str = "mean",
    n_boot: int = DEFAULT_N_BOOT,
    ci: float = DEFAULT_CI,
    seed: int = 0,
) -> dict[str, float]:
    """Percentile bootstrap interval of ``statistic`` of a 1-d sample.

    ``statistic`` is ``"mean"``, ``"iqm"`` or a function of an ``(n_boot, n)`` array that
    returns ``(n_boot,)``.  Returns ``{"point", "lo", "hi", "n"}``; with one value the
    interval is degenerate (lo = hi = point).
    """
    a = np.asarray(x, dtype=float).reshape(1, -1)
    return stratified_bootstrap([a], _one_array(statistic), n_boot=n_boot, ci=ci, seed=seed)


def _one_array(statistic: Callable | str) -> Callable:
    if statistic == "mean":
        return lambda a: a.mean(axis=(-2, -1))
    if statistic == "iqm":
        return lambda a: iqm(a, axis=(-2, -1))
    if callable(statistic):
        return lambda a: statistic(a.reshape(a.shape[:-2] + (-1,)))
    raise ValueError(f"statistic must be 'mean', 'iqm' or a function, got {statistic!r}")


def stratified_bootstrap(
    arrays: Sequence[np.ndarray],
    statistic: Callable[..., np.ndarray],
    n_boot: int = DEFAULT_N_BOOT,
    ci: float = DEFAULT_CI,
    seed: int = 0,
) -> dict[str, float]:
    """Stratified (per-task) paired percentile bootstrap of ``statistic(*arrays)``.

    Parameters
    ----------
    arrays : sequence of arrays, each ``(n_tasks, n_runs)``
        Scores; all arrays must share the shape and are resampled with the same indices.
    statistic : function
        Maps the arrays, each with a leading bootstrap axis ``(B, n_tasks, n_runs)``, to a
        ``(B,)`` array.  It is also called on the original data (B = 1) for the point value.
    n_boot, ci, seed
        Number of resamples, interval level, seed of the resampling generator.

    Returns
    -------
    dict
        ``point`` (statistic of the data), ``lo``, ``hi`` (percentile interval), ``n`` (runs
        per task), ``n_tasks``.
    """
    arrs = [np.asarray(a, dtype=float) for a in arrays]
    if not arrs:
        raise ValueError("stratified_bootstrap needs at least one array")
    shape = arrs[0].shape
    if len(shape) != 2 or shape[0] < 1 or shape[1] < 1:
        raise ValueError(f"arrays must be (n_tasks, n_runs) with n >= 1, got shape {shape}")
    if any(a.shape != shape for a in arrs):
        raise ValueError(f"all arrays must share the shape {shape}, got {[a.shape for a in arrs]}")
    point = float(np.asarray(statistic(*[a[None] for a in arrs])).reshape(-1)[0])
    n_tasks, n_runs = shape
    if n_runs == 1:
        return {"point": point, "lo": point, "hi": point, "n": 1, "n_tasks": n_tasks}
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n_runs, size=(n_boot, n_tasks, n_runs))
    res = [np.take_along_axis(np.broadcast_to(a[None], (n_boot, n_tasks, n_runs)), idx, axis=2) for a in arrs]
    samples = np.asarray(statistic(*res), dtype=float).reshape(n_boot)
    lo, hi = _percentile_interval(samples, ci)
    return {"point": point, "lo": lo, "hi": hi, "n": n_runs, "n_tasks": n_tasks}


def format_interval(est: dict[str, float] | None, fmt: str = "{:+.2f}") -> str:
    """``point [lo, hi]`` for a table cell (``n/a`` when absent or not finite)."""
    if not est or not np.isfinite(est.get("point", np.nan)):
        return "n/a"
    p = _fmt(fmt, est["point"])
    if est.get("n", 1) <= 1 or not (np.isfinite(est["lo"]) and np.isfinite(est["hi"])):
        return p
    return f"{p} [{_fmt(fmt, est['lo'])}, {_fmt(fmt, est['hi'])}]"


def _fmt(fmt: str, v: float) -> str:
    """``fmt.format(v)`` without a spurious "-0.00" for round-off around zero."""
    s = fmt.format(v)
    return fmt.format(0.0) if s.lstrip("+-").strip("0.") == "" else s


def t_halfwidth(x: Sequence[float] | np.ndarray, ci: float = DEFAULT_CI) -> float:
    """Half-width of the ``ci`` Student-t interval of the mean of ``x``: ``t_{n-1} s / sqrt(n)``.

    NaN values are dropped; with fewer than two values the result is NaN (no interval).
    """
    from scipy.stats import t as student_t

    a = np.asarray(x, dtype=float).reshape(-1)
    a = a[np.isfinite(a)]
    if a.size < 2:
        return float("nan")
    q = float(student_t.ppf(0.5 + ci / 2.0, df=a.size - 1))
    return float(q * a.std(ddof=1) / np.sqrt(a.size))
