"""Thermal drift: friction changing with elapsed time as the lubricant and guideways warm up.

Model (at the motor, t the trace time [s], t0 the start of the fitted record)::

    tau_T = (A s(v) + B v) * phi(t),   phi(t) = 1 - exp(-(t - t0) / T)               [N*m]

the Coulomb (A [N*m]) and viscous (B [N*m per mm/s]) friction drifting from their level at t0
with time constant T [s] (first-order heating; seed 000 identifies friction once, so any warm-up
after identification shows as this drift). A < 0: friction falls as the axis warms. Fit: linear in
(A, B) for T on a log grid from 0.1 to 20 record lengths (shorter: a step, not a drift, and
collinear with the Coulomb level; 14 points, ratio 1.5) refined between the best point's
neighbours; the reported drift over the record is ``A phi(t_end)`` [N*m].

The drift columns are fitted JOINTLY with the friction's own linear directions (constant, s(v),
v): when no ``nuisance`` is passed (the chain's re-identification by backfitting), those are
profiled out inside the fit. Without that, backfitting alternates between a Coulomb level that
has absorbed the mean of the drift and a drift fitted on what is left, and the discrete choice of
T locks onto a too long time constant (a nearly linear phi needs no offset): on the benchmark's
drifts of T = 20-120 s the refit reported T 2-3x too long and the drift over the record up to
29 % too small, although the selection's fit (with the nuisance) had the right T. With the
profiling each backfitting step returns the joint least-squares (A, B, T) given the other modules.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from spindlewatch.diagnosis.effects._common import (
    direction_sign,
    grid_lstsq,
    moving_rows,
    need_rows,
    nuisance_from,
    refine_log,
)
from spindlewatch.drive.effects.base import ChainContext, FitContext, Fitted, FloatArray, rms
from spindlewatch.drive.effects.friction import sign_speed_from_noise
from spindlewatch.drive.signals import AxisSignals


@dataclass(frozen=True)
class ThermalDriftParams:
    """coulomb_drift_nm : A [N*m]; viscous_drift_nm_s_per_mm : B; time_constant_s : T [s];
    t0_s : time origin [s]; t_end_s : end of the fitted record [s]; sign_speed_mm_s : v_eps."""

    name: ClassVar[str] = "thermal_drift"
    warmup_s: ClassVar[float] = 0.0

    coulomb_drift_nm: float
    viscous_drift_nm_s_per_mm: float
    time_constant_s: float
    t0_s: float
    t_end_s: float
    sign_speed_mm_s: float = 1e-3

    @property
    def drift_over_record_nm(self) -> float:
        """A phi(t_end) [N*m]: how far the Coulomb level moved over the fitted record."""
        return float(self.coulomb_drift_nm
                     * (1.0 - np.exp(-(self.t_end_s - self.t0_s) / self.time_constant_s)))

    def predict(self, sig: AxisSignals, ctx: ChainContext | None = None) -> FloatArray:
        """Drift torque [N*m]."""
        D = design(sig, self.time_constant_s, self.t0_s, self.sign_speed_mm_s)
        return np.asarray(D @ np.array([self.coulomb_drift_nm, self.viscous_drift_nm_s_per_mm]),
                          dtype=np.float64)


def design(sig: AxisSignals, T: float, t0: float, eps: float) -> FloatArray:
    """(n, 2) columns s(v) phi(t), v phi(t)."""
    phi = 1.0 - np.exp(-np.maximum(sig.t - t0, 0.0) / T)
    return np.column_stack([direction_sign(sig.v_act, eps) * phi, sig.v_act * phi])


def fit_thermal_drift(sig: AxisSignals, target: FloatArray, fctx: FitContext) -> Fitted:
    """Fit A, B, T to ``target`` [N*m] (options: ``nuisance``)."""
    rows = moving_rows(sig, fctx)
    need_rows(rows, "thermal_drift", fctx.axis)
    eps = sign_speed_from_noise(sig)
    t0, t1 = float(sig.t[0]), float(sig.t[-1])
    length = max(t1 - t0, 1.0 / sig.fs)
    grid = [float(x) * length for x in np.geomspace(0.1, 20.0, 14)]
    N = nuisance_from(fctx)
    if N is None:  # profile out the friction's linear directions (module doc)
        N = np.column_stack([np.ones(sig.n), direction_sign(sig.v_act, eps), sig.v_act])
    T, c, sse = grid_lstsq(grid, lambda g: design(sig, g, t0, eps), target, rows, N)
    T, c, sse = grid_lstsq(refine_log(grid, T, 9), lambda g: design(sig, g, t0, eps), target,
                           rows, N)
    p = ThermalDriftParams(float(c[0]), float(c[1]), float(T), t0, t1, eps)
    notes = []
    if 2.0 * length < T:
        notes.append(f"drift on {fctx.axis.upper()} still linear over the {length:.0f} s record: "
                     "the time constant is a lower bound, the drift over the record is reliable")
    return Fitted(p, {"rms_before_nm": rms(target[rows]),
                      "rms_after_nm": float(np.sqrt(sse / max(int(rows.sum()), 1))),
                      "drift_over_record_nm": p.drift_over_record_nm}, notes)
