"""Step 1, compare: the gap between the model and the measurement, per axis.

Air cut (no reference force): the chain's process torque IS the gap, since no process acts::

    e = tau_motor - sum_k tau_k(model) = tau_p,chain                                 [N*m]

With a reference force F_ref on the tool (dynamometer, or the simulator's truth) the gap is the
estimated minus the reference process torque, ``e = tau_p,chain - s F_ref / k_F`` (s the tool-force
sign, k_F = 2 pi eta i / p; CONTRACTS sign convention), i.e. the force error in torque units,
low-passed at 1 Hz (zero phase, drive.metrics.lowpass_zero_phase; seed 000's filtered metric): the
missing effects of the catalogue are quasi-static, while the unfiltered error of a milling trace
is dominated by tooth-passing content the transfer module (not the catalogue) owns.
The gap is measured on the MOVING samples (setpoint speed non-zero): standstill torque is the
standstill module's business (seed 000 §2.1), not a missing effect of the motion model.
A candidate's torque tau_c changes the gap by ``-gap_change(tau_c)``: tau_c itself on an air cut,
LP1Hz(tau_c) with a reference force (the gap is the low-passed force error).

Quasi-static rows (``AxisResidual.quasi_static_rows``): where the friction-like candidates are
fitted and judged — the moving samples at constant setpoint speed (|a_set| < 1 mm/s^2), and in mode
reference_force only those farther than the low-pass's reach (:func:`lowpass_reach_s`, 1.05 s at
1 Hz) from any other sample (acceleration, standstill). The zero-phase filter spreads the large
unmodelled error of the acceleration transients (inertia-model error, 14 N RMS on a clean plant)
over its impulse response, so the constant-speed samples next to a transient carry it: on clean
milling traces 80 % of the constant-speed SSE sat within 0.25 s of a transient (9.9 N RMS there
against 0.6 N farther away), and friction-shaped candidates fitted that smear
(``benchmarks/bench_diagnosis.py`` clean_process). On an air cut the gap is not filtered and the
rows are the constant-speed samples.

Cross-axis effects (load-dependent friction) read the other axes' process forces: the caller
passes them (``other_force_n``, the base model's estimates of the other axes) and they are kept
with the gap for the candidates' fits and predictions.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from spindlewatch.diagnosis.effects._common import constant_speed_rows
from spindlewatch.drive.effects.base import FloatArray, rms
from spindlewatch.drive.estimate import run_chain, trace_fs
from spindlewatch.drive.metrics import FILTER_HZ, lowpass_zero_phase
from spindlewatch.drive.signals import AxisSignals
from spindlewatch.machine import MachineDescription
from spindlewatch.traces.trace import Trace

BoolArray = npt.NDArray[np.bool_]

REACH_TOL = 0.01


@functools.lru_cache(maxsize=16)
def lowpass_reach_s(fs: float, cutoff_hz: float = FILTER_HZ, tol: float = REACH_TOL) -> float:
    """Reach of the gap's zero-phase low-pass [s]: the largest |t| at which its impulse response
    (drive.metrics.lowpass_zero_phase of a unit impulse, computed) still exceeds ``tol`` times its
    peak. 2nd-order Butterworth forward-backward at 1 Hz: 1.05 s for tol = 1 % (0.46 s at 5 %;
    the response has a negative side lobe, hence the step). An error pulse leaks into samples
    farther than this by less than ``tol`` of its filtered peak."""
    half = max(round(8.0 * fs / cutoff_hz), 16)
    x = np.zeros(2 * half + 1)
    x[half] = 1.0
    h = np.abs(lowpass_zero_phase(x, fs, cutoff_hz))
    idx = np.flatnonzero(h > tol * h.max())
    return float(np.max(np.abs(idx - half))) / fs


def far_from(mask: BoolArray, reach_samples: int) -> BoolArray:
    """True where no sample of ``~mask`` lies within ``reach_samples`` (both sides; the record
    edges count as outside)."""
    bad = np.concatenate([np.zeros(1, np.int64), np.cumsum(~mask, dtype=np.int64)])
    n = mask.shape[0]
    i = np.arange(n)
    lo = np.clip(i - reach_samples, 0, n)
    hi = np.clip(i + reach_samples + 1, 0, n)
    inside = (i - reach_samples >= 0) & (i + reach_samples < n)
    return np.asarray(mask & inside & (bad[hi] - bad[lo] == 0), dtype=np.bool_)


@dataclass
class AxisResidual:
    """The gap on one axis.

    sig : the axis signals; residual : e [N*m] (module doc); process_torque : the chain's
    process torque tau_p,chain [N*m]; reference_torque : s F_ref / k_F [N*m] or None;
    components : the chain's effect torques [N*m]; rows : moving samples
    other_force_n : the other axes' process forces on the tool [N] (cross-axis effects)
    """

    axis: str
    sig: AxisSignals
    residual: FloatArray
    process_torque: FloatArray
    reference_torque: FloatArray | None
    components: dict[str, FloatArray] = field(default_factory=dict)
    rows: BoolArray = field(default_factory=lambda: np.zeros(0, dtype=np.bool_))
    other_force_n: Mapping[str, FloatArray] = field(default_factory=dict)

    @property
    def mode(self) -> str:
        """"torque" (air cut) or "reference_force"."""
        return "torque" if self.reference_torque is None else "reference_force"

    def gap_change(self, tau: FloatArray) -> FloatArray:
        """What a torque ``tau`` [N*m] taken into the chain removes from the gap: tau itself on
        an air cut, LP1Hz(tau) in mode reference_force (module doc) [N*m]."""
        if self.reference_torque is None:
            return tau
        return lowpass_zero_phase(np.asarray(tau, dtype=np.float64), self.sig.fs)

    def quasi_static_rows(self) -> BoolArray:
        """Constant-speed moving samples, in mode reference_force only those beyond the
        low-pass's reach of every non-constant-speed sample (module doc)."""
        const = constant_speed_rows(self.sig)
        if self.reference_torque is None:
            return const
        reach = math.ceil(lowpass_reach_s(self.sig.fs) * self.sig.fs)
        return far_from(const, reach)

    @property
    def gap_nm(self) -> float:
        """RMS of the gap on the moving samples [N*m]."""
        return rms(self.residual[self.rows])


def has_reference(trace: Trace, axis: str) -> bool:
    """True when the trace carries a non-zero reference force for ``axis``."""
    if trace.ref_force_n is None or axis not in trace.ref_force_n:
        return False
    return bool(np.any(np.asarray(trace.ref_force_n[axis]) != 0.0))


def axis_residual(trace: Trace, machine: MachineDescription, effects: Mapping[str, Any],
                  axis: str, sig: AxisSignals | None = None,
                  other_force_n: Mapping[str, FloatArray] | None = None) -> AxisResidual:
    """The gap of ``axis`` for the chain ``effects`` (name -> params, chain order);
    ``other_force_n``: the other axes' forces on the tool [N] for cross-axis effects."""
    cfg = machine.axes[axis]
    if sig is None:
        sig = AxisSignals.from_trace(trace, axis, cfg, fs=trace_fs(trace))
    others = dict(other_force_n or {})
    tau_p, comps = run_chain(sig, effects, others)
    ref = None
    e = tau_p.copy()
    if has_reference(trace, axis) and trace.ref_force_n is not None:
        ref = np.asarray(trace.ref_force_n[axis], dtype=np.float64) * (
            cfg.tool_force_sign / cfg.force_per_torque)
        e = lowpass_zero_phase(tau_p - ref, sig.fs)
    rows = np.asarray(np.abs(sig.v_set) > 1e-9, dtype=np.bool_)
    return AxisResidual(axis, sig, e, tau_p, ref, comps, rows, others)


def other_forces(trace: Trace, machine: MachineDescription,
                 effects: Mapping[str, Mapping[str, Any]], axis: str) -> dict[str, FloatArray]:
    """The process forces on the tool [N] of every trace axis but ``axis`` that ``effects``
    (axis -> chain) has a chain for: one pass of each chain (no cross-axis input; the first
    pass of drive.estimate's recurrent decoupling)."""
    out: dict[str, FloatArray] = {}
    fs = trace_fs(trace)
    for b in trace.axis_names:
        if b == axis or b not in effects or b not in machine.axes:
            continue
        cfg = machine.axes[b]
        tau, _ = run_chain(AxisSignals.from_trace(trace, b, cfg, fs=fs), effects[b])
        out[b] = tau * (cfg.force_per_torque * cfg.tool_force_sign)
    return out
