"""Per-axis signals every drive effect reads: positions, derived speeds and accelerations, angles.

All derivatives are CAUSAL finite differences (they use only the current and past samples), so
every quantity at sample n depends on samples n-2..n only. That makes the whole drive chain
restartable on chunks with a short warm-up (see ``spindlewatch.drive.estimate.WARMUP_SAMPLES``).

Symbols (T = 1/fs the sample period):

- ``v_set[n] = (x_set[n] - x_set[n-1]) / T``            speed setpoint [mm/s] (at n - 1/2)
- ``a_set[n] = (x_set[n] - 2 x_set[n-1] + x_set[n-2]) / T^2``  accel. setpoint [mm/s^2] (at n-1)
- ``v_act``, ``a_act`` the same from the actual (load-side) position.
- ``motor_angle_rad = 2*pi*i/p * x`` [rad], ``screw_angle_rad = 2*pi/p * x`` [rad] from the
  ACTUAL position (ripple is locked to where the mechanics is, not where it should be).

The first one (speeds) or two (accelerations) samples repeat the first available difference, so
a chunk's warm-up must cover at least two samples; the estimator's warm-up is far longer.
Source of the approach: seed 000 §2.1 ("if a module requires angular velocities or accelerations,
the time-discrete derivatives are calculated within the corresponding sub-function").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import numpy.typing as npt

from spindlewatch.machine import AxisConfig
from spindlewatch.traces.trace import Trace

FloatArray = npt.NDArray[np.float64]


def backward_diff(x: FloatArray, fs: float) -> FloatArray:
    """First backward difference ``(x[n] - x[n-1]) * fs``; sample 0 copies sample 1. [unit/s]"""
    d = np.empty_like(x)
    if x.shape[0] < 2:
        d[:] = 0.0
        return d
    np.subtract(x[1:], x[:-1], out=d[1:])
    d[1:] *= fs
    d[0] = d[1]
    return d


def backward_diff2(x: FloatArray, fs: float) -> FloatArray:
    """Second backward difference ``(x[n] - 2x[n-1] + x[n-2]) * fs^2``; samples 0, 1 copy 2."""
    d = np.empty_like(x)
    if x.shape[0] < 3:
        d[:] = 0.0
        return d
    # in place, the operations of (x[2:] - 2.0 * x[1:-1]) + x[:-2] in that order (same bits)
    np.multiply(x[1:-1], 2.0, out=d[2:])
    np.subtract(x[2:], d[2:], out=d[2:])
    d[2:] += x[:-2]
    d[2:] *= fs * fs
    d[:2] = d[2]
    return d


@numba.njit(cache=True, nogil=True)
def _diffs(x: FloatArray, fs: float, d1: FloatArray, d2: FloatArray) -> None:
    """d1, d2 = backward_diff(x, fs), backward_diff2(x, fs) in one pass, the same operations in
    the same order (bit for bit); x has at least 3 samples. The outputs are allocated by numpy
    (which asks for transparent huge pages: far fewer page faults than the kernel's own)."""
    n = x.shape[0]
    fs2 = fs * fs
    for i in range(1, n):
        d1[i] = (x[i] - x[i - 1]) * fs
        if i >= 2:
            d2[i] = ((x[i] - 2.0 * x[i - 1]) + x[i - 2]) * fs2
    d1[0] = d1[1]
    d2[0] = d2[2]
    d2[1] = d2[2]


def speed_accel(x: FloatArray, fs: float) -> tuple[FloatArray, FloatArray]:
    """(v, a): :func:`backward_diff` and :func:`backward_diff2` of ``x`` [unit/s, unit/s^2]."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.shape[0] < 3:
        return backward_diff(x, fs), backward_diff2(x, fs)
    d1, d2 = np.empty_like(x), np.empty_like(x)
    _diffs(x, float(fs), d1, d2)
    return d1, d2


@dataclass(frozen=True)
class AxisSignals:
    """Signals of one axis with the derived quantities the effect modules need.

    t : sample times [s]; fs : sample rate [Hz]
    pos_mm, pos_set_mm : actual (load side) and setpoint position [mm]
    torque_nm : actual motor torque [N*m]
    v_set, a_set : speed [mm/s] and acceleration [mm/s^2] of the setpoint (causal differences)
    v_act, a_act : the same of the actual position
    motor_angle_rad, screw_angle_rad : angles from the actual position [rad]
    config : the axis' mechanical configuration
    axis : axis name ('x', 'y', 'z')
    """

    t: FloatArray
    fs: float
    pos_mm: FloatArray
    pos_set_mm: FloatArray
    torque_nm: FloatArray
    v_set: FloatArray
    a_set: FloatArray
    v_act: FloatArray
    a_act: FloatArray
    motor_angle_rad: FloatArray
    screw_angle_rad: FloatArray
    config: AxisConfig
    axis: str = "x"

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @classmethod
    def from_arrays(cls, t: FloatArray, pos_mm: FloatArray, pos_set_mm: FloatArray,
                    torque_nm: FloatArray, config: AxisConfig, *, fs: float | None = None,
                    axis: str = "x") -> AxisSignals:
        """Derive speeds, accelerations and angles from raw arrays (units as in the class doc)."""
        t = np.asarray(t, dtype=np.float64)
        if fs is None:
            if t.shape[0] < 2:
                raise ValueError(f"axis {axis}: need at least two samples to know the sample rate")
            fs = float(1.0 / np.median(np.diff(t)))
        pos = np.asarray(pos_mm, dtype=np.float64)
        pos_set = np.asarray(pos_set_mm, dtype=np.float64)
        v_set, a_set = speed_accel(pos_set, fs)
        v_act, a_act = speed_accel(pos, fs)
        return cls(
            t=t, fs=float(fs), pos_mm=pos, pos_set_mm=pos_set,
            torque_nm=np.asarray(torque_nm, dtype=np.float64),
            v_set=v_set, a_set=a_set, v_act=v_act, a_act=a_act,
            motor_angle_rad=pos * config.motor_rad_per_mm,
            screw_angle_rad=pos * (2.0 * math.pi / config.screw_lead_mm),
            config=config, axis=axis,
        )

    @classmethod
    def from_trace(cls, trace: Trace, axis: str, config: AxisConfig,
                   fs: float | None = None) -> AxisSignals:
        """The signals of ``axis`` of a trace (fs from the trace unless given)."""
        if axis not in trace.axes:
            raise KeyError(f"trace has no axis {axis!r}; it has {', '.join(trace.axis_names)}")
        ax = trace.axes[axis]
        return cls.from_arrays(trace.time_s, ax.pos_mm, ax.pos_set_mm, ax.torque_nm, config,
                               fs=fs if fs is not None else trace.fs, axis=axis)


def true_runs(mask: npt.ArrayLike) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """(starts, stops) of the runs of True in ``mask``: run k is [starts[k], stops[k])."""
    d = np.diff(np.concatenate([[0], np.asarray(mask).astype(np.int8), [0]]))
    return np.flatnonzero(d == 1), np.flatnonzero(d == -1)


def settled_rest(v_set: FloatArray, fs: float, settle_s: float = 0.25) -> npt.NDArray[np.bool_]:
    """True where the setpoint has stood still for at least ``settle_s`` [s] (loop settled)."""
    still = np.abs(v_set) < 1e-9
    n = still.shape[0]
    idx = np.arange(n)
    starts = still & ~np.concatenate([[False], still[:-1]])
    run_start = np.maximum.accumulate(np.where(starts, idx, 0))
    return np.asarray(still & (idx - run_start >= int(settle_s * fs)), dtype=np.bool_)
