"""The paper's analysis figures and the baselines' results page: ``aero-bench figures``.

One command writes the PNG files into ``docs/figures/`` and regenerates ``docs/baselines.md``
with the numbers beside them:

- ``fig2_bode_G1_G2.png``: Bode diagrams of G1 and G2 (eq. 2; Table I's rho, and the printed
  transfer functions, which use rho = 1.2, dashed).
- ``fig6_H1_open_closed.png``, ``fig7_H2_open_closed.png``: |H1OL| vs |H1CL| (eq. 15) and
  |H2OL| vs |H2CL| (eq. 16) for each H-infinity design (continuous loops, no saturation).
- ``fig_hinf_sensitivity.png``: |S| of each design against its bound gamma / |W1|, and |R|.
- ``fig4_comfort_road_holding.png``: the (J_C, J_RH) plane at the nominal condition from
  time-domain simulation: passive-damper curve, sky-hook and ground-hook (on-off points and
  continuous-gain curves), the aero controllers.
- ``fig_control_rate.png``: road-holding improvement of ``hinf-wheelhop`` (re-discretised),
  ``lqg`` and ``lqr`` (re-designed) at 100, 200, 500 and 1000 Hz.
- the effort-weight sweep of ``lqr`` / ``lqg`` (table only).
- the full car (``AeroFullCar-v0``): ``lqg`` designed on the coupled model against the quarter
  car's ``lqg`` and ``hinf-wheelhop`` per corner (table only; road seeds 1000..1009).

Every time-domain number is :func:`aero_env.evaluation.evaluate_policy` on road seeds
``first_seed .. first_seed + seeds - 1`` (default 1000..1004, 60 s: the defaults of
``aero-bench evaluate``), H2 reading of the indexes.
"""

from __future__ import annotations

import argparse
import datetime
import math
import sys
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

DOCS_DIR = Path("docs")  # relative to the working directory: run from the repository root to refresh its docs

DAMPER_SWEEP = (500.0, 750.0, 1000.0, 1500.0, 2000.0, 2500.0, 3000.0, 4000.0, 5000.0, 6000.0)
HOOK_GAINS = (2000.0, 4000.0, 8000.0, 16000.0, 32000.0)
RATES = (100.0, 200.0, 500.0, 1000.0)
LQ_SWEEP = (0.003, 0.01, 0.02, 0.03, 0.05, 0.1, 0.3)
FULL_CAR_SEEDS = 10  # the full car's table: road seeds first_seed .. first_seed + 9 (as docs/full_car.md)
CORNERS = ("fl", "fr", "rl", "rr")
NOMINAL_POLICIES = ("passive", "random", "hinf-paper", "hinf-wheelhop", "hinf-comfort", "lqr", "lqg",
                    "damper-passive", "sky-hook", "ground-hook")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _resp(sys_, f):
    return np.asarray(sys_(2j * math.pi * np.asarray(f))).reshape(-1)


# ---------------------------------------------------------------------------------------
# frequency-domain figures


def fig_bode(path: Path) -> None:
    from aero_env.linear_model import paper_transfer_functions, printed_paper_transfer_functions
    from aero_env.params import AirfoilParams, QuarterCarParams

    plt = _plt()
    f = np.logspace(-1, 2, 800)
    mine = paper_transfer_functions(QuarterCarParams(), AirfoilParams(), 200 / 3.6)
    printed = printed_paper_transfer_functions()
    fig, ax = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for j, name in enumerate(("G1", "G2")):
        r, p = _resp(mine[name], f), _resp(printed[name], f)
        ax[0, j].loglog(f, np.abs(r), label=f"{name}, rho = 1.275 (Table I)")
        ax[0, j].loglog(f, np.abs(p), "--", label=f"{name} printed (rho = 1.2)")
        ax[1, j].semilogx(f, np.degrees(np.unwrap(np.angle(r))), label="model")
        ax[1, j].semilogx(f, np.degrees(np.unwrap(np.angle(p))), "--", label="printed")
        ax[0, j].set_title(f"{name}: {'z_def' if name == 'G1' else 'z_ddot'} / C_lift")
        ax[0, j].set_ylabel("magnitude [m]" if name == "G1" else "magnitude [m/s^2]")
        ax[1, j].set_ylabel("phase [deg]")
        ax[1, j].set_xlabel("frequency [Hz]")
        ax[0, j].legend(fontsize=8)
        for a in ax[:, j]:
            a.grid(True, which="both", alpha=0.3)
    fig.suptitle("Fig. 2: G1 and G2 (200 km/h, S = 0.1 m^2)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_hinf(path6: Path, path7: Path, path_s: Path, controllers: dict[str, dict]) -> None:
    from baselines.hinf import DESIGNS, _tf_response, closed_loop_responses

    plt = _plt()
    f = np.logspace(-1, 2, 1500)
    resp = {n: closed_loop_responses(K, f) for n, K in controllers.items()}
    first = next(iter(resp.values()))
    for path, key, title, ylab in (
        (path6, "H1", "Fig. 6: disturbance rejection z_def / z_r", "|z_def / z_r|"),
        (path7, "H2", "Fig. 7: interaction z_ddot / z_r_ddot", "|z_ddot / z_r_ddot|"),
    ):
        fig, ax = plt.subplots(figsize=(7, 4.5))
        ax.loglog(f, np.abs(first[key + "OL"]), "k", lw=2, label=f"{key}OL (open loop)")
        for n, d in resp.items():
            ax.loglog(f, np.abs(d[key + "CL"]), label=f"{key}CL, {n}")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel(ylab)
        ax.set_title(title + " (continuous loop, no saturation)")
        ax.axvspan(20, 100, color="0.9", zorder=0)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for n, d in resp.items():
        K = controllers[n]
        w1 = _tf_response(DESIGNS[n].w1(K["params"]), f)
        (line,) = ax[0].loglog(f, np.abs(d["S"]), label=f"|S|, {n}")
        ax[0].loglog(f, K["gamma"] / np.abs(w1), "--", color=line.get_color(), label=f"gamma / |W1|, {n}")
        ax[1].loglog(f, np.abs(d["R"]) * math.radians(1.0) ** -1 * 1e-3, label=n)
    ax[0].set_ylim(0.3, 5)
    ax[0].set_xlabel("frequency [Hz]")
    ax[0].set_title("sensitivity S = 1 / (1 + G1 A R) and its bound")
    ax[0].legend(fontsize=7)
    ax[1].set_xlabel("frequency [Hz]")
    ax[1].set_ylabel("|R| [deg per mm of z_def]")
    ax[1].set_title("controller gain")
    ax[1].legend(fontsize=8)
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path_s, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------
# time-domain evaluations


def evaluate(name: str, seeds: list[int], env_kwargs: dict[str, Any], **policy_kwargs) -> dict[str, float]:
    from aero_env.evaluation import evaluate_policy, summarize
    from baselines.policies import make_policy, policy_kwargs_for

    kw = dict(policy_kwargs_for(name, env_kwargs.get("control_hz")))
    kw.update(policy_kwargs)
    pol = make_policy(name, **kw)
    return summarize(evaluate_policy(pol, seeds, env_kwargs, policy_name=name))


def full_car_records(seeds: list[int], duration_s: float) -> dict[str, list[dict[str, Any]]]:
    """Episode records of the full car's table: ``lqg`` there (the full-car design), the quarter car's
    ``lqg`` and ``hinf-wheelhop`` per corner, the full-car design with the body IMU, the preview LQG, the
    full-information bound, ``hinf-comfort`` there (``hinf-comfort-fullcar``) and the clairvoyant ceiling."""
    from aero_env.evaluation import evaluate_policy
    from aero_env.policy import PerCorner

    from baselines.lqg_full_car import FullCarLQGPolicy
    from baselines.policies import make_policy

    kw = {"duration_s": duration_s}
    # (the names as the application resolves them on AeroFullCar-v0: aero_bench.registry.for_env)
    pols = {"lqg": make_policy("lqg-fullcar"),
            "lqg-per-corner": make_policy("lqg-per-corner"),
            "hinf-wheelhop": PerCorner(make_policy("hinf-wheelhop")),
            "lqg-fullcar, body_imu=True": FullCarLQGPolicy(body_imu=True),
            "lqg-preview": make_policy("lqg-preview"),
            PREVIEW_BOUND: make_policy("lqr-fullcar"),
            "hinf-comfort (hinf-comfort-fullcar)": make_policy("hinf-comfort-fullcar"),
            CEILING: make_policy("clairvoyant-fullcar")}
    return {n: evaluate_policy(p, seeds, kw, policy_name=n) for n, p in pols.items()}


def hinf_comfort_gain_full_car() -> float:
    """:data:`baselines.hinf.COMFORT_GAIN_FULL_CAR` (imported on use, as every baseline here)."""
    from baselines.hinf import COMFORT_GAIN_FULL_CAR

    return COMFORT_GAIN_FULL_CAR


#: The full-information bound's row of the full car's table (``lqr-fullcar``).
PREVIEW_BOUND = "lqr-fullcar (full information, not realisable)"
#: The non-causal ceiling's row (``clairvoyant`` on the full car, ``docs/references.md``).
CEILING = "clairvoyant (clairvoyant-fullcar, not realisable)"


def full_car_summary(records: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """Per-corner means and 95 % Student-t half-widths of :func:`full_car_records`, and the paired
    difference of each corner's road holding between the first two policies."""
    from aero_env.stats import t_halfwidth

    def mci(x) -> tuple[float, float]:
        x = np.asarray(x, dtype=float)
        return float(x.mean()), t_halfwidth(x)

    out: dict[str, Any] = {"policies": {}, "seeds": [r["seed"] for r in next(iter(records.values()))]}
    for n, recs in records.items():
        row = {f"{c}_{k}": mci([r[f"{c}_{k}_improvement_pct"] for r in recs])
               for c in CORNERS for k in ("road_holding", "comfort")}
        row["mean_reward"] = mci([r["mean_reward"] for r in recs])
        row["sat"] = mci([r["alpha_saturation_fraction"] for r in recs])
        out["policies"][n] = row
    a, b = list(records)[:2]
    out["paired"] = (a, b, {c: mci([x[f"{c}_road_holding_improvement_pct"] - y[f"{c}_road_holding_improvement_pct"]
                                    for x, y in zip(records[a], records[b], strict=True)]) for c in CORNERS})
    out["vs_lqg"] = {n: {c: mci([x[f"{c}_road_holding_improvement_pct"] - y[f"{c}_road_holding_improvement_pct"]
                                 for x, y in zip(records[n], records["lqg"], strict=True)]) for c in CORNERS}
                     for n in ("lqg-preview", PREVIEW_BOUND) if n in records and "lqg" in records}
    return out


def full_car_section(fc: dict[str, Any], duration_s: float) -> list[str]:
    """The full car's section of ``docs/baselines.md``."""
    from baselines import lqg

    sd = fc["seeds"]
    L = ["## Full car (`AeroFullCar-v0`): `lqg` designed on the coupled model", ""]
    L.append(
        "On `AeroFullCar-v0` the name `lqg` is the LQG designed on the full car (`lqg-fullcar`, "
        "`baselines/lqg_full_car.py`; `aero_bench.registry.for_env` routes it, "
        "`baselines.policies.FULL_CAR_DESIGNS`); the quarter car's `lqg` at every corner on its own tyre "
        "deflection is `lqg-per-corner`; every other quarter-car name (`hinf-wheelhop` ...) runs per corner "
        "(`aero_env.policy.PerCorner`). Design: the environment's own exact discrete model "
        "(`build_full_car_discrete_model`) on 66 states at 200 km/h (car 14; road 20: both tracks' coherent mix "
        "and the rear wheels' Pade delay chains of order 8; four airfoil chains 16; four road-holding weight "
        "filters 16; the comfort filters and the passive twin do not feed back), cost the quarter car's summed "
        f"over the corners, sum_c y_rh,c^2 / E_passive[y_rh,c^2] + rho a_c^2 with rho = "
        f"{lqg.EFFORT_WEIGHT:g} (the best front-left"
        " road holding of rho = 0.01 / 0.02 / 0.03 / 0.05, measured once on 4 x 20 s: +9.69 / +9.85 / +9.80 / "
        "+9.42 %), Kalman filter in filter form on the same model with its exact road noise (both tracks, delay "
        f"states), fed the four tyre deflections (measurement noise "
        f"{lqg.MEAS_NOISE_REL:g} x each one's passive RMS; 1e-3 and 1e-1 "
        "change it by < 0.01 points) and the applied, clipped commands, as the quarter car's `lqg`. The front "
        "tyre deflections tell the filter the front road and the delay chain carries it to the rear wheels L / V "
        "= 47 ms later: the rear corners get a preview through the model, without a preview sensor (the rear tyre"
        " deflection's one-step prediction error variance is 6 % of its passive variance, the front's 32 %). The "
        "gains depend on the condition: `check_config` (called by `evaluate_policy`) re-designs for the "
        "environment's configuration (speed, area, IRI, car, tracks: the model the simulator steps), cached per "
        "configuration (~1 s each; measured once on 4 x 20 s at 250 km/h, S = 0.2 m^2: FL +22.6 %, RL +37.6 % "
        "re-designed against +2.4 %, +15.4 % with the nominal design, saturated 94 % of the time; at 150 km/h the"
        " rear corners +13.9 % against +8.7 %, the delay being another); used directly the policy has its "
        "constructor's condition (nominal). Randomised conditions use the configuration's nominal one. "
        "Rate-specific: designed for `control_hz`, refusing another rate.")
    L.append("")
    L.append("```")
    L.append("aero-bench evaluate --env AeroFullCar-v0 --policy lqg --policy lqg-per-corner --policy hinf-wheelhop "
             f"--seeds {len(sd)} --first-seed {sd[0]} --duration-s {duration_s:g}")
    L.append("```")
    L.append("")
    L.append("| policy | " + " | ".join(f"{c.upper()} road holding %" for c in CORNERS) + " | "
             + " | ".join(f"{c.upper()} comfort %" for c in CORNERS) + " | mean reward | sat |")
    L.append("|---|" + "---|" * 10)
    for n, row in fc["policies"].items():
        cells = [f"{row[f'{c}_{k}'][0]:+.2f} ± {row[f'{c}_{k}'][1]:.2f}" for k in ("road_holding", "comfort")
                 for c in CORNERS]
        L.append(f"| {n} | " + " | ".join(cells) + f" | {row['mean_reward'][0]:.4f} ± {row['mean_reward'][1]:.4f} "
                 f"| {row['sat'][0]:.3f} |")
    a, b, d = fc["paired"]
    L.append("")
    L.append(f"Road seeds {sd[0]}..{sd[-1]}, {duration_s:g} s, nominal condition, ± = 95 % Student-t over seeds. "
             f"Paired difference `{a}` - `{b}` (same roads): "
             + ", ".join(f"{c.upper()} {d[c][0]:+.2f} ± {d[c][1]:.2f}" for c in CORNERS) + " points. "
             "Designing on the coupled model recovers at the front what the body's coupling costs the quarter car's "
             "design (the quarter car's `lqg` gives +9.82 % on the quarter car, seeds 1000..1004) and doubles "
             "the rear corners' road "
             "holding by the preview; the rear corners spend less on comfort. Adding the body IMU (`heave_accel`, "
             "`pitch_rate`, `roll_rate`, `body_imu=True`, same noise rule) does not help.")
    L.append("")
    L.append("`mpc` on the full car is `mpc-fullcar` (`baselines/mpc_full_car.py`): one constrained MPC per car over "
             "the four commands on `lqg-fullcar`'s Kalman estimate, model and cost, the lift curve by real-time "
             "iteration; the quarter car's `mpc` at every corner is `mpc-per-corner` (`docs/references.md`, "
             "`benchmarks/mpc_full_car.py`). "
             "`hinf-comfort` on the full car is `hinf-comfort-fullcar`, the same synthesis at the full car's comfort "
             f"gain {hinf_comfort_gain_full_car():g} at every corner (the quarter car's gain loses front-left comfort "
             "there: the body couples the corners); the last row is the non-causal ceiling `clairvoyant` "
             "(`clairvoyant-fullcar`: the centralised receding-window QP of the four commands on the realised road "
             "of both tracks, not realisable). Both: `docs/references.md`.")
    L.append("")
    L += preview_section(fc)
    return L


def preview_section(fc: dict[str, Any]) -> list[str]:
    """The wheelbase preview's part of the full car's section (``lqg-preview`` against ``lqg``)."""
    d = fc.get("vs_lqg", {})
    if "lqg-preview" not in d or PREVIEW_BOUND not in d:
        return []

    def paired(name: str) -> str:
        return ", ".join(f"{c.upper()} {d[name][c][0]:+.3f} ± {d[name][c][1]:.3f}" for c in CORNERS)

    return ["### Wheelbase preview: `lqg-preview`", "",
            "`lqg-preview` (`baselines/lqg_preview.py`) is `lqg` on `AeroFullCar-v0` with `preview=True` "
            "(`aero_env/preview.py`, `docs/full_car.md`): its Kalman filter's model is `lqg`'s 66 states plus a "
            "delay line of 2 D states (the front tyre deflections of 1..D steps ago; D = 9 at 200 km/h, 200 Hz), "
            "and it also measures `rl_preview_tire_deflection` and `rr_preview_tire_deflection` as the line's "
            "last states (measurement noise as `lqg`'s front ones); for the first D steps of an episode (preview "
            "0) it uses the steady filter without them. Same state feedback as `lqg` (the delay line is neither "
            "controllable nor costed). On a real car it needs what `lqg` needs (tyre-deflection estimates at the "
            "four corners, the full-car model with the wheelbase and the speed) plus the front tyre deflections "
            "passed back to the rear controller over the car's bus.", "",
            f"Measured (table above; paired differences against `lqg`, points): `lqg-preview` {paired('lqg-preview')}; "
            f"`lqr-fullcar` {paired(PREVIEW_BOUND)}. The preview does not help `lqg`: it is the front tyre "
            "deflections of D steps ago, which `lqg`'s filter has already used and carries to the rear wheels "
            "through the model's Pade delay chain, so on the exact model it adds no information (the filter's "
            "one-step prediction error variance of the rear road-holding signal falls by 0.09 %, only because "
            "the filter counts the preview's measurement noise as independent of the front's, which it is not: "
            "it is the same reading). Neither the delay chain's order (`lqg` is designed on the simulator's own "
            "Pade chain) nor the measurement noise change that (with `sensor_noise=0.1` and both filters designed "
            "for it, `benchmarks/preview_information.py --noisy`, the difference stays within 0.01 points). The "
            "full-information bound `lqr-fullcar` (`lqg`'s state feedback on the true road, both tracks and the "
            "delay chains: the rear road of the next wheelbase known exactly; `observation=\"full_state\"`) is "
            "only about 0.1 point above `lqg` at the rear: `lqg`'s rear corners are limited by the airfoil "
            "(saturated 66 % of the time), not by what they know of the road. The preview is information for "
            "controllers without the model's memory: a memoryless learned policy (`ppo-fullcar`'s rear corners, "
            "trained without it, reach +15-16 %) or a corner controller that sees only its own corner.", ""]


def fig_plane(path: Path, plane: dict[str, Any]) -> None:
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    for k, ax in enumerate(axes):
        pc = plane["damper"]
        ax.plot([s["J_C"] for s in pc], [s["J_RH"] for s in pc], "o-", color="0.3", label="passive damper sweep")
        for c, s in zip(DAMPER_SWEEP, pc, strict=True):
            if k == 0 or 0.6 < s["J_C"] < 1.6:
                ax.annotate(f"{c:g}", (s["J_C"], s["J_RH"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        for hook, mk, col in (("sky-hook", "s", "tab:blue"), ("ground-hook", "^", "tab:green")):
            cur = plane[hook + "-continuous"]
            ax.plot([s["J_C"] for s in cur], [s["J_RH"] for s in cur], mk + ":", color=col, ms=4,
                    label=f"{hook}, continuous gain {HOOK_GAINS[0]:g}-{HOOK_GAINS[-1]:g} N s/m")
            s = plane[hook]
            ax.plot(s["J_C"], s["J_RH"], mk, color=col, ms=10, mec="k", label=f"{hook} (on-off)")
        for name, mk in (("hinf-paper", "x"), ("hinf-wheelhop", "*"), ("lqg", "D"), ("lqr", "P")):
            s = plane[name]
            ax.plot(s["J_C"], s["J_RH"], mk, ms=10, label=name)
        ax.plot(1, 1, "ko", mfc="none", ms=14)
        ax.axhline(1, color="k", lw=0.5)
        ax.axvline(1, color="k", lw=0.5)
        ax.set_xlabel("J_C (comfort, < 1 better)")
        ax.set_ylabel("J_RH (road holding, < 1 better)")
        ax.grid(True, which="both", alpha=0.3)
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    axes[0].set_xscale("log")
    axes[0].set_yscale("log")
    for axis in (axes[0].xaxis, axes[0].yaxis):
        axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_formatter(NullFormatter())
    axes[0].set_title("Fig. 4: comfort / road-holding plane (200 km/h, IRI 3.5)")
    axes[1].set_xlim(0.8, 1.3)
    axes[1].set_ylim(0.85, 1.15)
    axes[1].set_title("zoom on the nominal point (1, 1)")
    axes[0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig_rates(path: Path, rates: dict[str, list[dict]]) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, rows in rates.items():
        ax.errorbar(RATES, [r["road_holding_improvement_pct"] for r in rows],
                    yerr=[r["road_holding_improvement_pct_ci95"] for r in rows], marker="o", capsize=3, label=name)
    ax.set_xscale("log")
    ax.set_xticks(RATES)
    ax.set_xticklabels([f"{r:g}" for r in RATES])
    ax.set_xlabel("control rate [Hz] (zero-order hold)")
    ax.set_ylabel("road-holding improvement [%]")
    ax.set_title("Effect of the control rate (200 km/h, IRI 3.5)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------------------------------
# the results page


def _row(name: str, s: dict[str, float], extra: str = "") -> str:
    return (f"| {name} | {s['road_holding_improvement_pct']:+.2f} ± {s['road_holding_improvement_pct_ci95']:.2f} "
            f"| {s['comfort_improvement_pct']:+.2f} ± {s['comfort_improvement_pct_ci95']:.2f} "
            f"| {s['J_RH']:.4f} | {s['J_C']:.4f} | {s['power_rms_w']:.1f} "
            f"| {s['alpha_saturation_fraction']:.3f} |{extra}")


def _tradeoff_rows(tr: dict[str, Any]) -> list[str]:
    L = ["| W3 family | comfort gain | gamma | RH % | comfort % | saturation | linear loop RH %, comfort % |",
         "|---|---|---|---|---|---|---|"]
    for fam, rows in tr["curve"].items():
        for r in rows:
            s, lin = r["nominal"], r["linear"]
            L.append(f"| {fam} | {r['gain']:g} | {r['K']['gamma']:.4f} | {s['road_holding_improvement_pct']:+.2f} "
                     f"| {s['comfort_improvement_pct']:+.2f} | {s['alpha_saturation_fraction']:.2f} "
                     f"| {100 * (1 - lin['J_RH']):+.2f}, {100 * (1 - lin['J_C']):+.2f} |")
    return L


def comfort_section(tr: dict[str, Any], cmd_seeds: str) -> list[str]:
    """The ``hinf-comfort`` section: T_c, the Bode integral, the trade-off curve, the pick, Tables V-VII."""
    from baselines import comfort_tradeoff as ct
    from baselines import hinf

    best, fam = tr["best"], ct.SHIPPED_FAMILY
    rh_at_c, c_at_rh = ct.paper_point_position(tr["curve"][fam])
    wh = tr["marks"]["hinf-wheelhop"]
    p_rh, p_c = ct.PAPER_POINT
    L = ["### `hinf-comfort`: the comfort requirement of Fig. 7 (issue 13)", "",
         "The chassis feels only the wheel, and the wheel feels the sum of the tyre force -k_t z_def and the lift, so "
         "the closed loop's chassis acceleration over the open loop's is T_c = H2CL / H2OL = 1 - G3 R S with "
         "G3 = (k_v / k_t) A(s) H1OL(s) (`baselines/hinf.py`: `comfort_plant_ss`, `comfort_ratio`; "
         "`tests/test_hinf_comfort.py` checks it against eq. (16) divided by H2OL). A comfort-weighted design adds a "
         "third row W3 T_c to the mixed-sensitivity stack (`comfort_augmented_plant`, the same slycot `sb10fd` "
         "bisection) on `hinf-wheelhop`'s W1 and W2.", "",
         "Fig. 7's requirement read literally, |H2CL| <= |H2OL| over all of 0-20 Hz, cannot be bought in the time "
         "domain: T_c(0) = 1 for every controller and T_c - 1 has a double zero at s = 0 (H1OL ~ s^2), so by "
         "Poisson's integral int log|T_c(j w)| / w^2 dw >= 0: attenuation in the band, where the 1/w^2 weight is "
         "large, must be paid for by amplification elsewhere, and only above 20 Hz is it free. Paying there takes "
         "angle commands above the 10 Hz servo, which saturate: the flat-weight family below (the literal reading, "
         "W3 flat on T_c over 0-20 Hz, `_w3_flat`) saturates about half of the time and more in simulation and "
         "loses comfort at every gain. J_C (H2 reading) is the integral of "
         "|H2CL|^2 = |T_c|^2 |H2OL|^2 over 0-20 Hz, so what it asks for is small |H2CL| where |H2OL| is large, not "
         "|T_c| <= 1 everywhere: the shipped family weights the closed loop's chassis acceleration itself, "
         f"W3 = {hinf.DESIGNS['hinf-comfort'].w3_text} (`_w3_accel`), i.e. the ceiling "
         "|H2CL(j w)| <= gamma / (comfort_gain |HP(j w)|), loose below the 3 Hz corner (the body mode, where this "
         "actuator moves T_c little and the integral bites hardest).", "",
         "**Trade-off curve** (`python -m baselines.comfort_tradeoff " + cmd_seeds + " --figure "
         "docs/figures/fig_hinf_comfort_tradeoff.png`; also run by `aero-bench figures`): each design synthesised and "
         "run in the simulation (saturation included) at the nominal condition, road seeds as above; the last "
         "column is the continuous loop without saturation (eqs. 15-16, `analysis.continuous_hinf_indices`):", ""]
    L += _tradeoff_rows(tr)
    L += ["", f"`hinf-wheelhop` (no comfort row) on the same roads: {wh[0]:+.2f} % / {wh[1]:+.2f} %.", "",
          "![trade-off](figures/fig_hinf_comfort_tradeoff.png)", ""]
    if best is None:
        L += ["No design of the sweep keeps comfort >= 0 at all seven grid conditions.", ""]
        return L
    K, s = best["K"], best["grid"]["nominal"]
    f = np.linspace(1e-3, 20.0, 40001)
    tc = np.abs(hinf.comfort_ratio(K, f))
    tc_max, tc_hz = float(tc.max()), float(f[tc.argmax()])
    L += [f"**The pick** (`comfort_tradeoff.pick`: every design with comfort >= 0 at nominal run on the seven "
          "conditions of Tables V-VII, the conditions of leaderboard suite v1; the best nominal road holding with "
          f"comfort >= 0 at all seven): family {best['family']!r}, comfort_gain {best['gain']:g}, gamma "
          f"{K['gamma']:.4f}, order {K['order']}: {s['road_holding_improvement_pct']:+.2f} % road holding, "
          f"{s['comfort_improvement_pct']:+.2f} % comfort, saturated {100 * s['alpha_saturation_fraction']:.0f} % "
          "of the time at nominal. It is the stored `hinf-comfort` (`baselines/data/hinf_comfort.npz`, "
          "`aero-bench synthesize --check`). What it satisfies in the frequency domain (`tests/test_hinf_comfort.py`): "
          "the weighted bound |W3 T_c| <= gamma, i.e. |H2CL(j w)| <= gamma / (comfort_gain |HP(j w)|) at every "
          f"frequency (so |H2CL| <= sqrt2 gamma / comfort_gain = {math.sqrt(2) * K['gamma'] / best['gain']:.3f} "
          "from 3 Hz up); it does **not** satisfy Fig. 7's |H2CL| <= |H2OL| over all of 0-20 Hz "
          f"(max |T_c| on 0-20 Hz: {tc_max:.3f} at {tc_hz:.1f} Hz).", "",
          f"**Where the paper's point lies**: (+{p_rh:.2f} %, +{p_c:.2f} %) is above the curve: at the paper's comfort "
          f"the best road holding of the shipped family is {rh_at_c:+.2f} %, at the paper's road holding its best "
          f"comfort is {c_at_rh:+.2f} %. The linear loops (last column) lie below it too: without saturation the same "
          "designs give more road holding and less comfort than in the simulation, so it is not the +-15 deg stop "
          "that keeps the point out of reach but the plant: the lift acts on the wheel and the chassis feels the "
          "wheel's total force, so T_c = 1 - G3 R S stays near 1 wherever the loop is active (the Bode integral "
          "above), and the 10 Hz servo cannot pay above 20 Hz. With this plant and servo the paper's (+7.41, "
          "+1.71) is not reachable by these designs; the paper does not say how its comfort gain arises, nor "
          "report its saturation.",
          "", "Tables V-VII layout (`hinf-comfort`, the pick above; paper = its H-infinity controller):", ""]
    L += ct.tables_markdown(best["grid"])
    L += [""]
    return L


def write_doc(path: Path, ctx: dict[str, Any]) -> None:
    from baselines import hinf, lqg

    seeds, dur = ctx["seeds"], ctx["duration_s"]
    cmd_seeds = f"--seeds {len(seeds)} --first-seed {seeds[0]} --duration-s {dur:g}"
    L: list[str] = []
    a = L.append
    a("# Classical baselines: H-infinity (Sec. III), LQ references, semi-active suspensions")
    a("")
    a("Generated by `aero-bench figures` (`baselines/figures.py`); do not edit by hand. "
      f"Last run: {ctx['stamp']}, {ctx['wall_s']:.0f} s.")
    a("All time-domain numbers: `aero_env.evaluation.evaluate_policy`, nominal condition (200 km/h, IRI 3.5 m/km, "
      f"S = 0.1 m^2, 200 Hz control, 1 kHz physics), road seeds {seeds[0]}..{seeds[-1]} ({len(seeds)} episodes of "
      f"{dur:g} s), mean ± 95 % half-width over episodes, indexes in the **H2 reading** (integral of G_out/G_in). "
      "Improvements are 100 (1 - J), positive = better (the sign of the paper's tables).")
    a("")
    a("## Policies")
    a("")
    a("| name | acts on | observation read (entries) | rate | what it is |")
    a("|---|---|---|---|---|")
    a("| `passive` | airfoil | none | any | alpha = 0 |")
    a("| `hinf-paper` | airfoil | sensors[0] `tire_deflection` | designed continuous, Tustin at `control_hz` (200) | "
      "the paper's H-inf loop with the printed W_s read as |S| <= |W_s| |")
    a("| `hinf-wheelhop` | airfoil | sensors[0] `tire_deflection` | idem | H-inf loop meeting the paper's intent "
      "(attenuation at the wheel hop) with a roll-off effort weight |")
    a("| `lqr` | airfoil | **full_state** [0:13]: car, **road height** (unmeasurable), airfoil chain, road-holding "
      "weight filter | exact ZOH design at `control_hz` | H2-optimal state feedback for the benchmark's J_RH-shaped "
      "objective: an upper reference, not realisable |")
    a("| `lqg` | airfoil | sensors[0] `tire_deflection` (+ its own applied, saturated command) | idem | the same gain "
      "on a Kalman filter (filter form, current measurement) |")
    a("| `lqg-fullcar` (= `lqg` on `AeroFullCar-v0`) | four airfoils (`AeroFullCar-v0`) | the four "
      "`{corner}_tire_deflection` (entries 0, 8, 16, 24; + its applied, saturated commands) | exact ZOH design at "
      "`control_hz`, for the environment's condition | one LQG designed on the full car's coupled model (see "
      "\"Full car\") |")
    a("| `lqg-per-corner` | four airfoils (`AeroFullCar-v0`) | each corner's `tire_deflection` | idem | the quarter "
      "car's `lqg` at every corner (`PerCorner`) |")
    a("| `lqg-preview` | four airfoils (`AeroFullCar-v0`, `preview=True`) | the four `{corner}_tire_deflection` and "
      "`rl_preview_tire_deflection`, `rr_preview_tire_deflection` (entries 35, 43) | idem | `lqg-fullcar` whose "
      "Kalman filter also reads the wheelbase preview through a delay line (see \"Wheelbase preview\") |")
    a("| `lqr-fullcar` | four airfoils (`AeroFullCar-v0`) | **full_state**: the design states incl. the road and "
      "its delay chains (unmeasurable) | exact ZOH design at `control_hz`, nominal condition | `lqg-fullcar`'s "
      "state feedback on the true states: the full-information bound of every preview, not realisable |")
    a("| `mpc` | airfoil | sensors[0] `tire_deflection` (+ its applied command) | exact ZOH design at `control_hz`, "
      "for the environment's speed and airfoil area | constrained MPC on lqg's Kalman estimate, the lift curve "
      "linearised along the plan every step (RTI), OSQP every step (`docs/references.md`) |")
    a("| `mpc-fullcar` (= `mpc` on `AeroFullCar-v0`) | four airfoils (`AeroFullCar-v0`) | the four "
      "`{corner}_tire_deflection` (+ its applied commands) | exact ZOH design at `control_hz`, for the "
      "environment's condition | one constrained MPC over the four commands on `lqg-fullcar`'s Kalman estimate, "
      "the lift curve linearised along the plan every step (RTI), OSQP every step (`docs/references.md`) |")
    a("| `mpc-per-corner` | four airfoils (`AeroFullCar-v0`) | each corner's `tire_deflection` | idem | the quarter "
      "car's `mpc` at every corner (`PerCorner`; what `mpc` was on the full car before `mpc-fullcar`) |")
    a("| `clairvoyant` | airfoil | **full_state** [0:13] and **the whole future road** (privileged) | idem, for the "
      "environment's condition | the non-causal ceiling: QPs over windows of the known road; not realisable "
      "(`docs/references.md`) |")
    a("| `clairvoyant-fullcar` (= `clairvoyant` on `AeroFullCar-v0`) | four airfoils (`AeroFullCar-v0`) | "
      "**full_state**: the 66 design states, and **the whole future road of both tracks** (privileged) | exact ZOH "
      "design at `control_hz`, for the environment's condition | the full car's non-causal ceiling: one QP over the "
      "four commands per window; not realisable (`docs/references.md`) |")
    a("| `hinf-comfort-fullcar` (= `hinf-comfort` on `AeroFullCar-v0`) | four airfoils (`AeroFullCar-v0`) | each "
      "corner's `tire_deflection` | designed continuous, Tustin at `control_hz` | `hinf-comfort`'s synthesis at the "
      "full car's comfort gain, at every corner (`docs/references.md`) |")
    a("| `damper-passive` | damper (`AeroQuarterCarDamper-v0`) | none | any | fixed c (default 2500 N s/m = passive) |")
    a("| `sky-hook` | damper | full_state[1], [3]: `z_dot`, `z_t_dot` | any | two-state sky-hook: c_max if "
      "z_dot (z_dot - z_t_dot) > 0 else c_min |")
    a("| `ground-hook` | damper | full_state[1], [3] | any | two-state ground-hook: c_max if "
      "-z_t_dot (z_dot - z_t_dot) > 0 else c_min |")
    a("")
    a("The LQ controllers are **not the paper's**: they are the strongest *linear* references for what the "
      "leaderboard scores (their cost is the reward's own road-holding signal). Rate-specific controllers "
      "refuse an environment at another control rate (`check_config`, called by `evaluate_policy`); "
      "`make_policy(name, control_hz=f)` (and `aero-bench evaluate --control-hz f`) builds them for rate f: "
      "the H-inf controllers re-discretise the same stored continuous controller (Tustin), the LQ ones are "
      "re-designed on the exact ZOH model at f.")
    a("")
    a("`mpc` and `clairvoyant` (issue 13): what each is, what it needs on a real car, and their numbers per grid "
      "condition are in `docs/references.md` (`benchmarks/mpc_sweep.py`, `benchmarks/mpc_timing.py`, "
      "`benchmarks/mpc_conditions.py`, `benchmarks/mpc_full_car.py`, `benchmarks/clairvoyant_convergence.py`, "
      "leaderboard suite v3).")
    a("")
    a("## Nominal table")
    a("")
    a("Made by (one line per policy, or all at once):")
    a("")
    a("```")
    a("aero-bench evaluate " + " ".join(f"--policy {n}" for n in NOMINAL_POLICIES) + f" {cmd_seeds}")
    a("```")
    a("")
    a("| policy | road holding % | comfort % | J_RH | J_C | power RMS W | alpha saturation fraction |")
    a("|---|---|---|---|---|---|---|")
    for n in NOMINAL_POLICIES:
        a(_row(n, ctx["nominal"][n]))
    a("")
    a("Power is the airfoil actuator's (0 for the damper policies, whose valve power is not modelled; the mean "
      "power the damper dissipates is in `info['metrics']['damper_power_mean_w']`). The paper reports +7.41 % "
      "road holding, +1.71 % comfort, 375 W for its quarter car (Table V); its power model is unknown.")
    a("")
    a("## H-infinity designs (Sec. III)")
    a("")
    a("Plant P(s) = G1(s) A(s): alpha_command [rad] -> tyre deflection [m] from `linear_plant` (Table I, rho = 1.275, "
      "200 km/h), A(s) = servo (10 Hz, zeta 0.707) x Jones lag x C_La (the chain alpha_command -> C_lift); 8 states. "
      "Loop alpha_command = -R(s) z_def, S = 1 / (1 + G1 A R). Mixed sensitivity || [W1 S; W2 R S] ||_inf < gamma, "
      "in units of 1 mm z_def and full-scale (15 deg) angle, augmented plant by `control.augw`, central controller by "
      "slycot `sb10fd` with a gamma bisection: `mixsyn`'s own `sb10ad` gamma iteration mis-reports gamma on this "
      "plant (X-Riccati reciprocal condition ~1e-14; e.g. gamma 0.058 for a loop of weighted norm 2.0), so a gamma "
      "is accepted only when the closed loop is stable and its weighted norm on a dense grid (1e-3..1e3 Hz) is "
      f"<= gamma; the stored controller is the one at {hinf.GAMMA_MARGIN} x the smallest accepted gamma. "
      "Controllers stored in `baselines/data/hinf_*.npz` (continuous, SI); `aero-bench synthesize` re-creates them "
      "(`--check` compares).")
    a("")
    a("| design | order | gamma (achieved) | gamma_min | \\|\\|W1 S\\|\\|_inf | \\|\\|W2 R S\\|\\|_inf "
      "| max \\|S\\| (at Hz) | J_RH, J_C continuous (eqs. 15-16) | J_RH, J_C sampled 200 Hz, linear |")
    a("|---|---|---|---|---|---|---|---|---|")
    for n, K in ctx["controllers"].items():
        lc, ls = ctx["hinf_lin"][n]
        a(f"| {n} | {K['order']} | {K['gamma']:.4f} | {K['gamma_min']:.4f} | {K['norm_W1S']:.4f} "
          f"| {K['norm_W2KS']:.4f} | {K['peak_S']:.3f} ({K['peak_S_hz']:.2f}) "
          f"| {lc['J_RH']:.4f}, {lc['J_C']:.4f} | {ls['J_RH']:.4f}, {ls['J_C']:.4f} |")
    a("")
    for n, K in ctx["controllers"].items():
        d = hinf.DESIGNS[n]
        a(f"- **{n}**: {d.description}. W1 = {d.w1_text}; W2 = {d.w2_text}. Parameters: "
          + ", ".join(f"{k} = {v:g}" for k, v in sorted(K["params"].items())) + ".")
    a("")
    a("Why two of them (`docs/model_notes.md` §5): as printed, |W_s| of eq. (14) is ~1 at low and high frequency "
      "with a dip to 0.86 near 7 Hz, so ||W_s S|| <= 1 is met by R = 0. `hinf-paper` reads it as the bound "
      "|S| <= |W_s| (W1 = 1/W_s, its pole at s = 0 moved to -1e-6 rad/s) with the smallest effort weight that keeps "
      "the problem regular: it asks for a shallow notch near 7 Hz, below the wheel hop, and its controller's gain "
      "keeps rising to ~8e4 rad/m (~4.6 deg per um) above 50 Hz, so the angle is saturated almost all the time "
      "(see the nominal table). `hinf-wheelhop` weights S with a band-pass at the wheel hop and puts on R S an effort "
      "weight that is boosted 100x below 9 Hz (protects comfort: without it the waterbed lands on the body mode and "
      "comfort drops by several points), flat in the actuator band and rising 40 dB/decade above 100 Hz; its weights "
      "were tuned for the best time-domain J_RH at the nominal condition under saturation with comfort no worse than "
      "-1 point and the angle saturated less than half of the time (sweep over centre 11-13 Hz, zeta 0.3-1, effort "
      "gain 0.15-1, roll-off 10-100 Hz, low-frequency corner 2-9 Hz). Discretised with Tustin (bilinear, no "
      "prewarping) at the env's rate; no anti-windup (as in the paper).")
    a("")
    if "tradeoff" in ctx:
        L.extend(comfort_section(ctx["tradeoff"], cmd_seeds))
    a("![Fig. 6](figures/fig6_H1_open_closed.png) ![Fig. 7](figures/fig7_H2_open_closed.png)")
    a("")
    a("![sensitivity](figures/fig_hinf_sensitivity.png)")
    a("")
    a("## LQR / LQG: effort weight")
    a("")
    a(f"Cost E[y_rh^2 / E_passive[y_rh^2] + rho a^2] (a = normalised command; = the reward with "
      f"`effort_weight = rho`), 13 design states (car, road, airfoil chain, road-holding weight filter: "
      f"the simulator's augmented `continuous_plant` minus the comfort filter and passive twin), exact ZOH at 200 Hz, "
      f"`scipy.linalg.solve_discrete_are`; Kalman filter process noise = exact discretised road noise, measurement "
      f"noise std = {lqg.MEAS_NOISE_REL:g} x passive z_def RMS (regularisation; the sensors are noiseless, and "
      f"1e-3..1e-1 changes lqg's road holding by < 0.02 points). Sweep of rho at the nominal condition "
      f"({cmd_seeds}); the chosen default is **rho = {lqg.EFFORT_WEIGHT:g}** (best lqg/lqr J_RH under saturation; "
      "the optimum is flat between 0.01 and 0.03).")
    a("")
    a("| rho | lqr RH % | lqr comfort % | lqr sat | lqg RH % | lqg comfort % | lqg sat |")
    a("|---|---|---|---|---|---|---|")
    for rho, (sr, sg) in ctx["lq_sweep"].items():
        a(f"| {rho:g} | {sr['road_holding_improvement_pct']:+.2f} | {sr['comfort_improvement_pct']:+.2f} | "
          f"{sr['alpha_saturation_fraction']:.3f} | {sg['road_holding_improvement_pct']:+.2f} | "
          f"{sg['comfort_improvement_pct']:+.2f} | {sg['alpha_saturation_fraction']:.3f} |")
    a("")
    a("## Linear theory vs simulation (unsaturated regime)")
    a("")
    a("At a small roughness the saturation never binds and the simulated indexes must agree with the linear "
      "prediction of the sampled closed loop (`baselines/analysis.py`: exact ZOH plant + the discrete controller, "
      "expected Welch spectra from the closed loop's autocovariances, the metric's integration rule). "
      f"Simulation: IRI {ctx['lin_iri']:g} (hinf-paper: IRI {ctx['lin_iri_paper']:g}, its gain saturates even at "
      f"IRI 0.3; at 0.3 the cubic lift map already biases the LQ loops by ~0.3 %), "
      f"{cmd_seeds}.")
    a("")
    a("| policy | J_RH predicted | J_RH simulated | J_C predicted | J_C simulated | saturation |")
    a("|---|---|---|---|---|---|")
    for n, (pred, s) in ctx["linear_check"].items():
        a(f"| {n} | {pred['J_RH']:.4f} | {s['J_RH']:.4f} ± {s['J_RH_ci95']:.4f} | {pred['J_C']:.4f} | "
          f"{s['J_C']:.4f} ± {s['J_C_ci95']:.4f} | {s['alpha_saturation_fraction']:.3f} |")
    a("")
    a("## Fig. 4: comfort / road-holding plane")
    a("")
    a("Semi-active references on `AeroQuarterCarDamper-v0` (`aero_env/semi_active.py`): the same car, road, twin and "
      "metrics with the damper coefficient as the action, c in [500, 6000] N s/m, held over the control period; the "
      "state-dependent extra force -(c - 2500)(z_dot - z_t_dot) is held per 1 kHz physics sub-step at its "
      "implicit-midpoint value. Sky-hook improves comfort and costs road holding, ground-hook the reverse, and the "
      "passive curve trades one for the other, as the paper's Fig. 4 states; the aero controllers move the point "
      "(1, 1) down.")
    a("")
    a("| configuration | J_C | J_RH |")
    a("|---|---|---|")
    pl = ctx["plane"]
    for c, s in zip(DAMPER_SWEEP, pl["damper"], strict=True):
        a(f"| passive damper c = {c:g} N s/m | {s['J_C']:.4f} | {s['J_RH']:.4f} |")
    for hook in ("sky-hook", "ground-hook"):
        a(f"| {hook} (on-off) | {pl[hook]['J_C']:.4f} | {pl[hook]['J_RH']:.4f} |")
        for g, s in zip(HOOK_GAINS, pl[hook + "-continuous"], strict=True):
            a(f"| {hook} continuous, gain {g:g} N s/m | {s['J_C']:.4f} | {s['J_RH']:.4f} |")
    for n in ("hinf-paper", "hinf-wheelhop", "lqg", "lqr"):
        a(f"| {n} | {pl[n]['J_C']:.4f} | {pl[n]['J_RH']:.4f} |")
    a("")
    a("![Fig. 4](figures/fig4_comfort_road_holding.png)")
    a("")
    a("## Control rate")
    a("")
    a("Road-holding improvement at 100, 200, 500, 1000 Hz (physics at max(1 kHz, rate)); `hinf-wheelhop` is the same "
      "continuous controller re-discretised (Tustin), `lqg` and `lqr` are re-designed at each rate. "
      f"Command: `aero-bench evaluate --policy hinf-wheelhop --policy lqg --policy lqr --control-hz F {cmd_seeds}`.")
    a("")
    a("| rate Hz | " + " | ".join(f"{n} RH %" for n in ctx["rates"]) + " |")
    a("|---|" + "---|" * len(ctx["rates"]))
    for i, hz in enumerate(RATES):
        a(f"| {hz:g} | " + " | ".join(
            f"{rows[i]['road_holding_improvement_pct']:+.2f} (sat {rows[i]['alpha_saturation_fraction']:.2f})"
            for rows in ctx["rates"].values()) + " |")
    a("")
    a("![control rate](figures/fig_control_rate.png)")
    a("")
    if "full_car" in ctx:
        L.extend(full_car_section(ctx["full_car"], dur))
    a("## Fig. 2")
    a("")
    a("![Fig. 2](figures/fig2_bode_G1_G2.png)")
    a("")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text("\n".join(L) + "\n")
    tmp.replace(path)


def run(seeds: int = 5, first_seed: int = 1000, duration_s: float = 60.0, out=sys.stdout,
        docs_dir: str | Path = DOCS_DIR) -> dict[str, Any]:
    """Compute everything, write ``docs_dir/figures/*.png`` and ``docs_dir/baselines.md``."""
    from baselines import analysis, hinf
    from baselines.policies import make_policy

    fig_dir = Path(docs_dir) / "figures"
    doc_path = Path(docs_dir) / "baselines.md"
    t0 = time.perf_counter()
    fig_dir.mkdir(parents=True, exist_ok=True)
    sd = list(range(first_seed, first_seed + seeds))
    base = {"duration_s": duration_s}

    def log(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=out, flush=True)

    fig_bode(fig_dir / "fig2_bode_G1_G2.png")
    controllers = {n: hinf.load_controller(n) for n in hinf.known_designs()}
    fig_hinf(fig_dir / "fig6_H1_open_closed.png", fig_dir / "fig7_H2_open_closed.png",
             fig_dir / "fig_hinf_sensitivity.png", controllers)
    hinf_lin = {n: (analysis.continuous_hinf_indices(K), analysis.predicted_indices(hinf.corner_policy(n)))
                for n, K in controllers.items()}
    log("frequency-domain figures")

    nominal = {n: evaluate(n, sd, base) for n in NOMINAL_POLICIES}
    log("nominal table")

    plane: dict[str, Any] = {"damper": [evaluate("damper-passive", sd, base, c=c) for c in DAMPER_SWEEP]}
    for hook in ("sky-hook", "ground-hook"):
        plane[hook] = nominal[hook]
        plane[hook + "-continuous"] = [evaluate(hook, sd, base, mode="continuous", gain=g) for g in HOOK_GAINS]
    for n in ("hinf-paper", "hinf-wheelhop", "lqg", "lqr"):
        plane[n] = nominal[n]
    fig_plane(fig_dir / "fig4_comfort_road_holding.png", plane)
    log("Fig. 4")

    rates = {n: [evaluate(n, sd, {**base, "control_hz": hz, "physics_hz": max(1000.0, hz)}) for hz in RATES]
             for n in ("hinf-wheelhop", "lqg", "lqr")}
    fig_rates(fig_dir / "fig_control_rate.png", rates)
    log("control rate")

    lq_sweep = {rho: (evaluate("lqr", sd, base, effort_weight=rho), evaluate("lqg", sd, base, effort_weight=rho))
                for rho in LQ_SWEEP}
    log("LQ sweep")

    full_car = full_car_summary(full_car_records(list(range(first_seed, first_seed + FULL_CAR_SEEDS)), duration_s))
    log("full car")

    lin_iri, lin_iri_paper = 0.03, 0.003
    linear_check = {}
    for n in ("hinf-paper", "hinf-wheelhop", "lqr", "lqg"):
        iri = lin_iri_paper if n == "hinf-paper" else lin_iri
        linear_check[n] = (analysis.predicted_indices(make_policy(n)), evaluate(n, sd, {**base, "iri": iri}))
    log("linear check")

    from baselines import comfort_tradeoff

    tradeoff = comfort_tradeoff.run(sd, duration_s, fig_dir / "fig_hinf_comfort_tradeoff.png", log=log)
    log("hinf-comfort trade-off")

    ctx = {"seeds": sd, "duration_s": duration_s, "controllers": controllers, "hinf_lin": hinf_lin,
           "tradeoff": tradeoff,
           "nominal": nominal, "plane": plane, "rates": rates, "lq_sweep": lq_sweep, "linear_check": linear_check,
           "full_car": full_car,
           "lin_iri": lin_iri, "lin_iri_paper": lin_iri_paper,
           "stamp": datetime.datetime.now().strftime("%Y-%m-%d %H:%M"), "wall_s": time.perf_counter() - t0}
    write_doc(doc_path, ctx)
    log(f"wrote {doc_path} and {fig_dir}/*.png")
    return ctx


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="aero-bench figures", description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--duration-s", type=float, default=60.0)
    p.add_argument("--out", default=str(DOCS_DIR), help="docs directory (default ./docs)")
    args = p.parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        run(args.seeds, args.first_seed, args.duration_s, docs_dir=args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
