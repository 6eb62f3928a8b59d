"""Load-dependent friction: guideway friction growing with the normal force the process puts on
the guideways (seed 001 §2 eq. 5-6: F_f = mu(v) F_N, the normal force "heavily affected by the
cutting force components").

Model (at the motor of axis a)::

    F_perp = sqrt(sum_{b != a} L(F_b)^2)                  force on the tool perpendicular to a [N]
    tau_L  = mu * s(v) * F_perp / k_F                                                     [N*m]

F_b the OTHER axes' process force estimates on the tool (``ChainContext.other_force_n``; the
process force along the axis itself drives it, it does not press the guideway), mu [-] the
friction coefficient per unit normal force (a Coulomb term: the friction force F_perp mu opposes
the motion), s(v) = tanh(v / v_eps) the regularised direction sign, k_F = 2 pi eta i / p the
axial force per motor torque (CONTRACTS). L is a causal first-order low-pass of each component
(T_L = 0.1 s, ``SMOOTHING_S``): the magnitude of an ESTIMATE rectifies its noise (20-25 N RMS
on a 250 Hz drive estimate gives a mean |F| of ~10 N with no process force at all); filtering
the components first keeps the quasi-static normal force (the 1 Hz band the gap is judged in;
the magnitudes of the filtered and the instantaneous force differ by ~1 % on milling passes
whose components do not change sign within a tooth period) and leaves ~3 N of noise. Memory
10 T_L = 1 s (``warmup_s``); with the chains' memory and the cross-axis re-runs of
``drive.estimate`` within WARMUP_S, so chunked estimation stays exact. A cross-axis effect
(``cross_axis = True``): without the other axes' forces (single-axis trace, first pass) it
predicts zero.

Identification: zero on air cuts, so it is fitted on a PROCESS trace with a reference force
against a drive model identified on an air cut (``diagnose(..., base_model=...)``), the other
axes' forces being the base model's estimates (what the chain will see); the gap there is the
1 Hz low-passed force error (diagnosis.compare), so the regressor is low-passed the same way
(option ``gap_lowpass``). Needs cutting while the axis moves: at standstill s(v) carries no
information, and the force must come from moving (not stalled) other axes to be estimated.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.signal import lfilter

from spindlewatch.diagnosis.effects._common import (
    direction_sign,
    grid_lstsq,
    moving_rows,
    need_rows,
    nuisance_from,
)
from spindlewatch.drive.effects.base import ChainContext, FitContext, Fitted, FloatArray, rms
from spindlewatch.drive.effects.friction import sign_speed_from_noise
from spindlewatch.drive.metrics import lowpass_zero_phase
from spindlewatch.drive.signals import AxisSignals


@dataclass(frozen=True)
class LoadFrictionParams:
    """mu : friction force per unit perpendicular process force [-]; sign_speed_mm_s : v_eps
    [mm/s]."""

    name: ClassVar[str] = "load_dependent_friction"
    warmup_s: ClassVar[float] = 10 * 0.1
    cross_axis: ClassVar[bool] = True

    mu: float
    sign_speed_mm_s: float = 1e-3

    def predict(self, sig: AxisSignals, ctx: ChainContext | None = None) -> FloatArray:
        """mu s(v) F_perp / k_F [N*m] (module doc); zero without the other axes' forces."""
        if ctx is None or not ctx.other_force_n:
            return np.zeros(sig.n)
        s = direction_sign(sig.v_act, self.sign_speed_mm_s)
        fp = perpendicular_force(ctx.other_force_n, sig.n, sig.fs)
        return np.asarray(self.mu * s * fp / sig.config.force_per_torque, dtype=np.float64)


SMOOTHING_S = 0.1
"""T_L [s]: time constant of the causal low-pass of the other axes' force components."""


def perpendicular_force(other_force_n: Mapping[str, FloatArray], n: int, fs: float
                        ) -> FloatArray:
    """F_perp = sqrt(sum_b L(F_b)^2) over the other axes' forces on the tool [N] (module doc;
    L: causal PT1 of ``SMOOTHING_S``, zero initial state; zeros if no other axis), fs [Hz]."""
    a = math.exp(-1.0 / (fs * SMOOTHING_S))
    sq = np.zeros(n)
    for f in other_force_n.values():
        f = np.asarray(f, dtype=np.float64)
        if f.shape != (n,):
            raise ValueError(f"load_dependent_friction: another axis' force has shape {f.shape}, "
                             f"the axis has {n} samples; pass forces on the same samples")
        fl = lfilter([1.0 - a], [1.0, -a], f)
        sq += fl * fl
    return np.asarray(np.sqrt(sq), dtype=np.float64)


def regressor(sig: AxisSignals, other_force_n: Mapping[str, FloatArray], eps_mm_s: float,
              lowpass: bool = False) -> FloatArray:
    """s(v) F_perp / k_F [N*m per unit mu], low-passed like the gap when ``lowpass``."""
    col = (direction_sign(sig.v_act, eps_mm_s)
           * perpendicular_force(other_force_n, sig.n, sig.fs) / sig.config.force_per_torque)
    return lowpass_zero_phase(col, sig.fs) if lowpass else np.asarray(col, dtype=np.float64)


def fit_load_dependent_friction(sig: AxisSignals, target: FloatArray, fctx: FitContext) -> Fitted:
    """Fit mu to ``target`` [N*m] on the moving rows. Options: ``other_force_n`` (axis -> (n,)
    force on the tool [N]; required), ``gap_lowpass`` (the target is the 1 Hz low-passed
    force error: the regressor is low-passed alike), ``nuisance``. Quality: ``correlation`` of
    the target with the regressor on the fit rows (the evidence), ``perp_force_rms_n``."""
    rows = moving_rows(sig, fctx, const=False)
    need_rows(rows, "load_dependent_friction", fctx.axis)
    others = fctx.options.get("other_force_n") or {}
    if not others:
        raise ValueError(f"axis {fctx.axis}: load_dependent_friction needs the other axes' "
                         "process forces (a trace with every axis of the machine and a drive "
                         "model for each); this trace carries only this axis")
    eps = sign_speed_from_noise(sig)
    col = regressor(sig, others, eps, bool(fctx.options.get("gap_lowpass", False)))
    fp_rms = rms(perpendicular_force(others, sig.n, sig.fs)[rows])
    notes = []
    if fp_rms < 10.0:
        notes.append(f"almost no process force perpendicular to {fctx.axis.upper()} while it "
                     f"moves (RMS {fp_rms:.3g} N): load-dependent friction unidentifiable on "
                     "this trace; record cutting while the axis moves at feed")
    _, c, sse = grid_lstsq([0], lambda _g: col[:, None], target, rows, nuisance_from(fctx))
    a, b = col[rows] - col[rows].mean(), target[rows] - target[rows].mean()
    den = float(np.sqrt((a @ a) * (b @ b)))
    return Fitted(LoadFrictionParams(float(c[0]), eps),
                  {"rms_before_nm": rms(target[rows]),
                   "rms_after_nm": float(np.sqrt(sse / max(int(rows.sum()), 1))),
                   "correlation": float(a @ b) / den if den > 0 else 0.0,
                   "perp_force_rms_n": fp_rms}, notes)
