"""The numpy backend: the kernel contract with dense matrix products (no numba needed).

It evaluates the same documented functions as the numba kernel (lift residual and power of
:mod:`aero_env.airfoil`, reward terms of :mod:`aero_env.reward`, the observation of
:mod:`aero_env.observation`, the normals of :mod:`aero_env.rng`) on whole batches.  The two
backends agree to round-off (the kernel fuses multiply-adds and uses fdlibm's log, sin and
cos): ``tests/test_speed.py``.
"""

from __future__ import annotations

import numpy as np

from aero_env import observation as obs_mod
from aero_env.airfoil import LIFT_LINEAR, actuator_power_of, lift_residual_force_of
from aero_env.dynamics import OUTPUT_NAMES, STREAM_OUTPUT_NAMES
from aero_env.kernels.layout import (
    CONSTANTS,
    N_STREAM,
    A_SIGMA,
    I_MODEL,
    I_NKEY,
    I_SKEY,
    I_T,
    K_AMAX,
    K_CD0,
    K_HK,
    K_INERTIA,
    K_INVCDDEN,
    K_INVMU,
    K_KV,
    K_NSTD,
    K_SAT,
    K_STATIC,
    M_ABASE,
    M_LIFT,
    M_N,
    M_OBS_FULL,
    M_PROFILE,
    M_RECORD,
    M_SENSOR_NOISE,
    M_STBASE,
    M_STORE_Y,
    M_T,
    M_YBASE,
    RECORD_NONE,
    RECORD_WELCH,
    RECORDED,
    ST_LIFT,
    ST_PLIFT,
    ST_SAT,
    STREAMED,
    Y_AEFF,
    Y_PTD,
    Y_TD,
    Y_WAL,
    Layout,
)
from aero_env.reward import reward_terms, total_reward
from aero_env.rng import counter_normals_block, counter_normals_rows

N_CORNER_OUT = len(OUTPUT_NAMES)


def unpack_substeps(model, scales: np.ndarray, k: dict, lift: np.ndarray) -> dict:
    """The numpy step data of a sequential-scheme model (e.g. :class:`aero_env.semi_active.DamperModel`)."""
    sub = model.sub
    return {
        # (C-contiguous copies: einsum's summation order follows the memory layout, which pickling
        # would otherwise change)
        # ("Phi_v": the transition with the midpoint probe as one more column: one product per sub-step)
        "scheme": "substeps", "model": model, "Phi_v": np.ascontiguousarray(np.column_stack([sub.Ad.T, model.v_mid])),
        "Gam": sub.Bu.copy(), "L_T": np.ascontiguousarray(sub.noise_factor.T),
        "C_T": np.ascontiguousarray(sub.C_out.T), "M": model.substeps, "rank": sub.noise_factor.shape[1],
        "scales": np.asarray(scales, dtype=float), "k": np.array([k[name] for name in CONSTANTS], dtype=float),
        "lift": lift, "body_rows": [], "body_metric_rows": [], "passive_rows": None,
    }


def _per_corner(a: np.ndarray, corner_axis: int, C: int) -> np.ndarray:
    """``a`` with its corner axis first (a one-corner model's arrays have none: C = 1)."""
    a = np.asarray(a, dtype=float)
    return np.ascontiguousarray(np.moveaxis(a, corner_axis, 0) if C > 1 else a[None])


def unpack_model(m, scales: np.ndarray, k: dict, lift: np.ndarray, rank: int | None = None) -> dict:
    """The numpy step data of a collapsed-scheme model ``m`` of any size and any number of corners.

    ``m`` has the fields of :class:`aero_env.dynamics.DiscreteModel`; a model with C > 1 corners
    (e.g. :mod:`aero_env.full_car`) has the per-corner inputs ``Bu`` (S, C), ``G_res`` (M, S, C),
    ``E_mid`` (M, C, 5), ``E_power`` (M, C, 2, 5) (optional), ``D_u`` (P, C) and ``chain_states``
    (C, 4), the states of each corner's airfoil chain.  Corner c's arrays are ``u[...][c]``.  ``rank``
    pads the noise factor to the batch's noise rank (the normals drawn for every car).
    """
    L = m.noise_factor
    if rank is not None and L.shape[1] < rank:
        L = np.concatenate([L, np.zeros((L.shape[0], rank - L.shape[1]))], axis=1)
    C = len(m.chain_states)
    out = {
        "scheme": "collapsed", "C": C, "chain": np.asarray(m.chain_states, dtype=np.intp),
        # the products' right factors M (x @ M), held as the CSR matrix of M^T (:func:`_dot`)
        "Ad_T": _Right(m.Ad.T), "Bu_T": _Right(_per_corner(m.Bu, 1, C)),  # (C, S)
        "G_res": [_Right(g) for g in _per_corner(m.G_res, 2, C)],  # corner c: (M, S)
        "G_slope": _Right(getattr(m, "G_slope", np.zeros((m.G_res.shape[0], m.Ad.shape[0])))),
        "L_T": _Right(L.T),
        "E_mid_T": np.ascontiguousarray(np.swapaxes(_per_corner(m.E_mid, 1, C), 1, 2)),  # (C, 5, M)
        "C_T": _Right(m.C_out.T), "D_u": _Right(_per_corner(m.D_u, 1, C)),  # (C, P)
        "scales": np.asarray(scales, dtype=float), "k": np.array([k[name] for name in CONSTANTS], dtype=float),
        "lift": np.asarray(lift, dtype=float),
    }
    power = getattr(m, "E_power", None)
    out["E_power"] = None if power is None else _per_corner(power, 1, C)  # (C, M, 2, 5)
    out["body_rows"] = list(getattr(m, "body_sensor_rows", ()))  # the body's sensors (outputs)
    out["body_metric_rows"] = list(getattr(m, "body_metric_rows", ()))  # the body's recorded signals
    # each corner's twin weighted signals (the streaming sums); one corner: STREAM_OUTPUT_NAMES
    out["passive_rows"] = getattr(m, "passive_signal_rows", None)
    return out


def _chain_inputs(u, x: np.ndarray, command: np.ndarray, c: int) -> np.ndarray:
    """Corner c's [chain state, command] (N, 5)."""
    return np.concatenate([x[:, u["chain"][c]], command[:, c:c + 1]], axis=1)


class _Right:
    """The right factor M of the products x @ M (x: one row per car), as the CSR matrix of M^T.

    ``M^T @ x^T`` sums each entry over the row's non-zeros in their stored order, whatever the number
    of cars (scipy's ``csr_matvecs``), so a car's bits do not depend on the batch size (the vector env
    reproduces the single env; BLAS picks its order by the shapes), and the models' block sparsity
    (the full car's transition is 26 % full) is used.
    """

    def __init__(self, M: np.ndarray) -> None:
        import scipy.sparse

        self.shape = M.shape
        self.csr = scipy.sparse.csr_matrix(np.asarray(M, dtype=float).T)


def _dot(a: np.ndarray, b) -> np.ndarray:
    """a @ b with each row's sums in a fixed order whatever the number of rows (``b`` dense or :class:`_Right`)."""
    if isinstance(b, _Right):
        return (b.csr @ np.ascontiguousarray(a.T)).T
    return np.einsum("ns,st->nt", a, b)


def collapsed_advance(u, x: np.ndarray, command: np.ndarray, kind: int, noise=None, slope=None) -> np.ndarray:
    """The collapsed scheme's new states (N, S) of states ``x`` (N, S) under the held commands
    ``command`` (N, C) [rad]: transition, commands, each corner's lift residual held over each
    sub-step at its midpoint value (``airfoil.lift_residual_force_of``), the road noise
    ``noise`` (N, R) (times sigma) and the slope rates ``slope`` (N, M) of profile roads."""
    k = u["k"]
    # (einsum, not matmul: a car's bits do not depend on the batch size, so the vector env
    # reproduces the single env; BLAS picks its summation order by the matrix shapes)
    x_next = _dot(x, u["Ad_T"])
    x_next += _dot(command, u["Bu_T"])
    if kind != LIFT_LINEAR:
        for c in range(u["C"]):
            a_mid = _dot(_chain_inputs(u, x, command, c), u["E_mid_T"][c])
            x_next += _dot(lift_residual_force_of(a_mid, k[K_KV], kind, u["lift"]), u["G_res"][c])
    if noise is not None:
        x_next += _dot(noise, u["L_T"])
    if slope is not None:
        x_next += _dot(slope, u["G_slope"])
    return x_next


def collapsed_outputs(u, x: np.ndarray, command: np.ndarray) -> np.ndarray:
    """The linear outputs (N, P) of states ``x`` under the commands ``command`` (N, C)."""
    y = _dot(x, u["C_T"])
    y += _dot(command, u["D_u"])
    return y


def step_numpy(lay: Layout, unpacked: list, meta, F, ix, rec, slopes, obs):
    """The numpy implementation of the kernel contract (dense matrix products)."""
    n = int(meta[M_N])
    models = ix[I_MODEL, :n]
    groups = [np.arange(n)] if len(unpacked) == 1 else [np.flatnonzero(models == m) for m in np.unique(models)]
    for g in groups:
        u = unpacked[int(models[g[0]])] if len(unpacked) > 1 else unpacked[0]
        _step_group(lay, u, meta, F, ix, obs, rec, slopes, g)
    ab = int(meta[M_ABASE])
    yb = int(meta[M_YBASE])
    aux = lay.aux
    if not meta[M_STORE_Y]:
        return (float(F[ab + aux.rew, 0]), float(F[ab + aux.rew, 0]), 0.0, 0.0, 0.0, 0.0, int(ix[I_T, 0]))
    return (float(F[ab + aux.rew, 0]), float(F[ab + aux.troad, 0]), float(F[ab + aux.tcomf, 0]),
            float(F[ab + aux.teff, 0]), float(F[yb + Y_TD, 0]), float(F[ab + aux.cmd, 0]), int(ix[I_T, 0]))


def _advance(lay, u, meta, F, ix, slopes, g, x, command, kind):
    """The new states of the cars ``g`` under the commands (n, C): :func:`collapsed_advance` with
    their road noise (counter normals times sigma) or slope rates."""
    t = ix[I_T, g]
    noise = slope = None
    if lay.R > 0:
        noise = counter_normals_rows(ix[I_NKEY, g].view(np.uint64), t, lay.R)
        noise *= F[int(meta[M_ABASE]) + lay.aux.sigma, g][:, None]
    if meta[M_PROFILE]:
        slope = slopes[g, np.minimum(t, int(meta[M_T]) - 1)]
    return collapsed_advance(u, x, command, kind, noise, slope)


def _substep_normals(keys: np.ndarray, t: np.ndarray, r: int, m: int) -> np.ndarray:
    """Road normals of a step's ``m`` sub-steps (n, m, r): sub-step j of a car uses counter t m + j."""
    if t.size == 1 or (t[0] == t).all():
        return counter_normals_block(keys, int(t[0]) * m, r, m)
    out = np.empty((keys.size, m, r))
    for tv in np.unique(t):
        sel = t == tv
        out[sel] = counter_normals_block(keys[sel], int(tv) * m, r, m)
    return out


def _advance_substeps(u, meta, F, ix, g, x, a):
    """The sequential scheme: sub-step by sub-step, the model's state-dependent input
    (``model.held_input`` of the probe ``v_mid @ x``) held over each.  Returns the new states, the
    input's task signals and the action's held parameters."""
    model, M = u["model"], u["M"]
    ctrl = model.control(a)
    noise = _substep_normals(ix[I_NKEY, g].view(np.uint64), ix[I_T, g], u["rank"], M)
    noise *= F[int(meta[M_ABASE]) + A_SIGMA, g][:, None, None]
    # (einsum, not matmul: a car's bits do not depend on the batch size)
    noise_x = np.einsum("nmr,rs->nms", noise, u["L_T"])  # the noise responses of all sub-steps at once
    total = np.zeros(g.size)
    S = x.shape[1]
    for j in range(M):
        xv = np.einsum("ns,st->nt", x, u["Phi_v"])  # [transition of x | midpoint probe of x]
        probe = xv[:, S]
        f = model.held_input(probe, ctrl)
        total += model.substep_signal(probe, f, ctrl)
        x = (xv[:, :S] + f[:, None] * u["Gam"]) + noise_x[:, j]
    return x, model.step_signals(total, ctrl), ctrl


def substep_outputs(u, x: np.ndarray, ctrl) -> np.ndarray:
    """Outputs of a sequential-scheme model: the linear ones plus the input at the sampling instant."""
    y = np.einsum("ns,sp->np", x, u["C_T"])
    f = u["model"].input_now(x, ctrl)
    for row, mass in u["model"].force_outputs.items():
        y[:, row] += f / mass
    return y


def corner_block(y: np.ndarray, c: int, C: int) -> np.ndarray:
    """Corner c's outputs: the quarter car's ``dynamics.OUTPUT_NAMES`` in that order (a model with C
    corners lists them corner by corner, ``aero_env.full_car.plant.OUTPUT_NAMES``)."""
    return y if C == 1 else y[:, c * N_CORNER_OUT:(c + 1) * N_CORNER_OUT]


def observe_numpy(lay, u, meta, ix, y, x_next, a, kind, g):
    """The observation (``observation.build_observation`` per corner, then the body's sensors) of
    the cars ``g``; ``a`` the clipped actions (n, C)."""
    k = u["k"]
    C = lay.C
    noise = None
    if meta[M_SENSOR_NOISE]:
        noise = counter_normals_rows(ix[I_SKEY, g].view(np.uint64), ix[I_T, g], lay.D) * k[K_NSTD]
    if meta[M_OBS_FULL] and C > 1:  # the model's states (without the streaming extension), each action
        states = x_next[:, :lay.D - C]
        return obs_mod.body_observation(np.concatenate([states, a], axis=1), u["scales"], noise)
    if meta[M_OBS_FULL]:
        wa = obs_mod.wheel_accel_of(y[:, Y_WAL], lift_residual_force_of(y[:, Y_AEFF], k[K_KV], kind, u["lift"]),
                                    k[K_INVMU])
        return obs_mod.build_observation("full_state", y, x_next, wa, a[:, 0], u["scales"], noise)
    d = len(obs_mod.SENSOR_NAMES)
    parts = []
    for c in range(C):
        yc = corner_block(y, c, C)
        wa = obs_mod.wheel_accel_of(yc[:, Y_WAL], lift_residual_force_of(yc[:, Y_AEFF], k[K_KV], kind, u["lift"]),
                                    k[K_INVMU])
        cols = slice(c * d, (c + 1) * d)
        parts.append(obs_mod.build_observation("sensors", yc, None, wa, a[:, c], u["scales"][cols],
                                               None if noise is None else noise[:, cols]))
    rows = u["body_rows"]
    if rows:
        cols = slice(C * d, C * d + len(rows))
        parts.append(obs_mod.body_observation(y[:, rows], u["scales"][cols], None if noise is None else noise[:, cols]))
    return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=1)


def _reward(lay, u, meta, F, y, a, g):
    """The reward and its terms (``reward.reward_terms`` of each corner, their mean) into ``F``."""
    ab, aux, C = int(meta[M_ABASE]), lay.aux, lay.C
    params = u["reward"]
    terms: dict = {}
    for c in range(C):
        tc = reward_terms(corner_block(y, c, C), a[:, c], F[ab + aux.rhn + c, g], F[ab + aux.cn + c, g],
                          F[ab + aux.vn + c, g], params)
        for name, v in tc.items():
            terms[name] = v if name not in terms else terms[name] + v
    if C > 1:
        terms = {name: v / C for name, v in terms.items()}
    for name, row in (("road_holding", aux.troad), ("comfort", aux.tcomf), ("effort", aux.teff)):
        if name in terms:
            F[ab + row, g] = terms[name]
    F[ab + aux.rew, g] = total_reward(terms, params)


def step_power_rms(u, x, command, kind):
    """RMS of each corner's actuator power (``airfoil.actuator_power_of``) over the step's physics
    samples, the sub-step midpoints of the start-of-step chain states and the held commands
    ``command`` (N, C) [rad] (N, C)."""
    k = u["k"]
    out = np.empty(command.shape)
    for c in range(u["C"]):
        v = _chain_inputs(u, x, command, c)  # (N, 5)
        a_eff = _dot(v, u["E_mid_T"][c])  # (N, M) at the sub-step midpoints
        E_pw = u["E_power"][c]  # (M, 2, 5)
        rate = _dot(v, np.ascontiguousarray(E_pw[:, 0].T))
        accel = _dot(v, np.ascontiguousarray(E_pw[:, 1].T))
        p = actuator_power_of(a_eff, rate, accel, kind, u["lift"], k[K_INERTIA], k[K_HK], k[K_CD0], k[K_INVCDDEN])
        out[:, c] = np.sqrt(np.einsum("nm,nm->n", p, p) * (1.0 / p.shape[1]))
    return out


def _record(lay, u, meta, F, ix, rec, y, command, pw, g, extra):
    """The recorded signals (``RECORDED`` per corner, the body's, the actuator's extra ones) or their
    streaming sums (per corner ``N_STREAM`` rows, then the body's and the extra ones) of the cars ``g``."""
    C = lay.C
    if int(meta[M_RECORD]) == RECORD_WELCH:
        ti = np.minimum(ix[I_T, g], int(meta[M_T]) - 1)
        j = 0
        for c in range(C):
            signals = _corner_signals(u, y, command, pw, c, C)
            for name in RECORDED:
                rec[j, ti, g] = signals[name]
                j += 1
        for r in u["body_metric_rows"]:
            rec[j, ti, g] = y[:, r]
            j += 1
        for sig in extra.values():
            rec[j, ti, g] = sig
            j += 1
        return
    sb = int(meta[M_STBASE])
    for c in range(C):
        _stream_corner(u, F, y, command, pw, g, c, C, sb + c * N_STREAM)
    j = sb + C * N_STREAM
    for r in u["body_metric_rows"]:
        F[j, g] += y[:, r] * y[:, r]
        j += 1
    for sig in extra.values():  # the extra signals' sums (their means)
        F[j, g] += sig
        j += 1


def _corner_signals(u, y, command, pw, c, C) -> dict:
    """Corner c's task signals by name: its outputs (``STREAM_OUTPUT_NAMES``; a C-corner streaming
    model's twin signals from ``u["passive_rows"]``), its command and its actuator power."""
    yc = corner_block(y, c, C)
    signals = {**{n: yc[:, i] for i, n in enumerate(STREAM_OUTPUT_NAMES[:yc.shape[1]])},
               "alpha_command": command[:, c], "power": pw[:, c]}
    if C > 1 and u["passive_rows"] is not None:
        rh, cs = u["passive_rows"][c]
        signals["passive_road_holding_signal"], signals["passive_comfort_signal"] = y[:, rh], y[:, cs]
    return signals


def _stream_corner(u, F, y, command, pw, g, c, C, base):
    """Corner c's streaming sums (``STREAMED`` squared, saturation and lift-off counts) at ``F[base:]``."""
    k = u["k"]
    yc = corner_block(y, c, C)
    signals = _corner_signals(u, y, command, pw, c, C)
    for row, name in enumerate(STREAMED):
        sig = signals[name]
        F[base + row, g] += sig * sig
    F[base + ST_SAT, g] += np.abs(command[:, c]) >= k[K_SAT]
    F[base + ST_LIFT, g] += yc[:, Y_TD] >= k[K_STATIC]
    F[base + ST_PLIFT, g] += yc[:, Y_PTD] >= k[K_STATIC]


def _step_group(lay, u, meta, F, ix, obs, rec, slopes, g):
    """One step of the cars ``g`` (one model, C corners)."""
    S, P, C, aux = lay.S, lay.P, lay.C, lay.aux
    ab, yb = int(meta[M_ABASE]), int(meta[M_YBASE])
    kind = int(meta[M_LIFT])
    a = np.clip(F[ab + aux.act:ab + aux.act + C, g], -1.0, 1.0).T  # (n, C)
    if u["scheme"] == "substeps":  # (one corner)
        x_next, extra, ctrl = _advance_substeps(u, meta, F, ix, g, np.ascontiguousarray(F[:S, g].T), a[:, 0])
        command = np.zeros((g.size, 1))
        y = substep_outputs(u, x_next, ctrl)
    else:
        command = a * u["k"][K_AMAX]
        x_next = _advance(lay, u, meta, F, ix, slopes, g, F[:S, g].T, command, kind)
        extra = {}
        y = collapsed_outputs(u, x_next, command)
    record = int(meta[M_RECORD]) != RECORD_NONE
    pw = step_power_rms(u, F[:S, g].T, command, kind) if record and not extra else np.zeros((g.size, C))
    F[:S, g] = x_next.T
    if meta[M_STORE_Y]:
        F[yb:yb + P, g] = y.T
        F[ab + aux.cmd:ab + aux.cmd + C, g] = command.T
    obs[g] = observe_numpy(lay, u, meta, ix, y, x_next, a, kind, g)
    _reward(lay, u, meta, F, y, a, g)
    if record:
        _record(lay, u, meta, F, ix, rec, y, command, pw, g, extra)
    ix[I_T, g] += 1
