"""Road-seed ranges: training, model selection and the leaderboard never share a road.

A road seed ``s`` is what ``env.reset(seed=s)`` receives; the road, the car's initial state and
the sensor noise of that episode come from the generator it seeds.  Later episodes of a training
environment are drawn from the same generator without re-seeding, so every road a training run
sees descends from the few seeds of :data:`TRAIN_SEEDS` it was started with.

=================  ======================  ================================================
range              used by                 how
=================  ======================  ================================================
``0 .. 999``       training                ``aero-bench train --seed s``: env i of the
                                           ``n_envs`` training envs is seeded with ``s + i``
                                           (stable-baselines3's convention), so
                                           ``s + n_envs <= 1000`` is required
``1000 .. 9999``   development             ``aero-bench evaluate`` defaults (first seed 1000):
                                           ad-hoc comparisons, plots
``10_000 ..``      model selection         periodic evaluation during training (the best
 ``999_999``                               model is the one with the lowest mean J_RH on
                                           ``EVAL_FIRST_SEED ..`` + ``n_eval_episodes``)
``1_000_000 ..``   leaderboard / reports   final numbers: never seen in training or selection
=================  ======================  ================================================
"""

from __future__ import annotations

TRAIN_SEEDS = range(0, 1_000)
DEV_SEEDS = range(1_000, 10_000)
EVAL_SEEDS = range(10_000, 1_000_000)
LEADERBOARD_FIRST_SEED = 1_000_000
EVAL_FIRST_SEED = EVAL_SEEDS.start

SEED_RANGES = {
    "train": [TRAIN_SEEDS.start, TRAIN_SEEDS.stop - 1],
    "dev": [DEV_SEEDS.start, DEV_SEEDS.stop - 1],
    "eval": [EVAL_SEEDS.start, EVAL_SEEDS.stop - 1],
    "leaderboard": [LEADERBOARD_FIRST_SEED, None],
}


def check_train_seed(seed: int, n_envs: int) -> None:
    """A ValueError unless training envs ``seed .. seed + n_envs - 1`` all lie in TRAIN_SEEDS."""
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise TypeError(f"seed must be an integer, got {seed!r}")
    if seed < TRAIN_SEEDS.start or seed + n_envs > TRAIN_SEEDS.stop:
        raise ValueError(
            f"seed {seed} with n_envs={n_envs} seeds training roads {seed}..{seed + n_envs - 1}; training road "
            f"seeds must lie in {TRAIN_SEEDS.start}..{TRAIN_SEEDS.stop - 1} (see agents/seeds.py), so "
            f"0 <= seed <= {TRAIN_SEEDS.stop - n_envs}"
        )


def eval_seeds(n_episodes: int) -> list[int]:
    """The held-out road seeds of periodic evaluation: the first ``n_episodes`` of EVAL_SEEDS."""
    if n_episodes < 1 or n_episodes > len(EVAL_SEEDS):
        raise ValueError(f"n_eval_episodes must be in 1..{len(EVAL_SEEDS)}, got {n_episodes}")
    return list(range(EVAL_FIRST_SEED, EVAL_FIRST_SEED + n_episodes))
