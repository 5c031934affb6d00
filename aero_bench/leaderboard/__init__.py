"""The leaderboard: every policy on one fixed, versioned suite, with honest statistics.

``aero-bench leaderboard [--suite FILE|v1|v2] [--policy NAME_OR_PATH ...] [--out DIR] [--quick]
[--trust-pickle] [--only] [--no-cache] [--no-shipped] [--ray [--address ADDR]]`` (see ``docs/leaderboard.md``;
``--ray``: the evaluations as Ray tasks, :mod:`aero_bench.scale.shards`, ``docs/scale.md``).

One module per step:

===================  ==========================================================================
:mod:`.suite`        the suite's schema, validation, content hash and registry (:func:`load_suite`)
:mod:`.paper`        the paper's Tables II-VII and the layouts' labels
:mod:`.entries`      which policies run and how they are identified (:func:`resolve_policies`)
:mod:`.fingerprint`  the code fingerprint of the number-producing files (:func:`code_fingerprint`)
:mod:`.cache`        per-(policy, condition) records on disk
:mod:`.runner`       the evaluations (:func:`run_suite`)
:mod:`.aggregate`    scores and bootstrap intervals (:func:`aggregate`)
:mod:`.markdown`     the Markdown report
:mod:`.figures`      the PNG figures (matplotlib, imported when drawing)
:mod:`.report`       the output files and their provenance
:mod:`.pipeline`     the whole run (:func:`run_leaderboard`)
:mod:`.command`      the subcommand's options
===================  ==========================================================================

Cache rule
----------
One JSON per (policy id, condition key) under ``OUT/cache/<policy id>/``, holding per-seed
records.  The *policy id* is the policy name + the fingerprint of the code and packages that
produce the numbers (:func:`code_fingerprint`: sha256 of the simulator and baseline sources and
data, ``agents/weights_only.py`` and the versions of aero-env, numpy, scipy, gymnasium, torch,
...) + for file agents the sha256 of the agent files.  The *condition key* is the condition id +
a hash of the complete environment keywords (condition, rate, duration, metric convention,
observation set, and the vehicle: ``vehicle="full_car"`` for ``AeroFullCar-v0``); every record
also claims its ``env_id``.  A record is reused only when all three match; changing any source file of
the environment or the baselines, a package version, an agent file or a condition recomputes
it; editing reporting code (this package, ``aero_env/stats.py``, ``render.py``,
``provenance.py``) or the suite's version / description does not.  Seeds missing from a cache
file are computed in one batch and merged.  Every record is verified when read (:mod:`.cache`:
keys, finite numbers, the seed / condition / policy / environment it claims, its content hash);
a condition with a failing record is recomputed whole and the output notes which and why.
``--no-cache`` ignores (and overwrites) the cache.
"""

from aero_bench.leaderboard.aggregate import aggregate
from aero_bench.leaderboard.entries import Entry, resolve_policies
from aero_bench.leaderboard.fingerprint import code_fingerprint
from aero_bench.leaderboard.pipeline import DEFAULT_OUT, DEFAULT_OUT_QUICK, run_leaderboard
from aero_bench.leaderboard.runner import RunStats, run_suite
from aero_bench.leaderboard.suite import (
    DEFAULT_SUITE,
    SUITE_HASHES,
    Suite,
    SuiteError,
    Vehicle,
    builtin_suites,
    load_suite,
    validate_suite,
)

__all__ = [
    "DEFAULT_OUT", "DEFAULT_OUT_QUICK", "DEFAULT_SUITE", "SUITE_HASHES", "Entry", "RunStats", "Suite", "SuiteError",
    "Vehicle", "aggregate", "builtin_suites", "code_fingerprint", "load_suite", "resolve_policies", "run_leaderboard",
    "run_suite", "validate_suite",
]
