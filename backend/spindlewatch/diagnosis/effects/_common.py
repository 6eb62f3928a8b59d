"""Helpers shared by the candidate effects: the direction sign, the reversal coordinate and a
least-squares fit over a grid of nonlinear parameters.

The fit rows are the moving samples of the trace (setpoint speed non-zero) that the caller allows
(``FitContext.usable``); a design is a list of columns, linear in the effect's amplitudes.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from spindlewatch.drive.effects.base import FitContext, FloatArray
from spindlewatch.drive.signals import AxisSignals

BoolArray = npt.NDArray[np.bool_]
T = TypeVar("T")

MIN_SIGN_SPEED_MM_S = 1e-3


def direction_sign(v: FloatArray, eps_mm_s: float) -> FloatArray:
    """s(v) = tanh(v / eps), the regularised sign of the speed [-] (as in drive friction)."""
    return np.asarray(np.tanh(v / max(eps_mm_s, MIN_SIGN_SPEED_MM_S)), dtype=np.float64)


def moving_rows(sig: AxisSignals, fctx: FitContext | None = None, *,
                const: bool = True) -> BoolArray:
    """The fit rows: ``fctx.usable`` when the caller gives it (the diagnosis selection passes its
    training rows), else the moving samples (setpoint speed non-zero), with ``const`` only those
    at constant setpoint speed (|a_set| < 1 mm/s^2: away from the acceleration transients that
    the inertia module owns)."""
    if fctx is not None and fctx.usable is not None:
        return np.asarray(fctx.usable, dtype=np.bool_)
    return constant_speed_rows(sig) if const else np.asarray(np.abs(sig.v_set) > 1e-9,
                                                                 dtype=np.bool_)


def constant_speed_rows(sig: AxisSignals) -> BoolArray:
    """Moving samples at constant setpoint speed (|v_set| > 0, |a_set| < 1 mm/s^2)."""
    return np.asarray((np.abs(sig.v_set) > 1e-9) & (np.abs(sig.a_set) < 1.0), dtype=np.bool_)


def reversal_anchor(pos_set_mm: FloatArray, v_set: FloatArray) -> tuple[npt.NDArray[np.int64],
                                                                          FloatArray]:
    """(anchor, s): index of the sample where the motion last turned (-1 before the first
    reversal of the record) and the held direction [-1, 0, 1] per sample.

    The direction is sign(v_set) held through standstills (a stop and a restart in the same
    direction is no reversal). A reversal is a change of that held direction; its anchor is the
    last sample of the previous direction. Causal: uses samples <= n only.
    """
    n = pos_set_mm.shape[0]
    raw = np.sign(v_set)
    idx = np.arange(n)
    nz = raw != 0
    last_nz = np.maximum.accumulate(np.where(nz, idx, -1))
    held = np.where(last_nz >= 0, raw[np.maximum(last_nz, 0)], 0.0)
    # held direction changes between two non-zero values
    prev_held = np.concatenate([[0.0], held[:-1]])
    change = (held != prev_held) & (prev_held != 0) & (held != 0)
    anchor = np.maximum.accumulate(np.where(change, idx - 1, -1))
    return anchor.astype(np.int64), np.asarray(held, dtype=np.float64)


def reversal_distance(pos_set_mm: FloatArray, v_set: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(d, s): setpoint travel since the last direction change [mm] and the direction [-1, 0, 1].

    ``d[n] = |x_set[n] - x_set[anchor]|`` with the anchor of :func:`reversal_anchor`; before the
    first reversal of the record d = inf. Causal: d[n] uses samples <= n only.
    """
    anchor, held = reversal_anchor(pos_set_mm, v_set)
    d = np.full(pos_set_mm.shape[0], math.inf)
    ok = anchor >= 0
    d[ok] = np.abs(pos_set_mm[ok] - pos_set_mm[anchor[ok]])
    return d, held


def small_lstsq(A: FloatArray, y: FloatArray) -> FloatArray:
    """argmin |A c - y| for a tall, narrow A (k <= ~10 columns) by column-scaled normal equations.

    The Gram matrix and A^T y are formed with ``np.einsum`` (no multithreaded BLAS call: on a
    shared machine BLAS threads oversubscribe the cores and made the grid fits 7x slower)."""
    scale = np.sqrt(np.einsum("ij,ij->j", A, A))
    scale[scale == 0.0] = 1.0
    As = A / scale
    G = np.einsum("ij,ik->jk", As, As)
    b = np.einsum("ij,i->j", As, y)
    c = np.linalg.lstsq(G, b, rcond=1e-12)[0]
    return np.asarray(c / scale, dtype=np.float64)


def grid_lstsq(thetas: Sequence[T], columns: Callable[[T], FloatArray], target: FloatArray,
               rows: BoolArray, nuisance: FloatArray | None = None,
               accept: Callable[[FloatArray], bool] | None = None
               ) -> tuple[T, FloatArray, float]:
    """Best ``theta`` of the grid by the training SSE of ``target ~ [columns(theta), nuisance]``.

    columns(theta) : (n, k) design of the effect; nuisance : (n, q) extra regressors refitted with
    it (the base model's linear directions) or None. The nuisance is projected out once
    (y - Q Q^T y with Q an orthonormal basis of its columns on ``rows``), so each grid point costs
    one small fit. ``accept(effect coefficients)``: grid points whose fit fails it are skipped
    (a physical sign constraint); none accepted is a ValueError.
    Returns (theta, coefficients of the effect columns then of the nuisance, SSE).
    """
    y = target[rows]
    Q = None
    if nuisance is not None:
        Nq = nuisance[rows]
        Nq = Nq / np.maximum(np.sqrt(np.einsum("ij,ij->j", Nq, Nq)), 1e-300)
        w, V = np.linalg.eigh(np.einsum("ij,ik->jk", Nq, Nq))
        keep = w > 1e-10 * w.max()
        Q = np.einsum("ij,jk->ik", Nq, V[:, keep] / np.sqrt(w[keep]))

    def proj(M: FloatArray) -> FloatArray:
        if Q is None:
            return M
        return np.asarray(M - np.einsum("ik,kj->ij", Q, np.einsum("ik,ij->kj", Q, M)),
                          dtype=np.float64)

    yp = proj(y[:, None])[:, 0]
    best: tuple[Any, FloatArray, float] | None = None
    for th in thetas:
        A = proj(columns(th)[rows])
        c = small_lstsq(A, yp)
        if accept is not None and not accept(c):
            continue
        r = yp - np.einsum("ij,j->i", A, c)
        sse = float(np.einsum("i,i->", r, r))
        if best is None or sse < best[2]:
            best = (th, c, sse)
    if best is None:
        raise ValueError("no grid point gives a physical fit" if accept is not None and thetas
                         else "grid_lstsq: empty parameter grid")
    th, c, sse = best
    if nuisance is not None:
        c = small_lstsq(np.column_stack([columns(th)[rows], nuisance[rows]]), y)
    return th, c, sse


def refine_log(grid: Sequence[float], best: float, n: int = 9) -> list[float]:
    """A finer log grid between the neighbours of ``best`` in the (sorted) coarse ``grid``."""
    g = sorted(grid)
    i = g.index(best)
    lo, hi = g[max(i - 1, 0)], g[min(i + 1, len(g) - 1)]
    return [float(x) for x in np.geomspace(lo, hi, n)] if hi > lo else [best]


def nuisance_from(fctx: FitContext) -> FloatArray | None:
    """The nuisance design passed by the diagnosis selection (``options["nuisance"]``) or None."""
    v = fctx.options.get("nuisance")
    return None if v is None else np.asarray(v, dtype=np.float64)


def need_rows(rows: BoolArray, what: str, axis: str, minimum: int = 50) -> None:
    """Raise ValueError (what, how to fix) when fewer than ``minimum`` fit rows are available."""
    k = int(rows.sum())
    if k < minimum:
        raise ValueError(f"axis {axis}: {what} needs >= {minimum} moving samples, the trace gives "
                         f"{k}; record an air cut with moves on this axis")
