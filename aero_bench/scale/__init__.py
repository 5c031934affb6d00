"""Beyond one machine (issue 15): hyperparameter sweeps on Ray Tune and the leaderboard as Ray tasks.

Ray is optional (the ``scale`` extra, pinned in ``constraints.txt``); without it ``aero-bench sweep``
and ``aero-bench leaderboard --ray`` say how to install it.  ``docs/scale.md`` is the how-to.

=================  ==========================================================================
:mod:`.cluster`    the optional import and the session: a local instance or a cluster by address
:mod:`.shards`     ``leaderboard --ray``: the (policy, condition) evaluations as Ray tasks
:mod:`.space`      sweep files: the search space, the configurations, the trials
:mod:`.trial`      one trial on a worker: an ``aero-bench train`` run directory
:mod:`.results`    the table of configurations and the best configuration
:mod:`.sweep`      ``aero-bench sweep``: plan, run on Ray Tune, resume
=================  ==========================================================================
"""
