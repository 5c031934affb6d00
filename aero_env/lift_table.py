"""User lift curves: a table of (angle of attack [deg], C_L [-]), e.g. an XFOIL polar.

``gym.make("AeroQuarterCar-v0", airfoil={"lift_curve": TABLE})`` with TABLE a 2-column
array (or list of pairs) or the path of a CSV file of the same (comma, semicolon or
whitespace separated, ``#`` comments and header lines before the first row allowed, columns
after the second ignored: an XFOIL polar file loads as it is).

How a table becomes the static lift map C_L(alpha_eff) (``docs/model.md``, lift curve):

* **Interpolation**: PCHIP (monotone piecewise-cubic Hermite, continuous slope, no
  overshoot between points), sampled on a uniform grid of at most :data:`MAX_CELLS` cells and
  evaluated there as a cubic Hermite spline (within 1e-6 of the PCHIP for smooth polars; the
  uniform grid is what the compiled kernel can evaluate without a search).
* **Symmetric extension**: a table whose smallest angle is 0 is extended as an odd function,
  C_L(-a) = -C_L(a) (a symmetric foil); a table that also covers negative angles is used as is.
* **Stall**: beyond the table's first and last angle C_L stays at the end value (like the
  default cubic beyond the stall angle).  The actuator stop stays ``stall_angle``.
* **Slope at zero**: C_La, the linear part the exact discretisation integrates (the
  residual C_L(a) - C_La a is held over each physics sub-step), is the PCHIP's slope at 0.

Bad tables (unsorted or repeated angles, NaN or infinite values, fewer than 2 points, not
covering 0 deg, angles beyond +-90 deg, a table starting at 0 deg with C_L(0) != 0, more than
:data:`MAX_POINTS` points, a file that is not a regular file or is larger than
:data:`MAX_FILE_BYTES`) raise ``ValueError`` naming the field and value.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

#: Largest number of table points accepted.
MAX_POINTS = 10_000
#: Largest CSV file read [bytes].
MAX_FILE_BYTES = 1 << 20
#: Cells of the uniform evaluation grid (at most); the grid step is GRID_STEP_DEG, or the table's
#: span / MAX_CELLS when that is larger (a span beyond 25.6 deg).
MAX_CELLS = 512
GRID_STEP_DEG = 0.05
FIELD = "airfoil.lift_curve"


@dataclass(frozen=True)
class LiftTable:
    """A validated lift curve: angles [deg] strictly increasing and covering 0, C_L [-].

    Attributes
    ----------
    angles_deg : tuple of float
        Angles of attack [deg] after the symmetric extension.
    cl : tuple of float
        Lift coefficients [-] at ``angles_deg``.
    source : str
        Where the table came from (a file name or ``"array"``), for provenance.
    """

    angles_deg: tuple[float, ...]
    cl: tuple[float, ...]
    source: str = "array"

    def __post_init__(self) -> None:
        a = np.asarray(self.angles_deg, dtype=float).ravel()
        c = np.asarray(self.cl, dtype=float).ravel()
        if a.shape != c.shape:
            raise ValueError(f"{FIELD} ({self.source}): {a.size} angles but {c.size} C_L values")
        _check_points(a, c, self.source)
        if a[0] == 0.0:  # odd extension of a positive-angle table
            if c[0] != 0.0:
                raise ValueError(f"{FIELD} ({self.source}) starts at 0 deg, so it is extended as an odd function "
                                 f"(a symmetric foil), which needs C_L = 0 there, got {float(c[0])!r}; give the "
                                 "negative angles too for a cambered foil")
            a = np.concatenate([-a[:0:-1], a])
            c = np.concatenate([-c[:0:-1], c])
        object.__setattr__(self, "angles_deg", tuple(float(v) for v in a))
        object.__setattr__(self, "cl", tuple(float(v) for v in c))

    @classmethod
    def from_any(cls, value: Any) -> LiftTable:
        """A table from a 2-column array / list of pairs, a CSV path, or a LiftTable."""
        if isinstance(value, LiftTable):
            return value
        if isinstance(value, (str, os.PathLike)):
            return cls.from_csv(value)
        arr = _as_two_columns(value, "array")
        return cls._build(arr, "array")

    @classmethod
    def from_csv(cls, path: str | os.PathLike) -> LiftTable:
        """A table from a CSV file of (angle [deg], C_L) rows."""
        path = Path(path)
        if isinstance(path, Path) and not path.exists():
            raise ValueError(f"{FIELD} must be 'cubic', 'linear', a 2-column table of (angle [deg], C_L) or the "
                             f"path of a CSV file of it; {str(path)!r} is neither a known curve nor an existing file")
        return cls._build(_read_csv(path), path.name)

    @classmethod
    def _build(cls, arr: np.ndarray, source: str) -> LiftTable:
        return cls(tuple(arr[:, 0]), tuple(arr[:, 1]), source)

    @property
    def interpolant(self):
        """The PCHIP of C_L over alpha [rad] (scipy)."""
        from scipy.interpolate import PchipInterpolator

        return PchipInterpolator(np.radians(self.angles_deg), np.asarray(self.cl))

    @property
    def slope_at_zero(self) -> float:
        """dC_L/dalpha at 0 [1/rad]."""
        return float(self.interpolant.derivative()(0.0))

    def grid(self) -> tuple[float, float, int, np.ndarray, np.ndarray]:
        """The uniform evaluation grid: (lo [rad], hi [rad], cells, C_L at the knots,
        slope x cell width at the knots)."""
        lo, hi = math.radians(self.angles_deg[0]), math.radians(self.angles_deg[-1])
        n = int(min(MAX_CELLS, max(1, math.ceil((self.angles_deg[-1] - self.angles_deg[0]) / GRID_STEP_DEG))))
        knots = np.linspace(lo, hi, n + 1)
        p = self.interpolant
        h = (hi - lo) / n
        return lo, hi, n, p(knots), p.derivative()(knots) * h


def _as_two_columns(value: Any, source: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{FIELD} must be 'cubic', 'linear', a 2-column table of (angle [deg], C_L) "
                         f"or the path of a CSV file of it; got {_short(value)}") from None
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{FIELD} ({source}) must have 2 columns (angle [deg], C_L), got shape {arr.shape}")
    if arr.shape[0] > MAX_POINTS:
        raise ValueError(f"{FIELD} ({source}) has {arr.shape[0]} points, more than {MAX_POINTS}")
    return arr


def _check_points(a: np.ndarray, c: np.ndarray, source: str) -> None:
    where = f"{FIELD} ({source})"
    if a.size < 2:
        raise ValueError(f"{where} needs at least 2 points, got {a.size}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(c))):
        bad = int(np.flatnonzero(~(np.isfinite(a) & np.isfinite(c)))[0])
        raise ValueError(f"{where} has a non-finite value in row {bad}: ({float(a[bad])!r}, {float(c[bad])!r})")
    if np.any(np.diff(a) <= 0):
        bad = int(np.flatnonzero(np.diff(a) <= 0)[0])
        raise ValueError(f"{where} angles must be strictly increasing; row {bad + 1} ({float(a[bad + 1])!r} deg) "
                         f"follows {float(a[bad])!r} deg")
    if not (a[0] <= 0.0 <= a[-1]):
        raise ValueError(f"{where} must cover 0 deg; its angles run from {float(a[0])!r} to {float(a[-1])!r} deg")
    if a[0] < -90.0 or a[-1] > 90.0:
        raise ValueError(f"{where} angles must lie within +-90 deg, got {float(a[0])!r} .. {float(a[-1])!r}")


def _read_csv(path: Path) -> np.ndarray:
    where = f"{FIELD} file {str(path)!r}"
    try:
        st = path.stat()
    except OSError as exc:
        raise ValueError(f"{where} cannot be read: {exc.strerror or exc}") from None
    import stat

    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{where} is not a regular file")
    if st.st_size > MAX_FILE_BYTES:
        raise ValueError(f"{where} is {st.st_size} bytes, more than {MAX_FILE_BYTES}")
    with open(path, "rb") as f:
        raw = f.read(MAX_FILE_BYTES + 1)
    try:
        text = raw.decode("utf-8-sig")  # (a byte-order mark, as spreadsheets write it, is not data)
    except UnicodeDecodeError:
        raise ValueError(f"{where} is not UTF-8 text") from None
    rows = []
    for i, line in enumerate(text.splitlines()):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if ";" in line and "," in line:  # "0,5;0,3": decimal commas would split into wrong numbers
            raise ValueError(f"{where} line {i + 1}: decimal commas are not supported (use '.' for decimals), "
                             f"got {line[:80]!r}")
        cells = [v for v in re.split(r"[,;\s]+", line) if v]
        try:
            vals = [float(v) for v in cells]
        except ValueError:
            if not rows:  # a header line (XFOIL's polar file has about 12)
                continue
            raise ValueError(f"{where} line {i + 1}: not numbers: {line[:80]!r}") from None
        if len(vals) < 2:
            raise ValueError(f"{where} line {i + 1}: needs 2 columns (angle [deg], C_L), got {line[:80]!r}")
        rows.append(vals[:2])
    if not rows:
        raise ValueError(f"{where} holds no (angle, C_L) rows")
    return _as_two_columns(rows, str(path.name))


def _short(value: Any) -> str:
    s = repr(value)
    return s if len(s) <= 80 else s[:77] + "..."
