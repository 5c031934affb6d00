"""Re-synthesise the stored H-infinity controllers (needs slycot): ``aero-bench synthesize``.

Writes ``baselines/data/hinf_<design>.npz`` (continuous controller matrices in SI, achieved
gamma, weighted norms, weight parameters) and prints a summary.  ``--check`` compares a fresh
synthesis with the stored files instead of overwriting them.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence

import numpy as np


def compare(stored: dict, fresh: dict, f_hz: np.ndarray | None = None) -> float:
    """Largest relative difference of |R(j w)| between two controllers (0.01-200 Hz)."""
    from baselines.hinf import controller_response

    f = np.logspace(-2, np.log10(200.0), 400) if f_hz is None else f_hz
    a, b = controller_response(stored, f), controller_response(fresh, f)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-12)))


def run(designs: Sequence[str] | None = None, check: bool = False, out=sys.stdout) -> int:
    from baselines import hinf

    names = list(designs) if designs else hinf.known_designs()
    status = 0
    for name in names:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)
            res = hinf.synthesize(name)
        line = (f"{name}: order {res['order']}, gamma {res['gamma']:.4f} (gamma_min {res['gamma_min']:.4f}), "
                f"||W1 S|| {res['norm_W1S']:.4f}, ||W2 R S|| {res['norm_W2KS']:.4f}, "
                f"max|S| {res['peak_S']:.3f} at {res['peak_S_hz']:.2f} Hz")
        if check:
            stored = hinf.load_controller(name)
            d = compare(stored, res)
            ok = d < 1e-6 and abs(stored["gamma"] - res["gamma"]) < 1e-9 * max(1.0, res["gamma"])
            print(f"{line}; stored vs fresh: max rel |R| diff {d:.2e} -> {'OK' if ok else 'DIFFERENT'}", file=out)
            status |= 0 if ok else 1
        else:
            path = hinf.save_controller(res)
            print(f"{line}; wrote {path}", file=out)
    return status


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="aero-bench synthesize", description=__doc__)
    p.add_argument("--design", action="append", help="design name (repeatable); default: all")
    p.add_argument("--check", action="store_true", help="compare with the stored controllers, do not write")
    args = p.parse_args(argv)
    return run(args.design, args.check)


if __name__ == "__main__":
    sys.exit(main())
