"""Calibration of the transfer stage on a cut with a known force (commissioning, seed 001 §4).

An air cut excites the mechanics through the motor and measures the load: its FRF
a_L / F_m = kappa / (s^2 + m_tot kappa), kappa = (k + d s) / (m_M m_L), fixes m_tot, f_0 and
the damping but not the split m_M / m_L the force inverse needs (``identify`` reports such a
split as UNIDENTIFIABLE). A force entering at the TOOL shows the antiresonance directly. Seed
001 fits its estimators on machining tests with the force known; this module gives the chain
the same: one trace with a reference force (``f<axis>_ref_n``, e.g. a dynamometer run at
commissioning) re-fits each axis' transfer stage at the spindle harmonics, the friction,
ripple and other stages stay as the air cut identified them.

Lines. Per run of constant spindle speed (``dolen.speed_segments``) and constant feed (the
setpoint acceleration below CRUISE_ACCEL_MM_S2: the setpoint carries no harmonics; at least
MIN_FEED_MM_S: a standing axis holds its load in pre-sliding friction), cut into
windows of whole revolutions of at least ``WINDOW_S``: the DFT at each spindle order k f_0
(0 < k f_0 <= ALIGNED_BAND fs, the band where the periodic stage applies the exact
acceleration) of the chain's force F_c, of the following error E [mm] and of the reference F;
a line is kept where the reference carries at least ``MIN_LINE_SHARE`` of its window's RMS,
in windows whose RMS is at least ``MIN_WINDOW_SHARE`` of the trace's largest.

Model per line (w = 2 pi f; s k_F the tool sign times the force per torque; J in N*m per
mm/s^2; the chain's own transfer stage undone first, ``periodic.harmonic_gains`` notation):

    U   = F_c / G_d + s k_F (J_M + J_L / G_d) H(w) E      (net torque in force units)
    F^  = G_a(w) U + J_M s k_F w^2 G_a(w) E + J_L s k_F w^2 E
    G_a = w_z^2 (1 + j w tau) / (w_z^2 - w^2 + 2 j zeta w_z w),   tau = 2 zeta / w_z

(transfer.py (*), the periodic stage's continuous-time inverse; tau = 2 zeta / w_z is the
spring's own damping d / k, as in the simulator's plant). Linear in (J_M, J_L) for a given
(f_z, zeta): least squares over a log grid of f_z and a grid of zeta, then a bounded local
refinement; the rigid alternative (G_a = 1, one inertia J) is fitted too and kept unless the
two-mass misfit is below ``TWO_MASS_GAIN`` times the rigid one. Residuals are weighted by
1 / RMS of the window's reference (every window counts as much, as the relative error of the
Dolen benchmark does).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.optimize import least_squares
from scipy.signal import butter, freqz

from spindlewatch.drive.dolen import speed_segments
from spindlewatch.drive.effects.base import FloatArray
from spindlewatch.drive.effects.transfer import (
    ALIGNED_BAND,
    LOOKAHEAD,
    MIN_ANTIRESONANCE_HZ,
    ZETA_MIN,
    TransferParams,
    inverse_damping,
)
from spindlewatch.drive.model import AxisModel, DriveModel, trace_checksum
from spindlewatch.drive.periodic import fir_response
from spindlewatch.drive.rdft import ComplexArray, choose_window
from spindlewatch.drive.signals import speed_accel, true_runs
from spindlewatch.machine import MachineDescription
from spindlewatch.traces.trace import Trace, ref_force_col

WINDOW_S = 0.25
"""Least window of whole revolutions per set of lines [s]."""
EDGE_S = 0.1
"""Dropped at each end of a run of constant spindle speed and feed [s] (transients)."""
CRUISE_AVG_S = 0.02
CRUISE_ACCEL_MM_S2 = 1.0
"""Constant feed: the setpoint acceleration's CRUISE_AVG_S average below this [mm/s^2]."""
MIN_FEED_MM_S = 0.5
"""Least setpoint speed of a line's window [mm/s] (a standing axis is not calibrated on)."""
MIN_WINDOW_SHARE = 0.05
"""Least RMS reference force of a window over the largest window's of the trace [-]."""
MIN_LINE_SHARE = 0.05
"""Least amplitude of a reference line over its window's RMS force [-]."""
MIN_LINES = 6
"""Fewest lines an axis needs for a calibration [-]."""
TWO_MASS_GAIN = 0.7
"""The two-mass model is kept where its misfit is below this times the rigid one's [-]."""
MAX_ANTIRESONANCE_SHARE = 0.45
"""Highest f_z / fs the fit admits (the Tustin inverse needs f_z below Nyquist) [-]."""
MAX_MISFIT = 0.5
"""A fit that leaves more than this of the lines unexplained is refused [-]."""
ZETA_GRID = (0.02, 0.035, 0.05, 0.08, 0.12, 0.2, 0.35)


class CalibrationError(ValueError):
    """The calibration trace cannot calibrate; the message says why and what would."""


@dataclass(frozen=True)
class Lines:
    """Harmonic lines of one axis: freqs_hz [Hz], chain force F_c [N], following error E [mm],
    reference F [N] (complex amplitudes) and weight [1/N] per line."""

    freqs_hz: FloatArray
    chain: ComplexArray
    error: ComplexArray
    ref: ComplexArray
    weight: FloatArray

    @staticmethod
    def concat(parts: Sequence[Lines]) -> Lines:
        """All lines of several traces in one set."""
        return Lines(*(np.concatenate([getattr(p, f) for p in parts])
                       for f in ("freqs_hz", "chain", "error", "ref", "weight")))


@dataclass(frozen=True)
class TransferCalibration:
    """The result on one axis: params (the calibrated transfer stage), misfit of the air-cut
    stage, of the rigid and of the two-mass fit (weighted RMS of F^ - F over the lines, relative
    to the lines' weighted RMS) [-], n_lines, band_hz (lowest, highest line) and the choice."""

    params: TransferParams
    misfit_before: float
    misfit_rigid: float
    misfit_two_mass: float
    n_lines: int
    band_hz: tuple[float, float]
    two_mass: bool

    def note(self) -> str:
        """One line for the identification report."""
        p = self.params
        what = (f"two-mass f_z {p.antiresonance_hz:.1f} Hz, split {p.motor_share:.3f}, zeta "
                f"{p.zeta_calibrated:.3f} (time-domain inverse at {p.zeta_z:.2f})" if self.two_mass
                else "rigid")
        return (f"calibrated on {self.n_lines} force lines {self.band_hz[0]:.0f}-"
                f"{self.band_hz[1]:.0f} Hz: {what}, J_al {p.taps_nm_per_mm_s2[0]:.6g} N*m per "
                f"mm/s^2; misfit {100 * self.misfit_before:.2f} % (air-cut stage) -> rigid "
                f"{100 * self.misfit_rigid:.2f} %, two-mass {100 * self.misfit_two_mass:.2f} %")


def harmonic_lines(force_n: FloatArray, error_mm: FloatArray, ref_n: FloatArray,
                   spindle_rpm: FloatArray, v_set: FloatArray, a_set: FloatArray,
                   fs: float) -> Lines:
    """The lines of one axis of one trace (module doc); v_set [mm/s], a_set [mm/s^2] the
    axis' setpoint speed and acceleration."""
    fmax = ALIGNED_BAND * fs
    edge = round(EDGE_S * fs)
    # constant feed: the setpoint acceleration averaged over CRUISE_AVG_S below
    # CRUISE_ACCEL (a quantised or rounded setpoint gives single-sample spikes), and moving:
    # a standing axis holds the load in its pre-sliding friction, where the drive is blind
    avg = max(1, round(CRUISE_AVG_S * fs))
    cruise = ((np.abs(uniform_filter1d(np.asarray(a_set, np.float64), avg)) < CRUISE_ACCEL_MM_S2)
              & (np.abs(uniform_filter1d(np.asarray(v_set, np.float64), avg))
                 >= MIN_FEED_MM_S))
    out: list[tuple[float, complex, complex, complex, float]] = []
    for s0, s1, f0 in speed_segments(spindle_rpm):
        if abs(spindle_rpm[s0]) <= 1.0 or f0 > fmax:
            continue
        # the number of revolutions closest to a whole number of samples (least leakage)
        length, _ = choose_window(fs, f0, min_window_s=WINDOW_S, max_samples=1 << 20)
        orders = np.arange(1, int(fmax // f0) + 1)
        basis = np.exp(-2j * np.pi * np.outer(orders * f0, np.arange(length) / fs)) \
            * (2.0 / length)  # phasors relative to each window's first sample
        for a, b in zip(*true_runs(cruise[s0:s1]), strict=True):
            a, b = s0 + a + edge, s0 + b - edge
            for w0 in range(a, b - length + 1, length):
                sl = slice(w0, w0 + length)
                rf = basis @ ref_n[sl]
                rms_ref = float(np.sqrt(np.mean(ref_n[sl] ** 2)))
                if rms_ref <= 0.0:
                    continue
                keep = np.abs(rf) >= MIN_LINE_SHARE * rms_ref
                if not keep.any():
                    continue
                fc = basis @ force_n[sl]
                ee = basis @ (error_mm[sl] - np.mean(error_mm[sl]))
                for k in np.flatnonzero(keep):
                    out.append((float(orders[k] * f0), complex(fc[k]), complex(ee[k]),
                                complex(rf[k]), 1.0 / rms_ref))
    if out:  # windows of negligible force (fades, filter tails, dynamometer noise): dropped,
        # their 1 / RMS weight would make them dominate
        top = max(1.0 / q[4] for q in out)
        out = [q for q in out if 1.0 / q[4] >= MIN_WINDOW_SHARE * top]
    if not out:
        return Lines(np.zeros(0), np.zeros(0, complex), np.zeros(0, complex),
                     np.zeros(0, complex), np.zeros(0))
    f, c, e, r, w = (np.array(v) for v in zip(*out, strict=True))
    return Lines(f.astype(np.float64), c.astype(np.complex128), e.astype(np.complex128),
                 r.astype(np.complex128), w.astype(np.float64))


def g_analog(freqs_hz: FloatArray, fz_hz: float, zeta: float) -> ComplexArray:
    """G_a of the module doc with tau = 2 zeta / w_z [-]."""
    w = 2.0 * np.pi * np.asarray(freqs_hz, np.float64)
    wz = 2.0 * np.pi * fz_hz
    tau = 2.0 * zeta / wz
    return np.asarray(wz * wz * (1.0 + 1j * w * tau) / (wz * wz - w * w + 2j * zeta * wz * w),
                      np.complex128)


def net_torque_lines(lines: Lines, tp: TransferParams, fs: float, sk: float) -> ComplexArray:
    """U of the module doc [N]: the chain's force with its own transfer stage undone (in the
    causal mode U = F_c + s k_F LP(w) sum_k h_k z^-k fs^2 (1 - z^-1)^2 E, z = e^{jwT}: the
    delayed taps on the backward second difference behind the 2nd-order Butterworth)."""
    f = lines.freqs_hz
    if not tp.lookahead_samples:
        zi = np.exp(-2j * np.pi * f / fs)
        taps = np.polyval(np.asarray(tp.taps_nm_per_mm_s2, np.float64)[::-1], zi)
        resp = taps * fs * fs * (1.0 - zi) ** 2
        if tp.cutoff_hz < 0.45 * fs:
            b, a = butter(2, tp.cutoff_hz, fs=fs)
            resp = resp * freqz(b, a, worN=f, fs=fs)[1]
        return np.asarray(lines.chain + sk * resp * lines.error, np.complex128)
    pin = tp.fir_pin_hz(fs)
    h = fir_response(f, fs, tp.lookahead_samples, pin)
    g_d = tp.inverse_g_response(f, fs)
    s_d = tp.accel_sensitivity(f, fs)
    return np.asarray(lines.chain / g_d + sk * (s_d / g_d) * h * lines.error, np.complex128)


def _design(u: ComplexArray, lines: Lines, sk: float, g: ComplexArray
            ) -> tuple[ComplexArray, ComplexArray]:
    """(constant part, columns) of F^ = G_a U + [J_M, J_L] columns."""
    w2 = (2.0 * np.pi * lines.freqs_hz) ** 2
    cols = np.column_stack([sk * w2 * g * lines.error, sk * w2 * lines.error])
    return g * u, cols


def _solve(const: ComplexArray, cols: ComplexArray, lines: Lines
           ) -> tuple[FloatArray, float]:
    """Weighted real least squares of ref - const = cols @ J: (J, misfit)."""
    w = lines.weight
    a = np.vstack([(cols.real * w[:, None]), (cols.imag * w[:, None])])
    y = lines.ref - const
    b = np.concatenate([y.real * w, y.imag * w])
    j, *_ = np.linalg.lstsq(a, b, rcond=None)
    return j, _misfit(const + cols @ j, lines)


def _misfit(pred: ComplexArray, lines: Lines) -> float:
    w = lines.weight
    return float(np.sqrt(np.sum(np.abs((pred - lines.ref) * w) ** 2)
                         / np.sum(np.abs(lines.ref * w) ** 2)))


def fit_transfer_lines(lines: Lines, tp: TransferParams, fs: float, sk: float
                       ) -> TransferCalibration:
    """Fit the transfer stage to the lines (module doc) [-]."""
    if lines.freqs_hz.size < MIN_LINES:
        raise CalibrationError(
            f"{lines.freqs_hz.size} force lines (need {MIN_LINES}): the calibration trace needs "
            f"cuts at constant spindle speed and feed with a reference force at the spindle "
            f"harmonics up to {ALIGNED_BAND * fs:.0f} Hz")
    u = net_torque_lines(lines, tp, fs, sk)
    f = lines.freqs_hz
    before = _misfit(lines.chain, lines)
    w2 = (2.0 * np.pi * f) ** 2
    j_r, mis_r = _solve(u, (sk * w2 * lines.error)[:, None], lines)
    if j_r[0] <= 0.0:  # a negative inertia explains nothing physical
        mis_r = math.inf
    rigid = replace(tp, taps_nm_per_mm_s2=(float(j_r[0]),), lookahead_samples=LOOKAHEAD,
                    antiresonance_hz=0.0, motor_share=0.0, tau_s=0.0)
    fz_hi = MAX_ANTIRESONANCE_SHARE * fs
    best: tuple[float, float, float, FloatArray] | None = None
    for fz in np.geomspace(max(MIN_ANTIRESONANCE_HZ, 0.2 * float(f.min())), fz_hi, 80):
        for zeta in ZETA_GRID:
            j, m = _solve(*_design(u, lines, sk, g_analog(f, fz, zeta)), lines)
            if j[0] > 0.0 and j[1] > 0.0 and (best is None or m < best[0]):
                best = (m, float(fz), zeta, j)
    mis_t = math.inf
    two: TransferParams | None = None
    if best is not None:
        def resid(p: FloatArray) -> FloatArray:
            fz_, zeta_ = math.exp(p[0]), p[1]
            const, cols = _design(u, lines, sk, g_analog(f, fz_, zeta_))
            r = (const + cols @ p[2:] - lines.ref) * lines.weight
            return np.concatenate([r.real, r.imag])

        x0 = np.array([math.log(best[1]), best[2], *best[3]])
        lo = [math.log(MIN_ANTIRESONANCE_HZ), ZETA_MIN, 0.0, 0.0]
        hi = [math.log(fz_hi), 1.0, np.inf, np.inf]
        sol = least_squares(resid, np.clip(x0, lo, hi), bounds=(lo, hi), x_scale="jac")
        fz, zeta, jm, jl = math.exp(sol.x[0]), float(sol.x[1]), float(sol.x[2]), float(sol.x[3])
        const, cols = _design(u, lines, sk, g_analog(f, fz, zeta))
        mis_t = _misfit(const + cols @ np.array([jm, jl]), lines)
        share = jm / (jm + jl) if jm + jl > 0.0 else 0.0
        if 0.01 < share < 0.99 and fz > 1.01 * MIN_ANTIRESONANCE_HZ:
            two = replace(tp, taps_nm_per_mm_s2=(jm + jl,), lookahead_samples=LOOKAHEAD,
                          antiresonance_hz=fz, motor_share=share,
                          zeta_z=inverse_damping(zeta), tau_s=2.0 * zeta / (2.0 * math.pi * fz),
                          zeta_calibrated=max(zeta, ZETA_MIN))
    if min(mis_r, mis_t) >= min(before, MAX_MISFIT):
        raise CalibrationError(
            f"neither a rigid ({100 * mis_r:.3g} %) nor a two-mass fit ({100 * mis_t:.3g} %) "
            f"explains the {f.size} force lines better than the air-cut stage "
            f"({100 * before:.3g} %) and within {100 * MAX_MISFIT:g} %: the reference force "
            "does not match the trace (sign, units, time offset?)")
    use_two = two is not None and mis_t < TWO_MASS_GAIN * mis_r
    chosen = two if use_two and two is not None else rigid
    return TransferCalibration(chosen, before, mis_r, mis_t, int(f.size),
                               (float(f.min()), float(f.max())), use_two)


@dataclass(frozen=True)
class CalibrationResult:
    """model : the calibrated model; axes : axis -> its calibration; skipped : axis -> why it
    was left as the air cut identified it."""

    model: DriveModel
    axes: dict[str, TransferCalibration]
    skipped: dict[str, str]


def calibrate(model: DriveModel, traces: Sequence[Trace], machine: MachineDescription
              ) -> CalibrationResult:
    """``model`` with each axis' transfer stage calibrated on the traces' reference force
    (module doc). Axes with no reference force (zero or absent in every trace), with too few
    lines or without a transfer stage are left as they are (``skipped`` says why); none
    calibrated raises CalibrationError."""
    from spindlewatch.drive.estimate import estimate, trace_fs

    fs = model.fs_hz
    parts: dict[str, list[Lines]] = {}
    skipped: dict[str, str] = {}
    for tr in traces:
        if abs(trace_fs(tr) - fs) > 1e-6 * fs:
            raise CalibrationError(f"calibration trace at {trace_fs(tr):g} Hz, model at {fs:g} "
                                   "Hz: record both at the same rate")
        refs = {a: np.asarray(f, np.float64) for a, f in (tr.ref_force_n or {}).items()
                if a in tr.axis_names and np.any(np.asarray(f) != 0.0)}
        for a in refs:
            if a not in model.axes or "transfer" not in model.axes[a].effects:
                skipped[a] = f"the model has no transfer stage on axis {a.upper()}"
        axes = [a for a in refs if a not in skipped]
        if not axes:
            continue
        force = estimate(tr, machine, model, stalled=None).force_n
        for a in axes:
            ax = tr.axes[a]
            v_set, a_set = speed_accel(np.asarray(ax.pos_set_mm, np.float64), fs)
            parts.setdefault(a, []).append(harmonic_lines(
                force[a], np.asarray(ax.pos_mm) - np.asarray(ax.pos_set_mm), refs[a],
                tr.spindle_rpm, v_set, a_set, fs))
    result: dict[str, TransferCalibration] = {}
    axes_out = dict(model.axes)
    shas = ",".join(trace_checksum(t)[:12] for t in traces)
    for a, ps in parts.items():
        cfg = machine.axes[a]
        sk = cfg.force_per_torque * cfg.tool_force_sign
        am = model.axes[a]
        try:
            cal = fit_transfer_lines(Lines.concat(ps), am.effects["transfer"], fs, sk)
        except CalibrationError as e:
            skipped[a] = str(e)
            continue
        result[a] = cal
        effects = {n: (cal.params if n == "transfer" else p) for n, p in am.effects.items()}
        metrics = {**am.metrics, "calibration": {
            "misfit_before": cal.misfit_before, "misfit_rigid": cal.misfit_rigid,
            "misfit_two_mass": cal.misfit_two_mass, "n_lines": float(cal.n_lines),
            "two_mass": float(cal.two_mass)}}
        axes_out[a] = AxisModel(effects, metrics,
                                [*am.notes, f"transfer: {cal.note()} (traces {shas})"])
    if not result:
        cols = ", ".join(ref_force_col(a) for a in model.axes)
        why = "; ".join(f"{a.upper()}: {w}" for a, w in skipped.items())
        raise CalibrationError("no axis calibrated: " + (why or f"no calibration trace has a "
                               f"non-zero reference force column ({cols}) for an axis of the "
                               "model"))
    return CalibrationResult(replace(model, axes=axes_out), result, skipped)
