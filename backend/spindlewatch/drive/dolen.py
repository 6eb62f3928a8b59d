"""Dolen's cutting-force estimator (seed 001 §3, Figs. 2-3): RDFT network + friction decoupling.

Per axis, in load-side force units (parameters: :class:`.feed_model.AxisFeedParams`):

1. current/torque filtering: the motor force F_m = k_F tau_m is passed through a bank of D0 units
   at the harmonics of the spindle frequency (DC, spindle, tooth passing ... up to a cut-off): the
   milling process is periodic in the spindle revolution, so everything else is noise;
2. acceleration: D1 units on the speed give the inertial force m a per harmonic. The speed is the
   backward difference of the actual position, whose harmonic w is the true one delayed by T/2 and
   scaled by sinc(wT/2) = sin(wT/2)/(wT/2); both are undone per harmonic (phasor times
   e^{j w T/2} / sinc(wT/2)) so the acceleration refers to t_n like the filtered torque;
3. friction decoupling, recurrent (Fig. 2): the disturbance D = F^_m - m a^ - F_0 still holds the
   friction, whose Coulomb part grows with the normal load, i.e. with the OTHER axes' cutting
   forces (eq. 5/6): F_drive,i = (D_i - F_f0,i(v) - sgn(v_i) kappa_i |F_perp,i|) / g_i is iterated
   over all axes jointly (F_perp from the previous iterate; converges geometrically with ratio
   ~ kappa, a few iterations suffice).

Speed sign and friction speed come from the setpoint. At standstill (sgn = 0) the static friction
absorbs the force: the estimate there is D / g (blind, see :mod:`spindlewatch.drive.crossref`).
Window: one (or a few) spindle periods (:func:`spindlewatch.drive.rdft.choose_window`); where the
spindle speed changes, a new bank starts (fed with the preceding window) and the first window
after the change is transient; so is the first window of a trace.
Spindle stopped: a 0.1 s window (10 Hz harmonics), which treats the signal as 0.1 s-periodic.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from spindlewatch.drive.feed_model import (
    AxisFeedParams,
    as_feed_params,
    backward_velocity,
    motor_force,
    speed_sign,
)
from spindlewatch.drive.rdft import RDFTBank, harmonic_bank
from spindlewatch.drive.two_mass import TwoMassParams, dynamic_drive_force, harmonic_components
from spindlewatch.machine import MachineDescription
from spindlewatch.traces.trace import Trace

FloatArray = npt.NDArray[np.float64]

IDLE_FUNDAMENTAL_HZ = 10.0
"""Fundamental of the RDFT bank while the spindle stands (window 0.1 s)."""


def rdft_force_and_acceleration(f_motor: FloatArray, v_b: FloatArray, bank: RDFTBank
                                ) -> tuple[FloatArray, FloatArray]:
    """Harmonic-filtered motor force [N] and acceleration [m/s^2] at t_n (steps 1-2 above).

    f_motor : motor force [N]; v_b : backward-difference speed [m/s]; bank : the RDFT bank.
    """
    filt, _ = bank.filter(f_motor)
    R, _, _ = bank.phasors(v_b)
    T = 1.0 / bank.fs
    acc = np.zeros(f_motor.shape[0])
    for h, w in enumerate(bank.omegas):
        if w == 0.0:
            continue
        half = 0.5 * w * T
        corr = np.exp(1j * half) / (np.sin(half) / half)
        # D1 unit on the corrected phasor: d/dt Re((2/N) R e^{jwnT}...) = -(2w/N) Im(R corr)
        acc += -(2.0 * w / bank.window) * np.imag(R[:, h] * corr)
    return filt.sum(axis=1), acc


def speed_segments(rpm: FloatArray) -> list[tuple[int, int, float]]:
    """Runs of equal spindle speed on a 0.5 % logarithmic grid: (start, stop, f0 [Hz])."""
    r = np.abs(np.asarray(rpm, np.float64))
    key = np.where(r > 1.0, np.rint(np.log(np.maximum(r, 1.0)) / np.log(1.005)), -1.0)
    edges = np.flatnonzero(np.diff(key)) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [r.shape[0]]])
    out = []
    for a, b in zip(starts, stops, strict=True):
        f0 = float(np.median(r[a:b])) / 60.0 if key[a] >= 0 else IDLE_FUNDAMENTAL_HZ
        out.append((int(a), int(b), f0))
    return out


def harmonic_orders(teeth: int | None) -> tuple[int, ...]:
    """RDFT units per seed 001 §3: DC, spindle, tooth passing and its 2nd harmonic; unknown tooth
    count: orders 0..6 (tooth passing of 1- to 6-flute tools)."""
    if teeth is None:
        return tuple(range(7))
    return tuple(sorted({0, 1, teeth, 2 * teeth}))


def segment_banks(trace: Trace, *, teeth: int | None = None, orders: tuple[int, ...] | None = None,
                  max_harmonic_hz: float | None = None, min_window_s: float = 0.25
                  ) -> list[tuple[int, int, RDFTBank]]:
    """(start, stop, bank) per run of constant spindle speed (arguments: :func:`estimate_dolen`)."""
    fs = trace.fs
    fmax = 0.4 * fs if max_harmonic_hz is None else min(max_harmonic_hz, 0.49 * fs)
    out = []
    for s0, s1, f0 in speed_segments(trace.spindle_rpm):
        ords = tuple(k for k in (orders or harmonic_orders(teeth)) if k * f0 <= fmax)
        out.append((s0, s1, harmonic_bank(fs, f0, ords, min_window_s=min_window_s)))
    return out


def estimate_dolen(trace: Trace, machine: MachineDescription,
                   model_or_params: Mapping[str, AxisFeedParams], *, teeth: int | None = None,
                   orders: tuple[int, ...] | None = None, max_harmonic_hz: float | None = None,
                   min_window_s: float = 0.25, iterations: int = 5,
                   compliance: Mapping[str, TwoMassParams] | None = None,
                   friction_speed: str = "setpoint") -> dict[str, FloatArray]:
    """Process force ON THE TOOL per axis [N] by Dolen's estimator (seed 001 §3).

    model_or_params : per axis :class:`AxisFeedParams` (``fit_feed_params``); axes without are
    skipped. teeth / orders : the harmonics of the spindle frequency kept
    (:func:`harmonic_orders`); max_harmonic_hz : highest one kept (default 0.4 fs; D1 units
    amplify the position-quantisation noise by w^2). min_window_s : window length (several
    spindle periods keep non-harmonic components, e.g. cogging at a motor-angle order, from
    leaking into the bins; the price is a transient of that length after every change).
    iterations : passes of the recurrent friction decoupling. compliance : per axis
    :class:`~spindlewatch.drive.two_mass.TwoMassParams`; where given, the harmonics (w != 0) are
    inverted through the two-mass model instead of the rigid m a (our extension, two_mass.py).
    friction_speed : "setpoint" (sgn of the setpoint speed: noise-free, constant at constant feed)
    or "actual" (the measured speed, seed 001's "friction terms calculated directly"): when the
    process force makes the axis speed ripple through zero the friction switches sign at the
    harmonic rate; it is then computed per sample and passed through the same RDFT bank.
    """
    if friction_speed not in ("setpoint", "actual"):
        raise ValueError(f"friction_speed {friction_speed!r}: use 'setpoint' or 'actual'")
    fs = trace.fs
    axes = [a for a in trace.axis_names if a in model_or_params]
    n = trace.n
    segs = segment_banks(trace, teeth=teeth, orders=orders, max_harmonic_hz=max_harmonic_hz,
                         min_window_s=min_window_s)
    disturb: dict[str, FloatArray] = {}
    dynamic: dict[str, FloatArray] = {}
    sg: dict[str, FloatArray] = {}
    for axis in axes:
        p = model_or_params[axis]
        tm = (compliance or {}).get(axis)
        fm = motor_force(trace, axis, machine)
        vb = backward_velocity(trace.axes[axis].pos_mm, fs)
        v_set = backward_velocity(trace.axes[axis].pos_set_mm, fs)
        filt = np.empty(n)
        acc = np.empty(n)
        dyn = np.zeros(n)
        fric = np.empty(n)
        f_raw = p.unloaded_friction(v_set if friction_speed == "setpoint" else vb)
        for s0, s1, bank in segs:
            h0 = max(0, s0 - bank.window)  # history from before a speed change, not zeros
            if friction_speed == "setpoint":
                fric[s0:s1] = f_raw[s0:s1]
            if tm is None:
                fa, aa = rdft_force_and_acceleration(fm[h0:s1], vb[h0:s1], bank)
                filt[s0:s1], acc[s0:s1] = fa[s0 - h0:], aa[s0 - h0:]
                if friction_speed == "actual":
                    fric[s0:s1] = bank.filter(f_raw[h0:s1])[0].sum(axis=1)[s0 - h0:]
            else:
                cF, ca = harmonic_components(fm[h0:s1], vb[h0:s1], bank)
                dc = bank.omegas == 0.0
                filt[s0:s1] = np.real(cF[s0 - h0:, dc].sum(axis=1))
                acc[s0:s1] = 0.0
                dyn[s0:s1] = dynamic_drive_force(cF, ca, bank.omegas, tm)[s0 - h0:]
                if friction_speed == "actual":
                    cf, _ = harmonic_components(f_raw[h0:s1], vb[h0:s1], bank)
                    fric[s0:s1] = np.real(cf[s0 - h0:, dc].sum(axis=1))
                    dyn[s0:s1] -= np.real(cf[s0 - h0:, ~dc].sum(axis=1))
        disturb[axis] = filt - p.mass_kg * acc - p.offset_n - fric
        dynamic[axis] = dyn
        sg[axis] = speed_sign(v_set)
    tool = {a: machine.axes[a].tool_force_sign * (disturb[a] / model_or_params[a].force_gain
                                                  + dynamic[a]) for a in axes}
    for _ in range(iterations if any(model_or_params[a].normal_load_mu for a in axes) else 0):
        new = {}
        for a in axes:
            p = model_or_params[a]
            perp = np.sqrt(sum((tool[j] ** 2 for j in axes if j != a), np.zeros(n)))
            drive = (disturb[a] - sg[a] * p.normal_load_mu * perp) / p.force_gain + dynamic[a]
            new[a] = machine.axes[a].tool_force_sign * drive
        tool = new
    return tool


def estimate_force(trace: Trace, machine: MachineDescription, model: Any
                   ) -> dict[str, FloatArray]:
    """``spindlewatch estimate --method dolen``: :func:`estimate_dolen` with the chain's
    DriveModel (converted by ``feed_model.feed_params_from_model``; no load-dependent friction,
    tooth count unknown: harmonic orders 0..6) or with per-axis :class:`AxisFeedParams`."""
    return estimate_dolen(trace, machine, as_feed_params(model, machine))
