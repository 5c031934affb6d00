"""Figures of docs/model.md, computed from the package's own model code.

Run from the repository root:  PYTHONPATH=. python docs/make_model_figures.py
Writes docs/figures/model_airfoil.png and docs/figures/model_transfer_functions.png.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from aero_env.airfoil import drag_coefficient, lift_coefficient  # noqa: E402
from aero_env.linear_model import (  # noqa: E402
    aero_chain, paper_transfer_functions, printed_paper_transfer_functions,
)
from aero_env.params import AirfoilParams, QuarterCarParams, ServoParams  # noqa: E402

OUT_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "figures")


def airfoil_figure(path: str) -> None:
    af = AirfoilParams()
    lin = AirfoilParams(lift_curve="linear")
    a = np.radians(np.linspace(-20.0, 20.0, 401))
    v = 200 / 3.6
    f = np.logspace(-1, 2, 400)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(np.degrees(a), lift_coefficient(a, af), label='C_L, "cubic" (default)')
    ax[0].plot(np.degrees(a), lift_coefficient(np.clip(a, -af.stall_angle, af.stall_angle), lin), "--",
               label='C_L, "linear" (secant slope, input clipped here)')
    ax[0].plot(np.degrees(a), af.lift_slope * a, ":", label="tangent C_La a (integrated exactly)")
    ax[0].plot(np.degrees(a), drag_coefficient(a, af), label="C_D (polar)")
    ax[0].axvline(15, color="0.6", lw=0.8)
    ax[0].axvline(-15, color="0.6", lw=0.8)
    ax[0].set_ylim(-1.0, 1.0)
    ax[0].set_xlabel("effective angle of attack [deg]")
    ax[0].set_title("static maps (S = 0.1 m^2, c = 0.16 m)")
    ax[0].legend(fontsize=7)
    ax[0].grid(alpha=0.3)
    for model, style in (("jones", "-"), ("paper_eq5", "--"), ("quasi_steady", ":")):
        ch = aero_chain(AirfoilParams(unsteady_model=model), ServoParams(), v)
        h = ch.frequency_response("alpha_eff", "alpha_command", f)
        ax[1].semilogx(f, np.abs(h), style, label=f"alpha_eff / alpha_cmd, {model}")
    ax[1].set_xlabel("frequency [Hz]")
    ax[1].set_ylabel("magnitude [-]")
    ax[1].set_title("servo + unsteady lift at 200 km/h")
    ax[1].legend(fontsize=7)
    ax[1].grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def transfer_figure(path: str) -> None:
    f = np.logspace(-1, 2, 600)
    s = 2j * np.pi * f
    car = QuarterCarParams()
    ours12 = paper_transfer_functions(car, AirfoilParams(air_density=1.2), 200 / 3.6)
    ours = paper_transfer_functions(car, AirfoilParams(), 200 / 3.6)
    pr = printed_paper_transfer_functions()
    fig, ax = plt.subplots(1, 4, figsize=(14, 3.4))
    for k, name in enumerate(("G1", "G2", "H1OL", "H2OL")):
        ax[k].loglog(f, np.abs(pr[name](s)), "k", lw=3, alpha=0.3, label="printed eqs. 2-3")
        ax[k].loglog(f, np.abs(ours12[name](s)), "C0--", label="model, rho = 1.2")
        if name in ("G1", "G2"):
            ax[k].loglog(f, np.abs(ours[name](s)), "C1:", label="model, rho = 1.275 (simulated)")
        ax[k].set_title(f"|{name}|")
        ax[k].set_xlabel("frequency [Hz]")
        ax[k].grid(alpha=0.3, which="both")
        ax[k].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    os.makedirs(OUT_DIR, exist_ok=True)
    airfoil_figure(os.path.join(OUT_DIR, "model_airfoil.png"))
    transfer_figure(os.path.join(OUT_DIR, "model_transfer_functions.png"))
    print("wrote", OUT_DIR)
