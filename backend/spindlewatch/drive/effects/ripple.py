"""Position-periodic torque ripple: harmonics of motor and screw angle, fitted against ANGLE.

Model (seed 000 §2.1, periodic disturbances "as a result of pole and slot effects, errors in
position measurement systems, or mechanical influences")::

    tau_r = sum_k [A_k cos(k th_m) + B_k sin(k th_m)] + sum_j [C_j cos(j th_s) + D_j sin(j th_s)]

th_m = 2*pi*i/p * x (motor), th_s = 2*pi/p * x (screw), x the actual position [mm]. At 250 Hz
these harmonics alias in time (a 72nd motor harmonic at 3000 1/min is 3.6 kHz), but each sample
still sits at a known angle, so the fit is a regression on angle, never a time spectrum.
Identified on air cuts only (no cutting), so periodic cutting forces — periodic in SPINDLE angle,
not axis angle — are never absorbed into it.

Harmonic selection: the projection amplitude of every candidate (motor 1..K_m, screw 1..K_s;
screw harmonics that coincide with a motor harmonic, j = k*i, dropped) on constant-speed samples;
greedily (orthogonal matching pursuit) the strongest joins while it exceeds 6 sigma of the noise
projections (noise amplitudes are
Rayleigh distributed; sigma = median amplitude / sqrt(ln 4); false alarm exp(-18) = 1.5e-8 per
candidate), all kept ones refitted jointly by least squares after each addition.
Evaluation: a 16384-point table per period interpolated linearly (cost independent of the number
of harmonics; table error below 2e-4 of the amplitude for harmonics up to 100).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba
import numpy as np

from spindlewatch.drive.effects.base import (
    ChainContext,
    FitContext,
    Fitted,
    FloatArray,
    lstsq,
    rms,
)
from spindlewatch.drive.signals import AxisSignals

TABLE_N = 16384


def _table(harm: tuple[int, ...], c: tuple[float, ...], s: tuple[float, ...]) -> FloatArray:
    th = np.linspace(0.0, 2 * math.pi, TABLE_N + 1)
    out = np.zeros(TABLE_N + 1)
    for k, a, b in zip(harm, c, s, strict=True):
        out += a * np.cos(k * th) + b * np.sin(k * th)
    return out


@numba.njit(cache=True, nogil=True)
def _periodic_eval_into(out: FloatArray, angle: FloatArray, table: FloatArray) -> None:
    """out[n] += lo + frac (table[i + 1] - lo), u = angle TABLE_N / (2 pi), i = floor(u) mod
    TABLE_N, frac = u - floor(u), lo = table[i]: linear interpolation in a uniform table over
    one period, one pass without temporaries (same operations as the array form)."""
    scale = TABLE_N / (2 * math.pi)
    for n in range(angle.shape[0]):
        u = angle[n] * scale
        fl = math.floor(u)
        frac = u - fl
        i = np.int64(fl) % TABLE_N
        lo = table[i]
        out[n] += lo + frac * (table[i + 1] - lo)


def _periodic_eval(angle: FloatArray, table: FloatArray) -> FloatArray:
    """Linear interpolation in a uniform table over one period (no search: index arithmetic)."""
    out = np.zeros(angle.shape[0])
    _periodic_eval_into(out, np.ascontiguousarray(angle, dtype=np.float64), table)
    return out


@dataclass(frozen=True)
class RippleParams:
    """motor_harmonics k, motor_cos_nm A_k, motor_sin_nm B_k [N*m];
    screw_harmonics j, screw_cos_nm C_j, screw_sin_nm D_j [N*m]."""

    name: ClassVar[str] = "ripple"
    warmup_s: ClassVar[float] = 0.0

    motor_harmonics: tuple[int, ...] = ()
    motor_cos_nm: tuple[float, ...] = ()
    motor_sin_nm: tuple[float, ...] = ()
    screw_harmonics: tuple[int, ...] = ()
    screw_cos_nm: tuple[float, ...] = ()
    screw_sin_nm: tuple[float, ...] = ()

    def predict(self, sig: AxisSignals, ctx: ChainContext | None = None) -> FloatArray:
        """Ripple torque [N*m] at the actual motor and screw angles."""
        out = np.zeros(sig.n)
        if self.motor_harmonics:
            _periodic_eval_into(out, np.ascontiguousarray(sig.motor_angle_rad, dtype=np.float64),
                                _table(self.motor_harmonics, self.motor_cos_nm,
                                       self.motor_sin_nm))
        if self.screw_harmonics:
            _periodic_eval_into(out, np.ascontiguousarray(sig.screw_angle_rad, dtype=np.float64),
                                _table(self.screw_harmonics, self.screw_cos_nm,
                                       self.screw_sin_nm))
        return out

    def periods_mm(self, lead_mm: float, gear_ratio: float) -> list[tuple[str, int, float, float]]:
        """(source, harmonic, spatial period [mm], amplitude [N*m]) of every harmonic."""
        out = [("motor", k, lead_mm / (gear_ratio * k), math.hypot(a, b))
               for k, a, b in zip(self.motor_harmonics, self.motor_cos_nm, self.motor_sin_nm,
                                  strict=True)]
        out += [("screw", j, lead_mm / j, math.hypot(a, b))
                for j, a, b in zip(self.screw_harmonics, self.screw_cos_nm, self.screw_sin_nm,
                                   strict=True)]
        return out


def fit_ripple(sig: AxisSignals, target: FloatArray, fctx: FitContext) -> Fitted:
    """Select and fit harmonics to ``target`` torque [N*m] on constant-speed samples.

    Options: ``max_motor_harmonic`` (default 100), ``max_screw_harmonic`` (default 8),
    ``snr`` (default 6.0, threshold over the robust noise floor).
    """
    o = fctx.options
    km, ks = int(o.get("max_motor_harmonic", 100)), int(o.get("max_screw_harmonic", 8))
    snr = float(o.get("snr", 6.0))
    usable = np.ones(sig.n, bool) if fctx.usable is None else fctx.usable
    const = usable & (np.abs(sig.v_set) > 0.5) & (np.abs(sig.a_set) < 1.0)
    axis = fctx.axis.upper()
    n = int(const.sum())
    i = sig.config.gear_ratio
    if n < 200:
        return Fitted(RippleParams(), {"n_samples": float(n)},
                      [f"fewer than 200 constant-speed samples on {axis}: ripple unidentified"])
    y = target[const] - float(np.mean(target[const]))
    thm, ths = sig.motor_angle_rad[const], sig.screw_angle_rad[const]
    revs = float(np.ptp(thm)) / (2 * math.pi)
    notes: list[str] = []
    if revs < 3.0:
        notes.append(f"constant-speed travel on {axis} covers {revs:.1f} motor revolutions: "
                     "ripple fit uncertain")

    def project(res: FloatArray, th: FloatArray, kmax: int) -> FloatArray:
        z = np.exp(1j * th)
        zk = np.ones_like(z)
        amps = np.zeros(kmax + 1)
        for k in range(1, kmax + 1):
            zk *= z
            amps[k] = 2.0 * abs(np.mean(res * np.conj(zk)))
        return amps

    screw_cand = [j for j in range(1, ks + 1) if abs(j / i - round(j / i)) > 1e-9]

    def candidates(res: FloatArray) -> list[tuple[float, str, int]]:
        am, asc = project(res, thm, km), project(res, ths, ks)
        return [(float(am[k]), "m", k) for k in range(1, km + 1)] + \
            [(float(asc[j]), "s", j) for j in screw_cand]

    cand0 = candidates(y)
    floor = float(np.median([c[0] for c in cand0])) / math.sqrt(math.log(4.0))  # Rayleigh sigma
    # and at least 0.2 % of the torque RMS: structured fit residue of the other effects (not
    # noise) must not be taken for ripple on clean data
    thr = max(snr * floor, 0.002 * rms(target[const]))
    # greedy joint selection (orthogonal matching pursuit): the strongest candidate above the
    # threshold joins, all selected are refitted jointly, the residual is projected again.
    # Joint refits remove the leakage of a strong harmonic into its neighbours that the finite,
    # non-uniform angle sampling of a few constant speeds causes.
    sel: list[tuple[str, int]] = []
    c = np.zeros(1)
    res, cand = y, cand0
    for _ in range(int(o.get("max_harmonics", 20))):
        amp, src, k = max((cc for cc in cand if (cc[1], cc[2]) not in sel), default=(0.0, "", 0))
        if amp <= thr:
            break
        sel.append((src, k))
        cols = []
        for s_, k_ in sel:
            th = thm if s_ == "m" else ths
            cols += [np.cos(k_ * th), np.sin(k_ * th)]
        cols.append(np.ones_like(y))
        A = np.column_stack(cols)
        c = lstsq(A, y)
        res = y - A @ c
        cand = candidates(res)
    if not sel:
        return Fitted(RippleParams(), {"n_samples": float(n), "noise_floor_nm": floor},
                      [*notes, f"no position-periodic ripple above {thr:.3g} N*m on {axis}"])
    order = sorted(range(len(sel)), key=lambda q: (sel[q][0] != "m", sel[q][1]))
    mot = [q for q in order if sel[q][0] == "m"]
    scr = [q for q in order if sel[q][0] == "s"]
    p = RippleParams(
        tuple(sel[q][1] for q in mot), tuple(float(c[2 * q]) for q in mot),
        tuple(float(c[2 * q + 1]) for q in mot),
        tuple(sel[q][1] for q in scr), tuple(float(c[2 * q]) for q in scr),
        tuple(float(c[2 * q + 1]) for q in scr),
    )
    pred = p.predict(sig)[const]
    q = {"n_samples": float(n), "noise_floor_nm": floor, "rms_before_nm": rms(y),
         "rms_after_nm": rms(y - pred + float(np.mean(pred))),
         "n_harmonics": float(len(sel))}
    return Fitted(p, q, notes)
