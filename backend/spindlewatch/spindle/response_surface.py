"""Response surfaces from an external solver's design-of-experiments (DOE) runs.

Seed 000 §2.2 built its spindle model in ANSYS and replaced it by an optiSLang response surface
(100 Latin-hypercube runs, polynomial + kriging), validated on 31 central-composite runs with the
mean/max amplitude deviation and the correlation coefficient of its eq. 2 (Figure 5: 0.55 % TCP,
0.80 % bearing loads). This module does the same with any solver's CSV:

- :func:`read_doe_csv`: one row per run; input columns ``fx_n, fy_n, fz_n, tool_length_mm``
  (a mapping renames a solver's own headers), every other numeric column an output (e.g.
  ``b1_fx_n`` ... ``tcp_dx_um``).
- :func:`fit_polynomial` (full polynomial of a degree on standardised inputs, least squares) and
  :func:`fit_rbf` (``scipy.interpolate.RBFInterpolator``; thin-plate spline, or a Gaussian kernel as
  a kriging-like interpolant), both returning a :class:`ResponseSurface` with ``predict``.
- :func:`validate`: per output the paper's Figure-5 numbers: dA_max = max|ŷ−y|/RMS(y),
  dA_mean = mean|ŷ−y|/RMS(y), and the correlation of the mean-free signals (seed 000 eq. 2), the
  same definitions as ``drive.metrics.deviations``.
- :func:`make_doe`: LHS or 31-run CCD designs evaluated on OUR exact reduced model, written in
  the same CSV format — a synthetic stand-in for the ANSYS runs, used by the tests and the
  benchmark.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pandas as pd
from scipy.interpolate import RBFInterpolator
from scipy.stats import qmc

from spindlewatch.drive.metrics import deviations as eq2_deviations
from spindlewatch.spindle.reduced import ReducedSpindleModel

FloatArray = npt.NDArray[np.float64]
INPUTS = ("fx_n", "fy_n", "fz_n", "tool_length_mm")


@dataclass(frozen=True)
class DOE:
    """DOE runs: inputs X (n, 4) in INPUTS order, outputs Y (n, m) named ``outputs``."""

    X: FloatArray
    Y: FloatArray
    outputs: tuple[str, ...]


def read_doe_csv(path: str | Path, rename: Mapping[str, str] | None = None,
                 outputs: Sequence[str] | None = None) -> DOE:
    """Read a DOE CSV; ``rename`` maps the file's headers to ours (e.g. {'P1_Fx': 'fx_n'})."""
    df = pd.read_csv(path)
    if rename:
        df = df.rename(columns=dict(rename))
    missing = [c for c in INPUTS if c not in df.columns]
    if missing:
        raise ValueError(f"{path}: missing input column(s) {', '.join(missing)}; have "
                         f"{', '.join(map(str, df.columns))} (use rename= to map solver names)")
    outs = list(outputs) if outputs is not None else [
        c for c in df.columns if c not in INPUTS and pd.api.types.is_numeric_dtype(df[c])]
    bad = [c for c in outs if c not in df.columns]
    if bad or not outs:
        raise ValueError(f"{path}: output column(s) not found: {', '.join(bad) or '(none)'}")
    data = df[list(INPUTS) + outs].to_numpy(dtype=float)
    rows = np.flatnonzero(~np.isfinite(data).all(axis=1))
    if rows.size:
        raise ValueError(f"{path}: row {int(rows[0]) + 1}: non-numeric or missing value")
    return DOE(data[:, :4], data[:, 4:], tuple(outs))


def write_doe_csv(doe: DOE, path: str | Path) -> None:
    """Write runs in the format :func:`read_doe_csv` reads."""
    df = pd.DataFrame(np.hstack([doe.X, doe.Y]), columns=list(INPUTS) + list(doe.outputs))
    df.to_csv(path, index=False, float_format="%.10g")


@dataclass(frozen=True)
class ResponseSurface:
    """A fitted surface: ``predict(X (n, 4)) -> (n, m)`` for outputs ``outputs``."""

    kind: str
    outputs: tuple[str, ...]
    x_mean: FloatArray
    x_scale: FloatArray
    _predict: Callable[[FloatArray], FloatArray]

    def predict(self, X: FloatArray) -> FloatArray:
        """Outputs at the input rows X (n, 4) in INPUTS order."""
        Z = (np.asarray(X, dtype=float) - self.x_mean) / self.x_scale
        return self._predict(Z)


def _standardise(X: FloatArray) -> tuple[FloatArray, FloatArray]:
    mean = X.mean(axis=0)
    scale = X.std(axis=0)
    scale[scale == 0] = 1.0
    return mean, scale


def _monomials(Z: FloatArray, degree: int) -> FloatArray:
    cols = [np.ones(len(Z))]
    for d in range(1, degree + 1):
        for combo in itertools.combinations_with_replacement(range(Z.shape[1]), d):
            cols.append(np.prod(Z[:, list(combo)], axis=1))
    return np.stack(cols, axis=1)


def fit_polynomial(doe: DOE, degree: int = 3) -> ResponseSurface:
    """Full polynomial of ``degree`` in the standardised inputs, least squares (numpy lstsq)."""
    mean, scale = _standardise(doe.X)
    P = _monomials((doe.X - mean) / scale, degree)
    if P.shape[1] > len(doe.X):
        raise ValueError(f"degree {degree} needs >= {P.shape[1]} runs, have {len(doe.X)}")
    coef, *_ = np.linalg.lstsq(P, doe.Y, rcond=None)

    def predict(Z: FloatArray) -> FloatArray:
        return np.asarray(_monomials(Z, degree) @ coef, dtype=np.float64)

    return ResponseSurface(f"polynomial{degree}", doe.outputs, mean, scale, predict)


def fit_rbf(doe: DOE, kernel: str = "thin_plate_spline", epsilon: float | None = None,
            smoothing: float = 0.0, degree: int = 1) -> ResponseSurface:
    """Radial-basis interpolant (scipy RBFInterpolator) on standardised inputs.

    kernel="gaussian" with ``epsilon`` ~ 1/(typical run spacing) is the kriging-like choice
    (a Gaussian-process mean with a squared-exponential covariance and a polynomial trend).
    """
    mean, scale = _standardise(doe.X)
    eps = 1.0 if epsilon is None else epsilon
    rbf = RBFInterpolator((doe.X - mean) / scale, doe.Y, kernel=kernel, epsilon=eps,
                          smoothing=smoothing, degree=degree)

    def predict(Z: FloatArray) -> FloatArray:
        return np.asarray(rbf(Z), dtype=np.float64)

    return ResponseSurface(f"rbf-{kernel}", doe.outputs, mean, scale, predict)


def deviations(ref: FloatArray, est: FloatArray) -> dict[str, float]:
    """dA_max, dA_mean (normalised to RMS(ref)) and corr (seed 000 eq. 2) of two arrays, plus
    rms_ref in the arrays' unit: ``drive.metrics.deviations``, one definition for force and
    spindle figures."""
    d = eq2_deviations(ref, est)
    d["rms_ref"] = d.pop("rms_ref_n")
    return d


def validate(surface: ResponseSurface, held_out: DOE) -> dict[str, dict[str, float]]:
    """Figure-5 metrics per output on held-out runs, plus the groups "tcp" and "bearings"
    (mean of the per-output mean deviations, max of the max deviations, min correlation)."""
    pred = surface.predict(held_out.X)
    out: dict[str, dict[str, float]] = {}
    for k, name in enumerate(held_out.outputs):
        out[name] = deviations(held_out.Y[:, k], pred[:, k])
    groups = {"tcp": [n for n in held_out.outputs if n.startswith("tcp_")],
              "bearings": [n for n in held_out.outputs if n.startswith("b") and n.endswith("_n")]}
    for group, names in groups.items():
        if names:
            out[group] = {
                "mean_dev": float(np.mean([out[n]["mean_dev"] for n in names])),
                "max_dev": float(np.max([out[n]["max_dev"] for n in names])),
                "corr": float(np.min([out[n]["corr"] for n in names])),
            }
    return out


def output_names(n_bearings: int) -> tuple[str, ...]:
    """Output columns of a spindle DOE: b{i}_f{x,y,z}_n for i = 1..nb, tcp_d{x,y,z}_um."""
    return tuple(f"b{i}_f{a}_n" for i in range(1, n_bearings + 1) for a in "xyz") + tuple(
        f"tcp_d{a}_um" for a in "xyz")


def design(kind: str, n: int = 100, *, force_n: float = 6500.0,
           tool_length_mm: tuple[float, float] = (80.0, 200.0), seed: int = 0) -> FloatArray:
    """Input rows (n, 4): "lhs" (Latin hypercube, n runs) or "ccd" (face-centred central
    composite: 16 corners + 8 axial + 7 centre = 31 runs, as the paper's validation set)."""
    lo = np.array([-force_n, -force_n, -force_n, tool_length_mm[0]])
    hi = np.array([force_n, force_n, force_n, tool_length_mm[1]])
    if kind == "lhs":
        u = qmc.LatinHypercube(d=4, seed=seed).random(n)
    elif kind == "ccd":
        corners = np.array(list(itertools.product((0.0, 1.0), repeat=4)))
        axial = np.full((8, 4), 0.5)
        for k in range(4):
            axial[2 * k, k], axial[2 * k + 1, k] = 0.0, 1.0
        u = np.vstack([corners, axial, np.full((7, 4), 0.5)])
    else:
        raise ValueError(f"design kind: 'lhs' or 'ccd', got {kind!r}")
    rows: FloatArray = lo + u * (hi - lo)
    return rows


def make_doe(model: ReducedSpindleModel, X: FloatArray) -> DOE:
    """Evaluate our exact model at the runs X (n, 4): bearing loads [N] and TCP deflection [µm]."""
    F, L = X[:, :3], X[:, 3]
    b = model.bearing_forces(F, L).reshape(len(X), -1)
    t = model.tcp_deflection_um(F, L)
    return DOE(np.asarray(X, dtype=float), np.hstack([b, t]), output_names(model.n_bearings))
